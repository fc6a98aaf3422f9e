"""Pose paths and robot contact graphs built as the robot-contact stage builds them, shared by
the robot-contact tests."""

from __future__ import annotations

from hierplan.bench.paths import PathNode, tumble_pivot_path
from hierplan.motion import Motion
from hierplan.planners.robot_contact import (
    FINGER_RADIUS,
    Budget,
    Context,
    RobotContactGraph,
    add_pose_nodes,
    add_transfer_edges,
    fewest_steps,
    robot_contact_points,
    transfer_setup,
)
from hierplan.programs.force_feasibility import ForceFeasibilitySolver
from hierplan.scenario import Margins, Scenario

PN = PathNode
"""A pose-path node (pose, contact state)."""


tumble_path = tumble_pivot_path
"""Rotate about the bottom-right corner v1 until edge e1 meets the block's corner."""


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


def search_on(monkeypatch, whole: bool) -> None:  # noqa: ANN001
    """Every robot contact graph searched whole (``whole``), or on its fewest-steps edges
    however small, whether ``scipy.sparse.csgraph`` is imported or not."""
    edges = 10**12 if whole else 0
    monkeypatch.setattr(fewest_steps, "SUBGRAPH_EDGES", edges)
    monkeypatch.setattr(fewest_steps, "SUBGRAPH_EDGES_LOADED", edges)
