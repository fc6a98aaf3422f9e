"""The plan-execution controller of paper IV-D as a Drake ``LeafSystem``.

The controller reads the plant state (object pose and finger positions) and writes the desired
state ``[q_d; v_d]`` of the fingers' PD-controlled joints. It walks through the plan's steps:

Transfer (``X_{k-1} -> X_k`` by a translation, a rotation about ``pivot`` or a prehensile move).
    The step's reference progress is ``s_ref(t) = min(1, (t - t_k) / T_k)`` with
    ``T_k = max(|dp| / translation_speed, |dtheta| / rotation_speed)``; the measured progress
    ``s_meas`` is the measured pose projected on the motion. The commanded progress is kept
    near the measured one, ``s_cmd = clip(clip(s_ref, s_meas - b, s_meas + ds), 0, 1)``, with
    ``ds`` the progress of ``lead`` metres of contact travel and ``b = ds clip((1 - s_meas) /
    ds, 0, 1)`` (an object that ran ahead is held back by at most ``ds``, not at all once it
    is past the end: it fell onto its next support early).

    A translation or rotation is executed by *wrench feedback* on the object's pose. Its
    environment contacts ``E`` are detected at the measured pose ``X`` (features within
    ``contact_detection``, :func:`~hierplan.contact_detection.environment_contact_points`); each gets a
    mode from the velocity ``v`` the planned motion gives its point (at ``X``): sticking when
    ``|v| <= 0.05 L`` (a pivot; ``L`` the contact travel of the step) or ``v . n < -|v| / 2``
    (the motion pushes into it), dropped when ``v . n > |v| / 2`` (it opens), else sliding
    against ``v`` (:func:`environment_contacts`). With ``p_E`` the pivot carried with the
    object (rotations) or the mean of the contact points, the tilt error
    ``e_theta = wrap(theta(s_cmd) - theta)`` and, for a translation of length ``L_p`` along
    ``u``, the progress error ``e_s = (s_cmd - s_meas) L_p``, the desired acceleration is the
    rigid motion about the contact::

        alpha = k_p e_theta + k_d (omega_ref - omega) + k_i int e_theta dt
        a     = alpha z x (p_WCm - p_E) + (k_p e_s + k_d (v_ref - v . u)) u   (translations)

    (``omega_ref = dtheta / T``, ``v_ref = L_p / T`` while ``s_ref < 1``, else 0; the integral
    is clipped to ``tilt_integral_limit``). A free object (no environment contact) gets the
    full pose feedback ``a = k_p (X(s_cmd) - X) + k_d (V_ref - V) + k_i int (X(s_cmd) - X)``.
    **Tilt first:** when a translation's ``|e_theta| > tilt_hold`` the progress waits
    (``s_cmd = s_meas``, ``v_ref = 0``) and every environment contact counts as sticking, so
    the fingers turn the object back before they push it on. The finger forces are those of
    the QP of :func:`~hierplan.execution.wrench_control.build_wrench_program`: the wrench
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

    A prehensile move tracks the planned pose ``X(s_cmd)``, ``s_cmd = clip(s_ref, s_meas - ds,
    s_meas + ds)``, every finger pressing with ``delta f_i`` plus an internal squeeze
    (:func:`grasp_squeeze`). The step ends when the object is within ``position_tolerance``
    and ``angle_tolerance`` of ``X_k`` and ``s_ref = 1`` or ``s_meas >= 1``, or after
    ``timeout_factor * T_k + timeout_margin``.

Transit (the object stays at ``X_k``; fingers are added, removed or moved).
    Contacts are mapped through the pose measured when the step begins. Until the arriving
    fingers are in place, a finger that stays holds with the previous step's force (every step
    records its contacts with their forces, transfers included); from then on with the
    transit's. First every arriving finger travels around the object
    (:mod:`hierplan.execution.routes`) to ``clearance`` off its contact along the outward
    normal, approaches along the normal and presses with ``delta f``; then every leaving finger
    lifts off along the normal and parks on it, ``park_distance`` out or farther, clear of the
    object's later motion, and a finger that changes contact lifts off, goes around and
    approaches its new point. Travelling fingers are position-controlled. The fingers on the
    object that do not travel, and those that have arrived at their new contact, hold it by
    the same wrench feedback as a transfer, towards the pose ``X_hold`` measured when the step
    began (tilt about the mean environment contact with ``omega_ref = 0`` and no progress, or
    the full pose of a free object; every environment contact sticking), drawn towards their
    hold forces. When that QP fails a holding finger keeps the position target
    ``X_hold (c + rho n) + delta f``.

``delta`` defaults to ``1 / finger_kp`` so that a finger at rest on a rigid object applies its
planned force.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.contacts import ContactState
from hierplan.execution.plan_reader import FingerContact, Plan, PlanStep
from hierplan.execution.plant import PlanarPlant
from hierplan.execution.routes import (
    TimedPath,
    concatenate,
    finger_route,
    inflate_convex,
    point_inside,
)
from hierplan.execution.wrench_control import WrenchContact, WrenchSolver, WrenchWeights
from hierplan.geometry import (
    Pose,
    inverse_transform_points,
    point_segment_distance,
    rotate_pose_about,
    rotate_vectors,
    segment_parameter,
    transform_points,
    wrap_angle,
)
from hierplan.motion import Motion
from hierplan.plan_file import PlanFileError
from hierplan.scenario import Scenario

POINT_TOLERANCE = 2e-3
"""How far (m) a step's written finger point may be from its ``edge``/``s`` point."""


