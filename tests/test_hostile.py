"""Hostile input: one known answer per crash class of issue 30, through the command line.

Each is the minimal input the fuzzing found; each must now give exit code 2, exactly one line on
stderr naming the file or field, and nothing written. Most run ``hoigen.cli.main`` in process; two
run the real ``hoigen`` executable. The server's classes are in ``test_serve.py``.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hoigen.cli import main
from hoigen.data.skeleton import body_motion_to_bvh
from hoigen.io.bvh import write_bvh
from hoigen.io.untrusted import check_path, json_depth, load_json

ROOM = Path(__file__).resolve().parents[1] / "src" / "hoigen" / "assets" / "room"
CHAIR = ROOM / "meshes" / "chair.obj"
DEEP = "[" * 100_000 + "]" * 100_000
HUGE_INT = "1" + "0" * 400  # parses as an int, then float() of it overflows
LONG_INT = "7" * 5000  # past Python's int-string limit


def tiny_bvh(path: Path) -> Path:
    """A real two-frame standing BVH of the body skeleton, written by the exporter."""
    with np.load(ROOM.parents[1] / "assets" / "skeleton.npz") as d:
        offsets = d["offsets"]
    rotations = np.broadcast_to(np.eye(3), (2, 22, 3, 3))
    return write_bvh(path, body_motion_to_bvh(np.array([[0, 0.9, 0]] * 2), rotations, offsets, 30.0))


def cli_error(capsys, *argv, words: tuple[str, ...] = ()) -> str:
    """Run the CLI in process; assert exit 2 and one stderr line holding ``words``; the line."""
    assert main([str(a) for a in argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def jobs_error(capsys, tmp_path, line: str, *words: str) -> str:
    """A jobs file of ``line`` (a chair beside it): exit 2, one line naming the line, no output."""
    (tmp_path / "chair.obj").write_bytes(CHAIR.read_bytes())
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(line + "\n")
    message = cli_error(capsys, "generate", "--jobs", jobs, "--out", tmp_path / "out", words=words)
    assert "jobs.jsonl:1" in message, message
    assert not (tmp_path / "out").exists()
    return message


def job(**fields) -> str:
    return json.dumps({"object": "chair.obj", **fields})


def scene_error(capsys, tmp_path, text: str, *words: str) -> str:
    """A scene file of ``text`` next to the room's meshes: exit 2, one line naming it, no output."""
    scene = tmp_path / "scene.json"
    scene.write_text(text)
    (tmp_path / "meshes").symlink_to(ROOM / "meshes")
    message = cli_error(capsys, "generate", "--scene", scene, "--out", tmp_path / "out", words=words)
    assert "scene.json" in message, message
    assert not (tmp_path / "out").exists()
    return message


def room(**changes) -> str:
    doc = json.loads((ROOM / "room.json").read_text())
    doc.update(changes)
    return json.dumps(doc)


# ----------------------------------------------------------------------------- JSON shape and size


def test_a_scene_nested_100000_deep(capsys, tmp_path):
    scene_error(capsys, tmp_path, '{"objects": ' + DEEP + "}", "100,001 levels deep")


@pytest.mark.slow  # 2 s: a fresh interpreter (the fast set is kept under a minute)
def test_a_jobs_line_nested_100000_deep_through_the_executable(tmp_path):
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text('{"object": "chair.obj", "start": ' + DEEP + "}\n")
    hoigen = Path(sys.executable).parent / "hoigen"
    r = subprocess.run(
        [hoigen, "generate", "--jobs", jobs, "--out", tmp_path / "out"], capture_output=True, text=True
    )
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert "jobs.jsonl:1" in r.stderr and "levels deep" in r.stderr
    assert not (tmp_path / "out").exists()


def test_an_integer_of_5000_digits(capsys, tmp_path):
    jobs_error(capsys, tmp_path, f'{{"object": "chair.obj", "seed": {LONG_INT}}}', "5,000 digits")


