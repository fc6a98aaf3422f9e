"""Object-pose planner: the object-pose graph (OPG) along a contact-state path (paper IV-B, Fig. 8).

Given a path ``pi_oc = (S_0, ..., S_L)`` of object-contact states, the planner builds a layered
directed graph whose nodes are object-pose states ``(p, S_i)`` (layer ``i``) and searches it for
a pose path from the start to the goal pose:

1. **Sampling.** ``poses_per_state`` poses per layer that realise ``S_i`` and are collision-free,
   from :meth:`ValidityChecker.sample_poses` (seeded per layer); the start and goal poses are
   nodes of the first and last layer. Poses closer than :data:`DUPLICATE_TOL` merge.
2. **Transitions (Fig. 8, steps 2-3)** between consecutive layers, in both directions:
   *breaking* -- each pose of the more-constrained state is moved by a small pure rotation about,
   or translation along, the contacts that the less-constrained state keeps (lifting off along
   the contact normals when it is the free state); *making* -- each pose of the less-constrained
   state is rotated about or slid along its kept contact until the new contact is made, the step
   solved in closed form from the new contact's signed gap (a sinusoid of the angle along a
   rotation, linear along a slide). The new pose becomes a node of the other layer, connected to
   its origin; a directed edge always points from layer ``i`` to ``i + 1`` so that every graph
   path follows ``pi_oc`` exactly. The graph is built layer by layer and the build stops, with
   :attr:`ObjectPoseResult.blocked` set, when no pose of the next layer can be reached.
3. **Connections within a layer** (Fig. 8, steps 1 and 3) by contact-preserving motions after Ji
   and Xiao, each one or two pure primitives (extra waypoints are kept on the edge):

   * vertex-edge ``(v_i, e_j)``: rotate about the vertex, slide it along ``e_j``;
   * edge-vertex ``(e_i, v_j)``: rotate about the obstacle vertex, slide ``e_i`` over it;
   * edge-edge: translate along the edge;
   * two PCs with one degree of freedom (a family ``t(theta)`` solved in closed form): alternate
     a rotation about one contact with a slide along it, each step small enough that the other
     contact opens by at most :data:`ZIGZAG_GAP_FRACTION` of the contact tolerance;
   * the free state: prehensile straight-line moves, plus nodes pushed out along the tangents of
     the contacts that were just broken (so a box lifted in a narrow slot can leave it).

   Each node is connected to its ``neighbours`` nearest nodes of its layer (all of them with
   ``neighbours=None``), one-DOF families to their neighbours in ``theta``.
4. **Search.** ``networkx`` shortest path (Yen's ``shortest_simple_paths`` for the next ones) with
   the pose metric of :func:`motion_cost`: per primitive, the arc length travelled by the centre
   of mass plus ``r |dtheta|`` (``r`` the object radius) plus :data:`MOTION_COST_M`; an edge into
   a node of a contact state at which the environment alone cannot hold the object against
   gravity (the stabilisation QP, eqs. 1-2, without fingers: :func:`support_costs`) costs
   ``unstable_pose_cost`` more (:data:`UNSTABLE_POSE_COST_M`; 0 gives the pure pose metric)
   when other nodes of its layer are held by the environment.
   The robot must hold the object at such a pose, and a regrasp there (a transit) needs fingers
   that hold it alone, so paths that stop where the object rests are preferred: on the shelf,
   the box is slid to where it still lies on the board and then grasped, not pulled out until it
   hangs on the board's edge, where two fingers cannot change their grip.

Every primitive is checked before it becomes part of an edge: the contact state detected at
samples no more than :data:`SAMPLE_SPACING_M` of vertex travel apart must be the claimed one (or,
for a transition, the old state then the new one), and the collision core's conservative swept
check must pass (for a rotation about a contact, the contact's own obstacle is tested with the
contact's separating line, which is exact for convex polygons).

Each motion of the returned path is a :class:`~hierplan.motion.Motion`; ``motion.extra`` holds
``contact_points`` (the environment contact points at its start), ``modes`` (per point:
``sticking``, ``sliding``, ``breaking``, or ``making`` for a point that is within the contact
tolerance but apart and approaching, which carries no force during the motion), and the start
and end states.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contact_detection import environment_contact_points
from hierplan.contacts import (
    FREE,
    ContactPoint,
    ContactState,
    PrincipalContact,
    detect_pcs,
    pc_contains,
    state_contains,
    state_key,
    state_to_list,
    state_to_str,
)
from hierplan.geometry import (
    Pose,
    rotate_pose_about,
    rotate_vectors,
    transform_points,
    wrap_angle,
)
from hierplan.motion import MODE_SPEED_TOL, Motion, rotation_about, translation
from hierplan.programs.force_feasibility import (
    ForceFeasibilitySolver,
    environment_force_contacts,
)
from hierplan.programs.geometric_validity import (
    ValidityChecker,
    edge_edge_orientation,
    realizes,
)
from hierplan.scenario import Scenario

SAMPLE_SPACING_M = 5e-4
"""Largest vertex travel (m) between two samples at which a motion's contact state is detected."""

MOTION_COST_M = 0.01
"""Cost (m) added per motion primitive, so that paths with fewer primitives are preferred."""

UNSTABLE_POSE_COST_M = 0.1
"""Extra cost (m) of entering a pose of a contact state that the environment alone cannot hold
(the object would fall or slide without fingers): about the length of a short slide."""

DUPLICATE_TOL = 1e-7
"""Poses of one layer closer than this (pose metric, m) are one node."""

BREAK_TRAVELS = (3.0, 6.0, 12.0)
"""Largest vertex travels, in contact tolerances, tried for a contact-breaking perturbation."""

ZIGZAG_GAP_FRACTION = 0.5
"""Largest gap, in contact tolerances, a one-DOF family step may open at its other contact."""

ZIGZAG_MAX_STEPS = 60
"""Most rotation/slide pairs in one connection along a one-DOF family."""

NEIGHBOURS = 6
"""Default number of nearest nodes of its layer each node tries to connect to."""

COARSE_SPACING_M = 0.02
"""Vertex travel of the intervals that the state check tries to prove constant in one piece."""

COARSE_SWEEP_TOL = 1e-3
"""Bulge tolerance of the first, cheap swept check of a rotation (refined when it is not clear)."""

_EPS = 1e-9


