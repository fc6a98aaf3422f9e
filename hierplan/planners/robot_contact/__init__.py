"""The robot-contact planner (paper IV-C): finger contacts and forces along an object-pose path.

Given the object-pose path (poses ``p_0 .. p_m``, their contact states and one
:class:`~hierplan.motion.Motion` per consecutive pair), the planner builds the robot contact
graph (RCG) and searches it for a sequence of transits (fingers move, the object stays) and
transfers (the object moves, the fingers keep their object-frame contacts).

The package, bottom to top (each file imports only files above it in this list):

- :mod:`~hierplan.planners.robot_contact.discretization`: the robot contact points on the
  discretised surface, and the types of robot contact states.
- :mod:`~hierplan.planners.robot_contact.accessibility`: which points a finger can touch at a
  pose.
- :mod:`~hierplan.planners.robot_contact.closure`: force closure (the grasp of prehensile moves).
- :mod:`~hierplan.planners.robot_contact.bounds`: support-function bounds that refute finger sets
  without a solve.
- :mod:`~hierplan.planners.robot_contact.feasibility`: per-pose data, the planner's context and
  budget, :func:`force_key`, stabilisability (eqs. 1-2) and transfer tests (eq. 3).
- :mod:`~hierplan.planners.robot_contact.graph`: the RCG's nodes, transits and transfers, kept
  compactly (:class:`RobotContactGraph`), and its networkx search.
- :mod:`~hierplan.planners.robot_contact.sets`: the RCG of finger sets, grown as its A* search
  reads it (three fingers and more).
- :mod:`~hierplan.planners.robot_contact.result`: the result, status, step and count types.
- :mod:`~hierplan.planners.robot_contact.search`: :func:`plan_robot_contacts`, the search, the
  reasons of failure and the forces of the steps.
- :mod:`~hierplan.planners.robot_contact.space`: the robot contact space of one pose (Fig. 2).
"""

from hierplan.planners.robot_contact.accessibility import (
    FINGER_RADIUS,
    accessible_points,
    blocked_edges,
)
from hierplan.planners.robot_contact.bounds import finger_support, polar_directions
from hierplan.planners.robot_contact.closure import is_force_closure
from hierplan.planners.robot_contact.discretization import RobotContactPoint, robot_contact_points
from hierplan.planners.robot_contact.feasibility import (
    Budget,
    BudgetExpiredError,
    Context,
    force_key,
    transfer_setup,
)
from hierplan.planners.robot_contact.graph import (
    RobotContactGraph,
    add_pose_nodes,
    add_transfer_edges,
)
from hierplan.planners.robot_contact.result import (
    EnvironmentStep,
    FingerStep,
    RobotContactCounts,
    RobotContactResult,
    RobotContactStatus,
    RobotContactStep,
)
from hierplan.planners.robot_contact.search import (
    fewest_steps_path,
    finger_count,
    plan_robot_contacts,
    step_cost,
    verified_path,
)
from hierplan.planners.robot_contact.space import RobotContactSpace, robot_contact_space

__all__ = [
    "FINGER_RADIUS",
    "Budget",
    "BudgetExpiredError",
    "Context",
    "EnvironmentStep",
    "FingerStep",
    "RobotContactCounts",
    "RobotContactGraph",
    "RobotContactPoint",
    "RobotContactResult",
    "RobotContactSpace",
    "RobotContactStatus",
    "RobotContactStep",
    "accessible_points",
    "add_pose_nodes",
    "add_transfer_edges",
    "blocked_edges",
    "fewest_steps_path",
    "finger_count",
    "finger_support",
    "force_key",
    "is_force_closure",
    "plan_robot_contacts",
    "polar_directions",
    "robot_contact_points",
    "robot_contact_space",
    "step_cost",
    "transfer_setup",
    "verified_path",
]
