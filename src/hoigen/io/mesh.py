"""Mesh loading with one-line errors, and object placements on the floor.

Conventions: right-handed, +Y up, metres. A placement puts an object (given in its own frame, floor at
y = 0) on the floor at (x, 0, z), turned by ``yaw`` degrees about +Y (counter-clockwise seen from above,
0 = the object's own axes, so its front keeps facing +Z) and scaled uniformly. Degrees appear only here,
at the user-input boundary. Matrices are 4x4 and act on column vectors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.rotations import yaw_to_mat
from hoigen.geometry.triangle_mesh import TriangleMesh, obj_text
from hoigen.io.atomic import atomic_write
from hoigen.io.obj import read_obj
from hoigen.io.untrusted import check_path

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf")
# metres: furniture is a few metres across; beyond this a file has garbage numbers or wrong units, and
# squared extents and cross products would overflow float64 (1e300 -> inf)
MAX_COORDINATE = 1e6


def _regular_files_only(path: Path):
    """trimesh's resolver for the files a mesh refers to (a glTF's buffers, an OBJ's materials):
    inside the mesh's folder (trimesh's own rule) and regular files only (a FIFO there would block
    the read forever, a device never end)."""
    from trimesh.resolvers import FilePathResolver

    class RegularFilesOnly(FilePathResolver):
        def absolute(self, name: str) -> Path:
            found = super().absolute(name)
            if found.exists() and not found.is_file():
                raise ValueError(f"{name!r} is not a regular file")
            return found

    return RegularFilesOnly(str(path))


def _read_any(path: Path):
    import trimesh

    try:
        return trimesh.load(str(path), process=False, resolver=_regular_files_only(path))
    except HoigenError:
        raise
    except Exception as exc:  # trimesh raises many types on corrupt input; all are user-input errors
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise HoigenError(f"cannot read mesh ({reason})", path) from exc


def _as_single_mesh(loaded, path: Path) -> TriangleMesh:
    """A Trimesh, or a Scene concatenated with its node transforms applied, -> one TriangleMesh."""
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if not parts:
            raise HoigenError("the file holds no triangle faces", path)
        loaded = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    if isinstance(loaded, trimesh.Trimesh):
        return TriangleMesh(loaded.vertices, loaded.faces)
    raise HoigenError(f"the file holds no triangle mesh (got {type(loaded).__name__})", path)


def _validate(mesh, path: Path) -> None:
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise HoigenError(f"the mesh vertices are not 3-D points (shape {vertices.shape})", path)
    if faces.ndim != 2 or len(faces) == 0:
        raise HoigenError("the mesh has no faces", path)
    if faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
        raise HoigenError("the mesh has face indices outside its vertex list", path)
    if not np.all(np.abs(vertices) < MAX_COORDINATE):  # NaN compares False too
        raise HoigenError(
            f"vertex coordinates are not finite or absurdly large (beyond {MAX_COORDINATE:,.0f} m)", path
        )
    used = vertices[np.bincount(faces.ravel(), minlength=len(vertices)) > 0]  # np.unique: 0.6 s on 1M faces
    extent = used.max(axis=0) - used.min(axis=0)
    if np.any(extent <= 1e-9):
        raise HoigenError(
            f"the mesh is degenerate (bounding box extents {extent.tolist()} have no volume)", path
        )
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1)
    if not np.any(area2 > 1e-14 * max(float(extent.max()) ** 2, 1e-30)):
        raise HoigenError("the mesh is degenerate (every face has zero area)", path)


def load_mesh(path: str | Path):
    """Read a triangle mesh from OBJ, PLY, STL, GLB or glTF.

    Scenes (glTF/GLB, multi-object OBJ) are concatenated into one mesh with their node transforms applied.

    Parameters
    ----------
    path : str or Path
        The mesh file.

    Returns
    -------
    TriangleMesh
        Vertices (V, 3) float64 and faces (F, 3) int64, unprocessed (vertices not merged). OBJ files
        are read by ``hoigen.io.obj`` (no trimesh import: a cold start 0.3-0.4 s shorter), the other
        formats by trimesh.

    Raises
    ------
    HoigenError
        One line naming the file: missing, unsupported suffix, unreadable or corrupt, no faces,
        vertex coordinates NaN, infinite or beyond ``MAX_COORDINATE`` metres, or degenerate (zero-volume
        bounding box or every face of zero area).
    """
    path = check_path(path, "the mesh file")
    if not path.exists():
        raise HoigenError("mesh file not found", path)
    if not path.is_file():
        raise HoigenError("not a file", path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise HoigenError(
            f"unsupported mesh format {path.suffix!r} (use one of {', '.join(MESH_SUFFIXES)})", path
        )
    # trimesh computes normals and applies node transforms on whatever numbers the file holds (NaN,
    # 1e300): numpy's warnings on those would bury the one-line error that _validate gives for them
    with np.errstate(all="ignore"):
        mesh = read_obj(path) if path.suffix.lower() == ".obj" else _as_single_mesh(_read_any(path), path)
    try:
        _validate(mesh, path)
    except HoigenError:
        raise
    except Exception as exc:  # malformed arrays from a half-parsed file
        raise HoigenError(f"cannot read mesh ({type(exc).__name__})", path) from exc
    return mesh


def placement_matrix(x: float, z: float, yaw_deg: float, scale: float = 1.0) -> np.ndarray:
    """Object-to-world 4x4 = T(x, 0, z) @ R_Y(yaw) @ scale (uniform).

    Parameters
    ----------
    x, z : float
        Floor position of the object's origin, metres.
    yaw_deg : float
        Rotation about +Y in degrees, counter-clockwise seen from above; 0 keeps the object's +Z front on +Z.
    scale : float
        Uniform scale factor, > 0.

    Returns
    -------
    np.ndarray
        (4, 4) float64.
    """
    if not scale > 0 or not np.isfinite(scale):
        raise ValueError(f"scale must be a positive finite number, got {scale}")
    m = np.eye(4)
    m[:3, :3] = yaw_to_mat(np.deg2rad(float(yaw_deg))) * float(scale)
    m[0, 3], m[2, 3] = float(x), float(z)
    return m


# a mesh's own up axis -> +Y up: Z-up (Blender, many CAD exports; front -Y) turns -90 degrees about X,
# (x, y, z) -> (x, z, -y), so its floor z = 0 becomes y = 0 and its -Y front faces +Z
UP_AXES = {"y": np.eye(4), "z": np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])}


def parse_placement(text: str) -> np.ndarray:
    """Parse ``"x,z,yaw[,scale]"`` (metres, degrees, factor) into a (4, 4) object-to-world matrix.

    Raises
    ------
    HoigenError
        When the text does not hold 3 or 4 finite numbers, or the scale is not positive.
    """
    fields = [f.strip() for f in str(text).split(",")]
    if len(fields) not in (3, 4):
        raise HoigenError(f"placement {text!r} must be 'x,z,yaw' or 'x,z,yaw,scale'")
    try:
        values = [float(f) for f in fields]
    except ValueError as exc:
        raise HoigenError(f"placement {text!r} must hold numbers: 'x,z,yaw[,scale]'") from exc
    if not all(np.isfinite(values)):
        raise HoigenError(f"placement {text!r} must hold finite numbers")
    scale = values[3] if len(values) == 4 else 1.0
    if scale <= 0:
        raise HoigenError(f"placement {text!r}: the scale must be positive")
    return placement_matrix(values[0], values[1], values[2], scale)


def write_mesh(mesh, path: str | Path) -> Path:
    """Write a mesh file, atomically: a ``TriangleMesh`` as OBJ ``v`` / ``f`` lines (no trimesh
    import), any other mesh or format through trimesh's exporter."""
    path = Path(path)
    if isinstance(mesh, TriangleMesh) and path.suffix.lower() == ".obj":
        with atomic_write(path, "w") as fh:
            fh.write(obj_text(mesh.vertices, mesh.faces))
        return path
    if isinstance(mesh, TriangleMesh):
        mesh = mesh.to_trimesh()
    with atomic_write(path) as fh:
        mesh.export(fh, file_type=path.suffix.lstrip(".").lower())
    return path
