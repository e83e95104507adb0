"""Sampling-time physics: the body inside the object pushed out along its distance field.

The motion stage does not see the object's surface, only sensors around the body, so limbs pass
through it: on the held-out lie clip 36-59 % of the approach and leave frames had a body point
more than 2 cm inside the bed, and wrists sank 15 cm into the mattress while lying. Here, before
the skeleton is fitted, every joint and every interior point of a bone (``BONE_FRACTIONS``, the
points the penetration metric tests) deeper than ``TOLERANCE`` inside the object asks to be moved
out along the field's gradient to ``CLEARANCE`` outside; a bone point asks both joints of its bone
(after joints alone, shins through the bed's edge with both ends outside were 26 % of the lie
clip's frames). The moves are smoothed over time (a Gaussian of ``SIGMA`` frames on the move
vectors, so no frame jumps: normalising a smoothed direction flipped it where neighbouring moves
pointed apart) and applied in ``ROUNDS`` rounds, because a smoothed move is smaller than a brief
deep one. The model's motion stays the prior: the body moves only near where it is inside. The
skeleton fit that follows (``fit_skeleton``: bone lengths of the data, the hips hung from the pelvis
rotation) puts some joints back inside, so ``fit_clear`` alternates push and fit ``FITS`` times,
starting from the fitted skeleton (the body that will be shown), smooths the fits' changes over time,
pushes and fits ``FINAL_PUSHES`` times more where the body does not lie, puts it on the floor, and
moves a standing body that is still inside out whole (``push_standing``).

The floor is solid too (thirteenth session, docs/eval/motion_quality.md section 28). A foot inside a
low object on the floor (a step, a bed's base) is nearest the object's underside, and pushing it
down put toes 5-11 cm under the floor; ``lift_above_floor`` then raised the whole body, the standing
foot floated and slid. So: an exit downward that would end less than ``UNDERSIDE_ROOM`` above the
floor is replaced by the shortest exit up or sideways (``_side_exits``); no push takes a joint lower
than ``FLOOR`` (or lower than it was); and where the push moved a leg (an arm), the fitted limb is
bent by two-bone IK so that its ankle (wrist) is where the push put it (the fit alone turns a pushed
shin about the knee and sinks the ankle; it let a pushed wrist sink back into a cushion).
Conventions: world metres, +Y up; SDF positive inside (``hoigen.geometry.object_field``).
"""

from __future__ import annotations

import numpy as np

from hoigen.data.skeleton import BODY_BONES as BONES
from hoigen.data.skeleton import PELVIS, torso_from_vertical
from hoigen.pipeline.body.floor import fold_and_refit, onto_floor, refit_moved
from hoigen.pipeline.body.foot_cleanup import ARMS, LEGS, shift_end
from hoigen.pipeline.body.seated_legs import draw_in_feet, lift_out_of_seat, raise_hanging_thighs
from hoigen.pipeline.body.skeleton_fit import FLOOR, fit_skeleton

TOLERANCE = 0.01  # m inside that is left alone (a pelvis pressing into a cushion)
CLEARANCE = 0.005  # m outside where a pushed joint ends
SIGMA, ROUNDS = 6.0, 8  # frames of the moves' Gaussian; push rounds per fit
FITS = 4
FINAL_PUSHES = 2  # push and fit rounds after the fits' changes are smoothed (``fit_clear``) ...
FINAL_TORSO = 60.0  # ... on frames whose torso is nearer vertical than this (degrees; lying: 64 or more)
STANDING_PUSHES = 8  # rounds of moving a standing body whole (``push_standing``) ...
RISEN = (0.2, 0.3)  # ... m of pelvis over what is below it: seated up to the first, standing from the second
ARM_SWING = 0.02  # m a frame: a bent elbow stepping this much faster than the fitted one swings round
ARM_EASE = 4  # frames: an arm bent to its pushed wrist fades in and out over this many (``_arm_bend_weight``)
MAX_PUSH = 0.10  # m: a joint moved farther is not a contact to clean up but a motion to remake
BONE_FRACTIONS = (0.25, 0.5, 0.75)  # the bone points the penetration metric tests (hoigen.eval.body)
STEP = 0.01  # m: central differences of the field
BOX_PAD = 0.05  # m around each object's box where its field is read (trilinear reach: under a voxel)
UNDERSIDE_ROOM = 0.10  # m above the floor: less room under an object than a limb needs
DOWNWARD = -0.5  # an exit whose direction has a y below this goes down (60 degrees or more)
SIDE_DIRECTIONS = np.array([[0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]], float)  # up, 4 sides
SIDE_MARCH = np.arange(0.01, MAX_PUSH + 1e-9, 0.01)  # m: the side exits tried, no farther than a push


