"""The plan file ``hierplan.plan/1``: round trips, atomic writes and errors for malformed files."""

from __future__ import annotations

import copy
import json
import os

import pytest
from plan_builders import grasp_plan, push_plan, tumble_plan

from hierplan.plan_file import (
    FORMAT,
    Failure,
    Plan,
    PlanFileError,
    PlanParams,
    PlanStats,
    StageStats,
    plan_to_json,
    read_plan,
    strip_timings,
    write_plan,
)


@pytest.mark.parametrize("builder", [push_plan, tumble_plan, grasp_plan])
def test_dict_round_trip_is_exact(builder):
    _, d = builder()
    plan = Plan.from_dict(d)
    assert plan.to_dict() == d
    assert bool(plan)
    assert len(plan.steps) == len(d["steps"])
    assert [s.kind for s in plan.steps] == [s["kind"] for s in d["steps"]]


def test_extra_fields_survive_a_round_trip():
    _, d = push_plan()
    d["machine"] = {"cores": 2}
    d["steps"][2]["motion"]["note"] = "push"
    d["steps"][1]["fingers"][0]["label"] = "left"
    d["stats"]["object_contact"]["programs_solved"] = 7
    d["stats"]["combined"] = {"nodes": 3}
    plan = Plan.from_dict(d)
    assert plan.extra == {"machine": {"cores": 2}}
    assert plan.steps[2].motion.extra == {"note": "push"}
    assert plan.stats.object_contact.programs_solved == 7
    assert plan.to_dict() == d


def test_write_read_round_trip_and_no_temporary_files(tmp_path):
    _, d = tumble_plan()
    plan = Plan.from_dict(d)
    path = write_plan(tmp_path / "out" / "plan.json", plan)
    assert read_plan(path) == plan
    assert read_plan(path).to_dict() == d
    assert [p.name for p in path.parent.iterdir()] == ["plan.json"]
    assert path.read_text() == plan_to_json(plan)
    assert json.loads(path.read_text())["format"] == FORMAT


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    _, d = push_plan()
    plan = Plan.from_dict(d)
    path = write_plan(tmp_path / "plan.json", plan)
    before = path.read_text()

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    failed = Plan(
        scenario="box",
        status="no_plan",
        failure=Failure("robot_contact", "x"),
        params=plan.params,
    )
    with pytest.raises(OSError, match="disk full"):
        write_plan(path, failed)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_failed_plan_records_stage_and_reason():
    plan = Plan(
        scenario="tumble",
        status="no_plan",
        failure=Failure("robot_contact", "no robot-contact path on any of 3 pose paths"),
        params=PlanParams("hierarchical", 5, 12, 0, {"time_limit_s": 60.0}),
        stats=PlanStats(robot_contact=StageStats(10, 0, 0.5, 99), backtracks=2, total_time_s=1.0),
    )
    d = plan.to_dict()
    assert d["failure"] == {
        "stage": "robot_contact",
        "reason": "no robot-contact path on any of 3 pose paths",
    }
    assert d["steps"] == [] and d["status"] == "no_plan" and not plan
    assert d["stats"]["robot_contact"]["programs_solved"] == 99
    assert d["params"]["time_limit_s"] == 60.0
    assert Plan.from_dict(d) == plan


def test_strip_timings_removes_only_wall_clock_fields():
    _, d = push_plan()
    d["stats"]["object_pose"]["time_s"] = 1.5
    s = strip_timings(d)
    assert "time_s" not in s["stats"]["object_pose"]
    assert "total_time_s" not in s["stats"]
    assert s["stats"]["object_pose"]["nodes"] == 0
    assert s["steps"] == d["steps"]


def _error(d, file="<dict>"):
    with pytest.raises(PlanFileError) as info:
        Plan.from_dict(d, file)
    return info.value


def _mutate(fn):
    _, d = push_plan()
    d = copy.deepcopy(d)
    fn(d)
    return d


