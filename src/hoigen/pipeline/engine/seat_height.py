"""The seated (or lying) body brought to the height of its goal.

The motion stage regresses the pelvis height of a seated person to the data's typical seat: on the
bundled chair scaled by 1.4 (goal pelvis 0.73 m) the hold's pelvis sat at 0.55 m, inside the seat
on 63-98 % of its frames; on a sofa (goal 0.52 m) at 0.48-0.51 m. The goal (the geometric finder's
seat surface + 0.1 m, or the given goal) knows the surface. So each task's frames are lifted (or
lowered) by the gap between the goal's pelvis height and the hold's median pelvis height, weighted
per frame by the interaction's action weight (0 while walking, 1 while seated: the body sinks onto
the seat as it sits down and rises with it as it gets up; at least over ``RAMP`` frames). Whole-body
vertical shifts keep every bone; feet on a high seat hang, as they do. Conventions: pose features
(T, 22 x 12) with joint heights above the floor in element 1 of each joint (``hoigen.data.features``).
"""

from __future__ import annotations

import numpy as np

from hoigen.pipeline.engine.chain import STYLE_PIVOT

MAX_SHIFT = 0.3  # m: a larger gap is a wrong goal, not a seat height
RAMP = 20  # frames: the shortest fade of the shift before and after the hold (2/3 s)


def settle_on_goal(
    poses: np.ndarray, states: np.ndarray, first: int, hold: tuple[int, int], goal_height: float, action: int
) -> np.ndarray:
    """Poses (T, 264) of one task shifted towards its goal height (see the module docstring): the
    frames from ``first`` (its approach's first) until its action weight falls below 5 % after the
    ``hold`` [first, last] frames, whose median pelvis height is compared with ``goal_height``."""
    out = poses.copy()
    p = out.reshape(len(out), 22, 12)
    h0, h1 = hold
    seated = p[h0 : max(h1, h0) + 1, 0, 1]
    shift = float(np.clip(goal_height - np.median(seated), -MAX_SHIFT, MAX_SHIFT))
    weight, last = task_weight(states, hold, action)
    p[first:last, :, 1] += (weight[first:last] * shift)[:, None]
    return out


def task_weight(states: np.ndarray, hold: tuple[int, int], action: int) -> tuple[np.ndarray, int]:
    """(T,) how much of a change of the seated body a frame takes, and the frame after the task's
    last (see the module docstring): the interaction's action weight, 1 on the ``hold`` [first, last]
    frames, faded in and out over at least ``RAMP`` frames."""
    h0, h1 = hold
    weight = np.clip(states[:, STYLE_PIVOT][:, action], 0.0, 1.0)  # (T,)
    # the shift fades in and out over at least RAMP frames: a leave whose first frame is already
    # labelled Walk dropped a lying body 13 cm in one frame. Weights are only raised: 1 on the hold,
    # then no frame's weight more than 1 / RAMP from its neighbours'
    weight[h0 : max(h1, h0) + 1] = 1.0
    for t in range(1, len(weight)):
        weight[t] = max(weight[t], weight[t - 1] - 1.0 / RAMP)
    for t in range(len(weight) - 2, -1, -1):
        weight[t] = max(weight[t], weight[t + 1] - 1.0 / RAMP)
    after = np.flatnonzero(weight[h1:] <= 0.0)
    last = h1 + int(after[0]) if len(after) else len(weight)  # a later task of the same action is its own
    return weight, last


def keep_height(poses, states, first, hold, goal_height, action) -> np.ndarray:
    """The ablation: the motion stage's heights as they come."""
    return poses
