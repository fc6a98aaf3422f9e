"""Pieces: contact states split by the free intervals of their obstacle edges (paper IV-A).

Containment compares features, not places: ``(table, e0, e2)`` (standing on the table top)
contains ``(table, v1, v2)`` (a corner on the table's far end) wherever the box stands, so on
the state graph alone the box could "tip over the far end of the table" from a start on the
other side of an obstacle standing on the table. The search therefore runs on a refinement, the
*piece graph*: the contact point of a PC on an obstacle edge stays on that edge, and cannot
cross a part of it covered by another obstacle (the block on the table top), so a PC on an edge
is split by the edge's *free intervals*
(:func:`~hierplan.planners.object_contact.intervals.free_intervals`), and a PC on a vertex of
an edge is adjacent only to the intervals that end at that vertex (:func:`piece_contains`).
Each piece has its own witness. The state-level OCG stays the paper's; the path is the sequence
of states of the best piece path. Other disconnections of a state's poses (a narrow passage
that blocks a rotation, a free space in two parts) are not detected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hierplan.contacts import ContactState, PrincipalContact, pc_contains, state_contains, state_key
from hierplan.planners.object_contact.candidates import rotate
from hierplan.planners.object_contact.intervals import FreeIntervals
from hierplan.scenario import Scenario


def state_order_key(state: ContactState) -> tuple:
    """A total order of states that does not depend on hashing: fewer PCs first."""
    return (len(state), state_key(state))


@dataclass(frozen=True)
class Piece:
    """A contact state restricted to one free interval per PC on a split obstacle edge.

    Attributes:
        state: the contact state.
        intervals: aligned with ``state_key(state)``: the free-interval index of each PC whose
            obstacle edge has more than one free interval, ``None`` for the others.
    """

    state: ContactState
    intervals: tuple[int | None, ...] = ()

    def __str__(self) -> str:
        if not self.state:
            return "free"
        parts = []
        for pc, k in zip(state_key(self.state), self.intervals, strict=True):
            parts.append(str(pc) if k is None else f"{pc}#{k}")
        return "{" + ", ".join(parts) + "}"

    def sort_key(self) -> tuple:
        return (*state_order_key(self.state), tuple(-1 if k is None else k for k in self.intervals))


def _contact_parameter(scenario: Scenario, pc: PrincipalContact, X: np.ndarray) -> np.ndarray:
    """Where ``pc``'s contact lies along its obstacle edge at poses ``X`` (m from the edge start).

    For an object vertex, its projection on the edge; for an object edge, the middle of its
    overlap with the obstacle edge.
    """
    X = np.atleast_2d(X)
    poly = scenario.object.polygon
    obs = scenario.obstacle(pc.obstacle).polygon
    j = pc.fixed.index
    a = obs.vertices[j]
    u = obs.edge_vectors[j] / obs.edge_lengths[j]

    def world(i: int) -> np.ndarray:
        return X[:, :2] + rotate(X[:, 2], poly.vertices[i])

    if pc.object.is_vertex:
        return (world(pc.object.index) - a) @ u
    i0, i1 = poly.edge_endpoints(pc.object.index)
    t0, t1 = (world(i0) - a) @ u, (world(i1) - a) @ u
    L = float(obs.edge_lengths[j])
    lo = np.clip(np.minimum(t0, t1), 0.0, L)
    hi = np.clip(np.maximum(t0, t1), 0.0, L)
    return 0.5 * (lo + hi)


def is_split(free: FreeIntervals, pc: PrincipalContact) -> bool:
    return pc.fixed.is_edge and len(free.of(pc.obstacle, pc.fixed.index)) > 1


def pieces_at(
    scenario: Scenario, free: FreeIntervals, state: ContactState, X: np.ndarray
) -> list[Piece | None]:
    """The piece of ``state`` each pose ``X[k]`` lies in (``None`` if a contact is covered)."""
    X = np.atleast_2d(X)
    cols = []
    for pc in state_key(state):
        if is_split(free, pc):
            t = _contact_parameter(scenario, pc, X)
            cols.append(free.index_at(pc.obstacle, pc.fixed.index, t))
        else:
            cols.append(np.full(len(X), -2))
    out: list[Piece | None] = []
    for k in range(len(X)):
        ids = [int(c[k]) for c in cols]
        if any(i == -1 for i in ids):
            out.append(None)
        else:
            out.append(Piece(state, tuple(None if i == -2 else i for i in ids)))
    return out


def piece_contains(p1: Piece, p2: Piece, scenario: Scenario, free: FreeIntervals) -> bool:
    """Whether piece ``p1`` contains piece ``p2``.

    True iff ``p1.state`` contains ``p2.state`` and the contacts can pass from one to the other
    without crossing a covered part of an edge: a PC kept, or replaced by one on the same
    obstacle edge, stays in its free interval; a PC on an edge replaced by one on a vertex of
    that edge needs its free interval to reach that vertex.
    """
    poly = scenario.object.polygon
    polys = scenario.obstacle_polygons
    s1, s2 = p1.state, p2.state
    if not state_contains(s1, s2, poly, polys):
        return False
    k1 = dict(zip(state_key(s1), p1.intervals, strict=True))
    for z2, i2 in zip(state_key(s2), p2.intervals, strict=True):
        if z2 in k1:
            if k1[z2] != i2:
                return False
            continue
        (z1,) = [z for z in s1 if pc_contains(z, z2, poly, polys)]
        if not z1.fixed.is_edge:
            continue
        i1 = k1[z1]
        if z2.fixed == z1.fixed:
            if i1 != i2:
                return False
            continue
        # z2 touches a vertex of z1's edge: z1's interval must reach it.
        edge = z1.fixed.index
        start = z2.fixed.index == polys[z1.obstacle].edge_endpoints(edge)[0]
        if not free.ends_at_vertex(z1.obstacle, edge, 0 if i1 is None else i1, start):
            return False
    return True


def contained_piece_pairs(
    ps: Sequence[Piece], qs: Sequence[Piece], scenario: Scenario, free: FreeIntervals
) -> list[tuple[Piece, Piece]]:
    """Every ``(p, q)`` of ``ps`` x ``qs`` (in that order) with :func:`piece_contains` true.

    ``ps`` are pieces of one valid (so normalized) state and ``qs`` of another. A PC of the
    second state on the same obstacle feature as a PC of the first (kept, or replaced on the
    same edge) must lie in the same free interval, so each ``p`` is compared only with the
    ``q`` whose intervals there match: a state on a table top split by ``n`` blocks has
    ``n + 1`` pieces, and testing every pair of two such states would cost ``(n + 1)^2``.
    """
    if not ps or not qs:
        return []
    k1, k2 = state_key(ps[0].state), state_key(qs[0].state)
    once = {z.obstacle for z in k1 if sum(w.obstacle == z.obstacle for w in k1) == 1}
    pos = [
        (i, j)
        for j, z2 in enumerate(k2)
        for i, z1 in enumerate(k1)
        if z1.obstacle in once and z1.obstacle == z2.obstacle and z1.fixed == z2.fixed
    ]
    by_key: dict[tuple, list[Piece]] = {}
    for q in qs:
        by_key.setdefault(tuple(q.intervals[j] for _, j in pos), []).append(q)
    return [
        (p, q)
        for p in ps
        for q in by_key.get(tuple(p.intervals[i] for i, _ in pos), ())
        if piece_contains(p, q, scenario, free)
    ]
