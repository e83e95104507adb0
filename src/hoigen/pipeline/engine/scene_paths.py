"""Milestones and trajectories that keep the body clear of a scene's other objects and walls.

In a scene the chain's field is a ``SceneField`` with a ``FloorMap``. Each leg gets a planned path:
A* on the floor map grown by a body radius, around every object (the target too, up to the point
``APPROACH`` in front of its goal), pulled tight so that its straight pieces stay on free floor.
Then, as ``far_walk_milestones`` does for single objects, the far part of the leg is walked along
that path (milestones at every corner and about every ``SPEED`` * 2 s between), and only its last
part is sampled by the milestone DDPM: ``CANDIDATES`` draws per sample, the first whose milestones
are clear kept, the planned path's milestones where none is. The trajectory DDPM then completes
the segments; a segment whose roots come within ``CHECK_RADIUS`` of another object's footprint is
replaced by the straight line between its milestones (clear by construction).

Floor within ``EXEMPT`` of a seated start or of a sit / lie goal is where the body gets up or sits
down: no collision check there. Conventions: roots planar (x, z, fx, fz), +Y up, metres, 30 fps.
"""

from __future__ import annotations

import numpy as np

from hoigen.data import windows as W
from hoigen.data.clips import LIEDOWN, SIT, WALK
from hoigen.pipeline.engine import traj_ops
from hoigen.pipeline.engine.chain import (
    STYLE_PIVOT,
    Context,
    Leg,
    Milestones,
    Trajectory,
    milestone_stage,
    one_hot,
    recompute_states,
    trajectory_stage,
)
from hoigen.pipeline.engine.path_milestones import (
    NEAR_METRES,
    SPEED,
    astar,
    clean_labels,
    cut_before_end,
    milestones_along,
)
from hoigen.pipeline.engine.scene import APPROACH, BODY_RADIUS, approach_point

CANDIDATES = 4
CHECK_RADIUS = 0.25  # m: a root closer than this to another object's solid footprint collides
EXEMPT = 0.9  # m around a seated start and an interaction goal


def _action(action_weights_or_index) -> int:
    a = action_weights_or_index
    return int(a if np.isscalar(a) else np.argmax(a))


def interacting(action_weights_or_index) -> bool:
    return _action(action_weights_or_index) in (SIT, LIEDOWN)


def approach_or_front(floor, root: np.ndarray, action) -> np.ndarray:
    """The approach point of an interaction root; straight in front where none is clear (a start
    given on a blocked seat: the plan then starts from the nearest free floor)."""
    p = approach_point(floor, root, _action(action))
    return root[:2] + APPROACH * root[2:4] if p is None else p


def exempt_radius(floor, root: np.ndarray, action) -> float:
    """Radius (m) of the floor around an interaction root where the body gets on or off."""
    return max(EXEMPT, float(np.linalg.norm(approach_or_front(floor, root, action) - root[:2])) + 0.1)


def _visible(floor, blocked: np.ndarray, p: np.ndarray, q: np.ndarray) -> bool:
    n = max(2, int(np.ceil(np.linalg.norm(q - p) / (0.5 * floor.cell))) + 1)
    return not floor.hits(blocked, np.linspace(p, q, n)).any()


