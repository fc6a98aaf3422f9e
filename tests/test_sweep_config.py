"""The sweep config: the example expands to the issue's 40 points, ids are stable and depend on
the work alone, every malformed field is reported at once (and the command writes nothing),
parameters the planner does not have are refused."""

from __future__ import annotations

import shutil

import pytest
from conftest import MODELS, REPO

from hierplan.cli import main
from hierplan.sweep.config import SweepConfigError, parse_config_text, read_config
from hierplan.sweep.points import PARAMETERS, Point

EXAMPLE = REPO / "examples" / "sweep_tumble_shelf.yaml"


def problems(text: str, base=MODELS) -> list[str]:
    with pytest.raises(SweepConfigError) as info:
        parse_config_text(text, "c.yaml", base)
    return [str(p) for p in info.value.problems]


def test_the_example_is_the_issue_s_40_points():
    cfg = read_config(EXAMPLE)
    points = cfg.points()
    assert len(points) == 40 and len({p.id for p in points}) == 40
    assert cfg.swept == ["scenario", "seed", "surface_discretization"]
    assert {p.scenario for p in points} == {"tumble", "shelf"}
    assert {p.seed for p in points} == set(range(10))
    assert {dict(p.params)["surface_discretization"] for p in points} == {12, 20}
    assert all(p.check and not p.simulate for p in points)
    # scenarios, then seeds, then the grid with its last parameter fastest
    assert [(p.scenario, p.seed, dict(p.params)["surface_discretization"]) for p in points[:3]] == [
        ("tumble", 0, 12),
        ("tumble", 0, 20),
        ("tumble", 1, 12),
    ]


def test_ids_depend_on_the_work_not_on_where_the_file_is(tmp_path):
    a = [p.id for p in read_config(EXAMPLE).points()]
    (tmp_path / "models").mkdir()
    for name in ("tumble", "shelf"):
        shutil.copy(MODELS / f"{name}.yaml", tmp_path / "models" / f"{name}.yaml")
    (tmp_path / "sweeps").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "sweeps" / "copy.yaml")
    assert [p.id for p in read_config(tmp_path / "sweeps" / "copy.yaml").points()] == a
    p = read_config(EXAMPLE).points()[0]
    assert Point(**{**p.__dict__, "seed": 99}).id != p.id
    assert Point(**{**p.__dict__, "check": False}).id != p.id
    assert Point(**{**p.__dict__, "text": p.text + "\n# edited\n"}).id != p.id
    assert Point(**{**p.__dict__, "source": "elsewhere.yaml"}).id == p.id


def test_folders_families_and_perturbations_expand():
    cfg = parse_config_text(
        "scenarios: [., {family: {count: 2, seed: 0, kinds: [roll]}}]\n"
        "seeds: 3\n"
        "do: [plan, simulate]\n"
        "simulate: {perturbations: 3, perturbation_seed: 10, ranges: {friction: 0.1}}\n",
        "c.yaml",
        MODELS,
    )
    points = cfg.points()
    assert [s.name for s in cfg.scenarios] == ["shelf", "tumble", "roll-000", "roll-001"]
    assert {s.kind for s in cfg.scenarios} == {"", "roll"}
    assert len(points) == 4 * 3
    assert [p.perturbation for p in points[:3]] == [10, 11, 12]
    assert points[0].ranges.friction == 0.1 and points[0].ranges.mass == 0.2
    assert not points[0].check and points[0].simulate
    assert cfg.swept == ["scenario", "kind", "perturbation"]


def test_every_problem_is_reported_at_once():
    text = (
        "scenarios: [tumble.yaml, missing.yaml]\n"
        "seeds: [1, -1]\n"
        "grid: {poses_per_state: [0, 2], planner: fast, surface_discretization: []}\n"
        "do: [plan, fly]\n"
        "simulate: {perturbations: 2}\n"
        "sedes: 3\n"
    )
    found = problems(text)
    expected = [
        "c.yaml: sedes: unknown key (did you mean 'seeds'?)",
        "c.yaml: scenarios[1]: missing.yaml: no such file or folder",
        "c.yaml: seeds: must be integers",
        "c.yaml: grid.planner: must be one of hierarchical, combined, got 'fast'",
        "c.yaml: grid.poses_per_state[0]: must be an integer >= 1, got 0",
        "c.yaml: grid.surface_discretization: needs at least one value",
        "c.yaml: do: unknown action 'fly'",
        "c.yaml: simulate: given, but 'simulate' is not in 'do'",
    ]
    for e in expected:
        assert any(f.startswith(e) for f in found), (e, found)
    assert len(found) == len(expected)


def test_parameters_the_planner_does_not_have_are_refused():
    assert "slack" not in PARAMETERS
    (found,) = problems("scenarios: [tumble.yaml]\ngrid: {slack: [0, 1]}\n")
    assert found.startswith("c.yaml: grid.slack: not a parameter of this version")
    assert "planner, poses_per_state, surface_discretization, time_limit_s" in found


@pytest.mark.parametrize(("name", "good", "bad"), [("margin", 0.2, 1.0), ("replan", 2, -1)])
def test_margin_and_replan_are_parameters(name, good, bad):
    assert PARAMETERS[name].check(good) is None
    assert PARAMETERS[name].check(bad) is not None


def test_a_scenario_that_does_not_load_is_named(tmp_path):
    (tmp_path / "bad.yaml").write_text("name: bad\n")
    found = problems("scenarios: [bad.yaml]\n", tmp_path)
    assert found and all(f.startswith(str(tmp_path / "bad.yaml")) for f in found)


def test_two_scenarios_of_one_name_are_refused(tmp_path):
    shutil.copy(MODELS / "tumble.yaml", tmp_path / "a.yaml")
    text = (MODELS / "tumble.yaml").read_text().replace("turned by -90", "turned by minus 90")
    (tmp_path / "b.yaml").write_text(text)
    (found,) = problems("scenarios: [a.yaml, b.yaml]\n", tmp_path)
    assert "two scenarios are called 'tumble'" in found


def test_the_command_refuses_a_bad_config_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"scenarios: [{MODELS / 'tumble.yaml'}]\ngrid: {{slack: 0.01}}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--serial"]) == 2
    err = capsys.readouterr().err
    assert f"{cfg}: grid.slack: not a parameter of this version" in err
    assert "Traceback" not in err
    assert not out.exists()
    assert main(["sweep", str(tmp_path / "none.yaml"), "--out", str(out), "--serial"]) == 2
    assert "none.yaml: no such file" in capsys.readouterr().err


def test_docs_describe_every_key_parameter_and_column():
    import re

    from hierplan.sweep import config as sweep_config
    from hierplan.sweep.points import row_columns

    doc = (REPO / "docs" / "sweeps.md").read_text()
    first = {
        name
        for cells in re.findall(r"^\| ([^|]+) \|", doc, re.M)
        for name in re.findall(r"`([a-z_]+)`", cells)
    }
    for key in sweep_config._TOP_KEYS:
        assert key in first, key
    for name in PARAMETERS:
        assert f"| `{name}` |" in doc, name
    for name, _ in row_columns():
        assert name in first, name
