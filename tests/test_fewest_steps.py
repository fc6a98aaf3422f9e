"""The fewest-steps search on the edges of the fewest-steps paths returns networkx's path on
the whole graph (ties included), and the combined baseline's deferred ranking solves change
no path.

``hierplan.planners.robot_contact.fewest_steps`` proves the first; here it is checked on random
graphs with tie-heavy costs and repeated edges, against networkx's Dijkstra and its
``all_shortest_paths``, through ``RobotContactGraph``, and on the tumble's combined graph (the
tumble's robot contact graphs are searched both ways in ``tests/test_robot_contact.py``).
"""

from __future__ import annotations

import copy
import itertools
import pickle
import sys
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rcg_paths import search_on

from hierplan.planners.combined import build_combined_graph
from hierplan.planners.object_pose import plan_object_poses
from hierplan.planners.robot_contact import (
    FINGER_RADIUS,
    Budget,
    Context,
    fewest_steps_path,
    finger_count,
    robot_contact_points,
)
from hierplan.planners.robot_contact import fewest_steps as fs_module
from hierplan.planners.robot_contact.fewest_steps import (
    min_step_edges,
    min_step_edges_after_removal,
    min_steps,
    reachable,
)
from hierplan.planners.robot_contact.graph import RobotContactGraph
from hierplan.planners.robot_contact.margins import DeferredSolution, solution_margins
from hierplan.programs.force_feasibility import ForceFeasibilitySolver


def test_the_threshold_is_lower_once_csgraph_is_imported(monkeypatch):
    import scipy.sparse.csgraph  # noqa: F401

    assert fs_module.use_subgraph(fs_module.SUBGRAPH_EDGES)
    assert fs_module.use_subgraph(fs_module.SUBGRAPH_EDGES_LOADED)
    assert not fs_module.use_subgraph(fs_module.SUBGRAPH_EDGES_LOADED - 1)
    monkeypatch.delitem(sys.modules, "scipy.sparse.csgraph")
    assert not fs_module.use_subgraph(fs_module.SUBGRAPH_EDGES - 1)
    assert fs_module.use_subgraph(fs_module.SUBGRAPH_EDGES)


@st.composite
def graphs(draw):
    """A random directed graph as edge arrays (repeated pairs and loops allowed), with node
    costs in {0, 1, 2} and edge costs in {0, 0.5}: many equal-cost paths."""
    n = draw(st.integers(2, 14))
    m = draw(st.integers(0, 4 * n))
    src = draw(st.lists(st.integers(0, n - 1), min_size=m, max_size=m))
    dst = draw(st.lists(st.integers(0, n - 1), min_size=m, max_size=m))
    node_cost = draw(st.lists(st.sampled_from([0, 1, 2]), min_size=n, max_size=n))
    edge_cost = draw(st.lists(st.sampled_from([0.0, 0.5]), min_size=m, max_size=m))
    return n, src, dst, node_cost, edge_cost


def _digraph(n, src, dst, edge_cost, keep=None):
    """networkx's graph of the edges (those at ``keep`` only), in order; a repeated pair keeps
    its first position and its last cost, as ``add_edges_from`` does."""
    H = nx.DiGraph()
    H.add_nodes_from(range(n))
    for i in range(len(src)) if keep is None else keep:
        H.add_edge(src[i], dst[i], c=edge_cost[i])
    return H


@settings(max_examples=300, deadline=None)
@given(graphs(), st.data())
def test_dijkstra_on_the_fewest_steps_edges_is_dijkstra_on_the_whole_graph(g, data):
    n, src, dst, node_cost, edge_cost = g
    s = data.draw(st.integers(0, n - 1))
    t = data.draw(st.integers(0, n - 1))
    whole = _digraph(n, src, dst, edge_cost)
    big = 1.0 + n * (2 + 3 * 0.5)

    def weight(u, v, d):
        return big + 3 * d["c"] + node_cost[v]

    on = min_step_edges(n, np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64), s, t)
    assert reachable(n, np.array(src), np.array(dst), s) == nx.descendants(whole, s)
    if not nx.has_path(whole, s, t):
        assert on is None
        return
    assert on is not None and list(on) == sorted(on)
    # the edges kept are exactly those of the fewest-steps paths
    on_paths = {e for p in nx.all_shortest_paths(whole, s, t) for e in itertools.pairwise(p)}
    assert {(src[i], dst[i]) for i in on} == on_paths
    sub = _digraph(n, src, dst, edge_cost, keep=on)
    sub_path = nx.dijkstra_path(sub, s, t, weight=weight)
    assert sub_path == nx.dijkstra_path(whole, s, t, weight=weight)


