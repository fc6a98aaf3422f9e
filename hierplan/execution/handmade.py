"""Small scenarios and plans written by hand in the plan-file format.

They exercise the execution layer without the planner (tests, the simulation benchmark) and
show what a plan file looks like. Each ``*_plan`` returns the plan's JSON document.

``push``: a 0.1 m cube of 0.5 kg on a table (friction 0.5) pushed 0.1 m to the right by one
finger on its left face. Sliding needs ``mu m g = 2.45 N``; the plan's finger force is 3 N.

``tilt``: a 0.08 m x 0.16 m box of 0.5 kg tilted by -0.35 rad about its bottom-right corner by a
finger pushing its left face near the top, then lowered back. About the pivot the finger's
horizontal force ``f`` at height 0.15 m gives ``-0.15 f`` and gravity ``+0.04 m g = 0.196 N m``,
so tilting needs ``f > 1.31 N`` (the plan uses 2 N) while the table's friction (0.6) can supply
2.9 N of horizontal reaction.

``tumble90``: the same box tumbled by -90 degrees onto its right face. The first finger tilts it
to -0.35 rad; a second finger joins on the top edge pushing along its inward normal (a
counter-clockwise torque ``s f`` about the pivot for a contact ``s`` from the top-right corner,
at every angle); both ride the rotation past the balance angle (-0.46 rad), where gravity takes
over and the second finger holds the box back, down to the side.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from hierplan.geometry import rotate_pose_about, rotate_vectors, transform_points
from hierplan.problem import loads_scenario
from hierplan.scenario import Scenario

TABLE = """
obstacles:
  - name: table
    vertices: [[-0.4, -0.05], [0.8, -0.05], [0.8, 0.0], [-0.4, 0.0]]
    friction: {table_mu}
"""

PUSH_YAML = """
name: push
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
  mass: 0.5
robot: {{fingers: 1, friction: 0.8, max_force: {max_force}}}
start: [0.0, 0.05, 0.0]
goal: [0.10, 0.05, 0.0]
"""

TILT_YAML = """
name: tilt
object:
  vertices: [[-0.04, -0.08], [0.04, -0.08], [0.04, 0.08], [-0.04, 0.08]]
  mass: 0.5
