"""What the object-contact stage passes to the object-pose stage (``planners/run.py``): poses
kept in the pieces of the contact path, free-state poses the robot can hold, transition
witnesses reused; known answers on small scenes."""

from __future__ import annotations

import numpy as np

import hierplan
from hierplan.planners.object_contact import plan_object_contacts
from hierplan.planners.object_pose import plan_object_poses
from hierplan.planners.run import Guidance, graspable

BOX = """
name: carry
object:
  vertices: [[-0.05, -0.04], [0.05, -0.04], [0.05, 0.04], [-0.05, 0.04]]
  mass: 0.4
obstacles:
  - {{name: table, vertices: [[-0.3, -0.05], [0.9, -0.05], [0.9, 0.0], [-0.3, 0.0]],
     friction: 0.5}}
  - {{name: block, vertices: [[0.25, 0.0], [0.29, 0.0], [0.29, 0.02], [0.25, 0.02]],
     friction: 0.5}}
robot: {{fingers: {fingers}, friction: {mu}, max_force: {max_force}}}
start: [0.0, 0.04, 0.0]
goal: [0.55, 0.04, 0.0]
planner: {{prehensile: true}}
"""


def _scenario(fingers: int = 2, mu: float = 0.8, max_force: float = 10.0):
    return hierplan.loads_scenario(BOX.format(fingers=fingers, mu=mu, max_force=max_force))


def test_a_box_in_the_air_is_graspable_with_friction_and_force_enough():
    lifted = np.array([0.0, 0.2, 0.0])
    assert graspable(_scenario())(lifted)
    # mu = 0.1: a side grasp holds 2 mu f_n <= 0.9 N < m g = 3.9 N; with 3.5 N no finger can
    # push the weight up from below either
    assert not graspable(_scenario(mu=0.1, max_force=3.5))(lifted)
    # on the table the bottom face is blocked, but two side points remain
    assert graspable(_scenario())(np.array([0.0, 0.04, 0.0]))
    # with three fingers, sets of three are tried too: two under the box and one on top hold
    # it with mu = 0.1 and 3 N, where two cannot; three fingers of 1 N cannot lift 3.9 N
    assert graspable(_scenario(fingers=3))(lifted)
    assert graspable(_scenario(fingers=3, mu=0.1, max_force=3.0))(lifted)
    assert not graspable(_scenario(fingers=2, mu=0.1, max_force=3.0))(lifted)
    assert not graspable(_scenario(fingers=3, mu=0.1, max_force=1.0))(lifted)


def test_poses_of_the_contact_path_stay_in_their_pieces():
    sc = _scenario()
    oc = plan_object_contacts(sc, seed=0)
    assert oc, oc.reason
    pieces = next(oc.piece_paths())
    assert [bool(p.state) for p in pieces] == [True, False, True]  # slide, lift, put down
    g = Guidance.of(sc, oc, pieces, oc.transitions.free)
    last = len(pieces) - 1
    # the table top is split by the block: the goal's piece is beyond it
    assert g.admissible(last, np.array([0.55, 0.04, 0.0]))
    assert not g.admissible(last, np.array([0.10, 0.04, 0.0]))
    assert g.admissible(0, np.array([0.10, 0.04, 0.0]))
    assert g.witnesses is not None and all(w is not None for w in g.witnesses)
    op = plan_object_poses(
        sc, [p.state for p in pieces], seed=0, admissible=g.admissible, witnesses=g.witnesses
    )
    assert op, op.reason
    assert op.counts.witness >= 2
    for node in op.path:
        assert node.kind in ("start", "goal") or g.admissible(node.layer, node.pose)
