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


def test_the_tumble_executes_with_a_box_a_fifth_lighter_than_the_model():
    """The default tumble plan slides the box on one corner with the fingers carrying its whole
    weight (the minimum-norm forces leave the table's normal force zero). Followed as planned,
    a box 20 % lighter than the model was lifted off the table and slid away (the run stopped
    off the plan at step 6); the wrench QP's support target keeps 30 % of the model's weight on
    the table and the box reaches the goal through every planned contact state."""
    sc = load_scenario("models/tumble.yaml")
    world = dataclasses.replace(
        sc, object=dataclasses.replace(sc.object, mass=0.8 * sc.object.mass)
    )
    plan = hierplan.plan(sc)
    steps = plan.to_plan_file().to_dict()["steps"]
    support = [
        k for k, s in enumerate(steps)
        if s["kind"] == "transfer" and s["environment"]
        and all(e["mode"] == "sliding" and max(abs(x) for x in e["force"]) < 1e-6
                for e in s["environment"])
    ]  # fmt: skip
    assert support, "the plan no longer has a transfer whose sliding contacts carry nothing"
    result = hierplan.simulate(sc, plan, world=world)
    assert result.success, result.reason
    assert result.states_followed
