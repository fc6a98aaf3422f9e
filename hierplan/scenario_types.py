"""The scenario's types: frozen dataclasses of a planning problem (paper IV, "Formally, we are
given ..."): the object, the obstacles, the robot, the planner settings, start and goal, and
the error a malformed file raises. :mod:`hierplan.scenario` reads and checks files into them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from hierplan.contacts import ContactState
from hierplan.geometry import ConvexPolygon, PolygonBounds, Pose


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario file.

    Attributes:
        file: the scenario file (or ``<string>``).
        field: dotted path of the offending field, e.g. ``obstacles[1].friction``.
        message: what is wrong, in words a user can act on.
    """

    file: str
    field: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.field}" if self.field else self.file
        return f"{where}: {self.message}"


class ScenarioError(ValueError):
    """A scenario file is malformed; ``problems`` lists every fault found."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    def __reduce__(self) -> tuple:
        return (type(self), (self.problems,))


@dataclass(frozen=True)
class ObjectSpec:
    """The manipulated object.

    Attributes:
        polygon: convex, counter-clockwise, in the object frame; the origin is the centre of mass.
        mass: kilograms.
    """

    polygon: ConvexPolygon
    mass: float

    @cached_property
    def inertia(self) -> float:
        """Moment of inertia (kg m^2) about the centre of mass, as a uniform lamina."""
        return self.polygon.polar_moment_about_origin(self.mass)


@dataclass(frozen=True)
class Obstacle:
    """A fixed convex polygon in the world.

    Attributes:
        name: unique name, used in contact states.
        polygon: world-frame vertices, counter-clockwise.
        friction: Coulomb coefficient between the object and this obstacle.
    """

    name: str
    polygon: ConvexPolygon
    friction: float


@dataclass(frozen=True)
class RobotSpec:
    """The robot: point fingers with friction.

    Attributes:
        fingers: number of point contacts.
        friction: finger-object Coulomb coefficient.
        max_force: largest force magnitude (N) one finger may apply.
    """

    fingers: int = 2
    friction: float = 0.8
    max_force: float = 20.0


@dataclass(frozen=True)
class PlannerParams:
    """Planner settings; every field has a default.

    Attributes:
        poses_per_state: object poses sampled per contact state (paper IV-B, Table I(a)).
        surface_discretization: robot contact points on the object boundary (IV-C, Table I(b)).
        random_seed: seed of every random generator; the same seed gives the same plan.
        time_limit_s: wall-clock budget of a whole planning run.
        contact_tolerance: distance (m) within which features count as touching.
        prehensile: whether grasped moves in the free contact state are allowed.
    """

    poses_per_state: int = 5
    surface_discretization: int = 12
    random_seed: int = 0
    time_limit_s: float = 600.0
    contact_tolerance: float = 1e-3
    prehensile: bool = True


@dataclass(frozen=True)
class PoseProjection:
    """A start or goal pose that loading moved onto its contacts (:mod:`hierplan.problem`).

    Attributes:
        field: ``"start"`` or ``"goal"``.
        typed: the pose as the file gives it (the scenario's ``start`` or ``goal`` is the
            projected pose).
        distance: how far it moved in the pose metric, ``sqrt(dx^2 + dy^2 + (r dtheta)^2)``
            (m, with ``r`` the object's radius).
    """

    field: str
    typed: tuple[float, float, float]
    distance: float


@dataclass(frozen=True)
class Scenario:
    """A whole planning problem.

    Attributes:
        name: ``[a-z0-9_-]+``.
        description: free text.
        gravity: m/s^2 along -y.
        object: the manipulated object.
        obstacles: fixed obstacles (a non-convex fixture is several convex ones).
        robot: the fingers.
        start: start pose ``[x, y, theta]`` of the object in the world.
        goal: goal pose.
        seeds: user-given most-constrained contact states (paper IV-A); may be empty.
        planner: planner settings.
        source: the file it was loaded from, for messages.
        projections: the start and goal poses moved onto their contacts when loaded, with the
            poses as typed (empty when both are as the file gives them).
    """

    name: str
    object: ObjectSpec
    obstacles: tuple[Obstacle, ...]
    robot: RobotSpec
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    description: str = ""
    gravity: float = 9.81
    seeds: tuple[ContactState, ...] = ()
    planner: PlannerParams = field(default_factory=PlannerParams)
    source: str = "<string>"
    projections: tuple[PoseProjection, ...] = ()

    def obstacle(self, name: str) -> Obstacle:
        """The obstacle called ``name``; ``KeyError`` if there is none."""
        return self._obstacles_by_name[name]

    @cached_property
    def _obstacles_by_name(self) -> dict[str, Obstacle]:
        return {o.name: o for o in reversed(self.obstacles)}  # the first of a name wins

    @cached_property
    def obstacle_polygons(self) -> dict[str, ConvexPolygon]:
        return {o.name: o.polygon for o in self.obstacles}

    @cached_property
    def obstacle_bounds(self) -> PolygonBounds:
        """Bounding boxes and circles of the obstacles, in scenario order."""
        return PolygonBounds.of([o.polygon for o in self.obstacles])

    @cached_property
    def friction(self) -> dict[str, float]:
        """Object-obstacle friction by obstacle name."""
        return {o.name: o.friction for o in self.obstacles}

    @property
    def X_WO_start(self) -> Pose:
        return np.array(self.start, dtype=float)

    @property
    def X_WO_goal(self) -> Pose:
        return np.array(self.goal, dtype=float)

    def with_planner(self, **overrides: Any) -> Scenario:
        """A copy with some planner fields replaced (``None`` values are ignored)."""
        kept = {k: v for k, v in overrides.items() if v is not None}
        return replace(self, planner=replace(self.planner, **kept))


# --------------------------------------------------------------------------- loading
