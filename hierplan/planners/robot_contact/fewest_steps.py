"""The fewest-steps search run on the edges of the fewest-steps paths only: the same path.

The robot-contact searches rank paths fewest edges first, then by a small summed cost
(:func:`~hierplan.planners.robot_contact.search.fewest_steps_path`): every edge weighs
``big + c`` with ``c >= 0`` and the summed ``c`` of any simple path below ``big``, and
networkx's Dijkstra (:func:`networkx.dijkstra_path`) returns the path. On a large graph (the
combined baseline's: millions of edges) most of that search settles nodes that no
fewest-steps path to the target passes through, and most of the edge costs it reads (each a
force solution's margins) are of edges it cannot use. :func:`min_step_edges` finds the edges of
those paths from two step distances on the edge arrays (``scipy.sparse.csgraph``'s
unweighted shortest paths):
with ``d_s`` the steps from the source ``s``, ``d_t`` the steps to the target ``t`` and
``S = d_s(t)``, the edge ``(u, v)`` lies on a fewest-steps path iff
``d_s(u) + 1 + d_t(v) = S``. networkx's Dijkstra on the graph of those edges, added in their
order, returns the very path it returns on the whole graph, ties included, and reads only
their weights.

Why the same path. Let ``M`` be the nodes with ``d_s + d_t = S`` (those of the fewest-steps
paths). Dijkstra settles nodes in order of distance, and the distance of ``v`` is
``d_s(v) big`` plus less than ``big``.

1. If ``u`` is in ``M`` and ``(v, u)`` is an edge with ``d_s(v) = d_s(u) - 1``, then ``v`` is
   in ``M`` (``d_t(v) <= 1 + d_t(u)``) and the edge is one of the subgraph's.
2. Every other edge into ``u`` comes from a node with ``d_s(v) >= d_s(u)``, settled after
   every node at ``d_s(u) - 1``. Those have already given ``u`` its final tentative distance,
   and the edge offers more by a step, so networkx neither pushes ``u`` again nor changes its
   path.

So the nodes of ``M`` get their distances and paths only from nodes of ``M``, through the
subgraph's edges, relaxed in the order of each node's successors (which the subgraph keeps).
networkx's heap orders entries by distance, then by the order they were pushed, so by
induction the nodes of ``M`` are settled in the same order in both runs with the same paths,
and the target, in ``M``, is reached by the same path. The entries of the other nodes are
interleaved in the whole graph's heap but never change these: the push counters differ
between the runs, their order among ``M``'s entries does not. A pair of nodes repeated in the
edge arrays is one edge of a ``networkx.DiGraph`` (its first position, its last attributes) and
is kept or dropped whole, so the subgraph's edges are the whole graph's with the same order
and attributes.

What this rests on: the weights are a function of the edge alone (the same float whenever it
is read), each ``big`` plus a part ``>= 0`` whose sum over any simple path is below ``big``
(the callers' node and edge costs are in ``[0, max]``), and networkx's
``_dijkstra_multisource`` as it is (strict improvements, a heap of
``(distance, counter, node)``, a stop at the target; read in networkx 3.6). Floats: the
distances of ``M``'s nodes are the same sums in the same order in both runs; the comparisons
only the whole graph makes are relaxations rejected by about ``big``, far above the round-off
of any path's sum. ``tests/test_fewest_steps.py`` checks the equality on random graphs with
tie-heavy costs, through :class:`~hierplan.planners.robot_contact.graph.RobotContactGraph`
with removed edges, and on the robot contact graphs of the tumble.

>>> import networkx as nx
>>> G = nx.DiGraph([(0, 1), (1, 3), (0, 2), (2, 3), (0, 4), (4, 5), (5, 3), (3, 6)])
>>> src, dst = (np.array(x) for x in zip(*G.edges))
>>> [tuple(G.edges)[i] for i in min_step_edges(7, src, dst, 0, 3)]
[(0, 1), (0, 2), (1, 3), (2, 3)]
>>> min_step_edges(7, src, dst, 3, 0) is None
True
"""

from __future__ import annotations

import sys

import numpy as np

SUBGRAPH_EDGES = 10_000
"""Edges of a :class:`~hierplan.planners.robot_contact.graph.RobotContactGraph` from which its
searches run on the fewest-steps paths' edges (:func:`min_step_edges`); below, on the whole
graph (the same path either way). Measured on Table Ib's tumble path: at 5,730 edges
(discretization 12) both take the same time, at 15,606 (20) the fewest-steps edges halve the
stage's time, at 63,008 (40) they take a third off; below the threshold a plan does not
import ``scipy.sparse.csgraph`` (0.11 s once ``scipy.sparse`` is loaded, as it was when these
figures were measured; about 0.25 s in a process that has not loaded scipy, as a plan that tests
no grasp has not)."""

