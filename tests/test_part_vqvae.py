"""Part VQ-VAE: shapes, nearest-code assignment, straight-through gradient, closed-form EMA step,
overfitting a fixed batch, codebook usage."""

import math

import pytest
import torch

from hoigen.models.part_vqvae import PART_NAMES, EMAQuantizer, PartVQVAE, PartVQVAEConfig, part_pose_columns

TINY = PartVQVAEConfig(hidden=64, dropout=0.0)


def _batch(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 264, generator=g), (torch.rand(n, 5, generator=g) > 0.5).float()


def test_part_columns_cover_the_pose_once():
    cols = sorted(c for p in PART_NAMES[:-1] for c in part_pose_columns(p))
    assert cols == list(range(264))
    assert part_pose_columns("right_hand")[:13] == list(range(216, 229))  # joint 18 starts at 12 * 18
    assert len(part_pose_columns("body")) == 72


def test_shapes_and_round_trip_of_codes():
    torch.manual_seed(0)
    m = PartVQVAE(TINY).eval()
    pose, contact = _batch(7)
    out = m(pose, contact)
    assert out["pose"].shape == (7, 264) and out["contact"].shape == (7, 5)
    assert out["codes"].shape == (7, 6) and out["codes"].dtype == torch.long
    codes = m.encode(pose, contact)
    assert torch.equal(codes, out["codes"])
    p2, c2 = m.decode(codes)
    torch.testing.assert_close(p2, out["pose"])
    torch.testing.assert_close(c2, out["contact"])
    for k in ("loss", "loss_pose", "loss_contact", "loss_commit"):
        assert out[k].ndim == 0


def test_encode_uses_the_part_of_the_pose_it_names():
    torch.manual_seed(0)
    m = PartVQVAE(TINY).eval()
    pose, contact = _batch(5)
    z_ref = m.encoders[1](pose[:, part_pose_columns("right_hand")])
    pose2 = pose.clone()
    pose2[:, part_pose_columns("left_hand")] += 10.0  # must not change the right-hand encoder input
    z2 = m.encoders[1](m._part_inputs(pose2, contact)[1])
    torch.testing.assert_close(z2, z_ref)


def test_quantizer_picks_the_nearest_code():
    q = EMAQuantizer(4, 2, decay=0.99, eps=1e-5, restart=False, restart_threshold=1.0)
    q.embed.copy_(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-2.0, -2.0]]))
    z = torch.tensor([[0.1, -0.1], [0.9, 0.2], [0.4, 0.6], [-1.0, -1.2], [0.6, 0.45]])
    _, codes, commit = q(z, update=False)
    assert codes.tolist() == [0, 1, 2, 3, 1]
    expected = (z - q.embed[codes]).pow(2).mean()
    torch.testing.assert_close(commit, expected)


def test_straight_through_gradient_reaches_the_encoder():
    torch.manual_seed(0)
    m = PartVQVAE(TINY)
    pose, contact = _batch(16)
    out = m(pose, contact)
    out["loss_pose"].backward()  # no commitment term: only the straight-through path
    for enc in m.encoders:
        g = enc[0].weight.grad
        assert g is not None and g.abs().sum() > 0


def test_ema_step_moves_a_code_by_the_closed_form_amount():
    d, eps, k = 0.99, 1e-5, 3
    q = EMAQuantizer(k, 2, decay=d, eps=eps, restart=False, restart_threshold=1.0)
    e0 = torch.tensor([[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0]])
    c0 = torch.tensor([10.0, 4.0, 6.0])
    q.embed.copy_(e0)
    q.cluster_size.copy_(c0)
    q.embed_sum.copy_(e0 * c0[:, None])  # a consistent EMA state
    z = torch.tensor([[1.0, 0.5], [0.6, -0.3], [0.2, 0.4]])  # all nearest to code 0
    q(z, update=True)
    n0, mean0 = 3.0, z.mean(0)
    size = c0 * d + (1 - d) * torch.tensor([n0, 0.0, 0.0])
    total = size.sum()
    smoothed = (size + eps) / (total + k * eps) * total
    e_new0 = (d * c0[0] * e0[0] + (1 - d) * n0 * mean0) / smoothed[0]
    torch.testing.assert_close(q.embed[0], e_new0)
    # without the smoothing, the code moves the fraction (1-d) n / (d c + (1-d) n) toward the batch mean
    frac = (1 - d) * n0 / (d * c0[0] + (1 - d) * n0)
    torch.testing.assert_close(q.embed[0], e0[0] + frac * (mean0 - e0[0]), atol=1e-5, rtol=0)
    torch.testing.assert_close(q.embed[1], e0[1] * size[1] / smoothed[1])  # unused: only the smoothing
    assert (q.embed[0] - mean0).norm() < (e0[0] - mean0).norm()


def test_dead_code_restart_moves_unused_codes_onto_batch_vectors():
    q = EMAQuantizer(4, 2, decay=0.99, eps=1e-5, restart=True, restart_threshold=1.0)
    q.embed.copy_(torch.tensor([[0.0, 0.0], [100.0, 0], [0, 100.0], [-100.0, 0]]))
    z = torch.randn(32, 2, generator=torch.Generator().manual_seed(0)) * 0.1
    q(z, update=True)
    rows = {tuple(r) for r in z.tolist()}
    for i in (1, 2, 3):
        assert tuple(q.embed[i].tolist()) in rows
        assert q.cluster_size[i] == 1.0


def test_codebook_usage_on_a_hand_built_case():
    m = PartVQVAE(TINY)
    assert m.codebook_usage()["body"] == {"fraction": 0.0, "perplexity": 0.0}
    m.quantizers[0].cluster_size.copy_(torch.tensor([5.0, 5.0, 0.5, 0, 0, 0, 0, 0]))
    m.quantizers[5].cluster_size.copy_(torch.full((8,), 3.0))
    usage = m.codebook_usage()
    assert set(usage) == set(PART_NAMES)
    assert usage["body"]["fraction"] == pytest.approx(2 / 8)
    p = torch.tensor([5.0, 5.0, 0.5]) / 10.5
    assert usage["body"]["perplexity"] == pytest.approx(math.exp(-(p * p.log()).sum().item()), rel=1e-5)
    assert usage["contact"] == pytest.approx({"fraction": 1.0, "perplexity": 8.0})


@pytest.mark.slow  # 3 s: runs in CI's slow set
def test_overfits_a_fixed_batch():
    torch.manual_seed(0)
    m = PartVQVAE(TINY)
    pose, contact = _batch(64, seed=1)
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    first = None
    for _ in range(300):
        out = m(pose, contact)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
        first = out["loss"].item() if first is None else first
    m.eval()
    final = m(pose, contact)["loss"].item()
    assert final < first / 10
    assert all(u["fraction"] > 0.5 for u in m.codebook_usage().values())
