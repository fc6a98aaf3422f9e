"""Object-pose stage: OPG sizes, path lengths and times beside the paper's Tables Ia and IIIa.

Two kinds of contact paths per scenario:

* ``hand``: the paper's contact paths written out by hand -- for ``tumble`` the 9 states of
  Fig. 9 (stand, tilt on the corner, lean on the block, balance on its corner, lie on it, tip
  over its far corner, touch the table, leave the block, lie on the table), for ``shelf``
  against-the-wall -> on the shelf -> free -> on the table;
* ``ocg``: the object-contact planner's paths, best first, skipping those through a
  transition an earlier OPG found blocked (:func:`plan_over_contact_paths`); its row reports the
  OPG of the first contact path that has a pose path.

Each row runs ``--repeat`` seeds (``0..repeat-1``); the process is pinned to one core. Reported:
mean OPG nodes, mean graph nodes on the path (the paper's "nodes in path"), poses on the path
(with the waypoints between the two primitives of a connection), motions, median wall and CPU
time of :func:`plan_object_poses` (sampling, graph and search).

Run ``python benchmarks/bench_object_pose.py [--repeat 3] [--all-cores]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from hierplan.contacts import FREE, PrincipalContact
from hierplan.geometry import Feature
from hierplan.planners.object_contact import plan_object_contacts
from hierplan.planners.object_pose import plan_object_poses, plan_over_contact_paths
from hierplan.problem import load_scenario
from hierplan.programs.geometric_validity import ValidityChecker

MODELS = Path(__file__).resolve().parents[1] / "models"


def _pc(obstacle: str, a: str, b: str) -> PrincipalContact:
    return PrincipalContact(obstacle, Feature.parse(a), Feature.parse(b))


HAND_PATHS = {
    "tumble": [
        frozenset({_pc("table", "e0", "e2")}),
        frozenset({_pc("table", "v1", "e2")}),
        frozenset({_pc("table", "v1", "e2"), _pc("block", "e1", "v3")}),
        frozenset({_pc("block", "e1", "v3")}),
        frozenset({_pc("block", "e1", "e2")}),
        frozenset({_pc("block", "e1", "v2")}),
        frozenset({_pc("block", "e1", "v2"), _pc("table", "v2", "e2")}),
        frozenset({_pc("table", "v2", "e2")}),
        frozenset({_pc("table", "e1", "e2")}),
    ],
    "shelf": [
        frozenset({_pc("shelf", "e0", "e2"), _pc("wall", "e3", "e1")}),
        frozenset({_pc("shelf", "e0", "e2")}),
        FREE,
        frozenset({_pc("table", "e0", "e2")}),
    ],
}

PAPER = {
    # Table Ia (tumble, 9 OCS): poses per OCS -> (nodes in OPG, nodes in path, time s)
    "tumble": {5: (60, 14, 109.4), 10: (84, 15, 145.4), 15: (110, 15, 203.3)},
    # Table IIIa (shelf)
    "shelf": {3: (7, 3, 0.7), 5: (9, 3, 1.0), 10: (17, 3, 3.7)},
}


def _row(name: str, kind: str, k: int, repeat: int) -> str:
    sc = load_scenario(MODELS / f"{name}.yaml", check_physics=False)
    nodes, gpath, poses, motions, wall, cpu, found, states = [], [], [], [], [], [], 0, 0
    for seed in range(repeat):
        checker = ValidityChecker(sc)
        if kind == "hand":
            cpath = HAND_PATHS[name]
        else:
            oc = plan_object_contacts(sc, seed=seed, checker=checker)
            search = plan_over_contact_paths(
                sc, oc.paths(), seed=seed, poses_per_state=k, checker=checker
            )
            if not search:
                continue
            cpath = search.contact_path
        t, c = time.perf_counter(), time.process_time()
        res = plan_object_poses(sc, cpath, seed=seed, poses_per_state=k, checker=checker)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        if not res:
            continue
        found += 1
        states = len(cpath)
        nodes.append(res.counts.nodes)
        gpath.append(res.counts.path_graph_nodes)
        poses.append(res.counts.path_nodes)
        motions.append(res.counts.motions)
    p_nodes, p_path, p_time = PAPER[name].get(k, ("", "", ""))

    def mean(v: list[float]) -> str:
        return f"{statistics.mean(v):.1f}" if v else "-"

    med = lambda v: f"{statistics.median(v):.2f}" if v else "-"  # noqa: E731
    return (
        f"| {name} | {kind} | {states} | {k} | {found}/{repeat} | {mean(nodes)} | {p_nodes} | "
        f"{mean(gpath)} | {p_path} | {mean(poses)} | {mean(motions)} | {med(wall)} | "
        f"{med(cpu)} | {p_time} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    args = ap.parse_args()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"{os.cpu_count()} logical CPUs; load average {load}; {args.repeat} seeds per row\n")
    print(
        "| scenario | contact path | states | poses/state | found | OPG nodes | paper | "
        "path nodes | paper | path poses | motions | wall s | CPU s | paper s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, ks in (("tumble", (5, 10, 15)), ("shelf", (3, 5, 10))):
        for kind in ("hand", "ocg"):
            for k in ks:
                print(_row(name, kind, k, args.repeat), flush=True)


if __name__ == "__main__":
    main()
