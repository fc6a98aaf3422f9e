"""Force checks: equilibrium (paper eqs. 1 and 3), friction cones, force bounds, force closure.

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
* **Margins** (reported, not judged): per step, from its stored forces, the friction margin
  ``1 - |f_t| / (mu f_n)`` of each sticking contact carrying force (fingers; environment points
  about their normal, the largest margin over the normals of a vertex-vertex touch), the force
  margin ``1 - |f| / max_force`` of each finger, and ``k / (m g)`` of a non-prehensile transfer;
  the report keeps each step's smallest and the plan's.
* **Stabilisable nodes.** After a transfer the object rests at the new pose with the same
  fingers; unless the next step's forces already certify that (a transit that only removes
  fingers), a linear program (scipy ``linprog``; finger bounds as an inscribed 128-gon) checks
  that forces holding it there exist.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hierplan.plan_file import PlanStep
from hierplan.validate_plan.base import ValidatorBase
from hierplan.validate_plan.geometry import outward_normals, perp, place, rot


def _cone_rays(n: np.ndarray, mu: float) -> list[np.ndarray]:
    """The two edge rays of the friction cone about unit normal ``n``."""
    a = math.atan(mu)
    t = perp(n)
    return [math.cos(a) * n + math.sin(a) * t, math.cos(a) * n - math.sin(a) * t]


def _angle_from(u: np.ndarray, v: np.ndarray) -> float:
    """Signed angle from ``u`` to ``v``."""
    return math.atan2(u[0] * v[1] - u[1] * v[0], float(u @ v))


def cone_excess(f: np.ndarray, normals: Sequence[np.ndarray], mu: float) -> float:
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
    r = rot(edge) @ mean
    along = float(f @ r)
    return float(np.linalg.norm(f)) if along <= 0 else float(np.linalg.norm(f - along * r))


class ForceChecks(ValidatorBase):
    """The checks of forces: equilibrium, friction cones, bounds, closure, stabilisability."""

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
        V = place(X0, self.V_O)
        NV = outward_normals(V)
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
        V = place(X, self.V_O)
        NV = outward_normals(V)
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

    def check_forces(
        self, i: int, step: PlanStep, X: Sequence[float], X_prev: Sequence[float] | None
    ) -> None:
        """Equilibrium (static, or eq. 3), friction cones, sliding, modes and finger bounds."""
        X = np.asarray(X, dtype=float)
        V = place(X, self.V_O)
        NV = outward_normals(V)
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
            self.report.margin(i, "force", 1.0 - mag / self.fmax, f"finger {j}")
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
            fn, ft = float(F @ n), float(F @ perp(n))
            if fn > 1e-9 * max(1.0, self.weight) and self.mu_f > 0.0:
                self.report.margin(i, "friction", 1.0 - abs(ft) / (self.mu_f * fn), f"finger {j}")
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
            if m.k is not None and self.weight > 0.0:
                self.report.margin(i, "k", m.k / self.weight, "motion")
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
                    t = perp(n_best)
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
            self.friction_margin(i, F, normals, mu, name)
            excess = cone_excess(F, normals, mu)
            if excess > ftol:
                self.bad(
                    i,
                    "friction",
                    f"{label}: force {np.round(F, 6).tolist()} N is {excess:.3g} N outside the "
                    f"friction cone (mu = {mu:g})",
                )

    def friction_margin(
        self, i: int, F: np.ndarray, normals: Sequence[np.ndarray], mu: float, where: str
    ) -> None:
        """Records the friction margin of a sticking environment force ``F`` (module doc)."""
        best = None
        for n in normals:
            fn, ft = float(F @ n), float(F @ perp(n))
            if fn > 1e-9 * max(1.0, self.weight) and mu > 0.0:
                m = 1.0 - abs(ft) / (mu * fn)
                best = m if best is None else max(best, m)
        if best is not None:
            self.report.margin(i, "friction", best, where)


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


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
