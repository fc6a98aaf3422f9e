"""The whole planner: plans for the paper's scenarios checked by the independent validator,
determinism, exit codes, scenarios without a plan, timeouts and the combined baseline.

Small settings (2 poses per state, surface discretization 12) keep the file fast; the paper's
grid runs in ``benchmarks/paper_tables.py``.
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import pytest
from plan_builders import BOX_PUSH

from hierplan.cli import main
from hierplan.plan_file import read_plan, strip_timings
from hierplan.planners import ProgressEvent, plan
from hierplan.problem import load_scenario
from hierplan.terminal import TerminalProgress
from hierplan.validate_plan import validate_plan

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
SMALL = ["--poses-per-state", "2", "--surface-discretization", "12", "--seed", "0", "--quiet"]


def _plan_cli(scenario: Path, out: Path, *extra: str) -> tuple[int, dict, float]:
    t0 = time.perf_counter()
    code = main(["plan", str(scenario), "--out", str(out), *extra])
    elapsed = time.perf_counter() - t0
    return code, json.loads((out / "plan.json").read_text()), elapsed


@pytest.fixture(scope="module")
def tumble_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tumble")
    return (out, *_plan_cli(MODELS / "tumble.yaml", out, *SMALL))


@pytest.fixture(scope="module")
def shelf_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("shelf")
    return (out, *_plan_cli(MODELS / "shelf.yaml", out, *SMALL))


def _kinds(d: dict) -> list[str]:
    return [s["kind"] for s in d["steps"]]


def test_tumble_plan_passes_the_independent_check(tumble_run, capsys):
    out, code, d, _ = tumble_run
    assert code == 0 and d["status"] == "success" and d["failure"] is None
    scenario = load_scenario(MODELS / "tumble.yaml")
    report = validate_plan(scenario, read_plan(out / "plan.json"))
    assert report, [str(v) for v in report.violations]
    assert main(["check", str(MODELS / "tumble.yaml"), str(out / "plan.json")]) == 0
    assert "valid:" in capsys.readouterr().out
    # the block stands between start and goal: the plan must touch it on the way
    assert any(pc["obstacle"] == "block" for s in d["contact_states"] for pc in s)
    assert _kinds(d)[0] == "start" and "transfer" in _kinds(d)
    assert all(s["motion"]["type"] != "prehensile" for s in d["steps"] if s["kind"] == "transfer")
    st = d["stats"]
    assert st["robot_contact"]["path_nodes"] == len(d["steps"])
    assert st["object_contact"]["path_nodes"] >= len(d["contact_states"])
    stage_time = sum(st[k]["time_s"] for k in ("object_contact", "object_pose", "robot_contact"))
    assert stage_time <= st["total_time_s"]
    assert d["params"] == {
        "planner": "hierarchical",
        "poses_per_state": 2,
        "surface_discretization": 12,
        "random_seed": 0,
        "time_limit_s": 600.0,
        "prehensile": False,
        "contact_tolerance": 1e-3,
        "margin": {"friction": 0.3, "force": 0.3, "k": 0.02, "transfer_poses": 3},
    }


def test_shelf_plan_slides_then_grasps(shelf_run):
    out, code, d, _ = shelf_run
    assert code == 0
    scenario = load_scenario(MODELS / "shelf.yaml")
    report = validate_plan(scenario, read_plan(out / "plan.json"))
    assert report, [str(v) for v in report.violations]
    assert [] in d["contact_states"]  # through the free state
    transfers = [s for s in d["steps"] if s["kind"] == "transfer"]
    assert any(s["motion"]["type"] == "prehensile" for s in transfers)
    assert any(e["mode"] == "sliding" for s in transfers for e in s["environment"])


@pytest.mark.parametrize("which", ["tumble", "shelf"])
def test_same_seed_gives_the_same_plan(which, request):
    _, _, d, _ = request.getfixturevalue(f"{which}_run")
    scenario = load_scenario(MODELS / f"{which}.yaml")
    again = plan(scenario, seed=0, poses_per_state=2, surface_discretization=12)
    assert strip_timings(again.to_plan_file().to_dict()) == strip_timings(d)


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "plan.json").exists()
    for bad in (["--poses-per-state", "0"], ["--time-limit", "-1"], ["--planner", "fast"]):
        with pytest.raises(SystemExit) as info:
            main(["plan", str(MODELS / "tumble.yaml"), "--out", str(tmp_path), *bad])
        assert info.value.code == 2
    assert not (tmp_path / "plan.json").exists()
    with pytest.raises(ValueError, match="unknown planner"):
        plan(load_scenario(MODELS / "tumble.yaml"), planner="fast")


# A flat box on a low table must go onto a higher table across a gap: only a grasp can lift it.
LIFT = """
name: lift
object:
  vertices: [[-0.08, -0.05], [0.08, -0.05], [0.08, 0.05], [-0.08, 0.05]]
  mass: 0.5
