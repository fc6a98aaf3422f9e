"""Solving a built force program, and naming the constraints that make it infeasible.

:func:`solve` solves a :class:`~hierplan.programs.force_feasibility.program.ForceProgram` of
paper eqs. (1)-(3) with Clarabel; :func:`diagnose_infeasibility` re-solves relaxed copies of an
infeasible one (no finger bounds, ``k`` free, one friction cone dropped, ...) to say which
constraints are at fault.
"""

from __future__ import annotations

import numpy as np

from hierplan.programs.force_feasibility.layout import Pattern
from hierplan.programs.force_feasibility.program import ForceProgram, build_program
from hierplan.programs.force_feasibility.solution import ForceSolution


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
        p = Pattern(p.contacts, p.motion, False, p.k_bounded)
        max_force = None
    elif what == "k_min":
        p = Pattern(p.contacts, p.motion, p.bounded, False)
    elif what == "friction":
        cs = tuple(
            (fg, "unlimited") if (index is None or i == index) else (fg, m)
            for i, (fg, m) in enumerate(p.contacts)
        )
        p = Pattern(cs, p.motion, p.bounded, p.k_bounded)
    return build_program(h.contacts, h.mass, h.gravity, h.p_WCm, max_force, h.direction, h.k_min, p)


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
