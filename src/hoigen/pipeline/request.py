"""A ``Request`` from plain fields: the command line's options and a jobs file's lines, one builder.

Fields (every one optional but ``object``; the command line and a job line use the same names):

================== ==================================== ==================================
field              value                                default
================== ==================================== ==================================
object             mesh path (OBJ, PLY, STL, GLB)       (required unless scene)
scene              scene file (JSON, GLB; io.scene)     none: the one object
tasks              ACTION:OBJECT list, with a scene     the scene file's tasks
placement          x, z, yaw[, scale] (m, m, degrees)   0, 0, 0
action             sit or lie                           sit
start              x, z, yaw                            0, 3, 180 (or the scene file's)
end                x, z, yaw, or none: no leave phase   none (or the scene file's)
start_pose         BVH whose first frame is the start   standing
goal               explicit pelvis goal x, y, z, yaw    found on the object
goal_source        auto, goalnet or geometric           auto
samples            1 ... 1000                           3
hold_seconds       0 ... 60                             3
foot_cleanup       true / false                         true
steps, seed,       the ``SamplingOptions``              ``SamplingOptions()``
precision,
milestone_guidance,
walk_speeds
================== ==================================== ==================================

Numbers come as ``"x,z,yaw"`` text (command line) or lists (JSON); relative paths are relative to
``base`` (a jobs file's folder). Every problem is a one-line ``HoigenError`` naming ``where``.
"""

from __future__ import annotations

from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np

from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.io.untrusted import check_path
from hoigen.pipeline.generate import Request, check_choices

SAMPLING_FIELDS = tuple(
    f.name for f in dataclass_fields(SamplingOptions) if f.name != "eta"
)  # steps, seed, ...
FIELDS = (
    "object", "scene", "tasks", "placement", "action", "start", "end", "start_pose", "goal", "goal_source",
    "samples", "hold_seconds", "foot_cleanup", *SAMPLING_FIELDS,
)  # fmt: skip


def numbers(value, sizes: tuple[int, ...], what: str, where: str | None = None) -> tuple[float, ...]:
    """``"1,-2,90"`` or ``[1, -2, 90]`` -> finite floats, as many as one of ``sizes``."""
    items = value.split(",") if isinstance(value, str) else value
    if not isinstance(items, list | tuple) or len(items) not in sizes:
        sizes_text = " or ".join(map(str, sizes))
        raise HoigenError(f"{what} must be {sizes_text} comma-separated numbers, got {value!r}", where)
    try:
        out = tuple(float(v) for v in items)
    except (TypeError, ValueError, OverflowError):
        raise HoigenError(f"{what} must be numbers, got {value!r}", where) from None
    if not all(np.isfinite(out)):
        raise HoigenError(f"{what} must be finite, got {value!r}", where)
    return out


