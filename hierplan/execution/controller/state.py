"""The controller's bookkeeping between updates (paper §IV-D): :class:`ExecutorState`.

:class:`~hierplan.execution.controller.system.PlanController` keeps it in its context's abstract
state: the step being executed, the transit phase and its finger routes, the contacts held and
where the other fingers wait, the pose feedback's integral, and the record of step times and
timeouts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hierplan.execution.controller.steps import ObjectContact
from hierplan.execution.routes import TimedPath


@dataclass
class ExecutorState:
    """The controller's bookkeeping (kept in the context's abstract state).

    Attributes:
        step: index of the resolved step being executed.
        entered: whether the step's start-up (routes, hold pose) is done.
        t_step: time the step began.
        phase: transit phase (0 arrive, 1 leave).
        t_phase_end: end time of the current transit phase.
        X_hold: measured pose at the start of a transit.
        contacts: the contact each finger holds (or ``None``).
        parks: where each off-object finger waits.
        routes: per finger, the timed paths of the current phase (empty: hold).
        done: the plan has been executed.
        timeouts: indices of transfer steps that ended by timeout.
        step_times: ``(step index, start time, end time)`` of finished steps.
        integral: the pose feedback's integral ``[x, y, theta]`` over the current step
            (only ``theta`` for an object on its environment).
    """

    step: int
    entered: bool
    t_step: float
    phase: int
    t_phase_end: float
    X_hold: np.ndarray
    contacts: list[ObjectContact | None]
    parks: list[np.ndarray]
    routes: list[list[TimedPath]]
    done: bool = False
    timeouts: list[int] = field(default_factory=list)
    step_times: list[tuple[int, float, float]] = field(default_factory=list)
    integral: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __deepcopy__(self, memo: dict) -> ExecutorState:
        # Every element is immutable (frozen records, arrays that are replaced, never written),
        # so copying the containers is a deep copy; Drake clones this state on every update.
        return self.copy()

    def copy(self) -> ExecutorState:
        return ExecutorState(
            self.step,
            self.entered,
            self.t_step,
            self.phase,
            self.t_phase_end,
            self.X_hold,
            list(self.contacts),
            list(self.parks),
            [list(r) for r in self.routes],
            self.done,
            list(self.timeouts),
            list(self.step_times),
            self.integral,
        )
