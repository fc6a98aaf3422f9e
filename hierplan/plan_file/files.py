"""Plan files on disk: the JSON text, atomic writing, reading with errors, timing-free copies.

:func:`write_plan` writes ``plan.json`` through :func:`hierplan.io.write_atomic`;
:func:`read_plan` reads one and checks every field
(:meth:`~hierplan.plan_file.document.Plan.from_dict`), naming the file, and reports a missing or
unreadable file or invalid JSON (with line and column) as a
:class:`~hierplan.plan_file.records.PlanFileError` too. :func:`strip_timings` drops the
wall-clock fields, so two runs with the same seed compare equal.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from hierplan.plan_file.document import Plan
from hierplan.plan_file.records import PlanFileError


def plan_to_json(plan: Plan) -> str:
    """The JSON text of a plan (two-space indent, fields in schema order, final newline)."""
    return json.dumps(plan.to_dict(), indent=2, allow_nan=False) + "\n"


def write_plan(path: str | os.PathLike[str], plan: Plan) -> Path:
    """Writes ``plan`` to ``path`` atomically (a temporary file, then ``os.replace``).

    Returns:
        The path written.
    """
    from hierplan.io import write_atomic

    return write_atomic(path, plan_to_json(plan))


def read_plan(path: str | os.PathLike[str]) -> Plan:
    """Reads and checks the structure of a plan file.

    Raises:
        PlanFileError: for a missing or unreadable file, invalid JSON (with line and column)
            and every malformed field (with its path in the file).
    """
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFileError(file, [("", "no such file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(file, [("", f"cannot read the file: {exc}")]) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            file, [(f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}")]
        ) from None
    return Plan.from_dict(data, file)


def strip_timings(d: Any) -> Any:
    """A copy of a plan dictionary without wall-clock fields (keys ending in ``time_s``).

    Two runs with the same seed give equal stripped dictionaries.
    """
    if isinstance(d, dict):
        return {k: strip_timings(v) for k, v in d.items() if not k.endswith("time_s")}
    if isinstance(d, list):
        return [strip_timings(v) for v in d]
    return d
