"""One training loop for every stage: seeded, resumable, optionally EMA and DDP (``torchrun``).

Data order is a pure function of (seed, step): epoch e uses the permutation drawn from
``default_rng([seed, e])``, batches are taken in order and the last partial batch is dropped. So a
resumed run sees exactly the batches the uninterrupted run would have seen, and with the restored
RNG states (torch global, the loss generator) continues the same loss curve. Under DDP
(WORLD_SIZE > 1) every rank takes its strided share of each batch; rank 0 logs and checkpoints.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from hoigen.diffusion.scheduler import DiffusionScheduler, SchedulerConfig
from hoigen.errors import HoigenError
from hoigen.models.checkpoint import load_train_state, save_checkpoint
from hoigen.models.registry import REGISTRY, STAGES, StageSpec
from hoigen.train import CHAIN_STAGES, NO_OVERRIDES, TrainOverrides
from hoigen.train.presets import TrainConfig, preset
from hoigen.train.stages import StageData, to_torch


def batch_indices(seed: int, step: int, num_samples: int, batch_size: int) -> np.ndarray:
    """The sample indices of global batch ``step`` (see the module docstring)."""
    batch_size = min(batch_size, num_samples)
    per_epoch = num_samples // batch_size
    epoch, k = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, epoch]).permutation(num_samples)
    return perm[k * batch_size : (k + 1) * batch_size]


def _dist_info() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    return rank, world


def finish_distributed() -> None:
    """Under torchrun: every rank waits for the others, then leaves the process group. Why: in one
    fresh-clone CI run the two-process test's rank 1 was aborted (SIGABRT) as it exited (it passed
    when run again); leaving together, no rank tears down a pair the other still uses."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()


def _make_optimizer(model, tc: TrainConfig):
    cls = torch.optim.AdamW if tc.optimizer == "adamw" else torch.optim.Adam
    return cls(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)


