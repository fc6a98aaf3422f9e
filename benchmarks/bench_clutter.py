"""Object-contact stage in clutter: time against the number of low blocks on a long table.

Five scenarios, generated deterministically (:func:`clutter_yaml`): a 0.14 m x 0.06 m box
standing on a long table, 1, 2, 4, 8 or 16 low blocks (4 cm wide, 1-3 cm high, 10 cm apart)
spaced along the table to its right, the goal the box standing on the table beyond the last
block. There are no ``seeds:`` (the automatic seed search runs) and prehensile moves are allowed,
as a user would write the task to carry the box past the blocks. The table grows with the blocks,
so the density of the clutter stays the same.

Each scenario runs ``plan_object_contacts(scenario, seed=0)`` ``--repeat`` times, interleaved
(one round over all scenarios, then the next), and the median of each time is reported:
the automatic seed search, the transition witnesses of the robust ranking, the whole call (wall
time, and the CPU time of the process, which other jobs on a shared machine inflate less).
``ratio`` columns divide each time's growth over the 1-block scenario by the growth of the
number of blocks (at most about 1 is linear growth); one more divides the total's growth by
that of the number of obstacles, the table counted; the slope column is the extra time per
added block (constant for linear growth).

Run ``python benchmarks/bench_clutter.py [--repeat 3] [--blocks 1 2 4 8 16]``; it prints a plain
table and the same table in Markdown for ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from dataclasses import dataclass

from hierplan import loads_scenario
from hierplan.bench.calibration import measure as measure_calibration
from hierplan.bench.machine import machine_description
from hierplan.planners.object_contact import plan_object_contacts
from hierplan.scenario import Scenario

BLOCKS = (1, 2, 4, 8, 16)
"""Numbers of blocks benchmarked."""

BOX_W, BOX_H = 0.14, 0.06
BLOCK_W = 0.04
BLOCK_GAP = 0.10
"""Free table between two blocks (m): less than the box's diameter (0.152 m), so the box can
bridge two neighbouring blocks."""

HEIGHTS = (0.02, 0.01, 0.03)
"""Block heights, repeated along the table."""


def clutter_yaml(n: int) -> str:
    """The YAML text of the scenario with ``n`` blocks (no seeds, prehensile allowed)."""
    x0 = BOX_W / 2 + BLOCK_GAP  # first block's left face: the start box's right face + a gap
    blocks = []
    for k in range(n):
        a = x0 + k * (BLOCK_W + BLOCK_GAP)
        h = HEIGHTS[k % len(HEIGHTS)]
        blocks.append(
            f"  - name: block{k}\n"
            f"    vertices: [[{a:.4f}, 0.0], [{a + BLOCK_W:.4f}, 0.0], "
            f"[{a + BLOCK_W:.4f}, {h:.4f}], [{a:.4f}, {h:.4f}]]\n"
            f"    friction: 0.5\n"
        )
    last = x0 + (n - 1) * (BLOCK_W + BLOCK_GAP) + BLOCK_W
    goal = last + BLOCK_GAP + BOX_W / 2
    table_hi = goal + 0.3
    hw, hh = BOX_W / 2, BOX_H / 2
    return (
        f"name: clutter-{n}\n"
        f"description: a {BOX_W} m x {BOX_H} m box carried past {n} low blocks on a long table\n"
        "object:\n"
        f"  vertices: [[{-hw}, {-hh}], [{hw}, {-hh}], [{hw}, {hh}], [{-hw}, {hh}]]\n"
        "  mass: 0.5\n"
        "obstacles:\n"
        "  - name: table\n"
        f"    vertices: [[-0.3, -0.05], [{table_hi:.4f}, -0.05], [{table_hi:.4f}, 0.0], "
        "[-0.3, 0.0]]\n"
        "    friction: 0.5\n" + "".join(blocks) + "robot:\n"
        "  fingers: 2\n"
        "  friction: 0.8\n"
        "  max_force: 10.0\n"
        f"start: [0.0, {hh}, 0.0]\n"
        f"goal: [{goal:.4f}, {hh}, 0.0]\n"
        "planner:\n"
        "  random_seed: 0\n"
        "  time_limit_s: 600\n"
        "  prehensile: true\n"
    )


def clutter_scenario(n: int) -> Scenario:
    """The scenario of :func:`clutter_yaml`, loaded and checked."""
    return loads_scenario(clutter_yaml(n), f"<clutter-{n}>")


@dataclass
class Row:
    """One scenario's measurements (times are medians over the repeats)."""

    blocks: int
    generated: int
    valid: int
    pieces: int
    programs: int
    seed_s: float
    witness_s: float
    total_s: float
    cpu_s: float
    path: int
    status: str

    @property
    def obstacles(self) -> int:
        return self.blocks + 1


def machine_line() -> str:
    """The CPU model (``/proc/cpuinfo``), ``platform.processor()``, versions and the load."""
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    proc = platform.processor() or "-"
    return f"{machine_description()}; platform.processor() {proc}; load average {load}"


