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
class Margins:
    """Robustness margins of the force programs (``planner.margin``; ``Margins.none()`` is the
    paper's planner).

    The robot-contact stage asks each force program for forces that keep these margins; a
    plan's steps record the margins their forces keep (``docs/plan-format.md``).

    Attributes:
        friction: sticking contacts (fingers and environment) keep their forces inside the
            friction cone of ``(1 - friction) mu``; sliding contacts keep ``mu`` (that is the
            physics of the slip). In ``[0, 1)``.
        force: finger forces stay below ``(1 - force) max_force``. In ``[0, 1)``.
        k: a non-prehensile transfer pushes with ``k >= k m g`` (eq. (3); the paper's planner
            uses ``1e-3``). In ``[0, 1]``.
        transfer_poses: the poses of a transfer whose forces are checked, evenly spaced from its
            start to its end (1: its start only, as in the paper; 2: start and end; 3: start,
            middle and end; ...). In ``[1, 16]``.
    """

    friction: float = 0.3
    force: float = 0.3
    k: float = 0.02
    transfer_poses: int = 3

    @staticmethod
    def none() -> Margins:
        """No margins: the paper's planner."""
        return Margins(0.0, 0.0, 0.0, 1)

    @property
    def is_none(self) -> bool:
        return self == Margins.none()

    def scaled(self, factor: float) -> Margins:
        """The friction, force and k margins times ``factor`` (the transfer poses kept).

        >>> Margins(0.2, 0.1, 0.04, 3).scaled(0.5)
        Margins(friction=0.1, force=0.05, k=0.02, transfer_poses=3)
        """
        return Margins(
            self.friction * factor, self.force * factor, self.k * factor, self.transfer_poses
        )

    def fallbacks(self) -> tuple[Margins, ...]:
        """The margins a stage tries in turn: these, half of them, none (duplicates dropped).

        >>> [m.friction for m in Margins(0.2, 0.2, 0.02, 3).fallbacks()]
        [0.2, 0.1, 0.0]
        >>> Margins.none().fallbacks() == (Margins.none(),)
        True
        """
        out: list[Margins] = []
        for m in (self, self.scaled(0.5), Margins.none()):
            if m not in out:
                out.append(m)
        return tuple(out)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "friction": self.friction,
            "force": self.force,
            "k": self.k,
            "transfer_poses": self.transfer_poses,
        }


MARGIN_RANGES: dict[str, tuple[type, float, bool, float, bool]] = {
    "friction": (float, 0.0, True, 1.0, False),
    "force": (float, 0.0, True, 1.0, False),
    "k": (float, 0.0, True, 1.0, True),
    "transfer_poses": (int, 1, True, 16, True),
}
"""``key: (type, low, low inclusive, high, high inclusive)`` of each :class:`Margins` field."""


def parse_margins(text: str, base: Margins | None = None) -> Margins:
    """Margins from the command line's ``--margin`` text.

    ``X`` sets the friction and force margins to ``X`` (the others as in ``base``); ``0`` or
    ``none`` is the paper's planner (:meth:`Margins.none`); ``friction=0.2,force=0.1,k=0.05,
    transfer_poses=3`` sets the fields named (the others as in ``base``, default
    :class:`Margins`).

    >>> parse_margins("0.1")
    Margins(friction=0.1, force=0.1, k=0.02, transfer_poses=3)
    >>> parse_margins("k=0.05,transfer_poses=1", Margins.none())
    Margins(friction=0.0, force=0.0, k=0.05, transfer_poses=1)
    >>> parse_margins("none") == parse_margins("0") == Margins.none()
    True

    Raises:
        ValueError: naming the part of ``text`` that is wrong and what is allowed.
    """
    base = Margins() if base is None else base
    t = text.strip()
    if t.lower() == "none":
        return Margins.none()
    if "=" not in t:
        v = _margin_value("friction", t)
        if v == 0.0:
            return Margins.none()
        return replace(base, friction=v, force=_margin_value("force", t))
    values: dict[str, Any] = {}
    for part in t.split(","):
        key, eq, val = part.partition("=")
        key = key.strip()
        if not eq or key not in MARGIN_RANGES:
            raise ValueError(
                f"{part.strip()!r}: expected KEY=VALUE with KEY one of {sorted(MARGIN_RANGES)}"
            )
        if key in values:
            raise ValueError(f"{key} is given twice")
        values[key] = _margin_value(key, val.strip())
    return replace(base, **values)


def _margin_value(key: str, text: str) -> float | int:
    typ, low, low_in, high, high_in = MARGIN_RANGES[key]
    try:
        v: float | int = int(text) if typ is int else float(text)
    except ValueError:
        what = "an integer" if typ is int else "a number"
        raise ValueError(f"{key} must be {what}, got {text!r}") from None
    ok_low = v >= low if low_in else v > low
    ok_high = v <= high if high_in else v < high
    if not (ok_low and ok_high and v == v):
        lo, hi = ("[" if low_in else "("), ("]" if high_in else ")")
        raise ValueError(f"{key} must be in {lo}{low:g}, {high:g}{hi}, got {text}")
    return v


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
        margin: the robustness margins of the force programs (:class:`Margins`).
    """

    poses_per_state: int = 5
    surface_discretization: int = 12
    random_seed: int = 0
    time_limit_s: float = 600.0
    contact_tolerance: float = 1e-3
    prehensile: bool = True
    margin: Margins = field(default_factory=Margins)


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
