"""Milestones placed along a planned path instead of sampled: the ``astar`` baseline (the paper's
Table 6) and the ``no-milestones`` ablation (a straight line).

The path runs from the start to an approach point 0.6 m in front of the goal (the goal itself lies on
the object), then to the goal. ``astar`` plans it on a 5 cm floor occupancy map of the object (solid
between 5 cm and 1.6 m above the floor, grown by a 0.4 m body radius), 8-connected, Euclidean
heuristic; the straight line ignores the object. Milestones are spaced by the distance walked in 60
frames at ``SPEED`` (0.9 m/s, under the SAMP clips' fastest 0.99 m/s); headings follow the path, the
last milestone is the goal. Their states carry Walk weights (the goal action at the last) and no
contacts, with windows recomputed from the milestone track.

``far_walk_milestones`` is our chain's milestone stage: the training windows hold approaches of up to
about 4 m, and beyond that the milestone DDPM crams the walk into a few segments (2 m/s and more in
1-s stretches, benchmarks/walking_speed.py). So with ``walk_speeds`` set, a leg longer than
``NEAR_METRES`` walks its far part along the planned path at ``SPEED`` and only its last
``NEAR_METRES`` are sampled. Conventions: roots planar (x, z, fx, fz), +Y up, metres.
"""

from __future__ import annotations

import heapq

import numpy as np

from hoigen.data import features as F
from hoigen.data import windows as W
from hoigen.data.clips import IDLE, SIT, WALK
from hoigen.geometry.object_field import ObjectField
from hoigen.pipeline.body.foot_cleanup import contact_runs
from hoigen.pipeline.engine import traj_ops
from hoigen.pipeline.engine.chain import (
    STYLE_ALL,
    STYLE_PIVOT,
    Context,
    Leg,
    Milestones,
    milestone_stage,
    one_hot,
    recompute_states,
)

CELL = 0.05
# m: a walk's root keeps this far from every object. The legs swing 0.3-0.4 m ahead of the root, and
# the milestones' chords cut the route's corners: at 0.3 the walk grazed the target (a knee or foot
# 5-9 cm in for 1-10 frames) on 10 % of the unseen-furniture samples, at 0.4 on 7.6 %
BODY_RADIUS = 0.4
# ... and a sampled walk passing the target nearer than GRAZE (away from its ends, where it stands up
# or sits down) is routed too: an arm swings 0.3 m beside the root, and walking past an L-sofa's
# chaise 0.2-0.3 m off it put a wrist 5-9 cm into it
GRAZE, END_SLACK = 0.3, 0.5
APPROACH = 0.6
SPEED = 0.9  # m/s: the SAMP clips' root peaks at 0.80 m/s (median) to 0.99 (their fastest)
NEAR_METRES = 3.5  # the last part of a leg that the milestone DDPM samples (its data: <= ~4 m)
WALK_CLEARANCE = 0.2  # m between a walking milestone's root and any object's solid footprint
EDGE_INSET = 0.15  # m: a person sitting on a bed's edge has the pelvis this far in from it
# a walk's 2-s segment shorter than PARKED between moving ones is a stop, longer than RUSHED a rush
# (1.1 m/s; the SAMP clips' approaches: 0.14-0.60 m/s on average); only such walks are re-paced
PARKED, RUSHED = 0.15, 2.2
# m: the SAMP sit clips' step from their last walking milestone into the first seated one (every
# 60-frame milestone phase): median 0.44, at most 1.25. A longer one walks on while sitting down
SIT_STEP = 1.25
# m a re-paced walk's 60-frame segment covers at least (0.3 m/s; the SAMP clips' slowest walk: 0.35
# m/s on average): one with more milestones than that needs walks on with fewer (the leave from a
# bed walked 2.2 m in 12 s, standing still 1 s of it labelled Walk). Only re-paced walks: applied to
# every sampled walk, the held-out leave's FD rose 11.40 -> 12.51 (with this, 12.02)
SLOWEST = 0.6


