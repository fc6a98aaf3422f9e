"""Execution layer: the planar plant, the plan reader, the IV-D controller and simulate()."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from hierplan.collision import CollisionWorld
from hierplan.execution.controller import (
    ControllerParams,
    motion_progress,
    pivot_point,
    point_velocity_at,
    resolve_plan,
)
from hierplan.execution.handmade import (
    DELETE,
    TIPPED,
    finger,
    push_plan,
    push_scenario,
    tilt_plan,
    tilt_scenario,
    tumble90_plan,
    tumble90_scenario,
    with_change,
)
from hierplan.execution.outcome import follows_sequence
from hierplan.execution.plan_reader import loads_plan, parse_plan
from hierplan.execution.plant import (
    PlantParams,
    add_planar_system,
    build_planar_plant,
    combined_friction_partner,
)
from hierplan.execution.routes import finger_route, inflate_convex, segment_enters
from hierplan.execution.simulate import simulate
from hierplan.geometry import cross2, rotate_pose_about, rotate_vectors, transform_points
from hierplan.motion import Motion
from hierplan.plan_file import PlanFileError

# ------------------------------------------------------------------------------ the plant


def test_planar_joint_maps_planner_poses_to_the_world_xz_plane(tumble):
    h, ctx = build_planar_plant(tumble)
    pc = h.plant.GetMyMutableContextFromRoot(ctx)
    X = np.array([0.12, 0.31, 0.7])
    h.set_object_pose(pc, X)
    X_WB = h.plant.EvalBodyPoseInWorld(pc, h.object_body)
    p_O = tumble.object.polygon.vertices
    expected = transform_points(X, p_O)
    for p, e in zip(p_O, expected, strict=True):
        w = X_WB.multiply([p[0], 0.0, p[1]])
        np.testing.assert_allclose(w, [e[0], 0.0, e[1]], atol=1e-12)
    np.testing.assert_allclose(h.object_pose(pc), X)


def test_object_mass_and_planar_inertia_come_from_the_scenario(tumble):
    h, ctx = build_planar_plant(tumble)
    M = h.object_body.default_spatial_inertia()
    assert M.get_mass() == pytest.approx(tumble.object.mass)
    np.testing.assert_allclose(M.get_com(), 0.0, atol=1e-15)
    I = M.CalcRotationalInertia().CopyToFullMatrix3()
    # rotation about world -y (body y) is the only rotational freedom: I_yy is the planar moment
    # of a uniform 0.16 x 0.20 lamina, m (w^2 + h^2) / 12.
    assert I[1, 1] == pytest.approx(1.0 * (0.16**2 + 0.20**2) / 12.0)
    assert I[1, 1] == pytest.approx(tumble.object.inertia)
    assert M.IsPhysicallyValid()


def test_combined_friction_of_every_pair_equals_the_scenario(tumble):
    h, ctx = build_planar_plant(tumble)
    inspector = h.scene_graph.model_inspector()

    def mu(gid):
        return inspector.GetProximityProperties(gid).GetProperty("material", "coulomb_friction")

    def combined(a, b):
        fa, fb = mu(a).dynamic_friction(), mu(b).dynamic_friction()
        return 2 * fa * fb / (fa + fb)

    obj = h.object_geometries[0]
    for o in tumble.obstacles:
        assert combined(obj, h.obstacle_geometries[o.name]) == pytest.approx(o.friction)
    for g in h.finger_geometries:
        assert combined(obj, g) == pytest.approx(tumble.robot.friction)
    assert combined_friction_partner(0.0, 0.8) == 0.0


def test_tamsi_is_refused():
    with pytest.raises(ValueError, match="tamsi"):
        PlantParams(discrete_contact_approximation="tamsi")


def _run_plant(scenario, finger_targets, T, X0=None, P0=None, params=None):
    b = DiagramBuilder()
    h = add_planar_system(b, scenario, params)
    n = scenario.robot.fingers
    xd = np.zeros(4 * n)
    for (ix, iz), p in zip(h.finger_state_indices(), finger_targets, strict=True):
        xd[ix], xd[iz] = p
    src = b.AddSystem(ConstantVectorSource(xd))
    b.Connect(src.get_output_port(), h.desired_state_input_port())
    log = b.AddSystem(VectorLogSink(2 * n, h.params.time_step))
    b.Connect(
        h.plant.get_generalized_contact_forces_output_port(h.finger_instance),
        log.get_input_port(),
    )
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    pc = h.plant.GetMyMutableContextFromRoot(ctx)
    if X0 is not None:
        h.set_object_pose(pc, X0)
    h.set_finger_positions(pc, finger_targets if P0 is None else P0)
    sim.AdvanceTo(T)
    return h, pc, log.FindLog(ctx).data()


def test_box_rests_on_the_table_without_sinking_and_fingers_hold_still():
    sc = push_scenario()
    park = [[-0.3, 0.3]]
    h, pc, _ = _run_plant(sc, park, 1.0)
    X = h.object_pose(pc)
    assert abs(X[0]) < 1e-4 and abs(X[2]) < 1e-3
    depth = CollisionWorld.from_scenario(sc).penetration_depth(X)
    assert depth < 5e-4  # the corner spheres hold the face up
    # gravity is off on the fingers: the PD loop holds its target without sag
    np.testing.assert_allclose(h.finger_positions(pc), park, atol=1e-6)


def test_free_fall_follows_gravity():
    sc = push_scenario()
    h, pc, _ = _run_plant(sc, [[-0.3, 0.3]], 0.1, X0=[0.0, 0.2, 0.0])
    # 0.1 s of free fall from 0.2 m: y = 0.2 - g t^2 / 2 (discrete steps lag by O(g t dt))
    assert h.object_pose(pc)[1] == pytest.approx(0.2 - 0.5 * 9.81 * 0.1**2, abs=2e-3)


@pytest.mark.parametrize("push", [0.7, 1.4])
def test_finger_push_against_coulomb_friction(push):
    """A finger target ``F / kp`` inside the face presses with ``F = push * mu m g``.

    Below friction the box stays; above it the box slides until the PD force has dropped to
    ``mu m g``, i.e. by ``(F - mu m g) / kp``.
    """
    sc = push_scenario()
    params = PlantParams()
    mu_mg = 0.5 * 0.5 * 9.81
    force = push * mu_mg
    contact_x = -0.05 - params.finger_radius
    target = [contact_x + force / params.finger_kp, 0.05]
    h, pc, forces = _run_plant(sc, [target], 0.6, P0=[[contact_x, 0.05]], params=params)
    moved = h.object_pose(pc)[0]
    if push > 1:
        assert moved == pytest.approx((force - mu_mg) / params.finger_kp, abs=3e-4)
        assert -forces[0, -1] == pytest.approx(mu_mg, rel=0.1)
    else:
        assert abs(moved) < 1e-4
        assert -forces[0, -1] == pytest.approx(force, rel=0.1)


# ------------------------------------------------------------------------- the plan reader


def test_reader_reads_a_hand_made_plan():
    sc = push_scenario()
    doc = push_plan(sc)
    plan = loads_plan(json.dumps(doc), "push.json")
    assert plan.num_fingers == 1 and len(plan.steps) == 4
    assert [s.kind for s in plan.steps] == ["start", "transit", "transfer", "transit"]
    tr = plan.steps[2]
    assert tr.motion.type == "translation" and tr.motion.pivot_W is None
    np.testing.assert_allclose(tr.fingers[0].f_W, [3.0, 0.0])
    assert tr.environment[0].mode == "sliding"
    assert plan.state_sequence() == [plan.contact_states[0]]


_BAD = [
    # checked by the format's reader (hierplan.plan_file), seen through the execution layer
    (["format"], "hierplan.plan/2", r"bad\.json: format: must be 'hierplan.plan/1'"),
    (["steps", 1, "contact_state"], 3, r"steps\[1\]\.contact_state: is 3 but"),
    (["steps", 2, "motion"], None, r"steps\[2\]\.motion: a transfer step needs its motion"),
    (["steps", 1, "fingers"], [None, None], r"steps\[1\]\.fingers: has 2 entries"),
    (["contact_states"], DELETE, r"missing required field\(s\) contact_states"),
    # checked by the execution layer
    (["steps", 2, "motion", "k"], -1.0, r"steps\[2\]\.motion\.k: must be positive"),
    (["steps", 0, "kind"], "transit", r"steps\[0\]\.kind: the first step must be 'start'"),
    (["steps", 1, "kind"], "start", r"steps\[1\]\.kind: only the first step may be 'start'"),
    (
        ["steps", 3, "fingers"],
        [{"edge": "e3", "s": 0.07, "point": [0.05, 0.03], "force": [0, 0]}],
        r"steps\[3\]\.fingers: the first and last steps must have no fingers",
    ),
]


@pytest.mark.parametrize(("path", "value", "message"), _BAD)
def test_reader_rejects_malformed_plans_naming_the_field(path, value, message):
    doc = with_change(push_plan(push_scenario()), path, value)
    with pytest.raises(PlanFileError, match=message):
        parse_plan(doc, "bad.json")


def test_reader_reports_json_syntax_errors_with_position():
    with pytest.raises(PlanFileError, match=r"bad\.json: line 2, column 2: invalid JSON"):
        loads_plan('{"format":\n ,}', "bad.json")


def test_plan_inconsistent_with_the_scenario_is_refused():
    sc = push_scenario()
    doc = push_plan(sc)
    far = with_change(doc, ["steps", 1, "fingers", 0, "point"], [0.3, 0.3])
    with pytest.raises(PlanFileError, match=r"fingers\[0\]\.point: .* m from e3"):
        resolve_plan(sc, parse_plan(far), ControllerParams())
    moved = with_change(doc, ["steps", 2, "fingers", 0], finger(sc, sc.X_WO_start, 3, 0.02, [3, 0]))
    with pytest.raises(PlanFileError, match="must keep the previous step's finger contacts"):
        resolve_plan(sc, parse_plan(moved), ControllerParams())
    failed = with_change(
        with_change(with_change(doc, ["status"], "no_plan"), ["steps"], []),
        ["failure"],
        {"stage": "robot_contact", "reason": "no path"},
    )
    with pytest.raises(PlanFileError, match="status 'no_plan'"):
        resolve_plan(sc, parse_plan(failed), ControllerParams())


# ------------------------------------------------------------------------------ controller


def test_push_signs_follow_dc_dot_f():
    """The pushing finger of the tilt pushes (dc . f > 0); on the way back it backs off."""
    sc = tilt_scenario()
    steps = resolve_plan(sc, parse_plan(tilt_plan(sc)), ControllerParams())
    assert steps[2].push_sign[0] == 1.0 and steps[3].push_sign[0] == -1.0
    assert steps[2].push_sign[1] == 0.0  # finger 1 is off the object
    # durations follow the documented speeds: 0.35 rad at 0.5 rad/s
    assert steps[2].duration == pytest.approx(0.35 / 0.5)


@pytest.mark.parametrize("kind", ["translation", "rotation", "prehensile"])
def test_progress_and_point_velocities_follow_the_planned_motion(kind):
    """The progress of the planned pose at s is s; the velocity the controller feeds forward
    for an object point is the derivative of that point along the motion (central
    differences); a rotation's pivot, carried with the object, stays where it is."""
    X0 = np.array([0.1, 0.2, 0.3])
    if kind == "rotation":
        from hierplan.geometry import rotate_pose_about

        pivot = np.array([0.15, 0.1])
        m = Motion("rotation", X0, rotate_pose_about(X0, pivot, -0.4), pivot)
    elif kind == "translation":
        m = Motion("translation", X0, X0 + [0.05, -0.02, 0.0])
    else:
        m = Motion("prehensile", X0, X0 + [0.05, 0.1, 0.2])
    p_O = np.array([0.03, -0.07])
    h = 1e-6
    for s in (0.0, 0.25, 1.0):
        X = m.pose_at(s)
        assert motion_progress(m, X, 0.1) == pytest.approx(s, abs=1e-12)
        p = transform_points(X, p_O)
        ahead = transform_points(m.pose_at(s + h), p_O)
        behind = transform_points(m.pose_at(s - h), p_O)
        np.testing.assert_allclose(
            point_velocity_at(m, X, p, 2.0), 2.0 * (ahead - behind) / (2 * h), atol=1e-6
        )
        if kind == "rotation":
            np.testing.assert_allclose(pivot_point(m, X), pivot, atol=1e-12)


