"""The commands ``hierplan sweep``, ``hierplan sweep-report`` and ``hierplan robustness``
(registered by :mod:`hierplan.cli`; each ``run_*`` returns the exit code).

Exit codes: 0 when every point of the sweep has its row (points that failed are rows, not
command failures), 1 when points are left to do (``--max-points``) or, for ``robustness``, when
the nominal scenario has no plan; 2 for a malformed config or bad arguments, writing nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hierplan.arg_types import int_in

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
MANIFEST_FORMAT = "hierplan.sweep-run/1"


def _err(*lines: str) -> None:
    for line in lines:
        print(line, file=sys.stderr)


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """``--scheduler``, ``--workers``, ``--serial``, ``--fresh``/``--resume``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster (e.g. tcp://127.0.0.1:8786) instead of a local one",
    )
    g.add_argument(
        "--workers",
        type=int_in(1),
        metavar="N",
        help="worker processes of the local Dask cluster (default: one per core)",
    )
    g.add_argument(
        "--serial", action="store_true", help="no Dask: one point after another in this process"
    )
    r = p.add_mutually_exclusive_group()
    r.add_argument(
        "--resume",
        dest="fresh",
        action="store_false",
        default=False,
        help="do only the points DIR has no row for (the default)",
    )
    r.add_argument(
        "--fresh", action="store_true", default=False, help="delete DIR's rows and start over"
    )


def _open_store(out: Path, ids: list[str], fresh: bool):  # noqa: ANN202
    """The store of ``out`` for a run of the points ``ids``, or ``None`` after printing why it
    cannot be used (it holds rows of other points). Nothing is written yet; with ``fresh`` the
    caller clears it once the run can start."""
    from hierplan.sweep.store import ResultStore

    if out.exists() and not out.is_dir():
        _err(f"--out: {out} exists and is not a directory")
        return None
    store = ResultStore(out)
    if fresh:
        return store
    manifest = store.manifest() or {}
    stored = set(manifest.get("points", [])) | store.done_ids()
    other = stored - set(ids)
    if other:
        _err(
            f"{out}: holds rows of another sweep ({len(other)} of its points are not points "
            "of this one); use --fresh to start over, or another --out"
        )
        return None
    return store


def _prepare(out: Path, ids: list[str], args: argparse.Namespace):  # noqa: ANN202
    """The store of ``out`` (cleared with ``--fresh``) and the executor of the options, or
    ``None`` after printing why either cannot be had."""
    store = _open_store(out, ids, args.fresh)
    if store is None:
        return None
    executor = _executor(args)
    if executor is None:
        return None
    if args.fresh:
        store.clear()
    return store, executor


def _executor(args: argparse.Namespace):  # noqa: ANN202
    """The executor of the options, or ``None`` after printing why there is none."""
    from hierplan.sweep.engine import ClusterUnavailableError, make_executor

    try:
        ex = make_executor(args.serial, args.scheduler, args.workers)
    except ClusterUnavailableError as exc:
        _err(f"--scheduler: {exc}")
        return None
    print(f"running on: {ex.describe()}", file=sys.stderr)
    return ex