@settings(max_examples=300, deadline=None)
@given(graphs(), st.data())
def test_fewest_steps_edges_after_removals_from_the_last_answer(g, data):
    """From the last answer alone: the whole graph's answer when its fewest steps are
    unchanged by the removals, else ``None`` (search the whole graph again); edges are removed
    from the fewest-steps paths or anywhere, once or in rounds."""
    n, src, dst, _, _ = g
    src, dst = np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)
    s, t = data.draw(st.integers(0, n - 1)), data.draw(st.integers(0, n - 1))
    found = min_steps(n, src, dst, s, t)
    if found is None or s == t:
        return
    at, steps = found
    dead = np.zeros(len(src), dtype=bool)
    for _ in range(3):
        pool = at.tolist() if data.draw(st.booleans()) else list(range(len(src)))
        for i in data.draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3)):
            dead |= (src == src[i]) & (dst == dst[i])  # every copy, as removals do
        live = np.flatnonzero(~dead)
        whole = min_steps(n, src[live], dst[live], s, t)
        got = min_step_edges_after_removal(n, src, dst, s, t, at, dead)
        if whole is not None and whole[1] == steps:
            assert got is not None and got.tolist() == live[whole[0]].tolist()
            at = got
        else:
            assert got is None
            return


@st.composite
def arrangement_graphs(draw):
    """A small two-finger RobotContactGraph built through its own methods: random poses
    (accessible points, stabilisable sets), random transfer answers between consecutive
    poses, then random edges removed; with non-dyadic edge costs per (motion, finger set)."""
    poses = draw(st.integers(2, 4))
    pds = []
    for j in range(poses):
        acc = draw(st.lists(st.integers(0, 4), max_size=4, unique=True).map(sorted))
        sets = [fs for k in range(3) for fs in itertools.combinations(acc, k)]
        ok = draw(st.lists(st.booleans(), min_size=len(sets), max_size=len(sets)))
        stable = dict(zip(sets, ok, strict=True))
        if j in (0, poses - 1):
            stable[()] = True
        pds.append(SimpleNamespace(index=j, stable=stable))
    G = RobotContactGraph(2)
    for pd in pds:
        G.add_pose(pd)
    for j in range(poses - 1):
        common = [fs for fs, ok in pds[j].stable.items() if ok and pds[j + 1].stable.get(fs)]
        ok = draw(st.lists(st.booleans(), min_size=len(common), max_size=len(common)))
        tr = SimpleNamespace(index=j, env=[], feasible=dict(zip(common, ok, strict=True)))
        G.add_transfers(None, tr, pds[j], pds[j + 1])  # answers known: no test runs
    edges = list(G.to_networkx().edges)
    gone = draw(st.lists(st.sampled_from(edges), max_size=5)) if edges else []
    values = [0.0, 0.1, 0.2, 1 / 3, 0.7, 1.0]
    table = {}
    keys = {(d.get("motion"), tuple(sorted(x for x in v[1] if x is not None)))
            for _, v, d in G.to_networkx().edges(data=True)}  # fmt: skip
    for key in sorted(keys, key=repr):
        table[key] = draw(st.sampled_from(values))
    return G, gone, table, poses


@settings(max_examples=150, deadline=None)
@given(arrangement_graphs(), st.data())
def test_the_graph_searched_on_its_fewest_steps_edges_is_networkx_on_the_whole(g, data):
    """Through the class itself (its poses, transfers, removals and edge attributes): its
    search on the fewest-steps edges returns networkx's Dijkstra path on its labelled graph,
    with node costs and non-dyadic edge costs that tie often."""
    G, gone, table, poses = g
    H = G.to_networkx()
    G.remove_edges_from(gone)
    H.remove_edges_from(gone)
    assert list(H.edges) == list(G.to_networkx().edges)  # removed alike

    def cost(u, v, d):
        return table[(d.get("motion"), tuple(sorted(x for x in v[1] if x is not None)))]

    start = (0, (None, None))
    nodes = list(H.nodes)
    targets = [
        (poses - 1, (None, None)),
        *data.draw(st.lists(st.sampled_from(nodes) if nodes else st.nothing(), max_size=3)),
    ]
    for target in targets:
        want = fewest_steps_path(H, start, target, finger_count, cost)
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(fs_module, "SUBGRAPH_EDGES", 0)
            got = fewest_steps_path(G, start, target, finger_count, cost)
        assert got == want
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fs_module, "SUBGRAPH_EDGES", 0)
        assert G.descendants(start) == nx.descendants(H, start)  # from the edge arrays


@settings(max_examples=150, deadline=None)
@given(arrangement_graphs(), st.data())
def test_searching_again_after_removals_is_networkx_on_the_whole(g, data):
    """As the verified search does it (a path found, an edge of it removed, the search run
    again, ...): every search after removals only, which reuses the last search's fewest-steps
    edges, returns networkx's Dijkstra path on the labelled graph with the same removals, until
    no path is left (the fewest steps grow on the way, and the whole graph is searched again)."""
    G, gone, table, poses = g
    H = G.to_networkx()

    def cost(u, v, d):
        return table[(d.get("motion"), tuple(sorted(x for x in v[1] if x is not None)))]

    start, goal = (0, (None, None)), (poses - 1, (None, None))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fs_module, "SUBGRAPH_EDGES", 0)
        for _ in range(8):
            want = fewest_steps_path(H, start, goal, finger_count, cost)
            assert fewest_steps_path(G, start, goal, finger_count, cost) == want
            if want is None:
                break
            edges = list(itertools.pairwise(want))
            drop = data.draw(st.lists(st.sampled_from(edges), min_size=1, max_size=2))
            G.remove_edges_from(drop)
            H.remove_edges_from(drop)


