"""The hierarchical generation chain, one plain function per stage (method_spec.md 2.9).

goal pose -> milestones -> trajectory completion -> milestone poses -> motion infilling. Every
stage takes a ``Context`` (weights, the object field, the sampling state) and numpy arrays in world
or root frames (right-handed, +Y up, metres, 30 fps; roots are planar (x, z, fx, fz)), batches all
K samples (and all their segments and windows) into one model call, and builds its model's
conditions with the builder next to the model, the one training uses. A ``Chain`` holds the stage
callables; ``run_leg`` runs one leg (start -> goal) through them, so our method, a baseline or an
ablation is a chain with some stages replaced (``hoigen.pipeline.engine.ablations``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.clips import LIEDOWN, SIT
from hoigen.data.skeleton import torso_from_vertical
from hoigen.diffusion import SamplingOptions
from hoigen.diffusion.sampling import eval_mode, sample, use_bf16
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.sensors import cylinder_occupancy, object_grid, object_grid_factors
from hoigen.models.milestone import milestone_conditions
from hoigen.models.milestone_pose import milestone_pose_conditions
from hoigen.models.motion import motion_conditions
from hoigen.models.trajectory import trajectory_conditions
from hoigen.models.weights import ChainWeights
from hoigen.pipeline.engine import traj_ops

STYLE_PIVOT = slice(F.PIVOT * 9 + 4, F.PIVOT * 9 + 9)  # the current action weights inside a state
STYLE_ALL = np.concatenate([np.arange(k * 9 + 4, k * 9 + 9) for k in range(F.NUM_TRAJ_SAMPLES)])
CONTACTS = slice(117, 122)
CONTACT_BLUR = 15.0  # frames (``blurred_contacts``)
# the motion stage's cross-faded windows are low-passed at this cut-off (zero-phase Butterworth, 4th
# order): 3 DDIM steps leave frame-to-frame jitter (median joint jerk 97 m/s^3 unfiltered, the clips
# 11); the Gaussian of sigma 2.6 frames used before took it to 8 but also cut the steps' peaks (ankle
# lift 8.0 cm against the clips' 12.4); at 3 Hz jerk 9.5, ankle lift 9.5 (motion_quality.md section 19)
MOTION_LOWPASS_HZ = 3.0


@dataclass
class Sampling:
    """The sampling state of one generation: its options, its random stream and the bf16 choice."""

    options: SamplingOptions
    generator: torch.Generator
    bf16: bool  # denoisers in bfloat16 on large calls (hoigen.diffusion.sampling.sample)

    @classmethod
    def start(cls, options: SamplingOptions, device: torch.device) -> Sampling:
        """A fresh stream seeded with ``options.seed`` (every random draw of the chain comes from it but
        a lie goal pose's redraws, ``goal_pose_stage``)."""
        generator = torch.Generator(device=device).manual_seed(options.seed)
        return cls(options, generator, use_bf16(options.precision, device))

    def run(self, model, w: ChainWeights, cond: dict, shape, guidance: float | None = None, **kw):
        """``sample`` with these options: DDIM steps, eta, the stream, bf16; guidance None or 1: off."""
        o = self.options
        scale = None if guidance in (None, 1.0) else guidance
        return sample(
            model, w.scheduler, cond, shape, o.steps, o.eta, generator=self.generator, bf16=self.bf16,
            guidance_scale=scale, **kw,
        )  # fmt: skip


@dataclass
class Context:
    """What every stage reads besides its inputs: the weights, the object and the sampling state."""

    weights: ChainWeights
    field: ObjectField
    sampling: Sampling


@dataclass
class Leg:
    """K walks from a start to a goal, the input of one pass of the chain (batched over samples)."""

    start_root: np.ndarray  # (K, 4) world
    start_pose: np.ndarray  # (K, 264) in the start root frame
    start_action: np.ndarray  # (K, 5) action weights
    goal_root: np.ndarray  # (K, 4) world
    goal_pose: np.ndarray  # (K, 264) in the goal root frame
    goal_action: int  # the goal's action index
    num_milestones: int | None = None  # force N (benchmarks); default: drawn from the length head
    max_milestones: np.ndarray | None = None  # (K,) at most this N (a leg that joins another's end)

    def __len__(self) -> int:
        return len(self.start_root)

    def ends(self, field: ObjectField) -> tuple[F.FrameFeatures, F.FrameFeatures]:
        """The features at the start and the goal, the object sensed around them."""
        goal_action = np.repeat(one_hot(self.goal_action)[None], len(self), 0)
        out = []
        for root, pose, action in (
            (self.start_root, self.start_pose, self.start_action),
            (self.goal_root, self.goal_pose, goal_action),
        ):
            grid, cyl = sense(field, root)
            out.append(F.FrameFeatures(root=root, grid=grid, cyl=cyl, action=action, pose=pose))
        return out[0], out[1]


@dataclass
class Milestones:
    roots: list[np.ndarray]  # per sample (N_k, 4) world
    states: list[np.ndarray]  # per sample (N_k, 122)


@dataclass
class Trajectory:
    roots: list[np.ndarray]  # per sample (T_k, 4) world, T_k = 60 (N_k - 1) + 1
    states: list[np.ndarray]  # per sample (T_k, 122), windows recomputed from the smoothed roots


def to_tensor(x, w: ChainWeights) -> torch.Tensor:
    return torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32, device=w.device)


