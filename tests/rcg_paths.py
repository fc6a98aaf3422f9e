"""Pose paths and robot contact graphs built as the robot-contact stage builds them, shared by
the robot-contact tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import ContactState
from hierplan.geometry import transform_points
from hierplan.motion import Motion, rotation_about
from hierplan.planners.robot_contact import (
    FINGER_RADIUS,
    Budget,
    Context,
    RobotContactGraph,
    add_pose_nodes,
    add_transfer_edges,
    robot_contact_points,
    transfer_setup,
)
from hierplan.programs.force_feasibility import ForceFeasibilitySolver
from hierplan.scenario import Margins, Scenario


@dataclass(frozen=True)
class PN:
    """A pose-path node as the object-pose stage hands it over."""

    pose: np.ndarray
    state: ContactState


def tumble_path(sc: Scenario, steps: int = 14) -> tuple[list[PN], list[Motion]]:
    """Rotate about the bottom-right corner v1 until edge e1 meets the block's corner."""
    v1 = transform_points(sc.X_WO_start, sc.object.polygon.vertices[1])
    corner = sc.obstacle("block").polygon.vertices[3]
    d = corner - v1
    total = math.atan2(d[1], d[0]) - math.pi / 2  # e1 turns from vertical onto the corner
    poses = [PN(sc.X_WO_start, detect_contact_state(sc, sc.X_WO_start))]
    motions = []
    for _ in range(steps):
        m = rotation_about(poses[-1].pose, v1, total / steps)
        motions.append(m)
        poses.append(PN(m.X_end, detect_contact_state(sc, m.X_end)))
    return poses, motions


def built_graph(
    sc: Scenario, poses: list[PN], motions: list[Motion], count: int, margins: Margins
) -> tuple:
    """The graph of ordered arrangements on ``poses``/``motions`` built as the stage builds it:
    ``(context, graph, pose data, transfers)``."""
    ctx = Context(
        sc, robot_contact_points(sc.object.polygon, count), FINGER_RADIUS,
        ForceFeasibilitySolver(), Budget(60.0), margins,
    )  # fmt: skip
    n = sc.robot.fingers
    G = RobotContactGraph(n)
    counts = {"transit": 0, "transfer": 0}
    pds, transfers = [], []
    for j, pn in enumerate(poses):
        pd = ctx.pose_data(j, pn.pose, pn.state)
        ctx.classify(pd, n)
        pds.append(pd)
        add_pose_nodes(G, pd, n, counts)
    for j, m in enumerate(motions):
        transfers.append(transfer_setup(ctx, j, pds[j], m))
        add_transfer_edges(ctx, G, transfers[-1], pds[j], pds[j + 1], n, counts)
    return ctx, G, pds, transfers
