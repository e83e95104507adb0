"""Part VQ-VAE of the goal pose (method_spec.md section 2.2; section 6 items 1-2).

The 264-d pose (22 joints x 12 values, joint j at pose[12j:12j+12]) is split into five body parts and
the 5 contact labels form a sixth "part". Each part has its own MLP encoder to a 4-d vector, quantised
against its own 8-entry codebook (nearest neighbour, straight-through gradient, EMA codebook updates,
no codebook loss). One MLP decoder maps the six concatenated code vectors (24 dims) back to pose and
contacts. Inputs are z-scored features (the reference does not min-max them).

Part order everywhere in this file (and in ``codes``) is the decoder order ``PART_NAMES``:
body, right hand, left hand, right leg, left leg, contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

POSE_DIM = 264
CONTACT_DIM = 5
JOINT_DIM = 12
PART_NAMES: tuple[str, ...] = ("body", "right_hand", "left_hand", "right_leg", "left_leg", "contact")
PART_JOINTS: dict[str, tuple[int, ...]] = {
    "body": (0, 9, 10, 11, 16, 17),
    "right_hand": (18, 19, 20, 21),
    "left_hand": (12, 13, 14, 15),
    "right_leg": (5, 6, 7, 8),
    "left_leg": (1, 2, 3, 4),
}


def part_pose_columns(part: str) -> list[int]:
    """Columns of the 264-d pose that belong to ``part`` (12 per joint, in the joint order listed)."""
    return [JOINT_DIM * j + k for j in PART_JOINTS[part] for k in range(JOINT_DIM)]


def _mlp(dims: list[int], dropout: float, final_act: bool) -> nn.Sequential:
    """Linear layers with ELU + dropout between them (and after the last one if ``final_act``)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if final_act or i < len(dims) - 2:
            layers += [nn.ELU(), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


class EMAQuantizer(nn.Module):
    """One codebook of K codes x D dims, nearest-neighbour assignment, EMA updates.

    Buffers: ``embed`` (K, D) the codes, ``cluster_size`` (K,) the EMA assignment counts, ``embed_sum``
    (K, D) the EMA sums of assigned vectors. One training step (van den Oord et al. 2017, App. A.1):

    1. n_k = #vectors assigned to code k, s_k = their sum;
    2. N_k <- d N_k + (1 - d) n_k,  S_k <- d S_k + (1 - d) s_k;
    3. Laplace smoothing N'_k = (N_k + eps) / (sum N + K eps) * sum N;  e_k <- S_k / N'_k;
    4. (option) dead-code restart: a code whose EMA count is below ``restart_threshold`` is moved to a
       random vector of the current batch, with N_k = threshold and S_k = threshold * e_k, so it stays
       only if it then catches at least ``threshold`` vectors per batch on average.
    """

    def __init__(
        self, n_codes: int, code_dim: int, decay: float, eps: float, restart: bool, restart_threshold: float
    ):
        super().__init__()
        self.decay, self.eps = decay, eps
        self.restart, self.restart_threshold = restart, restart_threshold
        embed = torch.randn(n_codes, code_dim)
        self.register_buffer("embed", embed)
        self.register_buffer("cluster_size", torch.zeros(n_codes))
        self.register_buffer("embed_sum", embed.clone())

    def assign(self, z: torch.Tensor) -> torch.Tensor:
        """Nearest code index (B,) long for vectors z (B, D)."""
        dist = z.pow(2).sum(-1, keepdim=True) - 2 * z @ self.embed.T + self.embed.pow(2).sum(-1)  # (B, K)
        return dist.argmin(-1)

    @torch.no_grad()
    def ema_update(self, z: torch.Tensor, codes: torch.Tensor) -> None:
        """One EMA step (steps 1-4 of the class docstring) from vectors z (B, D) and their codes (B,)."""
        k = self.embed.shape[0]
        onehot = F.one_hot(codes, k).type(z.dtype)  # (B, K)
        # 1.-2. EMA of counts and sums
        self.cluster_size.mul_(self.decay).add_(onehot.sum(0), alpha=1 - self.decay)
        self.embed_sum.mul_(self.decay).add_(onehot.T @ z, alpha=1 - self.decay)  # (K, D)
        # 3. Laplace-smoothed means
        total = self.cluster_size.sum()
        size = (self.cluster_size + self.eps) / (total + k * self.eps) * total
        self.embed.copy_(self.embed_sum / size.unsqueeze(-1))
        # 4. dead-code restart from the current batch
        if self.restart:
            dead = self.cluster_size < self.restart_threshold
            n_dead = int(dead.sum())
            if n_dead:
                idx = torch.randint(0, z.shape[0], (n_dead,), device=z.device)
                self.embed[dead] = z[idx]
                self.cluster_size[dead] = self.restart_threshold
                self.embed_sum[dead] = z[idx] * self.restart_threshold

    def forward(self, z: torch.Tensor, update: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Quantise z (B, D) -> (straight-through z_q (B, D), codes (B,) long, commitment MSE scalar).

        z_q is taken from the codebook before this step's EMA update (when ``update``)."""
        codes = self.assign(z.detach())
        z_q = self.embed[codes]  # (B, D)
        if update:
            self.ema_update(z.detach(), codes)
        commit = F.mse_loss(z, z_q.detach())
        return z + (z_q - z).detach(), codes, commit

    def usage(self) -> dict[str, float]:
        """Fraction of codes whose EMA count is at least ``restart_threshold``, and the perplexity
        exp(H(p)) of the EMA assignment distribution p (0 before any update)."""
        counts = self.cluster_size
        total = counts.sum()
        if total <= 0:
            return {"fraction": 0.0, "perplexity": 0.0}
        p = counts / total
        entropy = -(p * torch.log(p.clamp_min(1e-12))).sum()
        frac = (counts >= self.restart_threshold).float().mean()
        return {"fraction": float(frac), "perplexity": float(torch.exp(entropy))}


@dataclass(frozen=True)
class PartVQVAEConfig:
    """Sizes of the part VQ-VAE; defaults are the reference's (``vqvae.yaml``)."""

    hidden: int = 256  # width of every hidden layer (encoders: in->h->h->code_dim, decoder: 24->h->h->h)
    n_codes: int = 8  # K, codes per part
    code_dim: int = 4  # D of one code
    dropout: float = 0.1
    commitment: float = 0.1  # beta of the commitment term
    ema_decay: float = 0.99
    ema_eps: float = 1e-5
    dead_code_restart: bool = True
    restart_threshold: float = 1.0  # EMA count (assignments per batch) below which a code is dead

    def __post_init__(self):
        if not 0.0 < self.ema_decay < 1.0:
            raise ValueError(f"ema_decay must be in (0, 1), got {self.ema_decay}")


class PartVQVAE(nn.Module):
    """Six part encoders + EMA codebooks + one MLP decoder (method_spec.md 2.2)."""

    def __init__(self, config: PartVQVAEConfig = PartVQVAEConfig()):
        super().__init__()
        c = self.config = config
        for part in PART_NAMES[:-1]:
            self.register_buffer(f"cols_{part}", torch.tensor(part_pose_columns(part)), persistent=False)
        in_dims = [len(PART_JOINTS[p]) * JOINT_DIM for p in PART_NAMES[:-1]] + [CONTACT_DIM]
        self.encoders = nn.ModuleList(
            _mlp([d, c.hidden, c.hidden, c.code_dim], c.dropout, final_act=False) for d in in_dims
        )
        self.quantizers = nn.ModuleList(
            EMAQuantizer(
                c.n_codes, c.code_dim, c.ema_decay, c.ema_eps, c.dead_code_restart, c.restart_threshold
            )
            for _ in PART_NAMES
        )
        n_in = len(PART_NAMES) * c.code_dim
        self.decoder = _mlp([n_in, c.hidden, c.hidden, c.hidden], c.dropout, final_act=True)
        self.pose_head = nn.Linear(c.hidden, POSE_DIM)
        self.contact_head = nn.Linear(c.hidden, CONTACT_DIM)

    def _part_inputs(self, pose: torch.Tensor, contact: torch.Tensor) -> list[torch.Tensor]:
        """pose (B, 264), contact (B, 5) -> six (B, D_part) inputs in PART_NAMES order."""
        return [pose[:, getattr(self, f"cols_{p}")] for p in PART_NAMES[:-1]] + [contact]

    def _encode(self, pose: torch.Tensor, contact: torch.Tensor, update: bool):
        """Encoder + quantiser: -> z_q (B, P, D) straight-through, codes (B, P), commitment (scalar)."""
        outs = [
            q(enc(x), update)
            for enc, q, x in zip(
                self.encoders, self.quantizers, self._part_inputs(pose, contact), strict=True
            )
        ]
        z_q = torch.stack([o[0] for o in outs], dim=1)  # (B, P, D)
        codes = torch.stack([o[1] for o in outs], dim=1)  # (B, P)
        commit = torch.stack([o[2] for o in outs]).mean()
        return z_q, codes, commit

    def _decode_vectors(self, z_q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """z_q (B, P, D) -> pose (B, 264), contact (B, 5)."""
        h = self.decoder(rearrange(z_q, "b p d -> b (p d)"))  # (B, P*D) -> (B, hidden)
        return self.pose_head(h), self.contact_head(h)

    @torch.no_grad()
    def encode(self, pose: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """Codes of a batch, without touching the codebooks.

        Parameters
        ----------
        pose : (B, 264) float, z-scored pose.
        contact : (B, 5) float, z-scored contacts.

        Returns
        -------
        codes : (B, 6) long, in the decoder order ``PART_NAMES``.
        """
        return self._encode(pose, contact, update=False)[1]

    def decode(self, codes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decode codes (B, 6) long (decoder order) -> pose (B, 264), contact (B, 5) (normalised; the
        caller de-normalises and clips contacts to [0, 1])."""
        z_q = torch.stack([q.embed[codes[:, i]] for i, q in enumerate(self.quantizers)], dim=1)  # (B, P, D)
        return self._decode_vectors(z_q)

    def forward(self, pose: torch.Tensor, contact: torch.Tensor) -> dict[str, torch.Tensor]:
        """Reconstruct a batch; in training mode the codebooks take one EMA step.

        Parameters
        ----------
        pose : (B, 264) float.  contact : (B, 5) float.

        Returns
        -------
        dict with ``pose`` (B, 264), ``contact`` (B, 5), ``codes`` (B, 6) long, ``loss_pose``,
        ``loss_contact``, ``loss_commit`` and ``loss`` = pose + contact + commitment * commit (scalars).
        """
        z_q, codes, commit = self._encode(pose, contact, update=self.training)
        pose_hat, contact_hat = self._decode_vectors(z_q)
        loss_pose = F.mse_loss(pose_hat, pose)
        loss_contact = F.mse_loss(contact_hat, contact)
        loss = loss_pose + loss_contact + self.config.commitment * commit
        return {
            "pose": pose_hat,
            "contact": contact_hat,
            "codes": codes,
            "loss_pose": loss_pose,
            "loss_contact": loss_contact,
            "loss_commit": commit,
            "loss": loss,
        }

    def codebook_usage(self) -> dict[str, dict[str, float]]:
        """Per part: ``fraction`` of codes in use (EMA count >= restart_threshold) and the
        ``perplexity`` of the EMA assignment distribution (K = all codes used equally)."""
        return {p: q.usage() for p, q in zip(PART_NAMES, self.quantizers, strict=True)}
