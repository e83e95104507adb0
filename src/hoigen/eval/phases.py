"""Phases of an interaction sequence (method_spec.md section 3.3): action weights, phase segments,
success and the mid-interaction frame t*, pure numpy.

Conventions: a sequence's ``labels`` (T,) int (-1 = none) are turned into one-hot action weights
(``action_weights``); soft weights (T, 5) can be passed wherever a function takes ``weights``. The
interaction "style" of a frame is its weight of the interaction action (Sit 3 or Liedown 4). Phases
are always recomputed from the weights with the protocol's thresholds (``phase_segments``);
``MotionSequence.phases`` is not read. Frame ranges are inclusive ``(first, last)`` pairs as in
``MotionSequence.phases``; an empty range is ``(a, a - 1)``. Frames are at 30 fps.
"""

from __future__ import annotations

import numpy as np

NUM_ACTIONS = 5
SIT, LIEDOWN = 3, 4  # indices into hoigen.data.clips.ACTIONS
PHASES = ("approach", "interaction", "leave")
REACH_THRESHOLD = 0.7  # max interaction style needed to count as reached (3.3)
LEFT_THRESHOLD = 0.3  # last-frame style below which the character has left (3.3)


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


def weights_list(seqs, weights) -> list[np.ndarray]:
    """The (T_i, 5) action weights of each sequence: ``weights`` where given, else from its labels.

    Parameters
    ----------
    seqs : sequence of MotionSequence
    weights : sequence of (T_i,) labels or (T_i, 5) weights, one per sequence, or None.

    Returns
    -------
    list of np.ndarray
        (T_i, 5) float64 per sequence.
    """
    if weights is None:
        return [action_weights(s.labels) for s in seqs]
    if len(weights) != len(seqs):
        raise ValueError(f"{len(weights)} weight tracks for {len(seqs)} sequences")
    return [action_weights(w) for w in weights]
