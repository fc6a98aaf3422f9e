"""The quality of a plan: how far it moves the object and the fingers, in how many steps.

A valid plan can still make detours (slide a box away from its goal to tip it over a far
corner, lift a triangle into the air to turn it). These measures, computed from the plan's
steps alone, let a search, a benchmark and a user compare plans:

- **object travel** ``L_O``: the sum over transfers of the translation of the object frame's
  origin plus the arc length of its rotation at the circumradius ``R`` (the largest distance of
  a vertex from the centre of mass): ``|p_k - p_{k-1}| + R |theta_k - theta_{k-1}|``. A
  rotation about a pivot moves the centre on an arc; its translation is the chord, and the
  measure counts that chord plus ``R |dtheta|``.
- **straight measure** ``L_*`` of the task: ``|p_goal - p_start| + R |wrap(theta_goal -
  theta_start)|``, the same measure of a single straight motion; the **detour ratio** is
  ``L_O / L_*`` (1 for a plan that moves straight; a pivot costs its chord as well as its arc,
  so a tip or roll has a ratio near 1 to 1.5).
- **finger travel** ``L_F``: per finger, the straight distance between the world points of its
  consecutive contacts (carried along by a transfer, or moved by a transit to a new contact):
  a lower bound of the route a finger takes, without the first approach.
- **steps** (start included) and **contact states** passed through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hierplan.plan_file import Plan
    from hierplan.scenario import Scenario


@dataclass(frozen=True)
class PlanQuality:
    """The measures of the module docstring.

    Attributes:
        object_travel_m: ``L_O``, m.
        straight_m: ``L_*``, m.
        detour_ratio: ``L_O / L_*`` (``inf`` when the object must not move but does, 1 when
            neither moves).
        finger_travel_m: ``L_F``, m.
        steps: steps of the plan, the start included.
        transfers: steps that move the object.
        contact_states: distinct consecutive contact states passed through.
    """

    object_travel_m: float
    straight_m: float
    detour_ratio: float
    finger_travel_m: float
    steps: int
    transfers: int
    contact_states: int

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``quality`` record."""
        return {
            "object_travel_m": self.object_travel_m,
            "straight_m": self.straight_m,
            "detour_ratio": self.detour_ratio if math.isfinite(self.detour_ratio) else None,
            "finger_travel_m": self.finger_travel_m,
            "steps": self.steps,
            "transfers": self.transfers,
            "contact_states": self.contact_states,
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> PlanQuality:
        """The record :meth:`to_dict` wrote (a ``null`` ratio is ``inf``)."""
        ratio = d["detour_ratio"]
        return PlanQuality(**{**d, "detour_ratio": math.inf if ratio is None else ratio})

    def summary(self) -> str:
        """One line for the terminal.

        >>> PlanQuality(0.6, 0.5, 1.2, 0.3, 9, 4, 3).summary()
        'quality: object travel 0.600 m (1.20x the straight 0.500 m), finger travel 0.300 m, 9 steps, 3 contact states'
        """  # noqa: E501
        return (
            f"quality: object travel {self.object_travel_m:.3f} m ({self.detour_ratio:.2f}x the "
            f"straight {self.straight_m:.3f} m), finger travel {self.finger_travel_m:.3f} m, "
            f"{self.steps} steps, {self.contact_states} contact states"
        )


def pose_measure(A: Any, B: Any, radius: float, wrap: bool = True) -> float:
    """``|p_B - p_A| + radius |theta_B - theta_A|``, the angle difference wrapped to
    ``[-pi, pi]`` with ``wrap`` (a task's straight measure) and not without (a plan's step,
    whose angles are continuous: a turn of 3 pi / 2 travels 3 pi / 2).

    >>> round(pose_measure((0, 0, 0), (3, 4, math.pi / 2), 2.0), 6)
    8.141593
    >>> round(pose_measure((0, 0, 0), (0, 0, 1.5 * math.pi), 1.0), 6), round(
    ...     pose_measure((0, 0, 0), (0, 0, 1.5 * math.pi), 1.0, wrap=False), 6)
    (1.570796, 4.712389)
    """
    dth = float(B[2]) - float(A[2])
    if wrap:
        dth = math.remainder(dth, 2.0 * math.pi)
    return math.hypot(float(B[0]) - float(A[0]), float(B[1]) - float(A[1])) + radius * abs(dth)


def plan_quality(scenario: Scenario, plan: Plan) -> PlanQuality | None:
    """The quality of ``plan`` (a plan file object) for ``scenario``; ``None`` without steps."""
    if not plan.steps:
        return None
    R = float(scenario.object.polygon.radius)
    travel = 0.0
    transfers = 0
    prev = plan.steps[0].X_WO
    for step in plan.steps[1:]:
        if step.kind == "transfer":
            travel += pose_measure(prev, step.X_WO, R, wrap=False)
            transfers += 1
        prev = step.X_WO
    straight = pose_measure(scenario.start, scenario.goal, R)
    if straight > 1e-12:
        ratio = travel / straight
    else:
        ratio = 1.0 if travel <= 1e-12 else math.inf
    n = max((len(s.fingers) for s in plan.steps), default=0)
    fingers = 0.0
    for i in range(n):
        last = None
        for step in plan.steps:
            f = step.fingers[i] if i < len(step.fingers) else None
            if f is None:
                continue
            if last is not None:
                fingers += math.hypot(f.p_W[0] - last[0], f.p_W[1] - last[1])
            last = f.p_W
    states = [s.contact_state for s in plan.steps]
    distinct = 1 + sum(a != b for a, b in zip(states[:-1], states[1:], strict=True))
    return PlanQuality(travel, straight, ratio, fingers, len(plan.steps), transfers, distinct)
