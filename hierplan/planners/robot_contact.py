"""The robot-contact planner (paper IV-C): finger contacts and forces along an object-pose path.

Given the object-pose path (poses ``p_0 .. p_m``, their contact states and one
:class:`~hierplan.motion.Motion` per consecutive pair), the planner builds the robot contact
graph (RCG) and searches it for a sequence of transits (fingers move, the object stays) and
transfers (the object moves, the fingers keep their object-frame contacts).

Robot contact points
    The boundary is cut into ``surface_discretization`` points equally spaced by arc length,
    starting half a step from ``v0`` and going counter-clockwise: point ``k`` sits at arc length
    ``(k + 1/2) P / N`` (``P`` the perimeter). A point therefore lies on a vertex only when an
    edge length is an odd multiple of ``P / (2N)`` apart from another, which the paper scenarios
    avoid; a point that does land on a vertex belongs to the edge that starts there.

Robot contact states (RCS)
    ``(j, C)`` with ``j`` the pose index and ``C = (c_1 .. c_n)``, ``c_i`` a point index or
    ``None`` (no contact), ``n = scenario.robot.fingers``. Two fingers never share a point.

Accessibility
    A finger point is accessible at a pose when (the paper's rule) its edge is not the object
    feature of an edge principal contact (edge-edge or edge-vertex) of the pose's contact state,
    and (an extension) a disc of radius :data:`FINGER_RADIUS` tangent to the object at the point,
    outside it, penetrates no obstacle deeper than
    :data:`~hierplan.collision.PENETRATION_TOLERANCE`. The disc test rejects points next to a
    contact vertex and points under a board with a gap narrower than the finger.

Stabilisability
    The stabilisation QP (eqs. 1-2) with the fingers and the environment contacts of the state is
    feasible with finger forces ``<= max_force``. Feasibility is monotone: a finger with zero force
    keeps any equilibrium, so a finger set is stabilisable without a solve when one of its subsets
    with one finger fewer is. Conversely a set is infeasible without a solve when a linear
    bound refutes it: for a direction ``lam`` with ``lam . w <= 0`` for every wrench the
    environment can apply, equilibrium needs the fingers' support values (their largest
    ``lam . w`` within cone and bound, in closed form) to sum to at least ``-lam . w_g``
    (:class:`_Bound`). Sets are solved once, unordered (fingers are identical). Eqs. (1)-(3) do
    not change when the object, its contacts and the fingers are translated together, so poses
    with the same :func:`force_key` (angle, environment contacts relative to the centre of mass,
    modes, motion direction) share every answer: a box carried without turning, or slid along a
    surface, is solved once for all its poses.

Edges
    *Transit* ``(j, C) <-> (j, D)``: for every finger ``c_i = d_i`` or one of them is ``None``
    (paper IV-C), and the union state (``c_i`` where set, else ``d_i``) puts no two fingers on one
    point. The union is a superset of both ends, hence stabilisable, so the transit can be executed
    by first placing the new fingers and then lifting the old ones.
    *Transfer* ``(j, C) -> (j + 1, C)``: both ends are nodes and the motion-wrench program (eq. 3)
    at ``p_j`` is feasible, environment contacts taking their modes from the motion (breaking ones
    dropped, sliding ones with the friction equality opposing the slip; with the object-pose
    stage's modes in ``motion.extra``, a ``making`` point, apart within the tolerance and
    approaching, is dropped too); a motion that would make an environment contact penetrate has
    no transfers. *Prehensile* transfers (motions that start in
    the free state, when ``planner.prehensile`` is set) need instead a grasp that holds the object
    against gravity by itself: the fingers-only stabilisation QP at ``p_j`` is feasible and the
    finger contacts are in force closure (:func:`is_force_closure`). A motion typed
    ``prehensile`` that starts in a contact state is tested as a pushed translation when it keeps
    the angle (else it has no transfers).
    Both transfer tests are monotone in the finger set, as above.

Search
    Fewest steps from ``(0, (None, ..))`` to ``(m, (None, ..))``; among those, the fewest finger
    contacts summed over the states visited (no forces are needed to rank paths, so no program is
    solved for it). The minimum-norm forces of the path's steps are then solved for the exact
    finger sets (unless a solve already gave them).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Literal, Protocol

import networkx as nx
import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE
from hierplan.contacts import ContactState, state_to_list, state_to_str
from hierplan.geometry import ConvexPolygon, Pose, rotate_vectors, transform_points
from hierplan.motion import Motion
from hierplan.programs.force_feasibility import (
    K_MIN_FRACTION,
    ForceContact,
    ForceFeasibilitySolver,
    ForceSolution,
    environment_force_contacts,
    finger_contact,
)

if TYPE_CHECKING:
    from hierplan.scenario import Scenario

FINGER_RADIUS = 0.01
"""Radius (m) of the disc a finger occupies outside the object at its contact point."""

FORCE_CLOSURE_TOL = 1e-9
"""The origin must lie at least this far (relative) inside the hull of the primitive wrenches."""

Fingers = tuple[int | None, ...]
"""Finger contacts of an RCS: a point index or ``None`` per finger."""

FingerSet = tuple[int, ...]
"""An unordered finger set as a sorted tuple of point indices."""

Node = tuple[int, Fingers]
"""An RCG node: ``(pose index, finger contacts)``."""

StepKind = Literal["start", "transit", "transfer"]


class PoseNodeLike(Protocol):
    """One node of an object-pose path: a pose and its contact state."""

    pose: Pose
    state: ContactState


# ------------------------------------------------------------------------- contact points


@dataclass(frozen=True)
class RobotContactPoint:
    """A candidate finger contact on the object boundary (object frame).

    Attributes:
        index: position in the discretisation (counter-clockwise from ``v0``).
        edge: the edge it lies on.
        s: metres along that edge from its first vertex.
        p_O: the point, object frame.
        n_O: the edge's unit outward normal, object frame.
    """

    index: int
    edge: int
    s: float
    p_O: np.ndarray
    n_O: np.ndarray

    @property
    def edge_name(self) -> str:
        return f"e{self.edge}"


def robot_contact_points(polygon: ConvexPolygon, count: int) -> tuple[RobotContactPoint, ...]:
    """The ``count`` boundary points at arc lengths ``(k + 1/2) P / count``, ``k = 0..count-1``.

    >>> from hierplan.geometry import ConvexPolygon
    >>> sq = ConvexPolygon(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    >>> [(c.edge, round(c.s, 3)) for c in robot_contact_points(sq, 4)]
    [(0, 0.5), (1, 0.5), (2, 0.5), (3, 0.5)]

    Raises:
        ValueError: if ``count < 1``.
    """
    if int(count) != count or count < 1:
        raise ValueError(f"the surface discretisation must be a positive integer, got {count!r}")
    step = polygon.perimeter / count
    out = []
    for k in range(int(count)):
        edge, s = polygon.point_on_boundary((k + 0.5) * step)
        p = polygon.edge_point(edge, s)
        p.setflags(write=False)
        n = polygon.normals[edge].copy()
        n.setflags(write=False)
        out.append(RobotContactPoint(k, edge, float(s), p, n))
    return tuple(out)


def _point_polygon_distance(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Distance from each point of ``P`` (k, 2) to the convex ccw polygon ``Q``; 0 inside."""
    Qn = np.roll(Q, -1, axis=0)
    E = Qn - Q  # (m, 2)
    D = P[:, None, :] - Q[None, :, :]  # (k, m, 2)
    inside = np.all(E[None, :, 0] * D[..., 1] - E[None, :, 1] * D[..., 0] >= 0.0, axis=1)
    t = np.clip(np.sum(D * E[None], axis=2) / np.sum(E * E, axis=1)[None], 0.0, 1.0)
    C = Q[None] + t[..., None] * E[None]
    d = np.min(np.hypot(P[:, None, 0] - C[..., 0], P[:, None, 1] - C[..., 1]), axis=1)
    return np.where(inside, 0.0, d)


def blocked_edges(state: ContactState) -> frozenset[int]:
    """Object edges in contact under the paper's rule: edge features of the state's PCs."""
    return frozenset(pc.object.index for pc in state if pc.object.is_edge)


def accessible_points(
    scenario: Scenario,
    X_WO: Pose,
    state: ContactState,
    points: Sequence[RobotContactPoint],
    finger_radius: float = FINGER_RADIUS,
) -> np.ndarray:
    """Which finger points are geometrically accessible at ``X_WO`` in ``state`` (bool array).

    A point is accessible iff its edge is not in :func:`blocked_edges` and the finger disc
    centred ``finger_radius`` outside the object along the edge normal penetrates no obstacle
    deeper than ``PENETRATION_TOLERANCE``.
    """
    X = np.asarray(X_WO, dtype=float)
    blocked = blocked_edges(state)
    ok = np.array([p.edge not in blocked for p in points], dtype=bool)
    if finger_radius > 0.0 and len(points):
        p_W = transform_points(X, np.array([p.p_O for p in points]))
        n_W = rotate_vectors(X[2], np.array([p.n_O for p in points]))
        centres = p_W + finger_radius * n_W
        for o in scenario.obstacles:
            d = _point_polygon_distance(centres, o.polygon.vertices)
            ok &= d >= finger_radius - PENETRATION_TOLERANCE
    return ok


# ----------------------------------------------------------------------------- force closure


def primitive_wrenches(
    p_O: np.ndarray, n_in_O: np.ndarray, mu: float, length_scale: float
) -> np.ndarray:
    """``(3, 2k)`` edges of the friction cones of point contacts, as object-frame wrenches.

    Each contact contributes ``n +- mu t`` (``t`` the tangent) and its torque about the origin
    divided by ``length_scale`` (a scale that leaves force closure unchanged).
    """
    p = np.asarray(p_O, dtype=float).reshape(-1, 2)
    n = np.asarray(n_in_O, dtype=float).reshape(-1, 2)
    t = np.column_stack([-n[:, 1], n[:, 0]])
    cols = []
    for sign in (1.0, -1.0):
        f = n + sign * mu * t
        tau = (p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0]) / length_scale
        cols.append(np.column_stack([f, tau]))
    return np.vstack(cols).T


