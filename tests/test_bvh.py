"""BVH reader/writer: a synthetic file with mixed channel orders, scipy as the Euler oracle, round
trips (synthetic and a real SAMP clip), every bad-input case, and a hypothesis fuzz of the reader."""

import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hoigen.errors import HoigenError
from hoigen.geometry.kinematics import forward_kinematics
from hoigen.geometry.rotations import euler_to_mat
from hoigen.io.bvh import Bvh, read_bvh, unwrap_euler, write_bvh

# root: position channels interleaved with rotations; Leg: a 6-channel non-root joint; End Sites on leaves
HEADER = """HIERARCHY
ROOT Hips
{
\tOFFSET 0.5 0 0
\tCHANNELS 6 Zrotation Xposition Yrotation Yposition Xrotation Zposition
\tJOINT Chest
\t{
\t\tOFFSET 0 0.3 0.01
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tJOINT Head
\t\t{
\t\t\tOFFSET 0 0.25 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 0.1 0
\t\t\t}
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 0.1 -0.1 0
\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\t\tJOINT Foot
\t\t{
\t\t\tOFFSET 0 -0.4 0
\t\t\tCHANNELS 3 Yrotation Xrotation Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 0 0.1
\t\t\t}
\t\t}
\t}
}
"""
NAMES = ["Hips", "Chest", "Head", "Leg", "Foot"]
PARENTS = [-1, 0, 1, 0, 3]
C = 21


def _motion(T=4, seed=0):
    rng = np.random.default_rng(seed)
    m = np.round(rng.uniform(-170, 170, size=(T, C)), 4)
    m[:, [1, 3, 5]] = np.round(rng.normal(size=(T, 3)), 4)  # root positions
    m[:, 12:15] = np.round(rng.normal(scale=0.1, size=(T, 3)), 4)  # Leg positions
    return m


def _text(motion, frames=None, frame_time="0.04", newline="\n"):
    rows = [" ".join(repr(float(v)) for v in r) for r in motion]
    body = f"MOTION\nFrames: {len(motion) if frames is None else frames}\nFrame Time: {frame_time}\n"
    return (HEADER + body + "\n".join(rows) + "\n").replace("\n", newline)


def _write(tmp_path, text, name="clip.bvh"):
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def _fk(bvh):
    return forward_kinematics(bvh.parents, bvh.local_translations(), bvh.local_rotations())


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_read_synthetic(tmp_path, newline):
    m = _motion()
    b = read_bvh(_write(tmp_path, _text(m, newline=newline)))
    assert b.names == NAMES and b.parents.tolist() == PARENTS
    assert b.num_frames == 4 and b.fps == 25.0 and b.motion.shape == (4, C)
    np.testing.assert_array_equal(b.motion, m)
    np.testing.assert_array_equal(b.offsets[1], [0, 0.3, 0.01])
    assert b.channels[0] == ["Zrotation", "Xposition", "Yrotation", "Yposition", "Xrotation", "Zposition"]
    assert [e is None for e in b.end_sites] == [True, True, False, True, False]
    np.testing.assert_array_equal(b.end_sites[4], [0, 0, 0.1])


def test_rotations_and_translations_against_scipy(tmp_path):
    m = _motion(T=6, seed=1)
    b = read_bvh(_write(tmp_path, _text(m)))
    rot, trans = b.local_rotations(), b.local_translations()
    # file order: Hips 0-5 (Z . Y . X .), Chest 6-8, Head 9-11, Leg 12-17 (positions 12-14), Foot 18-20
    rot_cols = {0: ("ZYX", [0, 2, 4]), 1: ("XYZ", [6, 7, 8]), 2: ("ZXY", [9, 10, 11])}
    rot_cols.update({3: ("ZYX", [15, 16, 17]), 4: ("YXZ", [18, 19, 20])})
    for j, (order, cols) in rot_cols.items():
        ref = Rotation.from_euler(order, m[:, cols], degrees=True).as_matrix()  # upper case = intrinsic
        np.testing.assert_allclose(rot[:, j], ref, atol=1e-12)
    np.testing.assert_allclose(trans[:, 0], m[:, [1, 3, 5]])  # root: absolute positions, OFFSET replaced
    np.testing.assert_allclose(trans[:, 1], np.broadcast_to([0, 0.3, 0.01], (6, 3)))
    np.testing.assert_allclose(trans[:, 3], m[:, 12:15])


