"""Motion-infilling DDPM (method_spec 2.7).

x0 (B, T, 264) = poses of a 91-frame window (61 central frames + 15 context frames each side),
keyframes at window indices 15 and 75. Per frame, four condition encodings are concatenated
[INet(grid), envNet(cyl), trajNet(state), poseNet(keyframe pose)] (4 D) and projected to D; the
embedded noisy pose is added to these tokens. Sequence of T tokens + positions, no padding mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from hoigen.data.features import FrameFeatures
from hoigen.data.stats import Stats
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
# the feet in the pose features (per joint 12 dims: position, forward, up, velocity): left ankle and
# toe, right ankle and toe; each side's contact label is its ankle's (data.features.geometric_contacts)
FOOT_SIDES = ((3, 4), (7, 8))
FOOT_DIMS = np.array([12 * j + d for side in FOOT_SIDES for j in side for d in range(12)])  # (48,)
# (2, 6): per side the velocity dims of its ankle and toe
FOOT_VELOCITY_DIMS = np.array([[12 * j + d for j in side for d in range(9, 12)] for side in FOOT_SIDES])
CONDITION_KEYS = ("cyl", "state", "frames", "keyframe_pose", "keyframe_rows")  # + the grid (rows or factors)


def motion_conditions(
    stats: Stats,
    rows: FrameFeatures,
    frames: np.ndarray,
    key_poses: np.ndarray,
    key_rows: np.ndarray,
    grid_factors: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Conditions of S motion windows as per-frame rows and indices into them (``encode_conditions``).

    rows : features (F, ...) of the frames the windows read: cyl, state and grid, or instead of the
        grid its factors ``grid_factors`` = (basis (F, 20), cells (20, 2048)), grid = basis @ cells
        (``hoigen.geometry.sensors.object_grid_factors``; the 2048-d grids are then never formed).
    frames : (S, 91) long, the row of each window frame.
    key_poses : (R, 264) raw keyframe poses; key_rows : (S, 91) long, 1 + r at a frame whose keyframe
        is ``key_poses[r]``, 0 elsewhere (row 0 of the keyframe rows is the zero pose of a frame
        without one, as in training).
    One builder for training (``hoigen.train.datasets``) and sampling (``hoigen.pipeline.engine.chain``).
    """
    key_z = np.concatenate([np.zeros((1, key_poses.shape[-1])), stats["pose"].z(key_poses)])  # (1 + R, 264)
    values = (stats["cylinder"].z(rows.cyl), stats["state"].z(rows.state), frames, key_z, key_rows)
    cond = dict(zip(CONDITION_KEYS, values, strict=True))
    g = stats["object_grid"]
    if grid_factors is None:
        cond["grid"] = g.z(rows.grid)
    else:  # z(grid) = basis @ (cells / std) - mean / std
        basis, cells = grid_factors
        cond.update(grid_basis=basis, grid_matrix=cells / g.std, grid_offset=-g.mean / g.std)
    return cond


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
        """Per-frame fused condition tokens {"fused": (S, T, D)} from rows and indices (see the builder).

        "grid" / "cyl" / "state" are rows (F, D_c) of distinct frames and "frames" (S, T) long indexes
        them; "keyframe_pose" holds rows (R, 264) indexed by "keyframe_rows" (S, T). Each row is
        encoded once however many window frames share it (the encoders act on every frame alone).
        Instead of "grid" (F, 2048), the factors of its z-scores may be given: "grid_basis" (F, 20),
        "grid_matrix" (20, 2048) and "grid_offset" (2048,).
        """
        if "grid" in cond:
            grid = self.grid_enc(cond["grid"])
        else:  # the grid as a product, z(grid) = grid_basis @ grid_matrix + grid_offset (sensors)
            grid = self.grid_enc.forward_factored(
                cond["grid_basis"], cond["grid_matrix"], cond["grid_offset"]
            )
        rows = (grid, self.cyl_enc(cond["cyl"]), self.state_enc(cond["state"]))  # (F, D) each
        scene = [e[cond["frames"]] for e in rows]  # (S, T, D) each
        pose = self.pose_enc(cond["keyframe_pose"])[cond["keyframe_rows"]]  # (R, D) -> (S, T, D)
        return {"fused": self.fuse(torch.cat(scene + [pose], dim=-1))}  # (S, T, 4D) -> (S, T, D)

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, T, 264), t (B,) -> prediction (B, T, 264); `mask` / `lengths` are unused."""
        temb = self.time_embed(t)  # (B, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, T, D)
        h = self.transformer(self.pos(memory["fused"] + x_emb), temb)  # (B, T, D)
        return self.head(x_emb, h, temb)  # (B, T, 264)

    def loss(
        self,
        batch: dict,
        scheduler: DiffusionScheduler,
        generator: torch.Generator | None = None,
        foot_weight: float = 0.0,
        contact_weight: float = 0.0,
    ) -> dict[str, torch.Tensor]:
        """L1 on all frames, plus the feet's terms where their weights are set.

        `batch` = {"x0": (B, 91, 264), "cond": {...}, "foot_contact": (B, 91, 2) left / right ankle
        labels in {0, 1}} (contracts.md). ``foot_weight`` adds the L1 of the 4 foot joints' 48 dims (they
        are 18 % of the pose but carry the steps); ``contact_weight`` adds the L1 of a side's ankle and
        toe velocities on the frames where that side's contact label is on (a planted foot stands
        still, the data's target there is ~0 m/s): the foot-contact loss of MDM on our features.
        """
        x0 = batch["x0"]
        # 1. Encode once; 2. condition dropout; 3. noising + self-conditioning + prediction.
        memory = self.condition_dropout(self.encode_conditions(batch["cond"]), generator)
        pred, target = self.diffusion_prediction(x0, memory, scheduler, generator)
        # 4. L1 on all 91 frames, and the feet's terms.
        l1 = masked_l1(pred, target)
        out = {"l1_pose": l1}
        total = l1
        diff = (pred - target).abs()  # (B, 91, 264)
        if foot_weight > 0:
            out["l1_feet"] = diff[..., FOOT_DIMS].mean()
            total = total + foot_weight * out["l1_feet"]
        if contact_weight > 0:
            planted = batch["foot_contact"].to(diff.dtype)  # (B, 91, 2)
            vel = diff[..., FOOT_VELOCITY_DIMS].mean(-1)  # (B, 91, 2, 6) -> (B, 91, 2)
            out["l1_planted"] = (vel * planted).sum() / planted.sum().clamp_min(1.0)
            total = total + contact_weight * out["l1_planted"]
        return {"loss": total, **out}
