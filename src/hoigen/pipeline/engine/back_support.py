"""The seated (or lying) body leans back only as far as something holds its back.

The motion learned to lean back from the capture clips, where a backrest is always there (armchairs
median -19 degrees, sofas -37). On furniture without one it leans back all the same: on the
benchmark's low tables -30 degrees into the air (the real clips on tables lean forward, at most 24
degrees back), on chairs with their backrest out of reach -32. The real clips say when a lean needs
support (``scripts/real_back_support.py``, docs/eval/motion_quality.md section 33): of their 55
sits, the 12 leaning back more than 25 degrees all rest their back on the object (the points
``BACK_DEPTH`` behind its spine within ``TOUCH`` of it in 9, within 5.2 cm in all), and the 9 leaning
back with their back more than 10 cm from it lean at most 24 degrees (tables), 7 of them 15 or less.

Sitting: a hold leaning back more than ``FREE_LEAN`` is brought upright, about the pelvis and the
root's left axis, to where its back first meets a surface on the way back from ``FREE_LEAN`` (it
leans back until it rests on the backrest), or to ``FREE_LEAN`` where nothing meets it before its
own lean. Lying: a torso raised more than 90 - ``LIE_FLAT`` degrees off flat, leaning away from where
its hips face, is lowered the way it leans until its back rests (at most flat); one leaning the way
its hips face is left (lowering it would lay it face down).
A turn that would push a body point deeper into the object than ``SINK`` or than it was (hands
resting on a sofa's seat beside the thighs go down as the torso comes up) is not taken: the most
upright such turn, or none. The turn is the hold's (its median-leaning frame decides), faded in and
out with the seated height's weight (``seat_height.task_weight``), so the sit-down and the get-up
carry it. The goal pose itself was tried first: the motion stage drew the hold back to -25 degrees
from a goal pose at -10. Leaning forward is left as it is, but for a hunch over a seat with a
backrest: a sit leaning forward more than ``HUNCH`` whose back (its points ``BACK_ABOVE`` over the
pelvis or higher) would come within ``BACK_NEAR`` of a surface leaning back to ``BACK_REACH`` sits
up to ``HUNCH``. The real clips on sofas, every one with a backrest, lean forward 17 degrees at
most; the motion hunched 24-38 degrees forward on the front of deep unseen sofas. On tables and
stools, with nothing behind, the real clips lean forward up to 49 degrees, and so may the motion.
Conventions: pose features (T, 22 x 12) in each frame's root frame (+Z forward, +X left, +Y up; per
joint position 0:3, forward axis 3:6, up axis 6:9, velocity 9:12); pitch positive forward.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.clips import LIEDOWN, SIT
from hoigen.geometry import planar
from hoigen.pipeline.engine.seat_height import task_weight

FREE_LEAN = np.radians(-15.0)  # the most a seated body leans back with nothing behind it
HUNCH = np.radians(15.0)  # the most a seated body leans forward with a backrest behind it ...
BACK_REACH = np.radians(-60.0)  # ... that its back comes within BACK_NEAR of leaning back this far
BACK_NEAR = 0.1  # m, of the back's points at least BACK_ABOVE over the pelvis
BACK_ABOVE = 0.1  # m
STEP = np.radians(2.5)  # the search's step, from FREE_LEAN back to the motion's lean
SINK = 0.015  # m: a turn may take a body point this deep into the object, or as deep as it was
# lying: a torso less than LIE_FLAT from vertical is lowered until its back rests, at most to flat
LIE_FLAT, FLAT = np.radians(70.0), np.radians(90.0)
BACK_DEPTH = 0.09  # m: the back's surface behind the spine joints
TOUCH = 0.03  # m: a back point this near a surface rests on it
# the upper body: the spine and everything above it turns with the lean
UPPER = np.array([sk.SPINE1, sk.SPINE2, sk.SPINE3, sk.NECK, sk.HEAD, sk.LEFT_COLLAR, sk.LEFT_SHOULDER,
                  sk.LEFT_ELBOW, sk.LEFT_WRIST, sk.RIGHT_COLLAR, sk.RIGHT_SHOULDER, sk.RIGHT_ELBOW,
                  sk.RIGHT_WRIST])  # fmt: skip
BACK = np.array([sk.SPINE2, sk.SPINE3, sk.NECK])  # the joints whose back rests on a backrest


def _torso(pose: np.ndarray) -> np.ndarray:
    """(K, 3) the pelvis -> neck line of poses (K, 22, 12), in their root frames."""
    return pose[:, sk.NECK, :3] - pose[:, sk.PELVIS, :3]


def torso_pitch(pose: np.ndarray) -> np.ndarray:
    """(K,) radians the pelvis -> neck line leans forward from vertical; pose (K, 22, 12)."""
    t = _torso(pose)
    return np.arctan2(t[:, 2], t[:, 1])


def _axis_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations by ``angle`` (K,) about unit ``axis`` (K, 3) (Rodrigues)."""
    k = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    cross = np.zeros((len(k), 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    cross -= cross.transpose(0, 2, 1)
    return c * np.eye(3) + s * cross + (1 - c) * np.einsum("ka,kb->kab", k, k)


def tilt(pose: np.ndarray, angle: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Poses (K, 22, 12) with the upper body turned by ``angle`` (K,) radians about ``axis`` (K, 3)
    through the pelvis."""
    out = pose.copy()
    r = _axis_matrix(axis, angle)[:, None]  # (K, 1, 3, 3)
    pivot = pose[:, sk.PELVIS : sk.PELVIS + 1, :3]  # (K, 1, 3)
    up = pose[:, UPPER]
    out[:, UPPER, 0:3] = pivot + np.einsum("kjab,kjb->kja", r, up[..., 0:3] - pivot)
    out[:, UPPER, 3:6] = np.einsum("kjab,kjb->kja", r, up[..., 3:6])
    out[:, UPPER, 6:9] = np.einsum("kjab,kjb->kja", r, up[..., 6:9])
    return out


def _lowering_axis(pose: np.ndarray) -> np.ndarray:
    """(K, 3) the axis about which a positive turn lowers the torso (K, 22, 12) towards the floor
    direction it leans to: up x its horizontal direction."""
    t = _torso(pose)
    h = t * [1.0, 0.0, 1.0]
    h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-9)
    return np.cross([0.0, 1.0, 0.0], h)


def _from_vertical(pose: np.ndarray) -> np.ndarray:
    """(K,) radians of the pelvis -> neck line from vertical."""
    t = _torso(pose)
    return np.arctan2(np.linalg.norm(t[:, [0, 2]], axis=-1), t[:, 1])


def _back_points(pose: np.ndarray) -> np.ndarray:
    """(K, 3, 3) points on the back's surface behind the ``BACK`` joints, in the root frame: the side of
    the torso that faces down (a body leaning back or lying on its back)."""
    t = _torso(pose)
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    down = np.array([0.0, -1.0, 0.0]) - (-t[:, 1:2]) * t  # -up less its part along the torso
    down /= np.maximum(np.linalg.norm(down, axis=-1, keepdims=True), 1e-9)
    return pose[:, BACK, :3] + BACK_DEPTH * down[:, None]


def _turned(pose1: np.ndarray, turns: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(A, 22, 12) the pose (1, 22, 12) turned by each of ``turns`` (A,) radians about ``axis`` (3,)."""
    return tilt(np.repeat(pose1, len(turns), 0), turns, np.repeat(axis[None], len(turns), 0))


def _depths(field, turned: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per candidate pose (A, 22, 12) in the frame of the world root (4,): the distance (A,) from its
    back to the object, and its deepest body point inside the object (A,; joints and bone points)."""
    roots = np.repeat(root[None], len(turned), 0)
    back = np.asarray(field.distance(planar.root_to_world(_back_points(turned), roots))).min(axis=1)
    inside = np.asarray(field.signed_distance(sk.body_points(planar.root_to_world(turned[..., :3], roots))))
    return back, inside.max(axis=1)


def supported_turn(field, pose: np.ndarray, root: np.ndarray, action: int = SIT) -> tuple[float, np.ndarray]:
    """(angle, axis (3,)): the turn of a seated (``SIT``) or lying (``LIEDOWN``) pose (22, 12) with its
    world root (4,) to how it leans on its support (module docstring); angle 0 where it stays."""
    pose1 = pose[None]
    if action == SIT:
        p0 = float(torso_pitch(pose1)[0])
        axis = np.array([1.0, 0.0, 0.0])
        if p0 > HUNCH:
            return _sit_up(field, pose1, root, p0), axis
        if p0 >= FREE_LEAN:
            return 0.0, axis
        turns = np.append(np.arange(FREE_LEAN, p0, -STEP), p0) - p0  # (A,) upright first, the motion's last
    else:
        a0 = float(_from_vertical(pose1)[0])
        t = pose[sk.NECK, :3] - pose[sk.PELVIS, :3]
        facing = pose[sk.PELVIS, 3:6]  # the pelvis's forward axis: lowering along it lies face down
        if a0 >= LIE_FLAT or t[[0, 2]] @ facing[[0, 2]] >= 0.0:
            return 0.0, np.array([1.0, 0.0, 0.0])
        turns = np.append(np.arange(a0, FLAT, STEP), FLAT) - a0  # (A,) the motion's first, then lower
        axis = _lowering_axis(pose1)[0]
    back, deepest = _depths(field, _turned(pose1, turns, axis), root)
    own = int(np.argmin(np.abs(turns)))  # the motion's own lean: its depth may stay
    ok = deepest <= max(deepest[own], SINK)  # (A,) no body point pushed deeper into the object
    touch = np.flatnonzero(ok & (back <= TOUCH))
    if len(touch):
        return float(turns[touch[0]]), axis
    return (float(turns[np.flatnonzero(ok)[0]]) if action == SIT else 0.0), axis


def lean_on_support(
    roots: np.ndarray, poses: np.ndarray, states: np.ndarray, first: int, hold: tuple[int, int], action: int,
    field,
) -> np.ndarray:  # fmt: skip
    """Poses (T, 264) of one task with its sit or lie leaning as its support allows (module docstring):
    roots (T, 4) world, states (T, 122), the task from ``first`` (its approach's first frame), its
    ``hold`` [first, last] frames, ``field`` the target's."""
    if action not in (SIT, LIEDOWN):
        return poses
    p = poses.reshape(len(poses), 22, 12)
    h0, h1 = hold
    pitch = (torso_pitch if action == SIT else _from_vertical)(p[h0 : max(h1, h0) + 1])
    mid = h0 + int(np.argmin(np.abs(pitch - np.median(pitch))))  # the hold's median lean, a real frame
    angle, axis = supported_turn(field, p[mid], roots[mid], action)
    if angle == 0.0:
        return poses
    weight, last = task_weight(states, hold, action)
    out = p.copy()
    out[first:last] = tilt(p[first:last], weight[first:last] * angle, np.repeat(axis[None], last - first, 0))
    return out.reshape(poses.shape)


def _sit_up(field, pose1: np.ndarray, root: np.ndarray, p0: float) -> float:
    """The turn of a seated pose (1, 22, 12) with its world root (4,), hunched forward (pitch ``p0`` >
    ``HUNCH``), up to ``HUNCH`` where a backrest is behind it (module docstring), as far up as no body
    point goes deeper into the object; 0 with nothing behind it (a table top, a stool)."""
    back_turns = np.arange(0.0, BACK_REACH - p0, -STEP)  # (B,) leaning back from the motion's lean
    turned = _turned(pose1, back_turns, np.array([1.0, 0.0, 0.0]))
    # the back's points BACK_ABOVE over the pelvis or higher: leaning far back on a low seat, the lower
    # ones came within BACK_NEAR of the seat itself (a 0.22 m table top behind the pelvis)
    points = _back_points(turned)  # (B, 3, 3) root frame
    high = points[..., 1] >= turned[:, sk.PELVIS : sk.PELVIS + 1, 1] + BACK_ABOVE  # (B, 3)
    world = planar.root_to_world(points, np.repeat(root[None], len(back_turns), 0))
    near = np.asarray(field.distance(world.reshape(-1, 3))).reshape(high.shape) <= BACK_NEAR
    if not np.any(near & high):
        return 0.0
    turns = np.append(np.arange(HUNCH, p0, STEP), p0) - p0  # (A,) most upright first, the motion's last
    _, deepest = _depths(field, _turned(pose1, turns, np.array([1.0, 0.0, 0.0])), root)
    ok = deepest <= max(deepest[-1], SINK)  # (A,) no body point pushed deeper into the object
    return float(turns[np.flatnonzero(ok)[0]])
