"""Per-stage training batches from the feature cache (method_spec.md 2.2-2.7, contracts.md).

Each ``*_batch`` function cuts its windows from a ``FeatureStore`` (global frame indices) and
returns the stage's batch as float32 numpy arrays: diffusion targets in [-1, 1], conditions built
by the stage's own builder next to its model (``milestone_conditions``, ``trajectory_conditions``,
...), the same builders the sampling chain calls, so training and sampling condition alike.
"""

from __future__ import annotations

import zlib
from dataclasses import replace

import numpy as np
from scipy.ndimage import gaussian_filter1d

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.stats import Stats
from hoigen.data.store import (
    FeatureStore,
    milestone_samples,
    single_stage_frames,
    single_stage_roots,
    trajectory_samples,
)
from hoigen.models.milestone import milestone_conditions
from hoigen.models.milestone_pose import milestone_pose_conditions
from hoigen.models.motion import motion_conditions
from hoigen.models.single_stage import single_stage_conditions
from hoigen.models.trajectory import trajectory_conditions

REACH = int(F.TRAJ_OFFSETS.max())  # frames a state window reads beyond its frame
NUM_CONTACTS = 5  # the last entries of a state


def _f32(d: dict) -> dict:
    return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in d.items()}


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
    x0 = np.concatenate(
        [stats["traj_milestone"].to_target(s["traj"]), stats["state"].to_target(store.state[frames])], axis=-1
    )  # (B, 19, 134)
    x0 = np.where(mask[..., None], x0, 0.0).astype(np.float32)
    cond = _f32(milestone_conditions(stats, store.frames(windows[:, 0]), store.frames(windows[:, 1])))
    return trim_to_longest({"x0": x0, "mask": mask, "lengths": s["lengths"], "cond": cond})


def milestone_pose_batch(store: FeatureStore, stats: Stats, windows: np.ndarray) -> dict:
    """Milestone-pose stage batch (contracts.md). windows (B, 2) global (start, end)."""
    frames, mask = W.milestone_frames(windows[:, 0], windows[:, 1])  # (B, 19)
    x0 = np.where(mask[..., None], stats["pose"].to_target(store.pose[frames]), 0.0)  # (B, 19, 264)
    cond = milestone_pose_conditions(
        stats, store.pose[windows[:, 0]], store.pose[windows[:, 1]], store.frames(frames)
    )
    return {
        "x0": x0.astype(np.float32),
        "mask": mask,
        "lengths": mask.sum(1).astype(np.int64),
        "cond": _f32(cond),
    }


def trajectory_batch(store: FeatureStore, stats: Stats, first: np.ndarray) -> dict:
    """Trajectory-completion stage batch (contracts.md). first (B,) global first frames."""
    frames = first[:, None] + np.arange(W.TRAJ_WINDOW)[None, :]  # (B, 61)
    x0 = np.concatenate(
        [
            stats["traj_window"].to_target(trajectory_samples(store, first)),
            stats["state"].to_target(store.state[frames]),
        ],
        axis=-1,
    )  # (B, 61, 134)
    cond = trajectory_conditions(stats, store.frames(first), store.frames(frames[:, -1]))
    return {"x0": x0.astype(np.float32), "cond": _f32(cond)}


def smoothed_states(store: FeatureStore, frames: np.ndarray, lo: int, hi: int, rng) -> np.ndarray:
    """The states (T, 122) of clip frames ``frames`` (T,) as smooth as the trajectory stage makes them.

    Sampling feeds the motion stage the trajectory DDPM's states, whose roots carry none of a
    walk's step-by-step sway and whose contacts are blurred (std over time 0.2 against the data's
    0.5); a motion stage trained on the data's states alone reads its steps from those details and
    shuffles without them (docs/eval/motion_quality.md section 12). Here the roots (with 30 frames
    either side, for the state windows) are smoothed with a random Gaussian and the contacts blurred
    and pulled toward their mean, then the windows recomputed.
    """
    a, b = max(lo, int(frames.min()) - REACH), min(hi, int(frames.max()) + REACH)
    ext = np.arange(a, b + 1)
    roots = gaussian_filter1d(store.root[ext], rng.uniform(6.0, 20.0), axis=0, mode="nearest")
    roots[:, 2:] /= np.maximum(np.linalg.norm(roots[:, 2:], axis=-1, keepdims=True), 1e-9)
    contacts = store.state[ext, -NUM_CONTACTS:].astype(np.float64)  # (E, 5)
    mean = contacts.mean(0)
    blurred = gaussian_filter1d(contacts, rng.uniform(4.0, 15.0), axis=0, mode="nearest")
    contacts = mean + rng.uniform(0.0, 0.6) * (blurred - mean)
    states = F.state_features(roots, store.actions[ext], contacts, mode="repeat")  # (E, 122)
    return states[frames - a]


def motion_batch(
    store: FeatureStore, stats: Stats, first: np.ndarray, clip: np.ndarray, state_augment: float = 0.0
) -> dict:
    """Motion-infilling stage batch (contracts.md). first (B,) global first central frames, clip (B,).

    Every window frame is its own condition row; the two keyframes of window b are keyframe rows
    1 + 2b and 2 + 2b (row 0: the zero pose of the other frames). A share ``state_augment`` of the
    windows gets the smoothed states of ``smoothed_states`` (drawn from a stream seeded by the
    batch's frames, so a batch is a function of its indices).
    """
    lo, hi = store.clip_bounds(clip)
    offsets = np.arange(-W.MOTION_CONTEXT, W.TRAJ_WINDOW + W.MOTION_CONTEXT)
    frames = np.clip(first[:, None] + offsets[None, :], lo[:, None], hi[:, None])  # (B, 91)
    b, t = frames.shape
    key_rows = np.zeros((b, t), np.int64)
    key_rows[:, list(W.KEYFRAMES)] = 1 + np.arange(2 * b).reshape(b, 2)
    rows = store.frames(frames.reshape(-1))  # (B * 91, ...) rows
    if state_augment > 0:
        rng = np.random.default_rng(zlib.crc32(np.ascontiguousarray(first, np.int64).tobytes()))
        state = rows.state.reshape(b, t, -1).copy()
        for i in np.flatnonzero(rng.random(b) < state_augment):
            state[i] = smoothed_states(store, frames[i], int(lo[i]), int(hi[i]), rng)
        rows = replace(rows, state=state.reshape(b * t, -1))
    cond = motion_conditions(
        stats,
        rows,
        np.arange(b * t).reshape(b, t),
        store.pose[frames[:, list(W.KEYFRAMES)]].reshape(2 * b, -1),  # (2B, 264)
        key_rows,
    )
    index = ("frames", "keyframe_rows")  # long indices stay long
    cond = {k: v if k in index else np.ascontiguousarray(v, np.float32) for k, v in cond.items()}
    return {
        "x0": stats["pose"].to_target(store.pose[frames]).astype(np.float32),
        "cond": cond,
        "foot_contact": store.contacts[frames][..., [4, 3]].astype(np.float32),  # (B, 91, 2) left, right
    }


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
    cond = single_stage_conditions(stats, store.frames(windows[:, 0]), store.frames(windows[:, 1]))
    n = (windows[:, 1] - windows[:, 0]) // W.MILESTONE_SPACING + 1
    return {"x0": x0.astype(np.float32), "mask": mask, "lengths": n.astype(np.int64), "cond": _f32(cond)}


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
