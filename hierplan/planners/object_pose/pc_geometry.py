"""Geometry of principal contacts (PCs): the motions that keep them and their gaps (paper IV-B).

The contact-preserving motions after Ji and Xiao that the object-pose graph's connections and
transitions are made of: a rotation about the point a PC keeps (:func:`pc_centre`: the object
vertex of a vertex-edge PC, the obstacle vertex of an edge-vertex or vertex-vertex one) and a
translation along the direction it keeps (:func:`pc_slide`: the obstacle edge of a vertex-edge or
edge-edge PC, the object edge over the obstacle vertex of an edge-vertex one); for a state,
those that keep every one of its PCs (:func:`state_centre`, :func:`state_slide`). Two
vertex-edge/edge-vertex PCs leave one degree of freedom, a family of poses ``t(theta)`` solved
in closed form (:func:`family_pose`); :func:`state_freedom` counts the freedom a state leaves.
:func:`pc_gaps` gives a PC's signed gap, from which transitions solve where a contact closes.
"""

from __future__ import annotations

import numpy as np

from hierplan.contacts import ContactState, PrincipalContact, state_key
from hierplan.geometry import Pose, rotate_vectors
from hierplan.scenario import Scenario

EPS = 1e-9
"""Distance (m) below which two rotation centres are one point, and cross product below which
two slide directions are parallel; also the touching tolerance of the exact swept test."""


def pc_obstacle(scenario: Scenario, pc: PrincipalContact):  # noqa: ANN202 - ConvexPolygon
    return scenario.obstacle(pc.obstacle).polygon


def pc_centre(scenario: Scenario, pc: PrincipalContact, X: Pose) -> np.ndarray | None:
    """The world point a rotation keeps ``pc`` about (``None`` for an edge-edge PC).

    Vertex-edge: the object vertex; edge-vertex and vertex-vertex: the obstacle vertex.
    """
    if pc.kind == "vertex-edge":
        return scenario.object.polygon.at(X)[pc.object.index]
    if pc.kind in ("edge-vertex", "vertex-vertex"):
        return np.array(pc_obstacle(scenario, pc).vertices[pc.fixed.index], dtype=float)
    return None


def pc_slide(scenario: Scenario, pc: PrincipalContact, theta: float) -> np.ndarray | None:
    """The unit direction a translation keeps ``pc`` along (``None`` for vertex-vertex).

    Vertex-edge and edge-edge: the obstacle edge; edge-vertex: the object edge at ``theta``.
    """
    if pc.kind in ("vertex-edge", "edge-edge"):
        obs = pc_obstacle(scenario, pc)
        return obs.edge_vectors[pc.fixed.index] / obs.edge_lengths[pc.fixed.index]
    if pc.kind == "edge-vertex":
        poly = scenario.object.polygon
        return rotate_vectors(theta, poly.edge_vectors[pc.object.index]) / float(
            poly.edge_lengths[pc.object.index]
        )
    return None


def pc_gaps(scenario: Scenario, pc: PrincipalContact, X: np.ndarray) -> np.ndarray:
    """Signed gaps of ``pc`` at poses ``X`` (``(K, 3)``): positive apart, zero touching.

    Vertex-edge: ``n_j . (p_i - a_j)``; edge-vertex: ``n_i(theta) . (q_j - p_i)``; edge-edge: the
    gap of the edge's first vertex to the obstacle edge's line; vertex-vertex: the distance.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    poly = scenario.object.polygon
    obs = pc_obstacle(scenario, pc)
    i, j = pc.object.index, pc.fixed.index
    c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
    v = poly.vertices[i]
    p = np.stack([c * v[0] - s * v[1] + X[:, 0], s * v[0] + c * v[1] + X[:, 1]], axis=1)
    if pc.kind in ("vertex-edge", "edge-edge"):
        return (p - obs.vertices[j]) @ obs.normals[j]
    if pc.kind == "edge-vertex":
        n = poly.normals[i]
        N = np.stack([c * n[0] - s * n[1], s * n[0] + c * n[1]], axis=1)
        return np.sum(N * (obs.vertices[j] - p), axis=1)
    return np.hypot(*(p - obs.vertices[j]).T)


def state_centre(scenario: Scenario, state: ContactState, X: Pose) -> np.ndarray | None:
    """A rotation centre that keeps every PC of ``state`` (``None`` if there is none)."""
    if not state:
        return None
    cs = [pc_centre(scenario, pc, X) for pc in state_key(state)]
    if any(c is None for c in cs):
        return None
    if all(float(np.hypot(*(c - cs[0]))) <= EPS for c in cs):
        return cs[0]
    return None


def state_slide(scenario: Scenario, state: ContactState, theta: float) -> np.ndarray | None:
    """A translation direction that keeps every PC of ``state`` (``None`` if there is none)."""
    if not state:
        return None
    ds = [pc_slide(scenario, pc, theta) for pc in state_key(state)]
    if any(d is None for d in ds):
        return None
    if all(abs(float(ds[0][0] * d[1] - ds[0][1] * d[0])) <= EPS for d in ds):
        return ds[0]
    return None


def family_pose(scenario: Scenario, state: ContactState, theta: float) -> Pose | None:
    """The pose at angle ``theta`` of a two-PC state whose PCs are vertex-edge or edge-vertex.

    Each such PC is one equation linear in the position ``t`` for fixed ``theta``:
    vertex-edge ``n_j . t = n_j . (a_j - R v_i)``, edge-vertex
    ``n_i(theta) . t = n_i(theta) . (q_j - R p_i)``; two of them fix ``t``. ``None`` when the
    state is not of that kind or the two equations are parallel at ``theta``.
    """
    pcs = state_key(state)
    if len(pcs) != 2 or any(pc.kind not in ("vertex-edge", "edge-vertex") for pc in pcs):
        return None
    poly = scenario.object.polygon
    A = np.zeros((2, 2))
    b = np.zeros(2)
    for k, pc in enumerate(pcs):
        obs = pc_obstacle(scenario, pc)
        i, j = pc.object.index, pc.fixed.index
        Rv = rotate_vectors(theta, poly.vertices[i])
        if pc.kind == "vertex-edge":
            n = obs.normals[j]
            A[k], b[k] = n, float(n @ (obs.vertices[j] - Rv))
        else:
            n = rotate_vectors(theta, poly.normals[i])
            A[k], b[k] = n, float(n @ (obs.vertices[j] - Rv))
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    if abs(det) < 1e-6:
        return None
    t = np.linalg.solve(A, b)
    return np.array([t[0], t[1], theta])


def state_freedom(state: ContactState) -> int:
    """Degrees of freedom a state leaves the planar object, counting one constraint per
    vertex-edge or edge-vertex PC and two per edge-edge or vertex-vertex PC.

    >>> from hierplan.geometry import Feature
    >>> state_freedom(frozenset([PrincipalContact("t", Feature("e", 0), Feature("e", 2))]))
    1
    """
    used = sum(2 if pc.kind in ("edge-edge", "vertex-vertex") else 1 for pc in state)
    return 3 - used