def test_round_trip_synthetic(tmp_path):
    m = _motion(T=5, seed=2)
    a = read_bvh(_write(tmp_path, _text(m)))
    a.motion = a.motion + np.random.default_rng(3).uniform(
        -1e-3, 1e-3, a.motion.shape
    )  # more than 4 decimals
    out = write_bvh(tmp_path / "out.bvh", a)
    b = read_bvh(out)
    assert b.names == a.names and b.channels == a.channels and b.parents.tolist() == PARENTS
    np.testing.assert_allclose(b.offsets, a.offsets)
    np.testing.assert_allclose(b.end_sites[2], a.end_sites[2])
    np.testing.assert_allclose(b.motion, a.motion, atol=0.5e-4 + 1e-12)
    assert not np.array_equal(b.motion, a.motion)  # it really was rounded
    pa, _ = _fk(a)
    pb, _ = _fk(b)
    np.testing.assert_allclose(pb, pa, atol=1e-4)
    assert sorted(os.listdir(tmp_path)) == ["clip.bvh", "out.bvh"]  # no temporary file left


def test_writer_formats_and_replaces_atomically(tmp_path):
    b = Bvh(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1.5, 0]], [["Yposition", "Xrotation"], ["Zrotation"]],
            [None, None], 1 / 30, [[1.5, -0.00001, 2.0]])  # fmt: skip
    target = tmp_path / "m.bvh"
    target.write_text("old")
    write_bvh(target, b)
    text = target.read_text()
    assert text.splitlines()[-1] == "1.5 0 2"  # trailing zeros dropped, -0 written as 0
    assert "OFFSET 0 1.5 0" in text and "Frame Time: 0.033333333" in text
    assert read_bvh(target).fps == 30.0
    b.motion[0, 0] = np.nan
    with pytest.raises(ValueError):
        write_bvh(target, b)
    assert target.read_text() == text and os.listdir(tmp_path) == ["m.bvh"]


def test_writer_reorders_non_depth_first_joints(tmp_path):
    # topological but not depth-first: a, b(a), c(a), d(b)
    rng = np.random.default_rng(4)
    xyz = ["Xrotation", "Yrotation", "Zrotation"]
    sites = [None, None, [0, 1, 0], [0, 0, 1]]
    b = Bvh(
        ["a", "b", "c", "d"],
        [-1, 0, 0, 1],
        rng.normal(size=(4, 3)),
        [xyz] * 4,
        sites,
        0.1,
        rng.uniform(-90, 90, (3, 12)),
    )
    c = read_bvh(write_bvh(tmp_path / "r.bvh", b, precision=8))
    assert c.names == ["a", "b", "d", "c"] and c.parents.tolist() == [-1, 0, 1, 0]
    np.testing.assert_allclose(_fk(c)[0], _fk(b)[0][:, [0, 1, 3, 2]], atol=1e-6)


@pytest.mark.parametrize("order", ["YZX", "ZYX", "XYZ"])
def test_from_rotations_unwraps_and_reproduces(tmp_path, order):
    T = 120
    t = np.linspace(0, 1, T)
    # a spin through 720 deg about the first axis, a swing through +-180 deg about the middle axis (through
    # gimbal lock at +-90 deg, where the canonical solution flips by 180 deg), and a small wobble
    spin = Rotation.from_euler(order[0], 4 * np.pi * t[:, None]).as_matrix()
    swing = Rotation.from_euler(order[1], np.pi * np.sin(2 * np.pi * t)[:, None]).as_matrix()
    wobble = Rotation.from_rotvec(0.3 * np.stack([np.sin(7 * t), np.cos(5 * t), t], -1)).as_matrix()
    local = np.stack([spin @ wobble, swing, wobble], axis=1)  # (T, 3, 3, 3)
    root = np.stack([t, 0.9 + 0 * t, -t], -1)
    b = Bvh.from_rotations(
        ["r", "a", "b"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 0.5, 0]], local, root, 30, order
    )
    assert b.channels[0][:3] == ["Xposition", "Yposition", "Zposition"] and len(b.channels[1]) == 3
    assert b.end_sites[2] is not None and b.end_sites[0] is None
    assert np.abs(np.diff(b.motion, axis=0)).max() < 20.0  # degrees per frame: no 360 or 180 flips
    assert np.abs(b.motion[:, 3:6]).max() > 360  # the spin is really unwrapped
    np.testing.assert_allclose(b.local_rotations(), local, atol=1e-9)
    c = read_bvh(write_bvh(tmp_path / "f.bvh", b))
    np.testing.assert_allclose(c.local_translations()[:, 0], root, atol=0.5e-4)
    np.testing.assert_allclose(_fk(c)[0], _fk(b)[0], atol=1e-4)


