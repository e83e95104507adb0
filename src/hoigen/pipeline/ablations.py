"""Stand-ins for single stages of the chain: the paper's ablations (Table 2), same signatures.

- ``no-goalpose``: the goal pose is the standing pose (no goal-pose network);
- ``no-trajectory-completion``: straight lines between milestones (linear positions, slerped
  headings), milestone states interpolated linearly, then the state windows recomputed;
- ``no-milestone-poses``: no milestone-pose network: every interior milestone takes the start pose
  before the first milestone labelled with the goal action and the goal pose from there on;
- ``no-milestones`` and ``astar``: milestones placed along a straight line or an A* path
  (``hoigen.pipeline.path_milestones``) instead of sampled.
Conventions: roots planar (x, z, fx, fz), +Y up, metres, 30 fps.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from hoigen.data import windows as W
from hoigen.pipeline import traj_ops
from hoigen.pipeline.chain import STYLE_PIVOT, Milestones, Trajectory, recompute_states

Ablation = Literal["no-goalpose", "no-trajectory-completion", "no-milestone-poses", "no-milestones", "astar"]
ABLATIONS = ("no-goalpose", "no-trajectory-completion", "no-milestone-poses", "no-milestones", "astar")


def standing_goal_pose(w, goals) -> np.ndarray:
    """(K, 264) the default standing pose for every goal."""
    return np.repeat(w.standing_pose[None], len(goals), 0)


def straight_trajectory(ms: Milestones) -> Trajectory:
    """Milestones joined by straight 61-frame segments (no trajectory network)."""
    roots, states = [], []
    t = np.linspace(0, 1, W.TRAJ_WINDOW)[:, None]
    for r, st in zip(ms.roots, ms.states, strict=True):
        segs = [
            traj_ops.straight_segment(r[j], r[j + 1], W.TRAJ_WINDOW)[(1 if j else 0) :]
            for j in range(len(r) - 1)
        ]
        sts = [((1 - t) * st[j] + t * st[j + 1])[(1 if j else 0) :] for j in range(len(r) - 1)]
        full = np.concatenate(segs)
        roots.append(full)
        states.append(recompute_states(full, np.concatenate(sts)))
    return Trajectory(roots, states)


def endpoint_milestone_poses(
    tr: Trajectory, start_pose: np.ndarray, goal_pose: np.ndarray
) -> list[np.ndarray]:
    """Milestone poses (N_k, 264) copied from the start or the goal pose (no milestone-pose network)."""
    out = []
    for i, (r, st) in enumerate(zip(tr.roots, tr.states, strict=True)):
        n = (len(r) - 1) // W.MILESTONE_SPACING + 1
        goal_action = int(np.argmax(st[-1, STYLE_PIVOT]))
        style = st[:: W.MILESTONE_SPACING, STYLE_PIVOT]  # (N, 5)
        reached = np.cumsum(style.argmax(1) == goal_action) > 0
        poses = np.where(reached[:, None], goal_pose[i][None], start_pose[i][None])
        poses[0], poses[-1] = start_pose[i], goal_pose[i]
        out.append(poses[:n])
    return out
