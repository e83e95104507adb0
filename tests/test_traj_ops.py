"""Trajectory smoothing: the numpy Savitzky-Golay filter equals scipy's (mode "interp")."""

import numpy as np
import pytest

from hoigen.pipeline.traj_ops import savgol


@pytest.mark.parametrize("frames", [15, 16, 61, 301])
@pytest.mark.parametrize("window,order", [(15, 5), (7, 2)])
def test_savgol_matches_scipy(frames, window, order):
    from scipy.signal import savgol_filter

    y = np.random.default_rng(frames).normal(size=(frames, 2)).cumsum(0)
    want = savgol_filter(y, window, order, axis=0, mode="interp")
    np.testing.assert_allclose(savgol(y, window, order), want, rtol=0, atol=1e-9)
