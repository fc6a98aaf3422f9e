"""Collision and penetration queries through pymunk.

A :class:`CollisionWorld` holds the fixed obstacles in a pymunk ``Space`` and one query shape for
the moving object. Penetration depth is the exact separating-axis depth (the smallest translation
that separates the two convex polygons); touching or separated shapes give zero. pymunk finds the
candidate pairs and its depth is used as is when it reports (numerically) zero, or when its
object-side contact point lies strictly inside the obstacle (a genuine overlap, where its depth is
exact); any other positive depth is recomputed with :func:`sat_separation`, because pymunk reports
a large false depth for polygons that touch exactly corner to corner. A test compares every depth
against the exact separating-axis depth on random and corner-touching poses.

Swept checks over a motion are conservative: the motion is cut into pieces small enough that the
convex hull of the object at a piece's two end poses, inflated by a radius that bounds how far
the rotation bows a point away from that hull, contains everything the object sweeps. A motion
passes when every inflated piece penetrates no deeper than the tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pymunk

from hierplan.geometry import ConvexPolygon, Pose, rotate_pose_about, transform_points

PENETRATION_TOLERANCE = 1e-5
"""Default largest penetration depth (m) still counted as collision-free."""

_CONFIRM_DEPTH = 1e-12
"""pymunk depths above this are confirmed (or recomputed exactly)."""

_INSIDE_MARGIN = 1e-9
"""How far inside the obstacle pymunk's object-side contact point must be to trust its depth."""


def _polygon_data(V: np.ndarray) -> tuple[tuple, tuple, tuple]:
    """Vertices, unit outward edge normals and edge offsets ``n_i . v_i`` as float tuples."""
    pts = tuple((float(x), float(y)) for x, y in V)
    k = len(pts)
    normals = []
    offsets = []
    for i in range(k):
        (ax, ay), (bx, by) = pts[i], pts[(i + 1) % k]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        nx, ny = ey / length, -ex / length
        normals.append((nx, ny))
        offsets.append(nx * ax + ny * ay)
    return pts, tuple(normals), tuple(offsets)


def _sat(pa: tuple, na: tuple, ca: tuple, pb: tuple, nb: tuple, cb: tuple) -> float:
    """:func:`sat_separation` on prepared data; returns at the first separating axis found."""
    best = -math.inf
    for (nx, ny), c in zip(na, ca, strict=True):
        g = min(x * nx + y * ny for x, y in pb) - c  # polygon A's extent along its own normal is c
        if g > 0.0:
            return g
        best = max(best, g)
    for (nx, ny), c in zip(nb, cb, strict=True):
        g = min(x * nx + y * ny for x, y in pa) - c
        if g > 0.0:
            return g
        best = max(best, g)
    return best


def sat_separation(A: np.ndarray, B: np.ndarray) -> float:
    """Signed separating-axis distance of two convex polygons (counter-clockwise vertices).

    Over the edge normals of both polygons, the largest gap between their projections. Positive:
    the polygons are apart (the value is a lower bound on their distance, and the search stops at
    the first separating axis); negative: they overlap and minus the value is the exact
    penetration depth (minimum translation distance); zero: they touch.

    >>> sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    >>> round(sat_separation(sq, sq + [0.9, 0.0]), 12)
    -0.1
    >>> round(sat_separation(sq, sq + [1.0, 1.0]), 12)
    0.0
    """
    return _sat(*_polygon_data(A), *_polygon_data(B))


@dataclass(frozen=True)
class Penetration:
    """One overlapping obstacle at a query pose.

    Attributes:
        obstacle: the obstacle's name.
        depth: penetration depth in metres (>= 0).
        points_W: world points of pymunk's contact manifold on the object (``(k, 2)``).
        normal_W: unit normal of the manifold, pointing from the object into the obstacle.
    """

    obstacle: str
    depth: float
    points_W: np.ndarray
    normal_W: np.ndarray


