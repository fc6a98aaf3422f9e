"""The object-contact stage in clutter: what its pruning relies on, against the unpruned
computation, and the contact paths of the benchmark's tables with low blocks
(``benchmarks/bench_clutter.py``)."""

from __future__ import annotations

import itertools
import runpy

import numpy as np
import pytest
from conftest import REPO

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import detect_pcs, less_constrained_neighbours, state_contains
from hierplan.planners.object_contact import Piece, StateValidity, plan_object_contacts
from hierplan.planners.object_contact.candidates import (
    separation_distances,
    separations,
    single_candidate_poses,
)
from hierplan.planners.object_contact.intervals import free_intervals
from hierplan.planners.object_contact.pieces import contained_piece_pairs, piece_contains
from hierplan.planners.object_contact.seeds import (
    PairPrefilter,
    all_principal_contacts,
    feature_distance_range,
    maximal_states,
    near_obstacle_pairs,
    pair_prefilter,
    polygon_diameter,
)
from hierplan.problem import loads_scenario
from hierplan.programs.geometric_validity import ValidityChecker

BENCH = runpy.run_path(str(REPO / "benchmarks" / "bench_clutter.py"), run_name="bench")


def _points(pts) -> str:
    return "[" + ", ".join(f"[{x:.5f}, {y:.5f}]" for x, y in pts) + "]"


def small_scene(seed: int, post: bool = False):
    """A random triangle beside a random (leaning) block on a table; ``post``: one more block."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.04, 0.08)
    angles = np.array([0.0, 2.1, 4.2]) + rng.uniform(-0.3, 0.3, 3)
    obj = [(r * np.cos(a), r * np.sin(a)) for a in angles]
    w, h, x0, lean = (
        rng.uniform(*b) for b in ((0.03, 0.06), (0.01, 0.04), (0.05, 0.12), (-0.01, 0.01))
    )
    block = [(x0, 0.0), (x0 + w, 0.0), (x0 + w + lean, h), (x0 + lean, h)]
    more = ""
    if post:
        a = x0 + w + rng.uniform(0.02, 0.4)
        pts = _points([(a, 0), (a + 0.03, 0), (a + 0.03, 0.05), (a, 0.05)])
        more = f"  - {{name: post, vertices: {pts}, friction: 0.5}}\n"
    return loads_scenario(
        f"name: s{seed}\n"
        f"object: {{vertices: {_points(obj)}, mass: 1.0}}\n"
        "obstacles:\n"
        "  - {name: table, vertices: [[-0.3, -0.05], [0.9, -0.05], [0.9, 0.0], [-0.3, 0.0]], "
        "friction: 0.5}\n"
        f"  - {{name: block, vertices: {_points(block)}, friction: 0.5}}\n"
        + more
        + "robot: {fingers: 2, friction: 0.8, max_force: 10.0}\n"
        "start: [-0.2, 0.1, 0.0]\ngoal: [-0.1, 0.1, 0.0]\n",
        check_physics=False,
    )


# ------------------------------------------------------------------------- the pair prefilter


@pytest.mark.parametrize("seed", [0, 1])
def test_the_pair_prefilter_never_discards_a_pair_with_a_witness(seed):
    # Unpruned: every pair of PCs on the two obstacles gets the full validity test.
    sc = small_scene(seed)
    d = polygon_diameter(sc.object.polygon)
    memo = PairPrefilter(sc, d)
    v = StateValidity(sc, ValidityChecker(sc), np.random.default_rng(seed))
    pcs = all_principal_contacts(sc)
    witnessed = discarded = 0
    for z1, z2 in itertools.product(pcs, pcs):
        if (z1.obstacle, z2.obstacle) != ("table", "block"):
            continue
        kept = memo(z1, z2)
        assert kept == pair_prefilter(sc, z1, z2, d)
        valid = v.is_valid(frozenset((z1, z2)))
        assert kept or not valid, f"{z1} + {z2} has a witness but was discarded"
        witnessed += valid
        discarded += not kept
    assert witnessed >= 10 and discarded >= 1000  # neither side of the property is empty


def polygon_distance(P, Q) -> float:
    """Distance between two convex polygons' boundaries: the least over their edge pairs."""
    return min(
        feature_distance_range(
            P.vertices[list(P.edge_endpoints(i))], Q.vertices[list(Q.edge_endpoints(j))]
        )[0]
        for i in range(P.n)
        for j in range(Q.n)
    )


def test_the_memoised_prefilter_and_the_index_of_near_obstacles_match_the_plain_ones():
    seen = set()
    for seed in range(6):
        sc = small_scene(seed, post=True)
        d = polygon_diameter(sc.object.polygon)
        plain = [
            (a.name, b.name)
            for a, b in itertools.combinations(sc.obstacles, 2)
            if polygon_distance(a.polygon, b.polygon) <= d
        ]
        assert near_obstacle_pairs(sc, d) == plain
        memo = PairPrefilter(sc, d)
        pcs = all_principal_contacts(sc)
        rng = np.random.default_rng(seed)
        for i, j in rng.integers(0, len(pcs), (1500, 2)):
            assert memo(pcs[i], pcs[j]) == pair_prefilter(sc, pcs[i], pcs[j], d)
        seen.add(("block", "post") in near_obstacle_pairs(sc, d))
    assert seen == {True, False}  # posts nearer and farther than the diameter both occur


