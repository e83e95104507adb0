"""The ``hoigen`` command line: thin wrappers that build objects and call library functions.

Every user-facing problem is a ``HoigenError``: printed as one line naming the file and the problem,
exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from dataclasses import fields
from pathlib import Path

from hoigen.diffusion import PRECISIONS, SamplingOptions
from hoigen.errors import HoigenError


def _cmd_data_build(args) -> None:
    from hoigen.data.build import DEFAULT_HOLDOUT, BuildOptions, build_cache

    holdout = DEFAULT_HOLDOUT if args.holdout is None else tuple(h for h in args.holdout.split(",") if h)
    options = BuildOptions(mirror=args.mirror, holdout=holdout)
    s = build_cache(
        [Path(d) for d in args.data], Path(args.out), options, jobs=args.jobs, progress=not args.quiet
    )
    brief = {
        k: s[k]
        for k in (
            "clips",
            "frames",
            "frames_per_label",
            "samples_per_stage",
            "dims",
            "contact_agreement",
            "seconds",
            "cache_hit",
        )
    }
    print(json.dumps(brief, indent=1))


def _cmd_data_show(args) -> None:
    from hoigen.viz.show import show_clip

    path = show_clip(Path(args.data), args.clip, Path(args.out), frames=args.frames)
    print(path)


def _cmd_train(args) -> None:
    from hoigen.train import TrainOverrides
    from hoigen.train.loop import finish_distributed, train_all, train_stage

    overrides = TrainOverrides(**{f.name: getattr(args, f.name) for f in fields(TrainOverrides)})
    kw = dict(
        preset_name=args.preset,
        overrides=overrides,
        resume=args.resume,
        device=args.device,
        progress=not args.quiet,
        tensorboard=args.tensorboard,
    )
    if args.stage == "all":
        if args.max_minutes is not None:
            raise HoigenError("--max-minutes is for one stage (train the stages of `all` one by one)")
        objects = Path(args.objects) if args.objects else None
        result = train_all(Path(args.data), Path(args.out), objects=objects, **kw)
    else:
        extra = dict(max_minutes=args.max_minutes, workers=args.workers)
        result = train_stage(args.stage, Path(args.data), Path(args.out), **extra, **kw)
    finish_distributed()  # not on an error: a rank waiting for a failed one would hang, not exit
    print(json.dumps(result, indent=1))


def _request_fields(args) -> dict:
    """The request fields (``hoigen.pipeline.request``) among the parsed options."""
    from hoigen.pipeline.request import FIELDS

    names = {"object_pose": "placement"}
    fields = {names.get(k, k): v for k, v in vars(args).items()}
    return {k: v for k, v in fields.items() if k in FIELDS}


def _smplx_body(folder: str | None):
    """The user's SMPL-X body for ``--smplx-model`` (None without it), read before the weights load."""
    if folder is None:
        return None
    from hoigen.export.smplx_mesh import load_smplx_body

    return load_smplx_body(Path(folder))


def _run_generation(args, mesh=None) -> None:
    """Build and check the request, then load the weights, generate and write ``--out``."""
    from hoigen.models.weights import load_weights, resolve_device
    from hoigen.pipeline.generate import generate, prepare
    from hoigen.pipeline.outputs import check_out, summary_dict, warn_failures, write_result
    from hoigen.pipeline.request import build_request

    req = build_request(_request_fields(args), mesh=mesh)
    check_out(args.out)
    body = _smplx_body(args.smplx_model)
    prepared = prepare(req)  # every check that needs no weights runs before they load
    if req.scene.detected is not None:  # what was detected (a room's: and what each task took)
        d = req.scene.detected
        print("; ".join([d["line"]] + [t["line"] for t in d.get("tasks", [])]), file=sys.stderr)
    weights = load_weights(args.weights, device=resolve_device(args.device))
    res = generate(req, weights, prepared)
    out = write_result(req, res, Path(args.out), smplx_body=body)
    warn_failures(res, str(out))
    s = summary_dict(req, res)
    print(json.dumps({"out": str(out), "frames": s["frames"], "seconds": s["seconds"]}, indent=1))


