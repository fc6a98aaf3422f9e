"""Time per force-feasibility QP: freshly built programs vs the cached solver vs Clarabel.

The workload is the robot-contact stage's: a 0.16 m x 0.20 m box (1 kg) with two fingers on
every pair of points of a discretised boundary (both fingers on the free faces), and

* ``stabilize``: the box on a table and against a wall (4 environment contacts, 6 in all);
* ``push``: the box pushed along +x on the table, both table contacts sliding (4 contacts);
* ``tumble``: the box tipped about its right bottom corner (pivot sticking, 3 contacts).

Run ``python benchmarks/bench_force_qp.py [--points 12] [--repeat 3]``. Prints microseconds per
QP for each way of solving, all measured in the same run: a freshly built program, the cached
solver (wall time of ``stabilize``/``move``, everything included), a bare Drake ``Solve()`` of
an unchanged program of the same structure (the floor Drake's wrapper sets) and Clarabel's own
solve time (solver-reported) on the cached solver's programs; then the ratios cached/Clarabel
(the target is under 2) and Solve()/Clarabel (the floor). A last row times Drake's ``Solve()``
on a one-variable QP beside Clarabel's own time for it: the fixed cost of the wrapper. Checks
that the cached and fresh answers agree.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from hierplan.programs.force_feasibility import (
    ForceContact,
    ForceFeasibilitySolver,
    build_motion_program,
    build_stabilization_program,
    finger_contact,
    solve,
)

M, G, FMAX, MU_FINGER = 1.0, 9.81, 20.0, 0.8
HW, H = 0.08, 0.20
P_WCM = np.array([0.0, 0.1])


def finger_points(count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` points evenly along the left and top faces, with inward normals."""
    out = []
    for s in np.linspace(0.0, 1.0, count, endpoint=False) + 0.5 / count:
        u = 2.0 * s  # 0..1 left face (bottom to top), 1..2 top face (left to right)
        if u < 1.0:
            out.append((np.array([-HW, u * H]), np.array([1.0, 0.0])))
        else:
            out.append((np.array([-HW + (u - 1.0) * 2 * HW, H]), np.array([0.0, -1.0])))
    return out


def workloads(points: int) -> dict[str, list[tuple[list[ForceContact], np.ndarray | None]]]:
    table = [ForceContact(f"table:{i}", [x, 0.0], [0.0, 1.0], 0.5) for i, x in enumerate((-HW, HW))]
    wall = [ForceContact(f"wall:{i}", [HW, y], [-1.0, 0.0], 0.5) for i, y in enumerate((0.0, H))]
    sliding = [
        ForceContact(c.name, c.p_W, c.n_W, 0.3, "environment", "sliding", [1.0, 0.0]) for c in table
    ]
    pivot = [ForceContact("table:1", [HW, 0.0], [0.0, 1.0], 0.5)]
    tumble_d = np.array([0.1, 0.08, -1.0])  # Motion.direction of the clockwise tip
    pairs = list(itertools.combinations(finger_points(points), 2))

    def fingers(pair):
        return [finger_contact(f"finger{i}", p, n, MU_FINGER) for i, (p, n) in enumerate(pair)]

    return {
        "stabilize": [(fingers(p) + table + wall, None) for p in pairs],
        "push": [(fingers(p) + sliding, np.array([1.0, 0.0, 0.0])) for p in pairs],
        "tumble": [(fingers(p) + pivot, tumble_d) for p in pairs],
    }


def fresh(contacts, d):
    if d is None:
        return solve(build_stabilization_program(contacts, M, G, P_WCM, FMAX), diagnose=False)
    return solve(build_motion_program(contacts, M, G, P_WCM, FMAX, d), diagnose=False)


def _bare_solve(prog, count: int, repeat: int) -> tuple[float, float]:
    """Best wall time per Drake ``Solve()`` of ``prog`` (unchanged), and Clarabel's own time."""
    solver = ClarabelSolver()
    best, own = np.inf, np.inf
    for _ in range(repeat):
        t_own = 0.0
        t0 = time.perf_counter()
        for _ in range(count):
            t_own += solver.Solve(prog, None, None).get_solver_details().solve_time
        best = min(best, (time.perf_counter() - t0) / count)
        own = min(own, t_own / count)
    return best, own


