"""The object-pose stage's outcome: status, counts, result, and its lazy source of paths (IV-B).

The search of the object-pose graph is a ``networkx`` shortest path (Yen's
``shortest_simple_paths`` for the next ones) with the pose metric; in-layer edges are added
unchecked and checked only when a path needs them (:class:`PathSource`, after Bohlin and
Kavraki's Lazy PRM). An :class:`ObjectPoseResult` holds one pose path and gives the next ones
(:meth:`ObjectPoseResult.next_path`) from the same source.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from hierplan.contacts import ContactState, state_to_list
from hierplan.geometry import wrap_angle
from hierplan.motion import Motion
from hierplan.planners.object_pose.extraction import extract_path
from hierplan.planners.object_pose.primitives import PoseNode, motion_to_dict, primitive_key
from hierplan.scenario import Scenario


class OPGStatus(enum.Enum):
    """Outcome of :func:`plan_object_poses`."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass
class OPGCounts:
    """Sizes and effort of one OPG.

    Attributes:
        nodes: graph nodes (samples, transition and extension nodes, start and goal).
        edges: directed graph edges when the path was found (an in-layer connection counts
            twice, once per direction), the ``unchecked_edges`` included.
        sampled: nodes from pose sampling.
        transition: nodes made by transition perturbations.
        extension: free-state nodes pushed along the tangents of broken contacts.
        witness: nodes of the object-contact stage's transition witnesses reused.
        path_graph_nodes: graph nodes on the returned path (the paper's "nodes in path").
        path_nodes: poses on the returned path including waypoints between primitives.
        motions: primitives on the returned path (``path_nodes - 1``).
        motions_checked: primitives checked while building the graph.
        validity_programs: IPOPT solves spent on sampling.
        unstable_nodes: contact-state nodes the environment alone cannot hold
            (:func:`support_costs`).
        unchecked_edges: in-layer edges not checked yet (lazy evaluation): those the search
            did not need; checked when the whole graph is asked for.
        nodes_per_layer: graph nodes in each layer.
    """

    nodes: int = 0
    edges: int = 0
    sampled: int = 0
    transition: int = 0
    extension: int = 0
    witness: int = 0
    path_graph_nodes: int = 0
    path_nodes: int = 0
    motions: int = 0
    motions_checked: int = 0
    validity_programs: int = 0
    unstable_nodes: int = 0
    unchecked_edges: int = 0
    nodes_per_layer: list[int] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class PathSource:
    """The shared iterator of simple paths of one graph, in order of cost, each once, never
    through an avoided edge (avoiding more edges restarts the iteration on the smaller graph;
    paths already given are not given again).

    Edges added unchecked (attribute ``lazy``, weight a lower bound of their cost) are checked
    by ``check`` when a path needs them (lazy evaluation, after Bohlin and Kavraki's Lazy PRM):
    the first path is a Dijkstra shortest path over the graph, its unchecked edges are checked
    (an edge that fails is removed, one that passes gets its true cost) and the search repeats
    until the path found has only checked edges, which makes it a shortest path of the fully
    checked graph. Later paths follow Yen's algorithm lazily in the same way: a path with
    unchecked edges has them checked and the iteration restarts, so each path given is the
    cheapest of the checked graph not given before, without checking every edge.
    """

    def __init__(
        self,
        graph: nx.DiGraph,
        source: Any,
        target: Any,
        check: Any = None,
        counts: OPGCounts | None = None,
        radius: float | None = None,
    ) -> None:
        self._it: Iterator[list[Any]] | None = None
        self.graph, self.source, self.target = graph, source, target
        self.radius = radius
        self.counts = counts  # the builder's, kept current by ``check``
        self.avoided: set[tuple[Any, Any]] = set()
        self.given: set[tuple[Any, ...]] = set()
        self._check = check
        self.unchecked = sum(1 for _, _, lz in graph.edges(data="lazy") if lz is not None)

    def check_all(self) -> None:
        """Checks every edge still unchecked."""
        if self.unchecked and self._check is not None:
            self._check([(u, v) for u, v, lz in self.graph.edges(data="lazy") if lz is not None])
            self.unchecked = 0
            self._it = None

    def avoid(self, edges: Iterable[tuple[Any, Any]]) -> None:
        new = {tuple(e) for e in edges} - self.avoided
        if new:
            self.avoided |= new
            self._it = None

    def _weight(self) -> Any:
        """The search weight: the edge's ``weight``, avoided edges hidden (a function, faster
        than a restricted view of the graph)."""
        avoided = self.avoided
        if not avoided:
            return "weight"
        return lambda u, v, d: None if (u, v) in avoided else d["weight"]

    def _count_unchecked(self) -> None:
        if self.counts is not None:
            self.unchecked = self.counts.unchecked_edges
        else:
            self.unchecked = sum(1 for _, _, lz in self.graph.edges(data="lazy") if lz is not None)

    def _to_target(self) -> Any:
        """A* heuristic (``radius`` given): the pose metric from a node to the target,
        ``|p - p_goal| + radius |wrap(theta - theta_goal)|``. Every edge costs at least the
        metric between its ends (each primitive its centre's path, at least the chord, plus
        ``radius |dtheta|``, plus :data:`~hierplan.planners.object_pose.primitives.MOTION_COST_M`
        (1 cm), which covers the node merge tolerance by which a primitive's end may miss its
        node), and the metric obeys the triangle inequality, so the heuristic never
        overestimates and is consistent: A* returns a shortest path, as Dijkstra does."""
        if self.radius is None:
            return None
        nodes = self.graph.nodes
        goal = np.asarray(nodes[self.target]["node"].pose, dtype=float)
        gx, gy, gth, r = float(goal[0]), float(goal[1]), float(goal[2]), self.radius
        memo: dict[Any, float] = {}

        def h(v: Any, _: Any) -> float:
            c = memo.get(v)
            if c is None:
                X = nodes[v]["node"].pose
                c = memo[v] = math.hypot(X[0] - gx, X[1] - gy) + r * abs(
                    float(wrap_angle(X[2] - gth))
                )
            return c

        return h

    def _lazy_first(self) -> list[Any] | None:
        G = self.graph
        h = self._to_target()
        while True:
            try:
                if h is None:
                    path = nx.dijkstra_path(G, self.source, self.target, self._weight())
                else:
                    path = nx.astar_path(G, self.source, self.target, h, self._weight())
            except (nx.NetworkXNoPath, nx.NodeNotFound):
                return None
            lazy = [(u, v) for u, v in zip(path[:-1], path[1:], strict=True) if "lazy" in G[u][v]]
            if not lazy:
                return path
            self._check(lazy)
            self._count_unchecked()

    def next(self) -> list[Any] | None:
        if not self.given and self.unchecked and self._check is not None:
            path = self._lazy_first()
            if path is not None:
                self.given.add(tuple(path))
                return path
        G = self.graph
        while True:
            if self._it is None:
                self._it = nx.shortest_simple_paths(G, self.source, self.target, self._weight())
            try:
                path = next(self._it)
            except (StopIteration, nx.NetworkXNoPath, nx.NodeNotFound):
                return None
            if tuple(path) in self.given:
                continue
            lazy = [(u, v) for u, v in zip(path[:-1], path[1:], strict=True) if "lazy" in G[u][v]]
            if lazy and self._check is not None:
                # Lazy Yen: the path's unchecked edges are checked; a removed edge or a raised
                # weight changes the order of the paths, so the iteration restarts (the paths
                # already given are skipped). A path returned has only checked edges and is
                # the cheapest not given yet, as Yen on the fully checked graph would give.
                self._check(lazy)
                self._count_unchecked()
                self._it = None
                continue
            self.given.add(tuple(path))
            return path


