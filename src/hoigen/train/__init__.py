"""Training: one loop for every stage, checkpoints and presets.

The stage names (the registry's), the preset names and ``TrainOverrides`` live here, free of torch,
so that the CLI can list and offer them cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from hoigen.errors import HoigenError
from hoigen.models.registry import SPECS, STAGES

CHAIN_STAGES = tuple(s.name for s in SPECS if s.chain)  # what `hoigen train all` trains, in order
PRESET_NAMES = ("tiny", "cpu", "paper")
__all__ = ["CHAIN_STAGES", "NO_OVERRIDES", "PRESET_NAMES", "STAGES", "TrainOverrides"]


def _override(help: str, kind: type, lo: float, hi: float, metavar: str):
    return field(default=None, metadata=dict(help=help, type=kind, lo=lo, hi=hi, metavar=metavar))


@dataclass(frozen=True)
class TrainOverrides:
    """What the command line changes in a preset's ``TrainConfig``: one value from the flags down to
    the loop, as ``SamplingOptions`` is for sampling. A field is a ``--flag`` of ``hoigen train``
    (``cli`` makes one per field from its metadata) and overrides the ``TrainConfig`` field of the
    same name; None keeps the preset's. A new training flag is one field here."""

    steps: int | None = _override("override the preset's step count", int, 1, 10**9, "N")
    state_augment: float | None = _override(
        "motion stage: train this share of windows on states as smooth as the trajectory stage's "
        "(default: the preset's, 0.5 for cpu and paper, 0 for tiny)", float, 0.0, 1.0, "P",
    )  # fmt: skip
    state_augment_from: int | None = _override(
        "motion stage: the first step that trains on the smoothed states (default: the preset's, "
        "12000 of 20000 for cpu, 0 for paper)", int, 0, 10**9, "STEP",
    )  # fmt: skip
    foot_weight: float | None = _override(
        "motion stage: weight of an extra L1 on the feet's pose dims (default: the preset's)",
        float,
        0,
        100,
        "W",
    )
    contact_weight: float | None = _override(
        "motion stage: weight of an L1 on the planted feet's velocities (default: the preset's)",
        float, 0, 100, "W",
    )  # fmt: skip

    def __post_init__(self):
        for f in fields(self):
            v, m = getattr(self, f.name), f.metadata
            if v is not None and not m["lo"] <= v <= m["hi"]:
                raise HoigenError(f"--{f.name.replace('_', '-')} must be in [{m['lo']}, {m['hi']}], got {v}")

    def apply(self, tc):
        """``tc`` (a ``TrainConfig``) with the given fields replaced; a new step count also caps the
        checkpoint interval, so that a short run still writes one."""
        given = {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}
        if "steps" in given:
            given["ckpt_every"] = min(tc.ckpt_every, max(1, given["steps"]))
        return replace(tc, **given)


NO_OVERRIDES = TrainOverrides()  # the preset as it is
