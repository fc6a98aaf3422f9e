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
from typing import Protocol

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from hierplan.collision import CollisionWorld
from hierplan.contact_detection import detect_contact_state
from hierplan.execution.controller import ControllerParams, PlanController
from hierplan.execution.logs import SegmentLog, add_loggers
from hierplan.execution.monitor import LostObjectWatch
from hierplan.execution.outcome import (
    ExecutionResult,
    ReplanRecord,
    Trajectory,
    follows_sequence,
    merge_states,
)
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
        replan_distance: with replanning, the object departs from the plan when a transfer
            ends by timeout farther than this from its planned pose (m) ...
        replan_angle: ... or turned by more than this from it (rad), or when a contact of the
            step's planned state is missing (apart by more than ``state_tolerance``); being
            off the plan for ``lost_time`` and ending the plan away from the goal are
            departures too.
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
    replan_distance: float = 0.02
    replan_angle: float = math.radians(10.0)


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


class Replanner(Protocol):
    """What :func:`simulate` needs to replan (:mod:`hierplan.execution.replanning`)."""

    max_replans: int

    def replan(
        self, plant_state: np.ndarray, t: float, cause: str
    ) -> tuple[Plan | None, Scenario, ReplanRecord, SegmentLog, np.ndarray]:
        """Lets the object come to rest from the plant's state ``[q; v]`` at time ``t`` and
        plans from where it lies; returns the new plan (or ``None``), the scenario it was
        planned in, the record, the log of the settling, and the plant state at its end."""
        ...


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
    initial_fingers: np.ndarray | None = None,
    t_start: float = 0.0,
    plant_state: np.ndarray | None = None,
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
        initial_fingers: ``(n, 2)`` finger positions at the start; default parked clear of the
            object's first motion.
        t_start: simulated time at the start (a run continued after replanning).
        plant_state: the plant's whole state ``[q; v]`` at the start (a run continued);
            overrides ``X_WO_start`` and ``initial_fingers``.

    Raises:
        PlanFileError: when the plan does not fit the scenario.
        ValueError: when ``world`` has other geometry than ``scenario``.
    """
    if world is not None:
        check_same_geometry(scenario, world)
    builder = DiagramBuilder()
    h = add_planar_system(builder, world if world is not None else scenario, plant_params)
    if plant_state is not None:
        x = np.asarray(plant_state, dtype=float)
        initial_fingers = np.array(
            [[x[jx.position_start()], x[jz.position_start()]] for jx, jz in h.finger_joints]
        )
    ctrl = builder.AddSystem(
        PlanController(scenario, plan, h, controller_params, initial_fingers=initial_fingers)
    )
    ctrl.set_name("plan_controller")
    builder.Connect(h.plant.get_state_output_port(), ctrl.get_input_port(0))
    builder.Connect(
        ctrl.GetOutputPort("finger_desired_state"),
        h.desired_state_input_port(),
    )
    state_log, force_log, drive_log = add_loggers(builder, h, log_period)
    progress_log = builder.AddSystem(VectorLogSink(5, log_period))
    builder.Connect(ctrl.GetOutputPort("progress"), progress_log.get_input_port())
    if add_systems is not None:
        add_systems(builder, h, ctrl)
    h.diagram = builder.Build()
    sim = Simulator(h.diagram)
    ctx = sim.get_mutable_context()
    ctx.SetTime(t_start)
    pc = h.plant.GetMyMutableContextFromRoot(ctx)
    if plant_state is not None:
        h.plant.SetPositionsAndVelocities(pc, np.asarray(plant_state, dtype=float))
    else:
        X0 = plan.steps[0].X_WO if X_WO_start is None else np.asarray(X_WO_start)
        h.set_object_pose(pc, X0)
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
    replanner: Replanner | None = None,
) -> ExecutionResult:
    """Executes ``plan`` in the plant of ``scenario`` (see module doc for the criteria).

    ``world`` and ``X_WO_start`` run the plan in a world that differs from the controller's
    model (see :func:`build_simulation`), as robustness studies do. With a ``replanner``
    (:class:`~hierplan.execution.replanning.PlanAgain`) a departure from the plan (see
    :class:`SimulationParams`) makes the fingers let go, the object come to rest, and the
    planner plan again from where it lies; the run goes on with the new plan, up to
    ``replanner.max_replans`` times.

    Raises:
        PlanFileError: when the plan is unsuccessful or does not fit the scenario.
    """
    params = params or SimulationParams()
    watch = (
        None
        if params.lost_time is None
        else LostObjectWatch.for_scenario(
            scenario, params.lost_distance, params.lost_angle, params.lost_time
        )
    )
    logs: list[SegmentLog] = []
    replans: list[ReplanRecord] = []
    model, x0, t0, wall = scenario, None, 0.0, 0.0
    while True:
        setup = build_simulation(
            model,
            plan,
            plant_params,
            controller_params,
            params.log_period,
            add_systems,
            world=world,
            X_WO_start=X_WO_start,
            t_start=t0,
            plant_state=x0,
        )
        can_replan = replanner is not None and len(replans) < replanner.max_replans
        run = _run(setup, plan, model, params, watch, can_replan)
        wall += run.wall
        h = setup.handles
        ctx = setup.simulator.get_context()
        logs.append(
            SegmentLog.read(
                h, ctx, setup.state_log, setup.force_log, setup.drive_log, setup.progress_log
            )
        )
        if not run.cause:
            break
        pc = h.plant.GetMyContextFromRoot(ctx)
        w0 = time.perf_counter()
        new_plan, new_model, record, settle_log, x0 = replanner.replan(
            h.plant.GetPositionsAndVelocities(pc), ctx.get_time(), run.cause
        )
        wall += time.perf_counter() - w0 - record.planning_time
        replans.append(record)
        logs.append(settle_log)
        t0 = float(settle_log.t[-1]) if len(settle_log.t) else ctx.get_time()
        if new_plan is None:
            run = _Run(run.ex, t0, 0.0, f"replanning failed: {record.reason}", run.lost, "")
            break
        if watch is not None:
            watch = LostObjectWatch.for_scenario(
                scenario, params.lost_distance, params.lost_angle, params.lost_time
            )
        plan, model = new_plan, new_model
    return _judge(scenario, plan, setup, params, run, wall, SegmentLog.join(logs), replans)


@dataclass
class _Run:
    ex: object  # ExecutorState
    t_end: float
    wall: float
    failure: str
    lost: str
    cause: str  # a departure that calls for replanning


def _run(
    setup: SimulationSetup,
    plan: Plan,
    model: Scenario,
    params: SimulationParams,
    watch: LostObjectWatch | None,
    can_replan: bool,
) -> _Run:
    """Advances one plan's simulation until it is done and settled, fails, is lost, or (with
    ``can_replan``) departs from the plan."""
    sim, ctrl, h = setup.simulator, setup.controller, setup.handles
    sim.set_target_realtime_rate(params.realtime_rate)
    ctx = sim.get_mutable_context()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    pctx = h.plant.GetMyContextFromRoot(ctx)
    t_begin = ctx.get_time()
    limit = t_begin + (
        params.time_limit if params.time_limit is not None else 3.0 * nominal_duration(ctrl) + 10.0
    )
    chunk = 0.25
    wall0 = time.perf_counter()
    sim.Initialize()
    t_done = None
    failure = lost = cause = ""
    checked = 0
    while ctx.get_time() < limit - 1e-9:
        try:
            sim.AdvanceTo(min(limit, ctx.get_time() + chunk))
        except RuntimeError as exc:  # the discrete contact solver did not converge
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            failure = f"the simulation stopped at t = {ctx.get_time():.2f} s: {first}"
            break
        ex = ctrl.executor_state(cctx)
        X = h.object_pose(pctx)
        if watch is not None:
            k = min(ex.step, len(plan.steps) - 1)
            lost = watch.lost(ctx.get_time(), X, plan, k)
            if lost and can_replan and "off the plan" in lost:
                cause, lost = lost, ""
                break
            if lost:
                failure = f"the run was stopped: {lost}"
                break
        if can_replan:
            ended = [st for st in ex.step_times[checked:] if st[0] in ex.timeouts]
            cause = _departure(model, plan, params, ended, X)
            checked = len(ex.step_times)
            if cause:
                break
        if t_done is None and ex.done:
            t_done = ctx.get_time()
        if t_done is not None and ctx.get_time() >= t_done + params.final_settle - 1e-9:
            if can_replan:
                cause = _goal_missed(model, params, X)
            break
    return _Run(
        ctrl.executor_state(cctx), ctx.get_time(), time.perf_counter() - wall0, failure, lost, cause
    )


def _departure(
    model: Scenario,
    plan: Plan,
    params: SimulationParams,
    finished: list[tuple[int, float, float]],
    X: np.ndarray,
) -> str:
    """Why the object departed from the plan at the end of a transfer that the controller gave
    up on (``finished``: those that ended by timeout): a pose off the planned one, or a planned
    contact missing ("" if it did not). A transfer that ended normally but a little off is
    left to the controller's feedback in the steps that follow."""
    for k, _, t_end in finished:
        st = plan.steps[k]
        if st.kind != "transfer":
            continue
        d, a = float(np.hypot(*(X[:2] - st.X_WO[:2]))), abs(float(wrap_angle(X[2] - st.X_WO[2])))
        if d > params.replan_distance or a > params.replan_angle:
            return (
                f"after step {k} the object is {d * 1000:.0f} mm and {math.degrees(a):.0f} deg "
                f"from its planned pose (t = {t_end:.2f} s)"
            )
        missing = plan.state_of(st) - detect_contact_state(model, X, params.state_tolerance)
        if missing:
            names = ", ".join(sorted(str(c) for c in missing))
            return f"after step {k} the planned contact(s) {names} are missing (t = {t_end:.2f} s)"
    return ""