def _tensorboard_writer(folder: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise HoigenError(
            "TensorBoard logging needs the tensorboard package: pip install 'hoigen[tensorboard]'"
        ) from None
    return SummaryWriter(str(folder))


class StepBatches(torch.utils.data.Dataset):
    """Item k = (sample indices, numpy batch) of global step ``start + k`` of this rank."""

    def __init__(self, data: StageData, tc: TrainConfig, rank: int, world: int, start: int):
        self.data, self.tc, self.rank, self.world, self.start = data, tc, rank, world, start

    def __len__(self) -> int:
        return max(self.tc.steps - self.start, 0)

    def __getitem__(self, k: int):
        tc = self.tc
        step = self.start + k
        idx = batch_indices(tc.seed, step, self.data.num_samples, tc.batch_size)[self.rank :: self.world]
        plain = self.data.plain_batch is not None and step < tc.state_augment_from
        return idx, (self.data.plain_batch if plain else self.data.batch)(idx)


def _as_is(item):
    return item  # keep the numpy batch: to_torch moves it to the device in the training process


def _out_of_time(t_start: float, max_minutes: float | None, world: int, device) -> bool:
    """Whether the time budget is spent; under DDP rank 0's clock decides for every rank."""
    if max_minutes is None:
        return False
    late = torch.tensor([float(time.perf_counter() - t_start > 60.0 * max_minutes)], device=device)
    if world > 1:
        torch.distributed.broadcast(late, 0)
    return bool(late.item())


def _trim_metrics(path: Path, step: int) -> None:
    """Drop the log lines past the resumed step: those steps are run (and logged) again."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))


def _feature_cache(data: Path, run_dir: Path, rank: int, world: int, progress: bool) -> Path:
    """``data`` when it is a feature cache; for a folder of clip folders, its cache ``RUN_DIR/cache``,
    built (as ``hoigen data build --mirror`` does: the recipe of the shipped weights) or reused when
    it is up to date with the clips."""
    from hoigen.data.build import BuildOptions, build_cache
    from hoigen.data.clips import find_clips

    if (data / "summary.json").exists():
        return data
    if not data.is_dir():
        raise HoigenError("data folder not found", data)
    try:
        find_clips(data)
    except HoigenError:
        raise HoigenError(
            "neither a feature cache (summary.json) nor a folder of clip folders (motion.bvh + meta.json)",
            data,
        ) from None
    cache = run_dir / "cache"
    error = None
    if rank == 0:
        try:
            summary = build_cache([data], cache, BuildOptions(mirror=True), progress=progress)
        except HoigenError as e:
            error = str(e)
        else:
            if not summary["cache_hit"]:
                print(f"hoigen: feature cache of {data} built in {cache}", file=sys.stderr)
    if world > 1:  # the other ranks wait for rank 0's build, and fail with it
        box = [error]
        torch.distributed.broadcast_object_list(box, 0)
        error = box[0]
    if error is not None:
        raise HoigenError(error)
    return cache


@dataclass
class _Run:
    """One stage's training as ``_setup`` builds it, ``_resume`` restores it and ``_step`` advances it."""

    spec: StageSpec
    out: Path  # RUN_DIR/<stage>
    tc: TrainConfig
    data: StageData
    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    scheduler: DiffusionScheduler | None  # the diffusion stages'
    generator: torch.Generator  # the loss's noise and timesteps
    ema: dict[str, torch.Tensor] | None
    rank: int
    world: int
    start: int = 0  # the first step to run

    def checkpoint(self, step: int, extra: dict) -> None:
        if self.rank != 0:
            return
        train_state = {
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "ema": None if self.ema is None else "model.safetensors",  # saved there as the weights: not twice
            "torch_rng": torch.get_rng_state(),
            "generator": self.generator.get_state(),
        }
        save_checkpoint(
            self.out, self.spec.name, self.model, self.data.stats, step, extra, train_state, weights=self.ema
        )


def _setup(spec: StageSpec, data: Path, run_dir: Path, tc, model_cfg, device, rank, world, progress) -> _Run:
    """Seeds, data, model, optimiser, scheduler: every rank builds the same initial weights."""
    if spec.reads == "cache":
        data = _feature_cache(Path(data), Path(run_dir), rank, world, progress)
    torch.manual_seed(tc.seed)
    data_ = spec.data_fn(Path(data), Path(run_dir), device, tc.state_augment)
    if data_.num_samples == 0:
        raise HoigenError(f"no training samples for stage {spec.name}", data)
    model = spec.model_class(model_cfg).to(device)
    torch.manual_seed(tc.seed + rank)  # dropout etc. differ per rank
    return _Run(
        spec,
        Path(run_dir) / spec.name,
        tc,
        data_,
        model,
        _make_optimizer(model, tc),
        DiffusionScheduler(SchedulerConfig()) if spec.diffusion else None,
        torch.Generator(device=device).manual_seed(tc.seed + 1000 + rank),
        {k: v.detach().clone() for k, v in model.state_dict().items()} if tc.ema_decay else None,
        rank,
        world,
    )


def _resume(run: _Run, state: dict | None, resume: bool) -> None:
    """Weights, optimiser, EMA and RNGs from ``state`` (``train_state.pt``); says where it continues."""
    if state is not None:
        run.model.load_state_dict(state["model"])
        run.optimizer.load_state_dict(state["optimizer"])
        run.ema = state.get("ema")
        torch.set_rng_state(state["torch_rng"])
        run.generator.set_state(state["generator"])
        run.start = int(state["step"])
    if resume and run.rank == 0:
        said = f"resumed from step {run.start}" if state else "nothing to resume, starting at step 0"
        print(f"hoigen: {run.spec.name}: {said} of {run.tc.steps} ({run.out})", file=sys.stderr)
    if run.world > 1:  # the same start on every rank, whatever happened before
        for v in run.model.state_dict().values():
            torch.distributed.broadcast(v, 0)


def _step(run: _Run, batch: dict, step: int) -> dict[str, torch.Tensor]:
    """One optimiser step on ``batch`` (torch tensors); the EMA follows. Returns the loss terms."""
    model, world, tc = run.model, run.world, run.tc
    losses = run.spec.loss_fn(model, batch, run.scheduler, run.generator, step, tc)
    losses["loss"].backward()
    if world > 1:
        # data parallel: average the gradients over ranks, as DDP does (the stage losses call model
        # methods other than forward, which DDP's hooks would not see)
        for p in model.parameters():
            if p.grad is not None:
                torch.distributed.all_reduce(p.grad)
                p.grad /= world
    if tc.grad_clip:
        torch.nn.utils.clip_grad_norm_(model.parameters(), tc.grad_clip)
    run.optimizer.step()
    run.optimizer.zero_grad(set_to_none=True)
    if world > 1:  # buffers updated in forward (the VQ-VAE's EMA codebooks): average over ranks
        with torch.no_grad():
            for b in model.buffers():
                if b.dtype.is_floating_point:
                    torch.distributed.all_reduce(b)
                    b /= world
    if run.ema is not None:
        with torch.no_grad():
            for k, v in model.state_dict().items():
                if v.dtype.is_floating_point:
                    run.ema[k].mul_(tc.ema_decay).add_(v, alpha=1 - tc.ema_decay)
                else:
                    run.ema[k].copy_(v)
    return losses


def _batches(run: _Run, workers: int):
    """(step, sample indices, numpy batch) from ``run.start`` on, built in ``workers`` processes."""
    loader = torch.utils.data.DataLoader(  # its own generator: the global torch stream stays the run's
        StepBatches(run.data, run.tc, run.rank, run.world, run.start),
        batch_size=None,
        num_workers=workers,
        collate_fn=_as_is,
        prefetch_factor=4 if workers else None,
        generator=torch.Generator(),
    )
    for step, (idx, batch_np) in zip(range(run.start, run.tc.steps), loader, strict=False):
        yield step, idx, batch_np


def train_stage(
    stage: str,
    data: Path,
    run_dir: Path,
    preset_name: str = "cpu",
    overrides: TrainOverrides = NO_OVERRIDES,
    resume: bool = False,
    device: str = "cpu",
    progress: bool = True,
    tensorboard: bool = False,
    max_minutes: float | None = None,
    workers: int = 0,
) -> dict:
    """Train one stage into ``run_dir/<stage>/``; returns the last logged metrics.

    ``overrides`` changes the preset's ``TrainConfig`` (the step count, the motion stage's state
    augmentation and feet's loss weights: ``TrainOverrides``). ``max_minutes`` stops early, with a
    checkpoint, once that much wall time has passed (checked at every log step; all ranks stop at
    the same step): ``--resume`` continues from there. ``workers`` > 0 builds the batches in that
    many worker processes ahead of the training step (the same batches: batch k is a function of
    (seed, step)), for a GPU the CPU cannot feed alone.

    ``data`` is a feature cache, or a folder of clip folders whose cache is built in (or reused from)
    ``run_dir/cache``; for goalnet, a furniture folder. ``tensorboard`` also writes the logged
    scalars to ``run_dir/<stage>/tb`` (needs the optional ``tensorboard`` package:
    ``pip install hoigen[tensorboard]``).
    """
    from tqdm import tqdm

    if stage not in STAGES:
        raise HoigenError(f"unknown stage {stage!r}; choose from {', '.join(STAGES)} or all")
    model_cfg, tc = preset(preset_name, stage, overrides)
    rank, world = _dist_info()
    out = Path(run_dir) / stage
    state = load_train_state(out) if resume else None
    if not resume and (out / "config.json").exists():
        raise HoigenError(
            "already holds a checkpoint: pass --resume to continue or choose another --out", out
        )
    run = _setup(REGISTRY[stage], data, run_dir, tc, model_cfg, device, rank, world, progress)
    _resume(run, state, resume)
    extra = {
        "preset": preset_name,
        "train_config": asdict(tc),
        "data": run.data.info,
        "world_size": world,
        "scheduler_config": asdict(run.scheduler.config) if run.scheduler else None,
    }
    metrics_path = out / "metrics.jsonl"
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        _trim_metrics(metrics_path, run.start)
    writer = _tensorboard_writer(out / "tb") if tensorboard and rank == 0 else None
    last: dict = {}
    bar = tqdm(total=tc.steps, initial=run.start, desc=stage, unit="step", disable=not progress or rank != 0)
    t_log, n_log = time.perf_counter(), 0
    t_start = t_log
    run.model.train()
    for step, idx, batch_np in _batches(run, workers):
        losses = _step(run, to_torch(batch_np, device), step)
        n_log += len(idx) * world
        done = step + 1
        if done % tc.log_every == 0 or done == tc.steps:
            dt = time.perf_counter() - t_log
            last = {
                "step": done,
                **{k: round(float(v.detach()), 6) for k, v in losses.items()},
                "samples_per_s": round(n_log / max(dt, 1e-9), 1),
                "lr": tc.lr,
            }
            t_log, n_log = time.perf_counter(), 0
            if rank == 0:
                _log(metrics_path, writer, stage, last)
                bar.set_postfix(loss=f"{last['loss']:.4f}", sps=last["samples_per_s"])
        bar.update()
        out_of_time = done % tc.log_every == 0 and _out_of_time(t_start, max_minutes, world, device)
        if done % tc.ckpt_every == 0 or done == tc.steps or out_of_time:
            run.checkpoint(done, extra)
        if out_of_time:
            if rank == 0:
                print(
                    f"hoigen: {stage}: stopped at step {done} of {tc.steps} after {max_minutes} min",
                    file=sys.stderr,
                )
            break
    bar.close()
    if run.start >= tc.steps and rank == 0 and not (out / "model.safetensors").exists():
        run.checkpoint(run.start, extra)
    return last


def _log(metrics_path: Path, writer, stage: str, last: dict) -> None:
    """One metrics line to ``metrics.jsonl`` (and TensorBoard's scalars)."""
    with metrics_path.open("a") as f:
        f.write(json.dumps(last) + "\n")
    if writer is not None:
        for k, v in last.items():
            if k != "step":
                writer.add_scalar(f"{stage}/{k}", v, last["step"])


def train_all(
    data: Path,
    run_dir: Path,
    preset_name: str = "cpu",
    overrides: TrainOverrides = NO_OVERRIDES,
    resume: bool = False,
    device: str = "cpu",
    progress: bool = True,
    objects: Path | None = None,
    tensorboard: bool = False,
) -> dict[str, dict]:
    """Every stage of the chain in dependency order into ``run_dir/<stage>/`` (goalnet, which reads a
    furniture folder, only with ``objects``)."""
    results = {}
    for stage in CHAIN_STAGES:
        src = objects if REGISTRY[stage].reads == "furniture" else data
        if src is None:
            continue
        results[stage] = train_stage(
            stage, src, run_dir, preset_name, overrides, resume, device, progress, tensorboard
        )
    return results
