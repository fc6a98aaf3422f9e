"""The family benchmark (``hierplan bench --family``): every task of a seeded family of everyday
tasks (:mod:`hierplan.family`) planned at the scenario defaults, one after another on this
machine, each plan re-checked by the independent validator.

It reports, per kind and over the family: the success rate, the planning time quantiles
(median, 90 %, largest; the wall time of :func:`hierplan.plan`, loading excluded), the
backtracks, and the plans' quality (:mod:`hierplan.quality`: the detour ratio ``L_O / L_*``, the
steps). Targets: every task planned within :data:`TIME_TARGET_S` at the defaults, every plan
valid, the median detour ratio at most :data:`MEDIAN_DETOUR_TARGET` and none above
:data:`MAX_DETOUR_TARGET`.

The tasks run as points of the sweep machinery (:mod:`hierplan.sweep`), serially in this
process unless another executor is given. The section is written into ``docs/benchmarks.md``
between markers, beside the paper's tables (:func:`~hierplan.bench.report.replace_section`).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hierplan.bench.calibration import Calibration, measure
from hierplan.bench.machine import machine_description
from hierplan.bench.report import Report, replace_section
from hierplan.sweep.engine import Executor, SerialExecutor
from hierplan.sweep.points import Point, run_point

if TYPE_CHECKING:
    from hierplan.family import Task

TIME_TARGET_S = 10.0
MEDIAN_DETOUR_TARGET = 1.5
MAX_DETOUR_TARGET = 3.0
SECTION = "family"


@dataclass(frozen=True)
class FamilyRow:
    """One task's outcome."""

    name: str
    kind: str
    status: str
    stage: str | None
    reason: str
    time_s: float
    backtracks: int
    valid: bool
    detour: float | None
    steps: int | None


def family_points(tasks: Sequence[Task], time_limit_s: float | None = None) -> list[Point]:
    """One sweep point per task: planned at its defaults (seed included), the plan checked."""
    params = () if time_limit_s is None else (("time_limit_s", float(time_limit_s)),)
    return [
        Point(
            scenario=t.name,
            source=t.filename,
            kind=t.kind,
            text=t.text,
            params=params,
            check=True,
        )
        for t in tasks
    ]


def family_row(row: dict[str, Any]) -> FamilyRow:
    """The benchmark's row of a sweep row (the planning time is :func:`hierplan.plan`'s wall
    time alone, loading and checking excluded)."""
    ok = row["status"] == "success"
    return FamilyRow(
        row["scenario"],
        row["kind"],
        row["status"],
        row["stage"],
        row["reason"] or "",
        row["plan_time_s"] if row["plan_time_s"] is not None else math.nan,
        row["backtracks"] or 0,
        bool(row["valid"]) if ok else False,
        row["detour_ratio"] if ok else None,
        row["steps"] if ok else None,
    )


def _quantile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, max(0, round(q * (len(v) - 1))))]


def summarise(rows: list[FamilyRow], kinds: list[str]) -> list[list]:
    """One row per kind and one for the family: tasks, planned, valid, time median / 90 % /
    largest, within the target, backtracks (median, largest), detour median / largest, steps."""
    out = []
    for kind in [*kinds, "all"]:
        sel = [r for r in rows if kind in ("all", r.kind)]
        if not sel:
            continue
        times = [r.time_s for r in sel]
        detours = [r.detour for r in sel if r.detour is not None]
        out.append(
            [
                kind,
                len(sel),
                sum(r.status == "success" for r in sel),
                sum(r.valid for r in sel),
                statistics.median(times),
                _quantile(times, 0.9),
                max(times),
                sum(r.status == "success" and r.time_s <= TIME_TARGET_S for r in sel),
                int(statistics.median([r.backtracks for r in sel])),
                max(r.backtracks for r in sel),
                statistics.median(detours) if detours else None,
                max(detours) if detours else None,
                int(statistics.median([r.steps for r in sel if r.steps])) if detours else None,
            ]
        )
    return out


