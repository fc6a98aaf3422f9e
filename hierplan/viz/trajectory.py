"""Planned against executed object trajectory of a run, and the figures of a run written out.

:func:`trajectory_figure` compares the planned and the executed object trajectory: the centre
path in the plane with orientation ticks, and ``x``, ``y``, ``theta`` against time. The planned
curve is the controller's reference: each step's planned motion laid over the interval in which
the simulation executed that step, progressing at the controller's speeds (``s_ref``) and
holding the step's pose once the schedule has run out, so lag and drift show as gaps.

:func:`write_figures` writes ``keyframes.png`` (:mod:`hierplan.viz.keyframes`) and
``trajectory.png``.

Figures use matplotlib's object-oriented API (``Figure``, rendered by Agg), never ``pyplot``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.execution.monitor import scene_box
from hierplan.viz.figures import OBSTACLE_STYLE, figure_png
from hierplan.viz.keyframes import (
    EXECUTED_COLOR,
    GID_OBSTACLE,
    GOAL_COLOR,
    OBJECT_EDGE,
    OBJECT_FACE,
    PLANNED_COLOR,
    keyframes_figure,
    plan_extent,
)

if TYPE_CHECKING:
    from hierplan.execution.controller import ControllerParams, ResolvedStep
    from hierplan.execution.outcome import ExecutionResult
    from hierplan.execution.plan_reader import Plan
    from hierplan.scenario import Scenario


def planned_reference(
    plan: Plan,
    resolved: list[ResolvedStep],
    step_times: list[tuple[int, float, float]],
    t: np.ndarray,
) -> np.ndarray:
    """``(k, 3)`` planned poses at times ``t``, as scheduled over the executed steps.

    During step ``i`` executed over ``[a, b]`` the reference is the step's motion at
    ``min(1, (t - a) / T_i)`` (``T_i`` its planned duration), or the step's pose for transits;
    before the first step the start pose, after the last finished one its pose.
    """
    t = np.asarray(t, float)
    out = np.tile(np.asarray(plan.steps[0].X_WO, float), (len(t), 1))
    for i, a, b in step_times:
        st = resolved[i]
        sel = (t >= a) & (t <= b) if i == step_times[-1][0] else (t >= a) & (t < b)
        if st.kind == "transfer" and st.motion is not None:
            for k in np.nonzero(sel)[0]:
                out[k] = st.motion.pose_at(min(1.0, (t[k] - a) / st.duration))
        else:
            out[sel] = np.asarray(st.X_WO, float)
    if step_times:
        i, _, b = step_times[-1]
        out[t > b] = np.asarray(resolved[i].X_WO, float)
    return out


def planned_path(resolved: list[ResolvedStep], samples_per_rad: float = 20.0) -> np.ndarray:
    """``(k, 3)`` poses along the whole plan (rotations sampled along their arcs)."""
    poses = [np.asarray(resolved[0].X_WO, float)]
    for st in resolved[1:]:
        if st.kind != "transfer" or st.motion is None:
            continue
        n = max(2, int(math.ceil(abs(st.motion.dtheta) * samples_per_rad)) + 1)
        poses += [st.motion.pose_at(s) for s in np.linspace(0.0, 1.0, n)[1:]]
    return np.array(poses)


def _ticks(ax, X: np.ndarray, length: float, color: str, count: int, gid: str) -> None:  # noqa: ANN001
    """About ``count`` orientation ticks, evenly spaced along the path (translation plus
    ``length`` times the turned angle)."""
    if len(X) == 0:
        return
    d = np.hypot(*np.diff(X[:, :2], axis=0).T) + length * np.abs(np.diff(X[:, 2]))
    s = np.concatenate([[0.0], np.cumsum(d)])
    marks = np.linspace(0.0, s[-1], count) if s[-1] > 0 else [0.0]
    for k in sorted({int(np.searchsorted(s, m)) for m in marks}):
        x, y, th = X[min(k, len(X) - 1)]
        ax.plot(
            [x, x + length * math.cos(th)],
            [y, y + length * math.sin(th)],
            color=color,
            lw=0.8,
            gid=gid,
        )


def trajectory_figure(
    scenario: Scenario,
    plan: Plan,
    result: ExecutionResult,
    params: ControllerParams | None = None,
) -> Figure:
    """Planned vs executed object trajectory (see the module doc).

    Args:
        scenario: the scenario.
        plan: the plan that was executed.
        result: the simulation's result.
        params: the controller settings of the simulation (their speeds time the reference).

    Raises:
        PlanFileError: when the plan does not fit the scenario.
    """
    from hierplan.execution.controller import ControllerParams, resolve_plan

    resolved = resolve_plan(scenario, plan, params or ControllerParams())
    tr = result.trajectory
    t = np.asarray(tr.t, float)
    X = np.asarray(tr.X_WO, float)
    ref = planned_reference(plan, resolved, result.step_times, t) if len(t) else X
    path = planned_path(resolved)

    fig = Figure(figsize=(11.0, 6.0))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.35, 1.0), hspace=0.12, wspace=0.18)
    ax = fig.add_subplot(gs[:, 0])
    # A lost object may fly or fall far: the axes show the scene, what lies beyond is cut.
    box = scene_box(scenario, max(0.1, 2.0 * float(scenario.object.polygon.radius)))
    Xc = X.copy()
    if len(X):
        Xc[:, 0] = np.clip(X[:, 0], box[0], box[2])
        Xc[:, 1] = np.clip(X[:, 1], box[1], box[3])
    cut = bool(len(X)) and not np.allclose(Xc[:, :2], X[:, :2])
    lo, hi = plan_extent(scenario, [*path, *Xc] if len(X) else list(path), 0.04)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    for o in scenario.obstacles:
        ax.add_patch(
            PolygonPatch(
                o.polygon.vertices, closed=True, zorder=1, gid=GID_OBSTACLE, **OBSTACLE_STYLE
            )
        )
    poly = scenario.object.polygon
    for X_draw, style in (
        (scenario.X_WO_start, {"edgecolor": "#555555", "linestyle": "-"}),
        (scenario.X_WO_goal, {"edgecolor": GOAL_COLOR, "linestyle": "--"}),
    ):
        ax.add_patch(
            PolygonPatch(poly.at(X_draw), closed=True, fill=False, lw=0.8, zorder=2, **style)
        )
    if len(X):
        ax.add_patch(
            PolygonPatch(
                poly.at(X[-1]),
                closed=True,
                facecolor=OBJECT_FACE,
                edgecolor=OBJECT_EDGE,
                alpha=0.5,
                lw=0.8,
                zorder=2,
                gid="final",
            )
        )
    tick = 0.25 * float(np.min(poly.edge_lengths))
    ax.plot(
        path[:, 0],
        path[:, 1],
        color=PLANNED_COLOR,
        ls="--",
        lw=1.0,
        zorder=4,
        label="planned",
        gid="planned-path",
    )
    _ticks(ax, path, tick, PLANNED_COLOR, 30, "planned-tick")
    if len(X):
        ax.plot(
            X[:, 0],
            X[:, 1],
            color=EXECUTED_COLOR,
            lw=1.4,
            zorder=5,
            label="executed",
            gid="executed-path",
        )
        _ticks(ax, X, tick, EXECUTED_COLOR, 30, "executed-tick")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("centre of mass path, ticks along the body x axis", fontsize=8)

    labels = (("x (m)", 1.0), ("y (m)", 1.0), ("theta (deg)", 180.0 / math.pi))
    axes = []
    for r, (label, factor) in enumerate(labels):
        a = fig.add_subplot(gs[r, 1], sharex=axes[0] if axes else None)
        axes.append(a)
        a.plot(
            t,
            factor * ref[:, r],
            color=PLANNED_COLOR,
            ls="--",
            lw=1.0,
            label="planned",
            gid="planned",
        )
        a.plot(t, factor * X[:, r], color=EXECUTED_COLOR, lw=1.2, label="executed", gid="executed")
        if cut and r < 2:
            both = np.concatenate([ref[:, r], Xc[:, r]])
            a.set_ylim(float(both.min()) - 0.02, float(both.max()) + 0.02)
        for _, _, b in result.step_times:
            a.axvline(b, color="#bbbbbb", lw=0.4, zorder=0)
        a.set_ylabel(label, fontsize=8)
        a.tick_params(labelsize=7)
        a.grid(True, lw=0.3, alpha=0.5)
        if r < 2:
            a.tick_params(labelbottom=False)
    axes[0].legend(fontsize=7, loc="best")
    axes[0].set_title("against time (grey lines: ends of steps)", fontsize=8)
    axes[-1].set_xlabel("time (s)", fontsize=8)
    verdict = "within tolerance" if result.success else "NOT within tolerance"
    fig.suptitle(
        f"{result.scenario}: planned vs executed; final error "
        f"{1000 * result.position_error:.1f} mm, {math.degrees(result.angle_error):.2f} deg "
        f"({verdict}); contact states {'followed' if result.states_followed else 'NOT followed'}"
        + ("; the object left the scene (cut at its bounds)" if cut else ""),
        fontsize=9,
    )
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.09, top=0.92)
    return fig


# ------------------------------------------------------------------------------ files


def write_figures(
    scenario: Scenario,
    plan: Plan,
    result: ExecutionResult | None,
    out: str | Path,
    dpi: int = 130,
    params: ControllerParams | None = None,
) -> dict[str, Path]:
    """Writes ``keyframes.png`` and (with a ``result``) ``trajectory.png`` into ``out``.

    Returns:
        The files written, by name.
    """
    from hierplan.io import write_atomic

    out = Path(out)
    files = {
        "keyframes.png": write_atomic(
            out / "keyframes.png",
            figure_png(keyframes_figure(scenario, plan, params=params), dpi=dpi),
        )
    }
    if result is not None:
        files["trajectory.png"] = write_atomic(
            out / "trajectory.png",
            figure_png(trajectory_figure(scenario, plan, result, params), dpi=dpi),
        )
    return files


__all__ = ["planned_path", "planned_reference", "trajectory_figure", "write_figures"]
