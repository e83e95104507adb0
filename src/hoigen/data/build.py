"""``hoigen data build``: clip folders -> feature cache (per-clip npz, stage windows, statistics).

Layout of CACHE:
  clips/<clip>.npz   root (T,4), pose (T,264), state (T,122), object_grid (T,2048), cylinder (T,315),
                     contacts (T,5), contacts_geometric (T,5), actions (T,5), labels (T,),
                     joints_world (T,22,3), fps
  objects/*.npz      one precomputed ObjectField per distinct object (reused across clips and runs)
  datasets.npz       per-stage windows as global frame indices into the training clips, in order
  stats.npz          normalisation statistics of the training clips (``hoigen.data.stats``)
  summary.json       written last: the cache is complete iff it exists and its fingerprint matches

A run whose inputs and options are unchanged is a cache hit and returns at once. Files are written
under temporary names and renamed, so a failed run leaves the previous cache as it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.clips import ACTIONS, Clip, find_clips, load_clip
from hoigen.data.mirror import mirror_clip
from hoigen.data.store import FeatureStore, fit_stats
from hoigen.errors import HoigenError
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.sensors import cylinder_occupancy, object_grid
from hoigen.io.mesh import load_mesh

FEATURE_VERSION = 1  # bump when any feature definition changes: invalidates every cache
# one clip per category held out of training and statistics (the last-numbered one, like the
# reference's *019 test clips), for the evaluation of issue 5
DEFAULT_HOLDOUT = (
    "armchair018",
    "chair_mo017",
    "highstool015",
    "lie_down_33",
    "reebokstep022",
    "sofa020",
    "table019",
)
MAX_OBJECT_DISTANCE = 5.0  # metres: an object farther than this from every pelvis position is an error


@dataclass(frozen=True)
class BuildOptions:
    mirror: bool = False
    holdout: tuple[str, ...] = DEFAULT_HOLDOUT
    field_resolution: float = 0.03


def _fingerprint(paths: list[Path], extra: dict) -> str:
    h = hashlib.sha1(json.dumps(extra, sort_keys=True).encode())
    for p in paths:
        st = p.stat()
        h.update(f"{p.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode())
    return h.hexdigest()


def _clip_files(folder: Path) -> list[Path]:
    return [folder / "meta.json", folder / "motion.bvh", folder / "object.obj"]


def clip_arrays(clip: Clip, field: ObjectField) -> dict[str, np.ndarray]:
    """All per-frame features of one clip (see the module docstring for names and shapes)."""
    pos, rot = clip.motion.positions, clip.motion.rotations  # (T, 22, 3), (T, 22, 3, 3)
    dist_to_object = field.distance(pos[:, 0]).min()
    if dist_to_object > MAX_OBJECT_DISTANCE:
        raise HoigenError(
            f"object is {dist_to_object:.1f} m from the closest pelvis position "
            f"(more than {MAX_OBJECT_DISTANCE} m): wrong placement or units?",
            clip.mesh_path,
        )
    root = F.root_from_joints(pos)  # (T, 4)
    geometric = F.geometric_contacts(pos, field.distance, clip.contact_thresholds, clip.fps)
    contacts = clip.contacts if clip.contacts is not None else geometric
    return {
        "root": root.astype(np.float32),
        "pose": F.pose_features(pos, rot, root, clip.fps),
        "state": F.state_features(root, clip.actions, contacts),
        "object_grid": object_grid(field, root),
        "cylinder": cylinder_occupancy(field, root),
        "contacts": contacts.astype(np.float32),
        "contacts_geometric": geometric,
        "actions": clip.actions.astype(np.float32),
        "labels": clip.labels.astype(np.int64),
        "joints_world": pos.astype(np.float32),
        "fps": np.float32(clip.fps),
    }


def _save_npz(path: Path, arrays: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _process_clip(folder: Path, staging: Path, objects_dir: Path, options: BuildOptions) -> list[dict]:
    """Worker: features of one clip (and its mirror) -> staging/<name>.npz; returns per-clip summaries."""
    clip = load_clip(folder)
    clips = [clip, mirror_clip(clip)] if options.mirror and clip.name not in options.holdout else [clip]
    out = []
    for c in clips:
        mesh = load_mesh(c.mesh_path) if c is clip else c.mesh
        field = ObjectField.cached(mesh, c.object_to_world, objects_dir, resolution=options.field_resolution)
        arrays = clip_arrays(c, field)
        _save_npz(staging / f"{c.name}.npz", arrays)
        agree = None
        if c.contacts is not None:
            agree = (arrays["contacts_geometric"] == c.contacts).mean(0).round(4).tolist()
        out.append(
            {
                "name": c.name,
                "frames": c.num_frames,
                "source": str(folder),
                "labels": np.bincount(c.labels + 1, minlength=len(ACTIONS) + 1).tolist(),
                "contact_agreement": agree,
            }
        )
    return out


def _stage_windows(store: FeatureStore) -> dict[str, np.ndarray]:
    """Per-stage windows of every clip in the store, as global frame indices."""
    ms, traj, motion, goal = [], [], [], []
    for c, lo in enumerate(store.offsets[:-1]):
        n = int(store.offsets[c + 1] - lo)
        actions = store.actions[lo : lo + n]
        mw, _ = W.milestone_windows(actions)
        ms.append(np.column_stack([mw[:, 0] + lo, mw[:, 1] + lo, mw[:, 2], np.full(len(mw), c)]))
        traj.append(W.trajectory_windows(n) + lo)
        m = W.motion_windows(n)
        motion.append(np.column_stack([m + lo, np.full(len(m), c)]))
        goal.append(W.goal_pose_frames(actions) + lo)
    return {
        "milestone": np.concatenate(ms).astype(np.int64).reshape(-1, 4),  # (start, end, kind, clip)
        "trajectory": np.concatenate(traj).astype(np.int64),  # first frame
        "motion": np.concatenate(motion).astype(np.int64).reshape(-1, 2),  # (first central frame, clip)
        "goal_pose": np.concatenate(goal).astype(np.int64),  # frame
    }


def build_cache(
    data_dirs: list[Path],
    out: Path,
    options: BuildOptions = BuildOptions(),
    jobs: int = 2,
    progress: bool = True,
) -> dict:
    """Build (or reuse) the feature cache; returns the summary dict (also written to summary.json)."""
    t0 = time.perf_counter()
    folders = find_clips(data_dirs)
    names = [f.name for f in folders]
    if len(set(names)) != len(names):
        raise HoigenError("two clip folders share a name", data_dirs[0])
    inputs = [p for f in folders for p in _clip_files(f) if p.exists()]
    fingerprint = _fingerprint(inputs, {"version": FEATURE_VERSION, **asdict(options)})
    out = Path(out)
    summary_path = out / "summary.json"
    if summary_path.exists():
        try:
            old = json.loads(summary_path.read_text())
            if old.get("fingerprint") == fingerprint:
                old["cache_hit"] = True
                old["seconds"] = round(time.perf_counter() - t0, 3)
                return old
        except json.JSONDecodeError:
            pass
    created = not out.exists()  # a refused clip removes a cache folder this call made, and only that
    (out / "clips").mkdir(parents=True, exist_ok=True)
    (out / "objects").mkdir(exist_ok=True)
    staging = out / f".staging-{os.getpid()}"
    staging.mkdir()
    try:
        per_clip = _run_workers(folders, staging, out / "objects", options, jobs, progress)
        per_clip.sort(key=lambda r: r["name"])
        train = [r["name"] for r in per_clip if r["name"].removesuffix("_mirror") not in options.holdout]
        held = [r["name"] for r in per_clip if r["name"] not in train]
        store = _store_from(staging, train)
        windows = _stage_windows(store)
        stats = fit_stats(store, windows["milestone"], windows["trajectory"])
        _save_npz(staging / "datasets.npz", windows)
        stats.save(staging / "stats.npz")
        for r in per_clip:  # move into place only once everything succeeded
            os.replace(staging / f"{r['name']}.npz", out / "clips" / f"{r['name']}.npz")
        os.replace(staging / "datasets.npz", out / "datasets.npz")
        os.replace(staging / "stats.npz", out / "stats.npz")
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    summary = _summary(per_clip, train, held, windows, fingerprint, options, time.perf_counter() - t0)
    tmp = out / ".summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, summary_path)
    return summary


def _store_from(staging: Path, names: list[str]) -> FeatureStore:
    """A FeatureStore over clips still in the staging folder."""
    link = staging / "clips"
    link.mkdir(exist_ok=True)
    for n in names:
        os.link(staging / f"{n}.npz", link / f"{n}.npz")
    return FeatureStore.load(staging, names)


def _run_workers(folders, staging, objects_dir, options, jobs, progress) -> list[dict]:
    from tqdm import tqdm

    results: list[dict] = []
    bar = tqdm(total=len(folders), desc="clips", unit="clip", disable=not progress)
    if jobs <= 1:
        for f in folders:
            results.extend(_process_clip(f, staging, objects_dir, options))
            bar.update()
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork")) as pool:
            futures = {pool.submit(_process_clip, f, staging, objects_dir, options): f for f in folders}
            for fut in as_completed(futures):
                results.extend(fut.result())  # re-raises a worker's HoigenError here
                bar.update()
    bar.close()
    return results


def _summary(per_clip, train, held, windows, fingerprint, options, seconds) -> dict:
    labels = np.sum([r["labels"] for r in per_clip], axis=0)
    agreements = [r["contact_agreement"] for r in per_clip if r["contact_agreement"] is not None]
    return {
        "clips": len(per_clip),
        "frames": int(sum(r["frames"] for r in per_clip)),
        "frames_per_label": {
            "none": int(labels[0]),
            **{a: int(labels[i + 1]) for i, a in enumerate(ACTIONS)},
        },
        "samples_per_stage": {
            "goal_pose": int(len(windows["goal_pose"])),
            "milestone": int(len(windows["milestone"])),
            "milestone_pose": int(len(windows["milestone"])),
            "trajectory": int(len(windows["trajectory"])),
            "motion": int(len(windows["motion"])),
        },
        "dims": {
            "pose": F.POSE_DIM,
            "state": F.STATE_DIM,
            "object_grid": 2048,
            "cylinder": 315,
            "traj": F.TRAJ_DIM,
            "token": F.TOKEN_DIM,
            "contacts": 5,
            "actions": len(ACTIONS),
        },
        "split": {"train": train, "holdout": held},
        "contact_agreement": dict(
            zip(
                ("pelvis", "right_wrist", "left_wrist", "right_ankle", "left_ankle"),
                np.mean(agreements, axis=0).round(4).tolist(),
                strict=True,
            )
        )
        if agreements
        else None,
        "per_clip": per_clip,
        "options": asdict(options),
        "fingerprint": fingerprint,
        "feature_version": FEATURE_VERSION,
        "seconds": round(seconds, 3),
        "cache_hit": False,
    }