def is_force_closure(
    p_O: np.ndarray, n_in_O: np.ndarray, mu: float, length_scale: float = 1.0
) -> bool:
    """Whether frictional point contacts at ``p_O`` with inward normals ``n_in_O`` force-close.

    Force closure holds iff the cone wrenches positively span the planar wrench space, i.e. the
    origin lies strictly inside their convex hull (tested with Qhull: every facet's offset is
    below ``-FORCE_CLOSURE_TOL``). A degenerate (flat) hull has no interior: not force closure.

    >>> # Two fingers squeezing a unit square from left and right at mid-height, mu = 0.5:
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.5)
    True
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], 0.0)
    False
    >>> is_force_closure([[-0.5, 0.0], [0.5, 0.4]], [[1.0, 0.0], [-1.0, 0.0]], 0.1)
    False
    """
    from scipy.spatial import ConvexHull, QhullError

    W = primitive_wrenches(p_O, n_in_O, mu, length_scale).T
    if len(W) < 4 or np.linalg.matrix_rank(W, tol=1e-9) < 3:
        return False
    try:
        hull = ConvexHull(W)
    except QhullError:
        return False
    scale = float(np.max(np.abs(W)))
    return bool(np.all(hull.equations[:, -1] < -FORCE_CLOSURE_TOL * scale))


# ------------------------------------------------------------------- infeasibility bounds


CERTIFICATE_MARGIN = 1e-6
"""A finger set is refuted without a solve only when its bound misses by more than this (N)."""


def _base_directions(count: int = 512) -> np.ndarray:
    """The 26 directions of ``{-1, 0, 1}^3`` and ``count`` more spread over the unit sphere
    (a Fibonacci lattice), all unit length."""
    grid = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z * z)
    fib = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    out = np.vstack([grid, fib])
    return out / np.linalg.norm(out, axis=1)[:, None]


_BASE_DIRECTIONS = _base_directions()


def _wrench_generators(contacts: Sequence[ForceContact], p_WCm: np.ndarray, R: float) -> np.ndarray:
    """``(m, 3)`` rays generating the wrenches ``(f_x, f_y, tau / R)`` the contacts can apply.

    A sticking contact contributes the two edges of its friction cone, a sliding one its single
    admissible direction ``n - s mu t`` (``s`` the slip sign).
    """
    rows = []
    for c in contacts:
        n, t = c.n_W, c.t_W
        if c.mode == "sliding":
            dirs = [n - c.slide_sign * c.mu * t]
        elif c.mu > 0.0:
            dirs = [n + c.mu * t, n - c.mu * t]
        else:
            dirs = [n]
        r = c.p_W - p_WCm
        rows += [(f[0], f[1], (r[0] * f[1] - r[1] * f[0]) / R) for f in dirs]
    return np.array(rows, dtype=float).reshape(-1, 3)


