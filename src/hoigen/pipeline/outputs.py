"""Writing a generation result: per sample BVH, NPZ and GLB, plus the object, summary.json and viewer.html.

Everything is written into a temporary folder beside ``out`` and moved into place only when all
files exist, so a failed run leaves ``out`` as it was.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from hoigen.data.clips import ACTIONS
from hoigen.pipeline.generate import Request, Result


def request_record(req: Request) -> dict:
    """Every option of ``req`` (``dataclasses.asdict``) as JSON values; the mesh by its path."""
    record = {f.name: getattr(req, f.name) for f in fields(req) if f.name != "mesh"}
    record["sampling"] = asdict(req.sampling)
    for k, v in record.items():
        if isinstance(v, np.ndarray):
            record[k] = np.round(v, 6).tolist()  # the placement matrix, a start pose
    return record


def summary_dict(req: Request, res: Result) -> dict:
    return {
        "samples": len(res.sequences),
        "frames": [s.num_frames for s in res.sequences],
        "fps": res.sequences[0].fps,
        "phases": [{k: list(v) for k, v in s.phases.items()} for s in res.sequences],
        "goal": [
            {
                "position": np.round(g.position, 4).tolist(),
                "forward": np.round(g.forward, 4).tolist(),
                "source": g.source,
            }
            for g in res.goals
        ],
        "action": req.action,
        "start": list(req.start),
        "end": None if req.end is None else list(req.end),
        "seed": req.sampling.seed,
        "steps": req.sampling.steps,
        "labels": list(ACTIONS),
        "seconds": res.seconds,
        "request": request_record(req),
    }


def write_result(req: Request, res: Result, out: str | Path, viewer: bool = True) -> Path:
    """Write all outputs of ``res`` into ``out`` (created if needed); returns ``out``."""
    from hoigen.export.files import write_bvh_sequence, write_npz
    from hoigen.export.gltf import write_glb
    from hoigen.viz.viewer import write_viewer

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        for k, seq in enumerate(res.sequences):
            write_bvh_sequence(tmp / f"sample_{k}.bvh", seq)
            write_npz(tmp / f"sample_{k}.npz", seq)
            write_glb(tmp / f"sample_{k}.glb", seq, res.mesh_world, names=[f"sample_{k}"])
        res.mesh_world.export(tmp / "object.obj")
        (tmp / "summary.json").write_text(json.dumps(summary_dict(req, res), indent=1))
        if viewer:
            write_viewer(tmp / "viewer.html", res.sequences, res.mesh_world, title=f"hoigen: {req.action}")
        out.mkdir(exist_ok=True)
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
