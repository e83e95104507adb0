"""``hoigen generate --jobs JOBS.jsonl --out DIR``: many generation jobs, resumable, sharded over processes.

One job per line, a JSON object::

    {"id": "chair_a", "object": "meshes/chair.obj", "placement": [1.0, -0.5, 30.0],
     "action": "sit", "start": [0, 3, 180], "end": [2.5, 2.5, 60], "samples": 10, "seed": 7}

``object`` is a mesh path (relative paths are relative to the JSONL file); ``placement`` is
(x, z, yaw[, scale]) in metres and degrees (default at the origin); ``start`` / ``end`` are
(x, z, yaw), ``end`` null or absent for no leave phase; ``samples`` (default 1), ``seed``
(default: the line number), ``steps`` (default: the sampling default) and ``id`` (default
``job_<line>``) are optional. Each finished job is a folder ``DIR/<id>/`` (the files of
``hoigen generate``, without the viewer) that appears whole: it is written beside and renamed, so a
killed run resumes by skipping the jobs whose folder exists.

Under ``torchrun --nproc_per_node P`` (or with RANK / WORLD_SIZE set) rank r takes the jobs
r, r + P, r + 2P, ... (no process group is needed); with CUDA, rank r uses GPU LOCAL_RANK.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.diffusion import DEFAULT_STEPS
from hoigen.errors import HoigenError

KEYS = {"id", "object", "placement", "action", "start", "end", "samples", "seed", "steps"}


@dataclass(frozen=True)
class Job:
    id: str
    object: Path
    placement: tuple[float, ...]  # (x, z, yaw) or (x, z, yaw, scale)
    action: str
    start: tuple[float, float, float]
    end: tuple[float, float, float] | None
    samples: int
    seed: int
    steps: int


def _numbers(value, n: tuple[int, ...], what: str, where: str) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) not in n:
        sizes = " or ".join(map(str, n))
        raise HoigenError(f"{what} must be a list of {sizes} numbers, got {value!r}", where)
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise HoigenError(f"{what} must be numbers, got {value!r}", where) from None
    if not all(np.isfinite(out)):
        raise HoigenError(f"{what} must be finite, got {value!r}", where)
    return out


def _count(value, what: str, where: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise HoigenError(f"{what} must be an integer >= {lo}, got {value!r}", where)
    return value


def parse_job(line: str, number: int, folder: Path, where: str) -> Job:
    """One JSONL line (``number`` counts from 1) -> Job; ``where`` names the file and line in errors."""
    try:
        d = json.loads(line)
    except json.JSONDecodeError as e:
        raise HoigenError(f"not JSON: {e.msg}", where) from None
    if not isinstance(d, dict):
        raise HoigenError("a job must be a JSON object", where)
    unknown = sorted(set(d) - KEYS)
    if unknown:
        raise HoigenError(f"unknown keys {', '.join(unknown)} (known: {', '.join(sorted(KEYS))})", where)
    if "object" not in d or not isinstance(d["object"], str):
        raise HoigenError("a job needs an object mesh path", where)
    job_id = str(d.get("id", f"job_{number:05d}"))
    if not job_id or "/" in job_id or "\\" in job_id or job_id.startswith("."):
        raise HoigenError(f"id {job_id!r} is not a plain folder name", where)
    action = d.get("action", "sit")
    if action not in ("sit", "lie"):
        raise HoigenError(f"unknown action {action!r}: choose sit or lie", where)
    end = d.get("end")
    return Job(
        id=job_id,
        object=(folder / d["object"]).resolve() if not Path(d["object"]).is_absolute() else Path(d["object"]),
        placement=_numbers(d.get("placement", [0, 0, 0]), (3, 4), "placement", where),
        action=action,
        start=_numbers(d.get("start", [0, 3, 180]), (3,), "start", where),
        end=None if end is None else _numbers(end, (3,), "end", where),
        samples=_count(d.get("samples", 1), "samples", where, 1),
        seed=_count(d.get("seed", number), "seed", where, 0),
        steps=_count(d.get("steps", DEFAULT_STEPS), "steps", where, 1),
    )


def read_jobs(path: str | Path) -> list[Job]:
    """All jobs of a JSONL file (blank lines skipped); ids must be unique."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise HoigenError(f"cannot read the jobs file: {e}", path) from None
    jobs, seen = [], {}
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        job = parse_job(line, i, path.parent, f"{path}:{i}")
        if job.id in seen:
            raise HoigenError(f"id {job.id!r} repeats line {seen[job.id]}", f"{path}:{i}")
        seen[job.id] = i
        jobs.append(job)
    if not jobs:
        raise HoigenError("no jobs in the file", path)
    return jobs


def shard_info() -> tuple[int, int]:
    """(rank, world size) from torchrun's environment ((0, 1) without it)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if not 0 <= rank < world:
        raise HoigenError(f"RANK {rank} is outside WORLD_SIZE {world}")
    return rank, world


def run_jobs(
    jobs_path: str | Path,
    out: str | Path,
    weights_dir: str | Path | None = None,
    device: str = "auto",
    progress: bool = True,
) -> dict:
    """Run this rank's share of the jobs that have no output folder yet; returns counts and seconds."""
    from tqdm import tqdm

    from hoigen.io.mesh import load_mesh, placement_matrix
    from hoigen.pipeline.generate import Request, generate
    from hoigen.pipeline.outputs import write_result
    from hoigen.pipeline.weights import load_weights, resolve_device

    jobs = read_jobs(jobs_path)
    rank, world = shard_info()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mine = jobs[rank::world]
    todo = [j for j in mine if not (out / j.id / "summary.json").exists()]
    weights = load_weights(weights_dir, device=resolve_device(device))
    meshes: dict[Path, object] = {}
    t0 = time.perf_counter()
    for job in tqdm(todo, desc=f"jobs (rank {rank}/{world})", disable=not progress):
        if job.object not in meshes:
            meshes[job.object] = load_mesh(job.object)
        req = Request(
            mesh=meshes[job.object],
            placement=placement_matrix(*job.placement),
            action=job.action,
            start=job.start,
            end=job.end,
            samples=job.samples,
            seed=job.seed,
            steps=job.steps,
            mesh_path=str(job.object),
        )
        res = generate(req, weights)
        # appears whole, replacing an incomplete folder of a killed run but never the user's own files
        write_result(req, res, out / job.id, viewer=False)
    return {
        "rank": rank,
        "world_size": world,
        "jobs": len(jobs),
        "mine": len(mine),
        "skipped_done": len(mine) - len(todo),
        "generated": len(todo),
        "seconds": round(time.perf_counter() - t0, 2),
    }
