"""Windowed motion features and their Gaussian Fréchet distance, FD (method_spec.md section 3.4a), pure numpy.

Conventions: right-handed, +Y up, metres, 30 fps. Roots are planar (x, z, fx, fz) 4-vectors
(``hoigen.geometry.planar``); a joint's forward / up axes are its rotation's local -Z / +Y
(``hoigen.geometry.rotations.mat_to_forward_up``). A frame's window feature (1807-d) is expressed in
that frame's root, so it is invariant to a rigid motion of the whole sequence about +Y. Statistics
are float64 (mu (D,), sigma (D, D)); FD is in squared feature units (metres^2 and unitless mixed, as
the reference). Phases come from ``hoigen.eval.phases``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from scipy import linalg

from hoigen.data import skeleton as sk
from hoigen.data.features import TRAJ_OFFSETS, extended_roots
from hoigen.data.sequence import MotionSequence
from hoigen.eval.phases import (
    LIEDOWN,
    PHASES,
    interaction_action_of,
    phase_segments,
    segment_frames,
    weights_list,
)
from hoigen.geometry import planar
from hoigen.geometry.rotations import mat_to_forward_up

NUM_OFFSETS = len(TRAJ_OFFSETS)  # 13 window samples, -30..+30 frames step 5
TRAJ_SAMPLE_DIM, POSE_SAMPLE_DIM = 4, 3 + sk.NUM_BODY_JOINTS * 6  # 4 and 135 per window sample
TRAJ_FEATURE_DIM = NUM_OFFSETS * TRAJ_SAMPLE_DIM  # 52
POSE_FEATURE_DIM = NUM_OFFSETS * POSE_SAMPLE_DIM  # 1755
WINDOW_FEATURE_DIM = TRAJ_FEATURE_DIM + POSE_FEATURE_DIM  # 1807
FEATURE_SLICES: dict[str, slice] = {
    "traj": slice(0, TRAJ_FEATURE_DIM),
    "pose": slice(TRAJ_FEATURE_DIM, WINDOW_FEATURE_DIM),
    "all": slice(0, WINDOW_FEATURE_DIM),
}

Part = Literal["pose", "traj", "all"]


# ------------------------------------------------------------------------------ windowed features (3.4a)
def windowed_features(
    seq: MotionSequence | tuple[np.ndarray, np.ndarray, np.ndarray],
    boundary: Literal["repeat", "mirror"] = "repeat",
) -> np.ndarray:
    """Per-frame 1807-d window feature of the FID-style FD (method_spec 3.4a).

    For frame j and each of the 13 offsets o in -30..+30 step 5 (k = j + o clamped to [0, T - 1]):

    - traj (4): root k in root j's frame, planar (x, z, fx, fz), metres / unitless;
    - pose (135): pelvis position at k in root j's frame (3, metres), then per joint (22, body order)
      its forward axis (3) and up axis (3) at k rotated into root j's frame.

    Layout: ``[13 x traj 4 | 13 x pose 135]``, offsets in increasing order; ``FEATURE_SLICES`` gives
    the "traj" (0:52), "pose" (52:1807) and "all" (0:1807) columns. The features are invariant to a
    rigid motion of the whole sequence about +Y.

    Parameters
    ----------
    seq : MotionSequence or (root (T, 4), positions (T, 22, 3), rotations (T, 22, 3, 3))
        World-frame motion.
    boundary : {"repeat", "mirror"}
        Roots outside the sequence: "repeat" holds the end frames (the predictions' clamping); "mirror"
        point-mirrors about the ends like the exported training windows (``features.extended_roots``).
        Poses always repeat the end frames.

    Returns
    -------
    np.ndarray
        (T, 1807) float64.
    """
    if boundary not in ("repeat", "mirror"):
        raise ValueError(f"boundary must be 'repeat' or 'mirror', got {boundary!r}")
    if isinstance(seq, MotionSequence):
        root, positions, rotations = seq.root, seq.positions, seq.rotations
    else:
        root, positions, rotations = seq
    root = planar.normalize_root(np.asarray(root, dtype=np.float64))
    T = len(root)
    k = np.arange(T)[:, None] + TRAJ_OFFSETS[None, :]  # (T, 13)
    kc = np.clip(k, 0, T - 1)
    ref = np.broadcast_to(root[:, None, :], (T, NUM_OFFSETS, 4))  # (T, 13, 4) root j
    traj = planar.relative_root(ref, extended_roots(root, k, boundary))  # (T, 13, 4)
    fwd, up = mat_to_forward_up(np.asarray(rotations, dtype=np.float64))  # (T, 22, 3) each
    pelvis = planar.world_to_root(np.asarray(positions, dtype=np.float64)[kc, :1], ref)  # (T, 13, 1, 3)
    axes = np.stack(
        [planar.vectors_to_root(fwd[kc], ref), planar.vectors_to_root(up[kc], ref)], axis=-2
    )  # (T, 13, 22, 2, 3)
    pose = np.concatenate(
        [pelvis.reshape(T, NUM_OFFSETS, 3), axes.reshape(T, NUM_OFFSETS, -1)], axis=-1
    )  # (T, 13, 135)
    return np.concatenate([traj.reshape(T, -1), pose.reshape(T, -1)], axis=-1)  # (T, 1807)


# --------------------------------------------------------------------------------- Gaussian FD (3.4a)
def gaussian_stats(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of (N, D) features -> ((D,), (D, D)) float64 (unbiased, ``np.cov`` ddof 1)."""
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"need (N >= 2, D) features, got shape {x.shape}")
    return x.mean(axis=0), np.atleast_2d(np.cov(x, rowvar=False))


