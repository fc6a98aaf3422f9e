"""Watching an execution: is the object still where the plan wants it, or lost?

Pure functions and a small stateful watcher over sampled poses (no Drake), used by
:func:`hierplan.execution.simulate.simulate` to end a run early when the object is lost and by
replanning to decide when the world has departed from the plan.

* :func:`scene_box`: the scene's bounds, the obstacles' bounding box together with the start and
  goal poses, padded by ``pad``. An object whose centre leaves it is lost.
* :func:`plan_deviation`: how far a pose lies from the motion of a plan step (the planned
  poses along it, sampled), in distance and in angle.
* :class:`LostObjectWatch`: the run is lost when the object leaves the scene's box, falls below
  every obstacle, or stays off the plan (deviation beyond a distance or an angle from the motion
  of the current step and of every later one) for longer than a set time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hierplan.execution.plan_reader import Plan, PlanStep
from hierplan.geometry import rotate_pose_about, wrap_angle
from hierplan.scenario import Scenario

MOTION_SAMPLES = 16
"""Poses sampled along a step's motion by :func:`plan_deviation`."""


def scene_box(scenario: Scenario, pad: float) -> np.ndarray:
    """``[xmin, ymin, xmax, ymax]`` of the obstacles and the start and goal positions, grown
    by ``pad`` on every side.

    >>> from hierplan.problem import load_scenario
    >>> b = scene_box(load_scenario("models/tumble.yaml"), 0.0)
    >>> bool(b[0] < b[2] and b[1] < b[3])
    True
    """
    boxes = scenario.obstacle_bounds.boxes
    pts = np.array([scenario.start[:2], scenario.goal[:2]], dtype=float)
    lo = np.minimum(boxes[:, :2].min(axis=0), pts.min(axis=0)) if len(boxes) else pts.min(axis=0)
    hi = np.maximum(boxes[:, 2:].max(axis=0), pts.max(axis=0)) if len(boxes) else pts.max(axis=0)
    return np.concatenate([lo - pad, hi + pad])


def step_poses(plan: Plan, k: int, samples: int = MOTION_SAMPLES) -> np.ndarray:
    """``(m, 3)`` planned poses of step ``k``: along its motion from the previous step's pose
    (transfers; a rotation turns about its pivot), else the step's pose alone."""
    st: PlanStep = plan.steps[k]
    if k == 0 or st.kind != "transfer" or st.motion is None:
        return np.asarray(st.X_WO, dtype=float).reshape(1, 3)
    X0 = np.asarray(plan.steps[k - 1].X_WO, dtype=float)
    X1 = np.asarray(st.X_WO, dtype=float)
    s = np.linspace(0.0, 1.0, samples)
    if st.motion.type == "rotation" and st.motion.pivot_W is not None:
        return np.array(
            [rotate_pose_about(X0, st.motion.pivot_W, si * (X1[2] - X0[2])) for si in s]
        )
    return (1.0 - s)[:, None] * X0 + s[:, None] * X1


def plan_deviation(plan: Plan, k: int, X_WO: np.ndarray) -> tuple[float, float]:
    """``(distance m, angle rad)`` of pose ``X_WO`` from the planned poses of step ``k``: of
    the sampled planned pose nearest in ``distance + r |angle|`` (``r`` = 0.1 m), its position
    distance and absolute angle difference.

    >>> from hierplan.execution.plan_reader import PlanStep
    >>> st = PlanStep("start", np.array([0.0, 0.1, 0.0]), 0, (), (), None)
    >>> p = Plan("x", "success", None, {}, {}, (frozenset(),), (st,))
    >>> [round(v, 6) for v in plan_deviation(p, 0, np.array([0.03, 0.14, 0.5]))]
    [0.05, 0.5]
    """
    P = step_poses(plan, min(max(k, 0), len(plan.steps) - 1))
    X = np.asarray(X_WO, dtype=float)
    d = np.hypot(P[:, 0] - X[0], P[:, 1] - X[1])
    a = np.abs(np.array([wrap_angle(X[2] - th) for th in P[:, 2]], dtype=float))
    i = int(np.argmin(d + 0.1 * a))
    return float(d[i]), float(a[i])


@dataclass
class LostObjectWatch:
    """Decides, sample by sample, whether the object is lost (see module doc).

    Attributes:
        box: the scene's bounds ``[xmin, ymin, xmax, ymax]`` the centre must stay inside.
        floor: the lowest point of every obstacle; a centre below it has fallen past them all.
        off_distance: a pose farther than this from the current step's motion is off the plan (m).
        off_angle: ... or turned by more than this from it (rad).
        off_time: the run is lost after this long off the plan without coming back (s).
    """

    box: np.ndarray
    floor: float
    off_distance: float
    off_angle: float
    off_time: float
    _off_since: float | None = None

    @classmethod
    def for_scenario(
        cls, scenario: Scenario, off_distance: float, off_angle: float, off_time: float
    ) -> LostObjectWatch:
        r = float(scenario.object.polygon.radius)
        boxes = scenario.obstacle_bounds.boxes
        floor = float(boxes[:, 1].min()) if len(boxes) else -math.inf
        return cls(scene_box(scenario, max(0.1, 2.0 * r)), floor, off_distance, off_angle, off_time)

    def lost(self, t: float, X_WO: np.ndarray, plan: Plan, k: int) -> str:
        """Why the object is lost at time ``t`` in pose ``X_WO`` during step ``k``, or ``""``."""
        x, y = float(X_WO[0]), float(X_WO[1])
        if y < self.floor:
            return f"the object fell below every obstacle (y = {y:.3f} m at t = {t:.2f} s)"
        b = self.box
        if not (b[0] <= x <= b[2] and b[1] <= y <= b[3]):
            return f"the object left the scene's bounds at ({x:.3f}, {y:.3f}) m, t = {t:.2f} s"
        # Off the plan: away from the motion of the step being executed and of every later one
        # (an object that runs ahead of the plan, as a roll falling onto its next face, is not
        # lost).
        dev = [plan_deviation(plan, j, X_WO) for j in range(max(k, 0), len(plan.steps))]
        dist, ang = min(dev, key=lambda da: da[0] + 0.1 * da[1]) if dev else (0.0, 0.0)
        if dist <= self.off_distance and ang <= self.off_angle:
            self._off_since = None
            return ""
        if self._off_since is None:
            self._off_since = t
        if t - self._off_since >= self.off_time:
            return (
                f"the object stayed off the plan (step {k}: {dist * 1000:.0f} mm, "
                f"{math.degrees(ang):.0f} deg from its motion) from t = {self._off_since:.2f} s "
                f"to {t:.2f} s"
            )
        return ""
