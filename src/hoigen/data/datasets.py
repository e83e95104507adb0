"""Per-stage training samples, built in batches from the feature cache (method_spec.md 2.2-2.7).

A ``FeatureStore`` holds every clip's per-frame features concatenated along time, so that a stage
sample is a handful of fancy-indexing operations. Each ``*_batch`` function returns the stage's
batch of contracts.md as float32 numpy arrays, normalised with ``Stats``: conditions z-scored,
diffusion targets in [-1, 1]. Frame indices below are global (into the store).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.stats import GroupStats, Stats
from hoigen.errors import HoigenError
from hoigen.geometry import planar

FRAME_ARRAYS = ("root", "pose", "state", "object_grid", "cylinder", "contacts", "actions", "labels")


@dataclass
class FeatureStore:
    """All clips' features, concatenated: each array (F, ...) with ``offsets`` (C + 1,) per clip."""

    names: list[str]
    offsets: np.ndarray
    arrays: dict[str, np.ndarray]

    def __getattr__(self, key):
        try:
            return self.__dict__["arrays"][key]
        except KeyError:
            raise AttributeError(key) from None

    @classmethod
    def load(cls, cache: str | Path, names: list[str]) -> FeatureStore:
        cache = Path(cache)
        parts: dict[str, list[np.ndarray]] = {k: [] for k in FRAME_ARRAYS}
        lengths = []
        for name in names:
            path = cache / "clips" / f"{name}.npz"
            try:
                with np.load(path) as f:
                    for k in FRAME_ARRAYS:
                        parts[k].append(f[k])
                    lengths.append(len(f["labels"]))
            except (OSError, KeyError, ValueError) as e:
                raise HoigenError(f"cannot read cached clip: {e}", path) from None
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        arrays = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in parts.items()}
        arrays["root"] = arrays["root"].astype(np.float64)
        return cls(list(names), offsets, arrays)

    def clip_bounds(self, clip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and last global frame of clips (W,) -> ((W,), (W,))."""
        return self.offsets[clip], self.offsets[clip + 1] - 1


def _tokens(store: FeatureStore, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root and goal tokens (method_spec 1.11) between global frames start (B,) and end (B,)."""
    rs, re = store.root[start], store.root[end]
    return (
        F.root_token(rs, re, store.actions[start]).astype(np.float32),
        F.goal_token(rs, re, store.actions[end]).astype(np.float32),
    )


def milestone_samples(store: FeatureStore, windows: np.ndarray) -> dict[str, np.ndarray]:
    """Raw (unnormalised) milestone samples. windows (B, 2) global (start, end).

    Returns traj (B, 19, 12), frames (B, 19), mask (B, 19), lengths (B,).
    """
    frames, mask = W.milestone_frames(windows[:, 0], windows[:, 1])  # (B, 19) each
    # padded entries repeat the end, so the inverse part is relative to the last real milestone and the
    # last real milestone's relative step is the identity
    traj = F.bidirectional_traj(store.root[frames])  # (B, 19, 12)
    n = mask.sum(1)
    return {"traj": traj.astype(np.float32), "frames": frames, "mask": mask, "lengths": n.astype(np.int64)}


def trim_to_longest(batch: dict) -> dict:
    """Cut the milestone axis to the batch's longest window (padding costs compute, changes nothing)."""
    n = int(batch["lengths"].max())
    cut = {k: v[:, :n] for k, v in batch.items() if k in ("x0", "mask")}
    cond = {k: v[:, :n] if v.ndim == 3 else v for k, v in batch["cond"].items()}
    return {**batch, **cut, "cond": cond}


def milestone_batch(store: FeatureStore, stats: Stats, windows: np.ndarray) -> dict:
    """Milestone-point stage batch (contracts.md). windows (B, 2) global (start, end)."""
    s = milestone_samples(store, windows)
    frames, mask = s["frames"], s["mask"]
    start, end = windows[:, 0], windows[:, 1]
    x0 = np.concatenate(
        [stats["traj_milestone"].to_target(s["traj"]), stats["state"].to_target(store.state[frames])], axis=-1
    )  # (B, 19, 134)
    x0 = np.where(mask[..., None], x0, 0.0).astype(np.float32)
    cond = milestone_conditions(store, stats, start, end)
    return trim_to_longest({"x0": x0, "mask": mask, "lengths": s["lengths"], "cond": cond})


def milestone_conditions(store: FeatureStore, stats: Stats, start: np.ndarray, end: np.ndarray) -> dict:
    """The 8 condition arrays of a start -> goal window (milestone stage and single-stage baseline)."""
    root_tok, goal_tok = _tokens(store, start, end)
    cond = {
        "start_pose": stats["pose"].z(store.pose[start]),
        "goal_pose": stats["pose"].z(store.pose[end]),
        "grid_start": stats["object_grid"].z(store.object_grid[start]),
        "grid_goal": stats["object_grid"].z(store.object_grid[end]),
        "cyl_start": stats["cylinder"].z(store.cylinder[start]),
        "cyl_goal": stats["cylinder"].z(store.cylinder[end]),
        "root_token": stats["token"].z(root_tok),
        "goal_token": stats["token"].z(goal_tok),
    }
    return _f32(cond)


def milestone_pose_batch(store: FeatureStore, stats: Stats, windows: np.ndarray) -> dict:
    """Milestone-pose stage batch (contracts.md). windows (B, 2) global (start, end)."""
    frames, mask = W.milestone_frames(windows[:, 0], windows[:, 1])  # (B, 19)
    x0 = np.where(mask[..., None], stats["pose"].to_target(store.pose[frames]), 0.0)  # (B, 19, 264)
    cond = {
        "start_pose": stats["pose"].z(store.pose[windows[:, 0]]),
        "goal_pose": stats["pose"].z(store.pose[windows[:, 1]]),
        "grid": stats["object_grid"].z(store.object_grid[frames]),
        "state": stats["state"].z(store.state[frames]),
        "cyl": stats["cylinder"].z(store.cylinder[frames]),
    }
    return {
        "x0": x0.astype(np.float32),
        "mask": mask,
        "lengths": mask.sum(1).astype(np.int64),
        "cond": _f32(cond),
    }


def trajectory_samples(store: FeatureStore, first: np.ndarray) -> np.ndarray:
    """Raw 12-d traj of 61-frame windows starting at global frames first (B,) -> (B, 61, 12)."""
    frames = first[:, None] + np.arange(W.TRAJ_WINDOW)[None, :]  # (B, 61)
    return F.bidirectional_traj(store.root[frames]).astype(np.float32)


def trajectory_batch(store: FeatureStore, stats: Stats, first: np.ndarray) -> dict:
    """Trajectory-completion stage batch (contracts.md). first (B,) global first frames."""
    frames = first[:, None] + np.arange(W.TRAJ_WINDOW)[None, :]  # (B, 61)
    last = frames[:, -1]
    x0 = np.concatenate(
        [
            stats["traj_window"].to_target(trajectory_samples(store, first)),
            stats["state"].to_target(store.state[frames]),
        ],
        axis=-1,
    )  # (B, 61, 134)
    root_tok, goal_tok = _tokens(store, first, last)
    cond = {
        "start_state": stats["state"].z(store.state[first]),
        "end_state": stats["state"].z(store.state[last]),
        "grid_start": stats["object_grid"].z(store.object_grid[first]),
        "grid_end": stats["object_grid"].z(store.object_grid[last]),
        "root_token": stats["token"].z(root_tok),
        "goal_token": stats["token"].z(goal_tok),
        "cyl_start": stats["cylinder"].z(store.cylinder[first]),
        "cyl_end": stats["cylinder"].z(store.cylinder[last]),
    }
    return {"x0": x0.astype(np.float32), "cond": _f32(cond)}


def motion_batch(store: FeatureStore, stats: Stats, first: np.ndarray, clip: np.ndarray) -> dict:
    """Motion-infilling stage batch (contracts.md). first (B,) global first central frames, clip (B,)."""
    lo, hi = store.clip_bounds(clip)
    offsets = np.arange(-W.MOTION_CONTEXT, W.TRAJ_WINDOW + W.MOTION_CONTEXT)
    frames = np.clip(first[:, None] + offsets[None, :], lo[:, None], hi[:, None])  # (B, 91)
    pose_z = stats["pose"].z(store.pose[frames])  # (B, 91, 264)
    key = np.zeros_like(pose_z)
    key[:, list(W.KEYFRAMES)] = pose_z[:, list(W.KEYFRAMES)]
    cond = {
        "grid": stats["object_grid"].z(store.object_grid[frames]),
        "cyl": stats["cylinder"].z(store.cylinder[frames]),
        "state": stats["state"].z(store.state[frames]),
        "keyframe_pose": key,
    }
    return {"x0": stats["pose"].to_target(store.pose[frames]).astype(np.float32), "cond": _f32(cond)}


def single_stage_frames(windows: np.ndarray, frames_per_token: int) -> tuple[np.ndarray, np.ndarray]:
    """Frames of whole approach/leave windows (B, 2) grouped in tokens.

    Returns frames (B, P * frames_per_token) global, clipped to each window's end, and the token
    mask (B, P), P = the longest window's 60 (N - 1) / frames_per_token + 1 tokens.
    """
    span = windows[:, 1] - windows[:, 0]  # (B,) multiples of 60
    tokens = span // frames_per_token + 1  # (B,)
    p = int(tokens.max())
    offsets = np.arange(p * frames_per_token)[None]  # (1, P * f)
    frames = windows[:, :1] + np.minimum(offsets, span[:, None])  # (B, P * f)
    return frames, np.arange(p)[None] < tokens[:, None]


def single_stage_roots(store: FeatureStore, windows: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Roots of ``frames`` (B, F) in the start frame of their windows (B, 2): (B, F, 4)."""
    return planar.relative_root(store.root[windows[:, :1]], store.root[frames])


def fit_root_in_start(store: FeatureStore, windows: np.ndarray, max_windows: int = 4000) -> GroupStats:
    """Statistics of the frames' roots in their window's start frame, over (a subsample of) windows (W, 2)."""
    sub = windows[:: max(1, len(windows) // max_windows)]
    frames, real = single_stage_frames(sub, 1)  # one frame per token: the mask marks the real frames
    return GroupStats.fit(single_stage_roots(store, sub, frames)[real])


def single_stage_batch(store: FeatureStore, stats: Stats, windows: np.ndarray, frames_per_token: int) -> dict:
    """``single-stage`` baseline batch (hoigen.models.single_stage). windows (B, 2) global (start, end).

    x0 (B, P, f * 278) per frame [root in the start frame 4 | pose 264 | actions 5 | contacts 5];
    the conditions are the milestone stage's plus the raw goal in the start frame (B, 4).
    """
    frames, mask = single_stage_frames(windows, frames_per_token)
    b, p = mask.shape
    x0 = np.concatenate(
        [
            stats["root_in_start"].to_target(single_stage_roots(store, windows, frames)),
            stats["pose"].to_target(store.pose[frames]),
            2.0 * store.actions[frames] - 1.0,
            2.0 * store.contacts[frames] - 1.0,
        ],
        axis=-1,
    ).reshape(b, p, -1)  # (B, P, f * 278)
    x0 = np.where(mask[..., None], x0, 0.0)
    cond = milestone_conditions(store, stats, windows[:, 0], windows[:, 1])
    goal_in_start = planar.relative_root(store.root[windows[:, 0]], store.root[windows[:, 1]])
    n = (windows[:, 1] - windows[:, 0]) // W.MILESTONE_SPACING + 1
    return {
        "x0": x0.astype(np.float32),
        "mask": mask,
        "lengths": n.astype(np.int64),
        "cond": {**cond, "goal_in_start": goal_in_start.astype(np.float32)},
    }


def goal_pose_batch(store: FeatureStore, stats: Stats, frames: np.ndarray) -> dict:
    """Goal-pose VQ-VAE / prior batch (z-scored only, method_spec 1.13 item 3). frames (B,) global."""
    return _f32(
        {
            "pose": stats["pose"].z(store.pose[frames]),
            "contact": stats["contact"].z(store.contacts[frames]),
            "cyl_goal": stats["cylinder"].z(store.cylinder[frames]),
            "action": store.actions[frames],
        }
    )


def _f32(d: dict) -> dict:
    return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in d.items()}


def fit_stats(store: FeatureStore, milestone: np.ndarray, trajectory: np.ndarray) -> Stats:
    """Statistics from the training samples: frames for per-frame groups, windows for traj and tokens."""
    stats = Stats()
    for name, key in (
        ("pose", "pose"),
        ("state", "state"),
        ("object_grid", "object_grid"),
        ("cylinder", "cylinder"),
        ("contact", "contacts"),
    ):
        stats.groups[name] = GroupStats.fit(store.arrays[key])
    ms = milestone_samples(store, milestone[:, :2])
    stats.groups["traj_milestone"] = GroupStats.fit(ms["traj"][ms["mask"]])
    sub = trajectory[:: max(1, len(trajectory) // 20000)]  # 61-frame windows overlap: a subsample suffices
    stats.groups["traj_window"] = GroupStats.fit(trajectory_samples(store, sub))
    tokens = np.concatenate(
        _tokens(store, milestone[:, 0], milestone[:, 1])
        + _tokens(store, trajectory, trajectory + W.TRAJ_WINDOW - 1)
    )
    stats.groups["token"] = GroupStats.fit(tokens)
    return stats
