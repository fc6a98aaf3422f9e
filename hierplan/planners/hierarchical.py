"""The hierarchical planner (paper II and IV): object contacts, then object poses, then robot
contacts, with backtracking.

:func:`plan` is the entry point of the whole planner (``planner="hierarchical"`` here,
``"combined"`` for the baseline of :mod:`hierplan.planners.combined`). The hierarchical run:

1. **Object contacts.** :func:`~hierplan.planners.object_contact.plan_object_contacts` builds
   the OCG and gives the best contact-state path ``pi_oc`` (``contact_search``: ``robust`` by
   default, realisable transitions and robust states first; ``bfs``, the paper's fewest
   transitions).
2. **Object poses.** :func:`~hierplan.planners.object_pose.plan_object_poses` builds the OPG
   along the contact path and gives a pose path ``pi_op`` with one motion per step.
3. **Robot contacts.** :func:`~hierplan.planners.robot_contact.plan_robot_contacts` builds the
   RCG along the pose path and gives the steps (start, transits, transfers) with their forces.

Backtracking (paper II: "if we fail to find a path in the final search, we backtrack to find
different solutions in the previous searches"), bounded by :class:`Backtracking`:

* the robot-contact stage fails: try the OPG's next pose path
  (:meth:`~hierplan.planners.object_pose.ObjectPoseResult.next_path`), up to
  ``max_pose_paths`` per graph; then resample the OPG with a derived seed
  (:func:`derived_seed`), up to ``max_resamples`` times; then move to the next contact path;
* the object-pose stage fails: move to the next contact-state path. Contact paths come from
  :meth:`~hierplan.planners.object_contact.ObjectContactResult.paths`, best first in the
  object-contact stage's ranking, over its piece graph.

Infeasible motions: when the robot-contact graph has no transfer edge at all for motion ``j``
of a pose path (no finger set stabilisable at both poses realises it, reachable or not:
:func:`failed_motion`), that motion (its type and end poses,
:func:`~hierplan.planners.object_pose.motion_key`) fails whatever precedes it. It is remembered
for the run: later pose paths avoid the OPG edges through it (``next_path(avoid=...)``), and a
pose path that still contains it (the first one of a resampled OPG) is skipped without running
the robot-contact stage (``pose_paths_skipped`` in the stage's statistics; a backtrack).
When the motion's transfers exist but the fingers reachable before it have none of them, the
next pose paths of the same OPG avoid it (another way to it is unlikely to reach other fingers);
later OPGs may use it again.

When nothing works, the failure reported is the first one at the deepest stage reached (the
first robot-contact failure if any robot-contact search ran); the plan file lists every attempt.

Failed prefixes (``prune_failed_prefixes``): the number of simple contact paths grows
exponentially with their length, so failures are remembered. When the first OPG of a contact
path gets no further than state ``f`` (its reachable layers end there), the prefix
``S_0 .. S_f+1`` is recorded as failed, or, when the OPG has no edge at all between the poses
of ``S_f`` and ``S_f+1``, the pair of states itself. When every robot-contact attempt on a contact
path fails, the prefix up to the deepest layer the robot contacts could not reach is recorded.
No later contact path containing a failed prefix (or pair) is tried: the prefixes and pairs are
passed back to the object-contact result's path iterator, which avoids them from then on. This
is a heuristic: the paths skipped share the layers that could not be passed, but a later state
can in principle change the poses of earlier layers.

Every stage gets what is left of ``time_limit_s``; a stage that times out ends the run with
status ``timeout``. Seeds: the object-contact stage and the first OPG of every contact path use
``seed``; resample ``r`` of contact path ``c`` uses ``derived_seed(seed, c, r)``. The same seed
gives the same plan.

Statistics (:class:`~hierplan.plan_file.PlanStats`): per stage ``nodes`` and ``path_nodes`` are
those of the graph that produced the plan (or of the last one built when there is no plan),
``time_s`` and ``programs_solved`` add up over every attempt; ``backtracks`` counts every return
to an earlier stage (a failed object-pose or robot-contact run, or a skipped pose path).
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hierplan.plan_file import (
    Failure,
    Plan,
    PlanContact,
    PlanParams,
    PlanStats,
    StageStats,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.object_contact import ObjectContactResult
    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.planners.robot_contact import RobotContactResult
    from hierplan.scenario import Scenario

PLANNERS = ("hierarchical", "combined")
STAGES = ("object_contact", "object_pose", "robot_contact")
MAX_RECORDED_ATTEMPTS = 200
"""Attempts kept in a result (and its plan file); the count of all of them is always kept."""


class PlanStatus(enum.Enum):
    """Outcome of a planning run."""

    SUCCESS = "success"
    NO_PLAN = "no_plan"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class Backtracking:
    """Bounds of the backtracking search.

    Attributes:
        max_contact_paths: contact-state paths tried.
        max_pose_paths: pose paths tried per OPG (the first and the next ones).
        max_resamples: OPGs built again with derived seeds per contact path, after the first.
        prune_failed_prefixes: skip contact paths that begin with a prefix the OPG could not
            get through (see the module docstring).
    """

    max_contact_paths: int = 200
    max_pose_paths: int = 3
    max_resamples: int = 2
    prune_failed_prefixes: bool = True


@dataclass(frozen=True)
class ProgressEvent:
    """A stage starting or finishing, for progress displays.

    Attributes:
        stage: ``object_contact``, ``object_pose``, ``robot_contact`` or ``combined``.
        phase: ``start`` or ``done``.
        attempt: how many times this stage has started so far (1 for the first).
        message: what is being done (``start``) or what came out (``done``).
        elapsed_s: wall time since the run began.
        time_limit_s: the run's budget.
        ok: for ``done`` events, whether the stage succeeded.
    """

    stage: str
    phase: str
    attempt: int
    message: str
    elapsed_s: float
    time_limit_s: float
    ok: bool = True


ProgressCallback = Callable[[ProgressEvent], None]


@dataclass(frozen=True)
class Attempt:
    """One stage run during the search.

    Attributes:
        stage: the stage.
        contact_path: index of the contact path tried (0 = the OCG's own).
        sample: OPG sample index (0 = first, ``r`` = resample ``r``).
        pose_path: rank of the pose path (0 = the OPG's shortest).
        ok: whether the stage succeeded.
        reason: the stage's reason when it did not.
        time_s: the stage's wall time.
    """

    stage: str
    contact_path: int
    sample: int
    pose_path: int
    ok: bool
    reason: str
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "stage": self.stage,
            "contact_path": self.contact_path,
            "sample": self.sample,
            "pose_path": self.pose_path,
            "ok": self.ok,
            "reason": self.reason,
            "time_s": self.time_s,
        }


@dataclass
class StageTally:
    """Running totals of one stage over the attempts of a run."""

    nodes: int = 0
    path_nodes: int = 0
    time_s: float = 0.0
    programs_solved: int = 0
    attempts: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def stats(self) -> StageStats:
        return StageStats(
            self.nodes,
            self.path_nodes,
            self.time_s,
            self.programs_solved,
            {"attempts": self.attempts, **self.extra},
        )


@dataclass
class PlanResult:
    """Outcome of :func:`plan`; truthy iff a plan was found.

    Attributes:
        status: SUCCESS, NO_PLAN or TIMEOUT.
        scenario: the scenario planned (with the parameters used).
        params: the parameters, as the plan file records them.
        failure: the stage that failed last and its reason (``None`` on success).
        stats: per-stage counts and times, backtracks, total time.
        attempts: the stage runs, in order (the first :data:`MAX_RECORDED_ATTEMPTS`).
        attempts_total: how many stage runs there were.
        contact_path: the contact-state path of the plan (or the last one tried).
        object_contact: the object-contact result.
        object_pose: the object-pose result of the plan (or the last one).
        robot_contact: the robot-contact result of the plan (or the last one).
    """

    status: PlanStatus
    scenario: Scenario
    params: PlanParams
    failure: Failure | None
    stats: PlanStats
    attempts: list[Attempt] = field(default_factory=list)
    attempts_total: int = 0
    contact_path: list[ContactState] = field(default_factory=list)
    object_contact: ObjectContactResult | None = None
    object_pose: ObjectPoseResult | None = None
    robot_contact: RobotContactResult | None = None
    extra_stats: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.status is PlanStatus.SUCCESS

    @property
    def stage(self) -> str | None:
        """The stage that failed, or ``None``."""
        return None if self.failure is None else self.failure.stage

    @property
    def reason(self) -> str:
        return "" if self.failure is None else self.failure.reason

    @property
    def time_s(self) -> float:
        return self.stats.total_time_s

    @property
    def backtracks(self) -> int:
        return self.stats.backtracks

    def to_plan_file(self) -> Plan:
        """The plan file (:class:`~hierplan.plan_file.Plan`) of this result."""
        from hierplan.contacts import state_to_list

        extra = {
            "attempts": [a.to_dict() for a in self.attempts],
            "attempts_total": self.attempts_total,
        }
        if self and self.robot_contact is not None:
            frag = self.robot_contact.plan_fragment()
            d = {
                "format": "hierplan.plan/1",
                "scenario": self.scenario.name,
                "status": self.status.value,
                "failure": None,
                "params": self.params.to_dict(),
                "stats": self.stats.to_dict(),
                "contact_states": frag["contact_states"],
                "steps": frag["steps"],
            }
            return Plan.from_dict({**extra, **d})
        states = tuple(
            tuple(PlanContact(**pc) for pc in state_to_list(s)) for s in self.contact_path
        )
        return Plan(
            scenario=self.scenario.name,
            status=self.status.value,  # type: ignore[arg-type]
            failure=self.failure,
            params=self.params,
            stats=self.stats,
            contact_states=states,
            steps=(),
            extra=extra,
        )


# ------------------------------------------------------------------------------- helpers


def derived_seed(seed: int, *keys: int) -> int:
    """A seed derived from ``seed`` and integer ``keys`` (``numpy.random.SeedSequence``).

    >>> derived_seed(0, 1, 2) == derived_seed(0, 1, 2) != derived_seed(0, 2, 1)
    True
    """
    return int(np.random.SeedSequence([int(seed), *map(int, keys)]).generate_state(1)[0])


class _Clock:
    def __init__(self, limit_s: float) -> None:
        self.t0 = time.perf_counter()
        self.limit_s = float(limit_s)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        return self.limit_s - self.elapsed()

    def expired(self) -> bool:
        return self.remaining() <= 0.0


class _Run:
    """State shared by the parts of one run: clock, progress, tallies, attempts."""

    def __init__(self, scenario: Scenario, params: PlanParams, progress: ProgressCallback | None):
        self.scenario = scenario
        self.params = params
        self.clock = _Clock(scenario.planner.time_limit_s)
        self.progress = progress
        self.tally = {s: StageTally() for s in STAGES}
        self.attempts: list[Attempt] = []
        self.attempts_total = 0
        self.backtracks = 0
        self.started: dict[str, int] = {}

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


def _params(scenario: Scenario, planner: str) -> PlanParams:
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


def robot_failure_layer(op: ObjectPoseResult, rc: RobotContactResult) -> int:
    """The contact-path layer of the first pose the robot contacts could not reach.

    From the RCG's start node the reachable nodes end at some pose ``j`` of the pose path; the
    result is the layer of pose ``j + 1`` (the last layer when the goal pose was reached but not
    with the fingers released), ``-1`` when the graph has no start node.
    """
    import networkx as nx

    G = rc.graph
    n = len(op.path)
    starts = [v for v in G.nodes if v[0] == 0 and all(c is None for c in v[1])]
    if not starts:
        return -1
    reach = nx.descendants(G, starts[0]) | {starts[0]}
    far = max(j for j, _ in reach)
    return op.path[min(far + 1, n - 1)].layer


def failed_motion(op: ObjectPoseResult, rc: RobotContactResult) -> tuple[int, bool] | None:
    """The motion of ``op``'s pose path where ``rc`` failed, and whether no finger set at all
    realises it.

    From the RCG's start node the reachable nodes end at some pose ``j``: motion ``j`` (to pose
    ``j + 1``) could not be made. When the RCG has no transfer edge at all from pose ``j`` to
    ``j + 1`` (the RCG tests every finger set stabilisable at both poses, reachable or not), it
    fails for any fingers, whatever came before it (``True``); otherwise its transfers exist
    but the fingers reachable at pose ``j`` have none of them (``False``). ``None`` when the
    goal pose was reached but not with the fingers released, or the RCG has no start node.
    """
    import networkx as nx

    G = rc.graph
    n = len(op.path)
    starts = [v for v in G.nodes if v[0] == 0 and all(c is None for c in v[1])]
    if not starts:
        return None
    reach = nx.descendants(G, starts[0]) | {starts[0]}
    far = max(j for j, _ in reach)
    if far >= n - 1:
        return None
    return far, not any(u[0] == far and v[0] == far + 1 for u, v in G.edges)


def first_bad_motion(op: ObjectPoseResult, keys: set[tuple]) -> int | None:
    """Index of the first motion of ``op``'s pose path whose
    :func:`~hierplan.planners.object_pose.motion_key` is in ``keys`` (``None`` if none)."""
    if not keys:
        return None
    from hierplan.planners.object_pose import motion_key

    return next((j for j, m in enumerate(op.motions) if motion_key(m) in keys), None)


def reached_layer(op: ObjectPoseResult) -> int:
    """The highest layer of an OPG reachable from its start node (``-1`` without a start)."""
    import networkx as nx

    G = op.graph
    starts = [n for n, d in G.nodes(data=True) if d["node"].kind == "start"]
    if not starts:
        return -1
    reach = nx.descendants(G, starts[0]) | {starts[0]}
    return max(G.nodes[n]["node"].layer for n in reach)


# ---------------------------------------------------------------------------------- plan


def plan(
    scenario: Scenario,
    *,
    planner: str = "hierarchical",
    seed: int | None = None,
    poses_per_state: int | None = None,
    surface_discretization: int | None = None,
    time_limit_s: float | None = None,
    progress: ProgressCallback | None = None,
    backtracking: Backtracking | None = None,
    contact_path: Sequence[ContactState] | None = None,
    contact_search: str = "robust",
) -> PlanResult:
    """Plans a scenario: the whole planner (paper II, IV), hierarchical or combined.

    Arguments left ``None`` take the scenario's ``planner`` block.

    Args:
        scenario: the problem.
        planner: ``hierarchical`` (this module) or ``combined`` (the baseline of paper V,
            :mod:`hierplan.planners.combined`).
        seed: seed of every random choice; the same seed gives the same plan.
        poses_per_state: object poses sampled per contact state.
        surface_discretization: robot contact points on the object boundary.
        time_limit_s: wall-clock budget of the whole run (> 0).
        progress: called when a stage starts and when it finishes.
        backtracking: bounds of the backtracking search.
        contact_path: follow only this contact-state path instead of planning object contacts
            (the paper's Tables I-II fix one).
        contact_search: how the object-contact stage ranks contact paths: ``robust``
            (default) or the paper's ``bfs``
            (:func:`~hierplan.planners.object_contact.plan_object_contacts`).

    Returns:
        A :class:`PlanResult`; :meth:`PlanResult.to_plan_file` gives the plan file.

    Raises:
        ValueError: for an unknown planner or out-of-range parameters.
    """
    from hierplan.planners.object_contact import SEARCHES

    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")
    if contact_search not in SEARCHES:
        raise ValueError(
            f"unknown contact search {contact_search!r}; choose one of {', '.join(SEARCHES)}"
        )
    scenario = with_parameters(
        scenario, seed, poses_per_state, surface_discretization, time_limit_s
    )
    if planner == "combined":
        from hierplan.planners.combined import plan_combined

        return plan_combined(
            scenario,
            contact_path=contact_path,
            progress=progress,
            backtracking=backtracking,
            contact_search=contact_search,
        )
    return plan_hierarchical(
        scenario,
        contact_path=contact_path,
        progress=progress,
        backtracking=backtracking,
        contact_search=contact_search,
    )


def with_parameters(
    scenario: Scenario,
    seed: int | None = None,
    poses_per_state: int | None = None,
    surface_discretization: int | None = None,
    time_limit_s: float | None = None,
) -> Scenario:
    """``scenario`` with planner parameters overridden (``None`` keeps the scenario's).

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
    return scenario.with_planner(
        random_seed=seed,
        poses_per_state=poses_per_state,
        surface_discretization=surface_discretization,
        time_limit_s=None if time_limit_s is None else float(time_limit_s),
    )


def plan_hierarchical(
    scenario: Scenario,
    *,
    contact_path: Sequence[ContactState] | None = None,
    progress: ProgressCallback | None = None,
    backtracking: Backtracking | None = None,
    contact_search: str = "robust",
) -> PlanResult:
    """The hierarchical planner with backtracking (module docstring), parameters from
    ``scenario.planner``.

    Args:
        scenario: the problem.
        contact_path: follow only this contact-state path (the object-contact stage is not
            run; its statistics stay zero but for ``path_nodes``), as the paper's Tables I-II
            do with their fixed 9-state path.
        progress: called when a stage starts and finishes.
        backtracking: bounds of the backtracking search.
        contact_search: ``robust`` or ``bfs``, the object-contact stage's ranking of paths.
    """
    from hierplan.planners.object_contact import OCGStatus
    from hierplan.planners.object_pose import OPGStatus, motion_key
    from hierplan.planners.robot_contact import RobotContactStatus, plan_robot_contacts
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver
    from hierplan.programs.geometric_validity import ValidityChecker

    bt = backtracking or Backtracking()
    run = _Run(scenario, _params(scenario, "hierarchical"), progress)
    p = scenario.planner
    seed = p.random_seed
    checker = ValidityChecker(scenario)
    solver = ForceFeasibilitySolver()

    # ------------------------------------------------------------ object contacts
    oc = None
    witness_s0 = 0.0  # witness time inside oc.time_s
    if contact_path is None:
        oc, witness_s0 = run_object_contact_stage(run, scenario, seed, checker, contact_search)
        if not oc:
            status = PlanStatus.TIMEOUT if oc.status is OCGStatus.TIMEOUT else PlanStatus.NO_PLAN
            return run.result(status, Failure("object_contact", oc.reason), oc=oc)

    # ------------------------------------------------ object poses and robot contacts
    banned: set[tuple[ContactState, ...]] = set()
    banned_edges: set[frozenset[ContactState]] = set()
    bad_motions: set[tuple] = set()  # motion keys no finger set can realise
    skipped = 0  # pose paths skipped for such a motion
    last_failure: Failure | None = None  # the first failure at the deepest stage
    last_op: ObjectPoseResult | None = None
    last_rc: RobotContactResult | None = None
    if oc is not None:
        last_path: list[ContactState] = list(oc.path)
        paths: Iterator[list[ContactState]] = oc.paths(
            banned if bt.prune_failed_prefixes else None, banned_edges, run.clock.expired
        )
    else:
        last_path = list(contact_path)
        paths = iter([last_path])
        run.tally["object_contact"].path_nodes = len(last_path)
    n_paths = 0
    for ci, cpath in enumerate(paths):
        if ci >= bt.max_contact_paths:
            break
        n_paths += 1
        last_path = cpath
        if ci > 0:
            run.tally["object_contact"].path_nodes = len(cpath)
            contact_search_tally(run, oc, witness_s0)
        rc_fail_layer = -1  # deepest contact-path layer a robot-contact failure reached
        for r in range(bt.max_resamples + 1):
            if run.clock.expired():
                return _timeout(run, "object_pose", last_path, oc, last_op, last_rc)
            op = run_object_pose_stage(run, scenario, cpath, ci, r, seed, checker)
            last_op = op
            if op.status is OPGStatus.TIMEOUT:
                return _timeout(run, "object_pose", cpath, oc, op, last_rc, op.reason)
            if not op:
                last_failure = pose_stage_failed(
                    run, bt, op, cpath, ci, r, last_failure, banned, banned_edges
                )
                break  # the pose stage failed: next contact path
            # ------------------------------------------ robot contacts on pose paths
            k = 0  # pose paths given to the robot-contact stage from this OPG
            tried_motions: set[tuple] = set()  # where the robot contacts stopped, in this OPG
            while True:
                bad = first_bad_motion(op, bad_motions)
                if bad is not None:
                    # a motion the robot contacts cannot realise with any fingers: skip the
                    # pose path without running the stage, and avoid it in this graph
                    skipped += 1
                    run.tally["robot_contact"].extra["pose_paths_skipped"] = skipped
                    run.backtracks += 1
                    rc_fail_layer = max(rc_fail_layer, op.path[bad + 1].layer)
                    nxt = op.next_path(op.edges_through(bad_motions))
                    run.tally["object_pose"].time_s += nxt.time_s
                    if not nxt:
                        break
                    op = last_op = nxt
                    run.tally["object_pose"].path_nodes = op.counts.path_graph_nodes
                    continue
                if run.clock.expired():
                    return _timeout(run, "robot_contact", cpath, oc, op, last_rc)
                run.start(
                    "robot_contact",
                    f"pose path {k + 1} of contact path {ci + 1} ({len(op.path)} poses)",
                )
                rc = plan_robot_contacts(
                    scenario,
                    op.path,
                    op.motions,
                    surface_discretization=p.surface_discretization,
                    solver=solver,
                    time_limit_s=max(run.clock.remaining(), 1e-3),
                )
                last_rc = rc
                t = run.tally["robot_contact"]
                t.attempts += 1
                t.time_s += rc.time_s
                t.programs_solved += rc.counts.programs_solved
                t.nodes, t.path_nodes = rc.counts.nodes, rc.counts.path_nodes
                t.extra = {
                    "transit_edges": rc.counts.transit_edges,
                    "transfer_edges": rc.counts.transfer_edges,
                    "candidates": rc.counts.candidates,
                    "inferred": rc.counts.inferred,
                    "reused": rc.counts.reused,
                    "clarabel_time_s": t.extra.get("clarabel_time_s", 0.0)
                    + rc.counts.clarabel_time_s,
                    "pose_paths_skipped": skipped,
                }
                run.record(Attempt("robot_contact", ci, r, k, bool(rc), rc.reason, rc.time_s))
                run.done(
                    "robot_contact",
                    bool(rc),
                    f"{rc.counts.nodes} nodes, path of {rc.counts.path_nodes}" if rc else rc.reason,
                )
                if rc:
                    return run.result(PlanStatus.SUCCESS, None, cpath, oc, op, rc)
                if rc.status is RobotContactStatus.TIMEOUT:
                    return _timeout(run, "robot_contact", cpath, oc, op, rc, rc.reason)
                last_failure = keep_failure(
                    last_failure,
                    Failure(
                        "robot_contact",
                        f"pose path {k + 1} of contact path {ci + 1} ({_path_text(cpath)}): "
                        f"{rc.reason}",
                    ),
                )
                rc_fail_layer = max(rc_fail_layer, robot_failure_layer(op, rc))
                stop = failed_motion(op, rc)
                if stop is not None:
                    key = motion_key(op.motions[stop[0]])
                    # no fingers at all: avoided from now on; else: in this graph's next paths
                    (bad_motions if stop[1] else tried_motions).add(key)
                run.backtracks += 1
                k += 1
                if k >= bt.max_pose_paths:
                    break
                nxt = op.next_path(op.edges_through(bad_motions | tried_motions))
                run.tally["object_pose"].time_s += nxt.time_s
                if not nxt:
                    break
                op = last_op = nxt
                run.tally["object_pose"].path_nodes = op.counts.path_graph_nodes
        if bt.prune_failed_prefixes and 0 <= rc_fail_layer < len(cpath) - 1:
            banned.add(tuple(cpath[: rc_fail_layer + 1]))
    if last_failure is None:
        last_failure = Failure("object_pose", "no contact-state path was tried")
    if run.clock.expired():
        return _timeout(run, last_failure.stage, last_path, oc, last_op, last_rc)
    tried = (
        f"; tried {n_paths} contact-state path(s)"
        + (
            f" (the most allowed, {bt.max_contact_paths})"
            if n_paths >= bt.max_contact_paths
            else ""
        )
        + (f", {len(banned)} failed prefix(es) pruned" if banned else "")
        + (f", {len(banned_edges)} unjoinable state pair(s) pruned" if banned_edges else "")
    )
    return run.result(
        PlanStatus.NO_PLAN,
        Failure(last_failure.stage, last_failure.reason + tried),
        last_path,
        oc,
        last_op,
        last_rc,
    )


_STAGE_DEPTH = {"object_contact": 0, "object_pose": 1, "robot_contact": 2}


def run_object_contact_stage(
    run: _Run, scenario: Scenario, seed: int, checker: Any, contact_search: str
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


def run_object_pose_stage(
    run: _Run,
    scenario: Scenario,
    cpath: Sequence[ContactState],
    ci: int,
    r: int,
    seed: int,
    checker: Any,
) -> ObjectPoseResult:
    """Runs the object-pose stage on contact path ``ci`` (resample ``r``), tallied on ``run``.

    Resample 0 uses ``seed``; resample ``r > 0`` the seed :func:`derived_seed` gives.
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
    run: _Run,
    bt: Backtracking,
    op: ObjectPoseResult,
    cpath: Sequence[ContactState],
    ci: int,
    r: int,
    last_failure: Failure | None,
    banned: set,
    banned_edges: set,
) -> Failure:
    """Books a failed object-pose run: the failure kept, the prefix or state pair banned from
    later contact paths (first samples only), one backtrack. Returns the failure to keep."""
    kept = keep_failure(
        last_failure,
        Failure("object_pose", f"contact path {ci + 1} ({_path_text(cpath)}): {op.reason}"),
    )
    far = reached_layer(op)
    if bt.prune_failed_prefixes and r == 0 and 0 <= far < len(cpath) - 1:
        if layer_links(op, far) == 0:
            banned_edges.add(frozenset(cpath[far : far + 2]))
        else:
            banned.add(tuple(cpath[: far + 2]))
    run.backtracks += 1
    return kept


def contact_search_tally(run: _Run, oc: ObjectContactResult | None, witness_s0: float) -> None:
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


def keep_failure(current: Failure | None, new: Failure) -> Failure:
    """The failure a run reports: the first one at the deepest stage reached.

    >>> a, b = Failure("object_pose", "a"), Failure("robot_contact", "b")
    >>> keep_failure(keep_failure(keep_failure(None, a), b), Failure("robot_contact", "c")).reason
    'b'
    """
    if current is None or _STAGE_DEPTH[new.stage] > _STAGE_DEPTH[current.stage]:
        return new
    return current


def _path_text(path: Sequence[ContactState]) -> str:
    from hierplan.contacts import state_to_str

    if len(path) <= 4:
        return " -> ".join(state_to_str(s) for s in path)
    return f"{state_to_str(path[0])} -> ... -> {state_to_str(path[-1])}, {len(path)} states"


def _timeout(
    run: _Run,
    stage: str,
    path: Sequence[ContactState],
    oc: ObjectContactResult | None,
    op: ObjectPoseResult | None,
    rc: RobotContactResult | None,
    reason: str | None = None,
) -> PlanResult:
    why = reason or f"time limit of {run.clock.limit_s:g} s reached"
    return run.result(PlanStatus.TIMEOUT, Failure(stage, why), path, oc, op, rc)  # type: ignore[arg-type]
