"""The execution controller's wrench QP (hierplan.execution.wrench_control) and the environment
contacts the controller gives it (hierplan.execution.controller.environment_contacts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.execution.controller import environment_contacts
from hierplan.execution.handmade import push_scenario, tilt_scenario
from hierplan.execution.wrench_control import (
    WrenchContact,
    WrenchSolver,
    WrenchWeights,
    build_wrench_program,
    solve_wrench_program,
)
from hierplan.geometry import cross2, rotate_pose_about
from hierplan.motion import Motion

G = 9.81
UP, DOWN, RIGHT = np.array([0.0, 1.0]), np.array([0.0, -1.0]), np.array([1.0, 0.0])
W = WrenchWeights(torque_scale=0.05, f_max=10.0, n_min=0.2, reference_weight=0.01)
EXACT = WrenchWeights(0.05, 10.0, 0.2, reference_weight=0.0, environment_weight=1e-9)
"""No pull towards reference forces: the known answers below are exact."""
REF = WrenchWeights(0.05, 10.0, 0.2, reference_weight=0.01, environment_weight=1e-8)
"""A pull towards the references that the (negligible) environment weight does not bias."""
SUPPORT = WrenchWeights(0.05, 10.0, 0.2, reference_weight=0.01, support_fraction=0.3)


def finger(name, p, n, mu=0.8, f_ref=(0.0, 0.0)):
    return WrenchContact(name, np.array(p, float), np.array(n, float), mu, "finger", 0.0,
                         np.array(f_ref, float))  # fmt: skip


def ground(name, p, mu=0.5, role="sticking", slip=0.0):
    return WrenchContact(name, np.array(p, float), UP, mu, role, slip)


def net_wrench(contacts, f_W, p_WCm, mass):
    """Sum of the contact forces and gravity on the object, about p_WCm."""
    F = f_W.sum(axis=0) + [0.0, -mass * G]
    tau = sum(
        float(cross2(np.asarray(c.p_W) - p_WCm, f)) for c, f in zip(contacts, f_W, strict=True)
    )
    return np.array([F[0], F[1], tau])


def in_cone(c, f, tol=1e-6):
    fn, ft = float(f @ c.n_W), float(f @ c.t_W)
    return fn >= -tol and abs(ft) <= c.mu * fn + tol


# --------------------------------------------------------------------------- the program


def test_constraint_counts_follow_the_contacts():
    """2 fingers, 1 sticking and 2 sliding contacts: one unilateral bound per contact (5), one
    2-row friction cone per finger or sticking contact (3), one sliding equality per sliding
    contact (2), one force-bound cone per finger (2), one quadratic cost."""
    cs = [
        finger("finger0", [-0.05, 0.05], RIGHT),
        finger("finger1", [0.0, 0.1], DOWN),
        ground("a:0", [0.05, 0.0]),
        ground("b:0", [-0.05, 0.0], role="sliding", slip=1.0),
        ground("b:1", [0.0, 0.0], role="sliding", slip=-1.0),
    ]
    h = build_wrench_program(cs, np.array([0.0, 0.05]), 1.0, G, np.zeros(3), W)
    counts = {k: len(v) for k, v in h.bindings.items()}
    assert counts == {
        "cost": 1, "friction": 3, "sliding": 2, "unilateral": 5, "finger_bound": 2, "support": 0
    }  # fmt: skip
    assert h.prog.num_vars() == 2 * len(cs)
    assert len(h.prog.GetAllConstraints()) == 3 + 2 + 5 + 2
    # a support target adds its slack (one variable), its row and the slack's bound
    hs = build_wrench_program(cs, np.array([0.0, 0.05]), 1.0, G, np.zeros(3), SUPPORT)
    assert len(hs.bindings["support"]) == 2 and hs.prog.num_vars() == 2 * len(cs) + 1
    assert len(hs.prog.GetAllConstraints()) == 3 + 2 + 5 + 2 + 2
    # with fingers alone there is nothing to carry the weight: no target
    fingers_only = build_wrench_program(cs[:2], np.array([0.0, 0.05]), 1.0, G, np.zeros(3), SUPPORT)
    assert fingers_only.shortfall is None and fingers_only.bindings["support"] == []


def test_the_support_target_leaves_the_weight_on_a_sliding_corner():
    """A 1 kg box slid to the right on one corner, two fingers on its side faces whose planned
    forces carry its whole weight by friction (the minimum-norm answer: no normal force under
    the corner, so no friction to push against). Without a support target the QP keeps that
    (a lighter box than the model would be lifted off the table); with 30 % the corner carries
    about 30 % of the weight, the fingers push the more to overcome the corner's friction, and
    the wrench stays within 1 % of the weight."""
    mg = 1.0 * G
    W_des = np.array([0.2, 0.0, 0.0])  # 0.2 m/s^2 to the right
    p_WCm = np.array([0.0, 0.05])
    cs = [
        finger("left", [-0.05, 0.05], RIGHT, f_ref=(7.0, mg / 2)),
        finger("right", [0.05, 0.05], -RIGHT, f_ref=(-6.8, mg / 2)),
        ground("corner", [0.0, 0.0], role="sliding", slip=-1.0),  # slips along +x = -t
    ]
    weights = WrenchWeights(0.05, 10.0, 0.2, reference_weight=0.05)
    for sigma in (0.0, 0.3):
        w = WrenchWeights(**{**weights.__dict__, "support_fraction": sigma})
        sol = solve_wrench_program(build_wrench_program(cs, p_WCm, 1.0, G, W_des, w))
        assert sol.success
        corner = sol.force("corner")
        # the pull towards the planned forces costs a wrench error of at most 1 % of the weight
        assert np.max(np.abs(net_wrench(cs, sol.f_W, p_WCm, 1.0) - W_des)) < 0.01 * mg
        assert all(in_cone(c, f) for c, f in zip(cs, sol.f_W, strict=True))
        if sigma == 0.0:
            assert corner[1] < 0.02 * mg  # the fingers carry it
        else:
            assert 0.27 * mg < corner[1] <= 0.3 * mg + 1e-6
            assert corner[0] == pytest.approx(-0.5 * corner[1], abs=1e-6)  # sliding friction


def test_a_hand_made_point_satisfies_every_constraint_and_a_bad_one_does_not():
    """A box resting on two corners with a finger pressing 1 N straight down: (f_n, f_t) =
    (1, 0) for the finger, 5.4 N up at each corner. Then the finger pulling (f_n = -1) and a
    sliding corner whose friction helps the slip violate their constraints."""
    cs = [
        finger("finger0", [0.0, 0.1], DOWN),
        ground("t:0", [-0.05, 0.0]),
        ground("t:1", [0.05, 0.0], role="sliding", slip=1.0),
    ]
    h = build_wrench_program(cs, np.array([0.0, 0.05]), 1.0, G, np.zeros(3), W)
    # t:1 slips along +t = (-1, 0) -> friction -mu f_n along t, i.e. +2.7 N in world x
    x = np.array([1.0, 0.0, 5.4, 0.0, 5.4, -0.5 * 5.4])
    for b in h.prog.GetAllConstraints():
        assert h.prog.CheckSatisfied(b, x, tol=1e-9), b.evaluator().get_description()
    bad = x.copy()
    bad[0] = -1.0
    assert not h.prog.CheckSatisfied(h.bindings["unilateral"][0], bad)
    bad = x.copy()
    bad[5] = +0.5 * 5.4
    assert not h.prog.CheckSatisfied(h.bindings["sliding"][0], bad)
    bad = x.copy()
    bad[:2] = [8.0, 8.0]  # |f| = 11.3 N > f_max = 10 N (and outside the cone)
    assert not h.prog.CheckSatisfied(h.bindings["finger_bound"][0], bad)


def test_box_at_rest_with_a_light_finger():
    """A 1 kg box on two corners, a finger on top drawn to zero force, W_des = 0: the finger
    presses n_min, the corners carry m g + n_min, every force in its cone, no wrench left."""
    cs = [
        finger("finger0", [0.0, 0.1], DOWN),
        ground("t:0", [-0.05, 0.0]),
        ground("t:1", [0.05, 0.0]),
    ]
    p = np.array([0.0, 0.05])
    sol = solve_wrench_program(build_wrench_program(cs, p, 1.0, G, np.zeros(3), REF))
    assert sol and sol.status == "kSolutionFound"
    np.testing.assert_allclose(sol.force("finger0"), [0.0, -REF.n_min], atol=1e-4)
    assert sol.f_W[1:, 1].sum() == pytest.approx(G + REF.n_min, abs=1e-4)
    np.testing.assert_allclose(net_wrench(cs, sol.f_W, p, 1.0), 0.0, atol=1e-5)
    np.testing.assert_allclose(sol.wrench_error, 0.0, atol=1e-5)
    assert all(in_cone(c, f) for c, f in zip(cs, sol.f_W, strict=True))


def test_a_pivot_takes_the_reaction_and_the_finger_the_torque():
    """A box of 0.5 kg on its corner at the origin, centre of mass 4 cm to the left and 8 cm
    up, a frictionless finger on its left face at height 0.15 m: holding it still needs the
    finger's torque about the pivot to cancel gravity's, 0.15 f = 0.04 m g, f = 1.308 N;
    the pivot takes the rest."""
    m = 0.5
    p = np.array([-0.04, 0.08])
    cs = [finger("finger0", [-0.08, 0.15], RIGHT, mu=0.0), ground("t:0", [0.0, 0.0], mu=0.6)]
    sol = solve_wrench_program(build_wrench_program(cs, p, m, G, np.zeros(3), EXACT))
    assert sol
    f = sol.force("finger0")
    assert f[0] == pytest.approx(0.04 * m * G / 0.15, rel=1e-4) and f[1] == pytest.approx(0.0)
    np.testing.assert_allclose(sol.force("t:0"), [-f[0], m * G], atol=1e-4)
    np.testing.assert_allclose(sol.wrench_error, 0.0, atol=1e-5)


def test_sliding_push_pays_for_the_friction():
    """A 0.5 kg box sliding right on two corners (mu 0.5), a frictionless finger on its left
    face at the height of its centre of mass, W_des = [1 N, 0, 0]: the finger must push
    1 + mu m g = 3.45 N, and the corners' friction is -mu times their normal force."""
    m, mu = 0.5, 0.5
    p = np.array([0.0, 0.05])
    # the object slips along +x; the ground's tangent is t = (-1, 0), so slip_sign = -1
    cs = [
        finger("finger0", [-0.05, 0.05], RIGHT, mu=0.0),
        ground("t:0", [-0.05, 0.0], mu, "sliding", -1.0),
        ground("t:1", [0.05, 0.0], mu, "sliding", -1.0),
    ]
    sol = solve_wrench_program(build_wrench_program(cs, p, m, G, np.array([1.0, 0, 0]), EXACT))
    assert sol
    assert sol.force("finger0")[0] == pytest.approx(1.0 + mu * m * G, rel=1e-4)
    for k in (1, 2):
        fx, fy = sol.f_W[k]
        assert fx == pytest.approx(-mu * fy, abs=1e-6) and fy >= -1e-9
    np.testing.assert_allclose(sol.wrench_error, 0.0, atol=1e-4)