def _cmd_generate(args) -> None:
    if args.jobs is not None:
        from hoigen.pipeline.jobs import run_jobs

        result = run_jobs(args.jobs, args.out, args.weights, args.device, smplx_model=args.smplx_model)
        print(json.dumps(result, indent=1))
        return
    if args.object is None and args.scene is None and args.room is None:
        raise HoigenError("generate needs --object MESH, --scene SCENE, --room ROOM or --jobs JOBS.jsonl")
    _run_generation(args)


def _cmd_demo(args) -> None:
    if args.scene:
        from importlib.resources import files

        args.scene, args.tasks = str(files("hoigen") / "assets" / "room" / "room.json"), None
        if args.out == "demo_out":
            args.out = "demo_scene_out"
        _run_generation(args)
        return
    from hoigen.geometry.furniture import chair

    args.scene = None  # the --scene flag was off: no scene (a request's scene is a path or None)
    mesh, _ = chair()
    args.start, args.end = args.start or DEMO_START_END[0], args.end or DEMO_START_END[1]
    _run_generation(args, mesh=(mesh, "bundled chair"))


def _cmd_serve(args) -> None:
    try:
        from hoigen.serve.app import default_threads, serve
    except ImportError as e:  # the server's packages are an extra
        raise HoigenError(f"hoigen serve needs {e.name}: pip install 'hoigen[serve]'") from None
    from hoigen.models.weights import resolve_device

    if args.threads is not None and args.threads < 1:
        raise HoigenError(f"--threads must be at least 1, got {args.threads}")
    threads = args.threads or default_threads()
    serve(args.host, args.port, args.weights, resolve_device(args.device), threads)


def _cmd_view(args) -> None:
    from hoigen.io.untrusted import check_path
    from hoigen.viz.viewer import view_dir

    print(view_dir(check_path(args.dir, "the folder")))


def _cmd_render(args) -> None:
    from hoigen.export.files import read_npz
    from hoigen.io.mesh import load_mesh
    from hoigen.io.untrusted import check_path
    from hoigen.viz.render import render_gif

    mesh = load_mesh(args.object) if args.object else None
    out = check_path(args.out, "--out")
    print(render_gif(out, [read_npz(check_path(p, "the npz file")) for p in args.npz], mesh, fps=args.fps))


def _cmd_room_show(args) -> None:
    from hoigen.geometry.affordances import find_affordances
    from hoigen.io.room import read_room
    from hoigen.io.untrusted import check_path
    from hoigen.viz.room import affordance_lines, write_top_view

    out = check_path(args.out, "--out")
    if out.suffix.lower() != ".png":
        raise HoigenError("--out must name a .png file", out)
    if not out.parent.is_dir():
        raise HoigenError("the folder of --out does not exist", out)
    room = read_room(args.room, up_axis=args.up_axis, units=args.units)
    found = find_affordances(room.vertices, room.faces)
    print(room.describe())
    print("\n".join(affordance_lines(found)) if found.items else "no place to sit or lie found")
    print(write_top_view(out, [(found, room.describe(), None)]))


def _cmd_evaluate(args) -> None:
    from hoigen.eval.protocol import EvalOptions, evaluate, markdown_table
    from hoigen.pipeline.request import sampling_options

    if args.scenes is not None:
        _evaluate_scenes(args)
        return
    if args.rooms is not None:
        from hoigen.eval.rooms import evaluate_rooms, markdown

        report = evaluate_rooms(
            Path(args.objects), Path(args.out), args.rooms, args.seed, progress=not args.quiet
        )
        print(markdown(report, f"# {args.rooms} merged rooms, seed {args.seed}"))
        return
    if args.room_tasks is not None:
        _evaluate_room_tasks(args)
        return
    if args.furniture is not None:
        _evaluate_furniture(args)
        return
    if not args.data:
        raise HoigenError(
            "evaluate needs --data CLIPS (or --scenes N, or --furniture DIR: the unseen-furniture benchmark)"
        )

    options = EvalOptions(
        samples=10 if args.samples is None else args.samples,
        sampling=sampling_options(vars(args)),
        goal_from_clip=args.goal_from_clip,
        clips=tuple(c for c in args.clips.split(",") if c) if args.clips else None,
        train_data=tuple(Path(d) for d in args.train_data) if args.train_data else None,
        progress=not args.quiet,
        fd_interval=args.fd_interval,
    )
    report = evaluate(
        [Path(d) for d in args.data],
        Path(args.weights) if args.weights else None,
        [m for m in (args.method or "hoigen,gt").split(",") if m],
        Path(args.out),
        options,
    )
    print(markdown_table(report))


