"""Tests of the robot-contact planner (paper IV-C) on hand-made pose paths.

The pose paths are built here from the scenario geometry: the tumble box rotated about its
bottom-right corner until it leans on the block, and the shelf box slid along the shelf, lifted
and carried to the table. Every plan found is re-checked step by step from its plan-file form
by :func:`check_steps`, which uses shapely and plain numpy (not the planner's programs): the
pose does not penetrate, each finger sits on an edge that is free under the step's contact state
with a collision-free finger disc, forces respect friction cones, sliding equalities and bounds,
and the net wrench balances gravity (start, transit, prehensile) or equals ``k * direction``
with ``k > 0`` (eq. 3). Node, transit and transfer sets are compared with brute force: every
ordered finger tuple checked with freshly built programs, no inference and no caching.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest
import shapely
from rcg_paths import PN, built_graph, search_on, tumble_path

from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.contacts import state_from_list
from hierplan.geometry import rotate_vectors, transform_points
from hierplan.motion import Motion, translation
from hierplan.plan_file import Plan
from hierplan.planners.robot_contact import (
    FINGER_RADIUS,
    Budget,
    Context,
    RobotContactStatus,
    accessible_points,
    fewest_steps_path,
    finger_count,
    finger_support,
    force_key,
    is_force_closure,
    plan_robot_contacts,
    polar_directions,
    robot_contact_points,
    robot_contact_space,
    step_cost,
    verified_path,
)
from hierplan.planners.robot_contact.graph import arrangements
from hierplan.programs.force_feasibility import (
    ForceContact,
    build_motion_program,
    build_stabilization_program,
    environment_force_contacts,
    finger_contact,
    solve,
)
from hierplan.scenario import Margins, Scenario
from hierplan.validate_plan import validate_plan

EQ_TOL = 1e-6
CONE_TOL = 1e-7
PEN_TOL = 1e-5


def shelf_path(sc: Scenario) -> tuple[list[PN], list[Motion]]:
    """Slide right along the shelf, lift, carry over to the table and put it down."""
    X0 = sc.X_WO_start
    pts = [X0 + [0.02 * i, 0.0, 0.0] for i in range(5)]
    pts += [np.array([0.08, 0.37, 0.0]), np.array([0.6, 0.37, 0.0]), np.array([0.6, 0.17, 0.0])]
    pts.append(sc.X_WO_goal)
    poses = [PN(p, detect_contact_state(sc, p)) for p in pts]
    motions = [
        translation(a.pose, b.pose) if a.state else Motion("prehensile", a.pose, b.pose)
        for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    return poses, motions


# ------------------------------------------------------------------ independent checker


def _shape(vertices: np.ndarray) -> shapely.Polygon:
    return shapely.Polygon([tuple(v) for v in vertices])


def _disc_free(sc: Scenario, centre: np.ndarray) -> bool:
    c = shapely.Point(*centre)
    return all(
        _shape(o.polygon.vertices).distance(c) >= FINGER_RADIUS - PEN_TOL for o in sc.obstacles
    )


def _edge_geometry(sc: Scenario, X: np.ndarray, edge: int, s: float):
    """World point and inward normal of the point ``s`` along ``edge`` at pose ``X``."""
    V = sc.object.polygon.vertices
    a, b = V[edge], V[(edge + 1) % len(V)]
    L = float(np.hypot(*(b - a)))
    u = (b - a) / L
    p_O = a + s * u
    n_out_O = np.array([u[1], -u[0]])
    return transform_points(X, p_O), -rotate_vectors(X[2], n_out_O), L


def _wrench(points: list, forces: list, com: np.ndarray, mg: float) -> np.ndarray:
    w = np.array([0.0, -mg, 0.0])
    for p, f in zip(points, forces, strict=True):
        r = np.asarray(p) - com
        w += [f[0], f[1], r[0] * f[1] - r[1] * f[0]]
    return w


def _direction(motion: dict, X0: np.ndarray, X1: np.ndarray) -> np.ndarray:
    if motion["type"] == "rotation":
        w = math.copysign(1.0, X1[2] - X0[2])
        r = X0[:2] - np.array(motion["pivot"])
        return np.array([-w * r[1], w * r[0], w])
    d = X1[:2] - X0[:2]
    return np.array([*(d / np.hypot(*d)), 0.0])


def _point_velocity(motion: dict, X0: np.ndarray, X1: np.ndarray, p: np.ndarray) -> np.ndarray:
    if motion["type"] == "rotation":
        w = math.copysign(1.0, X1[2] - X0[2])
        r = p - np.array(motion["pivot"])
        return np.array([-w * r[1], w * r[0]])
    return X1[:2] - X0[:2]


def check_steps(sc: Scenario, fragment: dict, X_start: np.ndarray, X_goal: np.ndarray) -> list:
    """Every violation of the plan rules in a plan fragment (``contact_states`` + ``steps``)."""
    out: list[str] = []
    states = [state_from_list(s) for s in fragment["contact_states"]]
    steps = fragment["steps"]
    mg = sc.object.mass * sc.gravity
    fmax = sc.robot.max_force
    obstacles = [_shape(o.polygon.vertices) for o in sc.obstacles]
    if steps[0]["kind"] != "start" or any(f is not None for f in steps[0]["fingers"]):
        out.append("the first step is not a start without fingers")
    if not np.allclose(steps[0]["pose"], X_start) or not np.allclose(steps[-1]["pose"], X_goal):
        out.append("the plan does not run from the start pose to the goal pose")
    if any(f is not None for f in steps[-1]["fingers"]):
        out.append("the last step leaves fingers on the object")
    prev, prev_fingers = None, []
    for i, st in enumerate(steps):
        tag = f"step {i} ({st['kind']})"
        X = np.array(st["pose"])
        obj = _shape(sc.object.polygon.at(X))
        for o, shp in zip(sc.obstacles, obstacles, strict=True):
            if obj.intersection(shp).area > 1e-4 * PEN_TOL:
                out.append(f"{tag}: the object penetrates {o.name}")
        transfer = st["kind"] == "transfer"
        X_at = np.array(prev["pose"]) if transfer else X  # where the forces act
        state_at = states[prev["contact_state"] if transfer else st["contact_state"]]
        blocked = {pc.object.index for pc in state_at if pc.object.is_edge}
        points, forces = [], []
        for f in st["fingers"]:
            if f is None:
                continue
            edge = int(f["edge"][1:])
            p_W, n_W, L = _edge_geometry(sc, X_at, edge, f["s"])
            if not (0.0 < f["s"] < L) or not np.allclose(p_W, f["point"], atol=1e-9):
                out.append(f"{tag}: finger point {f['point']} is not {f['edge']} at s={f['s']}")
            if edge in blocked:
                out.append(f"{tag}: finger on {f['edge']}, which is in contact")
            if not _disc_free(sc, p_W - FINGER_RADIUS * n_W):
                out.append(f"{tag}: the finger disc at {f['point']} collides")
            F = np.array(f["force"])
            fn, ft = float(F @ n_W), float(F @ [-n_W[1], n_W[0]])
            if fn < -CONE_TOL or abs(ft) > sc.robot.friction * fn + CONE_TOL:
                out.append(f"{tag}: finger force {F} outside its friction cone")
            if float(np.hypot(*F)) > fmax + CONE_TOL:
                out.append(f"{tag}: finger force {np.hypot(*F):.4g} N > max_force")
            points.append(p_W)
            forces.append(F)
        fingers_here = [
            None if f is None else (f["edge"], round(f["s"], 12)) for f in st["fingers"]
        ]
        motion = st["motion"]
        env_points = environment_contact_points(sc, X_at, state_at)
        for e in st["environment"]:
            match = [
                cp
                for cp in env_points
                if cp.obstacle == e["obstacle"] and np.allclose(cp.p_W, e["point"], atol=1e-9)
            ]
            if not match:
                out.append(f"{tag}: {e['obstacle']} contact at {e['point']} is not in the state")
                continue
            n_W = match[0].n_W
            F = np.array(e["force"])
            fn, ft = float(F @ n_W), float(F @ [-n_W[1], n_W[0]])
            mu = sc.obstacle(e["obstacle"]).friction
            if fn < -CONE_TOL:
                out.append(f"{tag}: environment force pulls")
            if e["mode"] == "sticking" and abs(ft) > mu * fn + CONE_TOL:
                out.append(f"{tag}: sticking environment force outside its cone")
            if e["mode"] == "sliding":
                v = _point_velocity(motion, X_at, X, np.array(e["point"]))
                v_t = v - (v @ n_W) * n_W
                if abs(F @ v_t / np.hypot(*v_t) + mu * fn) > CONE_TOL:
                    out.append(f"{tag}: sliding friction does not oppose the slip at mu f_n")
            points.append(np.array(e["point"]))
            forces.append(F)
        w = _wrench(points, forces, X_at[:2], mg)
        if transfer:
            if prev is None or fingers_here != prev_fingers:
                out.append(f"{tag}: a transfer changes the finger contacts")
            if st["pose_index"] != prev["pose_index"] + 1:
                out.append(f"{tag}: a transfer skips or repeats a pose")
            if motion["type"] == "prehensile":
                if state_at:
                    out.append(f"{tag}: a prehensile move starts in a contact state")
                if st["environment"] or motion["k"] is not None:
                    out.append(f"{tag}: a prehensile move uses the environment or k")
                if np.max(np.abs(w)) > EQ_TOL:
                    out.append(f"{tag}: the grasp does not hold the object ({w})")
                pts = [
                    _edge_geometry(sc, np.zeros(3), int(f["edge"][1:]), f["s"])
                    for f in st["fingers"]
                    if f is not None
                ]
                if not is_force_closure(
                    [p for p, _, _ in pts], [n for _, n, _ in pts], sc.robot.friction
                ):
                    out.append(f"{tag}: the grasp is not in force closure")
            else:
                k = motion["k"]
                want = k * _direction(motion, X_at, X)
                if not k > 0 or np.max(np.abs(w - want)) > EQ_TOL:
                    out.append(f"{tag}: eq. (3) fails: wrench {w} vs k d {want}")
        else:
            if st["motion"] is not None:
                out.append(f"{tag}: a {st['kind']} carries a motion")
            if np.max(np.abs(w)) > EQ_TOL:
                out.append(f"{tag}: not in static equilibrium (residual {w})")
            if prev is not None:
                if st["pose"] != prev["pose"]:
                    out.append(f"{tag}: a transit moves the object")
                for a, b in zip(prev_fingers, fingers_here, strict=True):
                    if a != b and a is not None and b is not None:
                        out.append(f"{tag}: transit moves a finger directly from {a} to {b}")
        prev, prev_fingers = st, fingers_here
    return out


# ------------------------------------------------------------------------- contact points


@pytest.mark.parametrize("count", [12, 20, 40])
def test_contact_points_are_equally_spaced_by_arc_length_and_avoid_vertices(tumble, count):
    poly = tumble.object.polygon
    pts = robot_contact_points(poly, count)
    cum = np.concatenate([[0.0], np.cumsum(poly.edge_lengths)])
    arc = np.array([cum[p.edge] + p.s for p in pts])
    step = poly.perimeter / count
    np.testing.assert_allclose(arc, (np.arange(count) + 0.5) * step, atol=1e-12)
    for p in pts:
        assert 1e-9 < p.s < poly.edge_lengths[p.edge] - 1e-9
        a = poly.vertices[p.edge]
        np.testing.assert_allclose(
            p.p_O, a + p.s * poly.edge_vectors[p.edge] / poly.edge_lengths[p.edge]
        )
    with pytest.raises(ValueError):
        robot_contact_points(poly, 0)


def test_accessibility_on_the_shelf(shelf):
    """At the start: e0 (on the board) and e3 (against the wall) are in contact; the top is
    reachable only where the finger fits beside the upper board (5 mm gap < 10 mm disc)."""
    pts = robot_contact_points(shelf.object.polygon, 40)
    X = shelf.X_WO_start
    state = detect_contact_state(shelf, X)
    acc = accessible_points(shelf, X, state, pts)
    upper_right = shelf.obstacle("upper").polygon.vertices[:, 0].max()
    for p, ok in zip(pts, acc, strict=True):
        p_W = transform_points(X, p.p_O)
        if p.edge in (0, 3):
            assert not ok
        elif p.edge == 2:
            # Under the board the disc cannot fit; right of it (plus the radius) it can.
            if p_W[0] < upper_right:
                assert not ok
            if p_W[0] > upper_right + FINGER_RADIUS:
                assert ok
        else:
            assert ok  # e1 overhangs the board's end: free
    # Without the disc only the paper's edge rule remains: the top is all accessible.
    acc0 = accessible_points(shelf, X, state, pts, finger_radius=0.0)
    assert all(acc0[i] == (p.edge in (1, 2)) for i, p in enumerate(pts))


def _independent_accessible(sc: Scenario, X: np.ndarray, state, p) -> bool:
    blocked = {pc.object.index for pc in state if pc.object.is_edge}
    if p.edge in blocked:
        return False
    p_W, n_W, _ = _edge_geometry(sc, X, p.edge, p.s)
    return _disc_free(sc, p_W - FINGER_RADIUS * n_W)


# ----------------------------------------------------------------- graph against brute force


MARGINS = [Margins.none(), Margins(0.2, 0.2, 0.05, 1)]


def _narrowed(env: list, m: Margins) -> list:
    """``env`` with the friction margin on sticking contacts, built afresh."""
    return [
        ForceContact(c.name, c.p_W, c.n_W, c.mu * (1 - m.friction), c.kind, c.mode)
        if c.mode == "sticking"
        else c
        for c in env
    ]


def _brute_force_nodes(sc: Scenario, poses: list[PN], count: int, m: Margins = MARGINS[0]) -> set:
    """Every accessible, stabilisable ordered finger tuple, each solved with a fresh program
    (with margins ``m``: narrowed sticking friction, lower force bound)."""
    pts = robot_contact_points(sc.object.polygon, count)
    nodes = set()
    mu_f, fmax = sc.robot.friction * (1 - m.friction), sc.robot.max_force * (1 - m.force)
    for j, pn in enumerate(poses):
        X = np.asarray(pn.pose)
        acc = [_independent_accessible(sc, X, pn.state, p) for p in pts]
        env = _narrowed(environment_force_contacts(sc, X, pn.state), m)
        for c in itertools.product([None, *range(count)], repeat=sc.robot.fingers):
            used = [i for i in c if i is not None]
            if len(set(used)) != len(used) or not all(acc[i] for i in used):
                continue
            fingers = []
            for i in used:
                p_W, n_W, _ = _edge_geometry(sc, X, pts[i].edge, pts[i].s)
                fingers.append(finger_contact(f"f{i}", p_W, n_W, mu_f))
            h = build_stabilization_program(env + fingers, sc.object.mass, sc.gravity, X[:2], fmax)
            if solve(h, diagnose=False).feasible:
                nodes.add((j, c))
    return nodes


@pytest.mark.parametrize("margins", MARGINS, ids=["none", "margins"])
@pytest.mark.parametrize("which", ["tumble", "shelf"])
def test_nodes_equal_brute_force_and_fewer_programs_are_solved(which, margins, request):
    sc = request.getfixturevalue(which)
    # Small: 4 poses, 8 points. The shelf's are the slide's end, the lift and the carry.
    poses, motions = tumble_path(sc, 3) if which == "tumble" else shelf_path(sc)
    if which == "shelf":
        poses, motions = poses[3:7], motions[3:6]
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=margins)
    expected = _brute_force_nodes(sc, poses, 8, r.margins)
    if r:
        nodes, count, programs = set(r.graph.nodes), r.counts.nodes, r.counts.programs_solved
    else:  # the stage stopped before building every pose (tests/test_rcg_build.py): build all
        assert which == "shelf" and r.reason.startswith("the goal pose")
        ctx, G, _, _ = built_graph(sc, poses, motions, 8, r.margins)
        nodes, count, programs = set(G.nodes), G.number_of_nodes(), ctx.solver.programs_solved
    assert nodes == expected
    assert count == len(expected)
    # Symmetry and inference: fewer programs than candidate states.
    assert all((j, c[::-1]) in expected for j, c in expected)
    assert programs < r.counts.candidates


def test_transit_edges_follow_the_paper_rule(tumble):
    poses, motions = tumble_path(tumble, 3)
    r = plan_robot_contacts(tumble, poses, motions, surface_discretization=12)
    G = r.graph
    for j in range(len(poses)):
        nodes = [v for v in G if v[0] == j]
        want = set()
        for u, v in itertools.permutations(nodes, 2):
            ok = all(a == b or a is None or b is None for a, b in zip(u[1], v[1], strict=True))
            union = [a if a is not None else b for a, b in zip(u[1], v[1], strict=True)]
            used = [x for x in union if x is not None]
            if ok and len(used) == len(set(used)):
                want.add((u, v))
        got = {(u, v) for u, v, d in G.edges(data=True) if d["kind"] == "transit" and u[0] == j}
        assert got == want
    assert r.counts.transit_edges * 2 == sum(
        1 for *_, d in G.edges(data=True) if d["kind"] == "transit"
    )


@pytest.mark.parametrize("whole", [True, False], ids=["whole-graph", "fewest-steps-edges"])
@pytest.mark.parametrize("fingers, count", [(2, 12), (3, 6)])
def test_compact_graph_is_the_networkx_graph_and_searched_alike(
    tumble, fingers, count, whole, monkeypatch
):
    """The RCG kept compactly (node numbers, edge arrays) is the networkx graph it converts to
    (same nodes in the same order, same edges), and its own search returns the path
    networkx's Dijkstra returns on that graph, for the finger count and for node costs that
    leave many ties, to every node and to the goal; reachability agrees too (the paper's
    ranking: no margins). Both ways: the graph searched whole and on its fewest-steps
    edges."""
    search_on(monkeypatch, whole)
    sc = replace(tumble, robot=replace(tumble.robot, fingers=fingers))
    poses, motions = tumble_path(sc, 3)
    if fingers == 2:
        r = plan_robot_contacts(
            sc, poses, motions, surface_discretization=count, margins=Margins.none()
        )
        assert r
        C, H = r.rcg, r.graph
        assert C.number_of_nodes() == r.counts.nodes
    else:  # the stage searches finger sets from three fingers on: the arrangement graph
        C = built_graph(sc, *tumble_path(sc, 3), count, Margins.none())[1]
        H = C.to_networkx()
    assert list(C.labels()) == list(H.nodes)
    assert C.number_of_edges() == H.number_of_edges()
    assert all(C.node_id(v) == i for i, v in enumerate(H.nodes))
    assert (0, (0,) * fingers) not in C and (len(poses), (None,) * fingers) not in C
    start, goal = (0, (None,) * fingers), (len(poses) - 1, (None,) * fingers)
    costs = [
        finger_count,
        lambda v: sum(p for p in v[1] if p is not None) % 3,
        lambda v: 0.5 * ((v[0] + (v[1][0] or 0)) % 2),
    ]
    targets = [*list(H.nodes)[:: max(1, len(H) // 40)], goal]
    for cost in costs:
        for target in targets:
            assert C.fewest_steps_path(start, target, cost) == fewest_steps_path(
                H, start, target, cost
            )
    if fingers == 2:
        assert [(s.pose_index, s.finger_points) for s in r.steps] == fewest_steps_path(
            H, start, goal, finger_count
        )
    assert C.descendants(start) == nx.descendants(H, start)
    assert C.farthest_pose(start) == len(poses) - 1


@pytest.mark.parametrize("whole", [True, False], ids=["whole-graph", "fewest-steps-edges"])
@pytest.mark.parametrize("fingers, count", [(2, 12), (3, 6)])
def test_compact_graph_ranks_and_removes_as_networkx(tumble, fingers, count, whole, monkeypatch):
    """With edge costs (the robustness ranking of the margins, and a tie-heavy one) the compact
    RCG's search returns networkx's Dijkstra path on the labelled graph, to many nodes and
    to the goal; the path the stage's search takes (``verified_path``) is that path; and
    removing transfer edges from both graphs leaves them equal and searched alike. Both
    ways: the graph searched whole and on its fewest-steps edges."""
    search_on(monkeypatch, whole)
    sc = replace(tumble, robot=replace(tumble.robot, fingers=fingers))
    ctx, C, pds, transfers = built_graph(sc, *tumble_path(sc, 3), count, Margins(0.2, 0.2, 0.05, 1))
    H = C.to_networkx()
    n = fingers
    start, goal = (0, (None,) * n), (len(pds) - 1, (None,) * n)
    costs = [
        step_cost(ctx, pds, transfers),
        lambda u, v, d: 0.5 * (d["kind"] == "transfer") * ((v[1][0] or 0) % 2),
    ]
    targets = [*list(H.nodes)[:: max(1, len(H) // 30)], goal]
    for cost in costs:
        for target in targets:
            assert fewest_steps_path(C, start, target, finger_count, cost) == fewest_steps_path(
                H, start, target, finger_count, cost
            )
    path = verified_path(ctx, C, start, goal, pds, transfers)
    assert path is not None
    assert path == fewest_steps_path(H, start, goal, finger_count, costs[0])
    # remove the path's first transfer (every arrangement of its finger set) from both
    u, v = next((u, v) for u, v in itertools.pairwise(path) if u[0] != v[0])
    fs = tuple(sorted(p for p in v[1] if p is not None))
    gone = [((u[0], c), (v[0], c)) for c in arrangements(fs, n)]
    assert all(C.has_edge(a, b) for a, b in gone)
    C.remove_edges_from([*gone, (start, goal)])  # not an edge: ignored, as by networkx
    H.remove_edges_from(gone)
    assert not any(C.has_edge(a, b) for a, b in gone)
    K = C.to_networkx()
    assert list(K.edges(data=True)) == list(H.edges(data=True))
    assert C.number_of_edges() == H.number_of_edges()
    assert C.descendants(start) == nx.descendants(H, start)
    for target in targets:
        assert fewest_steps_path(C, start, target, finger_count, costs[0]) == fewest_steps_path(
            H, start, target, finger_count, costs[0]
        )
    assert C.has_transfer(u[0], v[0]) == any(a[0] == u[0] and b[0] == v[0] for a, b in H.edges)


@pytest.mark.parametrize("margins", MARGINS, ids=["none", "margins"])
def test_transfer_edges_equal_brute_force(tumble, margins):
    """Each transfer edge exists iff a freshly built eq. (3) program is feasible (with the
    margins: narrowed sticking friction, lower force bound, larger k_min)."""
    poses, motions = tumble_path(tumble, 3)
    count = 8
    r = plan_robot_contacts(tumble, poses, motions, surface_discretization=count, margins=margins)
    assert r.margins == margins
    pts = robot_contact_points(tumble.object.polygon, count)
    G = r.graph
    mg = tumble.object.mass * tumble.gravity
    for j, m in enumerate(motions):
        X = np.asarray(poses[j].pose)
        env = _narrowed(environment_force_contacts(tumble, X, poses[j].state, m), margins)
        want = set()
        for u in G:
            if u[0] != j or (j + 1, u[1]) not in G:
                continue
            fingers = []
            for i in (x for x in u[1] if x is not None):
                p_W, n_W, _ = _edge_geometry(tumble, X, pts[i].edge, pts[i].s)
                mu_f = tumble.robot.friction * (1 - margins.friction)
                fingers.append(finger_contact(f"f{i}", p_W, n_W, mu_f))
            h = build_motion_program(
                env + fingers,
                tumble.object.mass,
                tumble.gravity,
                X[:2],
                tumble.robot.max_force * (1 - margins.force),
                m.direction,
                k_min=max(1e-3, margins.k) * mg,
            )
            if solve(h, diagnose=False).feasible:
                want.add((u, (j + 1, u[1])))
        got = {(u, v) for u, v, d in G.edges(data=True) if d["kind"] == "transfer" and u[0] == j}
        assert got == want
        assert got, "the tumble rotation must be realisable by some finger contacts"


def push_path(sc: Scenario, steps: int = 4) -> tuple[list[PN], list[Motion]]:
    """The standing box pushed 1 cm at a time to the left along the table (one angle)."""
    pts = [sc.X_WO_start - np.array([0.01 * i, 0.0, 0.0]) for i in range(steps + 1)]
    poses = [PN(p, detect_contact_state(sc, p)) for p in pts]
    motions = [translation(a.pose, b.pose) for a, b in itertools.pairwise(poses)]
    return poses, motions


@pytest.mark.parametrize("which", ["tumble", "shelf"])
def test_answers_shared_by_translated_poses_change_nothing(which, request, monkeypatch):
    """force_key sharing is exact: with it switched off the graph and the steps are the same,
    and more programs are solved. Shared: the tumble box pushed along the table, the shelf box
    slid along its board and carried without turning."""
    sc = request.getfixturevalue(which)
    poses, motions = push_path(sc) if which == "tumble" else shelf_path(sc)
    assert len({p.state for p in poses}) == (1 if which == "tumble" else 4)
    shared = plan_robot_contacts(sc, poses, motions, surface_discretization=20)
    monkeypatch.setattr(Context, "stable_memo", lambda self, pd: {})
    monkeypatch.setattr(
        Context, "transfer_memo", lambda self, tr, pd: None if tr.env is None else {}
    )
    monkeypatch.setattr(Context, "sample_memo", lambda self, tr: {})
    alone = plan_robot_contacts(sc, poses, motions, surface_discretization=20)
    assert shared and alone
    assert alone.counts.reused == 0
    assert set(shared.graph.nodes) == set(alone.graph.nodes)
    assert set(shared.graph.edges) == set(alone.graph.edges)
    assert [(s.kind, s.pose_index, s.finger_points) for s in shared.steps] == [
        (s.kind, s.pose_index, s.finger_points) for s in alone.steps
    ]
    for a, b in zip(shared.steps, alone.steps, strict=True):
        for fa, fb in zip(a.fingers, b.fingers, strict=True):
            assert (fa is None) == (fb is None)
            if fa is not None:
                np.testing.assert_allclose(fa.f_W, fb.f_W, atol=1e-6)
    assert shared.counts.reused > 0
    assert shared.counts.programs_solved < alone.counts.programs_solved


def test_force_key_ignores_translation_only():
    env = [finger_contact("table:0", np.array([0.1, 0.0]), np.array([0.0, 1.0]), 0.5)]
    moved = [finger_contact("table:0", np.array([0.4, 0.2]), np.array([0.0, 1.0]), 0.5)]
    a = force_key(np.array([0.0, 0.05, 0.3]), env)
    assert a == force_key(np.array([0.3, 0.25, 0.3]), moved)  # everything shifted by (0.3, 0.2)
    assert a != force_key(np.array([0.0, 0.05, 0.3]), moved)  # the contact moved, not the object
    assert a != force_key(np.array([0.0, 0.05, 0.31]), env)  # turned
    assert a != force_key(np.array([0.0, 0.05, 0.3]), env, (1.0, 0.0, 0.0))  # another motion


# ----------------------------------------------------------------------- plans and checks


@pytest.mark.parametrize("count", [12, 20, 40])
@pytest.mark.parametrize("which", ["tumble", "shelf"])
def test_plan_found_and_every_step_passes_the_independent_check(which, count, request):
    sc = request.getfixturevalue(which)
    poses, motions = tumble_path(sc) if which == "tumble" else shelf_path(sc)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=count)
    assert r, r.reason
    assert r.status is RobotContactStatus.FOUND and r.reason == ""
    frag = r.plan_fragment()
    problems = check_steps(sc, frag, np.asarray(poses[0].pose), np.asarray(poses[-1].pose))
    assert problems == []
    # The project's plan validator agrees (it shares no code with the planner).
    report = validate_plan(
        replace(sc, goal=tuple(map(float, poses[-1].pose))), _plan(r, count, sc.name)
    )
    assert report.violations == []
    # Every pose is visited in order, and the path is as short as the graph allows.
    assert [s["pose_index"] for s in frag["steps"] if s["kind"] == "transfer"] == list(
        range(1, len(poses))
    )
    assert r.counts.path_nodes == len(r.steps)
    assert len(r.steps) == len(nx.shortest_path(r.graph, r.path[0], r.path[-1]))
    if which == "shelf":
        kinds = [s["motion"]["type"] for s in frag["steps"] if s["kind"] == "transfer"]
        assert kinds[-3:] == ["prehensile"] * 3
        slides = [e for s in frag["steps"][:6] for e in s["environment"] if e["mode"] == "sliding"]
        assert slides, "sliding the box along the slippery shelf uses sliding contacts"


def _plan(r, count: int, name: str) -> Plan:
    rc = {"nodes": r.counts.nodes, "path_nodes": r.counts.path_nodes, "time_s": r.time_s}
    empty = {"nodes": 0, "path_nodes": 0, "time_s": 0.0}
    return Plan.from_dict(
        {
            "format": "hierplan.plan/1",
            "scenario": name,
            "status": "success",
            "failure": None,
            "params": {
                "planner": "hierarchical",
                "poses_per_state": 1,
                "surface_discretization": count,
                "random_seed": 0,
            },
            "stats": {
                "object_contact": empty,
                "object_pose": empty,
                "robot_contact": rc,
                "backtracks": 0,
                "total_time_s": r.time_s,
            },
            **r.plan_fragment(),
        }
    )


def test_the_checker_rejects_corrupted_plans(tumble):
    poses, motions = tumble_path(tumble, 6)
    r = plan_robot_contacts(tumble, poses, motions, surface_discretization=12)
    good = r.plan_fragment()
    ends = np.asarray(poses[0].pose), np.asarray(poses[-1].pose)
    assert check_steps(tumble, good, *ends) == []
    i = next(i for i, s in enumerate(good["steps"]) if s["kind"] == "transfer")
    slot = next(j for j, f in enumerate(good["steps"][i]["fingers"]) if f is not None)

    def corrupt(edit) -> list[str]:
        frag = copy.deepcopy(good)
        edit(frag["steps"][i])
        return check_steps(tumble, frag, *ends)

    def scale_k(st):
        st["motion"]["k"] *= 2.0

    def tangential(st):
        f = st["fingers"][slot]
        f["force"] = [f["force"][0] + 5.0, f["force"][1] + 5.0]

    def slide_finger(st):
        st["fingers"][slot]["s"] += 0.01

    def drop_environment(st):
        st["environment"] = []

    assert any("eq. (3)" in p for p in corrupt(scale_k))
    assert any("friction cone" in p or "eq. (3)" in p for p in corrupt(tangential))
    assert any("changes the finger" in p for p in corrupt(slide_finger))
    assert any("eq. (3)" in p for p in corrupt(drop_environment))


def test_step_dict_has_the_plan_file_fields(shelf):
    poses, motions = shelf_path(shelf)
    r = plan_robot_contacts(shelf, poses, motions, surface_discretization=12)
    frag = r.plan_fragment()
    for st in frag["steps"]:
        assert {"kind", "pose", "contact_state", "fingers", "environment", "motion"} <= set(st)
        assert isinstance(st["contact_state"], int)
        for f in st["fingers"]:
            assert f is None or {"edge", "s", "point", "force"} <= set(f)
        for e in st["environment"]:
            assert {"obstacle", "point", "force", "mode"} <= set(e)
            assert e["mode"] in ("sticking", "sliding")
        if st["kind"] == "transfer":
            assert {"type", "direction", "pivot", "k"} == set(st["motion"])
            assert (st["motion"]["k"] is None) == (st["motion"]["type"] == "prehensile")
        else:
            assert st["motion"] is None


@pytest.mark.parametrize("seed", range(5))
def test_fewest_steps_path_matches_a_weighted_dijkstra(seed):
    """Lexicographic (steps, summed node cost) equals Dijkstra with weights 1 + eps cost."""
    rng = np.random.default_rng(seed)
    G = nx.gnp_random_graph(60, 0.06, seed=seed, directed=True)
    cost = {v: int(rng.integers(0, 3)) for v in G}
    eps = 1.0 / (3 * len(G) + 1)
    for target in range(1, 60, 7):
        path = fewest_steps_path(G, 0, target, cost.__getitem__)
        if not nx.has_path(G, 0, target):
            assert path is None
            continue
        ref = nx.shortest_path(G, 0, target, weight=lambda u, v, d: 1.0 + eps * cost[v])
        assert path[0] == 0 and path[-1] == target
        assert all(G.has_edge(u, v) for u, v in itertools.pairwise(path))
        assert len(path) == len(ref)
        assert sum(cost[v] for v in path[1:]) == sum(cost[v] for v in ref[1:])


# ------------------------------------------------------------------------- infeasible cases


def test_too_little_force_to_tumble_is_no_path_with_a_reason(tumble):
    """Starting the rotation needs > 3 N at the best finger point (torque about v1 against the
    weight's 0.785 N m); with 1 N fingers no transfer leaves the start pose."""
    weak = replace(tumble, robot=replace(tumble.robot, max_force=1.0))
    poses, motions = tumble_path(weak)
    r = plan_robot_contacts(weak, poses, motions, surface_discretization=12)
    assert not r
    assert r.status is RobotContactStatus.NO_PATH
    assert "no transfer from pose 0" in r.reason and "rotation" in r.reason
    assert r.steps == []
    assert r.counts.nodes > 0  # the start pose itself is fine


def test_unstable_start_and_timeout_and_bad_input(tumble):
    poses, motions = tumble_path(tumble, 4)
    r = plan_robot_contacts(tumble, poses[1:], motions[1:], surface_discretization=12)
    assert r.status is RobotContactStatus.NO_PATH and "start pose" in r.reason
    r = plan_robot_contacts(tumble, poses, motions, surface_discretization=12, time_limit_s=0.0)
    assert r.status is RobotContactStatus.TIMEOUT and not r
    with pytest.raises(ValueError, match="needs 4 motions"):
        plan_robot_contacts(tumble, poses, motions[:-1])
    with pytest.raises(ValueError, match="not from pose"):
        plan_robot_contacts(tumble, poses, motions[::-1])


def test_making_contacts_carry_no_force(tumble):
    """A box hovering 0.5 mm over the table (within the contact tolerance) is lowered onto it:
    with the object-pose stage's modes the approaching points are ``making`` and carry no force,
    so gravity alone realises the motion (k = m g, no fingers); without them the approaching
    points count as penetrating and no transfer exists."""
    X0, X1 = np.array([0.0, 0.1005, 0.0]), np.array([0.0, 0.1, 0.0])
    state = detect_contact_state(tumble, X0)
    assert state == detect_contact_state(tumble, X1) and len(state) == 1
    poses = [PN(X0, state), PN(X1, state)]
    bare = translation(X0, X1)
    tagged = translation(X0, X1)
    cps = environment_contact_points(tumble, X0, state)
    tagged.extra.update(contact_points=cps, modes=["making"] * len(cps), state_start=state)
    r = plan_robot_contacts(tumble, poses, [tagged], surface_discretization=8)
    assert r, r.reason
    (step,) = [s for s in r.steps if s.kind == "transfer"]
    assert step.finger_points == (None, None) and step.environment == ()
    assert step.k == pytest.approx(tumble.object.mass * tumble.gravity, rel=1e-6)
    r = plan_robot_contacts(tumble, poses, [bare], surface_discretization=8)
    assert r.status is RobotContactStatus.NO_PATH and "would penetrate" in r.reason


def test_lifting_the_box_inside_the_shelf_has_no_grasp(shelf):
    """Lifted 2 mm off the board and the wall, the box is free, but a finger disc fits neither
    beside the wall nor under the upper board: no two reachable points hold it alone, so the
    lift has no finger set that is a node at both poses."""
    X0 = shelf.X_WO_start
    X1 = X0 + [0.002, 0.002, 0.0]
    s0 = detect_contact_state(shelf, X0)
    poses = [PN(X0, s0), PN(X1, detect_contact_state(shelf, X1)), PN(X0, s0)]
    assert poses[1].state == frozenset()
    motions = [translation(X0, X1), Motion("prehensile", X1, X0)]
    r = plan_robot_contacts(shelf, poses, motions, surface_discretization=20)
    assert r.status is RobotContactStatus.NO_PATH
    assert "no finger set is stabilisable at both poses" in r.reason
    assert not any(v[0] == 1 for v in r.graph)  # not one node at the lifted pose


def test_prehensile_disabled_blocks_the_carry(shelf):
    no_grasp = replace(shelf, planner=replace(shelf.planner, prehensile=False))
    poses, motions = shelf_path(no_grasp)
    r = plan_robot_contacts(no_grasp, poses, motions, surface_discretization=12)
    assert r.status is RobotContactStatus.NO_PATH
    assert "prehensile moves are disabled" in r.reason


# ------------------------------------------------------------------- infeasibility bounds


def test_finger_support_is_the_maximum_over_the_force_sector():
    rng = np.random.default_rng(7)
    lam = rng.normal(size=(40, 3))
    lam /= np.linalg.norm(lam, axis=1)[:, None]
    P = rng.uniform(-0.2, 0.2, size=(5, 2))
    ang = rng.uniform(0, 2 * np.pi, size=5)
    N = np.column_stack([np.cos(ang), np.sin(ang)])
    mu, fmax, com, R = 0.6, 3.0, np.array([0.01, -0.02]), 0.15
    h = finger_support(lam, P, N, mu, fmax, com, R)
    # Dense samples of the sector: magnitudes 0..fmax, angles within atan(mu) of the normal.
    a = np.linspace(-math.atan(mu), math.atan(mu), 401)
    rho = np.linspace(0.0, fmax, 41)
    for i in range(5):
        base = math.atan2(N[i, 1], N[i, 0])
        F = rho[:, None, None] * np.stack([np.cos(base + a), np.sin(base + a)], axis=-1)[None]
        F = F.reshape(-1, 2)
        r = P[i] - com
        W = np.column_stack([F, (r[0] * F[:, 1] - r[1] * F[:, 0]) / R])
        best = (W @ lam.T).max(axis=0)
        assert np.all(h[:, i] >= best - 1e-12)
        assert np.all(h[:, i] <= best + 1e-3 * fmax)


def test_polar_directions_bound_the_environment():
    rng = np.random.default_rng(3)
    for m in (0, 1, 2, 4, 6):
        G = rng.normal(size=(m, 3))
        L = polar_directions(G)
        assert len(L) > 0
        np.testing.assert_allclose(np.linalg.norm(L, axis=1), 1.0)
        if m:
            assert np.all(L @ G.T <= 1e-9)


@pytest.mark.parametrize("which", ["tumble", "shelf"])
@pytest.mark.parametrize("margins", MARGINS, ids=["none", "margins"])
def test_refuted_finger_sets_are_infeasible(which, margins, request):
    """Every set the bounds refute is infeasible for a freshly built program (soundness, also
    with the margins' narrowed data), and the bounds do refute a good share of the infeasible
    pairs."""
    sc = request.getfixturevalue(which)
    poses, _ = tumble_path(sc, 4) if which == "tumble" else shelf_path(sc)
    pts = robot_contact_points(sc.object.polygon, 12)
    refuted = infeasible = 0
    ctx = Context(sc, pts, FINGER_RADIUS, None, Budget(None), margins)
    mu_f = sc.robot.friction * (1 - margins.friction)
    for pn in poses:
        X = np.asarray(pn.pose)
        env = _narrowed(environment_force_contacts(sc, X, pn.state), margins)
        pd = ctx.pose_data(0, X, pn.state)
        for fs in itertools.combinations(range(12), 2):
            fingers = []
            for i in fs:
                p_W, n_W, _ = _edge_geometry(sc, X, pts[i].edge, pts[i].s)
                fingers.append(finger_contact(f"f{i}", p_W, n_W, mu_f))
            fmax = sc.robot.max_force * (1 - margins.force)
            h = build_stabilization_program(env + fingers, sc.object.mass, sc.gravity, X[:2], fmax)
            feasible = solve(h, diagnose=False).feasible
            infeasible += not feasible
            if pd.bound.refutes(fs):
                refuted += 1
                assert not feasible, (pn.pose, fs)
    assert refuted >= 0.5 * infeasible > 0


# ---------------------------------------------------------------------- force closure, Fig. 2


def test_force_closure_known_cases():
    # Antipodal squeeze of a unit square: closure iff the connecting line is inside both cones.
    left, right = [-0.5, 0.0], [0.5, 0.0]
    n_l, n_r = [1.0, 0.0], [-1.0, 0.0]
    assert is_force_closure([left, right], [n_l, n_r], 0.3)
    # Offset by dy: needs mu > dy / 1 (the line's slope).
    assert is_force_closure([left, [0.5, 0.25]], [n_l, n_r], 0.3)
    assert not is_force_closure([left, [0.5, 0.35]], [n_l, n_r], 0.3)
    # Two fingers on the same side never close; one finger never does.
    assert not is_force_closure([[-0.5, -0.2], [-0.5, 0.2]], [n_l, n_l], 0.9)
    assert not is_force_closure([left], [n_l], 0.9)


def test_robot_contact_space_classes(tumble):
    """Tilted on its corner the box needs a hand; a cell's class agrees with the nodes."""
    poses, motions = tumble_path(tumble, 4)
    pn = poses[2]
    space = robot_contact_space(tumble, pn.pose, pn.state, 12)
    cells = space.cells
    assert cells[0][0] == "unstable"  # no hand: it falls back (not at the balance point)
    r = plan_robot_contacts(tumble, poses, motions, surface_discretization=12)
    for a, row in enumerate(cells):
        for b, cls in enumerate(row):
            c = (None if a == 0 else a - 1, None if b == 0 else b - 1)
            assert ((2, c) in r.graph) == (cls in ("one_hand", "other_hand_free", "two_hands"))
            if cls == "other_hand_free":
                assert cells[a][0] == "one_hand" or cells[0][b] == "one_hand"
            if cls == "two_hands":
                assert cells[a][0] != "one_hand" and cells[0][b] != "one_hand"
    flat = {cls for row in cells for cls in row}
    assert {"one_hand", "inaccessible", "unstable"} <= flat


def test_rcg_figure_png(tumble):
    from hierplan.viz.rcg_figure import class_grid, rcg_png

    poses, _ = tumble_path(tumble, 4)
    png = rcg_png(tumble, poses[2].pose, poses[2].state, 12, dpi=40)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    space = robot_contact_space(tumble, poses[2].pose, poses[2].state, 12)
    grid = class_grid(space)
    assert grid.shape == (13, 13)
    # grid[c2][c1]: the transpose of cells[c1][c2]; the pair space is symmetric.
    np.testing.assert_array_equal(grid, grid.T)


def test_rcg_command_rejects_bad_input_and_writes_nothing(tmp_path, repo):
    from hierplan import cli

    out = tmp_path / "out"
    args = ["rcg", str(repo / "models" / "tumble.yaml"), "--pose-index", "0", "--out", str(out)]
    assert cli.main([*args, "--surface-discretization", "1"]) == 2
    assert cli.main([*args[:1], str(tmp_path / "missing.yaml"), *args[2:]]) == 2
    assert not out.exists()
