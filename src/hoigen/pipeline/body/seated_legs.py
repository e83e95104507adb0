"""A seated thigh on the seat, not through it: the foot drawn in so that the knee rises.

The motion stage's seated legs are those of the data's seats. Sat back in a deep armchair, the knee
hangs below the seat's front edge and the thigh passes through the edge: the thighs' middle was
3-4.5 cm inside on every held frame (the real armchair clips: 2.1-2.8 cm, the median hold). The
push-out cannot lift such a thigh: its hip hangs from the pelvis and its ankle stands on the floor,
and a two-bone chain with both ends fixed only swivels. A person draws the feet in instead, and the
knees rise. So, on each frame where a seated leg (hip height at most ``floor.FOLD_NONE`` of the hip ->
knee -> ankle length, its ankle within ``FOOT_DOWN`` of the floor and still, ``STILL``) has a point
of its thigh or shin more than ``TOLERANCE`` inside the object, the ankle and toe move along the
floor toward the point below the hip by the shortest of ``DRAWS`` that leaves the leg's points no
deeper than ``TOLERANCE`` (else by the one leaving them least deep, where that is at least ``GAIN``
less deep than before), the knee following by two-bone IK (``foot_cleanup.shift_end``). A
stretch of seated frames holds its largest draw where that takes the leg and foot no deeper
(``_held``: a foot drawn in stays, rather than going in and out as the thigh dips), then the draws
are spread over time (a running maximum over ``SPREAD`` frames, then a Gaussian of ``SIGMA``
frames) so that no frame jumps.

The hips, too, can sit in the seat: on a seat that slopes down toward its back the held hips and the
thighs' first quarter were 2-3.4 cm inside on every held frame (a development armchair), deeper
than the real armchair clips on 7 of 12 samples. Neither the push-out (the hips hang from the
pelvis) nor a draw reaches them. So on frames where both legs are seated and the torso sits
(within ``SITTING_DEGREES`` of vertical), the body is raised by as
much as its pelvis, hips and thighs' first quarters are deeper than ``TOLERANCE``, at most
``MAX_LIFT`` (the capture clips press into their cushions: lifted up to 5 cm, the held-out armchair
clip's pelvis went 4 cm off its goal and its penetration rose 0.17 -> 1.70 %), spread over time as
the draws are; a still foot on the floor stays, its knee following by two-bone IK
(``lift_out_of_seat``).

On a seat too high for the feet to reach the floor, the leg hangs: no foot to draw in. On an unseen
L-sofa whose seat is 0.68 m high, the motion stage's thighs sloped down 16 degrees from the hip, as on
the data's lower seats, and cut the seat's front edge (the thigh's middle 4.7 cm inside on every held
frame). A person's thigh rests on such a seat, the shin hanging from the knee. So, on each frame
where a still leg (``STILL``) of a sitting torso or a still reclined one (``RECLINED_DEGREES``,
``TORSO_STILL``) hangs (its ankle more than ``FOOT_DOWN`` over the floor and ``SHIN_DROP`` below
the knee, the knee below the hip) and a point of its thigh is more than ``TOLERANCE`` inside, the
thigh turns up about its hip, the shin hanging from the knee as it hung, by the smallest of
``RAISES`` that leaves the leg and foot no deeper than ``TOLERANCE``
(else the least deep, where that is ``GAIN`` less deep), held over the seated stretch and spread over
time as the draws are (``raise_hanging_thighs``).
Conventions: world metres, +Y up, joints of the 22-joint body; SDF positive inside.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from hoigen.data.skeleton import torso_from_vertical
from hoigen.pipeline.body.floor import FOLD_NONE, hip_height_ratio
from hoigen.pipeline.body.foot_cleanup import LEGS, shift_end, two_bone_ik
from hoigen.pipeline.body.skeleton_fit import FLOOR

TOLERANCE = 0.01  # m inside that is left alone (as the push-out's)
GAIN = 0.005  # m: a draw that clears less than this is not worth it
DRAWS = np.arange(0.02, 0.201, 0.02)  # m along the floor, tried shortest first
SPREAD, SIGMA = 9, 4.0  # frames of the draws' running maximum and their Gaussian
HOLD_EASE = 15  # frames at each end of a stretch seated where its held draw eases to each frame's own
FRACTIONS = np.array([0.25, 0.5, 0.75])  # the points of a bone that are tested
BOX_PAD = 0.05  # m around the object's box where its field is read
# m: an ankle this near the floor has its foot down (a leg resting along a sofa's seat has its ankle
# at the seat's height: there is no floor to draw it along)
FOOT_DOWN = 0.25
# m a frame: a seated foot is still (its ankle slower than this, 0.45 m/s, over ``SPREAD`` frames).
# Lying down onto a sofa, the legs swing through its seat with the ankles still near the floor:
# drawn in, a knee shot up 0.2-0.6 m in a frame
STILL = 0.015


def _leg_depth(field, hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """(F,) the deepest of a leg's knee and its thigh's and shin's points ((F, 3) joints each)."""
    f = FRACTIONS[None, :, None]
    thigh = hip[:, None] + f * (knee - hip)[:, None]  # (F, 3, 3)
    shin = knee[:, None] + f * (ankle - knee)[:, None]
    points = np.concatenate([thigh, knee[:, None], shin], axis=1)  # (F, 7, 3)
    return np.maximum(field.depth_near(points, BOX_PAD).max(axis=1), -1.0)  # -inf far from the box


