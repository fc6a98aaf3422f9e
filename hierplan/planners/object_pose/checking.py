"""Checks of every primitive of the object-pose graph: contact states along it and swept collision.

Every primitive is checked before it becomes part of an edge (paper IV-B): the contact state
detected at samples no more than :data:`SAMPLE_SPACING_M` of vertex travel apart must be the
claimed one (or, for a transition, the old state then the new one), and the collision core's
conservative swept check must pass (for a rotation about a contact, the contact's own obstacle
is tested with the contact's separating line, which is exact for convex polygons).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contacts import ContactState
from hierplan.geometry import rotate_vectors, swept_separation, transform_points_at_poses
from hierplan.planners.object_pose.pc_geometry import EPS
from hierplan.planners.object_pose.primitives import Item, Primitive
from hierplan.planners.object_pose.state_oracle import StateOracle
from hierplan.scenario import Scenario

SAMPLE_SPACING_M = 5e-4
"""Largest vertex travel (m) between two samples at which a motion's contact state is detected."""

COARSE_SPACING_M = 0.02
"""Vertex travel of the intervals that the state check tries to prove constant in one piece."""

CLEAR_MARGIN_M = 1e-9
"""A free translation is accepted without sampling only when its swept bound clears the contact
tolerance by more than this (m): far above the round-off of the sampled poses' vertices."""

COARSE_SWEEP_TOL = 1e-3
"""Bulge tolerance of the first, cheap swept check of a rotation (refined when it is not clear)."""


