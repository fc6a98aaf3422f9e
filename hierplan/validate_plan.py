"""Independent validation of a plan file (``hierplan check SCENARIO plan.json``).

This module re-verifies a plan with its own small numpy/scipy functions: it imports none of the
planner's geometry, collision, contact, program or planner modules (only the scenario loader,
to read the scenario, and :mod:`hierplan.plan_file`, which is plain data). What it checks, per step
(``docs/usage.md`` lists the same rules):

* **Sequence.** Step 0 is the ``start`` step at the scenario's start pose with no fingers; the
  last step is at the goal pose (angles equal modulo a full turn) with no fingers; every finger
  list has ``robot.fingers`` entries.
* **Transits** keep the pose and contact state, and change fingers only as paper IV-C allows:
  for every finger ``i``, ``c_i = d_i`` or one of them is ``none``.
* **Transfers** keep every finger's object-frame contact (edge and ``s``) of the previous step;
  the motion takes the previous pose to this one (a translation keeps the angle, a rotation is
  about its pivot, which must be an environment contact point); the stated direction is the
  motion's own ``[dx, dy, dtheta]`` up to a positive scale (for a rotation,
  ``omega x (p_WO - pivot)`` and ``sign(dtheta)``, as in the paper).
* **Forces.** Start and transit steps: static equilibrium, ``sum f + m g = 0`` and the torque
  about the centre of mass ``= 0``. Non-prehensile transfers: eq. (3), the net wrench with
  gravity ``= k * direction`` with ``k > 0``, at the start pose. Prehensile transfers: they
  start in the free state (and may end touching, e.g. placing), have no environment forces,
  and the fingers alone hold the object in static equilibrium and in frictional force closure.
  Residuals are compared with ``equilibrium`` times the force scale ``max(m g, max |f_i|)``
  (times the object's radius for torques).
* **Friction cones.** Fingers: ``mu = robot.friction`` about the inward normal of their edge.
  Environment: ``mu`` of the named obstacle about the contact normal found from the geometry (the
  obstacle edge's normal when the point is inside an obstacle edge, else the object edge's inward
  normal, else, at a vertex-vertex touch, the cones of both obstacle edges at that vertex
  together); forces at the same point are summed first. Sliding contacts (transfers only) lie on
  the cone boundary with the tangential force opposing the point's slip; a sticking contact must
  not move during the motion.
* **Force bounds**: ``|f| <= robot.max_force`` for every finger.
* **Non-penetration** (separating-axis depth, at most ``penetration``) at every step pose and at
  samples along each transfer no more than ``sample_step`` of vertex travel apart.
* **Contacts.** Environment points lie on the object's boundary and on the named obstacle's
  boundary, within the contact tolerance, and the obstacle appears in the step's contact state.
  Every principal contact of a step's contact state holds at its pose, and no obstacle closer
  than half the contact tolerance is missing from it. Finger points sit at ``(edge, s)`` of the
  object at the pose where their forces act, touch no obstacle themselves, and lie on an edge
  that has no edge-level contact (an obstacle vertex inside it or both its ends on an obstacle):
  the paper's accessibility rule.
* **Stabilisable nodes.** After a transfer the object rests at the new pose with the same
  fingers; unless the next step's forces already certify that (a transit that only removes
  fingers), a linear program (scipy ``linprog``; finger bounds as an inscribed 128-gon) checks
  that forces holding it there exist.

A plan with status other than ``success`` has nothing to verify and is reported as invalid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hierplan.plan_file import FingerContact, Plan, PlanContact, PlanStep
from hierplan.scenario import Scenario


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of the checks.

    Attributes:
        equilibrium: relative wrench residual (of the force scale; torques also times the
            object's radius).
        friction: relative friction-cone, unilateral and sliding violation.
        force_bound: relative excess over ``max_force``.
        penetration: largest penetration depth (m).
        contact: distance (m) within which points and features count as touching; ``None``
            takes the scenario's ``planner.contact_tolerance``.
        point: distance (m) between a finger's stated point and its ``(edge, s)``, and within
            which two environment points count as one.
        pose: pose agreement (m, rad) with the start and goal and along motions.
        direction: largest angle (rad) between a stated motion direction and the motion's own.
        sample_step: largest vertex travel (m) between samples of a transfer.
    """

    equilibrium: float = 1e-6
    friction: float = 1e-6
    force_bound: float = 1e-6
    penetration: float = 1e-5
    contact: float | None = None
    point: float = 1e-6
    pose: float = 1e-6
    direction: float = 1e-6
    sample_step: float = 2e-4


@dataclass(frozen=True)
class Violation:
    """One rule a plan breaks.

    Attributes:
        step: index of the step (``None`` for the plan as a whole).
        check: the rule's short name (``equilibrium``, ``friction``, ``penetration``, ...).
        message: what is wrong, with the numbers.
    """

    step: int | None
    check: str
    message: str

    def __str__(self) -> str:
        where = "plan" if self.step is None else f"step {self.step}"
        return f"{where}: {self.check}: {self.message}"


