"""Walking milestones over the target object move beside it (the lying ones and the leg's ends stay);
a walk keeps one pace and goes round the target."""

import numpy as np

from hoigen.data.clips import IDLE, LIEDOWN, SIT, WALK
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.scene_field import FloorMap, SceneField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline.engine.chain import STYLE_PIVOT, Context, Leg, Milestones, one_hot
from hoigen.pipeline.engine.path_milestones import (
    APPROACH,
    SIT_STEP,
    SLOWEST,
    WALK_CLEARANCE,
    even_pace,
    walk_off_object,
)

# a bed 1 m wide (x) and 2 m long (z), 0.5 m high, centred on the origin
BED = ObjectField(box((1.0, 0.5, 2.0), (0.0, 0.25, 0.0)), resolution=0.03, margin=0.2)


def context() -> Context:
    floor = FloorMap([BED], np.array([-3.0, -3.0]), np.array([3.0, 3.0]))
    return Context(weights=None, field=SceneField([BED], ["bed"], 0, floor), sampling=None)


def leave_from_the_bed() -> Milestones:
    """Lying at the bed's middle, then standing up and walking across it to +x."""
    xs = np.array([0.0, 0.0, 0.1, 0.3, 1.5])
    roots = np.stack([xs, np.zeros(5), np.ones(5), np.zeros(5)], 1)  # (5, 4) x, z, facing +x
    states = np.zeros((5, 122))
    labels = [LIEDOWN, LIEDOWN, WALK, WALK, WALK]
    for j, a in enumerate(labels):
        states[j, STYLE_PIVOT] = one_hot(a)
    return Milestones([roots], [states])


def test_walking_milestones_leave_the_bed_and_lying_ones_stay():
    ctx = context()
    ms = leave_from_the_bed()
    out = walk_off_object(ctx, ms)
    r0, r = ms.roots[0], out.roots[0]
    np.testing.assert_array_equal(r[:2], r0[:2])  # the start and the lying milestone
    np.testing.assert_array_equal(r[-1], r0[-1])  # the end
    floor = ctx.field.floor
    assert not floor.hits(floor.blocked(radius=WALK_CLEARANCE - floor.cell), r[2:4, :2]).any()  # beside it
    assert np.all(np.abs(r[2:4, 0]) < 0.9)  # the nearest clear floor, not anywhere
    np.testing.assert_array_equal(r[:, 2:], r0[:, 2:])  # headings kept
    np.testing.assert_array_equal(out.states[0], ms.states[0])


def test_without_a_floor_map_nothing_moves():
    ctx = Context(weights=None, field=BED, sampling=None)
    ms = leave_from_the_bed()
    assert walk_off_object(ctx, ms) is ms


def _walk(xz: np.ndarray, labels) -> Milestones:
    """Milestones at floor points (N, 2) facing +x with the given labels."""
    n = len(xz)
    roots = np.concatenate([xz, np.tile([1.0, 0.0], (n, 1))], axis=1)
    states = np.zeros((n, 122))
    for j, a in enumerate(labels):
        states[j, STYLE_PIVOT] = one_hot(a)
    return Milestones([roots], [states])


def _leg(goal_root, goal_action=SIT) -> Leg:
    z = np.zeros((1, 264))
    return Leg(np.zeros((1, 4)), z, one_hot(WALK)[None], np.asarray(goal_root, float)[None], z, goal_action)


