"""GLB export: one animated 22-joint skeleton per sample plus the object as a static mesh.

Conventions (docs/contracts.md, which glTF 2.0 shares): right-handed, +Y up, metres, seconds;
quaternions xyzw. A node's matrix is ``T * R * S`` and ``child_world = parent_world * local``, so a
joint node holds its bone offset as translation and its local rotation
(``parent_world^T @ world``) as rotation: the same FK as ``hoigen.geometry.kinematics``.

Layout of the file: a scene whose root nodes are the object (``"object"``, static, if a mesh is
given) and one group node per sample (its name). Under a group node, the pelvis node and the
joint hierarchy of ``BODY_PARENTS``, named ``"<sample>_<joint>"``; node rest values are the
sequence's frame 0. Each joint node carries a small mesh drawing its bones to its children (thin
boxes) and a cube at the joint, so any viewer shows the body; no skin. One animation per sample
(named after it): the pelvis translation and the rotation of all 22 joints, LINEAR, one key per
frame at ``frame / fps`` seconds.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, HEAD, PELVIS
from hoigen.export.files import check_sequence
from hoigen.geometry.kinematics import local_from_world_rotations
from hoigen.geometry.rotations import mat_to_quat
from hoigen.io.atomic import atomic_write

FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
SAMPLE_COLOURS = ((0.12, 0.47, 0.71), (0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (0.58, 0.40, 0.74))
OBJECT_COLOUR = (0.80, 0.62, 0.40)
BONE_HALF_WIDTH = 0.018  # metres
JOINT_HALF_SIZE = 0.025
HEAD_HALF_SIZE = 0.08


def _box(centre: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box from its centre (3,) and 3 orthogonal half-axis vectors (3, 3): 24 verts, 12 tris."""
    verts, normals, tris = [], [], []
    for k in range(3):
        a, b = axes[(k + 1) % 3], axes[(k + 2) % 3]
        for sign in (1.0, -1.0):
            n = sign * axes[k] / np.linalg.norm(axes[k])
            c = centre + sign * axes[k]
            quad = [c - a - b, c + a - b, c + a + b, c - a + b]
            base = len(verts)
            verts.extend(quad)
            normals.extend([n] * 4)
            for tri in ((0, 1, 2), (0, 2, 3)):
                p = [quad[i] for i in tri]
                if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), n) < 0:  # counter-clockwise, outward
                    tri = (tri[0], tri[2], tri[1])
                tris.append([base + i for i in tri])
    return np.array(verts), np.array(normals), np.array(tris)


