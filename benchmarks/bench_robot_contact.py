"""Robot-contact stage: RCG sizes, path lengths and time beside the paper's Tables Ib and IIIb.

Pose paths (the robot-contact stage's input) are built from the scenario geometry, so the stage
is measured on its own:

* ``tumble``: the box rotated about its bottom-right corner in 14 equal steps until its right
  face meets the block's corner (15 poses, as the paper's Table Ib uses 15 OPG path nodes);
* ``shelf``: the box slid 8 cm along the slippery shelf in 4 pushes, lifted 2 cm, carried over
  the table and set down (9 poses; the paper's OPG path had 3).

For each surface discretisation the stage runs ``--repeat`` times (fresh solver each time) and
the median time is reported, with the programs solved, the wall time per program inside the
force solver (building data, solving, decoding) beside Clarabel's own solve time per program
from the same runs, and their ratio.

Run ``python benchmarks/bench_robot_contact.py [--repeat 3] [--discretizations 12 20 40]``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
from pathlib import Path

import numpy as np

from hierplan.bench.paths import PathNode, tumble_pivot_path
from hierplan.contact_detection import detect_contact_state
from hierplan.motion import Motion, translation
from hierplan.planners.robot_contact import plan_robot_contacts
from hierplan.problem import load_scenario
from hierplan.programs.force_feasibility import ForceFeasibilitySolver
from hierplan.scenario import Scenario

MODELS = Path(__file__).resolve().parents[1] / "models"

PAPER = {
    # discretisation: (nodes in RCG, nodes in path, time s)
    "tumble": {12: (452, 24, 19.7), 20: (1157, 22, 58.5), 40: (4095, 21, 278.5)},
    "shelf": {12: (86, 7, 1.3), 20: (206, 7, 4.6), 40: (612, 7, 28.9)},
}


PoseNode = PathNode
tumble_path = tumble_pivot_path


def shelf_path(sc: Scenario) -> tuple[list[PoseNode], list[Motion]]:
    pts = [sc.X_WO_start + [0.02 * i, 0.0, 0.0] for i in range(5)]
    pts += [np.array([0.08, 0.37, 0.0]), np.array([0.6, 0.37, 0.0]), np.array([0.6, 0.17, 0.0])]
    pts.append(sc.X_WO_goal)
    poses = [PoseNode(p, detect_contact_state(sc, p)) for p in pts]
    motions = [
        translation(a.pose, b.pose) if a.state else Motion("prehensile", a.pose, b.pose)
        for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    return poses, motions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--discretizations", type=int, nargs="+", default=[12, 20, 40])
    args = ap.parse_args()
    print(f"python {platform.python_version()}, {platform.machine()}, repeat {args.repeat}")
    head = (
        f"{'scenario':8} {'N':>3} {'poses':>5} {'nodes':>6} {'paper':>6} {'path':>4} "
        f"{'paper':>5} {'time s':>7} {'paper':>6} {'programs':>8} {'inferred':>8} "
        f"{'refuted':>7} {'us/prog':>7} {'clarabel':>8} {'ratio':>5}"
    )
    print(head)
    for name, build in (("tumble", tumble_path), ("shelf", shelf_path)):
        sc = load_scenario(MODELS / f"{name}.yaml")
        poses, motions = build(sc)
        for n in args.discretizations:
            times, per, clar = [], [], []
            r = None
            for _ in range(args.repeat):
                solver = ForceFeasibilitySolver()
                r = plan_robot_contacts(sc, poses, motions, surface_discretization=n, solver=solver)
                times.append(r.time_s)
                per.append(r.counts.solver_time_s / max(1, r.counts.programs_solved))
                clar.append(r.counts.clarabel_time_s / max(1, r.counts.programs_solved))
            c = r.counts
            paper = PAPER[name].get(n, (float("nan"),) * 3)
            us, uc = 1e6 * statistics.median(per), 1e6 * statistics.median(clar)
            print(
                f"{name:8} {n:>3} {len(poses):>5} {c.nodes:>6} {paper[0]:>6} {c.path_nodes:>4} "
                f"{paper[1]:>5} {statistics.median(times):>7.3f} {paper[2]:>6} "
                f"{c.programs_solved:>8} {c.inferred:>8} {c.refuted:>7} {us:>7.1f} {uc:>8.1f} "
                f"{us / uc:>5.2f}" + ("" if r else f"  {r.status.value}: {r.reason}")
            )


if __name__ == "__main__":
    main()
