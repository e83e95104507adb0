"""The array mesh of the bundled furniture against trimesh: the same boxes, normals, transforms, files."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from hoigen.geometry import furniture, triangle_mesh
from hoigen.geometry.triangle_mesh import TriangleMesh
from hoigen.io.mesh import load_mesh, write_mesh


def test_a_box_is_trimeshs_box():
    ours = triangle_mesh.box((0.3, 0.5, 0.7), (1.0, 0.25, -2.0))
    ref = trimesh.creation.box(extents=(0.3, 0.5, 0.7))
    ref.apply_translation((1.0, 0.25, -2.0))
    np.testing.assert_array_equal(ours.faces, ref.faces)
    np.testing.assert_allclose(ours.vertices, ref.vertices, atol=1e-15)


@pytest.mark.parametrize("name", ["chair", "stool", "sofa", "bed", "table"])
def test_furniture_normals_bounds_and_transforms_match_trimesh(name):
    mesh, _ = getattr(furniture, name)()
    ref = mesh.to_trimesh()
    np.testing.assert_allclose(mesh.vertex_normals, ref.vertex_normals, atol=1e-12)
    np.testing.assert_allclose(mesh.face_normals, ref.face_normals, atol=1e-12)
    np.testing.assert_array_equal(mesh.bounds, ref.bounds)
    assert mesh.bounds[0, 1] == 0.0  # the lowest vertex exactly on the floor
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0]) @ np.array(
        [[0.0, 0, 1, 0.5], [0, 1, 0, 0], [-1, 0, 0, 2.0], [0, 0, 0, 1]]
    )  # a turn, a shift and a reflection
    ours, theirs = mesh.copy().apply_transform(mirror), ref.copy()
    theirs.apply_transform(mirror)
    np.testing.assert_allclose(ours.vertices, theirs.vertices, atol=1e-12)
    np.testing.assert_array_equal(ours.faces, theirs.faces)  # the winding flipped as trimesh does
    np.testing.assert_allclose(ours.vertex_normals, theirs.vertex_normals, atol=1e-12)
    assert not np.shares_memory(mesh.copy().vertices, mesh.vertices)


def test_obj_export_reads_back_and_concatenate_keeps_every_part(tmp_path):
    chair, _ = furniture.chair()
    path = tmp_path / "chair.obj"
    write_mesh(chair, path)
    back = load_mesh(path)
    np.testing.assert_allclose(back.vertices, chair.vertices, atol=1e-9)
    np.testing.assert_array_equal(back.faces, chair.faces)
    assert not list(tmp_path.glob("*.tmp*"))
    table = furniture.table()[0].to_trimesh()  # a trimesh goes in too
    both = triangle_mesh.concatenate([chair, table])
    assert isinstance(both, TriangleMesh)
    assert len(both.vertices) == len(chair.vertices) + len(table.vertices)
    np.testing.assert_array_equal(
        both.faces[len(chair.faces) :], np.asarray(table.faces) + len(chair.vertices)
    )
    ply = tmp_path / "chair.ply"  # other formats go through trimesh
    write_mesh(chair, ply)
    np.testing.assert_allclose(load_mesh(ply).vertices, chair.vertices, atol=1e-6)


@pytest.mark.slow  # 2 s: a fresh interpreter (the fast set is kept under a minute)
def test_the_demo_imports_no_trimesh():
    """A cold ``hoigen demo`` builds its chair without trimesh (0.6-0.8 s of the cold start)."""
    import subprocess
    import sys

    code = (
        "import sys; from hoigen.geometry.furniture import chair;"
        "from hoigen.pipeline import generate, outputs; chair(); print('trimesh' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
