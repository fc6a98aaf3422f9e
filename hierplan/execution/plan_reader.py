"""Plans as the execution layer reads them: numpy-typed records of a ``hierplan.plan/1`` file.

Files are read by :mod:`hierplan.plan_file` (the format's reader, which checks every field); this
module converts the result into records with numpy arrays and contact states as
:data:`hierplan.contacts.ContactState`, and adds the checks execution relies on: the first step
is the ``start`` and the first and last steps have no fingers, only the first step is a
``start``, and ``k > 0`` on non-prehensile transfers.

Malformed files raise :class:`hierplan.plan_file.PlanFileError`, naming the file and the field.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hierplan import plan_file
from hierplan.contacts import ContactState, PrincipalContact
from hierplan.geometry import Feature
from hierplan.plan_file import PlanFileError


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
        direction: ``[dx, dy, dtheta]`` of eq. (3) (``None`` if a prehensile move omits it).
        pivot_W: world centre of rotation (rotations), else ``None``.
        k: wrench scale of eq. (3) (``None`` for prehensile moves).
    """

    type: str
    direction: np.ndarray | None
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


def _array(v: Any) -> np.ndarray:
    return np.array(v, dtype=float)


def plan_from_file(pf: plan_file.Plan, source: str = "<plan>") -> Plan:
    """Converts a :class:`hierplan.plan_file.Plan` and applies the execution checks (module doc).

    Raises:
        PlanFileError: listing every problem found.
    """
    problems: list[tuple[str, str]] = []
    states = tuple(
        frozenset(
            PrincipalContact(pc.obstacle, Feature.parse(pc.object), Feature.parse(pc.fixed))
            for pc in st
        )
        for st in pf.contact_states
    )
    steps = []
    for i, st in enumerate(pf.steps):
        fingers = tuple(
            None if f is None else FingerContact(f.edge, f.s, _array(f.p_W), _array(f.f_W))
            for f in st.fingers
        )
        env = tuple(
            EnvironmentContact(e.obstacle, _array(e.p_W), _array(e.f_W), e.mode)
            for e in st.environment
        )
        motion = None
        if st.motion is not None:
            m = st.motion
            if m.type != "prehensile" and m.k is not None and not m.k > 0:
                problems.append((f"steps[{i}].motion.k", f"must be positive, got {m.k!r}"))
            motion = PlanMotion(
                m.type,
                None if m.direction is None else _array(m.direction),
                None if m.pivot_W is None else _array(m.pivot_W),
                m.k,
            )
        if i > 0 and st.kind == "start":
            problems.append((f"steps[{i}].kind", "only the first step may be 'start'"))
        steps.append(PlanStep(st.kind, _array(st.X_WO), st.contact_state, fingers, env, motion))
    if pf.status == "success" and steps:
        if steps[0].kind != "start":
            problems.append(
                ("steps[0].kind", f"the first step must be 'start', got {steps[0].kind!r}")
            )
        for i in sorted({0, len(steps) - 1}):
            if any(f is not None for f in steps[i].fingers):
                problems.append(
                    (f"steps[{i}].fingers", "the first and last steps must have no fingers")
                )
    if problems:
        raise PlanFileError(source, problems)
    return Plan(
        scenario=pf.scenario,
        status=pf.status,
        failure=None if pf.failure is None else pf.failure.to_dict(),
        params=pf.params.to_dict(),
        stats=pf.stats.to_dict(),
        contact_states=states,
        steps=tuple(steps),
        source=source,
    )


def parse_plan(data: Any, source: str = "<plan>") -> Plan:
    """Reads a decoded JSON plan document (:meth:`hierplan.plan_file.Plan.from_dict`), converted.

    Raises:
        PlanFileError: naming the file and every bad field.
    """
    return plan_from_file(plan_file.Plan.from_dict(data, source), source)


def read_plan(path: str | Path) -> Plan:
    """Reads a plan file (:func:`hierplan.plan_file.read_plan`), converted.

    Raises:
        PlanFileError: unreadable file, invalid JSON (with line and column) or bad fields.
    """
    return plan_from_file(plan_file.read_plan(path), str(path))


def loads_plan(text: str, source: str = "<plan>") -> Plan:
    """Parses a plan from JSON text.

    Raises:
        PlanFileError: invalid JSON (with line and column) or bad fields.
    """
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            source, [(f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}")]
        ) from None
    return parse_plan(data, source)
