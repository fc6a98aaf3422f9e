"""The contact-force QP of the execution controller: finger forces that give the object a
desired wrench, given the environment contacts it rests on.

At every control update the controller (:mod:`hierplan.execution.controller`) asks for the
finger forces ``f_i`` that, with the environment's contact forces ``lambda_j`` and gravity,
give the object the wrench ``W_des = M a_des`` of its pose feedback, staying close to the
plan's forces. Conventions as in :mod:`hierplan.programs.force_feasibility`: world frame, every
contact has a unit normal ``n`` pointing into the object and the tangent ``t = [-n_y, n_x]``;
its force is ``f_n n + f_t t``; wrenches are taken about the centre of mass ``p_WCm``,
``[f; (p - p_WCm) x f]`` with ``a x b = a_x b_y - a_y b_x``.

The environment's forces are variables of the QP: a sticking contact (a pivot, a face at rest)
pushes anywhere in its friction cone, a sliding one only on the edge of its cone that opposes
the slip. So the environment takes the wrench components it constrains (a pivot's reaction,
the normal force under a sliding corner) and the fingers are left with those it cannot give:
the torque about a pivot, the push along a slide against a friction that their own normal
forces change.

A program depends on its contacts' *pattern* (roles, friction coefficients, slip directions)
only through its constraints; positions, normals, reference forces and ``W_des`` enter the cost
alone. :class:`WrenchSolver` keeps one program per pattern and rewrites the cost's
coefficients in place (:meth:`WrenchProgram.set_problem`), which is what makes a QP per 5 ms
control update affordable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydrake.solvers import Binding, ClarabelSolver, MathematicalProgram, MathematicalProgramResult

ContactRole = Literal["finger", "sticking", "sliding"]


@dataclass(frozen=True)
class WrenchContact:
    """A point contact of the wrench QP, world frame.

    Attributes:
        name: unique within a program (``finger0``, ``table:0``); names its variables.
        p_W: contact point.
        n_W: unit normal into the object.
        mu: friction coefficient the contact's force is held to (for a finger, its own
            coefficient times a margin).
        role: ``finger`` (bounded in magnitude, a smallest normal force), ``sticking``
            environment contact (anywhere in its cone) or ``sliding`` one (on the cone's edge
            against the slip).
        slip_sign: for ``sliding``: ``+1`` when the object point slips along ``+t``, ``-1``
            along ``-t``; 0 otherwise.
        f_ref_W: for a finger, the force the cost draws it towards (the plan's).
    """

    name: str
    p_W: np.ndarray
    n_W: np.ndarray
    mu: float
    role: ContactRole
    slip_sign: float = 0.0
    f_ref_W: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.role not in ("finger", "sticking", "sliding"):
            raise ValueError(f"contact {self.name!r}: unknown role {self.role!r}")
        if self.role == "finger" and self.f_ref_W is None:
            raise ValueError(f"finger contact {self.name!r} needs f_ref_W")
        if self.role == "sliding" and self.slip_sign not in (-1.0, 1.0):
            raise ValueError(f"sliding contact {self.name!r} needs slip_sign +-1")
        if not self.mu >= 0:
            raise ValueError(f"contact {self.name!r}: mu must be >= 0, got {self.mu!r}")
        n = np.asarray(self.n_W, float)
        if n.shape != (2,) or abs(float(np.hypot(*n)) - 1.0) > 1e-6:
            raise ValueError(f"contact {self.name!r}: n_W must be a unit 2-vector")

    @property
    def t_W(self) -> np.ndarray:
        return np.array([-self.n_W[1], self.n_W[0]])

    @property
    def pattern(self) -> tuple[str, float, float]:
        """What the program's constraints depend on."""
        return (self.role, float(self.mu), float(self.slip_sign))

    def wrench_columns(self, p_WCm: np.ndarray) -> np.ndarray:
        """``(3, 2)``: the object wrench per unit ``(f_n, f_t)``."""
        r = np.asarray(self.p_W, float) - p_WCm
        n, t = np.asarray(self.n_W, float), self.t_W
        return np.array(
            [
                [n[0], t[0]],
                [n[1], t[1]],
                [r[0] * n[1] - r[1] * n[0], r[0] * t[1] - r[1] * t[0]],
            ]
        )


@dataclass(frozen=True)
class WrenchWeights:
    """Scalars of a wrench QP.

    Attributes:
        torque_scale: length (m) weighing torque against force errors: ``Q = diag(1, 1,
            1 / torque_scale^2)``.
        f_max: bound of a finger force's magnitude (N).
        n_min: smallest normal force of a finger (N): it stays in touch.
        reference_weight: weight of the pull towards each finger's ``f_ref_W``.
        environment_weight: small weight on environment forces (a unique solution).
        support_fraction: the environment contacts together should carry at least this
            fraction of the weight ``m g`` in normal force (a soft target: the shortfall is a
            cost); 0: no target.
        support_weight: weight of the squared shortfall (per N^2).
    """

    torque_scale: float
    f_max: float
    n_min: float
    reference_weight: float
    environment_weight: float = 1e-4
    support_fraction: float = 0.0
    support_weight: float = 0.5

    def __post_init__(self) -> None:
        if not self.torque_scale > 0:
            raise ValueError(f"torque_scale must be positive, got {self.torque_scale!r}")
        if not 0 <= self.n_min <= self.f_max:
            raise ValueError(f"need 0 <= n_min <= f_max, got {self.n_min!r}, {self.f_max!r}")
        if not (self.reference_weight >= 0 and self.environment_weight > 0):
            raise ValueError("reference_weight must be >= 0 and environment_weight > 0")
        if not (0 <= self.support_fraction < 1 and self.support_weight >= 0):
            raise ValueError(
                "need 0 <= support_fraction < 1 and support_weight >= 0, got "
                f"{self.support_fraction!r}, {self.support_weight!r}"
            )


@dataclass(frozen=True)
class WrenchSolution:
    """The decoded answer (rows in program order).

    Attributes:
        success: the solver succeeded.
        status: the solver's status name.
        names: contact names.
        f_W: ``(n, 2)`` forces on the object.
        wrench_error: ``W(f) - W_des`` (N, N, N m).
    """

    success: bool
    status: str
    names: tuple[str, ...]
    f_W: np.ndarray
    wrench_error: np.ndarray

    def __bool__(self) -> bool:
        return self.success

    def force(self, name: str) -> np.ndarray:
        """The force of contact ``name`` (world, on the object)."""
        return self.f_W[self.names.index(name)]


@dataclass
class WrenchProgram:
    """The handle of a built wrench QP (nothing solved yet).

    Attributes:
        prog: the program.
        contacts: its contacts, in variable order (those of the last :meth:`set_problem`).
        f_C: ``(n, 2)`` decision variables ``(f_n, f_t)`` per contact.
        shortfall: the slack ``s`` of the support target (``None`` without one: no
            environment contact, or ``support_fraction`` 0).
        bindings: constraints and the cost by role: ``cost``, ``friction``, ``sliding``,
            ``unilateral``, ``finger_bound``, ``support``.
        weights: the QP's scalars.
        A: ``(3, 2n)`` wrench map, ``W = A x + w_gravity``.
        w_gravity: gravity's wrench.
        W_des: the desired wrench.
    """

    prog: MathematicalProgram
    contacts: tuple[WrenchContact, ...]
    f_C: np.ndarray
    bindings: dict[str, list[Binding]]
    weights: WrenchWeights
    A: np.ndarray
    w_gravity: np.ndarray
    W_des: np.ndarray
    shortfall: object | None = None

    @property
    def pattern(self) -> tuple[tuple[str, float, float], ...]:
        return tuple(c.pattern for c in self.contacts)

    def set_problem(
        self,
        contacts: Sequence[WrenchContact],
        p_WCm: np.ndarray,
        w_gravity: np.ndarray,
        W_des: np.ndarray,
    ) -> None:
        """Rewrites the cost for new contact positions, normals, references and ``W_des``.

        Raises:
            ValueError: if the contacts' pattern differs from the program's.
        """
        contacts = tuple(contacts)
        if tuple(c.pattern for c in contacts) != self.pattern:
            raise ValueError("the contacts' roles, friction or slip differ from the program's")
        w = self.weights
        n = len(contacts)
        A = np.hstack([c.wrench_columns(np.asarray(p_WCm, float)) for c in contacts])
        Q = np.diag([1.0, 1.0, 1.0 / w.torque_scale**2])
        E = np.zeros(2 * n)
        x_ref = np.zeros(2 * n)
        for k, c in enumerate(contacts):
            if c.role == "finger":
                f_ref = np.asarray(c.f_ref_W, float)
                x_ref[2 * k : 2 * k + 2] = [f_ref @ c.n_W, f_ref @ c.t_W]
                E[2 * k : 2 * k + 2] = w.reference_weight
            else:
                E[2 * k : 2 * k + 2] = w.environment_weight
        w_g = np.asarray(w_gravity, float)
        W_des = np.asarray(W_des, float)
        H = 2.0 * (A.T @ Q @ A + np.diag(E))
        g = 2.0 * (A.T @ Q @ (w_g - W_des) - E * x_ref)
        if self.shortfall is not None:
            H = np.pad(H, ((0, 1), (0, 1)))
            H[-1, -1] = 2.0 * w.support_weight
            g = np.append(g, 0.0)
        self.bindings["cost"][0].evaluator().UpdateCoefficients(H, g, 0.0, is_convex=True)
        self.contacts, self.A, self.w_gravity, self.W_des = contacts, A, w_g, W_des

    def decode(self, result: MathematicalProgramResult) -> WrenchSolution:
        """World forces and the wrench error of ``result`` (zeros when it failed)."""
        ok = result.is_success()
        x = result.GetSolution(self.f_C.reshape(-1)) if ok else np.zeros(self.f_C.size)
        f_W = np.array(
            [
                x[2 * k] * np.asarray(c.n_W, float) + x[2 * k + 1] * c.t_W
                for k, c in enumerate(self.contacts)
            ]
        ).reshape(-1, 2)
        err = self.A @ x + self.w_gravity - self.W_des
        return WrenchSolution(
            ok, result.get_solution_result().name, tuple(c.name for c in self.contacts), f_W, err
        )


def build_wrench_program(
    contacts: Sequence[WrenchContact],
    p_WCm: np.ndarray,
    mass: float,
    gravity: float,
    W_des: np.ndarray,
    weights: WrenchWeights,
) -> WrenchProgram:
    """The QP of the finger forces nearest to giving the object the wrench ``W_des``.

    With ``x_i = (f_n, f_t)_i`` per contact, ``W(x) = sum_i A_i x_i + [0, -m g, 0]``,
    ``Q = diag(1, 1, 1 / torque_scale^2)`` and ``x_i^ref`` a finger's reference force in its
    contact frame::

        min  (W(x) - W_des)^T Q (W(x) - W_des)
             + reference_weight sum_fingers |x_i - x_i^ref|^2
             + environment_weight sum_environment |x_j|^2
        s.t. |f_t,i| <= mu_i f_n,i                  fingers and sticking contacts
             f_t,j = -slip_j mu_j f_n,j              sliding contacts
             f_n,i >= n_min (fingers),  f_n,j >= 0  (environment)
             |(f_n,i, f_t,i)| <= f_max               fingers (second-order cone)

    and, with ``support_fraction`` ``sigma > 0`` and environment contacts, a slack ``s``::

        min  ... + support_weight s^2
        s.t. sum_environment f_n,j + s >= sigma m g,  s >= 0

    so that among the forces that give ``W_des`` the QP takes those that leave the object's
    weight on its supports: a plan's minimum-norm forces often carry the whole weight on the
    fingers under a sliding contact (less normal force, less friction to push against), and a
    lighter object than the model is then lifted off it.

    The wrench is a cost, not a constraint: when the contacts cannot give ``W_des`` the QP
    returns the nearest wrench they can (it is always feasible: ``f_n = n_min, f_t = 0`` for
    fingers and zero environment forces satisfy every constraint).

    Args:
        contacts: fingers and environment contacts (at least one).
        p_WCm: centre of mass.
        mass: object mass (kg).
        gravity: ``g`` (m/s^2), along ``-y``.
        W_des: desired net wrench ``[F_x, F_y, tau]`` on the object.
        weights: the QP's scalars.

    Raises:
        ValueError: no contacts or duplicate names.
    """
    if not contacts:
        raise ValueError("the wrench program needs at least one contact")
    names = [c.name for c in contacts]
    if len(set(names)) != len(names):
        raise ValueError(f"contact names must be unique, got {names}")
    prog = MathematicalProgram()
    f_C = np.array([prog.NewContinuousVariables(2, f"f_{c.name}") for c in contacts])
    bindings: dict[str, list[Binding]] = {
        "cost": [],
        "friction": [],
        "sliding": [],
        "unilateral": [],
        "finger_bound": [],
    }
    for k, c in enumerate(contacts):
        fn = f_C[k, 0]
        lo = weights.n_min if c.role == "finger" else 0.0
        b = prog.AddBoundingBoxConstraint(lo, np.inf, fn)
        b.evaluator().set_description(f"{c.name}: unilateral")
        bindings["unilateral"].append(b)
        if c.role == "sliding":
            b = prog.AddLinearEqualityConstraint(
                np.array([[c.slip_sign * c.mu, 1.0]]), np.zeros(1), f_C[k]
            )
            b.evaluator().set_description(f"{c.name}: sliding friction")
            bindings["sliding"].append(b)
        else:
            b = prog.AddLinearConstraint(
                np.array([[-c.mu, 1.0], [-c.mu, -1.0]]), np.full(2, -np.inf), np.zeros(2), f_C[k]
            )
            b.evaluator().set_description(f"{c.name}: friction cone")
            bindings["friction"].append(b)
        if c.role == "finger":
            b = prog.AddLorentzConeConstraint(
                np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                np.array([weights.f_max, 0.0, 0.0]),
                f_C[k],
            )
            b.evaluator().set_description(f"{c.name}: force bound")
            bindings["finger_bound"].append(b)
    bindings["support"] = []
    x = f_C.reshape(-1)
    shortfall = None
    env = [k for k, c in enumerate(contacts) if c.role != "finger"]
    if weights.support_fraction > 0 and env:
        shortfall = prog.NewContinuousVariables(1, "support_shortfall")[0]
        b = prog.AddLinearConstraint(
            np.ones((1, len(env) + 1)),
            [weights.support_fraction * mass * gravity],
            [np.inf],
            [*f_C[env, 0], shortfall],
        )
        b.evaluator().set_description("environment support")
        bindings["support"].append(b)
        b = prog.AddBoundingBoxConstraint(0.0, np.inf, shortfall)
        b.evaluator().set_description("support shortfall >= 0")
        bindings["support"].append(b)
        x = np.append(x, shortfall)
    n2 = 2 * len(contacts)
    b = prog.AddQuadraticCost(np.eye(x.size), np.zeros(x.size), x, is_convex=True)
    b.evaluator().set_description("wrench error and reference")
    bindings["cost"].append(b)
    handle = WrenchProgram(
        prog,
        tuple(contacts),
        f_C,
        bindings,
        weights,
        np.zeros((3, n2)),
        np.zeros(3),
        np.zeros(3),
        shortfall,
    )
    handle.set_problem(contacts, p_WCm, np.array([0.0, -mass * gravity, 0.0]), W_des)
    return handle


def solve_wrench_program(handle: WrenchProgram) -> WrenchSolution:
    """Solves a wrench QP with Clarabel (a failure is a solution with ``success`` false)."""
    return handle.decode(ClarabelSolver().Solve(handle.prog))


class WrenchSolver:
    """Solves wrench QPs, one cached program per contact pattern.

    Args:
        mass: object mass (kg).
        gravity: ``g`` (m/s^2).
        weights: the QPs' scalars.
    """

    def __init__(self, mass: float, gravity: float, weights: WrenchWeights) -> None:
        self.w_gravity = np.array([0.0, -mass * gravity, 0.0])
        self.mass, self.gravity, self.weights = mass, gravity, weights
        self._programs: dict[tuple, WrenchProgram] = {}
        self._solver = ClarabelSolver()

    @property
    def cache_size(self) -> int:
        return len(self._programs)

    def solve(
        self, contacts: Sequence[WrenchContact], p_WCm: np.ndarray, W_des: np.ndarray
    ) -> WrenchSolution:
        """The forces of :func:`build_wrench_program` for these contacts and ``W_des``."""
        key = tuple(c.pattern for c in contacts)
        h = self._programs.get(key)
        if h is None:
            h = build_wrench_program(contacts, p_WCm, self.mass, self.gravity, W_des, self.weights)
            self._programs[key] = h
        else:
            h.set_problem(contacts, p_WCm, self.w_gravity, W_des)
        return h.decode(self._solver.Solve(h.prog))


__all__ = [
    "WrenchContact",
    "WrenchProgram",
    "WrenchSolution",
    "WrenchSolver",
    "WrenchWeights",
    "build_wrench_program",
    "solve_wrench_program",
]
