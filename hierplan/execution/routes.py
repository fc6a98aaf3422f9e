"""Finger routes for transits: shortest paths around the object, avoiding obstacles if possible.

A finger off the object is a point that must not cross the object's polygon inflated by the
finger radius plus a clearance. The shortest such path between two points outside a set of
convex polygons runs through polygon vertices, so it is found on a visibility graph whose nodes
are the two end points and the vertices of the inflated polygons; an edge joins two nodes when
the segment between them enters no polygon's interior (``networkx`` A* with the straight-line
distance to the goal as heuristic; an edge's visibility is tested only when the search needs it).

Obstacles are avoided where that is possible: an obstacle whose inflated polygon contains an end
point is dropped, and when no path avoids the remaining obstacles the route avoids only the object
(the simulated fingers collide with the object alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from hierplan.geometry import ConvexPolygon


def inflate_convex(vertices: np.ndarray, margin: float) -> np.ndarray:
    """Vertices of the convex polygon with every edge pushed out by ``margin``.

    Vertex ``i`` moves to ``v_i + margin (n_a + n_b) / (1 + n_a . n_b)``, the meeting point of the
    two shifted edges (normals ``n_a``, ``n_b``); the result contains the disc-inflated polygon.

    >>> inflate_convex(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), 0.5).tolist()
    [[-0.5, -0.5], [1.5, -0.5], [1.5, 1.5], [-0.5, 1.5]]
    """
    poly = ConvexPolygon(np.asarray(vertices, dtype=float))
    n = poly.normals
    na = np.roll(n, 1, axis=0)
    return poly.vertices + margin * (na + n) / (1.0 + np.sum(na * n, axis=1))[:, None]


def segment_enters(a: np.ndarray, b: np.ndarray, vertices: np.ndarray, eps: float = 1e-9) -> bool:
    """Whether the segment ``[a, b]`` passes through the open interior of a convex ccw polygon.

    Cyrus-Beck clipping against the half-planes ``n_i . (p - v_i) < -eps``; touching the
    boundary or running along an edge does not count.

    >>> sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> segment_enters(np.array([-1.0, 0.5]), np.array([2.0, 0.5]), sq)
    True
    >>> segment_enters(np.array([0.0, 0.0]), np.array([1.0, 0.0]), sq)
    False
    """
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
    d = b - a
    t_lo, t_hi = 0.0, 1.0
    for ni, vi in zip(n, v, strict=True):
        num = float(ni @ (a - vi)) + eps
        den = float(ni @ d)
        if abs(den) < 1e-15:
            if num >= 0.0:
                return False
            continue
        t = -num / den
        if den > 0:
            t_hi = min(t_hi, t)
        else:
            t_lo = max(t_lo, t)
        if t_lo >= t_hi - 1e-12:
            return False
    return True


def point_inside(p: np.ndarray, vertices: np.ndarray, eps: float = 1e-9) -> bool:
    """Whether ``p`` is strictly inside a convex ccw polygon (by more than ``eps``)."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    return bool(
        np.all(
            e[:, 0] * (p[1] - v[:, 1]) - e[:, 1] * (p[0] - v[:, 0])
            > eps * np.hypot(e[:, 0], e[:, 1])
        )
    )


def shortest_path(
    start: np.ndarray, goal: np.ndarray, blockers: Sequence[np.ndarray]
) -> np.ndarray | None:
    """Shortest polyline from ``start`` to ``goal`` avoiding the open interiors of ``blockers``.

    Returns:
        ``(k, 2)`` waypoints including both ends, or ``None`` when no path exists.
    """
    nodes = [np.asarray(start, float), np.asarray(goal, float)]
    for poly in blockers:
        for q in poly:
            if not any(point_inside(q, other) for other in blockers):
                nodes.append(np.asarray(q, float))
    k = len(nodes)
    # the complete graph on the nodes; an edge's weight is its length when the segment is
    # clear, else None (hidden), decided only when the search relaxes it
    G = nx.complete_graph(k)
    seen: dict[tuple[int, int], float | None] = {}

    def weight(i: int, j: int, _: dict) -> float | None:
        key = (min(i, j), max(i, j))
        if key not in seen:
            clear = not any(segment_enters(nodes[i], nodes[j], poly) for poly in blockers)
            seen[key] = float(np.hypot(*(nodes[j] - nodes[i]))) if clear else None
        return seen[key]

    def to_goal(i: int, _: int) -> float:
        return float(np.hypot(*(nodes[1] - nodes[i])))

    try:
        path = nx.astar_path(G, 0, 1, heuristic=to_goal, weight=weight)
    except nx.NetworkXNoPath:
        return None
    return np.array([nodes[i] for i in path])


def finger_route(
    start: np.ndarray,
    goal: np.ndarray,
    object_W: np.ndarray,
    obstacles_W: Sequence[np.ndarray],
    object_margin: float,
    obstacle_margin: float,
) -> np.ndarray:
    """A route for a finger from ``start`` to ``goal`` around the object.

    Args:
        start: where the finger is (outside the inflated object, or on its boundary).
        goal: where it must go (likewise).
        object_W: world vertices of the object (ccw).
        obstacles_W: world vertices of each obstacle (ccw).
        object_margin: clearance kept from the object (finger radius plus clearance).
        obstacle_margin: clearance kept from the obstacles where possible.

    Returns:
        ``(k, 2)`` waypoints from ``start`` to ``goal``. When even the object alone blocks every
        path (an end point inside the inflated object), the straight segment.
    """
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    obj = inflate_convex(object_W, object_margin)
    obs = [inflate_convex(o, obstacle_margin) for o in obstacles_W]
    obs = [o for o in obs if not point_inside(start, o) and not point_inside(goal, o)]
    for blockers in ([obj, *obs], [obj]):
        path = shortest_path(start, goal, blockers)
        if path is not None:
            return path
    return np.array([start, goal])


@dataclass(frozen=True)
class TimedPath:
    """A polyline followed at constant speed.

    Attributes:
        waypoints: ``(k, 2)`` points.
        t_start: time of the first point.
        speed: metres per second along the polyline.
    """

    waypoints: np.ndarray
    t_start: float
    speed: float

    @property
    def length(self) -> float:
        return (
            float(np.sum(np.hypot(*np.diff(self.waypoints, axis=0).T)))
            if len(self.waypoints) > 1
            else 0.0
        )

    @property
    def t_end(self) -> float:
        return self.t_start + self.length / self.speed

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at time ``t`` (held at the ends)."""
        w = self.waypoints
        if len(w) == 1 or t <= self.t_start:
            return w[0].copy(), np.zeros(2)
        s = (t - self.t_start) * self.speed
        for a, b in zip(w[:-1], w[1:], strict=True):
            seg = float(np.hypot(*(b - a)))
            if s <= seg and seg > 0:
                u = (b - a) / seg
                return a + s * u, self.speed * u
            s -= seg
        return w[-1].copy(), np.zeros(2)


def concatenate(paths: Sequence[TimedPath]) -> list[TimedPath]:
    """Chains paths so each starts when the previous ends (their speeds kept)."""
    out: list[TimedPath] = []
    t = paths[0].t_start if paths else 0.0
    for p in paths:
        q = TimedPath(p.waypoints, t, p.speed)
        out.append(q)
        t = q.t_end
    return out
