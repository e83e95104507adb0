"""Forward kinematics: closed-form chains, a 4x4-matrix oracle, torch == numpy, and inverses."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hoigen.geometry.kinematics import (
    forward_kinematics,
    forward_kinematics_torch,
    local_from_world_rotations,
    local_from_world_rotations_torch,
    validate_parents,
)

PARENTS = [-1, 0, 1, 1, 3, 0]  # a small branching tree


def _rz(deg):
    return Rotation.from_euler("Z", deg, degrees=True).as_matrix()


def _ry(deg):
    return Rotation.from_euler("Y", deg, degrees=True).as_matrix()


def test_two_bone_chain_closed_form():
    # shoulder at (1, 2, 3); upper arm and forearm 0.3 m and 0.25 m along +X; elbow bent 90 deg about Z
    offsets = np.array([[1.0, 2.0, 3.0], [0.3, 0.0, 0.0], [0.25, 0.0, 0.0]])
    rot = np.stack([np.eye(3), _rz(90), np.eye(3)])[None]  # (1, 3, 3, 3)
    pos, wrot = forward_kinematics([-1, 0, 1], offsets, rot)
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [1.3, 2, 3], [1.3, 2.25, 3]], atol=1e-12)
    np.testing.assert_allclose(wrot[0, 2], _rz(90), atol=1e-12)
    # turn the whole chain 90 deg about +Y: +X maps to -Z
    rot[0, 0] = _ry(90)
    pos, wrot = forward_kinematics([-1, 0, 1], offsets, rot)
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [1, 2, 2.7], [1, 2.25, 2.7]], atol=1e-12)
    np.testing.assert_allclose(wrot[0, 2], _ry(90) @ _rz(90), atol=1e-12)


def _fk_homogeneous(parents, trans, rot):
    """Oracle: compose 4x4 matrices along each joint's path to the root (one frame)."""
    out = []
    for j in range(len(parents)):
        m, k = np.eye(4), j
        while k >= 0:
            local = np.eye(4)
            local[:3, :3], local[:3, 3] = rot[k], trans[k]
            m = local @ m
            k = parents[k]
        out.append(m)
    return np.stack(out)


def test_fk_matches_homogeneous_matrices():
    rng = np.random.default_rng(0)
    T, J = 4, len(PARENTS)
    rot = Rotation.random(T * J, random_state=1).as_matrix().reshape(T, J, 3, 3)
    trans = rng.normal(size=(T, J, 3))
    pos, wrot = forward_kinematics(PARENTS, trans, rot)
    for t in range(T):
        ref = _fk_homogeneous(PARENTS, trans[t], rot[t])
        np.testing.assert_allclose(pos[t], ref[:, :3, 3], atol=1e-12)
        np.testing.assert_allclose(wrot[t], ref[:, :3, :3], atol=1e-12)


def test_fk_broadcasts_offsets_and_batch_dims():
    rng = np.random.default_rng(2)
    J = len(PARENTS)
    rot = Rotation.random(2 * 3 * J, random_state=3).as_matrix().reshape(2, 3, J, 3, 3)
    offsets = rng.normal(size=(J, 3))
    pos, wrot = forward_kinematics(PARENTS, offsets, rot)
    assert pos.shape == (2, 3, J, 3) and wrot.shape == (2, 3, J, 3, 3)
    pos1, _ = forward_kinematics(PARENTS, np.broadcast_to(offsets, (2, 3, J, 3)), rot)
    np.testing.assert_allclose(pos, pos1)


def test_torch_fk_equals_numpy_and_is_differentiable():
    rng = np.random.default_rng(4)
    J = len(PARENTS)
    rot = Rotation.random(6 * J, random_state=5).as_matrix().reshape(2, 3, J, 3, 3)
    trans = rng.normal(size=(2, 3, J, 3))
    pos, wrot = forward_kinematics(PARENTS, trans, rot)
    tpos, twrot = forward_kinematics_torch(torch.tensor(PARENTS), torch.tensor(trans), torch.tensor(rot))
    np.testing.assert_allclose(tpos.numpy(), pos, atol=1e-12)
    np.testing.assert_allclose(twrot.numpy(), wrot, atol=1e-12)
    t_in = torch.tensor(trans[0, :1], requires_grad=True)
    r_in = torch.tensor(rot[0, :1], requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: forward_kinematics_torch(PARENTS, a, b), (t_in, r_in))


def test_local_from_world_inverts_fk():
    J = len(PARENTS)
    local = Rotation.random(5 * J, random_state=6).as_matrix().reshape(5, J, 3, 3)
    _, world = forward_kinematics(PARENTS, np.zeros((J, 3)), local)
    np.testing.assert_allclose(local_from_world_rotations(PARENTS, world), local, atol=1e-12)
    back = local_from_world_rotations_torch(PARENTS, torch.tensor(world))
    np.testing.assert_allclose(back.numpy(), local, atol=1e-12)


@pytest.mark.parametrize("bad", [[0, -1], [-1, 2, 0], [-1, -2], [[-1, 0]], [-1.0, 0.0]])
def test_parents_must_precede_children(bad):
    with pytest.raises(ValueError):
        validate_parents(bad)
    with pytest.raises(ValueError):
        forward_kinematics(bad, np.zeros((2, 3)), np.broadcast_to(np.eye(3), (1, 2, 3, 3)))


def test_shape_mismatch_is_rejected():
    with pytest.raises(ValueError, match="rotations"):
        forward_kinematics([-1, 0], np.zeros((2, 3)), np.zeros((1, 3, 3, 3)))
