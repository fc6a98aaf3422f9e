"""Fixed pose paths of the paper's scenarios for the robot-contact stage alone, shared by the
robot-contact benchmark (``benchmarks/bench_robot_contact.py``) and the tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import ContactState
from hierplan.geometry import transform_points
from hierplan.motion import Motion, rotation_about
from hierplan.scenario import Scenario


@dataclass(frozen=True)
class PathNode:
    """A pose-path node as the object-pose stage hands it over: a pose and its contact state."""

    pose: np.ndarray
    state: ContactState


def tumble_pivot_path(sc: Scenario, steps: int = 14) -> tuple[list[PathNode], list[Motion]]:
    """The tumble box rotated in ``steps`` equal turns about its bottom-right corner ``v1``
    until its edge ``e1`` meets the block's corner, each pose with its detected contacts."""
    v1 = transform_points(sc.X_WO_start, sc.object.polygon.vertices[1])
    d = sc.obstacle("block").polygon.vertices[3] - v1
    total = math.atan2(d[1], d[0]) - math.pi / 2  # e1 turns from vertical onto the corner
    poses = [PathNode(sc.X_WO_start, detect_contact_state(sc, sc.X_WO_start))]
    motions = []
    for _ in range(steps):
        m = rotation_about(poses[-1].pose, v1, total / steps)
        motions.append(m)
        poses.append(PathNode(m.X_end, detect_contact_state(sc, m.X_end)))
    return poses, motions
