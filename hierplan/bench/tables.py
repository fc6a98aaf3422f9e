"""The runs of each table of Sec. V, on a contact-state path held fixed ("Given this OCG path,
we varied ...").

* **Ia / IIIa** (:func:`table_a`): the object-pose stage (Sec. IV-B) alone on that path for
  each number of poses per state, averaged over ``trials`` seeds (3 for Table Ia, as the paper;
  1 elsewhere by default), and a whole plan at each setting.
* **Ib / IIIb** (:func:`table_b`): the robot-contact stage (Sec. IV-C) alone, for each surface
  discretisation, on the pose path of the hierarchical plan made with ``ib_poses`` poses per
  state (15 for tumble, the paper's "used 15 OPS"; 5 for shelf), and a whole plan at each.
* **II** (:func:`table_2`): for each (poses per state, discretisation) cell, the hierarchical
  planner and the combined planner on the same contact path in the same run; hierarchical
  figures are OPG + RCG nodes and times (all attempts within the path), combined figures the
  combined graph's nodes and its time including pose sampling. The combined planner gets
  ``combined_cap_s`` per cell; unfinished cells are ``None`` (``*`` in the table, as in the
  paper).
* **Speed targets** (:func:`speed_targets`, :func:`fingers_rows`, :func:`process_row`): this
  implementation's time targets beside the measured cells and the paper's, in seconds
  (:mod:`hierplan.bench.calibration` adds the measured figures in its units); more fingers and
  the whole command are measured here.

Each returns rows of measured figures; :mod:`hierplan.bench.paper_tables` puts them beside the
paper's numbers. The cells of a table (one setting each: :func:`cell_a`, :func:`cell_b`,
:func:`cell_2`) run through the executors of the sweep machinery (:mod:`hierplan.sweep.engine`,
:func:`run_cells`): serially in this process by default, as the timings need; on Dask with
``hierplan bench --workers N`` or ``--scheduler``, when only the counts and verdicts matter.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

from hierplan.bench.check import validity
from hierplan.sweep.engine import SerialExecutor, TaskFailed


def _mean(xs: Sequence[float]) -> float | int | None:
    """The mean; an ``int`` when every value is the same integer."""
    if not xs:
        return None
    if all(isinstance(x, int) for x in xs) and len(set(xs)) == 1:
        return xs[0]
    return statistics.fmean(xs)


def run_cells(executor, fn, cells, step, what) -> list:  # noqa: ANN001
    """``fn(cell)`` for every cell through ``executor`` (serial by default: timings need an
    idle machine), in cell order; ``step(what(cell))`` as each finishes.

    Raises:
        RuntimeError: when a cell raised (a benchmark without one of its cells is no table).
    """
    out: list = [None] * len(cells)
    for i, res in (executor or SerialExecutor()).map_unordered(fn, cells):
        if isinstance(res, TaskFailed):
            raise RuntimeError(f"{what(cells[i])}: {res.message}")
        out[i] = res
        step(what(cells[i]))
    return out


def cell_a(cell: tuple) -> dict:
    """One row of Table Ia/IIIa: the OPG alone over ``trials`` seeds, and a whole plan."""
    from hierplan.planners import plan
    from hierplan.planners.object_pose import plan_object_poses

    scenario, cpath, k, trials, seed = cell
    nodes, path, times = [], [], []
    for t in range(trials):
        op = plan_object_poses(scenario, cpath, seed=seed + t, poses_per_state=k)
        if op:
            nodes.append(op.counts.nodes)
            path.append(op.counts.path_graph_nodes)
            times.append(op.time_s)
    res = plan(scenario, seed=seed, poses_per_state=k, contact_path=cpath)
    return {
        "nodes": _mean(nodes),
        "path": _mean(path),
        "time": _mean(times),
        "found": f"{len(times)}/{trials}",
        "check": validity(scenario, res),
    }


def table_a(scenario, cpath, poses_grid, trials, cfg, step) -> list[tuple[int, dict]]:  # noqa: ANN001
    cells = [(scenario, cpath, k, trials, cfg.seed) for k in poses_grid]
    rows = run_cells(
        cfg.executor,
        cell_a,
        cells,
        step,
        lambda c: f"{scenario.name}: OPG, {c[2]} poses per state, {trials} trial(s), whole plan",
    )
    return list(zip(poses_grid, rows, strict=True))


def cell_b(cell: tuple) -> dict:
    """One row of Table Ib/IIIb: the RCG alone on a pose path, and a whole plan."""
    from hierplan.planners import plan
    from hierplan.planners.robot_contact import plan_robot_contacts

    scenario, cpath, path_, motions, poses, d, trials, seed = cell
    nodes, path, times, programs, clar = [], [], [], [], []
    for _ in range(trials):
        rc = plan_robot_contacts(scenario, path_, motions, surface_discretization=d)
        nodes.append(rc.counts.nodes)
        path.append(rc.counts.path_nodes)
        times.append(rc.time_s)
        programs.append(rc.counts.programs_solved)
        clar.append(rc.counts.clarabel_time_s)
    res = plan(
        scenario, seed=seed, poses_per_state=poses, surface_discretization=d, contact_path=cpath
    )
    solver_time = _mean(times)
    n_prog = _mean(programs) or 0
    return {
        "nodes": _mean(nodes),
        "path": _mean(path),
        "time": solver_time,
        "programs": n_prog,
        "per_program": 1e6 * solver_time / n_prog if n_prog else None,
        "clarabel_per_program": 1e6 * _mean(clar) / n_prog if n_prog else None,
        "check": validity(scenario, res),
    }


def table_b(scenario, cpath, poses, discs, cfg, step) -> tuple[int, list[tuple[int, dict]]]:  # noqa: ANN001
    from hierplan.planners import plan

    step(f"{scenario.name}: the pose path of a plan with {poses} poses per state")
    base = plan(scenario, seed=cfg.seed, poses_per_state=poses, contact_path=cpath)
    if not base:
        return 0, [(d, _empty_b(f"{base.status.value} ({base.stage})")) for d in discs]
    op = base.object_pose
    cells = [(scenario, cpath, op.path, op.motions, poses, d, cfg.trials, cfg.seed) for d in discs]
    rows = run_cells(
        cfg.executor,
        cell_b,
        cells,
        step,
        lambda c: f"{scenario.name}: RCG, discretization {c[5]}, {cfg.trials} trial(s), whole plan",
    )
    return len(op.path), list(zip(discs, rows, strict=True))


def _empty_b(check: str) -> dict:
    return {
        "nodes": None,
        "path": None,
        "time": None,
        "programs": None,
        "per_program": None,
        "clarabel_per_program": None,
        "check": check,
    }


def cell_2(cell: tuple) -> dict:
    """One cell of Table II: the hierarchical and the combined planner on the same path."""
    from hierplan.planners import plan

    scenario, cpath, k, d, seed, cap_s = cell
    h = plan(scenario, seed=seed, poses_per_state=k, surface_discretization=d, contact_path=cpath)
    hs = h.stats
    c = plan(
        scenario,
        planner="combined",
        seed=seed,
        poses_per_state=k,
        surface_discretization=d,
        time_limit_s=cap_s,
        contact_path=cpath,
    )
    cs = c.stats.extra["combined"]
    return {
        "hier_nodes": hs.object_pose.nodes + hs.robot_contact.nodes if h else None,
        "hier_time": hs.object_pose.time_s + hs.robot_contact.time_s if h else None,
        "comb_nodes": cs["nodes"] if c else None,
        "comb_time": cs["time_s"] if c else None,
        "check": f"{validity(scenario, h)}, {validity(scenario, c)}",
    }


def table_2(scenario, cpath, poses_grid, discs, cfg, step) -> dict[tuple[int, int], dict]:  # noqa: ANN001
    keys = [(k, d) for k in poses_grid for d in discs]
    cells = [(scenario, cpath, k, d, cfg.seed, cfg.combined_cap_s) for k, d in keys]
    rows = run_cells(
        cfg.executor,
        cell_2,
        cells,
        step,
        lambda c: (
            f"{scenario.name}: Table II, {c[2]} poses, discretization {c[3]}, "
            "hierarchical and combined"
        ),
    )
    return dict(zip(keys, rows, strict=True))


def fingers_rows(scenario, d3: int, d4: int, caps: tuple[float, float], step) -> list[list[Any]]:  # noqa: ANN001
    """The speed targets of more fingers (issue's item 2) on ``scenario`` (the tumble) at its
    own settings: three fingers at discretisation ``d3`` within 3x the robot-contact stage of
    two fingers at ``d3`` in the same run, and a whole plan with four fingers at ``d4`` within
    5 s. ``caps`` are the time limits of the three- and four-finger plans; a plan not made
    within its cap is a ``None`` (``*``) figure and its row says why."""
    from dataclasses import replace

    from hierplan.planners import plan

    def run(fingers: int, d: int, cap: float | None):  # noqa: ANN202
        step(f"{scenario.name}: {fingers} fingers, discretization {d}")
        sc = replace(scenario, robot=replace(scenario.robot, fingers=fingers))
        return plan(sc, surface_discretization=d, time_limit_s=cap)

    def why(res, cap: float) -> str:  # noqa: ANN001
        if res:
            return ""
        if res.status.value == "timeout":
            return f"; no plan within the cap of {cap:g} s"
        return f"; {res.status.value} ({res.stage})"

    two = run(2, d3, None)
    three = run(3, d3, caps[0])
    four = run(4, d4, caps[1])
    t2 = two.stats.robot_contact.time_s if two else None
    name = scenario.name
    return [
        [
            f"{name} robot-contact stage, 3 fingers, discretization {d3} (target: 3x the "
            f"2-finger stage in the same run, {t2:.2f} s){why(three, caps[0])}"
            if t2 is not None
            else f"{name} robot-contact stage, 3 fingers, discretization {d3} (no 2-finger "
            f"plan{why(two, 0.0)})",
            3.0 * t2 if t2 is not None else None,
            three.stats.robot_contact.time_s if three else None,
            "-",
        ],
        [
            f"{name} whole plan, 4 fingers, discretization {d4}{why(four, caps[1])}",
            5.0,
            four.stats.total_time_s if four else None,
            "-",
        ],
    ]


PLAN_LIBRARIES = ("numpy", "yaml", "pymunk", "networkx", "clarabel", "pydrake.solvers")
"""The libraries a plan cannot do without (scenario files, collision, graphs, the force and
geometric programs): the floor of ``hierplan plan``'s time outside its stages."""


def process_row(path, runs: int, step) -> list[Any]:  # noqa: ANN001
    """The speed target of the whole command (issue's item 3): ``hierplan plan PATH --out DIR
    --quiet`` run ``runs`` times as a new process of this Python, each timed from start to exit
    (wall clock), against 1.25x the stages' total its plan file reports (``stats.total_time_s``);
    medians of the runs. The process imports the same ``hierplan`` package as this one, with
    Python's bytecode cache as an installed package has it (in a temporary folder, written by
    one untimed run before the timed ones, whatever ``PYTHONDONTWRITEBYTECODE`` says here:
    without it every run compiles the package's modules again). The row also states the floor
    measured in the same run: a process that only imports :data:`PLAN_LIBRARIES` (median of
    ``runs``)."""
    import json
    import os
    import subprocess
    import sys
    import tempfile
    import time
    from pathlib import Path

    import hierplan

    root = str(Path(hierplan.__file__).resolve().parents[1])
    walls, stages, floor = [], [], []
    imports = [sys.executable, "-c", "import " + ", ".join(PLAN_LIBRARIES)]
    with tempfile.TemporaryDirectory() as cache:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        env["PYTHONPYCACHEPREFIX"] = cache
        for i in range(runs + 1):
            what = "untimed first run" if i == 0 else f"run {i} of {runs}"
            step(f"{Path(path).stem}: 'hierplan plan' as a process and its imports alone, {what}")
            with tempfile.TemporaryDirectory() as out:
                cmd = [sys.executable, "-m", "hierplan", "plan", str(path), "--out", out, "--quiet"]
                t0 = time.perf_counter()
                done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
                wall = time.perf_counter() - t0
                if done.returncode != 0:
                    raise RuntimeError(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr}")
                data = json.loads((Path(out) / "plan.json").read_text(encoding="utf-8"))
            t0 = time.perf_counter()  # the floor, right after (runs alternate: same load)
            subprocess.run(imports, env=env, capture_output=True, check=True)
            if i:
                walls.append(wall)
                stages.append(float(data["stats"]["total_time_s"]))
                floor.append(time.perf_counter() - t0)
    stage = statistics.median(stages)
    return [
        f"`hierplan plan {Path(path).name} --quiet` as a process, median of {runs} (target: "
        f"1.25x its stages' total, median {stage:.2f} s; importing its libraries alone takes "
        f"{statistics.median(floor):.2f} s)",
        1.25 * stage,
        statistics.median(walls),
        "-",
    ]


def speed_targets(cells, measured, shelf, shelf_path, step) -> list[list[Any]]:  # noqa: ANN001
    """The speed targets measured by the tables run (``cells`` of Table II, ``measured`` of
    the others; rows of a table not run are left out) and the shelf planner on its fixed
    path."""
    from hierplan.planners import plan

    rows = []
    for (k, d), target, paper in (((5, 12), 1.3, 129.0), ((10, 40), 4.2, 424.0)):
        if (k, d) in cells:
            rows.append(
                [
                    f"tumble hierarchical OPG + RCG, {k} poses / {d} (Table II cell)",
                    target,
                    cells[(k, d)]["hier_time"],
                    paper,
                ]
            )
    comb = [c["comb_time"] for c in cells.values()]
    if comb:
        worst = None if any(t is None for t in comb) else max(comb)
        rows.append(["tumble combined, slowest Table II cell", 60.0, worst, "3 cells > 3 h"])
    tumble_b = measured.get("tumble_b", {})
    if tumble_b:
        d = max(tumble_b)
        per, clar = tumble_b[d]["per_program"], tumble_b[d]["clarabel_per_program"]
        if per is not None and clar is not None:
            rows.append(
                [
                    f"tumble RCG time per program, discretization {d} (Table Ib; target: 2x "
                    "Clarabel's own time per program in the same run)",
                    2e-6 * clar,
                    1e-6 * per,
                    "-",
                ]
            )
    a = measured.get("shelf_a", {}).get(10, {}).get("time")
    b = measured.get("shelf_b", {}).get(40, {}).get("time")
    if a is not None and b is not None:
        rows.append(["shelf Table IIIa (10 poses) + IIIb (40), single runs", 0.5, a + b, 32.6])
    step("shelf: 10 poses per state, discretization 40")
    res = plan(shelf, poses_per_state=10, surface_discretization=40, contact_path=shelf_path)
    t = res.stats.object_pose.time_s + res.stats.robot_contact.time_s if res else None
    rows.append(
        [
            "shelf planner on the fixed path, 10 poses / 40, pose-path backtracking included",
            0.5,
            t,
            32.6,
        ]
    )
    return rows
