"""Reading any room: up axis, units and floor detected (or given), one-line errors, scan-like meshes."""

from __future__ import annotations

import numpy as np
import pytest

from hoigen.cli import main
from hoigen.errors import HoigenError
from hoigen.geometry.affordances import find_affordances
from hoigen.io.mesh import UP_AXES
from hoigen.io.room import detect_frame, read_room

trimesh = pytest.importorskip("trimesh")

from test_affordances import box_chair, box_room  # noqa: E402

# world -> file: Z up (x, y, z) -> (x, -z, y), centimetres, millimetres, the floor 1.3 m up
VARIANTS = {
    "z_up": (np.linalg.inv(UP_AXES["z"]), "Z up (detected), metres (detected), floor at 0.0 m"),
    "cm": (np.diag([100.0, 100.0, 100.0, 1.0]), "Y up (detected), centimetres (detected), floor at 0.0 cm"),
    "mm_z": (np.diag([1e3, 1e3, 1e3, 1.0]) @ np.linalg.inv(UP_AXES["z"]), "Z up (detected), millimetres"),
    "floor_1.3": (np.array([[1, 0, 0, 0], [0, 1, 0, 1.3], [0, 0, 1, 0], [0, 0, 0, 1.0]]), "floor at 1.3 m"),
}


def _write(mesh, path, file_from_world=None):
    """Write ``mesh`` moved by ``file_from_world`` (4, 4) to ``path`` (a binary PLY holds float32)."""
    m = mesh.copy()
    if file_from_world is not None:
        m.apply_transform(file_from_world)
    if path.suffix == ".ply":
        path.write_bytes(trimesh.exchange.ply.export_ply(m, encoding="binary", include_attributes=False))
    else:
        m.export(str(path))
    return path


@pytest.fixture(scope="module")
def room_mesh():
    return box_room()[0]


@pytest.fixture(scope="module")
def base_room(room_mesh, tmp_path_factory):
    return read_room(_write(room_mesh, tmp_path_factory.mktemp("base") / "base.ply"))


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_axes_units_and_floor_detected(room_mesh, base_room, tmp_path, variant):
    """Each variant reads back to the same world vertices (to 1 micrometre): the same affordances."""
    file_from_world, described = VARIANTS[variant]
    base = base_room
    room = read_room(_write(room_mesh, tmp_path / f"{variant}.ply", file_from_world))
    assert described in room.describe()
    assert room.describe().endswith(f"(detected), {len(room_mesh.faces):,} faces")
    assert np.abs(room.vertices - base.vertices).max() <= 1e-6
    assert room.file_to_world == pytest.approx(np.linalg.inv(file_from_world), abs=1e-6)


def test_describe_line(room_mesh, tmp_path):
    cm_z = np.diag([100.0, 100.0, 100.0, 1.0]) @ np.linalg.inv(UP_AXES["z"]) @ VARIANTS["floor_1.3"][0]
    room = read_room(_write(room_mesh, tmp_path / "room.ply", cm_z))
    assert room.describe() == (
        f"room.ply: Z up (detected), centimetres (detected), floor at 130.0 cm (detected), "
        f"{len(room_mesh.faces):,} faces"
    )
    given = read_room(tmp_path / "room.ply", up_axis="z", units="cm")
    assert "Z up (given), centimetres (given)" in given.describe()
    assert np.array_equal(given.vertices, room.vertices)


@pytest.mark.parametrize("units, scale", [("m", 1.0), ("cm", 100.0), ("mm", 1000.0)])
def test_single_chair_frame(units, scale):
    """A lone chair, Z up, in each unit: its backrest outweighs its seat in face area, yet the seat
    vote finds +Z up; the height gives the units; no floor: it stands on its lowest point."""
    chair = box_chair()
    chair.apply_transform(np.diag([scale, scale, scale, 1.0]) @ np.linalg.inv(UP_AXES["z"]))
    frame = detect_frame(chair.vertices, chair.faces)
    assert (frame.up_axis, frame.units, frame.has_floor) == ("z", units, False)
    upright = detect_frame(box_chair().vertices, box_chair().faces)
    assert (upright.up_axis, upright.units) == ("y", "m")


def test_single_object_up_axis_from_its_ground_plane():
    from hoigen.io.room import object_up_axis

    chair = box_chair()  # standing on y = 0
    z_up = chair.vertices @ np.linalg.inv(UP_AXES["z"])[:3, :3].T  # standing on z = 0
    assert object_up_axis(chair.vertices) == ("y", "detected")
    assert object_up_axis(z_up) == ("z", "detected")
    assert object_up_axis(z_up * 100.0) == ("z", "detected")  # in centimetres too
    assert object_up_axis(z_up, "y") == ("y", "given")
    centred = chair.vertices - chair.vertices.mean(axis=0)  # on no plane: +Y, the convention
    assert object_up_axis(centred) == ("y", "detected")


def test_single_object_up_axis_on_every_furniture_mesh(objects_dir):
    from hoigen.io.mesh import load_mesh
    from hoigen.io.room import object_up_axis

    to_file = np.linalg.inv(UP_AXES["z"])[:3, :3]
    paths = sorted(objects_dir.glob("*/object.obj"))
    assert len(paths) > 100
    for path in paths:
        v = np.asarray(load_mesh(path).vertices)
        assert object_up_axis(v)[0] == "y", path.parent.name
        assert object_up_axis(v @ to_file.T)[0] == "z", path.parent.name


