"""Paper Fig. 2: the robot contact space of one object pose, for two fingers.

The left panel is the ``(N + 1) x (N + 1)`` grid of finger pairs: the horizontal axis is
``hand_1``'s contact ``c1``, the vertical axis ``hand_2``'s ``c2``; the leftmost column and the
bottom row are ``none``. Cells are coloured as in the paper: green, stabilisable with at most one
hand placed; red, both hands placed and one of them alone suffices (the other hand is free);
blue, both hands needed; grey, geometrically inaccessible (or both hands on one point); white,
accessible but not stabilisable. Thin lines separate the object's edges. The right panel shows
the object at the pose among the obstacles, with the contact points (filled: accessible) and
their indices.

Rendering uses the object-oriented matplotlib API to PNG bytes, like
:mod:`hierplan.viz.figures`; callers write the bytes with :func:`hierplan.io.write_atomic`.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.geometry import Pose, transform_points
from hierplan.viz.figures import OBSTACLE_STYLE, START_STYLE

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.planners.robot_contact import RobotContactSpace
    from hierplan.programs.force_feasibility import ForceFeasibilitySolver
    from hierplan.scenario import Scenario

CLASS_COLOURS = {
    "one_hand": ("#3aa655", "one hand stable"),
    "other_hand_free": ("#d9453d", "other hand free"),
    "two_hands": ("#3d6fd9", "two hands needed"),
    "inaccessible": ("#9e9e9e", "inaccessible"),
    "unstable": ("#ffffff", "not stabilisable"),
}
"""Cell class -> (colour, legend text), in legend order."""

_ORDER = list(CLASS_COLOURS)


def class_grid(space: RobotContactSpace) -> np.ndarray:
    """``grid[c2][c1]`` = index of the cell class in :data:`CLASS_COLOURS` (row 0 = none).

    >>> from types import SimpleNamespace
    >>> s = SimpleNamespace(cells=(("one_hand", "unstable"), ("two_hands", "inaccessible")))
    >>> class_grid(s).tolist()
    [[0, 2], [4, 3]]
    """
    cells = space.cells
    return np.array(
        [[_ORDER.index(cells[a][b]) for a in range(len(cells))] for b in range(len(cells))]
    )


def rcg_figure(
    scenario: Scenario,
    X_WO: Pose,
    state: ContactState,
    space: RobotContactSpace,
    title: str | None = None,
) -> Figure:
    """The Fig. 2 figure of ``space`` (from :func:`robot_contact_space`) at pose ``X_WO``."""
    from hierplan.contacts import state_to_str
    from hierplan.planners.robot_contact import accessible_points

    pts = space.points
    n = len(pts)
    fig = Figure(figsize=(11.0, 5.4))
    ax = fig.add_axes((0.06, 0.17, 0.42, 0.73))
    grid = class_grid(space)
    cmap = ListedColormap([CLASS_COLOURS[k][0] for k in _ORDER])
    ax.imshow(
        grid,
        origin="lower",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(_ORDER) - 0.5,
        interpolation="nearest",
        extent=(-0.5, n + 0.5, -0.5, n + 0.5),
    )
    # Cell borders, and heavier lines between edges of the object.
    for k in range(n + 2):
        ax.axhline(k - 0.5, color="#d0d0d0", lw=0.3)
        ax.axvline(k - 0.5, color="#d0d0d0", lw=0.3)
    edges = [p.edge for p in pts]
    cuts = [0.5] + [i + 0.5 for i in range(1, n) if edges[i] != edges[i - 1]]
    for c in cuts:
        ax.axhline(c, color="#202020", lw=0.8)
        ax.axvline(c, color="#202020", lw=0.8)
    every = max(1, n // 12)
    ticks = [0] + [k + 1 for k in range(0, n, every)]
    labels = ["none"] + [str(k) for k in range(0, n, every)]
    ax.set_xticks(ticks, labels, fontsize=7)
    ax.set_yticks(ticks, labels, fontsize=7)
    ax.set_xlabel("hand 1 contact c1 (point index)")
    ax.set_ylabel("hand 2 contact c2 (point index)")
    # Edge names along the top.
    starts = [0] + [i for i in range(1, n) if edges[i] != edges[i - 1]]
    ends = starts[1:] + [n]
    for a, b in zip(starts, ends, strict=True):
        ax.text((a + b) / 2 + 0.5, n + 0.9, f"e{edges[a]}", ha="center", va="bottom", fontsize=8)
    ax.set_xlim(-0.5, n + 0.5)
    ax.set_ylim(-0.5, n + 0.5)
    handles = [Patch(facecolor=c, edgecolor="#606060", label=t) for c, t in CLASS_COLOURS.values()]
    fig.legend(
        handles=handles,
        loc="lower center",
        bbox_to_anchor=(0.27, 0.0),
        ncol=3,
        fontsize=7,
        frameon=False,
    )

    # The scene at the pose.
    bx = fig.add_axes((0.56, 0.12, 0.41, 0.78))
    V = scenario.object.polygon.at(np.asarray(X_WO, float))
    for o in scenario.obstacles:
        bx.add_patch(PolygonPatch(o.polygon.vertices, closed=True, **OBSTACLE_STYLE))
    bx.add_patch(PolygonPatch(V, closed=True, **START_STYLE))
    acc = accessible_points(scenario, X_WO, state, pts)
    P = transform_points(np.asarray(X_WO, float), np.array([p.p_O for p in pts]))
    bx.scatter(P[acc, 0], P[acc, 1], s=12, color="#202020", zorder=5, label="accessible")
    bx.scatter(
        P[~acc, 0],
        P[~acc, 1],
        s=12,
        facecolor="white",
        edgecolor="#202020",
        zorder=5,
        label="inaccessible",
    )
    centre = V.mean(axis=0)
    radius = float(np.max(np.hypot(*(V - centre).T)))
    for k in range(0, n, every):
        d = P[k] - centre
        q = P[k] + 0.12 * radius * d / max(float(np.hypot(*d)), 1e-12)
        bx.text(q[0], q[1], str(k), fontsize=7, ha="center", va="center", zorder=6)
    lo = V.min(axis=0) - 1.3 * radius
    hi = V.max(axis=0) + 1.3 * radius
    bx.set_xlim(lo[0], hi[0])
    bx.set_ylim(lo[1], hi[1])
    bx.set_aspect("equal")
    bx.set_xlabel("x (m)")
    bx.set_ylabel("y (m)")
    bx.legend(loc="upper right", fontsize=7)
    counts = {k: int(np.sum(grid == i)) for i, k in enumerate(_ORDER)}
    bx.set_title(
        f"pose ({X_WO[0]:.3f}, {X_WO[1]:.3f}, {X_WO[2]:.3f}), {state_to_str(state)}",
        fontsize=8,
    )
    fig.suptitle(
        title
        or (
            f"Robot contact space of {scenario.name}: {n} points, "
            f"{sum(counts[k] for k in _ORDER[:3])} stabilisable pairs, "
            f"programs solved: {space.programs_solved}"
        ),
        fontsize=10,
    )
    return fig


def rcg_png(
    scenario: Scenario,
    X_WO: Pose,
    state: ContactState,
    surface_discretization: int | None = None,
    dpi: int = 150,
    title: str | None = None,
    solver: ForceFeasibilitySolver | None = None,
) -> bytes:
    """PNG bytes of the Fig. 2 figure of one pose (classifies the space first)."""
    from hierplan.planners.robot_contact import robot_contact_space

    space = robot_contact_space(scenario, X_WO, state, surface_discretization, solver=solver)
    fig = rcg_figure(scenario, X_WO, state, space, title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def run_rcg(args: argparse.Namespace) -> int:
    """``hierplan rcg SCENARIO --pose-index I --out DIR``: Fig. 2 of pose ``I`` of the pose path.

    Runs the object-contact and object-pose stages (with the scenario's planner settings, or the
    overrides in ``args``), takes pose ``I`` of the pose path (negative counts from the end) and
    writes ``DIR/<scenario>_rcg_pose<I>.png``. Exit codes: 0 written, 1 an earlier stage found no
    path, 2 bad input (including an index outside the path).
    """
    from hierplan.io import write_atomic
    from hierplan.planners.object_contact import plan_object_contacts
    from hierplan.planners.object_pose import plan_object_poses
    from hierplan.problem import load_scenario

    for flag, value, low in (
        ("--surface-discretization", args.surface_discretization, 3),
        ("--poses-per-state", args.poses_per_state, 1),
        ("--seed", args.seed, 0),
    ):
        if value is not None and value < low:
            print(f"{flag} must be >= {low}, got {value}", file=sys.stderr)
            return 2
    scenario = load_scenario(args.scenario).with_planner(
        surface_discretization=args.surface_discretization,
        poses_per_state=args.poses_per_state,
        random_seed=args.seed,
    )
    oc = plan_object_contacts(scenario)
    if not oc:
        print(f"object-contact stage: {oc.reason}", file=sys.stderr)
        return 1
    op = plan_object_poses(scenario, oc.path)
    if not op:
        print(f"object-pose stage: {op.reason}", file=sys.stderr)
        return 1
    count = len(op.path)
    i = args.pose_index
    if not -count <= i < count:
        print(
            f"--pose-index {i} is outside the pose path of {count} poses "
            f"(0..{count - 1}, or -{count}..-1 from the end)",
            file=sys.stderr,
        )
        return 2
    i %= count
    node = op.path[i]
    png = rcg_png(scenario, node.pose, node.state, dpi=args.dpi)
    print(write_atomic(Path(args.out) / f"{scenario.name}_rcg_pose{i}.png", png))
    return 0
