"""The independent plan validator: hand-made valid plans pass, each kind of corruption is caught."""

from __future__ import annotations

import ast
import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from plan_builders import (
    G,
    box_scenario,
    grasp_plan,
    push_plan,
    resting_plan,
    tumble_plan,
)

from hierplan.cli import main
from hierplan.plan_file import Plan, write_plan
from hierplan.problem import loads_scenario
from hierplan.validate_plan import Tolerances, penetration_depths, validate_plan

REPO = Path(__file__).resolve().parents[1]


def _check(scenario, d, **tol):
    return validate_plan(scenario, Plan.from_dict(d), Tolerances(**tol))


def _checks(report, step=None):
    return {v.check for v in report.violations if step is None or v.step == step}


@pytest.mark.parametrize("builder", [resting_plan, push_plan, tumble_plan, grasp_plan])
def test_hand_made_plans_are_valid(builder):
    scenario, d = builder()
    report = _check(scenario, d)
    assert report, [str(v) for v in report.violations]
    assert report.steps == len(d["steps"])
    assert report.max_equilibrium_residual < 1e-12
    assert report.max_penetration < 1e-12


def test_transfers_are_sampled_finely():
    scenario, d = tumble_plan()
    report = _check(scenario, d)
    # the -90 degree tumble about a corner: the far vertex travels (pi / 2) * 0.256 m
    reach = math.hypot(0.16, 0.20)
    assert report.samples >= (math.pi / 2) * reach / Tolerances().sample_step


# ------------------------------------------------------------------------------ corruptions


def test_wrong_force_breaks_equilibrium():
    scenario, d = push_plan()
    d["steps"][2]["fingers"][0]["force"][0] += 0.5
    report = _check(scenario, d)
    assert _checks(report) == {"equilibrium"}
    assert report.violations[0].step == 2
    assert "eq. (3)" in report.violations[0].message


def test_static_step_with_unbalanced_torque():
    scenario, d = resting_plan()
    d["steps"][0]["environment"][0]["force"] = [0.0, 0.6 * G]
    d["steps"][0]["environment"][1]["force"] = [0.0, 0.4 * G]
    report = _check(scenario, d)
    assert _checks(report, 0) == {"equilibrium"}
    assert "static equilibrium" in report.violations[0].message


def test_friction_cone_violated_at_rest():
    scenario, d = resting_plan()
    # balanced (forces and torque) but 3 N of tangential force > mu * 4.905 N
    d["steps"][0]["environment"][0]["force"] = [3.0, 0.5 * G]
    d["steps"][0]["environment"][1]["force"] = [-3.0, 0.5 * G]
    report = _check(scenario, d)
    assert _checks(report) == {"friction"}
    assert len(report.violations) == 2
    # inside the cone: 2 N < 2.45 N passes
    d["steps"][0]["environment"][0]["force"] = [2.0, 0.5 * G]
    d["steps"][0]["environment"][1]["force"] = [-2.0, 0.5 * G]
    assert _check(scenario, d)


def test_finger_friction_and_pulling():
    scenario, d = push_plan()
    d["steps"][1]["fingers"][0]["force"] = [-1.0, 0.0]  # pulls on the left side
    d["steps"][1]["environment"][0]["force"] = [0.5, 0.5 * G - 0.3125]
    report = _check(scenario, d)
    assert "friction" in _checks(report, 1)
    assert any("pulls" in v.message for v in report.violations)


def test_sliding_friction_must_oppose_the_slip():
    scenario, d = push_plan()
    for e in d["steps"][2]["environment"]:
        e["force"][0] = -e["force"][0]  # friction along the slip
    report = _check(scenario, d)
    assert "friction" in _checks(report, 2)
    assert any("oppose the slip" in v.message for v in report.violations)


