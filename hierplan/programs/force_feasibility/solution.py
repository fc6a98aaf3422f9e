"""The answer of a force program: :class:`ForceSolution` and its tolerances (paper IV-C).

A solution is feasible when the solver returns forces *and* they meet the equilibrium
(eqs. (1) and (3)) and cone tolerances below; it decodes the minimum-norm forces, the cost
``f^T f`` and eq. (3)'s ``k`` only when they are read. A solution of the cached solver's fast
path carries the Drake solve of its program and runs it then, once: the forces read are
always those of that solve.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from hierplan.programs.force_feasibility.contacts import ForceContact

SolutionStatus = Literal["feasible", "infeasible", "numerical_failure"]

EQUILIBRIUM_TOL = 1e-6
"""Largest wrench-residual component (N, N m) of a solution reported feasible."""

CONE_TOL = 1e-7
"""Largest friction-cone, unilateral, sliding or bound violation (N) of a feasible solution."""


class ForceSolution:
    """The decoded answer of a force program; truthy when feasible. Read-only by convention.

    Built cheaply after every solve: it keeps the solver's raw vector and the contacts, and
    decodes the forces, the cost and the reason text only when they are read. With ``exact``
    (a function returning the Drake solve of the same program), the forces, ``k`` and the
    cost are read from that solve, run when one of them is first read; its residuals then
    replace the deciding answer's (if it fails, which a program within the tolerances should
    not, the deciding answer's checked forces stay). :attr:`solver_f_C` is always the deciding
    answer's forces and never runs that solve.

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
        solver_f_C: (n, 2) forces ``(f_n, f_t)`` of the deciding answer itself (on the fast
            path Clarabel's own primal, which meets the residual checks above; NaN when not
            feasible); equal to :attr:`f_C` within the solver's tolerances.
        solver_status: Clarabel's own status (``Solved``, ``PrimalInfeasible``, ...).
        solve_time_s: Clarabel's own solve time (0 for an answer taken without a solve).
        eq_dual: Clarabel's dual values ``z`` of the three equilibrium rows at the deciding
            answer (fast path, feasible answers only; else ``None``): what
            :func:`~hierplan.programs.force_feasibility.unloaded.adds_no_force` reads.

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
        "_x0",
        "_motion",
        "_note",
        "_f_W",
        "_exact",
        "eq_dual",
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
        exact: Callable[[], ForceSolution] | None = None,
        eq_dual: np.ndarray | None = None,
    ) -> None:
        self.feasible = feasible
        self.status = status
        self.contacts = contacts
        self._x = self._x0 = x
        self._motion = motion
        self.equilibrium_residual, self.friction_violation, self.bound_violation = residuals
        self.solver_status = solver_status
        self.solve_time_s = solve_time_s
        self._note = note
        self._f_W = None
        self._exact = exact if feasible else None
        self.eq_dual = eq_dual if feasible else None

    def _xv(self) -> np.ndarray:
        """The decision vector, from the exact solve when there is one to run."""
        if self._exact is not None:
            ref = self._exact()
            self._exact = None
            if ref.feasible:
                self._x = ref._x
                self.equilibrium_residual = ref.equilibrium_residual
                self.friction_violation = ref.friction_violation
                self.bound_violation = ref.bound_violation
        return self._x

    def __bool__(self) -> bool:
        return self.feasible

    def __getstate__(self) -> dict:
        self._xv()  # a copy carries the forces, not the solve that gives them
        return {k: getattr(self, k) for k in self.__slots__ if k != "_exact"}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self._exact = None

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
        return self._xv()[: 2 * n].reshape(n, 2).copy()

    @property
    def solver_f_C(self) -> np.ndarray:
        n = len(self.contacts)
        if not self.feasible:
            return np.full((n, 2), np.nan)
        return self._x0[: 2 * n].reshape(n, 2).copy()

    @property
    def f_W(self) -> np.ndarray:
        if self._f_W is None:
            n = len(self.contacts)
            if not self.feasible:
                return np.full((n, 2), np.nan)
            f = self._xv()[: 2 * n].reshape(n, 2)
            N = np.array([c.n_W for c in self.contacts]).reshape(n, 2)
            T = np.stack([-N[:, 1], N[:, 0]], axis=1)
            self._f_W = f[:, :1] * N + f[:, 1:] * T
        return self._f_W.copy()

    @property
    def k(self) -> float | None:
        if not self._motion:
            return None
        return float(self._xv()[2 * len(self.contacts)]) if self.feasible else math.nan

    @property
    def cost(self) -> float:
        if not self.feasible:
            return math.nan
        f = self._xv()[: 2 * len(self.contacts)]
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
            self.solver_status, self.solve_time_s, joined, self._exact, self.eq_dual,
        )  # fmt: skip