def test_an_integer_past_the_float_range_where_a_coordinate_goes(capsys, tmp_path):
    jobs_error(capsys, tmp_path, f'{{"object": "chair.obj", "start": [{HUGE_INT}, 0, 0]}}', "401 digits")
    (tmp_path / "b").mkdir()
    text = room(start=["HUGE", 3, 180]).replace('"HUGE"', HUGE_INT)
    scene_error(capsys, tmp_path / "b", text, "401 digits")


def test_a_float_literal_past_the_float_range(capsys, tmp_path):
    jobs_error(capsys, tmp_path, '{"object": "chair.obj", "placement": [1e400, 0, 0]}', "1e400")


# ------------------------------------------------------------------------------------- wrong types


@pytest.mark.parametrize("action", [["sit"], {"a": 1}])
def test_an_action_that_is_no_string(capsys, tmp_path, action):
    jobs_error(capsys, tmp_path, job(action=action), "unknown action")


@pytest.mark.parametrize("guidance", ["x", [1]])
def test_a_milestone_guidance_that_is_no_number(capsys, tmp_path, guidance):
    jobs_error(capsys, tmp_path, job(milestone_guidance=guidance), "milestone guidance must be a number")


def test_a_start_pose_that_is_no_path(capsys, tmp_path):
    jobs_error(capsys, tmp_path, job(start_pose=1), "start_pose must be a file path")


# -------------------------------------------------------------------------------------------- paths


def test_a_nul_byte_in_a_mesh_path_or_an_object_name(capsys, tmp_path):
    jobs_error(capsys, tmp_path, job(object="ch\u0000air.obj"), "object", "control character", "\\x00")
    (tmp_path / "b").mkdir()
    doc = json.loads(room())
    doc["objects"][0]["mesh"] = "meshes/ch\u0000air.obj"
    scene_error(capsys, tmp_path / "b", json.dumps(doc), "the mesh", "control character")
    (tmp_path / "c").mkdir()
    doc["objects"][0] = {**doc["objects"][1], "name": "so\u0000fa"}
    scene_error(capsys, tmp_path / "c", json.dumps(doc), "object name", "\\x00")


def test_a_300_character_mesh_path_object_name_or_job_id(capsys, tmp_path):
    jobs_error(capsys, tmp_path, job(object="c" * 300 + ".obj"), "has a name of 304 bytes")
    jobs_error(capsys, tmp_path, job(id="j" * 300), "id must be text of 1 to 200 bytes")
    (tmp_path / "b").mkdir()
    doc = json.loads(room())
    doc["objects"][0]["name"] = "n" * 300
    scene_error(capsys, tmp_path / "b", json.dumps(doc), "object name", "must be 1-64")


def test_a_newline_in_a_name_gives_one_line(capsys, tmp_path):
    message = jobs_error(capsys, tmp_path, job(object="a\nb.obj"), "control character")
    assert "a\\nb.obj" in message
    jobs_error(capsys, tmp_path, job(id="x\ny"), "control character")
    doc = json.loads(room())
    doc["tasks"] = ["sit:no\nsuch"]
    (tmp_path / "b").mkdir()
    scene_error(capsys, tmp_path / "b", json.dumps(doc), "no\\nsuch")


# -------------------------------------------------------------------------------------------- seeds


def test_a_seed_past_what_torch_takes(capsys, tmp_path):
    seed = 2**64
    cli_error(capsys, "generate", "--object", CHAIR, "--seed", seed, "--out", tmp_path / "o", words=("seed",))
    assert not (tmp_path / "o").exists()
    jobs_error(capsys, tmp_path, job(seed=seed), "seed must be a whole number in [0, 18446744073709551615]")


def test_the_largest_seed_torch_takes_is_taken():
    import torch

    from hoigen.diffusion import MAX_SEED, SamplingOptions

    torch.Generator().manual_seed(SamplingOptions(seed=MAX_SEED).seed)
    with pytest.raises((RuntimeError, ValueError, OverflowError)):
        torch.Generator().manual_seed(MAX_SEED + 1)