class GaussianAccumulator:
    """Streaming mean / covariance of many (N_i, D) feature batches (shifted sums, float64).

    ``add(x)`` with (N, D) rows; ``stats()`` -> ((D,), (D, D)) equal to ``gaussian_stats`` of all rows.
    Sums are taken about ``shift`` (default: the first batch's mean) to limit cancellation.
    """

    def __init__(self, shift: np.ndarray | None = None) -> None:
        self.n, self.shift, self.s1, self.s2 = 0, None, None, None
        if shift is not None:
            self._start(np.asarray(shift, dtype=np.float64))

    def _start(self, shift: np.ndarray) -> None:
        self.shift = shift
        self.s1 = np.zeros_like(shift)
        self.s2 = np.zeros((len(shift), len(shift)))

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        if len(x) == 0:
            return
        if self.shift is None:
            self._start(x.mean(axis=0))
        c = x - self.shift  # (N, D)
        self.add_centred_sums(len(x), c.sum(axis=0), c.T @ c)

    def add_centred_sums(self, n: int, s1: np.ndarray, s2: np.ndarray) -> None:
        """Add n rows given by their sums about ``shift``: sum (x - shift) (D,), sum outer (D, D)."""
        self.n += n
        self.s1 += s1
        self.s2 += s2

    def stats(self) -> tuple[np.ndarray, np.ndarray]:
        if self.n < 2:
            raise ValueError(f"need at least 2 rows, got {self.n}")
        m = self.s1 / self.n
        sigma = (self.s2 - self.n * np.outer(m, m)) / (self.n - 1)
        return self.shift + m, 0.5 * (sigma + sigma.T)


