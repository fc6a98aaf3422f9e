"""Tests of the force-feasibility QPs (paper IV-C, eqs. 1-3).

Three steps: constraint counts by type, ``CheckSatisfied`` at hand-made feasible forces, and
solves of small cases with known answers (feasible and infeasible). Then property tests: every
solution reported feasible passes the independent numpy checker, robustly feasible problems are
found feasible (cross-checked with scipy's LP solver), and the cached solver agrees with freshly
built programs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.geometry import transform_points
from hierplan.motion import rotation_about, translation
from hierplan.planners.object_pose.extraction import contact_modes
from hierplan.problem import load_scenario
from hierplan.programs.force_feasibility import (
    CONE_TOL,
    EQUILIBRIUM_TOL,
    K_MIN_FRACTION,
    ForceContact,
    ForceFeasibilitySolver,
    build_motion_program,
    build_stabilization_program,
    check_forces,
    environment_force_contacts,
    finger_contact,
    is_statically_stable,
    solve,
    static_stability,
    stored_contact_modes,
)
from hierplan.programs.force_feasibility.layout import Layout, Pattern
from hierplan.programs.force_feasibility.program import check_scalars, pattern_keys

MODELS = Path(__file__).resolve().parents[1] / "models"
M, G = 1.0, 9.81
W = M * G
CM = np.array([0.0, 0.1])  # centre of a 0.16 x 0.20 box standing on a table at y = 0
HALF_W, HEIGHT = 0.08, 0.20

PROPERTY_SETTINGS = settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def table_contacts(mu: float, mode: str = "sticking", slide=None) -> list[ForceContact]:
    """The two corner contacts of the box standing flat on the table."""
    return [
        ForceContact(f"table:{i}", [x, 0.0], [0.0, 1.0], mu, "environment", mode, slide)
        for i, x in enumerate((-HALF_W, HALF_W))
    ]


@pytest.fixture(scope="module")
def tumble():
    return load_scenario(MODELS / "tumble.yaml")


# ------------------------------------------------------------------- step 1: constraint counts


@pytest.mark.parametrize(
    "n_fingers, modes, motion",
    [
        (0, ["sticking", "sticking"], False),
        (2, ["sticking", "sticking"], False),
        (2, ["sticking", "sliding", "sliding", "sticking"], True),
        (1, ["sliding", "sliding"], True),
        (2, [], False),
    ],
)
def test_constraint_counts(n_fingers, modes, motion):
    fingers = [
        finger_contact(f"finger{i}", [-HALF_W, 0.05 + 0.05 * i], [1.0, 0.0], 0.8)
        for i in range(n_fingers)
    ]
    env = [
        ForceContact(
            f"env:{i}",
            [-HALF_W + 0.05 * i, 0.0],
            [0.0, 1.0],
            0.3,
            "environment",
            m,
            [1.0, 0.0] if m == "sliding" else None,
        )
        for i, m in enumerate(modes)
    ]
    contacts = fingers + env
    n = len(contacts)
    n_stick = n_fingers + modes.count("sticking")
    n_slide = modes.count("sliding")
    if motion:
        h = build_motion_program(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0])
    else:
        h = build_stabilization_program(contacts, M, G, CM, 20.0)
    prog = h.prog
    # Variables: (f_n, f_t) per contact, plus k for a motion program.
    assert prog.num_vars() == 2 * n + int(motion)
    # Linear equalities: equilibrium (3 rows) + one sliding binding (one row per sliding contact).
    eqs = prog.linear_equality_constraints()
    assert len(eqs) == 1 + (n_slide > 0)
    assert sum(b.evaluator().num_constraints() for b in eqs) == 3 + n_slide
    # Linear inequalities: the friction binding, two rows per sticking contact.
    lin = prog.linear_constraints()
    assert len(lin) == (n_stick > 0)
    assert sum(b.evaluator().num_constraints() for b in lin) == 2 * n_stick
    # Bounding boxes: f_n >= 0 (n rows) and, for a motion program, k >= k_min (1 row).
    boxes = prog.bounding_box_constraints()
    assert len(boxes) == 1 + int(motion)
    assert sum(b.evaluator().num_constraints() for b in boxes) == n + int(motion)
    # One Lorentz cone per finger, one quadratic cost f^T f.
    assert len(prog.lorentz_cone_constraints()) == n_fingers
    assert len(prog.quadratic_costs()) == 1
    # Bindings by role carry the same counts.
    assert len(h.bindings["finger_bound"]) == n_fingers
    assert len(h.bindings["sliding"]) == (n_slide > 0)
    assert len(h.bindings["k_min"]) == int(motion)
    assert h.names == tuple(c.name for c in contacts)
    # Every binding's description starts with its role (what infeasibility reports quote).
    for role, bindings in h.bindings.items():
        for b in bindings:
            assert b.evaluator().get_description().startswith(role)


def test_unbounded_fingers_have_no_cone():
    contacts = [finger_contact("finger0", [0.0, 0.0], [0.0, 1.0], 0.5)]
    h = build_stabilization_program(contacts, M, G, [0.0, 0.1], None)
    assert len(h.prog.lorentz_cone_constraints()) == 0


# ----------------------------------------------------------- step 2: CheckSatisfied by hand


def test_check_satisfied_at_resting_box():
    fingers = [finger_contact("finger0", [-HALF_W, 0.15], [1.0, 0.0], 0.8)]
    h = build_stabilization_program(fingers + table_contacts(0.3), M, G, CM, 20.0)
    x = np.array([0.0, 0.0, W / 2, 0.0, W / 2, 0.0])  # finger idle, table takes W/2 at each end
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), x, tol=1e-12)
    # Shift weight to one corner: force balance holds, torque balance breaks.
    x_bad = np.array([0.0, 0.0, W, 0.0, 0.0, 0.0])
    assert not h.prog.CheckSatisfied(h.bindings["equilibrium"][0], x_bad, tol=1e-9)
    # A finger pulling (f_n < 0) breaks the unilateral row only.
    x_pull = x.copy()
    x_pull[0] = -1.0
    assert not h.prog.CheckSatisfied(h.bindings["unilateral"][0], x_pull, tol=1e-9)
    # A finger force over max_force breaks its cone.
    x_big = x.copy()
    x_big[:2] = [15.0, 15.0]
    assert not h.prog.CheckSatisfied(h.bindings["finger_bound"][0], x_big, tol=1e-9)
    # ... and, with |f_t| = 15 > mu f_n = 12, the friction rows too.
    assert not h.prog.CheckSatisfied(h.bindings["friction"][0], x_big, tol=1e-9)


def _pushed_box_forces(mu: float, k: float) -> np.ndarray:
    """Hand solution of a box pushed along +x at the height of its centre by a frictionless
    finger, both table corners sliding: finger f_n = mu W + k, table f_t = -mu f_n; the torque
    row about the centre gives 0.08 (fn1 - fn0) = 0.1 mu (fn0 + fn1) with fn0 + fn1 = W."""
    diff = 0.1 * mu * W / HALF_W
    fn0, fn1 = (W - diff) / 2, (W + diff) / 2
    # contact frame of the table: n = +y, t = [-1, 0]; f_t = -mu f_n along the slip (+x) means
    # +mu f_n along t.
    return np.array([mu * W + k, 0.0, fn0, mu * fn0, fn1, mu * fn1, k])


def test_check_satisfied_at_pushed_box_and_friction_rows():
    mu = 0.3
    finger = finger_contact("finger0", [-HALF_W, CM[1]], [1.0, 0.0], 0.0)
    contacts = [finger, *table_contacts(mu, "sliding", [1.0, 0.0])]
    h = build_motion_program(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0])
    x = _pushed_box_forces(mu, k=1.0)
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), x, tol=1e-9)
    # Table friction pointing along the slip instead of against it breaks the sliding rows.
    x_wrong = x.copy()
    x_wrong[[3, 5]] *= -1
    assert not h.prog.CheckSatisfied(h.bindings["sliding"][0], x_wrong, tol=1e-9)
    # k below k_min breaks the k bound.
    x_stuck = _pushed_box_forces(mu, k=0.0)
    assert not h.prog.CheckSatisfied(h.bindings["k_min"][0], x_stuck, tol=1e-12)
    assert h.prog.CheckSatisfied(h.bindings["equilibrium"][0], x_stuck, tol=1e-9)


def test_friction_rows_reject_force_outside_cone():
    h = build_stabilization_program(
        [finger_contact("finger0", [0.0, 0.0], [0.0, 1.0], 0.5)], M, G, [0.0, 0.1], 20.0
    )
    assert h.prog.CheckSatisfied(h.bindings["friction"][0], np.array([2.0, 1.0]), tol=1e-12)
    assert not h.prog.CheckSatisfied(h.bindings["friction"][0], np.array([2.0, 1.1]), tol=1e-9)
    assert not h.prog.CheckSatisfied(h.bindings["friction"][0], np.array([2.0, -1.1]), tol=1e-9)


# ------------------------------------------------------------------ step 3: known answers


def test_box_resting_flat_shares_weight_equally():
    contacts = table_contacts(0.5)
    sol = solve(build_stabilization_program(contacts, M, G, CM, None))
    assert sol.feasible and sol.status == "feasible" and sol.reason == ""
    np.testing.assert_allclose(sol.f_W, [[0.0, W / 2], [0.0, W / 2]], atol=1e-7)
    np.testing.assert_allclose(sol.f_C, [[W / 2, 0.0], [W / 2, 0.0]], atol=1e-7)
    assert sol.k is None
    assert sol.cost == pytest.approx(W**2 / 2, rel=1e-7)
    assert sol.solver_status == "Solved" and sol.solve_time_s > 0.0
    assert check_forces(contacts, sol.f_W, M, G, CM, None) == []


def test_scenario_start_is_statically_stable(tumble):
    X = tumble.X_WO_start
    state = detect_contact_state(tumble, X)
    sol = static_stability(tumble, X, state)
    assert sol.feasible and is_statically_stable(tumble, X, state)
    np.testing.assert_allclose(sol.f_W, [[0.0, W / 2], [0.0, W / 2]], atol=1e-7)
    assert [n.split(":")[0] for n in sol.names] == ["table", "table"]


def test_box_on_its_corner_is_not_statically_stable(tumble):
    # Rotated by 0.3 rad about its bottom-right corner, which stays at (0.08, 0): the centre of
    # mass lies left of the corner, so nothing balances the torque of gravity.
    X = rotation_about(tumble.X_WO_start, np.array([HALF_W, 0.0]), 0.3).X_end
    state = detect_contact_state(tumble, X)
    assert len(state) == 1
    sol = static_stability(tumble, X, state)
    assert not sol.feasible and sol.status == "infeasible"
    assert not is_statically_stable(tumble, X, state)
    assert np.all(np.isnan(sol.f_W))


def test_free_object_is_not_stable(tumble):
    X = np.array([0.0, 0.5, 0.0])
    assert not is_statically_stable(tumble, X, frozenset())
    sol = solve(build_stabilization_program([], M, G, CM, None))
    assert sol.status == "infeasible" and "equilibrium" in sol.reason


@pytest.mark.parametrize("tilt, mu, stable", [(0.30, 0.35, True), (0.30, 0.25, False)])
def test_box_on_slope_sticks_iff_tan_below_mu(tilt, mu, stable):
    # A slope at angle tilt: normal (-sin, cos); the box's bottom corners at +-0.08 along it.
    n = np.array([-math.sin(tilt), math.cos(tilt)])
    u = np.array([math.cos(tilt), math.sin(tilt)])
    contacts = [ForceContact(f"slope:{i}", s * HALF_W * u, n, mu) for i, s in enumerate((-1, 1))]
    p_WCm = 0.1 * n
    sol = solve(build_stabilization_program(contacts, M, G, p_WCm, None))
    assert sol.feasible is stable  # tan(0.30) = 0.309
    if stable:
        assert check_forces(contacts, sol.f_W, M, G, p_WCm, None) == []
        np.testing.assert_allclose(sol.f_C[:, 0].sum(), W * math.cos(tilt), rtol=1e-7)
        np.testing.assert_allclose(sol.f_C[:, 1].sum(), -W * math.sin(tilt), rtol=1e-7)
    else:
        assert "friction" in sol.reason


@pytest.mark.parametrize("margin, feasible", [(-1e-3, True), (1e-3, False)])
def test_single_finger_support_outside_cone_is_infeasible(margin, feasible):
    # One finger under the centre of mass with its normal tilted by alpha: it must push exactly
    # (0, W), so f_t / f_n = tan(alpha), feasible iff tan(alpha) <= mu.
    mu = 0.5
    alpha = math.atan(mu) + margin
    finger = finger_contact("finger0", [0.0, 0.0], [math.sin(alpha), math.cos(alpha)], mu)
    sol = solve(build_stabilization_program([finger], M, G, [0.0, 0.1], 20.0))
    assert sol.feasible is feasible
    if feasible:
        np.testing.assert_allclose(sol.f_W, [[0.0, W]], atol=1e-7)
    else:
        assert sol.status == "infeasible"
        assert "friction[finger0]" in sol.reason
        assert "finger_bound" not in sol.reason


def test_box_pushed_sideways_slides_on_table():
    mu = 0.3
    finger = finger_contact("finger0", [-HALF_W, CM[1]], [1.0, 0.0], 0.0)  # frictionless
    contacts = [finger, *table_contacts(mu, "sliding", [1.0, 0.0])]
    h = build_motion_program(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0])
    sol = solve(h)
    assert sol.feasible
    k_min = K_MIN_FRACTION * W
    # The minimum-norm answer pushes with the least k: k = k_min.
    assert sol.k == pytest.approx(k_min, rel=1e-5)
    assert sol.f_W[0, 0] >= mu * W
    np.testing.assert_allclose(sol.f_C, _pushed_box_forces(mu, k_min)[:6].reshape(3, 2), atol=1e-6)
    # Table tangential forces oppose the slip (+x) with magnitude mu f_n.
    np.testing.assert_allclose(sol.f_W[1:, 0], -mu * sol.f_W[1:, 1], atol=1e-9)
    assert check_forces(contacts, sol.f_W, M, G, CM, 20.0, [1.0, 0.0, 0.0], sol.k, k_min) == []


def test_finger_with_friction_may_lift_while_pushing():
    # A finger with friction can also lift the box, unloading the table: then less than mu W
    # of push suffices, but the checker's sliding rows still hold.
    mu = 0.3
    finger = finger_contact("finger0", [-HALF_W, 0.05], [1.0, 0.0], 0.8)
    contacts = [finger, *table_contacts(mu, "sliding", [1.0, 0.0])]
    sol = solve(build_motion_program(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0]))
    assert sol.feasible
    table_normal = sol.f_W[1:, 1].sum()
    assert sol.f_W[0, 0] == pytest.approx(mu * table_normal + sol.k, abs=1e-6)
    assert check_forces(contacts, sol.f_W, M, G, CM, 20.0, [1.0, 0.0, 0.0], sol.k) == []


def test_push_needing_more_than_max_force_is_infeasible():
    mu = 0.3
    finger = finger_contact("finger0", [-HALF_W, CM[1]], [1.0, 0.0], 0.0)
    contacts = [finger, *table_contacts(mu, "sliding", [1.0, 0.0])]
    sol = solve(build_motion_program(contacts, M, G, CM, 0.9 * mu * W, [1.0, 0.0, 0.0]))
    assert not sol.feasible and sol.status == "infeasible"
    assert "finger_bound" in sol.reason and "finger0" in sol.reason


@pytest.mark.parametrize("max_force, feasible", [(7.86, True), (7.84, False)])
def test_pinch_needs_known_force(max_force, feasible):
    # Two fingers pinch the box from the sides, nothing else: friction carries W, so
    # f_t = W / 2 each and f_n >= W / (2 mu); the smallest |f| is (W / 2) sqrt(1 + 1 / mu^2)
    # = 7.852 N for mu = 0.8.
    mu = 0.8
    fingers = [
        finger_contact("finger0", [-HALF_W, CM[1]], [1.0, 0.0], mu),
        finger_contact("finger1", [HALF_W, CM[1]], [-1.0, 0.0], mu),
    ]
    need = W / 2 * math.sqrt(1 + 1 / mu**2)
    assert 7.84 < need < 7.86
    sol = solve(build_stabilization_program(fingers, M, G, CM, max_force))
    assert sol.feasible is feasible
    if feasible:
        np.testing.assert_allclose(np.hypot(*sol.f_W.T), [need, need], rtol=1e-6)
        assert check_forces(fingers, sol.f_W, M, G, CM, max_force) == []
    else:
        assert "finger_bound" in sol.reason
        assert f"{need:.4g} N" in sol.reason


def _tumble_motion(tumble):
    X0 = tumble.X_WO_start
    motion = rotation_about(X0, np.array([HALF_W, 0.0]), -0.1)  # tip over the right corner
    state = detect_contact_state(tumble, X0)
    env = environment_force_contacts(tumble, X0, state, motion)
    return X0, motion, env


def test_tumble_drops_breaking_contact_and_keeps_pivot(tumble):
    _, motion, env = _tumble_motion(tumble)
    assert len(env) == 1 and env[0].mode == "sticking"
    np.testing.assert_allclose(env[0].p_W, [HALF_W, 0.0], atol=1e-12)
    np.testing.assert_allclose(motion.direction, [0.1, 0.08, -1.0], atol=1e-12)


@pytest.mark.parametrize(
    "p, n, feasible",
    [
        ([-HALF_W, 0.19], [1.0, 0.0], True),  # top of the left face, pushing right
        ([HALF_W, 0.19], [-1.0, 0.0], False),  # top of the right face pushes the wrong way
    ],
)
def test_tumble_about_corner_with_one_finger(tumble, p, n, feasible):
    X0, motion, env = _tumble_motion(tumble)
    finger = finger_contact("finger0", p, n, tumble.robot.friction)
    contacts = [finger, *env]
    d = motion.direction
    sol = solve(build_motion_program(contacts, M, G, X0[:2], tumble.robot.max_force, d))
    assert sol.feasible is feasible
    if feasible:
        assert sol.k > 0
        assert check_forces(contacts, sol.f_W, M, G, X0[:2], tumble.robot.max_force, d, sol.k) == []
        # The finger's moment about the pivot exceeds gravity's restoring moment W * 0.08.
        r = np.asarray(p) - np.array([HALF_W, 0.0])
        assert -(r[0] * sol.f_W[0, 1] - r[1] * sol.f_W[0, 0]) > W * HALF_W
    else:
        assert sol.status == "infeasible"


def test_unpushed_sliding_box_cannot_move_and_diagnosis_gives_k():
    # No finger: sliding friction alone accelerates the box against the slip, k = -mu W.
    mu = 0.3
    contacts = table_contacts(mu, "sliding", [1.0, 0.0])
    sol = solve(build_motion_program(contacts, M, G, CM, None, [1.0, 0.0, 0.0]))
    assert sol.status == "infeasible"
    assert f"k_min: the contacts balance the wrench only with k = {-mu * W:.4g}" in sol.reason


def test_penetrating_motion_is_rejected(tumble):
    X0 = tumble.X_WO_start
    down = translation(X0, X0 + np.array([0.0, -0.01, 0.0]))
    with pytest.raises(ValueError, match="penetrate"):
        environment_force_contacts(tumble, X0, detect_contact_state(tumble, X0), down)


def test_translation_contacts_slide_with_velocity(tumble):
    X0 = tumble.X_WO_start
    motion = translation(X0, X0 + np.array([0.05, 0.0, 0.0]))
    env = environment_force_contacts(tumble, X0, detect_contact_state(tumble, X0), motion)
    assert [c.mode for c in env] == ["sliding", "sliding"]
    for c in env:
        np.testing.assert_allclose(c.slide_dir_W, [1.0, 0.0])
        assert c.slide_sign == -1.0  # t = [-1, 0] for the table normal +y


# ------------------------------------------------ contact modes stored by the object-pose stage


def _tag(scenario, motion, state):
    """Stores the object-pose stage's contact modes on ``motion``, as its path extraction does."""
    cps, modes = contact_modes(scenario, motion, state)
    motion.extra.update(contact_points=cps, modes=modes, state_start=state)
    return modes


