"""Wrench feedback on the object's pose (paper §IV-D, closed around the measured pose).

The paper position-controls the fingers along their planned contacts and forces; here the
fingers' forces come from feedback on the object's measured pose, its tilt above all. It
executes the translations and rotations of :mod:`~hierplan.execution.controller.transfer` and
holds the object in transits (:mod:`~hierplan.execution.controller.transit`);
:class:`WrenchFeedback` is the part of
:class:`~hierplan.execution.controller.system.PlanController` the two share.

A translation or rotation is executed by *wrench feedback* on the object's pose. Its
environment contacts ``E`` are detected at the measured pose ``X`` (features within
``contact_detection``, :func:`~hierplan.contact_detection.environment_contact_points`); each gets a
mode from the velocity ``v`` the planned motion gives its point (at ``X``): sticking when
``|v| <= 0.05 L`` (a pivot; ``L`` the contact travel of the step) or ``v . n < -|v| / 2``
(the motion pushes into it), dropped when ``v . n > |v| / 2`` (it opens), else sliding
against ``v`` (:func:`environment_contacts`). With ``p_E`` the pivot carried with the
object (rotations) or the mean of the contact points, the tilt error
``e_theta = wrap(theta(s_cmd) - theta)`` and, for a translation of length ``L_p`` along
``u``, the progress error ``e_s = (s_cmd - s_meas) L_p`` (``s_meas`` unclipped below, so an
object left short of the motion's start still lags; ``|e_s|`` at most the lead's share of
``L_p``), the desired acceleration is the rigid motion about the contact::

    alpha = k_p e_theta + k_d (omega_ref - omega) + k_i int e_theta dt
    a     = alpha z x (p_WCm - p_E)
            + (k_p e_s + k_d (v_ref - v . u) + k_i int e_s dt) u             (translations)

(``omega_ref = dtheta / T``, ``v_ref = L_p / T`` while ``s_ref < 1``, else 0; the integral
is clipped to ``tilt_integral_limit``, that of the progress error to ``slide_integral_limit``:
a slide that stalls on more friction than the model's is pushed harder until it moves). A
free object (no environment contact) gets the full pose feedback
``a = k_p (X(s_cmd) - X) + k_d (V_ref - V) + k_i int (X(s_cmd) - X)``.
(A translation tilted by more than ``tilt_hold`` waits, every environment contact sticking:
"tilt first" in :mod:`~hierplan.execution.controller.transfer`.) The finger forces are those
of the QP of :func:`~hierplan.execution.wrench_control.build_wrench_program`: the wrench
``W_des = diag(m, m, I) [a; alpha]`` from the fingers, the environment contacts (in their
cones, held to ``environment_friction_margin`` times their coefficient when sticking) and
gravity, each finger in ``finger_friction_margin`` times its friction cone, pressing with
at least ``min_normal_force`` and at most ``force_limit_fraction * max_force``, drawn
towards its planned force ``f_i`` (turned with the object). So the finger whose planned
force opposes the motion (the paper's ``dc . f < 0``) keeps whatever support the wrench
needs, a finger that can turn the object about ``p_E`` does, and an object that lags is
pushed along the motion against the friction it slides on.

Each finger ``i`` then *applies* its force ``f_i``: with ``q_i`` its measured position,
the target is ``q_i + delta f_i`` with the velocity of the object point it touches, so the
PD force is ``f_i`` wherever on the edge the finger has crept (a target fixed to the plan's
contact point would add ``kp`` times that creep); the QP takes its contact at
``q_i - rho n_i``. A finger that slid past the end of its edge (its centre projects outside
it) or lost touch (its surface is more than ``force_tracking_radius`` off the edge) is sent
to ``X (c_i + rho n_i) + delta f_i`` and the QP takes it at its planned contact.
"""

from __future__ import annotations

import numpy as np

from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.contacts import ContactState
from hierplan.execution.controller.kinematics import point_velocity_at
from hierplan.execution.controller.params import ControllerParams
from hierplan.execution.controller.state import ExecutorState
from hierplan.execution.controller.steps import ObjectContact, finger_point, hold_point
from hierplan.execution.wrench_control import WrenchContact, WrenchSolver
from hierplan.geometry import (
    Pose,
    point_segment_distance,
    rotate_vectors,
    segment_parameter,
    wrap_angle,
)
from hierplan.motion import Motion
from hierplan.scenario import Scenario


