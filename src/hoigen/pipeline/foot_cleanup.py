"""Foot-contact clean-up: planted feet stay planted (two-bone IK on the predicted joints).

Conventions: right-handed, +Y up, metres, 30 fps. Runs on predicted world joint positions before
``skeleton_fit``: for each ankle, the frames where its predicted contact exceeds 0.5 and it is
within ``max_height`` of the floor form contact runs; in a run the ankle's horizontal position is
held at its mean over the run (its height is kept), with linear blends of ``blend`` frames in and
out; the knee is placed by two-bone IK in the leg's current bending plane and the foot joint moves
rigidly with the ankle. ``skeleton_fit`` then swings the rotations onto the new bones.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk

# (hip, knee, ankle, foot, contact column in the 5 contacts: pelvis, r wrist, l wrist, r ankle, l ankle)
LEGS = (
    (sk.RIGHT_HIP, sk.RIGHT_KNEE, sk.RIGHT_ANKLE, sk.RIGHT_FOOT, 3),
    (sk.LEFT_HIP, sk.LEFT_KNEE, sk.LEFT_ANKLE, sk.LEFT_FOOT, 4),
)


def contact_runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) runs of True in a (T,) bool array."""
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    return list(
        zip(np.nonzero(edges == 1)[0].tolist(), (np.nonzero(edges == -1)[0] - 1).tolist(), strict=True)
    )


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray) -> np.ndarray:
    """New knee positions (T, 3) putting the ankle at ``target`` with unchanged bone lengths.

    The knee stays in the plane spanned by the hip-target line and the current knee (the pole).
    """
    a = np.linalg.norm(knee - hip, axis=-1, keepdims=True)  # thigh (T, 1)
    b = np.linalg.norm(ankle - knee, axis=-1, keepdims=True)  # shin
    ht = target - hip
    d = np.clip(np.linalg.norm(ht, axis=-1, keepdims=True), 1e-6, (a + b) * 0.999)
    u = ht / np.maximum(np.linalg.norm(ht, axis=-1, keepdims=True), 1e-9)
    pole = (knee - hip) - np.sum((knee - hip) * u, axis=-1, keepdims=True) * u
    v = pole / np.maximum(np.linalg.norm(pole, axis=-1, keepdims=True), 1e-9)
    cos_a = np.clip((a**2 + d**2 - b**2) / (2 * a * d), -1.0, 1.0)
    return hip + a * (cos_a * u + np.sqrt(1 - cos_a**2) * v)


def clean_feet(
    positions: np.ndarray, contacts: np.ndarray, max_height: float = 0.12, blend: int = 5, min_run: int = 3
) -> np.ndarray:
    """Positions (T, 22, 3) with planted feet locked (see the module docstring); contacts (T, 5)."""
    out = positions.copy()
    t_len = len(positions)
    for hip, knee, ankle, foot, col in LEGS:
        flag = (contacts[:, col] > 0.5) & (positions[:, ankle, 1] < max_height)
        weight = np.zeros(t_len)
        target = positions[:, ankle].copy()
        for first, last in contact_runs(flag):
            if last - first + 1 < min_run:
                continue
            held = positions[first : last + 1, ankle, [0, 2]].mean(0)  # (2,)
            lo, hi = max(0, first - blend), min(t_len - 1, last + blend)
            w = np.ones(hi - lo + 1)
            ramp_in = first - lo
            ramp_out = hi - last
            if ramp_in:
                w[:ramp_in] = np.arange(1, ramp_in + 1) / (ramp_in + 1)
            if ramp_out:
                w[-ramp_out:] = np.arange(ramp_out, 0, -1) / (ramp_out + 1)
            sl = slice(lo, hi + 1)
            take = w > weight[sl]
            idx = np.arange(lo, hi + 1)[take]
            weight[idx] = w[take]
            target[idx, 0], target[idx, 2] = held[0], held[1]
        sel = weight > 0  # frames in a run or its blends; the others keep their joints exactly
        if not np.any(sel):
            continue
        hp, kn, an = out[sel, hip], out[sel, knee], out[sel, ankle]
        goal = (1 - weight[sel])[:, None] * an + weight[sel][:, None] * target[sel]  # (S, 3)
        reach = goal - hp
        length = np.linalg.norm(kn - hp, axis=-1) + np.linalg.norm(an - kn, axis=-1)
        scale = np.minimum(1.0, 0.999 * length / np.maximum(np.linalg.norm(reach, axis=-1), 1e-9))
        new_ankle = hp + reach * scale[:, None]  # unreachable targets: as close as the leg allows
        new_knee = two_bone_ik(hp, kn, an, new_ankle)
        out[sel, foot] += new_ankle - an
        out[sel, knee], out[sel, ankle] = new_knee, new_ankle
    return out
