"""The physical conditions under which a family task can be done, each a :class:`Condition`.

Quasistatic, rigid, Coulomb friction; gravity ``g`` along -y; a box of mass ``m``, width ``w``
and height ``h`` (half-sides ``a``, ``b``); ``mu_e`` the friction of the table (or shelf) under
it and ``mu_r`` the fingers'. ``M`` is :data:`~hierplan.family.ranges.FRICTION_MARGIN` (1.25)
and ``K`` :data:`~hierplan.family.ranges.FORCE_MARGIN` (3). Each condition is sufficient, not
necessary: it names one way a person would do the task with two fingers.

- **Grasp** (:func:`grasp_force`): two fingers squeezing opposite sides at one height hold the
  weight if each presses with ``N`` and lifts with ``T = m g / 2 <= (mu_r / M) N``; a finger then
  needs ``f = (m g / 2) sqrt(1 + (M / mu_r)^2)``, and ``K f <= max_force``.
- **Push** (:func:`push_force`): one finger pushing a side horizontally slides the box when it
  overcomes ``M mu_e m g``; and ``K M mu_e m g <= max_force``. Pushed at mid-height the box does
  not tip when ``M mu_e h <= w`` (the table's reaction stays under the base).
- **Drag** (:func:`drag_out`): a finger on the top pressing down with ``N_f`` and pulling with
  ``mu_r N_f / M`` drags the box over a board of friction ``mu_s`` when
  ``(mu_r / M) N_f >= M mu_s (m g + N_f)``, so ``N_f = M mu_s m g / (mu_r / M - M mu_s)``
  (this needs ``mu_r / M > M mu_s``: fingers grip better than the board); the box does not tip
  forward while dragged when the board's reaction, at ``x_p = x_f N_f / (m g + N_f) + h M mu_s``
  from the centre (finger at ``x_f``), stays within ``a / M``.
- **Pivot** (:func:`pivot_requirement`): the object turns about one bottom vertex on the table,
  from resting on one face to resting on the next (a box by 90 deg, a regular n-gon by 2 pi / n).
  At every angle of the arc (121 samples, both ends included), one finger at some point of the
  object (its disc, of radius ``FINGER_RADIUS``, clear of the table) pushing in some direction
  inside its cone (friction ``mu_r / M``) with at most the weight balances gravity's moment about
  the pivot, while the pivot's reaction stays in the table's cone: ``|R_x| <= (mu_e / M) R_y``;
  and ``K`` times that finger force is within ``max_force``. The least such table friction over
  the arc is the task's required friction. For a box tipped by a horizontal push at its top
  corner the start of the arc gives the closed form ``w / (2 h) <= mu_e / M``: a tall box tips
  easily. The end of the arc, lowering the box onto its side, is the start of the reverse tip of
  an ``h``-wide, ``w``-tall box: a tall box is hard to lower. Pushing at an angle inside the
  finger's cone eases both; the sampled requirement is about 0.29 for a square box, 0.45 at
  aspect 1.3, 0.52 at 1.5 and 0.63 at 2 (finger friction 0.8), about 0.6 for a triangle, 0.29
  for a square, 0.25 for a pentagon and 0.16 for a hexagon.

All functions are plain numpy; :func:`pivot_requirement` is vectorised over angles, points and
directions (about 50 000 candidates, a few milliseconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hierplan.family.ranges import FINGER_RADIUS, FRICTION_MARGIN


@dataclass(frozen=True)
class Condition:
    """One condition of a task: it holds when ``needed <= available``.

    Attributes:
        name: a short identifier, e.g. ``grasp_force``.
        needed: what the task needs (margins included).
        available: what the scenario gives.
        meaning: one line saying what the two numbers are.
    """

    name: str
    needed: float
    available: float
    meaning: str

    @property
    def holds(self) -> bool:
        return bool(self.needed <= self.available)

    def to_json(self) -> dict:
        """``{"needed", "available", "holds", "meaning"}`` (rounded to 6 significant digits)."""
        return {
            "needed": float(f"{self.needed:.6g}"),
            "available": float(f"{self.available:.6g}"),
            "holds": self.holds,
            "meaning": self.meaning,
        }


def grasp_force(mass: float, g: float, mu_robot: float) -> float:
    """The force one of two fingers needs to hold a box by squeezing two opposite sides.

    >>> round(grasp_force(1.0, 10.0, 1.25), 6)  # friction 1 with the margin: 5 sqrt(2)
    7.071068
    """
    return 0.5 * mass * g * math.sqrt(1.0 + (FRICTION_MARGIN / mu_robot) ** 2)


def push_force(mass: float, g: float, mu_env: float) -> float:
    """The horizontal force that slides a box over a surface of friction ``mu_env`` (margin
    included).

    >>> push_force(1.0, 10.0, 0.4)
    5.0
    """
    return FRICTION_MARGIN * mu_env * mass * g


@dataclass(frozen=True)
class DragOut:
    """One finger dragging a box over a board by its top.

    Attributes:
        press: the finger's normal force ``N_f`` (N).
        force: the finger's force magnitude (N).
        reaction_offset: ``x_p``, where the board's resultant acts, from the box's centre (m).
    """

    press: float
    force: float
    reaction_offset: float


def drag_out(
    mass: float, g: float, mu_board: float, mu_robot: float, half_height: float, x_finger: float
) -> DragOut:
    """The finger force and the board's reaction when one finger drags a box by its top.

    Args:
        mass: kg.
        g: m/s^2.
        mu_board: the board's friction.
        mu_robot: the finger's friction.
        half_height: ``b`` (m).
        x_finger: the finger's contact point on the top, from the centre, on the trailing side
            (negative when dragging towards +x).

    Raises:
        ValueError: when the finger cannot out-grip the board (``mu_r / M <= M mu_s``).

    >>> d = drag_out(1.0, 10.0, 0.2, 0.625, 0.05, -0.03)  # 0.5 against 0.25 with the margin
    >>> round(d.press, 4), round(d.reaction_offset, 4)
    (10.0, 0.01)
    """
    mu_s = FRICTION_MARGIN * mu_board
    mu_r = mu_robot / FRICTION_MARGIN
    if mu_r <= mu_s:
        raise ValueError(f"finger friction {mu_robot} cannot drag over a board of {mu_board}")
    weight = mass * g
    press = mu_s * weight / (mu_r - mu_s)
    pull = mu_r * press
    normal = weight + press
    offset = x_finger * press / normal + 2.0 * half_height * mu_s
    return DragOut(press=press, force=math.hypot(press, pull), reaction_offset=offset)


@dataclass(frozen=True)
class PivotRequirement:
    """What turning a polygon about a bottom vertex needs (:func:`pivot_requirement`).

    Attributes:
        friction: the least table friction with which one finger, pushing with at most the
            object's weight, can turn it at every angle of the arc (no margin: the condition
            is ``M * friction <= mu_e``).
        force: the largest finger force (N) along the arc at the placements achieving it.
        depth: how far any vertex dips below the table during the arc (0 when the arc is clear).
    """

    friction: float
    force: float
    depth: float


def _rot(phi: np.ndarray) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (..., 2, 2)


def pivot_requirement(
    vertices: np.ndarray,
    pivot: int,
    angle: float,
    mass: float,
    g: float,
    mu_robot: float,
    n_angles: int = 121,
    n_points: int = 12,
    n_directions: int = 11,
) -> PivotRequirement:
    """The table friction and finger force for one finger to turn a polygon about a vertex.

    The polygon rests on a table whose top is at the height of vertex ``pivot``; it turns by
    ``angle`` (signed) about that vertex, which stays put. At each sampled angle every candidate
    finger placement is tried: points along every edge (not at the vertices) whose finger disc
    clears the table, and directions across the finger's friction cone (``mu_robot`` divided by
    the margin). A placement balances gravity's moment about the pivot with a pushing force
    ``lambda >= 0``, at most the weight; the pivot's reaction is then ``R = -(lambda d + m g)``,
    which needs ``R_y > 0`` and table friction ``|R_x| / R_y``. The requirement is the worst
    angle's best placement (least friction, then least force).

    Args:
        vertices: ``(n, 2)``, counter-clockwise, in the object frame (the centre of mass at the
            origin), at the start orientation.
        pivot: the index of the vertex it turns about.
        angle: the turn (rad), negative clockwise.
        mass: kg.
        g: m/s^2.
        mu_robot: finger friction (the margin is applied here).
        n_angles: samples of the arc, both ends included.
        n_points: points per edge.
        n_directions: directions across the cone.

    Returns:
        The requirement; ``friction`` is ``inf`` where no placement works at some angle.

    A box 6 cm wide and 12 cm tall tips easily (a horizontal push at its top corner needs
    ``w / (2 h)`` = 0.25 at the start, pushing down and across less) but is hard to lower onto
    its side; a square box needs less over the whole arc:

    >>> tall = np.array([[-0.03, -0.06], [0.03, -0.06], [0.03, 0.06], [-0.03, 0.06]])
    >>> start = pivot_requirement(tall, 1, -0.05 * math.pi / 2, 1.0, 9.81, 0.8)
    >>> whole = pivot_requirement(tall, 1, -math.pi / 2, 1.0, 9.81, 0.8)
    >>> square = pivot_requirement(tall / [0.6, 1.2], 1, -math.pi / 2, 1.0, 9.81, 0.8)
    >>> round(start.friction, 2), round(whole.friction, 2), round(square.friction, 2)
    (0.15, 0.63, 0.29)
    >>> bool(whole.force <= 9.81), whole.depth
    (True, 0.0)
    """
    V = np.asarray(vertices, dtype=float)
    p = V[pivot]
    com = np.zeros(2) - p  # the centre of mass, relative to the pivot
    E = np.roll(V, -1, axis=0) - V
    normals = np.stack([E[:, 1], -E[:, 0]], 1) / np.linalg.norm(E, axis=1)[:, None]
    t = (np.arange(n_points) + 0.5) / n_points
    Q = (V[:, None, :] + t[None, :, None] * E[:, None, :]).reshape(-1, 2) - p  # (P, 2)
    Nq = np.repeat(normals, n_points, axis=0)  # (P, 2) outward
    half_cone = math.atan(mu_robot / FRICTION_MARGIN)
    alphas = np.linspace(-half_cone, half_cone, n_directions)
    D = np.einsum("aij,pj->pai", _rot(alphas), -Nq)  # (P, A, 2) inward, tilted
    phis = angle * np.linspace(0.0, 1.0, n_angles)
    R = _rot(phis)  # (K, 2, 2)
    q = np.einsum("kij,pj->kpi", R, Q)  # (K, P, 2) relative to the pivot (table top y = 0)
    nq = np.einsum("kij,pj->kpi", R, Nq)
    d = np.einsum("kij,paj->kpai", R, D)  # (K, P, A, 2)
    c = np.einsum("kij,j->ki", R, com)  # (K, 2)
    weight = mass * g
    tau_g = -c[:, 0] * weight  # (K,) gravity's moment about the pivot
    tau_d = q[:, :, None, 0] * d[..., 1] - q[:, :, None, 1] * d[..., 0]  # (K, P, A)
    clear = (q[..., 1] + FINGER_RADIUS * nq[..., 1]) >= FINGER_RADIUS - 1e-12  # (K, P)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -tau_g[:, None, None] / tau_d
    ok = clear[..., None] & (np.abs(tau_d) > 1e-12) & (lam >= 0.0) & (lam <= weight * (1 + 1e-9))
    Rx = -lam * d[..., 0]
    Ry = weight - lam * d[..., 1]
    ok &= Ry > 1e-9 * weight
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ok, np.abs(Rx) / Ry, np.inf).reshape(len(phis), -1)
    lam = np.where(ok, lam, np.inf).reshape(len(phis), -1)
    best = _best(ratio, lam)
    rows = np.arange(len(phis))
    friction = float(np.max(ratio[rows, best]))
    force = float(np.max(lam[rows, best])) if math.isfinite(friction) else math.inf
    Vk = np.einsum("kij,vj->kvi", R, V - p)  # (K, n, 2)
    depth = float(max(0.0, -np.min(np.delete(Vk[..., 1], pivot, axis=1))))
    return PivotRequirement(friction=friction, force=force, depth=depth)


def _best(ratio: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Per row, the column of least ratio, ties broken by the least force."""
    least = np.min(ratio, axis=1, keepdims=True)
    tied = ratio <= least * (1 + 1e-9) + 1e-15
    return np.argmin(np.where(tied, lam, np.inf), axis=1)
