"""The plan file ``plan.json`` (format ``hierplan.plan/1``): dataclasses, writing and reading.

A plan is the outcome of one planning run: its status (``success``, ``no_plan`` or
``timeout``), why it failed (stage and reason), the parameters, per-stage statistics, the
contact states it passes through and, on success, the steps: ``start``, then ``transit`` and
``transfer`` steps, each with the object pose, the finger contacts and the finger and
environment forces. ``docs/usage.md`` shows a whole file; the fields are:

* ``steps[i].pose``: ``X_WO = [x, y, theta]`` of the object after the step.
* ``steps[i].contact_state``: index into ``contact_states`` (the state at ``pose``).
* ``steps[i].fingers``: one entry per finger, ``null`` or ``{"edge": "e3", "s": 0.05, "point":
  [x, y], "force": [fx, fy]}`` (``s`` in metres along the edge from its first vertex).
* ``steps[i].environment``: ``{"obstacle", "point", "force", "mode"}`` per environment point
  contact, ``mode`` ``sticking`` or ``sliding``.
* ``steps[i].motion``: ``null`` except on transfers: ``{"type", "direction", "pivot", "k"}``.

Points and forces are world-frame and act on the object. The forces of a start or transit step
hold the object still at its pose; those of a transfer are the forces at the *start* of the
motion (the previous step's pose, where its points lie too) and, unless the move is prehensile,
their net wrench with gravity is ``k * direction`` (paper eq. 3).

This module is plain data (no geometry, no solvers), so the independent validator
(:mod:`hierplan.validate_plan`) can read plans without the planner's code. Unknown keys are
kept in each record's ``extra`` mapping and written back, so files with extra fields
round-trip.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

FORMAT = "hierplan.plan/1"
STATUSES = ("success", "no_plan", "timeout")
STAGES = ("object_contact", "object_pose", "robot_contact")
STEP_KINDS = ("start", "transit", "transfer")
MOTION_TYPES = ("translation", "rotation", "prehensile")
MODES = ("sticking", "sliding")

Status = Literal["success", "no_plan", "timeout"]
Stage = Literal["object_contact", "object_pose", "robot_contact"]
StepKind = Literal["start", "transit", "transfer"]
MotionType = Literal["translation", "rotation", "prehensile"]
EnvironmentMode = Literal["sticking", "sliding"]


class PlanFileError(ValueError):
    """A plan file or plan dictionary is malformed.

    Attributes:
        file: the file (or ``<dict>``).
        problems: ``(field, message)`` pairs, every fault found; ``field`` is a dotted path such
            as ``steps[3].fingers[1].s``.
    """

    def __init__(self, file: str, problems: Sequence[tuple[str, str]]) -> None:
        self.file = file
        self.problems = list(problems)
        lines = [f"{file}: {f}: {m}" if f else f"{file}: {m}" for f, m in self.problems]
        super().__init__("\n".join(lines))

    def __reduce__(self) -> tuple:
        # rebuilt from its own arguments (the default passes the message as ``file``)
        return (type(self), (self.file, self.problems))


# ------------------------------------------------------------------------------------- records


class PlanContact(NamedTuple):
    """A principal contact as the plan file names it: obstacle, object feature, fixed feature."""

    obstacle: str
    object: str
    fixed: str

    def to_dict(self) -> dict[str, str]:
        return {"obstacle": self.obstacle, "object": self.object, "fixed": self.fixed}


@dataclass(frozen=True)
class FingerContact:
    """A finger on the object.

    Attributes:
        edge: object edge index (``e{edge}`` in the file).
        s: metres along the edge from its first vertex.
        p_W: world point of the contact.
        f_W: world force the finger applies to the object.
    """

    edge: int
    s: float
    p_W: tuple[float, float]
    f_W: tuple[float, float]
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def same_contact(self, other: FingerContact | None, tol: float = 1e-9) -> bool:
        """Whether ``other`` is the same object-frame contact (same edge, same ``s``)."""
        return other is not None and other.edge == self.edge and abs(other.s - self.s) <= tol

    def to_dict(self) -> dict[str, Any]:
        d = {
            "edge": f"e{self.edge}",
            "s": self.s,
            "point": list(self.p_W),
            "force": list(self.f_W),
        }
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class EnvironmentForce:
    """An environment point contact on the object and its force.

    Attributes:
        obstacle: obstacle name.
        p_W: world point.
        f_W: world force the obstacle applies to the object.
        mode: ``sticking`` or ``sliding``.
    """

    obstacle: str
    p_W: tuple[float, float]
    f_W: tuple[float, float]
    mode: EnvironmentMode = "sticking"
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "obstacle": self.obstacle,
            "point": list(self.p_W),
            "force": list(self.f_W),
            "mode": self.mode,
        }
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class StepMotion:
    """The motion of a transfer.

    Attributes:
        type: ``translation``, ``rotation`` or ``prehensile``.
        direction: ``[dx, dy, dtheta]`` of eq. (3) (may be ``None`` for prehensile moves).
        pivot_W: centre of rotation (rotations only).
        k: the positive scale of eq. (3); ``None`` for prehensile moves.
    """

    type: MotionType
    direction: tuple[float, float, float] | None
    pivot_W: tuple[float, float] | None
    k: float | None
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "type": self.type,
            "direction": None if self.direction is None else list(self.direction),
            "pivot": None if self.pivot_W is None else list(self.pivot_W),
            "k": self.k,
        }
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class PlanStep:
    """One step of a plan.

    Attributes:
        kind: ``start``, ``transit`` or ``transfer``.
        X_WO: object pose after the step.
        contact_state: index into :attr:`Plan.contact_states`.
        fingers: one entry per finger (``None`` = not touching).
        environment: environment point contacts with their forces.
        motion: the transfer's motion; ``None`` otherwise.
    """

    kind: StepKind
    X_WO: tuple[float, float, float]
    contact_state: int
    fingers: tuple[FingerContact | None, ...]
    environment: tuple[EnvironmentForce, ...] = ()
    motion: StepMotion | None = None
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "kind": self.kind,
            "pose": list(self.X_WO),
            "contact_state": self.contact_state,
            "fingers": [None if f is None else f.to_dict() for f in self.fingers],
            "environment": [e.to_dict() for e in self.environment],
            "motion": None if self.motion is None else self.motion.to_dict(),
        }
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class StageStats:
    """Counts and time of one stage.

    Attributes:
        nodes: graph nodes built.
        path_nodes: nodes on the path found (0 if none).
        time_s: wall time of the stage, summed over backtracking attempts.
        programs_solved: optimisation programs solved (``None`` if not counted).
    """

    nodes: int = 0
    path_nodes: int = 0
    time_s: float = 0.0
    programs_solved: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"nodes": self.nodes, "path_nodes": self.path_nodes}
        d["time_s"] = self.time_s
        if self.programs_solved is not None:
            d["programs_solved"] = self.programs_solved
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class PlanStats:
    """Statistics of a run: one :class:`StageStats` per stage, backtracks and total time."""

    object_contact: StageStats = field(default_factory=StageStats)
    object_pose: StageStats = field(default_factory=StageStats)
    robot_contact: StageStats = field(default_factory=StageStats)
    backtracks: int = 0
    total_time_s: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def stage(self, name: str) -> StageStats:
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {s: self.stage(s).to_dict() for s in STAGES}
        d["backtracks"] = self.backtracks
        d["total_time_s"] = self.total_time_s
        return _with_extra(d, self.extra)


@dataclass(frozen=True)
class Failure:
    """Why a run produced no plan: the stage that failed last and a reason in words."""

    stage: Stage
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"stage": self.stage, "reason": self.reason}


@dataclass(frozen=True)
class PlanParams:
    """The parameters a plan was made with (extra ones, e.g. ``time_limit_s``, in ``extra``)."""

    planner: str
    poses_per_state: int
    surface_discretization: int
    random_seed: int
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "planner": self.planner,
            "poses_per_state": self.poses_per_state,
            "surface_discretization": self.surface_discretization,
            "random_seed": self.random_seed,
        }
        return _with_extra(d, self.extra)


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
        return _with_extra(d, self.extra)

    @staticmethod
    def from_dict(data: Any, file: str = "<dict>") -> Plan:
        """Reads a plan from its dictionary form.

        Raises:
            PlanFileError: listing every malformed field.
        """
        return _Reader(file).plan(data)


def _with_extra(d: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``d`` followed by the extra fields that do not repeat one of its keys."""
    return {**d, **{k: v for k, v in extra.items() if k not in d}}