def polar_directions(G: np.ndarray) -> np.ndarray:
    """Unit directions ``lam`` with ``lam . g <= 0`` for every row ``g`` of ``G`` (some of them).

    Candidates: fixed directions (:func:`_base_directions`), ``-g_i`` and ``+-(g_i x g_j)`` (the
    facets of a polyhedral cone in 3-D lie in planes through pairs of its rays), kept when they
    pass.
    Any such ``lam`` bounds the environment's contribution: ``lam . w_env <= 0``.
    """
    cands = [_BASE_DIRECTIONS]
    if len(G):
        cands.append(-G)
        i, j = np.triu_indices(len(G), 1)
        X = np.cross(G[i], G[j])
        cands += [X, -X]
    L = np.vstack(cands)
    norms = np.linalg.norm(L, axis=1)
    L = L[norms > 1e-12] / norms[norms > 1e-12, None]
    if len(G):
        scale = float(np.max(np.linalg.norm(G, axis=1)))
        L = L[np.all(L @ G.T <= 1e-12 * scale, axis=1)]
    return np.unique(np.round(L, 12), axis=0)


def finger_support(
    lam: np.ndarray,
    p_W: np.ndarray,
    n_in_W: np.ndarray,
    mu: float,
    max_force: float,
    p_WCm: np.ndarray,
    R: float,
) -> np.ndarray:
    """``h[k, i] = max lam_k . w`` over the wrenches ``w = (f, (r x f) / R)`` of a finger at
    ``p_W[i]``: ``f`` in its friction cone with ``|f| <= max_force``.

    With ``c = (lam_x - lam_tau r_y / R, lam_y + lam_tau r_x / R)``, ``lam . w = c . f``; over the
    circular sector the maximum is ``max_force |c|`` when ``c`` points into the cone, else the
    larger of ``c`` along the two cone edges (or 0).
    """
    r = p_W - p_WCm
    cx = lam[:, 0, None] - lam[:, 2, None] * r[None, :, 1] / R
    cy = lam[:, 1, None] + lam[:, 2, None] * r[None, :, 0] / R
    nx, ny = n_in_W[None, :, 0], n_in_W[None, :, 1]
    cn = cx * nx + cy * ny
    ct = cx * -ny + cy * nx
    inside = (cn >= 0.0) & (np.abs(ct) <= mu * cn)
    edge = np.maximum(np.maximum(cn + mu * ct, cn - mu * ct) / math.hypot(1.0, mu), 0.0)
    return max_force * np.where(inside, np.hypot(cx, cy), edge)


@dataclass(frozen=True, eq=False)
class _Bound:
    """Necessary conditions ``sum_{i in T} h[k, i] >= rhs[k]`` for finger set ``T`` to be feasible.

    Equilibrium ``sum w_fingers + w_env + w_g = k d`` (``k = 0`` for stabilisation) with
    ``lam . w_env <= 0`` gives ``lam . sum w_fingers >= k lam . d - lam . w_g``; for a motion
    ``lam . d >= 0`` is required and ``k >= k_min``. A set that misses one bound by more than
    :data:`CERTIFICATE_MARGIN` is infeasible, so it is refuted without a solve.
    """

    h: np.ndarray
    rhs: np.ndarray

    def refutes(self, fs: FingerSet) -> bool:
        if not len(self.rhs):
            return False
        if not fs:
            return bool(np.any(self.rhs > 0.0))
        if len(fs) == 2:
            total = self.h[:, fs[0]] + self.h[:, fs[1]]
        else:
            total = self.h[:, list(fs)].sum(axis=1)
        return bool(np.any(total < self.rhs))


# ------------------------------------------------------------------------------- per pose


@dataclass(eq=False)
class _PoseData:
    """Everything the planner knows about one pose of the path."""

    index: int
    X: np.ndarray
    state: ContactState
    env: list[ForceContact]
    p_W: np.ndarray
    n_in_W: np.ndarray
    accessible: np.ndarray
    fingers: dict[int, ForceContact]
    bound: _Bound | None = None
    stable: dict[FingerSet, bool] = field(default_factory=dict)
    solutions: dict[FingerSet, ForceSolution] = field(default_factory=dict)

    @property
    def accessible_indices(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self.accessible)]