def test_finger_routes_go_around_the_object_and_above_the_table():
    sc = push_scenario()
    X = sc.X_WO_start
    obj = sc.object.polygon.at(X)
    margin = 0.015
    start = np.array([-0.05 - margin, 0.02])  # off the left face
    goal = np.array([0.05 + margin, 0.02])  # off the right face
    route = finger_route(start, goal, obj, [o.polygon.vertices for o in sc.obstacles], margin, 0.01)
    inflated = inflate_convex(obj, 0.999 * margin)
    assert not any(
        segment_enters(a, b, inflated) for a, b in zip(route[:-1], route[1:], strict=True)
    )
    assert route[:, 1].min() >= 0.0  # over the top, not through the table
    # the shortest way over the 0.1 m cube (top at y = 0.1): up to the inflated top-left
    # corner, across the top, down from the top-right corner
    length = float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
    assert length == pytest.approx(2 * (0.1 + margin - 0.02) + (0.1 + 2 * margin), abs=1e-9)


# ----------------------------------------------------------------------------- simulation


@pytest.fixture(scope="module")
def push_result():
    sc = push_scenario()
    return sc, simulate(sc, parse_plan(push_plan(sc)))


def test_push_plan_reaches_the_goal(push_result):
    sc, r = push_result
    assert r and r.success and r.reason == ""
    assert r.position_error < 5e-3 and r.angle_error < math.radians(1.0)
    assert r.states_followed and r.missing_state is None
    assert r.steps_completed == r.num_steps == 3 and r.timeouts == []
    assert r.max_penetration < 1e-3 and r.max_finger_penetration < 2e-3
    # the push needs more than mu m g = 2.45 N and stays within max_force
    assert 2.45 < r.peak_finger_forces[0] <= sc.robot.max_force
    assert r.within_force_limit
    assert r.sim_time > 2.0 and r.wall_time > 0


