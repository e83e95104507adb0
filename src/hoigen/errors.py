"""The one error type that the CLI turns into a one-line message and exit code 2."""

from __future__ import annotations

import re
from pathlib import Path

# what would break the one line: a user's file name or field value may hold newlines, NULs, escapes
_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")


def _escaped(char: re.Match) -> str:
    return repr(char.group())[1:-1]  # "\n" -> "\\n", "\x00" -> "\\x00"


class HoigenError(Exception):
    """A user-facing problem with an input: the message names the file and the problem, on one line
    (control characters in it are shown escaped, as repr shows them)."""

    def __init__(self, message: str, path: str | Path | None = None):
        self.path = None if path is None else Path(path)
        text = f"{path}: {message}" if path is not None else message
        super().__init__(_CONTROL.sub(_escaped, text))
