"""Key-frame and trajectory figures (hierplan.viz.keyframes) and their files."""

from __future__ import annotations

import io
import json

import matplotlib.image
import numpy as np
import pytest

from hierplan.execution.controller import ControllerParams, resolve_plan
from hierplan.execution.handmade import (
    push_plan,
    push_scenario,
    tilt_plan,
    tilt_scenario,
    tumble90_plan,
    tumble90_scenario,
)
from hierplan.execution.plan_reader import parse_plan
from hierplan.execution.simulate import simulate
from hierplan.viz.figures import figure_png
from hierplan.viz.keyframes import (
    GID_FINGER,
    GID_OBJECT,
    GID_OBJECT_END,
    GID_OBSTACLE,
    GID_PUSH,
    GID_SUPPORT,
    PUSH_COLOR,
    SUPPORT_COLOR,
    keyframes_figure,
    plan_keyframes_to_draw,
    select_keyframes,
    state_runs,
)
from hierplan.viz.trajectory import planned_reference, trajectory_figure

HANDMADE = {
    "push": (push_scenario, push_plan),
    "tilt": (tilt_scenario, tilt_plan),
    "tumble90": (tumble90_scenario, tumble90_plan),
}


def _plan(name):
    make_sc, make_plan = HANDMADE[name]
    sc = make_sc()
    return sc, parse_plan(make_plan(sc), name)


def _gids(fig) -> list[str]:
    return [a.get_gid() for ax in fig.axes for a in [*ax.patches, *ax.lines] if a.get_gid()]


def _pixels(png: bytes) -> np.ndarray:
    return (matplotlib.image.imread(io.BytesIO(png))[..., :3] * 255).round().astype(int)


def _near(img: np.ndarray, hex_color: str, tol: int = 40) -> int:
    rgb = np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(img - rgb) <= tol, axis=-1)))


# ------------------------------------------------------------------------ selection


def test_state_runs_of_the_tilt_plan():
    _, plan = _plan("tilt")
    # flat (start, transit), tipped (the tilt), flat again (the way back, the release)
    assert state_runs(plan) == [(0, 1), (2, 2), (3, 4)]


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        # start; the run's first transfer for each state; the last step
        ("tilt", [0, 2, 3, 4]),
        ("tumble90", [0, 2, 4, 5]),
        ("push", [0, 2, 3]),
    ],
)
def test_keyframes_cover_every_contact_state_even_beyond_max_frames(name, expected):
    _, plan = _plan(name)
    for max_frames in (1, 12):
        frames = select_keyframes(plan, max_frames)
        assert frames == expected
        shown = {plan.state_of(plan.steps[i]) for i in frames}
        assert shown == set(plan.state_sequence())
        for a, b in state_runs(plan):
            assert any(a <= i <= b for i in frames)


def test_spare_frames_go_to_transfers_spread_along_the_plan():
    """A plan of one state and 9 transfers: with 5 frames, the start, the last step and the
    first transfer are forced; the two others are the transfers farthest from those."""
    sc = push_scenario()
    doc = push_plan(sc, distance=0.01)
    transfer = doc["steps"][2]
    x0 = np.array(doc["steps"][0]["pose"])
    steps = doc["steps"][:2]
    for k in range(1, 10):
        st = json.loads(json.dumps(transfer))
        st["pose"] = (x0 + [0.01 * k, 0.0, 0.0]).tolist()
        for f in st["fingers"]:
            f["point"][0] += 0.01 * (k - 1)
        steps.append(st)
    last = json.loads(json.dumps(doc["steps"][3]))
    last["pose"] = steps[-1]["pose"]
    doc["steps"] = [*steps, last]
    plan = parse_plan(doc)
    assert len(plan.steps) == 12
    frames = select_keyframes(plan, 5)
    # forced: 0, 11 and 2 (the first transfer). Transfers 3..10 lie 1, 2, 3, 4, 4, 3, 2, 1
    # steps from those: 6 (ties go to the earliest); then 1, 2, 1, 1, 2, 2, 1 from {0, 2, 6, 11}:
    # 4
    assert frames == [0, 2, 4, 6, 11]
    assert len(select_keyframes(plan, 40)) == 2 + 9  # every transfer, start and end
    with pytest.raises(ValueError, match="max_frames"):
        select_keyframes(plan, 0)


def test_keyframe_contents_follow_the_plan():
    sc, plan = _plan("tumble90")
    frames = plan_keyframes_to_draw(sc, plan)
    steps = resolve_plan(sc, plan, ControllerParams())
    by_step = {k.step: k for k in frames}
    tilt, tumble = by_step[2], by_step[4]
    # a transfer is drawn where it starts (its forces are defined there) and ends at its pose
    np.testing.assert_allclose(tilt.X_WO, plan.steps[1].X_WO)
    np.testing.assert_allclose(tilt.X_end, plan.steps[2].X_WO)
    np.testing.assert_allclose(tilt.pivot_W, [0.04, 0.0])
    assert tilt.motion == "rotation" and len(tilt.fingers) == 1
    # pushing follows dc . f > 0: in the tumble the first finger pushes, the second holds back
    assert (
        [f.pushing for f in tumble.fingers]
        == [s > 0 for s in steps[4].push_sign]
        == [
            True,
            False,
        ]
    )
    np.testing.assert_allclose(tumble.fingers[1].f_W, plan.steps[4].fingers[1].f_W, atol=1e-9)
    np.testing.assert_allclose(tumble.fingers[1].p_W, plan.steps[4].fingers[1].p_W, atol=1e-9)
    assert by_step[0].fingers == () and by_step[5].fingers == ()