MAX_LIFT = 0.02  # m: the most a seated body is raised out of its seat
RAISES = np.radians(np.arange(2.0, 24.1, 2.0))  # a hanging leg's turns up about its hip, smallest first
SITTING_DEGREES = 45.0  # a torso nearer vertical than this sits (a lying body is left alone)
# ... and one nearer than this sits or reclines, where a hanging leg is raised (lying: 64 or more;
# reclined 45-55 degrees in a high sofa's deep seat, the thighs went 4 cm into its front)
RECLINED_DEGREES = 60.0
# m: a hanging shin's ankle is this much lower than its knee, at least, and its thigh slopes down from
# the hip. Lying down onto a bed, the legs lifted onto the mattress (the ankle at the knee's height, or
# the knee lifted over the hip) were raised too, an ankle stepping 0.13-0.135 m in a frame
SHIN_DROP = 0.15
# degrees a frame: a reclined torso (``SITTING_DEGREES`` - ``RECLINED_DEGREES``) turning faster than this
# is lying down (0.8 onto a validation bed, its legs raised 0.14 m as it went), not sitting back
TORSO_STILL = 0.5


def lift_out_of_seat(positions: np.ndarray, field) -> np.ndarray:
    """(T, 22, 3) world positions with the seated body raised where its hips are in the seat of
    ``field`` (module docstring); the input is not changed."""
    out = np.array(positions, dtype=np.float64)
    upright = torso_from_vertical(out) < SITTING_DEGREES  # (T,)
    seated = upright & np.all([hip_height_ratio(out, leg) < FOLD_NONE for leg in LEGS], axis=0)  # (T,)
    frames = np.flatnonzero(seated)
    if len(frames) == 0:
        return out
    hips = out[frames][:, [0] + [leg[0] for leg in LEGS]]  # (F, 3, 3) pelvis and hips
    thighs = np.stack(
        [out[frames, h] + FRACTIONS[0] * (out[frames, k] - out[frames, h]) for h, k, _, _ in LEGS], 1
    )
    depth = field.depth_near(np.concatenate([hips, thighs], axis=1), BOX_PAD).max(axis=1)  # (F,)
    need = np.zeros(len(out))
    need[frames] = np.clip(depth - TOLERANCE, 0.0, MAX_LIFT)
    if not need.any():
        return out
    lift = gaussian_filter1d(maximum_filter1d(need, SPREAD), SIGMA)  # (T,)
    moved = np.flatnonzero(lift > 1e-4)
    before = out.copy()
    out[moved, :, 1] += lift[moved, None]
    for leg in LEGS:  # a foot on the floor stays where it stood
        ankle = leg[2]
        down = moved[before[moved, ankle, 1] < FLOOR + FOOT_DOWN]
        if len(down):
            shift_end(out, down, leg, before[down, ankle] - out[down, ankle])
    return out


def _smallest_clearing(amounts: np.ndarray, moved, before: np.ndarray) -> np.ndarray:
    """(H,) per frame the smallest of ``amounts`` (a draw, a raise) that leaves the leg no deeper than
    ``TOLERANCE``, else the one leaving it least deep; 0 where that gains less than ``GAIN`` on its
    depth ``before`` (H,). ``moved(amount)``: the (H,) amounts taken (a draw stops below the hip) and
    the (H,) depths with them."""
    best, best_depth = np.zeros(len(before)), before.copy()
    for amount in amounts:
        taken, depth = moved(amount)
        take = (best_depth > TOLERANCE) & (depth < best_depth)
        best = np.where(take, taken, best)
        best_depth = np.where(take, depth, best_depth)
    best[before - best_depth < GAIN] = 0.0
    return best


def _still(ankle: np.ndarray) -> np.ndarray:
    """(T,) whether an ankle (T, 3) moves slower than ``STILL`` a frame over ``SPREAD`` frames."""
    speed = np.linalg.norm(np.gradient(ankle, axis=0), axis=-1)  # (T,) m a frame
    return maximum_filter1d(speed, SPREAD) < STILL


