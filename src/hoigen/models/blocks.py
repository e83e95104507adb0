"""Building blocks of the shared transformer-DDPM backbone (method_spec 2.0).

Shapes: B batch, S tokens in the transformer sequence, N milestones / T frames of the diffused
sequence, D features (d_model unless stated). Boolean masks are True where a token is real.

Items marked [inferred] are choices where the spec leaves the detail open.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn


@dataclass(frozen=True)
class DenoiserConfig:
    """Backbone sizes shared by the four stage denoisers; defaults are the paper's (method_spec 2.0)."""

    d_model: int = 256
    num_layers: int = 4
    num_heads: int = 4
    ffn_dim: int = 1024
    dropout: float = 0.1
    cond_drop: float = 0.1  # fraction of training samples whose condition tokens are all zeroed
    self_condition: bool = True  # network input is [x_t, x0_estimate] (width 2 D_x)
    self_cond_prob: float = 0.5  # probability of the no-grad self-conditioning pass in training
    max_len: int = 5000  # sinusoid table length (timesteps and positions)
    pose_dim: int = 264
    state_dim: int = 122
    traj_dim: int = 12
    grid_dim: int = 2048
    cyl_dim: int = 315
    token_dim: int = 9

    def __post_init__(self):
        if self.d_model % self.num_heads:
            raise ValueError(f"d_model {self.d_model} is not divisible by num_heads {self.num_heads}")

    @classmethod
    def tiny(cls, **overrides):
        """A test-sized preset (d 64, 2 layers, 4 heads, FFN 128) keeping the feature dims."""
        base = dict(d_model=64, num_layers=2, num_heads=4, ffn_dim=128)
        return cls(**{**base, **overrides})

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ----------------------------------------------------------------------------- MLPs
class MLPBlock(nn.Module):
    """Linear -> LayerNorm -> SiLU -> Dropout; the norm and the activation can be left out."""

    def __init__(self, d_in: int, d_out: int, dropout: float = 0.1, norm: bool = True, act: bool = True):
        super().__init__()
        self.linear = nn.Linear(d_in, d_out)
        self.norm = nn.LayerNorm(d_out) if norm else nn.Identity()
        self.act = nn.SiLU() if act else nn.Identity()
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.after_linear(self.linear(x))

    def after_linear(self, h: torch.Tensor) -> torch.Tensor:
        return self.drop(self.act(self.norm(h)))


class ConditionEncoder(nn.Sequential):
    """`n_blocks` MLP blocks d_in -> D -> ... -> D (2.0 table: I and O 3 blocks, tokens/state 2)."""

    def __init__(self, d_in: int, d_model: int, n_blocks: int, dropout: float, last_norm: bool = True):
        dims = [d_in] + [d_model] * n_blocks
        blocks = [
            MLPBlock(a, b, dropout, norm=last_norm or i < n_blocks - 1)
            for i, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True))
        ]
        super().__init__(*blocks)

    def forward_factored(
        self, basis: torch.Tensor, matrix: torch.Tensor, offset: torch.Tensor
    ) -> torch.Tensor:
        """The encoding of x = basis @ matrix + offset without forming x: basis (..., R), matrix
        (R, d_in), offset (d_in,) -> (..., D). x is affine in `basis`, so the first linear layer
        folds into one of R inputs: W x + b = basis @ (matrix W^T) + (offset W^T + b)."""
        first = self[0]
        w = first.linear.weight  # (D, d_in)
        h = torch.addmm(offset @ w.T + first.linear.bias, basis.reshape(-1, basis.shape[-1]), matrix @ w.T)
        h = first.after_linear(h.reshape(basis.shape[:-1] + (w.shape[0],)))
        for block in list(self)[1:]:
            h = block(h)
        return h


# ------------------------------------------------------------------ sinusoids
def sinusoid_table(n: int, d: int) -> torch.Tensor:
    """(n, d) table: sin at even, cos at odd features, wavelengths 2 pi .. 10000 * 2 pi; a copy of
    the one made for (n, d) first: loading the chain builds nine 5000-row tables, of four shapes."""
    return _sinusoids(n, d).clone()


