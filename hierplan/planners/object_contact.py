"""The object-contact planner: build the object-contact graph (OCG) and search it (paper IV-A).

Nodes of the OCG are geometrically valid contact states of the object, each with a *witness*
pose that realises exactly its principal contacts (PCs) without penetration. Two states are
joined when one contains the other (Xiao and Ji's relation,
:func:`hierplan.contacts.state_contains`): a state is joined to each valid less-constrained
neighbour it contains.

The graph is grown as in the paper: from each *seed* (a most-constrained valid state) every state
it contains is generated (:func:`hierplan.contacts.less_constrained_neighbours`), tested for
validity, discarded if invalid and expanded in turn if valid. All seeds share one memo of
validity (no state is tested twice), so their subgraphs merge into one graph. The start and goal
states (detected at the start and goal poses, which are their witnesses) are added and expanded
too. If start and goal are not connected, more seeds are looked for: after the user's seeds, the
automatic ones (:func:`automatic_seeds`). The path is searched on the piece graph (below) and
:meth:`ObjectContactResult.paths` yields further simple paths, best first, for the backtracking
planner.

**Ranking contact paths** (``search``). The paper's breadth-first search (``bfs``) returns the
path with the fewest transitions. Containment makes neighbours of states that no single motion
joins (from the box pushed into the corner of table and block straight to its side resting on
the block's corner: the table contact must break and the block contact shrink at once), and the
shortest paths use such transitions and measure-zero states (a corner balanced on a corner), so
the object-pose stage fails on them one after the other. The default, ``robust``, is a
least-cost search (:func:`best_first_paths`: Yen's simple paths, costs evaluated lazily) where
an edge costs one transition, plus half the :func:`state_penalty` of each end (vertex-vertex
contacts, states without freedom), plus :data:`UNREALISED_COST` when the edge has no
*transition witness*: a pose of each piece joined by one checked primitive of the object-pose
stage's transition generators (:class:`EdgeWitnesses`,
:class:`~hierplan.planners.object_pose.Transitions`). Witnesses are looked for lazily, only for
edges of the paths the search would give next, and memoised per edge; the graphs keep every
edge for reporting. ``bfs`` keeps the fewest transitions first and breaks ties by the penalties
(scaled by :data:`BFS_TIE_BREAK`).

**Pieces.** Containment compares features, not places: ``(table, e0, e2)`` (standing on the
table top) contains ``(table, v1, v2)`` (a corner on the table's far end) wherever the box
stands, so on the state graph alone the box could "tip over the far end of the table" from a
start on the other side of an obstacle standing on the table. The search therefore runs on a
refinement, the *piece graph*: the contact point of a PC on an obstacle edge stays on that edge,
and cannot cross a part of it covered by another obstacle (the block on the table top), so a PC
on an edge is split by the edge's *free intervals* (:func:`free_intervals`), and a PC on a vertex
of an edge is adjacent only to the intervals that end at that vertex (:func:`piece_contains`).
Each piece has its own witness. ``graph`` stays the paper's state-level OCG; ``path`` is the
sequence of states of the best piece path. Other disconnections of a state's poses (a narrow
passage that blocks a rotation, a free space in two parts) are not detected.

Validity tests, by the number of PCs:

* free state: a sampled pose touching nothing (:func:`sample_free_pose`);
* one PC: random poses that satisfy the PC (the paper's method), drawn in batches of
  :data:`SINGLE_PC_BATCH` with the contact point inside the free intervals of its edge
  (:func:`single_candidate_poses`), screened together for penetration and confirmed with
  :func:`realizes`, until every piece has a witness or :data:`SINGLE_PC_BATCHES` batches are
  spent; a PC on an obstacle feature covered by another obstacle is invalid without a test;
* two PCs: *constructively* (:func:`pair_candidate_poses`). At a fixed orientation ``theta`` the
  positions of the object that satisfy one PC form a segment (vertex-edge, edge-vertex,
  edge-edge) or a point (vertex-vertex), so the poses satisfying both PCs are intersections of
  two segments. ``theta`` runs over a grid when the pair leaves it free, and takes its exact
  values when the pair fixes it. Candidates are screened for penetration with a vectorised
  separating-axis test (:func:`separation_distances`) and confirmed with :func:`realizes`. A
  grid family that no candidate realises gets one IPOPT solve from its least-penetrating
  candidate when that one came within :data:`NEAR_MISS_DEPTH`;
* three or more PCs: every sub-state with one PC fewer must be valid (near a pose of ``k``
  PCs, moving off one contact keeps the others); then the IPOPT program of
  :func:`hierplan.programs.geometric_validity.build_geometric_validity_program` is solved from
  the witnesses of those sub-states.

Every witness passes :func:`realizes` (collision core and contact detection) before it counts.

**Prehensile flag.** With ``scenario.planner.prehensile`` false the free state is never a node:
an object touching nothing can only be held by a grasp, which is not allowed then. A start or
goal pose in the free state is then an invalid start or goal.
"""

from __future__ import annotations

import itertools
import math
import time
import zlib
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import networkx as nx
import numpy as np

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import (
    FREE,
    ContactState,
    PrincipalContact,
    is_normalized,
    less_constrained_neighbours,
    pc_contains,
    state_contains,
    state_key,
    state_to_list,
    state_to_str,
)
from hierplan.geometry import ConvexPolygon, Feature, Pose, wrap_angle
from hierplan.planners.object_pose import Connection, MotionChecker, Transitions, state_freedom
from hierplan.programs.geometric_validity import (
    ValidityChecker,
    edge_edge_orientation,
    fixed_orientation,
    realizes,
    sample_free_pose,
)
from hierplan.scenario import Scenario

STAGE = "object-contact"

SINGLE_PC_BATCH = 500
"""Poses drawn at once for a single-PC state (screened together by the separating-axis test)."""

SINGLE_PC_BATCHES = 8
"""Batches drawn at most per single-PC state, until each of its pieces has a witness."""

SINGLE_PC_CHECKS = 20
"""Collision-free candidates per piece and batch confirmed with :func:`realizes` at most."""

THETA_GRID = 720
"""Orientations (0.5 degree apart) tried for a pair of PCs that leaves ``theta`` free."""

PAIR_CHECKS = 30
"""Collision-free candidate poses of a pair (per piece) confirmed with :func:`realizes` at most."""

NEAR_MISS_DEPTH = 2e-3
"""A grid family whose best candidate penetrates less than this (m) gets one IPOPT solve."""

MAX_SEED_PCS = 3
"""Largest number of PCs combined by the automatic seed search."""

SEARCHES = ("robust", "bfs")
"""How :func:`plan_object_contacts` ranks contact paths (see the module docstring)."""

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


# ----------------------------------------------------------------------------- free intervals


@dataclass(frozen=True)
class FreeIntervals:
    """The parts of each obstacle edge that no other obstacle covers.

    Attributes:
        by_edge: ``(obstacle, edge index) -> ((lo, hi), ...)``, metres along the edge from its
            first vertex, in increasing order.
        lengths: ``(obstacle, edge index) -> edge length``.
        tol: the contact tolerance used.
    """

    by_edge: dict[tuple[str, int], tuple[tuple[float, float], ...]]
    lengths: dict[tuple[str, int], float]
    tol: float
    covered_vertices: frozenset[tuple[str, int]] = frozenset()
    """``(obstacle, vertex index)`` of the vertices another obstacle covers."""

    def touchable(self, pc: PrincipalContact) -> bool:
        """Whether ``pc``'s obstacle feature has a part no other obstacle covers.

        A single-PC state on a feature without one cannot be valid: touching there touches the
        covering obstacle too.
        """
        if pc.fixed.is_edge:
            return bool(self.of(pc.obstacle, pc.fixed.index))
        return (pc.obstacle, pc.fixed.index) not in self.covered_vertices

    def of(self, obstacle: str, edge: int) -> tuple[tuple[float, float], ...]:
        return self.by_edge[(obstacle, edge)]

    def index_at(self, obstacle: str, edge: int, t: np.ndarray) -> np.ndarray:
        """Index of the free interval holding each contact parameter ``t`` (-1 if none)."""
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, -1)
        for k, (lo, hi) in enumerate(self.of(obstacle, edge)):
            out[(t >= lo - self.tol) & (t <= hi + self.tol) & (out < 0)] = k
        return out

    def ends_at_vertex(self, obstacle: str, edge: int, k: int, at_start: bool) -> bool:
        """Whether free interval ``k`` of the edge reaches its first (or last) vertex."""
        lo, hi = self.of(obstacle, edge)[k]
        if at_start:
            return lo <= self.tol
        return hi >= self.lengths[(obstacle, edge)] - self.tol