def pull_tight(floor, blocked: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """The polyline (P', 2) through the farthest visible point from each kept one (string pulling)."""
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not _visible(floor, blocked, pts[i], pts[j]):
            j -= 1
        out.append(pts[j])
        i = j
    return np.stack(out)


def _snap(free: np.ndarray, c: tuple[int, int]) -> tuple[int, int]:
    """The cell of ``free`` (F, 2) nearest to c."""
    return tuple(int(v) for v in free[np.argmin(np.sum((free - np.asarray(c)) ** 2, axis=1))])


def plan(floor, a: np.ndarray, b: np.ndarray, radius: float = BODY_RADIUS) -> np.ndarray:
    """A pulled-tight polyline (P, 2) from floor point a to b around every object grown by ``radius``.
    Ends on blocked cells go to the nearest free cell (a's in b's piece of free floor); straight
    where none is."""
    blocked, labels = floor.blocked(None, radius), floor.pieces(radius)
    cb = _snap(np.argwhere(labels > 0), floor.cell_of(b)) if blocked.any() else floor.cell_of(b)
    free = np.argwhere(labels == labels[cb])
    if len(free) == 0:
        return np.stack([a, b])
    route = astar(blocked, _snap(free, floor.cell_of(a)), cb)
    if route is None:
        return np.stack([a, b])
    pts = np.concatenate([a[None], floor.lo + floor.cell * np.asarray(route, float)[1:-1], b[None]])
    return pull_tight(floor, blocked, pts)


def leg_path(ctx: Context, start: np.ndarray, goal: np.ndarray, start_action, goal_action: int) -> np.ndarray:
    """The planned floor path (P, 2) of one sample's leg (see the module docstring)."""
    sf = ctx.field
    head = [start[:2]]
    if interacting(start_action):  # getting up: off the seat or the bed first
        head.append(approach_or_front(sf.floor, start, start_action))
    tail = [goal[:2]]
    if interacting(goal_action):
        tail.insert(0, approach_or_front(sf.floor, goal, goal_action))
    middle = plan(sf.floor, head[-1], tail[0])
    return np.concatenate([np.array(head[:-1]).reshape(-1, 2), middle, np.array(tail[1:]).reshape(-1, 2)])


def _checks(ctx: Context) -> tuple[np.ndarray, np.ndarray]:
    floor, t = ctx.field.floor, ctx.field.target
    return floor.blocked(t, CHECK_RADIUS), floor.blocked(only=t, radius=0.0)


def collides(
    ctx: Context, xz: np.ndarray, start: np.ndarray, goal: np.ndarray, start_action, goal_action
) -> bool:
    """Whether floor points (P, 2) of a leg touch another object (within CHECK_RADIUS) or cross the
    target's own footprint, outside the exempt floor around a seated start and an interaction goal."""
    others, target = _checks(ctx)
    floor = ctx.field.floor
    keep = np.ones(len(xz), bool)
    if interacting(start_action):
        keep &= np.linalg.norm(xz - start[:2], axis=1) > exempt_radius(floor, start, start_action)
    if interacting(goal_action):
        keep &= np.linalg.norm(xz - goal[:2], axis=1) > exempt_radius(floor, goal, goal_action)
    return bool(floor.hits(others, xz[keep]).any() or floor.hits(target, xz[keep]).any())


def _dense(roots: np.ndarray, step: float = 0.05) -> np.ndarray:
    """Floor points (P, 2) every ``step`` metres along the chords between roots (N, 4)."""
    pts = [roots[0, :2][None]]
    for a, b in zip(roots[:-1, :2], roots[1:, :2], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(np.linspace(a, b, n)[1:])
    return np.concatenate(pts)


def corner_points(poly: np.ndarray, spacing: float) -> np.ndarray:
    """Points (N, 2) along a polyline (P, 2): every vertex kept, each piece cut into pieces of about
    ``spacing`` metres (so that chords never cut a corner)."""
    out = [poly[0][None]]
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        n = max(1, int(round(np.linalg.norm(b - a) / spacing)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def walked(poly: np.ndarray, start: np.ndarray, end: np.ndarray, start_action, end_action: int):
    """Milestones and states along a pulled path, a milestone at every corner (``milestones_along``)."""
    pts = corner_points(poly, SPEED * W.MILESTONE_SPACING / W.FPS)
    if len(pts) > W.MAX_MILESTONES:  # a winding path: even spacing, corners may be cut
        return milestones_along(poly, start, end, start_action, end_action)
    return milestones_along(pts, start, end, start_action, end_action, resample=False)


def scene_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Milestones of a leg in a scene (see the module docstring)."""
    k, r = len(leg), CANDIDATES
    paths = [
        leg_path(ctx, leg.start_root[i], leg.goal_root[i], leg.start_action[i], leg.goal_action)
        for i in range(k)
    ]
    length = np.array([np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) for p in paths])
    seated_to_seat = np.array([interacting(a) for a in leg.start_action]) & interacting(leg.goal_action)
    near_m = np.where(seated_to_seat, np.minimum(NEAR_METRES, 0.5 * length), NEAR_METRES)
    start, start_action = leg.start_root.copy(), leg.start_action.copy()
    far: list = [None] * k
    rest: list = [p for p in paths]
    for i in np.flatnonzero(length > near_m):
        poly, start[i], rest[i] = cut_before_end(paths[i], near_m[i])
        start_action[i] = one_hot(WALK)
        far[i] = walked(poly, leg.start_root[i], start[i], leg.start_action[i], WALK)
    used = np.array([0 if f is None else len(f[0]) - 1 for f in far])
    rep = lambda x: np.repeat(x, r, axis=0)  # noqa: E731  (K, ...) -> (K R, ...) sample-major
    near = milestone_stage(
        ctx,
        Leg(rep(start), rep(leg.start_pose), rep(start_action), rep(leg.goal_root), rep(leg.goal_pose),
            leg.goal_action, leg.num_milestones, rep(W.MAX_MILESTONES - used)),
    )  # fmt: skip
    roots, states = [], []
    for i in range(k):
        pick = None
        for c in range(i * r, (i + 1) * r):
            xz = _dense(near.roots[c])
            if not collides(
                ctx, xz, leg.start_root[i], leg.goal_root[i], leg.start_action[i], leg.goal_action
            ):
                pick = (near.roots[c], near.states[c])
                break
        if pick is None:  # no clear draw: the planned path's own milestones, ending in a sampled goal
            # state (its contacts and action windows say how to sit or lie down; a walked one does not)
            roots_i, states_i = walked(rest[i], start[i], leg.goal_root[i], start_action[i], leg.goal_action)
            states_i[-1] = near.states[i * r][-1]
            pick = (roots_i, states_i)
        if far[i] is None:
            roots.append(pick[0])
            states.append(pick[1])
        else:  # the walked part's last milestone is the near part's first
            roots.append(np.concatenate([far[i][0][:-1], pick[0]]))
            states.append(np.concatenate([far[i][1][:-1], pick[1]]))
    return clean_labels(Milestones(roots, states), leg)


def paced_scene_milestones(ctx: Context, leg: Leg) -> Milestones:
    """``scene_milestones`` with the walk kept at one pace and round the target (``even_pace``)."""
    from hoigen.pipeline.engine.path_milestones import even_pace

    return even_pace(ctx, scene_milestones(ctx, leg), leg)


def scene_trajectory(ctx: Context, ms: Milestones) -> Trajectory:
    """The trajectory DDPM's completion, colliding segments replaced by straight lines."""
    tr = trajectory_stage(ctx, ms)
    roots, states = [], []
    for full, st, m in zip(tr.roots, tr.states, ms.roots, strict=True):
        start_action, goal_action = st[0, STYLE_PIVOT], int(np.argmax(st[-1, STYLE_PIVOT]))
        out = full.copy()
        for j in range(len(m) - 1):
            f = slice(j * W.MILESTONE_SPACING, (j + 1) * W.MILESTONE_SPACING + 1)
            if collides(ctx, full[f, :2], m[0], m[-1], start_action, goal_action):
                out[f] = traj_ops.straight_segment(m[j], m[j + 1], W.TRAJ_WINDOW)
        if not np.array_equal(out, full):  # re-smoothed across the replaced segments' joins
            out = traj_ops.smooth_trajectory(out)
            st = recompute_states(out, st)
        roots.append(out)
        states.append(st)
    return Trajectory(roots, states)
