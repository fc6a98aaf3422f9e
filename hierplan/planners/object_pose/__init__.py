"""Object-pose planner: the object-pose graph (OPG) along a contact-state path (paper IV-B, Fig. 8).

Given a path ``pi_oc = (S_0, ..., S_L)`` of object-contact states, the planner builds a layered
directed graph whose nodes are object-pose states ``(p, S_i)`` (layer ``i``) and searches it for
a pose path from the start to the goal pose:

1. **Sampling.** ``poses_per_state`` poses per layer that realise ``S_i`` and are collision-free
   (:mod:`.graph`).
2. **Transitions (Fig. 8, steps 2-3)** between consecutive layers, in both directions: breaking
   a contact from the poses of the more-constrained state, making one from the poses of the
   less-constrained state (:mod:`.transitions`).
3. **Connections within a layer** (Fig. 8, steps 1 and 3) by contact-preserving motions after Ji
   and Xiao, each one or two pure primitives (:mod:`.graph`, with the rotation centres, slide
   directions and one-DOF families of :mod:`.pc_geometry`).
4. **Search.** ``networkx`` shortest path (Yen's ``shortest_simple_paths`` for the next ones)
   with the pose metric of :func:`motion_cost`, in-layer edges checked lazily, and a cost on
   entering poses the environment alone cannot hold (:func:`support_costs`) (:mod:`.search`,
   :mod:`.result`).

Every primitive is checked before it becomes part of an edge: contact states along it and a
conservative swept collision check (:mod:`.checking`, :mod:`.state_oracle`). Each motion of the
returned path is a :class:`~hierplan.motion.Motion` with the contact mode of every environment
contact (:mod:`.extraction`).

Files, bottom to top: ``primitives`` (primitives, connections, pose nodes, the pose metric),
``pc_geometry``, ``state_oracle``, ``checking``, ``transitions``, ``extraction``, ``result``
(status, counts, result, lazy path source), ``graph`` (the builder), ``support`` (support
costs), ``search``
(:func:`plan_object_poses`, :func:`plan_over_contact_paths`).
"""

from hierplan.planners.object_pose.checking import (
    COARSE_SPACING_M,
    COARSE_SWEEP_TOL,
    SAMPLE_SPACING_M,
    MotionChecker,
)
from hierplan.planners.object_pose.extraction import extract_path
from hierplan.planners.object_pose.graph import (
    DUPLICATE_TOL,
    ZIGZAG_GAP_FRACTION,
    ZIGZAG_MAX_STEPS,
)
from hierplan.planners.object_pose.pc_geometry import (
    family_pose,
    pc_centre,
    pc_gaps,
    pc_slide,
    state_centre,
    state_freedom,
    state_slide,
)
from hierplan.planners.object_pose.primitives import (
    MOTION_COST_M,
    Connection,
    Item,
    Option,
    PoseNode,
    Primitive,
    motion_cost,
    motion_key,
    motion_to_dict,
    primitive_key,
)
from hierplan.planners.object_pose.result import ObjectPoseResult, OPGCounts, OPGStatus
from hierplan.planners.object_pose.search import (
    NEIGHBOURS,
    ContactPathSearch,
    plan_object_poses,
    plan_over_contact_paths,
)
from hierplan.planners.object_pose.state_oracle import StateOracle
from hierplan.planners.object_pose.support import UNSTABLE_POSE_COST_M, support_costs
from hierplan.planners.object_pose.transitions import BREAK_TRAVELS, Transitions

__all__ = [
    "BREAK_TRAVELS",
    "COARSE_SPACING_M",
    "COARSE_SWEEP_TOL",
    "DUPLICATE_TOL",
    "MOTION_COST_M",
    "NEIGHBOURS",
    "SAMPLE_SPACING_M",
    "UNSTABLE_POSE_COST_M",
    "ZIGZAG_GAP_FRACTION",
    "ZIGZAG_MAX_STEPS",
    "Connection",
    "ContactPathSearch",
    "Item",
    "MotionChecker",
    "OPGCounts",
    "OPGStatus",
    "ObjectPoseResult",
    "Option",
    "PoseNode",
    "Primitive",
    "StateOracle",
    "Transitions",
    "extract_path",
    "family_pose",
    "motion_cost",
    "motion_key",
    "motion_to_dict",
    "pc_centre",
    "pc_gaps",
    "pc_slide",
    "plan_object_poses",
    "plan_over_contact_paths",
    "primitive_key",
    "state_centre",
    "state_freedom",
    "state_slide",
    "support_costs",
]
