"""The objects a request can name: the bundled furniture, and meshes uploaded to the server.

An upload is read exactly as ``hoigen generate --object`` reads a file (``hoigen.io.mesh.load_mesh``)
and then checked as a request's object is (``check_object_size``, unplaced), so that a mesh the CLI
would refuse is refused at upload with the same one-line message, naming the user's file name
instead of the server's temporary path.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from hoigen.errors import HoigenError
from hoigen.geometry import furniture

BUNDLED = {"chair": furniture.chair, "stool": furniture.stool, "sofa": furniture.sofa,
           "bed": furniture.bed, "table": furniture.table}  # fmt: skip
UPLOAD_SUFFIXES = (".obj", ".ply", ".stl", ".glb")  # single-file formats (a .gltf names other files)


def bundled_meshes() -> dict[str, object]:
    """id -> trimesh of every bundled object, in its own frame (floor y = 0, front +Z): the furniture,
    and the bundled room's other pieces (its coffee table) under their mesh file's name."""
    from hoigen.io.mesh import load_mesh
    from hoigen.serve.scenes import ROOM

    meshes = {name: build()[0] for name, build in BUNDLED.items()}
    for path in sorted((ROOM.parent / "meshes").glob("*.obj")):
        if path.stem not in meshes:  # the room's chair, bed, ... are the furniture's shapes
            meshes[path.stem] = load_mesh(path)
    return meshes


def display_name(name: str) -> str:
    """The user's file name as shown back in messages: its last part, tame characters, at most 80."""
    base = re.split(r"[\\/]", str(name))[-1]
    return re.sub(r"[^A-Za-z0-9._ ()+-]", "_", base)[:80] or "upload"


def upload_suffix(name: str) -> str:
    """The mesh format of an upload's file name, or a HoigenError naming the formats taken."""
    suffix = Path(display_name(name)).suffix.lower()
    if suffix not in UPLOAD_SUFFIXES:
        raise HoigenError(
            f"unsupported mesh format {suffix or '(none)'!r} (upload one of {', '.join(UPLOAD_SUFFIXES)})",
            display_name(name),
        )
    return suffix


def read_upload(path: Path, name: str, max_faces: int):
    """Load and check the uploaded file ``path`` (the server's) sent as ``name`` (the user's).

    Returns the trimesh; on any problem removes ``path``'s folder and raises a HoigenError that
    names ``name``.
    """
    from hoigen.io.mesh import load_mesh
    from hoigen.pipeline.engine.scene import check_object_size

    shown = display_name(name)
    try:
        try:
            mesh = load_mesh(path)
        except HoigenError as e:
            raise HoigenError(str(e).replace(str(path), shown)) from None
        if len(mesh.faces) > max_faces:
            raise HoigenError(
                f"the mesh has {len(mesh.faces):,} faces; this server takes at most {max_faces:,}", shown
            )
        # the size check of a request, before anyone places it: wrong units are refused here
        check_object_size(mesh, shown)
    except BaseException:
        shutil.rmtree(path.parent, ignore_errors=True)
        raise
    return mesh
