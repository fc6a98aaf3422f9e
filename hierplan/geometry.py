"""Planar geometry: SE(2) poses, convex polygons and their features.

Pure functions and small immutable types; no solver, no collision engine.

Notation follows Drake's monogram convention: ``p_WA`` is the position of point ``A`` in the
world frame ``W``; ``X_WO`` is the pose of the object frame ``O`` in ``W``, stored as the planar
triple ``[x, y, theta]`` (metres, metres, radians counter-clockwise). Points are rows of ``(n, 2)``
arrays.

Features are named as in the scenario format: ``v0..v{n-1}`` are the vertices in the given
(counter-clockwise) order and ``e{i}`` is the edge from ``v{i}`` to ``v{i+1}`` (indices modulo n).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

Pose = np.ndarray
"""A planar pose ``[x, y, theta]`` as a float array of shape ``(3,)``."""


def as_pose(x: float | np.ndarray, y: float | None = None, theta: float | None = None) -> Pose:
    """Returns a pose array from three numbers or a sequence of three.

    >>> as_pose(1, 2, 0.5).tolist()
    [1.0, 2.0, 0.5]
    """
    if y is None:
        arr = np.asarray(x, dtype=float).reshape(3)
        return arr.copy()
    return np.array([float(x), float(y), float(theta)])


def rotation(theta: float) -> np.ndarray:
    """The 2x2 rotation matrix ``R(theta)``.

    >>> np.allclose(rotation(math.pi / 2) @ [1.0, 0.0], [0.0, 1.0])
    True
    """
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def transform_points(X_WO: Pose, p_O: np.ndarray) -> np.ndarray:
    """Maps points given in frame ``O`` to the world: ``p_W = R(theta) p_O + [x, y]``.

    >>> transform_points(as_pose(1, 0, math.pi / 2), np.array([[1.0, 0.0]])).round(12).tolist()
    [[1.0, 1.0]]
    """
    p_O = np.asarray(p_O, dtype=float)
    c, s = math.cos(X_WO[2]), math.sin(X_WO[2])
    x = c * p_O[..., 0] - s * p_O[..., 1] + X_WO[0]
    y = s * p_O[..., 0] + c * p_O[..., 1] + X_WO[1]
    return np.stack([x, y], axis=-1)


def transform_points_at_poses(X_WO: np.ndarray, p_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`transform_points` of the same points at many poses ``X_WO`` (``(K, 3)``): the
    world ``x`` and ``y`` coordinates as two ``(K, n)`` arrays (contiguous, for reductions over
    the points).

    >>> X = np.array([[1.0, 0.0, math.pi / 2]])
    >>> x, y = transform_points_at_poses(X, np.array([[1.0, 0.0]]))
    >>> x.round(12).tolist(), y.round(12).tolist()
    ([[1.0]], [[1.0]])
    """
    X = np.asarray(X_WO, dtype=float)
    p = np.asarray(p_O, dtype=float)
    c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
    x = c[:, None] * p[None, :, 0] - s[:, None] * p[None, :, 1] + X[:, 0, None]
    y = s[:, None] * p[None, :, 0] + c[:, None] * p[None, :, 1] + X[:, 1, None]
    return x, y


def rotate_vectors(theta: float, v_O: np.ndarray) -> np.ndarray:
    """Rotates free vectors (no translation): ``v_W = R(theta) v_O``."""
    v_O = np.asarray(v_O, dtype=float)
    c, s = math.cos(theta), math.sin(theta)
    return np.stack([c * v_O[..., 0] - s * v_O[..., 1], s * v_O[..., 0] + c * v_O[..., 1]], axis=-1)


def inverse_transform_points(X_WO: Pose, p_W: np.ndarray) -> np.ndarray:
    """Maps world points into frame ``O``: ``p_O = R(theta)^T (p_W - [x, y])``."""
    d = np.asarray(p_W, dtype=float) - np.asarray(X_WO[:2])
    return rotate_vectors(-X_WO[2], d)