def _corner_pose(tumble):
    """The box turned by -0.3 rad with its bottom-right vertex v1 on the block's top-left corner
    (0.205, 0.04): one vertex-vertex PC, two point contacts at the corner with the block's top
    (+y) and left (-x) face normals."""
    theta = -0.3
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    p = np.array([0.205, 0.04]) - R @ np.array([HALF_W, -0.1])
    X = np.array([*p, theta])
    state = detect_contact_state(tumble, X)
    cps = environment_contact_points(tumble, X, state)
    assert [pc.kind for pc in state] == ["vertex-vertex"] and len(cps) == 2
    np.testing.assert_allclose([c.n_W for c in cps], [[0.0, 1.0], [-1.0, 0.0]], atol=1e-12)
    return X, state, R


@pytest.mark.parametrize(
    "offset, modes, kept, slip",
    [
        # Along the block's top face: sliding there, leaving the left face.
        ([0.02, 0.0, 0.0], ["sliding", "breaking"], "block:0", [1.0, 0.0]),
        # Down the block's left face: leaving the top face.
        ([0.0, -0.02, 0.0], ["breaking", "sliding"], "block:1", [0.0, -1.0]),
    ],
)
def test_corner_vertex_leaving_one_face_is_breaking(tumble, offset, modes, kept, slip):
    X, state, _ = _corner_pose(tumble)
    motion = translation(X, X + np.array(offset))
    # Motion.contact_mode alone sees the vertex moving into the face it leaves.
    with pytest.raises(ValueError, match="penetrate"):
        environment_force_contacts(tumble, X, state, motion)
    assert _tag(tumble, motion, state) == modes
    env = environment_force_contacts(tumble, X, state, motion)
    assert [c.name for c in env] == [kept] and env[0].mode == "sliding"
    np.testing.assert_allclose(env[0].slide_dir_W, slip, atol=1e-12)


