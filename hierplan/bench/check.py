"""The validator's verdict on each plan the benchmark makes (the *check* columns).

Every plan made (end to end, each Table I/III cell, each Table II cell of both planners) is
re-checked step by step by the independent validator (:mod:`hierplan.validate_plan`).
"""

from __future__ import annotations


def validity(scenario, result) -> str:  # noqa: ANN001
    from hierplan.validate_plan import validate_plan

    if not result:
        return f"{result.status.value} ({result.stage})"
    report = validate_plan(scenario, result.to_plan_file())
    return "valid" if report else f"INVALID ({len(report.violations)})"
