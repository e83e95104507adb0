"""The hierarchical generation chain, one plain function per stage (method_spec.md 2.9).

goal pose -> milestones -> trajectory completion -> milestone poses -> motion infilling. Every
function takes and returns numpy arrays in world or root frames (right-handed, +Y up, metres,
30 fps; roots are planar (x, z, fx, fz)), batches all K samples (and all their segments and
windows) into one model call, and can be swapped for another implementation with the same
signature (the evaluation's baselines and ablations do that).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.stats import GroupStats
from hoigen.diffusion import DEFAULT_MILESTONE_GUIDANCE, DEFAULT_STEPS
from hoigen.diffusion.sampling import eval_mode, sample
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.sensors import cylinder_occupancy, object_grid, object_grid_factors
from hoigen.pipeline import traj_ops
from hoigen.pipeline.weights import ChainWeights

STYLE_PIVOT = slice(F.PIVOT * 9 + 4, F.PIVOT * 9 + 9)  # the current action weights inside a state
STYLE_ALL = np.concatenate([np.arange(k * 9 + 4, k * 9 + 9) for k in range(F.NUM_TRAJ_SAMPLES)])
CONTACTS = slice(117, 122)


@dataclass
class Sampling:
    steps: int = DEFAULT_STEPS  # DDIM steps per stage
    eta: float = 1.0  # the reference samples the stochastic DDIM variant
    generator: torch.Generator | None = None
    bf16: bool = False  # denoisers in bfloat16 on large calls (hoigen.diffusion.sampling.sample)
    # classifier-free guidance of the milestone stage (None or 1: off); below 1 it mixes in the
    # unconditional prediction, for more varied paths (docs/eval/diversity.md)
    milestone_guidance: float | None = DEFAULT_MILESTONE_GUIDANCE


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


def z_tensor(stats: GroupStats, x: np.ndarray, w: ChainWeights) -> torch.Tensor:
    """z-scores of raw features (..., D) as a float32 tensor, in one fused torch pass (the motion
    stage's per-frame cylinders and states of every sample, (F, 315) and (F, 122))."""
    scale = to_tensor(1.0 / stats.std, w)
    return torch.addcmul(to_tensor(-stats.mean / stats.std, w), to_tensor(x, w), scale)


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
def goal_pose_stage(
    w: ChainWeights,
    field: ObjectField,
    goal_root: np.ndarray,
    goal_height: np.ndarray,
    action: int,
    s: Sampling,
) -> tuple[np.ndarray, np.ndarray]:
    """Goal poses (K, 264) in their goal root frames and their contacts (K, 5) (2.9 step 2).

    goal_root : (K, 4) world; goal_height : (K,) pelvis heights of the goals, metres.

    The code prior samples 6 part codes from the goal cylinder and the action, the VQ-VAE decodes
    them; then the pelvis height is averaged with the goal's and the body lifted so that both feet
    are at least 2 cm above the floor; velocities are zeroed (a held pose).
    """
    prior, vq = w["goalpose-prior"], w["goalpose-vqvae"]
    k = len(goal_root)
    _, cyl = sense(field, goal_root)  # (K, 315)
    cyl_z = prior.stats["cylinder"].z(cyl)
    act = np.repeat(one_hot(action)[None], k, 0)
    with torch.inference_mode():
        codes = prior.model.sample(to_tensor(cyl_z, w), to_tensor(act, w), generator=s.generator)
        pose_z, contact_z = vq.model.decode(codes)
    pose = vq.stats["pose"].unz(to_numpy(pose_z)).reshape(k, 22, 12)
    contact = np.clip(vq.stats["contact"].unz(to_numpy(contact_z)), 0.0, 1.0)
    # 1. pelvis height: the average of the predicted one and the goal's
    pose[:, :, 1] += (0.5 * (pose[:, 0, 1] + goal_height) - pose[:, 0, 1])[:, None]
    # 2. both feet at least 2 cm above the floor
    feet = pose[:, [4, 8], 1]  # left_foot, right_foot heights
    pose[:, :, 1] += np.maximum(0.02 - feet, 0.0).mean(1)[:, None]
    pose[:, :, 9:] = 0.0
    return pose.reshape(k, 264), contact


# --------------------------------------------------------------------------- milestones
def milestone_conditions(st, field, start_root, start_pose, start_action, goal_root, goal_pose, goal_action):
    """The 8 condition tokens of the milestone stage (stats ``st``).

    Roots (K, 4) world, poses (K, 264), actions (K, 5).
    """
    g_s, c_s = sense(field, start_root)
    g_g, c_g = sense(field, goal_root)
    return {
        "start_pose": st["pose"].z(start_pose),
        "goal_pose": st["pose"].z(goal_pose),
        "grid_start": st["object_grid"].z(g_s),
        "grid_goal": st["object_grid"].z(g_g),
        "cyl_start": st["cylinder"].z(c_s),
        "cyl_goal": st["cylinder"].z(c_g),
        "root_token": st["token"].z(F.root_token(start_root, goal_root, start_action)),
        "goal_token": st["token"].z(F.goal_token(start_root, goal_root, goal_action)),
    }


def draw_lengths(
    model, cond_t: dict, k: int, num_milestones: int | None, s: Sampling, device
) -> torch.Tensor:
    """Milestone counts N (K,) long from the model's length head, or all ``num_milestones``.

    Drawn before sampling, so that sampling runs on the longest N only.
    """
    if num_milestones is not None:
        return torch.full((k,), int(num_milestones), dtype=torch.long, device=device)
    with torch.inference_mode(), eval_mode(model):
        return model.sample_lengths(model.encode_conditions(cond_t), s.generator)


def milestone_stage(
    w: ChainWeights,
    field: ObjectField,
    start_root: np.ndarray,
    start_pose: np.ndarray,
    start_action: np.ndarray,
    goal_root: np.ndarray,
    goal_pose: np.ndarray,
    goal_action: int,
    s: Sampling,
    snap: bool = True,
    num_milestones: int | None = None,
) -> Milestones:
    """Milestones of K samples from their starts to their goals (2.9 step 3).

    start_root, goal_root : (K, 4) world; start_pose, goal_pose : (K, 264) in their own root frames;
    start_action : (K, 5) weights; goal_action : the goal's action index; num_milestones : force N
    (default: drawn from the length head, N >= 3).
    """
    st = w["milestone"].stats
    k = len(start_pose)
    cond = milestone_conditions(
        st,
        field,
        start_root,
        start_pose,
        start_action,
        goal_root,
        goal_pose,
        np.repeat(one_hot(goal_action)[None], k, 0),
    )
    model, cond_t = w["milestone"].model, {n: to_tensor(v, w) for n, v in cond.items()}
    n_t = draw_lengths(model, cond_t, k, num_milestones, s, w.device)
    out = sample(
        model,
        w.scheduler,
        cond_t,
        (k, int(n_t.max()), F.TRAJ_DIM + F.STATE_DIM),
        s.steps,
        s.eta,
        lengths=n_t,
        generator=s.generator,
        bf16=s.bf16,
        guidance_scale=None if s.milestone_guidance in (None, 1.0) else s.milestone_guidance,
    )
    x0, lengths = to_numpy(out.x0), out.lengths.cpu().numpy()
    traj = st["traj_milestone"].from_target(x0[..., :12])  # (K, 19, 12)
    states = st["state"].from_target(x0[..., 12:])  # (K, 19, 122)
    goal_in_start_all = planar.relative_root(start_root, goal_root)  # (K, 4)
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
        roots.append(planar.compose_root(start_root[i], m))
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


def trajectory_stage(
    w: ChainWeights, field: ObjectField, ms: Milestones, s: Sampling, straight_last: bool = False
) -> Trajectory:
    """Complete every pair of consecutive milestones into 61 frames, all segments in one batch."""
    st = w["trajectory"].stats
    pairs = [(i, j) for i, r in enumerate(ms.roots) for j in range(len(r) - 1)]
    a = np.stack([ms.roots[i][j] for i, j in pairs])  # (S, 4)
    b = np.stack([ms.roots[i][j + 1] for i, j in pairs])
    sa = np.stack([ms.states[i][j] for i, j in pairs])  # (S, 122)
    sb = np.stack([ms.states[i][j + 1] for i, j in pairs])
    g_a, c_a = sense(field, a)
    g_b, c_b = sense(field, b)
    cond = {
        "start_state": st["state"].z(sa),
        "end_state": st["state"].z(sb),
        "grid_start": st["object_grid"].z(g_a),
        "grid_end": st["object_grid"].z(g_b),
        "root_token": st["token"].z(F.root_token(a, b, sa[:, STYLE_PIVOT])),
        "goal_token": st["token"].z(F.goal_token(a, b, sb[:, STYLE_PIVOT])),
        "cyl_start": st["cylinder"].z(c_a),
        "cyl_end": st["cylinder"].z(c_b),
    }
    out = sample(
        w["trajectory"].model,
        w.scheduler,
        {n: to_tensor(v, w) for n, v in cond.items()},
        (len(pairs), W.TRAJ_WINDOW, F.TRAJ_DIM + F.STATE_DIM),
        s.steps,
        s.eta,
        generator=s.generator,
        bf16=s.bf16,
    )
    x0 = to_numpy(out.x0)
    traj = st["traj_window"].from_target(x0[..., :12])  # (S, 61, 12)
    seg_states = st["state"].from_target(x0[..., 12:])  # (S, 61, 122)
    absolute = planar.compose_root(a[:, None], planar.normalize_root(traj[..., 4:8]))  # (S, 61, 4) world
    inverse = planar.compose_root(b[:, None], planar.normalize_root(traj[..., 8:12]))
    absolute[:, 0], inverse[:, -1] = a, b
    segs = traj_ops.blend_roots(absolute, inverse, np.linspace(0, 1, W.TRAJ_WINDOW))
    roots, states = [], []
    for i in range(len(ms.roots)):
        idx = [p for p, (ii, _) in enumerate(pairs) if ii == i]
        track, stt = [], []
        for n, p in enumerate(idx):
            seg = segs[p]
            if np.linalg.norm(a[p, :2] - b[p, :2]) < 1e-3 or (straight_last and n == len(idx) - 1):
                seg = traj_ops.straight_segment(a[p], b[p], W.TRAJ_WINDOW)
            ss = seg_states[p].copy()
            if stt:  # the shared boundary frame: average the two segments' states
                stt[-1][-1] = 0.5 * (stt[-1][-1] + ss[0])
                seg, ss = seg[1:], ss[1:]
            track.append(seg)
            stt.append(ss)
        full = traj_ops.smooth_trajectory(np.concatenate(track))
        roots.append(full)
        states.append(recompute_states(full, np.concatenate(stt)))
    return Trajectory(roots, states)


# --------------------------------------------------------------------------- milestone poses
def milestone_pose_stage(
    w: ChainWeights,
    field: ObjectField,
    tr: Trajectory,
    start_pose: np.ndarray,
    goal_pose: np.ndarray,
    s: Sampling,
) -> list[np.ndarray]:
    """Poses (N_k, 264) at every milestone frame (0, 60, ...), first and last overwritten (2.9 step 5)."""
    st = w["milestone-pose"].stats
    k = len(tr.roots)
    n = np.array([(len(r) - 1) // W.MILESTONE_SPACING + 1 for r in tr.roots])
    frames = np.minimum(
        np.arange(W.MAX_MILESTONES)[None] * W.MILESTONE_SPACING, (n[:, None] - 1) * W.MILESTONE_SPACING
    )
    roots = np.stack([tr.roots[i][frames[i]] for i in range(k)])  # (K, 19, 4)
    states = np.stack([tr.states[i][frames[i]] for i in range(k)])  # (K, 19, 122)
    grid, cyl = sense(field, roots)
    mask = np.arange(W.MAX_MILESTONES)[None] < n[:, None]
    cond = {
        "start_pose": st["pose"].z(start_pose),
        "goal_pose": st["pose"].z(goal_pose),
        "grid": st["object_grid"].z(grid),
        "state": st["state"].z(states),
        "cyl": st["cylinder"].z(cyl),
    }
    out = sample(
        w["milestone-pose"].model,
        w.scheduler,
        {c: to_tensor(v, w) for c, v in cond.items()},
        (k, W.MAX_MILESTONES, F.POSE_DIM),
        s.steps,
        s.eta,
        mask=torch.as_tensor(mask, device=w.device),
        generator=s.generator,
        bf16=s.bf16,
    )
    poses = st["pose"].from_target(to_numpy(out.x0))
    result = []
    for i in range(k):
        p = poses[i, : n[i]].copy()
        p[0], p[-1] = start_pose[i], goal_pose[i]
        result.append(p)
    return result


# --------------------------------------------------------------------------- motion
def motion_stage(
    w: ChainWeights,
    field: ObjectField,
    tr: Trajectory,
    milestone_poses: list[np.ndarray],
    start_pose: np.ndarray,
    s: Sampling,
    start_blend: int = 11,
) -> list[np.ndarray]:
    """Per-frame poses (T_k, 264): overlapping 91-frame windows in one batch, cross-faded (2.9 step 6)."""
    st = w["motion"].stats
    offsets = np.arange(-W.MOTION_CONTEXT, W.TRAJ_WINDOW + W.MOTION_CONTEXT)  # (91,)
    roots = np.concatenate(tr.roots)  # (F, 4): every sample's frames, sensed and encoded once
    grid_basis, grid_cells = object_grid_factors(field, roots)  # (F, 20), (20, 2048): grid = product
    cyl = cylinder_occupancy(field, roots)  # (F, 315)
    gst = st["object_grid"]
    starts = np.cumsum([0] + [len(r) for r in tr.roots])  # (K + 1,) row of each sample's first frame
    frames, key_rows, owners = [], [], []
    key_poses = [np.zeros((1, F.POSE_DIM))]  # keyframe pose rows (z-scores); row 0 = the other frames' zeros
    first = 1  # row of the current sample's first milestone pose
    for i in range(len(tr.roots)):
        n_seg = len(milestone_poses[i]) - 1
        f = np.arange(n_seg)[:, None] * W.MILESTONE_SPACING + offsets[None]  # (n_seg, 91)
        frames.append(starts[i] + np.clip(f, 0, starts[i + 1] - starts[i] - 1))  # ends padded by repetition
        key_poses.append(st["pose"].z(milestone_poses[i]))  # (n_seg + 1, 264)
        rows = np.zeros((n_seg, len(offsets)), np.int64)  # window j: milestones j and j + 1 at 15 and 75
        rows[:, W.KEYFRAMES[0]] = first + np.arange(n_seg)
        rows[:, W.KEYFRAMES[1]] = first + 1 + np.arange(n_seg)
        key_rows.append(rows)
        first += n_seg + 1
        owners += [(i, j) for j in range(n_seg)]
    cond = {
        "grid_basis": to_tensor(grid_basis, w),  # (F, 20); z(grid) = basis @ cells / std - mean / std
        "grid_matrix": to_tensor(grid_cells / gst.std, w),  # (20, 2048)
        "grid_offset": to_tensor(-gst.mean / gst.std, w),  # (2048,)
        "cyl": z_tensor(st["cylinder"], cyl, w),  # (F, 315)
        "state": z_tensor(st["state"], np.concatenate(tr.states), w),  # (F, 122)
        "frames": torch.as_tensor(np.concatenate(frames), device=w.device),  # (S, 91) long
        "keyframe_pose": to_tensor(np.concatenate(key_poses), w),  # (R, 264)
        "keyframe_rows": torch.as_tensor(np.concatenate(key_rows), device=w.device),  # (S, 91) long
    }
    out = sample(
        w["motion"].model,
        w.scheduler,
        cond,
        (len(owners), len(offsets), F.POSE_DIM),
        s.steps,
        s.eta,
        generator=s.generator,
        bf16=s.bf16,
    )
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
        z = traj_ops.smooth_keep_ends(
            acc[starts[i] : starts[i + 1]] / np.maximum(wsum[starts[i] : starts[i + 1]], 1e-9)
        )
        n = min(start_blend, len(z))
        ramp = np.linspace(0, 1, n)[:, None]
        z[:n] = (1 - ramp) * st["pose"].z(start_pose[i])[None] + ramp * z[:n]
        result.append(st["pose"].unz(z))
    return result


def standing_goal_pose(w: ChainWeights, k: int) -> np.ndarray:
    """The default standing pose, (K, 264): the goal pose of a walk that ends idle."""
    return np.repeat(w.standing_pose[None], k, 0)
