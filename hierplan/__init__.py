"""hierplan: hierarchical planning for multi-contact non-prehensile manipulation.

The planner of "Hierarchical planning for multi-contact non-prehensile manipulation": an
object-contact graph, an object-pose graph and a robot-contact graph searched in turn, with
backtracking, on Drake programs (IPOPT for geometry, Clarabel for forces) and pymunk collision;
plans are re-checked by an independent validator and executed in a Drake ``MultibodyPlant``.

A script needs only this namespace:

>>> from pathlib import Path
>>> import hierplan
>>> models = Path(hierplan.__file__).resolve().parents[1] / "models"
>>> scenario = hierplan.load_scenario(models / "shelf.yaml")
>>> result = hierplan.plan(scenario, seed=0, poses_per_state=2, surface_discretization=12)
>>> result.status, result.stage
(<PlanStatus.SUCCESS: 'success'>, None)
>>> steps = result.to_plan_file().steps
>>> steps[0].kind, steps[-1].kind
('start', 'transit')
>>> bool(hierplan.check(scenario, result))
True

``hierplan.simulate(scenario, result)`` executes the plan in the plant (a few seconds) and gives
an :class:`ExecutionResult`; ``hierplan.write_plan(path, result.to_plan_file())`` and
``hierplan.read_plan(path)`` keep plans in files (``plan.json``). A plan that does not exist is
a result (``result.status``, ``result.stage``, ``result.reason``), never an exception; malformed
input raises :class:`ScenarioError` or :class:`PlanFileError`, each naming the file and field.

The names (loaded on first use, so ``import hierplan`` itself is cheap):

=====================  ==============================================================
``load_scenario``      read and validate a scenario file, start and goal included
``loads_scenario``     the same for YAML text
``plan``               plan a scenario: ``planner="hierarchical"`` or ``"combined"``
``check``              the independent validator; a :class:`ValidationReport`
``simulate``           execute a plan in the plant; an :class:`ExecutionResult`
``read_plan``          read a ``plan.json``; ``write_plan`` writes one (atomically)
``Scenario``           the typed scenario (frozen dataclasses); ``ScenarioError``
``PlanResult``         a planning outcome: ``status`` (:class:`PlanStatus`), ``stage``,
                       ``reason``, ``stats``, the three stages' results
``Plan``               the plan file's contents; ``PlanFileError``
``Backtracking``       the bounds of the backtracking search; ``ProgressEvent`` for progress
``Tolerances``         the validator's thresholds
``TerminalProgress``   a progress callback for ``plan`` (live on a terminal, lines elsewhere);
                       ``print_summary`` prints a result's per-stage table
=====================  ==============================================================
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "load_scenario": "hierplan.problem",
    "loads_scenario": "hierplan.problem",
    "Scenario": "hierplan.scenario",
    "ScenarioError": "hierplan.scenario",
    "plan": "hierplan.planners.entry",
    "PlanResult": "hierplan.planners.result",
    "PlanStatus": "hierplan.planners.result",
    "Backtracking": "hierplan.planners.result",
    "ProgressEvent": "hierplan.planners.result",
    "check": "hierplan.api",
    "simulate": "hierplan.api",
    "Plan": "hierplan.plan_file",
    "PlanFileError": "hierplan.plan_file",
    "read_plan": "hierplan.plan_file",
    "write_plan": "hierplan.plan_file",
    "ValidationReport": "hierplan.validate_plan",
    "Tolerances": "hierplan.validate_plan",
    "ExecutionResult": "hierplan.execution.simulate",
    "TerminalProgress": "hierplan.terminal",
    "print_summary": "hierplan.terminal",
}

__all__ = [
    "Backtracking",
    "ExecutionResult",
    "Plan",
    "PlanFileError",
    "PlanResult",
    "PlanStatus",
    "ProgressEvent",
    "Scenario",
    "ScenarioError",
    "TerminalProgress",
    "Tolerances",
    "ValidationReport",
    "check",
    "load_scenario",
    "loads_scenario",
    "plan",
    "print_summary",
    "read_plan",
    "simulate",
    "write_plan",
]

if TYPE_CHECKING:
    from hierplan.api import check, simulate
    from hierplan.execution.outcome import ExecutionResult
    from hierplan.plan_file import Plan, PlanFileError, read_plan, write_plan
    from hierplan.planners.entry import plan
    from hierplan.planners.result import Backtracking, PlanResult, PlanStatus, ProgressEvent
    from hierplan.problem import load_scenario, loads_scenario
    from hierplan.scenario import Scenario, ScenarioError
    from hierplan.terminal import TerminalProgress, print_summary
    from hierplan.validate_plan import Tolerances, ValidationReport


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hierplan' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
