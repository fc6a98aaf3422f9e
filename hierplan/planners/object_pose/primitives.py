"""Motion primitives of the object-pose graph, and the nodes and edges made of them (paper IV-B).

A pose path is a sequence of object-pose states ``(p, S)`` (:class:`PoseNode`) joined by pure
motion primitives (:class:`Primitive`): a translation, a rotation about a point ``pivot_W`` (an
environment contact), or, in the free state, a prehensile move. An edge of the object-pose graph
(OPG) carries a :class:`Connection`: one or more primitives through waypoints, with the contact
state at each waypoint. An :data:`Item` is a primitive with the states it must start and end in;
an :data:`Option` is the list of items of one candidate connection.

The search's pose metric is :func:`motion_cost`: per primitive, the arc length travelled by the
centre of mass plus ``r |dtheta|`` (``r`` the object radius) plus :data:`MOTION_COST_M`.
:func:`motion_key` and :func:`primitive_key` identify a motion and the graph primitive it came
from in any OPG; :func:`motion_to_dict` writes a motion with its contact modes as plain data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hierplan.contacts import FREE, ContactState, state_to_list
from hierplan.geometry import Pose, transform_points, wrap_angle
from hierplan.motion import Motion

MOTION_COST_M = 0.01
"""Cost (m) added per motion primitive, so that paths with fewer primitives are preferred."""


@dataclass(frozen=True, eq=False)
class PoseNode:
    """An object-pose state ``(p, S)`` of a pose path.

    Attributes:
        pose: ``X_WO = [x, y, theta]``; along a path ``theta`` is continuous (not wrapped).
        state: the contact state the object is in at ``pose``.
        layer: index of ``state`` in the contact-state path.
        kind: ``start``, ``goal``, ``sample``, ``transition`` (made by a perturbation),
            ``extension`` (a free-state node pushed along a broken contact) or ``waypoint``
            (between the two primitives of one connection).
    """

    pose: Pose
    state: ContactState
    layer: int = 0
    kind: str = "sample"

    def to_dict(self) -> dict[str, Any]:
        return {
            "pose": [float(v) for v in self.pose],
            "state": state_to_list(self.state),
            "layer": self.layer,
            "kind": self.kind,
        }


@dataclass(frozen=True, eq=False)
class Primitive:
    """One pure motion: a translation, a rotation about ``pivot_W``, or a prehensile move."""

    type: str
    X0: Pose
    X1: Pose
    pivot_W: np.ndarray | None = None

    @property
    def dtheta(self) -> float:
        return float(self.X1[2] - self.X0[2])

    def reversed(self) -> Primitive:
        return Primitive(self.type, self.X1, self.X0, self.pivot_W)

    def poses(self, s: np.ndarray) -> np.ndarray:
        """``(K, 3)`` poses at fractions ``s`` of the motion."""
        s = np.asarray(s, dtype=float)
        if self.type == "rotation":
            a = s * self.dtheta
            c, sn = np.cos(a), np.sin(a)
            r = np.asarray(self.X0[:2]) - self.pivot_W
            x = c * r[0] - sn * r[1] + self.pivot_W[0]
            y = sn * r[0] + c * r[1] + self.pivot_W[1]
            return np.stack([x, y, self.X0[2] + a], axis=1)
        return (1.0 - s)[:, None] * np.asarray(self.X0)[None] + s[:, None] * np.asarray(self.X1)[
            None
        ]

    def vertex_travel(self, vertices_O: np.ndarray) -> float:
        """An upper bound on how far any object vertex moves."""
        if self.type == "rotation":
            V = transform_points(self.X0, vertices_O)
            return abs(self.dtheta) * float(np.max(np.hypot(*(V - self.pivot_W).T)))
        d = np.asarray(self.X1, float) - np.asarray(self.X0, float)
        R = float(np.max(np.hypot(vertices_O[:, 0], vertices_O[:, 1])))
        return float(np.hypot(d[0], d[1])) + R * abs(float(d[2]))


def motion_cost(prim: Primitive, radius: float) -> float:
    """The pose metric of one primitive: centre-of-mass path length + ``radius |dtheta|`` + a
    constant :data:`MOTION_COST_M`.

    >>> p = Primitive("translation", np.zeros(3), np.array([0.3, 0.4, 0.0]))
    >>> round(motion_cost(p, 0.1), 6)
    0.51
    """
    dth = abs(prim.dtheta)
    if prim.type == "rotation":
        arm = float(np.hypot(*(np.asarray(prim.X0[:2]) - prim.pivot_W)))
        path = arm * dth
    else:
        path = float(np.hypot(*(np.asarray(prim.X1[:2]) - np.asarray(prim.X0[:2]))))
    return path + radius * dth + MOTION_COST_M


def prehensile_moves(
    starts: Sequence[Pose], ends: Sequence[Pose], radius: float
) -> tuple[list[Primitive], list[float]]:
    """The prehensile primitive from each ``starts[i]`` to ``ends[i]`` (the shorter way round
    in angle) and its :func:`motion_cost`, all at once: the same primitives and floats as one
    by one (each ``Primitive.X0`` is ``starts[i]`` itself).

    >>> prims, costs = prehensile_moves([np.zeros(3)], [np.array([0.3, 0.4, 0.0])], 0.1)
    >>> prims[0].type, round(costs[0], 6)
    ('prehensile', 0.51)
    """
    if not len(starts):
        return [], []
    P = np.array(starts, dtype=float).reshape(-1, 3)
    Q = np.array(ends, dtype=float).reshape(-1, 3)
    X1 = np.column_stack([Q[:, 0], Q[:, 1], P[:, 2] + wrap_angle(Q[:, 2] - P[:, 2])])
    d = X1[:, :2] - P[:, :2]
    cost = np.hypot(d[:, 0], d[:, 1]) + radius * np.abs(X1[:, 2] - P[:, 2]) + MOTION_COST_M
    prims = [Primitive("prehensile", X0, Y) for X0, Y in zip(starts, X1, strict=True)]
    return prims, cost.tolist()


@dataclass(eq=False)
class Connection:
    """A checked motion between two graph nodes: one or more primitives through waypoints.

    ``states[k]`` is the contact state at ``waypoints[k]``; ``primitives[k]`` goes from waypoint
    ``k`` to ``k + 1``.
    """

    primitives: list[Primitive]
    states: list[ContactState]
    kind: str
    cost: float

    @property
    def waypoints(self) -> list[Pose]:
        return [p.X0 for p in self.primitives] + [self.primitives[-1].X1]

    def reversed(self) -> Connection:
        return Connection(
            [p.reversed() for p in reversed(self.primitives)],
            list(reversed(self.states)),
            self.kind,
            self.cost,
        )


Item = tuple[Primitive, ContactState, ContactState]
"""A primitive with the state it must start in and the state it must end in."""

Option = list[Item]
"""Primitives that together make one connection, each with its start and end states."""


def _pose_key(X: Pose) -> tuple[float, float, float]:
    return (round(float(X[0]), 9), round(float(X[1]), 9), round(float(wrap_angle(X[2])), 9))


def motion_key(m: Motion) -> tuple:
    """A motion's type and end poses (angles wrapped, rounded to 1e-9): equal for a motion of a
    pose path and the graph primitive it came from (:func:`primitive_key`), in any OPG. A part
    of a primitive split in the pose path carries the primitive's key (``extra["key"]``)."""
    key = m.extra.get("key")
    return key if key is not None else (m.type, _pose_key(m.X_start), _pose_key(m.X_end))


def primitive_key(p: Primitive) -> tuple:
    """The :func:`motion_key` of the motion made from primitive ``p``."""
    return (p.type, _pose_key(p.X0), _pose_key(p.X1))


def motion_to_dict(m: Motion) -> dict[str, Any]:
    """A motion with its contact modes, as plain data."""
    out = m.to_dict()
    out["X_start"] = [float(v) for v in m.X_start]
    out["X_end"] = [float(v) for v in m.X_end]
    cps = m.extra.get("contact_points", [])
    modes = m.extra.get("modes", [])
    out["contacts"] = [
        {
            "obstacle": cp.obstacle,
            "p_W": [float(v) for v in cp.p_W],
            "n_W": [float(v) for v in cp.n_W],
            "pc": cp.pc.to_dict(),
            "mode": mode,
        }
        for cp, mode in zip(cps, modes, strict=True)
    ]
    out["state_start"] = state_to_list(m.extra.get("state_start", FREE))
    out["state_end"] = state_to_list(m.extra.get("state_end", FREE))
    return out
