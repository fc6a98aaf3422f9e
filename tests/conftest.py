"""Shared fixtures and the hypothesis profile of the test suite.

Hypothesis runs derandomized (the same examples on every run and machine) with no example
database, so a failure reproduces from the test alone.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from hierplan.problem import load_scenario
from hierplan.scenario import Scenario

settings.register_profile(
    "hierplan",
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=100,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("hierplan")

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
BROKEN = REPO / "tests" / "scenarios" / "broken"


@pytest.fixture(scope="session")
def repo() -> Path:
    """The top of the checkout."""
    return REPO


@pytest.fixture(scope="session")
def tumble() -> Scenario:
    """The paper's Fig. 9 scenario, geometry only (no static-stability QP at load)."""
    return load_scenario(MODELS / "tumble.yaml", check_physics=False)


@pytest.fixture(scope="session")
def shelf() -> Scenario:
    """The paper's Fig. 10 scenario, geometry only (no static-stability QP at load)."""
    return load_scenario(MODELS / "shelf.yaml", check_physics=False)


@pytest.fixture
def drake_solves(monkeypatch) -> list:
    """A list that gets one entry per Drake solve of a force layout (the fast path's deferred
    solve, :meth:`~hierplan.programs.force_feasibility.layout.Layout.solve`) while the test
    runs."""
    from hierplan.programs.force_feasibility.layout import Layout

    calls: list = []
    drake_solve = Layout.solve

    def counted(self, contacts):  # noqa: ANN001, ANN202
        calls.append(1)
        return drake_solve(self, contacts)

    monkeypatch.setattr(Layout, "solve", counted)
    return calls