def test_contact_mode_must_match_the_motion():
    scenario, d = push_plan()
    d["steps"][2]["environment"][0]["mode"] = "sticking"
    report = _check(scenario, d)
    assert "mode" in _checks(report, 2)
    scenario, d = tumble_plan()
    d["steps"][2]["environment"][0]["mode"] = "sliding"  # the pivot does not move
    assert "mode" in _checks(_check(scenario, d), 2)
    scenario, d = resting_plan()
    d["steps"][0]["environment"][0]["mode"] = "sliding"
    assert "mode" in _checks(_check(scenario, d), 0)


def test_force_bound():
    _, d = push_plan()
    fx = d["steps"][2]["fingers"][0]["force"][0]
    assert 5.0 < fx < 6.0
    report = _check(box_scenario([0.1, 0.1, 0.0], max_force=5.0), d)
    assert _checks(report) == {"force_bound"}
    assert report.violations[0].step == 2
    assert _check(box_scenario([0.1, 0.1, 0.0], max_force=6.0), d)


def test_penetrating_pose():
    scenario, d = push_plan()
    for step in d["steps"][2:]:
        step["pose"][1] -= 0.002
    scenario = box_scenario([0.1, 0.098, 0.0])
    report = _check(scenario, d)
    assert "penetration" in _checks(report, 2) and "penetration" in _checks(report, 3)
    assert report.max_penetration == pytest.approx(0.002, abs=1e-9)


def test_penetration_along_a_transfer_between_free_poses():
    scenario, d = tumble_plan()
    # a small lamp that the top-right corner sweeps through at about 20 degrees of the tumble,
    # clear of the box at both ends of the motion
    text = f"""
name: box
object: {{vertices: {scenario.object.polygon.vertices.tolist()}, mass: 1.0}}
obstacles:
  - {{name: table, vertices: [[-0.4, -0.05], [0.8, -0.05], [0.8, 0.0], [-0.4, 0.0]],
      friction: 0.5}}
  - {{name: lamp, vertices: [[0.145, 0.183], [0.155, 0.183], [0.155, 0.193], [0.145, 0.193]],
      friction: 0.5}}
robot: {{fingers: 2, friction: 0.8, max_force: 20.0}}
start: [0.0, 0.10, 0.0]
goal: {list(scenario.goal)}
"""
    lamp = loads_scenario(text, check_physics=False)
    report = _check(lamp, d)
    assert _checks(report) == {"penetration"}
    assert report.violations[0].step == 2
    assert "the motion penetrates lamp" in report.violations[0].message


def test_teleporting_finger_in_a_transfer():
    scenario, d = push_plan()
    f = d["steps"][2]["fingers"][0]
    f["s"] = 0.10
    f["point"] = [-0.08, 0.10]
    report = _check(scenario, d)
    assert "transfer" in _checks(report, 2)
    assert any("does not keep its object-frame contact" in v.message for v in report.violations)


def test_bad_transits():
    scenario, d = push_plan()
    # finger 0 slides from s = 0.15 to s = 0.12 in a transit without leaving the object
    moved = copy.deepcopy(d["steps"][1])
    moved["fingers"][0].update(s=0.12, point=[-0.08, 0.08])
    d["steps"].insert(2, moved)
    d["steps"][3]["fingers"][0].update(s=0.12, point=[-0.08, 0.08])
    report = _check(scenario, d)
    assert "transit" in _checks(report, 2)
    assert any("c_i = d_i or one of them none" in v.message for v in report.violations)

    scenario, d = push_plan()
    d["steps"][1]["pose"][0] += 0.01  # a transit that moves the object
    for e in d["steps"][1]["environment"]:
        e["point"][0] += 0.01
    d["steps"][1]["fingers"][0]["point"][0] += 0.01
    assert "transit" in _checks(_check(scenario, d), 1)


def test_start_and_goal_rules():
    scenario, d = push_plan()
    d["steps"][0]["pose"][0] = 0.01
    assert "start" in _checks(_check(scenario, d), 0)
    scenario, d = push_plan()
    d["steps"].pop()  # ends holding the box with the finger
    report = _check(scenario, d)
    assert "goal" in _checks(report)
    scenario, d = push_plan()
    d["steps"][0]["kind"] = "transit"
    assert "start" in _checks(_check(scenario, d), 0)
    _, d = push_plan()
    assert "goal" in _checks(_check(box_scenario([0.2, 0.1, 0.0]), d))


