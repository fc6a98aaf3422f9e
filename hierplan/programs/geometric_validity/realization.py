"""What it means for a pose to realise a contact state (paper IV-A), and the margin ``m``.

A contact state ``S`` is geometrically valid iff some collision-free pose of the object realises
exactly its principal contacts within the contact tolerance. Whatever a sampler or a solver
returns is checked again with the collision core and contact detection (:func:`realizes`) before
it counts.

The samplers and the program keep every vertex that is not part of a PC a margin ``m`` (see
:func:`margin`, :data:`MARGIN_FACTOR`) off the PC's line, so that a pose they find realises
exactly the PCs of ``S`` and no others.
"""

from __future__ import annotations

import math

import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import ContactState
from hierplan.geometry import Pose
from hierplan.scenario import Scenario

MARGIN_FACTOR = 2.0
"""The margin ``m`` is this many contact tolerances."""


def margin(scenario: Scenario) -> float:
    """The margin ``m``: :data:`MARGIN_FACTOR` times the scenario's contact tolerance."""
    return MARGIN_FACTOR * scenario.planner.contact_tolerance


def realizes(
    scenario: Scenario,
    world: CollisionWorld,
    state: ContactState,
    X_WO: Pose,
    penetration_tol: float = PENETRATION_TOLERANCE,
) -> bool:
    """Independent check: at ``X_WO`` nothing is penetrated and exactly ``state`` touches."""
    if not np.all(np.isfinite(X_WO)):
        return False
    if world.penetration_depth(X_WO) > penetration_tol:
        return False
    return detect_contact_state(scenario, X_WO) == state


def vector_angle(v: np.ndarray) -> float:
    """The angle of the 2-vector ``v`` from the x axis (``atan2``)."""
    return math.atan2(float(v[1]), float(v[0]))
