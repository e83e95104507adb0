"""SMPL-X output: the joint map, the known answer (FK of the exported axis-angles over SMPL-X's tree
reproduces the joints) on a synthetic motion, a real SAMP clip and a generated run, the file layout,
and the body-mesh GLB from a SMPL-X model file, checked against the ``smplx`` package's own
skinning (a made-up model of the real format; a real one where $HOIGEN_SMPLX_MODEL points at it)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, PELVIS
from hoigen.errors import HoigenError
from hoigen.export.smplx import (
    BODY_FROM_SMPLX,
    NUM_BETAS,
    REST_TURN,
    SMPLX_JOINTS,
    SMPLX_NEUTRAL_PELVIS,
    SMPLX_PARENTS,
    smplx_params,
    write_smplx_npz,
)  # fmt: skip
from hoigen.geometry.kinematics import forward_kinematics
from hoigen.geometry.rotations import quat_to_mat
from hoigen.io.mesh import write_mesh
from test_export import (
    VALIDATE,
    _validator_available,
    no_temp_files,
    real_clip_sequence,
    stool,
    synthetic_sequence,
)
from test_viewer import page_data

KEYS = {
    "trans": ((-1, 3), "f8"), "root_orient": ((-1, 3), "f8"), "pose_body": ((-1, 63), "f8"),
    "pose_jaw": ((-1, 3), "f8"), "pose_eye": ((-1, 6), "f8"), "pose_hand": ((-1, 90), "f8"),
    "poses": ((-1, 165), "f8"), "betas": ((NUM_BETAS,), "f8"), "gender": ((), "U"),
    "surface_model_type": ((), "U"), "mocap_framerate": ((), "f8"), "mocap_frame_rate": ((), "f8"),
    "pelvis_rest": ((3,), "f8"),
}  # fmt: skip


def smplx_fk(params: dict, offsets: np.ndarray, turn: np.ndarray = REST_TURN, add_rest: bool = True):
    """SMPL-X's forward kinematics of the exported arrays: (T, 22, 3) joints in SMPL-X order.

    The rest bones are the data's offsets turned into the SMPL-X frame (``turn @ offset``); the
    pelvis is ``trans + pelvis_rest`` (SMPL-X turns the body about its rest pelvis, then adds trans).
    """
    T = len(params["trans"])
    aa = np.concatenate([params["root_orient"], params["pose_body"]], axis=1).reshape(T, 22, 3)
    rot = Rotation.from_rotvec(aa.reshape(-1, 3)).as_matrix().reshape(T, 22, 3, 3)
    trans = np.broadcast_to(offsets[BODY_FROM_SMPLX] @ turn.T, (T, 22, 3)).copy()
    trans[:, 0] = params["trans"] + (params["pelvis_rest"] if add_rest else 0.0)
    return forward_kinematics(SMPLX_PARENTS, trans, rot)[0]


def fk_error(seq, params=None, **kw) -> float:
    """Largest distance (m) between the SMPL-X FK joints and the sequence's joints."""
    params = smplx_params(seq) if params is None else params
    return float(
        np.linalg.norm(smplx_fk(params, seq.offsets, **kw) - seq.positions[:, BODY_FROM_SMPLX], axis=-1).max()
    )


def test_joint_map_is_the_smplx_tree():
    assert len(SMPLX_JOINTS) == 22 and sorted(SMPLX_JOINTS) == sorted(BODY_JOINTS)
    # SMPL-X's own indices (its joint_names.py): hips 1/2, spine1 3, neck 12, head 15, wrists 20/21
    for name, k in {
        "left_hip": 1,
        "right_hip": 2,
        "spine1": 3,
        "neck": 12,
        "head": 15,
        "right_wrist": 21,
    }.items():
        assert SMPLX_JOINTS[k] == name
    for k, p in enumerate(SMPLX_PARENTS[1:], 1):  # the same parent in both orders
        assert BODY_JOINTS[BODY_PARENTS[BODY_FROM_SMPLX[k]]] == SMPLX_JOINTS[p]
    assert list(BODY_FROM_SMPLX) != list(range(22))  # the orders do differ: the map is not a no-op


def test_known_answer_on_a_synthetic_motion():
    seq = synthetic_sequence(T=40, seed=2)
    assert fk_error(seq) <= 1e-6
    # the test can fail: without the 180-degree turn, or without the rest pelvis, it is far off
    assert fk_error(seq, turn=np.eye(3)) > 0.1
    assert fk_error(seq, add_rest=False) > 0.3
    p = smplx_params(seq)
    p["pose_body"] = (
        p["pose_body"].reshape(-1, 21, 3)[:, [1, 0, *range(2, 21)]].reshape(-1, 63)
    )  # hips swapped
    assert fk_error(seq, p) > 0.05


