"""Finger routes: the lazily searched visibility graph gives the eager graph's shortest path."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from hierplan.execution.routes import point_inside, segment_enters, shortest_path


def _square(c: np.ndarray, h: float) -> np.ndarray:
    return np.array(
        [[c[0] - h, c[1] - h], [c[0] + h, c[1] - h], [c[0] + h, c[1] + h], [c[0] - h, c[1] + h]]
    )


def _eager_length(start, goal, blockers) -> float | None:  # noqa: ANN001
    """Every visibility edge tested up front, then networkx Dijkstra."""
    nodes = [start, goal] + [
        q for p in blockers for q in p if not any(point_inside(q, o) for o in blockers)
    ]
    G = nx.Graph()
    G.add_nodes_from(range(len(nodes)))
    for i, j in itertools.combinations(range(len(nodes)), 2):
        if not any(segment_enters(nodes[i], nodes[j], p) for p in blockers):
            G.add_edge(i, j, weight=float(np.hypot(*(nodes[j] - nodes[i]))))
    try:
        return nx.dijkstra_path_length(G, 0, 1)
    except nx.NetworkXNoPath:
        return None


def test_around_one_square_is_two_corners_and_the_top():
    route = shortest_path(np.array([-2.0, 0.0]), np.array([2.0, 0.0]), [_square(np.zeros(2), 1.0)])
    length = float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
    assert length == pytest.approx(2.0 + 2.0 * np.sqrt(2.0), abs=1e-12)
    assert len(route) == 4  # start, two corners, goal


def test_a_goal_walled_in_has_no_route():
    walls = [_square(np.array([x, y]), 0.6) for x in (-1, 0, 1) for y in (-1, 0, 1) if x or y]
    assert shortest_path(np.array([3.0, 3.0]), np.zeros(2), walls) is None


@pytest.mark.parametrize("seed", range(20))
def test_lazy_route_is_as_short_as_the_eager_visibility_graph(seed: int):
    rng = np.random.default_rng(seed)
    blockers = [_square(rng.uniform(-1.0, 1.0, 2), rng.uniform(0.05, 0.3)) for _ in range(4)]
    free = [
        p for p in rng.uniform(-1.5, 1.5, (40, 2)) if not any(point_inside(p, b) for b in blockers)
    ]
    start, goal = free[0], free[1]
    route = shortest_path(start, goal, blockers)
    ref = _eager_length(start, goal, blockers)
    assert (route is None) == (ref is None)
    if route is not None:
        np.testing.assert_allclose(route[0], start)
        np.testing.assert_allclose(route[-1], goal)
        assert not any(
            segment_enters(a, b, p) for a, b in itertools.pairwise(route) for p in blockers
        )
        assert float(np.sum(np.hypot(*np.diff(route, axis=0).T))) == pytest.approx(ref, abs=1e-12)
