"""A scene ready for generation: the placed objects and walls of a scene file, their fields, the
floor map, and the checks that need geometry (overlaps, tasks, start and end, reachable seats).

Walls become boxes ``WALL_THICKNESS`` thick and ``WALL_HEIGHT`` high over their floor segments,
obstacles like any object that no task may name. Conventions: right-handed, +Y up, metres; a goal
root is planar (x, z, fx, fz).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.object_field import ObjectField, sample_triangles
from hoigen.geometry.scene_field import FloorMap, SceneField
from hoigen.geometry.triangle_mesh import concatenate
from hoigen.io.scene import SceneFile

WALL_HEIGHT, WALL_THICKNESS = 2.4, 0.1
OVERLAP_DEPTH = 0.03  # m: surface deeper than this inside another object ...
OVERLAP_SHARE = 0.02  # ... on more than this share of an object's surface samples is an overlap
BODY_RADIUS = 0.3  # m: the floor map grown by this is where a walking body's centre may not go
APPROACH = 0.6  # m in front of a goal: where the walk onto the target ends
MAP_MARGIN = 1.5  # m of floor around the scene's objects, starts and ends


def field_cache_dir() -> Path:
    """Where object fields are kept between runs (``HOIGEN_CACHE`` or ~/.cache/hoigen)."""
    return Path(os.environ.get("HOIGEN_CACHE", Path.home() / ".cache" / "hoigen")) / "fields"


@dataclass
class Scene:
    path: str
    names: list[str]
    meshes: list  # a TriangleMesh per object, world frame (walls last)
    mesh_paths: list[str]
    walls: list[str]  # the names that are walls
    field: SceneField  # targeting the first object until told otherwise
    floor: FloorMap
    alone: bool = False  # one object sensed alone (``hoigen.io.scene.SceneFile.alone``)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def union_mesh(self):
        """Every object and wall as one mesh (what the outputs show)."""
        return concatenate(self.meshes)


def wall_mesh(x0: float, z0: float, x1: float, z1: float):
    """A box over the floor segment (x0, z0)-(x1, z1), WALL_THICKNESS thick, WALL_HEIGHT high."""
    import trimesh

    d = np.array([x1 - x0, z1 - z0])
    length = float(np.linalg.norm(d))
    m = trimesh.creation.box((length, WALL_HEIGHT, WALL_THICKNESS))
    yaw = np.arctan2(-d[1], d[0])  # the box's +X along the segment
    rot = trimesh.transformations.rotation_matrix(yaw, [0, 1, 0])
    rot[:3, 3] = [(x0 + x1) / 2, WALL_HEIGHT / 2, (z0 + z1) / 2]
    m.apply_transform(rot)
    return m


def _placed(sf: SceneFile) -> list[tuple[str, object, np.ndarray, str, bool]]:
    """(name, world mesh, object-to-world, path, is wall) of every object and wall, sizes checked."""
    out = []
    for o in sf.objects:
        mesh = o.mesh.copy()
        mesh.apply_transform(o.placement)
        check_object_size(mesh, sf.path, o.name, 40.0 if o.wall else 12.0)
        out.append((o.name, mesh, o.placement, o.mesh_path, o.wall))
    for j, (x0, z0, x1, z1) in enumerate(sf.walls):
        length = float(np.hypot(x1 - x0, z1 - z0))
        if not 0.1 <= length <= 40.0:
            raise HoigenError(f"wall {j} is {length:.2f} m long (0.1-40 m)", sf.path)
        out.append((f"wall_{j}", wall_mesh(x0, z0, x1, z1), np.eye(4), sf.path, True))
    names = [n for n, *_ in out]
    if len(set(names)) != len(names):
        raise HoigenError("object names must differ from the walls' names (wall_0, wall_1, ...)", sf.path)
    return out


def check_object_size(mesh_world, where, name: str | None = None, largest: float = 12.0) -> np.ndarray:
    """Refuse a placed mesh whose bounding box diagonal is outside 0.2 m - ``largest`` (wrong units or
    scale); returns its bounds (2, 3). ``name``: the object's in a scene (None: the one object)."""
    bounds = np.asarray(mesh_world.bounds)  # (2, 3)
    size = bounds[1] - bounds[0]
    if not 0.2 <= float(np.linalg.norm(size)) <= largest:
        shown = "[" + ", ".join(f"{v:.3g}" for v in size) + "]"  # 3 digits: a 0.5 mm object is not [0.0, ...]
        if name is None:
            raise HoigenError(
                f"object is {shown} m: absurdly {'small' if size.max() < 1 else 'large'}"
                " (wrong units or scale?)",
                where,
            )
        raise HoigenError(f"object {name!r} is {shown} m: absurd (wrong units or scale?)", where)
    return bounds


def _check_overlaps(names, meshes, fields, walls: set, path) -> None:
    """Objects may touch but not sink into one another (walls may: they meet at the corners)."""
    boxes = [np.asarray(m.bounds) for m in meshes]
    surface: dict[int, np.ndarray] = {}  # object -> (P, 3) surface samples, made once
    for a in range(len(meshes)):
        for b in range(len(meshes)):
            if a == b or {names[a], names[b]} <= walls:
                continue
            if np.any(boxes[a][0] > boxes[b][1]) or np.any(boxes[b][0] > boxes[a][1]):
                continue
            if a not in surface:
                surface[a] = sample_triangles(
                    np.asarray(meshes[a].vertices)[np.asarray(meshes[a].faces)], 0.05
                )[0]
            depth = fields[b].signed_distance(surface[a])  # (P,) + inside b
            if np.mean(depth > OVERLAP_DEPTH) > OVERLAP_SHARE:
                raise HoigenError(f"objects {names[a]!r} and {names[b]!r} overlap: move one of them", path)