# ------------------------------------------------------------------------ drawing


def test_keyframes_figure_draws_one_panel_per_frame_with_red_pushing_forces():
    sc, plan = _plan("tumble90")
    fig = keyframes_figure(sc, plan)
    gids = _gids(fig)
    n = len(select_keyframes(plan))
    assert len([ax for ax in fig.axes if ax.patches]) == n == 4
    assert gids.count(GID_OBJECT) == n
    assert gids.count(GID_OBSTACLE) == n * len(sc.obstacles)
    assert gids.count(GID_OBJECT_END) == 2  # the two transfers
    assert gids.count(GID_FINGER) == 3  # one finger in the tilt, two in the tumble
    assert gids.count(GID_PUSH) == 2 and gids.count(GID_SUPPORT) == 1
    img = _pixels(figure_png(fig, dpi=80))
    assert np.mean(np.any(img < 245, axis=-1)) > 0.05  # drawn, not blank
    assert _near(img, PUSH_COLOR) > 20 and _near(img, SUPPORT_COLOR) > 10


def test_a_finger_without_force_draws_no_arrow():
    sc, plan = _plan("push")
    doc = push_plan(sc)
    doc["steps"][2]["fingers"][0]["force"] = [0.0, 0.0]  # the finger only touches
    touching = keyframes_figure(sc, parse_plan(doc))
    gids = _gids(touching)
    assert GID_PUSH not in gids and GID_SUPPORT not in gids and gids.count(GID_FINGER) == 1
    pushing = keyframes_figure(sc, plan)
    assert _gids(pushing).count(GID_PUSH) == 1
    # the legend's red sample is in both; the arrow adds red pixels
    red = [_near(_pixels(figure_png(f, dpi=80)), PUSH_COLOR, tol=30) for f in (touching, pushing)]
    assert red[1] > red[0] + 20


def test_planned_reference_follows_the_schedule_over_the_executed_steps():
    sc, plan = _plan("push")
    steps = resolve_plan(sc, plan, ControllerParams())
    T = steps[2].duration
    assert T == pytest.approx(0.1 / 0.05)  # 0.1 m at the controller's 0.05 m/s
    times = [(1, 0.0, 1.0), (2, 1.0, 1.0 + 2 * T), (3, 1.0 + 2 * T, 2.0 + 2 * T)]
    t = np.array([-1.0, 0.5, 1.0 + 0.5 * T, 1.0 + 1.5 * T, 1.5 + 2 * T, 10.0])
    ref = planned_reference(plan, steps, times, t)
    x0, x1 = plan.steps[0].X_WO[0], plan.steps[2].X_WO[0]
    np.testing.assert_allclose(ref[:, 0], [x0, x0, 0.5 * (x0 + x1), x1, x1, x1])
    np.testing.assert_allclose(ref[:, 1:], np.tile(plan.steps[0].X_WO[1:], (6, 1)))


@pytest.fixture(scope="module")
def push_run():
    sc, plan = _plan("push")
    return sc, plan, simulate(sc, plan)


def test_trajectory_figure_plots_planned_and_executed_poses(push_run):
    sc, plan, result = push_run
    fig = trajectory_figure(sc, plan, result)
    series = {}
    for ax in fig.axes:
        for line in ax.lines:
            series.setdefault(line.get_gid(), []).append(line)
    # x, y, theta against time, planned and executed
    assert len(series["planned"]) == len(series["executed"]) == 3
    x_exec = series["executed"][0].get_ydata()
    assert x_exec[-1] == pytest.approx(result.X_final[0])
    assert series["planned"][0].get_ydata()[-1] == pytest.approx(plan.steps[-1].X_WO[0])
    path = series["executed-path"][0]
    assert path.get_xdata()[-1] == pytest.approx(result.X_final[0])
    assert len(series["executed-tick"]) >= 10 and len(series["planned-tick"]) >= 2
    img = _pixels(figure_png(fig, dpi=80))
    assert np.mean(np.any(img < 245, axis=-1)) > 0.05


# ------------------------------------------------------------------------ files


def _push_files(tmp_path):
    from hierplan.execution.handmade import PUSH_YAML, TABLE

    sc_path = tmp_path / "push.yaml"
    sc_path.write_text(PUSH_YAML.format(max_force=10.0) + TABLE.format(table_mu=0.5))
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(push_plan(push_scenario())))
    return sc_path, plan_path


def test_cli_simulate_writes_both_figures(tmp_path, capsys):
    from hierplan.cli import main

    sc_path, plan_path = _push_files(tmp_path)
    out = tmp_path / "o"
    assert main(["simulate", str(sc_path), str(plan_path), "--out", str(out), "--no-html"]) == 0
    for name in ("keyframes.png", "trajectory.png"):
        img = matplotlib.image.imread(out / name)
        assert img.shape[0] > 200 and np.mean(np.any(img[..., :3] < 0.96, axis=-1)) > 0.05
    printed = capsys.readouterr().out
    assert str(out / "keyframes.png") in printed and str(out / "trajectory.png") in printed
    bare = tmp_path / "bare"
    code = main(
        ["simulate", str(sc_path), str(plan_path), "--out", str(bare), "--no-html",
         "--no-figures", "--time-step", "0.005"]
    )  # fmt: skip
    assert code == 0 and sorted(p.name for p in bare.iterdir()) == ["execution.json"]
