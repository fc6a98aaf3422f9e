"""The combined baseline planner (paper V, after Maeda et al.): object poses and robot contacts
searched in one graph.

Like the hierarchical planner it follows a contact-state path from the object-contact stage and
samples object poses along it with the object-pose stage (the same OPG: the same samples,
transitions and contact-preserving motions). Unlike it, it does not first commit to one pose
path: its graph has a node ``(pose, fingers)`` for every pose of the OPG (and every waypoint
inside an OPG connection) and every accessible, stabilisable finger assignment, transit edges
within each pose and transfer edges along every OPG motion, and it is searched once from
``(start, no fingers)`` to ``(goal, no fingers)``.

So that the comparison with the hierarchical planner measures the hierarchy and nothing else,
every test is the robot-contact stage's own: its robot contact points, accessibility, per-pose
classification of finger sets (with the same inference from subsets and the same refutation
bounds), its transfer tests (eq. 3, prehensile grasps, contact modes from the OPG's motions),
its force solver, its margins (``planner.margin``, and none when they admit no path) and its
search criterion (fewest steps, then the most robust, then fewest finger contacts; on a graph
this large the search runs on the edges of the fewest-steps paths, and the forces that only
rank an inferred transfer are solved when it weighs them: the same path). Those are
internal functions of :mod:`hierplan.planners.robot_contact` and
:mod:`hierplan.planners.object_pose`, used here on purpose; the tests of this module exercise
them. Once a path is found, its pose sequence is turned into a pose path with motions (the
OPG's own extraction, angles kept continuous) and the robot-contact stage computes the steps
and their minimum-norm forces along it; that time is part of the combined planner's.

Contact paths are tried as by the hierarchical planner (the object-contact result's
:meth:`~hierplan.planners.object_contact.ObjectContactResult.paths`, best first, with the same
pruning after an OPG failure) unless one is given.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hierplan.heap import with_frozen_heap
from hierplan.plan_file import Failure
from hierplan.planners.result import (
    Attempt,
    Backtracking,
    PlanResult,
    PlanStatus,
    ProgressCallback,
)
from hierplan.planners.run import (
    Run,
    contact_paths,
    contact_search_tally,
    keep_failure,
    no_path_tried,
    path_text,
    plan_params,
    pose_stage_failed,
    run_object_contact_stage,
    run_object_pose_stage,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.planners.robot_contact import RobotContactGraph
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver
    from hierplan.scenario import Margins, Scenario


@dataclass
class CombinedGraph:
    """The combined graph of one OPG and its search.

    Attributes:
        graph: the graph
            (:class:`~hierplan.planners.robot_contact.graph.RobotContactGraph`; nodes
            ``(pose index, fingers)``; its ``to_networkx()`` has the edge attribute ``kind``,
            ``transit`` or ``transfer``).
        poses: pose index -> ``(key, pose, state)``; ``key`` is ``("node", u)`` for OPG node
            ``u`` or ``("waypoint", u, v, k)`` for waypoint ``k`` of OPG edge ``(u, v)``.
        path: the nodes of the path found (empty if none).
        opg_path: the OPG nodes the path's poses pass through (empty if none).
        transit_edges: undirected transit pairs.
        transfer_edges: directed transfer edges.
        motions: motions tested for transfers.
        transfers: the transfer tests of those motions, in order (their answers and forces).
        programs_solved: force programs solved.
        timed_out: whether the budget ran out while building.
        time_s: wall time of construction and search.
    """

    graph: RobotContactGraph
    poses: list[tuple[tuple, np.ndarray, ContactState]]
    path: list[Any]
    opg_path: list[Any]
    transit_edges: int
    transfer_edges: int
    motions: int
    transfers: list[Any]
    programs_solved: int
    timed_out: bool
    time_s: float

    @property
    def nodes(self) -> int:
        return self.graph.number_of_nodes()


def build_combined_graph(
    scenario: Scenario,
    op: ObjectPoseResult,
    *,
    surface_discretization: int | None = None,
    solver: ForceFeasibilitySolver | None = None,
    time_limit_s: float | None = None,
    margins: Margins | None = None,
    defer_ranking: bool = True,
) -> CombinedGraph:
    """Builds the combined graph over every pose and motion of ``op``'s OPG and searches it.

    Args:
        scenario: the problem.
        op: an object-pose result whose graph has a start and a goal node.
        surface_discretization: robot contact points (default: the scenario's).
        solver: the force solver (a new one by default).
        time_limit_s: budget of construction and search.
        margins: the margins of the force programs (default: ``scenario.planner.margin``).
        defer_ranking: solve the forces that only rank a transfer set inferred feasible when
            the search weighs its edge (:class:`~hierplan.planners.robot_contact.Context`);
            the same path, fewer programs.
    """
    from hierplan.planners import object_pose as opm
    from hierplan.planners import robot_contact as rcm
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver

    t0 = time.perf_counter()
    solver = solver or ForceFeasibilitySolver()
    solved0 = solver.programs_solved
    n_c = surface_discretization or scenario.planner.surface_discretization
    points = rcm.robot_contact_points(scenario.object.polygon, n_c)
    limit = scenario.planner.time_limit_s if time_limit_s is None else time_limit_s
    ctx = rcm.Context(scenario, points, rcm.FINGER_RADIUS, solver, rcm.Budget(limit), margins)
    ctx.defer_ranking = defer_ranking  # the search weighs its fewest-steps paths' edges only
    n = scenario.robot.fingers
    G = rcm.RobotContactGraph(n)
    opg = op.graph
    counts = {"transit": 0, "transfer": 0}
    index: dict[tuple, int] = {}
    poses: list[tuple[tuple, np.ndarray, ContactState]] = []
    pds: list[Any] = []
    transfers: list[Any] = []
    motions = 0

    def pose(key: tuple, X: np.ndarray, state: ContactState) -> int:
        if key in index:
            return index[key]
        j = len(poses)
        index[key] = j
        poses.append((key, np.asarray(X, dtype=float), state))
        pd = ctx.pose_data(j, X, state)
        ctx.classify(pd, n)
        pds.append(pd)
        rcm.add_pose_nodes(G, pd, n, counts)
        return j

    timed_out = False
    start = goal = None
    try:
        for u, data in opg.nodes(data=True):
            node = data["node"]
            j = pose(("node", u), node.pose, node.state)
            if node.kind == "start":
                start = j
            elif node.kind == "goal":
                goal = j
        for u, v in opg.edges:
            nodes, ms = opm.extract_path(scenario, opg, [u, v])
            keys = [("node", u)]
            keys += [("waypoint", u, v, k) for k in range(1, len(nodes) - 1)]
            keys.append(("node", v))
            js = [pose(key, pn.pose, pn.state) for key, pn in zip(keys, nodes, strict=True)]
            for k, m in enumerate(ms):
                a, b = pds[js[k]], pds[js[k + 1]]
                tr = rcm.transfer_setup(ctx, motions, a, m)
                transfers.append(tr)
                motions += 1
                rcm.add_transfer_edges(ctx, G, tr, a, b, n, counts)
    except rcm.BudgetExpiredError:
        timed_out = True
    path: list[Any] = []
    opg_path: list[Any] = []
    if not timed_out and start is not None and goal is not None:
        none = (None,) * n
        try:
            found = rcm.verified_path(ctx, G, (start, none), (goal, none), pds, transfers)
        except rcm.BudgetExpiredError:
            found, timed_out = None, True
        if found is not None:
            path = found
            for j, _ in found:
                key = poses[j][0]
                if key[0] == "node" and (not opg_path or opg_path[-1] != key[1]):
                    opg_path.append(key[1])
    return CombinedGraph(
        graph=G,
        poses=poses,
        path=path,
        opg_path=opg_path,
        transit_edges=counts["transit"],
        transfer_edges=counts["transfer"],
        motions=motions,
        transfers=transfers,
        programs_solved=solver.programs_solved - solved0,
        timed_out=timed_out,
        time_s=time.perf_counter() - t0,
    )


@with_frozen_heap
def plan_combined(
    scenario: Scenario,
    *,
    contact_path: Sequence[ContactState] | None = None,
    progress: ProgressCallback | None = None,
    backtracking: Backtracking | None = None,
    contact_search: str = "robust",
) -> PlanResult:
    """The combined baseline (module docstring), parameters from ``scenario.planner``.

    Args:
        scenario: the problem.
        contact_path: follow this contact-state path (e.g. the hierarchical planner's) instead
            of planning object contacts.
        progress: called when a stage starts and finishes.
        backtracking: bounds on contact paths and OPG resamples (pose paths are not tried one
            by one: the combined graph holds them all).
        contact_search: ``robust`` or ``bfs``, the object-contact stage's ranking of paths.

    Returns:
        A :class:`~hierplan.planners.result.PlanResult` with planner ``combined``; its
        ``stats.extra["combined"]`` has the combined graph's nodes, path nodes, programs solved
        and time (OPG construction included), the figures of the paper's Table II.
    """
    from hierplan.planners.object_contact import OCGStatus
    from hierplan.planners.object_pose import OPGStatus, extract_path
    from hierplan.planners.robot_contact import plan_robot_contacts
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver
    from hierplan.programs.geometric_validity import ValidityChecker

    bt = backtracking or Backtracking()
    run = Run(scenario, plan_params(scenario, "combined"), progress)
    p = scenario.planner
    seed = p.random_seed
    checker = ValidityChecker(scenario)
    solver = ForceFeasibilitySolver()
    combined: dict[str, Any] = {"nodes": 0, "path_nodes": 0, "time_s": 0.0, "programs_solved": 0}

    def extra() -> dict[str, Any]:
        return {"combined": dict(combined)}

    oc = None
    witness_s0 = 0.0  # witness time inside oc.time_s
    if contact_path is None:
        oc, witness_s0 = run_object_contact_stage(run, scenario, seed, checker, contact_search)
        if not oc:
            status = PlanStatus.TIMEOUT if oc.status is OCGStatus.TIMEOUT else PlanStatus.NO_PLAN
            return run.result(status, Failure("object_contact", oc.reason), oc=oc, extra=extra())
    else:
        run.tally["object_contact"].path_nodes = len(contact_path)
    banned: set = set()
    banned_edges: set = set()
    paths = contact_paths(
        run, oc, contact_path, banned if bt.prune_failed_prefixes else None, banned_edges
    )

    last_failure: Failure | None = None  # the first failure at the deepest stage
    last_path: list[ContactState] = []
    last_op = None
    for ci, (cpath, guidance) in enumerate(paths):
        if ci >= bt.max_contact_paths:
            break
        last_path = list(cpath)
        run.tally["object_contact"].path_nodes = len(cpath)
        contact_search_tally(run, oc, witness_s0)
        for r in range(bt.max_resamples + 1):
            if run.clock.expired():
                return _timeout(run, "object_pose", last_path, oc, last_op, extra())
            op = run_object_pose_stage(run, scenario, cpath, ci, r, seed, checker, guidance)
            last_op = op
            combined["time_s"] += op.time_s
            if op.status is OPGStatus.TIMEOUT:
                return _timeout(run, "object_pose", cpath, oc, op, extra(), op.reason)
            if not op:
                last_failure = pose_stage_failed(
                    run, bt, op, cpath, ci, r, last_failure, banned, banned_edges, guidance
                )
                break
            # ------------------------------------------------------------ one graph
            run.start(
                "combined",
                f"{op.counts.nodes} OPG nodes x finger contacts of contact path {ci + 1}",
            )
            cg_s, cg_n = 0.0, 0  # over the margin levels built
            for m in (p.margin, p.margin.none())[: 1 if p.margin.is_none else 2]:
                cg = build_combined_graph(
                    scenario,
                    op,
                    surface_discretization=p.surface_discretization,
                    solver=solver,
                    time_limit_s=max(run.clock.remaining(), 1e-3),
                    margins=m,
                )
                cg_s, cg_n = cg_s + cg.time_s, cg_n + cg.programs_solved
                if cg.path or cg.timed_out:
                    break
            combined["nodes"] = cg.nodes
            combined["time_s"] += cg_s
            combined["programs_solved"] += cg_n
            combined["path_nodes"] = len(cg.path)
            combined["transit_edges"] = cg.transit_edges
            combined["transfer_edges"] = cg.transfer_edges
            combined["motions"] = cg.motions
            ok = bool(cg.path)
            why = (
                "time limit reached while building the combined graph"
                if cg.timed_out
                else "no path from (start, no fingers) to (goal, no fingers) in the combined "
                f"graph ({cg.nodes} nodes over {len(cg.poses)} poses)"
            )
            run.record(Attempt("combined", ci, r, 0, ok, "" if ok else why, cg_s))
            run.done(
                "combined",
                ok,
                f"{cg.nodes} nodes, path of {len(cg.path)}" if ok else why,
            )
            if cg.timed_out:
                return _timeout(run, "robot_contact", cpath, oc, op, extra(), why)
            if not ok:
                last_failure = keep_failure(
                    last_failure,
                    Failure("robot_contact", f"contact path {ci + 1} ({path_text(cpath)}): {why}"),
                )
                run.backtracks += 1
                continue
            # --------------------------------------------- steps along the path found
            path_nodes, motions = extract_path(scenario, op.graph, cg.opg_path)
            run.start("robot_contact", f"forces along the {len(path_nodes)} poses found")
            rc = plan_robot_contacts(
                scenario,
                path_nodes,
                motions,
                surface_discretization=p.surface_discretization,
                solver=solver,
                time_limit_s=max(run.clock.remaining(), 1e-3),
                margins=m,
            )
            t = run.tally["robot_contact"]
            t.attempts += 1
            t.time_s += cg_s + rc.time_s
            t.programs_solved += cg_n + rc.counts.programs_solved
            t.nodes, t.path_nodes = cg.nodes, len(cg.path)
            t.extra = {"steps_time_s": rc.time_s, "steps_path_nodes": rc.counts.path_nodes}
            combined["time_s"] += rc.time_s
            combined["programs_solved"] += rc.counts.programs_solved
            run.record(Attempt("robot_contact", ci, r, 0, bool(rc), rc.reason, rc.time_s))
            run.done("robot_contact", bool(rc), f"{len(rc.steps)} steps" if rc else rc.reason)
            if rc:
                return run.result(PlanStatus.SUCCESS, None, cpath, oc, op, rc, extra())
            last_failure = keep_failure(
                last_failure,
                Failure("robot_contact", f"steps along the combined path: {rc.reason}"),
            )
            run.backtracks += 1
    if last_failure is None:
        last_failure = Failure("object_pose", no_path_tried(run))
    if run.clock.expired():
        return _timeout(run, last_failure.stage, last_path, oc, last_op, extra())
    return run.result(PlanStatus.NO_PLAN, last_failure, last_path, oc, last_op, None, extra())


def _timeout(
    run: Run,
    stage: str,
    path: Sequence[ContactState],
    oc: Any,
    op: Any,
    extra: dict[str, Any],
    reason: str | None = None,
) -> PlanResult:
    why = reason or f"time limit of {run.clock.limit_s:g} s reached"
    return run.result(PlanStatus.TIMEOUT, Failure(stage, why), path, oc, op, None, extra)  # type: ignore[arg-type]
