"""Walking milestones over the target object move beside it; the lying ones and the leg's ends stay."""

import numpy as np

from hoigen.data.clips import LIEDOWN, WALK
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.scene_field import FloorMap, SceneField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline.engine.chain import STYLE_PIVOT, Context, Milestones, one_hot
from hoigen.pipeline.engine.path_milestones import WALK_CLEARANCE, walk_off_object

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
