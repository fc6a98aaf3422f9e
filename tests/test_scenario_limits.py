"""The limits of scenario files: a hostile or mistaken file is refused at once.

Each limit (``hierplan.scenario.MAX_*``, ``BoundedLoader.max_int_digits``) has a file just past
it, refused with a message naming the file and where, well within a second (the node limit: in
the time PyYAML takes to compose that many nodes, about a second); the files at the limit
itself are read. The "billion laughs" file of the broken corpus
(``tests/scenarios/broken/billion_laughs.yaml``) is also timed through ``hierplan validate``.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest
from conftest import BROKEN, MODELS

from hierplan import scenario as sc
from hierplan.bounded_yaml import BoundedLoader
from hierplan.cli import main
from hierplan.problem import load_scenario, loads_scenario
from hierplan.scenario import ScenarioError, read_scenario_text

TUMBLE = (MODELS / "tumble.yaml").read_text()
FAST_S = 1.0  # "refused quickly": every refusal below takes well under this


def refused(text_or_path: str | Path, file: str = "f.yaml", within_s: float = FAST_S) -> list[str]:
    """The problems of a refused file or text, asserting that refusing took under ``within_s``."""
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        if isinstance(text_or_path, Path):
            load_scenario(text_or_path)
        else:
            loads_scenario(text_or_path, file)
    elapsed = time.perf_counter() - t0
    assert elapsed < within_s, f"refusing took {elapsed:.2f} s"
    return [str(p) for p in info.value.problems]


def test_a_billion_laughs_is_refused_within_a_second(capsys):
    path = BROKEN / "billion_laughs.yaml"
    t0 = time.perf_counter()
    assert main(["validate", str(path)]) == 2
    elapsed = time.perf_counter() - t0
    assert elapsed < FAST_S, f"validate took {elapsed:.2f} s"
    err = capsys.readouterr().err
    assert err == (
        f"{path}: line 7, column 8: refused: with its aliases expanded the document has more "
        f"than {sc.MAX_YAML_NODES} nodes\n"
    )


def test_aliases_within_the_node_limit_are_read():
    text = TUMBLE.replace("friction: 0.5", "friction: &mu 0.5", 1)
    s = read_scenario_text(text.replace("friction: 0.5", "friction: *mu", 1))
    assert s.obstacle("block").friction == s.obstacle("table").friction == 0.5


def test_more_nodes_than_the_limit_without_aliases():
    n = sc.MAX_YAML_NODES
    with pytest.raises(ScenarioError, match=r"x: unknown key"):  # read, then judged
        read_scenario_text(TUMBLE + "x: [" + "0, " * (n - 1000) + "]\n")
    (line,) = refused(TUMBLE + "x: [" + "0, " * n + "]\n", within_s=3.0)  # ~20,000 nodes/s
    assert line.endswith(f"refused: with its aliases expanded the document has more than {n} nodes")


def test_a_file_larger_than_the_limit(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(TUMBLE + "#" * (sc.MAX_FILE_BYTES - len(TUMBLE.encode())) + "\n")
    assert path.stat().st_size == sc.MAX_FILE_BYTES + 1
    assert refused(path) == [f"{path}: the file is larger than {sc.MAX_FILE_BYTES} bytes"]
    assert refused(path.read_text()) == [
        f"f.yaml: the text is larger than {sc.MAX_FILE_BYTES} bytes"
    ]
    at_limit = tmp_path / "at_limit.yaml"
    at_limit.write_text(TUMBLE + "#" * (sc.MAX_FILE_BYTES - len(TUMBLE.encode()) - 1) + "\n")
    assert load_scenario(at_limit, check_physics=False).name == "tumble"


def test_an_endless_file_is_refused(tmp_path):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero")
    assert refused(Path("/dev/zero")) == [
        f"/dev/zero: the file is larger than {sc.MAX_FILE_BYTES} bytes"
    ]


def test_nesting_deeper_than_the_limit():
    d = sc.MAX_YAML_DEPTH
    # The key x sits at level 2 of the document (the top mapping is level 1): d - 1 nested
    # lists fit under it, d do not.
    ok = TUMBLE + "x: " + "[" * (d - 1) + "]" * (d - 1) + "\n"
    with pytest.raises(ScenarioError, match=r"x: unknown key"):
        read_scenario_text(ok)
    (line,) = refused(TUMBLE + "x: " + "[" * d + "]" * d + "\n")
    assert line.endswith(f"refused: nested deeper than {d} levels")
    # Far deeper than Python's recursion limit: refused, no RecursionError.
    (line,) = refused(TUMBLE + "x: " + "[" * 10_000 + "]" * 10_000 + "\n")
    assert "nested deeper" in line


def test_integers_longer_than_the_limit():
    k = BoundedLoader.max_int_digits
    with pytest.raises(ScenarioError, match=r"gravity: must be finite, got an integer too large"):
        read_scenario_text(TUMBLE.replace("gravity: 9.81", "gravity: " + "9" * k))
    (line,) = refused(TUMBLE.replace("gravity: 9.81", "gravity: " + "9" * (k + 1)))
    assert re.fullmatch(
        rf"f\.yaml: line \d+, column 10: refused: an integer of {k + 1} characters, more than {k}",
        line,
    )


def regular_polygon(n: int, r: float) -> str:
    pts = [(r * math.cos(2 * math.pi * i / n), r * math.sin(2 * math.pi * i / n)) for i in range(n)]
    return "[" + ", ".join(f"[{x!r}, {y!r}]" for x, y in pts) + "]"


def test_polygons_with_more_vertices_than_the_limit():
    n = sc.MAX_POLYGON_VERTICES
    old = "[[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]"
    s = read_scenario_text(TUMBLE.replace(old, regular_polygon(n, 0.1)))
    assert s.object.polygon.n == n
    assert refused(TUMBLE.replace(old, regular_polygon(n + 1, 0.1))) == [
        f"f.yaml: object.vertices: has {n + 1} vertices, more than {n}"
    ]


def obstacles(k: int) -> str:
    rows = [
        f"  - {{name: o{i}, vertices: [[{i}, 5], [{i}.5, 5], [{i}.5, 6], [{i}, 6]], friction: 0.5}}"
        for i in range(k)
    ]
    return "\n".join(rows) + "\n"


def test_more_obstacles_than_the_limit():
    n = sc.MAX_OBSTACLES
    head, tail = TUMBLE.split("robot:")
    s = read_scenario_text(head + obstacles(n - 2) + "robot:" + tail)
    assert len(s.obstacles) == n
    assert refused(head + obstacles(n - 1) + "robot:" + tail) == [
        f"f.yaml: obstacles: has {n + 1} obstacles, more than {n}"
    ]