class _Budget:
    """Wall-clock deadline, checked cheaply."""

    def __init__(self, time_limit_s: float | None) -> None:
        self.deadline = None if time_limit_s is None else time.perf_counter() + time_limit_s

    def expired(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline


class _TimeoutError(Exception):
    """Raised inside the planner when the budget runs out; turned into a TIMEOUT result."""


class _Context:
    """The scenario data, the solver and the counters shared by the planner's passes."""

    def __init__(
        self,
        scenario: Scenario,
        points: tuple[RobotContactPoint, ...],
        finger_radius: float,
        solver: ForceFeasibilitySolver,
        budget: _Budget,
    ) -> None:
        self.scenario = scenario
        self.points = points
        self.finger_radius = finger_radius
        self.solver = solver
        self.budget = budget
        self.mass = scenario.object.mass
        self.gravity = scenario.gravity
        self.max_force = scenario.robot.max_force
        self.mu_finger = scenario.robot.friction
        self.inferred = 0
        self.refuted = 0
        self.numerical_failures = 0
        self.radius = scenario.object.polygon.radius
        self._p_O = np.array([p.p_O for p in points]).reshape(-1, 2)
        self._n_O = np.array([p.n_O for p in points]).reshape(-1, 2)
        self._fc: dict[FingerSet, bool] = {}
        self._stable_memo: dict[tuple, dict[FingerSet, bool]] = {}
        self._transfer_memo: dict[tuple, dict[FingerSet, bool]] = {}
        self.reused = 0

    def stable_memo(self, pd: _PoseData) -> dict[FingerSet, bool]:
        """The stabilisability answers shared by every pose with the same :func:`force_key`."""
        return self._stable_memo.setdefault(force_key(pd.X, pd.env), {})

    def transfer_memo(self, tr: _Transfer, pd: _PoseData) -> dict[FingerSet, bool] | None:
        """The transfer answers shared by every motion with the same :func:`force_key` (start
        pose, environment contacts with their modes, motion direction); ``None`` when the
        motion has no transfers."""
        if tr.env is None:
            return None
        extra = ("grasp",) if tr.prehensile else tuple(_round(tr.motion.direction))
        contacts = [] if tr.prehensile else tr.env
        return self._transfer_memo.setdefault(force_key(pd.X, contacts, extra), {})

    def pose_data(self, index: int, X_WO: Pose, state: ContactState) -> _PoseData:
        X = np.asarray(X_WO, dtype=float)
        acc = accessible_points(self.scenario, X, state, self.points, self.finger_radius)
        p_W = transform_points(X, self._p_O)
        n_in_W = -rotate_vectors(X[2], self._n_O)
        fingers = {
            int(i): finger_contact(f"c{i}", p_W[i], n_in_W[i], self.mu_finger)
            for i in np.flatnonzero(acc)
        }
        env = environment_force_contacts(self.scenario, X, state)
        pd = _PoseData(index, X, state, env, p_W, n_in_W, acc, fingers)
        pd.bound = self.bound(pd, env, None)
        return pd

    def bound(
        self, pd: _PoseData, env: Sequence[ForceContact], direction: np.ndarray | None
    ) -> _Bound:
        """The support-function bounds of :class:`_Bound` at pose ``pd`` for ``env``."""
        R, mg = self.radius, self.mass * self.gravity
        lam = polar_directions(_wrench_generators(env, pd.X[:2], R))
        rhs = lam[:, 1] * mg  # -lam . w_g with w_g = (0, -m g, 0)
        if direction is not None:
            d = np.array([direction[0], direction[1], direction[2] / R])
            along = lam @ d
            keep = along >= 0.0
            lam, rhs = lam[keep], rhs[keep] + K_MIN_FRACTION * mg * along[keep]
        h = finger_support(lam, pd.p_W, pd.n_in_W, self.mu_finger, self.max_force, pd.X[:2], R)
        return _Bound(h, rhs - CERTIFICATE_MARGIN * max(1.0, mg))

    def _count(self, sol: ForceSolution) -> bool:
        if sol.status == "numerical_failure":
            self.numerical_failures += 1
        if self.budget.expired():
            raise _TimeoutError
        return sol.feasible

    def stabilize(self, pd: _PoseData, fs: FingerSet, with_env: bool = True) -> ForceSolution:
        contacts = (pd.env if with_env else []) + [pd.fingers[i] for i in fs]
        return self.solver.stabilize(contacts, self.mass, self.gravity, pd.X[:2], self.max_force)

    def classify(self, pd: _PoseData, n: int) -> None:
        """Fills ``pd.stable`` for every accessible finger set of size ``<= n`` (bottom-up)."""
        idx = pd.accessible_indices
        memo = self.stable_memo(pd)
        for size in range(0, n + 1):
            for fs in itertools.combinations(idx, size):
                known = memo.get(fs)
                if known is not None:
                    pd.stable[fs] = known
                    self.reused += 1
                    continue
                if any(pd.stable[fs[:i] + fs[i + 1 :]] for i in range(size)):
                    pd.stable[fs] = True
                    self.inferred += 1
                    continue
                if pd.bound.refutes(fs):
                    pd.stable[fs] = False
                    self.refuted += 1
                    continue
                sol = self.stabilize(pd, fs)
                pd.solutions[fs] = sol
                pd.stable[fs] = memo[fs] = self._count(sol)

    def force_closure(self, fs: FingerSet) -> bool:
        if fs not in self._fc:
            self._fc[fs] = len(fs) > 0 and is_force_closure(
                self._p_O[list(fs)],
                -self._n_O[list(fs)],
                self.mu_finger,
                self.scenario.object.polygon.radius,
            )
        return self._fc[fs]


def _round(v: Iterable[float]) -> tuple[float, ...]:
    return tuple(round(float(x), 9) + 0.0 for x in v)


def force_key(X_WO: Pose, env: Sequence[ForceContact], extra: tuple = ()) -> tuple:
    """What the force programs of finger sets at ``X_WO`` with environment contacts ``env``
    depend on, up to 1e-9: the angle (finger points and normals turn with it), each
    environment contact's point relative to the centre of mass, normal, friction, mode and slip
    direction, and ``extra`` (the motion's direction). Eqs. (1)-(3) balance forces and torques
    about the centre of mass, so they do not change when the whole arrangement is translated:
    poses with equal keys (a grasped box carried without turning, a box slid along a surface)
    have the same answer for every finger set, and one solve serves them all.

    >>> a = force_key([0.0, 0.0, 0.1], [])
    >>> a == force_key([0.3, -0.2, 0.1 + 2 * math.pi], []) and a != force_key([0, 0, 0.2], [])
    True
    """
    X = np.asarray(X_WO, dtype=float)
    th = round(math.remainder(float(X[2]), 2.0 * math.pi), 9) + 0.0
    cs = tuple(
        (
            c.name,
            c.kind,
            c.mode,
            c.mu,
            _round(c.p_W - X[:2]),
            _round(c.n_W),
            None if c.slide_dir_W is None else _round(c.slide_dir_W),
        )
        for c in env
    )
    return (th, cs, extra)


# -------------------------------------------------------------------------------- transfers


@dataclass(eq=False)
class _Transfer:
    """The transfer tests of one motion of the path (pose ``j`` to ``j + 1``)."""

    index: int
    motion: Motion
    prehensile: bool
    env: list[ForceContact] | None
    reason: str
    bound: _Bound | None = None
    feasible: dict[FingerSet, bool] = field(default_factory=dict)
    solutions: dict[FingerSet, ForceSolution] = field(default_factory=dict)
    memo: dict[FingerSet, bool] | None = None

    @property
    def report_type(self) -> str:
        return "prehensile" if self.prehensile else self.motion.type


def _transfer_setup(ctx: _Context, j: int, pd: _PoseData, motion: Motion) -> _Transfer:
    """How the transfers of ``motion`` (pose ``j`` to ``j + 1``) are tested.

    Prehensile when the motion starts in the free state and the scenario allows grasps
    (whatever the motion's type; it may end touching, e.g. placing the object); a
    ``prehensile`` motion that starts in a contact state is a pushed translation if it keeps the
    angle, else no transfer can realise it.
    """
    free = not pd.state
    allowed = ctx.scenario.planner.prehensile
    if free and allowed:
        return _Transfer(j, motion, True, [], "")
    if motion.type == "prehensile":
        if free:
            return _Transfer(j, motion, True, None, "prehensile moves are disabled by the scenario")
        if motion.dtheta != 0.0:
            return _Transfer(
                j,
                motion,
                False,
                None,
                "a grasped move must start in the free state, and this one turns the object "
                "while touching the environment",
            )
        motion = Motion("translation", motion.X_start, motion.X_end)
    env, why = _motion_environment(ctx.scenario, pd, motion)
    if env is None:
        return _Transfer(j, motion, False, None, f"the motion is not realisable: {why}")
    return _Transfer(j, motion, False, env, "")


def _motion_environment(
    scenario: Scenario, pd: _PoseData, motion: Motion
) -> tuple[list[ForceContact] | None, str]:
    """The environment contacts that carry force during ``motion``, with their modes.

    :func:`~hierplan.programs.force_feasibility.environment_force_contacts` with the
    object-pose stage's modes when the motion carries them (``motion.extra``): ``breaking`` and
    ``making`` points carry no force; otherwise each mode comes from
    :meth:`Motion.contact_mode`. A penetrating point (stored so, or without a stored mode and
    moving into its obstacle) makes the motion unrealisable: ``(None, reason)``.
    """
    try:
        return environment_force_contacts(scenario, pd.X, pd.state, motion), ""
    except ValueError as exc:
        return None, str(exc)


def _transfer_solve(ctx: _Context, tr: _Transfer, pd: _PoseData, fs: FingerSet) -> ForceSolution:
    if tr.prehensile:
        return ctx.stabilize(pd, fs, with_env=False)
    contacts = tr.env + [pd.fingers[i] for i in fs]
    return ctx.solver.move(
        contacts, ctx.mass, ctx.gravity, pd.X[:2], ctx.max_force, tr.motion.direction
    )


def _transfer_feasible(ctx: _Context, tr: _Transfer, pd: _PoseData, fs: FingerSet) -> bool:
    """Transfer test of ``fs`` (monotone: inferred from a known-feasible subset when possible)."""
    if tr.env is None:
        return False
    if fs in tr.feasible:
        return tr.feasible[fs]
    if tr.memo is None:
        tr.memo = ctx.transfer_memo(tr, pd)
    known = tr.memo.get(fs)
    if known is not None:
        ctx.reused += 1
        tr.feasible[fs] = known
        return known
    if any(tr.feasible.get(fs[:i] + fs[i + 1 :], False) for i in range(len(fs))):
        ctx.inferred += 1
        tr.feasible[fs] = True
        return True
    if tr.prehensile and not ctx.force_closure(fs):
        tr.feasible[fs] = False
        return False
    if tr.bound is None:
        tr.bound = ctx.bound(pd, tr.env, None if tr.prehensile else tr.motion.direction)
    if tr.bound.refutes(fs):
        ctx.refuted += 1
        tr.feasible[fs] = False
        return False
    sol = _transfer_solve(ctx, tr, pd, fs)
    tr.solutions[fs] = sol
    tr.feasible[fs] = tr.memo[fs] = ctx._count(sol)
    return tr.feasible[fs]


# ---------------------------------------------------------------------------- result types


class RobotContactStatus(Enum):
    """Outcome of the robot-contact stage."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class FingerStep:
    """One finger's contact in a step (world frame; forces act on the object).

    Attributes:
        point: index of the robot contact point.
        edge: the object edge.
        s: metres along the edge from its first vertex.
        p_W: world point.
        f_W: world force on the object.
    """

    point: int
    edge: int
    s: float
    p_W: np.ndarray
    f_W: np.ndarray

    def to_dict(self) -> dict:
        return {
            "edge": f"e{self.edge}",
            "s": float(self.s),
            "point": [float(v) for v in self.p_W],
            "force": [float(v) for v in self.f_W],
            "index": int(self.point),
        }


@dataclass(frozen=True)
class EnvironmentStep:
    """One environment point contact's force in a step (world frame, on the object)."""

    obstacle: str
    p_W: np.ndarray
    f_W: np.ndarray
    mode: Literal["sticking", "sliding"]

    def to_dict(self) -> dict:
        return {
            "obstacle": self.obstacle,
            "point": [float(v) for v in self.p_W],
            "force": [float(v) for v in self.f_W],
            "mode": self.mode,
        }


@dataclass(frozen=True)
class RobotContactStep:
    """One step of a robot-contact plan.

    A ``start`` or ``transit`` step holds the object at ``pose`` with its forces. A ``transfer``
    moves it from the previous step's pose to ``pose``; its points and forces are those at the
    start of the motion (the previous pose), where, with gravity, their net wrench about the
    centre of mass is ``k * direction`` (``k`` is ``None`` for a prehensile move, whose finger
    forces hold the object alone).

    Attributes:
        kind: ``start``, ``transit`` or ``transfer``.
        pose_index: index of ``pose`` in the pose path.
        pose: ``[x, y, theta]``.
        state: the contact state at ``pose``.
        fingers: per finger, its contact or ``None``.
        environment: environment forces (none for a prehensile move).
        motion: the motion of a transfer, else ``None``.
        motion_type: ``translation``, ``rotation`` or ``prehensile`` (transfers).
        k: eq. (3)'s scale of a non-prehensile transfer.
    """

    kind: StepKind
    pose_index: int
    pose: np.ndarray
    state: ContactState
    fingers: tuple[FingerStep | None, ...]
    environment: tuple[EnvironmentStep, ...]
    motion: Motion | None = None
    motion_type: str | None = None
    k: float | None = None

    @property
    def finger_points(self) -> Fingers:
        return tuple(None if f is None else f.point for f in self.fingers)

    def to_dict(self, contact_states: Sequence[ContactState] | None = None) -> dict:
        """The plan-file form of the step (issue 6's ``steps`` entries).

        Args:
            contact_states: the plan's list of contact states; ``contact_state`` is this step's
                index in it. Without it, ``contact_state`` is the state itself (a PC list).
        """
        motion = None
        if self.kind == "transfer" and self.motion is not None:
            prehensile = self.motion_type == "prehensile"
            m = (
                Motion("prehensile", self.motion.X_start, self.motion.X_end)
                if prehensile
                else self.motion
            )
            motion = {
                "type": self.motion_type,
                "direction": [float(v) for v in m.direction],
                "pivot": None
                if self.motion_type != "rotation"
                else [float(v) for v in self.motion.pivot_W],
                "k": None if prehensile or self.k is None else float(self.k),
            }
        return {
            "kind": self.kind,
            "pose": [float(v) for v in self.pose],
            "contact_state": (
                list(contact_states).index(self.state)
                if contact_states is not None
                else state_to_list(self.state)
            ),
            "fingers": [None if f is None else f.to_dict() for f in self.fingers],
            "environment": [e.to_dict() for e in self.environment],
            "motion": motion,
            "pose_index": int(self.pose_index),
        }


@dataclass(frozen=True)
class RobotContactCounts:
    """Sizes and effort of one robot-contact run.

    Attributes:
        nodes: RCG nodes (accessible, stabilisable RCSs over all poses).
        transit_edges: undirected transit pairs (each is two directed graph edges).
        transfer_edges: directed transfer edges.
        path_nodes: nodes on the path found (0 if none).
        candidates: RCSs considered, ``poses * (N + 1)^n``.
        programs_solved: force programs solved by Clarabel.
        inferred: feasibility answers taken from a feasible subset without a solve.
        refuted: finger sets shown infeasible by a support-function bound without a solve.
        reused: answers taken from an earlier pose or motion with the same :func:`force_key`.
        numerical_failures: programs Clarabel could not answer (counted infeasible).
        clarabel_time_s: Clarabel's own solve time summed over those programs.
        solver_time_s: wall time spent in the force solver (building data, solving, decoding).
    """

    nodes: int = 0
    transit_edges: int = 0
    transfer_edges: int = 0
    path_nodes: int = 0
    candidates: int = 0
    programs_solved: int = 0
    inferred: int = 0
    refuted: int = 0
    reused: int = 0
    numerical_failures: int = 0
    clarabel_time_s: float = 0.0
    solver_time_s: float = 0.0

    @property
    def edges(self) -> int:
        return self.transit_edges + self.transfer_edges

    def to_dict(self) -> dict:
        return {
            "nodes": self.nodes,
            "transit_edges": self.transit_edges,
            "transfer_edges": self.transfer_edges,
            "path_nodes": self.path_nodes,
            "candidates": self.candidates,
            "programs_solved": self.programs_solved,
            "inferred": self.inferred,
            "refuted": self.refuted,
            "reused": self.reused,
            "numerical_failures": self.numerical_failures,
            "clarabel_time_s": self.clarabel_time_s,
            "solver_time_s": self.solver_time_s,
        }


@dataclass
class RobotContactResult:
    """Outcome of :func:`plan_robot_contacts`; truthy iff a path was found.

    Attributes:
        status: FOUND, NO_PATH or TIMEOUT.
        reason: why no path exists (empty when found).
        graph: the RCG (``networkx.DiGraph``; nodes ``(pose index, fingers)``; edge attribute
            ``kind`` = ``transit`` or ``transfer``). Transits appear in both directions.
        steps: the plan, first step ``start``.
        counts: graph sizes and solver effort.
        time_s: wall time of the stage.
        points: the robot contact points of the discretisation.
        stage: always ``robot_contact``.
    """

    status: RobotContactStatus
    reason: str
    graph: nx.DiGraph
    steps: list[RobotContactStep]
    counts: RobotContactCounts
    time_s: float
    points: tuple[RobotContactPoint, ...] = ()
    stage: str = "robot_contact"

    def __bool__(self) -> bool:
        return self.status is RobotContactStatus.FOUND

    @property
    def path(self) -> list[Node]:
        return [(s.pose_index, s.finger_points) for s in self.steps]

    def contact_states(self) -> list[ContactState]:
        """The distinct contact states of the steps, in order of first appearance."""
        out: list[ContactState] = []
        for s in self.steps:
            if s.state not in out:
                out.append(s.state)
        return out

    def plan_fragment(self) -> dict:
        """``contact_states`` and ``steps`` in the plan-file form (issue 6)."""
        states = self.contact_states()
        return {
            "contact_states": [state_to_list(s) for s in states],
            "steps": [s.to_dict(states) for s in self.steps],
        }


# ----------------------------------------------------------------------------------- planner


def _arrangements(fs: FingerSet, n: int) -> Iterable[Fingers]:
    """Every ordered finger tuple of length ``n`` whose contacts are exactly ``fs``."""
    for slots in itertools.permutations(range(n), len(fs)):
        c: list[int | None] = [None] * n
        for slot, p in zip(slots, fs, strict=True):
            c[slot] = p
        yield tuple(c)


def _key(c: Fingers) -> FingerSet:
    return tuple(sorted(p for p in c if p is not None))


def _check_path(poses: Sequence[PoseNodeLike], motions: Sequence[Motion]) -> None:
    if len(poses) < 1:
        raise ValueError("the pose path is empty")
    if len(motions) != len(poses) - 1:
        raise ValueError(
            f"a pose path of {len(poses)} poses needs {len(poses) - 1} motions, got {len(motions)}"
        )
    for j, m in enumerate(motions):
        a, b = np.asarray(poses[j].pose, float), np.asarray(poses[j + 1].pose, float)
        if not (np.allclose(m.X_start, a, atol=1e-9) and np.allclose(m.X_end, b, atol=1e-6)):
            raise ValueError(
                f"motion {j} goes from {np.round(m.X_start, 6).tolist()} to "
                f"{np.round(m.X_end, 6).tolist()}, not from pose {j} to pose {j + 1}"
            )
        if not np.any(m.direction != 0.0):
            raise ValueError(f"motion {j} does not move the object")


def plan_robot_contacts(
    scenario: Scenario,
    poses: Sequence[PoseNodeLike],
    motions: Sequence[Motion],
    *,
    surface_discretization: int | None = None,
    finger_radius: float = FINGER_RADIUS,
    solver: ForceFeasibilitySolver | None = None,
    time_limit_s: float | None = None,
) -> RobotContactResult:
    """Builds the robot contact graph over a pose path and searches it (paper IV-C).

    Args:
        scenario: the problem (object, obstacles, fingers, friction, ``max_force``).
        poses: the object-pose path; each item has ``pose`` and ``state``.
        motions: ``motions[j]`` moves the object from ``poses[j]`` to ``poses[j + 1]``.
        surface_discretization: robot contact points; default ``scenario.planner``'s.
        finger_radius: radius of the finger disc of the accessibility test.
        solver: a force solver to reuse (its counters keep running); a new one by default.
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``); the
            result is TIMEOUT when it runs out.

    Returns:
        The result; its status says whether a path was found.

    Raises:
        ValueError: for a malformed pose path (length mismatch, motions that do not join the
            poses, a motion that does not move the object).
    """
    t0 = time.perf_counter()
    _check_path(poses, motions)
    n_c = surface_discretization or scenario.planner.surface_discretization
    points = robot_contact_points(scenario.object.polygon, n_c)
    solver = solver or ForceFeasibilitySolver()
    solved0, clar0, total0 = solver.programs_solved, solver.clarabel_time_s, solver.total_time_s
    if time_limit_s is None:
        time_limit_s = scenario.planner.time_limit_s
    ctx = _Context(scenario, points, finger_radius, solver, _Budget(time_limit_s))
    n = scenario.robot.fingers
    G = nx.DiGraph()
    pds: list[_PoseData] = []
    transfers: list[_Transfer] = []
    counts = {"transit": 0, "transfer": 0}

    def finish(status: RobotContactStatus, reason: str, steps: list[RobotContactStep]):
        c = RobotContactCounts(
            nodes=G.number_of_nodes(),
            transit_edges=counts["transit"],
            transfer_edges=counts["transfer"],
            path_nodes=len(steps),
            candidates=len(poses) * (n_c + 1) ** n,
            programs_solved=solver.programs_solved - solved0,
            inferred=ctx.inferred,
            refuted=ctx.refuted,
            reused=ctx.reused,
            numerical_failures=ctx.numerical_failures,
            clarabel_time_s=solver.clarabel_time_s - clar0,
            solver_time_s=solver.total_time_s - total0,
        )
        return RobotContactResult(
            status, reason, G, steps, c, time.perf_counter() - t0, points=points
        )

    try:
        for j, pn in enumerate(poses):
            pd = ctx.pose_data(j, pn.pose, pn.state)
            ctx.classify(pd, n)
            pds.append(pd)
            _add_pose_nodes(G, pd, n, counts)
            if ctx.budget.expired():
                raise _TimeoutError
        for j, m in enumerate(motions):
            tr = _transfer_setup(ctx, j, pds[j], m)
            transfers.append(tr)
            _add_transfer_edges(ctx, G, tr, pds[j], pds[j + 1], n, counts)
    except _TimeoutError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while building the robot contact graph",
            [],
        )

    none = (None,) * n
    start, goal = (0, none), (len(poses) - 1, none)
    for node, label in ((start, "start"), (goal, "goal")):
        if node not in G:
            pd = pds[node[0]]
            sol = pd.solutions.get(())  # None when the answer was shared (force_key)
            if sol is None:
                sol = ctx.stabilize(pd, ())
            why = f" ({sol.reason})" if sol.reason else ""
            return finish(
                RobotContactStatus.NO_PATH,
                f"the {label} pose {np.round(pd.X, 4).tolist()} is not statically stable without "
                f"fingers in contact state {state_to_str(pd.state)}{why}",
                [],
            )
    path = fewest_steps_path(G, start, goal, _finger_count)
    if path is None:
        return finish(
            RobotContactStatus.NO_PATH, _no_path_reason(G, start, transfers, pds, ctx.max_force), []
        )
    try:
        steps = _steps(ctx, path, pds, transfers)
    except _TimeoutError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while solving the path's forces",
            [],
        )
    if steps is None:
        return finish(
            RobotContactStatus.NO_PATH,
            "a minimum-norm force solve failed on the path found (numerical failure)",
            [],
        )
    return finish(RobotContactStatus.FOUND, "", steps)


