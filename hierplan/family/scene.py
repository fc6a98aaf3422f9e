"""A family task's scene and its scenario file: axis-aligned blocks, a mirror-symmetric object,
start and goal, written as YAML the way ``models/*.yaml`` are written (``docs/scenarios.md``).

The builders of :mod:`hierplan.family.kinds` lay every scene out moving to the right (+x) and
mirror it (``x -> -x``, ``theta -> -theta``) for the tasks that move to the left; the objects
(boxes, regular polygons with a horizontal bottom face) are symmetric about their vertical axis,
so the mirrored object is the object itself. Obstacle vertices are listed counter-clockwise from
the bottom-left corner, so ``e2`` is a block's top as in the paper's models.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, replace

import numpy as np

from hierplan.family.ranges import FINGERS, GRAVITY, rounded

Vertex = tuple[float, float]
Pose3 = tuple[float, float, float]


@dataclass(frozen=True)
class Block:
    """An axis-aligned rectangular obstacle ``[x0, x1] x [y0, y1]`` (metres).

    Attributes:
        name: the obstacle's name in the scenario.
        x0: left side.
        x1: right side.
        y0: bottom.
        y1: top.
        friction: Coulomb coefficient against the object.
    """

    name: str
    x0: float
    x1: float
    y0: float
    y1: float
    friction: float

    def mirrored(self) -> Block:
        return replace(self, x0=-self.x1 + 0.0, x1=-self.x0 + 0.0)

    def vertices(self) -> list[list[float]]:
        """Counter-clockwise from the bottom-left corner."""
        x0, x1, y0, y1 = (rounded(v) for v in (self.x0, self.x1, self.y0, self.y1))
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


@dataclass(frozen=True)
class Scene:
    """Everything a scenario file of the family holds.

    Attributes:
        vertices: the object in its own frame (centre of mass at the origin), counter-clockwise,
            symmetric about the y axis.
        mass: kg.
        obstacles: the fixed blocks.
        robot_friction: finger friction.
        max_force: N per finger.
        start: the start pose ``(x, y, theta)``.
        goal: the goal pose.
        prehensile: the planner's ``prehensile`` flag.
    """

    vertices: tuple[Vertex, ...]
    mass: float
    obstacles: tuple[Block, ...]
    robot_friction: float
    max_force: float
    start: Pose3
    goal: Pose3
    prehensile: bool

    def mirrored(self) -> Scene:
        """The scene reflected in the y axis (the object must be symmetric)."""
        V = np.array(self.vertices)
        mirror = {(float(-x) + 0.0, float(y)) for x, y in V}
        if mirror != {(float(x), float(y)) for x, y in V}:
            raise ValueError("only a mirror-symmetric object can be mirrored")

        def flip(X: Pose3) -> Pose3:
            return (-X[0] + 0.0, X[1], -X[2] + 0.0)  # negation is exact

        return replace(
            self,
            obstacles=tuple(b.mirrored() for b in self.obstacles),
            start=flip(self.start),
            goal=flip(self.goal),
        )

    def to_data(self, name: str, description: str) -> dict:
        """The scenario as a parsed YAML document (what ``parse_scenario`` reads)."""
        return {
            "name": name,
            "description": description,
            "gravity": GRAVITY,
            "object": {"vertices": [[x, y] for x, y in self.vertices], "mass": self.mass},
            "obstacles": [
                {"name": b.name, "vertices": b.vertices(), "friction": b.friction}
                for b in self.obstacles
            ],
            "robot": {
                "fingers": FINGERS,
                "friction": self.robot_friction,
                "max_force": self.max_force,
            },
            "start": list(self.start),
            "goal": list(self.goal),
            "planner": {"random_seed": 0, "prehensile": self.prehensile},
        }


def number(value: float | int | bool) -> str:
    """A YAML number as Python writes it: the shortest text that reads back as the same float.

    >>> number(0.0435), number(-0.0), number(2), number(1.5707963267948966)
    ('0.0435', '0.0', '2', '1.5707963267948966')
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value) + 0.0)


def _points(points: list[list[float]]) -> str:
    return "[" + ", ".join(f"[{number(x)}, {number(y)}]" for x, y in points) + "]"


def scenario_yaml(data: dict, comments: list[str], width: int = 96) -> str:
    """The YAML text of a scenario document built by :meth:`Scene.to_data`.

    Flow-style lists as in ``models/*.yaml``; a vertex list too long for one line gets a line
    per vertex. ``comments`` become ``#`` lines at the top.
    """
    out = [f"# {c}" for c in comments]
    out.append(f"name: {data['name']}")
    out.append("description: >-")
    out += ["  " + line for line in textwrap.wrap(data["description"], width - 2)]
    out.append(f"gravity: {number(data['gravity'])}")
    out.append("object:")
    out += _vertices_lines(data["object"]["vertices"], "  ", width)
    out.append(f"  mass: {number(data['object']['mass'])}")
    out.append("obstacles:")
    for ob in data["obstacles"]:
        out.append(f"  - name: {ob['name']}")
        out += _vertices_lines(ob["vertices"], "    ", width)
        out.append(f"    friction: {number(ob['friction'])}")
    out.append("robot:")
    out += [f"  {k}: {number(v)}" for k, v in data["robot"].items()]
    for key in ("start", "goal"):
        out.append(f"{key}: [{', '.join(number(v) for v in data[key])}]")
    out.append("planner:")
    out += [f"  {k}: {number(v)}" for k, v in data["planner"].items()]
    return "\n".join(out) + "\n"


def _vertices_lines(points: list[list[float]], indent: str, width: int) -> list[str]:
    line = f"{indent}vertices: {_points(points)}"
    if len(line) <= width:
        return [line]
    return [f"{indent}vertices:"] + [f"{indent}  - {_points([p])[1:-1]}" for p in points]
