"""The summary of a sweep's rows (``hierplan sweep-report DIR``): tables and figures.

Tables (Markdown, printed and written to ``DIR/report.md``):

- **overview**: points, rows stored, planned, valid (of the checked plans), goal reached (of
  the executed plans), errors, planning time median / 90 % / largest;
- **per swept parameter** (every column that takes more than one value): the same rates and
  times for each value;
- **failures by stage and reason**: rows that failed (no plan, timeout, invalid plan, execution
  that missed the goal, error), grouped by what failed, the stage and the reason with its
  numbers replaced by ``#`` (so "final pose is 12.1 mm ..." and "... 3.4 mm ..." group);
- **final errors** of the executed plans (median, 90 %, largest) when there are any.

Figures (matplotlib, ``DIR/figures/``): ``success_<parameter>.png`` (the success rates against
each swept parameter) and ``times.png`` (the distribution of planning time per value of the
first swept parameter, or per scenario).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hierplan.sweep.points import PARAMETERS, failed
from hierplan.sweep.store import ResultStore

CANDIDATES = ("scenario", "kind", "seed", *PARAMETERS, "perturbation")
"""Columns a sweep may vary, in the order the report shows them."""


def cell(x: Any) -> str:
    """A value as a table cell.

    >>> [cell(v) for v in (None, 0.0042, 0.0123, 2.5, 150.0, 3, "a")]
    ['-', '0.004', '0.01', '2.50', '150', '3', 'a']
    """
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if abs(x) >= 100:
            return f"{x:,.0f}"
        if abs(x) >= 10:
            return f"{x:.1f}"
        return f"{x:.2f}" if abs(x) >= 0.01 or x == 0 else f"{x:.3f}"
    return str(x)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table: the first column and columns of text left-aligned, the others (numbers,
    rates) right-aligned."""

    def text(x: Any) -> bool:
        return isinstance(x, str) and not re.match(r"^(\d+/\d+ \(\d+%\)|-)$", x)

    left = [i == 0 or any(text(r[i]) for r in rows) for i in range(len(header))]
    lines = ["| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join("---" if a else "---:" for a in left) + "|")
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def quantile(values: Sequence[float], q: float) -> float | None:
    """The ``q`` quantile (nearest rank) of the values; ``None`` for none.

    >>> quantile([3.0, 1.0, 2.0, 4.0], 0.5), quantile([], 0.9)
    (2.0, None)
    """
    v = sorted(x for x in values if x is not None and not math.isnan(x))
    if not v:
        return None
    return v[min(len(v) - 1, max(0, math.ceil(q * len(v)) - 1))]


def _rate(k: int, n: int) -> str:
    return "-" if n == 0 else f"{k}/{n} ({100.0 * k / n:.0f}%)"


def normalise_reason(text: str | None, width: int = 100) -> str:
    """A reason with its numbers replaced by ``#``, each of its parts (joined by ``; ``) cut
    to its first sentence, the whole to ``width`` characters.

    >>> normalise_reason("final pose is 12.1 mm and 3.40 deg from the goal")
    'final pose is # mm and # deg from the goal'
    >>> normalise_reason("stopped at t = 4.2 s: no convergence at 4.2. Try a smaller step.")
    'stopped at t = # s: no convergence at #'
    """
    t = re.sub(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", "#", text or "")
    t = "; ".join(part.split(". ")[0] for part in t.split("; "))  # first sentences
    return t if len(t) <= width else t[: width - 3] + "..."


def outcome(row: dict[str, Any]) -> str:
    """What failed in a row: ``error``, the planner's status, ``invalid`` or ``execution``;
    ``ok`` when nothing did."""
    if row["status"] == "error":
        return "error"
    if row["status"] != "success":
        return str(row["status"])
    if row.get("valid") is False:
        return "invalid"
    if row.get("exec_success") is False:
        return "execution"
    return "ok"


def _stats(rows: list[dict[str, Any]]) -> list[Any]:
    planned = [r for r in rows if r["status"] == "success"]
    checked = [r for r in planned if r.get("valid") is not None]
    executed = [r for r in planned if r.get("exec_success") is not None]
    times = [r["plan_time_s"] for r in rows if r.get("plan_time_s") is not None]
    return [
        len(rows),
        _rate(len(planned), len(rows)),
        _rate(sum(bool(r["valid"]) for r in checked), len(checked)),
        _rate(sum(bool(r["exec_success"]) for r in executed), len(executed)),
        sum(r["status"] == "error" for r in rows),
        quantile(times, 0.5),
        quantile(times, 0.9),
        max(times) if times else None,
    ]


STATS_HEADER = [
    "points",
    "planned",
    "valid",
    "goal reached",
    "errors",
    "plan median (s)",
    "plan 90% (s)",
    "plan max (s)",
]


def swept_columns(rows: list[dict[str, Any]], manifest: dict[str, Any] | None) -> list[str]:
    """The columns that vary: the manifest's list when there is one, else those with more
    than one value among the rows."""
    if manifest and manifest.get("swept") is not None:
        return [c for c in manifest["swept"] if c in CANDIDATES]
    return [c for c in CANDIDATES if len({r.get(c) for r in rows}) > 1]


def _sort_key(v: Any) -> tuple:
    return (v is None, isinstance(v, str), v if v is not None else 0)


def build_report(
    rows: list[dict[str, Any]], swept: Sequence[str], title: str, expected: int | None = None
) -> str:
    """The Markdown tables of the module docstring."""
    parts = [f"## Sweep report: {title}"]
    stored = f"{len(rows)} rows" + ("" if expected is None else f" of {expected} points")
    parts.append(f"{stored}; swept: {', '.join(swept) if swept else 'nothing'}.")
    parts.append("### Overview\n\n" + markdown_table(STATS_HEADER, [_stats(rows)]))
    for col in swept:
        values = sorted({r.get(col) for r in rows}, key=_sort_key)
        table = [[v, *_stats([r for r in rows if r.get(col) == v])] for v in values]
        parts.append(f"### By {col}\n\n" + markdown_table([col, *STATS_HEADER], table))
    bad = [r for r in rows if failed(r)]
    if bad:
        groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
        for r in bad:
            what = outcome(r)
            reason = r["exec_reason"] if what == "execution" else r["reason"]
            stage = "execution" if what == "execution" else (r.get("stage") or "-")
            if what == "invalid":
                stage, reason = "check", f"{r.get('violations')} violation(s)"
            groups.setdefault((what, stage, normalise_reason(reason)), []).append(r)
        table = [
            [what, stage, len(g), reason or "-", _label(g[0])]
            for (what, stage, reason), g in sorted(groups.items(), key=lambda kv: -len(kv[1]))
        ]
        parts.append(
            "### Failures by stage and reason\n\n"
            + markdown_table(["failed", "stage", "rows", "reason", "e.g."], table)
        )
    else:
        parts.append("### Failures by stage and reason\n\nNone.")
    executed = [r for r in rows if r.get("exec_success") is not None]
    if executed:
        parts.append("### Final errors of the executions\n\n" + error_table(executed))
    return "\n\n".join(parts) + "\n"


def error_table(rows: list[dict[str, Any]]) -> str:
    """Median, 90 % and largest final position (mm) and angle (deg) errors."""
    pos = [1000.0 * r["position_error_m"] for r in rows if r["position_error_m"] is not None]
    ang = [math.degrees(r["angle_error_rad"]) for r in rows if r["angle_error_rad"] is not None]
    table = [
        [name, len(v), quantile(v, 0.5), quantile(v, 0.9), max(v) if v else None]
        for name, v in (("position (mm)", pos), ("angle (deg)", ang))
    ]
    return markdown_table(["final error", "executions", "median", "90%", "max"], table)


def _label(row: dict[str, Any]) -> str:
    parts = [str(row["scenario"])]
    if row.get("seed") is not None:
        parts.append(f"seed {row['seed']}")
    if row.get("perturbation") is not None:
        parts.append(f"perturbation {row['perturbation']}")
    return ", ".join(parts)


# ------------------------------------------------------------------------------ figures


def write_figures(
    rows: list[dict[str, Any]], swept: Sequence[str], out: Path, dpi: int = 120
) -> list[Path]:
    """``success_<column>.png`` per swept column and ``times.png`` into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hierplan.io import write_atomic

    paths = []

    def save(fig: Any, name: str) -> None:
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        paths.append(write_atomic(out / name, buf.getvalue()))

    for col in swept:
        values = sorted({r.get(col) for r in rows}, key=_sort_key)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        x = values if numeric else list(range(len(values)))
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for name, pick, judge in _RATES:
            ys = []
            for v in values:
                sel = [r for r in rows if r.get(col) == v and pick(r)]
                ys.append(100.0 * sum(judge(r) for r in sel) / len(sel) if sel else math.nan)
            if any(not math.isnan(y) for y in ys):
                ax.plot(x, ys, "o-", label=name)
        if not numeric:
            ax.set_xticks(x, [str(v) for v in values], rotation=30, ha="right")
        elif all(isinstance(v, int) for v in values) and len(values) <= 20:
            ax.set_xticks(values)
        ax.set_xlabel(col)
        ax.set_ylabel("success rate (%)")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
        save(fig, f"success_{col}.png")
    group = swept[0] if swept else "scenario"
    values = sorted({r.get(group) for r in rows}, key=_sort_key)
    data = [
        [r["plan_time_s"] for r in rows if r.get(group) == v and r.get("plan_time_s") is not None]
        for v in values
    ]
    if any(data):
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.boxplot([d or [math.nan] for d in data])
        ax.set_xticks(range(1, len(values) + 1), [str(v) for v in values], rotation=30)
        ax.set_xlabel(group)
        ax.set_ylabel("planning time (s)")
        ax.grid(alpha=0.3)
        save(fig, "times.png")
    return paths


_RATES = (
    ("planned", lambda r: True, lambda r: r["status"] == "success"),
    ("valid", lambda r: r.get("valid") is not None, lambda r: bool(r["valid"])),
    ("goal reached", lambda r: r.get("exec_success") is not None, lambda r: r["exec_success"]),
)


def sweep_report(root: str | Path, figures: bool = True) -> tuple[str, list[Path]]:
    """The report of the sweep directory ``root`` (also written to ``root/report.md``) and the
    figures written.

    Raises:
        FileNotFoundError: when ``root`` holds no sweep.
    """
    from hierplan.io import write_atomic

    store = ResultStore(root)
    manifest = store.manifest()
    if manifest is None and not store.done_ids():
        raise FileNotFoundError(f"{root}: no sweep here (no sweep.json, no rows)")
    ids = manifest.get("points") if manifest else None
    rows = store.rows(ids)
    swept = swept_columns(rows, manifest)
    title = manifest.get("name", Path(root).name) if manifest else Path(root).name
    text = build_report(rows, swept, title, len(ids) if ids is not None else None)
    write_atomic(Path(root) / "report.md", text)
    paths = write_figures(rows, swept, Path(root) / "figures") if figures and rows else []
    return text, paths