def test_known_answer_on_a_real_clip(samp_dir):
    seq, _ = real_clip_sequence(samp_dir, T=100_000)  # the whole clip
    assert seq.num_frames > 900
    assert fk_error(seq) <= 0.01
    p = smplx_params(seq)
    # SMPL-X's frame: the rest body faces +Z with its left at +X; root_orient turns that onto the data
    bones = seq.offsets[BODY_FROM_SMPLX] @ REST_TURN.T
    assert (
        bones[SMPLX_JOINTS.index("left_hip"), 0] > 0.03 and bones[SMPLX_JOINTS.index("left_foot"), 2] > 0.05
    )
    g = Rotation.from_rotvec(p["root_orient"]).as_matrix()  # (T, 3, 3)
    standing = seq.positions[:, PELVIS, 1] > 0.8
    assert standing.sum() > 100
    facing = (g @ [0.0, 0.0, 1.0])[standing][:, [0, 2]]  # SMPL-X's +Z, horizontal
    facing /= np.linalg.norm(facing, axis=1, keepdims=True)
    assert np.median(np.sum(facing * seq.root[standing, 2:], axis=1)) > 0.95  # the data's heading
    assert np.median((g @ [0.0, 1.0, 0.0])[standing, 1]) > 0.9  # SMPL-X's +Y up


def read_smplx_file(path: Path, T: int) -> dict:
    """The arrays of a ``.smplx.npz``, after checking its keys, shapes, dtypes and fixed values."""
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    assert set(data) == set(KEYS)
    for key, (shape, kind) in KEYS.items():
        assert data[key].shape == tuple(T if s == -1 else s for s in shape), key
        assert data[key].dtype.str[1:].startswith(kind), (key, data[key].dtype)
    assert str(data["gender"]) == "neutral" and str(data["surface_model_type"]) == "smplx"
    assert float(data["mocap_framerate"]) == float(data["mocap_frame_rate"]) == 30.0
    poses = data["poses"]
    np.testing.assert_array_equal(poses[:, :3], data["root_orient"])
    np.testing.assert_array_equal(poses[:, 3:66], data["pose_body"])
    assert not poses[:, 66:].any() and not data["pose_hand"].any() and not data["betas"].any()
    return data


def test_file_keys_shapes_dtypes(tmp_path):
    seq = synthetic_sequence(T=12)
    path = write_smplx_npz(tmp_path / "sample_0.smplx.npz", seq)
    assert no_temp_files(tmp_path)
    data = read_smplx_file(path, 12)
    np.testing.assert_array_equal(data["pelvis_rest"], SMPLX_NEUTRAL_PELVIS)
    np.testing.assert_allclose(data["trans"] + data["pelvis_rest"], seq.positions[:, PELVIS], atol=1e-12)


def test_a_generate_run_writes_smplx_files(tiny_weights, tmp_path, capsys):
    from hoigen.cli import main
    from hoigen.export.files import read_npz
    from hoigen.geometry import furniture

    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    out = tmp_path / "out"
    argv = [
        "generate",
        "--object",
        str(obj),
        "--weights",
        str(tiny_weights),
        "--samples",
        "2",
        "--steps",
        "2",
    ]
    assert main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
    names = sorted(p.name for p in out.iterdir())
    assert {"sample_0.smplx.npz", "sample_1.smplx.npz"} <= set(names)
    assert not [n for n in names if n.endswith(".smplx.glb")]  # no model given, no body mesh
    for k in range(2):
        seq = read_npz(out / f"sample_{k}.npz")
        params = read_smplx_file(out / f"sample_{k}.smplx.npz", seq.num_frames)
        assert fk_error(seq, params) <= 0.01  # the known answer on generated motion
    assert main([*argv, "--out", str(out)]) == 0  # a folder with SMPL-X files is an earlier run
    capsys.readouterr()
    assert main(["view", str(out)]) == 0  # `hoigen view` reads the motions, not the SMPL-X files
    assert [s["name"] for s in page_data(out / "viewer.html")["samples"]] == ["sample_0", "sample_1"]


# ------------------------------------------------------------------------------ the body mesh GLB


