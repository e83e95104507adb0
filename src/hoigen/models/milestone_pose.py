"""Milestone-pose DDPM (method_spec 2.5).

x0 (B, N, 264) = the pose at each milestone (N = 19 padded), mask (B, N) True for real milestones.
Conditions: start and goal pose tokens, and per milestone one fused token
INet(grid) + trajNet(state) + envNet(cyl). The embedded noisy pose is added to each milestone's fused
token; sequence = [2 pose tokens, N milestone tokens] + positions with a key-padding mask.

At inference the reference overwrites the first and last predicted poses with the given start and
goal poses; those live in z-score space while x0 is min-max normalised, so that overwrite belongs to
the pipeline, after de-normalisation, not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hoigen.data.features import FrameFeatures
from hoigen.data.stats import Stats
from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.blocks import (
    ConditionEncoder,
    DenoiserBase,
    DenoiserConfig,
    Memory,
    masked_l1,
    stack_tokens,
)

CONDITION_KEYS = ("start_pose", "goal_pose", "grid", "state", "cyl")


def milestone_pose_conditions(
    stats: Stats, start_pose: np.ndarray, goal_pose: np.ndarray, milestones: FrameFeatures
) -> dict[str, np.ndarray]:
    """The condition arrays of the milestone poses, z-scored, keyed by ``CONDITION_KEYS``.

    start_pose, goal_pose : (B, 264); ``milestones`` (B, N, ...) needs grid, state and cyl at every
    milestone. One builder for training (``hoigen.train.datasets``) and sampling
    (``hoigen.pipeline.engine.chain``).
    """
    values = (
        stats["pose"].z(start_pose),
        stats["pose"].z(goal_pose),
        stats["object_grid"].z(milestones.grid),
        stats["state"].z(milestones.state),
        stats["cylinder"].z(milestones.cyl),
    )
    return dict(zip(CONDITION_KEYS, values, strict=True))


@dataclass(frozen=True)
class MilestonePoseConfig(DenoiserConfig):
    """Milestone-pose DDPM: the shared backbone; poseNet has 3 blocks (2.5)."""

    pose_blocks: int = 3

    @property
    def x_dim(self) -> int:
        return self.pose_dim


class MilestonePoseDenoiser(DenoiserBase):
    """Denoiser of the milestone poses, x_t (B, N, 264) -> prediction (B, N, 264)."""

    def __init__(self, config: MilestonePoseConfig | None = None):
        super().__init__()
        self.config = c = config or MilestonePoseConfig()
        self.x_dim = c.x_dim
        d, p = c.d_model, c.dropout
        self.pose_enc = ConditionEncoder(c.pose_dim, d, c.pose_blocks, p)  # shared by start/goal [inferred]
        self.grid_enc = ConditionEncoder(c.grid_dim, d, 3, p)
        self.state_enc = ConditionEncoder(c.state_dim, d, 2, p)
        self.cyl_enc = ConditionEncoder(c.cyl_dim, d, 3, p)
        self.build_backbone(c)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        """{"pose": (B, 2, D) start/goal tokens, "fused": (B, N, D) per-milestone tokens}."""
        pose = stack_tokens(  # (B, 2, D)
            [self.pose_enc(cond["start_pose"]), self.pose_enc(cond["goal_pose"])]
        )
        fused = (  # (B, N, D)
            self.grid_enc(cond["grid"]) + self.state_enc(cond["state"]) + self.cyl_enc(cond["cyl"])
        )
        return {"pose": pose, "fused": fused}

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, N, 264), t (B,), mask (B, N) bool -> prediction (B, N, 264). `lengths` is unused."""
        B, N, _ = x_t.shape
        pose, fused = memory["pose"], memory["fused"]
        temb = self.time_embed(t)  # (B, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, N, D)
        seq = self.pos(torch.cat([pose, fused + x_emb], dim=1))  # (B, 2 + N, D)
        valid = None
        if mask is not None:
            head = torch.ones(B, pose.shape[1], dtype=torch.bool, device=x_t.device)
            valid = torch.cat([head, mask.bool()], dim=1)  # (B, 2 + N)
        h = self.transformer(seq, temb, valid)[:, pose.shape[1] :]  # (B, N, D)
        return self.head(x_emb, h, temb)  # (B, N, 264)

    def loss(
        self, batch: dict, scheduler: DiffusionScheduler, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """L1 on the pose over the real milestones.

        `batch` = {"x0": (B, 19, 264), "mask": (B, 19), "lengths": (B,), "cond": {...}} (contracts.md).
        """
        x0, mask = batch["x0"], batch["mask"]
        # 1. Encode once; 2. condition dropout; 3. noising + self-conditioning + prediction.
        memory = self.condition_dropout(self.encode_conditions(batch["cond"]), generator)
        pred, target = self.diffusion_prediction(x0, memory, scheduler, generator, mask=mask)
        # 4. L1 over real milestones.
        l1 = masked_l1(pred, target, mask)
        return {"loss": l1, "l1_pose": l1}