def _evaluate_scenes(args) -> None:
    from hoigen.eval.scenes import evaluate_scenes, markdown_scenes
    from hoigen.models.weights import load_weights, resolve_device

    if args.scenes < 1:
        raise HoigenError(f"--scenes must be at least 1, got {args.scenes}")
    methods = [m for m in (args.method or "hoigen,astar,no-obstacles").split(",") if m]
    weights = load_weights(args.weights, device=resolve_device("auto"))
    report = evaluate_scenes(
        Path(args.objects), weights, methods, Path(args.out), args.scenes, args.seed, args.samples or 1,
        progress=not args.quiet,
    )  # fmt: skip
    print(markdown_scenes(report, f"# {args.scenes} rooms, seed {args.seed}"))


def _evaluate_room_tasks(args) -> None:
    from hoigen.eval.room_tasks import evaluate_room_tasks, markdown
    from hoigen.models.weights import load_weights, resolve_device

    weights = load_weights(args.weights, device=resolve_device("auto"))
    report = evaluate_room_tasks(
        Path(args.objects), Path(args.out), args.room_tasks, weights, args.samples or 2, args.seed,
        progress=not args.quiet,
    )  # fmt: skip
    print(markdown(report))


def _evaluate_furniture(args) -> None:
    from hoigen.eval.furniture import evaluate_furniture, markdown
    from hoigen.models.weights import load_weights, resolve_device
    from hoigen.pipeline.request import sampling_options

    samples = 2 if args.samples is None else args.samples
    if samples < 1:
        raise HoigenError(f"--samples must be at least 1, got {samples}")
    from hoigen.pipeline.engine.ablations import CHAINS

    method = args.method or "hoigen"
    if method not in CHAINS:
        raise HoigenError(f"--method with --furniture: one of {', '.join(CHAINS)}, got {method!r}")
    weights = load_weights(args.weights, device=resolve_device("auto"))
    report = evaluate_furniture(
        Path(args.furniture), Path(args.data[0]) if args.data else Path("../shared/data/samp"), weights,
        Path(args.out), samples, sampling_options(vars(args)),
        [n for n in args.furniture_objects.split(",") if n] if args.furniture_objects else None,
        progress=not args.quiet, method=method,
    )  # fmt: skip
    print(markdown(report, f"# unseen furniture, seed {args.seed}"))


def _cmd_bench(args) -> None:
    from hoigen.eval.bench import format_scene_table, format_table, run_bench, run_scene_bench, write_json
    from hoigen.pipeline.request import sampling_options

    if args.scene:
        weights = Path(args.weights) if args.weights else None
        b = run_scene_bench(weights, sampling_options(vars(args)), runs=args.runs, device=args.device)
        print(format_scene_table(b))
        if args.json:
            write_json(b, Path(args.json))
        return

    b = run_bench(
        Path(args.weights) if args.weights else None,
        sampling_options(vars(args)),
        runs=args.runs,
        reference_steps=args.reference_steps,
        device=args.device,
    )
    print(format_table(b))
    if args.json:
        write_json(b, Path(args.json))


