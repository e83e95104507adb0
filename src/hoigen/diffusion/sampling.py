"""The reverse-diffusion loop shared by the four stage denoisers (method_spec 2.0).

A denoiser offers `encode_conditions(cond) -> memory` and
`denoise(x_t, t, memory, self_cond, mask=..., lengths=...) -> prediction`; `drop_memory(memory, drop)`
gives the null condition for classifier-free guidance, and a denoiser with a length head also offers
`sample_lengths(memory, generator) -> (B,)`. The conditions are encoded once, before the loop.
"""

from __future__ import annotations

import copy
import weakref
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import torch
from torch import nn

from hoigen.diffusion import PRECISIONS, Precision
from hoigen.diffusion.scheduler import DiffusionScheduler


@dataclass
class Samples:
    """Result of `sample`: x0 (B, N, D), and for padded stages mask (B, N) bool and lengths (B,)."""

    x0: torch.Tensor
    mask: torch.Tensor | None = None
    lengths: torch.Tensor | None = None


# bf16 only pays on calls with at least this many diffused tokens (batch x sequence): measured with
# the bench scene on the 2-core AMX CPU (whole stages, medians of 7), bf16 against fp32 ran the
# 1-sample milestone-pose stage (19 tokens) 45 % and the 10-sample one (190) 9 % slower, the 1-sample
# trajectory stage (305) equally fast, the 1-sample motion stage (455) 5 % and the 10-sample
# trajectory (3050) and motion (9100) stages 29 % and 27 % faster
BF16_MIN_TOKENS = 256


def use_bf16(precision: Precision, device: torch.device) -> bool:
    """Whether to sample in bf16 (`bf16_twin`): ``auto`` = where bf16 matrix products are fast (a CUDA
    GPU with bf16, a CPU with AMX tiles; elsewhere bf16 is emulated and slower than fp32)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision != "auto":
        return precision == "bf16"
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    amx = getattr(torch.cpu, "_is_amx_tile_supported", None)  # torch has no public probe for AMX
    return device.type == "cpu" and amx is not None and bool(amx())


# bf16 copies of the denoisers, made once per module and parameter state (see `bf16_twin`)
_BF16_TWINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def bf16_twin(module: nn.Module) -> nn.Module:
    """A bfloat16 copy of `module` in eval mode, cached while its parameters are unchanged.

    Sampling runs the copy with bf16 activations end to end instead of autocast, which casts the
    float32 activations before every matrix product: one call of the shipped motion denoiser at
    1820 tokens on the 2-core AMX CPU took 13 ms in bf16, 18 ms under autocast and 25 ms in fp32
    (whole stages of few tokens are still faster in fp32: ``BF16_MIN_TOKENS``). The cache key holds
    each parameter's storage and version counter, so an optimizer step or a `load_state_dict` makes
    a fresh copy.
    """
    stamp = tuple((p.data_ptr(), p._version) for p in module.parameters())
    hit = _BF16_TWINS.get(module)
    if hit is None or hit[0] != stamp:
        twin = copy.deepcopy(module).to(torch.bfloat16).eval()
        hit = _BF16_TWINS[module] = (stamp, twin)
    return hit[1]


@contextmanager
def eval_mode(module: nn.Module) -> Iterator[None]:
    """Run in eval mode (no dropout), restoring the previous mode afterwards."""
    was_training = module.training
    if not was_training:  # loaded for inference: skip the recursive mode walk (~1 ms per call)
        yield
        return
    module.eval()
    try:
        yield
    finally:
        module.train(was_training)


def _keep(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Zero the padded positions of (B, N, D) x where mask (B, N) is False."""
    return x if mask is None else x * mask[..., None].to(x.dtype)  # (B, N, D) * (B, N, 1)


def _repeat(x: torch.Tensor | None, copies: int) -> torch.Tensor | None:
    """x (B, ...) stacked `copies` times along the batch: (copies B, ...)."""
    return x if x is None or copies == 1 else torch.cat([x] * copies)


