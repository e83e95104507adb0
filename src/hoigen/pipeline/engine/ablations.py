"""The methods the evaluation compares, as chains: ours, the paper's ablations (Table 2), the baselines.

``HGHOI`` is ours: the chain's stages (``hoigen.pipeline.engine.chain.Chain``) with the milestones of
long legs walked in their far part, stray interaction labels walked and walking milestones moved off the
object (``clean_milestones``), the walk's roots kept clear of the objects (``clear_walk``), the walk
given an alternating gait's ankle contacts (``gait_stage``), the seated body at its goal's height
(``settle_on_goal``) leaning back only as far as its support (``lean_on_support``), its too fast
sit-downs, get-ups and steps slowed (``slow_fast_steps``), the body pushed out of the object
(``fit_clear``) and planted feet held (``lock_and_fit``).
The others replace a stage by a stand-in of the same signature:

- ``no-goalpose``: the goal pose is the standing pose (no goal-pose network);
- ``no-trajectory-completion``: straight lines between milestones (linear positions, slerped
  headings), milestone states interpolated linearly, then the state windows recomputed;
- ``no-milestone-poses``: no milestone-pose network: every interior milestone takes the start pose
  before the first milestone labelled with the goal action and the goal pose from there on;
- ``no-milestones`` and ``astar``: milestones placed along a straight line or an A* path
  (``hoigen.pipeline.engine.path_milestones``) instead of sampled;
- ``single-stage``: one DDPM for each whole leg (``hoigen.pipeline.engine.single_stage``);
- ``still-hold``: the pose at the end of the approach held still, the reference's hold;
- ``no-seat-height``: the seated body left at the motion stage's height
  (``hoigen.pipeline.engine.seat_height``);
- ``no-retime``: sit-downs, get-ups and steps at the motion stage's pace (``hoigen.pipeline.engine.retime``);
- ``no-push-out``: joints left where the motion stage put them, inside the object or not;
- ``no-foot-lock``: the toes left to creep where the motion stage plants them;
- ``no-gait``: the walk's ankle contacts left as the trajectory stage blurs them (no alternating gait);
- ``no-sway``: the gait's contacts without the roots' sway (``hoigen.pipeline.engine.gait.stance_sway``);
- ``no-label-cleaning``: the milestones' stray Sit / Lie labels kept (``uncleaned_milestones``);
- ``no-walk-off``: walking milestones left where sampled, over the object or not;
- ``no-edge-sit``: a leave from lying without its seated milestone on the bed's edge
  (``path_milestones.walked_milestones``);
- ``no-walk-clear``: the walk's roots left where the trajectory stage put them, near an object or not
  (``hoigen.pipeline.engine.walk_clear``);
- ``no-back-support``: a sit leaning back as the motion stage drew it, backrest or none
  (``hoigen.pipeline.engine.back_support``);
- ``trajectory-milestone-states``: the trajectory DDPM's roots with the milestones' states
  interpolated between them instead of its own per-frame states;
- ``hoigen-paths``: ``SCENE``, the chain of scenes (``hoigen.pipeline.engine.scene_paths``), on one object.
Conventions: roots planar (x, z, fx, fz), +Y up, metres, 30 fps.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np

from hoigen.data import windows as W
from hoigen.pipeline.body.foot_cleanup import lock_and_fit
from hoigen.pipeline.body.push_out import fit_clear
from hoigen.pipeline.engine import traj_ops
from hoigen.pipeline.engine.back_support import lean_on_support
from hoigen.pipeline.engine.chain import (
    STYLE_PIVOT,
    Chain,
    Context,
    Leg,
    Milestones,
    Trajectory,
    interpolated_states,
    standing_pose,
    still_hold,
    trajectory_milestone_states,
)
from hoigen.pipeline.engine.gait import gait_stage
from hoigen.pipeline.engine.lie_axis import turn_along
from hoigen.pipeline.engine.path_milestones import (
    clean_labels,
    clean_milestones,
    far_walk_milestones,
    path_milestones,
    walk_off_object,
    walked_milestones,
)
from hoigen.pipeline.engine.retime import slow_fast_steps
from hoigen.pipeline.engine.scene_paths import paced_scene_milestones, scene_trajectory
from hoigen.pipeline.engine.seat_height import keep_height, settle_on_goal
from hoigen.pipeline.engine.single_stage import single_stage_leg
from hoigen.pipeline.engine.walk_clear import clear_walk


def standing_goal_pose(
    ctx: Context, goal_root: np.ndarray, goal_height: np.ndarray, action: int
) -> np.ndarray:
    """(K, 264) the default standing pose for every goal."""
    return standing_pose(ctx.weights, len(goal_root))


def straight_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Milestones along the straight line from start to goal."""
    return path_milestones(None, leg.start_root, leg.goal_root, leg.start_action, leg.goal_action)