def _normals(field, points: np.ndarray) -> np.ndarray:
    """Unit outward directions (P, 3) of the field at points (P, 3) inside it: minus its gradient
    (read near the objects only: a point inside one is within ``STEP`` of its box)."""
    grad = np.stack(
        [
            field.depth_near((points + STEP * e)[None], BOX_PAD)[0]
            - field.depth_near((points - STEP * e)[None], BOX_PAD)[0]
            for e in np.eye(3)
        ],
        axis=-1,
    )  # (P, 3) towards the inside
    n = -grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-9)
    n[np.linalg.norm(grad, axis=-1) < 1e-9] = [0.0, 1.0, 0.0]  # flat inside a solid block: up
    return n


def _point_sources() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The body's tested points and, per joint, the points whose moves it takes.

    Returns the parent, the child and the fraction of each point, (P,) each with P = 22 + 21 *
    len(BONE_FRACTIONS) (a joint is the point of fraction 0 of the bone (joint, joint)), and (22, C)
    the point indices per joint, padded with P (a point that never moves).
    """
    parent = np.concatenate([np.arange(22)] + [BONES[:, 0]] * len(BONE_FRACTIONS))
    child = np.concatenate([np.arange(22)] + [BONES[:, 1]] * len(BONE_FRACTIONS))
    fraction = np.concatenate([np.zeros(22)] + [np.full(len(BONES), f) for f in BONE_FRACTIONS])
    asks = [np.flatnonzero((parent == j) | (child == j)) for j in range(22)]
    width = max(len(a) for a in asks)
    table = np.full((22, width), len(parent))
    for j, a in enumerate(asks):
        table[j, : len(a)] = a
    return parent, child, fraction, table


POINT_PARENT, POINT_CHILD, POINT_FRACTION, JOINT_ASKS = _point_sources()


def _side_exits(field, points: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(P, 3) the shortest moves taking points (P, 3) ``CLEARANCE`` outside the field, among straight
    up, the four horizontal axes and the horizontal part of ``normal`` (P, 3), tried every centimetre
    up to ``MAX_PUSH`` (``SIDE_MARCH``; a tie goes to the first of those directions); zero for a point
    with no exit that near."""
    flat = normal * [1.0, 0.0, 1.0]
    flat /= np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-9)
    sides = np.broadcast_to(SIDE_DIRECTIONS, (len(points), 5, 3))
    dirs = np.concatenate([sides, flat[:, None]], 1)  # (P, 6, 3)
    tries = points[:, None, None] + SIDE_MARCH[None, :, None, None] * dirs[:, None]  # (P, S, 6, 3)
    outside = field.depth_near(tries.reshape(1, -1, 3), BOX_PAD).reshape(tries.shape[:3]) < -CLEARANCE
    found = outside.any(2)  # (P, S)
    step = np.argmax(found, 1)  # (P,) the first distance with an exit
    rows = np.arange(len(points))
    way = np.argmax(outside[rows, step], 1)  # (P,) the first direction out at that distance
    out = SIDE_MARCH[step, None] * dirs[rows, way]
    out[~found.any(1)] = 0.0
    return out


