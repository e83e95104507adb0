"""The OBJ reader without trimesh: the arrays trimesh gives, every corner form, polygons, negative
indices, and malformed lines reported by number."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from hoigen.errors import HoigenError
from hoigen.io.obj import read_obj

ROOM_MESHES = Path(__file__).resolve().parents[1] / "src" / "hoigen" / "assets" / "room" / "meshes"
SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"


def _read(tmp_path, text: str):
    path = tmp_path / "m.obj"
    path.write_bytes(text.encode())
    return read_obj(path)


def _same_as_trimesh(path: Path) -> None:
    ours, theirs = read_obj(path), trimesh.load(path, process=False)
    np.testing.assert_array_equal(ours.vertices, theirs.vertices)
    np.testing.assert_array_equal(ours.faces, theirs.faces)


@pytest.mark.parametrize("name", sorted(p.name for p in ROOM_MESHES.glob("*.obj")))
def test_the_bundled_meshes_read_as_trimesh_reads_them(name):
    _same_as_trimesh(ROOM_MESHES / name)


@pytest.mark.slow
def test_every_data_mesh_reads_as_trimesh_reads_it(samp_dir, objects_dir):
    files = sorted(samp_dir.glob("*/object.obj")) + sorted(objects_dir.glob("*/object.obj"))
    assert len(files) > 200
    for path in files:
        _same_as_trimesh(path)


@pytest.mark.parametrize(
    "corners", ["1 2 3", "1/1 2/2 3/3", "1//1 2//2 3//3", "1/1/1 2/2/2 3/3/3", "1/1 2//2 3/3/3"]
)
def test_every_corner_form_gives_the_vertex(tmp_path, corners):
    m = _read(tmp_path, SQUARE + f"vt 0 0\nvn 0 0 1\nf {corners}\n")
    assert m.faces.tolist() == [[0, 1, 2]]


def test_polygons_fan_from_their_first_corner_in_file_order(tmp_path):
    m = _read(tmp_path, SQUARE + "v 0.5 2 0\nf 1 2 3 4\nf 1 2 3\nf 1 2 3 5 4\n")
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 1, 2], [0, 2, 4], [0, 4, 3]]


def test_negative_indices_count_back_from_the_vertices_so_far(tmp_path):
    m = _read(tmp_path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\nv 0 1 0\nf -4/1 -2//1 -1\n")
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_extra_vertex_numbers_comments_groups_crlf_and_indents(tmp_path):
    text = "# a comment\r\no thing\r\n  v 0 0 0 1\r\nv 1 0 0 0.5 0.5 0.5\r\n\tv 1 1 0\r\n"
    text += "g g\r\ns off\r\nf 1 2 3\r\n"
    m = _read(tmp_path, text)
    np.testing.assert_array_equal(m.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    assert m.faces.tolist() == [[0, 1, 2]]


def test_a_file_without_faces_reads_as_no_faces(tmp_path):
    m = _read(tmp_path, SQUARE)
    assert m.faces.shape == (0, 3) and m.vertices.shape == (4, 3)


@pytest.mark.parametrize(
    "text,words",
    [
        (SQUARE + "v 1 x 2\nf 1 2 3\n", ("line 5", "'v 1 x 2'", "must be numbers")),
        (SQUARE + "v 1 2\nf 1 2 3\n", ("line 5", "needs 3 coordinates")),
        (SQUARE + "f 1 2 3\nf 1 2\n", ("line 6", "at least 3 corners")),
        (SQUARE + "f 1 /2 3\n", ("line 5", "vertex numbers")),
        (SQUARE + "f 1 2 three\n", ("line 5", "vertex numbers")),
        (SQUARE + "f 0 1 2\n", ("vertex 0",)),
        (SQUARE + "f -5 1 2\n", ("before the first vertex",)),
    ],
    ids=["a word", "two coordinates", "two corners", "no vertex", "a word corner", "zero", "before"],
)
def test_a_malformed_line_is_named_by_number(tmp_path, text, words):
    with pytest.raises(HoigenError) as e:
        _read(tmp_path, text)
    message = str(e.value)
    assert len(message.splitlines()) == 1 and "m.obj" in message
    for w in words:
        assert w in message, message


def test_an_index_past_the_last_vertex_is_load_meshs_error(tmp_path):
    from hoigen.io.mesh import load_mesh

    for last in ("5", "9" * 40):
        (tmp_path / "m.obj").write_text(SQUARE + f"f 1 2 {last}\n")
        with pytest.raises(HoigenError, match="m.obj: the mesh has face indices outside its vertex list"):
            load_mesh(tmp_path / "m.obj")
