"""The validator's entry point: :func:`validate_plan` walks a plan's steps.

A plan (paper IV) goes from the start pose to the goal pose by transits and transfers. The walk
checks the plan as a whole and its step sequence, then hands each step to the step, contact and
force checks (:mod:`~hierplan.validate_plan.sequence`, :mod:`~hierplan.validate_plan.contacts`,
:mod:`~hierplan.validate_plan.forces`).

* **Sequence.** Step 0 is the ``start`` step at the scenario's start pose with no fingers; the
  last step is at the goal pose (angles equal modulo a full turn) with no fingers; every finger
  list has ``robot.fingers`` entries.

A plan with status other than ``success`` has nothing to verify and is reported as invalid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hierplan.plan_file import Plan
from hierplan.scenario import Scenario
from hierplan.validate_plan.report import Tolerances, ValidationReport
from hierplan.validate_plan.sequence import SequenceChecks


class _Validator(SequenceChecks):
    """One validation of a plan against its scenario."""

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


def _same_pose(A: Sequence[float], B: Sequence[float], tol: float) -> bool:
    """Equal positions and equal angles modulo a full turn, within ``tol``.

    >>> _same_pose([0, 0, 3 * math.pi / 2], [0, 0, -math.pi / 2], 1e-9)
    True
    """
    turn = (float(A[2]) - float(B[2]) + math.pi) % (2 * math.pi) - math.pi
    return abs(A[0] - B[0]) <= tol and abs(A[1] - B[1]) <= tol and abs(turn) <= tol


def validate_plan(
    scenario: Scenario, plan: Plan, tolerances: Tolerances | None = None
) -> ValidationReport:
    """Checks every step of ``plan`` against ``scenario`` (see the module docstring).

    Returns:
        A report listing every violation with its step index (empty when the plan is valid).
    """
    return _Validator(scenario, plan, tolerances or Tolerances()).run()
