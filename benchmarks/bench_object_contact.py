"""Object-contact stage: OCG build time, programs solved and sizes for tumble and shelf.

Each scenario runs with its user seeds and with automatic seeds (``use_user_seeds=False``),
``--repeat`` times with random seeds ``0..repeat-1``. The process is pinned to one core. Reported
per row: median and minimum wall time, median CPU time of the process (which a busy shared
machine inflates less than wall time), IPOPT programs solved (median), states generated and
valid, pieces, path length, and for automatic seeds the seed search's share of the time and its
counts (candidates, tested, valid combinations by number of PCs).

Run ``python benchmarks/bench_object_contact.py [--repeat 5] [--all-cores]``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform
import statistics
import time
from pathlib import Path

from hierplan.planners.object_contact import plan_object_contacts
from hierplan.problem import load_scenario

MODELS = Path(__file__).resolve().parents[1] / "models"

PAPER_PATH_STATES = {"tumble": 9, "shelf": None}
"""OCG path lengths the paper reports (Section V: "the same sequence of 9 OCSs")."""


def machine() -> str:
    """One line describing the machine, the interpreter and the load."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        if names:
            cpu = names[0]
    except OSError:
        pass
    try:
        drake = importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:
        drake = "absent"
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"{cpu}; {os.cpu_count()} logical CPUs; python {platform.python_version()}; "
        f"drake {drake}; load average {load}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    args = ap.parse_args()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(machine())
    cores = "all cores" if args.all_cores else "pinned to one core"
    print(f"repeat {args.repeat} (random seeds 0..{args.repeat - 1}), {cores}")
    print(
        f"{'scenario':8} {'seeds':5} {'wall med':>8} {'wall min':>8} {'cpu med':>8} "
        f"{'IPOPT':>5} {'states':>6} {'valid':>5} {'pieces':>6} {'path':>4} {'paper':>5} "
        f"{'search s':>8}  automatic seed search: candidates / tested / valid by #PCs"
    )
    for name in ("tumble", "shelf"):
        sc = load_scenario(MODELS / f"{name}.yaml")
        for user in (True, False):
            wall, cpu, progs, rows = [], [], [], []
            for seed in range(args.repeat):
                c0 = time.process_time()
                r = plan_object_contacts(sc, seed=seed, use_user_seeds=user)
                cpu.append(time.process_time() - c0)
                wall.append(r.time_s)
                progs.append(r.programs_solved)
                rows.append(r)
            r = rows[0]
            lengths = sorted({len(x.path) for x in rows})
            search = ""
            search_s = "-"
            if r.seed_search is not None:
                s = r.seed_search
                search_s = f"{statistics.median(x.seed_search.time_s for x in rows):.3f}"
                search = "  " + ", ".join(
                    f"{k}: {s.candidates[k]}/{s.tested[k]}/{s.valid[k]}" for k in sorted(s.tested)
                )
                search += f"; {len(s.seeds)} seeds"
            paper = PAPER_PATH_STATES[name]
            status = "" if all(rows) else "  not all found: " + rows[0].reason
            print(
                f"{name:8} {'user' if user else 'auto':5} {statistics.median(wall):>8.3f} "
                f"{min(wall):>8.3f} {statistics.median(cpu):>8.3f} "
                f"{statistics.median(progs):>5.0f} {r.states_generated:>6} {r.states_valid:>5} "
                f"{r.piece_graph.number_of_nodes():>6} {'/'.join(map(str, lengths)):>4} "
                f"{paper if paper else '-':>5} {search_s:>8}{search}{status}"
            )


if __name__ == "__main__":
    main()
