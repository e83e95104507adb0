"""Foot lock: a toe that the motion plants stays planted (two-bone IK on the fitted skeleton).

Why: the motion stage's toes creep while they are on the floor (held-out, shipped weights: a planted
toe's median speed 0.25 m/s against the data's 0.05, sliding 0.77 cm/frame against 0.16), and the
creep reads as skating. The motion's own feet say when a toe is planted; the trajectory stage's
contact states are too blurred to (docs/eval/motion_quality.md section 12).

What: for each leg, the frames where the toe (``left_foot`` / ``right_foot``) is lower than
``HEIGHT`` above the floor (y = 0) and moves slower than ``SPEED`` horizontally form contact runs
of at least ``MIN_RUN`` frames. A run is cut into pieces in which the toe drifts at most
``MAX_DRIFT`` from where the piece began, and each piece holds the toe at its mean position (so
the foot never ends far from where the model put it; the hand-overs between pieces are linear
ramps, and outside a run the correction fades over ``BLEND`` frames: ``toe_corrections``). The
ankle and toe move together by the toe's horizontal correction (heights are kept), as far as the
leg reaches, and the knee follows by two-bone IK in the leg's bending plane. The caller refits the
skeleton's rotations (``fit_skeleton``) to the moved joints. Conventions: world metres, +Y up,
joints of the 22-joint body.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.pipeline.body.skeleton_fit import fit_skeleton

HEIGHT = 0.05  # m above the floor (a standing SAMP toe: -0.02 to +0.02)
SPEED = 0.6  # m/s: faster is a swing (the data's swinging toe: 1.5-4 m/s)
MAX_DRIFT = 0.15  # m a held toe may drift before the hold moves on
BLEND = 4  # frames of a ramp
MIN_RUN = 3  # frames

LEGS = (  # (hip, knee, ankle, toe)
    (sk.RIGHT_HIP, sk.RIGHT_KNEE, sk.RIGHT_ANKLE, sk.RIGHT_FOOT),
    (sk.LEFT_HIP, sk.LEFT_KNEE, sk.LEFT_ANKLE, sk.LEFT_FOOT),
)
ARMS = (  # (shoulder, elbow, wrist)
    (sk.RIGHT_SHOULDER, sk.RIGHT_ELBOW, sk.RIGHT_WRIST),
    (sk.LEFT_SHOULDER, sk.LEFT_ELBOW, sk.LEFT_WRIST),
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


def planted(toe: np.ndarray, fps: float) -> np.ndarray:
    """(T,) bool: the toe (T, 3) is near its floor level and slow (see the module docstring)."""
    xz = toe[:, [0, 2]]
    speed = np.zeros(len(toe))
    if len(toe) > 2:
        speed[1:-1] = np.linalg.norm(xz[2:] - xz[:-2], axis=-1) * fps / 2  # central differences
        speed[0], speed[-1] = speed[1], speed[-2]
    return (toe[:, 1] < HEIGHT) & (speed < SPEED)


def held_positions(xz: np.ndarray) -> np.ndarray:
    """Where a contact run (n, 2) holds its toe: piecewise the mean of pieces that drift at most
    ``MAX_DRIFT`` from their first frame, the steps between pieces ramped over ``2 BLEND + 1``
    frames; (n, 2)."""
    from scipy.ndimage import uniform_filter1d

    starts = [0]  # first frame of each piece; a piece ends at the first frame farther than
    while True:  # MAX_DRIFT from its own first frame
        far = np.flatnonzero(np.linalg.norm(xz[starts[-1] :] - xz[starts[-1]], axis=1) > MAX_DRIFT)
        if not len(far):
            break
        starts.append(starts[-1] + int(far[0]))
    out = np.empty_like(xz)
    for a, b in zip(starts, starts[1:] + [len(xz)], strict=True):
        out[a:b] = xz[a:b].mean(0)
    return uniform_filter1d(out, 2 * BLEND + 1, axis=0, mode="nearest") if len(starts) > 1 else out


def _reachable_share(ankle: np.ndarray, hip: np.ndarray, shift: np.ndarray, leg: np.ndarray) -> np.ndarray:
    """(S,) the largest f in [0, 1] with |ankle + f shift - hip| <= leg (the unshifted ankle reaches)."""
    d = ankle - hip
    ss = np.maximum(np.sum(shift * shift, -1), 1e-12)
    ds = np.sum(d * shift, -1)
    disc = np.maximum(ds**2 - ss * (np.sum(d * d, -1) - leg**2), 0.0)
    return np.clip((-ds + np.sqrt(disc)) / ss, 0.0, 1.0)


def shift_end(positions: np.ndarray, frames: np.ndarray, limb: tuple[int, ...], shift: np.ndarray) -> None:
    """Move a limb's end (a leg's ankle, an arm's wrist) and the joints it carries (a toe) by ``shift``
    (F, 3) on ``frames`` (F,) of ``positions`` (T, 22, 3), in place: as far as the limb reaches from its
    root, the middle joint bent by two-bone IK; bone lengths kept. ``limb``: (root, middle, end,
    *carried), e.g. (hip, knee, ankle, toe)."""
    root, middle, end, *carried = limb
    hp, kn, an = positions[frames, root], positions[frames, middle], positions[frames, end]
    reach = 0.999 * (np.linalg.norm(kn - hp, axis=-1) + np.linalg.norm(an - kn, axis=-1))
    new_end = an + _reachable_share(an, hp, shift, reach)[:, None] * shift
    positions[frames, middle] = two_bone_ik(hp, kn, an, new_end)
    for c in carried:
        positions[frames, c] += new_end - an
    positions[frames, end] = new_end


def toe_corrections(xz: np.ndarray, runs: list[tuple[int, int]]) -> np.ndarray:
    """(T, 2) horizontal corrections of one toe (T, 2) that hold it through the contact ``runs``
    (each at ``held_positions``) and fade between them.

    Outside a run the correction is the nearest run end's, faded: to 0 over ``BLEND`` frames, or,
    across a gap of at most ``2 BLEND`` frames, linearly into the next run's first correction. Why
    the end's correction and not ``held - xz`` frame by frame: before a run the toe swings fast, and
    pulling it towards a hold ahead of it made the swing a pop (0.16 m in a frame, against the
    data's largest 0.11 m); a faded constant adds at most |correction| / (BLEND + 1) per frame.
    """
    out = np.zeros_like(xz)
    ends = []  # (first, last, correction at first, correction at last)
    for first, last in runs:
        corr = held_positions(xz[first : last + 1]) - xz[first : last + 1]
        out[first : last + 1] = corr
        ends.append((first, last, corr[0], corr[-1]))
    fade = np.arange(1, BLEND + 1) / (BLEND + 1)  # (BLEND,) 1/5 ... 4/5
    for i, (first, last, c_first, c_last) in enumerate(ends):
        before = ends[i - 1][1] if i else None  # the previous run's last frame
        if before is not None and first - before - 1 <= 2 * BLEND:
            gap = np.arange(before + 1, first)
            u = (gap - before)[:, None] / (first - before)
            out[gap] = (1 - u) * ends[i - 1][3] + u * c_first
        else:
            frames = first - BLEND - 1 + np.arange(1, BLEND + 1)  # first - BLEND ... first - 1
            keep = frames >= 0
            out[frames[keep]] = fade[keep, None] * c_first
        after = ends[i + 1][0] if i + 1 < len(ends) else None
        if after is None or after - last - 1 > 2 * BLEND:
            frames = last + np.arange(1, BLEND + 1)
            keep = frames < len(xz)
            out[frames[keep]] = fade[::-1][keep, None] * c_last
    return out


def lock_feet(positions: np.ndarray, fps: float) -> np.ndarray:
    """Positions (T, 22, 3) with planted toes held (see the module docstring); bone lengths kept."""
    out = np.array(positions, dtype=np.float64)
    for hip, knee, ankle, toe in LEGS:
        xz = out[:, toe][:, [0, 2]]  # (T, 2)
        runs = [(a, b) for a, b in contact_runs(planted(out[:, toe], fps)) if b - a + 1 >= MIN_RUN]
        corr = toe_corrections(xz, runs)
        sel = np.flatnonzero(np.any(corr != 0.0, axis=1))  # the other frames keep their joints exactly
        if not len(sel):
            continue
        shift = np.zeros((len(sel), 3))
        shift[:, [0, 2]] = corr[sel]
        shift_end(out, sel, (hip, knee, ankle, toe), shift)
    return out


def lock_and_fit(positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray, fps: float):
    """``lock_feet`` of a fitted skeleton's joints, refitted: world positions (T, 22, 3) and
    rotations (T, 22, 3, 3) of the rigid skeleton."""
    return fit_skeleton(lock_feet(positions, fps), rotations, offsets)
