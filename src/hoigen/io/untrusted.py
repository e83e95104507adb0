"""The boundary for data from outside: JSON documents, path strings and numbers, checked before use.

Every JSON document a user or a client hands over (a scene file, a jobs line, a request body) is
read by ``load_json``: its size, nesting depth and integer length are bounded before Python's
parser sees it (the parser recurses, and ``int()`` refuses long digit strings with a ValueError),
and NaN, Infinity and numbers past float range are refused, so every value that comes out is a
plain finite JSON value. ``read_limited`` reads a file named by a user only when it is a regular
file of bounded size (``/dev/zero`` would never end, a FIFO could block). ``check_path`` refuses the
strings that make a filesystem call raise
instead of answering (a NUL byte, a name past the system's limits, text that is not encodable)
and those that would break a one-line message (newlines, control characters). ``numbers``,
``finite_number`` and ``whole_number`` are the type, finiteness and range checks of fields.

Every problem is a one-line ``HoigenError`` naming ``where`` (the file, line or field).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError

# far past any real document: a scene file is a few kB, a jobs line well under 1 kB, and a request
# body is capped by the server (64 kB); a scene of 64 objects with long names is about 20 kB
MAX_JSON_BYTES = 16 * 2**20
# a scene file nests 4 deep (document, objects, object, placement); the decoder recurses once per
# level, so 100,000 levels exhaust Python's stack
MAX_JSON_DEPTH = 64
# the longest integer a field takes is a seed below 2**64 (20 digits); 40 digits always fit a float
MAX_INT_DIGITS = 40
# a path string: POSIX PATH_MAX is 4096 bytes and a name (one component) 255 bytes
MAX_PATH_BYTES = 4096
MAX_NAME_BYTES = 255
# a coordinate (metres) or an angle (degrees) past this is garbage: a room is tens of metres across,
# and squaring or chaining such numbers loses every digit or overflows downstream
MAX_NUMBER = 1e4
# a room mesh (hoigen.io.room): a scanned flat of a few rooms is a few million triangles and a few
# hundred MB of PLY; a room wider than this in metres is a unit mistake or a whole building
MAX_ROOM_BYTES = 1 << 30
MAX_ROOM_FACES = 5_000_000
MAX_ROOM_METRES = 25.0
# a string with one of these breaks a one-line message or a filesystem call
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def shown(value, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters: a value quoted in a one-line message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def json_depth(data: bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` in a JSON text, counted in one vectorised pass (no
    recursion; brackets inside string literals do not count).

    Exact for valid JSON, and never below the depth the decoder reaches before it stops at the
    first error: up to there the text is valid, so its strings and escapes are where they seem.
    """
    b = np.frombuffer(data, dtype=np.uint8)
    if not len(b):
        return 0
    at = np.arange(len(b))
    # a quote is escaped when an odd number of backslashes runs up to it
    last_plain = np.maximum.accumulate(np.where(b != ord("\\"), at, -1))
    run = np.concatenate([[0], at[:-1] - last_plain[:-1]])  # backslashes just before each byte
    quote = (b == ord('"')) & (run % 2 == 0)
    inside = (np.cumsum(quote) - quote) % 2 == 1  # after an odd number of opening quotes
    opens = np.isin(b, (ord("["), ord("{"))) & ~inside
    closes = np.isin(b, (ord("]"), ord("}"))) & ~inside
    return int(np.cumsum(opens.astype(np.int64) - closes).max(initial=0))


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text.lstrip('-')):,} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text[:40]} is past the float range")
    return value


def load_json(data: str | bytes, where, what: str = "JSON", max_bytes: int = MAX_JSON_BYTES):
    """Parse the untrusted JSON text ``data`` with bounded size, depth and integers.

    Returns the document (dicts, lists, str, int, finite float, bool, None). Raises a one-line
    HoigenError naming ``where``: past ``max_bytes``, nested deeper than ``MAX_JSON_DEPTH``, an
    integer longer than ``MAX_INT_DIGITS`` digits, NaN / Infinity / a float past float range, or
    not JSON (``what`` names the document: "JSON", "a jobs line", ...).
    """
    raw = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else bytes(data)
    if len(raw) > max_bytes:
        raise HoigenError(f"{what} is {len(raw):,} bytes; at most {max_bytes:,} are read", where)
    depth = json_depth(raw)
    if depth > MAX_JSON_DEPTH:
        raise HoigenError(f"{what} nests {depth:,} levels deep; at most {MAX_JSON_DEPTH} are read", where)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise HoigenError(f"{what} is not UTF-8 text (byte {e.start})", where) from None
    try:
        doc = json.loads(
            text, parse_int=_bounded_int, parse_float=_finite_float, parse_constant=_refuse_constant
        )
    except json.JSONDecodeError as e:
        at = f"line {e.lineno} column {e.colno}"
        raise HoigenError(f"{what} is not JSON ({e.msg} at {at})", where) from None
    except (ValueError, RecursionError) as e:  # the hooks' refusals; RecursionError: a last guard
        raise HoigenError(f"{what} is refused: {str(e)[:120] or type(e).__name__}", where) from None
    return doc


