"""What each training stage reads and how its loss is computed: the glue between data and models.

``stage_data`` returns the number of samples and a function from sample indices to a batch of
torch tensors; ``stage_loss`` runs the stage's model on such a batch. The goal-pose prior needs the
trained VQ-VAE of the same run (``RUN_DIR/goalpose-vqvae``) to turn poses into codes; GoalNet reads
furniture folders (``hoigen.data.goals``) instead of the motion cache.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from hoigen.data.stats import GroupStats, Stats
from hoigen.data.store import FeatureStore, fit_root_in_start
from hoigen.errors import HoigenError
from hoigen.train import datasets as D


@dataclass
class StageData:
    num_samples: int
    batch: Callable[[np.ndarray], dict]  # sample indices (B,) -> nested dict of torch tensors
    stats: Stats  # the statistics the model needs at sampling time (saved in its checkpoint)
    info: dict
    # the motion stage's batches without its smoothed-state share, for the steps before
    # ``TrainConfig.state_augment_from``; None for the other stages (and where nothing is augmented)
    plain_batch: Callable[[np.ndarray], dict] | None = None


def to_torch(batch, device) -> dict:
    """Nested dict of numpy arrays -> torch tensors on ``device`` (bool/int kept, floats float32)."""
    if isinstance(batch, dict):
        return {k: to_torch(v, device) for k, v in batch.items()}
    return torch.from_numpy(np.ascontiguousarray(batch)).to(device)


def _open_cache(cache: Path) -> tuple[FeatureStore, dict, Stats]:
    summary_path = cache / "summary.json"
    if not summary_path.exists():
        raise HoigenError("not a feature cache (no summary.json): run `hoigen data build` first", cache)
    summary = json.loads(summary_path.read_text())
    store = FeatureStore.load(cache, summary["split"]["train"])
    with np.load(cache / "datasets.npz") as f:
        windows = {k: f[k] for k in f.files}
    return store, windows, Stats.load(cache / "stats.npz")


def stage_data(
    stage: str, data: Path, run_dir: Path, device: str = "cpu", state_augment: float = 0.0
) -> StageData:
    """The training samples of ``stage`` from a feature cache (or furniture folders for goalnet);
    ``state_augment``: the motion stage's share of windows with smoothed states (``motion_batch``)."""
    if stage == "goalnet":
        return goalnet_data(data, run_dir)
    store, win, stats = _open_cache(data)
    info = {"cache": str(data)}
    if stage == "milestone":
        w = win["milestone"][:, :2]
        return StageData(
            len(w),
            lambda i: D.milestone_batch(store, stats, w[i]),
            stats.subset(["pose", "state", "object_grid", "cylinder", "token", "traj_milestone"]),
            info,
        )
    if stage == "milestone-pose":
        w = win["milestone"][:, :2]
        return StageData(
            len(w),
            lambda i: D.milestone_pose_batch(store, stats, w[i]),
            stats.subset(["pose", "state", "object_grid", "cylinder"]),
            info,
        )
    if stage == "trajectory":
        w = win["trajectory"]
        return StageData(
            len(w),
            lambda i: D.trajectory_batch(store, stats, w[i]),
            stats.subset(["state", "object_grid", "cylinder", "token", "traj_window"]),
            info,
        )
    if stage == "motion":
        w = win["motion"]
        return StageData(
            len(w),
            lambda i: D.motion_batch(store, stats, w[i, 0], w[i, 1], state_augment),
            stats.subset(["pose", "state", "object_grid", "cylinder"]),
            info,
            (lambda i: D.motion_batch(store, stats, w[i, 0], w[i, 1])) if state_augment > 0 else None,
        )
    if stage == "single-stage":
        from hoigen.models.single_stage import FRAMES_PER_TOKEN

        w = win["milestone"][:, :2]
        stats.groups["root_in_start"] = fit_root_in_start(store, w)
        return StageData(
            len(w),
            lambda i: D.single_stage_batch(store, stats, w[i], FRAMES_PER_TOKEN),
            stats.subset(["pose", "state", "object_grid", "cylinder", "token", "root_in_start"]),
            info,
        )
    frames = win["goal_pose"]
    pose_stats = stats.subset(["pose", "contact", "cylinder"])
    if stage == "goalpose-vqvae":
        return StageData(len(frames), lambda i: D.goal_pose_batch(store, stats, frames[i]), pose_stats, info)
    if stage == "goalpose-prior":
        codes = _goal_codes(store, stats, frames, run_dir / "goalpose-vqvae", device)

        def batch(i):
            b = D.goal_pose_batch(store, stats, frames[i])
            return {"cyl_goal": b["cyl_goal"], "action": b["action"], "codes": codes[i]}

        return StageData(len(frames), batch, pose_stats, {**info, "vqvae": str(run_dir / "goalpose-vqvae")})
    raise ValueError(f"unknown stage {stage!r}")


