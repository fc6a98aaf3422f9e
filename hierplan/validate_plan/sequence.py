"""Step checks: transits and transfers, and the motions of transfers (paper IV-B, IV-C, eq. 3).

* **Transits** keep the pose and contact state, and change fingers only as paper IV-C allows:
  for every finger ``i``, ``c_i = d_i`` or one of them is ``none``.
* **Transfers** keep every finger's object-frame contact (edge and ``s``) of the previous step;
  the motion takes the previous pose to this one (a translation keeps the angle, a rotation is
  about its pivot, which must be an environment contact point); the stated direction is the
  motion's own ``[dx, dy, dtheta]`` up to a positive scale (for a rotation,
  ``omega x (p_WO - pivot)`` and ``sign(dtheta)``, as in the paper). The object must not
  penetrate an obstacle at samples along the motion no more than ``sample_step`` of vertex travel
  apart; the contacts and forces of a transfer are checked at its start pose.
"""

from __future__ import annotations

import math

import numpy as np

from hierplan.plan_file import FingerContact, PlanStep
from hierplan.validate_plan.contacts import ContactChecks
from hierplan.validate_plan.forces import ForceChecks
from hierplan.validate_plan.geometry import boundary_distance, place, rot


class SequenceChecks(ContactChecks, ForceChecks):
    """The checks of transit and transfer steps against the step before them."""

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
            R = rot(dX[2])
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
            V0 = place(X0, self.V_O)
            on_obj = boundary_distance(pivot, V0)
            on_obs = min(boundary_distance(pivot, Q) for Q in self.obstacles.values())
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
                    place(X0, self.V_O)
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


def _fdesc(f: FingerContact | None) -> str:
    return "none" if f is None else f"(e{f.edge}, s={f.s:.6g})"
