"""Static stability of the object on its environment contacts alone (paper IV-C, eqs. (1)-(2)).

The paper assumes the object statically stable without robot contacts at the initial and goal
poses; :func:`is_statically_stable` is that test (the stabilisation QP with no fingers), used by
scenario validation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hierplan.programs.force_feasibility.contacts import environment_force_contacts
from hierplan.programs.force_feasibility.diagnosis import solve
from hierplan.programs.force_feasibility.program import build_stabilization_program
from hierplan.programs.force_feasibility.solution import ForceSolution
from hierplan.programs.force_feasibility.solver import ForceFeasibilitySolver

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.geometry import Pose
    from hierplan.scenario import Scenario


def static_stability(scenario: Scenario, X_WO: Pose, state: ContactState) -> ForceSolution:
    """Stabilisation QP of the object at ``X_WO`` on its environment contacts only (no fingers).

    Uses ``scenario.object.mass``, ``scenario.gravity``, the object-frame origin as centre of
    mass and ``scenario.friction`` per obstacle.
    """
    contacts = environment_force_contacts(scenario, X_WO, state)
    X = np.asarray(X_WO, dtype=float)
    h = build_stabilization_program(contacts, scenario.object.mass, scenario.gravity, X[:2], None)
    return solve(h)


def is_statically_stable(scenario: Scenario, X_WO: Pose, state: ContactState) -> bool:
    """Whether environment contacts alone can hold the object at ``X_WO`` against gravity:
    the program of :func:`static_stability`, decided by the cached solver's fast path (no Drake
    program is built, so loading a scenario does not import pydrake)."""
    contacts = environment_force_contacts(scenario, X_WO, state)
    X = np.asarray(X_WO, dtype=float)
    solver = ForceFeasibilitySolver()
    return solver.stabilize(contacts, scenario.object.mass, scenario.gravity, X[:2], None).feasible
