"""The planners (paper II, IV): the three stages and the two planners composed of them.

- :mod:`~hierplan.planners.object_contact` (IV-A), :mod:`~hierplan.planners.object_pose`
  (IV-B) and :mod:`~hierplan.planners.robot_contact` (IV-C): one package per stage, each taking
  plain inputs and giving a result with a status, a reason, timings and counts.
- :mod:`~hierplan.planners.hierarchical`: the three stages in turn with backtracking;
  :mod:`~hierplan.planners.combined`: the paper's baseline, poses and robot contacts searched
  jointly; both keep their run's books with :mod:`~hierplan.planners.run` and give a
  :class:`~hierplan.planners.result.PlanResult`.
- :func:`plan` (:mod:`~hierplan.planners.entry`) picks one of the two.
"""

from hierplan.planners.entry import plan
from hierplan.planners.result import (
    PLANNERS,
    Attempt,
    Backtracking,
    PlanResult,
    PlanStatus,
    ProgressCallback,
    ProgressEvent,
)

__all__ = [
    "PLANNERS",
    "Attempt",
    "Backtracking",
    "PlanResult",
    "PlanStatus",
    "ProgressCallback",
    "ProgressEvent",
    "plan",
]
