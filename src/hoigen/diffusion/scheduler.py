"""DDPM / DDIM noise scheduler shared by the four stage denoisers (method_spec 2.0).

The scheduler holds no parameters, no network and no sampling state: it maps (x0, noise, t) to x_t
for training and (model output, t, t_prev, x_t) to x_{t_prev} for sampling; ``schedule(n)`` returns
the (t, t_prev) pairs of an n-step sampling schedule as a value, so one scheduler instance serves
any number of concurrent sampling loops. Schedule tables are float64 on the CPU; every
public method returns tensors on the device and in the dtype of its input, so one scheduler serves
any device.

References:
- Ho et al. 2020, "Denoising Diffusion Probabilistic Models" (DDPM): Eq. (4) forward marginal,
  Eq. (6)/(7) posterior q(x_{t-1} | x_t, x0).
- Nichol & Dhariwal 2021, "Improved DDPM": Eq. (17) cosine schedule.
- Song et al. 2021, "Denoising Diffusion Implicit Models" (DDIM): Eq. (12) generalised step, Eq. (16)
  sigma_t(eta).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch

BetaSchedule = Literal["cosine", "linear"]
PredictionType = Literal["x0", "epsilon"]


@dataclass(frozen=True)
class SchedulerConfig:
    """Noise schedule. Defaults are the reference's: cosine, T = 1000, x0 prediction."""

    num_train_timesteps: int = 1000
    beta_schedule: BetaSchedule = "cosine"
    prediction_type: PredictionType = "x0"
    cosine_s: float = 0.008  # offset s of Eq. (17), Improved DDPM
    max_beta: float = 0.999  # betas clipped to this value (cosine schedule)
    beta_start: float = 1e-4  # linear schedule only
    beta_end: float = 0.02  # linear schedule only

    def __post_init__(self):
        if self.beta_schedule not in ("cosine", "linear"):
            raise ValueError(f"beta_schedule must be 'cosine' or 'linear', got {self.beta_schedule!r}")
        if self.prediction_type not in ("x0", "epsilon"):
            raise ValueError(f"prediction_type must be 'x0' or 'epsilon', got {self.prediction_type!r}")
        if self.num_train_timesteps < 1:
            raise ValueError("num_train_timesteps must be >= 1")


@dataclass(frozen=True)
class Schedule:
    """A sampling schedule: evaluations at ``timesteps``; step i goes to ``prev_timesteps[i]``."""

    timesteps: tuple[int, ...]
    prev_timesteps: tuple[int, ...]

    def __iter__(self):
        """The (t, t_prev) pairs, in sampling order."""
        return iter(zip(self.timesteps, self.prev_timesteps, strict=True))

    def __len__(self) -> int:
        return len(self.timesteps)


def cosine_alpha_bar(u: np.ndarray, s: float = 0.008) -> np.ndarray:
    """f(u) / f(0) with f(u) = cos^2((u + s) / (1 + s) * pi / 2), u = t / T in [0, 1] (Eq. 17)."""
    f = np.cos((u + s) / (1 + s) * math.pi / 2) ** 2
    return f / math.cos(s / (1 + s) * math.pi / 2) ** 2


def make_betas(config: SchedulerConfig) -> np.ndarray:
    """(T,) float64 betas of the configured schedule."""
    T = config.num_train_timesteps
    if config.beta_schedule == "linear":
        return np.linspace(config.beta_start, config.beta_end, T, dtype=np.float64)
    u = np.arange(T + 1, dtype=np.float64) / T
    a = cosine_alpha_bar(u, config.cosine_s)
    return np.minimum(1.0 - a[1:] / a[:-1], config.max_beta)  # beta_t = 1 - abar_t / abar_{t-1}