def compose(X_AB: Pose, X_BC: Pose) -> Pose:
    """``X_AC = X_AB * X_BC``.

    >>> compose(as_pose(1, 0, math.pi / 2), as_pose(1, 0, 0)).round(12).tolist()
    [1.0, 1.0, 1.570796326795]
    """
    p = transform_points(X_AB, np.asarray(X_BC[:2]))
    return np.array([p[0], p[1], X_AB[2] + X_BC[2]])


def inverse(X_AB: Pose) -> Pose:
    """``X_BA = X_AB^-1``."""
    p = rotate_vectors(-X_AB[2], -np.asarray(X_AB[:2], dtype=float))
    return np.array([p[0], p[1], -X_AB[2]])


def wrap_angle(theta: float | np.ndarray) -> float | np.ndarray:
    """Wraps an angle to ``[-pi, pi)``.

    >>> round(float(wrap_angle(3 * math.pi / 2)), 12) == round(-math.pi / 2, 12)
    True
    """
    return (np.asarray(theta) + math.pi) % (2 * math.pi) - math.pi


def rotate_pose_about(X_WO: Pose, p_WP: np.ndarray, dtheta: float) -> Pose:
    """The pose after rotating the object by ``dtheta`` about the world point ``p_WP``."""
    R = rotation(dtheta)
    p = R @ (np.asarray(X_WO[:2]) - p_WP) + p_WP
    return np.array([p[0], p[1], X_WO[2] + dtheta])


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """The z component of the cross product of planar vectors (broadcasting)."""
    a = np.asarray(a)
    b = np.asarray(b)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance from point ``p`` to the segment ``[a, b]``.

    >>> point_segment_distance(np.array([0.5, 1.0]), np.zeros(2), np.array([1.0, 0.0]))
    1.0
    >>> point_segment_distance(np.array([2.0, 0.0]), np.zeros(2), np.array([1.0, 0.0]))
    1.0
    """
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.hypot(*(p - (a + t * ab))))


def swept_separation(V_W: np.ndarray, d_W: np.ndarray, Q_W: np.ndarray) -> np.ndarray:
    """Lower bounds of the distance from a fixed convex polygon to convex polygons translated.

    Polygon ``k`` (vertices ``V_W[k]``, in order) moves by ``t d_W[k]``, ``t`` in ``[0, 1]``;
    it sweeps the Minkowski sum of itself and the segment ``[0, d]``, whose projection on a
    unit axis ``u`` is ``[min V u + min(0, d u), max V u + max(0, d u)]``. The gap between
    that interval and the projection of ``Q_W`` is at most the distance from every pose of the
    motion to ``Q_W`` (projections shrink distances); the bound is the largest gap over the
    normals of both polygons' edges and of ``d`` (the separating axes of the swept set). A
    positive bound proves every pose of the motion that far from ``Q_W`` or farther; a bound
    ``<= 0`` proves nothing.

    Args:
        V_W: ``(K, n, 2)`` the moving polygons' vertices at the start, in order.
        d_W: ``(K, 2)`` their translations.
        Q_W: ``(m, 2)`` the fixed polygon's vertices, in order.

    Returns:
        ``(K,)`` the bounds (m).

    >>> sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> swept_separation(sq[None], np.array([[1.0, 0.0]]), sq + [3.0, 0.0]).tolist()
    [1.0]
    >>> swept_separation(sq[None], np.array([[2.5, 0.0]]), sq + [3.0, 0.0]).tolist()
    [-0.5]
    """
    V = np.asarray(V_W, dtype=float)
    d = np.asarray(d_W, dtype=float)
    Q = np.asarray(Q_W, dtype=float)
    K = len(V)
    eQ = np.roll(Q, -1, axis=0) - Q
    eV = np.roll(V, -1, axis=1) - V
    axes = np.concatenate(
        [np.broadcast_to(eQ, (K, *eQ.shape)), eV, d[:, None, :]], axis=1
    )  # (K, A, 2): edge and motion directions; their normals are the axes
    u = np.stack([-axes[..., 1], axes[..., 0]], axis=2)
    norm = np.hypot(u[..., 0], u[..., 1])
    u = u / np.where(norm > 0.0, norm, 1.0)[..., None]
    pV = np.einsum("kni,kai->kna", V, u)
    pQ = np.einsum("mi,kai->kma", Q, u)
    du = np.einsum("ki,kai->ka", d, u)
    lo = pV.min(axis=1) + np.minimum(du, 0.0)
    hi = pV.max(axis=1) + np.maximum(du, 0.0)
    gap = np.maximum(pQ.min(axis=1) - hi, lo - pQ.max(axis=1))
    gap[norm == 0.0] = -np.inf
    return gap.max(axis=1)


def segment_parameter(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The parameter ``t`` of the projection of ``p`` on the line ``a + t (b - a)``."""
    ab = b - a
    return float((p - a) @ ab) / float(ab @ ab)