def test_fingers_are_drawn_to_their_reference_where_the_wrench_leaves_freedom():
    """Two fingers pressing down on a box resting on two corners, references 1 N and 3 N, no
    desired wrench: the corners can take any split, so each finger applies its reference."""
    cs = [
        finger("finger0", [-0.03, 0.1], DOWN, f_ref=(0.0, -1.0)),
        finger("finger1", [0.03, 0.1], DOWN, f_ref=(0.0, -3.0)),
        ground("t:0", [-0.05, 0.0]),
        ground("t:1", [0.05, 0.0]),
    ]
    p = np.array([0.0, 0.05])
    sol = solve_wrench_program(build_wrench_program(cs, p, 1.0, G, np.zeros(3), REF))
    np.testing.assert_allclose(sol.f_W[:2], [[0.0, -1.0], [0.0, -3.0]], atol=1e-4)
    np.testing.assert_allclose(sol.wrench_error, 0.0, atol=1e-4)
    assert all(in_cone(c, f) for c, f in zip(cs, sol.f_W, strict=True))


def test_an_impossible_wrench_leaves_the_known_residual():
    """A finger under a free box can only push up (frictionless): asked to pull the box down
    at 20 m/s^2, the best it can do is its smallest force, leaving W(f) - W_des =
    n_min - m g + 20 m along y."""
    m = 0.5
    cs = [finger("finger0", [0.0, 0.0], UP, mu=0.0)]
    W_des = np.array([0.0, -20.0 * m, 0.0])
    sol = solve_wrench_program(build_wrench_program(cs, np.zeros(2), m, G, W_des, EXACT))
    assert sol
    np.testing.assert_allclose(sol.force("finger0"), [0.0, EXACT.n_min], atol=1e-5)
    assert sol.wrench_error[1] == pytest.approx(EXACT.n_min - m * G + 20.0 * m, abs=1e-5)
    # and a wrench beyond f_max: the finger stops at 10 N
    sol = solve_wrench_program(
        build_wrench_program(cs, np.zeros(2), m, G, np.array([0.0, 30.0, 0.0]), W)
    )
    assert sol.force("finger0")[1] == pytest.approx(EXACT.f_max, rel=1e-5)


