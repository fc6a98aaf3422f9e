"""Sweeps with real parts: a real Dask ``LocalCluster`` of two worker processes, a worker killed
in the middle of a sweep, a sweep process killed and resumed, a sweep stopped by a point budget
and resumed; every time the rows equal those of a serial run of the same points (timings and
the worker aside)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import dask
import pytest
from conftest import REPO
from sweep_helpers import comparable, write_config

from hierplan.cli import main
from hierplan.sweep.config import read_config
from hierplan.sweep.engine import (
    QUIET_WORKERS,
    DaskExecutor,
    SerialExecutor,
    map_points,
    run_sweep,
)
from hierplan.sweep.points import Point, row_columns, run_point
from hierplan.sweep.store import ResultStore


def _worker_settings(ex: DaskExecutor) -> list[dict]:
    def read() -> dict:
        return {key: dask.config.get(key) for key in QUIET_WORKERS}

    return list(ex.client.run(read).values())


BROKEN = Point(scenario="broken", source="broken.yaml", kind="", text="name: [\n")


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return write_config(tmp_path_factory.mktemp("sweep") / "push.yaml")


@pytest.fixture(scope="module")
def points(config):
    return read_config(config).points()


@pytest.fixture(scope="module")
def serial(points):
    """The serial run's rows of the points and of a point that cannot load."""
    rows = map_points([*points, BROKEN], SerialExecutor())
    assert [r["status"] for r in rows[:-1]] == ["success"] * len(points)
    assert all(r["valid"] for r in rows[:-1])
    return comparable(rows)


def test_a_row_has_every_column_and_a_point_that_raises_is_a_row(serial):
    row = run_point(BROKEN)
    assert list(row) == [name for name, _ in row_columns()]
    assert row["status"] == "error" and row["stage"] == "load"
    assert row["error"].startswith("ScenarioError: broken.yaml: line 2")
    assert serial[BROKEN.id] == comparable([row])[BROKEN.id]


def test_a_local_cluster_of_two_processes_gives_the_serial_rows(points, serial, tmp_path):
    store = ResultStore(tmp_path / "out")
    with DaskExecutor(workers=2) as ex:
        assert ex.workers == 2
        assert _worker_settings(ex) == [QUIET_WORKERS] * 2
        pids = set(ex.worker_pids().values())
        summary = run_sweep([*points, BROKEN], store, ex)
    assert summary.ran == len(points) + 1 and summary.errors == 1 and summary.complete
    rows = store.rows()
    assert comparable(rows) == serial
    workers = {int(r["worker"].rsplit(":", 1)[1]) for r in rows}
    assert workers <= pids and os.getpid() not in workers
    assert (tmp_path / "out" / "results.parquet").is_file()


def test_a_worker_killed_in_the_middle_of_a_sweep_loses_no_row(points, serial, tmp_path):
    store = ResultStore(tmp_path / "out")
    killed: dict = {}
    with DaskExecutor(workers=2) as ex:
        pids = ex.worker_pids()

        def kill_a_busy_worker_once_points_run() -> None:
            # polled, not from the rows: on a loaded machine the first row can reach this
            # process after the last point has finished
            t0 = time.monotonic()
            while not stop.is_set():
                busy = sorted(w for w, keys in ex.client.processing().items() if keys)
                if busy and time.monotonic() - t0 > 0.5:
                    killed["pid"] = pids[busy[0]]
                    os.kill(killed["pid"], signal.SIGKILL)
                    return
                time.sleep(0.01)

        stop = threading.Event()
        killer = threading.Thread(target=kill_a_busy_worker_once_points_run)
        killer.start()
        try:
            summary = run_sweep(points, store, ex)
        finally:
            stop.set()
            killer.join()
        # the worker started in place of the killed one is as quiet as the first ones
        assert killed, "no worker was running a point"
        ex.client.wait_for_workers(2, timeout=60)
        assert killed["pid"] not in ex.worker_pids().values()
        assert _worker_settings(ex) == [QUIET_WORKERS] * 2
    assert dask.config.get("distributed.worker.profile.enabled")  # this process's settings kept
    rows = store.rows()
    assert summary.ran == len(points) and summary.errors == 0, [r["error"] for r in rows]
    assert comparable(rows) == {k: v for k, v in serial.items() if k != BROKEN.id}


