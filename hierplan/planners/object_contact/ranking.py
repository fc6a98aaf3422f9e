"""Ranking contact paths: state penalties, lazy best-first paths, transition witnesses (IV-A).

The paper's breadth-first search (``bfs``) returns the path with the fewest transitions.
Containment makes neighbours of states that no single motion joins (from the box pushed into
the corner of table and block straight to its side resting on the block's corner: the table
contact must break and the block contact shrink at once), and the shortest paths use such
transitions and measure-zero states (a corner balanced on a corner), so the object-pose stage
fails on them one after the other. The default, ``robust``, is a least-cost search
(:func:`best_first_paths`: Yen's simple paths, costs evaluated lazily) where an edge costs one
transition, plus half the :func:`state_penalty` of each end (vertex-vertex contacts, states
without freedom), plus :data:`UNREALISED_COST` when the edge has no *transition witness*: a pose
of each piece joined by one checked primitive of the object-pose stage's transition generators
(:class:`EdgeWitnesses`, :class:`~hierplan.planners.object_pose.Transitions`). Witnesses are
looked for lazily, only for edges of the paths the search would give next, and memoised per
edge; the graphs keep every edge for reporting. ``bfs`` keeps the fewest transitions first and
breaks ties by the penalties (scaled by :data:`BFS_TIE_BREAK`). The edge cost itself is
:meth:`~hierplan.planners.object_contact.result.ObjectContactResult.edge_cost`.
"""

from __future__ import annotations

import itertools
import math
import time
import zlib
from collections.abc import Callable, Hashable, Iterator
from typing import Any

import networkx as nx
import numpy as np

from hierplan.contacts import ContactState, state_key
from hierplan.geometry import Pose
from hierplan.planners.object_contact.candidates import (
    pair_candidate_poses,
    separations,
    single_candidate_poses,
)
from hierplan.planners.object_contact.pieces import Piece, pieces_at
from hierplan.planners.object_contact.validity import SINGLE_PC_BATCH, StateValidity
from hierplan.planners.object_pose import Connection, MotionChecker, Transitions, state_freedom
from hierplan.programs.geometric_validity import realizes

VERTEX_VERTEX_PENALTY = 1.0
"""Path cost, in transitions, of each vertex-vertex PC of a state on the path."""

RIGID_PENALTY = 1.0
"""Path cost, in transitions, of a state on the path that leaves the object no freedom."""

UNREALISED_COST = 10.0
"""Extra cost, in transitions, of an edge for which no transition witness was found."""

BFS_TIE_BREAK = 1e-3
"""Scale of the penalties in the ``bfs`` search: they only break ties between equally long
paths (a path's penalties sum to far less than one transition)."""

POOL_SAMPLES = 4
"""Poses sampled per one- or two-PC piece (besides its witness) to look for transitions from."""

POOL_MAX = 8
"""Most poses kept per piece to look for transitions from (witness, samples, transition ends)."""


def state_penalty(state: ContactState) -> float:
    """The robustness penalty of a state on a contact path, in transitions.

    :data:`VERTEX_VERTEX_PENALTY` per vertex-vertex PC (a corner balanced on a corner: a
    measure-zero set of the single-PC poses, entered only exactly) plus :data:`RIGID_PENALTY`
    when the state leaves the object no freedom
    (:func:`~hierplan.planners.object_pose.state_freedom` ``<= 0``: isolated poses, which a
    pose path must enter and leave at the same pose).

    >>> from hierplan.contacts import PrincipalContact
    >>> from hierplan.geometry import Feature
    >>> vv = PrincipalContact("b", Feature("v", 1), Feature("v", 3))
    >>> ve = PrincipalContact("t", Feature("v", 0), Feature("e", 2))
    >>> state_penalty(frozenset([ve])), state_penalty(frozenset([vv])), state_penalty(
    ...     frozenset([vv, ve]))
    (0.0, 1.0, 2.0)
    """
    vv = sum(1 for pc in state if pc.kind == "vertex-vertex")
    rigid = bool(state) and state_freedom(state) <= 0
    return VERTEX_VERTEX_PENALTY * vv + RIGID_PENALTY * float(rigid)


