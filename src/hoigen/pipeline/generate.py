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

from hoigen.data.clips import IDLE, LIEDOWN, SIT
from hoigen.data.sequence import MotionSequence
from hoigen.data.windows import MAX_MILESTONES, MILESTONE_SPACING
from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.pipeline import chain
from hoigen.pipeline.ablations import CHAINS
from hoigen.pipeline.foot_cleanup import clean_feet
from hoigen.pipeline.goal import GOAL_SOURCES, ChosenGoal, GoalSource, choose_goals
from hoigen.pipeline.skeleton_fit import fit_skeleton, lift_above_floor, unpack_pose
from hoigen.pipeline.weights import ChainWeights

ACTION_INDEX = {"sit": SIT, "lie": LIEDOWN}
FPS = 30.0
MAX_SAMPLES = 1000
# the longest leg the milestone stage can make is 18 segments of 60 frames (36 s); 30 m is what a
# person covers in that time at a steady 0.85 m/s, so farther starts and ends are refused up front
MAX_WALK_METRES = 30.0
assert (MAX_MILESTONES - 1) * MILESTONE_SPACING / FPS == 36.0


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
    goal_source: GoalSource = "auto"
    goal: tuple[float, float, float, float] | None = None  # explicit pelvis goal (x, y, z, yaw), world
    hold_seconds: float = 3.0
    method: str = "hoigen"  # a chain of hoigen.pipeline.ablations.CHAINS (the evaluation's baselines)
    milestones: tuple[int, int] | None = None  # force N for the approach and the leave (benchmarks)
    foot_cleanup: bool = False  # lock planted feet (hoigen.pipeline.foot_cleanup)
    sampling: SamplingOptions = field(default_factory=SamplingOptions)
    mesh_path: str | None = None  # for error messages


@dataclass
class Result:
    sequences: list[MotionSequence]
    goals: list[ChosenGoal]
    mesh_world: object
    seconds: dict[str, float] = field(default_factory=dict)


def root_from_xz_yaw_deg(xzy) -> np.ndarray:
    x, z, yaw = (float(v) for v in xzy)
    return planar.root_from_xz_yaw(x, z, np.radians(yaw))


def check_choices(action: str, goal_source: str) -> None:
    if action not in ACTION_INDEX:
        raise HoigenError(f"unknown action {action!r}: choose sit or lie")
    if goal_source not in GOAL_SOURCES:
        raise HoigenError(f"unknown goal source {goal_source!r}: choose {', '.join(GOAL_SOURCES)}")


def check_request(req: Request) -> object:
    """The checks that need neither weights nor the object's field; returns the placed mesh."""
    check_choices(req.action, req.goal_source)
    if not 1 <= req.samples <= MAX_SAMPLES:
        raise HoigenError(f"samples must be between 1 and {MAX_SAMPLES}, got {req.samples}")
    if req.method not in CHAINS:
        raise HoigenError(f"unknown method {req.method!r}; choose from {', '.join(CHAINS)}")
    if not 0.0 <= req.hold_seconds <= 60.0:
        raise HoigenError(f"the hold must be 0-60 s, got {req.hold_seconds}")
    mesh_world = req.mesh.copy()
    mesh_world.apply_transform(req.placement)
    bounds = np.asarray(mesh_world.bounds)  # (2, 3)
    size = bounds[1] - bounds[0]
    if not 0.2 <= float(np.linalg.norm(size)) <= 12.0:
        raise HoigenError(
            f"object is {size.round(2).tolist()} m: absurdly {'small' if size.max() < 1 else 'large'}"
            " (wrong units or scale?)",
            req.mesh_path,
        )
    centre = 0.5 * (bounds[0] + bounds[1])[[0, 2]]
    for name, xzy in (("start", req.start), ("end", req.end)):
        if xzy is not None and np.linalg.norm(np.asarray(xzy[:2], float) - centre) > MAX_WALK_METRES:
            raise HoigenError(
                f"the {name} point ({xzy[0]:.2f}, {xzy[1]:.2f}) is "
                f"{np.linalg.norm(np.asarray(xzy[:2], float) - centre):.1f} m from the object; the longest "
                f"walk the model makes is {MAX_WALK_METRES:.0f} m (36 s)"
            )
    return mesh_world


@dataclass
class Prepared:
    """What ``prepare`` leaves for ``generate``: the placed mesh, its object field, the seconds taken."""

    mesh_world: object
    field: ObjectField
    seconds: float