def occupancy_map(field: ObjectField, lo: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(nx, nz) bool: floor cells blocked by the object (solid within the body radius, 5 cm-1.6 m high)."""
    from scipy.ndimage import binary_dilation

    xs = lo[0] + CELL * np.arange(shape[0])
    zs = lo[1] + CELL * np.arange(shape[1])
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    blocked = np.zeros(shape, bool)
    for h in np.linspace(0.05, 1.6, 8):
        pts = np.stack([gx, np.full_like(gx, h), gz], axis=-1)
        blocked |= field.inside(pts) | (field.distance(pts) < CELL)
    r = int(np.ceil(BODY_RADIUS / CELL))
    disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r
    return binary_dilation(blocked, disk)


def astar(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> list[tuple[int, int]] | None:
    """8-connected A* on a bool grid; None when b cannot be reached."""
    moves = [(dx, dz, np.hypot(dx, dz)) for dx in (-1, 0, 1) for dz in (-1, 0, 1) if dx or dz]
    best = {a: 0.0}
    came: dict = {}
    heap = [(np.hypot(a[0] - b[0], a[1] - b[1]), 0.0, a)]
    while heap:
        _, g, c = heapq.heappop(heap)
        if c == b:
            path = [c]
            while c in came:
                c = came[c]
                path.append(c)
            return path[::-1]
        if g > best.get(c, np.inf):
            continue
        for dx, dz, cost in moves:
            n = (c[0] + dx, c[1] + dz)
            if not (0 <= n[0] < blocked.shape[0] and 0 <= n[1] < blocked.shape[1]) or blocked[n]:
                continue
            ng = g + cost
            if ng < best.get(n, np.inf):
                best[n], came[n] = ng, c
                heapq.heappush(heap, (ng + np.hypot(n[0] - b[0], n[1] - b[1]), ng, n))
    return None


def _free_nearest(blocked: np.ndarray, c) -> tuple[int, int]:
    """The free cell of ``blocked`` (nx, nz) nearest to cell coordinates ``c`` (2,), whole or not."""
    free = np.argwhere(~blocked)
    return tuple(free[np.argmin(np.sum((free - np.asarray(c)) ** 2, axis=1))])


def plan_path(field: ObjectField | None, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Polyline (P, 2) of floor points from start (4,) to goal (4,) roots; straight when field is None."""
    approach = goal[:2] + APPROACH * goal[2:4]
    if field is None:
        return np.stack([start[:2], approach, goal[:2]])
    pts = np.stack([start[:2], approach, goal[:2]])
    lo = pts.min(0) - 3.0
    hi = pts.max(0) + 3.0
    shape = tuple(np.ceil((hi - lo) / CELL).astype(int) + 1)
    blocked = occupancy_map(field, lo, shape)
    cell = lambda p: tuple(np.clip(np.round((p - lo) / CELL).astype(int), 0, np.array(shape) - 1))  # noqa: E731
    a, b = cell(start[:2]), cell(approach)
    a = a if not blocked[a] else _free_nearest(blocked, a)
    b = b if not blocked[b] else _free_nearest(blocked, b)
    route = astar(blocked, a, b)
    if route is None:
        return np.stack([start[:2], approach, goal[:2]])
    poly = lo + CELL * np.asarray(route, float)
    return np.concatenate([start[None, :2], poly[1:-1], approach[None], goal[None, :2]])


def _arc_lengths(poly: np.ndarray) -> np.ndarray:
    """(P,) the distance along a polyline (P, 2) to each of its points."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])


def _points_at(poly: np.ndarray, s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(Q, 2) the points at distances q (Q,) along a polyline (P, 2) whose arc lengths are s (P,)."""
    return np.stack([np.interp(q, s, poly[:, 0]), np.interp(q, s, poly[:, 1])], axis=1)


def _resample(poly: np.ndarray, spacing: float, most: int = W.MAX_MILESTONES) -> np.ndarray:
    """Points every ``spacing`` metres along a polyline (at most ``most``), the last point included
    (N, 2)."""
    s = _arc_lengths(poly)
    n = min(max(2, int(np.ceil(s[-1] / spacing)) + 1), most)
    return _points_at(poly, s, np.linspace(0.0, s[-1], n))


def milestones_along(
    poly: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    start_action: np.ndarray,
    end_action: int,
    resample: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Milestones (N, 4) and their states (N, 122) every 60 frames at ``SPEED`` along a polyline (P, 2)
    from the root ``start`` (4,) to the root ``end`` (4,); ``resample`` False: at the polyline's own
    points."""
    pts = _resample(poly, SPEED * W.MILESTONE_SPACING / W.FPS) if resample else poly
    heading = np.diff(pts, axis=0)
    heading = np.concatenate([heading, heading[-1:]])
    heading /= np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-9)
    r = np.concatenate([pts, heading], axis=1)
    r[0], r[-1] = start, end
    actions = np.repeat(one_hot(WALK)[None], len(r), 0)
    actions[0], actions[-1] = start_action, one_hot(end_action)
    # states from a dense 30 fps track (straight segments) so that their +-1 s windows are right
    dense = np.concatenate(
        [
            traj_ops.straight_segment(r[j], r[j + 1], W.TRAJ_WINDOW)[(1 if j else 0) :]
            for j in range(len(r) - 1)
        ]
    )
    st = np.zeros((len(dense), 122))
    idx = np.arange(len(dense)) // W.MILESTONE_SPACING
    st[:, STYLE_PIVOT] = np.where(
        (np.arange(len(dense)) % W.MILESTONE_SPACING == 0)[:, None],
        actions[np.minimum(idx, len(r) - 1)],
        one_hot(WALK)[None],
    )
    st[-1, STYLE_PIVOT] = actions[-1]
    return r, recompute_states(dense, st)[:: W.MILESTONE_SPACING]


def path_milestones(
    field: ObjectField | None,
    start_root: np.ndarray,
    goal_root: np.ndarray,
    start_action: np.ndarray,
    goal_action: int,
) -> Milestones:
    """Milestones of K samples along planned paths (``field`` None: straight lines)."""
    roots, states = [], []
    for s, g, a in zip(start_root, goal_root, start_action, strict=True):
        r, st = milestones_along(plan_path(field, s, g), s, g, a, goal_action)
        roots.append(r)
        states.append(st)
    return Milestones(roots, states)


def cut_before_end(poly: np.ndarray, metres: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A polyline (P, 2) cut ``metres`` of path before its end: the part up to the cut (P1, 2), the
    root (4,) there facing along the path, and the rest from the cut on (P2, 2)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = max(s[-1] - metres, 0.0)
    j = min(int(np.searchsorted(s, at, side="right")) - 1, len(seg) - 1)
    u = (at - s[j]) / max(seg[j], 1e-9)
    point = poly[j] + u * (poly[j + 1] - poly[j])
    heading = (poly[j + 1] - poly[j]) / max(seg[j], 1e-9)
    walked, rest = np.concatenate([poly[: j + 1], point[None]]), np.concatenate([point[None], poly[j + 1 :]])
    return walked, np.concatenate([point, heading]), rest


def far_walk_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Milestones of a leg: its far part walked along the planned path, its last ``NEAR_METRES``
    sampled by the milestone DDPM (see the module docstring); legs no longer than that, with no
    ``walk_speeds`` or with a forced number of milestones, sampled whole."""
    d = np.linalg.norm(leg.goal_root[:, :2] - leg.start_root[:, :2], axis=1)  # (K,)
    far = d > NEAR_METRES
    if ctx.sampling.options.walk_speeds is None or not far.any() or leg.num_milestones is not None:
        return milestone_stage(ctx, leg)  # a forced N is the whole leg's (the bench's fixed lengths)
    k = len(leg)
    waypoint, start_action = leg.start_root.copy(), leg.start_action.copy()
    walked: list[tuple[np.ndarray, np.ndarray] | None] = [None] * k  # far milestones, states
    for i in np.flatnonzero(far):
        path = plan_path(ctx.field, leg.start_root[i], leg.goal_root[i])
        poly, waypoint[i], _ = cut_before_end(path, NEAR_METRES)
        start_action[i] = one_hot(WALK)
        walked[i] = milestones_along(poly, leg.start_root[i], waypoint[i], leg.start_action[i], WALK)
    used = np.array([0 if m is None else len(m[0]) - 1 for m in walked])  # far segments
    near = milestone_stage(
        ctx,
        Leg(waypoint, leg.start_pose, start_action, leg.goal_root, leg.goal_pose, leg.goal_action,
            max_milestones=W.MAX_MILESTONES - used),
    )  # fmt: skip
    roots, states = [], []
    for i in range(k):
        if walked[i] is None:
            roots.append(near.roots[i])
            states.append(near.states[i])
        else:  # the walked part's last milestone is the near part's first
            roots.append(np.concatenate([walked[i][0][:-1], near.roots[i]]))
            states.append(np.concatenate([walked[i][1][:-1], near.states[i]]))
    return Milestones(roots, states)


def clean_labels(ms: Milestones, leg: Leg) -> Milestones:
    """Milestones with stray interaction labels walked: an interior milestone labelled Sit or Lie
    that is neither in the start's run of its action nor in the goal's (a Sit in the middle of a
    leave, which the motion stage then sits down for) takes the Walk label. Held-out: FD 37.82 ->
    36.56, the leave's 22.50 -> 19.27 (docs/eval/motion_quality.md section 11)."""
    from hoigen.data.clips import LIEDOWN, SIT

    states = []
    for i, st in enumerate(ms.states):
        st = st.copy()
        label = st[:, STYLE_PIVOT].argmax(1)  # (N,)
        n, start_action = len(label), int(np.argmax(leg.start_action[i]))
        runs = np.zeros(n, bool)  # the start's and the goal's runs of their own actions
        j = 0
        while j < n and label[j] == start_action:
            runs[j], j = True, j + 1
        j = n - 1
        while j >= 0 and label[j] == leg.goal_action:
            runs[j], j = True, j - 1
        stray = ~runs & np.isin(label, (SIT, LIEDOWN))
        stray[[0, -1]] = False
        st[stray, STYLE_PIVOT] = one_hot(WALK)
        states.append(st)
    return Milestones(ms.roots, states)


def walk_off_object(ctx: Context, ms: Milestones) -> Milestones:
    """Milestones whose interior walking ones (labelled Idle or Walk) stand beside the target object,
    not over it: each whose root is over the object's solid footprint moves to the nearest floor cell
    ``WALK_CLEARANCE`` clear of every object (the context's ``SceneField`` floor map). The sampled
    leave from a bed stood up on the mattress and walked across it (held-out lie clip: 5.4 s per
    sample over the bed, the clip 0.4; docs/eval/motion_quality.md section 17). Without a floor map
    (a bare ``ObjectField``) the milestones are returned as they are."""
    floor = getattr(ctx.field, "floor", None)
    if floor is None:
        return ms
    over = floor.blocked(radius=0.0, only=ctx.field.target)
    crowded = floor.blocked(radius=WALK_CLEARANCE)  # closer than that to some object
    if crowded.all():
        return ms
    roots = []
    for r, st in zip(ms.roots, ms.states, strict=True):
        r = r.copy()
        walking = np.isin(st[:, STYLE_PIVOT].argmax(1), (IDLE, WALK))
        walking[[0, -1]] = False  # the leg's own ends stay
        for j in np.flatnonzero(walking & floor.hits(over, r[:, :2])):
            cell = _free_nearest(crowded, (r[j, :2] - floor.lo) / floor.cell)
            r[j, :2] = floor.lo + floor.cell * np.asarray(cell)
        roots.append(r)
    return Milestones(roots, ms.states)


def sit_up_on_the_edge(ctx: Context, ms: Milestones, leg: Leg) -> Milestones:
    """Milestones of a leave from lying with a seated one on the bed's edge before the first walking
    one: the root ``EDGE_INSET`` inside the target's footprint on the way from the bed's centre to
    that walking milestone, facing it, labelled Sit. The motion stage stood up within half a second
    of the hold, still over the bed, and walked out through its side (knees 11-16 cm in the
    mattress; docs/eval/motion_quality.md section 32). Legs not from lying, samples at
    ``W.MAX_MILESTONES`` already, and fields without a floor map are returned as they are."""
    from hoigen.data.clips import LIEDOWN

    floor = getattr(ctx.field, "floor", None)
    if floor is None:
        return ms
    over = floor.blocked(radius=0.0, only=ctx.field.target)
    roots, states = [], []
    for i, (r, st) in enumerate(zip(ms.roots, ms.states, strict=True)):
        walking = np.flatnonzero(np.isin(st[:, STYLE_PIVOT].argmax(1), (IDLE, WALK)))
        walking = walking[walking > 0]
        seat = None
        if int(np.argmax(leg.start_action[i])) == LIEDOWN and len(walking) and len(r) < W.MAX_MILESTONES:
            seat = _edge_seat(floor, over, r[0, :2], r[walking[0], :2])
        if seat is None:
            roots.append(r)
            states.append(st)
            continue
        j = int(walking[0])
        state = st[0].copy()  # at rest, as the lying start: its windows stand still in the root's frame
        state[STYLE_ALL] = np.tile(one_hot(SIT), F.NUM_TRAJ_SAMPLES)
        roots.append(np.concatenate([r[:j], seat[None], r[j:]]))
        states.append(np.concatenate([st[:j], state[None], st[j:]]))
    return Milestones(roots, states)


def _edge_seat(floor, over: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The root (4,) ``EDGE_INSET`` inside the ``over`` footprint's edge on the line from floor point
    a (2,), on it, to b (2,), off it, facing b; None where a is off it or b on it."""
    t = np.linspace(0.0, 1.0, 101)
    line = a[None] + t[:, None] * (b - a)[None]  # (101, 2) from the bed's centre out
    inside = floor.hits(over, line)
    if not inside[0] or inside[-1]:
        return None
    edge = int(np.argmin(inside))  # the first point off the bed
    out = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
    return np.concatenate([line[edge] - EDGE_INSET * out, out])


def _route(floor, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """An A* polyline (P, 2) on ``floor`` (a ``FloorMap``) from floor point a (2,) to b (2,) around
    every object grown by ``BODY_RADIUS`` (ends on blocked cells move to the nearest free one);
    None where b cannot be reached."""
    blocked = floor.blocked(radius=BODY_RADIUS)
    ca, cb = floor.cell_of(a), floor.cell_of(b)
    ca = ca if not blocked[ca] else _free_nearest(blocked, ca)
    cb = cb if not blocked[cb] else _free_nearest(blocked, cb)
    cells = astar(blocked, ca, cb)
    if cells is None:
        return None
    poly = floor.lo + floor.cell * np.asarray(cells, float)
    return np.concatenate([a[None], poly[1:-1], b[None]])


def _crosses(floor, target: int, pts: np.ndarray) -> bool:
    """Whether the polyline (P, 2) passes over the target's solid footprint or, away from its ends
    (``END_SLACK`` along it), within ``GRAZE`` of it (5 cm samples)."""
    dense = _resample(pts, 0.05, most=np.iinfo(np.int32).max)
    if floor.hits(floor.blocked(radius=0.0, only=target), dense).any():
        return True
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    inner = dense[(s > END_SLACK) & (s < s[-1] - END_SLACK)]
    return bool(len(inner) and floor.hits(floor.blocked(radius=GRAZE, only=target), inner).any())


STOP_SHARE = 0.15  # an interior segment this share of the longest one is a stop, too


def _uneven(pts: np.ndarray, from_rest: bool = True) -> bool:
    """Whether a walk's milestones (n + 1, 2) stop and rush: an interior segment shorter than
    ``PARKED`` in a walk of at least 1 m, or a segment longer than ``RUSHED``. The first segment
    counts too where the walk does not start ``from_rest`` (after standing up: the stand-up's own
    segment speeds up; a first one of 5 cm stood the body still 1.8 s beside a bed labelled Walk)."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)  # (n,)
    inner = seg[1:-1] if from_rest else seg[:-1]
    parked = len(seg) > 2 and inner.min() < max(PARKED, STOP_SHARE * seg.max()) and seg.sum() > 1.0
    return bool(parked or seg.max() > RUSHED)


def _paced_step(pts: np.ndarray) -> float:
    """The interior segment (m) of a walk's milestones (n + 1, 2) spread to one pace along their
    polyline (``_pace_profile``: the first and last segments half as long)."""
    n = len(pts) - 1
    return float(_arc_lengths(pts)[-1] / max(n - 1, 1))


def _pace_profile(n: int, from_rest: bool = True) -> np.ndarray:
    """Arc-length fractions (n + 1,) of a walk's milestones over n segments: the last segment half as
    long as the others (a person slows to a stop), and the first where the walk starts ``from_rest``
    (speeding up from standing). A walk after standing up from a seat or a bed starts at the full
    pace: the stand-up's own segment before it speeds up; at half a segment the body stood 0.7-1.5 s
    beside the bed labelled Walk (the real lying clips: at most 0.37 s)."""
    weights = np.ones(n)
    weights[-1] = 0.5
    if from_rest:
        weights[0] = 0.5
    return np.concatenate([[0.0], np.cumsum(weights)]) / weights.sum()


def even_pace(ctx: Context, ms: Milestones, leg: Leg) -> Milestones:
    """Milestones whose walk keeps one pace and goes round the target: in each sample's longest run
    of walking milestones (labelled Idle or Walk) the interior ones are moved to even arc-length
    spacing along the polyline through the run, facing along it; where that polyline crosses the
    target's footprint, along an A* path around the objects instead (the context's ``FloorMap``).
    The run's ends (the start or where the person stood up, the last step before sitting or the
    end) stay, but for one: the last step before sitting down goes to the approach point,
    ``APPROACH`` in front of the goal, where it lies behind the seat's front (from behind a chair
    the body sat down over the backrest), where the object lies between it and that point (from
    the side of an L-sofa the sit-down walked 2 m across its corner, a foot 18 cm in) or where it
    lies more than ``SIT_STEP`` from the first seated milestone (the DDPM parked two milestones,
    then put 2.9 m into the 2 s of sitting down: a shuffle of 6 s, then a dash at 1.8 m/s, labelled
    Sit at 1.3 m/s, onto an unseen sofa) and the walk spread to it keeps to ``RUSHED``, and so does
    the first step after standing up from a seat, facing the way the seat faces, where it lies less
    than half that in front of the seat (the body stood up and walked off sideways along the seat's
    front, its knees 5-9 cm in it) or more to its side than in front (standing up from an unseen
    armchair, the first step went 0.85 m aside and 0.67 m ahead, the thigh through the armrest).
    The polyline counts as crossing, too, where it passes within ``GRAZE`` of the footprint away
    from its ends. A re-paced walk with more milestones than its length needs at ``SLOWEST`` a
    segment drops the extra ones (their states with them) and is spread over the rest.

    Why: the milestone DDPM parks two or three walking milestones in one spot and then covers the
    rest in fewer segments: on unseen furniture the body stood still for 3.6 s labelled Walk (the
    real clips: at most 2.0 s), then dashed with the legs swinging 0.11-0.16 m a frame (the real
    clips' largest step: 0.111 m); the far part of a long leg, walked at ``SPEED``, joined a slower
    sampled near part; and from behind a chair it walked straight through it, the push-out then
    sweeping a knee round 140 degrees in 10 frames."""
    floor = getattr(ctx.field, "floor", None)
    sits = leg.goal_action == SIT
    from_seat = leg.start_action.argmax(1) == SIT  # (K,)
    roots, states = [], []
    for i, (r, st) in enumerate(zip(ms.roots, ms.states, strict=True)):
        walking = np.isin(st[:, STYLE_PIVOT].argmax(1), (IDLE, WALK))
        a, b = max(contact_runs(walking), key=lambda ab: ab[1] - ab[0], default=(0, 0))
        if b - a < 2:
            roots.append(r)
            states.append(st)
            continue
        pts = r[a : b + 1, :2].copy()
        from_rest = a == 0  # the leg's start, not a stand-up
        redo = _uneven(pts, from_rest)
        if sits and b < len(r) - 1:  # the approach's last step: in front of the seat
            goal = leg.goal_root[i]
            ahead = goal[:2] + APPROACH * goal[2:4]
            behind = (pts[-1] - goal[:2]) @ goal[2:4] < 0.5 * APPROACH
            # or off to the side, with the object between it and the seat's front
            cut = floor is not None and _crosses(floor, ctx.field.target, np.stack([pts[-1], ahead]))
            # or so far from the first seated milestone that the body dashes there as it sits, where
            # the walk spread to the approach point keeps a walking pace (with too few milestones for
            # the distance, the far part of an 8 m leg ran at 1.3-1.6 m/s)
            dashes = np.linalg.norm(r[b + 1, :2] - pts[-1]) > SIT_STEP
            rushed = dashes and _paced_step(np.concatenate([pts[:-1], ahead[None]])) <= RUSHED
            if behind or cut or rushed:
                pts[-1], redo = ahead, True
        seat = leg.start_root[i]  # the first step after standing up: in front of the seat too
        off = pts[0] - seat[:2]
        ahead_by, aside_by = off @ seat[2:4], abs(off[0] * seat[3] - off[1] * seat[2])  # along, across
        stood = from_seat[i] and a > 0 and (ahead_by < 0.5 * APPROACH or aside_by > ahead_by)
        if stood:
            pts[0], redo = seat[:2] + APPROACH * seat[2:4], True
        if floor is not None and _crosses(floor, ctx.field.target, pts):
            routed = _route(floor, pts[0], pts[-1])
            pts, redo = (pts, redo) if routed is None else (routed, True)
        s = _arc_lengths(pts)
        if not redo or s[-1] < 1e-6:  # the sampled walk as it is: its own pace is the data's (held-out FD)
            roots.append(r)
            states.append(st)
            continue
        # too many milestones for the walk's length: fewer, at the slowest walking pace (the pace
        # profile's segments weigh n - 1 with a start from rest, n - 1/2 without)
        n = min(b - a, max(2, int(s[-1] / SLOWEST + (1.0 if from_rest else 0.5))))
        r, st, b = np.concatenate([r[: a + n], r[b:]]), np.concatenate([st[: a + n], st[b:]]), a + n
        moved = _points_at(pts, s, s[-1] * _pace_profile(b - a, from_rest))  # (n, 2)
        tangent = moved[2:] - moved[:-2]  # (n - 2, 2) central differences at the interior points
        norm = np.linalg.norm(tangent, axis=1, keepdims=True)
        r[a + 1 : b + 1, :2] = moved[1:]
        if stood:  # standing up facing the way the seat faces
            r[a] = np.r_[pts[0], seat[2:4]]
        r[a + 1 : b, 2:4] = np.where(norm > 1e-6, tangent / np.maximum(norm, 1e-9), r[a + 1 : b, 2:4])
        roots.append(r)
        states.append(st)
    return Milestones(roots, states)


def walked_milestones(ctx: Context, leg: Leg) -> Milestones:
    """``far_walk_milestones`` with its stray interaction labels walked (``clean_labels``), its walking
    milestones off the object (``walk_off_object``) and its walk at one pace (``even_pace``), then off
    the object again (where the pace put one back over it).

    Why off the object first: moved off after the pace, the leave from a bed put two or three walking
    milestones on the one free cell beside it, and the body stood there 0.5-2 s labelled Walk (the
    real lying clips: at most 0.37 s)."""
    ms = walk_off_object(ctx, clean_labels(far_walk_milestones(ctx, leg), leg))
    return walk_off_object(ctx, even_pace(ctx, ms, leg))


def clean_milestones(ctx: Context, leg: Leg) -> Milestones:
    """Ours: ``walked_milestones``, a leave from lying seated on the edge first (``sit_up_on_the_edge``)."""
    return sit_up_on_the_edge(ctx, walked_milestones(ctx, leg), leg)
