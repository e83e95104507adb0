"""Per-frame HGHOI features (method_spec.md section 1) from world joints and an object field.

Conventions: right-handed, +Y up, metres, 30 fps. Roots are planar (x, z, fx, fz) 4-vectors
(``hoigen.geometry.planar``). Which frame each quantity is in:
- root (T, 4): world floor plane;
- pose (T, 264): per joint (position, forward axis, up axis, velocity), all in the current root frame;
  velocity is the backward difference of world positions in m/s, rotated into the current root frame;
- state (T, 122): 13 trajectory samples (-1 s .. +1 s every 5 frames) x (position xz, forward xz in the
  current root frame, 5 action weights at that sample) + 5 contacts at the current frame;
- traj (N, 12): relative step (k+1 in k), absolute (k in the first root), inverse (k in the last root);
- tokens (9,): a planar transform (x, z, fx, fz) plus 5 action weights.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.clips import LIEDOWN, SIT
from hoigen.geometry import planar
from hoigen.geometry.rotations import mat_to_forward_up

POSE_DIM, STATE_DIM, TRAJ_DIM, TOKEN_DIM = 264, 122, 12, 9
TRAJ_OFFSETS = np.arange(-30, 31, 5)  # 13 samples, frames relative to the current one
NUM_TRAJ_SAMPLES = len(TRAJ_OFFSETS)
PIVOT = NUM_TRAJ_SAMPLES // 2  # index 6 = the current frame
IDENTITY_ROOT = np.array([0.0, 0.0, 0.0, 1.0])


def root_from_joints(positions: np.ndarray) -> np.ndarray:
    """Root trajectory from world joints (method_spec 1.3).

    Position = pelvis projected to the floor; forward = up x normalize(a + b), where a and b are the
    horizontal unit vectors from the left to the right hip and from the left to the right shoulder.

    Parameters
    ----------
    positions : (..., 22, 3) float, world joint positions.

    Returns
    -------
    (..., 4) float64 roots (x, z, fx, fz).
    """

    def horizontal_unit(v):
        v = v[..., [0, 2]]
        return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)

    a = horizontal_unit(positions[..., sk.RIGHT_HIP, :] - positions[..., sk.LEFT_HIP, :])
    b = horizontal_unit(positions[..., sk.RIGHT_SHOULDER, :] - positions[..., sk.LEFT_SHOULDER, :])
    v = horizontal_unit(
        np.stack([a[..., 0] + b[..., 0], np.zeros_like(a[..., 0]), a[..., 1] + b[..., 1]], -1)
    )
    # up x right = (vz, 0, -vx) is the facing direction in a right-handed frame
    pelvis = positions[..., sk.PELVIS, :]
    return np.stack([pelvis[..., 0], pelvis[..., 2], v[..., 1], -v[..., 0]], axis=-1)


def joint_velocities(positions: np.ndarray, fps: float) -> np.ndarray:
    """Backward differences (T, J, 3) -> (T, J, 3) in m/s; frame 0 copies frame 1."""
    vel = np.zeros_like(positions)
    if positions.shape[0] > 1:
        vel[1:] = (positions[1:] - positions[:-1]) * fps
        vel[0] = vel[1]
    return vel


def pose_features(
    positions: np.ndarray,
    rotations: np.ndarray,
    roots: np.ndarray,
    fps: float,
    velocities: np.ndarray | None = None,
) -> np.ndarray:
    """Pose theta (method_spec 1.4).

    Parameters
    ----------
    positions : (T, 22, 3) world joint positions.
    rotations : (T, 22, 3, 3) world joint rotations.
    roots : (T, 4) roots the features are expressed in.
    fps : frames per second (for the velocities).
    velocities : (T, 22, 3) world velocities, optional (default: backward differences).

    Returns
    -------
    (T, 264) float32: per joint (position, forward, up, velocity) in the root frame.
    """
    if velocities is None:
        velocities = joint_velocities(positions, fps)
    fwd, up = mat_to_forward_up(rotations)  # (T, 22, 3) each
    parts = [
        planar.world_to_root(positions, roots),
        planar.vectors_to_root(fwd, roots),
        planar.vectors_to_root(up, roots),
        planar.vectors_to_root(velocities, roots),
    ]  # 4 x (T, 22, 3)
    return np.concatenate(parts, axis=-1).reshape(len(roots), POSE_DIM).astype(np.float32)  # (T, 22*12)


def extended_roots(
    roots: np.ndarray, index: np.ndarray, mode: Literal["mirror", "repeat"] = "mirror"
) -> np.ndarray:
    """Roots at frame indices that may lie outside 0..T-1 (method_spec 1.3).

    "mirror" point-mirrors the position about the boundary frame and takes the heading from the
    mirrored time (the reference exporter); "repeat" holds the end frames (the reference's inference).
    index: any int array -> roots (index.shape + (4,)).
    """
    last = len(roots) - 1
    if mode == "repeat":
        return roots[np.clip(index, 0, last)]
    mirrored = np.where(index < 0, -index, np.where(index > last, 2 * last - index, index))
    mirrored = np.clip(mirrored, 0, last)
    boundary = np.where(index < 0, 0, last)
    out = roots[mirrored].copy()
    outside = (index < 0) | (index > last)
    out[..., :2] = np.where(outside[..., None], 2 * roots[boundary][..., :2] - out[..., :2], out[..., :2])
    return out


def trajectory_window(
    roots: np.ndarray, actions: np.ndarray, mode: Literal["mirror", "repeat"] = "mirror"
) -> np.ndarray:
    """13-sample trajectory window per frame (method_spec 1.5): (T, 4), (T, 5) -> (T, 13, 9)."""
    t = np.arange(len(roots))[:, None] + TRAJ_OFFSETS[None, :]  # (T, 13)
    samples = extended_roots(roots, t, mode)  # (T, 13, 4)
    rel = planar.relative_root(roots[:, None, :], samples)  # (T, 13, 4)
    act = actions[np.clip(t, 0, len(roots) - 1)]  # (T, 13, 5)
    return np.concatenate([rel, act], axis=-1)


def state_features(
    roots: np.ndarray, actions: np.ndarray, contacts: np.ndarray, mode: Literal["mirror", "repeat"] = "mirror"
) -> np.ndarray:
    """Character state (method_spec 1.5): (T, 4), (T, 5), (T, 5) -> (T, 122) float32."""
    window = trajectory_window(roots, actions, mode).reshape(len(roots), NUM_TRAJ_SAMPLES * 9)  # (T, 117)
    return np.concatenate([window, contacts], axis=-1).astype(np.float32)


def bidirectional_traj(roots: np.ndarray) -> np.ndarray:
    """12-d bidirectional encoding of a root sequence (method_spec 1.12): (..., N, 4) -> (..., N, 12).

    (a) relative step: root k+1 in root k's frame (the last element is the identity);
    (b) absolute: root k in the first root's frame; (c) inverse: root k in the last root's frame.
    """
    step = np.broadcast_to(IDENTITY_ROOT, roots.shape).copy()
    step[..., :-1, :] = planar.relative_root(roots[..., :-1, :], roots[..., 1:, :])
    absolute = planar.relative_root(roots[..., :1, :], roots)
    inverse = planar.relative_root(roots[..., -1:, :], roots)
    return np.concatenate([step, absolute, inverse], axis=-1)


@dataclass
class FrameFeatures:
    """What the condition builders read at a batch of frames (leading axes (...) shared by all fields).

    Read from the feature cache in training (``FeatureStore.frames``) and sensed around generated
    roots at sampling time (``hoigen.pipeline.engine.chain``), so that both build the same conditions.
    """

    root: np.ndarray  # (..., 4) world planar root
    grid: np.ndarray | None = None  # (..., 2048) object grid around the root
    cyl: np.ndarray | None = None  # (..., 315) cylinder occupancy
    action: np.ndarray | None = None  # (..., 5) action weights
    pose: np.ndarray | None = None  # (..., 264) pose features in the frame's own root frame
    state: np.ndarray | None = None  # (..., 122) state features


def root_token(start: np.ndarray, goal: np.ndarray, start_action: np.ndarray) -> np.ndarray:
    """Start-in-goal planar transform + start action weights: (..., 4), (..., 4), (..., 5) -> (..., 9)."""
    return np.concatenate([planar.relative_root(goal, start), start_action], axis=-1)


def goal_token(start: np.ndarray, goal: np.ndarray, goal_action: np.ndarray) -> np.ndarray:
    """Goal-in-start planar transform + goal action weights: (..., 4), (..., 4), (..., 5) -> (..., 9)."""
    return np.concatenate([planar.relative_root(start, goal), goal_action], axis=-1)


def window_sums(x: np.ndarray, half_window: int) -> np.ndarray:
    """Per column, the sum over frames t-half_window..t+half_window, the ends repeated: (T, C) -> (T, C)
    float64 (the votes of ``_majority`` and of the generated labels, ``hoigen.pipeline.generate``)."""
    k = 2 * half_window + 1
    padded = np.pad(x.astype(np.float64), ((half_window, half_window), (0, 0)), mode="edge")
    c = np.cumsum(np.pad(padded, ((1, 0), (0, 0))), axis=0)
    return c[k:] - c[:-k]


def _majority(binary: np.ndarray, half_window: int) -> np.ndarray:
    """Majority vote over +-half_window frames per column: (T, C) 0/1 -> (T, C) 0/1."""
    if half_window <= 0:
        return binary
    return (window_sums(binary, half_window) / (2 * half_window + 1) > 0.5).astype(np.float32)


def geometric_contacts(
    positions: np.ndarray,
    distance_fn,
    thresholds: np.ndarray,
    fps: float,
    floor: bool = True,
    max_ankle_speed: float = 2.0,
    half_window: int = 3,
) -> np.ndarray:
    """Contact labels from geometry (method_spec 1.10): pelvis, right/left wrist, right/left ankle.

    The pelvis is in contact when a downward ray meets a surface within its threshold; wrists and
    ankles when the closest surface point lies within theirs; ankles moving faster than
    ``max_ankle_speed`` m/s are never in contact. With ``floor`` the plane y = 0 counts as a surface.
    Each label is then a majority vote over +-``half_window`` frames (0.1 s at 30 fps).

    Parameters
    ----------
    positions : (T, 22, 3) world joints.
    distance_fn : callable, world points (..., 3) -> distance to the object's solid (...,), 0 inside.
    thresholds : (5,) metres.

    Returns
    -------
    (T, 5) float32 in {0, 1}.
    """
    joints = positions[:, sk.CONTACT_JOINTS]  # (T, 5, 3)
    dist = distance_fn(joints)  # (T, 5)
    if floor:
        dist = np.minimum(dist, np.maximum(joints[..., 1], 0.0))
    # pelvis: a ray straight down, sampled every 1.5 cm up to the threshold
    drops = np.linspace(0.0, thresholds[0], max(2, int(np.ceil(thresholds[0] / 0.015)) + 1))
    ray = joints[:, 0:1, :] - drops[None, :, None] * np.array([0.0, 1.0, 0.0])  # (T, S, 3)
    ray_dist = distance_fn(ray).min(axis=1)  # (T,)
    hit = ray_dist <= 0.015
    if floor:
        hit |= joints[:, 0, 1] <= thresholds[0]
    contact = dist <= thresholds[None, :]
    contact[:, 0] = hit
    speed = np.linalg.norm(joint_velocities(joints, fps), axis=-1)  # (T, 5)
    contact[:, 3:] &= speed[:, 3:] <= max_ankle_speed
    return _majority(contact, half_window)


def interaction_blocks(actions: np.ndarray) -> tuple[int, list[tuple[int, int]]]:
    """Frames whose action weight is exactly 1 for the clip's interaction (method_spec 2.2, 2.4).

    Liedown is preferred when the clip has any liedown frames. Returns the interaction action
    index (SIT or LIEDOWN) and its blocks as inclusive (first, last) frame pairs, in time order.
    """
    action = LIEDOWN if np.any(actions[:, LIEDOWN] >= 1.0) else SIT
    flag = (actions[:, action] >= 1.0).astype(np.int8)
    edges = np.diff(np.concatenate([[0], flag, [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    return action, list(zip(starts.tolist(), ends.tolist(), strict=True))