# --------------------------------------------------------------------------------- file I/O


def plan_to_json(plan: Plan) -> str:
    """The JSON text of a plan (two-space indent, fields in schema order, final newline)."""
    return json.dumps(plan.to_dict(), indent=2, allow_nan=False) + "\n"


def write_plan(path: str | os.PathLike[str], plan: Plan) -> Path:
    """Writes ``plan`` to ``path`` atomically (a temporary file, then ``os.replace``).

    Returns:
        The path written.
    """
    from hierplan.io import write_atomic

    return write_atomic(path, plan_to_json(plan))


def read_plan(path: str | os.PathLike[str]) -> Plan:
    """Reads and checks the structure of a plan file.

    Raises:
        PlanFileError: for a missing or unreadable file, invalid JSON (with line and column)
            and every malformed field (with its path in the file).
    """
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFileError(file, [("", "no such file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(file, [("", f"cannot read the file: {exc}")]) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            file, [(f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}")]
        ) from None
    return Plan.from_dict(data, file)


def strip_timings(d: Any) -> Any:
    """A copy of a plan dictionary without wall-clock fields (keys ending in ``time_s``).

    Two runs with the same seed give equal stripped dictionaries.
    """
    if isinstance(d, dict):
        return {k: strip_timings(v) for k, v in d.items() if not k.endswith("time_s")}
    if isinstance(d, list):
        return [strip_timings(v) for v in d]
    return d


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