class OPGStatus(enum.Enum):
    """Outcome of :func:`plan_object_poses`."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass(frozen=True, eq=False)
class PoseNode:
    """An object-pose state ``(p, S)`` of a pose path.

    Attributes:
        pose: ``X_WO = [x, y, theta]``; along a path ``theta`` is continuous (not wrapped).
        state: the contact state the object is in at ``pose``.
        layer: index of ``state`` in the contact-state path.
        kind: ``start``, ``goal``, ``sample``, ``transition`` (made by a perturbation),
            ``extension`` (a free-state node pushed along a broken contact) or ``waypoint``
            (between the two primitives of one connection).
    """

    pose: Pose
    state: ContactState
    layer: int = 0
    kind: str = "sample"

    def to_dict(self) -> dict[str, Any]:
        return {
            "pose": [float(v) for v in self.pose],
            "state": state_to_list(self.state),
            "layer": self.layer,
            "kind": self.kind,
        }


@dataclass(frozen=True, eq=False)
class Primitive:
    """One pure motion: a translation, a rotation about ``pivot_W``, or a prehensile move."""

    type: str
    X0: Pose
    X1: Pose
    pivot_W: np.ndarray | None = None

    @property
    def dtheta(self) -> float:
        return float(self.X1[2] - self.X0[2])

    def reversed(self) -> Primitive:
        return Primitive(self.type, self.X1, self.X0, self.pivot_W)

    def poses(self, s: np.ndarray) -> np.ndarray:
        """``(K, 3)`` poses at fractions ``s`` of the motion."""
        s = np.asarray(s, dtype=float)
        if self.type == "rotation":
            a = s * self.dtheta
            c, sn = np.cos(a), np.sin(a)
            r = np.asarray(self.X0[:2]) - self.pivot_W
            x = c * r[0] - sn * r[1] + self.pivot_W[0]
            y = sn * r[0] + c * r[1] + self.pivot_W[1]
            return np.stack([x, y, self.X0[2] + a], axis=1)
        return (1.0 - s)[:, None] * np.asarray(self.X0)[None] + s[:, None] * np.asarray(self.X1)[
            None
        ]

    def vertex_travel(self, vertices_O: np.ndarray) -> float:
        """An upper bound on how far any object vertex moves."""
        if self.type == "rotation":
            V = transform_points(self.X0, vertices_O)
            return abs(self.dtheta) * float(np.max(np.hypot(*(V - self.pivot_W).T)))
        d = np.asarray(self.X1, float) - np.asarray(self.X0, float)
        R = float(np.max(np.hypot(vertices_O[:, 0], vertices_O[:, 1])))
        return float(np.hypot(d[0], d[1])) + R * abs(float(d[2]))


def motion_cost(prim: Primitive, radius: float) -> float:
    """The pose metric of one primitive: centre-of-mass path length + ``radius |dtheta|`` + a
    constant :data:`MOTION_COST_M`.

    >>> p = Primitive("translation", np.zeros(3), np.array([0.3, 0.4, 0.0]))
    >>> round(motion_cost(p, 0.1), 6)
    0.51
    """
    dth = abs(prim.dtheta)
    if prim.type == "rotation":
        arm = float(np.hypot(*(np.asarray(prim.X0[:2]) - prim.pivot_W)))
        path = arm * dth
    else:
        path = float(np.hypot(*(np.asarray(prim.X1[:2]) - np.asarray(prim.X0[:2]))))
    return path + radius * dth + MOTION_COST_M


@dataclass(eq=False)
class Connection:
    """A checked motion between two graph nodes: one or more primitives through waypoints.

    ``states[k]`` is the contact state at ``waypoints[k]``; ``primitives[k]`` goes from waypoint
    ``k`` to ``k + 1``.
    """

    primitives: list[Primitive]
    states: list[ContactState]
    kind: str
    cost: float

    @property
    def waypoints(self) -> list[Pose]:
        return [p.X0 for p in self.primitives] + [self.primitives[-1].X1]

    def reversed(self) -> Connection:
        return Connection(
            [p.reversed() for p in reversed(self.primitives)],
            list(reversed(self.states)),
            self.kind,
            self.cost,
        )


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


class _PathSource:
    """The shared iterator of simple paths of one graph, in order of cost, each once, never
    through an avoided edge (avoiding more edges restarts the iteration on the smaller graph;
    paths already given are not given again).

    Edges added unchecked (attribute ``lazy``, weight a lower bound of their cost) are checked
    by ``check`` when a path needs them (lazy evaluation, after Bohlin and Kavraki's Lazy PRM):
    the first path is a Dijkstra shortest path over the graph, its unchecked edges are checked
    (an edge that fails is removed, one that passes gets its true cost) and the search repeats
    until the path found has only checked edges, which makes it a shortest path of the fully
    checked graph. Every later path first checks the rest (:meth:`check_all`), then follows
    Yen's algorithm.
    """

    def __init__(
        self,
        graph: nx.DiGraph,
        source: Any,
        target: Any,
        check: Any = None,
        counts: OPGCounts | None = None,
    ) -> None:
        self._it: Iterator[list[Any]] | None = None
        self.graph, self.source, self.target = graph, source, target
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

    def _lazy_first(self) -> list[Any] | None:
        G = self.graph
        while True:
            view = nx.restricted_view(G, [], sorted(self.avoided))
            try:
                path = nx.dijkstra_path(view, self.source, self.target, "weight")
            except (nx.NetworkXNoPath, nx.NodeNotFound):
                return None
            lazy = [(u, v) for u, v in zip(path[:-1], path[1:], strict=True) if "lazy" in G[u][v]]
            if not lazy:
                return path
            self._check(lazy)
            self.unchecked = sum(1 for _, _, lz in G.edges(data="lazy") if lz is not None)

    def next(self) -> list[Any] | None:
        if not self.given and self.unchecked and self._check is not None:
            path = self._lazy_first()
            if path is not None:
                self.given.add(tuple(path))
                return path
        self.check_all()
        if self._it is None:
            view = nx.restricted_view(self.graph, [], sorted(self.avoided))
            self._it = nx.shortest_simple_paths(view, self.source, self.target, "weight")
        try:
            while True:
                path = next(self._it)
                if tuple(path) not in self.given:
                    self.given.add(tuple(path))
                    return path
        except (StopIteration, nx.NetworkXNoPath):
            return None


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
    _source: _PathSource | None = field(default=None, repr=False)
    _rerun: Any = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return self.status is OPGStatus.FOUND

    @property
    def graph(self) -> nx.DiGraph:
        """The OPG with every edge checked. In-layer edges the search did not need are checked
        on first access (:class:`_PathSource`); the search itself never needs this."""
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
            return _replace_path(self, None, OPGStatus.NO_PATH, "no further pose path", t0)
        return _replace_path(self, nodes, OPGStatus.FOUND, "", t0)

    def edges_through(self, keys: set[tuple]) -> list[tuple[Any, Any]]:
        """The graph edges whose connection has a primitive with a :func:`motion_key` in
        ``keys``."""
        if not keys:
            return []
        return [
            (u, v)
            for u, v, conn in self.graph.edges(data="connection")
            if any(primitive_key(p) in keys for p in conn.primitives)
        ]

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


def _pose_key(X: Pose) -> tuple[float, float, float]:
    return (round(float(X[0]), 9), round(float(X[1]), 9), round(float(wrap_angle(X[2])), 9))


def motion_key(m: Motion) -> tuple:
    """A motion's type and end poses (angles wrapped, rounded to 1e-9): equal for a motion of a
    pose path and the graph primitive it came from (:func:`primitive_key`), in any OPG."""
    return (m.type, _pose_key(m.X_start), _pose_key(m.X_end))


def primitive_key(p: Primitive) -> tuple:
    """The :func:`motion_key` of the motion made from primitive ``p``."""
    return (p.type, _pose_key(p.X0), _pose_key(p.X1))


def motion_to_dict(m: Motion) -> dict[str, Any]:
    """A motion with its contact modes, as plain data."""
    out = m.to_dict()
    out["X_start"] = [float(v) for v in m.X_start]
    out["X_end"] = [float(v) for v in m.X_end]
    cps = m.extra.get("contact_points", [])
    modes = m.extra.get("modes", [])
    out["contacts"] = [
        {
            "obstacle": cp.obstacle,
            "p_W": [float(v) for v in cp.p_W],
            "n_W": [float(v) for v in cp.n_W],
            "pc": cp.pc.to_dict(),
            "mode": mode,
        }
        for cp, mode in zip(cps, modes, strict=True)
    ]
    out["state_start"] = state_to_list(m.extra.get("state_start", FREE))
    out["state_end"] = state_to_list(m.extra.get("state_end", FREE))
    return out


# ----------------------------------------------------------------------------- PC geometry


def _obs(scenario: Scenario, pc: PrincipalContact):  # noqa: ANN202 - ConvexPolygon
    return scenario.obstacle(pc.obstacle).polygon


def pc_centre(scenario: Scenario, pc: PrincipalContact, X: Pose) -> np.ndarray | None:
    """The world point a rotation keeps ``pc`` about (``None`` for an edge-edge PC).

    Vertex-edge: the object vertex; edge-vertex and vertex-vertex: the obstacle vertex.
    """
    if pc.kind == "vertex-edge":
        return scenario.object.polygon.at(X)[pc.object.index]
    if pc.kind in ("edge-vertex", "vertex-vertex"):
        return np.array(_obs(scenario, pc).vertices[pc.fixed.index], dtype=float)
    return None


def pc_slide(scenario: Scenario, pc: PrincipalContact, theta: float) -> np.ndarray | None:
    """The unit direction a translation keeps ``pc`` along (``None`` for vertex-vertex).

    Vertex-edge and edge-edge: the obstacle edge; edge-vertex: the object edge at ``theta``.
    """
    if pc.kind in ("vertex-edge", "edge-edge"):
        obs = _obs(scenario, pc)
        return obs.edge_vectors[pc.fixed.index] / obs.edge_lengths[pc.fixed.index]
    if pc.kind == "edge-vertex":
        poly = scenario.object.polygon
        return rotate_vectors(theta, poly.edge_vectors[pc.object.index]) / float(
            poly.edge_lengths[pc.object.index]
        )
    return None


def pc_gaps(scenario: Scenario, pc: PrincipalContact, X: np.ndarray) -> np.ndarray:
    """Signed gaps of ``pc`` at poses ``X`` (``(K, 3)``): positive apart, zero touching.

    Vertex-edge: ``n_j . (p_i - a_j)``; edge-vertex: ``n_i(theta) . (q_j - p_i)``; edge-edge: the
    gap of the edge's first vertex to the obstacle edge's line; vertex-vertex: the distance.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    poly = scenario.object.polygon
    obs = _obs(scenario, pc)
    i, j = pc.object.index, pc.fixed.index
    c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
    v = poly.vertices[i]
    p = np.stack([c * v[0] - s * v[1] + X[:, 0], s * v[0] + c * v[1] + X[:, 1]], axis=1)
    if pc.kind in ("vertex-edge", "edge-edge"):
        return (p - obs.vertices[j]) @ obs.normals[j]
    if pc.kind == "edge-vertex":
        n = poly.normals[i]
        N = np.stack([c * n[0] - s * n[1], s * n[0] + c * n[1]], axis=1)
        return np.sum(N * (obs.vertices[j] - p), axis=1)
    return np.hypot(*(p - obs.vertices[j]).T)


def state_centre(scenario: Scenario, state: ContactState, X: Pose) -> np.ndarray | None:
    """A rotation centre that keeps every PC of ``state`` (``None`` if there is none)."""
    if not state:
        return None
    cs = [pc_centre(scenario, pc, X) for pc in state_key(state)]
    if any(c is None for c in cs):
        return None
    if all(float(np.hypot(*(c - cs[0]))) <= _EPS for c in cs):
        return cs[0]
    return None


def state_slide(scenario: Scenario, state: ContactState, theta: float) -> np.ndarray | None:
    """A translation direction that keeps every PC of ``state`` (``None`` if there is none)."""
    if not state:
        return None
    ds = [pc_slide(scenario, pc, theta) for pc in state_key(state)]
    if any(d is None for d in ds):
        return None
    if all(abs(float(ds[0][0] * d[1] - ds[0][1] * d[0])) <= _EPS for d in ds):
        return ds[0]
    return None


def family_pose(scenario: Scenario, state: ContactState, theta: float) -> Pose | None:
    """The pose at angle ``theta`` of a two-PC state whose PCs are vertex-edge or edge-vertex.

    Each such PC is one equation linear in the position ``t`` for fixed ``theta``:
    vertex-edge ``n_j . t = n_j . (a_j - R v_i)``, edge-vertex
    ``n_i(theta) . t = n_i(theta) . (q_j - R p_i)``; two of them fix ``t``. ``None`` when the
    state is not of that kind or the two equations are parallel at ``theta``.
    """
    pcs = state_key(state)
    if len(pcs) != 2 or any(pc.kind not in ("vertex-edge", "edge-vertex") for pc in pcs):
        return None
    poly = scenario.object.polygon
    A = np.zeros((2, 2))
    b = np.zeros(2)
    for k, pc in enumerate(pcs):
        obs = _obs(scenario, pc)
        i, j = pc.object.index, pc.fixed.index
        Rv = rotate_vectors(theta, poly.vertices[i])
        if pc.kind == "vertex-edge":
            n = obs.normals[j]
            A[k], b[k] = n, float(n @ (obs.vertices[j] - Rv))
        else:
            n = rotate_vectors(theta, poly.normals[i])
            A[k], b[k] = n, float(n @ (obs.vertices[j] - Rv))
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    if abs(det) < 1e-6:
        return None
    t = np.linalg.solve(A, b)
    return np.array([t[0], t[1], theta])


def state_freedom(state: ContactState) -> int:
    """Degrees of freedom a state leaves the planar object, counting one constraint per
    vertex-edge or edge-vertex PC and two per edge-edge or vertex-vertex PC.

    >>> from hierplan.geometry import Feature
    >>> state_freedom(frozenset([PrincipalContact("t", Feature("e", 0), Feature("e", 2))]))
    1
    """
    used = sum(2 if pc.kind in ("edge-edge", "vertex-vertex") else 1 for pc in state)
    return 3 - used


def _pose_distance(A: Pose, B: Pose, radius: float) -> float:
    return float(np.hypot(B[0] - A[0], B[1] - A[1])) + radius * abs(float(wrap_angle(B[2] - A[2])))


# ----------------------------------------------------------------------------- state oracle


class StateOracle:
    """Contact states of many poses at once, equal to :func:`detect_pcs` pose by pose.

    The elementary touches that :func:`detect_pcs` derives its PCs from (vertex-vertex,
    vertex-edge and edge-vertex distances within the tolerance, and for an object edge and an
    obstacle edge with two touches whether they face each other and are near-parallel) are
    computed for all poses with numpy. Poses with the same touches have the same PCs, so
    :func:`detect_pcs` runs once per distinct pattern and obstacle; the answers are cached.
    States are returned as integer ids (:meth:`state_id`, :attr:`states_by_id`).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.poly = scenario.object.polygon
        self.tol = scenario.planner.contact_tolerance
        self._cache: dict[tuple[str, bytes], frozenset[PrincipalContact]] = {}
        self._sets: list[frozenset[PrincipalContact]] = [frozenset()]
        self._set_ids: dict[frozenset[PrincipalContact], int] = {frozenset(): 0}
        self._combos: dict[tuple[int, ...], int] = {}
        self.states_by_id: list[ContactState] = []
        self._state_ids: dict[ContactState, int] = {}
        self.detections = 0

    def state_id(self, state: ContactState) -> int:
        sid = self._state_ids.get(state)
        if sid is None:
            sid = self._state_ids[state] = len(self.states_by_id)
            self.states_by_id.append(state)
        return sid

    def codes(self, X: np.ndarray) -> np.ndarray:
        """State ids of the poses ``X`` (``(K, 3)``)."""
        return self.codes_and_distances(X, False)[0]

    def codes_and_distances(
        self, X: np.ndarray, distances: bool = True
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """State ids of the poses ``X`` and, per obstacle, ``(D, cnt)``: ``D`` (``(K, 3 n m)``)
        the vertex-vertex, vertex-edge and edge-vertex distances (a lower bound for poses whose
        bounding box is farther than the tolerance) and ``cnt`` (``(K, n m)``) the touches per
        object edge and obstacle edge."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        K = len(X)
        verts = self.poly.vertices
        nm3 = 3 * self.poly.n
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        V = np.stack(
            [
                c[:, None] * verts[None, :, 0] - s[:, None] * verts[None, :, 1] + X[:, 0, None],
                s[:, None] * verts[None, :, 0] + c[:, None] * verts[None, :, 1] + X[:, 1, None],
            ],
            axis=2,
        )  # (K, n, 2)
        lo, hi = V.min(axis=1), V.max(axis=1)
        tol = self.tol
        per_obstacle = []
        dist: list[tuple[np.ndarray, np.ndarray]] = []
        for o in self.scenario.obstacles:
            Q = o.polygon.vertices
            qlo, qhi = Q.min(axis=0), Q.max(axis=0)
            near = np.all((lo <= qhi + tol) & (qlo <= hi + tol), axis=1)
            if distances:
                gap = np.max(np.maximum(lo - qhi, qlo - hi), axis=1)
                D = np.repeat(gap[:, None], nm3 * o.polygon.n, axis=1)
                cnt_all = np.zeros((K, self.poly.n * o.polygon.n), dtype=np.int8)
                dist.append((D, cnt_all))
            if not np.any(near):
                continue
            idx = np.nonzero(near)[0]
            sig, d, cnt = self._signatures(V[idx], Q, distances)
            if distances:
                D[idx] = d
                cnt_all[idx] = cnt
            starts = np.concatenate([[0], np.nonzero(np.any(sig[1:] != sig[:-1], axis=1))[0] + 1])
            ends = np.append(starts[1:], len(idx))
            code = np.zeros(K, dtype=np.int64)
            for a, b in zip(starts, ends, strict=True):
                key = (o.name, sig[a].tobytes())
                got = self._cache.get(key)
                if got is None:
                    got = detect_pcs(self.poly, o.name, o.polygon, X[int(idx[a])], tol)
                    self.detections += 1
                    self._cache[key] = got
                sid = self._set_ids.get(got)
                if sid is None:
                    sid = self._set_ids[got] = len(self._sets)
                    self._sets.append(got)
                code[idx[a:b]] = sid
            per_obstacle.append(code)
        if not per_obstacle:
            return np.full(K, self.state_id(FREE), dtype=np.int64), dist
        C = np.stack(per_obstacle)
        starts = np.concatenate([[0], np.nonzero(np.any(C[:, 1:] != C[:, :-1], axis=0))[0] + 1])
        ends = np.append(starts[1:], K)
        out = np.empty(K, dtype=np.int64)
        for a, b in zip(starts, ends, strict=True):
            combo = tuple(int(v) for v in C[:, a])
            sid = self._combos.get(combo)
            if sid is None:
                state = frozenset().union(*(self._sets[v] for v in combo))
                sid = self._combos[combo] = self.state_id(state)
            out[a:b] = sid
        return out, dist

    def states(self, X: np.ndarray) -> list[ContactState]:
        """The contact state at each pose of ``X`` (``(K, 3)``)."""
        return [self.states_by_id[int(k)] for k in self.codes(X)]

    def _signatures(
        self, V: np.ndarray, Q: np.ndarray, distances: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Packed touch patterns, one row per pose (``V``: ``(K, n, 2)`` world vertices), and
        with ``distances`` the distances and touch counts of :meth:`codes_and_distances`."""
        tol2 = self.tol * self.tol
        K = len(V)
        ab = np.roll(Q, -1, axis=0) - Q  # (m, 2)
        apx = V[:, :, None, 0] - Q[:, 0]  # (K, n, m)
        apy = V[:, :, None, 1] - Q[:, 1]
        dvv = apx * apx + apy * apy
        vv = dvv <= tol2
        t = np.clip((apx * ab[:, 0] + apy * ab[:, 1]) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        rx, ry = apx - t * ab[:, 0], apy - t * ab[:, 1]
        dve = rx * rx + ry * ry
        ve = dve <= tol2
        e_obj = np.roll(V, -1, axis=1) - V  # (K, n, 2)
        ex, ey = e_obj[:, :, None, 0], e_obj[:, :, None, 1]
        ee2 = ex * ex + ey * ey
        t2 = np.clip(-(apx * ex + apy * ey) / ee2, 0.0, 1.0)
        rx, ry = apx + t2 * ex, apy + t2 * ey
        dev = rx * rx + ry * ry
        ev = dev <= tol2
        i8 = np.int8
        cnt = (
            ve.astype(i8)
            + np.roll(ve, -1, axis=1).astype(i8)
            + ev.astype(i8)
            + np.roll(ev, -1, axis=2).astype(i8)
        )
        dot = ex * ab[:, 0] + ey * ab[:, 1]
        cross = ex * ab[:, 1] - ey * ab[:, 0]
        ee = (cnt >= 2) & (dot < 0.0) & (cross * cross <= 0.01 * ee2 * np.sum(ab * ab, axis=1))
        bits = np.concatenate(
            [vv.reshape(K, -1), ve.reshape(K, -1), ev.reshape(K, -1), ee.reshape(K, -1)], axis=1
        )
        sig = np.packbits(bits, axis=1)
        if not distances:
            return sig, None, None
        d = np.sqrt(np.concatenate([dvv.reshape(K, -1), dve.reshape(K, -1), dev.reshape(K, -1)], 1))
        return sig, d, cnt.reshape(K, -1)


# ----------------------------------------------------------------------------- motion checks

Item = tuple[Primitive, ContactState, ContactState]
"""A primitive with the state it must start in and the state it must end in."""


class MotionChecker:
    """Checks primitives: contact states along them and conservative swept collision.

    Args:
        scenario: the scenario.
        world: its collision world.
        spacing: largest vertex travel between two state samples.
    """

    BLOCK = 20000

    def __init__(
        self, scenario: Scenario, world: CollisionWorld, spacing: float = SAMPLE_SPACING_M
    ) -> None:
        self.scenario = scenario
        self.world = world
        self.oracle = StateOracle(scenario)
        self.spacing = spacing
        self.poly = scenario.object.polygon
        self._subworlds: dict[frozenset[str], CollisionWorld] = {}
        self.checked = 0

    def samples(self, prim: Primitive) -> np.ndarray:
        n = max(1, math.ceil(prim.vertex_travel(self.poly.vertices) / self.spacing))
        return prim.poses(np.linspace(0.0, 1.0, n + 1))

    def states_ok(self, items: Sequence[Item]) -> np.ndarray:
        """Per item: whether the states along it are ``s_from`` throughout (when
        ``s_from == s_to``), or ``s_from`` then ``s_to`` with exactly one switch.

        At least as strict as detecting the state every ``spacing`` of vertex travel: the
        motion is cut into intervals of :data:`COARSE_SPACING_M`; an interval is proven to keep
        one state when every feature pair's distance stays on one side of the tolerance (the
        distances change no faster than the vertex travel) or is zero at its ends and middle
        (a contact the primitive keeps exactly); the other intervals are sampled every
        ``spacing``.
        """
        ok = np.zeros(len(items), dtype=bool)
        if not items:
            return ok
        self.checked += len(items)
        oracle = self.oracle
        want_a = np.array([oracle.state_id(a) for _, a, _ in items])
        want_b = np.array([oracle.state_id(b) for _, _, b in items])
        ends = oracle.codes(np.array([p.X1 for p, _, _ in items]))
        cand = [int(k) for k in np.nonzero(ends == want_b)[0]]
        if not cand:
            return ok
        verts = self.poly.vertices
        travel = np.array([items[k][0].vertex_travel(verts) for k in cand])
        J = np.maximum(1, np.ceil(travel / COARSE_SPACING_M).astype(int))
        Xc = np.vstack(
            [
                items[k][0].poses(np.linspace(0.0, 1.0, 2 * j + 1))
                for k, j in zip(cand, J, strict=True)
            ]
        )
        offsets = np.concatenate([[0], np.cumsum(2 * J + 1)])
        codes_c, dist = oracle.codes_and_distances(Xc)
        item_of_iv = np.repeat(np.arange(len(cand)), J)
        j_of_iv = np.arange(len(item_of_iv)) - np.repeat(np.cumsum(J) - J, J)
        ia = offsets[item_of_iv] + 2 * j_of_iv
        tau = (travel / J)[item_of_iv][:, None] * (1.0 + 1e-9) + 1e-12
        turning = np.array([items[k][0].type != "translation" for k in cand])[item_of_iv]
        proven = np.ones(len(ia), dtype=bool)
        tol = oracle.tol
        for D, cnt in dist:
            da, dm, db = D[ia], D[ia + 1], D[ia + 2]
            kept = (da <= 1e-9) & (dm <= 1e-9) & (db <= 1e-9)
            fa, fb = da - tol, db - tol
            safe = kept | ((fa > 0) & (fb > 0) & (fa + fb > tau))
            safe |= (fa < 0) & (fb < 0) & (-(fa + fb) > tau)
            proven &= np.all(safe, axis=1)
            pair_cnt = np.any(cnt[ia] >= 2, axis=1) | np.any(cnt[ia + 2] >= 2, axis=1)
            proven &= ~(turning & pair_cnt)
        fine_parts: dict[int, list[tuple[int, np.ndarray]]] = {}
        for q in np.nonzero(~proven)[0]:
            c = int(item_of_iv[q])
            j = int(j_of_iv[q])
            n = max(1, math.ceil(float(tau[q, 0]) / self.spacing))
            s = (j + np.linspace(0.0, 1.0, n + 1)[1:-1]) / J[c]
            fine_parts.setdefault(c, []).append((j, s))
        fine_codes: dict[int, dict[int, np.ndarray]] = {}
        if fine_parts:
            chunks = []
            keys = []
            for c, parts in fine_parts.items():
                prim = items[cand[c]][0]
                for j, s in parts:
                    if len(s):
                        chunks.append(prim.poses(s))
                        keys.append((c, j, len(s)))
            if chunks:
                allc = oracle.codes(np.vstack(chunks))
                pos = 0
                for c, j, n in keys:
                    fine_codes.setdefault(c, {})[j] = allc[pos : pos + n]
                    pos += n
        for c, k in enumerate(cand):
            cc = codes_c[offsets[c] : offsets[c + 1]]
            fc = fine_codes.get(c, {})
            a, b = want_a[k], want_b[k]
            if a == b:
                ok[k] = bool(np.all(cc == a)) and all(bool(np.all(v == a)) for v in fc.values())
                continue
            seq = []
            for j in range(J[c]):
                seq.append(cc[2 * j : 2 * j + 1])
                seq.append(fc[j] if j in fc else cc[2 * j + 1 : 2 * j + 2])
            seq.append(cc[-1:])
            full = np.concatenate(seq)
            ok[k] = full[0] == a and full[-1] == b and np.count_nonzero(full[1:] != full[:-1]) == 1
        return ok

    def check(self, prim: Primitive, s_from: ContactState, s_to: ContactState) -> bool:
        """Whether ``prim`` keeps the claimed states and penetrates nothing."""
        return bool(self.states_ok([(prim, s_from, s_to)])[0]) and self.sweep_free(prim)

    def _subworld(self, names: frozenset[str]) -> CollisionWorld:
        w = self._subworlds.get(names)
        if w is None:
            w = CollisionWorld(
                self.poly, [(o.name, o.polygon) for o in self.scenario.obstacles if o.name in names]
            )
            self._subworlds[names] = w
        return w

    def sweep_free(self, prim: Primitive) -> bool:
        """Conservative swept check of one primitive (collision core)."""
        tol = PENETRATION_TOLERANCE
        if prim.type == "translation":
            d = np.asarray(prim.X1[:2]) - np.asarray(prim.X0[:2])
            return self.world.translation_depth(prim.X0, d) <= tol
        if prim.type == "prehensile":
            if self.world.interpolation_depth(prim.X0, prim.X1, COARSE_SWEEP_TOL) <= tol:
                return True
            return self.world.interpolation_depth(prim.X0, prim.X1, tol) <= tol
        c = prim.pivot_W
        dth = prim.dtheta
        V0 = self.poly.at(prim.X0)
        V1 = self.poly.at(prim.X1)
        reach = float(np.max(np.hypot(*(V0 - c).T)))
        rest = []
        for o in self.scenario.obstacles:
            Q = o.polygon.vertices
            # A quick reject: every object point stays within ``reach`` of the pivot.
            gap = np.maximum(np.maximum(Q.min(axis=0) - c, c - Q.max(axis=0)), 0.0)
            if float(np.hypot(*gap)) > reach + 1e-6:
                continue
            if abs(dth) < math.pi - 1e-6 and self._separated_about(o.polygon, prim, V0, V1):
                continue
            rest.append(o.name)
        if not rest:
            return True
        w = self._subworld(frozenset(rest))
        if w.rotation_depth(prim.X0, c, dth, COARSE_SWEEP_TOL) <= tol:
            return True
        return w.rotation_depth(prim.X0, c, dth, tol) <= tol

    def _separated_about(self, obs, prim: Primitive, V0: np.ndarray, V1: np.ndarray) -> bool:  # noqa: ANN001
        """Exact test for a rotation about a point where the object touches convex ``obs``.

        If the pivot is an object vertex on an obstacle edge, that edge's line separates the
        two polygons at every angle iff every object vertex is on its outer side at both ends
        (each vertex's signed distance is a sinusoid of the angle, non-negative on an arc of
        length pi, and the rotation is shorter than pi). Likewise with the object edge's line
        through an obstacle vertex, with the obstacle's vertices.
        """
        c = prim.pivot_W
        Q = obs.vertices
        Qn = np.roll(Q, -1, axis=0)
        if np.any(np.hypot(*(V0 - c).T) <= _EPS):
            for j in range(obs.n):
                a, b = Q[j], Qn[j]
                n = obs.normals[j]
                if abs(float(n @ (c - a))) > 1e-7:
                    continue
                t = float((c - a) @ (b - a)) / float((b - a) @ (b - a))
                if t < -1e-9 or t > 1 + 1e-9:
                    continue
                if np.all((V0 - a) @ n >= -_EPS) and np.all((V1 - a) @ n >= -_EPS):
                    return True
        if np.any(np.hypot(*(Q - c).T) <= _EPS):
            Vn0 = np.roll(V0, -1, axis=0)
            for i in range(self.poly.n):
                a, b = V0[i], Vn0[i]
                e = b - a
                L2 = float(e @ e)
                t = float((c - a) @ e) / L2
                if t < -1e-9 or t > 1 + 1e-9:
                    continue
                n0 = np.array([e[1], -e[0]]) / math.sqrt(L2)
                if abs(float(n0 @ (c - a))) > 1e-7:
                    continue
                n1 = rotate_vectors(prim.dtheta, n0)
                if np.all((Q - c) @ n0 >= -_EPS) and np.all((Q - c) @ n1 >= -_EPS):
                    return True
        return False


# ----------------------------------------------------------------------------- the builder

Option = list[Item]
"""Primitives that together make one connection, each with its start and end states."""


@dataclass
class _NodeData:
    X: Pose
    layer: int
    kind: str
    origin_state: ContactState | None = None  # for free-layer nodes made by breaking
    origin_pose: Pose | None = None


class Transitions:
    """Transition primitives between two neighbouring contact states (Fig. 8, steps 2-3), and
    the checks that select among them.

    *Breaking* moves a pose of the more-constrained state ``Sm`` by a small pure motion that
    keeps the contacts of the less-constrained state ``Sl`` (:meth:`break_options`); *making*
    moves a pose of ``Sl`` along its contacts until ``Sm``'s new contact closes
    (:meth:`make_options`). :meth:`select` runs the checks of :class:`MotionChecker` on groups
    of alternatives; :meth:`witness` finds one checked transition between two sets of poses.
    The object-pose graph uses them for its transition nodes, the object-contact planner to
    verify that an edge of its graph is realised by a motion.

    Args:
        scenario: the scenario.
        mc: the motion checker (its collision world and state oracle).
    """

    def __init__(self, scenario: Scenario, mc: MotionChecker) -> None:
        self.sc = scenario
        self.mc = mc
        self.radius = scenario.object.polygon.radius
        self.tol = scenario.planner.contact_tolerance
        V = np.vstack([o.polygon.vertices for o in scenario.obstacles])
        self.scene_size = float(np.hypot(*(V.max(axis=0) - V.min(axis=0))))

    def connection(self, option: Option, kind: str) -> Connection:
        """The :class:`Connection` of ``option``, costed by :func:`motion_cost`."""
        prims = [p for p, _, _ in option]
        states = [option[0][1]] + [b for _, _, b in option]
        cost = sum(motion_cost(p, self.radius) for p in prims)
        return Connection(prims, states, kind, cost)

    def select(self, groups: list[list[Option]]) -> list[int | None]:
        """Per group, the first option whose every primitive passes the checks.

        Round ``r`` state-checks the ``r``-th option of every group still open, in one batch;
        the swept collision checks run only for options whose states pass.
        """
        out: list[int | None] = [None] * len(groups)
        open_ = list(range(len(groups)))
        r = 0
        while open_:
            open_ = [g for g in open_ if r < len(groups[g])]
            flat = [item for g in open_ for item in groups[g][r]]
            ok = self.mc.states_ok(flat)
            pos = 0
            still = []
            for g in open_:
                n = len(groups[g][r])
                idx = range(pos, pos + n)
                pos += n
                if all(ok[i] for i in idx) and all(self.mc.sweep_free(flat[i][0]) for i in idx):
                    out[g] = r
                else:
                    still.append(g)
            open_ = still
            r += 1
        return out

    def break_options(self, X: Pose, Sm: ContactState, Sl: ContactState) -> list[Option]:
        """Small pure motions from ``X`` (in ``Sm``) that may land in ``Sl`` (Fig. 8, step 2):
        rotations about and slides along the contacts ``Sl`` keeps, or for the free state lifts
        along the contact normals (and their sum)."""
        V = self.sc.object.polygon.at(X)
        prims: list[Primitive] = []
        if Sl:
            c = state_centre(self.sc, Sl, X)
            d = state_slide(self.sc, Sl, float(X[2]))
            for travel in BREAK_TRAVELS:
                step = travel * self.tol
                if c is not None:
                    reach = float(np.max(np.hypot(*(V - c).T)))
                    for sgn in (1.0, -1.0):
                        prims.append(
                            Primitive("rotation", X, rotate_pose_about(X, c, sgn * step / reach), c)
                        )
                if d is not None:
                    for sgn in (1.0, -1.0):
                        Y = np.array([X[0] + sgn * step * d[0], X[1] + sgn * step * d[1], X[2]])
                        prims.append(Primitive("translation", X, Y))
            prims += self.slides_to_vertex(X, Sm, Sl)
        else:
            dirs = [self.away(pc, X) for pc in state_key(Sm)]
            if len(dirs) > 1:
                s = np.sum(dirs, axis=0)
                if float(np.hypot(*s)) > 1e-6:
                    dirs = [s / float(np.hypot(*s)), *dirs]
            for travel in BREAK_TRAVELS:
                step = travel * self.tol
                for u in dirs:
                    Y = np.array([X[0] + step * u[0], X[1] + step * u[1], X[2]])
                    prims.append(Primitive("translation", X, Y))
        return [[(p, Sm, Sl)] for p in prims]

    def slides_to_vertex(self, X: Pose, Sm: ContactState, Sl: ContactState) -> list[Primitive]:
        """Slides that keep ``Sm`` until a contact of ``Sm`` shrinks to ``Sl``'s vertex-vertex
        contact: an object vertex sliding to the end of an obstacle edge, an object edge
        sliding over an obstacle vertex to its end, or two edges sliding apart until only their
        end vertices touch."""
        d = state_slide(self.sc, Sm, float(X[2]))
        if d is None:
            return []
        poly = self.sc.object.polygon
        V = poly.at(X)
        out = []
        for z in state_key(Sl):
            if z in Sm or z.kind != "vertex-vertex":
                continue
            holder = [w for w in Sm if pc_contains(w, z, poly, self.sc.obstacle_polygons)]
            if len(holder) != 1:
                continue
            r = _obs(self.sc, z).vertices[z.fixed.index] - V[z.object.index]
            if float(np.hypot(*r)) > 1e-12 and abs(float(d[0] * r[1] - d[1] * r[0])) <= 1e-9:
                out.append(Primitive("translation", X, np.array([X[0] + r[0], X[1] + r[1], X[2]])))
        return out

    def away(self, pc: PrincipalContact, X: Pose) -> np.ndarray:
        """The direction that moves the object straight off ``pc``."""
        obs = _obs(self.sc, pc)
        if pc.kind in ("vertex-edge", "edge-edge"):
            return obs.normals[pc.fixed.index].copy()
        if pc.kind == "edge-vertex":
            return -rotate_vectors(float(X[2]), self.sc.object.polygon.normals[pc.object.index])
        e1, e2 = obs.vertex_edges(pc.fixed.index)
        s = obs.normals[e1] + obs.normals[e2]
        return s / float(np.hypot(*s))

    def make_options(self, X: Pose, Sl: ContactState, Sm: ContactState) -> list[Option]:
        """Pure motions from ``X`` (in ``Sl``) that keep ``Sl``'s contacts and stop where
        ``Sm``'s new contact is made (the step from the closed-form root of its gap), cheapest
        first."""
        targets = [pc for pc in state_key(Sm) if pc not in Sl]
        if len(targets) != 1 or targets[0].kind == "vertex-vertex":
            return []
        (z,) = targets
        prims: list[Primitive] = []
        if Sl:
            c = state_centre(self.sc, Sl, X)
            d = state_slide(self.sc, Sl, float(X[2]))
            for sgn in (1.0, -1.0):
                if c is not None:
                    s = self.rotation_root(z, X, c, sgn)
                    if s is not None:
                        prims.append(Primitive("rotation", X, rotate_pose_about(X, c, sgn * s), c))
                if d is not None:
                    s = self.translation_root(z, X, sgn * d)
                    if s is not None:
                        Y = np.array([X[0] + sgn * s * d[0], X[1] + sgn * s * d[1], X[2]])
                        prims.append(Primitive("translation", X, Y))
        else:
            u = -self.away(z, X)
            s = self.translation_root(z, X, u)
            if s is not None:
                prims.append(
                    Primitive("translation", X, np.array([X[0] + s * u[0], X[1] + s * u[1], X[2]]))
                )
        prims.sort(key=lambda p: motion_cost(p, self.radius))
        return [[(p, Sl, Sm)] for p in prims]

    def rotation_root(
        self, z: PrincipalContact, X: Pose, c: np.ndarray, sgn: float
    ) -> float | None:
        """Smallest ``s`` in ``(0, pi]`` at which rotating by ``sgn s`` about ``c`` closes ``z``.

        Along a rotation every vertex-edge or edge-vertex gap is ``A cos s + B sin s + C``
        (fitted exactly from three angles); an edge-edge PC closes at its orientation.
        """
        if z.kind == "edge-edge":
            s = float(wrap_angle(sgn * (edge_edge_orientation(self.sc, z) - X[2])))
            s = s if s > 0 else s + 2 * math.pi
            return s if s <= math.pi else None
        P = np.array([rotate_pose_about(X, c, sgn * a) for a in (0.0, math.pi / 2, math.pi)])
        g0, g1, g2 = pc_gaps(self.sc, z, P)
        if g0 <= 1e-12:
            return None
        C = 0.5 * (g0 + g2)
        A = 0.5 * (g0 - g2)
        B = g1 - C
        R = math.hypot(A, B)
        if R < 1e-15 or abs(C) > R:
            return None
        phi, base = math.atan2(B, A), math.acos(-C / R)
        roots = [(phi + base) % (2 * math.pi), (phi - base) % (2 * math.pi)]
        roots = [r for r in roots if 1e-12 < r <= math.pi]
        return min(roots) if roots else None

    def translation_root(self, z: PrincipalContact, X: Pose, u: np.ndarray) -> float | None:
        """Smallest ``s > 0`` at which translating by ``s u`` closes ``z`` (gaps are linear)."""
        if (
            z.kind == "edge-edge"
            and abs(float(wrap_angle(X[2] - edge_edge_orientation(self.sc, z)))) > 1e-9
        ):
            return None
        P = np.array([X, [X[0] + u[0], X[1] + u[1], X[2]]])
        g0, g1 = pc_gaps(self.sc, z, P)
        slope = g1 - g0
        if g0 <= 1e-12 or slope >= -1e-12:
            return None
        s = -g0 / slope
        return s if s <= 2.0 * self.scene_size else None

    def witness(
        self,
        Sa: ContactState,
        Sb: ContactState,
        poses_a: Sequence[Pose],
        poses_b: Sequence[Pose],
    ) -> Connection | None:
        """The cheapest checked transition from a pose of ``Sa`` to a pose of ``Sb``.

        ``Sa`` and ``Sb`` are neighbours (one contains the other). Breaking starts from the
        poses of the more-constrained state, making from those of the less-constrained one;
        the connection returned goes from ``Sa`` to ``Sb`` (``None`` if no option passes).
        """
        poly, polys = self.sc.object.polygon, self.sc.obstacle_polygons
        a_more = state_contains(Sa, Sb, poly, polys)
        Sm, Sl = (Sa, Sb) if a_more else (Sb, Sa)
        poses_m, poses_l = (poses_a, poses_b) if a_more else (poses_b, poses_a)
        breaks = [self.break_options(np.asarray(X, float), Sm, Sl) for X in poses_m]
        makes = [self.make_options(np.asarray(X, float), Sl, Sm) for X in poses_l]
        groups = breaks + makes
        best: Connection | None = None
        for k, (opts, c) in enumerate(zip(groups, self.select(groups), strict=True)):
            if c is None:
                continue
            conn = self.connection(opts[c], "break" if k < len(breaks) else "make")
            if best is None or conn.cost < best.cost:
                best = conn
        if best is None:
            return None
        # break and make connections go from the more- (less-) constrained state's pose
        starts_in_a = (best.kind == "break") == a_more
        return best if starts_in_a else best.reversed()


class _TimeoutError(Exception):
    pass


class _Builder:
    def __init__(
        self,
        scenario: Scenario,
        path: list[ContactState],
        checker: ValidityChecker,
        seed: int,
        k: int,
        deadline: float,
        neighbours: int | None,
        lazy: bool = True,
    ) -> None:
        self.sc = scenario
        self.lazy = lazy
        self.path = path
        self.vc = checker
        self.seed = seed
        self.k = k
        self.deadline = deadline
        self.neighbours = neighbours
        self.world = checker.world
        self.mc = MotionChecker(scenario, self.world)
        self.tr = Transitions(scenario, self.mc)
        self.radius = scenario.object.polygon.radius
        self.tol = scenario.planner.contact_tolerance
        self.G = nx.DiGraph()
        self.layers: list[list[int]] = [[] for _ in path]
        self.nodes: list[_NodeData] = []
        self.counts = OPGCounts()
        self.blocked: int | None = None

    # -------------------------------------------------------------- helpers
    def _tick(self) -> None:
        if time.perf_counter() > self.deadline:
            raise _TimeoutError

    def add_node(self, X: Pose, layer: int, kind: str, **extra: Any) -> tuple[int, bool]:
        X = np.array([X[0], X[1], float(wrap_angle(X[2]))])
        for n in self.layers[layer]:
            if _pose_distance(self.nodes[n].X, X, self.radius) <= DUPLICATE_TOL:
                return n, False
        nid = len(self.nodes)
        self.nodes.append(_NodeData(X, layer, kind, **extra))
        self.layers[layer].append(nid)
        self.G.add_node(nid, node=PoseNode(X, self.path[layer], layer, kind))
        return nid, True

    def add_connection(self, u: int, v: int, conn: Connection, both: bool) -> None:
        """Adds the checked edge ``u -> v`` (and ``v -> u`` reversed, with ``both``); its weight
        is the connection's cost plus the entered node's ``support_cost``
        (:func:`support_costs`)."""
        G = self.G
        G.add_edge(u, v, connection=conn, weight=conn.cost + G.nodes[v].get("support_cost", 0.0))
        if both:
            rev = conn.reversed()
            G.add_edge(v, u, connection=rev, weight=rev.cost + G.nodes[u].get("support_cost", 0.0))

    def add_unchecked(self, u: int, v: int, options: list[Option], kind: str) -> None:
        """Adds ``u <-> v`` unchecked: both directions carry ``lazy = (u, options, kind, lb)``
        and ``lb``, the least cost of the options, as weight (a lower bound: :meth:`check_edges`
        picks the first option that passes, as :meth:`Transitions.select` does)."""
        lb = min(sum(motion_cost(p, self.radius) for p, _, _ in opt) for opt in options)
        item = (u, options, kind, lb)
        self.G.add_edge(u, v, lazy=item, weight=lb)
        self.G.add_edge(v, u, lazy=item, weight=lb)
        self.counts.unchecked_edges += 2

    def check_edges(self, edges: Iterable[tuple[int, int]]) -> None:
        """Checks unchecked edges (both directions of each pair in one batch): a pair with no
        option passing is removed, otherwise it becomes an ordinary checked connection."""
        G = self.G
        pairs: dict[tuple[int, int], tuple] = {}
        for u, v in edges:
            d = G.get_edge_data(u, v)
            if d is None or "lazy" not in d:
                continue
            a, options, kind, _ = d["lazy"]
            pairs.setdefault((a, v if a == u else u), (options, kind))
        if not pairs:
            return
        self._tick()
        keys = list(pairs)
        chosen = self.tr.select([pairs[k][0] for k in keys])
        for (a, b), c in zip(keys, chosen, strict=True):
            options, kind = pairs[(a, b)]
            self.counts.unchecked_edges -= 2
            if c is None:
                G.remove_edge(a, b)
                G.remove_edge(b, a)
                continue
            del G[a][b]["lazy"], G[b][a]["lazy"]
            self.add_connection(a, b, self.tr.connection(options[c], kind), both=True)
        self.counts.motions_checked = self.mc.checked
        self.counts.edges = G.number_of_edges()

    # -------------------------------------------------------------- build
    def build(self) -> None:
        """Samples, transitions and in-layer connections, layer by layer; stops early (setting
        :attr:`blocked`) when no pose of the next layer can be reached from the start."""
        sc = self.sc
        last = len(self.path) - 1
        self.start = self.add_node(sc.X_WO_start, 0, "start")[0]
        self.goal = self.add_node(sc.X_WO_goal, last, "goal")[0]
        self._sample(0)
        for i in range(last + 1):
            if i < last:
                self._sample(i + 1)
                self._tick()
                self._transitions(i)
            self._tick()
            self._connect_layer(i)
            if i < last:
                reach = nx.descendants(self.G, self.start)
                if not any(self.nodes[n].layer == i + 1 for n in reach):
                    self.blocked = i
                    return

    def _sample(self, i: int) -> None:
        """``k`` poses of layer ``i``'s state; a state whose contacts leave no freedom
        (:func:`state_freedom` <= 0) has isolated poses only, so two are asked for there."""
        self._tick()
        solved0 = self.vc.programs_solved
        rng = np.random.default_rng([self.seed, i])
        S = self.path[i]
        k, attempts = (self.k, 4) if state_freedom(S) > 0 else (min(self.k, 2), 2)
        for X in self.vc.sample_poses(S, k, rng, attempts_per_pose=attempts):
            _, new = self.add_node(X, i, "sample")
            self.counts.sampled += int(new)
        self.counts.validity_programs += self.vc.programs_solved - solved0

    # -------------------------------------------------------------- transitions
    def _transitions(self, i: int) -> None:
        """Fig. 8, steps 2-3: break from the more-constrained layer's poses, make from the
        less-constrained layer's poses; the new poses join the other layer."""
        Sa, Sb = self.path[i], self.path[i + 1]
        if state_contains(Sa, Sb, self.sc.object.polygon, self.sc.obstacle_polygons):
            more, less = i, i + 1
        else:
            more, less = i + 1, i
        Sm, Sl = self.path[more], self.path[less]
        origins_m = self._origins(more)
        origins_l = self._origins(less)
        breaks = [self.tr.break_options(self.nodes[n].X, Sm, Sl) for n in origins_m]
        makes = [self.tr.make_options(self.nodes[n].X, Sl, Sm) for n in origins_l]
        self._tick()
        chosen = self.tr.select(breaks + makes)
        for n, opts, c in zip(origins_m, breaks, chosen[: len(breaks)], strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "break")
            extra = {}
            if not Sl:
                extra = {"origin_state": Sm, "origin_pose": self.nodes[n].X}
            nid, new = self.add_node(conn.primitives[-1].X1, less, "transition", **extra)
            self.counts.transition += int(new)
            self._orient(n, more, nid, less, conn)
        for n, opts, c in zip(origins_l, makes, chosen[len(breaks) :], strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "make")
            nid, new = self.add_node(conn.primitives[-1].X1, more, "transition")
            self.counts.transition += int(new)
            self._orient(n, less, nid, more, conn)

    def _origins(self, layer: int) -> list[int]:
        """The poses of ``layer`` that transitions start from: all of them when the layer's
        state has no exact in-state primitive (a one-DOF two-PC family, or no freedom at all),
        so that a path can pass such a layer without moving inside it; otherwise the sampled
        poses and the start and goal (the other nodes reach those by in-state motions)."""
        ids = self.layers[layer]
        if self._connectivity(layer) == "none" or self._connectivity(layer) == "family":
            return list(ids)
        return [n for n in ids if self.nodes[n].kind in ("sample", "start", "goal")]

    def _connectivity(self, layer: int) -> str:
        """How poses of a layer connect: ``free``, ``exact``, ``family`` or ``none``."""
        S = self.path[layer]
        if not S:
            return "free" if self.sc.planner.prehensile else "none"
        X = self.nodes[self.layers[layer][0]].X if self.layers[layer] else self.sc.X_WO_start
        if (
            state_centre(self.sc, S, X) is not None
            or state_slide(self.sc, S, float(X[2])) is not None
        ):
            return "exact"
        pcs = state_key(S)
        if len(pcs) == 2 and all(pc.kind in ("vertex-edge", "edge-vertex") for pc in pcs):
            return "family"
        return "none"

    def _orient(self, origin: int, lo: int, new: int, ln: int, conn: Connection) -> None:
        """Adds the transition edge from the lower layer to the higher one."""
        if lo < ln:
            self.add_connection(origin, new, conn, both=False)
        else:
            self.add_connection(new, origin, conn.reversed(), both=False)

    # -------------------------------------------------------------- in-layer connections
    def _connect_layer(self, i: int) -> None:
        S = self.path[i]
        if not S:
            if not self.sc.planner.prehensile:
                return
            self._extend_free(i)
        ids = self.layers[i]
        if len(ids) < 2:
            return
        how = self._connectivity(i)
        if how == "none":
            return
        if how == "family":
            order = sorted(ids, key=lambda n: (float(self.nodes[n].X[2]), n))
            for a, b in zip(order[:-1], order[1:], strict=True):
                self._tick()
                conn = self._connect_family(self.nodes[a].X, self.nodes[b].X, S)
                if conn is not None:
                    self.add_connection(a, b, conn, both=True)
            return
        pairs = self._near_pairs(ids)
        groups = []
        for a, b in pairs:
            XA, XB = self.nodes[a].X, self.nodes[b].X
            groups.append(self._free_options(XA, XB) if not S else self._exact_options(XA, XB, S))
        self._tick()
        kind = "prehensile" if not S else "in-state"
        if self.lazy:
            for (a, b), opts in zip(pairs, groups, strict=True):
                if opts:
                    self.add_unchecked(a, b, opts, kind)
            return
        for (a, b), opts, c in zip(pairs, groups, self.tr.select(groups), strict=True):
            if c is not None:
                self.add_connection(a, b, self.tr.connection(opts[c], kind), both=True)

    def _near_pairs(self, ids: list[int]) -> list[tuple[int, int]]:
        P = np.array([self.nodes[n].X for n in ids])
        D = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
        D = D + self.radius * np.abs(wrap_angle(P[:, None, 2] - P[None, :, 2]))
        pairs: set[tuple[int, int]] = set()
        k = len(ids) - 1 if self.neighbours is None else min(self.neighbours, len(ids) - 1)
        for a in range(len(ids)):
            order = np.argsort(D[a], kind="stable")
            for b in order[1 : k + 1]:
                pairs.add((min(a, int(b)), max(a, int(b))))
        return [(ids[a], ids[b]) for a, b in sorted(pairs, key=lambda ab: (D[ab[0], ab[1]], ab))]

    def _exact_options(self, XA: Pose, XB: Pose, S: ContactState) -> list[Option]:
        """One or two exact contact-preserving primitives from ``XA`` to ``XB``: a slide, a
        rotation, rotate-then-slide or slide-then-rotate."""
        dth = float(wrap_angle(XB[2] - XA[2]))
        B = np.array([XB[0], XB[1], XA[2] + dth])
        options: list[list[Primitive]] = []

        def along(d: np.ndarray | None, r: np.ndarray) -> bool:
            return d is not None and abs(float(d[0] * r[1] - d[1] * r[0])) <= 1e-9

        if abs(dth) <= 1e-12:
            if along(state_slide(self.sc, S, float(XA[2])), B[:2] - XA[:2]):
                options.append([Primitive("translation", XA, np.array([B[0], B[1], XA[2]]))])
        else:
            c = state_centre(self.sc, S, XA)
            if c is not None:
                Q = rotate_pose_about(XA, c, dth)
                r = B[:2] - Q[:2]
                if float(np.hypot(*r)) <= 1e-10:
                    options.append([Primitive("rotation", XA, Q, c)])
                elif along(state_slide(self.sc, S, float(B[2])), r):
                    Y = np.array([B[0], B[1], Q[2]])
                    options.append(
                        [Primitive("rotation", XA, Q, c), Primitive("translation", Q, Y)]
                    )
            c2 = state_centre(self.sc, S, B)
            if c2 is not None:
                Q2 = rotate_pose_about(B, c2, -dth)
                Q2 = np.array([Q2[0], Q2[1], XA[2]])
                r = Q2[:2] - XA[:2]
                if float(np.hypot(*r)) > 1e-10 and along(state_slide(self.sc, S, float(XA[2])), r):
                    rot = Primitive("rotation", Q2, rotate_pose_about(Q2, c2, dth), c2)
                    options.append([Primitive("translation", XA, Q2), rot])
        return [[(p, S, S) for p in prims] for prims in options]

    def _free_options(self, XA: Pose, XB: Pose) -> list[Option]:
        dth = float(wrap_angle(XB[2] - XA[2]))
        prim = Primitive("prehensile", XA, np.array([XB[0], XB[1], XA[2] + dth]))
        return [[(prim, FREE, FREE)]]

    def _connect_family(self, XA: Pose, XB: Pose, S: ContactState) -> Connection | None:
        """Along a one-DOF two-PC family: alternate a rotation about one contact and a slide
        along it, each step opening the other contact by at most ``ZIGZAG_GAP_FRACTION``
        tolerances (the step is sized with the closed-form family and gaps, then every
        primitive is checked)."""
        pcs = state_key(S)
        g_max = ZIGZAG_GAP_FRACTION * self.tol
        total = float(wrap_angle(XB[2] - XA[2]))
        if abs(total) <= 1e-12:
            return None
        sign = 1.0 if total > 0 else -1.0
        th_end = XA[2] + total
        P = np.asarray(XA, dtype=float)
        option: Option = []
        h = abs(total)
        while abs(th_end - P[2]) > 1e-12:
            h = min(h, abs(th_end - P[2]))
            if h < 1e-6 or len(option) >= 2 * ZIGZAG_MAX_STEPS:
                return None
            th = P[2] + sign * h
            last = abs(th_end - th) <= 1e-12
            P1 = np.array([XB[0], XB[1], th_end]) if last else family_pose(self.sc, S, th)
            step = None if P1 is None else self._zigzag_step(P, P1, pcs, S, g_max)
            if step is None:
                h *= 0.5
                continue
            option += step
            P = P1
            h *= 1.5
        self._tick()
        if self.tr.select([[option]])[0] is None:
            return None
        return self.tr.connection(option, "in-state")

    def _zigzag_step(
        self,
        P: Pose,
        P1: Pose,
        pcs: Sequence[PrincipalContact],
        S: ContactState,
        g_max: float,
    ) -> Option | None:
        """The two-primitive decomposition of the family step ``P -> P1`` whose intermediate
        pose keeps the other contact open by the least gap in ``[0, g_max]``."""
        dth = float(P1[2] - P[2])
        options: list[tuple[float, Option]] = []
        for z, w in ((pcs[0], pcs[1]), (pcs[1], pcs[0])):
            c = pc_centre(self.sc, z, P)
            Q = rotate_pose_about(P, c, dth)
            first = [
                Primitive("rotation", P, Q, c),
                Primitive("translation", Q, np.array([P1[0], P1[1], Q[2]])),
            ]
            options.append((float(pc_gaps(self.sc, w, Q)[0]), [(p, S, S) for p in first]))
            c1 = pc_centre(self.sc, z, P1)
            Q1 = rotate_pose_about(P1, c1, -dth)
            Q1 = np.array([Q1[0], Q1[1], P[2]])
            second = [
                Primitive("translation", P, Q1),
                Primitive("rotation", Q1, rotate_pose_about(Q1, c1, dth), c1),
            ]
            options.append((float(pc_gaps(self.sc, w, Q1)[0]), [(p, S, S) for p in second]))
        viable = sorted((o for o in options if 0.0 <= o[0] <= g_max), key=lambda o: o[0])
        return viable[0][1] if viable else None

    def _extend_free(self, i: int) -> None:
        """Free-layer nodes pushed along the tangents of the contacts a transition broke."""
        L = 2.0 * self.radius
        origins, groups = [], []
        for n in list(self.layers[i]):
            nd = self.nodes[n]
            if nd.kind != "transition" or nd.origin_state is None:
                continue
            dirs = []
            for pc in state_key(nd.origin_state):
                d = pc_slide(self.sc, pc, float(nd.X[2]))
                if d is not None:
                    dirs += [d, -d]
                dirs.append(self.tr.away(pc, nd.origin_pose))
            for d in dirs:
                opts = []
                for frac in (1.0, 0.5, 0.25):
                    Y = np.array([nd.X[0] + frac * L * d[0], nd.X[1] + frac * L * d[1], nd.X[2]])
                    opts.append([(Primitive("prehensile", nd.X, Y), FREE, FREE)])
                origins.append(n)
                groups.append(opts)
        self._tick()
        for n, opts, c in zip(origins, groups, self.tr.select(groups), strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "prehensile")
            nid, new = self.add_node(conn.primitives[-1].X1, i, "extension")
            if new:
                self.counts.extension += 1
                self.add_connection(n, nid, conn, both=True)


# ----------------------------------------------------------------------------- path extraction


def _contact_modes(
    scenario: Scenario, motion: Motion, state: ContactState
) -> tuple[list[ContactPoint], list[str]]:
    """Per environment contact point at the start of ``motion``: its mode.

    :meth:`Motion.contact_mode` decides, except for a point it finds moving into its obstacle:
    a point of a vertex-vertex PC that moves along the other obstacle edge at that corner leaves
    this edge's face (``breaking``); a point within the tolerance but apart (a one-DOF family
    step) is ``making``: it closes, carrying no force until it touches.
    """
    cps = environment_contact_points(scenario, motion.X_start, state)
    modes = []
    for k, cp in enumerate(cps):
        mode = motion.contact_mode(cp)
        if mode is None and cp.pc.kind == "vertex-vertex":
            v = motion.point_velocity(cp.p_W)
            scale = max(1.0, float(np.hypot(*(cp.p_W - np.asarray(motion.X_start[:2])))))
            others = [o for j, o in enumerate(cps) if j != k and o.pc == cp.pc]
            if others and all(float(v @ o.n_W) >= -MODE_SPEED_TOL * scale for o in others):
                mode = "breaking"
        if mode is None:
            gap = float(pc_gaps(scenario, cp.pc, motion.X_start)[0])
            mode = "making" if gap > 1e-9 else "penetrating"
        modes.append(mode)
    return cps, modes


def _extract(
    scenario: Scenario, G: nx.DiGraph, nodes: list[Any]
) -> tuple[list[PoseNode], list[Motion]]:
    first: PoseNode = G.nodes[nodes[0]]["node"]
    X = np.asarray(first.pose, dtype=float)
    path = [first]
    motions: list[Motion] = []
    for u, v in zip(nodes[:-1], nodes[1:], strict=True):
        conn: Connection = G.edges[u, v]["connection"]
        shift = float(X[2] - conn.primitives[0].X0[2])
        layer_u, layer_v = G.nodes[u]["node"].layer, G.nodes[v]["node"].layer
        for k, prim in enumerate(conn.primitives):
            if prim.type == "rotation":
                m = rotation_about(X, prim.pivot_W, prim.dtheta)
            elif prim.type == "translation":
                m = translation(X, np.array([prim.X1[0], prim.X1[1], X[2]]))
            else:
                m = Motion("prehensile", X, np.array([prim.X1[0], prim.X1[1], prim.X1[2] + shift]))
            s0, s1 = conn.states[k], conn.states[k + 1]
            cps, modes = _contact_modes(scenario, m, s0)
            m.extra.update(contact_points=cps, modes=modes, state_start=s0, state_end=s1)
            motions.append(m)
            X = m.X_end
            last = k == len(conn.primitives) - 1
            if last:
                nd: PoseNode = G.nodes[v]["node"]
                path.append(PoseNode(X, nd.state, nd.layer, nd.kind))
            else:
                layer = layer_u if s1 == G.nodes[u]["node"].state else layer_v
                path.append(PoseNode(X, s1, layer, "waypoint"))
    return path, motions


def _replace_path(
    res: ObjectPoseResult,
    nodes: list[Any] | None,
    status: OPGStatus,
    reason: str,
    t0: float,
) -> ObjectPoseResult:
    live = res._source.counts if res._source is not None else None
    counts = OPGCounts(**{**(live or res.counts).__dict__})
    if nodes is None:
        path, motions, gp = [], [], []
    else:
        path, motions = _extract(_scenario_of(res), res._graph, nodes)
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


# ----------------------------------------------------------------------------- entry point


def _check_contact_path(scenario: Scenario, contact_path: Sequence[ContactState]) -> None:
    if len(contact_path) == 0:
        raise ValueError("the contact-state path is empty")
    names = set(scenario.obstacle_polygons)
    poly = scenario.object.polygon
    for k, S in enumerate(contact_path):
        if not isinstance(S, frozenset) or not all(isinstance(z, PrincipalContact) for z in S):
            raise ValueError(f"contact_path[{k}] is not a frozenset of PrincipalContact")
        for z in S:
            if z.obstacle not in names:
                raise ValueError(f"contact_path[{k}]: no obstacle named {z.obstacle!r}")
            obs = scenario.obstacle_polygons[z.obstacle]
            if not poly.has_feature(z.object) or not obs.has_feature(z.fixed):
                raise ValueError(f"contact_path[{k}]: {z} names a feature that does not exist")
    for k in range(len(contact_path) - 1):
        a, b = contact_path[k], contact_path[k + 1]
        ok = a != b and (
            state_contains(a, b, poly, scenario.obstacle_polygons)
            or state_contains(b, a, poly, scenario.obstacle_polygons)
        )
        if not ok:
            raise ValueError(
                f"contact_path[{k}] = {state_to_str(a)} and contact_path[{k + 1}] = "
                f"{state_to_str(b)} are not neighbours (neither contains the other)"
            )


def plan_object_poses(
    scenario: Scenario,
    contact_path: Sequence[ContactState],
    *,
    seed: int | None = None,
    poses_per_state: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
    neighbours: int | None = NEIGHBOURS,
    unstable_pose_cost: float = UNSTABLE_POSE_COST_M,
    lazy: bool = True,
) -> ObjectPoseResult:
    """Builds the OPG along ``contact_path`` and searches it (paper IV-B).

    Args:
        scenario: the scenario; its start and goal poses must realise the first and the last
            state of ``contact_path``.
        contact_path: the object-contact states to pass through, in order; consecutive states
            must be neighbours (one contains the other).
        seed: random seed (default: ``scenario.planner.random_seed``); the same seed gives the
            same graph and path.
        poses_per_state: poses sampled per state (default: ``scenario.planner.poses_per_state``).
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``).
        checker: a validity checker to reuse (its collision world too).
        neighbours: how many nearest nodes of its layer each node tries to connect to
            (``None``: every other node).
        unstable_pose_cost: extra search cost (m) of an edge into a contact-state pose the
            environment alone cannot hold (:func:`support_costs`); 0 searches by the pose
            metric alone.
        lazy: add in-layer connections unchecked and check only those a search needs
            (:class:`_PathSource`); ``False`` checks every connection while building. Both give
            a shortest path of the same checked graph.

    Returns:
        An :class:`ObjectPoseResult` (FOUND, NO_PATH or TIMEOUT).

    Raises:
        ValueError: for a malformed contact path, or start/goal poses outside its end states.
    """
    t0 = time.perf_counter()
    path = list(contact_path)
    _check_contact_path(scenario, path)
    seed = scenario.planner.random_seed if seed is None else int(seed)
    k = scenario.planner.poses_per_state if poses_per_state is None else int(poses_per_state)
    if k < 1:
        raise ValueError(f"poses_per_state must be >= 1, got {k}")
    limit = scenario.planner.time_limit_s if time_limit_s is None else float(time_limit_s)
    checker = checker or ValidityChecker(scenario)
    world = checker.world
    for name, X, S in (
        ("start", scenario.X_WO_start, path[0]),
        ("goal", scenario.X_WO_goal, path[-1]),
    ):
        if not realizes(scenario, world, S, X):
            raise ValueError(
                f"the {name} pose is not in {state_to_str(S)} (the contact path's "
                f"{'first' if name == 'start' else 'last'} state)"
            )

    def rerun(new_seed: int) -> ObjectPoseResult:
        return plan_object_poses(
            scenario,
            path,
            seed=new_seed,
            poses_per_state=k,
            time_limit_s=limit,
            checker=checker,
            neighbours=neighbours,
            unstable_pose_cost=unstable_pose_cost,
            lazy=lazy,
        )

    b = _Builder(scenario, path, checker, seed, k, t0 + limit, neighbours, lazy)
    b.G.graph["scenario"] = scenario
    status, reason = OPGStatus.FOUND, ""
    try:
        b.build()
    except _TimeoutError:
        status, reason = OPGStatus.TIMEOUT, f"time limit of {limit:g} s reached building the OPG"
        # what was not checked is not known to be a motion
        b.G.remove_edges_from([(u, v) for u, v, lz in b.G.edges(data="lazy") if lz is not None])
        b.counts.unchecked_edges = 0
    counts = b.counts
    source = _PathSource(b.G, b.start, b.goal, b.check_edges, counts)
    nodes = None
    blocked = None
    if status is OPGStatus.FOUND:
        try:
            if b.blocked is None:
                counts.unstable_nodes = support_costs(scenario, b.G, unstable_pose_cost)
                nodes = source.next()
            if nodes is None:
                # no path (or a front stopped with unchecked edges counted as connections):
                # check everything, then find where the front stops, as an eager build does
                source.check_all()
                b.blocked = _first_blocked_layer(b)
        except _TimeoutError:
            status = OPGStatus.TIMEOUT
            reason = f"time limit of {limit:g} s reached searching the OPG"
            b.G.remove_edges_from([(u, v) for u, v, lz in b.G.edges(data="lazy") if lz is not None])
            counts.unchecked_edges = 0
            source.unchecked = 0
    b.deadline = math.inf  # later checks (next paths, the whole graph) run on the caller's clock
    counts.nodes = b.G.number_of_nodes()
    counts.nodes_per_layer = [len(ids) for ids in b.layers]
    if status is OPGStatus.FOUND and b.blocked is not None:
        status, reason = OPGStatus.NO_PATH, _no_path_reason(b)
        blocked = (b.blocked, path[b.blocked], path[b.blocked + 1])
    elif status is OPGStatus.FOUND and nodes is None:
        status = OPGStatus.NO_PATH
        reason = _no_path_reason(b)
    counts.edges = b.G.number_of_edges()
    counts.motions_checked = b.mc.checked
    res = ObjectPoseResult(
        status=status,
        reason=reason,
        _graph=b.G,
        path=[],
        motions=[],
        graph_path=[],
        counts=counts,
        time_s=0.0,
        contact_path=path,
        seed=seed,
        rank=-1,
        blocked=blocked,
        _source=source,
        _rerun=rerun,
    )
    out = _replace_path(res, nodes, status, reason, t0)
    return out


def support_costs(
    scenario: Scenario,
    G: nx.DiGraph,
    cost: float = UNSTABLE_POSE_COST_M,
    solver: ForceFeasibilitySolver | None = None,
) -> int:
    """Marks the OPG's nodes by whether the environment alone holds the object there and adds
    ``cost`` to the ``weight`` of every edge into a node where it does not, in layers where it
    does at some node (where the state lets the object rest, resting poses are preferred; a
    state the object never rests in, such as balancing on a corner, is not penalised).

    A node of a contact state ``S`` at pose ``X`` is *supported* when the stabilisation QP
    (eqs. 1-2) with the environment contacts of ``S`` at ``X`` (all sticking) and no fingers is
    feasible: ``sum_i f_i + m g = 0``, ``sum_i p_i x f_i + p_m x m g = 0``, ``f_i`` in the friction
    cone of contact ``i``. Free-state nodes are not marked (every one of them needs a grasp).
    Each node gets the attributes ``supported`` (``True``, ``False``, or ``None`` in the free
    state) and ``support_cost`` (``cost`` when penalised, else 0; edges checked later add it
    too); every edge's weight is set to its connection's cost (an unchecked edge's lower bound)
    plus the support cost of the node it enters, so a second call changes nothing.

    Returns the number of unsupported nodes.
    """
    if solver is None:
        solver = ForceFeasibilitySolver()
    m, g = scenario.object.mass, scenario.gravity
    rests: set[int] = set()  # layers with a supported node
    for v, node in G.nodes(data="node"):
        if not node.state:
            G.nodes[v]["supported"] = None
            continue
        X = np.asarray(node.pose, dtype=float)
        contacts = environment_force_contacts(scenario, X, node.state)
        ok = solver.stabilize(contacts, m, g, X[:2], None).feasible
        G.nodes[v]["supported"] = ok
        if ok:
            rests.add(node.layer)
    unsupported = 0
    for v, node in G.nodes(data="node"):
        extra = 0.0
        if G.nodes[v]["supported"] is False:
            unsupported += 1
            if node.layer in rests:
                extra = cost
        G.nodes[v]["support_cost"] = extra
        for _, _, d in G.in_edges(v, data=True):
            base = d["connection"].cost if "connection" in d else d["lazy"][3]
            d["weight"] = base + extra
    return unsupported


def _first_blocked_layer(b: _Builder) -> int | None:
    """The first layer ``i`` whose successor layer no path from the start reaches (``None``
    when every layer is reached)."""
    reach = nx.descendants(b.G, b.start) | {b.start}
    layers = {b.nodes[n].layer for n in reach}
    for i in range(len(b.path) - 1):
        if i + 1 not in layers:
            return i
    return None


def _no_path_reason(b: _Builder) -> str:
    if b.blocked is not None:
        i = b.blocked
        reach = nx.descendants(b.G, b.start) | {b.start}
        n = sum(1 for v in reach if b.nodes[v].layer == i)
        return (
            f"no transition from state {i} ({state_to_str(b.path[i])}) to state {i + 1} "
            f"({state_to_str(b.path[i + 1])}) was found from the {n} poses reached in state {i}"
        )
    last = len(b.path) - 1
    reach = nx.descendants(b.G, b.start) | {b.start}
    n = sum(1 for v in reach if b.nodes[v].layer == last)
    return (
        f"the goal pose is not reachable: {n} poses of its state {state_to_str(b.path[last])} "
        f"(layer {last}) are reached from the start, none of them connects to the goal"
    )


# ----------------------------------------------------------------------------- over contact paths


@dataclass
class ContactPathSearch:
    """Outcome of :func:`plan_over_contact_paths`; truthy iff a pose path was found.

    Attributes:
        result: the object-pose result of the last contact path tried (``None`` if none was).
        contact_path: that contact path.
        tried: contact paths for which an OPG was built.
        skipped: contact paths skipped because they contain a blocked transition.
        blocked: the transitions found blocked, in the order found.
        reason: why no pose path was found (empty when found).
        time_s: wall-clock time.
    """

    result: ObjectPoseResult | None
    contact_path: list[ContactState]
    tried: int
    skipped: int
    blocked: list[tuple[ContactState, ContactState]]
    reason: str
    time_s: float

    def __bool__(self) -> bool:
        return bool(self.result)


def plan_over_contact_paths(
    scenario: Scenario,
    contact_paths: Iterable[Sequence[ContactState]],
    *,
    max_paths: int = 100,
    seed: int | None = None,
    poses_per_state: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
) -> ContactPathSearch:
    """Builds OPGs along contact paths in the given order until one has a pose path.

    A contact path that contains a transition an earlier OPG found blocked
    (:attr:`ObjectPoseResult.blocked`) is skipped without building its OPG. Blocking depends on
    the sampled poses, so this pruning is a heuristic: with more poses per state a blocked
    transition might be realised.

    Args:
        scenario: the scenario.
        contact_paths: candidate contact-state paths, best first (e.g.
            :meth:`~hierplan.planners.object_contact.ObjectContactResult.paths`).
        max_paths: most OPGs built.
        seed, poses_per_state, checker: as for :func:`plan_object_poses`.
        time_limit_s: budget for all OPGs together (default: the scenario's).
    """
    t0 = time.perf_counter()
    limit = scenario.planner.time_limit_s if time_limit_s is None else float(time_limit_s)
    checker = checker or ValidityChecker(scenario)
    blocked: list[tuple[ContactState, ContactState]] = []
    tried = skipped = 0
    last: ObjectPoseResult | None = None
    last_path: list[ContactState] = []
    reason = "no contact path was given"
    for cpath in contact_paths:
        cpath = list(cpath)
        if tried >= max_paths:
            reason = f"no pose path along the first {tried} contact paths tried"
            break
        left = limit - (time.perf_counter() - t0)
        if left <= 0:
            reason = f"time limit of {limit:g} s reached after {tried} contact paths"
            break
        if any(pair in blocked for pair in zip(cpath[:-1], cpath[1:], strict=False)):
            skipped += 1
            continue
        tried += 1
        last, last_path = (
            plan_object_poses(
                scenario,
                cpath,
                seed=seed,
                poses_per_state=poses_per_state,
                time_limit_s=left,
                checker=checker,
            ),
            cpath,
        )
        if last:
            reason = ""
            break
        reason = last.reason
        if last.blocked is not None:
            blocked.append((last.blocked[1], last.blocked[2]))
        if last.status is OPGStatus.TIMEOUT:
            break
    else:
        if last is not None and not last:
            reason = f"no pose path along any of the {tried} contact paths tried ({reason})"
    return ContactPathSearch(
        last, last_path, tried, skipped, blocked, reason, time.perf_counter() - t0
    )
