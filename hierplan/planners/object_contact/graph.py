"""The object-contact graph grown from seeds, and the planner's entry point (paper IV-A, Fig. 7).

Nodes of the OCG are geometrically valid contact states of the object, each with a *witness*
pose; a state is joined to each valid less-constrained neighbour it contains (Fig. 7,
:func:`hierplan.contacts.less_constrained_neighbours`). From each seed every state it contains
is generated, tested for validity (one shared memo,
:class:`~hierplan.planners.object_contact.validity.StateValidity`), discarded if invalid and
expanded in turn if valid; the piece graph is grown alongside (:class:`_Builder`).
:func:`plan_object_contacts` adds the start and goal states, grows the user's seeds and then
the automatic ones until start and goal are connected, and takes the first path of the ranking
(:mod:`hierplan.planners.object_contact.ranking`).

**Prehensile flag.** With ``scenario.planner.prehensile`` false the free state is never a node:
an object touching nothing can only be held by a grasp, which is not allowed then. A start or
goal pose in the free state is then an invalid start or goal.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Sequence

import networkx as nx
import numpy as np

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import ContactState, less_constrained_neighbours, state_to_str
from hierplan.heap import with_frozen_heap
from hierplan.planners.object_contact.pieces import (
    Piece,
    contained_piece_pairs,
    state_order_key,
)
from hierplan.planners.object_contact.ranking import EdgeWitnesses
from hierplan.planners.object_contact.result import (
    ObjectContactResult,
    OCGStatus,
    SeedSearch,
    ranked_piece_paths,
)
from hierplan.planners.object_contact.seeds import automatic_seeds
from hierplan.planners.object_contact.validity import OCGTimeoutError, StateValidity
from hierplan.programs.geometric_validity import ValidityChecker, realizes
from hierplan.scenario import Scenario

SEARCHES = ("robust", "bfs")
"""How :func:`plan_object_contacts` ranks contact paths (see the ``ranking`` module)."""


class _Builder:
    """Grows the state graph and the piece graph from seeds, sharing one validity memo."""

    def __init__(self, validity: StateValidity, allow_free: bool) -> None:
        self.validity = validity
        self.sc = validity.scenario
        self.allow_free = allow_free
        self.graph = nx.Graph()
        self.pieces = nx.Graph()
        self.expanded: set[ContactState] = set()

    def add_state(self, state: ContactState) -> None:
        ps = self.validity.pieces(state)
        if state not in self.graph:
            self.graph.add_node(state, witness=next(iter(ps.values())))
        for p, X in ps.items():
            if p not in self.pieces:
                self.pieces.add_node(p, witness=X)

    def grow(self, seeds: Iterable[ContactState]) -> None:
        """Adds every valid state reachable from ``seeds`` by containment."""
        poly = self.sc.object.polygon
        polys = self.sc.obstacle_polygons
        for seed in seeds:
            if seed in self.expanded or (not seed and not self.allow_free):
                continue
            if not self.validity.is_valid(seed):
                continue
            self.add_state(seed)
            stack = [seed]
            while stack:
                s = stack.pop()
                if s in self.expanded:
                    continue
                self.expanded.add(s)
                ps = self.validity.pieces(s)
                for n in less_constrained_neighbours(s, poly, polys):
                    if not n and not self.allow_free:
                        continue
                    pn = self.validity.pieces(n)
                    if not pn:
                        continue
                    self.add_state(n)
                    self.graph.add_edge(s, n)
                    self.pieces.add_edges_from(
                        contained_piece_pairs(list(ps), list(pn), self.sc, self.validity.free)
                    )
                    if n not in self.expanded:
                        stack.append(n)


@with_frozen_heap
def plan_object_contacts(
    scenario: Scenario,
    *,
    seed: int | None = None,
    time_limit_s: float | None = None,
    checker: ValidityChecker | None = None,
    use_user_seeds: bool = True,
    search: str = "robust",
) -> ObjectContactResult:
    """Builds the object-contact graph of ``scenario`` and finds the best contact path.

    Args:
        scenario: the scenario (start and goal poses, obstacles, user seeds, prehensile flag).
        seed: seed of the one random generator used throughout (default:
            ``scenario.planner.random_seed``); equal seeds give equal graphs.
        time_limit_s: wall-clock budget (default: ``scenario.planner.time_limit_s``).
        checker: the IPOPT validity checker to use (built if omitted).
        use_user_seeds: grow from ``scenario.seeds`` first; if false, only automatic seeds.
        search: ``"robust"`` (default): least cost, where an edge costs one transition plus
            the penalties of its states (:func:`state_penalty`) plus :data:`UNREALISED_COST`
            without a transition witness (:class:`EdgeWitnesses`, found lazily); ``"bfs"``:
            the paper's fewest transitions, ties broken by the penalties.

    Returns:
        The result; its status says whether a path was found and, if not, why.

    Raises:
        ValueError: for an unknown ``search``.
    """
    if search not in SEARCHES:
        raise ValueError(f"unknown search {search!r}; choose one of {', '.join(SEARCHES)}")
    t0 = time.perf_counter()
    seed = scenario.planner.random_seed if seed is None else seed
    limit = scenario.planner.time_limit_s if time_limit_s is None else time_limit_s
    rng = np.random.default_rng(seed)
    checker = checker or ValidityChecker(scenario)
    validity = StateValidity(scenario, checker, rng, deadline=t0 + limit)
    allow_free = scenario.planner.prehensile
    build = _Builder(validity, allow_free)
    X_start, X_goal = scenario.X_WO_start, scenario.X_WO_goal
    start_state = detect_contact_state(scenario, X_start)
    goal_state = detect_contact_state(scenario, X_goal)
    ends: dict[str, Piece | None] = {"start": None, "goal": None}
    all_seeds: list[ContactState] = []
    sources: list[str] = []
    seeds_found: SeedSearch | None = None

    def result(status: OCGStatus, reason: str, pieces: Sequence[Piece] = ()) -> ObjectContactResult:
        graph = build.graph
        witness = {s: graph.nodes[s]["witness"] for s in graph.nodes}
        for p in pieces:
            witness[p.state] = build.pieces.nodes[p]["witness"]
        return ObjectContactResult(
            status=status,
            reason=reason,
            graph=graph,
            piece_graph=build.pieces,
            path=[p.state for p in pieces],
            path_pieces=list(pieces),
            witness=witness,
            start_state=start_state,
            goal_state=goal_state,
            start_piece=ends["start"],
            goal_piece=ends["goal"],
            seeds=list(all_seeds),
            seed_source="+".join(sources),
            states_generated=validity.generated,
            states_valid=validity.valid,
            programs_solved=validity.programs_solved,
            time_s=time.perf_counter() - t0,
            seed_search=seeds_found,
            search=search,
        )

    for status, X, state, what in (
        (OCGStatus.INVALID_START, X_start, start_state, "start"),
        (OCGStatus.INVALID_GOAL, X_goal, goal_state, "goal"),
    ):
        if not realizes(scenario, checker.world, state, X):
            depth = checker.world.penetration_depth(X)
            return result(status, f"the {what} pose penetrates an obstacle by {depth:.3g} m")
        if not state and not allow_free:
            return result(
                status,
                f"the object touches nothing at the {what} pose, and the free state is excluded "
                "because prehensile moves are not allowed",
            )
    try:
        for what, X, state in (("start", X_start, start_state), ("goal", X_goal, goal_state)):
            ends[what] = validity.give(state, X)
            if ends[what] is None:
                status = OCGStatus.INVALID_START if what == "start" else OCGStatus.INVALID_GOAL
                return result(status, f"a contact of the {what} pose lies on a covered edge part")
            build.add_state(state)
        user = sorted(set(scenario.seeds), key=state_order_key) if use_user_seeds else []
        for stage in (["user"] if user else []) + ["automatic"]:
            if stage == "user":
                seeds = user
            else:
                seeds_found = automatic_seeds(validity)
                seeds = seeds_found.seeds
            sources.append(stage)
            all_seeds += [s for s in seeds if s not in all_seeds]
            build.grow([*seeds, start_state, goal_state])
            if nx.has_path(build.pieces, ends["start"], ends["goal"]):
                break
    except OCGTimeoutError:
        return result(
            OCGStatus.TIMEOUT,
            f"time limit of {limit:g} s reached while growing the OCG "
            f"({build.graph.number_of_nodes()} valid states so far)",
        )
    if not nx.has_path(build.pieces, ends["start"], ends["goal"]):
        comps = nx.number_connected_components(build.pieces)
        return result(
            OCGStatus.NO_PATH,
            f"the start state {state_to_str(start_state)} and the goal state "
            f"{state_to_str(goal_state)} are not connected: the OCG has "
            f"{build.graph.number_of_nodes()} valid states in {build.pieces.number_of_nodes()} "
            f"pieces forming {comps} components after growing "
            f"{' and '.join(sources)} seeds"
            + ("" if allow_free else "; the free state is excluded (prehensile is false)"),
        )
    return _with_best_path(
        result(OCGStatus.FOUND, ""), validity, seed, t0, lambda: time.perf_counter() > t0 + limit
    )


def _with_best_path(
    res: ObjectContactResult,
    validity: StateValidity,
    seed: int,
    t0: float,
    expired: Callable[[], bool],
) -> ObjectContactResult:
    """``res`` (found, without a path yet) with the first path of its ranking."""
    if res.search == "robust":
        res.transitions = EdgeWitnesses(validity, res.piece_graph, seed)
    first = next(ranked_piece_paths(res, None, None, expired), None)
    if first is None:
        res.status = OCGStatus.TIMEOUT
        res.reason = "time limit reached while searching the piece graph for a contact path"
        res.time_s = time.perf_counter() - t0
        return res
    res.path = [p.state for p in first]
    res.path_pieces = list(first)
    for p in first:
        res.witness[p.state] = res.piece_graph.nodes[p]["witness"]
    edges = list(itertools.pairwise(first))
    res.path_cost = float(sum(res.edge_cost(p, q) for p, q in edges))
    if res.transitions is not None:
        res.path_transitions = [res.transitions.find(p, q) for p, q in edges]
    res.time_s = time.perf_counter() - t0
    return res
