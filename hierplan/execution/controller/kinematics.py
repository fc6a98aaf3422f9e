"""Motion kinematics of the controller's transfers (paper §IV-D): progress, point velocities.

A transfer's *measured progress* ``s_meas`` is the measured pose projected on the planned motion
(:func:`motion_progress`); the planned contact velocity ``dc_i`` of the paper's rule
``dr_i = sign(dc_i . f_i) delta f_i`` is the velocity the motion gives an object point
(:func:`point_velocity_at`). Also the rotation's pivot carried with the object
(:func:`pivot_point`), the largest contact travel of a motion, which turns the controller's
``lead`` into progress (:func:`contact_displacement_scale`), and the pose moves of the paper
rule's drift correction (:func:`advance_pose`, :func:`capped_correction`). Pure geometry on a
:class:`~hierplan.motion.Motion`; no Drake.
"""

from __future__ import annotations

import numpy as np

from hierplan.geometry import (
    Pose,
    inverse_transform_points,
    rotate_pose_about,
    transform_points,
    wrap_angle,
)
from hierplan.motion import Motion


def motion_progress(motion: Motion, X: Pose, rho: float) -> float:
    """The fraction of ``motion`` done at pose ``X`` (projection on the motion, unclipped).

    Translation: ``(p - p_0) . dp / |dp|^2``; rotation: ``(theta - theta_0) / dtheta``;
    prehensile: the same projection of ``(dx, dy, rho dtheta)``.
    """
    X = np.asarray(X, float)
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    e = X - np.asarray(motion.X_start)
    if motion.type == "rotation":
        return float(e[2] / d[2]) if d[2] != 0 else 1.0
    if motion.type == "translation":
        n2 = float(d[:2] @ d[:2])
        return float(e[:2] @ d[:2]) / n2 if n2 > 0 else 1.0
    w = np.array([1.0, 1.0, rho * rho])
    n2 = float(np.sum(w * d * d))
    return float(np.sum(w * e * d)) / n2 if n2 > 0 else 1.0


def point_velocity_at(motion: Motion, X: Pose, p_W: np.ndarray, rate: float) -> np.ndarray:
    """World velocity of the object point ``p_W`` when ``X`` moves along ``motion`` at ``rate``
    (progress per second)."""
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    if motion.type == "rotation":
        pivot = transform_points(X, inverse_transform_points(motion.X_start, motion.pivot_W))
        r = p_W - pivot
        w = d[2] * rate
        return np.array([-w * r[1], w * r[0]])
    r = p_W - np.asarray(X[:2])
    return rate * (d[:2] + d[2] * np.array([-r[1], r[0]]))


def contact_displacement_scale(motion: Motion, contacts: list[np.ndarray]) -> float:
    """Largest distance a contact point (object frame) moves over the whole motion (m)."""
    if not contacts:
        return 0.0
    P0 = transform_points(motion.X_start, np.array(contacts))
    P1 = transform_points(motion.X_end, np.array(contacts))
    return float(np.max(np.hypot(*(P1 - P0).T)))


def pivot_point(motion: Motion, X: Pose) -> np.ndarray:
    """A rotation's pivot carried with the object from the motion's start pose to ``X``."""
    return transform_points(X, inverse_transform_points(motion.X_start, motion.pivot_W))


def advance_pose(motion: Motion, X: Pose, ds: float) -> Pose:
    """``X`` moved by ``ds`` of ``motion``: the planned displacement (translation, prehensile) or
    the planned rotation about the pivot carried with the object from the motion's start pose."""
    X = np.asarray(X, float)
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    if motion.type == "rotation":
        pivot_O = inverse_transform_points(motion.X_start, motion.pivot_W)
        return rotate_pose_about(X, transform_points(X, pivot_O), ds * d[2])
    return X + ds * d


def capped_correction(X: Pose, X_goal: Pose, points_O: list[np.ndarray], cap: float) -> Pose:
    """``X`` moved towards ``X_goal``, scaled down so no point of ``points_O`` moves more than
    ``cap`` metres (``X + a (X_goal - X)``, the angle difference wrapped, ``0 <= a <= 1``)."""
    X = np.asarray(X, float)
    d = np.asarray(X_goal, float) - X
    d[2] = float(wrap_angle(d[2]))
    if not points_O:
        return X + d
    P0 = transform_points(X, np.array(points_O))
    P1 = transform_points(X + d, np.array(points_O))
    worst = float(np.max(np.hypot(*(P1 - P0).T)))
    return X + (min(1.0, cap / worst) if worst > 0 else 1.0) * d
