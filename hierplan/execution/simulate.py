"""Running a plan in the plant and judging the outcome.

:func:`simulate` builds the plant (:mod:`hierplan.execution.plant`) and the controller
(:mod:`hierplan.execution.controller`), runs until the controller has executed every step and a
short settling time has passed (or a time limit), and returns an :class:`ExecutionResult`.

Success means the object ends within ``position_tolerance`` (default 1 cm) and
``angle_tolerance`` (default 5 degrees) of the goal. When the plant's discrete contact solver
fails to converge the run stops there and is unsuccessful, with the solver's message as reason
(an outcome, not an exception). A run also ends early, unsuccessful, when the object is lost
(:class:`~hierplan.execution.monitor.LostObjectWatch`: it left the scene's bounds, fell below
every obstacle, or stayed off the plan for longer than ``lost_time``), with the reason in
:attr:`ExecutionResult.lost`. The fingers' drive forces are logged; the result reports each
finger's peak drive force and how long it was saturated at ``max_force``. The result also
reports whether the object passed through the planned contact-state sequence: the states
detected on the simulated poses (:func:`hierplan.contact_detection.detect_contact_state` with
``state_tolerance``, default
3 mm, larger than the planner's because simulated contacts are compliant and the object rocks
slightly)
merged into a sequence of distinct states, must contain the planned sequence in order (other
states may come between, as when a corner lifts on its way from one face to another).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from hierplan.collision import CollisionWorld
from hierplan.contact_detection import detect_contact_state
from hierplan.execution.controller import ControllerParams, PlanController
from hierplan.execution.monitor import LostObjectWatch
from hierplan.execution.outcome import ExecutionResult, Trajectory, follows_sequence, merge_states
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
        lost_distance: the object is off the plan when farther than this from the planned
            motion of the step being executed (m) ...
        lost_angle: ... or turned by more than this from it (rad);
        lost_time: the run ends, lost, after this long off the plan (s); it also ends as soon
            as the object leaves the scene's bounds or falls below every obstacle
            (:class:`~hierplan.execution.monitor.LostObjectWatch`). ``None`` never ends a run
            early.
    """

    position_tolerance: float = DEFAULT_POSITION_TOLERANCE
    angle_tolerance: float = DEFAULT_ANGLE_TOLERANCE
    state_tolerance: float = 3e-3
    log_period: float = 0.01
    force_window: float = 0.05
    final_settle: float = 0.5
    time_limit: float | None = None
    realtime_rate: float = 0.0
    lost_distance: float = 0.05
    lost_angle: float = math.radians(45.0)
    lost_time: float | None = 1.0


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
        drive_log: logger of the fingers' drive forces (the plant's net actuation of the
            finger instance, PD forces included), at the plant's rate.
    """

    handles: PlanarPlant
    controller: PlanController
    simulator: Simulator
    state_log: VectorLogSink
    force_log: VectorLogSink
    progress_log: VectorLogSink
    drive_log: VectorLogSink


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
        h.desired_state_input_port(),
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
    drive_log = builder.AddSystem(VectorLogSink(nf, h.params.time_step))
    builder.Connect(
        h.plant.get_net_actuation_output_port(h.finger_instance), drive_log.get_input_port()
    )
    if add_systems is not None:
        add_systems(builder, h, ctrl)
    h.diagram = builder.Build()
    sim = Simulator(h.diagram)
    ctx = sim.get_mutable_context()
    pc = h.plant.GetMyMutableContextFromRoot(ctx)
    h.set_object_pose(pc, plan.steps[0].X_WO if X_WO_start is None else np.asarray(X_WO_start))
    h.set_finger_positions(pc, ctrl.initial_fingers)
    return SimulationSetup(h, ctrl, sim, state_log, force_log, progress_log, drive_log)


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
    watch = (
        None
        if params.lost_time is None
        else LostObjectWatch.for_scenario(
            scenario, params.lost_distance, params.lost_angle, params.lost_time
        )
    )
    h = setup.handles
    pctx = h.plant.GetMyContextFromRoot(ctx)
    wall0 = time.perf_counter()
    sim.Initialize()
    t_done = None
    failure = lost = ""
    while ctx.get_time() < limit - 1e-9:
        try:
            sim.AdvanceTo(min(limit, ctx.get_time() + chunk))
        except RuntimeError as exc:  # the discrete contact solver did not converge
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            failure = f"the simulation stopped at t = {ctx.get_time():.2f} s: {first}"
            break
        ex = ctrl.executor_state(cctx)
        if watch is not None:
            k = min(ex.step, len(plan.steps) - 1)
            lost = watch.lost(ctx.get_time(), h.object_pose(pctx), plan, k)
            if lost:
                failure = f"the run was stopped: {lost}"
                break
        if t_done is None and ex.done:
            t_done = ctx.get_time()
        if t_done is not None and ctx.get_time() >= t_done + params.final_settle - 1e-9:
            break
    wall = time.perf_counter() - wall0
    ex = ctrl.executor_state(cctx)
    return _judge(scenario, plan, setup, params, ctx.get_time(), wall, ex, failure, lost)


def _drive_forces(setup: SimulationSetup, max_force: float) -> tuple[list[float], list[float]]:
    """Peak drive force magnitude and time at the limit of each finger."""
    h = setup.handles
    data = setup.drive_log.FindLog(setup.simulator.get_context()).data().T
    out_peak, out_time = [], []
    for ix, iz in h.finger_state_indices():
        mag = np.hypot(data[:, ix], data[:, iz]) if len(data) else np.zeros(1)
        out_peak.append(float(np.max(mag)))
        out_time.append(float(np.count_nonzero(mag >= max_force * (1 - 1e-6)) * h.params.time_step))
    return out_peak, out_time


def _judge(scenario, plan, setup, params, t_end, wall, ex, failure="", lost="") -> ExecutionResult:  # noqa: ANN001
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
    drive_peaks, at_limit = _drive_forces(setup, scenario.robot.max_force)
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
        peak_drive_forces=drive_peaks,
        time_at_limit=at_limit,
        lost=lost,
        steps_completed=len(ex.step_times),
        num_steps=len(ctrl.steps) - 1,
        timeouts=list(ex.timeouts),
        step_times=list(ex.step_times),
        sim_time=float(t_end),
        wall_time=float(wall),
        trajectory=traj,
    )