# -------------------------------------------------------------------------------------- BVH numbers


@pytest.mark.slow  # 1.5 s: a fresh interpreter (the fast set is kept under a minute)
def test_a_bvh_frame_time_of_1e_minus_320_through_the_executable(tmp_path):
    pose = tiny_bvh(tmp_path / "pose.bvh")
    pose.write_text(re.sub(r"Frame Time: .*", "Frame Time: 1e-320", pose.read_text()))
    hoigen = Path(sys.executable).parent / "hoigen"
    argv = [hoigen, "generate", "--object", CHAIR, "--start-pose", pose, "--out", tmp_path / "out"]
    r = subprocess.run(argv, capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert "pose.bvh" in r.stderr and "Frame Time '1e-320' is outside" in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_bvh_rotation_of_1e300_is_refused_as_a_start_pose(capsys, tmp_path):
    pose = tiny_bvh(tmp_path / "pose.bvh")
    head, motion = pose.read_text().split("Frame Time:")
    rows = motion.splitlines()
    rows[1] = " ".join(rows[1].split()[:3] + ["1e300"] + rows[1].split()[4:])
    pose.write_text(head + "Frame Time:" + "\n".join(rows) + "\n")
    argv = ("generate", "--object", CHAIR, "--start-pose", pose, "--out", tmp_path / "out")
    cli_error(capsys, *argv, words=("pose.bvh", "beyond +-1e+06", "frame 0, channel 3"))
    assert not (tmp_path / "out").exists()


def test_the_tiny_bvh_is_a_valid_start_pose(tmp_path):
    """The known answers above fail on their one mutation, not on the file they start from."""
    from hoigen.pipeline.request import start_pose_features

    assert np.isfinite(start_pose_features(tiny_bvh(tmp_path / "pose.bvh"))).all()


# ------------------------------------------------------------------------------ the loader itself


def test_json_depth_counts_no_brackets_inside_strings():
    assert json_depth(b'{"a": "[[[[\\"[[", "b": [[1]]}') == 3
    assert json_depth(b'["\\\\", [[]]]') == 3  # an escaped backslash ends before the quote
    assert json_depth(b"") == 0


def test_load_json_keeps_valid_documents_as_json_does():
    text = (ROOM / "room.json").read_text()
    assert load_json(text, "room") == json.loads(text)
    assert load_json('{"seed": 18446744073709551615, "x": -1.5e300}', "x") == {
        "seed": 2**64 - 1, "x": -1.5e300,
    }  # fmt: skip


@pytest.mark.parametrize("text", ["[NaN]", "[Infinity]", "[-Infinity]", "[1e400]", "[-1e999]"])
def test_load_json_refuses_what_is_no_finite_number(text):
    from hoigen.errors import HoigenError

    with pytest.raises(HoigenError, match="refused"):
        load_json(text, "x")


def test_check_path_refuses_before_any_filesystem_call():
    from hoigen.errors import HoigenError

    for bad in ["", "a\x00b", "a\rb", "\ud800.obj", "d/" + "x" * 256, "x/" * 2100, 1, None]:
        with pytest.raises(HoigenError):
            check_path(bad, "mesh")
    assert check_path("meshes/chair.obj", "mesh") == Path("meshes/chair.obj")


# --------------------------------------------------------------- found since (the fuzz and probes)


def test_a_start_pose_or_jobs_file_that_never_ends(capsys, tmp_path):
    """/dev/zero or a FIFO where a file goes: refused before any read (they never end, or block)."""
    import os

    jobs_error(capsys, tmp_path, job(start_pose="/dev/zero"), "/dev/zero", "not a regular file")
    os.mkfifo(tmp_path / "fifo.bvh")
    jobs_error(capsys, tmp_path, job(start_pose="fifo.bvh"), "fifo.bvh", "not a regular file")
    cli_error(
        capsys, "generate", "--jobs", "/dev/zero", "--out", tmp_path / "o", words=("not a regular file",)
    )
    argv = ("generate", "--object", CHAIR, "--start-pose", tmp_path, "--out", tmp_path / "o")
    cli_error(capsys, *argv, words=("not a regular file",))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "flag,value,words",
    [
        ("--hold-seconds", "1e308", "the hold must be 0-60 s"),  # overflowed the server's frame limit
        ("--steps", "100000", "steps must be a whole number in [1, 1000]"),  # the sampler's ValueError
        ("--goal", "0,0,0,1e300", "goal must be within +-10000"),
        ("--object-pose", "0,0,1e300", "placement must be within +-10000"),
    ],
)
def test_numbers_past_what_the_chain_takes(capsys, tmp_path, flag, value, words):
    argv = ("generate", "--object", CHAIR, f"{flag}={value}", "--out", tmp_path / "o")
    cli_error(capsys, *argv, words=(words,))
    assert not (tmp_path / "o").exists()


