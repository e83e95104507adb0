"""The skeleton fit: predicted joints and axes -> a rigid 22-joint skeleton (known answers)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoigen.data import skeleton as sk
from hoigen.geometry.kinematics import forward_kinematics, local_from_world_rotations
from hoigen.models.weights import load_skeleton
from hoigen.pipeline.body.skeleton_fit import MAIN_CHILD, _align, fit_skeleton

PARENTS = np.asarray(sk.BODY_PARENTS)


@pytest.fixture(scope="module")
def offsets():
    return load_skeleton(None)[0]  # (22, 3), the package's skeleton


def _posed(offsets, frames=50, seed=0):
    """World positions and rotations of a rigid skeleton in random poses, by forward kinematics."""
    rng = np.random.default_rng(seed)
    local = Rotation.random(frames * 22, random_state=rng).as_matrix().reshape(frames, 22, 3, 3)
    trans = np.broadcast_to(offsets, (frames, 22, 3)).copy()
    trans[:, 0] = rng.normal(size=(frames, 3))
    return forward_kinematics(PARENTS, trans, local)


def test_a_rigid_skeleton_is_its_own_fit(offsets):
    pos, rot = _posed(offsets)
    fit_pos, fit_rot = fit_skeleton(pos, rot, offsets)
    np.testing.assert_allclose(fit_pos, pos, atol=1e-9)
    np.testing.assert_allclose(fit_rot, rot, atol=1e-9)


def test_noisy_prediction_gives_a_rigid_skeleton_along_the_predicted_bones(offsets):
    pos, rot = _posed(offsets, seed=1)
    rng = np.random.default_rng(2)
    noisy_pos = pos + rng.normal(scale=0.02, size=pos.shape)
    noisy_rot = (
        Rotation.from_rotvec(rng.normal(scale=0.1, size=(50 * 22, 3))).as_matrix().reshape(rot.shape) @ rot
    )
    fit_pos, fit_rot = fit_skeleton(noisy_pos, noisy_rot, offsets)
    # rotations stay rotations, and forward kinematics of them gives the fitted positions
    np.testing.assert_allclose(
        fit_rot @ np.swapaxes(fit_rot, -1, -2), np.broadcast_to(np.eye(3), fit_rot.shape), atol=1e-9
    )
    trans = np.broadcast_to(offsets, pos.shape).copy()
    trans[:, 0] = noisy_pos[:, 0]
    fk_pos, fk_rot = forward_kinematics(PARENTS, trans, local_from_world_rotations(PARENTS, fit_rot))
    np.testing.assert_allclose(fit_pos, fk_pos, atol=1e-9)
    np.testing.assert_allclose(fit_rot, fk_rot, atol=1e-9)
    # bone lengths are the skeleton's, and each main bone points along the predicted one
    lengths = np.linalg.norm(fit_pos[:, 1:] - fit_pos[:, PARENTS[1:]], axis=-1)
    np.testing.assert_allclose(
        lengths, np.broadcast_to(np.linalg.norm(offsets[1:], axis=-1), lengths.shape), atol=1e-9
    )
    for j, c in MAIN_CHILD.items():
        want = noisy_pos[:, c] - noisy_pos[:, j]
        got = fit_pos[:, c] - fit_pos[:, j]
        cos = np.sum(want * got, -1) / np.linalg.norm(want, axis=-1) / np.linalg.norm(got, axis=-1)
        np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_align_is_the_smallest_rotation_onto_the_target():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = rng.normal(size=(200, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    v[0], v[1] = u[0], -u[1]  # identical and antiparallel
    r = _align(u, v)
    np.testing.assert_allclose((r @ u[..., None])[..., 0], v, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)
    np.testing.assert_allclose(r[0], np.eye(3), atol=1e-12)
    angle = np.arccos(np.clip((np.trace(r, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    np.testing.assert_allclose(angle[2:], np.arccos(np.clip(np.sum(u * v, -1), -1, 1))[2:], atol=1e-7)