def smplx_tree() -> list[int]:
    """The parents of SMPL-X's 55 joints (its kintree_table)."""
    tree = [*SMPLX_PARENTS.tolist(), 15, 15, 15]  # jaw and eyes under the head
    for wrist in (20, 21):  # 5 fingers x 3 joints per hand
        for _ in range(5):
            tree += [wrist, len(tree), len(tree) + 1]
    return tree


def fake_smplx_model(
    folder: Path, offsets: np.ndarray, pelvis=(0.01, -0.36, 0.02), seed: int = 0
) -> np.ndarray:
    """Write ``folder/SMPLX_NEUTRAL.npz``: a model of SMPL-X's real format and sizes (10475
    vertices, 55 joints, 486 pose-corrective bases, 10 + 10 shape and expression bases), with
    made-up contents. Its rest skeleton is the data's (``offsets`` turned into the SMPL-X frame, the
    pelvis at ``pelvis``); vertices 0..54 sit on the joints (the regressor picks them), the others
    scatter around with 1 to 6 influences, many on jaw, eyes and fingers; no pose correctives (the
    GLB has none). Returns the (55, 3) rest joints."""
    rng = np.random.default_rng(seed)
    V, J = 10475, 55
    tree = smplx_tree()
    joints = np.zeros((J, 3))
    joints[0] = pelvis
    bones = offsets[BODY_FROM_SMPLX] @ REST_TURN.T
    for k in range(1, J):
        joints[k] = joints[tree[k]] + (bones[k] if k < 22 else rng.uniform(-0.05, 0.05, 3))
    anchor = rng.integers(0, J, V)
    anchor[:J] = np.arange(J)
    verts = joints[anchor] + rng.normal(0, 0.04, (V, 3)) * (np.arange(V) >= J)[:, None]
    weights = np.zeros((V, J))
    for i in range(V):
        n = rng.integers(1, 7)
        weights[i, rng.choice(J, n - 1, replace=False)] = rng.uniform(0.05, 1, n - 1)
        weights[i, anchor[i]] += 1.0
    weights /= weights.sum(axis=1, keepdims=True)
    regressor = np.zeros((J, V))
    regressor[np.arange(J), np.arange(J)] = 1.0
    np.savez_compressed(
        folder / "SMPLX_NEUTRAL.npz",
        v_template=verts, f=np.arange(V - V % 3).reshape(-1, 3), J_regressor=regressor, weights=weights,
        kintree_table=np.stack([np.array(tree, dtype=np.int64) % 2**32, np.arange(J)]),
        shapedirs=np.zeros((V, 3, 20)), posedirs=np.zeros((V, 3, 486), dtype=np.float32),
        lmk_faces_idx=np.zeros(51, dtype=np.int64), lmk_bary_coords=np.full((51, 3), 1 / 3),
        hands_componentsl=np.eye(45), hands_componentsr=np.eye(45), hands_meanl=np.zeros(45),
        hands_meanr=np.zeros(45),
    )  # fmt: skip
    return joints


def _read(gltf, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc.componentType]
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    out = np.frombuffer(
        blob, dtype=dtype, count=acc.count * n, offset=view.byteOffset + (acc.byteOffset or 0)
    )
    return out.reshape(acc.count, n) if n > 1 else out