def test_a_sweep_stopped_by_a_point_budget_resumes_with_only_what_was_missing(
    points, serial, tmp_path
):
    store = ResultStore(tmp_path)
    first = run_sweep(points, store, SerialExecutor(), max_points=2)
    assert (first.ran, first.stored_before, first.complete) == (2, 0, False)
    done = store.done_ids()
    stamps = {i: (store.parts / f"{i}.parquet").stat().st_mtime_ns for i in done}
    ran = []
    second = run_sweep(points, store, SerialExecutor(), on_row=lambda r: ran.append(r["point_id"]))
    assert (second.ran, second.stored_before, second.complete) == (len(points) - 2, 2, True)
    assert set(ran) == {p.id for p in points} - done
    assert {i: (store.parts / f"{i}.parquet").stat().st_mtime_ns for i in done} == stamps
    assert comparable(store.rows()) == {p.id: serial[p.id] for p in points}
    third = run_sweep(points, store, SerialExecutor())
    assert third.ran == 0 and third.stored_before == len(points)


def test_a_killed_sweep_process_keeps_every_finished_row_and_resumes(
    config, points, serial, tmp_path, capsys
):
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "hierplan", "sweep", str(config), "--out", str(out), "--serial"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    store = ResultStore(out)
    try:
        deadline = time.monotonic() + 120
        while len(store.done_ids()) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        proc.kill()
        proc.wait()
    stored = store.done_ids()
    assert 2 <= len(stored) < len(points)
    assert comparable(store.rows()) == {i: serial[i] for i in stored}
    assert main(["sweep", str(config), "--out", str(out), "--serial", "--quiet"]) == 0
    line = capsys.readouterr().out
    assert f"{len(points) - len(stored)} run now" in line
    assert f"{len(stored)} stored before" in line
    assert comparable(store.rows()) == {p.id: serial[p.id] for p in points}


def test_the_commands_sweep_fresh_and_report(config, points, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--out", str(out), "--serial", "--max-points", "1"]) == 1
    capsys.readouterr()
    assert main(["sweep", str(config), "--out", str(out), "--serial", "--fresh"]) == 0
    assert f"{len(points)} run now" in capsys.readouterr().out
    assert main(["sweep-report", str(out)]) == 0
    text = capsys.readouterr().out
    assert (
        f"{len(points)} rows of {len(points)} points; swept: seed, surface_discretization" in text
    )
    assert f"| {len(points)} | {len(points)}/{len(points)} (100%) |" in text
    assert "### By surface_discretization" in text and "| 6 | 3 | 3/3 (100%) |" in text
    assert "### Failures by stage and reason\n\nNone." in text
    assert (out / "report.md").read_text() == text.rstrip("\n") + "\n"
    for name in ("success_seed.png", "success_surface_discretization.png", "times.png"):
        assert (out / "figures" / name).stat().st_size > 1000
    assert main(["sweep-report", str(tmp_path / "nothing")]) == 2


def test_a_directory_of_another_sweep_is_refused(config, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--out", str(out), "--serial", "--max-points", "1"]) == 1
    other = write_config(tmp_path / "other.yaml", seeds=(5,), discretizations=(6,))
    capsys.readouterr()
    assert main(["sweep", str(other), "--out", str(out), "--serial"]) == 2
    assert "holds rows of another sweep" in capsys.readouterr().err
    assert len(ResultStore(out).done_ids()) == 1


def test_the_documented_settings_for_an_existing_clusters_workers_are_the_local_ones():
    text = (REPO / "docs" / "sweeps.md").read_text()
    env = dict(re.findall(r"(DASK_[A-Z_]+)=(\S+)", text))
    given = dask.config.collect_env(env)
    assert {key: dask.config.get(key, config=given) for key in QUIET_WORKERS} == QUIET_WORKERS
