"""Plan the paper's tumbling example (Fig. 9) and re-check the plan independently.

A box standing on a table must end up lying on its side beyond a low block, moved by two point
fingers without grasping: the planner finds the contact states (over the block), the object
poses and the finger contacts and forces, then the independent validator re-checks every step.

Run ``python examples/plan_tumble.py`` (the scenario's settings: 5 poses per state, surface
discretization 12) or ``python examples/plan_tumble.py --small`` (2 poses per state, faster).
The plan is written to ``--out`` (default ``out/tumble``) as ``plan.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def describe(result) -> list[str]:  # noqa: ANN001 - a PlanResult
    """One line per step of a successful plan."""
    lines = []
    for i, step in enumerate(result.robot_contact.steps):
        fingers = ", ".join(
            "-" if f is None else f"e{f.edge}@{f.s:.3f} |f|={float((f.f_W**2).sum()) ** 0.5:.2f} N"
            for f in step.fingers
        )
        what = step.kind if step.kind != "transfer" else f"transfer ({step.motion_type})"
        x, y, th = step.pose
        lines.append(f"{i:3d} {what:<23} pose ({x:+.3f}, {y:+.3f}, {th:+.3f})  fingers: {fingers}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Plans ``models/tumble.yaml``, writes the plan and validates it; returns the exit code."""
    import hierplan

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", help="2 poses per state (faster)")
    p.add_argument("--out", type=Path, default=Path("out/tumble"), help="output directory")
    args = p.parse_args(argv)

    scenario = hierplan.load_scenario(REPO / "models" / "tumble.yaml")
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
    print("\n".join(describe(result)))
    report = hierplan.check(scenario, plan_file)
    print(f"independent check: {report.summary()}")
    for v in report.violations:
        print(f"  {v}")
    return 0 if report else 1


if __name__ == "__main__":
    raise SystemExit(main())
