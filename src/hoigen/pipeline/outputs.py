"""Writing a generation result: per sample BVH, NPZ, GLB and SMPL-X (``.smplx.npz``, and ``.smplx.glb``
with the user's SMPL-X model), plus the object, summary.json and viewer.html.

An output folder holds exactly one run. Everything is written into a temporary folder beside ``out``
and takes the place of ``out`` only when all files exist, so a failed run leaves ``out`` as it was,
and an earlier run in ``out`` is replaced as a whole (no stale ``sample_*`` of a run with more
samples). A folder holding anything else (the user's own files) is refused, never emptied.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
from dataclasses import asdict, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hoigen.data.clips import ACTIONS
from hoigen.errors import HoigenError
from hoigen.io.mesh import write_mesh
from hoigen.io.untrusted import check_path
from hoigen.pipeline.generate import Result
from hoigen.pipeline.request import Request

if TYPE_CHECKING:
    from hoigen.export.smplx_mesh import SmplxBody


def warn_failures(res: Result, where: str) -> None:
    """One stderr line per sample that fails a plausibility check (``hoigen.pipeline.plausibility``)."""
    for k, failed in enumerate(res.checks):
        if failed:
            print(f"hoigen: warning: {where}: sample {k}: {'; '.join(failed)}", file=sys.stderr)


def request_record(req: Request) -> dict:
    """Every option of ``req`` as JSON values, under the names summary.json has always shown: a one
    object's placement (4, 4) and action, the scene file's path and tasks for a room."""
    sf = req.scene
    room = not sf.alone
    # a room's objects carry their own placements: the record shows the identity it always did
    record = {"placement": np.eye(4) if room else sf.objects[0].placement, "action": req.tasks[0][0]}
    record.update({f.name: getattr(req, f.name) for f in fields(req) if f.name not in ("scene", "tasks")})
    if req.task_goals is None:  # a room's found goals only (summary.json as it was for the rest)
        record.pop("task_goals")
    record["sampling"] = asdict(req.sampling)
    record.update(
        mesh_path=sf.path,
        scene=sf.path if room else None,
        tasks=[f"{a}:{n}" for a, n in req.tasks] if room else [],
    )
    for k, v in record.items():
        if isinstance(v, np.ndarray):
            record[k] = np.round(v, 6).tolist()  # the placement matrix, a start pose
    return record


def _goal_record(g) -> dict:
    return {
        "position": np.round(g.position, 4).tolist(),
        "forward": np.round(g.forward, 4).tolist(),
        "source": g.source,
    }


def summary_dict(req: Request, res: Result) -> dict:
    return {
        "samples": len(res.sequences),
        "frames": [s.num_frames for s in res.sequences],
        "fps": res.sequences[0].fps,
        "phases": [{k: list(v) for k, v in s.phases.items()} for s in res.sequences],
        "goal": [_goal_record(g) for g in res.task_goals[0]],
        "action": req.tasks[0][0],
        "tasks": [
            {"action": a, "object": n, "goal": [_goal_record(g) for g in goals]}
            for (a, n), goals in zip(req.tasks, res.task_goals, strict=True)
        ],
        "start": list(req.start),
        "end": None if req.end is None else list(req.end),
        "seed": req.sampling.seed,
        "steps": req.sampling.steps,
        "labels": list(ACTIONS),
        "seconds": res.seconds,
        "plausibility": [{"passed": not c, "failed": c} for c in res.checks],
        "request": request_record(req),
        **({} if req.scene.detected is None else {"detected": req.scene.detected}),
    }


# every name write_result writes (and `hoigen view`'s viewer.html), plus the files that file browsers
# drop into a folder they show: a folder of nothing else is an earlier run, replaced as a whole
RUN_FILE = re.compile(
    r"sample_\d+\.(bvh|npz|glb|smplx\.npz|smplx\.glb)|object\.obj|summary\.json|viewer\.html|\.DS_Store|Thumbs\.db"
)


def check_out(out: str | Path) -> None:
    """Refuse an existing ``out`` that is not a folder or holds anything but the files of a hoigen
    run (run before generating, so that a refused folder costs no generation)."""
    out = check_path(out, "the output folder").resolve()  # a NUL or a 300-byte name: refused, not raised
    if out.exists():
        _check_replaceable(out)


def _check_replaceable(out: Path) -> None:
    """Refuse an ``out`` that is not a folder or holds anything but the files of a hoigen run."""
    if not out.is_dir():
        raise HoigenError("exists and is not a folder: choose another output folder", out)
    foreign = sorted(p.name for p in out.iterdir() if not (p.is_file() and RUN_FILE.fullmatch(p.name)))
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise HoigenError(
            f"holds files that are not from a hoigen run ({shown}), which replacing the folder with "
            "this run would delete: choose another output folder or move them away",
            out,
        )


def write_result(
    req: Request, res: Result, out: str | Path, viewer: bool = True, smplx_body: SmplxBody | None = None
) -> Path:
    """Write all outputs of ``res`` as the folder ``out``; returns ``out``.

    A missing ``out`` is created; an existing one must hold nothing but the files of an earlier run
    (``RUN_FILE``), which it replaces as a whole, else HoigenError and nothing is written. With
    ``smplx_body`` (``hoigen.export.smplx_mesh.load_smplx_body``) each sample also gets its body-mesh
    GLB, and the ``.smplx.npz`` files take that model's rest pelvis instead of the neutral default.
    """
    from hoigen.export.files import write_bvh_sequence, write_npz
    from hoigen.export.gltf import write_glb
    from hoigen.export.smplx import SMPLX_NEUTRAL_PELVIS, write_smplx_npz
    from hoigen.export.smplx_mesh import write_smplx_glb
    from hoigen.viz.viewer import write_viewer

    out = Path(out)
    real = out.resolve()  # a symlinked output folder keeps its link; the run goes where it points
    if real.exists():
        _check_replaceable(real)
    real.parent.mkdir(parents=True, exist_ok=True)
    tmp = real.parent / f".{real.name}.tmp-{os.getpid()}"
    old = real.parent / f".{real.name}.old-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        for k, seq in enumerate(res.sequences):
            write_bvh_sequence(tmp / f"sample_{k}.bvh", seq)
            write_npz(tmp / f"sample_{k}.npz", seq)
            write_glb(tmp / f"sample_{k}.glb", seq, res.mesh_world, names=[f"sample_{k}"])
            pelvis_rest = SMPLX_NEUTRAL_PELVIS if smplx_body is None else smplx_body.joints[0]
            write_smplx_npz(tmp / f"sample_{k}.smplx.npz", seq, pelvis_rest)
            if smplx_body is not None:
                write_smplx_glb(tmp / f"sample_{k}.smplx.glb", seq, smplx_body, res.mesh_world, f"sample_{k}")
        write_mesh(res.mesh_world, tmp / "object.obj")
        (tmp / "summary.json").write_text(json.dumps(summary_dict(req, res), indent=1))
        if viewer:
            what = ", ".join(a if n is None else f"{a} on {n}" for a, n in req.tasks)
            write_viewer(tmp / "viewer.html", res.sequences, res.mesh_world, title=f"hoigen: {what}")
        # 1. The earlier run steps aside (a rename cannot replace a non-empty folder) ...
        if real.exists():
            os.replace(real, old)
        # 2. ... the new one takes its place, or the earlier one comes back.
        try:
            os.replace(tmp, real)
        except OSError:
            if old.exists():
                os.replace(old, real)
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return out