def _bcast(v: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """(B,) or () -> (B, 1, ..., 1) matching `like`'s rank."""
    return v.reshape(v.shape + (1,) * (like.dim() - v.dim()))


class DiffusionScheduler:
    """Discrete-time Gaussian diffusion with DDPM ancestral and DDIM (eta) sampling steps.

    Index convention: training timesteps are 0..T-1; `alphas_cumprod[t]` is abar of x_t. In the
    sampling schedule a "previous" timestep of -1 means abar = 1 (the clean sample).
    """

    def __init__(self, config: SchedulerConfig | None = None):
        self.config = config or SchedulerConfig()
        self.betas = make_betas(self.config)  # (T,) float64
        self.alphas = 1.0 - self.betas
        self.alphas_cumprod = np.cumprod(self.alphas)  # abar_t, (T,)
        self._tables = {  # float64 CPU masters; `_lookup` caches copies per (device, dtype)
            "abar": torch.from_numpy(np.concatenate([[1.0], self.alphas_cumprod])),  # index t + 1
            "beta": torch.from_numpy(self.betas),
            "alpha": torch.from_numpy(self.alphas),
        }
        self._cache: dict[tuple, torch.Tensor] = {}

    @property
    def num_train_timesteps(self) -> int:
        return self.config.num_train_timesteps

    @property
    def prediction_type(self) -> PredictionType:
        return self.config.prediction_type

    # ------------------------------------------------------------------ tables
    def _lookup(self, name: str, index: torch.Tensor | int, like: torch.Tensor) -> torch.Tensor:
        """table[index] on `like`'s device and dtype (no host sync), broadcast to its rank."""
        key = (name, like.device, like.dtype)
        if key not in self._cache:
            self._cache[key] = self._tables[name].to(device=like.device, dtype=like.dtype)
        index = torch.as_tensor(index, device=like.device).long()
        return _bcast(self._cache[key][index], like)

    def alpha_bar(self, t: torch.Tensor | int, like: torch.Tensor) -> torch.Tensor:
        """abar_t (1 where t < 0), broadcast to `like`'s rank, on its device and dtype."""
        return self._lookup("abar", torch.as_tensor(t, device=like.device) + 1, like)

    # ---------------------------------------------------------------- training
    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Sample q(x_t | x0) = N(sqrt(abar_t) x0, (1 - abar_t) I), Eq. (4) of DDPM.

        Parameters
        ----------
        x0, noise : (B, ...) float tensors.
        t : (B,) long tensor (or a scalar) of timesteps in [0, T).
        """
        ab = self.alpha_bar(t, x0)
        return ab.sqrt() * x0 + (1.0 - ab).sqrt() * noise

    def sample_timesteps(self, batch: int, device=None, generator: torch.Generator | None = None):
        """(B,) long timesteps drawn uniformly from [0, T)."""
        return torch.randint(0, self.num_train_timesteps, (batch,), device=device, generator=generator)

    def training_target(self, x0: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """What the network regresses: x0 or epsilon, per `prediction_type`."""
        return x0 if self.prediction_type == "x0" else noise

    # ------------------------------------------------------ parameterisations
    def predict_x0(self, model_output: torch.Tensor, t, x_t: torch.Tensor) -> torch.Tensor:
        """x0 estimate from the network output (x0 itself, or Eq. (4) inverted for epsilon)."""
        if self.prediction_type == "x0":
            return model_output
        ab = self.alpha_bar(t, x_t)
        return (x_t - (1.0 - ab).sqrt() * model_output) / ab.sqrt()

    def predict_epsilon(self, x0: torch.Tensor, t, x_t: torch.Tensor) -> torch.Tensor:
        """epsilon implied by an x0 estimate: (x_t - sqrt(abar) x0) / sqrt(1 - abar)."""
        ab = self.alpha_bar(t, x_t)
        return (x_t - ab.sqrt() * x0) / (1.0 - ab).sqrt()

    # ---------------------------------------------------------------- sampling
    def schedule(self, num_inference_steps: int, timesteps: Sequence[int] | None = None) -> Schedule:
        """The sampling schedule of ``num_inference_steps`` network evaluations.

        Default spacing is the reference's: `linspace(-1, T - 1, n + 1)` truncated to integers and
        read in descending order, giving n model evaluations at `timesteps` and the matching
        `prev_timesteps` (the last is -1, i.e. the step returns x0). n = T gives every step.
        A custom descending list of timesteps can be given instead (its last step goes to -1).
        """
        T = self.num_train_timesteps
        if timesteps is not None:
            ts = [int(v) for v in timesteps]
            if any(a <= b for a, b in zip(ts[:-1], ts[1:], strict=False)) or ts[0] >= T or ts[-1] < 0:
                raise ValueError("timesteps must be strictly descending within [0, T)")
            grid = ts + [-1]
        else:
            if not 1 <= num_inference_steps <= T:
                raise ValueError(f"num_inference_steps must be in [1, {T}], got {num_inference_steps}")
            grid = np.linspace(-1, T - 1, num_inference_steps + 1).astype(np.int64)[::-1].tolist()
        return Schedule(tuple(grid[:-1]), tuple(grid[1:]))

    def posterior_mean_variance(self, x0: torch.Tensor, x_t: torch.Tensor, t):
        """Mean and variance of q(x_{t-1} | x_t, x0), Eq. (6)/(7) of DDPM.

        mu = sqrt(abar_{t-1}) beta_t / (1 - abar_t) x0 + sqrt(alpha_t) (1 - abar_{t-1}) / (1 - abar_t) x_t
        var = (1 - abar_{t-1}) / (1 - abar_t) beta_t
        """
        t = torch.as_tensor(t, device=x_t.device).long()
        ab, ab_prev = self.alpha_bar(t, x_t), self.alpha_bar(t - 1, x_t)
        beta, alpha = self._lookup("beta", t, x_t), self._lookup("alpha", t, x_t)
        mean = ab_prev.sqrt() * beta / (1 - ab) * x0 + alpha.sqrt() * (1 - ab_prev) / (1 - ab) * x_t
        var = (1 - ab_prev) / (1 - ab) * beta
        return mean, var

    def _x0_from_output(self, model_output, t, x_t, clip: bool):
        x0 = self.predict_x0(model_output, t, x_t)
        return x0.clamp(-1.0, 1.0) if clip else x0

    def ddpm_step(self, model_output, t, x_t, clip: bool = True, generator: torch.Generator | None = None):
        """Ancestral DDPM step x_t -> x_{t-1} (Ho et al., Eq. 6/7, posterior variance beta-tilde).

        Returns (x_prev, x0_pred). No noise is added at t = 0.
        """
        # 1. x0 estimate from the network output, clipped to the data range.
        x0 = self._x0_from_output(model_output, t, x_t, clip)
        # 2. Posterior q(x_{t-1} | x_t, x0), Eq. (7).
        mean, var = self.posterior_mean_variance(x0, x_t, t)
        # 3. Sample; the variance is exactly 0 at t = 0 (abar_{-1} = 1).
        noise = torch.randn(x_t.shape, generator=generator, device=x_t.device, dtype=x_t.dtype)
        return mean + var.sqrt() * noise, x0

    def ddim_step(
        self,
        model_output,
        t: int,
        t_prev: int,
        x_t,
        eta: float = 1.0,
        clip: bool = True,
        generator: torch.Generator | None = None,
    ):
        """Generalised DDIM step x_t -> x_{t_prev} (Song et al., Eq. 12 with sigma of Eq. 16).

        Returns (x_prev, x0_pred).
        """
        abar = self._tables["abar"]  # float64, index t + 1: the coefficients are Python floats
        ab, ab_prev = float(abar[int(t) + 1]), float(abar[int(t_prev) + 1])
        # 1. x0 estimate, clipped; epsilon re-derived from the clipped x0 (as the reference does):
        #    eps = (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t).
        x0 = self._x0_from_output(model_output, t, x_t, clip)
        # 2. sigma_t(eta) = eta sqrt((1 - abar_prev) / (1 - abar_t)) sqrt(1 - abar_t / abar_prev), Eq. (16).
        sigma = eta * math.sqrt(max((1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev), 0.0))
        # 3. Eq. (12): x_prev = sqrt(abar_prev) x0 + sqrt(1 - abar_prev - sigma^2) eps + sigma noise,
        #    with eps expanded: x_prev = (sqrt(abar_prev) - k sqrt(abar_t)) x0 + k x_t + sigma noise,
        #    k = sqrt(1 - abar_prev - sigma^2) / sqrt(1 - abar_t) (3 passes over x instead of 10)
        k = math.sqrt(max(1 - ab_prev - sigma**2, 0.0)) / math.sqrt(1 - ab)
        x_prev = torch.add(x0 * (math.sqrt(ab_prev) - k * math.sqrt(ab)), x_t, alpha=k)
        if sigma > 0:
            noise = torch.randn(x_t.shape, generator=generator, device=x_t.device, dtype=x_t.dtype)
            x_prev.add_(noise, alpha=sigma)
        return x_prev, x0

    def step(
        self,
        model_output: torch.Tensor,
        t: int,
        t_prev: int,
        x_t: torch.Tensor,
        eta: float = 1.0,
        clip: bool = True,
        generator: torch.Generator | None = None,
    ):
        """One reverse step from timestep t to t_prev (a pair of ``schedule(n)``; -1 lands on x0).

        Consecutive steps (t_prev = t - 1) with eta = 1 use the DDPM ancestral step, strided ones the
        DDIM step; the two coincide where both apply. `eta` = 0 is deterministic DDIM.

        Parameters
        ----------
        model_output : (B, ...) network output (x0 or epsilon, per `prediction_type`).
        t, t_prev : int, consecutive timesteps of a schedule.
        x_t : (B, ...) current sample.
        clip : clamp the x0 estimate to [-1, 1].

        Returns
        -------
        (x_prev, x0_pred) : two (B, ...) tensors.
        """
        t, t_prev = int(t), int(t_prev)
        if t_prev < 0:  # abar_{-1} = 1: the last step lands on the x0 estimate exactly, no noise drawn
            x0 = self._x0_from_output(model_output, t, x_t, clip)
            return x0, x0
        if t_prev == t - 1 and eta == 1.0:
            return self.ddpm_step(model_output, t, x_t, clip=clip, generator=generator)
        return self.ddim_step(model_output, t, t_prev, x_t, eta=eta, clip=clip, generator=generator)
