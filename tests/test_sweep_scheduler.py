"""A sweep on a separately started Dask cluster: a real ``dask scheduler`` and ``dask worker``
processes (two workers) on localhost, reached through ``hierplan sweep --scheduler``; the rows
equal those of a serial run."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest
from conftest import REPO
from sweep_helpers import comparable, write_config

from hierplan.cli import main
from hierplan.sweep.config import read_config
from hierplan.sweep.engine import SerialExecutor, map_points
from hierplan.sweep.store import ResultStore


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def cluster(tmp_path):
    """The address of a scheduler with two single-threaded workers, all separate processes."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{free_port()}"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    dask = [sys.executable, "-m", "dask"]
    log = (tmp_path / "cluster.log").open("w")
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1]]
                + ["--no-dashboard"],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )
        procs.append(
            subprocess.Popen(
                [*dask, "worker", address, "--nworkers", "2", "--nthreads", "1"]
                + ["--no-dashboard", "--local-directory", str(tmp_path / "workers")],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout="2s") as client:
                    client.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline or procs[0].poll() is not None:
                    raise
                time.sleep(0.2)
        yield address
    finally:
        for proc in reversed(procs):
            stop(proc)
        log.close()


def test_a_sweep_through_scheduler_gives_the_serial_rows(cluster, tmp_path, capsys):
    config = write_config(tmp_path / "push.yaml", seeds=(0, 1), discretizations=(6, 8))
    points = read_config(config).points()
    serial = comparable(map_points(points, SerialExecutor()))
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--out", str(out), "--scheduler", cluster]) == 0
    captured = capsys.readouterr()
    assert f"running on: Dask cluster at {cluster}, 2 worker(s)" in captured.err
    rows = ResultStore(out).rows()
    assert comparable(rows) == serial
    assert all(int(r["worker"].rsplit(":", 1)[1]) != os.getpid() for r in rows)


def test_a_scheduler_that_cannot_be_reached_is_bad_input(tmp_path, capsys, monkeypatch):
    from hierplan.sweep import engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    config = write_config(tmp_path / "push.yaml", seeds=(0,), discretizations=(6,))
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{free_port()}"
    assert main(["sweep", str(config), "--out", str(out), "--scheduler", address]) == 2
    assert f"--scheduler: cannot reach the scheduler at {address}" in capsys.readouterr().err
    assert not out.exists()