def sample(
    denoiser: nn.Module,
    scheduler: DiffusionScheduler,
    cond: dict[str, torch.Tensor],
    shape: Sequence[int],
    steps: int,
    eta: float = 1.0,
    mask: torch.Tensor | None = None,
    lengths: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    self_condition: bool = True,
    guidance_scale: float | None = None,
    clip: bool = True,
    bf16: bool = False,
) -> Samples:
    """Draw x0 samples by `steps` reverse steps (DDIM with `eta`; DDPM ancestral when steps = T, eta = 1).

    Parameters
    ----------
    denoiser : a stage denoiser (see the module docstring); run in eval mode, its mode restored after.
    scheduler : the scheduler it was trained with (its `schedule(steps)` is sampled; it is not changed).
    cond : the stage's condition dict (contracts.md), on the denoiser's device.
    shape : (B, N, D) of x0, e.g. (B, 19, 134) for milestones.
    mask : (B, N) bool, True for real milestones; built from `lengths` when only those are given.
    lengths : (B,) long; for a denoiser with a length head, drawn from it when neither is given.
    generator : torch.Generator on the denoiser's device; the result is deterministic given its seed.
    self_condition : feed the previous step's x0 estimate as the self-condition.
    guidance_scale : classifier-free guidance s (off when None): pred = null + s (cond - null), with the
        null condition = all condition tokens zeroed (the training-time condition dropout).
    clip : clamp the x0 estimate to [-1, 1] at every step (2.0).
    bf16 : run a bfloat16 copy of the denoiser (`bf16_twin`: weights and activations in bf16) when the
        call has at least ``BF16_MIN_TOKENS`` tokens; the noise, the scheduler and the returned
        samples stay float32.

    Returns
    -------
    Samples with x0 (B, N, D) (zeros at padded positions), mask and lengths (None where unused).
    """
    param = next(denoiser.parameters())
    device, dtype = param.device, param.dtype
    B, N = shape[0], shape[1]
    bf16 = bf16 and B * N >= BF16_MIN_TOKENS
    net = bf16_twin(denoiser) if bf16 else denoiser
    net_dtype = torch.bfloat16 if bf16 else dtype  # the scheduler's arithmetic stays in `dtype`
    with torch.inference_mode(), eval_mode(net):
        # 1. Encode the conditions once.
        memory = net.encode_conditions(
            {k: v.to(net_dtype) if v.is_floating_point() else v for k, v in cond.items()}
        )
        # 2. Lengths and padding mask (the milestone stages).
        if mask is None and lengths is None and hasattr(net, "sample_lengths"):
            lengths = net.sample_lengths(memory, generator)
        if mask is None and lengths is not None:
            mask = torch.arange(N, device=device)[None] < lengths[:, None]  # (B, N)
        if mask is not None and lengths is None:
            lengths = mask.sum(1)
        # 3. x_T ~ N(0, I), padded milestones kept at zero.
        x = _keep(torch.randn(tuple(shape), generator=generator, device=device, dtype=dtype), mask)
        x0 = None
        # 4. Reverse loop: predict, guide, step (scheduler.step), re-apply the mask. With guidance the
        #    conditional and the null halves run as one batch of 2B (one call per step, not two).
        copies = 1 if guidance_scale is None else 2
        if copies == 2:
            null = net.drop_memory(memory, torch.ones(B, dtype=torch.bool, device=device))
            memory = {k: torch.cat([memory[k], null[k]]) for k in memory}  # (2B, ...)
        mask_in, lengths_in = _repeat(mask, copies), _repeat(lengths, copies)
        for t, t_prev in scheduler.schedule(steps):
            tt = torch.full((copies * B,), t, dtype=torch.long, device=device)
            x_in = _repeat(x.to(net_dtype), copies)
            sc = _repeat(x0.to(net_dtype), copies) if self_condition and x0 is not None else None
            pred = net.denoise(x_in, tt, memory, sc, mask=mask_in, lengths=lengths_in).to(dtype)
            if copies == 2:
                pred, pred_null = pred.chunk(2)
                pred = pred_null + guidance_scale * (pred - pred_null)
            x, x0 = scheduler.step(pred, t, t_prev, x, eta=eta, clip=clip, generator=generator)
            x, x0 = _keep(x, mask), _keep(x0, mask)
    return Samples(x0=x, mask=mask, lengths=lengths)
