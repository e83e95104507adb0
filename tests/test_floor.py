"""A seated body's feet under the floor fold up onto it (knees bend); a standing body is lifted."""

import numpy as np
import pytest

from hoigen.data import skeleton as sk
from hoigen.models.weights import load_skeleton
from hoigen.pipeline.body import floor as F
from hoigen.pipeline.body.skeleton_fit import FLOOR, fit_skeleton


def rest_body() -> np.ndarray:
    """(22, 3) the skeleton's rest pose standing, its lowest joint at y = 0."""
    offsets, _ = load_skeleton()
    pos = np.zeros((22, 3))
    for j in range(1, 22):
        pos[j] = pos[sk.BODY_PARENTS[j]] + offsets[j]
    return pos - [0.0, pos[:, 1].min(), 0.0]


def seated_on_a_low_seat(drop: float) -> np.ndarray:
    """(1, 22, 3) the rest body with its thighs forward (horizontal) and shins down, then lowered by
    ``drop`` metres, so that the feet go ``drop`` minus their standing height under the floor."""
    pos = rest_body()
    for hip, knee, ankle, toe in F.LEGS:
        thigh = np.linalg.norm(pos[knee] - pos[hip])
        below = pos[[ankle, toe]] - pos[knee]  # the shin and foot hang below the knee as they stood
        pos[knee] = pos[hip] + [0.0, 0.0, thigh]
        pos[[ankle, toe]] = pos[knee] + below
    return (pos - [0.0, drop, 0.0])[None]


def lengths(pos: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos[:, sk.BODY_BONES[:, 1]] - pos[:, sk.BODY_BONES[:, 0]], axis=-1)


def test_a_seated_leg_under_the_floor_folds_up_onto_it():
    body = seated_on_a_low_seat(0.65)  # the hips 0.65 m lower than standing's
    assert body[0, :, 1].min() < FLOOR - 0.2  # the feet deep under the floor
    out = F.fold_seated_legs(body)
    for _, knee, ankle, toe in F.LEGS:
        assert min(out[0, ankle, 1], out[0, toe, 1]) == pytest.approx(FLOOR, abs=1e-6)
        assert out[0, knee, 1] > body[0, knee, 1]  # the knee comes up as it bends
    np.testing.assert_allclose(lengths(out), lengths(body), atol=1e-9)  # bones kept
    np.testing.assert_array_equal(out[0, : sk.LEFT_HIP + 1], body[0, : sk.LEFT_HIP + 1])  # pelvis, hip stay


def test_a_standing_body_under_the_floor_is_lifted_whole():
    body = rest_body()[None] - [0.0, 0.1, 0.0]  # standing, 10 cm too low
    np.testing.assert_array_equal(F.fold_seated_legs(body), body)  # a standing leg does not fold
    offsets, _ = load_skeleton()
    pos, rot = fit_skeleton(body, np.repeat(np.eye(3)[None, None], 22, 1), offsets)
    lifted, _ = F.onto_floor(pos, rot, offsets)
    assert lifted[0, :, 1].min() >= FLOOR - 1e-9
    np.testing.assert_allclose(lifted - pos, np.broadcast_to((lifted - pos)[:, :1], pos.shape), atol=1e-9)


def test_a_seated_body_stays_at_its_height():
    offsets, _ = load_skeleton()
    body = seated_on_a_low_seat(0.65)
    pos, rot = fit_skeleton(body, np.repeat(np.eye(3)[None, None], 22, 1), offsets)
    out, _ = F.onto_floor(pos, rot, offsets)
    assert out[0, sk.PELVIS, 1] == pytest.approx(pos[0, sk.PELVIS, 1], abs=1e-6)  # folded, not lifted
    assert out[0, :, 1].min() >= FLOOR - 1e-6


def test_a_toe_under_the_floor_is_turned_up_about_its_ankle():
    """A standing body whose right foot points forward and down through the floor (pitched 69 degrees
    down from its ankle): the toe turns up onto ``FLOOR`` about the ankle, the foot's length and heading
    kept; the rest of the body, the other foot and a toe already above the floor stay."""
    pos = rest_body()[None].repeat(2, 0)
    hip, knee, ankle, toe = F.LEGS[1]
    length = np.linalg.norm(pos[0, toe] - pos[0, ankle])
    front = np.cross(pos[0, sk.LEFT_HIP] - pos[0, sk.RIGHT_HIP], [0.0, 1.0, 0.0])
    front /= np.linalg.norm(front)  # the hips' front, horizontal
    down = np.cos(1.2) * front - [0.0, np.sin(1.2), 0.0]  # the foot pitched 69 degrees down
    pos[0, toe] = pos[0, ankle] + length * down
    assert pos[0, toe, 1] < FLOOR - 0.02
    offsets, _ = load_skeleton()
    out = F.toes_onto_floor(pos, offsets)
    assert out[0, toe, 1] == pytest.approx(FLOOR)
    assert np.linalg.norm(out[0, toe] - out[0, ankle]) == pytest.approx(length)
    heading = (out[0, toe] - out[0, ankle]) * [1.0, 0.0, 1.0]
    np.testing.assert_allclose(heading / np.linalg.norm(heading), front, atol=1e-9)
    assert (out[0, toe] - pos[0, toe]) @ front > 0  # turned up: further ahead
    others = np.ones(22, bool)
    others[toe] = False
    np.testing.assert_array_equal(out[0, others], pos[0, others])
    np.testing.assert_array_equal(out[1], pos[1])  # its toe is above the floor


def test_a_foot_swinging_through_straight_down_turns_up_without_a_jump(monkeypatch):
    """A right foot hanging from a low ankle swings from pointing 30 degrees forward of straight down
    to 30 degrees behind it, its toe under the floor throughout (a foot hanging off a bed). Turned up
    onto the floor, the toe keeps to the floor and its length and moves at most 2 cm a frame; keeping
    the foot's own heading, it flipped from in front of the ankle to behind it in one frame."""
    hip, knee, ankle, toe = F.LEGS[1]
    swing = np.radians(np.linspace(30.0, -30.0, 41))  # (T,) from straight down, + forward (+z)
    pos = rest_body()[None].repeat(len(swing), 0)
    pos[:, :, 1] += 0.07 - pos[0, ankle, 1]  # the ankle 7 cm over the floor
    length = np.linalg.norm(pos[0, toe] - pos[0, ankle])
    pos[:, toe] = pos[:, ankle] + length * np.stack(
        [np.zeros_like(swing), -np.cos(swing), np.sin(swing)], axis=1
    )
    assert np.all(pos[:, toe, 1] < FLOOR)
    offsets, _ = load_skeleton()

    def largest_toe_step():
        out = F.toes_onto_floor(pos, offsets)
        np.testing.assert_allclose(out[:, toe, 1], FLOOR)
        np.testing.assert_allclose(np.linalg.norm(out[:, toe] - out[:, ankle], axis=1), length)
        return np.linalg.norm(np.diff(out[:, toe], axis=0), axis=1).max()

    assert largest_toe_step() < 0.02
    monkeypatch.setattr(F, "STEEP", 1e-9)  # each frame the foot's own heading
    assert largest_toe_step() > 0.15