def test_the_solver_reuses_a_program_per_pattern_and_agrees_with_a_fresh_one():
    rng = np.random.default_rng(7)
    solver = WrenchSolver(0.5, G, W)
    for _ in range(5):
        cs = [
            finger("finger0", rng.uniform(-0.05, 0.05, 2), RIGHT, f_ref=rng.uniform(0, 2, 2)),
            finger("finger1", rng.uniform(-0.05, 0.05, 2), DOWN, f_ref=[0.0, -1.0]),
            ground("t:0", [rng.uniform(-0.05, 0.05), 0.0]),
        ]
        W_des = rng.uniform(-1, 1, 3) * [1.0, 1.0, 0.05]
        p = rng.uniform(-0.02, 0.02, 2) + [0.0, 0.05]
        a = solver.solve(cs, p, W_des)
        b = solve_wrench_program(build_wrench_program(cs, p, 0.5, G, W_des, W))
        np.testing.assert_allclose(a.f_W, b.f_W, atol=1e-5)
        np.testing.assert_allclose(a.wrench_error, b.wrench_error, atol=1e-5)
    assert solver.cache_size == 1
    solver.solve([cs[0], ground("t:0", [0.0, 0.0], role="sliding", slip=1.0)], p, W_des)
    assert solver.cache_size == 2