def glb_skinned_vertices(path: Path, frames: list[int]) -> np.ndarray:
    """Evaluate the GLB's skinned body at animation keys as glTF defines skinning: (F, V, 3)."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    body = next(n for n in gltf.nodes if n.skin is not None)
    skin = gltf.skins[body.skin]
    prim = gltf.meshes[body.mesh].primitives[0]
    verts = _read(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    sets = []
    for s in range(8):
        j = getattr(prim.attributes, f"JOINTS_{s}", None)
        if j is not None:
            sets.append(
                (
                    _read(gltf, blob, j).astype(int),
                    _read(gltf, blob, getattr(prim.attributes, f"WEIGHTS_{s}")),
                )
            )
    ibm = _read(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    anim = gltf.animations[0]
    out = []
    for f in frames:
        local = {i: [np.array(n.translation or [0.0, 0, 0]), np.array(n.rotation or [0.0, 0, 0, 1])]
                 for i, n in enumerate(gltf.nodes)}  # fmt: skip
        for ch in anim.channels:
            value = _read(gltf, blob, anim.samplers[ch.sampler].output)[f].astype(np.float64)
            local[ch.target.node][0 if ch.target.path == "translation" else 1] = value

        def world(i, local=local):
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = quat_to_mat(local[i][1]), local[i][0]
            return m if i not in parent else world(parent[i], local) @ m

        mats = np.stack([world(i) for i in skin.joints]) @ ibm  # (22, 4, 4) joint matrices
        blend = sum(np.einsum("vc,vcij->vij", w, mats[j]) for j, w in sets)  # (V, 4, 4)
        out.append(np.einsum("vij,vj->vi", blend[:, :3, :3], verts) + blend[:, :3, 3])
    return np.array(out)


def smplx_reference(body, params: dict, correctives: bool = False):
    """The ``smplx`` package's own posed body for the exported parameters on ``body``'s model file
    (flat hands, as AMASS; without pose correctives unless asked): (vertices (T, V, 3), joints (T, J, 3))."""
    import smplx
    import torch

    model = smplx.SMPLX(str(body.path), ext=body.path.suffix[1:], gender="neutral", use_pca=False,
                        flat_hand_mean=True)  # fmt: skip
    if not correctives:
        model.posedirs.zero_()  # the GLB is linear blend skinning, as glTF skins are
    T = len(params["trans"])
    names = {
        "global_orient": "root_orient",
        "body_pose": "pose_body",
        "transl": "trans",
        "jaw_pose": "pose_jaw",
    }
    pose = {k: torch.as_tensor(params[v], dtype=torch.float32) for k, v in names.items()}
    eyes = torch.as_tensor(params["pose_eye"], dtype=torch.float32)
    hands = torch.as_tensor(params["pose_hand"], dtype=torch.float32)
    shape = {
        "betas": torch.zeros(T, model.num_betas),
        "expression": torch.zeros(T, model.num_expression_coeffs),
    }
    with torch.no_grad():
        out = model(leye_pose=eyes[:, :3], reye_pose=eyes[:, 3:], left_hand_pose=hands[:, :45],
                    right_hand_pose=hands[:, 45:], **pose, **shape)  # fmt: skip
    return out.vertices.numpy(), out.joints.numpy()


def test_mesh_glb_matches_the_smplx_package(tmp_path):
    pytest.importorskip("smplx", reason="the smplx package is missing: pip install 'hoigen[smplx]'")
    from hoigen.export.smplx_mesh import load_smplx_body, write_smplx_glb

    seq = synthetic_sequence(T=20, seed=4)
    rest = fake_smplx_model(tmp_path, seq.offsets)
    body = load_smplx_body(tmp_path)
    np.testing.assert_allclose(body.joints, rest[:22], atol=1e-6)
    np.testing.assert_allclose(body.weights.sum(axis=1), 1.0, atol=1e-6)
    path = write_smplx_glb(tmp_path / "s.glb", seq, body, stool())
    assert no_temp_files(tmp_path)
    verts, joints = smplx_reference(body, smplx_params(seq, body.joints[0]))
    # the package poses the model's skeleton (the data's, here) exactly onto the sequence's joints
    np.testing.assert_allclose(joints[:, :22], seq.positions[:, BODY_FROM_SMPLX], atol=1e-4)
    frames = [0, 9, seq.num_frames - 1]
    assert np.abs(glb_skinned_vertices(path, frames) - verts[frames]).max() <= 1e-4


@pytest.mark.skipif(not _validator_available(), reason="node or the npm package gltf-validator missing")
def test_mesh_glb_passes_khronos_validator(tmp_path):
    pytest.importorskip("smplx", reason="the smplx package is missing: pip install 'hoigen[smplx]'")
    from hoigen.export.smplx_mesh import load_smplx_body, write_smplx_glb

    seq = synthetic_sequence(T=8)
    fake_smplx_model(tmp_path, seq.offsets)
    path = write_smplx_glb(tmp_path / "s.glb", seq, load_smplx_body(tmp_path), stool())
    run = subprocess.run(["node", str(VALIDATE), str(path)], capture_output=True, text=True, timeout=60)
    assert run.returncode in (0, 1), run.stderr
    report = json.loads(run.stdout)
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]


@pytest.mark.skipif(
    not os.environ.get("HOIGEN_SMPLX_MODEL"),
    reason="no SMPL-X model files (licensed, not bundled): set HOIGEN_SMPLX_MODEL to their folder",
)
def test_real_smplx_model(tmp_path, samp_dir):
    pytest.importorskip("smplx", reason="the smplx package is missing: pip install 'hoigen[smplx]'")
    from hoigen.export.smplx_mesh import load_smplx_body, write_smplx_glb

    body = load_smplx_body(os.environ["HOIGEN_SMPLX_MODEL"])
    assert np.abs(body.joints[0] - SMPLX_NEUTRAL_PELVIS).max() < 0.01  # the documented default is close
    seq, mesh = real_clip_sequence(samp_dir, T=60)
    path = write_smplx_glb(tmp_path / "clip.glb", seq, body, mesh)
    verts, joints = smplx_reference(body, smplx_params(seq, body.joints[0]))
    assert np.abs(joints[:, 0] - seq.positions[:, PELVIS]).max() < 1e-4  # trans + J0 is the pelvis
    frames = [0, 30, seq.num_frames - 1]
    assert np.abs(glb_skinned_vertices(path, frames) - verts[frames]).max() <= 1e-4


def test_generate_and_jobs_with_a_model_write_body_meshes(tiny_weights, tmp_path, capsys):
    pytest.importorskip("smplx", reason="the smplx package is missing: pip install 'hoigen[smplx]'")
    from hoigen.cli import main
    from hoigen.export.files import read_npz
    from hoigen.geometry import furniture
    from hoigen.pipeline.jobs import run_jobs

    models = tmp_path / "models"
    (models / "smplx").mkdir(parents=True)
    rest = fake_smplx_model(models / "smplx", synthetic_sequence().offsets)
    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    out = tmp_path / "out"
    argv = [
        "generate",
        "--object",
        str(obj),
        "--weights",
        str(tiny_weights),
        "--samples",
        "1",
        "--steps",
        "2",
    ]
    assert main([*argv, "--smplx-model", str(models), "--out", str(out)]) == 0, capsys.readouterr().err
    assert json.loads(capsys.readouterr().out)["out"] == str(out)  # smplx's warnings kept off stdout
    assert (out / "sample_0.smplx.glb").read_bytes()[:4] == b"glTF"
    with np.load(out / "sample_0.smplx.npz", allow_pickle=False) as z:
        np.testing.assert_allclose(z["pelvis_rest"], rest[0], atol=1e-6)  # the model's own J0
        np.testing.assert_allclose(
            z["trans"] + rest[0], read_npz(out / "sample_0.npz").positions[:, PELVIS], atol=1e-5
        )
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": "a", "object": "chair.obj", "steps": 2}) + "\n")
    run_jobs(jobs, tmp_path / "jobs_out", tiny_weights, "cpu", progress=False, smplx_model=models)
    assert {"sample_0.smplx.npz", "sample_0.smplx.glb"} <= {
        p.name for p in (tmp_path / "jobs_out" / "a").iterdir()
    }


def test_model_folder_errors(tmp_path, monkeypatch, capsys):
    from hoigen.cli import main
    from hoigen.export.smplx_mesh import find_smplx_model, load_smplx_body

    with pytest.raises(HoigenError, match="not a folder"):
        find_smplx_model(tmp_path / "nowhere")
    with pytest.raises(HoigenError, match=r"no SMPL-X model here: expected SMPLX_NEUTRAL\.npz"):
        find_smplx_model(tmp_path)
    (tmp_path / "smplx").mkdir()
    (tmp_path / "smplx" / "SMPLX_NEUTRAL.pkl").write_bytes(b"not a pickle")
    assert find_smplx_model(tmp_path) == tmp_path / "smplx" / "SMPLX_NEUTRAL.pkl"  # smplx.create's layout
    if "smplx" in sys.modules or _importable("smplx"):
        with pytest.raises(HoigenError, match="cannot load the SMPL-X model") as e:
            load_smplx_body(tmp_path)
        assert "SMPLX_NEUTRAL.pkl" in str(e.value) and "\n" not in str(e.value)
    monkeypatch.setitem(sys.modules, "smplx", None)  # the package is not installed
    with pytest.raises(HoigenError, match=r"needs the smplx package: pip install 'hoigen\[smplx\]'"):
        load_smplx_body(tmp_path)
    monkeypatch.undo()

    # the command line: one line, exit 2, before the weights load and with nothing written
    obj = tmp_path / "chair.obj"
    from hoigen.geometry import furniture

    write_mesh(furniture.chair()[0], obj)
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "out"
    argv = ["generate", "--object", str(obj), "--weights", str(tmp_path / "no_weights"), "--out", str(out)]
    assert main([*argv, "--smplx-model", str(empty)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "no SMPL-X model here" in err and "weights" not in err
    assert not out.exists()
    assert main(["demo", "--smplx-model", str(empty), "--out", str(out)]) == 2
    assert "no SMPL-X model here" in capsys.readouterr().err and not out.exists()


def _importable(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None
