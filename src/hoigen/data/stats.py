"""Normalisation statistics (method_spec.md section 1.13).

Conditions are z-scored; diffusion targets are z-scored and then mapped by min-max into [-1, 1]
(the min and max are taken in z-space over the training samples). A std below 1e-6 is replaced by
1 and a z-range below 1e-6 by 1, as in the reference.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError

EPS = 1e-6


@dataclass
class GroupStats:
    """Statistics of one feature group, each (D,) float32; ``lo``/``hi`` are in z-space."""

    mean: np.ndarray
    std: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> GroupStats:
        """Fit on samples (..., D) (any leading axes)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, x.shape[-1])
        mean, std = x.mean(0), x.std(0)
        std = np.where(std < EPS, 1.0, std)
        z = (x - mean) / std
        return cls(*(a.astype(np.float32) for a in (mean, std, z.min(0), z.max(0))))

    def z(self, x):
        return (x - self.mean) / self.std

    def unz(self, z):
        return z * self.std + self.mean

    def _range(self) -> np.ndarray:
        return np.where(self.hi - self.lo < EPS, 1.0, self.hi - self.lo).astype(np.float32)

    def to_target(self, x):
        """Raw -> [-1, 1] diffusion target space."""
        return 2.0 * (self.z(x) - self.lo) / self._range() - 1.0

    def target_to_z(self, y):
        """[-1, 1] target space -> z-scores (``from_target`` without the final ``unz``)."""
        return (y + 1.0) * (0.5 * self._range()) + self.lo

    def from_target(self, y):
        return self.unz(self.target_to_z(y))


@dataclass
class Stats:
    """Named ``GroupStats``: pose, state, object_grid, cylinder, token, traj_milestone, traj_window, ..."""

    groups: dict[str, GroupStats] = field(default_factory=dict)

    def __getitem__(self, name: str) -> GroupStats:
        return self.groups[name]

    def flat(self) -> dict[str, np.ndarray]:
        """``{"<group>.<mean|std|lo|hi>": array}``: the layout saved in npz files and checkpoints."""
        return {
            f"{g}.{k}": getattr(s, k) for g, s in self.groups.items() for k in ("mean", "std", "lo", "hi")
        }

    @classmethod
    def from_flat(cls, arrays: dict[str, np.ndarray]) -> Stats:
        names = sorted({k.rsplit(".", 1)[0] for k in arrays})
        return cls(
            {
                g: GroupStats(
                    *(np.asarray(arrays[f"{g}.{k}"], np.float32) for k in ("mean", "std", "lo", "hi"))
                )
                for g in names
            }
        )

    def subset(self, names) -> Stats:
        return Stats({n: self.groups[n] for n in names})

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez(tmp, **self.flat())
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | Path) -> Stats:
        try:
            with np.load(path) as f:
                return cls.from_flat({k: f[k] for k in f.files})
        except (OSError, ValueError, KeyError) as e:
            raise HoigenError(f"cannot read statistics: {e}", path) from None
