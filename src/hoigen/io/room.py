"""Read any room: one mesh (or many nodes, merged) in any up axis, units and floor height -> hoigen's frame.

hoigen's world frame: right-handed, +Y up, metres, the floor at y = 0. A file's frame is found from
its geometry (each part can be given instead):

- up axis, +Y or +Z (a Z-up file turns as ``hoigen.io.mesh.UP_AXES``, its -Y front facing +Z): the one
  under which the mesh offers more to sit on (``_best_frame``: far more surface, else the better seat,
  else more level face area). Face areas alone mislead: a room's two long walls can outweigh its
  floor, a chair's backrest its seat;
- the floor: the lowest large horizontal layer (faces within 10 degrees of level covering at least
  FLOOR_COVER of the footprint, with at most FLOOR_BELOW of the area below it), or the top of a slab
  up to SLAB metres above it; a lone object without one stands on its lowest point;
- units, metres, centimetres or millimetres: the one that puts the height above the floor nearest
  a typical room's (ROOM_HEIGHT) or, without a floor (of MIN_FLOOR_AREA in those units), a typical
  piece of furniture's, within the plausible range (a chair 0.9 m = 90 cm = 900 mm).

``file_to_world`` (4x4, column vectors) = scale(units) @ translate(0, -floor, 0) @ rotate(up axis);
world vertices are rounded to 1 micrometre, so the same room in the other up axis or with its floor
moved (exact in a file's float) reads to the same numbers, bit for bit, and the same affordances; in
other units a file's precision (OBJ digits, PLY float32 millimetres: half a micrometre) can still
tip a coordinate over a rounding edge, and now and then a voxel (docs/eval/rooms: 98.8-99.4 % of
the affordances found again within 1 mm).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.affordances import VERTEX_EDGE, room_samples
from hoigen.geometry.goal_finder import RESOLUTION, grid_from_samples, local_goals, surface_columns
from hoigen.io.mesh import UP_AXES, load_mesh
from hoigen.io.untrusted import MAX_ROOM_BYTES, MAX_ROOM_FACES, MAX_ROOM_METRES, check_path

ROOM_SUFFIXES = (".ply", ".obj", ".glb", ".gltf")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNIT_NAMES = {"m": "metres", "cm": "centimetres", "mm": "millimetres"}
LEVEL = np.cos(np.deg2rad(10.0))  # a face this close to horizontal is level
FLOOR_COVER = 0.25  # a floor layer covers at least this fraction of the footprint's bounding box
FLOOR_BELOW = 0.05  # ... and has at most this fraction of the face area below it
# square metres: a smaller layer is a piece of furniture's (a sofa's or a bed's base, a chair's back)
MIN_FLOOR_AREA = 4.5
LEVEL_WEIGHT = 6.0  # the up-axis vote of a piece of furniture: the level share's weight against a score
SLAB = 0.3  # metres: a floor slab's top is at most this above its bottom
# metres above the floor: (typical, lowest, highest) of a room (floor to ceiling or furniture top)
# and of a lone piece of furniture
ROOM_HEIGHT = (2.6, 0.4, 8.0)
# a room whose seats do not tell its up axis: the frame whose height is nearer a room's by this much of
# log-ratio (a factor 1.35) wins; a 5 x 4 m room with 2.5 m walls read Z up is 4 m high
ROOM_FIT_MARGIN = 0.3
OBJECT_HEIGHT = (0.8, 0.1, 4.0)
LAYERS = 500  # height bins of the floor search over the mesh's height
DECIMALS = 6  # world vertices are rounded to micrometres
GROUNDED = 0.05  # a single object starting within this share of its extent of 0 along an axis stands on it


@dataclass(frozen=True)
class Frame:
    """How a file's coordinates map to hoigen's world frame, and where each part came from.

    up_axis : "y" or "z"; units : "m", "cm" or "mm"; floor : float, the floor's height along the up
    axis in file units; has_floor : whether a floor layer was found (else the lowest point);
    up_source, units_source : "detected" or "given" (the floor is always detected);
    file_to_world : (4, 4) float64.
    """

    up_axis: str
    up_source: str
    units: str
    units_source: str
    floor: float
    has_floor: bool
    file_to_world: np.ndarray

    def describe(self) -> str:
        where = "floor" if self.has_floor else "lowest point"
        return (
            f"{self.up_axis.upper()} up ({self.up_source}), {UNIT_NAMES[self.units]} ({self.units_source}), "
            f"{where} at {self.floor:.1f} {self.units} (detected)"
        )

    def as_dict(self) -> dict:
        """Plain JSON values (summary.json)."""
        return {
            "up_axis": self.up_axis,
            "up_source": self.up_source,
            "units": self.units,
            "units_source": self.units_source,
            "floor": float(self.floor),
            "has_floor": bool(self.has_floor),
            "file_to_world": self.file_to_world.tolist(),
        }


@dataclass(frozen=True)
class Room:
    """A room in hoigen's world frame: vertices (V, 3) float64, faces (F, 3) int64, and its frame."""

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    frame: Frame

    @property
    def file_to_world(self) -> np.ndarray:
        return self.frame.file_to_world

    def describe(self) -> str:
        """One line: 'room.ply: Z up (detected), centimetres (detected), floor at 130.0 cm (detected),
        1,000,000 faces'."""
        return f"{self.path.name}: {self.frame.describe()}, {len(self.faces):,} faces"