def build_scene(sf: SceneFile, points: list | tuple = ()) -> Scene:
    """Fields (cached in ``field_cache_dir``) and the floor map of a scene; ``points``: floor (x, z)
    points the map must cover (the start and the end)."""
    placed = _placed(sf)
    cache = field_cache_dir()
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError:
        cache = None
    fields = []
    for _, mesh, placement, _, wall in placed:
        res = 0.05 if wall else 0.03  # a wall is a plain box: a coarser grid is exact enough
        if cache is None:
            fields.append(ObjectField(mesh, placement, resolution=res))
        else:
            fields.append(ObjectField.cached(mesh, placement, cache, resolution=res))
    names = [n for n, *_ in placed]
    meshes = [m for _, m, *_ in placed]
    _check_overlaps(names, meshes, fields, {n for n, *_, w in placed if w}, sf.path)
    xz = np.concatenate(
        [np.asarray(m.bounds)[:, [0, 2]] for m in meshes] + [np.asarray(points, float).reshape(-1, 2)]
    )
    floor = FloorMap(fields, xz.min(0) - MAP_MARGIN, xz.max(0) + MAP_MARGIN)
    walls = [n for n, *_, w in placed if w]
    paths = [p for *_, p, _ in placed]
    return Scene(sf.path, names, meshes, paths, walls, SceneField(fields, names, 0, floor), floor)


def check_point(scene: Scene, what: str, xzy) -> None:
    """A start or end on free floor, inside the walls."""
    x, z = float(xzy[0]), float(xzy[1])
    column = np.stack([np.full(12, x), np.linspace(0.1, 1.7, 12), np.full(12, z)], axis=1)
    d = scene.field.distance(column).min()
    if d < 0.15:
        hit = int(np.argmax([f.signed_distance(column).max() for f in scene.field.fields]))
        raise HoigenError(
            f"the {what} point ({x:.2f}, {z:.2f}) is inside or against {scene.names[hit]!r}", scene.path
        )
    if scene.walls:
        labels = scene.floor.pieces(BODY_RADIUS)
        c = labels[scene.floor.cell_of((x, z))]
        border = np.unique(np.concatenate([labels[[0, -1]].ravel(), labels[:, [0, -1]].ravel()]))
        enclosed = set(np.unique(labels)) - set(border) - {0}
        if enclosed and c in border:
            raise HoigenError(f"the {what} point ({x:.2f}, {z:.2f}) is outside the walls", scene.path)


def approach_point(floor: FloorMap, root: np.ndarray, action: int) -> np.ndarray | None:
    """The floor point (2,) where a walk onto (or off) a seated or lying root (4,) ends (starts),
    None where there is none: the first floor clear of the object under the root (by
    ``BODY_RADIUS``) at least ``APPROACH`` in front of a seat, or beside a bed on the nearer side
    (a person gets onto a bed from its side; the lying root faces along the bed), if that floor is
    clear of everything else too."""
    from hoigen.data.clips import LIEDOWN

    owner = floor.owner(root[:2])
    everything = floor.blocked(None, BODY_RADIUS)
    own = floor.blocked(only=owner, radius=BODY_RADIUS) if owner is not None else np.zeros_like(everything)
    fwd = root[2:4]
    if action == LIEDOWN:
        steps, sides = (
            np.arange(0.3, 2.5, floor.cell),
            (np.array([fwd[1], -fwd[0]]), np.array([-fwd[1], fwd[0]])),
        )
    else:
        steps, sides = np.arange(APPROACH, 2.0, floor.cell), (fwd,)
    best = None
    for s in sides:
        pts = root[:2] + steps[:, None] * s  # (S, 2)
        off = np.flatnonzero(~floor.hits(own, pts))  # off the object itself
        if len(off) and not floor.hits(everything, pts[off[0]][None])[0]:  # and nothing else there
            if best is None or steps[off[0]] < best[0]:
                best = (steps[off[0]], pts[off[0]])
    return None if best is None else best[1]


def goal_admissible(scene: Scene, target: int, start_xz, action: str):
    """A predicate on goals of the target: the seat is reachable on foot from ``start_xz`` (its
    approach point lies in the start's piece of free floor, every object in the way) and no other
    object blocks the body on it (pelvis, thighs and chest clear of the other objects by 5 cm)."""
    labels = scene.floor.pieces(BODY_RADIUS)  # the planner's map: the target in the way too, but its goal
    home = labels[scene.floor.cell_of(start_xz)]
    others = scene.field.targeting(scene.names[target]).others()

    from hoigen.data.clips import LIEDOWN, SIT

    def ok(goal) -> bool:
        p, f = np.asarray(goal.position, float), np.asarray(goal.forward, float)
        approach = approach_point(scene.floor, goal.root, LIEDOWN if action == "lie" else SIT)
        if approach is None or home == 0 or labels[scene.floor.cell_of(approach)] != home:
            return False
        up = np.array([0.0, 1.0, 0.0])
        body = [p, p + 0.3 * up, p + 0.6 * up]
        if action == "sit":
            body += [p + 0.25 * f, p + 0.45 * f]  # thighs
        pts = np.stack(body)
        return all(o.distance(pts).min() > 0.05 for o in others)

    return ok