obstacles:
  - {{name: low, vertices: [[-0.30, -0.05], [0.20, -0.05], [0.20, 0.0], [-0.30, 0.0]],
     friction: 0.5}}
  - {{name: high, vertices: [[0.60, 0.25], [1.00, 0.25], [1.00, 0.30], [0.60, 0.30]],
     friction: 0.5}}
robot: {{fingers: 2, friction: {finger_friction}, max_force: 4.5}}
start: [0.0, 0.05, 0.0]
goal: [0.80, 0.35, 0.0]
planner: {{poses_per_state: 2, surface_discretization: 12, time_limit_s: 120, prehensile: true}}
"""


def _no_plan(tmp_path, text: str, *options: str) -> tuple[Path, dict]:
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    code, d, elapsed = _plan_cli(path, tmp_path / "out", "--quiet", *options)
    assert code == 1
    assert d["status"] == "no_plan" and d["steps"] == []
    assert elapsed < 60.0  # the limit is 120 s
    assert d["attempts_total"] >= 1 and d["attempts"][-1]["ok"] is False
    assert main(["check", str(path), str(tmp_path / "out" / "plan.json")]) == 1
    return path, d


def test_max_force_too_small_to_push(tmp_path):
    # sliding the box needs more than mu m g = 4.9 N of horizontal force; 2 fingers of 2 N
    # cannot, and the start and goal share one contact state, so there is one contact path
    _, d = _no_plan(tmp_path, BOX_PUSH.format(name="push-weak", max_force=2.0))
    assert d["failure"]["stage"] == "robot_contact"
    assert "motion wrench of eq. (3) with finger forces <= 2 N" in d["failure"]["reason"]
    assert d["stats"]["robot_contact"]["programs_solved"] > 0
    # with 5 N per finger the push exists
    code, ok, _ = _plan_cli(
        _write(tmp_path / "strong.yaml", BOX_PUSH.format(name="push", max_force=5.0)),
        tmp_path / "strong",
        "--quiet",
    )
    assert code == 0 and ok["status"] == "success"


def test_finger_friction_too_low_to_lift(tmp_path):
    # A side grasp holds 0.5 kg only if 2 mu f_n >= m g: with mu = 0.1 and |f| <= 4.5 N it
    # cannot, and one finger under the box (the box tipped over the table's edge to reach its
    # bottom) cannot push up m g = 4.9 N either, so no pose of the free state can be held and
    # the object-pose stage finds no lift from the low table (its free-state poses must be
    # graspable). With 10 N the planner does find that tip-and-hold-from-below plan.
    _, d = _no_plan(tmp_path, LIFT.format(finger_friction=0.1), "--max-contact-paths", "20")
    assert d["failure"]["stage"] == "object_pose"
    assert "to state 1 (free)" in d["failure"]["reason"]
    # with the scenario's usual finger friction the same problem has a plan
    path = _write(tmp_path / "grip.yaml", LIFT.format(finger_friction=0.8))
    code, ok, _ = _plan_cli(path, tmp_path / "grip", "--quiet")
    assert code == 0 and ok["status"] == "success"
    assert main(["check", str(path), str(tmp_path / "grip" / "plan.json")]) == 0


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_timeout_is_recorded(tmp_path):
    code, d, elapsed = _plan_cli(
        MODELS / "tumble.yaml", tmp_path, "--time-limit", "0.05", "--quiet"
    )
    assert code == 1 and d["status"] == "timeout"
    assert d["failure"]["stage"] in ("object_contact", "object_pose", "robot_contact")
    assert "time limit" in d["failure"]["reason"]
    assert elapsed < 10.0


def test_combined_planner_on_the_same_contact_path(shelf_run):
    _, _, d, _ = shelf_run
    scenario = load_scenario(MODELS / "shelf.yaml")
    hier = plan(scenario, seed=0, poses_per_state=2, surface_discretization=12)
    comb = plan(
        scenario,
        planner="combined",
        seed=0,
        poses_per_state=2,
        surface_discretization=12,
        contact_path=hier.contact_path,
    )
    assert comb and comb.params.planner == "combined"
    report = validate_plan(scenario, comb.to_plan_file())
    assert report, [str(v) for v in report.violations]
    c = comb.stats.extra["combined"]
    # one graph over every pose of the OPG holds at least the RCG of one pose path, and its
    # search over all pose paths at once needs no more steps than the hierarchical plan
    assert c["nodes"] >= hier.stats.robot_contact.nodes
    assert len(comb.robot_contact.steps) <= len(hier.robot_contact.steps)
    assert comb.to_plan_file().to_dict()["stats"]["combined"]["nodes"] == c["nodes"]


def test_progress_events_and_terminal_lines():
    scenario = load_scenario(MODELS / "shelf.yaml")
    events: list[ProgressEvent] = []
    result = plan(scenario, poses_per_state=2, progress=events.append)
    assert result
    starts = [e for e in events if e.phase == "start"]
    dones = [e for e in events if e.phase == "done"]
    assert len(starts) == len(dones) == result.attempts_total
    assert [e.stage for e in starts][:2] == ["object_contact", "object_pose"]
    assert dones[-1].stage == "robot_contact" and dones[-1].ok
    assert all(a.elapsed_s <= b.elapsed_s for a, b in zip(events, events[1:], strict=False))
    stream = io.StringIO()
    shown = TerminalProgress(stream, live=False)
    for e in events:
        shown(e)
    lines = stream.getvalue().splitlines()
    assert len(lines) == len(dones)
    assert "robot_contact" in lines[-1] and " ok " in lines[-1]


def test_tumble_follows_a_realisable_contact_path_without_backtracking(tumble_run):
    _, _, d, _ = tumble_run
    st = d["stats"]
    # The robust ranking of contact paths puts one whose every transition has a witness first
    # (the paper's tip, lean, lie on the block, lie down: 9 states); before it, the fewest
    # transitions (7 states) made the planner try ~80 contact paths.
    assert st["object_contact"]["path_nodes"] == 9
    assert st["object_pose"]["attempts"] == 1 and st["backtracks"] <= 2
    stages = [a["stage"] for a in d["attempts"]]
    assert stages[:2] == ["object_contact", "object_pose"] and stages[-1] == "robot_contact"


def test_shelf_does_not_lift_the_box_where_no_grasp_holds_it(shelf_run):
    _, _, d, _ = shelf_run
    # The first contact path lifts the box straight out of its slot, where the upper board and
    # the wall leave no two finger points that hold it: free-state poses must be graspable, so
    # the object-pose stage finds no lift there (no robot-contact run is spent on it) and the
    # next contact path slides the box out first.
    first = [a for a in d["attempts"] if a["contact_path"] == 0 and a["stage"] != "object_contact"]
    assert first and all(a["stage"] == "object_pose" and not a["ok"] for a in first)
    assert "to state 1 (free)" in first[0]["reason"]
    assert d["attempts"][-1]["ok"] and d["attempts"][-1]["contact_path"] == 1
    assert d["attempts"][-1]["stage"] == "robot_contact"


def test_paper_bfs_contact_search_also_plans_tumble():
    scenario = load_scenario(MODELS / "tumble.yaml")
    r = plan(scenario, seed=0, poses_per_state=2, contact_search="bfs")
    assert r, r.reason
    report = validate_plan(scenario, r.to_plan_file())
    assert report, [str(v) for v in report.violations]
    # the first contact path has the fewest transitions, and is not realisable
    assert len(r.object_contact.path) == 7 < len(r.contact_path)
    with pytest.raises(ValueError, match="contact search"):
        plan(scenario, contact_search="dfs")
