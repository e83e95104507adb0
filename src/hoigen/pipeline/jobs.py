"""``hoigen generate --jobs JOBS.jsonl --out DIR``: many generation jobs, resumable, sharded over processes.

One job per line, a JSON object::

    {"id": "chair_a", "object": "meshes/chair.obj", "placement": [1.0, -0.5, 30.0],
     "action": "sit", "start": [0, 3, 180], "end": [2.5, 2.5, 60], "samples": 10, "seed": 7}

The keys are the fields of ``hoigen.pipeline.request`` (the options of ``hoigen generate``, with
the same names and defaults: ``object``, ``placement``, ``action``, ``start``, ``end``,
``start_pose``, ``goal``, ``goal_source``, ``samples``, ``hold_seconds``, ``foot_cleanup``,
``steps``, ``seed``, ``precision``, ``milestone_guidance``; or ``scene`` and ``tasks`` instead of
``object``, as ``hoigen generate --scene``) plus ``id`` (default ``job_<line>``);
relative paths are relative to the JSONL file; ``samples`` defaults to 1 and ``seed`` to the
line number. Each finished job is a folder ``DIR/<id>/`` (the files of ``hoigen generate``, SMPL-X
ones included, without the viewer) that appears whole: it is written beside and renamed, so a
killed run resumes by skipping the jobs whose folder exists.

Under ``torchrun --nproc_per_node P`` (or with RANK / WORLD_SIZE set) rank r takes the jobs
r, r + P, r + 2P, ... (no process group is needed); with CUDA, rank r uses GPU LOCAL_RANK.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from hoigen.errors import HoigenError
from hoigen.io.untrusted import check_path, check_text, load_json, read_limited
from hoigen.pipeline.request import FIELDS, parse_tasks, request_options

KEYS = {"id", *FIELDS}
# an id names the job's output folder, written beside under a longer temporary name: well under the
# 255 bytes a file name may have
MAX_ID_BYTES = 200
MAX_JOBS_BYTES = 256 * 2**20  # a million jobs of 256 bytes


@dataclass(frozen=True)
class Job:
    id: str
    fields: dict  # the request's fields (hoigen.pipeline.request), paths relative to the JSONL file
    where: str  # FILE:LINE, for error messages


def parse_job(line: str, number: int, folder: Path, where: str) -> Job:
    """One JSONL line (``number`` counts from 1) -> Job; ``where`` names the file and line in errors.

    The fields are parsed here (``request_options``, ``parse_tasks``), so a bad line fails before
    any model loads; the mesh or scene file is read, and the request made and checked, when the jobs
    run (``run_jobs``, still before the weights load).
    """
    d = load_json(line, where, "the line")
    if not isinstance(d, dict):
        raise HoigenError("a job must be a JSON object", where)
    unknown = sorted(set(d) - KEYS)
    if unknown:
        raise HoigenError(f"unknown keys {', '.join(unknown)} (known: {', '.join(sorted(KEYS))})", where)
    given = [k for k in ("object", "scene", "room") if d.get(k) is not None]
    if not given or not isinstance(d[given[0]], str):
        raise HoigenError("a job needs an object mesh path (or a scene file, or a room mesh)", where)
    if len(given) > 1:
        raise HoigenError(f"give one of an object, a scene or a room, not {' and '.join(given)}", where)
    kind = given[0]
    job_id = d.pop("id", f"job_{number:05d}")
    if isinstance(job_id, int) and not isinstance(job_id, bool):
        job_id = str(job_id)  # "id": 7 names the folder 7
    job_id = check_text(job_id, "id", where, MAX_ID_BYTES)
    if "/" in job_id or "\\" in job_id or job_id.startswith("."):
        raise HoigenError(f"id {job_id!r} is not a plain folder name", where)
    fields = {"samples": 1, "seed": number, **d}
    check_path(d[kind], kind, where)
    if kind == "room":  # sit, sit:N, lie@X,Z: which affordance is the room's to say, when it is read
        from hoigen.pipeline.room import parse_room_task

        tasks = d.get("tasks")
        if not isinstance(tasks, list) or not tasks:
            raise HoigenError('a room job needs tasks: ["sit"], ["sit:3"] or ["lie@X,Z"]', where)
        for t in tasks:
            parse_room_task(t, where)
    else:
        parse_tasks(d.get("tasks"), where)
    plain = ("object", "scene", "room", "tasks", "units")
    request_options({k: v for k, v in fields.items() if k not in plain}, where, folder)
    return Job(job_id, fields, where)


def read_jobs(path: str | Path) -> list[Job]:
    """All jobs of a JSONL file (blank lines skipped); ids must be unique."""
    path = check_path(path, "the jobs file")
    try:
        lines = read_limited(path, "the jobs file", MAX_JOBS_BYTES).decode("utf-8").splitlines()
    except UnicodeDecodeError as e:
        raise HoigenError(f"the jobs file is not UTF-8 text (byte {e.start})", path) from None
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
    smplx_model: str | Path | None = None,
) -> dict:
    """Run this rank's share of the jobs that have no output folder yet; returns counts and seconds.

    ``smplx_model``: the folder of the user's SMPL-X model files, for every job's body-mesh GLBs
    (``hoigen.export.smplx_mesh``); read before the weights load.
    """
    from tqdm import tqdm

    from hoigen.models.weights import load_weights, resolve_device
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.outputs import warn_failures, write_result
    from hoigen.pipeline.request import build_request

    jobs = read_jobs(jobs_path)
    rank, world = shard_info()
    out = check_path(out, "the output folder")
    mine = jobs[rank::world]
    todo = [j for j in mine if not (out / j.id / "summary.json").exists()]
    meshes: dict[Path, object] = {}
    # every request made and checked before the weights load and the output folder appears (those
    # checks that need a field: in generate)
    requests = [build_request(j.fields, j.where, Path(jobs_path).parent, meshes=meshes) for j in todo]
    body = None
    if smplx_model is not None:
        from hoigen.export.smplx_mesh import load_smplx_body

        body = load_smplx_body(smplx_model)
    weights = load_weights(weights_dir, device=resolve_device(device))
    out.mkdir(parents=True, exist_ok=True)  # only now: a refused job or weights folder leaves no folder
    t0 = time.perf_counter()
    bar = tqdm(
        list(zip(todo, requests, strict=True)), desc=f"jobs (rank {rank}/{world})", disable=not progress
    )
    for job, req in bar:
        res = generate(req, weights)
        # appears whole, replacing an incomplete folder of a killed run but never the user's own files
        write_result(req, res, out / job.id, viewer=False, smplx_body=body)
        warn_failures(res, f"{jobs_path} job {job.id}")
    return {
        "rank": rank,
        "world_size": world,
        "jobs": len(jobs),
        "mine": len(mine),
        "skipped_done": len(mine) - len(todo),
        "generated": len(todo),
        "seconds": round(time.perf_counter() - t0, 2),
    }
