"""The hierarchical planner (paper II and IV): object contacts, then object poses, then robot
contacts, with backtracking.

:func:`~hierplan.planners.entry.plan` is the entry point of the whole planner (``planner=
"hierarchical"`` runs :func:`plan_hierarchical` here, ``"combined"`` the baseline of
:mod:`hierplan.planners.combined`). The hierarchical run:

1. **Object contacts.** :func:`~hierplan.planners.object_contact.plan_object_contacts` builds
   the OCG and gives the best contact-state path ``pi_oc`` (``contact_search``: ``robust`` by
   default, realisable transitions and robust states first; ``bfs``, the paper's fewest
   transitions).
2. **Object poses.** :func:`~hierplan.planners.object_pose.plan_object_poses` builds the OPG
   along the contact path and gives a pose path ``pi_op`` with one motion per step.
3. **Robot contacts.** :func:`~hierplan.planners.robot_contact.plan_robot_contacts` builds the
   RCG along the pose path and gives the steps (start, transits, transfers) with their forces.

Backtracking (paper II: "if we fail to find a path in the final search, we backtrack to find
different solutions in the previous searches"), bounded by
:class:`~hierplan.planners.result.Backtracking`:

* the robot-contact stage fails: try the OPG's next pose path
  (:meth:`~hierplan.planners.object_pose.ObjectPoseResult.next_path`), up to
  ``max_pose_paths`` per graph; then resample the OPG with a derived seed
  (:func:`~hierplan.planners.run.derived_seed`), up to ``max_resamples`` times; then move to
  the next contact path;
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

from collections.abc import Sequence
from typing import TYPE_CHECKING

from hierplan.plan_file import Failure
from hierplan.planners.result import Attempt, Backtracking, PlanResult, PlanStatus, ProgressCallback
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
    timeout_result,
)

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.planners.robot_contact import RobotContactResult
    from hierplan.scenario import Scenario


def robot_failure_layer(op: ObjectPoseResult, rc: RobotContactResult) -> int:
    """The contact-path layer of the first pose the robot contacts could not reach.

    From the RCG's start node the reachable nodes end at some pose ``j`` of the pose path; the
    result is the layer of pose ``j + 1`` (the last layer when the goal pose was reached but not
    with the fingers released), ``-1`` when the graph has no start node.
    """
    G = rc.rcg
    n = len(op.path)
    start = (0, (None,) * G.fingers)
    if start not in G:
        return -1
    far = G.farthest_pose(start)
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
    G = rc.rcg
    n = len(op.path)
    start = (0, (None,) * G.fingers)
    if start not in G:
        return None
    far = G.farthest_pose(start)
    if far >= n - 1:
        return None
    return far, not G.has_transfer(far, far + 1)


def first_bad_motion(op: ObjectPoseResult, keys: set[tuple]) -> int | None:
    """Index of the first motion of ``op``'s pose path whose
    :func:`~hierplan.planners.object_pose.motion_key` is in ``keys`` (``None`` if none)."""
    if not keys:
        return None
    from hierplan.planners.object_pose import motion_key

    return next((j for j, m in enumerate(op.motions) if motion_key(m) in keys), None)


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
    run = Run(scenario, plan_params(scenario, "hierarchical"), progress)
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
    else:
        last_path = list(contact_path)
        run.tally["object_contact"].path_nodes = len(last_path)
    paths = contact_paths(
        run, oc, contact_path, banned if bt.prune_failed_prefixes else None, banned_edges
    )
    n_paths = 0
    for ci, (cpath, guidance) in enumerate(paths):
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
                return timeout_result(run, "object_pose", last_path, oc, last_op, last_rc)
            op = run_object_pose_stage(run, scenario, cpath, ci, r, seed, checker, guidance)
            last_op = op
            if op.status is OPGStatus.TIMEOUT:
                return timeout_result(run, "object_pose", cpath, oc, op, last_rc, op.reason)
            if not op:
                last_failure = pose_stage_failed(
                    run, bt, op, cpath, ci, r, last_failure, banned, banned_edges, guidance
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
                    return timeout_result(run, "robot_contact", cpath, oc, op, last_rc)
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
                    "margins_held": None if rc.margins is None else rc.margins.to_dict(),
                    "margin_levels_tried": rc.levels_tried,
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
                    return timeout_result(run, "robot_contact", cpath, oc, op, rc, rc.reason)
                last_failure = keep_failure(
                    last_failure,
                    Failure(
                        "robot_contact",
                        f"pose path {k + 1} of contact path {ci + 1} ({path_text(cpath)}): "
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
            if guidance.bans(0, rc_fail_layer + 1):
                banned.add(tuple(cpath[: rc_fail_layer + 1]))
    if last_failure is None:
        last_failure = Failure("object_pose", no_path_tried(run))
    if run.clock.expired():
        return timeout_result(run, last_failure.stage, last_path, oc, last_op, last_rc)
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
