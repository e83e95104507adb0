"""The seated legs' feet drawn in where a thigh goes through the seat's front edge; hips in the seat
lifted out of it; a hanging leg's thigh turned up out of a high seat's edge."""

from __future__ import annotations

import numpy as np

from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline.body.foot_cleanup import LEGS
from hoigen.pipeline.body.seated_legs import (
    MAX_LIFT,
    TOLERANCE,
    _leg_depth,
    draw_in_feet,
    lift_out_of_seat,
    raise_hanging_thighs,
)

# a seat block 0.45 m high, its front face at z = 0.25
SEAT = ObjectField(box((0.6, 0.45, 0.55), (0.0, 0.225, -0.025)), resolution=0.02, margin=0.2)


def _legs(hip_height: float, knee: tuple[float, float]) -> np.ndarray:
    """(30, 22, 3): both legs with the hip at ``hip_height`` over z = 0, the knee at (y, z)."""
    pos = np.zeros((30, 22, 3))
    for (hip, kn, ankle, toe), x in zip(LEGS, (0.1, -0.1), strict=True):
        pos[:, hip] = [x, hip_height, 0.0]
        pos[:, kn] = [x, knee[0], knee[1]]
        pos[:, ankle] = [x, 0.08, 0.55]
        pos[:, toe] = [x, 0.02, 0.65]
    return pos


def test_a_thigh_through_the_seat_front_draws_its_foot_in_and_the_knee_rises():
    pos = _legs(0.47, (0.38, 0.40))  # the knee hangs 7 cm below the seat: the thigh cuts its edge
    hip, knee, ankle, toe = LEGS[0]
    before = _leg_depth(SEAT, pos[:, hip], pos[:, knee], pos[:, ankle])
    assert before.min() > 2 * TOLERANCE
    out = draw_in_feet(pos, SEAT)
    for hip, knee, ankle, toe in LEGS:
        after = _leg_depth(SEAT, out[:, hip], out[:, knee], out[:, ankle])
        assert after.max() <= TOLERANCE + 1e-6
        assert np.all(out[:, knee, 1] > pos[:, knee, 1])  # the knee rose
        np.testing.assert_allclose(out[:, ankle, 1], pos[:, ankle, 1])  # the foot stays on the floor
        assert np.all(out[:, ankle, 2] < pos[:, ankle, 2])  # drawn in, toward below the hip
        np.testing.assert_allclose(out[:, toe] - out[:, ankle], pos[:, toe] - pos[:, ankle])
        for a, b in ((hip, knee), (knee, ankle)):  # bone lengths kept
            np.testing.assert_allclose(
                np.linalg.norm(out[:, b] - out[:, a], axis=-1), np.linalg.norm(pos[:, b] - pos[:, a], axis=-1)
            )
        np.testing.assert_array_equal(out[:, hip], pos[:, hip])


def test_clear_and_standing_legs_are_left_alone():
    clear = _legs(0.47, (0.50, 0.40))  # the knee over the seat's edge
    np.testing.assert_array_equal(draw_in_feet(clear, SEAT), clear)
    standing = _legs(0.95, (0.40, 0.1))  # a knee in the seat, but the hip high for the leg: not seated
    hip, knee, ankle, _ = LEGS[0]
    assert _leg_depth(SEAT, standing[:, hip], standing[:, knee], standing[:, ankle]).min() > TOLERANCE
    np.testing.assert_array_equal(draw_in_feet(standing, SEAT), standing)
    swinging = _legs(0.47, (0.38, 0.40))  # through the edge, but the feet swing 3 cm a frame (lying down)
    swinging[:, [3, 4, 7, 8], 0] += 0.03 * np.arange(30)[:, None]
    np.testing.assert_array_equal(draw_in_feet(swinging, SEAT), swinging)


