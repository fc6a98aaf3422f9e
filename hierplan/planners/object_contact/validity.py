"""Geometric validity of contact states, decided once per state (paper IV-A).

A state is geometrically valid iff a collision-free pose satisfies its PCs; here it is valid
iff at least one of its pieces (:mod:`hierplan.planners.object_contact.pieces`) has such a
*witness* pose. :class:`StateValidity` decides and remembers them; no state is tested twice.
Validity tests, by the number of PCs:

* free state: a sampled pose touching nothing (:func:`sample_free_pose`);
* one PC: random poses that satisfy the PC (the paper's method), drawn in batches of
  :data:`SINGLE_PC_BATCH` with the contact point inside the free intervals of its edge
  (:func:`~hierplan.planners.object_contact.candidates.single_candidate_poses`), screened
  together for penetration and confirmed with :func:`realizes`, until every piece has a witness
  or :data:`SINGLE_PC_BATCHES` batches are spent; a PC on an obstacle feature covered by another
  obstacle is invalid without a test;
* two PCs: *constructively*
  (:func:`~hierplan.planners.object_contact.candidates.pair_candidate_poses`): the poses
  satisfying both PCs are intersections of their loci, at exact orientations when the pair fixes
  ``theta`` and on a grid when it leaves it free. Candidates are screened for penetration with a
  vectorised separating-axis test
  (:func:`~hierplan.planners.object_contact.candidates.separation_distances`) and confirmed with
  :func:`realizes`. A grid family that no candidate realises gets one IPOPT solve from its
  least-penetrating candidate when that one came within :data:`NEAR_MISS_DEPTH`;
* three or more PCs: every sub-state with one PC fewer must be valid (near a pose of ``k``
  PCs, moving off one contact keeps the others); then the IPOPT program of
  :func:`hierplan.programs.geometric_validity.build_geometric_validity_program` is solved from
  the witnesses of those sub-states.

Every witness passes :func:`realizes` (collision core and contact detection) before it counts.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable

import numpy as np

from hierplan.contacts import FREE, ContactState, is_normalized, state_key
from hierplan.geometry import Pose, wrap_angle
from hierplan.planners.object_contact.candidates import (
    pair_candidate_poses,
    separations,
    single_candidate_poses,
)
from hierplan.planners.object_contact.intervals import free_intervals
from hierplan.planners.object_contact.pieces import Piece, is_split, pieces_at
from hierplan.planners.object_pose import StateOracle
from hierplan.programs.geometric_validity import (
    ValidityChecker,
    fixed_orientation,
    realizes,
    sample_free_pose,
)
from hierplan.scenario import Scenario

SINGLE_PC_BATCH = 500
"""Poses drawn at once for a single-PC state (screened together by the separating-axis test)."""

SINGLE_PC_BATCHES = 8
"""Batches drawn at most per single-PC state, until each of its pieces has a witness."""

SINGLE_PC_CHECKS = 20
"""Collision-free candidates per piece and batch confirmed with :func:`realizes` at most."""

PAIR_CHECKS = 30
"""Collision-free candidate poses of a pair (per piece) confirmed with :func:`realizes` at most."""

NEAR_MISS_DEPTH = 2e-3
"""A grid family whose best candidate penetrates less than this (m) gets one IPOPT solve."""


class OCGTimeoutError(Exception):
    """The time budget ran out (internal; turned into a TIMEOUT result)."""


class StateValidity:
    """Decides and remembers the pieces of contact states; no state is tested twice.

    A state is valid iff it has at least one piece; each piece keeps a witness pose.

    Args:
        scenario: the scenario.
        checker: the IPOPT validity checker (its collision world is reused).
        rng: the generator of every random choice.
        deadline: ``time.perf_counter()`` value after which a new test raises the timeout.
    """

    def __init__(
        self,
        scenario: Scenario,
        checker: ValidityChecker,
        rng: np.random.Generator,
        deadline: float = math.inf,
    ) -> None:
        self.scenario = scenario
        self.checker = checker
        self.world = checker.world
        self.rng = rng
        self.deadline = deadline
        self.free = free_intervals(scenario)
        self.memo: dict[ContactState, dict[Piece, Pose]] = {}
        self._programs0 = checker.programs_solved
        self._oracle = StateOracle(scenario)

    @property
    def programs_solved(self) -> int:
        """IPOPT solves spent through this memo's checker since it was made."""
        return self.checker.programs_solved - self._programs0

    @property
    def generated(self) -> int:
        return len(self.memo)

    @property
    def valid(self) -> int:
        return sum(bool(p) for p in self.memo.values())

    def pieces(self, state: ContactState) -> dict[Piece, Pose]:
        """The valid pieces of ``state`` with their witnesses, testing it first if it is new."""
        if state in self.memo:
            return self.memo[state]
        if time.perf_counter() > self.deadline:
            raise OCGTimeoutError
        found = self._test(state)
        self.memo[state] = {
            p: np.array([X[0], X[1], float(wrap_angle(X[2]))])
            for p, X in sorted(found.items(), key=lambda kv: kv[0].sort_key())
        }
        return self.memo[state]

    def is_valid(self, state: ContactState) -> bool:
        return bool(self.pieces(state))

    def give(self, state: ContactState, X_WO: Pose) -> Piece | None:
        """Makes ``X_WO`` (the start or goal pose) the witness of its piece of ``state``."""
        pieces = self.pieces(state)
        (piece,) = pieces_at(self.scenario, self.free, state, np.asarray(X_WO, dtype=float))
        if piece is None:
            return None
        pieces[piece] = np.asarray(X_WO, dtype=float).copy()
        self.memo[state] = dict(sorted(pieces.items(), key=lambda kv: kv[0].sort_key()))
        return piece

    # -- the tests
    def _test(self, state: ContactState) -> dict[Piece, Pose]:
        sc = self.scenario
        if not is_normalized(state, sc.object.polygon, sc.obstacle_polygons):
            return {}
        try:
            fixed_orientation(sc, state, 0.0)
        except ValueError:
            return {}
        if not state:
            X = sample_free_pose(sc, self.world, self.rng)
            return {} if X is None else {Piece(FREE, ()): X}
        if len(state) == 1:
            return self._test_single(state)
        if len(state) == 2:
            return self._test_pair(state)
        return self._test_many(state)

    def _confirm(
        self, state: ContactState, X: np.ndarray, found: dict[Piece, Pose], cap: int
    ) -> np.ndarray:
        """Adds to ``found`` a confirmed witness for each new piece among the poses ``X``.

        Penetrating poses are dropped (separating-axis test); the others are tried with
        :func:`realizes`, those clear of every obstacle without a PC first, at most ``cap`` per
        piece. The contact states of those tried are detected first in one batch
        (:class:`~hierplan.planners.object_pose.StateOracle`, equal to
        :func:`~hierplan.contact_detection.detect_contact_state` pose by pose), and a pose in
        another state is passed over without the call, as :func:`realizes` would reject it: the
        same witnesses. Returns the separations ``(K, obstacles)``.
        """
        sc = self.scenario
        sep = separations(sc, X, clear=2.0 * sc.planner.contact_tolerance)
        ok = np.min(sep, axis=1) >= -1e-9
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            return sep
        touched = [o.name in {z.obstacle for z in state} for o in sc.obstacles]
        others = sep[np.ix_(idx, [not t for t in touched])]
        clear = (
            np.all(others > sc.planner.contact_tolerance, axis=1)
            if others.size
            else np.ones(len(idx), bool)
        )
        order = np.concatenate(
            [self.rng.permutation(idx[clear]), self.rng.permutation(idx[~clear])]
        )
        buckets: dict[Piece, list[int]] = {}
        for k, piece in zip(order, pieces_at(sc, self.free, state, X[order]), strict=True):
            if piece is not None and piece not in found:
                buckets.setdefault(piece, []).append(int(k))
        tried = {piece: ks[:cap] for piece, ks in buckets.items()}
        # the contact state of every candidate, in one batch: realizes would reject those
        # whose state is another (StateOracle equals detect_contact_state pose by pose)
        flat = [k for ks in tried.values() for k in ks]
        right: dict[int, bool] = {}
        if flat:
            oracle = self._oracle
            codes = oracle.codes(X[flat])
            right = dict(zip(flat, (codes == oracle.state_id(state)).tolist(), strict=True))
        for piece in sorted(tried, key=Piece.sort_key):
            for k in tried[piece]:
                if right[k] and realizes(sc, self.world, state, X[k]):
                    found[piece] = X[k]
                    break
        return sep

    def _test_single(self, state: ContactState) -> dict[Piece, Pose]:
        (pc,) = state
        if not self.free.touchable(pc):
            return {}
        wanted = len(self.free.of(pc.obstacle, pc.fixed.index)) if is_split(self.free, pc) else 1
        found: dict[Piece, Pose] = {}
        for _ in range(SINGLE_PC_BATCHES):
            X = single_candidate_poses(self.scenario, self.free, pc, self.rng, SINGLE_PC_BATCH)
            if len(X) == 0:
                break
            self._confirm(state, X, found, SINGLE_PC_CHECKS)
            if len(found) == wanted:
                break
        return found

    def _test_pair(self, state: ContactState) -> dict[Piece, Pose]:
        z1, z2 = state_key(state)
        X, exact = pair_candidate_poses(self.scenario, z1, z2)
        if len(X) == 0:
            return {}
        found: dict[Piece, Pose] = {}
        sep = self._confirm(state, X, found, PAIR_CHECKS)
        if found or exact:
            return found
        depth = np.maximum(0.0, -np.min(sep, axis=1))
        best = int(np.argmin(depth))
        if depth[best] > 1e-9 and depth[best] < NEAR_MISS_DEPTH:
            return self._from_ipopt(state, [X[best]])
        return {}

    def _from_ipopt(self, state: ContactState, starts: Iterable[Pose]) -> dict[Piece, Pose]:
        for X0 in starts:
            X = self.checker.solve_from(state, X0)
            if X is not None:
                (piece,) = pieces_at(self.scenario, self.free, state, X)
                if piece is not None:
                    return {piece: X}
        return {}

    def _test_many(self, state: ContactState) -> dict[Piece, Pose]:
        # Near a pose of k PCs, moving off one contact keeps the other k - 1 (generically), so
        # every (k - 1)-subset must be valid; their witnesses are the starts of IPOPT.
        subs = [self.pieces(state - {pc}) for pc in state_key(state)]
        if not all(subs):
            return {}
        return self._from_ipopt(state, [X for ps in subs for X in ps.values()])
