"""Cylinder occupancy O and object grid I: geometry by construction, a box oracle, planar frames."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import trimesh

from hoigen.geometry import planar, sensors
from hoigen.geometry.object_field import ObjectField
from hoigen.io.mesh import load_mesh, placement_matrix

R = sensors.CYLINDER_RADIUS
BOX_LO, BOX_HI = np.array([1.0, 0.0, -2.0]), np.array([2.0, 2.5, 2.0])


@pytest.fixture(scope="module")
def wall_field():
    box = trimesh.creation.box(extents=BOX_HI - BOX_LO)
    box.apply_translation((BOX_LO + BOX_HI) / 2)
    return ObjectField(box)


def box_distance(p):
    return np.linalg.norm(np.maximum(np.maximum(BOX_LO - p, p - BOX_HI), 0), axis=-1)


def test_cylinder_layout():
    c = sensors.CYLINDER_CENTRES
    assert c.shape == (315, 3)
    assert R == pytest.approx(0.35355, abs=1e-5)
    assert sensors.CYLINDER_RING_COUNTS == (6, 13, 19, 25)
    layers = c.reshape(5, 63, 3)
    np.testing.assert_allclose(layers[:, :, 1], np.repeat([[0.0], [0.5], [1.0], [1.5], [2.0]], 63, axis=1))
    radii = np.linalg.norm(layers[0][:, [0, 2]], axis=1)
    np.testing.assert_allclose(radii, np.repeat([0.5, 1.0, 1.5, 2.0], [6, 13, 19, 25]), atol=1e-12)
    for h in range(5):
        np.testing.assert_allclose(layers[h][:, [0, 2]], layers[0][:, [0, 2]])
    starts = np.cumsum([0, 6, 13, 19])
    np.testing.assert_allclose(
        layers[0][starts], [[0.5, 0, 0], [1.0, 0, 0], [1.5, 0, 0], [2.0, 0, 0]], atol=1e-12
    )
    # counter-clockwise from above: +X turns towards -Z; the second sphere of ring 1 is at 60 degrees
    np.testing.assert_allclose(layers[0][1], [0.25, 0.0, -0.5 * np.sin(np.pi / 3)], atol=1e-12)


def test_root_beside_a_box(wall_field):
    # root at the origin facing +Z: its +X (the person's left) is world +X, towards the box at x >= 1
    occ = sensors.cylinder_occupancy(wall_field, np.array([[0.0, 0.0, 0.0, 1.0]]))
    assert occ.shape == (1, 315) and occ.dtype == np.float32
    layer1 = occ[0].reshape(5, 63)[1]
    assert layer1[6 + 13] == pytest.approx(1.0)  # ring 3 at +X: (1.5, 0.5, 0) inside the box
    assert layer1[6 + 13 + 19] == pytest.approx(1.0)  # ring 4 at +X: (2.0, 0.5, 0) on the far face
    world = planar.root_to_world(sensors.CYLINDER_CENTRES[None], np.array([[0.0, 0.0, 0.0, 1.0]]))[0]
    far = box_distance(world) > R + 0.03
    assert far.sum() > 150 and np.all(occ[0][far] == 0)
    inside = np.all((world > BOX_LO + 0.03) & (world < BOX_HI - 0.03), axis=1)
    assert inside.sum() > 10 and np.all(occ[0][inside] == 1)


def test_sphere_half_a_radius_from_the_box_reads_one_half(wall_field):
    root = np.array([[1.0 - R / 2 - 0.5, 0.3, 0.0, 1.0]])  # ring 1's first sphere at distance R/2 from x = 1
    occ = sensors.cylinder_occupancy(wall_field, root)[0].reshape(5, 63)
    np.testing.assert_allclose(occ[1:4, 0], 0.5, atol=0.03)


def test_cylinder_matches_the_analytic_box_for_turned_roots(wall_field):
    rng = np.random.default_rng(0)
    roots = planar.root_from_xz_yaw(
        rng.uniform(-1.0, 3.0, 64), rng.uniform(-3, 3, 64), rng.uniform(-np.pi, np.pi, 64)
    )
    occ = sensors.cylinder_occupancy(wall_field, roots)
    world = planar.root_to_world(np.broadcast_to(sensors.CYLINDER_CENTRES, (64, 315, 3)), roots)
    expected = np.clip(1 - box_distance(world) / R, 0, 1)
    assert np.max(np.abs(occ - expected)) < 0.03 / R
    # the fused fast path equals the general per-point query
    np.testing.assert_allclose(occ, np.clip(1 - wall_field.distance(world) / R, 0, 1), atol=1e-5)


def test_object_grid_is_the_cell_centres_in_each_root_frame(wall_field):
    rng = np.random.default_rng(1)
    roots = planar.root_from_xz_yaw(
        rng.uniform(-5, 5, 50), rng.uniform(-5, 5, 50), rng.uniform(-np.pi, np.pi, 50)
    )
    grid = sensors.object_grid(wall_field, roots)
    assert grid.shape == (50, 2048) and grid.dtype == np.float32
    cells = grid.reshape(50, 512, 4)
    expected = planar.world_to_root(np.broadcast_to(wall_field.grid_centres_world, (50, 512, 3)), roots)
    np.testing.assert_allclose(cells[..., :3], expected, atol=2e-5)
    np.testing.assert_array_equal(cells[..., 3], np.broadcast_to(wall_field.grid_occupancy, (50, 512)))
    assert sensors.object_grid(wall_field, roots[0]).shape == (2048,)
    # the factored form is the same grid: basis (50, 20) @ cells (20, 2048)
    basis, cells = sensors.object_grid_factors(wall_field, roots)
    assert basis.shape == (50, 20) and cells.shape == (20, 2048)
    np.testing.assert_allclose(basis @ cells, grid, atol=1e-5)


def test_object_grid_local_and_centre_frame():
    box = trimesh.creation.box(extents=(1.0, 0.6, 0.4))
    box.apply_translation([0.2, 0.3, 0.0])
    to_world = placement_matrix(3.0, 1.0, 40.0)
    box.apply_transform(to_world)
    field = ObjectField(box, to_world)
    local = sensors.object_grid_local(field).reshape(512, 4)
    np.testing.assert_allclose(local[:, :3].mean(axis=0), 0.0, atol=1e-6)
    np.testing.assert_allclose(
        local[:, :3].max(axis=0), np.array([1.0, 0.6, 0.4]) * (0.5 - 1 / 16), atol=1e-6
    )
    back = (
        local[:, :3] @ sensors.object_centre_to_world(field)[:3, :3].T
        + sensors.object_centre_to_world(field)[:3, 3]
    )
    np.testing.assert_allclose(back, field.grid_centres_world, atol=1e-5)
    np.testing.assert_array_equal(local[:, 3], field.grid_occupancy)
    own = sensors.object_grid_local(field, frame="local").reshape(512, 4)
    np.testing.assert_allclose(own[:, :3], field.grid_centres_local, atol=1e-6)
    with pytest.raises(ValueError):
        sensors.object_grid_local(field, frame="world")


def test_sensors_are_vectorised(wall_field):
    roots = planar.root_from_xz_yaw(np.linspace(-3, 3, 20000), np.zeros(20000), np.linspace(0, 6, 20000))
    start = time.perf_counter()
    sensors.cylinder_occupancy(wall_field, roots)
    sensors.object_grid(wall_field, roots)
    assert time.perf_counter() - start < 10.0  # ~0.5 s here: no per-frame Python loop


def test_samp_clip_sensors(samp_dir):
    meta = json.loads((samp_dir / "sofa" / "meta.json").read_text())
    field = ObjectField(
        load_mesh(samp_dir / "sofa" / "object.obj"), np.array(meta["object"]["object_to_world"])
    )
    goal = np.array(meta["goal"]["goal_pelvis_to_world"])
    forward = goal[:3, 2] if abs(goal[1, 2]) < 0.9 else goal[:3, 1]
    root = np.array([[goal[0, 3], goal[2, 3], forward[0], forward[2]]])
    cyl = sensors.cylinder_occupancy(field, planar.normalize_root(root))
    assert cyl.max() > 0.5 and (cyl > 0).sum() > 5
    grid = sensors.object_grid(field, root).reshape(512, 4)
    assert (grid[:, 3] > 0).sum() > 100
    assert np.linalg.norm(grid[:, [0, 2]], axis=1).min() < 0.5  # the seated root is next to some cell
