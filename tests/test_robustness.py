"""``hierplan robustness``: one plan executed in perturbed worlds as sweep points; the report
counts successes, groups the failures by the step reached and the reason, and a second run with
the same directory does nothing again."""

from __future__ import annotations

import json

import pytest
from sweep_helpers import PUSH

import hierplan
from hierplan.cli import main
from hierplan.execution.perturb import PerturbationRanges, perturb
from hierplan.sweep.robustness import robustness_report
from hierplan.sweep.store import ResultStore


def test_a_plan_executed_in_perturbed_worlds(tmp_path, capsys):
    out = tmp_path / "rob"
    args = ["robustness", str(PUSH), "-n", "2", "--seed", "5", "--out", str(out), "--serial"]
    assert main(args) == 0
    text = capsys.readouterr().out
    rows = sorted(ResultStore(out).rows(), key=lambda r: r["perturbation"])
    assert [r["perturbation"] for r in rows] == [5, 6]
    scenario = hierplan.load_scenario(PUSH)
    for r in rows:
        p = perturb(scenario, r["perturbation"])
        assert r["mass_scale"] == p.mass_scale
        assert json.loads(r["friction_scales"]) == dict(p.friction_scales)
        assert (r["start_dx_m"], r["start_dy_m"], r["start_dtheta_rad"]) == p.offset
        assert r["status"] == "success" and r["exec_success"] is not None
        assert r["plan_time_s"] is None  # planned once, not in the point
    ok = sum(r["exec_success"] for r in rows)
    assert f"**Goal reached: {ok}/2**" in text
    assert "| position (mm) | 2 |" in text
    assert (out / "robustness.png").stat().st_size > 1000
    assert (out / "plan.json").is_file() and (out / "report.md").is_file()
    assert main([*args, "--quiet"]) == 0
    assert "2 points: 0 run now" in capsys.readouterr().out


def _row(k, success, done, reason, first=None, missing=None, **kw):
    return {
        "exec_first_timeout": first,
        "exec_missing_state": missing,
        "exec_timeouts": 0 if first is None else 1,
        "status": "success",
        "stage": None,
        "perturbation": k,
        "plan_sha": "abc",
        "exec_success": success,
        "exec_reason": reason,
        "exec_steps_completed": done,
        "exec_num_steps": 3,
        "position_error_m": 0.001 if success else 0.05,
        "angle_error_rad": 0.0,
        "mass_scale": kw.get("mass", 1.0),
        "robot_friction_scale": 1.0,
        "friction_scales": json.dumps({"table": kw.get("mu", 1.0)}),
        "start_dx_m": 0.001,
        "start_dtheta_rad": 0.0,
    }


def test_the_report_groups_failures_by_step_and_reason():
    plan = hierplan.plan(hierplan.load_scenario(PUSH)).to_plan_file()
    assert len(plan.steps) == 4
    kinds = [s.kind for s in plan.steps]
    transfer = kinds.index("transfer")
    rows = [
        _row(0, True, 3, ""),
        _row(1, False, 1, "final pose is 51.0 mm and 0.00 deg from the goal", mu=0.7),
        _row(2, False, 1, "final pose is 48.2 mm and 0.00 deg from the goal", mu=0.75),
        _row(3, False, 3, "final pose is 12.0 mm from the goal", transfer, "{(table, e0, e2)}"),
        _row(4, False, 3, "final pose is 13.0 mm from the goal"),
    ]
    text = robustness_report(rows, plan, "push", PerturbationRanges())
    assert "**Goal reached: 1/5** (20%)" in text
    table = "{(table, e0, e2)}"
    assert (
        f"| stopped in step 2 of 3 ({kinds[2]} to {table}) | - | 2 | "
        "final pose is # mm and # deg from the goal |" in text
    )
    assert (
        f"| step {transfer} of 3 (transfer to {table}) timed out first | {table} | 1 | "
        "final pose is # mm from the goal |" in text
    )
    assert "| all 3 steps on time | - | 1 |" in text
    assert "1 of 5 executions had such a transfer" in text
    # frictions 0.7, 0.75 (lowest quarter of x0.7-1.3), 1.0 (third) for the rest
    assert "| lowest obstacle friction (x0.70 to x1.30) | 0/2 | - | 1/3 | - |" in text
    assert "| mass (x0.80 to x1.20) | - | - | 1/5 | - |" in text


@pytest.mark.parametrize("bad", [["-n", "0"], ["-n", "2", "--seed", "-1"]])
def test_bad_arguments_exit_2(bad, capsys):
    with pytest.raises(SystemExit) as info:
        main(["robustness", str(PUSH), *bad, "--serial"])
    assert info.value.code == 2
