"""The discretised object surface and the robot contact states over it (paper IV-C, "Nodes").

The paper's robot contact state is ``(p, S, C)`` with ``C`` one contact per finger, each
*none* or a point on the object's surface given by its displacement along the boundary; the
surface is discretised by ``n_c`` ("Algorithm").

Robot contact points
    The boundary is cut into ``surface_discretization`` points equally spaced by arc length,
    starting half a step from ``v0`` and going counter-clockwise: point ``k`` sits at arc length
    ``(k + 1/2) P / N`` (``P`` the perimeter). A point therefore lies on a vertex only when an
    edge length is an odd multiple of ``P / (2N)`` apart from another, which the paper scenarios
    avoid; a point that does land on a vertex belongs to the edge that starts there.

Robot contact states (RCS)
    ``(j, C)`` with ``j`` the pose index and ``C = (c_1 .. c_n)``, ``c_i`` a point index or
    ``None`` (no contact), ``n = scenario.robot.fingers``. Two fingers never share a point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hierplan.geometry import ConvexPolygon

Fingers = tuple[int | None, ...]
"""Finger contacts of an RCS: a point index or ``None`` per finger."""

FingerSet = tuple[int, ...]
"""An unordered finger set as a sorted tuple of point indices."""

Node = tuple[int, Fingers]
"""An RCG node: ``(pose index, finger contacts)``."""


@dataclass(frozen=True)
class RobotContactPoint:
    """A candidate finger contact on the object boundary (object frame).

    Attributes:
        index: position in the discretisation (counter-clockwise from ``v0``).
        edge: the edge it lies on.
        s: metres along that edge from its first vertex.
        p_O: the point, object frame.
        n_O: the edge's unit outward normal, object frame.
    """

    index: int
    edge: int
    s: float
    p_O: np.ndarray
    n_O: np.ndarray

    @property
    def edge_name(self) -> str:
        return f"e{self.edge}"


def robot_contact_points(polygon: ConvexPolygon, count: int) -> tuple[RobotContactPoint, ...]:
    """The ``count`` boundary points at arc lengths ``(k + 1/2) P / count``, ``k = 0..count-1``.

    >>> from hierplan.geometry import ConvexPolygon
    >>> sq = ConvexPolygon(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    >>> [(c.edge, round(c.s, 3)) for c in robot_contact_points(sq, 4)]
    [(0, 0.5), (1, 0.5), (2, 0.5), (3, 0.5)]

    Raises:
        ValueError: if ``count < 1``.
    """
    if int(count) != count or count < 1:
        raise ValueError(f"the surface discretisation must be a positive integer, got {count!r}")
    step = polygon.perimeter / count
    out = []
    for k in range(int(count)):
        edge, s = polygon.point_on_boundary((k + 0.5) * step)
        p = polygon.edge_point(edge, s)
        p.setflags(write=False)
        n = polygon.normals[edge].copy()
        n.setflags(write=False)
        out.append(RobotContactPoint(k, edge, float(s), p, n))
    return tuple(out)
