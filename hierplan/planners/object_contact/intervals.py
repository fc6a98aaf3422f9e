"""Free intervals: the parts of each obstacle edge that no other obstacle covers (paper IV-A).

Containment compares features, not places, so the object-contact planner refines contact states
by where their contacts lie (:mod:`hierplan.planners.object_contact.pieces`): the contact point
of a PC on an obstacle edge stays on that edge and cannot cross a part of it covered by another
obstacle (the block on the table top). This file computes those parts: each obstacle edge is
split into its *free intervals* (:func:`free_intervals`), and the obstacle vertices another
obstacle covers are listed alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hierplan.contacts import PrincipalContact
from hierplan.geometry import ConvexPolygon
from hierplan.scenario import Scenario


@dataclass(frozen=True)
class FreeIntervals:
    """The parts of each obstacle edge that no other obstacle covers.

    Attributes:
        by_edge: ``(obstacle, edge index) -> ((lo, hi), ...)``, metres along the edge from its
            first vertex, in increasing order.
        lengths: ``(obstacle, edge index) -> edge length``.
        tol: the contact tolerance used.
    """

    by_edge: dict[tuple[str, int], tuple[tuple[float, float], ...]]
    lengths: dict[tuple[str, int], float]
    tol: float
    covered_vertices: frozenset[tuple[str, int]] = frozenset()
    """``(obstacle, vertex index)`` of the vertices another obstacle covers."""

    def touchable(self, pc: PrincipalContact) -> bool:
        """Whether ``pc``'s obstacle feature has a part no other obstacle covers.

        A single-PC state on a feature without one cannot be valid: touching there touches the
        covering obstacle too.
        """
        if pc.fixed.is_edge:
            return bool(self.of(pc.obstacle, pc.fixed.index))
        return (pc.obstacle, pc.fixed.index) not in self.covered_vertices

    def of(self, obstacle: str, edge: int) -> tuple[tuple[float, float], ...]:
        return self.by_edge[(obstacle, edge)]

    def index_at(self, obstacle: str, edge: int, t: np.ndarray) -> np.ndarray:
        """Index of the free interval holding each contact parameter ``t`` (-1 if none)."""
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, -1)
        for k, (lo, hi) in enumerate(self.of(obstacle, edge)):
            out[(t >= lo - self.tol) & (t <= hi + self.tol) & (out < 0)] = k
        return out

    def ends_at_vertex(self, obstacle: str, edge: int, k: int, at_start: bool) -> bool:
        """Whether free interval ``k`` of the edge reaches its first (or last) vertex."""
        lo, hi = self.of(obstacle, edge)[k]
        if at_start:
            return lo <= self.tol
        return hi >= self.lengths[(obstacle, edge)] - self.tol


def _covered_interval(
    a: np.ndarray, b: np.ndarray, other: ConvexPolygon, tol: float
) -> tuple[float, float] | None:
    """The parameters ``t`` in ``[0, 1]`` where ``a + t (b - a)`` is within ``tol`` of ``other``.

    Clips the segment against the half-planes of ``other`` pushed out by ``tol``.
    """
    lo, hi = 0.0, 1.0
    d = b - a
    for n, q in zip(other.normals, other.vertices, strict=True):
        alpha = float(n @ (a - q)) - tol
        beta = float(n @ d)
        if abs(beta) < 1e-15:
            if alpha > 0:
                return None
            continue
        t = -alpha / beta
        if beta > 0:
            hi = min(hi, t)
        else:
            lo = max(lo, t)
        if lo > hi:
            return None
    return lo, hi


def free_intervals(scenario: Scenario) -> FreeIntervals:
    """Splits every obstacle edge into the intervals no other obstacle covers.

    A point of an edge is covered when it lies within the contact tolerance of another obstacle
    (the block standing on the table covers part of the table top). Intervals no longer than
    twice the validity margin (where no contact fits) are dropped. Vertices are covered alike.
    """
    tol = scenario.planner.contact_tolerance
    min_len = 4.0 * tol
    by_edge: dict[tuple[str, int], tuple[tuple[float, float], ...]] = {}
    lengths: dict[tuple[str, int], float] = {}
    for o in scenario.obstacles:
        P = o.polygon
        for j in range(P.n):
            a, b = P.vertices[j], P.vertices[(j + 1) % P.n]
            L = float(P.edge_lengths[j])
            cuts = []
            for other in scenario.obstacles:
                if other.name == o.name:
                    continue
                c = _covered_interval(a, b, other.polygon, tol)
                if c is not None:
                    cuts.append((c[0] * L, c[1] * L))
            free = [(0.0, L)]
            for c0, c1 in sorted(cuts):
                nxt = []
                for lo, hi in free:
                    if c1 <= lo or c0 >= hi:
                        nxt.append((lo, hi))
                        continue
                    if c0 > lo:
                        nxt.append((lo, c0))
                    if c1 < hi:
                        nxt.append((c1, hi))
                free = nxt
            by_edge[(o.name, j)] = tuple((lo, hi) for lo, hi in free if hi - lo > min_len)
            lengths[(o.name, j)] = L
    covered = frozenset(
        (o.name, j)
        for o in scenario.obstacles
        for j, q in enumerate(o.polygon.vertices)
        if any(
            other.name != o.name and _covered_interval(q, q, other.polygon, tol) is not None
            for other in scenario.obstacles
        )
    )
    return FreeIntervals(by_edge, lengths, tol, covered)