def test_push_along_block_top_with_corner_breaking(tumble):
    # One finger low on the box's left face pushes it along the block's top face: the only
    # force-carrying environment contact slides, its friction opposing the slip (+x).
    X, state, R = _corner_pose(tumble)
    motion = translation(X, X + np.array([0.02, 0.0, 0.0]))
    _tag(tumble, motion, state)
    env = environment_force_contacts(tumble, X, state, motion)
    p_W = transform_points(X, np.array([[-HALF_W, -0.05]]))[0]
    finger = finger_contact("finger0", p_W, R @ np.array([1.0, 0.0]), tumble.robot.friction)
    contacts = [*env, finger]
    d, fmax = motion.direction, tumble.robot.max_force
    sol = solve(build_motion_program(contacts, M, G, X[:2], fmax, d))
    assert sol.feasible, sol.reason
    assert check_forces(contacts, sol.f_W, M, G, X[:2], fmax, d, sol.k) == []
    f_block = sol.force("block:0")
    assert f_block[1] > 0.0
    assert f_block[0] == pytest.approx(-tumble.friction["block"] * f_block[1], abs=1e-7)


def test_closing_slide_of_two_contacts_is_making(tumble):
    # The box stands on the table 0.5 mm left of the block (within the contact tolerance, so
    # the state has both PCs) and slides right to close the gap: the block's points are making
    # and carry no force, the table's slide. A frictionless finger at the centre's height then
    # needs exactly the hand solution of a pushed box: f = mu W + k_min, and the table's normal
    # forces fn = (W -+ 0.1 mu W / 0.08) / 2 at the left and right corners.
    X = np.array([0.205 - HALF_W - 0.0005, 0.1, 0.0])
    state = detect_contact_state(tumble, X)
    assert sorted(pc.obstacle for pc in state) == ["block", "table"]
    motion = translation(X, X + np.array([0.0005, 0.0, 0.0]))
    with pytest.raises(ValueError, match="penetrate"):
        environment_force_contacts(tumble, X, state, motion)
    assert _tag(tumble, motion, state) == ["making", "making", "sliding", "sliding"]
    env = environment_force_contacts(tumble, X, state, motion)
    assert [c.name for c in env] == ["table:0", "table:1"]
    assert all(c.mode == "sliding" and c.slide_sign == -1.0 for c in env)
    finger = finger_contact("finger0", [X[0] - HALF_W, X[1]], [1.0, 0.0], 0.0)
    contacts = [*env, finger]
    sol = solve(build_motion_program(contacts, M, G, X[:2], 20.0, motion.direction))
    assert sol.feasible, sol.reason
    mu, k_min = tumble.friction["table"], K_MIN_FRACTION * W
    diff = 0.1 * mu * W / HALF_W
    right, left = (W + diff) / 2, (W - diff) / 2
    assert env[0].p_W[0] > env[1].p_W[0]  # table:0 is the right corner
    np.testing.assert_allclose(
        sol.f_W, [[-mu * right, right], [-mu * left, left], [mu * W + k_min, 0.0]], atol=1e-6
    )


