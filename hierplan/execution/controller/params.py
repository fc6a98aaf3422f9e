"""Settings of the plan-execution controller (paper §IV-D): :class:`ControllerParams`.

The speeds that time a plan's transfers and transits, the gains of the wrench feedback on the
object's pose and the margins of its force QP (:mod:`~hierplan.execution.controller.feedback`),
the distances of finger transits and parking (:mod:`~hierplan.execution.controller.transit`),
the tolerances and timeouts that end a transfer, and ``transfer_control``, which executes
translations and rotations by the wrench feedback or by the paper's rule
``dr_i = sign(dc_i . f_i) delta f_i`` alone (:mod:`~hierplan.execution.controller.transfer`).

``delta`` defaults to ``1 / finger_kp`` so that a finger at rest on a rigid object applies its
planned force.
"""

from __future__ import annotations

from dataclasses import dataclass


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
        squeeze: smallest internal force (N) added along the line between two grasping
            fingers in prehensile moves, for friction margin (no net wrench).
        squeeze_safety: a grasp's squeeze brings every planned finger force within
            ``1 / squeeze_safety`` of its friction cone, up to half ``max_force``
            (``TransferControl._squeeze_of`` in :mod:`~hierplan.execution.controller.transfer`):
            the grasp then holds an object heavier than the model on fingers with less friction
            (2.0: 20 % more mass on 30 % less friction, with room to spare); 0: ``squeeze`` only.
        pose_kp: stiffness of the pose feedback (1/s^2; times mass or inertia: a wrench).
        pose_kd: its damping (1/s).
        pose_ki: its integral gain on the tilt (1/s^3).
        tilt_integral_limit: bound of the tilt integral (rad s).
        slide_integral_limit: bound of the integral of a slide's progress error (m s): a slide
            that stalls (more friction than the model's) is pushed harder, by up to
            ``pose_ki slide_integral_limit`` times the mass.
        tilt_hold: a translation waits (no progress, environment sticking) while the object is
            turned by more than this from the plan (rad).
        finger_friction_margin: fingers' forces are kept in this fraction of their friction
            cones.
        environment_friction_margin: sticking environment contacts are held to this fraction
            of their friction coefficient in the wrench QP (0.5: a pivot then holds on a
            surface with 30 % less friction than the model's, at 0.8 the QP's forces leaned on
            the model's friction and the pivot slid away there; ``docs/execution.md``).
        min_normal_force: smallest normal force of a finger on the object (N).
        force_limit_fraction: finger forces are at most this fraction of ``max_force``.
        force_reference_weight: weight of the pull of each finger towards its planned force
            in the wrench QP (per N^2, against squared wrench errors in N).
        support_fraction: in the wrench QP the environment contacts should carry at least
            this fraction of the object's (model) weight in normal force (a soft target), so
            that an object lighter than the model is not lifted off its supports.
        support_weight: weight of that target's squared shortfall (per N^2).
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
        transfer_control: ``wrench`` (the pose feedback of
            :mod:`~hierplan.execution.controller.feedback`) or ``paper``: translations and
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
    squeeze_safety: float = 2.0
    pose_kp: float = 450.0
    pose_kd: float = 37.0
    pose_ki: float = 1000.0
    tilt_integral_limit: float = 0.05
    slide_integral_limit: float = 0.01
    tilt_hold: float = 0.1
    finger_friction_margin: float = 0.9
    environment_friction_margin: float = 0.5
    min_normal_force: float = 0.2
    force_limit_fraction: float = 0.95
    force_reference_weight: float = 0.05
    support_fraction: float = 0.3
    support_weight: float = 0.5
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
        for name in (
            "pose_kd", "pose_ki", "tilt_integral_limit", "slide_integral_limit", "min_normal_force",
            "squeeze_safety",
        ):  # fmt: skip
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in (
            "finger_friction_margin",
            "environment_friction_margin",
            "force_limit_fraction",
        ):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in (0, 1], got {getattr(self, name)!r}")
