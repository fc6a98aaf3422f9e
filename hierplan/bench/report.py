"""Output of the benchmark: the Markdown document with its tables (:class:`Report`, echoed to
stdout as it grows) and the numbered progress lines on stderr (:class:`Steps`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class Report:
    """The Markdown document being built and the lines printed.

    Attributes:
        sections: the document's pieces, in order.
        log: prints each piece as it comes.
        owner: the table (a name of :data:`~hierplan.bench.config.TABLES`) the next pieces
            belong to (``None``: the header and the closing line).
        owners: each section's owner.
    """

    sections: list[str] = field(default_factory=list)
    log: Callable[[str], None] = print
    owner: str | None = None
    owners: list[str | None] = field(default_factory=list)

    def _add(self, text: str) -> None:
        self.sections.append(text)
        self.owners.append(self.owner)
        self.log("\n" + text + "\n")

    def table(
        self, title: str, note: str, header: Sequence[str], rows: list[Sequence[Any]]
    ) -> None:
        lines = [f"### {title}", "", note, ""] if note else [f"### {title}", ""]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|")
        for r in rows:
            lines.append("| " + " | ".join(_cell(x) for x in r) + " |")
        self._add("\n".join(lines))

    def text(self, text: str) -> None:
        self._add(text)

    def header(self, text: str) -> None:
        """The document's header (owned by no table), not printed (the run prints it)."""
        self.sections.append(text)
        self.owners.append(None)


def _cell(x: Any) -> str:
    if x is None:
        return "*"
    if isinstance(x, float):
        if x >= 100:
            return f"{x:,.0f}"
        if x >= 10:
            return f"{x:.1f}"
        return f"{x:.2f}" if x >= 0.01 else f"{x:.3f}"
    if isinstance(x, int):
        return f"{x:,}"
    return str(x)


class Steps:
    def __init__(self, log: Callable[[str], None]) -> None:
        self.k = 0
        self.t0 = time.perf_counter()
        self.log = log

    def __call__(self, what: str) -> None:
        self.k += 1
        print(f"[{self.k:3d}] {time.perf_counter() - self.t0:8.1f} s  {what}", file=sys.stderr)


def replace_section(path: Path, name: str, text: str) -> None:
    """Writes ``text`` into the Markdown file ``path`` between the markers of section ``name``
    (``<!-- name:begin -->`` / ``<!-- name:end -->``), replacing what was there, or appending it;
    the rest of the file is kept. Atomic."""
    import re

    from hierplan.io import write_atomic

    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text.strip()}\n{end}\n"
    old = path.read_text(encoding="utf-8") if path.is_file() else ""
    marked = re.compile(rf"^{re.escape(begin)}$.*?^{re.escape(end)}$\n?", re.M | re.S)
    if marked.search(old):
        new = marked.sub(lambda _: block, old, count=1)
    else:
        new = (old.rstrip("\n") + "\n\n" if old.strip() else "") + block
    write_atomic(path, new)


def kept_sections(path: Path | None, names: Sequence[str]) -> str:
    """The marked sections ``names`` of the file at ``path`` as they stand (for a writer that
    rewrites the rest of the file), joined; empty when there are none."""
    if path is None or not path.is_file():
        return ""
    old = path.read_text(encoding="utf-8")
    out = []
    import re

    for name in names:
        begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
        m = re.search(rf"^{re.escape(begin)}$.*?^{re.escape(end)}$", old, re.M | re.S)
        if m:
            out.append(m.group(0) + "\n")
    return "\n".join(out)


def replace_tables(path: Path, sections: Sequence[str], header: str) -> None:
    """Writes the benchmark ``sections`` (each starting with its ``### title`` line) into the
    Markdown file ``path`` in place of the sections of the same title there, each of which runs
    to the next heading, ``<!--`` marker or ``Whole benchmark`` line; a section the file lacks
    goes before the first ``Whole benchmark`` line or marker (or at the end), and a missing
    file is ``header`` and the sections. The rest of the file is kept. Atomic."""
    from hierplan.io import write_atomic

    if not path.is_file():
        write_atomic(path, "\n\n".join([header, *sections]) + "\n")
        return
    lines = path.read_text(encoding="utf-8").split("\n")

    def ends(line: str) -> bool:
        return line.startswith(("#", "<!--", "Whole benchmark"))

    for text in sections:
        title = text.partition("\n")[0]
        new = text.strip("\n").split("\n") + [""]
        if title in lines:
            i = lines.index(title)
            j = next((k for k in range(i + 1, len(lines)) if ends(lines[k])), len(lines))
            lines[i:j] = new
        else:
            j = next(
                (k for k, line in enumerate(lines) if line.startswith(("<!--", "Whole bench"))),
                len(lines),
            )
            lines[j:j] = new
    write_atomic(path, "\n".join(lines))
