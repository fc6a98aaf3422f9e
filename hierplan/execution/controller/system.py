"""The plan-execution controller of paper §IV-D as a Drake ``LeafSystem``: :class:`PlanController`.

Input ``plant_state`` (the plant's full state); outputs ``finger_desired_state``, the desired
state ``[q_d; v_d]`` of the fingers' PD-controlled joints, and ``progress``. A periodic
unrestricted update every ``control_period`` walks through the steps resolved by
:func:`~hierplan.execution.controller.steps.resolve_plan`: transfers
(:class:`~hierplan.execution.controller.transfer.TransferControl`) and transits
(:class:`~hierplan.execution.controller.transit.TransitControl`), each with the wrench feedback
of :class:`~hierplan.execution.controller.feedback.WrenchFeedback`; its bookkeeping
(:class:`~hierplan.execution.controller.state.ExecutorState`) is the system's abstract state.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from hierplan.contacts import ContactState
from hierplan.execution.controller.params import ControllerParams
from hierplan.execution.controller.state import ExecutorState
from hierplan.execution.controller.steps import resolve_plan
from hierplan.execution.controller.transfer import TransferControl
from hierplan.execution.controller.transit import (
    TransitControl,
    default_finger_parks,
    swept_polygons,
)
from hierplan.execution.plan_reader import Plan
from hierplan.execution.plant import PlanarPlant
from hierplan.execution.wrench_control import WrenchSolver, WrenchWeights
from hierplan.scenario import Scenario


class PlanController(TransferControl, TransitControl, LeafSystem):
    """Executes a plan on a :class:`~hierplan.execution.plant.PlanarPlant` (see
    :mod:`hierplan.execution.controller`).

    Ports:
        input ``plant_state``: the plant's full state ``[q; v]``.
        output ``finger_desired_state``: ``[q_d; v_d]`` for the finger instance's actuators.
        output ``progress``: ``[step index, transit phase, s_ref, s_meas, done]``.

    Args:
        scenario: the scenario.
        plan: a parsed, successful plan for it.
        handles: the plant handles (for joint indices and the finger radius).
        params: controller settings.
        initial_fingers: ``(n, 2)`` starting finger positions (default: above the object).
    """

    def __init__(
        self,
        scenario: Scenario,
        plan: Plan,
        handles: PlanarPlant,
        params: ControllerParams | None = None,
        initial_fingers: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        self.scenario = scenario
        self.plan = plan
        self.params = params or ControllerParams()
        self.rho = handles.params.finger_radius
        self.delta = (
            self.params.delta if self.params.delta is not None else 1.0 / handles.params.finger_kp
        )
        self.steps = resolve_plan(scenario, plan, self.params)
        self.num_fingers = scenario.robot.fingers
        plant = handles.plant
        self._q_object = handles.object_joint.position_start()
        self._v_object = plant.num_positions() + handles.object_joint.velocity_start()
        self._q_fingers = [
            (jx.position_start(), jz.position_start()) for jx, jz in handles.finger_joints
        ]
        self._xd_index = handles.finger_state_indices()
        self._nq_act = 2 * self.num_fingers
        self._obstacles = [o.polygon.vertices for o in scenario.obstacles]
        ob, pr = scenario.object, self.params
        self._inertia = np.array([ob.mass, ob.mass, ob.inertia])
        self._radius = float(np.max(np.hypot(*ob.polygon.vertices.T)))
        self._wrench = WrenchSolver(
            ob.mass,
            scenario.gravity,
            WrenchWeights(
                torque_scale=pr.torque_scale * ob.polygon.radius,
                f_max=pr.force_limit_fraction * scenario.robot.max_force,
                n_min=min(pr.min_normal_force, pr.force_limit_fraction * scenario.robot.max_force),
                reference_weight=pr.force_reference_weight,
                support_fraction=pr.support_fraction,
                support_weight=pr.support_weight,
            ),
        )
        self._sweeps = swept_polygons(scenario, self.steps, self.rho + 0.5 * self.params.clearance)
        self._detected: tuple[np.ndarray, ContactState] | None = None
        if initial_fingers is None:
            initial_fingers = default_finger_parks(scenario, self.params, self._sweeps[0])
        self.initial_fingers = np.asarray(initial_fingers, float).reshape(self.num_fingers, 2)

        self._state_in = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        xd0 = self._desired_vector(self.initial_fingers, np.zeros_like(self.initial_fingers))
        self._xd_group = self.DeclareDiscreteState(BasicVector(xd0))
        self._progress_group = self.DeclareDiscreteState(5)
        self._exec_index = self.DeclareAbstractState(AbstractValue.Make(self._initial_exec()))
        self.DeclareStateOutputPort("finger_desired_state", self._xd_group)
        self.DeclareStateOutputPort("progress", self._progress_group)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.params.control_period, 0.0, self._update)

    # ------------------------------------------------------------------ helpers
    def _initial_exec(self) -> ExecutorState:
        return ExecutorState(
            step=1,
            entered=False,
            t_step=0.0,
            phase=0,
            t_phase_end=0.0,
            X_hold=np.asarray(self.steps[0].X_WO, float),
            contacts=[None] * self.num_fingers,
            parks=[p.copy() for p in self.initial_fingers],
            routes=[[] for _ in range(self.num_fingers)],
        )

    def _desired_vector(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        xd = np.zeros(2 * self._nq_act)
        for (ix, iz), pi, vi in zip(self._xd_index, p, v, strict=True):
            xd[ix], xd[iz] = pi
            xd[self._nq_act + ix], xd[self._nq_act + iz] = vi
        return xd

    def executor_state(self, context: Context) -> ExecutorState:
        """The bookkeeping in this system's ``context``."""
        return context.get_abstract_state(self._exec_index).get_value()

    def measured(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The measured object pose ``X``, its velocity ``[v; omega]`` and the finger centres
        ``(n, 2)``."""
        x = self._state_in.Eval(context)
        X = np.array(x[self._q_object : self._q_object + 3])
        V = np.array(x[self._v_object : self._v_object + 3])
        P = np.array([[x[a], x[b]] for a, b in self._q_fingers])
        return X, V, P

    # ------------------------------------------------------------------ update
    def _update(self, context: Context, state: State) -> EventStatus:
        t = context.get_time()
        ex = self.executor_state(context).copy()
        X_meas, V_meas, P_meas = self.measured(context)
        s_ref = s_meas = 0.0
        P = np.array(ex.parks)
        V = np.zeros_like(P)
        for _ in range(len(self.steps) + 2):
            if ex.done or ex.step >= len(self.steps):
                ex.done = True
                P = np.array(
                    [
                        ex.parks[i] if c is None else self._hold_point(ex.X_hold, c)
                        for i, c in enumerate(ex.contacts)
                    ]
                )
                break
            st = self.steps[ex.step]
            if not ex.entered:
                ex.entered = True
                ex.t_step = t
                ex.phase = 0
                ex.integral = np.zeros(3)
                if st.kind == "transit":
                    self._enter_transit(ex, t, X_meas, 0)
            if st.kind == "transfer":
                P, V, s_ref, s_meas = self._transfer_targets(ex, t, X_meas, V_meas, P_meas)
                if not self._transfer_done(ex, t, X_meas, s_ref, s_meas):
                    break
                ex.X_hold = X_meas.copy()
                ex.contacts = list(st.fingers)  # same points, the transfer's forces
            else:
                if t < ex.t_phase_end:
                    P, V = self._transit_targets(ex, t, X_meas, V_meas, P_meas)
                    break
                if ex.phase == 0:
                    self._enter_transit(ex, t, X_meas, 1)
                    if t < ex.t_phase_end:
                        P, V = self._transit_targets(ex, t, X_meas, V_meas, P_meas)
                        break
                ex.contacts = list(st.fingers)
            ex.step_times.append((st.index, ex.t_step, t))
            ex.step += 1
            ex.entered = False
            ex.routes = [[] for _ in range(self.num_fingers)]
        state.get_mutable_discrete_state(self._xd_group).set_value(self._desired_vector(P, V))
        state.get_mutable_discrete_state(self._progress_group).set_value(
            [float(min(ex.step, len(self.steps))), float(ex.phase), s_ref, s_meas, float(ex.done)]
        )
        state.get_mutable_abstract_state(self._exec_index).set_value(ex)
        return EventStatus.Succeeded()
