"""Robustness margins of the force programs (``planner.margin``, ``--margin``).

Small cases with answers known by hand: a box pushed along a table by one frictionless finger
needs ``mu m g + k`` of push; a finger dragging a box by friction on its top face needs finger
friction above the table's. Margins narrow the data of the same programs; the stage falls back
to fewer when none holds; the plan file records each step's margins and the validator
recomputes them from the stored forces. Also the issue's slide (a push on the side face, not
on the top edge) and more fingers where two cannot do a task.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

import hierplan
from hierplan import cli
from hierplan.contact_detection import detect_contact_state
from hierplan.motion import translation
from hierplan.planners.robot_contact import plan_robot_contacts
from hierplan.planners.run import graspable
from hierplan.scenario import Margins, RobotSpec, ScenarioError, read_scenario_text
from hierplan.scenario_types import parse_margins

MARGIN_SCENARIOS = REPO / "tests" / "scenarios" / "margins"

BOX = """
name: push
object: {{vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]], mass: 1.0}}
obstacles:
  - {{name: table, vertices: [[-0.3, -0.1], [0.3, -0.1], [0.3, 0.0], [-0.3, 0.0]],
     friction: 0.5}}
robot: {{fingers: 1, friction: {mu_f}, max_force: {fmax}}}
start: [0.0, 0.05, 0.0]
goal: [0.04, 0.05, 0.0]
planner: {{prehensile: false, poses_per_state: 2{extra}}}
"""

G = 9.81
PUSH = 0.5 * G  # the table's sliding friction on the 1 kg box


def box(tmp_path: Path, mu_f: float, fmax: float, extra: str = ""):
    p = tmp_path / "push.yaml"
    p.write_text(BOX.format(mu_f=mu_f, fmax=fmax, extra=extra))
    return hierplan.load_scenario(p)


def push_path(sc):
    class PN:
        def __init__(self, X):
            self.pose = np.asarray(X, dtype=float)
            self.state = detect_contact_state(sc, self.pose)

    a, b = PN(sc.X_WO_start), PN(sc.X_WO_goal)
    return [a, b], [translation(a.pose, b.pose)]


def held(sc, margins: Margins) -> Margins | None:
    """The margins the robot-contact stage keeps on the one-push path (``None``: no path)."""
    poses, motions = push_path(sc)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=margins)
    return r.margins if r else None


def test_the_force_margin_refuses_a_push_at_the_bound_and_falls_back(tmp_path):
    # frictionless finger: the push is mu m g + k exactly, 4.915 N with the paper's k_min
    sc = box(tmp_path, mu_f=0.0, fmax=PUSH + 0.02)
    assert held(sc, Margins.none()) == Margins.none()
    assert held(sc, Margins(0.0, 0.0, 0.0, 1)) == Margins.none()
    # 10 % less force available: no push keeps it; the stage falls back to none
    assert held(sc, Margins(0.0, 0.1, 0.0, 1)) == Margins.none()
    # k >= 0.02 m g needs 4.905 + 0.196 N > max_force
    assert held(sc, Margins(0.0, 0.0, 0.02, 1)) == Margins.none()
    roomy = box(tmp_path, mu_f=0.0, fmax=2 * PUSH)
    assert held(roomy, Margins(0.0, 0.4, 0.02, 3)) == Margins(0.0, 0.4, 0.02, 3)


def test_the_friction_margin_narrows_the_finger_cone(tmp_path):
    # a finger on the top face drags the box only if its friction beats the table's (0.5)
    sc = box(tmp_path, mu_f=0.7, fmax=100.0)
    poses, motions = push_path(sc)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=Margins.none())
    assert r
    # 0.7 * (1 - 0.3) = 0.49 < 0.5: only the left face can push; it still plans
    m = Margins(0.3, 0.0, 0.0, 1)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=m)
    assert r.margins == m
    pushing = [f for st in r.steps if st.kind == "transfer" for f in st.fingers if f]
    assert pushing and all(f.edge == 3 for f in pushing)


def test_the_search_ranks_by_margins_without_drake_solves(tmp_path, drake_solves):
    """The search's margins read the deciding Clarabel answers' forces: the only Drake solves
    of the stage are those of the plan's steps, whose forces are written."""
    calls = drake_solves
    sc = box(tmp_path, mu_f=0.0, fmax=2 * PUSH)
    poses, motions = push_path(sc)
    m = Margins(0.0, 0.4, 0.02, 3)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=m)
    assert r and r.margins == m
    assert r.counts.programs_solved > len(r.steps)
    assert 0 < len(calls) <= len(r.steps)


