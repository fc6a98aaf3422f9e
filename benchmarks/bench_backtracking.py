"""The hierarchical planner across random seeds: backtracks and object-pose + robot-contact time.

For the paper's two scenarios, a few cells of Tables I-III (poses per state, surface
discretization) and seeds ``0..seeds-1``, the planner runs on the contact-state path that the
scenario's own settings find (held fixed, as in the paper's tables) and the table prints, per
run, the status, the backtracks (failed robot-contact or object-pose runs and skipped pose
paths), the object-pose and robot-contact times and their sum (the paper's Table II measure),
and the plan's steps. ``--no-support-cost`` searches the object-pose graph by the pose metric
alone (``unstable_pose_cost=0``), for comparison.

Run ``python benchmarks/bench_backtracking.py [--seeds 3] [--no-support-cost]``.
"""

from __future__ import annotations

import argparse
import functools
import platform
from pathlib import Path

from hierplan.planners import object_pose, plan
from hierplan.problem import load_scenario

MODELS = Path(__file__).resolve().parents[1] / "models"

CELLS = {
    "tumble": [(5, 12), (10, 40), (15, 20)],
    "shelf": [(3, 12), (10, 40), (5, 20)],
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--no-support-cost", action="store_true")
    args = p.parse_args()
    if args.no_support_cost:
        # the planner looks the stage function up in its module at each call (resamples pass
        # the cost on), so this turns the support cost off for every object-pose run
        object_pose.plan_object_poses = functools.partial(
            object_pose.plan_object_poses, unstable_pose_cost=0.0
        )
    print(f"{platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(
        f"support cost {'off' if args.no_support_cost else 'on'}; "
        f"seeds 0..{args.seeds - 1}; contact path of the scenario's own settings, fixed"
    )
    print(
        "| scenario | poses/state | N | seed | status | backtracks | OPG (s) | RCG (s) "
        "| OPG + RCG (s) | steps |"
    )
    print("|---|---:|---:|---:|---|---:|---:|---:|---:|---:|")
    for name, cells in CELLS.items():
        sc = load_scenario(MODELS / f"{name}.yaml")
        cpath = plan(sc).contact_path
        for k, d in cells:
            for seed in range(args.seeds):
                r = plan(
                    sc, poses_per_state=k, surface_discretization=d, seed=seed, contact_path=cpath
                )
                s = r.stats
                a, b = s.object_pose.time_s, s.robot_contact.time_s
                steps = len(r.to_plan_file().steps) if r else 0
                print(
                    f"| {name} | {k} | {d} | {seed} | {r.status.value} | {s.backtracks} "
                    f"| {a:.3f} | {b:.3f} | {a + b:.3f} | {steps} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
