"""The training loop: every stage trains (tiny), resume continues the same curve, checkpoints round trip."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from hoigen.errors import HoigenError
from hoigen.models.checkpoint import load_checkpoint
from hoigen.train import STAGES, TrainOverrides
from hoigen.train.loop import batch_indices, train_stage

STAGES_FROM_CACHE = tuple(s for s in STAGES if s != "goalnet")  # goalnet reads furniture folders


@pytest.fixture(scope="module")
def tiny_run(tiny_cache, tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    torch.set_num_threads(1)
    for s in STAGES_FROM_CACHE:
        train_stage(s, tiny_cache, run, "tiny", TrainOverrides(steps=12), progress=False)
    return run


def test_batch_order_is_a_function_of_seed_and_step():
    a = [batch_indices(3, s, 100, 32) for s in range(7)]
    b = [batch_indices(3, s, 100, 32) for s in range(7)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    epoch0 = np.concatenate(a[:3])
    assert len(np.unique(epoch0)) == 96  # no repeats inside an epoch
    assert not np.array_equal(a[0], a[3])  # a new permutation next epoch


def test_every_stage_trains_and_reloads(tiny_run, tiny_cache):
    for s in STAGES_FROM_CACHE:
        model, stats, config = load_checkpoint(tiny_run / s, expect_stage=s)
        assert config["step"] == 12 and stats is not None
        lines = [json.loads(ln) for ln in (tiny_run / s / "metrics.jsonl").read_text().splitlines()]
        assert lines[-1]["step"] == 12 and np.isfinite(lines[-1]["loss"])


def test_checkpoint_round_trip_gives_identical_outputs(tiny_run):
    m1, _, _ = load_checkpoint(tiny_run / "trajectory")
    m2, _, _ = load_checkpoint(tiny_run / "trajectory")
    g = torch.Generator().manual_seed(0)
    x = torch.randn(2, 61, 134, generator=g)
    cond = {
        k: torch.randn(2, d, generator=g)
        for k, d in (
            ("start_state", 122),
            ("end_state", 122),
            ("grid_start", 2048),
            ("grid_end", 2048),
            ("root_token", 9),
            ("goal_token", 9),
            ("cyl_start", 315),
            ("cyl_end", 315),
        )
    }
    t = torch.tensor([10, 500])
    with torch.no_grad():
        assert torch.equal(m1(x, t, cond), m2(x, t, cond))


def test_resume_after_kill_continues_the_same_curve(tiny_cache, tmp_path):
    torch.set_num_threads(1)
    full, part = tmp_path / "full", tmp_path / "part"
    train_stage("trajectory", tiny_cache, full, "tiny", TrainOverrides(steps=30), progress=False)
    train_stage(
        "trajectory", tiny_cache, part, "tiny", TrainOverrides(steps=15), progress=False
    )  # "killed" after step 15
    train_stage("trajectory", tiny_cache, part, "tiny", TrainOverrides(steps=30), resume=True, progress=False)
    a = [json.loads(ln)["loss"] for ln in (full / "trajectory" / "metrics.jsonl").read_text().splitlines()]
    b = [json.loads(ln)["loss"] for ln in (part / "trajectory" / "metrics.jsonl").read_text().splitlines()]
    np.testing.assert_allclose(a, b, rtol=1e-5)
    ma, _, _ = load_checkpoint(full / "trajectory")
    mb, _, _ = load_checkpoint(part / "trajectory")
    for (ka, va), (_, vb) in zip(ma.state_dict().items(), mb.state_dict().items(), strict=True):
        torch.testing.assert_close(va, vb, rtol=1e-5, atol=1e-6, msg=ka)


@pytest.mark.slow  # 3-7 s: runs in CI's slow set
def test_the_training_state_names_its_ema_weights_and_resumes_the_same_ema(tiny_cache, tmp_path):
    """The EMA weights are model.safetensors: train_state.pt refers to them instead of holding a
    second copy; a resumed run ends with the EMA of an uninterrupted one, and a state that holds
    them itself (the earlier format) loads to the same tensors. (The cpu preset: tiny has no EMA.)"""
    from hoigen.models.checkpoint import load_train_state

    torch.set_num_threads(1)
    full, part = tmp_path / "full", tmp_path / "part"
    train_stage("trajectory", tiny_cache, full, "cpu", TrainOverrides(steps=4), progress=False)
    train_stage("trajectory", tiny_cache, part, "cpu", TrainOverrides(steps=2), progress=False)
    folder = part / "trajectory"
    raw = torch.load(folder / "train_state.pt", weights_only=False)
    assert raw["ema"] == "model.safetensors"
    ema = load_train_state(folder)["ema"]
    model, _, _ = load_checkpoint(folder)
    for k, v in model.state_dict().items():
        torch.testing.assert_close(ema[k], v, rtol=0, atol=0, msg=k)
    torch.save({**raw, "ema": ema}, folder / "train_state.pt")  # the earlier format
    again = load_train_state(folder)["ema"]
    assert all(torch.equal(again[k], ema[k]) for k in ema)
    train_stage("trajectory", tiny_cache, part, "cpu", TrainOverrides(steps=4), resume=True, progress=False)
    ma, _, _ = load_checkpoint(full / "trajectory")
    mb, _, _ = load_checkpoint(folder)
    for (ka, va), (_, vb) in zip(ma.state_dict().items(), mb.state_dict().items(), strict=True):
        torch.testing.assert_close(va, vb, rtol=1e-5, atol=1e-6, msg=ka)


def test_time_budget_stops_with_a_checkpoint_and_resumes_the_same_curve(tiny_cache, tmp_path, capsys):
    """max_minutes=0 stops at the first log step (5 in the tiny preset); --resume then continues the
    curve of an uninterrupted run."""
    torch.set_num_threads(1)
    full, part = tmp_path / "full", tmp_path / "part"
    train_stage("motion", tiny_cache, full, "tiny", TrainOverrides(steps=15), progress=False)
    train_stage("motion", tiny_cache, part, "tiny", TrainOverrides(steps=15), progress=False, max_minutes=0.0)
    assert "motion: stopped at step 5 of 15" in capsys.readouterr().err
    assert json.loads((part / "motion" / "config.json").read_text())["step"] == 5
    train_stage("motion", tiny_cache, part, "tiny", TrainOverrides(steps=15), resume=True, progress=False)
    a = [json.loads(ln)["loss"] for ln in (full / "motion" / "metrics.jsonl").read_text().splitlines()]
    b = [json.loads(ln)["loss"] for ln in (part / "motion" / "metrics.jsonl").read_text().splitlines()]
    np.testing.assert_allclose(a, b, rtol=1e-5)


def test_batch_workers_train_the_same_curve(tiny_cache, tmp_path):
    torch.set_num_threads(1)
    a, b = tmp_path / "a", tmp_path / "b"
    train_stage("milestone", tiny_cache, a, "tiny", TrainOverrides(steps=10), progress=False)
    train_stage("milestone", tiny_cache, b, "tiny", TrainOverrides(steps=10), progress=False, workers=2)
    la = [json.loads(ln)["loss"] for ln in (a / "milestone" / "metrics.jsonl").read_text().splitlines()]
    lb = [json.loads(ln)["loss"] for ln in (b / "milestone" / "metrics.jsonl").read_text().splitlines()]
    assert len(la) == 2 and la == lb


def test_resume_says_from_which_step(tiny_cache, tmp_path, capsys):
    from hoigen.cli import main

    run = tmp_path / "run"
    train_stage("trajectory", tiny_cache, run, "tiny", TrainOverrides(steps=3), resume=True, progress=False)
    said = f"hoigen: trajectory: nothing to resume, starting at step 0 of 3 ({run / 'trajectory'})\n"
    assert capsys.readouterr().err == said
    argv = ["train", "trajectory", "--data", str(tiny_cache), "--preset", "tiny", "--out", str(run)]
    assert main([*argv, "--steps", "5", "--resume", "--quiet"]) == 0
    assert capsys.readouterr().err == f"hoigen: trajectory: resumed from step 3 of 5 ({run / 'trajectory'})\n"
    assert json.loads((run / "trajectory" / "config.json").read_text())["step"] == 5


@pytest.fixture(scope="module")
def sofa_clips(samp_dir, tmp_path_factory):
    """A folder of clip folders (the SAMP format) holding the one real clip of the tiny cache."""
    d = tmp_path_factory.mktemp("clips")
    (d / "sofa").symlink_to(samp_dir / "sofa")
    return d


def test_a_clip_folder_is_trained_from_its_cache_in_the_run(sofa_clips, tmp_path, capsys):
    run = tmp_path / "run"
    train_stage("trajectory", sofa_clips, run, "tiny", TrainOverrides(steps=2), progress=False)
    assert capsys.readouterr().err == f"hoigen: feature cache of {sofa_clips} built in {run / 'cache'}\n"
    summary = json.loads((run / "cache" / "summary.json").read_text())
    assert summary["options"]["mirror"] and summary["split"]["train"] == ["sofa", "sofa_mirror"]
    assert json.loads((run / "trajectory" / "config.json").read_text())["data"]["cache"] == str(run / "cache")
    built = (run / "cache" / "summary.json").stat().st_mtime_ns
    train_stage(
        "motion", sofa_clips, run, "tiny", TrainOverrides(steps=2), progress=False
    )  # up to date: reused
    assert capsys.readouterr().err == "" and (run / "cache" / "summary.json").stat().st_mtime_ns == built
    assert load_checkpoint(run / "motion", expect_stage="motion")[2]["step"] == 2


def test_data_that_is_neither_a_cache_nor_clips(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(HoigenError, match="empty: neither a feature cache .* nor a folder of clip folders"):
        train_stage(
            "motion", tmp_path / "empty", tmp_path / "run", "tiny", TrainOverrides(steps=2), progress=False
        )
    with pytest.raises(HoigenError, match="none: data folder not found"):
        train_stage(
            "motion", tmp_path / "none", tmp_path / "run", "tiny", TrainOverrides(steps=2), progress=False
        )
    assert not (tmp_path / "run").exists()


def test_fresh_run_refuses_to_overwrite(tiny_run, tiny_cache):
    with pytest.raises(HoigenError, match="--resume"):
        train_stage("motion", tiny_cache, tiny_run, "tiny", TrainOverrides(steps=2), progress=False)


def test_prior_needs_the_vqvae(tiny_cache, tmp_path):
    with pytest.raises(HoigenError, match="goalpose-vqvae first"):
        train_stage("goalpose-prior", tiny_cache, tmp_path, "tiny", TrainOverrides(steps=2), progress=False)


def test_bad_checkpoints_give_clear_errors(tiny_run, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(tiny_run / "motion", bad)
    (bad / "model.safetensors").write_bytes((bad / "model.safetensors").read_bytes()[:1000])
    with pytest.raises(HoigenError, match="truncated or corrupt"):
        load_checkpoint(bad)
    cfg = json.loads((bad / "config.json").read_text())
    cfg["model_config"]["d_model"] = 999
    (bad / "config.json").write_text(json.dumps(cfg))
    shutil.copy(tiny_run / "motion" / "model.safetensors", bad / "model.safetensors")
    with pytest.raises(HoigenError):
        load_checkpoint(bad)
    (bad / "config.json").unlink()
    with pytest.raises(HoigenError, match="config.json"):
        load_checkpoint(bad)
    (tmp_path / "x").mkdir()
    with pytest.raises(HoigenError, match="missing"):
        load_checkpoint(tmp_path / "x")


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_two_process_data_parallel_training(tiny_cache, tmp_path):
    """torchrun with 2 CPU processes (gloo): ranks stay in sync and rank 0 writes the checkpoint."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_port",
        "29533",
        "-m",
        "hoigen.cli",
        "train",
        "trajectory",
        "--data",
        str(tiny_cache),
        "--preset",
        "tiny",
        "--out",
        str(tmp_path),
        "--steps",
        "6",
        "--quiet",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    cfg = json.loads((tmp_path / "trajectory" / "config.json").read_text())
    assert cfg["world_size"] == 2 and cfg["step"] == 6


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_two_processes_build_the_cache_of_a_clip_folder_once(sofa_clips, tmp_path):
    """Under torchrun rank 0 builds RUN_DIR/cache while rank 1 waits; both train from it."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29534"]
    cmd += ["-m", "hoigen.cli", "train", "trajectory", "--data", str(sofa_clips), "--preset", "tiny"]
    cmd += ["--out", str(tmp_path), "--steps", "4", "--quiet", "--resume"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr.count("hoigen: feature cache of") == 1 and r.stderr.count("nothing to resume") == 1
    cfg = json.loads((tmp_path / "trajectory" / "config.json").read_text())
    assert cfg["world_size"] == 2 and cfg["step"] == 4 and cfg["data"]["cache"] == str(tmp_path / "cache")


def test_state_augmentation_is_recorded_and_checked(tiny_cache, tmp_path):
    """--state-augment trains the motion stage on smoothed states (another curve) and says so in the
    checkpoint; a share outside [0, 1] is refused before anything is written."""
    plain, aug = tmp_path / "plain", tmp_path / "aug"
    train_stage("motion", tiny_cache, plain, "tiny", TrainOverrides(steps=3), progress=False)
    train_stage("motion", tiny_cache, aug, "tiny", TrainOverrides(steps=3, state_augment=1.0), progress=False)
    config = json.loads((aug / "motion" / "config.json").read_text())
    assert config["train_config"]["state_augment"] == 1.0
    loss = [json.loads(line)["loss"] for line in (aug / "motion" / "metrics.jsonl").read_text().splitlines()]
    base = [
        json.loads(line)["loss"] for line in (plain / "motion" / "metrics.jsonl").read_text().splitlines()
    ]
    assert loss != base  # the same batches and seeds, other conditions
    with pytest.raises(HoigenError, match="state-augment"):
        train_stage(
            "motion",
            tiny_cache,
            tmp_path / "bad",
            "tiny",
            TrainOverrides(steps=3, state_augment=1.5),
            progress=False,
        )
    assert not (tmp_path / "bad").exists()


def test_feet_loss_weights_are_recorded_logged_and_checked(tiny_cache, tmp_path):
    """--foot-weight / --contact-weight add their logged terms to the motion stage's loss and are
    written into the checkpoint; a negative weight is refused before anything is written."""
    run = tmp_path / "feet"
    weights = dict(foot_weight=2.0, contact_weight=1.0)
    train_stage("motion", tiny_cache, run, "tiny", TrainOverrides(steps=3, **weights), progress=False)
    config = json.loads((run / "motion" / "config.json").read_text())
    assert config["train_config"]["foot_weight"] == 2.0 and config["train_config"]["contact_weight"] == 1.0
    last = json.loads((run / "motion" / "metrics.jsonl").read_text().splitlines()[-1])
    total = last["l1_pose"] + 2.0 * last["l1_feet"] + last["l1_planted"]
    assert last["loss"] == pytest.approx(total, abs=1e-5)
    bad = tmp_path / "bad"
    with pytest.raises(HoigenError, match="contact-weight"):
        train_stage(
            "motion", tiny_cache, bad, "tiny", TrainOverrides(steps=3, contact_weight=-1.0), progress=False
        )
    assert not bad.exists()


def test_state_augmentation_starts_at_its_step(tiny_cache):
    """With ``state_augment_from`` the motion batches before that step read the data's states and the
    ones from it the smoothed states: a 12-step run switching at 2 has the plain run's first two
    batches and the augmented run's later ones."""
    from dataclasses import replace

    from hoigen.train.loop import StepBatches
    from hoigen.train.presets import preset
    from hoigen.train.stages import stage_data

    _, tc = preset("tiny", "motion", TrainOverrides(steps=4))
    data = stage_data("motion", tiny_cache, tiny_cache, state_augment=1.0)
    plain = StepBatches(replace(data, batch=data.plain_batch), tc, 0, 1, 0)  # state_augment = 0
    switched = StepBatches(data, replace(tc, state_augment=1.0, state_augment_from=2), 0, 1, 0)
    augmented = StepBatches(data, replace(tc, state_augment=1.0), 0, 1, 0)
    resumed = StepBatches(data, replace(tc, state_augment=1.0, state_augment_from=2), 0, 1, 1)

    def state(batches, k):
        return batches[k][1]["cond"]["state"]

    for k in (0, 1):
        np.testing.assert_array_equal(state(switched, k), state(plain, k))
    for k in (2, 3):
        np.testing.assert_array_equal(state(switched, k), state(augmented, k))
        assert not np.array_equal(state(switched, k), state(plain, k))
    np.testing.assert_array_equal(state(resumed, 0), state(switched, 1))  # a resume keeps the switch
    np.testing.assert_array_equal(state(resumed, 1), state(switched, 2))


