"""BVH motion files: reader, writer and the channel <-> rotation-matrix conversion.

Conventions (see docs/contracts.md): right-handed, +Y up, metres (the file's own unit is kept: no
scaling happens here), seconds. Rotation matrices act on column vectors. Degrees and Euler angles
appear only here, at the BVH boundary. A joint's local rotation is the product of its rotation
channels in file order, ``R = R_a R_b R_c`` for ``CHANNELS ... Arotation Brotation Crotation``
(intrinsic, as ``hoigen.geometry.rotations.euler_to_mat``), and
``child_world = parent_world * T(offset) * R``. A joint's position channels replace the matching
components of its OFFSET (SAMP's root: OFFSET 0 and absolute Xposition/Yposition/Zposition).

Joints are stored parents-before-children (the file's depth-first order); ``parents[root] = -1``.
``motion`` holds the raw channel values (T, C) in file order: joint by joint, each joint's
channels in its CHANNELS order. Joint names are single whitespace-free tokens.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.kinematics import validate_parents
from hoigen.geometry.rotations import axis_angle_to_mat, mat_to_euler
from hoigen.io.atomic import atomic_write
from hoigen.io.untrusted import check_path, read_limited

EulerOrder = Literal["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
_MOTION_RE = re.compile(r"^[ \t]*MOTION\b", re.MULTILINE)
# bounds on the file's numbers: an offset or position past 1e6 (10 km in centimetres) or an angle past
# a million degrees is garbage, and squaring or chaining such numbers overflows float64 downstream
MAX_CHANNEL_VALUE = 1e6
# a frame time outside these is no motion capture (1 MHz to a frame an hour); 1 / 1e-320 overflows
FRAME_TIME_RANGE = (1e-6, 3600.0)
# the longest SAMP clip is under 1 MB; an hour of 120 Hz capture of a 60-joint skeleton is ~500 MB
MAX_BVH_BYTES = 512 * 2**20


@dataclass(eq=False)
class Bvh:
    """A BVH skeleton and its motion.

    Attributes
    ----------
    names : list of str
        Joint names (J,), unique, parents before children.
    parents : np.ndarray
        (J,) int64, parent index per joint, -1 for a root.
    offsets : np.ndarray
        (J, 3) float64, OFFSET of each joint in its parent's frame (file units).
    channels : list of list of str
        Per joint its channel names in file order (canonical spelling, e.g. "Yrotation").
    end_sites : list
        Per joint None or the (3,) float64 OFFSET of its End Site.
    frame_time : float
        Seconds per frame.
    motion : np.ndarray
        (T, C) float64 raw channel values (degrees, file units), C = total channel count.
    """

    names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    channels: list[list[str]]
    end_sites: list[np.ndarray | None]
    frame_time: float
    motion: np.ndarray
    _starts: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.parents = validate_parents(self.parents)
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(len(self.names), 3)
        self.motion = np.asarray(self.motion, dtype=np.float64)
        unknown = [c for ch in self.channels for c in ch if c.lower() not in _CANONICAL]
        if unknown:
            raise ValueError(f"unknown BVH channel names {unknown[:3]}")
        self.channels = [[_CANONICAL[c.lower()] for c in ch] for ch in self.channels]
        self.end_sites = [
            None if e is None else np.asarray(e, dtype=np.float64).reshape(3) for e in self.end_sites
        ]
        J = len(self.names)
        if not (len(self.parents) == len(self.channels) == len(self.end_sites) == J):
            raise ValueError("names, parents, channels and end_sites must all have one entry per joint")
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        self._starts = np.concatenate([[0], np.cumsum(counts)])  # (J+1,) first column of each joint
        if self.motion.ndim != 2 or self.motion.shape[1] != self._starts[-1]:
            raise ValueError(f"motion must be (T, {self._starts[-1]}), got {self.motion.shape}")

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.motion.shape[0])

    @property
    def num_joints(self) -> int:
        """Number of joints J (End Sites are not joints)."""
        return len(self.names)

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``, snapped to the nearest integer when within 1e-5
        relative (files store e.g. 0.03333333 for 30 fps)."""
        f = 1.0 / self.frame_time
        return float(round(f)) if round(f) > 0 and abs(f - round(f)) < 1e-5 * f else f

    def joint_channels(self, j: int) -> slice:
        """Columns of ``motion`` that hold joint ``j``'s channels."""
        return slice(int(self._starts[j]), int(self._starts[j + 1]))

    def local_rotations(self) -> np.ndarray:
        """Local joint rotations from the rotation channels.

        Returns
        -------
        np.ndarray
            (T, J, 3, 3) float64; ``R = R_a R_b R_c`` in channel order, identity for a joint
            without rotation channels.
        """
        T, J = self.num_frames, self.num_joints
        out = np.broadcast_to(np.eye(3), (T, J, 3, 3)).copy()
        groups: dict[str, tuple[list[int], list[list[int]]]] = {}  # axis order -> (joints, columns)
        for j, ch in enumerate(self.channels):
            cols = [int(self._starts[j]) + i for i, c in enumerate(ch) if c in ROTATION_CHANNELS]
            if cols:
                order = "".join(ch[c - int(self._starts[j])][0] for c in cols)
                groups.setdefault(order, ([], []))[0].append(j)
                groups[order][1].append(cols)
        for order, (joints, cols) in groups.items():
            ang = np.deg2rad(self.motion[:, np.array(cols)])  # (T, Jg, k)
            r = axis_angle_to_mat(order[0], ang[..., 0])  # (T, Jg, 3, 3)
            for k in range(1, len(order)):
                r = r @ axis_angle_to_mat(order[k], ang[..., k])
            out[:, joints] = r
        return out

    def local_translations(self) -> np.ndarray:
        """Local joint translations: the OFFSET, with position channels replacing their component.

        Returns
        -------
        np.ndarray
            (T, J, 3) float64, file units.
        """
        out = np.broadcast_to(self.offsets, (self.num_frames, self.num_joints, 3)).copy()
        for j, ch in enumerate(self.channels):
            for i, c in enumerate(ch):
                if c in POSITION_CHANNELS:
                    out[:, j, POSITION_CHANNELS.index(c)] = self.motion[:, int(self._starts[j]) + i]
        return out

    @classmethod
    def from_rotations(
        cls,
        names: Sequence[str],
        parents: Sequence[int] | np.ndarray,
        offsets: np.ndarray,
        local_rot: np.ndarray,
        root_pos: np.ndarray,
        fps: float,
        order: EulerOrder = "YZX",
        end_sites: Sequence[np.ndarray | None] | None = None,
    ) -> Bvh:
        """Build a BVH from local rotation matrices and root positions.

        The root gets channels ``Xposition Yposition Zposition`` + the rotations in ``order``, the
        other joints the 3 rotations. Euler angles are unwrapped over time: each frame takes, of
        the two Euler solutions and their 360-degree shifts, the one nearest the previous frame.

        Parameters
        ----------
        names : sequence of str
            (J,) unique joint names.
        parents : sequence of int
            (J,) parent indices, parents before children, exactly one root (-1).
        offsets : np.ndarray
            (J, 3) bone offsets (the root's is written as its OFFSET; its position channels win).
        local_rot : np.ndarray
            (T, J, 3, 3) local rotations.
        root_pos : np.ndarray
            (T, 3) root positions (written as the root's position channels).
        fps : float
            Frames per second (> 0).
        order : {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"}
            Euler channel order.
        end_sites : sequence, optional
            Per joint None or a (3,) End Site offset; default: leaves get half their own offset.

        Returns
        -------
        Bvh
        """
        if order not in EULER_ORDERS:
            raise ValueError(f"order must be one of {EULER_ORDERS}, got {order!r}")
        parents = validate_parents(parents)
        if int(np.sum(parents < 0)) != 1:
            raise ValueError("from_rotations needs exactly one root joint")
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        local_rot = np.asarray(local_rot, dtype=np.float64)
        root_pos = np.asarray(root_pos, dtype=np.float64)
        J = len(names)
        T = local_rot.shape[0]
        if local_rot.shape != (T, J, 3, 3) or root_pos.shape != (T, 3):
            raise ValueError(
                f"expected local_rot (T, {J}, 3, 3) and root_pos (T, 3), got "
                f"{local_rot.shape} and {root_pos.shape}"
            )
        offsets = np.asarray(offsets, dtype=np.float64).reshape(J, 3)
        eul = np.rad2deg(unwrap_euler(mat_to_euler(local_rot, order), order))  # (T, J, 3) degrees
        rot_names = [f"{a}rotation" for a in order]
        cols, channels = [], []
        for j in range(J):
            if parents[j] < 0:
                cols.append(root_pos)
                channels.append(list(POSITION_CHANNELS) + rot_names)
            else:
                channels.append(list(rot_names))
            cols.append(eul[:, j])
        if end_sites is None:
            is_parent = np.zeros(J, dtype=bool)
            is_parent[parents[parents >= 0]] = True
            end_sites = [None if is_parent[j] else 0.5 * offsets[j] for j in range(J)]
        motion = np.concatenate(cols, axis=1) if T else np.zeros((0, 3 * J + 3))  # (T, 3J+3)
        return cls(list(names), parents, offsets, channels, list(end_sites), 1.0 / fps, motion)


