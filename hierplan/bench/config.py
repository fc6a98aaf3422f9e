"""What a benchmark run does: :class:`BenchConfig` (scenarios, seeds, trials, the grids of
Sec. V's Tables I-III, the combined planner's cap, where to write, what runs the cells).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

TABLES = ("e2e", "Ia", "Ib", "II", "IIIa", "IIIb", "targets")
"""The tables of a run, in the document's order: ``e2e`` the end-to-end plans (always run:
the others hold their contact paths fixed; shown when asked for), ``Ia``/``IIIa`` the
object-pose graphs, ``Ib``/``IIIb`` the robot-contact graphs, ``II`` combined against
hierarchical, ``targets`` the speed targets (its rows taken from tables not run are left out).
"""


@dataclass
class BenchConfig:
    """What to run.

    Attributes:
        models: directory with ``tumble.yaml`` and ``shelf.yaml``.
        seed: seed of the end-to-end runs and of trial 0.
        trials_ia: trials averaged in Table Ia (the paper: 3).
        trials: trials averaged in the other tables.
        combined_cap_s: time budget of the combined planner per Table II cell.
        quick: a small grid (for a smoke run): fewer cells.
        out: the Markdown file to write (``None``: none).
        command: the command line, for the header.
        executor: runs the cells of each table
            (:class:`~hierplan.sweep.engine.Executor`; ``None``: serially in this process).
        tables: the tables to run (names of :data:`TABLES`); ``None``: all of them, the whole
            document. With a selection only those tables are made, and written into ``out``
            in place of the same tables there, the rest of the file kept.
        fingers_discretization: the three-finger target's discretisation (and its two-finger
            reference's).
        four_fingers_discretization: the four-finger target's discretisation.
        fingers_caps_s: time limits of the three- and four-finger plans.
        process_runs: runs of ``hierplan plan`` as a process (the median is the figure).
    """

    models: Path
    seed: int = 0
    trials_ia: int = 3
    trials: int = 1
    combined_cap_s: float = 300.0
    quick: bool = False
    out: Path | None = None
    command: str = ""
    tumble_poses: tuple[int, ...] = (5, 10, 15)
    shelf_poses: tuple[int, ...] = (3, 5, 10)
    discretizations: tuple[int, ...] = (12, 20, 40)
    table2_poses: tuple[int, ...] = (5, 10)
    executor: Any = None
    tables: tuple[str, ...] | None = None
    fingers_discretization: int = 40
    four_fingers_discretization: int = 12
    fingers_caps_s: tuple[float, float] = (300.0, 60.0)
    process_runs: int = 3

    def runs(self, table: str) -> bool:
        """Whether the run makes ``table`` (a name of :data:`TABLES`)."""
        return self.tables is None or table in self.tables
