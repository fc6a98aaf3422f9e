"""What the object-contact planner returns: its status, seed-search counts and result (IV-A).

:class:`ObjectContactResult` holds the paper's OCG (``graph``), its refinement by free
intervals (``piece_graph``, :mod:`hierplan.planners.object_contact.pieces`), the best contact
path and, through :meth:`ObjectContactResult.paths`, further simple paths best first for the
backtracking planner (:func:`ranked_piece_paths`, in the ranking of
:mod:`hierplan.planners.object_contact.ranking`). :class:`OCGStatus` says why there is no path
when there is none; :class:`SeedSearch` counts the automatic seed search.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from enum import Enum

import networkx as nx

from hierplan.contacts import ContactState, state_to_list, state_to_str
from hierplan.geometry import Pose
from hierplan.planners.object_contact.pieces import Piece, state_order_key
from hierplan.planners.object_contact.ranking import (
    BFS_TIE_BREAK,
    UNREALISED_COST,
    EdgeWitnesses,
    best_first_paths,
    piece_order,
    state_penalty,
)
from hierplan.planners.object_pose import Connection

STAGE = "object-contact"


class OCGStatus(Enum):
    """Outcome of the object-contact planner."""

    FOUND = "found"
    NO_PATH = "no_path"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    TIMEOUT = "timeout"


@dataclass
class SeedSearch:
    """Counts and cost of the automatic seed search.

    Attributes:
        seeds: the maximal valid combinations found.
        candidates: PC combinations considered, by number of PCs (before any prefilter).
        tested: combinations tested for validity, by number of PCs.
        valid: combinations found valid, by number of PCs.
        programs_solved: IPOPT solves spent by the search.
        time_s: its wall-clock time.
    """

    seeds: list[ContactState]
    candidates: dict[int, int]
    tested: dict[int, int]
    valid: dict[int, int]
    programs_solved: int
    time_s: float


@dataclass
class ObjectContactResult:
    """What :func:`plan_object_contacts` found. Truthy iff ``status`` is ``FOUND``.

    Attributes:
        status: the outcome.
        reason: why no path was found (empty when found).
        graph: the OCG (paper): nodes are contact states with the attribute ``witness``.
        piece_graph: its refinement by free intervals, searched for the path (``pieces`` module);
            nodes are :class:`Piece` with the attribute ``witness``.
        path: contact states from the start state to the goal state (empty if none).
        path_pieces: the pieces of the path.
        witness: a pose realising each state of ``graph``; for the states of ``path``, the
            witness of their piece on the path.
        start_state: the contact state detected at the start pose.
        goal_state: the contact state detected at the goal pose.
        start_piece: the piece holding the start pose (``None`` if the start is invalid).
        goal_piece: the piece holding the goal pose.
        seeds: the seeds grown, in order.
        seed_source: ``"user"``, ``"automatic"`` or ``"user+automatic"``.
        states_generated: distinct states whose validity was decided (start and goal included).
        states_valid: those found valid.
        programs_solved: IPOPT solves spent.
        time_s: wall-clock time of the whole call.
        seed_search: counts and cost of the automatic seed search (``None`` if not run).
        stage: ``"object-contact"``.
        search: ``"robust"`` or ``"bfs"``, how paths are ranked (``ranking`` module).
        path_cost: the cost of :attr:`path` in that ranking.
        path_transitions: for ``robust``, the transition witness of each edge of the path (a
            checked primitive from a pose of one piece to a pose of the next; ``None`` for an
            edge without one); empty for ``bfs``.
        transitions: the memo of transition witnesses (``None`` for ``bfs``).
    """

    status: OCGStatus
    reason: str
    graph: nx.Graph
    piece_graph: nx.Graph
    path: list[ContactState]
    path_pieces: list[Piece]
    witness: dict[ContactState, Pose]
    start_state: ContactState
    goal_state: ContactState
    start_piece: Piece | None = None
    goal_piece: Piece | None = None
    seeds: list[ContactState] = field(default_factory=list)
    seed_source: str = ""
    states_generated: int = 0
    states_valid: int = 0
    programs_solved: int = 0
    time_s: float = 0.0
    seed_search: SeedSearch | None = None
    stage: str = STAGE
    search: str = "robust"
    path_cost: float = 0.0
    path_transitions: list[Connection | None] = field(default_factory=list)
    transitions: EdgeWitnesses | None = None

    def __bool__(self) -> bool:
        return self.status is OCGStatus.FOUND

    def edge_cost(self, p: Piece, q: Piece, decide: bool = True) -> float:
        """The cost of the piece-graph edge ``p - q`` in this result's ranking.

        One transition plus half the :func:`state_penalty` of each end (so a path pays each
        inner state's penalty once); ``bfs`` scales the penalties by :data:`BFS_TIE_BREAK`;
        ``robust`` adds :data:`UNREALISED_COST` when the edge has no transition witness,
        deciding that first when ``decide`` (otherwise an undecided edge counts as realised).
        """
        scale = BFS_TIE_BREAK if self.search == "bfs" else 1.0
        c = 1.0 + 0.5 * scale * (state_penalty(p.state) + state_penalty(q.state))
        if self.transitions is None:
            return c
        known = self.transitions.known(p, q)
        if known is None and decide:
            known = self.transitions.find(p, q) is not None
        return c if known is None or known else c + UNREALISED_COST

    def paths(
        self,
        banned_prefixes: set[tuple[ContactState, ...]] | None = None,
        banned_pairs: set[frozenset[ContactState]] | None = None,
        expired: Callable[[], bool] | None = None,
    ) -> Iterator[list[ContactState]]:
        """Simple paths of states from start to goal, best first, each sequence once.

        The first is :attr:`path`; the others follow in order of :meth:`edge_cost` summed
        over the piece graph (:func:`best_first_paths`; for ``bfs``, fewest transitions
        first). ``banned_prefixes`` (tuples of states) and ``banned_pairs`` (unordered pairs
        of states) are read as the iteration goes: no path begins with a banned prefix or
        joins a banned pair, so a caller that finds a transition unrealisable can add it and
        the next paths avoid it. Stops when ``expired()`` is true; nothing is yielded when no
        path exists.
        """
        seen: set[tuple[ContactState, ...]] = set()
        for pieces in self.piece_paths(banned_prefixes, banned_pairs, expired):
            key = tuple(p.state for p in pieces)
            if key not in seen:
                seen.add(key)
                yield list(key)

    def piece_paths(
        self,
        banned_prefixes: set[tuple[ContactState, ...]] | None = None,
        banned_pairs: set[frozenset[ContactState]] | None = None,
        expired: Callable[[], bool] | None = None,
    ) -> Iterator[list[Piece]]:
        """Like :meth:`paths`, as pieces: each distinct sequence of pieces once (the same
        states through other free intervals, e.g. landing beyond another block on the table,
        is another piece path)."""
        if self.start_piece is None or self.goal_piece is None or not self.path:
            return
        yield from ranked_piece_paths(self, banned_prefixes, banned_pairs, expired)

    def to_json(self) -> dict:
        """A JSON-ready dict: states (text, PCs, witness), edges, path, seeds and counts."""
        nodes = sorted(self.graph.nodes, key=state_order_key)
        index = {s: k for k, s in enumerate(nodes)}
        return {
            "stage": self.stage,
            "status": self.status.value,
            "reason": self.reason,
            "start_state": state_to_str(self.start_state),
            "goal_state": state_to_str(self.goal_state),
            "states": [
                {
                    "id": index[s],
                    "text": state_to_str(s),
                    "pcs": state_to_list(s),
                    "witness": [float(v) for v in self.witness[s]],
                    "pieces": [
                        {
                            "text": str(p),
                            "witness": [float(v) for v in self.piece_graph.nodes[p]["witness"]],
                        }
                        for p in sorted(
                            (q for q in self.piece_graph.nodes if q.state == s),
                            key=Piece.sort_key,
                        )
                    ],
                }
                for s in nodes
            ],
            "edges": sorted(sorted((index[a], index[b])) for a, b in self.graph.edges),
            "path": [index[s] for s in self.path],
            "path_text": [state_to_str(s) for s in self.path],
            "path_pieces": [str(p) for p in self.path_pieces],
            "seeds": [state_to_str(s) for s in self.seeds],
            "seed_source": self.seed_source,
            "search": self.search,
            "path_cost": self.path_cost,
            "path_transitions": [
                None
                if c is None
                else {
                    "kind": c.kind,
                    "primitives": [p.type for p in c.primitives],
                    "from": [float(v) for v in c.primitives[0].X0],
                    "to": [float(v) for v in c.primitives[-1].X1],
                }
                for c in self.path_transitions
            ],
            "counts": {
                "states_generated": self.states_generated,
                "states_valid": self.states_valid,
                "programs_solved": self.programs_solved,
                "states": self.graph.number_of_nodes(),
                "edges": self.graph.number_of_edges(),
                "pieces": self.piece_graph.number_of_nodes(),
                "piece_edges": self.piece_graph.number_of_edges(),
                "edges_checked": 0 if self.transitions is None else self.transitions.checked,
                "edges_witnessed": 0 if self.transitions is None else self.transitions.found,
            },
            "time_s": self.time_s,
        }


def ranked_piece_paths(
    r: ObjectContactResult,
    banned_prefixes: set[tuple[ContactState, ...]] | None,
    banned_pairs: set[frozenset[ContactState]] | None,
    expired: Callable[[], bool] | None,
) -> Iterator[list[Piece]]:
    """The piece paths of :meth:`ObjectContactResult.piece_paths`."""
    prefixes = set() if banned_prefixes is None else banned_prefixes
    pairs = set() if banned_pairs is None else banned_pairs

    def banned(path: tuple[Piece, ...]) -> bool:
        states = tuple(p.state for p in path)
        if prefixes and any(states[:k] in prefixes for k in range(2, len(states) + 1)):
            return True
        return bool(pairs) and any(
            frozenset(e) in pairs for e in zip(states[:-1], states[1:], strict=True)
        )

    start = r.start_piece

    def hidden(p: Piece, q: Piece) -> bool:
        # a banned pair, or a banned two-state prefix on an edge at the start (a simple path
        # uses an edge at its start only as its first edge)
        if pairs and frozenset((p.state, q.state)) in pairs:
            return True
        if prefixes and (p == start or q == start):
            other = q if p == start else p
            return (start.state, other.state) in prefixes
        return False

    seen: set[tuple[Piece, ...]] = set()
    for pieces, _ in best_first_paths(
        r.piece_graph,
        r.start_piece,
        r.goal_piece,
        lambda p, q: r.edge_cost(p, q, decide=False),
        r.edge_cost,
        banned=banned,
        order=piece_order,
        expired=expired,
        hidden=hidden,
        bans=lambda: (len(prefixes), len(pairs)),
    ):
        key = tuple(pieces)
        if key not in seen:
            seen.add(key)
            yield list(pieces)
