"""Stage windows: spacing, bounds and lengths on a synthetic clip."""

import numpy as np

from hoigen.data import windows as W


def synthetic_actions(T=900, first=300, last=500):
    a = np.zeros((T, 5))
    a[:, 1] = 1.0
    a[first : last + 1] = [0, 0, 0, 1, 0]
    return a


def test_milestone_windows_spacing_and_targets():
    a = synthetic_actions()
    win, action = W.milestone_windows(a)
    assert action == 3
    span = win[:, 1] - win[:, 0]
    assert np.all(span % 60 == 0) and np.all(span >= 60) and np.all(span <= 1080)
    quarter = (500 - 300 + 1) // 4
    app, leave = win[win[:, 2] == 0], win[win[:, 2] == 1]
    assert len(app) == 301  # every start 0..300
    assert np.all((app[:, 1] >= 300 + quarter) & (app[:, 1] <= 500 - quarter))
    assert (
        np.all(leave[:, 0] >= 500 - quarter) and np.all(leave[:, 1] > 899 - 60) and np.all(leave[:, 1] <= 899)
    )


def test_milestone_frames_and_mask():
    frames, mask = W.milestone_frames(np.array([10, 0]), np.array([190, 60]))
    assert mask.sum(1).tolist() == [4, 2]
    assert frames[0, :4].tolist() == [10, 70, 130, 190] and frames[0, 4] == 190
    assert frames.shape == (2, 19)


def test_split_at_midpoints_between_blocks():
    a = synthetic_actions(T=1400)
    a[900:1000] = [0, 0, 0, 1, 0]
    win, _ = W.milestone_windows(a)
    # approach windows of the second block start after the midpoint between the blocks
    second = win[(win[:, 2] == 0) & (win[:, 1] > 800)]
    assert second[:, 0].min() == (500 + 900) // 2 + 1


def test_motion_and_goal_frames():
    f = W.motion_window_frames(np.array([0, 800]), 861)
    assert f.shape == (2, 91) and f[0, 0] == 0 and f[0, 15] == 0 and f[1, -1] == 860
    g = W.goal_pose_frames(synthetic_actions())
    q = (201) // 4
    assert g[0] == 300 + q and g[-1] == 500 - q
