"""Answers without a solve for fingers a minimum-norm answer leaves unloaded.

:func:`adds_no_force` reads a program's equilibrium duals to tell whether an added finger would
carry no force; :meth:`ForceFeasibilitySolver.extend` then gives the larger program's answer
from the smaller one's. Checked against Clarabel on random programs (the same answer within
its tolerances whenever an answer is given, and the test must give some), on a case with a
known answer, on what must be refused, and in the finger-set search that uses them.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hierplan
from hierplan.planners.robot_contact.margins import solution_margins
from hierplan.problem import load_scenario
from hierplan.programs.force_feasibility import (
    CONE_TOL,
    EQUILIBRIUM_TOL,
    ForceContact,
    ForceFeasibilitySolver,
    adds_no_force,
    check_forces,
    finger_contact,
)

MODELS = Path(__file__).resolve().parents[1] / "models"
M, G = 1.0, 9.81
CM = np.array([0.0, 0.1])  # centre of a 0.16 x 0.20 box standing on a table at y = 0


def _table(mu: float = 0.5) -> list[ForceContact]:
    up = np.array([0.0, 1.0])
    return [
        ForceContact("table:0", np.array([-0.08, 0.0]), up, mu),
        ForceContact("table:1", np.array([0.08, 0.0]), up, mu),
    ]


def test_a_finger_pressing_down_on_a_resting_box_carries_nothing():
    """The box resting on the table needs no finger: the table's answer has every finger on
    top at zero force (pressing down only adds to f^T f), so the answer with a finger on top
    is the table's, and a solve agrees."""
    S = ForceFeasibilitySolver()
    env = _table()
    alone = S.stabilize(env, M, G, CM, 20.0)
    assert alone.feasible and alone.eq_dual is not None
    top = finger_contact("c0", np.array([0.02, 0.2]), np.array([0.0, -1.0]), 0.8)
    assert adds_no_force(alone.eq_dual, top, CM)
    solved0 = S.programs_solved
    ext = S.extend(alone, env + [top], M, G, CM, 20.0)
    assert ext is not None and S.programs_solved == solved0  # no solve
    assert ext.solve_time_s == 0.0 and ext.contacts[-1] is top
    np.testing.assert_allclose(ext.solver_f_C[:2], alone.solver_f_C)
    assert ext.solver_f_C[2].tolist() == [0.0, 0.0]
    full = S.stabilize(env + [top], M, G, CM, 20.0)
    np.testing.assert_allclose(ext.solver_f_C, full.solver_f_C, atol=1e-6)
    np.testing.assert_allclose(ext.f_C, full.f_C, atol=1e-9)  # the same Drake solve when read
    # a finger below a corner, pushing up, takes part of the weight: it is loaded
    side = finger_contact("c1", np.array([-0.08, 0.1]), np.array([1.0, 0.0]), 0.8)
    lift = finger_contact("c2", np.array([0.05, 0.0]), np.array([0.0, 1.0]), 0.8)
    assert not adds_no_force(alone.eq_dual, lift, CM)
    assert S.extend(alone, env + [lift], M, G, CM, 20.0) is None
    assert S.extend(alone, env + [side, lift], M, G, CM, 20.0) is None  # one is loaded


def test_extend_refuses_what_it_cannot_answer():
    """No answer from an infeasible answer, for a program that is not a larger one (a contact
    of the answer missing), or for a contact that is not a sticking finger."""
    S = ForceFeasibilitySolver()
    env = _table()
    alone = S.stabilize(env, M, G, CM, 20.0)
    top = finger_contact("c0", np.array([0.02, 0.2]), np.array([0.0, -1.0]), 0.8)
    assert S.extend(alone, env[:1] + [top], M, G, CM, 20.0) is None
    wall = ForceContact("wall:0", np.array([0.08, 0.1]), np.array([-1.0, 0.0]), 0.5)
    assert not adds_no_force(alone.eq_dual, wall, CM)
    assert S.extend(alone, env + [wall], M, G, CM, 20.0) is None
    free = S.stabilize([top], M, G, CM, 20.0)  # a finger on top cannot hold the box up
    assert not free.feasible and free.eq_dual is None
    assert S.extend(free, [top, replace(top, name="c1")], M, G, CM, 20.0) is None


