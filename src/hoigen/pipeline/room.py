"""Tasks in your own room: one mesh read in any axes and units, its seats and beds found, a scene made.

A room (``hoigen.io.room.read_room``: +Y up, metres, floor at y = 0) is cut by
``hoigen.geometry.affordances.find_affordances`` into pieces, each with its numbered affordances.
A task names an affordance in one of three ways:

- ``sit`` / ``lie``: the nearest of that action to where the person is (the start point, then the
  previous task's seat), walking on the room's walkable floor to its approach; the best of those
  within ``NEAR_SLACK`` of the nearest;
- ``sit:3``: affordance number 3 (``hoigen room show`` draws the numbers);
- ``lie@x,z``: the lie affordance nearest the floor point (x, z), metres.

The scene the chain runs (``room_scene``): each task's piece is an object of its own, placed in the
piece's own axes (its local frame turned by the piece's yaw, so its sensors read it as they read a
segmented chair); everything else above the floor is one obstacle, ``room``, that no task names
(the other pieces, walls, cupboards). The floor faces (within ``FLOOR_SKIN`` of y = 0: the chain's
floor is y = 0 already) and everything above ``TOP`` (ceilings, lamps; no body reaches it) are
left out. Each task's goal is its affordance's pelvis position and facing, as found.

Conventions: right-handed, +Y up, metres; yaw in degrees about +Y (0 faces +Z) at the boundary.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.affordances import (
    FLOOR_SKIN,
    TOP,
    Affordance,
    Affordances,
    FloorMap,
    approach_points,
    find_affordances,
)
from hoigen.geometry.triangle_mesh import TriangleMesh, submesh
from hoigen.io.room import Room, read_room
from hoigen.io.scene import SceneFile, SceneObject
from hoigen.io.untrusted import shown

TASK = re.compile(r"(sit|lie)(?::(\d{1,4})|@([-+]?[0-9.]+),([-+]?[0-9.]+))?")
START_DISTANCE = 3.0  # metres: the default start is the walkable floor this far from the first seat
ROOM_OBSTACLE = "room"
NEAR_SLACK = 0.5  # metres: affordances this much farther than the nearest count as as near


@dataclass(frozen=True)
class RoomTask:
    """A task on a room: its action and how it names the affordance (number, a point, or neither)."""

    action: str
    number: int | None = None
    near: tuple[float, float] | None = None

    def __str__(self) -> str:
        if self.number is not None:
            return f"{self.action}:{self.number}"
        if self.near is not None:
            return f"{self.action}@{self.near[0]:g},{self.near[1]:g}"
        return self.action


@dataclass(frozen=True)
class RoomPlan:
    """A room, what was found in it, and the affordance each task takes."""

    room: Room
    found: Affordances
    tasks: tuple[RoomTask, ...]
    chosen: tuple[Affordance, ...]

    def record(self) -> dict:
        """What summary.json says of the room: what was detected and what each task took."""
        return {
            "file": str(self.room.path),
            "line": self.room.describe(),
            "detected": self.room.frame.as_dict(),
            "faces": len(self.room.faces),
            "affordances": len(self.found.items),
            "tasks": [
                {"task": str(t), "line": task_line(t, a), **affordance_record(a)}
                for t, a in zip(self.tasks, self.chosen, strict=True)
            ],
        }


def task_line(task: RoomTask, a: Affordance) -> str:
    """``sit:3 -> 3 sit at (1.20, 0.45, -2.10) facing 90 degrees, backrest``."""
    x, y, z = a.position
    back = ", backrest" if a.backrest else ""
    at = f"({x:.2f}, {y:.2f}, {z:.2f})"
    return f"{task} -> {a.number} {a.action} at {at} facing {np.degrees(a.yaw):.0f} degrees{back}"


def affordance_record(a: Affordance) -> dict:
    return {
        "number": int(a.number),
        "action": a.action,
        "position": np.round(a.position, 4).tolist(),
        "forward": np.round(a.forward, 4).tolist(),
        "yaw_degrees": round(float(np.degrees(a.yaw)), 1),
        "backrest": bool(a.backrest),
    }


def parse_room_task(text, where=None) -> RoomTask:
    """``"sit"``, ``"lie:2"`` or ``"sit@1.5,-0.4"`` -> a RoomTask (a one-line HoigenError otherwise)."""
    m = TASK.fullmatch(text.strip()) if isinstance(text, str) else None
    if m is None:
        raise HoigenError(
            f"a room task is sit, lie, sit:N (affordance N of `hoigen room show`) or lie@X,Z (the one "
            f"nearest that floor point), got {shown(text)}",
            where,
        )
    action, number, x, z = m.groups()
    if number is not None:
        return RoomTask(action, number=int(number))
    if x is not None:
        try:
            near = (float(x), float(z))
        except ValueError:
            raise HoigenError(f"task {shown(text)}: X,Z must be numbers (metres)", where) from None
        return RoomTask(action, near=near)
    return RoomTask(action)


def _nearest(candidates: list[Affordance], xz: np.ndarray, floor: FloorMap | None = None) -> Affordance:
    """The best (lowest-numbered) of the candidates near ``xz`` (2,): a chair's seat facing out of it,
    not its sideways perches.

    Without ``floor`` (a point the user gave): those within ``NEAR_SLACK`` of the nearest, straight
    to the pelvis. With it (where the person is): the places on the pieces within ``NEAR_SLACK`` of
    the nearest piece, walking on the floor to a place's approach and on to its pelvis (a seat behind
    a wall is far; a piece is as near as its nearest place, as a person walks up to a sofa and then
    takes its best seat).
    """
    if floor is None:
        d = np.array([float(np.linalg.norm(a.position[[0, 2]] - xz)) for a in candidates])
        return min((a for a, di in zip(candidates, d, strict=True) if di <= d.min() + NEAR_SLACK),
                   key=lambda a: a.number)  # fmt: skip
    pos = np.stack([a.position for a in candidates])
    q = approach_points(pos, np.stack([a.forward for a in candidates]), candidates[0].action)  # (K, T, 2)
    d = (floor.walk_distance(xz, q) + np.linalg.norm(q - pos[:, None, [0, 2]], axis=-1)).min(axis=1)
    if not np.isfinite(d).any():  # no approach joined to where the person is: straight
        return _nearest(candidates, xz)
    piece = {}
    for a, di in zip(candidates, d, strict=True):
        piece[a.piece] = min(piece.get(a.piece, np.inf), di)
    near = min(piece.values()) + NEAR_SLACK
    return min((a for a in candidates if piece[a.piece] <= near), key=lambda a: a.number)


def choose(found: Affordances, task: RoomTask, here_xz: np.ndarray, path) -> Affordance:
    """The affordance ``task`` names; ``here_xz`` (2,): where the person is (for a bare action)."""
    what = "seat" if task.action == "sit" else "surface to lie on"
    if task.number is not None:
        if not 1 <= task.number <= len(found.items):
            raise HoigenError(
                f"task {task}: the room has {len(found.items)} affordances (`hoigen room show` numbers them)",
                path,
            )
        a = found.items[task.number - 1]
        if a.action != task.action:
            raise HoigenError(
                f"task {task}: affordance {a.number} is for {a.action}, not {task.action}", path
            )
        return a
    candidates = found.of(task.action)
    if not candidates:
        raise HoigenError(
            f"no reachable {what} found in the room (`hoigen room show` draws what was found)", path
        )
    if task.near is not None:  # the one nearest a point the user gave: straight from it
        return _nearest(candidates, np.asarray(task.near, float))
    return _nearest(candidates, np.asarray(here_xz, float), found.floor)


def default_start(found: Affordances, first: Affordance) -> tuple[float, float, float]:
    """A walkable floor point ``START_DISTANCE`` from the first affordance (the nearest to that
    distance), facing it: (x, z, yaw degrees)."""
    floor = found.floor
    cells = np.argwhere(floor.walkable)
    if not len(cells):
        raise HoigenError("the room has no free floor to start from: give --start X,Z,YAW")
    xz = floor.origin + cells * floor.cell  # (N, 2)
    d = np.linalg.norm(xz - first.position[[0, 2]], axis=1)
    k = int(np.argmin(np.abs(d - START_DISTANCE)))
    to = first.position[[0, 2]] - xz[k]
    yaw = float(np.degrees(np.arctan2(to[0], to[1])))
    return round(float(xz[k, 0]), 3), round(float(xz[k, 1]), 3), round(yaw, 1)


def _piece_object(room: Room, found: Affordances, a: Affordance) -> SceneObject:
    """The piece under ``a`` as an object in its own axes: placement T(centre) R_y(yaw), its mesh in
    that frame."""
    piece = found.pieces[a.piece]
    c, s = np.cos(piece.yaw), np.sin(piece.yaw)
    placement = np.eye(4)
    placement[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    placement[[0, 2], 3] = 0.5 * (piece.lo + piece.hi)[[0, 2]]
    world = submesh(room.vertices, room.faces[piece.faces])
    mesh = TriangleMesh((world.vertices - placement[:3, 3]) @ placement[:3, :3], world.faces)  # R^T (v - t)
    return SceneObject(_piece_name(a.piece), mesh, placement, f"{room.path} (piece {a.piece + 1})")


def _piece_name(index: int) -> str:
    return f"piece{index + 1}"


def obstacle_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces that can be in a body's way, neither the floor (all within ``FLOOR_SKIN``
    of y = 0: the chain's floor is y = 0 already) nor above ``TOP`` (ceilings, lamps)."""
    y = vertices[faces][..., 1]  # (F, 3)
    return (y.max(axis=1) >= FLOOR_SKIN) & (y.min(axis=1) <= TOP)