def _level_faces(normals: np.ndarray, centroids: np.ndarray, up: str) -> tuple[np.ndarray, np.ndarray]:
    """Heights (K,) and areas (K,) of the faces within 10 degrees of level under up axis ``up``, from the
    file's (F, 3) face normals (length = twice the area) and (F, 3) centroids."""
    axis = UP_AXES[up][1, :3]  # the file direction that becomes +Y
    area2 = np.linalg.norm(normals, axis=1)
    level = np.abs(normals @ axis) >= LEVEL * np.maximum(area2, 1e-300)
    return centroids[level] @ axis, 0.5 * area2[level]


def _floor_layers(v: np.ndarray, level, every) -> np.ndarray:
    """(L,) heights and (L,) areas of the large level layers of Y-up vertices (V, 3), lowest first
    (empty: none, or the lowest has more than FLOOR_BELOW of the area under it: a lone chair's seat is
    no floor). level, every: heights (K,) and areas (K,) of the level faces and of every face."""
    y, area = level
    lo, hi = v.min(axis=0), v.max(axis=0)
    width = max(hi[1] - lo[1], 1e-12) / LAYERS
    b = np.minimum(((y - lo[1]) / width).astype(np.int64), LAYERS - 1)
    hist = np.bincount(b, weights=area, minlength=LAYERS)
    near = hist + np.r_[0.0, hist[:-1]] + np.r_[hist[1:], 0.0]  # a layer on a bin edge
    cover = FLOOR_COVER * (hi[0] - lo[0]) * (hi[2] - lo[2])
    big = np.flatnonzero((near >= cover) & (near >= np.r_[0.0, near[:-1]]) & (near >= np.r_[near[1:], 0.0]))
    layers = {}
    for k in big:  # the area-weighted mean height of each layer's faces, and their area
        m = np.abs(b - k) <= 1
        layers[float(np.sum(y[m] * area[m]) / np.sum(area[m]))] = float(np.sum(area[m]))
    heights = np.array(sorted(layers))
    ey, earea = every
    if len(heights) and np.sum(earea[ey < heights[0] - 2 * width]) > FLOOR_BELOW * np.sum(earea):
        return heights[:0], heights[:0]
    return heights, np.array([layers[h] for h in heights])


def _frame(v_file: np.ndarray, level, every, up: str, units: str | None):
    """The frame under up axis ``up``: units, floor (file units), has_floor and the Y-up vertices.

    Per unit, the lowest large layer is a floor when it spans MIN_FLOOR_AREA (a chair's back, read as
    a floor, does not in its true units); the unit whose height above it is nearest the typical one
    of a room (with a floor) or of a piece of furniture, within the plausible range, wins.
    """
    v = v_file @ UP_AXES[up][:3, :3].T
    layers, areas = _floor_layers(v, level, every)
    ymin, ymax = float(v[:, 1].min()), float(v[:, 1].max())
    fits = []
    for rank, unit in enumerate([units] if units is not None else UNITS):
        s = UNITS[unit]
        has_floor = bool(len(layers)) and areas[0] * s * s >= MIN_FLOOR_AREA
        base = float(layers[0]) if has_floor else ymin
        typical, low, high = ROOM_HEIGHT if has_floor else OBJECT_HEIGHT
        h = (ymax - base) * s
        fit = abs(np.log(max(h, 1e-300) / typical)) if low <= h <= high else np.inf
        fits.append((fit, rank, unit, has_floor, base))
    _, _, unit, has_floor, base = min(fits)  # none plausible: the first (metres)
    floor = float(layers[layers <= base + SLAB / UNITS[unit]].max()) if has_floor else ymin
    return unit, floor, has_floor, v


def _to_world(up: str, unit: str, floor: float) -> np.ndarray:
    s = UNITS[unit]
    shift = np.eye(4)
    shift[1, 3] = -floor
    return np.diag([s, s, s, 1.0]) @ shift @ UP_AXES[up]