def test_execution_report_is_json(push_result):
    _, r = push_result
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["success"] is True and d["contact_states"]["followed"] is True
    assert d["final_pose"] == pytest.approx(r.X_final.tolist())
    assert d["timing"]["realtime_factor"] == pytest.approx(r.sim_time / r.wall_time)
    assert d["trajectory"]["t"][0] == pytest.approx(0.0)
    assert d["trajectory"]["pose"][-1] == pytest.approx(r.X_final.tolist())


def test_push_fails_when_the_fingers_are_too_weak():
    """max_force 2 N < mu m g = 2.45 N: the box cannot slide, the transfer times out."""
    sc = push_scenario(max_force=2.0)
    r = simulate(sc, parse_plan(push_plan(sc)))
    assert not r
    assert r.position_error > 0.09
    assert r.timeouts == [2]
    assert "from the goal" in r.reason
    # the x actuator saturates at max_force: the finger pushes as hard as it may, no harder
    assert 1.9 <= r.peak_finger_forces[0] <= 2.0 * 1.05


def test_tilt_plan_passes_through_the_tipped_state():
    sc = tilt_scenario()
    r = simulate(sc, parse_plan(tilt_plan(sc)))
    assert r.success, r.summary()
    assert r.states_followed
    assert r.trajectory.X_WO[:, 2].min() < -0.3
    tipped = parse_plan(tilt_plan(sc)).contact_states[1]
    assert any(s == tipped for s, _, _ in r.observed_states)