def astar_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Milestones along an A* path around the object."""
    return path_milestones(ctx.field, leg.start_root, leg.goal_root, leg.start_action, leg.goal_action)


def milestones_over_object(ctx: Context, leg: Leg) -> Milestones:
    """Ours without ``walk_off_object``: walking milestones may stand over the object."""
    return clean_labels(far_walk_milestones(ctx, leg), leg)


def uncleaned_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Ours without ``clean_labels``: the milestones' stray Sit / Lie labels kept."""
    return walk_off_object(ctx, far_walk_milestones(ctx, leg))


def straight_trajectory(ctx: Context, ms: Milestones) -> Trajectory:
    """Milestones joined by straight 61-frame segments (no trajectory network), milestone states
    interpolated linearly, then the state windows recomputed."""
    roots = []
    for r in ms.roots:
        segs = [
            traj_ops.straight_segment(r[j], r[j + 1], W.TRAJ_WINDOW)[(1 if j else 0) :]
            for j in range(len(r) - 1)
        ]
        roots.append(np.concatenate(segs))
    return Trajectory(roots, interpolated_states(ms, roots))


def endpoint_milestone_poses(ctx: Context, tr: Trajectory, leg: Leg) -> list[np.ndarray]:
    """Milestone poses (N_k, 264) copied from the start or the goal pose (no milestone-pose network)."""
    out = []
    for i, (r, st) in enumerate(zip(tr.roots, tr.states, strict=True)):
        n = (len(r) - 1) // W.MILESTONE_SPACING + 1
        goal_action = int(np.argmax(st[-1, STYLE_PIVOT]))
        style = st[:: W.MILESTONE_SPACING, STYLE_PIVOT]  # (N, 5)
        reached = np.cumsum(style.argmax(1) == goal_action) > 0
        poses = np.where(reached[:, None], leg.goal_pose[i][None], leg.start_pose[i][None])
        poses[0], poses[-1] = leg.start_pose[i], leg.goal_pose[i]
        out.append(poses[:n])
    return out


HGHOI = Chain(  # ours
    milestones=clean_milestones,
    clear=clear_walk,
    gait=gait_stage,
    settle=settle_on_goal,
    lean=lean_on_support,
    lie_line=turn_along,
    retime=slow_fast_steps,
    refine=fit_clear,
    feet=lock_and_fit,
)
# ours in a scene: paths planned around every object, sampled milestones kept only where clear
SCENE = replace(HGHOI, milestones=paced_scene_milestones, trajectory=scene_trajectory)
CHAINS: dict[str, Chain] = {
    "hoigen": HGHOI,
    "no-goalpose": replace(HGHOI, goal_pose=standing_goal_pose),
    "no-trajectory-completion": replace(HGHOI, trajectory=straight_trajectory),
    "no-milestone-poses": replace(HGHOI, milestone_poses=endpoint_milestone_poses),
    "no-milestones": replace(HGHOI, milestones=straight_milestones),
    "astar": replace(HGHOI, milestones=astar_milestones),
    "single-stage": replace(HGHOI, whole_leg=single_stage_leg),
    "still-hold": replace(HGHOI, hold=still_hold),
    "no-seat-height": replace(HGHOI, settle=keep_height),
    "no-retime": replace(HGHOI, retime=None),
    "no-push-out": replace(HGHOI, refine=None),
    "no-foot-lock": replace(HGHOI, feet=None),
    "no-gait": replace(HGHOI, gait=None),
    "no-sway": replace(HGHOI, gait=partial(gait_stage, sway=False)),
    "trajectory-milestone-states": replace(HGHOI, trajectory=trajectory_milestone_states),
    "no-label-cleaning": replace(HGHOI, milestones=uncleaned_milestones),
    "no-walk-off": replace(HGHOI, milestones=milestones_over_object),
    "no-edge-sit": replace(HGHOI, milestones=walked_milestones),
    "no-back-support": replace(HGHOI, lean=None),
    "no-lie-line": replace(HGHOI, lie_line=None),
    "no-walk-clear": replace(HGHOI, clear=None),
    "hoigen-paths": SCENE,  # the scene chain on one object: no path across it, beds from the side
}
# the methods of a room (hoigen.eval.scenes): ours keeps clear of the other objects; no-obstacles
# senses the target alone
ROOM_CHAINS: dict[str, Chain] = {"hoigen": SCENE, "astar": CHAINS["astar"], "no-obstacles": HGHOI}


def chains_for(scene) -> dict[str, Chain]:
    """The methods a request on ``scene`` (a ``SceneFile``) may name: one object's or a room's."""
    return CHAINS if scene.alone else ROOM_CHAINS