class MotionChecker:
    """Checks primitives: contact states along them and conservative swept collision.

    Args:
        scenario: the scenario.
        world: its collision world.
        spacing: largest vertex travel between two state samples.
    """

    BLOCK = 20000

    def __init__(
        self, scenario: Scenario, world: CollisionWorld, spacing: float = SAMPLE_SPACING_M
    ) -> None:
        self.scenario = scenario
        self.world = world
        self.oracle = StateOracle(scenario)
        self.spacing = spacing
        self.poly = scenario.object.polygon
        self._subworlds: dict[frozenset[str], CollisionWorld] = {}
        self._clear: dict[int, Primitive] = {}
        self.checked = 0

    def samples(self, prim: Primitive) -> np.ndarray:
        n = max(1, math.ceil(prim.vertex_travel(self.poly.vertices) / self.spacing))
        return prim.poses(_fractions(n))

    def states_ok(self, items: Sequence[Item]) -> np.ndarray:
        """Per item: whether the states along it are ``s_from`` throughout (when
        ``s_from == s_to``), or ``s_from`` then ``s_to`` with exactly one switch.

        At least as strict as detecting the state every ``spacing`` of vertex travel: the
        motion is cut into intervals of :data:`COARSE_SPACING_M`; an interval is proven to keep
        one state when every feature pair's distance stays on one side of the tolerance (the
        distances change no faster than the vertex travel) or is zero at its ends and middle
        (a contact the primitive keeps exactly); the other intervals are sampled every
        ``spacing``.
        """
        ok = np.zeros(len(items), dtype=bool)
        if not items:
            return ok
        self.checked += len(items)
        oracle = self.oracle
        want_a = np.array([oracle.state_id(a) for _, a, _ in items])
        want_b = np.array([oracle.state_id(b) for _, _, b in items])
        ends = oracle.codes(np.array([p.X1 for p, _, _ in items]))
        clear = self._clear_of_everything(items)
        ok[clear] = True
        cand = [int(k) for k in np.nonzero((ends == want_b) & ~clear)[0]]
        if not cand:
            return ok
        verts = self.poly.vertices
        travel = np.array([items[k][0].vertex_travel(verts) for k in cand])
        J = np.maximum(1, np.ceil(travel / COARSE_SPACING_M).astype(int))
        Xc = np.vstack(
            [items[k][0].poses(_fractions(2 * int(j))) for k, j in zip(cand, J, strict=True)]
        )
        offsets = np.concatenate([[0], np.cumsum(2 * J + 1)])
        codes_c, dist = oracle.codes_and_distances(Xc)
        item_of_iv = np.repeat(np.arange(len(cand)), J)
        j_of_iv = np.arange(len(item_of_iv)) - np.repeat(np.cumsum(J) - J, J)
        ia = offsets[item_of_iv] + 2 * j_of_iv
        tau = (travel / J)[item_of_iv][:, None] * (1.0 + 1e-9) + 1e-12
        turning = np.array([items[k][0].type != "translation" for k in cand])[item_of_iv]
        proven = np.ones(len(ia), dtype=bool)
        tol = oracle.tol
        for D, cnt in dist:
            da, dm, db = D[ia], D[ia + 1], D[ia + 2]
            kept = (da <= 1e-9) & (dm <= 1e-9) & (db <= 1e-9)
            fa, fb = da - tol, db - tol
            safe = kept | ((fa > 0) & (fb > 0) & (fa + fb > tau))
            safe |= (fa < 0) & (fb < 0) & (-(fa + fb) > tau)
            proven &= np.all(safe, axis=1)
            pair_cnt = np.any(cnt[ia] >= 2, axis=1) | np.any(cnt[ia + 2] >= 2, axis=1)
            proven &= ~(turning & pair_cnt)
        fine_parts: dict[int, list[tuple[int, np.ndarray]]] = {}
        spacing = self.spacing
        for q in np.nonzero(~proven)[0].tolist():
            c = int(item_of_iv[q])
            j = int(j_of_iv[q])
            n = max(1, math.ceil(float(tau[q, 0]) / spacing))
            s = (j + _fractions(n)[1:-1]) / J[c]
            fine_parts.setdefault(c, []).append((j, s))
        fine_codes: dict[int, dict[int, np.ndarray]] = {}
        wa = want_a[np.array(cand)]  # per candidate
        owner = np.repeat(np.arange(len(cand)), 2 * J + 1)
        # per candidate: its samples not in its start state (coarse, then fine below)
        off = np.bincount(owner, weights=codes_c != wa[owner], minlength=len(cand))
        if fine_parts:
            chunks = []
            keys = []
            for c, parts in fine_parts.items():
                ss = [s for _, s in parts if len(s)]
                if ss:  # poses() is elementwise in s: one call per primitive, the same poses
                    chunks.append(items[cand[c]][0].poses(np.concatenate(ss)))
                    keys += [(c, j, len(s)) for j, s in parts if len(s)]
            if chunks:
                allc = oracle.codes(np.vstack(chunks))
                pos = 0
                for c, j, n in keys:
                    fine_codes.setdefault(c, {})[j] = allc[pos : pos + n]
                    pos += n
                fo = np.repeat([c for c, _, _ in keys], [n for _, _, n in keys])
                off += np.bincount(fo, weights=allc != wa[fo], minlength=len(cand))
        for c, k in enumerate(cand):
            a, b = want_a[k], want_b[k]
            if a == b:
                ok[k] = off[c] == 0
                continue
            cc = codes_c[offsets[c] : offsets[c + 1]]
            fc = fine_codes.get(c, {})
            seq = []
            for j in range(J[c]):
                seq.append(cc[2 * j : 2 * j + 1])
                seq.append(fc[j] if j in fc else cc[2 * j + 1 : 2 * j + 2])
            seq.append(cc[-1:])
            full = np.concatenate(seq)
            ok[k] = full[0] == a and full[-1] == b and np.count_nonzero(full[1:] != full[:-1]) == 1
        return ok

    def _clear_of_everything(self, items: Sequence[Item]) -> np.ndarray:
        """Per item: whether it is a translation in the free state that stays farther than the
        contact tolerance from every obstacle (:func:`~hierplan.geometry.swept_separation`).
        Such an item is free at every sample and penetrates nothing, so :meth:`states_ok` and
        :meth:`sweep_free` accept it without sampling (the answers they would give); the
        primitives are remembered for :meth:`sweep_free` until the next call."""
        self._clear = {}
        out = np.zeros(len(items), dtype=bool)
        moves = [
            k
            for k, (p, a, b) in enumerate(items)
            if not a and not b and p.type != "rotation" and p.X0[2] == p.X1[2]
        ]
        if not moves or not self.scenario.obstacles:
            out[moves] = True
            self._clear = {id(items[k][0]): items[k][0] for k in moves}
            return out
        X0 = np.array([items[k][0].X0 for k in moves], dtype=float)
        d = np.array([items[k][0].X1[:2] for k in moves], dtype=float) - X0[:, :2]
        V = np.stack(transform_points_at_poses(X0, self.poly.vertices), axis=2)
        gap = np.full(len(moves), np.inf)
        for o in self.scenario.obstacles:
            np.minimum(gap, swept_separation(V, d, o.polygon.vertices), out=gap)
        far = gap > self.oracle.tol + CLEAR_MARGIN_M
        keep = [k for k, f in zip(moves, far.tolist(), strict=True) if f]
        out[keep] = True
        self._clear = {id(items[k][0]): items[k][0] for k in keep}
        return out

    def check(self, prim: Primitive, s_from: ContactState, s_to: ContactState) -> bool:
        """Whether ``prim`` keeps the claimed states and penetrates nothing."""
        return bool(self.states_ok([(prim, s_from, s_to)])[0]) and self.sweep_free(prim)

    def _subworld(self, names: frozenset[str]) -> CollisionWorld:
        w = self._subworlds.get(names)
        if w is None:
            w = CollisionWorld(
                self.poly, [(o.name, o.polygon) for o in self.scenario.obstacles if o.name in names]
            )
            self._subworlds[names] = w
        return w

    def sweep_free(self, prim: Primitive) -> bool:
        """Conservative swept check of one primitive (collision core)."""
        tol = PENETRATION_TOLERANCE
        if self._clear.get(id(prim)) is prim:
            return True  # swept clear of every obstacle (the last states_ok proved it)
        if prim.type == "translation":
            d = np.asarray(prim.X1[:2]) - np.asarray(prim.X0[:2])
            return self.world.translation_depth(prim.X0, d) <= tol
        if prim.type == "prehensile":
            if self.world.interpolation_depth(prim.X0, prim.X1, COARSE_SWEEP_TOL) <= tol:
                return True
            return self.world.interpolation_depth(prim.X0, prim.X1, tol) <= tol
        c = prim.pivot_W
        dth = prim.dtheta
        V0 = self.poly.at(prim.X0)
        V1 = self.poly.at(prim.X1)
        reach = float(np.max(np.hypot(*(V0 - c).T)))
        rest = []
        for o in self.scenario.obstacles:
            Q = o.polygon.vertices
            # A quick reject: every object point stays within ``reach`` of the pivot.
            gap = np.maximum(np.maximum(Q.min(axis=0) - c, c - Q.max(axis=0)), 0.0)
            if float(np.hypot(*gap)) > reach + 1e-6:
                continue
            if abs(dth) < math.pi - 1e-6 and self._separated_about(o.polygon, prim, V0, V1):
                continue
            rest.append(o.name)
        if not rest:
            return True
        w = self._subworld(frozenset(rest))
        if w.rotation_depth(prim.X0, c, dth, COARSE_SWEEP_TOL) <= tol:
            return True
        return w.rotation_depth(prim.X0, c, dth, tol) <= tol

    def _separated_about(self, obs, prim: Primitive, V0: np.ndarray, V1: np.ndarray) -> bool:  # noqa: ANN001
        """Exact test for a rotation about a point where the object touches convex ``obs``.

        If the pivot is an object vertex on an obstacle edge, that edge's line separates the
        two polygons at every angle iff every object vertex is on its outer side at both ends
        (each vertex's signed distance is a sinusoid of the angle, non-negative on an arc of
        length pi, and the rotation is shorter than pi). Likewise with the object edge's line
        through an obstacle vertex, with the obstacle's vertices.
        """
        c = prim.pivot_W
        Q = obs.vertices
        Qn = np.roll(Q, -1, axis=0)
        if np.any(np.hypot(*(V0 - c).T) <= EPS):
            for j in range(obs.n):
                a, b = Q[j], Qn[j]
                n = obs.normals[j]
                if abs(float(n @ (c - a))) > 1e-7:
                    continue
                t = float((c - a) @ (b - a)) / float((b - a) @ (b - a))
                if t < -1e-9 or t > 1 + 1e-9:
                    continue
                if np.all((V0 - a) @ n >= -EPS) and np.all((V1 - a) @ n >= -EPS):
                    return True
        if np.any(np.hypot(*(Q - c).T) <= EPS):
            Vn0 = np.roll(V0, -1, axis=0)
            for i in range(self.poly.n):
                a, b = V0[i], Vn0[i]
                e = b - a
                L2 = float(e @ e)
                t = float((c - a) @ e) / L2
                if t < -1e-9 or t > 1 + 1e-9:
                    continue
                n0 = np.array([e[1], -e[0]]) / math.sqrt(L2)
                if abs(float(n0 @ (c - a))) > 1e-7:
                    continue
                n1 = rotate_vectors(prim.dtheta, n0)
                if np.all((Q - c) @ n0 >= -EPS) and np.all((Q - c) @ n1 >= -EPS):
                    return True
        return False


_FRACTIONS: dict[int, np.ndarray] = {}


def _fractions(n: int) -> np.ndarray:
    """``numpy.linspace(0, 1, n + 1)``, bit for bit (``i * (1 / n)``, the last exactly 1),
    made once per ``n`` (read-only: callers take slices or new arrays of it).

    >>> bool(np.array_equal(_fractions(7), np.linspace(0.0, 1.0, 8)))
    True
    """
    out = _FRACTIONS.get(n)
    if out is None:
        out = np.append(np.arange(n) * (1.0 / n), 1.0)
        out.setflags(write=False)
        if len(_FRACTIONS) < 4096:
            _FRACTIONS[n] = out
    return out
