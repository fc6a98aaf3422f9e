"""The planner's entry point: :func:`plan` picks the hierarchical planner or the combined
baseline, after applying parameter overrides to the scenario."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from hierplan.heap import with_frozen_heap
from hierplan.planners.result import PLANNERS, Backtracking, PlanResult, ProgressCallback
from hierplan.planners.run import with_parameters

if TYPE_CHECKING:
    from hierplan.contacts import ContactState
    from hierplan.scenario import Margins, Scenario


@with_frozen_heap
def plan(
    scenario: Scenario,
    *,
    planner: str = "hierarchical",
    seed: int | None = None,
    poses_per_state: int | None = None,
    surface_discretization: int | None = None,
    time_limit_s: float | None = None,
    progress: ProgressCallback | None = None,
    backtracking: Backtracking | None = None,
    contact_path: Sequence[ContactState] | None = None,
    contact_search: str = "robust",
    margin: Margins | float | str | None = None,
) -> PlanResult:
    """Plans a scenario: the whole planner (paper II, IV), hierarchical or combined.

    Arguments left ``None`` take the scenario's ``planner`` block.

    Args:
        scenario: the problem.
        planner: ``hierarchical`` (:mod:`hierplan.planners.hierarchical`) or ``combined``
            (the baseline of paper V, :mod:`hierplan.planners.combined`).
        seed: seed of every random choice; the same seed gives the same plan.
        poses_per_state: object poses sampled per contact state.
        surface_discretization: robot contact points on the object boundary.
        time_limit_s: wall-clock budget of the whole run (> 0).
        progress: called when a stage starts and when it finishes.
        backtracking: bounds of the backtracking search.
        contact_path: follow only this contact-state path instead of planning object contacts
            (the paper's Tables I-II fix one).
        contact_search: how the object-contact stage ranks contact paths: ``robust``
            (default) or the paper's ``bfs``
            (:func:`~hierplan.planners.object_contact.plan_object_contacts`).
        margin: the robustness margins of the force programs
            (:class:`~hierplan.scenario_types.Margins`, or a number or text as ``--margin``
            takes it, :func:`~hierplan.scenario_types.parse_margins`; ``0``: the paper's
            planner).

    Returns:
        A :class:`~hierplan.planners.result.PlanResult`; its ``to_plan_file()`` gives the plan file.

    Raises:
        ValueError: for an unknown planner or out-of-range parameters.
    """
    from hierplan.planners.object_contact import SEARCHES

    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")
    if contact_search not in SEARCHES:
        raise ValueError(
            f"unknown contact search {contact_search!r}; choose one of {', '.join(SEARCHES)}"
        )
    scenario = with_parameters(
        scenario, seed, poses_per_state, surface_discretization, time_limit_s, margin
    )
    if planner == "combined":
        from hierplan.planners.combined import plan_combined

        return plan_combined(
            scenario,
            contact_path=contact_path,
            progress=progress,
            backtracking=backtracking,
            contact_search=contact_search,
        )
    from hierplan.planners.hierarchical import plan_hierarchical

    return plan_hierarchical(
        scenario,
        contact_path=contact_path,
        progress=progress,
        backtracking=backtracking,
        contact_search=contact_search,
    )
