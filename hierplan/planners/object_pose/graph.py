"""The builder of the object-pose graph (OPG) along a contact-state path (paper IV-B, Fig. 8).

Given a path ``pi_oc = (S_0, ..., S_L)`` of object-contact states, :class:`OPGBuilder` builds a
layered directed graph whose nodes are object-pose states ``(p, S_i)`` (layer ``i``), layer by
layer:

1. **Sampling.** ``poses_per_state`` poses per layer that realise ``S_i`` and are collision-free,
   from :meth:`ValidityChecker.sample_poses` (seeded per layer); the start and goal poses are
   nodes of the first and last layer. Poses closer than :data:`DUPLICATE_TOL` merge.
2. **Transitions (Fig. 8, steps 2-3)** between consecutive layers, in both directions, by
   :class:`~hierplan.planners.object_pose.transitions.Transitions`. The new pose becomes a node
   of the other layer, connected to its origin; a directed edge always points from layer ``i``
   to ``i + 1`` so that every graph path follows ``pi_oc`` exactly. The build stops, with
   :attr:`OPGBuilder.blocked` set, when no pose of the next layer can be reached.
3. **Connections within a layer** (Fig. 8, steps 1 and 3) by contact-preserving motions after Ji
   and Xiao, each one or two pure primitives (extra waypoints are kept on the edge):

   * vertex-edge ``(v_i, e_j)``: rotate about the vertex, slide it along ``e_j``;
   * edge-vertex ``(e_i, v_j)``: rotate about the obstacle vertex, slide ``e_i`` over it;
   * edge-edge: translate along the edge;
   * two PCs with one degree of freedom (a family ``t(theta)`` solved in closed form): alternate
     a rotation about one contact with a slide along it, each step small enough that the other
     contact opens by at most :data:`ZIGZAG_GAP_FRACTION` of the contact tolerance;
   * the free state: prehensile straight-line moves, plus nodes pushed out along the tangents of
     the contacts that were just broken (so a box lifted in a narrow slot can leave it).

   Each node is connected to its ``neighbours`` nearest nodes of its layer (all of them with
   ``neighbours=None``), one-DOF families to their neighbours in ``theta``.

An edge into a node of a contact state at which the environment alone cannot hold the object
against gravity (the stabilisation QP, eqs. 1-2, without fingers:
:func:`~hierplan.planners.object_pose.support.support_costs`) costs
``unstable_pose_cost`` more (``UNSTABLE_POSE_COST_M``; 0 gives the pure pose metric) when
other nodes of its layer are held by the environment. The robot must hold the object at such a
pose, and a regrasp there (a transit) needs fingers that hold it alone, so paths that stop where
the object rests are preferred: on the shelf, the box is slid to where it still lies on the
board and then grasped, not pulled out until it hangs on the board's edge, where two fingers
cannot change their grip.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

from hierplan.contacts import FREE, ContactState, PrincipalContact, state_contains, state_key
from hierplan.geometry import Pose, rotate_pose_about, wrap_angle
from hierplan.planners.object_pose.checking import MotionChecker
from hierplan.planners.object_pose.pc_geometry import (
    family_pose,
    pc_centre,
    pc_gaps,
    pc_slide,
    state_centre,
    state_freedom,
    state_slide,
)
from hierplan.planners.object_pose.primitives import (
    Connection,
    Option,
    PoseNode,
    Primitive,
    motion_cost,
    prehensile_moves,
)
from hierplan.planners.object_pose.result import OPGCounts
from hierplan.planners.object_pose.transitions import Transitions
from hierplan.programs.geometric_validity import ValidityChecker
from hierplan.scenario import Scenario

DUPLICATE_TOL = 1e-7
"""Poses of one layer closer than this (pose metric, m) are one node."""

ZIGZAG_GAP_FRACTION = 0.5
"""Largest gap, in contact tolerances, a one-DOF family step may open at its other contact."""

ZIGZAG_MAX_STEPS = 60
"""Most rotation/slide pairs in one connection along a one-DOF family."""


@dataclass
class _NodeData:
    X: Pose
    layer: int
    kind: str
    origin_state: ContactState | None = None  # for free-layer nodes made by breaking
    origin_pose: Pose | None = None


EXTENSION_FRACTIONS = (1.0, 0.5, 0.25)
"""Free-state extensions go these fractions of the object's diameter from the pose where a
transition broke its contacts (each free one a node)."""

BRIDGES = 2

FREE_ALL_PAIRS = 150
"""A free-state layer of up to this many nodes connects every pair (lazily); a larger one its
:data:`FREE_NEIGHBOURS` nearest, bridged (the lazy search's cost grows with the edges)."""

FREE_NEIGHBOURS = 16
"""Closest pairs joining each two groups of a layer's poses that nearest neighbours leave apart."""


def _bridges(D: np.ndarray, pairs: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """The :data:`BRIDGES` closest pairs between every two connected components of the
    nearest-neighbour pairs (poses sampled near the start and near the goal form two groups
    whose nearest neighbours are their own: without a bridge no path could join them).

    >>> D = np.array([[0, 1, 9, 9], [1, 0, 8, 9], [9, 8, 0, 1], [9, 9, 1, 0]], dtype=float)
    >>> sorted(_bridges(D, {(0, 1), (2, 3)}))
    [(0, 2), (1, 2)]
    """
    H = nx.Graph()
    H.add_nodes_from(range(len(D)))
    H.add_edges_from(pairs)
    groups = sorted((sorted(c) for c in nx.connected_components(H)), key=lambda c: c[0])
    out: set[tuple[int, int]] = set()
    for gi in range(len(groups)):
        for gj in range(gi + 1, len(groups)):
            A, B = np.array(groups[gi]), np.array(groups[gj])
            sub = D[np.ix_(A, B)]
            flat = np.argsort(sub, axis=None, kind="stable")[:BRIDGES]
            for f in flat:
                a, b = int(A[f // len(B)]), int(B[f % len(B)])
                out.add((min(a, b), max(a, b)))
    return out


def _pose_distance(A: Pose, B: Pose, radius: float) -> float:
    return float(np.hypot(B[0] - A[0], B[1] - A[1])) + radius * abs(float(wrap_angle(B[2] - A[2])))


class OPGTimeoutError(Exception):
    """The build (or a check of its edges) ran past the builder's deadline."""


class OPGBuilder:
    """Builds the OPG of one contact path within a deadline (see the module docstring).

    Its graph ``G`` has the node attribute ``node`` (a :class:`PoseNode`) and the edge
    attributes ``connection`` (a checked :class:`Connection`) or ``lazy`` (not checked yet), and
    ``weight``; ``layers[i]`` lists the nodes of layer ``i``.
    """

    def __init__(
        self,
        scenario: Scenario,
        path: list[ContactState],
        checker: ValidityChecker,
        seed: int,
        k: int,
        deadline: float,
        neighbours: int | None,
        lazy: bool = True,
        admissible: Callable[[int, Pose], bool] | None = None,
        witnesses: Sequence[Connection | None] | None = None,
    ) -> None:
        self.sc = scenario
        self.lazy = lazy
        self.admissible = admissible
        self.witnesses = witnesses
        self.path = path
        self.vc = checker
        self.seed = seed
        self.k = k
        self.deadline = deadline
        self.neighbours = neighbours
        self.world = checker.world
        self.mc = MotionChecker(scenario, self.world)
        self.tr = Transitions(scenario, self.mc)
        self.radius = scenario.object.polygon.radius
        self.tol = scenario.planner.contact_tolerance
        self.G = nx.DiGraph()
        self.layers: list[list[int]] = [[] for _ in path]
        self._layer_poses: list[np.ndarray] = [np.zeros((0, 3)) for _ in path]
        self.nodes: list[_NodeData] = []
        self.counts = OPGCounts()
        self.blocked: int | None = None

    # -------------------------------------------------------------- helpers
    def _tick(self) -> None:
        if time.perf_counter() > self.deadline:
            raise OPGTimeoutError

    def add_node(self, X: Pose, layer: int, kind: str, **extra: Any) -> tuple[int, bool]:
        X = np.array([X[0], X[1], float(wrap_angle(X[2]))])
        ids = self.layers[layer]
        if ids:
            # _pose_distance to every node of the layer at once (the same float operations,
            # element by element); the first one within DUPLICATE_TOL is the duplicate.
            P = self._layer_poses[layer]
            if len(P) != len(ids):  # the poses added since, appended
                new = [self.nodes[n].X for n in ids[len(P) :]]
                P = self._layer_poses[layer] = np.concatenate([P, new])
            d = np.hypot(X[0] - P[:, 0], X[1] - P[:, 1]) + self.radius * np.abs(
                wrap_angle(X[2] - P[:, 2])
            )
            hit = np.flatnonzero(d <= DUPLICATE_TOL)
            if len(hit):
                return ids[int(hit[0])], False
        nid = len(self.nodes)
        self.nodes.append(_NodeData(X, layer, kind, **extra))
        self.layers[layer].append(nid)
        self.G.add_node(nid, node=PoseNode(X, self.path[layer], layer, kind))
        return nid, True

    def allowed(self, X: Pose, layer: int) -> bool:
        """Whether a new pose ``X`` may join ``layer``: the caller's ``admissible`` test (the
        planner passes one that keeps each layer in its piece of the contact path)."""
        return self.admissible is None or bool(self.admissible(layer, X))

    def add_connection(self, u: int, v: int, conn: Connection, both: bool) -> None:
        """Adds the checked edge ``u -> v`` (and ``v -> u`` reversed, with ``both``); its weight
        is the connection's cost plus the entered node's ``support_cost``
        (:func:`support_costs`)."""
        G = self.G
        G.add_edge(u, v, connection=conn, weight=conn.cost + G.nodes[v].get("support_cost", 0.0))
        if both:
            rev = conn.reversed()
            G.add_edge(v, u, connection=rev, weight=rev.cost + G.nodes[u].get("support_cost", 0.0))

    def add_unchecked(self, u: int, v: int, options: list[Option], kind: str) -> None:
        """Adds ``u <-> v`` unchecked: both directions carry ``lazy = (u, options, kind, lb)``
        and ``lb``, the least cost of the options, as weight (a lower bound: :meth:`check_edges`
        picks the first option that passes, as :meth:`Transitions.select` does)."""
        lb = min(sum(motion_cost(p, self.radius) for p, _, _ in opt) for opt in options)
        item = (u, options, kind, lb)
        self.G.add_edge(u, v, lazy=item, weight=lb)
        self.G.add_edge(v, u, lazy=item, weight=lb)
        self.counts.unchecked_edges += 2

    def add_unchecked_many(
        self, pairs: list[tuple[int, int]], prims: list[Primitive], costs: list[float]
    ) -> None:
        """:meth:`add_unchecked` of each pair ``(u, v)`` with the one free-state option
        ``prims[i]`` of cost ``costs[i]``, in order: the same edges and attributes."""
        edges: list[tuple[int, int, dict[str, Any]]] = []
        for (u, v), prim, lb in zip(pairs, prims, costs, strict=True):
            item = (u, [[(prim, FREE, FREE)]], "prehensile", lb)
            edges += [(u, v, {"lazy": item, "weight": lb}), (v, u, {"lazy": item, "weight": lb})]
        self.G.add_edges_from(edges)
        self.counts.unchecked_edges += len(edges)

    def check_edges(self, edges: Iterable[tuple[int, int]]) -> None:
        """Checks unchecked edges (both directions of each pair in one batch): a pair with no
        option passing is removed, otherwise it becomes an ordinary checked connection."""
        G = self.G
        pairs: dict[tuple[int, int], tuple] = {}
        for u, v in edges:
            d = G.get_edge_data(u, v)
            if d is None or "lazy" not in d:
                continue
            a, options, kind, _ = d["lazy"]
            pairs.setdefault((a, v if a == u else u), (options, kind))
        if not pairs:
            return
        self._tick()
        keys = list(pairs)
        chosen = self.tr.select([pairs[k][0] for k in keys])
        for (a, b), c in zip(keys, chosen, strict=True):
            options, kind = pairs[(a, b)]
            self.counts.unchecked_edges -= 2
            if c is None:
                G.remove_edge(a, b)
                G.remove_edge(b, a)
                continue
            del G[a][b]["lazy"], G[b][a]["lazy"]
            self.add_connection(a, b, self.tr.connection(options[c], kind), both=True)
        self.counts.motions_checked = self.mc.checked
        self.counts.edges = G.number_of_edges()

    # -------------------------------------------------------------- build
    def build(self) -> None:
        """Samples, transitions and in-layer connections, layer by layer; stops early (setting
        :attr:`blocked`) when no pose of the next layer can be reached from the start."""
        sc = self.sc
        last = len(self.path) - 1
        self.start = self.add_node(sc.X_WO_start, 0, "start")[0]
        self.goal = self.add_node(sc.X_WO_goal, last, "goal")[0]
        self._sample(0)
        for i in range(last + 1):
            if i < last:
                self._sample(i + 1)
                self._tick()
                self._add_witness(i)
                self._transitions(i)
            self._tick()
            self._connect_layer(i)
            if i < last:
                reach = nx.descendants(self.G, self.start)
                if not any(self.nodes[n].layer == i + 1 for n in reach):
                    self.blocked = i
                    return

    def _sample(self, i: int) -> None:
        """``k`` poses of layer ``i``'s state; a state whose contacts leave no freedom
        (:func:`state_freedom` <= 0) has isolated poses only, so two are asked for there."""
        self._tick()
        solved0 = self.vc.programs_solved
        rng = np.random.default_rng([self.seed, i])
        S = self.path[i]
        k, attempts = (self.k, 4) if state_freedom(S) > 0 else (min(self.k, 2), 2)
        accept = None if self.admissible is None else (lambda X: self.allowed(X, i))
        for X in self.vc.sample_poses(S, k, rng, attempts_per_pose=attempts, accept=accept):
            _, new = self.add_node(X, i, "sample")
            self.counts.sampled += int(new)
        self.counts.validity_programs += self.vc.programs_solved - solved0

    # -------------------------------------------------------------- transitions
    def _add_witness(self, i: int) -> None:
        """The transition from layer ``i`` to ``i + 1`` that the object-contact stage found
        (``witnesses[i]``, a checked connection; reused, not searched again), as two nodes and
        their edge."""
        conn = None if self.witnesses is None else self.witnesses[i]
        if conn is None:
            return
        X0, X1 = conn.primitives[0].X0, conn.primitives[-1].X1
        if not (self.allowed(X0, i) and self.allowed(X1, i + 1)):
            return
        ends = []
        for j, X, other, Y in ((i, X0, i + 1, X1), (i + 1, X1, i, X0)):
            extra = {}
            if not self.path[j] and self.path[other]:
                extra = {"origin_state": self.path[other], "origin_pose": Y}
            nid, new = self.add_node(X, j, "witness", **extra)
            self.counts.witness += int(new)
            ends.append(nid)
        self.add_connection(ends[0], ends[1], conn, both=False)

    def _transitions(self, i: int) -> None:
        """Fig. 8, steps 2-3: break from the more-constrained layer's poses, make from the
        less-constrained layer's poses; the new poses join the other layer."""
        Sa, Sb = self.path[i], self.path[i + 1]
        if state_contains(Sa, Sb, self.sc.object.polygon, self.sc.obstacle_polygons):
            more, less = i, i + 1
        else:
            more, less = i + 1, i
        Sm, Sl = self.path[more], self.path[less]
        origins_m = self._origins(more)
        origins_l = self._origins(less)
        breaks = [self.tr.break_options(self.nodes[n].X, Sm, Sl) for n in origins_m]
        makes = [self.tr.make_options(self.nodes[n].X, Sl, Sm) for n in origins_l]
        self._tick()
        chosen = self.tr.select(breaks + makes)
        for n, opts, c in zip(origins_m, breaks, chosen[: len(breaks)], strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "break")
            extra = {}
            if not Sl:
                extra = {"origin_state": Sm, "origin_pose": self.nodes[n].X}
            if not self.allowed(conn.primitives[-1].X1, less):
                continue
            nid, new = self.add_node(conn.primitives[-1].X1, less, "transition", **extra)
            self.counts.transition += int(new)
            self._orient(n, more, nid, less, conn)
        for n, opts, c in zip(origins_l, makes, chosen[len(breaks) :], strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "make")
            if not self.allowed(conn.primitives[-1].X1, more):
                continue
            nid, new = self.add_node(conn.primitives[-1].X1, more, "transition")
            self.counts.transition += int(new)
            self._orient(n, less, nid, more, conn)

    def _origins(self, layer: int) -> list[int]:
        """The poses of ``layer`` that transitions start from: all of them when the layer's
        state has no exact in-state primitive (a one-DOF two-PC family, or no freedom at all),
        so that a path can pass such a layer without moving inside it; otherwise the sampled
        poses and the start and goal (the other nodes reach those by in-state motions)."""
        ids = self.layers[layer]
        if self._connectivity(layer) == "none" or self._connectivity(layer) == "family":
            return list(ids)
        return [n for n in ids if self.nodes[n].kind in ("sample", "start", "goal")]

    def _connectivity(self, layer: int) -> str:
        """How poses of a layer connect: ``free``, ``exact``, ``family`` or ``none``."""
        S = self.path[layer]
        if not S:
            return "free" if self.sc.planner.prehensile else "none"
        X = self.nodes[self.layers[layer][0]].X if self.layers[layer] else self.sc.X_WO_start
        if (
            state_centre(self.sc, S, X) is not None
            or state_slide(self.sc, S, float(X[2])) is not None
        ):
            return "exact"
        pcs = state_key(S)
        if len(pcs) == 2 and all(pc.kind in ("vertex-edge", "edge-vertex") for pc in pcs):
            return "family"
        return "none"

    def _orient(self, origin: int, lo: int, new: int, ln: int, conn: Connection) -> None:
        """Adds the transition edge from the lower layer to the higher one."""
        if lo < ln:
            self.add_connection(origin, new, conn, both=False)
        else:
            self.add_connection(new, origin, conn.reversed(), both=False)

    # -------------------------------------------------------------- in-layer connections
    def _connect_layer(self, i: int) -> None:
        S = self.path[i]
        if not S:
            if not self.sc.planner.prehensile:
                return
            self._extend_free(i)
        ids = self.layers[i]
        if len(ids) < 2:
            return
        how = self._connectivity(i)
        if how == "none":
            return
        if how == "family":
            order = sorted(ids, key=lambda n: (float(self.nodes[n].X[2]), n))
            for a, b in zip(order[:-1], order[1:], strict=True):
                self._tick()
                conn = self._connect_family(self.nodes[a].X, self.nodes[b].X, S)
                if conn is not None:
                    self.add_connection(a, b, conn, both=True)
            return
        pairs = self._near_pairs(ids, every=not S)
        if not S and self.lazy:  # the free state's moves, costed at once (the same floats)
            X = [(self.nodes[a].X, self.nodes[b].X) for a, b in pairs]
            prims, costs = prehensile_moves([x for x, _ in X], [y for _, y in X], self.radius)
            self._tick()
            return self.add_unchecked_many(pairs, prims, costs)
        groups = []
        for a, b in pairs:
            XA, XB = self.nodes[a].X, self.nodes[b].X
            groups.append(self._free_options(XA, XB) if not S else self._exact_options(XA, XB, S))
        self._tick()
        kind = "prehensile" if not S else "in-state"
        if self.lazy:
            for (a, b), opts in zip(pairs, groups, strict=True):
                if opts:
                    self.add_unchecked(a, b, opts, kind)
            return
        for (a, b), opts, c in zip(pairs, groups, self.tr.select(groups), strict=True):
            if c is not None:
                self.add_connection(a, b, self.tr.connection(opts[c], kind), both=True)

    def _near_pairs(self, ids: list[int], every: bool = False) -> list[tuple[int, int]]:
        """The pairs of ``ids`` to connect: each with its ``neighbours`` nearest, joined by
        :func:`_bridges` (``every``: the free state, where straight moves around obstacles need
        distant waypoints such as lifted poses above the start and the goal: all pairs up to
        :data:`FREE_ALL_PAIRS` nodes, else :data:`FREE_NEIGHBOURS` nearest)."""
        P = np.array([self.nodes[n].X for n in ids])
        D = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
        D = D + self.radius * np.abs(wrap_angle(P[:, None, 2] - P[None, :, 2]))
        pairs: set[tuple[int, int]] = set()
        k = len(ids) - 1 if self.neighbours is None else min(self.neighbours, len(ids) - 1)
        if every:
            k = len(ids) - 1 if len(ids) <= FREE_ALL_PAIRS else min(FREE_NEIGHBOURS, len(ids) - 1)
        for a in range(len(ids)):
            order = np.argsort(D[a], kind="stable")
            for b in order[1 : k + 1]:
                pairs.add((min(a, int(b)), max(a, int(b))))
        pairs |= _bridges(D, pairs)
        return [(ids[a], ids[b]) for a, b in sorted(pairs, key=lambda ab: (D[ab[0], ab[1]], ab))]

    def _exact_options(self, XA: Pose, XB: Pose, S: ContactState) -> list[Option]:
        """One or two exact contact-preserving primitives from ``XA`` to ``XB``: a slide, a
        rotation, rotate-then-slide or slide-then-rotate."""
        dth = float(wrap_angle(XB[2] - XA[2]))
        B = np.array([XB[0], XB[1], XA[2] + dth])
        options: list[list[Primitive]] = []

        def along(d: np.ndarray | None, r: np.ndarray) -> bool:
            return d is not None and abs(float(d[0] * r[1] - d[1] * r[0])) <= 1e-9

        if abs(dth) <= 1e-12:
            if along(state_slide(self.sc, S, float(XA[2])), B[:2] - XA[:2]):
                options.append([Primitive("translation", XA, np.array([B[0], B[1], XA[2]]))])
        else:
            c = state_centre(self.sc, S, XA)
            if c is not None:
                Q = rotate_pose_about(XA, c, dth)
                r = B[:2] - Q[:2]
                if float(np.hypot(*r)) <= 1e-10:
                    options.append([Primitive("rotation", XA, Q, c)])
                elif along(state_slide(self.sc, S, float(B[2])), r):
                    Y = np.array([B[0], B[1], Q[2]])
                    options.append(
                        [Primitive("rotation", XA, Q, c), Primitive("translation", Q, Y)]
                    )
            c2 = state_centre(self.sc, S, B)
            if c2 is not None:
                Q2 = rotate_pose_about(B, c2, -dth)
                Q2 = np.array([Q2[0], Q2[1], XA[2]])
                r = Q2[:2] - XA[:2]
                if float(np.hypot(*r)) > 1e-10 and along(state_slide(self.sc, S, float(XA[2])), r):
                    rot = Primitive("rotation", Q2, rotate_pose_about(Q2, c2, dth), c2)
                    options.append([Primitive("translation", XA, Q2), rot])
        return [[(p, S, S) for p in prims] for prims in options]

    def _free_options(self, XA: Pose, XB: Pose) -> list[Option]:
        return [[(prehensile_moves([XA], [XB], self.radius)[0][0], FREE, FREE)]]

    def _connect_family(self, XA: Pose, XB: Pose, S: ContactState) -> Connection | None:
        """Along a one-DOF two-PC family: alternate a rotation about one contact and a slide
        along it, each step opening the other contact by at most ``ZIGZAG_GAP_FRACTION``
        tolerances (the step is sized with the closed-form family and gaps, then every
        primitive is checked)."""
        pcs = state_key(S)
        g_max = ZIGZAG_GAP_FRACTION * self.tol
        total = float(wrap_angle(XB[2] - XA[2]))
        if abs(total) <= 1e-12:
            return None
        sign = 1.0 if total > 0 else -1.0
        th_end = XA[2] + total
        P = np.asarray(XA, dtype=float)
        option: Option = []
        h = abs(total)
        while abs(th_end - P[2]) > 1e-12:
            h = min(h, abs(th_end - P[2]))
            if h < 1e-6 or len(option) >= 2 * ZIGZAG_MAX_STEPS:
                return None
            th = P[2] + sign * h
            last = abs(th_end - th) <= 1e-12
            P1 = np.array([XB[0], XB[1], th_end]) if last else family_pose(self.sc, S, th)
            step = None if P1 is None else self._zigzag_step(P, P1, pcs, S, g_max)
            if step is None:
                h *= 0.5
                continue
            option += step
            P = P1
            h *= 1.5
        self._tick()
        if self.tr.select([[option]])[0] is None:
            return None
        return self.tr.connection(option, "in-state")

    def _zigzag_step(
        self,
        P: Pose,
        P1: Pose,
        pcs: Sequence[PrincipalContact],
        S: ContactState,
        g_max: float,
    ) -> Option | None:
        """The two-primitive decomposition of the family step ``P -> P1`` whose intermediate
        pose keeps the other contact open by the least gap in ``[0, g_max]``."""
        dth = float(P1[2] - P[2])
        options: list[tuple[float, Option]] = []
        for z, w in ((pcs[0], pcs[1]), (pcs[1], pcs[0])):
            c = pc_centre(self.sc, z, P)
            Q = rotate_pose_about(P, c, dth)
            first = [
                Primitive("rotation", P, Q, c),
                Primitive("translation", Q, np.array([P1[0], P1[1], Q[2]])),
            ]
            options.append((float(pc_gaps(self.sc, w, Q)[0]), [(p, S, S) for p in first]))
            c1 = pc_centre(self.sc, z, P1)
            Q1 = rotate_pose_about(P1, c1, -dth)
            Q1 = np.array([Q1[0], Q1[1], P[2]])
            second = [
                Primitive("translation", P, Q1),
                Primitive("rotation", Q1, rotate_pose_about(Q1, c1, dth), c1),
            ]
            options.append((float(pc_gaps(self.sc, w, Q1)[0]), [(p, S, S) for p in second]))
        viable = sorted((o for o in options if 0.0 <= o[0] <= g_max), key=lambda o: o[0])
        return viable[0][1] if viable else None

    def _extend_free(self, i: int) -> None:
        """Free-layer nodes pushed along the tangents of the contacts a transition broke."""
        L = 2.0 * self.radius
        origins, groups = [], []
        for n in list(self.layers[i]):
            nd = self.nodes[n]
            if nd.kind not in ("transition", "witness") or nd.origin_state is None:
                continue
            dirs = []
            for pc in state_key(nd.origin_state):
                d = pc_slide(self.sc, pc, float(nd.X[2]))
                if d is not None:
                    dirs += [d, -d]
                dirs.append(self.tr.away(pc, nd.origin_pose))
            for d in dirs:
                # every distance that is free becomes a node: lifted just clear of a low
                # block, a box needs no detour over the height of its own size
                for frac in EXTENSION_FRACTIONS:
                    Y = np.array([nd.X[0] + frac * L * d[0], nd.X[1] + frac * L * d[1], nd.X[2]])
                    origins.append(n)
                    groups.append([[(Primitive("prehensile", nd.X, Y), FREE, FREE)]])
        self._tick()
        for n, opts, c in zip(origins, groups, self.tr.select(groups), strict=True):
            if c is None:
                continue
            conn = self.tr.connection(opts[c], "prehensile")
            if not self.allowed(conn.primitives[-1].X1, i):
                continue
            nid, new = self.add_node(conn.primitives[-1].X1, i, "extension")
            if new:
                self.counts.extension += 1
                self.add_connection(n, nid, conn, both=True)