@functools.cache
def _sinusoids(n: int, d: int) -> torch.Tensor:
    pos = torch.arange(n, dtype=torch.float32)[:, None]  # (n, 1)
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))  # (d/2,)
    table = torch.zeros(n, d)
    table[:, 0::2] = torch.sin(pos * div)
    table[:, 1::2] = torch.cos(pos * div[: d // 2])
    return table


class PositionalEncoding(nn.Module):
    """Adds the sinusoid table to a (B, S, D) sequence, then dropout."""

    def __init__(self, d_model: int, dropout: float = 0.1, max_len: int = 5000):
        super().__init__()
        self.register_buffer("table", sinusoid_table(max_len, d_model), persistent=False)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.drop(x + self.table[None, : x.shape[1]])  # (B, S, D)


class TimestepEmbedding(nn.Module):
    """Sinusoid table indexed at t -> Linear -> LayerNorm -> SiLU -> Linear: (B,) long -> (B, D)."""

    def __init__(self, d_model: int, max_len: int = 5000):
        super().__init__()
        self.register_buffer("table", sinusoid_table(max_len, d_model), persistent=False)
        self.mlp = nn.Sequential(
            nn.Linear(d_model, d_model), nn.LayerNorm(d_model), nn.SiLU(), nn.Linear(d_model, d_model)
        )

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.table[t.long()])  # (B, D)


# ---------------------------------------------------------------- transformer
class SelfAttention(nn.Module):
    """Multi-head self-attention with an optional key-padding mask."""

    def __init__(self, d_model: int, num_heads: int, dropout: float):
        super().__init__()
        self.num_heads, self.dropout = num_heads, dropout
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.proj = nn.Linear(d_model, d_model)

    def forward(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        q, k, v = rearrange(self.qkv(x), "b s (three h d) -> three b h s d", three=3, h=self.num_heads)
        attn_mask = None if valid is None else valid[:, None, None, :]  # (B, 1, 1, S) True = attend
        y = F.scaled_dot_product_attention(  # (B, h, S, D/h)
            q, k, v, attn_mask=attn_mask, dropout_p=self.dropout if self.training else 0.0
        )
        return self.proj(rearrange(y, "b h s d -> b s (h d)"))  # (B, S, D)


class TransformerLayer(nn.Module):
    """Post-LN layer: self-attention, then + Linear(time embedding) on every token, then ELU FFN.

    Each of the three sub-layers is residual + dropout + LayerNorm, the layout of a post-LN decoder
    layer whose cross-attention is replaced by the time-embedding addition (2.0) [inferred].
    """

    def __init__(self, d_model: int, num_heads: int, ffn_dim: int, dropout: float):
        super().__init__()
        self.attn = SelfAttention(d_model, num_heads, dropout)
        self.time = nn.Linear(d_model, d_model)
        self.ffn = nn.Sequential(
            nn.Linear(d_model, ffn_dim), nn.ELU(), nn.Dropout(dropout), nn.Linear(ffn_dim, d_model)
        )
        self.norms = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(3))
        self.drops = nn.ModuleList(nn.Dropout(dropout) for _ in range(3))

    def forward(self, x: torch.Tensor, temb: torch.Tensor, valid: torch.Tensor | None = None):
        x = self.norms[0](x + self.drops[0](self.attn(x, valid)))  # (B, S, D)
        x = self.norms[1](x + self.drops[1](self.time(temb))[:, None])  # (B, S, D) + (B, 1, D)
        return self.norms[2](x + self.drops[2](self.ffn(x)))  # (B, S, D)


class Transformer(nn.Module):
    """A stack of `num_layers` TransformerLayers sharing one time embedding."""

    def __init__(self, config: DenoiserConfig):
        super().__init__()
        c = config
        self.layers = nn.ModuleList(
            TransformerLayer(c.d_model, c.num_heads, c.ffn_dim, c.dropout) for _ in range(c.num_layers)
        )

    def forward(self, x: torch.Tensor, temb: torch.Tensor, valid: torch.Tensor | None = None):
        for layer in self.layers:
            x = layer(x, temb, valid)  # (B, S, D)
        return x


class FiLMHead(nn.Module):
    """Output head of 2.0.

    1. h = [input embedding of x, transformer output] (2D);
    2. a = LayerNorm(Linear(h)), modulated a * (1 + scale) + shift with (scale, shift) from
       SiLU -> Linear(D -> 2D) of the time embedding [the "1 +" is inferred], plus Linear(h) residual;
    3. a final Linear to the target width.
    """

    def __init__(self, d_model: int, d_out: int):
        super().__init__()
        self.inner = nn.Linear(2 * d_model, d_model)
        self.norm = nn.LayerNorm(d_model)
        self.film = nn.Sequential(nn.SiLU(), nn.Linear(d_model, 2 * d_model))
        self.residual = nn.Linear(2 * d_model, d_model)
        self.out = nn.Linear(d_model, d_out)

    def forward(self, x_emb: torch.Tensor, y: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        h = torch.cat([x_emb, y], dim=-1)  # (B, N, 2D)
        scale, shift = self.film(temb)[:, None].chunk(2, dim=-1)  # (B, 1, D) each
        a = self.norm(self.inner(h)) * (1 + scale) + shift  # (B, N, D)
        return self.out(a + self.residual(h))  # (B, N, D_out)


# ------------------------------------------------------------ condition dropout
def condition_drop_mask(batch: int, p: float, device=None, generator: torch.Generator | None = None):
    """(B,) bool, True for the samples whose conditions are dropped (each with probability p)."""
    if p <= 0:
        return torch.zeros(batch, dtype=torch.bool, device=device)
    return torch.rand(batch, device=device, generator=generator) < p


def zero_samples(x: torch.Tensor, drop: torch.Tensor) -> torch.Tensor:
    """Zero every element of the samples where `drop` (B,) is True; x is (B, ...)."""
    keep = (~drop).to(x.dtype).reshape((-1,) + (1,) * (x.dim() - 1))  # (B, 1, ..., 1)
    return x * keep


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Mean |pred - target| over the valid (B, N) positions of (B, N, D) tensors (all if mask is None)."""
    diff = (pred - target).abs()
    if mask is None:
        return diff.mean()
    w = mask[..., None].to(diff.dtype)  # (B, N, 1)
    return (diff * w).sum() / (w.sum() * diff.shape[-1]).clamp_min(1.0)


# --------------------------------------------------------------- shared logic
Memory = dict[str, torch.Tensor]


class DenoiserBase(nn.Module):
    """Shared interface: `encode_conditions(cond) -> memory` once, `denoise(x_t, t, memory, ...)` per step.

    Every entry of a memory dict holds encoded condition tokens (B, S, D); zeroing them all is the
    condition dropout of training and the null condition of classifier-free guidance.
    """

    config: DenoiserConfig
    x_dim: int

    def build_backbone(self, c: DenoiserConfig) -> None:
        """The parts every stage shares: x embedding (2 D_x wide with self-conditioning), timestep
        embedding, positions, the transformer and the FiLM output head (2.0)."""
        d = c.d_model
        self.x_embed = nn.Linear(self.x_dim * (2 if c.self_condition else 1), d)
        self.time_embed = TimestepEmbedding(d, c.max_len)
        self.pos = PositionalEncoding(d, c.dropout, c.max_len)
        self.transformer = Transformer(c)
        self.head = FiLMHead(d, self.x_dim)

    def encode_conditions(self, cond: dict[str, torch.Tensor]) -> Memory:
        raise NotImplementedError

    def denoise(self, x_t, t, memory: Memory, self_cond=None, mask=None, lengths=None) -> torch.Tensor:
        raise NotImplementedError

    def forward(
        self,
        x_t: torch.Tensor,
        t: torch.Tensor,
        cond: dict[str, torch.Tensor],
        self_cond: torch.Tensor | None = None,
        mask: torch.Tensor | None = None,
        lengths: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Prediction (x0 or epsilon, per the scheduler it was trained with), (B, N, D_x)."""
        return self.denoise(x_t, t, self.encode_conditions(cond), self_cond, mask=mask, lengths=lengths)

    @staticmethod
    def drop_memory(memory: Memory, drop: torch.Tensor) -> Memory:
        """Zero all condition tokens of the samples where `drop` (B,) is True."""
        return {k: zero_samples(v, drop) for k, v in memory.items()}

    def condition_dropout(self, memory: Memory, generator: torch.Generator | None = None) -> Memory:
        """Training-time condition dropout (2.0): a random `cond_drop` fraction of samples."""
        if not self.training or self.config.cond_drop <= 0:
            return memory
        some = next(iter(memory.values()))
        drop = condition_drop_mask(some.shape[0], self.config.cond_drop, some.device, generator)
        return self.drop_memory(memory, drop)

    def network_input(self, x_t: torch.Tensor, self_cond: torch.Tensor | None) -> torch.Tensor:
        """[x_t, self-condition (zeros if none)] (B, N, 2 D_x), or x_t alone without self-conditioning."""
        if not self.config.self_condition:
            return x_t
        sc = torch.zeros_like(x_t) if self_cond is None else self_cond
        return torch.cat([x_t, sc], dim=-1)  # (B, N, 2 D_x)

    def diffusion_prediction(
        self,
        x0: torch.Tensor,
        memory: Memory,
        scheduler,
        generator=None,
        mask: torch.Tensor | None = None,
        lengths: torch.Tensor | None = None,
    ):
        """Training forward pass shared by the four stages; returns (prediction, regression target).

        1. t ~ U{0, .., T-1}, epsilon ~ N(0, I), x_t = add_noise(x0, epsilon, t) (Eq. 4 of DDPM),
           padded milestones zeroed as in sampling;
        2. self-conditioning: with probability `self_cond_prob` a first no-grad pass gives x0_hat,
           fed (detached) as the self-condition of the second pass (2.0);
        3. the prediction with gradients.
        """
        B, dev = x0.shape[0], x0.device
        keep = None if mask is None else mask[..., None].to(x0.dtype)  # (B, N, 1)
        # 1. Forward noising.
        t = scheduler.sample_timesteps(B, device=dev, generator=generator)
        noise = torch.randn(x0.shape, device=dev, dtype=x0.dtype, generator=generator)
        x_t = scheduler.add_noise(x0, noise, t)
        if keep is not None:
            x_t = x_t * keep
        # 2. Self-conditioning pass.
        self_cond = None
        if self.config.self_condition:
            u = torch.rand((), device=dev, generator=generator)
            if u < self.config.self_cond_prob:
                with torch.no_grad():
                    first = self.denoise(x_t, t, memory, None, mask=mask, lengths=lengths)
                    self_cond = scheduler.predict_x0(first, t, x_t).detach()
                    if keep is not None:
                        self_cond = self_cond * keep
        # 3. Prediction.
        pred = self.denoise(x_t, t, memory, self_cond, mask=mask, lengths=lengths)
        return pred, scheduler.training_target(x0, noise)


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def stack_tokens(tokens: Sequence[torch.Tensor]) -> torch.Tensor:
    """List of C (B, D) condition tokens -> (B, C, D)."""
    return torch.stack(list(tokens), dim=1)  # (B, C, D)
