"""Foot lock: a creeping planted toe is held, within MAX_DRIFT of the model's; swings and lengths kept."""

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.pipeline.body import foot_cleanup as fc
from hoigen.pipeline.body.foot_cleanup import contact_runs, lock_feet, two_bone_ik

FPS = 30.0
TOE = np.array([0.0, -0.08, 0.12])  # toe from ankle


def leg(ankle: np.ndarray, hip: np.ndarray) -> np.ndarray:
    """(T, 22, 3) with the right leg (bones of about 0.42 m) reaching from ``hip`` (T, 3) to ``ankle``
    (T, 3), the knee bent forward (+z); every other joint at the hip."""
    p = np.repeat(hip[:, None], 22, 1).copy()
    knee0 = hip + [0.0, -0.42, 0.05]
    p[:, sk.RIGHT_KNEE] = two_bone_ik(hip, knee0, knee0 + [0.0, -0.42, 0.0], ankle)
    p[:, sk.RIGHT_ANKLE] = ankle
    p[:, sk.RIGHT_FOOT] = ankle + TOE
    return p


def walking_leg(creep: float = 0.01):
    """Stance frames 0-29 and 45-59 (toe on the floor, creeping ``creep`` m per frame along x), a
    fast high swing between; the hip moves along at the same pace."""
    t = np.arange(60)
    x = creep * t.astype(float)
    y = np.full(60, 0.08)
    x[30:45] = x[29] + np.linspace(0.1, 0.45, 15)  # 3-6 m/s
    y[30:45] = 0.08 + 0.12 * np.sin(np.linspace(0, np.pi, 17)[1:-1])
    x[45:] = x[44] + creep * np.arange(1, 16)
    ankle = np.stack([x, y, np.zeros(60)], 1)
    hip = np.stack([creep * t + 0.1, np.full(60, 0.8), np.zeros(60)], 1)
    return leg(ankle, hip)


def toe_speed(p: np.ndarray, frames) -> np.ndarray:
    xz = p[:, sk.RIGHT_FOOT][:, [0, 2]]
    return np.linalg.norm(np.diff(xz, axis=0), axis=-1)[frames] * FPS


def test_contact_runs():
    assert contact_runs(np.array([0, 1, 1, 0, 1, 0, 1, 1, 1], bool)) == [(1, 2), (4, 4), (6, 8)]


def test_two_bone_ik_keeps_lengths_and_reaches():
    hip, knee, ankle = np.array([[0, 1.0, 0]]), np.array([[0, 0.55, 0.1]]), np.array([[0, 0.1, 0]])
    target = np.array([[0.1, 0.15, 0.05]])
    k = two_bone_ik(hip, knee, ankle, target)
    np.testing.assert_allclose(np.linalg.norm(k - hip), np.linalg.norm(knee - hip), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(target - k), np.linalg.norm(ankle - knee), atol=1e-9)
    assert k[0, 2] > 0  # bends the way it did (the pole)


def bone(p, a, b):
    return np.linalg.norm(p[:, a] - p[:, b], axis=-1)


def test_a_creeping_planted_toe_is_held_and_the_swing_left_alone():
    p = walking_leg()
    out = lock_feet(p, FPS)
    stance = np.r_[0:29, 45:59]
    assert np.median(toe_speed(p, stance)) > 0.25  # the input creeps at 0.3 m/s
    assert np.median(toe_speed(out, stance)) < 0.01  # held
    moved = np.linalg.norm(out[:, sk.RIGHT_FOOT] - p[:, sk.RIGHT_FOOT], axis=-1)
    assert moved.max() <= fc.MAX_DRIFT + 1e-9  # never far from where the model put it
    np.testing.assert_array_equal(out[34:40], p[34:40])  # the swing, beyond the ramps: untouched
    feet = [sk.RIGHT_ANKLE, sk.RIGHT_FOOT]
    np.testing.assert_allclose(out[:, feet, 1], p[:, feet, 1], atol=1e-9)  # their heights kept
    for a, b in ((sk.RIGHT_HIP, sk.RIGHT_KNEE), (sk.RIGHT_KNEE, sk.RIGHT_ANKLE)):
        np.testing.assert_allclose(bone(out, a, b), bone(p, a, b), atol=1e-9)
    np.testing.assert_allclose(
        out[:, sk.RIGHT_FOOT] - out[:, sk.RIGHT_ANKLE], p[:, sk.RIGHT_FOOT] - p[:, sk.RIGHT_ANKLE]
    )
    np.testing.assert_array_equal(out[:, sk.LEFT_ANKLE], p[:, sk.LEFT_ANKLE])  # nothing planted there


def test_a_long_creep_moves_the_hold_on():
    """A toe creeping 0.6 m on the floor is held in pieces, each within MAX_DRIFT."""
    t = np.arange(60)
    ankle = np.stack([0.01 * t, np.full(60, 0.08), np.zeros(60)], 1)
    hip = np.stack([0.01 * t, np.full(60, 0.8), np.zeros(60)], 1)
    p = leg(ankle, hip)
    out = lock_feet(p, FPS)
    moved = np.linalg.norm(out[:, sk.RIGHT_FOOT] - p[:, sk.RIGHT_FOOT], axis=-1)
    assert moved.max() <= fc.MAX_DRIFT + 1e-9
    held = np.flatnonzero(toe_speed(out, slice(None)) < 1e-6)
    assert len(held) > 30  # most frames still hold still
    assert np.ptp(out[:, sk.RIGHT_FOOT, 0]) > 0.4  # and the foot does go along


def test_an_unreachable_hold_stops_at_the_leg_length():
    """The hip runs away from a planted toe: the ankle follows only as far as the leg reaches."""
    t = np.arange(40)
    ankle = np.stack([0.02 * t, np.full(40, 0.08), np.zeros(40)], 1)  # the model drags the foot along
    hip = np.stack([0.02 * t + 0.3, np.full(40, 0.85), np.zeros(40)], 1)
    p = leg(ankle, hip)
    p[:, sk.RIGHT_FOOT] = ankle + [0.0, -0.08, 0.0]
    out = lock_feet(p, FPS)
    length = bone(p, sk.RIGHT_HIP, sk.RIGHT_KNEE) + bone(p, sk.RIGHT_KNEE, sk.RIGHT_ANKLE)
    assert np.all(bone(out, sk.RIGHT_HIP, sk.RIGHT_ANKLE) <= length + 1e-9)
    np.testing.assert_allclose(
        bone(out, sk.RIGHT_KNEE, sk.RIGHT_ANKLE), bone(p, sk.RIGHT_KNEE, sk.RIGHT_ANKLE), atol=1e-9
    )
    assert np.all(np.isfinite(out))
