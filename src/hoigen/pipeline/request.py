"""A ``Request`` from plain fields: the command line's options and a jobs file's lines, one builder.

Fields (every one optional but ``object``; the command line and a job line use the same names):

================== ==================================== ==================================
field              value                                default
================== ==================================== ==================================
object             mesh path (OBJ, PLY, STL, GLB)       (required unless scene or room)
scene              scene file (JSON, GLB; io.scene)     none: the one object
room               one room mesh (PLY, OBJ, GLB, glTF;  none
                   io.room), its seats found
tasks              ACTION:OBJECT list, with a scene;    the scene file's tasks
                   sit, sit:N or lie@X,Z in a room
                   (pipeline.room)
placement          x, z, yaw[, scale] (m, m, degrees)   0, 0, 0
action             sit or lie                           sit
start              x, z, yaw                            0, 3, 180 (or the scene file's)
end                x, z, yaw, or none: no leave phase   none (or the scene file's)
start_pose         BVH whose first frame is the start   standing
goal               explicit pelvis goal x, y, z, yaw    found on the object
goal_source        auto, goalnet or geometric           auto
samples            1 ... 1000                           3
hold_seconds       0 ... 60 (``HOLD_HELP``)             3
up_axis            y or z: the mesh's up axis           detected (an object: z where it stands on z = 0)
units              m, cm or mm: the mesh's units        detected
foot_cleanup       true / false                         true
redraws            0 ... 10: batches drawn again for    0
                   samples failing a plausibility check
steps, seed,       the ``SamplingOptions``              ``SamplingOptions()``
precision,
milestone_guidance,
walk_speeds
================== ==================================== ==================================

Numbers come as ``"x,z,yaw"`` text (command line) or lists (JSON); relative paths are relative to
``base`` (a jobs file's folder). Every problem is a one-line ``HoigenError`` naming ``where``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hoigen.data.windows import FPS, MAX_MILESTONES, MILESTONE_SPACING
from hoigen.diffusion import MAX_SEED, MAX_STEPS, SamplingOptions
from hoigen.errors import HoigenError
from hoigen.io.scene import SceneFile, SceneObject
from hoigen.io.untrusted import check_path, finite_number, numbers, shown, whole_number

if TYPE_CHECKING:
    from hoigen.pipeline.engine.goal import GoalSource

SAMPLING_FIELDS = tuple(
    f.name for f in dataclass_fields(SamplingOptions) if f.name != "eta"
)  # steps, seed, ...
FIELDS = (
    "object", "scene", "room", "tasks", "placement", "action", "start", "end", "start_pose", "goal",
    "goal_source", "samples", "hold_seconds", "foot_cleanup", "up_axis", "units", "redraws", *SAMPLING_FIELDS,
)  # fmt: skip
ACTIONS = ("sit", "lie")
MAX_SAMPLES = 1000
MAX_HOLD_SECONDS = 60.0
MAX_REDRAWS = 10
# what hold_seconds is: the still part between the walk's sitting down and getting up. The walk's
# own last milestones sit down (the demo chair with a hold of 0: labelled Sit from frame ~280 to 424,
# 4.7-4.9 s), so 0 means up again at once once seated, not no sitting
HOLD_HELP = (
    "seconds held seated or lying between sitting down and getting up (default 3; 0: up again at once, "
    "the walk's own sitting down still takes its last 4-5 s)"
)
# the longest leg the milestone stage can make is 18 segments of 60 frames (36 s); 30 m is what a
# person covers in that time at a steady 0.85 m/s, so farther starts and ends are refused up front
MAX_WALK_METRES = 30.0
LONGEST_LEG_SECONDS = (MAX_MILESTONES - 1) * MILESTONE_SPACING / FPS  # 36 s
# a start pose's first frame (every 3rd SAMP clip's: joints up to 1.6 m from the root, up to 0.4 m/s):
# past these it is no human pose and the chain would start from garbage
START_POSE_REACH = 3.0  # metres from the root, per axis
START_POSE_SPEED = 20.0  # m/s, a sprinter's hand is under 15


@dataclass
class Request:
    """One generation job: tasks on the objects of a scene (one object is a scene of one, ``alone``).
    Positions in metres on the floor, yaw in degrees (see ``hoigen.pipeline.generate``). Made only by
    ``new_request`` (checked there)."""

    scene: SceneFile  # the objects and walls (hoigen.io.scene); ``one_object`` for a single mesh
    tasks: tuple[tuple[str, str | None], ...]  # (action, object name) in order
    start: tuple[float, float, float] = (0.0, 3.0, 180.0)
    end: tuple[float, float, float] | None = None
    start_pose: np.ndarray | None = None  # (264,) pose features in the start root frame; default standing
    samples: int = 3
    goal_source: GoalSource = "auto"
    goal: tuple[float, float, float, float] | None = None  # explicit pelvis goal (x, y, z, yaw), world
    # one goal per task (x, y, z, yaw), world: a room's found affordances (``pipeline.room``); None: found
    task_goals: tuple[tuple[float, float, float, float], ...] | None = None
    hold_seconds: float = 3.0
    method: str = "hoigen"  # a chain of hoigen.pipeline.engine.ablations.chains_for(scene) (the baselines)
    milestones: tuple[int, int] | None = None  # force N for the approach and the leave (benchmarks)
    foot_cleanup: bool = True  # hold planted feet, where the method does (hoigen.pipeline.body.foot_cleanup)
    sampling: SamplingOptions = field(default_factory=SamplingOptions)
    redraws: int = 0  # more batches drawn for the samples that fail a plausibility check (plausibility)


@dataclass(frozen=True)
class Limits:
    """What a request may ask; ``hoigen serve`` passes its own (None: no limit beyond the rules)."""

    samples: int | None = None
    steps: int | None = None
    tasks: int | None = None
    frames: int | None = None  # the most a one-object sample can reach (walks and the hold)
    total_frames: int | None = None  # the most all samples of a request can reach together
    redraws: int | None = None


def one_object(
    mesh, placement: np.ndarray, action: str, mesh_path: str | None, detected: dict | None = None
) -> SceneFile:
    """The scene of a single mesh (in its own frame) placed by ``placement`` (4, 4): one unnamed
    object, sensed alone, with one task; ``detected``: what was read from its geometry (its units)."""
    obj = SceneObject(None, mesh, np.asarray(placement), mesh_path)
    return SceneFile(mesh_path, [obj], tasks=[(action, None)], alone=True, detected=detected)


def new_request(scene: SceneFile, tasks=None, limits: Limits | None = None, where=None, **options) -> Request:
    """The one way to make a ``Request``: on ``scene`` (``tasks``: the scene file's by default), with
    the other fields of ``Request`` as ``options``; checked (``check``) with ``limits``."""
    req = Request(scene, tuple(scene.tasks if tasks is None else tasks), **options)
    check(req, limits or Limits(), where)
    return req


def _flag(value, what: str, where) -> bool:
    if not isinstance(value, bool):
        raise HoigenError(f"{what} must be true or false, got {shown(value)}", where)
    return value


def _choice(value, choices, what: str, where) -> str:
    if not isinstance(value, str) or value not in choices:  # a list or dict is no choice
        raise HoigenError(f"unknown {what} {shown(value)}: choose {' or '.join(choices)}", where)
    return value


def _naming(where, read, path: Path):
    """``read(path)``, its HoigenError (which names the file) also naming ``where`` (a jobs line)."""
    try:
        return read(path)
    except HoigenError as e:
        if where is None:
            raise
        raise HoigenError(str(e), where) from None


def _path(value, base: Path | None, what: str, where=None) -> Path:
    p = check_path(value, what, where)  # NUL, newlines, length: before any filesystem call
    return p if p.is_absolute() or base is None else (base / p).resolve()


def start_pose_features(path: Path) -> np.ndarray:
    """Pose features (264,) of the first frame of a BVH, in its own root frame; a HoigenError naming
    the file for a first frame that is no human pose (``START_POSE_REACH``, ``START_POSE_SPEED``)."""
    from hoigen.data import features as F
    from hoigen.data.skeleton import load_body_motion

    m = load_body_motion(path)
    roots = F.root_from_joints(m.positions[:2])
    pose = F.pose_features(m.positions[:2], m.rotations[:2], roots, m.fps)[0].astype(float)
    joints = pose.reshape(-1, 12)  # per joint: position, forward, up, velocity in the root frame
    reach, speed = np.abs(joints[:, :3]).max(), np.linalg.norm(joints[:, 9:], axis=1).max()
    if not reach <= START_POSE_REACH:  # NaN fails too
        raise HoigenError(
            f"the first frame's joints reach {reach:.3g} m from its root (a body reaches {START_POSE_REACH:g}"
            " at most): no human pose (wrong units or scale?)",
            path,
        )
    if not speed <= START_POSE_SPEED:
        raise HoigenError(
            f"a joint of the first frame moves at {speed:.3g} m/s (at most {START_POSE_SPEED:g}): no start "
            "pose (a jump between its first frames, or a wrong Frame Time?)",
            path,
        )
    return pose


def sampling_options(fields: dict, where: str | None = None) -> SamplingOptions:
    """The ``SamplingOptions`` of ``fields`` (absent or None: the default)."""
    from hoigen.diffusion import PRECISIONS

    given = {k: fields[k] for k in SAMPLING_FIELDS if fields.get(k) is not None}
    if "steps" in given:
        given["steps"] = whole_number(given["steps"], "steps", where, 1, MAX_STEPS)
    if "seed" in given:  # what torch's generators take, checked before the weights load
        given["seed"] = whole_number(given["seed"], "seed", where, 0, MAX_SEED)
    if "precision" in given and not (
        isinstance(given["precision"], str) and given["precision"] in PRECISIONS
    ):
        raise HoigenError(
            f"precision must be one of {', '.join(PRECISIONS)}, got {shown(given['precision'])}", where
        )
    if "milestone_guidance" in given:
        guidance = given["milestone_guidance"]
        given["milestone_guidance"] = finite_number(guidance, "milestone guidance", where, 0.0, 10.0)
    if "walk_speeds" in given:
        speeds = given["walk_speeds"]
        none = isinstance(speeds, str) and speeds == "none"
        given["walk_speeds"] = None if none else numbers(speeds, (2,), "walk speeds", where)
    try:
        return SamplingOptions(**given)
    except HoigenError as e:
        raise HoigenError(str(e), where) from None


def request_options(fields: dict, where: str | None = None, base: Path | None = None) -> dict:
    """The ``Request`` arguments of ``fields`` but the scene and tasks, parsed (no file but a start
    pose BVH is read), with the one object's ``placement`` (4, 4), ``up_axis`` and ``action``; the
    rules that need no file are ``check``'s."""
    from hoigen.io.mesh import UP_AXES, placement_matrix
    from hoigen.pipeline.engine.goal import GOAL_SOURCES

    unknown = sorted(set(fields) - set(FIELDS))
    if unknown:
        raise HoigenError(f"unknown fields {', '.join(unknown)} (known: {', '.join(FIELDS)})", where)
    get = {k: v for k, v in fields.items() if v is not None}.get
    placement = numbers(get("placement", "0,0,0"), (3, 4), "placement", where)
    if len(placement) == 4 and not 0.0 < placement[3] <= 100.0:
        raise HoigenError(f"the placement's scale must be in (0, 100], got {placement[3]}", where)
    end, pose_path = get("end"), get("start_pose")
    no_end = end is None or (isinstance(end, str) and end == "none")
    options = dict(
        placement=placement_matrix(*placement),
        up_axis=_choice(get("up_axis", "y"), tuple(UP_AXES), "up_axis", where),
        action=_choice(get("action", "sit"), ACTIONS, "action", where),
        start=numbers(get("start", "0,3,180"), (3,), "start", where),
        end=None if no_end else numbers(end, (3,), "end", where),
        samples=whole_number(get("samples", 3), "samples", where, 1),
        goal_source=_choice(get("goal_source", "auto"), GOAL_SOURCES, "goal source", where),
        goal=None if get("goal") is None else numbers(get("goal"), (4,), "goal", where),
        hold_seconds=_check_hold(finite_number(get("hold_seconds", 3.0), "hold_seconds", where), where),
        foot_cleanup=_flag(get("foot_cleanup", True), "foot_cleanup", where),
        redraws=whole_number(get("redraws", 0), "redraws", where, 0),
        sampling=sampling_options(fields, where),
    )
    options["start_pose"] = None  # the one file read here, once every other field passed
    if pose_path is not None:
        options["start_pose"] = _naming(
            where, start_pose_features, _path(pose_path, base, "start_pose", where)
        )
    return options


def parse_tasks(tasks, where) -> tuple[tuple[str, str], ...]:
    """A scene request's ``tasks`` field (None or a list of ``ACTION:OBJECT``) -> (action, name) pairs."""
    from hoigen.io.scene import parse_task

    if tasks is not None and not isinstance(tasks, list | tuple):
        raise HoigenError(f"tasks must be a list such as ['sit:desk', 'lie:bed'], got {tasks!r}", where)
    return tuple(parse_task(t, where) for t in tasks or ())


def build_request(
    fields: dict,
    where: str | None = None,
    base: Path | None = None,
    mesh=None,
    meshes: dict | None = None,
    scene=None,
    limits: Limits | None = None,
    room=None,
) -> Request:
    """A checked ``Request`` from plain fields (see the module docstring).

    ``mesh``: (trimesh, name) given instead of the ``object`` field (the demo's bundled chair);
    ``meshes``: a cache path -> mesh shared by the jobs of one file; ``scene``: a ``SceneFile``
    given instead of the ``scene`` field's file (``hoigen serve`` builds its scenes in memory);
    ``limits``: ``check``'s (``hoigen serve``'s own); ``room``: a (``Room``, ``Affordances``) read and
    searched before, instead of the ``room`` field's file (``hoigen serve``'s uploaded rooms).
    """
    from hoigen.io.mesh import load_mesh
    from hoigen.io.scene import read_scene

    if fields.get("room") is not None or room is not None:
        return _room_request(fields, where, base, limits, room)
    options = request_options({k: v for k, v in fields.items() if k not in ("scene", "tasks")}, where, base)
    placement, action, up = options.pop("placement"), options.pop("action"), options.pop("up_axis")
    tasks = parse_tasks(fields.get("tasks"), where)
    if scene is None and fields.get("scene") is None:
        if tasks:
            raise HoigenError("tasks need a scene (--scene SCENE)", where)
        if mesh is None:
            if not isinstance(fields.get("object"), str | Path):
                raise HoigenError("an object mesh path is needed", where)
            path = _path(fields["object"], base, "object", where)
            cache = {} if meshes is None else meshes
            if path not in cache:
                cache[path] = _naming(where, load_mesh, path)
            mesh = (cache[path], str(path))
        mesh, detected = _object_frame(mesh, fields.get("up_axis"), fields.get("units"), where)
        return new_request(
            one_object(mesh[0], placement, action, mesh[1], detected), None, limits, where, **options
        )
    if fields.get("object") is not None:
        raise HoigenError("give an object or a scene, not both", where)
    if up != "y" or fields.get("units") is not None:
        raise HoigenError(
            "up_axis and units apply to an object or a room; a scene file's meshes are +Y up, in metres",
            where,
        )
    if scene is None:
        if not isinstance(fields["scene"], str | Path):
            raise HoigenError(f"the scene must be a file path, got {fields['scene']!r}", where)
        scene = _naming(where, read_scene, _path(fields["scene"], base, "scene", where))
    for end in ("start", "end"):  # the scene file's unless the fields give them
        if fields.get(end) is None and getattr(scene, end) is not None:
            options[end] = getattr(scene, end)
    return new_request(scene, tasks or None, limits, where, **options)


def _object_frame(mesh: tuple, up: str | None, units: str | None, where) -> tuple[tuple, dict | None]:
    """(mesh, name) turned +Y up and scaled to metres where its up axis or units are given or detected
    as others (``hoigen.io.room.object_up_axis``, ``object_units``), and what was detected (None:
    +Y up in metres, as it was)."""
    from hoigen.io.mesh import UP_AXES
    from hoigen.io.room import UNIT_NAMES, UNITS, object_units, object_up_axis

    if units is not None:
        _choice(units, tuple(UNITS), "units", where)
    up, up_source = object_up_axis(mesh[0].vertices, up)
    turned = mesh[0].copy().apply_transform(UP_AXES[up]) if up != "y" else mesh[0]
    units, source = object_units(turned.vertices, units)
    if units == "m" and source == "detected" and (up, up_source) == ("y", "detected"):
        return mesh, None
    height = float(np.ptp(np.asarray(turned.vertices)[:, 1]))
    parts = [f"{up.upper()} up ({up_source})", f"{UNIT_NAMES[units]} ({source}; {height:.4g} {units} high)"]
    if up != "y":
        parts.append("turned +Y up")
    if units != "m":
        turned = turned.copy() if turned is mesh[0] else turned
        turned.vertices = turned.vertices * UNITS[units]
        parts.append(f"scaled to metres by {UNITS[units]:g}")
    line = f"{Path(mesh[1]).name}: {', '.join(parts)}"
    detected = {"line": line, "up_axis": up, "up_source": up_source, "units": units, "units_source": source}
    return (turned, mesh[1]), detected


def _room_request(fields: dict, where, base: Path | None, limits: Limits | None, room=None) -> Request:
    """A request on a room mesh: its affordances found, each task's piece the target, the rest of the
    room the obstacle (``hoigen.pipeline.room``); the start, if not given, on its free floor.
    ``room``: the (Room, Affordances) of the ``room`` field, read before."""
    from hoigen.io.mesh import UP_AXES
    from hoigen.io.room import UNITS
    from hoigen.pipeline.room import default_start, plan_room, read_plan, room_scene, task_goals

    for other in ("object", "scene", "goal"):
        if fields.get(other) is not None:
            raise HoigenError(f"give a room or the {other}, not both", where)
    up, units = fields.get("up_axis"), fields.get("units")
    if up is not None:
        _choice(up, tuple(UP_AXES), "up_axis", where)
    if units is not None:
        _choice(units, tuple(UNITS), "units", where)
    tasks = fields.get("tasks") or []
    if isinstance(tasks, str) or not isinstance(tasks, list | tuple):
        raise HoigenError(f"tasks must be a list (sit, sit:N, lie@X,Z), got {shown(tasks)}", where)
    plain = {k: v for k, v in fields.items() if k not in ("room", "tasks", "up_axis", "units")}
    options = request_options(plain, where, base)
    for unused in ("placement", "action", "up_axis"):
        options.pop(unused)
    start = options["start"] if fields.get("start") is not None else None
    if room is not None:
        plan = plan_room(room[0], tasks, start, where, found=room[1])
    else:
        path = _path(fields["room"], base, "room", where)
        plan = _naming(where, lambda p: read_plan(p, tasks, start, up, units), path)
    if start is None:
        options["start"] = default_start(plan.found, plan.chosen[0])
    return new_request(room_scene(plan), None, limits, where, task_goals=task_goals(plan), **options)


def check(req: Request, limits: Limits | None = None, where=None) -> None:
    """Every rule of a request that needs neither weights nor an object's field, in one place; those
    that need geometry are ``hoigen.pipeline.generate.prepare``'s. ``where`` names the request (a
    jobs file's line) in the message."""
    try:
        _check_limits(req, limits or Limits())
        _check_rules(req, where)
    except HoigenError as e:
        raise HoigenError(str(e), where) if where is not None and e.path != Path(where) else e from None


def _check_limits(req: Request, lim: Limits) -> None:
    """The limits of a server beyond the rules (none by default)."""
    tasks = len(req.tasks)
    if lim.tasks is not None and tasks > lim.tasks:
        raise HoigenError(f"tasks: this server takes at most {lim.tasks}, got {tasks}")
    if lim.samples is not None and req.samples > lim.samples:
        raise HoigenError(f"samples: this server makes at most {lim.samples}, got {req.samples}")
    if lim.steps is not None and req.sampling.steps > lim.steps:
        raise HoigenError(f"steps: this server takes at most {lim.steps}, got {req.sampling.steps}")
    if lim.redraws is not None and req.redraws > lim.redraws:
        raise HoigenError(f"redraws: this server takes at most {lim.redraws}, got {req.redraws}")
    # the most frames a sample can reach: every walk (one per task, and the leave) as long as the
    # milestone stage makes one, and every hold
    walks = tasks + (req.end is not None)
    reach = round((walks * LONGEST_LEG_SECONDS + tasks * req.hold_seconds) * FPS) + 1
    if lim.frames is not None and req.scene.alone and reach > lim.frames:
        longest = (lim.frames - 1) / FPS - walks * LONGEST_LEG_SECONDS
        raise HoigenError(
            f"hold_seconds: {walks} walk(s) of up to {LONGEST_LEG_SECONDS:.0f} s and a "
            f"{req.hold_seconds:g} s hold can reach {reach} frames, past this server's {lim.frames}: "
            f"hold at most {longest:.0f} s"
        )
    drawn = req.samples * (1 + req.redraws)  # the most samples generated, redraws included
    if lim.total_frames is not None and drawn * reach > lim.total_frames:
        raise HoigenError(
            f"samples: {drawn} sample(s) of {walks} walk(s) of up to {LONGEST_LEG_SECONDS:.0f} s "
            f"and {tasks} hold(s) of {req.hold_seconds:g} s can reach {drawn * reach:,} frames in "
            f"all, past this server's {lim.total_frames:,}: fewer samples, tasks or seconds of hold"
        )


def check_choices(action: str, goal_source: str) -> None:
    from hoigen.pipeline.engine.goal import GOAL_SOURCES

    _choice(action, ACTIONS, "action", None)
    _choice(goal_source, GOAL_SOURCES, "goal source", None)


def _check_hold(seconds: float, where) -> float:
    if not 0.0 <= seconds <= MAX_HOLD_SECONDS:
        raise HoigenError(f"the hold must be 0-60 s, got {seconds}", where)
    return seconds


def _check_rules(req: Request, where) -> None:
    from hoigen.pipeline.engine.ablations import chains_for
    from hoigen.pipeline.engine.scene import check_object_size

    sf = req.scene
    for action, _ in req.tasks:
        check_choices(action, req.goal_source)
    if not 1 <= req.samples <= MAX_SAMPLES:
        raise HoigenError(f"samples must be between 1 and {MAX_SAMPLES}, got {req.samples}")
    methods = chains_for(sf)
    if req.method not in methods:
        raise HoigenError(f"unknown method {req.method!r}; choose from {', '.join(methods)}")
    _check_hold(req.hold_seconds, None)
    if not 0 <= req.redraws <= MAX_REDRAWS:
        raise HoigenError(f"redraws must be between 0 and {MAX_REDRAWS}, got {req.redraws}")
    if sf.alone:
        (obj,) = sf.objects
        bounds = check_object_size(placed(obj), obj.mesh_path)  # (2, 3)
        centre = 0.5 * (bounds[0] + bounds[1])[[0, 2]]
    else:
        _check_tasks(sf, req.tasks, where)
        centre = np.mean([o.placement[[0, 2], 3] for o in sf.objects], axis=0)
    for name, xzy in (("start", req.start), ("end", req.end)):
        if xzy is not None and np.linalg.norm(np.asarray(xzy[:2], float) - centre) > MAX_WALK_METRES:
            raise HoigenError(
                f"the {name} point ({xzy[0]:.2f}, {xzy[1]:.2f}) is "
                f"{np.linalg.norm(np.asarray(xzy[:2], float) - centre):.1f} m from the object; the longest "
                f"walk the model makes is {MAX_WALK_METRES:.0f} m ({LONGEST_LEG_SECONDS:.0f} s)"
            )


def _check_tasks(sf: SceneFile, tasks, where) -> None:
    """Every task names an object of the scene that is not a wall."""
    targets = [o.name for o in sf.objects if not o.wall]
    for action, name in tasks:
        if name not in targets:
            known = ", ".join(targets)
            scene = "the scene" + (f" {sf.path}" if where else "")  # without where, sf.path leads
            raise HoigenError(
                f"task {action}:{name} names no object of {scene} (objects: {known})", where or sf.path
            )
    if not tasks:
        raise HoigenError(
            "the scene has no tasks: give --task ACTION:OBJECT (e.g. sit:chair)", where or sf.path
        )


def placed(obj: SceneObject):
    """The object's mesh in the world (a copy)."""
    mesh = obj.mesh.copy()
    mesh.apply_transform(obj.placement)
    return mesh
