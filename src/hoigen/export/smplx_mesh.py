"""A body-mesh GLB of a ``MotionSequence`` from the user's own SMPL-X model files (optional ``smplx``).

SMPL-X's model files are licensed and not bundled. ``load_smplx_body(DIR)`` reads
``SMPLX_NEUTRAL.npz`` (or ``.pkl``) from ``DIR`` or ``DIR/smplx/`` with the ``smplx`` package
(``pip install 'hoigen[smplx]'``) and keeps the neutral body at betas = 0: rest vertices, faces,
the rest joints ``J = J_regressor @ v_template`` and the skinning weights.

The GLB (glTF 2.0, +Y up, metres, the frame of ``hoigen.export.smplx``): root nodes ``"object"``
(the static object, if given), ``"<name>_pelvis"``, the root of the 22 joint nodes
``"<name>_<joint>"`` in SMPL-X's tree, and ``"<name>_body"`` (the body, one mesh skinned to them).
In the bind pose every joint frame is the model frame placed at its rest joint ``J_k``, so a
joint's inverse bind matrix is the translation by ``-J_k`` and its node translation (but the
pelvis's) the rest bone ``J_k - J_parent``; node rotations and the pelvis translation are frame 0.
One animation ``"<name>"``, LINEAR, one key per frame at ``frame / fps`` s:
the pelvis node's translation ``trans + J0`` (= the sequence's pelvis) and the rotation of every
joint, the local rotations of ``hoigen.export.smplx`` (``root_orient`` for the pelvis).

This is SMPL-X's linear blend skinning without its pose-corrective blend shapes (a glTF skin has
none), with jaw, eyes and fingers unposed. Those 33 joints do not rotate, so they move rigidly
with their nearest body ancestor (head, wrists) and their skinning weights are moved onto it: the
same mesh with a 22-joint skin. Every vertex keeps all its influences (``JOINTS_n``/``WEIGHTS_n``
sets of 4, as many as the model needs).
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import PELVIS
from hoigen.errors import HoigenError
from hoigen.export import gltf
from hoigen.export.files import check_sequence
from hoigen.export.smplx import SMPLX_JOINTS, SMPLX_PARENTS, smplx_local_rotations
from hoigen.geometry.rotations import mat_to_quat
from hoigen.io.atomic import atomic_write

MODEL_FILES = ("SMPLX_NEUTRAL.npz", "SMPLX_NEUTRAL.pkl")
NUM_SMPLX_JOINTS = 55


@dataclass(frozen=True, eq=False)
class SmplxBody:
    """The neutral SMPL-X body at betas = 0, skinned to the 22 body joints (SMPL-X order).

    Attributes
    ----------
    path : Path
        The model file.
    vertices : np.ndarray
        (V, 3) float64 rest vertices, model frame (+Y up, facing +Z), metres.
    faces : np.ndarray
        (F, 3) int64 triangles.
    joints : np.ndarray
        (22, 3) float64 rest joints ``SMPLX_JOINTS``; ``joints[0]`` is the rest pelvis ``J0``.
    weights : np.ndarray
        (V, 22) float64 skinning weights on ``SMPLX_JOINTS`` (rows sum to 1).
    """

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights: np.ndarray


def find_smplx_model(folder: str | os.PathLike) -> Path:
    """The neutral model file in ``folder`` or ``folder/smplx`` (the layout ``smplx.create`` reads).

    Raises
    ------
    HoigenError
        ``folder`` is not a folder, or holds no ``MODEL_FILES``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise HoigenError("not a folder: --smplx-model wants the folder of your SMPL-X model files", folder)
    for sub in (folder, folder / "smplx"):
        for name in MODEL_FILES:
            if (sub / name).is_file():
                return sub / name
    raise HoigenError(
        f"no SMPL-X model here: expected {' or '.join(MODEL_FILES)} in it or in its smplx/ folder "
        "(from https://smpl-x.is.tue.mpg.de)",
        folder,
    )


