"""Independent validation of a plan file (``hierplan check SCENARIO plan.json``).

This package re-verifies a plan with its own small numpy/scipy functions: it imports none of the
planner's geometry, collision, contact, program or planner modules (only the scenario loader,
to read the scenario, and :mod:`hierplan.plan_file`, which is plain data). It checks, per step
(``docs/usage.md`` lists the same rules), the step sequence, transits and transfers with their
motions, forces (static equilibrium, paper eq. 3), friction cones, force bounds, non-penetration,
contacts and accessibility, and that the node after each transfer is stabilisable. A plan with
status other than ``success`` has nothing to verify and is reported as invalid.

- :mod:`hierplan.validate_plan.report`: :class:`Tolerances`, :class:`Violation` and
  :class:`ValidationReport`.
- :mod:`hierplan.validate_plan.geometry`: its own polygon geometry and
  :func:`penetration_depths` (separating-axis depth).
- :mod:`hierplan.validate_plan.base`: the validator's state and the contact geometry at a pose
  (environment contacts and their normals, finger points, point velocities).
- :mod:`hierplan.validate_plan.contacts`: contact states, environment and finger contacts,
  accessibility, non-penetration at step poses.
- :mod:`hierplan.validate_plan.forces`: equilibrium (eqs. 1 and 3), friction cones, force bounds,
  prehensile force closure, stabilisability after transfers.
- :mod:`hierplan.validate_plan.sequence`: transits, transfers and their motions.
- :mod:`hierplan.validate_plan.validate`: :func:`validate_plan`, the walk over the plan (start,
  goal, finger counts).
"""

from hierplan.validate_plan.geometry import penetration_depths
from hierplan.validate_plan.report import (
    SmallestMargin,
    Tolerances,
    ValidationReport,
    Violation,
)
from hierplan.validate_plan.validate import validate_plan

__all__ = [
    "SmallestMargin",
    "Tolerances",
    "ValidationReport",
    "Violation",
    "penetration_depths",
    "validate_plan",
]
