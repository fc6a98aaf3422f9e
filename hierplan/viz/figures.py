"""Matplotlib drawings of scenarios: obstacles, the object at its start and goal, feature labels.

Figures are built with the object-oriented API (``matplotlib.figure.Figure``) and rendered to
PNG bytes, so nothing here touches ``pyplot``, a display or global state. Callers write the bytes
with :func:`hierplan.io.write_atomic`.

Feature labels (``v0..``, ``e0..``) are placed greedily: each label takes the first of a few
candidate spots near its feature (outside the object, inside an obstacle when it fits) that does
not overlap a label already placed.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from hierplan.geometry import ConvexPolygon, Pose

if TYPE_CHECKING:
    from hierplan.scenario import Scenario

OBSTACLE_STYLE = {"facecolor": "#c4c4c4", "edgecolor": "#404040", "linewidth": 1.0}
START_STYLE = {"facecolor": "#4c8cd9", "edgecolor": "#1b4f8f", "linewidth": 1.2, "alpha": 0.5}
GOAL_STYLE = {
    "facecolor": "#5cc46a",
    "edgecolor": "#1f7a2c",
    "linewidth": 1.2,
    "alpha": 0.3,
    "linestyle": "--",
}
LABEL_FONTSIZE = 6.0


def edge_normals(vertices_W: np.ndarray) -> np.ndarray:
    """``(n, 2)`` unit outward normals of the edges of a counter-clockwise polygon.

    >>> edge_normals(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))[0].tolist()
    [0.0, -1.0]
    """
    v = np.asarray(vertices_W, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    return np.stack([e[:, 1], -e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]


def min_width(vertices_W: np.ndarray) -> float:
    """The smallest width of a convex polygon (over its edge normals).

    >>> min_width(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.5], [0.0, 0.5]]))
    0.5
    """
    v = np.asarray(vertices_W, dtype=float)
    proj = v @ edge_normals(v).T  # (vertex, edge)
    return float(np.min(proj.max(axis=0) - proj.min(axis=0)))


@dataclass
class _Label:
    text: str
    candidates: np.ndarray  # (k, 2), in order of preference
    color: str
    italic: bool


def feature_label_candidates(
    vertices_W: np.ndarray, offset: float, inside: bool, fits_inside: bool
) -> list[tuple[str, np.ndarray]]:
    """Candidate spots for the labels ``v{i}`` and ``e{i}`` of a convex ccw polygon.

    Vertex labels: along the bisector of the two edge normals, then beside each of the two
    edges. Edge labels: at several points along the edge, off it along its normal. The preferred
    side (``inside`` or not) comes first; the other side follows, the inside only when the
    polygon is wide enough (``fits_inside``).

    Args:
        vertices_W: ``(n, 2)`` counter-clockwise vertices.
        offset: distance of a label from its feature.
        inside: whether inside the polygon is the preferred side.
        fits_inside: whether labels fit inside at all.

    Returns:
        ``(text, (k, 2) candidates)`` for ``v0..v{n-1}`` then ``e0..e{n-1}``.

    >>> sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> c = dict(feature_label_candidates(sq, 0.1, inside=False, fits_inside=False))
    >>> c["e0"][0].tolist(), c["v0"][0].round(6).tolist()
    ([0.5, -0.1], [-0.070711, -0.070711])
    """
    v = np.asarray(vertices_W, dtype=float)
    n = len(v)
    n_e = edge_normals(v)
    bis = n_e + np.roll(n_e, 1, axis=0)  # normals of the two edges meeting at vertex i
    bis /= np.hypot(bis[:, 0], bis[:, 1])[:, None]
    e = np.roll(v, -1, axis=0) - v
    sides = [-1.0, 1.0] if inside else [1.0, -1.0]
    if not fits_inside:
        sides = [1.0]
    out: list[tuple[str, np.ndarray]] = []
    for i in range(n):
        u_prev = e[i - 1] / np.hypot(*e[i - 1])
        u_next = e[i] / np.hypot(*e[i])
        cands = []
        for s in sides:
            cands.append(v[i] + s * offset * bis[i])
            cands.append(v[i] + s * offset * n_e[i] + 1.5 * offset * u_next)
            cands.append(v[i] + s * offset * n_e[i - 1] - 1.5 * offset * u_prev)
        out.append((f"v{i}", np.array(cands)))
    for i in range(n):
        cands = [
            v[i] + t * e[i] + s * offset * n_e[i]
            for s in sides
            for t in (0.5, 0.35, 0.65, 0.2, 0.8)
        ]
        out.append((f"e{i}", np.array(cands)))
    return out


def _place(
    labels: Sequence[_Label], box: np.ndarray, occupied: Sequence[np.ndarray] = ()
) -> list[np.ndarray]:
    """Greedy placement: the first candidate that overlaps no placed label, else the freest.

    ``occupied`` are centres of label-sized boxes already taken (e.g. by obstacle names).
    """
    placed: list[np.ndarray] = []
    for lab in labels:
        taken = [*occupied, *placed]
        if not taken:
            placed.append(lab.candidates[0])
            continue
        P = np.array(taken)
        # Separation in units of the label box: >= 1 along x or y means no overlap.
        sep = np.max(np.abs(lab.candidates[:, None, :] - P[None, :, :]) / box, axis=2).min(axis=1)
        free = np.nonzero(sep >= 1.0)[0]
        placed.append(lab.candidates[free[0] if len(free) else int(np.argmax(sep))])
    return placed


def _draw_frame(ax: Axes, polygon: ConvexPolygon, X_WO: Pose, style: dict, name: str) -> None:
    """The body frame: its origin (centre of mass), its x axis, and the pose's name."""
    L = 0.5 * float(np.min(polygon.edge_lengths))
    c, s = np.cos(X_WO[2]), np.sin(X_WO[2])
    color = style["edgecolor"]
    ax.plot([X_WO[0]], [X_WO[1]], marker="+", color=color, zorder=4)
    ax.annotate(
        "",
        xy=(X_WO[0] + L * c, X_WO[1] + L * s),
        xytext=(X_WO[0], X_WO[1]),
        arrowprops={"arrowstyle": "->", "color": color, "lw": 1.0},
        zorder=4,
    )
    ax.text(
        X_WO[0] - 0.35 * L * s,
        X_WO[1] + 0.35 * L * c,
        name,
        ha="center",
        va="center",
        fontsize=LABEL_FONTSIZE + 1,
        color=color,
        weight="bold",
        zorder=4,
    )


