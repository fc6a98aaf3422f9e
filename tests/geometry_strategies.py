"""Hypothesis strategies for planar geometry tests: poses and random convex polygons."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import assume
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon, polygon_validity_reason


def coords(lo: float = -1.0, hi: float = 1.0) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def poses(draw, xy: float = 1.0, theta: float = math.pi) -> np.ndarray:
    """A pose ``[x, y, theta]`` with ``|x|, |y| <= xy`` and ``|theta| <= theta``."""
    return np.array([draw(coords(-xy, xy)), draw(coords(-xy, xy)), draw(coords(-theta, theta))])


@st.composite
def convex_polygons(
    draw, scale: float = 0.2, max_vertices: int = 8, centre: float = 0.0
) -> ConvexPolygon:
    """A strictly convex ccw polygon of diameter about ``2 * scale``.

    Vertices are drawn on a perturbed circle at distinct angles and replaced by their convex
    hull (shapely); slivers and near-collinear vertices are rejected so that touching cases stay
    rare and each polygon is well conditioned.
    """
    n = draw(st.integers(3, max_vertices))
    angles = sorted(draw(st.lists(coords(0.0, 2 * math.pi), min_size=n, max_size=n)))
    radii = draw(st.lists(coords(0.5, 1.0), min_size=n, max_size=n))
    c = np.array([draw(coords(-centre, centre)), draw(coords(-centre, centre))]) if centre else 0.0
    pts = np.array([[r * math.cos(a), r * math.sin(a)] for a, r in zip(angles, radii, strict=True)])
    hull = shapely.MultiPoint(pts * scale).convex_hull
    assume(isinstance(hull, shapely.Polygon) and hull.area > 0.2 * scale * scale)
    hull = shapely.geometry.polygon.orient(hull, 1.0)
    v = np.array(hull.exterior.coords)[:-1] + c
    assume(polygon_validity_reason(v) is None)
    e = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(e[:, 0], e[:, 1])
    turns = np.abs(e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0])
    assume(lengths.min() > 0.05 * scale and (turns / (lengths * np.roll(lengths, -1))).min() > 0.02)
    return ConvexPolygon(v)


def to_shapely(vertices_W: np.ndarray) -> shapely.Polygon:
    return shapely.Polygon(np.asarray(vertices_W, dtype=float))
