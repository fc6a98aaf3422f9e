"""Planar geometry: SE(2) transforms, convex polygons, validity reasons, features."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from geometry_strategies import convex_polygons, coords, poses, to_shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hierplan.geometry import (
    ConvexPolygon,
    Feature,
    as_pose,
    compose,
    inverse,
    inverse_transform_points,
    point_segment_distance,
    polygon_validity_reason,
    rotate_pose_about,
    rotation,
    signed_area,
    swept_separation,
    transform_points,
    wrap_angle,
)

BOX = np.array([[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]])
points = st.lists(st.tuples(coords(-2, 2), coords(-2, 2)), min_size=1, max_size=6).map(np.array)


def same_pose(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.allclose(a[:2], b[:2], atol=tol) and abs(float(wrap_angle(a[2] - b[2]))) <= tol)


# ----------------------------------------------------------------------------- transforms


@given(poses(xy=3.0), points)
def test_transform_points_inverts(X, p):
    assert np.allclose(inverse_transform_points(X, transform_points(X, p)), p, atol=1e-12)
    assert np.allclose(transform_points(X, inverse_transform_points(X, p)), p, atol=1e-12)


@given(poses(xy=3.0), points)
def test_transform_points_is_rotation_then_translation(X, p):
    expected = p @ rotation(X[2]).T + X[:2]
    assert np.allclose(transform_points(X, p), expected, atol=1e-12)
    # Rigid: distances between points are kept.
    q = transform_points(X, p)
    assert np.allclose(np.linalg.norm(q - q[0], axis=1), np.linalg.norm(p - p[0], axis=1))


@given(poses(xy=3.0))
def test_compose_with_inverse_is_identity(X):
    assert same_pose(compose(X, inverse(X)), np.zeros(3))
    assert same_pose(compose(inverse(X), X), np.zeros(3))
    assert same_pose(inverse(inverse(X)), X)


@given(poses(xy=3.0), poses(xy=3.0), poses(xy=3.0), points)
def test_compose_is_associative_and_acts_on_points(X_AB, X_BC, X_CD, p_D):
    assert same_pose(compose(compose(X_AB, X_BC), X_CD), compose(X_AB, compose(X_BC, X_CD)))
    p_A = transform_points(X_AB, transform_points(X_BC, p_D))
    assert np.allclose(transform_points(compose(X_AB, X_BC), p_D), p_A, atol=1e-12)
    # inverse(X_AB * X_BC) = inverse(X_BC) * inverse(X_AB)
    assert same_pose(inverse(compose(X_AB, X_BC)), compose(inverse(X_BC), inverse(X_AB)))


@given(poses(xy=2.0), st.tuples(coords(-2, 2), coords(-2, 2)).map(np.array), coords(-7, 7))
def test_rotate_pose_about_fixes_the_pivot(X, pivot, dtheta):
    X1 = rotate_pose_about(X, pivot, dtheta)
    # The object point at the pivot stays there, and the rotation is rigid.
    p_O = inverse_transform_points(X, pivot)
    assert np.allclose(transform_points(X1, p_O), pivot, atol=1e-12)
    assert math.isclose(X1[2], X[2] + dtheta)
    assert math.isclose(np.hypot(*(X1[:2] - pivot)), np.hypot(*(X[:2] - pivot)), abs_tol=1e-12)


@given(coords(-100, 100))
def test_wrap_angle_range_and_equivalence(theta):
    w = float(wrap_angle(theta))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(theta), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(theta), abs_tol=1e-9)


def test_as_pose_forms_agree():
    assert as_pose(1, 2, 3).tolist() == as_pose([1, 2, 3]).tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError):
        as_pose([1, 2])


# --------------------------------------------------------------------------- validity


def shapely_strictly_convex_ccw(v: np.ndarray) -> bool:
    """A simple, strictly convex (no repeated or collinear vertex), ccw polygon, per shapely."""
    poly = shapely.Polygon(v)
    if not poly.is_valid or poly.area <= 0.0:
        return False
    hull = poly.convex_hull
    return (
        len(hull.exterior.coords) - 1 == len(v)  # every vertex is a hull corner
        and math.isclose(hull.area, poly.area, rel_tol=1e-12)
        and poly.exterior.is_ccw
    )


grid_points = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=3, max_size=7).map(
    lambda p: np.array(p, dtype=float)
)


@settings(max_examples=400)
@given(grid_points)
def test_validity_agrees_with_shapely_on_grid_points(v):
    # Small integers make degenerate cases (repeats, collinear, zero area) frequent and exact.
    reason = polygon_validity_reason(v)
    assert (reason is None) == shapely_strictly_convex_ccw(v), reason


def near_degenerate(v: np.ndarray, band: float = 1e-9) -> bool:
    """Whether an edge length, a turn or the area is tiny but not zero (within tolerances)."""
    e = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(e[:, 0], e[:, 1])
    turns = np.abs(e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0])
    area = abs(signed_area(v))
    return bool(
        np.any((lengths > 0) & (lengths < band)) or np.any((turns > 0) & (turns < band))
    ) or (0 < area < band)


@settings(max_examples=300)
@given(st.lists(st.tuples(coords(), coords()), min_size=3, max_size=7).map(np.array))
def test_validity_agrees_with_shapely_on_random_points(v):
    # Outside the tolerance band of polygon_validity_reason, exact predicates must agree.
    assume(not near_degenerate(v))
    reason = polygon_validity_reason(v)
    assert (reason is None) == shapely_strictly_convex_ccw(v), reason


@given(convex_polygons())
def test_reversed_convex_polygon_is_reported_clockwise(poly):
    assert polygon_validity_reason(poly.vertices) is None
    assert polygon_validity_reason(poly.vertices[::-1]) == (
        "vertices are clockwise: reverse the order"
    )


@pytest.mark.parametrize(
    ("vertices", "reason"),
    [
        ([[0, 0], [1, 0]], "a polygon needs at least 3 vertices, got 2"),
        ([[0, 0], [1, 0], [math.nan, 1]], "vertices must be finite numbers"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "vertices v1 and v2 coincide"),
        ([[0, 0], [1, 0], [2, 0]], "polygon has zero area"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "polygon is self-intersecting"),  # symmetric bow tie
        ([[0, 0], [2, 1], [2, 0], [0, 2]], "polygon is self-intersecting"),
        ([[0, 0], [2, 0], [1, 0.5], [1, 2]], "polygon is not convex"),
        ([[0, 0], [1, 0], [2, 0], [2, 1], [0, 1]], "vertex v1 is collinear with its neighbours"),
        ([[0, 0], [0, 1], [1, 1], [1, 0]], "vertices are clockwise: reverse the order"),
        ([[0, 0], [1, 0], [1, 1], [0, 1]], None),
    ],
)
def test_validity_reasons(vertices, reason):
    got = polygon_validity_reason(np.array(vertices, dtype=float))
    if reason is None:
        assert got is None
    else:
        assert got is not None and got.startswith(reason)


def test_convex_polygon_rejects_invalid_and_is_read_only():
    with pytest.raises(ValueError, match="clockwise"):
        ConvexPolygon(BOX[::-1])
    p = ConvexPolygon(BOX)
    with pytest.raises(ValueError):
        p.vertices[0, 0] = 1.0


# ---------------------------------------------------------------------------- polygons


@given(convex_polygons(centre=0.3))
def test_polygon_measures_match_shapely(poly):
    sp = to_shapely(poly.vertices)
    assert math.isclose(poly.area, sp.area, rel_tol=1e-9)
    assert math.isclose(signed_area(poly.vertices), sp.area, rel_tol=1e-9)
    assert math.isclose(poly.perimeter, sp.length, rel_tol=1e-9)
    assert np.allclose(poly.centroid, [sp.centroid.x, sp.centroid.y], atol=1e-12)
    assert math.isclose(poly.radius, max(np.hypot(*poly.vertices.T)))


@given(convex_polygons(centre=0.3))
def test_normals_are_unit_outward_and_perpendicular(poly):
    n = poly.normals
    assert np.allclose(np.hypot(*n.T), 1.0)
    assert np.allclose(np.sum(n * poly.edge_vectors, axis=1), 0.0, atol=1e-12)
    # Outward: every vertex lies on the inner side of every edge's supporting line.
    d = (poly.vertices[:, None, :] - poly.vertices[None, :, :]) @ np.zeros(2)  # shape check
    assert d.shape == (poly.n, poly.n)
    side = np.einsum("jk,ijk->ij", n, poly.vertices[:, None, :] - poly.vertices[None, :, :])
    assert np.all(side <= 1e-12)


@given(convex_polygons(), poses())
def test_world_vertices_and_normals_at_a_pose(poly, X):
    V = poly.at(X)
    assert np.allclose(V, transform_points(X, poly.vertices))
    assert np.allclose(poly.normals_at(X), ConvexPolygon(V).normals, atol=1e-9)


@pytest.mark.parametrize(("dx", "dy"), [(0.0, 0.0), (0.03, -0.02)])
def test_polar_moment_of_a_rectangle(dx, dy):
    # m (w^2 + h^2) / 12 about the centre, plus m d^2 (parallel axes) when the origin is off it.
    w, h, m = 0.16, 0.20, 1.5
    poly = ConvexPolygon(BOX + [dx, dy])
    expected = m * (w * w + h * h) / 12.0 + m * (dx * dx + dy * dy)
    assert math.isclose(poly.polar_moment_about_origin(m), expected, rel_tol=1e-12)


@given(convex_polygons(centre=0.3), coords(-3.0, 3.0))
def test_point_on_boundary_walks_the_outline(poly, s):
    i, along = poly.point_on_boundary(s)
    assert 0 <= i < poly.n and -1e-12 <= along <= poly.edge_lengths[i] + 1e-12
    p = poly.edge_point(i, along)
    assert to_shapely(poly.vertices).exterior.distance(shapely.Point(p)) < 1e-12
    # Arc length from v0 to p equals s modulo the perimeter.
    arc = float(np.sum(poly.edge_lengths[:i])) + along
    assert math.isclose(arc, s % poly.perimeter, abs_tol=1e-9)


@given(*(st.tuples(coords(), coords()).map(np.array) for _ in range(3)))
def test_point_segment_distance_matches_shapely(p, a, b):
    assume(np.hypot(*(b - a)) > 1e-9)
    expected = shapely.LineString([a, b]).distance(shapely.Point(p))
    assert math.isclose(point_segment_distance(p, a, b), expected, rel_tol=1e-9, abs_tol=1e-12)


# ---------------------------------------------------------------------------- features


def test_feature_names_round_trip_and_reject_garbage():
    for name in ("v0", "e3", "v12"):
        assert str(Feature.parse(name)) == name
    for bad in ("", "v", "x1", "e-1", "edge0", "e1.5"):
        with pytest.raises(ValueError, match="is not of the form"):
            Feature.parse(bad)


def test_feature_incidence_on_a_box():
    poly = ConvexPolygon(BOX)
    assert poly.edge_endpoints(3) == (3, 0)  # e3 runs from v3 back to v0
    assert poly.vertex_edges(0) == (3, 0)
    assert poly.contains_feature(Feature("e", 3), Feature("v", 0))
    assert not poly.contains_feature(Feature("e", 1), Feature("v", 0))
    assert not poly.contains_feature(Feature("e", 1), Feature("e", 1))  # strict
    assert not poly.contains_feature(Feature("v", 1), Feature("v", 1))
    assert [str(f) for f in poly.features()] == [f"v{i}" for i in range(4)] + [
        f"e{i}" for i in range(4)
    ]
    assert poly.has_feature(Feature("e", 3)) and not poly.has_feature(Feature("v", 4))


@settings(max_examples=300)
@given(
    convex_polygons(scale=0.2),
    convex_polygons(scale=0.3),
    poses(xy=0.8),
    st.tuples(coords(-0.8, 0.8), coords(-0.8, 0.8)).map(np.array),
)
def test_swept_separation_bounds_the_swept_distance(moving, fixed, X, d):
    """The bound never exceeds the distance from the fixed polygon to the set the moving one
    sweeps (shapely: the hull of its two ends), and is positive exactly when they are apart (the
    separating axes of two convex polygons are their edge normals)."""
    V = moving.at(X)
    swept = shapely.MultiPoint(np.vstack([V, V + d])).convex_hull
    true = swept.distance(to_shapely(fixed.vertices))
    got = float(swept_separation(V[None], d[None], fixed.vertices)[0])
    assert got <= true + 1e-12
    assume(abs(true) > 1e-9 and abs(got) > 1e-9)
    assert (got > 0.0) == (true > 0.0)


def test_swept_separation_of_a_batch_and_a_standing_polygon():
    sq = BOX + [0.5, 0.0]
    V = np.stack([BOX, BOX, BOX])
    d = np.array([[0.1, 0.0], [0.0, 0.0], [0.0, 0.3]])
    # 0.5 - 0.16 - 0.1 ahead; standing still 0.34; moving sideways past it, still 0.34 apart
    assert np.allclose(swept_separation(V, d, sq), [0.24, 0.34, 0.34])
