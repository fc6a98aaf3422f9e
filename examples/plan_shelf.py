"""Plan the paper's shelf example (Fig. 10): slide a box out of a slippery shelf, grasp it and
place it on a table; then re-check the plan independently.

The shelf's friction (0.2) is lower than the fingers' (0.8), so a finger can drag the box along
the board; once it is free of the shelf the two fingers grasp it (a prehensile move) and set it
down on the table.

Run ``python examples/plan_shelf.py`` (the scenario's settings) or with ``--small`` (2 poses per
state). The plan is written to ``--out`` (default ``out/shelf``) as ``plan.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Plans ``models/shelf.yaml``, writes the plan and validates it; returns the exit code."""
    from hierplan.contacts import state_to_str
    from hierplan.plan_cli import TerminalProgress, summary_table
    from hierplan.plan_file import write_plan
    from hierplan.planners import plan
    from hierplan.problem import load_scenario
    from hierplan.validate_plan import validate_plan

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", help="2 poses per state (faster)")
    p.add_argument("--out", type=Path, default=Path("out/shelf"), help="output directory")
    args = p.parse_args(argv)

    scenario = load_scenario(REPO / "models" / "shelf.yaml")
    progress = TerminalProgress(sys.stderr)
    result = plan(scenario, poses_per_state=2 if args.small else None, progress=progress)
    progress.close()
    print(summary_table(result))
    plan_file = result.to_plan_file()
    path = write_plan(args.out / "plan.json", plan_file)
    print(f"wrote {path}")
    if not result:
        return 1
    print("contact states: " + " -> ".join(state_to_str(s) for s in result.contact_path))
    for i, step in enumerate(result.robot_contact.steps):
        if step.kind != "transfer":
            continue
        sliding = sum(e.mode == "sliding" for e in step.environment)
        held = sum(f is not None for f in step.fingers)
        print(
            f"{i:3d} {step.motion_type:<12} to {step.pose.round(3).tolist()} with {held} "
            f"finger(s), {sliding} sliding environment contact(s)"
        )
    report = validate_plan(scenario, plan_file)
    print(f"independent check: {report.summary()}")
    for v in report.violations:
        print(f"  {v}")
    return 0 if report else 1


if __name__ == "__main__":
    raise SystemExit(main())