def unwrap_euler(euler: np.ndarray, order: str) -> np.ndarray:
    """Make Euler angles continuous over time (axis 0).

    For each frame, of the two equivalent solutions ``(a, b, c)`` and ``(a+pi, pi-b, c+pi)`` (valid
    for any order of three distinct axes), each shifted by multiples of 2 pi, the one nearest the
    previous frame is kept. The first frame is unchanged.

    Parameters
    ----------
    euler : np.ndarray
        (T, ..., 3) radians.
    order : str
        Axis order (only checked: the alternative solution does not depend on it).

    Returns
    -------
    np.ndarray
        (T, ..., 3) radians, same rotations.
    """
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"order must be a permutation of XYZ, got {order!r}")
    euler = np.asarray(euler, dtype=np.float64)
    out = euler.copy()
    two_pi = 2.0 * np.pi
    for t in range(1, euler.shape[0]):
        prev, e = out[t - 1], euler[t]
        alt = np.stack([e[..., 0] + np.pi, np.pi - e[..., 1], e[..., 2] + np.pi], axis=-1)
        best, best_d = None, None
        for cand in (e, alt):
            cand = cand + two_pi * np.round((prev - cand) / two_pi)  # nearest 2 pi shift per angle
            d = np.abs(cand - prev).sum(axis=-1, keepdims=True)
            if best is None:
                best, best_d = cand, d
            else:
                best = np.where(d < best_d - 1e-12, cand, best)
        out[t] = best
    return out


