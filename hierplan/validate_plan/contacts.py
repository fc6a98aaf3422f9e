"""Contact checks: contact states, environment and finger contacts, accessibility.

* **Contacts.** Environment points lie on the object's boundary and on the named obstacle's
  boundary, within the contact tolerance, and the obstacle appears in the step's contact state.
  Every principal contact of a step's contact state holds at its pose, and no obstacle closer
  than half the contact tolerance is missing from it. Finger points sit at ``(edge, s)`` of the
  object at the pose where their forces act, touch no obstacle themselves, and lie on an edge
  that has no edge-level contact (an obstacle vertex inside it or both its ends on an obstacle):
  the paper's accessibility rule (IV-C).
* **Non-penetration** (separating-axis depth, at most ``penetration``) at every step pose (here,
  in :meth:`ContactChecks.check_pose`) and at samples along each transfer no more than
  ``sample_step`` of vertex travel apart (in :mod:`hierplan.validate_plan.sequence`).

The contact states are the paper's principal contacts (IV-A): (obstacle, object feature, obstacle
feature) triples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hierplan.plan_file import PlanContact, PlanStep
from hierplan.validate_plan.base import ValidatorBase
from hierplan.validate_plan.geometry import (
    boundary_distance,
    feature_points,
    place,
    point_segment_distance,
    polygon_distance,
    segments_distance,
)


class ContactChecks(ValidatorBase):
    """The checks of contact states, environment contacts and finger contacts."""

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
        V = place(X, self.V_O)
        state = self.plan.contact_states[step.contact_state]
        named = set()
        for pc in state:
            if pc.obstacle not in self.obstacles:
                continue
            named.add(pc.obstacle)
            Q = self.obstacles[pc.obstacle]
            try:
                a, b = feature_points(V, pc.object)
                c, e = feature_points(Q, pc.fixed)
            except IndexError:
                continue
            gap = segments_distance(a, b, c, e)
            if gap <= self.ctol and pc.object[0] == "e" and pc.fixed[0] == "e":
                # an edge-edge contact touches along a segment: two touches a tolerance apart
                ends = [p for p in (a, b) if point_segment_distance(p, c, e) <= self.ctol]
                ends += [p for p in (c, e) if point_segment_distance(p, a, b) <= self.ctol]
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
                gap = polygon_distance(V, Q)
                if gap <= 0.5 * self.ctol:
                    self.bad(
                        i,
                        "contact_state",
                        f"the object touches {name} ({gap:.3g} m) but the contact state "
                        "does not name it",
                    )

    def check_contacts_at(
        self, i: int, step: PlanStep, X: Sequence[float], state_index: int
    ) -> None:
        """Environment points on both boundaries; fingers at (edge, s) and accessible."""
        X = np.asarray(X, dtype=float)
        V = place(X, self.V_O)
        state = self.plan.contact_states[state_index]
        obstacles_in_state = {pc.obstacle for pc in state}
        for j, e in enumerate(step.environment):
            if e.obstacle not in self.obstacles:
                self.bad(i, "environment_contact", f"contact {j}: no obstacle named {e.obstacle!r}")
                continue
            p = np.asarray(e.p_W, dtype=float)
            d_obj = boundary_distance(p, V)
            d_obs = boundary_distance(p, self.obstacles[e.obstacle])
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
                if boundary_distance(p, Q) <= self.ctol:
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
                point_segment_distance(q, a, b) <= self.ctol
                and np.linalg.norm(q - a) > self.ctol
                and np.linalg.norm(q - b) > self.ctol
            ):
                return True
        return boundary_distance(a, Q) <= self.ctol and boundary_distance(b, Q) <= self.ctol
