"""The stage registry: one frozen spec per trained stage, the table every other place reads.

A spec names the stage's model and config classes, whether it is a DDPM (trained and sampled with
the noise scheduler), whether a generation needs it, whether ``hoigen train all`` trains it, and
the functions that build its training data and compute its loss. ``STAGES`` is in dependency order
(the code prior reads the VQ-VAE's codes), the order ``train all`` runs them in.

The classes and functions are named as ``module:attribute`` and imported on first use, as
``config.json`` names a checkpoint's model class: so the command line lists the stages without
importing torch, a generation imports only the modules it runs, and the registry, below the
training layer, names the training code without importing it.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from typing import Literal


def _resolve(ref: str):
    module, _, name = ref.partition(":")
    return getattr(import_module(module), name)


@dataclass(frozen=True)
class StageSpec:
    name: str
    model: str  # "module:Class" of the nn.Module
    config: str  # "module:Class" of its config dataclass
    diffusion: bool  # a DDPM: trained and sampled with the noise scheduler
    inference: Literal["required", "optional", "no"]  # a generation needs it / loads it on first use
    chain: bool  # trained by `hoigen train all`
    reads: Literal["cache", "furniture"]  # trains on a feature cache (of clips) or furniture folders
    data: str  # "module:function" (spec, data, run_dir, device, train_config) -> StageData
    loss: str  # "module:function" (model, batch, scheduler, generator, step, train_config) -> terms

    @property
    def model_class(self) -> type:
        return _resolve(self.model)

    @property
    def config_class(self) -> type:
        return _resolve(self.config)

    @property
    def data_fn(self):
        return _resolve(self.data)

    @property
    def loss_fn(self):
        return _resolve(self.loss)


def _spec(name, module, cls, diffusion, inference, data, loss, chain=True, reads="cache") -> StageSpec:
    m, t = f"hoigen.models.{module}", "hoigen.train.stages"
    return StageSpec(
        name, f"{m}:{cls}", f"{m}:{cls.removesuffix('Denoiser')}Config", diffusion, inference, chain,
        reads, f"{t}:{data}", f"{t}:{loss}",
    )  # fmt: skip


SPECS = (
    _spec(
        "goalnet", "goalnet", "GoalNet", False, "optional", "goalnet_data", "goalnet_loss", reads="furniture"
    ),
    _spec("goalpose-vqvae", "part_vqvae", "PartVQVAE", False, "required", "goal_pose_data", "vqvae_loss"),
    _spec("goalpose-prior", "code_prior", "CodePrior", False, "required", "goal_code_data", "prior_loss"),
    _spec("milestone", "milestone", "MilestoneDenoiser", True, "required", "milestone_data", "denoiser_loss"),
    _spec(
        "milestone-pose",
        "milestone_pose",
        "MilestonePoseDenoiser",
        True,
        "required",
        "milestone_pose_data",
        "denoiser_loss",
    ),  # fmt: skip
    _spec(
        "trajectory", "trajectory", "TrajectoryDenoiser", True, "required", "trajectory_data", "denoiser_loss"
    ),
    _spec("motion", "motion", "MotionDenoiser", True, "required", "motion_data", "motion_loss"),
    # the evaluation's one-DDPM baseline: not part of the chain, loaded when an evaluation asks for it
    _spec(
        "single-stage",
        "single_stage",
        "SingleStageDenoiser",
        True,
        "optional",
        "single_stage_data",
        "denoiser_loss",
        chain=False,
    ),  # fmt: skip
)
REGISTRY = {s.name: s for s in SPECS}
STAGES = tuple(REGISTRY)  # every stage name, in dependency order


def spec(name: str) -> StageSpec:
    """The spec of stage ``name``; a ValueError naming the stages otherwise."""
    if name not in REGISTRY:
        raise ValueError(f"unknown stage {name!r}; choose from {', '.join(STAGES)}")
    return REGISTRY[name]


def by_model_class(class_name: str) -> StageSpec | None:
    """The spec whose model class is ``class_name`` (a checkpoint's ``model_class``), or None."""
    return next((s for s in SPECS if s.model.endswith(f":{class_name}")), None)
