"""Curve distances between motions (method_spec.md sections 3.4b and 3.5): the discrete Fréchet distance
of two polylines and the per-phase curve distances of a prediction to its ground truth, pure numpy.

Conventions: right-handed, +Y up; inputs in metres at 30 fps; roots are planar (x, z, fx, fz)
4-vectors (``hoigen.geometry.planar``); a joint's forward / up axes are its rotation's local -Z / +Y.
Curve points are compared with the Euclidean metric in the unit stated per curve (positions in cm,
axes unitless); an empty phase gives NaN.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import cdist

from hoigen.data.sequence import MotionSequence
from hoigen.eval.phases import action_weights, interaction_action_of, phase_segments, segment_frames
from hoigen.geometry import planar
from hoigen.geometry.rotations import mat_to_forward_up


def discrete_frechet(a: np.ndarray, b: np.ndarray) -> float:
    """Discrete Fréchet distance of two polylines (Eiter & Mannila 1994), Euclidean point metric.

    Dynamic programme c(i, j) = max(d(i, j), min(c(i-1, j), c(i-1, j-1), c(i, j-1))), c(0, 0) = d(0, 0);
    the result is c(N-1, M-1). The cells of one anti-diagonal i + j = s depend only on the two previous
    anti-diagonals, so each anti-diagonal is one vectorised step (N + M - 1 steps, O(N M) memory).

    Parameters
    ----------
    a : (N, D) or (N,) points; b : (M, D) or (M,) points (same D, any unit).

    Returns
    -------
    float
        In the points' unit.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if len(a) == 0 or len(b) == 0 or a.shape[1] != b.shape[1]:
        raise ValueError(f"need non-empty curves of the same dimension, got {a.shape}, {b.shape}")
    N, M = len(a), len(b)
    d = cdist(a, b)  # (N, M) point distances
    c = np.full((N + 1, M + 1), np.inf)  # c[i + 1, j + 1] = cell (i, j); row / column 0 are walls
    c[0, 0] = 0.0
    for s in range(N + M - 1):
        i = np.arange(max(0, s - M + 1), min(N - 1, s) + 1)
        j = s - i
        prev = np.minimum(np.minimum(c[i, j + 1], c[i, j]), c[i + 1, j])
        c[i + 1, j + 1] = np.maximum(d[i, j], prev)
    return float(c[N, M])


def root_relative_pose(seq: MotionSequence, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and axes of some frames, each in its own frame's root.

    Parameters
    ----------
    seq : MotionSequence
    frames : (n,) int frame indices.

    Returns
    -------
    positions : (n, 66) float64
        Root-relative joint positions, metres, 22 joints x (x, y, z).
    axes : (n, 132) float64
        Root-relative joint forward and up axes, unitless, 22 joints x (forward 3, up 3).
    """
    root = seq.root[frames]
    pos = planar.world_to_root(seq.positions[frames], root)  # (n, 22, 3)
    fwd, up = mat_to_forward_up(seq.rotations[frames])  # (n, 22, 3) each
    axes = np.stack([planar.vectors_to_root(fwd, root), planar.vectors_to_root(up, root)], axis=-2)
    return pos.reshape(len(frames), -1), axes.reshape(len(frames), -1)  # (n, 66), (n, 132)


def curve_distances(
    pred: MotionSequence,
    gt: MotionSequence,
    phases: Sequence[str] = ("approach", "leave"),
    pred_weights: np.ndarray | None = None,
    gt_weights: np.ndarray | None = None,
    interaction_action: int | None = None,
    threshold: float = 0.9,
    expand: int = 0,
    pred_cap: int = 60,
    gt_cap: int = 60,
    step: int = 1,
) -> dict[str, float]:
    """Per-sequence discrete Fréchet curve distances to the matching GT sequence (method_spec 3.4b).

    Both sequences are segmented with ``phase_segments`` (same threshold / expand, caps ``pred_cap`` and
    ``gt_cap``; the interaction action defaults to the GT's) and, per phase, the frames (every ``step``-th)
    are compared as curves of:

    - "position": root-relative joint positions, 66 dims, cm;
    - "rotation": root-relative joint forward/up axes, 132 dims, unitless;
    - "traj_pos": root xz relative to the GT's first-frame root, cm;
    - "traj_rot": root forward xz relative to the GT's first-frame root, unitless.

    The reference's thresholds for this variant are not documented; ours default to the sliding ones
    (0.9, no expansion), and both sides use cap 60 (compute.py segments both with ``split_sequence``;
    the 120 cap belongs to the FID statistics of calculate_fid.py). Position and forward of the
    trajectory are separate curves (as APD_T's rows).

    Returns
    -------
    dict
        ``"<phase>/<kind>"`` -> distance (NaN where either phase is empty).
    """
    gw = action_weights(gt.labels if gt_weights is None else gt_weights)
    pw = action_weights(pred.labels if pred_weights is None else pred_weights)
    a = interaction_action_of(gw) if interaction_action is None else int(interaction_action)
    seg_p = phase_segments(pw, a, threshold, expand, pred_cap)
    seg_g = phase_segments(gw, a, threshold, expand, gt_cap)
    origin = gt.root[0]

    def curves(seq, frames):
        pos, axes = root_relative_pose(seq, frames)
        rel = planar.relative_root(origin, seq.root[frames])  # (n, 4)
        return {
            "position": pos * 100.0,
            "rotation": axes,
            "traj_pos": rel[:, :2] * 100.0,
            "traj_rot": rel[:, 2:],
        }

    out = {}
    for p in phases:
        fp, fg = segment_frames(seg_p[p])[::step], segment_frames(seg_g[p])[::step]
        if len(fp) == 0 or len(fg) == 0:
            out.update({f"{p}/{k}": float("nan") for k in ("position", "rotation", "traj_pos", "traj_rot")})
            continue
        cp, cg = curves(pred, fp), curves(gt, fg)
        out.update({f"{p}/{k}": discrete_frechet(cp[k], cg[k]) for k in cp})
    return out
