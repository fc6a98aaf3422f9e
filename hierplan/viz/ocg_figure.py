"""Drawings of an object-contact path, and the ``hierplan ocg`` command.

Each state of the path gets one panel: the obstacles in grey, the object's outline at the state's
witness pose, and the features that touch highlighted on both sides (edges as thick lines,
vertices as dots, one colour per principal contact). Figures use the object-oriented matplotlib
API and are rendered to PNG bytes (:func:`hierplan.viz.figures.figure_png`); callers write them
with :func:`hierplan.io.write_atomic`.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.contacts import ContactState, state_key, state_to_str
from hierplan.geometry import ConvexPolygon, Feature, Pose
from hierplan.viz.figures import OBSTACLE_STYLE, figure_png

if TYPE_CHECKING:
    from hierplan.planners.object_contact import ObjectContactResult
    from hierplan.scenario import Scenario

CONTACT_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e")
"""One colour per principal contact of a state, in ``state_key`` order."""

OBJECT_STYLE = {"facecolor": "none", "edgecolor": "#202020", "linewidth": 1.2}


def feature_points(vertices_W: np.ndarray, poly: ConvexPolygon, f: Feature) -> np.ndarray:
    """World points of a feature: one row for a vertex, its two ends for an edge.

    >>> sq = ConvexPolygon(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    >>> feature_points(sq.vertices, sq, Feature("e", 3)).tolist()
    [[0.0, 1.0], [0.0, 0.0]]
    """
    return vertices_W[list(poly.feature_vertices(f))]


def _highlight(ax: Axes, P: np.ndarray, colour: str) -> None:
    if len(P) == 1:
        ax.plot(P[:, 0], P[:, 1], "o", ms=5, color=colour, zorder=6)
    else:
        ax.plot(P[:, 0], P[:, 1], "-", lw=3.5, color=colour, alpha=0.8, zorder=6)


def draw_state(
    ax: Axes,
    scenario: Scenario,
    state: ContactState,
    X_WO: Pose,
    *,
    title: str = "",
    window: float | None = None,
) -> None:
    """Draws the object at ``X_WO`` among the obstacles with the features of ``state`` marked.

    Args:
        ax: the axes (aspect set equal).
        scenario: the scenario.
        state: the contact state realised at ``X_WO``.
        X_WO: the pose.
        title: the panel's title.
        window: half-width of the square shown around the object (default: 3 object radii).
    """
    poly = scenario.object.polygon
    V = poly.at(X_WO)
    for o in scenario.obstacles:
        ax.add_patch(PolygonPatch(o.polygon.vertices, closed=True, zorder=1, **OBSTACLE_STYLE))
    ax.add_patch(PolygonPatch(V, closed=True, zorder=3, **OBJECT_STYLE))
    ax.plot([X_WO[0]], [X_WO[1]], "+", color="#202020", zorder=4)
    for k, pc in enumerate(state_key(state)):
        colour = CONTACT_COLOURS[k % len(CONTACT_COLOURS)]
        obs = scenario.obstacle(pc.obstacle).polygon
        _highlight(ax, feature_points(obs.vertices, obs, pc.fixed), colour)
        _highlight(ax, feature_points(V, poly, pc.object), colour)
    w = 3.0 * poly.radius if window is None else window
    ax.set_xlim(X_WO[0] - w, X_WO[0] + w)
    ax.set_ylim(X_WO[1] - w, X_WO[1] + w)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=5)
    ax.set_title(title, fontsize=6, wrap=True)


def ocg_path_figure(
    scenario: Scenario, result: ObjectContactResult, *, columns: int = 4, panel_in: float = 2.3
) -> Figure:
    """One panel per state of ``result.path`` at its witness pose (see :func:`draw_state`)."""
    n = max(1, len(result.path))
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(cols * panel_in, rows * panel_in + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[len(result.path) :]:
        ax.set_axis_off()
    for k, (state, ax) in enumerate(zip(result.path, axes.flat, strict=False)):
        draw_state(
            ax,
            scenario,
            state,
            result.witness[state],
            title=f"{k}: {state_to_str(state)}",
        )
    fig.suptitle(f"{scenario.name}: object-contact path, {len(result.path)} states", fontsize=8)
    return fig


def ocg_path_png(scenario: Scenario, result: ObjectContactResult, dpi: int = 150) -> bytes:
    """PNG bytes of :func:`ocg_path_figure`."""
    return figure_png(ocg_path_figure(scenario, result), dpi=dpi)


def run_ocg(args: argparse.Namespace) -> int:
    """``hierplan ocg SCENARIO --out DIR [--seed N] [--no-seeds] [--search robust|bfs]``.

    Builds the object-contact graph, prints the path and the counts, and writes ``DIR/ocg.json``
    (states with text form, PCs and witness poses, edges, pieces, path, seeds, counts) and, when
    a path exists, ``DIR/ocg_path.png``. With ``--no-seeds`` the scenario's seeds are ignored and
    the automatic seed search runs. Exit codes: 0 a path was found, 1 none was (the JSON is still
    written, with the status and reason), 2 bad input.
    """
    from hierplan.io import write_atomic, write_json_atomic
    from hierplan.planners.object_contact import plan_object_contacts
    from hierplan.problem import load_scenario

    if args.seed is not None and args.seed < 0:
        print(f"--seed must be >= 0, got {args.seed}", file=sys.stderr)
        return 2
    scenario = load_scenario(args.scenario).with_planner(random_seed=args.seed)
    result = plan_object_contacts(scenario, use_user_seeds=not args.no_seeds, search=args.search)
    print(
        f"{scenario.name}: {result.status.value}" + (f": {result.reason}" if result.reason else "")
    )
    for k, (state, piece) in enumerate(zip(result.path, result.path_pieces, strict=True)):
        X = result.witness[state]
        print(f"  {k:2d}  {piece}  at [{X[0]:.4f}, {X[1]:.4f}, {X[2]:.4f}]")
    print(
        f"path: {len(result.path)} states, cost {result.path_cost:.2f} ({result.search}); "
        f"seeds: {len(result.seeds)} ({result.seed_source}); "
        f"states generated {result.states_generated}, valid {result.states_valid}, "
        f"pieces {result.piece_graph.number_of_nodes()}, edges {result.graph.number_of_edges()}, "
        f"IPOPT programs solved {result.programs_solved}, time {result.time_s:.2f} s"
    )
    doc = {
        "scenario": scenario.name,
        "random_seed": scenario.planner.random_seed,
        "user_seeds": not args.no_seeds,
        **result.to_json(),
    }
    print(write_json_atomic(args.out / "ocg.json", doc))
    if result:
        print(write_atomic(args.out / "ocg_path.png", ocg_path_png(scenario, result, args.dpi)))
        return 0
    return 1