def psd_sqrt(sigma: np.ndarray) -> np.ndarray:
    """The symmetric square root (D, D) of a covariance (D, D), negative rounding eigenvalues clipped."""
    w, v = np.linalg.eigh(sigma)
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def reference_part(
    mu: np.ndarray, sigma: np.ndarray, part: Part, key: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """A reference Gaussian's ``part`` columns: from 1807-d statistics, or as they are when they hold
    that part only (ValueError for any other size)."""
    mu, sigma = np.asarray(mu), np.asarray(sigma)
    sl = FEATURE_SLICES[part]
    if mu.shape == (WINDOW_FEATURE_DIM,):
        return mu[sl], sigma[sl, sl]
    if mu.shape != (sl.stop - sl.start,):
        raise ValueError(
            f"reference {key!r} for {part!r} must be 1807-d or {sl.stop - sl.start}-d, "
            f"got mean shape {mu.shape}"
        )
    return mu, sigma


def frechet_distance(
    mu1: np.ndarray,
    sigma1: np.ndarray,
    mu2: np.ndarray,
    sigma2: np.ndarray,
    eps: float = 1e-6,
    method: Literal["sqrtm", "eigh"] = "sqrtm",
    sqrt1: np.ndarray | None = None,
) -> float:
    """Fréchet distance of two Gaussians: ||mu1 - mu2||^2 + Tr(S1 + S2 - 2 (S1 S2)^(1/2)) (method_spec 3.4a).

    ``method="sqrtm"`` follows pytorch-fid: ``scipy.linalg.sqrtm(S1 @ S2)``; if that is not finite, both
    covariances get ``eps`` * I added and it is retried; a complex result is accepted when the imaginary
    part of its diagonal is below 1e-3 (numerical noise of nearly singular products) and its real part
    is used, else ValueError. ``method="eigh"`` computes Tr((S1 S2)^(1/2)) as the sum of square roots of the
    (clipped) eigenvalues of S1^(1/2) S2 S1^(1/2), which is symmetric: always real, no fallback needed.

    Parameters
    ----------
    mu1, mu2 : (D,) means; sigma1, sigma2 : (D, D) covariances, in the features' units.
    sqrt1 : (D, D) ``psd_sqrt(sigma1)``, where already known (``method="eigh"`` only): one
        factorisation for many distances to the same Gaussian.

    Returns
    -------
    float
        Squared feature units; >= 0 up to rounding, returned as computed (no clipping). With singular
        covariances (window features of smooth motion are rank-deficient) the rounding error of the
        matrix square root is about D sqrt(machine eps) max-eigenvalue, e.g. -1e-7 for a set against
        itself.
    """
    mu1, mu2 = np.atleast_1d(np.asarray(mu1, np.float64)), np.atleast_1d(np.asarray(mu2, np.float64))
    s1, s2 = np.atleast_2d(np.asarray(sigma1, np.float64)), np.atleast_2d(np.asarray(sigma2, np.float64))
    if mu1.shape != mu2.shape or s1.shape != s2.shape or s1.shape != (len(mu1), len(mu1)):
        raise ValueError(f"shape mismatch: {mu1.shape}, {mu2.shape}, {s1.shape}, {s2.shape}")
    diff = mu1 - mu2
    if method == "eigh":
        r1 = psd_sqrt(s1) if sqrt1 is None else sqrt1  # S1^(1/2)
        m = r1 @ s2 @ r1
        tr_covmean = float(np.sum(np.sqrt(np.clip(np.linalg.eigvalsh(0.5 * (m + m.T)), 0.0, None))))
    elif method == "sqrtm":
        with warnings.catch_warnings():  # singular products are expected (rank-deficient features)
            warnings.simplefilter("ignore", linalg.LinAlgWarning)
            covmean = linalg.sqrtm(s1 @ s2)
            if not np.all(np.isfinite(covmean)):
                offset = np.eye(len(mu1)) * eps
                covmean = linalg.sqrtm((s1 + offset) @ (s2 + offset))
        if np.iscomplexobj(covmean):
            imag = np.max(np.abs(np.diagonal(covmean).imag))
            if imag > 1e-3:
                raise ValueError(f"sqrtm has a large imaginary component {imag:.3g}")
            covmean = covmean.real
        tr_covmean = float(np.trace(covmean))
    else:
        raise ValueError(f"method must be 'sqrtm' or 'eigh', got {method!r}")
    return float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * tr_covmean)


def _actions_list(weights: list[np.ndarray], interaction_actions) -> list[int]:
    if interaction_actions is None or isinstance(interaction_actions, (int, np.integer)):
        return [
            interaction_action_of(w) if interaction_actions is None else int(interaction_actions)
            for w in weights
        ]
    if len(interaction_actions) != len(weights):
        raise ValueError(f"{len(interaction_actions)} interaction actions for {len(weights)} sequences")
    return [
        interaction_action_of(w) if a is None else int(a)
        for w, a in zip(weights, interaction_actions, strict=True)
    ]


@dataclass(frozen=True)
class Pooling:
    """How a sequence's window features are pooled into the FD keys (method_spec 3.4a): the phases of
    ``phase_segments(threshold, expand, cap)``, the frames outside [drop, T - drop) discarded, the
    windows' boundary rule (``windowed_features``) and the columns kept (``part``)."""

    threshold: float = 0.5
    expand: int = 30
    cap: int = 60
    drop: int = 30
    boundary: Literal["repeat", "mirror"] = "repeat"
    part: Part = "all"