def test_a_program_refuses_another_pattern_and_bad_contacts():
    cs = [finger("finger0", [0.0, 0.1], DOWN), ground("t:0", [0.0, 0.0])]
    h = build_wrench_program(cs, np.zeros(2), 1.0, G, np.zeros(3), W)
    with pytest.raises(ValueError, match="differ from the program"):
        h.set_problem([cs[0], ground("t:0", [0.0, 0.0], mu=0.3)], np.zeros(2), np.zeros(3),
                      np.zeros(3))  # fmt: skip
    with pytest.raises(ValueError, match="unique"):
        build_wrench_program([cs[0], cs[0]], np.zeros(2), 1.0, G, np.zeros(3), W)
    with pytest.raises(ValueError, match="needs f_ref_W"):
        WrenchContact("finger0", np.zeros(2), UP, 0.8, "finger")
    with pytest.raises(ValueError, match="slip_sign"):
        WrenchContact("t:0", np.zeros(2), UP, 0.5, "sliding")
    with pytest.raises(ValueError, match="unit"):
        WrenchContact("t:0", np.zeros(2), np.array([0.0, 2.0]), 0.5, "sticking")
    with pytest.raises(ValueError, match="n_min"):
        WrenchWeights(torque_scale=0.1, f_max=1.0, n_min=2.0, reference_weight=0.0)


# ----------------------------------------------------------------- environment contacts


def test_environment_contact_modes_follow_the_planned_motion():
    """The push cube on the table: translating right both bottom corners slide with the
    friction against +x; rotating about the right corner it sticks and the left one opens;
    pushed down into the table both stick; held (or no motion) both stick, with the margin."""
    sc = push_scenario()
    X = np.array(sc.start)
    right = np.array([X[0] + 0.05, 0.0])
    slide = Motion("translation", X, X + [0.1, 0.0, 0.0])
    cs = environment_contacts(sc, X, slide, 3e-3, 0.1, 0.8)
    assert [c.role for c in cs] == ["sliding", "sliding"]
    for c in cs:
        assert c.mu == pytest.approx(0.5)
        assert c.slip_sign * c.t_W[0] > 0  # the object point slips along +x
    tip = Motion("rotation", X, rotate_pose_about(X, right, -0.3), right)
    cs = environment_contacts(sc, X, tip, 3e-3, 0.3 * 0.1, 0.8)
    assert len(cs) == 1 and cs[0].role == "sticking"
    np.testing.assert_allclose(cs[0].p_W, right, atol=1e-9)
    assert cs[0].mu == pytest.approx(0.8 * 0.5)
    down = Motion("translation", X, X + [0.0, -0.01, 0.0])
    assert [c.role for c in environment_contacts(sc, X, down, 3e-3, 0.01, 0.8)] == ["sticking"] * 2
    for held in (environment_contacts(sc, X, slide, 3e-3, 0.1, 0.8, hold=True),
                 environment_contacts(sc, X, None, 3e-3, 0.0, 0.8)):  # fmt: skip
        assert [(c.role, c.mu) for c in held] == [("sticking", pytest.approx(0.4))] * 2
    # lifted 5 mm: nothing within 3 mm
    assert environment_contacts(sc, X + [0.0, 5e-3, 0.0], slide, 3e-3, 0.1, 0.8) == []


def test_a_tilted_box_on_its_corner_has_one_sticking_contact_at_the_pivot():
    sc = tilt_scenario()
    pivot = np.array([0.04, 0.0])
    X = rotate_pose_about(np.array(sc.start), pivot, -0.2)
    tip = Motion("rotation", X, rotate_pose_about(X, pivot, -0.1), pivot)
    cs = environment_contacts(sc, X, tip, 3e-3, 0.1 * math.hypot(0.08, 0.16), 0.8)
    assert len(cs) == 1 and cs[0].role == "sticking"
    np.testing.assert_allclose(cs[0].p_W, pivot, atol=1e-9)
