"""Step 1 of the chain: where the pelvis goes on the object (method_spec.md 1.11, 2.9 step 1).

Two sources: the learned GoalNet (a cVAE over the object grid in the object-centre frame) and the
geometric goal finder (``hoigen.geometry.goal_finder``). ``"auto"`` uses the finder, which measured
better on held-out furniture (top-1 9.5 vs 10.1 cm, heading 0 vs 7.9 degrees, recall@8 0.91 vs 0.72,
``scripts/eval_goalnet.py``), and falls back to plausible GoalNet samples (a pelvis 0.25-1.0 m above
the floor, outside the object, with a surface within 0.3 m below) where the finder finds no surface
to sit on. Lying always uses the finder (GoalNet has no action input; six lie objects exist).
Conventions: right-handed, +Y up, metres; a goal root is the planar (x, z, fx, fz) below the pelvis.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import torch

from hoigen.errors import HoigenError
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.sensors import object_centre_to_world, object_grid_local
from hoigen.models.weights import ChainWeights

GoalSource = Literal["auto", "goalnet", "geometric"]
GOAL_SOURCES = ("auto", "goalnet", "geometric")


FLAT_AXIS = 0.3  # m: a goal pose's pelvis-to-head line on the floor, at least, to count as lying
# the finder's alternatives scoring below this fraction of its best are not offered: a chair's
# sideways seats (no backrest behind, score ~1.0 against ~2.0 facing forward) went to 2 of 3 samples
SCORE_RATIO = 0.75


@dataclass
class ChosenGoal:
    position: np.ndarray  # (3,) world pelvis position
    forward: np.ndarray  # (3,) unit horizontal facing direction
    source: str  # "goalnet", "geometric" or "given"
    score: float = 1.0  # the geometric finder's score (higher is better)

    @property
    def root(self) -> np.ndarray:
        """(4,) the goal root on the floor."""
        return np.array([self.position[0], self.position[2], self.forward[0], self.forward[2]])


def plausible(field: ObjectField, position: np.ndarray) -> bool:
    """A pelvis 0.25-1.0 m high, not inside the object, with a supporting surface within 0.3 m below."""
    if not 0.25 <= position[1] <= 1.0 or field.inside(position[None])[0]:
        return False
    below = position[None] - np.linspace(0.0, 0.3, 16)[:, None] * np.array([0.0, 1.0, 0.0])
    return bool(field.distance(below).min() < 0.03)


def goalnet_goals(
    w: ChainWeights, field: ObjectField, n: int, generator: torch.Generator | None
) -> list[ChosenGoal]:
    """n GoalNet samples in world coordinates (not filtered)."""
    from hoigen.models.goalnet import goal_to_position_forward

    stage = w["goalnet"]
    grid = stage.stats["goal_grid"].z(object_grid_local(field))[None]
    with torch.inference_mode():
        g = stage.model.sample(
            torch.as_tensor(grid, dtype=torch.float32, device=w.device), generator=generator, n=n
        )
    goals = stage.stats["goal"].unz(g[0].cpu().numpy().astype(np.float64))  # (n, 6) object-centre frame
    pos, fwd = goal_to_position_forward(goals)
    m = object_centre_to_world(field)
    pos_w = np.asarray(pos) @ m[:3, :3].T + m[:3, 3]
    fwd_w = np.asarray(fwd) @ m[:3, :3].T
    fwd_w[:, 1] = 0.0
    fwd_w /= np.maximum(np.linalg.norm(fwd_w, axis=1, keepdims=True), 1e-9)
    return [ChosenGoal(p, f, "goalnet") for p, f in zip(pos_w, fwd_w, strict=True)]


def _looks_z_up(mesh_world, action: str) -> bool:
    """Whether the finder finds a place to ``action`` on the mesh turned from Z-up to Y-up (only
    asked once it found none as given)."""
    from hoigen.geometry.goal_finder import find_goals
    from hoigen.io.mesh import UP_AXES

    turned = mesh_world.copy()
    turned.apply_transform(UP_AXES["z"])
    turned.apply_translation([0.0, -turned.bounds[0][1], 0.0])  # back on the floor
    try:
        return bool(find_goals(turned, action))
    except HoigenError:
        return False


def geometric_goals(
    mesh_world, field: ObjectField, action: str, mesh_path=None, admissible=None
) -> list[ChosenGoal]:
    """Goals of the geometric finder, best first (raises HoigenError when there is no surface, or
    none that ``admissible`` accepts)."""
    from hoigen.geometry.goal_finder import find_goals

    try:
        found = find_goals(mesh_world, action, field=field, mesh_path=mesh_path)
        if not found:
            raise HoigenError(f"the object has no surface to {action} on", mesh_path)
    except HoigenError as e:
        if not _looks_z_up(mesh_world, action):
            raise
        raise HoigenError(f"{e}; the mesh looks Z-up: pass --up-axis z") from None
    goals = [
        ChosenGoal(np.asarray(g.position, float), np.asarray(g.forward, float), "geometric", float(g.score))
        for g in found
    ]
    if admissible is not None:
        goals = [g for g in goals if admissible(g)]
        if not goals:
            raise HoigenError(
                f"no place to {action} on the object can be reached: other objects or walls block all "
                f"{len(found)} of them",
                mesh_path,
            )
    best = goals[0].score  # best first
    return [g for g in goals if g.score >= SCORE_RATIO * best] if best > 0 else goals[:1]


def choose_goals(
    w: ChainWeights,
    mesh_world,
    field: ObjectField,
    action: str,
    k: int,
    source: GoalSource,
    rng: np.random.Generator,
    generator: torch.Generator | None,
    mesh_path=None,
    admissible=None,
) -> list[ChosenGoal]:
    """One goal per sample (K). Several seats of one object are spread over the samples;
    ``admissible`` (goal -> bool) keeps out seats that cannot be used (in a scene: blocked).

    ``auto``: the geometric finder (it measured better on the held-out furniture:
    ``scripts/eval_goalnet.py``), GoalNet only where the finder finds no surface and GoalNet is in
    the weights (sitting); ``goalnet`` / ``geometric``: that source alone.
    """
    if source == "goalnet" and not w.has("goalnet"):
        raise HoigenError("the weights have no goalnet stage (use --goal-source geometric)", w.folder)
    if source == "goalnet":
        return _goalnet_choice(w, field, k, generator, strict=True, admissible=admissible)
    try:
        geo = geometric_goals(mesh_world, field, action, mesh_path, admissible)
    except HoigenError:
        if source == "auto" and action == "sit" and w.has("goalnet"):
            chosen = _goalnet_choice(w, field, k, generator, strict=False, admissible=admissible)
            if chosen:
                return chosen
        raise
    picks = rng.choice(len(geo), size=k, replace=len(geo) < k, p=_weights(geo))
    return [geo[i] for i in picks]


def _goalnet_choice(w, field, k, generator, strict: bool, admissible=None) -> list[ChosenGoal]:
    """k plausible GoalNet goals (``strict``: fill up with implausible ones rather than fail)."""
    ok = (lambda g: True) if admissible is None else admissible
    drawn = goalnet_goals(w, field, 8 * k, generator)
    chosen = [g for g in drawn if plausible(field, g.position) and ok(g)][:k]
    if strict and len(chosen) < k:
        chosen += goalnet_goals(w, field, k - len(chosen), generator)
    if chosen and len(chosen) < k:
        chosen = [chosen[i % len(chosen)] for i in range(k)]
    return chosen


def align_lying(goals: list[ChosenGoal], poses: np.ndarray) -> list[ChosenGoal]:
    """Lie goals whose root heading turns each goal pose (K, 264, in its root frame) so that its
    body lies along the goal's forward (the lying surface's length, head end behind the forward).

    Why: the SAMP clips' lying roots face along the body in six clips and 40-80 degrees across it in
    five (their body along the bed either way), so the goal-pose network lies along or across its
    root heading; with the heading along the bed, 9 of 12 samples on a double bed lay across it.
    The pelvis stays; a pose whose pelvis-to-head line is under ``FLAT_AXIS`` m long on the floor
    (not lying flat) keeps its goal."""
    from hoigen.data.skeleton import HEAD, PELVIS

    out = []
    for g, pose in zip(goals, poses, strict=True):
        p = pose.reshape(22, 12)
        vx, _, vz = p[HEAD, :3] - p[PELVIS, :3]  # the body axis in the root frame (+Z forward)
        if np.hypot(vx, vz) < FLAT_AXIS:
            out.append(g)
            continue
        head = -g.forward  # the head end: the forward runs from the head to the feet
        yaw = np.arctan2(head[0], head[2]) - np.arctan2(vx, vz)  # root yaw that turns the axis there
        out.append(replace(g, forward=np.array([np.sin(yaw), 0.0, np.cos(yaw)])))
    return out


def _weights(goals: list[ChosenGoal]) -> np.ndarray:
    """The finder's goals in proportion to their scores (all within ``SCORE_RATIO`` of the best)."""
    p = np.maximum(np.array([g.score for g in goals]), 1e-6)
    return p / p.sum()
