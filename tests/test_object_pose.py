"""Tests of the object-pose planner (paper IV-B): hand-made contact paths on the paper's scenarios,
every returned motion re-checked independently of the planner's own checks."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.contacts import FREE, ContactState, PrincipalContact
from hierplan.geometry import ConvexPolygon, Feature, rotate_pose_about, wrap_angle
from hierplan.planners.object_pose import (
    UNSTABLE_POSE_COST_M,
    MotionChecker,
    OPGStatus,
    Primitive,
    StateOracle,
    Transitions,
    family_pose,
    motion_key,
    pc_gaps,
    plan_object_poses,
    primitive_key,
    support_costs,
)
from hierplan.programs.force_feasibility import (
    build_stabilization_program,
    environment_force_contacts,
    solve,
)
from hierplan.programs.geometric_validity import ValidityChecker, sample_pc_pose
from hierplan.scenario import Obstacle, Scenario

SPACING = 5e-4  # independent re-check: one state detection per 0.5 mm of vertex travel


def pc(obstacle: str, a: str, b: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(a), Feature.parse(b))


def S(*pcs: PrincipalContact) -> ContactState:
    return frozenset(pcs)


# The paper's Fig. 9: stand -> tilt on v1 -> lean on the block -> balance on its corner -> lie on
# it -> tip over its far corner -> touch the table with v2 -> leave the block -> lie on the table.
TUMBLE_PATH = [
    S(pc("table", "e0", "e2")),
    S(pc("table", "v1", "e2")),
    S(pc("table", "v1", "e2"), pc("block", "e1", "v3")),
    S(pc("block", "e1", "v3")),
    S(pc("block", "e1", "e2")),
    S(pc("block", "e1", "v2")),
    S(pc("block", "e1", "v2"), pc("table", "v2", "e2")),
    S(pc("table", "v2", "e2")),
    S(pc("table", "e1", "e2")),
]
# The paper's Fig. 10: against the wall on the shelf -> slid away from the wall -> grasped and
# free -> on the table.
SHELF_PATH = [
    S(pc("shelf", "e0", "e2"), pc("wall", "e3", "e1")),
    S(pc("shelf", "e0", "e2")),
    FREE,
    S(pc("table", "e0", "e2")),
]


def _travel(m, verts: np.ndarray) -> float:  # noqa: ANN001
    if m.type == "rotation":
        V = ConvexPolygon(verts).at(m.X_start)
        return abs(m.dtheta) * float(np.max(np.hypot(*(V - m.pivot_W).T)))
    d = np.asarray(m.X_end) - np.asarray(m.X_start)
    return float(np.hypot(d[0], d[1])) + float(np.max(np.hypot(*verts.T))) * abs(float(d[2]))


def sat_depth(A: np.ndarray, B: np.ndarray) -> float:
    """Exact penetration depth of two convex ccw polygons by the separating-axis theorem."""
    depth = math.inf
    for P in (A, B):
        e = np.roll(P, -1, axis=0) - P
        for n in np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]:
            a, b = A @ n, B @ n
            depth = min(depth, min(a.max(), b.max()) - max(a.min(), b.min()))
    return max(depth, 0.0)


def penetration(scenario: Scenario, world: CollisionWorld, X: np.ndarray) -> float:
    """The collision core's depth, confirmed by an exact separating-axis depth when it reports
    a penetration (pymunk reports a spurious depth for polygons touching at two vertices)."""
    depth = world.penetration_depth(X)
    if depth <= PENETRATION_TOLERANCE:
        return depth
    V = scenario.object.polygon.at(X)
    return max(sat_depth(V, o.polygon.vertices) for o in scenario.obstacles)


def check_pose_path(scenario: Scenario, result, contact_path) -> None:  # noqa: ANN001
    """Independent check of a returned pose path (collision core + contact detection only)."""
    world = CollisionWorld.from_scenario(scenario)
    verts = scenario.object.polygon.vertices
    path, motions = result.path, result.motions
    assert len(path) >= 2 and len(motions) == len(path) - 1
    assert np.allclose(path[0].pose, scenario.X_WO_start, atol=1e-12)
    end = path[-1].pose
    assert np.allclose(end[:2], scenario.X_WO_goal[:2], atol=1e-6)
    assert abs(float(wrap_angle(end[2] - scenario.X_WO_goal[2]))) < 1e-6
    # The states follow the contact path exactly, in order.
    seq = [path[0].state]
    for n in path[1:]:
        if n.state != seq[-1]:
            seq.append(n.state)
    assert seq == list(contact_path)
    for node in path:
        assert penetration(scenario, world, node.pose) <= PENETRATION_TOLERANCE
        assert detect_contact_state(scenario, node.pose) == node.state
    for j, m in enumerate(motions):
        a, b = path[j], path[j + 1]
        assert np.allclose(m.X_start, a.pose, atol=1e-12)
        assert np.allclose(m.X_end, b.pose, atol=1e-9)
        assert m.extra["state_start"] == a.state and m.extra["state_end"] == b.state
        if m.type == "translation":
            assert m.X_start[2] == m.X_end[2]
        elif m.type == "rotation":
            cps = environment_contact_points(scenario, m.X_start, a.state)
            assert min(float(np.hypot(*(cp.p_W - m.pivot_W))) for cp in cps) <= 1e-9
            assert abs(m.dtheta) > 0
        else:
            assert m.type == "prehensile"
            assert a.state == FREE and b.state == FREE
        # Non-penetrating and in the claimed states at fine sampling.
        n = max(1, math.ceil(_travel(m, verts) / SPACING))
        states = []
        for s in np.linspace(0.0, 1.0, n + 1):
            X = m.pose_at(float(s))
            assert penetration(scenario, world, X) <= PENETRATION_TOLERANCE, (j, s)
            states.append(detect_contact_state(scenario, X))
        switch = [k for k in range(1, len(states)) if states[k] != states[k - 1]]
        if a.state == b.state:
            assert not switch and states[0] == a.state, j
        else:
            assert len(switch) == 1 and states[0] == a.state and states[-1] == b.state, j
        # One mode per environment contact point at the start.
        cps = environment_contact_points(scenario, m.X_start, a.state)
        assert len(m.extra["contact_points"]) == len(cps) == len(m.extra["modes"])
        for cp, mode in zip(m.extra["contact_points"], m.extra["modes"], strict=True):
            assert mode in ("sticking", "sliding", "breaking", "making")
            if mode == "making":
                assert float(pc_gaps(scenario, cp.pc, m.X_start)[0]) > 0.0
            elif m.contact_mode(cp) is None:
                # A vertex at an obstacle corner leaving one face along the other.
                assert mode == "breaking" and cp.pc.kind == "vertex-vertex"
            else:
                assert m.contact_mode(cp) == mode


@pytest.fixture(scope="module")
def results(tumble: Scenario, shelf: Scenario):  # noqa: ANN201
    cache: dict[tuple[str, int], object] = {}
    checkers = {"tumble": ValidityChecker(tumble), "shelf": ValidityChecker(shelf)}
    scenarios = {"tumble": (tumble, TUMBLE_PATH), "shelf": (shelf, SHELF_PATH)}

    def get(name: str, k: int, seed: int = 0):  # noqa: ANN202
        key = (name, k, seed)
        if key not in cache:
            sc, path = scenarios[name]
            cache[key] = plan_object_poses(
                sc, path, seed=seed, poses_per_state=k, checker=checkers[name]
            )
        return cache[key]

    return get


@pytest.mark.parametrize("name", ["tumble", "shelf"])
@pytest.mark.parametrize("k", [5, 10, 15])
def test_pose_paths_check_independently(results, tumble, shelf, name: str, k: int) -> None:  # noqa: ANN001
    res = results(name, k)
    sc, path = (tumble, TUMBLE_PATH) if name == "tumble" else (shelf, SHELF_PATH)
    assert res.status is OPGStatus.FOUND and res, res.reason
    check_pose_path(sc, res, path)
    # Counts from the graph itself.
    G = res.graph
    kinds = [G.nodes[n]["node"].kind for n in G.nodes]
    c = res.counts
    assert c.nodes == G.number_of_nodes() == len(kinds)
    # counts are those of the search: the edges it did not need were checked by res.graph
    assert c.edges - c.unchecked_edges <= G.number_of_edges() <= c.edges
    assert all("lazy" not in d and "connection" in d for _, _, d in G.edges(data=True))
    assert c.sampled == kinds.count("sample") and c.transition == kinds.count("transition")
    assert c.extension == kinds.count("extension")
    assert c.nodes == c.sampled + c.transition + c.extension + 2  # + start and goal
    assert sum(c.nodes_per_layer) == c.nodes and len(c.nodes_per_layer) == len(path)
    assert c.sampled <= k * len(path)
    assert c.path_nodes == len(res.path) and c.motions == len(res.motions) == c.path_nodes - 1
    assert c.path_graph_nodes == len(res.graph_path)
    # Edges stay in a layer or go one layer up; cross edges are single primitives.
    for u, v, data in G.edges(data=True):
        lu, lv = G.nodes[u]["node"].layer, G.nodes[v]["node"].layer
        assert lv in (lu, lu + 1)
        if lv == lu + 1:
            assert len(data["connection"].primitives) == 1
    json.dumps(res.to_dict(), allow_nan=False)


@pytest.mark.parametrize(("name", "k"), [("tumble", 5), ("shelf", 10)])
def test_lazy_checking_gives_the_eager_graph_and_path(tumble, shelf, name: str, k: int) -> None:  # noqa: ANN001
    """Lazy in-layer edges: the path is a shortest path of the fully checked graph, and that
    graph is the one an eager build makes (same edges, weights and primitives)."""
    sc, path = (tumble, TUMBLE_PATH) if name == "tumble" else (shelf, SHELF_PATH)
    lazy = plan_object_poses(sc, path, seed=0, poses_per_state=k)
    eager = plan_object_poses(sc, path, seed=0, poses_per_state=k, lazy=False)
    assert lazy and eager
    assert eager.counts.unchecked_edges == 0 and lazy.counts.unchecked_edges > 0
    # the lazy search checked fewer motions than the eager build
    assert lazy.counts.motions_checked < eager.counts.motions_checked
    # same nodes (in order), and the lazy path costs what the eager shortest path costs
    Ge, Gl = eager.graph, lazy.graph
    assert [Ge.nodes[n]["node"].pose.tolist() for n in Ge] == [
        Gl.nodes[n]["node"].pose.tolist() for n in Gl
    ]

    def cost(res):  # noqa: ANN001, ANN202
        gp = res.graph_path
        return sum(res.graph.edges[u, v]["weight"] for u, v in zip(gp[:-1], gp[1:], strict=True))

    assert cost(lazy) == pytest.approx(cost(eager), abs=1e-12)
    assert nx.dijkstra_path_length(Gl, lazy.graph_path[0], lazy.graph_path[-1]) == pytest.approx(
        cost(lazy), abs=1e-12
    )
    # fully checked, the lazy graph is the eager one
    assert set(Gl.edges) == set(Ge.edges)
    for u, v, d in Ge.edges(data=True):
        dl = Gl.edges[u, v]
        assert dl["weight"] == pytest.approx(d["weight"], abs=1e-12)
        assert [primitive_key(p) for p in dl["connection"].primitives] == [
            primitive_key(p) for p in d["connection"].primitives
        ]


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_lazy_search_heuristic_is_consistent_and_costs_what_dijkstra_does(
    tumble,
    shelf,
    monkeypatch,
    name: str,  # noqa: ANN001
) -> None:
    """The lazy first-path search runs A* with the pose metric to the goal: every edge, checked
    or not (its lower bound), weighs at least the metric between its ends plus a primitive's
    constant cost, so the heuristic is consistent; and the path costs what the Dijkstra
    search's path costs, seed by seed."""
    from hierplan.planners.object_pose import result as result_module
    from hierplan.planners.object_pose.primitives import MOTION_COST_M

    sc, path = (tumble, TUMBLE_PATH) if name == "tumble" else (shelf, SHELF_PATH)
    r = sc.object.polygon.radius

    def cost(res):  # noqa: ANN001, ANN202
        gp = res.graph_path
        return sum(res.graph.edges[u, v]["weight"] for u, v in zip(gp[:-1], gp[1:], strict=True))

    for seed in (0, 1):
        astar = plan_object_poses(sc, path, seed=seed, poses_per_state=3)
        G = astar.graph
        for u, v, d in G.edges(data=True):
            A, B = G.nodes[u]["node"].pose, G.nodes[v]["node"].pose
            metric = math.hypot(B[0] - A[0], B[1] - A[1]) + r * abs(wrap_angle(B[2] - A[2]))
            assert d["weight"] >= metric + MOTION_COST_M - 1e-6  # merged ends: 1e-7 each
        with monkeypatch.context() as m:
            m.setattr(result_module.PathSource, "_to_target", lambda self: None)
            dijkstra = plan_object_poses(sc, path, seed=seed, poses_per_state=3)
        assert cost(astar) == pytest.approx(cost(dijkstra), abs=1e-12)
    # the angle part is the wrapped difference: poses either side of +-pi are close
    from types import SimpleNamespace

    G = nx.DiGraph()
    G.add_node("a", node=SimpleNamespace(pose=np.array([0.0, 0.0, math.pi - 0.01])))
    G.add_node("b", node=SimpleNamespace(pose=np.array([0.3, 0.4, -math.pi + 0.01])))
    h = result_module.PathSource(G, "a", "b", radius=0.1)._to_target()
    assert h("a", "b") == pytest.approx(0.5 + 0.1 * 0.02, abs=1e-12)
    assert h("b", "b") == 0.0


