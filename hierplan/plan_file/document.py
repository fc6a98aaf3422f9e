"""The whole plan file (:class:`Plan`) and its field-by-field reader (``Plan.from_dict``).

:class:`Plan` is what one ``plan.json`` holds: the scenario's name, the status, the failure,
the parameters, the statistics, the contact states and the steps (the records of
:mod:`hierplan.plan_file.records`). ``Plan.from_dict`` reads a decoded JSON document with a
reader that goes on past a bad field and reports every fault at once, each with its dotted path
(``steps[3].fingers[1].s``), in one :class:`~hierplan.plan_file.records.PlanFileError`; besides
each field's type and range it checks the rules that tie fields together (a transfer's motion,
eq. 3's ``k`` and direction, a rotation's pivot, the failure and steps against the status, one
finger count for every step, contact-state indices). Unknown keys are kept in each record's
``extra`` mapping.

The reader builds :class:`Plan` and :class:`Plan` calls the reader, so the two are one file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hierplan.plan_file.records import (
    FORMAT,
    MODES,
    MOTION_TYPES,
    STAGES,
    STATUSES,
    STEP_KINDS,
    EnvironmentForce,
    Failure,
    FingerContact,
    PlanContact,
    PlanFileError,
    PlanParams,
    PlanStats,
    PlanStep,
    StageStats,
    Status,
    StepMotion,
    with_extra,
)


@dataclass(frozen=True)
class Plan:
    """A whole plan file.

    Attributes:
        scenario: the scenario's name.
        status: ``success``, ``no_plan`` or ``timeout``.
        failure: ``None`` on success.
        params: the parameters used.
        stats: per-stage statistics.
        contact_states: the contact states the steps index.
        steps: the steps (empty unless ``success``).
    """

    scenario: str
    status: Status
    failure: Failure | None
    params: PlanParams
    stats: PlanStats = field(default_factory=PlanStats)
    contact_states: tuple[tuple[PlanContact, ...], ...] = ()
    steps: tuple[PlanStep, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __bool__(self) -> bool:
        return self.status == "success"

    def to_dict(self) -> dict[str, Any]:
        d = {
            "format": FORMAT,
            "scenario": self.scenario,
            "status": self.status,
            "failure": None if self.failure is None else self.failure.to_dict(),
            "params": self.params.to_dict(),
            "stats": self.stats.to_dict(),
            "contact_states": [[pc.to_dict() for pc in s] for s in self.contact_states],
            "steps": [s.to_dict() for s in self.steps],
        }
        return with_extra(d, self.extra)

    @staticmethod
    def from_dict(data: Any, file: str = "<dict>") -> Plan:
        """Reads a plan from its dictionary form.

        Raises:
            PlanFileError: listing every malformed field.
        """
        return _Reader(file).plan(data)


# ---------------------------------------------------------------------------------- reading


class _BadFieldError(Exception):
    """Internal: stops reading one record after its problem was recorded."""


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", str: "a string", list: "a list", dict: "an object"}.get(
        type(value), f"{type(value).__name__} {value!r}"
    )


class _Reader:
    def __init__(self, file: str) -> None:
        self.file = file
        self.problems: list[tuple[str, str]] = []

    def bad(self, where: str, message: str) -> _BadFieldError:
        self.problems.append((where, message))
        return _BadFieldError()

    # -------------------------------------------------------------- primitives
    def obj(self, v: Any, where: str, required: Sequence[str]) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.bad(where, f"must be an object, got {_kind(v)}")
        missing = [k for k in required if k not in v]
        if missing:
            raise self.bad(where, f"missing required field(s) {', '.join(missing)}")
        return v

    def extra(self, v: dict[str, Any], known: Sequence[str]) -> dict[str, Any]:
        return {k: x for k, x in v.items() if k not in known}

    def number(self, v: Any, where: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.bad(where, f"must be a number, got {_kind(v)}")
        if not math.isfinite(v):
            raise self.bad(where, f"must be finite, got {v!r}")
        return float(v)

    def integer(self, v: Any, where: str, low: int = 0) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.bad(where, f"must be an integer, got {_kind(v)}")
        if v < low:
            raise self.bad(where, f"must be >= {low}, got {v}")
        return int(v)

    def string(self, v: Any, where: str, choices: Sequence[str] | None = None) -> str:
        if not isinstance(v, str):
            raise self.bad(where, f"must be a string, got {_kind(v)}")
        if choices is not None and v not in choices:
            raise self.bad(where, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def vector(self, v: Any, where: str, n: int) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            raise self.bad(where, f"must be a list of {n} numbers, got {_kind(v)}")
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def feature(self, v: Any, where: str, kinds: str = "ve") -> str:
        s = self.string(v, where)
        if len(s) < 2 or s[0] not in kinds or not s[1:].isdigit():
            names = " or ".join(f"{k}<i>" for k in kinds)
            raise self.bad(where, f"must be a feature name {names}, got {s!r}")
        return s

    def list_of(self, v: Any, where: str) -> list[Any]:
        if not isinstance(v, list):
            raise self.bad(where, f"must be a list, got {_kind(v)}")
        return v

    # ---------------------------------------------------------------- records
    def plan(self, data: Any) -> Plan:
        required = (
            "format",
            "scenario",
            "status",
            "failure",
            "params",
            "stats",
            "contact_states",
            "steps",
        )
        try:
            d = self.obj(data, "", required)
            fmt = d["format"]
            if fmt != FORMAT:
                raise self.bad("format", f"must be {FORMAT!r}, got {fmt!r}")
        except _BadFieldError:
            raise PlanFileError(self.file, self.problems) from None
        out: dict[str, Any] = {}
        for key, reader in (
            ("scenario", lambda v: self.string(v, "scenario")),
            ("status", lambda v: self.string(v, "status", STATUSES)),
            ("failure", self.failure),
            ("params", self.params),
            ("stats", self.stats),
            ("contact_states", self.contact_states),
        ):
            try:
                out[key] = reader(d[key])
            except _BadFieldError:
                pass
        steps = self.steps(d["steps"], len(out.get("contact_states", ())))
        status = out.get("status")
        if status is not None and "failure" in out:
            if status == "success" and out["failure"] is not None:
                self.problems.append(("failure", "must be null when status is success"))
            if status != "success" and out["failure"] is None:
                self.problems.append(
                    ("failure", f"must give stage and reason when status is {status}")
                )
        if status is not None and status != "success" and d["steps"]:
            self.problems.append(("steps", f"must be empty when status is {status}"))
        if status == "success" and isinstance(d["steps"], list) and not d["steps"]:
            self.problems.append(("steps", "a successful plan needs at least the start step"))
        if self.problems:
            raise PlanFileError(self.file, self.problems)
        return Plan(
            scenario=out["scenario"],
            status=out["status"],  # type: ignore[arg-type]
            failure=out["failure"],
            params=out["params"],
            stats=out["stats"],
            contact_states=out["contact_states"],
            steps=tuple(steps),
            extra=self.extra(d, required),
        )

    def failure(self, v: Any) -> Failure | None:
        if v is None:
            return None
        d = self.obj(v, "failure", ("stage", "reason"))
        return Failure(
            self.string(d["stage"], "failure.stage", STAGES),  # type: ignore[arg-type]
            self.string(d["reason"], "failure.reason"),
        )

    def params(self, v: Any) -> PlanParams:
        keys = ("planner", "poses_per_state", "surface_discretization", "random_seed")
        d = self.obj(v, "params", keys)
        return PlanParams(
            planner=self.string(d["planner"], "params.planner"),
            poses_per_state=self.integer(d["poses_per_state"], "params.poses_per_state", 1),
            surface_discretization=self.integer(
                d["surface_discretization"], "params.surface_discretization", 1
            ),
            random_seed=self.integer(d["random_seed"], "params.random_seed"),
            extra=self.extra(d, keys),
        )

    def stage_stats(self, v: Any, where: str) -> StageStats:
        keys = ("nodes", "path_nodes", "time_s")
        d = self.obj(v, where, keys)
        ps = d.get("programs_solved")
        return StageStats(
            nodes=self.integer(d["nodes"], f"{where}.nodes"),
            path_nodes=self.integer(d["path_nodes"], f"{where}.path_nodes"),
            time_s=self.number(d["time_s"], f"{where}.time_s"),
            programs_solved=None if ps is None else self.integer(ps, f"{where}.programs_solved"),
            extra=self.extra(d, (*keys, "programs_solved")),
        )

    def stats(self, v: Any) -> PlanStats:
        keys = (*STAGES, "backtracks", "total_time_s")
        d = self.obj(v, "stats", keys)
        stages = {}
        for s in STAGES:
            try:
                stages[s] = self.stage_stats(d[s], f"stats.{s}")
            except _BadFieldError:
                pass
        backtracks = self.integer(d["backtracks"], "stats.backtracks")
        total = self.number(d["total_time_s"], "stats.total_time_s")
        if len(stages) != len(STAGES):
            raise _BadFieldError()
        return PlanStats(
            **stages, backtracks=backtracks, total_time_s=total, extra=self.extra(d, keys)
        )

    def contact_states(self, v: Any) -> tuple[tuple[PlanContact, ...], ...]:
        out = []
        ok = True
        for i, state in enumerate(self.list_of(v, "contact_states")):
            try:
                pcs = []
                for j, pc in enumerate(self.list_of(state, f"contact_states[{i}]")):
                    w = f"contact_states[{i}][{j}]"
                    d = self.obj(pc, w, ("obstacle", "object", "fixed"))
                    pcs.append(
                        PlanContact(
                            self.string(d["obstacle"], f"{w}.obstacle"),
                            self.feature(d["object"], f"{w}.object"),
                            self.feature(d["fixed"], f"{w}.fixed"),
                        )
                    )
                out.append(tuple(pcs))
            except _BadFieldError:
                ok = False
        if not ok:
            raise _BadFieldError()
        return tuple(out)

    def steps(self, v: Any, n_states: int) -> list[PlanStep]:
        try:
            items = self.list_of(v, "steps")
        except _BadFieldError:
            return []
        out = []
        n_fingers: int | None = None
        for i, item in enumerate(items):
            try:
                step = self.step(item, f"steps[{i}]", n_states)
            except _BadFieldError:
                continue
            if n_fingers is None:
                n_fingers = len(step.fingers)
            elif len(step.fingers) != n_fingers:
                self.problems.append(
                    (
                        f"steps[{i}].fingers",
                        f"has {len(step.fingers)} entries; earlier steps have {n_fingers}",
                    )
                )
            out.append(step)
        return out

    def step(self, v: Any, w: str, n_states: int) -> PlanStep:
        keys = ("kind", "pose", "contact_state", "fingers", "environment", "motion")
        d = self.obj(v, w, keys)
        kind = self.string(d["kind"], f"{w}.kind", STEP_KINDS)
        pose = self.vector(d["pose"], f"{w}.pose", 3)
        cs = self.integer(d["contact_state"], f"{w}.contact_state")
        if cs >= n_states:
            raise self.bad(
                f"{w}.contact_state", f"is {cs} but contact_states has only {n_states} entries"
            )
        fingers = tuple(
            self.finger(f, f"{w}.fingers[{j}]")
            for j, f in enumerate(self.list_of(d["fingers"], f"{w}.fingers"))
        )
        env = tuple(
            self.environment(e, f"{w}.environment[{j}]")
            for j, e in enumerate(self.list_of(d["environment"], f"{w}.environment"))
        )
        motion = d["motion"]
        if kind != "transfer":
            if motion is not None:
                raise self.bad(f"{w}.motion", f"must be null on a {kind} step")
            m = None
        else:
            m = self.motion(motion, f"{w}.motion")
        return PlanStep(kind, pose, cs, fingers, env, m, self.extra(d, keys))  # type: ignore[arg-type]

    def finger(self, v: Any, w: str) -> FingerContact | None:
        if v is None:
            return None
        keys = ("edge", "s", "point", "force")
        d = self.obj(v, w, keys)
        edge = self.feature(d["edge"], f"{w}.edge", "e")
        s = self.number(d["s"], f"{w}.s")
        if s < 0.0:
            raise self.bad(f"{w}.s", f"must be >= 0 (metres from the edge's first vertex), got {s}")
        return FingerContact(
            int(edge[1:]),
            s,
            self.vector(d["point"], f"{w}.point", 2),  # type: ignore[arg-type]
            self.vector(d["force"], f"{w}.force", 2),  # type: ignore[arg-type]
            self.extra(d, keys),
        )

    def environment(self, v: Any, w: str) -> EnvironmentForce:
        keys = ("obstacle", "point", "force", "mode")
        d = self.obj(v, w, keys)
        return EnvironmentForce(
            self.string(d["obstacle"], f"{w}.obstacle"),
            self.vector(d["point"], f"{w}.point", 2),  # type: ignore[arg-type]
            self.vector(d["force"], f"{w}.force", 2),  # type: ignore[arg-type]
            self.string(d["mode"], f"{w}.mode", MODES),  # type: ignore[arg-type]
            self.extra(d, keys),
        )

    def motion(self, v: Any, w: str) -> StepMotion:
        if v is None:
            raise self.bad(w, "a transfer step needs its motion")
        keys = ("type", "direction", "pivot", "k")
        d = self.obj(v, w, keys)
        typ = self.string(d["type"], f"{w}.type", MOTION_TYPES)
        direction = (
            None if d["direction"] is None else self.vector(d["direction"], f"{w}.direction", 3)
        )
        pivot = None if d["pivot"] is None else self.vector(d["pivot"], f"{w}.pivot", 2)
        k = None if d["k"] is None else self.number(d["k"], f"{w}.k")
        if typ == "rotation" and pivot is None:
            raise self.bad(f"{w}.pivot", "a rotation needs its pivot")
        if typ != "rotation" and pivot is not None:
            raise self.bad(f"{w}.pivot", f"must be null for a {typ}")
        if typ == "prehensile" and k is not None:
            raise self.bad(f"{w}.k", "must be null for a prehensile move")
        if typ != "prehensile":
            if k is None:
                raise self.bad(f"{w}.k", f"a {typ} needs k (eq. 3)")
            if direction is None:
                raise self.bad(f"{w}.direction", f"a {typ} needs its direction (eq. 3)")
        return StepMotion(typ, direction, pivot, k, self.extra(d, keys))  # type: ignore[arg-type]
