"""Perturbed worlds for robustness studies: the plant differs from the controller's model.

:func:`perturb` draws, from ``numpy.random.default_rng(seed)`` in a fixed order:

1. every obstacle's friction coefficient times ``U(1 - friction, 1 + friction)``, one factor
   per obstacle, in scenario order, then the robot's (finger-object) coefficient the same way;
2. the object's mass times ``U(1 - mass, 1 + mass)`` (its inertia, a uniform lamina's, scales
   with it);
3. the start pose offset ``U(-position, position)`` in x and in y and ``U(-angle, angle)`` in
   theta.

The offset start may overlap an obstacle (a box on a table turned by 1 degree sinks a corner into
it). It is then pushed out: moved against the normal of its deepest penetration by that depth
plus ``clearance``, until it overlaps nothing (for a box on a table that is straight up; a box
against a wall is pushed away from the wall). The object starts free and settles in the plant.

The same scenario, seed and ranges give the same :class:`Perturbation`. The geometry is never
changed, so the world suits ``simulate(..., world=p.world, X_WO_start=p.X_WO_start)``
(:func:`hierplan.execution.simulate.simulate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hierplan.collision import CollisionWorld
from hierplan.scenario import Scenario

MAX_PUSHES = 20
"""Pushes out of penetration tried before :func:`perturb` gives up (``RuntimeError``)."""


@dataclass(frozen=True)
class PerturbationRanges:
    """How far a perturbed world may be from the model (every draw uniform).

    Attributes:
        friction: relative range of each friction coefficient (0.3: up to +-30 %).
        mass: relative range of the mass (0.2: up to +-20 %).
        position: range of the start position in x and in y (m).
        angle: range of the start angle (rad).
        clearance: gap left after pushing the start out of an obstacle (m).
    """

    friction: float = 0.30
    mass: float = 0.20
    position: float = 0.002
    angle: float = math.radians(1.0)
    clearance: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("friction", "mass"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {value!r}")
        for name in ("position", "angle", "clearance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")

    def to_dict(self) -> dict[str, float]:
        return {
            "friction": self.friction,
            "mass": self.mass,
            "position": self.position,
            "angle": self.angle,
            "clearance": self.clearance,
        }


@dataclass(frozen=True)
class Perturbation:
    """One perturbed world.

    Attributes:
        seed: the seed it was drawn with.
        ranges: the ranges it was drawn from.
        friction_scales: ``(obstacle name, factor)`` per obstacle, in scenario order.
        robot_friction_scale: factor of the finger-object coefficient.
        mass_scale: factor of the mass (and the inertia).
        offset: the drawn start offset ``(dx, dy, dtheta)``.
        pushed_out: distance (m) the offset start was pushed out of obstacles (0 when free).
        X_WO_start: the object's start pose in the perturbed world.
        world: the perturbed scenario (same geometry, other frictions and mass).
    """

    seed: int
    ranges: PerturbationRanges
    friction_scales: tuple[tuple[str, float], ...]
    robot_friction_scale: float
    mass_scale: float
    offset: tuple[float, float, float]
    pushed_out: float
    X_WO_start: np.ndarray = field(repr=False)
    world: Scenario = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON values of the draw (no world)."""
        return {
            "seed": self.seed,
            "ranges": self.ranges.to_dict(),
            "friction_scales": dict(self.friction_scales),
            "robot_friction_scale": self.robot_friction_scale,
            "mass_scale": self.mass_scale,
            "offset": list(self.offset),
            "pushed_out_m": self.pushed_out,
            "start": [float(v) for v in self.X_WO_start],
        }


def perturb(
    scenario: Scenario, seed: int, ranges: PerturbationRanges | None = None
) -> Perturbation:
    """The perturbed world number ``seed`` of ``scenario`` (see the module docstring).

    Raises:
        ValueError: for a negative seed.
        RuntimeError: when the start cannot be pushed free in :data:`MAX_PUSHES` pushes.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"the seed must be an integer >= 0, got {seed!r}")
    r = ranges or PerturbationRanges()
    rng = np.random.default_rng(seed)
    scales = rng.uniform(1.0 - r.friction, 1.0 + r.friction, len(scenario.obstacles) + 1)
    mass_scale = float(rng.uniform(1.0 - r.mass, 1.0 + r.mass))
    dx, dy = (float(v) for v in rng.uniform(-r.position, r.position, 2))
    dth = float(rng.uniform(-r.angle, r.angle))
    obstacles = tuple(
        replace(o, friction=o.friction * float(s))
        for o, s in zip(scenario.obstacles, scales, strict=False)
    )
    world = replace(
        scenario,
        obstacles=obstacles,
        robot=replace(scenario.robot, friction=scenario.robot.friction * float(scales[-1])),
        object=replace(scenario.object, mass=scenario.object.mass * mass_scale),
    )
    X, pushed = push_out(scenario, scenario.X_WO_start + np.array([dx, dy, dth]), r.clearance)
    return Perturbation(
        seed=seed,
        ranges=r,
        friction_scales=tuple(
            (o.name, float(s)) for o, s in zip(scenario.obstacles, scales, strict=False)
        ),
        robot_friction_scale=float(scales[-1]),
        mass_scale=mass_scale,
        offset=(dx, dy, dth),
        pushed_out=pushed,
        X_WO_start=X,
        world=world,
    )


def push_out(scenario: Scenario, X_WO: np.ndarray, clearance: float) -> tuple[np.ndarray, float]:
    """``X_WO`` moved out of every obstacle it overlaps, and the distance moved.

    Each push moves the pose against the normal of its deepest penetration by that depth plus
    ``clearance``; the angle is kept.

    Raises:
        RuntimeError: when :data:`MAX_PUSHES` pushes leave it overlapping.
    """
    world = CollisionWorld.from_scenario(scenario)
    X = np.array(X_WO, dtype=float)
    moved = 0.0
    for _ in range(MAX_PUSHES):
        hits = [p for p in world.penetrations(X) if p.depth > 0.0]
        if not hits:
            return X, moved
        deepest = max(hits, key=lambda p: p.depth)
        step = deepest.depth + clearance
        X[:2] -= step * np.asarray(deepest.normal_W, dtype=float)
        moved += step
    raise RuntimeError(
        f"{scenario.name}: the perturbed start still overlaps an obstacle after {MAX_PUSHES} pushes"
    )
