"""The contacts of a scenario's object at a pose: its contact state against every obstacle, and
the point contacts the environment exerts through a state (paper IV-C, "contact between two
edges is approximated as two point contacts at the two endpoints of the edge contact").

Above :mod:`hierplan.contacts` (pure feature geometry) and :mod:`hierplan.scenario` (the
format): these functions read a scenario's object, obstacles and contact tolerance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hierplan.contacts import ContactPoint, ContactState, PrincipalContact, detect_pcs, state_key
from hierplan.geometry import Pose

if TYPE_CHECKING:
    from hierplan.scenario import Scenario


def detect_contact_state(scenario: Scenario, X_WO: Pose, tol: float | None = None) -> ContactState:
    """The contact state of the object at ``X_WO`` (all obstacles; tolerance from the scenario)."""
    tol = scenario.planner.contact_tolerance if tol is None else tol
    out: set[PrincipalContact] = set()
    poly = scenario.object.polygon
    # detect_pcs's own bounding-box reject, for every obstacle at once (the same comparisons).
    V = poly.at(X_WO)
    boxes = scenario.obstacle_bounds.boxes
    lo, hi = V.min(axis=0), V.max(axis=0)
    near = ~(
        (lo[0] > boxes[:, 2] + tol)
        | (boxes[:, 0] > hi[0] + tol)
        | (lo[1] > boxes[:, 3] + tol)
        | (boxes[:, 1] > hi[1] + tol)
    )
    for j in np.nonzero(near)[0]:
        o = scenario.obstacles[j]
        out |= detect_pcs(poly, o.name, o.polygon, X_WO, tol)
    return frozenset(out)


def environment_contact_points(
    scenario: Scenario, X_WO: Pose, state: ContactState
) -> list[ContactPoint]:
    """Point contacts the environment exerts through ``state`` at pose ``X_WO`` (paper IV-C).

    A vertex-edge PC acts at the object vertex with the obstacle edge's normal; an edge-vertex PC
    at the obstacle vertex with the object edge's inward normal; an edge-edge PC is two point
    contacts at the ends of the overlap of the two edges, with the obstacle edge's normal; a
    vertex-vertex PC is two point contacts at the shared point with the normals of the two
    obstacle edges that meet there (its friction cones together span the possible forces).
    """
    poly = scenario.object.polygon
    V = poly.at(X_WO)
    N_obj = poly.normals_at(X_WO)
    out: list[ContactPoint] = []
    for pc in state_key(state):
        obs = scenario.obstacle(pc.obstacle).polygon
        Q = obs.vertices
        if pc.kind == "vertex-edge":
            out.append(
                ContactPoint(pc.obstacle, V[pc.object.index], obs.normals[pc.fixed.index], pc)
            )
        elif pc.kind == "edge-vertex":
            out.append(ContactPoint(pc.obstacle, Q[pc.fixed.index], -N_obj[pc.object.index], pc))
        elif pc.kind == "edge-edge":
            ja, jb = obs.edge_endpoints(pc.fixed.index)
            ia, ib = poly.edge_endpoints(pc.object.index)
            a, b = Q[ja], Q[jb]
            u = (b - a) / np.hypot(*(b - a))
            L = float(np.hypot(*(b - a)))
            ts = [float((V[ia] - a) @ u), float((V[ib] - a) @ u)]
            lo, hi = max(0.0, min(ts)), min(L, max(ts))
            n_W = obs.normals[pc.fixed.index]
            for t in (lo, hi):
                out.append(ContactPoint(pc.obstacle, a + t * u, n_W, pc))
        else:  # vertex-vertex
            e1, e2 = obs.vertex_edges(pc.fixed.index)
            for e in (e1, e2):
                out.append(ContactPoint(pc.obstacle, Q[pc.fixed.index], obs.normals[e], pc))
    return out
