"""Key frames of a plan (paper Figs. 9 and 10).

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

The planned against executed trajectory of a run is :mod:`hierplan.viz.trajectory`.

Figures use matplotlib's object-oriented API (``Figure``, rendered by Agg), never ``pyplot``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrow
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.contacts import ContactState, state_to_str
from hierplan.geometry import rotate_vectors, transform_points
from hierplan.viz.figures import OBSTACLE_STYLE

if TYPE_CHECKING:
    from hierplan.execution.controller import ControllerParams, ResolvedStep
    from hierplan.execution.plan_reader import Plan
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


def plan_extent(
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
    lo, hi = plan_extent(scenario, [np.asarray(s.X_WO) for s in plan.steps], 0.04)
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


__all__ = [
    "FingerDrawing",
    "Keyframe",
    "keyframe",
    "keyframes_figure",
    "plan_keyframes_to_draw",
    "select_keyframes",
    "state_runs",
]
