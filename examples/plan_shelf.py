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
    import hierplan

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", help="2 poses per state (faster)")
    p.add_argument("--out", type=Path, default=Path("out/shelf"), help="output directory")
    args = p.parse_args(argv)

    scenario = hierplan.load_scenario(REPO / "models" / "shelf.yaml")
    with hierplan.TerminalProgress(sys.stderr) as progress:
        result = hierplan.plan(
            scenario, poses_per_state=2 if args.small else None, progress=progress
        )
    hierplan.print_summary(result)
    plan_file = result.to_plan_file()
    path = hierplan.write_plan(args.out / "plan.json", plan_file)
    print(f"wrote {path}")
    if not result:
        return 1
    states = [
        "{" + ", ".join(f"{pc.obstacle}: {pc.object}-{pc.fixed}" for pc in state) + "}"
        for state in plan_file.contact_states
    ]
    print("contact states: " + " -> ".join(states))
    for i, step in enumerate(result.robot_contact.steps):
        if step.kind != "transfer":
            continue
        sliding = sum(e.mode == "sliding" for e in step.environment)
        held = sum(f is not None for f in step.fingers)
        print(
            f"{i:3d} {step.motion_type:<12} to {step.pose.round(3).tolist()} with {held} "
            f"finger(s), {sliding} sliding environment contact(s)"
        )
    report = hierplan.check(scenario, plan_file)
    print(f"independent check: {report.summary()}")
    for v in report.violations:
        print(f"  {v}")
    return 0 if report else 1


if __name__ == "__main__":
    raise SystemExit(main())
