"""Time of one overlap-and-depth query: the object of a scenario against all its obstacles.

This is the query the planners call most (every sampled pose is checked):
``CollisionWorld.penetration_depth(X_WO)`` for the object at a pose against every obstacle of
``models/tumble.yaml``. Poses are drawn uniformly (seeded) over the region around the table, so
some overlap the table or the block and most do not. The figure to beat is 10 microseconds per
query.

Run ``python benchmarks/bench_collision.py [--scenario models/tumble.yaml] [--poses 20000]
[--repeat 5]``. Prints the machine (CPU model, cores, Python, package versions), the fraction of
poses in collision, and microseconds per query (best and median of the repeats), also for
``is_free`` and for ``penetrations`` (which builds the manifolds too).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np

from hierplan.collision import CollisionWorld
from hierplan.problem import load_scenario

REPO = Path(__file__).resolve().parents[1]


def cpu_model() -> str:
    """The CPU model name (from /proc/cpuinfo on Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    versions = []
    for pkg in ("hierplan", "pymunk", "numpy", "drake"):
        try:
            versions.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{pkg} (not installed)")
    return (
        f"CPU: {cpu_model()}, {os.cpu_count()} logical cores\n"
        f"Python {platform.python_version()} ({platform.python_implementation()}) on "
        f"{platform.system()} {platform.release()}\n" + ", ".join(versions)
    )


def sample_poses(lo: np.ndarray, hi: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` poses uniform over the box ``[lo, hi]`` of ``(x, y, theta)``."""
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * rng.random((n, 3))


def time_per_call(
    fn: Callable[[np.ndarray], object], poses: np.ndarray, repeat: int
) -> list[float]:
    """Microseconds per call of ``fn(pose)`` over ``poses``, once per repeat."""
    out = []
    rows = list(poses)  # index once, as a planner holding its poses would
    for _ in range(repeat):
        t0 = time.perf_counter()
        for X in rows:
            fn(X)
        out.append((time.perf_counter() - t0) / len(rows) * 1e6)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=REPO / "models" / "tumble.yaml")
    parser.add_argument("--poses", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    scenario = load_scenario(args.scenario, check_physics=False)
    world = CollisionWorld.from_scenario(scenario)
    lo = np.array([-0.3, 0.0, -np.pi])
    hi = np.array([0.7, 0.3, np.pi])
    poses = sample_poses(lo, hi, args.poses, args.seed)
    depths = np.array([world.penetration_depth(X) for X in poses])

    print(machine())
    print(
        f"scenario {scenario.name}: {len(scenario.obstacles)} obstacles, "
        f"{scenario.object.polygon.n}-gon object; {args.poses} poses over x {lo[0]}..{hi[0]} m, "
        f"y {lo[1]}..{hi[1]} m, theta -pi..pi (seed {args.seed}); "
        f"{np.mean(depths > 0):.1%} in collision"
    )
    for label, fn in (
        ("penetration_depth", world.penetration_depth),
        ("is_free", world.is_free),
        ("penetrations", world.penetrations),
    ):
        us = time_per_call(fn, poses, args.repeat)
        print(
            f"{label:>18}: {min(us):6.2f} us/query best, {statistics.median(us):6.2f} median "
            f"({args.repeat} x {args.poses})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
