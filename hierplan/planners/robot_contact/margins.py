"""The margins a force solution keeps, and the forces solved only when read.

:func:`solution_margins` measures a feasible solution's friction and force margins against the
nominal data (the programs themselves are solved with the narrowed data of
:class:`~hierplan.scenario_types.Margins`); :func:`margin_shortfall` turns them into the
search's robustness cost. :func:`unloaded_extension` takes the forces of a finger set that only
adds a finger its subset's forces leave unloaded from that subset, without a solve.
:class:`DeferredSolution` stands for the forces of a finger set whose
feasibility is already known (inferred from a feasible subset) and which are wanted only for
that cost: its program is solved when they are first read, so a search that never weighs the
edge never solves it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hierplan.programs.force_feasibility import adds_no_force

if TYPE_CHECKING:
    from hierplan.programs.force_feasibility import ForceSolution
    from hierplan.scenario import Scenario


class Context(Protocol):
    """What the margins read of the planner's context
    (:class:`~hierplan.planners.robot_contact.feasibility.Context`): the nominal data, and
    the memo of each solution's margins."""

    scenario: Scenario
    mass: float
    gravity: float
    max_force_nominal: float
    mu_finger_nominal: float
    margins_memo: dict[int, tuple[ForceSolution, tuple]]


class DeferredSolution:
    """Stands for a :class:`~hierplan.programs.force_feasibility.ForceSolution` that is
    solved when first read, or found not to be wanted.

    ``solve`` gives the solution, or ``None`` when the program turns out not to be needed;
    it is called once, on the first read of :attr:`feasible` or of a solution's attribute
    (and raises what it raises, e.g. the planner's budget running out, leaving the stand-in
    unsolved), with the data captured when the stand-in was made. The answer is the one
    solving the program then would have given up to the solver's state: the force solver
    keeps one Clarabel solver per contact pattern, scaled for the first program of the
    pattern it solved, so the same program solved later may differ in its last bits.
    :attr:`feasible` is ``False`` for ``None``, as for an infeasible solution: readers treat
    both as no forces known. Every other public attribute is the solution's, to be read only
    when it is feasible. A solved stand-in copies and pickles as its solution; an unsolved
    one does not (it would have to solve).
    """

    __slots__ = ("_solve", "_sol")

    def __init__(self, solve: Callable[[], ForceSolution | None]) -> None:
        self._solve: Callable[[], ForceSolution | None] | None = solve
        self._sol: ForceSolution | None = None

    @property
    def solved(self) -> bool:
        """Whether ``solve`` has run."""
        return self._solve is None

    def resolve(self) -> ForceSolution | None:
        """The solution (``solve`` run now if it was not), ``None`` if not wanted."""
        solve = self._solve
        if solve is not None:
            self._sol = solve()
            self._solve = None
        return self._sol

    @property
    def feasible(self) -> bool:
        sol = self.resolve()
        return sol is not None and sol.feasible

    def __getattr__(self, name: str) -> Any:
        # only the solution's public attributes: private and special names (copy, pickle,
        # display hooks probing the object), and the properties above when they raised,
        # neither solve nor recurse
        if name.startswith("_") or name in ("feasible", "solved"):
            raise AttributeError(name)
        sol = self.resolve()
        if sol is None:
            raise AttributeError(f"{name}: no forces were solved (not wanted)")
        return getattr(sol, name)

    def __reduce__(self) -> tuple:
        if not self.solved:
            raise TypeError("an unsolved DeferredSolution cannot be copied or pickled")
        return (_identity, (self._sol,))


def _identity(x: Any) -> Any:
    return x