def prepare(req: Request) -> Prepared:
    """Every check that needs no weights, cheapest first, so that they run before loading them;
    builds the object's field (the sensing), which ``generate`` then uses."""
    t0 = time.perf_counter()
    mesh_world = check_request(req)
    field_ = ObjectField(mesh_world, req.placement)
    for name, xzy in (("start", req.start), ("end", req.end)):
        if xzy is None:
            continue
        x, z = float(xzy[0]), float(xzy[1])
        column = np.stack([np.full(12, x), np.linspace(0.1, 1.7, 12), np.full(12, z)], axis=1)
        if field_.distance(column).min() < 0.15:
            raise HoigenError(f"the {name} point ({x:.2f}, {z:.2f}) is inside or against the object")
    return Prepared(mesh_world, field_, time.perf_counter() - t0)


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


def generate(req: Request, w: ChainWeights, prepared: Prepared | None = None) -> Result:
    """Run the whole job; nothing is written (see ``write_result``).

    ``prepared``: the result of ``prepare(req)`` where the caller ran it already.
    """
    t_total = time.perf_counter()
    timer = chain.StageTimer()
    given = prepared is not None  # then its seconds were spent before this call
    prepared = prepared or prepare(req)
    mesh_world, field_ = prepared.mesh_world, prepared.field
    timer.seconds["sensing"] = prepared.seconds
    ctx = chain.Context(w, field_, chain.Sampling.start(req.sampling, w.device))
    rng = np.random.default_rng(req.sampling.seed)
    method = CHAINS[req.method]
    k, action = req.samples, ACTION_INDEX[req.action]
    n_approach, n_leave = req.milestones or (None, None)
    # 1. goals and goal poses
    if req.goal is not None:
        x, y, z, yaw = (float(v) for v in req.goal)
        fwd = np.array([np.sin(np.radians(yaw)), 0.0, np.cos(np.radians(yaw))])
        goals = [ChosenGoal(np.array([x, y, z]), fwd, "given")] * k
    else:
        with timer("goal"):
            goals = choose_goals(
                w,
                mesh_world,
                field_,
                req.action,
                k,
                req.goal_source,
                rng,
                ctx.sampling.generator,
                req.mesh_path,
            )
    goal_root = np.stack([g.root for g in goals])  # (K, 4)
    with timer("goal_pose"):
        goal_pose = method.goal_pose(ctx, goal_root, np.array([g.position[1] for g in goals]), action)
    # 2. approach and interaction
    start_pose = (
        chain.standing_pose(w, k) if req.start_pose is None else np.repeat(req.start_pose[None], k, 0)
    )
    approach_leg = chain.Leg(
        start_root=np.repeat(root_from_xz_yaw_deg(req.start)[None], k, 0),
        start_pose=start_pose,
        start_action=np.repeat(chain.one_hot(IDLE)[None], k, 0),
        goal_root=goal_root,
        goal_pose=goal_pose,
        goal_action=action,
        num_milestones=n_approach,
    )
    approach = chain.run_leg(method, ctx, approach_leg, timer)
    hold = int(round(req.hold_seconds * FPS))
    parts = [[(r, p, st)] for r, p, st in approach]
    for i, (r, p, st) in enumerate(approach):  # hold the last pose
        parts[i].append(
            (np.repeat(r[-1:], hold, 0), np.repeat(held_pose(p)[None], hold, 0), np.repeat(st[-1:], hold, 0))
        )
    # 3. leave to the end point
    if req.end is not None:
        leave_leg = chain.Leg(
            start_root=np.stack([r[-1] for r, _, _ in approach]),
            start_pose=np.stack([held_pose(p) for _, p, _ in approach]),
            start_action=np.stack([np.clip(st[-1, chain.STYLE_PIVOT], 0, 1) for _, _, st in approach]),
            goal_root=np.repeat(root_from_xz_yaw_deg(req.end)[None], k, 0),
            goal_pose=chain.standing_pose(w, k),
            goal_action=IDLE,
            num_milestones=n_leave,
        )
        for i, (r, p, st) in enumerate(chain.run_leg(method, ctx, leave_leg, timer)):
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
        with timer("skeleton"):
            sequences.append(to_sequence(w, roots, poses, states, phases, req.foot_cleanup))
    timer.seconds["total"] = time.perf_counter() - t_total + (prepared.seconds if given else 0.0)
    return Result(sequences, goals, mesh_world, {k_: round(v, 4) for k_, v in timer.seconds.items()})


def held_pose(poses: np.ndarray) -> np.ndarray:
    """The last pose with velocities zeroed (264,)."""
    p = poses[-1].copy().reshape(22, 12)
    p[:, 9:] = 0.0
    return p.reshape(264)