@pytest.mark.slow  # three tiny trainings: runs in CI's slow set
def test_one_run_with_the_switch_equals_plain_steps_resumed_with_augmentation(tiny_cache, tmp_path):
    """The shipped motion recipe as one run (``state_augment_from``) gives the weights of the way it
    was first made: plain steps, then ``--resume --state-augment`` for the rest."""
    torch.set_num_threads(1)
    one, two = tmp_path / "one", tmp_path / "two"
    kw = dict(progress=False)
    train_stage("motion", tiny_cache, one, "tiny", TrainOverrides(6, 1.0, state_augment_from=3), **kw)
    train_stage("motion", tiny_cache, two, "tiny", TrainOverrides(steps=3), progress=False)
    train_stage("motion", tiny_cache, two, "tiny", TrainOverrides(6, state_augment=1.0), resume=True, **kw)
    assert json.loads((one / "motion" / "config.json").read_text())["train_config"]["state_augment_from"] == 3
    ma, _, _ = load_checkpoint(one / "motion")
    mb, _, _ = load_checkpoint(two / "motion")
    for (ka, va), (_, vb) in zip(ma.state_dict().items(), mb.state_dict().items(), strict=True):
        torch.testing.assert_close(va, vb, rtol=1e-5, atol=1e-6, msg=ka)
    plain = tmp_path / "plain"  # and the switch matters: all six steps plain is another run
    train_stage("motion", tiny_cache, plain, "tiny", TrainOverrides(steps=6), progress=False)
    mp, _, _ = load_checkpoint(plain / "motion")
    pairs = zip(ma.state_dict().values(), mp.state_dict().values(), strict=True)
    assert not all(torch.equal(a, b) for a, b in pairs)
    with pytest.raises(HoigenError, match="state-augment-from"):
        train_stage(
            "motion",
            tiny_cache,
            tmp_path / "bad",
            "tiny",
            TrainOverrides(3, 1.0, state_augment_from=-1),
            **kw,
        )
    assert not (tmp_path / "bad").exists()
