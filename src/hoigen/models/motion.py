"""Motion-infilling DDPM (method_spec 2.7).

x0 (B, T, 264) = poses of a 91-frame window (61 central frames + 15 context frames each side),
keyframes at window indices 15 and 75. Per frame, four condition encodings are concatenated
[INet(grid), envNet(cyl), trajNet(state), poseNet(keyframe pose)] (4 D) and projected to D; the
embedded noisy pose is added to these tokens. Sequence of T tokens + positions, no padding mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.blocks import (
    ConditionEncoder,
    DenoiserBase,
    DenoiserConfig,
    Memory,
    masked_l1,
)

NUM_FRAMES = 91
KEYFRAMES = (15, 75)
CONDITION_KEYS = ("grid", "cyl", "state", "keyframe_pose")


@dataclass(frozen=True)
class MotionConfig(DenoiserConfig):
    """Motion-infilling DDPM: the shared backbone."""

    num_frames: int = NUM_FRAMES
    pose_blocks: int = 3  # the spec does not say 2 or 3 for this stage [inferred]

    @property
    def x_dim(self) -> int:
        return self.pose_dim


class MotionDenoiser(DenoiserBase):
    """Denoiser of a pose window, x_t (B, T, 264) -> prediction (B, T, 264)."""

    def __init__(self, config: MotionConfig | None = None):
        super().__init__()
        self.config = c = config or MotionConfig()
        self.x_dim = c.x_dim
        d, p = c.d_model, c.dropout
        self.grid_enc = ConditionEncoder(c.grid_dim, d, 3, p)
        self.cyl_enc = ConditionEncoder(c.cyl_dim, d, 3, p)
        self.state_enc = ConditionEncoder(c.state_dim, d, 2, p)
        self.pose_enc = ConditionEncoder(c.pose_dim, d, c.pose_blocks, p)
        self.fuse = nn.Linear(4 * d, d)
        self.build_backbone(c)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        """Per-frame fused condition tokens {"fused": (B, T, D)}.

        `cond` holds windows, (B, T, D_c) each, or rows and an index into them: with "frames" (B, T)
        long, "grid" / "cyl" / "state" are rows (F, D_c) of distinct frames; with "keyframe_rows"
        (B, T) long, "keyframe_pose" holds rows (R, 264) (e.g. one zero row and the keyframes). Each
        row is then encoded once however many window frames share it; the encoders act on every
        frame alone, so both forms give the same tokens. Instead of "grid" (F, 2048), the factors of
        its z-scores may be given: "grid_basis" (F, 20), "grid_matrix" (20, 2048) and "grid_offset"
        (2048,) (``hoigen.geometry.sensors.object_grid_factors``): the 2048-d grids are never formed.
        """
        if "grid" in cond:
            grid = self.grid_enc(cond["grid"])
        else:  # the grid as a product, z(grid) = grid_basis @ grid_matrix + grid_offset (sensors)
            grid = self.grid_enc.forward_factored(
                cond["grid_basis"], cond["grid_matrix"], cond["grid_offset"]
            )
        scene = [grid, self.cyl_enc(cond["cyl"]), self.state_enc(cond["state"])]
        if "frames" in cond:
            scene = [e[cond["frames"]] for e in scene]  # (F, D) -> (B, T, D)
        pose = self.pose_enc(cond["keyframe_pose"])
        if "keyframe_rows" in cond:
            pose = pose[cond["keyframe_rows"]]  # (R, D) -> (B, T, D)
        return {"fused": self.fuse(torch.cat(scene + [pose], dim=-1))}  # (B, T, 4D) -> (B, T, D)

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, T, 264), t (B,) -> prediction (B, T, 264); `mask` / `lengths` are unused."""
        temb = self.time_embed(t)  # (B, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, T, D)
        h = self.transformer(self.pos(memory["fused"] + x_emb), temb)  # (B, T, D)
        return self.head(x_emb, h, temb)  # (B, T, 264)

    def loss(
        self, batch: dict, scheduler: DiffusionScheduler, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """L1 on all frames. `batch` = {"x0": (B, 91, 264), "cond": {...}} (contracts.md)."""
        x0 = batch["x0"]
        # 1. Encode once; 2. condition dropout; 3. noising + self-conditioning + prediction.
        memory = self.condition_dropout(self.encode_conditions(batch["cond"]), generator)
        pred, target = self.diffusion_prediction(x0, memory, scheduler, generator)
        # 4. L1 on all 91 frames.
        l1 = masked_l1(pred, target)
        return {"loss": l1, "l1_pose": l1}
