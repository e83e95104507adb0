"""The body on the floor: a seated body's feet folded up onto it, then the body raised where it is
still under it.

The motion stage's seated legs are those of the data's seats (pelvis 0.45-0.55 m). On a lower seat
the seated height (``seat_height.settle_on_goal``) puts the feet under the floor, and the floor lift
(``skeleton_fit.lift_above_floor``) then raised the whole body: on the benchmark's low tables (goal
pelvis 0.31 m) the held pelvis sat 12-28 cm higher than its goal, 21-33 cm over the table top (the
real clips: at most 19). A person on a low seat bends the knees instead. So, before the lift, each
leg whose hip is low for its length (a seated leg: hip height at most ``FOLD_FULL`` of the hip ->
knee -> ankle length, fading out by ``FOLD_NONE``) has its ankle and toe raised by as much as its
lower one is under ``FLOOR``, the knee following by two-bone IK (``foot_cleanup.shift_end``); the
skeleton is refitted; the lift then takes what is left. A standing or walking leg is left to the
lift, but for its toe: a toe under the floor is turned up about its ankle, onto the floor or, where
the ankle is low too, to the rest pose's pitch (standing up from a sofa the fitted leg pointed a toe
11 cm under the floor with its ankle at 1 cm, and the lift raised the whole body 10 cm, the other
foot into the sofa's front). Conventions: world metres, +Y up,
joints of the 22-joint body.
"""

from __future__ import annotations

import numpy as np

from hoigen.data.skeleton import LEFT_HIP, RIGHT_HIP
from hoigen.pipeline.body.foot_cleanup import LEGS, shift_end
from hoigen.pipeline.body.skeleton_fit import FLOOR, fit_skeleton, lift_above_floor

FOLD_FULL, FOLD_NONE = 0.7, 0.85  # hip height over leg length: a seated leg folds fully .. not at all
STEEP = 0.1  # m: a foot whose toe is nearer than this to under its ankle turns up toward the hips' front


def hip_height_ratio(positions: np.ndarray, leg: tuple[int, int, int, int]) -> np.ndarray:
    """(T,) a leg's hip height above ``FLOOR`` over its hip -> knee -> ankle length, of (T, 22, 3)
    positions: at most ``FOLD_NONE`` for a seated leg."""
    hip, knee, ankle, _ = leg
    length = np.linalg.norm(positions[:, knee] - positions[:, hip], axis=-1)
    length += np.linalg.norm(positions[:, ankle] - positions[:, knee], axis=-1)  # (T,)
    return (positions[:, hip, 1] - FLOOR) / np.maximum(length, 1e-6)


def fold_seated_legs(positions: np.ndarray) -> np.ndarray:
    """(T, 22, 3) world positions with each seated leg's foot raised onto the floor (module docstring)."""
    out = positions.copy()
    for hip, knee, ankle, toe in LEGS:
        ratio = hip_height_ratio(out, (hip, knee, ankle, toe))  # (T,)
        weight = np.clip((FOLD_NONE - ratio) / (FOLD_NONE - FOLD_FULL), 0.0, 1.0)
        depth = np.maximum(FLOOR - np.minimum(out[:, ankle, 1], out[:, toe, 1]), 0.0)  # (T,) under the floor
        lift = weight * depth
        frames = np.flatnonzero(lift > 0.0)
        if len(frames):
            shift = np.zeros((len(frames), 3))
            shift[:, 1] = lift[frames]
            shift_end(out, frames, (hip, knee, ankle, toe), shift)
    return out


def toes_onto_floor(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(T, 22, 3) world positions with each toe under ``FLOOR`` turned up about its ankle, the foot's
    length and heading kept, until the toe is on the floor, or (an ankle lower than the rest pose's
    toe drop, ``offsets`` (22, 3), above the floor: a body too low) at the rest pose's pitch, the lift
    then raising the body the rest of the way. Continuous as the ankle sinks."""
    out = positions.copy()
    # the hips' front (T, 3), horizontal: (left hip - right hip) x up
    side = out[:, LEFT_HIP] - out[:, RIGHT_HIP]
    front = np.stack([-side[:, 2], np.zeros(len(out)), side[:, 0]], axis=1)
    front /= np.maximum(np.linalg.norm(front, axis=1, keepdims=True), 1e-9)
    for _, _, ankle, toe in LEGS:
        foot = out[:, toe] - out[:, ankle]  # (T, 3)
        length = np.linalg.norm(foot, axis=1)  # (T,)
        flat = np.hypot(foot[:, 0], foot[:, 2])
        # a foot pointing (nearly) straight down keeps no heading of its own: swinging through
        # vertical, its horizontal part flipped and the turned-up toe with it, 0.2 m in a frame (a foot
        # hanging off a bed); its heading turns toward the hips' front as it steepens, all the way
        # when it points straight down
        lean = np.clip(1.0 - flat / STEEP, 0.0, 1.0)  # (T,)
        own, hips = np.arctan2(foot[:, 0], foot[:, 2]), np.arctan2(front[:, 0], front[:, 2])
        yaw = own + lean * (np.mod(hips - own + np.pi, 2 * np.pi) - np.pi)  # (T,) the shorter way
        flat = np.maximum(flat, 1e-6)
        foot = np.stack([flat * np.sin(yaw), foot[:, 1], flat * np.cos(yaw)], axis=1)
        rest_drop = min(float(offsets[toe, 1]), 0.0)  # the rest pose's toe height under its ankle
        target = np.minimum(FLOOR, out[:, ankle, 1] + rest_drop)  # (T,) the toe's height at the least
        frames = np.flatnonzero(out[:, toe, 1] < target)
        if len(frames) == 0:
            continue
        f = foot[frames]
        drop = target[frames] - out[frames, ankle, 1]  # (F,) the toe's height under the ankle, <= 0
        reach = np.sqrt(np.maximum(length[frames] ** 2 - drop**2, 0.0)) / flat[frames]  # (F,)
        out[frames, toe] = out[frames, ankle] + np.stack([f[:, 0] * reach, drop, f[:, 2] * reach], axis=1)
    return out


def fold_and_refit(
    positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A fitted skeleton's (T, 22, 3) positions and (T, 22, 3, 3) rotations with its seated feet folded
    onto the floor, the frames that moved refitted (``fit_skeleton`` is frame by frame)."""
    return refit_moved(fold_seated_legs(positions), positions, rotations, offsets)


def refit_moved(
    changed: np.ndarray, positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A fitted skeleton's (T, 22, 3) positions and (T, 22, 3, 3) rotations with the frames whose
    joints ``changed`` (T, 22, 3) moved refitted to them (``fit_skeleton`` is frame by frame)."""
    moved = np.any(changed != positions, axis=(1, 2))  # (T,)
    if not moved.any():
        return positions, rotations
    positions, rotations = positions.copy(), np.array(rotations, dtype=np.float64)
    positions[moved], rotations[moved] = fit_skeleton(changed[moved], rotations[moved], offsets)
    return positions, rotations


def onto_floor(
    positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A fitted skeleton's (T, 22, 3) positions and (T, 22, 3, 3) rotations with its seated feet folded
    onto the floor (``fold_and_refit``), its toes turned up onto it (``toes_onto_floor``) and then
    raised where it is still under it."""
    positions, rotations = fold_and_refit(positions, rotations, offsets)
    positions, rotations = refit_moved(toes_onto_floor(positions, offsets), positions, rotations, offsets)
    return lift_above_floor(positions), rotations