def body_moves(field, p: np.ndarray) -> np.ndarray:
    """(T, 22, 3) joint moves clearing the joints (T, 22, 3) and the bones' interior points.

    Each point deeper than ``TOLERANCE`` asks to move by m, out along the field's gradient to
    ``CLEARANCE`` outside. A bone point asks both joints of its bone to move by m (the bone is carried
    out whole: a shin through a bed's edge has both its ends outside; sharing the move by the point's
    place on the bone would move one end more than the point, which flips the bone). Each joint takes
    the largest move asked of it.
    """
    f = POINT_FRACTION[None, :, None]
    points = (1 - f) * p[:, POINT_PARENT] + f * p[:, POINT_CHILD]  # (T, P, 3)
    depth = field.depth_near(points, BOX_PAD).reshape(-1)  # (T * P,) + inside; -inf far from all
    deep = depth > TOLERANCE
    if not deep.any():
        return np.zeros_like(p)
    flat = points.reshape(-1, 3)
    move = np.zeros((len(flat) + 1, 3))  # the last row: the padding point, never moved
    inside = flat[deep]  # (D, 3)
    normal = _normals(field, inside)
    exit_moves = (depth[deep] + CLEARANCE)[:, None] * normal  # (D, 3)
    under = (normal[:, 1] < DOWNWARD) & (inside[:, 1] + exit_moves[:, 1] < UNDERSIDE_ROOM)  # into the floor
    if under.any():
        exit_moves[under] = _side_exits(field, inside[under], normal[under])
    move[:-1][deep] = exit_moves
    t_len, n_points = points.shape[:2]
    out = np.zeros_like(p)
    hot = np.flatnonzero(deep.reshape(t_len, n_points).any(1))  # (H,) frames with a point inside
    rows = hot[:, None, None] * n_points + JOINT_ASKS[None]  # (H, 22, C) into the flat points
    rows = np.where(JOINT_ASKS[None] == n_points, len(flat), rows)
    size = np.sum(move * move, -1)  # (T * P + 1,)
    pick = np.take_along_axis(rows, np.argmax(size[rows], axis=-1)[..., None], axis=-1)[..., 0]  # (H, 22)
    out[hot] = move[pick]
    return out


def push_out(positions: np.ndarray, field) -> tuple[np.ndarray, bool]:
    """Joint positions (T, 22, 3) with the body inside ``field`` moved out (see the module
    docstring), and whether any of its points was inside."""
    from scipy.ndimage import gaussian_filter1d

    p = np.array(positions, dtype=np.float64)
    lowest = np.minimum(p[..., 1], FLOOR)  # (T, 22): no push takes a joint below the floor
    moved = False
    # body_moves is a function of each frame's joints alone: a frame whose joints did not change
    # since the last round keeps its move (after the first round, most frames are far from any object)
    move, read = np.zeros_like(p), np.full_like(p, np.nan)  # (T, 22, 3) each; NaN: never read
    for _ in range(ROUNDS):
        changed = np.flatnonzero(np.any(p != read, axis=(1, 2)))  # (C,) frames to read again
        if len(changed):
            move[changed] = body_moves(field, p[changed])
            read[changed] = p[changed]
        if not np.any(move):
            break
        moved = True
        p += gaussian_filter1d(move, SIGMA, axis=0, mode="nearest")
        d = p - positions  # (T, 22, 3) so far, each joint's at most MAX_PUSH
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        p = positions + d * np.minimum(1.0, MAX_PUSH / np.maximum(n, 1e-12))
        p[..., 1] = np.maximum(p[..., 1], lowest)
    return p, moved


def _bend_pushed_limbs(
    fitted: np.ndarray, pushed: np.ndarray, before: np.ndarray, field, limbs: tuple = LEGS + ARMS
) -> np.ndarray:
    """The fitted joints (T, 22, 3) with each of ``limbs`` (legs, arms) that the push moved (``before``
    -> ``pushed``, both (T, 22, 3)) bent by two-bone IK so that its ankle (wrist) is where the push put
    it; an arm only on the frames where that takes it no deeper into ``field`` (``_arm_bend_weight``).

    The fit swings each bone toward its pushed child but keeps its length, so a pushed end joint
    comes back toward where it was: a wrist pushed out of a sofa's cushion sank back 0.5-0.8 cm a
    fit, and stayed 3 cm in after all of them."""
    out = fitted.copy()
    for limb in limbs:
        moved = list(limb[1:])  # the middle joint, the end and what it carries
        frames = np.flatnonzero(np.any(pushed[:, moved] != before[:, moved], axis=(1, 2)))
        if not len(frames):
            continue
        end = limb[2]
        if limb in LEGS:
            shift_end(out, frames, limb, pushed[frames, end] - out[frames, end])
            continue
        bent = fitted.copy()
        shift_end(bent, frames, limb, pushed[frames, end] - bent[frames, end])
        weight = _arm_bend_weight(fitted, bent, limb, field)  # (T,)
        out[:, moved] += weight[:, None, None] * (bent[:, moved] - fitted[:, moved])
    return out


