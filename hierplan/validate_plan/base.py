"""The validator's state and the contact geometry every check reads at a pose.

:class:`ValidatorBase` holds the scenario's numbers (object polygon and radius, obstacles, friction
coefficients, ``max_force``, weight), the tolerances and the report being filled, and the helpers
the contact, force and sequence checks share: the penetration depth at poses (counting samples),
finger points at ``(edge, s)``, the environment point contacts found from the geometry alone with
their contact normals (paper eq. 1's contact frames), and the velocity of an object point along a
transfer (paper eq. 3's motion ``[dx, dy, dtheta]``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hierplan.plan_file import FingerContact, Plan, PlanStep
from hierplan.scenario import Scenario
from hierplan.validate_plan.geometry import (
    boundary_distance,
    outward_normals,
    penetration_depths,
    perp,
    place,
    place_many,
    point_segment_distance,
    polygon_distance,
)
from hierplan.validate_plan.report import Tolerances, ValidationReport


@dataclass(frozen=True)
class _EnvPoint:
    """An environment point contact found from the geometry."""

    obstacle: str
    p_W: np.ndarray
    normals: tuple[np.ndarray, ...]


class ValidatorBase:
    """The state of one validation (scenario, plan, tolerances, report) and what the checks
    read off the geometry at a pose: penetration depth, finger points, environment contacts
    and their normals, and point velocities along a transfer."""

    def __init__(self, scenario: Scenario, plan: Plan, tol: Tolerances) -> None:
        self.s = scenario
        self.plan = plan
        self.tol = tol
        self.ctol = scenario.planner.contact_tolerance if tol.contact is None else tol.contact
        self.V_O = np.array(scenario.object.polygon.vertices, dtype=float)
        self.radius = float(np.max(np.linalg.norm(self.V_O, axis=1)))
        self.obstacles = {
            o.name: np.array(o.polygon.vertices, dtype=float) for o in scenario.obstacles
        }
        self.mu_env = {o.name: float(o.friction) for o in scenario.obstacles}
        self.mu_f = float(scenario.robot.friction)
        self.fmax = float(scenario.robot.max_force)
        self.weight = float(scenario.object.mass * scenario.gravity)
        self.report = ValidationReport(steps=len(plan.steps))

    # ---------------------------------------------------------------- helpers
    def bad(self, i: int | None, check: str, msg: str) -> None:
        self.report.add(i, check, msg)

    def depth(self, Xs: np.ndarray) -> tuple[float, str]:
        Vs = place_many(np.atleast_2d(np.asarray(Xs, dtype=float)), self.V_O)
        self.report.samples += len(Vs)
        worst, name = 0.0, ""
        for oname, Q in self.obstacles.items():
            d = float(penetration_depths(Vs, Q).max())
            if d > worst:
                worst, name = d, oname
        self.report.max_penetration = max(self.report.max_penetration, worst)
        return worst, name

    def edge_geometry(self, X: Sequence[float], edge: int) -> tuple[np.ndarray, np.ndarray]:
        V = place(X, self.V_O)
        return V[edge], V[(edge + 1) % len(V)]

    def finger_point(self, X: Sequence[float], f: FingerContact) -> np.ndarray:
        a, b = self.edge_geometry(X, f.edge)
        return a + (b - a) * (f.s / float(np.linalg.norm(b - a)))

    def env_normals(
        self, X: Sequence[float], obstacle: str, p: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Contact normals (into the object) at a point where the object touches ``obstacle``."""
        Q = self.obstacles[obstacle]
        NQ = outward_normals(Q)
        Qn = np.roll(Q, -1, axis=0)
        for j in range(len(Q)):
            if (
                point_segment_distance(p, Q[j], Qn[j]) <= self.ctol
                and np.linalg.norm(p - Q[j]) > self.ctol
                and np.linalg.norm(p - Qn[j]) > self.ctol
            ):
                return (NQ[j],)
        V = place(X, self.V_O)
        NV = outward_normals(V)
        Vn = np.roll(V, -1, axis=0)
        for i in range(len(V)):
            if (
                point_segment_distance(p, V[i], Vn[i]) <= self.ctol
                and np.linalg.norm(p - V[i]) > self.ctol
                and np.linalg.norm(p - Vn[i]) > self.ctol
            ):
                return (-NV[i],)
        # vertex-vertex: both obstacle edges at the obstacle vertex
        j = int(np.argmin(np.linalg.norm(Q - p, axis=1)))
        return (NQ[(j - 1) % len(Q)], NQ[j])

    def env_points(self, X: Sequence[float]) -> list[_EnvPoint]:
        """Every environment point contact at pose ``X``, from the geometry alone."""
        V = place(X, self.V_O)
        NV = outward_normals(V)
        Vn = np.roll(V, -1, axis=0)
        out: list[_EnvPoint] = []
        for name, Q in self.obstacles.items():
            if polygon_distance(V, Q) > self.ctol:
                continue
            for v in V:
                if boundary_distance(v, Q) <= self.ctol:
                    out.append(_EnvPoint(name, v, self.env_normals(X, name, v)))
            for q in Q:
                for i in range(len(V)):
                    if (
                        point_segment_distance(q, V[i], Vn[i]) <= self.ctol
                        and np.linalg.norm(q - V[i]) > self.ctol
                        and np.linalg.norm(q - Vn[i]) > self.ctol
                    ):
                        out.append(_EnvPoint(name, q, (-NV[i],)))
        return out

    def velocity(self, step: PlanStep, X0: Sequence[float], p: np.ndarray) -> np.ndarray:
        """Velocity of the object point at ``p`` along the transfer (per unit of motion)."""
        m = step.motion
        X1 = np.asarray(step.X_WO)
        if m.type == "rotation":
            w = math.copysign(1.0, X1[2] - X0[2])
            return w * perp(p - np.asarray(m.pivot_W))
        d = X1 - np.asarray(X0)
        if m.type == "translation":
            return d[:2] / max(float(np.linalg.norm(d[:2])), 1e-300)
        return d[:2] + d[2] * perp(p - np.asarray(X0[:2]))
