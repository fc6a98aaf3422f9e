"""The robot contact graph's nodes and edges: transits and transfers (paper IV-C, Fig. 2-3).

Nodes
    The accessible, stabilisable RCSs of each pose, every ordered arrangement of each
    stabilisable finger set.

Edges
    *Transit* ``(j, C) <-> (j, D)``: for every finger ``c_i = d_i`` or one of them is ``None``
    (paper IV-C), and the union state (``c_i`` where set, else ``d_i``) puts no two fingers on one
    point. The union is a superset of both ends, hence stabilisable, so the transit can be executed
    by first placing the new fingers and then lifting the old ones.
    *Transfer* ``(j, C) -> (j + 1, C)`` (Fig. 3): both ends are nodes and the transfer test of
    the motion passes (:func:`~hierplan.planners.robot_contact.feasibility.transfer_feasible`).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import networkx as nx

from hierplan.planners.robot_contact.discretization import Fingers, FingerSet
from hierplan.planners.robot_contact.feasibility import (
    Context,
    PoseData,
    Transfer,
    transfer_feasible,
)


def arrangements(fs: FingerSet, n: int) -> Iterable[Fingers]:
    """Every ordered finger tuple of length ``n`` whose contacts are exactly ``fs``."""
    for slots in itertools.permutations(range(n), len(fs)):
        c: list[int | None] = [None] * n
        for slot, p in zip(slots, fs, strict=True):
            c[slot] = p
        yield tuple(c)


def _transit_pairs(
    nodes: Iterable[Fingers], present: set[Fingers]
) -> list[tuple[Fingers, Fingers]]:
    """Every directed transit ``(c, d)`` among ``present``, each exactly once.

    A transit's union ``u`` (``c_i`` where set, else ``d_i``) is itself a node, and ``c, d`` are
    obtained from ``u`` by giving each of its fingers to both ends, to ``c`` only or to ``d``
    only; so enumerating ``3^k - 1`` splits of every node ``u`` with ``k`` fingers yields every
    transit once, with no shared point by construction.
    """
    if _all_len(present, 2):
        return _transit_pairs_2(nodes, present)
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


def _transit_pairs_2(
    nodes: Iterable[Fingers], present: set[Fingers]
) -> list[tuple[Fingers, Fingers]]:
    """:func:`_transit_pairs` for two fingers, unrolled (same pairs, same rule)."""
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


def add_pose_nodes(G: nx.DiGraph, pd: PoseData, n: int, counts: dict[str, int]) -> None:
    """Adds the pose's nodes and its transit edges (both directions)."""
    nodes: list[Fingers] = []
    for fs, ok in pd.stable.items():
        if ok:
            nodes.extend(arrangements(fs, n))
    j = pd.index
    G.add_nodes_from(((j, c) for c in nodes), pose_index=j)
    pairs = _transit_pairs(nodes, set(nodes))
    counts["transit"] += len(pairs) // 2
    G.add_edges_from((((j, c), (j, d)) for c, d in pairs), kind="transit")


def add_transfer_edges(
    ctx: Context,
    G: nx.DiGraph,
    tr: Transfer,
    a: PoseData,
    b: PoseData,
    n: int,
    counts: dict[str, int],
) -> None:
    common = sorted(
        (fs for fs, ok in a.stable.items() if ok and b.stable.get(fs, False)),
        key=lambda fs: (len(fs), fs),
    )
    edges = []
    for fs in common:
        if transfer_feasible(ctx, tr, a, fs):
            edges.extend(((a.index, c), (b.index, c)) for c in arrangements(fs, n))
    counts["transfer"] += len(edges)
    G.add_edges_from(edges, kind="transfer", motion=tr.index)