def best_first_paths(
    graph: nx.Graph,
    start: Hashable,
    goal: Hashable,
    optimistic: Callable[[Hashable, Hashable], float],
    cost: Callable[[Hashable, Hashable], float] | None = None,
    *,
    banned: Callable[[tuple[Hashable, ...]], bool] | None = None,
    order: Callable[[Hashable], tuple] | None = None,
    expired: Callable[[], bool] | None = None,
    hidden: Callable[[Hashable, Hashable], bool] | None = None,
    bans: Callable[[], Hashable] | None = None,
) -> Iterator[tuple[list[Hashable], float]]:
    """Simple paths from ``start`` to ``goal`` in order of cost, evaluating edge costs lazily.

    A path's cost is the sum of ``cost(u, v)`` over its edges (symmetric); ``optimistic(u, v)
    <= cost(u, v)`` is a lower bound (``cost`` defaults to it; ``math.inf`` drops an edge), asked
    once per edge.
    Lazy Yen: ``networkx.shortest_simple_paths`` (Yen's algorithm) runs with the true cost of
    the edges evaluated so far and the optimistic cost of the others. When the next path it
    gives has edges not evaluated yet, their ``cost`` is evaluated (once per edge); if one
    differs from the weight it had, the iteration restarts on the new weights. A path whose
    edges are all evaluated costs what it weighs, and every path not given yet weighs at least
    as much, so the paths come out in non-decreasing true cost, each once. ``banned(path)`` (a
    tuple of nodes, read as the iteration goes) skips a path; ``hidden(u, v)`` removes an edge
    from the search itself (so that Yen's iteration does not go through every path that uses a
    banned edge one by one), and when ``bans()`` (a version of what the caller bans) changes
    between two paths, the iteration restarts with the new hidden edges. Ties follow the
    graph's insertion order, rebuilt from ``order`` over nodes and edges: nothing depends on
    hashing.

    >>> G = nx.Graph([("s", "a"), ("a", "g"), ("s", "b"), ("b", "g"), ("s", "g")])
    >>> w = {frozenset(e): c for e, c in ((("s", "g"), 5), (("s", "a"), 1), (("a", "g"), 1),
    ...      (("s", "b"), 1), (("b", "g"), 2))}
    >>> [(p, c) for p, c in best_first_paths(G, "s", "g", lambda u, v: w[frozenset((u, v))])]
    [(['s', 'a', 'g'], 2.0), (['s', 'b', 'g'], 3.0), (['s', 'g'], 5.0)]

    Yields:
        ``(path, cost)``.
    """
    if start not in graph or goal not in graph:
        return
    if order is not None:
        H = nx.Graph()
        H.add_nodes_from(sorted(graph.nodes, key=order))
        ends = (tuple(sorted((u, v), key=order)) for u, v in graph.edges)
        H.add_edges_from(sorted(ends, key=lambda e: (order(e[0]), order(e[1]))))
    else:
        H = graph
    known: dict[tuple[Hashable, Hashable], float] = {}  # true costs, both orientations
    bound: dict[tuple[Hashable, Hashable], float] = {}  # optimistic costs, asked once

    hid: dict[tuple[Hashable, Hashable], bool] = {}  # hidden(u, v), for the current bans

    def weight(u: Hashable, v: Hashable, _: Any) -> float | None:
        if hidden is not None:
            h = hid.get((u, v))
            if h is None:
                h = hid[(u, v)] = hid[(v, u)] = hidden(u, v)
            if h:
                return None
        c = known.get((u, v))
        if c is None:
            c = bound.get((u, v))
            if c is None:
                c = bound[(u, v)] = bound[(v, u)] = optimistic(u, v)
        return None if math.isinf(c) else c

    given: set[tuple[Hashable, ...]] = set()
    while True:
        restart = False
        version = None if bans is None else bans()
        hid.clear()
        try:
            for path in nx.shortest_simple_paths(H, start, goal, weight=weight):
                if expired is not None and expired():
                    return
                if bans is not None and bans() != version:
                    restart = True  # more edges to hide
                    break
                t = tuple(path)
                if t in given or (banned is not None and banned(t)):
                    continue
                new = [
                    (u, v)
                    for u, v in itertools.pairwise(path)
                    if cost is not None and (u, v) not in known
                ]
                changed = False
                for u, v in new:
                    before = weight(u, v, None)
                    known[(u, v)] = known[(v, u)] = c = float(cost(u, v))  # type: ignore[misc]
                    changed |= (None if math.isinf(c) else c) != before
                if changed:
                    restart = True  # the weights Yen's iteration ran on are stale
                    break
                given.add(t)
                yield (
                    path,
                    float(
                        sum(weight(u, v, None) for u, v in itertools.pairwise(path))  # type: ignore[misc]
                    ),
                )
        except nx.NetworkXNoPath:
            return
        if not restart:
            return


