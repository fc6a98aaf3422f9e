"""Terminal output of a planning run, through ``rich``: live stage progress and the summary table.

:class:`TerminalProgress` is a progress callback for :func:`hierplan.plan`. On a terminal it
shows a live bar of the run's time budget beside the stage that is running (``rich.progress``
redraws it) and prints a line when a stage finishes; on anything else (a pipe, a file, CI) it
writes only the plain lines, one per finished stage run::

        0.41 s  object_contact #1   ok   45 states, path of 9

:func:`summary_table` gives the per-stage table ``hierplan plan`` prints, as a ``rich`` table;
:func:`print_summary` prints it with the outcome lines (plain text when the stream is not a
terminal).
"""

from __future__ import annotations

import sys
from typing import IO, TYPE_CHECKING

from rich.console import Console
from rich.progress import Progress, ProgressColumn, Task, TextColumn
from rich.progress_bar import ProgressBar
from rich.table import Column, Table
from rich.text import Text

if TYPE_CHECKING:
    from hierplan.planners.result import PlanResult, ProgressEvent

STAGES = ("object_contact", "object_pose", "robot_contact")


def stage_line(event: ProgressEvent) -> str:
    """The plain line for a finished stage run.

    >>> from hierplan.planners.result import ProgressEvent
    >>> stage_line(ProgressEvent("object_pose", "done", 2, "51 nodes", 1.5, 600.0, True))
    '    1.50 s  object_pose    #2   ok   51 nodes'
    """
    mark = "ok  " if event.ok else "fail"
    head = f"{event.elapsed_s:8.2f} s  {event.stage:<14} #{event.attempt:<3} {mark} "
    return head + event.message


def _budget_used(task: Task) -> float:
    """Seconds of the run's budget used: at the stage's start, plus the time since."""
    return task.fields["base_s"] + (task.elapsed or 0.0)


class _BudgetBar(ProgressColumn):
    """The part of the run's time budget used so far, advancing with the clock."""

    def render(self, task: Task) -> ProgressBar:
        frac = min(1.0, _budget_used(task) / max(task.fields["limit_s"], 1e-9))
        return ProgressBar(total=1.0, completed=frac, width=20)


class _BudgetText(ProgressColumn):
    """Seconds used of the budget."""

    def __init__(self) -> None:
        super().__init__(table_column=Column(no_wrap=True))

    def render(self, task: Task) -> Text:
        return Text(f"{_budget_used(task):7.1f} s of {task.fields['limit_s']:g} s")