@st.composite
def held_boxes(draw):
    """A box at a random pose held by two to four fingers at random boundary points, maybe on
    a table (both bottom corners sticking), and one more finger to add: the data of a
    stabilisation or motion program and of the larger one."""
    hw, hh = draw(st.floats(0.03, 0.15)), draw(st.floats(0.03, 0.15))
    th = draw(st.floats(-0.5, 0.5))
    c = np.array([draw(st.floats(-0.3, 0.3)), draw(st.floats(0.0, 0.3))])
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    mu = draw(st.floats(0.1, 1.2))

    def boundary(i: int) -> ForceContact:
        side, s = draw(st.integers(0, 3)), draw(st.floats(-0.95, 0.95))
        p, n = [
            (np.array([s * hw, -hh]), np.array([0.0, 1.0])),
            (np.array([hw, s * hh]), np.array([-1.0, 0.0])),
            (np.array([s * hw, hh]), np.array([0.0, -1.0])),
            (np.array([-hw, s * hh]), np.array([1.0, 0.0])),
        ][side]
        return finger_contact(f"c{i}", c + R @ p, R @ n, mu)

    fingers = [boundary(i) for i in range(draw(st.integers(2, 5)))]
    env = []
    if draw(st.booleans()):
        up = R @ np.array([0.0, 1.0])
        env = [
            ForceContact(f"floor:{k}", c + R @ np.array([x, -hh]), up, draw(st.floats(0.2, 1.0)))
            for k, x in enumerate((-hw, hw))
        ]
    direction = None
    if draw(st.booleans()):
        direction = np.array(
            [draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), draw(st.floats(-1, 1))]
        )
        if not np.any(direction):
            direction = None
    max_force = draw(st.one_of(st.none(), st.floats(5.0, 60.0)))
    return env, fingers, c, max_force, direction


_SEEN = {"extended": 0}


@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(held_boxes())
def test_property_extension_is_the_solvers_answer(case):
    """Whenever :meth:`extend` answers, Clarabel's solve of the larger program is feasible,
    its forces are the extension's within Clarabel's tolerances (the added finger's force
    within them of zero), the extension passes the independent checker, and its margins are
    the solve's once the solve's forces within its tolerance of zero are zero: the ranking it
    feeds is the one the solve gives, without the solver's noise at the unloaded finger."""
    env, fingers, c, max_force, direction = case
    S = ForceFeasibilitySolver()
    small, big = env + fingers[:-1], env + fingers

    def run(contacts):
        if direction is None:
            return S.stabilize(contacts, M, G, c, max_force)
        return S.move(contacts, M, G, c, max_force, direction)

    sol = run(small)
    if not sol.feasible:
        return
    ext = S.extend(sol, big, M, G, c, max_force, direction)
    full = run(big)
    if ext is None:
        return
    _SEEN["extended"] += 1
    assert full.feasible
    scale = max(1.0, float(np.abs(full.solver_f_C).max()))
    np.testing.assert_allclose(ext.solver_f_C, full.solver_f_C, atol=1e-4 * scale)
    assert math.hypot(*full.solver_f_C[-1]) <= 1e-4 * scale
    k = None if direction is None else ext.k
    assert check_forces(
        big, ext.f_W, M, G, c, max_force, direction, k, None if k is None else 0.0,
        eq_tol=EQUILIBRIUM_TOL, cone_tol=CONE_TOL,
    ) == []  # fmt: skip

    # the solve leaves the unloaded finger a force at its tolerance, which the friction margin
    # would read as a loaded contact (it counts any force above 1e-9 m g), and so may the smaller
    # solve's at its own idle fingers: compare with forces within the tolerance of zero at zero
    def cleaned(f: np.ndarray) -> np.ndarray:
        f[np.hypot(f[:, 0], f[:, 1]) <= 1e-4 * scale] = 0.0
        return f

    ctx = _Nominal(max_force)
    mine = solution_margins(ctx, ext, cleaned(ext.solver_f_C))
    for a, b in zip(mine, solution_margins(ctx, full, cleaned(full.solver_f_C)), strict=True):
        assert (a is None and b is None) or a == pytest.approx(b, abs=1e-4)


def test_the_property_test_met_extensions():
    """The property test above is not vacuous: its draws reach extensions."""
    if _SEEN["extended"] == 0:  # run alone: draw again
        test_property_extension_is_the_solvers_answer()
    assert _SEEN["extended"] >= 10


class _Nominal:
    """What :func:`solution_margins` reads of a planner context."""

    def __init__(self, max_force: float | None) -> None:
        self.mass, self.gravity = M, G
        self.max_force_nominal = max_force if max_force is not None else math.inf
        self.mu_finger_nominal = 1.0
        self.scenario = type("S", (), {"friction": {"floor": 1.0}})()
        self.margins_memo: dict = {}


@pytest.mark.parametrize("fingers", [3, 4])
def test_set_search_takes_unloaded_fingers_without_a_solve(fingers):
    """With three and four fingers the search takes many ranking answers without a solve,
    and the plan still passes the independent validator; two fingers take none (their plans
    keep the ranking of their solves, bit for bit)."""
    sc = load_scenario(MODELS / "tumble.yaml")
    sc = replace(sc, robot=replace(sc.robot, fingers=fingers))
    r = hierplan.plan(sc, surface_discretization=8)
    assert r, r.reason
    rc = r.robot_contact
    assert rc.counts.unloaded > 0
    assert hierplan.check(sc, r)
    two = hierplan.plan(load_scenario(MODELS / "tumble.yaml"), surface_discretization=8)
    assert two.robot_contact.counts.unloaded == 0
