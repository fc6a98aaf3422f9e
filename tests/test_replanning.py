"""Replanning during execution: a departure from the plan is met by planning again."""

import json

import numpy as np
import pytest

from hierplan.cli import build_parser
from hierplan.execution.handmade import push_plan, push_scenario
from hierplan.execution.plan_reader import loads_plan
from hierplan.execution.replanning import PlanAgain
from hierplan.execution.simulate import simulate


@pytest.fixture(scope="module")
def short_push():
    """A hand-made plan that pushes the box 5 cm of the 10 cm to its goal."""
    sc = push_scenario()
    return sc, loads_plan(json.dumps(push_plan(sc, distance=0.05)), "push.json")


def test_without_replanning_the_short_plan_misses_the_goal(short_push):
    sc, plan = short_push
    r = simulate(sc, plan)
    assert not r.success and r.replans == []
    assert r.position_error == pytest.approx(0.05, abs=0.005)


def test_replanning_finishes_the_task(short_push):
    sc, plan = short_push
    r = simulate(sc, plan, replanner=PlanAgain(sc, max_replans=2))
    assert r.success, r.summary()
    assert len(r.replans) == 1
    rec = r.replans[0]
    assert rec.ok and rec.steps >= 2 and "from the goal" in rec.cause
    # Planned from where the box came to rest, about half-way.
    assert rec.observed_pose[0] == pytest.approx(0.05, abs=0.005)
    assert rec.time < r.sim_time
    # The trajectory runs on through the settling and the new plan, in time order.
    assert np.all(np.diff(r.trajectory.t) >= -1e-12)
    assert np.any(r.trajectory.step < 0)  # the settling is marked
    d = r.to_dict()
    assert d["replans"][0]["ok"] and d["replans"][0]["cause"] == rec.cause
    assert "replan 1" in r.summary()


def test_no_replanning_with_a_budget_of_zero(short_push):
    sc, plan = short_push
    r = simulate(sc, plan, replanner=PlanAgain(sc, max_replans=0))
    assert not r.success and r.replans == []


def test_a_resting_pose_that_is_no_valid_start_is_reported():
    sc = push_scenario()
    model, why = PlanAgain(sc).start_at(np.array([0.0, 0.3, 0.0]))  # in the air
    assert model is None and "no valid start" in why and "not statically stable" in why
    model, why = PlanAgain(sc).start_at(np.array([0.05, 0.0505, 0.0]))  # 0.5 mm above
    assert model is not None and why == ""
    assert model.start[1] == pytest.approx(0.05)  # projected onto the table


def test_max_replans_must_be_a_count():
    with pytest.raises(ValueError, match="max_replans"):
        PlanAgain(push_scenario(), max_replans=-1)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [([], 0), (["--replan"], 3), (["--replan", "2"], 2)],
)
def test_replan_option(argv, expected):
    args = build_parser().parse_args(["simulate", "s.yaml", "p.json", "--out", "o", *argv])
    assert args.replan == expected
    args = build_parser().parse_args(["plan", "s.yaml", "--out", "o", "--simulate", *argv])
    assert args.replan == expected


def test_replan_option_refuses_a_negative_count(capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["simulate", "s.yaml", "p.json", "--out", "o", "--replan", "-1"])
    assert exc.value.code == 2
    assert "integer >= 0" in capsys.readouterr().err
