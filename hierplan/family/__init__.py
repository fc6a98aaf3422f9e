"""A seeded family of everyday planar tasks (``docs/family.md``): the regression suite that
every planner change is measured on, reported as success rates rather than one lucky run.

Six kinds, in this order: ``slide`` (push a box along a table), ``tip`` (tip a standing box onto
its side), ``step_up`` (put a box up onto a low step), ``carry`` (carry a box past low blocks),
``shelf`` (take a box off a slippery shelf onto a table) and ``roll`` (roll a regular polygon over
one face). Each task is a normal scenario file whose parameters are drawn from ranges a person
would write, and which is feasible by construction: the physical conditions of
:mod:`hierplan.family.kinds` hold, and its start and goal are valid
(:func:`hierplan.problem.start_goal_problems`).

The package, bottom to top:

- :mod:`~hierplan.family.ranges`: the ranges, margins and rounding.
- :mod:`~hierplan.family.physics`: the conditions (grasp, push, drag, turning about a pivot).
- :mod:`~hierplan.family.scene`: scenes of blocks and their YAML text.
- :mod:`~hierplan.family.kinds`: one builder per kind.
- :mod:`~hierplan.family.generate`: :class:`Task`, :func:`generate_family`.
- :mod:`~hierplan.family.files`: :func:`write_family` (``hierplan family``).
"""

from hierplan.family.files import family_index, write_family
from hierplan.family.generate import KINDS, Task, generate_family, generate_task, parse_kinds
from hierplan.family.physics import Condition

__all__ = [
    "KINDS",
    "Condition",
    "Task",
    "family_index",
    "generate_family",
    "generate_task",
    "parse_kinds",
    "write_family",
]
