"""The ``single-stage`` baseline: one transformer DDPM for a whole approach or leave (the paper's "MDM + C").

Instead of milestones -> trajectories -> milestone poses -> infilling, one denoiser generates every
frame from the start to the goal at once. Conditions are the milestone stage's 8 tokens (start and
goal pose, object grid and cylinder at start and goal, root and goal tokens) plus frame-wise ones:
every frame token gets the straight start->goal guide at its time fraction (the only per-frame
information known before the motion exists). Its length head is the milestone stage's: the number
of 60-frame milestones N, so a sequence spans 60 (N - 1) frames + 1.

Frames are grouped ``FRAMES_PER_TOKEN`` = 4 per token, so a 1080-frame approach is 271 tokens and
the model trains on two CPU cores [inferred: MDM runs one token per frame; the grouping trades a
little temporal resolution inside a token for 16x cheaper attention].

x0 (B, P, 4 * 278): per frame [root in the start frame (x, z, fx, fz) 4 | pose 264 | action weights
5 | contacts 5], all in [-1, 1]; mask (B, P) True for real tokens; lengths (B,) = N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hoigen.data.features import FrameFeatures
from hoigen.data.stats import Stats
from hoigen.geometry import planar
from hoigen.models.blocks import ConditionEncoder, Memory, masked_l1
from hoigen.models.milestone import MilestoneConfig, MilestoneDenoiser, milestone_conditions

FRAME_DIM = 4 + 264 + 5 + 5  # root in the start frame, pose, action weights, contacts
GUIDE_DIM = 5  # (time fraction, x, z, fx, fz) of the straight start -> goal guide
FRAMES_PER_TOKEN = 4


def single_stage_conditions(stats: Stats, start: FrameFeatures, goal: FrameFeatures) -> dict[str, np.ndarray]:
    """The milestone stage's 8 conditions plus the raw goal in the start frame "goal_in_start" (B, 4)."""
    cond = milestone_conditions(stats, start, goal)
    cond["goal_in_start"] = planar.relative_root(start.root, goal.root)
    return cond


@dataclass(frozen=True)
class SingleStageConfig(MilestoneConfig):
    @property
    def x_dim(self) -> int:
        return FRAME_DIM * FRAMES_PER_TOKEN


def straight_guide(goal_in_start: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Frame-wise guide of the tokens: goal (B, 4) in the start frame, mask (B, P) -> (B, P, 5).

    Token i of a sequence of n real tokens sits at fraction u = i / (n - 1); the guide is
    (u, u x_goal, u z_goal, lerp of the heading from +Z to the goal's). Padded tokens repeat the end.
    """
    n = mask.sum(1, keepdim=True).clamp_min(2).to(goal_in_start.dtype)  # (B, 1)
    i = torch.arange(mask.shape[1], device=mask.device, dtype=goal_in_start.dtype)[None]  # (1, P)
    u = (i / (n - 1)).clamp(max=1.0)[..., None]  # (B, P, 1)
    g = goal_in_start[:, None]  # (B, 1, 4)
    start_heading = torch.tensor([0.0, 1.0], device=g.device, dtype=g.dtype)
    heading = (1 - u) * start_heading + u * g[..., 2:4]  # (B, P, 2)
    return torch.cat([u, u * g[..., :2], heading], dim=-1)  # (B, P, 5)


class SingleStageDenoiser(MilestoneDenoiser):
    """Denoiser of a whole sequence, x_t (B, P, 1112) -> x0 (B, P, 1112), plus length logits (B, 20)."""

    def __init__(self, config: SingleStageConfig | None = None):
        super().__init__(config or SingleStageConfig())
        self.guide_enc = ConditionEncoder(GUIDE_DIM, self.config.d_model, 2, self.config.dropout)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        """The 8 milestone condition tokens (B, 8, D) and the raw goal in the start frame (B, 1, 4)."""
        memory = super().encode_conditions(cond)
        return {**memory, "goal_in_start": cond["goal_in_start"][:, None]}

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, P, 1112), t (B,), mask (B, P) bool (required), lengths (B,) = N -> (B, P, 1112)."""
        B, P, _ = x_t.shape
        cond = memory["cond"]  # (B, 8, D)
        guide = self.guide_enc(straight_guide(memory["goal_in_start"][:, 0], mask))  # (B, P, D)
        temb = self.time_embed(t)  # (B, D)
        len_tok = self.length_embed(self.length_table[lengths.long()])[:, None]  # (B, 1, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, P, D)
        seq = self.pos(torch.cat([len_tok, cond, x_emb + guide], dim=1))  # (B, 1 + 8 + P, D)
        head = torch.ones(B, 1 + cond.shape[1], dtype=torch.bool, device=x_t.device)
        h = self.transformer(seq, temb, torch.cat([head, mask.bool()], dim=1))[:, 1 + cond.shape[1] :]
        return self.head(x_emb, h, temb)  # (B, P, 1112)

    def loss(
        self, batch: dict, scheduler, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """L1 over the real tokens (root, pose and labels weighted 1 each) + length_loss_weight * CE(N).

        `batch` = {"x0": (B, P, 1112), "mask": (B, P), "lengths": (B,) N, "cond": {...}}.
        """
        pred, target, mask, ce = self.length_and_prediction(batch, scheduler, generator)
        B, P = mask.shape
        pred = pred.reshape(B, P * FRAMES_PER_TOKEN, FRAME_DIM)
        target = target.reshape(pred.shape)
        frame_mask = mask.repeat_interleave(FRAMES_PER_TOKEN, dim=1)  # (B, 4 P)
        l1_root = masked_l1(pred[..., :4], target[..., :4], frame_mask)
        l1_pose = masked_l1(pred[..., 4:268], target[..., 4:268], frame_mask)
        l1_labels = masked_l1(pred[..., 268:], target[..., 268:], frame_mask)
        total = l1_root + l1_pose + l1_labels + self.config.length_loss_weight * ce
        parts = {"l1_root": l1_root, "l1_pose": l1_pose, "l1_labels": l1_labels, "ce_length": ce}
        return {"loss": total, **parts}
