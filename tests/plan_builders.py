"""Hand-made plans on a box-on-a-table scenario, with forces worked out by hand.

The box is 0.16 m x 0.20 m, 1 kg, standing on a wide table (friction 0.5); fingers have
friction 0.8. Each builder returns ``(scenario, plan_dict)``; tests corrupt the dictionaries.
"""

from __future__ import annotations

import copy
import math

from hierplan.problem import loads_scenario
from hierplan.scenario import Scenario

G = 9.81
MU_TABLE = 0.5
BOX = [[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]
TABLE_TOP = {"obstacle": "table", "object": "e0", "fixed": "e2"}  # box bottom on table top
FREE: list = []


def box_scenario(
    goal: list[float], max_force: float = 20.0, mu_table: float = MU_TABLE
) -> Scenario:
    text = f"""
name: box
object: {{vertices: {BOX}, mass: 1.0}}
obstacles:
  - {{name: table, vertices: [[-0.4, -0.05], [0.8, -0.05], [0.8, 0.0], [-0.4, 0.0]],
      friction: {mu_table}}}
robot: {{fingers: 2, friction: 0.8, max_force: {max_force}}}
start: [0.0, 0.10, 0.0]
goal: {goal}
"""
    return loads_scenario(text, "box.yaml", check_physics=False)


def _plan(steps: list[dict], states: list[list[dict]]) -> dict:
    return {
        "format": "hierplan.plan/1",
        "scenario": "box",
        "status": "success",
        "failure": None,
        "params": {
            "planner": "hand",
            "poses_per_state": 1,
            "surface_discretization": 12,
            "random_seed": 0,
        },
        "stats": {
            "object_contact": {"nodes": 0, "path_nodes": 0, "time_s": 0.0},
            "object_pose": {"nodes": 0, "path_nodes": 0, "time_s": 0.0},
            "robot_contact": {"nodes": 0, "path_nodes": 0, "time_s": 0.0},
            "backtracks": 0,
            "total_time_s": 0.0,
        },
        "contact_states": states,
        "steps": steps,
    }


def _resting(x: float, state: int = 0, kind: str = "start", fingers=None) -> dict:
    half = 0.5 * G
    return {
        "kind": kind,
        "pose": [x, 0.10, 0.0],
        "contact_state": state,
        "fingers": fingers or [None, None],
        "environment": [
            {
                "obstacle": "table",
                "point": [x - 0.08, 0.0],
                "force": [0.0, half],
                "mode": "sticking",
            },
            {
                "obstacle": "table",
                "point": [x + 0.08, 0.0],
                "force": [0.0, half],
                "mode": "sticking",
            },
        ],
        "motion": None,
    }


def resting_plan() -> tuple[Scenario, dict]:
    """The box resting where it starts: one start step, also the goal."""
    return box_scenario([0.0, 0.10, 0.0]), _plan([_resting(0.0)], [[TABLE_TOP]])


def push_plan() -> tuple[Scenario, dict]:
    """One finger on the left side, 5 cm above the table, pushes the box 0.1 m to the right.

    Sliding on both table contacts: ``f_t = -mu N``. With ``k = 1``: ``f_x = k + mu m g``,
    ``N1 + N2 = m g`` and the torque about the centre of mass ``0.05 f_x - 0.13 N1 + 0.03 N2 = 0``.
    """
    k = 1.0
    fx = k + MU_TABLE * G
    n1 = (0.05 * fx + 0.03 * G) / 0.16
    n2 = G - n1
    finger = {"edge": "e3", "s": 0.15, "point": [-0.08, 0.05], "force": [0.0, 0.0]}
    push = dict(finger, force=[fx, 0.0])
    steps = [
        _resting(0.0),
        _resting(0.0, kind="transit", fingers=[finger, None]),
        {
            "kind": "transfer",
            "pose": [0.1, 0.10, 0.0],
            "contact_state": 0,
            "fingers": [push, None],
            "environment": [
                {
                    "obstacle": "table",
                    "point": [-0.08, 0.0],
                    "force": [-MU_TABLE * n1, n1],
                    "mode": "sliding",
                },
                {
                    "obstacle": "table",
                    "point": [0.08, 0.0],
                    "force": [-MU_TABLE * n2, n2],
                    "mode": "sliding",
                },
            ],
            "motion": {"type": "translation", "direction": [1.0, 0.0, 0.0], "pivot": None, "k": k},
        },
        _resting(0.1, kind="transit", fingers=[None, None]),
    ]
    return box_scenario([0.1, 0.10, 0.0]), _plan(steps, [[TABLE_TOP]])


def tumble_plan() -> tuple[Scenario, dict]:
    """A finger on the top-left corner tips the box over its right bottom corner by -90 deg.

    The pivot (0.08, 0) sticks; ``direction = [0.1, 0.08, -1]``. With ``k = 0.01`` and a
    horizontal finger force ``f_x``: ``F_y = m g + 0.08 k``, ``F_x = 0.1 k - f_x`` and the
    torque ``0.08 F_y + 0.1 F_x - 0.1 f_x = -k``.
    """
    k = 0.01
    fy_env = G + 0.08 * k
    fx = (0.08 * fy_env + 0.1 * 0.1 * k + k) / 0.2
    fx_env = 0.1 * k - fx
    finger = {"edge": "e3", "s": 0.0, "point": [-0.08, 0.2], "force": [0.0, 0.0]}
    push = dict(finger, force=[fx, 0.0])
    half = 0.5 * G
    lying = {
        "kind": "transit",
        "pose": [0.18, 0.08, -math.pi / 2],
        "contact_state": 1,
        "fingers": [None, None],
        "environment": [
            {"obstacle": "table", "point": [0.08, 0.0], "force": [0.0, half], "mode": "sticking"},
            {"obstacle": "table", "point": [0.28, 0.0], "force": [0.0, half], "mode": "sticking"},
        ],
        "motion": None,
    }
    steps = [
        _resting(0.0),
        _resting(0.0, kind="transit", fingers=[finger, None]),
        {
            "kind": "transfer",
            "pose": [0.18, 0.08, -math.pi / 2],
            "contact_state": 1,
            "fingers": [push, None],
            "environment": [
                {
                    "obstacle": "table",
                    "point": [0.08, 0.0],
                    "force": [fx_env, fy_env],
                    "mode": "sticking",
                },
            ],
            "motion": {
                "type": "rotation",
                "direction": [0.1, 0.08, -1.0],
                "pivot": [0.08, 0.0],
                "k": k,
            },
        },
        lying,
    ]
    states = [[TABLE_TOP], [{"obstacle": "table", "object": "e1", "fixed": "e2"}]]
    return box_scenario([0.18, 0.08, -math.pi / 2]), _plan(steps, states)


def squeeze(x: float, y: float, theta: float, net: tuple[float, float], n: float = 8.0) -> list:
    """Fingers at mid-height of the left (e3) and right (e1) sides of the box at pose
    ``(x, y, theta)`` whose forces sum to ``net`` with zero torque about the centre of mass.

    With the inward normal ``n3`` of e3 and ``u = perp(n3)``: ``f3 = a3 n3 + b u``,
    ``f1 = -a1 n3 + b u``; the torque vanishes with equal ``b`` on both, so
    ``b = (net . u) / 2``, ``a3 - a1 = net . n3``, and ``a1 = n``.
    """
    c, s = math.cos(theta), math.sin(theta)
    n3 = (c, s)
    u = (-s, c)
    b = 0.5 * (net[0] * u[0] + net[1] * u[1])
    a1 = n
    a3 = n + net[0] * n3[0] + net[1] * n3[1]
    f3 = [a3 * n3[0] + b * u[0], a3 * n3[1] + b * u[1]]
    f1 = [-a1 * n3[0] + b * u[0], -a1 * n3[1] + b * u[1]]
    return [
        {"edge": "e3", "s": 0.1, "point": [x - 0.08 * c, y - 0.08 * s], "force": f3},
        {"edge": "e1", "s": 0.1, "point": [x + 0.08 * c, y + 0.08 * s], "force": f1},
    ]


def grasp_plan() -> tuple[Scenario, dict]:
    """Two fingers squeeze the box at mid-height, lift it 1 cm (eq. 3, ``k = 0.19``), carry it
    by two prehensile moves (turning it by 0.05 rad and back) and set it down 5 cm to the right
    (eq. 3, ``k = 0.21``); the lifting and lowering forces come from :func:`squeeze`.
    """

    def resting_with(x: float) -> dict:
        return _resting(x, kind="transit", fingers=squeeze(x, 0.1, 0.0, (0.0, 0.0)))

    def move(pose: list[float], state: int, fingers: list, motion: dict) -> dict:
        return {
            "kind": "transfer",
            "pose": pose,
            "contact_state": state,
            "fingers": fingers,
            "environment": [],
            "motion": motion,
        }

    prehensile = {"type": "prehensile", "direction": None, "pivot": None, "k": None}
    steps = [
        _resting(0.0),
        resting_with(0.0),
        move(
            [0.0, 0.11, 0.0],
            1,
            squeeze(0.0, 0.1, 0.0, (0.0, G + 0.19)),
            {"type": "translation", "direction": [0.0, 1.0, 0.0], "pivot": None, "k": 0.19},
        ),
        move([0.05, 0.12, 0.05], 1, squeeze(0.0, 0.11, 0.0, (0.0, G)), prehensile),
        move([0.05, 0.11, 0.0], 1, squeeze(0.05, 0.12, 0.05, (0.0, G)), prehensile),
        move(
            [0.05, 0.10, 0.0],
            0,
            squeeze(0.05, 0.11, 0.0, (0.0, G - 0.21)),
            {"type": "translation", "direction": [0.0, -1.0, 0.0], "pivot": None, "k": 0.21},
        ),
        _resting(0.05, kind="transit", fingers=[None, None]),
    ]
    return box_scenario([0.05, 0.10, 0.0]), _plan(steps, [[TABLE_TOP], FREE])


def corrupted(plan: dict) -> dict:
    return copy.deepcopy(plan)


# A box on a table to be pushed 0.1 m to the right; format with name and max_force.
BOX_PUSH = """
name: {name}
object:
  vertices: [[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]
  mass: 1.0
obstacles:
  - name: table
    vertices: [[-0.40, -0.05], [0.80, -0.05], [0.80, 0.0], [-0.40, 0.0]]
    friction: 0.5
robot: {{fingers: 2, friction: 0.8, max_force: {max_force}}}
start: [0.0, 0.10, 0.0]
goal: [0.1, 0.1, 0.0]
planner: {{poses_per_state: 2, surface_discretization: 12, time_limit_s: 120,
           prehensile: false}}
"""
