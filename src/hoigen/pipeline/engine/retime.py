"""Moving at a person's pace: steps in which the pelvis rises or sinks faster than ``PELVIS_SPEED``,
or any joint moves farther than ``JOINT_STEP``, are stretched in time.

The motion stage infills a leg between keyframes 2 s apart, and between the seated pose and the
first walking milestone it stands up in 0.3-0.4 s: on unseen furniture the pelvis rose at up to
1.2-1.9 m/s (the SAMP clips: at most 0.74 m/s up, 0.65 down), the toes swinging 0.13-0.2 m a frame
as the body walked off. Its steps are quick too: a swing foot covered up to 0.14 m a frame while
the pelvis walked at 0.7 m/s, in 52 of the 96 development samples more than 0.10 m (the clips' largest
step: 0.111 m, the real range's top per category 0.10-0.11). Here every step from one frame to the
next lasts ``max(1, speed / PELVIS_SPEED, step / JOINT_STEP)`` frames (at most ``MAX_STRETCH``;
speed: the pelvis height's change over the step; step: the largest world displacement of a joint;
both of the body as it will be shown: the rigid skeleton fitted to the features, its seated feet
folded onto the floor and raised where they still go under it, ``floor.onto_floor``), each run of
stretched steps rounded to a whole number of added frames, and the sample is resampled on the new
time axis: roots (positions linear, headings renormalised), poses and states interpolated linearly,
the pose velocities divided by the stretch. Frames outside the runs are copied as they are, only
later; the phases move with them; the holds (the ``interaction`` phases) are never stretched, so
that they last what was asked.
Conventions: 30 fps, pose features (T, 22 x 12) with a joint's root-frame position at elements 0-2
and the pelvis height at element 1 (features ``hoigen.data.features``), roots planar (x, z, fx, fz).
"""

from __future__ import annotations

import numpy as np

from hoigen.data.skeleton import joint_steps, pelvis_rise
from hoigen.data.windows import FPS
from hoigen.geometry import planar
from hoigen.pipeline.body.floor import onto_floor
from hoigen.pipeline.body.foot_cleanup import contact_runs
from hoigen.pipeline.body.skeleton_fit import fit_skeleton, lift_above_floor, unpack_pose

# m/s: the clips' fastest rise is 0.74, their fastest drop 0.65; at 0.6 the shown body still rose at
# 0.75-1.1 on 14 % of the unseen-furniture samples (the push-out and the foot lock come after)
PELVIS_SPEED = 0.5
MAX_STRETCH = 3.0  # a step lasts at most this many frames
# m: a joint moving farther in one frame (2.4 m/s) is slowed; the final skeleton (fit, feet held) moves up to
# 0.02 m farther than its features (0.09 left 30 of the 96 samples over 0.10 m, this 16)
JOINT_STEP = 0.08
# m: a finished body stepping farther than this in a frame is retimed once more on its own steps (the
# real clips' top per category is 0.10-0.11; 3 of 432 unseen-furniture samples stepped 0.12-0.14 m)
SHOWN_STEP = 0.10
# the finished body is retimed on its own steps at most this many times: a body made again after one
# pass still stepped 0.13-0.14 m elsewhere on 2 of 432 unseen-furniture samples
AGAIN_PASSES = 3
# m/s over ``skeleton.RISE_WINDOW`` frames: a finished body whose pelvis rises or sinks faster
# than this is retimed once more on its own pelvis (``again_where_quick``). A stand-up infilled at
# 2-3 m/s is slowed at most ``MAX_STRETCH`` times by the first pass: it was still shown rising at
# 0.75-1.1 m/s on 26 of 432 unseen-furniture samples (the clips' fastest: 0.74)
SHOWN_RISE = 0.6
VELOCITY = slice(9, 12)  # a joint's velocity inside its 12 pose features


def durations(
    pelvis_height: np.ndarray,
    joint_step: np.ndarray | None = None,
    kept: np.ndarray | None = None,
    must_slow: np.ndarray | None = None,
) -> np.ndarray:
    """(T - 1,) the new duration, in frames, of each step between consecutive frames of a pelvis
    height track (T,) (or several of the same pelvis (K, T): the fastest counts) and, given, the
    largest world joint displacement (T - 1,) metres of each step (see the module docstring); each
    run of stretched steps adds a whole number of frames: rounded, but at least one where the run holds
    a step of ``must_slow`` ((T - 1,) bool; a lone step 0.105 m long asks for 0.3 of a frame, rounded
    to none). ``kept``: (T - 1,) bool, steps that keep their one frame (a hold's)."""
    tracks = np.atleast_2d(np.asarray(pelvis_height, np.float64))  # (K, T)
    speed = np.abs(np.diff(tracks)).max(0) * FPS  # (T - 1,) m/s
    d = np.clip(speed / PELVIS_SPEED, 1.0, MAX_STRETCH)
    if joint_step is not None:
        d = np.maximum(d, np.clip(np.asarray(joint_step) / JOINT_STEP, 1.0, MAX_STRETCH))
    excess = d - 1.0
    if kept is not None:  # before the rounding: the runs then still add whole frames
        excess[kept] = 0.0
    for a, b in contact_runs(excess > 0):  # inclusive
        total = excess[a : b + 1].sum()
        least = 1 if must_slow is not None and must_slow[a : b + 1].any() else 0
        excess[a : b + 1] *= max(least, round(total)) / total
    return 1.0 + excess


