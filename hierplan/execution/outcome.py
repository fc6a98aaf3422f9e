"""The outcome of a simulated execution: :class:`ExecutionResult` and :class:`Trajectory`.

The result of :func:`hierplan.execution.simulate.simulate`: the final pose and its error, the
planned and observed contact-state sequences (:func:`follows_sequence` of
:func:`merge_states`), penetrations, finger forces (contact forces averaged over a window, raw
peaks, drive forces and time at the limit), steps, timings and why a run failed or was stopped;
:meth:`ExecutionResult.to_dict` is ``execution.json``, :meth:`ExecutionResult.summary` the
terminal lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hierplan.contacts import ContactState, state_to_list, state_to_str


@dataclass(frozen=True)
class ReplanRecord:
    """One replanning during an execution.

    Attributes:
        cause: what departed from the plan (a missed contact, a pose off the plan, the goal
            not reached when the plan ended, the object off the plan for too long).
        time: simulated time at which the departure was seen (s).
        observed_pose: the object's pose, at rest after the fingers let go, planned from.
        planning_time: wall-clock seconds of the new planning run.
        ok: whether a new plan was found.
        reason: why not (stage and reason), empty when ``ok``.
        steps: steps of the new plan (0 when none).
    """

    cause: str
    time: float
    observed_pose: tuple[float, float, float]
    planning_time: float
    ok: bool
    reason: str
    steps: int

    def to_dict(self) -> dict:
        return {
            "cause": self.cause,
            "time_s": self.time,
            "observed_pose": list(self.observed_pose),
            "planning_time_s": self.planning_time,
            "ok": self.ok,
            "reason": self.reason,
            "steps": self.steps,
        }


@dataclass
class Trajectory:
    """Sampled simulation signals.

    Attributes:
        t: ``(k,)`` sample times.
        X_WO: ``(k, 3)`` object poses.
        p_WF: ``(k, n, 2)`` finger centres.
        step: ``(k,)`` index of the step being executed.
        f_F: ``(m, n, 2)`` contact force of each finger on the object at every plant step.
        t_force: ``(m,)`` times of ``f_F``.
    """

    t: np.ndarray
    X_WO: np.ndarray
    p_WF: np.ndarray
    step: np.ndarray
    f_F: np.ndarray
    t_force: np.ndarray


@dataclass
class ExecutionResult:
    """The outcome of simulating a plan; truthy when the object reached the goal.

    Attributes:
        scenario: scenario name.
        success: final pose within tolerance of the goal.
        reason: one line saying why it failed (empty on success).
        X_final: final object pose.
        X_goal: the goal pose.
        position_error: ``|p_final - p_goal|`` (m).
        angle_error: ``|wrap(theta_final - theta_goal)|`` (rad).
        position_tolerance: success radius (m).
        angle_tolerance: success angle (rad).
        planned_states: planned contact-state sequence.
        observed_states: ``(state, first time, last time)`` of the detected sequence.
        states_followed: whether the planned sequence occurs, in order, in the detected one.
        missing_state: the first planned state not found in order (``None`` when followed).
        max_penetration: deepest object-obstacle penetration over the trajectory (m).
        max_finger_penetration: deepest finger-object penetration (m).
        peak_finger_forces: largest contact force magnitude of each finger, averaged over
            ``force_window`` (N).
        peak_impulsive_forces: largest raw contact force of each finger at one plant step (N).
        max_force: the robot's force limit (N).
        force_window: averaging window of ``peak_finger_forces`` (s).
        peak_drive_forces: largest magnitude of each finger's drive force (the plant's net
            actuation of its two joints) averaged over ``force_window`` (N): an impact on a
            finger makes the plant's implicit PD answer for a step or two beyond the servo's
            shaping (each joint within ``max_force``).
        time_at_limit: how long each finger's drive was saturated at ``max_force`` (s).
        lost: why the run ended early with the object lost (empty otherwise).
        replans: the replannings, in order (empty without replanning); the contact states,
            steps and timeouts above are those of the last plan executed.
        steps_completed: steps the controller finished (of ``num_steps``).
        num_steps: steps in the plan.
        timeouts: indices of transfers that ended by timeout.
        step_times: ``(step, start, end)`` times.
        sim_time: simulated seconds.
        wall_time: wall-clock seconds of the simulation loop.
        trajectory: the sampled signals.
    """

    scenario: str
    success: bool
    reason: str
    X_final: np.ndarray
    X_goal: np.ndarray
    position_error: float
    angle_error: float
    position_tolerance: float
    angle_tolerance: float
    planned_states: list[ContactState]
    observed_states: list[tuple[ContactState, float, float]]
    states_followed: bool
    missing_state: ContactState | None
    max_penetration: float
    max_finger_penetration: float
    peak_finger_forces: list[float]
    peak_impulsive_forces: list[float]
    max_force: float
    force_window: float
    peak_drive_forces: list[float]
    time_at_limit: list[float]
    lost: str
    replans: list[ReplanRecord]
    steps_completed: int
    num_steps: int
    timeouts: list[int]
    step_times: list[tuple[int, float, float]]
    sim_time: float
    wall_time: float
    trajectory: Trajectory = field(repr=False)

    def __bool__(self) -> bool:
        return self.success

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def within_force_limit(self) -> bool:
        """Every finger's drive (what its actuators exert, as a vector) stayed within
        ``max_force``. Contact forces are reported beside it: an object that falls onto a
        finger can press on it harder than the finger pushes, as on a real robot."""
        return all(f <= self.max_force * (1 + 1e-6) for f in self.peak_drive_forces)

    @property
    def contacts_within_force_limit(self) -> bool:
        """Every finger's contact force averaged over ``force_window`` stayed within
        ``max_force``."""
        return all(f <= self.max_force * (1 + 1e-6) for f in self.peak_finger_forces)

    def to_dict(self, trajectory_period: float = 0.05) -> dict:
        """A JSON-ready summary (``execution.json``), with the trajectory resampled."""
        tr = self.trajectory
        keep = _resample_indices(tr.t, trajectory_period)
        return {
            "format": "hierplan.execution/1",
            "scenario": self.scenario,
            "success": self.success,
            "reason": self.reason,
            "final_pose": _floats(self.X_final),
            "goal_pose": _floats(self.X_goal),
            "position_error_m": self.position_error,
            "angle_error_rad": self.angle_error,
            "tolerance": {"position_m": self.position_tolerance, "angle_rad": self.angle_tolerance},
            "contact_states": {
                "followed": self.states_followed,
                "planned": [state_to_list(s) for s in self.planned_states],
                "observed": [
                    {"state": state_to_list(s), "from_s": a, "to_s": b}
                    for s, a, b in self.observed_states
                ],
                "missing": None
                if self.missing_state is None
                else state_to_list(self.missing_state),
            },
            "max_penetration_m": self.max_penetration,
            "max_finger_penetration_m": self.max_finger_penetration,
            "finger_forces": {
                "peak_n": self.peak_finger_forces,
                "peak_impulsive_n": self.peak_impulsive_forces,
                "max_force_n": self.max_force,
                "window_s": self.force_window,
                "within_limit": self.within_force_limit,
                "contacts_within_limit": self.contacts_within_force_limit,
                "peak_drive_n": self.peak_drive_forces,
                "time_at_limit_s": self.time_at_limit,
            },
            "lost": self.lost,
            "replans": [r.to_dict() for r in self.replans],
            "steps": {
                "completed": self.steps_completed,
                "total": self.num_steps,
                "timeouts": self.timeouts,
                "times": [{"step": i, "start_s": a, "end_s": b} for i, a, b in self.step_times],
            },
            "timing": {
                "sim_time_s": self.sim_time,
                "wall_time_s": self.wall_time,
                "realtime_factor": self.realtime_factor,
            },
            "trajectory": {
                "t": _floats(tr.t[keep]),
                "pose": [_floats(x) for x in tr.X_WO[keep]],
                "fingers": [[_floats(p) for p in ps] for ps in tr.p_WF[keep]],
                "step": [int(s) for s in tr.step[keep]],
            },
        }

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = [
            f"{'SUCCESS' if self.success else 'FAILURE'}: {self.scenario}"
            + ("" if self.success else f" ({self.reason})"),
            f"  final pose error  {self.position_error * 1000:.1f} mm, "
            f"{math.degrees(self.angle_error):.2f} deg (tolerance "
            f"{self.position_tolerance * 1000:.0f} mm, "
            f"{math.degrees(self.angle_tolerance):.0f} deg)",
            f"  contact states    {'followed' if self.states_followed else 'NOT followed'} "
            f"({len(self.planned_states)} planned, {len(self.observed_states)} observed)"
            + (
                ""
                if self.missing_state is None
                else f"; missing {state_to_str(self.missing_state)}"
            ),
            f"  steps             {self.steps_completed}/{self.num_steps}, "
            f"{len(self.timeouts)} transfer timeout(s)",
            f"  penetration       object {self.max_penetration * 1000:.2f} mm, "
            f"fingers {self.max_finger_penetration * 1000:.2f} mm",
            "  contact forces    peak "
            + ", ".join(f"{f:.2f}" for f in self.peak_finger_forces)
            + f" N over {1000 * self.force_window:.0f} ms, "
            + ", ".join(f"{f:.2f}" for f in self.peak_impulsive_forces)
            + f" N at one step (max_force {self.max_force:g} N)",
            "  finger drives     peak "
            + ", ".join(f"{f:.2f}" for f in self.peak_drive_forces)
            + f" N ({'within' if self.within_force_limit else 'ABOVE'} max_force), at the limit "
            + ", ".join(f"{t:.2f}" for t in self.time_at_limit)
            + " s",
            *(
                f"  replan {i + 1}          t = {r.time:.2f} s: {r.cause}; "
                + (
                    f"new plan of {r.steps} steps in {r.planning_time:.2f} s"
                    if r.ok
                    else f"no plan ({r.reason})"
                )
                for i, r in enumerate(self.replans)
            ),
            f"  time              {self.sim_time:.2f} s simulated in {self.wall_time:.2f} s "
            f"({self.realtime_factor:.1f}x real time)",
        ]
        return "\n".join(lines)


def _floats(a: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(a).ravel()]


def _resample_indices(t: np.ndarray, period: float) -> np.ndarray:
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    keep = [0]
    for k in range(1, len(t)):
        if t[k] - t[keep[-1]] >= period - 1e-9:
            keep.append(k)
    if keep[-1] != len(t) - 1:
        keep.append(len(t) - 1)
    return np.array(keep, dtype=int)


def follows_sequence(
    planned: list[ContactState], observed: list[ContactState]
) -> tuple[bool, ContactState | None]:
    """Whether ``planned`` occurs in order (not necessarily contiguously) in ``observed``.

    Returns:
        ``(followed, first planned state not matched)``.

    >>> a, b, c = frozenset({1}), frozenset({2}), frozenset()
    >>> follows_sequence([a, b], [a, c, b])
    (True, None)
    >>> follows_sequence([a, b], [b, a])
    (False, frozenset({2}))
    """
    k = 0
    for s in observed:
        if k < len(planned) and s == planned[k]:
            k += 1
    return (k == len(planned), None if k == len(planned) else planned[k])


def merge_states(
    t: np.ndarray, states: list[ContactState]
) -> list[tuple[ContactState, float, float]]:
    """Runs of equal consecutive states as ``(state, first time, last time)``."""
    out: list[tuple[ContactState, float, float]] = []
    for ti, s in zip(t, states, strict=True):
        if out and out[-1][0] == s:
            out[-1] = (s, out[-1][1], float(ti))
        else:
            out.append((s, float(ti), float(ti)))
    return out
