"""What the family draws from: the ranges a person would write, the margins of the feasibility
conditions, and the rounding of typed numbers.

Every drawn quantity is a multiple of its range's ``step`` (lengths of the scene to 1 mm, box
sides to 0.2 mm so that half-sides are whole tenths of a millimetre, masses and frictions to
0.01), drawn uniformly among those multiples inside the range: the file then holds short
decimals such as ``0.0435``, exactly as typed. Sums of such numbers (a box's height above a
table, a goal beyond a block) are rounded to 0.1 mm again, which changes nothing but the last
bit of a float, so contacts stay exact. Angles (tipped and rolled goals) and the vertices of
regular polygons keep full precision.

Margins (``docs/family.md``):

- :data:`FRICTION_MARGIN` = 1.25: a condition that needs friction holds with the friction
  divided by 1.25 where more friction helps (robot friction, the table's under a pivot) and
  multiplied by 1.25 where it hurts (a shelf being dragged over, a box pushed over a table).
- :data:`FORCE_MARGIN` = 3: ``max_force`` is at least three times the largest finger force a
  condition needs and three times the weight, rounded up to 0.5 N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81
"""m/s^2, the scenarios' ``gravity``."""
FINGERS = 2
FRICTION_MARGIN = 1.25
FORCE_MARGIN = 3.0
MAX_FORCE_STEP = 0.5
"""N: ``max_force`` is rounded up to a multiple of this."""
FINGER_RADIUS = 0.01
"""m, the finger disc of the planner's accessibility test
(``hierplan.planners.robot_contact.accessibility.FINGER_RADIUS``, equal by a test)."""
FINGER_GAP = 0.03
"""m, the least free gap beside a box side that a finger must reach (a finger disc is 2 cm)."""
TABLE_THICKNESS = 0.05
BOARD_THICKNESS = 0.02
"""m, shelf boards and back walls."""


@dataclass(frozen=True)
class Range:
    """A closed interval of multiples of ``step``.

    Attributes:
        low: the least value.
        high: the largest value.
        step: drawn values are whole multiples of it.
        unit: for documentation.
    """

    low: float
    high: float
    step: float
    unit: str = ""

    def draw(
        self, rng: np.random.Generator, low: float | None = None, high: float | None = None
    ) -> float:
        """A uniform multiple of ``step`` in the range, narrowed to ``[low, high]`` if given.

        Raises:
            ValueError: when the narrowed range holds no multiple of ``step``.

        >>> Range(0.3, 0.8, 0.01).draw(np.random.default_rng(0), low=0.795)
        0.8
        """
        lo = self.low if low is None else max(self.low, low)
        hi = self.high if high is None else min(self.high, high)
        k_lo = math.ceil(lo / self.step - 1e-9)
        k_hi = math.floor(hi / self.step + 1e-9)
        if k_lo > k_hi:
            raise ValueError(f"no multiple of {self.step:g} in [{lo:g}, {hi:g}]")
        return rounded(int(rng.integers(k_lo, k_hi + 1)) * self.step, self.step)

    def __contains__(self, value: object) -> bool:
        if not isinstance(value, int | float):
            return False
        return self.low - 1e-12 <= value <= self.high + 1e-12


def decimals(step: float) -> int:
    """Decimal places of ``step`` (``0.0002`` -> 4)."""
    return max(0, -math.floor(math.log10(step) + 1e-9))


def rounded(value: float, step: float = 1e-4) -> float:
    """``value`` rounded to the decimal places of ``step`` (0.1 mm by default), never ``-0.0``.

    >>> rounded(0.1 + 0.2), rounded(-1e-17)
    (0.3, 0.0)
    """
    return round(value, decimals(step)) + 0.0


def max_force_for(weight: float, *needed: float) -> float:
    """``max_force``: :data:`FORCE_MARGIN` times the weight or the largest needed finger force,
    whichever is larger, rounded up to :data:`MAX_FORCE_STEP`.

    >>> max_force_for(1.0 * GRAVITY, 4.0), max_force_for(1.0 * GRAVITY, 12.0)
    (29.5, 36.0)
    """
    f = FORCE_MARGIN * max(weight, *needed)
    return rounded(math.ceil(f / MAX_FORCE_STEP - 1e-9) * MAX_FORCE_STEP, 0.1)