def test_tumble_past_the_balance_angle_lands_on_the_side():
    """Gravity takes over after -0.46 rad; the second finger (dc . f < 0) catches the box."""
    sc = tumble90_scenario()
    plan = parse_plan(tumble90_plan(sc))
    steps = resolve_plan(sc, plan, ControllerParams())
    assert steps[4].push_sign == (1.0, -1.0)
    r = simulate(sc, plan)
    assert r.success, r.summary()
    assert r.states_followed and r.timeouts == []
    assert r.max_penetration < 1e-3 and r.within_force_limit


def test_a_planned_state_that_never_happens_is_reported_missing(push_result):
    """Claiming the pushed cube tips on its corner: the simulated push never shows it."""
    sc, _ = push_result
    doc = push_plan(sc)
    doc["contact_states"].append(TIPPED)
    doc["steps"][2]["contact_state"] = 1
    r = simulate(sc, parse_plan(doc))
    assert r.success and not r.states_followed
    assert r.missing_state == parse_plan(doc).contact_states[1]


def test_follows_sequence_needs_order():
    a, b, c = frozenset({"a"}), frozenset({"b"}), frozenset({"c"})
    assert follows_sequence([a, b, c], [a, c, b, a, c]) == (True, None)
    assert follows_sequence([a, b, c], [c, b, a]) == (False, b)


