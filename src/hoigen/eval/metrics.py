"""Evaluation metrics of the HGHOI protocol (method_spec.md section 3), pure numpy.

Conventions: right-handed, +Y up, the floor is y = 0; inputs in metres, seconds, 30 fps; roots are planar
(x, z, fx, fz) 4-vectors (``hoigen.geometry.planar``); a joint's forward / up axes are its rotation's
local -Z / +Y (``hoigen.geometry.rotations.mat_to_forward_up``). SDF sign: positive INSIDE the object
(``hoigen.geometry.object_field``). Every function states the units of what it returns; as in the
reference, positions in the reported metrics are centimetres, angles degrees, axes unitless.

Input of the sequence metrics is a ``hoigen.data.sequence.MotionSequence``. Its ``labels`` (T,) int are
turned into one-hot action weights (``action_weights``); soft weights (T, 5) can be passed wherever a
function takes ``weights``. Phases are always recomputed from the weights with the protocol's thresholds
(``phase_segments``); ``MotionSequence.phases`` is not read.

Frame ranges are inclusive ``(first, last)`` pairs as in ``MotionSequence.phases``; an empty range is
``(a, a - 1)``. Group metrics (APD) return NaN when fewer than two samples qualify; sliding and curve
distances return NaN on empty frame sets; aggregate with ``np.nanmean``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import linalg
from scipy.spatial.distance import cdist

from hoigen.data import skeleton as sk
from hoigen.data.features import TRAJ_OFFSETS, extended_roots
from hoigen.data.sequence import MotionSequence
from hoigen.geometry import planar
from hoigen.geometry.rotations import mat_to_forward_up

NUM_ACTIONS = 5
SIT, LIEDOWN = 3, 4  # indices into hoigen.data.clips.ACTIONS
PHASES = ("approach", "interaction", "leave")
REACH_THRESHOLD = 0.7  # max interaction style needed to count as reached (3.3)
LEFT_THRESHOLD = 0.3  # last-frame style below which the character has left (3.3)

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
# bones: (parent, child) for every non-root joint of the 22-joint tree
BONES = np.stack([sk.BODY_PARENTS[1:], np.arange(1, sk.NUM_BODY_JOINTS)], axis=-1)  # (21, 2)
FOOT_JOINTS = (sk.LEFT_FOOT, sk.RIGHT_FOOT)  # 4, 8 (1.1)

Part = Literal["pose", "traj", "all"]


# ---------------------------------------------------------------------------------------- phases (3.3)
def action_weights(labels_or_weights: np.ndarray) -> np.ndarray:
    """Per-frame action weights.

    Parameters
    ----------
    labels_or_weights : np.ndarray
        (T,) int action indices (-1 = none) or (T, 5) float weights (returned as float64).

    Returns
    -------
    np.ndarray
        (T, 5) float64; one-hot rows for labels, zeros for -1.
    """
    x = np.asarray(labels_or_weights)
    if x.ndim == 2 and x.shape[1] == NUM_ACTIONS:
        return x.astype(np.float64)
    if x.ndim != 1:
        raise ValueError(f"expected (T,) labels or (T, 5) weights, got shape {x.shape}")
    w = np.zeros((len(x), NUM_ACTIONS))
    valid = x >= 0
    w[np.nonzero(valid)[0], x[valid].astype(np.int64)] = 1.0
    return w


def interaction_action_of(labels_or_weights: np.ndarray) -> int:
    """The interaction label (3.3): Liedown (4) if any frame has Liedown weight >= 0.5, else Sit (3)."""
    return LIEDOWN if np.any(action_weights(labels_or_weights)[:, LIEDOWN] >= 0.5) else SIT


def _style(labels_or_weights, interaction_action: int | None) -> np.ndarray:
    w = action_weights(labels_or_weights)
    a = interaction_action_of(w) if interaction_action is None else int(interaction_action)
    if not 0 <= a < NUM_ACTIONS:
        raise ValueError(f"interaction_action must be an action index 0..4, got {interaction_action}")
    if len(w) == 0:
        raise ValueError("empty sequence")
    return w[:, a]


def phase_segments(
    labels_or_weights: np.ndarray,
    interaction_action: int | None = None,
    threshold: float = 0.9,
    expand: int = 0,
    cap: int = 60,
) -> dict[str, tuple[int, int]]:
    """Approach / interaction / leave frame ranges of one sequence (method_spec 3.3, ``split_sequence``).

    With s = the interaction style per frame and m = max(s):

    1. if m < 0.7 (never reached the interaction) all three phases are the whole sequence;
    2. interaction frames are those with s >= ``threshold`` * m; t1 / t2 = the first / last of them,
       widened by ``expand`` frames each side (clamped to the sequence), then t2 capped so that at least
       ``cap`` frames follow it (t2 <= T - 1 - cap, but never below t1);
    3. if the last frame's style is > 0.3 (never left) leave = interaction = (t1, T - 1);
    4. else approach = (0, t1 - 1), interaction = (t1, t2), leave = (t2 + 1, T - 1).

    Protocol settings: ``threshold=0.9, expand=0`` for sliding and t*; ``threshold=0.5, expand=30`` for
    the FD features; ``cap=60`` for predictions, 120 for ground truth.

    Parameters
    ----------
    labels_or_weights : np.ndarray
        (T,) int labels or (T, 5) action weights.
    interaction_action : int, optional
        3 (Sit) or 4 (Liedown); default ``interaction_action_of`` the track.

    Returns
    -------
    dict
        ``approach``, ``interaction``, ``leave`` -> inclusive (first, last) frames; empty = (a, a - 1).
    """
    s = _style(labels_or_weights, interaction_action)
    T = len(s)
    m = float(s.max())
    if m < REACH_THRESHOLD:
        return {p: (0, T - 1) for p in PHASES}
    hit = np.flatnonzero(s >= threshold * m)
    t1 = max(0, int(hit[0]) - expand)
    t2 = min(T - 1, int(hit[-1]) + expand)
    t2 = max(min(t2, T - 1 - cap), t1)
    if s[-1] > LEFT_THRESHOLD:
        return {"approach": (0, t1 - 1), "interaction": (t1, T - 1), "leave": (t1, T - 1)}
    return {"approach": (0, t1 - 1), "interaction": (t1, t2), "leave": (t2 + 1, T - 1)}


def segment_frames(segment: tuple[int, int]) -> np.ndarray:
    """Inclusive (first, last) -> (n,) int64 frame indices (n = 0 for an empty range)."""
    return np.arange(segment[0], segment[1] + 1, dtype=np.int64)


def mid_interaction_frame(
    labels_or_weights: np.ndarray,
    interaction_action: int | None = None,
    threshold: float = 0.9,
    max_frames: int = 240,
    back: int = 120,
) -> int:
    """Mid-interaction frame t* (method_spec 3.3, ``find_interaction_t``).

    t* = the midpoint (rounded down) of the first and last frames with style >= ``threshold`` * max; if
    more than ``max_frames`` frames qualify, t* = last - ``back`` (clamped to >= 0). A sequence whose style
    is 0 everywhere qualifies on every frame, as in the reference.

    Returns
    -------
    int
        Frame index in [0, T).
    """
    s = _style(labels_or_weights, interaction_action)
    hit = np.flatnonzero(s >= threshold * s.max())
    first, last = int(hit[0]), int(hit[-1])
    if len(hit) > max_frames:
        return max(0, last - back)
    return (first + last) // 2


def success(labels_or_weights: np.ndarray, interaction_action: int | None = None) -> bool:
    """Success (method_spec 3.3): max interaction style > 0.7 and last-frame style < 0.3."""
    s = _style(labels_or_weights, interaction_action)
    return bool(s.max() > REACH_THRESHOLD and s[-1] < LEFT_THRESHOLD)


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


def frechet_distance(
    mu1: np.ndarray,
    sigma1: np.ndarray,
    mu2: np.ndarray,
    sigma2: np.ndarray,
    eps: float = 1e-6,
    method: Literal["sqrtm", "eigh"] = "sqrtm",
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
        w, v = np.linalg.eigh(s1)
        r1 = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T  # S1^(1/2)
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


def _weights_list(seqs, weights) -> list[np.ndarray]:
    if weights is None:
        return [action_weights(s.labels) for s in seqs]
    if len(weights) != len(seqs):
        raise ValueError(f"{len(weights)} weight tracks for {len(seqs)} sequences")
    return [action_weights(w) for w in weights]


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


FD_KEYS = ("overall", "approach", "interaction", "leave", "interaction_sit", "interaction_liedown")


def phase_feature_stats(
    seqs: Sequence[MotionSequence],
    weights: Sequence[np.ndarray] | None = None,
    interaction_actions: int | Sequence[int | None] | None = None,
    threshold: float = 0.5,
    expand: int = 30,
    cap: int = 60,
    drop: int = 30,
    boundary: Literal["repeat", "mirror"] = "repeat",
    part: Part = "all",
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict[str, int]]:
    """Gaussian statistics of the pooled 1807-d window features per phase (method_spec 3.4a).

    Features are computed on each whole sequence, then frames outside [``drop``, T - ``drop``) are
    discarded (predictions: 30; ground truth: 0) and the rest pooled into ``FD_KEYS``: "overall" (every
    kept frame), the three phases of ``phase_segments(threshold, expand, cap)`` (predictions 0.5 / 30 /
    60, ground truth 0.5 / 30 / 120), and the interaction frames split by the sequence's interaction
    action ("interaction_sit", "interaction_liedown": the reference's FID_Sit / FID_Liedown).
    ``part`` keeps only that part's columns (``FEATURE_SLICES``; cheaper than "all").

    Returns
    -------
    stats : dict
        key -> (mu (D,), sigma (D, D)), D = 1807 for "all"; only keys with at least 2 frames.
    counts : dict
        key -> number of pooled frames (all keys).
    """
    wl = _weights_list(seqs, weights)
    acc: dict[str, GaussianAccumulator] = {}
    for seq, w, a in zip(seqs, wl, _actions_list(wl, interaction_actions), strict=True):
        f = windowed_features(seq, boundary)[:, FEATURE_SLICES[part]]  # (T, D)
        T = len(f)
        keep = np.zeros(T, bool)
        keep[drop : T - drop] = True
        if not acc and keep.any():  # one shift for all keys, so that disjoint frame classes can be shared
            acc = {k: GaussianAccumulator(f[keep].mean(axis=0)) for k in FD_KEYS}
        # 1. key membership per frame (T, K), then each distinct membership once (frames are in 1-3 keys)
        member = np.zeros((T, len(FD_KEYS)), bool)
        member[:, 0] = True
        seg = phase_segments(w, a, threshold, expand, cap)
        for i, p in enumerate(PHASES, start=1):
            member[segment_frames(seg[p]), i] = True
        member[:, FD_KEYS.index("interaction_liedown" if a == LIEDOWN else "interaction_sit")] = member[:, 2]
        member &= keep[:, None]
        classes, inverse = np.unique(member, axis=0, return_inverse=True)
        for c, mask in enumerate(classes):
            if not mask.any():
                continue
            x = f[inverse.ravel() == c] - acc["overall"].shift  # (n, D)
            sums = (len(x), x.sum(axis=0), x.T @ x)
            for k in np.flatnonzero(mask):
                acc[FD_KEYS[k]].add_centred_sums(*sums)
    if not acc:
        acc = {k: GaussianAccumulator() for k in FD_KEYS}
    counts = {k: v.n for k, v in acc.items()}
    return {k: v.stats() for k, v in acc.items() if v.n >= 2}, counts


def fd_report(
    pred_seqs: Sequence[MotionSequence],
    ref_mu_sigma_by_key: Mapping[str, tuple[np.ndarray, np.ndarray]],
    parts: Sequence[Part] = ("pose", "traj", "all"),
    weights: Sequence[np.ndarray] | None = None,
    interaction_actions: int | Sequence[int | None] | None = None,
    threshold: float = 0.5,
    expand: int = 30,
    cap: int = 60,
    drop: int = 30,
    method: Literal["sqrtm", "eigh"] = "sqrtm",
) -> dict[str, float]:
    """FID-style FD of predicted sequences against reference statistics (method_spec 3.4a).

    The predictions' features are pooled as in ``phase_feature_stats`` (defaults: the reference's
    prediction settings: phases at 0.5 with 30 frames expansion, cap 60, first and last 30 frames of
    each sequence dropped, roots clamped). For each key of ``FD_KEYS`` present in both the references and
    the predictions (>= 2 frames) and each part, FD = ``frechet_distance`` on that part's columns
    (the marginal of the 1807-d Gaussian: ``mu[sl]``, ``sigma[sl, sl]``).

    Parameters
    ----------
    pred_seqs : sequence of MotionSequence
    ref_mu_sigma_by_key : mapping
        ``FD_KEYS`` name -> (mu (1807,), sigma (1807, 1807)) of the ground truth, e.g. from
        ``phase_feature_stats(gt_seqs, cap=120, drop=0, boundary="mirror")``; statistics of one part
        only (52-d traj or 1755-d pose, ``phase_feature_stats(part=...)``) are accepted for that part.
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
    pred, counts = phase_feature_stats(
        pred_seqs, weights, interaction_actions, threshold, expand, cap, drop, part=pooled
    )
    start = FEATURE_SLICES[pooled].start
    out: dict[str, float] = {f"frames/{k}": float(n) for k, n in counts.items()}
    for part in parts:
        sl = FEATURE_SLICES[part]
        own = slice(sl.start - start, sl.stop - start)  # the part's columns in the pooled features
        for key in FD_KEYS:
            if key not in pred or key not in ref_mu_sigma_by_key:
                continue
            (m1, s1), (m2, s2) = pred[key], ref_mu_sigma_by_key[key]
            m2, s2 = np.asarray(m2), np.asarray(s2)
            if m2.shape == (WINDOW_FEATURE_DIM,):
                m2, s2 = m2[sl], s2[sl, sl]
            elif m2.shape != (sl.stop - sl.start,):
                raise ValueError(
                    f"reference {key!r} for {part!r} must be 1807-d or {sl.stop - sl.start}-d, "
                    f"got mean shape {m2.shape}"
                )
            out[f"{part}/{key}"] = frechet_distance(m1[own], s1[own, own], m2, s2, method=method)
        a, lv, inter = (out.get(f"{part}/{k}") for k in ("approach", "leave", "interaction"))
        if a is not None and lv is not None and inter is not None:
            # a method that never lies (or sits) down must not skip that term: the whole-interaction
            # FD stands in for a missing one
            lie = out.get(f"{part}/interaction_liedown", inter)
            sit = out.get(f"{part}/interaction_sit", inter)
            out[f"{part}/average"] = (a + lv + (lie + 5.0 * sit) / 6.0) / 3.0
    return out


