"""Push-out: joints and bone points inside the object come out, smoothly, and nothing else moves."""

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.eval.body import body_points
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline import push_out as po

# a mattress: 2 x 0.5 x 2 m, its top at y = 0.5, its near edge at z = -1
MATTRESS = ObjectField(box((2.0, 0.5, 2.0), (0.0, 0.25, 0.0)), resolution=0.03, margin=0.2)


def body_far_away(t_len: int) -> np.ndarray:
    """(T, 22, 3) every joint 3 m from the mattress."""
    p = np.zeros((t_len, 22, 3))
    p[..., 0] = 3.0 + 0.01 * np.arange(22)
    p[..., 1] = 1.0
    return p


def deepest(p: np.ndarray) -> float:
    return float(MATTRESS.signed_distance(body_points(p)).max())


def test_a_body_outside_is_left_alone():
    p = body_far_away(20)
    out, moved = po.push_out(p, MATTRESS)
    assert not moved
    np.testing.assert_array_equal(out, p)


def test_a_shin_through_the_edge_is_carried_out_whole():
    """Knee above the mattress, ankle in front of it: both joints outside, the shin's middle inside."""
    p = body_far_away(30)
    p[:, sk.LEFT_KNEE] = [0.0, 0.55, -0.95]
    p[:, sk.LEFT_ANKLE] = [0.0, 0.15, -1.06]
    p[:, sk.LEFT_FOOT] = [0.0, 0.05, -1.15]
    assert MATTRESS.signed_distance(p[:, [sk.LEFT_KNEE, sk.LEFT_ANKLE]]).max() < 0  # the ends are out
    assert deepest(p) > 0.02  # the metric sees the shin inside
    out, moved = po.push_out(p, MATTRESS)
    assert moved
    assert deepest(out) <= po.TOLERANCE + 0.005
    np.testing.assert_array_equal(out[:, sk.RIGHT_KNEE], p[:, sk.RIGHT_KNEE])  # the far leg stays


def test_a_brief_dip_is_pushed_out_without_a_jump():
    """A wrist dips 6 cm into the mattress for a few frames: pushed out, and it never jumps."""
    t = np.arange(60)
    p = body_far_away(60)
    depth = 0.06 * np.exp(-0.5 * ((t - 30) / 3.0) ** 2)  # (T,)
    p[:, sk.RIGHT_WRIST] = np.stack([0.01 * t - 0.3, 0.5 - depth, np.zeros(60)], 1)  # over the middle
    p[:, sk.RIGHT_ELBOW] = p[:, sk.RIGHT_WRIST] + [0.0, 0.25, 0.0]
    out, _ = po.push_out(p, MATTRESS)
    wrist = MATTRESS.signed_distance(out[:, sk.RIGHT_WRIST])
    assert wrist.max() <= po.TOLERANCE + 0.005
    steps = np.linalg.norm(np.diff(out[:, sk.RIGHT_WRIST], axis=0), axis=-1)
    assert steps.max() < 0.03  # 0.9 m/s: no frame pops


def test_depth_near_reads_the_field_only_near_the_objects():
    """Where the field is read it is the field's; elsewhere -inf, and a scene takes the largest."""
    from hoigen.geometry.scene_field import SceneField

    rng = np.random.default_rng(0)
    pts = rng.uniform([-2.0, -0.5, -2.0], [2.0, 1.5, 2.0], size=(40, 5, 3))  # (T, P, 3) groups
    near = MATTRESS.depth_near(pts, po.BOX_PAD)
    full = MATTRESS.signed_distance(pts)
    read = np.isfinite(near)
    np.testing.assert_array_equal(near[read], full[read])
    assert read.any() and not read.all()
    assert np.all(full[~read] < 0)  # nothing unread is inside
    other = ObjectField(box((0.5, 0.5, 0.5), (1.5, 0.25, 1.5)), resolution=0.03, margin=0.2)
    scene = SceneField([MATTRESS, other], ["mattress", "stool"])
    np.testing.assert_array_equal(
        scene.depth_near(pts, po.BOX_PAD), np.maximum(near, other.depth_near(pts, po.BOX_PAD))
    )
