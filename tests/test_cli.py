"""The ``hierplan`` command: exit codes, messages, outputs, and atomic writes."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import BROKEN, MODELS, REPO

from hierplan import cli
from hierplan.io import write_atomic, write_json_atomic
from hierplan.scenario import Problem, ScenarioError


def run(*args: str) -> subprocess.CompletedProcess:
    """``python -m hierplan ARGS`` in a fresh interpreter, as a user would run it."""
    return subprocess.run(
        [sys.executable, "-m", "hierplan", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert re.search(r"^\s+validate\s", out, re.M) and re.search(r"^\s+show\s", out, re.M)


def test_no_command_prints_help_and_exits_2(capsys):
    assert cli.main([]) == 2
    assert "validate" in capsys.readouterr().err


def test_validate_the_paper_models(capsys):
    paths = sorted(str(p) for p in MODELS.glob("*.yaml"))
    assert cli.main(["validate", *paths]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(paths) and all(": ok (" in ln for ln in out)


@pytest.mark.parametrize("name", ["yaml_syntax", "several_faults", "goal_on_corner"])
def test_validate_broken_exits_2_with_the_problems(name):
    path = BROKEN / f"{name}.yaml"
    r = run("validate", str(path))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and r.stdout == ""
    lines = r.stderr.splitlines()
    patterns = [ln for ln in (BROKEN / f"{name}.error").read_text().splitlines() if ln]
    assert len(lines) == len(patterns)
    for pat in patterns:
        assert any(re.search(pat, ln) for ln in lines), (pat, lines)
    assert all(ln.startswith(f"{path}: ") for ln in lines)


def test_validate_reports_good_and_bad_files_together(capsys):
    good, bad = MODELS / "tumble.yaml", BROKEN / "mass_zero.yaml"
    assert cli.main(["validate", str(good), str(bad), str(BROKEN / "nope.yaml")]) == 2
    cap = capsys.readouterr()
    assert cap.out.startswith(f"{good}: ok")
    assert cap.err.splitlines() == [
        f"{bad}: object.mass: must be > 0, got 0",
        f"{BROKEN / 'nope.yaml'}: no such file",
    ]


def test_validate_without_physics_accepts_an_unstable_goal(capsys):
    path = str(BROKEN / "goal_floating.yaml")
    assert cli.main(["validate", path]) == 2
    assert cli.main(["validate", "--no-physics", path]) == 0


def test_show_writes_one_png_named_after_the_scenario(tmp_path):
    out = tmp_path / "figs"
    r = run("show", str(MODELS / "shelf.yaml"), "--out", str(out), "--dpi", "60")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["shelf.png"]  # no temporary files left
    w, h = png_size(out / "shelf.png")
    assert w == 9 * 60 and h > 100
    assert r.stdout.strip() == str(out / "shelf.png")


@pytest.mark.parametrize("name", ["clockwise", "start_penetrating"])
def test_show_broken_writes_nothing(tmp_path, name):
    out = tmp_path / "figs"
    r = run("show", str(BROKEN / f"{name}.yaml"), "--out", str(out))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert re.search((BROKEN / f"{name}.error").read_text().strip(), r.stderr)
    assert not out.exists()
    # An existing output directory stays as it was.
    out.mkdir()
    (out / "corpus.png").write_bytes(b"old")
    assert run("show", str(BROKEN / f"{name}.yaml"), "--out", str(out)).returncode == 2
    assert [p.name for p in out.iterdir()] == ["corpus.png"]
    assert (out / "corpus.png").read_bytes() == b"old"


def test_fast_commands_import_neither_drake_all_nor_matplotlib():
    code = (
        "import sys\n"
        "from hierplan.cli import main\n"
        f"rc = main(['validate', {str(MODELS / 'tumble.yaml')!r}])\n"
        "heavy = [m for m in ('pydrake.all', 'matplotlib', 'pymunk.pygame_util') "
        "if m in sys.modules]\n"
        "print(rc, heavy)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stderr


def test_commands_import_only_what_they_use():
    """No work at import time: importing the command imports no third-party library, and
    validating a scenario (start and goal checked for static stability) needs neither Drake
    nor networkx, nor any other command's modules."""
    code = (
        "import sys\n"
        "import hierplan.cli\n"
        "libs = ('numpy', 'scipy', 'pydrake', 'networkx', 'rich', 'yaml', 'pymunk', 'clarabel')\n"
        "print([m for m in libs if m in sys.modules])\n"
        f"rc = hierplan.cli.main(['validate', {str(MODELS / 'tumble.yaml')!r}])\n"
        "other = ('pydrake', 'networkx', 'hierplan.bench', 'hierplan.execution', 'hierplan.viz',"
        " 'hierplan.planners.combined')\n"
        "print(rc, [m for m in other if m in sys.modules])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    lines = r.stdout.strip().splitlines()
    assert lines[0] == "[]" and lines[-1] == "0 []", r.stdout + r.stderr


def test_a_plan_imports_nothing_it_does_not_use(tmp_path):
    """``hierplan plan`` of a task without grasps loads no figure, data-frame, cluster, scipy
    or other command's modules (the whole process's time is the target of
    docs/benchmarks.md's speed targets)."""
    push = REPO / "tests" / "scenarios" / "sweep" / "push.yaml"
    code = (
        "import sys\n"
        "import hierplan.cli\n"
        f"rc = hierplan.cli.main(['plan', {str(push)!r}, '--out', {str(tmp_path)!r}, '--quiet'])\n"
        "unused = ('matplotlib', 'pandas', 'pyarrow', 'dask', 'distributed', 'meshcat', "
        "'scipy', 'hierplan.bench', 'hierplan.viz', 'hierplan.sweep', 'hierplan.family', "
        "'hierplan.validate_plan', 'hierplan.planners.combined', 'hierplan.execution.simulate')\n"
        "print(rc, [m for m in unused if m in sys.modules])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stdout + r.stderr


@pytest.fixture
def extra_command():
    """Registers a throw-away subcommand for the test and removes it afterwards."""
    added: list[str] = []

    def register(name, run, arguments=lambda p: None):
        cli.command(name, f"test command {name}", arguments)(run)
        added.append(name)

    yield register
    for name in added:
        cli.COMMANDS.pop(name)


def test_a_registered_command_runs_and_scenario_errors_exit_2(extra_command, capsys):
    def echo_args(p):
        p.add_argument("word")

    extra_command("echo", lambda a: print(a.word) or 0, echo_args)

    def fail(args):
        raise ScenarioError([Problem("x.yaml", "goal", "bad"), Problem("x.yaml", "", "worse")])

    extra_command("fail", fail)
    assert "echo" in cli.build_parser().format_help()
    assert cli.main(["echo", "hi"]) == 0
    assert capsys.readouterr().out == "hi\n"
    assert cli.main(["fail"]) == 2
    assert capsys.readouterr().err.splitlines() == ["x.yaml: goal: bad", "x.yaml: worse"]
    with pytest.raises(ValueError, match="registered twice"):
        cli.command("echo", "again")(lambda a: 0)


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "hierplan"
    r = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("hierplan ")


# -------------------------------------------------------------------------------- io


def test_write_atomic_replaces_whole_files(tmp_path):
    target = tmp_path / "a" / "b.txt"
    write_atomic(target, "one")
    write_atomic(target, b"two")
    assert target.read_bytes() == b"two"
    assert sorted(p.name for p in target.parent.iterdir()) == ["b.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~umask)


def test_write_atomic_failure_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plan.json"
    write_json_atomic(target, {"ok": True})

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_json_atomic(target, {"ok": False})
    assert target.read_text() == '{\n  "ok": true\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    with pytest.raises(ValueError):
        write_json_atomic(tmp_path / "nan.json", {"x": float("nan")})  # not valid JSON