def test_environment_points_must_touch_both_bodies():
    scenario, d = resting_plan()
    d["steps"][0]["environment"][0]["point"] = [-0.08, 0.01]  # on the box, above the table
    report = _check(scenario, d)
    assert "environment_contact" in _checks(report, 0)


def test_finger_point_must_match_edge_and_s():
    scenario, d = push_plan()
    d["steps"][1]["fingers"][0]["point"] = [-0.08, 0.06]
    assert _checks(_check(scenario, d), 1) == {"finger_contact"}


def test_accessibility():
    scenario, d = push_plan()
    # a finger on the bottom edge, which lies on the table
    d["steps"][1]["fingers"][1] = {"edge": "e0", "s": 0.05, "point": [-0.03, 0.0], "force": [0, 0]}
    report = _check(scenario, d)
    assert "accessibility" in _checks(report, 1)
    scenario, d = push_plan()
    # a finger at the bottom-right corner, on the table
    d["steps"][1]["fingers"][1] = {"edge": "e1", "s": 0.0, "point": [0.08, 0.0], "force": [0, 0]}
    report = _check(scenario, d)
    assert "accessibility" in _checks(report, 1)
    assert any("touches table" in v.message for v in report.violations)


def test_contact_state_must_hold():
    scenario, d = tumble_plan()
    d["contact_states"][1] = [{"obstacle": "table", "object": "e2", "fixed": "e2"}]
    report = _check(scenario, d)
    assert "contact_state" in _checks(report, 2)
    assert any("does not hold" in v.message for v in report.violations)
    scenario, d = resting_plan()
    d["contact_states"][0] = []  # claims free while standing on the table
    report = _check(scenario, d)
    assert any("does not name it" in v.message for v in report.violations)


def test_eq3_direction_k_and_pivot():
    scenario, d = tumble_plan()
    d["steps"][2]["motion"]["direction"] = [0.1, 0.08, 1.0]
    assert "motion" in _checks(_check(scenario, d), 2)
    scenario, d = tumble_plan()
    d["steps"][2]["motion"]["k"] = -0.01
    assert "equilibrium" in _checks(_check(scenario, d), 2)
    scenario, d = tumble_plan()
    d["steps"][2]["motion"]["pivot"] = [0.08, 0.05]  # on the box's side, not at a contact
    report = _check(scenario, d)
    assert any("not an environment contact point" in v.message for v in report.violations)


def test_prehensile_rules():
    scenario, d = grasp_plan()
    d["steps"][3]["fingers"][1] = None  # one finger cannot grasp
    d["steps"][2]["fingers"][1] = None
    report = _check(scenario, d)
    assert "prehensile" in _checks(report, 3)
    assert any("force closure" in v.message for v in report.violations)
    scenario, d = grasp_plan()
    # setting the box down as a prehensile move (it starts free): the forces, made for eq. (3)
    # with k = 0.21 downwards, do not hold it statically
    d["steps"][5]["motion"] = {"type": "prehensile", "direction": None, "pivot": None, "k": None}
    assert _checks(_check(scenario, d), 5) == {"equilibrium"}
    scenario, d = grasp_plan()
    # lifting off the table as a prehensile move: it starts in contact with the table
    d["steps"][2]["motion"] = {"type": "prehensile", "direction": None, "pivot": None, "k": None}
    report = _check(scenario, d)
    assert "prehensile" in _checks(report, 2)
    assert any("must start in the free state" in v.message for v in report.violations)


