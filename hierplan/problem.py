"""The planning problem a scenario poses: are its start and goal poses valid?

Paper IV: "initial and goal object poses at which the object is statically stable without any
robot contacts". A pose is valid when the object penetrates no obstacle deeper than the
scenario's ``contact_tolerance`` and the environment contacts detected there can hold it against
gravity alone (the eq. 1-2 force program without fingers,
:func:`hierplan.programs.force_feasibility.is_statically_stable`).

This sits above the programs layer, so the scenario format (:mod:`hierplan.scenario`) needs no
solver. :func:`load_scenario` reads a file and checks both (what ``hierplan validate`` and
:func:`hierplan.load_scenario` do).
"""

from __future__ import annotations

from pathlib import Path

from hierplan.scenario import (
    Problem,
    Scenario,
    ScenarioError,
    parse_scenario,
    read_scenario,
    read_scenario_text,
)

__all__ = [
    "check_start_goal",
    "load_scenario",
    "loads_scenario",
    "parse_problem",
    "start_goal_problems",
]


def start_goal_problems(scenario: Scenario) -> list[Problem]:
    """What is wrong with the start and goal poses: penetration, or no static stability
    without fingers (an empty list when both are valid).

    Stability is a force-balance QP on the environment contacts detected at the pose
    (:func:`hierplan.programs.force_feasibility.is_statically_stable`).
    """
    from hierplan.collision import CollisionWorld
    from hierplan.contact_detection import detect_contact_state
    from hierplan.contacts import state_to_str
    from hierplan.programs.force_feasibility import is_statically_stable

    world = CollisionWorld.from_scenario(scenario)
    tol = scenario.planner.contact_tolerance
    problems = []
    for key, X in (("start", scenario.X_WO_start), ("goal", scenario.X_WO_goal)):
        depth = world.penetration_depth(X)
        if depth > tol:
            hits = ", ".join(p.obstacle for p in world.penetrations(X) if p.depth > tol)
            problems.append(
                Problem(scenario.source, key, f"the object penetrates {hits} by {depth:.4g} m")
            )
            continue
        state = detect_contact_state(scenario, X)
        if not is_statically_stable(scenario, X, state):
            problems.append(
                Problem(
                    scenario.source,
                    key,
                    "the object is not statically stable here without robot contacts "
                    f"(contacts: {state_to_str(state)})",
                )
            )
    return problems


def check_start_goal(scenario: Scenario) -> Scenario:
    """``scenario`` itself when its start and goal are valid.

    Raises:
        ScenarioError: listing :func:`start_goal_problems`.
    """
    problems = start_goal_problems(scenario)
    if problems:
        raise ScenarioError(problems)
    return scenario


def load_scenario(path: str | Path, check_physics: bool = True) -> Scenario:
    """Reads and validates a scenario file: its format and fields, then (unless
    ``check_physics`` is false) its start and goal poses.

    Raises:
        ScenarioError: for an unreadable file, YAML syntax errors (with the line), every
            field-level problem, and invalid start or goal poses.
    """
    scenario = read_scenario(path)
    return check_start_goal(scenario) if check_physics else scenario


def loads_scenario(text: str, file: str = "<string>", check_physics: bool = True) -> Scenario:
    """:func:`load_scenario` for YAML text (``file`` names it in messages)."""
    scenario = read_scenario_text(text, file)
    return check_start_goal(scenario) if check_physics else scenario


def parse_problem(data: object, file: str = "<string>", check_physics: bool = True) -> Scenario:
    """:func:`load_scenario` for a parsed YAML document (mappings, lists, scalars)."""
    scenario = parse_scenario(data, file)
    return check_start_goal(scenario) if check_physics else scenario