def _transit_pairs(
    nodes: Iterable[Fingers], present: set[Fingers]
) -> list[tuple[Fingers, Fingers]]:
    """Every directed transit ``(c, d)`` among ``present``, each exactly once.

    A transit's union ``u`` (``c_i`` where set, else ``d_i``) is itself a node, and ``c, d`` are
    obtained from ``u`` by giving each of its fingers to both ends, to ``c`` only or to ``d``
    only; so enumerating ``3^k - 1`` splits of every node ``u`` with ``k`` fingers yields every
    transit once, with no shared point by construction.
    """
    if _all_len(present, 2):
        return _transit_pairs_2(nodes, present)
    out = []
    splits: dict[int, list[tuple[int, ...]]] = {}
    for u in nodes:
        filled = [i for i, x in enumerate(u) if x is not None]
        k = len(filled)
        if k not in splits:
            splits[k] = [p for p in itertools.product((0, 1, 2), repeat=k) if any(p)]
        for pat in splits[k]:
            c, d = list(u), list(u)
            for slot, x in zip(filled, pat, strict=True):
                if x == 1:
                    d[slot] = None
                elif x == 2:
                    c[slot] = None
            tc, td = tuple(c), tuple(d)
            if tc in present and td in present:
                out.append((tc, td))
    return out


