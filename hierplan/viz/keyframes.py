"""Figures of a plan and its execution: key frames (paper Figs. 9 and 10) and trajectories.

:func:`keyframes_figure` draws selected steps of a plan side by side, in the style of the paper's
Figs. 9 and 10: the obstacles, the object at the step's pose (a transfer is drawn at the pose
where it starts, which is where its forces are defined, with its end pose dashed and its pivot
or translation marked), the goal outline, every finger contact as a dot, and each finger's
planned force as an arrow ending at the contact. Red arrows are *pushing* fingers (in a
transfer, ``dc . f > 0``: the force points with the contact's motion, the fingers the controller
drives, paper IV-D); blue arrows are fingers that hold or support. Arrow lengths are
proportional to the force, one scale for the whole figure.

:func:`select_keyframes` chooses the steps: the start, the last step and one step of every run
of consecutive steps with the same contact state (its first transfer, else its first step), so
every contact state of the plan appears; remaining places up to ``max_frames`` go to the other
transfers, spread along the plan.

:func:`trajectory_figure` compares the planned and the executed object trajectory: the centre
path in the plane with orientation ticks, and ``x``, ``y``, ``theta`` against time. The planned
curve is the controller's reference: each step's planned motion laid over the interval in which
the simulation executed that step, progressing at the controller's speeds (``s_ref``) and
holding the step's pose once the schedule has run out, so lag and drift show as gaps.

Figures use matplotlib's object-oriented API (``Figure``, rendered by Agg), never ``pyplot``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrow
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.contacts import ContactState, state_to_str
from hierplan.geometry import rotate_vectors, transform_points
from hierplan.viz.figures import OBSTACLE_STYLE, figure_png

if TYPE_CHECKING:
    from hierplan.execution.controller import ControllerParams, ResolvedStep
    from hierplan.execution.plan_reader import Plan
    from hierplan.execution.simulate import ExecutionResult
    from hierplan.scenario import Scenario

PUSH_COLOR = "#d62728"
SUPPORT_COLOR = "#1f5fbf"
OBJECT_FACE = "#f2a65a"
OBJECT_EDGE = "#8a4a12"
GOAL_COLOR = "#1f7a2c"
PLANNED_COLOR = "#202020"
EXECUTED_COLOR = "#e07020"

# gids of the drawn artists (tests and callers can find them with ``artist.get_gid()``)
GID_OBJECT = "object"
GID_OBJECT_END = "object-end"
GID_OBSTACLE = "obstacle"
GID_GOAL = "goal"
GID_FINGER = "finger"
GID_PUSH = "force-push"
GID_SUPPORT = "force-support"


@dataclass(frozen=True)
class FingerDrawing:
    """One finger of a key frame.

    Attributes:
        finger: finger index.
        p_W: contact point (world).
        f_W: planned force on the object (world).
        pushing: whether the finger is driven along its force (a transfer with ``dc . f > 0``).
    """

    finger: int
    p_W: np.ndarray
    f_W: np.ndarray
    pushing: bool


@dataclass(frozen=True)
class Keyframe:
    """What one panel of :func:`keyframes_figure` shows.

    Attributes:
        step: index of the plan step.
        kind: ``start``, ``transit`` or ``transfer``.
        motion: the transfer's motion type (``None`` otherwise).
        state: the step's contact state.
        X_WO: pose drawn: the start of a transfer, the step's pose otherwise.
        X_end: the pose a transfer ends at (``None`` otherwise).
        pivot_W: centre of a rotation (``None`` otherwise).
        fingers: the fingers on the object.
    """

    step: int
    kind: str
    motion: str | None
    state: ContactState
    X_WO: np.ndarray
    X_end: np.ndarray | None
    pivot_W: np.ndarray | None
    fingers: tuple[FingerDrawing, ...]


# ------------------------------------------------------------------------- key frames


def state_runs(plan: Plan) -> list[tuple[int, int]]:
    """``(first, last)`` step indices of the runs of consecutive steps with equal states.

    Their states, in order, are :meth:`Plan.state_sequence`.
    """
    runs: list[tuple[int, int]] = []
    for i, st in enumerate(plan.steps):
        if runs and plan.state_of(plan.steps[runs[-1][0]]) == plan.state_of(st):
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    return runs


def select_keyframes(plan: Plan, max_frames: int = 12) -> list[int]:
    """Step indices to draw, in order (see the module doc).

    Every contact state of the plan is represented even when that needs more than
    ``max_frames`` frames; otherwise at most ``max_frames`` are chosen.

    Raises:
        ValueError: when ``max_frames < 1`` or the plan has no steps.
    """
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    n = len(plan.steps)
    if n == 0:
        raise ValueError("the plan has no steps")
    chosen = {0, n - 1}
    for a, b in state_runs(plan):
        transfers = [i for i in range(a, b + 1) if plan.steps[i].kind == "transfer"]
        chosen.add(transfers[0] if transfers else a)
    rest = [i for i in range(n) if plan.steps[i].kind == "transfer" and i not in chosen]
    while rest and len(chosen) < max_frames:
        # the transfer farthest (in steps) from every frame chosen so far; ties: the earliest
        best = max(rest, key=lambda i: (min(abs(i - j) for j in chosen), -i))
        chosen.add(best)
        rest.remove(best)
    return sorted(chosen)


def keyframe(plan: Plan, resolved: list[ResolvedStep], i: int) -> Keyframe:
    """The :class:`Keyframe` of step ``i`` (``resolved`` from ``resolve_plan``)."""
    st = resolved[i]
    transfer = st.kind == "transfer"
    X = np.asarray(resolved[i - 1].X_WO if transfer and i > 0 else st.X_WO, float)
    fingers = []
    for j, c in enumerate(st.fingers):
        if c is None:
            continue
        pushing = transfer and st.push_sign[j] > 0
        fingers.append(
            FingerDrawing(j, transform_points(X, c.p_O), rotate_vectors(X[2], c.f_O), pushing)
        )
    m = st.motion
    return Keyframe(
        step=i,
        kind=st.kind,
        motion=None if m is None else m.type,
        state=plan.state_of(plan.steps[i]),
        X_WO=X,
        X_end=np.asarray(st.X_WO, float) if transfer else None,
        pivot_W=None if m is None or m.pivot_W is None else np.asarray(m.pivot_W, float),
        fingers=tuple(fingers),
    )


def plan_keyframes_to_draw(
    scenario: Scenario,
    plan: Plan,
    max_frames: int = 12,
    params: ControllerParams | None = None,
) -> list[Keyframe]:
    """The key frames of :func:`keyframes_figure`, without drawing them.

    Raises:
        PlanFileError: when the plan does not fit the scenario.
    """
    from hierplan.execution.controller import ControllerParams, resolve_plan

    resolved = resolve_plan(scenario, plan, params or ControllerParams())
    return [keyframe(plan, resolved, i) for i in select_keyframes(plan, max_frames)]


def _plan_extent(
    scenario: Scenario, poses: list[np.ndarray], margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the object over ``poses`` and at the goal, plus ``margin``."""
    poly = scenario.object.polygon
    P = np.vstack([poly.at(X) for X in [*poses, scenario.X_WO_goal]])
    return P.min(axis=0) - margin, P.max(axis=0) + margin


