"""The planning subcommands of ``hierplan``: ``plan``, ``check`` and ``bench``.

:mod:`hierplan.cli` registers them and calls the ``run_*`` functions here; each returns the
exit code (0 success, 1 no plan / invalid plan, 2 bad input).
"""

from __future__ import annotations

import argparse
import sys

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

    from hierplan.plan import PlanFileError, read_plan
    from hierplan.scenario import load_scenario
    from hierplan.validate_plan import Tolerances, validate_plan

    scenario = load_scenario(args.scenario, check_physics=False)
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
