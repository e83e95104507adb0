"""DiffusionScheduler against closed forms (and diffusers where it is installed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from hoigen.diffusion.scheduler import DiffusionScheduler, SchedulerConfig


def _x0_oracle(x0):
    return lambda x_t, t: x0


def _run(sched: DiffusionScheduler, model, x_T, steps, eta, generator=None, clip=False):
    x = x_T
    for t, t_prev in sched.schedule(steps):
        x, _ = sched.step(model(x, t), t, t_prev, x, eta=eta, clip=clip, generator=generator)
    return x


def test_cosine_alphas_cumprod_closed_form():
    sched = DiffusionScheduler()
    T, s = 1000, 0.008
    f = lambda u: math.cos((u + s) / (1 + s) * math.pi / 2) ** 2  # noqa: E731
    expect = np.array([f((i + 1) / T) / f(0) for i in range(T)])
    # Telescoping product: exact wherever beta was not clipped (all but the last step).
    np.testing.assert_allclose(sched.alphas_cumprod[:-1], expect[:-1], rtol=1e-10, atol=1e-14)
    assert sched.betas.max() <= 0.999 and sched.betas[-1] == pytest.approx(0.999)
    assert np.all(np.diff(sched.alphas_cumprod) < 0) and 0 < sched.alphas_cumprod[-1] < 1e-4


def test_linear_betas():
    sched = DiffusionScheduler(SchedulerConfig(beta_schedule="linear"))
    assert sched.betas[0] == pytest.approx(1e-4) and sched.betas[-1] == pytest.approx(0.02)
    np.testing.assert_allclose(sched.alphas_cumprod, np.cumprod(1 - np.linspace(1e-4, 0.02, 1000)))


def test_bad_config_rejected():
    with pytest.raises(ValueError):
        SchedulerConfig(beta_schedule="quadratic")
    with pytest.raises(ValueError):
        DiffusionScheduler().schedule(1001)


def test_add_noise_statistics():
    sched = DiffusionScheduler()
    g = torch.Generator().manual_seed(0)
    n = 200_000
    for t in (0, 100, 500, 900, 999):
        x0 = torch.full((n, 1), 0.7, dtype=torch.float64)
        noise = torch.randn(n, 1, generator=g, dtype=torch.float64)
        x_t = sched.add_noise(x0, noise, torch.full((n,), t))
        ab = sched.alphas_cumprod[t]
        assert x_t.mean().item() == pytest.approx(math.sqrt(ab) * 0.7, abs=4 * math.sqrt((1 - ab) / n) + 1e-9)
        assert x_t.var().item() == pytest.approx(1 - ab, rel=0.02, abs=1e-6)


@pytest.mark.parametrize("steps", [1, 2, 7, 50, 250, 1000])
@pytest.mark.parametrize("prediction_type", ["x0", "epsilon"])
def test_ddim_eta0_oracle_recovers_x0(steps, prediction_type):
    sched = DiffusionScheduler(SchedulerConfig(prediction_type=prediction_type))
    g = torch.Generator().manual_seed(1)
    x0 = torch.rand(3, 5, 4, generator=g, dtype=torch.float64) * 2 - 1
    x_T = torch.randn(3, 5, 4, generator=g, dtype=torch.float64)
    if prediction_type == "x0":
        model = _x0_oracle(x0)
    else:  # the exact epsilon of the current x_t given the true x0
        model = lambda x_t, t: sched.predict_epsilon(x0, t, x_t)  # noqa: E731
    out = _run(sched, model, x_T, steps, eta=0.0)
    torch.testing.assert_close(out, x0, rtol=0, atol=1e-9)


def test_ddim_eta0_follows_the_deterministic_path():
    """With a perfect x0 oracle and eta = 0, x_t stays sqrt(abar) x0 + sqrt(1 - abar) eps_T."""
    sched = DiffusionScheduler()
    g = torch.Generator().manual_seed(2)
    x0 = torch.rand(2, 6, dtype=torch.float64) * 2 - 1
    eps = torch.randn(2, 6, generator=g, dtype=torch.float64)
    schedule = sched.schedule(10)
    x = sched.add_noise(x0, eps, torch.full((2,), schedule.timesteps[0]))
    for t, t_prev in schedule:
        x, _ = sched.step(x0, t, t_prev, x, eta=0.0, clip=False)
        ab = 1.0 if t_prev < 0 else sched.alphas_cumprod[t_prev]
        torch.testing.assert_close(x, math.sqrt(ab) * x0 + math.sqrt(1 - ab) * eps, rtol=0, atol=1e-10)


def test_any_step_count():
    sched = DiffusionScheduler()
    for n in range(1, 1001):
        s = sched.schedule(n)
        ts, prev = np.array(s.timesteps), np.array(s.prev_timesteps)
        assert len(s) == n and ts[0] == 999 and prev[-1] == -1
        assert np.all(ts[1:] < ts[:-1]) and np.array_equal(ts[1:], prev[:-1]) and ts.min() >= 0
    s = sched.schedule(250)  # the reference's linspace(-1, 999, 251) truncated
    assert list(s.timesteps[:3]) == [999, 995, 991] and s.timesteps[-1] == 3
    assert sched.schedule(1000).timesteps == tuple(range(999, -1, -1))


def test_schedule_is_a_value():
    """Sampling does not change the scheduler: two schedules of one instance are independent."""
    sched = DiffusionScheduler()
    a, b = sched.schedule(3), sched.schedule(250)
    assert sched.schedule(3) == a and len(b) == 250 and list(a)[-1][1] == -1


def _posterior_by_gaussian_product(sched, x0, x_t, t):
    """q(x_{t-1} | x_t, x0) from q(x_t | x_{t-1}) q(x_{t-1} | x0): product of two Gaussians in x_{t-1}."""
    ab_prev = sched.alphas_cumprod[t - 1] if t > 0 else 1.0
    alpha, beta = sched.alphas[t], sched.betas[t]
    if t == 0:
        return x0, 0.0
    precision = 1 / (1 - ab_prev) + alpha / beta
    mean = (math.sqrt(ab_prev) * x0 / (1 - ab_prev) + math.sqrt(alpha) * x_t / beta) / precision
    return mean, 1 / precision


@pytest.mark.parametrize("t", [0, 1, 10, 400, 998, 999])
def test_ddpm_posterior_closed_form(t):
    sched = DiffusionScheduler()
    g = torch.Generator().manual_seed(3)
    x0 = torch.rand(4, dtype=torch.float64) * 2 - 1
    x_t = torch.randn(4, generator=g, dtype=torch.float64)
    mean, var = sched.posterior_mean_variance(x0, x_t, t)
    ref_mean, ref_var = _posterior_by_gaussian_product(sched, x0, x_t, t)
    torch.testing.assert_close(mean, ref_mean, rtol=1e-9, atol=1e-12)
    assert float(var) == pytest.approx(ref_var, rel=1e-9, abs=1e-15)
    # DDIM with eta = 1 between consecutive steps is the same Gaussian (Song et al., sec. 4.3).
    if t > 0:
        n = 100_000
        xb, x0b = x_t.expand(n, 4).clone(), x0.expand(n, 4).clone()
        gd = torch.Generator().manual_seed(4)
        ddim, _ = sched.ddim_step(x0b, t, t - 1, xb, eta=1.0, clip=False, generator=gd)
        gd.manual_seed(4)
        ddpm, _ = sched.ddpm_step(x0b, t, xb, clip=False, generator=gd)
        torch.testing.assert_close(ddim, ddpm, rtol=1e-7, atol=1e-9)
        sd = math.sqrt(ref_var)
        torch.testing.assert_close(ddpm.mean(0), ref_mean, rtol=0, atol=5 * sd / math.sqrt(n) + 1e-12)
        expect_var = torch.full((4,), ref_var, dtype=torch.float64)
        torch.testing.assert_close(ddpm.var(0), expect_var, rtol=0.03, atol=0)


def test_step_dispatches_ddpm_at_full_T():
    sched = DiffusionScheduler()
    x0, x_t = torch.rand(2, 3) * 2 - 1, torch.randn(2, 3)
    a, _ = sched.step(x0, 500, 499, x_t, eta=1.0, generator=torch.Generator().manual_seed(0))
    b, _ = sched.ddpm_step(x0, 500, x_t, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(a, b)


@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("steps", [5, 1000])
def test_x0_and_epsilon_prediction_agree(eta, steps):
    s_x0 = DiffusionScheduler(SchedulerConfig(prediction_type="x0"))
    s_eps = DiffusionScheduler(SchedulerConfig(prediction_type="epsilon"))
    g = torch.Generator().manual_seed(5)
    x0_hat = torch.rand(2, 7, 3, generator=g, dtype=torch.float64) * 1.8 - 0.9  # inside [-1, 1]
    for t, t_prev in list(s_x0.schedule(steps))[:: max(1, steps // 4)]:
        x_t = torch.randn(2, 7, 3, generator=g, dtype=torch.float64)
        eps_hat = s_x0.predict_epsilon(x0_hat, t, x_t)  # the epsilon consistent with x0_hat
        a = s_x0.step(x0_hat, t, t_prev, x_t, eta=eta, generator=torch.Generator().manual_seed(t))
        b = s_eps.step(eps_hat, t, t_prev, x_t, eta=eta, generator=torch.Generator().manual_seed(t))
        torch.testing.assert_close(a[0], b[0], rtol=1e-7, atol=1e-8)
        torch.testing.assert_close(a[1], b[1], rtol=1e-7, atol=1e-8)


def test_clip_and_device_dtype():
    sched = DiffusionScheduler()
    t, t_prev = next(iter(sched.schedule(10)))
    x_t = torch.randn(2, 3, dtype=torch.float32)
    _, x0 = sched.step(torch.full((2, 3), 5.0), t, t_prev, x_t, eta=0.0)
    assert torch.all(x0 == 1.0) and x0.dtype == torch.float32
    assert sched.add_noise(x_t, x_t, torch.tensor([3, 4])).dtype == torch.float32


# ----------------------------------------------------------------- diffusers
def _diffusers():
    pytest.importorskip("diffusers")
    import os

    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import diffusers

    return diffusers


@pytest.mark.parametrize("steps", [10, 50])
def test_matches_diffusers_ddim(steps):
    diffusers = _diffusers()
    ref = diffusers.DDIMScheduler(
        num_train_timesteps=1000,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=False,
        set_alpha_to_one=True,
        prediction_type="sample",
        timestep_spacing="leading",
    )
    ref.set_timesteps(steps)
    ours = DiffusionScheduler()
    schedule = ours.schedule(steps, timesteps=ref.timesteps.tolist())
    np.testing.assert_allclose(ours.alphas_cumprod, ref.alphas_cumprod.numpy(), rtol=1e-4, atol=1e-7)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(2, 4, 3, generator=g)
    for t, t_prev in schedule:
        pred = torch.tanh(x * 0.5 + t / 1000)  # any x0 prediction
        a, _ = ours.step(pred, t, t_prev, x, eta=0.0, clip=False)
        b = ref.step(pred, t, x, eta=0.0).prev_sample
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
        x = b


def test_matches_diffusers_ddpm():
    diffusers = _diffusers()
    ref = diffusers.DDPMScheduler(
        num_train_timesteps=1000,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=False,
        prediction_type="sample",
        variance_type="fixed_small",
    )
    ref.set_timesteps(1000)
    ours = DiffusionScheduler()
    x = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0))
    for t in (999, 500, 10, 1, 0):
        pred = torch.tanh(x)
        a, _ = ours.ddpm_step(pred, t, x, clip=False, generator=torch.Generator().manual_seed(t))
        b = ref.step(pred, t, x, generator=torch.Generator().manual_seed(t)).prev_sample
        # diffusers keeps alphas_cumprod in float32: near t = 0, 1 - alpha_bar ~ 4e-5 is resolved to
        # only ~1e-3 relative, so the steps there agree to ~5e-4 (ours are float64)
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5 if t > 10 else 1e-3)


@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
def test_ddim_step_is_equation_12(eta):
    """The fused step equals sqrt(abar_prev) x0 + sqrt(1 - abar_prev - sigma^2) eps + sigma z."""
    sched = DiffusionScheduler()
    g = torch.Generator().manual_seed(4)
    x_t = torch.randn(3, 7, 5, generator=g, dtype=torch.float64)
    pred = torch.rand(3, 7, 5, generator=g, dtype=torch.float64) * 2 - 1
    t, t_prev = 700, 350
    out, x0 = sched.ddim_step(pred, t, t_prev, x_t, eta=eta, generator=torch.Generator().manual_seed(9))
    ab, ab_prev = sched.alphas_cumprod[t], sched.alphas_cumprod[t_prev]
    eps = (x_t - math.sqrt(ab) * x0) / math.sqrt(1 - ab)
    sigma = eta * math.sqrt((1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev))
    z = torch.randn(x_t.shape, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    want = math.sqrt(ab_prev) * x0 + math.sqrt(1 - ab_prev - sigma**2) * eps + (sigma * z if eta > 0 else 0)
    torch.testing.assert_close(out, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("steps", [1, 3, 1000])
def test_last_step_lands_on_x0_without_drawing_noise(steps):
    sched = DiffusionScheduler()
    t = sched.schedule(steps).timesteps[-1]
    x_t = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0))
    pred = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(1))
    g = torch.Generator().manual_seed(5)
    state = g.get_state()
    out, x0 = sched.step(pred, t, -1, x_t, eta=1.0, generator=g)
    assert torch.equal(out, pred.clamp(-1, 1)) and torch.equal(x0, out)
    assert torch.equal(g.get_state(), state)  # the stream is left to the next stage
