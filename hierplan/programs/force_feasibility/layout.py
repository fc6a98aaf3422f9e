"""One built force program per contact pattern, updated in place (paper IV-C, eqs. (1)-(3)).

:class:`Pattern` is what fixes a program's structure (per contact: finger or not, friction
mode; motion or not; finger bounds or not). :class:`Layout` is one Drake
:class:`MathematicalProgram` of a pattern with its index arrays, preallocated coefficient
matrices and binding evaluators: new data costs a few array writes and one
``UpdateCoefficients`` per binding (:meth:`Layout.sync_drake`). It solves with Drake's
:class:`ClarabelSolver` (one instance, shared by every layout, made when first needed: pydrake
is imported only then) and decodes the answer into a
:class:`~hierplan.programs.force_feasibility.solution.ForceSolution` with its residual checks.
Both the one-off builders (:mod:`.program`) and the cached solver (:mod:`.solver`) use it.

The cached solver's fast path, :meth:`Layout.solve_fast`, gives the same data to Clarabel
directly (its Python package: one sparse pattern per layout whose values are rewritten, no
Drake program to translate), decides feasibility from that answer with the same residual
checks, and leaves the minimum-norm forces to be read from the Drake solve of the same
program, run only when they are read (:meth:`Layout.exact_solver`): a plan's forces are
Drake's, bit for bit, whichever path decided feasibility. Clarabel's own answer stays readable
(:attr:`ForceSolution.solver_f_C`) for what needs the forces only within its tolerances.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple

import clarabel
import numpy as np

if TYPE_CHECKING:
    from pydrake.solvers import Binding, MathematicalProgram, MathematicalProgramResult

from hierplan.programs.force_feasibility.contacts import ForceContact
from hierplan.programs.force_feasibility.solution import (
    CONE_TOL,
    EQUILIBRIUM_TOL,
    ForceSolution,
    SolutionStatus,
)

_ROLES = ("equilibrium", "friction", "unilateral", "sliding", "finger_bound", "k_min")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")
_DRAKE: list = []  # Drake's ClarabelSolver, made (and pydrake imported) on first use
CLARABEL_SETTINGS = clarabel.DefaultSettings()
"""The settings of every layout's Clarabel solver, shared (quiet, no presolve). Presolve
removes only rows with infinite bounds, of which there are none; with it off, Clarabel allows
the data of a built solver to be replaced."""
CLARABEL_SETTINGS.verbose = False
CLARABEL_SETTINGS.presolve_enable = False
_ALMOST = ("Solved", "AlmostSolved")


class CscMatrix:
    """A sparse matrix in compressed sparse column form, as Clarabel's Python package reads it.

    Clarabel takes any object with these attributes (scipy's ``csc_matrix`` is one) and
    copies the arrays when a solver is built; this one spares a plan that needs nothing else
    of scipy (no grasp, no large robot-contact graph) its import, a seventh of a second.
    Row indices must be sorted within each column and free of duplicates
    (``has_canonical_format``), which the layouts' column-major ``nonzero`` order gives.

    Args:
        data: The nonzero values, column by column.
        indices: The row of each value.
        indptr: Where each column starts in ``data`` (length columns + 1).
        shape: (rows, columns).
    """

    has_canonical_format = True

    def __init__(
        self, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]
    ) -> None:
        self.data = np.ascontiguousarray(data, dtype=np.float64)
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.shape = (int(shape[0]), int(shape[1]))
        if self.indptr.shape != (self.shape[1] + 1,) or self.indptr[-1] != self.data.size:
            raise ValueError("indptr must have columns + 1 entries ending at the count of values")
        if self.indices.shape != self.data.shape:
            raise ValueError("indices and data must have the same length")

    @property
    def nnz(self) -> int:
        """The number of stored values."""
        return int(self.data.size)

    def toarray(self) -> np.ndarray:
        """The dense matrix."""
        out = np.zeros(self.shape)
        cols = np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))
        out[self.indices, cols] = self.data
        return out


class Pattern(NamedTuple):
    """What fixes a program's structure: per contact (is finger, friction mode), and flags.

    A friction mode of ``unlimited`` (no friction row) exists only in relaxed programs built to
    diagnose infeasibility.
    """

    contacts: tuple[tuple[bool, str], ...]
    motion: bool
    bounded: bool
    k_bounded: bool = True


UNSET = object()
_NAN3 = (math.nan, math.nan, math.nan)
_EMPTY = np.zeros(0)
_LORENTZ_A = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], order="F")


class Layout:
    """One built program of a pattern, with its index arrays, preallocated coefficient matrices
    and binding evaluators, so that new data costs a few array writes and one
    ``UpdateCoefficients`` per binding whose data changed.

    ``B`` stacks, over the decision vector ``x = (f, k)``: the equilibrium rows (3), the sliding
    rows, the friction rows and the ``-f_n <= 0`` rows. ``B x - b`` is zero on the first two
    groups and non-positive on the last two at a solution; ``b`` is zero except ``b[1] = m g``.
    The equilibrium block ``B[:3]`` is rewritten for every problem; the friction and sliding
    blocks only when the friction coefficients or slip signs change.
    """

    def __init__(self, pattern: Pattern, names: Sequence[str]) -> None:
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
        nb = 3 + ns + 2 * nk + n
        self.nb = nb
        # Clarabel's A x + s = b, s in K: the rows of B (zero cone, then non-negative), the
        # k_min row (-k <= -k_min) and a second-order cone (max_force, f_n, f_t) per bounded
        # finger. B and b are views of the top of M and bc.
        kb = int(self.k_bounded)
        nf = len(self.fingers) if self.bounded else 0
        self.M = np.zeros((nb + kb + 3 * nf, self.nv))
        self.bc = np.zeros(nb + kb + 3 * nf)
        self.B = self.M[:nb]
        self.b = self.bc[:nb]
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
        self.max_force: object = UNSET
        self.k_min: object = UNSET
        self.mg = 0.0
        self._clarabel: tuple | None = None
        self._persistent: clarabel.DefaultSolver | None = None
        self._b_dirty = True  # bc changed since the persistent solver last had it
        self._names = list(names)
        self.prog: MathematicalProgram | None = None  # built by ensure_program

    def _clarabel_problem(self) -> tuple:
        """``(P, q, A, flat, cones)`` of the direct Clarabel form (built once): ``A`` has a
        fixed sparsity pattern whose values are ``M.take(flat)``."""
        if self._clarabel is None:
            n, nv, nb, ns, nk = self.n, self.nv, self.nb, self.ns, self.nk
            M = self.M
            mask = np.zeros(M.shape, dtype=bool)
            mask[:3, :] = True
            mask[3 : 3 + ns, :] = M[3 : 3 + ns, :] != 0.0
            mask[3 : 3 + ns][np.arange(ns), 2 * self.slide] = True
            fr = slice(3 + ns, 3 + ns + 2 * nk)
            mask[fr, :] = M[fr, :] != 0.0
            mask[fr][self.fric_at] = True
            mask[3 + ns + 2 * nk : nb, :] = M[3 + ns + 2 * nk : nb, :] != 0.0
            cones = [clarabel.ZeroConeT(3 + ns)]
            nn = 2 * nk + n
            r = nb
            if self.k_bounded:
                M[r, 2 * n] = -1.0
                mask[r, 2 * n] = True
                r += 1
                nn += 1
            if nn:
                cones.append(clarabel.NonnegativeConeT(nn))
            if self.bounded:
                for i in self.finger_list:
                    M[r + 1, 2 * i] = M[r + 2, 2 * i + 1] = -1.0
                    mask[r + 1, 2 * i] = mask[r + 2, 2 * i + 1] = True
                    cones.append(clarabel.SecondOrderConeT(3))
                    r += 3
            cols, rows = np.nonzero(mask.T)  # column-major: CSC order
            ptr = np.zeros(nv + 1, dtype=np.int64)
            np.cumsum(np.bincount(cols, minlength=nv), out=ptr[1:])
            A = CscMatrix(M[rows, cols], rows, ptr, M.shape)
            diag = np.arange(2 * n)
            pptr = np.concatenate([np.arange(2 * n + 1), np.full(nv - 2 * n, 2 * n)])
            P = CscMatrix(np.full(2 * n, 2.0), diag, pptr, (nv, nv))
            self._clarabel = (P, np.zeros(nv), A, rows * nv + cols, cones)
        return self._clarabel

    def clarabel_problem(self) -> tuple[CscMatrix, np.ndarray, CscMatrix, np.ndarray, list]:
        """The data of the last :meth:`set_data` as Clarabel's problem ``(P, q, A, b, cones)``:
        minimise ``x^T P x / 2 + q^T x`` subject to ``b - A x`` in ``cones`` (what
        :meth:`solve_fast` gives Clarabel, with :data:`CLARABEL_SETTINGS`). Copies: changing
        them does not change this layout's programs."""
        P, q, A, flat, cones = self._clarabel_problem()
        A2 = CscMatrix(self.M.take(flat), A.indices.copy(), A.indptr.copy(), A.shape)
        P2 = CscMatrix(P.data.copy(), P.indices.copy(), P.indptr.copy(), P.shape)
        return P2, q.copy(), A2, self.bc.copy(), list(cones)

    def ensure_program(self) -> None:
        """Builds the Drake program (once; the fast path does not need it)."""
        if self.prog is None:
            self._build_program(self._names)

    def _build_program(self, names: Sequence[str]) -> None:
        from pydrake.solvers import MathematicalProgram

        # Matrices go to Drake in column-major order: a row-major one misses the dense
        # overload's no-convert pass of AddLinear*Constraint, and pybind11's sparse caster
        # then imports scipy.sparse (the other calls do not; their matrices follow suit).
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
            cost = prog.AddQuadraticCost(
                np.asfortranarray(2.0 * np.eye(2 * n)), np.zeros(2 * n), fv, is_convex=True
            )
            cost.evaluator().set_description("min f^T f")
        if self.nv:
            b = prog.AddLinearEqualityConstraint(np.ones((3, self.nv), order="F"), np.zeros(3), xv)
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
                np.ones((2 * self.nk, 2 * n), order="F"), self.fric_lb, self.fric_ub, fv
            )
            b.evaluator().set_description(
                "friction: +-f_t - mu f_n <= 0 at " + ",".join(names[i] for i in self.stick_list)
            )
            bindings["friction"].append(b)
        if self.ns:
            b = prog.AddLinearEqualityConstraint(
                np.ones((self.ns, 2 * n), order="F"), np.zeros(self.ns), fv
            )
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
        """Writes one problem's data (contacts of this layout's pattern) into ``M`` and ``bc``;
        :meth:`sync_drake` gives it to the Drake program."""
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
        if mg != self.mg:
            self.b[1] = self.mg = mg
            self._b_dirty = True
        if self.nk:
            m = tuple([contacts[i]._fric[0] for i in self.stick_list])
            if m != self.mu_stick:
                self.A[self.fric_at] = -np.array(m + m)
                self.mu_stick = m
        if self.ns:
            m = tuple([contacts[i]._fric[0] * contacts[i]._fric[1] for i in self.slide_list])
            if m != self.mu_slide:
                self.S[self.slide_at] = m
                self.mu_slide = m
        if self.bounded and max_force != self.max_force:
            self.bc[self.nb + int(self.k_bounded) :: 3] = max_force
            self.max_force = max_force
            self._b_dirty = True
        if self.k_bounded and k_min != self.k_min:
            self.bc[self.nb] = -k_min  # type: ignore[operator]
            self.k_min = k_min
            self._b_dirty = True

    def sync_drake(self) -> None:
        """Gives the data of the last :meth:`set_data` to the Drake program's bindings."""
        self.ensure_program()
        if self.nv:
            self.eq_eval.UpdateCoefficients(self.E, self.e)
        if self.nk:
            self.fric_eval.UpdateCoefficients(self.A, self.fric_lb, self.fric_ub)
        if self.ns:
            self.slide_eval.UpdateCoefficients(self.S, self.b[3 : self.ns3])
        if self.bounded:
            cone_b = np.array([self.max_force, 0.0, 0.0])
            for ev in self.cone_evals:
                ev.UpdateCoefficients(_LORENTZ_A, cone_b)
        if self.k_bounded:
            self.k_eval.set_bounds([self.k_min], [np.inf])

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

    def _empty(self, contacts: tuple[ForceContact, ...]) -> ForceSolution:
        # No contact and no k: only gravity, which nothing balances (Clarabel cannot take an
        # empty program).
        ok = not self.mg > 0.0
        kind: SolutionStatus = "feasible" if ok else "infeasible"
        status = "Solved" if ok else "PrimalInfeasible"
        return ForceSolution(ok, kind, contacts, _EMPTY, False, (self.mg, 0.0, 0.0), status, 0.0)

    def solve(self, contacts: tuple[ForceContact, ...]) -> ForceSolution:
        """Solves the Drake program as it stands (Drake's ``ClarabelSolver``; the bindings hold
        the data of the last :meth:`sync_drake`)."""
        if not self.nv:
            return self._empty(contacts)
        self.ensure_program()
        if not _DRAKE:
            from pydrake.solvers import ClarabelSolver

            _DRAKE.append(ClarabelSolver())
        return self.finish(_DRAKE[0].Solve(self.prog, None, None), contacts)

    def solve_fast(
        self,
        contacts: tuple[ForceContact, ...],
        exact: Callable[[], ForceSolution] | None = None,
    ) -> ForceSolution:
        """Solves the data of the last :meth:`set_data` with Clarabel directly.

        The same program as :meth:`solve` (same rows and cones, ``f^T f`` cost), the same
        status rules and residual checks; the answer differs from Drake's only within
        Clarabel's tolerances. A feasible answer reads its forces from ``exact`` (e.g.
        :meth:`exact_solver`) when given.
        """
        if not self.nv:
            return self._empty(contacts)
        P, q, A, flat, cones = self._clarabel_problem()
        data = self.M.take(flat)
        solver = self._persistent
        t0 = time.perf_counter()
        if solver is None:
            A.data[:] = data
            solver = self._persistent = clarabel.DefaultSolver(
                P, q, A, self.bc, cones, CLARABEL_SETTINGS
            )
        elif self._b_dirty:
            solver.update(A=data, b=self.bc)
        else:
            solver.update(A=data)
        self._b_dirty = False
        out = solver.solve()
        solve_time = time.perf_counter() - t0  # Clarabel's own: its setup or update, its solve
        status = str(out.status)
        x = np.array(out.x)
        if status in _ALMOST:
            r = self.residuals(x)
            ok = r[0] <= EQUILIBRIUM_TOL and r[1] <= CONE_TOL and r[2] <= CONE_TOL
            kind: SolutionStatus = "feasible" if ok else "numerical_failure"
            z = np.array(out.z[:3]) if ok else None  # the equilibrium rows' duals
            return ForceSolution(
                ok, kind, contacts, x, self.motion, r, status, solve_time, exact=exact, eq_dual=z
            )
        kind = "infeasible" if status in _INFEASIBLE else "numerical_failure"
        return ForceSolution(False, kind, contacts, x, self.motion, _NAN3, status, solve_time)

    def exact_solver(
        self,
        contacts: tuple[ForceContact, ...],
        data: tuple,
    ) -> Callable[[], ForceSolution]:
        """A function that solves the program of ``contacts`` and ``data`` (the arguments of
        :meth:`set_data` after the contacts) through Drake, as :meth:`solve` would have."""

        def run() -> ForceSolution:
            self.set_data(contacts, *data)
            self.sync_drake()
            return self.solve(contacts)

        return run