@dataclass(frozen=True)
class ControllerParams:
    """Settings of the execution controller; every field has a default.

    Attributes:
        translation_speed: planned speed of the centre of mass in translations (m/s).
        rotation_speed: planned angular speed in rotations (rad/s).
        finger_speed: speed of fingers travelling in transits (m/s).
        approach_speed: speed of the last ``clearance`` of an approach or lift-off (m/s).
        delta: force-to-offset gain (m/N) of a finger's target, ``q + delta f``; ``None``
            means ``1 / finger_kp``.
        lead: how far (m of contact travel) the commanded progress may run ahead of the
            measured one, and hold an early object back.
        squeeze: internal force (N) added along the line between two grasping fingers in
            prehensile moves, for friction margin (no net wrench).
        pose_kp: stiffness of the pose feedback (1/s^2; times mass or inertia: a wrench).
        pose_kd: its damping (1/s).
        pose_ki: its integral gain on the tilt (1/s^3).
        tilt_integral_limit: bound of the tilt integral (rad s).
        tilt_hold: a translation waits (no progress, environment sticking) while the object is
            turned by more than this from the plan (rad).
        finger_friction_margin: fingers' forces are kept in this fraction of their friction
            cones.
        environment_friction_margin: sticking environment contacts are held to this fraction
            of their friction coefficient.
        min_normal_force: smallest normal force of a finger on the object (N).
        force_limit_fraction: finger forces are at most this fraction of ``max_force``.
        force_reference_weight: weight of the pull of each finger towards its planned force
            in the wrench QP (per N^2, against squared wrench errors in N).
        torque_scale: torque errors are weighed against force errors over this fraction of
            the object's radius.
        contact_detection: distance (m) within which environment features count as touching.
        force_tracking_radius: a finger whose surface is farther than this (m) from its
            contact's edge (it lost touch), or whose centre projects outside the edge (it slid
            off), is sent back to its contact point instead of applying its force where it is.
        clearance: distance off the object of approach and lift-off points (m).
        park_distance: distance off the object where a released finger waits (m).
        position_tolerance: the object is at a step's pose within this distance (m) ...
        angle_tolerance: ... and this angle (rad).
        timeout_factor: a transfer gives up after ``timeout_factor * T + timeout_margin``.
        timeout_margin: see ``timeout_factor`` (s).
        settle_time: pause after each transit phase (s).
        control_period: period of the controller's update (s).
        transfer_control: ``wrench`` (the pose feedback above) or ``paper``: translations and
            rotations by the paper's IV-D rule alone, position control along the planned
            contacts, a finger with ``dc . f > 0`` driven along its force (``dr = delta f``),
            one with ``dc . f < 0`` backed off by ``backoff``, drift corrected by at most
            ``correction`` (:meth:`PlanController._paper_transfer_targets`).
        backoff: ``paper``: how far (m) a finger whose force opposes the motion detaches.
        correction: ``paper``: largest correction (m) at the contacts towards the planned pose.
    """

    translation_speed: float = 0.05
    rotation_speed: float = 0.5
    finger_speed: float = 0.25
    approach_speed: float = 0.03
    delta: float | None = None
    lead: float = 0.008
    squeeze: float = 4.0
    pose_kp: float = 450.0
    pose_kd: float = 37.0
    pose_ki: float = 1000.0
    tilt_integral_limit: float = 0.05
    tilt_hold: float = 0.1
    finger_friction_margin: float = 0.9
    environment_friction_margin: float = 0.8
    min_normal_force: float = 0.2
    force_limit_fraction: float = 0.95
    force_reference_weight: float = 0.05
    torque_scale: float = 0.5
    contact_detection: float = 0.003
    force_tracking_radius: float = 0.01
    clearance: float = 0.01
    park_distance: float = 0.04
    position_tolerance: float = 0.005
    angle_tolerance: float = 0.05
    timeout_factor: float = 3.0
    timeout_margin: float = 1.0
    settle_time: float = 0.2
    control_period: float = 0.005
    transfer_control: str = "wrench"
    backoff: float = 0.002
    correction: float = 0.025

    def __post_init__(self) -> None:
        if self.transfer_control not in ("wrench", "paper"):
            raise ValueError(
                f"transfer_control must be 'wrench' or 'paper', got {self.transfer_control!r}"
            )
        for name in (
            "translation_speed",
            "rotation_speed",
            "finger_speed",
            "approach_speed",
            "lead",
            "pose_kp",
            "tilt_hold",
            "torque_scale",
            "contact_detection",
            "force_tracking_radius",
            "clearance",
            "park_distance",
            "position_tolerance",
            "angle_tolerance",
            "control_period",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("pose_kd", "pose_ki", "tilt_integral_limit", "min_normal_force"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in (
            "finger_friction_margin",
            "environment_friction_margin",
            "force_limit_fraction",
        ):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in (0, 1], got {getattr(self, name)!r}")


# ------------------------------------------------------------------------ resolving a plan


@dataclass(frozen=True)
class ObjectContact:
    """A finger contact in the object frame.

    Attributes:
        edge: object edge index.
        s: metres along the edge from its first vertex.
        p_O: contact point.
        n_O: outward unit normal of the edge.
        f_O: planned force on the object, object frame.
    """

    edge: int
    s: float
    p_O: np.ndarray
    n_O: np.ndarray
    f_O: np.ndarray

    def same_point(self, other: ObjectContact | None) -> bool:
        return other is not None and other.edge == self.edge and abs(other.s - self.s) <= 1e-6


@dataclass(frozen=True)
class ResolvedStep:
    """A plan step with its contacts in the object frame and its motion.

    Attributes:
        index: index in the plan.
        kind: ``start``, ``transit`` or ``transfer``.
        X_WO: the pose the step ends at.
        fingers: object-frame contact per finger (``None``: off the object).
        motion: the transfer's motion (``None`` otherwise).
        duration: planned duration of a transfer (s), 0 otherwise.
        push_sign: ``sign(dc . f)`` per finger for a non-prehensile transfer.
        dc_W: planned contact velocity per unit progress, per finger (transfers).
        contact_travel: largest distance a finger contact travels over the transfer (m).
        held: the object touches nothing but the fingers at the step's pose (free state).
    """

    index: int
    kind: str
    X_WO: Pose
    fingers: tuple[ObjectContact | None, ...]
    motion: Motion | None
    duration: float = 0.0
    push_sign: tuple[float, ...] = ()
    dc_W: tuple[np.ndarray | None, ...] = ()
    contact_travel: float = 0.0
    held: bool = False


def _object_contact(
    scenario: Scenario,
    plan: Plan,
    i: int,
    j: int,
    fc: FingerContact,
    X_force: Pose,
    X_options: list[Pose],
) -> ObjectContact:
    poly = scenario.object.polygon
    where = f"steps[{i}].fingers[{j}]"
    if not 0 <= fc.edge < poly.n:
        raise PlanFileError(
            plan.source,
            [(f"{where}.edge", f"the object has edges e0..e{poly.n - 1}, got e{fc.edge}")],
        )
    L = float(poly.edge_lengths[fc.edge])
    if not -POINT_TOLERANCE <= fc.s <= L + POINT_TOLERANCE:
        raise PlanFileError(
            plan.source,
            [(f"{where}.s", f"must lie in [0, {L:.6g}] (edge e{fc.edge}), got {fc.s!r}")],
        )
    p_O = poly.edge_point(fc.edge, min(max(fc.s, 0.0), L))
    err = min(float(np.hypot(*(transform_points(X, p_O) - fc.p_W))) for X in X_options)
    if err > POINT_TOLERANCE:
        raise PlanFileError(
            plan.source,
            [
                (
                    f"{where}.point",
                    f"{fc.p_W.tolist()} is {err:.4g} m from e{fc.edge} at s={fc.s:.6g} "
                    "at the step's pose",
                )
            ],
        )
    return ObjectContact(
        fc.edge, fc.s, p_O, poly.normals[fc.edge].copy(), rotate_vectors(-X_force[2], fc.f_W)
    )


def _motion(plan: Plan, i: int, step: PlanStep, X_prev: Pose) -> Motion:
    m = step.motion
    assert m is not None
    if m.type == "rotation":
        return Motion("rotation", X_prev, step.X_WO, m.pivot_W)
    if m.type == "translation":
        if abs(float(wrap_angle(step.X_WO[2] - X_prev[2]))) > 1e-6:
            raise PlanFileError(
                plan.source, [(f"steps[{i}].motion", "a translation must keep theta")]
            )
        return Motion("translation", X_prev, step.X_WO)
    return Motion("prehensile", X_prev, step.X_WO)


def resolve_plan(scenario: Scenario, plan: Plan, params: ControllerParams) -> list[ResolvedStep]:
    """Checks a parsed plan against the scenario and expresses it in the object frame.

    Finger points must match their ``edge``/``s`` at the step's pose or (transfers) the previous
    pose within :data:`POINT_TOLERANCE`; forces of a transfer are taken at the previous pose
    (the start of its motion). Transfers must keep the previous step's contacts.

    Raises:
        PlanFileError: unsuccessful plan, wrong finger count or inconsistent contacts.
    """
    if plan.status != "success":
        raise PlanFileError(
            plan.source, [("status", f"the plan has status {plan.status!r}; nothing to execute")]
        )
    if plan.num_fingers != scenario.robot.fingers:
        raise PlanFileError(
            plan.source,
            [
                (
                    "steps",
                    f"steps have {plan.num_fingers} fingers, the scenario's robot has "
                    f"{scenario.robot.fingers}",
                )
            ],
        )
    out: list[ResolvedStep] = []
    X_prev = plan.steps[0].X_WO
    prev_fingers: tuple[ObjectContact | None, ...] = (None,) * plan.num_fingers
    for i, st in enumerate(plan.steps):
        X_force = X_prev if st.kind == "transfer" else st.X_WO
        fingers = tuple(
            None
            if fc is None
            else _object_contact(scenario, plan, i, j, fc, X_force, [X_prev, st.X_WO])
            for j, fc in enumerate(st.fingers)
        )
        if st.kind != "transfer":
            out.append(ResolvedStep(i, st.kind, st.X_WO, fingers, None, held=not plan.state_of(st)))
        else:
            for j, (a, b) in enumerate(zip(prev_fingers, fingers, strict=True)):
                if (a is None) != (b is None) or (a is not None and not a.same_point(b)):
                    raise PlanFileError(
                        plan.source,
                        [
                            (
                                f"steps[{i}].fingers[{j}]",
                                "a transfer must keep the previous step's finger contacts",
                            )
                        ],
                    )
            motion = _motion(plan, i, st, X_prev)
            d = np.asarray(st.X_WO) - np.asarray(X_prev)
            duration = max(
                float(np.hypot(d[0], d[1])) / params.translation_speed
                if motion.type != "rotation"
                else 0.0,
                abs(float(d[2])) / params.rotation_speed,
                1e-3,
            )
            signs = []
            dcs = []
            for fc in fingers:
                if fc is None:
                    signs.append(0.0)
                    dcs.append(None)
                    continue
                p_W = transform_points(X_prev, fc.p_O)
                dc = motion.point_velocity(p_W)
                f_W = rotate_vectors(X_prev[2], fc.f_O)
                signs.append(float(np.sign(dc @ f_W)))
                dcs.append(dc)
            out.append(
                ResolvedStep(
                    i,
                    "transfer",
                    st.X_WO,
                    fingers,
                    motion,
                    duration,
                    tuple(signs),
                    tuple(dcs),
                    contact_displacement_scale(motion, [c.p_O for c in fingers if c is not None]),
                )
            )
        prev_fingers = fingers
        X_prev = st.X_WO
    return out


# --------------------------------------------------------------------- motion helpers


def motion_progress(motion: Motion, X: Pose, rho: float) -> float:
    """The fraction of ``motion`` done at pose ``X`` (projection on the motion, unclipped).

    Translation: ``(p - p_0) . dp / |dp|^2``; rotation: ``(theta - theta_0) / dtheta``;
    prehensile: the same projection of ``(dx, dy, rho dtheta)``.
    """
    X = np.asarray(X, float)
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    e = X - np.asarray(motion.X_start)
    if motion.type == "rotation":
        return float(e[2] / d[2]) if d[2] != 0 else 1.0
    if motion.type == "translation":
        n2 = float(d[:2] @ d[:2])
        return float(e[:2] @ d[:2]) / n2 if n2 > 0 else 1.0
    w = np.array([1.0, 1.0, rho * rho])
    n2 = float(np.sum(w * d * d))
    return float(np.sum(w * e * d)) / n2 if n2 > 0 else 1.0


def point_velocity_at(motion: Motion, X: Pose, p_W: np.ndarray, rate: float) -> np.ndarray:
    """World velocity of the object point ``p_W`` when ``X`` moves along ``motion`` at ``rate``
    (progress per second)."""
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    if motion.type == "rotation":
        pivot = transform_points(X, inverse_transform_points(motion.X_start, motion.pivot_W))
        r = p_W - pivot
        w = d[2] * rate
        return np.array([-w * r[1], w * r[0]])
    r = p_W - np.asarray(X[:2])
    return rate * (d[:2] + d[2] * np.array([-r[1], r[0]]))


def contact_displacement_scale(motion: Motion, contacts: list[np.ndarray]) -> float:
    """Largest distance a contact point (object frame) moves over the whole motion (m)."""
    if not contacts:
        return 0.0
    P0 = transform_points(motion.X_start, np.array(contacts))
    P1 = transform_points(motion.X_end, np.array(contacts))
    return float(np.max(np.hypot(*(P1 - P0).T)))


def finger_point(X: Pose, c: ObjectContact, offset_normal: float) -> np.ndarray:
    """World point ``X * (c.p_O + offset_normal * c.n_O)``."""
    return transform_points(X, c.p_O + offset_normal * c.n_O)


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


def pivot_point(motion: Motion, X: Pose) -> np.ndarray:
    """A rotation's pivot carried with the object from the motion's start pose to ``X``."""
    return transform_points(X, inverse_transform_points(motion.X_start, motion.pivot_W))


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

    The features within ``tol`` (:func:`~hierplan.contact_detection.detect_contact_state`) give the
    points (:func:`~hierplan.contact_detection.environment_contact_points`). A point's mode comes from
    the velocity ``v`` the planned ``motion`` gives it at ``X`` (per unit progress,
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


def advance_pose(motion: Motion, X: Pose, ds: float) -> Pose:
    """``X`` moved by ``ds`` of ``motion``: the planned displacement (translation, prehensile) or
    the planned rotation about the pivot carried with the object from the motion's start pose."""
    X = np.asarray(X, float)
    d = np.asarray(motion.X_end) - np.asarray(motion.X_start)
    if motion.type == "rotation":
        pivot_O = inverse_transform_points(motion.X_start, motion.pivot_W)
        return rotate_pose_about(X, transform_points(X, pivot_O), ds * d[2])
    return X + ds * d


def capped_correction(X: Pose, X_goal: Pose, points_O: list[np.ndarray], cap: float) -> Pose:
    """``X`` moved towards ``X_goal``, scaled down so no point of ``points_O`` moves more than
    ``cap`` metres (``X + a (X_goal - X)``, the angle difference wrapped, ``0 <= a <= 1``)."""
    X = np.asarray(X, float)
    d = np.asarray(X_goal, float) - X
    d[2] = float(wrap_angle(d[2]))
    if not points_O:
        return X + d
    P0 = transform_points(X, np.array(points_O))
    P1 = transform_points(X + d, np.array(points_O))
    worst = float(np.max(np.hypot(*(P1 - P0).T)))
    return X + (min(1.0, cap / worst) if worst > 0 else 1.0) * d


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


def hold_point(X: Pose, c: ObjectContact, rho: float, delta: float) -> np.ndarray:
    """Where a finger holding contact ``c`` with its planned force is commanded:
    ``X * (c_O + rho n_O) + delta f``."""
    return finger_point(X, c, rho) + delta * rotate_vectors(X[2], c.f_O)


def escape_point(p: np.ndarray, object_W: np.ndarray, margin: float) -> np.ndarray:
    """``p`` itself when it lies outside the object inflated by ``margin``, else the nearest
    point just outside across the inflated edge it is closest to (a finger that waited too
    close to the object leaves it along that edge's normal before it goes around).

    >>> sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> escape_point(np.array([1.05, 0.5]), sq, 0.1).round(4).tolist()
    [1.101, 0.5]
    """
    p = np.asarray(p, float)
    Q = inflate_convex(object_W, margin)
    if not point_inside(p, Q, 0.0):
        return p
    e = np.roll(Q, -1, axis=0) - Q
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    d = np.sum((p - Q) * n, axis=1)  # signed distances, all negative inside
    k = int(np.argmax(d))
    return p + (1e-3 - d[k]) * n[k]


def route_around(
    scenario: Scenario,
    params: ControllerParams,
    rho: float,
    a: np.ndarray,
    b: np.ndarray,
    object_W: np.ndarray,
) -> np.ndarray:
    """A finger's :func:`~hierplan.execution.routes.finger_route` from ``a`` to ``b`` around
    the object at ``object_W`` (and the obstacles where possible), ``clearance`` off it."""
    return finger_route(
        a,
        b,
        object_W,
        [o.polygon.vertices for o in scenario.obstacles],
        rho + 0.999 * params.clearance,
        rho + 0.5 * params.clearance,
    )


def arrive_route(
    scenario: Scenario,
    params: ControllerParams,
    rho: float,
    delta: float,
    t: float,
    start: np.ndarray,
    X: Pose,
    c: ObjectContact,
) -> list[TimedPath]:
    """Timed paths of a finger from ``start`` to contact ``c`` of the object at ``X``.

    Around the object (and, where possible, the obstacles) to ``clearance`` off the contact
    along the outward normal at ``finger_speed``, then along the normal to the hold point at
    ``approach_speed``.
    """
    pre = finger_point(X, c, rho + params.clearance)
    V = scenario.object.polygon.at(X)
    out = escape_point(start, V, rho + params.clearance)
    around = route_around(scenario, params, rho, out, pre, V)
    if out is not start:
        around = np.vstack([start, around])
    press = hold_point(X, c, rho, delta)
    return concatenate(
        [
            TimedPath(around, t, params.finger_speed),
            TimedPath(np.array([pre, press]), 0.0, params.approach_speed),
        ]
    )


PARK_STEP = 0.01
"""Distance (m) by which a park point is pushed further out until it is clear of later motion."""
PARK_MAX = 0.5
"""Farthest (m) a park point is pushed; past it the finger parks at ``park_distance``."""


def swept_polygons(
    scenario: Scenario, steps: list[ResolvedStep], margin: float, spacing: float = 0.005
) -> list[list[np.ndarray]]:
    """Per step ``k``, the object's polygons (world, inflated by ``margin``) along every transfer
    after step ``k``, sampled so that no vertex moves more than ``spacing`` between samples.

    A parked finger must stay out of these so the moving object does not run into it.
    """
    poly = scenario.object.polygon
    per_step: list[list[np.ndarray]] = []
    for st in steps:
        samples: list[np.ndarray] = []
        m = st.motion
        if m is not None:
            travel = contact_displacement_scale(m, list(poly.vertices))
            n = max(1, int(np.ceil(travel / spacing)))
            for j in range(n + 1):
                samples.append(inflate_convex(poly.at(m.pose_at(j / n)), margin))
        per_step.append(samples)
    out: list[list[np.ndarray]] = []
    later: list[np.ndarray] = []
    for k in range(len(steps) - 1, -1, -1):
        out.append(list(later))
        later = per_step[k] + later
    return out[::-1]


def is_clear(p: np.ndarray, keep_clear: list[np.ndarray]) -> bool:
    """Whether ``p`` lies outside every polygon of ``keep_clear``."""
    return not any(point_inside(p, q, 0.0) for q in keep_clear)


def clear_point(
    base: np.ndarray, direction: np.ndarray, d0: float, keep_clear: list[np.ndarray]
) -> np.ndarray:
    """``base + d u`` for the smallest ``d = d0 + i PARK_STEP <= PARK_MAX`` outside every polygon
    of ``keep_clear`` (``u`` the unit ``direction``); ``base + d0 u`` if none is."""
    u = np.asarray(direction, float) / float(np.hypot(*direction))
    d = d0
    while d <= PARK_MAX + 1e-12:
        p = base + d * u
        if is_clear(p, keep_clear):
            return p
        d += PARK_STEP
    return base + d0 * u


def leave_route(
    params: ControllerParams,
    rho: float,
    delta: float,
    t: float,
    X: Pose,
    c: ObjectContact,
    keep_clear: list[np.ndarray] = (),
    scenario: Scenario | None = None,
) -> tuple[list[TimedPath], np.ndarray]:
    """Timed paths lifting a finger off contact ``c`` along the normal, and its park point.

    To ``clearance`` at ``approach_speed``, then at ``finger_speed`` to the park point: the first
    point along the normal, from ``park_distance`` out, that lies outside ``keep_clear`` (see
    :func:`swept_polygons`). When the whole normal is swept by the object's later motion (a
    finger under a box that will be tumbled over it) and ``scenario`` is given, the finger parks
    above the object instead, at the first clear point straight up from ``park_distance`` over
    its top, and goes there around the object (:func:`~hierplan.execution.routes.finger_route`).
    """
    here = hold_point(X, c, rho, delta)
    lift = finger_point(X, c, rho + params.clearance)
    park = clear_point(
        finger_point(X, c, rho), rotate_vectors(X[2], c.n_O), params.park_distance, keep_clear
    )
    way = np.array([lift, park])
    if scenario is not None and not is_clear(park, keep_clear):
        V = scenario.object.polygon.at(X)
        over = np.array([float(lift[0]), float(V[:, 1].max())])
        high = clear_point(over, [0.0, 1.0], params.park_distance, keep_clear)
        if is_clear(high, keep_clear):
            park = high
            way = route_around(scenario, params, rho, lift, park, V)
    paths = concatenate(
        [
            TimedPath(np.array([here, lift]), t, params.approach_speed),
            TimedPath(way, 0.0, params.finger_speed),
        ]
    )
    return paths, park


# -------------------------------------------------------------------------- the system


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


class PlanController(LeafSystem):
    """Executes a plan on a :class:`~hierplan.execution.plant.PlanarPlant` (see module doc).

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

    # ---------------------------------------------------------------- transits
    def _arrive_route(
        self, t: float, start: np.ndarray, X: Pose, c: ObjectContact
    ) -> list[TimedPath]:
        return arrive_route(self.scenario, self.params, self.rho, self.delta, t, start, X, c)

    def _leave_route(
        self, t: float, X: Pose, c: ObjectContact, keep_clear: list[np.ndarray] = ()
    ) -> tuple[list[TimedPath], np.ndarray]:
        return leave_route(self.params, self.rho, self.delta, t, X, c, keep_clear, self.scenario)

    def _enter_transit(self, ex: ExecutorState, t: float, X_meas: Pose, phase: int) -> None:
        st = self.steps[ex.step]
        ex.X_hold = X_meas.copy()
        ex.routes = [[] for _ in range(self.num_fingers)]
        t_end = t
        for i, (old, new) in enumerate(zip(ex.contacts, st.fingers, strict=True)):
            if phase == 0 and old is None and new is not None:
                ex.routes[i] = self._arrive_route(t, ex.parks[i], X_meas, new)
            elif phase == 1 and old is not None and new is None:
                ex.routes[i], ex.parks[i] = self._leave_route(t, X_meas, old, self._sweeps[ex.step])
            elif phase == 1 and old is not None and new is not None and not old.same_point(new):
                up, _ = self._leave_route(t, X_meas, old)
                lifted = up[0].waypoints[-1]
                ex.routes[i] = [up[0], *self._arrive_route(up[0].t_end, lifted, X_meas, new)]
            if ex.routes[i]:
                t_end = max(t_end, ex.routes[i][-1].t_end)
        ex.phase = phase
        ex.t_phase_end = t_end + (self.params.settle_time if t_end > t else 0.0)

    def _transit_targets(
        self, ex: ExecutorState, t: float, X_meas: Pose, V_meas: np.ndarray, P_meas: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        st = self.steps[ex.step]
        P = np.zeros((self.num_fingers, 2))
        V = np.zeros((self.num_fingers, 2))
        holders: dict[int, ObjectContact] = {}
        for i in range(self.num_fingers):
            old, new = ex.contacts[i], st.fingers[i]
            if ex.routes[i]:
                path = next((p for p in ex.routes[i] if t < p.t_end), ex.routes[i][-1])
                P[i], V[i] = path.at(t)
                if new is not None and t >= ex.routes[i][-1].t_end:
                    holders[i] = new  # arrived: it presses on its new contact
                continue
            # Until the arriving fingers are in place (phase 0) a finger that stays holds with
            # the previous step's force, which balanced the object without them; from phase 1
            # every finger of the step holds with the step's force.
            c = new if ex.phase == 1 and new is not None else old
            if c is None:
                P[i] = ex.parks[i]
            else:
                P[i] = self._hold_point(ex.X_hold, c)
                holders[i] = c
        if holders:
            e_th = float(wrap_angle(ex.X_hold[2] - X_meas[2]))
            env = environment_contacts(
                self.scenario,
                X_meas,
                None,
                self.params.contact_detection,
                0.0,
                self.params.environment_friction_margin,
                state=self._contact_state(X_meas),
            )
            if env:
                p_E = np.mean([c.p_W for c in env], axis=0)
                W_des = self._tilt_wrench(ex, X_meas, V_meas, p_E, e_th, 0.0, None)
            else:
                W_des = self._pose_wrench(ex, X_meas, V_meas, ex.X_hold, np.zeros(3))
            self._apply_forces(X_meas, V_meas, P_meas, holders, env, W_des, P, V)
        return P, V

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
        ex.integral = np.array(
            [0.0, 0.0, float(np.clip(ex.integral[2] + pr.control_period * e_th, -lim, lim))]
        )
        alpha = pr.pose_kp * e_th + pr.pose_kd * (omega_ref - V[2]) + pr.pose_ki * ex.integral[2]
        r = np.asarray(X[:2]) - p_E
        a = alpha * np.array([-r[1], r[0]])
        if slide is not None:
            u, e_s, v_ref = slide
            a = a + (pr.pose_kp * e_s + pr.pose_kd * (v_ref - float(V[:2] @ u))) * u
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

    # --------------------------------------------------------------- transfers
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
            squeeze = grasp_squeeze(X_cmd, list(st.fingers), pr.squeeze)
            for i, c in on.items():
                V[i] = point_velocity_at(m, X_meas, finger_point(X_meas, c, 0.0), rate)
                P[i] = self._hold_point(X_cmd, c) + self.delta * squeeze[i]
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
                slide = (d[:2] / L, (s_cmd - s_now) * L, rate * L) if L > 0 else None
            W_des = self._tilt_wrench(ex, X_meas, V_meas, p_E, e_th, rate * d[2], slide)
        else:
            X_ref = m.pose_at(s_cmd)
            v_ref = point_velocity_at(m, X_ref, np.asarray(X_ref[:2], float), rate)
            V_ref = np.array([v_ref[0], v_ref[1], rate * d[2]])
            W_des = self._pose_wrench(ex, X_meas, V_meas, X_ref, V_ref)
        self._apply_forces(X_meas, V_meas, P_meas, on, env, W_des, P, V)
        return P, V, s_ref, s_meas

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


def default_finger_parks(
    scenario: Scenario, params: ControllerParams, keep_clear: list[np.ndarray] = ()
) -> np.ndarray:
    """Starting finger positions: in a row above the object's start pose, clear of its motion.

    ``p_i = (x_0 + (i - (n - 1) / 2) w, y_top + d)`` with ``w`` the object's width over the
    number of fingers, ``y_top`` the top of the object at the start pose and ``d`` the smallest
    distance from ``park_distance`` on (:func:`clear_point`) that keeps every finger outside
    ``keep_clear``.
    """
    V = scenario.object.polygon.at(scenario.X_WO_start)
    n = scenario.robot.fingers
    width = float(V[:, 0].max() - V[:, 0].min())
    x0 = float(np.mean([V[:, 0].max(), V[:, 0].min()]))
    top = float(V[:, 1].max())
    base = [np.array([x0 + (i - (n - 1) / 2) * width / max(n, 1), top]) for i in range(n)]
    d = max(
        float(clear_point(b, [0.0, 1.0], params.park_distance, keep_clear)[1] - top) for b in base
    )
    return np.array([b + [0.0, d] for b in base])


__all__ = [
    "ControllerParams",
    "ExecutorState",
    "ObjectContact",
    "PlanController",
    "ResolvedStep",
    "environment_contacts",
    "pivot_point",
    "arrive_route",
    "hold_point",
    "clear_point",
    "leave_route",
    "swept_polygons",
    "default_finger_parks",
    "motion_progress",
    "resolve_plan",
]