# ------------------------------------------------------------------------ the ranges

SIDE = Range(0.06, 0.14, 0.0002, "m")
"""A box side (width or height); also the circumscribed diameter of a regular polygon."""
MASS = Range(0.2, 1.5, 0.01, "kg")
TABLE_FRICTION = Range(0.3, 0.8, 0.01)
"""Tables, steps and blocks."""
SHELF_FRICTION = Range(0.15, 0.3, 0.01)
"""Shelf boards, their back walls and upper boards (slippery)."""
ROBOT_FRICTION = Range(0.8, 1.0, 0.01)
TABLE_MARGIN = Range(0.05, 0.20, 0.001, "m")
"""How far a table reaches beyond the start's and the goal's footprints."""
SLIDE_DISTANCE = Range(0.10, 0.40, 0.001, "m")
TIP_HEIGHT = Range(0.08, 0.14, 0.0002, "m")
"""The height of a box to tip; its width is drawn from SIDE so that height / width lies in
TIP_ASPECT (taller than wide, but not so tall that lowering it onto its side needs more table
friction than the range gives)."""
TIP_ASPECT = (1.1, 1.6)
POLYGON_SIDES = (3, 4, 5, 6)
STEP_HEIGHT = Range(0.01, 0.03, 0.001, "m")
STEP_EXTRA = Range(0.02, 0.15, 0.001, "m")
"""Step width minus box width."""
GAP = Range(0.03, 0.15, 0.001, "m")
"""A box's side to the nearest block or step (at least FINGER_GAP)."""
BLOCK_COUNT = (1, 3)
BLOCK_HEIGHT = Range(0.01, 0.03, 0.001, "m")
BLOCK_WIDTH = Range(0.02, 0.08, 0.001, "m")
BLOCK_SPACING_EXTRA = Range(0.06, 0.15, 0.001, "m")
"""Gap between two blocks minus the box width: the box fits between with a finger each side."""
SHELF_HEIGHT = Range(0.15, 0.35, 0.001, "m")
"""Top of the shelf board."""
SHELF_BOX_WIDTH = Range(0.08, 0.14, 0.0002, "m")
"""Shelf boxes are no taller than wide (height from SIDE up to the width)."""
SHELF_VARIANTS = ("open", "wall", "cubby")
SHELF_BACK = Range(0.02, 0.08, 0.001, "m")
"""Open board: how far it reaches behind the box."""
SHELF_FRONT = Range(-0.02, 0.05, 0.001, "m")
"""How far the board reaches beyond the box's front side (negative: the box overhangs)."""
UPPER_GAP = Range(0.005, 0.015, 0.001, "m")
"""Cubby: box top to the upper board, narrower than a finger disc."""
UPPER_COVER = Range(0.15, 0.40, 0.01)
"""Cubby: the fraction of the box's top under the upper board."""
SHELF_TABLE_GAP = Range(0.10, 0.25, 0.001, "m")
SHELF_TABLE_DROP = Range(0.05, 0.35, 0.001, "m")
"""Shelf board top minus table top (the table top is at y >= 0)."""
SHELF_TABLE_EXTRA = Range(0.20, 0.40, 0.001, "m")
"""Table length minus box width."""

PARAMETER_RANGES: dict[str, Range] = {
    "width": SIDE,
    "height": SIDE,
    "size": SIDE,
    "mass": MASS,
    "table_friction": TABLE_FRICTION,
    "shelf_friction": SHELF_FRICTION,
    "robot_friction": ROBOT_FRICTION,
    "distance": SLIDE_DISTANCE,
    "step_height": STEP_HEIGHT,
    "step_extra": STEP_EXTRA,
    "gap": GAP,
    "shelf_height": SHELF_HEIGHT,
    "upper_gap": UPPER_GAP,
    "upper_cover": UPPER_COVER,
    "back": SHELF_BACK,
    "front": SHELF_FRONT,
    "table_gap": SHELF_TABLE_GAP,
    "table_drop": SHELF_TABLE_DROP,
    "margin_start": TABLE_MARGIN,
    "margin_goal": TABLE_MARGIN,
}
"""The range of every scalar parameter a task records under that name (tests check them)."""