@pytest.mark.parametrize("bad_in", [-1, 3])
def test_lazy_and_eager_builds_fail_alike(tumble, monkeypatch, bad_in: int) -> None:  # noqa: ANN001
    """Motions made to fail (every in-state motion, or those of one layer, and the transition
    into the last state): a lazy build reports the blocked transition and the reason an eager
    one does, though it built further before its checks."""
    orig = MotionChecker.states_ok
    P = TUMBLE_PATH

    def failing(self, items):  # noqa: ANN001, ANN202
        ok = orig(self, items)
        for k, (_, a, b) in enumerate(items):
            in_state = a == b and (bad_in < 0 or a == P[bad_in])
            if in_state or {a, b} == {P[7], P[8]}:
                ok[k] = False
        return ok

    monkeypatch.setattr(MotionChecker, "states_ok", failing)
    lazy = plan_object_poses(tumble, P, seed=0, poses_per_state=5)
    eager = plan_object_poses(tumble, P, seed=0, poses_per_state=5, lazy=False)
    assert lazy.status is eager.status is OPGStatus.NO_PATH
    assert lazy.blocked == eager.blocked and lazy.blocked is not None
    assert lazy.reason == eager.reason
    assert lazy.counts.unchecked_edges == 0  # everything was checked to find the front


