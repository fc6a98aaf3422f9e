"""Sampling poses that realise one principal contact, or none (paper IV-A).

Single-PC states are shown valid by sampling poses that satisfy the PC (:func:`sample_pc_pose`)
and keeping one that :func:`~hierplan.programs.geometric_validity.realization.realizes` confirms
(:func:`sample_single_pc_state`); the empty state by sampling free poses
(:func:`sample_free_pose`). One such pose per PC also gives the paper's starting point ``p0`` of
the multi-PC program.
"""

from __future__ import annotations

import math

import numpy as np

from hierplan.collision import CollisionWorld
from hierplan.contacts import FREE, PrincipalContact
from hierplan.geometry import Pose, rotate_vectors, wrap_angle
from hierplan.programs.geometric_validity.realization import margin, realizes, vector_angle
from hierplan.scenario import Scenario


def _window(centres: list[float], slack: float) -> tuple[float, float]:
    """The angles within ``pi/2 - slack`` of every angle in ``centres`` (an interval, maybe empty).

    >>> lo, hi = _window([0.0, math.pi / 2], 0.0)
    >>> round(lo, 6), round(hi, 6)
    (0.0, 1.570796)
    """
    c0 = centres[0]
    cs = [c0 + float(wrap_angle(c - c0)) for c in centres]
    return max(cs) - math.pi / 2 + slack, min(cs) + math.pi / 2 - slack


def sample_pc_pose(
    scenario: Scenario, pc: PrincipalContact, rng: np.random.Generator
) -> Pose | None:
    """A random pose that satisfies the single PC ``pc`` locally (not yet collision-checked).

    * vertex-edge ``(v_i, e_j)``: ``v_i`` at a uniform point of ``e_j`` away from its ends, with
      ``theta`` uniform over the angles that keep both edges at ``v_i`` outside ``e_j``'s line;
    * edge-vertex ``(e_i, v_j)``: ``v_j`` at a uniform point of ``e_i``, ``theta`` uniform over
      the angles that keep the obstacle's edges at ``v_j`` outside ``e_i``'s line;
    * edge-edge: ``theta`` puts ``e_i`` against ``e_j``; the overlap is uniform;
    * vertex-vertex: the vertices coincide; ``theta`` uniform (the caller rejects overlaps).

    Returns ``None`` when the PC admits no pose (e.g. an edge shorter than twice the margin).
    """
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    m = margin(scenario)
    if pc.kind == "vertex-edge":
        i, j = pc.object.index, pc.fixed.index
        a = obs.vertices[j]
        L = float(obs.edge_lengths[j])
        if L <= 2 * m:
            return None
        u = obs.edge_vectors[j] / L
        n = obs.normals[j]
        prev, nxt = poly.vertices[(i - 1) % poly.n], poly.vertices[(i + 1) % poly.n]
        v = poly.vertices[i]
        dirs = [nxt - v, prev - v]
        slack = max(math.asin(min(1.0, m / float(np.hypot(*d)))) for d in dirs)
        # R(theta) d . n > 0 for both edge directions d at v_i.
        lo, hi = _window([vector_angle(n) - vector_angle(d) for d in dirs], slack)
        if hi <= lo:
            return None
        theta = rng.uniform(lo, hi)
        p = a + rng.uniform(m, L - m) * u
        xy = p - rotate_vectors(theta, v)
        return np.array([xy[0], xy[1], float(wrap_angle(theta))])
    if pc.kind == "edge-vertex":
        i, j = pc.object.index, pc.fixed.index
        Li = float(poly.edge_lengths[i])
        if Li <= 2 * m:
            return None
        q = obs.vertices[j]
        qd = [obs.vertices[(j + 1) % obs.n] - q, obs.vertices[(j - 1) % obs.n] - q]
        # Obstacle edge directions d at v_j must satisfy R(theta) n_iO . d > 0.
        psi = vector_angle(poly.normals[i])
        slack = max(math.asin(min(1.0, m / float(np.hypot(*d)))) for d in qd)
        lo, hi = _window([vector_angle(d) - psi for d in qd], slack)
        if hi <= lo:
            return None
        theta = rng.uniform(lo, hi)
        s = rng.uniform(m, Li - m)
        p_O = poly.vertices[i] + s * poly.edge_vectors[i] / Li
        xy = q - rotate_vectors(theta, p_O)
        return np.array([xy[0], xy[1], float(wrap_angle(theta))])
    if pc.kind == "edge-edge":
        i, j = pc.object.index, pc.fixed.index
        Li, Lj = float(poly.edge_lengths[i]), float(obs.edge_lengths[j])
        if Li <= m or Lj <= 2 * m:
            return None
        theta = vector_angle(-obs.normals[j]) - vector_angle(poly.normals[i])
        u = obs.edge_vectors[j] / Lj
        t_far = rng.uniform(m, Lj + Li - m)  # parameter of the object's v_i along e_j
        p = obs.vertices[j] + t_far * u
        xy = p - rotate_vectors(theta, poly.vertices[i])
        return np.array([xy[0], xy[1], float(wrap_angle(theta))])
    # vertex-vertex
    i, j = pc.object.index, pc.fixed.index
    theta = rng.uniform(-math.pi, math.pi)
    xy = obs.vertices[j] - rotate_vectors(theta, poly.vertices[i])
    return np.array([xy[0], xy[1], theta])


def sample_free_pose(
    scenario: Scenario, world: CollisionWorld, rng: np.random.Generator, attempts: int = 200
) -> Pose | None:
    """A random collision-free pose touching nothing, in the obstacles' bounding box."""
    V = np.vstack([o.polygon.vertices for o in scenario.obstacles])
    r = scenario.object.polygon.radius
    lo, hi = V.min(axis=0) - r, V.max(axis=0) + r
    for _ in range(attempts):
        X = np.array([*rng.uniform(lo, hi), rng.uniform(-math.pi, math.pi)])
        if realizes(scenario, world, FREE, X):
            return X
    return None


def sample_single_pc_state(
    scenario: Scenario,
    world: CollisionWorld,
    pc: PrincipalContact,
    rng: np.random.Generator,
    attempts: int = 60,
) -> Pose | None:
    """A pose realising exactly ``{pc}``, by rejection sampling of :func:`sample_pc_pose`."""
    state = frozenset([pc])
    for _ in range(attempts):
        X = sample_pc_pose(scenario, pc, rng)
        if X is None:
            return None
        if realizes(scenario, world, state, X):
            return X
    return None
