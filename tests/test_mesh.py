"""load_mesh round trips, one-line errors naming the file, an OBJ fuzz, and placements."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hoigen.errors import HoigenError
from hoigen.geometry.triangle_mesh import TriangleMesh
from hoigen.io.mesh import load_mesh, parse_placement, placement_matrix

BOX_OBJ = """v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 4 8 7
f 4 7 3
f 1 5 8
f 1 8 4
f 2 3 7
f 2 7 6
"""


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb"])
def test_round_trip_of_trimesh_exports(tmp_path, suffix):
    box = trimesh.creation.box(extents=(0.4, 0.9, 0.6))
    box.apply_translation([1.0, 0.45, -2.0])
    path = tmp_path / f"box{suffix}"
    box.export(path)
    mesh = load_mesh(path)
    assert isinstance(mesh, TriangleMesh)  # one kind of mesh whatever the format
    assert len(mesh.faces) == 12
    np.testing.assert_allclose(mesh.bounds, box.bounds, atol=1e-6)
    np.testing.assert_allclose(abs(mesh.to_trimesh().volume), box.volume, rtol=1e-5)


def test_gltf_scene_is_concatenated_with_node_transforms(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(
        trimesh.creation.box(extents=(1, 1, 1)),
        node_name="a",
        transform=trimesh.transformations.translation_matrix([5.0, 0.5, 0.0]),
    )
    rot = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])
    rot[:3, 3] = [0.0, 0.5, -3.0]
    scene.add_geometry(trimesh.creation.box(extents=(2, 1, 0.5)), node_name="b", transform=rot)
    for suffix in (".glb", ".gltf"):
        path = tmp_path / f"scene{suffix}"
        scene.export(path)
        mesh = load_mesh(path)
        assert len(mesh.faces) == 24
        np.testing.assert_allclose(mesh.bounds, [[-0.25, 0.0, -4.0], [5.5, 1.0, 0.5]], atol=1e-6)


def _write(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


BAD_INPUTS = {
    "empty.obj": "",
    "vertices_only.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "nan.obj": BOX_OBJ.replace("v 1 1 1", "v nan 1 1"),
    "inf.obj": BOX_OBJ.replace("v 1 1 1", "v inf 1 1"),
    "flat.obj": "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 2 3\nf 1 3 4\n",
    "zero_area.obj": BOX_OBJ.split("f ")[0] + "f 1 1 2\nf 3 3 3\nf 7 7 5\n",
    "garbage.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01\x02",
    "garbage.glb": b"glTF\x02\x00\x00\x00\xff\xff\xff\xff junk",
    "garbage.stl": b"\x00" * 80 + b"\xff\xff\xff\x7f" + b"\x01" * 20,
    "text.gltf": "{not json",
    "mesh.xyz": BOX_OBJ,
    "two_d.obj": "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n",
}


@pytest.mark.parametrize("name", sorted(BAD_INPUTS))
def test_bad_inputs_raise_one_line_error_naming_the_file(tmp_path, name):
    path = _write(tmp_path, name, BAD_INPUTS[name])
    with pytest.raises(HoigenError) as info:
        load_mesh(path)
    message = str(info.value)
    assert name in message and "\n" not in message
    assert info.value.path == path


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb"])
@pytest.mark.parametrize("value", [1e300, 1e30, 2e6, np.inf, -np.inf, np.nan])
def test_absurd_vertices_give_one_clear_line_and_no_warnings(tmp_path, suffix, value):
    box = trimesh.creation.box()
    box.vertices[3, 0] = value
    path = tmp_path / f"bad{suffix}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # trimesh's export of such numbers is not under test
        box.export(path)
    with warnings.catch_warnings(record=True) as caught, pytest.raises(HoigenError) as info:
        warnings.simplefilter("always")
        load_mesh(path)
    expected = "vertex coordinates are not finite or absurdly large (beyond 1,000,000 m)"
    assert str(info.value) == f"{path}: {expected}"
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("value", [1e300, np.nan])
def test_absurd_scene_transform_is_caught_without_warnings(tmp_path, value):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box(), transform=np.diag([value, value, 1.0, 1.0]))
    path = tmp_path / "scene.glb"
    scene.export(path)
    with warnings.catch_warnings(record=True) as caught, pytest.raises(HoigenError, match="absurdly large"):
        warnings.simplefilter("always")
        load_mesh(path)
    assert [str(w.message) for w in caught] == []


def test_far_but_plausible_mesh_loads(tmp_path):
    box = trimesh.creation.box()
    box.apply_translation([9e5, 0.5, -9e5])  # a big site in metres is still a mesh
    box.export(tmp_path / "far.obj")
    np.testing.assert_allclose(load_mesh(tmp_path / "far.obj").bounds, box.bounds)


def test_missing_file(tmp_path):
    with pytest.raises(HoigenError, match="not found") as info:
        load_mesh(tmp_path / "nope.obj")
    assert "nope.obj" in str(info.value)


_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
    st.integers(-3, 12).map(str),
    st.sampled_from(["", "x", "1e400", "-0", "1/2", "nan", "1,5"]),
)
_index = st.one_of(st.integers(-12, 15).map(str), st.sampled_from(["1/1", "2//3", "1/2/3", "0", "", "a"]))
_line = st.one_of(
    st.lists(_number, min_size=0, max_size=5).map(lambda xs: "v " + " ".join(xs)),
    st.lists(_index, min_size=0, max_size=5).map(lambda xs: "f " + " ".join(xs)),
    st.lists(_number, min_size=2, max_size=3).map(lambda xs: "vn " + " ".join(xs)),
    st.sampled_from(
        ["o part", "g group", "usemtl none", "mtllib missing.mtl", "s off", "# comment", "vt 0 1"]
    ),
    st.text(max_size=20),
)


def _mutate(text: str, edits: list[tuple[int, str]]) -> str:
    for pos, s in edits:
        pos %= max(1, len(text))
        text = text[:pos] + s + text[pos + 1 :]
    return text


_obj_text = st.one_of(
    st.lists(_line, max_size=30).map("\n".join),
    st.lists(st.tuples(st.integers(0, 10_000), st.text(max_size=3)), max_size=8).map(
        lambda e: _mutate(BOX_OBJ, e)
    ),
)

FUZZ_COUNT = {"tried": 0, "valid": 0, "rejected": 0}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_obj_text)
def test_fuzz_obj_reader_gives_a_mesh_or_hoigen_error(tmp_path, text):
    path = tmp_path / "fuzz.obj"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    FUZZ_COUNT["tried"] += 1
    try:
        mesh = load_mesh(path)
    except HoigenError as exc:
        FUZZ_COUNT["rejected"] += 1
        assert "fuzz.obj" in str(exc) and "\n" not in str(exc)
        return
    FUZZ_COUNT["valid"] += 1
    assert mesh.vertices.shape[1] == 3 and len(mesh.faces) > 0 and np.all(np.isfinite(mesh.vertices))
    assert mesh.faces.max() < len(mesh.vertices)


def test_fuzz_ran_enough_inputs():
    """Runs after the fuzz test (file order); reports its count."""
    print(f"OBJ fuzz: {FUZZ_COUNT}")
    assert FUZZ_COUNT["tried"] == 0 or FUZZ_COUNT["tried"] >= 100


def test_placement_matrix_yaw_and_scale():
    m = placement_matrix(1.0, 2.0, 90.0, 2.0)
    p = m @ [0.0, 0.0, 1.0, 1.0]  # the object's +Z front turns to +X (counter-clockwise from above)
    np.testing.assert_allclose(p, [3.0, 0.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(m @ [0.0, 1.0, 0.0, 1.0], [1.0, 2.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(parse_placement(" 1, 2, 90 ,2"), m)
    np.testing.assert_allclose(parse_placement("0,0,0"), np.eye(4))


@pytest.mark.parametrize("text", ["1,2", "1,2,3,4,5", "a,b,c", "1,2,nan", "1,2,3,0", "1,2,3,-1", ""])
def test_bad_placements(text):
    with pytest.raises(HoigenError):
        parse_placement(text)
