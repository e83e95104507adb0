"""Diversity of a group of samples (method_spec.md section 3.5): APD_P, APD_T, APD_M, pure numpy.

Conventions: a group is the K samples of one (clip, object); by default only its successful samples
(``hoigen.eval.phases.success``) count. APD is the mean pairwise distance 2 sum_{i<j} d(i, j) /
(n (n - 1)); a group with fewer than two qualifying samples gives NaN (``mean_over_groups`` skips it).
Inputs in metres at 30 fps; positions are reported in cm, axes unitless, as the reference.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.sequence import MotionSequence
from hoigen.eval.curves import discrete_frechet, root_relative_pose
from hoigen.eval.phases import mid_interaction_frame, success, weights_list
from hoigen.geometry import planar


def pairwise_mean(items: Sequence, distance: Callable) -> float:
    """2 * sum_{i<j} distance(items[i], items[j]) / (n (n - 1)); NaN for n < 2."""
    n = len(items)
    if n < 2:
        return float("nan")
    total = sum(distance(items[i], items[j]) for i in range(n) for j in range(i + 1, n))
    return 2.0 * total / (n * (n - 1))


def _successful(seqs, weights, interaction_action, only_successful):
    wl = weights_list(seqs, weights)
    keep = [i for i, w in enumerate(wl) if not only_successful or success(w, interaction_action)]
    return [seqs[i] for i in keep], [wl[i] for i in keep]


def apd_pose(
    seqs: Sequence[MotionSequence],
    weights: Sequence[np.ndarray] | None = None,
    interaction_action: int | None = None,
    only_successful: bool = True,
) -> dict[str, float]:
    """APD_P of one (clip, object) group (method_spec 3.5).

    At each successful sample's t* (``mid_interaction_frame``): "pos" = mean pairwise L2 distance of
    the flattened root-relative joint positions (66 dims) in cm; "rot" = of the flattened root-relative
    forward/up axes (132 dims), unitless (the paper's APD_P). Pairwise mean 2 sum / (n (n - 1)).

    Returns
    -------
    dict
        "pos" (cm), "rot" (unitless), "n" (samples used); NaN values for n < 2.
    """
    seqs, wl = _successful(seqs, weights, interaction_action, only_successful)
    vecs = []
    for seq, w in zip(seqs, wl, strict=True):
        t = mid_interaction_frame(w, interaction_action)
        pos, axes = root_relative_pose(seq, np.array([t]))
        vecs.append((pos[0] * 100.0, axes[0]))
    return {
        "pos": pairwise_mean([v[0] for v in vecs], lambda x, y: float(np.linalg.norm(x - y))),
        "rot": pairwise_mean([v[1] for v in vecs], lambda x, y: float(np.linalg.norm(x - y))),
        "n": float(len(vecs)),
    }


def apd_trajectory(
    seqs: Sequence[MotionSequence],
    weights: Sequence[np.ndarray] | None = None,
    interaction_action: int | None = None,
    only_successful: bool = True,
    step: int = 30,
) -> dict[str, float]:
    """APD_T of one group (method_spec 3.5): mean pairwise discrete Fréchet distance of root trajectories.

    Each root track is subsampled every ``step`` frames (1 Hz at 30 fps, from frame 0) and expressed in
    the sequence's first root; "pos" compares the xz curves in cm (the paper's APD_T), "rot" the forward
    xz curves (unitless).

    Returns
    -------
    dict
        "pos" (cm), "rot" (unitless), "n"; NaN values for n < 2.
    """
    seqs, _ = _successful(seqs, weights, interaction_action, only_successful)
    rel = [planar.relative_root(s.root[0], s.root[::step]) for s in seqs]  # (n_k, 4) each
    return {
        "pos": pairwise_mean([r[:, :2] * 100.0 for r in rel], discrete_frechet),
        "rot": pairwise_mean([r[:, 2:] for r in rel], discrete_frechet),
        "n": float(len(rel)),
    }


def apd_motion(
    seqs: Sequence[MotionSequence],
    weights: Sequence[np.ndarray] | None = None,
    interaction_action: int | None = None,
    only_successful: bool = True,
    step: int = 30,
) -> float:
    """APD_M of one group (method_spec 3.5): mean pairwise discrete Fréchet distance of 1 Hz motion curves.

    Per sampled frame (every ``step`` frames from 0) the 133-d vector [pelvis height above the floor in
    metres (the root-relative pelvis position with x and z zeroed) | 22 joints' root-relative forward and
    up axes (132, unitless)].

    Returns
    -------
    float
        Mixed units (metres and unitless, as the reference); NaN for fewer than 2 samples.
    """
    seqs, _ = _successful(seqs, weights, interaction_action, only_successful)
    curves = []
    for s in seqs:
        frames = np.arange(0, s.num_frames, step)
        _, axes = root_relative_pose(s, frames)
        curves.append(np.concatenate([s.positions[frames, sk.PELVIS, 1:2], axes], axis=-1))  # (n, 133)
    return pairwise_mean(curves, discrete_frechet)


def mean_over_groups(values: Sequence[float]) -> float:
    """Mean of per-group values ignoring NaN (groups with < 2 successful samples); NaN if none."""
    v = np.asarray(values, dtype=np.float64)
    return float(np.nanmean(v)) if np.any(np.isfinite(v)) else float("nan")