def goalnet_data(objects_dir: Path, run_dir: Path | None = None) -> StageData:
    """GoalNet's training pairs (object grid, goal), z-scored; the held-out objects left out."""
    from hoigen.data.goals import build_goal_samples

    cache = (Path(run_dir) if run_dir else Path(objects_dir)) / "goalnet" / "samples.npz"
    a = build_goal_samples(objects_dir, cache)
    train = ~a["heldout"]
    grid, goal = a["grid"][train], a["goal"][train]
    stats = Stats({"goal_grid": GroupStats.fit(grid), "goal": GroupStats.fit(goal)})
    gz, yz = stats["goal_grid"].z(grid).astype(np.float32), stats["goal"].z(goal).astype(np.float32)
    info = {
        "objects": str(objects_dir),
        "train_pairs": int(train.sum()),
        "heldout_pairs": int((~train).sum()),
    }
    return StageData(len(gz), lambda i: {"grid": gz[i], "goal": yz[i]}, stats, info)


def _goal_codes(store, stats, frames, vqvae_dir: Path, device) -> np.ndarray:
    """Part codes (S, 6) of every goal-pose sample, from the run's trained VQ-VAE."""
    from hoigen.models.checkpoint import load_checkpoint

    if not (vqvae_dir / "model.safetensors").exists():
        raise HoigenError(
            "the code prior needs the trained VQ-VAE: train stage goalpose-vqvae first", vqvae_dir
        )
    vq, _, _ = load_checkpoint(vqvae_dir, device, expect_stage="goalpose-vqvae")
    out = []
    with torch.inference_mode():
        for s in range(0, len(frames), 4096):
            b = to_torch(D.goal_pose_batch(store, stats, frames[s : s + 4096]), device)
            out.append(vq.encode(b["pose"], b["contact"]).cpu().numpy())
    return np.concatenate(out).astype(np.int64)


def stage_loss(
    stage: str, model, batch: dict, scheduler, generator, step: int, foot_weights: dict | None = None
) -> dict[str, torch.Tensor]:
    """The stage's training loss terms on a batch (``loss`` is the total); ``foot_weights``: the
    motion stage's ``foot_weight`` and ``contact_weight`` (``TrainConfig``)."""
    if stage == "motion":
        return model.loss(batch, scheduler, generator, **(foot_weights or {}))
    if stage in ("milestone", "milestone-pose", "trajectory", "single-stage"):
        return model.loss(batch, scheduler, generator)
    if stage == "goalpose-vqvae":
        out = model(batch["pose"], batch["contact"])
        return {k: v for k, v in out.items() if k.startswith("loss")}
    if stage == "goalpose-prior":
        return {"loss": model.loss(batch["cyl_goal"], batch["action"], batch["codes"])}
    if stage == "goalnet":
        out = model(batch["grid"], batch["goal"], kl_weight=model.config.kl_weight(step), generator=generator)
        return {k: v for k, v in out.items() if k.startswith("loss")}
    raise ValueError(f"unknown stage {stage!r}")