def _covered_interval(
    a: np.ndarray, b: np.ndarray, other: ConvexPolygon, tol: float
) -> tuple[float, float] | None:
    """The parameters ``t`` in ``[0, 1]`` where ``a + t (b - a)`` is within ``tol`` of ``other``.

    Clips the segment against the half-planes of ``other`` pushed out by ``tol``.
    """
    lo, hi = 0.0, 1.0
    d = b - a
    for n, q in zip(other.normals, other.vertices, strict=True):
        alpha = float(n @ (a - q)) - tol
        beta = float(n @ d)
        if abs(beta) < 1e-15:
            if alpha > 0:
                return None
            continue
        t = -alpha / beta
        if beta > 0:
            hi = min(hi, t)
        else:
            lo = max(lo, t)
        if lo > hi:
            return None
    return lo, hi


def free_intervals(scenario: Scenario) -> FreeIntervals:
    """Splits every obstacle edge into the intervals no other obstacle covers.

    A point of an edge is covered when it lies within the contact tolerance of another obstacle
    (the block standing on the table covers part of the table top). Intervals no longer than
    twice the validity margin (where no contact fits) are dropped. Vertices are covered alike.
    """
    tol = scenario.planner.contact_tolerance
    min_len = 4.0 * tol
    by_edge: dict[tuple[str, int], tuple[tuple[float, float], ...]] = {}
    lengths: dict[tuple[str, int], float] = {}
    for o in scenario.obstacles:
        P = o.polygon
        for j in range(P.n):
            a, b = P.vertices[j], P.vertices[(j + 1) % P.n]
            L = float(P.edge_lengths[j])
            cuts = []
            for other in scenario.obstacles:
                if other.name == o.name:
                    continue
                c = _covered_interval(a, b, other.polygon, tol)
                if c is not None:
                    cuts.append((c[0] * L, c[1] * L))
            free = [(0.0, L)]
            for c0, c1 in sorted(cuts):
                nxt = []
                for lo, hi in free:
                    if c1 <= lo or c0 >= hi:
                        nxt.append((lo, hi))
                        continue
                    if c0 > lo:
                        nxt.append((lo, c0))
                    if c1 < hi:
                        nxt.append((c1, hi))
                free = nxt
            by_edge[(o.name, j)] = tuple((lo, hi) for lo, hi in free if hi - lo > min_len)
            lengths[(o.name, j)] = L
    covered = frozenset(
        (o.name, j)
        for o in scenario.obstacles
        for j, q in enumerate(o.polygon.vertices)
        if any(
            other.name != o.name and _covered_interval(q, q, other.polygon, tol) is not None
            for other in scenario.obstacles
        )
    )
    return FreeIntervals(by_edge, lengths, tol, covered)


# ------------------------------------------------------------------------------------ pieces


@dataclass(frozen=True)
class Piece:
    """A contact state restricted to one free interval per PC on a split obstacle edge.

    Attributes:
        state: the contact state.
        intervals: aligned with ``state_key(state)``: the free-interval index of each PC whose
            obstacle edge has more than one free interval, ``None`` for the others.
    """

    state: ContactState
    intervals: tuple[int | None, ...] = ()

    def __str__(self) -> str:
        if not self.state:
            return "free"
        parts = []
        for pc, k in zip(state_key(self.state), self.intervals, strict=True):
            parts.append(str(pc) if k is None else f"{pc}#{k}")
        return "{" + ", ".join(parts) + "}"

    def sort_key(self) -> tuple:
        return (*_order_key(self.state), tuple(-1 if k is None else k for k in self.intervals))


def _contact_parameter(scenario: Scenario, pc: PrincipalContact, X: np.ndarray) -> np.ndarray:
    """Where ``pc``'s contact lies along its obstacle edge at poses ``X`` (m from the edge start).

    For an object vertex, its projection on the edge; for an object edge, the middle of its
    overlap with the obstacle edge.
    """
    X = np.atleast_2d(X)
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    j = pc.fixed.index
    a = obs.vertices[j]
    u = obs.edge_vectors[j] / obs.edge_lengths[j]

    def world(i: int) -> np.ndarray:
        return X[:, :2] + _rotate(X[:, 2], poly.vertices[i])

    if pc.object.is_vertex:
        return (world(pc.object.index) - a) @ u
    i0, i1 = poly.edge_endpoints(pc.object.index)
    t0, t1 = (world(i0) - a) @ u, (world(i1) - a) @ u
    L = float(obs.edge_lengths[j])
    lo = np.clip(np.minimum(t0, t1), 0.0, L)
    hi = np.clip(np.maximum(t0, t1), 0.0, L)
    return 0.5 * (lo + hi)


def _split(free: FreeIntervals, pc: PrincipalContact) -> bool:
    return pc.fixed.is_edge and len(free.of(pc.obstacle, pc.fixed.index)) > 1


def pieces_at(
    scenario: Scenario, free: FreeIntervals, state: ContactState, X: np.ndarray
) -> list[Piece | None]:
    """The piece of ``state`` each pose ``X[k]`` lies in (``None`` if a contact is covered)."""
    X = np.atleast_2d(X)
    cols = []
    for pc in state_key(state):
        if _split(free, pc):
            t = _contact_parameter(scenario, pc, X)
            cols.append(free.index_at(pc.obstacle, pc.fixed.index, t))
        else:
            cols.append(np.full(len(X), -2))
    out: list[Piece | None] = []
    for k in range(len(X)):
        ids = [int(c[k]) for c in cols]
        if any(i == -1 for i in ids):
            out.append(None)
        else:
            out.append(Piece(state, tuple(None if i == -2 else i for i in ids)))
    return out


def piece_contains(p1: Piece, p2: Piece, scenario: Scenario, free: FreeIntervals) -> bool:
    """Whether piece ``p1`` contains piece ``p2``.

    True iff ``p1.state`` contains ``p2.state`` and the contacts can pass from one to the other
    without crossing a covered part of an edge: a PC kept, or replaced by one on the same
    obstacle edge, stays in its free interval; a PC on an edge replaced by one on a vertex of
    that edge needs its free interval to reach that vertex.
    """
    poly = scenario.object.polygon
    polys = scenario.obstacle_polygons
    s1, s2 = p1.state, p2.state
    if not state_contains(s1, s2, poly, polys):
        return False
    k1 = dict(zip(state_key(s1), p1.intervals, strict=True))
    for z2, i2 in zip(state_key(s2), p2.intervals, strict=True):
        if z2 in k1:
            if k1[z2] != i2:
                return False
            continue
        (z1,) = [z for z in s1 if pc_contains(z, z2, poly, polys)]
        if not z1.fixed.is_edge:
            continue
        i1 = k1[z1]
        if z2.fixed == z1.fixed:
            if i1 != i2:
                return False
            continue
        # z2 touches a vertex of z1's edge: z1's interval must reach it.
        edge = z1.fixed.index
        start = z2.fixed.index == polys[z1.obstacle].edge_endpoints(edge)[0]
        if not free.ends_at_vertex(z1.obstacle, edge, 0 if i1 is None else i1, start):
            return False
    return True


# ------------------------------------------------------------------------ result and status


class OCGStatus(Enum):
    """Outcome of the object-contact planner."""

    FOUND = "found"
    NO_PATH = "no_path"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    TIMEOUT = "timeout"


@dataclass
class SeedSearch:
    """Counts and cost of the automatic seed search.

    Attributes:
        seeds: the maximal valid combinations found.
        candidates: PC combinations considered, by number of PCs (before any prefilter).
        tested: combinations tested for validity, by number of PCs.
        valid: combinations found valid, by number of PCs.
        programs_solved: IPOPT solves spent by the search.
        time_s: its wall-clock time.
    """

    seeds: list[ContactState]
    candidates: dict[int, int]
    tested: dict[int, int]
    valid: dict[int, int]
    programs_solved: int
    time_s: float