# --------------------------------------------------------------------------- discrete Fréchet (3.4b, 3.5)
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


def _sequence_pose_vectors(seq: MotionSequence, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root-relative joint positions (n, 66) metres and forward/up axes (n, 132) at ``frames``."""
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
        pos, axes = _sequence_pose_vectors(seq, frames)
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


# ---------------------------------------------------------------------------------------- APD (3.5)
def pairwise_mean(items: Sequence, distance: Callable) -> float:
    """2 * sum_{i<j} distance(items[i], items[j]) / (n (n - 1)); NaN for n < 2."""
    n = len(items)
    if n < 2:
        return float("nan")
    total = sum(distance(items[i], items[j]) for i in range(n) for j in range(i + 1, n))
    return 2.0 * total / (n * (n - 1))


def _successful(seqs, weights, interaction_action, only_successful):
    wl = _weights_list(seqs, weights)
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
        pos, axes = _sequence_pose_vectors(seq, np.array([t]))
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
        _, axes = _sequence_pose_vectors(s, frames)
        curves.append(np.concatenate([s.positions[frames, sk.PELVIS, 1:2], axes], axis=-1))  # (n, 133)
    return pairwise_mean(curves, discrete_frechet)


def mean_over_groups(values: Sequence[float]) -> float:
    """Mean of per-group values ignoring NaN (groups with < 2 successful samples); NaN if none."""
    v = np.asarray(values, dtype=np.float64)
    return float(np.nanmean(v)) if np.any(np.isfinite(v)) else float("nan")


# ---------------------------------------------------------------------------------------- PE / RE (3.6)
def pe_re(
    seq: MotionSequence,
    goal_position: np.ndarray,
    goal_forward: np.ndarray,
    frame: int | None = None,
    weights: np.ndarray | None = None,
    interaction_action: int | None = None,
) -> tuple[float, float]:
    """Position and rotation error at the mid-interaction frame (method_spec 3.6).

    PE = ||goal_xz - root_xz|| x 100 (goal height ignored); RE = |yaw of the root forward expressed in the
    goal's planar frame| (the goal forward projected onto the floor).

    Parameters
    ----------
    seq : MotionSequence
    goal_position : (3,) world metres (the GT "Hips" contact of the active object).
    goal_forward : (3,) world direction (any length, not vertical).
    frame : int, optional
        Frame to measure at; default t* = ``mid_interaction_frame`` of the sequence (failures included).

    Returns
    -------
    (pe, re) : (float, float)
        PE in cm, RE in degrees in [0, 180].
    """
    gp, gf = np.asarray(goal_position, np.float64), np.asarray(goal_forward, np.float64)
    t = (
        frame
        if frame is not None
        else mid_interaction_frame(seq.labels if weights is None else weights, interaction_action)
    )
    goal = planar.normalize_root(np.array([gp[0], gp[2], gf[0], gf[2]]))
    rel = planar.relative_root(goal, seq.root[t])
    pe = 100.0 * float(np.hypot(rel[0], rel[1]))
    re = float(np.degrees(np.abs(planar.root_yaw(rel))))
    return pe, re


def summary(values: Sequence[float]) -> dict[str, float]:
    """mean, std (population), min, max of finite values (NaN if none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return dict.fromkeys(("mean", "std", "min", "max"), float("nan"))
    return {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()), "max": float(v.max())}


# ------------------------------------------------------------------------------------- penetration (3.7)
def body_points(
    positions: np.ndarray, points: Literal["joints", "joints+bones"] = "joints+bones", bone_points: int = 3
) -> np.ndarray:
    """Points sampled on the skeleton's centre line.

    Parameters
    ----------
    positions : (T, 22, 3) world joint positions, metres.
    points : "joints" (the 22 joints) or "joints+bones" (plus ``bone_points`` interior points per bone,
        evenly spaced at fractions k / (bone_points + 1), for the 21 parent-child bones).

    Returns
    -------
    np.ndarray
        (T, P, 3) with P = 22 or 22 + 21 * bone_points.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if points == "joints":
        return pos
    if points != "joints+bones":
        raise ValueError(f"points must be 'joints' or 'joints+bones', got {points!r}")
    f = np.arange(1, bone_points + 1) / (bone_points + 1)  # (K,)
    p, c = pos[:, BONES[:, 0]], pos[:, BONES[:, 1]]  # (T, 21, 3) each
    interior = p[:, :, None] + f[None, None, :, None] * (c - p)[:, :, None]  # (T, 21, K, 3)
    return np.concatenate([pos, interior.reshape(len(pos), -1, 3)], axis=1)


@dataclass(frozen=True)
class PenetrationResult:
    """Penetration of one sequence (see ``penetration``).

    ratio : % of evaluated frames with a penetrating point (0..100).
    depth_mean : cm, mean depth over all penetrating (point, frame) samples (0 if none).
    frame_depth_mean : cm, mean over penetrating frames of the frame's deepest point (0 if none).
    depth_max : cm, deepest penetrating point over the evaluated frames (0 if none).
    frame_depth : (n,) cm, deepest penetrating point per evaluated frame (0 where none); its mean is the
        reference's per-sequence "penetration" if the unknown per-frame value was a depth.
    frames : (n,) int, the evaluated frames.
    """

    ratio: float
    depth_mean: float
    frame_depth_mean: float
    depth_max: float
    frame_depth: np.ndarray
    frames: np.ndarray


def penetration(
    seq: MotionSequence,
    field,
    radius: float = 0.0,
    tolerance: float = 0.02,
    points: Literal["joints", "joints+bones"] = "joints+bones",
    bone_points: int = 3,
    frames: np.ndarray | tuple[int, int] | None = None,
) -> PenetrationResult:
    """Body-object penetration, our definition (the reference's is unreleased, method_spec 3.7).

    1. Body points: the 22 joints plus ``bone_points`` (default 3) evenly spaced interior points on each
       of the 21 bones (``body_points``; ``points="joints"`` for joints only), world metres.
    2. Each point stands for a sphere of ``radius`` metres around the centre line (default 0: the centre
       line itself; e.g. 0.05 for a rough capsule body). Its penetration depth is
       ``depth = signed_distance + radius`` (signed distance positive inside the solid, from ``field``):
       how far the sphere reaches into the object.
    3. A point penetrates when ``depth > tolerance`` (default 0.02 m: the SDF grid's error is about one
       voxel, and sitting legitimately presses the pelvis onto the surface).
    4. A frame penetrates when any of its points does. Reported (``PenetrationResult``): the percentage
       of frames that penetrate (the paper's "penetration ratio"), the mean depth in cm over all
       penetrating (point, frame) samples, the mean over penetrating frames of each frame's maximum
       depth, the maximum depth, and the per-frame maximum depth. Depths are the full ``depth``, not the
       excess over the tolerance. Only the object is tested (going below the floor y = 0 is not counted).

    Parameters
    ----------
    seq : MotionSequence
    field : ObjectField (anything with ``signed_distance((..., 3)) -> (...)``, positive inside).
    frames : optional (n,) frame indices or an inclusive (first, last) range; default all frames.

    Returns
    -------
    PenetrationResult
    """
    T = seq.num_frames
    idx = _frames(frames, T)
    pts = body_points(seq.positions[idx], points, bone_points)  # (n, P, 3)
    depth = np.asarray(field.signed_distance(pts), dtype=np.float64) + radius  # (n, P) metres
    hit = depth > tolerance
    frame_hit = hit.any(axis=1)
    frame_depth = np.where(frame_hit, np.max(np.where(hit, depth, -np.inf), axis=1, initial=-np.inf), 0.0)
    n = max(len(idx), 1)
    return PenetrationResult(
        ratio=100.0 * float(frame_hit.sum()) / n,
        depth_mean=100.0 * float(depth[hit].mean()) if hit.any() else 0.0,
        frame_depth_mean=100.0 * float(frame_depth[frame_hit].mean()) if frame_hit.any() else 0.0,
        depth_max=100.0 * float(depth[hit].max()) if hit.any() else 0.0,
        frame_depth=100.0 * frame_depth,
        frames=idx,
    )


# ------------------------------------------------------------------------------------ foot sliding (3.8)
def _frames(frames, T: int) -> np.ndarray:
    if frames is None:
        return np.arange(T)
    if isinstance(frames, tuple) and len(frames) == 2:
        return segment_frames(frames)
    f = np.asarray(frames)
    if f.dtype == bool:
        return np.flatnonzero(f)
    return np.unique(f.astype(np.int64))


def locomotion_frames(
    seq: MotionSequence, weights: np.ndarray | None = None, interaction_action: int | None = None
) -> np.ndarray:
    """Approach + leave frames (threshold 0.9, no expansion, cap 60) where sliding is evaluated (3.8)."""
    seg = phase_segments(seq.labels if weights is None else weights, interaction_action, 0.9, 0, 60)
    return np.union1d(segment_frames(seg["approach"]), segment_frames(seg["leave"]))


def _lower_foot_steps(seq: MotionSequence, frames) -> tuple[np.ndarray, np.ndarray]:
    """Per evaluated frame: horizontal step of the lower foot (metres) and that foot's height (metres).

    A frame whose predecessor is not evaluated (a segment start, frame 0) has step 0.
    """
    idx = _frames(frames, seq.num_frames)
    feet = seq.positions[:, FOOT_JOINTS]  # (T, 2, 3)
    step = np.zeros(feet.shape[:2])  # (T, 2)
    step[1:] = np.linalg.norm(feet[1:, :, [0, 2]] - feet[:-1, :, [0, 2]], axis=-1)
    lower = np.argmin(feet[:, :, 1], axis=1)  # (T,) index into FOOT_JOINTS
    rows = np.arange(len(feet))
    s, h = step[rows, lower][idx], feet[rows, lower, 1][idx]
    starts = ~np.isin(idx - 1, idx)
    return np.where(starts, 0.0, s), h


def foot_sliding(seq: MotionSequence, frames: np.ndarray | tuple[int, int] | None = None) -> float:
    """Foot sliding (method_spec 3.8), cm per frame (at the sequence's fps; 30 in the protocol).

    Per frame, the horizontal (xz) displacement since the previous frame of the lower (smaller y) of
    left_foot (4) and right_foot (8), world positions; the first evaluated frame of each contiguous run
    of ``frames`` counts 0 (as the reference's per-segment first frame). Result = 100 x mean over the
    evaluated frames. No height or contact threshold (see ``foot_sliding_contact``).

    Parameters
    ----------
    seq : MotionSequence
    frames : optional (n,) indices, bool mask (T,) or inclusive (first, last); default all frames; the
        protocol uses ``locomotion_frames(seq)`` (approach + leave).

    Returns
    -------
    float
        cm / frame; NaN for an empty frame set.
    """
    s, _ = _lower_foot_steps(seq, frames)
    return 100.0 * float(s.mean()) if len(s) else float("nan")


def foot_sliding_contact(
    seq: MotionSequence, height: float = 0.05, frames: np.ndarray | tuple[int, int] | None = None
) -> float:
    """Contact-aware foot sliding (ours): as ``foot_sliding`` but averaged only over the evaluated
    frames whose lower foot joint is below ``height`` metres (world y; default 5 cm), i.e. frames where
    that foot should be planted. Airborne frames (jumps, lying) neither count nor dilute the mean.

    Returns
    -------
    float
        cm / frame over the contact frames; NaN if no evaluated frame is in contact.
    """
    s, h = _lower_foot_steps(seq, frames)
    contact = h < height
    return 100.0 * float(s[contact].mean()) if contact.any() else float("nan")


# -------------------------------------------------------------------------------------------- bootstrap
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