def _arm_bend_weight(fitted: np.ndarray, bent: np.ndarray, arm: tuple[int, int, int], field) -> np.ndarray:
    """(T,) how much of the bent arm to take: 1 where its points (``BONE_FRACTIONS`` of the upper arm
    and the forearm, and the joints) are no deeper inside ``field`` than the fitted arm's and than
    ``TOLERANCE``, and its elbow steps at most ``ARM_SWING`` a frame more than the fitted one's, else 0,
    eased over ``ARM_EASE`` frames so that no frame jumps.

    Bent to its pushed wrist, an arm lying across an armrest or along a mattress put its forearm into
    it (3.6 cm; the held-out lying clip's penetration 0.36 -> 0.53 %); getting up off a bed, with the
    wrist pushed past the shoulder, the bent elbow swung round, 0.16 m in a frame (the fitted one 0.1)."""
    from scipy.ndimage import gaussian_filter1d, minimum_filter1d

    f = np.array([0.0, *BONE_FRACTIONS, 1.0])[:, None]  # (B, 1)

    def depth(p):  # (T,) the arm's deepest point
        j = p[:, list(arm)]  # (T, 3, 3) shoulder, elbow, wrist
        pts = (1 - f)[None, None] * j[:, :-1, None] + f[None, None] * j[:, 1:, None]  # (T, 2, B, 3)
        return field.depth_near(pts.reshape(len(p), -1, 3), BOX_PAD).max(axis=1)

    was, now = depth(fitted), depth(bent)
    keep = now <= np.maximum(was, TOLERANCE)  # (T,)
    # where the bent elbow swings round faster than the fitted one: a new pose, not a correction
    step = [np.linalg.norm(np.diff(p[:, arm[1]], axis=0), axis=-1) for p in (bent, fitted)]  # (T - 1,) each
    swings = step[0] > step[1] + ARM_SWING
    keep[1:] &= ~swings
    keep[:-1] &= ~swings
    keep = keep.astype(float)
    return np.clip(gaussian_filter1d(minimum_filter1d(keep, 2 * ARM_EASE + 1), ARM_EASE / 2), 0.0, 1.0)


def fit_clear(positions: np.ndarray, rotations: np.ndarray, offsets: np.ndarray, field):
    """``fit_skeleton`` of the joints (its seated feet folded onto the floor, ``floor.fold_and_refit``,
    drawn in where a thigh goes into the seat, ``seated_legs.draw_in_feet``, and a hanging leg's thigh
    turned up out of it, ``seated_legs.raise_hanging_thighs``), then push and fit
    alternated up to ``FITS`` times (each fit's pushed limbs bent to their pushed ankles and wrists), the
    changes smoothed, then up to ``FINAL_PUSHES`` more pushes and fits where the body does not lie, then
    onto the floor (``floor.onto_floor``) and ``push_standing``: world positions (T, 22, 3) and
    rotations (T, 22, 3, 3) of a rigid skeleton (where no fitted joint is inside, the fit alone: the
    caller's floor step follows). The floor comes before the standing push: lifted after it, a body
    standing up from a sofa with a toe under the floor rose 4-6 cm, a shin into the seat's front (2.4
    -> 5.2 cm inside)."""
    from scipy.ndimage import gaussian_filter1d

    # first the seated feet onto the floor and drawn in where a thigh goes into the seat: the
    # pushes then see the knees
    pos, rot = fold_and_refit(*fit_skeleton(positions, rotations, offsets), offsets)
    seated = raise_hanging_thighs(draw_in_feet(lift_out_of_seat(pos, field), field), field)
    pos, rot = refit_moved(seated, pos, rot, offsets)
    start = pos
    for _ in range(FITS):
        pushed, moved = push_out(pos, field)
        if not moved:  # the fitted joints are all outside
            break
        fitted, rot = fit_skeleton(pushed, rot, offsets)
        pos, rot = fit_skeleton(_bend_pushed_limbs(fitted, pushed, pos, field), rot, offsets)
    if pos is start:
        return pos, rot
    # the fits' changes smoothed over time once more, then fitted: each fit re-aims a leg at its
    # pushed ankle, and as a foot swept past under the hip the knee's bend plane turned with it,
    # a knee moving 0.3 m in a frame (getting up over an armrest, off a bed)
    change = gaussian_filter1d(pos - start, SIGMA, axis=0, mode="nearest")
    pos, rot = fit_skeleton(start + change, rot, offsets)
    # that smoothing spreads a brief push over its neighbours and leaves part of it undone: on the train
    # sofas and beds a knee or a foot stayed 5-12 cm inside for 1-7 upright frames of a walk or a
    # stand-up. Pushed and fitted again (no leg bent this time: nothing re-aims a leg; the arms are,
    # or the fit sinks a wrist back into the cushion it was pushed out of), at most FINAL_PUSHES
    # times, but not while lying: a lying body pressed into the mattress, pushed and fitted so,
    # stepped 0.13-0.17 m in a frame on the unseen-furniture benchmark's beds
    for _ in range(FINAL_PUSHES):
        pushed, moved = push_out(pos, field)
        if not moved:
            break
        sitting_or_up = (torso_from_vertical(pos) < FINAL_TORSO).astype(float)  # (T,)
        weight = gaussian_filter1d(sitting_or_up, SIGMA, mode="nearest")[:, None, None]
        target = pos + weight * (pushed - pos)
        fitted, rot = fit_skeleton(target, rot, offsets)
        pos, rot = fit_skeleton(_bend_pushed_limbs(fitted, target, pos, field, ARMS), rot, offsets)
    pos, rot = onto_floor(pos, rot, offsets)
    return push_standing(pos, field), rot


