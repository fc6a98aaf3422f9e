"""Building the arrangement graph along the pose path, with the stops that need no search.

:func:`build_arrangement_graph` adds the poses' nodes and the motions' transfers in path order,
classifying each pose as it comes (the graph's node numbers and edge order are those of adding
every pose, then every motion). Every path crosses every motion, so the build stops as soon as
one cannot be crossed:

- the start pose is not stable without fingers (a goal that is not is reported when the build
  ends or stops, as the whole graph reports it);
- a motion has no transfer edge (no finger set realises it at its start);
- with sampled transfer poses (``Margins.transfer_poses > 1``), no transfer of a motion passes
  at its samples: its transfers are tested there best-ranked first until one passes
  (:func:`first_passing`), and those that fail are removed, as the search would remove them.
  The set that crossed the motion before is tested first: the search, fewest steps first,
  keeps its fingers where it can, so the test is seldom one the search does not make too.

A stop's reason is the one the search would give on the whole graph: nothing beyond the motion
that cannot be crossed is reachable, so what the reason reads (the farthest pose reached, its
transfer) is built. (With sampled transfer poses the stop has tested every transfer of the
motion at its samples, the search only those it reached, so the two may word the reason
differently; such a level is never the fallback's last, whose reason is the one reported.)
When margins admit no path (a level of the fallback, :meth:`Margins.fallbacks`), the stage
then skips the poses after the stop and every search.

The search's repeated runs when a transfer fails at its samples are cut in the same spirit
(:func:`more_to_test`, :func:`failing_at_samples`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from hierplan.contacts import state_to_str
from hierplan.planners.robot_contact.discretization import FingerSet, Node
from hierplan.planners.robot_contact.feasibility import (
    BudgetExpiredError,
    Context,
    PoseData,
    Transfer,
    samples_feasible,
    transfer_setup,
)
from hierplan.planners.robot_contact.graph import (
    RobotContactGraph,
    add_pose_nodes,
    add_transfer_edges,
    arrangements,
)
from hierplan.planners.robot_contact.sets import FingerSetGraph

if TYPE_CHECKING:
    from hierplan.motion import Motion

EdgeCostOf = Callable[[int, FingerSet, dict[str, Any]], float]
"""The robustness cost ``of(j, fs, d)`` of the edge into set ``fs`` at pose ``j``."""


def more_to_test(failures: int) -> int:
    """How many more transfers of one motion the search tests at their samples after the
    ``failures``-th (``>= 1``) of that motion's failed on a path found: ``2^(f-1) - 1``.

    The search removes a transfer that fails and runs again; a motion whose transfers mostly
    fail (the margins hold at its start, not between) would take a search per finger set. In
    doubling batches it takes ``log2`` of that, and tests at most about twice the transfers
    the one-by-one search would have (the batch's are the best-ranked untested ones, those it
    would have tried next). The path found is the same: only failing transfers are removed.

    >>> [more_to_test(f) for f in (1, 2, 3, 4, 7)]
    [0, 1, 3, 7, 63]
    """
    return 2 ** (failures - 1) - 1


def ranked_transfers(
    tr: Transfer,
    j: int,
    of: EdgeCostOf | None,
    without: FingerSet | None = None,
    first: FingerSet | None = None,
) -> list[FingerSet]:
    """The finger sets that pass transfer ``tr`` (from pose ``j``) at its start, best-ranked
    first: ``first`` if it is one of them, then least robustness cost (``of``; none without
    margins), fewest fingers, then in order; ``without`` left out."""
    d = {"kind": "transfer", "motion": tr.index}
    sets = [s for s, ok in tr.feasible.items() if ok and s != without]
    sets.sort(key=lambda s: (s != first, of(j, s, d) if of else 0.0, len(s), s))
    return sets


def failing_at_samples(
    ctx: Context, tr: Transfer, candidates: Iterable[FingerSet], count: int
) -> list[FingerSet]:
    """The finger sets among the first ``count`` of ``candidates`` not yet tested at the
    samples of ``tr`` that fail there (:func:`samples_feasible`)."""
    if count <= 0 or not tr.samples:
        return []
    memo = ctx.sample_memo(tr)
    out: list[FingerSet] = []
    for fs in candidates:
        if count <= 0:
            break
        if fs in memo:
            continue
        count -= 1
        if not samples_feasible(ctx, tr, fs):
            out.append(fs)
    return out


def first_passing(
    ctx: Context, tr: Transfer, candidates: Iterable[FingerSet]
) -> tuple[bool, list[FingerSet]]:
    """Tests ``candidates`` at the samples of ``tr`` in turn until one passes: whether one
    did, and those that failed before it."""
    failed: list[FingerSet] = []
    for fs in candidates:
        if samples_feasible(ctx, tr, fs):
            return True, failed
        failed.append(fs)
    return False, failed


def remove_transfers(
    G: RobotContactGraph, tr: Transfer, j: int, k: int, sets: Iterable[FingerSet]
) -> None:
    """Marks the transfers of ``sets`` along ``tr`` (pose ``j`` to pose ``k``: ``j + 1`` on a
    pose path, any two poses of the combined graph) infeasible and removes their edges (every
    arrangement) from ``G``."""
    gone = []
    for fs in sets:
        tr.feasible[fs] = False
        gone += [((j, c), (k, c)) for c in arrangements(fs, G.fingers)]
    # one call (one pass over the edges); no has_edge test: it would build the networkx
    # graph of a graph still growing
    G.remove_edges_from(gone)


def unstable_end_reason(ctx: Context, pd: PoseData, label: str) -> str:
    """Why the ``label`` (start or goal) pose's state is not a node without fingers."""
    sol = pd.solutions.get(())  # None when the answer was shared (force_key)
    if sol is None:
        sol = ctx.stabilize(pd, ())
    why = f" ({sol.reason})" if sol.reason else ""
    return (
        f"the {label} pose {np.round(pd.X, 4).tolist()} is not statically stable without "
        f"fingers in contact state {state_to_str(pd.state)}{why}"
    )


