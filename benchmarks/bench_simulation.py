"""Simulation speed: simulated seconds per wall-clock second of plan execution in the plant.

Runs the hand-made plans of :mod:`hierplan.execution.handmade` (a push, a tilt and back, a
90-degree tumble), any ``--plan SCENARIO PLAN`` pairs (e.g. planner output for
``models/tumble.yaml``) and, with ``--plan-scenario SCENARIO``, the plans the hierarchical
planner makes for that scenario now (its own parameters, and with ``--discretizations`` other
surface discretizations), for several plant time steps and contact models, and prints one row
per run: outcome, final pose error, whether the planned contact states were followed, simulated
and wall-clock time and their ratio.

    python benchmarks/bench_simulation.py
    python benchmarks/bench_simulation.py --plan models/tumble.yaml out/plan.json --repeat 3
    python benchmarks/bench_simulation.py --no-handmade --contact-models point \
        --plan-scenario models/tumble.yaml --plan-scenario models/shelf.yaml \
        --discretizations 12 40 --time-steps 0.002 0.005

With ``--poses-per-state`` and ``--seeds`` every discretization is planned with each number of
poses per state and each seed (a robustness grid: different plans of the same scenario), and a
summary per scenario closes the table (runs that reached the goal, largest final errors):

    python benchmarks/bench_simulation.py --no-handmade --contact-models point \
        --time-steps 0.005 --plan-scenario models/tumble.yaml --plan-scenario models/shelf.yaml \
        --discretizations 12 20 40 --poses-per-state 5 10 --seeds 0 1
"""

from __future__ import annotations

import argparse
import math
import platform
from dataclasses import replace
from pathlib import Path


def _cases(
    extra: list[tuple[str, str]],
    scenarios: list[str],
    discretizations: list[int],
    handmade_plans: bool,
    poses_per_state: list[int] | None = None,
    seeds: list[int] | None = None,
) -> list[tuple[str, object, object]]:
    from hierplan.execution import handmade
    from hierplan.execution.plan_reader import parse_plan, plan_from_file, read_plan
    from hierplan.planners import plan
    from hierplan.problem import load_scenario

    out = []
    if handmade_plans:
        for name, make_sc, make_plan in (
            ("push", handmade.push_scenario, handmade.push_plan),
            ("tilt", handmade.tilt_scenario, handmade.tilt_plan),
            ("tumble90", handmade.tumble90_scenario, handmade.tumble90_plan),
        ):
            sc = make_sc()
            out.append((name, sc, parse_plan(make_plan(sc), f"{name} (hand-made)")))
    for sc_path, plan_path in extra:
        sc = load_scenario(sc_path)
        out.append((Path(plan_path).parent.name or sc.name, sc, read_plan(plan_path)))
    grid = poses_per_state is not None or seeds is not None
    for sc_path in scenarios:
        sc = load_scenario(sc_path)
        for sd in discretizations or [None]:
            for k in poses_per_state or [None]:
                for seed in seeds or [None]:
                    res = plan(sc, surface_discretization=sd, poses_per_state=k, seed=seed)
                    label = f"{sc.name}-{res.params.surface_discretization}"
                    if grid:
                        label += f"-k{res.params.poses_per_state}-s{res.params.random_seed}"
                    if not res:
                        print(f"# {label}: no plan ({res.stage}: {res.reason})")
                        continue
                    n = len(res.robot_contact.steps)
                    print(f"# {label}: {n} steps planned in {res.time_s:.1f} s")
                    out.append((label, sc, plan_from_file(res.to_plan_file(), label)))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--plan",
        nargs=2,
        action="append",
        default=[],
        metavar=("SCENARIO", "PLAN"),
        help="also run this plan file (repeatable)",
    )
    parser.add_argument(
        "--time-steps",
        type=float,
        nargs="+",
        default=[0.001, 0.002, 0.005],
        metavar="DT",
        help="plant time steps to try (default: 0.001 0.002 0.005)",
    )
    parser.add_argument(
        "--contact-models",
        nargs="+",
        default=["point", "hydroelastic"],
        choices=["point", "hydroelastic"],
        help="contact models to try (default: both)",
    )
    parser.add_argument(
        "--plan-scenario",
        action="append",
        default=[],
        metavar="SCENARIO",
        help="plan this scenario with the hierarchical planner and run the plan (repeatable)",
    )
    parser.add_argument(
        "--discretizations",
        type=int,
        nargs="+",
        default=[],
        metavar="N",
        help="surface discretizations for --plan-scenario (default: the scenario's)",
    )
    parser.add_argument(
        "--poses-per-state",
        type=int,
        nargs="+",
        default=None,
        metavar="K",
        help="also vary the planner's poses per state for --plan-scenario",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="S",
        help="also vary the planner's seed for --plan-scenario",
    )
    parser.add_argument("--no-handmade", action="store_true", help="leave out the hand-made plans")
    parser.add_argument("--repeat", type=int, default=1, help="runs per row; the best is shown")
    parser.add_argument(
        "--transfer-control",
        choices=("wrench", "paper"),
        default="wrench",
        help="transfer controller: the wrench feedback (default) or the paper's IV-D rule alone",
    )
    args = parser.parse_args(argv)

    from hierplan.execution.controller import ControllerParams
    from hierplan.execution.plant import PlantParams
    from hierplan.execution.simulate import simulate

    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    header = (
        f"{'case':<10} {'dt ms':>5} {'contact':<12} {'ok':<3} {'err mm':>7} {'err deg':>7} "
        f"{'states':<7} {'sim s':>6} {'wall s':>7} {'sim/wall':>8}"
    )
    print(header)
    print("-" * len(header))
    cases = _cases(
        args.plan,
        args.plan_scenario,
        args.discretizations,
        not args.no_handmade,
        args.poses_per_state,
        args.seeds,
    )
    results: dict[str, list] = {}
    for name, sc, plan in cases:
        for model in args.contact_models:
            for dt in args.time_steps:
                params = replace(PlantParams(), time_step=dt, contact_model=model)
                best = None
                for _ in range(max(1, args.repeat)):
                    r = simulate(
                        sc,
                        plan,
                        plant_params=params,
                        controller_params=ControllerParams(transfer_control=args.transfer_control),
                    )
                    if best is None or r.wall_time < best.wall_time:
                        best = r
                ok = "yes" if best.success else "NO"
                followed = "yes" if best.states_followed else "NO"
                print(
                    f"{name:<10} {1000 * dt:>5.1f} {model:<12} {ok:<3} "
                    f"{1000 * best.position_error:>7.2f} {math.degrees(best.angle_error):>7.2f} "
                    f"{followed:<7} {best.sim_time:>6.2f} {best.wall_time:>7.2f} "
                    f"{best.realtime_factor:>8.1f}",
                    flush=True,
                )
                results.setdefault(f"{sc.name} {1000 * dt:g} ms {model}", []).append(best)
    if args.poses_per_state is not None or args.seeds is not None:
        print()
        for key, rs in results.items():
            good = [r for r in rs if r.success]
            worst = (
                f"; largest final error {1000 * max(r.position_error for r in good):.1f} mm, "
                f"{max(math.degrees(r.angle_error) for r in good):.2f} deg"
                if good
                else ""
            )
            slowest = min(r.realtime_factor for r in rs)
            print(
                f"# {key}: {len(good)}/{len(rs)} reached the goal{worst}; "
                f"slowest {slowest:.1f}x real time"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