def _all_len(present: set[Fingers], n: int) -> bool:
    return bool(present) and len(next(iter(present))) == n


def _transit_pairs_2(
    nodes: Iterable[Fingers], present: set[Fingers]
) -> list[tuple[Fingers, Fingers]]:
    """:func:`_transit_pairs` for two fingers, unrolled (same pairs, same rule)."""
    out = []
    none = (None, None)
    has_none = none in present
    for u in nodes:
        a, b = u
        if a is None and b is None:
            continue
        if a is None or b is None:
            if has_none:
                out += ((u, none), (none, u))
            continue
        ua, ub = (a, None), (None, b)
        ha, hb = ua in present, ub in present
        if ha:
            out += ((u, ua), (ua, u))
        if hb:
            out += ((u, ub), (ub, u))
        if ha and hb:
            out += ((ua, ub), (ub, ua))
        if has_none:
            out += ((u, none), (none, u))
    return out


def _finger_count(v: Node) -> int:
    return sum(x is not None for x in v[1])


def fewest_steps_path(
    G: nx.DiGraph, source: Hashable, target: Hashable, node_cost: Callable[[Hashable], float]
) -> list | None:
    """A path with the fewest edges from ``source`` to ``target``; among those, the least
    summed ``node_cost`` (>= 0) of the nodes after ``source``. ``None`` if there is none.

    ``networkx`` Dijkstra with edge weight ``B + node_cost(v)`` for an edge into ``v``, ``B``
    larger than any path's summed node cost (``1 + |V| max node_cost``): a path with fewer edges
    always weighs less, so the order is exactly lexicographic (steps, cost).

    >>> G = nx.DiGraph([("s", "a"), ("s", "b"), ("a", "t"), ("b", "t"), ("s", "c"), ("c", "d")])
    >>> G.add_edge("d", "t")
    >>> fewest_steps_path(G, "s", "t", lambda v: {"a": 2, "b": 1}.get(v, 0))
    ['s', 'b', 't']
    >>> fewest_steps_path(G, "t", "s", lambda v: 0) is None
    True
    """
    if source not in G or target not in G:
        return None
    cost = {v: node_cost(v) for v in G}
    big = 1.0 + len(cost) * max(cost.values(), default=0.0)
    try:
        return nx.dijkstra_path(G, source, target, weight=lambda u, v, d: big + cost[v])
    except nx.NetworkXNoPath:
        return None