def test_given_frame_wins():
    chair = box_chair()
    frame = detect_frame(chair.vertices, chair.faces, up_axis="z", units="mm")
    assert (frame.up_axis, frame.up_source, frame.units, frame.units_source) == ("z", "given", "mm", "given")


@pytest.mark.slow
def test_variants_give_the_same_affordances(room_mesh, tmp_path):
    base = read_room(_write(room_mesh, tmp_path / "base.ply"))
    ref = find_affordances(base.vertices, base.faces)
    for variant, (file_from_world, _) in VARIANTS.items():
        room = read_room(_write(room_mesh, tmp_path / f"{variant}.glb", file_from_world))
        found = find_affordances(room.vertices, room.faces)
        assert [a.action for a in found.items] == [a.action for a in ref.items]
        for a, b in zip(found.items, ref.items, strict=True):
            assert np.abs(a.position - b.position).max() <= 1e-3
            assert abs(np.degrees(a.yaw - b.yaw) + 180) % 360 - 180 == pytest.approx(0.0, abs=0.1)


@pytest.mark.slow  # 1-2 s: a subdivided room (the fast set is kept under a minute)
def test_scan_like_room_still_works(room_mesh, tmp_path):
    """Holes (5 % of the faces dropped), every face with its own vertices, no normals, subdivided."""
    v, f = trimesh.remesh.subdivide_to_size(room_mesh.vertices, room_mesh.faces, max_edge=0.3)
    f = f[np.random.default_rng(0).random(len(f)) >= 0.05]
    scan = trimesh.Trimesh(v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3), process=False)
    room = read_room(_write(scan, tmp_path / "scan.ply"))
    assert "Y up (detected), metres (detected), floor at 0.0 m" in room.describe()
    found = find_affordances(room.vertices, room.faces)
    assert found.of("lie") and found.of("sit")
    assert any(np.linalg.norm(a.position[[0, 2]] - [-0.9, 0.4]) < 0.1 and a.backrest for a in found.of("sit"))


def _one_line_error(capsys, path, argv) -> str:
    out = path.parent / "top.png"
    assert main(["room", "show", str(path), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("hoigen: error: ") and str(path) in err
    assert not out.exists() and not any(p.name.startswith(".top") for p in path.parent.iterdir())
    return err


def test_bad_inputs_one_line_errors(tmp_path, capsys, monkeypatch):
    # empty
    empty = tmp_path / "empty.ply"
    empty.write_text("ply\nformat ascii 1.0\nelement vertex 0\nelement face 0\nend_header\n")
    with pytest.raises(HoigenError, match="empty.ply"):
        read_room(empty)
    _one_line_error(capsys, empty, [])
    # non-finite
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv nan 0 1\nv 0 1 0\nf 1 2 3\nf 1 2 4\n")
    assert "not finite" in _one_line_error(capsys, nan, [])
    # no floor: no face within 10 degrees of level under either up axis
    tet = trimesh.creation.icosahedron()
    tet.apply_transform(trimesh.transformations.rotation_matrix(0.3, [1, 2, 3]))
    tilted = _write(tet, tmp_path / "tilted.ply")
    assert "no floor found" in _one_line_error(capsys, tilted, [])
    # too large: 100 m across (in metres, as given: read as centimetres it would be a 1 m object), or
    # too many faces
    big = trimesh.util.concatenate([trimesh.creation.box((100.0, 0.1, 100.0)), box_chair()])
    assert "at most 25 m" in _one_line_error(capsys, _write(big, tmp_path / "big.ply"), ["--units", "m"])
    monkeypatch.setattr("hoigen.io.room.MAX_ROOM_FACES", 10)
    assert "faces; at most 10" in _one_line_error(capsys, _write(box_chair(), tmp_path / "c.ply"), [])
    # unsupported suffix
    stl = _write(box_chair(), tmp_path / "chair.stl")
    assert "unsupported room format" in _one_line_error(capsys, stl, [])


@pytest.mark.slow  # 1-2 s: the command draws its picture (the fast set is kept under a minute)
def test_room_show_cli(room_mesh, tmp_path, capsys):
    path = _write(room_mesh, tmp_path / "room.glb", VARIANTS["cm"][0])
    out = tmp_path / "top.png"
    assert main(["room", "show", str(path), "--out", str(out), "--units", "cm"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("room.glb: Y up (detected), centimetres (given)")
    assert lines[1].lstrip().startswith("1 ") and "facing" in lines[1]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_room_benchmark_one_room(objects_dir, tmp_path):
    """The detection benchmark end to end on one room: every variant read back, the report written."""
    from hoigen.eval.rooms import VARIANTS as ROOM_VARIANTS
    from hoigen.eval.rooms import evaluate_rooms

    report = evaluate_rooms(objects_dir, tmp_path, 1, seed=3, progress=False)
    assert set(report["variants"]) == set(ROOM_VARIANTS)
    assert report["variants"]["base"]["fp_under_table"] == 0 and report["variants"]["base"]["fp_shelf"] == 0
    assert report["invariance"]["z_up"]["within_1mm_0.1deg"] == report["invariance"]["z_up"]["goals"]
    assert {p.name for p in tmp_path.iterdir()} == {"rooms.md", "summary.json", "rooms_top.png"}
