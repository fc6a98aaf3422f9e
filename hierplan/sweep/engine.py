"""Running points: two executors behind one interface, and the sweep loop over them.

- :class:`SerialExecutor`: in this process, one point after another (what benchmarks use by
  default: their timings need an otherwise idle machine).
- :class:`DaskExecutor`: a Dask cluster: by default a ``distributed.LocalCluster`` of worker
  processes on this machine, one per core, one thread each (Drake, IPOPT and numpy have threads
  of their own); with ``scheduler=ADDRESS`` an existing cluster (``dask scheduler`` and
  ``dask worker``, or any deployment). Each point is one task; when a worker dies, Dask runs
  its task again on another (up to ``distributed.scheduler.allowed-failures`` times, then the
  point becomes an ``error`` row saying so).

Both yield ``(index, result)`` as tasks finish; a task that raised gives a :class:`TaskFailed`
instead of its result. :func:`run_sweep` does the points of a sweep not yet stored, stores each
row as it comes (:class:`~hierplan.sweep.store.ResultStore`) and reports progress;
:func:`map_points` just returns the rows in order (the benchmarks).
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from hierplan.sweep.points import Point, error_row, failed, run_point
from hierplan.sweep.progress import SweepProgress
from hierplan.sweep.store import ResultStore

WORKER_WAIT_S = 60.0
"""How long :class:`DaskExecutor` waits for a worker of an existing cluster."""
CONNECT_TIMEOUT_S = 15.0
"""How long :class:`DaskExecutor` tries to reach an existing scheduler."""


QUIET_WORKERS: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
"""Dask settings of the local cluster's workers: no statistical profiler (it samples the task's
stack every 10 ms), and the event loop's own chores (tick, system and memory monitors) once a
second instead of every 20-500 ms. Each of these takes the GIL from the point being planned; the
same plans took 10-35 % longer in a worker with Dask's defaults than in a plain process, and
as long with these (``docs/sweeps.md``). The same keys, as ``DASK_...`` environment variables,
quieten the workers of an existing cluster."""


class ClusterUnavailableError(RuntimeError):
    """The scheduler cannot be reached, or no worker joins it in time."""


@dataclass(frozen=True)
class TaskFailed:
    """A task that raised (or whose worker died too often): what was raised."""

    message: str


class Executor:
    """Runs a function over items; a context manager that releases its resources."""

    workers: int = 1

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], keys: Sequence[str] | None = None
    ) -> Iterator[tuple[int, Any]]:
        """``(index, fn(items[index]))`` as each finishes (a :class:`TaskFailed` for one that
        raised); ``keys`` name the tasks (unique, stable: for a cluster's books)."""
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def close(self) -> None:
        """Releases the executor's resources."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """One item after another in this process."""

    def map_unordered(self, fn, items, keys=None):  # noqa: ANN001, ANN201
        for i, item in enumerate(items):
            try:
                yield i, fn(item)
            except Exception as exc:  # noqa: BLE001 - a task's failure is a result
                yield i, TaskFailed(f"{type(exc).__name__}: {exc}")

    def describe(self) -> str:
        return "serial, in this process"


class DaskExecutor(Executor):
    """A Dask cluster: local worker processes, or an existing cluster at ``scheduler``.

    Args:
        scheduler: address of an existing scheduler (``tcp://host:port``); ``None`` starts a
            ``LocalCluster`` of this machine.
        workers: worker processes of the local cluster (default: one per core).
        quiet: keep Dask's own log messages below errors off the terminal.
    """

    def __init__(
        self, scheduler: str | None = None, workers: int | None = None, quiet: bool = True
    ) -> None:
        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        self._settings = None
        level = logging.ERROR if quiet else logging.WARNING
        if scheduler is None:
            n = workers or os.cpu_count() or 1
            # Held while the cluster lives: a worker restarted after a crash is spawned later.
            self._settings = dask.config.set(QUIET_WORKERS)
            try:
                self.cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # no fixed port (the dashboard needs bokeh)
                    silence_logs=level,
                )
                self.client = Client(self.cluster)
            except BaseException:
                self._settings.__exit__(None, None, None)
                raise
        else:
            if quiet:
                logging.getLogger("distributed").setLevel(level)
            try:
                self.client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ClusterUnavailableError(
                    f"cannot reach the scheduler at {scheduler}: {exc}"
                ) from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                self.client.close()
                raise ClusterUnavailableError(
                    f"no worker joined the scheduler at {scheduler} within {WORKER_WAIT_S:g} s"
                ) from None
        self.address = self.client.scheduler.address
        self.workers = len(self.client.scheduler_info(n_workers=-1)["workers"])

    def map_unordered(self, fn, items, keys=None):  # noqa: ANN001, ANN201
        from distributed import as_completed

        if not items:
            return
        token = uuid.uuid4().hex[:8]
        names = [f"{k}-{token}" for k in keys] if keys else None
        futures = self.client.map(fn, list(items), key=names, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for f in as_completed(futures):
            i = index[f.key]
            if f.status == "finished":
                yield i, f.result()
            else:
                exc = f.exception()
                yield i, TaskFailed(f"{type(exc).__name__}: {exc}")
            f.release()

    def worker_pids(self) -> dict[str, int]:
        """Process id of each worker, by address (for tests that stop one)."""
        return self.client.run(os.getpid)

    def describe(self) -> str:
        where = "local cluster" if self.cluster is not None else "cluster"
        return f"Dask {where} at {self.address}, {self.workers} worker(s)"

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self._settings is not None:
            self._settings.__exit__(None, None, None)
            self._settings = None


def make_executor(
    serial: bool = False, scheduler: str | None = None, workers: int | None = None
) -> Executor:
    """The executor of the command-line options ``--serial``, ``--scheduler``, ``--workers``."""
    if serial:
        return SerialExecutor()
    return DaskExecutor(scheduler=scheduler, workers=workers)


@dataclass(frozen=True)
class RunSummary:
    """What one run of a sweep did.

    Attributes:
        points: points of the sweep.
        stored_before: of these, rows already stored when the run began.
        ran: points run now.
        failed: of these, rows counted as failures (:func:`hierplan.sweep.points.failed`).
        errors: of these, rows with status ``error``.
        wall_s: wall time of the run.
    """

    points: int
    stored_before: int
    ran: int
    failed: int
    errors: int
    wall_s: float

    @property
    def complete(self) -> bool:
        return self.stored_before + self.ran == self.points


def run_sweep(
    points: Sequence[Point],
    store: ResultStore,
    executor: Executor,
    progress: SweepProgress | None = None,
    max_points: int | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> RunSummary:
    """Runs the points of ``points`` whose rows ``store`` lacks, storing each row as it comes.

    Args:
        points: the sweep's points (unique ids).
        store: where rows go.
        executor: how points run.
        progress: shows points done, failed and the time left.
        max_points: run at most this many (the rest stay to do).
        on_row: called with each row after it is stored.

    Returns:
        The :class:`RunSummary`. ``DIR/results.parquet`` is rewritten with the rows of
        ``points`` at the end, even when the run is interrupted.
    """
    t0 = time.perf_counter()
    done = store.done_ids()
    todo = [p for p in points if p.id not in done]
    stored_before = len(points) - len(todo)
    if max_points is not None:
        todo = todo[:max_points]
    if progress is not None:
        progress.start(len(points), stored_before)
    n_failed = n_errors = ran = 0
    try:
        for i, out in executor.map_unordered(run_point, todo, [f"point-{p.id}" for p in todo]):
            row = out if isinstance(out, dict) else error_row(todo[i], "worker", out.message)
            store.write(row)
            ran += 1
            n_failed += failed(row)
            n_errors += row["status"] == "error"
            if progress is not None:
                progress.row(row, todo[i].label())
            if on_row is not None:
                on_row(row)
    finally:
        if progress is not None:
            progress.close()
        store.consolidate(p.id for p in points)
    return RunSummary(len(points), stored_before, ran, n_failed, n_errors, time.perf_counter() - t0)


def map_points(points: Sequence[Point], executor: Executor) -> list[dict[str, Any]]:
    """The rows of ``points``, in their order (nothing stored)."""
    rows: list[dict[str, Any] | None] = [None] * len(points)
    for i, out in executor.map_unordered(run_point, points, [f"point-{p.id}" for p in points]):
        rows[i] = out if isinstance(out, dict) else error_row(points[i], "worker", out.message)
    return rows  # type: ignore[return-value]