@contextlib.contextmanager
def _stopped_by_sigterm() -> Iterator[None]:
    """SIGTERM stops the run as Ctrl-C does: the cluster is shut down and the table of the
    rows finished so far written (outside the main thread, nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _summary_line(summary: Any, out: Path) -> str:
    left = summary.points - summary.stored_before - summary.ran
    return (
        f"{summary.points} points: {summary.ran} run now in {summary.wall_s:.1f} s "
        f"({summary.failed} failed, {summary.errors} errors), {summary.stored_before} stored "
        f"before"
        + (f", {left} left to do" if left else "")
        + f"; rows in {out / 'results.parquet'}"
    )


# ---------------------------------------------------------------------------------- sweep


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", type=Path, metavar="CONFIG", help="sweep config (YAML)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the sweep's directory")
    add_executor_arguments(p)
    p.add_argument(
        "--max-points",
        type=int_in(1),
        metavar="N",
        help="run at most N points now (the rest stay to do)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run_sweep_command(args: argparse.Namespace) -> int:
    """``hierplan sweep CONFIG --out DIR``."""
    from hierplan.sweep.config import read_config
    from hierplan.sweep.engine import run_sweep
    from hierplan.sweep.progress import SweepProgress

    cfg = read_config(args.config)
    points = cfg.points()
    ids = [p.id for p in points]
    prepared = _prepare(args.out, ids, args)
    if prepared is None:
        return EXIT_BAD_INPUT
    store, executor = prepared
    store.write_manifest(
        {
            "format": MANIFEST_FORMAT,
            "kind": "sweep",
            "name": cfg.name,
            "config": str(args.config),
            "config_text": cfg.text,
            "swept": cfg.swept,
            "points": ids,
        }
    )
    progress = None if args.quiet else SweepProgress(sys.stderr)
    with _stopped_by_sigterm(), executor as ex:
        summary = run_sweep(points, store, ex, progress, args.max_points)
    print(_summary_line(summary, args.out))
    return EXIT_OK if summary.complete else EXIT_FAILURE


# --------------------------------------------------------------------------- sweep-report


def add_report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", type=Path, metavar="DIR", help="a sweep's directory")
    p.add_argument("--no-figures", action="store_true", help="tables only")


def run_report_command(args: argparse.Namespace) -> int:
    """``hierplan sweep-report DIR``."""
    from hierplan.sweep.report import sweep_report

    try:
        text, paths = sweep_report(args.dir, figures=not args.no_figures)
    except FileNotFoundError as exc:
        _err(str(exc))
        return EXIT_BAD_INPUT
    print(text)
    for path in [args.dir / "report.md", *paths]:
        print(f"wrote {path}", file=sys.stderr)
    return EXIT_OK


# ----------------------------------------------------------------------------- robustness


def add_robustness_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("-n", type=int_in(1), required=True, metavar="N", help="perturbed executions")
    p.add_argument(
        "--seed",
        type=int_in(0, 2**32),
        default=0,
        metavar="S",
        help="seed of the first world (default 0)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="directory of the rows, plan, report and figure (default: robustness-<scenario>)",
    )
    from hierplan.execution.run import add_replan_argument

    add_replan_argument(p)
    add_executor_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run_robustness_command(args: argparse.Namespace) -> int:
    """``hierplan robustness SCENARIO -n N``."""
    import hierplan
    from hierplan.execution.perturb import PerturbationRanges
    from hierplan.io import write_atomic
    from hierplan.plan_file import write_plan
    from hierplan.sweep.engine import run_sweep
    from hierplan.sweep.progress import SweepProgress
    from hierplan.sweep.robustness import (
        FIGURE,
        robustness_figure,
        robustness_points,
        robustness_report,
    )

    scenario = hierplan.load_scenario(args.scenario)
    text = args.scenario.read_text(encoding="utf-8")
    out = args.out if args.out is not None else Path(f"robustness-{scenario.name}")
    if out.exists() and not out.is_dir():
        _err(f"--out: {out} exists and is not a directory")
        return EXIT_BAD_INPUT
    print(f"{scenario.name}: planning with the scenario's settings", file=sys.stderr)
    result = hierplan.plan(scenario)
    if not result:
        print(f"{scenario.name}: no plan ({result.stage}: {result.reason}); nothing to execute")
        return EXIT_FAILURE
    plan = result.to_plan_file()
    ranges = PerturbationRanges()
    # Simulate parameters of hierplan.sweep.points.PARAMETERS given on the command line.
    params: list[tuple[str, Any]] = [("replan", args.replan)] if args.replan else []
    points = robustness_points(scenario, text, plan, args.n, args.seed, ranges, params)
    ids = [p.id for p in points]
    prepared = _prepare(out, ids, args)
    if prepared is None:
        return EXIT_BAD_INPUT
    store, executor = prepared
    write_plan(out / "plan.json", plan)
    store.write_manifest(
        {
            "format": MANIFEST_FORMAT,
            "kind": "robustness",
            "name": f"robustness of {scenario.name}",
            "scenario": str(args.scenario),
            "swept": ["perturbation"],
            "points": ids,
        }
    )
    progress = None if args.quiet else SweepProgress(sys.stderr)
    with _stopped_by_sigterm(), executor as ex:
        summary = run_sweep(points, store, ex, progress)
    rows = sorted(store.rows(ids), key=lambda r: r["perturbation"])
    report = robustness_report(rows, plan, scenario.name, ranges)
    write_atomic(out / "report.md", report)
    figure = robustness_figure(rows, out / FIGURE, f"{scenario.name}: {len(rows)} perturbed runs")
    print(report)
    print(_summary_line(summary, out))
    print(f"wrote {out / 'report.md'}, {figure}", file=sys.stderr)
    return EXIT_OK if summary.complete else EXIT_FAILURE
