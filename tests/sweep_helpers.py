"""Shared by the sweep tests: a small config and rows made comparable across runs."""

from __future__ import annotations

from conftest import REPO

from hierplan.sweep.points import TIMING_COLUMNS

PUSH = REPO / "tests" / "scenarios" / "sweep" / "push.yaml"


def write_config(path, seeds=(0, 1, 2), discretizations=(6, 8)):
    """A sweep of the small push scenario: seeds times discretizations, plan and check."""
    path.write_text(
        f"name: push\nscenarios: [{PUSH}]\nseeds: {list(seeds)}\n"
        f"grid: {{surface_discretization: {list(discretizations)}, poses_per_state: 2}}\n"
        "do: [plan, check]\n"
    )
    return path


def comparable(rows):
    """Rows by point id without the columns that differ between runs."""
    return {r["point_id"]: {k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows}
