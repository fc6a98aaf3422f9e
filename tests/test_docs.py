"""The documentation stays true: every module is on the architecture page, every scenario key
in the format reference."""

from __future__ import annotations

import dataclasses
import re

import pytest
from conftest import REPO

from hierplan import scenario as sc

ARCHITECTURE = (REPO / "docs" / "architecture.md").read_text()
SCENARIOS = (REPO / "docs" / "scenarios.md").read_text()
MODULES = sorted(
    p.relative_to(REPO).as_posix()
    for p in (REPO / "hierplan").rglob("*.py")
    if p.name != "__init__.py"
)


@pytest.mark.parametrize("module", MODULES)
def test_architecture_lists_every_module(module):
    parent = module.rsplit("/", 1)[0] + "/"
    # A module is listed by its path, or by its name inside its package's row.
    listed = f"`{module}`" in ARCHITECTURE or (
        parent != "hierplan/"
        and f"`{parent}`" in ARCHITECTURE
        and f"`{module.rsplit('/', 1)[1]}`" in ARCHITECTURE
    )
    assert listed, f"docs/architecture.md does not mention {module}"


def documented_keys() -> set[str]:
    """Keys in the first column of the tables of docs/scenarios.md."""
    return set(re.findall(r"^\| `([a-z_]+)` \|", SCENARIOS, re.M))


@pytest.mark.parametrize(
    "key",
    sorted(
        {*sc._TOP_KEYS, *sc._OBJECT_KEYS, *sc._OBSTACLE_KEYS, *sc._ROBOT_KEYS}
        | {f.name for f in dataclasses.fields(sc.PlannerParams)}
        | set(sc.MARGIN_RANGES)
    ),
)
def test_scenario_reference_documents_every_key(key):
    assert key in documented_keys(), f"docs/scenarios.md has no row for {key!r}"


def test_documented_planner_defaults_match_the_code():
    rows = dict(re.findall(r"^\| `([a-z_]+)` \| [a-z]+ \| `([^`]+)` \|", SCENARIOS, re.M))
    margin = sc.Margins()
    for f in [*dataclasses.fields(sc.PlannerParams), *dataclasses.fields(sc.Margins)]:
        if f.name == "margin":
            assert rows[f.name] == "{}"  # its fields are rows of their own
            continue
        default = f.default if f.name not in sc.MARGIN_RANGES else getattr(margin, f.name)
        shown = rows[f.name]
        if isinstance(default, bool):
            assert shown == str(default).lower()
        else:
            assert float(shown) == pytest.approx(float(default)), f.name
