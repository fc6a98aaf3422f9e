"""Replanning during execution: when the world does not follow the plan, plan again.

:func:`~hierplan.execution.simulate.simulate` watches the run (:class:`SimulationParams
<hierplan.execution.simulate.SimulationParams>`): a transfer that ends off its planned pose, a
planned contact missing after a transfer, the object off the plan for too long, or the plan
ending away from the goal is a *departure*. With a :class:`PlanAgain` it then hands over the
plant's state and :meth:`PlanAgain.replan`

1. lets go: every finger backs away from the object's centre by ``retreat`` and the object
   settles under gravity until it is at rest (speed below ``rest_speed`` and turn rate below
   ``rest_rate`` for ``rest_time``, at most ``settle_limit``), in the real (``world``) plant;
2. observes: the contact state at the resting pose (within the simulation's
   ``state_tolerance``) and the pose projected onto exactly those contacts
   (:func:`~hierplan.contact_detection.project_onto_contacts`), which must be a valid start
   (:func:`~hierplan.problem.check_start_goal`: collision-free and statically stable);
3. plans from there to the same goal with the same planner settings (within
   ``time_limit_s``) but the ``k``-th replanning with the random seed plus ``k``, so that a
   plan which failed is not simply made again from a nearby pose, and the run goes on with the
   new plan from the plant's state.

Every replanning is recorded (:class:`~hierplan.execution.outcome.ReplanRecord`: cause, time,
observed pose, planning time, outcome) in the execution result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hierplan.contact_detection import detect_contact_state, project_onto_contacts
from hierplan.contacts import state_to_str
from hierplan.execution.logs import SegmentLog, add_loggers
from hierplan.execution.outcome import ReplanRecord
from hierplan.execution.plan_reader import Plan, plan_from_file
from hierplan.execution.plant import PlantParams, add_planar_system
from hierplan.scenario import Scenario, ScenarioError

DEFAULT_MAX_REPLANS = 3


@dataclass
class PlanAgain:
    """Replans from where the object came to rest (see module doc).

    Attributes:
        scenario: the controller's model of the world, with the planner settings to use.
        max_replans: most replannings in one run.
        world: the scenario the plant is built from (default ``scenario``).
        plant_params: the plant's settings (those of the run).
        state_tolerance: distance within which the resting object's features touch (m).
        time_limit_s: budget of each planning run (s).
        planner: ``hierarchical`` or ``combined``.
        retreat: how far each finger backs away when letting go (m).
        rest_speed: the object is at rest below this speed (m/s) ...
        rest_rate: ... and this turn rate (rad/s) ...
        rest_time: ... held this long (s).
        settle_limit: the longest wait for rest (s).
        log_period: sampling period of the settling's state log (s).
        replans: replannings made so far.
    """

    scenario: Scenario
    max_replans: int = DEFAULT_MAX_REPLANS
    world: Scenario | None = None
    plant_params: PlantParams | None = None
    state_tolerance: float = 3e-3
    time_limit_s: float = 20.0
    planner: str = "hierarchical"
    retreat: float = 0.04
    rest_speed: float = 0.005
    rest_rate: float = 0.05
    rest_time: float = 0.2
    settle_limit: float = 3.0
    log_period: float = 0.01
    replans: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.max_replans, int) and self.max_replans >= 0):
            raise ValueError(f"max_replans must be an integer >= 0, got {self.max_replans!r}")

    @classmethod
    def for_plan(cls, scenario: Scenario, plan: Plan, max_replans: int, **options) -> PlanAgain:  # noqa: ANN003
        """A replanner with the planner settings ``plan`` was made with (its ``params``:
        planner, poses per state, discretization, seed, prehensile moves, contact tolerance)."""
        got = plan.params or {}
        keys = {
            "poses_per_state": int,
            "surface_discretization": int,
            "random_seed": int,
            "prehensile": bool,
            "contact_tolerance": float,
        }
        values = {k: f(got[k]) for k, f in keys.items() if got.get(k) is not None}
        sc = replace(scenario, planner=replace(scenario.planner, **values))
        planner = str(got.get("planner") or "hierarchical")
        return cls(sc, max_replans, planner=planner, **options)

    def replan(
        self, plant_state: np.ndarray, t: float, cause: str
    ) -> tuple[Plan | None, Scenario, ReplanRecord, SegmentLog, np.ndarray]:
        log, x = self.settle(plant_state, t)
        X = np.array(log.X_WO[-1] if len(log.X_WO) else x[:3], dtype=float)
        t_rest = float(log.t[-1]) if len(log.t) else t
        pose = (float(X[0]), float(X[1]), float(X[2]))
        model, why = self.start_at(X)
        if model is None:
            return None, self.scenario, ReplanRecord(cause, t, pose, 0.0, False, why, 0), log, x
        from hierplan.planners.entry import plan

        self.replans += 1
        seed = model.planner.random_seed + self.replans
        w0 = time.perf_counter()
        result = plan(model, planner=self.planner, seed=seed, time_limit_s=self.time_limit_s)
        wall = time.perf_counter() - w0
        if not result:
            why = f"{result.status.value} at the {result.stage} stage: {result.reason}"
            return None, model, ReplanRecord(cause, t, pose, wall, False, why, 0), log, x
        new = plan_from_file(result.to_plan_file(), f"<replan at t = {t_rest:.2f} s>")
        record = ReplanRecord(cause, t, pose, wall, True, "", len(new.steps) - 1)
        return new, model, record, log, x

    def start_at(self, X_WO: np.ndarray) -> tuple[Scenario | None, str]:
        """The scenario planned from the resting pose ``X_WO`` (projected onto its contacts),
        or ``(None, why)`` when that pose is no valid start."""
        from hierplan.problem import check_start_goal

        sc = self.scenario
        state = detect_contact_state(sc, X_WO, self.state_tolerance)
        Y = project_onto_contacts(sc, X_WO, state) if state else None
        Y = np.asarray(X_WO if Y is None else Y, dtype=float)
        start = (float(Y[0]), float(Y[1]), float(Y[2]))
        try:
            return check_start_goal(replace(sc, start=start, projections=())), ""
        except ScenarioError as exc:
            text = "; ".join(p.message for p in exc.problems) if exc.problems else str(exc)
            return None, (
                f"the object came to rest at ({start[0]:.3f}, {start[1]:.3f}, "
                f"{math.degrees(start[2]):.0f} deg) touching {state_to_str(state)}, "
                f"no valid start: {text}"
            )

    def settle(self, plant_state: np.ndarray, t: float) -> tuple[SegmentLog, np.ndarray]:
        """Fingers back away; the object settles. Returns the log and the final plant state."""
        builder = DiagramBuilder()
        h = add_planar_system(builder, self.world or self.scenario, self.plant_params)
        x = np.asarray(plant_state, dtype=float)
        q0 = h.object_joint.position_start()
        c = x[q0 : q0 + 2]
        n = len(h.finger_joints)
        xd = np.zeros(4 * n)
        for (jx, jz), (ix, iz) in zip(h.finger_joints, h.finger_state_indices(), strict=True):
            p = np.array([x[jx.position_start()], x[jz.position_start()]])
            away = p - c
            norm = float(np.hypot(*away))
            target = p + self.retreat * (away / norm if norm > 1e-9 else np.array([0.0, 1.0]))
            xd[ix], xd[iz] = target
        src = builder.AddSystem(ConstantVectorSource(xd))
        builder.Connect(src.get_output_port(), h.desired_state_input_port())
        loggers = add_loggers(builder, h, self.log_period)
        diagram = builder.Build()
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        ctx.SetTime(t)
        pc = h.plant.GetMyMutableContextFromRoot(ctx)
        h.plant.SetPositionsAndVelocities(pc, x)
        sim.Initialize()
        v0 = h.plant.num_positions() + h.object_joint.velocity_start()
        still = 0.0
        chunk = 0.05
        while ctx.get_time() < t + self.settle_limit - 1e-9:
            try:
                sim.AdvanceTo(ctx.get_time() + chunk)
            except RuntimeError:
                break
            v = h.plant.GetPositionsAndVelocities(pc)[v0 : v0 + 3]
            at_rest = float(np.hypot(v[0], v[1])) < self.rest_speed and abs(v[2]) < self.rest_rate
            still = still + chunk if at_rest else 0.0
            if still >= self.rest_time - 1e-9:
                break
        log = SegmentLog.read(h, ctx, *loggers)
        return log, np.array(h.plant.GetPositionsAndVelocities(pc))