def test_unwrap_euler_keeps_rotations():
    eul = np.random.default_rng(5).uniform(-np.pi, np.pi, size=(50, 4, 3))
    for order in ("YZX", "XZY"):
        out = unwrap_euler(eul, order)
        np.testing.assert_allclose(euler_to_mat(out, order), euler_to_mat(eul, order), atol=1e-12)


# ------------------------------------------------------------------------------------- bad input

GOOD = _text(_motion(T=3))
BAD_CASES = {
    "empty": "",
    "binary": b"\x00\xff\xfe BVH \x89PNG",
    "truncated_header": GOOD[: GOOD.index("JOINT Leg")],
    "truncated_motion": GOOD[:-25],
    "missing_motion": HEADER,
    "missing_frame_time": HEADER + "MOTION\nFrames: 3\n",
    "extra_value_in_frame": GOOD[:-1] + " 1.0\n",
    "frame_count_mismatch": GOOD.replace("Frames: 3", "Frames: 5"),
    "nan_value": GOOD[: GOOD.rindex(" ")] + " nan\n",
    "inf_value": GOOD[: GOOD.rindex(" ")] + " -inf\n",
    "huge_value": GOOD[: GOOD.rindex(" ")] + " 1e999\n",
    "non_numeric_value": GOOD[: GOOD.rindex(" ")] + " abc\n",
    "unknown_channel": GOOD.replace("Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"),
    "repeated_channel": GOOD.replace("Xrotation Yrotation Zrotation", "Xrotation Xrotation Zrotation"),
    "channel_count": GOOD.replace("CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"),
    "duplicate_joint": GOOD.replace("JOINT Foot", "JOINT Chest"),
    "extra_close_brace": GOOD.replace("MOTION", "}\nMOTION"),
    "missing_close_brace": GOOD.replace("}\nMOTION", "MOTION"),
    "missing_open_brace": GOOD.replace("JOINT Leg\n\t{", "JOINT Leg"),
    "missing_offset": GOOD.replace("OFFSET 0 0.25 0\n", ""),
    "bad_offset": GOOD.replace("OFFSET 0 0.25 0", "OFFSET 0 x 0"),
    "nan_offset": GOOD.replace("OFFSET 0 0.25 0", "OFFSET 0 nan 0"),
    "zero_frame_time": GOOD.replace("Frame Time: 0.04", "Frame Time: 0"),
    "bad_frame_count": GOOD.replace("Frames: 3", "Frames: three"),
    "no_hierarchy": GOOD.replace("HIERARCHY", "HIERARCH"),
    "no_joints": "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.1\n",
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_raises_hoigen_error_naming_file(tmp_path, case):
    path = _write(tmp_path, BAD_CASES[case], name=f"bad_{case}.bvh")
    with pytest.raises(HoigenError) as err:
        read_bvh(path)
    msg = str(err.value)
    assert path.name in msg and "\n" not in msg, msg
    assert err.value.path == path


def test_bad_input_messages_say_what_is_wrong(tmp_path):
    expect = {
        "missing_motion": "MOTION",
        "frame_count_mismatch": "Frames: 5",
        "nan_value": "non-finite",
        "unknown_channel": "Wrotation",
        "duplicate_joint": "duplicate joint name 'Chest'",
        "extra_close_brace": "unbalanced braces",
        "missing_close_brace": "still open",
        "non_numeric_value": "'abc'",
    }
    for case, words in expect.items():
        with pytest.raises(HoigenError, match=re.escape(words)):
            read_bvh(_write(tmp_path, BAD_CASES[case]))


def test_missing_file_and_directory(tmp_path):
    for p in (tmp_path / "nope.bvh", tmp_path):
        with pytest.raises(HoigenError, match=re.escape(p.name)):
            read_bvh(p)


# ------------------------------------------------------------------------------------------- fuzz

FUZZ_COUNT = {"tried": 0, "parsed": 0, "rejected": 0}
_WORDS = (
    "{ } JOINT ROOT End Site OFFSET CHANNELS MOTION Frames: Frame Time: HIERARCHY 0 3 6 -1 1e999 nan".split()
)
_WORDS += [
    "0x10",
    "Xrotation",
    "Zposition",
    "Qrotation",
    "Hips",
    "\n",
    "\r\n",
    "\t",
    " ",
    "",
    "é",
    "\x00",
    "9" * 12,
]


@st.composite
def _mutated_bvh(draw):
    parts = re.split(r"(\s+)", GOOD)  # tokens and the whitespace between them
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["truncate", "delete", "insert", "replace", "repeat", "bytes"]))
        i = draw(st.integers(0, len(parts) - 1))
        if op == "truncate":
            parts = parts[:i]
        elif op == "delete":
            del parts[i : i + draw(st.integers(1, 5))]
        elif op == "insert":
            parts.insert(i, draw(st.sampled_from(_WORDS)) + " ")
        elif op == "replace" and parts:
            parts[i] = draw(st.sampled_from(_WORDS + [draw(st.text(max_size=6))]))
        elif op == "repeat":
            parts[i:i] = parts[i : i + draw(st.integers(1, 30))]
        elif op == "bytes":
            parts.insert(i, draw(st.binary(max_size=8)).decode("latin-1"))
        if not parts:
            break
    data = "".join(parts).encode("utf-8", "surrogatepass")
    return data if draw(st.booleans()) else data.decode("utf-8", "ignore").encode("latin-1", "ignore")