# the reference's settings: predictions (phases capped at 60 frames, the first and last 30 dropped,
# roots clamped) and the ground truth (capped at 120, nothing dropped, roots mirrored)
PREDICTION_POOLING = Pooling()
REFERENCE_POOLING = Pooling(cap=120, drop=0, boundary="mirror")
FD_KEYS = ("overall", "approach", "interaction", "leave", "interaction_sit", "interaction_liedown")


def phase_feature_stats(
    seqs: Sequence[MotionSequence],
    weights: Sequence[np.ndarray] | None = None,
    interaction_actions: int | Sequence[int | None] | None = None,
    pooling: Pooling = PREDICTION_POOLING,
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict[str, int]]:
    """Gaussian statistics of the pooled 1807-d window features per phase (method_spec 3.4a).

    Features are computed on each whole sequence, then frames outside [``drop``, T - ``drop``) are
    discarded and the rest pooled into ``FD_KEYS``: "overall" (every kept frame), the three phases of
    ``phase_segments(threshold, expand, cap)``, and the interaction frames split by the sequence's
    interaction action ("interaction_sit", "interaction_liedown": the reference's FID_Sit /
    FID_Liedown); the settings are ``pooling``'s (``PREDICTION_POOLING`` or ``REFERENCE_POOLING``), whose
    ``part`` keeps only that part's columns (``FEATURE_SLICES``; cheaper than "all").

    Returns
    -------
    stats : dict
        key -> (mu (D,), sigma (D, D)), D = 1807 for "all"; only keys with at least 2 frames.
    counts : dict
        key -> number of pooled frames (all keys).
    """
    (acc,) = grouped_feature_sums(seqs, [0] * len(seqs), weights, interaction_actions, pooling)
    return accumulator_stats(acc)


def accumulator_stats(acc: Mapping[str, GaussianAccumulator]):
    """(key -> (mu, sigma) of the keys with at least 2 rows, key -> rows) of per-key accumulators."""
    return {k: v.stats() for k, v in acc.items() if v.n >= 2}, {k: v.n for k, v in acc.items()}


def grouped_feature_sums(
    seqs: Sequence[MotionSequence],
    groups: Sequence[int],
    weights: Sequence[np.ndarray] | None = None,
    interaction_actions: int | Sequence[int | None] | None = None,
    pooling: Pooling = PREDICTION_POOLING,
) -> list[dict[str, GaussianAccumulator]]:
    """``phase_feature_stats``' pooled sums, kept apart per group: ``groups`` (N,) gives each sequence's
    group 0..G-1; returns G dicts ``FD_KEYS`` -> ``GaussianAccumulator``, all about one shift (the
    first sequence's kept-frame mean), so that the sums of groups add and subtract."""
    wl = weights_list(seqs, weights)
    num_groups = max(groups, default=-1) + 1
    shift = None
    out = [{} for _ in range(num_groups)]
    for seq, w, a, g in zip(seqs, wl, _actions_list(wl, interaction_actions), groups, strict=True):
        f = windowed_features(seq, pooling.boundary)[:, FEATURE_SLICES[pooling.part]]  # (T, D)
        T = len(f)
        keep = np.zeros(T, bool)
        keep[pooling.drop : T - pooling.drop] = True
        if shift is None and keep.any():  # one shift for all keys and groups
            shift = f[keep].mean(axis=0)
            out = [{k: GaussianAccumulator(shift) for k in FD_KEYS} for _ in range(num_groups)]
        # 1. key membership per frame (T, K), then each distinct membership once (frames are in 1-3 keys)
        member = np.zeros((T, len(FD_KEYS)), bool)
        member[:, 0] = True
        seg = phase_segments(w, a, pooling.threshold, pooling.expand, pooling.cap)
        for i, p in enumerate(PHASES, start=1):
            member[segment_frames(seg[p]), i] = True
        member[:, FD_KEYS.index("interaction_liedown" if a == LIEDOWN else "interaction_sit")] = member[:, 2]
        member &= keep[:, None]
        classes, inverse = np.unique(member, axis=0, return_inverse=True)
        for c, mask in enumerate(classes):
            if not mask.any():
                continue
            x = f[inverse.ravel() == c] - shift  # (n, D)
            sums = (len(x), x.sum(axis=0), x.T @ x)
            for k in np.flatnonzero(mask):
                out[g][FD_KEYS[k]].add_centred_sums(*sums)
    if shift is None:
        out = [{k: GaussianAccumulator() for k in FD_KEYS} for _ in range(num_groups)]
    return out