# ----------------------------------------------------------------------------------------- reading


class _Tokens:
    """Header tokens with their line numbers, for messages."""

    def __init__(self, text: str):
        self.tok: list[str] = []
        self.line: list[int] = []
        for n, ln in enumerate(text.splitlines(), 1):
            parts = ln.split()
            self.tok.extend(parts)
            self.line.extend([n] * len(parts))
        self.i = 0

    def where(self) -> str:
        if self.i < len(self.tok):
            return f"line {self.line[self.i]}"
        return "end of HIERARCHY"

    def next(self, what: str) -> str:
        if self.i >= len(self.tok):
            raise _ParseError(
                f"file ends inside HIERARCHY while expecting {what} (truncated? missing MOTION?)"
            )
        self.i += 1
        return self.tok[self.i - 1]

    def expect(self, word: str) -> None:
        at = self.where()
        t = self.next(repr(word))
        if t.lower() != word.lower():
            raise _ParseError(f"expected {word!r} at {at}, found {_short(t)!r}")

    def number(self, what: str) -> float:
        at = self.where()
        t = self.next(what)
        try:
            v = float(t)
        except ValueError:
            raise _ParseError(f"expected a number ({what}) at {at}, found {_short(t)!r}") from None
        if not np.isfinite(v):
            raise _ParseError(f"non-finite {what} {_short(t)!r} at {at}")
        if abs(v) > MAX_CHANNEL_VALUE:
            raise _ParseError(f"{what} {_short(t)!r} at {at} is beyond +-{MAX_CHANNEL_VALUE:g}")
        return v