def _floor_way(hip: np.ndarray, ankle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit way (F, 3) along the floor from each ankle (F, 3) toward the point below its hip
    (F, 3), and how far that point is (F,)."""
    way = (hip - ankle) * [1.0, 0.0, 1.0]
    room = np.linalg.norm(way, axis=-1)
    return way / np.maximum(room, 1e-9)[:, None], room


def draw_in_feet(positions: np.ndarray, field) -> np.ndarray:
    """(T, 22, 3) world positions with each seated leg that goes into ``field`` drawn in (module
    docstring); the input is not changed."""
    out = np.array(positions, dtype=np.float64)
    if len(out) < 2:  # no speed to tell a still foot by
        return out
    for leg in LEGS:
        hip, knee, ankle, toe = leg
        low_hip = hip_height_ratio(out, leg) < FOLD_NONE  # (T,)
        still = _still(out[:, ankle])  # (T,) not swinging, about now
        seated = np.flatnonzero(low_hip & still & (out[:, ankle, 1] < FLOOR + FOOT_DOWN))  # (F,)
        if len(seated) == 0:
            continue
        before = _leg_depth(field, out[seated, hip], out[seated, knee], out[seated, ankle])  # (F,)
        hot = seated[before > TOLERANCE]  # (H,) the frames to draw in
        if len(hot) == 0:
            continue
        before = before[before > TOLERANCE]
        hp, kn, an = out[hot, hip], out[hot, knee], out[hot, ankle]
        way, room = _floor_way(hp, an)

        def drawn(draw, hp=hp, kn=kn, an=an, way=way, room=room):
            d = np.minimum(draw, room)  # never past the point below the hip
            target = an + d[:, None] * way
            return d, _leg_depth(field, hp, two_bone_ik(hp, kn, an, target), target)

        best = _smallest_clearing(DRAWS, drawn, before)  # (H,) the chosen draw, metres
        if not best.any():
            continue
        draw = np.zeros(len(out))
        draw[hot] = best
        draw = _held(draw, seated, lambda f, d, leg=leg: _drawn_depth(out[f], leg, field, d))
        draw = gaussian_filter1d(maximum_filter1d(draw, SPREAD), SIGMA)  # (T,)
        frames = np.flatnonzero(draw > 1e-4)
        shift = out[frames, hip] - out[frames, ankle]
        shift[:, 1] = 0.0
        room = np.linalg.norm(shift, axis=-1)  # (F,) never past the point below the hip
        shift *= (np.minimum(draw[frames], room) / np.maximum(room, 1e-9))[:, None]
        shift_end(out, frames, leg, shift)
    return out


def _held(draw: np.ndarray, seated: np.ndarray, depth_of) -> np.ndarray:
    """(T,) the draws (T,) of one leg (or its raises) with each stretch of its ``seated`` frames (S,)
    holding its largest, eased back to each frame's own over the stretch's first and last
    ``HOLD_EASE`` frames, where that leaves the leg and its foot no deeper than the frame's own draw
    (or ``TOLERANCE``): ``depth_of(frames (M,), draws (T,))`` is the (M,) depth with ``draws``.

    A thigh dipping in and out of the seat's edge drew the foot in and let it out by 10 cm, back and
    forth, through the hold, and the foot lock then held the foot at its mean, the thigh 2 cm into
    the seat (a low unseen table). Held to a stretch's very end, sitting on a bed's edge before lying
    down, the draw put the lifted legs into the bed; held everywhere, an armchair's drawn feet went
    into its base."""
    held = draw.copy()
    for run in np.split(seated, np.flatnonzero(np.diff(seated) > 1) + 1):
        k = np.arange(len(run))
        ease = np.clip(np.minimum(k, len(run) - 1 - k) / HOLD_EASE, 0.0, 1.0)  # (R,) 0 at the ends
        held[run] = np.maximum(draw[run], ease * draw[run].max())
    more = np.flatnonzero(held > draw)  # (M,)
    if len(more):
        own, longer = (depth_of(more, d[more]) for d in (draw, held))
        worse = more[longer > np.maximum(own, TOLERANCE)]
        held[worse] = draw[worse]
    return held


def _drawn_depth(positions: np.ndarray, leg, field, draw: np.ndarray) -> np.ndarray:
    """(F,) the deepest of a leg's points (``_leg_depth``) and its foot's (ankle, mid-foot, toe) with
    the ankle drawn in by ``draw`` (F,) along the floor toward below the hip; positions (F, 22, 3)."""
    hip, knee, ankle, toe = leg
    hp, kn, an = positions[:, hip], positions[:, knee], positions[:, ankle]
    way, room = _floor_way(hp, an)
    target = an + np.minimum(draw, room)[:, None] * way  # never past the point below the hip
    tip = positions[:, toe] + (target - an)
    foot = np.stack([target, 0.5 * (target + tip), tip], axis=1)  # (F, 3, 3)
    feet = np.maximum(field.depth_near(foot, BOX_PAD).max(axis=1), -1.0)
    return np.maximum(_leg_depth(field, hp, two_bone_ik(hp, kn, an, target), target), feet)


def _raised(hip: np.ndarray, joints: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(F, K, 3) a leg's knee, ankle and toe (F, K, 3) with the thigh turned up about the hip (F, 3) by
    ``angle`` (F,) radians (about the horizontal axis across it) and the shin and foot carried along
    by the knee's move, hanging as they hung: turned with the thigh, a shin stretched forward rose
    with it, the foot 0.5 m over the floor as on a footrest."""
    thigh = joints[:, 0] - hip  # (F, 3)
    axis = np.cross(thigh, [0.0, 1.0, 0.0])  # turning about it takes the thigh toward +Y
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-9)
    # Rodrigues' rotation; the axis is square to the thigh, so its term along the axis is zero
    turned = thigh * np.cos(angle)[:, None] + np.cross(axis, thigh) * np.sin(angle)[:, None]
    return joints + (hip + turned - joints[:, 0])[:, None]