def test_next_path_counts_follow_the_checks(shelf: Scenario) -> None:
    first = plan_object_poses(shelf, SHELF_PATH, seed=0, poses_per_state=10)
    assert first and first.counts.unchecked_edges > 0
    second = first.next_path()  # lazy Yen: checks only the edges the paths it tries need
    assert second and second.counts.unchecked_edges <= first.counts.unchecked_edges
    assert second.counts.motions_checked >= first.counts.motions_checked
    G = second._graph
    assert all("connection" in G.edges[u, v] for u, v in itertools.pairwise(second.graph_path))
    assert first.graph.number_of_edges() <= second.counts.edges + second.counts.unchecked_edges
    # marking support twice changes no weight
    G = first.graph
    before = {(u, v): d["weight"] for u, v, d in G.edges(data=True)}
    support_costs(shelf, G)
    assert {(u, v): d["weight"] for u, v, d in G.edges(data=True)} == before


def _stable_by_fresh_program(sc: Scenario, X, state) -> bool:  # noqa: ANN001
    """Gravity held by the state's environment contacts alone: a freshly built eqs. (1)-(2)."""
    env = environment_force_contacts(sc, np.asarray(X), state)
    h = build_stabilization_program(env, sc.object.mass, sc.gravity, np.asarray(X)[:2], None)
    return solve(h, diagnose=False).feasible