def measure(blocks: tuple[int, ...], repeat: int) -> list[Row]:
    """Runs every scenario ``repeat`` times, interleaved, and takes medians."""
    scenarios = {n: clutter_scenario(n) for n in blocks}
    runs: dict[int, list] = {n: [] for n in blocks}
    for _ in range(repeat):
        for n in blocks:
            t0, c0 = time.perf_counter(), time.process_time()
            r = plan_object_contacts(scenarios[n], seed=0)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            seed_s = r.seed_search.time_s if r.seed_search is not None else 0.0
            witness_s = r.transitions.time_s if r.transitions is not None else 0.0
            runs[n].append((r, seed_s, witness_s, wall, cpu))
    rows = []
    for n in blocks:
        r = runs[n][0][0]
        rows.append(
            Row(
                blocks=n,
                generated=r.states_generated,
                valid=r.states_valid,
                pieces=r.piece_graph.number_of_nodes(),
                programs=r.programs_solved,
                seed_s=statistics.median(x[1] for x in runs[n]),
                witness_s=statistics.median(x[2] for x in runs[n]),
                total_s=statistics.median(x[3] for x in runs[n]),
                cpu_s=statistics.median(x[4] for x in runs[n]),
                path=len(r.path),
                status=r.status.value,
            )
        )
    return rows


HEADER = (
    "blocks",
    "states generated",
    "states valid",
    "pieces",
    "IPOPT programs",
    "seed search (s)",
    "witnesses (s)",
    "total (s)",
    "CPU (s)",
    "total per block (s)",
    "ratio seed",
    "ratio witness",
    "ratio total",
    "ratio total, table counted",
    "ratio CPU",
    "s per added block",
    "path",
    "status",
)


def cells(rows: list[Row]) -> list[list[str]]:
    """The table's cells.

    A *ratio* is ``(t_n / t_1) / (n / 1)`` for ``n`` blocks (the clutter; at most about 1 is
    linear growth through the origin); *table counted* divides by the ratio of obstacles,
    ``(n + 1) / 2``, instead. *s per added block* is the extra total time per block added since
    the previous row, constant for linear growth whatever the time without blocks.
    """
    base = rows[0]

    def ratio(t: float, t1: float, count: float, count1: float) -> str:
        return "-" if t1 <= 0 else f"{(t / t1) / (count / count1):.2f}"

    def slope(k: int) -> str:
        if k == 0:
            return "-"
        a, b = rows[k - 1], rows[k]
        return f"{(b.total_s - a.total_s) / (b.blocks - a.blocks):.3f}"

    return [
        [
            str(r.blocks),
            str(r.generated),
            str(r.valid),
            str(r.pieces),
            str(r.programs),
            f"{r.seed_s:.2f}",
            f"{r.witness_s:.2f}",
            f"{r.total_s:.2f}",
            f"{r.cpu_s:.2f}",
            f"{r.total_s / r.blocks:.3f}",
            ratio(r.seed_s, base.seed_s, r.blocks, base.blocks),
            ratio(r.witness_s, base.witness_s, r.blocks, base.blocks),
            ratio(r.total_s, base.total_s, r.blocks, base.blocks),
            ratio(r.total_s, base.total_s, r.obstacles, base.obstacles),
            ratio(r.cpu_s, base.cpu_s, r.blocks, base.blocks),
            slope(k),
            str(r.path),
            r.status,
        ]
        for k, r in enumerate(rows)
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--blocks", type=int, nargs="+", default=list(BLOCKS))
    args = ap.parse_args()
    blocks = tuple(args.blocks)
    calibration = measure_calibration()
    rows = measure(blocks, args.repeat)
    table = cells(rows)
    print(machine_line())
    print(f"plan_object_contacts(scenario, seed=0), median of {args.repeat} interleaved runs")
    widths = [max(len(h), *(len(c[i]) for c in table)) for i, h in enumerate(HEADER)]
    print("  ".join(h.rjust(w) for h, w in zip(HEADER, widths, strict=True)))
    for c in table:
        print("  ".join(x.rjust(w) for x, w in zip(c, widths, strict=True)))
    print()
    print(f"- Machine: {machine_line()}")
    print(calibration.header_line())
    print(
        f"- Command: `python benchmarks/bench_clutter.py --repeat {args.repeat}`; "
        f"median of {args.repeat} interleaved runs of `plan_object_contacts(scenario, seed=0)`"
    )
    print(
        "- Ratio: (time / 1-block time) / blocks; *table counted*: / ((blocks + 1) / 2) "
        "instead; at most about 1 is linear growth. *s per added block*: extra total time per "
        "block since the previous row."
    )
    print()
    print("| " + " | ".join(HEADER) + " |")
    print("|" + "|".join(["---"] + ["---:"] * (len(HEADER) - 2) + ["---"]) + "|")
    for c in table:
        print("| " + " | ".join(c) + " |")


if __name__ == "__main__":
    main()
