"""SMPL-X body-model parameters of a ``MotionSequence``: an AMASS-style ``.npz`` (written atomically).

The 22 body joints are SMPL-X's first 22 joints (pelvis ... wrists) with the same tree, in another
order: ``SMPLX_JOINTS`` is SMPL-X's order and ``BODY_FROM_SMPLX`` the body joint of each (checked
against ``BODY_PARENTS`` at import).

Conventions
-----------
World: hoigen's own (right-handed, +Y up, metres), not rotated: the posed SMPL-X body lands in the
frame of ``sample_<k>.npz`` and ``object.obj``. SMPL-X's canonical frame is +Y up too, with the
body facing +Z (body left +X). AMASS's own captures are +Z up; these files are not.

Rotations: SMPL-X's rest pose has every joint frame equal to the model frame and faces +Z; the
BVH rest pose of the 22-joint body has every joint frame equal to the world frame and faces -Z
(body left -X): it is the SMPL-X rest pose turned by ``REST_TURN`` (180 degrees about +Y). So the
SMPL-X rest bone of joint j is ``REST_TURN @ offsets[j]`` and, with ``R_j`` the sequence's world
rotation, the SMPL-X world rotation is ``G_j = R_j @ REST_TURN`` (then
``G_parent @ (REST_TURN @ offset) = R_parent @ offset``, the same bone in the world). Exported:
``root_orient = G_pelvis`` (the fixed turn folded in) and ``pose_body`` the local
``G_parent^T @ G_j`` of the 21 other joints, as axis-angles (rotation vectors, radians).

Translation: SMPL-X turns the body about its rest pelvis joint ``J0(betas)`` and then adds
``trans``, so ``pelvis(t) = J0 + trans(t)`` and ``trans = pelvis - J0``. ``J0`` belongs to the model
file; ``pelvis_rest`` holds the value used: ``SMPLX_NEUTRAL_PELVIS`` (the neutral model at
betas = 0) unless the exact value of the user's own model was given (``--smplx-model``).

The body: ``betas`` are zeros, the neutral body's shape, whose bones are not exactly the data's
skeleton (``offsets``); jaw, eyes and hands are zero, which is flat hands when the model is
created with ``flat_hand_mean=True``, as for AMASS's files.

The ``.npz`` layout (loads with ``allow_pickle=False``; T frames):

==================  ==========  ===============================================================
key                 shape       content (float64 unless said)
==================  ==========  ===============================================================
trans               (T, 3)      ``pelvis - pelvis_rest``
root_orient         (T, 3)      pelvis axis-angle (SMPL-X ``global_orient``)
pose_body           (T, 63)     21 joints left_hip ... right_wrist, SMPL-X order (``body_pose``)
pose_jaw            (T, 3)      zeros
pose_eye            (T, 6)      zeros (left, right)
pose_hand           (T, 90)     zeros (left 15 joints, right 15)
poses               (T, 165)    root 3 + body 63 + jaw 3 + eyes 6 + hands 90
betas               (16,)       zeros (``NUM_BETAS``, as AMASS's SMPL-X files)
gender              () str      "neutral"
surface_model_type  () str      "smplx"
mocap_framerate     ()          frames per second (SMPL+H AMASS files' name)
mocap_frame_rate    ()          the same (SMPL-X AMASS files' name; loaders read one or the other)
pelvis_rest         (3,)        the rest pelvis ``J0`` subtracted from the pelvis to get ``trans``
==================  ==========  ===============================================================
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, PELVIS
from hoigen.export.files import check_sequence
from hoigen.geometry.rotations import mat_to_rotvec
from hoigen.io.atomic import atomic_write

SMPLX_JOINTS: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)  # fmt: skip
# SMPL-X's kinematic tree (its kintree_table) over its first 22 joints
SMPLX_PARENTS: np.ndarray = np.array(
    [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]
)
SMPLX_PARENTS.flags.writeable = False
# BODY_FROM_SMPLX[k]: the body joint (BODY_JOINTS index) that is SMPL-X joint k
BODY_FROM_SMPLX: np.ndarray = np.array([BODY_JOINTS.index(n) for n in SMPLX_JOINTS])
BODY_FROM_SMPLX.flags.writeable = False
# the two trees are one: the parent of every SMPL-X joint is the SMPL-X joint of its body parent
assert [BODY_PARENTS[b] for b in BODY_FROM_SMPLX[1:]] == list(BODY_FROM_SMPLX[SMPLX_PARENTS[1:]])

# SMPL-X rest frame -> BVH rest frame: 180 degrees about +Y (x -> -x, z -> -z)
REST_TURN = np.diag([-1.0, 1.0, -1.0])
# rest pelvis joint of SMPLX_NEUTRAL at betas = 0 (v1.1 model, as public conversion code states it;
# no model file is bundled to check it): the default ``pelvis_rest``
SMPLX_NEUTRAL_PELVIS = np.array([0.0031, -0.3514, 0.0120])
NUM_BETAS = 16
NUM_POSE = 165  # 55 joints x 3


def smplx_local_rotations(seq: MotionSequence) -> np.ndarray:
    """SMPL-X local joint rotations of ``seq``: (T, 22, 3, 3) in SMPL-X order, joint 0 = root_orient."""
    world = np.asarray(seq.rotations, dtype=np.float64)[:, BODY_FROM_SMPLX] @ REST_TURN  # (T, 22, 3, 3)
    local = world.copy()
    local[:, 1:] = np.swapaxes(world[:, SMPLX_PARENTS[1:]], -1, -2) @ world[:, 1:]  # G_parent^T G_j
    return local


def smplx_params(
    seq: MotionSequence, pelvis_rest: np.ndarray = SMPLX_NEUTRAL_PELVIS
) -> dict[str, np.ndarray]:
    """The arrays of the SMPL-X ``.npz`` (module docstring) for ``seq``.

    Parameters
    ----------
    seq : MotionSequence
    pelvis_rest : (3,) array
        The model's rest pelvis joint ``J0`` at betas = 0, metres; ``trans = pelvis - pelvis_rest``.

    Returns
    -------
    dict of str -> np.ndarray
    """
    check_sequence(seq)
    pelvis_rest = np.asarray(pelvis_rest, dtype=np.float64).reshape(3)
    T = seq.num_frames
    local = smplx_local_rotations(seq)  # (T, 22, 3, 3)
    aa = mat_to_rotvec(local)  # (T, 22, 3)
    poses = np.zeros((T, NUM_POSE))
    poses[:, :66] = aa.reshape(T, 66)  # jaw, eyes and hands stay zero
    fps = np.float64(seq.fps)
    return {
        "trans": np.asarray(seq.positions, dtype=np.float64)[:, PELVIS] - pelvis_rest,
        "root_orient": poses[:, :3].copy(),
        "pose_body": poses[:, 3:66].copy(),
        "pose_jaw": poses[:, 66:69].copy(),
        "pose_eye": poses[:, 69:75].copy(),
        "pose_hand": poses[:, 75:].copy(),
        "poses": poses,
        "betas": np.zeros(NUM_BETAS),
        "gender": np.array("neutral"),
        "surface_model_type": np.array("smplx"),
        "mocap_framerate": fps,
        "mocap_frame_rate": fps,
        "pelvis_rest": pelvis_rest,
    }


def write_smplx_npz(
    path: str | os.PathLike, seq: MotionSequence, pelvis_rest: np.ndarray = SMPLX_NEUTRAL_PELVIS
) -> Path:
    """Write ``smplx_params(seq, pelvis_rest)`` as an uncompressed ``.npz``, atomically; returns the path."""
    arrays = smplx_params(seq, pelvis_rest)
    with atomic_write(path) as f:
        np.savez(f, **arrays)
    return Path(path)
