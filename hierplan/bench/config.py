"""What a benchmark run does: :class:`BenchConfig` (scenarios, seeds, trials, the grids of
Sec. V's Tables I-III, the combined planner's cap, where to write, what runs the cells).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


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
