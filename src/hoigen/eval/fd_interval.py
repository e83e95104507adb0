"""A 95 % interval for the FD: a delete-one-group jackknife over the sample index.

The other metrics are bootstrapped per sample (``hoigen.eval.bootstrap``); the FD is one number of
pooled 1807-d window features, so each bootstrap replicate would need the pooled covariances again
(26 MB of sums per sequence and phase) and four 1807 x 1807 eigen-decompositions (about 1.5 s each
on the 2-core CPU). The jackknife needs one replicate per group instead:

- group g = sample g of every clip (10 groups of 7 sequences on the held-out split): a replicate keeps
  every clip, and method A's group g pairs with method B's (the same seeds, hence the same starts and
  goals: the pairing of ``hoigen.eval.protocol.paired_differences``);
- replicate theta_(g) = the FD of the pooled features less group g (the group sums subtract);
- SE = sqrt((G - 1) / G * sum_g (theta_(g) - mean theta_(.))^2), interval theta +- t_{G-1, 0.975} SE,
  theta the FD of all groups (the reported one);
- paired: the same with theta = FD_A - FD_B, replicate by replicate.

Only the keys of the reference's "Average" are computed (``fd.average_fd``), on all features.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats as scipy_stats

from hoigen.data.sequence import MotionSequence
from hoigen.eval.fd import (
    FD_KEYS,
    FEATURE_SLICES,
    WINDOW_FEATURE_DIM,
    GaussianAccumulator,
    Part,
    accumulator_stats,
    average_fd,
    grouped_feature_sums,
)

AVERAGE_KEYS = ("approach", "leave", "interaction", "interaction_sit", "interaction_liedown")


class _Reference:
    """One key's reference Gaussian with its square root, factorised once for all replicates."""

    def __init__(self, mu: np.ndarray, sigma: np.ndarray):
        self.mu = np.asarray(mu, np.float64)
        sigma = np.asarray(sigma, np.float64)
        w, v = np.linalg.eigh(sigma)
        self.root = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T  # Sigma^(1/2)
        self.trace = float(np.trace(sigma))

    def distance(self, mu: np.ndarray, sigma: np.ndarray) -> float:
        """FD of N(mu, sigma) to this Gaussian; Tr((S_ref S)^(1/2)) from the eigenvalues of the
        symmetric S_ref^(1/2) S S_ref^(1/2) (``frechet_distance(method="eigh")`` with the roles swapped)."""
        m = self.root @ sigma @ self.root
        cross = float(np.sum(np.sqrt(np.clip(np.linalg.eigvalsh(0.5 * (m + m.T)), 0.0, None))))
        d = mu - self.mu
        return float(d @ d + np.trace(sigma) + self.trace - 2.0 * cross)


def _without(total: Mapping[str, GaussianAccumulator], group: Mapping[str, GaussianAccumulator]):
    """Per key: the total's sums less the group's (both about the same shift)."""
    out = {}
    for k, t in total.items():
        acc = GaussianAccumulator(t.shift) if t.shift is not None else GaussianAccumulator()
        if t.shift is not None:
            g = group[k]
            acc.add_centred_sums(t.n - g.n, t.s1 - g.s1, t.s2 - g.s2)
        out[k] = acc
    return out


def _summed(groups: Sequence[Mapping[str, GaussianAccumulator]]) -> dict[str, GaussianAccumulator]:
    total = {}
    for k in FD_KEYS:
        first = groups[0][k]
        acc = GaussianAccumulator(first.shift) if first.shift is not None else GaussianAccumulator()
        for g in groups:
            if g[k].shift is not None:
                acc.add_centred_sums(g[k].n, g[k].s1, g[k].s2)
        total[k] = acc
    return total


def _average(acc: Mapping[str, GaussianAccumulator], refs: Mapping[str, _Reference]) -> float:
    pooled, _ = accumulator_stats({k: acc[k] for k in AVERAGE_KEYS if k in acc})
    fd = {k: refs[k].distance(*pooled[k]) for k in pooled if k in refs}
    avg = average_fd(fd)
    return float("nan") if avg is None else avg


def _reference_part(mu, sigma, part: Part) -> _Reference:
    mu, sigma = np.asarray(mu), np.asarray(sigma)
    if part != "all" and mu.shape == (WINDOW_FEATURE_DIM,):  # a 1807-d reference, one part's columns
        sl = FEATURE_SLICES[part]
        mu, sigma = mu[sl], sigma[sl, sl]
    return _Reference(mu, sigma)


def fd_jackknife(
    seqs: Sequence[MotionSequence],
    groups: Sequence[int],
    reference: Mapping[str, tuple],
    level: float = 0.95,
    part: Part = "all",
) -> dict:
    """The FD "Average" of the predictions (``fd_report``'s settings for predictions; ``part``'s
    features, the report's "all") and its jackknife interval over ``groups`` (N,) = each sequence's
    group 0..G-1 (G >= 3).

    Returns
    -------
    dict
        "FD" (all groups), "low", "high" (the interval at ``level``), "se", "replicates" (G,) (the FD
        less each group), "groups" (G).
    """
    num = max(groups, default=-1) + 1
    if num < 3:
        raise ValueError(f"the FD jackknife needs at least 3 groups, got {num}")
    refs = {k: _reference_part(*reference[k], part) for k in AVERAGE_KEYS if k in reference}
    by_group = grouped_feature_sums(seqs, groups, part=part)
    total = _summed(by_group)
    theta = _average(total, refs)
    reps = np.array([_average(_without(total, g), refs) for g in by_group])
    return {"FD": theta, "replicates": reps.tolist(), "groups": num} | jackknife_interval(theta, reps, level)


def jackknife_interval(theta: float, replicates: Sequence[float], level: float = 0.95) -> dict:
    """{"low", "high", "se"} of a statistic ``theta`` from its delete-one-group ``replicates`` (G,)."""
    r = np.asarray(replicates, np.float64)
    g = len(r)
    se = float(np.sqrt((g - 1) / g * np.sum((r - r.mean()) ** 2)))
    half = float(scipy_stats.t.ppf(0.5 + level / 2, g - 1)) * se
    return {"low": theta - half, "high": theta + half, "se": se}


def paired_jackknife(a: Mapping, b: Mapping, level: float = 0.95) -> dict:
    """FD_a - FD_b with its jackknife interval, from two ``fd_jackknife`` results of the same groups
    (their replicate g deletes the same sample index): {"diff", "low", "high", "se", "n"}."""
    ra, rb = np.asarray(a["replicates"], np.float64), np.asarray(b["replicates"], np.float64)
    if ra.shape != rb.shape:
        raise ValueError(f"the FD jackknifes have different groups: {len(ra)} and {len(rb)}")
    diff = float(a["FD"]) - float(b["FD"])
    return {"diff": diff} | jackknife_interval(diff, ra - rb, level) | {"n": float(len(ra))}
