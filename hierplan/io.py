"""Writing output files so that a reader never sees half a file.

Every command that writes (figures, plans, recordings, benchmark tables) goes through
:func:`write_atomic`: the data goes to a temporary file in the target directory, which then
replaces the target in one ``os.replace``. A command that fails before that call leaves
nothing behind; one that fails during it leaves the old file (if any) untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_atomic(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Writes ``data`` to ``path`` atomically, creating the parent directories.

    Text is encoded as UTF-8. The file is flushed and synced before it replaces ``path``.

    Args:
        path: the target file.
        data: its whole content.

    Returns:
        The target path.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_atomic(d / "sub" / "a.txt", "hello").read_text()
    'hello'
    >>> sorted(p.name for p in (d / "sub").iterdir())
    ['a.txt']
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> Path:
    """Writes ``obj`` as indented, key-sorted JSON (with a final newline) via :func:`write_atomic`.

    >>> import tempfile, pathlib
    >>> p = write_json_atomic(pathlib.Path(tempfile.mkdtemp()) / "x.json", {"b": 1, "a": [2]})
    >>> p.read_text()
    '{\\n  "a": [\\n    2\\n  ],\\n  "b": 1\\n}\\n'
    """
    return write_atomic(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")