def push_standing(positions: np.ndarray, field) -> np.ndarray:
    """Joint positions (T, 22, 3) with each standing body that is still inside moved whole, sideways
    (``STANDING_PUSHES`` rounds of its deepest joint's push, horizontal, smoothed over time; in all at
    most ``MAX_PUSH``).

    Stepping away along an armchair's front, a knee stayed inside: pushed alone, the knee came back in
    with the fit, which keeps the hip and the foot (after two final pushes 6 cm inside, after four
    7.5). A translation needs no fit. How much a frame stands is ``_risen``: a seated body, its
    pelvis near the seat, stays where it sits."""
    from scipy.ndimage import gaussian_filter1d

    positions = np.asarray(positions, dtype=np.float64)
    pos = positions.copy()
    standing = None
    for _ in range(STANDING_PUSHES):
        pushed, moved = push_out(pos, field)
        if not moved:
            break
        if standing is None:
            standing = gaussian_filter1d(_risen(pos, field), SIGMA, mode="nearest")[:, None]  # (T, 1)
        move = (pushed - pos) * np.array([1.0, 0.0, 1.0])  # (T, 22, 3) horizontal
        deepest = np.argmax(np.sum(move * move, axis=-1), axis=1)  # (T,)
        shift = standing * move[np.arange(len(pos)), deepest]  # (T, 3)
        total = pos[:, PELVIS] - positions[:, PELVIS]  # (T, 3) so far
        total = total + gaussian_filter1d(shift, SIGMA, axis=0, mode="nearest")
        total *= np.minimum(1.0, MAX_PUSH / np.maximum(np.linalg.norm(total, axis=1), 1e-12))[:, None]
        pos = positions + total[:, None]  # (T, 22, 3) each frame moved whole, at most MAX_PUSH
    return pos


def _risen(positions: np.ndarray, field) -> np.ndarray:
    """(T,) 0 (seated) .. 1 (standing): how high each frame's pelvis is over the nearest solid below it
    (the seat, else the floor), between the ``RISEN`` heights."""
    pelvis = positions[:, PELVIS]  # (T, 3)
    drop = np.arange(0.02, RISEN[1] + 1e-9, 0.02)  # (D,) m below the pelvis
    column = pelvis[:, None] - drop[None, :, None] * np.array([0.0, 1.0, 0.0])  # (T, D, 3)
    solid = field.depth_near(column, BOX_PAD) > 0  # (T, D)
    solid |= column[..., 1] < FLOOR
    over = np.where(solid.any(axis=1), drop[np.argmax(solid, axis=1)], np.inf)  # (T,)
    return np.clip((over - RISEN[0]) / (RISEN[1] - RISEN[0]), 0.0, 1.0)
