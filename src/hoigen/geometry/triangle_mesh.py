"""A triangle mesh as two arrays: what the chain and the exports read of a mesh (vertices, faces,
bounds, vertex normals, placement) without importing trimesh (0.6-0.8 s of a cold ``hoigen demo`` on
the 2-core CPU). The bundled furniture is built as one and ``hoigen.io.mesh.load_mesh`` gives one for
every file; code that needs trimesh's own members (sampling, export to other formats) asks
``to_trimesh``.

Conventions: right-handed, +Y up, metres; faces wind counter-clockwise seen from outside.
"""

from __future__ import annotations

import numpy as np

# trimesh.creation.box's corner order and faces, so that a box built here is the same arrays
BOX_CORNERS = (
    np.array(
        [[-1, -1, -1], [-1, -1, 1], [-1, 1, -1], [-1, 1, 1], [1, -1, -1], [1, -1, 1], [1, 1, -1], [1, 1, 1]],
        dtype=np.float64,
    )
    / 2.0
)
BOX_FACES = np.array(
    [[1, 3, 0], [4, 1, 0], [0, 3, 2], [2, 4, 0], [1, 7, 3], [5, 1, 4],
     [5, 7, 1], [3, 7, 2], [6, 4, 2], [2, 7, 6], [6, 5, 4], [7, 5, 6]],
    dtype=np.int64,
)  # fmt: skip


class TriangleMesh:
    """vertices (V, 3) float64, faces (F, 3) int64; the members mirror trimesh's of the same name
    (files: ``hoigen.io.mesh.write_mesh``)."""

    def __init__(self, vertices, faces):
        self.vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)

    def copy(self) -> TriangleMesh:
        return TriangleMesh(self.vertices.copy(), self.faces.copy())

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) the smallest and the largest coordinates."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    @property
    def extents(self) -> np.ndarray:
        """(3,) the size of the bounding box."""
        return self.vertices.max(0) - self.vertices.min(0)

    def apply_translation(self, offset) -> TriangleMesh:
        self.vertices = self.vertices + np.asarray(offset, dtype=np.float64)
        return self

    def apply_scale(self, factor: float) -> TriangleMesh:
        self.vertices = self.vertices * float(factor)
        return self

    def apply_transform(self, matrix) -> TriangleMesh:
        """Apply a (4, 4) rigid or scaling transform in place; a reflection flips the face winding."""
        m = np.asarray(matrix, dtype=np.float64)
        self.vertices = self.vertices @ m[:3, :3].T + m[:3, 3]
        if np.linalg.det(m[:3, :3]) < 0:
            self.faces = self.faces[:, ::-1].copy()
        return self

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit normals (zero for a degenerate face)."""
        tri = self.vertices[self.faces]  # (F, 3, 3)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(norm > 1e-300, n / np.maximum(norm, 1e-300), 0.0)

    @property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) face normals summed at each vertex weighted by the corner angle, unitised (as trimesh)."""
        tri = self.vertices[self.faces]  # (F, 3, 3)
        angles = np.empty((len(self.faces), 3))
        for k in range(3):  # the angle at corner k
            a = tri[:, (k + 1) % 3] - tri[:, k]
            b = tri[:, (k + 2) % 3] - tri[:, k]
            cos = (a * b).sum(1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
            angles[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
        fn = self.face_normals
        ok = (fn * fn).sum(1) > 0.5
        summed = np.zeros_like(self.vertices)
        for k in range(3):
            np.add.at(summed, self.faces[ok, k], fn[ok] * angles[ok, k, None])
        norm = np.linalg.norm(summed, axis=1, keepdims=True)
        return np.where(norm > 1e-12, summed / np.maximum(norm, 1e-300), 0.0)

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False)


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A Wavefront OBJ of vertices (V, 3) and faces (F, 3) (written 1-based)."""
    v = "\n".join("v " + " ".join(f"{c:.10g}" for c in row) for row in vertices)
    f = "\n".join(f"f {a} {b} {c}" for a, b, c in np.asarray(faces) + 1)
    return f"# hoigen\n{v}\n{f}\n"


def box(extents, centre=(0.0, 0.0, 0.0)) -> TriangleMesh:
    """An axis-aligned box of ``extents`` (3,) centred at ``centre`` (3,)."""
    corners = BOX_CORNERS * np.asarray(extents, dtype=np.float64) + np.asarray(centre, dtype=np.float64)
    return TriangleMesh(corners, BOX_FACES.copy())


def submesh(vertices: np.ndarray, faces: np.ndarray) -> TriangleMesh:
    """The mesh of some faces (K, 3) of a larger one's vertices (V, 3): only the vertices they use,
    renumbered, in index order."""
    used, inverse = np.unique(faces, return_inverse=True)
    return TriangleMesh(np.asarray(vertices)[used], inverse.reshape(-1, 3))


def concatenate(meshes) -> TriangleMesh:
    """One mesh of several (anything with ``vertices`` and ``faces``), in order, vertices not merged."""
    vertices, faces, start = [], [], 0
    for m in meshes:
        v = np.asarray(m.vertices, dtype=np.float64)
        vertices.append(v)
        faces.append(np.asarray(m.faces, dtype=np.int64) + start)
        start += len(v)
    return TriangleMesh(np.concatenate(vertices), np.concatenate(faces))
