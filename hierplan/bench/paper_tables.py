"""The paper-tables benchmark (Sec. V, Tables Ia, Ib, II, IIIa, IIIb): :func:`run` builds the
whole document.

For each paper scenario the hierarchical planner first plans from scratch with the scenario's
settings; its contact-state path is then held fixed, as in the paper ("Given this OCG path, we
varied ..."), and the tables of :mod:`hierplan.bench.tables` are run on it and printed beside
the paper's numbers (:mod:`hierplan.bench.paper`). The document goes to stdout as it comes and
to ``cfg.out`` with the machine, date and command.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
from collections.abc import Callable, Sequence

from hierplan.bench.calibration import (
    UNIT_HEADER,
    UNITS_NOTE,
    Calibration,
    drift_line,
    measure,
    target_rows,
)
from hierplan.bench.check import validity
from hierplan.bench.config import BenchConfig
from hierplan.bench.machine import machine_description
from hierplan.bench.paper import PAPER_IA, PAPER_IB, PAPER_II, PAPER_IIIA, PAPER_IIIB
from hierplan.bench.report import Report, Steps, kept_sections, replace_tables
from hierplan.bench.tables import (
    fingers_rows,
    process_row,
    speed_targets,
    table_2,
    table_a,
    table_b,
)
from hierplan.sweep.engine import SerialExecutor

EXTRA_SECTIONS = ("family", "clutter")
"""Sections of the file other benchmarks write, kept when the paper's tables are rewritten."""


def header_lines(cfg: BenchConfig, cal: Calibration) -> list[str]:
    """The document's header: machine, date, command, what ran the cells, the calibration."""
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return [
        "# Benchmarks: the paper's Tables I-III",
        "",
        f"- Machine: {machine_description()}",
        f"- Date: {now}",
        f"- Command: `{cfg.command}`",
        f"- Cells run: {(cfg.executor or SerialExecutor()).describe()} (the sweep machinery, "
        "`hierplan/sweep/`)",
        f"- Seed {cfg.seed}; Table Ia averaged over {cfg.trials_ia} seeds, the others over "
        f"{cfg.trials}; combined planner capped at {cfg.combined_cap_s:g} s per Table II cell.",
        "- Times are wall-clock seconds on this machine, beside the paper's (Python + Box2D + "
        "MATLAB, 2015). Every plan made here was re-checked step by step by the independent "
        "validator (`hierplan check`); the *check* columns give its verdict.",
        cal.header_line(),
    ]


def speed_target_table(
    rep: Report, rows: list[list], cal: Calibration | None, missing: Sequence[str] = ()
) -> None:
    """The speed targets (rows ``[measure, target s, measured s, paper]``) with the measured
    figures also in the calibration's units; ``missing`` names the tables whose rows are left
    out (not run)."""
    note = UNITS_NOTE
    if missing:
        note += (
            f" Rows from Table{'s' if len(missing) > 1 else ''} {', '.join(missing)} are left "
            "out: not run by this command."
        )
    rep.table(
        "Speed targets",
        note,
        ["measure", "target", "measured", *UNIT_HEADER, "paper (s)"],
        target_rows(rows, cal),
    )