def _tilt_plan(dtheta: float):
    """The tumble of :func:`tumble_plan` stopped at ``dtheta``, then a second finger on the
    right side (e1, mid-height) is added; its forces hold the box with the pivot."""
    scenario, d = tumble_plan()
    pivot = np.array([0.08, 0.0])
    r = np.array([0.0, 0.10]) - pivot
    c, s = math.cos(dtheta), math.sin(dtheta)
    p = pivot + np.array([c * r[0] - s * r[1], s * r[0] + c * r[1]])
    X = [float(p[0]), float(p[1]), dtheta]
    d["steps"] = d["steps"][:3]
    d["steps"][2]["pose"] = X
    d["contact_states"].append([{"obstacle": "table", "object": "v1", "fixed": "e2"}])
    d["steps"][2]["contact_state"] = 2

    def world(q):
        return [X[0] + c * q[0] - s * q[1], X[1] + s * q[0] + c * q[1]]

    n1 = np.array([-c, -s])  # inward normal of e1
    p1 = np.array(world([0.08, 0.0]))
    # unknowns: pivot force (Fx, Fy) and finger normal force a; zero torque about the CoM
    A = np.array(
        [
            [1.0, 0.0, n1[0]],
            [0.0, 1.0, n1[1]],
            [-(pivot[1] - X[1]), pivot[0] - X[0], (p1[0] - X[0]) * n1[1] - (p1[1] - X[1]) * n1[0]],
        ]
    )
    Fx, Fy, a = np.linalg.solve(A, [0.0, G, 0.0])
    fingers = [
        {"edge": "e3", "s": 0.0, "point": world([-0.08, 0.1]), "force": [0.0, 0.0]},
        {"edge": "e1", "s": 0.1, "point": p1.tolist(), "force": (a * n1).tolist()},
    ]
    d["steps"].append(
        {
            "kind": "transit",
            "pose": X,
            "contact_state": 2,
            "fingers": fingers,
            "environment": [
                {
                    "obstacle": "table",
                    "point": pivot.tolist(),
                    "force": [Fx, Fy],
                    "mode": "sticking",
                }
            ],
            "motion": None,
        }
    )
    return scenario, d, a


def test_node_after_a_transfer_must_be_stabilisable():
    # at -0.3 rad the box leans back onto the finger on its top-left corner: holdable
    scenario, d, a = _tilt_plan(-0.3)
    report = _check(scenario, d)
    assert a < 0  # the right-hand finger would have to pull: the transit is invalid ...
    assert "stabilisable" not in _checks(report)  # ... but the node after the tumble is fine
    # past the balance angle (atan(0.08 / 0.1) = 0.675 rad) the centre of mass is beyond the
    # pivot and a finger on the left side can only push it further: not stabilisable
    scenario, d, a = _tilt_plan(-0.75)
    report = _check(scenario, d)
    assert a > 0
    assert _checks(report, 2) == {"stabilisable"}
    assert report.lp_checks == 1
    assert "goal" in _checks(report)


def test_unsuccessful_plan_is_invalid():
    scenario, d = push_plan()
    d.update(status="no_plan", failure={"stage": "object_pose", "reason": "no path"}, steps=[])
    report = _check(scenario, d)
    assert _checks(report) == {"status"}
    assert "object_pose: no path" in report.violations[0].message


# ---------------------------------------------------------------------------- the geometry


def test_penetration_depth_against_shapely():
    rng = np.random.default_rng(7)
    for _ in range(200):
        k = rng.integers(3, 8)
        A = shapely.convex_hull(shapely.MultiPoint(rng.uniform(-1, 1, (k, 2))))
        B = shapely.convex_hull(
            shapely.MultiPoint(rng.uniform(-1, 1, (k, 2)) + rng.uniform(-1.5, 1.5, 2))
        )
        VA = np.array(A.exterior.coords)[:-1]
        VB = np.array(B.exterior.coords)[:-1]
        if not shapely.Polygon(VA).exterior.is_ccw:
            VA = VA[::-1]
        if not shapely.Polygon(VB).exterior.is_ccw:
            VB = VB[::-1]
        d = float(penetration_depths(VA[None], VB)[0])
        overlap = A.intersection(B).area
        assert (d > 1e-12) == (overlap > 1e-12)
        if d > 1e-9:
            # the depth is a lower bound of any separating translation: moving by a little less
            # leaves an overlap, and some direction separates the polygons at exactly d
            assert d <= A.distance(B) + min(A.area, B.area) ** 0.5 * 4
            axes = np.linspace(0, 2 * np.pi, 720, endpoint=False)
            shifts = [
                shapely.affinity.translate(A, d * 0.999 * math.cos(t), d * 0.999 * math.sin(t))
                for t in axes[::8]
            ]
            assert all(s.intersection(B).area > 0 for s in shifts)


