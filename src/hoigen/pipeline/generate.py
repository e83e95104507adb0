"""``hoigen generate``: walk to an object, sit or lie down on it, hold, get up and walk to an end point.

The chain (method_spec.md 2.9) runs twice: approach + interaction with the goal action, then, after
a hold of ``hold_seconds`` in the last pose, the leave phase with action Idle to the end point,
whose goal pose is the standing start pose. Both runs batch the K samples. Conventions:
right-handed, +Y up, metres, 30 fps; yaw in degrees about +Y, counter-clockwise seen from above,
0 facing +Z, so forward = (sin yaw, 0, cos yaw).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch

from hoigen.data.clips import IDLE, LIEDOWN, SIT
from hoigen.data.sequence import MotionSequence
from hoigen.diffusion import DEFAULT_MILESTONE_GUIDANCE, DEFAULT_STEPS
from hoigen.diffusion.sampling import Precision, use_bf16
from hoigen.errors import HoigenError
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.pipeline import ablations, chain
from hoigen.pipeline.ablations import Ablation
from hoigen.pipeline.foot_cleanup import clean_feet
from hoigen.pipeline.goal import ChosenGoal, GoalSource, choose_goals
from hoigen.pipeline.path_milestones import path_milestones
from hoigen.pipeline.single_stage import single_stage_pass
from hoigen.pipeline.skeleton_fit import fit_skeleton, lift_above_floor, unpack_pose
from hoigen.pipeline.weights import ChainWeights

ACTION_INDEX = {"sit": SIT, "lie": LIEDOWN}
FPS = 30.0


@dataclass
class Request:
    """One generation job. Positions in metres on the floor, yaw in degrees (see the module header)."""

    mesh: object  # trimesh.Trimesh in the object's own frame
    placement: np.ndarray  # (4, 4) object -> world
    action: Literal["sit", "lie"] = "sit"
    start: tuple[float, float, float] = (0.0, 3.0, 180.0)
    end: tuple[float, float, float] | None = None
    start_pose: np.ndarray | None = None  # (264,) pose features in the start root frame; default standing
    samples: int = 3
    seed: int = 0
    steps: int = DEFAULT_STEPS
    goal_source: GoalSource = "auto"
    goal: tuple[float, float, float, float] | None = None  # explicit pelvis goal (x, y, z, yaw), world
    hold_seconds: float = 3.0
    mesh_path: str | None = None  # for error messages
    # swap one stage for a stand-in (the evaluation's ablations), or "single-stage": the one-DDPM baseline
    ablation: Ablation | Literal["single-stage"] | None = None
    milestones: tuple[int, int] | None = None  # force N for the approach and the leave (benchmarks)
    foot_cleanup: bool = False  # lock planted feet (hoigen.pipeline.foot_cleanup)
    milestone_guidance: float | None = DEFAULT_MILESTONE_GUIDANCE  # < 1: more varied paths
    precision: Precision = "auto"  # bf16 where it is fast (hoigen.diffusion.sampling.use_bf16)


@dataclass
class Result:
    sequences: list[MotionSequence]
    goals: list[ChosenGoal]
    mesh_world: object
    seconds: dict[str, float] = field(default_factory=dict)


def root_from_xz_yaw_deg(xzy) -> np.ndarray:
    x, z, yaw = (float(v) for v in xzy)
    return planar.root_from_xz_yaw(x, z, np.radians(yaw))


def _validate_request(req: Request, mesh_world) -> None:
    """Checks that need no object field (run first: a huge object would not fit a field)."""
    if req.action not in ACTION_INDEX:
        raise HoigenError(f"unknown action {req.action!r}: choose sit or lie")
    if req.samples < 1 or req.steps < 1:
        raise HoigenError("samples and steps must be at least 1")
    size = np.ptp(np.asarray(mesh_world.vertices), axis=0)
    if not 0.2 <= float(np.linalg.norm(size)) <= 12.0:
        raise HoigenError(
            f"object is {size.round(2).tolist()} m: absurdly {'small' if size.max() < 1 else 'large'}"
            " (wrong units or scale?)",
            req.mesh_path,
        )


def _validate_points(req: Request, field_: ObjectField) -> None:
    for name, xzy in (("start", req.start), ("end", req.end)):
        if xzy is None:
            continue
        x, z = float(xzy[0]), float(xzy[1])
        column = np.stack([np.full(12, x), np.linspace(0.1, 1.7, 12), np.full(12, z)], axis=1)
        if field_.distance(column).min() < 0.15:
            raise HoigenError(f"the {name} point ({x:.2f}, {z:.2f}) is inside or against the object")


class _Timer:
    def __init__(self):
        self.seconds: dict[str, float] = {}

    def __call__(self, name, fn, *args, **kw):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
        return out


def run_chain(
    w: ChainWeights,
    field_: ObjectField,
    start_root,
    start_pose,
    start_action,
    goal_root,
    goal_pose,
    goal_action: int,
    s: chain.Sampling,
    timer: _Timer,
    ablation: Ablation | Literal["single-stage"] | None = None,
    num_milestones: int | None = None,
):
    """One pass of milestones -> trajectory -> milestone poses -> motion for K samples.

    ``ablation`` swaps a stage for its stand-in (``hoigen.pipeline.ablations``), or all four for the
    ``single-stage`` baseline (``hoigen.pipeline.single_stage``).
    Returns per sample (roots (T, 4), poses (T, 264), states (T, 122)).
    """
    if ablation == "single-stage":
        args = (w, field_, start_root, start_pose, start_action, goal_root, goal_pose, goal_action, s)
        return timer("single_stage", single_stage_pass, *args, num_milestones=num_milestones)
    if ablation in ("astar", "no-milestones"):
        ms = timer(
            "milestones",
            path_milestones,
            field_ if ablation == "astar" else None,
            start_root,
            goal_root,
            start_action,
            goal_action,
        )
    else:
        ms = timer(
            "milestones",
            chain.milestone_stage,
            w,
            field_,
            start_root,
            start_pose,
            start_action,
            goal_root,
            goal_pose,
            goal_action,
            s,
            num_milestones=num_milestones,
        )
    if ablation == "no-trajectory-completion":
        tr = timer("trajectory", ablations.straight_trajectory, ms)
    else:
        tr = timer("trajectory", chain.trajectory_stage, w, field_, ms, s)
    if ablation == "no-milestone-poses":
        mp = timer("milestone_poses", ablations.endpoint_milestone_poses, tr, start_pose, goal_pose)
    else:
        mp = timer("milestone_poses", chain.milestone_pose_stage, w, field_, tr, start_pose, goal_pose, s)
    poses = timer("motion", chain.motion_stage, w, field_, tr, mp, start_pose, s)
    return [(tr.roots[i], poses[i], tr.states[i]) for i in range(len(poses))]


def _labels(states: np.ndarray) -> np.ndarray:
    return np.clip(states[:, chain.STYLE_PIVOT], 0, 1).argmax(1)


def to_sequence(
    w: ChainWeights,
    roots: np.ndarray,
    poses: np.ndarray,
    states: np.ndarray,
    phases: dict,
    foot_cleanup: bool = False,
) -> MotionSequence:
    """Features -> a rigid 22-joint MotionSequence (skeleton_fit; optionally planted feet locked)."""
    pos, rot, _ = unpack_pose(poses, roots)
    if foot_cleanup:
        pos = clean_feet(pos, np.clip(states[:, chain.CONTACTS], 0, 1))
    pos, rot = fit_skeleton(pos, rot, w.offsets)
    pos = lift_above_floor(pos)
    return MotionSequence(
        pos,
        rot,
        roots,
        _labels(states),
        np.clip(states[:, chain.CONTACTS], 0, 1),
        w.offsets.copy(),
        FPS,
        phases,
    )


def generate(req: Request, w: ChainWeights) -> Result:
    """Run the whole job; nothing is written (see ``write_result``)."""
    t_total = time.perf_counter()
    timer = _Timer()
    mesh_world = req.mesh.copy()
    mesh_world.apply_transform(req.placement)
    _validate_request(req, mesh_world)
    field_ = timer("sensing", ObjectField, mesh_world, req.placement)
    _validate_points(req, field_)
    torch.manual_seed(req.seed)
    gen = torch.Generator(device=w.device).manual_seed(req.seed)
    rng = np.random.default_rng(req.seed)
    s = chain.Sampling(
        steps=req.steps,
        generator=gen,
        bf16=use_bf16(req.precision, w.device),
        milestone_guidance=req.milestone_guidance,
    )
    k, action = req.samples, ACTION_INDEX[req.action]
    # 1. goals and goal poses
    if req.goal is not None:
        x, y, z, yaw = (float(v) for v in req.goal)
        fwd = np.array([np.sin(np.radians(yaw)), 0.0, np.cos(np.radians(yaw))])
        goals = [ChosenGoal(np.array([x, y, z]), fwd, "given")] * k
    else:
        goals = timer(
            "goal",
            choose_goals,
            w,
            mesh_world,
            field_,
            req.action,
            k,
            req.goal_source,
            rng,
            gen,
            req.mesh_path,
        )
    goal_root = np.stack([g.root for g in goals])  # (K, 4)
    if req.ablation == "no-goalpose":
        goal_pose = ablations.standing_goal_pose(w, goals)
    else:
        goal_pose, _ = timer(
            "goal_pose",
            chain.goal_pose_stage,
            w,
            field_,
            goal_root,
            np.array([g.position[1] for g in goals]),
            action,
            s,
        )
    # 2. approach and interaction
    start_root = np.repeat(root_from_xz_yaw_deg(req.start)[None], k, 0)
    start_pose = np.repeat((w.standing_pose if req.start_pose is None else req.start_pose)[None], k, 0)
    start_action = np.repeat(chain.one_hot(IDLE)[None], k, 0)
    approach = run_chain(
        w,
        field_,
        start_root,
        start_pose,
        start_action,
        goal_root,
        goal_pose,
        action,
        s,
        timer,
        req.ablation,
        None if req.milestones is None else req.milestones[0],
    )
    hold = int(round(req.hold_seconds * FPS))
    parts = [[(r, p, st)] for r, p, st in approach]
    for i, (r, p, st) in enumerate(approach):  # hold the last pose
        parts[i].append(
            (np.repeat(r[-1:], hold, 0), np.repeat(held_pose(p)[None], hold, 0), np.repeat(st[-1:], hold, 0))
        )
    # 3. leave to the end point
    if req.end is not None:
        end_root = np.repeat(root_from_xz_yaw_deg(req.end)[None], k, 0)
        seated_root = np.stack([r[-1] for r, _, _ in approach])
        seated_pose = np.stack([held_pose(p) for _, p, _ in approach])
        seated_action = np.stack([np.clip(st[-1, chain.STYLE_PIVOT], 0, 1) for _, _, st in approach])
        leave = run_chain(
            w,
            field_,
            seated_root,
            seated_pose,
            seated_action,
            end_root,
            chain.standing_goal_pose(w, k),
            IDLE,
            s,
            timer,
            req.ablation,
            None if req.milestones is None else req.milestones[1],
        )
        for i, (r, p, st) in enumerate(leave):
            parts[i].append((r[1:], p[1:], st[1:]))
    # 4. assemble
    sequences = []
    for i in range(k):
        roots = np.concatenate([x[0] for x in parts[i]])
        poses = np.concatenate([x[1] for x in parts[i]])
        states = np.concatenate([x[2] for x in parts[i]])
        a = len(parts[i][0][0])
        phases = {"approach": (0, a - 1), "interaction": (a - 1, a - 1 + hold)}
        if req.end is not None:
            phases["leave"] = (a - 1 + hold, len(roots) - 1)
        sequences.append(timer("skeleton", to_sequence, w, roots, poses, states, phases, req.foot_cleanup))
    timer.seconds["total"] = time.perf_counter() - t_total
    return Result(sequences, goals, mesh_world, {k_: round(v, 4) for k_, v in timer.seconds.items()})


def held_pose(poses: np.ndarray) -> np.ndarray:
    """The last pose with velocities zeroed (264,)."""
    p = poses[-1].copy().reshape(22, 12)
    p[:, 9:] = 0.0
    return p.reshape(264)
