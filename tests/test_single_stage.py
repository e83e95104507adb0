"""The single-stage baseline (one DDPM for a whole approach or leave): guide, padding, overfitting."""

from __future__ import annotations

import pytest
import torch

from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.milestone import MilestoneConfig
from hoigen.models.single_stage import (
    FRAME_DIM,
    FRAMES_PER_TOKEN,
    SingleStageConfig,
    SingleStageDenoiser,
    straight_guide,
)

COND = {
    "start_pose": 264,
    "goal_pose": 264,
    "grid_start": 2048,
    "grid_goal": 2048,
    "cyl_start": 315,
    "cyl_goal": 315,
    "root_token": 9,
    "goal_token": 9,
}


def make_batch(lengths: list[int], seed: int = 0, smooth: bool = False) -> dict:
    """Random conditions; x0 (B, P, 1112) for N = lengths milestones (P = 15 (N - 1) + 1 tokens)."""
    g = torch.Generator().manual_seed(seed)
    n = torch.tensor(lengths)
    tokens = (n - 1) * 60 // FRAMES_PER_TOKEN + 1
    p = int(tokens.max())
    mask = torch.arange(p)[None] < tokens[:, None]
    b = len(lengths)
    if smooth:  # rank-4 smooth in time: learnable in a few hundred steps
        u = torch.linspace(0, 1, p)[None, :, None]
        basis = torch.cat([torch.sin(3 * u + torch.rand(b, 1, 2, generator=g)), u.expand(b, p, 2)], -1)
        x0 = basis @ torch.randn(4, FRAME_DIM * FRAMES_PER_TOKEN, generator=g)
        x0 = x0 / x0.abs().amax()
    else:
        x0 = torch.rand(b, p, FRAME_DIM * FRAMES_PER_TOKEN, generator=g) * 2 - 1
    cond = {k: torch.randn(b, d, generator=g) for k, d in COND.items()}
    cond["goal_in_start"] = torch.cat([torch.randn(b, 2, generator=g), torch.tensor([[0.6, -0.8]] * b)], 1)
    return {"x0": x0 * mask[..., None], "mask": mask, "lengths": n, "cond": cond}


def test_guide_runs_from_the_start_to_the_goal():
    goal = torch.tensor([[2.0, -1.0, 1.0, 0.0]])
    mask = torch.tensor([[True] * 5 + [False] * 3])
    g = straight_guide(goal, mask)  # (1, 8, 5)
    torch.testing.assert_close(g[0, 0], torch.tensor([0.0, 0.0, 0.0, 0.0, 1.0]))
    torch.testing.assert_close(g[0, 4], torch.tensor([1.0, 2.0, -1.0, 1.0, 0.0]))
    torch.testing.assert_close(g[0, 2], torch.tensor([0.5, 1.0, -0.5, 0.5, 0.5]))
    torch.testing.assert_close(g[0, 7], g[0, 4])  # padding repeats the end


def test_padding_does_not_leak():
    torch.manual_seed(0)
    model = SingleStageDenoiser(SingleStageConfig.tiny()).eval()
    batch = make_batch([3, 5])
    mask, t = batch["mask"], torch.tensor([10, 700])
    x_t = torch.randn_like(batch["x0"]) * mask[..., None]
    x_t2 = x_t + 5.0 * torch.randn_like(x_t) * ~mask[..., None]
    with torch.no_grad():
        a, _ = model(x_t, t, batch["cond"], None, mask=mask, lengths=batch["lengths"])
        b, _ = model(x_t2, t, batch["cond"], None, mask=mask, lengths=batch["lengths"])
    torch.testing.assert_close(a[mask], b[mask], rtol=1e-5, atol=1e-5)
    assert a.shape == batch["x0"].shape


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_overfits_one_batch_and_reads_lengths():
    torch.manual_seed(0)
    model = SingleStageDenoiser(SingleStageConfig.tiny(dropout=0.0, cond_drop=0.0)).train()
    batch = make_batch([3, 4], seed=1, smooth=True)
    sched, g = DiffusionScheduler(), torch.Generator().manual_seed(0)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    history = []
    for _ in range(200):
        out = model.loss(batch, sched, g)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
        history.append(out["loss"].item())
    first, last = sum(history[:10]) / 10, sum(history[-20:]) / 20
    assert last < first / 5, (first, last)
    assert set(out) == {"loss", "l1_root", "l1_pose", "l1_labels", "ce_length"}


def test_config_is_the_milestone_backbone():
    c = SingleStageConfig()
    assert isinstance(c, MilestoneConfig) and c.x_dim == FRAME_DIM * FRAMES_PER_TOKEN == 1112
