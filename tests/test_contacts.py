"""Principal contacts and contact states: containment (paper IV-A, Fig. 7, after Xiao and Ji),
less-constrained neighbours, and detection of the contacts that hold at a pose."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hierplan.contact_detection import detect_contact_state, environment_contact_points
from hierplan.contacts import (
    FREE,
    PrincipalContact,
    contained_pcs,
    detect_pcs,
    is_normalized,
    less_constrained_neighbours,
    pc_contains,
    state_contains,
    state_from_list,
    state_to_list,
    state_to_str,
)
from hierplan.geometry import ConvexPolygon, Feature, rotate_pose_about

BOX = ConvexPolygon(np.array([[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]))
TRIANGLE = ConvexPolygon(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
OBSTACLES = {"O": BOX, "P": TRIANGLE}


def pc(obstacle: str, a: str, b: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(a), Feature.parse(b))


def S(*pcs: PrincipalContact) -> frozenset[PrincipalContact]:
    return frozenset(pcs)


def contains(z1, z2) -> bool:
    return pc_contains(z1, z2, BOX, OBSTACLES)


def s_contains(s1, s2) -> bool:
    return state_contains(s1, s2, BOX, OBSTACLES)


# ----------------------------------------------------------------------- containment


def test_fig7_vertex_of_the_edge_is_a_less_constrained_neighbour():
    # Fig. 7: (O_k, e_i, e_j) on the left, (O_k, v_i, e_j) on the right with v_i in e_i.
    left, right = S(pc("O", "e0", "e2")), S(pc("O", "v0", "e2"))
    assert contains(pc("O", "e0", "e2"), pc("O", "v0", "e2"))
    assert s_contains(left, right)
    assert right in set(less_constrained_neighbours(left, BOX, OBSTACLES))
    # Not the other way round, and not for a vertex that does not bound e0.
    assert not s_contains(right, left)
    assert not contains(pc("O", "v0", "e2"), pc("O", "e0", "e2"))
    assert not contains(pc("O", "e0", "e2"), pc("O", "v2", "e2"))


@pytest.mark.parametrize(
    ("z1", "z2", "expected", "why"),
    [
        (("O", "e0", "e2"), ("O", "v1", "v3"), True, "(a) both sides are sub-features"),
        (("O", "v1", "e2"), ("O", "v1", "v2"), True, "(b) same object feature, fixed vertex in e2"),
        (("O", "e0", "v3"), ("O", "v0", "v3"), True, "(c) object vertex in e0, same fixed feature"),
        (("O", "e3", "e1"), ("O", "v0", "e1"), True, "(c) e3 runs v3 -> v0 (wraps around)"),
        (("O", "e0", "e2"), ("O", "e0", "e2"), False, "a PC does not contain itself"),
        (("O", "e0", "e2"), ("P", "v0", "e2"), False, "another obstacle"),
        (("O", "e0", "v3"), ("O", "v0", "v0"), False, "(c) needs the same fixed feature"),
        (("O", "e0", "e2"), ("O", "v0", "v1"), False, "v1 is not a vertex of the fixed e2"),
        (("O", "v0", "v2"), ("O", "v0", "v2"), False, "vertex-vertex contains nothing"),
        (("O", "e0", "e2"), ("O", "e0", "v0"), False, "(b) with a fixed vertex not in e2"),
    ],
)
def test_pc_containment_rules(z1, z2, expected, why):
    assert contains(pc(*z1), pc(*z2)) == expected, why


@pytest.mark.parametrize(
    ("z", "count"),
    [
        # edge-edge: 2 x 2 vertex-vertex + 2 (e_i, v) + 2 (v, e_j) = 8
        (("O", "e0", "e2"), 8),
        (("O", "v1", "e2"), 2),  # vertex-edge: (v1, the 2 vertices of e2)
        (("O", "e1", "v0"), 2),  # edge-vertex: (the 2 vertices of e1, v0)
        (("O", "v1", "v2"), 0),
    ],
)
def test_contained_pcs_are_exactly_the_contained_ones(z, count):
    z = pc(*z)
    got = contained_pcs(z, BOX, OBSTACLES)
    assert len(got) == len(set(got)) == count
    # Brute force over every PC on the same obstacle: contained_pcs lists exactly those.
    feats = [str(f) for f in BOX.features()]
    every = [pc(z.obstacle, a, b) for a, b in itertools.product(feats, feats)]
    assert set(got) == {w for w in every if contains(z, w)}


def test_state_containment_conditions():
    ee, ve = pc("O", "e0", "e2"), pc("P", "v1", "e0")
    # (b): each PC of S2 is in S1 or contained by a PC of S1.
    assert s_contains(S(ee, ve), S(pc("O", "v0", "e2")))
    assert s_contains(S(ee, ve), S(ve))
    assert s_contains(S(ee, ve), S(pc("O", "v1", "v3"), pc("P", "v1", "v0")))
    assert s_contains(S(ee, ve), FREE) and s_contains(FREE, FREE)
    # (a): S1 must have at least as many PCs.
    assert not s_contains(S(ee), S(pc("O", "v0", "e2"), pc("O", "v1", "e2")))
    # (c): two PCs of S2 may not be contained by the same PC of S1, even with |S1| = |S2|.
    assert not s_contains(S(ee, ve), S(pc("O", "v0", "e2"), pc("O", "v1", "e2")))
    # (b) uniqueness: z2 = (O, v0, v3) is contained by both (O, e0, e2) and (O, e0, e3).
    assert contains(pc("O", "e0", "e2"), pc("O", "v0", "v3"))
    assert contains(pc("O", "e0", "e3"), pc("O", "v0", "v3"))
    assert not s_contains(S(pc("O", "e0", "e2"), pc("O", "e0", "e3")), S(pc("O", "v0", "v3")))
    # A PC not in S1 and not contained by any is not allowed.
    assert not s_contains(S(ee), S(pc("O", "e1", "e2")))


@pytest.mark.parametrize(
    ("state", "count"),
    [
        # Each PC is kept, dropped or replaced by one of its c contained PCs; all combinations
        # but the state itself: prod(2 + c_k) - 1 (different obstacles never share a holder).
        ((("O", "e0", "e2"),), 2 + 8 - 1),
        ((("O", "v1", "e2"),), 2 + 2 - 1),
        ((("O", "v1", "v2"),), 1),  # only the free state
        ((("O", "e0", "e2"), ("P", "v1", "e0")), (2 + 8) * (2 + 2) - 1),
        ((("O", "e0", "e2"), ("P", "e1", "v2")), (2 + 8) * (2 + 2) - 1),
        ((), 0),
    ],
)
def test_less_constrained_neighbour_counts(state, count):
    s1 = S(*(pc(*z) for z in state))
    neighbours = list(less_constrained_neighbours(s1, BOX, OBSTACLES))
    assert len(neighbours) == len(set(neighbours)) == count
    assert s1 not in neighbours
    assert all(s_contains(s1, s2) for s2 in neighbours)
    if s1:
        assert FREE in neighbours


def test_normalized_states():
    assert is_normalized(S(pc("O", "e0", "e2"), pc("P", "v1", "e0")), BOX, OBSTACLES)
    assert is_normalized(FREE, BOX, OBSTACLES)
    # Two PCs on one obstacle: two convex polygons touch in one feature pair at most.
    assert not is_normalized(S(pc("O", "e0", "e2"), pc("O", "v2", "v0")), BOX, OBSTACLES)


def test_state_text_and_list_round_trip():
    s = S(pc("table", "e0", "e2"), pc("block", "v1", "e3"))
    assert state_to_str(s) == "{(block, v1, e3), (table, e0, e2)}"
    assert state_to_str(FREE) == "free"
    assert state_from_list(state_to_list(s)) == s
    assert state_to_list(s)[0] == {"obstacle": "block", "object": "v1", "fixed": "e3"}


# ------------------------------------------------------------------------------ detection


def test_detection_on_the_tumble_poses(tumble):
    table_top = pc("table", "e0", "e2")
    assert detect_contact_state(tumble, tumble.X_WO_start) == S(table_top)
    assert detect_contact_state(tumble, tumble.X_WO_goal) == S(pc("table", "e1", "e2"))
    # Lifted beyond the tolerance (1 mm): free; within it: still on the table.
    assert detect_contact_state(tumble, tumble.X_WO_start + [0, 0.002, 0]) == FREE
    assert detect_contact_state(tumble, tumble.X_WO_start + [0, 0.0005, 0]) == S(table_top)
    assert detect_contact_state(tumble, tumble.X_WO_start + [0, 0.002, 0], tol=0.003) == S(
        table_top
    )


def test_detection_of_a_tilted_box_and_a_side_contact(tumble):
    # Tipped about the bottom-right corner: only v1 stays on the table top.
    X = rotate_pose_about(tumble.X_WO_start, np.array([0.08, 0.0]), -0.3)
    assert detect_contact_state(tumble, X) == S(pc("table", "v1", "e2"))
    # Tipped the other way about the bottom-left corner: v0.
    X = rotate_pose_about(tumble.X_WO_start, np.array([-0.08, 0.0]), 0.3)
    assert detect_contact_state(tumble, X) == S(pc("table", "v0", "e2"))
    # Raised 2 cm and pressed against the block's left face (e3 of the block): edge-edge.
    assert detect_contact_state(tumble, np.array([0.125, 0.12, 0.0])) == S(pc("block", "e1", "e3"))
    # Standing on the table against the block: two face-to-face contacts. The block's corner
    # v0 coincides with the object's v1 and the table, but edge-edge PCs contain those touches.
    assert detect_contact_state(tumble, np.array([0.125, 0.10, 0.0])) == S(
        pc("table", "e0", "e2"), pc("block", "e1", "e3")
    )


def test_detection_of_an_obstacle_corner_on_an_object_edge(tumble):
    # Box lying at 45 degrees with its edge e1 on the block's top-left corner v3, far from
    # the table.
    theta = math.pi / 4
    n_e1 = np.array([math.cos(theta), math.sin(theta)])  # outward normal of e1 when rotated
    corner = np.array([0.205, 0.04])
    p_WO = corner - 0.08 * n_e1 + np.array([-math.sin(theta), math.cos(theta)]) * 0.03
    X = np.array([*p_WO, theta])
    state = detect_pcs(tumble.object.polygon, "block", tumble.obstacle("block").polygon, X, 1e-3)
    assert state == S(pc("block", "e1", "v3"))


def test_detection_vertex_on_vertex():
    square = ConvexPolygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    diamond = ConvexPolygon(np.array([[0.0, -0.5], [0.5, 0.0], [0.0, 0.5], [-0.5, 0.0]]))
    # The diamond's right corner v1 on the square's corner v0, from the left: one point shared.
    X = np.array([-0.5, 0.0, 0.0])
    assert np.allclose(diamond.at(X)[1], square.vertices[0])
    assert detect_pcs(diamond, "sq", square, X, 1e-6) == S(pc("sq", "v1", "v0"))
    # Slid up by half its size along the square's left edge: v1 on e3 instead.
    assert detect_pcs(diamond, "sq", square, X + [0, 0.5, 0], 1e-6) == S(pc("sq", "v1", "e3"))
    # Beyond the tolerance: nothing.
    assert detect_pcs(diamond, "sq", square, X + [-1e-5, 0.5, 0], 1e-6) == FREE


def test_environment_contact_points_of_resting_poses(tumble):
    state = detect_contact_state(tumble, tumble.X_WO_start)
    points = environment_contact_points(tumble, tumble.X_WO_start, state)
    # Edge-edge: two point contacts at the ends of the overlap, pushing straight up.
    assert sorted(p.p_W[0] for p in points) == pytest.approx([-0.08, 0.08])
    for p in points:
        assert p.obstacle == "table" and p.p_W[1] == pytest.approx(0.0)
        assert p.n_W == pytest.approx([0.0, 1.0])
    X = rotate_pose_about(tumble.X_WO_start, np.array([0.08, 0.0]), -0.3)
    (p,) = environment_contact_points(tumble, X, detect_contact_state(tumble, X))
    assert p.p_W == pytest.approx([0.08, 0.0]) and p.n_W == pytest.approx([0.0, 1.0])
