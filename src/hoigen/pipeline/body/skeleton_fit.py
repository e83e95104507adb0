"""From 264-d pose features back to a consistent 22-joint skeleton (positions + rotations).

Conventions: right-handed, +Y up, metres. The pose features (``hoigen.data.features``) give, per
joint and in the root frame, a position, a forward axis (local -Z), an up axis (local +Y) and a
velocity. Positions and axes are predicted separately, so they disagree slightly; we keep the
predicted rotations but swing each one minimally so that its bone toward the joint's main child
points where the predicted positions say, and then run forward kinematics with the data's bone
offsets from the predicted pelvis position. The result is a rigid skeleton whose joints follow the
predicted positions (bone directions exactly along main chains) with smooth, valid rotations.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.geometry import planar
from hoigen.geometry.rotations import forward_up_to_mat

FLOOR = -0.02  # m: the lowest a joint may be (a standing SAMP foot joint sits 1-2 cm below y = 0)

# the child whose bone direction fixes each joint's swing (-1: leaf, keep the predicted rotation)
MAIN_CHILD = {
    sk.PELVIS: sk.SPINE1,
    sk.LEFT_HIP: sk.LEFT_KNEE,
    sk.LEFT_KNEE: sk.LEFT_ANKLE,
    sk.LEFT_ANKLE: sk.LEFT_FOOT,
    sk.RIGHT_HIP: sk.RIGHT_KNEE,
    sk.RIGHT_KNEE: sk.RIGHT_ANKLE,
    sk.RIGHT_ANKLE: sk.RIGHT_FOOT,
    sk.SPINE1: sk.SPINE2,
    sk.SPINE2: sk.SPINE3,
    sk.SPINE3: sk.NECK,
    sk.NECK: sk.HEAD,
    sk.LEFT_COLLAR: sk.LEFT_SHOULDER,
    sk.LEFT_SHOULDER: sk.LEFT_ELBOW,
    sk.LEFT_ELBOW: sk.LEFT_WRIST,
    sk.RIGHT_COLLAR: sk.RIGHT_SHOULDER,
    sk.RIGHT_SHOULDER: sk.RIGHT_ELBOW,
    sk.RIGHT_ELBOW: sk.RIGHT_WRIST,
}


def unpack_pose(pose: np.ndarray, roots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World positions (T, 22, 3), rotations (T, 22, 3, 3) and velocities (T, 22, 3) of pose features.

    pose : (T, 264) features in the root frame of each frame; roots : (T, 4).
    """
    p = pose.reshape(len(pose), 22, 12).astype(np.float64)  # (T, 22, 12)
    pos = planar.root_to_world(p[..., 0:3], roots)
    fwd = planar.vectors_to_world(p[..., 3:6], roots)
    up = planar.vectors_to_world(p[..., 6:9], roots)
    vel = planar.vectors_to_world(p[..., 9:12], roots)
    return pos, forward_up_to_mat(fwd, up), vel


def _align(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Smallest rotations taking unit vectors u (..., 3) onto v (..., 3): (..., 3, 3).

    Rodrigues about the unit axis k = u x v / |u x v|: R = c I + s [k]x + (1 - c) k k^T with
    c = u . v, s = |u x v|.
    """
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)  # (..., 1)
    c = np.sum(u * v, axis=-1, keepdims=True)
    k = axis / np.maximum(s, 1e-12)
    sk = s * k
    r = (1 - c)[..., None] * k[..., :, None] * k[..., None, :]  # (..., 3, 3)
    r[..., 0, 1] -= sk[..., 2]
    r[..., 0, 2] += sk[..., 1]
    r[..., 1, 0] += sk[..., 2]
    r[..., 1, 2] -= sk[..., 0]
    r[..., 2, 0] -= sk[..., 1]
    r[..., 2, 1] += sk[..., 0]
    for d in range(3):
        r[..., d, d] += c[..., 0]
    # antiparallel vectors: any half turn about an axis orthogonal to u (rare for real motion)
    flip = (c[..., 0] < -0.9999) & (s[..., 0] < 1e-6)
    if np.any(flip):
        ortho = np.cross(u[flip], np.array([1.0, 0.0, 0.0]))
        ortho /= np.maximum(np.linalg.norm(ortho, axis=-1, keepdims=True), 1e-9)
        r[flip] = 2 * ortho[..., :, None] * ortho[..., None, :] - np.eye(3)
    return r


def fit_skeleton(
    positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A rigid skeleton following predicted joints.

    Parameters
    ----------
    positions : (T, 22, 3) predicted world joint positions.
    rotations : (T, 22, 3, 3) predicted world joint rotations.
    offsets : (22, 3) bone offsets of the skeleton (child in the parent's rest frame).

    Returns
    -------
    positions (T, 22, 3) by forward kinematics and world rotations (T, 22, 3, 3), both float64.
    """
    rot = np.array(rotations, dtype=np.float64)
    j, c = (np.array(v) for v in zip(*MAIN_CHILD.items(), strict=True))  # (J,) joints and their children
    bone = positions[:, c] - positions[:, j]  # (T, J, 3) predicted bones
    want = bone / np.maximum(np.linalg.norm(bone, axis=-1, keepdims=True), 1e-9)
    have = (rot[:, j] @ offsets[c][..., None])[..., 0]  # (T, J, 3) the bones the rotations imply
    have = have / np.maximum(np.linalg.norm(offsets[c], axis=-1), 1e-9)[:, None]
    rot[:, j] = _align(have, want) @ rot[:, j]
    # forward kinematics with these world rotations (the local ones would only round-trip): each
    # bone is its parent's world rotation applied to the rest offset, added down the chain
    parents = np.asarray(sk.BODY_PARENTS)
    world_pos = (rot[:, np.maximum(parents, 0)] @ offsets[:, :, None])[..., 0]  # (T, 22, 3) bones
    world_pos[:, 0] = positions[:, 0]
    for joint, parent in enumerate(parents[1:], start=1):  # parents come before their children
        world_pos[:, joint] += world_pos[:, parent]
    return world_pos, rot


def lift_above_floor(positions: np.ndarray, floor: float = FLOOR, window: int = 9) -> np.ndarray:
    """Raise frames whose lowest joint is below ``floor`` (T, 22, 3) -> (T, 22, 3).

    The lift per frame is max(0, floor - lowest joint height), spread by a ``window``-frame maximum
    and a Gaussian (sigma 2 frames) so that it never jerks. The default (``FLOOR``) allows the 1-2 cm
    that the SAMP foot joints sit below y = 0 when standing.
    """
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    lift = np.maximum(floor - positions[..., 1].min(axis=-1), 0.0)  # (T,)
    if not np.any(lift > 0):
        return positions
    smooth = gaussian_filter1d(maximum_filter1d(lift, window, mode="nearest"), 2.0, mode="nearest")
    out = positions.copy()
    out[..., 1] += np.maximum(smooth, lift)[:, None]
    return out
