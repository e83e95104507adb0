"""Gait metrics: do the feet step (ankle lift) and stay put while planted (toe speed on the floor)?

Conventions: +Y up, metres, the sequence's fps; joints of the 22-joint body (``hoigen.data.skeleton``).
Both are measured on the frames labelled Walk of the approach and the leave (the frames where the
shipped models shuffle), pooled over both feet:

- ``ankle_lift_cm``: the 95th percentile of an ankle's height above its own floor level (its 5th
  percentile over the sequence), cm. SAMP's clips: about 10-14 cm.
- ``toe_speed_floor``: the median horizontal speed of a toe joint (``left_foot`` / ``right_foot``)
  on the frames where it is within 3 cm of its floor level, m/s. SAMP's clips: a few cm/s.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.clips import WALK
from hoigen.data.sequence import MotionSequence

ANKLES = (sk.LEFT_ANKLE, sk.RIGHT_ANKLE)
TOES = (sk.LEFT_FOOT, sk.RIGHT_FOOT)
ON_FLOOR = 0.03  # m above the toe's floor level


def walk_frames(seq: MotionSequence) -> np.ndarray:
    """Indices of the frames labelled Walk inside the approach and leave phases (W,); a sequence
    without phases (a clip) counts all its frames labelled Walk."""
    named = [seq.phases[n] for n in ("approach", "leave") if n in seq.phases]
    keep = np.zeros(seq.num_frames, bool) if named else np.ones(seq.num_frames, bool)
    for a, b in named:
        keep[a : b + 1] = True
    return np.flatnonzero(keep & (np.asarray(seq.labels) == WALK))


def _floor_level(heights: np.ndarray) -> np.ndarray:
    return np.percentile(heights, 5, axis=0)  # (J,) each joint's own floor level


def ankle_lift_cm(seq: MotionSequence) -> float:
    """95th-percentile ankle height above its floor level on walk frames, cm (nan without any)."""
    f = walk_frames(seq)
    if len(f) < 2:
        return float("nan")
    y = seq.positions[:, ANKLES, 1]  # (T, 2)
    return float(np.percentile(y[f] - _floor_level(y), 95) * 100.0)


def toe_speed_floor(seq: MotionSequence) -> float:
    """Median horizontal speed of the toes while on the floor, on walk frames, m/s (nan without any)."""
    f = walk_frames(seq)
    f = f[f + 1 < seq.num_frames]
    if len(f) < 2:
        return float("nan")
    toes = seq.positions[:, TOES]  # (T, 2, 3)
    down = toes[f, :, 1] - _floor_level(toes[:, :, 1]) < ON_FLOOR  # (W, 2)
    speed = np.linalg.norm(toes[f + 1][..., [0, 2]] - toes[f][..., [0, 2]], axis=-1) * seq.fps  # (W, 2)
    return float(np.median(speed[down])) if down.any() else float("nan")
