"""GPT-style prior over the six part codes of the goal pose (method_spec.md section 2.3).

p(s | O_g, a_g): the goal cylinder O_g (315) and the goal action a_g (5) are two condition tokens;
the six part codes follow as tokens in the *prediction order* ``PREDICTION_ORDER`` (contact, body,
left leg, right leg, right hand, left hand). A post-LN transformer encoder with the mask below maps
the sequence to features; the logits of code k are read from the position before code k's token (the
action token predicts the contact code), with one linear head per part.

Sequence (T = 2 + 6, positions 0..7): [cyl, action, c_0, ..., c_5] (c_k in prediction order).
Attention mask (True = may attend): the two conditions see each other; code token at position p sees
positions 0..p. Everything outside this file exchanges codes in the VQ-VAE *decoder order*
``hoigen.models.part_vqvae.PART_NAMES``; ``to_prediction_order`` / ``to_decoder_order`` convert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from hoigen.models.part_vqvae import PART_NAMES

PREDICTION_ORDER: tuple[str, ...] = ("contact", "body", "left_leg", "right_leg", "right_hand", "left_hand")
_PRED_FROM_DEC = [PART_NAMES.index(p) for p in PREDICTION_ORDER]  # decoder column of each prediction slot
_DEC_FROM_PRED = [PREDICTION_ORDER.index(p) for p in PART_NAMES]  # prediction column of each decoder slot
N_COND = 2  # condition tokens: cylinder, action


def to_prediction_order(codes: torch.Tensor) -> torch.Tensor:
    """(..., 6) codes in decoder order -> (..., 6) in prediction order."""
    return codes[..., _PRED_FROM_DEC]


def to_decoder_order(codes: torch.Tensor) -> torch.Tensor:
    """(..., 6) codes in prediction order -> (..., 6) in decoder order."""
    return codes[..., _DEC_FROM_PRED]


def sinusoidal_positions(n: int, dim: int) -> torch.Tensor:
    """(n, dim) sin/cos position table of "Attention is all you need" section 3.5."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(n, dim)
    table[:, 0::2] = torch.sin(pos * freq)
    table[:, 1::2] = torch.cos(pos * freq[: dim // 2])
    return table


def prior_attention_mask(n_tokens: int) -> torch.Tensor:
    """(T, T) bool mask, True = query row may attend to key column: row i sees columns <= max(i, 1)."""
    i = torch.arange(n_tokens)
    return i[None, :] <= torch.clamp(i, min=N_COND - 1)[:, None]


class SelfAttention(nn.Module):
    """Multi-head self-attention with a boolean mask (``F.scaled_dot_product_attention``)."""

    def __init__(self, dim: int, n_heads: int, dropout: float):
        super().__init__()
        self.n_heads, self.dropout = n_heads, dropout
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        q, k, v = rearrange(self.qkv(x), "b t (three h e) -> three b h t e", three=3, h=self.n_heads)
        y = F.scaled_dot_product_attention(
            q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0
        )  # (B, H, T, E)
        return self.proj(rearrange(y, "b h t e -> b t (h e)"))  # (B, T, D)


class PostLNEncoderLayer(nn.Module):
    """x = LN(x + Drop(Attn(x))); x = LN(x + Drop(FFN(x))), FFN = Linear-ELU-Dropout-Linear."""

    def __init__(self, dim: int, n_heads: int, ffn_dim: int, dropout: float):
        super().__init__()
        self.attn = SelfAttention(dim, n_heads, dropout)
        self.ffn = nn.Sequential(
            nn.Linear(dim, ffn_dim), nn.ELU(), nn.Dropout(dropout), nn.Linear(ffn_dim, dim)
        )
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        x = self.norm1(x + self.drop(self.attn(x, mask)))  # (B, T, D)
        return self.norm2(x + self.drop(self.ffn(x)))


@dataclass(frozen=True)
class CodePriorConfig:
    """Sizes of the code prior; defaults are the reference's (``generator.yaml``)."""

    cyl_dim: int = 315
    action_dim: int = 5
    n_codes: int = 8  # K per part (must match the VQ-VAE)
    dim: int = 256
    n_layers: int = 4
    n_heads: int = 4
    ffn_dim: int = 1024
    dropout: float = 0.1

    def __post_init__(self):
        if self.dim % self.n_heads:
            raise ValueError(f"dim {self.dim} must be divisible by n_heads {self.n_heads}")


class CodePrior(nn.Module):
    """Autoregressive prior p(codes | cylinder, action) over the six part codes (method_spec.md 2.3)."""

    def __init__(self, config: CodePriorConfig = CodePriorConfig()):
        super().__init__()
        c = self.config = config
        self.cyl_token = nn.Sequential(
            nn.Linear(c.cyl_dim, c.dim),
            nn.ELU(),
            nn.Dropout(c.dropout),
            nn.Linear(c.dim, c.dim),
            nn.ELU(),
            nn.Dropout(c.dropout),
            nn.Linear(c.dim, c.dim),
        )
        self.action_token = nn.Linear(c.action_dim, c.dim)
        self.code_embed = nn.ModuleList(nn.Embedding(c.n_codes, c.dim) for _ in PREDICTION_ORDER)
        n_tokens = N_COND + len(PREDICTION_ORDER)
        self.register_buffer("pos", sinusoidal_positions(n_tokens, c.dim), persistent=False)  # (T, D)
        self.register_buffer("mask", prior_attention_mask(n_tokens), persistent=False)  # (T, T)
        self.emb_drop = nn.Dropout(c.dropout)
        self.layers = nn.ModuleList(
            PostLNEncoderLayer(c.dim, c.n_heads, c.ffn_dim, c.dropout) for _ in range(c.n_layers)
        )
        self.heads = nn.ModuleList(nn.Linear(c.dim, c.n_codes) for _ in PREDICTION_ORDER)

    def _features(
        self, cyl_goal: torch.Tensor, action: torch.Tensor, codes_pred: torch.Tensor
    ) -> torch.Tensor:
        """Transformer output (B, 2 + n, D) for conditions and the first n codes (B, n) (prediction order)."""
        tokens = [self.cyl_token(cyl_goal), self.action_token(action)]
        tokens += [emb(codes_pred[:, i]) for i, emb in enumerate(self.code_embed[: codes_pred.shape[1]])]
        x = torch.stack(tokens, dim=1)  # (B, T, D)
        t = x.shape[1]
        x = self.emb_drop(x + self.pos[:t])
        for layer in self.layers:
            x = layer(x, self.mask[:t, :t])  # (B, T, D)
        return x

    def logits_prediction_order(
        self, cyl_goal: torch.Tensor, action: torch.Tensor, codes_pred: torch.Tensor
    ) -> torch.Tensor:
        """Teacher-forced logits (B, 6, K) of the codes, both in prediction order.

        Code k's logits come from position N_COND - 1 + k, which sees the conditions and codes < k.
        """
        h = self._features(cyl_goal, action, codes_pred[:, :-1])  # (B, T-1, D), the last code is unused
        return torch.stack([head(h[:, N_COND - 1 + k]) for k, head in enumerate(self.heads)], dim=1)

    def forward(self, cyl_goal: torch.Tensor, action: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """Teacher-forced logits.

        Parameters
        ----------
        cyl_goal : (B, 315) float, z-scored goal cylinder.
        action : (B, 5) float, goal action weights.
        codes : (B, 6) long, in the VQ-VAE decoder order.

        Returns
        -------
        logits : (B, 6, K) float, in the decoder order.
        """
        logits = self.logits_prediction_order(cyl_goal, action, to_prediction_order(codes))
        return logits[:, _DEC_FROM_PRED]  # (B, 6, K) prediction -> decoder order

    def loss(self, cyl_goal: torch.Tensor, action: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """Sum over the six parts of the mean cross-entropy (weight 1 each, as the reference).

        ``codes`` (B, 6) long in the decoder order; returns a scalar."""
        logits = self.forward(cyl_goal, action, codes)  # (B, P, K)
        ce = F.cross_entropy(rearrange(logits, "b p k -> b k p"), codes, reduction="none")  # (B, P)
        return ce.mean(0).sum()

    @torch.no_grad()
    def sample(
        self,
        cyl_goal: torch.Tensor,
        action: torch.Tensor,
        temperature: float = 1.0,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Autoregressive multinomial sampling (6 steps). Call ``.eval()`` first to switch off dropout.

        Parameters
        ----------
        cyl_goal : (B, 315) float.  action : (B, 5) float.
        temperature : logits are divided by it (> 0).
        generator : torch.Generator for reproducible draws.

        Returns
        -------
        codes : (B, 6) long, in the VQ-VAE decoder order.
        """
        if temperature <= 0:
            raise ValueError(f"temperature must be > 0, got {temperature}")
        codes = torch.zeros(cyl_goal.shape[0], 0, dtype=torch.long, device=cyl_goal.device)  # (B, 0)
        for head in self.heads:  # code k is read at position N_COND - 1 + k, the last one so far
            h = self._features(cyl_goal, action, codes)[:, -1]  # (B, D)
            probs = F.softmax(head(h) / temperature, dim=-1)  # (B, K)
            nxt = torch.multinomial(probs, 1, generator=generator)  # (B, 1)
            codes = torch.cat([codes, nxt], dim=1)  # (B, k + 1)
        return to_decoder_order(codes)
