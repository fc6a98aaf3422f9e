"""The builders of the force QPs and their inspectable handle (paper IV-C, eqs. (1)-(3)).

:func:`build_stabilization_program` (eqs. (1)-(2)) and :func:`build_motion_program` (eq. (3))
build a program and return a :class:`ForceProgram`: the Drake program, its decision variables,
its constraint bindings by role, and :meth:`ForceProgram.decode` for a result. Both minimise
``f^T f``. The input checks here are shared with the cached solver.

Conventions (world frame, gravity along -y; contact frames as in :mod:`.contacts`):

* Equation (1) is written about the centre of mass ``p_WCm`` in world coordinates (the paper
  writes it in the object frame; a wrench vanishes in every frame, and eq. (3)'s direction is
  given in world coordinates, so the paper's ``G'`` is the identity here). The wrench of a force
  ``f`` at ``p`` is ``[f; (p - p_WCm) x f]`` with ``a x b = a_x b_y - a_y b_x``.
* The finger force bound ``|f_W_i| <= max_force`` is the exact Euclidean norm, imposed as the
  second-order cone ``(max_force, f_n, f_t) in Lorentz cone``, which Clarabel handles natively
  and at the same cost as a polygonal approximation here.
* Eq. (3)'s scale ``k`` is a decision variable bounded below by ``k_min > 0`` (default
  ``K_MIN_FRACTION * m g``): a strictly positive push along the direction, not a mere balance.
  The cost does not include ``k``; ``k`` is fixed by ``f`` through the equilibrium rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hierplan.programs.force_feasibility.contacts import ForceContact
from hierplan.programs.force_feasibility.layout import Layout, Pattern
from hierplan.programs.force_feasibility.solution import ForceSolution

if TYPE_CHECKING:
    from pydrake.solvers import Binding, MathematicalProgram, MathematicalProgramResult

K_MIN_FRACTION = 1e-3
"""Default ``k_min`` of eq. (3) as a fraction of the weight ``m g``."""


@dataclass(eq=False)
class ForceProgram:
    """Handle on a built (unsolved) force program.

    Attributes:
        prog: the MathematicalProgram.
        f: (n, 2) decision variables ``(f_n, f_t)`` per contact, contact frame.
        k: eq. (3)'s scale variable (motion programs), else ``None``.
        bindings: constraint bindings by role: ``equilibrium``, ``friction``, ``unilateral``,
            ``sliding``, ``finger_bound`` (one per finger), ``k_min``; a role with no rows has
            an empty list. Each binding's description names its role and contacts, and rows are
            ordered by contact, so ``result.GetInfeasibleConstraintNames(prog)`` reads
            ``friction[3]`` and so on.
        cost: the ``f^T f`` cost binding.
        contacts: the contacts, in variable order.
        names: their names.
        mass, gravity, p_WCm, max_force, direction, k_min: the data the program encodes.
        pattern: the structure (contact kinds and modes, motion, bounds).
    """

    prog: MathematicalProgram
    f: np.ndarray
    k: object | None
    bindings: dict[str, list[Binding]]
    cost: Binding | None
    contacts: tuple[ForceContact, ...]
    names: tuple[str, ...]
    mass: float
    gravity: float
    p_WCm: np.ndarray
    max_force: float | None
    direction: np.ndarray | None
    k_min: float | None
    pattern: Pattern
    _layout: Layout

    @property
    def num_contacts(self) -> int:
        return len(self.contacts)

    def residuals(self, x: np.ndarray) -> tuple[float, float, float]:
        """The ``(equilibrium, friction, bound)`` residuals of ``x``, as in ForceSolution."""
        return self._layout.residuals(np.asarray(x, dtype=float))

    def decode(self, result: MathematicalProgramResult) -> ForceSolution:
        """The :class:`ForceSolution` of a result of solving :attr:`prog`.

        Feasible iff the solver reports success (or Clarabel's ``AlmostSolved``) *and* the
        decoded forces meet ``EQUILIBRIUM_TOL`` and ``CONE_TOL``; infeasible iff Clarabel reports
        (almost) primal infeasibility; otherwise a numerical failure.
        """
        return self._layout.finish(result, self.contacts)


def program_from_layout(
    L: Layout,
    contacts: tuple[ForceContact, ...],
    mass: float,
    gravity: float,
    c: tuple[float, float],
    max_force: float | None,
    d: tuple[float, float, float] | None,
    k_min: float | None,
) -> ForceProgram:
    return ForceProgram(
        L.prog, L.f, L.k, L.bindings, L.cost, contacts, tuple(x.name for x in contacts),
        float(mass), float(gravity), np.array(c), max_force, None if d is None else np.array(d),
        k_min, L.pattern, L,
    )  # fmt: skip


def pattern_keys(contacts: Sequence[ForceContact]) -> tuple[tuple[bool, str], ...]:
    """Per contact (is finger, mode); checks the contacts' type and the names' uniqueness."""
    try:
        keys = tuple([c._key for c in contacts])
    except AttributeError:
        raise TypeError("contacts must be ForceContact instances") from None
    if len({c.name for c in contacts}) != len(keys):
        raise ValueError(f"contact names must be unique, got {[c.name for c in contacts]}")
    return keys


def check_scalars(
    mass: float, gravity: float, max_force: float | None, motion: bool, k_min: float | None
) -> float | None:
    """Checks the scalar data; returns ``k_min`` (its default for a motion, else ``None``)."""
    if not (math.isfinite(mass) and mass > 0.0):
        raise ValueError(f"mass must be finite and > 0, got {mass!r}")
    if not (math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be finite and >= 0 (it acts along -y), got {gravity!r}")
    if max_force is not None and not (max_force > 0.0):
        raise ValueError(f"max_force must be > 0 or None (unbounded), got {max_force!r}")
    if not motion:
        return None
    if k_min is None:
        k_min = K_MIN_FRACTION * mass * gravity
    if not (math.isfinite(k_min) and k_min > 0.0):
        raise ValueError(f"k_min must be finite and > 0, got {k_min!r} (pass it if gravity is 0)")
    return float(k_min)


def check_point(p_WCm: np.ndarray) -> tuple[float, float]:
    try:
        cx, cy = np.asarray(p_WCm, dtype=float).reshape(-1).tolist()
    except (TypeError, ValueError):
        raise ValueError(f"p_WCm must be 2 finite numbers, got {p_WCm!r}") from None
    if not math.isfinite(cx + cy):
        raise ValueError(f"p_WCm must be 2 finite numbers, got {p_WCm!r}")
    return cx, cy


def check_direction(direction: np.ndarray) -> tuple[float, float, float]:
    try:
        dx, dy, dt = np.asarray(direction, dtype=float).reshape(-1).tolist()
    except (TypeError, ValueError):
        raise ValueError(
            f"direction must be a non-zero [dx, dy, dtheta], got {direction!r}"
        ) from None
    if not math.isfinite(dx + dy + dt) or not (dx or dy or dt):
        raise ValueError(f"direction must be a non-zero [dx, dy, dtheta], got {direction!r}")
    return dx, dy, dt


def build_program(
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None,
    k_min: float | None,
    pattern: Pattern | None = None,
) -> ForceProgram:
    keys = pattern_keys(contacts)
    motion = direction is not None
    k_min = check_scalars(mass, gravity, max_force, motion, k_min)
    c = check_point(p_WCm)
    d = check_direction(direction) if motion else None
    if pattern is None:
        pattern = Pattern(keys, motion, max_force is not None and any(fg for fg, _ in keys))
    cs = tuple(contacts)
    L = Layout(pattern, [x.name for x in cs])
    L.set_data(cs, float(mass) * float(gravity), c[0], c[1], max_force, d, k_min)
    L.sync_drake()
    return program_from_layout(L, cs, mass, gravity, c, max_force, d, k_min)


def build_stabilization_program(
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
) -> ForceProgram:
    """Builds the stabilisation QP of paper eqs. (1)-(2); solves nothing.

    With ``f_C_i = (f_n_i, f_t_i)``, ``f_W_i = f_n_i n_i + f_t_i t_i`` and
    ``r_i = p_i - p_WCm``::

        min   sum_i |f_C_i|^2
        s.t.  sum_i f_W_i + [0, -m g] = 0                    (equilibrium, force rows)
              sum_i r_i x f_W_i = 0                          (equilibrium, torque row)
              f_n_i >= 0                                     (unilateral, every contact)
              -mu_i f_n_i <= f_t_i <= mu_i f_n_i             (friction, sticking contacts)
              f_t_i = -s_i mu_i f_n_i                        (sliding contacts, s_i = slide sign)
              |f_C_i| <= max_force                           (finger_bound, fingers, Lorentz cone)

    Args:
        contacts: the point contacts (fingers and environment; no breaking or making ones).
        mass: kg (> 0).
        gravity: m/s^2 along -y (>= 0).
        p_WCm: centre of mass, world.
        max_force: finger force magnitude bound (N), or ``None`` for unbounded.

    Raises:
        ValueError, TypeError: for malformed input.
    """
    return build_program(contacts, mass, gravity, p_WCm, max_force, None, None)


def build_motion_program(
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray,
    k_min: float | None = None,
) -> ForceProgram:
    """Builds the motion-wrench QP of paper eq. (3); solves nothing.

    ``direction = d = [dx, dy, dtheta]`` (world). With the notation of
    :func:`build_stabilization_program`::

        min   sum_i |f_C_i|^2
        s.t.  sum_i f_W_i + [0, -m g] = k [dx, dy]           (equilibrium, force rows)
              sum_i r_i x f_W_i = k dtheta                   (equilibrium, torque row)
              k >= k_min                                     (k_min; k is a variable)
              f_n_i >= 0, friction / sliding rows, finger bounds as in eqs. (1)-(2)

    Breaking and making environment contacts must be left out of ``contacts`` by the caller;
    sliding ones carry ``mode="sliding"`` and their slip direction, and get the sliding equality
    in place of the friction cone, so the tangential force on the object opposes the slip.

    Args:
        contacts: sticking and sliding point contacts.
        mass, gravity, p_WCm, max_force: as in :func:`build_stabilization_program`.
        direction: the desired motion direction ``[dx, dy, dtheta]`` (non-zero).
        k_min: lower bound of ``k`` (> 0); default ``K_MIN_FRACTION * mass * gravity``.

    Raises:
        ValueError, TypeError: for malformed input.
    """
    if direction is None:
        raise ValueError("direction must be a non-zero [dx, dy, dtheta], got None")
    return build_program(contacts, mass, gravity, p_WCm, max_force, direction, k_min)
