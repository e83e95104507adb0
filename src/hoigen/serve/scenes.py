"""A request's scene: several of the server's objects placed on the floor, walls and tasks, in memory.

``POST /generate`` takes ``"scene"`` as the JSON of a scene file (``hoigen.io.scene``) whose objects
name one of the server's objects under ``"object"`` (a bundled object or an upload's id) instead of
a mesh path. ``scene_file`` reads it with the scene files' own parser (``scene_from_dict``), so a
request's scene is checked exactly as a file is, and nothing in it becomes a path: an object is
looked up among the meshes the server holds. ``room`` is the bundled room of ``hoigen demo --scene``
in that form, the page's example.
"""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

from hoigen.errors import HoigenError
from hoigen.io.scene import SceneFile, scene_from_dict
from hoigen.io.untrusted import shown

ROOM = Path(str(files("hoigen") / "assets" / "room" / "room.json"))
WHERE = "scene"  # what the messages about a request's scene name: its field, as the CLI's name the file


def scene_file(doc, mesh_of, max_objects: int, max_walls: int, max_faces: int) -> SceneFile:
    """The ``SceneFile`` of a request's ``scene`` field, or a one-line HoigenError.

    ``mesh_of(id) -> (trimesh, shown name)``: the server's object of that id (HoigenError if none);
    ``max_faces``: of all objects together (each is placed, sensed and kept with the result).
    """
    if isinstance(doc, str):
        raise HoigenError("the server takes no scene file (hoigen generate does): send the scene", WHERE)
    if not isinstance(doc, dict):
        raise HoigenError(f'must be an object {{"objects": [...], "walls": [...]}}, got {doc!r:.80}', WHERE)
    for key, most in (("objects", max_objects), ("walls", max_walls)):
        items = doc.get(key)
        if isinstance(items, list) and len(items) > most:  # before any mesh is looked up
            raise HoigenError(f"{len(items)} {key}: this server takes at most {most} in a scene", WHERE)

    def load(value, where) -> tuple[object, str]:
        if not isinstance(value, str):
            raise HoigenError(
                f"the object must be a bundled object or an upload's id, got {shown(value)}", where
            )
        try:
            return mesh_of(value)
        except HoigenError as e:
            raise HoigenError(str(e), where) from None

    sf = scene_from_dict(doc, WHERE, load, mesh_key="object")
    faces = sum(len(o.mesh.faces) for o in sf.objects)
    if faces > max_faces:
        raise HoigenError(
            f"the objects have {faces:,} faces in all; this server takes at most {max_faces:,}", WHERE
        )
    return sf


def room() -> dict:
    """The bundled room as a request's scene: each object names the bundled object of its mesh file
    (``hoigen.serve.objects.bundled_meshes`` holds them all), walls, tasks, start and end as in the file."""
    doc = json.loads(ROOM.read_text())
    for o in doc["objects"]:
        o["object"] = Path(o.pop("mesh")).stem
    return doc