def check_path(value, what: str, where=None) -> Path:
    """The path string ``value`` (a field naming a file) as a Path, or a one-line HoigenError: not a
    string, empty, holding a NUL byte, newline or other control character, not encodable, or past
    the system's length limits. No filesystem call is made."""
    if isinstance(value, Path):
        value = str(value)
    if not isinstance(value, str) or not value:
        raise HoigenError(f"{what} must be a file path, got {shown(value)}", where)
    if _CONTROL.search(value):
        raise HoigenError(f"{what} {shown(value)} holds a control character (NUL, newline, ...)", where)
    try:
        encoded = os.fsencode(value)
    except UnicodeError:
        raise HoigenError(f"{what} {shown(value)} is not encodable as a file name", where) from None
    if len(encoded) > MAX_PATH_BYTES:
        raise HoigenError(f"{what} is {len(encoded):,} bytes long; at most {MAX_PATH_BYTES:,}", where)
    longest = max(len(part) for part in encoded.split(b"/"))
    if longest > MAX_NAME_BYTES:
        raise HoigenError(
            f"{what} {shown(value)} has a name of {longest} bytes; at most {MAX_NAME_BYTES}", where
        )
    return Path(value)


def read_limited(path: Path, what: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path`` of at most ``max_bytes``, or a one-line HoigenError
    naming it: missing or unreadable, not a regular file (a device, a FIFO, a folder), or larger."""
    try:
        # O_NONBLOCK: opening a FIFO with no writer returns at once instead of waiting for one
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise HoigenError(f"cannot read {what} ({e.strerror or e})", path) from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise HoigenError(f"{what} is not a regular file", path)
    with os.fdopen(fd, "rb") as f:
        if info.st_size > max_bytes:
            raise HoigenError(f"{what} is {info.st_size:,} bytes; at most {max_bytes:,} are read", path)
        try:
            data = f.read(max_bytes + 1)  # a file that grows while read stops here
        except OSError as e:
            raise HoigenError(f"cannot read {what} ({e.strerror or e})", path) from None
    if len(data) > max_bytes:
        raise HoigenError(f"{what} is over {max_bytes:,} bytes; at most {max_bytes:,} are read", path)
    return data


def check_text(value, what: str, where=None, most: int = 200) -> str:
    """A short one-line string field (an id, a name): a str of 1 to ``most`` bytes in UTF-8, with no
    control characters."""
    try:
        size = len(value.encode("utf-8")) if isinstance(value, str) else 0
    except UnicodeError:
        raise HoigenError(f"{what} {shown(value)} is not encodable text", where) from None
    if not 0 < size <= most:
        raise HoigenError(f"{what} must be text of 1 to {most} bytes, got {shown(value)}", where)
    if _CONTROL.search(value):
        raise HoigenError(f"{what} {shown(value)} holds a control character (NUL, newline, ...)", where)
    return value


def finite_number(value, what: str, where=None, lo: float = -math.inf, hi: float = math.inf) -> float:
    """A number field (int or float, not bool) as a float in ``[lo, hi]``, finite."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise HoigenError(f"{what} must be a number, got {shown(value)}", where)
    try:
        out = float(value)
    except OverflowError:
        raise HoigenError(f"{what} is past the float range", where) from None
    if not math.isfinite(out):
        raise HoigenError(f"{what} must be finite, got {shown(value)}", where)
    if not lo <= out <= hi:
        raise HoigenError(f"{what} must be in [{lo:g}, {hi:g}], got {shown(value)}", where)
    return out


def whole_number(value, what: str, where=None, lo: int = 0, hi: int | None = None) -> int:
    """A whole-number field (int, not bool) in ``[lo, hi]`` (``hi`` None: unbounded above)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise HoigenError(f"{what} must be a whole number, got {shown(value)}", where)
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise HoigenError(f"{what} must be a whole number {bound}, got {shown(value)}", where)
    return int(value)


def numbers(
    value, sizes: tuple[int, ...], what: str, where=None, bound: float = MAX_NUMBER
) -> tuple[float, ...]:
    """``"1,-2,90"`` (command-line text) or ``[1, -2, 90]`` (JSON) -> finite floats within
    ``+-bound``, as many as one of ``sizes``."""
    items = value.split(",") if isinstance(value, str) else value
    if not isinstance(items, list | tuple | np.ndarray) or len(items) not in sizes:
        sizes_text = " or ".join(map(str, sizes))
        raise HoigenError(f"{what} must be {sizes_text} comma-separated numbers, got {shown(value)}", where)
    out = []
    for v in items:
        try:
            if isinstance(v, bool) or not isinstance(v, str | int | float | np.integer | np.floating):
                raise TypeError
            out.append(float(v))
        except (TypeError, ValueError, OverflowError):
            raise HoigenError(f"{what} must be numbers, got {shown(value)}", where) from None
    if not all(map(math.isfinite, out)):
        raise HoigenError(f"{what} must be finite, got {shown(value)}", where)
    if not all(abs(v) <= bound for v in out):
        raise HoigenError(f"{what} must be within +-{bound:g}, got {shown(value)}", where)
    return tuple(out)
