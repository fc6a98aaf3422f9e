"""Every grid cell of the paper's Tables I and III: the planner (all three stages, the scenario's
seed) finds a plan, the independent validator accepts it step by step, and it ends at the goal.

Tumble: 5, 10 and 15 poses per state (Table Ia) times surface discretizations 12, 20 and 40
(Table Ib); shelf: 3, 5 and 10 poses (Table IIIa) times 12, 20 and 40 (Table IIIb). The
benchmark (``hierplan bench``) times the same cells; here only what the plans must satisfy is
checked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hierplan.planners import plan
from hierplan.problem import load_scenario
from hierplan.validate_plan import validate_plan

MODELS = Path(__file__).resolve().parents[1] / "models"

CELLS = [("tumble", k, d) for k in (5, 10, 15) for d in (12, 20, 40)] + [
    ("shelf", k, d) for k in (3, 5, 10) for d in (12, 20, 40)
]

_SCENARIOS: dict = {}


def _scenario(name: str):  # noqa: ANN202
    if name not in _SCENARIOS:
        _SCENARIOS[name] = load_scenario(MODELS / f"{name}.yaml")
    return _SCENARIOS[name]


@pytest.mark.parametrize(("name", "k", "d"), CELLS, ids=[f"{n}-{k}-{d}" for n, k, d in CELLS])
def test_table_cell_plans_and_passes_the_independent_validator(name: str, k: int, d: int) -> None:
    sc = _scenario(name)
    r = plan(sc, poses_per_state=k, surface_discretization=d)
    assert r, f"{r.stage}: {r.reason}"
    pf = r.to_plan_file()
    assert pf.params.poses_per_state == k and pf.params.surface_discretization == d
    report = validate_plan(sc, pf)
    assert report, [str(v) for v in report.violations]
    # from the start pose to the goal pose, with no fingers at either end
    first, last = pf.steps[0], pf.steps[-1]
    np.testing.assert_allclose(first.X_WO, sc.X_WO_start, atol=1e-9)
    np.testing.assert_allclose(last.X_WO, sc.X_WO_goal, atol=1e-9)
    assert all(f is None for f in first.fingers) and all(f is None for f in last.fingers)
    # the robot-contact graph was built with N points: poses * (N + 1)^n candidate states
    rc = r.stats.robot_contact
    assert rc.extra["candidates"] % (d + 1) ** sc.robot.fingers == 0
    assert rc.extra["candidates"] // (d + 1) ** sc.robot.fingers >= len(r.object_pose.path)