def floor(repeat: int, count: int = 2000) -> dict[str, float]:
    """Drake ``Solve()`` of ``min x^2 s.t. x >= 1`` beside Clarabel's own solve time."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")
    prog.AddQuadraticCost(2.0 * np.eye(1), np.zeros(1), x, is_convex=True)
    prog.AddBoundingBoxConstraint(1.0, np.inf, x)
    _bare_solve(prog, 100, 1)  # warm up
    wall, own = _bare_solve(prog, count, repeat)
    return {"solve_call_us": wall * 1e6, "clarabel_us": own * 1e6}


def run(points: int, repeat: int) -> dict[str, dict[str, float]]:
    report = {}
    for name, cases in workloads(points).items():
        best_fresh = best_cached = np.inf
        clarabel = 0.0
        feasible = 0
        for _ in range(repeat):
            t0 = time.perf_counter()
            a = [fresh(c, d) for c, d in cases]
            best_fresh = min(best_fresh, (time.perf_counter() - t0) / len(cases))
            solver = ForceFeasibilitySolver()
            t0 = time.perf_counter()
            b = [
                solver.stabilize(c, M, G, P_WCM, FMAX)
                if d is None
                else solver.move(c, M, G, P_WCM, FMAX, d)
                for c, d in cases
            ]
            t_cached = (time.perf_counter() - t0) / len(cases)
            if t_cached < best_cached:
                best_cached = t_cached
                clarabel = solver.clarabel_time_s / solver.programs_solved
            for x, y in zip(a, b, strict=True):
                if x.status != y.status or (x.feasible and np.max(np.abs(x.f_W - y.f_W)) > 1e-6):
                    raise SystemExit(f"{name}: cached and fresh answers differ")
            feasible = sum(x.feasible for x in b)
        # The floor: Drake's Solve() on a program of the same structure, coefficients unchanged.
        c, d = cases[-1]
        if d is None:
            prog = build_stabilization_program(c, M, G, P_WCM, FMAX).prog
        else:
            prog = build_motion_program(c, M, G, P_WCM, FMAX, d).prog
        best_bare, _ = _bare_solve(prog, len(cases), repeat)
        report[name] = {
            "qps": len(cases),
            "feasible": feasible,
            "fresh_us": best_fresh * 1e6,
            "cached_us": best_cached * 1e6,
            "solve_call_us": best_bare * 1e6,
            "clarabel_us": clarabel * 1e6,
        }
    return report


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=12, help="finger points on the free faces")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions; the best is reported")
    args = ap.parse_args(argv)
    report = run(args.points, args.repeat)
    print(
        f"{'workload':10} {'QPs':>5} {'feas':>5} {'fresh us':>9} {'cached us':>10} "
        f"{'Solve() us':>11} {'clarabel us':>12} {'cached/clarabel':>16} {'Solve()/clarabel':>17}"
    )
    for name, r in report.items():
        print(
            f"{name:10} {r['qps']:5d} {r['feasible']:5d} {r['fresh_us']:9.1f} "
            f"{r['cached_us']:10.1f} {r['solve_call_us']:11.1f} {r['clarabel_us']:12.1f} "
            f"{r['cached_us'] / r['clarabel_us']:16.2f} "
            f"{r['solve_call_us'] / r['clarabel_us']:17.2f}"
        )
    qps = sum(r["qps"] for r in report.values())
    cached = sum(r["cached_us"] * r["qps"] for r in report.values()) / qps
    clar = sum(r["clarabel_us"] * r["qps"] for r in report.values()) / qps
    print(
        f"{'all':10} {qps:5d} {'':5} {'':9} {cached:10.1f} {'':11} {clar:12.1f} "
        f"{cached / clar:16.2f}"
    )
    f = floor(args.repeat)
    print(
        f"{'tiny QP':10} {1:5d} {'':5} {'':9} {'':10} {f['solve_call_us']:11.1f} "
        f"{f['clarabel_us']:12.1f} {'':16} {f['solve_call_us'] / f['clarabel_us']:17.2f}"
    )


if __name__ == "__main__":
    main()
