"""The family of everyday tasks: valid scenario files, seeded and deterministic, parameters
within the documented ranges, the by-construction conditions holding, and ``hierplan family``.

Generation only (no planning): a task takes about 10 ms.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hierplan import cli
from hierplan.family import KINDS, generate_family, generate_task, parse_kinds, write_family
from hierplan.family import ranges as rg
from hierplan.family.kinds import regular_polygon
from hierplan.family.physics import Condition, drag_out, grasp_force, pivot_requirement
from hierplan.problem import load_scenario, start_goal_problems
from hierplan.scenario import PlannerParams, read_scenario_text

SEEDS = range(4)
EXPECTED_CONDITIONS = {
    "slide": {"push_force", "push_no_tip"},
    "tip": {
        "taller_than_wide",
        "tip_start_friction",
        "pivot_friction",
        "pivot_force",
        "pivot_clear",
    },
    "roll": {"pivot_friction", "pivot_force", "pivot_clear"},
    "step_up": {"grasp_force", "gap", "step_holds"},
    "carry": {"grasp_force", "gap_start", "gap_goal"},
    "shelf": {"grasp_force"},
}
PREHENSILE = {"slide": False, "tip": False, "roll": False, "step_up": True, "carry": True}
PREHENSILE["shelf"] = True


@pytest.fixture(scope="module")
def family() -> list:
    """Three rounds of every kind for each of four seeds (72 tasks)."""
    return [t for seed in SEEDS for t in generate_family(18, seed)]


# ------------------------------------------------------------------------------ files


@pytest.mark.parametrize("seed", SEEDS)
def test_every_kind_loads_as_a_valid_scenario(tmp_path, seed):
    tasks = generate_family(6, seed)
    assert [t.kind for t in tasks] == list(KINDS)
    write_family(tasks, tmp_path, seed, KINDS)
    for t in tasks:
        s = load_scenario(tmp_path / t.filename)  # format, then start and goal physics
        assert s.name == t.name == f"{t.kind}-{t.index:03d}"
        assert s.seeds == ()
        assert s.robot.fingers == 2
        assert s.planner == PlannerParams(random_seed=0, prehensile=PREHENSILE[t.kind])


def test_the_files_hold_no_seeds_and_a_minimal_planner_block(family):
    for t in family[:12]:
        assert "\nseeds:" not in t.text
        assert t.text.endswith(
            f"planner:\n  random_seed: 0\n  prehensile: {str(PREHENSILE[t.kind]).lower()}\n"
        )


def test_start_and_goal_rest_exactly_on_a_surface(family):
    for t in family:
        s = read_scenario_text(t.text, t.filename)
        assert start_goal_problems(s) == []
        tops = {round(float(o.polygon.vertices[:, 1].max()), 9) for o in s.obstacles}
        for X in (s.X_WO_start, s.X_WO_goal):
            lowest = float(s.object.polygon.at(X)[:, 1].min())
            assert min(abs(lowest - top) for top in tops) < 1e-12, (t.name, X)


def test_typed_numbers_are_rounded_to_a_tenth_of_a_millimetre(family):
    for t in family:
        s = read_scenario_text(t.text, t.filename)
        for o in s.obstacles:
            assert np.array_equal(o.polygon.vertices, np.round(o.polygon.vertices, 4)), t.name
        if t.kind != "roll":
            V = s.object.polygon.vertices
            assert np.array_equal(V, np.round(V, 4)), t.name
            assert s.start == tuple(round(v, 4) for v in s.start), t.name
        assert s.object.mass == round(s.object.mass, 2)


# ---------------------------------------------------------------------- determinism


def test_the_same_seed_gives_the_same_bytes(tmp_path):
    for d in ("a", "b"):
        write_family(generate_family(7, 11), tmp_path / d, 11, KINDS)
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    assert len(names) == 8 and "family.json" in names
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes()


def test_task_i_does_not_depend_on_the_count():
    short, long = generate_family(3, 5), generate_family(9, 5)
    assert [t.text for t in short] == [t.text for t in long[:3]]
    assert generate_task(5, 8, "step_up").text == long[8].text


def test_different_seeds_give_different_tasks():
    assert generate_family(6, 0)[0].text != generate_family(6, 1)[0].text


def test_kinds_cycle_in_the_fixed_order_or_the_order_given():
    assert KINDS == ("slide", "tip", "step_up", "carry", "shelf", "roll")
    tasks = generate_family(5, 2, ["roll", "tip"])
    assert [t.name for t in tasks] == ["roll-000", "tip-001", "roll-002", "tip-003", "roll-004"]
    assert tasks[1].text == generate_task(2, 1, "tip").text


@pytest.mark.parametrize(
    "bad",
    ["", "tip,", "tip,foo", "tip,tip", " , "],
    ids=["empty", "trailing", "unknown", "twice", "blank"],
)
def test_bad_kinds_are_refused(bad):
    with pytest.raises(ValueError, match="--kinds"):
        parse_kinds(bad)


def test_bad_counts_and_seeds_are_refused():
    for count, seed in ((-1, 0), (2, -1), (2.5, 0), (2, True)):
        with pytest.raises(ValueError):
            generate_family(count, seed)


# --------------------------------------------------------------------------- ranges


def _in(value: float, r: rg.Range) -> bool:
    on_grid = abs(value / r.step - round(value / r.step)) < 1e-6
    return value in r and on_grid


def test_parameters_lie_in_the_documented_ranges(family):
    seen = set()
    for t in family:
        p = t.params
        for key, r in rg.PARAMETER_RANGES.items():
            if key in p:
                seen.add(key)
                assert _in(p[key], r), (t.name, key, p[key])
        m = p["mass"]
        assert p["max_force"] >= rg.FORCE_MARGIN * m * rg.GRAVITY
        assert p["max_force"] % rg.MAX_FORCE_STEP == 0
        assert p["direction"] in ("left", "right")
        if t.kind == "tip":
            assert rg.TIP_ASPECT[0] - 1e-9 <= p["height"] / p["width"] <= rg.TIP_ASPECT[1] + 1e-9
            assert _in(p["height"], rg.TIP_HEIGHT)
        if t.kind == "roll":
            assert p["sides"] in rg.POLYGON_SIDES and p["circumradius"] == p["size"] / 2
        if t.kind == "carry":
            assert rg.BLOCK_COUNT[0] <= p["blocks"] <= rg.BLOCK_COUNT[1]
            assert all(_in(x, rg.BLOCK_WIDTH) for x in p["block_widths"])
            assert all(_in(x, rg.BLOCK_HEIGHT) for x in p["block_heights"])
            assert all(_in(round(x - p["width"], 4), rg.BLOCK_SPACING_EXTRA) for x in p["spacings"])
            assert _in(p["gap_start"], rg.GAP) and _in(p["gap_goal"], rg.GAP)
        if t.kind == "shelf":
            assert _in(p["width"], rg.SHELF_BOX_WIDTH) and p["height"] <= p["width"]
            assert p["variant"] in rg.SHELF_VARIANTS
            assert p["shelf_height"] - p["table_drop"] >= 0
        if t.kind in ("slide", "tip", "step_up", "carry"):
            assert t.rotation == (math.pi / 2 if t.kind == "tip" else 0.0)
    assert {"width", "height", "size", "mass", "table_friction", "shelf_friction"} <= seen
    kinds_dirs = {(t.kind, t.params["direction"]) for t in family}
    assert len(kinds_dirs) == 12  # every kind goes both ways
    assert {t.params["variant"] for t in family if t.kind == "shelf"} == set(rg.SHELF_VARIANTS)
    assert {t.params["sides"] for t in family if t.kind == "roll"} == set(rg.POLYGON_SIDES)


def test_the_distance_and_rotation_are_those_of_the_files(family):
    for t in family[:12]:
        s = t.scenario()
        d = s.X_WO_goal - s.X_WO_start
        assert t.distance == pytest.approx(math.hypot(d[0], d[1]))
        assert t.rotation == pytest.approx(abs(d[2]))
    roll = [t for t in family if t.kind == "roll"]
    for t in roll:
        assert t.rotation == pytest.approx(2 * math.pi / t.params["sides"])
        side = 2 * t.params["circumradius"] * math.sin(math.pi / t.params["sides"])
        assert t.distance == pytest.approx(side)


def test_the_finger_disc_is_the_planners():
    from hierplan.planners.robot_contact.accessibility import FINGER_RADIUS

    assert rg.FINGER_RADIUS == FINGER_RADIUS


# ----------------------------------------------------------------------- conditions


def test_every_condition_holds_and_each_kind_has_its_own(family):
    for t in family:
        names = {c.name for c in t.conditions}
        assert EXPECTED_CONDITIONS[t.kind] <= names, t.name
        assert all(c.holds for c in t.conditions), [c for c in t.conditions if not c.holds]
        if t.kind == "carry" and t.params["blocks"] > 1:
            assert "between_blocks" in names
        if t.kind == "shelf" and t.params["variant"] != "open":
            drag = {"drag_grip", "drag_force", "drag_no_tip", "finger_on_top", "board_after_drag"}
            assert drag <= names


def test_the_conditions_recomputed_from_the_file(family):
    g, M, K = rg.GRAVITY, rg.FRICTION_MARGIN, rg.FORCE_MARGIN
    for t in family:
        s = read_scenario_text(t.text, t.filename)
        m, F, mu_r = s.object.mass, s.robot.max_force, s.robot.friction
        w, h = np.ptp(s.object.polygon.vertices, axis=0)
        mu_e = s.friction.get("table", 0.0)
        if t.kind == "slide":
            assert K * M * mu_e * m * g <= F and M * mu_e * h <= w + 1e-12
        if t.kind == "tip":
            assert w < h and M * w / (2 * h) <= mu_e
        if t.kind in ("tip", "roll"):
            V = s.object.polygon.vertices
            req = pivot_requirement(V, 1, -t.rotation, m, g, mu_r)
            assert M * req.friction <= mu_e and K * req.force <= F and req.depth == 0.0
        if PREHENSILE[t.kind]:
            assert K * grasp_force(m, g, mu_r) <= F


def test_condition_holds_when_needed_is_within_available():
    assert Condition("x", 1.0, 1.0, "").holds and not Condition("x", 1.1, 1.0, "").holds
    assert Condition("x", 1.0, 2.0, "").to_json()["holds"] is True


def test_grasp_force_and_drag_out_formulas():
    # mu_r = 1 with the 1.25 margin: each finger presses m g / 1.6 and lifts m g / 2.
    assert grasp_force(1.0, 10.0, 1.0) == pytest.approx(5.0 * math.sqrt(1 + 1.25**2))
    d = drag_out(1.0, 10.0, 0.2, 1.0, 0.05, 0.0)
    assert d.press == pytest.approx(0.25 * 10 / (0.8 - 0.25))  # M mu_s m g / (mu_r/M - M mu_s)
    assert d.reaction_offset == pytest.approx(2 * 0.05 * 0.25)
    with pytest.raises(ValueError, match="cannot drag"):
        drag_out(1.0, 10.0, 0.6, 0.9, 0.05, 0.0)


def test_pivot_requirement_at_the_start_of_a_tip_is_the_closed_form():
    # A frictionless finger pushes along the normal: at the start of the arc, horizontally on
    # the side, at the highest sample point (11.5 / 12 of the height): w / (2 * 0.958 h).
    w, h = 0.06, 0.12
    box = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    r = pivot_requirement(box, 1, -1e-6, 1.0, 9.81, 1e-9, n_angles=2)
    assert r.friction == pytest.approx(w / (2 * h * 11.5 / 12), rel=1e-4)


def test_pivot_requirements_order_the_shapes():
    def need(V: np.ndarray, turn: float) -> float:
        return pivot_requirement(V, 1, -turn, 1.0, 9.81, 0.9).friction

    n_gon = {n: need(np.array(regular_polygon(n, 0.05)), 2 * math.pi / n) for n in (3, 4, 5, 6)}
    assert n_gon[3] > n_gon[4] > n_gon[5] > n_gon[6] > 0.1
    tall = np.array([[-0.02, -0.07], [0.02, -0.07], [0.02, 0.07], [-0.02, 0.07]])
    assert rg.FRICTION_MARGIN * need(tall, math.pi / 2) > rg.TABLE_FRICTION.high  # refused
    wrong_way = pivot_requirement(tall, 1, math.pi / 2, 1.0, 9.81, 0.9)
    assert wrong_way.depth > 0.01  # turning about the right corner to the left sinks it


def test_regular_polygons_are_exactly_symmetric_with_a_level_bottom():
    for n in (3, 4, 5, 6):
        V = np.array(regular_polygon(n, 0.0437))
        assert V[0, 1] == V[1, 1] == V[:, 1].min()
        assert {(x, y) for x, y in V} == {(-x + 0.0, y) for x, y in V}
        assert np.allclose(np.hypot(V[:, 0], V[:, 1]), 0.0437)


# ------------------------------------------------------------------------------- CLI


def test_the_command_writes_the_files_and_the_index(tmp_path, capsys):
    out = tmp_path / "fam"
    assert cli.main(["family", "--out", str(out), "--count", "7", "--seed", "4"]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 8 and files[0] == "carry-003.yaml" and "family.json" in files
    index = json.loads((out / "family.json").read_text())
    assert index["seed"] == 4 and index["count"] == 7 and index["kinds"] == list(KINDS)
    entries = index["tasks"]
    assert [e["name"] for e in entries][:2] == ["slide-000", "tip-001"]
    assert entries[6]["kind"] == "slide" and entries[6]["params"]["mass"] > 0
    assert all(c["holds"] for e in entries for c in e["conditions"].values())
    for e in entries:
        assert (out / e["file"]).read_text() == generate_task(4, e["index"], e["kind"]).text
    assert "family.json: 7 tasks" in capsys.readouterr().out


def test_the_command_with_kinds(tmp_path):
    out = tmp_path / "fam"
    args = ["family", "--out", str(out), "--count", "2", "--seed", "0", "--kinds", "roll,shelf"]
    assert cli.main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "family.json",
        "roll-000.yaml",
        "shelf-001.yaml",
    ]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--count", "0", "--seed", "1"], "--count"),
        (["--count", "3", "--seed", "-2"], "--seed"),
        (["--count", "3", "--seed", "1", "--kinds", "tip,hop"], "unknown kind 'hop'"),
        (["--count", "3", "--seed", "1", "--kinds", ""], "--kinds"),
    ],
)
def test_bad_arguments_exit_2_and_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "fam"
    assert cli.main(["family", "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_an_out_that_is_a_file_exits_2(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("x")
    assert cli.main(["family", "--out", str(out), "--count", "1", "--seed", "0"]) == 2
    assert "not a directory" in capsys.readouterr().err and out.read_text() == "x"


def test_a_non_integer_count_is_an_argparse_error(tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["family", "--out", str(tmp_path / "f"), "--count", "six", "--seed", "0"])
    assert info.value.code == 2 and not (tmp_path / "f").exists()
