"""GoalNet: a conditional VAE from an object's grid to a pelvis goal on it (method_spec.md 1.11, 2.1).

SAMP's design (its ONNX blob and sizes are not public): the input is the 8x8x8 object grid (2048 =
512 cells x (centre 3, occupancy 1)) in the **object-centre frame** (origin at the centre of the voxel
collider bounds, right-handed, +Y up, metres before normalisation); the output is the 6-d goal = pelvis
position (3) + pelvis forward (3) in the same frame. Both are z-scored by the caller; this module sees
normalised tensors only.

    encoder   q(z | grid, goal) = N(mu, diag(exp(logvar)))
    prior     p(z) = N(0, I)
    decoder   goal_hat = f(grid, z)
    loss      sum_d (goal_hat - goal)_d^2  +  beta * KL(q || p)   (both per sample, mean over the batch)

The squared error is summed over the 6 goal dimensions (a unit-variance Gaussian likelihood up to a
factor 2), so ``beta`` weighs nats of latent information against squared error per goal, not per value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from einops import rearrange, repeat
from torch import nn

GRID_DIM = 2048
GOAL_DIM = 6


def _mlp(dims: list[int], dropout: float) -> nn.Sequential:
    """Linear layers with ELU + dropout between them; the last layer is linear."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(dims) - 2:
            layers += [nn.ELU(), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) per sample: (B, Z), (B, Z) -> (B,), always >= 0."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)


def goal_to_position_forward(
    goal6: torch.Tensor | np.ndarray,
) -> tuple[torch.Tensor, torch.Tensor] | tuple[np.ndarray, np.ndarray]:
    """Split a (de-normalised) goal into position and a unit horizontal forward.

    Parameters
    ----------
    goal6 : (..., 6) float tensor or array: pelvis position (3) + forward (3), object frame, +Y up.

    Returns
    -------
    position : (..., 3), same type as the input.
    forward : (..., 3) with y = 0 and unit length in xz; (0, 0, 1) where the xz part is ~0.
    """
    if isinstance(goal6, np.ndarray):
        pos, fwd = goal_to_position_forward(torch.from_numpy(goal6))
        return pos.numpy(), fwd.numpy()
    pos, f = goal6[..., :3], goal6[..., 3:6]
    fx, fz = f[..., 0], f[..., 2]
    norm = torch.sqrt(fx * fx + fz * fz)
    ok = norm > 1e-8
    safe = torch.where(ok, norm, torch.ones_like(norm))
    fx = torch.where(ok, fx / safe, torch.zeros_like(fx))
    fz = torch.where(ok, fz / safe, torch.ones_like(fz))
    return pos, torch.stack([fx, torch.zeros_like(fx), fz], dim=-1)  # (..., 3)


@dataclass(frozen=True)
class GoalNetConfig:
    """Sizes and loss weights of GoalNet (the reference's are unknown; SAMP's latent is 3-d)."""

    grid_dim: int = GRID_DIM
    goal_dim: int = GOAL_DIM
    hidden: int = 512  # width of the hidden layers of encoder and decoder
    n_hidden: int = 2  # hidden layers per MLP
    latent_dim: int = 3
    dropout: float = 0.0
    beta: float = 0.5  # KL weight after warm-up (0.5 kept a 2-mode toy goal bimodal; 0.1 over-used z)
    kl_warmup_steps: int = 0  # linear ramp of the KL weight from 0 to beta (0 = none)

    def __post_init__(self):
        if self.latent_dim < 1 or self.hidden < 1 or self.n_hidden < 1:
            raise ValueError(f"latent_dim, hidden and n_hidden must be >= 1, got {self}")
        if self.beta < 0 or self.kl_warmup_steps < 0:
            raise ValueError(f"beta and kl_warmup_steps must be >= 0, got {self}")

    def kl_weight(self, step: int) -> float:
        """KL weight at training step ``step`` (linear warm-up to ``beta``)."""
        if self.kl_warmup_steps == 0:
            return self.beta
        return self.beta * min(1.0, step / self.kl_warmup_steps)


class GoalNet(nn.Module):
    """Conditional VAE p(goal | object grid) (SAMP's GoalNet design)."""

    def __init__(self, config: GoalNetConfig = GoalNetConfig()):
        super().__init__()
        c = self.config = config
        hidden = [c.hidden] * c.n_hidden
        self.encoder = _mlp([c.grid_dim + c.goal_dim, *hidden, 2 * c.latent_dim], c.dropout)
        self.decoder = _mlp([c.grid_dim + c.latent_dim, *hidden, c.goal_dim], c.dropout)

    def encode(self, grid: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior q(z | grid, goal): grid (B, 2048), goal (B, 6) -> mu (B, Z), logvar (B, Z)."""
        h = self.encoder(torch.cat([grid, goal], dim=-1))  # (B, 2048 + 6) -> (B, 2Z)
        mu, logvar = h.chunk(2, dim=-1)
        return mu, logvar.clamp(-20.0, 10.0)

    def decode(self, grid: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Decoder: grid (B, 2048), z (B, Z) -> normalised goal (B, 6)."""
        return self.decoder(torch.cat([grid, z], dim=-1))  # (B, 2048 + Z) -> (B, 6)

    def forward(
        self,
        grid: torch.Tensor,
        goal: torch.Tensor,
        kl_weight: float | None = None,
        generator: torch.Generator | None = None,
    ) -> dict[str, torch.Tensor]:
        """Reconstruct ``goal`` through the posterior (reparameterised) and compute the loss.

        Parameters
        ----------
        grid : (B, 2048) float, normalised object grid in the object-centre frame.
        goal : (B, 6) float, normalised pelvis position + forward.
        kl_weight : weight of the KL term; ``config.beta`` when None (see ``config.kl_weight(step)``).
        generator : optional torch.Generator for the reparameterisation noise.

        Returns
        -------
        dict with ``goal`` (B, 6), ``mu`` / ``logvar`` (B, Z), ``loss_recon``, ``loss_kl``, ``loss``.
        """
        mu, logvar = self.encode(grid, goal)
        eps = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        goal_hat = self.decode(grid, mu + eps * torch.exp(0.5 * logvar))
        loss_recon = (goal_hat - goal).pow(2).sum(-1).mean()
        loss_kl = kl_divergence(mu, logvar).mean()
        beta = self.config.beta if kl_weight is None else kl_weight
        return {
            "goal": goal_hat,
            "mu": mu,
            "logvar": logvar,
            "loss_recon": loss_recon,
            "loss_kl": loss_kl,
            "loss": loss_recon + beta * loss_kl,
        }

    @torch.no_grad()
    def sample(
        self, grid: torch.Tensor, generator: torch.Generator | None = None, n: int = 1
    ) -> torch.Tensor:
        """Draw ``n`` goals per grid with z ~ N(0, I).

        Parameters
        ----------
        grid : (B, 2048) float, normalised.
        generator : optional torch.Generator (reproducible draws).
        n : samples per grid.

        Returns
        -------
        goals : (B, n, 6) float, normalised (de-normalise, then ``goal_to_position_forward``).
        """
        shape = (grid.shape[0] * n, self.config.latent_dim)
        z = torch.randn(shape, generator=generator, device=grid.device, dtype=grid.dtype)  # (B*n, Z)
        goals = self.decode(repeat(grid, "b d -> (b n) d", n=n), z)  # (B*n, 6)
        return rearrange(goals, "(b n) g -> b n g", n=n)