# ------------------------------------------------------------- the other shortcuts of clutter


@pytest.fixture(scope="module")
def four_blocks():
    return BENCH["clutter_scenario"](4)


def reference_separations(sc, X, clear):
    """:func:`separations` as it was: every obstacle visited, its circle gap as the stand-in."""
    poly = sc.object.polygon
    out = np.empty((len(X), len(sc.obstacles)))
    for j, o in enumerate(sc.obstacles):
        c = o.polygon.centroid
        r = float(np.max(np.hypot(*(o.polygon.vertices - c).T)))
        gap = np.hypot(X[:, 0] - c[0], X[:, 1] - c[1]) - poly.radius - r
        out[:, j] = gap
        near = gap <= clear
        if near.any():
            out[near, j] = separation_distances(poly, X[near], o.polygon)
    return out


def test_separations_stand_ins_decide_nothing(four_blocks):
    sc = four_blocks
    rng = np.random.default_rng(3)
    free = free_intervals(sc)
    tol = sc.planner.contact_tolerance
    pcs = all_principal_contacts(sc)
    stand_ins = 0
    for k in rng.choice(len(pcs), 40, replace=False):
        X = single_candidate_poses(sc, free, pcs[k], rng, 200)
        if len(X) == 0:
            continue
        for clear in (0.0, 2 * tol):
            ours, ref = separations(sc, X, clear), reference_separations(sc, X, clear)
            exact = ref <= clear
            np.testing.assert_array_equal(ours[exact], ref[exact])
            assert np.all(ours[~exact] > clear)
            stand_ins += int(np.sum(ours != ref))
    assert stand_ins > 1000  # the batches near one block skip the far ones


def test_contact_detection_skips_only_obstacles_it_would_reject(four_blocks):
    sc = four_blocks
    rng = np.random.default_rng(4)
    free = free_intervals(sc)
    poly, tol = sc.object.polygon, sc.planner.contact_tolerance
    pcs = all_principal_contacts(sc)
    touching = 0
    for k in rng.choice(len(pcs), 60, replace=False):
        for X in single_candidate_poses(sc, free, pcs[k], rng, 5):
            every = frozenset().union(
                *(detect_pcs(poly, o.name, o.polygon, X, tol) for o in sc.obstacles)
            )
            assert detect_contact_state(sc, X) == every
            touching += bool(every)
    assert touching > 100


def test_maximal_states_index_matches_the_pairwise_comparison(four_blocks):
    sc = four_blocks
    poly, polys = sc.object.polygon, sc.obstacle_polygons
    rng = np.random.default_rng(5)
    pcs = all_principal_contacts(sc)
    states = []
    for _ in range(60):
        names = rng.choice([o.name for o in sc.obstacles], int(rng.integers(1, 4)), replace=False)
        state = frozenset(rng.choice([p for p in pcs if p.obstacle == n]) for n in names)
        states += [state, *itertools.islice(less_constrained_neighbours(state, poly, polys), 4)]
    states = list(dict.fromkeys(states))
    plain = [
        s for s in states if not any(t != s and state_contains(t, s, poly, polys) for t in states)
    ]
    assert maximal_states(states, sc) == plain
    assert 0 < len(plain) < len(states)


# --------------------------------------------------------------------- the benchmark's tables


@pytest.fixture(scope="module")
def tables():
    """``blocks -> (scenario, result)`` of the benchmark's tables, planned on first use."""
    cache = {}

    def get(blocks):
        if blocks not in cache:
            sc = BENCH["clutter_scenario"](blocks)
            cache[blocks] = sc, plan_object_contacts(sc, seed=0)
        return cache[blocks]

    return get


@pytest.mark.parametrize("blocks", [1, 4])
def test_a_table_with_low_blocks_has_a_contact_path_to_the_goal_piece(tables, blocks):
    sc, r = tables(blocks)
    assert not sc.seeds and sc.planner.prehensile and len(sc.obstacles) == blocks + 1
    assert r and r.seed_source == "automatic"
    assert r.path_pieces[0] == r.start_piece and r.path_pieces[-1] == r.goal_piece
    assert r.goal_piece.state == detect_contact_state(sc, sc.X_WO_goal)
    free = free_intervals(sc)
    for p, q in itertools.pairwise(r.path_pieces):
        assert piece_contains(p, q, sc, free) or piece_contains(q, p, sc, free)
    assert r.states_valid > 60 * blocks  # the blocks were explored, not only the carry


def test_piece_edges_looked_up_by_interval_are_those_of_every_pair(tables):
    sc, r = tables(4)
    free = free_intervals(sc)
    pieces = {}
    for p in sorted(r.piece_graph.nodes, key=Piece.sort_key):
        pieces.setdefault(p.state, []).append(p)
    split = 0
    for s, n in r.graph.edges:
        for a, b in ((s, n), (n, s)):
            ps, qs = pieces[a], pieces[b]
            every = [(p, q) for p in ps for q in qs if piece_contains(p, q, sc, free)]
            assert contained_piece_pairs(ps, qs, sc, free) == every
            split += len(ps) * len(qs) > 4
    assert split > 50  # states with many pieces on both ends occur
