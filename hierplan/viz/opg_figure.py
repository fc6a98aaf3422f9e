"""The figure of an object-pose path: the object's outline at every pose, coloured by its state.

Obstacles are grey; each pose of the path is drawn as an outline in the colour of its contact
state (one colour per state of the contact-state path, listed in the legend), waypoints between
the two primitives of one connection dashed, start and goal filled. The centre of mass is joined
from pose to pose, and rotation pivots are marked with crosses. Rendered off-screen to PNG bytes
with the object-oriented matplotlib API (no ``pyplot``).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.contacts import state_to_list, state_to_str
from hierplan.viz.figures import OBSTACLE_STYLE, figure_png

if TYPE_CHECKING:
    import argparse

    from hierplan.planners.object_pose import ObjectPoseResult
    from hierplan.scenario import Scenario

STATE_COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


def _layer_colour(layer: int) -> str:
    return STATE_COLOURS[layer % len(STATE_COLOURS)]


def opg_path_figure(scenario: Scenario, result: ObjectPoseResult, width_in: float = 9.0) -> Figure:
    """A new figure of ``result``'s pose path over the scenario (see the module docstring).

    A result without a path shows the scenario with the start and goal and the reason as title.
    """
    poly = scenario.object.polygon
    pts = [o.polygon.vertices for o in scenario.obstacles]
    poses = [n.pose for n in result.path] or [scenario.X_WO_start, scenario.X_WO_goal]
    pts += [poly.at(X) for X in poses]
    P = np.vstack(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    margin = 0.06 * float(np.max(hi - lo))
    lo, hi = lo - margin, hi + margin
    w, h = hi - lo
    plot_w = width_in - 1.0
    plot_h = float(np.clip(plot_w * h / w, 1.5, 1.2 * width_in))
    legend_h = 0.16 * (len(result.contact_path) + 1) + 0.1
    H = plot_h + 0.85 + legend_h
    fig = Figure(figsize=(width_in, H))
    ax = fig.add_axes((0.75 / width_in, (0.5 + legend_h) / H, plot_w / width_in, plot_h / H))
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    for o in scenario.obstacles:
        ax.add_patch(PolygonPatch(o.polygon.vertices, closed=True, zorder=1, **OBSTACLE_STYLE))
    if result.path:
        for n in result.path:
            colour = _layer_colour(n.layer)
            filled = n.kind in ("start", "goal")
            ax.add_patch(
                PolygonPatch(
                    poly.at(n.pose),
                    closed=True,
                    facecolor=colour if filled else "none",
                    alpha=0.35 if filled else 0.9,
                    edgecolor=colour,
                    linewidth=1.4 if filled else 0.9,
                    linestyle="--" if n.kind == "waypoint" else "-",
                    zorder=3,
                )
            )
        com = np.array([n.pose[:2] for n in result.path])
        ax.plot(com[:, 0], com[:, 1], color="#303030", linewidth=0.7, marker=".", ms=3, zorder=4)
        piv = np.array([m.pivot_W for m in result.motions if m.type == "rotation"]).reshape(-1, 2)
        if len(piv):
            ax.plot(piv[:, 0], piv[:, 1], "x", color="black", ms=5, mew=1.0, zorder=5)
    else:
        for X in (scenario.X_WO_start, scenario.X_WO_goal):
            ax.add_patch(PolygonPatch(poly.at(X), closed=True, fill=False, ec="k", zorder=3))
    handles = [
        Line2D([], [], color=_layer_colour(i), lw=2, label=f"{i}: {state_to_str(S)}")
        for i, S in enumerate(result.contact_path)
    ]
    handles.append(Line2D([], [], color="black", marker="x", lw=0, label="rotation pivot"))
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.75 / width_in, (legend_h + 0.05) / H),
        borderaxespad=0.0,
        handlelength=1.5,
        labelspacing=0.25,
        fontsize=7,
        frameon=False,
        ncol=1,
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    c = result.counts
    if result:
        title = (
            f"{scenario.name}: object-pose path, {c.path_graph_nodes} graph nodes "
            f"({c.path_nodes} poses, {c.motions} motions) of {c.nodes} in the OPG"
        )
    else:
        title = f"{scenario.name}: no object-pose path ({result.status.value}): {result.reason}"
        title = title if len(title) <= 140 else title[:137] + "..."
    ax.set_title(title, fontsize=8)
    return fig


def opg_path_png(scenario: Scenario, result: ObjectPoseResult, dpi: int = 150) -> bytes:
    """PNG bytes of :func:`opg_path_figure`."""
    return figure_png(opg_path_figure(scenario, result), dpi=dpi)


def run_opg(args: argparse.Namespace) -> int:
    """``hierplan opg SCENARIO --out DIR [--poses-per-state N] [--seed N]``.

    Runs the object-contact planner, then the object-pose planner along its contact paths,
    shortest first, skipping paths through a transition an earlier OPG found blocked
    (:func:`~hierplan.planners.object_pose.plan_over_contact_paths`). Prints the counts and
    writes ``DIR/opg.json`` (contact path, pose path with states, motions with their contact
    modes, counts) and, when a pose path exists, ``DIR/opg_path.png``. Exit codes: 0 a pose path
    was found, 1 none was (the JSON is still written), 2 bad input.
    """
    from hierplan.io import write_atomic, write_json_atomic
    from hierplan.planners.object_contact import plan_object_contacts
    from hierplan.planners.object_pose import plan_over_contact_paths
    from hierplan.problem import load_scenario
    from hierplan.programs.geometric_validity import ValidityChecker

    for name, value, low in (
        ("--seed", args.seed, 0),
        ("--poses-per-state", args.poses_per_state, 1),
        ("--max-contact-paths", args.max_contact_paths, 1),
    ):
        if value is not None and value < low:
            print(f"{name} must be >= {low}, got {value}", file=sys.stderr)
            return 2
    scenario = load_scenario(args.scenario).with_planner(
        random_seed=args.seed, poses_per_state=args.poses_per_state
    )
    checker = ValidityChecker(scenario)
    oc = plan_object_contacts(scenario, checker=checker)
    print(
        f"{scenario.name}: object-contact {oc.status.value}"
        + (f": {oc.reason}" if oc.reason else "")
    )
    search = plan_over_contact_paths(
        scenario, oc.paths(), max_paths=args.max_contact_paths, checker=checker
    )
    res = search.result
    print(
        f"object-pose: {'found' if search else 'no path'}"
        + (f": {search.reason}" if search.reason else "")
    )
    print(
        f"contact paths tried {search.tried}, skipped {search.skipped} (through "
        f"{len(search.blocked)} blocked transitions), time {search.time_s:.2f} s"
    )
    doc = {
        "scenario": scenario.name,
        "random_seed": scenario.planner.random_seed,
        "poses_per_state": scenario.planner.poses_per_state,
        "contact_paths_tried": search.tried,
        "contact_paths_skipped": search.skipped,
        "blocked_transitions": [[state_to_list(a), state_to_list(b)] for a, b in search.blocked],
        "reason": search.reason,
    }
    if res is not None:
        c = res.counts
        for k, S in enumerate(res.contact_path):
            print(f"  {k:2d}  {state_to_str(S)}  ({c.nodes_per_layer[k]} nodes)")
        print(
            f"OPG: {c.nodes} nodes ({c.sampled} sampled, {c.transition} transition, "
            f"{c.extension} extension, start and goal), {c.edges} edges, "
            f"{c.motions_checked} motions checked, {c.validity_programs} IPOPT programs; "
            f"path: {c.path_graph_nodes} graph nodes, {c.path_nodes} poses, {c.motions} motions; "
            f"{res.time_s:.2f} s"
        )
        doc.update(res.to_dict())
        doc["reason"] = search.reason
    print(write_json_atomic(args.out / "opg.json", doc))
    if search:
        print(write_atomic(args.out / "opg_path.png", opg_path_png(scenario, res, args.dpi)))
        return 0
    return 1