def test_stored_modes_penetrating_other_state_and_malformed(tumble):
    X0 = tumble.X_WO_start
    state = detect_contact_state(tumble, X0)
    cps = environment_contact_points(tumble, X0, state)
    slide = translation(X0, X0 + np.array([0.05, 0.0, 0.0]))
    # A stored penetrating mode makes the motion unrealisable, as contact_mode's None does.
    slide.extra.update(contact_points=cps, modes=["sliding", "penetrating"], state_start=state)
    with pytest.raises(ValueError, match=r"table:1 .* would penetrate table"):
        environment_force_contacts(tumble, X0, state, slide)
    # Modes stored for another start state do not apply: contact_mode decides.
    other = translation(X0, X0 + np.array([0.05, 0.0, 0.0]))
    other.extra.update(contact_points=cps, modes=["making", "making"], state_start=frozenset())
    assert stored_contact_modes(other, state, cps) is None
    assert [c.mode for c in environment_force_contacts(tumble, X0, state, other)] == [
        "sliding",
        "sliding",
    ]
    # Nor do modes stored for other points (the same state at another pose).
    moved = environment_contact_points(tumble, X0 + np.array([0.01, 0.0, 0.0]), state)
    assert stored_contact_modes(slide, state, moved) is None
    bad = translation(X0, X0 + np.array([0.05, 0.0, 0.0]))
    bad.extra.update(contact_points=cps, modes=["sliding"], state_start=state)
    with pytest.raises(ValueError, match="2 contact points but 1 modes"):
        environment_force_contacts(tumble, X0, state, bad)
    bad.extra.update(modes=["sliding", "rolling"])
    with pytest.raises(ValueError, match="unknown contact mode 'rolling'"):
        environment_force_contacts(tumble, X0, state, bad)


