"""The planning subcommands of ``hierplan``: ``plan``, ``check`` and ``bench``.

:mod:`hierplan.cli` registers them and calls the ``run_*`` functions here; each returns the
exit code (0 success, 1 no plan / invalid plan, 2 bad input).
"""

from __future__ import annotations

import argparse
import sys

from hierplan.arg_types import int_in

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


def add_check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("plan", metavar="PLAN", help="plan file (plan.json)")
    p.add_argument(
        "--penetration",
        type=float,
        default=None,
        metavar="M",
        help="largest penetration depth accepted (default: 1e-5 m)",
    )
    p.add_argument("--quiet", action="store_true", help="print only the summary line")


def run_check(args: argparse.Namespace) -> int:
    """``hierplan check SCENARIO PLAN``: independent re-verification of a plan file."""
    from dataclasses import replace

    from hierplan.plan_file import PlanFileError, read_plan
    from hierplan.problem import load_scenario, project_start_goal
    from hierplan.validate_plan import Tolerances, validate_plan

    scenario = project_start_goal(load_scenario(args.scenario, check_physics=False))
    try:
        plan = read_plan(args.plan)
    except PlanFileError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    tol = Tolerances()
    if args.penetration is not None:
        if not args.penetration >= 0:
            print(f"--penetration must be >= 0, got {args.penetration}", file=sys.stderr)
            return EXIT_BAD_INPUT
        tol = replace(tol, penetration=args.penetration)
    report = validate_plan(scenario, plan, tol)
    if not args.quiet:
        for v in report.violations:
            print(v)
    print(f"{args.plan}: {report.summary()}")
    return EXIT_OK if report else EXIT_FAILURE


# ------------------------------------------------------------------------------------ plan


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def _margins(text: str):  # noqa: ANN202 - an argparse type
    from hierplan.scenario_types import parse_margins

    try:
        parse_margins(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text  # read again against the scenario's own margins


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    from pathlib import Path

    p.add_argument("scenario", metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--poses-per-state",
        type=int_in(1),
        metavar="N",
        help="object poses sampled per contact state (default: the scenario's)",
    )
    p.add_argument(
        "--surface-discretization",
        type=int_in(3),
        metavar="N",
        help="robot contact points on the object boundary (default: the scenario's)",
    )
    p.add_argument("--seed", type=int_in(0), metavar="N", help="random seed")
    p.add_argument(
        "--time-limit", type=_positive_float, metavar="S", help="wall-clock budget in seconds"
    )
    p.add_argument(
        "--planner",
        choices=("hierarchical", "combined"),
        default="hierarchical",
        help="hierarchical (default) or the combined baseline of paper V",
    )
    p.add_argument(
        "--max-contact-paths",
        type=int_in(1),
        default=None,
        metavar="N",
        help="contact-state paths tried while backtracking (default: 200)",
    )
    p.add_argument(
        "--margin",
        type=_margins,
        metavar="M",
        help="robustness margins of the force programs: a fraction for friction and force "
        "(e.g. 0.2), 0 or 'none' for the paper's planner, or KEY=VALUE,... with keys friction, "
        "force, k, transfer_poses (default: the scenario's planner.margin)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress, only the summary")
    p.add_argument(
        "--simulate",
        action="store_true",
        help="then execute the plan in the simulated plant as 'hierplan simulate' does "
        "(DIR/execution.json, execution.html, plan.html, keyframes.png, trajectory.png); "
        "exit 0 only if a plan is found and its execution ends within tolerance of the goal",
    )
    from hierplan.execution.run import add_replan_argument

    add_replan_argument(p)


def run_plan(args: argparse.Namespace) -> int:
    """``hierplan plan SCENARIO --out DIR``: plans and writes ``DIR/plan.json`` (with
    ``--simulate``, then executes it: see :func:`hierplan.execution.run.simulate_to_dir`)."""
    from dataclasses import replace

    from hierplan.plan_file import write_plan
    from hierplan.planners import Backtracking, plan
    from hierplan.problem import describe_projection, load_scenario
    from hierplan.terminal import TerminalProgress, print_summary

    scenario = load_scenario(args.scenario)
    if not args.quiet:
        for moved in scenario.projections:
            print(f"{args.scenario}: note: {describe_projection(scenario, moved)}", file=sys.stderr)
    backtracking = Backtracking()
    if args.max_contact_paths is not None:
        backtracking = replace(backtracking, max_contact_paths=args.max_contact_paths)
    progress = None if args.quiet else TerminalProgress(sys.stderr)
    try:
        result = plan(
            scenario,
            planner=args.planner,
            seed=args.seed,
            poses_per_state=args.poses_per_state,
            surface_discretization=args.surface_discretization,
            time_limit_s=args.time_limit,
            progress=progress,
            backtracking=backtracking,
            margin=getattr(args, "margin", None),
        )
    finally:
        if progress is not None:
            progress.close()
    plan_file = result.to_plan_file()
    path = write_plan(args.out / "plan.json", plan_file)
    print_summary(result, sys.stdout)
    print(f"wrote {path}")
    if not result:
        return EXIT_FAILURE
    if getattr(args, "simulate", False):
        return _simulate_plan(scenario, plan_file, args.out, str(path), args.replan)
    return EXIT_OK


def _simulate_plan(scenario, plan_file, out, source: str, replan: int = 0) -> int:  # noqa: ANN001
    """Executes a freshly planned plan (``plan --simulate``); 0 within tolerance, else 1."""
    from hierplan.execution.plan_reader import plan_from_file
    from hierplan.execution.run import simulate_to_dir

    outputs = simulate_to_dir(scenario, plan_from_file(plan_file, source), out, replan=replan)
    print(outputs.result.summary())
    for p in outputs.files.values():
        print(f"wrote {p}")
    return EXIT_OK if outputs.result.success else EXIT_FAILURE