def _add_sampling_args(p) -> None:
    """The ``SamplingOptions`` flags but the seed, the same for every command that samples."""
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help=f"DDIM sampling steps per stage (default {SamplingOptions.steps})",
    )
    p.add_argument(
        "--precision",
        default="auto",
        choices=PRECISIONS,
        help="denoisers in fp32 or bf16; auto = bf16 where it is fast (AMX CPUs, GPUs)",
    )
    p.add_argument(
        "--milestone-guidance",
        type=float,
        default=None,
        help="classifier-free guidance of the milestone stage: below 1 more varied paths, 1 = off "
        f"(default {SamplingOptions.milestone_guidance}, see docs/eval/diversity.md)",
    )
    p.add_argument(
        "--walk-speeds",
        default=None,
        metavar="SLOW,FAST",
        help="keep the number of milestones to what walking the distance takes at these speeds (m/s), "
        f"or none: the length head alone (default {','.join(map(str, SamplingOptions.walk_speeds))})",
    )


DEMO_START_END = ("0.4,3.0,190", "2.5,2.5,60")  # the bundled chair's: a walk of 3 m, a leave of 2.5 m


def _add_generation_args(g, demo: bool) -> None:
    from hoigen.pipeline.request import HOLD_HELP

    g.add_argument("--action", default="sit", choices=["sit", "lie"])
    start, end = DEMO_START_END if demo else ("0,3,180", "none")
    g.add_argument("--start", default=None, help=f"x,z,yaw (m, m, degrees; default {start}, or the scene's)")
    g.add_argument(
        "--end", default=None, help=f"x,z,yaw to walk to afterwards (default {end}, or the scene's)"
    )
    g.add_argument("--samples", type=int, default=3)
    g.add_argument("--hold-seconds", type=float, default=None, help=f"{HOLD_HELP} (0-60)")
    g.add_argument("--seed", type=int, default=0)
    _add_sampling_args(g)
    g.add_argument("--weights", default=None, help="weights folder (default: the shipped weights)")
    g.add_argument("--device", default="auto", help="cpu, cuda, cuda:N or auto (a GPU if there is one)")
    g.add_argument(
        "--no-foot-cleanup",
        dest="foot_cleanup",
        action="store_false",
        help="leave the toes where the motion stage plants them (by default they are held by IK)",
    )
    g.add_argument(
        "--redraws",
        type=int,
        default=0,
        metavar="N",
        help="draw up to N more batches for the samples that fail a plausibility check (a pop, no sit "
        "or lie, walking through the target) and keep the first that pass (default 0: flag them only)",
    )
    g.add_argument(
        "--smplx-model",
        default=None,
        metavar="DIR",
        help="folder of your SMPL-X model files (SMPLX_NEUTRAL.npz or .pkl, here or in DIR/smplx; needs "
        "pip install 'hoigen[smplx]'): also write each sample's body mesh, sample_<k>.smplx.glb",
    )
    g.add_argument("--out", default="demo_out" if demo else None, required=not demo, help="output folder")