@dataclass
class ObjectContactResult:
    """What :func:`plan_object_contacts` found. Truthy iff ``status`` is ``FOUND``.

    Attributes:
        status: the outcome.
        reason: why no path was found (empty when found).
        graph: the OCG (paper): nodes are contact states with the attribute ``witness``.
        piece_graph: its refinement by free intervals, searched for the path (module doc);
            nodes are :class:`Piece` with the attribute ``witness``.
        path: contact states from the start state to the goal state (empty if none).
        path_pieces: the pieces of the path.
        witness: a pose realising each state of ``graph``; for the states of ``path``, the
            witness of their piece on the path.
        start_state: the contact state detected at the start pose.
        goal_state: the contact state detected at the goal pose.
        start_piece: the piece holding the start pose (``None`` if the start is invalid).
        goal_piece: the piece holding the goal pose.
        seeds: the seeds grown, in order.
        seed_source: ``"user"``, ``"automatic"`` or ``"user+automatic"``.
        states_generated: distinct states whose validity was decided (start and goal included).
        states_valid: those found valid.
        programs_solved: IPOPT solves spent.
        time_s: wall-clock time of the whole call.
        seed_search: counts and cost of the automatic seed search (``None`` if not run).
        stage: ``"object-contact"``.
        search: ``"robust"`` or ``"bfs"``, how paths are ranked (module docstring).
        path_cost: the cost of :attr:`path` in that ranking.
        path_transitions: for ``robust``, the transition witness of each edge of the path (a
            checked primitive from a pose of one piece to a pose of the next; ``None`` for an
            edge without one); empty for ``bfs``.
        transitions: the memo of transition witnesses (``None`` for ``bfs``).
    """

    status: OCGStatus
    reason: str
    graph: nx.Graph
    piece_graph: nx.Graph
    path: list[ContactState]
    path_pieces: list[Piece]
    witness: dict[ContactState, Pose]
    start_state: ContactState
    goal_state: ContactState
    start_piece: Piece | None = None
    goal_piece: Piece | None = None
    seeds: list[ContactState] = field(default_factory=list)
    seed_source: str = ""
    states_generated: int = 0
    states_valid: int = 0
    programs_solved: int = 0
    time_s: float = 0.0
    seed_search: SeedSearch | None = None
    stage: str = STAGE
    search: str = "robust"
    path_cost: float = 0.0
    path_transitions: list[Connection | None] = field(default_factory=list)
    transitions: EdgeWitnesses | None = None

    def __bool__(self) -> bool:
        return self.status is OCGStatus.FOUND

    def edge_cost(self, p: Piece, q: Piece, decide: bool = True) -> float:
        """The cost of the piece-graph edge ``p - q`` in this result's ranking.

        One transition plus half the :func:`state_penalty` of each end (so a path pays each
        inner state's penalty once); ``bfs`` scales the penalties by :data:`BFS_TIE_BREAK`;
        ``robust`` adds :data:`UNREALISED_COST` when the edge has no transition witness,
        deciding that first when ``decide`` (otherwise an undecided edge counts as realised).
        """
        scale = BFS_TIE_BREAK if self.search == "bfs" else 1.0
        c = 1.0 + 0.5 * scale * (state_penalty(p.state) + state_penalty(q.state))
        if self.transitions is None:
            return c
        known = self.transitions.known(p, q)
        if known is None and decide:
            known = self.transitions.find(p, q) is not None
        return c if known is None or known else c + UNREALISED_COST

    def paths(
        self,
        banned_prefixes: set[tuple[ContactState, ...]] | None = None,
        banned_pairs: set[frozenset[ContactState]] | None = None,
        expired: Callable[[], bool] | None = None,
    ) -> Iterator[list[ContactState]]:
        """Simple paths of states from start to goal, best first, each sequence once.

        The first is :attr:`path`; the others follow in order of :meth:`edge_cost` summed
        over the piece graph (:func:`best_first_paths`; for ``bfs``, fewest transitions
        first). ``banned_prefixes`` (tuples of states) and ``banned_pairs`` (unordered pairs
        of states) are read as the iteration goes: no path begins with a banned prefix or
        joins a banned pair, so a caller that finds a transition unrealisable can add it and
        the next paths avoid it. Stops when ``expired()`` is true; nothing is yielded when no
        path exists.
        """
        for pieces in self.piece_paths(banned_prefixes, banned_pairs, expired):
            yield [p.state for p in pieces]

    def piece_paths(
        self,
        banned_prefixes: set[tuple[ContactState, ...]] | None = None,
        banned_pairs: set[frozenset[ContactState]] | None = None,
        expired: Callable[[], bool] | None = None,
    ) -> Iterator[list[Piece]]:
        """Like :meth:`paths`, with the pieces (one per distinct sequence of states)."""
        if self.start_piece is None or self.goal_piece is None or not self.path:
            return
        yield from _ranked_piece_paths(self, banned_prefixes, banned_pairs, expired)

    def to_json(self) -> dict:
        """A JSON-ready dict: states (text, PCs, witness), edges, path, seeds and counts."""
        nodes = sorted(self.graph.nodes, key=_order_key)
        index = {s: k for k, s in enumerate(nodes)}
        return {
            "stage": self.stage,
            "status": self.status.value,
            "reason": self.reason,
            "start_state": state_to_str(self.start_state),
            "goal_state": state_to_str(self.goal_state),
            "states": [
                {
                    "id": index[s],
                    "text": state_to_str(s),
                    "pcs": state_to_list(s),
                    "witness": [float(v) for v in self.witness[s]],
                    "pieces": [
                        {
                            "text": str(p),
                            "witness": [float(v) for v in self.piece_graph.nodes[p]["witness"]],
                        }
                        for p in sorted(
                            (q for q in self.piece_graph.nodes if q.state == s),
                            key=Piece.sort_key,
                        )
                    ],
                }
                for s in nodes
            ],
            "edges": sorted(sorted((index[a], index[b])) for a, b in self.graph.edges),
            "path": [index[s] for s in self.path],
            "path_text": [state_to_str(s) for s in self.path],
            "path_pieces": [str(p) for p in self.path_pieces],
            "seeds": [state_to_str(s) for s in self.seeds],
            "seed_source": self.seed_source,
            "search": self.search,
            "path_cost": self.path_cost,
            "path_transitions": [
                None
                if c is None
                else {
                    "kind": c.kind,
                    "primitives": [p.type for p in c.primitives],
                    "from": [float(v) for v in c.primitives[0].X0],
                    "to": [float(v) for v in c.primitives[-1].X1],
                }
                for c in self.path_transitions
            ],
            "counts": {
                "states_generated": self.states_generated,
                "states_valid": self.states_valid,
                "programs_solved": self.programs_solved,
                "states": self.graph.number_of_nodes(),
                "edges": self.graph.number_of_edges(),
                "pieces": self.piece_graph.number_of_nodes(),
                "piece_edges": self.piece_graph.number_of_edges(),
                "edges_checked": 0 if self.transitions is None else self.transitions.checked,
                "edges_witnessed": 0 if self.transitions is None else self.transitions.found,
            },
            "time_s": self.time_s,
        }


class _TimeoutError(Exception):
    """The time budget ran out (internal; turned into a TIMEOUT result)."""


def _ranked_piece_paths(
    r: ObjectContactResult,
    banned_prefixes: set[tuple[ContactState, ...]] | None,
    banned_pairs: set[frozenset[ContactState]] | None,
    expired: Callable[[], bool] | None,
) -> Iterator[list[Piece]]:
    """The piece paths of :meth:`ObjectContactResult.piece_paths`."""
    prefixes = set() if banned_prefixes is None else banned_prefixes
    pairs = set() if banned_pairs is None else banned_pairs

    def banned(path: tuple[Piece, ...]) -> bool:
        states = tuple(p.state for p in path)
        if prefixes and any(states[:k] in prefixes for k in range(2, len(states) + 1)):
            return True
        return bool(pairs) and any(
            frozenset(e) in pairs for e in zip(states[:-1], states[1:], strict=True)
        )

    start = r.start_piece

    def hidden(p: Piece, q: Piece) -> bool:
        # a banned pair, or a banned two-state prefix on an edge at the start (a simple path
        # uses an edge at its start only as its first edge)
        if pairs and frozenset((p.state, q.state)) in pairs:
            return True
        if prefixes and (p == start or q == start):
            other = q if p == start else p
            return (start.state, other.state) in prefixes
        return False

    seen: set[tuple[ContactState, ...]] = set()
    for pieces, _ in best_first_paths(
        r.piece_graph,
        r.start_piece,
        r.goal_piece,
        lambda p, q: r.edge_cost(p, q, decide=False),
        r.edge_cost,
        banned=banned,
        order=piece_order,
        expired=expired,
        hidden=hidden,
        bans=lambda: (len(prefixes), len(pairs)),
    ):
        key = tuple(p.state for p in pieces)
        if key not in seen:
            seen.add(key)
            yield pieces


