"""The validity test of contact states, and sampling poses in them (paper IV-A).

:class:`ValidityChecker` shows a state valid by sampling (the empty state and single-PC states)
or by solving the program with IPOPT from a few starting points ``p0`` (the average of one
satisfying pose per PC, as in the paper: :func:`circular_mean_pose`); every witness is confirmed
by :func:`~hierplan.programs.geometric_validity.realization.realizes`. The outcome of a test is a
:class:`ValidityResult`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hierplan.collision import CollisionWorld
from hierplan.contacts import ContactState, is_normalized, state_key
from hierplan.geometry import Pose, wrap_angle
from hierplan.programs.geometric_validity.ipopt import solve_geometric_validity
from hierplan.programs.geometric_validity.program import (
    build_geometric_validity_program,
    fixed_orientation,
)
from hierplan.programs.geometric_validity.realization import realizes
from hierplan.programs.geometric_validity.sampling import (
    sample_free_pose,
    sample_pc_pose,
    sample_single_pc_state,
)
from hierplan.scenario import Scenario

ACCEPT_ATTEMPTS_FACTOR = 6
"""How many times more attempts :meth:`ValidityChecker.sample_poses` makes when only the poses
an ``accept`` test passes count."""


@dataclass
class ValidityResult:
    """Outcome of a validity test.

    Attributes:
        valid: whether a witness pose was found and independently confirmed.
        pose: the witness (``None`` if not valid).
        programs_solved: IPOPT solves spent.
        reason: why not valid (empty when valid).
    """

    valid: bool
    pose: Pose | None
    programs_solved: int = 0
    reason: str = ""


def circular_mean_pose(poses: list[Pose]) -> Pose:
    """Average of poses with the angle averaged on the circle (the paper's ``p0``)."""
    P = np.asarray(poses, dtype=float)
    th = math.atan2(float(np.mean(np.sin(P[:, 2]))), float(np.mean(np.cos(P[:, 2]))))
    return np.array([float(np.mean(P[:, 0])), float(np.mean(P[:, 1])), th])


class ValidityChecker:
    """Tests contact states for geometric validity and samples poses in them.

    Args:
        scenario: the scenario.
        world: its collision world (built if omitted).
        restarts: IPOPT restarts per multi-PC state (each from a new ``p0``).
    """

    def __init__(
        self, scenario: Scenario, world: CollisionWorld | None = None, restarts: int = 4
    ) -> None:
        self.scenario = scenario
        self.world = world or CollisionWorld.from_scenario(scenario)
        self.restarts = restarts
        self.programs_solved = 0

    def _nearby(self, state: ContactState, p0: Pose) -> list[str]:
        r = self.scenario.object.polygon.radius
        out = []
        for o in self.scenario.obstacles:
            V = o.polygon.vertices
            d = np.max(np.maximum(V.min(axis=0) - p0[:2], p0[:2] - V.max(axis=0)).clip(0))
            if d <= 3 * r or any(pc.obstacle == o.name for pc in state):
                out.append(o.name)
        return out

    def p0_for(self, state: ContactState, rng: np.random.Generator) -> Pose | None:
        """The paper's ``p0``: the circular mean of one satisfying pose per PC."""
        poses = []
        for pc in state_key(state):
            X = sample_single_pc_state(self.scenario, self.world, pc, rng, attempts=20)
            if X is None:
                X = sample_pc_pose(self.scenario, pc, rng)
            if X is None:
                return None
            poses.append(X)
        return circular_mean_pose(poses)

    def solve_from(self, state: ContactState, p0: Pose, X_init: Pose | None = None) -> Pose | None:
        """One IPOPT solve towards ``p0``; the pose only if :func:`realizes` confirms it."""
        try:
            handle = build_geometric_validity_program(
                self.scenario, state, p0, self._nearby(state, p0)
            )
        except ValueError:  # not realisable for a combinatorial reason: nothing to solve
            return None
        X, _ = solve_geometric_validity(handle, self.scenario, p0 if X_init is None else X_init)
        self.programs_solved += 1
        if X is None:
            return None
        X = np.array([X[0], X[1], float(wrap_angle(X[2]))])
        return X if realizes(self.scenario, self.world, state, X) else None

    def check(self, state: ContactState, rng: np.random.Generator) -> ValidityResult:
        """Whether ``state`` is valid, with a witness pose."""
        sc = self.scenario
        start = self.programs_solved
        if not is_normalized(state, sc.object.polygon, sc.obstacle_polygons):
            return ValidityResult(False, None, 0, "two PCs on one obstacle or a PC inside another")
        try:
            fixed_orientation(sc, state, 0.0)
        except ValueError as exc:
            return ValidityResult(False, None, 0, str(exc))
        if not state:
            X = sample_free_pose(sc, self.world, rng)
            return ValidityResult(
                X is not None, X, 0, "" if X is not None else "no free pose sampled"
            )
        if len(state) == 1:
            (pc,) = state
            X = sample_single_pc_state(sc, self.world, pc, rng)
            if X is not None:
                return ValidityResult(True, X, 0)
        for _ in range(self.restarts):
            p0 = self.p0_for(state, rng)
            if p0 is None:
                break
            X = self.solve_from(state, p0)
            if X is not None:
                return ValidityResult(True, X, self.programs_solved - start)
        return ValidityResult(
            False, None, self.programs_solved - start, f"no pose found in {self.restarts} restarts"
        )

    def sample_poses(
        self,
        state: ContactState,
        k: int,
        rng: np.random.Generator,
        attempts_per_pose: int = 4,
        accept: Callable[[Pose], bool] | None = None,
    ) -> list[Pose]:
        """Up to ``k`` distinct poses realising ``state`` (sampling; IPOPT for multi-PC states).

        With ``accept``, only poses it accepts count, and the attempts are
        :data:`ACCEPT_ATTEMPTS_FACTOR` times as many (a piece of a state is a part of it).
        """
        sc = self.scenario
        out: list[Pose] = []
        budget = k * attempts_per_pose * (1 if accept is None else ACCEPT_ATTEMPTS_FACTOR)
        while len(out) < k and budget > 0:
            budget -= 1
            if not state:
                X = sample_free_pose(sc, self.world, rng)
            elif len(state) == 1:
                X = sample_single_pc_state(sc, self.world, next(iter(state)), rng)
            else:
                p0 = self.p0_for(state, rng)
                X = None if p0 is None else self.solve_from(state, p0)
            if X is None or (accept is not None and not accept(X)):
                continue
            if all(np.linalg.norm(X - Y) > 1e-6 for Y in out):
                out.append(X)
        return out
