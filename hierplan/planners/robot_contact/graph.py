"""The robot contact graph's nodes and edges: transits and transfers (paper IV-C, Fig. 2-3).

Nodes
    The accessible, stabilisable RCSs of each pose, every ordered arrangement of each
    stabilisable finger set.

Edges
    *Transit* ``(j, C) <-> (j, D)``: for every finger ``c_i = d_i`` or one of them is ``None``
    (paper IV-C), and the union state (``c_i`` where set, else ``d_i``) puts no two fingers on one
    point. The union is a superset of both ends, hence stabilisable, so the transit can be executed
    by first placing the new fingers and then lifting the old ones.
    *Transfer* ``(j, C) -> (j + 1, C)`` (Fig. 3): both ends are nodes and the transfer test of
    the motion passes (:func:`~hierplan.planners.robot_contact.feasibility.transfer_feasible`).

Storage
    :class:`RobotContactGraph` holds the graph compactly: the nodes of a pose are numbered
    consecutively, finger set by finger set (the arrangements of one set form a block, in the
    order of :func:`arrangements`), and the edges are two integer arrays in the order they were
    added. Its search (:meth:`RobotContactGraph.fewest_steps_path`) and reachability are
    networkx's, run on a ``networkx.DiGraph`` of those integers
    (:meth:`RobotContactGraph.digraph`, edges in the same order), so they return what networkx
    returns on :meth:`RobotContactGraph.to_networkx`, which builds the labelled
    ``networkx.DiGraph`` (nodes, edges, their order and attributes) when one is wanted. Edges
    removed after construction (:meth:`RobotContactGraph.remove_edges_from`) leave both.
    :meth:`RobotContactGraph.weigh` keeps each edge's search weight once computed, for the
    searches that follow (:meth:`RobotContactGraph.weighted_path`, the same path). A large
    graph is searched on the edges of its fewest-steps paths only
    (:mod:`~hierplan.planners.robot_contact.fewest_steps`: the same path, and only those
    edges' weights computed). The stage uses this graph for two fingers; from three on, the
    finger-set graph of :mod:`~hierplan.planners.robot_contact.sets`.
"""

from __future__ import annotations

import bisect
import itertools
import math
from array import array
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import networkx as nx
import numpy as np

from hierplan.planners.robot_contact import fewest_steps
from hierplan.planners.robot_contact.discretization import Fingers, FingerSet, Node
from hierplan.planners.robot_contact.feasibility import (
    Context,
    PoseData,
    Transfer,
    transfer_feasible,
)
from hierplan.planners.robot_contact.transits import (
    VECTOR_BLOCKS,
    transit_ids_2,
    transit_ids_2_array,
    transit_pairs,
)


def arrangements(fs: FingerSet, n: int) -> Iterable[Fingers]:
    """Every ordered finger tuple of length ``n`` whose contacts are exactly ``fs``."""
    for slots in itertools.permutations(range(n), len(fs)):
        c: list[int | None] = [None] * n
        for slot, p in zip(slots, fs, strict=True):
            c[slot] = p
        yield tuple(c)


