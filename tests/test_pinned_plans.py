"""Plan files pinned: the planners' decisions do not change unless a change means them to.

Twelve plans (tumble and shelf; seeds 0, 1, 2; the hierarchical and the combined planner at
2 poses per state and surface discretization 12) are compared with the files in
``tests/pinned/``, every field but the wall-clock ones (keys ending in ``time_s``). Every
string, integer, boolean and list length must be equal; floats must agree to 1e-9 (relative,
with 1e-12 absolute near zero), which on one machine means bit for bit and leaves room only for
the last digits a different processor's arithmetic may change.

The plans are made through the ``hierplan plan`` command, the interface users have, so this
test reads the same whatever the package's layout. A change that is meant to change plans
regenerates the files with ``python tests/test_pinned_plans.py`` and says why in its commit.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from hierplan.cli import main

REPO = Path(__file__).resolve().parents[1]
PINNED = Path(__file__).resolve().parent / "pinned"
CASES = [
    (scenario, planner, seed)
    for scenario in ("tumble", "shelf")
    for planner in ("hierarchical", "combined")
    for seed in (0, 1, 2)
]
REL_TOL = 1e-9
ABS_TOL = 1e-12


def _without_timings(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _without_timings(v) for k, v in d.items() if not k.endswith("time_s")}
    if isinstance(d, list):
        return [_without_timings(v) for v in d]
    return d


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Where ``a`` (new) and ``b`` (pinned) differ, as ``path: new != pinned`` lines."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}/{k}: missing in the new plan" for k in b.keys() - a.keys()]
        out += [f"{where}/{k}: not in the pinned plan" for k in a.keys() - b.keys()]
        for k in sorted(a.keys() & b.keys()):
            out += _differences(a[k], b[k], f"{where}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items != {len(b)} pinned"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _differences(x, y, f"{where}[{i}]")
        ]
    if isinstance(a, float) and isinstance(b, float | int) and not isinstance(b, bool):
        if math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            return []
        return [f"{where}: {a!r} != {b!r}"]
    if type(a) is not type(b) or a != b:
        return [f"{where}: {a!r} != {b!r}"]
    return []


def _plan(scenario: str, planner: str, seed: int, out: Path) -> dict:
    args = ["plan", str(REPO / "models" / f"{scenario}.yaml"), "--out", str(out)]
    args += ["--planner", planner, "--seed", str(seed), "--quiet"]
    args += ["--poses-per-state", "2", "--surface-discretization", "12"]
    assert main(args) == 0
    return _without_timings(json.loads((out / "plan.json").read_text()))


def _name(scenario: str, planner: str, seed: int) -> str:
    return f"{scenario}-{planner}-seed{seed}.json"


@pytest.mark.parametrize(("scenario", "planner", "seed"), CASES, ids=lambda v: str(v))
def test_plan_file_equals_the_pinned_one(scenario, planner, seed, tmp_path, capsys):
    new = _plan(scenario, planner, seed, tmp_path)
    capsys.readouterr()
    pinned = json.loads((PINNED / _name(scenario, planner, seed)).read_text())
    diffs = _differences(new, pinned)
    assert not diffs, f"{len(diffs)} differences, the first: " + "; ".join(diffs[:10])


def test_the_comparison_finds_a_changed_float_a_changed_list_and_a_missing_key():
    pinned = {"a": [1.0, 2.0], "b": {"c": "x"}, "time_s": 3.0}
    assert not _differences(_without_timings({**pinned, "time_s": 9.0}), _without_timings(pinned))
    assert not _differences({"a": [1.0 + 1e-14, 2.0], "b": {"c": "x"}}, _without_timings(pinned))
    assert _differences({"a": [1.0 + 1e-6, 2.0], "b": {"c": "x"}}, pinned)
    assert _differences({"a": [1.0], "b": {"c": "x"}}, pinned)
    assert _differences({"a": [1.0, 2.0], "b": {}}, pinned)
    assert _differences({"a": [1.0, 2.0], "b": {"c": 1}}, pinned)


def regenerate() -> None:
    """Writes the pinned plan files anew from the current planner."""
    import tempfile

    PINNED.mkdir(exist_ok=True)
    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            d = _plan(*case, Path(tmp))
        (PINNED / _name(*case)).write_text(json.dumps(d, indent=1, sort_keys=True) + "\n")
        print("wrote", PINNED / _name(*case))


if __name__ == "__main__":
    sys.exit(regenerate())
