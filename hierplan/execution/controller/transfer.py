"""Transfers (paper §IV-D): the object moves ``X_{k-1} -> X_k`` under the fingers.

A transfer is a translation, a rotation about ``pivot`` or a prehensile move. The step's
reference progress is ``s_ref(t) = min(1, (t - t_k) / T_k)`` with
``T_k = max(|dp| / translation_speed, |dtheta| / rotation_speed)``; the measured progress
``s_meas`` is the measured pose projected on the motion. The commanded progress is kept
near the measured one, ``s_cmd = clip(clip(s_ref, s_meas - b, s_meas + ds), 0, 1)``, with
``ds`` the progress of ``lead`` metres of contact travel and ``b = ds clip((1 - s_meas) /
ds, 0, 1)`` (an object that ran ahead is held back by at most ``ds``, not at all once it
is past the end: it fell onto its next support early).

A translation or rotation is executed by the wrench feedback on the object's pose of
:mod:`~hierplan.execution.controller.feedback`, towards ``X(s_cmd)``.
**Tilt first:** when a translation's ``|e_theta| > tilt_hold`` the progress waits
(``s_cmd = s_meas``, ``v_ref = 0``) and every environment contact counts as sticking, so
the fingers turn the object back before they push it on.

With ``transfer_control="paper"`` a translation or rotation is executed by the paper's rule
alone, ``dr_i = sign(dc_i . f_i) delta f_i``: position control along the planned contacts
(:meth:`TransferControl._paper_transfer_targets`, with :func:`friction_cone_clip` and
:func:`antipodal`).

A prehensile move tracks the planned pose ``X(s_cmd)``, ``s_cmd = clip(s_ref, s_meas - ds,
s_meas + ds)``, every finger pressing with ``delta f_i`` plus an internal squeeze
(:func:`grasp_squeeze`). The step ends when the object is within ``position_tolerance``
and ``angle_tolerance`` of ``X_k`` and ``s_ref = 1`` or ``s_meas >= 1``, or after
``timeout_factor * T_k + timeout_margin``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hierplan.execution.controller.feedback import WrenchFeedback, environment_contacts
from hierplan.execution.controller.kinematics import (
    advance_pose,
    capped_correction,
    motion_progress,
    pivot_point,
    point_velocity_at,
)
from hierplan.execution.controller.state import ExecutorState
from hierplan.execution.controller.steps import ObjectContact, ResolvedStep, finger_point
from hierplan.geometry import Pose, rotate_vectors, transform_points, wrap_angle


def grasp_squeeze(X: Pose, contacts: list[ObjectContact | None], force: float) -> list[np.ndarray]:
    """Extra forces (N, world) that squeeze a grasp without changing its net force.

    With exactly two fingers on the object each pushes ``force`` towards the other's contact
    point: equal and opposite along the line joining them, so the net force and torque stay as
    planned while both normal forces, hence the friction available, grow. Otherwise zeros.
    """
    out = [np.zeros(2) for _ in contacts]
    on = [i for i, c in enumerate(contacts) if c is not None]
    if len(on) != 2 or force <= 0:
        return out
    a, b = (transform_points(X, contacts[i].p_O) for i in on)
    d = b - a
    n = float(np.hypot(*d))
    if n > 0:
        out[on[0]] = force * d / n
        out[on[1]] = -force * d / n
    return out


def friction_cone_clip(o_W: np.ndarray, n_W: np.ndarray, mu: float) -> np.ndarray:
    """``o_W`` with its tangential part limited to ``mu`` times its inward normal part.

    ``o_W`` is a finger's commanded offset into the object (``n_W`` the outward normal); the PD
    force follows the offset, so keeping it inside the friction cone keeps the finger from
    slipping. An offset pointing out of the object (no contact force) is returned unchanged.

    >>> friction_cone_clip(np.array([2.0, -1.0]), np.array([0.0, 1.0]), 0.5).tolist()
    [0.5, -1.0]
    """
    o_W = np.asarray(o_W, float)
    inward = -float(o_W @ n_W)
    if inward <= 0.0:
        return o_W
    t_W = np.array([-n_W[1], n_W[0]])
    along = float(o_W @ t_W)
    limit = mu * inward
    if abs(along) <= limit:
        return o_W
    return -inward * n_W + np.sign(along) * limit * t_W


def antipodal(X: Pose, contacts: list[ObjectContact | None], mu: float) -> bool:
    """Whether exactly two fingers touch and the line joining their contacts lies inside both
    friction cones (angle to each inward normal at most ``atan(mu)``), so that squeezing along it
    cannot make either finger slip.

    >>> n_l, n_r = np.array([-1.0, 0.0]), np.array([1.0, 0.0])
    >>> a = ObjectContact(3, 0.0, np.array([-0.1, 0.0]), n_l, np.zeros(2))
    >>> b = ObjectContact(1, 0.0, np.array([0.1, 0.02]), n_r, np.zeros(2))
    >>> antipodal(np.zeros(3), [a, b], 0.5), antipodal(np.zeros(3), [a, None], 0.5)
    (True, False)
    """
    on = [c for c in contacts if c is not None]
    if len(on) != 2:
        return False
    a, b = on
    p_a, p_b = transform_points(X, a.p_O), transform_points(X, b.p_O)
    d = p_b - p_a
    n = float(np.hypot(*d))
    if n == 0.0:
        return False
    cos_limit = 1.0 / float(np.hypot(1.0, mu))
    in_a = -rotate_vectors(X[2], a.n_O)
    in_b = -rotate_vectors(X[2], b.n_O)
    return float(d @ in_a) / n >= cos_limit and float(-d @ in_b) / n >= cos_limit


class TransferControl(WrenchFeedback):
    """The transfers of :class:`~hierplan.execution.controller.system.PlanController` (module
    doc): the fingers' targets at each update of a transfer, and when the transfer ends.

    A mixin of the system: it reads the attributes that the system's ``__init__`` sets, the
    ones declared here and in :class:`~hierplan.execution.controller.feedback.WrenchFeedback`.
    """

    steps: list[ResolvedStep]
    num_fingers: int

    def _transfer_targets(
        self, ex: ExecutorState, t: float, X_meas: Pose, V_meas: np.ndarray, P_meas: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float, float]:
        st = self.steps[ex.step]
        m = st.motion  # a transfer always has one (resolve_plan)
        pr = self.params
        s_ref = min(1.0, (t - ex.t_step) / st.duration)
        s_meas = motion_progress(m, X_meas, self.scenario.object.polygon.radius)
        ds = pr.lead / st.contact_travel if st.contact_travel > 0 else 1.0
        rate = 1.0 / st.duration if s_ref < 1.0 else 0.0
        P = np.zeros((self.num_fingers, 2))
        V = np.zeros((self.num_fingers, 2))
        on = {i: c for i, c in enumerate(st.fingers) if c is not None}
        for i, c in enumerate(st.fingers):
            if c is None:
                P[i] = ex.parks[i]
            else:
                P[i] = self._hold_point(X_meas, c)
        if m.type == "prehensile":
            s_cmd = float(np.clip(s_ref, s_meas - ds, s_meas + ds))
            X_cmd = m.pose_at(min(max(s_cmd, 0.0), 1.0))
            squeeze = grasp_squeeze(X_cmd, list(st.fingers), self._squeeze_of(st.fingers, X_cmd))
            cap = pr.force_limit_fraction * self.scenario.robot.max_force
            for i, c in on.items():
                V[i] = point_velocity_at(m, X_meas, finger_point(X_meas, c, 0.0), rate)
                # the planned force and the squeeze, scaled down (same direction, so the same
                # share of the friction cone) to at most the controller's force limit
                f = rotate_vectors(X_cmd[2], c.f_O) + squeeze[i]
                f = f * min(1.0, cap / max(float(np.hypot(*f)), 1e-12))
                P[i] = finger_point(X_cmd, c, self.rho) + self.delta * f
            return P, V, s_ref, s_meas
        if pr.transfer_control == "paper":
            return self._paper_transfer_targets(ex, X_meas, s_ref, s_meas, ds, rate, P, V)
        back = ds * float(np.clip((1.0 - s_meas) / ds, 0.0, 1.0))
        s_now = min(max(s_meas, 0.0), 1.0)
        s_cmd = min(max(float(np.clip(s_ref, s_meas - back, s_meas + ds)), 0.0), 1.0)
        d = np.asarray(m.X_end, float) - np.asarray(m.X_start, float)
        e_th = float(wrap_angle(m.pose_at(s_cmd)[2] - X_meas[2]))
        hold = m.type == "translation" and abs(e_th) > pr.tilt_hold
        if hold:  # tilt first: no progress until the object is turned back
            s_cmd, rate = s_now, 0.0
            e_th = float(wrap_angle(m.pose_at(s_cmd)[2] - X_meas[2]))
        env = environment_contacts(
            self.scenario,
            X_meas,
            m,
            pr.contact_detection,
            max(st.contact_travel, 1e-3),
            pr.environment_friction_margin,
            hold,
            self._contact_state(X_meas),
        )
        if env or m.type == "rotation":
            if m.type == "rotation":
                p_E, slide = pivot_point(m, X_meas), None
            else:
                p_E = np.mean([c.p_W for c in env], axis=0)
                L = float(np.hypot(d[0], d[1]))
                # measured from the unclipped progress: an object left short of the motion's
                # start by the step before still lags (its error capped at the lead)
                e_s = 0.0 if hold else float(np.clip(s_cmd - min(s_meas, 1.0), -ds, ds)) * L
                slide = (d[:2] / L, e_s, rate * L) if L > 0 else None
            W_des = self._tilt_wrench(ex, X_meas, V_meas, p_E, e_th, rate * d[2], slide)
        else:
            X_ref = m.pose_at(s_cmd)
            v_ref = point_velocity_at(m, X_ref, np.asarray(X_ref[:2], float), rate)
            V_ref = np.array([v_ref[0], v_ref[1], rate * d[2]])
            W_des = self._pose_wrench(ex, X_meas, V_meas, X_ref, V_ref)
        self._apply_forces(X_meas, V_meas, P_meas, on, env, W_des, P, V)
        return P, V, s_ref, s_meas

    def _squeeze_of(self, fingers: Sequence[ObjectContact | None], X: Pose) -> float:
        """The squeeze of a grasp at ``X`` (:func:`grasp_squeeze`): enough to bring every
        planned finger force (normal ``N_i``, tangential ``T_i``) within ``1 / squeeze_safety``
        of its friction cone, ``s = max_i (squeeze_safety T_i / mu_f - N_i)``, when the two
        contacts are antipodal within the fingers' QP cones; at most half ``max_force`` (the
        drive saturates at ``max_force`` whatever is asked), never less than
        ``params.squeeze`` (only that when not antipodal: squeezing along a line outside a
        finger's cone would make it slip, and turn the object in the grasp).

        The planner keeps a grasp's forces in their cones, but one finger may carry most of the
        weight near its cone's edge; on fingers with less friction than the model it slips.
        """
        pr = self.params
        on = [c for c in fingers if c is not None]
        mu_f = self.scenario.robot.friction
        if pr.squeeze_safety <= 0 or not antipodal(X, on, pr.finger_friction_margin * mu_f):
            return pr.squeeze
        need = 0.0
        for c in on:
            f_n = -float(c.f_O @ c.n_O)
            f_t = abs(float(c.f_O @ np.array([-c.n_O[1], c.n_O[0]])))
            need = max(need, pr.squeeze_safety * f_t / mu_f - f_n)
        return max(pr.squeeze, min(need, 0.5 * self.scenario.robot.max_force))

    def _paper_transfer_targets(
        self,
        ex: ExecutorState,
        X_meas: Pose,
        s_ref: float,
        s_meas: float,
        ds: float,
        rate: float,
        P: np.ndarray,
        V: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The paper's IV-D rule for a translation or rotation (``transfer_control="paper"``).

        Finger ``i`` (object-frame contact ``c_i``, outward normal ``n_i``, planned force ``f_i``
        turned with the object, planned contact velocity ``dc_i``) is position-controlled at
        ``X_meas (c_i + rho n_i) + clip_cone(o_i)``: ``o_i = delta f_i`` (plus the lag
        ``max(e_d, 0)`` along ``f_i``; the part along the motion fading as the object runs
        ahead) when ``dc_i . f_i > 0``, ``-backoff f_i / |f_i|`` when ``dc_i . f_i < 0``; plus
        the correction towards the planned pose at the measured progress (at most
        ``correction`` at the contacts) and, for an antipodal pair, the squeeze.
        """
        st = self.steps[ex.step]
        m = st.motion
        pr = self.params
        X_cmd = m.pose_at(min(max(s_meas, 0.0), 1.0))
        contacts = [c for c in st.fingers if c is not None]
        mu = self.scenario.robot.friction
        squeeze = grasp_squeeze(X_cmd, list(st.fingers), pr.squeeze)
        if not antipodal(X_meas, list(st.fingers), mu):
            squeeze = [np.zeros(2) for _ in st.fingers]
        X_corr = capped_correction(X_meas, X_cmd, [c.p_O for c in contacts], pr.correction)
        if s_ref < s_meas:
            fade_end = float(np.clip((1.0 - s_meas) / ds, 0.0, 1.0))
            X_corr = advance_pose(m, X_corr, fade_end * max(s_ref - s_meas, -ds))
        e_d = float(np.clip((s_ref - s_meas) * st.contact_travel, -pr.lead, pr.lead))
        for i, c in enumerate(st.fingers):
            if c is None:
                continue
            V[i] = point_velocity_at(m, X_meas, finger_point(X_meas, c, 0.0), rate)
            base = finger_point(X_meas, c, self.rho)
            corr = finger_point(X_corr, c, 0.0) - finger_point(X_meas, c, 0.0)
            f_W = rotate_vectors(X_meas[2], c.f_O)
            mag = float(np.hypot(*f_W))
            u = f_W / mag if mag > 0 else rotate_vectors(X_meas[2], -c.n_O)
            n_W = rotate_vectors(X_meas[2], c.n_O)
            dc = point_velocity_at(m, X_meas, finger_point(X_meas, c, 0.0), 1.0)
            dc_n = float(np.hypot(*dc))
            w = dc / dc_n if dc_n > 0 else np.zeros(2)
            f_along = float(f_W @ w) * w
            f_across = f_W - f_along
            sign = st.push_sign[i]
            if sign > 0:
                drive = self.delta * f_W + max(e_d, 0.0) * u
                if e_d < 0:
                    fade = max(0.0, 1.0 + e_d / pr.lead)
                    drive = self.delta * (f_across + fade * f_along)
            elif sign < 0:
                drive = -pr.backoff * u
            else:
                drive = np.zeros(2)
            P[i] = base + friction_cone_clip(drive + corr + self.delta * squeeze[i], n_W, mu)
        return P, V, s_ref, s_meas

    def _transfer_done(
        self, ex: ExecutorState, t: float, X_meas: Pose, s_ref: float, s_meas: float
    ) -> bool:
        st = self.steps[ex.step]
        d = np.asarray(X_meas) - np.asarray(st.X_WO)
        close = (
            float(np.hypot(d[0], d[1])) <= self.params.position_tolerance
            and abs(float(wrap_angle(d[2]))) <= self.params.angle_tolerance
        )
        if close and (s_ref >= 1.0 or s_meas >= 1.0):
            return True
        if t - ex.t_step > self.params.timeout_factor * st.duration + self.params.timeout_margin:
            ex.timeouts.append(st.index)
            return True
        return False
