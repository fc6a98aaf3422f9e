"""Scenario loading and validation: the broken-scenario corpus, the paper's models, fuzzing.

Every ``tests/scenarios/broken/NAME.yaml`` sits beside ``NAME.error``: one regular expression a
line, one line for each problem the loader must report (in any order), no more and no fewer.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import BROKEN, MODELS
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.contact_detection import detect_contact_state
from hierplan.contacts import PrincipalContact, state_to_str
from hierplan.geometry import Feature
from hierplan.problem import load_scenario, loads_scenario, parse_problem
from hierplan.scenario import PlannerParams, Problem, Scenario, ScenarioError

CASES = sorted(p.stem for p in BROKEN.glob("*.yaml"))
TOP_LEVEL_FAULTS = {"not_a_mapping", "empty_file"}  # nothing narrower than the file to name


def expected_patterns(name: str) -> list[str]:
    return [ln for ln in (BROKEN / f"{name}.error").read_text().splitlines() if ln.strip()]


def problems_of(path: Path, **kw) -> list[Problem]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kw)
    return info.value.problems


def test_corpus_is_complete():
    assert len(CASES) >= 24
    errors = sorted(p.stem for p in BROKEN.glob("*.error"))
    assert errors == CASES, "every NAME.yaml needs a NAME.error and vice versa"


@pytest.mark.parametrize("name", CASES)
def test_broken_scenario_reports_its_problems(name):
    path = BROKEN / f"{name}.yaml"
    problems = problems_of(path)
    lines = [str(p) for p in problems]
    patterns = expected_patterns(name)
    assert len(lines) == len(patterns), "\n".join(lines)
    unmatched = list(lines)
    for pat in patterns:
        hit = next((ln for ln in unmatched if re.search(pat, ln)), None)
        assert hit is not None, f"no problem matches {pat!r} in:\n" + "\n".join(lines)
        unmatched.remove(hit)
    for p in problems:
        assert p.file == str(path)
        assert str(p).startswith(f"{path}: ")
        assert "\n" not in str(p) and "Traceback" not in str(p)
        assert p.field or name in TOP_LEVEL_FAULTS, f"{p} names no field"
    # The exception text is the problems, one per line.
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value).splitlines() == lines


def test_physics_faults_need_the_physics_check():
    # Without the collision and stability checks these files are well-formed.
    for name in ("start_penetrating", "goal_on_corner", "goal_floating", "start_in_a_tight_slot"):
        s = load_scenario(BROKEN / f"{name}.yaml", check_physics=False)
        assert isinstance(s, Scenario) and s.name == "corpus"


def test_goal_on_corner_touches_the_table_at_one_vertex_only():
    # The known answer behind goal_on_corner.error: one vertex-edge contact, the centre of mass
    # 0.06 m beside it, so gravity has a moment no single contact can balance.
    s = load_scenario(BROKEN / "goal_on_corner.yaml", check_physics=False)
    state = detect_contact_state(s, s.X_WO_goal)
    assert state == {PrincipalContact("table", Feature("v", 0), Feature("e", 2))}
    p_W = s.object.polygon.at(s.X_WO_goal)[0]
    assert abs(p_W[1]) < 1e-6 and abs(p_W[0] - s.goal[0]) > 0.02


def test_missing_and_unreadable_files(tmp_path):
    (p,) = problems_of(tmp_path / "nope.yaml")
    assert str(p) == f"{tmp_path / 'nope.yaml'}: no such file"
    (p,) = problems_of(tmp_path)
    assert "cannot read the file" in str(p)
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: caf\xe9\n")
    (p,) = problems_of(bad)
    assert "cannot read the file" in str(p)


# --------------------------------------------------------------------- the paper's models


@pytest.mark.parametrize("name", ["tumble", "shelf"])
def test_paper_models_are_valid_with_physics(name):
    s = load_scenario(MODELS / f"{name}.yaml")
    assert s.name == name and s.source == str(MODELS / f"{name}.yaml")


def box_size(poly) -> tuple[float, float]:
    v = poly.vertices
    return float(np.ptp(v[:, 0])), float(np.ptp(v[:, 1]))


def test_tumble_dimensions_follow_the_paper_figure(tumble):
    w, h = box_size(tumble.object.polygon)
    bw, bh = box_size(tumble.obstacle("block").polygon)
    assert (w, h) == pytest.approx((0.16, 0.20))
    assert w / h == pytest.approx(0.8)
    assert bw / w == pytest.approx(0.625) and bh / h == pytest.approx(0.2)
    gap = tumble.obstacle("block").polygon.vertices[:, 0].min() - (tumble.start[0] + w / 2)
    assert gap == pytest.approx(0.125) and gap / w == pytest.approx(0.78, abs=0.01)
    # Start standing on e0; goal on its side (e1 down) beyond the block, turned by -90 degrees.
    assert state_to_str(detect_contact_state(tumble, tumble.X_WO_start)) == "{(table, e0, e2)}"
    assert state_to_str(detect_contact_state(tumble, tumble.X_WO_goal)) == "{(table, e1, e2)}"
    assert tumble.goal[2] == pytest.approx(-math.pi / 2)
    assert tumble.goal[0] - h / 2 > tumble.obstacle("block").polygon.vertices[:, 0].max()
    assert tumble.planner.prehensile is False


def test_shelf_dimensions_follow_the_paper_figure(shelf):
    w, h = box_size(shelf.object.polygon)
    assert (w, h) == pytest.approx((0.25, 0.10)) and w / h == pytest.approx(2.5)
    top = shelf.object.polygon.at(shelf.X_WO_start)[:, 1].max()
    left = shelf.object.polygon.at(shelf.X_WO_start)[:, 0].min()
    upper = shelf.obstacle("upper").polygon.vertices
    covered = (upper[:, 0].max() - left) / w
    assert covered == pytest.approx(0.29)
    assert upper[:, 1].min() - top == pytest.approx(0.005)  # the gap above the box
    assert shelf.friction["shelf"] < shelf.robot.friction
    start = detect_contact_state(shelf, shelf.X_WO_start)
    assert {pc.obstacle for pc in start} == {"shelf", "wall"}  # against the back wall
    assert state_to_str(detect_contact_state(shelf, shelf.X_WO_goal)) == "{(table, e0, e2)}"


# ------------------------------------------------------------------------ format details

MINIMAL = """
name: minimal
object: {vertices: [[-1, -1], [1, -1], [1, 1], [-1, 1]], mass: 2}
obstacles: [{name: floor, vertices: [[-5, -2], [5, -2], [5, -1], [-5, -1]], friction: 0.5}]
robot: {fingers: 2, friction: 0.8, max_force: 20}
start: [0, 0, 0]
goal: [2, 0, 0]
"""


def test_optional_keys_take_their_documented_defaults():
    s = loads_scenario(MINIMAL)
    assert s.planner == PlannerParams()
    assert (s.description, s.gravity, s.seeds, s.source) == ("", 9.81, (), "<string>")
    assert s.planner.contact_tolerance == 1e-3 and s.planner.prehensile is True
    assert isinstance(s.robot.fingers, int) and isinstance(s.object.mass, float)


def test_exponent_notation_is_a_number():
    # YAML 1.1 (PyYAML) reads 1e-3 as a string; scenario files accept it as a number.
    s = loads_scenario(MINIMAL + "planner: {contact_tolerance: 5e-4, time_limit_s: 1E+2}\n")
    assert s.planner.contact_tolerance == 5e-4 and s.planner.time_limit_s == 100.0
    assert loads_scenario(MINIMAL + "gravity: 98.1e-1\n").gravity == pytest.approx(9.81)


def test_seeds_parse_into_contact_states():
    text = MINIMAL + "seeds:\n  - - {obstacle: floor, object: e0, fixed: e2}\n"
    (seed,) = loads_scenario(text).seeds
    assert seed == frozenset({PrincipalContact("floor", Feature("e", 0), Feature("e", 2))})
    with pytest.raises(ScenarioError, match=r"seeds\[0\]: repeats a principal contact"):
        loads_scenario(
            MINIMAL
            + "seeds:\n  - - {obstacle: floor, object: e0, fixed: e2}\n"
            + "    - {obstacle: floor, object: e0, fixed: e2}\n"
        )


def test_seed_on_an_invalid_obstacle_reports_only_the_obstacle():
    text = MINIMAL.replace("[-5, -2], [5, -2], [5, -1], [-5, -1]", "[-5, -2], [-5, -1], [5, -1]")
    text += "seeds:\n  - - {obstacle: floor, object: e0, fixed: e2}\n"
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, "f.yaml")
    assert [str(p) for p in info.value.problems] == [
        "f.yaml: obstacles[0].vertices: vertices are clockwise: reverse the order"
    ]


def test_scenarios_are_frozen_and_with_planner_copies():
    s = loads_scenario(MINIMAL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "other"  # type: ignore[misc]
    t = s.with_planner(poses_per_state=9, random_seed=None)
    assert t.planner.poses_per_state == 9 and s.planner.poses_per_state == 5
    assert t.planner.random_seed == s.planner.random_seed


def test_problem_text():
    assert str(Problem("a.yaml", "robot.fingers", "must be >= 1")) == (
        "a.yaml: robot.fingers: must be >= 1"
    )
    assert str(Problem("a.yaml", "", "no such file")) == "a.yaml: no such file"


# ---------------------------------------------------------------------------------- fuzzing

BASE_DOC = yaml.safe_load((MODELS / "tumble.yaml").read_text())
BASE_DOC["seeds"] = [[{"obstacle": "table", "object": "e0", "fixed": "e2"}]]


def leaf_paths(node, prefix=()):
    """Every path to a value in the document (mappings and lists), the root excluded."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        yield (*prefix, k)
        if isinstance(v, dict | list):
            yield from leaf_paths(v, (*prefix, k))


