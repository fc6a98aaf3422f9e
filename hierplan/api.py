"""The functions a script calls, re-exported by :mod:`hierplan`: each takes the plain objects a
user has at hand (a scenario, a plan in any of its forms) and gives a result object.

- :func:`check`: the independent validator (:func:`hierplan.validate_plan.validate_plan`) on a
  plan result, a plan file object or a path to ``plan.json``.
- :func:`simulate`: execution in the Drake plant (:func:`hierplan.execution.simulate.simulate`)
  of the same.

Planning itself is :func:`hierplan.planners.plan`; loading is
:func:`hierplan.problem.load_scenario`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hierplan.execution.outcome import ExecutionResult
    from hierplan.plan_file import Plan
    from hierplan.planners.result import PlanResult
    from hierplan.scenario import Scenario
    from hierplan.validate_plan import Tolerances, ValidationReport


def as_plan_file(plan: Any) -> Plan:
    """The plan file object of ``plan``: a :class:`~hierplan.planners.result.PlanResult`, a
    :class:`~hierplan.plan_file.Plan`, or a path to a ``plan.json``.

    Raises:
        PlanFileError: for a path to a malformed plan file.
        TypeError: for anything else.
    """
    from hierplan.plan_file import Plan, read_plan
    from hierplan.planners.result import PlanResult

    if isinstance(plan, Plan):
        return plan
    if isinstance(plan, PlanResult):
        return plan.to_plan_file()
    if isinstance(plan, str | Path):
        return read_plan(plan)
    raise TypeError(f"expected a PlanResult, a Plan or a path to plan.json, got {type(plan)}")


def check(
    scenario: Scenario, plan: PlanResult | Plan | str | Path, tolerances: Tolerances | None = None
) -> ValidationReport:
    """Re-verifies ``plan`` against ``scenario`` with the independent validator: step sequence,
    motions, equilibrium (eqs. 1 and 3), friction cones, force bounds, penetration.

    Args:
        scenario: the scenario the plan is for.
        plan: a plan result, a plan file object or a path to ``plan.json``.
        tolerances: the validator's thresholds (default
            :class:`~hierplan.validate_plan.Tolerances`).

    Returns:
        A :class:`~hierplan.validate_plan.ValidationReport`, truthy when the plan is valid; its
        ``violations`` name each step at fault.
    """
    from hierplan.validate_plan import validate_plan

    return validate_plan(scenario, as_plan_file(plan), tolerances)


def simulate(
    scenario: Scenario, plan: PlanResult | Plan | str | Path, **options: Any
) -> ExecutionResult:
    """Executes ``plan`` in the simulated Drake plant of ``scenario`` with the plan-following
    controller (paper IV-D).

    Args:
        scenario: the scenario the plan is for.
        plan: a plan result, a plan file object or a path to ``plan.json``; it must be a
            successful plan.
        **options: ``plant_params``, ``controller_params``, ``params`` (simulation parameters),
            ``add_systems``, ``world`` (the plant's scenario when the real world differs from
            the model: perturbed frictions or mass) and ``X_WO_start`` (the object's real start
            pose), as :func:`hierplan.execution.simulate.simulate` takes them, and
            ``replan``: replan up to this many times when the run departs from the plan
            (default 0; :mod:`hierplan.execution.replanning`).

    Returns:
        An :class:`~hierplan.execution.simulate.ExecutionResult`, truthy when the object ended
        within tolerance of the goal through the planned contact states.

    Raises:
        PlanFileError: when the plan has no steps or does not fit the scenario.
    """
    from hierplan.execution.plan_reader import plan_from_file
    from hierplan.execution.simulate import simulate as run

    pf = as_plan_file(plan)
    source = str(plan) if isinstance(plan, str | Path) else "<plan>"
    parsed = plan_from_file(pf, source)
    replan = int(options.pop("replan", 0) or 0)
    if replan > 0:
        from hierplan.execution.replanning import PlanAgain

        options["replanner"] = PlanAgain.for_plan(
            scenario,
            parsed,
            replan,
            world=options.get("world"),
            plant_params=options.get("plant_params"),
        )
    return run(scenario, parsed, **options)
