"""The ``hoigen`` command line: thin wrappers that build objects and call library functions.

Every user-facing problem is a ``HoigenError``: printed as one line naming the file and the problem,
exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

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
    from hoigen.train.loop import train_all, train_stage

    kw = dict(
        preset_name=args.preset,
        steps=args.steps,
        resume=args.resume,
        device=args.device,
        progress=not args.quiet,
    )
    if args.stage == "all":
        objects = Path(args.objects) if args.objects else None
        result = train_all(Path(args.data), Path(args.out), objects=objects, **kw)
    else:
        result = train_stage(args.stage, Path(args.data), Path(args.out), **kw)
    print(json.dumps(result, indent=1))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hoigen", description="Hierarchical generation of human-object interactions."
    )
    sub = p.add_subparsers(dest="command", required=True)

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

    from hoigen.train import PRESET_NAMES, STAGES

    t = sub.add_parser("train", help="train one stage (or all, in dependency order)")
    t.add_argument("stage", choices=[*STAGES, "all"])
    t.add_argument("--data", required=True, help="feature cache (furniture folder for goalnet)")
    t.add_argument("--preset", default="cpu", choices=list(PRESET_NAMES))
    t.add_argument("--out", required=True, help="run folder; each stage goes to RUN_DIR/<stage>/")
    t.add_argument("--steps", type=int, default=None, help="override the preset's step count")
    t.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    t.add_argument("--device", default="cpu")
    t.add_argument("--objects", default=None, help="with `all`: furniture folder for goalnet")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cmd_train)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except HoigenError as e:
        print(f"hoigen: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hoigen: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