# ------------------------------------------------------------------------------------ CLI


def _write_push_files(tmp_path, max_force=10.0, doc=None):
    from hierplan.execution.handmade import PUSH_YAML, TABLE

    sc_path = tmp_path / "push.yaml"
    sc_path.write_text(PUSH_YAML.format(max_force=max_force) + TABLE.format(table_mu=0.5))
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(doc or push_plan(push_scenario(max_force))))
    return sc_path, plan_path


def test_cli_simulate_writes_the_report_and_exits_0_at_the_goal(tmp_path, capsys):
    from hierplan.cli import main

    sc_path, plan_path = _write_push_files(tmp_path)
    code = main(
        ["simulate", str(sc_path), str(plan_path), "--out", str(tmp_path / "o"), "--no-html"]
    )
    assert code == 0
    report = json.loads((tmp_path / "o" / "execution.json").read_text())
    assert report["success"] is True and report["position_error_m"] < 5e-3
    assert not (tmp_path / "o" / "execution.html").exists()
    assert "SUCCESS: push" in capsys.readouterr().out


def test_cli_simulate_exits_1_when_the_goal_is_missed(tmp_path):
    from hierplan.cli import main

    sc_path, plan_path = _write_push_files(tmp_path, max_force=2.0)
    code = main(["simulate", str(sc_path), str(plan_path), "--out", str(tmp_path), "--no-html"])
    assert code == 1
    assert json.loads((tmp_path / "execution.json").read_text())["success"] is False


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ((["scenario"], "tumble"), "the plan is for 'tumble', not 'push'"),
        ((["steps", 1, "fingers", 0, "edge"], "v1"), r"edge: must be a feature name e<i>"),
    ],
)
def test_cli_simulate_exits_2_on_a_bad_plan(tmp_path, capsys, change, message):
    from hierplan.cli import main

    doc = with_change(push_plan(push_scenario()), *change)
    sc_path, plan_path = _write_push_files(tmp_path, doc=doc)
    code = main(["simulate", str(sc_path), str(plan_path), "--out", str(tmp_path / "o")])
    assert code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_parked_fingers_wait_clear_of_the_objects_later_motion():
    """Before the tumble the fingers wait above the whole sweep of the box, not just its top."""
    from hierplan.execution.controller import default_finger_parks, swept_polygons
    from hierplan.execution.routes import point_inside

    sc = tumble90_scenario()
    params = ControllerParams()
    steps = resolve_plan(sc, parse_plan(tumble90_plan(sc)), params)
    sweeps = swept_polygons(sc, steps, 0.01)
    assert len(sweeps) == len(steps) and sweeps[-1] == []
    parks = default_finger_parks(sc, params, sweeps[0])
    # the 0.08 x 0.16 box turning about (0.04, 0) reaches sqrt(0.08^2 + 0.16^2) = 0.179 m up
    assert parks[:, 1].min() > 0.179 + 0.01
    assert not any(point_inside(p, q, 0.0) for p in parks for q in sweeps[0])
    unswept = default_finger_parks(sc, params)
    assert unswept[:, 1] == pytest.approx(0.16 + params.park_distance)