def _whole(value, what: str, where, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise HoigenError(f"{what} must be a whole number >= {lo}, got {value!r}", where)
    return value


def _flag(value, what: str, where) -> bool:
    if not isinstance(value, bool):
        raise HoigenError(f"{what} must be true or false, got {value!r}", where)
    return value


def _path(value, base: Path | None, what: str, where) -> Path:
    p = check_path(value, what, where)  # before any filesystem call
    return p if p.is_absolute() or base is None else (base / p).resolve()


def start_pose_features(path: Path) -> np.ndarray:
    """Pose features (264,) of the first frame of a BVH, in its own root frame."""
    from hoigen.data import features as F
    from hoigen.data.skeleton import load_body_motion

    m = load_body_motion(path)
    roots = F.root_from_joints(m.positions[:2])
    return F.pose_features(m.positions[:2], m.rotations[:2], roots, m.fps)[0].astype(float)


def sampling_options(fields: dict, where: str | None = None) -> SamplingOptions:
    """The ``SamplingOptions`` of ``fields`` (absent or None: the default)."""
    given = {k: fields[k] for k in SAMPLING_FIELDS if fields.get(k) is not None}
    for k in ("steps", "seed"):
        if k in given:
            given[k] = _whole(given[k], k, where, 1 if k == "steps" else 0)
    if "walk_speeds" in given:
        speeds = given["walk_speeds"]
        given["walk_speeds"] = None if speeds == "none" else numbers(speeds, (2,), "walk speeds", where)
    try:
        return SamplingOptions(**given)
    except HoigenError as e:
        raise HoigenError(str(e), where) from None


def request_options(fields: dict, where: str | None = None, base: Path | None = None) -> dict:
    """The ``Request`` arguments of ``fields`` but the mesh, parsed and checked (no file but a start
    pose BVH is read)."""
    from hoigen.io.mesh import placement_matrix

    unknown = sorted(set(fields) - set(FIELDS))
    if unknown:
        raise HoigenError(f"unknown fields {', '.join(unknown)} (known: {', '.join(FIELDS)})", where)
    get = {k: v for k, v in fields.items() if v is not None}.get
    try:
        check_choices(get("action", "sit"), get("goal_source", "auto"))
    except HoigenError as e:
        raise HoigenError(str(e), where) from None
    placement = numbers(get("placement", "0,0,0"), (3, 4), "placement", where)
    if len(placement) == 4 and not 0.0 < placement[3] <= 100.0:
        raise HoigenError(f"the placement's scale must be in (0, 100], got {placement[3]}", where)
    end, pose = get("end"), get("start_pose")
    return dict(
        placement=placement_matrix(*placement),
        action=get("action", "sit"),
        start=numbers(get("start", "0,3,180"), (3,), "start", where),
        end=None if end in (None, "none") else numbers(end, (3,), "end", where),
        start_pose=None if pose is None else start_pose_features(_path(pose, base, "start_pose", where)),
        samples=_whole(get("samples", 3), "samples", where, 1),
        goal_source=get("goal_source", "auto"),
        goal=None if get("goal") is None else numbers(get("goal"), (4,), "goal", where),
        hold_seconds=numbers([get("hold_seconds", 3.0)], (1,), "hold_seconds", where)[0],
        foot_cleanup=_flag(get("foot_cleanup", True), "foot_cleanup", where),
        sampling=sampling_options(fields, where),
    )


def build_request(
    fields: dict,
    where: str | None = None,
    base: Path | None = None,
    mesh=None,
    meshes: dict | None = None,
    scene=None,
) -> Request:
    """A checked ``Request`` from plain fields (see the module docstring).

    ``mesh``: (trimesh, name) given instead of the ``object`` field (the demo's bundled chair);
    ``meshes``: a cache path -> mesh shared by the jobs of one file; ``scene``: a ``SceneFile``
    given instead of the ``scene`` field's file (``hoigen serve`` builds its scenes in memory).
    """
    from hoigen.io.mesh import load_mesh

    options = request_options({k: v for k, v in fields.items() if k not in ("scene", "tasks")}, where, base)
    if scene is not None or fields.get("scene") is not None:
        return _scene_request(fields, options, where, base, scene)
    if fields.get("tasks"):
        raise HoigenError("tasks need a scene (--scene SCENE)", where)
    if mesh is None:
        if not isinstance(fields.get("object"), str | Path):
            raise HoigenError("an object mesh path is needed", where)
        path = _path(fields["object"], base, "object", where)
        cache = {} if meshes is None else meshes
        if path not in cache:
            cache[path] = load_mesh(path)
        mesh = (cache[path], str(path))
    return Request(mesh=mesh[0], mesh_path=mesh[1], **options)


def _scene_request(fields: dict, options: dict, where, base: Path | None, sf=None) -> Request:
    """A ``Request`` on a scene file (or the ``SceneFile`` ``sf``): its tasks and start / end unless
    the fields give them."""
    from hoigen.io.scene import parse_task, read_scene

    if fields.get("object") is not None:
        raise HoigenError("give an object or a scene, not both", where)
    if sf is None:
        if not isinstance(fields["scene"], str | Path):
            raise HoigenError(f"the scene must be a file path, got {fields['scene']!r}", where)
        sf = read_scene(_path(fields["scene"], base, "scene", where))
    tasks = fields.get("tasks")
    if tasks is not None and not isinstance(tasks, list | tuple):
        raise HoigenError(f"tasks must be a list such as ['sit:desk', 'lie:bed'], got {tasks!r}", where)
    options["tasks"] = tuple(parse_task(t, where) for t in tasks) if tasks else tuple(sf.tasks)
    targets = [o.name for o in sf.objects if not o.wall]
    for action, name in options["tasks"]:  # checked here, before any model loads (build_scene: again)
        if name not in targets:
            known = ", ".join(targets)
            scene = "the scene" + (f" {sf.path}" if where else "")  # without where, sf.path leads
            raise HoigenError(
                f"task {action}:{name} names no object of {scene} (objects: {known})", where or sf.path
            )
    if not options["tasks"]:
        raise HoigenError(
            "the scene has no tasks: give --task ACTION:OBJECT (e.g. sit:chair)", where or sf.path
        )
    for end in ("start", "end"):
        if fields.get(end) is None and getattr(sf, end) is not None:
            options[end] = getattr(sf, end)
    return Request(scene=sf, mesh_path=sf.path, **options)