class _Parser(argparse.ArgumentParser):
    """argparse with negative coordinates as values and one-line errors.

    ``--start -3,2,90`` is a value, not an unknown option: Python 3.14's argparse takes any
    argument that starts with ``-`` and a digit (or ``-.`` and a digit) for a number, where 3.11
    takes only a lone number such as ``-3``; no option of ours looks like a number. Subparsers are
    of this class too (argparse makes them with ``type(self)``).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message: str):
        # one line like every other hoigen error (argparse prints the whole usage first); --help has it
        raise HoigenError(f"{message}; see {self.prog} --help")


def _data_parser(sub) -> None:
    """``hoigen data build`` and ``hoigen data show``."""
    data = sub.add_parser("data", help="feature cache and data inspection").add_subparsers(
        dest="data_cmd", required=True
    )
    b = data.add_parser("build", help="clip folders -> feature cache")
    b.add_argument("--data", action="append", required=True, help="folder of clip folders (repeatable)")
    b.add_argument("--out", required=True, help="cache folder")
    b.add_argument(
        "--mirror", action="store_true", help="add left/right mirrored copies of the training clips"
    )
    b.add_argument(
        "--holdout",
        default=None,
        help="comma-separated clips kept out of training (default: one per category)",
    )
    b.add_argument("--jobs", type=int, default=2, help="worker processes")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=_cmd_data_build)

    s = data.add_parser("show", help="top and side views of a clip's skeleton, object and sensors")
    s.add_argument("--data", required=True, help="folder of clip folders")
    s.add_argument("--clip", required=True, help="clip name")
    s.add_argument("--out", required=True, help="PNG file")
    s.add_argument("--frames", type=int, default=4, help="number of frames shown")
    s.set_defaults(func=_cmd_data_show)


def _train_parser(sub) -> None:
    """``hoigen train STAGE``: the preset, run folder, and a flag per ``TrainOverrides`` field."""
    from hoigen.train import PRESET_NAMES, STAGES, TrainOverrides

    t = sub.add_parser("train", help="train one stage (or all, in dependency order)")
    t.add_argument("stage", choices=[*STAGES, "all"])
    t.add_argument(
        "--data",
        required=True,
        help="feature cache, or a folder of clip folders (SAMP format) whose cache is built in "
        "RUN_DIR/cache (as `hoigen data build --mirror`; about 1.3 GB for SAMP) or reused when up to "
        "date; for goalnet a furniture folder",
    )
    t.add_argument("--preset", default="cpu", choices=list(PRESET_NAMES))
    t.add_argument(
        "--out", required=True, metavar="RUN_DIR", help="run folder; each stage goes to RUN_DIR/<stage>/"
    )
    t.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop (with a checkpoint) after this many minutes of training; --resume continues",
    )
    t.add_argument(
        "--workers", type=int, default=0, help="processes building batches ahead of the step (for a GPU)"
    )
    t.add_argument(
        "--resume", action="store_true", help="continue from the last checkpoint (says from which step)"
    )
    for f in fields(TrainOverrides):  # --steps, --state-augment, ...: one flag per field
        m = f.metadata
        t.add_argument(
            f"--{f.name.replace('_', '-')}",
            type=m["type"],
            default=None,
            metavar=m["metavar"],
            help=m["help"],
        )
    t.add_argument("--device", default="cpu")
    t.add_argument("--objects", default=None, help="with `all`: furniture folder for goalnet")
    t.add_argument("--quiet", action="store_true")
    t.add_argument("--tensorboard", action="store_true", help="also log to RUN_DIR/<stage>/tb")
    t.set_defaults(func=_cmd_train)


def _generate_parser(sub) -> None:
    """``hoigen generate``: one object, a scene or a jobs file."""
    g = sub.add_parser("generate", help="generate motions on an object mesh")
    g.add_argument("--object", default=None, help="mesh file (OBJ, PLY, STL, GLB)")
    g.add_argument(
        "--jobs",
        default=None,
        help="JSONL file, one job per line (hoigen.pipeline.jobs): resumable; shard with torchrun",
    )
    g.add_argument("--object-pose", default="0,0,0", help="x,z,yaw[,scale] placement of the mesh")
    g.add_argument(
        "--up-axis",
        default=None,
        choices=["y", "z"],
        help="the mesh's up axis (default: detected; z where the mesh stands on z = 0, else y)",
    )
    g.add_argument(
        "--scene",
        default=None,
        help="scene file (JSON or GLB: several objects, walls, tasks; see the README) instead of --object",
    )
    g.add_argument(
        "--room",
        default=None,
        help="one room mesh (PLY, OBJ, GLB, glTF; any up axis and units, unsegmented): its seats and beds "
        "are found (`hoigen room show ROOM` numbers them); with --task sit, sit:N or lie@X,Z",
    )
    g.add_argument(
        "--units",
        default=None,
        choices=["m", "cm", "mm"],
        help="the room's or the object's units (default: detected; an object in metres unless its size "
        "says otherwise)",
    )
    g.add_argument(
        "--task",
        dest="tasks",
        action="append",
        default=None,
        metavar="TASK",
        help="with --scene: sit:NAME or lie:NAME; with --room: sit (the nearest seat), sit:N (number N of "
        "`hoigen room show`) or lie@X,Z (the nearest to that floor point); repeatable, in order",
    )
    g.add_argument("--start-pose", default=None, help="BVH whose first frame is the start pose")
    g.add_argument("--goal", default=None, help="explicit pelvis goal x,y,z,yaw instead of finding one")
    g.add_argument("--goal-source", default="auto", choices=["auto", "goalnet", "geometric"])
    _add_generation_args(g, demo=False)
    g.set_defaults(func=_cmd_generate)


def _demo_parser(sub) -> None:
    """``hoigen demo``: the bundled chair (or room)."""
    d = sub.add_parser("demo", help="3 samples of sitting down on a bundled chair and walking away")
    d.add_argument(
        "--scene",
        action="store_true",
        help="the bundled room instead: sit on a chair, lie on the bed, sit on the sofa, leave",
    )
    _add_generation_args(d, demo=True)
    d.set_defaults(func=_cmd_demo)


def _serve_parser(sub) -> None:
    """``hoigen serve``."""
    sv = sub.add_parser(
        "serve",
        help="a local web page and HTTP API around warm weights (binds 127.0.0.1 unless --host says)",
        description="Serve the interactive page and the HTTP API (POST /generate, GET /results/ID/FILE; "
        "schema at /openapi.json). It binds 127.0.0.1, this machine only, unless --host names another "
        "address: the API has no authentication.",
    )
    sv.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: local only)")
    sv.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    sv.add_argument("--weights", default=None, help="weights folder (default: the shipped weights)")
    sv.add_argument("--device", default="auto", help="cpu, cuda, cuda:N or auto (a GPU if there is one)")
    sv.add_argument(
        "--threads", type=int, default=None, help="torch threads for generation (default: all cores but one)"
    )
    sv.set_defaults(func=_cmd_serve)


def _view_parser(sub) -> None:
    """``hoigen view``."""
    v = sub.add_parser("view", help="write viewer.html for a folder of sample_*.npz")
    v.add_argument("dir")
    v.set_defaults(func=_cmd_view)


def _evaluate_parser(sub) -> None:
    """``hoigen evaluate``: the clip protocol, or the scenes or unseen-furniture benchmark."""
    e = sub.add_parser(
        "evaluate", help="the benchmark protocol on clip folders -> REPORT_DIR/report.{json,md}"
    )
    e.add_argument("--data", action="append", default=None, help="clip folder(s) to evaluate on")
    e.add_argument(
        "--scenes",
        type=int,
        default=None,
        metavar="N",
        help="instead: the scenes benchmark on N random cluttered rooms from --objects (seeded by --seed)",
    )
    e.add_argument(
        "--rooms",
        type=int,
        default=None,
        metavar="N",
        help="instead: the room detection benchmark (seats and beds found in N merged rooms of --objects, "
        "in every axis, unit, floor-height and scan variant; seeded by --seed)",
    )
    e.add_argument(
        "--room-tasks",
        type=int,
        default=None,
        metavar="N",
        help="instead: generation in N merged rooms of --objects, a task on a found seat or bed each "
        "(success, non-target penetration, plausibility flags; seeded by --seed)",
    )
    e.add_argument(
        "--objects",
        default="../shared/data/objects",
        help="with --scenes, --rooms or --room-tasks: the furniture folder",
    )
    e.add_argument(
        "--furniture",
        default=None,
        metavar="DIR",
        help="instead: the unseen-furniture benchmark on the split's validation objects of the furniture "
        "folder DIR, against the real clips of --data (default ../shared/data/samp)",
    )
    e.add_argument(
        "--furniture-objects", default=None, metavar="NAMES", help="with --furniture: these objects instead"
    )
    e.add_argument("--weights", default=None)
    e.add_argument(
        "--samples", type=int, default=None, help="per clip (default 10), room (1) or furniture run (2)"
    )
    e.add_argument(
        "--method",
        default=None,
        help="comma-separated: hoigen, gt, no-goalpose, ... (default hoigen,gt); with --scenes: hoigen, "
        "astar, no-obstacles (default all three); with --furniture: one chain (default hoigen)",
    )
    e.add_argument("--out", required=True)
    e.add_argument("--seed", type=int, default=0)
    _add_sampling_args(e)
    e.add_argument(
        "--goal-from-clip",
        action="store_true",
        help="every sample at the clip's own goal (isolates trajectory diversity from seat choice)",
    )
    e.add_argument(
        "--train-data",
        action="append",
        default=None,
        help="clips for the FD reference, less the evaluated ones (default: the weights' fd_reference.npz)",
    )
    e.add_argument("--clips", default=None, help="comma-separated clip names, or 'holdout' (default: all)")
    e.add_argument(
        "--fd-interval",
        action="store_true",
        help="95%% intervals of FD and of its paired differences (jackknife over the sample index; "
        "about 90 s per method on 2 cores)",
    )
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=_cmd_evaluate)


def _room_parser(sub) -> None:
    """``hoigen room show``."""
    room = sub.add_parser("room", help="a room mesh: its seats and lying places").add_subparsers(
        dest="room_cmd", required=True
    )
    s = room.add_parser(
        "show",
        help="find the seats and beds of a room mesh (PLY, OBJ, GLB, glTF: one mesh, any up axis and "
        "units) and draw them numbered on a top view",
    )
    s.add_argument("room", help="the room's mesh file")
    s.add_argument("--out", required=True, help="PNG file of the top view")
    s.add_argument(
        "--up-axis", default=None, choices=["y", "z"], help="the file's up axis (default: detected)"
    )
    s.add_argument(
        "--units", default=None, choices=["m", "cm", "mm"], help="the file's units (default: detected)"
    )
    s.set_defaults(func=_cmd_room_show)


def _bench_parser(sub) -> None:
    """``hoigen bench``: seconds per stage."""
    bn = sub.add_parser("bench", help="seconds per stage for a 720-frame interaction (and a batch of 10)")
    bn.add_argument("--weights", default=None)
    _add_sampling_args(bn)
    bn.add_argument("--reference-steps", type=int, default=250)
    bn.add_argument("--runs", type=int, default=5)
    bn.add_argument("--device", default="cpu")
    bn.add_argument("--json", default=None)
    bn.add_argument(
        "--scene", action="store_true", help="instead: a two-task chain in the bundled room (one sample)"
    )
    bn.set_defaults(func=_cmd_bench)


def _render_parser(sub) -> None:
    """``hoigen render``."""
    r = sub.add_parser("render", help="a GIF of generated motions, without a browser")
    r.add_argument("npz", nargs="+")
    r.add_argument("--object", default=None)
    r.add_argument("--out", required=True)
    r.add_argument("--fps", type=int, default=15, help="frames per second, 1-30 (default 15)")
    r.set_defaults(func=_cmd_render)


_COMMANDS = (_data_parser, _train_parser, _generate_parser, _demo_parser, _serve_parser, _view_parser,
             _evaluate_parser, _bench_parser, _render_parser, _room_parser)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hoigen", description="Hierarchical generation of human-object interactions.")
    sub = p.add_subparsers(dest="command", required=True)
    for add in _COMMANDS:
        add(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        args.func(args)
    except HoigenError as e:
        print(f"hoigen: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # the system refused a file of the user's (no space, no permission, ...): one line
        name = e.filename if isinstance(e.filename, str) else None
        print(f"hoigen: error: {HoigenError(e.strerror or str(e), name)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hoigen: interrupted", file=sys.stderr)
        return 130
    return 0


# commands after which the console script ends the process at once (os._exit, once stdout and
# stderr are flushed): their files are written and closed by then, and the interpreter's teardown
# (freeing torch and its modules: 0.7 s of a one-sample `hoigen generate` on the 2-core CPU, as much
# as after a bare `import torch`) would only keep the user waiting. Training, serving, evaluating
# and jobs files (worker processes, servers, distributed runs) exit the usual way.
QUICK_EXIT = frozenset({"generate", "demo", "room", "render", "view"})


def run() -> None:
    """The console script ``hoigen``: ``main`` on the command line, then the exit."""
    argv = sys.argv[1:]
    code = main(argv)
    if argv and argv[0] in QUICK_EXIT and "--jobs" not in argv:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    run()