def _wrap_title(text: str, width: int) -> str:
    words = text.split(" ")
    lines, line = [], ""
    for w in words:
        if line and len(line) + 1 + len(w) > width:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}" if line else w
    lines.append(line)
    return "\n".join(lines)


def keyframes_figure(
    scenario: Scenario,
    plan: Plan,
    max_frames: int = 12,
    columns: int = 4,
    panel_in: float = 3.0,
    params: ControllerParams | None = None,
) -> Figure:
    """A figure of :func:`select_keyframes` panels (see the module doc).

    Args:
        scenario: the scenario the plan is for.
        plan: a parsed, successful plan.
        max_frames: the most panels, unless more are needed to show every contact state.
        columns: panels per row.
        panel_in: width of a panel (inches).
        params: controller settings (used to resolve the plan; defaults otherwise).

    Raises:
        PlanFileError: when the plan does not fit the scenario.
    """
    frames = plan_keyframes_to_draw(scenario, plan, max_frames, params)
    poly = scenario.object.polygon
    lo, hi = _plan_extent(scenario, [np.asarray(s.X_WO) for s in plan.steps], 0.04)
    span = hi - lo
    ncols = max(1, min(columns, len(frames)))
    nrows = math.ceil(len(frames) / ncols)
    aspect = float(span[1] / span[0])
    panel_h = panel_in * aspect + 0.55
    fig = Figure(figsize=(panel_in * ncols, panel_h * nrows + 0.45))
    forces = [float(np.hypot(*f.f_W)) for k in frames for f in k.fingers]
    f_max = max([*forces, 1e-9])
    scale = 0.18 * float(np.max(span)) / f_max  # metres per newton
    head = 0.012 * float(np.max(span))
    for n, k in enumerate(frames):
        ax = fig.add_subplot(nrows, ncols, n + 1)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for o in scenario.obstacles:
            ax.add_patch(
                PolygonPatch(
                    o.polygon.vertices, closed=True, zorder=1, gid=GID_OBSTACLE, **OBSTACLE_STYLE
                )
            )
        ax.add_patch(
            PolygonPatch(
                poly.at(scenario.X_WO_goal),
                closed=True,
                fill=False,
                edgecolor=GOAL_COLOR,
                linestyle="--",
                linewidth=0.8,
                zorder=2,
                gid=GID_GOAL,
            )
        )
        ax.add_patch(
            PolygonPatch(
                poly.at(k.X_WO),
                closed=True,
                facecolor=OBJECT_FACE,
                edgecolor=OBJECT_EDGE,
                linewidth=1.2,
                alpha=0.9,
                zorder=3,
                gid=GID_OBJECT,
            )
        )
        if k.X_end is not None:
            ax.add_patch(
                PolygonPatch(
                    poly.at(k.X_end),
                    closed=True,
                    fill=False,
                    edgecolor=OBJECT_EDGE,
                    linestyle=":",
                    linewidth=1.0,
                    zorder=3,
                    gid=GID_OBJECT_END,
                )
            )
            if k.pivot_W is not None:
                ax.plot(*k.pivot_W, marker="x", color="black", markersize=5, zorder=6)
            else:
                d = k.X_end[:2] - k.X_WO[:2]
                if float(np.hypot(*d)) > 1e-9:
                    ax.annotate(
                        "",
                        xy=tuple(k.X_end[:2]),
                        xytext=tuple(k.X_WO[:2]),
                        arrowprops={"arrowstyle": "->", "color": "black", "lw": 0.8},
                        zorder=6,
                    )
        for fd in k.fingers:
            mag = float(np.hypot(*fd.f_W))
            color = PUSH_COLOR if fd.pushing else SUPPORT_COLOR
            if mag > 1e-6:
                length = mag * scale
                u = fd.f_W / mag
                tail = fd.p_W - length * u
                ax.add_patch(
                    FancyArrow(
                        tail[0],
                        tail[1],
                        *(length * u),
                        width=0.25 * head,
                        head_width=head,
                        head_length=min(1.2 * head, 0.6 * length),
                        length_includes_head=True,
                        color=color,
                        zorder=7,
                        gid=GID_PUSH if fd.pushing else GID_SUPPORT,
                    )
                )
            ax.add_patch(
                Circle(
                    tuple(fd.p_W),
                    0.006 * float(np.max(span)),
                    facecolor="white",
                    edgecolor="black",
                    linewidth=0.8,
                    zorder=8,
                    gid=GID_FINGER,
                )
            )
        what = k.kind if k.motion is None else f"{k.kind} ({k.motion})"
        title = f"step {k.step}: {what}\n" + _wrap_title(state_to_str(k.state), 48)
        ax.set_title(title, fontsize=6.5)
    handles = [
        Line2D([], [], color=PUSH_COLOR, lw=2, label="pushing finger force"),
        Line2D([], [], color=SUPPORT_COLOR, lw=2, label="holding / supporting finger force"),
        Line2D([], [], color=OBJECT_EDGE, lw=1, ls=":", label="end of the transfer"),
        Line2D([], [], color=GOAL_COLOR, lw=1, ls="--", label="goal"),
        Line2D([], [], color="black", marker="x", lw=0, label="pivot"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.suptitle(
        f"{plan.scenario}: key frames of the plan ({len(plan.steps)} steps, "
        f"{len(plan.state_sequence())} contact states; arrows {1 / scale:.0f} N per metre)",
        fontsize=9,
    )
    fig.subplots_adjust(
        left=0.02,
        right=0.98,
        bottom=0.4 / fig.get_figheight() + 0.03,
        top=1 - 0.35 / fig.get_figheight() - 0.02,
        wspace=0.05,
        hspace=0.35,
    )
    return fig


# ------------------------------------------------------------------------- trajectory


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
    lo, hi = _plan_extent(scenario, [*path, *X] if len(X) else list(path), 0.04)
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
        f"({verdict}); contact states {'followed' if result.states_followed else 'NOT followed'}",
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


__all__ = [
    "FingerDrawing",
    "Keyframe",
    "keyframe",
    "keyframes_figure",
    "plan_keyframes_to_draw",
    "planned_path",
    "planned_reference",
    "select_keyframes",
    "state_runs",
    "trajectory_figure",
    "write_figures",
]
