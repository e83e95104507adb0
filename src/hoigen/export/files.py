"""Files of a ``MotionSequence``: 22-joint BVH and a self-describing ``.npz`` (written atomically).

Conventions (docs/contracts.md): right-handed, +Y up, metres, seconds; rotation matrices act on
column vectors and map a joint's local frame to the world; quaternions are xyzw with w >= 0.

The ``.npz`` layout (``NPZ_FORMAT`` 1; loads with ``allow_pickle=False``):

============  ==============  =====================================================
key           shape, dtype    content
============  ==============  =====================================================
positions     (T, 22, 3) f4   world joint positions
rotations     (T, 22, 3, 3)   world joint rotations (matrices), f4
quaternions   (T, 22, 4) f4   the same rotations as quaternions xyzw
root          (T, 4) f4       planar root (x, z, fx, fz)
labels        (T,) i8         action index per frame, -1 none
contacts      (T, 5) f4       pelvis, right wrist, left wrist, right ankle, left ankle
offsets       (22, 3) f8      bone offsets (child in the parent's frame at rest)
fps           () f8           frames per second
phase_names   (P,) str        phase names, in insertion order
phase_ranges  (P, 2) i8       inclusive (first, last) frame of each phase
joint_names   (22,) str       ``BODY_JOINTS``
parents       (22,) i8        ``BODY_PARENTS``
format        () i8           ``NPZ_FORMAT``
============  ==============  =====================================================

Extra arrays passed to ``write_npz`` are stored under their own names (``read_npz_extra``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, PELVIS, body_motion_to_bvh
from hoigen.errors import HoigenError
from hoigen.geometry.rotations import mat_to_quat
from hoigen.io.atomic import atomic_write
from hoigen.io.bvh import write_bvh

NPZ_FORMAT = 1
RESERVED_KEYS = (
    "positions", "rotations", "quaternions", "root", "labels", "contacts", "offsets", "fps",
    "phase_names", "phase_ranges", "joint_names", "parents", "format",
)  # fmt: skip


def check_sequence(seq: MotionSequence) -> None:
    """Raise ValueError unless the arrays of ``seq`` have the documented shapes and are finite."""
    T = seq.num_frames
    want = {
        "positions": (T, 22, 3),
        "rotations": (T, 22, 3, 3),
        "root": (T, 4),
        "labels": (T,),
        "contacts": (T, 5),
        "offsets": (22, 3),
    }
    for key, shape in want.items():
        value = np.asarray(getattr(seq, key))
        if value.shape != shape:
            raise ValueError(f"MotionSequence.{key} must be {shape}, got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"MotionSequence.{key} has non-finite values")
    if not (np.isfinite(seq.fps) and seq.fps > 0):
        raise ValueError(f"MotionSequence.fps must be positive, got {seq.fps}")


def write_bvh_sequence(path: str | os.PathLike, seq: MotionSequence) -> Path:
    """Write the sequence as a 22-joint BVH (SAMP channels, the sequence's offsets), atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.bvh``; its folder must exist.
    seq : MotionSequence
        Only the pelvis position is stored; the other joints follow by FK of ``seq.offsets``.

    Returns
    -------
    Path
    """
    check_sequence(seq)
    bvh = body_motion_to_bvh(seq.positions[:, PELVIS], seq.rotations, seq.offsets, seq.fps)
    return write_bvh(path, bvh)


def write_npz(path: str | os.PathLike, seq: MotionSequence, **extra: np.ndarray) -> Path:
    """Write the sequence (and ``extra`` arrays) as an uncompressed ``.npz``, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination file (written as named, no ``.npz`` appended).
    seq : MotionSequence
    **extra : array-like
        More arrays to store (numeric or str; no object arrays); names must not be one of
        ``RESERVED_KEYS``.

    Returns
    -------
    Path
    """
    check_sequence(seq)
    clash = sorted(set(extra) & set(RESERVED_KEYS))
    if clash:
        raise ValueError(f"extra arrays use reserved npz keys: {clash}")
    extra_arrays = {k: np.asarray(v) for k, v in extra.items()}
    bad = [k for k, v in extra_arrays.items() if v.dtype == object]
    if bad:
        raise ValueError(f"extra arrays must not be object arrays: {bad}")
    rot = np.asarray(seq.rotations, dtype=np.float64)
    names = list(seq.phases)
    arrays = {
        "positions": np.asarray(seq.positions, dtype=np.float32),
        "rotations": rot.astype(np.float32),
        "quaternions": mat_to_quat(rot).astype(np.float32),  # (T, 22, 4) xyzw
        "root": np.asarray(seq.root, dtype=np.float32),
        "labels": np.asarray(seq.labels, dtype=np.int64),
        "contacts": np.asarray(seq.contacts, dtype=np.float32),
        "offsets": np.asarray(seq.offsets, dtype=np.float64),
        "fps": np.float64(seq.fps),
        "phase_names": np.array(names, dtype=str).reshape(len(names)),
        "phase_ranges": np.array([seq.phases[n] for n in names], dtype=np.int64).reshape(len(names), 2),
        "joint_names": np.array(BODY_JOINTS, dtype=str),
        "parents": np.asarray(BODY_PARENTS, dtype=np.int64),
        "format": np.int64(NPZ_FORMAT),
    }
    with atomic_write(path) as f:
        np.savez(f, **arrays, **extra_arrays)
    return Path(path)


def read_npz(path: str | os.PathLike) -> MotionSequence:
    """Read a ``write_npz`` file back (float64 arrays).

    Raises
    ------
    HoigenError
        Missing keys, another skeleton (joint names), or an unknown format number.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise HoigenError(f"cannot read motion npz: {e}", path) from None
    missing = [k for k in RESERVED_KEYS if k not in data]
    if missing:
        raise HoigenError(f"not a hoigen motion npz, missing {missing}", path)
    if int(data["format"]) != NPZ_FORMAT:
        raise HoigenError(f"npz format {int(data['format'])} is not {NPZ_FORMAT}", path)
    if tuple(data["joint_names"].tolist()) != BODY_JOINTS:
        raise HoigenError("the npz skeleton is not the 22-joint body", path)
    phases = {
        str(n): (int(a), int(b)) for n, (a, b) in zip(data["phase_names"], data["phase_ranges"], strict=True)
    }
    seq = MotionSequence(
        positions=data["positions"].astype(np.float64),
        rotations=data["rotations"].astype(np.float64),
        root=data["root"].astype(np.float64),
        labels=data["labels"].astype(np.int64),
        contacts=data["contacts"].astype(np.float64),
        offsets=data["offsets"].astype(np.float64),
        fps=float(data["fps"]),
        phases=phases,
    )
    try:
        check_sequence(seq)
    except ValueError as e:
        raise HoigenError(str(e), path) from None
    return seq


def read_npz_extra(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The extra arrays that ``write_npz`` stored beside the sequence."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k not in RESERVED_KEYS}
