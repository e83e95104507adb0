"""``hoigen generate --jobs``: parsing with one-line errors, resuming, and sharding over 2 CPU processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hoigen.errors import HoigenError
from hoigen.geometry import furniture
from hoigen.io.mesh import write_mesh
from hoigen.pipeline.jobs import read_jobs, run_jobs
from hoigen.pipeline.request import build_request, request_options


@pytest.fixture()
def jobs_file(tmp_path):
    write_mesh(furniture.chair()[0], tmp_path / "chair.obj")
    lines = [
        {"id": "a", "object": "chair.obj", "start": [0, 3, 180], "samples": 1, "seed": 1, "steps": 2},
        {"object": "chair.obj", "placement": [1, 0, 90], "start": [-2, 2, 120], "steps": 2},
        {"id": "c", "object": "chair.obj", "start": [3, 0, 270], "end": [0, -3, 0], "steps": 2},
    ]
    path = tmp_path / "jobs.jsonl"
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n\n")
    return path


def test_reads_defaults_and_paths(jobs_file):
    jobs = read_jobs(jobs_file)
    assert [j.id for j in jobs] == ["a", "job_00002", "c"]
    req = build_request(jobs[1].fields, jobs[1].where, jobs_file.parent)
    assert req.sampling.seed == 2 and req.samples == 1 and req.end is None and req.tasks == (("sit", None),)
    assert req.sampling.steps == 2 and req.sampling.milestone_guidance == 0.5  # the sampling default
    assert req.scene.path == str(jobs_file.parent / "chair.obj")


def test_jobs_take_every_option_of_the_command_line(tmp_path):
    """precision, milestone guidance, goal source, foot clean-up and a start pose, as in generate."""
    from hoigen.data.skeleton import load_body_motion  # noqa: F401  (the start pose loader)
    from hoigen.pipeline.request import FIELDS

    line = {
        "object": "chair.obj", "precision": "fp32", "milestone_guidance": 1.0, "goal_source": "geometric",
        "foot_cleanup": True, "hold_seconds": 1.5, "goal": [0, 0.5, 0, 180],
    }  # fmt: skip
    path = tmp_path / "jobs.jsonl"
    path.write_text(json.dumps(line) + "\n")
    fields = read_jobs(path)[0].fields
    o = request_options({k: v for k, v in fields.items() if k != "object"})
    assert o["sampling"].precision == "fp32" and o["sampling"].milestone_guidance == 1.0
    assert o["goal_source"] == "geometric" and o["foot_cleanup"] is True and o["hold_seconds"] == 1.5
    assert o["goal"] == (0.0, 0.5, 0.0, 180.0)
    assert "start_pose" in FIELDS


@pytest.mark.parametrize(
    "line,match",
    [
        ("{not json", "not JSON"),
        ('{"start": [0, 3, 180]}', "needs an object"),
        ('{"object": "x.obj", "samples": 0}', "samples must be a whole number >= 1"),
        ('{"object": "x.obj", "start": [0, 3]}', "start must be 3 comma-separated numbers"),
        ('{"object": "x.obj", "steps": 0}', r"steps must be a whole number in \[1, 1000\]"),
        ('{"object": "x.obj", "precision": "fp8"}', "precision must be one of"),
        ('{"object": "x.obj", "foot_cleanup": "yes"}', "foot_cleanup must be true or false"),
        ('{"object": "x.obj", "colour": "red"}', "unknown keys colour"),
        ('{"object": "x.obj", "id": "../up"}', "not a plain folder name"),
        ('{"object": "x.obj", "action": "fly"}', "unknown action"),
    ],
)
def test_bad_lines_name_the_file_and_line(tmp_path, line, match):
    path = tmp_path / "jobs.jsonl"
    path.write_text('{"object": "x.obj"}\n' + line + "\n")
    with pytest.raises(HoigenError, match=match) as e:
        read_jobs(path)
    assert f"{path}:2" in str(e.value) and "\n" not in str(e.value)


def test_repeated_ids_refused(tmp_path):
    path = tmp_path / "jobs.jsonl"
    path.write_text('{"object": "x.obj", "id": "a"}\n{"object": "y.obj", "id": "a"}\n')
    with pytest.raises(HoigenError, match="repeats line 1"):
        read_jobs(path)


def test_resumes_and_leaves_no_partial_folders(tiny_weights, jobs_file, tmp_path):
    out = tmp_path / "out"
    first = run_jobs(jobs_file, out, tiny_weights, "cpu", progress=False)
    assert first["generated"] == 3 and first["skipped_done"] == 0
    assert sorted(p.name for p in out.iterdir()) == ["a", "c", "job_00002"]  # no .partial folders left
    assert json.loads((out / "c" / "summary.json").read_text())["end"] == [0.0, -3.0, 0.0]
    before = (out / "a" / "sample_0.npz").stat().st_mtime_ns
    (out / "job_00002" / "summary.json").unlink()  # as if killed before the job's folder was complete
    again = run_jobs(jobs_file, out, tiny_weights, "cpu", progress=False)
    assert again["generated"] == 1 and again["skipped_done"] == 2
    assert (out / "a" / "sample_0.npz").stat().st_mtime_ns == before


def test_a_job_folder_with_the_users_files_is_refused_not_emptied(tiny_weights, jobs_file, tmp_path):
    out = tmp_path / "out"
    (out / "a").mkdir(parents=True)
    (out / "a" / "notes.txt").write_text("mine")  # no summary.json: the job is not done
    with pytest.raises(HoigenError, match="notes.txt") as e:
        run_jobs(jobs_file, out, tiny_weights, "cpu", progress=False)
    assert str(out / "a") in str(e.value) and (out / "a" / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["a"]  # and no temporary folders left


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_two_processes_share_the_jobs_and_match_one(tiny_weights, jobs_file, tmp_path):
    one = tmp_path / "one"
    run_jobs(jobs_file, one, tiny_weights, "cpu", progress=False)
    two = tmp_path / "two"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29541"]
    cmd += ["-m", "hoigen.cli", "generate", "--jobs", str(jobs_file), "--out", str(two)]
    cmd += ["--weights", str(tiny_weights), "--device", "cpu"]
    r = subprocess.run(
        cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, timeout=300
    )
    assert r.returncode == 0, r.stderr[-2000:]
    ranks = [json.loads(block) for block in r.stdout.replace("}\n{", "}\n\n{").split("\n\n") if block.strip()]
    assert sorted((x["rank"], x["generated"]) for x in ranks) == [(0, 2), (1, 1)]
    for job in ("a", "job_00002", "c"):
        with np.load(one / job / "sample_0.npz") as a, np.load(two / job / "sample_0.npz") as b:
            assert all(np.array_equal(a[k], b[k]) for k in a.files)
