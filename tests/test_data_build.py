"""The data layer end to end: real clips -> cache, cache hits, bad input, the debug picture."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hoigen.data.build import BuildOptions, build_cache
from hoigen.data.clips import load_clip
from hoigen.data.stats import Stats
from hoigen.data.store import FeatureStore
from hoigen.train.datasets import milestone_batch, milestone_pose_batch, motion_batch, trajectory_batch

TWO_CLIPS = ("sofa", "table")


@pytest.fixture(scope="module")
def two_clip_dir(samp_dir, tmp_path_factory):
    """A data folder holding links to two real clips."""
    d = tmp_path_factory.mktemp("samp2")
    for c in TWO_CLIPS:
        (d / c).symlink_to(samp_dir / c)
    return d


@pytest.fixture(scope="module")
def cache(two_clip_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache")
    summary = build_cache([two_clip_dir], out, BuildOptions(holdout=("table",)), jobs=1, progress=False)
    return out, summary


def test_real_clip_features(cache):
    out, summary = cache
    assert summary["clips"] == 2 and summary["split"] == {"train": ["sofa"], "holdout": ["table"]}
    assert summary["dims"] == {
        "pose": 264,
        "state": 122,
        "object_grid": 2048,
        "cylinder": 315,
        "traj": 12,
        "token": 9,
        "contacts": 5,
        "actions": 5,
    }
    with np.load(out / "clips" / "sofa.npz") as f:
        T = len(f["labels"])
        assert T == 759  # valid range [124, 882]
        for k, shape in (
            ("root", (T, 4)),
            ("pose", (T, 264)),
            ("state", (T, 122)),
            ("object_grid", (T, 2048)),
            ("cylinder", (T, 315)),
            ("contacts", (T, 5)),
            ("joints_world", (T, 22, 3)),
        ):
            assert f[k].shape == shape, k
            assert np.all(np.isfinite(f[k])), k
        pose = f["pose"].reshape(T, 22, 12)
        # pelvis position in its own root frame: x = z = 0 and y = the pelvis height
        np.testing.assert_allclose(pose[:, 0, [0, 2]], 0.0, atol=1e-5)
        np.testing.assert_allclose(pose[:, 0, 1], f["joints_world"][:, 0, 1], atol=1e-5)
        # seated frames: the pelvis touches, the object is near (cylinder and grid)
        sit = f["labels"] == 3
        assert f["contacts"][sit, 0].mean() > 0.8  # sit labels include the sitting-down transition
        assert f["cylinder"][sit].max(1).mean() > 0.5
        occ = f["object_grid"].reshape(T, 512, 4)[0, :, 3]
        assert 0 < (occ > 0).sum() <= 512 and occ.max() == pytest.approx(1.0)
    agree = summary["contact_agreement"]
    assert agree["pelvis"] > 0.9 and agree["right_ankle"] > 0.9


def test_stage_batches_have_contract_shapes(cache):
    out, summary = cache
    store = FeatureStore.load(out, summary["split"]["train"])
    stats = Stats.load(out / "stats.npz")
    with np.load(out / "datasets.npz") as f:
        win = {k: f[k] for k in f.files}
    idx = np.arange(4)
    b = milestone_batch(store, stats, win["milestone"][idx, :2])
    n = int(b["lengths"].max())  # the milestone axis is cut to the longest window of the batch
    assert b["x0"].shape == (4, n, 134) and b["mask"].shape == (4, n) and 2 <= n <= 19
    assert np.all(np.abs(b["x0"]) <= 1.0 + 1e-4)  # targets in [-1, 1] over the training samples
    assert b["cond"]["grid_goal"].shape == (4, 2048) and b["cond"]["root_token"].shape == (4, 9)
    assert milestone_pose_batch(store, stats, win["milestone"][idx, :2])["cond"]["grid"].shape == (
        4,
        19,
        2048,
    )
    t = trajectory_batch(store, stats, win["trajectory"][idx])
    assert t["x0"].shape == (4, 61, 134) and t["cond"]["cyl_end"].shape == (4, 315)
    m = motion_batch(store, stats, win["motion"][idx, 0], win["motion"][idx, 1])
    assert m["x0"].shape == (4, 91, 264)
    key = m["cond"]["keyframe_pose"][m["cond"]["keyframe_rows"]]  # (4, 91, 264) keyframe z-scores per frame
    assert np.count_nonzero(np.abs(key).sum(-1), axis=1).tolist() == [2, 2, 2, 2]
    assert (m["cond"]["frames"] == np.arange(4 * 91).reshape(4, 91)).all()


def test_single_stage_batch_decodes_to_the_clip(cache):
    from hoigen.data.store import fit_root_in_start
    from hoigen.train.datasets import single_stage_batch

    out, summary = cache
    store = FeatureStore.load(out, summary["split"]["train"])
    stats = Stats.load(out / "stats.npz")
    with np.load(out / "datasets.npz") as f:
        win = f["milestone"][[0, -1], :2]  # an approach and a leave window
    stats.groups["root_in_start"] = fit_root_in_start(store, win)
    b = single_stage_batch(store, stats, win, 4)
    tokens = (win[:, 1] - win[:, 0]) // 4 + 1
    assert b["mask"].sum(1).tolist() == tokens.tolist() and b["x0"].shape[-1] == 4 * 278
    assert b["lengths"].tolist() == ((win[:, 1] - win[:, 0]) // 60 + 1).tolist()
    frames = b["x0"][0].reshape(-1, 278)[: win[0, 1] - win[0, 0] + 1]  # the real frames of window 0
    roots = stats["root_in_start"].from_target(frames[:, :4])
    np.testing.assert_allclose(roots[0], [0.0, 0.0, 0.0, 1.0], atol=1e-4)  # starts at its own origin
    np.testing.assert_allclose(roots[-1], b["cond"]["goal_in_start"][0], atol=1e-4)  # ends at the goal
    np.testing.assert_allclose(
        stats["pose"].from_target(frames[:, 4:268]), store.pose[win[0, 0] : win[0, 1] + 1], atol=1e-3
    )


def test_second_run_is_a_cache_hit(cache, two_clip_dir):
    out, first = cache
    again = build_cache([two_clip_dir], out, BuildOptions(holdout=("table",)), jobs=1, progress=False)
    assert again["cache_hit"] and again["fingerprint"] == first["fingerprint"]


def test_mirror_doubles_training_clips(two_clip_dir, tmp_path):
    s = build_cache(
        [two_clip_dir / "sofa"], tmp_path / "c", BuildOptions(mirror=True, holdout=()), jobs=1, progress=False
    )
    assert s["split"]["train"] == ["sofa", "sofa_mirror"]
    with (
        np.load(tmp_path / "c" / "clips" / "sofa.npz") as a,
        np.load(tmp_path / "c" / "clips" / "sofa_mirror.npz") as b,
    ):
        np.testing.assert_allclose(b["joints_world"][:, 0, 0], -a["joints_world"][:, 0, 0], atol=1e-5)
        # the mirrored person sits as much: pelvis contact and object proximity are preserved
        np.testing.assert_allclose(b["cylinder"].mean(), a["cylinder"].mean(), rtol=0.1)


def _broken_clip(samp_dir, tmp_path, name="broken"):
    d = tmp_path / "data" / name
    d.mkdir(parents=True)
    for f in ("motion.bvh", "object.obj", "meta.json"):
        shutil.copy(samp_dir / "sofa" / f, d / f)
    return d


@pytest.mark.parametrize(
    "problem,expect",
    [
        ("missing_key", "missing keys"),
        ("labels_length", "labels.per_frame has"),
        ("bad_json", "not valid JSON"),
        ("deep_json", "100,001 levels deep"),  # issue 30: the bounded loader, no RecursionError
        ("truncated_bvh", "motion.bvh"),
        ("empty_mesh", "object.obj"),
        ("far_mesh", "from the closest pelvis"),
    ],
)
def test_bad_input_one_line_error_and_no_partial_cache(samp_dir, tmp_path, problem, expect):
    d = _broken_clip(samp_dir, tmp_path)
    meta = json.loads((d / "meta.json").read_text())
    if problem == "missing_key":
        del meta["labels"]
    elif problem == "labels_length":
        meta["labels"]["per_frame"] = meta["labels"]["per_frame"][:-5]
    elif problem == "far_mesh":
        lines = [
            (
                " ".join([ln.split()[0]] + [str(float(v) + 100.0) for v in ln.split()[1:4]])
                if ln.startswith("v ")
                else ln
            )
            for ln in (d / "object.obj").read_text().splitlines()
        ]
        (d / "object.obj").write_text("\n".join(lines))
    (d / "meta.json").write_text(json.dumps(meta))
    if problem == "bad_json":
        (d / "meta.json").write_text("{not json")
    elif problem == "deep_json":
        (d / "meta.json").write_text('{"labels": ' + "[" * 100_000 + "]" * 100_000 + "}")
    elif problem == "truncated_bvh":
        text = (d / "motion.bvh").read_text()
        (d / "motion.bvh").write_text(text[: len(text) // 2])
    elif problem == "empty_mesh":
        (d / "object.obj").write_text("# nothing\n")
    out = tmp_path / "cache"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hoigen.cli",
            "data",
            "build",
            "--data",
            str(d.parent),
            "--out",
            str(out),
            "--quiet",
            "--jobs",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], r.stderr
    assert not out.exists()  # the cache folder this build made goes with it


def test_load_clip_restricts_to_valid_range(samp_dir):
    c = load_clip(samp_dir / "sofa")
    assert c.num_frames == 882 - 124 + 1 and c.goal_frame == 404 - 124
    assert c.actions.shape == (c.num_frames, 5) and c.contacts.shape == (c.num_frames, 5)


def test_show_writes_a_picture(samp_dir, tmp_path):
    from hoigen.viz.show import show_clip

    png = show_clip(samp_dir, "sofa", tmp_path / "sofa.png", frames=3)
    assert png.stat().st_size > 20000 and Path(png).read_bytes()[:4] == b"\x89PNG"


def test_target_space_round_trips():
    from hoigen.data.stats import GroupStats

    x = np.random.default_rng(0).normal(size=(40, 6)) * [1, 2, 3, 4, 5, 0]  # one constant feature
    st = GroupStats.fit(x)
    y = st.to_target(x)
    assert y.min() >= -1 - 1e-6 and y.max() <= 1 + 1e-6
    np.testing.assert_allclose(st.target_to_z(y), st.z(x), atol=1e-5)
    np.testing.assert_allclose(st.from_target(y), x, atol=1e-5)


def test_state_augmentation_smooths_the_motion_conditions_and_only_them(cache):
    """Augmented motion windows read smoother roots and flatter contacts; the rest is unchanged and a
    batch is a function of its indices."""
    from hoigen.data import features as F
    from hoigen.train.datasets import smoothed_states

    out, summary = cache
    store = FeatureStore.load(out, summary["split"]["train"])
    stats = Stats.load(out / "stats.npz")
    with np.load(out / "datasets.npz") as f:
        win = f["motion"][:: max(1, len(f["motion"]) // 16)][:16]
    plain = motion_batch(store, stats, win[:, 0], win[:, 1])
    same = motion_batch(store, stats, win[:, 0], win[:, 1], state_augment=0.0)
    for k in plain["cond"]:
        assert np.array_equal(plain["cond"][k], same["cond"][k])
    aug = motion_batch(store, stats, win[:, 0], win[:, 1], state_augment=1.0)
    again = motion_batch(store, stats, win[:, 0], win[:, 1], state_augment=1.0)
    assert np.array_equal(aug["cond"]["state"], again["cond"]["state"])  # deterministic
    assert np.array_equal(aug["x0"], plain["x0"])  # the targets stay the data's
    for k in ("cyl", "grid", "keyframe_pose"):
        assert np.array_equal(aug["cond"][k], plain["cond"][k])
    assert not np.allclose(aug["cond"]["state"], plain["cond"]["state"])
    # one window: roots smoothed (less frame-to-frame jerk), contacts flatter over time
    lo, hi = store.clip_bounds(np.array([0]))
    frames = np.arange(int(lo[0]) + 40, int(lo[0]) + 131)
    s = smoothed_states(store, frames, int(lo[0]), int(hi[0]), np.random.default_rng(0))
    real = store.state[frames]
    assert s.shape == real.shape == (91, F.STATE_DIM)
    assert s[:, -5:].std(0).sum() <= real[:, -5:].std(0).sum() + 1e-6
    jerk = lambda x: np.abs(np.diff(x[:, :117], 3, axis=0)).mean()  # noqa: E731
    assert jerk(s) < jerk(real)
