"""Reproduction of the paper's Tables Ia, Ib, II, IIIa and IIIb (``hierplan bench``).

For each paper scenario the hierarchical planner first plans from scratch with the scenario's
settings; its contact-state path is then held fixed, as in the paper ("Given this OCG path, we
varied ..."):

* **Ia / IIIa**: the object-pose stage alone on that path for each number of poses per state,
  averaged over ``trials`` seeds (3 for Table Ia, as the paper; 1 elsewhere by default).
* **Ib / IIIb**: the robot-contact stage alone, for each surface discretisation, on the pose
  path of the hierarchical plan made with ``ib_poses`` poses per state (15 for tumble, the
  paper's "used 15 OPS"; 5 for shelf).
* **II**: for each (poses per state, discretisation) cell, the hierarchical planner and the
  combined planner on the same contact path in the same run; hierarchical figures are OPG +
  RCG nodes and times (all attempts within the path), combined figures the combined graph's
  nodes and its time including pose sampling. The combined planner gets ``combined_cap_s`` per
  cell; unfinished cells are marked ``*`` as in the paper.

* **Speed targets**: this implementation's time targets beside the measured figures: cells of
  the tables above, the shelf planner on its fixed path, the tumble with three fingers at
  discretisation 40 against two fingers in the same run and with four fingers at 12, and
  ``hierplan plan models/tumble.yaml`` timed as a process against its stages' total.

``hierplan bench --tables Ib,II`` makes only the tables named
(:data:`~hierplan.bench.config.TABLES`; the end-to-end plans always run) and writes them in
place of the same tables of the file, keeping the rest.

Every plan made (end-to-end, each Table I/III cell, each Table II cell of both planners) is
checked by the independent validator (:mod:`hierplan.validate_plan`); the tables say so.
Results go to stdout as they come and to a Markdown file (``docs/benchmarks.md``) with the
machine, date, command and the machine's calibration (:mod:`~hierplan.bench.calibration`),
measured at the start of the run; the speed targets give each measured figure also in its
units, so that runs on different machines can be compared.

The files, lowest first:

* :mod:`~hierplan.bench.paper`: the paper's numbers of Tables I-III.
* :mod:`~hierplan.bench.config`: :class:`BenchConfig`, what a run does.
* :mod:`~hierplan.bench.machine`: the machine description of the header.
* :mod:`~hierplan.bench.calibration`: the two reference timings measured at the start of a run
  (a Clarabel solve of a fixed force program, a pymunk query), recorded in every header; the
  speed targets are stated in them too.
* :mod:`~hierplan.bench.report`: the Markdown document (:class:`Report`) and progress lines.
* :mod:`~hierplan.bench.check`: the validator's verdict on each plan (the *check* columns).
* :mod:`~hierplan.bench.tables`: the runs of each table on the fixed contact path.
* :mod:`~hierplan.bench.paper_tables`: :func:`run`, the whole paper-tables document.
* :mod:`~hierplan.bench.cli`: the command line (``hierplan bench``,
  ``benchmarks/paper_tables.py``).

Another benchmark (e.g. of task families) would be a file beside ``paper_tables.py`` with its
own runs beside ``tables.py``, sharing the config, report, machine and check files.
"""

from hierplan.bench.cli import add_arguments, main, run_cli
from hierplan.bench.config import BenchConfig
from hierplan.bench.machine import machine_description
from hierplan.bench.paper import PAPER_IA, PAPER_IB, PAPER_II, PAPER_IIIA, PAPER_IIIB
from hierplan.bench.paper_tables import run
from hierplan.bench.report import Report

__all__ = [
    "PAPER_IA",
    "PAPER_IB",
    "PAPER_II",
    "PAPER_IIIA",
    "PAPER_IIIB",
    "BenchConfig",
    "Report",
    "add_arguments",
    "machine_description",
    "main",
    "run",
    "run_cli",
]