def test_malformed_input_raises():
    c = table_contacts(0.5)
    with pytest.raises(ValueError, match="unit"):
        ForceContact("x", [0, 0], [0, 2.0], 0.5)
    with pytest.raises(ValueError, match="mu"):
        ForceContact("x", [0, 0], [0, 1.0], -0.1)
    with pytest.raises(ValueError, match="slide_dir_W"):
        ForceContact("x", [0, 0], [0, 1.0], 0.1, "environment", "sliding")
    with pytest.raises(ValueError, match="tangential"):
        ForceContact("x", [0, 0], [0, 1.0], 0.1, "environment", "sliding", [0.0, 1.0])
    with pytest.raises(ValueError, match="breaking"):
        ForceContact("x", [0, 0], [0, 1.0], 0.1, "environment", "breaking")
    with pytest.raises(ValueError, match="unique"):
        build_stabilization_program([c[0], c[0]], M, G, CM, None)
    with pytest.raises(ValueError, match="mass"):
        build_stabilization_program(c, 0.0, G, CM, None)
    with pytest.raises(ValueError, match="direction"):
        build_motion_program(c, M, G, CM, None, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="max_force"):
        build_stabilization_program(c, M, G, CM, -1.0)


# ------------------------------------------------------------------- the cached fast path


def test_cached_solver_matches_fresh_and_counts():
    solver = ForceFeasibilitySolver()
    rng = np.random.default_rng(7)
    mu = 0.3
    for _ in range(20):
        h_f = rng.uniform(0.02, 0.18)
        finger = finger_contact("finger0", [-HALF_W, h_f], [1.0, 0.0], rng.uniform(0, 1))
        contacts = [finger, *table_contacts(mu, "sliding", [1.0, 0.0])]
        fmax = rng.uniform(2.0, 6.0)
        a = solver.move(contacts, M, G, CM, fmax, [1.0, 0.0, 0.0])
        b = solve(build_motion_program(contacts, M, G, CM, fmax, [1.0, 0.0, 0.0]), False)
        assert a.feasible == b.feasible and a.status == b.status
        if a.feasible:
            np.testing.assert_allclose(a.f_W, b.f_W, atol=1e-6)
            assert a.k == pytest.approx(b.k, abs=1e-6)
        s1 = solver.stabilize(table_contacts(rng.uniform(0, 1)), M, G, CM, None)
        assert s1.feasible
        np.testing.assert_allclose(s1.f_W, [[0.0, W / 2], [0.0, W / 2]], atol=1e-7)
    assert solver.programs_solved == 40
    assert solver.cache_size == 2
    assert 0.0 < solver.clarabel_time_s < solver.total_time_s


