"""The points of a sweep and what is done at each: :class:`Point`, :func:`run_point`, the row.

A point is one scenario (its YAML text travels with it, so a worker needs no shared files),
one seed, values of some of :data:`PARAMETERS`, and what to do: plan (unless a plan is given),
check the plan with the independent validator, simulate it (in the nominal world, or in a
perturbed one, :mod:`hierplan.execution.perturb`). :func:`run_point` is a pure module-level
function of the point: it never raises; anything that goes wrong becomes a row with status
``error``, the step it happened in (``stage``) and the exception (``error``).

Its **id** (:attr:`Point.id`) is a hash of what defines the work (the scenario text, the seed,
the parameters set, the actions, the perturbation, a given plan), never of timings or workers:
the same config gives the same ids, so a stored row stands for its point on resume.

:data:`PARAMETERS` is the one place where a swept parameter is defined: its type (the row's
column), how a value is checked, where it is applied (a keyword of :func:`hierplan.plan` or of
:func:`hierplan.simulate`) and what it is when not swept. A new keyword of either function
becomes a sweep parameter (config key, row column, report table) with one entry here.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hierplan.execution.perturb import PerturbationRanges
    from hierplan.scenario import Scenario

PLANNERS = ("hierarchical", "combined")


def _one_of(*choices: str) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        return None if v in choices else f"must be one of {', '.join(choices)}, got {v!r}"

    return check


def _int_at_least(low: int) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        ok = isinstance(v, int) and not isinstance(v, bool) and v >= low
        return None if ok else f"must be an integer >= {low}, got {v!r}"

    return check


def _positive_number(v: Any) -> str | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
    return None if ok else f"must be a number > 0, got {v!r}"


def _fraction(v: Any) -> str | None:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v < 1
    return None if ok else f"must be a number in [0, 1), got {v!r}"


@dataclass(frozen=True)
class Parameter:
    """A parameter a sweep may grid over.

    Attributes:
        applies_to: ``plan`` (a keyword of :func:`hierplan.plan`) or ``simulate`` (a keyword
            of :func:`hierplan.simulate`).
        kind: the row column's type: ``str``, ``int``, ``float`` or ``bool``.
        check: ``None`` for a good value, else what is wrong with it.
        default: the value in effect when the sweep does not set it (from the scenario).
        doc: one line for the documentation.
    """

    applies_to: str
    kind: str
    check: Callable[[Any], str | None]
    default: Callable[[Scenario], Any]
    doc: str


PARAMETERS: dict[str, Parameter] = {
    "planner": Parameter(
        "plan", "str", _one_of(*PLANNERS), lambda sc: "hierarchical", "hierarchical or combined"
    ),
    "poses_per_state": Parameter(
        "plan",
        "int",
        _int_at_least(1),
        lambda sc: sc.planner.poses_per_state,
        "object poses sampled per contact state",
    ),
    "surface_discretization": Parameter(
        "plan",
        "int",
        _int_at_least(3),
        lambda sc: sc.planner.surface_discretization,
        "robot contact points on the object boundary",
    ),
    "time_limit_s": Parameter(
        "plan",
        "float",
        _positive_number,
        lambda sc: float(sc.planner.time_limit_s),
        "wall-clock budget of one planning run (s)",
    ),
    "margin": Parameter(
        "plan",
        "float",
        _fraction,
        lambda sc: float(sc.planner.margin.friction),
        "friction and force margin of the force programs, as --margin X (0: the paper's)",
    ),
    "replan": Parameter(
        "simulate",
        "int",
        _int_at_least(0),
        lambda sc: 0,
        "replannings allowed when an execution departs from its plan",
    ),
}
"""Every parameter a sweep may set, by config key (see the module docstring)."""

ACTIONS = ("plan", "check", "simulate")


@dataclass(frozen=True)
class Point:
    """One unit of work of a sweep (see the module docstring).

    Attributes:
        scenario: the scenario's name.
        source: where it comes from (a file as the config names it, or the family task).
        kind: the family task's kind; empty for a scenario file.
        text: the scenario file's text.
        seed: the planner's seed; ``None``: the scenario's.
        params: ``(name, value)`` of the :data:`PARAMETERS` set, sorted by name.
        check: re-check the plan with the validator.
        simulate: execute the plan in the plant.
        perturbation: seed of the perturbed world (:func:`hierplan.execution.perturb.perturb`);
            ``None``: the nominal world.
        ranges: the perturbation ranges (``None``: the defaults).
        plan_text: a plan file's JSON to use instead of planning (robustness runs).
    """

    scenario: str
    source: str
    kind: str
    text: str
    seed: int | None = None
    params: tuple[tuple[str, Any], ...] = ()
    check: bool = True
    simulate: bool = False
    perturbation: int | None = None
    ranges: PerturbationRanges | None = None
    plan_text: str | None = None

    @property
    def scenario_sha(self) -> str:
        return _sha(self.text)

    @property
    def plan_sha(self) -> str | None:
        """The digest of the given plan without its timings (:func:`plan_digest`)."""
        return None if self.plan_text is None else plan_digest(json.loads(self.plan_text))

    @property
    def id(self) -> str:
        """A stable hash of what defines the work (16 hex digits)."""
        key = {
            "scenario": self.scenario_sha,
            "seed": self.seed,
            "params": dict(self.params),
            "check": self.check,
            "simulate": self.simulate,
            "perturbation": self.perturbation,
            "ranges": None
            if self.perturbation is None or self.ranges is None
            else self.ranges.to_dict(),
            "plan": self.plan_sha,
        }
        return _sha(json.dumps(key, sort_keys=True))[:16]

    def label(self) -> str:
        """A short line naming the point, for progress."""
        parts = [self.scenario]
        if self.seed is not None:
            parts.append(f"seed={self.seed}")
        parts += [f"{k}={v}" for k, v in self.params]
        if self.perturbation is not None:
            parts.append(f"perturbation={self.perturbation}")
        return " ".join(parts)


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def plan_digest(plan: dict[str, Any]) -> str:
    """A digest of a plan file's dictionary without its wall-clock fields: two runs that make
    the same plan have the same digest (16 hex digits)."""
    from hierplan.plan_file import strip_timings

    return _sha(json.dumps(strip_timings(plan), sort_keys=True))[:16]


# ------------------------------------------------------------------------------ the row

_FIXED_COLUMNS: list[tuple[str, str]] = [
    ("point_id", "str"),
    ("scenario", "str"),
    ("kind", "str"),
    ("source", "str"),
    ("scenario_sha", "str"),
    ("seed", "int"),
    ("check", "bool"),
    ("simulate", "bool"),
    ("perturbation", "int"),
]
_OUTCOME_COLUMNS: list[tuple[str, str]] = [
    ("status", "str"),
    ("stage", "str"),
    ("reason", "str"),
    ("error", "str"),
    ("plan_sha", "str"),
    ("plan_time_s", "float"),
    ("object_contact_time_s", "float"),
    ("object_pose_time_s", "float"),
    ("robot_contact_time_s", "float"),
    ("check_time_s", "float"),
    ("simulate_time_s", "float"),
    ("object_contact_nodes", "int"),
    ("object_pose_nodes", "int"),
    ("robot_contact_nodes", "int"),
    ("programs_solved", "int"),
    ("backtracks", "int"),
    ("attempts", "int"),
    ("steps", "int"),
    ("transfers", "int"),
    ("contact_states", "int"),
    ("object_travel_m", "float"),
    ("straight_m", "float"),
    ("detour_ratio", "float"),
    ("finger_travel_m", "float"),
    ("valid", "bool"),
    ("violations", "int"),
    ("exec_success", "bool"),
    ("exec_reason", "str"),
    ("position_error_m", "float"),
    ("angle_error_rad", "float"),
    ("exec_steps_completed", "int"),
    ("exec_num_steps", "int"),
    ("exec_timeouts", "int"),
    ("exec_first_timeout", "int"),
    ("states_followed", "bool"),
    ("exec_missing_state", "str"),
    ("max_penetration_m", "float"),
    ("peak_finger_force_n", "float"),
    ("simulated_s", "float"),
    ("mass_scale", "float"),
    ("robot_friction_scale", "float"),
    ("friction_scales", "str"),
    ("start_dx_m", "float"),
    ("start_dy_m", "float"),
    ("start_dtheta_rad", "float"),
    ("pushed_out_m", "float"),
    ("worker", "str"),
    ("hierplan_version", "str"),
    ("drake_version", "str"),
    ("finished_at", "float"),
]


def row_columns() -> list[tuple[str, str]]:
    """``(name, type)`` of every column of a row, in order: the point, one column per
    parameter of :data:`PARAMETERS`, the outcome."""
    params = [(name, p.kind) for name, p in PARAMETERS.items()]
    return _FIXED_COLUMNS[:6] + params + _FIXED_COLUMNS[6:] + _OUTCOME_COLUMNS


TIMING_COLUMNS = frozenset(
    {
        "plan_time_s",
        "object_contact_time_s",
        "object_pose_time_s",
        "robot_contact_time_s",
        "check_time_s",
        "simulate_time_s",
        "worker",
        "finished_at",
    }
)
"""Columns that differ between two runs of the same point (wall clock, the worker)."""


@cache
def _versions() -> tuple[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    import hierplan

    try:
        drake = version("drake")
    except PackageNotFoundError:
        drake = ""
    return hierplan.__version__, drake


def empty_row(point: Point) -> dict[str, Any]:
    """The row of ``point`` with its parameters filled in and no outcome yet."""
    row: dict[str, Any] = dict.fromkeys(name for name, _ in row_columns())
    hv, dv = _versions()
    row.update(
        point_id=point.id,
        scenario=point.scenario,
        kind=point.kind,
        source=point.source,
        scenario_sha=point.scenario_sha[:16],
        seed=point.seed,
        check=point.check,
        simulate=point.simulate,
        perturbation=point.perturbation,
        plan_sha=point.plan_sha,
        worker=f"{socket.gethostname()}:{os.getpid()}",
        hierplan_version=hv,
        drake_version=dv,
    )
    row.update(dict(point.params))
    return row


def error_row(point: Point, stage: str, error: str) -> dict[str, Any]:
    """The row of a point that could not be run to its end."""
    row = empty_row(point)
    row.update(status="error", stage=stage, error=error, reason=error, finished_at=time.time())
    return row


def run_point(point: Point) -> dict[str, Any]:
    """Does the work of ``point`` and returns its row (every column of :func:`row_columns`).

    Never raises: an exception ends the point with status ``error``.
    """
    row = empty_row(point)
    stage = "load"
    try:
        import hierplan

        scenario = hierplan.loads_scenario(point.text, point.source)
        given = dict(point.params)
        for name, p in PARAMETERS.items():
            if name not in given:
                row[name] = p.default(scenario)
        row["seed"] = scenario.planner.random_seed if point.seed is None else point.seed
        stage = "plan"
        plan_file = _plan(point, scenario, given, row)
        if plan_file is not None and point.check:
            stage = "check"
            t0 = time.perf_counter()
            report = hierplan.check(scenario, plan_file)
            row.update(
                check_time_s=time.perf_counter() - t0,
                valid=bool(report),
                violations=len(report.violations),
            )
        if plan_file is not None and point.simulate:
            stage = "simulate"
            _simulate(point, scenario, plan_file, given, row)
    except Exception as exc:  # noqa: BLE001 - a point's failure is a row, never a crash
        row.update(status="error", stage=stage, error=_describe(exc), reason=_describe(exc))
    row["finished_at"] = time.time()
    return row


def _describe(exc: BaseException) -> str:
    where = traceback.extract_tb(exc.__traceback__)
    at = f" (at {os.path.basename(where[-1].filename)}:{where[-1].lineno})" if where else ""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}{at}"


def _plan(point: Point, scenario: Scenario, given: dict[str, Any], row: dict[str, Any]):  # noqa: ANN202
    """Plans (or reads the given plan) and fills the planning columns; the plan file or
    ``None`` when there is no plan."""
    import hierplan
    from hierplan.plan_file import Plan
    from hierplan.quality import plan_quality

    if point.plan_text is not None:
        plan_file = Plan.from_dict(json.loads(point.plan_text), "<given plan>")
        row.update(status=plan_file.status)
    else:
        kwargs = {k: v for k, v in given.items() if PARAMETERS[k].applies_to == "plan"}
        t0 = time.perf_counter()
        result = hierplan.plan(scenario, seed=point.seed, **kwargs)
        elapsed = time.perf_counter() - t0
        s = result.stats
        row.update(
            status=result.status.value,
            stage=result.stage,
            reason=result.reason,
            plan_time_s=elapsed,
            object_contact_time_s=s.object_contact.time_s,
            object_pose_time_s=s.object_pose.time_s,
            robot_contact_time_s=s.robot_contact.time_s,
            object_contact_nodes=s.object_contact.nodes,
            object_pose_nodes=s.object_pose.nodes,
            robot_contact_nodes=s.robot_contact.nodes,
            programs_solved=sum(
                st.programs_solved or 0 for st in (s.object_contact, s.object_pose, s.robot_contact)
            ),
            backtracks=result.backtracks,
            attempts=result.attempts_total,
        )
        plan_file = result.to_plan_file()
        row["plan_sha"] = plan_digest(plan_file.to_dict())
        if not result:
            return None
    if not plan_file:
        return None
    q = plan_quality(scenario, plan_file)
    if q is not None:
        row.update(
            steps=q.steps,
            transfers=q.transfers,
            contact_states=q.contact_states,
            object_travel_m=q.object_travel_m,
            straight_m=q.straight_m,
            detour_ratio=q.detour_ratio if math.isfinite(q.detour_ratio) else None,
            finger_travel_m=q.finger_travel_m,
        )
    return plan_file


def _simulate(point: Point, scenario: Scenario, plan_file, given, row) -> None:  # noqa: ANN001
    import hierplan
    from hierplan.contacts import state_to_str

    options = {k: v for k, v in given.items() if PARAMETERS[k].applies_to == "simulate"}
    if point.perturbation is not None:
        from hierplan.execution.perturb import perturb

        p = perturb(scenario, point.perturbation, point.ranges)
        options.update(world=p.world, X_WO_start=p.X_WO_start)
        row.update(
            mass_scale=p.mass_scale,
            robot_friction_scale=p.robot_friction_scale,
            friction_scales=json.dumps(dict(p.friction_scales)),
            start_dx_m=p.offset[0],
            start_dy_m=p.offset[1],
            start_dtheta_rad=p.offset[2],
            pushed_out_m=p.pushed_out,
        )
    t0 = time.perf_counter()
    res = hierplan.simulate(scenario, plan_file, **options)
    row.update(
        simulate_time_s=time.perf_counter() - t0,
        exec_success=bool(res.success),
        exec_reason=res.reason,
        position_error_m=res.position_error,
        angle_error_rad=res.angle_error,
        exec_steps_completed=res.steps_completed,
        exec_num_steps=res.num_steps,
        exec_timeouts=len(res.timeouts),
        exec_first_timeout=min(res.timeouts) if res.timeouts else None,
        states_followed=res.states_followed,
        exec_missing_state=None if res.missing_state is None else state_to_str(res.missing_state),
        max_penetration_m=res.max_penetration,
        peak_finger_force_n=max(res.peak_finger_forces, default=0.0),
        simulated_s=res.sim_time,
    )


def failed(row: dict[str, Any]) -> bool:
    """Whether a row counts as a failure: no plan, an invalid plan, an execution that missed
    the goal, or an error."""
    return (
        row.get("status") != "success"
        or row.get("valid") is False
        or row.get("exec_success") is False
    )
