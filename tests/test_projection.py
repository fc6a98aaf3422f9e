"""Hand-typed start and goal poses are projected onto their contacts (``hierplan.problem``).

The contact residuals and their derivatives (``contact_residuals``), the projection itself
(``project_onto_contacts``: known answers, the nearest pose, redundant and inconsistent
contacts), what loading does with exact and inexact poses, and the promise to users:
``hierplan validate`` and ``hierplan plan`` agree on every file of
``tests/scenarios/handwritten/`` (typed to 0.1 mm or 0.05 degrees; edge-edge and vertex
contacts, start and goal), whose plans pass ``hierplan check``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import BROKEN, MODELS, REPO

from hierplan.cli import main
from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contact_detection import (
    contact_residuals,
    detect_contact_state,
    project_onto_contacts,
)
from hierplan.contacts import PrincipalContact, state_to_str
from hierplan.geometry import Feature
from hierplan.problem import (
    EXACT_GAP,
    check_start_goal,
    load_scenario,
    project_start_goal,
    start_goal_problems,
)
from hierplan.scenario import PoseProjection, ScenarioError, read_scenario

HANDWRITTEN = REPO / "tests" / "scenarios" / "handwritten"
PLANNABLE = sorted(p.stem for p in HANDWRITTEN.glob("*.yaml") if p.stem != "shelf_sunk_2mm")


def pc(obstacle: str, obj: str, fixed: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(obj), Feature.parse(fixed))


# The tumble box against the table and the block: one PC of every kind.
KINDS = {
    "vertex-edge": pc("table", "v1", "e2"),
    "edge-vertex": pc("block", "e1", "v3"),
    "edge-edge": pc("table", "e0", "e2"),
    "vertex-vertex": pc("block", "v1", "v3"),
}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_residual_derivatives_match_finite_differences(tumble, kind):
    rng = np.random.default_rng(3)
    state = frozenset([KINDS[kind]])
    h = 1e-6
    for _ in range(5):
        X = np.array([rng.uniform(-0.2, 0.4), rng.uniform(0.0, 0.3), rng.uniform(-3, 3)])
        g, J, _ = contact_residuals(tumble, X, state)
        numeric = np.column_stack(
            [
                (
                    contact_residuals(tumble, X + h * e, state)[0]
                    - contact_residuals(tumble, X - h * e, state)[0]
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(J, numeric, atol=1e-8)


def test_residuals_are_signed_distances(tumble):
    # Standing on e0 at y = 0.1 + d: both ends of e0 are d above the table's top e2.
    state = frozenset([KINDS["edge-edge"]])
    for d in (1e-4, -1e-4):
        g, J, gap = contact_residuals(tumble, np.array([0.0, 0.1 + d, 0.0]), state)
        np.testing.assert_allclose(g, [d, d], atol=1e-15)
        np.testing.assert_allclose(J, [[0, 1, -0.08], [0, 1, 0.08]], atol=1e-15)
        np.testing.assert_allclose(gap, [d], atol=1e-15)


def test_an_edge_edge_contact_fixes_the_angle_and_keeps_x(tumble):
    state = frozenset([KINDS["edge-edge"]])
    X = project_onto_contacts(tumble, np.array([0.3, 0.1003, 0.001]), state)
    assert X[0] == 0.3  # the contact's normal is y: x is never touched
    np.testing.assert_allclose(X[1:], [0.1, 0.0], atol=1e-15)


def test_a_vertex_contact_is_the_nearest_pose(tumble):
    # One corner (v1) on the table: a two-dimensional family of poses. The projection is the
    # nearest of them in the metric dx^2 + dy^2 + (r dtheta)^2; compare with a dense search.
    state = frozenset([KINDS["vertex-edge"]])
    r = tumble.object.polygon.radius
    X0 = np.array([0.1, 0.0377, 0.6])  # v1 0.3 mm above the table
    X = project_onto_contacts(tumble, X0, state)
    assert abs(contact_residuals(tumble, X, state)[0][0]) < 1e-14
    v = tumble.object.polygon.vertices[1]
    best = math.inf
    for th in np.linspace(X0[2] - 0.01, X0[2] + 0.01, 20001):
        # for a fixed angle the nearest (x, y) moves along the table's normal only
        dy = -(X0[1] + math.sin(th) * v[0] + math.cos(th) * v[1])
        best = min(best, math.hypot(dy, r * (th - X0[2])))
    d = np.asarray(X - X0)
    assert math.sqrt(d[0] ** 2 + d[1] ** 2 + (r * d[2]) ** 2) == pytest.approx(best, rel=1e-6)


def test_redundant_contacts_in_a_corner(shelf):
    # In the corner of the shelf board and the back wall: four residuals, rank three.
    state = detect_contact_state(shelf, shelf.X_WO_start)
    assert len(contact_residuals(shelf, shelf.X_WO_start, state)[0]) == 4
    X = project_onto_contacts(shelf, np.array([0.0004, 0.3497, -0.0005]), state)
    np.testing.assert_allclose(X, [0.0, 0.35, 0.0], atol=1e-14)


def test_contradicting_contacts_have_no_projection():
    s = read_scenario(BROKEN / "start_in_a_tight_slot.yaml")
    state = detect_contact_state(s, s.X_WO_start)
    assert len(state) == 2  # the table below and the board above, 0.5 mm apart too many
    assert project_onto_contacts(s, s.X_WO_start, state) is None


# ------------------------------------------------------------------------------- loading


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_exact_poses_are_kept_bit_for_bit(name):
    typed = read_scenario(MODELS / f"{name}.yaml")
    s = load_scenario(MODELS / f"{name}.yaml")
    assert (s.start, s.goal, s.projections) == (typed.start, typed.goal, ())
    assert check_start_goal(typed) is typed and project_start_goal(typed) is typed


@pytest.mark.parametrize("name", PLANNABLE)
def test_handwritten_poses_are_projected_onto_their_contacts(name):
    path = HANDWRITTEN / f"{name}.yaml"
    typed = read_scenario(path)
    s = load_scenario(path)
    world = CollisionWorld.from_scenario(s)
    assert [p.field for p in s.projections] == ["start", "goal"]
    for p in s.projections:
        X, X_typed = np.array(getattr(s, p.field)), np.array(getattr(typed, p.field))
        assert p.typed == getattr(typed, p.field)
        assert 0 < p.distance <= s.planner.contact_tolerance
        state = detect_contact_state(s, X_typed)
        assert detect_contact_state(s, X) == state, "the projection keeps the contact state"
        assert world.penetration_depth(X) <= PENETRATION_TOLERANCE
        assert np.max(contact_residuals(s, X, state)[2]) <= EXACT_GAP
    # Projected poses touch exactly: loading again moves nothing and keeps the records.
    assert check_start_goal(s) is s
    lenient = project_start_goal(typed)
    assert (lenient.start, lenient.goal, lenient.projections) == (s.start, s.goal, s.projections)


def test_the_projection_record():
    s = load_scenario(HANDWRITTEN / "shelf_off_by_a_tenth.yaml")
    start, goal = s.projections
    assert start == PoseProjection("start", (0.0, 0.3501, 0.0), pytest.approx(1e-4, rel=1e-9))
    assert goal == PoseProjection("goal", (0.6, 0.1499, 0.0), pytest.approx(1e-4, rel=1e-9))
    assert s.start == pytest.approx((0.0, 0.35, 0.0), abs=1e-15)
    assert s.goal == pytest.approx((0.6, 0.15, 0.0), abs=1e-15)
    # A copy with another start: its start is projected anew, the goal's record is kept.
    again = check_start_goal(dataclasses.replace(s, start=(0.0, 0.3502, 0.0)))
    assert again.projections == (
        PoseProjection("start", (0.0, 0.3502, 0.0), pytest.approx(2e-4, rel=1e-9)),
        goal,
    )


def test_the_program_projects_when_the_contact_projection_fails(monkeypatch):
    # Should the nearest exact pose touch something else, the geometric-validity program (IPOPT)
    # finds the nearest pose realising the state with the other features clear by a margin.
    import hierplan.problem

    monkeypatch.setattr(hierplan.problem, "project_onto_contacts", lambda *a: None)
    s = load_scenario(HANDWRITTEN / "shelf_off_by_a_tenth.yaml")
    assert [p.field for p in s.projections] == ["start", "goal"]
    assert s.start == pytest.approx((0.0, 0.35, 0.0), abs=1e-9)
    assert s.goal == pytest.approx((0.6, 0.15, 0.0), abs=1e-9)


def test_a_floating_pose_is_not_projected():
    s = read_scenario(BROKEN / "goal_floating.yaml")
    assert project_start_goal(s).goal == s.goal
    with pytest.raises(ScenarioError, match="goal: the object is not statically stable"):
        check_start_goal(s)


def test_a_pose_that_cannot_be_projected_is_reported_and_left_as_typed():
    s = read_scenario(BROKEN / "start_in_a_tight_slot.yaml")
    (problem,) = start_goal_problems(s)
    assert problem.field == "start" and "cannot be projected onto them" in problem.message
    assert project_start_goal(s).start == s.start


def test_a_pose_on_one_corner_is_projected_then_found_unstable():
    exact = read_scenario(BROKEN / "goal_on_corner.yaml")  # its corner within 1e-9 m: kept
    assert project_start_goal(exact) is exact
    x, y, theta = exact.goal
    s = dataclasses.replace(exact, goal=(x, y + 1e-4, theta))  # the corner 0.1 mm up
    assert state_to_str(detect_contact_state(s, s.X_WO_goal)) == "{(table, v0, e2)}"
    moved = project_start_goal(s)
    assert [p.field for p in moved.projections] == ["goal"]
    state = detect_contact_state(s, s.X_WO_goal)
    assert abs(contact_residuals(s, moved.X_WO_goal, state)[0][0]) < 1e-14
    assert moved.projections[0].distance < 1e-4  # the corner came down, x and theta helped
    (problem,) = start_goal_problems(s)
    assert problem.field == "goal" and "not statically stable" in problem.message


# --------------------------------------------------------------------- validate agrees with plan


@pytest.mark.parametrize("name", PLANNABLE)
def test_validate_and_plan_agree_on_handwritten_files(name, tmp_path, capsys):
    path = str(HANDWRITTEN / f"{name}.yaml")
    assert main(["validate", path]) == 0
    out = capsys.readouterr().out
    assert (
        f"{path}: note: start projected by " in out and f"{path}: note: goal projected by " in out
    )
    args = ["plan", path, "--out", str(tmp_path), "--quiet"]
    assert main([*args, "--poses-per-state", "2", "--surface-discretization", "12"]) == 0
    assert main(["check", path, str(tmp_path / "plan.json"), "--quiet"]) == 0
    assert ": valid: " in capsys.readouterr().out


def test_a_penetration_beyond_the_tolerance_is_refused_by_validate_and_plan(tmp_path, capsys):
    path = str(HANDWRITTEN / "shelf_sunk_2mm.yaml")
    message = f"{path}: start: the object penetrates shelf by 0.002 m\n"
    assert main(["validate", path]) == 2
    assert capsys.readouterr().err == message
    assert main(["plan", path, "--out", str(tmp_path), "--quiet"]) == 2
    assert capsys.readouterr().err == message
    assert not Path(tmp_path / "plan.json").exists()