def test_a_parked_walk_is_spread_to_one_pace():
    """Two milestones parked on the start, then a dash: spread along the same line at one pace, the
    first and last segments half as long (speeding up, slowing down), the ends kept."""
    xz = np.array([[-3.0, 2.0], [-3.0, 2.0], [-2.98, 2.0], [0.0, 2.0], [1.0, 2.0]])
    ms = _walk(xz, [IDLE, WALK, WALK, WALK, WALK])
    out = even_pace(context(), ms, _leg([1.0, 2.0, 1.0, 0.0], WALK)).roots[0]
    np.testing.assert_allclose(out[:, 0], [-3.0, -3.0 + 2 / 3, -1.0, 1 / 3, 1.0], atol=1e-9)
    np.testing.assert_allclose(out[:, 1:], ms.roots[0][:, 1:], atol=1e-9)  # on the line, facing +x
    step = np.linalg.norm(np.diff(out[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(step, [2 / 3, 4 / 3, 4 / 3, 2 / 3], atol=1e-9)


def test_a_stop_longer_than_the_parked_limit_is_spread_too():
    """The leave of a merged room: 0.7, 1.9, 0.7, 1.1, 0.2, 0.16, 1.9, 0.16 m segments, each over the
    0.15 m parked limit, but two of them under 15 % of the longest (a stop, then a dash): spread."""
    seg = [0.7, 1.9, 0.7, 1.1, 0.2, 0.16, 1.9, 0.16]
    xz = np.stack([np.concatenate([[0.0], np.cumsum(seg)]) - 3.5, np.full(len(seg) + 1, 2.0)], axis=1)
    ms = _walk(xz, [IDLE] + [WALK] * len(seg))
    out = even_pace(context(), ms, _leg([xz[-1, 0], 2.0, 1.0, 0.0], IDLE)).roots[0]
    step = np.linalg.norm(np.diff(out[:, :2], axis=0), axis=1)
    assert step[1:-1].max() - step[1:-1].min() < 1e-9 and step.max() < 1.2
    even = [0.7, 0.9, 0.7, 1.0, 0.9, 0.8, 0.9, 0.6]  # no segment under 15 % of the longest: kept
    xz = np.stack([np.concatenate([[0.0], np.cumsum(even)]) - 3.5, np.full(len(even) + 1, 2.0)], axis=1)
    ms = _walk(xz, [IDLE] + [WALK] * len(even))
    kept = even_pace(context(), ms, _leg([xz[-1, 0], 2.0, 1.0, 0.0], IDLE)).roots[0]
    np.testing.assert_array_equal(kept, ms.roots[0])


def test_a_walk_through_the_target_goes_round_it():
    """Milestones straight across the bed go round it on the floor map; a clear walk only evens out."""
    xz = np.array([[-2.0, 0.0], [-0.7, 0.0], [0.0, 0.0], [0.7, 0.0], [2.0, 0.0]])
    ctx = context()
    out = even_pace(ctx, _walk(xz, [WALK] * 5), _leg([2.0, 0.0, 1.0, 0.0], WALK)).roots[0]
    floor = ctx.field.floor
    assert not floor.hits(floor.blocked(radius=0.0, only=0), out[:, :2]).any()
    assert abs(out[2, 1]) > 1.0 and np.all(np.abs(out[1:-1, 1]) > 0.5)  # round the 2 m long bed's end
    np.testing.assert_array_equal(out[[0, -1]], _walk(xz, [WALK] * 5).roots[0][[0, -1]])


def test_the_last_step_before_sitting_goes_in_front_of_the_seat():
    """From behind, the last walking milestone moves to the approach point in front of the goal."""
    goal = np.array([0.0, 1.2, 0.0, 1.0])  # at the bed's +z end, facing +z
    xz = np.array([[0.0, -3.0], [0.0, -2.0], [0.0, -1.5], [0.0, 1.2]])  # the last walk behind it
    ms = _walk(xz, [WALK, WALK, WALK, SIT])
    out = even_pace(context(), ms, _leg(goal)).roots[0]
    np.testing.assert_allclose(out[2, :2], goal[:2] + APPROACH * goal[2:], atol=1e-9)
    np.testing.assert_array_equal(out[[0, -1]], ms.roots[0][[0, -1]])


def test_a_dash_into_the_sit_down_is_walked_before_it():
    """In front of a seat at the bed's +z end, two walking milestones parked at the start and then
    2.9 m into the 2 s of sitting down (a shuffle, then a dash): the last walking milestone moves to
    the approach point and the walk before it is spread to one pace. A step into the sit no longer
    than ``SIT_STEP`` stays."""
    goal = np.array([0.0, 1.3, 0.0, 1.0])  # at the bed's +z end, facing +z
    ahead = goal[:2] + APPROACH * goal[2:]
    xz = np.array([[0.0, 5.8], [0.0, 4.3], [0.0, 4.3], [0.0, 4.3], [0.0, 1.4], [0.0, 1.3]])
    ms = _walk(xz, [IDLE, WALK, WALK, WALK, SIT, SIT])
    out = even_pace(context(), ms, _leg(goal)).roots[0]
    np.testing.assert_allclose(out[3, :2], ahead, atol=1e-9)
    step = np.linalg.norm(np.diff(out[:, :2], axis=0), axis=1)
    assert step[3] <= SIT_STEP and step[:3].min() > 0.5  # no milestone parked any more
    np.testing.assert_array_equal(out[[0, 4, 5]], ms.roots[0][[0, 4, 5]])
    near = xz.copy()
    near[1:4, 1] = [4.0, 3.0, 2.0]  # an even walk, 0.6 m from the seated milestone
    kept = _walk(near, [IDLE, WALK, WALK, WALK, SIT, SIT])
    np.testing.assert_array_equal(even_pace(context(), kept, _leg(goal)).roots[0], kept.roots[0])


def test_the_first_step_after_standing_up_goes_in_front_of_the_seat():
    """Seated at the bed's +z end facing +z, the first walking milestone only 0.1 m ahead and 0.8 m
    to the side (walking off along the seat's front), or more aside than ahead: it moves to the
    approach point in front of the seat, facing the seat's way; one already in front stays."""
    seat = np.array([0.0, 1.2, 0.0, 1.0])
    z = np.zeros((1, 264))
    leave = Leg(seat[None], z, one_hot(SIT)[None], np.array([[3.0, 3.0, 1.0, 0.0]]), z, WALK)
    xz = np.array([[0.0, 1.2], [0.8, 1.3], [2.0, 2.0], [3.0, 3.0]])
    ms = _walk(xz, [SIT, WALK, WALK, WALK])
    out = even_pace(context(), ms, leave).roots[0]
    np.testing.assert_allclose(out[1], np.r_[seat[:2] + APPROACH * seat[2:], seat[2:]], atol=1e-9)
    np.testing.assert_array_equal(out[[0, -1]], ms.roots[0][[0, -1]])
    ahead = _walk(np.array([[0.0, 1.2], [0.3, 2.0], [1.5, 2.5], [3.0, 3.0]]), [SIT, WALK, WALK, WALK])
    np.testing.assert_array_equal(even_pace(context(), ahead, leave).roots[0][:2], ahead.roots[0][:2])
    # 0.67 m ahead but 0.85 m aside (off past an armrest): moved in front too
    aside = _walk(np.array([[0.0, 1.2], [0.85, 1.87], [2.0, 2.5], [3.0, 3.0]]), [SIT, WALK, WALK, WALK])
    out = even_pace(context(), aside, leave).roots[0]
    np.testing.assert_allclose(out[1], np.r_[seat[:2] + APPROACH * seat[2:], seat[2:]], atol=1e-9)


def test_a_leave_from_lying_sits_on_the_edge_first():
    """From lying at the bed's middle to a walking milestone beside it (+x): a seated milestone is put
    before the walking one, on the bed EDGE_INSET in from its +x side, facing out; other legs and
    fields without a floor map are left alone."""
    from hoigen.pipeline.engine.path_milestones import EDGE_INSET, sit_up_on_the_edge

    ctx = context()
    ms = walk_off_object(ctx, leave_from_the_bed())
    lying = Leg(np.zeros((1, 4)), np.zeros((1, 264)), one_hot(LIEDOWN)[None], np.zeros((1, 4)),
                np.zeros((1, 264)), WALK)  # fmt: skip
    out = sit_up_on_the_edge(ctx, ms, lying)
    r, st = out.roots[0], out.states[0]
    assert len(r) == len(ms.roots[0]) + 1
    j = 2  # the first walking milestone was 2; the seated one comes before it
    assert st[j, STYLE_PIVOT].argmax() == SIT and st[j + 1, STYLE_PIVOT].argmax() == WALK
    assert abs(r[j, 0] - (0.5 - EDGE_INSET)) <= ctx.field.floor.cell + 1e-9 and abs(r[j, 1]) < 1e-9
    np.testing.assert_allclose(r[j, 2:], [1.0, 0.0], atol=1e-9)  # facing out, toward the walk
    np.testing.assert_array_equal(np.delete(r, j, axis=0), ms.roots[0])  # the rest as it was
    walking = Leg(np.zeros((1, 4)), np.zeros((1, 264)), one_hot(WALK)[None], np.zeros((1, 4)),
                  np.zeros((1, 264)), SIT)  # fmt: skip
    assert len(sit_up_on_the_edge(ctx, ms, walking).roots[0]) == len(ms.roots[0])
    assert sit_up_on_the_edge(Context(weights=None, field=BED, sampling=None), ms, lying) is ms


def test_no_stand_up_between_lying_and_the_edge_sit():
    """A trajectory segment from a lying milestone to the seated one on the bed's edge whose frames
    the DDPM labelled Walk in the middle: those frames take the ends' action weights blended along
    the segment (Lie, then Sit); the other frames stay. A segment with a walking end keeps its Walk."""
    from hoigen.pipeline.engine.chain import seated_between

    seg = np.zeros((61, 122))
    labels = [LIEDOWN] * 10 + [WALK] * 19 + [SIT] * 32
    seg[:, STYLE_PIVOT] = np.stack([one_hot(a) for a in labels])
    lie, sit, walk = (np.zeros(122) for _ in range(3))
    lie[STYLE_PIVOT], sit[STYLE_PIVOT], walk[STYLE_PIVOT] = one_hot(LIEDOWN), one_hot(SIT), one_hot(WALK)
    out = seated_between(seg, lie, sit)
    got = out[:, STYLE_PIVOT].argmax(1)
    assert set(got[10:29]) <= {LIEDOWN, SIT} and np.all(np.diff(got[10:29] == SIT) >= 0)  # lie, then sit
    np.testing.assert_array_equal(out[:10], seg[:10])
    np.testing.assert_array_equal(out[29:], seg[29:])
    np.testing.assert_array_equal(seated_between(seg, sit, walk), seg)


def test_a_slow_walk_off_after_standing_up_walks_on_with_fewer_milestones():
    """Standing up from lying (a seated milestone on the edge, then six walking ones over 2.1 m, one
    of them parked: 0.18 m/s), re-paced: the walk keeps its ends and goes on with fewer milestones,
    each segment at least SLOWEST, the first at the full pace (the stand-up's segment before it
    sped up); the states go with their milestones. A walk at a walking pace keeps its milestones."""
    from_seat = Leg(np.array([[3.0, 2.0, 1.0, 0.0]]), np.zeros((1, 264)), one_hot(SIT)[None],
                    np.zeros((1, 4)), np.zeros((1, 264)), IDLE)  # fmt: skip

    def paced(seg):
        xz = np.stack([np.concatenate([[0.0], np.cumsum(seg)]) + 3.0, np.full(len(seg) + 1, 2.0)], axis=1)
        ms = _walk(xz, [SIT] + [WALK] * (len(seg) - 1) + [IDLE])
        leg = Leg(*(getattr(from_seat, f) for f in ("start_root", "start_pose", "start_action")),
                  np.array([xz[-1].tolist() + [1.0, 0.0]]), from_seat.goal_pose, IDLE)  # fmt: skip
        return ms, even_pace(context(), ms, leg)

    ms, out = paced([0.37, 0.37, 0.1, 0.37, 0.37, 0.35, 0.17])
    r, st = out.roots[0], out.states[0]
    assert len(r) < len(ms.roots[0]) and len(st) == len(r)
    np.testing.assert_array_equal(r[[0, 1, -1]], ms.roots[0][[0, 1, -1]])
    step = np.linalg.norm(np.diff(r[1:, :2], axis=0), axis=1)
    assert step[:-1].min() >= SLOWEST - 1e-9 and abs(step[0] - step[1]) < 1e-9  # the first at full pace
    np.testing.assert_array_equal(st[:, STYLE_PIVOT].argmax(1), [SIT] + [WALK] * (len(r) - 2) + [IDLE])
    ms, out = paced([0.8, 0.8, 0.1, 0.8, 0.8, 0.8, 0.4])  # over 0.3 m/s re-paced: as many milestones
    assert len(out.roots[0]) == len(ms.roots[0])


def test_a_stop_right_after_standing_up_is_walked_on():
    """Stood up beside a bed, the first walking segment 5 cm (the body stood 1.8 s labelled Walk):
    the walk after it is re-paced, its first segment at the full pace. From a standing start the same
    first segment is the walk's speed-up and stays."""
    seg = [0.37, 0.05, 0.55, 1.15, 0.12]
    xz = np.stack([3.0 + np.concatenate([[0.0], np.cumsum(seg)]), np.full(len(seg) + 1, 2.0)], axis=1)
    end = np.array([xz[-1].tolist() + [1.0, 0.0]])
    z = np.zeros((1, 264))
    stood = Leg(np.array([[3.0, 2.0, 1.0, 0.0]]), z, one_hot(SIT)[None], end, z, IDLE)
    ms = _walk(xz, [SIT, WALK, WALK, WALK, WALK, IDLE])
    step = np.linalg.norm(np.diff(even_pace(context(), ms, stood).roots[0][1:, :2], axis=0), axis=1)
    assert step.min() > 0.15 and abs(step[0] - step[1]) < 1e-9
    standing = _walk(xz[1:], [IDLE, WALK, WALK, WALK, IDLE])
    kept = even_pace(context(), standing, _leg(end[0], IDLE)).roots[0]
    np.testing.assert_array_equal(kept, standing.roots[0])