def test_support_marks_agree_with_a_fresh_stabilization_program(shelf: Scenario) -> None:
    res = plan_object_poses(shelf, SHELF_PATH, seed=0, poses_per_state=10)
    G = res.graph
    marks = nx.get_node_attributes(G, "supported")
    assert set(marks) == set(G.nodes)
    for n, node in G.nodes(data="node"):
        if not node.state:
            assert marks[n] is None and G.nodes[n]["support_cost"] == 0.0
        else:
            assert marks[n] == _stable_by_fresh_program(shelf, node.pose, node.state)
    assert res.counts.unstable_nodes == sum(1 for v in marks.values() if v is False) > 0
    # the penalty is on the edges into unsupported nodes of layers where some node rests
    rests = {G.nodes[n]["node"].layer for n, v in marks.items() if v}
    for _, v, d in G.edges(data=True):
        pen = UNSTABLE_POSE_COST_M if marks[v] is False and G.nodes[v]["node"].layer in rests else 0
        assert d["weight"] == pytest.approx(d["connection"].cost + pen, abs=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_shelf_box_is_lifted_where_it_rests_on_the_board(shelf: Scenario, seed: int) -> None:
    """Known answer: the box's centre of mass is over the board (x <= 0.10) only for part of
    the slide; with the support cost the box is lifted where it rests, at a pose the board
    alone holds (a fresh stabilisation program agrees)."""
    res = plan_object_poses(
        shelf, SHELF_PATH, seed=seed, poses_per_state=10, unstable_pose_cost=UNSTABLE_POSE_COST_M
    )
    assert res, res.reason
    lifts = [a for a, b in itertools.pairwise(res.path) if a.state and not b.state]
    assert len(lifts) == 1
    a = lifts[0]
    assert float(a.pose[0]) <= 0.10
    assert _stable_by_fresh_program(shelf, a.pose, a.state)


def test_same_seed_same_path(tumble: Scenario) -> None:
    path = TUMBLE_PATH[:4]
    witness = ValidityChecker(tumble).check(path[-1], np.random.default_rng(0))
    assert witness.valid
    sc = replace(tumble, goal=tuple(float(v) for v in witness.pose))
    a = plan_object_poses(sc, path, seed=3, poses_per_state=5)
    b = plan_object_poses(sc, path, seed=3, poses_per_state=5)
    c = plan_object_poses(sc, path, seed=4, poses_per_state=5)
    assert a and b, a.reason
    check_pose_path(sc, a, path)
    assert len(a.path) == len(b.path)
    assert all(np.array_equal(x.pose, y.pose) for x, y in zip(a.path, b.path, strict=True))
    assert a.counts.nodes == b.counts.nodes and a.counts.edges == b.counts.edges
    pa = np.array([a.graph.nodes[n]["node"].pose for n in a.graph.nodes])
    pc_ = np.array([c.graph.nodes[n]["node"].pose for n in c.graph.nodes])
    assert pa.shape != pc_.shape or not np.array_equal(pa, pc_)


def test_next_path_and_resample(results, tumble: Scenario) -> None:  # noqa: ANN001
    def cost(res) -> float:  # noqa: ANN001
        gp = res.graph_path
        return sum(res.graph.edges[u, v]["weight"] for u, v in zip(gp[:-1], gp[1:], strict=True))

    first = results("tumble", 5)
    second = first.next_path()
    assert second.status is OPGStatus.FOUND and second.rank == 1
    assert second.graph_path != first.graph_path
    assert cost(second) >= cost(first) - 1e-12
    check_pose_path(tumble, second, TUMBLE_PATH)
    other = first.resample(7)
    assert other.seed == 7 and other.status is OPGStatus.FOUND
    check_pose_path(tumble, other, TUMBLE_PATH)


def test_next_path_avoids_the_edges_through_a_motion(results, tumble: Scenario) -> None:  # noqa: ANN001
    res = results("tumble", 5, 1)
    m = res.motions[len(res.motions) // 2]
    keys = {motion_key(m)}
    through = res.edges_through(keys)
    on_path = set(zip(res.graph_path[:-1], res.graph_path[1:], strict=True))
    assert through and set(through) & on_path  # the path's edge that carries the motion
    for u, v in through:
        assert any(primitive_key(p) in keys for p in res.graph.edges[u, v]["connection"].primitives)
    nxt = res.next_path(through)
    assert nxt, nxt.reason
    assert keys.isdisjoint(motion_key(x) for x in nxt.motions)
    assert not set(through) & set(zip(nxt.graph_path[:-1], nxt.graph_path[1:], strict=True))
    check_pose_path(tumble, nxt, TUMBLE_PATH)
    # avoiding every edge out of the start leaves no path
    start = res.graph_path[0]
    assert not res.next_path([(start, v) for v in res.graph.successors(start)])


def test_transition_witness_between_two_states(tumble: Scenario) -> None:
    corner = S(pc("table", "e0", "e2"), pc("block", "e1", "e3"))
    X = np.array([0.125, 0.1, 0.0])  # pushed into the corner of table and block
    world = CollisionWorld.from_scenario(tumble)
    tr = Transitions(tumble, MotionChecker(tumble, world))
    up = S(pc("block", "e1", "e3"))  # lifted along the block's face
    conn = tr.witness(corner, up, [X], [])
    assert conn is not None and [p.type for p in conn.primitives] == ["translation"]
    assert np.allclose(conn.primitives[0].X0, X)
    assert detect_contact_state(tumble, conn.primitives[-1].X1) == up
    back = tr.witness(up, corner, [], [X])  # the same motion, from the less-constrained side
    assert back is not None and np.allclose(back.primitives[-1].X1, X)
    # Breaking the table contact and shrinking the block contact to its corner at once: no
    # single primitive does both, from the corner pose or from a pose on the corner.
    on_corner = S(pc("block", "e1", "v3"))
    rng = np.random.default_rng(0)
    Ys = ValidityChecker(tumble, world).sample_poses(on_corner, 5, rng)
    assert len(Ys) == 5 and all(detect_contact_state(tumble, Y) == on_corner for Y in Ys)
    assert tr.witness(corner, on_corner, [X], Ys) is None


def test_shelf_direct_to_free(shelf: Scenario) -> None:
    """From the two-contact start straight to the free state: lift off both at once."""
    path = [SHELF_PATH[0], FREE, SHELF_PATH[-1]]
    res = plan_object_poses(shelf, path, seed=0, poses_per_state=3)
    assert res, res.reason
    check_pose_path(shelf, res, path)
    assert res.motions[0].type == "translation"
    assert res.motions[0].extra["modes"] == ["breaking"] * 4


def test_walled_off_goal_has_no_path(tumble: Scenario) -> None:
    """Start and goal both stand on the table, a wall taller than the box between them: the
    one-state path (sliding on the table) cannot reach the goal."""
    wall = Obstacle("block", ConvexPolygon([[0.2, 0.0], [0.3, 0.0], [0.3, 0.5], [0.2, 0.5]]), 0.5)
    sc = replace(
        tumble, obstacles=(tumble.obstacles[0], wall), goal=(0.5, 0.1, 0.0), source="walled"
    )
    res = plan_object_poses(sc, [S(pc("table", "e0", "e2"))], seed=0, poses_per_state=8)
    assert res.status is OPGStatus.NO_PATH and not res
    assert "goal pose is not reachable" in res.reason and res.path == [] and res.motions == []
    assert res.next_path().status is OPGStatus.NO_PATH
    # Without the wall the same request succeeds with one slide.
    open_sc = replace(sc, obstacles=(tumble.obstacles[0],))
    ok = plan_object_poses(open_sc, [S(pc("table", "e0", "e2"))], seed=0, poses_per_state=8)
    assert ok and [m.type for m in ok.motions] == ["translation"]
    assert ok.motions[0].extra["modes"] == ["sliding", "sliding"]


def test_timeout(tumble: Scenario) -> None:
    res = plan_object_poses(tumble, TUMBLE_PATH, seed=0, poses_per_state=5, time_limit_s=1e-4)
    assert res.status is OPGStatus.TIMEOUT and not res and "time limit" in res.reason


def test_malformed_input(tumble: Scenario) -> None:
    with pytest.raises(ValueError, match="empty"):
        plan_object_poses(tumble, [])
    with pytest.raises(ValueError, match="not neighbours"):
        plan_object_poses(tumble, [TUMBLE_PATH[0], TUMBLE_PATH[2]])
    with pytest.raises(ValueError, match="start pose"):
        plan_object_poses(tumble, TUMBLE_PATH[1:])
    with pytest.raises(ValueError, match="poses_per_state"):
        plan_object_poses(tumble, TUMBLE_PATH, poses_per_state=0)
    for bad in (-0.05, float("nan")):
        with pytest.raises(ValueError, match="unstable_pose_cost"):
            plan_object_poses(tumble, TUMBLE_PATH, unstable_pose_cost=bad)
    with pytest.raises(ValueError, match="no obstacle"):
        plan_object_poses(tumble, [S(pc("shelf", "e0", "e2"))])


def test_state_oracle_equals_detection(tumble: Scenario, shelf: Scenario) -> None:
    """The batched detection agrees with detect_contact_state pose by pose, near contacts."""
    for sc in (tumble, shelf):
        rng = np.random.default_rng(11)
        oracle = StateOracle(sc)
        tol = sc.planner.contact_tolerance
        poses = []
        pcs = [
            PrincipalContact(o.name, f, g)
            for o in sc.obstacles
            for f in sc.object.polygon.features()
            for g in o.polygon.features()
        ]
        for z in rng.permutation(len(pcs))[:80]:
            X = sample_pc_pose(sc, pcs[int(z)], rng)
            if X is None:
                continue
            for scale in (0.0, 0.5 * tol, 1.5 * tol):
                poses.append(X + rng.normal(0.0, scale + 1e-12, 3) * [1, 1, 1 / 0.2])
        poses = np.array(poses)
        got = oracle.states(poses)
        want = [detect_contact_state(sc, X) for X in poses]
        assert got == want
        assert sum(1 for s in want if s) > len(want) // 3  # most poses touch something


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_state_oracle_equals_detection_within_round_off_of_a_touch(
    tumble: Scenario, shelf: Scenario, name: str
) -> None:
    """Poses a few ulps from where a corner starts to touch an obstacle (found by bisection):
    the batched detection decides some test differently from detect_pcs there, so it leaves
    them to detect_pcs; it then agrees with detect_contact_state at each of them, and one
    oracle that has seen them all still agrees at poses farther from the threshold that share
    their touch patterns (a borderline pose never stands for its pattern in the cache)."""
    sc = {"tumble": tumble, "shelf": shelf}[name]
    tol = sc.planner.contact_tolerance
    P = sc.object.polygon.vertices
    rng = np.random.default_rng(1)
    border, near = [], []
    while len(border) < 120:
        o = sc.obstacles[rng.integers(len(sc.obstacles))]
        Q = o.polygon.vertices
        q = Q[rng.integers(len(Q))]
        u0 = (q - Q.mean(axis=0)) / np.linalg.norm(q - Q.mean(axis=0))
        a = math.atan2(u0[1], u0[0]) + rng.uniform(-0.3, 0.3)
        u = np.array([math.cos(a), math.sin(a), 0.0])
        th = rng.uniform(-math.pi, math.pi)
        W = P @ np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
        base = np.array([*(q - W[np.argmin(W @ u[:2])]), th])
        lo, hi = 0.5 * tol, 1.5 * tol
        first = detect_contact_state(sc, base + lo * u)
        if first == detect_contact_state(sc, base + hi * u):
            continue
        for _ in range(60):  # to within round-off of the switch
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if detect_contact_state(sc, base + mid * u) == first else (lo, mid)
        X = base + lo * u
        for k in range(-3, 4):
            border.append(X + [k * np.spacing(X[0]), -k * np.spacing(X[1]), 0.0])
        near += [base + (lo + f * tol) * u for f in (-0.2, -0.1, 0.1, 0.2)]
    border, near = np.array(border), np.array(near)
    oracle = StateOracle(sc)
    assert oracle.states(border) == [detect_contact_state(sc, X) for X in border]
    assert oracle.states(near) == [detect_contact_state(sc, X) for X in near]
    assert oracle.states(border[::-1]) == [detect_contact_state(sc, X) for X in border[::-1]]


def test_motion_checker_known_answers(tumble: Scenario) -> None:
    mc = MotionChecker(tumble, CollisionWorld.from_scenario(tumble))
    flat, tilt = TUMBLE_PATH[0], TUMBLE_PATH[1]
    X0 = tumble.X_WO_start
    slide = Primitive("translation", X0, X0 + [0.05, 0.0, 0.0])
    assert mc.check(slide, flat, flat)
    into_block = Primitive("translation", X0, X0 + [0.2, 0.0, 0.0])
    assert not mc.check(into_block, flat, flat)
    v1 = np.array([0.08, 0.0])
    tip = Primitive("rotation", X0, rotate_pose_about(X0, v1, -0.1), v1)
    assert mc.check(tip, flat, tilt)  # breaking the edge contact about the corner
    assert not mc.check(tip, flat, flat)
    into_table = Primitive("rotation", X0, rotate_pose_about(X0, v1, 0.1), v1)
    assert not mc.check(into_table, flat, tilt)
    # Between two tilted poses, rotating about the corner then sliding keeps (v1, e2); the
    # linear interpolation of (x, y, theta) lifts the corner off the table and does not.
    A = rotate_pose_about(X0, v1, -0.2)
    B = rotate_pose_about(A, v1, -0.3) + [0.05, 0.0, 0.0]
    Q = rotate_pose_about(A, v1, -0.3)
    assert mc.check(Primitive("rotation", A, Q, v1), tilt, tilt)
    assert mc.check(Primitive("translation", Q, B), tilt, tilt)
    assert not mc.check(Primitive("prehensile", A, B), tilt, tilt)


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_free_translations_clear_of_everything_get_the_sampled_answers(
    tumble: Scenario,
    shelf: Scenario,
    monkeypatch,
    name: str,  # noqa: ANN001
) -> None:
    """Free-state translations that the swept bound proves clear are accepted without
    sampling; every answer (states and swept collision) is the one the sampled checks give,
    on random moves about the obstacles, many of them ending in contact or collision."""
    sc = {"tumble": tumble, "shelf": shelf}[name]
    rng = np.random.default_rng(7)
    V = np.vstack([o.polygon.vertices for o in sc.obstacles])
    lo, hi = V.min(axis=0) - 0.1, V.max(axis=0) + 0.1
    fast = MotionChecker(sc, CollisionWorld.from_scenario(sc))
    items = []
    while len(items) < 300:
        X = np.array([*rng.uniform(lo, hi), rng.uniform(-math.pi, math.pi)])
        if fast.oracle.states([X])[0] or fast.world.penetration_depth(X) > 0.0:
            continue  # a move in the free state starts free, clear of the obstacles
        kind = ("translation", "prehensile")[len(items) % 2]
        d = rng.normal(size=2) * rng.choice([0.01, 0.05, 0.2])
        items.append((Primitive(kind, X, X + [d[0], d[1], 0.0]), FREE, FREE))
    got = [
        bool(a) and fast.sweep_free(p)
        for a, (p, _, _) in zip(fast.states_ok(items), items, strict=True)
    ]
    cleared = int(fast._clear_of_everything(items).sum())
    slow = MotionChecker(sc, CollisionWorld.from_scenario(sc))
    monkeypatch.setattr(slow, "_clear_of_everything", lambda its: np.zeros(len(its), bool))
    want = [
        bool(a) and slow.sweep_free(p)
        for a, (p, _, _) in zip(slow.states_ok(items), items, strict=True)
    ]
    assert got == want
    assert cleared > 150 and len(items) - sum(want) > 30  # many settled, many touch or hit
    # a corner moving off an obstacle's corner, 1.2 tolerances from it diagonally: every sample is
    # free, but no edge normal separates them by a tolerance, so the bound does not settle it
    tol = sc.planner.contact_tolerance
    Q = sc.obstacles[0].polygon.vertices
    q = Q[np.argmax(Q.sum(axis=1))]
    P = sc.object.polygon.vertices
    X = np.array([*(q - P[np.argmin(P.sum(axis=1))] + 1.2 * tol / math.sqrt(2.0)), 0.0])
    corner = [(Primitive("prehensile", X, X + [2 * tol, 0.0, 0.0]), FREE, FREE)]
    assert not fast._clear_of_everything(corner)[0]
    assert fast.states_ok(corner)[0] and fast.sweep_free(corner[0][0])


def test_family_pose_keeps_both_contacts(tumble: Scenario) -> None:
    lean = TUMBLE_PATH[2]
    thetas = np.linspace(-1.3, -0.35, 9)
    poses = np.array([family_pose(tumble, lean, float(t)) for t in thetas])
    for z in lean:
        assert np.max(np.abs(pc_gaps(tumble, z, poses))) < 1e-12
    assert family_pose(tumble, TUMBLE_PATH[1], -0.5) is None  # one PC: no family


def test_transition_without_a_neighbouring_motion_is_blocked(tumble: Scenario) -> None:
    """Pushed into the corner between table and block, the box cannot reach "its corner v1 on
    the block's corner v3" by one motion: the table contact must break first (an intermediate
    state). The containment relation calls the two states neighbours; the OPG finds no
    transition and says where it stopped."""
    corner = S(pc("block", "e1", "e3"), pc("table", "e0", "e2"))
    perched = S(pc("block", "v1", "v3"))
    witness = ValidityChecker(tumble).check(perched, np.random.default_rng(0))
    assert witness.valid
    sc = replace(tumble, goal=tuple(float(v) for v in witness.pose))
    path = [TUMBLE_PATH[0], corner, perched]
    res = plan_object_poses(sc, path, seed=0, poses_per_state=5)
    assert res.status is OPGStatus.NO_PATH
    assert res.blocked == (1, corner, perched)
    assert "from state 1" in res.reason and res.to_dict()["blocked"]["index"] == 1
    # The two states before it are connected: the corner pose is reached from the start.
    reached = {res.graph.nodes[n]["node"].layer for n in nx.descendants(res.graph, 0)}
    assert 1 in reached and 2 not in reached


def test_cli_opg_writes_path_and_figure(tmp_path, repo) -> None:  # noqa: ANN001
    from hierplan.cli import main

    out = tmp_path / "out"
    code = main(
        ["opg", str(repo / "models" / "shelf.yaml"), "--out", str(out), "--poses-per-state", "3"]
    )
    assert code == 0
    doc = json.loads((out / "opg.json").read_text())
    assert doc["status"] == "found" and doc["scenario"] == "shelf"
    assert len(doc["motions"]) == len(doc["path"]) - 1 >= 1
    assert doc["path"][0]["pose"] == [0.0, 0.35, 0.0]
    assert doc["counts"]["nodes"] >= len(doc["contact_path"])
    assert all(
        c["mode"] in ("sticking", "sliding", "breaking", "making")
        for m in doc["motions"]
        for c in m["contacts"]
    )
    assert (out / "opg_path.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (
        main(
            [
                "opg",
                str(repo / "models" / "shelf.yaml"),
                "--out",
                str(out),
                "--poses-per-state",
                "0",
            ]
        )
        == 2
    )


def test_one_dof_family_connection(tumble: Scenario) -> None:
    """Leaning on the block with the corner on the table, the box can only move along a
    one-parameter family; the connection alternates rotations about one contact and slides
    along it, and every step stays in the state (the other contact opens by at most half the
    tolerance, so its slides close it: mode "making")."""
    lean = TUMBLE_PATH[2]
    start, goal = family_pose(tumble, lean, -0.9), family_pose(tumble, lean, -1.0)
    sc = replace(
        tumble,
        start=tuple(float(v) for v in start),
        goal=tuple(float(v) for v in goal),
    )
    res = plan_object_poses(sc, [lean], seed=0, poses_per_state=1)
    assert res, res.reason
    check_pose_path(sc, res, [lean])
    types = [m.type for m in res.motions]
    assert len(types) >= 4 and set(types) == {"rotation", "translation"}
    assert all(a != b for a, b in zip(types[:-1], types[1:], strict=True))
    assert any("making" in m.extra["modes"] for m in res.motions)
    tol = sc.planner.contact_tolerance
    for m in res.motions:
        for z in lean:
            assert -1e-12 <= float(pc_gaps(sc, z, m.X_end)[0]) <= 0.5 * tol + 1e-12


def test_end_to_end_over_ocg_paths(tumble: Scenario) -> None:
    """The object-contact planner's paths, shortest first, with blocked transitions skipped:
    the first pose path found re-checks independently and avoids every blocked transition."""
    from hierplan.planners.object_contact import plan_object_contacts
    from hierplan.planners.object_pose import plan_over_contact_paths

    checker = ValidityChecker(tumble)
    oc = plan_object_contacts(tumble, seed=0, checker=checker)
    assert oc, oc.reason
    search = plan_over_contact_paths(
        tumble, oc.paths(), seed=0, poses_per_state=5, checker=checker, max_paths=50
    )
    assert search, search.reason
    assert search.result.contact_path == search.contact_path and search.tried >= 1
    check_pose_path(tumble, search.result, search.contact_path)
    pairs = set(zip(search.contact_path[:-1], search.contact_path[1:], strict=True))
    assert not pairs & set(search.blocked)


def test_sat_depth_known_answers() -> None:
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert sat_depth(sq, sq + [0.75, 0.9]) == pytest.approx(0.1)
    assert sat_depth(sq, sq + [1.0, 1.0]) == 0.0  # corners touch
    assert sat_depth(sq, sq + [2.0, 0.0]) == 0.0