def _add_pose_nodes(G: nx.DiGraph, pd: _PoseData, n: int, counts: dict[str, int]) -> None:
    """Adds the pose's nodes and its transit edges (both directions)."""
    nodes: list[Fingers] = []
    for fs, ok in pd.stable.items():
        if ok:
            nodes.extend(_arrangements(fs, n))
    j = pd.index
    G.add_nodes_from(((j, c) for c in nodes), pose_index=j)
    pairs = _transit_pairs(nodes, set(nodes))
    counts["transit"] += len(pairs) // 2
    G.add_edges_from((((j, c), (j, d)) for c, d in pairs), kind="transit")


def _add_transfer_edges(
    ctx: _Context,
    G: nx.DiGraph,
    tr: _Transfer,
    a: _PoseData,
    b: _PoseData,
    n: int,
    counts: dict[str, int],
) -> None:
    common = sorted(
        (fs for fs, ok in a.stable.items() if ok and b.stable.get(fs, False)),
        key=lambda fs: (len(fs), fs),
    )
    edges = []
    for fs in common:
        if _transfer_feasible(ctx, tr, a, fs):
            edges.extend(((a.index, c), (b.index, c)) for c in _arrangements(fs, n))
    counts["transfer"] += len(edges)
    G.add_edges_from(edges, kind="transfer", motion=tr.index)


