"""The planning problem a scenario poses: are its start and goal poses valid?

Paper IV: "initial and goal object poses at which the object is statically stable without any
robot contacts". A pose is valid when the object penetrates no obstacle deeper than the
scenario's ``contact_tolerance`` and the environment contacts detected there can hold it against
gravity alone (the eq. 1-2 force program without fingers,
:func:`hierplan.programs.force_feasibility.is_statically_stable`).

A pose typed by hand touches only to the digits given: a box on a shelf at ``y = 0.3501`` floats
0.1 mm above it, at ``0.3499`` it sinks 0.1 mm in. Within the contact tolerance that is touching,
and the planner needs touching exactly (its start and goal must *realise* their contact states,
:func:`hierplan.programs.geometric_validity.realizes`). So a pose that touches within the
tolerance but not exactly (a gap above :data:`EXACT_GAP` at a contact, or a penetration deeper
than :data:`~hierplan.collision.PENETRATION_TOLERANCE`) is *projected*: moved to the nearest pose,
in the pose metric of the geometric-validity program, at which exactly the contact state
detected at the typed pose touches (:func:`~hierplan.contact_detection.project_onto_contacts`;
if that pose touches something else or penetrates, the program itself, solved with IPOPT, which
keeps every other feature clear by a margin). It is then checked there. A pose that touches
exactly is kept bit for bit. The scenario records the typed poses in
:attr:`~hierplan.scenario.Scenario.projections`.

This sits above the programs layer, so the scenario format (:mod:`hierplan.scenario`) needs no
solver; the programs are imported only when a pose must be projected or checked.
:func:`load_scenario` reads a file and checks both poses (what ``hierplan validate`` and
:func:`hierplan.load_scenario` do).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from hierplan.collision import PENETRATION_TOLERANCE, CollisionWorld
from hierplan.contact_detection import (
    contact_residuals,
    detect_contact_state,
    project_onto_contacts,
)
from hierplan.contacts import ContactState, state_to_str
from hierplan.geometry import Pose, wrap_angle
from hierplan.scenario import (
    PoseProjection,
    Problem,
    Scenario,
    ScenarioError,
    parse_scenario,
    read_scenario,
    read_scenario_text,
)

__all__ = [
    "EXACT_GAP",
    "PROJECTION_REACH",
    "check_start_goal",
    "describe_projection",
    "load_scenario",
    "loads_scenario",
    "parse_problem",
    "project_start_goal",
    "start_goal_problems",
]

EXACT_GAP = 1e-9
"""Largest gap (m) at a contact of a start or goal pose that counts as touching exactly."""

PROJECTION_REACH = 3.0
"""A projection may move a pose at most this many contact tolerances (in the pose metric)."""

_KEYS = ("start", "goal")


def _pose_distance(scenario: Scenario, A: Pose, B: Pose) -> float:
    """``sqrt(dx^2 + dy^2 + (r dtheta)^2)``, the pose metric of the validity program."""
    r = scenario.object.polygon.radius
    d = np.asarray(A, dtype=float) - np.asarray(B, dtype=float)
    return float(math.sqrt(d[0] ** 2 + d[1] ** 2 + (r * d[2]) ** 2))


def _touches_exactly(
    scenario: Scenario, world: CollisionWorld, X: Pose, state: ContactState
) -> bool:
    """Penetration within the collision tolerance and no gap above :data:`EXACT_GAP`."""
    if world.penetration_depth(X) > PENETRATION_TOLERANCE:
        return False
    _, _, gaps = contact_residuals(scenario, X, state)
    return bool(np.max(gaps, initial=-math.inf) <= EXACT_GAP)


def _projection(
    scenario: Scenario, world: CollisionWorld, X: Pose, state: ContactState
) -> Pose | None:
    """The nearest pose realising exactly ``state``: the contact projection, else the
    geometric-validity program (IPOPT) started at ``X`` and pulled towards it."""
    from hierplan.programs.geometric_validity import ValidityChecker, realizes

    Y = project_onto_contacts(scenario, X, state)
    if Y is not None and realizes(scenario, world, state, Y):
        return Y
    Y = ValidityChecker(scenario, world).solve_from(state, np.asarray(X, dtype=float))
    if Y is None:
        return None
    Y[2] = X[2] + float(wrap_angle(Y[2] - X[2]))  # the turn nearest the typed angle
    return Y if realizes(scenario, world, state, Y) else None


def _settle(
    scenario: Scenario, world: CollisionWorld, key: str
) -> tuple[Pose, ContactState, str | None]:
    """The pose ``key`` is taken at (projected if need be), its contact state, and what is
    wrong with it short of static stability (``None`` if nothing)."""
    X = np.array(getattr(scenario, key), dtype=float)
    tol = scenario.planner.contact_tolerance
    depth = world.penetration_depth(X)
    if depth > tol:
        hits = ", ".join(p.obstacle for p in world.penetrations(X) if p.depth > tol)
        return X, frozenset(), f"the object penetrates {hits} by {depth:.4g} m"
    state = detect_contact_state(scenario, X)
    if not state or _touches_exactly(scenario, world, X, state):
        return X, state, None
    Y = _projection(scenario, world, X, state)
    where = f"the object touches {state_to_str(state)} within the contact tolerance"
    if Y is None:
        why = "no pose near it touches exactly these contacts and nothing else"
        return X, state, f"{where}, but cannot be projected onto them: {why}"
    moved = _pose_distance(scenario, X, Y)
    if moved > PROJECTION_REACH * tol:
        why = f"the nearest pose realising exactly these contacts is {moved * 1e3:.3g} mm away"
        return X, state, f"{where}, but {why} (more than {PROJECTION_REACH:g} tolerances)"
    return Y, state, None


def _checked(scenario: Scenario, stability: bool) -> tuple[Scenario, list[Problem]]:
    """The scenario with its start and goal projected where they can be, and the problems of
    both poses (static stability only if ``stability``)."""
    world = CollisionWorld.from_scenario(scenario)
    records = {p.field: p for p in scenario.projections}
    moved: dict[str, tuple[float, float, float]] = {}
    problems: list[Problem] = []
    for key in _KEYS:
        X, state, problem = _settle(scenario, world, key)
        if problem is not None:
            problems.append(Problem(scenario.source, key, problem))
            continue
        typed = getattr(scenario, key)
        if not np.array_equal(X, typed):
            moved[key] = (float(X[0]), float(X[1]), float(X[2]))
            records[key] = PoseProjection(key, typed, _pose_distance(scenario, typed, X))
        if stability:
            from hierplan.programs.force_feasibility import is_statically_stable

            if not is_statically_stable(scenario, X, state):
                problems.append(
                    Problem(
                        scenario.source,
                        key,
                        "the object is not statically stable here without robot contacts "
                        f"(contacts: {state_to_str(state)})",
                    )
                )
    if moved:
        kept = tuple(records[k] for k in _KEYS if k in records)
        scenario = replace(scenario, **moved, projections=kept)
    return scenario, problems


def start_goal_problems(scenario: Scenario) -> list[Problem]:
    """What is wrong with the start and goal poses: penetration, a pose that cannot be projected
    onto its contacts, or no static stability without fingers at the (projected) pose (an empty
    list when both are valid).

    Stability is a force-balance QP on the environment contacts detected at the pose
    (:func:`hierplan.programs.force_feasibility.is_statically_stable`).
    """
    return _checked(scenario, stability=True)[1]


def project_start_goal(scenario: Scenario) -> Scenario:
    """``scenario`` with its start and goal projected onto their contacts where they touch
    within the contact tolerance but not exactly; a pose that cannot be projected is left as
    typed (:func:`check_start_goal` reports it). What ``hierplan check`` compares plans with."""
    return _checked(scenario, stability=False)[0]


def check_start_goal(scenario: Scenario) -> Scenario:
    """``scenario`` with its start and goal projected onto their contacts (itself when both
    touch exactly or touch nothing), when both are valid.

    Raises:
        ScenarioError: listing :func:`start_goal_problems`.
    """
    checked, problems = _checked(scenario, stability=True)
    if problems:
        raise ScenarioError(problems)
    return checked


def describe_projection(scenario: Scenario, projection: PoseProjection) -> str:
    """One line on a projected pose, e.g. ``start projected by 0.1 mm onto its contacts {(shelf,
    e0, e2)}: typed [0.0, 0.3501, 0.0], now [0.0, 0.35, 0.0]``."""
    X = getattr(scenario, projection.field)
    state = state_to_str(detect_contact_state(scenario, np.asarray(X, dtype=float)))
    now = [round(float(v), 12) + 0.0 for v in X]  # + 0.0: no -0.0
    return (
        f"{projection.field} projected by {projection.distance * 1e3:.2g} mm onto its contacts "
        f"{state}: typed {list(projection.typed)}, now {now}"
    )


def _physics(scenario: Scenario, check_physics: bool) -> Scenario:
    return check_start_goal(scenario) if check_physics else scenario


def load_scenario(path: str | Path, check_physics: bool = True) -> Scenario:
    """Reads and validates a scenario file: its format and fields, then (unless
    ``check_physics`` is false) its start and goal poses, projected onto their contacts when
    they touch within the contact tolerance but not exactly (see the module's text).

    Raises:
        ScenarioError: for an unreadable file, YAML syntax errors (with the line), every
            field-level problem, and invalid start or goal poses.
    """
    return _physics(read_scenario(path), check_physics)


def loads_scenario(text: str, file: str = "<string>", check_physics: bool = True) -> Scenario:
    """:func:`load_scenario` for YAML text (``file`` names it in messages)."""
    return _physics(read_scenario_text(text, file), check_physics)


def parse_problem(data: object, file: str = "<string>", check_physics: bool = True) -> Scenario:
    """:func:`load_scenario` for a parsed YAML document (mappings, lists, scalars)."""
    return _physics(parse_scenario(data, file), check_physics)
