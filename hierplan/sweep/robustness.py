"""How robust a plan's execution is (``hierplan robustness SCENARIO -n N``).

The scenario is planned once with its own settings; the plan is then executed ``N`` times, each
in a perturbed world (:func:`hierplan.execution.perturb.perturb`: every friction coefficient
by up to +-30 %, the mass by up to +-20 %, the start pose by up to +-2 mm and +-1 degree;
world ``k`` drawn with seed ``seed + k``) while the controller keeps the nominal model. Each
execution is one point of the sweep machinery (:mod:`hierplan.sweep.engine`): a task of a Dask
cluster, a Parquet row in ``DIR``, done once (a second run with the same ``DIR`` does only the
executions missing).

The report gives the success rate, the final errors, where the failures happen (the step the
controller stopped in, or the first transfer that ended by timeout; the first planned contact
state never observed; the execution's reason with its numbers as ``#``), and the success rate
per quarter of each perturbation factor's range; the figure
(``DIR/robustness.png``) plots every execution's final position and angle error, successes
and failures marked, with the success tolerance.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hierplan.sweep.points import Point
from hierplan.sweep.report import error_table, markdown_table, normalise_reason

if TYPE_CHECKING:
    from hierplan.execution.perturb import PerturbationRanges
    from hierplan.plan_file import Plan
    from hierplan.scenario import Scenario

FIGURE = "robustness.png"


def robustness_points(
    scenario: Scenario,
    text: str,
    plan: Plan,
    n: int,
    seed: int = 0,
    ranges: PerturbationRanges | None = None,
    params: Sequence[tuple[str, Any]] = (),
) -> list[Point]:
    """The ``n`` executions of ``plan`` in the perturbed worlds ``seed .. seed + n - 1``.

    Args:
        scenario: the nominal scenario.
        text: its file's text (shipped to the workers).
        plan: the plan to execute.
        n: how many executions.
        seed: seed of the first perturbed world.
        ranges: the perturbation ranges (default :class:`PerturbationRanges`).
        params: values of simulate parameters of :data:`hierplan.sweep.points.PARAMETERS`.
    """
    from hierplan.execution.perturb import PerturbationRanges

    plan_text = json.dumps(plan.to_dict(), sort_keys=True)
    r = ranges or PerturbationRanges()
    return [
        Point(
            scenario=scenario.name,
            source=scenario.source,
            kind="",
            text=text,
            params=tuple(sorted(params)),
            check=False,
            simulate=True,
            perturbation=seed + k,
            ranges=r,
            plan_text=plan_text,
        )
        for k in range(n)
    ]


def _state_text(plan: Plan, step: int) -> str:
    """The planned contact state a plan step ends in, as ``{(table, e0, e2), ...}``."""
    if not 0 <= step < len(plan.steps):
        return "?"
    state = plan.contact_states[plan.steps[step].contact_state]
    if not state:
        return "free"
    return "{" + ", ".join(f"({c.obstacle}, {c.object}, {c.fixed})" for c in state) + "}"


def where_it_failed(row: dict[str, Any], plan: Plan) -> str:
    """Where an execution went wrong: the step the controller stopped in when it did not
    finish, else the first transfer that ended by timeout (the object did not reach the step's
    pose in time), else that every step ended on time."""
    done, total = row.get("exec_steps_completed"), row.get("exec_num_steps")
    if done is None or total is None:
        return "-"
    if done < total:
        k = done + 1
        kind = plan.steps[k].kind if k < len(plan.steps) else "?"
        return f"stopped in step {k} of {total} ({kind} to {_state_text(plan, k)})"
    first = row.get("exec_first_timeout")
    if first is not None:
        return f"step {first} of {total} (transfer to {_state_text(plan, first)}) timed out first"
    return f"all {total} steps on time"


def _factors(row: dict[str, Any]) -> dict[str, float | None]:
    lowest = (
        min(json.loads(row["friction_scales"]).values()) if row.get("friction_scales") else None
    )
    return {
        "finger friction": row.get("robot_friction_scale"),
        "lowest obstacle friction": lowest,
        "mass": row.get("mass_scale"),
    }


def by_perturbation(rows: list[dict[str, Any]], ranges: PerturbationRanges) -> str:
    """Goal reached per quarter of each perturbation factor's range (lowest quarter first)."""
    table = []
    for name, r in (
        ("finger friction", ranges.friction),
        ("lowest obstacle friction", ranges.friction),
        ("mass", ranges.mass),
    ):
        edges = [1.0 - r + k * r / 2.0 for k in range(5)]
        cells = []
        for k in range(4):
            sel = [
                x
                for x in rows
                if x.get("exec_success") is not None
                and (v := _factors(x)[name]) is not None
                and (edges[k] <= v < edges[k + 1] or (k == 3 and v == edges[4]))
            ]
            ok = sum(bool(x["exec_success"]) for x in sel)
            cells.append("-" if not sel else f"{ok}/{len(sel)}")
        table.append([f"{name} (x{edges[0]:.2f} to x{edges[4]:.2f})", *cells])
    return markdown_table(["factor", "lowest quarter", "second", "third", "highest quarter"], table)


