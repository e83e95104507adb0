"""Left/right mirror augmentation: reflect a clip and its object through the plane x = 0.

Conventions: right-handed, +Y up. Reflection M = diag(-1, 1, 1): positions p -> M p, rotations
R -> M R M (a proper rotation again), then left and right joints (and contacts) swap. The SAMP
rest pose is symmetric under M, so a mirrored left-hip rotation is a valid right-hip rotation.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hoigen.data.clips import Clip
from hoigen.data.skeleton import BODY_JOINTS

MIRROR = np.diag([-1.0, 1.0, 1.0])
MIRROR_H = np.diag([-1.0, 1.0, 1.0, 1.0])
CONTACT_SWAP = [0, 2, 1, 4, 3]  # pelvis, right/left wrist, right/left ankle


def mirrored_joint_order() -> np.ndarray:
    """Index map (22,) that swaps every left_* joint with its right_* twin."""
    index = {n: i for i, n in enumerate(BODY_JOINTS)}
    swap = {
        n: n.replace("left_", "right_") if n.startswith("left_") else n.replace("right_", "left_")
        for n in BODY_JOINTS
    }
    return np.array([index[swap[n]] for n in BODY_JOINTS])


def mirror_clip(clip: Clip) -> Clip:
    """The mirror image of a clip (named ``<name>_mirror``), with its mirrored mesh in memory."""
    from hoigen.io.mesh import load_mesh

    order = mirrored_joint_order()
    m = clip.motion
    motion = dataclasses.replace(
        m,
        positions=(m.positions @ MIRROR)[:, order],  # (T, 22, 3); M is symmetric
        rotations=(MIRROR @ m.rotations @ MIRROR)[:, order],  # (T, 22, 3, 3)
        offsets=(m.offsets @ MIRROR)[order],
    )
    mesh = (clip.mesh if clip.mesh is not None else load_mesh(clip.mesh_path)).copy()
    mesh.apply_transform(MIRROR_H)  # flips the face winding for a reflection (either mesh kind)

    def reflect(t):
        return None if t is None else MIRROR_H @ t @ MIRROR_H

    return dataclasses.replace(
        clip,
        name=f"{clip.name}_mirror",
        motion=motion,
        contacts=None if clip.contacts is None else clip.contacts[:, CONTACT_SWAP],
        goal_pelvis_to_world=reflect(clip.goal_pelvis_to_world),
        object_to_world=reflect(clip.object_to_world),
        mesh=mesh,
    )