def _goal_missed(model: Scenario, params: SimulationParams, X: np.ndarray) -> str:
    G = model.X_WO_goal
    d, a = float(np.hypot(*(X[:2] - G[:2]))), abs(float(wrap_angle(X[2] - G[2])))
    if d <= params.position_tolerance and a <= params.angle_tolerance:
        return ""
    return f"the plan ended {d * 1000:.0f} mm and {math.degrees(a):.1f} deg from the goal"


def _judge(
    scenario: Scenario,
    plan: Plan,
    setup: SimulationSetup,
    params: SimulationParams,
    run: _Run,
    wall: float,
    log: SegmentLog,
    replans: list[ReplanRecord],
) -> ExecutionResult:
    h, ctrl, ex = setup.handles, setup.controller, run.ex
    t, X, P, F = log.t, log.X_WO, log.p_WF, log.f_F
    n = len(h.finger_joints)
    traj = Trajectory(t, X, P, log.step, F, log.t_force)
    X_final = X[-1] if len(X) else np.asarray(plan.steps[0].X_WO)
    X_goal_sc = scenario.X_WO_goal
    pos_err = float(np.hypot(*(X_final[:2] - X_goal_sc[:2])))
    ang_err = abs(float(wrap_angle(X_final[2] - X_goal_sc[2])))
    world = CollisionWorld.from_scenario(scenario)
    max_pen = max((world.penetration_depth(Xk) for Xk in X), default=0.0)
    finger_pen = finger_penetration(scenario, X, P, h.params.finger_radius)
    t_last = float(setup.state_log.FindLog(setup.simulator.get_context()).sample_times()[0])
    last = t >= t_last - 1e-12  # the last plan's part of the run
    states = [detect_contact_state(scenario, Xk, params.state_tolerance) for Xk in X[last]]
    observed = merge_states(t[last], states)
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
    drive = log.drive if len(log.drive) else np.zeros((1, n))
    u_max = h.servo.u_max if h.servo is not None else scenario.robot.max_force
    # Judged like the contact forces, over force_window: an impact on a finger makes the
    # plant's implicit PD answer for a step or two beyond the servo's shaping (per joint
    # within max_force); a drive sustained for force_window cannot exceed the servo's limit.
    drive_peaks = [
        float(np.max(np.convolve(drive[:, i], kernel, mode="valid")))
        if len(drive) >= width
        else float(np.max(drive[:, i]))
        for i in range(n)
    ]
    at_limit = [
        float(np.count_nonzero(drive[:, i] >= u_max * (1 - 1e-6)) * h.params.time_step)
        for i in range(n)
    ]
    reached = pos_err <= params.position_tolerance and ang_err <= params.angle_tolerance
    success = not run.failure and reached
    reasons = [run.failure] if run.failure else []
    if not reached:
        reasons.append(
            f"final pose is {pos_err * 1000:.1f} mm and {math.degrees(ang_err):.2f} deg "
            "from the goal"
        )
    if not ex.done:
        reasons.append(
            f"the controller finished {len(ex.step_times)} of {len(ctrl.steps) - 1} steps "
            f"by t = {run.t_end:.2f} s"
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
        peak_drive_forces=drive_peaks,
        time_at_limit=at_limit,
        lost=run.lost,
        replans=replans,
        steps_completed=len(ex.step_times),
        num_steps=len(ctrl.steps) - 1,
        timeouts=list(ex.timeouts),
        step_times=list(ex.step_times),
        sim_time=float(log.t[-1]) if len(log.t) else float(run.t_end),
        wall_time=float(wall),
        trajectory=traj,
    )