def _extent(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    pts = [o.polygon.vertices for o in scenario.obstacles]
    pts += [scenario.object.polygon.at(scenario.X_WO_start)]
    pts += [scenario.object.polygon.at(scenario.X_WO_goal)]
    P = np.vstack(pts)
    return P.min(axis=0), P.max(axis=0)


def _text_height(ax: Axes, lo: np.ndarray, hi: np.ndarray, fontsize: float) -> float:
    """Approximate height in metres of a line of text of ``fontsize`` points in ``ax``."""
    w_in, h_in = ax.figure.get_size_inches()
    pos = ax.get_position()
    span = np.maximum(hi - lo, 1e-9)
    metres_per_inch = max(span[0] / (pos.width * w_in), span[1] / (pos.height * h_in))
    return fontsize / 72.0 * metres_per_inch


def draw_scenario(ax: Axes, scenario: Scenario, *, labels: bool = True) -> None:
    """Draws a scenario into ``ax``.

    Obstacles are grey with their names; the object is blue at the start and green (dashed) at
    the goal, each with its centre of mass and x axis. With ``labels`` every vertex and edge of
    the object (at both poses) and of the obstacles carries its feature name (``v0``, ``e0``,
    ...), as used in contact states and seeds.

    Args:
        ax: the axes to draw into; its aspect is set equal and its limits fit the scene.
        scenario: the scenario.
        labels: whether to write feature names.
    """
    lo, hi = _extent(scenario)
    margin = 0.08 * float(np.max(hi - lo))
    lo, hi = lo - margin, hi + margin
    # Widen the shorter span so that equal scales fill the axes box.
    w_in, h_in = ax.figure.get_size_inches()
    pos = ax.get_position()
    box_w, box_h = pos.width * w_in, pos.height * h_in
    scale = max((hi[0] - lo[0]) / box_w, (hi[1] - lo[1]) / box_h)
    mid = 0.5 * (lo + hi)
    lo, hi = (
        mid - 0.5 * scale * np.array([box_w, box_h]),
        mid + 0.5 * scale * np.array([box_w, box_h]),
    )
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    text_h = _text_height(ax, lo, hi, LABEL_FONTSIZE)
    offset = 1.1 * text_h
    pending: list[_Label] = []
    occupied: list[np.ndarray] = []  # spots covered by obstacle names

    poly = scenario.object.polygon
    for X, style, name in (
        (scenario.X_WO_start, START_STYLE, "start"),
        (scenario.X_WO_goal, GOAL_STYLE, "goal"),
    ):
        V = poly.at(X)
        ax.add_patch(PolygonPatch(V, closed=True, zorder=3, **style))
        _draw_frame(ax, poly, X, style, name)
        for text, cands in feature_label_candidates(V, offset, inside=False, fits_inside=False):
            pending.append(_Label(text, cands, style["edgecolor"], text.startswith("e")))

    for o in scenario.obstacles:
        V = o.polygon.vertices
        ax.add_patch(PolygonPatch(V, closed=True, zorder=1, **OBSTACLE_STYLE))
        fits = min_width(V) >= 3.5 * text_h
        c = o.polygon.centroid
        half = 0.3 * len(o.name) * text_h
        occupied += [c + [dx, 0.0] for dx in np.linspace(-half, half, max(2, len(o.name) // 2))]
        ax.text(
            c[0],
            c[1],
            o.name,
            ha="center",
            va="center",
            fontsize=LABEL_FONTSIZE + 1,
            weight="bold",
            color="#505050",
            zorder=2,
        )
        for text, cands in feature_label_candidates(V, offset, inside=True, fits_inside=fits):
            pending.append(_Label(text, cands, "#202020", text.startswith("e")))

    if labels:
        # Vertex labels first (fewest good spots), then edges.
        pending.sort(key=lambda lab: lab.text[0] != "v")
        box = np.array([2.0 * text_h, 1.15 * text_h])
        for lab, p in zip(pending, _place(pending, box, occupied), strict=True):
            ax.text(
                p[0],
                p[1],
                lab.text,
                ha="center",
                va="center",
                fontsize=LABEL_FONTSIZE,
                color=lab.color,
                style="italic" if lab.italic else "normal",
                zorder=5,
            )

    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    title = scenario.name
    if scenario.description:
        first = scenario.description.strip().split(". ")[0]
        title += f": {first if len(first) <= 100 else first[:97] + '...'}"
    ax.set_title(title, fontsize=8)


def scenario_figure(scenario: Scenario, *, labels: bool = True, width_in: float = 9.0) -> Figure:
    """A new figure holding :func:`draw_scenario` of ``scenario``, sized to the scene."""
    lo, hi = _extent(scenario)
    w, h = np.maximum(hi - lo, 1e-9) + 0.16 * float(np.max(hi - lo))  # with draw_scenario's margins
    left, right, bottom, top = 0.75, 0.2, 0.55, 0.35  # margins, inches
    plot_w = width_in - left - right
    plot_h = float(np.clip(plot_w * h / w, 1.5, 1.2 * width_in))
    height_in = plot_h + bottom + top
    fig = Figure(figsize=(width_in, height_in))
    ax = fig.add_axes((left / width_in, bottom / height_in, plot_w / width_in, plot_h / height_in))
    draw_scenario(ax, scenario, labels=labels)
    return fig


def figure_png(fig: Figure, dpi: int = 150) -> bytes:
    """The figure rendered as PNG bytes (off-screen, Agg)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def scenario_png(scenario: Scenario, *, labels: bool = True, dpi: int = 150) -> bytes:
    """PNG bytes of the drawing of ``scenario`` (see :func:`draw_scenario`)."""
    return figure_png(scenario_figure(scenario, labels=labels), dpi=dpi)