def environment_contacts(
    scenario: Scenario,
    X: Pose,
    motion: Motion | None,
    tol: float,
    travel: float,
    sticking_margin: float,
    hold: bool = False,
    state: ContactState | None = None,
) -> list[WrenchContact]:
    """The environment's point contacts on the object at ``X``, with their modes.

    The features within ``tol`` (:func:`~hierplan.contact_detection.detect_contact_state`) give
    the points (:func:`~hierplan.contact_detection.environment_contact_points`). A point's mode
    comes from the velocity ``v`` the planned ``motion`` gives it at ``X`` (per unit progress,
    :func:`point_velocity_at`) against its normal ``n``: sticking when ``|v| <= 0.05 travel``
    (a pivot) or ``v . n < -|v| / 2`` (the motion pushes into it), dropped when
    ``v . n > |v| / 2`` (it opens), else sliding against ``v``. Without a motion, or with
    ``hold``, every point sticks. A sticking point's coefficient is ``sticking_margin`` times
    the scenario's; a sliding point keeps the scenario's. ``state``, when given, is the contact
    state to use instead of detecting it.
    """
    if state is None:
        state = detect_contact_state(scenario, X, tol)
    out: list[WrenchContact] = []
    for k, cp in enumerate(environment_contact_points(scenario, X, state)):
        mu = scenario.friction[cp.obstacle]
        name = f"{cp.obstacle}:{k}"
        sticking = WrenchContact(name, cp.p_W, cp.n_W, sticking_margin * mu, "sticking")
        if motion is None or hold:
            out.append(sticking)
            continue
        v = point_velocity_at(motion, X, cp.p_W, 1.0)
        speed = float(np.hypot(*v))
        vn = float(v @ cp.n_W)
        if speed <= 0.05 * travel or vn < -0.5 * speed:
            out.append(sticking)
        elif vn <= 0.5 * speed:
            t_W = np.array([-cp.n_W[1], cp.n_W[0]])
            slip = 1.0 if float(v @ t_W) >= 0 else -1.0
            out.append(WrenchContact(name, cp.p_W, cp.n_W, mu, "sliding", slip))
    return out


