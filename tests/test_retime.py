"""Moving at a person's pace: a too fast rise or step is stretched in time, the rest of the sample
copied frame for frame, later by whole frames, the phases moved with it."""

import numpy as np

from hoigen.data.windows import FPS
from hoigen.pipeline.engine.retime import JOINT_STEP, PELVIS_SPEED, durations, slow_fast_steps


def sample(height: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots walking along +z at 0.03 m a frame, poses whose every joint follows the pelvis height
    (T,), states counting the frames."""
    t_len = len(height)
    roots = np.stack([np.zeros(t_len), 0.03 * np.arange(t_len), np.zeros(t_len), np.ones(t_len)], 1)
    poses = np.zeros((t_len, 22, 12))
    poses[:, :, 1] = height[:, None]
    states = np.repeat(np.arange(t_len, dtype=np.float64)[:, None], 122, 1)
    return roots, poses.reshape(t_len, -1), states


def test_a_leap_up_is_slowed_to_a_persons_pace_and_the_rest_kept():
    # seated at 0.5 m for 40 frames, up to 0.95 m in 6 frames (2.25 m/s), standing for 40
    height = np.concatenate([np.full(40, 0.5), np.linspace(0.5, 0.95, 7)[1:], np.full(40, 0.95)])
    roots, poses, states = sample(height)
    phases = {"interaction": (0, 39), "leave": (39, len(height) - 1)}  # the leap starts after 39
    r, p, st, moved = slow_fast_steps(roots, poses, states, phases)
    added = len(r) - len(roots)
    steps = np.hypot(np.diff(height), 0.03)  # every joint: up with the pelvis, along with the root
    assert added == round(durations(height, steps).sum() - (len(height) - 1)) and added >= 6
    y = p.reshape(len(r), 22, 12)[:, 0, 1]
    assert np.abs(np.diff(y)).max() * FPS <= 2.25 / 2.0  # the leap at least halved in speed
    np.testing.assert_array_equal(r[:36], roots[:36])  # before it: the same frames
    np.testing.assert_array_equal(r[-30:], roots[-30:])  # after it: the same frames, later
    np.testing.assert_array_equal(st[-30:], states[-30:])
    assert moved["interaction"] == (0, 39) and moved["leave"][0] == 39
    assert moved["leave"][1] == len(r) - 1


def test_a_calm_sample_is_left_alone():
    height = np.concatenate([np.full(30, 0.95), np.linspace(0.95, 0.5, 40), np.full(30, 0.5)])  # 0.34 m/s
    assert 0.45 / 39 * FPS < PELVIS_SPEED
    roots, poses, states = sample(height)
    out = slow_fast_steps(roots, poses, states, {"approach": (0, 99)})
    assert out[0] is roots and out[1] is poses and out[3] == {"approach": (0, 99)}


def test_a_quick_swing_of_one_foot_is_slowed_and_the_walk_kept():
    # walking at 0.02 m a frame; one joint (a foot) swings 0.5 m forward in 4 frames (0.125 a frame)
    t_len = 80
    roots = np.stack([np.zeros(t_len), 0.02 * np.arange(t_len), np.zeros(t_len), np.ones(t_len)], 1)
    poses = np.zeros((t_len, 22, 12))
    poses[:, :, 1] = 0.9
    poses[40:, 10, 2] = 0.5  # the foot ahead of the root from frame 40 on ...
    poses[36:40, 10, 2] = np.linspace(0.0, 0.5, 6)[1:5]  # ... swung there over frames 35-40
    states = np.zeros((t_len, 122))
    r, p, _, moved = slow_fast_steps(roots, poses.reshape(t_len, -1), states, {"approach": (0, t_len - 1)})
    world = r[:, 1, None] + p.reshape(len(r), 22, 12)[:, 10, 2]  # the foot's z (the root walks along z)
    assert np.abs(np.diff(world)).max() <= JOINT_STEP + 0.02  # was 0.125 + 0.02
    assert len(r) - t_len >= 2 and moved["approach"] == (0, len(r) - 1)
    np.testing.assert_array_equal(r[:34], roots[:34])  # before the swing: the same frames


def test_a_rise_that_the_floor_lift_makes_fast_is_slowed_too():
    # the pelvis rises 0.08 m over 6 frames (0.48 m/s), but a foot goes 0.3 m under the floor meanwhile:
    # the shown body is lifted by that (smoothed over about 10 frames), its pelvis rising at 0.9 m/s
    t_len = 80
    roots = np.stack([np.zeros(t_len), np.zeros(t_len), np.zeros(t_len), np.ones(t_len)], 1)
    poses = np.zeros((t_len, 22, 12))
    poses[:, :, 6:9] = [0.0, 1.0, 0.0]  # up axes (the rotations are read, not used)
    poses[:, :, 5] = 1.0  # forward axes
    poses[:, 0, 1] = np.concatenate([np.full(37, 0.5), np.linspace(0.5, 0.58, 6), np.full(37, 0.58)])
    poses[:, 10, 1] = np.concatenate([np.zeros(37), np.linspace(0.0, -0.3, 6), np.full(37, -0.3)])
    states = np.zeros((t_len, 122))
    r, *_ = slow_fast_steps(roots, poses.reshape(t_len, -1), states, {"approach": (0, t_len - 1)})
    assert len(r) > t_len  # slowed
    alone = poses.copy()
    alone[:, 10, 1] = 0.0  # the same rise with the feet on the floor: left alone
    out = slow_fast_steps(roots, alone.reshape(t_len, -1), states, {"approach": (0, t_len - 1)})
    assert len(out[0]) == t_len


def test_a_finished_body_that_still_pops_is_retimed_again_on_its_own_steps():
    """Calm features (left alone), but the finished body (after the push-out and the foot lock) jumps
    0.2 m at frame 50: retimed again, that step stretched; a calm finished body is not."""
    from hoigen.pipeline.engine.retime import SHOWN_STEP, again_where_quick

    height = np.full(100, 0.95)
    roots, poses, states = sample(height)
    phases = {"approach": (0, 99)}
    shown = np.zeros((100, 22, 3))
    shown[:, :, 2] = 0.03 * np.arange(100)[:, None]  # walking 0.03 m a frame
    assert again_where_quick(roots, poses, states, phases, shown, None, slow_fast_steps) is None
    shown[50:, 4, 1] += 0.2  # a toe pops up 0.2 m at frame 50
    r, p, st, moved = again_where_quick(roots, poses, states, phases, shown, None, slow_fast_steps)
    assert len(r) == 100 + round(min(np.hypot(0.2, 0.03) / JOINT_STEP, 3.0) - 1.0) and len(r) > 100
    assert moved["approach"] == (0, len(r) - 1)
    np.testing.assert_array_equal(r[:50], roots[:50])  # before the pop: the same frames
    assert SHOWN_STEP < np.hypot(0.2, 0.03)


def test_a_finished_body_that_still_rises_too_fast_is_retimed_again_on_its_own_pelvis():
    """Calm features, but the finished body's pelvis rises 0.45 m in 10 frames (1.35 m/s): retimed
    again until it rises at about ``PELVIS_SPEED``; the frames before are kept."""
    from hoigen.data.skeleton import pelvis_rise
    from hoigen.pipeline.engine.retime import PELVIS_SPEED, SHOWN_RISE, again_where_quick

    height = np.full(100, 0.5)
    roots, poses, states = sample(height)
    phases = {"leave": (0, 99)}
    shown = np.zeros((100, 22, 3))
    shown[:, 0, 1] = np.concatenate([np.full(45, 0.5), np.linspace(0.5, 0.95, 11)[1:], np.full(45, 0.95)])
    assert pelvis_rise(shown[:, 0, 1], FPS) > SHOWN_RISE
    r, *_ = again_where_quick(roots, poses, states, phases, shown, None, slow_fast_steps)
    added = len(r) - 100
    assert added == round(10 * (0.045 * FPS / PELVIS_SPEED - 1.0))  # each of the 10 steps: 2.7 frames
    np.testing.assert_array_equal(r[:44], roots[:44])
    calm = shown.copy()
    calm[:, 0, 1] = 0.5
    assert again_where_quick(roots, poses, states, phases, calm, None, slow_fast_steps) is None


def test_a_lone_step_just_over_the_shown_limit_still_gets_a_frame():
    """A finished body whose toe steps 0.105 m once (0.3 of a frame by the joint step, rounded to
    none): retimed again with one frame added at that step."""
    from hoigen.pipeline.engine.retime import SHOWN_STEP, again_where_quick

    roots, poses, states = sample(np.full(100, 0.95))
    shown = np.zeros((100, 22, 3))
    shown[60:, 4, 2] += 0.105  # a toe moves 0.105 m at frame 60
    assert 0.105 / JOINT_STEP - 1.0 < 0.5 and 0.105 > SHOWN_STEP
    r, *_ = again_where_quick(roots, poses, states, {"approach": (0, 99)}, shown, None, slow_fast_steps)
    assert len(r) == 101
    np.testing.assert_array_equal(r[:59], roots[:59])