def robustness_report(
    rows: list[dict[str, Any]], plan: Plan, title: str, ranges: PerturbationRanges
) -> str:
    """The Markdown report of the module docstring."""
    ok = [r for r in rows if r.get("exec_success")]
    errors = [r for r in rows if r["status"] == "error"]
    bad = [r for r in rows if not r.get("exec_success") and r["status"] != "error"]
    seeds = sorted(r["perturbation"] for r in rows if r.get("perturbation") is not None)
    head = [
        f"## Robustness: {title}",
        "",
        f"The plan (`plan_sha` {rows[0]['plan_sha'] if rows else '-'}, {len(plan.steps)} steps) "
        f"executed in {len(rows)} perturbed worlds"
        + (f" (seeds {seeds[0]}-{seeds[-1]})" if seeds else "")
        + f": every friction coefficient times U(1 -+ {ranges.friction:g}), the mass times "
        f"U(1 -+ {ranges.mass:g}), the start moved by U(+-{1000 * ranges.position:g} mm) in x "
        f"and y and U(+-{math.degrees(ranges.angle):g} deg), then pushed out of any overlap. "
        "The controller keeps the nominal model.",
        "",
        f"**Goal reached: {len(ok)}/{len(rows)}**"
        + (f" ({100.0 * len(ok) / len(rows):.0f}%)" if rows else "")
        + (f"; {len(errors)} error(s)" if errors else "")
        + ".",
    ]
    parts = ["\n".join(head)]
    executed = [r for r in rows if r.get("exec_success") is not None]
    if executed:
        text = "### Final errors\n\nAll executions:\n\n" + error_table(executed)
        if ok:
            text += "\n\nThose that reached the goal:\n\n" + error_table(ok)
        parts.append(text)
    if bad or errors:
        groups: dict[tuple[str, str, str], int] = {}
        for r in bad:
            key = (
                where_it_failed(r, plan),
                r.get("exec_missing_state") or "-",
                normalise_reason(r.get("exec_reason"), 110),
            )
            groups[key] = groups.get(key, 0) + 1
        for r in errors:
            key = (f"error in {r.get('stage')}", "-", normalise_reason(r.get("error"), 110))
            groups[key] = groups.get(key, 0) + 1
        table = [[*k[:2], n, k[2]] for k, n in sorted(groups.items(), key=lambda kv: -kv[1])]
        timeouts = [r["exec_timeouts"] for r in rows if r.get("exec_timeouts") is not None]
        parts.append(
            "### Where the failures happen\n\n"
            "The step the controller stopped in, or else the first transfer that ended by "
            "timeout (the object was not at the step's pose in time; the controller then goes "
            f"on from where it is: {sum(t > 0 for t in timeouts)} of {len(timeouts)} executions "
            "had such a transfer), the first planned contact state never observed, and the "
            "reason.\n\n"
            + markdown_table(["where", "planned state missed", "executions", "reason"], table)
        )
    if executed:
        parts.append(
            "### Goal reached by perturbation\n\nExecutions that reached the goal of those whose "
            "factor fell in each quarter of its range.\n\n" + by_perturbation(executed, ranges)
        )
    return "\n\n".join(parts) + "\n"


def robustness_figure(rows: list[dict[str, Any]], path: Path, title: str, dpi: int = 120) -> Path:
    """Final position and angle errors of every execution, successes and failures marked,
    with the success tolerance (written atomically to ``path``)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hierplan.execution.simulate import DEFAULT_ANGLE_TOLERANCE, DEFAULT_POSITION_TOLERANCE
    from hierplan.io import write_atomic

    fig, ax = plt.subplots(figsize=(6, 4))
    for success, style, label in ((True, "o", "goal reached"), (False, "x", "failed")):
        sel = [
            r
            for r in rows
            if r.get("exec_success") is not None and bool(r["exec_success"]) == success
        ]
        if sel:
            ax.plot(
                [1000.0 * r["position_error_m"] for r in sel],
                [math.degrees(r["angle_error_rad"]) for r in sel],
                style,
                color="tab:green" if success else "tab:red",
                label=f"{label} ({len(sel)})",
                alpha=0.8,
            )
    ax.axvline(1000.0 * DEFAULT_POSITION_TOLERANCE, color="grey", ls="--", lw=1)
    ax.axhline(math.degrees(DEFAULT_ANGLE_TOLERANCE), color="grey", ls="--", lw=1)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=0.1)
    done = [r for r in rows if r.get("position_error_m") is not None]
    pos = max((1000.0 * r["position_error_m"] for r in done), default=0.0)
    ang = max((math.degrees(r["angle_error_rad"]) for r in done), default=0.0)
    ax.set_xlim(-0.05, max(30.0, 3.0 * pos))
    ax.set_ylim(-0.005, max(15.0, 3.0 * ang))
    ax.set_xlabel("final position error (mm)")
    ax.set_ylabel("final angle error (deg)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return write_atomic(path, buf.getvalue())
