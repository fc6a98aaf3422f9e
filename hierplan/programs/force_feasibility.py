"""Force-feasibility QPs of the robot-contact planner (paper IV-C, equations (1)-(3)).

A *stabilisation* program asks whether point-contact forces can hold the object still against
gravity (eqs. 1-2); a *motion* program asks whether they can push it along a desired direction
(eq. 3). Both minimise ``f^T f``: the paper takes the minimum-norm force distribution as the
prediction of the statically indeterminate forces, which also makes the answer unique.

Conventions (all vectors in the world frame W, gravity along -y):

* Every contact ``i`` has a unit normal ``n_i`` pointing *into the object* (a finger and an
  obstacle can only push) and the tangent ``t_i = [-n_y, n_x]`` (``n`` turned by +90 degrees).
  Its force in its contact frame C is ``f_C_i = (f_n, f_t)``, in the world
  ``f_W_i = f_n n_i + f_t t_i``.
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
* Breaking and making environment contacts carry no force and are dropped by the caller (the
  builders take only sticking and sliding contacts); :func:`environment_force_contacts` drops
  them given a :class:`~hierplan.motion.Motion`, using the modes the object-pose stage stored on
  the motion when it has them.

:class:`ForceFeasibilitySolver` is the fast path for the many small QPs of the robot-contact
stage: one cached program per contact pattern, updated in place, and light results whose
forces are decoded only when read. :func:`check_forces` is an independent numpy checker of a
force set (no Drake).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np
from pydrake.solvers import (
    Binding,
    ClarabelSolver,
    MathematicalProgram,
    MathematicalProgramResult,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactPoint, ContactState
    from hierplan.geometry import Pose
    from hierplan.motion import Motion
    from hierplan.scenario import Scenario

ContactKind = Literal["finger", "environment"]
ForceMode = Literal["sticking", "sliding"]
SolutionStatus = Literal["feasible", "infeasible", "numerical_failure"]

EQUILIBRIUM_TOL = 1e-6
"""Largest wrench-residual component (N, N m) of a solution reported feasible."""

CONE_TOL = 1e-7
"""Largest friction-cone, unilateral, sliding or bound violation (N) of a feasible solution."""

K_MIN_FRACTION = 1e-3
"""Default ``k_min`` of eq. (3) as a fraction of the weight ``m g``."""

NORMAL_UNIT_TOL = 1e-6
"""A contact normal or slide direction must have unit length within this (it is renormalised)."""

STORED_POINT_TOL = 1e-9
"""Largest distance (m) between a contact point stored on a motion and the one recomputed at the
pose for the stored mode to apply to it."""

_ROLES = ("equilibrium", "friction", "unilateral", "sliding", "finger_bound", "k_min")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")


# ---------------------------------------------------------------------------------- contacts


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
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError(
                f"contact {self.name!r}: p_W must be 2 finite numbers, got {self.p_W!r}"
            )
        norm = math.hypot(n[0], n[1]) if n.shape == (2,) else float("nan")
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
        n = n / norm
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
        px, py, nx, ny = float(p[0]), float(p[1]), float(n[0]), float(n[1])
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


# ---------------------------------------------------------------------------------- solutions


class ForceSolution:
    """The decoded answer of a force program; truthy when feasible. Read-only by convention.

    Built cheaply after every solve: it keeps the solver's raw vector and the contacts, and
    decodes the forces, the cost and the reason text only when they are read.

    Attributes:
        feasible: the solver found forces and they pass the residual checks below.
        status: ``feasible``, ``infeasible`` (the constraints admit no forces) or
            ``numerical_failure`` (the solver stopped without an answer, or its answer failed
            the residual checks).
        reason: why it is not feasible (empty when feasible).
        contacts: the contacts, in the program's order.
        names: their names.
        f_C: (n, 2) forces ``(f_n, f_t)`` in the contact frames (NaN when not feasible).
        f_W: (n, 2) world-frame forces on the object (NaN when not feasible).
        k: eq. (3)'s scale for a motion program (NaN when not feasible); ``None`` for a
            stabilisation program.
        cost: ``f^T f`` (NaN when not feasible).
        equilibrium_residual: largest component of the wrench residual (N and N m).
        friction_violation: worst violation of ``f_n >= 0``, the friction cones and the sliding
            equalities (N).
        bound_violation: worst violation of ``|f_W| <= max_force`` and ``k >= k_min``.
        solver_status: Clarabel's own status (``Solved``, ``PrimalInfeasible``, ...).
        solve_time_s: Clarabel's own solve time.

    The three residuals are computed only when the solver reports a solution; they are NaN
    otherwise (an infeasible or failed solve has no forces to check).
    """

    __slots__ = (
        "feasible",
        "status",
        "solver_status",
        "solve_time_s",
        "equilibrium_residual",
        "friction_violation",
        "bound_violation",
        "contacts",
        "_x",
        "_motion",
        "_note",
        "_f_W",
    )

    def __init__(
        self,
        feasible: bool,
        status: SolutionStatus,
        contacts: tuple[ForceContact, ...],
        x: np.ndarray,
        motion: bool,
        residuals: tuple[float, float, float],
        solver_status: str,
        solve_time_s: float,
        note: str = "",
    ) -> None:
        self.feasible = feasible
        self.status = status
        self.contacts = contacts
        self._x = x
        self._motion = motion
        self.equilibrium_residual, self.friction_violation, self.bound_violation = residuals
        self.solver_status = solver_status
        self.solve_time_s = solve_time_s
        self._note = note
        self._f_W = None

    def __bool__(self) -> bool:
        return self.feasible

    def __repr__(self) -> str:
        return (
            f"ForceSolution(status={self.status!r}, names={self.names!r}, k={self.k!r}, "
            f"cost={self.cost:.6g}, solver_status={self.solver_status!r}, reason={self.reason!r})"
        )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.contacts)

    @property
    def reason(self) -> str:
        """Why it is not feasible, with any diagnosis appended; empty when feasible."""
        if self.feasible:
            return ""
        s = self.solver_status
        if self.status == "infeasible":
            text = f"the constraints admit no forces (Clarabel: {s})"
        elif math.isnan(self.equilibrium_residual):
            text = f"Clarabel stopped without a solution: {s}"
        else:
            text = (
                f"Clarabel returned {s} but the forces miss the tolerances: equilibrium "
                f"{self.equilibrium_residual:.3g} (tol {EQUILIBRIUM_TOL:g}), friction "
                f"{self.friction_violation:.3g}, bounds {self.bound_violation:.3g} "
                f"(tol {CONE_TOL:g})"
            )
        return f"{text}; {self._note}" if self._note else text

    @property
    def f_C(self) -> np.ndarray:
        n = len(self.contacts)
        if not self.feasible:
            return np.full((n, 2), np.nan)
        return self._x[: 2 * n].reshape(n, 2).copy()

    @property
    def f_W(self) -> np.ndarray:
        if self._f_W is None:
            n = len(self.contacts)
            if not self.feasible:
                return np.full((n, 2), np.nan)
            f = self._x[: 2 * n].reshape(n, 2)
            N = np.array([c.n_W for c in self.contacts]).reshape(n, 2)
            T = np.stack([-N[:, 1], N[:, 0]], axis=1)
            self._f_W = f[:, :1] * N + f[:, 1:] * T
        return self._f_W.copy()

    @property
    def k(self) -> float | None:
        if not self._motion:
            return None
        return float(self._x[2 * len(self.contacts)]) if self.feasible else math.nan

    @property
    def cost(self) -> float:
        if not self.feasible:
            return math.nan
        f = self._x[: 2 * len(self.contacts)]
        return float(f @ f)

    def force(self, name: str) -> np.ndarray:
        """World force of the contact called ``name``; ``KeyError`` if there is none."""
        try:
            return self.f_W[self.names.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def with_note(self, note: str) -> ForceSolution:
        """A copy whose :attr:`reason` ends with ``note`` (e.g. a diagnosis)."""
        res = (self.equilibrium_residual, self.friction_violation, self.bound_violation)
        joined = f"{self._note}; {note}" if self._note else note
        return ForceSolution(
            self.feasible, self.status, self.contacts, self._x, self._motion, res,
            self.solver_status, self.solve_time_s, joined,
        )  # fmt: skip


# ---------------------------------------------------------------------------------- programs


class _Pattern(NamedTuple):
    """What fixes a program's structure: per contact (is finger, friction mode), and flags.

    A friction mode of ``unlimited`` (no friction row) exists only in relaxed programs built to
    diagnose infeasibility.
    """

    contacts: tuple[tuple[bool, str], ...]
    motion: bool
    bounded: bool
    k_bounded: bool = True


_UNSET = object()
_NAN3 = (math.nan, math.nan, math.nan)
_EMPTY = np.zeros(0)
_LORENTZ_A = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


class _Layout:
    """One built program of a pattern, with its index arrays, preallocated coefficient matrices
    and binding evaluators, so that new data costs a few array writes and one
    ``UpdateCoefficients`` per binding whose data changed.

    ``B`` stacks, over the decision vector ``x = (f, k)``: the equilibrium rows (3), the sliding
    rows, the friction rows and the ``-f_n <= 0`` rows. ``B x - b`` is zero on the first two
    groups and non-positive on the last two at a solution; ``b`` is zero except ``b[1] = m g``.
    The equilibrium block ``B[:3]`` is rewritten for every problem; the friction and sliding
    blocks only when the friction coefficients or slip signs change.
    """

    def __init__(self, pattern: _Pattern, names: Sequence[str]) -> None:
        self.pattern = pattern
        n = len(pattern.contacts)
        modes = [m for _, m in pattern.contacts]
        self.n = n
        self.motion = pattern.motion
        self.k_bounded = pattern.motion and pattern.k_bounded
        self.bounded = pattern.bounded
        self.nv = 2 * n + int(pattern.motion)
        self.stick = np.array([i for i, m in enumerate(modes) if m == "sticking"], dtype=int)
        self.slide = np.array([i for i, m in enumerate(modes) if m == "sliding"], dtype=int)
        self.fingers = np.array([i for i, (fg, _) in enumerate(pattern.contacts) if fg], int)
        self.stick_list = self.stick.tolist()
        self.slide_list = self.slide.tolist()
        self.finger_list = self.fingers.tolist()
        ns, nk = len(self.slide), len(self.stick)
        self.ns, self.nk, self.ns3 = ns, nk, 3 + ns
        self.B = np.zeros((3 + ns + 2 * nk + n, self.nv))
        self.b = np.zeros(3 + ns + 2 * nk + n)
        self.E = self.B[:3]
        self.e = self.b[:3]
        self.E2n = self.B[:3, : 2 * n]
        self.kcol = self.B[:3, 2 * n] if pattern.motion else None
        self.S = self.B[3 : 3 + ns, : 2 * n]
        self.A = self.B[3 + ns : 3 + ns + 2 * nk, : 2 * n]
        rows = np.arange(ns)
        self.S[rows, 2 * self.slide + 1] = 1.0
        self.slide_at = (rows, 2 * self.slide)
        j = np.arange(nk)
        self.A[2 * j, 2 * self.stick + 1] = 1.0
        self.A[2 * j + 1, 2 * self.stick + 1] = -1.0
        self.fric_at = (np.concatenate([2 * j, 2 * j + 1]), np.tile(2 * self.stick, 2))
        self.B[3 + ns + 2 * nk + np.arange(n), 2 * np.arange(n)] = -1.0
        self.fric_lb = np.full(2 * nk, -np.inf)
        self.fric_ub = np.zeros(2 * nk)
        self.W = np.zeros((3, 2 * n))
        self.Tc = np.eye(3)  # [1 0 0; 0 1 0; c_y -c_x 1] maps origin wrenches to ones about c
        self.mu_stick: tuple[float, ...] | None = None
        self.mu_slide: tuple[float, ...] | None = None
        self.max_force: object = _UNSET
        self.k_min: object = _UNSET
        self.mg = 0.0
        self._build_program(names)

    def _build_program(self, names: Sequence[str]) -> None:
        pattern, n = self.pattern, self.n
        prog = MathematicalProgram()
        # One vector, so that the decision-variable order is (f_n_0, f_t_0, f_n_1, ..., k).
        fv = prog.NewContinuousVariables(2 * n, "f")
        f = fv.reshape(n, 2)
        k = prog.NewContinuousVariables(1, "k")[0] if pattern.motion else None
        xv = np.append(fv, k) if pattern.motion else fv
        bindings: dict[str, list[Binding]] = {r: [] for r in _ROLES}
        cost = None
        if n:
            cost = prog.AddQuadraticCost(2.0 * np.eye(2 * n), np.zeros(2 * n), fv, is_convex=True)
            cost.evaluator().set_description("min f^T f")
        if self.nv:
            b = prog.AddLinearEqualityConstraint(np.ones((3, self.nv)), np.zeros(3), xv)
            b.evaluator().set_description(
                "equilibrium: net wrench + gravity = k d (fx, fy, torque)"
            )
            bindings["equilibrium"].append(b)
        if n:
            b = prog.AddBoundingBoxConstraint(0.0, np.inf, f[:, 0])
            b.evaluator().set_description("unilateral: f_n >= 0 at " + ",".join(names))
            bindings["unilateral"].append(b)
        if self.nk:
            b = prog.AddLinearConstraint(
                np.ones((2 * self.nk, 2 * n)), self.fric_lb, self.fric_ub, fv
            )
            b.evaluator().set_description(
                "friction: +-f_t - mu f_n <= 0 at " + ",".join(names[i] for i in self.stick_list)
            )
            bindings["friction"].append(b)
        if self.ns:
            b = prog.AddLinearEqualityConstraint(np.ones((self.ns, 2 * n)), np.zeros(self.ns), fv)
            b.evaluator().set_description(
                "sliding: f_t + s mu f_n = 0 at " + ",".join(names[i] for i in self.slide_list)
            )
            bindings["sliding"].append(b)
        if pattern.bounded:
            for i in self.finger_list:
                b = prog.AddLorentzConeConstraint(_LORENTZ_A, np.array([1.0, 0.0, 0.0]), f[i])
                b.evaluator().set_description(f"finger_bound: |f| <= max_force at {names[i]}")
                bindings["finger_bound"].append(b)
        if self.k_bounded:
            b = prog.AddBoundingBoxConstraint(0.0, np.inf, k)
            b.evaluator().set_description("k_min: k >= k_min")
            bindings["k_min"].append(b)
        self.prog, self.f, self.k, self.bindings, self.cost = prog, f, k, bindings, cost
        self.eq_eval = bindings["equilibrium"][0].evaluator() if self.nv else None
        self.fric_eval = bindings["friction"][0].evaluator() if self.nk else None
        self.slide_eval = bindings["sliding"][0].evaluator() if self.ns else None
        self.cone_evals = [b.evaluator() for b in bindings["finger_bound"]]
        self.k_eval = bindings["k_min"][0].evaluator() if self.k_bounded else None

    def set_data(
        self,
        contacts: Sequence[ForceContact],
        mg: float,
        cx: float,
        cy: float,
        max_force: float | None,
        d: tuple[float, float, float] | None,
        k_min: float | None,
    ) -> None:
        """Writes one problem's data into the bindings (contacts of this layout's pattern)."""
        n = self.n
        if n:
            # Column 2i of E is the wrench about c of a unit normal force at contact i, column
            # 2i + 1 of a unit tangential force: Tc @ (the contacts' origin wrench blocks).
            np.concatenate([c._W0 for c in contacts], axis=1, out=self.W)
            Tc = self.Tc
            Tc[2, 0] = cy
            Tc[2, 1] = -cx
            np.matmul(Tc, self.W, out=self.E2n)
        if d is not None:
            self.kcol[:] = (-d[0], -d[1], -d[2])
        self.b[1] = self.mg = mg
        if self.nv:
            self.eq_eval.UpdateCoefficients(self.E, self.e)
        if self.nk:
            m = tuple([contacts[i]._fric[0] for i in self.stick_list])
            if m != self.mu_stick:
                self.A[self.fric_at] = -np.array(m + m)
                self.fric_eval.UpdateCoefficients(self.A, self.fric_lb, self.fric_ub)
                self.mu_stick = m
        if self.ns:
            m = tuple([contacts[i]._fric[0] * contacts[i]._fric[1] for i in self.slide_list])
            if m != self.mu_slide:
                self.S[self.slide_at] = m
                self.slide_eval.UpdateCoefficients(self.S, self.b[3 : self.ns3])
                self.mu_slide = m
        if self.bounded and max_force != self.max_force:
            cone_b = np.array([max_force, 0.0, 0.0])
            for ev in self.cone_evals:
                ev.UpdateCoefficients(_LORENTZ_A, cone_b)
            self.max_force = max_force
        if self.k_bounded and k_min != self.k_min:
            self.k_eval.set_bounds([k_min], [np.inf])
            self.k_min = k_min

    def residuals(self, x: np.ndarray) -> tuple[float, float, float]:
        """The ``(equilibrium, friction, bound)`` residuals of ``x`` for the current data."""
        xl = x.tolist()
        if not math.isfinite(sum(xl)):
            return math.inf, math.inf, math.inf
        v = (self.B @ x).tolist()
        eq = max(abs(v[0]), abs(v[1] - self.mg), abs(v[2]))
        ns3 = self.ns3
        fric = max(0.0, max(v[ns3:])) if self.n else 0.0
        if self.ns:
            fric = max(fric, max(map(abs, v[3:ns3])))
        bound = 0.0
        if self.bounded:
            top = max([math.hypot(xl[2 * i], xl[2 * i + 1]) for i in self.finger_list])
            bound = max(top - self.max_force, 0.0)
        if self.k_bounded:
            bound = max(bound, self.k_min - xl[2 * self.n])
        return eq, fric, bound

    def finish(
        self, result: MathematicalProgramResult, contacts: tuple[ForceContact, ...]
    ) -> ForceSolution:
        """The light :class:`ForceSolution` of ``result`` (a solve of :attr:`prog`)."""
        details = result.get_solver_details()
        status = details.status
        x = result.get_x_val()
        if result.is_success() or status == "AlmostSolved":
            r = self.residuals(x)
            ok = r[0] <= EQUILIBRIUM_TOL and r[1] <= CONE_TOL and r[2] <= CONE_TOL
            kind: SolutionStatus = "feasible" if ok else "numerical_failure"
            return ForceSolution(ok, kind, contacts, x, self.motion, r, status, details.solve_time)
        kind = "infeasible" if status in _INFEASIBLE else "numerical_failure"
        return ForceSolution(
            False, kind, contacts, x, self.motion, _NAN3, status, details.solve_time
        )

    def solve(self, contacts: tuple[ForceContact, ...]) -> ForceSolution:
        """Solves the program as its data stands (Drake's ``ClarabelSolver``)."""
        if not self.nv:
            # No contact and no k: only gravity, which nothing balances (Clarabel cannot take
            # an empty program).
            ok = not self.mg > 0.0
            kind: SolutionStatus = "feasible" if ok else "infeasible"
            status = "Solved" if ok else "PrimalInfeasible"
            return ForceSolution(
                ok, kind, contacts, _EMPTY, False, (self.mg, 0.0, 0.0), status, 0.0
            )
        return self.finish(_SOLVER.Solve(self.prog, None, None), contacts)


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
    pattern: _Pattern
    _layout: _Layout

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


def _handle(
    L: _Layout,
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


def _pattern_keys(contacts: Sequence[ForceContact]) -> tuple[tuple[bool, str], ...]:
    """Per contact (is finger, mode); checks the contacts' type and the names' uniqueness."""
    try:
        keys = tuple([c._key for c in contacts])
    except AttributeError:
        raise TypeError("contacts must be ForceContact instances") from None
    if len({c.name for c in contacts}) != len(keys):
        raise ValueError(f"contact names must be unique, got {[c.name for c in contacts]}")
    return keys


def _check_scalars(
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


def _check_point(p_WCm: np.ndarray) -> tuple[float, float]:
    try:
        cx, cy = np.asarray(p_WCm, dtype=float).reshape(-1).tolist()
    except (TypeError, ValueError):
        raise ValueError(f"p_WCm must be 2 finite numbers, got {p_WCm!r}") from None
    if not math.isfinite(cx + cy):
        raise ValueError(f"p_WCm must be 2 finite numbers, got {p_WCm!r}")
    return cx, cy


def _check_direction(direction: np.ndarray) -> tuple[float, float, float]:
    try:
        dx, dy, dt = np.asarray(direction, dtype=float).reshape(-1).tolist()
    except (TypeError, ValueError):
        raise ValueError(
            f"direction must be a non-zero [dx, dy, dtheta], got {direction!r}"
        ) from None
    if not math.isfinite(dx + dy + dt) or not (dx or dy or dt):
        raise ValueError(f"direction must be a non-zero [dx, dy, dtheta], got {direction!r}")
    return dx, dy, dt


def _build(
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None,
    k_min: float | None,
    pattern: _Pattern | None = None,
) -> ForceProgram:
    keys = _pattern_keys(contacts)
    motion = direction is not None
    k_min = _check_scalars(mass, gravity, max_force, motion, k_min)
    c = _check_point(p_WCm)
    d = _check_direction(direction) if motion else None
    if pattern is None:
        pattern = _Pattern(keys, motion, max_force is not None and any(fg for fg, _ in keys))
    cs = tuple(contacts)
    L = _Layout(pattern, [x.name for x in cs])
    L.set_data(cs, float(mass) * float(gravity), c[0], c[1], max_force, d, k_min)
    return _handle(L, cs, mass, gravity, c, max_force, d, k_min)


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
    return _build(contacts, mass, gravity, p_WCm, max_force, None, None)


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
    return _build(contacts, mass, gravity, p_WCm, max_force, direction, k_min)


# ------------------------------------------------------------------------------------ solving

_SOLVER = ClarabelSolver()


def _solve_raw(h: ForceProgram) -> ForceSolution:
    return h._layout.solve(h.contacts)


def solve(handle: ForceProgram, diagnose: bool = True) -> ForceSolution:
    """Solves a force program with :class:`ClarabelSolver`; never raises on solver failure.

    Args:
        handle: from :func:`build_stabilization_program` or :func:`build_motion_program`.
        diagnose: when infeasible, re-solve relaxed programs (without the finger bounds, with
            ``k`` free, without each friction cone, ...) to name the constraints at fault in
            ``reason``. Costs a few more solves, only for infeasible programs.
    """
    sol = _solve_raw(handle)
    if sol.status == "infeasible" and diagnose:
        sol = sol.with_note(diagnose_infeasibility(handle))
    return sol


def _relaxed(h: ForceProgram, what: str, index: int | None = None) -> ForceProgram:
    p = h.pattern
    max_force = h.max_force
    if what == "finger_bound":
        p = _Pattern(p.contacts, p.motion, False, p.k_bounded)
        max_force = None
    elif what == "k_min":
        p = _Pattern(p.contacts, p.motion, p.bounded, False)
    elif what == "friction":
        cs = tuple(
            (fg, "unlimited") if (index is None or i == index) else (fg, m)
            for i, (fg, m) in enumerate(p.contacts)
        )
        p = _Pattern(cs, p.motion, p.bounded, p.k_bounded)
    return _build(h.contacts, h.mass, h.gravity, h.p_WCm, max_force, h.direction, h.k_min, p)


def diagnose_infeasibility(handle: ForceProgram) -> str:
    """Names the constraints that make a force program infeasible, by relaxing them.

    Tries, each on its own: dropping the finger bounds, freeing ``k`` (motion programs), and
    dropping the friction cone or sliding equality of each contact in turn; reports the
    relaxations that restore feasibility with what the relaxed minimum-norm forces need.
    If none does, tries all friction at once; if even that fails, the contact normals cannot
    balance the wrench at all.
    """
    h = handle
    found: list[str] = []
    if h.pattern.bounded:
        s = _solve_raw(_relaxed(h, "finger_bound"))
        if s.feasible:
            F = s.f_W[h._layout.fingers]
            mags = np.hypot(F[:, 0], F[:, 1])
            j = int(np.argmax(mags))
            found.append(
                f"finger_bound: without it the minimum-norm forces need {mags[j]:.4g} N at "
                f"{h.names[h._layout.fingers[j]]} > max_force {h.max_force:g} N"
            )
    if h.pattern.motion:
        s = _solve_raw(_relaxed(h, "k_min"))
        if s.feasible:
            found.append(
                f"k_min: the contacts balance the wrench only with k = {s.k:.4g} < k_min "
                f"{h.k_min:.4g} (they cannot push along the direction)"
            )
    limited = [i for i, (_, m) in enumerate(h.pattern.contacts) if m in ("sticking", "sliding")]
    for i in limited:
        s = _solve_raw(_relaxed(h, "friction", i))
        if s.feasible:
            c = h.contacts[i]
            ft, fn = s.f_C[i, 1], s.f_C[i, 0]
            role = "friction" if c.mode == "sticking" else "sliding"
            found.append(
                f"{role}[{c.name}]: without it the forces need |f_t| = {abs(ft):.4g} N with "
                f"f_n = {fn:.4g} N (mu = {c.mu:g})"
            )
    if found:
        return "feasible after relaxing any one of: " + "; ".join(found)
    if limited and _solve_raw(_relaxed(h, "friction")).feasible:
        names = ",".join(h.names[i] for i in limited)
        return f"friction: only dropping the friction limits of several contacts ({names}) helps"
    return (
        "equilibrium: even with unlimited friction the contact normals cannot balance the "
        "wrench (too few contacts or normals that do not span it)"
    )


# ----------------------------------------------------------------------------- fast, cached


class ForceFeasibilitySolver:
    """Solves many small force programs fast by reusing one program per contact pattern.

    The pattern is the sequence of (finger or not, sticking or sliding) over the contacts, plus
    whether it is a motion program and whether fingers are bounded. A cached program has its
    binding coefficients overwritten (one ``UpdateCoefficients`` per binding whose data
    changed) before each solve with Drake's :class:`ClarabelSolver`; answers equal those of a
    freshly built program. Results are light :class:`ForceSolution` objects (forces decoded
    when read); the residual checks run only on answers the solver reports solved.

    Attributes:
        programs_solved: number of programs solved.
        clarabel_time_s: sum of Clarabel's own solve times.
        total_time_s: wall time spent in :meth:`stabilize` and :meth:`move`.
        diagnose: whether infeasible answers get a diagnosed reason (a few extra solves each).
    """

    def __init__(self, diagnose: bool = False) -> None:
        self.diagnose = diagnose
        self.programs_solved = 0
        self.clarabel_time_s = 0.0
        self.total_time_s = 0.0
        self._cache: dict[tuple, _Layout] = {}
        self._scalars: dict[tuple, float | None] = {}

    @property
    def cache_size(self) -> int:
        return len(self._cache)

    def reset_counters(self) -> None:
        self.programs_solved = 0
        self.clarabel_time_s = 0.0
        self.total_time_s = 0.0

    def stabilize(
        self,
        contacts: Sequence[ForceContact],
        mass: float,
        gravity: float,
        p_WCm: np.ndarray,
        max_force: float | None,
    ) -> ForceSolution:
        """As ``solve(build_stabilization_program(...))``, on a cached program."""
        return self._run(contacts, mass, gravity, p_WCm, max_force, None, None)

    def move(
        self,
        contacts: Sequence[ForceContact],
        mass: float,
        gravity: float,
        p_WCm: np.ndarray,
        max_force: float | None,
        direction: np.ndarray,
        k_min: float | None = None,
    ) -> ForceSolution:
        """As ``solve(build_motion_program(...))``, on a cached program."""
        if direction is None:
            raise ValueError("direction must be a non-zero [dx, dy, dtheta], got None")
        return self._run(contacts, mass, gravity, p_WCm, max_force, direction, k_min)

    def _layout(
        self, keys: tuple, motion: bool, bounded: bool, contacts: Sequence[ForceContact]
    ) -> _Layout:
        ck = (keys, motion, bounded)
        L = self._cache.get(ck)
        if L is None:
            pattern = _Pattern(keys, motion, bounded and any(fg for fg, _ in keys))
            L = _Layout(pattern, [x.name for x in contacts])
            self._cache[ck] = L
        return L

    def _run(self, contacts, mass, gravity, p_WCm, max_force, direction, k_min) -> ForceSolution:
        t0 = time.perf_counter()
        keys = _pattern_keys(contacts)
        motion = direction is not None
        memo = (mass, gravity, max_force, motion, k_min)
        km = self._scalars.get(memo, _UNSET)
        if km is _UNSET:
            km = _check_scalars(mass, gravity, max_force, motion, k_min)
            if len(self._scalars) > 64:
                self._scalars.clear()
            self._scalars[memo] = km
        cx, cy = _check_point(p_WCm)
        d = _check_direction(direction) if motion else None
        L = self._cache.get((keys, motion, max_force is not None))
        if L is None:
            L = self._layout(keys, motion, max_force is not None, contacts)
        cs = tuple(contacts)
        L.set_data(cs, mass * gravity, cx, cy, max_force, d, km)
        sol = L.solve(cs)
        self.programs_solved += 1
        self.clarabel_time_s += sol.solve_time_s
        if self.diagnose and sol.status == "infeasible":
            h = _handle(L, cs, mass, gravity, (cx, cy), max_force, d, km)
            sol = sol.with_note(diagnose_infeasibility(h))
        self.total_time_s += time.perf_counter() - t0
        return sol


# --------------------------------------------------------------------------- static stability


def static_stability(scenario: Scenario, X_WO: Pose, state: ContactState) -> ForceSolution:
    """Stabilisation QP of the object at ``X_WO`` on its environment contacts only (no fingers).

    Uses ``scenario.object.mass``, ``scenario.gravity``, the object-frame origin as centre of
    mass and ``scenario.friction`` per obstacle.
    """
    contacts = environment_force_contacts(scenario, X_WO, state)
    X = np.asarray(X_WO, dtype=float)
    h = build_stabilization_program(contacts, scenario.object.mass, scenario.gravity, X[:2], None)
    return solve(h)


def is_statically_stable(scenario: Scenario, X_WO: Pose, state: ContactState) -> bool:
    """Whether environment contacts alone can hold the object at ``X_WO`` against gravity."""
    return static_stability(scenario, X_WO, state).feasible


# ---------------------------------------------------------------------------- independent check


def check_forces(
    contacts: Sequence[ForceContact],
    forces_W: np.ndarray,
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None = None,
    k: float | None = None,
    k_min: float = 0.0,
    eq_tol: float = EQUILIBRIUM_TOL,
    cone_tol: float = CONE_TOL,
) -> list[str]:
    """Every way world forces ``forces_W`` (n, 2) on ``contacts`` violate eqs. (1)-(3).

    Plain numpy, independent of the program builders. Checks the force and torque balance
    (eq. 1, or eq. 3 with ``k`` and ``direction``: then ``k > k_min`` too), ``f . n >= 0``, the
    friction cone ``|f . t| <= mu f . n`` of sticking contacts, ``f . s = -mu f . n`` of sliding
    contacts (``s`` the unit tangent along the slip) and ``|f| <= max_force`` (Euclidean) for
    fingers. Returns readable messages; empty when every check passes.
    """
    out: list[str] = []
    F = np.asarray(forces_W, dtype=float).reshape(-1, 2) if len(contacts) else np.zeros((0, 2))
    if F.shape != (len(contacts), 2):
        return [f"expected {len(contacts)} forces, got array of shape {np.shape(forces_W)}"]
    if not np.all(np.isfinite(F)):
        return ["forces are not all finite"]
    c = np.asarray(p_WCm, dtype=float)
    net = np.array([0.0, -mass * gravity])
    torque = 0.0
    for cp, f in zip(contacts, F, strict=True):
        net = net + f
        r = cp.p_W - c
        torque += float(r[0] * f[1] - r[1] * f[0])
    want = np.zeros(3)
    if direction is not None:
        if k is None:
            return ["a motion check needs k"]
        want = k * np.asarray(direction, dtype=float)
        if not k > k_min - cone_tol or not k > 0.0:
            out.append(f"k = {k:.6g} is not positive (k_min {k_min:g})")
    res = np.array([net[0], net[1], torque]) - want
    for label, v in zip(("force x", "force y", "torque"), res, strict=True):
        if abs(v) > eq_tol:
            out.append(f"equilibrium {label} residual {v:.3g} > {eq_tol:g}")
    for cp, f in zip(contacts, F, strict=True):
        fn = float(f @ cp.n_W)
        ft = float(f @ cp.t_W)
        if fn < -cone_tol:
            out.append(f"{cp.name}: normal force {fn:.6g} < 0 (pulls)")
        if cp.mode == "sticking" and abs(ft) > cp.mu * fn + cone_tol:
            out.append(f"{cp.name}: |f_t| = {abs(ft):.6g} > mu f_n = {cp.mu * fn:.6g}")
        if cp.mode == "sliding":
            s = cp.slide_dir_W / np.hypot(*cp.slide_dir_W)
            along = float(f @ s)
            if abs(along + cp.mu * fn) > cone_tol:
                out.append(
                    f"{cp.name}: sliding friction along the slip {along:.6g} != -mu f_n = "
                    f"{-cp.mu * fn:.6g}"
                )
        if cp.kind == "finger" and max_force is not None:
            mag = float(np.hypot(*f))
            if mag > max_force + cone_tol:
                out.append(f"{cp.name}: |f| = {mag:.6g} > max_force {max_force:g}")
    return out