class RobotContactGraph:
    """The RCG of one run, compact (module docstring): nodes numbered, edges as integers.

    Built by :meth:`add_pose` (a pose's nodes and transits) and :meth:`add_transfers` (a
    motion's transfer edges), in any interleaving, each pose before the transfers that touch
    it. Node labels are ``(pose index, fingers)`` as in the paper; :meth:`to_networkx` gives
    the graph as a ``networkx.DiGraph`` (node attribute ``pose_index``, edge attributes
    ``kind`` and, for transfers, ``motion``).

    Attributes:
        fingers: fingers per state.
        transit_edges: undirected transit pairs.
        transfer_edges: directed transfer edges.
    """

    def __init__(self, fingers: int) -> None:
        self.fingers = fingers
        self.transit_edges = 0
        self.transfer_edges = 0
        self._n = 0
        self._pose_index: list[int] = []  # per added pose, in order
        self._pose_start: list[int] = []  # its first node number
        self._blocks: dict[int, dict[FingerSet, int]] = {}  # pose index -> set -> first node
        self._block_start: list[int] = []  # every block's first node, increasing
        self._block_set: list[FingerSet] = []
        self._src = array("q")
        self._dst = array("q")
        self._ops: list[tuple] = []  # what to_networkx replays, in order
        self._digraph: nx.DiGraph | None = None
        self._subgraph: nx.DiGraph | None = None  # the last search's (min_step_edges)
        # the last subgraph's (source, target, edge count, positions, graph)
        self._last_min_steps: tuple | None = None
        self._dead = np.zeros(0, dtype=bool)  # removed edges, by position (grown as needed)
        self._removed_count = 0
        self._perms: dict[int, int] = {}
        self._weight: Callable[[int, int, dict[str, Any]], float] | None = None

    # ---------------------------------------------------------------------------- building

    def _size(self, k: int) -> int:
        m = self._perms.get(k)
        if m is None:
            m = self._perms[k] = math.perm(self.fingers, k)
        return m

    def add_pose(self, pd: PoseData) -> None:
        """Adds the pose's nodes and its transit edges (both directions)."""
        j = pd.index
        if j in self._blocks:
            raise ValueError(f"pose {j} added twice")
        first = k = self._n
        blocks: dict[FingerSet, int] = {}
        for fs, ok in pd.stable.items():
            if ok:
                blocks[fs] = k
                self._block_start.append(k)
                self._block_set.append(fs)
                k += self._size(len(fs))
        self._n = k
        self._blocks[j] = blocks
        self._pose_index.append(j)
        self._pose_start.append(first)
        e0 = len(self._src)
        if self.fingers == 2 and len(blocks) > VECTOR_BLOCKS:
            flat = transit_ids_2_array(blocks)
            self._src.frombytes(flat[0::2].tobytes())
            self._dst.frombytes(flat[1::2].tobytes())
        elif self.fingers == 2:
            pairs = transit_ids_2(blocks)
            self._src.extend(pairs[0::2])
            self._dst.extend(pairs[1::2])
        elif blocks:
            labels = [c for fs in blocks for c in arrangements(fs, self.fingers)]
            ids = {c: first + i for i, c in enumerate(labels)}
            pairs = transit_pairs(labels, set(labels))
            self._src.extend([ids[c] for c, _ in pairs])
            self._dst.extend([ids[d] for _, d in pairs])
        e1 = len(self._src)
        self.transit_edges += (e1 - e0) // 2
        self._ops.append(("pose", j, first, k, e0, e1))
        self._digraph = self._subgraph = self._last_min_steps = None

    def add_transfers(self, ctx: Context, tr: Transfer, a: PoseData, b: PoseData) -> None:
        """Adds the transfer edges of ``tr`` from pose ``a`` to pose ``b``: one per arrangement
        of every finger set stabilisable at both whose transfer test passes (sets tested
        fewest fingers first)."""
        common = sorted(
            (fs for fs, ok in a.stable.items() if ok and b.stable.get(fs, False)),
            key=lambda fs: (len(fs), fs),
        )
        ba, bb = self._blocks[a.index], self._blocks[b.index]
        e0 = len(self._src)
        src, dst, size = [], [], []
        for fs in common:
            if transfer_feasible(ctx, tr, a, fs):
                src.append(ba[fs])
                dst.append(bb[fs])
                size.append(len(fs))
        if size:
            # Each set's block of arrangements, in order: starts repeated, plus 0, 1, ...
            m = np.array([self._size(k) for k in range(self.fingers + 1)])[size]
            first = np.repeat(np.cumsum(m) - m, m)
            step = np.arange(int(m.sum())) - first
            self._src.frombytes((np.repeat(np.array(src), m) + step).astype(np.int64).tobytes())
            self._dst.frombytes((np.repeat(np.array(dst), m) + step).astype(np.int64).tobytes())
        e1 = len(self._src)
        self.transfer_edges += e1 - e0
        self._ops.append(("transfer", tr.index, e0, e1))
        self._digraph = self._subgraph = self._last_min_steps = None

    # ----------------------------------------------------------------------------- reading

    def number_of_nodes(self) -> int:
        return self._n

    def number_of_edges(self) -> int:
        return len(self._src) - self._removed_count

    def node_id(self, node: Node) -> int | None:
        """The number of ``node`` (``(pose index, fingers)``), ``None`` if it is not a node."""
        j, c = node
        blocks = self._blocks.get(j)
        if blocks is None or len(c) != self.fingers:
            return None
        fs = tuple(sorted(p for p in c if p is not None))
        s = blocks.get(fs)
        if s is None:
            return None
        for r, arr in enumerate(arrangements(fs, self.fingers)):
            if arr == c:
                return s + r
        return None

    def __contains__(self, node: object) -> bool:
        try:
            return self.node_id(node) is not None  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return False

    def label(self, v: int) -> Node:
        """The label ``(pose index, fingers)`` of node number ``v``."""
        b = bisect.bisect_right(self._block_start, v) - 1
        p = bisect.bisect_right(self._pose_start, v) - 1
        fs = self._block_set[b]
        r = v - self._block_start[b]
        return self._pose_index[p], next(itertools.islice(arrangements(fs, self.fingers), r, None))

    def labels(self) -> Iterator[Node]:
        """Every node's label, in node order."""
        p = 0
        starts = self._pose_start
        for s, fs in zip(self._block_start, self._block_set, strict=True):
            while p + 1 < len(starts) and starts[p + 1] <= s:
                p += 1
            j = self._pose_index[p]
            for c in arrangements(fs, self.fingers):
                yield j, c

    @property
    def nodes(self) -> list[Node]:
        return list(self.labels())

    def pose_of(self, v: int) -> int:
        """The pose index of node number ``v``."""
        return self._pose_index[bisect.bisect_right(self._pose_start, v) - 1]

    def pose_and_set(self, v: int) -> tuple[int, FingerSet]:
        """The pose index and the finger set (sorted points) of node number ``v``."""
        b = bisect.bisect_right(self._block_start, v) - 1
        return self.pose_of(v), self._block_set[b]

    def blocks(self) -> tuple[list[int], list[int], list[FingerSet]]:
        """``(block, pose, fingers)``: each node's block number (its finger set at its pose),
        and each block's pose index and finger set (sorted points)."""
        sizes = [self._size(len(fs)) for fs in self._block_set]
        block = np.repeat(np.arange(len(sizes)), sizes).tolist()
        pose = [self.pose_of(s) for s in self._block_start]
        return block, pose, list(self._block_set)

    def finger_counts(self) -> np.ndarray:
        """Each node's number of finger contacts, in node order."""
        sizes = [len(fs) for fs in self._block_set]
        reps = [self._size(k) for k in sizes]
        return np.repeat(np.array(sizes, dtype=float), reps)

    def _edges(self, e0: int, e1: int) -> Iterator[tuple[int, int]]:
        """The edges ``e0 .. e1 - 1`` as node-number pairs, without the removed ones."""
        pairs = zip(self._src[e0:e1], self._dst[e0:e1], strict=True)
        if not self._removed_count:
            return pairs
        dead = self._dead_mask()[e0:e1].tolist()
        return (e for e, gone in zip(pairs, dead, strict=True) if not gone)

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The edge arrays (removed edges included) as numpy views."""
        if not len(self._src):
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.frombuffer(self._src, dtype=np.int64), np.frombuffer(self._dst, dtype=np.int64)

    def _live_edges(self) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """``(positions, src, dst)`` of the edges not removed (positions ``None``: all are)."""
        src, dst = self._arrays()
        if not self._removed_count:
            return None, src, dst
        live = np.flatnonzero(~self._dead_mask())
        return live, src[live], dst[live]

    def _dead_mask(self) -> np.ndarray:
        """The removed edges by position, as long as the edge arrays."""
        m = len(self._src)
        if len(self._dead) < m:
            self._dead = np.concatenate([self._dead, np.zeros(m - len(self._dead), dtype=bool)])
        return self._dead

    def digraph(self) -> nx.DiGraph:
        """The graph on node numbers as a ``networkx.DiGraph`` (edge attributes as
        :meth:`to_networkx`'s), its nodes and edges added in the order they were added here, so
        every node's successors are in the same order as there. Built when first asked for and
        kept while the graph is unchanged (:meth:`remove_edges_from` updates it)."""
        if self._digraph is None:
            H = nx.DiGraph()
            H.add_nodes_from(range(self._n))
            for op in self._ops:
                if op[0] == "pose":
                    H.add_edges_from(self._edges(op[4], op[5]), kind="transit")
                else:
                    H.add_edges_from(self._edges(op[2], op[3]), kind="transfer", motion=op[1])
            self._digraph = H
        return self._digraph

    def has_edge(self, u: Node, v: Node) -> bool:
        a, b = self.node_id(u), self.node_id(v)
        return a is not None and b is not None and self.digraph().has_edge(a, b)

    def edge_data(self, u: Node, v: Node) -> dict:
        """The attributes of edge ``u -> v`` (``kind``; ``motion`` for a transfer): from the
        last search's subgraph when it holds the edge (a path's edges), else from
        :meth:`digraph` (built if it is not: every edge)."""
        a, b = self.node_id(u), self.node_id(v)
        if a is None or b is None:
            raise KeyError(f"the edge {u}-{v} is not in the graph")
        H = self._subgraph  # the last search's edges hold its path's
        if H is not None and H.has_edge(a, b):
            return H.edges[a, b]
        return self.digraph().edges[a, b]

    def remove_edges_from(self, edges: Iterable[tuple[Node, Node]]) -> None:
        """Removes the edges ``(u, v)`` given (those that are not edges are ignored), as
        ``networkx.DiGraph.remove_edges_from`` does: every copy of the pair in the edge arrays
        now (an edge added again later is an edge, as in networkx). One pass over the edges
        per call: give every edge to remove in one call."""
        ids = [(self.node_id(u), self.node_id(v)) for u, v in edges]
        n = max(self._n, 1)
        want = [a * n + b for a, b in ids if a is not None and b is not None]
        if not want:
            return
        src, dst = self._arrays()
        dead = self._dead_mask()
        hit = np.isin(src * n + dst, np.array(want, dtype=np.int64)) & ~dead
        if not hit.any():
            return
        dead |= hit
        self._removed_count += int(np.count_nonzero(hit))
        self._subgraph = None
        if self._digraph is not None:
            for a, b in set(zip(src[hit].tolist(), dst[hit].tolist(), strict=True)):
                self._digraph.remove_edge(a, b)

    def descendants(self, source: Node) -> set[Node]:
        """Every node reachable from ``source`` (``source`` excluded), as networkx's."""
        return {self.label(v) for v in self._reach(source)}

    def _reach(self, source: Node) -> set[int]:
        """``networkx.descendants`` of ``source`` (a large graph: the same set from the edge
        arrays, :func:`~hierplan.planners.robot_contact.fewest_steps.reachable`)."""
        s = self.node_id(source)
        if s is None:
            raise nx.NetworkXError(f"The node {source} is not in the graph.")
        if self._digraph is None and fewest_steps.use_subgraph(self.number_of_edges()):
            _, src, dst = self._live_edges()
            return fewest_steps.reachable(self._n, src, dst, s)
        return nx.descendants(self.digraph(), s)

    def farthest_pose(self, source: Node) -> int:
        """The largest pose index reachable from ``source`` (``source`` included)."""
        return max([source[0]] + [self.pose_of(v) for v in self._reach(source)])

    def has_transfer(self, j: int, k: int) -> bool:
        """Whether some transfer edge goes from pose ``j`` to pose ``k``."""
        for op in self._ops:
            if op[0] == "transfer":  # one motion's edges join one pair of poses
                e = next(self._edges(op[2], op[3]), None)
                if e is not None and self.pose_of(e[0]) == j and self.pose_of(e[1]) == k:
                    return True
        return False

    def fewest_steps_path(
        self,
        source: Node,
        target: Node,
        node_cost: Callable[[Node], float] | None = None,
        edge_cost: Callable[[int, int, dict[str, Any]], float] | None = None,
        edge_cost_max: float = 1.0,
    ) -> list[Node] | None:
        """A path with the fewest edges from ``source`` to ``target``; among those, the least
        summed ``(n + 1) edge_cost`` (each in ``[0, edge_cost_max]``) plus ``node_cost`` (>= 0;
        default the finger count) of the nodes after ``source``, ``n`` the largest node cost.
        ``None`` if there is none.

        ``edge_cost`` takes the edge's node numbers and its attributes (:meth:`pose_and_set`
        reads a number). This is ``fewest_steps_path`` of
        :mod:`~hierplan.planners.robot_contact.search` on :meth:`to_networkx`:
        ``networkx.dijkstra_path`` with the same float weights, the same successor order and
        so the same path, ties included (:meth:`_search`).
        """
        s, t = self.node_id(source), self.node_id(target)
        if s is None or t is None:
            return None
        if node_cost is None:
            cost = self.finger_counts().tolist()
        else:
            cost = [node_cost(v) for v in self.labels()]
        n = max(cost, default=0.0)
        w_e = (n + 1.0) * edge_cost_max if edge_cost is not None else 0.0
        big = 1.0 + len(cost) * (n + w_e)
        if edge_cost is None:

            def weight(u: int, v: int, d: dict[str, Any]) -> float:
                return big + cost[v]

        else:
            k = n + 1.0

            def weight(u: int, v: int, d: dict[str, Any]) -> float:
                return big + k * edge_cost(u, v, d) + cost[v]

        path = self._search(s, t, weight)
        return None if path is None else [self.label(v) for v in path]

    def weigh(
        self,
        edge_cost: Callable[[int, int, dict[str, Any]], float] | None = None,
        edge_cost_max: float = 1.0,
    ) -> None:
        """Sets the weights of :meth:`weighted_path`: those :meth:`fewest_steps_path` gives
        every edge (finger counts as node costs), each computed when a search first relaxes
        the edge and kept, so the searches that follow read it (edges removed in between
        leave the others' as they are)."""
        cost = self.finger_counts().tolist()
        n = max(cost, default=0.0)
        w_e = (n + 1.0) * edge_cost_max if edge_cost is not None else 0.0
        big = 1.0 + len(cost) * (n + w_e)
        k = n + 1.0
        known: dict[tuple[int, int], float] = {}

        def weight(u: int, v: int, d: dict[str, Any]) -> float:
            w = known.get((u, v))
            if w is None:
                if edge_cost is None:
                    w = known[(u, v)] = big + cost[v]
                else:
                    w = known[(u, v)] = big + k * edge_cost(u, v, d) + cost[v]
            return w

        self._weight = weight

    def weighted_path(self, source: Node, target: Node) -> list[Node] | None:
        """:meth:`fewest_steps_path` with the weights :meth:`weigh` set (``networkx``
        Dijkstra, the same floats): the same path. ``None`` if there is none."""
        s, t = self.node_id(source), self.node_id(target)
        if s is None or t is None:
            return None
        if self._weight is None:
            self.weigh()
        path = self._search(s, t, self._weight)  # type: ignore[arg-type]
        return None if path is None else [self.label(v) for v in path]

    def _search(
        self, s: int, t: int, weight: Callable[[int, int, dict[str, Any]], float]
    ) -> list[int] | None:
        """``networkx.dijkstra_path`` from ``s`` to ``t`` with ``weight`` (each ``big`` plus
        less than ``big`` over a path: fewest steps first), on :meth:`digraph`, or from
        :data:`~hierplan.planners.robot_contact.fewest_steps.SUBGRAPH_EDGES` edges on
        (:func:`~hierplan.planners.robot_contact.fewest_steps.use_subgraph`), on the edges of
        the fewest-steps paths only: the same path (the proof is in
        :mod:`~hierplan.planners.robot_contact.fewest_steps`)."""
        if not fewest_steps.use_subgraph(self.number_of_edges()):
            H = self.digraph()
        else:
            H = self._min_step_graph(s, t)
            if H is None:
                return None
        try:
            return nx.dijkstra_path(H, s, t, weight=weight)
        except nx.NetworkXNoPath:
            return None

    def _min_step_graph(self, s: int, t: int) -> nx.DiGraph | None:
        """The ``networkx.DiGraph`` of the edges (not removed) on the paths with the fewest
        edges from ``s`` to ``t``, added in this graph's order with :meth:`digraph`'s
        attributes; ``None`` when ``t`` cannot be reached. Kept for :meth:`edge_data`."""
        src, dst = self._arrays()
        last = self._last_min_steps
        if last is not None and last[:2] == (s, t) and len(src) == last[2]:
            # only removals since the last search: the paths of its fewest steps left are
            # along its edges (fewest_steps.min_step_edges_after_removal)
            at, H = last[3:]
            now = fewest_steps.min_step_edges_after_removal(
                self._n, src, dst, s, t, at, self._dead_mask()
            )
            if now is not None:
                gone = np.setdiff1d(at, now, assume_unique=True)
                H.remove_edges_from(set(zip(src[gone].tolist(), dst[gone].tolist(), strict=True)))
                self._last_min_steps = (s, t, len(src), now, H)
                self._subgraph = H
                return H
        live, a, b = self._live_edges()
        on = fewest_steps.min_step_edges(self._n, a, b, s, t)
        if on is None:
            return None
        at = on if live is None else live[on]
        H = nx.DiGraph()
        H.add_nodes_from((s, t))
        # each edge's operation (a pose's transits, a motion's transfers), in order
        ends = np.array([op[-1] for op in self._ops], dtype=np.int64)
        which = np.searchsorted(ends, at, side="right")
        cuts = np.flatnonzero(np.diff(which)) + 1
        for group in np.split(np.arange(len(at)), cuts):
            if not len(group):
                continue
            op = self._ops[int(which[group[0]])]
            e = at[group]
            pairs = zip(src[e].tolist(), dst[e].tolist(), strict=True)
            if op[0] == "pose":
                H.add_edges_from(pairs, kind="transit")
            else:
                H.add_edges_from(pairs, kind="transfer", motion=op[1])
        self._subgraph = H
        self._last_min_steps = (s, t, len(src), at, H)
        return H

    def to_networkx(self) -> nx.DiGraph:
        """The graph as a ``networkx.DiGraph``, nodes and edges added in the order they were
        added here (so with the same successor order)."""
        G = nx.DiGraph()
        labels = self.nodes
        for op in self._ops:
            if op[0] == "pose":
                _, j, first, end, e0, e1 = op
                G.add_nodes_from(labels[first:end], pose_index=j)
                G.add_edges_from(
                    ((labels[a], labels[b]) for a, b in self._edges(e0, e1)), kind="transit"
                )
            else:
                _, motion, e0, e1 = op
                G.add_edges_from(
                    ((labels[a], labels[b]) for a, b in self._edges(e0, e1)),
                    kind="transfer",
                    motion=motion,
                )
        return G


def add_pose_nodes(G: RobotContactGraph, pd: PoseData, n: int, counts: dict[str, int]) -> None:
    """Adds the pose's nodes and its transit edges (both directions) to ``G``."""
    before = G.transit_edges
    G.add_pose(pd)
    counts["transit"] += G.transit_edges - before


def add_transfer_edges(
    ctx: Context,
    G: RobotContactGraph,
    tr: Transfer,
    a: PoseData,
    b: PoseData,
    n: int,
    counts: dict[str, int],
) -> None:
    """Adds the transfer edges of ``tr`` from pose ``a`` to pose ``b`` to ``G``."""
    before = G.transfer_edges
    G.add_transfers(ctx, tr, a, b)
    counts["transfer"] += G.transfer_edges - before
