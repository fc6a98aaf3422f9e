"""The contacts of a scenario's object at a pose: its contact state against every obstacle, the
point contacts the environment exerts through a state (paper IV-C, "contact between two edges is
approximated as two point contacts at the two endpoints of the edge contact"), how far a pose is
from touching exactly at a state's contacts, and the nearest pose that does
(:func:`project_onto_contacts`).

Above :mod:`hierplan.contacts` (pure feature geometry) and :mod:`hierplan.scenario` (the
format): these functions read a scenario's object, obstacles and contact tolerance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hierplan.contacts import ContactPoint, ContactState, PrincipalContact, detect_pcs, state_key
from hierplan.geometry import Pose, rotation

PROJECTION_RESIDUAL = 1e-14
"""Contact residual (m, per metre of coordinates) :func:`project_onto_contacts` iterates to."""

PROJECTION_ITERATIONS = 50
"""Most iterations of :func:`project_onto_contacts`."""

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


def _perp(w: np.ndarray) -> np.ndarray:
    """``w`` turned by +90 degrees: the derivative of ``R(theta) v`` by ``theta`` is
    ``perp(R(theta) v)``."""
    return np.array([-w[1], w[0]])


def contact_residuals(
    scenario: Scenario, X_WO: Pose, state: ContactState
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How far the features of each PC of ``state`` are from touching exactly at ``X_WO``.

    The residuals are the equalities of the geometric-validity program (paper IV-A): a
    vertex-edge PC has one, the signed distance of the object vertex from the obstacle edge's
    line; an edge-vertex PC one, that of the obstacle vertex from the object edge's line; an
    edge-edge PC two, those of both ends of the object edge from the obstacle edge's line; a
    vertex-vertex PC two, the ``x`` and ``y`` of the object vertex minus the obstacle vertex.
    Signed distances are positive outside (a gap), negative inside (a penetration).

    Returns:
        ``(g, J, gap)``: the residuals ``(k,)``, their derivatives by ``(x, y, theta)``
        ``(k, 3)``, and per PC (in :func:`~hierplan.contacts.state_key` order) the gap, the
        largest signed distance (the vertex distance for vertex-vertex), ``(len(state),)``.
    """
    poly = scenario.object.polygon
    X = np.asarray(X_WO, dtype=float)
    R = rotation(float(X[2]))
    Rv = poly.vertices @ R.T  # object vertices relative to the origin, world axes
    P = X[:2] + Rv
    g: list[float] = []
    J: list[list[float]] = []
    gaps: list[float] = []
    for pc in state_key(state):
        obs = scenario.obstacle(pc.obstacle).polygon
        i, j = pc.object.index, pc.fixed.index
        if pc.kind in ("vertex-edge", "edge-edge"):
            n, a = obs.normals[j], obs.vertices[j]
            ends = [i] if pc.kind == "vertex-edge" else list(poly.edge_endpoints(i))
            d = [float(n @ (P[k] - a)) for k in ends]
            g += d
            J += [[n[0], n[1], float(n @ _perp(Rv[k]))] for k in ends]
            gaps.append(max(d))
        elif pc.kind == "edge-vertex":
            n = R @ poly.normals[i]
            d_W = obs.vertices[j] - P[i]
            g.append(float(n @ d_W))
            J.append([-n[0], -n[1], float(_perp(n) @ d_W - n @ _perp(Rv[i]))])
            gaps.append(g[-1])
        else:  # vertex-vertex
            d_W = P[i] - obs.vertices[j]
            dp = _perp(Rv[i])
            g += [float(d_W[0]), float(d_W[1])]
            J += [[1.0, 0.0, float(dp[0])], [0.0, 1.0, float(dp[1])]]
            gaps.append(float(np.hypot(*d_W)))
    return np.array(g), np.array(J, dtype=float).reshape(-1, 3), np.array(gaps)


def project_onto_contacts(scenario: Scenario, X_WO: Pose, state: ContactState) -> Pose | None:
    """The pose nearest ``X_WO`` at which every PC of ``state`` touches exactly.

    Nearest in the pose metric of the geometric-validity program, ``(p - p0)^T W (p - p0)`` with
    ``W = diag(1, 1, r^2)`` (``r``: the object's radius). Each iteration solves the linearised
    contacts ``g + J dp = 0`` for the pose nearest ``X_WO`` (a least-squares multiplier, so that
    consistent redundant contacts, such as a box in a corner, are fine); a fixed point is a
    Karush-Kuhn-Tucker point of the projection, and the iteration stops once every residual of
    :func:`contact_residuals` is below :data:`PROJECTION_RESIDUAL` (scaled by the coordinates).
    Only the contacts are imposed: whether the pose found is collision-free and touches nothing
    else is the caller's question.

    Returns:
        The pose, or ``None`` if the iteration does not converge (no pose realises the
        contacts, or none near).
    """
    X0 = np.asarray(X_WO, dtype=float)
    r = scenario.object.polygon.radius
    w_inv = np.array([1.0, 1.0, 1.0 / (r * r)])
    tol = PROJECTION_RESIDUAL * max(1.0, float(np.max(np.abs(X0[:2]))))
    X = X0.copy()
    for _ in range(PROJECTION_ITERATIONS):
        g, J, _ = contact_residuals(scenario, X, state)
        if not np.all(np.isfinite(g)):
            return None
        if np.max(np.abs(g), initial=0.0) <= tol:
            return X
        # X = X0 + dX with J (X0 + dX - X) = -g and dX = -W^-1 J^T mu, nearest X0.
        A = (J * w_inv) @ J.T
        mu = np.linalg.lstsq(A, g + J @ (X0 - X), rcond=None)[0]
        X = X0 - w_inv * (J.T @ mu)
    return None
