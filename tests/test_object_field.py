"""ObjectField against closed forms: box and sphere SDFs, the 8x8x8 grid of an L-shaped solid, caching."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import trimesh

from hoigen.errors import HoigenError
from hoigen.geometry.object_field import ObjectField, rigid_part
from hoigen.io.mesh import load_mesh, placement_matrix

RES = 0.03


def box_mesh(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation((lo + hi) / 2)
    return box


def box_sdf(p, lo, hi):
    """Closed-form signed distance of an axis-aligned box, positive inside."""
    c, h = (np.asarray(lo) + hi) / 2, (np.asarray(hi) - lo) / 2
    q = np.abs(p - c) - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=-1)
    return -(outside + np.minimum(q.max(axis=-1), 0))


def union_sdf_outside_distance(p, boxes):
    return np.min([np.maximum(0, -box_sdf(p, lo, hi)) for lo, hi in boxes], axis=0)


@pytest.fixture(scope="module")
def box_field():
    lo, hi = np.array([0.2, 0.0, -0.6]), np.array([1.2, 0.5, 0.2])
    return ObjectField(box_mesh(lo, hi)), lo, hi


def test_box_signed_distance_within_one_voxel(box_field):
    field, lo, hi = box_field
    rng = np.random.default_rng(0)
    p = rng.uniform(lo - 0.4, hi + 0.4, size=(2000, 3))
    true = box_sdf(p, lo, hi)
    ours = field.signed_distance(p)
    assert np.max(np.abs(ours - true)) < RES
    assert np.median(np.abs(ours - true)) < RES / 5
    clear = np.abs(true) > RES
    np.testing.assert_array_equal(field.inside(p[clear]), true[clear] > 0)
    np.testing.assert_allclose(field.distance(p), np.maximum(0, -true), atol=RES)
    np.testing.assert_allclose(field.box_min, lo, atol=1e-12)
    np.testing.assert_allclose(field.box_max, hi, atol=1e-12)


def test_far_points_use_the_box_distance(box_field):
    field, lo, hi = box_field
    p = np.array([[10.0, 0.25, -0.2], [0.7, 7.0, -0.2], [-5.0, -5.0, 5.0]])
    np.testing.assert_allclose(field.signed_distance(p), box_sdf(p, lo, hi), atol=1e-9)
    assert field.signed_distance(p).shape == (3,)
    assert field.signed_distance(p.reshape(3, 1, 3)).shape == (3, 1)


def test_sphere_signed_distance_within_one_voxel():
    centre, radius = np.array([0.0, 0.6, 0.0]), 0.5
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    sphere.apply_translation(centre)
    field = ObjectField(sphere)
    rng = np.random.default_rng(1)
    p = centre + rng.uniform(-0.9, 0.9, size=(2000, 3))
    true = radius - np.linalg.norm(p - centre, axis=1)
    ours = field.signed_distance(p)
    assert np.max(np.abs(ours - true)) < RES
    clear = np.abs(true) > RES
    np.testing.assert_array_equal(field.inside(p[clear]), true[clear] > 0)


def test_placed_object_uses_the_rigid_part_of_its_transform():
    lo, hi = np.array([-0.5, 0.0, -0.25]), np.array([0.5, 0.8, 0.25])
    to_world = placement_matrix(2.0, -1.0, 30.0, 1.5)
    mesh = box_mesh(lo, hi)
    mesh.apply_transform(to_world)  # world-frame mesh, scaled by 1.5
    field = ObjectField(mesh, to_world)
    np.testing.assert_allclose(field.local_to_world, placement_matrix(2.0, -1.0, 30.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(field.box_min, 1.5 * lo, atol=1e-9)
    np.testing.assert_allclose(field.box_max, 1.5 * hi, atol=1e-9)
    rng = np.random.default_rng(2)
    local = rng.uniform(1.5 * lo - 0.3, 1.5 * hi + 0.3, size=(500, 3))
    world = local @ field.local_to_world[:3, :3].T + field.local_to_world[:3, 3]
    assert np.max(np.abs(field.signed_distance(world) - box_sdf(local, 1.5 * lo, 1.5 * hi))) < RES


def test_rigid_part_of_a_mirror_is_a_rotation():
    r = rigid_part(np.diag([2.0, 1.0, -3.0, 1.0]))
    np.testing.assert_allclose(r[:3, :3] @ r[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r[:3, :3]) > 0
    np.testing.assert_allclose(r[:3, :3], np.diag([-1.0, 1.0, -1.0]), atol=1e-12)  # +Y stays up, +Z kept
    sheared = placement_matrix(0.5, 0.0, 30.0, 2.0) @ np.diag([1.0, 0.7, 1.0, 1.0])
    np.testing.assert_allclose(rigid_part(sheared), placement_matrix(0.5, 0.0, 30.0), atol=1e-12)


def test_open_bottom_box_is_still_solid_and_a_flat_sheet_has_no_inside():
    lo, hi = np.array([-0.4, 0.0, -0.3]), np.array([0.4, 0.6, 0.3])
    box = box_mesh(lo, hi)
    keep = ~np.isclose(box.triangles_center[:, 1], 0.0)  # remove the two floor triangles
    open_box = trimesh.Trimesh(box.vertices, box.faces[keep], process=False)
    assert not open_box.is_watertight
    field = ObjectField(open_box)
    assert field.inside([[0.0, 0.3, 0.0]])[0]
    assert field.signed_distance([[0.0, 0.3, 0.0]])[0] == pytest.approx(0.3, abs=RES)
    sheet = trimesh.Trimesh(
        [[-0.5, 0.45, -0.5], [0.5, 0.45, -0.5], [0.5, 0.45, 0.5], [-0.5, 0.45, 0.5]],
        [[0, 1, 2], [0, 2, 3]],
        process=False,
    )
    flat = ObjectField(sheet)
    p = np.array([[0.0, 0.45, 0.0], [0.1, 0.55, 0.2], [0.1, 0.30, 0.2]])
    assert not flat.inside(p).any()
    np.testing.assert_allclose(flat.distance(p), [0.0, 0.1, 0.15], atol=RES / 2)


# ---------------------------------------------------------------- the 8x8x8 object grid
SLAB = (np.array([-1.0, 0.0, -1.0]), np.array([1.0, 0.9, 1.0]))  # lower part of the bounding box
COLUMN = (np.array([-1.0, 0.9, -1.0]), np.array([-0.4, 2.0, -0.4]))  # low x, low z corner, up to y = 2


@pytest.fixture(scope="module")
def l_field():
    return ObjectField(trimesh.util.concatenate([box_mesh(*SLAB), box_mesh(*COLUMN)]))


def test_grid_cell_order_and_centres(l_field):
    centres = l_field.grid_centres_local
    assert centres.shape == (512, 3)
    lo, size = np.array([-1.0, 0.0, -1.0]), np.array([2.0, 2.0, 2.0])
    for ix, iy, iz in [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (3, 5, 7), (7, 7, 7)]:
        expected = lo + size * (0.5 + (-0.5 + (np.array([ix, iy, iz]) + 0.5) / 8))
        np.testing.assert_allclose(centres[iy * 64 + ix * 8 + iz], expected, atol=1e-12)


def test_grid_occupancy_of_an_l_shaped_solid(l_field):
    occ = l_field.grid_occupancy
    assert occ.shape == (512,) and occ.dtype == np.float32
    cell = 0.25
    centres = l_field.grid_centres_local
    lo_cell, hi_cell = centres - cell / 2, centres + cell / 2
    overlap = np.zeros(512, bool)
    for lo, hi in (SLAB, COLUMN):
        overlap |= np.all((lo_cell < hi) & (hi_cell > lo), axis=1)
    d = union_sdf_outside_distance(centres, (SLAB, COLUMN))
    expected = np.where(overlap, np.clip(1 - d / cell, 0, 1), 0)
    np.testing.assert_array_equal(occ > 0, expected > 0)
    np.testing.assert_allclose(occ, expected, atol=0.05)
    # the index order, by hand: the column stands at low x and low z only
    top = 7 * 64
    assert occ[top + 0 * 8 + 0] == 1 and occ[top + 7 * 8 + 0] == 0 and occ[top + 0 * 8 + 7] == 0
    assert occ[3 * 64 + 7 * 8 + 7] == 1 and occ[4 * 64 + 7 * 8 + 7] == 0  # slab top y = 0.9 in layer 3
    assert 0.8 < occ[top + 2 * 8 + 0] < 1  # centre 2.5 cm beyond the column face: 1 - 0.025 / 0.25


# ---------------------------------------------------------------- persistence
def test_save_load_round_trip_is_atomic(tmp_path, box_field):
    field = box_field[0]
    path = tmp_path / "sub" / "field.npz"
    field.save(path)
    assert [p.name for p in path.parent.iterdir()] == ["field.npz"]
    back = ObjectField.load(path)
    p = np.random.default_rng(3).uniform(-1, 2, size=(100, 3))
    np.testing.assert_array_equal(back.signed_distance(p), field.signed_distance(p))
    np.testing.assert_array_equal(back.grid_occupancy, field.grid_occupancy)
    np.testing.assert_array_equal(back.local_to_world, field.local_to_world)
    path.write_bytes(b"not an npz")
    with pytest.raises(HoigenError, match="field.npz"):
        ObjectField.load(path)


def test_cached_builds_once_per_object(tmp_path, monkeypatch):
    mesh = box_mesh([0, 0, 0], [0.5, 0.4, 0.3])
    first = ObjectField.cached(mesh, None, tmp_path)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1

    def fail(*args, **kwargs):
        raise AssertionError("rebuilt although cached")

    monkeypatch.setattr(ObjectField, "__init__", fail)
    again = ObjectField.cached(mesh, None, tmp_path)
    np.testing.assert_array_equal(again.sdf, first.sdf)
    moved = placement_matrix(1.0, 0.0, 0.0)
    assert ObjectField.cache_key(mesh, moved, 0.03, 0.45) != ObjectField.cache_key(mesh, None, 0.03, 0.45)
    assert ObjectField.cache_key(mesh, None, 0.05, 0.45) != ObjectField.cache_key(mesh, None, 0.03, 0.45)
    monkeypatch.undo()
    files[0].write_bytes(b"corrupt")
    rebuilt = ObjectField.cached(mesh, None, tmp_path)  # an unreadable cache file is rebuilt
    np.testing.assert_array_equal(rebuilt.sdf, first.sdf)


# ---------------------------------------------------------------- real objects
def test_samp_sofa_clip_object(samp_dir):
    meta = json.loads((samp_dir / "sofa" / "meta.json").read_text())
    mesh = load_mesh(samp_dir / "sofa" / "object.obj")
    start = time.perf_counter()
    field = ObjectField(mesh, np.array(meta["object"]["object_to_world"]))
    elapsed = time.perf_counter() - start
    print(f"sofa field ({len(mesh.faces)} faces): {elapsed:.2f} s")
    assert elapsed < 6.0  # ~0.5 s here; generous for a busy machine
    assert (field.grid_occupancy > 0).sum() > 100 and field.grid_occupancy.max() == 1
    np.testing.assert_allclose(
        field.local_to_world[:3, :3] @ field.local_to_world[:3, :3].T, np.eye(3), atol=1e-9
    )
    pelvis = np.array(meta["goal"]["goal_pelvis_to_world"])[:3, 3]  # seated pelvis: on the cushion
    assert field.distance(pelvis[None])[0] < 0.2
    assert field.distance((pelvis + [0, 1.0, 0])[None])[0] > 0.5


def test_furniture_object_from_the_objects_folder(objects_dir):
    index = json.loads((objects_dir / "index.json").read_text())["objects"]
    name = next(o["name"] for o in index if o["category"] == "straight_chair" and o["checks_passed"])
    info = json.loads((objects_dir / name / "object.json").read_text())
    field = ObjectField(load_mesh(objects_dir / name / "object.obj"))
    assert field.box_min[1] == pytest.approx(0.0, abs=1e-6)
    assert (field.grid_occupancy > 0).sum() > 20
    for goal in info["goals"]:
        pelvis = np.array(goal["pelvis_position"])
        assert field.distance(pelvis[None])[0] < 0.25


def test_sphere_occupancy_matches_point_queries_even_beyond_a_small_margin():
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.5, 0.4])
    field = ObjectField(box_mesh(lo, hi), margin=0.1)  # spheres of radius 0.354 can reach past the grid
    rng = np.random.default_rng(4)
    frames = np.tile(np.eye(4), (20, 1, 1))
    frames[:, :3, 3] = rng.uniform(-0.8, 1.4, size=(20, 3))
    centres = rng.uniform(-0.3, 0.3, size=(7, 3))
    occ = field.sphere_occupancy(frames, centres, 0.354)
    world = centres[None] + frames[:, None, :3, 3]  # (20, 7, 3)
    np.testing.assert_allclose(occ, np.clip(1 - field.distance(world) / 0.354, 0, 1), atol=1e-5)
    assert np.all(occ[box_sdf(world, lo, hi) < -0.354 - RES] == 0) and occ.max() > 0


def test_bad_parameters():
    with pytest.raises(ValueError):
        ObjectField(box_mesh([0, 0, 0], [1, 1, 1]), resolution=0.0)
    with pytest.raises(ValueError):
        ObjectField(box_mesh([0, 0, 0], [1, 1, 1]), np.eye(3))
