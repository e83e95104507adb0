"""Rotations against scipy, planar root transforms by closed form and round trips."""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoigen.geometry import planar, rotations


@pytest.mark.parametrize("order", ["YZX", "ZYX", "XYZ", "ZXY", "XZY", "YXZ"])
def test_euler_matches_scipy_and_round_trips(order):
    rng = np.random.default_rng(0)
    ang = rng.uniform(-1.4, 1.4, size=(50, 3))
    ours = rotations.euler_to_mat(ang, order)
    ref = Rotation.from_euler(order, ang).as_matrix()  # upper case = intrinsic
    np.testing.assert_allclose(ours, ref, atol=1e-12)
    np.testing.assert_allclose(
        rotations.euler_to_mat(rotations.mat_to_euler(ours, order), order), ours, atol=1e-9
    )


def test_quaternion_xyzw_matches_scipy():
    q = Rotation.random(20, random_state=1).as_quat()  # xyzw
    np.testing.assert_allclose(rotations.quat_to_mat(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    back = rotations.mat_to_quat(rotations.quat_to_mat(q))
    np.testing.assert_allclose(np.abs(np.sum(back * q, -1)), 1.0, atol=1e-9)


def test_forward_up_round_trip_and_rest_pose():
    mats = Rotation.random(30, random_state=2).as_matrix()
    f, u = rotations.mat_to_forward_up(mats)
    np.testing.assert_allclose(rotations.forward_up_to_mat(f, u), mats, atol=1e-9)
    f0, u0 = rotations.mat_to_forward_up(np.eye(3))
    np.testing.assert_allclose(f0, [0, 0, -1])
    np.testing.assert_allclose(u0, [0, 1, 0])


def test_yaw_convention():
    m = rotations.yaw_to_mat(np.pi / 2)
    np.testing.assert_allclose(m @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # 90 deg ccw from above: +Z -> +X
    r = planar.root_from_xz_yaw(0, 0, np.pi / 2)
    np.testing.assert_allclose(r, [0, 0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(planar.root_rotation(r), m, atol=1e-12)


def test_slerp_halfway():
    q0 = Rotation.identity().as_quat()
    q1 = Rotation.from_euler("Y", 1.0).as_quat()
    mid = rotations.slerp(q0, q1, 0.5)
    np.testing.assert_allclose(Rotation.from_quat(mid).as_euler("YXZ")[0], 0.5, atol=1e-9)


def test_planar_round_trips():
    rng = np.random.default_rng(3)
    a = planar.root_from_xz_yaw(*rng.normal(size=(3, 10)))
    b = planar.root_from_xz_yaw(*rng.normal(size=(3, 10)))
    rel = planar.relative_root(a, b)
    np.testing.assert_allclose(planar.compose_root(a, rel), b, atol=1e-12)
    pts = rng.normal(size=(10, 7, 3))
    np.testing.assert_allclose(planar.root_to_world(planar.world_to_root(pts, a), a), pts, atol=1e-12)
    # closed form: a root at (1, 0, 2) facing +X has its left (+X local) along world -Z, so the
    # world point (1, 0.5, 3) lies on its right
    r = planar.root_from_xz_yaw(1.0, 2.0, np.pi / 2)
    np.testing.assert_allclose(
        planar.world_to_root(np.array([[1.0, 0.5, 3.0]]), r), [[-1.0, 0.5, 0.0]], atol=1e-12
    )
    # the homogeneous matrix agrees with root_to_world
    m = planar.root_to_mat(a)
    np.testing.assert_allclose(
        np.einsum("bij,bpj->bpi", m[:, :3, :3], pts) + m[:, None, :3, 3],
        planar.root_to_world(pts, a),
        atol=1e-12,
    )


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_mat_to_euler_matches_scipy(order):
    """The numpy Euler extraction agrees with scipy's, at gimbal lock too (last angle 0 there)."""
    mats = Rotation.random(200, random_state=3).as_matrix()
    np.testing.assert_allclose(
        rotations.mat_to_euler(mats, order), Rotation.from_matrix(mats).as_euler(order), atol=1e-12
    )
    ang = np.random.default_rng(4).uniform(-3, 3, (20, 3))
    ang[:, 1] = np.pi / 2 * np.sign(ang[:, 1])
    locked = rotations.euler_to_mat(ang, order)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns of the gimbal lock
        ref = Rotation.from_matrix(locked).as_euler(order)
    np.testing.assert_allclose(rotations.mat_to_euler(locked, order), ref, atol=1e-9)
    np.testing.assert_allclose(
        rotations.euler_to_mat(rotations.mat_to_euler(locked, order), order), locked, atol=1e-12
    )


def test_mat_to_quat_and_rotvec_match_scipy():
    """The numpy quaternion and axis-angle conversions agree with scipy's, near 0 and pi too."""
    mats = Rotation.random(500, random_state=5).as_matrix()
    tiny = Rotation.from_rotvec(np.random.default_rng(6).normal(size=(20, 3)) * 1e-5).as_matrix()
    axes = np.random.default_rng(7).normal(size=(20, 3))
    half = Rotation.from_rotvec(np.pi * axes / np.linalg.norm(axes, axis=1, keepdims=True)).as_matrix()
    mats = np.concatenate([mats, tiny, np.eye(3)[None], half])  # the last 20: turns by pi
    q = rotations.mat_to_quat(mats)
    ref = Rotation.from_matrix(mats).as_quat()
    ref = np.where(ref[:, 3:4] < 0, -ref, ref)
    np.testing.assert_allclose(np.abs((q * ref).sum(-1)), 1.0, atol=1e-12)  # the same rotation
    np.testing.assert_allclose(q[:-20], ref[:-20], atol=1e-12)  # and the same sign away from pi
    np.testing.assert_allclose(rotations.quat_to_mat(q), mats, atol=1e-12)
    rv = rotations.mat_to_rotvec(mats)
    np.testing.assert_allclose(Rotation.from_rotvec(rv).as_matrix(), mats, atol=1e-12)
    np.testing.assert_allclose(rv[:-20], Rotation.from_matrix(mats[:-20]).as_rotvec(), atol=1e-12)