def _order_key(state: ContactState) -> tuple:
    """A total order of states that does not depend on hashing: fewer PCs first."""
    return (len(state), state_key(state))


# ------------------------------------------------------------- constructive pair witnesses


def _rotate(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(theta_k) v`` for each ``theta_k``: shape ``(K, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def pc_locus(
    scenario: Scenario, pc: PrincipalContact, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The positions ``p`` of the object origin that satisfy ``pc`` at each orientation.

    At orientation ``theta`` (``R = R(theta)``, object vertices ``v``, obstacle vertices ``q``,
    obstacle edge ``e_j`` from ``a`` with unit direction ``u`` and length ``L_j``) the locus is
    the segment ``[A, B]``:

    * vertex-edge ``(v_i, e_j)``: ``A = a - R v_i``, ``B = a + L_j u - R v_i``;
    * edge-vertex ``(e_i, v_j)``: ``A = q_j - R v_i``, ``B = q_j - R v_{i+1}``;
    * edge-edge ``(e_i, e_j)`` (only at its own ``theta``): ``A = a - R v_i``,
      ``B = a + (L_i + L_j) u - R v_i`` (the edges overlap in between);
    * vertex-vertex ``(v_i, v_j)``: the point ``A = B = q_j - R v_i``.

    Args:
        scenario: the scenario.
        pc: the principal contact.
        theta: ``(K,)`` orientations.

    Returns:
        ``(A, B)``, each ``(K, 2)``.
    """
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    i, j = pc.object.index, pc.fixed.index
    theta = np.asarray(theta, dtype=float)
    if pc.kind == "vertex-edge":
        r = _rotate(theta, poly.vertices[i])
        return obs.vertices[j] - r, obs.vertices[(j + 1) % obs.n] - r
    if pc.kind == "edge-vertex":
        q = obs.vertices[j]
        A = q - _rotate(theta, poly.vertices[i])
        return A, q - _rotate(theta, poly.vertices[(i + 1) % poly.n])
    if pc.kind == "edge-edge":
        a = obs.vertices[j]
        u = obs.edge_vectors[j] / obs.edge_lengths[j]
        r = _rotate(theta, poly.vertices[i])
        return a - r, a + (obs.edge_lengths[j] + poly.edge_lengths[i]) * u - r
    A = obs.vertices[j] - _rotate(theta, poly.vertices[i])
    return A, A.copy()


def _solve_trig(a: float, b: float, e: float) -> list[float]:
    """Roots of ``a cos(theta) + b sin(theta) + e = 0`` in ``[-pi, pi)``.

    >>> [round(t, 6) for t in _solve_trig(1.0, 0.0, 0.0)]
    [1.570796, -1.570796]
    >>> _solve_trig(1.0, 0.0, 2.0)
    []
    """
    r = math.hypot(a, b)
    if r < 1e-12 or abs(e) > r * (1 + 1e-12):
        return []
    g = math.acos(max(-1.0, min(1.0, -e / r)))
    base = math.atan2(b, a)
    roots = [float(wrap_angle(base + g)), float(wrap_angle(base - g))]
    return roots[:1] if abs(g) < 1e-12 else roots


def pair_orientations(
    scenario: Scenario, z1: PrincipalContact, z2: PrincipalContact, grid: int = THETA_GRID
) -> tuple[np.ndarray, bool]:
    """Orientations at which to look for poses satisfying both ``z1`` and ``z2``.

    An edge-edge PC fixes ``theta`` (two must agree). When one locus is a point (vertex-vertex)
    or both loci stay parallel for every ``theta``, the pair holds only where the point lies on
    the other locus's line, or the two lines coincide: with the loci of :func:`pc_locus` this is
    ``f(theta) = cross(B1 - A1, A2 - A1) = 0`` (or with the roles swapped), and ``f`` has the
    form ``a cos(theta) + b sin(theta) + e`` since every locus end is a constant plus ``R(theta)``
    times a constant and a constant direction meets a rotating one; ``a, b, e`` come from
    ``f(0), f(pi/2), f(pi)`` (and the form is checked at two more angles). Two vertex-vertex
    PCs need equal distances between their vertices. Otherwise the pair leaves a one-parameter
    family: ``grid`` orientations evenly spaced over a turn.

    Returns:
        ``(theta, exact)``: the orientations, and whether they are exact rather than a grid.
    """
    grid_th = np.linspace(-math.pi, math.pi, grid, endpoint=False)
    ee = [z for z in (z1, z2) if z.kind == "edge-edge"]
    if ee:
        ths = [edge_edge_orientation(scenario, z) for z in ee]
        if len(ths) == 2 and abs(float(wrap_angle(ths[0] - ths[1]))) > 1e-9:
            return np.zeros(0), True
        return np.array([float(wrap_angle(ths[0]))]), True
    if z1.kind == "vertex-vertex" and z2.kind == "vertex-vertex":
        poly = scenario.object.polygon
        w = poly.vertices[z2.object.index] - poly.vertices[z1.object.index]
        d = (
            scenario.obstacle(z2.obstacle).polygon.vertices[z2.fixed.index]
            - scenario.obstacle(z1.obstacle).polygon.vertices[z1.fixed.index]
        )
        tol = scenario.planner.contact_tolerance
        rw, rd = float(np.hypot(*w)), float(np.hypot(*d))
        if rw < 1e-12 or abs(rw - rd) > tol:
            return np.zeros(0), True
        return np.array([float(wrap_angle(math.atan2(d[1], d[0]) - math.atan2(w[1], w[0])))]), True
    probe = np.array([0.0, 0.5 * math.pi, math.pi, 1.0, 2.0])
    A1, B1 = pc_locus(scenario, z1, probe)
    A2, B2 = pc_locus(scenario, z2, probe)
    d1, d2 = B1 - A1, B2 - A2
    point1 = z1.kind == "vertex-vertex"
    point2 = z2.kind == "vertex-vertex"
    size = 1.0 + float(np.max(np.sum(d1 * d1 + d2 * d2, axis=1)))
    parallel = bool(np.all(np.abs(_cross(d1, d2)) <= 1e-12 * size))
    if not (point1 or point2 or parallel):
        return grid_th, False
    f = _cross(d2, A1 - A2) if point1 else _cross(d1, A2 - A1)
    a, b, e = 0.5 * (f[0] - f[2]), f[1] - 0.5 * (f[0] + f[2]), 0.5 * (f[0] + f[2])
    check = a * np.cos(probe[3:]) + b * np.sin(probe[3:]) + e
    scale = 1.0 + abs(a) + abs(b) + abs(e)
    if np.max(np.abs(check - f[3:])) > 1e-9 * scale:  # not of the trigonometric form
        return grid_th, False
    if max(abs(a), abs(b)) <= 1e-12 * scale:  # f is constant: holds for every theta or none
        return (grid_th, False) if abs(e) <= 1e-12 * scale else (np.zeros(0), True)
    return np.array(_solve_trig(a, b, e)), True


def _common_points(
    A1: np.ndarray, B1: np.ndarray, A2: np.ndarray, B2: np.ndarray, eps: float, n_overlap: int
) -> tuple[np.ndarray, np.ndarray]:
    """Points common to segments ``[A1_k, B1_k]`` and ``[A2_k, B2_k]``.

    Crossing segments give their crossing; collinear overlapping ones ``n_overlap`` points spread
    over the overlap; a point (zero-length segment) counts if within ``eps`` of the other segment.

    Returns:
        ``(k, P)``: the index of the segment pair of each point, and the points ``(N, 2)``.
    """
    d1, d2 = B1 - A1, B2 - A2
    den = _cross(d1, d2)
    w = A2 - A1
    lengths = np.sqrt(np.sum(d1 * d1, axis=1) * np.sum(d2 * d2, axis=1))
    ok = np.abs(den) > 1e-12 * np.maximum(lengths, 1e-300)
    safe = np.where(ok, den, 1.0)
    l1 = _cross(w, d2) / safe
    l2 = _cross(w, d1) / safe
    s = 1e-12
    good = ok & (l1 >= -s) & (l1 <= 1 + s) & (l2 >= -s) & (l2 <= 1 + s)
    ks = [np.nonzero(good)[0]]
    pts = [A1[good] + l1[good, None] * d1[good]]
    # A point locus (vertex-vertex) against the other locus, vectorised.
    sq1, sq2 = np.sum(d1 * d1, axis=1), np.sum(d2 * d2, axis=1)
    for P, A, d, sq, is_point in ((A1, A2, d2, sq2, sq1 < 1e-24), (A2, A1, d1, sq1, sq2 < 1e-24)):
        sel = ~ok & is_point
        if sel.any():
            t = np.clip(
                np.sum((P[sel] - A[sel]) * d[sel], axis=1) / np.maximum(sq[sel], 1e-300), 0, 1
            )
            near = np.hypot(*(A[sel] + t[:, None] * d[sel] - P[sel]).T) <= eps
            ks.append(np.nonzero(sel)[0][near])
            pts.append(P[sel][near])
        ok = ok | sel
    for k in np.nonzero(~ok)[0]:
        P = _parallel_common_points(A1[k], B1[k], A2[k], B2[k], eps, n_overlap)
        if len(P):
            ks.append(np.full(len(P), k))
            pts.append(P)
    return np.concatenate(ks), np.concatenate(pts)


def _parallel_common_points(
    A1: np.ndarray, B1: np.ndarray, A2: np.ndarray, B2: np.ndarray, eps: float, n_overlap: int
) -> np.ndarray:
    d1, d2 = B1 - A1, B2 - A2
    L1, L2 = float(d1 @ d1), float(d2 @ d2)
    none = np.zeros((0, 2))
    if L1 < 1e-24 and L2 < 1e-24:
        return A1[None] if float(np.hypot(*(A1 - A2))) <= eps else none
    if L1 < 1e-24 or L2 < 1e-24:
        P, A, d, L = (A1, A2, d2, L2) if L1 < 1e-24 else (A2, A1, d1, L1)
        t = min(1.0, max(0.0, float((P - A) @ d) / L))
        return P[None] if float(np.hypot(*(A + t * d - P))) <= eps else none
    if abs(float(_cross(d1, A2 - A1))) / math.sqrt(L1) > eps:
        return none
    t0, t1 = float((A2 - A1) @ d1) / L1, float((B2 - A1) @ d1) / L1
    lo, hi = max(0.0, min(t0, t1)), min(1.0, max(t0, t1))
    if lo > hi:
        return none
    ts = np.linspace(lo, hi, n_overlap + 2)[1:-1] if hi - lo > 1e-12 else np.array([lo])
    return A1[None] + ts[:, None] * d1[None]


def pair_candidate_poses(
    scenario: Scenario,
    z1: PrincipalContact,
    z2: PrincipalContact,
    grid: int = THETA_GRID,
    n_overlap: int = 9,
) -> tuple[np.ndarray, bool]:
    """Poses at which both PCs hold exactly (not yet checked for anything else).

    One pose per orientation of :func:`pair_orientations` at which the two loci cross, or
    ``n_overlap`` poses spread over an overlap of collinear loci.

    Returns:
        ``(X, exact)``: the poses ``(k, 3)``, and whether the orientations are exact (the pair
        fixes them) rather than a grid over a one-parameter family.
    """
    th, exact = pair_orientations(scenario, z1, z2, grid)
    if len(th) == 0:
        return np.zeros((0, 3)), exact
    A1, B1 = pc_locus(scenario, z1, th)
    A2, B2 = pc_locus(scenario, z2, th)
    k, P = _common_points(A1, B1, A2, B2, 1e-9, n_overlap)
    return np.column_stack([P, wrap_angle(th[k])]), exact


def separation_distances(
    object_polygon: ConvexPolygon, X: np.ndarray, obstacle: ConvexPolygon
) -> np.ndarray:
    """Separating-axis separation of the object at each pose ``X[k]`` from ``obstacle``.

    The largest, over the edge normals of both polygons, of the gap between their projections:
    positive when apart (at most the distance), ``-depth`` when they overlap.

    >>> sq = ConvexPolygon(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))
    >>> separation_distances(sq, np.array([[3.0, 0.0, 0.0], [1.5, 0.0, 0.0]]), sq).tolist()
    [1.0, -0.5]
    """
    X = np.atleast_2d(X)
    c, s = np.cos(X[:, 2])[:, None], np.sin(X[:, 2])[:, None]
    v = object_polygon.vertices
    nv = object_polygon.normals
    Vx = c * v[:, 0] - s * v[:, 1] + X[:, 0, None]  # (K, n) world vertices
    Vy = s * v[:, 0] + c * v[:, 1] + X[:, 1, None]
    Nx = c * nv[:, 0] - s * nv[:, 1]  # (K, n) world normals
    Ny = s * nv[:, 0] + c * nv[:, 1]
    Q = obstacle.vertices
    No = obstacle.normals
    # Along obstacle normal j: min over object vertices of n_j . (v - q_j).
    proj = Vx[:, :, None] * No[:, 0] + Vy[:, :, None] * No[:, 1]  # (K, n, m)
    sep_o = np.min(proj, axis=1) - np.sum(No * Q, axis=1)
    # Along object normal i: min over obstacle vertices of N_i . (q - v_i).
    projq = Nx[:, :, None] * Q[:, 0] + Ny[:, :, None] * Q[:, 1]  # (K, n, m)
    sep_v = np.min(projq, axis=2) - (Nx * Vx + Ny * Vy)
    return np.maximum(np.max(sep_o, axis=1), np.max(sep_v, axis=1))


def separations(scenario: Scenario, X: np.ndarray, clear: float = 0.0) -> np.ndarray:
    """``(K, obstacles)``: :func:`separation_distances` from each obstacle (scenario order).

    Where the bounding circles of the object and an obstacle are more than ``clear`` apart, the
    gap between the circles (a lower bound of the separation) stands in for it.
    """
    X = np.atleast_2d(X)
    poly = scenario.object.polygon
    out = np.empty((len(X), len(scenario.obstacles)))
    for j, o in enumerate(scenario.obstacles):
        c = o.polygon.centroid
        r = float(np.max(np.hypot(*(o.polygon.vertices - c).T)))
        gap = np.hypot(X[:, 0] - c[0], X[:, 1] - c[1]) - poly.radius - r
        near = gap <= clear
        out[:, j] = gap
        if near.any():
            out[near, j] = separation_distances(poly, X[near], o.polygon)
    return out


def penetration_depths(scenario: Scenario, X: np.ndarray) -> np.ndarray:
    """Deepest penetration (m, >= 0) of the object into any obstacle at each pose ``X[k]``."""
    return np.maximum(0.0, -np.min(separations(scenario, X), axis=1))


def single_candidate_poses(
    scenario: Scenario, free: FreeIntervals, pc: PrincipalContact, rng: np.random.Generator, k: int
) -> np.ndarray:
    """``k`` random poses ``(k, 3)`` that satisfy the single PC ``pc`` exactly.

    ``theta`` is uniform over a turn (fixed for edge-edge); the contact point is uniform over
    the free intervals of the obstacle edge (vertex-edge), over the overlap (edge-edge) or over
    the object edge (edge-vertex), a margin of twice the contact tolerance from every end; a
    vertex-vertex PC leaves only ``theta``. Positions come from :func:`pc_locus`.
    """
    m = 2.0 * scenario.planner.contact_tolerance
    if pc.kind == "edge-edge":
        th = np.full(k, edge_edge_orientation(scenario, pc))
    else:
        th = rng.uniform(-math.pi, math.pi, k)
    A, B = pc_locus(scenario, pc, th)
    if pc.kind == "vertex-vertex":
        lam = np.zeros(k)
    elif pc.kind == "vertex-edge":
        spans = [
            (lo + m, hi - m) for lo, hi in free.of(pc.obstacle, pc.fixed.index) if hi - lo > 2 * m
        ]
        if not spans:
            return np.zeros((0, 3))
        widths = np.array([hi - lo for lo, hi in spans])
        which = rng.choice(len(spans), size=k, p=widths / widths.sum())
        lo = np.array([spans[w][0] for w in which])
        t = lo + rng.uniform(0.0, 1.0, k) * widths[which]
        lam = t / float(scenario.obstacle(pc.obstacle).polygon.edge_lengths[pc.fixed.index])
    else:
        L = float(np.hypot(*(B[0] - A[0])))
        if L <= 2 * m:
            return np.zeros((0, 3))
        lam = rng.uniform(m / L, 1.0 - m / L, k)
    P = A + lam[:, None] * (B - A)
    return np.column_stack([P, wrap_angle(th)])


# ----------------------------------------------------------------------- validity and memo


class StateValidity:
    """Decides and remembers the pieces of contact states; no state is tested twice.

    A state is valid iff it has at least one piece; each piece keeps a witness pose.

    Args:
        scenario: the scenario.
        checker: the IPOPT validity checker (its collision world is reused).
        rng: the generator of every random choice.
        deadline: ``time.perf_counter()`` value after which a new test raises the timeout.
    """

    def __init__(
        self,
        scenario: Scenario,
        checker: ValidityChecker,
        rng: np.random.Generator,
        deadline: float = math.inf,
    ) -> None:
        self.scenario = scenario
        self.checker = checker
        self.world = checker.world
        self.rng = rng
        self.deadline = deadline
        self.free = free_intervals(scenario)
        self.memo: dict[ContactState, dict[Piece, Pose]] = {}
        self._programs0 = checker.programs_solved

    @property
    def programs_solved(self) -> int:
        """IPOPT solves spent through this memo's checker since it was made."""
        return self.checker.programs_solved - self._programs0

    @property
    def generated(self) -> int:
        return len(self.memo)

    @property
    def valid(self) -> int:
        return sum(bool(p) for p in self.memo.values())

    def pieces(self, state: ContactState) -> dict[Piece, Pose]:
        """The valid pieces of ``state`` with their witnesses, testing it first if it is new."""
        if state in self.memo:
            return self.memo[state]
        if time.perf_counter() > self.deadline:
            raise _TimeoutError
        found = self._test(state)
        self.memo[state] = {
            p: np.array([X[0], X[1], float(wrap_angle(X[2]))])
            for p, X in sorted(found.items(), key=lambda kv: kv[0].sort_key())
        }
        return self.memo[state]

    def is_valid(self, state: ContactState) -> bool:
        return bool(self.pieces(state))

    def give(self, state: ContactState, X_WO: Pose) -> Piece | None:
        """Makes ``X_WO`` (the start or goal pose) the witness of its piece of ``state``."""
        pieces = self.pieces(state)
        (piece,) = pieces_at(self.scenario, self.free, state, np.asarray(X_WO, dtype=float))
        if piece is None:
            return None
        pieces[piece] = np.asarray(X_WO, dtype=float).copy()
        self.memo[state] = dict(sorted(pieces.items(), key=lambda kv: kv[0].sort_key()))
        return piece

    # -- the tests
    def _test(self, state: ContactState) -> dict[Piece, Pose]:
        sc = self.scenario
        if not is_normalized(state, sc.object.polygon, sc.obstacle_polygons):
            return {}
        try:
            fixed_orientation(sc, state, 0.0)
        except ValueError:
            return {}
        if not state:
            X = sample_free_pose(sc, self.world, self.rng)
            return {} if X is None else {Piece(FREE, ()): X}
        if len(state) == 1:
            return self._test_single(state)
        if len(state) == 2:
            return self._test_pair(state)
        return self._test_many(state)

    def _confirm(
        self, state: ContactState, X: np.ndarray, found: dict[Piece, Pose], cap: int
    ) -> np.ndarray:
        """Adds to ``found`` a confirmed witness for each new piece among the poses ``X``.

        Penetrating poses are dropped (separating-axis test); the others are tried with
        :func:`realizes`, those clear of every obstacle without a PC first, at most ``cap`` per
        piece. Returns the separations ``(K, obstacles)``.
        """
        sc = self.scenario
        sep = separations(sc, X, clear=2.0 * sc.planner.contact_tolerance)
        ok = np.min(sep, axis=1) >= -1e-9
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            return sep
        touched = [o.name in {z.obstacle for z in state} for o in sc.obstacles]
        others = sep[np.ix_(idx, [not t for t in touched])]
        clear = (
            np.all(others > sc.planner.contact_tolerance, axis=1)
            if others.size
            else np.ones(len(idx), bool)
        )
        order = np.concatenate(
            [self.rng.permutation(idx[clear]), self.rng.permutation(idx[~clear])]
        )
        buckets: dict[Piece, list[int]] = {}
        for k, piece in zip(order, pieces_at(sc, self.free, state, X[order]), strict=True):
            if piece is not None and piece not in found:
                buckets.setdefault(piece, []).append(int(k))
        for piece in sorted(buckets, key=Piece.sort_key):
            for k in buckets[piece][:cap]:
                if realizes(sc, self.world, state, X[k]):
                    found[piece] = X[k]
                    break
        return sep

    def _test_single(self, state: ContactState) -> dict[Piece, Pose]:
        (pc,) = state
        if not self.free.touchable(pc):
            return {}
        wanted = len(self.free.of(pc.obstacle, pc.fixed.index)) if _split(self.free, pc) else 1
        found: dict[Piece, Pose] = {}
        for _ in range(SINGLE_PC_BATCHES):
            X = single_candidate_poses(self.scenario, self.free, pc, self.rng, SINGLE_PC_BATCH)
            if len(X) == 0:
                break
            self._confirm(state, X, found, SINGLE_PC_CHECKS)
            if len(found) == wanted:
                break
        return found

    def _test_pair(self, state: ContactState) -> dict[Piece, Pose]:
        z1, z2 = state_key(state)
        X, exact = pair_candidate_poses(self.scenario, z1, z2)
        if len(X) == 0:
            return {}
        found: dict[Piece, Pose] = {}
        sep = self._confirm(state, X, found, PAIR_CHECKS)
        if found or exact:
            return found
        depth = np.maximum(0.0, -np.min(sep, axis=1))
        best = int(np.argmin(depth))
        if depth[best] > 1e-9 and depth[best] < NEAR_MISS_DEPTH:
            return self._from_ipopt(state, [X[best]])
        return {}

    def _from_ipopt(self, state: ContactState, starts: Iterable[Pose]) -> dict[Piece, Pose]:
        for X0 in starts:
            X = self.checker.solve_from(state, X0)
            if X is not None:
                (piece,) = pieces_at(self.scenario, self.free, state, X)
                if piece is not None:
                    return {piece: X}
        return {}

    def _test_many(self, state: ContactState) -> dict[Piece, Pose]:
        # Near a pose of k PCs, moving off one contact keeps the other k - 1 (generically), so
        # every (k - 1)-subset must be valid; their witnesses are the starts of IPOPT.
        subs = [self.pieces(state - {pc}) for pc in state_key(state)]
        if not all(subs):
            return {}
        return self._from_ipopt(state, [X for ps in subs for X in ps.values()])


# ------------------------------------------------------------------------ automatic seeds


def _feature_points(poly: ConvexPolygon, f: Feature) -> np.ndarray:
    return poly.vertices[list(poly.feature_vertices(f))]


def _point_feature_distance(p: np.ndarray, S: np.ndarray) -> float:
    if len(S) == 1:
        return float(np.hypot(*(p - S[0])))
    a, b = S
    ab = b - a
    t = min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
    return float(np.hypot(*(p - (a + t * ab))))


def feature_distance_range(P: np.ndarray, Q: np.ndarray) -> tuple[float, float]:
    """Smallest and largest distance between a point of feature ``P`` and a point of ``Q``.

    A feature is given by its vertices: one row for a vertex, two for an edge.

    >>> feature_distance_range(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.5, 1.0]]))
    (1.0, 1.118033988749895)
    """
    dmax = max(float(np.hypot(*(p - q))) for p in P for q in Q)
    dmin = min(
        [_point_feature_distance(p, Q) for p in P] + [_point_feature_distance(q, P) for q in Q]
    )
    if len(P) == 2 and len(Q) == 2:
        a, b = P
        c, d = Q
        s1 = float(_cross(b - a, c - a)) * float(_cross(b - a, d - a))
        s2 = float(_cross(d - c, a - c)) * float(_cross(d - c, b - c))
        if s1 < 0 and s2 < 0:
            dmin = 0.0
    return dmin, dmax


def _object_side_reaches(
    scenario: Scenario, z: PrincipalContact, points: np.ndarray, tol: float
) -> bool:
    """Whether a point of the segment ``points`` can lie on the object's side of ``z``.

    A vertex-edge or edge-edge PC puts the whole object in the half-plane beyond the obstacle
    edge; an edge-vertex or vertex-vertex PC beyond some line through the obstacle vertex whose
    normal lies between the normals of the vertex's two edges (a linear test over a segment and
    a cone of normals is decided at their ends).
    """
    obs = scenario.obstacle(z.obstacle).polygon
    j = z.fixed.index
    q = obs.vertices[j]
    normals = [obs.normals[j]] if z.fixed.is_edge else [obs.normals[e] for e in obs.vertex_edges(j)]
    return any(float(np.max((points - q) @ n)) >= -tol for n in normals)


def pair_prefilter(
    scenario: Scenario, z1: PrincipalContact, z2: PrincipalContact, diameter: float
) -> bool:
    """Cheap necessary conditions for PCs on two obstacles to hold at once.

    1. The obstacles differ and their features lie within the object's ``diameter``.
    2. Rigidity: the two contact points are as far apart on the object as in the world, so the
       ranges of distances between the object features and between the obstacle features
       (:func:`feature_distance_range`) overlap.
    3. Sides: the object lies beyond each PC's contact line, so the other PC's obstacle feature
       must reach that side (:func:`_object_side_reaches`).

    Every comparison allows the contact tolerance.
    """
    if z1.obstacle == z2.obstacle:
        return False
    tol = scenario.planner.contact_tolerance
    poly = scenario.object.polygon
    F1 = _feature_points(scenario.obstacle(z1.obstacle).polygon, z1.fixed)
    F2 = _feature_points(scenario.obstacle(z2.obstacle).polygon, z2.fixed)
    dmin, dmax = feature_distance_range(F1, F2)
    if dmin > diameter + 2 * tol:
        return False
    emin, emax = feature_distance_range(
        _feature_points(poly, z1.object), _feature_points(poly, z2.object)
    )
    if emin > dmax + 2 * tol or dmin > emax + 2 * tol:
        return False
    return _object_side_reaches(scenario, z1, F2, tol) and _object_side_reaches(
        scenario, z2, F1, tol
    )


def polygon_diameter(poly: ConvexPolygon) -> float:
    """The largest distance between two vertices."""
    V = poly.vertices
    return float(np.max(np.hypot(*(V[:, None, :] - V[None, :, :]).transpose(2, 0, 1))))


def _polygon_distance(P: ConvexPolygon, Q: ConvexPolygon) -> float:
    """Distance between the boundaries of two convex polygons."""
    return min(
        feature_distance_range(
            P.vertices[list(P.edge_endpoints(i))], Q.vertices[list(Q.edge_endpoints(j))]
        )[0]
        for i in range(P.n)
        for j in range(Q.n)
    )


def all_principal_contacts(scenario: Scenario) -> list[PrincipalContact]:
    """Every PC between the object and an obstacle, in a fixed order."""
    poly = scenario.object.polygon
    return [
        PrincipalContact(o.name, a, b)
        for o in scenario.obstacles
        for a in poly.features()
        for b in o.polygon.features()
    ]


def maximal_states(states: Sequence[ContactState], scenario: Scenario) -> list[ContactState]:
    """The states of ``states`` that no other state of ``states`` contains (order kept)."""
    poly = scenario.object.polygon
    polys = scenario.obstacle_polygons
    return [
        s for s in states if not any(t != s and state_contains(t, s, poly, polys) for t in states)
    ]


def automatic_seeds(validity: StateValidity, max_pcs: int = MAX_SEED_PCS) -> SeedSearch:
    """Finds the most-constrained valid states from the models (beyond the paper).

    1. Every PC between the object and an obstacle is tested alone, by sampling: a feature pair
       that cannot touch without penetration never yields a collision-free sample.
    2. Valid PCs on two obstacles closer than the object's diameter are paired when
       :func:`pair_prefilter` passes (distance, rigidity, sides); the pairs are tested
       constructively (:meth:`StateValidity.pieces`).
    3. With three or more obstacles, sets of ``k`` PCs (``k <= max_pcs``) on pairwise-near
       obstacles all of whose ``k - 1`` subsets are valid are tested with IPOPT.
    4. The seeds are the valid states found that no other valid state found contains.

    Returns:
        The seeds with the counts and cost of the search.
    """
    t0 = time.perf_counter()
    sc = validity.scenario
    programs0 = validity.programs_solved
    diameter = polygon_diameter(sc.object.polygon)
    candidates: dict[int, int] = {}
    tested: dict[int, int] = {}
    valid_by: dict[int, list[ContactState]] = {}

    singles = [frozenset([pc]) for pc in all_principal_contacts(sc)]
    candidates[1] = tested[1] = len(singles)
    valid_by[1] = [s for s in singles if validity.is_valid(s)]
    pcs = [next(iter(s)) for s in valid_by[1]]

    names = [o.name for o in sc.obstacles]
    near = {
        frozenset((a, b))
        for a, b in itertools.combinations(names, 2)
        if _polygon_distance(sc.obstacle(a).polygon, sc.obstacle(b).polygon) <= diameter
    }
    by_obstacle: dict[str, list[PrincipalContact]] = {n: [] for n in names}
    for pc in pcs:
        by_obstacle[pc.obstacle].append(pc)
    pairs: list[ContactState] = []
    candidates[2] = 0
    for a, b in itertools.combinations(names, 2):
        candidates[2] += len(by_obstacle[a]) * len(by_obstacle[b])
        if frozenset((a, b)) not in near:
            continue
        pairs += [
            frozenset([z1, z2])
            for z1 in by_obstacle[a]
            for z2 in by_obstacle[b]
            if pair_prefilter(sc, z1, z2, diameter)
        ]
    tested[2] = len(pairs)
    valid_by[2] = [s for s in pairs if validity.is_valid(s)]

    for k in range(3, max_pcs + 1):
        prev = set(valid_by.get(k - 1, ()))
        if not prev:
            break
        cands: set[ContactState] = set()
        for s in valid_by[k - 1]:
            used = {pc.obstacle for pc in s}
            for pc in pcs:
                if pc.obstacle in used or any(
                    frozenset((pc.obstacle, o)) not in near for o in used
                ):
                    continue
                t = s | {pc}
                if all(t - {z} in prev for z in t):
                    cands.add(t)
        ordered = sorted(cands, key=_order_key)
        candidates[k] = tested[k] = len(ordered)
        valid_by[k] = [s for s in ordered if validity.is_valid(s)]

    found = sorted({s for v in valid_by.values() for s in v}, key=_order_key)
    return SeedSearch(
        seeds=maximal_states(found, sc),
        candidates=candidates,
        tested=tested,
        valid={n: len(v) for n, v in valid_by.items()},
        programs_solved=validity.programs_solved - programs0,
        time_s=time.perf_counter() - t0,
    )


# ------------------------------------------------------------------------- path search


def state_penalty(state: ContactState) -> float:
    """The robustness penalty of a state on a contact path, in transitions.

    :data:`VERTEX_VERTEX_PENALTY` per vertex-vertex PC (a corner balanced on a corner: a
    measure-zero set of the single-PC poses, entered only exactly) plus :data:`RIGID_PENALTY`
    when the state leaves the object no freedom
    (:func:`~hierplan.planners.object_pose.state_freedom` ``<= 0``: isolated poses, which a
    pose path must enter and leave at the same pose).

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


# ------------------------------------------------------------------------------ the planner


class _Builder:
    """Grows the state graph and the piece graph from seeds, sharing one validity memo."""

    def __init__(self, validity: StateValidity, allow_free: bool) -> None:
        self.validity = validity
        self.sc = validity.scenario
        self.allow_free = allow_free
        self.graph = nx.Graph()
        self.pieces = nx.Graph()
        self.expanded: set[ContactState] = set()

    def add_state(self, state: ContactState) -> None:
        ps = self.validity.pieces(state)
        if state not in self.graph:
            self.graph.add_node(state, witness=next(iter(ps.values())))
        for p, X in ps.items():
            if p not in self.pieces:
                self.pieces.add_node(p, witness=X)

    def grow(self, seeds: Iterable[ContactState]) -> None:
        """Adds every valid state reachable from ``seeds`` by containment."""
        poly = self.sc.object.polygon
        polys = self.sc.obstacle_polygons
        for seed in seeds:
            if seed in self.expanded or (not seed and not self.allow_free):
                continue
            if not self.validity.is_valid(seed):
                continue
            self.add_state(seed)
            stack = [seed]
            while stack:
                s = stack.pop()
                if s in self.expanded:
                    continue
                self.expanded.add(s)
                ps = self.validity.pieces(s)
                for n in less_constrained_neighbours(s, poly, polys):
                    if not n and not self.allow_free:
                        continue
                    pn = self.validity.pieces(n)
                    if not pn:
                        continue
                    self.add_state(n)
                    self.graph.add_edge(s, n)
                    for p in ps:
                        for q in pn:
                            if piece_contains(p, q, self.sc, self.validity.free):
                                self.pieces.add_edge(p, q)
                    if n not in self.expanded:
                        stack.append(n)


def plan_object_contacts(
    scenario: Scenario,
    *,
    seed: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
    use_user_seeds: bool = True,
    search: str = "robust",
) -> ObjectContactResult:
    """Builds the object-contact graph of ``scenario`` and finds the best contact path.

    Args:
        scenario: the scenario (start and goal poses, obstacles, user seeds, prehensile flag).
        seed: seed of the one random generator used throughout (default:
            ``scenario.planner.random_seed``); equal seeds give equal graphs.
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``).
        checker: the IPOPT validity checker to use (built if omitted).
        use_user_seeds: grow from ``scenario.seeds`` first; if false, only automatic seeds.
        search: ``"robust"`` (default): least cost, where an edge costs one transition plus
            the penalties of its states (:func:`state_penalty`) plus :data:`UNREALISED_COST`
            without a transition witness (:class:`EdgeWitnesses`, found lazily); ``"bfs"``:
            the paper's fewest transitions, ties broken by the penalties.

    Returns:
        The result; its status says whether a path was found and, if not, why.

    Raises:
        ValueError: for an unknown ``search``.
    """
    if search not in SEARCHES:
        raise ValueError(f"unknown search {search!r}; choose one of {', '.join(SEARCHES)}")
    t0 = time.perf_counter()
    seed = scenario.planner.random_seed if seed is None else seed
    limit = scenario.planner.time_limit_s if time_limit_s is None else time_limit_s
    rng = np.random.default_rng(seed)
    checker = checker or ValidityChecker(scenario)
    validity = StateValidity(scenario, checker, rng, deadline=t0 + limit)
    allow_free = scenario.planner.prehensile
    build = _Builder(validity, allow_free)
    X_start, X_goal = scenario.X_WO_start, scenario.X_WO_goal
    start_state = detect_contact_state(scenario, X_start)
    goal_state = detect_contact_state(scenario, X_goal)
    ends: dict[str, Piece | None] = {"start": None, "goal": None}
    all_seeds: list[ContactState] = []
    sources: list[str] = []
    seeds_found: SeedSearch | None = None

    def result(status: OCGStatus, reason: str, pieces: Sequence[Piece] = ()) -> ObjectContactResult:
        graph = build.graph
        witness = {s: graph.nodes[s]["witness"] for s in graph.nodes}
        for p in pieces:
            witness[p.state] = build.pieces.nodes[p]["witness"]
        return ObjectContactResult(
            status=status,
            reason=reason,
            graph=graph,
            piece_graph=build.pieces,
            path=[p.state for p in pieces],
            path_pieces=list(pieces),
            witness=witness,
            start_state=start_state,
            goal_state=goal_state,
            start_piece=ends["start"],
            goal_piece=ends["goal"],
            seeds=list(all_seeds),
            seed_source="+".join(sources),
            states_generated=validity.generated,
            states_valid=validity.valid,
            programs_solved=validity.programs_solved,
            time_s=time.perf_counter() - t0,
            seed_search=seeds_found,
            search=search,
        )

    for status, X, state, what in (
        (OCGStatus.INVALID_START, X_start, start_state, "start"),
        (OCGStatus.INVALID_GOAL, X_goal, goal_state, "goal"),
    ):
        if not realizes(scenario, checker.world, state, X):
            depth = checker.world.penetration_depth(X)
            return result(status, f"the {what} pose penetrates an obstacle by {depth:.3g} m")
        if not state and not allow_free:
            return result(
                status,
                f"the object touches nothing at the {what} pose, and the free state is excluded "
                "because prehensile moves are not allowed",
            )
    try:
        for what, X, state in (("start", X_start, start_state), ("goal", X_goal, goal_state)):
            ends[what] = validity.give(state, X)
            if ends[what] is None:
                status = OCGStatus.INVALID_START if what == "start" else OCGStatus.INVALID_GOAL
                return result(status, f"a contact of the {what} pose lies on a covered edge part")
            build.add_state(state)
        user = sorted(set(scenario.seeds), key=_order_key) if use_user_seeds else []
        for stage in (["user"] if user else []) + ["automatic"]:
            if stage == "user":
                seeds = user
            else:
                seeds_found = automatic_seeds(validity)
                seeds = seeds_found.seeds
            sources.append(stage)
            all_seeds += [s for s in seeds if s not in all_seeds]
            build.grow([*seeds, start_state, goal_state])
            if nx.has_path(build.pieces, ends["start"], ends["goal"]):
                break
    except _TimeoutError:
        return result(
            OCGStatus.TIMEOUT,
            f"time limit of {limit:g} s reached while growing the OCG "
            f"({build.graph.number_of_nodes()} valid states so far)",
        )
    if not nx.has_path(build.pieces, ends["start"], ends["goal"]):
        comps = nx.number_connected_components(build.pieces)
        return result(
            OCGStatus.NO_PATH,
            f"the start state {state_to_str(start_state)} and the goal state "
            f"{state_to_str(goal_state)} are not connected: the OCG has "
            f"{build.graph.number_of_nodes()} valid states in {build.pieces.number_of_nodes()} "
            f"pieces forming {comps} components after growing "
            f"{' and '.join(sources)} seeds"
            + ("" if allow_free else "; the free state is excluded (prehensile is false)"),
        )
    return _with_best_path(
        result(OCGStatus.FOUND, ""), validity, seed, t0, lambda: time.perf_counter() > t0 + limit
    )


def _with_best_path(
    res: ObjectContactResult,
    validity: StateValidity,
    seed: int,
    t0: float,
    expired: Callable[[], bool],
) -> ObjectContactResult:
    """``res`` (found, without a path yet) with the first path of its ranking."""
    if res.search == "robust":
        res.transitions = EdgeWitnesses(validity, res.piece_graph, seed)
    first = next(_ranked_piece_paths(res, None, None, expired), None)
    if first is None:
        res.status = OCGStatus.TIMEOUT
        res.reason = "time limit reached while searching the piece graph for a contact path"
        res.time_s = time.perf_counter() - t0
        return res
    res.path = [p.state for p in first]
    res.path_pieces = list(first)
    for p in first:
        res.witness[p.state] = res.piece_graph.nodes[p]["witness"]
    edges = list(itertools.pairwise(first))
    res.path_cost = float(sum(res.edge_cost(p, q) for p, q in edges))
    if res.transitions is not None:
        res.path_transitions = [res.transitions.find(p, q) for p, q in edges]
    res.time_s = time.perf_counter() - t0
    return res
