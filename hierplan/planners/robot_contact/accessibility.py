"""Geometric accessibility of the robot contact points at a pose (paper IV-C, "Nodes").

An RCS is a legal node only if it is geometrically accessible: in the paper, its contact points
lie on a surface of the object not in contact with any other object.

Accessibility
    A finger point is accessible at a pose when (the paper's rule) its edge is not the object
    feature of an edge principal contact (edge-edge or edge-vertex) of the pose's contact state,
    and (an extension) a disc of radius :data:`FINGER_RADIUS` tangent to the object at the point,
    outside it, penetrates no obstacle deeper than
    :data:`~hierplan.collision.PENETRATION_TOLERANCE`. The disc test rejects points next to a
    contact vertex and points under a board with a gap narrower than the finger.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE
from hierplan.contacts import ContactState
from hierplan.geometry import Pose, rotate_vectors, transform_points
from hierplan.planners.robot_contact.discretization import RobotContactPoint

if TYPE_CHECKING:
    from hierplan.scenario import Scenario

FINGER_RADIUS = 0.01
"""Radius (m) of the disc a finger occupies outside the object at its contact point."""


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
