"""Training presets as Python objects: ``tiny`` (tests), ``cpu`` (the shipped weights), ``paper``.

Each preset maps a stage name to (model config, TrainConfig). ``paper`` has the published sizes
(d 256, 4 layers, batch 256) with steps = the reference's epochs x (samples / batch) on the
SAMP clips here; ``cpu`` holds the recipes of the shipped weights, each stage's step count the one
its held-out learning curve chose (docs/eval/motion_quality.md sections 7, 13, 25 and 26); the
motion stage's 20,000 steps alone take about 3.2 hours on one thread (56 windows a second in its
committed curve's log, checkpoints/learning_curve/motion/metrics.jsonl).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hoigen.models.code_prior import CodePriorConfig
from hoigen.models.goalnet import GoalNetConfig
from hoigen.models.milestone import MilestoneConfig
from hoigen.models.milestone_pose import MilestonePoseConfig
from hoigen.models.motion import MotionConfig
from hoigen.models.part_vqvae import PartVQVAEConfig
from hoigen.models.registry import SPECS, STAGES
from hoigen.models.single_stage import SingleStageConfig
from hoigen.models.trajectory import TrajectoryConfig
from hoigen.train import NO_OVERRIDES, PRESET_NAMES, TrainOverrides

SINGLE_STAGE_CPU_STEPS = 5000  # 0.53 s a step on one thread: about 45 min

PresetName = Literal["tiny", "cpu", "paper"]


@dataclass(frozen=True)
class TrainConfig:
    steps: int
    batch_size: int
    lr: float = 1e-4
    optimizer: Literal["adam", "adamw"] = "adam"
    weight_decay: float = 0.0
    ema_decay: float | None = None  # EMA of weights (None: off); the checkpoint then holds the EMA weights
    grad_clip: float | None = None
    log_every: int = 25
    ckpt_every: int = 250
    seed: int = 0
    # motion stage: the share of windows whose state condition is made as smooth as the trajectory
    # stage's output (hoigen.train.datasets.smoothed_states; docs/eval/motion_quality.md section 12)
    state_augment: float = 0.0
    state_augment_from: int = 0  # the first step that augments (before it: the data's states only)
    # motion stage: weights of the feet's loss terms, the feet's L1 and that of the planted feet's
    # velocities (hoigen.models.motion.MotionDenoiser.loss); 0: the plain L1 of the reference
    foot_weight: float = 0.0
    contact_weight: float = 0.0


def _tiny() -> dict:
    small = dict(d_model=32, num_layers=1, num_heads=2, ffn_dim=64)
    out = {
        s.name: (
            s.config_class(**small),
            TrainConfig(steps=30, batch_size=8, lr=1e-3, log_every=5, ckpt_every=15),
        )
        for s in SPECS
        if s.diffusion
    }
    out["goalpose-vqvae"] = (
        PartVQVAEConfig(hidden=32),
        TrainConfig(30, 16, 1e-3, "adamw", log_every=5, ckpt_every=15),
    )
    out["goalpose-prior"] = (
        CodePriorConfig(dim=32, n_layers=1, n_heads=2, ffn_dim=64),
        TrainConfig(30, 16, 1e-3, "adamw", log_every=5, ckpt_every=15),
    )
    out["goalnet"] = (
        GoalNetConfig(hidden=32),
        TrainConfig(30, 16, 1e-3, "adamw", log_every=5, ckpt_every=15),
    )
    return out


def _cpu() -> dict:
    # for two single-threaded processes on the 2-core machine (scripts/train_cpu_weights.sh):
    # 1-thread throughput measured by benchmarks/train_throughput.py
    # no dropout: a budget this small is far from overfitting; condition dropout stays (for guidance)
    mid = dict(d_model=128, num_layers=3, num_heads=4, ffn_dim=512, dropout=0.0)
    return {
        "milestone": (  # 16,000: the best point of its learning curve (motion_quality.md section 26)
            MilestoneConfig(**mid),
            TrainConfig(16000, 64, 3e-4, ema_decay=0.999, ckpt_every=500),
        ),
        "milestone-pose": (
            MilestonePoseConfig(**mid),
            TrainConfig(6000, 64, 3e-4, ema_decay=0.999, ckpt_every=500),
        ),
        "trajectory": (TrajectoryConfig(**mid), TrainConfig(3500, 64, 3e-4, ema_decay=0.999, ckpt_every=250)),
        "motion": (  # the shipped recipe: 12,000 steps on the data's states, then 8,000 augmented
            MotionConfig(**mid),  # (its learning curve, motion_quality.md sections 7, 12 and 13)
            TrainConfig(
                20000, 32, 3e-4, ema_decay=0.999, ckpt_every=500, state_augment=0.5, state_augment_from=12000
            ),
        ),
        "goalpose-vqvae": (
            PartVQVAEConfig(dropout=0.0),
            TrainConfig(3000, 256, 1e-3, "adamw", ckpt_every=1000),
        ),
        "goalpose-prior": (
            CodePriorConfig(dim=128, n_layers=3, n_heads=4, ffn_dim=512, dropout=0.0),
            TrainConfig(2000, 256, 3e-4, "adamw", ckpt_every=500),
        ),
        "goalnet": (GoalNetConfig(), TrainConfig(4000, 128, 1e-3, "adamw", ckpt_every=1000)),
        "single-stage": (
            SingleStageConfig(**mid),
            TrainConfig(SINGLE_STAGE_CPU_STEPS, 32, 3e-4, ema_decay=0.999, ckpt_every=250),
        ),
    }


def _paper() -> dict:
    # steps = epochs x samples / 256 for the 59 training clips (about 36k milestone windows, 56k frames)
    return {
        "milestone": (MilestoneConfig(), TrainConfig(35000, 256)),
        "milestone-pose": (MilestonePoseConfig(), TrainConfig(14000, 256)),
        "trajectory": (TrajectoryConfig(), TrainConfig(52000, 256)),
        "motion": (MotionConfig(), TrainConfig(10500, 256, state_augment=0.5)),
        "goalpose-vqvae": (PartVQVAEConfig(), TrainConfig(3000, 256, 1e-4, "adamw")),
        "goalpose-prior": (CodePriorConfig(), TrainConfig(600, 256, 1e-4, "adamw")),
        "goalnet": (GoalNetConfig(), TrainConfig(10000, 256, 1e-4, "adamw")),
        "single-stage": (SingleStageConfig(), TrainConfig(35000, 256)),
    }


PRESETS = {"tiny": _tiny, "cpu": _cpu, "paper": _paper}
assert tuple(PRESETS) == PRESET_NAMES


def preset(name: str, stage: str, overrides: TrainOverrides = NO_OVERRIDES):
    """(model config, TrainConfig) of ``stage`` in preset ``name``, ``overrides`` applied."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    recipes = PRESETS[name]()
    assert set(recipes) == set(STAGES), "a preset has a recipe for every stage of the registry"
    if stage not in recipes:
        raise ValueError(f"unknown stage {stage!r}; choose from {', '.join(STAGES)}")
    model_cfg, train_cfg = recipes[stage]
    return model_cfg, overrides.apply(train_cfg)
