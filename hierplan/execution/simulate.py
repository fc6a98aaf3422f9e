"""Running a plan in the plant and judging the outcome.

:func:`simulate` builds the plant (:mod:`hierplan.execution.plant`) and the controller
(:mod:`hierplan.execution.controller`), runs until the controller has executed every step and a
short settling time has passed (or a time limit), and returns an :class:`ExecutionResult`.

Success means the object ends within ``position_tolerance`` (default 1 cm) and
``angle_tolerance`` (default 5 degrees) of the goal. When the plant's discrete contact solver
fails to converge the run stops there and is unsuccessful, with the solver's message as reason
(an outcome, not an exception). The result also reports whether the object
passed through the planned contact-state sequence: the states detected on the simulated poses
(:func:`hierplan.contact_detection.detect_contact_state` with ``state_tolerance``, default
3 mm, larger than the planner's because simulated contacts are compliant and the object rocks
slightly)
merged into a sequence of distinct states, must contain the planned sequence in order (other
states may come between, as when a corner lifts on its way from one face to another).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from hierplan.collision import CollisionWorld
from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import ContactState, state_to_list, state_to_str
from hierplan.execution.controller import ControllerParams, PlanController
from hierplan.execution.plan_reader import Plan
from hierplan.execution.plant import PlanarPlant, PlantParams, add_planar_system
from hierplan.geometry import inverse_transform_points, point_segment_distance, wrap_angle
from hierplan.scenario import Scenario

DEFAULT_POSITION_TOLERANCE = 0.01
DEFAULT_ANGLE_TOLERANCE = math.radians(5.0)


@dataclass(frozen=True)
class SimulationParams:
    """How to run and judge a simulation.

    Attributes:
        position_tolerance: success radius around the goal position (m).
        angle_tolerance: success band around the goal angle (rad).
        state_tolerance: distance (m) within which features count as touching when the contact
            states of the simulated poses are detected.
        log_period: sampling period of the recorded trajectory (s).
        force_window: finger forces are judged averaged over this window (s), so the impulse of
            a finger touching down does not count as a sustained force; the raw peak is
            reported as well.
        final_settle: simulated time after the last step before the final pose is taken (s).
        time_limit: largest simulated time (s); ``None``: three times the controller's nominal
            schedule plus 10 s.
        realtime_rate: ``0`` runs as fast as possible; ``1`` paces to wall-clock (live viewing).
    """

    position_tolerance: float = DEFAULT_POSITION_TOLERANCE
    angle_tolerance: float = DEFAULT_ANGLE_TOLERANCE
    state_tolerance: float = 3e-3
    log_period: float = 0.01
    force_window: float = 0.05
    final_settle: float = 0.5
    time_limit: float | None = None
    realtime_rate: float = 0.0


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
            },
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
            "  finger forces     peak "
            + ", ".join(f"{f:.2f}" for f in self.peak_finger_forces)
            + f" N over {1000 * self.force_window:.0f} ms, "
            + ", ".join(f"{f:.2f}" for f in self.peak_impulsive_forces)
            + f" N at one step (max_force {self.max_force:g} N)",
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


def finger_penetration(
    scenario: Scenario, X_WO: np.ndarray, p_WF: np.ndarray, radius: float
) -> float:
    """Deepest penetration of the finger spheres into the object polygon (m, >= 0)."""
    poly = scenario.object.polygon
    worst = 0.0
    for X, P in zip(X_WO, p_WF, strict=True):
        p_O = inverse_transform_points(X, P)
        for q in p_O:
            inside = np.sum((q - poly.vertices) * poly.normals, axis=1)
            if np.all(inside <= 0):
                depth = radius - float(np.max(inside))
            else:
                depth = radius - _outside_distance(q, poly.vertices)
            worst = max(worst, depth)
    return max(worst, 0.0)


def _outside_distance(q: np.ndarray, V: np.ndarray) -> float:
    W = np.roll(V, -1, axis=0)
    return min(point_segment_distance(q, a, b) for a, b in zip(V, W, strict=True))


@dataclass
class SimulationSetup:
    """Handles of a built simulation (for tests and live viewing).

    Attributes:
        handles: the plant handles (``handles.diagram`` is the whole diagram).
        controller: the plan controller.
        simulator: a ``Simulator`` with the initial state set.
        state_log: logger of the plant state.
        force_log: logger of the fingers' generalized contact forces.
        progress_log: logger of the controller's progress output.
    """

    handles: PlanarPlant
    controller: PlanController
    simulator: Simulator
    state_log: VectorLogSink
    force_log: VectorLogSink
    progress_log: VectorLogSink


def build_simulation(
    scenario: Scenario,
    plan: Plan,
    plant_params: PlantParams | None = None,
    controller_params: ControllerParams | None = None,
    log_period: float = 0.01,
    add_systems: Callable[[DiagramBuilder, PlanarPlant, PlanController], None] | None = None,
    world: Scenario | None = None,
    X_WO_start: np.ndarray | None = None,
) -> SimulationSetup:
    """Builds plant, controller and loggers, and sets the start state.

    Args:
        scenario: the scenario: the controller's model of the world.
        plan: a parsed successful plan.
        plant_params: plant settings.
        controller_params: controller settings.
        log_period: sampling period of the state and progress logs (s).
        add_systems: called with the builder before it is built (e.g. to add a visualizer).
        world: the scenario the plant is built from, when the real world differs from the
            controller's model (perturbed frictions or mass; same geometry); default
            ``scenario``.
        X_WO_start: the object's pose at the start of the run; default the plan's first pose.

    Raises:
        PlanFileError: when the plan does not fit the scenario.
        ValueError: when ``world`` has other geometry than ``scenario``.
    """
    if world is not None:
        check_same_geometry(scenario, world)
    builder = DiagramBuilder()
    h = add_planar_system(builder, world if world is not None else scenario, plant_params)
    ctrl = builder.AddSystem(PlanController(scenario, plan, h, controller_params))
    ctrl.set_name("plan_controller")
    builder.Connect(h.plant.get_state_output_port(), ctrl.get_input_port(0))
    builder.Connect(
        ctrl.GetOutputPort("finger_desired_state"),
        h.plant.get_desired_state_input_port(h.finger_instance),
    )
    state_log = builder.AddSystem(VectorLogSink(h.plant.num_multibody_states(), log_period))
    builder.Connect(h.plant.get_state_output_port(), state_log.get_input_port())
    nf = h.plant.num_velocities(h.finger_instance)
    force_log = builder.AddSystem(VectorLogSink(nf, h.params.time_step))
    builder.Connect(
        h.plant.get_generalized_contact_forces_output_port(h.finger_instance),
        force_log.get_input_port(),
    )
    progress_log = builder.AddSystem(VectorLogSink(5, log_period))
    builder.Connect(ctrl.GetOutputPort("progress"), progress_log.get_input_port())
    if add_systems is not None:
        add_systems(builder, h, ctrl)
    h.diagram = builder.Build()
    sim = Simulator(h.diagram)
    ctx = sim.get_mutable_context()
    pc = h.plant.GetMyMutableContextFromRoot(ctx)
    h.set_object_pose(pc, plan.steps[0].X_WO if X_WO_start is None else np.asarray(X_WO_start))
    h.set_finger_positions(pc, ctrl.initial_fingers)
    return SimulationSetup(h, ctrl, sim, state_log, force_log, progress_log)


def check_same_geometry(scenario: Scenario, world: Scenario) -> None:
    """Raises ``ValueError`` unless ``world`` has the object polygon and obstacles of
    ``scenario`` (frictions, mass and inertia may differ)."""
    a, b = scenario.object.polygon.vertices, world.object.polygon.vertices
    same = a.shape == b.shape and np.allclose(a, b, atol=1e-12)
    same = same and len(scenario.obstacles) == len(world.obstacles)
    same = same and all(
        o.name == w.name
        and o.polygon.vertices.shape == w.polygon.vertices.shape
        and np.allclose(o.polygon.vertices, w.polygon.vertices, atol=1e-12)
        for o, w in zip(scenario.obstacles, world.obstacles, strict=False)
    )
    if not same:
        raise ValueError(
            "the world of a simulation must have the scenario's object and obstacle geometry"
        )


def nominal_duration(controller: PlanController) -> float:
    """A rough nominal schedule: transfer durations plus a few seconds per transit."""
    total = 0.0
    for st in controller.steps:
        if st.kind == "transfer":
            total += st.duration
        elif st.kind == "transit":
            total += 2.0
    return total


def simulate(
    scenario: Scenario,
    plan: Plan,
    plant_params: PlantParams | None = None,
    controller_params: ControllerParams | None = None,
    params: SimulationParams | None = None,
    add_systems: Callable[[DiagramBuilder, PlanarPlant, PlanController], None] | None = None,
    world: Scenario | None = None,
    X_WO_start: np.ndarray | None = None,
) -> ExecutionResult:
    """Executes ``plan`` in the plant of ``scenario`` (see module doc for the criteria).

    ``world`` and ``X_WO_start`` run the plan in a world that differs from the controller's
    model (see :func:`build_simulation`), as robustness studies do.

    Raises:
        PlanFileError: when the plan is unsuccessful or does not fit the scenario.
    """
    params = params or SimulationParams()
    setup = build_simulation(
        scenario,
        plan,
        plant_params,
        controller_params,
        params.log_period,
        add_systems,
        world=world,
        X_WO_start=X_WO_start,
    )
    sim, ctrl = setup.simulator, setup.controller
    sim.set_target_realtime_rate(params.realtime_rate)
    ctx = sim.get_mutable_context()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    limit = (
        params.time_limit if params.time_limit is not None else 3.0 * nominal_duration(ctrl) + 10.0
    )
    chunk = 0.25
    wall0 = time.perf_counter()
    sim.Initialize()
    t_done = None
    failure = ""
    while ctx.get_time() < limit - 1e-9:
        try:
            sim.AdvanceTo(min(limit, ctx.get_time() + chunk))
        except RuntimeError as exc:  # the discrete contact solver did not converge
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            failure = f"the simulation stopped at t = {ctx.get_time():.2f} s: {first}"
            break
        if t_done is None and ctrl.executor_state(cctx).done:
            t_done = ctx.get_time()
        if t_done is not None and ctx.get_time() >= t_done + params.final_settle - 1e-9:
            break
    wall = time.perf_counter() - wall0
    ex = ctrl.executor_state(cctx)
    return _judge(scenario, plan, setup, params, ctx.get_time(), wall, ex, failure)


def _judge(scenario, plan, setup, params, t_end, wall, ex, failure="") -> ExecutionResult:  # noqa: ANN001
    h, ctrl = setup.handles, setup.controller
    ctx = setup.simulator.get_context()
    slog = setup.state_log.FindLog(ctx)
    flog = setup.force_log.FindLog(ctx)
    plog = setup.progress_log.FindLog(ctx)
    t = slog.sample_times().copy()
    x = slog.data().T
    q0 = h.object_joint.position_start()
    X = x[:, q0 : q0 + 3].copy()
    P = np.stack(
        [x[:, [jx.position_start(), jz.position_start()]] for jx, jz in h.finger_joints], axis=1
    )
    n = len(h.finger_joints)
    fdata = flog.data().T  # generalized contact forces on the finger joints
    F = np.zeros((len(fdata), n, 2))
    v_index = [(jx.velocity_start(), jz.velocity_start()) for jx, jz in h.finger_joints]
    v_first = h.plant.num_velocities(h.object_instance)
    for i, (a, b) in enumerate(v_index):
        F[:, i, 0] = -fdata[:, a - v_first]
        F[:, i, 1] = -fdata[:, b - v_first]
    step = (
        plog.data()[0].copy()
        if plog.data().shape[1] == len(t)
        else np.interp(t, plog.sample_times(), plog.data()[0])
    )
    traj = Trajectory(t, X, P, step, F, flog.sample_times().copy())

    X_final = X[-1] if len(X) else np.asarray(plan.steps[0].X_WO)
    X_goal_sc = scenario.X_WO_goal
    pos_err = float(np.hypot(*(X_final[:2] - X_goal_sc[:2])))
    ang_err = abs(float(wrap_angle(X_final[2] - X_goal_sc[2])))
    world = CollisionWorld.from_scenario(scenario)
    max_pen = max((world.penetration_depth(Xk) for Xk in X), default=0.0)
    finger_pen = finger_penetration(scenario, X, P, h.params.finger_radius)
    states = [detect_contact_state(scenario, Xk, params.state_tolerance) for Xk in X]
    observed = merge_states(t, states)
    planned = plan.state_sequence()
    followed, missing = follows_sequence(planned, [s for s, _, _ in observed])
    raw = np.hypot(F[..., 0], F[..., 1]) if len(F) else np.zeros((1, n))
    width = max(1, int(round(params.force_window / h.params.time_step)))
    kernel = np.ones(width) / width
    smooth = [
        np.convolve(raw[:, i], kernel, mode="valid") if len(raw) >= width else raw[:, i]
        for i in range(n)
    ]
    peaks = [float(np.max(v)) for v in smooth]
    impulsive = [float(np.max(raw[:, i])) for i in range(n)]
    success = (
        not failure and pos_err <= params.position_tolerance and ang_err <= params.angle_tolerance
    )
    reasons = [failure] if failure else []
    if not (pos_err <= params.position_tolerance and ang_err <= params.angle_tolerance):
        reasons.append(
            f"final pose is {pos_err * 1000:.1f} mm and {math.degrees(ang_err):.2f} deg "
            "from the goal"
        )
    if not ex.done:
        reasons.append(
            f"the controller finished {len(ex.step_times)} of {len(ctrl.steps) - 1} steps "
            f"by t = {t_end:.2f} s"
        )
    return ExecutionResult(
        scenario=scenario.name,
        success=success,
        reason="; ".join(reasons),
        X_final=np.asarray(X_final, float),
        X_goal=X_goal_sc,
        position_error=pos_err,
        angle_error=ang_err,
        position_tolerance=params.position_tolerance,
        angle_tolerance=params.angle_tolerance,
        planned_states=planned,
        observed_states=observed,
        states_followed=followed,
        missing_state=missing,
        max_penetration=float(max_pen),
        max_finger_penetration=float(finger_pen),
        peak_finger_forces=peaks,
        peak_impulsive_forces=impulsive,
        max_force=scenario.robot.max_force,
        force_window=params.force_window,
        steps_completed=len(ex.step_times),
        num_steps=len(ctrl.steps) - 1,
        timeouts=list(ex.timeouts),
        step_times=list(ex.step_times),
        sim_time=float(t_end),
        wall_time=float(wall),
        trajectory=traj,
    )
