"""The robot-contact stage's early stops and batched sample tests give the answers of the whole
graph: the same reason when no path exists, the same path when one does, with fewer programs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rcg_paths import PN, built_graph, tumble_path

from hierplan.contact_detection import detect_contact_state
from hierplan.motion import Motion, translation
from hierplan.planners.robot_contact import plan_robot_contacts
from hierplan.planners.robot_contact.accessibility import FINGER_RADIUS
from hierplan.planners.robot_contact.build import (
    failing_at_samples,
    first_passing,
    more_to_test,
    no_path_reason,
    ranked_transfers,
    unstable_end_reason,
)
from hierplan.planners.robot_contact.feasibility import samples_feasible
from hierplan.planners.robot_contact.search import plan_at_margins, verified_path
from hierplan.programs.force_feasibility import ForceFeasibilitySolver
from hierplan.scenario import Margins, Scenario

MARGINS = Margins(0.3, 0.3, 0.02, 3)


def _weak(sc: Scenario, factor: float) -> Scenario:
    return dataclasses.replace(sc, robot=dataclasses.replace(sc.robot, max_force=factor * 10.0))


def _shelf_slide_off(sc: Scenario) -> tuple[list[PN], list[Motion]]:
    """The shelf's path at 5 poses per state (seed 0): a slide off the wall to the shelf's
    end, a lift, two carries and the put-down. With the margins, every finger set that
    pushes at the slide's start fails at the poses between, as the box leaves the wall."""
    pts = [(0, 0.35), (0.11165527, 0.35), (0.11165527, 0.353), (0.22285482, 0.353)]
    pts += [(0.6, 0.153), (0.6, 0.15)]
    X = [np.array([x, y, 0.0]) for x, y in pts]
    poses = [PN(p, detect_contact_state(sc, p)) for p in X]
    motions = [
        translation(a.pose, b.pose) if a.state else Motion("prehensile", a.pose, b.pose)
        for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    return poses, motions


def _one_level(sc: Scenario, poses, motions, count: int, margins: Margins):  # noqa: ANN001
    solver = ForceFeasibilitySolver()
    return plan_at_margins(
        sc, poses, motions, n_c=count, finger_radius=FINGER_RADIUS, solver=solver,
        time_limit_s=60.0, margins=margins,
    )  # fmt: skip


def _whole_graph_answer(sc: Scenario, poses, motions, count: int, margins: Margins):  # noqa: ANN001
    """The path, or the no-path reason, and the programs of building every pose and motion
    first and searching after (the stage before its stops)."""
    ctx, G, pds, transfers = built_graph(sc, poses, motions, count, margins)
    none = (None,) * sc.robot.fingers
    start, goal = (0, none), (len(poses) - 1, none)
    for node, label in ((start, "start"), (goal, "goal")):
        if node not in G:
            return None, unstable_end_reason(ctx, pds[node[0]], label), ctx.solver.programs_solved
    path = verified_path(ctx, G, start, goal, pds, transfers)
    why = "" if path else no_path_reason(G, start, transfers, pds, ctx.max_force)
    return path, why, ctx.solver.programs_solved


def _points(r) -> list[tuple]:  # noqa: ANN001
    return [(s.pose_index, tuple(f.point if f else None for f in s.fingers)) for s in r.steps]


def test_a_motion_without_transfers_stops_the_level_there(tumble):
    # With 3 N fingers and the margins, no finger set turns the box over its first pivot
    # motion: the level stops after pose 1 of 7, before any search.
    sc = _weak(tumble, 0.3)
    poses, motions = tumble_path(sc, 6)
    r = _one_level(sc, poses, motions, 8, MARGINS)
    path, why, programs = _whole_graph_answer(sc, poses, motions, 8, MARGINS)
    assert path is None and not r
    assert r.reason == why and r.reason.startswith("no transfer from pose 0 ")
    assert {j for j, _ in r.rcg.labels()} == {0, 1}
    assert r.counts.programs_solved < programs / 4


@pytest.mark.parametrize("count", [8, 12, 20])
def test_a_motion_whose_transfers_fail_between_its_poses_stops_the_level(shelf, count):
    poses, motions = _shelf_slide_off(shelf)
    r = _one_level(shelf, poses, motions, count, MARGINS)
    path, why, programs = _whole_graph_answer(shelf, poses, motions, count, MARGINS)
    assert path is None and not r
    assert r.reason == why and r.reason.startswith("no transfer from pose 0 ")
    assert {j for j, _ in r.rcg.labels()} <= {0, 1, len(poses) - 1}
    assert r.counts.programs_solved < programs


@pytest.mark.parametrize("count", [8, 12])
@pytest.mark.parametrize("margins", [Margins.none(), MARGINS], ids=["none", "margins"])
def test_the_path_is_the_whole_graphs(tumble, count, margins):
    poses, motions = tumble_path(tumble, 6)
    r = _one_level(tumble, poses, motions, count, margins)
    path, why, _ = _whole_graph_answer(tumble, poses, motions, count, margins)
    assert path is not None and r
    assert _points(r) == [(j, c) for j, c in path]


def test_an_unstable_goal_gives_the_whole_graphs_reason_and_reach(shelf):
    # The shelf's slide end, lift and carry: the carried pose is free, not stable alone. The
    # graph is still built, so the planner's backtracking reads the same farthest pose.
    from test_robot_contact import shelf_path

    poses, motions = shelf_path(shelf)
    poses, motions = poses[3:7], motions[3:6]
    r = _one_level(shelf, poses, motions, 8, Margins.none())
    _, why, _ = _whole_graph_answer(shelf, poses, motions, 8, Margins.none())
    assert r.reason == why and why.startswith("the goal pose")
    _, G, _, _ = built_graph(shelf, poses, motions, 8, Margins.none())
    start = (0, (None, None))
    assert r.rcg.farthest_pose(start) == G.farthest_pose(start)
    assert r.counts.nodes == G.number_of_nodes()


def test_the_fallback_goes_on_after_a_stop(tumble):
    sc = _weak(tumble, 0.3)
    poses, motions = tumble_path(sc, 6)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=MARGINS)
    bare = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=Margins.none())
    assert r and bare
    assert r.levels_tried == 3 and r.margins == Margins.none()
    assert _points(r) == _points(bare)