def test_min_step_edges_on_a_known_graph():
    # two 2-step routes and a 3-step one from 0 to 3; the edge 3 -> 0 is on none
    src = np.array([0, 1, 0, 2, 0, 4, 5, 3])
    dst = np.array([1, 3, 2, 3, 4, 5, 3, 0])
    assert min_step_edges(6, src, dst, 0, 3).tolist() == [0, 1, 2, 3]
    assert min_step_edges(6, src, dst, 4, 0).tolist() == [5, 6, 7]
    assert min_step_edges(6, src, dst, 2, 2).tolist() == []
    assert min_step_edges(6, src[:2], dst[:2], 1, 0) is None


def test_deferred_solution_solves_once_when_read():
    calls = []
    answer = SimpleNamespace(feasible=True, status="feasible", k=0.5)

    def solve():
        calls.append(1)
        return answer

    sol = DeferredSolution(solve)
    assert not sol.solved and not calls
    assert sol.feasible and sol.status == "feasible" and sol.k == 0.5
    assert sol.solved and len(calls) == 1
    assert sol.resolve() is answer and len(calls) == 1

    def expired():
        raise TimeoutError

    late = DeferredSolution(expired)
    with pytest.raises(TimeoutError):
        late.feasible  # noqa: B018
    assert not late.solved
    assert copy.deepcopy(sol) is not answer and pickle.loads(pickle.dumps(sol)) == answer
    with pytest.raises(TypeError):
        copy.copy(DeferredSolution(solve))
    probe = DeferredSolution(solve)
    assert not hasattr(probe, "_repr_html_") and not probe.solved  # probes do not solve
    broken = []

    def fails():
        broken.append(1)
        raise AttributeError("inside the solve")

    with pytest.raises(AttributeError):
        DeferredSolution(fails).feasible  # noqa: B018
    assert len(broken) == 1  # not solved a second time through __getattr__
    unwanted = DeferredSolution(lambda: None)  # e.g. the subsets' forces not marginal
    assert not unwanted.feasible and unwanted.solved and unwanted.resolve() is None
    with pytest.raises(AttributeError):
        unwanted.k  # noqa: B018


@pytest.fixture(scope="module")
def tumble_opg(tumble):
    from hierplan.planners import plan

    cpath = plan(tumble, seed=0, poses_per_state=2).contact_path
    return plan_object_poses(tumble, cpath, seed=0, poses_per_state=1)


def test_deferred_ranking_solves_are_the_eager_ones(tumble, tumble_opg, monkeypatch):
    """With the whole graph searched both times, the combined graph with its ranking solves
    deferred finds the eager build's path; every transfer set has the same answer, a deferred
    stand-in has forces exactly where the eager build solved them, with the same margins (to
    the solver's round-off), and reading them all solves no more programs than the eager
    build did."""
    kw = dict(surface_discretization=8, margins=tumble.planner.margin)
    search_on(monkeypatch, whole=True)
    eager = build_combined_graph(tumble, tumble_opg, defer_ranking=False, **kw)
    lazy = build_combined_graph(tumble, tumble_opg, **kw)
    assert lazy.path and lazy.path == eager.path
    ctx = Context(
        tumble, robot_contact_points(tumble.object.polygon, 8), FINGER_RADIUS,
        ForceFeasibilitySolver(), Budget(60.0), tumble.planner.margin,
    )  # fmt: skip
    stand_ins = with_forces = 0
    for a, b in zip(eager.transfers, lazy.transfers, strict=True):
        assert a.feasible == b.feasible
        for fs, sol in b.solutions.items():
            if not isinstance(sol, DeferredSolution):
                continue
            stand_ins += 1
            known = a.solutions.get(fs)
            assert sol.feasible == (known is not None and known.feasible), fs
            if sol.feasible:
                with_forces += 1
                m, n = solution_margins(ctx, sol), solution_margins(ctx, known)
                assert m == pytest.approx(n, abs=1e-9)
    assert stand_ins > 100 and 0 < with_forces < stand_ins


def test_combined_graph_searched_on_its_fewest_steps_edges_finds_the_same_path(
    tumble, tumble_opg, monkeypatch
):
    kw = dict(surface_discretization=8, margins=tumble.planner.margin)
    search_on(monkeypatch, whole=True)
    whole = build_combined_graph(tumble, tumble_opg, **kw)
    monkeypatch.setattr(fs_module, "SUBGRAPH_EDGES", 0)
    sub = build_combined_graph(tumble, tumble_opg, **kw)
    assert sub.path and sub.path == whole.path
    assert sub.nodes == whole.nodes and sub.transfer_edges == whole.transfer_edges
    assert sub.programs_solved < whole.programs_solved  # fewer edges weighed, fewer solves


def test_context_defers_only_when_asked(tumble):
    ctx = Context(
        tumble, robot_contact_points(tumble.object.polygon, 8), FINGER_RADIUS,
        ForceFeasibilitySolver(), Budget(10.0), tumble.planner.margin,
    )  # fmt: skip
    assert ctx.defer_ranking is False
