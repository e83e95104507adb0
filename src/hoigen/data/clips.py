"""One motion-capture clip folder: ``motion.bvh`` + ``object.obj`` + ``meta.json`` (SAMP format).

Conventions: right-handed, +Y up, metres, 30 fps; the mesh is already in the motion's world frame.
Everything returned is restricted to the clip's valid frame range (``meta["valid_ranges"]``): frame 0
of a ``Clip`` is the first valid frame. Documented in ``shared/data/samp/README.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.data.skeleton import BodyMotion, load_body_motion
from hoigen.errors import HoigenError
from hoigen.io.untrusted import load_json, read_limited

ACTIONS = ("Idle", "Walk", "Run", "Sit", "Liedown")
IDLE, WALK, RUN, SIT, LIEDOWN = range(5)
CONTACT_BONES = ("pelvis", "right_wrist", "left_wrist", "right_ankle", "left_ankle")
DEFAULT_CONTACT_THRESHOLDS = (0.15, 0.10, 0.10, 0.05, 0.05)  # metres, method_spec 1.10
REQUIRED_META_KEYS = ("num_frames", "valid_ranges", "labels", "object")


@dataclass
class Clip:
    """A clip inside its valid range.

    Attributes
    ----------
    name : str
    motion : BodyMotion
        22-joint world positions (T, 22, 3) and rotations (T, 22, 3, 3).
    labels : (T,) int64, index into ACTIONS, -1 = none.
    actions : (T, 5) float32, the soft action weights (StyleModule curves) in ACTIONS order.
    contacts : (T, 5) float32 or None, the stored contact labels in CONTACT_BONES order.
    contact_thresholds : (5,) float64, metres.
    goal_frame : int or None, frame of the annotated goal (relative to the valid range).
    goal_pelvis_to_world : (4, 4) or None.
    mesh_path : Path, object_to_world : (4, 4) or None, category : str
    """

    name: str
    path: Path
    motion: BodyMotion
    labels: np.ndarray
    actions: np.ndarray
    contacts: np.ndarray | None
    contact_thresholds: np.ndarray
    goal_frame: int | None
    goal_pelvis_to_world: np.ndarray | None
    mesh_path: Path
    object_to_world: np.ndarray | None
    category: str
    mesh: object = None  # a TriangleMesh already in memory (mirrored clips); None = read mesh_path

    @property
    def num_frames(self) -> int:
        return int(self.labels.shape[0])

    @property
    def fps(self) -> float:
        return float(self.motion.fps)


def find_clips(data_dirs: list[Path] | Path) -> list[Path]:
    """Clip folders (holding ``motion.bvh`` and ``meta.json``) under each dir, or the dir itself."""
    dirs = [data_dirs] if isinstance(data_dirs, (str, Path)) else list(data_dirs)
    found: list[Path] = []
    for d in map(Path, dirs):
        if not d.exists():
            raise HoigenError("data folder does not exist", d)
        if (d / "meta.json").exists() and (d / "motion.bvh").exists():
            found.append(d)
            continue
        found.extend(sorted(p.parent for p in d.glob("*/meta.json") if (p.parent / "motion.bvh").exists()))
    if not found:
        raise HoigenError("no clip folders (motion.bvh + meta.json) found", dirs[0])
    return found


def _read_meta(path: Path) -> dict:
    # a clip's per-frame lists make meta.json several hundred kB: 64 MB bounds it far above that
    data = read_limited(path, "meta.json", 64 * 2**20)
    try:
        meta = load_json(data, None, "the file", max_bytes=64 * 2**20)
    except HoigenError as e:
        raise HoigenError(f"not valid JSON: {e}", path) from None
    if not isinstance(meta, dict):
        raise HoigenError("top level must be an object", path)
    missing = [k for k in REQUIRED_META_KEYS if k not in meta]
    if missing:
        raise HoigenError(f"missing keys: {', '.join(missing)}", path)
    return meta


def _per_frame(meta_path: Path, values, n: int, what: str, dtype) -> np.ndarray:
    arr = np.asarray(values, dtype=dtype)
    if arr.shape != (n,):
        raise HoigenError(
            f"{what} has {arr.shape[0] if arr.ndim else 0} values, expected {n} (num_frames)", meta_path
        )
    if not np.all(np.isfinite(arr)):
        raise HoigenError(f"{what} contains NaN or inf", meta_path)
    return arr


def _valid_range(meta_path: Path, meta: dict, n: int) -> tuple[int, int]:
    ranges = meta["valid_ranges"]
    try:
        lo = min(int(r[0]) for r in ranges)
        hi = max(int(r[1]) for r in ranges)
    except (TypeError, ValueError, IndexError):
        raise HoigenError("valid_ranges must be a list of [first, last] frame pairs", meta_path) from None
    if not (0 <= lo <= hi < n):
        raise HoigenError(f"valid_ranges [{lo}, {hi}] outside 0..{n - 1}", meta_path)
    return lo, hi


def _actions(meta_path: Path, meta: dict, n: int) -> tuple[np.ndarray, np.ndarray]:
    labels_meta = meta["labels"]
    if not isinstance(labels_meta, dict) or "per_frame" not in labels_meta:
        raise HoigenError("labels.per_frame is missing", meta_path)
    labels = _per_frame(meta_path, labels_meta["per_frame"], n, "labels.per_frame", np.int64)
    if labels.min() < -1 or labels.max() >= len(ACTIONS):
        raise HoigenError("labels.per_frame has indices outside -1..4", meta_path)
    soft = labels_meta.get("soft_values")
    actions = np.zeros((n, len(ACTIONS)), np.float32)
    if soft:
        for i, name in enumerate(ACTIONS):
            if name in soft:
                actions[:, i] = _per_frame(meta_path, soft[name], n, f"labels.soft_values.{name}", np.float32)
    else:  # hard labels only: one-hot
        valid = labels >= 0
        actions[np.nonzero(valid)[0], labels[valid]] = 1.0
    return labels, actions


def _contacts(meta_path: Path, meta: dict, n: int) -> tuple[np.ndarray | None, np.ndarray]:
    thresholds = np.array(DEFAULT_CONTACT_THRESHOLDS)
    sensors = (meta.get("contacts") or {}).get("sensors")
    if not sensors:
        return None, thresholds
    by_bone = {s.get("bone"): s for s in sensors if isinstance(s, dict)}
    if not all(b in by_bone for b in CONTACT_BONES):
        return None, thresholds
    cols = []
    for i, bone in enumerate(CONTACT_BONES):
        s = by_bone[bone]
        cols.append(_per_frame(meta_path, s.get("per_frame", []), n, f"contacts.{bone}", np.float32))
        if isinstance(s.get("threshold"), (int, float)) and math.isfinite(s["threshold"]):
            thresholds[i] = float(s["threshold"])
    return np.stack(cols, axis=1), thresholds


def _matrix(meta_path: Path, value, what: str) -> np.ndarray | None:
    if value is None:
        return None
    m = np.asarray(value, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise HoigenError(f"{what} must be a finite 4x4 matrix", meta_path)
    return m


def load_clip(folder: str | Path) -> Clip:
    """Read and validate one clip folder; raise HoigenError naming the bad file."""
    folder = Path(folder)
    meta_path, bvh_path, mesh_path = folder / "meta.json", folder / "motion.bvh", folder / "object.obj"
    for p in (meta_path, bvh_path, mesh_path):
        if not p.exists():
            raise HoigenError("file is missing", p)
    meta = _read_meta(meta_path)
    n = int(meta["num_frames"])
    motion = load_body_motion(bvh_path)
    if motion.positions.shape[0] != n:
        raise HoigenError(
            f"BVH has {motion.positions.shape[0]} frames but meta.json num_frames is {n}", bvh_path
        )
    lo, hi = _valid_range(meta_path, meta, n)
    labels, actions = _actions(meta_path, meta, n)
    contacts, thresholds = _contacts(meta_path, meta, n)
    goal = meta.get("goal") or {}
    goal_frame = goal.get("goal_frame")
    goal_frame = int(goal_frame) - lo if isinstance(goal_frame, int) and lo <= goal_frame <= hi else None
    sl = slice(lo, hi + 1)
    return Clip(
        name=folder.name,
        path=folder,
        motion=dataclasses.replace(motion, positions=motion.positions[sl], rotations=motion.rotations[sl]),
        labels=labels[sl],
        actions=actions[sl],
        contacts=None if contacts is None else contacts[sl],
        contact_thresholds=thresholds,
        goal_frame=goal_frame,
        goal_pelvis_to_world=_matrix(
            meta_path, goal.get("goal_pelvis_to_world"), "goal.goal_pelvis_to_world"
        ),
        mesh_path=mesh_path,
        object_to_world=_matrix(meta_path, meta["object"].get("object_to_world"), "object.object_to_world"),
        category=str(meta.get("category", meta["object"].get("category", ""))),
    )
