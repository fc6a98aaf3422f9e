"""The plan-execution controller of paper IV-D as a Drake ``LeafSystem``.

The controller reads the plant state (object pose and finger positions) and writes the desired
state ``[q_d; v_d]`` of the fingers' PD-controlled joints. It walks through the plan's steps:

Transfer (``X_{k-1} -> X_k`` by a translation, a rotation about ``pivot`` or a prehensile move).
    The commanded progress follows the reference progress ``min(1, (t - t_k) / T_k)`` while it
    stays near the measured one. A translation or rotation is executed by *wrench feedback* on
    the object's pose (or, with ``transfer_control="paper"``, by the paper's rule
    ``dr_i = sign(dc_i . f_i) delta f_i`` alone); a prehensile move tracks the planned pose.

Transit (the object stays at ``X_k``; fingers are added, removed or moved).
    Arriving fingers travel around the object and press on their contacts, then leaving fingers
    lift off and park clear of the object's later motion; the fingers that stay hold the object
    by the same wrench feedback.

``delta`` defaults to ``1 / finger_kp`` so that a finger at rest on a rigid object applies its
planned force.

The package, lowest layer first (each file imports only files above it in this list):

- :mod:`~hierplan.execution.controller.params`: :class:`ControllerParams`.
- :mod:`~hierplan.execution.controller.kinematics`: progress along a motion, point velocities.
- :mod:`~hierplan.execution.controller.steps`: :func:`resolve_plan`, the plan in the object
  frame (:class:`ObjectContact`, :class:`ResolvedStep`).
- :mod:`~hierplan.execution.controller.state`: :class:`ExecutorState`, the bookkeeping.
- :mod:`~hierplan.execution.controller.feedback`: the wrench feedback on the object's pose and
  the environment contacts it works with.
- :mod:`~hierplan.execution.controller.transit`: finger routes, parking, transit phases.
- :mod:`~hierplan.execution.controller.transfer`: transfers (wrench feedback, the paper's rule,
  prehensile moves).
- :mod:`~hierplan.execution.controller.system`: :class:`PlanController`, the ``LeafSystem``.
"""

from hierplan.execution.controller.feedback import environment_contacts
from hierplan.execution.controller.kinematics import (
    advance_pose,
    capped_correction,
    contact_displacement_scale,
    motion_progress,
    pivot_point,
    point_velocity_at,
)
from hierplan.execution.controller.params import ControllerParams
from hierplan.execution.controller.state import ExecutorState
from hierplan.execution.controller.steps import (
    POINT_TOLERANCE,
    ObjectContact,
    ResolvedStep,
    finger_point,
    hold_point,
    resolve_plan,
)
from hierplan.execution.controller.system import PlanController
from hierplan.execution.controller.transfer import antipodal, friction_cone_clip, grasp_squeeze
from hierplan.execution.controller.transit import (
    PARK_MAX,
    PARK_STEP,
    arrive_route,
    clear_point,
    default_finger_parks,
    escape_point,
    is_clear,
    leave_route,
    route_around,
    swept_polygons,
)

__all__ = [
    "ControllerParams",
    "ExecutorState",
    "ObjectContact",
    "PlanController",
    "ResolvedStep",
    "environment_contacts",
    "pivot_point",
    "arrive_route",
    "hold_point",
    "clear_point",
    "leave_route",
    "swept_polygons",
    "default_finger_parks",
    "motion_progress",
    "resolve_plan",
    "POINT_TOLERANCE",
    "PARK_STEP",
    "PARK_MAX",
    "point_velocity_at",
    "contact_displacement_scale",
    "advance_pose",
    "capped_correction",
    "finger_point",
    "grasp_squeeze",
    "friction_cone_clip",
    "antipodal",
    "escape_point",
    "is_clear",
    "route_around",
]
