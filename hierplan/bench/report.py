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
    """The Markdown document being built and the lines printed."""

    sections: list[str] = field(default_factory=list)
    log: Callable[[str], None] = print

    def table(
        self, title: str, note: str, header: Sequence[str], rows: list[Sequence[Any]]
    ) -> None:
        lines = [f"### {title}", "", note, ""] if note else [f"### {title}", ""]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|")
        for r in rows:
            lines.append("| " + " | ".join(_cell(x) for x in r) + " |")
        text = "\n".join(lines)
        self.sections.append(text)
        self.log("\n" + text + "\n")

    def text(self, text: str) -> None:
        self.sections.append(text)
        self.log("\n" + text + "\n")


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
