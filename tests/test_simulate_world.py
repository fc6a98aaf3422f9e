"""Simulating in a world that differs from the controller's model (frictions, mass, start)."""

import dataclasses
import json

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


def test_a_push_on_a_table_twice_as_rough_as_the_model_reaches_the_goal_by_the_slide_integral():
    """The hand-made push (a 0.5 kg cube, planned 3 N against the model's 2.45 N of friction) on
    a table with twice the model's friction (4.9 N): without the integral of the progress error
    the slide stalls and the run is stopped off the plan; with it the push grows until the cube
    slides, and it reaches the goal without a timeout."""
    from hierplan.execution.controller.params import ControllerParams
    from hierplan.execution.handmade import push_plan, push_scenario
    from hierplan.execution.plan_reader import loads_plan
    from hierplan.execution.simulate import simulate

    sc = push_scenario()
    plan = loads_plan(json.dumps(push_plan(sc)), "push.json")
    rough = [dataclasses.replace(o, friction=2.0 * o.friction) for o in sc.obstacles]
    world = dataclasses.replace(sc, obstacles=tuple(rough))
    stalled = simulate(sc, plan, controller_params=ControllerParams(slide_integral_limit=0.0),
                       world=world)  # fmt: skip
    assert not stalled.success and "off the plan" in stalled.reason
    pushed = simulate(sc, plan, world=world)
    assert pushed.success and pushed.timeouts == [] and pushed.states_followed


def test_a_slide_that_starts_short_of_its_motion_still_lags_and_is_pushed_to_its_end():
    """A 1 cm push whose cube starts 3 cm short of the motion's start (as when the step before
    stopped short): the progress error is measured from the unclipped progress, so the cube
    lags by the lead the whole way and is pushed to the step's end, without a timeout. (Measured
    from the progress clipped at the motion's start, the error was zero once the planned
    duration was over with the cube still more than the lead short of that start, and the
    slide stalled there, 20 mm short, until its timeout.)"""
    from hierplan.execution.handmade import push_plan, push_scenario
    from hierplan.execution.plan_reader import loads_plan
    from hierplan.execution.simulate import simulate

    sc = push_scenario()
    doc = push_plan(sc, distance=0.01)
    plan = loads_plan(json.dumps(doc), "push.json")
    X_end = np.array(doc["steps"][-1]["pose"])
    result = simulate(sc, plan, X_WO_start=np.array(sc.start) - [0.03, 0.0, 0.0])
    assert result.timeouts == [] and result.states_followed
    assert np.hypot(*(result.X_final[:2] - X_end[:2])) < 0.005


def test_the_tumble_executes_on_a_table_slipperier_than_the_model():
    """World 29 of the robustness runs (table friction x0.73, mass x0.91, finger friction
    x1.01, start moved): with the wrench QP holding sticking contacts to 0.8 of the model's
    friction, the box pivoting back on its corner (step 20) leaned on more friction than the
    table had, slid 0.16 m away and the run was stopped off the plan at step 21; held to half
    of it (the default), every pivot holds and the box reaches the goal through every planned
    contact state."""
    from hierplan.execution.perturb import perturb

    sc = load_scenario("models/tumble.yaml")
    world = perturb(sc, 29)
    assert world.world.friction["table"] < 0.75 * sc.friction["table"]
    plan = hierplan.plan(sc)
    result = hierplan.simulate(sc, plan, world=world.world, X_WO_start=world.X_WO_start)
    assert result.success, result.reason
    assert result.states_followed


def test_the_shelf_carry_holds_a_heavier_box_on_fingers_with_less_friction():
    """World 11 of the robustness runs (mass x1.17, finger friction x0.79): the fixed 4 N
    squeeze of the grasp let the box slip out while it was carried off the shelf (it fell below
    every obstacle at step 7: the plan's grasp has the finger under the box at 0.8 of its
    friction cone, the model's 0.8); with a squeeze that brings each planned finger force
    within half its cone (4.9 N here) the box reaches the goal."""
    from hierplan.execution.perturb import perturb

    sc = load_scenario("models/shelf.yaml")
    world = perturb(sc, 11)
    assert world.world.object.mass > 1.15 * sc.object.mass
    assert world.world.robot.friction < 0.8 * sc.robot.friction
    plan = hierplan.plan(sc)
    result = hierplan.simulate(sc, plan, world=world.world, X_WO_start=world.X_WO_start)
    assert result.success, result.reason
    assert result.states_followed
