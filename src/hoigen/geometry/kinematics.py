"""Forward kinematics of joint trees, numpy and torch.

Conventions (docs/contracts.md): right-handed, +Y up, metres, seconds; rotation matrices act on
column vectors (v_parent = R @ v_local). A joint's world transform is
``child_world = parent_world * T(offset) * R_local``, i.e.

    world_rot[j] = world_rot[p] @ local_rot[j]
    world_pos[j] = world_pos[p] + world_rot[p] @ local_translation[j]

and a root (parent -1) takes its local rotation and translation as world. Joints must be ordered
parents before children (``parents[j] < j``); every function validates this. Leading axes are
batch axes (frames, batches ...): rotations (..., J, 3, 3), translations (..., J, 3), broadcast
against each other, so a (J, 3) offset table serves every frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch is imported lazily: numpy-only users (BVH IO) do not pay for it
    import torch


def validate_parents(
    parents: Sequence[int] | np.ndarray | torch.Tensor, num_joints: int | None = None
) -> np.ndarray:
    """Check a parent table and return it as a (J,) int64 numpy array.

    Parameters
    ----------
    parents : sequence of int
        (J,) parent index per joint, -1 for a root.
    num_joints : int, optional
        Expected J.

    Raises
    ------
    ValueError
        Not 1-D integers, wrong length, or a parent that does not precede its child.
    """
    if hasattr(parents, "detach"):  # a torch tensor
        parents = parents.detach().cpu().numpy()
    arr = np.asarray(parents)
    if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"parents must be a 1-D integer sequence, got shape {arr.shape} dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if num_joints is not None and len(arr) != num_joints:
        raise ValueError(f"parents has {len(arr)} entries for {num_joints} joints")
    bad = np.flatnonzero((arr < -1) | (arr >= np.arange(len(arr))))
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"joints must be given parents before children: joint {j} has parent {int(arr[j])}")
    return arr


def _check_shapes(J: int, trans_shape: tuple, rot_shape: tuple) -> None:
    if len(rot_shape) < 3 or rot_shape[-3:] != (J, 3, 3):
        raise ValueError(f"local rotations must be (..., {J}, 3, 3), got {tuple(rot_shape)}")
    if len(trans_shape) < 2 or trans_shape[-2:] != (J, 3):
        raise ValueError(f"local translations must be (..., {J}, 3), got {tuple(trans_shape)}")


def forward_kinematics(
    parents: Sequence[int] | np.ndarray, local_translations: np.ndarray, local_rotations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and rotations from local transforms (numpy).

    Parameters
    ----------
    parents : sequence of int
        (J,) parents before children, -1 for a root.
    local_translations : np.ndarray
        (..., J, 3) or (J, 3): offsets in the parent frame (a root's: its world position).
    local_rotations : np.ndarray
        (..., J, 3, 3) local rotations.

    Returns
    -------
    world_positions : np.ndarray
        (..., J, 3) float64.
    world_rotations : np.ndarray
        (..., J, 3, 3) float64.
    """
    parents = validate_parents(parents)
    trans = np.asarray(local_translations, dtype=np.float64)
    rot = np.asarray(local_rotations, dtype=np.float64)
    _check_shapes(len(parents), trans.shape, rot.shape)
    batch = np.broadcast_shapes(trans.shape[:-2], rot.shape[:-3])
    trans = np.broadcast_to(trans, batch + trans.shape[-2:])  # (..., J, 3)
    rot = np.broadcast_to(rot, batch + rot.shape[-3:])  # (..., J, 3, 3)
    world_rot: list[np.ndarray] = []
    world_pos: list[np.ndarray] = []
    for j, p in enumerate(parents):
        if p < 0:
            world_rot.append(rot[..., j, :, :])
            world_pos.append(trans[..., j, :])
        else:
            world_rot.append(world_rot[p] @ rot[..., j, :, :])  # (..., 3, 3)
            world_pos.append(world_pos[p] + (world_rot[p] @ trans[..., j, :, None])[..., 0])  # (..., 3)
    return np.stack(world_pos, axis=-2), np.stack(world_rot, axis=-3)


def forward_kinematics_torch(
    parents: Sequence[int] | np.ndarray | torch.Tensor,
    local_translations: torch.Tensor,
    local_rotations: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World joint positions and rotations from local transforms (torch, differentiable).

    Parameters
    ----------
    parents : sequence of int
        (J,) parents before children, -1 for a root.
    local_translations : torch.Tensor
        (..., J, 3) or (J, 3), batch-first.
    local_rotations : torch.Tensor
        (..., J, 3, 3).

    Returns
    -------
    world_positions : torch.Tensor
        (..., J, 3), dtype/device of the inputs.
    world_rotations : torch.Tensor
        (..., J, 3, 3).
    """
    import torch

    parents = validate_parents(parents).tolist()
    trans, rot = local_translations, local_rotations
    _check_shapes(len(parents), tuple(trans.shape), tuple(rot.shape))
    batch = torch.broadcast_shapes(trans.shape[:-2], rot.shape[:-3])
    trans = trans.expand(*batch, *trans.shape[-2:])  # (..., J, 3)
    rot = rot.expand(*batch, *rot.shape[-3:])  # (..., J, 3, 3)
    world_rot: list[torch.Tensor] = []
    world_pos: list[torch.Tensor] = []
    for j, p in enumerate(parents):
        if p < 0:
            world_rot.append(rot[..., j, :, :])
            world_pos.append(trans[..., j, :])
        else:
            world_rot.append(world_rot[p] @ rot[..., j, :, :])  # (..., 3, 3)
            world_pos.append(world_pos[p] + (world_rot[p] @ trans[..., j, :, None])[..., 0])  # (..., 3)
    return torch.stack(world_pos, dim=-2), torch.stack(world_rot, dim=-3)


def local_from_world_rotations(parents: Sequence[int] | np.ndarray, world_rot: np.ndarray) -> np.ndarray:
    """Local rotations from world rotations: ``local[j] = world[p]^T @ world[j]`` (numpy).

    Parameters
    ----------
    parents : sequence of int
        (J,) parents before children, -1 for a root (whose local rotation is its world one).
    world_rot : np.ndarray
        (..., J, 3, 3) world rotations (orthonormal).

    Returns
    -------
    np.ndarray
        (..., J, 3, 3) local rotations.
    """
    parents = validate_parents(parents, np.shape(world_rot)[-3] if np.ndim(world_rot) >= 3 else None)
    world_rot = np.asarray(world_rot, dtype=np.float64)
    parent_rot = world_rot[..., np.maximum(parents, 0), :, :]  # (..., J, 3, 3)
    local = np.swapaxes(parent_rot, -1, -2) @ world_rot  # (..., J, 3, 3)
    return np.where((parents < 0)[:, None, None], world_rot, local)


def local_from_world_rotations_torch(
    parents: Sequence[int] | np.ndarray | torch.Tensor, world_rot: torch.Tensor
) -> torch.Tensor:
    """Torch version of ``local_from_world_rotations``: (..., J, 3, 3) -> (..., J, 3, 3)."""
    import torch

    parents = validate_parents(parents, world_rot.shape[-3] if world_rot.ndim >= 3 else None)
    idx = torch.as_tensor(np.maximum(parents, 0), device=world_rot.device)
    parent_rot = world_rot.index_select(-3, idx)  # (..., J, 3, 3)
    local = parent_rot.transpose(-1, -2) @ world_rot  # (..., J, 3, 3)
    is_root = torch.as_tensor(parents < 0, device=world_rot.device)[:, None, None]  # (J, 1, 1)
    return torch.where(is_root, world_rot, local)
