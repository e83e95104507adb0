"""Milestone-point DDPM with its length head (method_spec 2.4).

x0 (B, N, 134) = [traj 12 | state 122] per milestone, N = N_MAX = 19 padded, mask (B, N) True for
real milestones, lengths (B,) = number of real milestones (the length class, 20 classes).

Sequence = [length embedding, 8 condition tokens, N milestone tokens] + positions, with a key-padding
mask on the milestones. The length head runs a learned length token + the 8 condition tokens through
the same transformer with a zero time input and no condition dropout.

Deliberate difference from the reference (method_spec 6, item 4): the cross-entropy target is always
the ground-truth length; the optional random replacement of lengths (`length_replace_prob`) only
changes the length embedding fed to the denoiser.

Length-loss weight: 1e-2 by default instead of the reference's 1e-4. Measured on synthetic data
(tiny config, Adam 1e-3, batch 32, N = 4 or 12 decided by one condition feature, joint L1 + w CE):
with w = 1e-4 the head only learns the marginal of N (accuracy 0.48-0.51, CE 0.70 = ln 2 after 600
steps): the head's own parameters learn whatever the weight, since Adam normalises their gradient
scale, but the shared encoders barely feel the CE. With w = 1e-2 it reads the conditions (accuracy
0.96 at 300 steps, 0.99 at 400) and the diffusion L1 is unchanged (0.731 vs 0.730).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from hoigen.data.features import FrameFeatures, goal_token, root_token
from hoigen.data.stats import Stats
from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.blocks import (
    ConditionEncoder,
    DenoiserBase,
    DenoiserConfig,
    Memory,
    masked_l1,
    sinusoid_table,
    stack_tokens,
)

N_MAX = 19
NUM_LENGTH_CLASSES = 20
CONDITION_KEYS = (
    "start_pose",
    "goal_pose",
    "grid_start",
    "grid_goal",
    "cyl_start",
    "cyl_goal",
    "root_token",
    "goal_token",
)


def milestone_conditions(stats: Stats, start: FrameFeatures, goal: FrameFeatures) -> dict[str, np.ndarray]:
    """The 8 condition arrays of start -> goal legs, z-scored, keyed by ``CONDITION_KEYS``.

    ``start`` and ``goal`` (B, ...) need root, pose, action, grid and cyl. One builder for training
    (``hoigen.train.datasets``, features from the cache) and sampling (``hoigen.pipeline.engine.chain``,
    features sensed around the generated roots); the single-stage baseline uses it too.
    """
    values = (
        stats["pose"].z(start.pose),
        stats["pose"].z(goal.pose),
        stats["object_grid"].z(start.grid),
        stats["object_grid"].z(goal.grid),
        stats["cylinder"].z(start.cyl),
        stats["cylinder"].z(goal.cyl),
        stats["token"].z(root_token(start.root, goal.root, start.action)),
        stats["token"].z(goal_token(start.root, goal.root, goal.action)),
    )
    return dict(zip(CONDITION_KEYS, values, strict=True))


@dataclass(frozen=True)
class MilestoneConfig(DenoiserConfig):
    """Milestone DDPM: the shared backbone plus the length head."""

    num_length_classes: int = NUM_LENGTH_CLASSES
    min_length: int = 3  # classes below this are masked when sampling N (N >= 3)
    length_loss_weight: float = 1e-2  # reference 1e-4 (see the module docstring)
    length_replace_prob: float = 0.1  # training: feed a sampled N to the denoiser (target stays GT)
    pose_blocks: int = 2  # poseNet 264 -> 256 -> 256, its second block without LayerNorm

    @property
    def x_dim(self) -> int:
        return self.traj_dim + self.state_dim


def sample_lengths(
    logits: torch.Tensor,
    generator: torch.Generator | None = None,
    min_length: int = 3,
    allowed: torch.Tensor | None = None,
) -> torch.Tensor:
    """Draw N from softmax(logits) with the classes < `min_length` masked: (B, C) -> (B,) long.

    ``allowed`` (B, C) bool restricts each row further (the head's probabilities renormalised over
    the allowed classes); a row allowing none keeps the unrestricted choice.
    """
    logits = logits.clone()
    logits[:, :min_length] = float("-inf")
    if allowed is not None:
        allowed = allowed & torch.isfinite(logits)
        keep = allowed.any(1, keepdim=True)  # (B, 1)
        logits = torch.where(allowed | ~keep, logits, torch.full_like(logits, float("-inf")))
    probs = torch.softmax(logits.float(), dim=-1)  # (B, C)
    return torch.multinomial(probs, 1, generator=generator)[:, 0]


def lengths_to_mask(lengths: torch.Tensor, n: int) -> torch.Tensor:
    """(B,) long -> (B, n) bool, True for the first `lengths` positions."""
    return torch.arange(n, device=lengths.device)[None] < lengths[:, None]  # (B, n)


class MilestoneDenoiser(DenoiserBase):
    """Denoiser of the milestone set, x_t (B, N, 134) -> x0 (B, N, 134), plus length logits (B, 20)."""

    def __init__(self, config: MilestoneConfig | None = None):
        super().__init__()
        self.config = c = config or MilestoneConfig()
        self.x_dim = c.x_dim
        d, p = c.d_model, c.dropout
        # Condition encoders (2.4): one per modality, shared by the start and goal tokens [inferred].
        self.pose_enc = ConditionEncoder(c.pose_dim, d, c.pose_blocks, p, last_norm=False)
        self.grid_enc = ConditionEncoder(c.grid_dim, d, 3, p)
        self.cyl_enc = ConditionEncoder(c.cyl_dim, d, 3, p)
        self.token_enc = ConditionEncoder(c.token_dim, d, 2, p)
        # Length embedding (sinusoid of N -> Linear) and the learned length-head token.
        self.register_buffer("length_table", sinusoid_table(c.num_length_classes, d), persistent=False)
        self.length_embed = nn.Linear(d, d)
        self.length_token = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.length_out = nn.Linear(d, c.num_length_classes)
        # Backbone.
        self.build_backbone(c)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        """The 8 condition tokens (2.4 order): {"cond": (B, 8, D)}."""
        tokens = [
            self.pose_enc(cond["start_pose"]),
            self.pose_enc(cond["goal_pose"]),
            self.grid_enc(cond["grid_start"]),
            self.grid_enc(cond["grid_goal"]),
            self.cyl_enc(cond["cyl_start"]),
            self.cyl_enc(cond["cyl_goal"]),
            self.token_enc(cond["root_token"]),
            self.token_enc(cond["goal_token"]),
        ]
        return {"cond": stack_tokens(tokens)}  # (B, 8, D)

    def length_logits(self, memory: Memory) -> torch.Tensor:
        """Length head: [length token, 8 condition tokens] through the transformer -> (B, 20) logits."""
        cond = memory["cond"]
        B = cond.shape[0]
        seq = torch.cat([self.length_token.expand(B, -1, -1), cond], dim=1)  # (B, 9, D)
        temb = cond.new_zeros(B, cond.shape[-1])  # the head is timestep-free ("zero memory")
        h = self.transformer(self.pos(seq), temb)  # (B, 9, D)
        return self.length_out(h[:, 0])  # (B, 20)

    def sample_lengths(
        self, memory: Memory, generator: torch.Generator | None = None, allowed: torch.Tensor | None = None
    ) -> torch.Tensor:
        """N ~ softmax(length logits), classes < min_length (and outside ``allowed``) masked: (B,) long."""
        return sample_lengths(self.length_logits(memory), generator, self.config.min_length, allowed)

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        """x_t (B, N, 134), t (B,), mask (B, N) bool, lengths (B,) -> prediction (B, N, 134)."""
        B, N, _ = x_t.shape
        cond = memory["cond"]  # (B, 8, D)
        if lengths is None:
            lengths = mask.sum(1) if mask is not None else torch.full((B,), N, device=x_t.device)
        temb = self.time_embed(t)  # (B, D)
        len_tok = self.length_embed(self.length_table[lengths.long()])[:, None]  # (B, 1, D)
        x_emb = self.x_embed(self.network_input(x_t, self_cond))  # (B, N, D)
        seq = self.pos(torch.cat([len_tok, cond, x_emb], dim=1))  # (B, 1 + 8 + N, D)
        valid = None
        if mask is not None:
            head = torch.ones(B, 1 + cond.shape[1], dtype=torch.bool, device=x_t.device)
            valid = torch.cat([head, mask.bool()], dim=1)  # (B, 1 + 8 + N)
        h = self.transformer(seq, temb, valid)[:, 1 + cond.shape[1] :]  # (B, N, D)
        return self.head(x_emb, h, temb)  # (B, N, 134)

    def forward(self, x_t, t, cond, self_cond=None, mask=None, lengths=None):
        """Returns (prediction (B, N, 134), length logits (B, 20))."""
        memory = self.encode_conditions(cond)
        pred = self.denoise(x_t, t, memory, self_cond, mask=mask, lengths=lengths)
        return pred, self.length_logits(memory)

    def length_and_prediction(
        self, batch: dict, scheduler: DiffusionScheduler, generator: torch.Generator | None = None
    ):
        """The shared training pass: (prediction, target, mask, length CE) of a padded batch.

        `batch` = {"x0": (B, N, D_x), "mask": (B, N), "lengths": (B,), "cond": {...}} (contracts.md).
        """
        c = self.config
        x0, mask, lengths = batch["x0"], batch["mask"], batch["lengths"].long()
        # 1. Encode the conditions once; the length head sees them without condition dropout.
        memory = self.encode_conditions(batch["cond"])
        logits = self.length_logits(memory)  # (B, 20)
        ce = F.cross_entropy(logits, lengths)  # target: the ground truth, always
        # 2. Optionally feed a sampled N to the denoiser's length embedding (not to the CE target).
        lengths_in = lengths
        if self.training and c.length_replace_prob > 0:
            u = torch.rand(lengths.shape, device=lengths.device, generator=generator)
            drawn = sample_lengths(logits.detach(), generator, c.min_length)
            lengths_in = torch.where(u < c.length_replace_prob, drawn, lengths)
        # 3. Condition dropout, noising, self-conditioning, prediction (blocks.DenoiserBase).
        memory = self.condition_dropout(memory, generator)
        pred, target = self.diffusion_prediction(
            x0, memory, scheduler, generator, mask=mask, lengths=lengths_in
        )
        return pred, target, mask, ce

    def loss(
        self, batch: dict, scheduler: DiffusionScheduler, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """Training loss: L1 traj + L1 state over real milestones + length_loss_weight * CE(N)."""
        pred, target, mask, ce = self.length_and_prediction(batch, scheduler, generator)
        # L1 over the real milestones, traj and state parts weighted 1 each (2.4).
        k = self.config.traj_dim
        l1_traj = masked_l1(pred[..., :k], target[..., :k], mask)
        l1_state = masked_l1(pred[..., k:], target[..., k:], mask)
        total = l1_traj + l1_state + self.config.length_loss_weight * ce
        return {"loss": total, "l1_traj": l1_traj, "l1_state": l1_state, "ce_length": ce}
