"""A 95 % interval for the FD: a delete-one-group jackknife over the sample index.

The other metrics are bootstrapped per sample (``hoigen.eval.bootstrap``); the FD is one number of
pooled 1807-d window features, so each bootstrap replicate would need the pooled covariances again
(26 MB of sums per sequence and phase) and four 1807 x 1807 eigen-decompositions (about 1.5 s each
on the 2-core CPU). The jackknife needs one replicate per group instead:

- group g = sample g of every clip (10 groups of 7 sequences on the held-out split): a replicate keeps
  every clip, and method A's group g pairs with method B's (the same seeds, hence the same starts and
  goals: the pairing of ``hoigen.eval.protocol.paired_differences``);
- replicate theta_(g) = the FD of the pooled features of the other groups (their sums add);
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
    GaussianAccumulator,
    Part,
    Pooling,
    accumulator_stats,
    average_fd,
    frechet_distance,
    grouped_feature_sums,
    psd_sqrt,
    reference_part,
)

AVERAGE_KEYS = ("approach", "leave", "interaction", "interaction_sit", "interaction_liedown")


class _Reference:
    """One key's reference Gaussian with its square root, factorised once for all replicates."""

    def __init__(self, mu: np.ndarray, sigma: np.ndarray):
        self.mu, self.sigma = np.asarray(mu, np.float64), np.asarray(sigma, np.float64)
        self.root = psd_sqrt(self.sigma)

    def distance(self, mu: np.ndarray, sigma: np.ndarray) -> float:
        """FD of N(mu, sigma) to this Gaussian (``frechet_distance(method="eigh")``, the reference first,
        so that its square root is the one reused)."""
        return frechet_distance(self.mu, self.sigma, mu, sigma, method="eigh", sqrt1=self.root)


def _pooled(groups: Sequence[Mapping[str, GaussianAccumulator]]) -> dict[str, GaussianAccumulator]:
    """Per key of the "Average": the sums of ``groups`` added (they share one shift)."""
    total = {}
    for k in AVERAGE_KEYS:
        acc = GaussianAccumulator(groups[0][k].shift)
        for g in groups:
            if g[k].n:
                acc.add_centred_sums(g[k].n, g[k].s1, g[k].s2)
        total[k] = acc
    return total


def _average(acc: Mapping[str, GaussianAccumulator], refs: Mapping[str, _Reference]) -> float:
    pooled, _ = accumulator_stats(acc)
    fd = {k: refs[k].distance(*pooled[k]) for k in pooled if k in refs}
    avg = average_fd(fd)
    return float("nan") if avg is None else avg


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
    refs = {k: _Reference(*reference_part(*reference[k], part, k)) for k in AVERAGE_KEYS if k in reference}
    by_group = grouped_feature_sums(seqs, groups, pooling=Pooling(part=part))
    theta = _average(_pooled(by_group), refs)
    reps = np.array([_average(_pooled(by_group[:g] + by_group[g + 1 :]), refs) for g in range(num)])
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
