"""The transit edges of one pose of the robot contact graph, listed (paper IV-C).

A transit ``(j, C) <-> (j, D)`` joins two arrangements of one pose when for every finger
``c_i = d_i`` or one of them is ``None``, and the union state puts no two fingers on one point
(:mod:`~hierplan.planners.robot_contact.graph`). :func:`transit_pairs` lists them on labels for
any finger count; for two fingers :func:`transit_ids_2` (a loop) and :func:`transit_ids_2_array`
(numpy, for poses with many finger sets) list the same pairs, in the same order, on the node
numbers of :class:`~hierplan.planners.robot_contact.graph.RobotContactGraph`.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import numpy as np

from hierplan.planners.robot_contact.discretization import Fingers, FingerSet


def transit_pairs(nodes: Iterable[Fingers], present: set[Fingers]) -> list[tuple[Fingers, Fingers]]:
    """Every directed transit ``(c, d)`` among ``present``, each exactly once.

    A transit's union ``u`` (``c_i`` where set, else ``d_i``) is itself a node, and ``c, d`` are
    obtained from ``u`` by giving each of its fingers to both ends, to ``c`` only or to ``d``
    only; so enumerating ``3^k - 1`` splits of every node ``u`` with ``k`` fingers yields every
    transit once, with no shared point by construction.
    """
    if _all_len(present, 2):
        return transit_pairs_2(nodes, present)
    out = []
    splits: dict[int, list[tuple[int, ...]]] = {}
    for u in nodes:
        filled = [i for i, x in enumerate(u) if x is not None]
        k = len(filled)
        if k not in splits:
            splits[k] = [p for p in itertools.product((0, 1, 2), repeat=k) if any(p)]
        for pat in splits[k]:
            c, d = list(u), list(u)
            for slot, x in zip(filled, pat, strict=True):
                if x == 1:
                    d[slot] = None
                elif x == 2:
                    c[slot] = None
            tc, td = tuple(c), tuple(d)
            if tc in present and td in present:
                out.append((tc, td))
    return out


def _all_len(present: set[Fingers], n: int) -> bool:
    return bool(present) and len(next(iter(present))) == n


def transit_pairs_2(
    nodes: Iterable[Fingers], present: set[Fingers]
) -> list[tuple[Fingers, Fingers]]:
    """:func:`transit_pairs` for two fingers, unrolled (same pairs, same rule)."""
    out = []
    none = (None, None)
    has_none = none in present
    for u in nodes:
        a, b = u
        if a is None and b is None:
            continue
        if a is None or b is None:
            if has_none:
                out += ((u, none), (none, u))
            continue
        ua, ub = (a, None), (None, b)
        ha, hb = ua in present, ub in present
        if ha:
            out += ((u, ua), (ua, u))
        if hb:
            out += ((u, ub), (ub, u))
        if ha and hb:
            out += ((ua, ub), (ub, ua))
        if has_none:
            out += ((u, none), (none, u))
    return out


def transit_ids_2(blocks: dict[FingerSet, int]) -> list[int]:
    """:func:`transit_pairs_2` on node numbers: the pairs, flattened ``[c0, d0, c1, d1, ..]``.

    ``blocks`` maps each stabilisable finger set of a pose, in node order, to the number of
    its first arrangement: ``(a, None), (None, a)`` for ``(a,)``, ``(a, b), (b, a)`` for
    ``(a, b)``, so the sub-states of ``(a, b)`` are ``(a, None) = blocks[(a,)]`` and
    ``(None, b) = blocks[(b,)] + 1``.
    """
    out: list[int] = []
    none = blocks.get(())
    has_none = none is not None
    get = blocks.get
    for fs, s in blocks.items():
        k = len(fs)
        if k == 0:
            continue
        if k == 1:
            if has_none:
                out += (s, none, none, s, s + 1, none, none, s + 1)
            continue
        sa, sb = get((fs[0],)), get((fs[1],))
        # (a, b) at s: (a, None) = sa, (None, b) = sb + 1; (b, a) at s + 1: sb and sa + 1.
        for u, ua, ub in (
            (s, sa, None if sb is None else sb + 1),
            (s + 1, sb, None if sa is None else sa + 1),
        ):
            if ua is not None:
                out += (u, ua, ua, u)
            if ub is not None:
                out += (u, ub, ub, u)
            if ua is not None and ub is not None:
                out += (ua, ub, ub, ua)
            if has_none:
                out += (u, none, none, u)
    return out


VECTOR_BLOCKS = 200
"""Finger sets of a pose above which its transits are listed with numpy (same pairs)."""


def transit_ids_2_array(blocks: dict[FingerSet, int]) -> np.ndarray:
    """:func:`transit_ids_2` with numpy: the same pairs in the same order.

    Every block contributes a row of 32 slots, groups of four (two directed pairs) in the order
    the loop emits them, each group kept or dropped as the loop would; the kept groups, read
    row by row, are the loop's output.
    """
    if not blocks:
        return np.zeros(0, dtype=np.int64)
    sets = list(blocks)
    start = np.fromiter(blocks.values(), dtype=np.int64, count=len(sets))
    size = np.fromiter((len(fs) for fs in sets), dtype=np.int64, count=len(sets))
    top = max((p for fs in sets for p in fs), default=-1)
    single = np.full(top + 2, -1, dtype=np.int64)  # point -> first node of its 1-set
    for fs, s in blocks.items():
        if len(fs) == 1:
            single[fs[0]] = s
    none = blocks.get(())
    nn = -1 if none is None else none
    rows = np.full((len(sets), 8, 4), -1, dtype=np.int64)
    keep = np.zeros((len(sets), 8), dtype=bool)
    one = size == 1
    if none is not None:
        s1 = start[one]
        rows[one, 0] = np.stack([s1, np.full_like(s1, nn), np.full_like(s1, nn), s1], axis=1)
        rows[one, 1] = np.stack([s1 + 1, np.full_like(s1, nn), np.full_like(s1, nn), s1 + 1], 1)
        keep[one, :2] = True
    two = np.flatnonzero(size == 2)
    if len(two):
        a = np.array([sets[i][0] for i in two], dtype=np.int64)
        b = np.array([sets[i][1] for i in two], dtype=np.int64)
        sa, sb = single[a], single[b]
        s2 = start[two]
        for half, (u, ua, ub) in enumerate(
            ((s2, sa, np.where(sb >= 0, sb + 1, -1)), (s2 + 1, sb, np.where(sa >= 0, sa + 1, -1)))
        ):
            g = 4 * half
            rows[two, g] = np.stack([u, ua, ua, u], axis=1)
            rows[two, g + 1] = np.stack([u, ub, ub, u], axis=1)
            rows[two, g + 2] = np.stack([ua, ub, ub, ua], axis=1)
            rows[two, g + 3] = np.stack([u, np.full_like(u, nn), np.full_like(u, nn), u], axis=1)
            keep[two, g] = ua >= 0
            keep[two, g + 1] = ub >= 0
            keep[two, g + 2] = (ua >= 0) & (ub >= 0)
            keep[two, g + 3] = none is not None
    return rows[keep].reshape(-1)