def _seat_grid(v_world: np.ndarray, faces: np.ndarray, edge: float):
    """goal_finder's grid of world-frame vertices between the seat heights and their backrests' tops."""
    pts, _ = room_samples(v_world, faces, edge=edge)
    pts = pts[(pts[:, 1] > 0.1) & (pts[:, 1] < 1.7)]
    return grid_from_samples(pts, pts.min(axis=0), 0.0) if len(pts) else None


def _best_frame(frames: dict, v_file: np.ndarray, faces: np.ndarray, total_area: float) -> str:
    """The up axis of the frames (up -> (units, floor, has_floor, level area)) that offers more to sit on.

    In a room (a frame with a floor), the surface to sit on (its share of the occupied columns of a
    coarse grid) decides when one frame has twice the other's: the seats and beds against the sides of
    the furniture. Else, with a floor either way, the frame whose height above its floor is clearly
    nearer a room's (ROOM_FIT_MARGIN). Else (a piece of furniture) goal_finder's best sit or lie score
    on a fine grid plus LEVEL_WEIGHT times the level share of the face area: a chair on its front is a
    bench, but one without a backrest. On the 154 annotated objects: Y up in metres 144 right, Z up in
    metres 148, Z up in centimetres 149, Y up in millimetres 135 (low tables read as centimetres).
    """
    world = {}
    for up, (unit, floor, _, _) in frames.items():
        m = _to_world(up, unit, floor)
        world[up] = v_file @ m[:3, :3].T + m[:3, 3]
    grids = {up: _seat_grid(v, faces, 2 * RESOLUTION) for up, v in world.items()}
    area = {  # the share of the occupied columns: the frames' units may differ, a share does not
        up: surface_columns(g, "sit") / max(np.count_nonzero(g.occ.any(axis=1)), 1) if g is not None else 0.0
        for up, g in grids.items()
    }
    lo, hi = sorted(area.values())
    if any(f[2] for f in frames.values()) and hi >= 2 * lo and hi > 0:
        return max(area, key=area.get)
    if all(f[2] for f in frames.values()):  # a floor either way: the height that is a room's, if clearly
        fit = {up: abs(np.log(max(float(v[:, 1].max()), 1e-9) / ROOM_HEIGHT[0])) for up, v in world.items()}
        (a, fa), (_, fb) = sorted(fit.items(), key=lambda kv: kv[1])
        if fb - fa >= ROOM_FIT_MARGIN:
            return a
    votes = {}
    for up, v in world.items():
        grid = _seat_grid(v, faces, VERTEX_EDGE)
        best = 0.0
        for action in ("sit", "lie") if grid is not None else ():
            with np.errstate(invalid="ignore"):  # a surface past the search's reach: inf - inf, dropped
                score = local_goals(grid, action, 1)[2]
            best = max(best, float(score[0])) if len(score) else best
        votes[up] = round(best + LEVEL_WEIGHT * frames[up][3] / max(total_area, 1e-300), 9)
    return max(votes, key=votes.get)


