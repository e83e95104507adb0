"""Trajectory-completion DDPM (method_spec 2.6).

x0 (B, T, 134) = [traj 12 | state 122] per frame of a 61-frame segment between two milestones.
Conditions: 8 tokens, in order start state, end state (one shared state encoder), grid at the first
and last frame, root token, goal token, cylinder at the first and last frame. Sequence =
[8 conditions, T frame tokens] + positions; no length head and no padding mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hoigen.data.features import FrameFeatures, goal_token, root_token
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

NUM_FRAMES = 61
CONDITION_KEYS = (
    "start_state",
    "end_state",
    "grid_start",
    "grid_end",
    "root_token",
    "goal_token",
    "cyl_start",
    "cyl_end",
)


def trajectory_conditions(stats: Stats, start: FrameFeatures, end: FrameFeatures) -> dict[str, np.ndarray]:
    """The 8 condition arrays of segments between two milestones, z-scored, keyed by ``CONDITION_KEYS``.

    ``start`` and ``end`` (S, ...) need root, state, action, grid and cyl. One builder for training
    (``hoigen.train.datasets``) and sampling (``hoigen.pipeline.engine.chain``).
    """
    values = (
        stats["state"].z(start.state),
        stats["state"].z(end.state),
        stats["object_grid"].z(start.grid),
        stats["object_grid"].z(end.grid),
        stats["token"].z(root_token(start.root, end.root, start.action)),
        stats["token"].z(goal_token(start.root, end.root, end.action)),
        stats["cylinder"].z(start.cyl),
        stats["cylinder"].z(end.cyl),
    )
    return dict(zip(CONDITION_KEYS, values, strict=True))


@dataclass(frozen=True)
class TrajectoryConfig(DenoiserConfig):
    """Trajectory-completion DDPM: the shared backbone."""

    num_frames: int = NUM_FRAMES

    @property
    def x_dim(self) -> int:
        return self.traj_dim + self.state_dim


class TrajectoryDenoiser(DenoiserBase):
    """Denoiser of a trajectory segment, x_t (B, T, 134) -> prediction (B, T, 134)."""

    def __init__(self, config: TrajectoryConfig | None = None):
        super().__init__()
        self.config = c = config or TrajectoryConfig()
        self.x_dim = c.x_dim
        d, p = c.d_model, c.dropout
        self.state_enc = ConditionEncoder(c.state_dim, d, 2, p)
        self.grid_enc = ConditionEncoder(c.grid_dim, d, 3, p)
        self.token_enc = ConditionEncoder(c.token_dim, d, 2, p)
        self.cyl_enc = ConditionEncoder(c.cyl_dim, d, 3, p)
        self.build_backbone(c)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        """The 8 condition tokens (2.6 order): {"cond": (B, 8, D)}."""
        tokens = [
            self.state_enc(cond["start_state"]),
            self.state_enc(cond["end_state"]),
            self.grid_enc(cond["grid_start"]),
            self.grid_enc(cond["grid_end"]),
            self.token_enc(cond["root_token"]),
            self.token_enc(cond["goal_token"]),
            self.cyl_enc(cond["cyl_start"]),
            self.cyl_enc(cond["cyl_end"]),
        ]
        return {"cond": stack_tokens(tokens)}  # (B, 8, D)

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, T, 134), t (B,) -> prediction (B, T, 134); `mask` / `lengths` are unused."""
        cond = memory["cond"]  # (B, 8, D)
        temb = self.time_embed(t)  # (B, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, T, D)
        seq = self.pos(torch.cat([cond, x_emb], dim=1))  # (B, 8 + T, D)
        h = self.transformer(seq, temb)[:, cond.shape[1] :]  # (B, T, D)
        return self.head(x_emb, h, temb)  # (B, T, 134)

    def loss(
        self, batch: dict, scheduler: DiffusionScheduler, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """L1 traj + L1 state over all frames. `batch` = {"x0": (B, 61, 134), "cond": {...}}."""
        c = self.config
        x0 = batch["x0"]
        # 1. Encode once; 2. condition dropout; 3. noising + self-conditioning + prediction.
        memory = self.condition_dropout(self.encode_conditions(batch["cond"]), generator)
        pred, target = self.diffusion_prediction(x0, memory, scheduler, generator)
        # 4. L1, traj and state parts weighted 1 each.
        k = c.traj_dim
        l1_traj = masked_l1(pred[..., :k], target[..., :k])
        l1_state = masked_l1(pred[..., k:], target[..., k:])
        return {"loss": l1_traj + l1_state, "l1_traj": l1_traj, "l1_state": l1_state}
