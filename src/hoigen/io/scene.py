"""Scene files: several placed objects, walls and a task list, from JSON or from a GLB/glTF.

JSON (mesh paths relative to the file)::

    {"objects": [{"name": "desk", "mesh": "meshes/desk.obj", "placement": [x, z, yaw, scale]}, ...],
     "walls": [[x0, z0, x1, z1], ...],                  # optional, floor segments in metres
     "tasks": ["sit:desk", {"action": "lie", "object": "bed"}],   # optional
     "start": [x, z, yaw], "end": [x, z, yaw]}           # optional

GLB / glTF: every node holding a mesh is an object, its name the node's name and its placement the
node's world transform (scale included); nodes named ``wall*`` are walls (obstacles, never targets).

Conventions: right-handed, +Y up, metres; yaw in degrees about +Y (``hoigen.io.mesh.placement_matrix``).
Every problem is a one-line ``HoigenError`` naming the file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.triangle_mesh import TriangleMesh
from hoigen.io.untrusted import (
    MAX_JSON_BYTES,
    MAX_NUMBER,
    check_path,
    load_json,
    numbers,
    read_limited,
    shown,
)

SCENE_SUFFIXES = (".json", ".glb", ".gltf")
NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")
MAX_OBJECTS = 64
MAX_WALLS = 1024  # a floor plan's segments: a house has a few hundred at most


@dataclass
class SceneObject:
    name: str | None  # None: the one object of a single-mesh request
    mesh: TriangleMesh  # in the object's own frame
    placement: np.ndarray  # (4, 4) object -> world
    mesh_path: str  # where it came from, for error messages
    wall: bool = False  # an obstacle that no task may name


@dataclass
class SceneFile:
    """What a scene file holds; checks that need geometry are ``hoigen.pipeline.engine.scene``'s."""

    path: str
    objects: list[SceneObject]
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (W, 4) x0, z0, x1, z1
    tasks: list[tuple[str, str]] = field(default_factory=list)  # (action, object name)
    start: tuple[float, float, float] | None = None
    end: tuple[float, float, float] | None = None
    # one mesh sensed alone (``hoigen generate --object``, the evaluation's clips): the single-object
    # chains, its field built fresh, every seat admissible; False: a room planned around its objects
    alone: bool = False
    # what was read from a file's geometry, for summary.json and the one line printed: a room's frame
    # and the place each task took (``hoigen.pipeline.room``), an object's detected units; None: nothing
    detected: dict | None = None


def parse_task(text, where) -> tuple[str, str]:
    """``"sit:desk"`` or ``{"action": "sit", "object": "desk"}`` -> ("sit", "desk")."""
    if isinstance(text, dict):
        action, name = text.get("action"), text.get("object")
    elif isinstance(text, str) and text.count(":") == 1:
        action, name = text.split(":")
    else:
        raise HoigenError(f"a task must be 'ACTION:OBJECT' (e.g. sit:desk), got {shown(text)}", where)
    if action not in ("sit", "lie"):
        raise HoigenError(f"unknown action {shown(action)} in task {shown(text)}: choose sit or lie", where)
    if not isinstance(name, str) or not name:
        raise HoigenError(f"task {shown(text)} names no object", where)
    return action, name


def _numbers(value, n: int, what: str, where) -> tuple[float, ...]:
    if not isinstance(value, list | tuple):
        raise HoigenError(f"{what} must be a list of {n} numbers, got {shown(value)}", where)
    return numbers(value, (n,), what, where)


def _check_name(name, where) -> str:
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise HoigenError(f"object name {shown(name)} must be 1-64 letters, digits, '_', '.' or '-'", where)
    return name


def _read_json(path: Path) -> SceneFile:
    from hoigen.io.mesh import load_mesh

    doc = load_json(read_limited(path, "the scene", MAX_JSON_BYTES), path, "the scene")
    meshes: dict[Path, object] = {}  # one load per file: several chairs may share a mesh

    def load(value, where) -> tuple[object, str]:
        mesh_path = (path.parent / check_path(value, "the mesh", where)).resolve()
        if mesh_path not in meshes:
            meshes[mesh_path] = load_mesh(mesh_path)
        return meshes[mesh_path], str(mesh_path)

    return scene_from_dict(doc, path, load)