def average_fd(fd: Mapping[str, float], prefix: str = "") -> float | None:
    """The reference's "Average" of per-key FDs (``prefix + key``): [approach + leave + (liedown + 5 sit)
    / 6] / 3 (5 Sit clips and 1 Liedown clip); where the predictions have no liedown or no sit frames,
    the whole-interaction FD stands in for that term (a method that never lies down must not skip it).
    None when approach, leave or interaction is missing."""
    a, lv, inter = (fd.get(prefix + k) for k in ("approach", "leave", "interaction"))
    if a is None or lv is None or inter is None:
        return None
    lie = fd.get(prefix + "interaction_liedown", inter)
    sit = fd.get(prefix + "interaction_sit", inter)
    return (a + lv + (lie + 5.0 * sit) / 6.0) / 3.0


def fd_report(
    pred_seqs: Sequence[MotionSequence],
    ref_mu_sigma_by_key: Mapping[str, tuple[np.ndarray, np.ndarray]],
    parts: Sequence[Part] = ("pose", "traj", "all"),
    weights: Sequence[np.ndarray] | None = None,
    interaction_actions: int | Sequence[int | None] | None = None,
    pooling: Pooling = PREDICTION_POOLING,
    method: Literal["sqrtm", "eigh"] = "sqrtm",
) -> dict[str, float]:
    """FID-style FD of predicted sequences against reference statistics (method_spec 3.4a).

    The predictions' features are pooled as in ``phase_feature_stats`` with ``pooling`` (default: the
    reference's prediction settings; its ``part`` is replaced by what ``parts`` need). For each key of
    ``FD_KEYS`` present in both the references and the predictions (>= 2 frames) and each part, FD =
    ``frechet_distance`` on that part's columns (the marginal of the 1807-d Gaussian: ``mu[sl]``,
    ``sigma[sl, sl]``).

    Parameters
    ----------
    pred_seqs : sequence of MotionSequence
    ref_mu_sigma_by_key : mapping
        ``FD_KEYS`` name -> (mu (1807,), sigma (1807, 1807)) of the ground truth, e.g. from
        ``phase_feature_stats(gt_seqs, pooling=REFERENCE_POOLING)``; statistics of one part only
        (52-d traj or 1755-d pose, a ``Pooling`` of that ``part``) are accepted for that part.
    parts : subset of ("pose", "traj", "all").

    Returns
    -------
    dict
        ``"<part>/<key>"`` -> FD (squared feature units: metres^2 and unitless mixed, as the
        reference); plus ``"<part>/average"`` = [approach + leave + (liedown + 5 sit) / 6] / 3 (the
        reference's "Average", 5 Sit clips and 1 Liedown clip; where the predictions have no liedown
        or no sit frames, the whole-interaction FD replaces that term); and
        ``"frames/<key>"`` -> pooled predicted frames.
    """
    for p in parts:
        if p not in FEATURE_SLICES:
            raise ValueError(f"unknown part {p!r}; expected one of {sorted(FEATURE_SLICES)}")
    pooled: Part = parts[0] if len(set(parts)) == 1 else "all"  # accumulate only the columns needed
    pred, counts = phase_feature_stats(pred_seqs, weights, interaction_actions, replace(pooling, part=pooled))
    start = FEATURE_SLICES[pooled].start
    out: dict[str, float] = {f"frames/{k}": float(n) for k, n in counts.items()}
    for part in parts:
        sl = FEATURE_SLICES[part]
        own = slice(sl.start - start, sl.stop - start)  # the part's columns in the pooled features
        for key in FD_KEYS:
            if key not in pred or key not in ref_mu_sigma_by_key:
                continue
            m1, s1 = pred[key]
            m2, s2 = reference_part(*ref_mu_sigma_by_key[key], part, key)
            out[f"{part}/{key}"] = frechet_distance(m1[own], s1[own, own], m2, s2, method=method)
        avg = average_fd(out, f"{part}/")
        if avg is not None:
            out[f"{part}/average"] = avg
    return out
