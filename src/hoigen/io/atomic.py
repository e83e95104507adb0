"""Atomic file writes: a temporary file beside the destination, renamed over it on success."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; on success it replaces ``path`` (``os.replace``).

    On an exception the temporary file is removed and ``path`` is left as it was. The file gets
    the mode of the file it replaces, or 0o644.
    """
    path = Path(path)
    keep = path.stat().st_mode & 0o777 if path.exists() else 0o644  # mkstemp would leave 0o600
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        kw = {} if "b" in mode else {"encoding": "utf-8", "newline": "\n"}
        with os.fdopen(fd, mode, **kw) as f:
            yield f
        os.chmod(tmp, keep)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_texts(folder: str | os.PathLike, texts: dict[str, str]) -> None:
    """Each ``name -> text`` of ``texts`` written atomically into ``folder`` (a report's files)."""
    for name, text in texts.items():
        with atomic_write(Path(folder) / name, "w") as f:
            f.write(text)
