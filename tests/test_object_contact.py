"""The object-contact planner (paper IV-A): the graph grown from seeds, its pieces, the path,
and the outcomes that are not a path (no path, invalid start or goal, timeout)."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import networkx as nx
import numpy as np
import pytest
from conftest import MODELS

from hierplan.cli import main
from hierplan.collision import CollisionWorld
from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import FREE, PrincipalContact, state_contains, state_from_list, state_to_str
from hierplan.geometry import Feature
from hierplan.planners.object_contact import (
    OCGStatus,
    Piece,
    StateValidity,
    automatic_seeds,
    best_first_paths,
    free_intervals,
    pair_candidate_poses,
    penetration_depths,
    piece_contains,
    plan_object_contacts,
)
from hierplan.problem import loads_scenario
from hierplan.programs.geometric_validity import ValidityChecker, realizes


def pc(obstacle: str, a: str, b: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(a), Feature.parse(b))


def S(*pcs: PrincipalContact) -> frozenset[PrincipalContact]:
    return frozenset(pcs)


CORNER = S(pc("table", "e0", "e2"), pc("block", "e1", "e3"))


@pytest.fixture(scope="module")
def runs(tumble, shelf):
    """The four planner runs of the paper's scenarios, with and without the user's seeds."""
    return {
        (name, user): plan_object_contacts(sc, use_user_seeds=user)
        for (name, sc), user in itertools.product(
            (("tumble", tumble), ("shelf", shelf)), (True, False)
        )
    }


@pytest.fixture(scope="module")
def scenarios(tumble, shelf):
    return {"tumble": tumble, "shelf": shelf}


CASES = [(n, u) for n in ("tumble", "shelf") for u in (True, False)]


def case_id(c):
    return f"{c[0]}-{'user' if c[1] else 'auto'}-seeds"


# ------------------------------------------------------------------- the paper's scenarios


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_a_path_joins_the_detected_start_and_goal_states(runs, scenarios, case):
    r, sc = runs[case], scenarios[case[0]]
    assert r.status is OCGStatus.FOUND and r and r.reason == ""
    assert r.start_state == detect_contact_state(sc, sc.X_WO_start)
    assert r.goal_state == detect_contact_state(sc, sc.X_WO_goal)
    assert r.path[0] == r.start_state and r.path[-1] == r.goal_state
    assert len(set(r.path)) == len(r.path)
    assert [p.state for p in r.path_pieces] == r.path
    assert r.seed_source == ("user" if case[1] else "automatic")
    np.testing.assert_array_equal(r.witness[r.start_state], sc.X_WO_start)
    np.testing.assert_array_equal(r.witness[r.goal_state], sc.X_WO_goal)


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_every_path_state_is_realised_by_its_witness(runs, scenarios, case):
    r, sc = runs[case], scenarios[case[0]]
    world = CollisionWorld.from_scenario(sc)
    for state in r.path:
        X = r.witness[state]
        assert realizes(sc, world, state, X), state_to_str(state)
        assert world.penetration_depth(X) <= 1e-5
        assert detect_contact_state(sc, X) == state


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_consecutive_path_states_contain_one_another(runs, scenarios, case):
    r, sc = runs[case], scenarios[case[0]]
    poly, polys = sc.object.polygon, sc.obstacle_polygons
    free = free_intervals(sc)
    for a, b in itertools.pairwise(r.path):
        assert state_contains(a, b, poly, polys) or state_contains(b, a, poly, polys)
    for a, b in itertools.pairwise(r.path_pieces):
        assert piece_contains(a, b, sc, free) or piece_contains(b, a, sc, free)


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_graph_nodes_edges_and_counts_are_consistent(runs, scenarios, case):
    r, sc = runs[case], scenarios[case[0]]
    poly, polys = sc.object.polygon, sc.obstacle_polygons
    world = CollisionWorld.from_scenario(sc)
    assert 0 < r.states_valid <= r.states_generated
    # Every valid state found is in the graph (each one is contained by a grown seed).
    assert r.graph.number_of_nodes() == r.states_valid
    assert {p.state for p in r.piece_graph.nodes} == set(r.graph.nodes)
    for a, b in r.graph.edges:
        assert state_contains(a, b, poly, polys) or state_contains(b, a, poly, polys)
    for p in r.piece_graph.nodes:
        assert realizes(sc, world, p.state, r.piece_graph.nodes[p]["witness"]), str(p)
    # A piece edge always projects on a state edge.
    assert all(r.graph.has_edge(p.state, q.state) for p, q in r.piece_graph.edges)


def test_prehensile_flag_keeps_the_free_state_out_of_tumble_only(runs):
    for user in (True, False):
        assert FREE not in runs[("tumble", user)].graph
        assert FREE in runs[("shelf", user)].graph
        assert FREE in runs[("shelf", user)].path  # the grasp between shelf and table


def test_tumble_path_goes_over_the_block(runs, tumble):
    for user in (True, False):
        path = runs[("tumble", user)].path
        assert FREE not in path
        # States with the block only: the box is lifted over it.
        assert any(s and all(z.obstacle == "block" for z in s) for s in path)
        # The robust path: tip onto the right corner, lean on the block, lie on it, lean on its
        # far corner, lie down -- 9 states, none with a vertex-vertex contact.
        assert len(path) == 9
        assert not any(z.kind == "vertex-vertex" for s in path for z in s)
    bfs = plan_object_contacts(tumble, search="bfs")
    assert len(bfs.path) == 7 and bfs.search == "bfs" and bfs.transitions is None


def test_pieces_stop_the_shortcut_over_the_far_end_of_the_table(runs, tumble):
    r = runs[("tumble", True)]
    # On the paper's state graph, containment alone joins standing and lying through a corner
    # that touches the table anywhere, e.g. (table, v1, e2): three states.
    assert nx.shortest_path_length(r.graph, r.start_state, r.goal_state) == 2
    # The piece graph keeps the block between them.
    assert nx.shortest_path_length(r.piece_graph, r.start_piece, r.goal_piece) == 6
    free = free_intervals(tumble)
    stand = S(pc("table", "e0", "e2"))
    corner_far_right = S(pc("table", "v1", "v2"))  # v2 = (0.8, 0), right of the block
    left, right = Piece(stand, (1,)), Piece(stand, (0,))
    assert not piece_contains(left, Piece(corner_far_right, (None,)), tumble, free)
    assert piece_contains(right, Piece(corner_far_right, (None,)), tumble, free)


def test_paths_come_best_first_and_each_is_a_chain(runs, tumble):
    r = runs[("tumble", True)]
    poly, polys = tumble.object.polygon, tumble.obstacle_polygons
    pieces = list(itertools.islice(r.piece_paths(), 25))
    first = [[q.state for q in p] for p in pieces]
    assert first[0] == r.path
    assert len({tuple(p) for p in first}) == len(first) == 25
    costs = [sum(r.edge_cost(a, b) for a, b in itertools.pairwise(p)) for p in pieces]
    assert costs[0] == pytest.approx(r.path_cost)
    assert costs == sorted(costs)
    for p in first:
        assert p[0] == r.start_state and p[-1] == r.goal_state
        for a, b in itertools.pairwise(p):
            assert state_contains(a, b, poly, polys) or state_contains(b, a, poly, polys)
    # The paper's BFS: fewest transitions first.
    bfs = plan_object_contacts(tumble, search="bfs")
    lengths = [len(p) for p in itertools.islice(bfs.paths(), 25)]
    assert lengths == sorted(lengths) and lengths[0] == len(bfs.path)


def test_paths_avoid_what_the_caller_bans_as_it_goes(runs):
    r = runs[("tumble", True)]
    banned: set = set()
    pairs: set = set()
    it = r.paths(banned, pairs)
    first = next(it)
    banned.add(tuple(first[:3]))  # e.g. an object-pose graph stuck after state 2
    pairs.add(frozenset(first[4:6]))
    rest = list(itertools.islice(it, 20))
    assert len(rest) == 20 and first not in rest
    for p in rest:
        assert tuple(p[:3]) != tuple(first[:3])
        assert frozenset(first[4:6]) not in {frozenset(e) for e in itertools.pairwise(p)}


def _states_along(scenario, world, conn, spacing=5e-4):
    """Contact states and penetration depths along a connection, every ``spacing`` of travel."""
    R = float(np.max(np.hypot(*scenario.object.polygon.vertices.T)))
    out = []
    for prim in conn.primitives:
        X0, X1 = np.asarray(prim.X0), np.asarray(prim.X1)
        travel = float(np.hypot(*(X1[:2] - X0[:2]))) + R * abs(X1[2] - X0[2])
        if prim.type == "rotation":  # every vertex stays within |X0 - pivot| + R of the pivot
            travel = abs(X1[2] - X0[2]) * (float(np.hypot(*(X0[:2] - prim.pivot_W))) + R)
        n = max(2, math.ceil(travel / spacing) + 1)
        for X in prim.poses(np.linspace(0.0, 1.0, n)):
            out.append((detect_contact_state(scenario, X), world.penetration_depth(X)))
    return out


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_robust_path_transitions_are_witnessed_motions(runs, scenarios, name):
    r, sc = runs[(name, True)], scenarios[name]
    world = CollisionWorld.from_scenario(sc)
    assert r.search == "robust" and len(r.path_transitions) == len(r.path) - 1
    for k, conn in enumerate(r.path_transitions):
        assert conn is not None, f"edge {k} has no witness"
        a, b = r.path[k], r.path[k + 1]
        assert realizes(sc, world, a, conn.primitives[0].X0)
        assert realizes(sc, world, b, conn.primitives[-1].X1)
        # re-checked independently: one switch from state a to state b, no penetration
        along = _states_along(sc, world, conn)
        states = [s for s, _ in along]
        assert max(d for _, d in along) <= 1e-5
        switches = [i for i in range(1, len(states)) if states[i] != states[i - 1]]
        assert len(switches) == 1 and states[0] == a and states[-1] == b


def test_fewest_transitions_use_transitions_no_motion_realises(runs, tumble):
    r = runs[("tumble", True)]
    bfs = plan_object_contacts(tumble, search="bfs")
    edges = list(itertools.pairwise(bfs.path_pieces))
    missing = [(p.state, q.state) for p, q in edges if r.transitions.find(p, q) is None]
    # From the corner of table and block straight to the box's side on the block's corner:
    # the table contact must break and the block contact shrink at once, which no single
    # primitive does.
    assert (CORNER, S(pc("block", "e1", "v3"))) in missing
    # The robust path is the cheapest under its costs, so no dearer than the BFS path there.
    assert r.path_cost <= sum(r.edge_cost(p, q) for p, q in edges)
    assert r.path_cost < len(bfs.path) - 1 + 10.0


def test_best_first_paths_on_a_toy_graph():
    G = nx.Graph([("s", "a"), ("a", "g"), ("s", "b"), ("b", "c"), ("c", "g"), ("b", "g")])
    G.add_edge("s", "c")
    true = {frozenset(e): 1.0 for e in G.edges}
    true[frozenset(("a", "g"))] = 5.0  # dearer than it looks
    true[frozenset(("b", "g"))] = math.inf  # no such edge after all
    called: list[frozenset] = []

    def cost(u, v):
        called.append(frozenset((u, v)))
        return true[frozenset((u, v))]

    got = list(best_first_paths(G, "s", "g", lambda u, v: 1.0, cost, order=str))
    expected = sorted(
        (sum(true[frozenset(e)] for e in itertools.pairwise(p)), p)
        for p in nx.all_simple_paths(G, "s", "g")
        if frozenset(("b", "g")) not in {frozenset(e) for e in itertools.pairwise(p)}
    )
    assert [c for _, c in got] == [c for c, _ in expected]  # every finite path, cheapest first
    assert sorted(map(tuple, (p for p, _ in got))) == sorted(tuple(p) for _, p in expected)
    assert got[0] == (["s", "c", "g"], 2.0)
    # lazily: the first path needs the true cost of few edges, each at most once per push
    first = best_first_paths(G, "s", "g", lambda u, v: 1.0, cost, order=str)
    called.clear()
    next(first)
    assert set(called) < set(true)
    banned = best_first_paths(
        G, "s", "g", lambda u, v: 1.0, cost, banned=lambda p: p[:2] == ("s", "c"), order=str
    )
    assert all(p[:2] != ["s", "c"] for p, _ in banned)
    assert list(best_first_paths(G, "s", "x", lambda u, v: 1.0)) == []
    # edges hidden as the iteration goes: later paths never use them, earlier ones stay given
    bans: set[frozenset] = set()
    it = best_first_paths(
        G,
        "s",
        "g",
        lambda u, v: 1.0,
        cost,
        order=str,
        hidden=lambda u, v: frozenset((u, v)) in bans,
        bans=lambda: len(bans),
    )
    p0, _ = next(it)
    bans.add(frozenset(p0[:2]))  # its first edge
    rest = [p for p, _ in it]
    assert rest and all(frozenset(p[:2]) not in bans for p in rest)
    assert p0 not in rest
    assert {tuple(p) for p in rest} == {
        tuple(p) for _, p in expected if p[:2] != p0[:2] and p != p0
    }


def test_equal_seeds_give_equal_graphs(tumble):
    a = plan_object_contacts(tumble, seed=11)
    b = plan_object_contacts(tumble, seed=11)
    assert a.to_json()["states"] == b.to_json()["states"]
    assert a.to_json()["edges"] == b.to_json()["edges"]
    assert a.path == b.path
    c = plan_object_contacts(tumble, seed=12)
    assert c and set(c.graph.nodes) == set(a.graph.nodes)
    # Witnesses are random draws: another seed moves them.
    assert any(not np.allclose(a.witness[s], c.witness[s]) for s in a.graph.nodes if len(s) == 1)


def test_automatic_seeds_are_maximal_valid_states(tumble):
    v = StateValidity(tumble, ValidityChecker(tumble), np.random.default_rng(0))
    search = automatic_seeds(v)
    poly, polys = tumble.object.polygon, tumble.obstacle_polygons
    assert CORNER in search.seeds
    assert S(pc("table", "v1", "e2"), pc("block", "e1", "v3")) not in search.seeds  # in CORNER
    for a, b in itertools.permutations(search.seeds, 2):
        assert not state_contains(a, b, poly, polys)
    assert all(v.is_valid(s) for s in search.seeds)
    for k in search.tested:
        assert search.valid[k] <= search.tested[k] <= search.candidates[k]
    # 2 obstacles x 8 object features x 8 obstacle features single PCs; no triples.
    assert search.candidates[1] == 128 and search.tested.get(3, 0) == 0


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_batched_state_screen_gives_the_witnesses_of_one_check_per_pose(
    scenarios, monkeypatch, name
):
    """The witnesses of the automatic seeds' states (every single-PC state and the pairs they
    grow) are those found when every candidate is confirmed by ``realizes`` alone: the
    batched contact states only skip calls that would fail."""
    sc = scenarios[name]
    import hierplan.planners.object_contact.validity as validity_module

    calls = {"fast": 0, "slow": 0}
    run = ["fast"]

    def counted(*args, **kwargs):
        calls[run[0]] += 1
        return realizes(*args, **kwargs)

    monkeypatch.setattr(validity_module, "realizes", counted)
    fast = StateValidity(sc, ValidityChecker(sc), np.random.default_rng(3))
    automatic_seeds(fast)
    run[0] = "slow"
    slow = StateValidity(sc, ValidityChecker(sc), np.random.default_rng(3))
    # every candidate passes the screen: realizes alone decides
    monkeypatch.setattr(slow._oracle, "codes", lambda X: np.full(len(X), -1))
    monkeypatch.setattr(slow._oracle, "state_id", lambda state: -1)
    automatic_seeds(slow)
    assert list(fast.memo) == list(slow.memo)
    for state, pieces in slow.memo.items():
        assert list(fast.memo[state]) == list(pieces)
        for piece, X in pieces.items():
            np.testing.assert_array_equal(fast.memo[state][piece], X)
    witnesses = sum(map(len, slow.memo.values()))
    assert witnesses > 20
    # screened, every call confirms a witness; unscreened, many fail first
    assert calls["fast"] <= witnesses < calls["slow"]


def test_an_invalid_user_seed_is_discarded_and_more_seeds_are_found(tumble):
    bad = S(pc("table", "e0", "e2"), pc("block", "e0", "e2"))  # two heights at once
    r = plan_object_contacts(dataclasses.replace(tumble, seeds=(bad,)))
    assert r and bad not in r.graph
    # The bad seed grows nothing that joins start and goal, so automatic seeds follow.
    assert r.seed_source == "user+automatic"


# -------------------------------------------------------------------------- pair witnesses


def test_constructive_pair_witness_matches_known_poses(tumble):
    v = StateValidity(tumble, ValidityChecker(tumble), np.random.default_rng(0))
    (X,) = v.pieces(CORNER).values()
    np.testing.assert_allclose(X, [0.125, 0.10, 0.0], atol=1e-12)
    tilted = S(pc("table", "v0", "e2"), pc("block", "v1", "v3"))
    (X,) = v.pieces(tilted).values()
    assert X[2] == pytest.approx(math.asin(0.04 / 0.16), abs=1e-12)
    assert not v.pieces(S(pc("table", "e0", "e2"), pc("block", "e0", "e2")))
    assert v.programs_solved == 0  # no IPOPT for these


def test_parallel_loci_are_solved_exactly(shelf):
    # The box's bottom edge on the shelf's front corner and on the upper board's top-right corner:
    # both loci move along the same rotating direction, so theta puts e0 along the line through
    # the two corners.
    state = S(pc("shelf", "e0", "v2"), pc("upper", "e0", "v2"))
    X, exact = pair_candidate_poses(shelf, *sorted(state))
    assert exact and len(X) > 0
    q1 = shelf.obstacle("shelf").polygon.vertices[2]
    q2 = shelf.obstacle("upper").polygon.vertices[2]
    d = (q2 - q1) / np.hypot(*(q2 - q1))
    for th in X[:, 2]:
        assert abs(np.cos(th) * d[1] - np.sin(th) * d[0]) < 1e-12
    v = StateValidity(shelf, ValidityChecker(shelf), np.random.default_rng(0))
    assert v.is_valid(state) and v.programs_solved == 0


def test_vectorised_penetration_matches_pymunk(tumble):
    rng = np.random.default_rng(5)
    world = CollisionWorld.from_scenario(tumble)
    X = np.column_stack(
        [rng.uniform(-0.2, 0.5, 400), rng.uniform(-0.15, 0.25, 400), rng.uniform(-4, 4, 400)]
    )
    ours = penetration_depths(tumble, X)
    theirs = np.array([world.penetration_depth(x) for x in X])
    assert np.sum(theirs > 1e-3) > 50 and np.sum(theirs == 0) > 50  # both kinds of pose occur
    np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_free_intervals_of_the_tumble_edges(tumble):
    free = free_intervals(tumble)
    tol = tumble.planner.contact_tolerance
    # Table top e2 runs from (0.8, 0) to (-0.4, 0); the block covers x in [0.205, 0.305].
    (a, b) = free.of("table", 2)
    assert a == pytest.approx((0.0, 0.495 - tol)) and b == pytest.approx((0.595 + tol, 1.2))
    assert free.of("block", 0) == ()  # the block's bottom lies on the table
    ((lo, hi),) = free.of("block", 1)  # the right face, from its foot on the table up
    assert (lo, hi) == pytest.approx((tol, 0.04))
    ((lo, hi),) = free.of("table", 0)  # nothing touches the table's underside
    assert (lo, hi) == pytest.approx((0.0, 1.2))


# ------------------------------------------------------------------ outcomes without a path

TWO_TABLES = """
name: two-tables
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
  mass: 1.0