class EdgeWitnesses:
    """Transition witnesses of the piece graph's edges, found on demand and memoised per edge.

    The witness of an edge ``P1 - P2`` is a pose of each piece joined by one checked
    contact-preserving primitive (the object-pose stage's transition generators,
    :class:`~hierplan.planners.object_pose.Transitions`): breaking from the poses of the
    more-constrained piece, making from those of the less-constrained one. The poses tried for
    a piece (its *pool*) are its witness, up to :data:`POOL_SAMPLES` more poses of the piece
    for one- and two-PC states (single-PC samples from a generator seeded with ``seed`` and the
    piece's text; evenly spread candidates of :func:`pair_candidate_poses`), and the ends of
    transitions already found into it, at most :data:`POOL_MAX`. The answer for an edge is the
    first one computed; the order of the calls, and so the pools, follows the search, which is
    deterministic.

    Args:
        validity: the state memo (scenario, collision world, free intervals).
        pieces: the piece graph (node attribute ``witness``).
        seed: seed of the pose samples.
    """

    def __init__(self, validity: StateValidity, pieces: nx.Graph, seed: int) -> None:
        self.sc = validity.scenario
        self.world = validity.world
        self.free = validity.free
        self.pieces = pieces
        self.seed = int(seed)
        self.transitions = Transitions(self.sc, MotionChecker(self.sc, self.world))
        self.memo: dict[tuple[Piece, Piece], Connection | None] = {}
        self.pools: dict[Piece, list[Pose]] = {}
        self.time_s = 0.0

    @property
    def found(self) -> int:
        """Edges with a witness."""
        return sum(c is not None for c in self.memo.values())

    @property
    def checked(self) -> int:
        """Edges decided."""
        return len(self.memo)

    def known(self, p: Piece, q: Piece) -> bool | None:
        """Whether edge ``p - q`` has a witness (``None``: not decided yet)."""
        key = _edge_key(p, q)
        return None if key not in self.memo else self.memo[key] is not None

    def find(self, p: Piece, q: Piece) -> Connection | None:
        """The witness of edge ``p - q`` as a connection from ``p``'s pose to ``q``'s."""
        key = _edge_key(p, q)
        if key not in self.memo:
            t0 = time.perf_counter()
            a, b = key
            conn = self.transitions.witness(a.state, b.state, self.pool(a), self.pool(b))
            self.memo[key] = conn
            if conn is not None:
                for piece, X in ((a, conn.primitives[0].X0), (b, conn.primitives[-1].X1)):
                    pool = self.pool(piece)
                    if len(pool) < POOL_MAX and all(not np.allclose(X, Y, atol=1e-9) for Y in pool):
                        pool.append(np.asarray(X, dtype=float).copy())
            self.time_s += time.perf_counter() - t0
        conn = self.memo[key]
        if conn is None or key[0] == p:
            return conn
        return conn.reversed()

    def pool(self, piece: Piece) -> list[Pose]:
        """The poses of ``piece`` that transitions are looked for from (class docstring)."""
        if piece not in self.pools:
            self.pools[piece] = [np.asarray(self.pieces.nodes[piece]["witness"], dtype=float)]
            self.pools[piece] += self._samples(piece)
        return self.pools[piece]

    def _samples(self, piece: Piece) -> list[Pose]:
        sc, state = self.sc, piece.state
        if len(state) == 1:
            (pc,) = state
            rng = np.random.default_rng([self.seed, zlib.crc32(str(piece).encode())])
            X = single_candidate_poses(sc, self.free, pc, rng, SINGLE_PC_BATCH)
        elif len(state) == 2:
            X, _ = pair_candidate_poses(sc, *state_key(state))
        else:
            return []
        if len(X) == 0:
            return []
        X = X[np.min(separations(sc, X, clear=2.0 * sc.planner.contact_tolerance), axis=1) >= -1e-9]
        X = X[[p == piece for p in pieces_at(sc, self.free, state, X)]] if len(X) else X
        out: list[Pose] = []
        if len(X) == 0:
            return out
        # Spread over the candidates (a random order for samples, along theta for pairs).
        for k in np.unique(np.linspace(0, len(X) - 1, 4 * POOL_SAMPLES).round().astype(int)):
            if realizes(sc, self.world, state, X[k]):
                out.append(X[k].copy())
                if len(out) == POOL_SAMPLES:
                    break
        return out


def piece_order(p: Piece) -> tuple:
    """A total order of pieces by their text (fewer PCs first), independent of hashing."""
    ks = tuple(-1 if k is None else k for k in p.intervals)
    return (len(p.state), tuple(str(pc) for pc in state_key(p.state)), ks)


def _edge_key(p: Piece, q: Piece) -> tuple[Piece, Piece]:
    return (p, q) if piece_order(p) <= piece_order(q) else (q, p)
