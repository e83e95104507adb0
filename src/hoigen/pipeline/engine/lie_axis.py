"""The lying body turned onto its goal pose's line: along the bed.

``align_lying`` turns each lie goal so that its goal pose lies along the lying surface's length, but
the motion stage reaches that pose only roughly: on the train and development lie objects the held
body's pelvis -> head line lay 3-19 degrees off the goal pose's (10-20 cm per joint), the same angle
for the same goal pose, and the real lying clips lie within 10 degrees of their bed's length. So the
hold's body is turned about the vertical through its pelvis by the hold's median angle from the goal
pose's line (the line has no sign: the nearer end), at most ``MAX_TURN`` (a larger one is a body
lying some other way, which this does not fix), faded in and out with the seated height's weight
(``seat_height.task_weight``) so that the lie-down and the get-up carry it. A hold whose pelvis ->
head line on the floor is shorter than ``goal.FLAT_AXIS`` does not lie flat and is left as it is.
The chain turns only lies on goals it found (``align_lying``); a given goal's heading is the user's.
Conventions: pose features (T, 22 x 12) in each frame's root frame (+Z forward, +X left, +Y up; per
joint position 0:3, forward axis 3:6, up axis 6:9, velocity 9:12); angles as atan2(x, z).
"""

from __future__ import annotations

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.clips import LIEDOWN
from hoigen.geometry import planar
from hoigen.pipeline.engine.goal import FLAT_AXIS
from hoigen.pipeline.engine.seat_height import task_weight

MAX_TURN = np.radians(45.0)


def goal_line(goal_root: np.ndarray, goal_pose: np.ndarray) -> np.ndarray:
    """(2,) world xz of a goal pose's pelvis -> head line; goal_root (4,), goal_pose (264,)."""
    p = goal_pose.reshape(22, 12)
    v = planar.vectors_to_world((p[sk.HEAD, :3] - p[sk.PELVIS, :3])[None], goal_root)[0]
    return v[[0, 2]]


def yaw_about_pelvis(pose: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Poses (T, 22, 12) turned by ``angle`` (T,) radians about the vertical through each pelvis."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]  # (T, 1)
    out = pose.copy()
    pivot = pose[:, sk.PELVIS, :3].copy()
    out[:, :, 0:3] -= pivot[:, None]
    for j in (0, 3, 6, 9):  # position, forward axis, up axis, velocity
        x, z = out[:, :, j].copy(), out[:, :, j + 2].copy()
        out[:, :, j], out[:, :, j + 2] = c * x + s * z, c * z - s * x
    out[:, :, 0:3] += pivot[:, None]
    return out


def turn_along(
    roots: np.ndarray, poses: np.ndarray, states: np.ndarray, first: int, hold: tuple[int, int], action: int,
    line: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Poses (T, 264) of one task with its lying body turned onto ``line`` (2,) world xz (module
    docstring): roots (T, 4) world, states (T, 122), the task from ``first`` (its approach's first
    frame), its ``hold`` [first, last] frames."""
    if action != LIEDOWN:
        return poses
    p = poses.reshape(len(poses), 22, 12)
    h0, h1 = hold
    held = slice(h0, max(h1, h0) + 1)
    body = planar.vectors_to_world((p[held, sk.HEAD, :3] - p[held, sk.PELVIS, :3])[:, None], roots[held])
    body = body[:, 0]  # (H, 3) the held body's pelvis -> head line, world
    if np.median(np.hypot(body[:, 0], body[:, 2])) < FLAT_AXIS:
        return poses
    off = np.arctan2(line[0], line[1]) - np.arctan2(body[:, 0], body[:, 2])  # (H,)
    off = (off + 0.5 * np.pi) % np.pi - 0.5 * np.pi  # the line has no sign: the nearer end
    angle = float(np.median(off))
    if angle == 0.0 or abs(angle) > MAX_TURN:
        return poses
    weight, last = task_weight(states, hold, action)
    out = p.copy()
    out[first:last] = yaw_about_pelvis(p[first:last], weight[first:last] * angle)
    return out.reshape(poses.shape)
