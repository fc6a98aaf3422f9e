"""Contact states of many poses at once, for the checks of every primitive (paper IV-B).

The checks of :mod:`~hierplan.planners.object_pose.checking` detect the contact state at many
samples along each primitive; :class:`StateOracle` gives the same answer as
:func:`~hierplan.contacts.detect_pcs` pose by pose, computed in batches with numpy and cached per
touch pattern.
"""

from __future__ import annotations

import numpy as np

from hierplan.contacts import FREE, ContactState, PrincipalContact, detect_pcs
from hierplan.geometry import transform_points_at_poses
from hierplan.scenario import Scenario

BORDER = 1e-9
"""Relative band about a threshold (of a squared distance, the bounding-box gap, the parallel
test) inside which :class:`StateOracle` leaves a pose to :func:`detect_pcs` itself: far above
the round-off by which the two computations of one quantity can differ."""


class StateOracle:
    """Contact states of many poses at once, equal to :func:`detect_pcs` pose by pose.

    The elementary touches that :func:`detect_pcs` derives its PCs from (vertex-vertex,
    vertex-edge and edge-vertex distances within the tolerance, and for an object edge and an
    obstacle edge with two touches whether they face each other and are near-parallel) are
    computed for all poses with numpy. Poses with the same touches have the same PCs, so
    :func:`detect_pcs` runs once per distinct pattern and obstacle; the answers are cached.
    States are returned as integer ids (:meth:`state_id`, :attr:`states_by_id`).

    The touches are decided here with other floating-point operations than
    :func:`detect_pcs`'s, so at a pose where a quantity lies within round-off of its threshold
    (a distance, the bounding-box gap, the facing or the parallel test, within a relative
    :data:`BORDER` of it) the two could decide differently. Such a pose is detected with
    :func:`detect_pcs` itself and never stands for its pattern in the cache: every other pose
    decides each test the same way in both, so the answers equal :func:`detect_pcs`'s at every
    pose.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.poly = scenario.object.polygon
        self.tol = scenario.planner.contact_tolerance
        self._cache: dict[tuple[str, bytes], frozenset[PrincipalContact]] = {}
        self._sets: list[frozenset[PrincipalContact]] = [frozenset()]
        self._set_ids: dict[frozenset[PrincipalContact], int] = {frozenset(): 0}
        self._combos: dict[tuple[int, ...], int] = {}
        self.states_by_id: list[ContactState] = []
        self._state_ids: dict[ContactState, int] = {}
        self.detections = 0

    def state_id(self, state: ContactState) -> int:
        sid = self._state_ids.get(state)
        if sid is None:
            sid = self._state_ids[state] = len(self.states_by_id)
            self.states_by_id.append(state)
        return sid

    def codes(self, X: np.ndarray) -> np.ndarray:
        """State ids of the poses ``X`` (``(K, 3)``)."""
        return self.codes_and_distances(X, False)[0]

    def codes_and_distances(
        self, X: np.ndarray, distances: bool = True
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """State ids of the poses ``X`` and, per obstacle, ``(D, cnt)``: ``D`` (``(K, 3 n m)``)
        the vertex-vertex, vertex-edge and edge-vertex distances (a lower bound for poses whose
        bounding box is farther than the tolerance) and ``cnt`` (``(K, n m)``) the touches per
        object edge and obstacle edge."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        K = len(X)
        verts = self.poly.vertices
        nm3 = 3 * self.poly.n
        Vx, Vy = transform_points_at_poses(X, verts)
        V = np.stack([Vx, Vy], axis=2)  # (K, n, 2)
        # the bounding boxes, reduced over the contiguous (K, n) arrays (the same values)
        lo = np.stack([Vx.min(axis=1), Vy.min(axis=1)], axis=1)
        hi = np.stack([Vx.max(axis=1), Vy.max(axis=1)], axis=1)
        tol = self.tol
        per_obstacle = []
        dist: list[tuple[np.ndarray, np.ndarray]] = []
        for o in self.scenario.obstacles:
            Q = o.polygon.vertices
            qlo, qhi = Q.min(axis=0), Q.max(axis=0)
            near = np.all((lo <= qhi + tol) & (qlo <= hi + tol), axis=1)
            # a box gap within round-off of the tolerance: detect_pcs decides the pose
            band = BORDER * tol
            edge = np.any(
                (np.abs(lo - qhi - tol) <= band) | (np.abs(qlo - hi - tol) <= band), axis=1
            )
            if distances:
                gap = np.max(np.maximum(lo - qhi, qlo - hi), axis=1)
                D = np.repeat(gap[:, None], nm3 * o.polygon.n, axis=1)
                cnt_all = np.zeros((K, self.poly.n * o.polygon.n), dtype=np.int8)
                dist.append((D, cnt_all))
            if not np.any(near | edge):
                continue
            code = np.zeros(K, dtype=np.int64)
            idx = np.nonzero(near)[0]
            if len(idx):
                sig, d, cnt, border = self._signatures(V[idx], Q, distances)
                if distances:
                    D[idx] = d
                    cnt_all[idx] = cnt
                edge[idx[border]] = True
                keep = ~edge[idx]
                idx, sig = idx[keep], sig[keep]
                starts = np.concatenate(
                    [[0], np.nonzero(np.any(sig[1:] != sig[:-1], axis=1))[0] + 1]
                )
                ends = np.append(starts[1:], len(idx))
                for a, b in zip(starts, ends, strict=True):
                    if a == b:
                        continue
                    key = (o.name, sig[a].tobytes())
                    got = self._cache.get(key)
                    if got is None:
                        got = detect_pcs(self.poly, o.name, o.polygon, X[int(idx[a])], tol)
                        self.detections += 1
                        self._cache[key] = got
                    code[idx[a:b]] = self._set_id(got)
            for k in np.nonzero(edge)[0].tolist():  # near a threshold: detect_pcs decides
                got = detect_pcs(self.poly, o.name, o.polygon, X[k], tol)
                self.detections += 1
                code[k] = self._set_id(got)
            per_obstacle.append(code)
        if not per_obstacle:
            return np.full(K, self.state_id(FREE), dtype=np.int64), dist
        C = np.stack(per_obstacle)
        starts = np.concatenate([[0], np.nonzero(np.any(C[:, 1:] != C[:, :-1], axis=0))[0] + 1])
        ends = np.append(starts[1:], K)
        out = np.empty(K, dtype=np.int64)
        for a, b in zip(starts, ends, strict=True):
            combo = tuple(int(v) for v in C[:, a])
            sid = self._combos.get(combo)
            if sid is None:
                state = frozenset().union(*(self._sets[v] for v in combo))
                sid = self._combos[combo] = self.state_id(state)
            out[a:b] = sid
        return out, dist

    def _set_id(self, pcs: frozenset[PrincipalContact]) -> int:
        sid = self._set_ids.get(pcs)
        if sid is None:
            sid = self._set_ids[pcs] = len(self._sets)
            self._sets.append(pcs)
        return sid

    def states(self, X: np.ndarray) -> list[ContactState]:
        """The contact state at each pose of ``X`` (``(K, 3)``)."""
        return [self.states_by_id[int(k)] for k in self.codes(X)]

    def _signatures(
        self, V: np.ndarray, Q: np.ndarray, distances: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]:
        """Packed touch patterns, one row per pose (``V``: ``(K, n, 2)`` world vertices), with
        ``distances`` the distances and touch counts of :meth:`codes_and_distances`, and per
        pose whether a test lies within :data:`BORDER` of its threshold."""
        tol2 = self.tol * self.tol
        K = len(V)
        ab = np.roll(Q, -1, axis=0) - Q  # (m, 2)
        apx = V[:, :, None, 0] - Q[:, 0]  # (K, n, m)
        apy = V[:, :, None, 1] - Q[:, 1]
        dvv = apx * apx + apy * apy
        vv = dvv <= tol2
        t = np.clip((apx * ab[:, 0] + apy * ab[:, 1]) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        rx, ry = apx - t * ab[:, 0], apy - t * ab[:, 1]
        dve = rx * rx + ry * ry
        ve = dve <= tol2
        e_obj = np.roll(V, -1, axis=1) - V  # (K, n, 2)
        ex, ey = e_obj[:, :, None, 0], e_obj[:, :, None, 1]
        ee2 = ex * ex + ey * ey
        t2 = np.clip(-(apx * ex + apy * ey) / ee2, 0.0, 1.0)
        rx, ry = apx + t2 * ex, apy + t2 * ey
        dev = rx * rx + ry * ry
        ev = dev <= tol2
        i8 = np.int8
        cnt = (
            ve.astype(i8)
            + np.roll(ve, -1, axis=1).astype(i8)
            + ev.astype(i8)
            + np.roll(ev, -1, axis=2).astype(i8)
        )
        dot = ex * ab[:, 0] + ey * ab[:, 1]
        cross = ex * ab[:, 1] - ey * ab[:, 0]
        par = 0.01 * ee2 * np.sum(ab * ab, axis=1)
        ee = (cnt >= 2) & (dot < 0.0) & (cross * cross <= par)
        band = BORDER * tol2
        border = (
            np.any(np.abs(dvv - tol2) <= band, axis=(1, 2))
            | np.any(np.abs(dve - tol2) <= band, axis=(1, 2))
            | np.any(np.abs(dev - tol2) <= band, axis=(1, 2))
            | np.any(
                (cnt >= 2)
                & (
                    (np.abs(cross * cross - par) <= BORDER * par)
                    | (np.abs(dot) <= BORDER * np.sqrt(ee2 * np.sum(ab * ab, axis=1)))
                ),
                axis=(1, 2),
            )
        )
        bits = np.concatenate(
            [vv.reshape(K, -1), ve.reshape(K, -1), ev.reshape(K, -1), ee.reshape(K, -1)], axis=1
        )
        sig = np.packbits(bits, axis=1)
        if not distances:
            return sig, None, None, border
        d = np.sqrt(np.concatenate([dvv.reshape(K, -1), dve.reshape(K, -1), dev.reshape(K, -1)], 1))
        return sig, d, cnt.reshape(K, -1), border