def test_hips_in_the_seat_are_lifted_out_and_the_feet_stay():
    """Seated with the hips 3 cm into the seat's top (0.45 m), the knees over its edge: the body rises
    until the hips are no deeper than ``TOLERANCE``; the feet stay on the floor, the knees follow.
    Hips on the seat and a standing body are left alone."""
    pos = _legs(0.42, (0.45, 0.30))
    pos[:, 0] = [0.0, 0.44, -0.02]  # the pelvis between the hips, the neck above it: sitting up
    pos[:, 16] = [0.0, 0.95, -0.1]
    out = lift_out_of_seat(pos, SEAT)
    hips = [0] + [leg[0] for leg in LEGS]
    assert SEAT.depth_near(out[:, hips], 0.05).max() <= TOLERANCE + 0.002
    assert 0.015 < (out[:, 0, 1] - pos[:, 0, 1]).min() <= MAX_LIFT
    for hip, knee, ankle, toe in LEGS:
        np.testing.assert_allclose(out[:, [ankle, toe]], pos[:, [ankle, toe]])
        for a, b in ((hip, knee), (knee, ankle)):  # bone lengths kept
            np.testing.assert_allclose(
                np.linalg.norm(out[:, b] - out[:, a], axis=-1), np.linalg.norm(pos[:, b] - pos[:, a], axis=-1)
            )
    on_seat = _legs(0.46, (0.47, 0.30))
    np.testing.assert_array_equal(lift_out_of_seat(on_seat, SEAT), on_seat)
    standing = _legs(0.95, (0.40, 0.1))
    np.testing.assert_array_equal(lift_out_of_seat(standing, SEAT), standing)
    lying = pos.copy()
    lying[:, 16] = [0.0, 0.5, -0.5]  # the torso 85 degrees from vertical
    np.testing.assert_array_equal(lift_out_of_seat(lying, SEAT), lying)


def test_a_thigh_dipping_in_and_out_draws_its_foot_in_once():
    """Through a 90-frame hold the knee dips below the seat's edge for 8 frames in every 30 (the thigh
    in and out of the edge): the foot is drawn in once and held there, not in and out three times (the
    foot lock then held the foot at its mean, the thigh 2 cm into a low table's edge)."""
    dip = np.arange(90) % 30 < 8  # (T,)
    pos = np.concatenate([_legs(0.47, (0.38, 0.40))] * 3)
    clear = _legs(0.47, (0.50, 0.40))[0]
    pos[~dip] = clear
    out = draw_in_feet(pos, SEAT)
    for hip, knee, ankle, _ in LEGS:
        assert np.ptp(out[20:70, ankle, 2]) < 1e-3  # one draw, held (eased at the stretch's ends)
        assert out[0, ankle, 2] < pos[0, ankle, 2]  # drawn in
        after = _leg_depth(SEAT, out[:, hip], out[:, knee], out[:, ankle])
        assert after[dip].max() <= TOLERANCE + 1e-6


def test_a_held_draw_does_not_put_a_foot_into_the_base(monkeypatch):
    """As above, but with a plinth on the floor 1 cm behind the still ankles (an armchair's base): the
    frames that need no draw keep their feet out of it (within the tolerance), rather than hold a
    draw that takes the foot 3 cm or more into it (as they do when every held draw is let through)."""
    import hoigen.pipeline.body.seated_legs as S

    base = ObjectField(box((0.6, 0.12, 0.3), (0.0, 0.06, 0.39)), resolution=0.02, margin=0.2)  # z 0.24-0.54

    class SeatAndBase:  # the seat block and the plinth as one field
        def depth_near(self, points, pad):
            return np.maximum(SEAT.depth_near(points, pad), base.depth_near(points, pad))

    t = np.arange(180)
    dip = t % 60 < 8  # (T,) 8 frames in every 60
    pos = np.concatenate([_legs(0.47, (0.38, 0.40))] * 6)
    pos[~dip] = _legs(0.47, (0.50, 0.40))[0]
    hip, knee, ankle, toe = LEGS[0]
    far = np.abs(t[:, None] - t[dip][None]).min(axis=1) > 15  # (T,) beyond the draws' spread

    def clear_frames_ankle_in_base(out):
        return float(base.depth_near(out[far][:, None, ankle], 0.05).max())

    assert clear_frames_ankle_in_base(draw_in_feet(pos, SeatAndBase())) <= TOLERANCE
    monkeypatch.setattr(S, "_drawn_depth", lambda positions, leg, field, draw: np.full(len(draw), -1.0))
    assert clear_frames_ankle_in_base(draw_in_feet(pos, SeatAndBase())) > 0.03


# a high seat block 0.70 m high (a bar stool's, a tall sofa's), its front face at z = 0.25
HIGH_SEAT = ObjectField(box((0.6, 0.70, 0.55), (0.0, 0.35, -0.025)), resolution=0.02, margin=0.2)


