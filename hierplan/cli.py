"""The ``hierplan`` command.

Each subcommand is one function ``run(args) -> exit code`` registered with :func:`command`,
together with a function that adds its arguments to its parser. Commands import what they need
inside ``run`` so that ``hierplan --help`` and ``hierplan validate`` start fast (no
``pydrake.all``, no matplotlib until a figure is drawn).

To add a subcommand::

    def _plan_arguments(p: argparse.ArgumentParser) -> None:
        p.add_argument("scenario", type=Path)
        p.add_argument("--out", type=Path, required=True)

    @command("plan", "plan a scenario and write the plan file", _plan_arguments)
    def cmd_plan(args: argparse.Namespace) -> int:
        from hierplan.problem import load_scenario
        ...
        return EXIT_OK

Exit codes: :data:`EXIT_OK` (0) on success; :data:`EXIT_BAD_INPUT` (2) for a malformed scenario
or bad arguments; every :class:`hierplan.scenario.ScenarioError` raised anywhere in a command is
turned into its messages on stderr (one problem a line, ``file: field: message``) and exit code
2, without a traceback. Commands write their outputs with :func:`hierplan.io.write_atomic`
after all input has been validated, so a failing command writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

EXIT_OK = 0
EXIT_FAILURE = 1
"""The command ran but did not succeed (e.g. no plan found); used by later commands."""
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class Command:
    """A registered subcommand.

    Attributes:
        name: the word after ``hierplan``.
        help: one line for ``hierplan --help``.
        arguments: adds the command's arguments to its parser.
        run: does the work and returns the exit code.
    """

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {}


def command(
    name: str,
    help: str,
    arguments: Callable[[argparse.ArgumentParser], None] = lambda p: None,
) -> Callable[[Callable[[argparse.Namespace], int]], Callable[[argparse.Namespace], int]]:
    """Registers the decorated function as the subcommand ``name``."""

    def register(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
        if name in COMMANDS:
            raise ValueError(f"command {name!r} registered twice")
        COMMANDS[name] = Command(name, help, arguments, run)
        return run

    return register


def _err(*lines: str) -> None:
    for line in lines:
        print(line, file=sys.stderr)


# ------------------------------------------------------------------------------ validate


def _validate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenarios", nargs="+", type=Path, metavar="SCENARIO", help="YAML files")
    p.add_argument(
        "--no-physics",
        action="store_true",
        help="skip the collision and static-stability checks of the start and goal poses",
    )


@command(
    "validate",
    "check scenario files; exit 0 if all are valid, 2 with every problem otherwise",
    _validate_arguments,
)
def cmd_validate(args: argparse.Namespace) -> int:
    from hierplan.problem import describe_projection, load_scenario
    from hierplan.scenario import ScenarioError

    failed = False
    for path in args.scenarios:
        try:
            s = load_scenario(path, check_physics=not args.no_physics)
        except ScenarioError as exc:
            failed = True
            _err(*(str(p) for p in exc.problems))
        else:
            for moved in s.projections:
                print(f"{path}: note: {describe_projection(s, moved)}")
            print(f"{path}: ok ({s.name}: {len(s.obstacles)} obstacles, {s.object.polygon.n}-gon)")
    return EXIT_BAD_INPUT if failed else EXIT_OK


# ---------------------------------------------------------------------------------- show


def _show_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="YAML file")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--no-labels", action="store_true", help="omit the feature labels")
    p.add_argument(
        "--no-physics",
        action="store_true",
        help="draw even if the start or goal pose collides or is not statically stable",
    )
    p.add_argument("--dpi", type=int, default=150, help="resolution (default: 150)")


@command(
    "show",
    "draw a scenario (obstacles, start and goal, feature names) to DIR/<name>.png",
    _show_arguments,
)
def cmd_show(args: argparse.Namespace) -> int:
    from hierplan.io import write_atomic
    from hierplan.problem import load_scenario

    scenario = load_scenario(args.scenario, check_physics=not args.no_physics)
    from hierplan.viz.figures import scenario_png

    png = scenario_png(scenario, labels=not args.no_labels, dpi=args.dpi)
    path = write_atomic(args.out / f"{scenario.name}.png", png)
    print(path)
    return EXIT_OK


# ----------------------------------------------------------------------------------- rcg


def _rcg_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="YAML file")
    p.add_argument(
        "--pose-index",
        type=int,
        required=True,
        metavar="I",
        help="pose of the object-pose path to draw (negative: from the end)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--surface-discretization", type=int, default=None, metavar="N")
    p.add_argument("--poses-per-state", type=int, default=None, metavar="K")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--dpi", type=int, default=150, help="resolution (default: 150)")


@command(
    "rcg",
    "draw the robot contact space of one pose of the pose path (paper Fig. 2) to DIR",
    _rcg_arguments,
)
def cmd_rcg(args: argparse.Namespace) -> int:
    from hierplan.viz.rcg_figure import run_rcg

    return run_rcg(args)


# ------------------------------------------------------------------- plan, check, bench


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.plan_cli import add_plan_arguments

    add_plan_arguments(p)


@command(
    "plan",
    "plan a scenario, write DIR/plan.json; exit 0 with a plan, 1 without (the file says why)",
    _plan_arguments,
)
def cmd_plan(args: argparse.Namespace) -> int:
    from hierplan.plan_cli import run_plan

    return run_plan(args)


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.bench import add_arguments

    add_arguments(p)


@command(
    "bench",
    "reproduce the paper's Tables Ia, Ib, II, IIIa, IIIb; write docs/benchmarks.md",
    _bench_arguments,
)
def cmd_bench(args: argparse.Namespace) -> int:
    from hierplan.bench import run_cli

    return run_cli(args)


def _check_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.plan_cli import add_check_arguments

    add_check_arguments(p)


@command(
    "check",
    "re-verify a plan file independently; exit 0 if valid, 1 if not, 2 on bad input",
    _check_arguments,
)
def cmd_check(args: argparse.Namespace) -> int:
    from hierplan.plan_cli import run_check

    return run_check(args)


# ------------------------------------------------------------------------------ simulate


def _simulate_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.execution.run import add_simulate_arguments

    add_simulate_arguments(p)


@command(
    "simulate",
    "run a plan in the Drake plant; write DIR/execution.json and HTML recordings; "
    "exit 0 if the object reaches the goal, 1 if not, 2 on bad input",
    _simulate_arguments,
)
def cmd_simulate(args: argparse.Namespace) -> int:
    from hierplan.execution.run import run_simulate

    return run_simulate(args)


# ----------------------------------------------------------------------------------- ocg


def _ocg_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="YAML file")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument(
        "--no-seeds",
        action="store_true",
        help="ignore the scenario's seeds and search for seeds automatically",
    )
    p.add_argument(
        "--search",
        choices=("robust", "bfs"),
        default="robust",
        help="rank contact paths by transitions, penalties and transition witnesses (robust, "
        "default) or by fewest transitions as in the paper (bfs)",
    )
    p.add_argument("--dpi", type=int, default=150, help="resolution (default: 150)")


@command(
    "ocg",
    "build the object-contact graph and its path; write DIR/ocg.json and DIR/ocg_path.png; "
    "exit 0 if a path exists, 1 if not, 2 on bad input",
    _ocg_arguments,
)
def cmd_ocg(args: argparse.Namespace) -> int:
    from hierplan.viz.ocg_figure import run_ocg

    return run_ocg(args)


# ----------------------------------------------------------------------------------- opg


def _opg_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="YAML file")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--poses-per-state", type=int, default=None, metavar="N", help="default: the scenario's"
    )
    p.add_argument("--seed", type=int, default=None, metavar="N", help="default: the scenario's")
    p.add_argument(
        "--max-contact-paths",
        type=int,
        default=100,
        metavar="N",
        help="contact paths of the OCG to try, best first (default: 100)",
    )
    p.add_argument("--dpi", type=int, default=150, help="resolution (default: 150)")


@command(
    "opg",
    "plan object contacts, then object poses along them; write DIR/opg.json and "
    "DIR/opg_path.png; exit 0 if a pose path exists, 1 if not, 2 on bad input",
    _opg_arguments,
)
def cmd_opg(args: argparse.Namespace) -> int:
    from hierplan.viz.opg_figure import run_opg

    return run_opg(args)


# -------------------------------------------------------------------------------- family

FAMILY_MAX_COUNT = 10_000


def _family_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--count",
        type=int,
        required=True,
        metavar="N",
        help=f"number of tasks, 1..{FAMILY_MAX_COUNT}; 6 or more cover every kind",
    )
    p.add_argument(
        "--seed",
        type=int,
        required=True,
        metavar="S",
        help="the family's seed (>= 0): the same seed writes the same files",
    )
    p.add_argument(
        "--kinds",
        default=None,
        metavar="K1,K2",
        help="only these kinds, cycled in the order given "
        "(default: slide,tip,step_up,carry,shelf,roll)",
    )


@command(
    "family",
    "write a seeded family of everyday tasks, feasible by construction: DIR/<name>.yaml per "
    "task and the index DIR/family.json; exit 2 on bad arguments, writing nothing",
    _family_arguments,
)
def cmd_family(args: argparse.Namespace) -> int:
    from hierplan.family import generate_family, parse_kinds, write_family

    problems = []
    kinds: tuple[str, ...] = ()
    try:
        kinds = parse_kinds(args.kinds)
    except ValueError as exc:
        problems.append(str(exc))
    if not 1 <= args.count <= FAMILY_MAX_COUNT:
        problems.append(f"--count: must be in 1..{FAMILY_MAX_COUNT}, got {args.count}")
    if not 0 <= args.seed < 2**63:
        problems.append(f"--seed: must be an integer in [0, 2^63), got {args.seed}")
    if args.out.exists() and not args.out.is_dir():
        problems.append(f"--out: {args.out} exists and is not a directory")
    if problems:
        _err(*(f"hierplan family: {p}" for p in problems))
        return EXIT_BAD_INPUT
    tasks = generate_family(args.count, args.seed, kinds)
    paths = write_family(tasks, args.out, args.seed, kinds)
    for task, path in zip(tasks, paths, strict=False):
        print(f"{path}: {task.kind}")
    print(f"{paths[-1]}: {len(tasks)} tasks of seed {args.seed} ({', '.join(kinds)})")
    return EXIT_OK


# --------------------------------------------------------------- sweep, report, robustness


def _sweep_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.sweep.cli import add_sweep_arguments

    add_sweep_arguments(p)


@command(
    "sweep",
    "run every point of a sweep config on Dask (a local cluster, or --scheduler); one Parquet "
    "row per point in DIR, resumed where a stopped run left off; exit 0 when every point has "
    "its row, 1 when some are left, 2 on bad input",
    _sweep_arguments,
)
def cmd_sweep(args: argparse.Namespace) -> int:
    from hierplan.sweep.cli import run_sweep_command

    return run_sweep_command(args)


def _sweep_report_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.sweep.cli import add_report_arguments

    add_report_arguments(p)


@command(
    "sweep-report",
    "summarise a sweep's rows: success rates and times per parameter value, failures by stage "
    "and reason; write DIR/report.md and DIR/figures/",
    _sweep_report_arguments,
)
def cmd_sweep_report(args: argparse.Namespace) -> int:
    from hierplan.sweep.cli import run_report_command

    return run_report_command(args)


def _robustness_arguments(p: argparse.ArgumentParser) -> None:
    from hierplan.sweep.cli import add_robustness_arguments

    add_robustness_arguments(p)


@command(
    "robustness",
    "plan a scenario once, execute the plan in N perturbed worlds (frictions, mass, start pose) "
    "on Dask; report the success rate, final errors and where failures happen",
    _robustness_arguments,
)
def cmd_robustness(args: argparse.Namespace) -> int:
    from hierplan.sweep.cli import run_robustness_command

    return run_robustness_command(args)


# ---------------------------------------------------------------------------------- main


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand.

    With ``only`` (a command's name), only that subcommand gets its arguments (the others are
    listed with their help): building a command's arguments may import its modules, and a run
    of one command needs no other's.
    """
    from hierplan import __version__

    parser = argparse.ArgumentParser(
        prog="hierplan",
        description="Hierarchical planning for multi-contact non-prehensile manipulation.",
        epilog="Run 'hierplan COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"hierplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for c in COMMANDS.values():
        p = sub.add_parser(c.name, help=c.help, description=c.help)
        if only is None or c.name == only:
            c.arguments(p)
        p.set_defaults(_run=c.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line ``argv`` (default: ``sys.argv[1:]``) and returns the exit code.

    Without ``argv`` (the ``hierplan`` program itself, and ``python -m hierplan``) the objects
    left when the command ends are frozen (:func:`gc.freeze`) before the interpreter exits: its
    final collection then does not walk them (a tenth of a second or more after a plan, with
    the imported libraries' objects), while exit handlers, buffered output and files are
    finished as usual.
    """
    if argv is None:
        try:
            return _main(sys.argv[1:])
        finally:
            import gc

            gc.freeze()
    return _main(list(argv))


def _main(argv: list[str]) -> int:
    first = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(first if first in COMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    from hierplan.scenario import ScenarioError

    try:
        return int(args._run(args))
    except ScenarioError as exc:
        _err(*(str(p) for p in exc.problems))
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
