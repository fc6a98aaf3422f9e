"""Solving the geometric-validity program with IPOPT (paper IV-A).

:func:`solve_geometric_validity` solves the program built by
:func:`~hierplan.programs.geometric_validity.program.build_geometric_validity_program` with
IPOPT (Drake's :class:`IpoptSolver`, one instance for the process, built on first use) from a
given initial pose, with an iteration cap (:data:`IPOPT_MAX_ITER`) so that a hopeless start is
cheap.
"""

from __future__ import annotations

from pydrake.solvers import IpoptSolver, SolverOptions

from hierplan.geometry import Pose
from hierplan.programs.geometric_validity.program import GeometricValidityProgram
from hierplan.scenario import Scenario

IPOPT_MAX_ITER = 200
"""IPOPT iteration cap: a hopeless start costs ~0.1 s instead of seconds (engineering notes)."""


def _ipopt_options() -> SolverOptions:
    opts = SolverOptions()
    sid = IpoptSolver().solver_id()
    opts.SetOption(sid, "max_iter", IPOPT_MAX_ITER)
    opts.SetOption(sid, "print_level", 0)
    opts.SetOption(sid, "mu_strategy", "adaptive")
    opts.SetOption(sid, "tol", 1e-9)
    opts.SetOption(sid, "constr_viol_tol", 1e-10)
    return opts


_SOLVER: IpoptSolver | None = None
_OPTIONS: SolverOptions | None = None


def solve_geometric_validity(
    handle: GeometricValidityProgram, scenario: Scenario, X_init: Pose
) -> tuple[Pose | None, str]:
    """Runs IPOPT once from ``X_init``. Returns the pose (``None`` on failure) and a status."""
    global _SOLVER, _OPTIONS
    if _SOLVER is None:
        _SOLVER = IpoptSolver()
        _OPTIONS = _ipopt_options()
    if not _SOLVER.available():
        return None, "IPOPT is not available"
    guess = handle.initial_guess(X_init, scenario)
    try:
        result = _SOLVER.Solve(handle.prog, guess, _OPTIONS)
    except RuntimeError as exc:  # a solver crash is a failed attempt, never a crash of ours
        return None, f"IPOPT error: {exc}"
    if not result.is_success():
        return None, str(result.get_solution_result())
    return handle.decode(result), "success"
