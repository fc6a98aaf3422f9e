"""Progress of a sweep on the terminal: points done, failed, the time left.

On a terminal a live ``rich`` bar shows the points done of all (rows stored by an earlier run
included), the failures so far and an estimate of the time left (the points left at the rate
points have been finishing in this run); failed points are printed above it. Elsewhere (a
pipe, a file) one plain line per finished point::

    [  3/40] ok    tumble, seed 2, surface_discretization 12       2.1 s  failed 0, ~74 s left
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

from hierplan.sweep.points import failed


def _mark(row: dict[str, Any]) -> str:
    if row.get("status") == "error":
        return "ERROR"
    return "FAIL " if failed(row) else "ok   "


def _why(row: dict[str, Any]) -> str:
    if row.get("status") == "error":
        return f"{row.get('stage')}: {row.get('error')}"
    if row.get("status") != "success":
        return f"{row.get('status')} at {row.get('stage')}: {row.get('reason')}"
    if row.get("valid") is False:
        return f"invalid plan ({row.get('violations')} violations)"
    if row.get("exec_success") is False:
        return f"execution: {row.get('exec_reason')}"
    return ""


def _seconds(row: dict[str, Any]) -> float:
    return sum(row.get(k) or 0.0 for k in ("plan_time_s", "check_time_s", "simulate_time_s"))


def _left(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    if seconds >= 120:
        return f"{seconds / 60:.0f} min"
    return f"{seconds:.0f} s"


class SweepProgress:
    """Shows a sweep's progress on ``stream`` (default ``sys.stderr``).

    Args:
        stream: where to write.
        live: draw the live bar; default: when ``stream`` is a terminal.
    """

    def __init__(self, stream: IO[str] | None = None, live: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.live = tty if live is None else live
        self.total = self.stored = self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self._progress = None
        self._task = None

    def start(self, total: int, stored: int) -> None:
        """A run of ``total`` points begins, ``stored`` of them already done."""
        self.total, self.stored = total, stored
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        line = f"{total} points, {stored} stored already, {total - stored} to do"
        if self.live:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            console = Console(file=self.stream)
            console.print(line)
            self._progress = Progress(
                TextColumn("sweep"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("failed {task.fields[failed]}"),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=console,
                transient=False,
            )
            self._progress.start()
            self._task = self._progress.add_task("sweep", total=total, failed=0)
            self._progress.update(self._task, completed=stored)
        else:
            print(line, file=self.stream, flush=True)

    def row(self, row: dict[str, Any], label: str) -> None:
        """A point finished with ``row``."""
        self.done += 1
        self.failed += failed(row)
        if self._progress is not None:
            self._progress.update(self._task, advance=1, failed=self.failed)
            if failed(row):
                self._progress.console.print(f"{_mark(row)} {label}: {_why(row)[:160]}")
            return
        n = self.stored + self.done
        rate = (time.perf_counter() - self.t0) / self.done
        left = rate * (self.total - n)
        why = _why(row)
        print(
            f"[{n:{len(str(self.total))}d}/{self.total}] {_mark(row)} {label:<48} "
            f"{_seconds(row):6.1f} s  failed {self.failed}, ~{_left(left)} left"
            + (f"  {why[:120]}" if why else ""),
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
