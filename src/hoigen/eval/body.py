"""Per-sequence body metrics (method_spec.md sections 3.6-3.8): goal errors PE / RE at the
mid-interaction frame, body-object penetration, foot sliding; pure numpy.

Conventions: right-handed, +Y up, the floor is y = 0; inputs in world metres at 30 fps; roots are
planar (x, z, fx, fz) 4-vectors (``hoigen.geometry.planar``). SDF sign: positive INSIDE the object
(``hoigen.geometry.object_field``). Reported positions are centimetres, angles degrees. Frame sets
are (n,) indices, a (T,) bool mask or an inclusive ``(first, last)`` range; sliding on an empty frame
set is NaN. Body joints follow ``hoigen.data.skeleton`` (22 joints, pelvis first).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import body_points
from hoigen.eval.phases import mid_interaction_frame, phase_segments, segment_frames
from hoigen.geometry import planar

# bones: (parent, child) for every non-root joint of the 22-joint tree
BONES = sk.BODY_BONES  # (21, 2)
FOOT_JOINTS = (sk.LEFT_FOOT, sk.RIGHT_FOOT)  # 4, 8 (1.1)


# ---------------------------------------------------------------------------------------- PE / RE (3.6)
def pe_re(
    seq: MotionSequence,
    goal_position: np.ndarray,
    goal_forward: np.ndarray,
    frame: int | None = None,
    weights: np.ndarray | None = None,
    interaction_action: int | None = None,
) -> tuple[float, float]:
    """Position and rotation error at the mid-interaction frame (method_spec 3.6).

    PE = ||goal_xz - root_xz|| x 100 (goal height ignored); RE = |yaw of the root forward expressed in the
    goal's planar frame| (the goal forward projected onto the floor).

    Parameters
    ----------
    seq : MotionSequence
    goal_position : (3,) world metres (the GT "Hips" contact of the active object).
    goal_forward : (3,) world direction (any length, not vertical).
    frame : int, optional
        Frame to measure at; default t* = ``mid_interaction_frame`` of the sequence (failures included).

    Returns
    -------
    (pe, re) : (float, float)
        PE in cm, RE in degrees in [0, 180].
    """
    gp, gf = np.asarray(goal_position, np.float64), np.asarray(goal_forward, np.float64)
    t = (
        frame
        if frame is not None
        else mid_interaction_frame(seq.labels if weights is None else weights, interaction_action)
    )
    goal = planar.normalize_root(np.array([gp[0], gp[2], gf[0], gf[2]]))
    rel = planar.relative_root(goal, seq.root[t])
    pe = 100.0 * float(np.hypot(rel[0], rel[1]))
    re = float(np.degrees(np.abs(planar.root_yaw(rel))))
    return pe, re


# ------------------------------------------------------------------------------------- penetration (3.7)
@dataclass(frozen=True)
class PenetrationResult:
    """Penetration of one sequence (see ``penetration``).

    ratio : % of evaluated frames with a penetrating point (0..100).
    depth_mean : cm, mean depth over all penetrating (point, frame) samples (0 if none).
    frame_depth_mean : cm, mean over penetrating frames of the frame's deepest point (0 if none).
    depth_max : cm, deepest penetrating point over the evaluated frames (0 if none).
    frame_depth : (n,) cm, deepest penetrating point per evaluated frame (0 where none); its mean is the
        reference's per-sequence "penetration" if the unknown per-frame value was a depth.
    frames : (n,) int, the evaluated frames.
    """

    ratio: float
    depth_mean: float
    frame_depth_mean: float
    depth_max: float
    frame_depth: np.ndarray
    frames: np.ndarray


def penetration(
    seq: MotionSequence,
    field,
    radius: float = 0.0,
    tolerance: float = 0.02,
    points: Literal["joints", "joints+bones"] = "joints+bones",
    bone_points: int = 3,
    frames: np.ndarray | tuple[int, int] | None = None,
) -> PenetrationResult:
    """Body-object penetration, our definition (the reference's is unreleased, method_spec 3.7).

    1. Body points: the 22 joints plus ``bone_points`` (default 3) evenly spaced interior points on each
       of the 21 bones (``body_points``; ``points="joints"`` for joints only), world metres.
    2. Each point stands for a sphere of ``radius`` metres around the centre line (default 0: the centre
       line itself; e.g. 0.05 for a rough capsule body). Its penetration depth is
       ``depth = signed_distance + radius`` (signed distance positive inside the solid, from ``field``):
       how far the sphere reaches into the object.
    3. A point penetrates when ``depth > tolerance`` (default 0.02 m: the SDF grid's error is about one
       voxel, and sitting legitimately presses the pelvis onto the surface).
    4. A frame penetrates when any of its points does. Reported (``PenetrationResult``): the percentage
       of frames that penetrate (the paper's "penetration ratio"), the mean depth in cm over all
       penetrating (point, frame) samples, the mean over penetrating frames of each frame's maximum
       depth, the maximum depth, and the per-frame maximum depth. Depths are the full ``depth``, not the
       excess over the tolerance. Only the object is tested (going below the floor y = 0 is not counted).

    Parameters
    ----------
    seq : MotionSequence
    field : ObjectField (anything with ``signed_distance((..., 3)) -> (...)``, positive inside).
    frames : optional (n,) frame indices or an inclusive (first, last) range; default all frames.

    Returns
    -------
    PenetrationResult
    """
    T = seq.num_frames
    idx = _frames(frames, T)
    pts = body_points(seq.positions[idx], points, bone_points)  # (n, P, 3)
    depth = np.asarray(field.signed_distance(pts), dtype=np.float64) + radius  # (n, P) metres
    hit = depth > tolerance
    frame_hit = hit.any(axis=1)
    frame_depth = np.where(frame_hit, np.max(np.where(hit, depth, -np.inf), axis=1, initial=-np.inf), 0.0)
    n = max(len(idx), 1)
    return PenetrationResult(
        ratio=100.0 * float(frame_hit.sum()) / n,
        depth_mean=100.0 * float(depth[hit].mean()) if hit.any() else 0.0,
        frame_depth_mean=100.0 * float(frame_depth[frame_hit].mean()) if frame_hit.any() else 0.0,
        depth_max=100.0 * float(depth[hit].max()) if hit.any() else 0.0,
        frame_depth=100.0 * frame_depth,
        frames=idx,
    )


# ------------------------------------------------------------------------------------ foot sliding (3.8)
def _frames(frames, T: int) -> np.ndarray:
    if frames is None:
        return np.arange(T)
    if isinstance(frames, tuple) and len(frames) == 2:
        return segment_frames(frames)
    f = np.asarray(frames)
    if f.dtype == bool:
        return np.flatnonzero(f)
    return np.unique(f.astype(np.int64))


def locomotion_frames(
    seq: MotionSequence, weights: np.ndarray | None = None, interaction_action: int | None = None
) -> np.ndarray:
    """Approach + leave frames (threshold 0.9, no expansion, cap 60) where sliding is evaluated (3.8)."""
    seg = phase_segments(seq.labels if weights is None else weights, interaction_action, 0.9, 0, 60)
    return np.union1d(segment_frames(seg["approach"]), segment_frames(seg["leave"]))


def _lower_foot_steps(seq: MotionSequence, frames) -> tuple[np.ndarray, np.ndarray]:
    """Per evaluated frame: horizontal step of the lower foot (metres) and that foot's height (metres).

    A frame whose predecessor is not evaluated (a segment start, frame 0) has step 0.
    """
    idx = _frames(frames, seq.num_frames)
    feet = seq.positions[:, FOOT_JOINTS]  # (T, 2, 3)
    step = np.zeros(feet.shape[:2])  # (T, 2)
    step[1:] = np.linalg.norm(feet[1:, :, [0, 2]] - feet[:-1, :, [0, 2]], axis=-1)
    lower = np.argmin(feet[:, :, 1], axis=1)  # (T,) index into FOOT_JOINTS
    rows = np.arange(len(feet))
    s, h = step[rows, lower][idx], feet[rows, lower, 1][idx]
    starts = ~np.isin(idx - 1, idx)
    return np.where(starts, 0.0, s), h


def foot_sliding(seq: MotionSequence, frames: np.ndarray | tuple[int, int] | None = None) -> float:
    """Foot sliding (method_spec 3.8), cm per frame (at the sequence's fps; 30 in the protocol).

    Per frame, the horizontal (xz) displacement since the previous frame of the lower (smaller y) of
    left_foot (4) and right_foot (8), world positions; the first evaluated frame of each contiguous run
    of ``frames`` counts 0 (as the reference's per-segment first frame). Result = 100 x mean over the
    evaluated frames. No height or contact threshold (see ``foot_sliding_contact``).

    Parameters
    ----------
    seq : MotionSequence
    frames : optional (n,) indices, bool mask (T,) or inclusive (first, last); default all frames; the
        protocol uses ``locomotion_frames(seq)`` (approach + leave).

    Returns
    -------
    float
        cm / frame; NaN for an empty frame set.
    """
    s, _ = _lower_foot_steps(seq, frames)
    return 100.0 * float(s.mean()) if len(s) else float("nan")


def foot_sliding_contact(
    seq: MotionSequence, height: float = 0.05, frames: np.ndarray | tuple[int, int] | None = None
) -> float:
    """Contact-aware foot sliding (ours): as ``foot_sliding`` but averaged only over the evaluated
    frames whose lower foot joint is below ``height`` metres (world y; default 5 cm), i.e. frames where
    that foot should be planted. Airborne frames (jumps, lying) neither count nor dilute the mean.

    Returns
    -------
    float
        cm / frame over the contact frames; NaN if no evaluated frame is in contact.
    """
    s, h = _lower_foot_steps(seq, frames)
    contact = h < height
    return 100.0 * float(s[contact].mean()) if contact.any() else float("nan")


def seconds_over_object(seq: MotionSequence, footprint) -> float:
    """Seconds of the frames labelled Walk whose pelvis stands over the object's solid footprint:
    walking through the furniture (0 for a clip; the issue's paths "through the bed").

    footprint : ``hoigen.geometry.scene_field.FloorMap`` of the one object (its cells solid within
    5 cm of a point 0.05-1.6 m above them).
    """
    from hoigen.data.clips import WALK

    walk = np.flatnonzero(np.asarray(seq.labels) == WALK)
    if not len(walk):
        return 0.0
    over = footprint.hits(footprint.blocked(radius=0.0), np.asarray(seq.root)[walk, :2])
    return float(over.sum() / seq.fps)
