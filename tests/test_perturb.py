"""Perturbed worlds (hierplan.execution.perturb): the draws stay in their ranges, the same seed
gives the same world, the geometry never changes and the start never overlaps an obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.collision import CollisionWorld
from hierplan.execution.perturb import PerturbationRanges, perturb, push_out
from hierplan.execution.simulate import check_same_geometry

SEEDS = range(40)


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_draws_stay_in_their_ranges_and_keep_the_geometry(name, request):
    sc = request.getfixturevalue(name)
    for seed in SEEDS:
        p = perturb(sc, seed)
        check_same_geometry(sc, p.world)
        scales = dict(p.friction_scales)
        assert list(scales) == [o.name for o in sc.obstacles]
        for o, w in zip(sc.obstacles, p.world.obstacles, strict=True):
            assert 0.7 <= scales[o.name] <= 1.3
            assert w.friction == pytest.approx(o.friction * scales[o.name], rel=1e-12)
        assert 0.7 <= p.robot_friction_scale <= 1.3
        assert p.world.robot.friction == pytest.approx(sc.robot.friction * p.robot_friction_scale)
        assert 0.8 <= p.mass_scale <= 1.2
        assert p.world.object.mass == pytest.approx(sc.object.mass * p.mass_scale)
        assert p.world.object.inertia == pytest.approx(sc.object.inertia * p.mass_scale)
        dx, dy, dth = p.offset
        assert abs(dx) <= 0.002 and abs(dy) <= 0.002 and abs(dth) <= math.radians(1.0)
        assert p.X_WO_start[2] == pytest.approx(sc.start[2] + dth, abs=1e-15)
        # the model is untouched
        assert sc.object.mass != p.world.object.mass


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_the_start_never_overlaps_and_moves_only_when_it_must(name, request):
    sc = request.getfixturevalue(name)
    world = CollisionWorld.from_scenario(sc)
    pushed = 0
    for seed in SEEDS:
        p = perturb(sc, seed)
        assert world.penetration_depth(p.X_WO_start) == 0.0
        drawn = sc.X_WO_start + np.array(p.offset)
        if world.penetration_depth(drawn) == 0.0:
            assert p.pushed_out == 0.0
            np.testing.assert_array_equal(p.X_WO_start, drawn)
        else:
            pushed += 1
            assert 0.0 < p.pushed_out < 0.02
    # both boxes stand on a support: a start turned by up to a degree sinks a corner often
    assert pushed > len(SEEDS) // 4


def test_a_start_pushed_into_the_shelf_wall_comes_back_out_along_x(shelf):
    # The shelf's box touches the back wall on its left: 2 mm further left is 2 mm inside it.
    X = shelf.X_WO_start + np.array([-0.002, 0.0, 0.0])
    Y, moved = push_out(shelf, X, clearance=1e-4)
    assert moved == pytest.approx(0.0021, abs=1e-9)
    np.testing.assert_allclose(Y, shelf.X_WO_start + np.array([1e-4, 0.0, 0.0]), atol=1e-9)


def test_a_start_sunk_into_the_table_comes_up(tumble):
    X = tumble.X_WO_start + np.array([0.0, -0.0015, 0.0])
    Y, moved = push_out(tumble, X, clearance=1e-4)
    np.testing.assert_allclose(Y, tumble.X_WO_start + np.array([0.0, 1e-4, 0.0]), atol=1e-9)
    assert moved == pytest.approx(0.0016, abs=1e-9)


def test_the_same_seed_gives_the_same_world_and_another_seed_another(tumble):
    a, b, c = perturb(tumble, 7), perturb(tumble, 7), perturb(tumble, 8)
    assert a.to_dict() == b.to_dict()
    assert a.world == b.world
    assert a.to_dict()["friction_scales"] != c.to_dict()["friction_scales"]


def test_zero_ranges_give_the_nominal_world(tumble):
    p = perturb(tumble, 3, PerturbationRanges(0.0, 0.0, 0.0, 0.0))
    assert p.world == tumble
    np.testing.assert_array_equal(p.X_WO_start, tumble.X_WO_start)
    assert p.pushed_out == 0.0


@pytest.mark.parametrize(
    "kwargs", [{"friction": 1.0}, {"mass": -0.1}, {"position": -1e-3}, {"angle": math.inf}]
)
def test_bad_ranges_are_refused(kwargs):
    with pytest.raises(ValueError):
        PerturbationRanges(**kwargs)


def test_a_negative_seed_is_refused(tumble):
    with pytest.raises(ValueError, match="seed"):
        perturb(tumble, -1)
