"""The robot-contact planner: builds the RCG over a pose path and searches it (paper IV-C).

:func:`plan_robot_contacts` is the stage's entry point ("Algorithm"): it checks the pose path,
classifies every pose's finger sets, adds the nodes, transits and transfers, searches the graph,
explains a failure and solves the forces of the steps of the path found.

Search
    Fewest steps from ``(0, (None, ..))`` to ``(m, (None, ..))``; among those, the most robust
    (the least summed shortfall of each step's margins below ``ROBUST_ENOUGH``, see
    :func:`step_cost`), then the fewest finger contacts summed over the states visited. The
    margins are read from the solutions the graph's tests already have (an answer inferred from
    a feasible subset takes the subset's), so no program is solved for the ranking. The
    minimum-norm forces of the path's steps are then solved for the exact finger sets (unless a
    solve already gave them). Two fingers search the graph of ordered arrangements
    (:class:`~hierplan.planners.robot_contact.graph.RobotContactGraph`); three and more the
    graph of finger sets, grown as its A* search reads it
    (:class:`~hierplan.planners.robot_contact.sets.FingerSetGraph`): the same steps and cost.

Margins
    The stage plans with the scenario's margins (``planner.margin``); when they admit no path it
    plans again with half of them, then without margins (the paper's planner), and keeps the
    first that holds (:meth:`Margins.fallbacks`): a task feasible only without margins still
    plans, and when none holds the reason is the paper planner's. The result records the
    margins that held. Under a time limit the half level gets at most half of the time left,
    and when it runs out the paper's level still runs with the rest.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import networkx as nx
import numpy as np

from hierplan.contacts import ContactState
from hierplan.geometry import Pose
from hierplan.heap import with_frozen_heap
from hierplan.motion import Motion
from hierplan.planners.robot_contact.accessibility import FINGER_RADIUS
from hierplan.planners.robot_contact.build import (
    EdgeCostOf,
    build_arrangement_graph,
    failing_at_samples,
    more_to_test,
    no_path_reason,
    ranked_transfers,
    remove_transfers,
    unstable_end_reason,
)
from hierplan.planners.robot_contact.discretization import (
    Fingers,
    FingerSet,
    Node,
    robot_contact_points,
)
from hierplan.planners.robot_contact.feasibility import (
    Budget,
    BudgetExpiredError,
    Context,
    PoseData,
    Transfer,
    samples_feasible,
    transfer_setup,
    transfer_solve,
)
from hierplan.planners.robot_contact.graph import (
    RobotContactGraph,
)
from hierplan.planners.robot_contact.margins import margin_shortfall, solution_margins
from hierplan.planners.robot_contact.result import (
    EnvironmentStep,
    FingerStep,
    RobotContactCounts,
    RobotContactResult,
    RobotContactStatus,
    RobotContactStep,
    StepKind,
)
from hierplan.planners.robot_contact.sets import (
    SET_SEARCH_FINGERS,
    FingerSetGraph,
    verified_set_path,
)
from hierplan.programs.force_feasibility import ForceFeasibilitySolver, ForceSolution

if TYPE_CHECKING:
    from hierplan.scenario import Margins, Scenario


class PoseNodeLike(Protocol):
    """One node of an object-pose path: a pose and its contact state."""

    pose: Pose
    state: ContactState


def _key(c: Fingers) -> FingerSet:
    return tuple(sorted(p for p in c if p is not None))


def _check_path(poses: Sequence[PoseNodeLike], motions: Sequence[Motion]) -> None:
    if len(poses) < 1:
        raise ValueError("the pose path is empty")
    if len(motions) != len(poses) - 1:
        raise ValueError(
            f"a pose path of {len(poses)} poses needs {len(poses) - 1} motions, got {len(motions)}"
        )
    for j, m in enumerate(motions):
        a, b = np.asarray(poses[j].pose, float), np.asarray(poses[j + 1].pose, float)
        if not (np.allclose(m.X_start, a, atol=1e-9) and np.allclose(m.X_end, b, atol=1e-6)):
            raise ValueError(
                f"motion {j} goes from {np.round(m.X_start, 6).tolist()} to "
                f"{np.round(m.X_end, 6).tolist()}, not from pose {j} to pose {j + 1}"
            )
        if not np.any(m.direction != 0.0):
            raise ValueError(f"motion {j} does not move the object")


@with_frozen_heap
def plan_robot_contacts(
    scenario: Scenario,
    poses: Sequence[PoseNodeLike],
    motions: Sequence[Motion],
    *,
    surface_discretization: int | None = None,
    finger_radius: float = FINGER_RADIUS,
    solver: ForceFeasibilitySolver | None = None,
    time_limit_s: float | None = None,
    margins: Margins | None = None,
) -> RobotContactResult:
    """Builds the robot contact graph over a pose path and searches it (paper IV-C).

    Args:
        scenario: the problem (object, obstacles, fingers, friction, ``max_force``).
        poses: the object-pose path; each item has ``pose`` and ``state``.
        motions: ``motions[j]`` moves the object from ``poses[j]`` to ``poses[j + 1]``.
        surface_discretization: robot contact points; default ``scenario.planner``'s.
        finger_radius: radius of the finger disc of the accessibility test.
        solver: a force solver to reuse (its counters keep running); a new one by default.
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``); the
            result is TIMEOUT when it runs out.
        margins: the margins to plan with first (default: ``scenario.planner.margin``); the
            stage falls back to fewer (module doc).

    Returns:
        The result; its status says whether a path was found, its ``margins`` with which.

    Raises:
        ValueError: for a malformed pose path (length mismatch, motions that do not join the
            poses, a motion that does not move the object).
    """
    t0 = time.perf_counter()
    _check_path(poses, motions)
    solver = solver or ForceFeasibilitySolver()
    if time_limit_s is None:
        time_limit_s = scenario.planner.time_limit_s
    first = scenario.planner.margin if margins is None else margins
    levels = first.fallbacks()
    best: RobotContactResult | None = None
    runs: list[RobotContactResult] = []
    for i, m in enumerate(levels):
        left = time_limit_s - (time.perf_counter() - t0)
        middle = 0 < i < len(levels) - 1
        rc = plan_at_margins(scenario, poses, motions, n_c=surface_discretization,
                      finger_radius=finger_radius, solver=solver,
                      time_limit_s=left / 2 if middle else left, margins=m)  # fmt: skip
        runs.append(rc)
        if rc.status is RobotContactStatus.TIMEOUT and not middle:
            best = best if best else rc
            break
        best = rc  # the first level that holds; if none does, the last's (no margins) reason
        if rc:
            break
    assert best is not None
    return _summed(best, runs, time.perf_counter() - t0)


def _summed(
    rc: RobotContactResult, runs: list[RobotContactResult], time_s: float
) -> RobotContactResult:
    """``rc`` with the solver effort of every run (``runs``) and the whole wall time."""
    if len(runs) == 1:
        return rc
    c = rc.counts
    counts = dataclasses.replace(
        c,
        programs_solved=sum(r.counts.programs_solved for r in runs),
        clarabel_time_s=sum(r.counts.clarabel_time_s for r in runs),
        solver_time_s=sum(r.counts.solver_time_s for r in runs),
    )
    return dataclasses.replace(rc, counts=counts, time_s=time_s, levels_tried=len(runs))


def plan_at_margins(
    scenario: Scenario,
    poses: Sequence[PoseNodeLike],
    motions: Sequence[Motion],
    *,
    n_c: int | None,
    finger_radius: float,
    solver: ForceFeasibilitySolver,
    time_limit_s: float,
    margins: Margins,
) -> RobotContactResult:
    """:func:`plan_robot_contacts` with ``margins`` only: no fallback to fewer.

    ``n_c`` is the surface discretization (default: the scenario's); the other arguments as
    in :func:`plan_robot_contacts`, all required."""
    t0 = time.perf_counter()
    n_c = n_c or scenario.planner.surface_discretization
    points = robot_contact_points(scenario.object.polygon, n_c)
    solved0, clar0, total0 = solver.programs_solved, solver.clarabel_time_s, solver.total_time_s
    ctx = Context(scenario, points, finger_radius, solver, Budget(time_limit_s), margins)
    n = scenario.robot.fingers
    by_sets = n >= SET_SEARCH_FINGERS
    ctx.reuse_unloaded = by_sets  # two-finger plans keep their solves' ranking, bit for bit
    G: RobotContactGraph | FingerSetGraph = RobotContactGraph(n)
    pds: list[PoseData] = []
    transfers: list[Transfer] = []
    counts = {"transit": 0, "transfer": 0}

    def finish(status: RobotContactStatus, reason: str, steps: list[RobotContactStep]):
        if isinstance(G, FingerSetGraph):
            counts["transit"], counts["transfer"] = G.transit_edges, G.transfer_edges
        c = RobotContactCounts(
            nodes=G.number_of_nodes(),
            transit_edges=counts["transit"],
            transfer_edges=counts["transfer"],
            path_nodes=len(steps),
            candidates=len(poses) * (n_c + 1) ** n,
            programs_solved=solver.programs_solved - solved0,
            inferred=ctx.inferred,
            refuted=ctx.refuted,
            reused=ctx.reused,
            unloaded=ctx.unloaded,
            numerical_failures=ctx.numerical_failures,
            clarabel_time_s=solver.clarabel_time_s - clar0,
            solver_time_s=solver.total_time_s - total0,
        )
        return RobotContactResult(
            status, reason, G, steps, c, time.perf_counter() - t0, points=points, margins=margins
        )

    none = (None,) * n
    start, goal = (0, none), (len(poses) - 1, none)
    of = None if ctx.margins.is_none else _step_cost_of(ctx, pds, transfers)
    try:
        if by_sets:
            for j, pn in enumerate(poses):
                pds.append(ctx.pose_data(j, pn.pose, pn.state))
                if ctx.budget.expired():
                    raise BudgetExpiredError
            transfers += [transfer_setup(ctx, j, pds[j], m) for j, m in enumerate(motions)]
            G = FingerSetGraph(ctx, pds, transfers, of, n)
            stop = next(
                ((label, pds[v[0]]) for v, label in ((start, "start"), (goal, "goal"))
                 if v not in G),
                None,
            )  # fmt: skip
        else:
            stop = build_arrangement_graph(ctx, G, poses, motions, counts, of, pds, transfers)
    except BudgetExpiredError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while building the robot contact graph",
            [],
        )
    if stop is not None:
        label, pd = stop
        reason = (
            unstable_end_reason(ctx, pd, label)
            if pd is not None
            else no_path_reason(G, start, transfers, pds, ctx.max_force)
        )
        return finish(RobotContactStatus.NO_PATH, reason, [])
    try:
        if isinstance(G, FingerSetGraph):
            path = verified_set_path(ctx, G)
        else:
            path = verified_path(ctx, G, start, goal, pds, transfers, of)
    except BudgetExpiredError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while searching the robot contact graph",
            [],
        )
    if path is None:
        return finish(
            RobotContactStatus.NO_PATH, no_path_reason(G, start, transfers, pds, ctx.max_force), []
        )
    try:
        steps = _steps(ctx, path, pds, transfers)
    except BudgetExpiredError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while solving the path's forces",
            [],
        )
    if steps is None:
        return finish(
            RobotContactStatus.NO_PATH,
            "a minimum-norm force solve failed on the path found (numerical failure)",
            [],
        )
    return finish(RobotContactStatus.FOUND, "", steps)


def finger_count(v: Node) -> int:
    return sum(x is not None for x in v[1])


def fewest_steps_path(
    G: nx.DiGraph | RobotContactGraph,
    source: Hashable,
    target: Hashable,
    node_cost: Callable[[Hashable], float],
    edge_cost: Callable[[Hashable, Hashable, dict[str, Any]], float] | None = None,
    edge_cost_max: float = 1.0,
) -> list | None:
    """A path with the fewest edges from ``source`` to ``target``; among those, the least
    summed ``(n + 1) edge_cost`` (each in ``[0, edge_cost_max]``) plus ``node_cost`` (>= 0) of
    the nodes after ``source``, ``n`` the largest node cost. ``None`` if there is none.

    ``networkx`` Dijkstra with edge weight ``B + (n + 1) edge_cost(u, v, d) + node_cost(v)``
    for an edge into ``v``, ``B`` larger than any path's summed costs: a path with fewer edges
    always weighs less, so steps come first exactly; an edge cost outweighs a node cost
    of up to ``n`` on its edge. On a
    :class:`~hierplan.planners.robot_contact.graph.RobotContactGraph` the same Dijkstra runs on
    its node numbers (its own ``fewest_steps_path``, same path).

    >>> G = nx.DiGraph([("s", "a"), ("s", "b"), ("a", "t"), ("b", "t"), ("s", "c"), ("c", "d")])
    >>> G.add_edge("d", "t")
    >>> fewest_steps_path(G, "s", "t", lambda v: {"a": 2, "b": 1}.get(v, 0))
    ['s', 'b', 't']
    >>> fewest_steps_path(G, "s", "t", lambda v: {"a": 2, "b": 1}.get(v, 0),
    ...                   lambda u, v, d: 0.5 if v == "b" else 0.0)
    ['s', 'a', 't']
    >>> fewest_steps_path(G, "t", "s", lambda v: 0) is None
    True
    """
    if isinstance(G, RobotContactGraph):
        on_ids = None
        if edge_cost is not None:
            cost_of, label = edge_cost, G.label

            def on_ids(u: int, v: int, d: dict[str, Any]) -> float:
                return cost_of(label(u), label(v), d)

        nc = None if node_cost is finger_count else node_cost
        return G.fewest_steps_path(source, target, nc, on_ids, edge_cost_max)  # type: ignore
    if source not in G or target not in G:
        return None
    cost = {v: node_cost(v) for v in G}
    n = max(cost.values(), default=0.0)
    w_e = (n + 1.0) * edge_cost_max if edge_cost is not None else 0.0
    big = 1.0 + len(cost) * (n + w_e)

    def weight(u: Hashable, v: Hashable, d: dict[str, Any]) -> float:
        if edge_cost is None:
            return big + cost[v]
        return big + (n + 1.0) * edge_cost(u, v, d) + cost[v]

    try:
        return nx.dijkstra_path(G, source, target, weight=weight)
    except nx.NetworkXNoPath:
        return None


def verified_path(
    ctx: Context,
    G: RobotContactGraph,
    start: Node,
    goal: Node,
    pds: Sequence[PoseData],
    transfers: Sequence[Transfer],
    of: EdgeCostOf | None = None,
) -> list[Node] | None:
    """:func:`fewest_steps_path` (ranked with :func:`step_cost` unless the context has no
    margins: the paper's ranking) whose transfers also pass at their sampled poses
    (:func:`~hierplan.planners.robot_contact.feasibility.samples_feasible`): a transfer of the
    path that fails has its edges (every arrangement of its finger set along that motion)
    removed from ``G`` and the search runs again; after a motion's second failure the next
    best-ranked of its transfers are tested too, in doubling batches
    (:func:`~hierplan.planners.robot_contact.build.more_to_test`), and those that fail
    removed with it. ``None`` when no path is left. ``of``: the robustness costs to read
    (:func:`step_cost`'s, memoised; the build's, so its rankings are not computed again)."""
    if of is None and not ctx.margins.is_none:
        of = _step_cost_of(ctx, pds, transfers)
    if of is None:
        cost = None
    else:
        block, pose, sets = G.blocks()
        seen: dict[tuple[int | None, int], float] = {}  # (motion or None, block) -> cost

        def cost(u: int, v: int, d: dict[str, Any]) -> float:
            key = (d.get("motion"), block[v])
            c = seen.get(key)
            if c is None:
                b = key[1]
                c = seen[key] = of(pose[b], sets[b], d)
            return c

    G.weigh(cost)  # once: the removals below leave the other edges' weights as they are
    failures: dict[int, int] = {}  # motion -> transfers of the paths found that failed
    while True:
        path = G.weighted_path(start, goal)
        if path is None or ctx.margins.transfer_poses <= 1:
            return path
        bad = None
        for u, v in itertools.pairwise(path):
            d = G.edge_data(u, v)
            if d.get("kind") == "transfer" and not samples_feasible(
                ctx, transfers[d["motion"]], _key(v[1])
            ):
                bad = (u[0], v[0], d["motion"], _key(v[1]))
                break
        if bad is None:
            return path
        j, k, motion, fs = bad
        tr = transfers[motion]
        failures[motion] = failures.get(motion, 0) + 1
        count = more_to_test(failures[motion])
        more = ranked_transfers(tr, j, of, without=fs) if count else []
        remove_transfers(G, tr, j, k, [fs, *failing_at_samples(ctx, tr, more, count)])


def step_cost(
    ctx: Context, pds: Sequence[PoseData], transfers: Sequence[Transfer]
) -> Callable[[Node, Node, dict[str, Any]], float]:
    """The robustness cost of an RCG edge for :func:`fewest_steps_path`: the
    :func:`~hierplan.planners.robot_contact.margins.margin_shortfall` of the forces of the
    step it makes (a transfer's at its start, a transit's holding the state reached), from the
    solutions the tests have (their own, or shared from an equal pose). A finger set answered
    without forces (inferred from a feasible subset) takes the best of its subsets'; none known
    at all: 0. Memoised per pose or motion and finger set.
    """
    of = _step_cost_of(ctx, pds, transfers)

    def cost(u: Node, v: Node, d: dict[str, Any]) -> float:
        return of(v[0], _key(v[1]), d)

    return cost


def _step_cost_of(
    ctx: Context, pds: Sequence[PoseData], transfers: Sequence[Transfer]
) -> Callable[[int, FingerSet, dict[str, Any]], float]:
    """:func:`step_cost` of an edge into finger set ``fs`` at pose ``j`` with attributes ``d``:
    ``of(j, fs, d)``. Memoised per pose or motion and finger set, subsets included."""
    by_pose: dict[int, dict[FingerSet, float]] = {}
    by_motion: dict[int, dict[FingerSet, float]] = {}

    def margins_of(src: PoseData | Transfer, memo: dict[FingerSet, float], fs: FingerSet) -> float:
        c = memo.get(fs)
        if c is not None:
            return c
        sol = src.solutions.get(fs)
        if sol is None:
            sol = src.shared.get(fs)
        if sol is not None and sol.feasible:
            c = margin_shortfall(solution_margins(ctx, sol))
        elif fs:
            c = min([margins_of(src, memo, fs[:i] + fs[i + 1 :]) for i in range(len(fs))])
        else:
            c = 0.0
        memo[fs] = c
        return c

    def of(j: int, fs: FingerSet, d: dict[str, Any]) -> float:
        if d.get("kind") == "transfer":
            motion = d["motion"]
            memo = by_motion.get(motion)
            if memo is None:
                memo = by_motion[motion] = {}
            c = memo.get(fs)
            return c if c is not None else margins_of(transfers[motion], memo, fs)
        memo = by_pose.get(j)
        if memo is None:
            memo = by_pose[j] = {}
        c = memo.get(fs)
        return c if c is not None else margins_of(pds[j], memo, fs)

    return of


# --------------------------------------------------------------------------------- steps


def _steps(
    ctx: Context, path: list[Node], pds: list[PoseData], transfers: list[Transfer]
) -> list[RobotContactStep] | None:
    out = []
    prev: Node | None = None
    for node in path:
        j, c = node
        fs = _key(c)
        pd = pds[j]
        if prev is None or prev[0] == j:
            sol = pd.solutions.get(fs)
            if sol is None or not sol.feasible:
                sol = ctx.stabilize(pd, fs)
                pd.solutions[fs] = sol
                ctx.count(sol)
            if not sol.feasible:
                return None
            kind: StepKind = "start" if prev is None else "transit"
            out.append(_make_step(ctx, kind, pd, pd, c, sol, None))
        else:
            tr = transfers[prev[0]]
            a = pds[prev[0]]
            sol = tr.solutions.get(fs)
            if sol is None or not sol.feasible:
                sol = transfer_solve(ctx, tr, a, fs)
                tr.solutions[fs] = sol
                ctx.count(sol)
            if not sol.feasible:
                return None
            out.append(_make_step(ctx, "transfer", pd, a, c, sol, tr))
        prev = node
    return out


def _make_step(
    ctx: Context,
    kind: StepKind,
    pd: PoseData,
    at: PoseData,
    c: Fingers,
    sol: ForceSolution,
    tr: Transfer | None,
) -> RobotContactStep:
    """A step at pose ``pd`` whose contacts and forces ``sol`` act at pose ``at``."""
    fingers = []
    for p in c:
        if p is None:
            fingers.append(None)
            continue
        pt = ctx.points[p]
        fingers.append(FingerStep(p, pt.edge, pt.s, at.p_W[p].copy(), np.array(sol.force(f"c{p}"))))
    env_contacts = tr.env if tr is not None else at.env
    env = tuple(
        EnvironmentStep(e.name.rsplit(":", 1)[0], e.p_W.copy(), np.array(sol.force(e.name)), e.mode)
        for e in env_contacts
    )
    fric, force = solution_margins(ctx, sol, sol.f_C)  # the plan's forces, as written
    k = None if tr is None or tr.prehensile else sol.k
    mg = ctx.mass * ctx.gravity
    margins = {
        "friction": None if fric is None else float(fric),
        "force": None if force is None else float(force),
        "k": None if k is None or mg <= 0.0 else float(k) / mg,
    }
    return RobotContactStep(
        kind=kind,
        pose_index=pd.index,
        pose=pd.X.copy(),
        state=pd.state,
        fingers=tuple(fingers),
        environment=env,
        motion=None if tr is None else tr.motion,
        motion_type=None if tr is None else tr.report_type,
        k=k,
        margins=margins,
    )