def test_cached_results_survive_reuse_of_their_program():
    # Results decode their forces lazily; a later solve on the same cached program must not
    # change an earlier result (the planner keeps results in dicts).
    solver = ForceFeasibilitySolver()
    d = [1.0, 0.0, 0.0]

    def push(height):
        finger = finger_contact("finger0", [-HALF_W, height], [1.0, 0.0], 0.0)
        return [finger, *table_contacts(0.3, "sliding", [1.0, 0.0])]

    a = solver.move(push(0.05), M, G, CM, 20.0, d)
    b = solver.move(push(0.15), M, G, CM, 20.0, d)
    assert solver.cache_size == 1 and a.feasible and b.feasible
    ref = solve(build_motion_program(push(0.05), M, G, CM, 20.0, d), False)
    np.testing.assert_allclose(a.f_W, ref.f_W, atol=1e-9)
    assert a.k == pytest.approx(ref.k, abs=1e-9)
    # The two pushes differ (the finger's height moves the table's normal forces).
    assert np.max(np.abs(a.f_W - b.f_W)) > 1e-3
    # Infeasible results carry NaN forces and no residuals (nothing was solved to check).
    c = solver.stabilize([finger_contact("finger0", [0.0, 0.0], [0.0, 1.0], 0.5)], M, G, CM, 1.0)
    assert c.status == "infeasible" and not c
    assert np.all(np.isnan(c.f_W)) and math.isnan(c.cost)
    assert math.isnan(c.equilibrium_residual)
    assert "admit no forces" in c.reason


def test_cached_solver_rejects_malformed_input():
    solver = ForceFeasibilitySolver()
    c = table_contacts(0.5)
    assert solver.stabilize(c, M, G, CM, None).feasible  # memoised valid scalars
    with pytest.raises(ValueError, match="mass"):
        solver.stabilize(c, 0.0, G, CM, None)
    with pytest.raises(ValueError, match="mass"):
        solver.stabilize(c, math.nan, G, CM, None)
    with pytest.raises(ValueError, match="unique"):
        solver.stabilize([c[0], c[0]], M, G, CM, None)
    with pytest.raises(TypeError, match="ForceContact"):
        solver.stabilize([object()], M, G, CM, None)
    with pytest.raises(ValueError, match="p_WCm"):
        solver.stabilize(c, M, G, [0.0, math.inf], None)
    with pytest.raises(ValueError, match="direction"):
        solver.move(c, M, G, CM, None, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="direction"):
        solver.move(c, M, G, CM, None, [1.0, 0.0])
    with pytest.raises(ValueError, match="k_min"):
        solver.move(c, M, 0.0, CM, None, [1.0, 0.0, 0.0])
    assert solver.programs_solved == 1


# --------------------------------------------------------------------- property tests

finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def contact_sets(draw, motion: bool = False):
    """Contacts on the boundary of a random box at a random pose: some fingers, some
    environment contacts, inward normals, random friction (and, for motion, random modes)."""
    hw = draw(st.floats(0.03, 0.2))
    hh = draw(st.floats(0.03, 0.2))
    theta = draw(st.floats(-math.pi, math.pi))
    p_WCm = np.array([draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))])
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    n_contacts = draw(st.integers(1, 6))
    n_fingers = draw(st.integers(0, min(2, n_contacts)))
    contacts = []
    for i in range(n_contacts):
        side = draw(st.integers(0, 3))
        s = draw(st.floats(-1.0, 1.0))
        local = [
            (np.array([s * hw, -hh]), np.array([0.0, 1.0])),
            (np.array([hw, s * hh]), np.array([-1.0, 0.0])),
            (np.array([s * hw, hh]), np.array([0.0, -1.0])),
            (np.array([-hw, s * hh]), np.array([1.0, 0.0])),
        ][side]
        p = p_WCm + R @ local[0]
        n = R @ local[1]
        mu = draw(st.floats(0.0, 1.5))
        kind = "finger" if i < n_fingers else "environment"
        mode = "sticking"
        slide = None
        if motion and draw(st.booleans()):
            mode = "sliding"
            slide = R @ np.array([-local[1][1], local[1][0]]) * draw(st.sampled_from([-1.0, 1.0]))
        contacts.append(ForceContact(f"c{i}", p, n, mu, kind, mode, slide))
    max_force = draw(st.one_of(st.none(), st.floats(1.0, 40.0)))
    mass = draw(st.floats(0.1, 3.0))
    return contacts, mass, p_WCm, max_force


def _assert_sound(sol, contacts, mass, p_WCm, max_force, direction=None, k_min=0.0):
    # numerical_failure is allowed (ill-conditioned draws, e.g. mu = 1e-6 contacts that would
    # need mega-newton squeezes): it is never reported feasible, and the LP cross-checks below
    # make sure no robustly feasible problem ends up there.
    assert sol.status in ("feasible", "infeasible", "numerical_failure")
    if sol.feasible:
        problems = check_forces(
            contacts,
            sol.f_W,
            mass,
            G,
            p_WCm,
            max_force,
            direction,
            sol.k,
            k_min,
            eq_tol=EQUILIBRIUM_TOL,
            cone_tol=CONE_TOL,
        )
        assert problems == []
        assert sol.equilibrium_residual <= EQUILIBRIUM_TOL
        assert max(sol.friction_violation, sol.bound_violation) <= CONE_TOL
    else:
        assert sol.reason