class WrenchFeedback:
    """The wrench feedback of :class:`~hierplan.execution.controller.system.PlanController`
    (module doc): the environment contact state, the hold point, the desired wrench and the
    finger forces that give it.

    A mixin of the system: it reads the attributes that the system's ``__init__`` sets, the
    ones declared here.
    """

    scenario: Scenario
    params: ControllerParams
    rho: float
    delta: float
    _inertia: np.ndarray
    _radius: float
    _wrench: WrenchSolver
    _detected: tuple[np.ndarray, ContactState] | None

    def _contact_state(self, X: Pose) -> ContactState:
        """The environment contact state at ``X`` (features within ``contact_detection``).

        Detection is the controller's costliest step, and the state changes only when a
        feature comes within or leaves the distance: it is reused while the object's vertices
        have moved less than a quarter of that distance since it was detected.
        """
        tol = self.params.contact_detection
        if self._detected is not None:
            X0, state = self._detected
            d = np.asarray(X, float) - X0
            moved = float(np.hypot(d[0], d[1])) + abs(float(wrap_angle(d[2]))) * self._radius
            if moved <= 0.25 * tol:
                return state
        state = detect_contact_state(self.scenario, X, tol)
        self._detected = (np.asarray(X, float).copy(), state)
        return state

    def _hold_point(self, X: Pose, c: ObjectContact) -> np.ndarray:
        return hold_point(X, c, self.rho, self.delta)

    # ------------------------------------------------------------- pose feedback
    def _tilt_wrench(
        self,
        ex: ExecutorState,
        X: Pose,
        V: np.ndarray,
        p_E: np.ndarray,
        e_th: float,
        omega_ref: float,
        slide: tuple[np.ndarray, float, float] | None,
    ) -> np.ndarray:
        """``W_des`` of an object on its environment: rotation about ``p_E`` by the tilt
        feedback, plus (``slide = (u, e_s, v_ref)``) a push along ``u`` (module doc)."""
        pr = self.params
        lim = pr.tilt_integral_limit
        i_s = 0.0
        if slide is not None and abs(e_th) <= 0.5 * pr.tilt_hold:
            # a push that turns the object (it presses it over an edge) is not pushed harder:
            # past half the tilt hold the integral starts again from zero
            s_lim = pr.slide_integral_limit
            i_s = float(np.clip(ex.integral[0] + pr.control_period * slide[1], -s_lim, s_lim))
        ex.integral = np.array(
            [i_s, 0.0, float(np.clip(ex.integral[2] + pr.control_period * e_th, -lim, lim))]
        )
        alpha = pr.pose_kp * e_th + pr.pose_kd * (omega_ref - V[2]) + pr.pose_ki * ex.integral[2]
        r = np.asarray(X[:2]) - p_E
        a = alpha * np.array([-r[1], r[0]])
        if slide is not None:
            u, e_s, v_ref = slide
            push = pr.pose_kp * e_s + pr.pose_kd * (v_ref - float(V[:2] @ u)) + pr.pose_ki * i_s
            a = a + push * u
        return self._inertia * np.array([a[0], a[1], alpha])

    def _pose_wrench(
        self, ex: ExecutorState, X: Pose, V: np.ndarray, X_ref: Pose, V_ref: np.ndarray
    ) -> np.ndarray:
        """``W_des`` of a free object: pose feedback towards ``X_ref`` (module doc)."""
        pr = self.params
        e = np.asarray(X_ref, float) - np.asarray(X, float)
        e[2] = float(wrap_angle(e[2]))
        lim = pr.tilt_integral_limit
        ex.integral = np.clip(ex.integral + pr.control_period * e, -lim, lim)
        a = pr.pose_kp * e + pr.pose_kd * (V_ref - V) + pr.pose_ki * ex.integral
        return self._inertia * a

    def _apply_forces(
        self,
        X: Pose,
        V: np.ndarray,
        P_meas: np.ndarray,
        fingers: dict[int, ObjectContact],
        env: list[WrenchContact],
        W_des: np.ndarray,
        P: np.ndarray,
        V_out: np.ndarray,
    ) -> None:
        """Solves the wrench QP and writes the targets of ``fingers`` into ``P``, ``V_out``.

        A finger on its edge (its centre projects inside it, its surface within
        ``force_tracking_radius``) applies its force where it is (``q + delta f``, moving with
        the object point it touches; the QP takes it at ``q - rho n``); any other is sent to
        its contact, ``X (c + rho n) + delta f``. When the QP fails the targets already in
        ``P`` stay.
        """
        mu = self.params.finger_friction_margin * self.scenario.robot.friction
        poly = self.scenario.object.polygon
        V_W = poly.at(X)
        tracked: dict[int, bool] = {}
        contacts: list[WrenchContact] = []
        for i, c in fingers.items():
            a, b = poly.edge_endpoints(c.edge)
            along = segment_parameter(P_meas[i], V_W[a], V_W[b])
            gap = point_segment_distance(P_meas[i], V_W[a], V_W[b]) - self.rho
            tracked[i] = 0.0 <= along <= 1.0 and gap <= self.params.force_tracking_radius
            n_W = rotate_vectors(X[2], c.n_O)
            p_c = P_meas[i] - self.rho * n_W if tracked[i] else finger_point(X, c, 0.0)
            f_ref = rotate_vectors(X[2], c.f_O)
            contacts.append(WrenchContact(f"finger{i}", p_c, -n_W, mu, "finger", 0.0, f_ref))
        sol = self._wrench.solve(contacts + env, np.asarray(X[:2], float), W_des)
        if not sol:
            return
        for i, c in fingers.items():
            f = sol.force(f"finger{i}")
            r = finger_point(X, c, 0.0) - np.asarray(X[:2])
            V_out[i] = V[:2] + V[2] * np.array([-r[1], r[0]])
            base = P_meas[i] if tracked[i] else finger_point(X, c, self.rho)
            P[i] = base + self.delta * f
