"""The geometric-validity program builder (paper IV-A), tested in three steps: constraint counts
by type against the docstring's formula, ``CheckSatisfied`` at hand-made valid points, and IPOPT
solves of small states whose answer is known exactly (feasible and infeasible)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.collision import CollisionWorld
from hierplan.contacts import PrincipalContact
from hierplan.geometry import Feature, rotate_vectors
from hierplan.problem import loads_scenario
from hierplan.programs.geometric_validity import (
    ValidityChecker,
    build_geometric_validity_program,
    realizes,
    solve_geometric_validity,
)

BOTH = ["table", "block"]


def pc(obstacle: str, a: str, b: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(a), Feature.parse(b))


def S(*pcs: PrincipalContact) -> frozenset[PrincipalContact]:
    return frozenset(pcs)


# The box in the corner of table and block: bottom e0 on the table top e2, right side e1 against
# the block's left face e3 (x = 0.205). The pose is fixed: x = 0.205 - 0.08, y = 0.10, theta = 0.
CORNER = S(pc("table", "e0", "e2"), pc("block", "e1", "e3"))
X_CORNER = np.array([0.125, 0.10, 0.0])

# Bottom-left corner v0 on the table, bottom-right corner v1 on the block's top-left corner v3
# (0.205, 0.04): the bottom edge (0.16 long) rises 0.04, so theta = asin(0.04 / 0.16).
TILTED = S(pc("table", "v0", "e2"), pc("block", "v1", "v3"))
TH_TILTED = math.asin(0.04 / 0.16)


def tilted_pose(tumble) -> np.ndarray:
    v1 = tumble.object.polygon.vertices[1]
    xy = np.array([0.205, 0.04]) - rotate_vectors(TH_TILTED, v1)
    return np.array([xy[0], xy[1], TH_TILTED])


def roles(handle) -> dict[str, int]:
    return {k: len(v) for k, v in handle.bindings.items()}


def values(handle, X, separators=None) -> np.ndarray:
    v = np.zeros(handle.prog.num_vars())
    handle.prog.SetDecisionVariableValueInVector(handle.X, X, v)
    for name, val in (separators or {}).items():
        handle.prog.SetDecisionVariableValueInVector(handle.separators[name], val, v)
    return v


# ------------------------------------------------------------------------------ counts


@pytest.mark.parametrize(
    "state, generic, boxes, n_vars, by_role",
    [
        # Both lines are the obstacles' own edges (fixed): only object rows, n - 2 per obstacle,
        # (4 - 2) + (4 - 2) = 4; E = 1 + 1; R = 2 + 2.  4 + 2 + 4 = 10; one box (the pose).
        (CORNER, 10, 1, 3, {"contact": 2, "range": 4, "separation": 4, "bounds": 1}),
        # Table line fixed: n - 1 = 3 object rows. Block has no PC, its line moves: n = 4 object
        # rows and n_k = 4 obstacle rows. E = 1, R = 2.  3 + 8 + 1 + 2 = 14; boxes: pose, sep.
        (S(pc("table", "v1", "e2")), 14, 2, 5, {"contact": 1, "range": 2, "separation": 11}),
        # Table (vertex-edge): 3 object rows. Block (vertex-vertex, moving line through v3):
        # n - 1 = 3 object rows and n_k - 1 = 3 obstacle rows. E = 1 + 2, R = 2 + 0.
        # 3 + 6 + 3 + 2 = 14; boxes: pose and the block's phi.
        (TILTED, 14, 2, 4, {"contact": 3, "range": 2, "separation": 9}),
        # Edge-vertex (box e1 on the block's corner v3): the line is the object's edge, moving:
        # block rows n_k - 1 = 3, object rows n - 2 = 2; table vertex-edge: 3 object rows.
        # E = 1 + 1, R = 2 + 2.  (2 + 3) + 3 + 2 + 4 = 14; one box.
        (
            S(pc("table", "v1", "e2"), pc("block", "e1", "v3")),
            14,
            1,
            3,
            {"contact": 2, "range": 4, "separation": 8},
        ),
    ],
)
def test_constraint_counts_follow_the_docstring_formula(
    tumble, state, generic, boxes, n_vars, by_role
):
    h = build_geometric_validity_program(tumble, state, np.array([0.1, 0.1, 0.0]), BOTH)
    assert len(h.prog.generic_constraints()) == generic
    assert len(h.prog.bounding_box_constraints()) == boxes
    assert len(h.prog.linear_constraints()) == 0
    assert len(h.prog.linear_equality_constraints()) == 0
    assert len(h.prog.GetAllConstraints()) == generic + boxes
    got = roles(h)
    assert {k: got[k] for k in by_role} == by_role
    # Variables: the pose, (phi, c) per obstacle without a PC, phi per vertex-vertex line.
    assert h.prog.num_vars() == n_vars == 3 + sum(len(v) for v in h.separators.values())


# ------------------------------------------------------------------------- CheckSatisfied


def test_hand_made_corner_pose_satisfies_every_constraint(tumble):
    h = build_geometric_validity_program(tumble, CORNER, X_CORNER, BOTH)
    v = values(h, X_CORNER)
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), v, 1e-9)
    # 5 mm to the left the face contact is lost; 5 mm up the table contact is lost.
    for dX in ([-0.005, 0, 0], [0, 0.005, 0]):
        w = values(h, X_CORNER + dX)
        assert not h.prog.CheckSatisfied(h.bindings["contact"], w, 1e-9)


def test_hand_made_pose_and_separator_satisfy_a_single_contact_program(tumble):
    # Box tilted by -0.3 rad pivoting on v1 at the origin; the block is separated by the vertical
    # line x = 0.2 with the object on its left: n = (cos pi, sin pi), c = n . (0.2, 0) = -0.2.
    th = -0.3
    v1 = tumble.object.polygon.vertices[1]
    xy = -rotate_vectors(th, v1)
    X = np.array([xy[0], xy[1], th])
    state = S(pc("table", "v1", "e2"))
    h = build_geometric_validity_program(tumble, state, X, BOTH)
    good = values(h, X, {"block": [math.pi, -0.2]})
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), good, 1e-9)
    # The line turned round (object on the right of x = 0.2) violates the object's rows.
    bad = values(h, X, {"block": [0.0, 0.2]})
    sep = [
        b for b in h.bindings["separation"] if "[block]: object" in b.evaluator().get_description()
    ]
    assert len(sep) == 4
    assert not any(h.prog.CheckSatisfied(b, bad, 1e-9) for b in sep)
    assert realizes(tumble, CollisionWorld.from_scenario(tumble), state, X)


def test_hand_made_vertex_vertex_pose_satisfies_the_program(tumble):
    X = tilted_pose(tumble)
    h = build_geometric_validity_program(tumble, TILTED, X, BOTH)
    # A line through the block's v3 with normal (-1, 1)/sqrt(2) separates the two corners.
    v = values(h, X, {"block": [3 * math.pi / 4]})
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), v, 1e-9)


def test_hand_made_edge_vertex_pose_satisfies_the_program(tumble):
    # Pivoting on v1 on the table, tilted by -0.3 rad, the right side e1 leaning on the block's
    # corner v3 = (0.205, 0.04): along e1 (direction R(theta) (0, 1)) v3 is 0.04 / cos(theta)
    # from v1, so v1 = v3 - 0.04 / cos(theta) * R(theta) (0, 1).
    th = -0.3
    d = rotate_vectors(th, np.array([0.0, 1.0]))
    p_v1 = np.array([0.205, 0.04]) - 0.04 / math.cos(th) * d
    assert abs(p_v1[1]) < 1e-15
    xy = p_v1 - rotate_vectors(th, tumble.object.polygon.vertices[1])
    X = np.array([xy[0], xy[1], th])
    state = S(pc("table", "v1", "e2"), pc("block", "e1", "v3"))
    h = build_geometric_validity_program(tumble, state, X, BOTH)
    assert h.prog.CheckSatisfied(h.prog.GetAllConstraints(), values(h, X), 1e-9)
    assert realizes(tumble, CollisionWorld.from_scenario(tumble), state, X)
    # Turning 0.01 rad more about v1 takes e1 off the corner.
    X2 = X.copy()
    X2[:2] = p_v1 - rotate_vectors(th - 0.01, tumble.object.polygon.vertices[1])
    X2[2] = th - 0.01
    assert not h.prog.CheckSatisfied(h.bindings["contact"], values(h, X2), 1e-9)


# ------------------------------------------------------------------------------- solves


def test_solve_finds_the_corner_pose_exactly(tumble):
    p0 = np.array([0.10, 0.13, 0.0])
    h = build_geometric_validity_program(tumble, CORNER, p0, BOTH)
    X, status = solve_geometric_validity(h, tumble, p0)
    assert status == "success"
    np.testing.assert_allclose(X, X_CORNER, atol=1e-7)
    assert realizes(tumble, CollisionWorld.from_scenario(tumble), CORNER, X)


def test_solve_finds_the_vertex_vertex_pose_exactly(tumble):
    X_star = tilted_pose(tumble)
    p0 = X_star + np.array([-0.01, 0.01, 0.05])
    h = build_geometric_validity_program(tumble, TILTED, p0, BOTH)
    X, status = solve_geometric_validity(h, tumble, p0)
    assert status == "success"
    np.testing.assert_allclose(X, X_star, atol=1e-7)
    assert realizes(tumble, CollisionWorld.from_scenario(tumble), TILTED, X)


@pytest.mark.parametrize(
    "state, why",
    [
        # Standing on the table top (y = 0) and on the block top (y = 0.04) at once.
        (S(pc("table", "e0", "e2"), pc("block", "e0", "e2")), "two heights"),
        # Standing on the table with the bottom-right corner at the block's bottom-left corner:
        # then the right side lies along the block's left face, so no line through that corner
        # keeps the box's v2 and the block's v3 (both on x = 0.205) a margin apart.
        (S(pc("table", "e0", "e2"), pc("block", "v1", "v0")), "vertex-vertex"),
    ],
)
def test_solve_fails_on_infeasible_states(tumble, state, why):
    p0 = np.array([0.2, 0.12, 0.0])
    h = build_geometric_validity_program(tumble, state, p0, BOTH)
    X, status = solve_geometric_validity(h, tumble, p0)
    assert X is None, why
    assert status != "success"
    res = ValidityChecker(tumble, restarts=2).check(state, np.random.default_rng(0))
    assert not res.valid and res.pose is None
    assert res.programs_solved == 2


def test_left_side_against_the_block_left_face_is_rejected_before_solving(tumble):
    # The box's left side e3 faces -x like the block's left face e3: face to face needs the box
    # turned by pi, standing on its bottom e0 needs theta = 0.
    state = S(pc("table", "e0", "e2"), pc("block", "e3", "e3"))
    with pytest.raises(ValueError, match="orientations"):
        build_geometric_validity_program(tumble, state, X_CORNER, BOTH)
    res = ValidityChecker(tumble).check(state, np.random.default_rng(0))
    assert not res.valid and res.programs_solved == 0 and "orientation" in res.reason


THIN = """
name: thin
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
  mass: 1.0
obstacles:
  - name: table
    vertices: [[-0.5, -0.05], [0.5, -0.05], [0.5, 0.0], [-0.5, 0.0]]
    friction: 0.5
  - name: foil
    vertices: [[0.2, 0.0], [0.3, 0.0], [0.3, 0.001], [0.2, 0.001]]
    friction: 0.5
robot: {fingers: 2, friction: 0.8, max_force: 10.0}
start: [0.0, 0.05, 0.0]
goal: [-0.2, 0.05, 0.0]
"""


def test_an_obstacle_thinner_than_the_margin_is_a_build_error_not_a_crash():
    sc = loads_scenario(THIN, check_physics=False)
    # Touching the foil's top: its bottom vertices lie 1 mm below that line, within the 2 mm
    # margin, so no pose keeps them off it.
    state = S(pc("foil", "e0", "e2"))
    with pytest.raises(ValueError, match="margin"):
        build_geometric_validity_program(sc, state, np.array([0.25, 0.051, 0.0]))
    assert ValidityChecker(sc).solve_from(state, np.array([0.25, 0.051, 0.0])) is None