def _lp_feasible(contacts, mass, p_WCm, shrink: float, direction=None, k_min=0.0) -> bool:
    """scipy/HiGHS feasibility of eqs. (1)-(2), or (3) with ``direction``, without finger force
    bounds; every friction coefficient is shrunk by ``shrink``, every f_n and k - k_min kept
    above ``shrink``, every force component below ``1000 m g``, and the LP's answer must meet
    its rows to 1e-9 (HiGHS accepts rows violated by up to 1e-7, and near-singular draws are
    feasible only with forces of 1e8 N), so a True answer is robustly feasible. Written from
    the paper's equations with the contact-frame convention t = [-n_y, n_x]; sliding rows
    f_t = -s mu f_n."""
    n = len(contacts)
    nv = 2 * n + (direction is not None)
    A = np.zeros((3, nv))
    for i, c in enumerate(contacts):
        r = c.p_W - p_WCm
        for j, v in enumerate((c.n_W, c.t_W)):
            A[:2, 2 * i + j] = v
            A[2, 2 * i + j] = r[0] * v[1] - r[1] * v[0]
    if direction is not None:
        A[:, -1] = -np.asarray(direction)
    A_eq, b_eq = [*A], [0.0, mass * G, 0.0]
    rows = []
    for i, c in enumerate(contacts):
        if c.mode == "sliding":
            row = np.zeros(nv)
            row[2 * i] = c.slide_sign * c.mu
            row[2 * i + 1] = 1.0
            A_eq.append(row)
            b_eq.append(0.0)
            continue
        mu = max(c.mu - shrink, 0.0)
        for sgn in (1.0, -1.0):
            row = np.zeros(nv)
            row[2 * i] = -mu
            row[2 * i + 1] = sgn
            rows.append(row)
    cap = 1e3 * mass * G
    bounds = [(shrink, cap) if j % 2 == 0 else (-cap, cap) for j in range(2 * n)]
    if direction is not None:
        bounds.append((k_min + shrink, cap))
    A_ub, A_eq = np.array(rows).reshape(-1, nv), np.array(A_eq)
    res = linprog(
        np.zeros(nv),
        A_ub=A_ub,
        b_ub=np.zeros(len(rows)),
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
    )
    if res.status != 0:
        return False
    exact = np.max(np.abs(A_eq @ res.x - b_eq)) <= 1e-9
    return bool(exact and (not len(rows) or np.max(A_ub @ res.x) <= 1e-9))


@PROPERTY_SETTINGS
@given(contact_sets())
def test_property_stabilization_solutions_pass_checker(case):
    contacts, mass, p_WCm, max_force = case
    sol = solve(build_stabilization_program(contacts, mass, G, p_WCm, max_force), diagnose=False)
    _assert_sound(sol, contacts, mass, p_WCm, max_force)
    if max_force is None and _lp_feasible(contacts, mass, p_WCm, shrink=1e-4):
        assert sol.feasible


@PROPERTY_SETTINGS
@given(contact_sets(motion=True), st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))
def test_property_motion_solutions_pass_checker(case, direction):
    contacts, mass, p_WCm, max_force = case
    d = np.array(direction)
    if not np.any(d != 0.0):
        d = np.array([1.0, 0.0, 0.0])
    h = build_motion_program(contacts, mass, G, p_WCm, max_force, d)
    sol = solve(h, diagnose=False)
    _assert_sound(sol, contacts, mass, p_WCm, max_force, d, h.k_min)
    if sol.feasible:
        assert sol.k >= h.k_min - CONE_TOL
    if max_force is None and _lp_feasible(contacts, mass, p_WCm, 1e-4, d, h.k_min):
        assert sol.feasible


@PROPERTY_SETTINGS
@given(st.lists(contact_sets(motion=True), min_size=2, max_size=4))
def test_property_cached_equals_fresh(cases):
    """The cached solver, one Clarabel solver per pattern whose data each program replaces,
    decides every program as a freshly built one: feasible or not alike, with the same forces.
    Clarabel keeps the scaling of a pattern's first program for the later ones, so on an
    ill-conditioned draw (a normal 1e-5 off the needed direction) one of two infeasible
    answers may be Clarabel giving up rather than a certificate."""
    solver = ForceFeasibilitySolver()
    for i, (contacts, mass, p_WCm, max_force) in enumerate(cases):
        if i % 2:
            d = np.array([0.3, -0.2, 1.0])
            a = solver.move(contacts, mass, G, p_WCm, max_force, d)
            b = solve(build_motion_program(contacts, mass, G, p_WCm, max_force, d), False)
        else:
            a = solver.stabilize(contacts, mass, G, p_WCm, max_force)
            b = solve(build_stabilization_program(contacts, mass, G, p_WCm, max_force), False)
        assert a.feasible == b.feasible
        assert a.status == b.status or "numerical_failure" in (a.status, b.status)
        if a.feasible:
            assert np.array_equal(a.f_W, b.f_W)
    assert solver.programs_solved == len(cases)


@PROPERTY_SETTINGS
@given(
    contact_sets(motion=True),
    st.booleans(),
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
)
def test_property_fast_path_answers_as_drake_clarabel(case, motion, direction):
    """The cached solver's fast path (Clarabel called directly on the program's data) answers
    as Drake's Clarabel solve of the same program: the same status (feasible, infeasible or
    failed), feasible forces that pass the checker and agree within Clarabel's tolerances; the
    forces a cached solution reports are those of the Drake solve, bit for bit."""
    contacts, mass, p_WCm, max_force = case
    d = np.array(direction) if motion else None
    if motion and not np.any(d != 0.0):
        d = np.array([1.0, 0.0, 0.0])
    keys = pattern_keys(contacts)
    k_min = check_scalars(mass, G, max_force, motion, None)
    bounded = max_force is not None and any(fg for fg, _ in keys)
    L = Layout(Pattern(keys, motion, bounded), [c.name for c in contacts])
    cs = tuple(contacts)
    dd = None if d is None else tuple(d.tolist())
    L.set_data(cs, mass * G, p_WCm[0], p_WCm[1], max_force, dd, k_min)
    fast = L.solve_fast(cs)
    L.sync_drake()
    ref = L.solve(cs)
    assert fast.status == ref.status
    _assert_sound(fast, contacts, mass, p_WCm, max_force, d, k_min or 0.0)
    if fast.feasible:
        scale = max(1.0, float(np.max(np.abs(ref.f_W))))
        np.testing.assert_allclose(fast.f_W, ref.f_W, atol=1e-5 * scale)
    solver = ForceFeasibilitySolver()
    if motion:
        a = solver.move(contacts, mass, G, p_WCm, max_force, d)
        b = solve(build_motion_program(contacts, mass, G, p_WCm, max_force, d), False)
    else:
        a = solver.stabilize(contacts, mass, G, p_WCm, max_force)
        b = solve(build_stabilization_program(contacts, mass, G, p_WCm, max_force), False)
    assert a.status == b.status == ref.status
    if a.feasible:
        assert np.array_equal(a.solver_f_C, fast.f_C)  # Clarabel's own answer, unchanged
        assert np.array_equal(a.f_W, b.f_W) and a.k == b.k and a.cost == b.cost
        assert np.array_equal(a.solver_f_C, fast.f_C)  # reading the Drake forces keeps it
        np.testing.assert_allclose(a.solver_f_C, a.f_C, atol=1e-5 * scale)