def _no_path_reason(
    G: nx.DiGraph, start: Node, transfers: list[_Transfer], pds: list[_PoseData], max_force: float
) -> str:
    reach = nx.descendants(G, start) | {start}
    far = max(j for j, _ in reach)
    if far == len(pds) - 1:
        return (
            "the goal pose is reached but never with every finger released (no transit to the "
            "goal state with no fingers)"
        )
    tr = transfers[far]
    m = tr.motion
    what = f"{tr.report_type} {np.round(m.direction, 4).tolist()}"
    if m.type == "rotation":
        what += f" about {np.round(m.pivot_W, 4).tolist()}"
    head = (
        f"no transfer from pose {far} {np.round(pds[far].X, 4).tolist()} to pose {far + 1} "
        f"({what}) can be realised"
    )
    if tr.env is None:
        return f"{head}: {tr.reason}"
    ok = [fs for fs, v in tr.feasible.items() if v]
    reachable = {_key(c) for j, c in reach if j == far}
    if not tr.feasible:
        a = sum(pds[far].stable.values())
        b = sum(pds[far + 1].stable.values())
        return (
            f"{head}: no finger set is stabilisable at both poses ({a} finger sets at pose "
            f"{far}, {b} at pose {far + 1}, none in common)"
        )
    if not ok:
        test = (
            "hold the object by themselves in force closure"
            if tr.prehensile
            else "produce the motion wrench of eq. (3)"
        )
        return (
            f"{head}: none of the {len(tr.feasible)} finger sets stabilisable at both poses can "
            f"{test} with finger forces <= {max_force:g} N"
        )
    return (
        f"{head} from the finger contacts reachable at pose {far}: {len(ok)} finger sets "
        f"realise it, none of them among the {len(reachable)} reachable"
    )


# --------------------------------------------------------------------------------- steps


def _steps(
    ctx: _Context, path: list[Node], pds: list[_PoseData], transfers: list[_Transfer]
) -> list[RobotContactStep] | None:
    out = []
    prev: Node | None = None
    for node in path:
        j, c = node
        fs = _key(c)
        pd = pds[j]
        if prev is None or prev[0] == j:
            sol = pd.solutions.get(fs)
            if sol is None or not sol.feasible:
                sol = ctx.stabilize(pd, fs)
                pd.solutions[fs] = sol
                ctx._count(sol)
            if not sol.feasible:
                return None
            kind: StepKind = "start" if prev is None else "transit"
            out.append(_make_step(ctx, kind, pd, pd, c, sol, None))
        else:
            tr = transfers[prev[0]]
            a = pds[prev[0]]
            sol = tr.solutions.get(fs)
            if sol is None or not sol.feasible:
                sol = _transfer_solve(ctx, tr, a, fs)
                tr.solutions[fs] = sol
                ctx._count(sol)
            if not sol.feasible:
                return None
            out.append(_make_step(ctx, "transfer", pd, a, c, sol, tr))
        prev = node
    return out


def _make_step(
    ctx: _Context,
    kind: StepKind,
    pd: _PoseData,
    at: _PoseData,
    c: Fingers,
    sol: ForceSolution,
    tr: _Transfer | None,
) -> RobotContactStep:
    """A step at pose ``pd`` whose contacts and forces ``sol`` act at pose ``at``."""
    fingers = []
    for p in c:
        if p is None:
            fingers.append(None)
            continue
        pt = ctx.points[p]
        fingers.append(FingerStep(p, pt.edge, pt.s, at.p_W[p].copy(), np.array(sol.force(f"c{p}"))))
    env_contacts = tr.env if tr is not None else at.env
    env = tuple(
        EnvironmentStep(e.name.rsplit(":", 1)[0], e.p_W.copy(), np.array(sol.force(e.name)), e.mode)
        for e in env_contacts
    )
    return RobotContactStep(
        kind=kind,
        pose_index=pd.index,
        pose=pd.X.copy(),
        state=pd.state,
        fingers=tuple(fingers),
        environment=env,
        motion=None if tr is None else tr.motion,
        motion_type=None if tr is None else tr.report_type,
        k=None if tr is None or tr.prehensile else sol.k,
    )


# --------------------------------------------------------------------- one pose (Fig. 2)


CellClass = Literal["one_hand", "other_hand_free", "two_hands", "inaccessible", "unstable"]


@dataclass(frozen=True)
class RobotContactSpace:
    """The robot contact space of one pose for two fingers (paper Fig. 2).

    Attributes:
        points: the robot contact points.
        cells: ``cells[a][b]`` classifies ``(c1, c2)`` with index 0 meaning ``none`` and
            ``k + 1`` point ``k``: ``one_hand`` (stabilisable with at most one finger placed),
            ``other_hand_free`` (two fingers, one of them alone suffices), ``two_hands``
            (stabilisable only with both), ``inaccessible`` (a point not accessible, or both
            fingers on one point), ``unstable`` (accessible, not stabilisable).
        programs_solved: programs solved to classify the space.
    """

    points: tuple[RobotContactPoint, ...]
    cells: tuple[tuple[CellClass, ...], ...]
    programs_solved: int


def robot_contact_space(
    scenario: Scenario,
    X_WO: Pose,
    state: ContactState,
    surface_discretization: int | None = None,
    finger_radius: float = FINGER_RADIUS,
    solver: ForceFeasibilitySolver | None = None,
) -> RobotContactSpace:
    """Classifies every ``(c1, c2)`` of one pose as in paper Fig. 2 (two fingers)."""
    n_c = surface_discretization or scenario.planner.surface_discretization
    points = robot_contact_points(scenario.object.polygon, n_c)
    solver = solver or ForceFeasibilitySolver()
    before = solver.programs_solved
    ctx = _Context(scenario, points, finger_radius, solver, _Budget(None))
    pd = ctx.pose_data(0, X_WO, state)
    ctx.classify(pd, 2)
    choices: list[int | None] = [None, *range(n_c)]
    rows = []
    for a in choices:
        row: list[CellClass] = []
        for b in choices:
            used = [p for p in (a, b) if p is not None]
            if len(set(used)) != len(used) or not all(pd.accessible[p] for p in used):
                row.append("inaccessible")
                continue
            fs = tuple(sorted(used))
            if not pd.stable[fs]:
                row.append("unstable")
            elif len(fs) <= 1:
                row.append("one_hand")
            elif pd.stable[(fs[0],)] or pd.stable[(fs[1],)]:
                row.append("other_hand_free")
            else:
                row.append("two_hands")
        rows.append(tuple(row))
    return RobotContactSpace(points, tuple(rows), solver.programs_solved - before)


__all__ = [
    "FINGER_RADIUS",
    "RobotContactCounts",
    "RobotContactPoint",
    "RobotContactResult",
    "RobotContactSpace",
    "RobotContactStatus",
    "RobotContactStep",
    "accessible_points",
    "blocked_edges",
    "fewest_steps_path",
    "finger_support",
    "is_force_closure",
    "plan_robot_contacts",
    "polar_directions",
    "robot_contact_points",
    "robot_contact_space",
]
