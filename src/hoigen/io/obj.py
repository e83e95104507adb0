"""Wavefront OBJ geometry without trimesh: the ``v`` and ``f`` lines of a file as a ``TriangleMesh``.

Why not trimesh: importing it costs 0.3-0.4 s of a cold ``hoigen generate --object chair.obj`` on the
2-core CPU (it pulls in scipy.spatial, scipy.optimize and rtree), and an OBJ needs none of it. The
other formats (PLY, STL, GLB, glTF) still go through trimesh (``hoigen.io.mesh``).

What is read: ``v x y z [w | r g b]`` (the first three numbers), ``f a b c ...`` with ``a``, ``a/t``,
``a//n`` or ``a/t/n`` corners (only the vertex index is used; 1-based, or negative = counted back
from the vertices defined so far). A polygon of n corners becomes n - 2 triangles fanned from its
first corner, in the file's order. Everything else (``vt``, ``vn``, ``o``, ``g``, ``s``, ``usemtl``,
``mtllib``, ``l``, comments) is geometry the chain does not use and is skipped. Vertices stay in file
order and are not merged, as ``trimesh.load(..., process=False)`` keeps them for files without
texture corners (the same arrays to the bit on the 226 OBJ files of the data and the bundled room);
trimesh drops the unused vertices of a file whose corners name normals or texture points, and
splits quads in another order: the same surface.

Parsing is vectorised (numpy over the file's bytes, no Python loop over lines): the ``v`` and ``f``
lines are cut out with a byte mask and their numbers read by ``np.fromstring``. A malformed line is
reported by number (a slow pass that runs only then).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.triangle_mesh import TriangleMesh
from hoigen.io.untrusted import read_limited, shown

MAX_OBJ_BYTES = 1 << 30  # 1 GiB: a 1,000,000-face room is about 60 MB; the face limits come later
_LEADING_BLANKS = re.compile(rb"^[ \t]+", re.M)
_CORNER_TAIL = re.compile(rb"/[^\s]*")  # "/t/n" of a corner "a/t/n"
_BLANK = np.zeros(256, dtype=bool)  # a lookup table: is this byte whitespace
_BLANK[list(b" \t\r\n\v\f")] = True
NEWLINE, SLASH = ord("\n"), ord("/")


def _bad_line(data: bytes, kind: bytes, problem: str, path: Path) -> HoigenError:
    """The first line of ``kind`` that ``problem`` describes, by number (a slow pass, errors only)."""
    for number, line in enumerate(data.split(b"\n"), 1):
        fields = line.split()
        if not fields or fields[0] != kind:
            continue
        try:
            if len(fields) < 4:
                raise ValueError
            if kind == b"v":
                [float(t) for t in fields[1:4]]
            else:
                [int(t.split(b"/")[0]) for t in fields[1:]]
        except ValueError:
            return HoigenError(f"line {number}: {shown(line.decode('utf-8', 'replace'))} {problem}", path)
    return HoigenError(problem, path)


def _blocks(data: bytes) -> tuple[bytes, bytes, np.ndarray] | None:
    """The ``v`` lines' and the ``f`` lines' fields, each block one line per row ending in a
    newline, without the keyword; and, per ``f`` line, the number of ``v`` lines above it (F,).
    None when a line starts with a blank."""
    chars = np.frombuffer(data + b"\n", dtype=np.uint8)
    ends = np.flatnonzero(chars == NEWLINE)  # (L,) each line's newline
    starts = np.concatenate([[0], ends[:-1] + 1])
    if ((chars[starts] == ord(" ")) | (chars[starts] == ord("\t"))).any():
        return None
    padded = np.concatenate([chars, [NEWLINE]])  # a line's second byte, even for the last one
    second_blank = _BLANK[padded[starts + 1]] & (starts < ends)
    is_v = (chars[starts] == ord("v")) & second_blank
    is_f = (chars[starts] == ord("f")) & second_blank
    blocks = []
    for kind in (is_v, is_f):
        mask = np.repeat(kind, ends - starts + 1)  # every byte of those lines, newline included
        mask[starts[kind]] = False  # without the keyword
        blocks.append(chars[mask].tobytes())
    before = np.cumsum(is_v)[is_f]
    return blocks[0], blocks[1], before


def _fields(block: bytes) -> tuple[np.ndarray, np.ndarray, int]:
    """For a block of rows ending in newlines: each field's first byte offset (N,), each row's field
    count (R,), and R."""
    chars = np.frombuffer(block, dtype=np.uint8)
    blank = _BLANK[chars]
    first = np.flatnonzero(~blank & np.concatenate([[True], blank[:-1]]))
    ends = np.flatnonzero(chars == NEWLINE)
    counts = np.bincount(np.searchsorted(ends, first), minlength=len(ends))
    return first, counts, len(ends)


def _parse(block: bytes, dtype) -> np.ndarray | None:
    """Every whitespace-separated number of ``block`` (None when one is not a number of ``dtype``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # numpy's "could not be read to its end"
        try:
            return np.fromstring(block, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


def _vertices(block: bytes, data: bytes, path: Path) -> np.ndarray:
    """(V, 3) float64 of the ``v`` lines' fields."""
    first, counts, rows = _fields(block)
    if rows == 0:
        return np.zeros((0, 3))
    if counts.min() < 3:
        raise _bad_line(data, b"v", "is not a vertex (needs 3 coordinates)", path)
    values = _parse(block, np.float64)
    if values is None or len(values) != len(first):
        raise _bad_line(data, b"v", "is not a vertex (its coordinates must be numbers)", path)
    return values[(np.cumsum(counts) - counts)[:, None] + np.arange(3)]


def _corner_vertices(block: bytes, first: np.ndarray) -> np.ndarray | None:
    """The vertex number of each corner (N,) of an ``f`` block whose corners start at ``first``."""
    chars = np.frombuffer(block, dtype=np.uint8)
    slashes = np.flatnonzero(chars == SLASH)
    per = np.bincount(np.searchsorted(first, slashes, side="right") - 1, minlength=len(first))
    doubles = block.count(b"//")
    if len(slashes) == 0:
        step = 1  # "a"
    elif (per == 1).all():
        step = 2  # "a/t"
    elif (per == 2).all() and doubles == 0:
        step = 3  # "a/t/n"
    elif (per == 2).all() and doubles == len(first):
        step = 2  # "a//n"
    else:  # corners of mixed kinds: cut each corner's tail (slower)
        block, step = _CORNER_TAIL.sub(b"", block), 1
    values = _parse(block.replace(b"/", b" "), np.int64)
    if values is None or len(values) != len(first) * step:
        return None
    return values[::step]


def _faces(block: bytes, before: np.ndarray, data: bytes, path: Path) -> np.ndarray:
    """(F, 3) int64 zero-based triangles of the ``f`` lines' fields; ``before`` (F,) the number of
    vertices defined above each (for negative indices)."""
    first, counts, rows = _fields(block)
    if rows == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if counts.min() < 3:
        raise _bad_line(data, b"f", "is not a face (needs at least 3 corners)", path)
    index = None if (np.frombuffer(block, np.uint8)[first] == SLASH).any() else _corner_vertices(block, first)
    if index is None:  # a corner "/t" without its vertex, or not a number
        raise _bad_line(data, b"f", "is not a face (its corners must be vertex numbers)", path)
    if (index < 0).any():  # counted back from the vertices defined so far: -1 is the last one
        index = np.where(index < 0, index + np.repeat(before, counts) + 1, index)
    if (index < 1).any():
        raise HoigenError("a face refers to vertex 0 or to one before the first vertex", path)
    index = index - 1
    # fan: a polygon with corners c0..c(n-1) -> (c0, ci, ci+1) for i = 1..n-2, polygons in order
    tris = counts - 2
    poly = np.repeat(np.arange(rows), tris)
    i = np.arange(tris.sum()) - np.repeat(np.cumsum(tris) - tris, tris) + 1
    corner0 = (np.cumsum(counts) - counts)[poly]
    return np.stack([index[corner0], index[corner0 + i], index[corner0 + i + 1]], axis=1)


def read_obj(path: Path) -> TriangleMesh:
    """The triangles of the OBJ file ``path`` (vertices in file order, not merged).

    Raises
    ------
    HoigenError
        One line naming the file: unreadable or too large, a ``v`` line without 3 numbers, an ``f``
        line with fewer than 3 corners or a corner that is not a vertex number, an index of 0 or
        before the first vertex. Indices past the last vertex are ``hoigen.io.mesh``'s check.
    """
    data = read_limited(path, "the mesh file", MAX_OBJ_BYTES)
    blocks = _blocks(data)
    if blocks is None:  # indented lines (rare): unindent them first
        data = _LEADING_BLANKS.sub(b"", data)
        blocks = _blocks(data)
    v_block, f_block, before = blocks
    return TriangleMesh(_vertices(v_block, data, path), _faces(f_block, before, data, path))
