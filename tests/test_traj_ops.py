"""Smoothing: the numpy Savitzky-Golay filter equals scipy's (mode "interp"); the motion's low-pass is
scipy's zero-phase Butterworth, keeps a step and removes jitter."""

import numpy as np
import pytest

from hoigen.pipeline.engine.traj_ops import lowpass_keep_ends, lowpass_kernel, savgol


@pytest.mark.parametrize("frames", [15, 16, 61, 301])
@pytest.mark.parametrize("window,order", [(15, 5), (7, 2)])
def test_savgol_matches_scipy(frames, window, order):
    from scipy.signal import savgol_filter

    y = np.random.default_rng(frames).normal(size=(frames, 2)).cumsum(0)
    want = savgol_filter(y, window, order, axis=0, mode="interp")
    np.testing.assert_allclose(savgol(y, window, order), want, rtol=0, atol=1e-9)


def test_lowpass_is_the_zero_phase_butterworth_without_scipy_signal():
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(400, 3)), axis=0) + 0.5 * rng.normal(size=(400, 3))
    ref = sosfiltfilt(butter(4, 3.0 / 15.0, output="sos"), x, axis=0, padtype="even")
    y = lowpass_keep_ends(x, 3.0)
    np.testing.assert_allclose(y[50:-50], ref[50:-50], atol=1e-3)  # the ends differ in their padding
    assert (y[0], y[-1]) == (pytest.approx(x[0]), pytest.approx(x[-1]))
    assert lowpass_kernel(3.0).sum() == pytest.approx(1.0) and np.allclose(
        lowpass_kernel(3.0), lowpass_kernel(3.0)[::-1]
    )


def test_lowpass_keeps_a_step_and_removes_jitter():
    t = np.arange(300) / 30.0
    step = np.sin(2 * np.pi * 1.0 * t)[:, None]  # a 1 Hz gait component
    jitter = 0.2 * np.sin(2 * np.pi * 10.0 * t)[:, None]  # frame-level noise of few sampling steps
    y = lowpass_keep_ends(step + jitter, 3.0)
    inner = slice(45, -45)
    assert np.abs(y[inner] - step[inner]).max() < 0.01  # the step's peaks stay, the 10 Hz is gone


def test_pinned_ends_fade_in_without_a_step():
    """A track whose own first frame strays 0.3 m from where it must start: pinned there, the offset
    fades over ENDPOINT_FADE frames, so no frame moves more than the track's own step plus 0.3 / fade."""
    from hoigen.pipeline.engine.traj_ops import ENDPOINT_FADE, pin_ends

    n = 61
    track = np.stack([np.linspace(0.0, 1.2, n), np.zeros(n), np.zeros(n), np.ones(n)], axis=1)  # (61, 4)
    start = np.array([0.3, 0.0, 0.0, 1.0])
    out = pin_ends(track, start, None)
    np.testing.assert_allclose(out[0], start)
    np.testing.assert_allclose(out[ENDPOINT_FADE:], track[ENDPOINT_FADE:])
    assert np.abs(np.diff(out[:, 0])).max() <= 1.2 / (n - 1) + 0.3 / ENDPOINT_FADE + 1e-9