obstacles:
  - name: left
    vertices: [[-0.6, -0.05], [-0.2, -0.05], [-0.2, 0.0], [-0.6, 0.0]]
    friction: 0.5
  - name: right
    vertices: [[0.2, -0.05], [0.6, -0.05], [0.6, 0.0], [0.2, 0.0]]
    friction: 0.5
robot: {fingers: 2, friction: 0.8, max_force: 10.0}
start: [-0.4, 0.05, 0.0]
goal: [0.4, 0.05, 0.0]
planner: {prehensile: PREHENSILE}
"""


def two_tables(prehensile: bool, **changes):
    text = TWO_TABLES.replace("PREHENSILE", str(prehensile).lower())
    for key, value in changes.items():
        text = text.replace(f"{key}: [", f"{key}: {value} #[")
    return loads_scenario(text, check_physics=False)


def test_goal_on_a_separate_table_without_grasps_has_no_path():
    r = plan_object_contacts(two_tables(False))
    assert r.status is OCGStatus.NO_PATH and not r and r.path == []
    assert "not connected" in r.reason and "prehensile is false" in r.reason
    assert r.seed_source == "automatic" and r.seed_search is not None
    assert list(r.paths()) == []
    # Each table's states form their own component.
    comps = list(nx.connected_components(r.graph))
    assert len(comps) == 2
    assert all(len({z.obstacle for s in c for z in s}) == 1 for c in comps)


def test_the_same_tables_with_grasps_pass_through_the_free_state():
    r = plan_object_contacts(two_tables(True))
    assert r and r.path == [r.start_state, FREE, r.goal_state]


def test_a_penetrating_start_is_an_invalid_start():
    r = plan_object_contacts(two_tables(False, start="[-0.4, 0.03, 0.0]"))
    assert r.status is OCGStatus.INVALID_START and not r
    assert "penetrates" in r.reason and r.states_generated == 0


def test_a_floating_goal_without_grasps_is_an_invalid_goal():
    r = plan_object_contacts(two_tables(False, goal="[0.0, 0.3, 0.0]"))
    assert r.status is OCGStatus.INVALID_GOAL and "touches nothing" in r.reason


def test_a_time_limit_returns_a_timeout_result(tumble):
    r = plan_object_contacts(tumble, time_limit_s=0.0)
    assert r.status is OCGStatus.TIMEOUT and not r
    assert "time limit" in r.reason and r.path == []
    assert r.states_valid <= r.states_generated


# ----------------------------------------------------------------------------- command line


def test_ocg_command_writes_the_graph_and_the_figure(tmp_path, capsys, tumble):
    out = tmp_path / "out"
    assert main(["ocg", str(MODELS / "tumble.yaml"), "--out", str(out), "--dpi", "60"]) == 0
    text = capsys.readouterr().out
    assert "tumble: found" in text and "path: 9 states" in text
    doc = json.loads((out / "ocg.json").read_text())
    assert doc["status"] == "found" and doc["seed_source"] == "user" and doc["user_seeds"]
    states = {s["id"]: s for s in doc["states"]}
    world = CollisionWorld.from_scenario(tumble)
    path = [state_from_list(states[i]["pcs"]) for i in doc["path"]]
    assert [state_to_str(s) for s in path] == doc["path_text"]
    assert path[0] == detect_contact_state(tumble, tumble.X_WO_start)
    for i in doc["path"]:
        s = states[i]
        assert realizes(tumble, world, state_from_list(s["pcs"]), np.array(s["witness"]))
    assert doc["counts"]["states"] == len(doc["states"]) == doc["counts"]["states_valid"]
    assert all(a in states and b in states for a, b in doc["edges"])
    assert (out / "ocg_path.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ocg_command_without_a_path_exits_1_and_still_writes_the_json(tmp_path, capsys):
    src = tmp_path / "two-tables.yaml"
    src.write_text(TWO_TABLES.replace("PREHENSILE", "false"))
    out = tmp_path / "out"
    assert main(["ocg", str(src), "--out", str(out), "--no-seeds", "--seed", "3"]) == 1
    assert "no_path" in capsys.readouterr().out
    doc = json.loads((out / "ocg.json").read_text())
    assert doc["status"] == "no_path" and doc["path"] == [] and doc["random_seed"] == 3
    assert not (out / "ocg_path.png").exists()
    assert main(["ocg", str(src), "--out", str(out), "--seed", "-1"]) == 2