def build_arrangement_graph(
    ctx: Context,
    G: RobotContactGraph,
    poses: Sequence[Any],
    motions: Sequence[Motion],
    counts: dict[str, int],
    of: EdgeCostOf | None,
    pds: list[PoseData],
    transfers: list[Transfer],
) -> tuple[str, PoseData | None] | None:
    """Adds the nodes and edges of the pose path to ``G`` (``pds`` and ``transfers`` filled
    as they are made) until the graph cannot hold a path (module doc).

    Returns:
        ``None`` when every motion can be crossed and both end poses are nodes; otherwise
        ``("start" | "goal", pose data)`` for an end pose that is not a node
        (:func:`unstable_end_reason`), or ``("motion", None)`` when the last motion added
        cannot be crossed (the caller reads the reason off the graph built so far).

    Raises:
        BudgetExpiredError: when the context's time budget runs out.
    """
    n, last = G.fingers, len(poses) - 1
    known: dict[int, PoseData] = {}

    def data(j: int) -> PoseData:
        pd = known.get(j)
        if pd is None:
            pd = known[j] = ctx.pose_data(j, poses[j].pose, poses[j].state)
            ctx.classify(pd, n)
            if ctx.budget.expired():
                raise BudgetExpiredError
        return pd

    if not data(0).stable.get((), False):
        return "start", data(0)

    def stopped() -> tuple[str, PoseData | None]:
        # the goal's reason comes first, as on the whole graph (the graph built so far holds
        # what is reachable from the start, so the planner's backtracking reads the same)
        goal = data(last)
        return ("goal", goal) if not goal.stable.get((), False) else ("motion", None)

    sampled = ctx.margins.transfer_poses > 1
    held: FingerSet | None = None  # the set that crossed the motion before, tested first
    for j in range(last + 1):
        pds.append(data(j))
        add_pose_nodes(G, pds[j], n, counts)
        if j == 0:
            continue
        i = j - 1
        tr = transfer_setup(ctx, i, pds[i], motions[i])
        transfers.append(tr)
        add_transfer_edges(ctx, G, tr, pds[i], pds[j], n, counts)
        crossed = any(tr.feasible.values())
        if crossed and sampled and tr.samples:
            ranked = ranked_transfers(tr, i, of, first=held)
            crossed, failed = first_passing(ctx, tr, ranked)
            remove_transfers(G, tr, i, j, failed)
            held = ranked[len(failed)] if crossed else None
        if ctx.budget.expired():
            raise BudgetExpiredError
        if not crossed:
            return stopped()
    if not pds[last].stable.get((), False):
        return "goal", pds[last]
    return None


def no_path_reason(
    G: RobotContactGraph | FingerSetGraph,
    start: Node,
    transfers: list[Transfer],
    pds: list[PoseData],
    max_force: float,
) -> str:
    """Why ``G`` holds no path from ``start``: the farthest pose reached and what stops its
    transfer (no set stabilisable at both poses, none realising it, or none of those reached)."""
    reach = G.descendants(start) | {start}
    far = max(j for j, _ in reach)
    if isinstance(G, FingerSetGraph) and far < len(pds) - 1:
        G.settle_transfers(far)  # the reasons below read every set's answer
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
    reachable = {tuple(sorted(p for p in c if p is not None)) for j, c in reach if j == far}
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
