"""The ``single-stage`` baseline's pass: one DDPM from start to goal, same signature as ``run_chain``.

It replaces milestones, trajectory completion, milestone poses and infilling by one call of the
``single-stage`` model (``hoigen.models.single_stage``); the goal and goal pose come from the same
goal stages as ours. Like our chain, the result ends exactly at the goal: the root drift between the
generated end and the goal is spread linearly over the sequence (a convention of the evaluation, so
that PE and RE compare seat choices, not endpoint drift) and the last pose is the goal pose's.
Conventions: roots planar (x, z, fx, fz), +Y up, metres, 30 fps.
"""

from __future__ import annotations

import numpy as np
import torch

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.diffusion.sampling import sample
from hoigen.errors import HoigenError
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.models.single_stage import FRAME_DIM, FRAMES_PER_TOKEN
from hoigen.pipeline import chain
from hoigen.pipeline.weights import ChainWeights


def single_stage_pass(
    w: ChainWeights,
    field: ObjectField,
    start_root: np.ndarray,
    start_pose: np.ndarray,
    start_action: np.ndarray,
    goal_root: np.ndarray,
    goal_pose: np.ndarray,
    goal_action: int,
    s: chain.Sampling,
    num_milestones: int | None = None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """K whole sequences start -> goal: per sample (roots (T, 4) world, poses (T, 264), states (T, 122)).

    start_root, goal_root : (K, 4) world; start_pose, goal_pose : (K, 264); start_action : (K, 5).
    T = 60 (N - 1) + 1 with N drawn from the length head (N >= 3) unless ``num_milestones`` is given.
    """
    if not w.has("single-stage"):
        raise HoigenError("no single-stage baseline in the weights: hoigen train single-stage", w.folder)
    stage = w["single-stage"]
    k = len(start_root)
    cond = chain.milestone_conditions(
        stage.stats,
        field,
        start_root,
        start_pose,
        start_action,
        goal_root,
        goal_pose,
        np.repeat(chain.one_hot(goal_action)[None], k, 0),
    )
    goal_in_start = planar.relative_root(start_root, goal_root)  # (K, 4)
    cond["goal_in_start"] = goal_in_start
    model = stage.model
    cond_t = {n: chain.to_tensor(v, w) for n, v in cond.items()}
    n_t = chain.draw_lengths(model, cond_t, k, num_milestones, s, w.device)
    frames = (n_t - 1) * W.MILESTONE_SPACING + 1  # (K,)
    tokens = (frames - 1) // FRAMES_PER_TOKEN + 1
    p = int(tokens.max())
    mask = torch.arange(p, device=w.device)[None] < tokens[:, None]  # (K, P)
    out = sample(
        model,
        w.scheduler,
        cond_t,
        (k, p, model.x_dim),
        s.steps,
        s.eta,
        mask=mask,
        lengths=n_t,
        generator=s.generator,
        bf16=s.bf16,
    )
    x0 = chain.to_numpy(out.x0).reshape(k, p * FRAMES_PER_TOKEN, FRAME_DIM)
    results = []
    for i in range(k):
        t = int(frames[i])
        x = x0[i, :t]
        local = planar.normalize_root(stage.stats["root_in_start"].from_target(x[:, :4]))  # (T, 4)
        local[0] = F.IDENTITY_ROOT
        # spread the end drift linearly so that the sequence ends at the goal
        u = np.linspace(0.0, 1.0, t)[:, None]
        local = planar.normalize_root(local + u * (goal_in_start[i] - local[-1]))
        roots = planar.compose_root(start_root[i], local)
        poses = stage.stats["pose"].from_target(x[:, 4:268])
        poses[0], poses[-1] = start_pose[i], goal_pose[i]
        actions = np.clip(0.5 * (x[:, 268:273] + 1.0), 0.0, 1.0)
        actions[-1] = chain.one_hot(goal_action)
        contacts = np.clip(0.5 * (x[:, 273:] + 1.0), 0.0, 1.0)
        states = F.state_features(roots, actions, contacts, mode="repeat").astype(np.float64)
        results.append((roots, poses, states))
    return results