def solution_margins(
    ctx: Context, sol: ForceSolution, f_C: np.ndarray | None = None
) -> tuple[float | None, float | None]:
    """The friction and force margins a feasible solution keeps, against the nominal data.

    Friction: ``1 - max |f_t| / (mu f_n)`` over the sticking contacts that carry force (``mu``
    the scenario's: the finger friction, the obstacle's); force: ``1 - max |f| / max_force``
    over the fingers. ``None`` where no contact counts (no loaded sticking contact, no finger).
    The forces are ``f_C`` when given (e.g. a plan step's :attr:`ForceSolution.f_C`), else the
    solution's own :attr:`ForceSolution.solver_f_C` (no second solve; equal within the solver's
    tolerances; memoised per solution).
    """
    if f_C is None:
        known = ctx.margins_memo.get(id(sol))
        if known is not None and known[0] is sol:
            return known[1]
        out = _margins(ctx, sol, sol.solver_f_C)
        ctx.margins_memo[id(sol)] = (sol, out)
        return out
    return _margins(ctx, sol, f_C)


def _margins(
    ctx: Context, sol: ForceSolution, f_C: np.ndarray
) -> tuple[float | None, float | None]:
    scale = 1e-9 * max(1.0, ctx.mass * ctx.gravity)
    fric: float | None = None
    force: float | None = None
    for c, (fn, ft) in zip(sol.contacts, f_C, strict=True):
        finger = c.kind == "finger"
        if finger:
            u = math.hypot(fn, ft) / ctx.max_force_nominal
            force = 1.0 - u if force is None else min(force, 1.0 - u)
        if c.mode != "sticking" or fn <= scale:
            continue
        mu = ctx.mu_finger_nominal if finger else ctx.scenario.friction[c.name.rsplit(":", 1)[0]]
        if mu <= 0.0:
            continue
        m = 1.0 - abs(ft) / (mu * fn)
        fric = m if fric is None else min(fric, m)
    return fric, force


ROBUST_ENOUGH = 0.5
"""A step whose friction and force margins are both at least this is robust enough: the search
prefers it to a less robust one, and ranks robust-enough steps by their finger count alone."""


def margin_shortfall(margins: tuple[float | None, float | None] | None) -> float:
    """How far a step's friction and force margins fall short of :data:`ROBUST_ENOUGH`, in
    ``[0, 1]`` (``None``, an unknown solution: 1; a margin that does not apply counts as 1).

    >>> margin_shortfall((0.6, 0.9)), margin_shortfall((0.25, None)), margin_shortfall(None)
    (0.0, 0.5, 1.0)
    """
    if margins is None:
        return 1.0
    m = min(1.0 if x is None else x for x in margins)
    return min(1.0, max(0.0, 1.0 - m / ROBUST_ENOUGH))


def unloaded_extension(
    ctx: Any, tr: Any, pd: Any, fs: tuple[int, ...], subs: list[tuple[int, ...]]
) -> ForceSolution | None:
    """The forces of the transfer ``tr`` (a
    :class:`~hierplan.planners.robot_contact.feasibility.Transfer` from the pose data ``pd``,
    in the planner's context ``ctx``) of ``fs`` taken from a subset's without a solve, when the
    finger it lacks would carry none
    (:meth:`~hierplan.programs.force_feasibility.ForceFeasibilitySolver.extend`): the first
    of ``subs`` (``fs`` less one point each) whose solved forces show it. ``None`` if none
    does. The answer is the one a solve gives, within Clarabel's tolerances."""
    c_W = pd.X[:2]
    fingers = [pd.fingers[p] for p in fs]
    for i, sub in enumerate(subs):
        known = tr.solutions.get(sub)
        if known is None or not known.feasible or known.eq_dual is None:
            continue
        if not adds_no_force(known.eq_dual, pd.fingers[fs[i]], c_W):  # sub = fs less fs[i]
            continue
        sol = (
            ctx.solver.extend(known, fingers, ctx.mass, ctx.gravity, c_W, ctx.max_force)
            if tr.prehensile
            else ctx.solver.extend(
                known,
                (tr.env or []) + fingers,
                ctx.mass,
                ctx.gravity,
                c_W,
                ctx.max_force,
                tr.motion.direction,
                ctx.k_min,
            )
        )
        if sol is not None:
            ctx.unloaded += 1
            return sol
    return None
