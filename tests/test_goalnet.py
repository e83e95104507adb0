"""GoalNet cVAE: shapes, KL oracle, sampling, overfitting synthetic boxes whose goal depends on size."""

import numpy as np
import pytest
import torch

from hoigen.models.goalnet import GoalNet, GoalNetConfig, goal_to_position_forward, kl_divergence

TINY = GoalNetConfig(hidden=64, latent_dim=3, beta=0.1)


def box_grid(size: torch.Tensor) -> torch.Tensor:
    """(N, 3) box sizes -> (N, 2048) grids in the box-centre frame (index y*64 + x*8 + z, (x, y, z, occ)):
    a seat (lower half) and a backrest (the z = 0 layer) are occupied."""
    c = -0.5 + (torch.arange(8) + 0.5) / 8
    yy, xx, zz = torch.meshgrid(c, c, c, indexing="ij")  # y-major, then x, then z
    cells = torch.stack([xx, yy, zz], -1).reshape(512, 3)  # (512, 3) normalised centres
    occ = ((cells[:, 1] < 0) | (cells[:, 2] < -0.4)).float()  # (512,)
    pos = cells[None] * size[:, None, :]  # (N, 512, 3)
    return torch.cat([pos, occ.expand(len(size), 512)[..., None]], -1).reshape(len(size), 2048)


def box_goal(s: torch.Tensor) -> torch.Tensor:
    """Goal as a known function of the scalar s: seat height, depth and a yaw that grow with s."""
    yaw = 0.8 * (s - 0.5)
    return torch.stack([0.1 * s, 0.05 + 0.2 * s, 0.1 + 0.15 * s, torch.sin(yaw), 0 * s, torch.cos(yaw)], -1)


def _dataset(n: int = 32):
    s = torch.linspace(0, 1, n)
    size = torch.stack([0.5 + s, 0.4 + 0.5 * s, 0.5 + 0.3 * s], -1)
    x, y = box_grid(size), box_goal(s)
    xm, xs = x.mean(0), x.std(0)
    xs = torch.where(xs < 1e-6, torch.ones_like(xs), xs)  # constant columns (occupancy): std -> 1
    ym, ys = y.mean(0), y.std(0)
    ys = torch.where(ys < 1e-6, torch.ones_like(ys), ys)
    return (x - xm) / xs, (y - ym) / ys


def test_kl_matches_torch_distributions_and_is_nonnegative():
    g = torch.Generator().manual_seed(0)
    mu, logvar = torch.randn(50, 5, generator=g) * 2, torch.randn(50, 5, generator=g) * 2
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(mu, torch.exp(0.5 * logvar)), torch.distributions.Normal(0.0, 1.0)
    ).sum(-1)
    torch.testing.assert_close(kl_divergence(mu, logvar), ref)
    assert (kl_divergence(mu, logvar) >= 0).all()
    assert kl_divergence(torch.zeros(1, 3), torch.zeros(1, 3)).item() == 0.0
    torch.manual_seed(0)
    out = GoalNet(TINY)(torch.randn(8, 2048, generator=g), torch.randn(8, 6, generator=g))
    assert out["loss_kl"].item() >= 0 and out["mu"].shape == (8, 3) and out["goal"].shape == (8, 6)


def test_samples_have_the_right_shape_vary_with_z_and_are_seeded():
    torch.manual_seed(0)
    net = GoalNet(TINY).eval()
    grid = torch.randn(4, 2048, generator=torch.Generator().manual_seed(1))
    a = net.sample(grid, generator=torch.Generator().manual_seed(3), n=5)
    b = net.sample(grid, generator=torch.Generator().manual_seed(3), n=5)
    assert a.shape == (4, 5, 6)
    assert torch.equal(a, b)
    assert (a.std(dim=1) > 1e-4).all()  # different z -> different goals
    z = torch.zeros(4, 3)
    assert not torch.allclose(net.decode(grid, z), net.decode(grid, z + 1.0))


def test_overfits_boxes_whose_goal_depends_on_their_size():
    torch.manual_seed(0)
    x, y = _dataset()
    net = GoalNet(TINY)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    g = torch.Generator().manual_seed(0)
    first = None
    for _ in range(300):
        out = net(x, y, generator=g)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
        first = out["loss_recon"].item() if first is None else first
    net.eval()
    at_prior_mean = net.decode(x, torch.zeros(len(x), 3))
    assert (at_prior_mean - y).pow(2).sum(-1).mean() < 0.02 * first
    samples = net.sample(x, generator=torch.Generator().manual_seed(1), n=8)  # (N, 8, 6)
    assert (samples - y[:, None]).pow(2).sum(-1).mean() < 0.03 * first


def test_kl_warmup_and_validation():
    cfg = GoalNetConfig(beta=0.5, kl_warmup_steps=100)
    assert cfg.kl_weight(0) == 0.0 and cfg.kl_weight(50) == 0.25 and cfg.kl_weight(1000) == 0.5
    with pytest.raises(ValueError):
        GoalNetConfig(latent_dim=0)


def test_goal_to_position_forward():
    goal = torch.tensor([[1.0, 0.5, -2.0, 3.0, 0.7, 4.0], [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])
    pos, fwd = goal_to_position_forward(goal)
    torch.testing.assert_close(pos, goal[:, :3])
    torch.testing.assert_close(fwd, torch.tensor([[0.6, 0.0, 0.8], [0.0, 0.0, 1.0]]))
    pos_np, fwd_np = goal_to_position_forward(goal.numpy())
    assert isinstance(fwd_np, np.ndarray)
    np.testing.assert_allclose(fwd_np, fwd.numpy())
    batch = torch.randn(2, 3, 6)
    assert goal_to_position_forward(batch)[1].shape == (2, 3, 3)
