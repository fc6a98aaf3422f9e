"""An honest plant: finger forces limited as vectors, and runs that end when the object is lost."""

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from hierplan.execution.handmade import push_plan, push_scenario
from hierplan.execution.monitor import LostObjectWatch, plan_deviation, scene_box
from hierplan.execution.plan_reader import loads_plan
from hierplan.execution.plant import PlantParams, add_planar_system
from hierplan.execution.servo import FingerServo
from hierplan.execution.simulate import SimulationParams, simulate
from hierplan.viz.trajectory import trajectory_figure


def _drive(drive: str, target, T=0.05):
    """Net drive force of one finger commanded towards ``target`` from a park in free space."""
    sc = push_scenario(max_force=10.0)
    b = DiagramBuilder()
    h = add_planar_system(b, sc, PlantParams(finger_drive=drive))
    ((ix, iz),) = h.finger_state_indices()
    xd = np.zeros(4)
    xd[ix], xd[iz] = target
    b.Connect(b.AddSystem(ConstantVectorSource(xd)).get_output_port(), h.desired_state_input_port())
    log = b.AddSystem(VectorLogSink(2, h.params.time_step))
    b.Connect(h.plant.get_net_actuation_output_port(h.finger_instance), log.get_input_port())
    sim = Simulator(b.Build())
    pc = h.plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    h.set_finger_positions(pc, [[-0.3, 0.3]])
    sim.AdvanceTo(T)
    u = log.FindLog(sim.get_context()).data().T
    return sc, u[:, [ix, iz]]


def test_servo_limits_a_diagonal_drive_to_max_force():
    # A target 1 m away along the diagonal: the PD law asks for 800 N per axis.
    sc, u = _drive("servo", [0.4, 1.3])
    mag = np.hypot(u[:, 0], u[:, 1])
    assert mag.max() <= (1 - PlantParams().drive_reserve) * sc.robot.max_force * (1 + 1e-6)
    # Saturated (the PD law asks for 800 N per axis). The plant evaluates the law implicitly,
    # at the end of its step, where the accelerating finger's damping takes some of it.
    assert mag.max() >= 0.5 * sc.robot.max_force
    # ... and it points at the target.
    k = int(np.argmax(mag))
    assert u[k, 0] / mag[k] == pytest.approx(math.sqrt(0.5), abs=0.05)


def test_per_joint_limits_alone_allow_sqrt2_max_force():
    sc, u = _drive("pd", [0.4, 1.3])
    assert np.hypot(u[:, 0], u[:, 1]).max() == pytest.approx(math.sqrt(2) * sc.robot.max_force)


def test_servo_keeps_small_commands_unchanged():
    s = FingerServo([0, 1], [2, 3], [(0, 1)], kp=800.0, kd=25.0, u_max=10.0, num_states=4)
    x = np.array([0.0, 0.0, 0.01, -0.02])
    xd = np.array([0.004, -0.003, 0.0, 0.0])
    np.testing.assert_array_equal(s.reshape(x, xd), xd)
    big = s.reshape(x, np.array([0.4, -0.3, 0.0, 0.0]))
    assert np.hypot(*s.efforts(x, big)) == pytest.approx(10.0)


def test_push_plan_reports_drive_forces_within_the_limit():
    sc = push_scenario()
    plan = loads_plan(json.dumps(push_plan(sc)), "push.json")
    r = simulate(sc, plan, params=SimulationParams())
    assert r.success, r.summary()
    assert max(r.peak_drive_forces) <= sc.robot.max_force * (1 + 1e-6)
    assert r.within_force_limit and r.lost == ""
    assert len(r.time_at_limit) == 1 and r.time_at_limit[0] >= 0.0


def test_an_object_that_falls_off_the_table_ends_the_run_early():
    sc = push_scenario()
    plan = loads_plan(json.dumps(push_plan(sc)), "push.json")
    # Dropped beside the table's right end: it falls past every obstacle.
    r = simulate(sc, plan, X_WO_start=np.array([0.95, 0.2, 0.0]))
    assert not r.success
    assert "fell below every obstacle" in r.lost and r.lost in r.reason
    assert r.sim_time < 1.5  # ended within a few simulated seconds, not at the time limit
    # The figure shows the scene, not the fall.
    fig = trajectory_figure(sc, plan, r)
    xlo, xhi = fig.axes[0].get_xlim()
    ylo, yhi = fig.axes[0].get_ylim()
    box = scene_box(sc, 0.2)  # the scene grown by 0.2 m (padding and aspect of the axes)
    assert box[0] - 0.1 <= xlo and xhi <= box[2] + 0.1, (xlo, xhi, box)
    assert box[1] - 0.5 <= ylo and yhi <= box[3] + 0.5, (ylo, yhi, box)  # a 1.2 m wide scene
    assert "left the scene" in fig._suptitle.get_text()


def test_an_object_off_the_plan_ends_the_run_after_lost_time():
    sc = push_scenario()
    plan = loads_plan(json.dumps(push_plan(sc)), "push.json")
    # Started 12 cm to the left of where the plan has it, resting on the table.
    params = SimulationParams(lost_time=0.5)
    r = simulate(sc, plan, params=params, X_WO_start=np.array([-0.12, 0.05, 0.0]))
    assert not r.success and "stayed off the plan" in r.lost
    assert r.sim_time < 2.0


def test_scene_box_and_plan_deviation():
    sc = push_scenario()
    b = scene_box(sc, 0.0)
    np.testing.assert_allclose(b, [-0.4, -0.05, 0.8, 0.05])
    plan = loads_plan(json.dumps(push_plan(sc)), "push.json")
    k = next(i for i, s in enumerate(plan.steps) if s.kind == "transfer")
    # Half-way along the push, 1 cm high and turned by 0.1 rad.
    d, a = plan_deviation(plan, k, np.array([0.05, 0.06, 0.1]))
    assert d == pytest.approx(0.01, abs=1e-3) and a == pytest.approx(0.1)
    w = LostObjectWatch.for_scenario(sc, 0.05, math.radians(45), 1.0)
    assert w.lost(0.0, np.array([0.05, 0.06, 0.1]), plan, k) == ""
    assert "left the scene" in w.lost(0.0, np.array([3.0, 0.06, 0.0]), plan, k)