def run(
    cfg: BenchConfig, log: Callable[[str], None] = print, calibration: Calibration | None = None
) -> str:
    """Runs the benchmark and returns the Markdown document (also written to ``cfg.out``).

    The calibration (:func:`~hierplan.bench.calibration.measure`) is measured first, unless
    given, and reused by every table."""
    from hierplan.planners import plan
    from hierplan.problem import load_scenario

    t_start = time.perf_counter()
    cal = calibration if calibration is not None else measure()
    rep = Report(log=log)
    header = header_lines(cfg, cal)
    rep.header("\n".join(header))
    log("\n".join(header))
    grids = {
        "tumble": (cfg.tumble_poses[:1] if cfg.quick else cfg.tumble_poses, 15),
        "shelf": (cfg.shelf_poses[:1] if cfg.quick else cfg.shelf_poses, 5),
    }
    discs = cfg.discretizations[:1] if cfg.quick else cfg.discretizations
    step = Steps(log)
    contact_paths: dict[str, list] = {}
    e2e_rows = []
    for name in ("tumble", "shelf"):
        scenario = load_scenario(cfg.models / f"{name}.yaml")
        step(f"{name}: end-to-end hierarchical plan (scenario settings)")
        res = plan(scenario, seed=cfg.seed)
        contact_paths[name] = res.contact_path
        s = res.stats
        e2e_rows.append(
            [
                name,
                res.status.value,
                len(res.contact_path),
                s.object_contact.time_s,
                s.object_pose.extra.get("attempts", 0),
                s.robot_contact.extra.get("attempts", 0),
                s.backtracks,
                s.object_pose.time_s + s.robot_contact.time_s,
                s.total_time_s,
                len(res.robot_contact.steps) if res else 0,
                validity(scenario, res),
            ]
        )
        if not res:
            log(f"{name}: no plan ({res.stage}: {res.reason}); the tables need one")
    rep.owner = "e2e"
    shown = rep if cfg.runs("e2e") else Report(log=lambda _: None)  # always run, shown if asked
    shown.table(
        "End to end (object contacts to robot contacts, with backtracking)",
        "The scenario's own settings (5 poses per state, discretization 12). The contact path "
        "found here is held fixed in the tables below.",
        [
            "scenario",
            "status",
            "OCS in path",
            "OCG (s)",
            "OPG runs",
            "RCG runs",
            "backtracks",
            "OPG+RCG (s)",
            "total (s)",
            "steps",
            "check",
        ],
        e2e_rows,
    )
    from hierplan.contacts import state_to_str

    notes = [
        "Contact-state paths held fixed below (found by the end-to-end runs):",
        "",
    ]
    for name, cpath in contact_paths.items():
        notes.append(f"- {name} ({len(cpath)} states): " + " -> ".join(map(state_to_str, cpath)))
    notes += [
        "",
        "Counts as defined here: OPG nodes are every pose node built (samples, transition nodes "
        "of Fig. 8, start and goal); *nodes in path* are the OPG nodes on the pose path (the "
        "motions between them may add waypoints, which the RCG then covers). RCG nodes are the "
        "accessible, stabilisable robot contact states `(pose, (c1, c2))` with ordered finger "
        "assignments; *nodes in path* is the number of plan steps. The combined graph has a node "
        "per pose of the OPG (waypoints included) and per assignment.",
    ]
    shown.text("\n".join(notes))
    if not all(contact_paths.values()):
        return _finish(cfg, rep, t_start, cal)

    tumble = load_scenario(cfg.models / "tumble.yaml")
    shelf = load_scenario(cfg.models / "shelf.yaml")
    measured: dict[str, dict] = {}
    for scenario, poses_grid, paper, title, table in (
        (tumble, grids["tumble"][0], PAPER_IA, "Table Ia: tumble, object-pose graph", "Ia"),
        (shelf, grids["shelf"][0], PAPER_IIIA, "Table IIIa: shelf, object-pose graph", "IIIa"),
    ):
        if not cfg.runs(table):
            continue
        rep.owner = table
        trials = cfg.trials_ia if scenario is tumble else cfg.trials
        rows = table_a(scenario, contact_paths[scenario.name], poses_grid, trials, cfg, step)
        measured[f"{scenario.name}_a"] = dict(rows)
        rep.table(
            title,
            f"OPG construction and search on the fixed {len(contact_paths[scenario.name])}-state "
            f"contact path, averaged over {trials} seed(s); *check* is a whole plan at that "
            "setting (discretization 12).",
            [
                "poses/OCS",
                "nodes",
                "paper",
                "nodes in path",
                "paper",
                "time (s)",
                "paper (s)",
                "found",
                "check",
            ],
            [
                [k, r["nodes"], paper[k][0], r["path"], paper[k][1], r["time"], paper[k][2]]
                + [r["found"], r["check"]]
                for k, r in rows
            ],
        )
    for scenario, ib_poses, paper, title, table in (
        (tumble, grids["tumble"][1], PAPER_IB, "Table Ib: tumble, robot-contact graph", "Ib"),
        (shelf, grids["shelf"][1], PAPER_IIIB, "Table IIIb: shelf, robot-contact graph", "IIIb"),
    ):
        if not cfg.runs(table):
            continue
        rep.owner = table
        n_ops, rows = table_b(scenario, contact_paths[scenario.name], ib_poses, discs, cfg, step)
        measured[f"{scenario.name}_b"] = dict(rows)
        rep.table(
            title,
            f"RCG construction and search over the {n_ops}-pose path of the hierarchical plan "
            f"made with {ib_poses} poses per state; *check* is a whole plan at that setting.",
            [
                "discretization",
                "nodes",
                "paper",
                "nodes in path",
                "paper",
                "time (s)",
                "paper (s)",
                "programs",
                "RCG µs/program",
                "Clarabel µs/program",
                "check",
            ],
            [
                [d, r["nodes"], paper[d][0], r["path"], paper[d][1], r["time"], paper[d][2]]
                + [r["programs"], r["per_program"], r["clarabel_per_program"], r["check"]]
                for d, r in rows
            ],
        )
    cells = {}
    if cfg.runs("II"):
        rep.owner = "II"
        cells = table_2(
            tumble,
            contact_paths["tumble"],
            cfg.table2_poses[:1] if cfg.quick else cfg.table2_poses,
            discs,
            cfg,
            step,
        )
        table_2_report(rep, cells, cfg)
    if cfg.runs("targets"):
        rep.owner = "targets"
        rows = speed_targets(cells, measured, shelf, contact_paths["shelf"], step)
        if cfg.quick:  # a smoke run: three fingers at 12, four within a short cap
            d3, d4, caps = 12, 12, (60.0, 10.0)
        else:
            d3, d4 = cfg.fingers_discretization, cfg.four_fingers_discretization
            caps = cfg.fingers_caps_s
        rows += fingers_rows(tumble, d3, d4, caps, step)
        rows.append(process_row(cfg.models / "tumble.yaml", cfg.process_runs, step))
        speed_target_table(rep, rows, cal, missing_tables(cfg))
    return _finish(cfg, rep, t_start, cal)