def test_a_300_character_output_folder_or_viewer_folder(capsys, tmp_path):
    out = tmp_path / ("o" * 300)
    cli_error(capsys, "generate", "--object", CHAIR, "--out", out, words=("output folder", "300 bytes"))
    cli_error(capsys, "view", out, words=("300 bytes",))


def test_a_glb_scene_node_with_a_nan_transform(capsys, tmp_path):
    import trimesh

    from hoigen.io.mesh import load_mesh

    scene = trimesh.Scene()
    bad = np.eye(4)
    bad[0, 3] = np.nan
    scene.add_geometry(load_mesh(CHAIR).to_trimesh(), node_name="chair", geom_name="chair", transform=bad)
    path = tmp_path / "scene.glb"
    path.write_bytes(scene.export(file_type="glb"))
    cli_error(
        capsys, "generate", "--scene", path, "--out", tmp_path / "o", words=("transform is not finite",)
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "column,value,words",
    [(0, "9000", "moves at"), (None, None, "reach")],
    ids=["a 90 km jump between the first frames", "offsets in millimetres"],
)
def test_a_start_pose_that_is_no_human_pose(capsys, tmp_path, column, value, words):
    """Finite and in bounds, yet no body: a jump of the root between the first two frames, or a
    skeleton a thousand times too big; the chain would start from garbage."""
    pose = tiny_bvh(tmp_path / "pose.bvh")
    head, motion = pose.read_text().split("Frame Time:")
    rows = motion.splitlines()
    if column is not None:
        values = rows[2].split()
        values[column] = value
        rows[2] = " ".join(values)
    else:
        head = re.sub(r"OFFSET (\S+) (\S+) (\S+)", lambda m: "OFFSET " + " ".join(
            f"{float(v) * 1000:g}" for v in m.groups()), head)  # fmt: skip
    pose.write_text(head + "Frame Time:" + "\n".join(rows) + "\n")
    argv = ("generate", "--object", CHAIR, "--start-pose", pose, "--out", tmp_path / "out")
    cli_error(capsys, *argv, words=("pose.bvh", words))
    assert not (tmp_path / "out").exists()


def test_a_gltf_whose_buffer_is_a_fifo_or_a_device(capsys, tmp_path):
    """A buffer in the mesh's folder that is a FIFO would block the read forever; one outside it
    (/dev/zero) is trimesh's own refusal."""
    import os

    os.mkfifo(tmp_path / "buffer.bin")
    doc = {
        "asset": {"version": "2.0"}, "buffers": [{"uri": "buffer.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "max": [1, 1, 0], "min": [0, 0, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}], "scene": 0,
    }  # fmt: skip
    mesh = tmp_path / "m.gltf"
    for uri, words in (("buffer.bin", "not a regular file"), ("/dev/zero", "escapes")):
        doc["buffers"][0]["uri"] = uri
        mesh.write_text(json.dumps(doc))
        cli_error(capsys, "generate", "--object", mesh, "--out", tmp_path / "o", words=("m.gltf", words))
    cli_error(capsys, "generate", "--object", "/dev/zero", "--out", tmp_path / "o", words=("not a file",))
    assert not (tmp_path / "o").exists()
