"""What a planning run gives: statuses, attempts, stage tallies and :class:`PlanResult`.

Shared by both planners (:mod:`hierplan.planners.hierarchical` and the combined baseline
:mod:`hierplan.planners.combined`). A result is truthy when a plan exists and carries the stage
that failed and the reason otherwise (OMPL's ``PlannerStatus``, cvxpy's statuses): planning
outcomes are never exceptions.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from hierplan.plan_file import (
    Failure,
    Plan,
    PlanContact,
    PlanParams,
    PlanStats,
    StageStats,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.object_contact import ObjectContactResult
    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.planners.robot_contact import RobotContactResult
    from hierplan.scenario import Scenario

PLANNERS = ("hierarchical", "combined")
STAGES = ("object_contact", "object_pose", "robot_contact")
MAX_RECORDED_ATTEMPTS = 200
"""Attempts kept in a result (and its plan file); the count of all of them is always kept."""


class PlanStatus(enum.Enum):
    """Outcome of a planning run."""

    SUCCESS = "success"
    NO_PLAN = "no_plan"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class Backtracking:
    """Bounds of the backtracking search.

    Attributes:
        max_contact_paths: contact-state paths tried.
        max_pose_paths: pose paths tried per OPG (the first and the next ones).
        max_resamples: OPGs built again with derived seeds per contact path, after the first.
        prune_failed_prefixes: skip contact paths that begin with a prefix the OPG could not
            get through (see the module docstring).
    """

    max_contact_paths: int = 200
    max_pose_paths: int = 3
    max_resamples: int = 2
    prune_failed_prefixes: bool = True


@dataclass(frozen=True)
class ProgressEvent:
    """A stage starting or finishing, for progress displays.

    Attributes:
        stage: ``object_contact``, ``object_pose``, ``robot_contact`` or ``combined``.
        phase: ``start`` or ``done``.
        attempt: how many times this stage has started so far (1 for the first).
        message: what is being done (``start``) or what came out (``done``).
        elapsed_s: wall time since the run began.
        time_limit_s: the run's budget.
        ok: for ``done`` events, whether the stage succeeded.
    """

    stage: str
    phase: str
    attempt: int
    message: str
    elapsed_s: float
    time_limit_s: float
    ok: bool = True


ProgressCallback = Callable[[ProgressEvent], None]


@dataclass(frozen=True)
class Attempt:
    """One stage run during the search.

    Attributes:
        stage: the stage.
        contact_path: index of the contact path tried (0 = the OCG's own).
        sample: OPG sample index (0 = first, ``r`` = resample ``r``).
        pose_path: rank of the pose path (0 = the OPG's shortest).
        ok: whether the stage succeeded.
        reason: the stage's reason when it did not.
        time_s: the stage's wall time.
    """

    stage: str
    contact_path: int
    sample: int
    pose_path: int
    ok: bool
    reason: str
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "stage": self.stage,
            "contact_path": self.contact_path,
            "sample": self.sample,
            "pose_path": self.pose_path,
            "ok": self.ok,
            "reason": self.reason,
            "time_s": self.time_s,
        }


@dataclass
class StageTally:
    """Running totals of one stage over the attempts of a run."""

    nodes: int = 0
    path_nodes: int = 0
    time_s: float = 0.0
    programs_solved: int = 0
    attempts: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def stats(self) -> StageStats:
        return StageStats(
            self.nodes,
            self.path_nodes,
            self.time_s,
            self.programs_solved,
            {"attempts": self.attempts, **self.extra},
        )


@dataclass
class PlanResult:
    """Outcome of :func:`hierplan.planners.plan`; truthy iff a plan was found.

    Attributes:
        status: SUCCESS, NO_PLAN or TIMEOUT.
        scenario: the scenario planned (with the parameters used).
        params: the parameters, as the plan file records them.
        failure: the stage that failed last and its reason (``None`` on success).
        stats: per-stage counts and times, backtracks, total time.
        attempts: the stage runs, in order (the first :data:`MAX_RECORDED_ATTEMPTS`).
        attempts_total: how many stage runs there were.
        contact_path: the contact-state path of the plan (or the last one tried).
        object_contact: the object-contact result.
        object_pose: the object-pose result of the plan (or the last one).
        robot_contact: the robot-contact result of the plan (or the last one).
    """

    status: PlanStatus
    scenario: Scenario
    params: PlanParams
    failure: Failure | None
    stats: PlanStats
    attempts: list[Attempt] = field(default_factory=list)
    attempts_total: int = 0
    contact_path: list[ContactState] = field(default_factory=list)
    object_contact: ObjectContactResult | None = None
    object_pose: ObjectPoseResult | None = None
    robot_contact: RobotContactResult | None = None
    extra_stats: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.status is PlanStatus.SUCCESS

    @property
    def stage(self) -> str | None:
        """The stage that failed, or ``None``."""
        return None if self.failure is None else self.failure.stage

    @property
    def reason(self) -> str:
        return "" if self.failure is None else self.failure.reason

    @property
    def time_s(self) -> float:
        return self.stats.total_time_s

    @property
    def backtracks(self) -> int:
        return self.stats.backtracks

    def to_plan_file(self) -> Plan:
        """The plan file (:class:`~hierplan.plan_file.Plan`) of this result."""
        from hierplan.contacts import state_to_list

        extra = {
            "attempts": [a.to_dict() for a in self.attempts],
            "attempts_total": self.attempts_total,
        }
        if self and self.robot_contact is not None:
            frag = self.robot_contact.plan_fragment()
            d = {
                "format": "hierplan.plan/1",
                "scenario": self.scenario.name,
                "status": self.status.value,
                "failure": None,
                "params": self.params.to_dict(),
                "stats": self.stats.to_dict(),
                "contact_states": frag["contact_states"],
                "steps": frag["steps"],
            }
            from dataclasses import replace

            from hierplan.quality import plan_quality

            plan = Plan.from_dict({**extra, **d})
            quality = plan_quality(self.scenario, plan)
            record = None if quality is None else quality.to_dict()
            return replace(plan, extra={**plan.extra, "quality": record})
        states = tuple(
            tuple(PlanContact(**pc) for pc in state_to_list(s)) for s in self.contact_path
        )
        return Plan(
            scenario=self.scenario.name,
            status=self.status.value,  # type: ignore[arg-type]
            failure=self.failure,
            params=self.params,
            stats=self.stats,
            contact_states=states,
            steps=(),
            extra=extra,
        )
