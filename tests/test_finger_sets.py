"""The finger-set robot contact graph (three fingers and more), against the graph of ordered
arrangements it replaces: same states up to the order of the fingers, the same fewest steps and
the same or a better cost, arrangement paths that are paths of the arrangement graph, and valid
plans with three and four fingers."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import networkx as nx
import pytest
from rcg_paths import built_graph, tumble_path

import hierplan
from hierplan.planners.robot_contact import (
    RobotContactStatus,
    plan_robot_contacts,
    step_cost,
    verified_path,
)
from hierplan.planners.robot_contact.sets import FingerSetGraph, arrangement_path, set_of
from hierplan.scenario import Margins, Scenario

MARGINS = [Margins.none(), Margins(0.2, 0.2, 0.05, 1)]


def _with_fingers(sc: Scenario, n: int) -> Scenario:
    return replace(sc, robot=replace(sc.robot, fingers=n))


def _cost(ctx, pds, transfers, path, top: int) -> float:
    """The search's cost of a path beyond its steps: ``(top + 1)`` shortfall plus fingers of
    every state after the first."""
    cost = None if ctx.margins.is_none else step_cost(ctx, pds, transfers)
    total = 0.0
    for u, v in itertools.pairwise(path):
        d = {"kind": "transit"} if u[0] == v[0] else {"kind": "transfer", "motion": u[0]}
        total += len(set_of(v[1])) + (0.0 if cost is None else (top + 1) * cost(u, v, d))
    return total


def test_arrangement_path_keeps_slots_and_places_in_free_ones():
    path = [(0, ()), (0, (3,)), (0, (3, 5, 8)), (1, (3, 5, 8)), (1, (5,)), (1, (1, 5, 9)), (1, ())]
    got = arrangement_path(path, 3)
    assert [c for _, c in got] == [
        (None, None, None),
        (3, None, None),
        (3, 5, 8),
        (3, 5, 8),
        (None, 5, None),
        (1, 5, 9),
        (None, None, None),
    ]
    with pytest.raises(ValueError, match="not a transit"):
        arrangement_path([(0, (1, 2)), (0, (3, 4))], 3)  # four points on three fingers


@pytest.mark.parametrize("margins", MARGINS, ids=["none", "margins"])
@pytest.mark.parametrize("fingers, count", [(3, 6), (3, 8), (4, 5)])
def test_set_search_matches_thebuilt_graph(tumble, margins, fingers, count):
    """On small instances the stage's finger-set search finds a path with the fewest steps of
    the full arrangement graph and the same cost (or less), its arrangement path is a path of
    that graph, and the states it reaches are the arrangement graph's reachable states up to
    the order of the fingers; the arrangement graph has ``n! / (n - k)!`` nodes per set of
    ``k`` fingers."""
    sc = _with_fingers(tumble, fingers)
    poses, motions = tumble_path(sc, 3)
    ctx, C, pds, transfers = built_graph(sc, poses, motions, count, margins)
    n = fingers
    start, goal = (0, (None,) * n), (len(poses) - 1, (None,) * n)
    want = verified_path(ctx, C, start, goal, pds, transfers)
    assert want is not None
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=count, margins=margins)
    assert r and r.margins == margins
    G = r.rcg
    assert isinstance(G, FingerSetGraph)
    got = r.path
    assert len(got) == len(want)
    top = max(len(fs) for pd in pds for fs, ok in pd.stable.items() if ok)
    c_want = _cost(ctx, pds, transfers, want, top)
    sets_got = [(j, set_of(c)) for j, c in got]
    c_got = sum(G.succ[u][v]["weight"] - G.big for u, v in itertools.pairwise(sets_got))
    assert c_got == pytest.approx(c_want, abs=1e-6) or c_got < c_want
    assert all(C.has_edge(u, v) for u, v in itertools.pairwise(got))
    sets = {(j, set_of(c)) for j, c in C.labels()}
    assert C.number_of_nodes() == sum(math.perm(n, len(fs)) for _, fs in sets)
    reach = {(j, set_of(c)) for j, c in C.descendants(start)}
    assert {(j, set_of(c)) for j, c in G.descendants(start)} == reach
    assert G.farthest_pose(start) == C.farthest_pose(start) == len(poses) - 1


def test_set_graph_transits_and_transfers_follow_the_rules(tumble):
    """Every transit the finger-set graph generates joins two stabilisable sets whose union
    fits on the fingers, every transfer keeps the set and passes the transfer test; the
    states are those of the full classification."""
    sc = _with_fingers(tumble, 3)
    poses, motions = tumble_path(sc, 2)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=6, margins=Margins.none())
    assert r
    G = r.rcg
    start = (0, (None,) * 3)
    G.descendants(start)  # grows the whole reachable graph
    ctx, C, pds, transfers = built_graph(sc, poses, motions, 6, Margins.none())
    H = G.to_networkx()
    for u, v, d in H.edges(data=True):
        a, b = set_of(u[1]), set_of(v[1])
        if d["kind"] == "transit":
            assert u[0] == v[0] and a != b and len(set(a) | set(b)) <= 3
            assert pds[v[0]].stable[b]
        else:
            assert v[0] == u[0] + 1 and a == b and d["motion"] == u[0]
            assert transfers[u[0]].feasible[a]
    arr = C.to_networkx()
    reach = C.descendants((0, (None,) * 3)) | {(0, (None,) * 3)}
    want = {(u[0], set_of(u[1]), v[0], set_of(v[1])) for u, v in arr.edges if u in reach}
    got = {(u[0], set_of(u[1]), v[0], set_of(v[1])) for u, v in H.edges}
    assert got == want


@pytest.mark.parametrize("fingers", [3, 4])
def test_more_fingers_plan_and_validate(tumble, fingers):
    """The tumble with three and four fingers (discretization 12): planned, each state on at
    most that many fingers, no point shared, valid for the independent checker."""
    sc = _with_fingers(tumble, fingers)
    r = hierplan.plan(sc)
    assert r, r.reason
    for st in r.robot_contact.steps:
        pts = [f.point for f in st.fingers if f is not None]
        assert len(st.fingers) == fingers and len(pts) == len(set(pts))
    assert hierplan.check(sc, r)


@pytest.mark.parametrize("margins", MARGINS, ids=["none", "margins"])
def test_heuristic_is_consistent_so_astar_finds_the_least_weight(tumble, margins):
    """Over the whole grown graph of a longer turn (points lost to the pivot's contact on
    the way), the A* heuristic is zero at the goal and never drops by more than an edge's
    weight: consistent, hence a lower bound, and the path found weighs what Dijkstra's does."""
    sc = _with_fingers(tumble, 3)
    poses, motions = tumble_path(sc, 8)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=margins)
    assert r
    G = r.rcg
    source, goal = (0, ()), (G.last, ())
    G.descendants((0, (None,) * 3))
    assert G.heuristic(goal, goal) == 0.0
    lost = set()
    for (j, fs), succ in list(G.succ.items()):
        for v, d in succ.items():
            assert G.heuristic((j, fs), goal) <= d["weight"] + G.heuristic(v, goal) + 1e-6
        lost |= {p for p in fs if not all(pd.accessible[p] for pd in G.pds[j:])}
    assert lost  # some states hold points a later pose makes inaccessible
    H = nx.DiGraph((u, v, {"weight": d["weight"]}) for u, s in G.succ.items() for v, d in s.items())
    sets = [(j, set_of(c)) for j, c in r.path]
    weight = sum(G.succ[u][v]["weight"] for u, v in itertools.pairwise(sets))
    assert weight == pytest.approx(nx.dijkstra_path_length(H, source, goal), rel=1e-12)