def _hanging(knee: tuple[float, float], ankle: tuple[float, float]) -> np.ndarray:
    """(30, 22, 3): sitting up on the high seat, the hips at 0.72 m over z = 0, knee and ankle at
    (y, z) each."""
    pos = np.zeros((30, 22, 3))
    pos[:, 0] = [0.0, 0.74, -0.02]
    pos[:, 16] = [0.0, 1.25, -0.1]  # the neck over the pelvis: sitting up
    for (hip, kn, an, toe), x in zip(LEGS, (0.1, -0.1), strict=True):
        pos[:, hip] = [x, 0.72, 0.0]
        pos[:, kn] = [x, *knee]
        pos[:, an] = [x, *ankle]
        pos[:, toe] = [x, ankle[0] - 0.04, ankle[1] + 0.1]
    return pos


def test_a_hanging_thigh_through_a_high_seats_edge_turns_up_and_the_shin_still_hangs():
    """The thighs slope down 16 degrees from the hips (as on the data's lower seats) and cut the high
    seat's front edge; the feet hang 0.3 m over the floor. Each thigh turns up about its hip until it
    is out (within ``TOLERANCE``); the shin and foot keep their direction; bone lengths kept. Legs on
    a seat that is low enough to reach the floor, shins held out level and legs that swing are left
    alone."""
    pos = _hanging((0.61, 0.38), (0.30, 0.48))
    hip, knee, ankle, toe = LEGS[0]
    f = np.array([0.25, 0.5, 0.75])[None, :, None]
    thigh = pos[:, hip, None] + f * (pos[:, knee] - pos[:, hip])[:, None]
    assert HIGH_SEAT.depth_near(thigh, 0.05).max(axis=1).min() > 2 * TOLERANCE
    out = raise_hanging_thighs(pos, HIGH_SEAT)
    for hip, knee, ankle, toe in LEGS:
        thigh = out[:, hip, None] + f * (out[:, knee] - out[:, hip])[:, None]
        assert HIGH_SEAT.depth_near(thigh, 0.05).max() <= TOLERANCE + 1e-6
        assert np.all(out[:, knee, 1] > pos[:, knee, 1] + 0.03)  # the knee rose
        np.testing.assert_array_equal(out[:, hip], pos[:, hip])
        np.testing.assert_allclose(out[:, ankle] - out[:, knee], pos[:, ankle] - pos[:, knee], atol=1e-12)
        np.testing.assert_allclose(out[:, toe] - out[:, ankle], pos[:, toe] - pos[:, ankle], atol=1e-12)
        np.testing.assert_allclose(
            np.linalg.norm(out[:, knee] - out[:, hip], axis=-1),
            np.linalg.norm(pos[:, knee] - pos[:, hip], axis=-1),
        )
    on_floor = _hanging((0.61, 0.38), (0.08, 0.48))  # the feet down: drawn in, not raised
    np.testing.assert_array_equal(raise_hanging_thighs(on_floor, HIGH_SEAT), on_floor)
    lifted = _hanging((0.61, 0.38), (0.58, 0.78))  # the shin held out level (legs lifted onto a bed)
    np.testing.assert_array_equal(raise_hanging_thighs(lifted, HIGH_SEAT), lifted)
    swinging = pos.copy()
    swinging[:, [3, 4, 7, 8], 0] += 0.03 * np.arange(30)[:, None]  # 3 cm a frame: lying down
    np.testing.assert_array_equal(raise_hanging_thighs(swinging, HIGH_SEAT), swinging)


def _reclined(pos: np.ndarray, degrees: np.ndarray) -> np.ndarray:
    """``pos`` with the neck 0.5 m from the pelvis at ``degrees`` (T,) from vertical, leaning back."""
    out = pos.copy()
    a = np.radians(degrees)
    out[:, 16] = out[:, 0] + 0.5 * np.stack([np.zeros_like(a), np.cos(a), -np.sin(a)], axis=-1)
    return out


def test_a_reclined_sitter_is_raised_and_a_body_lying_down_is_not():
    """Reclined 52 degrees and holding still, the hanging thighs are raised out of the high seat's
    edge; turning from 46 to 76 degrees over the 30 frames (1 degree a frame: lying down onto a bed)
    the same legs are left alone."""
    pos = _hanging((0.61, 0.38), (0.30, 0.48))
    reclined = _reclined(pos, np.full(30, 52.0))
    out = raise_hanging_thighs(reclined, HIGH_SEAT)
    assert np.all(out[:, LEGS[0][1], 1] > reclined[:, LEGS[0][1], 1] + 0.03)
    lying_down = _reclined(pos, np.linspace(46.0, 76.0, 30))
    np.testing.assert_array_equal(raise_hanging_thighs(lying_down, HIGH_SEAT), lying_down)
