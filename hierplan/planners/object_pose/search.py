"""Entry points of the object-pose stage: build the OPG and search it (paper IV-B).

:func:`plan_object_poses` checks the contact path, builds the object-pose graph along it
(:class:`~hierplan.planners.object_pose.graph.OPGBuilder`), marks the poses the environment
alone cannot hold (:func:`~hierplan.planners.object_pose.support.support_costs`) and searches it
for a pose path from the start to the goal pose: ``networkx`` shortest path (Yen's
``shortest_simple_paths`` for the next ones) with the pose metric of
:func:`~hierplan.planners.object_pose.primitives.motion_cost`, the in-layer edges checked lazily
(:class:`~hierplan.planners.object_pose.result.PathSource`). :func:`plan_over_contact_paths` tries
contact paths in order until one has a pose path, skipping those with a transition found blocked.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import networkx as nx

from hierplan.contacts import ContactState, PrincipalContact, state_contains, state_to_str
from hierplan.geometry import Pose
from hierplan.heap import with_frozen_heap
from hierplan.planners.object_pose.graph import (
    OPGBuilder,
    OPGTimeoutError,
)
from hierplan.planners.object_pose.primitives import Connection
from hierplan.planners.object_pose.result import (
    ObjectPoseResult,
    OPGStatus,
    PathSource,
    replace_path,
)
from hierplan.planners.object_pose.support import UNSTABLE_POSE_COST_M, support_costs
from hierplan.programs.geometric_validity import ValidityChecker, realizes
from hierplan.scenario import Scenario

NEIGHBOURS = 6
"""Default number of nearest nodes of its layer each node tries to connect to."""


def _check_contact_path(scenario: Scenario, contact_path: Sequence[ContactState]) -> None:
    if len(contact_path) == 0:
        raise ValueError("the contact-state path is empty")
    names = set(scenario.obstacle_polygons)
    poly = scenario.object.polygon
    for k, S in enumerate(contact_path):
        if not isinstance(S, frozenset) or not all(isinstance(z, PrincipalContact) for z in S):
            raise ValueError(f"contact_path[{k}] is not a frozenset of PrincipalContact")
        for z in S:
            if z.obstacle not in names:
                raise ValueError(f"contact_path[{k}]: no obstacle named {z.obstacle!r}")
            obs = scenario.obstacle_polygons[z.obstacle]
            if not poly.has_feature(z.object) or not obs.has_feature(z.fixed):
                raise ValueError(f"contact_path[{k}]: {z} names a feature that does not exist")
    for k in range(len(contact_path) - 1):
        a, b = contact_path[k], contact_path[k + 1]
        ok = a != b and (
            state_contains(a, b, poly, scenario.obstacle_polygons)
            or state_contains(b, a, poly, scenario.obstacle_polygons)
        )
        if not ok:
            raise ValueError(
                f"contact_path[{k}] = {state_to_str(a)} and contact_path[{k + 1}] = "
                f"{state_to_str(b)} are not neighbours (neither contains the other)"
            )


@with_frozen_heap
def plan_object_poses(
    scenario: Scenario,
    contact_path: Sequence[ContactState],
    *,
    seed: int | None = None,
    poses_per_state: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
    neighbours: int | None = NEIGHBOURS,
    unstable_pose_cost: float = UNSTABLE_POSE_COST_M,
    lazy: bool = True,
    admissible: Callable[[int, Pose], bool] | None = None,
    witnesses: Sequence[Connection | None] | None = None,
) -> ObjectPoseResult:
    """Builds the OPG along ``contact_path`` and searches it (paper IV-B).

    Args:
        scenario: the scenario; its start and goal poses must realise the first and the last
            state of ``contact_path``.
        contact_path: the object-contact states to pass through, in order; consecutive states
            must be neighbours (one contains the other).
        seed: random seed (default: ``scenario.planner.random_seed``); the same seed gives the
            same graph and path.
        poses_per_state: poses sampled per state (default: ``scenario.planner.poses_per_state``).
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``).
        checker: a validity checker to reuse (its collision world too).
        neighbours: how many nearest nodes of its layer each node tries to connect to
            (``None``: every other node).
        unstable_pose_cost: extra search cost (m) of an edge into a contact-state pose the
            environment alone cannot hold (:func:`support_costs`); 0 searches by the pose
            metric alone.
        lazy: add in-layer connections unchecked and check only those a search needs
            (:class:`PathSource`); ``False`` checks every connection while building. Both give
            a shortest path of the same checked graph.
        admissible: ``admissible(i, X)`` tells whether a pose ``X`` made for layer ``i``
            (sampled, or by a transition or a free-state extension; not the start and goal)
            may join it. The planner keeps each layer in its piece of the contact path (the
            free interval of its contacts: a box landed beyond a block on the table top is
            not on the part of the table the path means).
        witnesses: for each pair of consecutive layers ``i, i + 1``, a checked connection from
            a pose of layer ``i`` to one of layer ``i + 1`` (the object-contact stage's
            transition witness) or ``None``; each becomes two nodes and their edge.

    Returns:
        An :class:`ObjectPoseResult` (FOUND, NO_PATH or TIMEOUT).

    Raises:
        ValueError: for a malformed contact path, start/goal poses outside its end states,
            ``poses_per_state < 1`` or ``unstable_pose_cost < 0``.
    """
    t0 = time.perf_counter()
    path = list(contact_path)
    _check_contact_path(scenario, path)
    seed = scenario.planner.random_seed if seed is None else int(seed)
    k = scenario.planner.poses_per_state if poses_per_state is None else int(poses_per_state)
    if k < 1:
        raise ValueError(f"poses_per_state must be >= 1, got {k}")
    if not unstable_pose_cost >= 0.0:  # a cost: the lazy search's A* heuristic relies on it
        raise ValueError(f"unstable_pose_cost must be >= 0, got {unstable_pose_cost}")
    limit = scenario.planner.time_limit_s if time_limit_s is None else float(time_limit_s)
    checker = checker or ValidityChecker(scenario)
    world = checker.world
    for name, X, S in (
        ("start", scenario.X_WO_start, path[0]),
        ("goal", scenario.X_WO_goal, path[-1]),
    ):
        if not realizes(scenario, world, S, X):
            raise ValueError(
                f"the {name} pose is not in {state_to_str(S)} (the contact path's "
                f"{'first' if name == 'start' else 'last'} state)"
            )

    def rerun(new_seed: int) -> ObjectPoseResult:
        return plan_object_poses(
            scenario,
            path,
            seed=new_seed,
            poses_per_state=k,
            time_limit_s=limit,
            checker=checker,
            neighbours=neighbours,
            unstable_pose_cost=unstable_pose_cost,
            lazy=lazy,
            admissible=admissible,
            witnesses=witnesses,
        )

    if witnesses is not None and len(witnesses) != len(path) - 1:
        raise ValueError(f"{len(witnesses)} witnesses for a contact path of {len(path)} states")
    b = OPGBuilder(
        scenario, path, checker, seed, k, t0 + limit, neighbours, lazy, admissible, witnesses
    )
    b.G.graph["scenario"] = scenario
    status, reason = OPGStatus.FOUND, ""
    try:
        b.build()
    except OPGTimeoutError:
        status, reason = OPGStatus.TIMEOUT, f"time limit of {limit:g} s reached building the OPG"
        # what was not checked is not known to be a motion
        b.G.remove_edges_from([(u, v) for u, v, lz in b.G.edges(data="lazy") if lz is not None])
        b.counts.unchecked_edges = 0
    counts = b.counts
    source = PathSource(b.G, b.start, b.goal, b.check_edges, counts, radius=b.radius)
    nodes = None
    blocked = None
    if status is OPGStatus.FOUND:
        try:
            if b.blocked is None:
                counts.unstable_nodes = support_costs(scenario, b.G, unstable_pose_cost)
                nodes = source.next()
            if nodes is None:
                # no path (or a front stopped with unchecked edges counted as connections):
                # check everything, then find where the front stops, as an eager build does
                source.check_all()
                b.blocked = _first_blocked_layer(b)
        except OPGTimeoutError:
            status = OPGStatus.TIMEOUT
            reason = f"time limit of {limit:g} s reached searching the OPG"
            b.G.remove_edges_from([(u, v) for u, v, lz in b.G.edges(data="lazy") if lz is not None])
            counts.unchecked_edges = 0
            source.unchecked = 0
    b.deadline = math.inf  # later checks (next paths, the whole graph) run on the caller's clock
    counts.nodes = b.G.number_of_nodes()
    counts.nodes_per_layer = [len(ids) for ids in b.layers]
    if status is OPGStatus.FOUND and b.blocked is not None:
        status, reason = OPGStatus.NO_PATH, _no_path_reason(b)
        blocked = (b.blocked, path[b.blocked], path[b.blocked + 1])
    elif status is OPGStatus.FOUND and nodes is None:
        status = OPGStatus.NO_PATH
        reason = _no_path_reason(b)
    counts.edges = b.G.number_of_edges()
    counts.motions_checked = b.mc.checked
    res = ObjectPoseResult(
        status=status,
        reason=reason,
        _graph=b.G,
        path=[],
        motions=[],
        graph_path=[],
        counts=counts,
        time_s=0.0,
        contact_path=path,
        seed=seed,
        rank=-1,
        blocked=blocked,
        _source=source,
        _rerun=rerun,
    )
    out = replace_path(res, nodes, status, reason, t0)
    return out


def _first_blocked_layer(b: OPGBuilder) -> int | None:
    """The first layer ``i`` whose successor layer no path from the start reaches (``None``
    when every layer is reached)."""
    reach = nx.descendants(b.G, b.start) | {b.start}
    layers = {b.nodes[n].layer for n in reach}
    for i in range(len(b.path) - 1):
        if i + 1 not in layers:
            return i
    return None


def _no_path_reason(b: OPGBuilder) -> str:
    if b.blocked is not None:
        i = b.blocked
        reach = nx.descendants(b.G, b.start) | {b.start}
        n = sum(1 for v in reach if b.nodes[v].layer == i)
        return (
            f"no transition from state {i} ({state_to_str(b.path[i])}) to state {i + 1} "
            f"({state_to_str(b.path[i + 1])}) was found from the {n} poses reached in state {i}"
        )
    last = len(b.path) - 1
    reach = nx.descendants(b.G, b.start) | {b.start}
    n = sum(1 for v in reach if b.nodes[v].layer == last)
    return (
        f"the goal pose is not reachable: {n} poses of its state {state_to_str(b.path[last])} "
        f"(layer {last}) are reached from the start, none of them connects to the goal"
    )


@dataclass
class ContactPathSearch:
    """Outcome of :func:`plan_over_contact_paths`; truthy iff a pose path was found.

    Attributes:
        result: the object-pose result of the last contact path tried (``None`` if none was).
        contact_path: that contact path.
        tried: contact paths for which an OPG was built.
        skipped: contact paths skipped because they contain a blocked transition.
        blocked: the transitions found blocked, in the order found.
        reason: why no pose path was found (empty when found).
        time_s: wall-clock time.
    """

    result: ObjectPoseResult | None
    contact_path: list[ContactState]
    tried: int
    skipped: int
    blocked: list[tuple[ContactState, ContactState]]
    reason: str
    time_s: float

    def __bool__(self) -> bool:
        return bool(self.result)


def plan_over_contact_paths(
    scenario: Scenario,
    contact_paths: Iterable[Sequence[ContactState]],
    *,
    max_paths: int = 100,
    seed: int | None = None,
    poses_per_state: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
) -> ContactPathSearch:
    """Builds OPGs along contact paths in the given order until one has a pose path.

    A contact path that contains a transition an earlier OPG found blocked
    (:attr:`ObjectPoseResult.blocked`) is skipped without building its OPG. Blocking depends on
    the sampled poses, so this pruning is a heuristic: with more poses per state a blocked
    transition might be realised.

    Args:
        scenario: the scenario.
        contact_paths: candidate contact-state paths, best first (e.g.
            :meth:`~hierplan.planners.object_contact.ObjectContactResult.paths`).
        max_paths: most OPGs built.
        seed, poses_per_state, checker: as for :func:`plan_object_poses`.
        time_limit_s: budget for all OPGs together (default: the scenario's).
    """
    t0 = time.perf_counter()
    limit = scenario.planner.time_limit_s if time_limit_s is None else float(time_limit_s)
    checker = checker or ValidityChecker(scenario)
    blocked: list[tuple[ContactState, ContactState]] = []
    tried = skipped = 0
    last: ObjectPoseResult | None = None
    last_path: list[ContactState] = []
    reason = "no contact path was given"
    for cpath in contact_paths:
        cpath = list(cpath)
        if tried >= max_paths:
            reason = f"no pose path along the first {tried} contact paths tried"
            break
        left = limit - (time.perf_counter() - t0)
        if left <= 0:
            reason = f"time limit of {limit:g} s reached after {tried} contact paths"
            break
        if any(pair in blocked for pair in zip(cpath[:-1], cpath[1:], strict=False)):
            skipped += 1
            continue
        tried += 1
        last, last_path = (
            plan_object_poses(
                scenario,
                cpath,
                seed=seed,
                poses_per_state=poses_per_state,
                time_limit_s=left,
                checker=checker,
            ),
            cpath,
        )
        if last:
            reason = ""
            break
        reason = last.reason
        if last.blocked is not None:
            blocked.append((last.blocked[1], last.blocked[2]))
        if last.status is OPGStatus.TIMEOUT:
            break
    else:
        if last is not None and not last:
            reason = f"no pose path along any of the {tried} contact paths tried ({reason})"
    return ContactPathSearch(
        last, last_path, tried, skipped, blocked, reason, time.perf_counter() - t0
    )
