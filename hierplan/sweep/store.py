"""The rows of a sweep on disk: one Parquet part per finished point, written atomically.

Layout of a sweep directory ``DIR``:

- ``DIR/parts/<point id>.parquet``: one row each, written as the point finishes (to a temporary
  file, then moved into place: :func:`hierplan.io.write_atomic`), so a sweep stopped at any
  moment keeps every finished row and never a half-written one;
- ``DIR/results.parquet``: every row in one table, written when a run ends (the parts stay the
  truth: a stopped run leaves this file as the last finished run wrote it);
- ``DIR/sweep.json``: the manifest: what was asked (the config, the ids of its points).

The table (:meth:`ResultStore.table`) is the union of the parts, in the column order and types
of :func:`hierplan.sweep.points.row_columns` (columns a part lacks are null).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from hierplan.io import write_atomic, write_json_atomic
from hierplan.sweep.points import row_columns

MANIFEST = "sweep.json"
RESULTS = "results.parquet"
PARTS = "parts"
_TYPES = {"str": pa.string(), "int": pa.int64(), "float": pa.float64(), "bool": pa.bool_()}


def schema() -> pa.Schema:
    """The Parquet schema of a row."""
    return pa.schema([(name, _TYPES[kind]) for name, kind in row_columns()])


def _table_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


class ResultStore:
    """The rows of the sweep directory ``root`` (see the module docstring)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.parts = self.root / PARTS

    def done_ids(self) -> set[str]:
        """Ids of the points whose row is stored."""
        if not self.parts.is_dir():
            return set()
        return {p.stem for p in self.parts.glob("*.parquet")}

    def write(self, row: dict[str, Any]) -> Path:
        """Stores one row (atomically; a row of the same point is replaced)."""
        table = pa.Table.from_pylist([row], schema=schema())
        return write_atomic(self.parts / f"{row['point_id']}.parquet", _table_bytes(table))

    def table(self, ids: Iterable[str] | None = None) -> pa.Table:
        """The stored rows (only those of ``ids`` when given), sorted by point id."""
        want = None if ids is None else set(ids)
        files = sorted(self.parts.glob("*.parquet")) if self.parts.is_dir() else []
        tables = [pq.read_table(f) for f in files if want is None or f.stem in want]
        s = schema()
        if not tables:
            return s.empty_table()
        t = pa.concat_tables(tables, promote_options="permissive")
        columns = [
            t.column(f.name).cast(f.type) if f.name in t.column_names else pa.nulls(len(t), f.type)
            for f in s
        ]
        return pa.Table.from_arrays(columns, schema=s)

    def rows(self, ids: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """The stored rows as dictionaries."""
        return self.table(ids).to_pylist()

    def consolidate(self, ids: Iterable[str] | None = None) -> Path:
        """Writes ``DIR/results.parquet`` with the stored rows (atomically)."""
        return write_atomic(self.root / RESULTS, _table_bytes(self.table(ids)))

    def clear(self) -> None:
        """Removes every stored row, the results table and the manifest (``--fresh``)."""
        if self.parts.is_dir():
            shutil.rmtree(self.parts)
        for name in (RESULTS, MANIFEST):
            (self.root / name).unlink(missing_ok=True)

    def manifest(self) -> dict[str, Any] | None:
        """The manifest, or ``None`` when there is none."""
        path = self.root / MANIFEST
        if not path.is_file():
            return None
        return json.loads(path.read_text(encoding="utf-8"))

    def write_manifest(self, manifest: dict[str, Any]) -> Path:
        return write_json_atomic(self.root / MANIFEST, manifest)
