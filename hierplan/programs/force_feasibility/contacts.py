"""Point contacts of the force programs and their contact frames (paper IV-C, eqs. (1)-(3)).

A force program of :mod:`hierplan.programs.force_feasibility` acts on point contacts (fingers
and environment): this module holds them, :class:`ForceContact`, and turns the environment
contacts of a contact state at a pose (with the modes of a motion) into them.

Conventions (all vectors in the world frame W, gravity along -y):

* Every contact ``i`` has a unit normal ``n_i`` pointing *into the object* (a finger and an
  obstacle can only push) and the tangent ``t_i = [-n_y, n_x]`` (``n`` turned by +90 degrees).
  Its force in its contact frame C is ``f_C_i = (f_n, f_t)``, in the world
  ``f_W_i = f_n n_i + f_t t_i``.
* Breaking and making environment contacts carry no force and are dropped by the caller (the
  builders take only sticking and sliding contacts); :func:`environment_force_contacts` drops
  them given a :class:`~hierplan.motion.Motion`, using the modes the object-pose stage stored on
  the motion when it has them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from hierplan.contacts import ContactPoint, ContactState
    from hierplan.geometry import Pose
    from hierplan.motion import Motion
    from hierplan.scenario import Scenario

ContactKind = Literal["finger", "environment"]
ForceMode = Literal["sticking", "sliding"]

NORMAL_UNIT_TOL = 1e-6
"""A contact normal or slide direction must have unit length within this (it is renormalised)."""

STORED_POINT_TOL = 1e-9
"""Largest distance (m) between a contact point stored on a motion and the one recomputed at the
pose for the stored mode to apply to it."""


@dataclass(frozen=True, eq=False)
class ForceContact:
    """A point contact of a force problem, world frame.

    Attributes:
        name: unique within a problem, used in messages (e.g. ``finger0``, ``table:1``).
        p_W: contact point (2,).
        n_W: unit normal pointing into the object (the direction the contact can push).
        mu: Coulomb friction coefficient (>= 0).
        kind: ``finger`` (its force magnitude is bounded by ``max_force``) or ``environment``.
        mode: ``sticking`` (``|f_t| <= mu f_n``) or ``sliding`` (``f_t`` opposes the slip with
            magnitude ``mu f_n``).
        slide_dir_W: for ``sliding``, the direction of the object point's velocity relative to
            the contact (any vector with a non-zero tangential part; only the sign of its
            tangential part matters). ``None`` for sticking contacts.
    """

    name: str
    p_W: np.ndarray
    n_W: np.ndarray
    mu: float
    kind: ContactKind = "environment"
    mode: ForceMode = "sticking"
    slide_dir_W: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.p_W, dtype=float).reshape(-1)
        n = np.asarray(self.n_W, dtype=float).reshape(-1)
        px, py = p.tolist() if p.shape == (2,) else (math.nan, math.nan)
        if not (math.isfinite(px) and math.isfinite(py)):
            raise ValueError(
                f"contact {self.name!r}: p_W must be 2 finite numbers, got {self.p_W!r}"
            )
        n0, n1 = n.tolist() if n.shape == (2,) else (math.nan, math.nan)
        norm = math.hypot(n0, n1)
        if not abs(norm - 1.0) <= NORMAL_UNIT_TOL:
            raise ValueError(
                f"contact {self.name!r}: n_W must be a unit 2-vector, got {self.n_W!r}"
            )
        if not (math.isfinite(self.mu) and self.mu >= 0.0):
            raise ValueError(f"contact {self.name!r}: mu must be finite and >= 0, got {self.mu!r}")
        if self.kind not in ("finger", "environment"):
            raise ValueError(f"contact {self.name!r}: kind must be finger or environment")
        if self.mode not in ("sticking", "sliding"):
            raise ValueError(
                f"contact {self.name!r}: mode must be sticking or sliding, got {self.mode!r} "
                "(breaking and making contacts are dropped before building a force program)"
            )
        nx, ny = n0 / norm, n1 / norm
        n = np.array([nx, ny])
        object.__setattr__(self, "p_W", p)
        object.__setattr__(self, "n_W", n)
        object.__setattr__(self, "mu", float(self.mu))
        if self.mode == "sliding":
            if self.slide_dir_W is None:
                raise ValueError(f"contact {self.name!r}: a sliding contact needs slide_dir_W")
            s = np.asarray(self.slide_dir_W, dtype=float).reshape(-1)
            if s.shape != (2,) or not np.all(np.isfinite(s)):
                raise ValueError(f"contact {self.name!r}: slide_dir_W must be 2 finite numbers")
            st = float(s @ self.t_W)
            if abs(st) <= NORMAL_UNIT_TOL * max(1.0, float(np.hypot(*s))):
                raise ValueError(f"contact {self.name!r}: slide_dir_W has no tangential part")
            object.__setattr__(self, "slide_dir_W", np.sign(st) * self.t_W)
        elif self.slide_dir_W is not None:
            raise ValueError(f"contact {self.name!r}: slide_dir_W is only for sliding contacts")
        # Precomputed for the program builders' fast path: the pattern key, the friction data
        # (mu, slide sign) and the wrench about the world origin of a unit normal and a unit
        # tangential force, as the columns (n, t) of a 3 x 2 block: [n_x t_x; n_y t_y; p x n
        # p x t] with p x t = p . n. About a centre c the torque row is p x v - c x v.
        W0 = np.array([[nx, -ny], [ny, nx], [px * ny - py * nx, px * nx + py * ny]])
        object.__setattr__(self, "_W0", W0)
        object.__setattr__(self, "_fric", (self.mu, self.slide_sign))
        object.__setattr__(self, "_key", (self.kind == "finger", self.mode))

    @property
    def t_W(self) -> np.ndarray:
        """The contact tangent ``[-n_y, n_x]``."""
        return np.array([-self.n_W[1], self.n_W[0]])

    @property
    def slide_sign(self) -> float:
        """``+1`` if the object point slips along ``+t_W``, ``-1`` along ``-t_W``, 0 if sticking."""
        if self.slide_dir_W is None:
            return 0.0
        return float(np.sign(self.slide_dir_W @ self.t_W))


def finger_contact(name: str, p_W: np.ndarray, n_W: np.ndarray, mu: float) -> ForceContact:
    """A sticking finger contact (normal into the object)."""
    return ForceContact(name, p_W, n_W, mu, "finger", "sticking")


_STORED_MODES = ("sticking", "sliding", "breaking", "making", "penetrating")


def stored_contact_modes(
    motion: Motion, state: ContactState, cps: Sequence[ContactPoint]
) -> list[str] | None:
    """The object-pose stage's modes of ``cps`` during ``motion``, or ``None`` if it has none.

    The object-pose planner stores, per motion, ``motion.extra["contact_points"]`` (the
    environment contact points at the motion's start), ``["modes"]`` (one per point:
    ``sticking``, ``sliding``, ``breaking``, ``making`` or ``penetrating``) and
    ``["state_start"]``. They apply to ``cps`` (the points of ``state`` at the pose of the force
    program) when the motion starts in ``state`` and the stored points are the same points:
    same obstacle and principal contact, positions within :data:`STORED_POINT_TOL`.

    Raises:
        ValueError: if the stored points and modes do not pair up or a mode is unknown.
    """
    extra = motion.extra
    stored, modes = extra.get("contact_points"), extra.get("modes")
    if stored is None or modes is None:
        return None
    if len(stored) != len(modes):
        raise ValueError(f"motion.extra holds {len(stored)} contact points but {len(modes)} modes")
    bad = [m for m in modes if m not in _STORED_MODES]
    if bad:
        raise ValueError(
            f"unknown contact mode {bad[0]!r} in motion.extra (one of {_STORED_MODES})"
        )
    if extra.get("state_start", state) != state or len(stored) != len(cps):
        return None
    for a, b in zip(stored, cps, strict=True):
        d = np.asarray(a.p_W, dtype=float) - b.p_W
        if a.obstacle != b.obstacle or a.pc != b.pc or not math.hypot(*d) <= STORED_POINT_TOL:
            return None
    return list(modes)


def environment_force_contacts(
    scenario: Scenario, X_WO: Pose, state: ContactState, motion: Motion | None = None
) -> list[ForceContact]:
    """The environment's point contacts through ``state`` at ``X_WO`` as force contacts.

    Names are ``<obstacle>:<i>`` with ``i`` counting that obstacle's points. Without a motion
    every contact sticks. With a motion, each contact's mode is the one the object-pose stage
    stored on it (:func:`stored_contact_modes`) when it has one for these points, else
    :meth:`Motion.contact_mode`'s. ``breaking`` contacts (opening, or a vertex at an obstacle
    corner leaving one face along the other) and ``making`` ones (within the contact tolerance
    but apart and closing) carry no force and are dropped; ``sliding`` ones get the point's
    velocity :meth:`Motion.point_velocity` as ``slide_dir_W``, so their friction opposes the
    slip.

    Raises:
        ValueError: if a contact would penetrate its obstacle during ``motion`` (stored as
            ``penetrating``, or no stored mode and :meth:`Motion.contact_mode` finds none):
            such a motion is not a valid object-pose edge. Also for malformed stored modes.
    """
    from hierplan.contact_detection import environment_contact_points

    cps = environment_contact_points(scenario, X_WO, state)
    modes: list[str | None] | None = None
    if motion is not None:
        modes = stored_contact_modes(motion, state, cps)
        if modes is None:
            modes = [motion.contact_mode(cp) for cp in cps]
    out: list[ForceContact] = []
    count: dict[str, int] = {}
    for k, cp in enumerate(cps):
        i = count.get(cp.obstacle, 0)
        count[cp.obstacle] = i + 1
        name = f"{cp.obstacle}:{i}"
        mu = scenario.friction[cp.obstacle]
        if modes is None:
            out.append(ForceContact(name, cp.p_W, cp.n_W, mu))
            continue
        mode = modes[k]
        if mode is None or mode == "penetrating":
            raise ValueError(
                f"contact {name} at {np.round(cp.p_W, 6).tolist()} would penetrate {cp.obstacle}"
            )
        if mode in ("breaking", "making"):
            continue
        slide = motion.point_velocity(cp.p_W) if mode == "sliding" else None
        out.append(ForceContact(name, cp.p_W, cp.n_W, mu, "environment", mode, slide))
    return out
