"""Planner plans of the paper's two scenarios executed in the plant (issue: execution).

Each case plans ``models/<name>.yaml`` with the library API (the scenario's parameters, and
surface discretization 40), executes the plan in the plant with a 5 ms time step (the outcomes
match 2 ms ones; docs/execution.md) and checks what the execution must achieve: the final pose
within 1 cm and 5 degrees of the goal, the planned contact-state sequence observed in order,
every step executed, shallow penetrations and finger forces within the robot's limit.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from plan_builders import BOX_PUSH

from hierplan.execution.plan_reader import plan_from_file
from hierplan.execution.plant import PlantParams
from hierplan.execution.simulate import simulate
from hierplan.planners import plan
from hierplan.problem import load_scenario
from hierplan.viz.keyframes import select_keyframes

MODELS = Path(__file__).resolve().parents[1] / "models"
TIME_STEP = 0.005
PENETRATION = 3e-3
"""Deepest object-obstacle and finger-object overlap accepted (m): the point contacts are
compliant (2e4 N/m), so a 10-20 N contact sinks about a millimetre."""

CASES = [
    pytest.param("tumble", None, id="tumble"),
    pytest.param(
        "tumble",
        40,
        id="tumble-40",
        marks=pytest.mark.xfail(
            strict=True,
            reason="measured: with the default margins (friction and force 0.3) the tumble plan "
            "at 40 contact points ends 235 mm and 31 deg off: its pushes of steps 10-17 time "
            "out while the box slides on one vertex, and it is stopped off the plan at step 18 "
            "(without margins, and at 0.2, the plan executes; at 0.25 and 0.3 it does not; "
            "the support target moved the failure from step 17 to 19; with the slide "
            "integral, the sticking bound of half the friction and the grasp's squeeze it "
            "is at step 18)",
        ),
    ),
    pytest.param("shelf", None, id="shelf"),
    pytest.param("shelf", 40, id="shelf-40"),
]

ALL_CASES = [("tumble", None), ("tumble", 40), ("shelf", None), ("shelf", 40)]

_RUNS: dict = {}


def _run(name: str, sd: int | None):
    """``(scenario, plan, result)`` of planning and executing a case (once per session)."""
    key = (name, sd)
    if key not in _RUNS:
        sc = load_scenario(MODELS / f"{name}.yaml")
        res = plan(sc, surface_discretization=sd)
        assert res, f"no plan for {name} at discretization {sd}: {res.stage}: {res.reason}"
        p = plan_from_file(res.to_plan_file(), f"{name}-{sd}")
        _RUNS[key] = (sc, p, simulate(sc, p, plant_params=PlantParams(time_step=TIME_STEP)))
    return _RUNS[key]


@pytest.mark.parametrize(("name", "sd"), CASES)
def test_planner_plan_executes_to_the_goal_through_the_planned_states(name, sd):
    sc, p, r = _run(name, sd)
    assert r.steps_completed == r.num_steps == len(p.steps) - 1
    assert r.position_error <= 0.01 and r.angle_error <= math.radians(5.0), r.summary()
    assert r.success and r.reason == ""
    assert r.planned_states == p.state_sequence()
    assert r.states_followed and r.missing_state is None, r.summary()
    assert r.max_penetration < PENETRATION and r.max_finger_penetration < PENETRATION
    # the drives stay within max_force, and so do the contact forces averaged over 50 ms on a
    # plan that succeeds (touch-down impulses are reported beside them, not judged)
    assert r.within_force_limit, r.peak_drive_forces
    assert r.contacts_within_force_limit, r.peak_finger_forces
    assert max(r.peak_finger_forces) > 0.2 * sc.robot.max_force  # the fingers did work


@pytest.mark.parametrize(("name", "sd"), ALL_CASES)
def test_observed_states_contain_the_plan_in_order_and_the_report_is_json(name, sd):
    """Independent of success: the report's sequence check agrees with a direct scan, and the
    report survives a strict JSON round trip."""
    _, p, r = _run(name, sd)
    observed = [s for s, _, _ in r.observed_states]
    k = 0
    for s in observed:
        if k < len(r.planned_states) and s == r.planned_states[k]:
            k += 1
    assert r.states_followed == (k == len(r.planned_states))
    times = [a for _, a, _ in r.observed_states]
    assert times == sorted(times) and times[0] == pytest.approx(0.0)
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["contact_states"]["followed"] == r.states_followed
    assert d["steps"]["completed"] == r.steps_completed
    # the key frames of the plan show every one of its contact states
    frames = select_keyframes(p)
    assert {p.state_of(p.steps[i]) for i in frames} == set(p.state_sequence())


# ------------------------------------------------------------------------------ the CLI

OUTPUTS = [
    "execution.html",
    "execution.json",
    "keyframes.png",
    "plan.html",
    "plan.json",
    "trajectory.png",
]


def test_plan_simulate_writes_everything_and_exits_0_at_the_goal(tmp_path, capsys):
    from hierplan.cli import main

    out = tmp_path / "out"
    assert (
        main(["plan", str(MODELS / "shelf.yaml"), "--out", str(out), "--quiet", "--simulate"]) == 0
    )
    assert sorted(f.name for f in out.iterdir()) == OUTPUTS
    report = json.loads((out / "execution.json").read_text())
    assert report["success"] is True and report["contact_states"]["followed"] is True
    assert report["scenario"] == "shelf" and report["position_error_m"] <= 0.01
    assert "SUCCESS: shelf" in capsys.readouterr().out


def test_plan_simulate_exits_1_without_a_plan_and_simulates_nothing(tmp_path):
    """Two fingers of 2 N cannot slide a 1 kg box (mu m g = 4.9 N): no plan, no execution."""
    from hierplan.cli import main

    path = tmp_path / "weak.yaml"
    path.write_text(BOX_PUSH.format(name="push-weak", max_force=2.0))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "--quiet", "--simulate"]) == 1
    assert sorted(f.name for f in out.iterdir()) == ["plan.json"]
