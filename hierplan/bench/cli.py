"""Reproduction of the paper's Tables Ia, Ib, II, IIIa and IIIb (``hierplan bench``).

The command line of the benchmark: the options of ``hierplan bench`` (:func:`add_arguments`,
:func:`run_cli`, called by :mod:`hierplan.cli`) and of ``python benchmarks/paper_tables.py``
(:func:`main`). The first line of this docstring is that script's ``--help`` description.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from hierplan.arg_types import int_in
from hierplan.bench.config import BenchConfig
from hierplan.bench.paper_tables import run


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
    p.add_argument("--seed", type=int_in(0), default=0)
    p.add_argument("--trials-ia", type=int_in(1), default=3, help="trials of Table Ia (paper: 3)")
    p.add_argument("--trials", type=int_in(1), default=1, help="trials of the other tables")
    p.add_argument(
        "--combined-cap", type=float, default=300.0, metavar="S", help="seconds per Table II cell"
    )
    p.add_argument("--quick", action="store_true", help="one cell per table (a smoke run)")
    p.add_argument(
        "--family",
        action="store_true",
        help="the family benchmark instead: every task of 'hierplan family' planned at the "
        "defaults (docs/benchmarks.md, section 'family')",
    )
    p.add_argument(
        "--count", type=int_in(1), default=40, help="tasks of the family benchmark (default: 40)"
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int_in(1),
        default=1,
        metavar="N",
        help="run the cells (tasks) on a local Dask cluster of N worker processes; default 1: "
        "one after another in this process, as the timings need an idle machine",
    )
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run the cells (tasks) on an existing Dask cluster",
    )


def run_cli(args: argparse.Namespace, command: str | None = None) -> int:
    """Runs the benchmark for parsed arguments; ``command`` is the line shown in the header."""
    root = Path(__file__).resolve().parents[2]
    models = args.models or root / "models"
    if not (models / "tumble.yaml").is_file() or not (models / "shelf.yaml").is_file():
        print(f"{models}: needs tumble.yaml and shelf.yaml (use --models)", file=sys.stderr)
        return 2
    out = None if args.no_write else (args.out or models.parent / "docs" / "benchmarks.md")
    cmd = command if command is not None else "hierplan bench " + " ".join(sys.argv[2:])
    workers = getattr(args, "workers", 1)
    from hierplan.sweep.engine import make_executor

    scheduler = getattr(args, "scheduler", None)
    with make_executor(workers == 1 and scheduler is None, scheduler, workers) as executor:
        if getattr(args, "family", False):
            from hierplan.bench.family import run_family

            run_family(args.count, args.seed, out, cmd.strip(), executor=executor)
            return 0
        cfg = BenchConfig(
            models=models,
            seed=args.seed,
            trials_ia=args.trials_ia,
            trials=args.trials,
            combined_cap_s=args.combined_cap,
            quick=args.quick,
            out=out,
            command=cmd.strip(),
            executor=executor,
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