SUBGRAPH_EDGES_LOADED = 1_000
"""The threshold once ``scipy.sparse.csgraph`` is imported (by an earlier search of this
process): the two passes then cost a few milliseconds against the networkx graph's build
(the shelf's graph at 40 points, 8,650 edges: 0.24-0.25 s a stage against 0.26-0.27 s)."""


def use_subgraph(edges: int) -> bool:
    """Whether a search of a graph with ``edges`` edges runs on its fewest-steps edges
    (:data:`SUBGRAPH_EDGES`, or :data:`SUBGRAPH_EDGES_LOADED` when the import is paid)."""
    if edges >= SUBGRAPH_EDGES:
        return True
    return "scipy.sparse.csgraph" in sys.modules and edges >= min(
        SUBGRAPH_EDGES, SUBGRAPH_EDGES_LOADED
    )


def min_step_edges(n: int, src: np.ndarray, dst: np.ndarray, s: int, t: int) -> np.ndarray | None:
    """The positions ``i`` of the edges ``(src[i], dst[i])`` that lie on a path with the fewest
    edges from ``s`` to ``t`` (module doc), increasing; ``None`` when ``t`` cannot be reached.

    Args:
        n: the number of nodes (numbered ``0 .. n - 1``).
        src: the edges' tails.
        dst: the edges' heads (repeated pairs allowed).
        s: the source.
        t: the target.
    """
    found = min_steps(n, src, dst, s, t)
    return None if found is None else found[0]


def min_steps(
    n: int, src: np.ndarray, dst: np.ndarray, s: int, t: int
) -> tuple[np.ndarray, int] | None:
    """:func:`min_step_edges` and the fewest steps ``S`` from ``s`` to ``t``: ``(positions,
    S)``, ``None`` when ``t`` cannot be reached.

    >>> min_steps(4, np.array([0, 1, 0, 2]), np.array([1, 3, 2, 3]), 0, 3)
    (array([0, 1, 2, 3]), 2)
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    if s == t:
        return np.zeros(0, dtype=np.int64), 0
    if not len(src):
        return None
    ones = np.ones(len(src))
    fwd = csr_matrix((ones, (src, dst)), shape=(n, n))
    d_s = shortest_path(fwd, method="D", unweighted=True, indices=s)
    steps = d_s[t]
    if not np.isfinite(steps):
        return None
    bwd = csr_matrix((ones, (dst, src)), shape=(n, n))
    d_t = shortest_path(bwd, method="D", unweighted=True, indices=t)
    return np.flatnonzero(d_s[src] + 1.0 + d_t[dst] == steps), int(steps)


def reachable(n: int, src: np.ndarray, dst: np.ndarray, s: int) -> set[int]:
    """The nodes reachable from ``s`` along the edges ``(src[i], dst[i])``, ``s`` excluded
    (``networkx.descendants``'s set), from one breadth-first order of
    ``scipy.sparse.csgraph``.

    >>> sorted(reachable(5, np.array([0, 1, 3]), np.array([1, 2, 4]), 0))
    [1, 2]
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    if not len(src):
        return set()
    A = csr_matrix((np.ones(len(src)), (src, dst)), shape=(n, n))
    order = breadth_first_order(A, s, directed=True, return_predecessors=False)
    return set(order.tolist()) - {s}


def min_step_edges_after_removal(
    n: int,
    src: np.ndarray,
    dst: np.ndarray,
    s: int,
    t: int,
    at: np.ndarray,
    dead: np.ndarray,
) -> np.ndarray | None:
    """:func:`min_step_edges` of the edges not ``dead``, from an earlier answer: ``at`` the
    positions it gave before the removals, of paths of ``S`` steps. ``None`` when no path of
    ``S`` steps is left (the fewest steps grew: search the whole graph again).

    A path of the graph after the removals is one of the graph before, so the paths of
    ``S`` steps left are those along ``at`` that avoid the dead edges. Each edge of ``at``
    goes from ``d_s = k`` to ``d_s = k + 1``, so every path from ``s`` to ``t`` along them
    has ``S`` steps: :func:`min_steps` on those edges alone finds them all, and their
    edges are the whole graph's answer; when none is left, the whole graph's fewest steps grew.

    >>> src, dst = np.array([0, 1, 0, 2, 0, 4, 5]), np.array([1, 3, 2, 3, 4, 5, 3])
    >>> at, steps = min_steps(6, src, dst, 0, 3)
    >>> at.tolist(), steps
    ([0, 1, 2, 3], 2)
    >>> dead = np.zeros(7, dtype=bool)
    >>> dead[1] = True
    >>> min_step_edges_after_removal(6, src, dst, 0, 3, at, dead).tolist()
    [2, 3]
    >>> dead[3] = True  # no 2-step path is left (the 3-step one is not in ``at``)
    >>> min_step_edges_after_removal(6, src, dst, 0, 3, at, dead) is None
    True
    """
    kept = at[~dead[at]]
    found = min_steps(n, src[kept], dst[kept], s, t)
    return None if found is None else kept[found[0]]
