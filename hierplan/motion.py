"""Motion primitives between object poses (paper IV-B, IV-C).

Every edge of an object-pose path is one :class:`Motion`: a pure translation, a pure rotation
about an environment contact point, or (in the free state only) a prehensile move that the
fingers carry out while grasping. A motion carries the paper's motion direction
``[dx, dy, dtheta]`` (eq. 3) and, for each environment point contact present at its start, the
contact's mode during the motion: sticking, sliding or breaking.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hierplan.contacts import ContactPoint
from hierplan.geometry import Pose, wrap_angle

MotionType = Literal["translation", "rotation", "prehensile"]
ContactMode = Literal["sticking", "sliding", "breaking"]

MODE_SPEED_TOL = 1e-6
"""Relative speed (per unit motion) below which a contact point counts as not moving."""


@dataclass(frozen=True)
class Motion:
    """One motion primitive from ``X_start`` to ``X_end``.

    Attributes:
        type: ``translation``, ``rotation`` (about ``pivot_W``) or ``prehensile``.
        X_start: pose at the start.
        X_end: pose at the end.
        pivot_W: world centre of rotation (rotation only).
    """

    type: MotionType
    X_start: Pose
    X_end: Pose
    pivot_W: np.ndarray | None = None
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def dtheta(self) -> float:
        return float(self.X_end[2] - self.X_start[2])

    @property
    def direction(self) -> np.ndarray:
        """``[dx, dy, dtheta]`` of paper eq. (3).

        A translation gives the unit vector of the centre-of-mass offset and ``dtheta = 0``; a
        rotation gives the centre-of-mass velocity for a unit angular rate of the motion's sign,
        ``omega x (p_WO - pivot)``, and ``dtheta = sign(omega)``. A prehensile move gives the
        normalised ``(dx, dy, dtheta)`` offset. (Computed once; each read gets its own copy.)
        """
        d = self.__dict__.get("_direction")
        if d is None:
            d = self._direction()
            self.__dict__["_direction"] = d
        return d.copy()

    def _direction(self) -> np.ndarray:
        d = np.asarray(self.X_end, dtype=float) - np.asarray(self.X_start, dtype=float)
        if self.type == "translation":
            n = float(np.hypot(d[0], d[1]))
            return np.array([d[0] / n, d[1] / n, 0.0]) if n > 0 else np.zeros(3)
        if self.type == "rotation":
            w = float(np.sign(d[2]))
            r = np.asarray(self.X_start[:2], dtype=float) - self.pivot_W
            return np.array([-w * r[1], w * r[0], w])
        n = float(np.linalg.norm(d))
        return d / n if n > 0 else np.zeros(3)

    def point_velocity(self, p_W: np.ndarray) -> np.ndarray:
        """Velocity of the object point at ``p_W`` (start pose) per unit of motion parameter.

        For a rotation the unit is one radian of ``|dtheta|``; for a translation one metre.
        """
        if self.type == "rotation":
            w = float(np.sign(self.dtheta))
            r = np.asarray(p_W, dtype=float) - self.pivot_W
            return np.array([-w * r[1], w * r[0]])
        if self.type == "translation":
            return self.direction[:2].copy()
        d = np.asarray(self.X_end, dtype=float) - np.asarray(self.X_start, dtype=float)
        r = np.asarray(p_W, dtype=float) - np.asarray(self.X_start[:2], dtype=float)
        return d[:2] + d[2] * np.array([-r[1], r[0]])

    def pose_at(self, s: float) -> Pose:
        """The pose a fraction ``s`` in ``[0, 1]`` of the way along the motion."""
        if self.type == "rotation":
            from hierplan.geometry import rotate_pose_about

            return rotate_pose_about(self.X_start, self.pivot_W, s * self.dtheta)
        return (1.0 - s) * np.asarray(self.X_start, dtype=float) + s * np.asarray(
            self.X_end, dtype=float
        )

    def contact_mode(self, cp: ContactPoint, tol: float = MODE_SPEED_TOL) -> ContactMode | None:
        """Mode of an environment point contact during this motion, ``None`` if it would penetrate.

        The point's velocity ``v`` against the contact normal ``n`` (obstacle into object):
        ``v . n > tol``: breaking; ``|v| <= tol``: sticking; ``|v . n| <= tol``: sliding.
        """
        v = self.point_velocity(cp.p_W)
        scale = max(1.0, float(np.hypot(*(cp.p_W - np.asarray(self.X_start[:2])))))
        vn = float(v @ cp.n_W)
        if vn > tol * scale:
            return "breaking"
        if float(np.hypot(*v)) <= tol * scale:
            return "sticking"
        if abs(vn) <= tol * scale:
            return "sliding"
        return None

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "direction": [float(v) for v in self.direction],
            "pivot": None if self.pivot_W is None else [float(v) for v in self.pivot_W],
        }


def translation(X_start: Pose, X_end: Pose) -> Motion:
    """A pure translation (the angles must be equal)."""
    if abs(float(wrap_angle(X_end[2] - X_start[2]))) > 1e-12:
        raise ValueError("a translation keeps the orientation")
    return Motion("translation", np.asarray(X_start, float), np.asarray(X_end, float))


def rotation_about(X_start: Pose, pivot_W: np.ndarray, dtheta: float) -> Motion:
    """A pure rotation by ``dtheta`` about the world point ``pivot_W``."""
    from hierplan.geometry import rotate_pose_about

    pivot = np.asarray(pivot_W, dtype=float)
    X_end = rotate_pose_about(np.asarray(X_start, float), pivot, dtheta)
    return Motion("rotation", np.asarray(X_start, float), X_end, pivot)
