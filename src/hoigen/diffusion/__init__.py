"""Noise schedules and the sampling loop.

``DEFAULT_STEPS``: DDIM steps per stage at sampling time. Chosen from the study in
``docs/eval/steps_study.md``: on the held-out clips FD, APD and foot sliding are flat from 250 down to
3 steps (at 3: FD +0.7 %, sliding -0.3 % against 250 steps, 10 samples per clip); 1 step starts to
slide more (+4 %).

``DEFAULT_MILESTONE_GUIDANCE``: classifier-free guidance of the milestone stage (None or 1: off); at
0.5 the paths to a fixed goal vary 1.6x as much at equal FD and sliding (``docs/eval/diversity.md``).

``PRECISIONS``: the denoisers' precision options (``hoigen.diffusion.sampling.use_bf16``).

``SamplingOptions``: how every stage denoiser is sampled, one value from the command line (or a
job line) down to the sampling loop, recorded whole in each output's ``summary.json``.

These live here, free of torch, so that the command line can show them without importing it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hoigen.errors import HoigenError

DEFAULT_STEPS = 3
DEFAULT_MILESTONE_GUIDANCE = 0.5
PRECISIONS = ("auto", "fp32", "bf16")
Precision = Literal["auto", "fp32", "bf16"]
# the largest seed torch.Generator.manual_seed takes (an unsigned 64-bit integer)
MAX_SEED = 2**64 - 1
# the most DDIM steps: one per training timestep of the shipped denoisers (num_train_timesteps)
MAX_STEPS = 1000


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class SamplingOptions:
    """How the stage denoisers are sampled; the random streams all start from ``seed``."""

    steps: int = DEFAULT_STEPS  # DDIM steps per stage
    seed: int = 0
    precision: Precision = "auto"  # bf16 copies of the denoisers where bf16 is fast (sampling.use_bf16)
    # classifier-free guidance of the milestone stage (None or 1: off); below 1 it mixes in the
    # unconditional prediction, for more varied paths (docs/eval/diversity.md)
    milestone_guidance: float | None = DEFAULT_MILESTONE_GUIDANCE
    eta: float = 1.0  # DDIM eta; the reference samples the stochastic variant
    # the length head's choice of N restricted to what a walk of the leg's distance takes at these
    # speeds (m/s), plus the time to sit down or get up (hoigen.pipeline.engine.chain.length_band), and legs
    # beyond the data's 3.5 m walked in their far part; None: the head alone, which ignores the
    # distance (docs/eval/motion_quality.md)
    walk_speeds: tuple[float, float] | None = (0.6, 1.0)

    def __post_init__(self):
        if (
            isinstance(self.steps, bool)
            or not isinstance(self.steps, int)
            or not 1 <= self.steps <= MAX_STEPS
        ):
            raise HoigenError(f"steps must be a whole number from 1 to {MAX_STEPS}, got {self.steps!r:.40}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_SEED:
            raise HoigenError(f"seed must be a whole number from 0 to 2**64 - 1, got {self.seed!r:.40}")
        if self.precision not in PRECISIONS:
            raise HoigenError(f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        guidance = self.milestone_guidance
        if guidance is not None and not (_is_number(guidance) and 0.0 <= guidance <= 10.0):
            raise HoigenError(f"milestone guidance must be in [0, 10], got {guidance!r:.40}")
        speeds = self.walk_speeds
        if speeds is not None and not (
            isinstance(speeds, tuple | list) and len(speeds) == 2 and all(map(_is_number, speeds))
            and 0.1 <= speeds[0] < speeds[1] <= 10.0
        ):  # fmt: skip
            raise HoigenError(
                f"walk speeds must be 0.1 <= slowest < fastest <= 10 m/s, got {self.walk_speeds}"
            )
        if not (_is_number(self.eta) and 0.0 <= self.eta <= 1.0):
            raise HoigenError(f"eta must be in [0, 1], got {self.eta}")