class _ParseError(Exception):
    pass


def _short(s: str, n: int = 40) -> str:
    s = s.encode("unicode_escape").decode("ascii")
    return s if len(s) <= n else s[:n] + "..."


def _parse_hierarchy(text: str):
    tk = _Tokens(text)
    tk.expect("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[list[str] | None] = []  # None until the joint's CHANNELS line
    end_sites: list[np.ndarray | None] = []
    seen: set[str] = set()
    stack: list[int] = []  # open joint blocks (joint index)
    while True:
        if not stack:  # top level: another ROOT, or done
            if tk.i >= len(tk.tok):
                break
            at = tk.where()
            t = tk.next("ROOT")
            if t == "}":
                raise _ParseError(f"unbalanced braces: '}}' without a matching '{{' at {at}")
            if t.upper() != "ROOT":
                raise _ParseError(f"expected 'ROOT' at {at}, found {_short(t)!r}")
            parent = -1
        else:
            if tk.i >= len(tk.tok):
                raise _ParseError(
                    f"HIERARCHY ends with {len(stack)} joint block(s) still open "
                    "(unbalanced braces, truncated file or missing MOTION)"
                )
            at = tk.where()
            t = tk.next("'}'")
            up = t.upper()
            j = stack[-1]
            if t == "}":
                if offsets[j] is None:
                    raise _ParseError(f"joint {names[j]!r} has no OFFSET (block ends at {at})")
                stack.pop()
                continue
            if up == "OFFSET":
                if offsets[j] is not None:
                    raise _ParseError(f"joint {names[j]!r} has two OFFSETs ({at})")
                offsets[j] = tuple(tk.number(f"OFFSET of {names[j]!r}") for _ in range(3))
                continue
            if up == "CHANNELS":
                if channels[j] is not None:
                    raise _ParseError(f"joint {names[j]!r} has two CHANNELS lines ({at})")
                n = tk.number(f"channel count of {names[j]!r}")
                if n != int(n) or not 0 <= n <= 6:
                    raise _ParseError(f"bad channel count {n:g} for joint {names[j]!r} at {at}")
                ch = []
                for _ in range(int(n)):
                    cat = tk.where()
                    c = tk.next(f"a channel name of {names[j]!r}")
                    if c.lower() not in _CANONICAL:
                        raise _ParseError(
                            f"unknown channel name {_short(c)!r} for joint {names[j]!r} at {cat}"
                        )
                    if _CANONICAL[c.lower()] in ch:
                        raise _ParseError(f"channel {c!r} repeated for joint {names[j]!r} at {cat}")
                    ch.append(_CANONICAL[c.lower()])
                channels[j] = ch
                continue
            if up == "END":
                tk.expect("Site")
                tk.expect("{")
                tk.expect("OFFSET")
                site = np.array([tk.number(f"End Site OFFSET of {names[j]!r}") for _ in range(3)])
                tk.expect("}")
                if end_sites[j] is not None:
                    raise _ParseError(f"joint {names[j]!r} has two End Sites ({at})")
                end_sites[j] = site
                continue
            if up != "JOINT":
                if up == "MOTION":
                    raise _ParseError(
                        f"unbalanced braces: {len(stack)} joint block(s) not closed before MOTION"
                    )
                raise _ParseError(f"unexpected {_short(t)!r} at {at} inside joint {names[j]!r}")
            parent = j
        at = tk.where()
        name = tk.next("a joint name")
        if name in ("{", "}"):
            raise _ParseError(f"missing joint name at {at}")
        if name in seen:
            raise _ParseError(f"duplicate joint name {_short(name)!r} at {at}")
        seen.add(name)
        tk.expect("{")
        names.append(name)
        parents.append(parent)
        offsets.append(None)
        channels.append(None)
        end_sites.append(None)
        stack.append(len(names) - 1)
    if not names:
        raise _ParseError("HIERARCHY has no joints")
    channels = [c or [] for c in channels]
    return names, parents, np.array(offsets, dtype=np.float64), channels, end_sites


def _parse_motion(text: str, num_channels: int) -> tuple[float, np.ndarray]:
    tok = text.split()  # the one bulk split: "MOTION Frames: N Frame Time: dt v v v ..."
    head = [t.lower() for t in tok[:6]]
    if len(tok) < 6 or head[1] != "frames:" or head[3] != "frame" or head[4] != "time:":
        raise _ParseError("MOTION must start with 'Frames: N' and 'Frame Time: seconds' (truncated?)")
    try:
        frames = int(tok[2])
    except ValueError:
        raise _ParseError(f"bad frame count {_short(tok[2])!r}") from None
    try:
        frame_time = float(tok[5])
    except ValueError:
        raise _ParseError(f"bad Frame Time {_short(tok[5])!r}") from None
    if frames < 0:
        raise _ParseError(f"negative frame count {frames}")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise _ParseError(f"Frame Time must be a positive number, got {_short(tok[5])!r}")
    if not FRAME_TIME_RANGE[0] <= frame_time <= FRAME_TIME_RANGE[1]:
        lo, hi = FRAME_TIME_RANGE
        raise _ParseError(f"Frame Time {_short(tok[5])!r} is outside {lo:g} to {hi:g} seconds")
    values = tok[6:]
    if len(values) != frames * num_channels:
        per = f"{len(values) / max(frames, 1):.6g}"
        if num_channels and len(values) % num_channels == 0:
            got = f"{len(values) // num_channels} frames of {num_channels} values"
        else:
            got = f"{len(values)} values ({per} per frame)"
        raise _ParseError(
            f"Frames: {frames} x {num_channels} channels needs {frames * num_channels} values, found {got} "
            "(truncated file, wrong frame count or wrong number of values per frame)"
        )
    try:
        motion = np.array(values, dtype=np.float64).reshape(frames, num_channels)
    except (ValueError, OverflowError):
        for k, v in enumerate(values):
            try:
                float(v)
            except ValueError:
                raise _ParseError(f"non-numeric value {_short(v)!r} in frame {k // num_channels}") from None
        raise _ParseError("non-numeric values in MOTION") from None
    bad = ~(np.abs(motion) <= MAX_CHANNEL_VALUE)  # NaN compares False too
    if bad.any():
        f, c = np.argwhere(bad)[0]
        kind = "non-finite" if not np.isfinite(motion[f, c]) else f"beyond +-{MAX_CHANNEL_VALUE:g}:"
        raise _ParseError(f"{kind} value {motion[f, c]} in frame {f}, channel {c}")
    return frame_time, motion


def read_bvh(path: str | os.PathLike) -> Bvh:
    """Read a BVH file.

    Accepts any joint count, any per-joint channel order (0-6 channels, position channels
    anywhere), End Sites, CRLF or LF line ends, tabs. The MOTION block is converted in bulk.

    Parameters
    ----------
    path : str or path-like
        The ``.bvh`` file.

    Returns
    -------
    Bvh
        ``motion`` is (T, C) float64 in file order.

    Raises
    ------
    HoigenError
        Unreadable file, missing MOTION, bad header (unbalanced braces, duplicate joint names,
        unknown channel names, missing numbers), wrong value count, non-numeric or non-finite values.
    """
    path = check_path(path, "the BVH file")
    raw = read_limited(path, "the BVH file", MAX_BVH_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    try:
        m = _MOTION_RE.search(text)
        names, parents, offsets, channels, end_sites = _parse_hierarchy(
            text if m is None else text[: m.start()]
        )
        if m is None:
            raise _ParseError("no MOTION section (truncated file?)")
        num_channels = sum(len(c) for c in channels)
        frame_time, motion = _parse_motion(text[m.start() :], num_channels)
    except _ParseError as e:
        raise HoigenError(f"bad BVH: {e}", path) from None
    return Bvh(names, np.array(parents, dtype=np.int64), offsets, channels, end_sites, frame_time, motion)


# ----------------------------------------------------------------------------------------- writing


def _fmt(values: np.ndarray, precision: int) -> list[str]:
    """Fixed-point strings with trailing zeros (and a bare '.') dropped; '-0' becomes '0'."""
    out = []
    for v in np.asarray(values, dtype=np.float64).ravel().tolist():
        s = f"{v:.{precision}f}"
        if "." in s:
            s = s.rstrip("0").rstrip(".")
        out.append("0" if s == "-0" else s)
    return out


def _children(parents: np.ndarray) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def _format_bvh(bvh: Bvh, precision: int) -> str:
    kids = _children(bvh.parents)
    lines = ["HIERARCHY"]
    order: list[int] = []  # joints in written (depth-first) order
    # iterative depth-first walk; ("open", j) writes a joint's head, ("close", depth) a '}'
    todo: list[tuple[str, int, int]] = [
        ("open", r, 0) for r in reversed(np.flatnonzero(bvh.parents < 0).tolist())
    ]
    while todo:
        kind, j, depth = todo.pop()
        ind = "  " * depth
        if kind == "close":
            lines.append(ind + "}")
            continue
        order.append(j)
        lines.append(f"{ind}{'ROOT' if bvh.parents[j] < 0 else 'JOINT'} {bvh.names[j]}")
        lines.append(ind + "{")
        lines.append(f"{ind}  OFFSET {' '.join(_fmt(bvh.offsets[j], 6))}")
        if bvh.channels[j]:
            lines.append(f"{ind}  CHANNELS {len(bvh.channels[j])} {' '.join(bvh.channels[j])}")
        site = bvh.end_sites[j]
        if site is not None:
            lines += [
                f"{ind}  End Site",
                f"{ind}  {{",
                f"{ind}    OFFSET {' '.join(_fmt(site, 6))}",
                f"{ind}  }}",
            ]
        todo.append(("close", j, depth))
        todo.extend(("open", c, depth + 1) for c in reversed(kids[j]))
    cols = np.concatenate([np.arange(bvh._starts[j], bvh._starts[j + 1]) for j in order]).astype(np.int64)
    motion = bvh.motion[:, cols]  # (T, C) columns in written joint order
    lines += ["MOTION", f"Frames: {bvh.num_frames}", f"Frame Time: {bvh.frame_time:.8g}"]
    C = motion.shape[1]
    flat = _fmt(motion, precision)
    lines += [" ".join(flat[t * C : (t + 1) * C]) for t in range(bvh.num_frames)]
    return "\n".join(lines) + "\n"


def write_bvh(path: str | os.PathLike, bvh: Bvh, precision: int = 4) -> Path:
    """Write a BVH file atomically (``hoigen.io.atomic.atomic_write``).

    Joints are written depth-first (children in index order), which is the order ``read_bvh``
    returns; a ``Bvh`` whose joints are already depth-first reads back in the same order.

    Parameters
    ----------
    path : str or path-like
        Destination ``.bvh``; its folder must exist.
    bvh : Bvh
        The motion; all values must be finite.
    precision : int
        Decimals for the motion values (offsets get 6); trailing zeros are dropped.

    Returns
    -------
    Path
        The written path.
    """
    path = Path(path)
    if not (np.all(np.isfinite(bvh.motion)) and np.all(np.isfinite(bvh.offsets))):
        raise ValueError("BVH motion and offsets must be finite")
    if not (np.isfinite(bvh.frame_time) and bvh.frame_time > 0):
        raise ValueError(f"frame_time must be positive, got {bvh.frame_time}")
    for n in bvh.names:
        if not n or any(ch.isspace() for ch in n) or n in ("{", "}"):
            raise ValueError(f"joint name {n!r} cannot be written to BVH (empty, brace or whitespace)")
    text = _format_bvh(bvh, int(precision))
    with atomic_write(path, "w") as f:
        f.write(text)
    return path