@pytest.mark.parametrize(
    ("mutation", "field", "words"),
    [
        (lambda d: d.pop("stats"), "", "missing required field(s) stats"),
        (lambda d: d.update(format="hierplan.plan/2"), "format", "must be 'hierplan.plan/1'"),
        (lambda d: d.update(status="done"), "status", "must be one of success, no_plan, timeout"),
        (lambda d: d.update(failure={"stage": "x", "reason": "y"}), "failure.stage", "one of"),
        (lambda d: d["params"].pop("random_seed"), "params", "random_seed"),
        (lambda d: d["params"].update(poses_per_state=0), "params.poses_per_state", ">= 1"),
        (lambda d: d["steps"][0].update(kind="jump"), "steps[0].kind", "must be one of"),
        (lambda d: d["steps"][1].update(contact_state=3), "steps[1].contact_state", "only 1"),
        (lambda d: d["steps"][1]["fingers"].pop(), "steps[1].fingers", "earlier steps have 2"),
        (
            lambda d: d["steps"][1]["fingers"][0].update(edge="v3"),
            "steps[1].fingers[0].edge",
            "e<i>",
        ),
        (lambda d: d["steps"][1]["fingers"][0].update(s=-0.1), "steps[1].fingers[0].s", ">= 0"),
        (
            lambda d: d["steps"][1]["fingers"][0].update(point=[1.0]),
            "fingers[0].point",
            "2 numbers",
        ),
        (lambda d: d["steps"][0].update(motion=d["steps"][2]["motion"]), "steps[0].motion", "null"),
        (lambda d: d["steps"][2].update(motion=None), "steps[2].motion", "needs its motion"),
        (
            lambda d: d["steps"][2]["motion"].update(type="rotation"),
            "motion.pivot",
            "needs its pivot",
        ),
        (lambda d: d["steps"][2]["motion"].update(k=None), "steps[2].motion.k", "needs k"),
        (
            lambda d: d["steps"][2]["environment"][0].update(mode="rolling"),
            "environment[0].mode",
            "one of",
        ),
        (
            lambda d: d["steps"][2]["environment"][0].update(force=[0, float("nan")]),
            "force[1]",
            "finite",
        ),
        (lambda d: d["contact_states"][0][0].pop("fixed"), "contact_states[0][0]", "fixed"),
        (lambda d: d.update(status="no_plan"), "failure", "must give stage and reason"),
    ],
)
def test_malformed_plans_name_the_field(mutation, field, words):
    err = _error(_mutate(mutation), "p.json")
    assert err.file == "p.json"
    assert any(field in f and words in m for f, m in err.problems), err.problems
    assert str(err).startswith("p.json: ")


def test_every_problem_is_reported_at_once():
    def two(d):
        d["steps"][0].update(kind="jump")
        d["steps"][3]["pose"] = [0.0, "x", 0.0]

    err = _error(_mutate(two))
    fields = [f for f, _ in err.problems]
    assert "steps[0].kind" in fields and "steps[3].pose[1]" in fields


def test_read_plan_errors(tmp_path):
    with pytest.raises(PlanFileError, match="no such file"):
        read_plan(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "hierplan.plan/1",\n "status": }')
    with pytest.raises(PlanFileError, match=r"bad.json: line 2, column 12: invalid JSON"):
        read_plan(bad)
    top = tmp_path / "list.json"
    top.write_text("[1, 2]")
    with pytest.raises(PlanFileError, match="must be an object, got a list"):
        read_plan(top)


def test_plan_file_error_survives_pickling():
    import pickle

    err = _error(_mutate(lambda d: d["steps"][0].update(kind="jump")), "p.json")
    again = pickle.loads(pickle.dumps(err))
    assert isinstance(again, PlanFileError)
    assert (again.file, again.problems, str(again)) == (err.file, err.problems, str(err))
    assert again.problems and again.file == "p.json"