class CollisionWorld:
    """Fixed convex obstacles and one moving convex object, queried at poses.

    Args:
        object_polygon: the moving object in its own frame.
        obstacles: ``(name, polygon)`` pairs, polygons in the world frame.
    """

    def __init__(
        self, object_polygon: ConvexPolygon, obstacles: Sequence[tuple[str, ConvexPolygon]]
    ) -> None:
        self.object_polygon = object_polygon
        self.obstacle_names = [name for name, _ in obstacles]
        self._space = pymunk.Space()
        self._shape_names: dict[pymunk.Shape, str] = {}
        self._shape_data: dict[pymunk.Shape, tuple] = {}
        for name, poly in obstacles:
            shape = pymunk.Poly(self._space.static_body, [tuple(v) for v in poly.vertices])
            self._space.add(shape)
            self._shape_names[shape] = name
            self._shape_data[shape] = _polygon_data(poly.vertices)
        self._body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._shape = pymunk.Poly(self._body, [tuple(v) for v in object_polygon.vertices])
        self._sweep_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._object_data = _polygon_data(object_polygon.vertices)

    @classmethod
    def from_scenario(cls, scenario) -> CollisionWorld:  # noqa: ANN001 - avoids an import cycle
        """Builds the world of a :class:`hierplan.scenario.Scenario`."""
        return cls(scenario.object.polygon, [(o.name, o.polygon) for o in scenario.obstacles])

    # ------------------------------------------------------------------ poses
    def _query(self, shape: pymunk.Shape) -> list[pymunk.ShapeQueryInfo]:
        shape.cache_bb()
        return self._space.shape_query(shape)

    def _place(self, X_WO: Pose) -> None:
        self._body.position = (float(X_WO[0]), float(X_WO[1]))
        self._body.angle = float(X_WO[2])

    def _object_data_at(self) -> tuple[tuple, tuple, tuple]:
        """The object's prepared SAT data at the body's current pose."""
        px, py = self._body.position
        th = self._body.angle
        c, s = math.cos(th), math.sin(th)
        pts0, normals0, offsets0 = self._object_data
        pts = tuple((c * x - s * y + px, s * x + c * y + py) for x, y in pts0)
        normals = tuple((c * x - s * y, s * x + c * y) for x, y in normals0)
        offsets = tuple(
            o + nx * px + ny * py for o, (nx, ny) in zip(offsets0, normals, strict=True)
        )
        return pts, normals, offsets

    def _hit_depth(self, hit: pymunk.ShapeQueryInfo, data: list) -> float:
        """Depth of one pymunk hit; positive pymunk depths are recomputed exactly.

        ``data`` caches the object's SAT data at the current pose across hits (empty at first).
        """
        pts = hit.contact_point_set.points
        depth = max([0.0] + [-p.distance for p in pts])
        if depth > _CONFIRM_DEPTH:
            # A genuine overlap puts pymunk's object-side point strictly inside the obstacle;
            # then its depth is exact. The false corner-to-corner depths never do.
            a = pts[0].point_a
            _, normals, offsets = self._shape_data[hit.shape]
            inside = max(
                nx * a.x + ny * a.y - c for (nx, ny), c in zip(normals, offsets, strict=True)
            )
            if inside < -_INSIDE_MARGIN:
                return depth
            if not data:
                data.extend(self._object_data_at())
            depth = max(0.0, -_sat(*data, *self._shape_data[hit.shape]))
        return depth

    def penetration_depth(self, X_WO: Pose) -> float:
        """Largest penetration depth (m) of the object at ``X_WO`` into any obstacle; 0 if none."""
        self._place(X_WO)
        depth = 0.0
        data: list = []
        for hit in self._query(self._shape):
            depth = max(depth, self._hit_depth(hit, data))
        return depth

    def penetrations(self, X_WO: Pose) -> list[Penetration]:
        """Every obstacle the object at ``X_WO`` overlaps or touches, with depths and manifolds."""
        self._place(X_WO)
        out = []
        data: list = []
        for hit in self._query(self._shape):
            pts = hit.contact_point_set.points
            depth = self._hit_depth(hit, data)
            n = hit.contact_point_set.normal
            out.append(
                Penetration(
                    obstacle=self._shape_names[hit.shape],
                    depth=depth,
                    points_W=np.array([[p.point_a.x, p.point_a.y] for p in pts]).reshape(-1, 2),
                    normal_W=np.array([n.x, n.y]),
                )
            )
        return out

    def is_free(self, X_WO: Pose, tol: float = PENETRATION_TOLERANCE) -> bool:
        """Whether the object at ``X_WO`` penetrates no obstacle deeper than ``tol``."""
        return self.penetration_depth(X_WO) <= tol

    # --------------------------------------------------------------- motions
    def _hull_depth(self, points_W: np.ndarray, radius: float) -> float:
        shape = pymunk.Poly(self._sweep_body, [tuple(p) for p in points_W], radius=radius)
        depth = 0.0
        hull = None
        for hit in self._query(shape):
            d = max([0.0] + [-p.distance for p in hit.contact_point_set.points])
            if d > _CONFIRM_DEPTH:
                if hull is None:
                    hull = _polygon_data(np.array([[v.x, v.y] for v in shape.get_vertices()]))
                # Conservative for the rounded hull: it reaches at most `radius` past the hull.
                d = max(0.0, radius - _sat(*hull, *self._shape_data[hit.shape]))
            depth = max(depth, d)
        return depth

    def _swept_depth(self, poses: np.ndarray, reach: float, dtheta_step: float) -> float:
        """Conservative depth over consecutive pose pieces whose rotation is ``dtheta_step``."""
        bulge = reach * (1.0 - math.cos(dtheta_step / 2.0)) * 1.05
        verts = self.object_polygon.vertices
        depth = 0.0
        prev = transform_points(poses[0], verts)
        for X in poses[1:]:
            cur = transform_points(X, verts)
            depth = max(depth, self._hull_depth(np.vstack([prev, cur]), bulge))
            prev = cur
        return depth

    @staticmethod
    def _pieces(dtheta: float, reach: float, tol: float) -> int:
        """Pieces needed so the rotation bulge of each stays below ``tol / 2``."""
        if dtheta == 0.0 or reach == 0.0:
            return 1
        # reach * (1 - cos(a / 2)) <= reach * a^2 / 8  <= tol / 2
        a_max = math.sqrt(4.0 * tol / reach)
        return max(1, math.ceil(abs(dtheta) / a_max))

    def translation_depth(self, X_WO: Pose, d_W: np.ndarray) -> float:
        """Conservative penetration over the translation from ``X_WO`` by ``d_W`` (exact hull)."""
        X1 = np.array([X_WO[0] + d_W[0], X_WO[1] + d_W[1], X_WO[2]])
        return self._swept_depth(np.array([X_WO, X1]), 0.0, 0.0)

    def rotation_depth(
        self, X_WO: Pose, p_WP: np.ndarray, dtheta: float, tol: float = PENETRATION_TOLERANCE
    ) -> float:
        """Conservative penetration over a rotation by ``dtheta`` about the world point ``p_WP``."""
        reach = float(np.max(np.hypot(*(self.object_polygon.at(X_WO) - p_WP).T)))
        k = self._pieces(dtheta, reach, tol)
        poses = np.array([rotate_pose_about(X_WO, p_WP, dtheta * i / k) for i in range(k + 1)])
        return self._swept_depth(poses, reach, dtheta / k)

    def interpolation_depth(self, X0: Pose, X1: Pose, tol: float = PENETRATION_TOLERANCE) -> float:
        """Conservative penetration over the linear interpolation of ``(x, y, theta)``."""
        dtheta = float(X1[2] - X0[2])
        reach = self.object_polygon.radius
        k = self._pieces(dtheta, reach, tol)
        t = np.linspace(0.0, 1.0, k + 1)[:, None]
        poses = (1.0 - t) * np.asarray(X0, dtype=float) + t * np.asarray(X1, dtype=float)
        return self._swept_depth(poses, reach, dtheta / k)

    def motion_is_free(
        self,
        X0: Pose,
        X1: Pose,
        pivot_W: np.ndarray | None = None,
        tol: float = PENETRATION_TOLERANCE,
    ) -> bool:
        """Whether the motion from ``X0`` to ``X1`` penetrates no deeper than ``tol``.

        With ``pivot_W`` the motion is the rotation about that point (``X1`` must be reachable
        that way); with equal angles it is a translation; otherwise a linear interpolation.
        """
        dtheta = float(X1[2] - X0[2])
        if pivot_W is not None and dtheta != 0.0:
            return self.rotation_depth(X0, np.asarray(pivot_W, dtype=float), dtheta, tol) <= tol
        if dtheta == 0.0:
            return self.translation_depth(X0, np.asarray(X1[:2]) - np.asarray(X0[:2])) <= tol
        return self.interpolation_depth(X0, X1, tol) <= tol
