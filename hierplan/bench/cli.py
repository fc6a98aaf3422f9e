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
from hierplan.bench.config import TABLES, BenchConfig
from hierplan.bench.paper_tables import run


def table_names(text: str) -> tuple[str, ...]:
    """The argparse type of ``--tables``: names of :data:`~hierplan.bench.config.TABLES`
    separated by commas (any case), in the document's order.

    >>> table_names("ii,Ib")
    ('Ib', 'II')
    """
    by_lower = {t.lower(): t for t in TABLES}
    names = [w.strip() for w in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(
            f"an empty table name in {text!r}; choose from {', '.join(TABLES)} (separated by "
            "commas)"
        )
    unknown = [w for w in names if w.lower() not in by_lower]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown table{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(w) for w in unknown)}; choose from {', '.join(TABLES)} "
            "(separated by commas)"
        )
    chosen = {by_lower[w.lower()] for w in names}
    return tuple(t for t in TABLES if t in chosen)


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
        "--tables",
        type=table_names,
        default=None,
        metavar="LIST",
        help=f"make only these tables ({', '.join(TABLES)}; separated by commas, e.g. "
        "'Ib,II') and write them in place of the same tables of the file, keeping the rest; "
        "the end-to-end plans always run (the others follow their contact paths); 'targets' "
        "leaves out the rows of the tables not made",
    )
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
    tables = getattr(args, "tables", None)
    if tables is not None and getattr(args, "family", False):
        print("--tables: the paper's tables only, not with --family", file=sys.stderr)
        return 2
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
            tables=tables,
            process_runs=1 if args.quick else 3,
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
