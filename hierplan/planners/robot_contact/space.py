"""The robot contact space of one pose for two fingers (paper Fig. 2).

Each pair ``(c1, c2)`` of contacts (a point or *none*) is classified as in the figure: held by
one hand, by one hand with the other free to touch anywhere accessible, by both hands only,
geometrically inaccessible, or not stabilisable (eqs. 1-2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from hierplan.contacts import ContactState
from hierplan.geometry import Pose
from hierplan.planners.robot_contact.accessibility import FINGER_RADIUS
from hierplan.planners.robot_contact.discretization import RobotContactPoint, robot_contact_points
from hierplan.planners.robot_contact.feasibility import Budget, Context
from hierplan.programs.force_feasibility import ForceFeasibilitySolver

if TYPE_CHECKING:
    from hierplan.scenario import Scenario

CellClass = Literal["one_hand", "other_hand_free", "two_hands", "inaccessible", "unstable"]


@dataclass(frozen=True)
class RobotContactSpace:
    """The robot contact space of one pose for two fingers (paper Fig. 2).

    Attributes:
        points: the robot contact points.
        cells: ``cells[a][b]`` classifies ``(c1, c2)`` with index 0 meaning ``none`` and
            ``k + 1`` point ``k``: ``one_hand`` (stabilisable with at most one finger placed),
            ``other_hand_free`` (two fingers, one of them alone suffices), ``two_hands``
            (stabilisable only with both), ``inaccessible`` (a point not accessible, or both
            fingers on one point), ``unstable`` (accessible, not stabilisable).
        programs_solved: programs solved to classify the space.
    """

    points: tuple[RobotContactPoint, ...]
    cells: tuple[tuple[CellClass, ...], ...]
    programs_solved: int


def robot_contact_space(
    scenario: Scenario,
    X_WO: Pose,
    state: ContactState,
    surface_discretization: int | None = None,
    finger_radius: float = FINGER_RADIUS,
    solver: ForceFeasibilitySolver | None = None,
) -> RobotContactSpace:
    """Classifies every ``(c1, c2)`` of one pose as in paper Fig. 2 (two fingers)."""
    n_c = surface_discretization or scenario.planner.surface_discretization
    points = robot_contact_points(scenario.object.polygon, n_c)
    solver = solver or ForceFeasibilitySolver()
    before = solver.programs_solved
    ctx = Context(scenario, points, finger_radius, solver, Budget(None))
    pd = ctx.pose_data(0, X_WO, state)
    ctx.classify(pd, 2)
    choices: list[int | None] = [None, *range(n_c)]
    rows = []
    for a in choices:
        row: list[CellClass] = []
        for b in choices:
            used = [p for p in (a, b) if p is not None]
            if len(set(used)) != len(used) or not all(pd.accessible[p] for p in used):
                row.append("inaccessible")
                continue
            fs = tuple(sorted(used))
            if not pd.stable[fs]:
                row.append("unstable")
            elif len(fs) <= 1:
                row.append("one_hand")
            elif pd.stable[(fs[0],)] or pd.stable[(fs[1],)]:
                row.append("other_hand_free")
            else:
                row.append("two_hands")
        rows.append(tuple(row))
    return RobotContactSpace(points, tuple(rows), solver.programs_solved - before)
