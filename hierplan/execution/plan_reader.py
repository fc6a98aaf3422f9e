"""Reading plan files (format ``hierplan.plan/1``) into small typed records.

The format is specified with the planner: a JSON document with ``format``, ``scenario``,
``status``, ``failure``, ``params``, ``stats``, ``contact_states`` and ``steps``. Each step has
``kind`` (``start``, ``transit`` or ``transfer``), ``pose`` ``[x, y, theta]``, ``contact_state``
(an index into ``contact_states``), ``fingers`` (one entry per finger: ``null`` or
``{"edge": "e3", "s": 0.05, "point": [x, y], "force": [fx, fy]}``), ``environment`` (point
contacts ``{"obstacle", "point", "force", "mode"}``) and ``motion`` (``null`` except on transfers:
``{"type", "direction", "pivot", "k"}``). Points and forces are world-frame and act on the object.
Extra fields are ignored.

Malformed files raise :class:`PlanFormatError`, whose message names the file and the field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.contacts import ContactState, PrincipalContact
from hierplan.geometry import Feature

PLAN_FORMAT = "hierplan.plan/1"
STATUSES = ("success", "no_plan", "timeout")
STAGES = ("object_contact", "object_pose", "robot_contact")
STEP_KINDS = ("start", "transit", "transfer")
MOTION_TYPES = ("translation", "rotation", "prehensile")
CONTACT_MODES = ("sticking", "sliding")


class PlanFormatError(ValueError):
    """A plan file does not follow ``hierplan.plan/1``; the message names file and field."""


@dataclass(frozen=True)
class FingerContact:
    """A robot finger on the object.

    Attributes:
        edge: index of the object edge it touches (``e{edge}``).
        s: metres along that edge from its first vertex.
        p_W: world-frame contact point as written in the file.
        f_W: world-frame force the finger applies to the object.
    """

    edge: int
    s: float
    p_W: np.ndarray
    f_W: np.ndarray


@dataclass(frozen=True)
class EnvironmentContact:
    """An environment point contact on the object.

    Attributes:
        obstacle: obstacle name.
        p_W: world-frame point.
        f_W: world-frame force on the object.
        mode: ``sticking`` or ``sliding``.
    """

    obstacle: str
    p_W: np.ndarray
    f_W: np.ndarray
    mode: str


@dataclass(frozen=True)
class PlanMotion:
    """The motion of a transfer.

    Attributes:
        type: ``translation``, ``rotation`` or ``prehensile``.
        direction: ``[dx, dy, dtheta]`` of eq. (3).
        pivot_W: world centre of rotation (rotations), else ``None``.
        k: wrench scale of eq. (3) (``None`` for prehensile moves).
    """

    type: str
    direction: np.ndarray
    pivot_W: np.ndarray | None
    k: float | None


@dataclass(frozen=True)
class PlanStep:
    """One step of a plan.

    Attributes:
        kind: ``start``, ``transit`` or ``transfer``.
        X_WO: the object pose at the end of the step.
        contact_state: index into :attr:`Plan.contact_states`.
        fingers: one entry per finger, ``None`` when the finger is off the object.
        environment: environment contacts.
        motion: the transfer's motion, ``None`` otherwise.
    """

    kind: str
    X_WO: np.ndarray
    contact_state: int
    fingers: tuple[FingerContact | None, ...]
    environment: tuple[EnvironmentContact, ...]
    motion: PlanMotion | None


@dataclass(frozen=True)
class Plan:
    """A parsed plan file.

    Attributes:
        scenario: the scenario's name.
        status: ``success``, ``no_plan`` or ``timeout``.
        failure: ``None`` on success, else ``{"stage": ..., "reason": ...}``.
        params: the planner parameters recorded in the file.
        stats: the planner statistics recorded in the file.
        contact_states: the contact states the steps index.
        steps: the steps in order.
        source: the file it was read from.
    """

    scenario: str
    status: str
    failure: dict | None
    params: dict
    stats: dict
    contact_states: tuple[ContactState, ...]
    steps: tuple[PlanStep, ...]
    source: str = "<plan>"

    @property
    def num_fingers(self) -> int:
        return len(self.steps[0].fingers) if self.steps else 0

    def state_of(self, step: PlanStep) -> ContactState:
        """The contact state of ``step``."""
        return self.contact_states[step.contact_state]

    def state_sequence(self) -> list[ContactState]:
        """The planned contact states in step order, consecutive repeats merged."""
        out: list[ContactState] = []
        for st in self.steps:
            s = self.state_of(st)
            if not out or out[-1] != s:
                out.append(s)
        return out


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, message: str) -> None:
        raise PlanFormatError(
            f"{self.source}: {where}: {message}" if where else f"{self.source}: {message}"
        )

    def mapping(self, value: Any, where: str, required: tuple[str, ...]) -> dict:
        if not isinstance(value, dict):
            self.fail(where, f"must be an object with keys {list(required)}, got {_kind(value)}")
        missing = [k for k in required if k not in value]
        if missing:
            self.fail(where, f"missing required key(s) {missing}")
        return value

    def number(self, value: Any, where: str) -> float:
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            self.fail(where, f"must be a finite number, got {_kind(value)}")
        return float(value)

    def vector(self, value: Any, where: str, n: int) -> np.ndarray:
        if not isinstance(value, list) or len(value) != n:
            self.fail(where, f"must be a list of {n} numbers, got {_kind(value)}")
        return np.array([self.number(v, f"{where}[{i}]") for i, v in enumerate(value)])

    def choice(self, value: Any, where: str, allowed: tuple[str, ...]) -> str:
        if value not in allowed:
            self.fail(where, f"must be one of {list(allowed)}, got {_kind(value)}")
        return value


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return repr(value)


def parse_plan(data: Any, source: str = "<plan>") -> Plan:
    """Builds a :class:`Plan` from a decoded JSON document.

    Checks the required fields and their types, that ``contact_state`` indices exist, that every
    step has the same number of fingers, that exactly the transfers carry a motion, and (for a
    successful plan) that the first step is a ``start`` and the first and last steps have no
    fingers.

    Raises:
        PlanFormatError: naming the file and the first bad field.
    """
    r = _Reader(source)
    top = r.mapping(
        data,
        "",
        ("format", "scenario", "status", "failure", "params", "stats", "contact_states", "steps"),
    )
    if top["format"] != PLAN_FORMAT:
        r.fail("format", f"must be {PLAN_FORMAT!r}, got {_kind(top['format'])}")
    if not isinstance(top["scenario"], str):
        r.fail("scenario", f"must be a string, got {_kind(top['scenario'])}")
    status = r.choice(top["status"], "status", STATUSES)
    failure = top["failure"]
    if status == "success":
        if failure is not None:
            r.fail("failure", "must be null when status is success")
    else:
        f = r.mapping(failure, "failure", ("stage", "reason"))
        r.choice(f["stage"], "failure.stage", STAGES)
        if not isinstance(f["reason"], str):
            r.fail("failure.reason", f"must be a string, got {_kind(f['reason'])}")
    for key in ("params", "stats"):
        if not isinstance(top[key], dict):
            r.fail(key, f"must be an object, got {_kind(top[key])}")

    states: list[ContactState] = []
    if not isinstance(top["contact_states"], list):
        r.fail("contact_states", f"must be a list, got {_kind(top['contact_states'])}")
    for i, st in enumerate(top["contact_states"]):
        w = f"contact_states[{i}]"
        if not isinstance(st, list):
            r.fail(w, f"must be a list of principal contacts, got {_kind(st)}")
        pcs = []
        for j, pc in enumerate(st):
            m = r.mapping(pc, f"{w}[{j}]", ("obstacle", "object", "fixed"))
            try:
                pcs.append(
                    PrincipalContact(
                        str(m["obstacle"]), Feature.parse(m["object"]), Feature.parse(m["fixed"])
                    )
                )
            except ValueError as exc:
                r.fail(f"{w}[{j}]", str(exc))
        states.append(frozenset(pcs))

    if not isinstance(top["steps"], list):
        r.fail("steps", f"must be a list, got {_kind(top['steps'])}")
    steps = []
    n_fingers = None
    for i, st in enumerate(top["steps"]):
        w = f"steps[{i}]"
        m = r.mapping(st, w, ("kind", "pose", "contact_state", "fingers", "environment", "motion"))
        kind = r.choice(m["kind"], f"{w}.kind", STEP_KINDS)
        pose = r.vector(m["pose"], f"{w}.pose", 3)
        cs = m["contact_state"]
        if isinstance(cs, bool) or not isinstance(cs, int) or not 0 <= cs < len(states):
            r.fail(
                f"{w}.contact_state",
                f"must index contact_states (0..{len(states) - 1}), got {_kind(cs)}",
            )
        if not isinstance(m["fingers"], list):
            r.fail(f"{w}.fingers", f"must be a list, got {_kind(m['fingers'])}")
        if n_fingers is None:
            n_fingers = len(m["fingers"])
        elif len(m["fingers"]) != n_fingers:
            r.fail(
                f"{w}.fingers", f"has {len(m['fingers'])} entries, earlier steps have {n_fingers}"
            )
        fingers: list[FingerContact | None] = []
        for j, fc in enumerate(m["fingers"]):
            wj = f"{w}.fingers[{j}]"
            if fc is None:
                fingers.append(None)
                continue
            fm = r.mapping(fc, wj, ("edge", "s", "point", "force"))
            try:
                feat = Feature.parse(fm["edge"])
            except ValueError as exc:
                r.fail(f"{wj}.edge", str(exc))
            if not feat.is_edge:
                r.fail(f"{wj}.edge", f"must name an edge e<i>, got {fm['edge']!r}")
            fingers.append(
                FingerContact(
                    edge=feat.index,
                    s=r.number(fm["s"], f"{wj}.s"),
                    p_W=r.vector(fm["point"], f"{wj}.point", 2),
                    f_W=r.vector(fm["force"], f"{wj}.force", 2),
                )
            )
        if not isinstance(m["environment"], list):
            r.fail(f"{w}.environment", f"must be a list, got {_kind(m['environment'])}")
        env = []
        for j, ec in enumerate(m["environment"]):
            wj = f"{w}.environment[{j}]"
            em = r.mapping(ec, wj, ("obstacle", "point", "force", "mode"))
            if not isinstance(em["obstacle"], str):
                r.fail(f"{wj}.obstacle", f"must be a string, got {_kind(em['obstacle'])}")
            env.append(
                EnvironmentContact(
                    em["obstacle"],
                    r.vector(em["point"], f"{wj}.point", 2),
                    r.vector(em["force"], f"{wj}.force", 2),
                    r.choice(em["mode"], f"{wj}.mode", CONTACT_MODES),
                )
            )
        motion = None
        if kind == "transfer":
            mm = r.mapping(m["motion"], f"{w}.motion", ("type", "direction", "pivot", "k"))
            mtype = r.choice(mm["type"], f"{w}.motion.type", MOTION_TYPES)
            pivot = None
            if mtype == "rotation":
                pivot = r.vector(mm["pivot"], f"{w}.motion.pivot", 2)
            elif mm["pivot"] is not None:
                r.fail(f"{w}.motion.pivot", f"must be null for a {mtype}")
            k = None
            if mtype != "prehensile":
                k = r.number(mm["k"], f"{w}.motion.k")
                if not k > 0:
                    r.fail(f"{w}.motion.k", f"must be positive, got {k!r}")
            elif mm["k"] is not None:
                r.fail(f"{w}.motion.k", "must be null for a prehensile move")
            motion = PlanMotion(
                mtype, r.vector(mm["direction"], f"{w}.motion.direction", 3), pivot, k
            )
        elif m["motion"] is not None:
            r.fail(f"{w}.motion", f"must be null for a {kind} step")
        steps.append(PlanStep(kind, pose, cs, tuple(fingers), tuple(env), motion))

    if status == "success":
        if not steps:
            r.fail("steps", "a successful plan needs at least one step")
        if steps[0].kind != "start":
            r.fail("steps[0].kind", f"the first step must be 'start', got {steps[0].kind!r}")
        for i in (0, len(steps) - 1):
            if any(f is not None for f in steps[i].fingers):
                r.fail(
                    f"steps[{i}].fingers",
                    "the first and last steps must have no fingers on the object",
                )
        for i, st in enumerate(steps[1:], start=1):
            if st.kind == "start":
                r.fail(f"steps[{i}].kind", "only the first step may be 'start'")

    return Plan(
        scenario=top["scenario"],
        status=status,
        failure=failure,
        params=dict(top["params"]),
        stats=dict(top["stats"]),
        contact_states=tuple(states),
        steps=tuple(steps),
        source=source,
    )


def read_plan(path: str | Path) -> Plan:
    """Reads and parses a plan file.

    Raises:
        PlanFormatError: unreadable file, invalid JSON (with line and column) or a bad field.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFormatError(f"{path}: cannot read the file: {exc}") from None
    return loads_plan(text, str(path))


def loads_plan(text: str, source: str = "<plan>") -> Plan:
    """Parses a plan from JSON text."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFormatError(
            f"{source}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    return parse_plan(data, source)
