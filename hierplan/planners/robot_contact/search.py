"""The robot-contact planner: builds the RCG over a pose path and searches it (paper IV-C).

:func:`plan_robot_contacts` is the stage's entry point ("Algorithm"): it checks the pose path,
classifies every pose's finger sets, adds the nodes, transits and transfers, searches the graph,
explains a failure and solves the forces of the steps of the path found.

Search
    Fewest steps from ``(0, (None, ..))`` to ``(m, (None, ..))``; among those, the fewest finger
    contacts summed over the states visited (no forces are needed to rank paths, so no program is
    solved for it). The minimum-norm forces of the path's steps are then solved for the exact
    finger sets (unless a solve already gave them).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, Protocol

import networkx as nx
import numpy as np

from hierplan.contacts import ContactState, state_to_str
from hierplan.geometry import Pose
from hierplan.motion import Motion
from hierplan.planners.robot_contact.accessibility import FINGER_RADIUS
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
    transfer_setup,
    transfer_solve,
)
from hierplan.planners.robot_contact.graph import add_pose_nodes, add_transfer_edges
from hierplan.planners.robot_contact.result import (
    EnvironmentStep,
    FingerStep,
    RobotContactCounts,
    RobotContactResult,
    RobotContactStatus,
    RobotContactStep,
    StepKind,
)
from hierplan.programs.force_feasibility import ForceFeasibilitySolver, ForceSolution

if TYPE_CHECKING:
    from hierplan.scenario import Scenario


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


def plan_robot_contacts(
    scenario: Scenario,
    poses: Sequence[PoseNodeLike],
    motions: Sequence[Motion],
    *,
    surface_discretization: int | None = None,
    finger_radius: float = FINGER_RADIUS,
    solver: ForceFeasibilitySolver | None = None,
    time_limit_s: float | None = None,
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

    Returns:
        The result; its status says whether a path was found.

    Raises:
        ValueError: for a malformed pose path (length mismatch, motions that do not join the
            poses, a motion that does not move the object).
    """
    t0 = time.perf_counter()
    _check_path(poses, motions)
    n_c = surface_discretization or scenario.planner.surface_discretization
    points = robot_contact_points(scenario.object.polygon, n_c)
    solver = solver or ForceFeasibilitySolver()
    solved0, clar0, total0 = solver.programs_solved, solver.clarabel_time_s, solver.total_time_s
    if time_limit_s is None:
        time_limit_s = scenario.planner.time_limit_s
    ctx = Context(scenario, points, finger_radius, solver, Budget(time_limit_s))
    n = scenario.robot.fingers
    G = nx.DiGraph()
    pds: list[PoseData] = []
    transfers: list[Transfer] = []
    counts = {"transit": 0, "transfer": 0}

    def finish(status: RobotContactStatus, reason: str, steps: list[RobotContactStep]):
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
            numerical_failures=ctx.numerical_failures,
            clarabel_time_s=solver.clarabel_time_s - clar0,
            solver_time_s=solver.total_time_s - total0,
        )
        return RobotContactResult(
            status, reason, G, steps, c, time.perf_counter() - t0, points=points
        )

    try:
        for j, pn in enumerate(poses):
            pd = ctx.pose_data(j, pn.pose, pn.state)
            ctx.classify(pd, n)
            pds.append(pd)
            add_pose_nodes(G, pd, n, counts)
            if ctx.budget.expired():
                raise BudgetExpiredError
        for j, m in enumerate(motions):
            tr = transfer_setup(ctx, j, pds[j], m)
            transfers.append(tr)
            add_transfer_edges(ctx, G, tr, pds[j], pds[j + 1], n, counts)
    except BudgetExpiredError:
        return finish(
            RobotContactStatus.TIMEOUT,
            f"time limit of {time_limit_s:g} s reached while building the robot contact graph",
            [],
        )

    none = (None,) * n
    start, goal = (0, none), (len(poses) - 1, none)
    for node, label in ((start, "start"), (goal, "goal")):
        if node not in G:
            pd = pds[node[0]]
            sol = pd.solutions.get(())  # None when the answer was shared (force_key)
            if sol is None:
                sol = ctx.stabilize(pd, ())
            why = f" ({sol.reason})" if sol.reason else ""
            return finish(
                RobotContactStatus.NO_PATH,
                f"the {label} pose {np.round(pd.X, 4).tolist()} is not statically stable without "
                f"fingers in contact state {state_to_str(pd.state)}{why}",
                [],
            )
    path = fewest_steps_path(G, start, goal, finger_count)
    if path is None:
        return finish(
            RobotContactStatus.NO_PATH, _no_path_reason(G, start, transfers, pds, ctx.max_force), []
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
    G: nx.DiGraph, source: Hashable, target: Hashable, node_cost: Callable[[Hashable], float]
) -> list | None:
    """A path with the fewest edges from ``source`` to ``target``; among those, the least
    summed ``node_cost`` (>= 0) of the nodes after ``source``. ``None`` if there is none.

    ``networkx`` Dijkstra with edge weight ``B + node_cost(v)`` for an edge into ``v``, ``B``
    larger than any path's summed node cost (``1 + |V| max node_cost``): a path with fewer edges
    always weighs less, so the order is exactly lexicographic (steps, cost).

    >>> G = nx.DiGraph([("s", "a"), ("s", "b"), ("a", "t"), ("b", "t"), ("s", "c"), ("c", "d")])
    >>> G.add_edge("d", "t")
    >>> fewest_steps_path(G, "s", "t", lambda v: {"a": 2, "b": 1}.get(v, 0))
    ['s', 'b', 't']
    >>> fewest_steps_path(G, "t", "s", lambda v: 0) is None
    True
    """
    if source not in G or target not in G:
        return None
    cost = {v: node_cost(v) for v in G}
    big = 1.0 + len(cost) * max(cost.values(), default=0.0)
    try:
        return nx.dijkstra_path(G, source, target, weight=lambda u, v, d: big + cost[v])
    except nx.NetworkXNoPath:
        return None


