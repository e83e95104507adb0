"""Code prior: order conversion, attention mask, causality, learning a known conditional distribution,
seeded determinism."""

import pytest
import torch

from hoigen.models.code_prior import (
    PREDICTION_ORDER,
    CodePrior,
    CodePriorConfig,
    prior_attention_mask,
    to_decoder_order,
    to_prediction_order,
)
from hoigen.models.part_vqvae import PART_NAMES

TINY = CodePriorConfig(dim=64, n_layers=2, n_heads=2, ffn_dim=128, dropout=0.0)


def _conds(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 315, generator=g), torch.eye(5)[torch.randint(0, 5, (n,), generator=g)]


def test_order_conversion_round_trips_and_names_match():
    dec = torch.arange(6).repeat(3, 1) + 10 * torch.arange(3)[:, None]  # (3, 6) distinct values
    pred = to_prediction_order(dec)
    assert torch.equal(to_decoder_order(pred), dec)
    for k, name in enumerate(PREDICTION_ORDER):
        assert torch.equal(pred[:, k], dec[:, PART_NAMES.index(name)])
    assert pred[0].tolist() == [5, 0, 4, 3, 1, 2]  # contact, body, left leg, right leg, right hand, left hand


def test_attention_mask_matches_the_spec():
    m = prior_attention_mask(8)
    assert m[0].tolist() == [True, True] + [False] * 6  # cylinder sees the action token
    assert m[1].tolist() == [True, True] + [False] * 6
    for i in range(2, 8):
        assert m[i].tolist() == [True] * (i + 1) + [False] * (7 - i)


def test_shapes():
    torch.manual_seed(0)
    model = CodePrior(TINY).eval()
    cyl, act = _conds(4)
    codes = torch.randint(0, 8, (4, 6))
    assert model(cyl, act, codes).shape == (4, 6, 8)
    assert model.loss(cyl, act, codes).ndim == 0
    s = model.sample(cyl, act)
    assert s.shape == (4, 6) and s.dtype == torch.long and int(s.min()) >= 0 and int(s.max()) < 8


def test_changing_code_k_leaves_logits_up_to_k_unchanged():
    torch.manual_seed(0)
    model = CodePrior(TINY).eval()
    cyl, act = _conds(3)
    codes = torch.randint(0, 8, (3, 6))
    base = model.logits_prediction_order(cyl, act, codes)
    for k in range(6):
        changed = codes.clone()
        changed[:, k] = (changed[:, k] + 3) % 8
        out = model.logits_prediction_order(cyl, act, changed)
        torch.testing.assert_close(out[:, : k + 1], base[:, : k + 1], rtol=0, atol=1e-6)
        if k < 5:
            assert (out[:, k + 1] - base[:, k + 1]).abs().max() > 1e-4  # the next code does see it


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_learns_a_known_conditional_distribution():
    # action 0 -> all codes 1; action 3 -> all codes 5; action 1 -> contact code 2 or 6 with p = 1/2 and
    # every other code equal to the contact code (so the later codes must read the sampled earlier one)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(1)
    n = 96
    label = torch.tensor([0, 3, 1]).repeat(n // 3)
    action = torch.eye(5)[label]
    coin = torch.where(torch.rand(n, generator=g) < 0.5, 2, 6)
    value = torch.where(label == 0, 1, torch.where(label == 3, 5, coin))
    codes = value[:, None].repeat(1, 6)  # (n, 6), the same in both orders
    model = CodePrior(TINY)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)
    for _ in range(200):
        cyl = torch.randn(n, 315, generator=g)  # fresh cylinders: the codes must not depend on them
        loss = model.loss(cyl, action, codes)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    m = 200
    cyl_t = torch.randn(m, 315, generator=g)
    gen = torch.Generator().manual_seed(2)
    for a, want in ((0, 1), (3, 5)):
        s = model.sample(cyl_t, torch.eye(5)[[a] * m], generator=gen)
        assert (s == want).float().mean() > 0.98
    s = model.sample(cyl_t, torch.eye(5)[[1] * m], generator=gen)
    first = s[:, PART_NAMES.index("contact")]
    assert ((first == 2) | (first == 6)).float().mean() > 0.97
    assert 0.3 < (first == 2).float().mean() < 0.7
    assert (s == first[:, None]).all(dim=1).float().mean() > 0.95  # consistent with the sampled contact code


def test_sampling_is_deterministic_given_a_seed():
    torch.manual_seed(0)
    model = CodePrior(TINY).eval()
    cyl, act = _conds(16)
    a = model.sample(cyl, act, generator=torch.Generator().manual_seed(5))
    b = model.sample(cyl, act, generator=torch.Generator().manual_seed(5))
    c = model.sample(cyl, act, generator=torch.Generator().manual_seed(6))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    hot = model.sample(cyl, act, temperature=1e-4, generator=torch.Generator().manual_seed(7))
    greedy = model.logits_prediction_order(cyl, act, to_prediction_order(hot)).argmax(-1)
    assert torch.equal(to_decoder_order(greedy), hot)  # temperature -> 0 is greedy decoding
