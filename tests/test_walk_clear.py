"""A walk's roots keep clear of the objects it passes; where it gets on or off the object, and at its
ends, they stay."""

import numpy as np

from hoigen.data.clips import SIT, WALK
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.scene_field import FloorMap, SceneField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline.engine.chain import STYLE_PIVOT, Context, Trajectory, one_hot
from hoigen.pipeline.engine.walk_clear import CLEAR, clear_walk

# a sofa-sized box 2 m wide (x), 0.9 m deep (z), 0.8 m high, centred on the origin
SOFA = ObjectField(box((2.0, 0.8, 0.9), (0.0, 0.4, 0.0)), resolution=0.03, margin=0.2)


def context() -> Context:
    floor = FloorMap([SOFA], np.array([-4.0, -4.0]), np.array([4.0, 4.0]))
    return Context(weights=None, field=SceneField([SOFA], ["sofa"], 0, floor), sampling=None)


def walk(xz: np.ndarray, labels: list[int]) -> Trajectory:
    """A trajectory through floor points (T, 2), facing +x, one label per frame."""
    roots = np.concatenate([xz, np.tile([1.0, 0.0], (len(xz), 1))], axis=1)
    states = np.zeros((len(xz), 122))
    states[:, STYLE_PIVOT] = [one_hot(a) for a in labels]
    return Trajectory([roots], [states])


def footprint_gap(xz: np.ndarray) -> np.ndarray:
    """(T,) the floor distance from points (T, 2) to the box's footprint."""
    return np.linalg.norm(np.maximum(np.abs(xz) - [1.0, 0.45], 0.0), axis=1)


def test_a_walk_past_the_sofa_keeps_clear_and_its_ends_stay():
    """A straight walk along the sofa's front, 0.1 m off it, from x = -3 to 3: it bows out to about
    ``CLEAR`` where it passes, and starts and ends where it did."""
    x = np.linspace(-3.0, 3.0, 241)
    tr = walk(np.stack([x, np.full_like(x, 0.55)], 1), [WALK] * len(x))
    out = clear_walk(context(), tr).roots[0]
    passing = np.abs(x) < 0.8
    assert footprint_gap(out[passing, :2]).min() > CLEAR - 0.05  # 0.1 before
    np.testing.assert_allclose(out[[0, -1]], tr.roots[0][[0, -1]])
    np.testing.assert_array_equal(out[:, 2:], tr.roots[0][:, 2:])  # the headings stay
    assert np.abs(np.diff(out[:, :2], axis=0)).max() < 0.06  # no frame jumps (0.025 m a frame before)


def test_the_walk_up_to_a_seat_comes_near_and_a_far_walk_stays():
    """A walk past the sofa's end corner, then up to a sit on its front: the pass bows out, the last
    0.9 m (``exempt_radius``) come as near as they did. A walk 1 m off the sofa is left as it was."""
    x = np.linspace(-3.0, 0.0, 121)
    z = np.where(x < -1.0, 0.55, 0.55 - 0.3 * (x + 1.0))  # along the front, then onto the seat
    tr = walk(np.stack([x, z], 1), [WALK] * 120 + [SIT])
    tr.roots[0][-1, 2:] = [0.0, 1.0]  # seated facing the front
    out = clear_walk(context(), tr).roots[0]
    np.testing.assert_array_equal(out[-30:], tr.roots[0][-30:])  # the last 0.75 m
    passing = x < -1.2  # 0.2-0.3 m off the corner, 1.24 m or more before the seat
    assert footprint_gap(out[passing, :2]).min() > footprint_gap(tr.roots[0][passing, :2]).min() + 0.03
    far = walk(np.stack([x, np.full_like(x, 1.45)], 1), [WALK] * len(x))
    assert clear_walk(context(), far).roots[0] is far.roots[0]