@PROPERTY_SETTINGS
@given(contact_sets(motion=True), st.booleans())
def test_property_csc_matrices_solve_as_scipys(case, motion):
    """The layouts hand Clarabel their own compressed-column matrices (no scipy import in the
    planning process): ``A`` is the program's dense matrix ``M`` and ``P`` twice the identity
    on the forces, each is a canonical matrix to scipy and equals its ``csc_matrix`` of the
    same arrays, and Clarabel's answer from them is the layout's own fast solve, float for
    float."""
    import clarabel
    import scipy.sparse as sp

    from hierplan.programs.force_feasibility.layout import CLARABEL_SETTINGS, CscMatrix

    contacts, mass, p_WCm, max_force = case
    d = (1.0, 0.0, 0.3) if motion else None
    keys = pattern_keys(contacts)
    k_min = check_scalars(mass, G, max_force, motion, None)
    bounded = max_force is not None and any(fg for fg, _ in keys)
    L = Layout(Pattern(keys, motion, bounded), [c.name for c in contacts])
    cs = tuple(contacts)
    L.set_data(cs, mass * G, p_WCm[0], p_WCm[1], max_force, d, k_min)
    P, q, A, b, cones = L.clarabel_problem()
    assert isinstance(A, CscMatrix) and isinstance(P, CscMatrix)
    assert np.array_equal(A.toarray(), L.M)  # every entry of the program, none lost or moved
    nf = 2 * len(contacts)
    want_P = np.zeros((L.nv, L.nv))
    want_P[np.arange(nf), np.arange(nf)] = 2.0  # f^T f on the forces, nothing on k
    assert np.array_equal(P.toarray(), want_P)
    ref = [sp.csc_matrix((m.data, m.indices, m.indptr), shape=m.shape) for m in (P, A)]
    for ours, theirs in zip((P, A), ref, strict=True):
        assert theirs.has_canonical_format  # sorted rows, no duplicates, as ours claims
        assert np.array_equal(ours.toarray(), theirs.toarray()) and ours.nnz == theirs.nnz
    ours = clarabel.DefaultSolver(P, q, A, b, cones, CLARABEL_SETTINGS).solve()
    theirs = clarabel.DefaultSolver(ref[0], q, ref[1], b, cones, CLARABEL_SETTINGS).solve()
    assert str(ours.status) == str(theirs.status)
    assert np.array_equal(np.array(ours.x), np.array(theirs.x))
    fast = L.solve_fast(cs)  # the layout's own solve: the same program, the same answer
    assert fast.solver_status == str(ours.status)
    if fast.feasible:
        assert np.array_equal(fast.solver_f_C.ravel(), np.array(ours.x)[:nf])


def test_csc_matrix_rejects_inconsistent_arrays():
    from hierplan.programs.force_feasibility.layout import CscMatrix

    M = CscMatrix(np.array([1.0, 2.0]), np.array([0, 1]), np.array([0, 1, 2]), (2, 2))
    assert np.array_equal(M.toarray(), np.eye(2) * [1.0, 2.0]) and M.nnz == 2
    with pytest.raises(ValueError, match="indptr"):
        CscMatrix(np.array([1.0]), np.array([0]), np.array([0, 1, 2]), (2, 2))
    with pytest.raises(ValueError, match="same length"):
        CscMatrix(np.array([1.0, 2.0]), np.array([0]), np.array([0, 1, 2]), (2, 2))


def test_solver_forces_need_no_second_solve(drake_solves):
    """A cached solution's :attr:`solver_f_C` is Clarabel's own answer, checked and within
    tolerance of the Drake solve, read without running that solve; :attr:`f_C` runs it, once."""
    calls = drake_solves
    solver = ForceFeasibilitySolver()
    finger = finger_contact("finger0", [-HALF_W, 0.1], [1.0, 0.0], 0.2)
    contacts = [finger, *table_contacts(0.3, "sliding", [1.0, 0.0])]
    a = solver.move(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0])
    assert a.feasible
    mine = a.solver_f_C
    assert calls == []
    N = np.array([c.n_W for c in contacts])
    T = np.stack([-N[:, 1], N[:, 0]], axis=1)
    f_W = mine[:, :1] * N + mine[:, 1:] * T
    direction = np.array([1.0, 0.0, 0.0])
    k_min = K_MIN_FRACTION * M * G
    problems = check_forces(
        contacts, f_W, M, G, CM, 20.0, direction, a.k, k_min,
        eq_tol=EQUILIBRIUM_TOL, cone_tol=CONE_TOL,
    )  # fmt: skip
    assert calls == [1]  # a.k reads the Drake solve
    assert problems == []
    calls.clear()
    ref = solve(build_motion_program(contacts, M, G, CM, 20.0, direction), False)
    assert np.array_equal(a.f_C, ref.f_C) and calls == [1]  # the reference's own solve
    np.testing.assert_allclose(mine, ref.f_C, atol=1e-6)
    assert np.array_equal(a.solver_f_C, mine)
    infeasible = solver.move(contacts[:1], M, G, CM, 20.0, direction)
    assert not infeasible.feasible and np.isnan(infeasible.solver_f_C).all()


def test_cached_solution_copies_carry_the_drake_forces():
    """A cached solution whose forces were not read yet pickles (and copies) with the forces
    of the Drake solve, not with the solve itself."""
    import copy
    import pickle

    solver = ForceFeasibilitySolver()
    finger = finger_contact("finger0", [-HALF_W, 0.1], [1.0, 0.0], 0.2)
    contacts = [finger, *table_contacts(0.3, "sliding", [1.0, 0.0])]
    a = solver.move(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0])
    ref = solve(build_motion_program(contacts, M, G, CM, 20.0, [1.0, 0.0, 0.0]), False)
    for b in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a)):
        assert b.feasible and b.status == ref.status
        assert np.array_equal(b.f_W, ref.f_W) and b.k == ref.k
