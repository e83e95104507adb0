"""The 22-joint body skeleton (method_spec section 1.1), joint-name maps, and BVH <-> body motion.

Conventions (docs/contracts.md): right-handed, +Y up, metres, seconds, 30 fps; rotation matrices
act on column vectors; ``child_world = parent_world * T(offset) * R_local``. World rotations are
the source skeleton's joint frames (in a BVH rest pose every joint frame is the world frame).

Name maps: a source skeleton is matched against the conventions in ``NAME_MAPS`` in turn
("smplx", "mixamo", "cmu") and the first one that finds all 22 joints is used. Names are compared
case-insensitively after dropping a namespace prefix (anything up to the last ':', e.g.
"mixamorig:") and the characters ``_ - . space``; so "L_Hip", "left_hip" and "LeftHip" all match.
The conventions cannot be merged into one table: Mixamo's "Spine1" is our spine2 and its
"LeftFoot" our left_ankle.

Units: ``body_motion_from_bvh`` measures the source rest pose (all angles 0); if its largest extent
exceeds 10 file units the file is taken to be in centimetres (Mixamo, many FBX exports) and
scaled by 0.01, otherwise it is taken to be in metres. Only metres and centimetres are told
apart (CMU's original unit, about 5.6 cm, is not); pass ``scale=`` explicitly for anything else.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.kinematics import forward_kinematics, local_from_world_rotations
from hoigen.io.bvh import Bvh, read_bvh

BODY_JOINTS: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_foot",
    "spine1",
    "spine2",
    "spine3",
    "left_collar",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "neck",
    "head",
    "right_collar",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
)
NUM_BODY_JOINTS = len(BODY_JOINTS)
# SMPL-X tree: hips and spine1 off pelvis; collars and neck off spine3; head off neck
BODY_PARENTS: np.ndarray = np.array(
    [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 12, 13, 14, 11, 16, 11, 18, 19, 20]
)
BODY_PARENTS.flags.writeable = False
# (21, 2) the body's bones as (parent, child) joint indices
BODY_BONES: np.ndarray = np.stack([BODY_PARENTS[1:], np.arange(1, NUM_BODY_JOINTS)], axis=-1)
BODY_BONES.flags.writeable = False

PELVIS, LEFT_HIP, LEFT_KNEE, LEFT_ANKLE, LEFT_FOOT = 0, 1, 2, 3, 4
RIGHT_HIP, RIGHT_KNEE, RIGHT_ANKLE, RIGHT_FOOT = 5, 6, 7, 8
SPINE1, SPINE2, SPINE3 = 9, 10, 11
LEFT_COLLAR, LEFT_SHOULDER, LEFT_ELBOW, LEFT_WRIST = 12, 13, 14, 15
NECK, HEAD = 16, 17
RIGHT_COLLAR, RIGHT_SHOULDER, RIGHT_ELBOW, RIGHT_WRIST = 18, 19, 20, 21
# contact sensors, in the order of the 5 contact labels (docs/contracts.md)
CONTACT_JOINTS: tuple[int, ...] = (PELVIS, RIGHT_WRIST, LEFT_WRIST, RIGHT_ANKLE, LEFT_ANKLE)


def _side(left: tuple[str, ...]) -> tuple[str, ...]:
    """Right-side aliases from left-side ones (left->right, Left->Right, L_->R_)."""
    out = []
    for a in left:
        a = a.replace("left", "right").replace("Left", "Right")
        out.append(re.sub(r"^L(?=[_A-Z])", "R", a))
    return tuple(out)


def _convention(left_and_centre: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    full = dict(left_and_centre)
    for name, aliases in left_and_centre.items():
        if name.startswith("left_"):
            full["right_" + name[5:]] = _side(aliases)
    return {j: full[j] for j in BODY_JOINTS}


# body joint -> accepted source names, per convention (compared after ``normalize_joint_name``)
NAME_MAPS: dict[str, dict[str, tuple[str, ...]]] = {
    "smplx": _convention(
        {
            "pelvis": ("pelvis",),
            "left_hip": ("left_hip", "L_Hip"),
            "left_knee": ("left_knee", "L_Knee"),
            "left_ankle": ("left_ankle", "L_Ankle"),
            "left_foot": ("left_foot", "L_Foot"),
            "spine1": ("spine1",),
            "spine2": ("spine2",),
            "spine3": ("spine3",),
            "left_collar": ("left_collar", "L_Collar"),
            "left_shoulder": ("left_shoulder", "L_Shoulder"),
            "left_elbow": ("left_elbow", "L_Elbow"),
            "left_wrist": ("left_wrist", "L_Wrist"),
            "neck": ("neck",),
            "head": ("head",),
        }
    ),
    "mixamo": _convention(
        {
            "pelvis": ("Hips",),
            "left_hip": ("LeftUpLeg",),
            "left_knee": ("LeftLeg",),
            "left_ankle": ("LeftFoot",),
            "left_foot": ("LeftToeBase",),
            "spine1": ("Spine",),
            "spine2": ("Spine1",),
            "spine3": ("Spine2",),
            "left_collar": ("LeftShoulder",),
            "left_shoulder": ("LeftArm",),
            "left_elbow": ("LeftForeArm",),
            "left_wrist": ("LeftHand",),
            "neck": ("Neck",),
            "head": ("Head",),
        }
    ),
    # the CMU BVH conversion (Hips, LHipJoint > LeftUpLeg > LeftLeg > LeftFoot > LeftToeBase,
    # LowerBack > Spine > Spine1 > Neck > Neck1 > Head, LeftShoulder > LeftArm > LeftForeArm > LeftHand);
    # LHipJoint/RHipJoint are zero-length bridges at the pelvis: the hip joint is LeftUpLeg
    "cmu": _convention(
        {
            "pelvis": ("Hips",),
            "left_hip": ("LeftUpLeg",),
            "left_knee": ("LeftLeg",),
            "left_ankle": ("LeftFoot",),
            "left_foot": ("LeftToeBase",),
            "spine1": ("LowerBack",),
            "spine2": ("Spine",),
            "spine3": ("Spine1",),
            "left_collar": ("LeftShoulder",),
            "left_shoulder": ("LeftArm",),
            "left_elbow": ("LeftForeArm",),
            "left_wrist": ("LeftHand",),
            "neck": ("Neck",),
            "head": ("Head",),
        }
    ),
}


def normalize_joint_name(name: str) -> str:
    """Comparison key: namespace ("mixamorig:") dropped, lower case, no ``_ - . space``."""
    key = name.rsplit(":", 1)[-1].lower()
    key = re.sub(r"^mixamorig\d*_", "", key)
    return re.sub(r"[_\-.\s]", "", key)


def match_body_joints(
    names: Sequence[str],
    parents: Sequence[int] | np.ndarray | None = None,
    path: str | os.PathLike | None = None,
) -> tuple[np.ndarray, str]:
    """Find the 22 body joints in a source skeleton.

    Conventions are tried in ``NAME_MAPS`` order; the first that finds every joint wins. Where two
    source names normalise to the same key, the first one in ``names`` is used.

    Parameters
    ----------
    names : sequence of str
        Source joint names.
    parents : sequence of int, optional
        Source parent table; if given, each mapped joint must descend from its body parent's joint.
    path : path-like, optional
        File named in errors.

    Returns
    -------
    index : np.ndarray
        (22,) int64 source joint index per body joint.
    convention : str
        The key of ``NAME_MAPS`` that matched.

    Raises
    ------
    HoigenError
        No convention maps all 22 joints (the message lists the missing ones of the closest
        convention), or the mapped joints do not form the body tree.
    """
    lookup: dict[str, int] = {}
    for i, n in enumerate(names):
        lookup.setdefault(normalize_joint_name(n), i)
    best: tuple[list[str], str] | None = None
    for conv, table in NAME_MAPS.items():
        idx, missing = [], []
        for joint in BODY_JOINTS:
            hit = next((lookup[k] for k in map(normalize_joint_name, table[joint]) if k in lookup), None)
            if hit is None:
                missing.append(joint)
            else:
                idx.append(hit)
        if not missing:
            index = np.array(idx, dtype=np.int64)
            if parents is not None:
                _check_tree(index, np.asarray(parents), names, conv, path)
            return index, conv
        if best is None or len(missing) < len(best[0]):
            best = (missing, conv)
    assert best is not None
    raise HoigenError(
        f"cannot map {len(best[0])} of the 22 body joints (closest name convention {best[1]!r}): "
        f"{', '.join(best[0])}",
        path,
    )


def _check_tree(index: np.ndarray, parents: np.ndarray, names: Sequence[str], conv: str, path) -> None:
    for j, p in enumerate(BODY_PARENTS):
        if p < 0:
            continue
        a = int(parents[index[j]])
        while a >= 0 and a != index[p]:
            a = int(parents[a])
        if a != index[p]:
            raise HoigenError(
                f"joint {names[index[j]]!r} (body {BODY_JOINTS[j]}) is not below {names[index[p]]!r} "
                f"(body {BODY_JOINTS[p]}) in the {conv} name mapping",
                path,
            )


@dataclass(eq=False)
class BodyMotion:
    """World motion of the 22 body joints.

    Attributes
    ----------
    positions : np.ndarray
        (T, 22, 3) float64 world joint positions, metres.
    rotations : np.ndarray
        (T, 22, 3, 3) float64 world joint rotations.
    offsets : np.ndarray
        (22, 3) float64 bone offsets of the 22-joint skeleton: child minus parent world position,
        in the parent's frame, at frame 0 (zeros for the pelvis).
    fps : float
        Frames per second.
    source_names : list of str
        (22,) the source joint mapped to each body joint.
    scale : float
        Factor applied to the source units to get metres (1.0 or 0.01).
    """

    positions: np.ndarray
    rotations: np.ndarray
    offsets: np.ndarray
    fps: float
    source_names: list[str]
    scale: float = 1.0

    def __post_init__(self) -> None:
        T = np.shape(self.positions)[0]
        shapes = {
            "positions": (np.shape(self.positions), (T, 22, 3)),
            "rotations": (np.shape(self.rotations), (T, 22, 3, 3)),
            "offsets": (np.shape(self.offsets), (22, 3)),
        }
        for key, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"BodyMotion.{key} must be {want}, got {got}")

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.positions.shape[0])

    def to_bvh(self) -> Bvh:
        """This motion as a 22-joint BVH (pelvis positions + local rotations; see ``body_motion_to_bvh``)."""
        return body_motion_to_bvh(self.positions[:, PELVIS], self.rotations, self.offsets, self.fps)


def _rest_extent(bvh: Bvh) -> float:
    rest, _ = forward_kinematics(bvh.parents, bvh.offsets, np.broadcast_to(np.eye(3), (bvh.num_joints, 3, 3)))
    return float(np.ptp(rest, axis=0).max())  # largest extent of the rest pose, file units


def body_motion_from_bvh(
    bvh: Bvh, path: str | os.PathLike | None = None, scale: float | None = None
) -> BodyMotion:
    """Forward kinematics on the source skeleton, then the 22 body joints.

    Parameters
    ----------
    bvh : Bvh
        Any skeleton whose names match a convention of ``NAME_MAPS``.
    path : path-like, optional
        File named in errors.
    scale : float, optional
        Source units -> metres; default: 0.01 if the rest pose is larger than 10 units, else 1.

    Returns
    -------
    BodyMotion

    Raises
    ------
    HoigenError
        Body joints that cannot be mapped (listed), or a mapping that does not form the body tree.
    """
    index, _ = match_body_joints(bvh.names, bvh.parents, path)
    if scale is None:
        scale = 0.01 if _rest_extent(bvh) > 10.0 else 1.0
    pos, rot = forward_kinematics(
        bvh.parents, bvh.local_translations(), bvh.local_rotations()
    )  # (T, J, 3)...
    positions = pos[:, index] * scale  # (T, 22, 3)
    rotations = rot[:, index]  # (T, 22, 3, 3)
    if bvh.num_frames:
        p0, r0 = positions[0], rotations[0]
    else:  # no frames: the rest pose
        p0 = forward_kinematics(bvh.parents, bvh.offsets, np.broadcast_to(np.eye(3), (bvh.num_joints, 3, 3)))[
            0
        ]
        p0, r0 = p0[index] * scale, np.broadcast_to(np.eye(3), (22, 3, 3))
    offsets = np.zeros((22, 3))
    par = BODY_PARENTS[1:]
    offsets[1:] = np.einsum("jki,jk->ji", r0[par], p0[1:] - p0[par])  # R_parent^T (p_child - p_parent)
    names = [bvh.names[i] for i in index]
    return BodyMotion(positions, rotations, offsets, bvh.fps, names, float(scale))


def load_body_motion(path: str | os.PathLike, scale: float | None = None) -> BodyMotion:
    """``read_bvh`` + ``body_motion_from_bvh``; raises HoigenError naming ``path``."""
    return body_motion_from_bvh(read_bvh(path), path, scale)


def body_motion_to_bvh(
    positions_root: np.ndarray, world_rotations: np.ndarray, offsets: np.ndarray, fps: float
) -> Bvh:
    """A 22-joint BVH for writing generated motion.

    The joint positions of the result are those of forward kinematics with ``offsets``; only the
    pelvis position is stored. Local rotations come from the world ones via ``BODY_PARENTS``;
    channels as SAMP (pelvis ``Xposition Yposition Zposition Yrotation Zrotation Xrotation``,
    others ``Yrotation Zrotation Xrotation``, unwrapped), End Sites on the leaves.

    Parameters
    ----------
    positions_root : np.ndarray
        (T, 3) pelvis world positions, metres.
    world_rotations : np.ndarray
        (T, 22, 3, 3) world joint rotations.
    offsets : np.ndarray
        (22, 3) bone offsets (the pelvis row is ignored: written as 0).
    fps : float
        Frames per second.

    Returns
    -------
    Bvh
    """
    local = local_from_world_rotations(BODY_PARENTS, world_rotations)  # (T, 22, 3, 3)
    offs = np.array(offsets, dtype=np.float64).reshape(22, 3)
    offs[PELVIS] = 0.0
    return Bvh.from_rotations(list(BODY_JOINTS), BODY_PARENTS, offs, local, positions_root, fps, order="YZX")


def joint_steps(positions: np.ndarray) -> np.ndarray:
    """(T - 1,) metres the farthest-moving joint of (T, J, 3) positions moves from each frame to the
    next."""
    return np.linalg.norm(np.diff(positions, axis=0), axis=-1).max(axis=1)


def torso_from_vertical(positions: np.ndarray) -> np.ndarray:
    """(...,) degrees of the pelvis -> neck line of joint positions (..., 22, 3) (+Y up) from vertical."""
    t = positions[..., NECK, :] - positions[..., PELVIS, :]
    return np.degrees(np.arctan2(np.hypot(t[..., 0], t[..., 2]), t[..., 1]))


RISE_WINDOW = 5  # frames of the pelvis's vertical speed


def pelvis_rise(height: np.ndarray, fps: float) -> float:
    """The fastest vertical move (m/s, up or down) of a pelvis height track (T,) over ``RISE_WINDOW``
    frames."""
    if len(height) <= RISE_WINDOW:
        return 0.0
    return float(np.abs(height[RISE_WINDOW:] - height[:-RISE_WINDOW]).max() / RISE_WINDOW * fps)


def body_points(
    positions: np.ndarray, points: Literal["joints", "joints+bones"] = "joints+bones", bone_points: int = 3
) -> np.ndarray:
    """Points sampled on the skeleton's centre line.

    Parameters
    ----------
    positions : (T, 22, 3) world joint positions, metres.
    points : "joints" (the 22 joints) or "joints+bones" (plus ``bone_points`` interior points per bone,
        evenly spaced at fractions k / (bone_points + 1), for the 21 parent-child bones).

    Returns
    -------
    np.ndarray
        (T, P, 3) with P = 22 or 22 + 21 * bone_points.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if points == "joints":
        return pos
    if points != "joints+bones":
        raise ValueError(f"points must be 'joints' or 'joints+bones', got {points!r}")
    f = np.arange(1, bone_points + 1) / (bone_points + 1)  # (K,)
    p, c = pos[:, BODY_BONES[:, 0]], pos[:, BODY_BONES[:, 1]]  # (T, 21, 3) each
    interior = p[:, :, None] + f[None, None, :, None] * (c - p)[:, :, None]  # (T, 21, K, 3)
    return np.concatenate([pos, interior.reshape(len(pos), -1, 3)], axis=1)
