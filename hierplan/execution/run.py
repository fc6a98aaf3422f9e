"""``hierplan simulate``: run a plan file in the plant and write the report and recordings.

Outputs in ``DIR``: ``execution.json`` (:meth:`ExecutionResult.to_dict`), ``execution.html`` (the
simulation), ``plan.html`` (the plan played back), ``keyframes.png`` (key frames of the plan, as
the paper's Figs. 9-10) and ``trajectory.png`` (planned vs executed object trajectory);
``--no-html`` skips the two recordings.
Exit codes: 0 when the object ends within tolerance of the goal, 1 when it does not, 2 for a
malformed scenario or plan file (or a plan for another scenario, or an unsuccessful plan).

Only :func:`add_simulate_arguments` is imported when the command line is parsed; Drake is
imported when the command runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from hierplan.arg_types import int_in


def _time_step(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0 < value <= 0.05:
        raise argparse.ArgumentTypeError(f"must lie in (0, 0.05] seconds, got {text}")
    return value


def add_replan_argument(p: argparse.ArgumentParser) -> None:
    """``--replan [N]``: replan up to N times (3 when N is left out) when the run departs
    from the plan."""
    p.add_argument(
        "--replan",
        type=int_in(0),
        nargs="?",
        const=3,
        default=0,
        metavar="N",
        help="when the object departs from the plan (a contact missed, a pose off the plan, "
        "the goal not reached), let go, plan again from where it comes to rest and go on, up "
        "to N times (default without N: 3)",
    )


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``hierplan simulate``."""
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("plan", type=Path, metavar="PLAN", help="plan file (plan.json)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--meshcat",
        action="store_true",
        help="show the simulation live in Meshcat (prints the URL) at real-time speed",
    )
    p.add_argument("--no-html", action="store_true", help="do not write the HTML recordings")
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="do not write keyframes.png and trajectory.png",
    )
    p.add_argument(
        "--time-step",
        type=_time_step,
        default=None,
        metavar="S",
        help="plant time step in seconds (default: 0.002)",
    )
    p.add_argument(
        "--position-tolerance",
        type=float,
        default=0.01,
        metavar="M",
        help="success radius around the goal position (default: 0.01 m)",
    )
    p.add_argument(
        "--angle-tolerance",
        type=float,
        default=5.0,
        metavar="DEG",
        help="success band around the goal angle (default: 5 degrees)",
    )
    add_replan_argument(p)


@dataclass
class SimulationOutputs:
    """What :func:`simulate_to_dir` produced.

    Attributes:
        result: the execution result.
        files: the files written, by name (``execution.json``, ``execution.html``, ``plan.html``,
            ``keyframes.png``, ``trajectory.png``).
    """

    result: object
    files: dict[str, Path] = field(default_factory=dict)


def simulate_to_dir(
    scenario,  # noqa: ANN001 - hierplan.scenario.Scenario
    plan,  # noqa: ANN001 - hierplan.execution.plan_reader.Plan
    out: Path,
    *,
    html: bool = True,
    figures: bool = True,
    meshcat=None,  # noqa: ANN001 - pydrake.geometry.Meshcat for live viewing
    params=None,  # noqa: ANN001 - hierplan.execution.simulate.SimulationParams
    plant_params=None,  # noqa: ANN001 - hierplan.execution.plant.PlantParams
    controller_params=None,  # noqa: ANN001 - hierplan.execution.controller.ControllerParams
    replan: int = 0,
) -> SimulationOutputs:
    """Simulates ``plan`` and writes ``execution.json``, (``html``) the two recordings and
    (``figures``) ``keyframes.png`` and ``trajectory.png``.

    With ``meshcat`` the simulation is shown live, paced to real time. With ``replan > 0`` a
    departure from the plan is met by planning again, up to ``replan`` times
    (:mod:`hierplan.execution.replanning`).

    Raises:
        PlanFileError: when the plan does not fit the scenario.
    """
    from dataclasses import replace

    from hierplan.execution.simulate import SimulationParams, simulate
    from hierplan.io import write_json_atomic

    params = params or SimulationParams()
    hook = None
    if meshcat is not None:
        from hierplan.viz.meshcat_scene import add_live_view

        hook = add_live_view(meshcat, scenario)
        params = replace(params, realtime_rate=1.0)
    replanner = None
    if replan > 0:
        from hierplan.execution.replanning import PlanAgain

        replanner = PlanAgain.for_plan(scenario, plan, replan, plant_params=plant_params)
    result = simulate(
        scenario,
        plan,
        plant_params=plant_params,
        controller_params=controller_params,
        params=params,
        add_systems=hook,
        replanner=replanner,
    )
    files = {"execution.json": write_json_atomic(Path(out) / "execution.json", result.to_dict())}
    if html:
        from hierplan.viz.recording import record_execution, record_plan

        files["execution.html"] = record_execution(scenario, result, Path(out) / "execution.html")
        files["plan.html"] = record_plan(scenario, plan, Path(out) / "plan.html", controller_params)
    if figures:
        from hierplan.viz.trajectory import write_figures

        files.update(write_figures(scenario, plan, result, out, params=controller_params))
    return SimulationOutputs(result, files)


def plant_params_from(args: argparse.Namespace):  # noqa: ANN201 - PlantParams or None
    """``PlantParams`` with ``--time-step`` applied (``None``: the defaults)."""
    if getattr(args, "time_step", None) is None:
        return None
    from hierplan.execution.plant import PlantParams

    return PlantParams(time_step=args.time_step)


def run_simulate(args: argparse.Namespace) -> int:
    """``hierplan simulate``: see the module doc for outputs and exit codes."""
    from hierplan.execution.plan_reader import read_plan
    from hierplan.execution.simulate import SimulationParams
    from hierplan.plan_file import PlanFileError
    from hierplan.problem import load_scenario

    scenario = load_scenario(args.scenario)
    try:
        plan = read_plan(args.plan)
        if plan.scenario != scenario.name:
            raise PlanFileError(
                str(args.plan),
                [("scenario", f"the plan is for {plan.scenario!r}, not {scenario.name!r}")],
            )
        if plan.status != "success":
            reason = plan.failure["reason"] if plan.failure else ""
            raise PlanFileError(
                str(args.plan), [("status", f"{plan.status}: nothing to simulate ({reason})")]
            )
        meshcat = None
        if args.meshcat:
            from pydrake.geometry import Meshcat

            meshcat = Meshcat()
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
        params = SimulationParams(
            position_tolerance=args.position_tolerance,
            angle_tolerance=math.radians(args.angle_tolerance),
        )
        out = simulate_to_dir(
            scenario,
            plan,
            args.out,
            html=not args.no_html,
            figures=not args.no_figures,
            meshcat=meshcat,
            params=params,
            plant_params=plant_params_from(args),
            replan=args.replan,
        )
    except PlanFileError as exc:
        for f, m in exc.problems:
            print(f"{exc.file}: {f}: {m}" if f else f"{exc.file}: {m}", file=sys.stderr)
        return 2
    print(out.result.summary())
    for path in out.files.values():
        print(path)
    return 0 if out.result.success else 1
