"""Is a motion believable at its target? Measures that need no ground-truth motion.

The same code measures generated samples and the real SAMP clips, so that the unseen-furniture
benchmark (``hoigen.eval.furniture``) can put a "real" row beside hoigen's, and ``generate`` flags
a sample that fails one of the loud checks (``failures``: a pop, no sit or lie (a lie whose torso
stays within ``LIE_UPRIGHT_DEGREES`` of vertical sits), walking through the target). Conventions:
right-handed, +Y up, metres, the 22-joint body, 30 fps, labels in the order of
``hoigen.data.clips.ACTIONS`` (Idle, Walk, Run, Sit, Liedown).

Per sample and target (``measures``):

- ``max_step_m``: the largest one-frame move of any joint (pops);
- the hold: the longest run of frames labelled with the target's action (within its phase where one
  is given), less its first and last half second (sitting down and getting up):
  - sit: ``seat_clearance_cm`` (the median pelvis's height above the target's surface straight below
    it, exact on its mesh: perched high, sunk in, or over no seat), ``seat_height_cm`` (median
    pelvis height minus the nearest goal's), ``facing_deg`` (the
    root's heading against that goal's forward; where one seat is annotated facing several ways,
    the one faced most alike), ``torso_pitch_deg`` (pelvis -> neck from vertical,
    positive leaning forward along the facing);
  - lie: ``lie_torso_deg`` (pelvis -> neck from vertical), ``lie_axis_deg`` (pelvis -> head on the
    floor against the goal's forward, which runs along a bed's length; 0-90) and
    ``lie_legs_drop_m`` (the lower ankle's median height under the pelvis, 0 where both are above
    it: a leg hung off or into the bed);
  - ``hold_penetration_pct``: % of hold frames with a body point > 2 cm inside the target;
- ``walk_through_pct``: % of upright frames (labelled Idle, Walk or Run, torso within 30 degrees of
  vertical) with a body point more than 5 cm inside the target;
- ``time_to_interaction_s`` and ``approach_speed_mps`` (the start's distance to where the pelvis is
  held, over that time); ``walk_speed_mps`` (the mean root speed on the frames before it labelled
  Walk and faster than ``STILL_SPEED``: the distance walked over the time walking) and
  ``approach_time_s``: the time to the interaction against the distance, brought to a start
  ``REFERENCE_DISTANCE`` away (the distance short of it or beyond it walked at the motion's own
  walking speed). The real clips' times do not grow with their distance (1.4-3.9 m, correlation
  0.11: the walk is the smaller part of the time), so the speed over the whole time is no measure
  of a pace: a nearer start's is lower;
- ``still_walk_s``: the longest stretch labelled Walk with the root slower than 0.1 m/s and turning
  slower than 15 degrees/s (standing still; turning on the spot to sit down is not);
- ``pelvis_rise_mps``: the fastest vertical pelvis move, up or down, over ``skeleton.RISE_WINDOW`` frames
  (sitting down and getting up; the real clips: at most 0.74 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoigen.data.clips import IDLE, LIEDOWN, SIT
from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import (
    HEAD,
    LEFT_ANKLE,
    NECK,
    PELVIS,
    RIGHT_ANKLE,
    body_points,
    joint_steps,
    pelvis_rise,
)
from hoigen.pipeline.body.foot_cleanup import contact_runs

WALK, RUN = 1, 2
# the largest one-frame joint step in all 66 SAMP clips is 0.111 m
POP_METRES = 0.12
INSIDE_METRES = 0.05  # deeper than this inside the target on an upright frame: walking through it
HOLD_INSIDE_METRES = 0.02  # the penetration benchmark's tolerance (hoigen.eval.body.penetration)
UPRIGHT_DEGREES = 30.0
STILL_SPEED = 0.1  # m/s
STILL_TURN = 15.0  # degrees/s
SPEED_WINDOW = 5  # frames each side of the root speed's moving average
SETTLE_SECONDS = 0.5  # the hold's first and last half second are the sit-down and the get-up
SAME_SEAT = 0.15  # m: goals this much farther than the nearest are the same seat facing another way
CLEARANCE_ABOVE = 0.15  # m: a seat surface this far above a held pelvis is one it sank into
# a lie whose held torso stays nearer vertical than this sits (the real lying clips: 64 degrees or more)
LIE_UPRIGHT_DEGREES = 45.0
# a sample fails loudly when more of its upright frames than this are inside the target
WALK_THROUGH_PCT = 1.0
REFERENCE_DISTANCE = 3.0  # m: the start distance ``approach_time_s`` is brought to (the clips': 1.4-3.9)


@dataclass(frozen=True)
class Goals:
    """A target's pelvis goals (annotated, or chosen by the chain): (G, 3) positions, (G, 3) unit
    horizontal forwards, and the action done there ("sit" or "lie")."""

    position: np.ndarray
    forward: np.ndarray
    action: str

    @property
    def action_index(self) -> int:
        return SIT if self.action == "sit" else LIEDOWN


def max_step(positions: np.ndarray) -> tuple[float, int]:
    """The largest one-frame joint move (m) of (T, J, 3) positions, and the frame it ends on."""
    if len(positions) < 2:
        return 0.0, 0
    step = joint_steps(positions)  # (T - 1,)
    t = int(step.argmax())
    return float(step[t]), t + 1


def held_frames(seq: MotionSequence, action_index: int, within: tuple[int, int] | None = None) -> np.ndarray:
    """Frames of the longest run labelled ``action_index`` (inside ``within``, inclusive), less the
    settling half seconds at both ends where the run is long enough; empty if there is none."""
    mask = np.asarray(seq.labels) == action_index
    if within is not None:
        keep = np.zeros_like(mask)
        keep[within[0] : within[1] + 1] = True
        mask &= keep
    runs = contact_runs(mask)
    if not runs:
        return np.zeros(0, int)
    a, b = max(runs, key=lambda r: r[1] - r[0])
    trim = int(round(SETTLE_SECONDS * seq.fps))
    if b - a + 1 > 3 * trim:
        a, b = a + trim, b - trim
    return np.arange(a, b + 1)


def _angle_from_vertical(v: np.ndarray) -> np.ndarray:
    """Degrees between each (..., 3) vector and +Y."""
    n = np.linalg.norm(v, axis=-1)
    return np.degrees(np.arccos(np.clip(v[..., 1] / np.maximum(n, 1e-9), -1.0, 1.0)))


def _heading_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Degrees between two horizontal directions (x, z)."""
    a, b = a / max(np.linalg.norm(a), 1e-9), b / max(np.linalg.norm(b), 1e-9)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def _inside_ratio(seq: MotionSequence, field, frames: np.ndarray, depth: float) -> float:
    """% of ``frames`` with a body point (joints and bone points) more than ``depth`` inside."""
    if len(frames) == 0:
        return 0.0
    d = np.asarray(field.signed_distance(body_points(seq.positions[frames])))  # (n, P), + inside
    return 100.0 * float((d.max(axis=1) > depth).mean())