def test_three_fingers_fail_with_the_arrangement_graphs_answers(tumble):
    """With 1 N fingers no set of three starts the rotation: NO_PATH naming the first motion,
    and the backtracking's questions (farthest pose reached, whether any set makes the motion)
    answered as the arrangement graph answers them; an unstable start and no time left are
    results too."""
    weak = _with_fingers(replace(tumble, robot=replace(tumble.robot, max_force=1.0)), 3)
    poses, motions = tumble_path(weak, 4)
    r = plan_robot_contacts(weak, poses, motions, surface_discretization=8)
    assert r.status is RobotContactStatus.NO_PATH and r.steps == []
    assert "no transfer from pose 0" in r.reason and "rotation" in r.reason
    _, C, _, transfers = built_graph(weak, poses, motions, 8, r.margins)
    start = (0, (None,) * 3)
    G = r.rcg
    assert start in G and (0, (None, 99, None)) not in G
    assert G.farthest_pose(start) == C.farthest_pose(start) == 0
    assert G.has_transfer(0, 1) == C.has_transfer(0, 1)
    assert G.transfers[0].feasible == transfers[0].feasible
    sc = _with_fingers(tumble, 3)
    poses, motions = tumble_path(sc, 4)
    r = plan_robot_contacts(sc, poses[1:], motions[1:], surface_discretization=8)
    assert r.status is RobotContactStatus.NO_PATH and "start pose" in r.reason
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, time_limit_s=0.0)
    assert r.status is RobotContactStatus.TIMEOUT