def test_a_finger_whose_whole_normal_is_swept_parks_above_the_object():
    """A finger leaving the right face low down, where the box will tumble over it: every
    point out along the normal lies in the later sweep, so it parks above the box, clear of the
    sweep, and gets there around the box (no segment of its route enters the box)."""
    from hierplan.execution.controller import ObjectContact, is_clear, leave_route
    from hierplan.execution.routes import segment_enters

    sc = tumble90_scenario()
    params = ControllerParams()
    X = np.array(sc.start)
    poly = sc.object.polygon
    c = ObjectContact(1, 0.02, poly.edge_point(1, 0.02), poly.normals[1].copy(), np.zeros(2))
    # the box lying on its right face after the tumble covers x in [0.04, 0.2], y in [0, 0.08]
    lying = np.array([[0.03, -0.01], [0.6, -0.01], [0.6, 0.09], [0.03, 0.09]])
    paths, park = leave_route(params, 0.005, 1 / 800, 0.0, X, c, [lying], sc)
    assert is_clear(park, [lying]) and park[1] > 0.16 + params.park_distance - 1e-9
    way = np.vstack([p.waypoints for p in paths])
    V = poly.at(X)
    assert not any(segment_enters(a, b, V) for a, b in zip(way[:-1], way[1:], strict=True))
    # without the scenario (no way to go around) it keeps the old park on the normal
    _, fallback = leave_route(params, 0.005, 1 / 800, 0.0, X, c, [lying])
    assert fallback[0] == pytest.approx(0.04 + 0.005 + params.park_distance)


def test_an_arriving_finger_first_leaves_the_object_it_waited_too_close_to():
    """A finger waiting 3 mm under the overhang of a tilted box: its route to its contact
    starts where it is, steps out of the inflated box along the nearest face's normal and
    never enters the box."""
    from hierplan.execution.controller import ObjectContact, arrive_route, escape_point
    from hierplan.execution.routes import inflate_convex, point_inside, segment_enters

    sc = tilt_scenario()
    params = ControllerParams()
    X = rotate_pose_about(np.array(sc.start), np.array([0.04, 0.0]), -0.3)
    poly = sc.object.polygon
    V = poly.at(X)
    # 3 mm plus the finger radius below the middle of the right face (it faces down-right)
    n1 = rotate_vectors(X[2], poly.normals[1])
    start = 0.5 * (V[1] + V[2]) + (0.005 + 0.003) * n1
    c = ObjectContact(3, 0.05, poly.edge_point(3, 0.05), poly.normals[3].copy(), np.zeros(2))
    way = np.vstack([p.waypoints for p in arrive_route(sc, params, 0.005, 1 / 800, 0.0, start,
                                                       X, c)])  # fmt: skip
    np.testing.assert_allclose(way[0], start)
    out = escape_point(start, V, 0.005 + params.clearance)
    np.testing.assert_allclose(way[1], out)
    assert not point_inside(out, inflate_convex(V, 0.005 + params.clearance), 0.0)
    assert float((out - start) @ n1) > 0 and abs(float(cross2(n1, out - start))) < 1e-9
    assert not any(segment_enters(a, b, V) for a, b in zip(way[:-1], way[1:], strict=True))


@pytest.mark.parametrize("name", ["push_plan", "tumble_plan", "grasp_plan"])
def test_plans_written_for_the_validator_execute(name):
    """The validator's hand-made plans (a push, a one-finger tumble, a prehensile lift) reach
    their goals in simulation: an independent author of the same file format."""
    import plan_builders

    sc, doc = getattr(plan_builders, name)()
    r = simulate(sc, parse_plan(doc, name))
    assert r.success and r.states_followed, r.summary()
    assert r.within_force_limit


def test_grasp_squeeze_adds_no_net_force_or_torque():
    from hierplan.execution.controller import ObjectContact, grasp_squeeze

    def contact(p):
        return ObjectContact(0, 0.0, np.array(p), np.array([0.0, 1.0]), np.zeros(2))

    X = np.array([0.3, 0.2, 0.4])
    cs = [contact([-0.125, 0.038]), contact([0.125, -0.038])]
    f = grasp_squeeze(X, cs, 4.0)
    p = transform_points(X, np.array([c.p_O for c in cs]))
    np.testing.assert_allclose(f[0] + f[1], 0.0, atol=1e-12)
    torque = sum(float(cross2(pi - X[:2], fi)) for pi, fi in zip(p, f, strict=True))
    assert torque == pytest.approx(0.0, abs=1e-12)
    assert float(np.hypot(*f[0])) == pytest.approx(4.0)
    assert float(f[0] @ (p[1] - p[0])) > 0  # towards the other finger
    # one finger alone (or three) gets nothing
    assert all(np.all(v == 0) for v in grasp_squeeze(X, [cs[0], None], 4.0))