def load_smplx_body(folder: str | os.PathLike) -> SmplxBody:
    """Read the neutral SMPL-X model of ``folder`` (``find_smplx_model``) into a ``SmplxBody``.

    Raises
    ------
    HoigenError
        No model file, the ``smplx`` package is missing, the file does not load, or its tree is not
        SMPL-X's.
    """
    path = find_smplx_model(folder)
    try:
        import smplx
    except ImportError:
        raise HoigenError("--smplx-model needs the smplx package: pip install 'hoigen[smplx]'") from None
    try:
        # smplx prints its warnings (e.g. a model of only 10 betas): keep them off stdout, the CLI's JSON
        with contextlib.redirect_stdout(sys.stderr):
            model = smplx.SMPLX(str(path), ext=path.suffix[1:], gender="neutral", use_pca=False)
    except Exception as e:  # a third-party loader of pickles and arrays: any failure means "not a model"
        raise HoigenError(f"cannot load the SMPL-X model ({type(e).__name__}: {e})", path) from None
    parents = model.parents.numpy().astype(np.int64)  # (55,)
    vertices = model.v_template.detach().double().numpy()  # (V, 3), betas = 0
    lbs = model.lbs_weights.detach().double().numpy()  # (V, 55)
    if len(parents) != NUM_SMPLX_JOINTS or not np.array_equal(parents[:22], SMPLX_PARENTS):
        raise HoigenError(f"not a SMPL-X model: {len(parents)} joints, or not SMPL-X's tree", path)
    joints = model.J_regressor.detach().double().numpy() @ vertices  # (55, 3)
    # each joint's nearest ancestor among the 22 body joints (itself for those)
    body = np.arange(NUM_SMPLX_JOINTS)
    for j in range(22, NUM_SMPLX_JOINTS):
        body[j] = body[parents[j]]  # parents come before children
    weights = np.zeros((len(vertices), 22))
    np.add.at(weights.T, body, lbs.T)  # (22, V) += (55, V) rows summed per ancestor
    faces = np.asarray(model.faces, dtype=np.int64).reshape(-1, 3)
    return SmplxBody(path, vertices, faces, joints[:22], weights)