robot: {{fingers: 2, friction: 0.8, max_force: 10.0}}
start: [0.0, 0.08, 0.0]
goal: [0.0, 0.08, 0.0]
"""

FLAT = [{"obstacle": "table", "object": "e0", "fixed": "e2"}]
TIPPED = [{"obstacle": "table", "object": "v1", "fixed": "e2"}]
ON_SIDE = [{"obstacle": "table", "object": "e1", "fixed": "e2"}]


def push_scenario(max_force: float = 10.0) -> Scenario:
    return loads_scenario(
        PUSH_YAML.format(max_force=max_force) + TABLE.format(table_mu=0.5), "push.yaml", False
    )


def tilt_scenario() -> Scenario:
    return loads_scenario(TILT_YAML.format() + TABLE.format(table_mu=0.6), "tilt.yaml", False)


def tumble90_scenario() -> Scenario:
    text = TILT_YAML.format().replace("name: tilt", "name: tumble90")
    text = text.replace("goal: [0.0, 0.08, 0.0]", f"goal: [0.12, 0.04, {-math.pi / 2!r}]")
    return loads_scenario(text + TABLE.format(table_mu=0.6), "tumble90.yaml", False)


def finger(sc: Scenario, X: np.ndarray, edge: int, s: float, force: list[float]) -> dict:
    """A finger entry: ``point`` is ``edge``/``s`` at pose ``X``."""
    p = transform_points(np.asarray(X, float), sc.object.polygon.edge_point(edge, s))
    return {"edge": f"e{edge}", "s": s, "point": p.tolist(), "force": list(force)}


def step(kind: str, X: np.ndarray, cs: int, fingers: list, motion: dict | None = None) -> dict:
    return {
        "kind": kind,
        "pose": [float(v) for v in X],
        "contact_state": cs,
        "fingers": fingers,
        "environment": [],
        "motion": motion,
    }


def plan_document(name: str, states: list, steps: list) -> dict:
    return {
        "format": "hierplan.plan/1",
        "scenario": name,
        "status": "success",
        "failure": None,
        "params": {
            "planner": "hierarchical",
            "poses_per_state": 1,
            "surface_discretization": 1,
            "random_seed": 0,
        },
        "stats": {
            stage: {"nodes": 0, "path_nodes": 0, "time_s": 0.0}
            for stage in ("object_contact", "object_pose", "robot_contact")
        }
        | {"backtracks": 0, "total_time_s": 0.0},
        "contact_states": states,
        "steps": steps,
    }


def push_plan(sc: Scenario, distance: float = 0.1, fx: float = 3.0) -> dict:
    X0 = np.array(sc.start)
    X1 = X0 + [distance, 0.0, 0.0]
    sliding = [
        {"obstacle": "table", "point": [x, 0.0], "force": [-0.25 * 2.45, 2.45], "mode": "sliding"}
        for x in (-0.05, 0.05)
    ]
    transfer = step(
        "transfer",
        X1,
        0,
        [finger(sc, X0, 3, 0.07, [fx, 0.0])],
        {"type": "translation", "direction": [1.0, 0.0, 0.0], "pivot": None, "k": fx - 2.45},
    )
    transfer["environment"] = sliding
    return plan_document(
        "push",
        [FLAT],
        [
            step("start", X0, 0, [None]),
            step("transit", X0, 0, [finger(sc, X0, 3, 0.07, [0.0, 0.0])]),
            transfer,
            step("transit", X1, 0, [None]),
        ],
    )


def tilt_plan(sc: Scenario, angle: float = -0.35, fx: float = 2.0) -> dict:
    X0 = np.array(sc.start)
    pivot = np.array([0.04, 0.0])
    X1 = rotate_pose_about(X0, pivot, angle)
    r = X0[:2] - pivot
    down = {"type": "rotation", "direction": [r[1], -r[0], -1.0], "pivot": pivot.tolist(), "k": 0.1}
    up = {"type": "rotation", "direction": [-r[1], r[0], 1.0], "pivot": pivot.tolist(), "k": 0.1}
    return plan_document(
        "tilt",
        [FLAT, TIPPED],
        [
            step("start", X0, 0, [None, None]),
            step("transit", X0, 0, [finger(sc, X0, 3, 0.01, [0.0, 0.0]), None]),
            step("transfer", X1, 1, [finger(sc, X0, 3, 0.01, [fx, 0.0]), None], down),
            step("transfer", X0, 0, [finger(sc, X1, 3, 0.01, [fx, 0.0]), None], up),
            step("transit", X0, 0, [None, None]),
        ],
    )


def tumble90_plan(sc: Scenario) -> dict:
    X0 = np.array(sc.start)
    pivot = np.array([0.04, 0.0])
    X1 = rotate_pose_about(X0, pivot, -0.35)
    X2 = rotate_pose_about(X0, pivot, -math.pi / 2)
    r = X0[:2] - pivot
    rot = {"type": "rotation", "direction": [r[1], -r[0], -1.0], "pivot": pivot.tolist(), "k": 0.1}
    press = (-rotate_vectors(X1[2], sc.object.polygon.normals[2])).tolist()
    return plan_document(
        "tumble90",
        [FLAT, TIPPED, ON_SIDE],
        [
            step("start", X0, 0, [None, None]),
            step("transit", X0, 0, [finger(sc, X0, 3, 0.01, [0.0, 0.0]), None]),
            step("transfer", X1, 1, [finger(sc, X0, 3, 0.01, [2.0, 0.0]), None], rot),
            step(
                "transit",
                X1,
                1,
                [finger(sc, X1, 3, 0.01, [0.3, 0.0]), finger(sc, X1, 2, 0.06, [0.0, 0.0])],
                None,
            ),
            step(
                "transfer",
                X2,
                2,
                [finger(sc, X1, 3, 0.01, [0.5, 0.0]), finger(sc, X1, 2, 0.06, press)],
                rot,
            ),
            step("transit", X2, 2, [None, None]),
        ],
    )


def with_change(doc: dict, path: list, value: object) -> dict:
    """A deep copy of ``doc`` with the entry at ``path`` (keys and indices) set to ``value``;
    ``value`` ``DELETE`` removes the key."""
    out = copy.deepcopy(doc)
    node = out
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


DELETE = object()
