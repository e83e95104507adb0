"""The feature cache in memory and the raw (unnormalised) windows cut from it (method_spec.md 2.2-2.7).

A ``FeatureStore`` holds every clip's per-frame features concatenated along time, so that a stage
sample is a handful of fancy-indexing operations; frame indices are global (into the store).
``fit_stats`` computes the normalisation statistics from the training windows (at cache build
time). The normalised per-stage training batches are built from these in ``hoigen.train.datasets``.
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

    def frames(self, idx: np.ndarray) -> F.FrameFeatures:
        """The features of global frames ``idx`` (any shape (...)) that the condition builders read."""
        return F.FrameFeatures(
            root=self.root[idx],
            grid=self.object_grid[idx],
            cyl=self.cylinder[idx],
            action=self.actions[idx],
            pose=self.pose[idx],
            state=self.state[idx],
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


def trajectory_samples(store: FeatureStore, first: np.ndarray) -> np.ndarray:
    """Raw 12-d traj of 61-frame windows starting at global frames first (B,) -> (B, 61, 12)."""
    frames = first[:, None] + np.arange(W.TRAJ_WINDOW)[None, :]  # (B, 61)
    return F.bidirectional_traj(store.root[frames]).astype(np.float32)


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


def _tokens(store: FeatureStore, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root and goal tokens (method_spec 1.11) between global frames start (B,) and end (B,), float32."""
    rs, re = store.root[start], store.root[end]
    return (
        F.root_token(rs, re, store.actions[start]).astype(np.float32),
        F.goal_token(rs, re, store.actions[end]).astype(np.float32),
    )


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
