"""Exports of a MotionSequence: npz and BVH round trips, GLB read back by FK, the Khronos glTF
validator (where node and gltf-validator are installed), Blender's importers (where blender is),
and the quick-look GIF."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hoigen.data.features import root_from_joints
from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, load_body_motion
from hoigen.errors import HoigenError
from hoigen.export.files import read_npz, read_npz_extra, write_bvh_sequence, write_npz
from hoigen.export.gltf import write_glb
from hoigen.geometry.kinematics import forward_kinematics
from hoigen.geometry.rotations import axis_angle_to_mat, quat_to_mat

REPO = Path(__file__).resolve().parents[1]
VALIDATE = REPO / "scripts" / "validate_gltf.mjs"

# a SMPL-like rest skeleton (metres), facing -Z, body left = -X
HUMAN_OFFSETS = np.array(
    [
        [0, 0, 0], [-0.09, -0.08, 0], [0, -0.38, 0], [0, -0.4, 0], [0, -0.05, -0.12],
        [0.09, -0.08, 0], [0, -0.38, 0], [0, -0.4, 0], [0, -0.05, -0.12],
        [0, 0.11, 0], [0, 0.13, 0], [0, 0.05, 0],
        [-0.07, 0.11, 0], [-0.11, 0.04, 0], [-0.26, 0, 0], [-0.25, 0, 0],
        [0, 0.21, 0], [0, 0.09, 0],
        [0.07, 0.11, 0], [0.11, 0.04, 0], [0.26, 0, 0], [0.25, 0, 0],
    ],
    dtype=np.float64,
)  # fmt: skip


def synthetic_sequence(T: int = 24, seed: int = 0, start=(0.0, 0.0), fps: float = 30.0) -> MotionSequence:
    """A deterministic body motion by FK: the pelvis walks along +X and turns, joints swing."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps
    amp = rng.uniform(0.1, 0.5, size=(22, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(22, 3))
    ang = amp * np.sin(2 * np.pi * 1.2 * t[:, None, None] + phase)  # (T, 22, 3)
    local = (
        axis_angle_to_mat("Y", ang[..., 0])
        @ axis_angle_to_mat("Z", ang[..., 1])
        @ axis_angle_to_mat("X", ang[..., 2])
    )
    local[:, 0] = axis_angle_to_mat("Y", 0.8 * t + seed)  # pelvis: yaw only
    trans = np.broadcast_to(HUMAN_OFFSETS, (T, 22, 3)).copy()
    trans[:, 0] = np.stack([start[0] + 0.8 * t, 0.95 + 0.02 * np.sin(6 * t), start[1] + 0.1 * t], -1)
    pos, rot = forward_kinematics(BODY_PARENTS, trans, local)
    labels = np.where(np.arange(T) < T // 2, 1, 0)
    contacts = (rng.uniform(size=(T, 5)) > 0.5).astype(np.float64)
    phases = {"approach": (0, T // 2 - 1), "interaction": (T // 2, T - 1)}
    return MotionSequence(
        pos, rot, root_from_joints(pos), labels, contacts, HUMAN_OFFSETS.copy(), fps, phases
    )


def stool() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(0.5, 0.45, 0.5)).apply_translation((1.0, 0.225, -0.6))


def real_clip_sequence(samp_dir: Path, name: str = "armchair005", start: int = 0, T: int = 90):
    """A MotionSequence and object mesh from a real SAMP clip."""
    from hoigen.data.clips import load_clip

    clip = load_clip(samp_dir / name)
    m = clip.motion
    sl = slice(start, start + T)
    T = len(m.positions[sl])
    phases = {"approach": (0, T // 3), "interaction": (T // 3 + 1, T - 1)}
    seq = MotionSequence(
        m.positions[sl], m.rotations[sl], root_from_joints(m.positions[sl]), clip.labels[sl],
        np.zeros((T, 5)), m.offsets, m.fps, phases,
    )  # fmt: skip
    return seq, trimesh.load(clip.mesh_path, force="mesh", process=False)


def no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


# ------------------------------------------------------------------------------------------- npz


def test_npz_round_trip(tmp_path):
    seq = synthetic_sequence()
    path = write_npz(tmp_path / "sample_0.npz", seq, seed=np.int64(7), note=np.array("hello"))
    back = read_npz(path)
    np.testing.assert_allclose(back.positions, seq.positions, atol=1e-6)
    np.testing.assert_allclose(back.rotations, seq.rotations, atol=1e-6)
    np.testing.assert_allclose(back.root, seq.root, atol=1e-6)
    np.testing.assert_array_equal(back.labels, seq.labels)
    np.testing.assert_array_equal(back.contacts, seq.contacts)
    np.testing.assert_array_equal(back.offsets, seq.offsets)
    assert back.fps == seq.fps and back.phases == seq.phases
    assert back.positions.dtype == np.float64
    with np.load(path, allow_pickle=False) as z:
        np.testing.assert_allclose(quat_to_mat(z["quaternions"]), seq.rotations, atol=1e-5)  # xyzw
        assert tuple(z["joint_names"]) == BODY_JOINTS
        np.testing.assert_array_equal(z["parents"], BODY_PARENTS)
    extra = read_npz_extra(path)
    assert int(extra["seed"]) == 7 and str(extra["note"]) == "hello"
    assert no_temp_files(tmp_path)


def test_npz_no_phases_and_bad_input(tmp_path):
    seq = synthetic_sequence(T=3)
    seq.phases = {}
    assert read_npz(write_npz(tmp_path / "a.npz", seq)).phases == {}
    with pytest.raises(ValueError, match="reserved"):
        write_npz(tmp_path / "b.npz", seq, labels=np.zeros(3))
    seq.contacts = np.zeros((2, 5))
    with pytest.raises(ValueError, match="contacts"):
        write_npz(tmp_path / "c.npz", seq)
    (tmp_path / "d.npz").write_bytes(b"not a zip")
    with pytest.raises(HoigenError, match="d.npz"):
        read_npz(tmp_path / "d.npz")


def test_npz_write_is_atomic(tmp_path, monkeypatch):
    path = write_npz(tmp_path / "s.npz", synthetic_sequence(T=4))
    before = path.read_bytes()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        write_npz(path, synthetic_sequence(T=5))
    assert path.read_bytes() == before and no_temp_files(tmp_path)


# ------------------------------------------------------------------------------------------- BVH


def test_bvh_round_trip(tmp_path):
    seq = synthetic_sequence(T=20)
    path = write_bvh_sequence(tmp_path / "s.bvh", seq)
    body = load_body_motion(path, scale=1.0)
    assert body.source_names == list(BODY_JOINTS) and body.fps == 30.0
    np.testing.assert_allclose(body.positions, seq.positions, atol=1e-4)
    np.testing.assert_allclose(body.rotations, seq.rotations, atol=1e-5)
    np.testing.assert_allclose(body.offsets[1:], seq.offsets[1:], atol=1e-6)
    assert no_temp_files(tmp_path)


# ------------------------------------------------------------------------------------------- GLB


def _accessor(gltf, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc.componentType]
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
    assert view.byteStride in (None, 0)
    start = view.byteOffset + (acc.byteOffset or 0)
    out = np.frombuffer(blob, dtype=dtype, count=acc.count * n, offset=start)
    return out.reshape(acc.count, n) if n > 1 else out


def _node_local(node) -> tuple[np.ndarray, np.ndarray]:
    assert node.matrix is None and node.scale in (None, [1, 1, 1])
    t = np.array(node.translation if node.translation is not None else [0.0, 0.0, 0.0])
    q = np.array(node.rotation if node.rotation is not None else [0.0, 0.0, 0.0, 1.0])
    return t, q


def glb_joint_positions(path: Path, animation: str, frames: list[int]) -> tuple[list[str], np.ndarray]:
    """Evaluate a GLB animation at keyframes by FK over the node tree: (names, (F, N, 3))."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    anim = next(a for a in gltf.animations if a.name == animation)
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    targets = {ch.target.node for ch in anim.channels}
    out = []
    for f in frames:
        local = {i: _node_local(n) for i, n in enumerate(gltf.nodes)}
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            assert s.interpolation == "LINEAR"
            times = _accessor(gltf, blob, s.input)
            k = int(np.searchsorted(times, times[f]))  # the key at that time
            value = _accessor(gltf, blob, s.output)[k].astype(np.float64)
            t, q = local[ch.target.node]
            local[ch.target.node] = (value, q) if ch.target.path == "translation" else (t, value)

        def world(i, local=local):
            t, q = local[i]
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = quat_to_mat(q), t
            return m if i not in parent else world(parent[i], local) @ m

        out.append([world(i)[:3, 3] for i in sorted(targets)])
    return [gltf.nodes[i].name for i in sorted(targets)], np.array(out)


def test_glb_round_trip_by_fk(tmp_path):
    seqs = [synthetic_sequence(T=30, seed=0), synthetic_sequence(T=18, seed=1, start=(2.0, 1.0))]
    path = write_glb(tmp_path / "s.glb", seqs, stool(), names=["a", "b"])
    assert no_temp_files(tmp_path)
    for name, seq in zip(["a", "b"], seqs, strict=True):
        frames = [0, 7, seq.num_frames - 1]
        nodes, pos = glb_joint_positions(path, name, frames)
        assert nodes == [f"{name}_{j}" for j in BODY_JOINTS]
        assert np.abs(pos - seq.positions[frames]).max() <= 1e-3  # <= 1 mm

    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    assert [a.name for a in gltf.animations] == ["a", "b"]
    times = _accessor(gltf, gltf.binary_blob(), gltf.animations[1].samplers[0].input)
    np.testing.assert_allclose(times, np.arange(18) / 30.0, atol=1e-6)
    assert len(gltf.animations[0].channels) == 23  # pelvis translation + 22 rotations
    obj = next(n for n in gltf.nodes if n.name == "object")
    prim = gltf.meshes[obj.mesh].primitives[0]
    assert prim.attributes.NORMAL is not None and prim.indices is not None and prim.material is not None
    assert _accessor(gltf, gltf.binary_blob(), prim.indices).size == 3 * len(stool().faces)
    body_meshes = [n for n in gltf.nodes if n.name.startswith("a_") and n.mesh is not None]
    assert len(body_meshes) == 22  # every joint node draws itself


def test_glb_real_clip_round_trip(tmp_path, samp_dir):
    seq, mesh = real_clip_sequence(samp_dir, T=120)
    path = write_glb(tmp_path / "clip.glb", seq, mesh)
    _, pos = glb_joint_positions(path, "sample_0", [0, 45, 119])
    assert np.abs(pos - seq.positions[[0, 45, 119]]).max() <= 1e-3


def _validator_available() -> bool:
    if shutil.which("node") is None:
        return False
    dirs = [os.environ.get("GLTF_VALIDATOR_DIR"), REPO / "build" / "tools", REPO]
    return any(d and (Path(d) / "node_modules" / "gltf-validator").is_dir() for d in dirs)


@pytest.mark.skipif(
    not _validator_available(),
    reason="node or the npm package gltf-validator missing (npm install --prefix build/tools gltf-validator)",
)
def test_glb_passes_khronos_validator(tmp_path):
    files = [
        write_glb(tmp_path / "synthetic.glb", [synthetic_sequence(), synthetic_sequence(seed=3)], stool())
    ]
    files.append(write_glb(tmp_path / "no_object.glb", synthetic_sequence(T=1), None))
    samp = Path(os.environ.get("HOIGEN_DATA", REPO.parent / "shared" / "data")) / "samp"
    if (samp / "index.json").exists():  # a real object mesh too, where the data is
        seq, mesh = real_clip_sequence(samp, T=60)
        files.append(write_glb(tmp_path / "clip.glb", seq, mesh))
    for f in files:
        run = subprocess.run(["node", str(VALIDATE), str(f)], capture_output=True, text=True, timeout=60)
        assert run.returncode in (0, 1), run.stderr
        report = json.loads(run.stdout)
        assert (report["numErrors"], report["numWarnings"]) == (0, 0), (f.name, report["messages"])


_BLENDER_CHECK = r"""
import builtins, sys
import numpy
numpy.bool = bool  # Blender 3.4's glTF importer uses the removed alias
_open = builtins.open
def _open_no_u(file, mode="r", *a, **k):
    return _open(file, mode.replace("U", ""), *a, **k)
builtins.open = _open_no_u  # its BVH importer opens with mode 'rU'
import bpy
bvh, glb = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.import_anim.bvh(filepath=bvh)
arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
assert len(arm.data.bones) == 22, len(arm.data.bones)
bpy.ops.object.select_all(action="SELECT")
bpy.ops.object.delete()
bpy.ops.import_scene.gltf(filepath=glb)
names = {o.name for o in bpy.context.scene.objects}
assert len(bpy.data.actions) >= 1, list(bpy.data.actions)
print("BLENDER_OK", len(names))
"""


@pytest.mark.skipif(shutil.which("blender") is None, reason="blender not installed (apt-get install blender)")
def test_blender_imports_bvh_and_glb(tmp_path):
    seq = synthetic_sequence(T=10)
    bvh = write_bvh_sequence(tmp_path / "s.bvh", seq)
    glb = write_glb(tmp_path / "s.glb", seq, stool())
    script = tmp_path / "check.py"
    script.write_text(_BLENDER_CHECK)
    cmd = ["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--"]
    run = subprocess.run([*cmd, str(bvh), str(glb)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "BLENDER_OK" in run.stdout, run.stdout[-2000:] + run.stderr[-2000:]


# ------------------------------------------------------------------------------------------- GIF


def test_render_gif(tmp_path):
    from PIL import Image

    from hoigen.viz.render import render_gif

    seqs = [synthetic_sequence(T=30), synthetic_sequence(T=20, seed=2, start=(0.5, 0.5))]
    path = render_gif(tmp_path / "look.gif", seqs, stool(), fps=15, size=(320, 200))
    assert no_temp_files(tmp_path)
    with Image.open(path) as im:
        assert im.size == (320, 200)
        assert im.n_frames == 15  # 29 frames at 30 fps = 0.967 s -> t = 0, 1/15, ..., 14/15
        im.seek(5)
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3).astype(int)
    blue = np.abs(rgb - [0x1F, 0x77, 0xB4]).sum(axis=1) < 40  # sample 0's colour
    tan = np.abs(rgb - [0xC9, 0xA4, 0x6C]).sum(axis=1) < 90  # the object (alpha 0.8 on white)
    assert blue.sum() > 20 and tan.sum() > 100