def test_batches_test_the_best_ranked_untested_transfers(shelf):
    poses, motions = _shelf_slide_off(shelf)
    ctx, _, _, transfers = built_graph(shelf, poses, motions, 12, MARGINS)
    tr = transfers[0]
    ranked = ranked_transfers(tr, 0, None)
    assert ranked == sorted(ranked, key=lambda s: (len(s), s)) and len(ranked) == 7
    assert all(tr.feasible[s] for s in ranked)
    memo = ctx.sample_memo(tr)
    assert failing_at_samples(ctx, tr, ranked, 3) == ranked[:3]  # all fail: test above
    assert set(memo) == set(ranked[:3])
    assert failing_at_samples(ctx, tr, ranked, 3) == ranked[3:6]  # the tested ones skipped
    ok, failed = first_passing(ctx, tr, ranked)
    assert not ok and failed == ranked
    assert [more_to_test(f) for f in range(1, 6)] == [0, 1, 3, 7, 15]


def test_a_half_level_out_of_time_still_lets_the_papers_level_run(tumble, monkeypatch):
    from hierplan.planners.robot_contact import RobotContactStatus, search

    sc = _weak(tumble, 0.3)
    poses, motions = tumble_path(sc, 6)
    real, budgets = search.plan_at_margins, {}

    def half_runs_out(*args, **kwargs):  # noqa: ANN002, ANN003
        m = kwargs["margins"]
        budgets[m.friction] = kwargs["time_limit_s"]
        r = real(*args, **kwargs)
        return (
            dataclasses.replace(r, status=RobotContactStatus.TIMEOUT)
            if m == MARGINS.scaled(0.5)
            else r
        )

    monkeypatch.setattr(search, "plan_at_margins", half_runs_out)
    r = plan_robot_contacts(sc, poses, motions, surface_discretization=8, margins=MARGINS,
                            time_limit_s=60.0)  # fmt: skip
    assert r and r.margins == Margins.none() and r.levels_tried == 3
    assert budgets[0.15] <= budgets[0.3] / 2 + 1e-9 < budgets[0.0]


def _solved_at_samples(ctx, tr, fs) -> bool:  # noqa: ANN001
    """Every sample of ``tr`` solved for ``fs``, no bound asked (the answer to check against)."""
    for X, env in tr.samples:
        fingers = ctx.fingers_at(X, fs)
        if tr.prehensile:
            sol = ctx.solver.stabilize(fingers, ctx.mass, ctx.gravity, X[:2], ctx.max_force)
        else:
            sol = ctx.solver.move(env + fingers, ctx.mass, ctx.gravity, X[:2], ctx.max_force,
                                  tr.motion.direction, ctx.k_min)  # fmt: skip
        if not sol.feasible:
            return False
    return True


@pytest.mark.parametrize("which", ["tumble", "shelf"])
def test_the_sample_bounds_refute_only_sets_the_solver_refuses(which, request):
    sc = request.getfixturevalue(which)
    poses, motions = tumble_path(sc, 6) if which == "tumble" else _shelf_slide_off(sc)
    ctx, _, _, transfers = built_graph(sc, poses, motions, 12, MARGINS)
    checked = refuted = 0
    for tr in transfers:
        for fs in ranked_transfers(tr, tr.index, None):
            before = ctx.refuted
            answer = samples_feasible(ctx, tr, fs)
            refuted += ctx.refuted - before
            assert answer == _solved_at_samples(ctx, tr, fs), (tr.index, fs)
            checked += 1
    assert checked > 10 and (which == "tumble" or refuted > 0)
