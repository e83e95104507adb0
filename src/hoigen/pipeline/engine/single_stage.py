"""The ``single-stage`` baseline's leg: one DDPM from start to goal (``Chain.whole_leg``).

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
from hoigen.errors import HoigenError
from hoigen.geometry import planar
from hoigen.models.single_stage import FRAME_DIM, FRAMES_PER_TOKEN, single_stage_conditions
from hoigen.pipeline.engine import chain


def single_stage_leg(ctx: chain.Context, leg: chain.Leg) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """K whole sequences start -> goal: per sample (roots (T, 4) world, poses (T, 264), states (T, 122)).

    T = 60 (N - 1) + 1 with N drawn from the length head (N >= 3) unless the leg forces it.
    """
    w = ctx.weights
    if not w.has("single-stage"):
        raise HoigenError("no single-stage baseline in the weights: hoigen train single-stage", w.folder)
    stage = w["single-stage"]
    k, goal_action = len(leg), leg.goal_action
    cond = single_stage_conditions(stage.stats, *leg.ends(ctx.field))
    goal_in_start = cond["goal_in_start"]  # (K, 4)
    model = stage.model
    cond_t = {n: chain.to_tensor(v, w) for n, v in cond.items()}
    n_t = chain.draw_lengths(model, cond_t, leg, ctx.sampling, w.device)
    frames = (n_t - 1) * W.MILESTONE_SPACING + 1  # (K,)
    tokens = (frames - 1) // FRAMES_PER_TOKEN + 1
    p = int(tokens.max())
    mask = torch.arange(p, device=w.device)[None] < tokens[:, None]  # (K, P)
    out = ctx.sampling.run(model, w, cond_t, (k, p, model.x_dim), mask=mask, lengths=n_t)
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
        roots = planar.compose_root(leg.start_root[i], local)
        poses = stage.stats["pose"].from_target(x[:, 4:268])
        poses[0], poses[-1] = leg.start_pose[i], leg.goal_pose[i]
        actions = np.clip(0.5 * (x[:, 268:273] + 1.0), 0.0, 1.0)
        actions[-1] = chain.one_hot(goal_action)
        contacts = np.clip(0.5 * (x[:, 273:] + 1.0), 0.0, 1.0)
        states = F.state_features(roots, actions, contacts, mode="repeat").astype(np.float64)
        results.append((roots, poses, states))
    return results
