"""Foot clean-up: a sliding planted foot is held in place, bone lengths unchanged, free feet untouched."""

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.pipeline.foot_cleanup import clean_feet, contact_runs, two_bone_ik


def leg_frames(T=40, slide=0.01):
    """A bent right leg whose ankle slides 1 cm per frame along x while its contact is on."""
    p = np.zeros((T, 22, 3))
    t = np.arange(T)
    p[:, sk.RIGHT_HIP] = np.stack([0.3 + 0.0 * t, np.full(T, 0.9), np.zeros(T)], 1)
    p[:, sk.RIGHT_KNEE] = np.stack([0.3 + 0.0 * t, np.full(T, 0.5), np.full(T, 0.1)], 1)
    p[:, sk.RIGHT_ANKLE] = np.stack([0.3 + slide * t, np.full(T, 0.08), np.zeros(T)], 1)
    p[:, sk.RIGHT_FOOT] = p[:, sk.RIGHT_ANKLE] + [0.0, -0.06, 0.12]
    p[:, sk.LEFT_ANKLE] = np.stack([-0.3 + 0.02 * t, np.full(T, 0.3), np.zeros(T)], 1)  # a swinging foot
    return p


def test_contact_runs():
    assert contact_runs(np.array([0, 1, 1, 0, 1, 0, 1, 1, 1], bool)) == [(1, 2), (4, 4), (6, 8)]


def test_two_bone_ik_keeps_lengths_and_reaches():
    hip, knee, ankle = np.array([[0, 1.0, 0]]), np.array([[0, 0.55, 0.1]]), np.array([[0, 0.1, 0]])
    target = np.array([[0.1, 0.15, 0.05]])
    k = two_bone_ik(hip, knee, ankle, target)
    np.testing.assert_allclose(np.linalg.norm(k - hip), np.linalg.norm(knee - hip), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(target - k), np.linalg.norm(ankle - knee), atol=1e-9)
    assert k[0, 2] > 0  # bends the way it did (the pole)


def test_planted_foot_is_held_and_lengths_kept():
    p = leg_frames()
    contacts = np.zeros((len(p), 5))
    contacts[10:35, 3] = 1.0  # right ankle on the ground
    out = clean_feet(p, contacts)
    xz = out[10:35, sk.RIGHT_ANKLE][:, [0, 2]]
    assert np.ptp(xz[:, 0]) < 1e-9 and np.ptp(xz[:, 1]) < 1e-9  # held during the run
    thigh = np.linalg.norm(out[:, sk.RIGHT_KNEE] - out[:, sk.RIGHT_HIP], axis=-1)
    shin = np.linalg.norm(out[:, sk.RIGHT_ANKLE] - out[:, sk.RIGHT_KNEE], axis=-1)
    np.testing.assert_allclose(
        thigh, np.linalg.norm(p[:, sk.RIGHT_KNEE] - p[:, sk.RIGHT_HIP], axis=-1), atol=1e-9
    )
    np.testing.assert_allclose(
        shin, np.linalg.norm(p[:, sk.RIGHT_ANKLE] - p[:, sk.RIGHT_KNEE], axis=-1), atol=1e-9
    )
    np.testing.assert_allclose(
        out[:, sk.RIGHT_FOOT] - out[:, sk.RIGHT_ANKLE], p[:, sk.RIGHT_FOOT] - p[:, sk.RIGHT_ANKLE], atol=1e-9
    )  # foot moves rigidly
    np.testing.assert_array_equal(out[:, sk.LEFT_ANKLE], p[:, sk.LEFT_ANKLE])  # no contact: untouched
    np.testing.assert_array_equal(out[:5, sk.RIGHT_ANKLE], p[:5, sk.RIGHT_ANKLE])  # before the 5-frame blend
