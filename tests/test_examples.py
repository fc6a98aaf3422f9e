"""The examples run under ``runpy`` with their small-size switch and do no work at import."""

from __future__ import annotations

import json
import runpy
import sys
import time
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", ["plan_tumble.py", "plan_shelf.py"])
def test_import_does_no_work(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    ns = runpy.run_path(str(EXAMPLES / name), run_name="example")
    assert callable(ns["main"])
    assert time.perf_counter() - t0 < 2.0
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("name", "moves"),
    [("plan_tumble.py", {"rotation"}), ("plan_shelf.py", {"prehensile"})],
)
def test_example_plans_and_checks(name, moves, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", [name, "--small", "--out", str(out)])
    with pytest.raises(SystemExit) as info:
        runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "independent check: valid" in text
    d = json.loads((out / "plan.json").read_text())
    assert d["status"] == "success" and d["params"]["poses_per_state"] == 2
    types = {s["motion"]["type"] for s in d["steps"] if s["kind"] == "transfer"}
    assert moves <= types