def to_numpy(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy().astype(np.float64)


def sense(field: ObjectField, roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Object grid (..., 2048) and cylinder (..., 315) at roots (..., 4)."""
    flat = roots.reshape(-1, 4)
    g = object_grid(field, flat).reshape(roots.shape[:-1] + (2048,))
    c = cylinder_occupancy(field, flat).reshape(roots.shape[:-1] + (315,))
    return g, c


def one_hot(action: int) -> np.ndarray:
    a = np.zeros(5)
    a[action] = 1.0
    return a


# --------------------------------------------------------------------------- goal pose
# a goal pose for lying whose torso is nearer vertical than this sits: the real lying clips hold
# theirs 64-91 degrees from vertical (the furniture benchmark's real rows). The code prior drew such
# a sitting pose (torso 10-55 degrees) for about 1 lie goal in 5 on the train and development lie
# objects, and the motion then never lay down (torso 7-55 degrees) or lay askew (axis 12-85 degrees)
LYING_TORSO_DEGREES = 64.0
LIE_DRAWS = 8  # draws per lie goal at most; the most lying one is kept
REDRAW_SEED = 7919  # the redraws' stream: the generation's seed plus this


def goal_pose_stage(ctx: Context, goal_root: np.ndarray, goal_height: np.ndarray, action: int) -> np.ndarray:
    """Goal poses (K, 264) in their goal root frames (2.9 step 2).

    goal_root : (K, 4) world; goal_height : (K,) pelvis heights of the goals, metres.

    The code prior samples 6 part codes from the goal cylinder and the action, the VQ-VAE decodes
    them (a lie's pose is drawn again, up to ``LIE_DRAWS`` times, while its torso stays nearer
    vertical than ``LYING_TORSO_DEGREES``); then the pelvis height is averaged with the goal's and the
    body lifted so that both feet are at least 2 cm above the floor; velocities are zeroed (a held pose).
    """
    k = len(goal_root)
    _, cyl = sense(ctx.field, goal_root)  # (K, 315)
    cyl_z = ctx.weights["goalpose-prior"].stats["cylinder"].z(cyl)
    act = np.repeat(one_hot(action)[None], k, 0)
    pose = _draw_goal_poses(ctx, cyl_z, act, ctx.sampling.generator)
    if action == LIEDOWN:  # a sitting pose drawn for a lie is drawn again
        tilt = torso_from_vertical(pose[..., :3])
        # from a stream of its own: the chain's stream, and so every other draw, stays as it was
        side = torch.Generator(device=ctx.sampling.generator.device)
        side.manual_seed(ctx.sampling.options.seed + REDRAW_SEED)
        for _ in range(LIE_DRAWS - 1):
            again = np.flatnonzero(tilt < LYING_TORSO_DEGREES)
            if len(again) == 0:
                break
            drawn = _draw_goal_poses(ctx, cyl_z[again], act[again], side)
            t = torso_from_vertical(drawn[..., :3])
            better = t > tilt[again]
            pose[again[better]], tilt[again[better]] = drawn[better], t[better]
    # 1. pelvis height: the average of the predicted one and the goal's
    pose[:, :, 1] += (0.5 * (pose[:, 0, 1] + goal_height) - pose[:, 0, 1])[:, None]
    # 2. both feet at least 2 cm above the floor
    feet = pose[:, [4, 8], 1]  # left_foot, right_foot heights
    pose[:, :, 1] += np.maximum(0.02 - feet, 0.0).mean(1)[:, None]
    pose[:, :, 9:] = 0.0
    return pose.reshape(k, 264)


def _draw_goal_poses(ctx: Context, cyl_z: np.ndarray, act: np.ndarray, generator: torch.Generator):
    """(K, 22, 12) goal poses, unnormalised: the code prior's 6 part codes for each (K, 315) normalised
    goal cylinder and (K, 5) action, drawn from ``generator``, decoded by the part VQ-VAE."""
    w = ctx.weights
    prior, vq = w["goalpose-prior"], w["goalpose-vqvae"]
    with torch.inference_mode():
        codes = prior.model.sample(to_tensor(cyl_z, w), to_tensor(act, w), generator=generator)
        pose_z, _ = vq.model.decode(codes)  # the decoded contacts are not used downstream
    return vq.stats["pose"].unz(to_numpy(pose_z)).reshape(len(cyl_z), 22, 12)


def standing_pose(w: ChainWeights, k: int) -> np.ndarray:
    """The default standing pose (K, 264): where a generation starts and where a walk ending idle ends."""
    return np.repeat(w.standing_pose[None], k, 0)


# --------------------------------------------------------------------------- milestones
SEGMENT_SECONDS = W.MILESTONE_SPACING / W.FPS  # 2 s between milestones
# beyond the walk: sitting or lying down, getting up, starting and stopping (2 rushed the held-out
# approaches of 2-4 m, for which the data takes 3-10 milestones: docs/eval/motion_quality.md)
TRANSITION_SEGMENTS = 5


def length_band(leg: Leg, speeds: tuple[float, float], num_classes: int) -> np.ndarray:
    """(K, C) bool: the milestone counts N whose 2 s segments let the leg's straight distance be
    walked at ``speeds`` (slowest, fastest m/s), with ``TRANSITION_SEGMENTS`` more at the slow end."""
    d = np.linalg.norm(leg.goal_root[:, :2] - leg.start_root[:, :2], axis=1)  # (K,)
    lo = 1 + np.ceil(d / (speeds[1] * SEGMENT_SECONDS))
    hi = 1 + np.ceil(d / (speeds[0] * SEGMENT_SECONDS)) + TRANSITION_SEGMENTS
    n = np.arange(num_classes)[None]  # (1, C)
    return (n >= lo[:, None]) & (n <= hi[:, None])


def draw_lengths(model, cond_t: dict, leg: Leg, s: Sampling, device) -> torch.Tensor:
    """Milestone counts N (K,) long from the model's length head, or all ``leg.num_milestones``.

    Drawn before sampling, so that sampling runs on the longest N only; with ``walk_speeds`` set,
    only counts in the leg's ``length_band``.
    """
    if leg.num_milestones is not None:
        return torch.full((len(leg),), int(leg.num_milestones), dtype=torch.long, device=device)
    speeds, c = s.options.walk_speeds, model.config.num_length_classes
    allowed = None if speeds is None else length_band(leg, speeds, c)
    if leg.max_milestones is not None:
        cap = np.arange(c)[None] <= leg.max_milestones[:, None]  # (K, C)
        allowed = cap if allowed is None else allowed & cap
    if allowed is not None:
        allowed = torch.as_tensor(allowed, device=device)
    with torch.inference_mode(), eval_mode(model):
        return model.sample_lengths(model.encode_conditions(cond_t), s.generator, allowed)


def milestone_stage(ctx: Context, leg: Leg, snap: bool = True) -> Milestones:
    """Milestones of K samples from their starts to their goals (2.9 step 3).

    N is drawn from the length head (N >= 3) unless the leg forces it.
    """
    w, s = ctx.weights, ctx.sampling
    st = w["milestone"].stats
    k, goal_action, start_action = len(leg), leg.goal_action, leg.start_action
    model = w["milestone"].model
    cond_t = {n: to_tensor(v, w) for n, v in milestone_conditions(st, *leg.ends(ctx.field)).items()}
    n_t = draw_lengths(model, cond_t, leg, s, w.device)
    shape = (k, int(n_t.max()), F.TRAJ_DIM + F.STATE_DIM)
    out = s.run(model, w, cond_t, shape, guidance=s.options.milestone_guidance, lengths=n_t)
    x0, lengths = to_numpy(out.x0), out.lengths.cpu().numpy()
    traj = st["traj_milestone"].from_target(x0[..., :12])  # (K, 19, 12)
    states = st["state"].from_target(x0[..., 12:])  # (K, 19, 122)
    goal_in_start_all = planar.relative_root(leg.start_root, leg.goal_root)  # (K, 4)
    roots, state_list = [], []
    for i in range(k):
        n = int(lengths[i])
        goal_in_start, start_act = goal_in_start_all[i], int(np.argmax(start_action[i]))
        stt = states[i, :n].copy()
        # 1.-2. the last milestone takes the goal action everywhere in its window; clamp weights
        stt[-1, STYLE_ALL] = np.tile(one_hot(goal_action), F.NUM_TRAJ_SAMPLES)
        stt[:, STYLE_ALL] = np.clip(stt[:, STYLE_ALL], 0, 1)
        stt[:, CONTACTS] = np.clip(stt[:, CONTACTS], 0, 1)
        # 3. absolute track (start frame, element 0 = start) and inverse track (goal frame -> start frame)
        absolute = planar.normalize_root(traj[i, :n, 4:8])
        absolute[0] = F.IDENTITY_ROOT
        inverse = planar.compose_root(goal_in_start, planar.normalize_root(traj[i, :n, 8:12]))
        inverse[-1] = goal_in_start
        # 4. blend with plateaus at both ends
        style = stt[:, STYLE_PIVOT]
        n_int = int(np.sum((style[:-1].argmax(1) == goal_action) & (style[:-1].max(1) > 0.7)))
        m = traj_ops.blend_roots(absolute, inverse, traj_ops.milestone_blend_weights(n, n_int))
        # 5. snapping of milestones labelled with the start or goal action
        if snap:
            for j in range(1, n - 1):
                a, v = style[j].argmax(), style[j].max()
                if a == start_act and v > 0.7 and j <= 2:
                    m[j, :2] = 0.0
                elif a == goal_action and v > 0.7 and j > 2:
                    m[j, :2] = goal_in_start[:2]
        m[0], m[-1] = F.IDENTITY_ROOT, goal_in_start
        roots.append(planar.compose_root(leg.start_root[i], m))
        state_list.append(stt)
    return Milestones(roots, state_list)


# --------------------------------------------------------------------------- trajectory
def recompute_states(roots: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Per-frame states with their 13-sample windows recomputed from the roots (2.9 step 4).

    Each sample's action weights come from the predicted current style at that frame; the ends are
    padded by repetition; contacts are clamped to [0, 1].
    """
    actions = np.clip(states[:, STYLE_PIVOT], 0, 1)
    contacts = np.clip(states[:, CONTACTS], 0, 1)
    return F.state_features(roots, actions, contacts, mode="repeat").astype(np.float64)


def trajectory_stage(ctx: Context, ms: Milestones, straight_last: bool = False) -> Trajectory:
    """Complete every pair of consecutive milestones into 61 frames, all segments in one batch."""
    w, field = ctx.weights, ctx.field
    st = w["trajectory"].stats
    pairs = [(i, j) for i, r in enumerate(ms.roots) for j in range(len(r) - 1)]
    a = np.stack([ms.roots[i][j] for i, j in pairs])  # (S, 4)
    b = np.stack([ms.roots[i][j + 1] for i, j in pairs])
    sa = np.stack([ms.states[i][j] for i, j in pairs])  # (S, 122)
    sb = np.stack([ms.states[i][j + 1] for i, j in pairs])
    ends = []
    for root, state in ((a, sa), (b, sb)):
        grid, cyl = sense(field, root)
        ends.append(F.FrameFeatures(root=root, grid=grid, cyl=cyl, action=state[:, STYLE_PIVOT], state=state))
    cond = trajectory_conditions(st, *ends)
    shape = (len(pairs), W.TRAJ_WINDOW, F.TRAJ_DIM + F.STATE_DIM)
    out = ctx.sampling.run(w["trajectory"].model, w, {n: to_tensor(v, w) for n, v in cond.items()}, shape)
    x0 = to_numpy(out.x0)
    traj = st["traj_window"].from_target(x0[..., :12])  # (S, 61, 12)
    seg_states = st["state"].from_target(x0[..., 12:])  # (S, 61, 122)
    absolute = planar.compose_root(a[:, None], planar.normalize_root(traj[..., 4:8]))  # (S, 61, 4) world
    inverse = planar.compose_root(b[:, None], planar.normalize_root(traj[..., 8:12]))
    absolute, inverse = traj_ops.pin_ends(absolute, a, None), traj_ops.pin_ends(inverse, None, b)
    segs = traj_ops.blend_roots(absolute, inverse, np.linspace(0, 1, W.TRAJ_WINDOW))
    roots, states = [], []
    for i in range(len(ms.roots)):
        idx = [p for p, (ii, _) in enumerate(pairs) if ii == i]
        track, stt = [], []
        for n, p in enumerate(idx):
            seg = segs[p]
            if np.linalg.norm(a[p, :2] - b[p, :2]) < 1e-3 or (straight_last and n == len(idx) - 1):
                seg = traj_ops.straight_segment(a[p], b[p], W.TRAJ_WINDOW)
            ss = seated_between(seg_states[p], sa[p], sb[p])
            if stt:  # the shared boundary frame: average the two segments' states
                stt[-1][-1] = 0.5 * (stt[-1][-1] + ss[0])
                seg, ss = seg[1:], ss[1:]
            track.append(seg)
            stt.append(ss)
        full = traj_ops.smooth_trajectory(np.concatenate(track))
        roots.append(full)
        states.append(blurred_contacts(recompute_states(full, np.concatenate(stt))))
    return Trajectory(roots, states)


def seated_between(seg: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A segment's states (61, 122) with no stand-up between two seated milestones: where neither
    end's state (122,) is labelled Idle, Walk or Run (a lie and the sit on the bed's edge after it),
    the frames the trajectory DDPM labelled with neither end's action take the ends' action weights
    blended along the segment.

    Why: between the lying start and the edge sit (``path_milestones.sit_up_on_the_edge``) the DDPM
    labelled 0.6 s Walk on some samples; the motion stage stood up for it on the mattress (knees
    13-16 cm in it, upright) and sat down on the edge after. Every SAMP lying clip goes lie -> sit
    (82-93 frames) -> walk."""
    out = seg.copy()
    ends = (int(a[STYLE_PIVOT].argmax()), int(b[STYLE_PIVOT].argmax()))
    if min(ends) < SIT:  # a walking end: the segment may stand up or sit down
        return out
    label = seg[:, STYLE_PIVOT].argmax(1)
    stray = ~np.isin(label, ends)
    t = np.linspace(0.0, 1.0, len(seg))[stray, None]
    out[stray, STYLE_PIVOT] = (1 - t) * a[STYLE_PIVOT] + t * b[STYLE_PIVOT]
    return out


def blurred_contacts(states: np.ndarray) -> np.ndarray:
    """States (T, 122) with their contacts blurred over time (a Gaussian of ``CONTACT_BLUR`` frames).

    The trajectory DDPM's contacts are blurred but wiggle (their std over time 0.21 against the
    data's 0.48); the motion stage learnt to read contacts that are either the data's or blurred
    with sigma 4-15 (``TrainConfig.state_augment``), and it steps more and slides less on these.
    Held-out: sliding -0.06 cm/frame, ankle lift +0.4 cm (docs/eval/motion_quality.md section 17).
    """
    out = states.copy()
    out[:, CONTACTS] = gaussian_filter1d(states[:, CONTACTS], CONTACT_BLUR, axis=0, mode="nearest")
    return out


def interpolated_states(ms: Milestones, roots: list[np.ndarray]) -> list[np.ndarray]:
    """Per-frame states (T_k, 122) of each sample: its milestone states interpolated linearly over
    each 60-frame segment, the windows recomputed from ``roots`` (T_k, 4)."""
    t = np.linspace(0, 1, W.TRAJ_WINDOW)[:, None]
    out = []
    for st, r in zip(ms.states, roots, strict=True):
        segs = [((1 - t) * st[j] + t * st[j + 1])[(1 if j else 0) :] for j in range(len(st) - 1)]
        out.append(recompute_states(r, np.concatenate(segs)))
    return out


def trajectory_milestone_states(ctx: Context, ms: Milestones) -> Trajectory:
    """The trajectory DDPM's roots with the milestones' states interpolated between them (the
    ablation ``trajectory-milestone-states``): the feet lift more (held-out ankle lift 4.8 -> 6.1
    cm), but a milestone's stray action label then reaches the motion stage unsmoothed
    (docs/eval/motion_quality.md section 9)."""
    tr = trajectory_stage(ctx, ms)
    return Trajectory(tr.roots, interpolated_states(ms, tr.roots))


# --------------------------------------------------------------------------- milestone poses
def milestone_pose_stage(ctx: Context, tr: Trajectory, leg: Leg) -> list[np.ndarray]:
    """Poses (N_k, 264) at every milestone frame (0, 60, ...), first and last overwritten (2.9 step 5)."""
    w = ctx.weights
    st = w["milestone-pose"].stats
    k = len(tr.roots)
    n = np.array([(len(r) - 1) // W.MILESTONE_SPACING + 1 for r in tr.roots])
    frames = np.minimum(
        np.arange(W.MAX_MILESTONES)[None] * W.MILESTONE_SPACING, (n[:, None] - 1) * W.MILESTONE_SPACING
    )
    roots = np.stack([tr.roots[i][frames[i]] for i in range(k)])  # (K, 19, 4)
    states = np.stack([tr.states[i][frames[i]] for i in range(k)])  # (K, 19, 122)
    grid, cyl = sense(ctx.field, roots)
    mask = np.arange(W.MAX_MILESTONES)[None] < n[:, None]
    at = F.FrameFeatures(root=roots, grid=grid, cyl=cyl, state=states)
    cond = milestone_pose_conditions(st, leg.start_pose, leg.goal_pose, at)
    out = ctx.sampling.run(
        w["milestone-pose"].model,
        w,
        {c: to_tensor(v, w) for c, v in cond.items()},
        (k, W.MAX_MILESTONES, F.POSE_DIM),
        mask=torch.as_tensor(mask, device=w.device),
    )
    poses = st["pose"].from_target(to_numpy(out.x0))
    result = []
    for i in range(k):
        p = poses[i, : n[i]].copy()
        p[0], p[-1] = leg.start_pose[i], leg.goal_pose[i]
        result.append(p)
    return result


# --------------------------------------------------------------------------- motion
def motion_stage(
    ctx: Context, tr: Trajectory, milestone_poses: list[np.ndarray], leg: Leg, start_blend: int = 11
) -> list[np.ndarray]:
    """Per-frame poses (T_k, 264): overlapping 91-frame windows in one batch, cross-faded (2.9 step 6).

    The first ``start_blend`` frames ramp from the leg's start pose into the generated motion.
    """
    w, field = ctx.weights, ctx.field
    st = w["motion"].stats
    offsets = np.arange(-W.MOTION_CONTEXT, W.TRAJ_WINDOW + W.MOTION_CONTEXT)  # (91,)
    roots = np.concatenate(tr.roots)  # (F, 4): every sample's frames, sensed and encoded once
    rows = F.FrameFeatures(root=roots, cyl=cylinder_occupancy(field, roots), state=np.concatenate(tr.states))
    starts = np.cumsum([0] + [len(r) for r in tr.roots])  # (K + 1,) row of each sample's first frame
    frames, key_rows, owners = [], [], []
    first = 1  # keyframe row of the current sample's first milestone pose (row 0: no keyframe)
    for i in range(len(tr.roots)):
        n_seg = len(milestone_poses[i]) - 1
        f = np.arange(n_seg)[:, None] * W.MILESTONE_SPACING + offsets[None]  # (n_seg, 91)
        frames.append(starts[i] + np.clip(f, 0, starts[i + 1] - starts[i] - 1))  # ends padded by repetition
        rows_i = np.zeros((n_seg, len(offsets)), np.int64)  # window j: milestones j and j + 1 at 15 and 75
        rows_i[:, W.KEYFRAMES[0]] = first + np.arange(n_seg)
        rows_i[:, W.KEYFRAMES[1]] = first + 1 + np.arange(n_seg)
        key_rows.append(rows_i)
        first += n_seg + 1
        owners += [(i, j) for j in range(n_seg)]
    cond = motion_conditions(
        st,
        rows,
        np.concatenate(frames),  # (S, 91)
        np.concatenate(milestone_poses),  # (R, 264): every sample's milestone poses, each encoded once
        np.concatenate(key_rows),  # (S, 91)
        grid_factors=object_grid_factors(field, roots),  # (F, 20), (20, 2048): grid = product
    )
    index = ("frames", "keyframe_rows")  # the row indices stay long
    cond_t = {
        k: torch.as_tensor(v, device=w.device) if k in index else to_tensor(v, w) for k, v in cond.items()
    }
    out = ctx.sampling.run(w["motion"].model, w, cond_t, (len(owners), len(offsets), F.POSE_DIM))
    windows_z = st["pose"].target_to_z(out.x0.cpu().numpy())  # (S, 91, 264) float32 z-space for blending
    fade = traj_ops.crossfade_weights(len(offsets), 2 * W.MOTION_CONTEXT + 1)  # (91,)
    acc, wsum = np.zeros((len(roots), F.POSE_DIM)), np.zeros((len(roots), 1))  # (F, 264), (F, 1)
    for p, (i, j) in enumerate(owners):
        f = j * W.MILESTONE_SPACING + offsets
        ok = (f >= 0) & (f < starts[i + 1] - starts[i])  # context frames beyond the ends are dropped
        acc[starts[i] + f[ok]] += fade[ok, None] * windows_z[p, ok]
        wsum[starts[i] + f[ok]] += fade[ok, None]
    result = []
    for i in range(len(tr.roots)):
        z = traj_ops.lowpass_keep_ends(
            acc[starts[i] : starts[i + 1]] / np.maximum(wsum[starts[i] : starts[i + 1]], 1e-9),
            MOTION_LOWPASS_HZ,
        )
        n = min(start_blend, len(z))
        ramp = np.linspace(0, 1, n)[:, None]
        z[:n] = (1 - ramp) * st["pose"].z(leg.start_pose[i])[None] + ramp * z[:n]
        result.append(st["pose"].unz(z))
    return result


# --------------------------------------------------------------------------- the hold
def held_pose(pose: np.ndarray) -> np.ndarray:
    """A pose (264,) with its velocities zeroed: the pose of someone holding still."""
    p = pose.copy().reshape(22, 12)
    p[:, 9:] = 0.0
    return p.reshape(264)


def hold_stage(ctx: Context, ends: list[tuple[np.ndarray, ...]], frames: int) -> list[tuple[np.ndarray, ...]]:
    """The ``frames`` frames after each leg end (roots (T, 4), poses (T, 264), states (T, 122)),
    generated: the motion stage infills a still root with the seated (or lying) end pose as the
    keyframe at every milestone, so the body keeps the small motion of a person sitting, not a statue.
    Returns per sample (roots (frames, 4), poses (frames, 264), states (frames, 122)).
    """
    if frames == 0:
        return [(r[:0], p[:0], st[:0]) for r, p, st in ends]
    n_seg = -(-frames // W.MILESTONE_SPACING)  # ceil: whole 60-frame segments, then cut
    t = n_seg * W.MILESTONE_SPACING + 1
    roots = [np.repeat(r[-1:], t, 0) for r, _, _ in ends]
    states = [
        recompute_states(r, np.repeat(st[-1:], t, 0)) for r, (_, _, st) in zip(roots, ends, strict=True)
    ]
    seated = np.stack([held_pose(p[-1]) for _, p, _ in ends])  # (K, 264)
    keys = [np.repeat(s[None], n_seg + 1, 0) for s in seated]
    leg = Leg(np.stack([r[0] for r in roots]), seated, None, None, None, 0)  # read: the start pose
    poses = motion_stage(ctx, Trajectory(roots, states), keys, leg)
    return [
        (roots[i][1 : frames + 1], poses[i][1 : frames + 1], states[i][1 : frames + 1])
        for i in range(len(ends))
    ]


def still_hold(ctx: Context, ends: list[tuple[np.ndarray, ...]], frames: int) -> list[tuple[np.ndarray, ...]]:
    """The last frame of each leg held ``frames`` frames (a statue; the reference's hold)."""
    return [
        (
            np.repeat(r[-1:], frames, 0),
            np.repeat(held_pose(p[-1])[None], frames, 0),
            np.repeat(st[-1:], frames, 0),
        )
        for r, p, st in ends
    ]


# --------------------------------------------------------------------------- the chain as a value
@dataclass(frozen=True)
class Chain:
    """The stage callables of one method; a baseline or an ablation replaces some of them.

    Signatures: ``goal_pose(ctx, goal_root, goal_height, action) -> (K, 264)``,
    ``milestones(ctx, leg) -> Milestones``, ``trajectory(ctx, ms) -> Trajectory``, ``clear(ctx, tr) ->
    Trajectory``, where set, then keeps the walk's roots clear of the objects
    (``hoigen.pipeline.engine.walk_clear``), ``gait(ctx, tr) ->
    Trajectory``, where set, then gives the walk its feet's contacts (``hoigen.pipeline.engine.gait``),
    ``milestone_poses(ctx, tr, leg) -> list of (N_k, 264)``, ``motion(ctx, tr, poses, leg) -> list of
    (T_k, 264)``, ``hold(ctx, leg ends, frames) -> list of (roots, poses, states)``.
    ``whole_leg(ctx, leg) -> list of (roots, poses, states)``, where set, replaces the four leg stages
    by one model (the single-stage baseline). ``settle(poses, states, first, hold, goal_height,
    action) -> poses``, where set, adjusts a finished sample's heights to each task's goal
    (``hoigen.pipeline.engine.seat_height``); ``lean(roots, poses, states, first, hold, action, field) ->
    poses``, where set, then turns a sit's or a lie's upper body to lean on its support
    (``hoigen.pipeline.engine.back_support``); ``lie_line(roots, poses, states, first, hold, action,
    line) -> poses``, where set, then turns a lying body onto its goal pose's pelvis -> head ``line``
    (``hoigen.pipeline.engine.lie_axis``); ``retime(roots, poses, states, phases, offsets)
    -> (roots, poses, states, phases)``, where set, then stretches its too fast sit-downs, get-ups and
    steps in time
    (``hoigen.pipeline.engine.retime``); ``refine(positions, rotations, offsets, field) -> (positions,
    rotations)``, where set, fits the skeleton of a finished sample with its joints kept out of the
    objects (``hoigen.pipeline.body.push_out``); ``feet(positions, rotations, offsets, fps) -> (positions,
    rotations)``, where set, then holds the planted feet of the fitted skeleton
    (``hoigen.pipeline.body.foot_cleanup``).
    """

    goal_pose: Callable = goal_pose_stage
    milestones: Callable = milestone_stage
    trajectory: Callable = trajectory_stage
    clear: Callable | None = None
    gait: Callable | None = None
    milestone_poses: Callable = milestone_pose_stage
    motion: Callable = motion_stage
    hold: Callable = hold_stage
    whole_leg: Callable | None = None
    settle: Callable | None = None
    lean: Callable | None = None
    lie_line: Callable | None = None
    retime: Callable | None = None
    refine: Callable | None = None
    feet: Callable | None = None


@dataclass
class StageTimer:
    """Seconds per stage name, summed over calls: ``with timer("motion"): ...``."""

    seconds: dict[str, float] = field(default_factory=dict)

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


def run_leg(chain: Chain, ctx: Context, leg: Leg, timer: StageTimer) -> list[tuple[np.ndarray, ...]]:
    """One pass of milestones -> trajectory -> milestone poses -> motion for the K samples of ``leg``.

    Returns per sample (roots (T, 4) world, poses (T, 264), states (T, 122)).
    """
    if chain.whole_leg is not None:
        with timer("single_stage"):
            return chain.whole_leg(ctx, leg)
    with timer("milestones"):
        ms = chain.milestones(ctx, leg)
    with timer("trajectory"):
        tr = chain.trajectory(ctx, ms)
        if chain.clear is not None:
            tr = chain.clear(ctx, tr)
        if chain.gait is not None:
            tr = chain.gait(ctx, tr)
    with timer("milestone_poses"):
        mp = chain.milestone_poses(ctx, tr, leg)
    with timer("motion"):
        poses = chain.motion(ctx, tr, mp, leg)
    return [(tr.roots[i], poses[i], tr.states[i]) for i in range(len(poses))]
