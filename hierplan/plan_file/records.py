"""The records of a plan file: steps, contacts, forces, motions, statistics, failures, params.

Each record is a frozen dataclass with ``to_dict`` giving its part of ``plan.json`` (format
``hierplan.plan/1``); the whole file, :class:`~hierplan.plan_file.document.Plan`, is in
:mod:`hierplan.plan_file.document`. A plan's steps are the robot-contact graph's path (paper
§IV-C): ``start``, then ``transit`` steps (fingers change, the pose stays) and ``transfer`` steps
(the pose changes, the fingers stay on the object). ``docs/usage.md`` shows a whole file; the
fields are:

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

Also here: the format's name and its enumerations (statuses, stages, step kinds, motion types,
environment modes), :class:`PlanFileError` and :func:`with_extra`, which writes a record's unknown
keys (its ``extra`` mapping) back after its own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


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
        return with_extra(d, self.extra)


def with_extra(d: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``d`` followed by the extra fields that do not repeat one of its keys."""
    return {**d, **{k: v for k, v in extra.items() if k not in d}}
