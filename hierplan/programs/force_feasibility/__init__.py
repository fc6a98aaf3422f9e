"""Force-feasibility QPs of the robot-contact planner (paper IV-C, equations (1)-(3)).

A *stabilisation* program asks whether point-contact forces can hold the object still against
gravity (eqs. 1-2); a *motion* program asks whether they can push it along a desired direction
(eq. 3). Both minimise ``f^T f``: the paper takes the minimum-norm force distribution as the
prediction of the statically indeterminate forces, which also makes the answer unique.

All vectors are in the world frame W, gravity along -y. The package's files, bottom up:

* :mod:`.contacts`: :class:`ForceContact` (point contact, normal into the object, contact
  frame ``(n, t)``), :func:`finger_contact`, and the environment's contacts of a state at a
  pose with a motion's modes (:func:`environment_force_contacts`).
* :mod:`.solution`: :class:`ForceSolution`, the light decoded answer, and the tolerances
  :data:`EQUILIBRIUM_TOL` and :data:`CONE_TOL` a feasible answer meets.
* :mod:`.layout`: one built Drake program per contact pattern, updated in place, solved with
  Clarabel.
* :mod:`.program`: :func:`build_stabilization_program` (eqs. 1-2) and
  :func:`build_motion_program` (eq. 3), which return the inspectable :class:`ForceProgram`.
* :mod:`.diagnosis`: :func:`solve` and :func:`diagnose_infeasibility`.
* :mod:`.solver`: :class:`ForceFeasibilitySolver`, the fast path for the many small QPs of
  the robot-contact stage: one cached program per contact pattern, updated in place, and light
  results whose forces are decoded only when read.
* :mod:`.unloaded`: :func:`adds_no_force`, whether a finger added to a program would carry
  no force, told from the smaller program's duals (its answer is then the smaller one's).
* :mod:`.stability`: :func:`is_statically_stable`, the environment-only check.
* :mod:`.checker`: :func:`check_forces`, an independent numpy checker of a force set (no
  Drake).
"""

from hierplan.programs.force_feasibility.checker import check_forces
from hierplan.programs.force_feasibility.contacts import (
    NORMAL_UNIT_TOL,
    STORED_POINT_TOL,
    ContactKind,
    ForceContact,
    ForceMode,
    environment_force_contacts,
    finger_contact,
    stored_contact_modes,
)
from hierplan.programs.force_feasibility.diagnosis import diagnose_infeasibility, solve
from hierplan.programs.force_feasibility.program import (
    K_MIN_FRACTION,
    ForceProgram,
    build_motion_program,
    build_stabilization_program,
)
from hierplan.programs.force_feasibility.solution import (
    CONE_TOL,
    EQUILIBRIUM_TOL,
    ForceSolution,
    SolutionStatus,
)
from hierplan.programs.force_feasibility.solver import ForceFeasibilitySolver
from hierplan.programs.force_feasibility.stability import is_statically_stable, static_stability
from hierplan.programs.force_feasibility.unloaded import UNLOADED_TOL, adds_no_force

__all__ = [
    "CONE_TOL",
    "EQUILIBRIUM_TOL",
    "K_MIN_FRACTION",
    "NORMAL_UNIT_TOL",
    "STORED_POINT_TOL",
    "UNLOADED_TOL",
    "ContactKind",
    "ForceContact",
    "ForceFeasibilitySolver",
    "ForceMode",
    "ForceProgram",
    "ForceSolution",
    "SolutionStatus",
    "adds_no_force",
    "build_motion_program",
    "build_stabilization_program",
    "check_forces",
    "diagnose_infeasibility",
    "environment_force_contacts",
    "finger_contact",
    "is_statically_stable",
    "solve",
    "static_stability",
    "stored_contact_modes",
]