def scene_from_dict(doc, path, load, mesh_key: str = "mesh") -> SceneFile:
    """The scene of a JSON document ``doc`` (the module docstring's layout), checked as a file's is.

    ``path``: what messages name (a file, or a request's field); ``load(value, where) -> (mesh,
    mesh_path)`` gives the mesh of an object's ``mesh_key`` value (a file's relative path; ``hoigen
    serve``'s scenes name the server's own objects under ``"object"`` instead).
    """
    from hoigen.io.mesh import placement_matrix

    if not isinstance(doc, dict) or not isinstance(doc.get("objects"), list) or not doc["objects"]:
        raise HoigenError('a scene needs "objects": a non-empty list', path)
    unknown = sorted(set(doc) - {"objects", "walls", "tasks", "start", "end"})
    if unknown:
        raise HoigenError(f"unknown scene fields {', '.join(unknown)}", path)
    if len(doc["objects"]) > MAX_OBJECTS:  # before any mesh loads
        raise HoigenError(f"the scene has {len(doc['objects'])} objects (at most {MAX_OBJECTS})", path)
    ref = "PATH" if mesh_key == "mesh" else "ID"
    objects = []
    for i, o in enumerate(doc["objects"]):
        where = f"{path} (object {i})"
        if not isinstance(o, dict) or set(o) - {"name", mesh_key, "placement"} or mesh_key not in o:
            raise HoigenError(
                f'an object is {{"name": ..., "{mesh_key}": {ref}, "placement": [x, z, yaw, scale]}}', where
            )
        name = _check_name(o.get("name", f"object_{i}"), where)
        placement = o.get("placement", [0, 0, 0])
        p = _numbers(
            placement, 3 if isinstance(placement, list) and len(placement) == 3 else 4, "placement", where
        )
        if len(p) == 4 and not 0.0 < p[3] <= 100.0:
            raise HoigenError(f"the placement's scale must be in (0, 100], got {p[3]}", where)
        mesh, mesh_path = load(o[mesh_key], where)
        objects.append(SceneObject(name, mesh, placement_matrix(*p), mesh_path))
    walls = doc.get("walls", [])
    if not isinstance(walls, list) or len(walls) > MAX_WALLS:
        raise HoigenError(f'"walls" must be a list of at most {MAX_WALLS} [x0, z0, x1, z1]', path)
    walls = np.array([_numbers(w, 4, f"wall {j}", path) for j, w in enumerate(walls)]).reshape(-1, 4)
    tasks = doc.get("tasks", [])
    if not isinstance(tasks, list):
        raise HoigenError('"tasks" must be a list such as ["sit:desk", "lie:bed"]', path)
    ends = {k: None if doc.get(k) is None else _numbers(doc[k], 3, k, path) for k in ("start", "end")}
    return _checked(SceneFile(str(path), objects, walls, [parse_task(t, path) for t in tasks], **ends))


def _read_gltf(path: Path) -> SceneFile:
    import trimesh

    from hoigen.io.mesh import _read_any, _validate

    with np.errstate(all="ignore"):
        loaded = _read_any(path)
    if not isinstance(loaded, trimesh.Scene):
        loaded = trimesh.Scene(loaded)
    objects = []
    for node in loaded.graph.nodes_geometry:
        transform, geometry = loaded.graph[node]
        mesh = loaded.geometry[geometry]
        if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
            continue
        where = f"{path} (node {node!r})"
        try:
            _validate(mesh, where)
        except HoigenError:
            raise
        except Exception as exc:
            raise HoigenError(f"cannot read the node's mesh ({type(exc).__name__})", where) from exc
        name = _check_name(node, where)
        transform = np.asarray(transform, float)
        if transform.shape != (4, 4) or not np.all(np.abs(transform) <= MAX_NUMBER):  # NaN fails too
            raise HoigenError(f"the node's transform is not finite or beyond +-{MAX_NUMBER:g}", where)
        mesh = TriangleMesh(mesh.vertices, mesh.faces)  # one kind of mesh, as load_mesh gives
        objects.append(SceneObject(name, mesh, transform, where, wall=name.lower().startswith("wall")))
    if not objects:
        raise HoigenError("the file holds no mesh nodes", path)
    return _checked(SceneFile(str(path), objects))


def _checked(scene: SceneFile) -> SceneFile:
    """The checks of every scene, however read: how many objects, unique names."""
    if len(scene.objects) > MAX_OBJECTS:
        raise HoigenError(f"the scene has {len(scene.objects)} objects (at most {MAX_OBJECTS})", scene.path)
    names = [o.name for o in scene.objects]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise HoigenError(f"object names must be unique: {', '.join(twice)} appear twice", scene.path)
    return scene


def read_scene(path: str | Path) -> SceneFile:
    """Read a JSON or GLB/glTF scene (see the module docstring)."""
    path = check_path(path, "the scene file")
    if not path.is_file():
        raise HoigenError("scene file not found" if not path.exists() else "not a file", path)
    if path.suffix.lower() not in SCENE_SUFFIXES:
        raise HoigenError(f"unsupported scene format {path.suffix!r} (use .json, .glb or .gltf)", path)
    return _read_json(path) if path.suffix.lower() == ".json" else _read_gltf(path)