@dataclass
class ValidationReport:
    """The result of :func:`validate_plan`; truthy when the plan breaks no rule.

    Attributes:
        violations: every rule broken.
        steps: number of steps checked.
        max_equilibrium_residual: largest relative wrench residual seen.
        max_penetration: largest penetration depth seen (m), over poses and motion samples.
        samples: poses checked for penetration.
        lp_checks: stabilisability linear programs solved.
    """

    violations: list[Violation] = field(default_factory=list)
    steps: int = 0
    max_equilibrium_residual: float = 0.0
    max_penetration: float = 0.0
    samples: int = 0
    lp_checks: int = 0

    def __bool__(self) -> bool:
        return not self.violations

    def add(self, step: int | None, check: str, message: str) -> None:
        self.violations.append(Violation(step, check, message))

    def summary(self) -> str:
        if self:
            return (
                f"valid: {self.steps} steps; largest relative wrench residual "
                f"{self.max_equilibrium_residual:.2g}, largest penetration "
                f"{self.max_penetration:.2g} m over {self.samples} poses; "
                f"{self.lp_checks} stabilisability LPs"
            )
        return f"invalid: {len(self.violations)} violation(s) in {self.steps} steps"


# ------------------------------------------------------------------------ small geometry


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _place(X: Sequence[float], p_O: np.ndarray) -> np.ndarray:
    """World points of object-frame points ``p_O`` at pose ``X``."""
    return np.asarray(p_O, dtype=float) @ _rot(X[2]).T + np.asarray(X[:2], dtype=float)


def _place_many(Xs: np.ndarray, p_O: np.ndarray) -> np.ndarray:
    """``(k, n, 2)``: the points at each of ``k`` poses."""
    c, s = np.cos(Xs[:, 2]), np.sin(Xs[:, 2])
    x = c[:, None] * p_O[None, :, 0] - s[:, None] * p_O[None, :, 1] + Xs[:, 0, None]
    y = s[:, None] * p_O[None, :, 0] + c[:, None] * p_O[None, :, 1] + Xs[:, 1, None]
    return np.stack([x, y], axis=-1)


