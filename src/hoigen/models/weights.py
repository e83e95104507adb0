"""The trained chain: every stage's model and statistics, loaded from one weights folder.

A weights folder holds one checkpoint folder per stage (``<stage>/config.json`` +
``<stage>/model.safetensors``, as ``hoigen train`` writes them into RUN_DIR) and optionally
``skeleton.npz`` (bone offsets and the default standing pose; the package's copy otherwise).
GoalNet is optional: without it the geometric goal finder is used. The optional stages (GoalNet, the
single-stage baseline) load when first used, so a plain generation does not pay for them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import torch

from hoigen.data.stats import Stats
from hoigen.diffusion.scheduler import DiffusionScheduler, SchedulerConfig
from hoigen.errors import HoigenError
from hoigen.models.checkpoint import load_checkpoint, read_config
from hoigen.models.registry import SPECS

REQUIRED_STAGES = tuple(s.name for s in SPECS if s.inference == "required")
OPTIONAL_STAGES = tuple(s.name for s in SPECS if s.inference == "optional")  # GoalNet, the baseline


@dataclass
class Stage:
    model: torch.nn.Module
    stats: Stats
    config: dict


@dataclass
class ChainWeights:
    stages: dict[str, Stage]  # the loaded stages
    scheduler: DiffusionScheduler
    offsets: np.ndarray  # (22, 3)
    standing_pose: np.ndarray  # (264,) pose features of a still standing person in its root frame
    folder: Path
    device: torch.device
    optional: tuple[str, ...] = ()  # optional stages in the folder, loaded when first used

    def __getitem__(self, stage: str) -> Stage:
        if stage not in self.stages and stage in self.optional:
            self.stages[stage] = load_stage(self.folder, stage, self.device)
        return self.stages[stage]

    def has(self, stage: str) -> bool:
        return stage in self.stages or stage in self.optional


def resolve_device(name: str = "auto") -> str:
    """``auto``: the GPU of this process (LOCAL_RANK under torchrun) if there is one, else the CPU."""
    if name != "auto":
        return name
    return f"cuda:{os.environ.get('LOCAL_RANK', '0')}" if torch.cuda.is_available() else "cpu"


def default_weights_dir() -> Path:
    """The shipped weights inside the package."""
    return Path(str(resources.files("hoigen") / "weights"))


def load_skeleton(folder: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(offsets (22, 3), standing_pose (264,)) from ``folder/skeleton.npz`` or the package asset."""
    path = folder / "skeleton.npz" if folder is not None and (folder / "skeleton.npz").exists() else None
    path = path or Path(str(resources.files("hoigen") / "assets" / "skeleton.npz"))
    with np.load(path) as f:
        return f["offsets"].astype(np.float64), f["standing_pose"].astype(np.float64)


def load_weights(folder: str | Path | None = None, device: str = "cpu") -> ChainWeights:
    """Load the stages of a weights folder (default: the shipped weights); optional ones on first use."""
    folder = Path(folder) if folder is not None else default_weights_dir()
    if not folder.is_dir():
        raise HoigenError("weights folder does not exist", folder)
    missing = [s for s in REQUIRED_STAGES if not (folder / s / "config.json").exists()]
    if missing:
        raise HoigenError(
            f"weights folder lacks the stages {', '.join(missing)} (train them with `hoigen train all`)",
            folder,
        )
    present = [s for s in REQUIRED_STAGES + OPTIONAL_STAGES if (folder / s / "config.json").exists()]
    configs = {s: read_config(folder / s) for s in present}  # each read once, for the check and the load
    scheduler_config = None
    for s in present:  # one noise schedule for all: checked from the configs, before any weights load
        if configs[s].get("scheduler_config"):
            sc = SchedulerConfig(**configs[s]["scheduler_config"])
            if scheduler_config is not None and sc != scheduler_config:
                raise HoigenError(
                    "stages were trained with different noise schedules", folder / s / "config.json"
                )
            scheduler_config = sc
    stages = {s: load_stage(folder, s, device, configs[s]) for s in REQUIRED_STAGES}
    offsets, standing = load_skeleton(folder)
    return ChainWeights(
        stages,
        DiffusionScheduler(scheduler_config or SchedulerConfig()),
        offsets,
        standing,
        folder,
        torch.device(device),
        tuple(s for s in present if s in OPTIONAL_STAGES),
    )


def load_stage(folder: Path, stage: str, device, config: dict | None = None) -> Stage:
    """One stage's model, statistics and config from ``folder/<stage>`` (``config``: its config.json,
    where read already)."""
    model, stats, config = load_checkpoint(folder / stage, device, expect_stage=stage, config=config)
    if stats is None:
        raise HoigenError("checkpoint has no normalisation statistics", folder / stage / "model.safetensors")
    return Stage(model, stats, config)