def detect_frame(vertices, faces, up_axis: str | None = None, units: str | None = None, where=None) -> Frame:
    """The frame of a mesh in a file's coordinates (a room or a single piece of furniture).

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        As read from the file.
    up_axis : "y", "z" or None (detect); units : "m", "cm", "mm" or None (detect).
    where : the file, named in errors.

    Raises
    ------
    HoigenError
        When the mesh has no level face at all (no floor, seat or table top to stand it on), or it is
        wider or taller than ``MAX_ROOM_METRES`` in every frame.
    """
    if up_axis is not None and up_axis not in UP_AXES:
        raise HoigenError(f"the up axis must be one of {', '.join(UP_AXES)}, got {up_axis!r}", where)
    if units is not None and units not in UNITS:
        raise HoigenError(f"the units must be one of {', '.join(UNITS)}, got {units!r}", where)
    v_file = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    candidates = [up_axis] if up_axis is not None else list(UP_AXES)
    tri = v_file[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centroids = tri.mean(axis=1)
    found = {}
    for up in candidates:
        level = _level_faces(normals, centroids, up)
        every = (centroids @ UP_AXES[up][1, :3], 0.5 * np.linalg.norm(normals, axis=1))
        unit, floor, has_floor, _ = _frame(v_file, level, every, up, units)
        found[up] = (unit, floor, has_floor, float(level[1].sum()))
    if all(f[3] <= 0.0 for f in found.values()):
        raise HoigenError("no floor found (no level face: nothing to stand on, sit on or lie on)", where)
    # a frame that makes the mesh wider or taller than a room can be is out (before any grid is made)
    used = v_file[np.bincount(faces.ravel(), minlength=len(v_file)) > 0]
    extent = {up: (used.max(axis=0) - used.min(axis=0)) * UNITS[f[0]] for up, f in found.items()}
    fits = {up: f for up, f in found.items() if np.all(extent[up] <= MAX_ROOM_METRES)}
    if not fits:
        up, (unit, *_) = next(iter(found.items()))
        size = " x ".join(f"{e:,.1f}" for e in np.abs(extent[up] @ UP_AXES[up][:3, :3].T)[[0, 2, 1]])
        raise HoigenError(
            f"the room is {size} m (read as {UNIT_NAMES[unit]}); at most {MAX_ROOM_METRES:g} m a side", where
        )
    found = fits
    total_area = 0.5 * float(np.linalg.norm(normals, axis=1).sum())
    up = _best_frame(found, v_file, faces, total_area) if len(found) > 1 else next(iter(found))
    unit, floor, has_floor, _ = found[up]
    return Frame(
        up_axis=up,
        up_source="given" if up_axis is not None else "detected",
        units=unit,
        units_source="given" if units is not None else "detected",
        floor=floor,
        has_floor=has_floor,
        file_to_world=_to_world(up, unit, floor),
    )


def read_room(path: str | Path, up_axis: str | None = None, units: str | None = None) -> Room:
    """Read a room (or one piece of furniture) from PLY, OBJ, GLB or glTF into hoigen's world frame.

    One mesh or many nodes (merged, their transforms applied); per-object segmentation is not used.
    Scan-like meshes (holes, duplicate vertices, no normals, non-manifold) are fine.

    Raises
    ------
    HoigenError
        One line naming the file: missing, unsupported suffix, over ``MAX_ROOM_BYTES`` or
        ``MAX_ROOM_FACES``, unreadable, no faces, non-finite or degenerate vertices (``load_mesh``), no
        floor found, or wider or taller than ``MAX_ROOM_METRES`` in its units.
    """
    path = check_path(path, "the room file")
    if path.suffix.lower() not in ROOM_SUFFIXES:
        raise HoigenError(
            f"unsupported room format {path.suffix!r} (use one of {', '.join(ROOM_SUFFIXES)})", path
        )
    if path.is_file() and os.stat(path).st_size > MAX_ROOM_BYTES:
        raise HoigenError(
            f"the room file is {os.stat(path).st_size:,} bytes; at most {MAX_ROOM_BYTES:,}", path
        )
    mesh = load_mesh(path)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) > MAX_ROOM_FACES:
        raise HoigenError(f"the room has {len(faces):,} faces; at most {MAX_ROOM_FACES:,} are read", path)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    frame = detect_frame(vertices, faces, up_axis, units, where=path)
    m = frame.file_to_world
    world = np.round(vertices @ m[:3, :3].T + m[:3, 3], DECIMALS)
    return Room(path, world, faces, frame)


def object_up_axis(vertices, given: str | None = None) -> tuple[str, str]:
    """The up axis of ONE piece of furniture's mesh (V, 3) in its file's axes, and "given" or "detected".

    A modelled piece of furniture stands on its ground plane: its lowest point along the up axis is at
    0. So +Z is up where the mesh starts at z = 0 and not at y = 0 (within GROUNDED of its extent), and
    +Y otherwise (glTF's convention, and what the rest of hoigen assumes). All 220 meshes of the data
    start at y = 0 and none at z = 0; turned Z up, each starts at z = 0 only. A mesh centred on its
    origin keeps +Y (``--up-axis z`` turns it).
    """
    if given is not None:
        return given, "given"
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    grounded = np.abs(lo) <= GROUNDED * np.maximum(hi - lo, 1e-12)
    return ("z" if grounded[2] and not grounded[1] else "y"), "detected"


def object_units(vertices, given: str | None = None) -> tuple[str, str]:
    """The units of ONE piece of furniture's mesh (V, 3), +Y up, and whether "given" or "detected".

    Detected only where metres are implausible (the box diagonal outside 0.2-12 m, the checks of
    ``hoigen.pipeline.engine.scene.check_object_size``): then the unit among centimetres and
    millimetres that puts the height nearest a piece of furniture's (OBJECT_HEIGHT) within its range
    and the diagonal within 0.2-12 m, else metres (and the size check names the problem). A mesh
    that is plausible in metres stays in metres. The up axis is ``object_up_axis``'s: the room
    detector's up-axis vote turned 21 of the data's 220 Y-up meshes.
    """
    if given is not None:
        return given, "given"
    v = np.asarray(vertices, dtype=np.float64)
    size = v.max(axis=0) - v.min(axis=0)
    diagonal = float(np.linalg.norm(size))
    if 0.2 <= diagonal <= 12.0:
        return "m", "detected"
    typical, low, high = OBJECT_HEIGHT
    fits = {
        u: abs(np.log(size[1] * s / typical))
        for u, s in UNITS.items()
        if u != "m" and low <= size[1] * s <= high and 0.2 <= diagonal * s <= 12.0
    }
    return (min(fits, key=fits.get) if fits else "m"), "detected"
