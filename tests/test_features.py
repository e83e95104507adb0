"""Per-frame features on synthetic inputs with closed-form answers."""

import numpy as np
import pytest

from hoigen.data import features as F
from hoigen.data import skeleton as sk
from hoigen.geometry import planar
from hoigen.geometry.rotations import yaw_to_mat


def standing_joints(x=0.0, z=0.0, yaw=0.0, pelvis_height=0.9):
    """A crude 22-joint body facing +Z (left = +X) rotated by yaw and moved to (x, z)."""
    p = np.zeros((22, 3))
    p[:, 1] = pelvis_height
    p[sk.LEFT_HIP] = [0.1, pelvis_height - 0.05, 0]
    p[sk.RIGHT_HIP] = [-0.1, pelvis_height - 0.05, 0]
    p[sk.LEFT_SHOULDER] = [0.2, pelvis_height + 0.5, 0]
    p[sk.RIGHT_SHOULDER] = [-0.2, pelvis_height + 0.5, 0]
    p[sk.LEFT_ANKLE] = [0.1, 0.05, 0]
    p[sk.RIGHT_ANKLE] = [-0.1, 0.05, 0]
    p[sk.PELVIS] = [0, pelvis_height, 0]
    return p @ yaw_to_mat(yaw).T + np.array([x, 0, z])


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, np.pi])
def test_root_yaw_of_synthetic_pose(yaw):
    root = F.root_from_joints(standing_joints(1.0, -2.0, yaw)[None])[0]
    np.testing.assert_allclose(root, [1.0, -2.0, np.sin(yaw), np.cos(yaw)], atol=1e-12)


def test_pose_features_in_root_frame():
    T = 5
    pos = np.stack(
        [standing_joints(0.1 * t, 0.0, np.pi / 2) for t in range(T)]
    )  # walking along +X, facing +X
    rot = np.broadcast_to(yaw_to_mat(np.pi / 2), (T, 22, 3, 3))
    roots = F.root_from_joints(pos)
    pose = F.pose_features(pos, rot, roots, fps=30.0).reshape(T, 22, 12)
    # joint positions in the root frame equal the un-rotated body
    np.testing.assert_allclose(pose[:, :, :3], np.broadcast_to(standing_joints(), (T, 22, 3)), atol=1e-6)
    # the velocity is 3 m/s straight ahead (+Z in the root frame)
    np.testing.assert_allclose(pose[:, :, 9:], np.broadcast_to([0, 0, 3.0], (T, 22, 3)), atol=1e-5)
    # a body rotated by +90 deg yaw: local -Z axis (forward) -> world -X, which is -Z... in the root frame
    fwd_world = yaw_to_mat(np.pi / 2) @ [0, 0, -1]
    np.testing.assert_allclose(
        pose[0, 0, 3:6], planar.vectors_to_root(fwd_world[None], roots[0])[0], atol=1e-6
    )


def test_extended_roots_mirror_continues_lines():
    roots = np.stack([planar.root_from_xz_yaw(0.1 * t, 0.0, 0.3) for t in range(10)])
    ext = F.extended_roots(roots, np.array([-3, 12]))
    np.testing.assert_allclose(ext[:, 0], [-0.3, 1.2], atol=1e-12)
    rep = F.extended_roots(roots, np.array([-3, 12]), mode="repeat")
    np.testing.assert_allclose(rep[:, 0], [0.0, 0.9], atol=1e-12)


def test_state_layout():
    T = 100
    roots = np.stack([planar.root_from_xz_yaw(0.0, 0.05 * t, 0.0) for t in range(T)])  # +Z at 1.5 m/s
    actions = np.zeros((T, 5))
    actions[:, 1] = 1.0
    contacts = np.zeros((T, 5))
    contacts[:, 3] = 1.0
    state = F.state_features(roots, actions, contacts)
    assert state.shape == (T, 122)
    w = state[50, :117].reshape(13, 9)
    np.testing.assert_allclose(w[:, 1], 0.05 * F.TRAJ_OFFSETS, atol=1e-6)  # z ahead/behind
    np.testing.assert_allclose(w[F.PIVOT, :4], [0, 0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(w[:, 4:], np.broadcast_to([0, 1, 0, 0, 0], (13, 5)))
    np.testing.assert_allclose(state[50, 117:], [0, 0, 0, 1, 0])


def test_bidirectional_traj_straight_line():
    roots = np.stack([planar.root_from_xz_yaw(0.0, 0.5 * k, 0.0) for k in range(4)])
    t = F.bidirectional_traj(roots)
    np.testing.assert_allclose(t[:-1, :4], np.broadcast_to([0, 0.5, 0, 1], (3, 4)), atol=1e-12)
    np.testing.assert_allclose(t[-1, :4], [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(t[:, 5], 0.5 * np.arange(4), atol=1e-12)  # absolute z
    np.testing.assert_allclose(t[:, 9], 0.5 * np.arange(4) - 1.5, atol=1e-12)  # inverse z


def test_tokens_mirror_each_other():
    s, g = planar.root_from_xz_yaw(0, 0, 0), planar.root_from_xz_yaw(1.0, 2.0, np.pi / 2)
    a = np.eye(5)[1]
    gt = F.goal_token(s, g, a)
    rt = F.root_token(s, g, a)
    np.testing.assert_allclose(gt[:4], [1.0, 2.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(planar.compose_root(g, rt[:4]), s, atol=1e-12)


def box_distance(lo, hi):
    lo, hi = np.asarray(lo), np.asarray(hi)

    def dist(p):
        d = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        return np.linalg.norm(d, axis=-1)

    return dist


def test_contacts_on_a_synthetic_sit():
    seat = box_distance([-0.3, 0.0, -0.3], [0.3, 0.45, 0.3])
    T = 40
    pos = np.stack([standing_joints(0.0, 3.0) for _ in range(T)])  # standing far away ...
    sitting = standing_joints(0.0, 0.0, pelvis_height=0.55)  # ... then sitting 10 cm above the seat
    sitting[sk.LEFT_ANKLE, 1] = sitting[sk.RIGHT_ANKLE, 1] = 0.05
    pos[20:] = sitting
    thresholds = np.array([0.15, 0.10, 0.10, 0.05, 0.05])
    c = F.geometric_contacts(pos, seat, thresholds, fps=30.0, floor=False)
    assert c[:17, 0].sum() == 0 and c[23:, 0].min() == 1  # pelvis contact only while seated
    np.testing.assert_array_equal(c[:, 1:3], 0)  # hands in the air
    with_floor = F.geometric_contacts(pos, seat, thresholds, fps=30.0, floor=True)
    assert with_floor[:, 3:].min() == 1  # ankles 5 cm above the floor, not moving


def test_interaction_blocks_prefer_liedown():
    a = np.zeros((100, 5))
    a[10:20, 3] = 1.0
    a[30:60, 4] = 1.0
    action, blocks = F.interaction_blocks(a)
    assert action == 4 and blocks == [(30, 59)]