def _perpendicular(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to ``d`` and each other."""
    d = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(d, u)


def joint_geometry(j: int, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body geometry in joint ``j``'s frame: a cube at the joint (a head box for the head) and a
    thin box to each child. Returns vertices (V, 3), unit normals (V, 3), triangles (F, 3)."""
    half = HEAD_HALF_SIZE if j == HEAD else JOINT_HALF_SIZE
    centre = np.array([0.0, 0.07, 0.0]) if j == HEAD else np.zeros(3)
    parts = [_box(centre, np.eye(3) * half)]
    for c in np.flatnonzero(BODY_PARENTS == j):
        d = np.asarray(offsets[c], dtype=np.float64)
        if np.linalg.norm(d) < 1e-6:
            continue
        u, v = _perpendicular(d)
        parts.append(_box(d / 2, np.stack([d / 2, BONE_HALF_WIDTH * u, BONE_HALF_WIDTH * v])))
    verts, normals, tris, base = [], [], [], 0
    for pv, pn, pt in parts:
        verts.append(pv)
        normals.append(pn)
        tris.append(pt + base)
        base += len(pv)
    return np.concatenate(verts), np.concatenate(normals), np.concatenate(tris)


def _continuous(quat: np.ndarray) -> np.ndarray:
    """Flip quaternion signs over time (axis 0) so consecutive keys have a non-negative dot."""
    q = quat.copy()
    for t in range(1, len(q)):
        flip = np.sum(q[t] * q[t - 1], axis=-1) < 0
        q[t][flip] *= -1.0
    return q


class _Builder:
    """Accumulates the binary chunk, buffer views and accessors of a GLB."""

    def __init__(self):
        import pygltflib as g

        self.g = g
        self.gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="hoigen"), scene=0)
        self.blob = bytearray()

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None, minmax: bool = False) -> int:
        g = self.g
        data = np.ascontiguousarray(array)
        ctype = {np.dtype(np.float32): FLOAT, np.dtype(np.uint16): UNSIGNED_SHORT}.get(
            data.dtype, UNSIGNED_INT
        )
        self.blob.extend(data.tobytes())
        start = len(self.blob) - data.nbytes
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.gltf.bufferViews.append(
            g.BufferView(buffer=0, byteOffset=start, byteLength=data.nbytes, target=target)
        )
        count = data.shape[0]
        flat = data.reshape(count, -1)
        acc = g.Accessor(
            bufferView=len(self.gltf.bufferViews) - 1, componentType=ctype, count=count, type=kind
        )
        if minmax:
            acc.min = [v.item() for v in flat.min(axis=0)]
            acc.max = [v.item() for v in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def material(self, name: str, colour: Sequence[float], roughness: float = 0.8) -> int:
        g = self.g
        pbr = g.PbrMetallicRoughness(
            baseColorFactor=[*map(float, colour), 1.0], metallicFactor=0.0, roughnessFactor=roughness
        )
        self.gltf.materials.append(g.Material(name=name, pbrMetallicRoughness=pbr))
        return len(self.gltf.materials) - 1

    def mesh(self, name: str, verts: np.ndarray, normals: np.ndarray, tris: np.ndarray, material: int) -> int:
        g = self.g
        itype = np.uint16 if len(verts) < 65535 else np.uint32
        attrs = g.Attributes(
            POSITION=self.accessor(verts.astype(np.float32), "VEC3", ARRAY_BUFFER, minmax=True),
            NORMAL=self.accessor(normals.astype(np.float32), "VEC3", ARRAY_BUFFER),
        )
        indices = self.accessor(tris.astype(itype).reshape(-1), "SCALAR", ELEMENT_ARRAY_BUFFER)
        prim = g.Primitive(attributes=attrs, indices=indices, material=material, mode=4)
        self.gltf.meshes.append(g.Mesh(name=name, primitives=[prim]))
        return len(self.gltf.meshes) - 1

    def node(self, **kw) -> int:
        self.gltf.nodes.append(self.g.Node(**kw))
        return len(self.gltf.nodes) - 1

    def to_bytes(self) -> bytes:
        self.gltf.buffers.append(self.g.Buffer(byteLength=len(self.blob)))
        self.gltf.set_binary_blob(bytes(self.blob))
        return b"".join(self.gltf.save_to_bytes())


def _unit_normals(mesh) -> np.ndarray:
    n = np.asarray(mesh.vertex_normals, dtype=np.float64)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(norm > 1e-8, n / np.maximum(norm, 1e-12), [0.0, 1.0, 0.0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _add_sample(b: _Builder, seq: MotionSequence, name: str, colour: Sequence[float]) -> int:
    """The skeleton nodes, their meshes and the animation of one sample; returns its group node."""
    g = b.g
    material = b.material(f"{name}_body", colour, roughness=0.6)
    local = local_from_world_rotations(BODY_PARENTS, np.asarray(seq.rotations, dtype=np.float64))
    quat = _continuous(mat_to_quat(local))  # (T, 22, 4) xyzw
    quat = (quat / np.linalg.norm(quat, axis=-1, keepdims=True)).astype(np.float32)
    pelvis = np.asarray(seq.positions[:, PELVIS], dtype=np.float32)  # (T, 3)
    first = len(b.gltf.nodes)  # joint j is node first + j
    for j, joint in enumerate(BODY_JOINTS):
        verts, normals, tris = joint_geometry(j, seq.offsets)
        translation = pelvis[0] if j == PELVIS else np.asarray(seq.offsets[j], dtype=np.float32)
        b.node(
            name=f"{name}_{joint}",
            mesh=b.mesh(f"{name}_{joint}", verts, normals, tris, material),
            translation=[float(v) for v in translation],
            rotation=[float(v) for v in quat[0, j]],
            children=[first + int(c) for c in np.flatnonzero(BODY_PARENTS == j)],
        )
    times = (np.arange(seq.num_frames) / float(seq.fps)).astype(np.float32)
    t_acc = b.accessor(times, "SCALAR", minmax=True)
    samplers = [g.AnimationSampler(input=t_acc, output=b.accessor(pelvis, "VEC3"), interpolation="LINEAR")]
    channels = [
        g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=first, path="translation"))
    ]
    for j in range(len(BODY_JOINTS)):
        samplers.append(
            g.AnimationSampler(input=t_acc, output=b.accessor(quat[:, j], "VEC4"), interpolation="LINEAR")
        )
        target = g.AnimationChannelTarget(node=first + j, path="rotation")
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=target))
    b.gltf.animations.append(g.Animation(name=name, samplers=samplers, channels=channels))
    return b.node(name=name, children=[first + PELVIS])


def write_glb(
    path: str | os.PathLike,
    sequences: Sequence[MotionSequence] | MotionSequence,
    mesh=None,
    names: Sequence[str] | None = None,
) -> Path:
    """Write samples and their object as one binary glTF 2.0 file, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.glb``; its folder must exist.
    sequences : MotionSequence or list of MotionSequence
        The samples, each with at least one frame.
    mesh : TriangleMesh (or anything with vertices and faces), optional
        The object in world coordinates (metres), written with vertex normals and one material.
    names : list of str, optional
        One per sample (node and animation names); default ``sample_0``, ``sample_1``, ...

    Returns
    -------
    Path
    """
    seqs = [sequences] if isinstance(sequences, MotionSequence) else list(sequences)
    names = [f"sample_{i}" for i in range(len(seqs))] if names is None else [str(n) for n in names]
    if len(names) != len(seqs):
        raise ValueError(f"{len(names)} names for {len(seqs)} sequences")
    if len(set(names)) != len(names):
        raise ValueError(f"sample names must be unique, got {names}")
    for seq in seqs:
        check_sequence(seq)
        if seq.num_frames < 1:
            raise ValueError("every sequence needs at least one frame")
    b = _Builder()
    roots = []
    if mesh is not None and len(mesh.faces):
        material = b.material("object", OBJECT_COLOUR)
        verts = np.asarray(mesh.vertices, dtype=np.float64)
        m = b.mesh("object", verts, _unit_normals(mesh), np.asarray(mesh.faces), material)
        roots.append(b.node(name="object", mesh=m))
    for i, (seq, name) in enumerate(zip(seqs, names, strict=True)):
        roots.append(_add_sample(b, seq, name, SAMPLE_COLOURS[i % len(SAMPLE_COLOURS)]))
    b.gltf.scenes.append(b.g.Scene(name="hoigen", nodes=roots))
    data = b.to_bytes()
    with atomic_write(path) as f:
        f.write(data)
    return Path(path)
