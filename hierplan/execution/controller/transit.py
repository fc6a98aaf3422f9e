"""Transits (paper §IV-D): fingers added, removed or moved while the object stays at ``X_k``.

The paper executes transits by pure position control; here the fingers that stay on the object
hold it by the wrench feedback of :mod:`~hierplan.execution.controller.feedback` meanwhile.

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

The travelling fingers' timed paths (:func:`arrive_route`, :func:`leave_route`; around the
object by :func:`~hierplan.execution.routes.finger_route`), the park points clear of the object's
later motion (:func:`swept_polygons`, :func:`clear_point`), the fingers' starting positions
(:func:`default_finger_parks`), and :class:`TransitControl`, the system's transit phases.
"""

from __future__ import annotations

import numpy as np

from hierplan.execution.controller.feedback import WrenchFeedback, environment_contacts
from hierplan.execution.controller.kinematics import contact_displacement_scale
from hierplan.execution.controller.params import ControllerParams
from hierplan.execution.controller.state import ExecutorState
from hierplan.execution.controller.steps import (
    ObjectContact,
    ResolvedStep,
    finger_point,
    hold_point,
)
from hierplan.execution.routes import (
    TimedPath,
    concatenate,
    finger_route,
    inflate_convex,
    point_inside,
)
from hierplan.geometry import Pose, rotate_vectors, wrap_angle
from hierplan.scenario import Scenario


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


class TransitControl(WrenchFeedback):
    """The transits of :class:`~hierplan.execution.controller.system.PlanController` (module
    doc): each transit's two phases, their finger routes, and the targets of every finger while
    they run.

    A mixin of the system: it reads the attributes that the system's ``__init__`` sets, the
    ones declared here and in :class:`~hierplan.execution.controller.feedback.WrenchFeedback`.
    """

    steps: list[ResolvedStep]
    num_fingers: int
    _sweeps: list[list[np.ndarray]]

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
