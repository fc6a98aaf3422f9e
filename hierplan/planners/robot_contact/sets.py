"""The robot contact graph of finger *sets*, grown as the search asks for it (three fingers and
more; paper IV-C).

Fingers are identical, so the arrangements of one finger set (the paper's ordered ``C``) differ
only in which finger touches which point. This graph has one node ``(j, S)`` per pose ``j`` and
stabilisable finger set ``S`` (sorted point indices) instead of one per arrangement:

Transits
    ``(j, S) -> (j, T)``, ``T != S``, whenever ``|S | T| <= n``: the union has room on the ``n``
    fingers, so an arrangement of ``S`` and one of ``T`` exist whose slots agree where both are
    set (the fingers on ``S & T`` keep their slots, the new points take slots ``S`` leaves
    free). The union is a superset of ``S``, so a node. Every transit of the arrangement graph
    is one of these between the sets of its ends, and no arrangement transit joins two
    arrangements of one set (the union would hold a point twice).
Transfers
    ``(j, S) -> (j + 1, S)`` when ``S`` is stabilisable at both poses and the transfer test
    passes (:func:`~hierplan.planners.robot_contact.feasibility.transfer_feasible`, with the
    same subsets tested before it as the arrangement graph tests them, so the same answers).

The weights are the arrangement graph's (the edge into ``v``: ``B + (n + 1) shortfall +
fingers(v)``, which depend on ``v``'s set alone), so every arrangement path maps to a set path
of the same steps and cost and back (:func:`arrangement_path` gives the slots): the set graph
is the arrangement graph's quotient, and its fewest-steps, most-robust path has the same
steps and cost. Ties may be broken differently, so two fingers keep the arrangement graph
(:mod:`~hierplan.planners.robot_contact.graph`), whose plans are pinned.

Lazily
    :class:`FingerSetGraph` is a ``networkx.DiGraph`` whose successor lists are built when
    networkx first reads them: ``networkx.astar_path`` reads a node's successors when it pops
    the node, so the transfer tests of a set (and the programs behind them) run only for the
    states the search reaches. Its heuristic (:meth:`FingerSetGraph.heuristic`) is the bound
    "the transfers left, plus one transit to release the fingers, each a step" and, for each
    transfer left, the fewest fingers that make it (0 or 1 when the empty set or a single finger
    does, else 2); it never overestimates and is consistent, so the path is one of least
    weight, as Dijkstra's.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import networkx as nx
import numpy as np

from hierplan.planners.robot_contact.discretization import Fingers, FingerSet, Node
from hierplan.planners.robot_contact.feasibility import (
    Context,
    PoseData,
    Transfer,
    samples_feasible,
    transfer_feasible,
)

SET_SEARCH_FINGERS = 3
"""From this many fingers on, the stage searches the finger-set graph
(:class:`~hierplan.planners.robot_contact.sets.FingerSetGraph`, grown lazily by A*) instead of
the graph of ordered arrangements: same steps and cost, ties possibly broken otherwise, so the
two-finger plans keep the arrangement graph."""

BOUND_FINGERS = 1
"""The heuristic's cost of a transfer is the least over the sets of up to this many fingers
that make it (each tested on every motion), and one finger more for larger sets."""

_NEVER = 1 << 30
_UNSEEN: Any = object()

SetNode = tuple[int, FingerSet]
"""A node of :class:`FingerSetGraph`: pose index and finger set (sorted point indices)."""

EdgeCost = Callable[[int, FingerSet, dict[str, Any]], float]
"""The robustness cost of the edge into set ``fs`` at pose ``j`` with attributes ``d``."""


def canonical(fs: FingerSet, n: int) -> Fingers:
    """The arrangement that labels a set node: its points in the first slots, in order."""
    return tuple(fs) + (None,) * (n - len(fs))


def set_of(c: Fingers) -> FingerSet:
    """The finger set (sorted points) of an arrangement."""
    return tuple(sorted(p for p in c if p is not None))


def arrangement_path(path: Sequence[SetNode], n: int) -> list[Node]:
    """The arrangement path of a set path: a finger that stays keeps its slot, a finger placed
    takes the lowest slot free before the transit (so that no slot changes point within one
    transit), a transfer keeps every slot.

    >>> arrangement_path([(0, ()), (0, (4, 7)), (1, (4, 7)), (1, (7, 9)), (1, (2,))], 3)
    [(0, (None, None, None)), (0, (4, 7, None)), (1, (4, 7, None)), (1, (None, 7, 9)), (1, (2, None, None))]
    """  # noqa: E501
    slots: list[int | None] = [None] * n
    out: list[Node] = []
    for j, fs in path:
        keep = set(fs)
        free = [i for i, p in enumerate(slots) if p is None]
        new = [p for p in fs if p not in slots]
        if len(new) > len(free):
            raise ValueError(f"no room for {new} beside {slots}: not a transit")
        slots = [p if p in keep else None for p in slots]
        for i, p in zip(free, new, strict=False):
            slots[i] = p
        out.append((j, tuple(slots)))
    return out


class _Successors(dict):
    """The graph's adjacency: a node's successors are built when first read."""

    def __init__(self, expand: Callable[[SetNode], dict]) -> None:
        super().__init__()
        self._expand = expand

    def __missing__(self, v: SetNode) -> dict:
        out = self[v] = self._expand(v)
        return out


class FingerSetGraph(nx.DiGraph):
    """The finger-set RCG of one run (module docstring), grown as networkx reads it.

    Nodes are ``(j, S)``; edge attributes ``weight`` (the search's), ``kind`` (``transit`` or
    ``transfer``) and, for transfers, ``motion``. Only successor lists are kept (networkx's
    ``pred`` is not). The nodes are those generated so far (stabilisable states reached as a
    successor, plus the start and the goal).

    Args:
        ctx: the planner's context.
        pds: every pose's data, classified (``stable`` holds every accessible set).
        transfers: the transfer tests of every motion.
        cost: the robustness cost of an edge (``None``: no margins, the paper's ranking).
        fingers: fingers per state.

    Attributes:
        fingers: fingers per state.
        transit_edges: directed transit edges generated.
        transfer_edges: transfer edges generated.
    """

    def __init__(
        self,
        ctx: Context,
        pds: Sequence[PoseData],
        transfers: Sequence[Transfer],
        cost: EdgeCost | None,
        fingers: int,
    ) -> None:
        super().__init__()
        self._succ = self._adj = _Successors(self._expand)
        self.fingers = fingers
        self.ctx = ctx
        self.pds = pds
        self.transfers = transfers
        self.cost = cost
        self.transit_edges = 0
        self.transfer_edges = 0
        self.last = len(pds) - 1
        self._acc = [pd.accessible_indices for pd in pds]
        top = min(fingers, max(len(a) for a in self._acc))  # the most fingers of a state
        self._k = top + 1.0
        w_e = self._k if cost is not None else 0.0
        sets = sum(math.comb(len(a), k) for a in self._acc for k in range(fingers + 1))
        # larger than any simple path's summed costs (the graph has at most this many nodes)
        self.big = 1.0 + 2.0 * sets * (top + w_e)
        # the attributes of the transit into each state seen (one dict), None for a non-state
        self._transit_edge: dict[SetNode, dict[str, Any] | None] = {}
        # the first pose at which the empty set can make every transfer left
        self._empty_from = self.last
        while self._empty_from > 0 and self._empty_moves(self._empty_from - 1):
            self._empty_from -= 1
        # per pose j: point -> first later pose where it is inaccessible
        self._lost: list[dict[int, int]] = [{} for _ in pds]
        for j in range(self.last - 1, -1, -1):
            lost = dict(self._lost[j + 1])
            for p in np.flatnonzero(~pds[j + 1].accessible):
                lost[int(p)] = j + 1
            self._lost[j] = lost
        need = [self._least_transfer_cost(j) for j in range(self.last)]
        self._h_cost = [float(sum(need[j:])) for j in range(self.last + 1)]
        for v in ((0, ()), (self.last, ())):
            if self._stable(v[0], ()):
                self._node[v] = {}

    # ------------------------------------------------------------------------ the search

    def _steps_left(self, j: int, fs: FingerSet) -> int:
        """A lower bound of the steps from ``(j, fs)`` to the goal: the transfers left, one
        transit to release the fingers, and one more when ``fs`` cannot be carried to the end
        (a point of it inaccessible at a later pose) before the empty set can make every
        transfer left; for the empty set, two transits when it cannot make them all."""
        left = self.last - j
        if not fs:
            return left if j >= self._empty_from else left + 2
        gone = self._lost[j]
        k = min((gone.get(p, _NEVER) for p in fs), default=_NEVER)
        return left + (2 if k - 1 < self._empty_from else 1)

    def heuristic(self, v: SetNode, target: SetNode) -> float:
        """A lower bound of the weight from ``v`` to the goal (pose ``m``, no fingers): a step
        per transfer left and one to release the fingers, and the fewest fingers of each
        transfer left (each enters a state with that many). Consistent with the weights."""
        j, fs = v
        return self.big * self._steps_left(j, fs) + self._h_cost[j]

    def path(self, source: SetNode, target: SetNode) -> list[SetNode] | None:
        """A path of least weight from ``source`` to ``target`` (``networkx.astar_path`` with
        :meth:`heuristic`), ``None`` if there is none."""
        if source not in self._node or target not in self._node:
            return None
        try:
            return nx.astar_path(self, source, target, heuristic=self.heuristic, weight="weight")
        except nx.NetworkXNoPath:
            return None

    def remove_transfer(self, j: int, fs: FingerSet) -> None:
        """Marks the transfer of ``fs`` from pose ``j`` infeasible and removes its edge."""
        self.transfers[j].feasible[fs] = False
        succ = dict.get(self._succ, (j, fs))
        if succ is not None and succ.pop((j + 1, fs), None) is not None:
            self.transfer_edges -= 1

    # --------------------------------------------------------------------------- building

    def _stable(self, j: int, fs: FingerSet) -> bool:
        """Whether ``fs`` is stabilisable at pose ``j`` (decided when first asked)."""
        known = self.pds[j].stable.get(fs)
        if known is None:
            known = self.ctx.stable(self.pds[j], fs)
        return known

    def _empty_moves(self, j: int) -> bool:
        """Whether the empty set makes transfer ``j`` (a node at both poses)."""
        return self._common(j, ()) and self.transfer_ok(j, ())

    def _least_transfer_cost(self, j: int) -> float:
        """A lower bound of the cost (fingers plus ``(n + 1)`` shortfall) of the state any
        transfer along motion ``j`` enters: the least over the sets of up to
        :data:`BOUND_FINGERS` fingers that make it, and one finger more for the larger sets
        (not tested)."""
        size = min(BOUND_FINGERS, self.fingers - 1)
        best = size + 1.0
        d = {"kind": "transfer", "motion": j}
        for k in range(size + 1):
            for fs in itertools.combinations(self._acc[j], k):
                if self._common(j, fs) and self.transfer_ok(j, fs):
                    best = min(best, self._weight(j + 1, fs, d) - self.big)
        return best

    def _common(self, j: int, fs: FingerSet) -> bool:
        """Whether ``fs`` is a node at poses ``j`` and ``j + 1`` (accessible, stabilisable)."""
        acc = self.pds[j + 1].accessible
        return all(acc[p] for p in fs) and self._stable(j, fs) and self._stable(j + 1, fs)

    def transfer_ok(self, j: int, fs: FingerSet) -> bool:
        """The transfer test of ``fs`` along motion ``j``, its subsets stabilisable at both
        poses tested first (as the arrangement graph tests every such set, fewest fingers
        first), so that the answer and the solutions kept are the same."""
        tr = self.transfers[j]
        known = tr.feasible.get(fs)
        if known is not None:
            return known
        if tr.env is None:
            return False
        for i in range(len(fs)):
            sub = fs[:i] + fs[i + 1 :]
            if sub not in tr.feasible and self._common(j, sub):
                self.transfer_ok(j, sub)
        return transfer_feasible(self.ctx, tr, self.pds[j], fs)

    def _weight(self, j: int, fs: FingerSet, d: dict[str, Any]) -> float:
        if self.cost is None:
            return self.big + len(fs)
        return self.big + self._k * self.cost(j, fs, d) + len(fs)

    def _expand(self, v: SetNode) -> dict:
        """The successors of ``v``: its transfer, then its transits (kept points, then added
        ones, in point order)."""
        j, fs = v
        out: dict[SetNode, dict[str, Any]] = {}
        nodes = self._node
        moved = 0
        if j < self.last and self._common(j, fs) and self.transfer_ok(j, fs):
            d = {"kind": "transfer", "motion": j}
            d["weight"] = self._weight(j + 1, fs, d)
            w = (j + 1, fs)
            out[w] = d
            nodes.setdefault(w, {})
            self.transfer_edges += 1
            moved = 1
        stable = self._stable
        inside = set(fs)
        free = [p for p in self._acc[j] if p not in inside]
        room = self.fingers - len(fs)
        transit = {"kind": "transit"}
        edges = self._transit_edge
        for r in range(len(fs) + 1):
            for kept in itertools.combinations(fs, r):
                for s in range(room + 1):
                    for added in itertools.combinations(free, s):
                        t = tuple(sorted(kept + added)) if added and kept else kept or added
                        w = (j, t)
                        d = edges.get(w, _UNSEEN)
                        if d is _UNSEEN:
                            if t == fs:
                                continue
                            if not stable(j, t):
                                edges[w] = None  # not a state
                                continue
                            d = edges[w] = {"weight": self._weight(j, t, transit), **transit}
                            nodes[w] = {}
                        if d is not None and t != fs:
                            out[w] = d
        self.transit_edges += len(out) - moved
        return out

    # ---------------------------------------------------------------------------- reading

    def labels(self) -> Iterator[Node]:
        """The nodes generated so far, as arrangements (:func:`canonical`)."""
        n = self.fingers
        return ((j, canonical(fs, n)) for j, fs in self._node)

    def __contains__(self, node: object) -> bool:
        """Whether an arrangement label ``(j, c)`` or a set node ``(j, S)`` is a node: a
        stabilisable accessible state (generated or not)."""
        try:
            j, c = node  # type: ignore[misc]
            fs = set_of(c)
            if not 0 <= j <= self.last or len(fs) > self.fingers or len(set(fs)) < len(fs):
                return False
            acc = self.pds[j].accessible
            return all(0 <= p < len(acc) and acc[p] for p in fs) and self._stable(j, fs)
        except (TypeError, ValueError):
            return False

    def descendants(self, source: Node) -> set[Node]:
        """Every state reachable from ``source`` (``source`` excluded), as arrangements
        (:func:`canonical`); the graph grows to all of them."""
        s = (source[0], set_of(source[1]))
        while True:
            # networkx's traversal stops once it has seen as many nodes as the graph had when
            # it began; the graph grows while it runs, so it runs again until nothing grew
            before = len(self._node)
            reach = nx.descendants(self, s)
            if len(self._node) == before and all(dict.__contains__(self._succ, v) for v in reach):
                break
        n = self.fingers
        return {(j, canonical(fs, n)) for j, fs in reach}

    def farthest_pose(self, source: Node) -> int:
        """The largest pose index reachable from ``source`` (``source`` included)."""
        return max([source[0]] + [j for j, _ in self.descendants(source)])

    def settle_transfers(self, j: int) -> None:
        """Tests every finger set stabilisable at poses ``j`` and ``j + 1`` along motion ``j``
        (fewest fingers first), as the arrangement graph does for every motion."""
        acc = self._acc[j]
        for k in range(self.fingers + 1):
            for fs in itertools.combinations(acc, k):
                if self._common(j, fs):
                    self.transfer_ok(j, fs)

    def has_transfer(self, j: int, k: int) -> bool:
        """Whether some finger set realises the motion from pose ``j`` to ``k = j + 1`` (every
        set stabilisable at both is tested)."""
        if k != j + 1 or not 0 <= j < self.last:
            return False
        self.settle_transfers(j)
        return any(self.transfers[j].feasible.values())

    def to_networkx(self) -> nx.DiGraph:
        """The part grown so far as a ``networkx.DiGraph`` labelled with arrangements
        (:func:`canonical`; node attribute ``pose_index``, edge attributes ``kind`` and, for
        transfers, ``motion``)."""
        n = self.fingers
        H = nx.DiGraph()
        for j, fs in self._node:
            H.add_node((j, canonical(fs, n)), pose_index=j)
        for (j, fs), succ in dict.items(self._succ):
            for (k, gs), d in succ.items():
                attrs = {key: x for key, x in d.items() if key != "weight"}
                H.add_edge((j, canonical(fs, n)), (k, canonical(gs, n)), **attrs)
        return H


def verified_set_path(ctx: Context, G: FingerSetGraph) -> list[Node] | None:
    """The search's ``verified_path`` on the finger-set graph: its least-weight path
    (:meth:`FingerSetGraph.path`) whose transfers also pass at their sampled poses (a failing
    transfer's edge is removed and the search runs again), as arrangements
    (:func:`arrangement_path`). ``None`` when no path is
    left."""
    source, target = (0, ()), (G.last, ())
    while True:
        path = G.path(source, target)
        if path is None:
            return None
        bad = None
        if ctx.margins.transfer_poses > 1:
            for (j, fs), (k, _) in itertools.pairwise(path):
                if k != j and not samples_feasible(ctx, G.transfers[j], fs):
                    bad = (j, fs)
                    break
        if bad is None:
            return arrangement_path(path, G.fingers)
        G.remove_transfer(*bad)
