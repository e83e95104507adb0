"""What each training stage reads and how its loss is computed: the glue between data and models.

Each stage's registry spec (``hoigen.models.registry``) names its data function here (the number of
samples and a function from sample indices to a batch of numpy arrays) and its loss function (the
stage's model run on such a batch, as torch tensors); ``stage_data`` and ``stage_loss`` call them.
The goal-pose prior needs the trained VQ-VAE of the same run (``RUN_DIR/goalpose-vqvae``) to turn
poses into codes; GoalNet reads furniture folders (``hoigen.data.goals``) instead of the motion cache.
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
from hoigen.models.registry import spec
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
    """The training samples of ``stage`` (its registry spec's ``data`` function) from a feature cache,
    or from furniture folders for goalnet; ``state_augment``: the motion stage's share of windows with
    smoothed states (``motion_batch``)."""
    return spec(stage).data_fn(Path(data), Path(run_dir), device, state_augment)


def _windows(data: Path, table: str, groups: list[str]):
    """(store, stats, the cache's window table ``table``, the statistics kept, info) of a cache."""
    store, win, stats = _open_cache(data)
    return store, stats, win[table], stats.subset(groups), {"cache": str(data)}


_MILESTONE_STATS = ["pose", "state", "object_grid", "cylinder", "token", "traj_milestone"]
_POSE_STATS = ["pose", "state", "object_grid", "cylinder"]


def milestone_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    store, stats, w, kept, info = _windows(data, "milestone", _MILESTONE_STATS)
    w = w[:, :2]  # (N, 2) the window's first and last frame
    return StageData(len(w), lambda i: D.milestone_batch(store, stats, w[i]), kept, info)


def milestone_pose_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    store, stats, w, kept, info = _windows(data, "milestone", _POSE_STATS)
    w = w[:, :2]
    return StageData(len(w), lambda i: D.milestone_pose_batch(store, stats, w[i]), kept, info)


def trajectory_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    groups = ["state", "object_grid", "cylinder", "token", "traj_window"]
    store, stats, w, kept, info = _windows(data, "trajectory", groups)
    return StageData(len(w), lambda i: D.trajectory_batch(store, stats, w[i]), kept, info)


def motion_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    store, stats, w, kept, info = _windows(data, "motion", _POSE_STATS)  # w (N, 2): first, last frame
    plain = (lambda i: D.motion_batch(store, stats, w[i, 0], w[i, 1])) if state_augment > 0 else None
    batch = lambda i: D.motion_batch(store, stats, w[i, 0], w[i, 1], state_augment)  # noqa: E731
    return StageData(len(w), batch, kept, info, plain)


def single_stage_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    from hoigen.models.single_stage import FRAMES_PER_TOKEN

    store, win, stats = _open_cache(data)
    w = win["milestone"][:, :2]
    stats.groups["root_in_start"] = fit_root_in_start(store, w)
    return StageData(
        len(w),
        lambda i: D.single_stage_batch(store, stats, w[i], FRAMES_PER_TOKEN),
        stats.subset(["pose", "state", "object_grid", "cylinder", "token", "root_in_start"]),
        {"cache": str(data)},
    )


def goal_pose_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    store, stats, frames, kept, info = _windows(data, "goal_pose", ["pose", "contact", "cylinder"])
    return StageData(len(frames), lambda i: D.goal_pose_batch(store, stats, frames[i]), kept, info)


def goal_code_data(data: Path, run_dir: Path, device, state_augment: float) -> StageData:
    """The goal poses as the run's trained VQ-VAE codes them (the code prior's targets)."""
    store, stats, frames, kept, info = _windows(data, "goal_pose", ["pose", "contact", "cylinder"])
    codes = _goal_codes(store, stats, frames, run_dir / "goalpose-vqvae", device)

    def batch(i):
        b = D.goal_pose_batch(store, stats, frames[i])
        return {"cyl_goal": b["cyl_goal"], "action": b["action"], "codes": codes[i]}

    return StageData(len(frames), batch, kept, {**info, "vqvae": str(run_dir / "goalpose-vqvae")})


def goalnet_data(objects_dir: Path, run_dir: Path | None = None, device=None, state_augment=0.0) -> StageData:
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
    stage: str, model, batch: dict, scheduler, generator, step: int, tc=None
) -> dict[str, torch.Tensor]:
    """The stage's training loss terms on a batch (``loss`` is the total), by its registry spec's
    ``loss`` function; ``tc``: the ``TrainConfig`` (the motion stage reads its feet's weights)."""
    return spec(stage).loss_fn(model, batch, scheduler, generator, step, tc)


def denoiser_loss(model, batch, scheduler, generator, step, tc) -> dict[str, torch.Tensor]:
    return model.loss(batch, scheduler, generator)


def motion_loss(model, batch, scheduler, generator, step, tc) -> dict[str, torch.Tensor]:
    weights = {} if tc is None else dict(foot_weight=tc.foot_weight, contact_weight=tc.contact_weight)
    return model.loss(batch, scheduler, generator, **weights)


def vqvae_loss(model, batch, scheduler, generator, step, tc) -> dict[str, torch.Tensor]:
    out = model(batch["pose"], batch["contact"])
    return {k: v for k, v in out.items() if k.startswith("loss")}


def prior_loss(model, batch, scheduler, generator, step, tc) -> dict[str, torch.Tensor]:
    return {"loss": model.loss(batch["cyl_goal"], batch["action"], batch["codes"])}


def goalnet_loss(model, batch, scheduler, generator, step, tc) -> dict[str, torch.Tensor]:
    out = model(batch["grid"], batch["goal"], kl_weight=model.config.kl_weight(step), generator=generator)
    return {k: v for k, v in out.items() if k.startswith("loss")}
