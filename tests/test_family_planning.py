"""A seeded sample of the task family planned end to end: one task of every kind.

The family benchmark (``hierplan bench --family``, ``docs/benchmarks.md``) plans 40 tasks of
seed 0; this sample takes seed 1 (other draws of the same ranges) so the suite does not test
only the benchmark's tasks. Every task must plan at the scenario defaults, the plan must pass
the independent validator and stay within the quality bound (detour ratio at most 3).
"""

from __future__ import annotations

import pytest

import hierplan
from hierplan.family import KINDS, generate_family
from hierplan.plan_file import strip_timings
from hierplan.quality import plan_quality

SEED = 1
TASKS = {t.kind: t for t in generate_family(len(KINDS), SEED)}


@pytest.mark.parametrize("kind", KINDS)
def test_a_task_of_each_kind_plans_valid_and_without_detours(kind):
    task = TASKS[kind]
    scenario = hierplan.loads_scenario(task.text, task.filename)
    result = hierplan.plan(scenario, time_limit_s=60.0)
    assert result, f"{task.name}: {result.stage}: {result.reason}"
    plan = result.to_plan_file()
    report = hierplan.check(scenario, plan)
    assert report, [str(v) for v in report.violations]
    quality = plan_quality(scenario, plan)
    assert quality is not None and quality.detour_ratio <= 3.0, quality
    assert plan.extra["quality"] == quality.to_dict()
    # the plan moves the object from the start to the goal
    assert plan.steps[0].X_WO == pytest.approx(scenario.start, abs=1e-9)
    assert plan.steps[-1].X_WO[:2] == pytest.approx(scenario.goal[:2], abs=1e-6)


def test_the_same_task_and_seed_give_the_same_plan():
    task = TASKS["carry"]
    scenario = hierplan.loads_scenario(task.text, task.filename)
    a, b = (strip_timings(hierplan.plan(scenario).to_plan_file().to_dict()) for _ in range(2))
    assert a == b