def signed_area(vertices: np.ndarray) -> float:
    """Shoelace signed area: positive for counter-clockwise vertices.

    >>> signed_area(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    1.0
    """
    v = np.asarray(vertices, dtype=float)
    return 0.5 * float(np.sum(cross2(v, np.roll(v, -1, axis=0))))


def polygon_validity_reason(vertices: np.ndarray, tol: float = 1e-12) -> str | None:
    """Why ``vertices`` is not a convex counter-clockwise polygon, or ``None`` when it is.

    Pairs with :func:`is_convex_ccw` as shapely pairs ``is_valid`` with ``is_valid_reason``.

    >>> polygon_validity_reason([[0, 0], [1, 0], [0, 1]]) is None
    True
    >>> polygon_validity_reason([[0, 0], [0, 1], [1, 0]])
    'vertices are clockwise: reverse the order'
    >>> polygon_validity_reason([[0, 0], [1, 0], [2, 0]])
    'polygon has zero area'
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        return "vertices must be a list of [x, y] pairs"
    n = len(v)
    if n < 3:
        return f"a polygon needs at least 3 vertices, got {n}"
    if not np.all(np.isfinite(v)):
        return "vertices must be finite numbers"
    scale = max(1.0, float(np.max(np.abs(v))))
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    if np.any(lengths <= tol * scale):
        i = int(np.argmin(lengths))
        return f"vertices v{i} and v{(i + 1) % n} coincide"
    area = signed_area(v)
    if abs(area) <= tol * scale * scale:
        # Zero signed area: all on one line, or a loop whose lobes cancel (a symmetric bow tie).
        spread = cross2(v[None, :, :] - v[:, None, :], v[None, None, 0] - v[:, None, :])
        if np.max(np.abs(spread)) <= tol * scale * scale:
            return "polygon has zero area"
        return "polygon is self-intersecting"
    turns = cross2(edges, np.roll(edges, -1, axis=0))
    # Total turning of a simple convex polygon is exactly 2*pi; a star or a loop winds more.
    angles = np.arctan2(turns, np.sum(edges * np.roll(edges, -1, axis=0), axis=1))
    winding = float(np.sum(angles)) / (2 * math.pi)
    if abs(abs(winding) - 1.0) > 1e-6:
        return "polygon is self-intersecting"
    if area < 0 and np.all(turns <= tol * scale * scale):
        return "vertices are clockwise: reverse the order"
    if np.any(turns * np.sign(area) < -tol * scale * scale):
        return "polygon is not convex"
    if np.any(np.abs(turns) <= tol * scale * scale):
        i = int(np.argmin(np.abs(turns)))
        return f"vertex v{(i + 1) % n} is collinear with its neighbours (remove it)"
    if area < 0:
        return "vertices are clockwise: reverse the order"
    return None


def is_convex_ccw(vertices: np.ndarray) -> bool:
    """Whether ``vertices`` is a strictly convex counter-clockwise polygon."""
    return polygon_validity_reason(vertices) is None


@dataclass(frozen=True)
class Feature:
    """A vertex or an edge of a polygon, named ``v{i}`` or ``e{i}``.

    >>> Feature.parse("e2")
    Feature(kind='e', index=2)
    >>> str(Feature("v", 0))
    'v0'
    """

    kind: Literal["v", "e"]
    index: int

    @staticmethod
    def parse(name: str) -> Feature:
        """Parses ``"v3"`` or ``"e0"``; raises ``ValueError`` otherwise."""
        if not isinstance(name, str) or len(name) < 2 or name[0] not in "ve":
            raise ValueError(f"feature {name!r} is not of the form v<i> or e<i>")
        digits = name[1:]
        if not digits.isdigit():
            raise ValueError(f"feature {name!r} is not of the form v<i> or e<i>")
        return Feature(name[0], int(digits))  # type: ignore[arg-type]

    @property
    def is_vertex(self) -> bool:
        return self.kind == "v"

    @property
    def is_edge(self) -> bool:
        return self.kind == "e"

    def __str__(self) -> str:
        return f"{self.kind}{self.index}"

    def __lt__(self, other: Feature) -> bool:
        return (self.kind, self.index) < (other.kind, other.index)


@dataclass(frozen=True, eq=False)
class ConvexPolygon:
    """A convex polygon with counter-clockwise vertices, in its own frame.

    Attributes:
        vertices: ``(n, 2)`` array, counter-clockwise, read-only.
    """

    vertices: np.ndarray

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float)
        reason = polygon_validity_reason(v)
        if reason is not None:
            raise ValueError(reason)
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)

    @property
    def n(self) -> int:
        """Number of vertices (and of edges)."""
        return len(self.vertices)

    @cached_property
    def edge_vectors(self) -> np.ndarray:
        """``(n, 2)``: edge ``i`` is ``v{i+1} - v{i}``."""
        return np.roll(self.vertices, -1, axis=0) - self.vertices

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        return np.hypot(self.edge_vectors[:, 0], self.edge_vectors[:, 1])

    @cached_property
    def normals(self) -> np.ndarray:
        """``(n, 2)`` unit outward normals of the edges (right of the ccw direction)."""
        e = self.edge_vectors / self.edge_lengths[:, None]
        return np.stack([e[:, 1], -e[:, 0]], axis=1)

    @cached_property
    def area(self) -> float:
        return signed_area(self.vertices)

    @cached_property
    def centroid(self) -> np.ndarray:
        v = self.vertices
        w = np.roll(v, -1, axis=0)
        c = cross2(v, w)
        return np.array([np.sum((v[:, 0] + w[:, 0]) * c), np.sum((v[:, 1] + w[:, 1]) * c)]) / (
            6.0 * self.area
        )

    @cached_property
    def radius(self) -> float:
        """Largest distance from the frame origin to a vertex."""
        return float(np.max(np.hypot(self.vertices[:, 0], self.vertices[:, 1])))

    @cached_property
    def perimeter(self) -> float:
        return float(np.sum(self.edge_lengths))

    def polar_moment_about_origin(self, mass: float) -> float:
        """Moment of inertia about the frame origin of a uniform lamina of ``mass``."""
        v = self.vertices
        w = np.roll(v, -1, axis=0)
        c = cross2(v, w)
        j = (
            np.sum(
                c
                * (
                    v[:, 0] ** 2
                    + v[:, 0] * w[:, 0]
                    + w[:, 0] ** 2
                    + v[:, 1] ** 2
                    + v[:, 1] * w[:, 1]
                    + w[:, 1] ** 2
                )
            )
            / 12.0
        )
        return float(mass * j / self.area)

    def features(self) -> list[Feature]:
        """All features: vertices then edges."""
        return [Feature("v", i) for i in range(self.n)] + [Feature("e", i) for i in range(self.n)]

    def has_feature(self, f: Feature) -> bool:
        return 0 <= f.index < self.n

    def edge_endpoints(self, i: int) -> tuple[int, int]:
        """Vertex indices ``(i, i+1 mod n)`` of edge ``i``."""
        return i % self.n, (i + 1) % self.n

    def vertex_edges(self, i: int) -> tuple[int, int]:
        """Edge indices ``(i-1 mod n, i)`` meeting at vertex ``i``."""
        return (i - 1) % self.n, i % self.n

    def feature_vertices(self, f: Feature) -> tuple[int, ...]:
        """Vertex indices of a feature (one for a vertex, two for an edge)."""
        return (f.index,) if f.is_vertex else self.edge_endpoints(f.index)

    def contains_feature(self, big: Feature, small: Feature) -> bool:
        """Whether ``small`` is a sub-feature of ``big`` (a vertex that bounds an edge).

        A feature does not contain itself here (``phi_a in phi_i`` of the paper is strict).
        """
        return big.is_edge and small.is_vertex and small.index in self.edge_endpoints(big.index)

    def at(self, X_WO: Pose) -> np.ndarray:
        """World-frame vertices at pose ``X_WO``."""
        return transform_points(X_WO, self.vertices)

    def normals_at(self, X_WO: Pose) -> np.ndarray:
        """World-frame outward edge normals at pose ``X_WO``."""
        return rotate_vectors(X_WO[2], self.normals)

    def point_on_boundary(self, s: float) -> tuple[int, float]:
        """Maps arc length ``s`` (from ``v0``, counter-clockwise) to ``(edge, metres along it)``."""
        s = float(s) % self.perimeter
        cum = np.concatenate([[0.0], np.cumsum(self.edge_lengths)])
        i = int(np.searchsorted(cum, s, side="right") - 1)
        i = min(i, self.n - 1)
        return i, s - float(cum[i])

    def edge_point(self, i: int, s: float) -> np.ndarray:
        """The point ``s`` metres along edge ``i`` from its first vertex (object frame)."""
        a = self.vertices[i]
        return a + self.edge_vectors[i] * (s / self.edge_lengths[i])


@dataclass(frozen=True, eq=False)
class PolygonBounds:
    """Bounding boxes and circles of a sequence of polygons, as arrays (a flat spatial index).

    Attributes:
        boxes: ``(m, 4)``: ``[xmin, ymin, xmax, ymax]`` of each polygon.
        centres: ``(m, 2)``: each polygon's centroid.
        radii: ``(m,)``: the largest distance from the centroid to a vertex.

    >>> sq = ConvexPolygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    >>> b = PolygonBounds.of([sq])
    >>> lo, hi = np.array([3.0, 0.0]), np.array([4.0, 4.0])
    >>> b.boxes.tolist(), b.box_distances(lo, hi).tolist(), b.centre_distances(lo, hi).tolist()
    ([[0.0, 0.0, 1.0, 1.0]], [2.0], [2.5])
    """

    boxes: np.ndarray
    centres: np.ndarray
    radii: np.ndarray

    @staticmethod
    def of(polygons: list[ConvexPolygon] | tuple[ConvexPolygon, ...]) -> PolygonBounds:
        boxes = np.array(
            [[*p.vertices.min(axis=0), *p.vertices.max(axis=0)] for p in polygons]
        ).reshape(-1, 4)
        centres = np.array([p.centroid for p in polygons]).reshape(-1, 2)
        radii = np.array([float(np.max(np.hypot(*(p.vertices - p.centroid).T))) for p in polygons])
        for a in (boxes, centres, radii):
            a.setflags(write=False)
        return PolygonBounds(boxes, centres, radii)

    def box_distances(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``(m,)``: distance from each bounding box to the box ``[lo, hi]`` (0 if they meet)."""
        gap = np.maximum(
            0.0, np.maximum(self.boxes[:, :2] - hi, np.asarray(lo) - self.boxes[:, 2:])
        )
        return np.hypot(gap[:, 0], gap[:, 1])

    def centre_distances(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``(m,)``: distance from each centre to the box ``[lo, hi]`` (0 inside it)."""
        gap = np.maximum(0.0, np.maximum(np.asarray(lo) - self.centres, self.centres - hi))
        return np.hypot(gap[:, 0], gap[:, 1])
