"""Training and sampling condition alike: one real window of the sofa clip through both paths.

The training path is the stage batch of the feature cache (``hoigen.train.datasets``); the sampling
path is the chain's stage function (``hoigen.pipeline.engine.chain``), which senses the object around the
roots itself. Its call of the sampler is intercepted, so what is compared is exactly the condition
tensors the denoiser would get.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hoigen.data import windows as W
from hoigen.data.stats import Stats
from hoigen.data.store import FeatureStore
from hoigen.diffusion import SamplingOptions
from hoigen.geometry.object_field import ObjectField
from hoigen.models.weights import load_weights
from hoigen.pipeline.engine import chain
from hoigen.train import datasets as D


class Captured(Exception):
    def __init__(self, cond):
        self.cond = {k: v.cpu().numpy() for k, v in cond.items()}


def _spy(model, scheduler, cond, shape, *args, **kw):
    raise Captured(cond)


@pytest.fixture(scope="module")
def sofa(tiny_cache, tiny_weights):
    summary = json.loads((tiny_cache / "summary.json").read_text())
    store = FeatureStore.load(tiny_cache, summary["split"]["train"])
    stats = Stats.load(tiny_cache / "stats.npz")
    (field_path,) = sorted((tiny_cache / "objects").glob("*.npz"))  # the clip's one object
    w = load_weights(tiny_weights)
    ctx = chain.Context(w, ObjectField.load(field_path), chain.Sampling.start(SamplingOptions(), w.device))
    with np.load(tiny_cache / "datasets.npz") as f:
        windows = {k: f[k] for k in f.files}
    return store, stats, ctx, windows


def _sampled_cond(monkeypatch, stage_call) -> dict:
    monkeypatch.setattr(chain, "sample", _spy)
    with pytest.raises(Captured) as got:
        stage_call()
    return got.value.cond


def _assert_same(train: dict, sampled: dict, keys):
    for k in keys:
        np.testing.assert_allclose(sampled[k], train[k], rtol=1e-5, atol=2e-5, err_msg=k)


def _leg(store, s, e) -> chain.Leg:
    goal_action = int(np.argmax(store.actions[e]))
    assert store.actions[e, goal_action] == 1.0  # a clean goal label: the chain one-hots the goal action
    return chain.Leg(
        store.root[[s]], store.pose[[s]], store.actions[[s]], store.root[[e]], store.pose[[e]], goal_action
    )


def test_milestone_conditions_match(sofa, monkeypatch):
    store, stats, ctx, windows = sofa
    s, e = windows["milestone"][-1, :2]  # a leave: seated start, standing goal
    train = D.milestone_batch(store, stats, np.array([[s, e]]))["cond"]
    sampled = _sampled_cond(monkeypatch, lambda: chain.milestone_stage(ctx, _leg(store, s, e)))
    _assert_same(train, sampled, train)


def test_trajectory_conditions_match(sofa, monkeypatch):
    store, stats, ctx, windows = sofa
    first = windows["trajectory"][len(windows["trajectory"]) // 2]
    last = first + W.TRAJ_WINDOW - 1
    train = D.trajectory_batch(store, stats, np.array([first]))["cond"]
    ms = chain.Milestones([store.root[[first, last]]], [store.state[[first, last]].astype(np.float64)])
    sampled = _sampled_cond(monkeypatch, lambda: chain.trajectory_stage(ctx, ms))
    _assert_same(train, sampled, train)


def test_milestone_pose_conditions_match(sofa, monkeypatch):
    store, stats, ctx, windows = sofa
    s, e = windows["milestone"][0, :2]
    batch = D.milestone_pose_batch(store, stats, np.array([[s, e]]))
    frames = np.arange(s, e + 1)
    tr = chain.Trajectory([store.root[frames]], [store.state[frames].astype(np.float64)])
    sampled = _sampled_cond(monkeypatch, lambda: chain.milestone_pose_stage(ctx, tr, _leg(store, s, e)))
    _assert_same(batch["cond"], sampled, batch["cond"])  # padded milestones repeat the last in both


def _per_window_frame(cond: dict, window: int) -> dict:
    """A motion condition in rows + index form -> the dense (91, D) arrays of one window."""
    f = cond["frames"][window]
    grid = cond["grid"] if "grid" in cond else cond["grid_basis"] @ cond["grid_matrix"] + cond["grid_offset"]
    return {
        "grid": grid[f],
        "cyl": cond["cyl"][f],
        "state": cond["state"][f],
        "keyframe_pose": cond["keyframe_pose"][cond["keyframe_rows"][window]],
    }


def test_motion_conditions_match(sofa, monkeypatch):
    """A 181-frame trajectory with milestones at 0, 60, 120, 180: its window 1 (frames 45-135) lies
    inside the trajectory, as the training window does inside the clip."""
    store, stats, ctx, windows = sofa
    lo = int(windows["motion"][len(windows["motion"]) // 3, 0]) - 60
    frames = lo + np.arange(181)
    tr = chain.Trajectory([store.root[frames]], [store.state[frames].astype(np.float64)])
    poses = [store.pose[frames[:: W.MILESTONE_SPACING]].astype(np.float64)]  # (4, 264)
    at = ([lo],)  # the leg is read only after sampling (the start-pose blend): any leg will do
    leg = chain.Leg(store.root[at], store.pose[at], store.actions[at], store.root[at], store.pose[at], 0)
    sampled = _sampled_cond(monkeypatch, lambda: chain.motion_stage(ctx, tr, poses, leg))
    train = D.motion_batch(store, stats, np.array([lo + 60]), np.array([0]))["cond"]
    a, b = _per_window_frame(train, 0), _per_window_frame(sampled, 1)
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=1e-4, atol=2e-4, err_msg=k)
    assert np.count_nonzero(np.abs(b["keyframe_pose"]).sum(-1)) == 2  # keyframes at 15 and 75 only


def test_motion_keyframes_are_the_milestone_poses(sofa):
    """The training batch's keyframe rows index the z-scored poses of frames 15 and 75 of each window."""
    store, stats, _, windows = sofa
    first, clip = windows["motion"][:3, 0], windows["motion"][:3, 1]
    cond = D.motion_batch(store, stats, first, clip)["cond"]
    key = cond["keyframe_pose"][cond["keyframe_rows"]]  # (3, 91, 264)
    for b, f in enumerate(first):
        for k in W.KEYFRAMES:
            want = stats["pose"].z(store.pose[f - W.MOTION_CONTEXT + k])
            np.testing.assert_allclose(key[b, k], want, rtol=1e-5, atol=1e-5)
    assert torch.as_tensor(cond["frames"]).dtype == torch.int64
