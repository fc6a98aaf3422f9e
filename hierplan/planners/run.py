"""The bookkeeping of one planning run, shared by the hierarchical and the combined planner.

A :class:`Run` holds the clock of the run's time budget, the progress callback, the per-stage
tallies and the attempts; :func:`run_object_contact_stage` and :func:`run_object_pose_stage` run
the first two stages once each, tallied on it; :func:`pose_stage_failed` books a failed
object-pose run (the prefix or state pair banned from later contact paths, paper II's
backtracking); :func:`keep_failure` picks the failure a run reports.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hierplan.plan_file import Failure, PlanParams, PlanStats
from hierplan.planners.result import (
    MAX_RECORDED_ATTEMPTS,
    STAGES,
    Attempt,
    Backtracking,
    PlanResult,
    PlanStatus,
    ProgressCallback,
    ProgressEvent,
    StageTally,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.object_contact import ObjectContactResult
    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.planners.robot_contact import RobotContactResult
    from hierplan.scenario import Scenario


def derived_seed(seed: int, *keys: int) -> int:
    """A seed derived from ``seed`` and integer ``keys`` (``numpy.random.SeedSequence``).

    >>> derived_seed(0, 1, 2) == derived_seed(0, 1, 2) != derived_seed(0, 2, 1)
    True
    """
    return int(np.random.SeedSequence([int(seed), *map(int, keys)]).generate_state(1)[0])


class Clock:
    def __init__(self, limit_s: float) -> None:
        self.t0 = time.perf_counter()
        self.limit_s = float(limit_s)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        return self.limit_s - self.elapsed()

    def expired(self) -> bool:
        return self.remaining() <= 0.0


class Run:
    """State shared by the parts of one run: clock, progress, tallies, attempts."""

    def __init__(self, scenario: Scenario, params: PlanParams, progress: ProgressCallback | None):
        self.scenario = scenario
        self.params = params
        self.clock = Clock(scenario.planner.time_limit_s)
        self.progress = progress
        self.tally = {s: StageTally() for s in STAGES}
        self.attempts: list[Attempt] = []
        self.attempts_total = 0
        self.backtracks = 0
        self.started: dict[str, int] = {}
        self.ungraspable_paths = 0  # contact paths through the free state, skipped

    def start(self, stage: str, message: str) -> None:
        self.started[stage] = self.started.get(stage, 0) + 1
        if self.progress is not None:
            self.progress(
                ProgressEvent(
                    stage,
                    "start",
                    self.started[stage],
                    message,
                    self.clock.elapsed(),
                    self.clock.limit_s,
                )
            )

    def done(self, stage: str, ok: bool, message: str) -> None:
        if self.progress is not None:
            self.progress(
                ProgressEvent(
                    stage,
                    "done",
                    self.started.get(stage, 0),
                    message,
                    self.clock.elapsed(),
                    self.clock.limit_s,
                    ok,
                )
            )

    def record(self, attempt: Attempt) -> None:
        self.attempts_total += 1
        if len(self.attempts) < MAX_RECORDED_ATTEMPTS:
            self.attempts.append(attempt)

    def stats(self, extra: dict[str, Any] | None = None) -> PlanStats:
        return PlanStats(
            self.tally["object_contact"].stats(),
            self.tally["object_pose"].stats(),
            self.tally["robot_contact"].stats(),
            self.backtracks,
            self.clock.elapsed(),
            extra or {},
        )

    def result(
        self,
        status: PlanStatus,
        failure: Failure | None,
        contact_path: Sequence[ContactState] = (),
        oc: ObjectContactResult | None = None,
        op: ObjectPoseResult | None = None,
        rc: RobotContactResult | None = None,
        extra: dict[str, Any] | None = None,
    ) -> PlanResult:
        return PlanResult(
            status=status,
            scenario=self.scenario,
            params=self.params,
            failure=failure,
            stats=self.stats(extra),
            attempts=list(self.attempts),
            attempts_total=self.attempts_total,
            contact_path=list(contact_path),
            object_contact=oc,
            object_pose=op,
            robot_contact=rc,
        )


def plan_params(scenario: Scenario, planner: str) -> PlanParams:
    p = scenario.planner
    return PlanParams(
        planner,
        p.poses_per_state,
        p.surface_discretization,
        p.random_seed,
        {
            "time_limit_s": p.time_limit_s,
            "prehensile": p.prehensile,
            "contact_tolerance": p.contact_tolerance,
            "margin": p.margin.to_dict(),
        },
    )


def layer_links(op: ObjectPoseResult, layer: int) -> int:
    """How many OPG edges join a pose of ``layer`` and one of ``layer + 1`` (either way)."""
    G = op.graph
    return sum(
        1
        for u, v in G.edges
        if {G.nodes[u]["node"].layer, G.nodes[v]["node"].layer} == {layer, layer + 1}
    )


def reached_layer(op: ObjectPoseResult) -> int:
    """The highest layer of an OPG reachable from its start node (``-1`` without a start)."""
    import networkx as nx

    G = op.graph
    starts = [n for n, d in G.nodes(data=True) if d["node"].kind == "start"]
    if not starts:
        return -1
    reach = nx.descendants(G, starts[0]) | {starts[0]}
    return max(G.nodes[n]["node"].layer for n in reach)


def with_parameters(
    scenario: Scenario,
    seed: int | None = None,
    poses_per_state: int | None = None,
    surface_discretization: int | None = None,
    time_limit_s: float | None = None,
    margin: Any = None,
) -> Scenario:
    """``scenario`` with planner parameters overridden (``None`` keeps the scenario's).

    ``margin`` is a :class:`~hierplan.scenario_types.Margins` or a number or text that
    :func:`~hierplan.scenario_types.parse_margins` reads (starting from the scenario's margins).

    Raises:
        ValueError: for values out of range (the ranges of the scenario format).
    """
    checks = (
        ("seed", seed, lambda v: isinstance(v, int) and 0 <= v <= 2**32 - 1, "an integer >= 0"),
        (
            "poses_per_state",
            poses_per_state,
            lambda v: isinstance(v, int) and v >= 1,
            "an integer >= 1",
        ),
        (
            "surface_discretization",
            surface_discretization,
            lambda v: isinstance(v, int) and v >= 3,
            "an integer >= 3",
        ),
        ("time_limit_s", time_limit_s, lambda v: float(v) > 0, "a number > 0"),
    )
    for name, value, ok, what in checks:
        if value is not None and (isinstance(value, bool) or not ok(value)):
            raise ValueError(f"{name} must be {what}, got {value!r}")
    from hierplan.scenario_types import Margins, parse_margins

    if margin is not None and not isinstance(margin, Margins):
        if isinstance(margin, bool) or not isinstance(margin, int | float | str):
            raise ValueError(f"margin must be Margins, a number or text, got {margin!r}")
        try:
            margin = parse_margins(str(margin), scenario.planner.margin)
        except ValueError as exc:
            raise ValueError(f"margin: {exc}") from None
    return scenario.with_planner(
        margin=margin,
        random_seed=seed,
        poses_per_state=poses_per_state,
        surface_discretization=surface_discretization,
        time_limit_s=None if time_limit_s is None else float(time_limit_s),
    )


_STAGE_DEPTH = {"object_contact": 0, "object_pose": 1, "robot_contact": 2}


def run_object_contact_stage(
    run: Run, scenario: Scenario, seed: int, checker: Any, contact_search: str
) -> tuple[ObjectContactResult, float]:
    """Runs the object-contact stage once, tallied and reported on ``run``.

    Returns the result and the time its transition witnesses took so far (inside its ``time_s``).
    """
    from hierplan.planners.object_contact import plan_object_contacts

    run.start("object_contact", "building the object-contact graph")
    oc = plan_object_contacts(
        scenario,
        seed=seed,
        time_limit_s=max(run.clock.remaining(), 1e-3),
        checker=checker,
        search=contact_search,
    )
    t = run.tally["object_contact"]
    t.attempts = 1
    t.nodes = oc.graph.number_of_nodes()
    t.path_nodes = len(oc.path)
    t.time_s = oc.time_s
    t.programs_solved = oc.programs_solved
    t.extra = {"states_generated": oc.states_generated, "edges": oc.graph.number_of_edges()}
    witness_s0 = 0.0 if oc.transitions is None else oc.transitions.time_s
    contact_search_tally(run, oc, witness_s0)
    run.record(Attempt("object_contact", 0, 0, 0, bool(oc), oc.reason, oc.time_s))
    run.done(
        "object_contact",
        bool(oc),
        f"{t.nodes} states, path of {t.path_nodes}" if oc else oc.reason,
    )
    return oc, witness_s0


def contact_paths(
    run: Run,
    oc: ObjectContactResult | None,
    contact_path: Sequence[ContactState] | None,
    banned: set | None,
    banned_edges: set,
) -> Iterator[tuple[list[ContactState], Guidance]]:
    """The contact paths a planner tries, best first, each with its :class:`Guidance`.

    From the object-contact result: its piece paths (each distinct sequence of pieces once;
    ``banned`` prefixes and ``banned_edges`` read as the iteration goes); or the one fixed
    ``contact_path`` without guidance.
    """
    if oc is None:
        yield list(contact_path), Guidance()
        return
    free = oc.transitions.free if oc.transitions is not None else None
    tests: list = []  # the graspability test, built when a path first has a free piece

    def grasp_test() -> Callable[[Any], bool] | None:
        if not tests:
            tests.append(graspable(run.scenario))
        return tests[0]

    for pieces in oc.piece_paths(banned, banned_edges, run.clock.expired):
        grasp = grasp_test() if any(not p.state for p in pieces) else None
        if grasp is not None and grasp.closing_pairs == 0:  # type: ignore[attr-defined]
            run.ungraspable_paths += 1  # the robot can hold the object nowhere: skip
            continue
        if free is None:
            from hierplan.planners.object_contact import free_intervals

            free = free_intervals(run.scenario)
        yield [p.state for p in pieces], Guidance.of(run.scenario, oc, pieces, free, grasp)


@dataclass(frozen=True)
class Guidance:
    """What the object-contact stage knows of a contact path that the object-pose stage uses.

    Attributes:
        admissible: ``admissible(i, X)``: whether pose ``X`` lies in the piece of layer ``i``
            (its contacts in the free intervals the piece path means; ``None``: any pose).
        witnesses: per transition ``i -> i + 1``, the object-contact stage's transition
            witness (a checked connection) or ``None``; ``None`` when there are none.
    """

    admissible: Callable[[int, Any], bool] | None = None
    witnesses: list | None = None
    split: tuple[bool, ...] = ()

    def bans(self, lo: int, hi: int) -> bool:
        """Whether a failure over layers ``lo .. hi - 1`` may be banned by states: none of
        them is a piece of a split state."""
        return not any(self.split[lo:hi])

    @staticmethod
    def of(
        scenario: Scenario,
        oc: ObjectContactResult,
        pieces: Sequence,
        free: Any,
        grasp: Callable[[Any], bool] | None | str = "build",
    ) -> Guidance:
        """The guidance of piece path ``pieces`` of ``oc`` (``free``: the free intervals).

        A pose of a split state must lie in its piece; a pose of the free state must be
        graspable (:func:`graspable`), since the robot holds the object there alone.
        """
        from hierplan.planners.object_contact import pieces_at

        split = [any(k is not None for k in p.intervals) for p in pieces]
        if grasp == "build":
            grasp = graspable(scenario)
        if all(p.state for p in pieces):
            grasp = None

        def admissible(i: int, X: Any) -> bool:
            if not pieces[i].state:
                return grasp is None or grasp(X)
            if not split[i]:
                return True
            return pieces_at(scenario, free, pieces[i].state, X)[0] == pieces[i]

        witnesses = None
        if oc.transitions is not None:
            pairs = zip(pieces[:-1], pieces[1:], strict=True)
            witnesses = [oc.transitions.find(p, q) for p, q in pairs]
        return Guidance(admissible if any(split) or grasp else None, witnesses, tuple(split))


GRASP_SET_LIMIT = 5000
"""The most candidate finger sets the graspability test enumerates; beyond it (many fingers on a
fine discretisation) there is no test, as the planner had none for more than two fingers."""


def graspable(scenario: Scenario) -> Callable[[Any], bool] | None:
    """A test of whether the robot can hold the object alone at a pose: some set of two up to
    ``robot.fingers`` of the surface points (the robot-contact stage's discretisation) is
    accessible there (their finger discs clear of every obstacle), holds the object against
    gravity with forces within ``max_force`` (eqs. 1-2, fingers only), and force-closes with
    the finger friction, which every prehensile move needs (paper II: "for any stable set of
    robot contacts, ... possibly subject to additional constraints such as force closure").
    The friction and the force bound are the nominal ones, without margins: the test keeps
    poses out of the object-pose stage, and a grasp that holds only without margins must stay
    possible (the robot-contact stage falls back to it). Force closure does not depend on the
    pose: the closing sets are found once. ``None`` (no test) when the sets to enumerate exceed
    :data:`GRASP_SET_LIMIT`.
    """
    import itertools
    import math

    import numpy as np

    from hierplan.contacts import FREE
    from hierplan.planners.robot_contact import (
        accessible_points,
        is_force_closure,
        robot_contact_points,
    )

    n = scenario.robot.fingers
    if n < 2:
        return None
    poly = scenario.object.polygon
    points = robot_contact_points(poly, scenario.planner.surface_discretization)
    N = len(points)
    if sum(math.comb(N, k) for k in range(2, n + 1)) > GRASP_SET_LIMIT:
        return None
    p_O = np.array([c.p_O for c in points])
    n_O = np.array([c.n_O for c in points])
    mu = scenario.robot.friction
    max_force = scenario.robot.max_force
    sets = [
        fs
        for k in range(2, n + 1)
        for fs in itertools.combinations(range(N), k)
        if is_force_closure(p_O[list(fs)], -n_O[list(fs)], mu, poly.radius)
    ]

    from hierplan.geometry import rotate_vectors
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver, finger_contact

    solver = ForceFeasibilitySolver()
    holding: dict[tuple, bool] = {}

    def holds(theta: float, fs: tuple[int, ...]) -> bool:
        """Whether the set ``fs`` holds the object against gravity within ``max_force`` at
        orientation ``theta`` (eqs. 1-2 with its fingers and no environment; the answer does
        not depend on the position; memoised)."""
        key = (round(theta % (2.0 * np.pi), 6), fs)
        if key not in holding:
            R_p = rotate_vectors(theta, p_O[list(fs)])
            R_n = rotate_vectors(theta, -n_O[list(fs)])
            contacts = [finger_contact(f"f{k}", R_p[k], R_n[k], mu) for k in range(len(fs))]
            sol = solver.stabilize(
                contacts, scenario.object.mass, scenario.gravity, np.zeros(2), max_force
            )
            holding[key] = bool(sol.feasible)
        return holding[key]

    def test(X: Any) -> bool:
        if not sets:
            return False
        ok = accessible_points(scenario, X, FREE, points)
        theta = float(X[2])
        return any(all(ok[i] for i in fs) and holds(theta, fs) for fs in sets)

    test.closing_pairs = len(sets)  # type: ignore[attr-defined]
    return test


def run_object_pose_stage(
    run: Run,
    scenario: Scenario,
    cpath: Sequence[ContactState],
    ci: int,
    r: int,
    seed: int,
    checker: Any,
    guidance: Guidance | None = None,
) -> ObjectPoseResult:
    """Runs the object-pose stage on contact path ``ci`` (resample ``r``), tallied on ``run``.

    Resample 0 uses ``seed``; resample ``r > 0`` the seed :func:`derived_seed` gives.
    ``guidance`` keeps the layers in their pieces and reuses the transition witnesses.
    """
    from hierplan.planners.object_pose import plan_object_poses

    op_seed = seed if r == 0 else derived_seed(seed, ci, r)
    run.start(
        "object_pose",
        f"contact path {ci + 1} ({len(cpath)} states), "
        + ("first sample" if r == 0 else f"resample {r} (seed {op_seed})"),
    )
    op = plan_object_poses(
        scenario,
        cpath,
        seed=op_seed,
        poses_per_state=scenario.planner.poses_per_state,
        time_limit_s=max(run.clock.remaining(), 1e-3),
        checker=checker,
        admissible=None if guidance is None else guidance.admissible,
        witnesses=None if guidance is None else guidance.witnesses,
    )
    t = run.tally["object_pose"]
    t.attempts += 1
    t.time_s += op.time_s
    t.programs_solved += op.counts.validity_programs
    t.nodes, t.path_nodes = op.counts.nodes, op.counts.path_graph_nodes
    t.extra = {"path_poses": op.counts.path_nodes, "edges": op.counts.edges}
    run.record(Attempt("object_pose", ci, r, 0, bool(op), op.reason, op.time_s))
    run.done(
        "object_pose",
        bool(op),
        f"{op.counts.nodes} nodes, path of {op.counts.path_graph_nodes}" if op else op.reason,
    )
    return op


def pose_stage_failed(
    run: Run,
    bt: Backtracking,
    op: ObjectPoseResult,
    cpath: Sequence[ContactState],
    ci: int,
    r: int,
    last_failure: Failure | None,
    banned: set,
    banned_edges: set,
    guidance: Guidance | None = None,
) -> Failure:
    """Books a failed object-pose run: the failure kept, the prefix or state pair banned from
    later contact paths (first samples only), one backtrack. Returns the failure to keep.

    Bans name states, so none is made through a layer that ``guidance`` keeps in one piece of
    a split state: another piece path through the same states may pass (:meth:`Guidance.bans`).
    """
    kept = keep_failure(
        last_failure,
        Failure("object_pose", f"contact path {ci + 1} ({path_text(cpath)}): {op.reason}"),
    )
    far = reached_layer(op)
    if bt.prune_failed_prefixes and r == 0 and 0 <= far < len(cpath) - 1:
        g = guidance or Guidance()
        if layer_links(op, far) == 0:
            if g.bans(far, far + 2):
                banned_edges.add(frozenset(cpath[far : far + 2]))
        elif g.bans(0, far + 2):
            banned.add(tuple(cpath[: far + 2]))
    run.backtracks += 1
    return kept


def contact_search_tally(run: Run, oc: ObjectContactResult | None, witness_s0: float) -> None:
    """Brings the object-contact tally up to date: the search for further contact paths looks
    for transition witnesses while the planner backtracks, and that time is the stage's too
    (``witness_s0``: the witness time already inside ``oc.time_s``)."""
    if oc is None:
        return
    t = run.tally["object_contact"]
    w = oc.transitions
    t.time_s = oc.time_s + (0.0 if w is None else w.time_s - witness_s0)
    if w is not None:
        t.extra.update(edges_checked=w.checked, edges_witnessed=w.found)


def no_path_tried(run: Run) -> str:
    """Why no contact path reached the object-pose stage."""
    if run.ungraspable_paths:
        r = run.scenario.robot
        return (
            f"every contact-state path passes through the free state, where the robot cannot "
            f"hold the object: no {r.fingers if r.fingers > 1 else 2} or fewer surface points "
            f"force-close with finger friction "
            f"{r.friction:g} ({run.ungraspable_paths} path(s) skipped)"
        )
    return "no contact-state path was tried"


def keep_failure(current: Failure | None, new: Failure) -> Failure:
    """The failure a run reports: the first one at the deepest stage reached.

    >>> a, b = Failure("object_pose", "a"), Failure("robot_contact", "b")
    >>> keep_failure(keep_failure(keep_failure(None, a), b), Failure("robot_contact", "c")).reason
    'b'
    """
    if current is None or _STAGE_DEPTH[new.stage] > _STAGE_DEPTH[current.stage]:
        return new
    return current


def path_text(path: Sequence[ContactState]) -> str:
    from hierplan.contacts import state_to_str

    if len(path) <= 4:
        return " -> ".join(state_to_str(s) for s in path)
    return f"{state_to_str(path[0])} -> ... -> {state_to_str(path[-1])}, {len(path)} states"


def timeout_result(
    run: Run,
    stage: str,
    path: Sequence[ContactState],
    oc: ObjectContactResult | None,
    op: ObjectPoseResult | None,
    rc: RobotContactResult | None,
    reason: str | None = None,
) -> PlanResult:
    why = reason or f"time limit of {run.clock.limit_s:g} s reached"
    return run.result(PlanStatus.TIMEOUT, Failure(stage, why), path, oc, op, rc)  # type: ignore[arg-type]
