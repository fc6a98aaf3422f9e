"""Force feasibility of finger sets: stabilisability of nodes, transfer tests (IV-C, eqs. 1-3).

An RCS is stabilisable when its force feasibility problem has a solution; a transfer is a legal
edge when the contacts can produce the motion's wrench. This file holds what the planner knows
per pose (:class:`PoseData`), the shared context and its budget (:class:`Context`,
:class:`Budget`), the key under which answers are shared (:func:`force_key`), and the transfer
tests of one motion (:class:`Transfer`, :func:`transfer_setup`, :func:`transfer_feasible`).

Stabilisability
    The stabilisation QP (eqs. 1-2) with the fingers and the environment contacts of the state is
    feasible with finger forces ``<= max_force``. Feasibility is monotone: a finger with zero force
    keeps any equilibrium, so a finger set is stabilisable without a solve when one of its subsets
    with one finger fewer is. Conversely a set is infeasible without a solve when a linear
    bound refutes it (:class:`~hierplan.planners.robot_contact.bounds.Bound`). Sets are solved
    once, unordered (fingers are identical). Eqs. (1)-(3) do not change when the object, its
    contacts and the fingers are translated together, so poses with the same :func:`force_key`
    (angle, environment contacts relative to the centre of mass, modes, motion direction) share
    every answer: a box carried without turning, or slid along a surface, is solved once for all
    its poses.

Transfer tests
    A transfer ``(j, C) -> (j + 1, C)`` needs the motion-wrench program (eq. 3) at ``p_j`` to be
    feasible, environment contacts taking their modes from the motion (breaking ones
    dropped, sliding ones with the friction equality opposing the slip; with the object-pose
    stage's modes in ``motion.extra``, a ``making`` point, apart within the tolerance and
    approaching, is dropped too); a motion that would make an environment contact penetrate has
    no transfers. *Prehensile* transfers (motions that start in
    the free state, when ``planner.prehensile`` is set) need instead a grasp that holds the object
    against gravity by itself: the fingers-only stabilisation QP at ``p_j`` is feasible and the
    finger contacts are in force closure
    (:func:`~hierplan.planners.robot_contact.closure.is_force_closure`). A motion typed
    ``prehensile`` that starts in a contact state is tested as a pushed translation when it keeps
    the angle (else it has no transfers).
    Both transfer tests are monotone in the finger set, as above.

Margins
    The context's :class:`~hierplan.scenario_types.Margins` are data of the same programs:
    sticking contacts (fingers and environment) get the friction coefficient
    ``(1 - friction) mu`` (sliding contacts keep ``mu``, the physics of the slip), fingers the
    bound ``(1 - force) max_force`` and eq. (3) ``k_min = k m g`` (at least the paper's
    ``1e-3 m g``). A transfer with ``transfer_poses > 1`` is tested at its start and at that many
    evenly spaced poses up to its end: the same finger points on the object, the environment
    contacts of the start state recomputed at each pose with the motion's modes; every pose
    must pass. The sampled poses are tested lazily, only for the transfers of a path the search
    finds (:func:`samples_feasible`; a failing edge is removed and the search runs again). The
    bounds, the monotone inference and the shared answers hold unchanged (the memo keys carry
    the narrowed coefficients; the sampled poses' answers have keys of their own).
    :func:`solution_margins` measures the margins a solution keeps, against the nominal data.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from hierplan.contacts import ContactState
from hierplan.geometry import Pose, rotate_vectors, transform_points
from hierplan.motion import Motion
from hierplan.planners.robot_contact.accessibility import accessible_points
from hierplan.planners.robot_contact.bounds import (
    CERTIFICATE_MARGIN,
    Bound,
    finger_support,
    polar_directions,
    wrench_generators,
)
from hierplan.planners.robot_contact.closure import is_force_closure
from hierplan.planners.robot_contact.discretization import FingerSet, RobotContactPoint
from hierplan.planners.robot_contact.margins import (
    DeferredSolution,
    margin_shortfall,
    solution_margins,
    unloaded_extension,
)
from hierplan.programs.force_feasibility import (
    K_MIN_FRACTION,
    ForceContact,
    ForceFeasibilitySolver,
    ForceSolution,
    environment_force_contacts,
    finger_contact,
)

if TYPE_CHECKING:
    from hierplan.scenario import Margins, Scenario


@dataclass(eq=False)
class PoseData:
    """Everything the planner knows about one pose of the path."""

    index: int
    X: np.ndarray
    state: ContactState
    env: list[ForceContact]
    p_W: np.ndarray
    n_in_W: np.ndarray
    accessible: np.ndarray
    fingers: dict[int, ForceContact]
    bound: Bound | None = None
    stable: dict[FingerSet, bool] = field(default_factory=dict)
    solutions: dict[FingerSet, ForceSolution] = field(default_factory=dict)
    shared: dict[FingerSet, ForceSolution] = field(default_factory=dict)

    @property
    def accessible_indices(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self.accessible)]


class Budget:
    """Wall-clock deadline, checked cheaply."""

    def __init__(self, time_limit_s: float | None) -> None:
        self.deadline = None if time_limit_s is None else time.perf_counter() + time_limit_s

    def expired(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline


class BudgetExpiredError(Exception):
    """Raised inside the planner when the budget runs out; turned into a TIMEOUT result."""


class Context:
    """The scenario data, the solver and the counters shared by the planner's passes.

    ``defer_ranking`` (default off): the forces of a transfer set inferred feasible whose
    subsets' forces are all marginal, solved only to rank it, are a
    :class:`~hierplan.planners.robot_contact.margins.DeferredSolution`, solved when the search
    reads its margins (the combined baseline's search reads few of them).

    ``reuse_unloaded`` (default off; the finger-set search turns it on): the forces of such a
    set that only adds a finger its subset's forces would leave unloaded are the subset's,
    without a solve (:func:`~hierplan.planners.robot_contact.margins.unloaded_extension`;
    counted in ``unloaded``). Off, two-finger
    plans keep the ranking their solves give, bit for bit.
    """

    def __init__(
        self,
        scenario: Scenario,
        points: tuple[RobotContactPoint, ...],
        finger_radius: float,
        solver: ForceFeasibilitySolver,
        budget: Budget,
        margins: Margins | None = None,
    ) -> None:
        self.scenario = scenario
        self.points = points
        self.finger_radius = finger_radius
        self.solver = solver
        self.budget = budget
        self.margins = m = scenario.planner.margin if margins is None else margins
        self.mass = scenario.object.mass
        self.gravity = scenario.gravity
        self.max_force_nominal = scenario.robot.max_force
        self.mu_finger_nominal = scenario.robot.friction
        self.max_force = (1.0 - m.force) * scenario.robot.max_force
        self.mu_finger = (1.0 - m.friction) * scenario.robot.friction
        self.k_fraction = max(K_MIN_FRACTION, m.k)
        mg = self.mass * self.gravity
        self.k_min = self.k_fraction * mg if mg > 0.0 else None
        self.inferred = 0
        self.refuted = 0
        self.numerical_failures = 0
        self.radius = scenario.object.polygon.radius
        self._p_O = np.array([p.p_O for p in points]).reshape(-1, 2)
        self._n_O = np.array([p.n_O for p in points]).reshape(-1, 2)
        self._fc: dict[FingerSet, bool] = {}
        self._stable_memo: dict[tuple, dict[FingerSet, bool]] = {}
        self._memo_of: dict[int, tuple[PoseData, dict]] = {}  # id(pose data) -> its memo
        self.margins_memo: dict[int, tuple[ForceSolution, tuple]] = {}  # id(sol) -> margins
        self._transfer_memo: dict[tuple, dict[FingerSet, bool]] = {}
        self._sample_memo: dict[tuple, dict[FingerSet, bool]] = {}
        self.reused = 0
        self.unloaded = 0
        self.defer_ranking = False
        self.reuse_unloaded = False

    def stable_memo(self, pd: PoseData) -> dict[FingerSet, bool]:
        """The stabilisability answers shared by every pose with the same :func:`force_key`."""
        memo = self._memo_of.get(id(pd))
        if memo is None or memo[0] is not pd:
            key = force_key(pd.X, pd.env)
            memo = self._memo_of[id(pd)] = (pd, self._stable_memo.setdefault(key, {}))
        return memo[1]

    def transfer_memo(self, tr: Transfer, pd: PoseData) -> dict[FingerSet, bool] | None:
        """The transfer answers shared by every motion with the same :func:`force_key` (start
        pose, environment contacts with their modes, motion direction); ``None`` when the
        motion has no transfers."""
        if tr.env is None:
            return None
        extra = ("grasp",) if tr.prehensile else tuple(_round(tr.motion.direction))
        contacts = [] if tr.prehensile else tr.env
        return self._transfer_memo.setdefault(force_key(pd.X, contacts, extra), {})

    def sample_memo(self, tr: Transfer) -> dict[FingerSet, bool]:
        """The answers of :func:`samples_feasible` shared by every motion with the same
        sampled poses (their :func:`force_key`)."""
        extra = ("grasp",) if tr.prehensile else tuple(_round(tr.motion.direction))
        key = tuple(force_key(X, env, extra) for X, env in tr.samples)
        return self._sample_memo.setdefault(key, {})

    def narrowed(self, contacts: Iterable[ForceContact]) -> list[ForceContact]:
        """``contacts`` with the friction margin: sticking ones get ``(1 - friction) mu``."""
        f = 1.0 - self.margins.friction
        if f == 1.0:
            return list(contacts)
        return [
            ForceContact(c.name, c.p_W, c.n_W, c.mu * f, c.kind, c.mode)
            if c.mode == "sticking"
            else c
            for c in contacts
        ]

    def fingers_at(self, X: np.ndarray, fs: FingerSet) -> list[ForceContact]:
        """The finger contacts of ``fs`` (points fixed on the object) at pose ``X``."""
        idx = list(fs)
        p_W = transform_points(X, self._p_O[idx])
        n_W = -rotate_vectors(X[2], self._n_O[idx])
        return [finger_contact(f"c{i}", p_W[k], n_W[k], self.mu_finger) for k, i in enumerate(idx)]

    def environment(self, X: np.ndarray, state: ContactState, motion: Motion | None = None):
        """The narrowed environment contacts of ``state`` at ``X`` (modes of ``motion``)."""
        return self.narrowed(environment_force_contacts(self.scenario, X, state, motion))

    def pose_data(self, index: int, X_WO: Pose, state: ContactState) -> PoseData:
        X = np.asarray(X_WO, dtype=float)
        acc = accessible_points(self.scenario, X, state, self.points, self.finger_radius)
        p_W = transform_points(X, self._p_O)
        n_in_W = -rotate_vectors(X[2], self._n_O)
        fingers = {
            int(i): finger_contact(f"c{i}", p_W[i], n_in_W[i], self.mu_finger)
            for i in np.flatnonzero(acc)
        }
        env = self.environment(X, state)
        pd = PoseData(index, X, state, env, p_W, n_in_W, acc, fingers)
        pd.bound = self.bound(pd, env, None)
        return pd

    def bound(
        self, pd: PoseData, env: Sequence[ForceContact], direction: np.ndarray | None
    ) -> Bound:
        """The support-function bounds of :class:`Bound` at pose ``pd`` for ``env``."""
        R, mg = self.radius, self.mass * self.gravity
        lam = polar_directions(wrench_generators(env, pd.X[:2], R))
        rhs = lam[:, 1] * mg  # -lam . w_g with w_g = (0, -m g, 0)
        if direction is not None:
            d = np.array([direction[0], direction[1], direction[2] / R])
            along = lam @ d
            keep = along >= 0.0
            lam, rhs = lam[keep], rhs[keep] + self.k_fraction * mg * along[keep]
        h = finger_support(lam, pd.p_W, pd.n_in_W, self.mu_finger, self.max_force, pd.X[:2], R)
        return Bound(h, rhs - CERTIFICATE_MARGIN * max(1.0, mg))

    def count(self, sol: ForceSolution) -> bool:
        if sol.status == "numerical_failure":
            self.numerical_failures += 1
        if self.budget.expired():
            raise BudgetExpiredError
        return sol.feasible

    def stabilize(self, pd: PoseData, fs: FingerSet, with_env: bool = True) -> ForceSolution:
        contacts = (pd.env if with_env else []) + [pd.fingers[i] for i in fs]
        return self.solver.stabilize(contacts, self.mass, self.gravity, pd.X[:2], self.max_force)

    def classify(self, pd: PoseData, n: int) -> None:
        """Fills ``pd.stable`` for every accessible finger set of size ``<= n`` (bottom-up)."""
        for size in range(0, n + 1):
            for fs in itertools.combinations(pd.accessible_indices, size):
                self.stable(pd, fs)

    def stable(self, pd: PoseData, fs: FingerSet) -> bool:
        """Whether the accessible finger set ``fs`` is stabilisable at pose ``pd``, decided as
        :meth:`classify` decides it (shared answer, a stabilisable subset, a bound, a solve),
        every subset decided first; ``pd.stable`` keeps every answer. For the
        search that asks only of the sets it reaches."""
        known = pd.stable.get(fs)
        if known is not None:
            return known
        memo = self.stable_memo(pd)
        shared = memo.get(fs)
        if shared is not None:
            pd.stable[fs] = shared
            self.reused += 1
            sol = memo.get(("sol", fs))
            if sol is not None:
                pd.shared[fs] = sol
            return shared
        # every subset decided, not only until one holds: an inferred set's margins are theirs
        if any([self.stable(pd, fs[:i] + fs[i + 1 :]) for i in range(len(fs))]):
            pd.stable[fs] = True
            self.inferred += 1
            return True
        if pd.bound.refutes(fs):
            pd.stable[fs] = False
            self.refuted += 1
            return False
        sol = self.stabilize(pd, fs)
        pd.solutions[fs] = memo[("sol", fs)] = sol
        pd.stable[fs] = memo[fs] = self.count(sol)
        return pd.stable[fs]

    def force_closure(self, fs: FingerSet) -> bool:
        if fs not in self._fc:
            self._fc[fs] = len(fs) > 0 and is_force_closure(
                self._p_O[list(fs)],
                -self._n_O[list(fs)],
                self.mu_finger,
                self.scenario.object.polygon.radius,
            )
        return self._fc[fs]


def _marginal(ctx: Context, tr: Transfer, subs: list[FingerSet]) -> bool:
    """Whether every feasible subset among ``subs`` with forces known keeps less margin than
    :data:`~hierplan.planners.robot_contact.margins.ROBUST_ENOUGH` (and at least one has forces
    known)."""
    return _all_marginal(ctx, [tr.solutions[s] for s in subs if s in tr.solutions])


def _all_marginal(ctx: Context, sols: list[ForceSolution]) -> bool:
    known = [x for x in sols if x.feasible]
    return bool(known) and all(margin_shortfall(solution_margins(ctx, x)) > 0.0 for x in known)


def _round(v: Iterable[float]) -> tuple[float, ...]:
    return tuple(round(float(x), 9) + 0.0 for x in v)


def force_key(X_WO: Pose, env: Sequence[ForceContact], extra: tuple = ()) -> tuple:
    """What the force programs of finger sets at ``X_WO`` with environment contacts ``env``
    depend on, up to 1e-9: the angle (finger points and normals turn with it), each
    environment contact's point relative to the centre of mass, normal, friction, mode and slip
    direction, and ``extra`` (the motion's direction). Eqs. (1)-(3) balance forces and torques
    about the centre of mass, so they do not change when the whole arrangement is translated:
    poses with equal keys (a grasped box carried without turning, a box slid along a surface)
    have the same answer for every finger set, and one solve serves them all.

    >>> a = force_key([0.0, 0.0, 0.1], [])
    >>> a == force_key([0.3, -0.2, 0.1 + 2 * math.pi], []) and a != force_key([0, 0, 0.2], [])
    True
    """
    X = np.asarray(X_WO, dtype=float)
    th = round(math.remainder(float(X[2]), 2.0 * math.pi), 9) + 0.0
    cs = tuple(
        (
            c.name,
            c.kind,
            c.mode,
            c.mu,
            _round(c.p_W - X[:2]),
            _round(c.n_W),
            None if c.slide_dir_W is None else _round(c.slide_dir_W),
        )
        for c in env
    )
    return (th, cs, extra)


# -------------------------------------------------------------------------------- transfers


@dataclass(eq=False)
class Transfer:
    """The transfer tests of one motion of the path (pose ``j`` to ``j + 1``)."""

    index: int
    motion: Motion
    prehensile: bool
    env: list[ForceContact] | None
    reason: str
    bound: Bound | None = None
    feasible: dict[FingerSet, bool] = field(default_factory=dict)
    solutions: dict[FingerSet, ForceSolution] = field(default_factory=dict)
    shared: dict[FingerSet, ForceSolution] = field(default_factory=dict)
    memo: dict[FingerSet, bool] | None = None
    sampler: Callable[[], list[tuple[np.ndarray, list[ForceContact]]]] | None = None
    _samples: list[tuple[np.ndarray, list[ForceContact]]] | None = None
    _sample_bounds: list[Bound | None] | None = None

    @property
    def samples(self) -> list[tuple[np.ndarray, list[ForceContact]]]:
        """The poses after the start where the forces are tested too, with their environment
        contacts (:func:`_with_samples`), computed when first asked for."""
        if self._samples is None:
            self._samples = self.sampler() if self.sampler is not None else []
        return self._samples

    @property
    def report_type(self) -> str:
        return "prehensile" if self.prehensile else self.motion.type


def transfer_setup(ctx: Context, j: int, pd: PoseData, motion: Motion) -> Transfer:
    """How the transfers of ``motion`` (pose ``j`` to ``j + 1``) are tested.

    Prehensile when the motion starts in the free state and the scenario allows grasps
    (whatever the motion's type; it may end touching, e.g. placing the object); a
    ``prehensile`` motion that starts in a contact state is a pushed translation if it keeps the
    angle, else no transfer can realise it.
    """
    free = not pd.state
    allowed = ctx.scenario.planner.prehensile
    if free and allowed:
        return _with_samples(ctx, Transfer(j, motion, True, [], ""), pd)
    if motion.type == "prehensile":
        if free:
            return Transfer(j, motion, True, None, "prehensile moves are disabled by the scenario")
        if motion.dtheta != 0.0:
            return Transfer(
                j,
                motion,
                False,
                None,
                "a grasped move must start in the free state, and this one turns the object "
                "while touching the environment",
            )
        motion = Motion("translation", motion.X_start, motion.X_end)
    # the environment contacts that carry force, with their modes (the object-pose stage's when
    # the motion carries them: breaking and making points carry none; else Motion.contact_mode);
    # a penetrating point makes the motion unrealisable
    try:
        env = environment_force_contacts(ctx.scenario, pd.X, pd.state, motion)
    except ValueError as exc:
        return Transfer(j, motion, False, None, f"the motion is not realisable: {exc}")
    return _with_samples(ctx, Transfer(j, motion, False, ctx.narrowed(env), ""), pd)


def _with_samples(ctx: Context, tr: Transfer, pd: PoseData) -> Transfer:
    """``tr`` with the poses after its start where its forces are tested too (module doc):
    ``transfer_poses - 1`` evenly spaced up to the end, each with its environment contacts (a
    pose where they cannot be recomputed, a contact penetrating there, is left out); listed
    when first asked for (the transfers the build's crossing test or a path found reaches)."""

    def sampler() -> list[tuple[np.ndarray, list[ForceContact]]]:
        out, n = [], ctx.margins.transfer_poses
        for i in range(1, n):
            X = np.asarray(tr.motion.pose_at(i / (n - 1)), dtype=float)
            try:
                out.append((X, [] if tr.prehensile else ctx.environment(X, pd.state, tr.motion)))
            except ValueError:
                continue
        return out

    tr.sampler = sampler
    return tr


def transfer_solve(ctx: Context, tr: Transfer, pd: PoseData, fs: FingerSet) -> ForceSolution:
    """The forces of transfer ``tr`` with fingers ``fs`` at its start."""
    return _solve_at(ctx, tr, pd.X, tr.env, [pd.fingers[i] for i in fs])


def _solve_at(
    ctx: Context,
    tr: Transfer,
    X: np.ndarray,
    env: list[ForceContact] | None,
    fingers: list[ForceContact],
) -> ForceSolution:
    if tr.prehensile:
        return ctx.solver.stabilize(fingers, ctx.mass, ctx.gravity, X[:2], ctx.max_force)
    return ctx.solver.move(
        (env or []) + fingers,
        ctx.mass,
        ctx.gravity,
        X[:2],
        ctx.max_force,
        tr.motion.direction,
        ctx.k_min,
    )


def transfer_feasible(ctx: Context, tr: Transfer, pd: PoseData, fs: FingerSet) -> bool:
    """Transfer test of ``fs`` (monotone: inferred from a known-feasible subset when possible)."""
    if tr.env is None:
        return False
    if fs in tr.feasible:
        return tr.feasible[fs]
    if tr.memo is None:
        tr.memo = ctx.transfer_memo(tr, pd)
    known = tr.memo.get(fs)
    if known is not None:
        ctx.reused += 1
        tr.feasible[fs] = known
        shared = tr.memo.get(("sol", fs))  # type: ignore[call-overload]
        if shared is not None:
            tr.shared[fs] = shared
        return known
    subs = [fs[:i] + fs[i + 1 :] for i in range(len(fs))]
    if any(tr.feasible.get(sub, False) for sub in subs):
        ctx.inferred += 1
        tr.feasible[fs] = tr.memo[fs] = True
        if ctx.margins.is_none:
            return True
        # more fingers may add margin where the subsets' forces are marginal: their own
        # forces at the start (feasibility is known), for the search's ranking
        if ctx.defer_ranking:
            # the subsets' forces as they stand now, read when these are
            known = [tr.solutions[s] for s in subs if s in tr.solutions]
            later = DeferredSolution(functools.partial(_ranking_solve, ctx, tr, pd, fs, known))
            tr.solutions[fs] = tr.memo[("sol", fs)] = later  # type: ignore[index,assignment]
            return True
        if _marginal(ctx, tr, subs):
            sol = unloaded_extension(ctx, tr, pd, fs, subs) if ctx.reuse_unloaded else None
            if sol is None:
                sol = transfer_solve(ctx, tr, pd, fs)
            if ctx.count(sol):
                tr.solutions[fs] = tr.memo[("sol", fs)] = sol  # type: ignore[index]
        return True
    if tr.prehensile and not ctx.force_closure(fs):
        tr.feasible[fs] = False
        return False
    if tr.bound is None:
        tr.bound = ctx.bound(pd, tr.env, None if tr.prehensile else tr.motion.direction)
    if tr.bound.refutes(fs):
        ctx.refuted += 1
        tr.feasible[fs] = False
        return False
    sol = transfer_solve(ctx, tr, pd, fs)
    tr.solutions[fs] = tr.memo[("sol", fs)] = sol  # type: ignore[index]
    tr.feasible[fs] = tr.memo[fs] = ctx.count(sol)
    return tr.feasible[fs]


def _ranking_solve(
    ctx: Context, tr: Transfer, pd: PoseData, fs: FingerSet, subs: list[ForceSolution]
) -> ForceSolution | None:
    """The forces :func:`transfer_feasible` solves for the ranking of the inferred set ``fs``
    (``None`` when the forces of its subsets, ``subs`` as they stood when ``fs`` was tested,
    are not marginal: it would not solve them)."""
    if not _all_marginal(ctx, subs):
        return None
    sol = transfer_solve(ctx, tr, pd, fs)
    ctx.count(sol)
    return sol


def samples_feasible(ctx: Context, tr: Transfer, fs: FingerSet) -> bool:
    """Whether the fingers ``fs`` also realise transfer ``tr`` at its sampled poses after the
    start (``transfer_poses > 1``; the start is :func:`transfer_feasible`'s). Asked lazily:
    by the two-finger build of each motion's best-ranked sets until one passes
    (:mod:`~hierplan.planners.robot_contact.build`), and by the search of the transfers on a
    path it found (an edge that fails is removed and the search runs again), so the poses
    between are solved for few finger sets. Memoised (:meth:`Context.sample_memo`)."""
    if not tr.samples:
        return True
    memo = ctx.sample_memo(tr)
    known = memo.get(fs)
    if known is None:
        known = True
        for k, (X, env) in enumerate(tr.samples):
            if _sample_bound(ctx, tr, k).refutes(fs):
                ctx.refuted += 1
                known = False
                break
            if not ctx.count(_solve_at(ctx, tr, X, env, ctx.fingers_at(X, fs))):
                known = False
                break
        memo[fs] = known
    else:
        ctx.reused += 1
    return known


def _sample_bound(ctx: Context, tr: Transfer, k: int) -> Bound:
    """The start's :class:`Bound` made at sample ``k`` of ``tr`` (its pose and environment
    contacts) when first asked for: it refutes finger sets there without a solve."""
    if tr._sample_bounds is None:
        tr._sample_bounds = [None] * len(tr.samples)
    b = tr._sample_bounds[k]
    if b is None:
        X, env = tr.samples[k]
        at = SimpleNamespace(  # what Context.bound reads of a pose
            X=X, p_W=transform_points(X, ctx._p_O), n_in_W=-rotate_vectors(X[2], ctx._n_O)
        )
        direction = None if tr.prehensile else tr.motion.direction
        b = tr._sample_bounds[k] = ctx.bound(at, env, direction)  # type: ignore[arg-type]
    return b
