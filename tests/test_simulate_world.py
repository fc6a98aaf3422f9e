"""Simulating in a world that differs from the controller's model (frictions, mass, start)."""

import dataclasses

import numpy as np
import pytest

import hierplan
from hierplan.execution.plan_reader import plan_from_file
from hierplan.execution.simulate import build_simulation, check_same_geometry
from hierplan.problem import load_scenario


def _perturbed(sc):
    obj = dataclasses.replace(sc.object, mass=sc.object.mass * 1.2)
    obs = [dataclasses.replace(o, friction=o.friction * 0.7) for o in sc.obstacles]
    return dataclasses.replace(sc, object=obj, obstacles=obs)


def test_same_geometry_accepts_other_frictions_and_mass():
    sc = load_scenario("models/tumble.yaml")
    check_same_geometry(sc, _perturbed(sc))


def test_other_geometry_is_refused():
    sc = load_scenario("models/tumble.yaml")
    shelf = load_scenario("models/shelf.yaml")
    with pytest.raises(ValueError, match="geometry"):
        check_same_geometry(sc, shelf)


def test_world_and_start_pose_set_the_plant():
    sc = load_scenario("models/tumble.yaml")
    plan = plan_from_file(hierplan.plan(sc).to_plan_file(), "<plan>")
    X0 = np.asarray(plan.steps[0].X_WO) + np.array([0.002, 0.001, 0.01])
    world = _perturbed(sc)
    setup = build_simulation(sc, plan, world=world, X_WO_start=X0)
    h = setup.handles
    pc = h.plant.GetMyContextFromRoot(setup.simulator.get_context())
    np.testing.assert_allclose(h.object_pose(pc), X0, atol=1e-12)
    # The plant carries the world's mass, the controller the model's.
    assert h.object_body.default_mass() == pytest.approx(world.object.mass)
    assert setup.controller.scenario.object.mass == pytest.approx(sc.object.mass)
