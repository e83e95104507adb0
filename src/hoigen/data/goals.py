"""GoalNet samples: object grid in the object-centre frame -> annotated pelvis goal (method_spec 2.1).

Sources: the furniture folders of ``shared/data/objects`` (``object.obj`` in the object's own frame,
floor at y = 0, with ``object.json["goals"]``). The data has few goals per object, so each object is
augmented ``AUGMENT`` times: a random yaw of the mesh inside its own frame (so the network must find
the seat from the geometry, not from a canonical orientation) and a per-axis rescale (within the
object's ``rescale_info`` range where given, as SAMP's GoalNet exporter did, else 0.85-1.15);
the goals move with the mesh. The objects of the committed split's validation part
(``hoigen/assets/furniture_split.json``, ``is_heldout``) are kept out of training: the unseen-furniture
benchmark runs on them.

Conventions: right-handed, +Y up, metres. The object-centre frame has its origin at the centre of the
object's bounding box and the object's axes (``hoigen.geometry.sensors.object_centre_to_world``).
A goal is (pelvis position 3, pelvis forward 3) in that frame.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError

AUGMENT = 8  # augmented copies per object (plus the original)
GOAL_FIELD_RESOLUTION = 0.04  # the 8^3 box grid only needs a coarse field
GOAL_FIELD_MARGIN = 0.05
SAMPLES_VERSION = 1


SPLIT_FILE = Path(__file__).resolve().parents[1] / "assets" / "furniture_split.json"


@functools.cache
def furniture_split() -> dict[str, list[str]]:
    """The committed split of the furniture folder: ``{"train": [...], "validation": [...]}``."""
    split = json.loads(SPLIT_FILE.read_text())
    return {"train": split["train"], "validation": split["validation"]}


def is_heldout(name: str) -> bool:
    """In the split's validation part (never trained on); a name the split does not list falls under
    the rule that made it: the fifth whose sha1 is 0 mod 5."""
    split = furniture_split()
    if name in split["validation"] or name in split["train"]:
        return name in split["validation"]
    return int(hashlib.sha1(name.encode()).hexdigest(), 16) % 5 == 0


def _read_object(folder: Path) -> tuple[object, list[dict], dict]:
    from hoigen.io.mesh import load_mesh

    meta_path = folder / "object.json"
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise HoigenError(f"cannot read object description: {e}", meta_path) from None
    return load_mesh(folder / "object.obj"), list(meta.get("goals", [])), meta


def _yaw_scale(yaw: float, scale: np.ndarray) -> np.ndarray:
    """(4, 4) acting on object-frame points: scale per axis first, then yaw about +Y."""
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.diag(scale)
    return m


def goal_samples_of_object(mesh, goals: list[dict], transform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One augmented copy: grid (2048,) and goals (G, 6) in the object-centre frame."""
    from hoigen.geometry.object_field import ObjectField
    from hoigen.geometry.sensors import object_grid_local

    m = mesh.copy()
    m.apply_transform(transform)
    field = ObjectField(m, None, resolution=GOAL_FIELD_RESOLUTION, margin=GOAL_FIELD_MARGIN)
    centre = 0.5 * (field.box_min + field.box_max)
    out = []
    for g in goals:
        p = transform[:3, :3] @ np.asarray(g["pelvis_position"], float) + transform[:3, 3]
        f = transform[:3, :3] @ np.asarray(g["pelvis_forward"], float)
        f[1] = 0.0
        f /= max(np.linalg.norm(f), 1e-9)
        out.append(np.concatenate([p - centre, f]))
    return object_grid_local(field), np.asarray(out, np.float32).reshape(-1, 6)


def _object_worker(args) -> tuple[str, list[np.ndarray], list[np.ndarray]]:
    folder, seed = args
    mesh, goals, meta = _read_object(folder)
    if not goals:
        return folder.name, [], []
    rng = np.random.default_rng(seed)
    applied = np.asarray(meta.get("scale_applied", [1, 1, 1]), float)
    ranges = meta.get("rescale_info") or []
    transforms = [np.eye(4)]
    for _ in range(AUGMENT):
        if ranges:
            r = ranges[rng.integers(len(ranges))]
            lo, hi = np.asarray(r["min"], float), np.asarray(r["max"], float)
            k = rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi)) / np.maximum(
                applied, 1e-6
            )  # some are swapped
            k = np.clip(k, 0.7, 1.4)  # keep rescales plausible whatever the prefab's range says
        else:
            k = rng.uniform(0.85, 1.15, size=3)
        transforms.append(_yaw_scale(rng.uniform(-np.pi, np.pi), k))
    grids, targets = [], []
    for t in transforms:
        g, y = goal_samples_of_object(mesh, goals, t)
        grids.append(g)
        targets.append(y)
    return folder.name, grids, targets


def build_goal_samples(objects_dir: Path, out: Path, jobs: int = 2, seed: int = 0) -> dict[str, np.ndarray]:
    """All (grid, goal) pairs of a furniture folder, cached in ``out`` (npz) keyed by the inputs."""
    objects_dir = Path(objects_dir)
    index_path = objects_dir / "index.json"
    if not index_path.exists():
        raise HoigenError("not a furniture folder (no index.json)", objects_dir)
    rows = json.loads(index_path.read_text()).get("objects", [])
    folders = [
        objects_dir / r["name"]
        for r in rows
        if r.get("goals", 0) > 0 and (r.get("metric_plausible", True) or "lie" in r.get("actions", []))
    ]
    key = hashlib.sha1(
        json.dumps(
            [
                SAMPLES_VERSION,
                AUGMENT,
                seed,
                [str(f) for f in folders],
                [(f / "object.obj").stat().st_mtime_ns for f in folders],
            ]
        ).encode()
    ).hexdigest()
    if out.exists():
        with np.load(out) as f:
            if str(f["key"]) == key:
                return {k: f[k] for k in f.files}
    from tqdm import tqdm

    args = [(f, seed + i) for i, f in enumerate(folders)]
    grid, goal, obj, held = [], [], [], []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for name, grids, targets in tqdm(pool.map(_object_worker, args), total=len(args), desc="objects"):
            for g, ys in zip(grids, targets, strict=True):
                for y in ys:
                    grid.append(g)
                    goal.append(y)
                    obj.append(name)
                    held.append(is_heldout(name))
    arrays = {
        "grid": np.asarray(grid, np.float32),
        "goal": np.asarray(goal, np.float32),
        "object": np.asarray(obj),
        "heldout": np.asarray(held),
        "key": np.asarray(key),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, out)
    return arrays
