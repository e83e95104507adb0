"""The walk's alternating ankle contacts (hoigen.pipeline.engine.gait)."""

from __future__ import annotations

import numpy as np
import torch

from hoigen.data.windows import FPS
from hoigen.pipeline.engine import gait
from hoigen.pipeline.engine.chain import Trajectory


def walk(speed: float, frames: int = 300, stand: int = 0):
    """Roots (T, 4) standing ``stand`` frames, then walking +x at ``speed``; states (T, 122) labelled
    Walk throughout, every contact 0.5 (the trajectory stage's blur)."""
    x = np.r_[np.zeros(stand), np.arange(frames - stand) * speed / FPS]
    roots = np.c_[x, np.zeros(frames), np.ones(frames), np.zeros(frames)]
    states = np.zeros((frames, 122))
    states[:, -5:] = 0.5
    states[:, gait.WALK_WEIGHT] = 1.0
    return roots, states


def contacts(roots, states, phase):
    return gait.gait_contacts(states, *gait.walk_weight(roots, states), phase=phase)


def sway(roots, states):
    return gait.stance_sway(roots, states, gait.walk_weight(roots, states)[1])


def lift_offs(c: np.ndarray) -> int:
    return int(((c[:-1] > 0.5) & (c[1:] <= 0.5)).sum())


def test_a_walk_alternates_its_feet_at_the_strides_frequency():
    roots, states = walk(0.6)
    out = contacts(roots, states, phase=0.3)
    left, right = out[30:-30, gait.LEFT_ANKLE], out[30:-30, gait.RIGHT_ANKLE]  # (240,) away from the ends
    assert set(np.unique(left)) == {0.0, 1.0}  # sharp, not blurred
    assert abs(left.mean() - gait.DUTY) < 0.05 and abs(right.mean() - gait.DUTY) < 0.05
    assert abs(((left + right) == 2).mean() - (2 * gait.DUTY - 1)) < 0.05  # double support
    assert ((left + right) == 0).sum() == 0  # never both feet up in a walk
    strides = gait.stride_frequency(np.array(0.6)) * len(left) / FPS
    assert abs(lift_offs(left) - strides) <= 1 and abs(lift_offs(right) - strides) <= 1
    np.testing.assert_array_equal(out[:, :-2], states[:, :-2])  # the pelvis and wrists untouched


def test_standing_and_seated_frames_keep_their_contacts():
    roots, states = walk(0.6, stand=120)
    states[200:, gait.WALK_WEIGHT] = 0.0  # seated from frame 200 while the root still moves
    out = contacts(roots, states, phase=1.0)
    np.testing.assert_allclose(out[:100, -2:], 0.5)  # standing still
    np.testing.assert_allclose(out[215:, -2:], 0.5)  # not labelled Walk
    assert lift_offs(out[120:200, gait.LEFT_ANKLE]) >= 1


def test_faster_walks_take_more_strides_no_longer_than_the_maximum():
    v = np.array([0.3, 0.52, 1.2, 1.6])
    f = gait.stride_frequency(v)
    assert np.all(np.diff(f) > 0)
    np.testing.assert_allclose(f[1], 0.50 + 0.11 * 0.52)  # the clips' relation at their median speed
    assert np.all(v / f <= gait.MAX_STRIDE + 1e-9)


def test_the_phase_is_drawn_per_sample_from_the_chain_stream():
    class Ctx:
        class sampling:
            generator = torch.Generator().manual_seed(0)

    tr = Trajectory([walk(0.6)[0]] * 3, [walk(0.6)[1]] * 3)
    a = gait.gait_stage(Ctx, tr)
    Ctx.sampling.generator = torch.Generator().manual_seed(0)
    b = gait.gait_stage(Ctx, tr)
    for x, y in zip(a.states, b.states, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.states[0][:, gait.LEFT_ANKLE], a.states[1][:, gait.LEFT_ANKLE])


def test_the_roots_sway_towards_the_stance_as_the_clips_do():
    """A long left-only stance on a walk moves the root SWAY_SIDE along (-fz, fx) and turns it by
    SWAY_TURN degrees, SWAY_LAG frames late; frames where both feet are down keep their roots."""
    t = np.arange(120)[:, None]
    roots = np.c_[t * 0.02 * np.array([[0.6, 0.8]]), np.tile([0.6, 0.8], (120, 1))]  # 0.6 m/s, heading
    states = walk(0.6, frames=120)[1]
    states[:, -2:] = 1.0  # both feet down
    states[40:80, gait.RIGHT_ANKLE] = 0.0  # the left foot alone from frame 40 to 79
    out = sway(roots, states)
    np.testing.assert_allclose(out[:20], roots[:20], atol=1e-9)  # before the stance (and its blur)
    np.testing.assert_allclose(out[110:], roots[110:], atol=1e-9)
    mid = 40 + gait.SWAY_LAG + 20  # well inside the lagged, smoothed stance
    side = np.array([-0.8, 0.6])
    np.testing.assert_allclose(out[mid, :2] - roots[mid, :2], gait.SWAY_SIDE * side, atol=1e-6)
    turn = np.degrees(np.arctan2(0.6 * out[mid, 3] - 0.8 * out[mid, 2], out[mid, 2:] @ [0.6, 0.8]))
    assert abs(turn - gait.SWAY_TURN) < 1e-6
    assert np.allclose(np.linalg.norm(out[:, 2:], axis=1), 1.0)  # headings stay unit vectors
    # the swing side mirrors it
    states[40:80, gait.RIGHT_ANKLE], states[40:80, gait.LEFT_ANKLE] = 1.0, 0.0
    back = sway(roots, states)
    np.testing.assert_allclose(back[mid, :2] - roots[mid, :2], -gait.SWAY_SIDE * side, atol=1e-6)


def test_no_sway_off_the_walk_and_the_legs_ends_stay():
    roots, states = walk(0.6, frames=120)
    states[:, gait.LEFT_ANKLE], states[:, gait.RIGHT_ANKLE] = 1.0, 0.0  # the left foot alone throughout
    out = sway(roots, states)
    np.testing.assert_array_equal(out[[0, -1]], roots[[0, -1]])  # the leg's start and goal
    assert np.abs(out[60, :2] - roots[60, :2]).max() > 0.01
    states[:, gait.WALK_WEIGHT] = 0.0  # seated, the root carried: no sway
    np.testing.assert_allclose(sway(roots, states), roots, atol=1e-12)


def test_gait_stage_sways_the_roots_and_recomputes_their_state_windows():
    from hoigen.pipeline.engine.chain import recompute_states

    class Ctx:
        class sampling:
            generator = torch.Generator().manual_seed(1)

    roots, states = walk(0.6)
    tr = Trajectory([roots], [states])
    plain = gait.gait_stage(Ctx, tr, sway=False)
    Ctx.sampling.generator = torch.Generator().manual_seed(1)
    swayed = gait.gait_stage(Ctx, tr)
    np.testing.assert_array_equal(plain.roots[0], roots)
    lateral = swayed.roots[0][:, 1] - roots[:, 1]  # walking +x: sideways is z
    assert 0.01 < np.abs(lateral).max() <= abs(gait.SWAY_SIDE) + 1e-9
    np.testing.assert_array_equal(swayed.states[0][:, -5:], plain.states[0][:, -5:])  # the same contacts
    np.testing.assert_allclose(swayed.states[0], recompute_states(swayed.roots[0], plain.states[0]))