def missing_tables(cfg: BenchConfig) -> list[str]:
    """The tables the speed targets take rows from that the run does not make."""
    return [t for t in ("Ib", "IIIa", "IIIb", "II") if not cfg.runs(t)]


def table_2_report(rep: Report, cells: dict, cfg: BenchConfig) -> None:
    """Table II beside the paper's numbers."""
    rows = []
    for (k, d), c in cells.items():
        pc = PAPER_II[(k, d)]
        ratio = (
            c["comb_time"] / c["hier_time"]
            if c["comb_time"] is not None and c["hier_time"]
            else None
        )
        rows.append(
            [
                k,
                d,
                c["comb_nodes"],
                pc[0],
                c["comb_time"],
                pc[1],
                c["hier_nodes"],
                pc[2],
                c["hier_time"],
                pc[3],
                ratio,
                c["check"],
            ]
        )
    unfinished = [f"{k}/{d}" for (k, d), c in cells.items() if c["comb_time"] is None]
    rep.table(
        "Table II: tumble, combined vs hierarchical",
        "Both planners on the same contact path in the same run. Hierarchical: OPG + RCG nodes "
        "and time. Combined: nodes of its one graph, time including pose sampling. `*` = not "
        f"finished within the cap of {cfg.combined_cap_s:g} s (paper: 3 hours). "
        + (
            f"Unfinished cells (poses/discretization): {', '.join(unfinished)}."
            if unfinished
            else "Every cell finished."
        ),
        [
            "poses/OCS",
            "discretization",
            "combined nodes",
            "paper",
            "combined (s)",
            "paper (s)",
            "hier. nodes",
            "paper",
            "hier. (s)",
            "paper (s)",
            "combined/hier. time",
            "check (hier., comb.)",
        ],
        rows,
    )


def _finish(cfg: BenchConfig, rep: Report, t_start: float, cal: Calibration) -> str:
    whole = time.perf_counter() - t_start
    drift = drift_line(cal, measure())
    if cfg.tables is not None:
        rep.log(drift)  # the full run's goes through rep.text below
        return _finish_alone(cfg, rep, whole, cal, drift)
    rep.owner = None
    rep.text(f"Whole benchmark: {whole:.0f} s. {drift}")
    doc = "\n\n".join(rep.sections) + "\n"
    kept = kept_sections(cfg.out, EXTRA_SECTIONS)  # e.g. the family benchmark's
    if kept:
        doc += "\n" + kept
    if cfg.out is not None:
        from hierplan.io import write_atomic

        write_atomic(cfg.out, doc)
        print(f"wrote {cfg.out}", file=sys.stderr)
    return doc


def alone_line(cfg: BenchConfig, cal: Calibration, whole_s: float) -> str:
    """The line a table made alone carries under its title: its command, date and
    calibration (the file's header describes the run that made the other tables)."""
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return (
        f"*Made alone: `{cfg.command}`, {now}, {whole_s:.0f} s; calibration: Clarabel "
        f"reference solve {cal.clarabel.describe()}, pymunk reference query "
        f"{cal.pymunk.describe()} (the header's run made the other tables).*"
    )


def _finish_alone(
    cfg: BenchConfig, rep: Report, whole_s: float, cal: Calibration, drift: str
) -> str:
    """The tables asked for (header first), written into ``cfg.out`` in place of the same
    tables there (appended where the file has none), the rest of the file kept."""
    line = f"{alone_line(cfg, cal, whole_s)}\n\n{drift}"
    texts: dict[str, str] = {}
    for owner, text in zip(rep.owners, rep.sections, strict=True):
        if owner is not None:
            texts[owner] = texts[owner] + "\n\n" + text if owner in texts else text
    for owner, text in texts.items():
        title, _, rest = text.partition("\n")
        texts[owner] = f"{title}\n\n{line}\n{rest}"
    doc = "\n\n".join([rep.sections[0], *texts.values()]) + "\n"
    if cfg.out is not None:
        replace_tables(cfg.out, list(texts.values()), "\n\n".join(rep.sections[:1]))
        print(f"wrote {', '.join(texts)} into {cfg.out}", file=sys.stderr)
    return doc