class TerminalProgress:
    """A progress callback: a line per finished stage run and, on a terminal, a live bar of the
    time budget used while a stage runs.

    Args:
        stream: where to write (default ``sys.stderr``).
        live: draw the live bar; default: when ``stream`` is a terminal.

    Call :meth:`close` (or use it as a context manager) when the run ends.
    """

    def __init__(self, stream: IO[str] | None = None, live: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        is_tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.live = is_tty if live is None else live
        self._progress: Progress | None = None
        self._task = None
        if self.live:
            console = Console(file=self.stream, force_terminal=True, highlight=False)
            self._progress = Progress(
                _BudgetBar(),
                _BudgetText(),
                TextColumn(
                    "{task.description}", table_column=Column(no_wrap=True, overflow="ellipsis")
                ),
                console=console,
                transient=True,
                refresh_per_second=5,
            )

    def __call__(self, event: ProgressEvent) -> None:
        if event.phase == "start":
            if self._progress is not None:
                self._start_bar(event)
            return
        line = stage_line(event)
        if self._progress is not None:
            self._progress.console.print(line, markup=False, highlight=False)
        else:
            self.stream.write(line + "\n")
            self.stream.flush()

    def _start_bar(self, event: ProgressEvent) -> None:
        progress = self._progress
        label = f"{event.stage} #{event.attempt}: {event.message}"
        fields = {"base_s": event.elapsed_s, "limit_s": event.time_limit_s}
        if self._task is None:
            progress.start()
            self._task = progress.add_task(label, total=None, **fields)
        else:
            progress.reset(self._task, total=None, description=label, **fields)

    def close(self) -> None:
        """Removes the live bar (nothing to do without one)."""
        if self._progress is not None and self._task is not None:
            self._progress.stop()
            self._task = None

    def __enter__(self) -> TerminalProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def summary_table(result: PlanResult) -> Table:
    """The per-stage table of a run: nodes, path nodes, programs, attempts and time per stage."""
    s = result.stats
    p = result.params
    table = Table(
        title=(
            f"{result.scenario.name}: {result.status.value} ({p.planner}, {p.poses_per_state} "
            f"poses per state, surface discretization {p.surface_discretization}, "
            f"seed {p.random_seed})"
        ),
        title_justify="left",
        box=None,
        pad_edge=False,
    )
    table.add_column("stage", justify="left")
    for name in ("nodes", "path nodes", "programs", "attempts", "time (s)"):
        table.add_column(name, justify="right")
    for name in STAGES:
        st = s.stage(name)
        programs = "" if st.programs_solved is None else str(st.programs_solved)
        table.add_row(
            name,
            str(st.nodes),
            str(st.path_nodes),
            programs,
            str(st.extra.get("attempts", "")),
            f"{st.time_s:.2f}",
        )
    combined = s.extra.get("combined")
    if combined:
        table.add_row(
            "combined",
            str(combined["nodes"]),
            str(combined["path_nodes"]),
            str(combined.get("programs_solved", "")),
            "",
            f"{combined['time_s']:.2f}",
        )
    table.add_row("total", "", "", "", "", f"{s.total_time_s:.2f}")
    return table


def margins_line(rc: object, asked: object = None) -> str:
    """``margins: friction 0.3, force 0.3, k 0.02 m g, 3 poses per transfer; smallest: friction
    0.313 (step 4), ...``: the margins the plan keeps (and those asked for when fewer held) and
    the smallest its steps' forces keep (empty when the result records none)."""
    m = getattr(rc, "margins", None)
    if m is None:
        return ""

    def text(x: object) -> str:
        if x.is_none:  # type: ignore[attr-defined]
            return "none (the paper's planner)"
        return (
            f"friction {x.friction:g}, force {x.force:g}, k {x.k:g} m g, "  # type: ignore[attr-defined]
            f"{x.transfer_poses} poses per transfer"  # type: ignore[attr-defined]
        )

    held = text(m)
    if asked is not None and asked != m:
        held = f"{held}; no plan kept {text(asked)}"
    low: dict[str, tuple[float, int]] = {}
    for i, st in enumerate(getattr(rc, "steps", ())):
        for kind, v in (st.margins or {}).items():
            if v is not None and (kind not in low or v < low[kind][0]):
                low[kind] = (v, i)
    kinds = [k for k in ("friction", "force", "k") if k in low]
    parts = [f"{k} {low[k][0]:.3f} (step {low[k][1]})" for k in kinds]
    return f"margins: {held}" + ("; smallest: " + ", ".join(parts) if parts else "")


def outcome_lines(result: PlanResult) -> list[str]:
    """The lines under the table: backtracks, and the plan's steps or why there is none."""
    lines = [f"backtracks: {result.stats.backtracks}"]
    if result:
        steps = result.robot_contact.steps
        kinds = {k: sum(st.kind == k for st in steps) for k in ("transit", "transfer")}
        lines.append(
            f"plan: {len(steps)} steps ({kinds['transit']} transits, {kinds['transfer']} transfers)"
        )
        from hierplan.quality import PlanQuality

        record = result.to_plan_file().extra.get("quality")  # computed with the plan file
        if record is not None:
            lines.append(PlanQuality.from_dict(record).summary())
        line = margins_line(result.robot_contact, result.scenario.planner.margin)
        if line:
            lines.append(line)
    else:
        lines.append(f"no plan: {result.failure.stage}: {result.failure.reason}")
    return lines


def print_summary(result: PlanResult, stream: IO[str] | None = None) -> None:
    """Prints :func:`summary_table` and :func:`outcome_lines` (plain text off a terminal)."""
    stream = stream if stream is not None else sys.stdout
    console = Console(file=stream, highlight=False, soft_wrap=True)
    console.print(summary_table(result))
    for line in outcome_lines(result):
        console.print(line, markup=False)
