"""The cached force solver of the robot-contact stage (paper IV-C, eqs. (1)-(3)).

:class:`ForceFeasibilitySolver` is the fast path for the many small QPs of the robot-contact
stage: one cached program per contact pattern whose data each program replaces, decided by
Clarabel called directly, and light results whose forces are read, from the Drake solve of the
same program, only when they are read.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from hierplan.programs.force_feasibility.contacts import ForceContact
from hierplan.programs.force_feasibility.diagnosis import diagnose_infeasibility
from hierplan.programs.force_feasibility.layout import UNSET, Layout, Pattern
from hierplan.programs.force_feasibility.program import (
    check_direction,
    check_point,
    check_scalars,
    pattern_keys,
    program_from_layout,
)
from hierplan.programs.force_feasibility.solution import ForceSolution
from hierplan.programs.force_feasibility.unloaded import adds_no_force


class ForceFeasibilitySolver:
    """Solves many small force programs fast by reusing one program per contact pattern.

    The pattern is the sequence of (finger or not, sticking or sliding) over the contacts, plus
    whether it is a motion program and whether fingers are bounded. Each pattern has one
    :class:`~hierplan.programs.force_feasibility.layout.Layout`: a program's data is written
    into it and given to its Clarabel solver, built for the pattern's first program and
    updated in place for the next ones (:meth:`Layout.solve_fast`); the residual checks of a
    freshly built program decide feasibility. Results are light :class:`ForceSolution`
    objects; a feasible one reports the minimum-norm forces of the Drake solve of its program
    (:class:`ClarabelSolver`, as a freshly built program), run when they are first read;
    :attr:`ForceSolution.solver_f_C` gives Clarabel's own forces without that solve.
    Nothing is cached between programs but the structure: any data (friction, ``max_force``,
    ``k_min``, mass) may change from one program to the next.

    Attributes:
        programs_solved: number of programs solved.
        clarabel_time_s: Clarabel's own time (its set-up or data update, and its solve) summed
            over the programs.
        total_time_s: wall time spent in :meth:`stabilize` and :meth:`move`.
        diagnose: whether infeasible answers get a diagnosed reason (a few extra solves each).
    """

    def __init__(self, diagnose: bool = False) -> None:
        self.diagnose = diagnose
        self.programs_solved = 0
        self.clarabel_time_s = 0.0
        self.total_time_s = 0.0
        self._cache: dict[tuple, Layout] = {}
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
    ) -> Layout:
        ck = (keys, motion, bounded)
        L = self._cache.get(ck)
        if L is None:
            pattern = Pattern(keys, motion, bounded and any(fg for fg, _ in keys))
            L = Layout(pattern, [x.name for x in contacts])
            self._cache[ck] = L
        return L

    def extend(
        self,
        sol: ForceSolution,
        contacts: Sequence[ForceContact],
        mass: float,
        gravity: float,
        p_WCm: np.ndarray,
        max_force: float | None,
        direction: np.ndarray | None = None,
        k_min: float | None = None,
    ) -> ForceSolution | None:
        """The answer of the program of ``contacts`` taken from ``sol`` without a solve, or
        ``None`` when it cannot be.

        ``sol`` must be a feasible fast-path answer (:attr:`ForceSolution.eq_dual` known) of
        the same program (same data, as :meth:`stabilize` or :meth:`move` took it) with some
        of the fingers missing. It can be taken when every missing finger is sticking and
        :func:`~hierplan.programs.force_feasibility.unloaded.adds_no_force` shows it would
        carry no force. The answer is then ``sol``'s forces with zeros at those fingers, with
        the same residuals, Clarabel status and duals, and no solve time. Its exact forces, when
        read, are the Drake solve of the program of ``contacts``, as for a solved answer.
        Nothing is counted as solved.
        """
        z = sol.eq_dual
        if z is None or not sol.feasible:
            return None
        have = {c.name: i for i, c in enumerate(sol.contacts)}
        if len(have) > len(contacts):
            return None
        c_W = np.asarray(p_WCm, dtype=float).reshape(-1)
        x0 = sol._x0
        n = len(contacts)
        x = np.zeros(2 * n + int(direction is not None))
        for i, c in enumerate(contacts):
            j = have.pop(c.name, None)
            if j is not None:
                x[2 * i : 2 * i + 2] = x0[2 * j : 2 * j + 2]
            elif not adds_no_force(z, c, c_W):
                return None
        if have:  # a contact of sol missing from contacts: not a larger program
            return None
        if direction is not None:
            x[2 * n] = x0[-1]
        L, cs, data = self._prepare(contacts, mass, gravity, p_WCm, max_force, direction, k_min)
        res = (sol.equilibrium_residual, sol.friction_violation, sol.bound_violation)
        return ForceSolution(
            True, "feasible", cs, x, L.motion, res, sol.solver_status, 0.0,
            exact=L.exact_solver(cs, data), eq_dual=z,
        )  # fmt: skip

    def _prepare(
        self, contacts, mass, gravity, p_WCm, max_force, direction, k_min
    ) -> tuple[Layout, tuple[ForceContact, ...], tuple]:
        """The checked data of a program: its layout, contacts and :meth:`Layout.set_data`
        arguments after the contacts."""
        keys = pattern_keys(contacts)
        motion = direction is not None
        memo = (mass, gravity, max_force, motion, k_min)
        km = self._scalars.get(memo, UNSET)
        if km is UNSET:
            km = check_scalars(mass, gravity, max_force, motion, k_min)
            if len(self._scalars) > 64:
                self._scalars.clear()
            self._scalars[memo] = km
        cx, cy = check_point(p_WCm)
        d = check_direction(direction) if motion else None
        L = self._cache.get((keys, motion, max_force is not None))
        if L is None:
            L = self._layout(keys, motion, max_force is not None, contacts)
        return L, tuple(contacts), (mass * gravity, cx, cy, max_force, d, km)

    def _run(self, contacts, mass, gravity, p_WCm, max_force, direction, k_min) -> ForceSolution:
        t0 = time.perf_counter()
        L, cs, data = self._prepare(contacts, mass, gravity, p_WCm, max_force, direction, k_min)
        L.set_data(cs, *data)
        sol = L.solve_fast(cs, L.exact_solver(cs, data))
        self.programs_solved += 1
        self.clarabel_time_s += sol.solve_time_s
        if self.diagnose and sol.status == "infeasible":
            L.sync_drake()
            _, cx, cy, _, d, km = data
            h = program_from_layout(L, cs, mass, gravity, (cx, cy), max_force, d, km)
            sol = sol.with_note(diagnose_infeasibility(h))
        self.total_time_s += time.perf_counter() - t0
        return sol