def slow_fast_steps(
    roots: np.ndarray,
    poses: np.ndarray,
    states: np.ndarray,
    phases: dict[str, tuple[int, int]],
    offsets: np.ndarray | None = None,
    shown: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, tuple[int, int]]]:
    """One sample's roots (T, 4), poses (T, 264) and states (T, 122) on the stretched time axis (see
    the module docstring), and its phases (name -> (first, last), inclusive) moved with them.
    ``offsets`` (22, 3): the skeleton's bones, to measure the body as it will be shown (None: the
    features' joints as they are, raised where they go under the floor). ``shown`` (T, 22, 3): the
    finished body of these very features, where known: its steps and its pelvis height count too
    (its push-out and foot lock, which come after, make some steps quicker; ``again_where_quick``)."""
    t_len = len(roots)
    # the body as it will be shown: the rigid skeleton (its feet lower than the features' as the legs
    # straighten), raised where its feet go under the floor (``lift_above_floor``): standing up from a
    # sofa the lift made the pelvis rise at 1.5 m/s where its features rose at 0.6
    pos, rot, _ = unpack_pose(poses, roots)
    if offsets is None:
        world = lift_above_floor(pos)  # (T, 22, 3)
    else:
        world = onto_floor(*fit_skeleton(pos, rot, offsets), offsets)[0]
    step = joint_steps(world)  # (T - 1,)
    height = world[:, 0, 1]  # (T,)
    must = None  # (T - 1,) the finished body's steps that must slow
    if shown is not None:
        shown_step = joint_steps(shown)  # (T - 1,)
        step, must = np.maximum(step, shown_step), shown_step > SHOWN_STEP
        height = np.stack([height, shown[:, 0, 1]])  # (2, T)
    kept = np.zeros(t_len - 1, bool)
    for name, (a, b) in phases.items():  # a hold lasts what was asked (``hold_seconds``)
        if name.startswith("interaction"):
            kept[a:b] = True
    d = durations(height, step, kept, must)
    if np.all(d == 1.0):
        return roots, poses, states, phases
    # frame t comes at new time at[t]; between two frames the old time runs linearly
    at = np.concatenate([[0.0], np.cumsum(d)])  # (T,)
    new_len = int(round(at[-1])) + 1
    tau = np.interp(np.arange(new_len), at, np.arange(t_len, dtype=np.float64))  # (T',) old times
    lo = np.minimum(np.floor(tau).astype(int), t_len - 2)
    f = (tau - lo)[:, None]

    def resample(x: np.ndarray) -> np.ndarray:
        return (1.0 - f) * x[lo] + f * x[lo + 1]

    new_roots = planar.normalize_root(resample(roots))
    new_poses = resample(poses).reshape(new_len, 22, 12)
    stretch = d[np.minimum(lo, t_len - 2)]  # (T',) the stretch of the step each new frame is on
    new_poses[:, :, VELOCITY] /= stretch[:, None, None]
    moved = {name: (int(round(at[a])), int(round(at[b]))) for name, (a, b) in phases.items()}
    return new_roots, new_poses.reshape(new_len, -1), resample(states), moved


def again_where_quick(
    roots: np.ndarray, poses: np.ndarray, states: np.ndarray, phases: dict, positions: np.ndarray, offsets,
    retime,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict] | None:  # fmt: skip
    """A retimed sample (roots, poses, states, phases as ``slow_fast_steps`` takes them) retimed once
    more where its finished body (positions (T, 22, 3), a frame per feature frame) steps farther than
    ``SHOWN_STEP`` in a frame or its pelvis rises or sinks faster than ``SHOWN_RISE``, those steps
    measured on that body; None where it does neither. ``retime``: the chain's (``slow_fast_steps``)."""
    if joint_steps(positions).max() <= SHOWN_STEP and pelvis_rise(positions[:, 0, 1], FPS) <= SHOWN_RISE:
        return None
    return retime(roots, poses, states, phases, offsets, positions)