def test_step_margins_by_hand_and_recomputed_by_the_validator(tmp_path):
    sc = box(tmp_path, mu_f=0.0, fmax=10.0)
    m = Margins(0.0, 0.2, 0.05, 2)
    r = hierplan.plan(sc, margin=m, surface_discretization=8)
    assert r and r.robot_contact.margins == m
    plan = r.to_plan_file()
    assert plan.params.extra["margin"] == m.to_dict()
    assert plan.stats.robot_contact.extra["margins_held"] == m.to_dict()
    k = 0.05 * G  # min-norm forces push with the least k
    transfers = [i for i, st in enumerate(plan.steps) if st.kind == "transfer"]
    assert transfers
    report = hierplan.check(sc, plan)
    assert report
    for i in transfers:
        stored = plan.steps[i].extra["margins"]
        # the frictionless finger pushes along its normal; the table slides (not counted)
        assert stored["force"] == pytest.approx(1 - (PUSH + k) / 10.0, abs=1e-6)
        assert stored["k"] == pytest.approx(0.05, abs=1e-7)
        assert stored["friction"] is None
        mine = report.step_margins[i]
        assert mine["force"] == pytest.approx(stored["force"], abs=1e-6)
        assert mine["k"] == pytest.approx(stored["k"], abs=1e-7)
    small = report.smallest
    assert small["force"].value == pytest.approx(1 - (PUSH + k) / 10.0, abs=1e-6)
    assert small["force"].step in transfers and small["force"].where == "finger 0"
    assert "smallest margins: " in report.summary() and "force 0.460" in report.summary()


def test_a_task_feasible_only_without_margins_still_plans(tmp_path):
    sc = box(tmp_path, mu_f=0.0, fmax=PUSH + 0.02)
    r = hierplan.plan(sc, surface_discretization=8)  # the default margins
    assert r and r.robot_contact.margins == Margins.none()
    assert r.robot_contact.levels_tried == 3  # the margins, none, then half (which fails)
    assert hierplan.check(sc, r)


def test_the_issues_slide_pushes_on_the_side_face_with_margins():
    """The issue's slide: without margins one finger drags the box on its top edge, its force
    on its friction cone's edge; with margins it pushes the left face, with a fraction of the
    force."""
    sc = hierplan.load_scenario(MARGIN_SCENARIOS / "slide_top_or_side.yaml")
    edges = {}
    force = {}
    for name, m in (("none", Margins.none()), ("default", Margins())):
        r = hierplan.plan(sc, margin=m)
        assert r, name
        steps = [st for st in r.robot_contact.steps if st.kind == "transfer"]
        edges[name] = {f.edge for st in steps for f in st.fingers if f is not None}
        force[name] = max(np.linalg.norm(f.f_W) for st in steps for f in st.fingers if f)
    assert edges == {"none": {2}, "default": {3}}
    assert force["default"] < 0.5 * force["none"]


def test_more_fingers_where_two_cannot():
    """Three fingers push the box two fingers of its max_force cannot; the plan is valid and
    executes to the goal."""
    sc = hierplan.load_scenario(MARGIN_SCENARIOS / "heavy_slide.yaml")
    two = dataclasses.replace(sc, robot=RobotSpec(2, 0.8, 10.0))
    assert not hierplan.plan(two)
    r = hierplan.plan(sc)
    assert r and r.robot_contact.margins == Margins().scaled(0.5)  # half of them hold
    assert max(sum(f is not None for f in st.fingers) for st in r.robot_contact.steps) == 3
    assert hierplan.check(sc, r)
    e = hierplan.simulate(sc, r)
    assert e.success, e.summary()


