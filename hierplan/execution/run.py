"""``hierplan simulate``: run a plan file in the plant and write the report and recordings.

Outputs in ``DIR``: ``execution.json`` (:meth:`ExecutionResult.to_dict`), ``execution.html`` (the
simulation) and ``plan.html`` (the plan played back); ``--no-html`` skips the two recordings.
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


@dataclass
class SimulationOutputs:
    """What :func:`simulate_to_dir` produced.

    Attributes:
        result: the execution result.
        files: the files written, by name (``execution.json``, ``execution.html``, ``plan.html``).
    """

    result: object
    files: dict[str, Path] = field(default_factory=dict)


def simulate_to_dir(
    scenario,  # noqa: ANN001 - hierplan.scenario.Scenario
    plan,  # noqa: ANN001 - hierplan.execution.plan_reader.Plan
    out: Path,
    *,
    html: bool = True,
    meshcat=None,  # noqa: ANN001 - pydrake.geometry.Meshcat for live viewing
    params=None,  # noqa: ANN001 - hierplan.execution.simulate.SimulationParams
) -> SimulationOutputs:
    """Simulates ``plan`` and writes ``execution.json`` and (``html``) the two recordings.

    With ``meshcat`` the simulation is shown live, paced to real time.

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
    result = simulate(scenario, plan, params=params, add_systems=hook)
    files = {"execution.json": write_json_atomic(Path(out) / "execution.json", result.to_dict())}
    if html:
        from hierplan.viz.recording import record_execution, record_plan

        files["execution.html"] = record_execution(scenario, result, Path(out) / "execution.html")
        files["plan.html"] = record_plan(scenario, plan, Path(out) / "plan.html")
    return SimulationOutputs(result, files)


def run_simulate(args: argparse.Namespace) -> int:
    """``hierplan simulate``: see the module doc for outputs and exit codes."""
    from hierplan.execution.plan_reader import read_plan
    from hierplan.execution.simulate import SimulationParams
    from hierplan.plan import PlanFileError
    from hierplan.scenario import load_scenario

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
            scenario, plan, args.out, html=not args.no_html, meshcat=meshcat, params=params
        )
    except PlanFileError as exc:
        for f, m in exc.problems:
            print(f"{exc.file}: {f}: {m}" if f else f"{exc.file}: {m}", file=sys.stderr)
        return 2
    print(out.result.summary())
    for path in out.files.values():
        print(path)
    return 0 if out.result.success else 1