@dataclass(eq=False)
class ObjectPoseResult:
    """Outcome of :func:`plan_object_poses`; truthy iff a pose path was found.

    Attributes:
        status: FOUND, NO_PATH or TIMEOUT.
        reason: why there is no path (empty when found).
        graph: the OPG (``networkx.DiGraph``): node attribute ``node`` (a :class:`PoseNode`),
            edge attributes ``connection`` (a :class:`Connection`) and ``weight``.
        path: the pose path, waypoints included; consecutive poses are joined by ``motions``.
        motions: one :class:`~hierplan.motion.Motion` per consecutive pair of ``path``.
        graph_path: the graph nodes of the path.
        counts: sizes and effort.
        time_s: wall-clock time of graph construction and search.
        contact_path: the contact-state path it follows.
        seed: the random seed used.
        rank: 0 for the shortest path, ``k`` for the ``k``-th further one.
        blocked: when no pose of state ``i + 1`` of the contact path could be reached, the
            transition ``(i, S_i, S_{i+1})`` where the search front stopped (a backtracking
            planner may avoid contact paths with it); ``None`` otherwise.
        stage: always ``object_pose``.
    """

    status: OPGStatus
    reason: str
    _graph: nx.DiGraph
    path: list[PoseNode]
    motions: list[Motion]
    graph_path: list[Any]
    counts: OPGCounts
    time_s: float
    contact_path: list[ContactState]
    seed: int
    rank: int = 0
    blocked: tuple[int, ContactState, ContactState] | None = None
    stage: str = "object_pose"
    _source: PathSource | None = field(default=None, repr=False)
    _rerun: Any = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return self.status is OPGStatus.FOUND

    @property
    def graph(self) -> nx.DiGraph:
        """The OPG with every edge checked. In-layer edges the search did not need are checked
        on first access (:class:`PathSource`); the search itself never needs this."""
        if self._source is not None:
            self._source.check_all()
        return self._graph

    def next_path(self, avoid: Iterable[tuple[Any, Any]] = ()) -> ObjectPoseResult:
        """The next-cheapest simple path of the same graph (backtracking from a later stage).

        Args:
            avoid: graph edges ``(u, v)`` the path must not use, from now on (with those
                avoided before), e.g. :meth:`edges_through` motions a later stage found
                infeasible.

        Returns a result with status NO_PATH when no further path exists.
        """
        t0 = time.perf_counter()
        if self._source is not None:
            self._source.avoid(avoid)
        nodes = None if self._source is None else self._source.next()
        if nodes is None:
            return replace_path(self, None, OPGStatus.NO_PATH, "no further pose path", t0)
        return replace_path(self, nodes, OPGStatus.FOUND, "", t0)

    def edges_through(self, keys: set[tuple]) -> list[tuple[Any, Any]]:
        """The graph edges whose connection has a primitive with a :func:`motion_key` in
        ``keys`` (an unchecked edge: one of its options has), without checking any edge."""
        if not keys:
            return []
        out = []
        for u, v, d in self._graph.edges(data=True):
            if "connection" in d:
                prims = d["connection"].primitives
            else:  # unchecked: any of its options could be the connection
                prims = [p for option in d["lazy"][1] for p, _, _ in option]
                if u != d["lazy"][0]:  # the options go from the pair's first node
                    prims = [p.reversed() for p in prims]
            if any(primitive_key(p) in keys for p in prims):
                out.append((u, v))
        return out

    def resample(self, seed: int) -> ObjectPoseResult:
        """A new OPG for the same contact path and settings, sampled with ``seed``."""
        return self._rerun(seed)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: status, counts, contact path, pose path and motions."""
        return {
            "stage": self.stage,
            "status": self.status.value,
            "reason": self.reason,
            "seed": self.seed,
            "rank": self.rank,
            "blocked": None
            if self.blocked is None
            else {
                "index": self.blocked[0],
                "from": state_to_list(self.blocked[1]),
                "to": state_to_list(self.blocked[2]),
            },
            "time_s": self.time_s,
            "counts": self.counts.to_dict(),
            "contact_path": [state_to_list(s) for s in self.contact_path],
            "path": [n.to_dict() for n in self.path],
            "motions": [motion_to_dict(m) for m in self.motions],
        }


def replace_path(
    res: ObjectPoseResult,
    nodes: list[Any] | None,
    status: OPGStatus,
    reason: str,
    t0: float,
) -> ObjectPoseResult:
    """A result for the graph path ``nodes`` of ``res``'s graph (no path when ``None``) with
    ``status`` and ``reason``, its counts, and a rank one higher, timed from ``t0``."""
    live = res._source.counts if res._source is not None else None
    counts = OPGCounts(**{**(live or res.counts).__dict__})
    if nodes is None:
        path, motions, gp = [], [], []
    else:
        path, motions = extract_path(_scenario_of(res), res._graph, nodes)
        gp = list(nodes)
    counts.path_graph_nodes = len(gp)
    counts.path_nodes = len(path)
    counts.motions = len(motions)
    return ObjectPoseResult(
        status=status,
        reason=reason,
        _graph=res._graph,
        path=path,
        motions=motions,
        graph_path=gp,
        counts=counts,
        time_s=time.perf_counter() - t0,
        contact_path=res.contact_path,
        seed=res.seed,
        rank=res.rank + 1,
        blocked=res.blocked,
        _source=res._source,
        _rerun=res._rerun,
    )


def _scenario_of(res: ObjectPoseResult) -> Scenario:
    return res._graph.graph["scenario"]