def _check_reader(tmp: Path, data: bytes):
    FUZZ_COUNT["tried"] += 1
    p = tmp / "fuzz.bvh"
    p.write_bytes(data)
    try:
        b = read_bvh(p)
    except HoigenError as e:
        FUZZ_COUNT["rejected"] += 1
        assert "fuzz.bvh" in str(e)
        return
    FUZZ_COUNT["parsed"] += 1
    assert b.num_joints >= 1 and b.fps > 0 and np.all(b.parents < np.arange(b.num_joints))
    assert b.motion.shape == (b.num_frames, sum(len(c) for c in b.channels))
    assert np.all(np.isfinite(b.motion)) and np.all(np.isfinite(b.offsets))
    rot = b.local_rotations()
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9
    )
    assert np.all(np.isfinite(_fk(b)[0]))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    yield tmp_path_factory.mktemp("fuzz")
    print(f"\nBVH reader fuzz: {FUZZ_COUNT}")


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=_mutated_bvh())
def test_fuzz_mutated_files(fuzz_dir, data):
    _check_reader(fuzz_dir, data)


@settings(max_examples=50, deadline=None)
@given(
    data=st.one_of(st.binary(max_size=400), st.binary(max_size=200).map(lambda b: GOOD[:300].encode() + b))
)
def test_fuzz_random_bytes(fuzz_dir, data):
    _check_reader(fuzz_dir, data)


# -------------------------------------------------------------------------------------- real data


def _samp_clip(samp_dir):
    p = samp_dir / "sofa" / "motion.bvh"
    return p if p.exists() else sorted(samp_dir.glob("*/motion.bvh"))[0]


def test_samp_clip_round_trip(samp_dir, tmp_path):
    src = _samp_clip(samp_dir)
    a = read_bvh(src)
    assert a.num_joints == 55 and a.fps == 30.0 and a.names[0] == "pelvis"
    assert a.channels[0] == ["Xposition", "Yposition", "Zposition", "Yrotation", "Zrotation", "Xrotation"]
    b = read_bvh(write_bvh(tmp_path / "samp.bvh", a))
    np.testing.assert_allclose(b.motion, a.motion, atol=0.5e-4 + 1e-9)
    pa, _ = _fk(a)
    pb, _ = _fk(b)
    assert np.abs(pb - pa).max() < 2e-4
    np.testing.assert_allclose(pa[:, 0], a.motion[:, :3])  # root: absolute position channels
    # rebuilding the channels from matrices (Euler extraction + unwrap) keeps the motion
    c = Bvh.from_rotations(a.names, a.parents, a.offsets, a.local_rotations(), a.motion[:, :3], a.fps)
    d = read_bvh(write_bvh(tmp_path / "rebuilt.bvh", c))
    assert np.abs(_fk(d)[0] - pa).max() < 2e-4
    assert np.abs(np.diff(d.motion[:, 3:], axis=0)).max() < 90.0