def run_family(
    count: int = 40,
    seed: int = 0,
    out: Path | None = None,
    command: str = "hierplan bench --family",
    time_limit_s: float | None = None,
    executor: Executor | None = None,
    calibration: Calibration | None = None,
) -> tuple[list[FamilyRow], str]:
    """Runs the family benchmark; writes its section into ``out`` when given.

    The tasks are points of the sweep machinery (:func:`family_points`), run by ``executor``
    (default: :class:`~hierplan.sweep.engine.SerialExecutor`, one after another in this
    process, as the timings need). The section's header records the machine's calibration
    (:func:`~hierplan.bench.calibration.measure`, first, unless given).

    Returns the rows (in task order) and the Markdown section.
    """
    from hierplan.family import KINDS, generate_family
    from hierplan.sweep.points import error_row

    executor = executor or SerialExecutor()
    cal = calibration if calibration is not None else measure()
    tasks = generate_family(count, seed)
    points = family_points(tasks, time_limit_s)
    by_index: dict[int, FamilyRow] = {}
    t_start = time.perf_counter()
    for k, out_k in executor.map_unordered(run_point, points, [p.id for p in points]):
        sweep_row = (
            out_k if isinstance(out_k, dict) else error_row(points[k], "worker", out_k.message)
        )
        row = by_index[k] = family_row(sweep_row)
        mark = "ok  " if row.status == "success" and row.valid else "FAIL"
        detour = "" if row.detour is None else f" detour {row.detour:.2f}"
        print(
            f"[{len(by_index):3d}/{len(tasks)}] {mark} {row.name:<14} {row.time_s:6.2f} s "
            f"backtracks {row.backtracks}{detour} {row.reason[:90]}",
            file=sys.stderr,
            flush=True,
        )
    rows = [by_index[k] for k in range(len(tasks))]
    kinds = [k for k in KINDS if any(r.kind == k for r in rows)]
    summary = summarise(rows, kinds)
    total = summary[-1]
    detours = [r.detour for r in rows if r.detour is not None]
    met = (
        total[2] == total[1] == total[3] == total[7]
        and bool(detours)
        and statistics.median(detours) <= MEDIAN_DETOUR_TARGET
        and max(detours) <= MAX_DETOUR_TARGET
    )
    rep = Report(log=lambda _: None)
    rep.text(
        "## The family of everyday tasks\n\n"
        f"- Machine: {machine_description()}\n"
        f"- Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n"
        f"- Command: `{command}`\n"
        f"- Points run: {executor.describe()} (the sweep machinery, `hierplan/sweep/`)\n"
        f"{cal.header_line()}\n"
        f"- {len(tasks)} tasks of `hierplan family --count {count} --seed {seed}` "
        "(`docs/family.md`), each planned at the scenario defaults"
        + (" one after another " if isinstance(executor, SerialExecutor) else " ")
        + "(planning time: `hierplan.plan` alone), every plan re-checked by the validator. "
        f"Targets: all planned within {TIME_TARGET_S:g} s, all valid, median detour ratio "
        f"<= {MEDIAN_DETOUR_TARGET:g}, none above {MAX_DETOUR_TARGET:g} "
        f"(`hierplan/quality.py`): **{'met' if met else 'not met'}**. "
        f"Whole run {time.perf_counter() - t_start:.0f} s."
    )
    rep.table(
        "Per kind",
        "Detour ratio: object travel (translation plus rotation arc at the circumradius) over "
        "the same measure of the straight start-goal motion.",
        [
            "kind",
            "tasks",
            "planned",
            "valid",
            "median (s)",
            "90% (s)",
            "max (s)",
            f"<= {TIME_TARGET_S:g} s",
            "backtracks (median)",
            "backtracks (max)",
            "detour (median)",
            "detour (max)",
            "steps (median)",
        ],
        summary,
    )
    rep.table(
        "Every task",
        "",
        ["task", "status", "time (s)", "backtracks", "valid", "detour", "steps", "reason"],
        [
            [
                r.name,
                r.status,
                r.time_s,
                r.backtracks,
                "valid" if r.valid else ("-" if r.status != "success" else "INVALID"),
                r.detour,
                r.steps,
                "" if r.status == "success" else f"{r.stage}: {r.reason[:100]}",
            ]
            for r in rows
        ],
    )
    section = "\n\n".join(rep.sections)
    print(section)
    if out is not None:
        replace_section(out, SECTION, section)
        print(f"wrote {out}", file=sys.stderr)
    return rows, section
