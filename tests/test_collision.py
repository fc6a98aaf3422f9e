"""Collision queries: overlap and depth against shapely and an exact separating-axis oracle;
swept-motion checks are conservative yet not blind to clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from geometry_strategies import convex_polygons, coords, poses, to_shapely
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.geometry import ConvexPolygon, rotate_pose_about, transform_points


def sat_depth(A: np.ndarray, B: np.ndarray) -> float:
    """Exact penetration depth of two convex polygons (smallest separating translation).

    For convex polygons the minimum translation separating them is along one of the edge
    normals of either polygon; its length is the smallest projection overlap. Zero when some
    axis separates (or they touch).
    """
    best = math.inf
    for P in (A, B):
        e = np.roll(P, -1, axis=0) - P
        n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
        pa, pb = A @ n.T, B @ n.T
        overlap = np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0))
        if overlap.min() <= 0.0:
            return 0.0
        best = min(best, float(overlap.min()))
    return best


@st.composite
def worlds(draw, n_obstacles: int = 1):
    obj = draw(convex_polygons(scale=0.1))
    obstacles = [
        (f"o{k}", ConvexPolygon(draw(convex_polygons(scale=0.1, centre=0.25)).vertices))
        for k in range(n_obstacles)
    ]
    return obj, obstacles


# --------------------------------------------------------------------------- at a pose


@settings(max_examples=150)
@given(worlds(), poses(xy=0.35))
def test_overlap_agrees_with_shapely(world, X):
    obj, obstacles = world
    cw = CollisionWorld(obj, obstacles)
    a = to_shapely(obj.at(X))
    b = to_shapely(obstacles[0][1].vertices)
    area = a.intersection(b).area
    gap = a.distance(b)
    assume(area > 1e-9 or gap > 1e-9)  # leave out the touching band
    depth = cw.penetration_depth(X)
    assert (depth > 0.0) == (area > 0.0)
    assert cw.is_free(X) == (depth <= PENETRATION_TOLERANCE)
    assert bool(cw.penetrations(X)) == (area > 0.0)


@settings(max_examples=150)
@given(worlds(), poses(xy=0.35))
def test_depth_is_the_exact_separating_axis_depth(world, X):
    obj, obstacles = world
    cw = CollisionWorld(obj, obstacles)
    V = obj.at(X)
    expected = sat_depth(V, obstacles[0][1].vertices)
    assert cw.penetration_depth(X) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=150)
@given(worlds(), poses(xy=0.12))
def test_moving_by_the_depth_along_the_normal_separates(world, dX):
    obj, obstacles = world
    cw = CollisionWorld(obj, obstacles)
    X = dX + [*obstacles[0][1].centroid, 0.0]  # near the obstacle, mostly overlapping
    (pen,) = cw.penetrations(X) or [None]
    assume(pen is not None and pen.depth > 1e-6)
    assert pen.obstacle == "o0" and math.isclose(np.hypot(*pen.normal_W), 1.0)
    b = to_shapely(obstacles[0][1].vertices)
    moved = X - np.array([*(pen.normal_W * pen.depth * (1 + 1e-6)), 0.0])
    assert to_shapely(obj.at(moved)).intersection(b).area < 1e-12
    # ... and no shorter move does: half the depth along the normal still overlaps.
    half = X - np.array([*(pen.normal_W * pen.depth * 0.5), 0.0])
    assert to_shapely(obj.at(half)).intersection(b).area > 0.0


@given(worlds(n_obstacles=3), poses(xy=0.35))
def test_depth_is_the_largest_over_obstacles(world, X):
    obj, obstacles = world
    cw = CollisionWorld(obj, obstacles)
    V = obj.at(X)
    depths = {name: sat_depth(V, poly.vertices) for name, poly in obstacles}
    assert cw.penetration_depth(X) == pytest.approx(max(depths.values()), abs=1e-9)
    for p in cw.penetrations(X):
        assert p.depth == pytest.approx(depths[p.obstacle], abs=1e-9)


def test_known_depths_in_tumble(tumble):
    cw = CollisionWorld.from_scenario(tumble)
    # Standing on the table: touching is not penetrating.
    assert cw.penetration_depth(tumble.X_WO_start) == pytest.approx(0.0, abs=1e-12)
    assert cw.is_free(tumble.X_WO_start) and cw.is_free(tumble.X_WO_goal)
    # Sunk 2 cm into the table.
    assert cw.penetration_depth([0.0, 0.08, 0.0]) == pytest.approx(0.02)
    # Pushed 1 cm into the block's left side (2 cm above the table): normal +x into the block.
    (pen,) = cw.penetrations([0.135, 0.12, 0.0])
    assert pen.obstacle == "block" and pen.depth == pytest.approx(0.01)
    assert pen.normal_W == pytest.approx([1.0, 0.0])
    # Both at once: the deeper one counts.
    assert cw.penetration_depth([0.135, 0.09, 0.0]) == pytest.approx(0.01)
    assert {p.obstacle for p in cw.penetrations([0.135, 0.09, 0.0])} == {"table", "block"}


# ----------------------------------------------------------------------------- motions


def test_translation_through_the_block_is_caught(tumble):
    cw = CollisionWorld.from_scenario(tumble)
    X0, X1 = np.array([0.0, 0.10, 0.0]), np.array([0.5, 0.10, 0.0])
    assert cw.is_free(X0) and cw.is_free(X1)  # both ends are free ...
    assert not cw.motion_is_free(X0, X1)  # ... the block is in between
    lifted = np.array([0.0, 0.0401, 0.0])  # lifted just over the block's top
    assert cw.motion_is_free(X0 + lifted, X1 + lifted)
    # Sliding along the table top, touching it all the way, is free.
    assert cw.motion_is_free(X0, np.array([0.12, 0.10, 0.0]))


def test_tipping_over_the_corner_meets_the_block(tumble):
    # Tipping clockwise about the bottom-right corner (0.08, 0): the right face sweeps down and
    # meets the block's top-left corner (0.205, 0.04) when the face is atan(0.04/0.125) = 17.7
    # degrees above the table, i.e. after 72.3 degrees of rotation.
    cw = CollisionWorld.from_scenario(tumble)
    X0, pivot = tumble.X_WO_start, np.array([0.08, 0.0])
    hit = math.pi / 2 - math.atan2(0.04, 0.125)
    for dtheta, free in [(-(hit - 0.02), True), (-(hit + 0.02), False)]:
        X1 = rotate_pose_about(X0, pivot, dtheta)
        assert cw.is_free(X1) == free
        assert cw.motion_is_free(X0, X1, pivot_W=pivot) == free
    # The sweep is checked, not only the end: tipping a full 180 degrees ends in free air over
    # the block but passes through it.
    X_far = rotate_pose_about(X0, pivot, -math.pi)
    assert cw.is_free(X_far + [0.0, 0.25, 0.0])
    assert not cw.motion_is_free(X0, rotate_pose_about(X0, pivot, -2.0), pivot_W=pivot)
    # Counter-clockwise about the same corner drives the left corner into the table.
    assert not cw.motion_is_free(X0, rotate_pose_about(X0, pivot, 0.1), pivot_W=pivot)


def sample_motion(X0, X1, pivot, k: int = 200) -> np.ndarray:
    t = np.linspace(0.0, 1.0, k + 1)
    if pivot is not None:
        return np.array([rotate_pose_about(X0, pivot, s * (X1[2] - X0[2])) for s in t])
    return (1.0 - t)[:, None] * X0 + t[:, None] * X1


def sat_depths(Vs: np.ndarray, B: np.ndarray) -> np.ndarray:
    """:func:`sat_depth` of each polygon ``Vs[k]`` (same vertex count) against ``B``."""

    def normals(P: np.ndarray) -> np.ndarray:  # (..., m, 2)
        e = np.roll(P, -1, axis=-2) - P
        return (
            np.stack([e[..., 1], -e[..., 0]], axis=-1) / np.hypot(e[..., 0], e[..., 1])[..., None]
        )

    k = len(Vs)
    axes = np.concatenate([normals(Vs), np.broadcast_to(normals(B), (k, len(B), 2))], axis=1)
    pa = np.einsum("kvd,kad->kva", Vs, axes)  # (k, vertices, axes)
    pb = np.einsum("vd,kad->kva", B, axes)
    overlap = np.minimum(pa.max(axis=1) - pb.min(axis=1), pb.max(axis=1) - pa.min(axis=1))
    return np.maximum(overlap.min(axis=1), 0.0)


@st.composite
def motions(draw):
    obj, obstacles = draw(worlds(n_obstacles=2))
    X0 = draw(poses(xy=0.4))
    kind = draw(st.sampled_from(["translation", "rotation", "interpolation"]))
    pivot = None
    if kind == "translation":
        X1 = np.array([draw(coords(-0.4, 0.4)), draw(coords(-0.4, 0.4)), X0[2]])
    elif kind == "rotation":
        pivot = X0[:2] + np.array([draw(coords(-0.15, 0.15)), draw(coords(-0.15, 0.15))])
        X1 = rotate_pose_about(X0, pivot, draw(coords(-2.0, 2.0)))
    else:
        X1 = draw(poses(xy=0.4))
    return obj, obstacles, X0, X1, pivot


@settings(max_examples=100)
@given(motions())
def test_swept_checks_are_conservative(motion):
    obj, obstacles, X0, X1, pivot = motion
    cw = CollisionWorld(obj, obstacles)
    assume(cw.is_free(X0))
    free = cw.motion_is_free(X0, X1, pivot_W=pivot)
    samples = sample_motion(X0, X1, pivot)
    Vs = np.array([obj.at(X) for X in samples])
    worst = max(float(sat_depths(Vs, poly.vertices).max()) for _, poly in obstacles)
    if free:
        assert worst <= PENETRATION_TOLERANCE + 1e-12
    if worst > 1e-6:
        assert not free
    # Not blind either: with clear space along the whole motion it must report free.
    travel = float(np.max(np.hypot(*(Vs[1:] - Vs[:-1]).transpose(2, 0, 1))))
    shapes = shapely.polygons(Vs)
    clearance = min(
        float(shapely.distance(shapes, to_shapely(poly.vertices)).min()) for _, poly in obstacles
    )
    event(f"free={free}, clear={clearance > travel + 1e-3}")
    if clearance > travel + 1e-3:
        assert free


@given(worlds(), poses(xy=0.35), coords(-0.3, 0.3), coords(-0.3, 0.3))
def test_translation_sweep_is_the_hull_of_its_ends(world, X0, dx, dy):
    # A translated convex polygon sweeps exactly the hull of its two end copies.
    obj, obstacles = world
    cw = CollisionWorld(obj, obstacles)
    X1 = X0 + [dx, dy, 0.0]
    hull = shapely.MultiPoint(np.vstack([obj.at(X0), obj.at(X1)])).convex_hull
    b = to_shapely(obstacles[0][1].vertices)
    area, gap = hull.intersection(b).area, hull.distance(b)
    assume(area > 1e-9 or gap > 1e-9)
    depth = cw.translation_depth(X0, np.array([dx, dy]))
    if gap > 0.0:
        assert depth == 0.0 and cw.motion_is_free(X0, X1)
    else:
        assert depth > 0.0
        assert cw.motion_is_free(X0, X1) == (depth <= PENETRATION_TOLERANCE)


def test_world_points_are_unchanged_by_queries(tumble):
    # Queries move only the query body; the obstacles stay where the scenario put them.
    cw = CollisionWorld.from_scenario(tumble)
    for X in ([0.3, 0.3, 1.0], [0.0, 0.08, 0.0], [0.6, 0.02, 2.0]):
        cw.penetration_depth(np.array(X))
    assert cw.penetration_depth(tumble.X_WO_start) == pytest.approx(0.0, abs=1e-12)
    assert transform_points(np.zeros(3), tumble.object.polygon.vertices) == pytest.approx(
        tumble.object.polygon.vertices
    )


def test_corner_to_corner_touch_has_zero_depth():
    """pymunk reports a large false depth when two polygons touch exactly corner to corner; the
    world recomputes every positive depth with the exact separating-axis test."""
    import shapely.geometry as sg

    from hierplan.geometry import rotate_vectors
    from hierplan.problem import load_scenario

    scenario = load_scenario("models/tumble.yaml")
    world = CollisionWorld.from_scenario(scenario)
    block = scenario.obstacle("block").polygon
    rng = np.random.default_rng(3)
    touching = 0
    for _ in range(400):
        theta = rng.uniform(-np.pi, np.pi)
        i = int(rng.integers(4))
        q = block.vertices[int(rng.choice([2, 3]))]
        xy = q - rotate_vectors(theta, scenario.object.polygon.vertices[i])
        X = np.array([*xy, theta])
        V = sg.Polygon(scenario.object.polygon.at(X))
        areas = [V.intersection(sg.Polygon(o.polygon.vertices)).area for o in scenario.obstacles]
        if max(areas) < 1e-12:
            touching += 1
            assert world.penetration_depth(X) <= 1e-9
        else:
            assert world.penetration_depth(X) > 0.0
    assert touching > 50


@pytest.mark.parametrize("model", ["models/tumble.yaml", "models/shelf.yaml"])
def test_depth_equals_the_exact_separating_axis_depth(model):
    """Whatever shortcut the world takes, its depth is the exact SAT depth (random poses and
    poses with an object vertex on an obstacle vertex, where pymunk is unreliable)."""
    from hierplan.collision import sat_separation
    from hierplan.geometry import rotate_vectors
    from hierplan.problem import load_scenario

    scenario = load_scenario(model)
    world = CollisionWorld.from_scenario(scenario)
    V = np.vstack([o.polygon.vertices for o in scenario.obstacles])
    lo, hi = V.min(axis=0) - 0.1, V.max(axis=0) + 0.1
    rng = np.random.default_rng(11)
    overlapping = 0
    for k in range(3000):
        if k % 3 == 0:
            obs = scenario.obstacles[int(rng.integers(len(scenario.obstacles)))].polygon
            theta = rng.uniform(-np.pi, np.pi)
            i = int(rng.integers(scenario.object.polygon.n))
            q = obs.vertices[int(rng.integers(obs.n))]
            X = np.array([*(q - rotate_vectors(theta, scenario.object.polygon.vertices[i])), theta])
        else:
            X = np.array([*rng.uniform(lo, hi), rng.uniform(-np.pi, np.pi)])
        A = scenario.object.polygon.at(X)
        exact = max(max(0.0, -sat_separation(A, o.polygon.vertices)) for o in scenario.obstacles)
        overlapping += exact > 0
        assert world.penetration_depth(X) == pytest.approx(exact, abs=1e-9)
    assert overlapping > 300
