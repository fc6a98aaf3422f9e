"""One builder per kind of everyday task: it draws the parameters from the ranges of
:mod:`hierplan.family.ranges` and lays out the scene, with the conditions that make the task
feasible by construction (:mod:`hierplan.family.physics`; ``M`` = 1.25 the friction margin,
``K`` = 3 the force margin, ``r`` = 1 cm the finger disc).

Every box stands on a table whose top is at ``y = 0`` (the shelf's box on a board), start at
``x = 0``, and the scene is laid out moving right, then mirrored with probability 1/2. Boxes'
start and goal heights are half-sides above the surface (exact); ``max_force`` is
``K max(m g, largest needed finger force)`` rounded up to 0.5 N, so it is at least three times
the weight.

Kinds and their conditions (each must hold, ``needed <= available``):

- ``slide`` (non-prehensile): a box pushed along the table by a distance, same orientation,
  nothing in between. ``push_force``: ``K M mu_e m g <= max_force``. ``push_no_tip``:
  ``M mu_e h <= w`` (the height is drawn below ``w / (M mu_e)``).
- ``tip`` (non-prehensile): a box, height / width in ``TIP_ASPECT``, tipped by -90 deg about its
  bottom-right corner (or +90 deg about the bottom-left one) onto its side. ``taller_than_wide``:
  ``w <= h``. ``tip_start_friction``: ``M w / (2 h) <= mu_e``. ``pivot_friction``: ``M`` times
  the least table friction with which one finger turns it through the whole arc is ``<= mu_e``
  (the table friction is drawn above it). ``pivot_force``: ``K`` times that finger force
  ``<= max_force``. ``pivot_clear``: no vertex dips below the table on the way.
- ``roll`` (non-prehensile): a regular n-gon (n = 3..6, circumscribed diameter in SIDE) resting on
  a face, rolled over its leading bottom vertex by 2 pi / n onto the next face (the centre moves
  one side length). ``pivot_friction``, ``pivot_force``, ``pivot_clear`` as for ``tip``.
- ``step_up`` (prehensile): a box beside a step 1-3 cm high, at least 2 cm wider than the box; the
  goal on the step. ``grasp_force``: ``K (m g / 2) sqrt(1 + (M / mu_r)^2) <= max_force``.
  ``finger_gap``: the gap box-step is at least ``FINGER_GAP`` (3 cm: a finger reaches the side).
  ``step_holds``: ``w + 2 cm <=`` step width.
- ``carry`` (prehensile): a box carried past 1-3 blocks 1-3 cm high to the table beyond them.
  ``grasp_force``; ``finger_gap`` (box to first block, last block to goal); ``between_blocks``:
  ``w + 2 FINGER_GAP <=`` every gap between two blocks (the box fits between them).
- ``shelf`` (prehensile): a box (no taller than wide) on a slippery board, onto a separate table.
  Variants: ``open`` (a bare board reaching behind the box: it can be grasped at once), ``wall``
  (its back side against a back wall) and ``cubby`` (also under an upper board that covers 15-40%
  of its top with a gap of 5-15 mm, narrower than a finger). ``grasp_force`` always. With a wall
  it is first dragged out by a finger on the top, pressing and pulling (paper Fig. 10):
  ``drag_grip``: ``M mu_s < mu_r / M``; ``drag_force``: ``K`` times the drag force
  ``<= max_force``; ``drag_no_tip``: the board's reaction within ``a / M`` of the centre;
  ``finger_on_top``: the finger disc, 5 mm clear of the wall or upper board, fits on the top;
  ``board_after_drag``: dragged out by ``FINGER_GAP`` (``cubby``: past the upper board's end, at
  least that), its centre is still 1 cm inside the board.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hierplan.family.physics import (
    Condition,
    drag_out,
    grasp_force,
    pivot_requirement,
    push_force,
)
from hierplan.family.ranges import (
    BLOCK_COUNT,
    BLOCK_HEIGHT,
    BLOCK_SPACING_EXTRA,
    BLOCK_WIDTH,
    BOARD_THICKNESS,
    FINGER_GAP,
    FINGER_RADIUS,
    FORCE_MARGIN,
    FRICTION_MARGIN,
    GAP,
    GRAVITY,
    MASS,
    POLYGON_SIDES,
    ROBOT_FRICTION,
    SHELF_BACK,
    SHELF_BOX_WIDTH,
    SHELF_FRICTION,
    SHELF_FRONT,
    SHELF_HEIGHT,
    SHELF_TABLE_DROP,
    SHELF_TABLE_EXTRA,
    SHELF_TABLE_GAP,
    SHELF_VARIANTS,
    SIDE,
    SLIDE_DISTANCE,
    STEP_EXTRA,
    STEP_HEIGHT,
    TABLE_FRICTION,
    TABLE_MARGIN,
    TABLE_THICKNESS,
    TIP_ASPECT,
    TIP_HEIGHT,
    UPPER_COVER,
    UPPER_GAP,
    Range,
    max_force_for,
    rounded,
)
from hierplan.family.scene import Block, Scene, Vertex

M = FRICTION_MARGIN
K = FORCE_MARGIN
g = GRAVITY


@dataclass(frozen=True)
class Draft:
    """One draw of a kind's builder, before the generator accepts it.

    Attributes:
        scene: the scene, already mirrored for a task that moves left.
        description: the scenario's description.
        params: the drawn parameters (JSON values), for ``family.json``.
        conditions: the by-construction conditions, evaluated on the draw.
    """

    scene: Scene
    description: str
    params: dict[str, Any]
    conditions: tuple[Condition, ...] = field(default=())


def _half(side: float) -> float:
    return rounded(side / 2)


def _box(a: float, b: float) -> tuple[Vertex, ...]:
    return ((-a, -b), (a, -b), (a, b), (-a, b))


def _table(x0: float, x1: float, friction: float, top: float = 0.0) -> Block:
    return Block("table", rounded(x0), rounded(x1), rounded(top - TABLE_THICKNESS), top, friction)


def _direction(rng: np.random.Generator) -> str:
    return "right" if int(rng.integers(2)) == 0 else "left"


def _oriented(scene: Scene, direction: str) -> Scene:
    return scene if direction == "right" else scene.mirrored()


def _grasp(mass: float, mu_r: float, max_force: float) -> Condition:
    return Condition(
        "grasp_force",
        K * grasp_force(mass, g, mu_r),
        max_force,
        "K x the force per finger of a two-finger side grasp <= max_force",
    )


def _finger_gap(name: str, gap: float) -> Condition:
    return Condition(name, FINGER_GAP, gap, f"a finger reaches the box's side: {name} >= 3 cm")


def _box_params(w: float, h: float, m: float, mu_r: float, max_force: float) -> dict[str, Any]:
    return {"width": w, "height": h, "mass": m, "robot_friction": mu_r, "max_force": max_force}


# ----------------------------------------------------------------------------- slide


def build_slide(rng: np.random.Generator) -> Draft:
    """A box pushed along a table (see the module docstring)."""
    mu_e = TABLE_FRICTION.draw(rng)
    mu_r = ROBOT_FRICTION.draw(rng)
    m = MASS.draw(rng)
    w = SIDE.draw(rng)
    h = SIDE.draw(rng, high=w / (M * mu_e))
    d = SLIDE_DISTANCE.draw(rng)
    m0, m1 = TABLE_MARGIN.draw(rng), TABLE_MARGIN.draw(rng)
    direction = _direction(rng)
    a, b = _half(w), _half(h)
    f_push = push_force(m, g, mu_e)
    F = max_force_for(m * g, f_push)
    scene = Scene(
        vertices=_box(a, b),
        mass=m,
        obstacles=(_table(-a - m0, d + a + m1, mu_e),),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, b, 0.0),
        goal=(d, b, 0.0),
        prehensile=False,
    )
    conditions = (
        Condition("push_force", K * f_push, F, "K x the push that slides the box <= max_force"),
        Condition("push_no_tip", M * mu_e * h, w, "M mu_e h <= w: a mid-height push does not tip"),
    )
    params = {"direction": direction, **_box_params(w, h, m, mu_r, F), "table_friction": mu_e}
    params.update(distance=d, margin_start=m0, margin_goal=m1)
    text = (
        f"Slide a box {w:g} m wide and {h:g} m tall ({m:g} kg) {d:g} m to the {direction} "
        f"along a table (friction {mu_e:g}), pushing it without grasping."
    )
    return Draft(_oriented(scene, direction), text, params, conditions)


# -------------------------------------------------------------------------- tip, roll


def _pivot_conditions(
    vertices: np.ndarray, angle: float, m: float, mu_r: float, rng: np.random.Generator
) -> tuple[float, float, tuple[Condition, ...]]:
    """Draws the table friction above what the arc needs; the friction, max_force and the
    pivot conditions."""
    req = pivot_requirement(vertices, 1, angle, m, g, mu_r)
    low = M * req.friction
    mu_e = TABLE_FRICTION.draw(rng, low=low) if low <= TABLE_FRICTION.high else 0.0
    F = max_force_for(m * g, req.force if math.isfinite(req.force) else 0.0)
    conditions = (
        Condition(
            "pivot_friction",
            low,
            mu_e,
            "M x the least table friction with which one finger turns the object over the "
            "whole arc <= the table's friction",
        ),
        Condition("pivot_force", K * req.force, F, "K x that finger force <= max_force"),
        Condition("pivot_clear", req.depth, 0.0, "no vertex dips below the table on the arc"),
    )
    return mu_e, F, conditions


def build_tip(rng: np.random.Generator) -> Draft:
    """A standing box tipped by 90 degrees onto its side (see the module docstring)."""
    mu_r = ROBOT_FRICTION.draw(rng)
    m = MASS.draw(rng)
    h = TIP_HEIGHT.draw(rng)
    w = SIDE.draw(rng, low=h / TIP_ASPECT[1], high=h / TIP_ASPECT[0])
    a, b = _half(w), _half(h)
    V = np.array(_box(a, b))
    mu_e, F, pivot = _pivot_conditions(V, -math.pi / 2, m, mu_r, rng)
    m0, m1 = TABLE_MARGIN.draw(rng), TABLE_MARGIN.draw(rng)
    direction = _direction(rng)
    scene = Scene(
        vertices=_box(a, b),
        mass=m,
        obstacles=(_table(-a - m0, a + 2 * b + m1, mu_e),),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, b, 0.0),
        goal=(rounded(a + b), a, -math.pi / 2),
        prehensile=False,
    )
    conditions = (
        Condition("taller_than_wide", w, h, "the box stands taller than wide: w <= h"),
        Condition(
            "tip_start_friction",
            M * w / (2 * h),
            mu_e,
            "M w / (2 h) <= mu_e: a horizontal push at the top corner tips the box before "
            "its bottom corner slides",
        ),
        *pivot,
    )
    params = {"direction": direction, **_box_params(w, h, m, mu_r, F), "table_friction": mu_e}
    params.update(margin_start=m0, margin_goal=m1)
    corner = "bottom-right" if direction == "right" else "bottom-left"
    text = (
        f"Tip a standing box {w:g} m wide and {h:g} m tall ({m:g} kg) over its {corner} "
        f"corner onto its side, turned by 90 degrees, on a table (friction {mu_e:g}), without "
        "grasping."
    )
    return Draft(_oriented(scene, direction), text, params, conditions)


def regular_polygon(n: int, circumradius: float) -> tuple[Vertex, ...]:
    """A regular ``n``-gon about its centre, counter-clockwise from the bottom-left vertex, its
    bottom face ``e0`` horizontal, exactly symmetric about the y axis.

    >>> [tuple(round(c, 12) for c in v) for v in regular_polygon(4, 2**0.5)]
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    >>> regular_polygon(3, 1.0)[2]  # the top vertex of an odd polygon lies on the axis
    (0.0, 1.0)
    """
    th = -math.pi / 2 - math.pi / n + 2 * math.pi * np.arange(n) / n
    V = circumradius * np.stack([np.cos(th), np.sin(th)], 1)
    for k in range(n):
        j = (1 - k) % n  # the mirror image of vertex k
        if j == k:
            V[k, 0] = 0.0
        elif V[k, 0] > 0:
            V[j] = (-V[k, 0], V[k, 1])
    return tuple((float(x) + 0.0, float(y) + 0.0) for x, y in V)


def build_roll(rng: np.random.Generator) -> Draft:
    """A regular polygon rolled over one face (see the module docstring)."""
    n = POLYGON_SIDES[int(rng.integers(len(POLYGON_SIDES)))]
    size = SIDE.draw(rng)
    mu_r = ROBOT_FRICTION.draw(rng)
    m = MASS.draw(rng)
    R = _half(size)
    V = regular_polygon(n, R)
    turn = 2 * math.pi / n
    mu_e, F, pivot = _pivot_conditions(np.array(V), -turn, m, mu_r, rng)
    m0, m1 = TABLE_MARGIN.draw(rng), TABLE_MARGIN.draw(rng)
    direction = _direction(rng)
    y0 = -V[1][1]
    side = V[1][0] - V[0][0]
    scene = Scene(
        vertices=V,
        mass=m,
        obstacles=(_table(-R - m0, side + R + m1, mu_e),),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, y0, 0.0),
        goal=(side, y0, -turn),
        prehensile=False,
    )
    params = {"direction": direction, "sides": n, "size": size, "circumradius": R, "mass": m}
    params.update(robot_friction=mu_r, max_force=F, table_friction=mu_e)
    params.update(margin_start=m0, margin_goal=m1)
    name = {3: "triangle", 4: "square", 5: "pentagon", 6: "hexagon"}[n]
    text = (
        f"Roll a regular {name} ({size:g} m across its corners, {m:g} kg) to the {direction} "
        f"over one face onto the next, turned by {360 / n:g} degrees about its leading bottom "
        f"vertex, on a table (friction {mu_e:g}), without grasping."
    )
    return Draft(_oriented(scene, direction), text, params, pivot)


# ------------------------------------------------------------------- step_up, carry


def build_step_up(rng: np.random.Generator) -> Draft:
    """A box put up onto a low step (see the module docstring)."""
    w, h = SIDE.draw(rng), SIDE.draw(rng)
    m = MASS.draw(rng)
    mu_e, mu_r = TABLE_FRICTION.draw(rng), ROBOT_FRICTION.draw(rng)
    hs, extra, gap = STEP_HEIGHT.draw(rng), STEP_EXTRA.draw(rng), GAP.draw(rng)
    u = Range(0.0, extra - 0.02, 0.001).draw(rng)
    m0, m1 = TABLE_MARGIN.draw(rng), TABLE_MARGIN.draw(rng)
    direction = _direction(rng)
    a, b = _half(w), _half(h)
    sx0 = rounded(a + gap)
    sx1 = rounded(sx0 + w + extra)
    F = max_force_for(m * g, grasp_force(m, g, mu_r))
    scene = Scene(
        vertices=_box(a, b),
        mass=m,
        obstacles=(_table(-a - m0, sx1 + m1, mu_e), Block("step", sx0, sx1, 0.0, hs, mu_e)),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, b, 0.0),
        goal=(rounded(sx0 + 0.01 + a + u), rounded(hs + b), 0.0),
        prehensile=True,
    )
    conditions = (
        _grasp(m, mu_r, F),
        _finger_gap("gap", gap),
        Condition("step_holds", rounded(w + 0.02), rounded(sx1 - sx0), "w + 2 cm <= step width"),
    )
    params = {"direction": direction, **_box_params(w, h, m, mu_r, F), "table_friction": mu_e}
    params.update(step_height=hs, step_extra=extra, gap=gap, margin_start=m0, margin_goal=m1)
    text = (
        f"Put a box {w:g} m wide and {h:g} m tall ({m:g} kg) up onto a step {hs:g} m high "
        f"and {sx1 - sx0:g} m wide, {gap:g} m to its {direction} on a table (friction "
        f"{mu_e:g}); grasping allowed."
    )
    return Draft(_oriented(scene, direction), text, params, conditions)


def build_carry(rng: np.random.Generator) -> Draft:
    """A box carried past low blocks (see the module docstring)."""
    w, h = SIDE.draw(rng), SIDE.draw(rng)
    m = MASS.draw(rng)
    mu_e, mu_r = TABLE_FRICTION.draw(rng), ROBOT_FRICTION.draw(rng)
    count = int(rng.integers(BLOCK_COUNT[0], BLOCK_COUNT[1] + 1))
    widths = [BLOCK_WIDTH.draw(rng) for _ in range(count)]
    heights = [BLOCK_HEIGHT.draw(rng) for _ in range(count)]
    spacings = [rounded(w + BLOCK_SPACING_EXTRA.draw(rng)) for _ in range(count - 1)]
    gap0, gap1 = GAP.draw(rng), GAP.draw(rng)
    m0, m1 = TABLE_MARGIN.draw(rng), TABLE_MARGIN.draw(rng)
    direction = _direction(rng)
    a, b = _half(w), _half(h)
    blocks = []
    x = rounded(a + gap0)
    for i in range(count):
        x1 = rounded(x + widths[i])
        blocks.append(Block(f"block{i + 1}", x, x1, 0.0, heights[i], mu_e))
        x = rounded(x1 + spacings[i]) if i < count - 1 else x1
    goal_x = rounded(x + gap1 + a)
    F = max_force_for(m * g, grasp_force(m, g, mu_r))
    scene = Scene(
        vertices=_box(a, b),
        mass=m,
        obstacles=(_table(-a - m0, goal_x + a + m1, mu_e), *blocks),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, b, 0.0),
        goal=(goal_x, b, 0.0),
        prehensile=True,
    )
    conditions = [_grasp(m, mu_r, F), _finger_gap("gap_start", gap0), _finger_gap("gap_goal", gap1)]
    if spacings:
        conditions.append(
            Condition(
                "between_blocks",
                rounded(w + 2 * FINGER_GAP),
                min(spacings),
                "w + 2 x 3 cm <= every gap between blocks: the box fits between, fingers beside",
            )
        )
    params = {"direction": direction, **_box_params(w, h, m, mu_r, F), "table_friction": mu_e}
    params.update(blocks=count, block_widths=widths, block_heights=heights, spacings=spacings)
    params.update(gap_start=gap0, gap_goal=gap1, margin_start=m0, margin_goal=m1)
    text = (
        f"Carry a box {w:g} m wide and {h:g} m tall ({m:g} kg) to the {direction} past "
        f"{count} low block{'s' if count > 1 else ''} (at most {max(heights):g} m high) on a "
        f"table (friction {mu_e:g}) to the table beyond them; grasping allowed."
    )
    return Draft(_oriented(scene, direction), text, params, tuple(conditions))


# ----------------------------------------------------------------------------- shelf


def build_shelf(rng: np.random.Generator) -> Draft:
    """A box taken off a shelf onto a separate table (see the module docstring)."""
    variant = SHELF_VARIANTS[int(rng.integers(len(SHELF_VARIANTS)))]
    w = SHELF_BOX_WIDTH.draw(rng)
    h = SIDE.draw(rng, high=w)
    m = MASS.draw(rng)
    mu_s, mu_t, mu_r = SHELF_FRICTION.draw(rng), TABLE_FRICTION.draw(rng), ROBOT_FRICTION.draw(rng)
    ys = SHELF_HEIGHT.draw(rng)
    a, b = _half(w), _half(h)
    params: dict[str, Any] = {"variant": variant, "width": w, "height": h, "mass": m}
    obstacles = []
    top = -a  # the left end of the top a finger can reach
    out = 0.0  # how far the box is dragged out before it is grasped
    if variant == "open":
        back = SHELF_BACK.draw(rng)
        board_x0 = rounded(-a - back)
        params["back"] = back
    else:
        board_x0 = -a
        wall_top = rounded(ys + h + 0.03)
        out = FINGER_GAP
        if variant == "cubby":
            gap_u, cover = UPPER_GAP.draw(rng), UPPER_COVER.draw(rng)
            under = rounded(ys + h + gap_u)
            top = rounded(-a + cover * w)
            wall_top = rounded(under + BOARD_THICKNESS)
            out = max(FINGER_GAP, rounded(cover * w + 0.005))
            obstacles.append(Block("upper", -a, top, under, wall_top, mu_s))
            params.update(upper_gap=gap_u, upper_cover=cover)
        wall = Block(
            "wall", rounded(-a - BOARD_THICKNESS), -a, rounded(ys - BOARD_THICKNESS), wall_top, mu_s
        )
        obstacles.append(wall)
    front = SHELF_FRONT.draw(rng, low=out + 0.01 - a)
    board_x1 = rounded(a + front)
    board = Block("shelf", board_x0, board_x1, rounded(ys - BOARD_THICKNESS), ys, mu_s)
    t_gap = SHELF_TABLE_GAP.draw(rng)
    drop = SHELF_TABLE_DROP.draw(rng, high=ys)
    extra = SHELF_TABLE_EXTRA.draw(rng)
    u = Range(0.0, extra - 0.10, 0.001).draw(rng)
    direction = _direction(rng)
    yt = rounded(ys - drop)
    tx0 = rounded(board_x1 + t_gap)
    table = _table(tx0, tx0 + w + extra, mu_t, top=yt)
    g_fingers = grasp_force(m, g, mu_r)
    conditions = []
    if variant != "open":
        x_f = rounded(top + FINGER_RADIUS + 0.005)  # the disc 5 mm clear of wall or board
        drag = drag_out(m, g, mu_s, mu_r, b, x_f)
        F = max_force_for(m * g, g_fingers, drag.force)
        conditions += [
            Condition("drag_grip", M * mu_s, mu_r / M, "M mu_s < mu_r / M: the finger out-grips"),
            Condition("drag_force", K * drag.force, F, "K x the dragging finger's force"),
            Condition(
                "drag_no_tip",
                abs(drag.reaction_offset),
                a / M,
                "the board's reaction while dragging stays within a / M of the centre",
            ),
            Condition("finger_on_top", rounded(x_f + FINGER_RADIUS), a, "the finger fits on top"),
            Condition(
                "board_after_drag",
                rounded(out + 0.01),
                board_x1,
                "dragged out, the box's centre is still 1 cm inside the board",
            ),
        ]
    else:
        F = max_force_for(m * g, g_fingers)
    conditions.insert(0, _grasp(m, mu_r, F))
    scene = Scene(
        vertices=_box(a, b),
        mass=m,
        obstacles=(board, *obstacles, table),
        robot_friction=mu_r,
        max_force=F,
        start=(0.0, rounded(ys + b), 0.0),
        goal=(rounded(tx0 + 0.05 + a + u), rounded(yt + b), 0.0),
        prehensile=True,
    )
    params.update(direction=direction, robot_friction=mu_r, max_force=F, shelf_friction=mu_s)
    params.update(table_friction=mu_t, shelf_height=ys, front=front, table_gap=t_gap)
    params.update(table_drop=drop, drag_out=out)
    where = {
        "open": "a bare shelf board",
        "wall": "a shelf board, against its back wall",
        "cubby": "a shelf board, against its back wall and partly under an upper board",
    }[variant]
    text = (
        f"Take a box {w:g} m wide and {h:g} m tall ({m:g} kg) off {where} (friction "
        f"{mu_s:g}, top at {ys:g} m) and put it on a separate table to the {direction} (top at "
        f"{yt:g} m, friction {mu_t:g}); grasping allowed."
    )
    return Draft(_oriented(scene, direction), text, params, tuple(conditions))


BUILDERS: dict[str, Callable[[np.random.Generator], Draft]] = {
    "slide": build_slide,
    "tip": build_tip,
    "step_up": build_step_up,
    "carry": build_carry,
    "shelf": build_shelf,
    "roll": build_roll,
}
"""The kinds in the family's fixed order."""