GRASP = """
name: grasp
object: {{vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]], mass: 1.22}}
obstacles:
  - {{name: table, vertices: [[-0.3, -0.1], [0.3, -0.1], [0.3, 0.0], [-0.3, 0.0]],
     friction: 0.5}}
robot: {{fingers: {n}, friction: 0.5, max_force: 10.0}}
start: [0.0, 0.05, 0.0]
goal: [0.1, 0.05, 0.0]
"""


def test_graspability_with_three_fingers():
    """Squeezed from the sides, two fingers of 10 N and friction 0.5 hold at most
    2 * 0.5 * 10 / sqrt(1.25) = 8.9 N; the box weighs 12 N. A third finger under it holds it."""
    held_in_air = np.array([0.0, 0.2, 0.0])
    two = graspable(read_scenario_text(GRASP.format(n=2)))
    three = graspable(read_scenario_text(GRASP.format(n=3)))
    assert two is not None and three is not None
    assert not two(held_in_air)
    assert three(held_in_air)
    assert 2 * 0.5 * 10 / math.sqrt(1.25) < 1.22 * G


# ------------------------------------------------------------------------ syntax and errors


def test_parse_margins():
    assert parse_margins("0.1") == Margins(0.1, 0.1, Margins().k, Margins().transfer_poses)
    assert parse_margins("0") == parse_margins("none") == Margins.none()
    assert parse_margins("force=0.1,transfer_poses=5") == Margins(0.3, 0.1, 0.02, 5)
    for bad, words in (
        ("1.5", "friction must be in [0, 1)"),
        ("x", "friction must be a number"),
        ("force=-0.1", "force must be in [0, 1)"),
        ("transfer_poses=0", "transfer_poses must be in [1, 16]"),
        ("transfer_poses=2.5", "transfer_poses must be an integer"),
        ("speed=1", "KEY=VALUE with KEY one of"),
        ("k=0.1,k=0.2", "k is given twice"),
    ):
        with pytest.raises(ValueError, match=re.escape(words)):
            parse_margins(bad)


def test_margin_in_the_scenario_file():
    text = GRASP.format(n=2)
    sc = read_scenario_text(text + "planner: {margin: 0.1}\n")
    assert sc.planner.margin == Margins(0.1, 0.1, 0.02, 3)
    sc = read_scenario_text(text + "planner: {margin: 0}\n")
    assert sc.planner.margin == Margins.none()
    sc = read_scenario_text(text + "planner: {margin: {k: 0.1}}\n")
    assert sc.planner.margin == Margins(0.3, 0.3, 0.1, 3)
    with pytest.raises(ScenarioError) as e:
        read_scenario_text(text + "planner: {margin: {friction: 1, push: 2, transfer_poses: 0}}\n")
    msg = str(e.value)
    assert "planner.margin.friction: must be < 1" in msg
    assert "planner.margin.push: unknown key" in msg
    assert "planner.margin.transfer_poses: must be >= 1" in msg
    with pytest.raises(ScenarioError, match="planner.margin: must be a number"):
        read_scenario_text(text + "planner: {margin: lots}\n")


def test_cli_margin(tmp_path, capsys):
    sc = MARGIN_SCENARIOS / "slide_top_or_side.yaml"
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        cli.main(["plan", str(sc), "--out", str(out), "--margin", "friction=2"])
    assert e.value.code == 2
    assert "--margin: friction must be in [0, 1), got 2" in capsys.readouterr().err
    assert not out.exists()
    code = cli.main(["plan", str(sc), "--out", str(out), "--quiet", "--margin", "0.1"])
    assert code == 0
    text = capsys.readouterr().out
    assert "margins: friction 0.1, force 0.1, k 0.02 m g, 3 poses per transfer" in text
    assert cli.main(["check", str(sc), str(out / "plan.json"), "--quiet"]) == 0
    assert "smallest margins: friction" in capsys.readouterr().out
