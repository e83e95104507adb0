"""Per-stage training windows as index arrays into a clip (method_spec.md sections 2.2-2.7).

Frames are indices into one clip (0 = its first valid frame). Milestones are exactly
``MILESTONE_SPACING`` = 60 frames apart everywhere, in training and at inference (the reference
trains on 59 and samples at 60, and lets the last training gap be shorter): an approach window
starting at frame j ends at the first frame j + 60 k that lies at least a quarter into the
interaction block (and no later than its last quarter); a leave window starting at j ends at the
last frame j + 60 k inside the clip. So every window spans a whole number of 60-frame segments.
"""

from __future__ import annotations

import numpy as np

from hoigen.data.features import interaction_blocks

FPS = 30.0  # frames per second of every clip, window and generated sequence
MILESTONE_SPACING = 60  # frames (2 s)
MAX_MILESTONES = 19  # N <= 19, i.e. at most 18 segments = 1080 frames (20 length classes)
TRAJ_WINDOW = 61  # frames, milestone to milestone
MOTION_CONTEXT = 15  # extra frames each side of the 61 for motion infilling
MOTION_WINDOW = TRAJ_WINDOW + 2 * MOTION_CONTEXT  # 91
KEYFRAMES = (MOTION_CONTEXT, MOTION_CONTEXT + TRAJ_WINDOW - 1)  # (15, 75)


def _split_parts(num_frames: int, blocks: list[tuple[int, int]]) -> list[tuple[int, int, int, int]]:
    """Split a clip at midpoints between interaction blocks: [(part_first, part_last, F, L), ...]."""
    parts = []
    for i, (first, last) in enumerate(blocks):
        lo = 0 if i == 0 else (blocks[i - 1][1] + first) // 2 + 1
        hi = num_frames - 1 if i == len(blocks) - 1 else (last + blocks[i + 1][0]) // 2
        parts.append((lo, hi, first, last))
    return parts


def milestone_windows(actions: np.ndarray) -> tuple[np.ndarray, int]:
    """Approach and leave windows of one clip.

    Parameters
    ----------
    actions : (T, 5) soft action weights.

    Returns
    -------
    windows : (W, 3) int64 rows (start, end, kind), kind 0 = approach (end inside the interaction),
        1 = leave (end at the clip's end); (end - start) is a positive multiple of 60 and at most 1080.
    action : the interaction action index (SIT or LIEDOWN).
    """
    action, blocks = interaction_blocks(actions)
    rows = []
    max_span = (MAX_MILESTONES - 1) * MILESTONE_SPACING
    for lo, hi, first, last in _split_parts(len(actions), blocks):
        quarter = (last - first + 1) // 4
        target_lo, target_hi = first + quarter, max(first + quarter, last - quarter)
        for j in range(lo, first + 1):  # approach: start before the interaction
            k = max(1, -(-(target_lo - j) // MILESTONE_SPACING))
            end = j + k * MILESTONE_SPACING
            if end <= target_hi and end - j <= max_span:
                rows.append((j, end, 0))
        for j in range(last - quarter, hi + 1):  # leave: start in the last quarter or after
            k = (hi - j) // MILESTONE_SPACING
            if 1 <= k <= MAX_MILESTONES - 1:
                rows.append((j, j + k * MILESTONE_SPACING, 1))
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3), action


def milestone_frames(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Milestone frame indices of windows: (W,), (W,) -> frames (W, 19) (padded with end), mask (W, 19)."""
    k = np.arange(MAX_MILESTONES)
    n = (end - start) // MILESTONE_SPACING + 1  # (W,)
    frames = start[:, None] + k[None, :] * MILESTONE_SPACING  # (W, 19)
    mask = k[None, :] < n[:, None]
    return np.where(mask, frames, end[:, None]), mask


def trajectory_windows(num_frames: int) -> np.ndarray:
    """First frames of every 61-frame window inside the clip: (W,) int64."""
    return np.arange(max(0, num_frames - TRAJ_WINDOW + 1), dtype=np.int64)


def motion_windows(num_frames: int) -> np.ndarray:
    """First frames of the central 61 frames of 91-frame motion windows: (W,) int64.

    The central part stays inside the clip; the 15 context frames each side are clamped to the
    clip's ends (the reference pads each clip with copies of its first and last frame).
    """
    return np.arange(max(0, num_frames - TRAJ_WINDOW + 1), dtype=np.int64)


def motion_window_frames(first: np.ndarray, num_frames: int) -> np.ndarray:
    """Frame indices (W, 91) of motion windows whose central part starts at ``first`` (W,), clamped."""
    offsets = np.arange(-MOTION_CONTEXT, TRAJ_WINDOW + MOTION_CONTEXT)
    return np.clip(first[:, None] + offsets[None, :], 0, num_frames - 1)


def goal_pose_frames(actions: np.ndarray) -> np.ndarray:
    """Goal-pose samples (method_spec 2.2): the middle half of every interaction block. (S,) int64."""
    _, blocks = interaction_blocks(actions)
    frames = []
    for first, last in blocks:
        quarter = (last - first + 1) // 4
        frames.append(np.arange(first + quarter, last - quarter + 1))
    return np.concatenate(frames).astype(np.int64) if frames else np.zeros(0, np.int64)