def _run_to_transit_phase0(sc, plan):
    """A simulation of tumble90 advanced to step 3 (the transit bringing finger 1), phase 0."""
    from hierplan.execution.simulate import build_simulation

    setup = build_simulation(sc, plan)
    sim, ctrl = setup.simulator, setup.controller
    ctx = sim.get_mutable_context()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    sim.Initialize()
    while True:
        sim.AdvanceTo(ctx.get_time() + 0.01)
        ex = ctrl.executor_state(cctx)
        if ex.step == 3 and ex.entered:
            return setup, ex
        assert ctx.get_time() < 10.0, "the transit never started"


def test_a_kept_finger_holds_the_tilted_box_alone_while_the_new_finger_travels():
    """tumble90: after the tilt (finger 0 pushes 2 N) a transit brings finger 1 onto the top
    edge. While finger 1 travels (phase 0) finger 0 holds with the tilt's force as its
    reference, not the transit's 0.3 N, and keeps the box on its corner near the pose where
    the transit began: it arrives turning (it overshoots by 0.03 rad, which only gravity can
    undo against a finger on the left face) and is back within 0.015 rad when finger 1 lands."""
    sc = tumble90_scenario()
    plan = parse_plan(tumble90_plan(sc))
    setup, ex = _run_to_transit_phase0(sc, plan)
    sim, ctrl, h = setup.simulator, setup.controller, setup.handles
    ctx = sim.get_mutable_context()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    pctx = h.plant.GetMyContextFromRoot(ctx)
    assert ex.phase == 0 and ex.routes[1] and not ex.routes[0]
    np.testing.assert_allclose(ex.contacts[0].f_O, ctrl.steps[2].fingers[0].f_O)  # the tilt's
    X_hold = ex.X_hold.copy()
    arrival = ex.routes[1][-1].t_end
    worst = 0.0
    while ctx.get_time() < arrival:
        sim.AdvanceTo(ctx.get_time() + 0.02)
        assert ctrl.executor_state(cctx).phase == 0
        X = h.object_pose(pctx)
        worst = max(worst, abs(X[2] - X_hold[2]), float(np.hypot(*(X[:2] - X_hold[:2]))))
    assert worst < 0.04
    assert abs(h.object_pose(pctx)[2] - X_hold[2]) < 0.015


def test_a_box_held_on_its_corner_is_turned_back_after_a_kick():
    """The same transit: kick the box at 1 rad/s back towards upright about its pivot; the
    holding finger's tilt feedback stops it within 0.01 rad and has it back within 0.005 rad
    of the held pose when finger 1 lands, the pivot kept (a finger merely holding its
    position, as before, leaves it 0.013 rad off)."""
    sc = tumble90_scenario()
    plan = parse_plan(tumble90_plan(sc))
    setup, ex = _run_to_transit_phase0(sc, plan)
    sim, ctrl, h = setup.simulator, setup.controller, setup.handles
    ctx = sim.get_mutable_context()
    pctx = h.plant.GetMyMutableContextFromRoot(ctx)
    X = h.object_pose(pctx)
    pivot = transform_points(X, sc.object.polygon.vertices[1])
    r = X[:2] - pivot
    h.plant.SetVelocities(pctx, h.object_instance, np.array([-r[1], r[0], 1.0]))
    arrival = ex.routes[1][-1].t_end
    worst = 0.0
    while ctx.get_time() < arrival:
        sim.AdvanceTo(ctx.get_time() + 0.02)
        worst = max(worst, abs(h.object_pose(pctx)[2] - ex.X_hold[2]))
    X = h.object_pose(pctx)
    assert ctrl.executor_state(ctrl.GetMyContextFromRoot(ctx)).step == 3
    assert worst < 0.01 and abs(X[2] - ex.X_hold[2]) < 0.005
    np.testing.assert_allclose(transform_points(X, sc.object.polygon.vertices[1]), pivot, atol=2e-3)