PATHS = list(leaf_paths(BASE_DOC))
NASTY = st.one_of(
    st.sampled_from(
        [None, True, False, "", "x", "e9", "v-1", [], {}, [1, 2], [[0, 0]], {"a": 1}, 0, -1]
    ),
    st.sampled_from([10**400, -(10**400), 1e308, -1e308, math.nan, math.inf, -math.inf]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.lists(st.floats(-1, 1), max_size=4),
    st.lists(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2), max_size=5),
)


@st.composite
def mutated_documents(draw):
    doc = copy.deepcopy(BASE_DOC)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = doc
        try:
            for k in path[:-1]:
                parent = parent[k]
            key = path[-1]
            action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
            if action == "replace":
                parent[key] = draw(NASTY)
            elif action == "delete":
                del parent[key]
            elif isinstance(parent, dict):
                parent[draw(st.sampled_from(["extra", 1, None]))] = draw(NASTY)
            else:
                parent.append(draw(NASTY))
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced this path
    return doc


@settings(max_examples=300)
@given(mutated_documents())
def test_malformed_documents_raise_only_scenario_errors(doc):
    try:
        s = parse_problem(doc, "fuzz.yaml")
    except ScenarioError as exc:
        assert exc.problems
        for p in exc.problems:
            assert p.file == "fuzz.yaml" and p.message and "\n" not in str(p)
    else:
        assert isinstance(s, Scenario)


@settings(max_examples=200)
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=200))
def test_arbitrary_text_raises_only_scenario_errors(text):
    with pytest.raises(ScenarioError):
        loads_scenario(text, "text.yaml")


def test_names_must_match_whole():
    # A regular expression's $ also matches before a final newline; names must not end in one.
    with pytest.raises(ScenarioError, match=r"name: must match \[a-z0-9_-\]\+, got 'minimal\\n'"):
        loads_scenario(MINIMAL.replace("name: minimal", 'name: "minimal\\n"'))


def test_scenario_error_survives_pickling():
    """Errors cross process boundaries (worker pools) with their problems intact."""
    import pickle

    path = BROKEN / f"{CASES[0]}.yaml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    again = pickle.loads(pickle.dumps(info.value))
    assert isinstance(again, ScenarioError)
    assert again.problems == info.value.problems and str(again) == str(info.value)
