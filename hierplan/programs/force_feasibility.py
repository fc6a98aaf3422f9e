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
* Breaking environment contacts are dropped by the caller (the builders take only sticking and
  sliding contacts); :func:`environment_force_contacts` drops them given a
  :class:`~hierplan.motion.Motion`.

:class:`ForceFeasibilitySolver` is the fast path for the many small QPs of the robot-contact
stage: one cached program per contact pattern, updated in place. :func:`check_forces` is an
independent numpy checker of a force set (no Drake).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydrake.solvers import (
    Binding,
    ClarabelSolver,
    MathematicalProgram,
    MathematicalProgramResult,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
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

_ROLES = ("equilibrium", "friction", "unilateral", "sliding", "finger_bound", "k_min")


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
                "(breaking contacts are dropped before building a force program)"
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
        # Plain floats for the program builders' fast path.
        row = (float(p[0]), float(p[1]), float(n[0]), float(n[1]), self.mu, self.slide_sign)
        object.__setattr__(self, "_row", row)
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


def environment_force_contacts(
    scenario: Scenario, X_WO: Pose, state: ContactState, motion: Motion | None = None
) -> list[ForceContact]:
    """The environment's point contacts through ``state`` at ``X_WO`` as force contacts.

    Names are ``<obstacle>:<i>`` with ``i`` counting that obstacle's points. Without a motion
    every contact sticks. With a motion, each contact's mode comes from
    :meth:`Motion.contact_mode`: breaking contacts are dropped, sliding ones get the point's
    velocity as ``slide_dir_W``.

    Raises:
        ValueError: if a contact would penetrate its obstacle during ``motion`` (such a motion is
            not a valid object-pose edge).
    """
    from hierplan.contacts import environment_contact_points

    out: list[ForceContact] = []
    count: dict[str, int] = {}
    for cp in environment_contact_points(scenario, X_WO, state):
        i = count.get(cp.obstacle, 0)
        count[cp.obstacle] = i + 1
        name = f"{cp.obstacle}:{i}"
        mu = scenario.friction[cp.obstacle]
        if motion is None:
            out.append(ForceContact(name, cp.p_W, cp.n_W, mu))
            continue
        mode = motion.contact_mode(cp)
        if mode is None:
            raise ValueError(f"contact {name} at {cp.p_W} would penetrate {cp.obstacle}")
        if mode == "breaking":
            continue
        slide = motion.point_velocity(cp.p_W) if mode == "sliding" else None
        out.append(ForceContact(name, cp.p_W, cp.n_W, mu, "environment", mode, slide))
    return out


# ---------------------------------------------------------------------------------- solutions


@dataclass(frozen=True, eq=False)
class ForceSolution:
    """The decoded answer of a force program; truthy when feasible.

    Attributes:
        feasible: the solver found forces and they pass the residual checks below.
        status: ``feasible``, ``infeasible`` (the constraints admit no forces) or
            ``numerical_failure`` (the solver stopped without an answer, or its answer failed
            the residual checks).
        reason: why it is not feasible (empty when feasible).
        names: contact names, in the program's order.
        f_C: (n, 2) forces ``(f_n, f_t)`` in the contact frames (NaN when not feasible).
        f_W: (n, 2) world-frame forces on the object (NaN when not feasible).
        k: eq. (3)'s scale for a motion program; ``None`` for a stabilisation program.
        cost: ``f^T f``.
        equilibrium_residual: largest component of the wrench residual (N and N m).
        friction_violation: worst violation of ``f_n >= 0``, the friction cones and the sliding
            equalities (N).
        bound_violation: worst violation of ``|f_W| <= max_force`` and ``k >= k_min``.
        solver_status: Clarabel's own status (``Solved``, ``PrimalInfeasible``, ...).
        solve_time_s: Clarabel's own solve time.
    """

    feasible: bool
    status: SolutionStatus
    reason: str
    names: tuple[str, ...]
    f_C: np.ndarray
    f_W: np.ndarray
    k: float | None
    cost: float
    equilibrium_residual: float
    friction_violation: float
    bound_violation: float
    solver_status: str
    solve_time_s: float

    def __bool__(self) -> bool:
        return self.feasible

    def force(self, name: str) -> np.ndarray:
        """World force of the contact called ``name``; ``KeyError`` if there is none."""
        try:
            return self.f_W[self.names.index(name)]
        except ValueError:
            raise KeyError(name) from None


# ---------------------------------------------------------------------------------- programs


@dataclass(frozen=True)
class _Pattern:
    """What fixes a program's structure: per contact (is finger, friction mode), and flags.

    A friction mode of ``unlimited`` (no friction row) exists only in relaxed programs built to
    diagnose infeasibility.
    """

    contacts: tuple[tuple[bool, str], ...]
    motion: bool
    bounded: bool
    k_bounded: bool = True


class _Layout:
    """Index arrays and preallocated coefficient matrices of one program pattern.

    ``B`` stacks, over the decision vector ``x = (f, k)``: the equilibrium rows (3), the sliding
    rows, the friction rows and the ``-f_n <= 0`` rows; ``B x - b`` is zero on the first two
    groups and non-positive on the last two at a solution. ``E`` (equilibrium and sliding) and
    ``A_le`` (friction and unilateral, over ``f``) are views of it, rewritten in place by
    :func:`_set_data` and copied into the bindings.
    """

    def __init__(self, pattern: _Pattern) -> None:
        n = len(pattern.contacts)
        modes = [m for _, m in pattern.contacts]
        self.n = n
        self.nv = 2 * n + int(pattern.motion)
        self.stick = np.array([i for i, m in enumerate(modes) if m == "sticking"], dtype=int)
        self.slide = np.array([i for i, m in enumerate(modes) if m == "sliding"], dtype=int)
        self.fingers = np.array([i for i, (fg, _) in enumerate(pattern.contacts) if fg], int)
        self.finger_list = [int(i) for i in self.fingers]
        ns, nk = len(self.slide), len(self.stick)
        self.ns = ns
        self.B = np.zeros((3 + ns + 2 * nk + n, self.nv))
        self.b = np.zeros(3 + ns + 2 * nk + n)
        self.E = self.B[: 3 + ns]
        self.e = self.b[: 3 + ns]
        self.A_le = self.B[3 + ns :, : 2 * n]
        rows = np.arange(ns)
        self.E[3 + rows, 2 * self.slide + 1] = 1.0
        self.slide_at = (3 + rows, 2 * self.slide)
        j = np.arange(nk)
        self.A_le[2 * j, 2 * self.stick + 1] = 1.0
        self.A_le[2 * j + 1, 2 * self.stick + 1] = -1.0
        self.fric_at = (np.concatenate([2 * j, 2 * j + 1]), np.tile(2 * self.stick, 2))
        self.A_le[2 * nk + np.arange(n), 2 * np.arange(n)] = -1.0
        self.fric_lb = np.full(2 * nk, -np.inf)
        self.fric_ub = np.zeros(2 * nk)
        self.stick_list = [int(i) for i in self.stick]
        self.slide_list = [int(i) for i in self.slide]
        self.mu_stick: tuple[float, ...] | None = None
        self.mu_slide: tuple[float, ...] | None = None
        self.N = np.zeros((n, 2))
        self.T = np.zeros((n, 2))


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
        mass, gravity, p_WCm, max_force, direction, k_min: the data the program encodes.
    """

    prog: MathematicalProgram
    f: np.ndarray
    k: object | None
    bindings: dict[str, list[Binding]]
    cost: Binding | None
    contacts: tuple[ForceContact, ...]
    mass: float
    gravity: float
    p_WCm: np.ndarray
    max_force: float | None
    direction: np.ndarray | None
    k_min: float | None
    pattern: _Pattern = field(repr=False)
    _layout: _Layout = field(repr=False, default=None)
    names: tuple[str, ...] = ()

    @property
    def num_contacts(self) -> int:
        return len(self.contacts)

    def residuals(self, x: np.ndarray) -> tuple[float, float, float]:
        """The ``(equilibrium, friction, bound)`` residuals of ``x``, as in ForceSolution."""
        L = self._layout
        v = (L.B @ x - L.b).tolist()
        if not math.isfinite(sum(v) + sum(x.tolist())):
            return math.inf, math.inf, math.inf
        eq = max(abs(v[0]), abs(v[1]), abs(v[2]))
        fric = max(v[3 + L.ns :], default=0.0)
        if L.ns:
            fric = max(fric, max(abs(r) for r in v[3 : 3 + L.ns]))
        fric = max(fric, 0.0)
        bound = 0.0
        if self.pattern.bounded:
            xs = x.tolist()
            top = max(math.hypot(xs[2 * i], xs[2 * i + 1]) for i in L.finger_list)
            bound = max(top - self.max_force, 0.0)
        if self.pattern.motion and self.pattern.k_bounded:
            bound = max(bound, self.k_min - float(x[2 * L.n]))
        return eq, fric, bound

    def decode(self, result: MathematicalProgramResult) -> ForceSolution:
        """The :class:`ForceSolution` of a result of solving :attr:`prog`.

        Feasible iff the solver reports success (or Clarabel's ``AlmostSolved``) *and* the
        decoded forces meet ``EQUILIBRIUM_TOL`` and ``CONE_TOL``; infeasible iff Clarabel reports
        (almost) primal infeasibility; otherwise a numerical failure.
        """
        details = result.get_solver_details()
        status, solve_time = details.status, details.solve_time
        return self._decode(result.get_x_val(), result.is_success(), status, solve_time)

    def _decode(
        self, x: np.ndarray, success: bool, solver_status: str, solve_time: float
    ) -> ForceSolution:
        L = self._layout
        n = L.n
        names = self.names
        eq, fric, bound = self.residuals(x)
        accurate = eq <= EQUILIBRIUM_TOL and fric <= CONE_TOL and bound <= CONE_TOL
        almost = solver_status == "AlmostSolved"
        if (success or almost) and accurate and math.isfinite(eq + fric + bound):
            f_C = x[: 2 * n].reshape(n, 2)
            f_W = f_C[:, :1] * L.N + f_C[:, 1:] * L.T
            k = float(x[2 * n]) if self.pattern.motion else None
            cost = float(x[: 2 * n] @ x[: 2 * n])
            return ForceSolution(
                True, "feasible", "", names, f_C, f_W, k, cost, eq, fric, bound,
                solver_status, solve_time,
            )  # fmt: skip
        if solver_status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            status: SolutionStatus = "infeasible"
            reason = f"the constraints admit no forces (Clarabel: {solver_status})"
        elif success or almost:
            status = "numerical_failure"
            reason = (
                f"Clarabel returned {solver_status} but the forces miss the tolerances: "
                f"equilibrium {eq:.3g} (tol {EQUILIBRIUM_TOL:g}), friction {fric:.3g}, "
                f"bounds {bound:.3g} (tol {CONE_TOL:g})"
            )
        else:
            status = "numerical_failure"
            reason = f"Clarabel stopped without a solution: {solver_status}"
        nan = np.full((n, 2), np.nan)
        k_nan = math.nan if self.pattern.motion else None
        return ForceSolution(
            False, status, reason, names, nan, nan.copy(), k_nan, math.nan, eq, fric, bound,
            solver_status, solve_time,
        )  # fmt: skip


def _validate(
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None,
    k_min: float | None,
) -> tuple[np.ndarray, np.ndarray | None, float | None, _Pattern]:
    """Checks the input; returns ``p_WCm`` and ``direction`` as arrays, ``k_min`` and the
    program pattern."""
    if not all(isinstance(c, ForceContact) for c in contacts):
        raise TypeError("contacts must be ForceContact instances")
    if len({c.name for c in contacts}) != len(contacts):
        raise ValueError(f"contact names must be unique, got {[c.name for c in contacts]}")
    if not (math.isfinite(mass) and mass > 0.0):
        raise ValueError(f"mass must be finite and > 0, got {mass!r}")
    if not (math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be finite and >= 0 (it acts along -y), got {gravity!r}")
    c = np.asarray(p_WCm, dtype=float)
    if c.shape != (2,) or not math.isfinite(c[0] + c[1]):
        raise ValueError(f"p_WCm must be 2 finite numbers, got {p_WCm!r}")
    if max_force is not None and not (max_force > 0.0):
        raise ValueError(f"max_force must be > 0 or None (unbounded), got {max_force!r}")
    d = None
    if direction is not None:
        d = np.asarray(direction, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.any(d != 0.0):
            raise ValueError(f"direction must be a non-zero [dx, dy, dtheta], got {direction!r}")
        if k_min is None:
            k_min = K_MIN_FRACTION * mass * gravity
        if not (math.isfinite(k_min) and k_min > 0.0):
            raise ValueError(
                f"k_min must be finite and > 0, got {k_min!r} (pass it if gravity is 0)"
            )
    keys = tuple(x._key for x in contacts)
    bounded = max_force is not None and any(fg for fg, _ in keys)
    return c, d, k_min, _Pattern(keys, d is not None, bounded)


def _structure(pattern: _Pattern, names: Sequence[str]) -> ForceProgram:
    """A program with the pattern's structure; coefficients are set by :func:`_set_data`."""
    L = _Layout(pattern)
    n = L.n
    prog = MathematicalProgram()
    # One vector, so that the decision-variable order is (f_n_0, f_t_0, f_n_1, ...).
    fv = prog.NewContinuousVariables(2 * n, "f")
    f = fv.reshape(n, 2)
    k = prog.NewContinuousVariables(1, "k")[0] if pattern.motion else None
    xv = np.append(fv, k) if pattern.motion else fv
    bindings: dict[str, list[Binding]] = {r: [] for r in _ROLES}
    cost = None
    if n:
        cost = prog.AddQuadraticCost(2.0 * np.eye(2 * n), np.zeros(2 * n), fv, is_convex=True)
        cost.evaluator().set_description("min f^T f")
    if L.nv:
        b = prog.AddLinearEqualityConstraint(np.ones((3, L.nv)), np.zeros(3), xv)
        b.evaluator().set_description("equilibrium: net wrench + gravity = k d (fx, fy, torque)")
        bindings["equilibrium"].append(b)
    if n:
        b = prog.AddBoundingBoxConstraint(0.0, np.inf, f[:, 0])
        b.evaluator().set_description("unilateral: f_n >= 0 at " + ",".join(names))
        bindings["unilateral"].append(b)
    if len(L.stick):
        rows = 2 * len(L.stick)
        b = prog.AddLinearConstraint(np.ones((rows, 2 * n)), L.fric_lb, L.fric_ub, fv)
        b.evaluator().set_description(
            "friction: +-f_t - mu f_n <= 0 at " + ",".join(names[i] for i in L.stick)
        )
        bindings["friction"].append(b)
    if len(L.slide):
        ns = len(L.slide)
        b = prog.AddLinearEqualityConstraint(np.ones((ns, 2 * n)), np.zeros(ns), fv)
        b.evaluator().set_description(
            "sliding: f_t + s mu f_n = 0 at " + ",".join(names[i] for i in L.slide)
        )
        bindings["sliding"].append(b)
    if pattern.bounded:
        for i in L.fingers:
            b = prog.AddLorentzConeConstraint(_LORENTZ_A, np.array([1.0, 0.0, 0.0]), f[i])
            b.evaluator().set_description(f"finger_bound: |f| <= max_force at {names[i]}")
            bindings["finger_bound"].append(b)
    if pattern.motion and pattern.k_bounded:
        b = prog.AddBoundingBoxConstraint(0.0, np.inf, k)
        b.evaluator().set_description("k_min: k >= k_min")
        bindings["k_min"].append(b)
    return ForceProgram(
        prog, f, k, bindings, cost, (), 0.0, 0.0, np.zeros(2), None, None, None, pattern, L
    )


_LORENTZ_A = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
_PERP = np.array([-1.0, 1.0])  # [n_y, n_x] * _PERP = t


def _set_data(
    h: ForceProgram,
    contacts: Sequence[ForceContact],
    mass: float,
    gravity: float,
    p_WCm: np.ndarray,
    max_force: float | None,
    direction: np.ndarray | None,
    k_min: float | None,
) -> None:
    """Writes the problem data into the coefficients of ``h``'s bindings (same pattern).

    Coefficients that did not change since the last call (friction, bounds) are not rewritten.
    """
    L = h._layout
    n = L.n
    rows = [c._row for c in contacts]
    if n:
        D = np.array(rows)
        N = D[:, 2:4]
        L.N = N
        L.T = N[:, ::-1] * _PERP
        R = D[:, :2] - p_WCm
        # Column 2i of E is the wrench of a unit normal force at contact i, column 2i+1 of a unit
        # tangential force (t = [-n_y, n_x]); r x n = r_x n_y - r_y n_x and r x t = r . n.
        E = L.E
        E[:2, 0 : 2 * n : 2] = N.T
        E[:2, 1 : 2 * n : 2] = L.T.T
        E[2, 0 : 2 * n : 2] = R[:, 0] * N[:, 1] - R[:, 1] * N[:, 0]
        E[2, 1 : 2 * n : 2] = (R * N).sum(axis=1)
    if h.pattern.motion:
        L.E[:3, 2 * n] = -direction
    L.e[1] = mass * gravity
    if L.nv:
        h.bindings["equilibrium"][0].evaluator().UpdateCoefficients(L.E[:3], L.e[:3])
    if len(L.stick):
        m = tuple(rows[i][4] for i in L.stick_list)
        if m != L.mu_stick:
            L.A_le[L.fric_at] = -np.array(m + m)
            h.bindings["friction"][0].evaluator().UpdateCoefficients(
                L.A_le[: 2 * len(L.stick)], L.fric_lb, L.fric_ub
            )
            L.mu_stick = m
    if len(L.slide):
        m = tuple(rows[i][4] * rows[i][5] for i in L.slide_list)
        if m != L.mu_slide:
            L.E[L.slide_at] = m
            h.bindings["sliding"][0].evaluator().UpdateCoefficients(L.E[3:, : 2 * n], L.e[3:])
            L.mu_slide = m
    if h.pattern.bounded and max_force != h.max_force:
        b = np.array([max_force, 0.0, 0.0])
        for bnd in h.bindings["finger_bound"]:
            bnd.evaluator().UpdateCoefficients(_LORENTZ_A, b)
    if h.bindings["k_min"] and k_min != h.k_min:
        h.bindings["k_min"][0].evaluator().set_bounds([k_min], [np.inf])
    h.contacts = tuple(contacts)
    h.names = tuple(c.name for c in contacts)
    h.mass, h.gravity, h.p_WCm = mass, gravity, p_WCm
    h.max_force, h.direction, h.k_min = max_force, direction, k_min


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
    c, d, k_min, default = _validate(contacts, mass, gravity, p_WCm, max_force, direction, k_min)
    pattern = pattern or default
    h = _structure(pattern, [x.name for x in contacts])
    _set_data(h, contacts, float(mass), float(gravity), c, max_force, d, k_min)
    return h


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
        contacts: the point contacts (fingers and environment; no breaking ones).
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

    Breaking environment contacts must be left out of ``contacts`` by the caller; sliding ones
    carry ``mode="sliding"`` and their slip direction, and get the sliding equality in place of
    the friction cone, so the tangential force on the object opposes the slip.

    Args:
        contacts: sticking and sliding point contacts.
        mass, gravity, p_WCm, max_force: as in :func:`build_stabilization_program`.
        direction: the desired motion direction ``[dx, dy, dtheta]`` (non-zero).
        k_min: lower bound of ``k`` (> 0); default ``K_MIN_FRACTION * mass * gravity``.

    Raises:
        ValueError, TypeError: for malformed input.
    """
    return _build(contacts, mass, gravity, p_WCm, max_force, direction, k_min)


# ------------------------------------------------------------------------------------ solving

_SOLVER = ClarabelSolver()


def _solve_raw(h: ForceProgram) -> ForceSolution:
    if h.prog.num_vars() == 0:
        # No contact and no k: only gravity, which nothing balances (Clarabel cannot take an
        # empty program).
        return h._decode(
            np.zeros(0), False, "PrimalInfeasible" if h.mass * h.gravity > 0 else "Solved", 0.0
        )
    result = _SOLVER.Solve(h.prog, None, None)
    return h.decode(result)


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
        sol = _with_reason(sol, diagnose_infeasibility(handle))
    return sol


def _with_reason(sol: ForceSolution, reason: str) -> ForceSolution:
    from dataclasses import replace

    return replace(sol, reason=f"{sol.reason}; {reason}")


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
    binding coefficients overwritten (``UpdateCoefficients``) before each solve; answers equal
    those of a freshly built program.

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
        self._cache: dict[_Pattern, ForceProgram] = {}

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
        return self._run(contacts, mass, gravity, p_WCm, max_force, direction, k_min)

    def _run(self, contacts, mass, gravity, p_WCm, max_force, direction, k_min) -> ForceSolution:
        t0 = time.perf_counter()
        c, d, k_min, pattern = _validate(
            contacts, mass, gravity, p_WCm, max_force, direction, k_min
        )
        h = self._cache.get(pattern)
        if h is None:
            h = _structure(pattern, [x.name for x in contacts])
            self._cache[pattern] = h
        _set_data(h, contacts, float(mass), float(gravity), c, max_force, d, k_min)
        sol = _solve_raw(h)
        self.programs_solved += 1
        self.clarabel_time_s += sol.solve_time_s
        if sol.status == "infeasible" and self.diagnose:
            sol = _with_reason(sol, diagnose_infeasibility(h))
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
