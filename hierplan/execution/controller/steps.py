"""A plan resolved for execution (paper §IV-D): contacts in the object frame, timed transfers.

:func:`resolve_plan` checks a parsed plan (:mod:`hierplan.execution.plan_reader`) against the
scenario and expresses each step's finger contacts in the object frame (:class:`ObjectContact`;
a written point must match its ``edge``/``s`` within :data:`POINT_TOLERANCE`). Each transfer
gets its motion, its planned duration ``T_k = max(|dp| / translation_speed, |dtheta| /
rotation_speed)``, the sign ``sign(dc_i . f_i)`` of the paper's rule per finger and the largest
distance a contact travels (:class:`ResolvedStep`). :func:`finger_point` and :func:`hold_point`
place a finger on its contact at a pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hierplan.execution.controller.kinematics import contact_displacement_scale
from hierplan.execution.controller.params import ControllerParams
from hierplan.execution.plan_reader import FingerContact, Plan, PlanStep
from hierplan.geometry import Pose, rotate_vectors, transform_points, wrap_angle
from hierplan.motion import Motion
from hierplan.plan_file import PlanFileError
from hierplan.scenario import Scenario

POINT_TOLERANCE = 2e-3
"""How far (m) a step's written finger point may be from its ``edge``/``s`` point."""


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


# ------------------------------------------------------------------ fingers on their contacts


def finger_point(X: Pose, c: ObjectContact, offset_normal: float) -> np.ndarray:
    """World point ``X * (c.p_O + offset_normal * c.n_O)``."""
    return transform_points(X, c.p_O + offset_normal * c.n_O)


def hold_point(X: Pose, c: ObjectContact, rho: float, delta: float) -> np.ndarray:
    """Where a finger holding contact ``c`` with its planned force is commanded:
    ``X * (c_O + rho n_O) + delta f``."""
    return finger_point(X, c, rho) + delta * rotate_vectors(X[2], c.f_O)
