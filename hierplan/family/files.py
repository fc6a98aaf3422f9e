"""Writing a family to a directory: ``DIR/<name>.yaml`` per task and the index
``DIR/family.json``, each file written atomically (:func:`hierplan.io.write_atomic`), the index
last, so a reader that finds the index finds every file it lists.

``family.json`` (format ``hierplan.family/1``) holds the seed, the kinds, and per task its name,
kind, index, file, drawn parameters, start-goal distance and rotation, and its by-construction
conditions (``needed``, ``available``, ``holds``, ``meaning``). Keys are sorted, so the same
seed gives the same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hierplan.family.generate import FORMAT, Task
from hierplan.io import write_atomic, write_json_atomic

INDEX = "family.json"


def family_index(tasks: Sequence[Task], seed: int, kinds: Sequence[str]) -> dict[str, Any]:
    """The contents of ``family.json``."""
    return {
        "format": FORMAT,
        "seed": seed,
        "count": len(tasks),
        "kinds": list(kinds),
        "tasks": [t.index_entry() for t in tasks],
    }


def write_family(
    tasks: Sequence[Task], out: str | Path, seed: int, kinds: Sequence[str]
) -> list[Path]:
    """Writes the tasks' scenario files and the index into ``out``; the paths written, the
    index last."""
    out = Path(out)
    paths = [write_atomic(out / t.filename, t.text) for t in tasks]
    paths.append(write_json_atomic(out / INDEX, family_index(tasks, seed, kinds)))
    return paths
