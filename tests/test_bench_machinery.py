"""``hierplan bench`` runs on the sweep machinery: the family benchmark's tasks are sweep points,
the paper tables' cells go through the same executors; serially by default, and a Dask
cluster gives the same counts and verdicts (timings aside)."""

from __future__ import annotations

from sweep_helpers import PUSH

import hierplan
from hierplan.bench.family import run_family
from hierplan.bench.tables import cell_a, run_cells
from hierplan.sweep.engine import DaskExecutor, SerialExecutor


def test_table_cells_on_a_local_cluster_equal_the_serial_ones():
    push = hierplan.load_scenario(PUSH)
    contact_path = hierplan.plan(push).contact_path
    cells = [(push, contact_path, k, 2, 0) for k in (2, 3)]
    done: list[str] = []

    def what(c):
        return f"{c[2]} poses"

    serial = run_cells(None, cell_a, cells, done.append, what)
    assert done == ["2 poses", "3 poses"]
    with DaskExecutor(workers=2) as ex:
        dask = run_cells(ex, cell_a, cells, done.append, what)
    assert sorted(done[2:]) == ["2 poses", "3 poses"]

    def timeless(rows):
        return [{k: v for k, v in r.items() if k != "time"} for r in rows]

    assert timeless(dask) == timeless(serial)
    assert all(r["check"] == "valid" and r["found"] == "2/2" for r in serial)


def test_the_family_benchmark_runs_its_tasks_as_sweep_points(tmp_path, capsys):
    out = tmp_path / "benchmarks.md"
    rows, section = run_family(1, seed=1, out=out, executor=SerialExecutor())
    (row,) = rows
    assert row.name == "slide-000" and row.kind == "slide"
    assert row.status == "success" and row.valid and row.time_s > 0
    assert "- Points run: serial, in this process (the sweep machinery" in section
    assert "\n- Calibration (measured at the start of this run" in section
    assert "each planned at the scenario defaults one after another" in section
    assert "<!-- family:begin -->" in out.read_text()
    assert "[  1/1] ok   slide-000" in capsys.readouterr().err


def test_every_table_runs_its_cells_serially_by_default():
    from pathlib import Path

    from hierplan.bench.config import BenchConfig
    from hierplan.bench.tables import table_2, table_a, table_b

    push = hierplan.load_scenario(PUSH)
    contact_path = hierplan.plan(push).contact_path
    cfg = BenchConfig(models=Path("models"), combined_cap_s=20.0)
    steps: list[str] = []
    ((k, a),) = table_a(push, contact_path, (2,), 1, cfg, steps.append)
    n_poses, ((d, b),) = table_b(push, contact_path, 2, (6,), cfg, steps.append)
    cells = table_2(push, contact_path, (2,), (6,), cfg, steps.append)
    assert (k, d, n_poses) == (2, 6, 2)
    assert a["check"] == b["check"] == "valid" and a["found"] == "1/1"
    assert b["programs"] > 0 and b["nodes"] > 0
    assert cells[(2, 6)]["check"] == "valid, valid"
    assert cells[(2, 6)]["comb_nodes"] > 0 and cells[(2, 6)]["hier_nodes"] > 0
    assert len(steps) == 4