# ------------------------------------------------------------------------- independence, CLI


def test_validator_uses_none_of_the_planner_code():
    imported = set()
    for path in sorted((REPO / "hierplan" / "validate_plan").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imported |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{path.name}: relative import"
                imported.add(node.module)
    package = "hierplan.validate_plan"
    hierplan = {m for m in imported if m.startswith("hierplan") and not m.startswith(package)}
    assert hierplan == {"hierplan.plan_file", "hierplan.scenario"}
    code = (
        "import sys, hierplan.validate_plan;"
        "print(sorted(m for m in sys.modules if m.startswith(('hierplan.collision',"
        "'hierplan.programs', 'hierplan.planners', 'hierplan.motion', 'pymunk', 'pydrake'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


BOX_YAML = """
name: box
object: {vertices: [[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]], mass: 1.0}
obstacles:
  - {name: table, vertices: [[-0.4, -0.05], [0.8, -0.05], [0.8, 0.0], [-0.4, 0.0]],
     friction: 0.5}
robot: {fingers: 2, friction: 0.8, max_force: 20.0}
start: [0.0, 0.10, 0.0]
goal: [0.1, 0.10, 0.0]
"""


def test_cli_exit_codes(tmp_path, capsys):
    scenario_file = tmp_path / "box.yaml"
    scenario_file.write_text(BOX_YAML)
    _, d = push_plan()
    good = write_plan(tmp_path / "good.json", Plan.from_dict(d))
    assert main(["check", str(scenario_file), str(good)]) == 0
    assert "valid: 4 steps" in capsys.readouterr().out

    d["steps"][2]["fingers"][0]["force"][0] += 0.5
    bad = write_plan(tmp_path / "bad.json", Plan.from_dict(d))
    assert main(["check", str(scenario_file), str(bad)]) == 1
    out = capsys.readouterr().out
    assert "step 2: equilibrium:" in out and "invalid: 1 violation(s)" in out

    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({"format": "hierplan.plan/1"}))
    assert main(["check", str(scenario_file), str(broken)]) == 2
    assert "missing required field(s)" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "nope.yaml"), str(good)]) == 2


def test_goal_angle_is_compared_modulo_a_full_turn():
    _, d = tumble_plan()
    scenario = box_scenario([0.18, 0.08, 3 * math.pi / 2])  # the same pose as -pi / 2
    assert _check(scenario, d)
    scenario = box_scenario([0.18, 0.08, math.pi / 2])
    assert "goal" in _checks(_check(scenario, d))


def test_cone_hull_of_a_vertex_vertex_contact():
    from hierplan.validate_plan.forces import cone_excess

    up, right = np.array([0.0, 1.0]), np.array([1.0, 0.0])
    # frictionless: the hull of the two normals is the first quadrant
    assert cone_excess(np.array([1.0, 1.0]), [up, right], 0.0) == 0.0
    assert cone_excess(np.array([-1.0, 1.0]), [up, right], 0.0) == pytest.approx(1.0)
    assert cone_excess(np.array([-1.0, -1.0]), [up, right], 0.0) == pytest.approx(math.sqrt(2))
    # with mu = 0.5 one normal's cone reaches atan(0.5) beyond it
    f = np.array([-0.4, 1.0])
    assert cone_excess(f, [up], 0.5) == 0.0
    assert cone_excess(np.array([-0.6, 1.0]), [up], 0.5) > 0.0
