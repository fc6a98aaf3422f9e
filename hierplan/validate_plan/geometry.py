"""The validator's own small polygon geometry (numpy only; none of the planner's geometry).

Placing object-frame points at a pose, edge normals of counter-clockwise polygons, distances
between points, segments, features and convex polygons, and the separating-axis penetration
depth (:func:`penetration_depths`) that the non-penetration check uses: at every step pose and at
samples along each transfer, the depth must be at most ``penetration`` (paper IV-B: object poses
and motions are collision-free).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def place(X: Sequence[float], p_O: np.ndarray) -> np.ndarray:
    """World points of object-frame points ``p_O`` at pose ``X``."""
    return np.asarray(p_O, dtype=float) @ rot(X[2]).T + np.asarray(X[:2], dtype=float)


def place_many(Xs: np.ndarray, p_O: np.ndarray) -> np.ndarray:
    """``(k, n, 2)``: the points at each of ``k`` poses."""
    c, s = np.cos(Xs[:, 2]), np.sin(Xs[:, 2])
    x = c[:, None] * p_O[None, :, 0] - s[:, None] * p_O[None, :, 1] + Xs[:, 0, None]
    y = s[:, None] * p_O[None, :, 0] + c[:, None] * p_O[None, :, 1] + Xs[:, 1, None]
    return np.stack([x, y], axis=-1)


def outward_normals(V: np.ndarray) -> np.ndarray:
    """Unit outward normals of the edges of counter-clockwise polygons (``(..., n, 2)``)."""
    e = np.roll(V, -1, axis=-2) - V
    n = np.stack([e[..., 1], -e[..., 0]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def penetration_depths(Vs: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Separating-axis penetration depth of each convex polygon ``Vs[i]`` into convex ``Q``.

    The depth is the smallest overlap of the projections over the edge normals of both
    polygons (the smallest translation that separates them); 0 when they are apart or touch.

    Args:
        Vs: ``(k, n, 2)`` counter-clockwise polygons.
        Q: ``(m, 2)`` counter-clockwise polygon.

    >>> sq = np.array([[[0, 0], [1, 0], [1, 1], [0, 1]]], dtype=float)
    >>> penetration_depths(sq + [0.75, 0.5], sq[0]).round(12).tolist()
    [0.25]
    >>> penetration_depths(sq + [1.0, 0.0], sq[0]).tolist()
    [0.0]
    """
    Vs = np.asarray(Vs, dtype=float)
    Q = np.asarray(Q, dtype=float)
    k = len(Vs)
    axes = np.concatenate(
        [outward_normals(Vs), np.broadcast_to(outward_normals(Q), (k, len(Q), 2))], axis=1
    )  # (k, a, 2)
    pv = np.einsum("kad,knd->kan", axes, Vs)
    pq = np.einsum("kad,md->kam", axes, Q)
    overlap = np.minimum(pv.max(axis=2), pq.max(axis=2)) - np.maximum(
        pv.min(axis=2), pq.min(axis=2)
    )
    return np.maximum(overlap.min(axis=1), 0.0)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def boundary_distance(p: np.ndarray, V: np.ndarray) -> float:
    """Distance from ``p`` to the boundary of polygon ``V``."""
    W = np.roll(V, -1, axis=0)
    return min(point_segment_distance(p, V[i], W[i]) for i in range(len(V)))


def segments_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> float:
    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0
    return min(
        point_segment_distance(a, c, d),
        point_segment_distance(b, c, d),
        point_segment_distance(c, a, b),
        point_segment_distance(d, a, b),
    )


def feature_points(V: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The two ends of a feature (equal for a vertex) of polygon ``V``."""
    i = int(name[1:])
    if name[0] == "v":
        return V[i], V[i]
    return V[i], V[(i + 1) % len(V)]


def polygon_distance(V: np.ndarray, Q: np.ndarray) -> float:
    """Distance between two convex polygons given they do not overlap by more than touching."""
    Vn, Qn = np.roll(V, -1, axis=0), np.roll(Q, -1, axis=0)
    return min(
        segments_distance(V[i], Vn[i], Q[j], Qn[j]) for i in range(len(V)) for j in range(len(Q))
    )


def perp(v: np.ndarray) -> np.ndarray:
    return np.array([-v[1], v[0]])
