"""FD reference statistics: the Gaussians of ground-truth window features that FD compares against, and
the compact file in which the weights ship them (``fd_reference.npz``).

Conventions: one Gaussian per FD key (``hoigen.eval.fd.FD_KEYS``): mu (1807,) and sigma (1807, 1807),
float64 in memory, in the window features' units (``hoigen.eval.fd.windowed_features``). The file
stores only ``STORED_KEYS``, the disjoint frame classes approach, leave and interaction split by
action, each as its frame count, mu in float32 and the upper triangle of sigma in float16 (npz,
compressed); "interaction" and "overall" are unions of them (``UNIONS``), pooled exactly on reading.
The writer checks that the clips' phases partition their frames (true of clips that reach their
interaction and leave it). The file also names the clips the statistics come from, so that an
evaluation never measures clips against themselves.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.eval.fd import FD_KEYS

SHIPPED_REFERENCE = Path(str(resources.files("hoigen") / "weights" / "fd_reference.npz"))
STORED_KEYS = ("approach", "leave", "interaction_sit", "interaction_liedown")
# each union key and its disjoint parts, in the order they can be pooled
UNIONS = (
    ("interaction", ("interaction_sit", "interaction_liedown")),
    ("overall", ("approach", "interaction", "leave")),
)

Gaussian = tuple[np.ndarray, np.ndarray]  # mu (D,), sigma (D, D)


@dataclass(frozen=True)
class FdReference:
    """FD reference statistics, the clips they were computed from, and where they come from."""

    stats: dict[str, Gaussian]  # FD key -> (mu (D,), sigma (D, D)) float64
    clips: tuple[str, ...]
    source: str  # for the report, e.g. "shipped fd_reference.npz (59 training clips)"


def pool(parts: Sequence[tuple[int, np.ndarray, np.ndarray]]) -> tuple[int, np.ndarray, np.ndarray]:
    """The Gaussian of the union of disjoint row sets, from each set's (n, mu, sigma) (sigma with ddof 1).

    sigma = [sum_c (n_c - 1) sigma_c + n_c (mu_c - mu)(mu_c - mu)^T] / (n - 1), mu = sum_c n_c mu_c / n:
    exactly ``gaussian_stats`` of all rows.

    Parameters
    ----------
    parts : sequence of (n_c, mu_c (D,), sigma_c (D, D)).

    Returns
    -------
    (n, mu (D,), sigma (D, D)) float64.
    """
    n = sum(n_c for n_c, _, _ in parts)
    mu = sum(n_c * np.asarray(mu_c, np.float64) for n_c, mu_c, _ in parts) / n
    scatter = 0.0
    for n_c, mu_c, sigma_c in parts:
        d = np.asarray(mu_c, np.float64) - mu  # (D,)
        scatter = scatter + (n_c - 1) * np.asarray(sigma_c, np.float64) + n_c * np.outer(d, d)
    return n, mu, scatter / (n - 1)


def write_reference(
    path: Path, stats: Mapping[str, Gaussian], counts: Mapping[str, int], clips: Sequence[str]
) -> None:
    """Write the statistics of ``phase_feature_stats`` in the compact format (see the module), atomically.

    Parameters
    ----------
    path : the .npz file to write.
    stats, counts : FD key -> (mu (D,), sigma (D, D)) and FD key -> frames, as ``phase_feature_stats``
        returns them; every key of ``STORED_KEYS`` with at least 2 frames.
    clips : names of the clips the statistics were computed from.
    """
    missing = [k for k in STORED_KEYS if k not in stats]
    if missing:
        raise ValueError(f"statistics lack the FD keys {', '.join(missing)}")
    for key, parts in UNIONS:
        if counts[key] != sum(counts[p] for p in parts):
            raise ValueError(f"{key!r} is not the disjoint union of {', '.join(parts)}: phases overlap")
    upper = np.triu_indices(len(stats[STORED_KEYS[0]][0]))
    arrays = {"clips": np.asarray(sorted(clips))}
    for k in STORED_KEYS:
        mu, sigma = stats[k]
        arrays[f"{k}.n"] = np.int64(counts[k])
        arrays[f"{k}.mu"] = np.asarray(mu, np.float32)
        arrays[f"{k}.sigma_upper"] = np.asarray(sigma)[upper].astype(np.float16)
        if not np.isfinite(arrays[f"{k}.sigma_upper"]).all():
            raise ValueError(f"{k!r} covariance overflows float16")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def _symmetric(upper: np.ndarray, d: int) -> np.ndarray:
    s = np.zeros((d, d))
    s[np.triu_indices(d)] = upper
    return s + np.triu(s, 1).T


def read_reference(path: Path = SHIPPED_REFERENCE) -> FdReference:
    """Read a file of ``write_reference``; HoigenError naming the file if it is missing or broken.

    Returns
    -------
    FdReference
        stats: every FD key -> (mu (D,), sigma (D, D)) float64.
    """
    if not path.exists():
        raise HoigenError("FD reference statistics not found (scripts/ship_weights.py writes them)", path)
    try:
        with np.load(path) as f:
            clips = tuple(str(c) for c in f["clips"])
            raw = {k: (int(f[f"{k}.n"]), f[f"{k}.mu"], f[f"{k}.sigma_upper"]) for k in STORED_KEYS}
    except Exception as e:  # a truncated zip, a missing key, an unreadable array: one line, not a trace
        raise HoigenError(f"not a readable FD reference ({type(e).__name__}: {e})", path) from None
    classes = {}
    d = raw[STORED_KEYS[0]][1].size
    for k, (n, mu, upper) in raw.items():
        if mu.shape != (d,) or upper.shape != (d * (d + 1) // 2,) or n < 2:
            raise HoigenError(f"FD reference {k!r}: {n} frames, mean {mu.shape}, sigma {upper.shape}", path)
        if not (np.isfinite(mu).all() and np.isfinite(upper).all()):
            raise HoigenError(f"FD reference {k!r} is not finite", path)
        classes[k] = (n, mu.astype(np.float64), _symmetric(upper.astype(np.float64), d))
    for key, parts in UNIONS:
        classes[key] = pool([classes[p] for p in parts])
    stats = {k: classes[k][1:] for k in FD_KEYS}
    return FdReference(stats, clips, f"shipped {path.name} ({len(clips)} training clips)")
