"""Reproduction of the paper's Tables Ia, Ib, II, IIIa and IIIb (``hierplan bench``).

For each paper scenario the hierarchical planner first plans from scratch with the scenario's
settings; its contact-state path is then held fixed, as in the paper ("Given this OCG path, we
varied ..."):

* **Ia / IIIa**: the object-pose stage alone on that path for each number of poses per state,
  averaged over ``trials`` seeds (3 for Table Ia, as the paper; 1 elsewhere by default).
* **Ib / IIIb**: the robot-contact stage alone, for each surface discretisation, on the pose
  path of the hierarchical plan made with ``ib_poses`` poses per state (15 for tumble, the
  paper's "used 15 OPS"; 5 for shelf).
* **II**: for each (poses per state, discretisation) cell, the hierarchical planner and the
  combined planner on the same contact path in the same run; hierarchical figures are OPG +
  RCG nodes and times (all attempts within the path), combined figures the combined graph's
  nodes and its time including pose sampling. The combined planner gets ``combined_cap_s`` per
  cell; unfinished cells are marked ``*`` as in the paper.

Every plan made (end-to-end, each Table I/III cell, each Table II cell of both planners) is
checked by the independent validator (:mod:`hierplan.validate_plan`); the tables say so.
Results go to stdout as they come and to a Markdown file (``docs/benchmarks.md``) with the
machine, date and command.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PAPER_IA = {5: (60, 14, 109.4), 10: (84, 15, 145.4), 15: (110, 15, 203.3)}
PAPER_IB = {12: (452, 24, 19.7), 20: (1157, 22, 58.5), 40: (4095, 21, 278.5)}
PAPER_IIIA = {3: (7, 3, 0.7), 5: (9, 3, 1.0), 10: (17, 3, 3.7)}
PAPER_IIIB = {12: (86, 7, 1.3), 20: (206, 7, 4.6), 40: (612, 7, 28.9)}
# (poses, discretisation): (combined nodes, combined s, hierarchical nodes, hierarchical s);
# None = "incomplete after 3 hours"
PAPER_II: dict[tuple[int, int], tuple[Any, Any, int, float]] = {
    (5, 12): (1492, 362, 512, 129),
    (5, 20): (3315, 1666, 1216, 168),
    (5, 40): (None, None, 4154, 388),
    (10, 12): (2250, 832, 536, 165),
    (10, 20): (7208, None, 1241, 204),
    (10, 40): (None, None, 4179, 424),
}


@dataclass
class BenchConfig:
    """What to run.

    Attributes:
        models: directory with ``tumble.yaml`` and ``shelf.yaml``.
        seed: seed of the end-to-end runs and of trial 0.
        trials_ia: trials averaged in Table Ia (the paper: 3).
        trials: trials averaged in the other tables.
        combined_cap_s: time budget of the combined planner per Table II cell.
        quick: a small grid (for a smoke run): fewer cells.
        out: the Markdown file to write (``None``: none).
        command: the command line, for the header.
    """

    models: Path
    seed: int = 0
    trials_ia: int = 3
    trials: int = 1
    combined_cap_s: float = 300.0
    quick: bool = False
    out: Path | None = None
    command: str = ""
    tumble_poses: tuple[int, ...] = (5, 10, 15)
    shelf_poses: tuple[int, ...] = (3, 5, 10)
    discretizations: tuple[int, ...] = (12, 20, 40)
    table2_poses: tuple[int, ...] = (5, 10)


@dataclass
class Report:
    """The Markdown document being built and the lines printed."""

    sections: list[str] = field(default_factory=list)
    log: Callable[[str], None] = print

    def table(
        self, title: str, note: str, header: Sequence[str], rows: list[Sequence[Any]]
    ) -> None:
        lines = [f"### {title}", "", note, ""] if note else [f"### {title}", ""]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|")
        for r in rows:
            lines.append("| " + " | ".join(_cell(x) for x in r) + " |")
        text = "\n".join(lines)
        self.sections.append(text)
        self.log("\n" + text + "\n")

    def text(self, text: str) -> None:
        self.sections.append(text)
        self.log("\n" + text + "\n")


def _cell(x: Any) -> str:
    if x is None:
        return "*"
    if isinstance(x, float):
        if x >= 100:
            return f"{x:,.0f}"
        if x >= 10:
            return f"{x:.1f}"
        return f"{x:.2f}" if x >= 0.01 else f"{x:.3f}"
    if isinstance(x, int):
        return f"{x:,}"
    return str(x)


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        drake = version("drake")
    except Exception:  # noqa: BLE001 - only for the header
        drake = "?"
    return (
        f"{cpu}, {os.cpu_count()} cores; {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}; Drake {drake}"
    )


def _mean(xs: Sequence[float]) -> float | int | None:
    """The mean; an ``int`` when every value is the same integer."""
    if not xs:
        return None
    if all(isinstance(x, int) for x in xs) and len(set(xs)) == 1:
        return xs[0]
    return statistics.fmean(xs)


def _validity(scenario, result) -> str:  # noqa: ANN001
    from hierplan.validate_plan import validate_plan

    if not result:
        return f"{result.status.value} ({result.stage})"
    report = validate_plan(scenario, result.to_plan_file())
    return "valid" if report else f"INVALID ({len(report.violations)})"


def run(cfg: BenchConfig, log: Callable[[str], None] = print) -> str:
    """Runs the benchmark and returns the Markdown document (also written to ``cfg.out``)."""
    from hierplan.planners import plan
    from hierplan.problem import load_scenario

    t_start = time.perf_counter()
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    rep = Report(log=log)
    header = [
        "# Benchmarks: the paper's Tables I-III",
        "",
        f"- Machine: {machine_description()}",
        f"- Date: {now}",
        f"- Command: `{cfg.command}`",
        f"- Seed {cfg.seed}; Table Ia averaged over {cfg.trials_ia} seeds, the others over "
        f"{cfg.trials}; combined planner capped at {cfg.combined_cap_s:g} s per Table II cell.",
        "- Times are wall-clock seconds on this machine, beside the paper's (Python + Box2D + "
        "MATLAB, 2015). Every plan made here was re-checked step by step by the independent "
        "validator (`hierplan check`); the *check* columns give its verdict.",
    ]
    rep.sections.append("\n".join(header))
    log("\n".join(header))
    grids = {
        "tumble": (cfg.tumble_poses[:1] if cfg.quick else cfg.tumble_poses, 15),
        "shelf": (cfg.shelf_poses[:1] if cfg.quick else cfg.shelf_poses, 5),
    }
    discs = cfg.discretizations[:1] if cfg.quick else cfg.discretizations
    step = _Steps(log)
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
                _validity(scenario, res),
            ]
        )
        if not res:
            log(f"{name}: no plan ({res.stage}: {res.reason}); the tables need one")
    rep.table(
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
    rep.text("\n".join(notes))
    if not all(contact_paths.values()):
        return _finish(cfg, rep, t_start)

    tumble = load_scenario(cfg.models / "tumble.yaml")
    shelf = load_scenario(cfg.models / "shelf.yaml")
    measured: dict[str, dict] = {}
    for scenario, poses_grid, paper, title in (
        (tumble, grids["tumble"][0], PAPER_IA, "Table Ia: tumble, object-pose graph"),
        (shelf, grids["shelf"][0], PAPER_IIIA, "Table IIIa: shelf, object-pose graph"),
    ):
        trials = cfg.trials_ia if scenario is tumble else cfg.trials
        rows = _table_a(scenario, contact_paths[scenario.name], poses_grid, trials, cfg, step)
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
    for scenario, ib_poses, paper, title in (
        (tumble, grids["tumble"][1], PAPER_IB, "Table Ib: tumble, robot-contact graph"),
        (shelf, grids["shelf"][1], PAPER_IIIB, "Table IIIb: shelf, robot-contact graph"),
    ):
        n_ops, rows = _table_b(scenario, contact_paths[scenario.name], ib_poses, discs, cfg, step)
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
    cells = _table_2(
        tumble,
        contact_paths["tumble"],
        cfg.table2_poses[:1] if cfg.quick else cfg.table2_poses,
        discs,
        cfg,
        step,
    )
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
    rep.table(
        "Speed targets",
        "",
        ["measure", "target (s)", "measured (s)", "paper (s)"],
        _targets(cells, measured, shelf, contact_paths["shelf"], step),
    )
    return _finish(cfg, rep, t_start)


class _Steps:
    def __init__(self, log: Callable[[str], None]) -> None:
        self.k = 0
        self.t0 = time.perf_counter()
        self.log = log

    def __call__(self, what: str) -> None:
        self.k += 1
        print(f"[{self.k:3d}] {time.perf_counter() - self.t0:8.1f} s  {what}", file=sys.stderr)


def _table_a(scenario, cpath, poses_grid, trials, cfg, step) -> list[tuple[int, dict]]:  # noqa: ANN001
    from hierplan.planners import plan
    from hierplan.planners.object_pose import plan_object_poses

    rows = []
    for k in poses_grid:
        nodes, path, times = [], [], []
        for t in range(trials):
            step(f"{scenario.name}: OPG, {k} poses per state, trial {t + 1}/{trials}")
            op = plan_object_poses(scenario, cpath, seed=cfg.seed + t, poses_per_state=k)
            if op:
                nodes.append(op.counts.nodes)
                path.append(op.counts.path_graph_nodes)
                times.append(op.time_s)
        step(f"{scenario.name}: whole plan, {k} poses per state")
        res = plan(scenario, seed=cfg.seed, poses_per_state=k, contact_path=cpath)
        rows.append(
            (
                k,
                {
                    "nodes": _mean(nodes),
                    "path": _mean(path),
                    "time": _mean(times),
                    "found": f"{len(times)}/{trials}",
                    "check": _validity(scenario, res),
                },
            )
        )
    return rows


def _table_b(scenario, cpath, poses, discs, cfg, step) -> tuple[int, list[tuple[int, dict]]]:  # noqa: ANN001
    from hierplan.planners import plan
    from hierplan.planners.robot_contact import plan_robot_contacts

    step(f"{scenario.name}: the pose path of a plan with {poses} poses per state")
    base = plan(scenario, seed=cfg.seed, poses_per_state=poses, contact_path=cpath)
    if not base:
        return 0, [(d, _empty_b(f"{base.status.value} ({base.stage})")) for d in discs]
    op = base.object_pose
    rows = []
    for d in discs:
        nodes, path, times, programs, clar = [], [], [], [], []
        for t in range(cfg.trials):
            step(f"{scenario.name}: RCG, discretization {d}, trial {t + 1}/{cfg.trials}")
            rc = plan_robot_contacts(scenario, op.path, op.motions, surface_discretization=d)
            nodes.append(rc.counts.nodes)
            path.append(rc.counts.path_nodes)
            times.append(rc.time_s)
            programs.append(rc.counts.programs_solved)
            clar.append(rc.counts.clarabel_time_s)
        step(f"{scenario.name}: whole plan, {poses} poses per state, discretization {d}")
        res = plan(
            scenario,
            seed=cfg.seed,
            poses_per_state=poses,
            surface_discretization=d,
            contact_path=cpath,
        )
        solver_time = _mean(times)
        n_prog = _mean(programs) or 0
        rows.append(
            (
                d,
                {
                    "nodes": _mean(nodes),
                    "path": _mean(path),
                    "time": solver_time,
                    "programs": n_prog,
                    "per_program": 1e6 * solver_time / n_prog if n_prog else None,
                    "clarabel_per_program": 1e6 * _mean(clar) / n_prog if n_prog else None,
                    "check": _validity(scenario, res),
                },
            )
        )
    return len(op.path), rows


def _empty_b(check: str) -> dict:
    return {
        "nodes": None,
        "path": None,
        "time": None,
        "programs": None,
        "per_program": None,
        "clarabel_per_program": None,
        "check": check,
    }


def _table_2(scenario, cpath, poses_grid, discs, cfg, step) -> dict[tuple[int, int], dict]:  # noqa: ANN001
    from hierplan.planners import plan

    cells = {}
    for k in poses_grid:
        for d in discs:
            step(f"{scenario.name}: Table II hierarchical, {k} poses, discretization {d}")
            h = plan(
                scenario,
                seed=cfg.seed,
                poses_per_state=k,
                surface_discretization=d,
                contact_path=cpath,
            )
            hs = h.stats
            step(f"{scenario.name}: Table II combined, {k} poses, discretization {d}")
            c = plan(
                scenario,
                planner="combined",
                seed=cfg.seed,
                poses_per_state=k,
                surface_discretization=d,
                time_limit_s=cfg.combined_cap_s,
                contact_path=cpath,
            )
            cs = c.stats.extra["combined"]
            cells[(k, d)] = {
                "hier_nodes": hs.object_pose.nodes + hs.robot_contact.nodes if h else None,
                "hier_time": hs.object_pose.time_s + hs.robot_contact.time_s if h else None,
                "comb_nodes": cs["nodes"] if c else None,
                "comb_time": cs["time_s"] if c else None,
                "check": f"{_validity(scenario, h)}, {_validity(scenario, c)}",
            }
    return cells


def _targets(cells, measured, shelf, shelf_path, step) -> list[list[Any]]:  # noqa: ANN001
    from hierplan.planners import plan

    rows = []
    for (k, d), target, paper in (((5, 12), 1.3, 129.0), ((10, 40), 4.2, 424.0)):
        if (k, d) in cells:
            rows.append(
                [
                    f"tumble hierarchical OPG + RCG, {k} poses / {d} (Table II cell)",
                    target,
                    cells[(k, d)]["hier_time"],
                    paper,
                ]
            )
    comb = [c["comb_time"] for c in cells.values()]
    if comb:
        worst = None if any(t is None for t in comb) else max(comb)
        rows.append(["tumble combined, slowest Table II cell", 120.0, worst, "3 cells > 3 h"])
    a = measured.get("shelf_a", {}).get(10, {}).get("time")
    b = measured.get("shelf_b", {}).get(40, {}).get("time")
    if a is not None and b is not None:
        rows.append(["shelf Table IIIa (10 poses) + IIIb (40), single runs", 0.5, a + b, 32.6])
    step("shelf: 10 poses per state, discretization 40")
    res = plan(shelf, poses_per_state=10, surface_discretization=40, contact_path=shelf_path)
    t = res.stats.object_pose.time_s + res.stats.robot_contact.time_s if res else None
    rows.append(
        [
            "shelf planner on the fixed path, 10 poses / 40, pose-path backtracking included",
            0.5,
            t,
            32.6,
        ]
    )
    return rows


def _finish(cfg: BenchConfig, rep: Report, t_start: float) -> str:
    rep.text(f"Whole benchmark: {time.perf_counter() - t_start:.0f} s.")
    doc = "\n\n".join(rep.sections) + "\n"
    if cfg.out is not None:
        from hierplan.io import write_atomic

        write_atomic(cfg.out, doc)
        print(f"wrote {cfg.out}", file=sys.stderr)
    return doc


# ---------------------------------------------------------------------------------- CLI


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--models", type=Path, default=None, help="directory with tumble.yaml and shelf.yaml"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="Markdown file to write (default: docs/benchmarks.md beside models/)",
    )
    p.add_argument("--no-write", action="store_true", help="print only")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trials-ia", type=int, default=3, help="trials of Table Ia (paper: 3)")
    p.add_argument("--trials", type=int, default=1, help="trials of the other tables")
    p.add_argument(
        "--combined-cap", type=float, default=300.0, metavar="S", help="seconds per Table II cell"
    )
    p.add_argument("--quick", action="store_true", help="one cell per table (a smoke run)")


def run_cli(args: argparse.Namespace, command: str | None = None) -> int:
    """Runs the benchmark for parsed arguments; ``command`` is the line shown in the header."""
    root = Path(__file__).resolve().parents[1]
    models = args.models or root / "models"
    if not (models / "tumble.yaml").is_file() or not (models / "shelf.yaml").is_file():
        print(f"{models}: needs tumble.yaml and shelf.yaml (use --models)", file=sys.stderr)
        return 2
    out = None if args.no_write else (args.out or models.parent / "docs" / "benchmarks.md")
    cmd = command if command is not None else "hierplan bench " + " ".join(sys.argv[2:])
    cfg = BenchConfig(
        models=models,
        seed=args.seed,
        trials_ia=args.trials_ia,
        trials=args.trials,
        combined_cap_s=args.combined_cap,
        quick=args.quick,
        out=out,
        command=cmd.strip(),
    )
    run(cfg)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python benchmarks/paper_tables.py [options]``."""
    p = argparse.ArgumentParser(prog="paper_tables", description=__doc__.splitlines()[0])
    add_arguments(p)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    return run_cli(args, " ".join(["python benchmarks/paper_tables.py", *argv]))