def _rest(room: Room, found: Affordances, taken: set[int]) -> SceneObject | None:
    """Everything above the floor skin and under ``TOP`` that no task's piece holds, as one obstacle."""
    keep = obstacle_faces(room.vertices, room.faces)
    for k in taken:
        keep[found.pieces[k].faces] = False
    if not keep.any():
        return None
    mesh = submesh(room.vertices, room.faces[keep])
    return SceneObject(ROOM_OBSTACLE, mesh, np.eye(4), f"{room.path} (the rest)", wall=True)


def plan_room(room: Room, tasks, start=None, where=None, found: Affordances | None = None) -> RoomPlan:
    """Find the room's affordances (unless ``found``) and the one each task (text or RoomTask)
    takes, in order."""
    found = find_affordances(room.vertices, room.faces) if found is None else found
    parsed = tuple(t if isinstance(t, RoomTask) else parse_room_task(t, where) for t in tasks)
    if not parsed:
        raise HoigenError("a room needs a task: --task sit, sit:N or lie@X,Z", where)
    here = None if start is None else np.asarray(start[:2], float)
    chosen = []
    for t in parsed:
        if here is None and found.of(t.action):  # no start given: a bare first task takes the best
            here = found.of(t.action)[0].position[[0, 2]]
        a = choose(found, t, here, where or room.path)
        chosen.append(a)
        here = a.position[[0, 2]]
    return RoomPlan(room, found, parsed, tuple(chosen))


def room_scene(plan: RoomPlan) -> SceneFile:
    """The scene of a plan: each task's piece an object, the rest of the room one obstacle."""
    objects, seen = [], {}
    for a in plan.chosen:
        if a.piece not in seen:
            seen[a.piece] = _piece_object(plan.room, plan.found, a)
            objects.append(seen[a.piece])
    rest = _rest(plan.room, plan.found, set(seen))
    if rest is not None:
        objects.append(rest)
    tasks = [(a.action, _piece_name(a.piece)) for a in plan.chosen]
    return SceneFile(str(plan.room.path), objects, tasks=tasks, detected=plan.record())


def task_goals(plan: RoomPlan) -> tuple[tuple[float, float, float, float], ...]:
    """Per task its affordance's pelvis goal (x, y, z, yaw degrees), as ``Request.task_goals``."""
    return tuple((*(float(v) for v in a.position), float(np.degrees(a.yaw))) for a in plan.chosen)


def read_plan(path, tasks, start=None, up_axis=None, units=None, where=None) -> RoomPlan:
    """``read_room`` then ``plan_room``."""
    return plan_room(read_room(path, up_axis=up_axis, units=units), tasks, start, where)