def _no_path_reason(
    G: nx.DiGraph, start: Node, transfers: list[Transfer], pds: list[PoseData], max_force: float
) -> str:
    reach = nx.descendants(G, start) | {start}
    far = max(j for j, _ in reach)
    if far == len(pds) - 1:
        return (
            "the goal pose is reached but never with every finger released (no transit to the "
            "goal state with no fingers)"
        )
    tr = transfers[far]
    m = tr.motion
    what = f"{tr.report_type} {np.round(m.direction, 4).tolist()}"
    if m.type == "rotation":
        what += f" about {np.round(m.pivot_W, 4).tolist()}"
    head = (
        f"no transfer from pose {far} {np.round(pds[far].X, 4).tolist()} to pose {far + 1} "
        f"({what}) can be realised"
    )
    if tr.env is None:
        return f"{head}: {tr.reason}"
    ok = [fs for fs, v in tr.feasible.items() if v]
    reachable = {_key(c) for j, c in reach if j == far}
    if not tr.feasible:
        a = sum(pds[far].stable.values())
        b = sum(pds[far + 1].stable.values())
        return (
            f"{head}: no finger set is stabilisable at both poses ({a} finger sets at pose "
            f"{far}, {b} at pose {far + 1}, none in common)"
        )
    if not ok:
        test = (
            "hold the object by themselves in force closure"
            if tr.prehensile
            else "produce the motion wrench of eq. (3)"
        )
        return (
            f"{head}: none of the {len(tr.feasible)} finger sets stabilisable at both poses can "
            f"{test} with finger forces <= {max_force:g} N"
        )
    return (
        f"{head} from the finger contacts reachable at pose {far}: {len(ok)} finger sets "
        f"realise it, none of them among the {len(reachable)} reachable"
    )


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
    return RobotContactStep(
        kind=kind,
        pose_index=pd.index,
        pose=pd.X.copy(),
        state=pd.state,
        fingers=tuple(fingers),
        environment=env,
        motion=None if tr is None else tr.motion,
        motion_type=None if tr is None else tr.report_type,
        k=None if tr is None or tr.prehensile else sol.k,
    )