def _raised_depth(field, positions: np.ndarray, leg, angle: np.ndarray) -> np.ndarray:
    """(F,) the deepest of a leg's points and its foot's (ankle, mid-foot, toe) with the leg turned up
    by ``angle`` (F,) about the hip; positions (F, 22, 3)."""
    hip, knee, ankle, toe = leg
    hp = positions[:, hip]
    kn, an, tp = np.moveaxis(_raised(hp, positions[:, [knee, ankle, toe]], angle), 1, 0)
    foot = np.stack([an, 0.5 * (an + tp), tp], axis=1)  # (F, 3, 3)
    feet = np.maximum(field.depth_near(foot, BOX_PAD).max(axis=1), -1.0)
    return np.maximum(_leg_depth(field, hp, kn, an), feet)


def raise_hanging_thighs(positions: np.ndarray, field) -> np.ndarray:
    """(T, 22, 3) world positions with each hanging leg whose thigh goes into ``field`` turned up about
    its hip (module docstring); the input is not changed."""
    out = np.array(positions, dtype=np.float64)
    if len(out) < 2:  # no speed to tell a still foot by
        return out
    torso = torso_from_vertical(out)  # (T,) degrees
    steady = maximum_filter1d(np.abs(np.gradient(torso)), SPREAD) < TORSO_STILL  # not lying down
    sitting = (torso < SITTING_DEGREES) | ((torso < RECLINED_DEGREES) & steady)  # (T,)
    for leg in LEGS:
        hip, knee, ankle, toe = leg
        still = _still(out[:, ankle])
        hangs = (out[:, ankle, 1] >= FLOOR + FOOT_DOWN) & (out[:, knee, 1] - out[:, ankle, 1] > SHIN_DROP)
        hangs &= out[:, knee, 1] < out[:, hip, 1]  # the thigh slopes down (not a knee lifted onto a bed)
        hanging = np.flatnonzero(sitting & still & hangs)  # (F,)
        if len(hanging) == 0:
            continue
        f = FRACTIONS[None, :, None]
        hp, kn = out[hanging, hip], out[hanging, knee]
        thigh = field.depth_near(hp[:, None] + f * (kn - hp)[:, None], BOX_PAD).max(axis=1)  # (F,)
        hot = hanging[thigh > TOLERANCE]  # (H,)
        if len(hot) == 0:
            continue
        before = _raised_depth(field, out[hot], leg, np.zeros(len(hot)))

        def raised(angle, hot=hot, leg=leg):
            a = np.full(len(hot), angle)
            return a, _raised_depth(field, out[hot], leg, a)

        best = _smallest_clearing(RAISES, raised, before)  # (H,) radians
        if not best.any():
            continue
        raise_by = np.zeros(len(out))
        raise_by[hot] = best
        raise_by = _held(raise_by, hanging, lambda f, a, leg=leg: _raised_depth(field, out[f], leg, a))
        raise_by = gaussian_filter1d(maximum_filter1d(raise_by, SPREAD), SIGMA)  # (T,)
        frames = np.flatnonzero(raise_by > 1e-4)
        out[np.ix_(frames, [knee, ankle, toe])] = _raised(
            out[frames, hip], out[np.ix_(frames, [knee, ankle, toe])], raise_by[frames]
        )
    return out