def _nearest_goal(goals: Goals, pelvis: np.ndarray, heading: np.ndarray) -> int:
    """The goal a held pelvis (3,) with root heading (2,) is at: the nearest on the floor, and among
    those within ``SAME_SEAT`` of it the one facing most alike (a table's one seat is annotated
    facing three ways; the nearest of equals was the first, 90 degrees off a sit facing another)."""
    d = np.linalg.norm(goals.position[:, [0, 2]] - pelvis[[0, 2]], axis=1)  # (G,)
    near = np.flatnonzero(d <= d.min() + SAME_SEAT)
    if goals.action == "lie":  # the body axis has no sign: the nearest
        return int(np.argmin(d))
    off = [_heading_angle(heading, goals.forward[g, [0, 2]]) for g in near]
    return int(near[int(np.argmin(off))])


def surface_below(mesh, point: np.ndarray, above: float = CLEARANCE_ABOVE) -> float:
    """The height of the highest surface of ``mesh`` (vertices, faces) straight below a point (3,),
    or at most ``above`` over it; NaN where the vertical line meets none. Exact: the triangles whose
    floor projection holds the point, their planes' heights there."""
    v = np.asarray(mesh.vertices, float)
    tri = v[np.asarray(mesh.faces)]  # (F, 3, 3)
    a, b, c = tri[:, 0, [0, 2]], tri[:, 1, [0, 2]], tri[:, 2, [0, 2]]
    q = np.asarray(point, float)[[0, 2]]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])  # (F,)
    ok = np.abs(det) > 1e-12  # vertical faces have no height of their own here
    det = np.where(ok, det, 1.0)
    u = ((q[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (q[1] - a[:, 1])) / det
    w = ((b[:, 0] - a[:, 0]) * (q[1] - a[:, 1]) - (q[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1)
    y = (1 - u - w) * tri[:, 0, 1] + u * tri[:, 1, 1] + w * tri[:, 2, 1]  # (F,)
    y = y[hit & (y <= point[1] + above)]
    return float(y.max()) if len(y) else float("nan")


def _window_mean(v: np.ndarray) -> np.ndarray:
    """(T,) a per-frame rate (T - 1,) between frames, averaged over +-SPEED_WINDOW frames."""
    v = np.concatenate([v[:1], v])
    k = np.ones(2 * SPEED_WINDOW + 1) / (2 * SPEED_WINDOW + 1)
    return np.convolve(np.pad(v, SPEED_WINDOW, mode="edge"), k, mode="valid")


def root_speed(seq: MotionSequence) -> np.ndarray:
    """(T,) m/s of the root on the floor, averaged over +-SPEED_WINDOW frames."""
    if seq.num_frames < 2:
        return np.zeros(seq.num_frames)
    return _window_mean(np.linalg.norm(np.diff(seq.root[:, :2], axis=0), axis=1) * seq.fps)


def root_turn(seq: MotionSequence) -> np.ndarray:
    """(T,) degrees/s the root's heading turns, averaged over +-SPEED_WINDOW frames."""
    if seq.num_frames < 2:
        return np.zeros(seq.num_frames)
    heading = np.unwrap(np.arctan2(seq.root[:, 2], seq.root[:, 3]))
    return _window_mean(np.degrees(np.abs(np.diff(heading))) * seq.fps)


def measures(
    seq: MotionSequence, field, goals: Goals, within: tuple[int, int] | None = None, mesh=None
) -> dict[str, float]:
    """The module's measures of one motion at one target (``field``: its signed distance, positive
    inside; ``mesh``: its surface, for the seat's clearance); NaN where a measure does not apply (no
    hold, the other action's, or no mesh given)."""
    pos = np.asarray(seq.positions)
    labels = np.asarray(seq.labels)
    step, step_frame = max_step(pos)
    torso = pos[:, NECK] - pos[:, PELVIS]  # (T, 3)
    standing = np.isin(labels, (IDLE, WALK, RUN)) & (_angle_from_vertical(torso) < UPRIGHT_DEGREES)
    upright = np.flatnonzero(standing)
    slow = (labels == WALK) & (root_speed(seq) < STILL_SPEED) & (root_turn(seq) < STILL_TURN)
    still = max((b - a + 1 for a, b in contact_runs(slow)), default=0) / seq.fps
    out = {
        "max_step_m": step,
        "max_step_s": step_frame / seq.fps,
        "walk_through_pct": _inside_ratio(seq, field, upright, INSIDE_METRES),
        "still_walk_s": still,
        "pelvis_rise_mps": pelvis_rise(pos[:, PELVIS, 1], seq.fps),
        "reached": 0.0,
    }
    nan = float("nan")
    keys = (
        "seat_clearance_cm", "seat_height_cm", "facing_deg", "torso_pitch_deg", "lie_torso_deg",
        "lie_axis_deg", "hold_penetration_pct", "time_to_interaction_s", "approach_speed_mps",
        "walk_speed_mps", "approach_time_s", "lie_legs_drop_m",
    )  # fmt: skip
    out.update({k: nan for k in keys})
    held = held_frames(seq, goals.action_index, within)
    if len(held) == 0:
        return out
    out["reached"] = 1.0
    pelvis = np.median(pos[held, PELVIS], axis=0)  # (3,)
    heading = np.median(seq.root[held, 2:4], axis=0)
    g = _nearest_goal(goals, pelvis, heading)
    fwd = goals.forward[g, [0, 2]]
    first = int(held[0])  # the first frame of the hold's run of labels
    while first > 0 and labels[first - 1] == goals.action_index:
        first -= 1
    out["time_to_interaction_s"] = first / seq.fps
    distance = float(np.linalg.norm(pelvis[[0, 2]] - seq.root[0, :2]))
    out["approach_speed_mps"] = distance / max(first / seq.fps, 1e-6)
    speed = root_speed(seq)[:first]
    walking = speed[(labels[:first] == WALK) & (speed > STILL_SPEED)]
    if len(walking):
        out["walk_speed_mps"] = float(np.mean(walking))
        out["approach_time_s"] = first / seq.fps + (REFERENCE_DISTANCE - distance) / out["walk_speed_mps"]
    out["hold_penetration_pct"] = _inside_ratio(seq, field, held, HOLD_INSIDE_METRES)
    t = torso[held].mean(axis=0)
    if goals.action == "sit":
        if mesh is not None:
            out["seat_clearance_cm"] = 100.0 * float(pelvis[1] - surface_below(mesh, pelvis))
        out["seat_height_cm"] = 100.0 * float(pelvis[1] - goals.position[g, 1])
        out["facing_deg"] = _heading_angle(heading, fwd)
        h = heading / max(np.linalg.norm(heading), 1e-9)
        out["torso_pitch_deg"] = float(np.degrees(np.arctan2(t[[0, 2]] @ h, t[1])))
    else:
        axis = (pos[held, HEAD] - pos[held, PELVIS]).mean(axis=0)[[0, 2]]
        out["lie_torso_deg"] = float(_angle_from_vertical(t))
        a = _heading_angle(axis, fwd)
        out["lie_axis_deg"] = min(a, 180.0 - a)
        drop = pos[held, PELVIS, 1][:, None] - pos[held][:, [LEFT_ANKLE, RIGHT_ANKLE], 1]  # (H, 2)
        out["lie_legs_drop_m"] = max(0.0, float(np.median(drop, axis=0).max()))  # feet up: no drop
    return out


def failures(m: dict[str, float], action: str, pops: bool = True) -> list[str]:
    """The loud checks of one sample's ``measures``: one short reason per failed check (``pops``:
    the pop check too)."""
    out = []
    if pops and m["max_step_m"] > POP_METRES:
        out.append(f"pop: a joint moves {m['max_step_m']:.2f} m in one frame at {m['max_step_s']:.1f} s")
    if not m["reached"]:
        out.append("never sits down" if action == "sit" else "never lies down")
    elif action == "lie" and m["lie_torso_deg"] < LIE_UPRIGHT_DEGREES:
        out.append(f"never lies down: the torso stays {m['lie_torso_deg']:.0f} degrees from vertical")
    if m["walk_through_pct"] > WALK_THROUGH_PCT:
        out.append(f"walks through the target: {m['walk_through_pct']:.0f} % of upright frames inside it")
    return out


def sample_failures(
    seq: MotionSequence, targets: list[tuple[str, str | None, object]], goals: list
) -> list[str]:
    """The loud checks of one generated sample over its tasks: ``targets`` (action, object name or
    None, field of the target alone) and ``goals`` (the ``ChosenGoal`` of each task); each task's hold
    is looked for from its approach's first frame to its interaction's last (``seq.phases``)."""
    step, frame = max_step(seq.positions)
    out = []
    if step > POP_METRES:
        out.append(f"pop: a joint moves {step:.2f} m in one frame at {frame / seq.fps:.1f} s")
    for j, ((action, name, field), goal) in enumerate(zip(targets, goals, strict=True)):
        tag = "" if len(targets) == 1 else f"_{j + 1}"
        a = seq.phases.get(f"approach{tag}", (0, 0))[0]
        b = seq.phases.get(f"interaction{tag}", (0, seq.num_frames - 1))[1]
        m = measures(seq, field, Goals(goal.position[None], goal.forward[None], action), (a, b))
        prefix = "" if name is None else f"{action} on {name}: "
        out += [prefix + f for f in failures(m, action, pops=False)]
    return out


REDRAW_SEED_STEP = 1_000_003  # a redraw's seed: far from the seeds a user tries next (seed + 1, ...)


def redraw_failing(req, res, run):
    """``res`` with its failing samples replaced, in order, by the passing samples of a new batch
    (``run(request) -> Result``, the request for the failing count with ``redraws - 1`` and another
    seed); a sample no redraw fixes stays as first drawn, flagged."""
    from dataclasses import replace

    bad = [i for i, c in enumerate(res.checks) if c]
    if not bad or req.redraws <= 0:
        return res
    seed = (req.sampling.seed + REDRAW_SEED_STEP) % 2**63
    again = replace(req, samples=len(bad), redraws=req.redraws - 1, sampling=replace(req.sampling, seed=seed))
    more = run(again)
    for k, i in enumerate(bad):
        if more.checks[k]:
            continue
        res.sequences[i], res.checks[i] = more.sequences[k], more.checks[k]
        for goals, new in zip(res.task_goals, more.task_goals, strict=True):
            goals[i] = new[k]
    res.seconds["redraws"] = round(res.seconds.get("redraws", 0.0) + more.seconds["total"], 4)
    res.seconds["total"] = round(res.seconds["total"] + more.seconds["total"], 4)
    return res
