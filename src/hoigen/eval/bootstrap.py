"""Percentile bootstrap intervals of per-sample metric values, single and paired (seeded, deterministic).

Conventions: values are 1-d float arrays in the metric's own unit (intervals come back in it); NaN
values (pairs, for the paired bootstrap) are dropped first; resampling uses
``np.random.default_rng(seed)``, so a seed gives the same interval every time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


def _bootstrap_stats(arrays: list[np.ndarray], fn: Callable, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    m = len(arrays[0])
    idx = rng.integers(0, m, size=(n, m))  # (n, m) resampled indices, shared by paired arrays
    out = np.empty((len(arrays), n))
    for k, a in enumerate(arrays):
        try:
            v = np.asarray(fn(a[idx], axis=1), dtype=np.float64)  # vectorised when fn takes axis
            if v.shape != (n,):
                raise TypeError
        except TypeError:
            v = np.array([fn(a[r]) for r in idx], dtype=np.float64)
        out[k] = v
    return out


def bootstrap_ci(
    values: Sequence[float], fn: Callable = np.mean, n: int = 1000, alpha: float = 0.05, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``fn(values)``.

    ``n`` resamples with replacement (``np.random.default_rng(seed)``, deterministic); NaN values are
    dropped first. Returns the (alpha/2, 1 - alpha/2) quantiles, in the values' unit; (NaN, NaN) if no
    finite value.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    stats = _bootstrap_stats([v], fn, n, seed)[0]
    lo, hi = np.quantile(stats, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


def paired_bootstrap_diff(
    a: Sequence[float],
    b: Sequence[float],
    fn: Callable = np.mean,
    n: int = 1000,
    alpha: float = 0.05,
    seed: int = 0,
) -> dict[str, float]:
    """Paired bootstrap of fn(a) - fn(b) for two methods evaluated on the same items (seeds, starts).

    Pairs where either value is NaN are dropped; both arrays are resampled with the same indices.

    Returns
    -------
    dict
        "diff" = fn(a) - fn(b); "low", "high" = percentile interval at level 1 - alpha; "p" = two-sided
        bootstrap p-value 2 min(P*(d <= 0), P*(d >= 0)) capped at 1; "n" = pairs used. Values' unit.
    """
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired arrays differ in length: {a.shape} vs {b.shape}")
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if len(a) == 0:
        return dict.fromkeys(("diff", "low", "high", "p"), float("nan")) | {"n": 0.0}
    sa, sb = _bootstrap_stats([a, b], fn, n, seed)
    d = sa - sb
    lo, hi = np.quantile(d, [alpha / 2, 1 - alpha / 2])
    p = min(1.0, 2.0 * min(float(np.mean(d <= 0)), float(np.mean(d >= 0))))
    return {"diff": float(fn(a) - fn(b)), "low": float(lo), "high": float(hi), "p": p, "n": float(len(a))}
