"""The seated body brought to its goal's height: the whole hold shifted, faded in and out."""

import numpy as np

from hoigen.data.clips import LIEDOWN
from hoigen.pipeline.engine.chain import STYLE_PIVOT
from hoigen.pipeline.engine.seat_height import RAMP, settle_on_goal


def test_the_shift_fades_out_even_when_the_label_drops_at_once():
    """A hold at 0.6 m pelvis height, goal 0.8 m, its lie weight 1 up to frame 59 and 0 after: the
    hold is lifted 0.2 m, and the lift fades over RAMP frames, no frame moves more than 0.2 / RAMP."""
    T, h0, h1 = 120, 30, 59
    poses = np.zeros((T, 22 * 12))
    poses.reshape(T, 22, 12)[:, :, 1] = 0.6
    states = np.zeros((T, 122))
    states[h0 - 10 : h1 + 1, STYLE_PIVOT.start + LIEDOWN] = 1.0
    out = settle_on_goal(poses, states, 0, (h0, h1), 0.8, LIEDOWN).reshape(T, 22, 12)[:, 0, 1]
    np.testing.assert_allclose(out[h0 : h1 + 1], 0.8)
    assert np.abs(np.diff(out)).max() <= 0.2 / RAMP + 1e-9
    np.testing.assert_allclose(out[h1 + RAMP :], 0.6)
