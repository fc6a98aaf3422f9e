"""The family benchmark (``hierplan bench --family``): every task of a seeded family of everyday
tasks (:mod:`hierplan.family`) planned at the scenario defaults, one after another on this
machine, each plan re-checked by the independent validator.

It reports, per kind and over the family: the success rate, the planning time quantiles
(median, 90 %, largest; the wall time of :func:`hierplan.plan`, loading excluded), the
backtracks, and the plans' quality (:mod:`hierplan.quality`: the detour ratio ``L_O / L_*``, the
steps). Targets: every task planned within :data:`TIME_TARGET_S` at the defaults, every plan
valid, the median detour ratio at most :data:`MEDIAN_DETOUR_TARGET` and none above
:data:`MAX_DETOUR_TARGET`.

The section is written into ``docs/benchmarks.md`` between markers, beside the paper's tables
(:func:`~hierplan.bench.report.replace_section`).
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from hierplan.bench.machine import machine_description
from hierplan.bench.report import Report, replace_section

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


def run_task(name: str, kind: str, text: str, time_limit_s: float | None = None) -> FamilyRow:
    """Plans one task at its defaults and checks the plan."""
    import hierplan
    from hierplan.quality import plan_quality

    scenario = hierplan.loads_scenario(text, f"{name}.yaml")
    t0 = time.perf_counter()
    result = hierplan.plan(scenario, time_limit_s=time_limit_s)
    elapsed = time.perf_counter() - t0
    valid, detour, steps = False, None, None
    if result:
        plan = result.to_plan_file()
        valid = bool(hierplan.check(scenario, plan))
        q = plan_quality(scenario, plan)
        detour, steps = (None, None) if q is None else (q.detour_ratio, q.steps)
    return FamilyRow(
        name,
        kind,
        result.status.value,
        result.stage,
        result.reason,
        elapsed,
        result.backtracks,
        valid,
        detour,
        steps,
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
) -> tuple[list[FamilyRow], str]:
    """Runs the family benchmark; writes its section into ``out`` when given.

    Returns the rows and the Markdown section.
    """
    from hierplan.family import KINDS, generate_family

    tasks = generate_family(count, seed)
    rows: list[FamilyRow] = []
    t_start = time.perf_counter()
    for k, task in enumerate(tasks):
        row = run_task(task.name, task.kind, task.text, time_limit_s)
        rows.append(row)
        mark = "ok  " if row.status == "success" and row.valid else "FAIL"
        detour = "" if row.detour is None else f" detour {row.detour:.2f}"
        print(
            f"[{k + 1:3d}/{len(tasks)}] {mark} {task.name:<14} {row.time_s:6.2f} s "
            f"backtracks {row.backtracks}{detour} {row.reason[:90]}",
            file=sys.stderr,
            flush=True,
        )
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
        f"- {len(tasks)} tasks of `hierplan family --count {count} --seed {seed}` "
        "(`docs/family.md`), each planned at the scenario defaults one after another "
        "(planning time: `hierplan.plan` alone), every plan re-checked by the validator. "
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