def _outward_normals(V: np.ndarray) -> np.ndarray:
    """Unit outward normals of the edges of counter-clockwise polygons (``(..., n, 2)``)."""
    e = np.roll(V, -1, axis=-2) - V
    n = np.stack([e[..., 1], -e[..., 0]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def penetration_depths(Vs: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Separating-axis penetration depth of each convex polygon ``Vs[i]`` into convex ``Q``.

    The depth is the smallest overlap of the projections over the edge normals of both
    polygons (the smallest translation that separates them); 0 when they are apart or touch.

    Args:
        Vs: ``(k, n, 2)`` counter-clockwise polygons.
        Q: ``(m, 2)`` counter-clockwise polygon.

    >>> sq = np.array([[[0, 0], [1, 0], [1, 1], [0, 1]]], dtype=float)
    >>> penetration_depths(sq + [0.75, 0.5], sq[0]).round(12).tolist()
    [0.25]
    >>> penetration_depths(sq + [1.0, 0.0], sq[0]).tolist()
    [0.0]
    """
    Vs = np.asarray(Vs, dtype=float)
    Q = np.asarray(Q, dtype=float)
    k = len(Vs)
    axes = np.concatenate(
        [_outward_normals(Vs), np.broadcast_to(_outward_normals(Q), (k, len(Q), 2))], axis=1
    )  # (k, a, 2)
    pv = np.einsum("kad,knd->kan", axes, Vs)
    pq = np.einsum("kad,md->kam", axes, Q)
    overlap = np.minimum(pv.max(axis=2), pq.max(axis=2)) - np.maximum(
        pv.min(axis=2), pq.min(axis=2)
    )
    return np.maximum(overlap.min(axis=1), 0.0)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def _boundary_distance(p: np.ndarray, V: np.ndarray) -> float:
    """Distance from ``p`` to the boundary of polygon ``V``."""
    W = np.roll(V, -1, axis=0)
    return min(_point_segment_distance(p, V[i], W[i]) for i in range(len(V)))


def _segments_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> float:
    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0
    return min(
        _point_segment_distance(a, c, d),
        _point_segment_distance(b, c, d),
        _point_segment_distance(c, a, b),
        _point_segment_distance(d, a, b),
    )


def _feature_points(V: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The two ends of a feature (equal for a vertex) of polygon ``V``."""
    i = int(name[1:])
    if name[0] == "v":
        return V[i], V[i]
    return V[i], V[(i + 1) % len(V)]


def _polygon_distance(V: np.ndarray, Q: np.ndarray) -> float:
    """Distance between two convex polygons given they do not overlap by more than touching."""
    Vn, Qn = np.roll(V, -1, axis=0), np.roll(Q, -1, axis=0)
    return min(
        _segments_distance(V[i], Vn[i], Q[j], Qn[j]) for i in range(len(V)) for j in range(len(Q))
    )


def _perp(v: np.ndarray) -> np.ndarray:
    return np.array([-v[1], v[0]])


def _cone_rays(n: np.ndarray, mu: float) -> list[np.ndarray]:
    """The two edge rays of the friction cone about unit normal ``n``."""
    a = math.atan(mu)
    t = _perp(n)
    return [math.cos(a) * n + math.sin(a) * t, math.cos(a) * n - math.sin(a) * t]


def _angle_from(u: np.ndarray, v: np.ndarray) -> float:
    """Signed angle from ``u`` to ``v``."""
    return math.atan2(u[0] * v[1] - u[1] * v[0], float(u @ v))


def _cone_excess(f: np.ndarray, normals: Sequence[np.ndarray], mu: float) -> float:
    """How far (N) force ``f`` lies outside the conic hull of the friction cones about
    ``normals`` (0 inside): the distance from ``f`` to that hull."""
    if float(np.linalg.norm(f)) == 0.0:
        return 0.0
    rays = [r for n in normals for r in _cone_rays(n, mu)]
    mean = np.sum(normals, axis=0)
    mean = mean / np.linalg.norm(mean)
    angles = [_angle_from(mean, r) for r in rays]
    lo, hi = min(angles), max(angles)
    a = _angle_from(mean, f)
    if lo <= a <= hi:
        return 0.0
    edge = lo if abs(a - lo) < abs(a - hi) else hi
    r = _rot(edge) @ mean
    along = float(f @ r)
    return float(np.linalg.norm(f)) if along <= 0 else float(np.linalg.norm(f - along * r))


# -------------------------------------------------------------------------- the validator


@dataclass(frozen=True)
class _EnvPoint:
    """An environment point contact found from the geometry."""

    obstacle: str
    p_W: np.ndarray
    normals: tuple[np.ndarray, ...]


class _Validator:
    def __init__(self, scenario: Scenario, plan: Plan, tol: Tolerances) -> None:
        self.s = scenario
        self.plan = plan
        self.tol = tol
        self.ctol = scenario.planner.contact_tolerance if tol.contact is None else tol.contact
        self.V_O = np.array(scenario.object.polygon.vertices, dtype=float)
        self.radius = float(np.max(np.linalg.norm(self.V_O, axis=1)))
        self.obstacles = {
            o.name: np.array(o.polygon.vertices, dtype=float) for o in scenario.obstacles
        }
        self.mu_env = {o.name: float(o.friction) for o in scenario.obstacles}
        self.mu_f = float(scenario.robot.friction)
        self.fmax = float(scenario.robot.max_force)
        self.weight = float(scenario.object.mass * scenario.gravity)
        self.report = ValidationReport(steps=len(plan.steps))

    # ---------------------------------------------------------------- helpers
    def bad(self, i: int | None, check: str, msg: str) -> None:
        self.report.add(i, check, msg)

    def depth(self, Xs: np.ndarray) -> tuple[float, str]:
        Vs = _place_many(np.atleast_2d(np.asarray(Xs, dtype=float)), self.V_O)
        self.report.samples += len(Vs)
        worst, name = 0.0, ""
        for oname, Q in self.obstacles.items():
            d = float(penetration_depths(Vs, Q).max())
            if d > worst:
                worst, name = d, oname
        self.report.max_penetration = max(self.report.max_penetration, worst)
        return worst, name

    def edge_geometry(self, X: Sequence[float], edge: int) -> tuple[np.ndarray, np.ndarray]:
        V = _place(X, self.V_O)
        return V[edge], V[(edge + 1) % len(V)]

    def finger_point(self, X: Sequence[float], f: FingerContact) -> np.ndarray:
        a, b = self.edge_geometry(X, f.edge)
        return a + (b - a) * (f.s / float(np.linalg.norm(b - a)))

    def env_normals(
        self, X: Sequence[float], obstacle: str, p: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Contact normals (into the object) at a point where the object touches ``obstacle``."""
        Q = self.obstacles[obstacle]
        NQ = _outward_normals(Q)
        Qn = np.roll(Q, -1, axis=0)
        for j in range(len(Q)):
            if (
                _point_segment_distance(p, Q[j], Qn[j]) <= self.ctol
                and np.linalg.norm(p - Q[j]) > self.ctol
                and np.linalg.norm(p - Qn[j]) > self.ctol
            ):
                return (NQ[j],)
        V = _place(X, self.V_O)
        NV = _outward_normals(V)
        Vn = np.roll(V, -1, axis=0)
        for i in range(len(V)):
            if (
                _point_segment_distance(p, V[i], Vn[i]) <= self.ctol
                and np.linalg.norm(p - V[i]) > self.ctol
                and np.linalg.norm(p - Vn[i]) > self.ctol
            ):
                return (-NV[i],)
        # vertex-vertex: both obstacle edges at the obstacle vertex
        j = int(np.argmin(np.linalg.norm(Q - p, axis=1)))
        return (NQ[(j - 1) % len(Q)], NQ[j])

    def env_points(self, X: Sequence[float]) -> list[_EnvPoint]:
        """Every environment point contact at pose ``X``, from the geometry alone."""
        V = _place(X, self.V_O)
        NV = _outward_normals(V)
        Vn = np.roll(V, -1, axis=0)
        out: list[_EnvPoint] = []
        for name, Q in self.obstacles.items():
            if _polygon_distance(V, Q) > self.ctol:
                continue
            for v in V:
                if _boundary_distance(v, Q) <= self.ctol:
                    out.append(_EnvPoint(name, v, self.env_normals(X, name, v)))
            for q in Q:
                for i in range(len(V)):
                    if (
                        _point_segment_distance(q, V[i], Vn[i]) <= self.ctol
                        and np.linalg.norm(q - V[i]) > self.ctol
                        and np.linalg.norm(q - Vn[i]) > self.ctol
                    ):
                        out.append(_EnvPoint(name, q, (-NV[i],)))
        return out

    def velocity(self, step: PlanStep, X0: Sequence[float], p: np.ndarray) -> np.ndarray:
        """Velocity of the object point at ``p`` along the transfer (per unit of motion)."""
        m = step.motion
        X1 = np.asarray(step.X_WO)
        if m.type == "rotation":
            w = math.copysign(1.0, X1[2] - X0[2])
            return w * _perp(p - np.asarray(m.pivot_W))
        d = X1 - np.asarray(X0)
        if m.type == "translation":
            return d[:2] / max(float(np.linalg.norm(d[:2])), 1e-300)
        return d[:2] + d[2] * _perp(p - np.asarray(X0[:2]))

    # ------------------------------------------------------------------ checks
    def run(self) -> ValidationReport:
        plan, s = self.plan, self.s
        if plan.scenario != s.name:
            self.bad(
                None, "scenario", f"the plan is for scenario {plan.scenario!r}, not {s.name!r}"
            )
        if plan.status != "success":
            reason = f" ({plan.failure.stage}: {plan.failure.reason})" if plan.failure else ""
            self.bad(
                None, "status", f"the plan has status {plan.status}{reason}: nothing to execute"
            )
            return self.report
        for i, pc_list in enumerate(plan.contact_states):
            for pc in pc_list:
                self.check_pc_names(i, pc)
        steps = plan.steps
        for i, step in enumerate(steps):
            if len(step.fingers) != s.robot.fingers:
                self.bad(
                    i,
                    "fingers",
                    f"has {len(step.fingers)} entries; the robot has {s.robot.fingers}",
                )
            for j, f in enumerate(step.fingers):
                if f is not None and not 0 <= f.edge < len(self.V_O):
                    self.bad(i, "fingers", f"finger {j}: the object has no edge e{f.edge}")
        if self.report.violations:
            return self.report
        first, last = steps[0], steps[-1]
        if first.kind != "start":
            self.bad(0, "start", f"the first step must be a start step, not {first.kind}")
        if not _same_pose(first.X_WO, s.start, self.tol.pose):
            self.bad(0, "start", f"pose {list(first.X_WO)} is not the start pose {list(s.start)}")
        if any(f is not None for f in first.fingers):
            self.bad(0, "start", "the start step must have no fingers")
        if not _same_pose(last.X_WO, s.goal, self.tol.pose):
            self.bad(
                len(steps) - 1,
                "goal",
                f"pose {list(last.X_WO)} is not the goal pose {list(s.goal)}",
            )
        if any(f is not None for f in last.fingers):
            self.bad(len(steps) - 1, "goal", "the last step must have no fingers")
        for i, step in enumerate(steps):
            if i > 0 and step.kind == "start":
                self.bad(i, "start", "only the first step may be a start step")
            self.check_pose(i, step)
            if step.kind == "transfer":
                self.check_transfer(i, steps[i - 1], step)
                self.check_after_transfer(i, step, steps[i + 1] if i + 1 < len(steps) else None)
            else:
                if step.kind == "transit" and i > 0:
                    self.check_transit(i, steps[i - 1], step)
                self.check_contacts_at(i, step, step.X_WO, step.contact_state)
                self.check_forces(i, step, step.X_WO, None)
        return self.report

    def check_pc_names(self, i: int, pc: PlanContact) -> None:
        where = f"contact_states[{i}]"
        if pc.obstacle not in self.obstacles:
            self.bad(None, "contact_state", f"{where}: no obstacle named {pc.obstacle!r}")
            return
        for name, n in ((pc.object, len(self.V_O)), (pc.fixed, len(self.obstacles[pc.obstacle]))):
            if int(name[1:]) >= n:
                self.bad(None, "contact_state", f"{where}: feature {name} does not exist")

    def check_pose(self, i: int, step: PlanStep) -> None:
        """Non-penetration at the step pose and the step's contact state holds there."""
        X = np.asarray(step.X_WO, dtype=float)
        d, name = self.depth(X[None])
        if d > self.tol.penetration:
            self.bad(i, "penetration", f"the object penetrates {name} by {d:.3g} m at its pose")
        V = _place(X, self.V_O)
        state = self.plan.contact_states[step.contact_state]
        named = set()
        for pc in state:
            if pc.obstacle not in self.obstacles:
                continue
            named.add(pc.obstacle)
            Q = self.obstacles[pc.obstacle]
            try:
                a, b = _feature_points(V, pc.object)
                c, e = _feature_points(Q, pc.fixed)
            except IndexError:
                continue
            gap = _segments_distance(a, b, c, e)
            if gap <= self.ctol and pc.object[0] == "e" and pc.fixed[0] == "e":
                # an edge-edge contact touches along a segment: two touches a tolerance apart
                ends = [p for p in (a, b) if _point_segment_distance(p, c, e) <= self.ctol]
                ends += [p for p in (c, e) if _point_segment_distance(p, a, b) <= self.ctol]
                spread = max(
                    (float(np.linalg.norm(p - q)) for p in ends for q in ends), default=0.0
                )
                if spread < self.ctol:
                    gap = float("inf")
            if gap > self.ctol:
                self.bad(
                    i,
                    "contact_state",
                    f"principal contact ({pc.obstacle}, {pc.object}, {pc.fixed}) does not hold: "
                    f"the features are {gap:.3g} m apart",
                )
        for name, Q in self.obstacles.items():
            if name not in named:
                gap = _polygon_distance(V, Q)
                if gap <= 0.5 * self.ctol:
                    self.bad(
                        i,
                        "contact_state",
                        f"the object touches {name} ({gap:.3g} m) but the contact state "
                        "does not name it",
                    )

    def check_transit(self, i: int, prev: PlanStep, step: PlanStep) -> None:
        if not np.allclose(prev.X_WO, step.X_WO, atol=1e-12, rtol=0):
            self.bad(i, "transit", "a transit must keep the object pose")
        if prev.contact_state != step.contact_state:
            self.bad(i, "transit", "a transit must keep the contact state")
        for j, (c, d) in enumerate(zip(prev.fingers, step.fingers, strict=True)):
            if c is None or d is None:
                continue
            if not c.same_contact(d):
                self.bad(
                    i,
                    "transit",
                    f"finger {j} jumps from (e{c.edge}, {c.s:.4g}) to (e{d.edge}, {d.s:.4g}) "
                    "without leaving the object (paper IV-C: c_i = d_i or one of them none)",
                )

    def check_transfer(self, i: int, prev: PlanStep, step: PlanStep) -> None:
        m = step.motion
        X0 = np.asarray(prev.X_WO, dtype=float)
        X1 = np.asarray(step.X_WO, dtype=float)
        for j, (c, d) in enumerate(zip(prev.fingers, step.fingers, strict=True)):
            if (c is None) != (d is None) or (c is not None and not c.same_contact(d)):
                self.bad(
                    i,
                    "transfer",
                    f"finger {j} does not keep its object-frame contact "
                    f"({_fdesc(c)} before, {_fdesc(d)} in the transfer)",
                )
        if np.allclose(X0, X1, atol=1e-12, rtol=0):
            self.bad(i, "motion", "a transfer must move the object")
            return
        # the motion's own direction, and the end pose reached
        dX = X1 - X0
        if m.type == "translation":
            if abs(dX[2]) > self.tol.pose:
                self.bad(i, "motion", f"a translation changes the angle by {dX[2]:.3g} rad")
            own = np.array([dX[0], dX[1], 0.0])
        elif m.type == "rotation":
            pivot = np.asarray(m.pivot_W, dtype=float)
            if dX[2] == 0.0:
                self.bad(i, "motion", "a rotation must change the angle")
                return
            R = _rot(dX[2])
            end = R @ (X0[:2] - pivot) + pivot
            gap = float(np.linalg.norm(end - X1[:2]))
            if gap > self.tol.pose:
                self.bad(
                    i,
                    "motion",
                    f"rotating the previous pose about the pivot by {dX[2]:.4g} rad misses "
                    f"this pose by {gap:.3g} m",
                )
            w = math.copysign(1.0, dX[2])
            r = X0[:2] - pivot
            own = np.array([-w * r[1], w * r[0], w])
            V0 = _place(X0, self.V_O)
            on_obj = _boundary_distance(pivot, V0)
            on_obs = min(_boundary_distance(pivot, Q) for Q in self.obstacles.values())
            if on_obj > self.ctol or on_obs > self.ctol:
                self.bad(
                    i,
                    "motion",
                    f"the pivot {list(pivot)} is not an environment contact point (it is "
                    f"{on_obj:.3g} m from the object and {on_obs:.3g} m from the nearest obstacle)",
                )
        else:
            own = dX.copy()
        if m.direction is not None and np.linalg.norm(own) > 0:
            given = np.asarray(m.direction, dtype=float)
            ng = float(np.linalg.norm(given))
            cos = float(given @ own) / (ng * float(np.linalg.norm(own))) if ng > 0 else -1.0
            angle = math.acos(max(-1.0, min(1.0, cos)))
            if angle > self.tol.direction:
                self.bad(
                    i,
                    "motion",
                    f"the stated direction {list(given)} is {angle:.3g} rad off the motion's "
                    f"own direction {own.round(6).tolist()}",
                )
        # non-penetration along the motion
        reach = float(
            np.max(
                np.linalg.norm(
                    _place(X0, self.V_O)
                    - (np.asarray(m.pivot_W) if m.type == "rotation" else X0[:2]),
                    axis=1,
                )
            )
        )
        if m.type == "rotation":
            travel = abs(dX[2]) * reach
        elif m.type == "translation":
            travel = float(np.linalg.norm(dX[:2]))
        else:
            travel = float(np.linalg.norm(dX[:2])) + abs(dX[2]) * self.radius
        n = max(2, math.ceil(travel / self.tol.sample_step) + 1)
        t = np.linspace(0.0, 1.0, n)
        if m.type == "rotation":
            pivot = np.asarray(m.pivot_W, dtype=float)
            ang = t * dX[2]
            c, sn = np.cos(ang), np.sin(ang)
            r = X0[:2] - pivot
            Xs = np.stack(
                [c * r[0] - sn * r[1] + pivot[0], sn * r[0] + c * r[1] + pivot[1], X0[2] + ang],
                axis=1,
            )
        else:
            Xs = X0[None] + t[:, None] * dX[None]
        d, name = self.depth(Xs)
        if d > self.tol.penetration:
            self.bad(i, "penetration", f"the motion penetrates {name} by {d:.3g} m")
        # forces at the start of the motion
        self.check_contacts_at(i, step, X0, prev.contact_state)
        if m.type == "prehensile":
            self.check_prehensile(i, prev, step, X0)
        self.check_forces(i, step, X0, prev.X_WO)

    def check_prehensile(self, i: int, prev: PlanStep, step: PlanStep, X0: np.ndarray) -> None:
        if self.plan.contact_states[prev.contact_state]:
            self.bad(
                i,
                "prehensile",
                f"a prehensile move must start in the free state (step {i - 1} is not free)",
            )
        if step.environment:
            self.bad(i, "prehensile", "a prehensile move has no environment forces")
        fingers = [f for f in step.fingers if f is not None]
        if not fingers:
            self.bad(i, "prehensile", "a prehensile move needs fingers")
            return
        V = _place(X0, self.V_O)
        NV = _outward_normals(V)
        rays = []
        for f in fingers:
            p = self.finger_point(X0, f)
            for r in _cone_rays(-NV[f.edge], self.mu_f):
                rays.append([r[0], r[1], _cross(p - X0[:2], r) / self.radius])
        if not _spans_all_wrenches(np.array(rays).T):
            self.bad(
                i,
                "prehensile",
                "the fingers are not in force closure (their friction cones cannot resist "
                "every wrench)",
            )

    def check_after_transfer(self, i: int, step: PlanStep, nxt: PlanStep | None) -> None:
        """The node reached by a transfer (new pose, same fingers) must be stabilisable."""
        held = [f for f in step.fingers if f is not None]
        if nxt is not None and nxt.kind == "transit":
            kept = all(
                d is None or (c is not None and c.same_contact(d))
                for c, d in zip(step.fingers, nxt.fingers, strict=True)
            )
            if kept:
                return  # the transit's own static forces, with zeros elsewhere, certify it
        X = np.asarray(step.X_WO, dtype=float)
        V = _place(X, self.V_O)
        NV = _outward_normals(V)
        columns: list[tuple[np.ndarray, np.ndarray, int | None]] = []
        for e in self.env_points(X):
            for n in e.normals:
                for r in _cone_rays(n, self.mu_env[e.obstacle]):
                    columns.append((e.p_W, r, None))
        for k, f in enumerate(held):
            p = self.finger_point(X, f)
            for r in _cone_rays(-NV[f.edge], self.mu_f):
                columns.append((p, r, k))
        self.report.lp_checks += 1
        if not self._stabilisable(X, columns, len(held)):
            self.bad(
                i,
                "stabilisable",
                "after the transfer no forces within the friction cones and max_force hold the "
                "object at the new pose with the same fingers",
            )

    def _stabilisable(
        self, X: np.ndarray, columns: list[tuple[np.ndarray, np.ndarray, int | None]], nf: int
    ) -> bool:
        from scipy.optimize import linprog

        if not columns:
            return self.weight == 0.0
        A = np.array(
            [[r[0], r[1], _cross(p - X[:2], r) / self.radius] for p, r, _ in columns]
        ).T  # (3, m)
        b = np.array([0.0, self.weight, 0.0])
        rows, rhs = [], []
        K = 128
        for k in range(nf):
            idx = [j for j, (_, _, owner) in enumerate(columns) if owner == k]
            for a in np.arange(K) * 2 * math.pi / K:
                u = np.array([math.cos(a), math.sin(a)])
                row = np.zeros(len(columns))
                for j in idx:
                    row[j] = float(u @ columns[j][1])
                rows.append(row)
                rhs.append(self.fmax * math.cos(math.pi / K))
        res = linprog(
            np.zeros(len(columns)),
            A_ub=np.array(rows) if rows else None,
            b_ub=np.array(rhs) if rhs else None,
            A_eq=A,
            b_eq=b,
            bounds=(0, None),
            method="highs",
        )
        return bool(res.status == 0)

    def check_contacts_at(
        self, i: int, step: PlanStep, X: Sequence[float], state_index: int
    ) -> None:
        """Environment points on both boundaries; fingers at (edge, s) and accessible."""
        X = np.asarray(X, dtype=float)
        V = _place(X, self.V_O)
        state = self.plan.contact_states[state_index]
        obstacles_in_state = {pc.obstacle for pc in state}
        for j, e in enumerate(step.environment):
            if e.obstacle not in self.obstacles:
                self.bad(i, "environment_contact", f"contact {j}: no obstacle named {e.obstacle!r}")
                continue
            p = np.asarray(e.p_W, dtype=float)
            d_obj = _boundary_distance(p, V)
            d_obs = _boundary_distance(p, self.obstacles[e.obstacle])
            if d_obj > self.ctol or d_obs > self.ctol:
                self.bad(
                    i,
                    "environment_contact",
                    f"contact {j} at {list(e.p_W)} is {d_obj:.3g} m from the object's boundary "
                    f"and {d_obs:.3g} m from {e.obstacle}'s",
                )
            if e.obstacle not in obstacles_in_state:
                self.bad(
                    i,
                    "environment_contact",
                    f"contact {j} is with {e.obstacle}, which the contact state does not name",
                )
        for j, f in enumerate(step.fingers):
            if f is None:
                continue
            a, b = V[f.edge], V[(f.edge + 1) % len(V)]
            L = float(np.linalg.norm(b - a))
            if f.s > L + self.tol.point:
                self.bad(
                    i,
                    "finger_contact",
                    f"finger {j}: s = {f.s:.6g} m is beyond edge e{f.edge} ({L:.6g} m)",
                )
                continue
            p = a + (b - a) * (f.s / L)
            gap = float(np.linalg.norm(p - np.asarray(f.p_W)))
            if gap > self.tol.point:
                self.bad(
                    i,
                    "finger_contact",
                    f"finger {j}: point {list(f.p_W)} is {gap:.3g} m from (e{f.edge}, s={f.s:.6g}) "
                    "on the object where its force acts",
                )
            for name, Q in self.obstacles.items():
                if _boundary_distance(p, Q) <= self.ctol:
                    self.bad(
                        i, "accessibility", f"finger {j} at {p.round(6).tolist()} touches {name}"
                    )
                elif self.edge_in_contact(a, b, Q):
                    self.bad(
                        i,
                        "accessibility",
                        f"finger {j} is on edge e{f.edge}, which is in contact with {name}",
                    )

    def edge_in_contact(self, a: np.ndarray, b: np.ndarray, Q: np.ndarray) -> bool:
        """An edge-level contact: an obstacle vertex inside the edge, or both ends on ``Q``."""
        for q in Q:
            if (
                _point_segment_distance(q, a, b) <= self.ctol
                and np.linalg.norm(q - a) > self.ctol
                and np.linalg.norm(q - b) > self.ctol
            ):
                return True
        return _boundary_distance(a, Q) <= self.ctol and _boundary_distance(b, Q) <= self.ctol

    def check_forces(
        self, i: int, step: PlanStep, X: Sequence[float], X_prev: Sequence[float] | None
    ) -> None:
        """Equilibrium (static, or eq. 3), friction cones, sliding, modes and finger bounds."""
        X = np.asarray(X, dtype=float)
        V = _place(X, self.V_O)
        NV = _outward_normals(V)
        m = step.motion
        points: list[np.ndarray] = []
        forces: list[np.ndarray] = []
        for j, f in enumerate(step.fingers):
            if f is None:
                continue
            F = np.asarray(f.f_W, dtype=float)
            p = np.asarray(f.p_W, dtype=float)
            points.append(p)
            forces.append(F)
            mag = float(np.linalg.norm(F))
            if mag > self.fmax * (1 + self.tol.force_bound):
                self.bad(
                    i, "force_bound", f"finger {j}: |f| = {mag:.6g} N > max_force {self.fmax:g} N"
                )
        for e in step.environment:
            points.append(np.asarray(e.p_W, dtype=float))
            forces.append(np.asarray(e.f_W, dtype=float))
        scale = max(self.weight, max((float(np.linalg.norm(F)) for F in forces), default=0.0))
        ftol = self.tol.friction * scale
        for j, f in enumerate(step.fingers):
            if f is None:
                continue
            n = -NV[f.edge]
            F = np.asarray(f.f_W, dtype=float)
            fn, ft = float(F @ n), float(F @ _perp(n))
            if fn < -ftol:
                self.bad(i, "friction", f"finger {j} pulls: normal force {fn:.6g} N < 0")
            elif abs(ft) > self.mu_f * fn + ftol:
                self.bad(
                    i,
                    "friction",
                    f"finger {j}: |f_t| = {abs(ft):.6g} N > mu f_n = {self.mu_f * fn:.6g} N "
                    f"(mu = {self.mu_f:g})",
                )
        self.check_environment_forces(i, step, X, X_prev, ftol)
        # equilibrium
        net = np.array([0.0, -self.weight])
        torque = 0.0
        for p, F in zip(points, forces, strict=True):
            net = net + F
            torque += _cross(p - X[:2], F)
        w = np.array([net[0], net[1], torque])
        if m is not None and m.type != "prehensile":
            if not (m.k is not None and m.k > 0):
                self.bad(i, "equilibrium", f"eq. (3) needs k > 0, got {m.k}")
            want = (m.k or 0.0) * np.asarray(m.direction, dtype=float)
            what = "eq. (3) net wrench - k * direction"
        else:
            want = np.zeros(3)
            what = "static equilibrium wrench"
        res = w - want
        rel = max(abs(res[0]) / scale, abs(res[1]) / scale, abs(res[2]) / (scale * self.radius))
        self.report.max_equilibrium_residual = max(self.report.max_equilibrium_residual, rel)
        if rel > self.tol.equilibrium:
            self.bad(
                i,
                "equilibrium",
                f"{what} = [{res[0]:.3g} N, {res[1]:.3g} N, {res[2]:.3g} N m] "
                f"(relative {rel:.3g} > {self.tol.equilibrium:g})",
            )

    def check_environment_forces(
        self, i: int, step: PlanStep, X: np.ndarray, X_prev: Sequence[float] | None, ftol: float
    ) -> None:
        # group forces at the same point of the same obstacle
        groups: list[tuple[str, np.ndarray, np.ndarray, list[int]]] = []
        for j, e in enumerate(step.environment):
            if e.obstacle not in self.obstacles:
                continue
            p = np.asarray(e.p_W, dtype=float)
            for g, (name, q, _, members) in enumerate(groups):
                if name == e.obstacle and np.linalg.norm(p - q) <= self.tol.point:
                    groups[g] = (name, q, groups[g][2] + np.asarray(e.f_W), [*members, j])
                    break
            else:
                groups.append((e.obstacle, p, np.asarray(e.f_W, dtype=float), [j]))
        transfer = step.kind == "transfer"
        for name, p, F, members in groups:
            mu = self.mu_env[name]
            normals = self.env_normals(X, name, p)
            modes = {step.environment[j].mode for j in members}
            label = "contact " + ",".join(str(j) for j in members) + f" ({name})"
            if len(modes) > 1:
                self.bad(i, "mode", f"{label}: contacts at one point with different modes")
                continue
            mode = modes.pop()
            if mode == "sliding" and not transfer:
                self.bad(i, "mode", f"{label}: sliding in a {step.kind} step (nothing moves)")
                continue
            if transfer:
                v = self.velocity(step, X_prev, p)
                speed = float(np.linalg.norm(v))
                vscale = max(1.0, self.radius)
                n_best = min(normals, key=lambda n: abs(float(v @ n)))
                vn = float(v @ n_best)
                if speed <= 1e-9 * vscale:
                    if mode == "sliding":
                        self.bad(i, "mode", f"{label}: marked sliding but the point does not move")
                        continue
                elif mode == "sticking":
                    self.bad(
                        i,
                        "mode",
                        f"{label}: marked sticking but the point moves (speed {speed:.3g} per "
                        "unit motion)",
                    )
                    continue
                elif abs(vn) > 1e-6 * max(speed, 1e-300) and vn > 0:
                    if float(np.linalg.norm(F)) > ftol:
                        self.bad(
                            i, "mode", f"{label}: the contact breaks but carries {F.tolist()} N"
                        )
                    continue
                elif abs(vn) > 1e-6 * speed:
                    self.bad(i, "mode", f"{label}: the motion pushes the point into {name}")
                    continue
                if mode == "sliding":
                    fn = float(F @ n_best)
                    t = _perp(n_best)
                    slip = math.copysign(1.0, float(v @ t))
                    ft_along_slip = float(F @ t) * slip
                    if fn < -ftol:
                        self.bad(i, "friction", f"{label} pulls: normal force {fn:.6g} N < 0")
                    elif abs(ft_along_slip + mu * fn) > ftol:
                        self.bad(
                            i,
                            "friction",
                            f"{label} slides: friction along the slip {ft_along_slip:.6g} N "
                            f"!= -mu f_n = {-mu * fn:.6g} N (it must oppose the slip on the cone "
                            "boundary)",
                        )
                    continue
            excess = _cone_excess(F, normals, mu)
            if excess > ftol:
                self.bad(
                    i,
                    "friction",
                    f"{label}: force {np.round(F, 6).tolist()} N is {excess:.3g} N outside the "
                    f"friction cone (mu = {mu:g})",
                )


def _same_pose(A: Sequence[float], B: Sequence[float], tol: float) -> bool:
    """Equal positions and equal angles modulo a full turn, within ``tol``.

    >>> _same_pose([0, 0, 3 * math.pi / 2], [0, 0, -math.pi / 2], 1e-9)
    True
    """
    turn = (float(A[2]) - float(B[2]) + math.pi) % (2 * math.pi) - math.pi
    return abs(A[0] - B[0]) <= tol and abs(A[1] - B[1]) <= tol and abs(turn) <= tol


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _fdesc(f: FingerContact | None) -> str:
    return "none" if f is None else f"(e{f.edge}, s={f.s:.6g})"


def _spans_all_wrenches(W: np.ndarray) -> bool:
    """Whether non-negative combinations of the columns of ``W`` (3, m) reach every wrench."""
    from scipy.optimize import linprog

    if np.linalg.matrix_rank(W) < 3:
        return False
    for axis in range(3):
        for sign in (1.0, -1.0):
            b = np.zeros(3)
            b[axis] = sign
            res = linprog(np.zeros(W.shape[1]), A_eq=W, b_eq=b, bounds=(0, None), method="highs")
            if res.status != 0:
                return False
    return True


def validate_plan(
    scenario: Scenario, plan: Plan, tolerances: Tolerances | None = None
) -> ValidationReport:
    """Checks every step of ``plan`` against ``scenario`` (see the module docstring).

    Returns:
        A report listing every violation with its step index (empty when the plan is valid).
    """
    return _Validator(scenario, plan, tolerances or Tolerances()).run()
