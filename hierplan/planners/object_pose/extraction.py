"""The motions of a pose path, with the contact mode of every environment contact (paper IV-B).

A path of the object-pose graph becomes one :class:`~hierplan.motion.Motion` per primitive
(:func:`extract_path`); ``motion.extra`` holds ``contact_points`` (the environment contact
points at its start), ``modes`` (per point: ``sticking``, ``sliding``, ``breaking``, or
``making`` for a point that is within the contact tolerance but apart and approaching, which
carries no force during the motion; :func:`contact_modes`), and the start and end states.

A rotation within one contact state through more than :data:`MAX_ROTATION_STEP_RAD` becomes
several equal rotations with waypoints between them: the robot-contact stage can change its
grip there (a triangle rolled over its corner passes its balance point, where the finger that
pushed it over must become the one that lowers it). Every part keeps the checked primitive's
states, since it is part of it.
"""

from __future__ import annotations

import math
from typing import Any

import networkx as nx
import numpy as np

from hierplan.contact_detection import environment_contact_points
from hierplan.contacts import ContactPoint, ContactState
from hierplan.motion import MODE_SPEED_TOL, Motion, rotation_about, translation
from hierplan.planners.object_pose.pc_geometry import pc_gaps
from hierplan.planners.object_pose.primitives import Connection, PoseNode, primitive_key
from hierplan.scenario import Scenario

MAX_ROTATION_STEP_RAD = math.radians(60.0)
"""Longest rotation within one contact state made as one motion of the pose path."""


def contact_modes(
    scenario: Scenario, motion: Motion, state: ContactState
) -> tuple[list[ContactPoint], list[str]]:
    """Per environment contact point at the start of ``motion``: its mode.

    :meth:`Motion.contact_mode` decides, except for a point it finds moving into its obstacle:
    a point of a vertex-vertex PC that moves along the other obstacle edge at that corner leaves
    this edge's face (``breaking``); a point within the tolerance but apart (a one-DOF family
    step) is ``making``: it closes, carrying no force until it touches.
    """
    cps = environment_contact_points(scenario, motion.X_start, state)
    modes = []
    for k, cp in enumerate(cps):
        mode = motion.contact_mode(cp)
        if mode is None and cp.pc.kind == "vertex-vertex":
            v = motion.point_velocity(cp.p_W)
            scale = max(1.0, float(np.hypot(*(cp.p_W - np.asarray(motion.X_start[:2])))))
            others = [o for j, o in enumerate(cps) if j != k and o.pc == cp.pc]
            if others and all(float(v @ o.n_W) >= -MODE_SPEED_TOL * scale for o in others):
                mode = "breaking"
        if mode is None:
            gap = float(pc_gaps(scenario, cp.pc, motion.X_start)[0])
            mode = "making" if gap > 1e-9 else "penetrating"
        modes.append(mode)
    return cps, modes


def extract_path(
    scenario: Scenario, G: nx.DiGraph, nodes: list[Any]
) -> tuple[list[PoseNode], list[Motion]]:
    """The pose path and the motions along the graph path ``nodes`` of ``G``: a
    :class:`PoseNode` per pose (waypoints between the primitives of an edge included) and a
    motion per primitive, with its contact modes; ``theta`` continues from the first node's."""
    first: PoseNode = G.nodes[nodes[0]]["node"]
    X = np.asarray(first.pose, dtype=float)
    path = [first]
    motions: list[Motion] = []
    for u, v in zip(nodes[:-1], nodes[1:], strict=True):
        conn: Connection = G.edges[u, v]["connection"]
        shift = float(X[2] - conn.primitives[0].X0[2])
        layer_u, layer_v = G.nodes[u]["node"].layer, G.nodes[v]["node"].layer
        for k, prim in enumerate(conn.primitives):
            s0, s1 = conn.states[k], conn.states[k + 1]
            if prim.type == "rotation":
                parts = 1
                if s0 == s1:
                    parts = max(1, math.ceil(abs(prim.dtheta) / MAX_ROTATION_STEP_RAD - 1e-9))
                for _ in range(parts - 1):
                    m = rotation_about(X, prim.pivot_W, prim.dtheta / parts)
                    cps, modes = contact_modes(scenario, m, s0)
                    m.extra.update(contact_points=cps, modes=modes, state_start=s0, state_end=s0)
                    m.extra["key"] = primitive_key(prim)
                    motions.append(m)
                    X = m.X_end
                    layer = layer_u if s0 == G.nodes[u]["node"].state else layer_v
                    path.append(PoseNode(X, s0, layer, "waypoint"))
                m = rotation_about(X, prim.pivot_W, prim.dtheta / parts)
                if parts > 1:
                    m.extra["key"] = primitive_key(prim)
            elif prim.type == "translation":
                m = translation(X, np.array([prim.X1[0], prim.X1[1], X[2]]))
            else:
                m = Motion("prehensile", X, np.array([prim.X1[0], prim.X1[1], prim.X1[2] + shift]))
            cps, modes = contact_modes(scenario, m, s0)
            m.extra.update(contact_points=cps, modes=modes, state_start=s0, state_end=s1)
            motions.append(m)
            X = m.X_end
            last = k == len(conn.primitives) - 1
            if last:
                nd: PoseNode = G.nodes[v]["node"]
                path.append(PoseNode(X, nd.state, nd.layer, nd.kind))
            else:
                layer = layer_u if s1 == G.nodes[u]["node"].state else layer_v
                path.append(PoseNode(X, s1, layer, "waypoint"))
    return path, motions