def _influence_sets(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All non-zero influences of each vertex in sets of 4: joints (S, V, 4) uint16, weights (S, V, 4)
    float32 (sorted, largest first; unused slots joint 0 with weight 0)."""
    n = max(int((weights > 0).sum(axis=1).max()), 1)
    k = 4 * -(-n // 4)  # whole sets of 4
    order = np.argsort(-weights, axis=1, kind="stable")[:, :k]  # (V, k)
    w = np.take_along_axis(weights, order, axis=1)
    order = np.where(w > 0, order, 0)
    w = w / w.sum(axis=1, keepdims=True)
    sets = (len(weights), k // 4, 4)
    joints = order.reshape(sets).swapaxes(0, 1).astype(np.uint16)
    return joints, w.reshape(sets).swapaxes(0, 1).astype(np.float32)


def write_smplx_glb(
    path: str | os.PathLike, seq: MotionSequence, body: SmplxBody, mesh=None, name: str = "sample_0"
) -> Path:
    """Write ``seq`` as the animated SMPL-X body of ``body`` (and the object ``mesh``), atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.glb``; its folder must exist.
    seq : MotionSequence
        At least one frame.
    body : SmplxBody
    mesh : TriangleMesh (or anything with vertices and faces), optional
        The object in world coordinates, static.
    name : str
        Node and animation names.

    Returns
    -------
    Path
    """
    import trimesh

    check_sequence(seq)
    if seq.num_frames < 1:
        raise ValueError("the sequence needs at least one frame")
    b = gltf._Builder()
    g = b.g
    roots = []
    if mesh is not None and len(mesh.faces):
        m = b.mesh("object", np.asarray(mesh.vertices), gltf._unit_normals(mesh), np.asarray(mesh.faces),
                   b.material("object", gltf.OBJECT_COLOUR))  # fmt: skip
        roots.append(b.node(name="object", mesh=m))

    quat = gltf._continuous(mat_to_quat(smplx_local_rotations(seq)))  # (T, 22, 4) xyzw
    quat = (quat / np.linalg.norm(quat, axis=-1, keepdims=True)).astype(np.float32)
    pelvis = np.asarray(seq.positions[:, PELVIS], dtype=np.float32)  # (T, 3) = trans + J0

    # the joint nodes (joint k is node first + k); node values are frame 0, the bind pose is the IBMs'
    first = len(b.gltf.nodes)
    bones = body.joints - body.joints[np.maximum(SMPLX_PARENTS, 0)]  # (22, 3) J_k - J_parent
    for k, joint in enumerate(SMPLX_JOINTS):
        b.node(
            name=f"{name}_{joint}",
            translation=[float(v) for v in (pelvis[0] if k == 0 else bones[k])],
            rotation=[float(v) for v in quat[0, k]],
            children=[first + int(c) for c in np.flatnonzero(SMPLX_PARENTS == k)],
        )
    roots.append(first)
    ibm = np.broadcast_to(np.eye(4, dtype=np.float32), (22, 4, 4)).copy()
    ibm[:, :3, 3] = -body.joints  # the inverse of the rest joint frame: a translation
    ibm_acc = b.accessor(np.ascontiguousarray(ibm.transpose(0, 2, 1)), "MAT4")  # glTF: column-major
    b.gltf.skins.append(
        g.Skin(name=f"{name}_skin", inverseBindMatrices=ibm_acc, joints=list(range(first, first + 22)),
               skeleton=first)
    )  # fmt: skip

    normals = gltf._unit_normals(trimesh.Trimesh(body.vertices, body.faces, process=False))
    attrs = g.Attributes(
        POSITION=b.accessor(body.vertices.astype(np.float32), "VEC3", gltf.ARRAY_BUFFER, minmax=True),
        NORMAL=b.accessor(normals.astype(np.float32), "VEC3", gltf.ARRAY_BUFFER),
    )
    for s, (js, ws) in enumerate(zip(*_influence_sets(body.weights), strict=True)):
        setattr(attrs, f"JOINTS_{s}", b.accessor(js, "VEC4", gltf.ARRAY_BUFFER))
        setattr(attrs, f"WEIGHTS_{s}", b.accessor(ws, "VEC4", gltf.ARRAY_BUFFER))
    itype = np.uint16 if len(body.vertices) < 65535 else np.uint32
    indices = b.accessor(body.faces.astype(itype).reshape(-1), "SCALAR", gltf.ELEMENT_ARRAY_BUFFER)
    material = b.material(f"{name}_body", gltf.SAMPLE_COLOURS[0], roughness=0.6)
    prim = g.Primitive(attributes=attrs, indices=indices, material=material, mode=4)
    b.gltf.meshes.append(g.Mesh(name=f"{name}_body", primitives=[prim]))
    # a skinned mesh's node transform is ignored (glTF): a root node
    roots.append(b.node(name=f"{name}_body", mesh=len(b.gltf.meshes) - 1, skin=len(b.gltf.skins) - 1))

    times = (np.arange(seq.num_frames) / float(seq.fps)).astype(np.float32)
    t_acc = b.accessor(times, "SCALAR", minmax=True)
    samplers = [g.AnimationSampler(input=t_acc, output=b.accessor(pelvis, "VEC3"), interpolation="LINEAR")]
    channels = [
        g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=first, path="translation"))
    ]
    for k in range(22):
        samplers.append(
            g.AnimationSampler(input=t_acc, output=b.accessor(quat[:, k], "VEC4"), interpolation="LINEAR")
        )
        target = g.AnimationChannelTarget(node=first + k, path="rotation")
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=target))
    b.gltf.animations.append(g.Animation(name=name, samplers=samplers, channels=channels))
    b.gltf.scenes.append(g.Scene(name="hoigen", nodes=roots))
    data = b.to_bytes()
    with atomic_write(path) as f:
        f.write(data)
    return Path(path)
