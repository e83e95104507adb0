"""``hoigen bench``: seconds per stage for one 720-frame interaction and for a batch of 10.

The scene is fixed: the bundled chair, a start 3 m away, sit, hold, leave to an end point; the
milestone counts are forced (6 and 6) and the hold set so that every sample has exactly 720 frames
(301 approach + 119 hold + 300 leave). Each setting runs once to warm up, then ``runs`` times; the
table shows medians. The reference's 250 DDIM steps run in the same process, so their ratio to the
default holds on a noisy machine.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import time
from dataclasses import replace
from pathlib import Path

import torch

from hoigen.diffusion import SamplingOptions

FRAMES = 720
APPROACH_N, LEAVE_N = 6, 6
HOLD_FRAMES = FRAMES - (APPROACH_N - 1) * 60 - 1 - (LEAVE_N - 1) * 60  # 119


def machine() -> str:
    if torch.cuda.is_available():
        return f"{torch.cuda.get_device_name(0)}, torch {torch.__version__}"
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, torch {torch.__version__} ({torch.get_num_threads()} threads)"


def _request(samples: int, options: SamplingOptions):
    from hoigen.data.windows import FPS
    from hoigen.geometry.furniture import chair
    from hoigen.io.mesh import placement_matrix
    from hoigen.pipeline.request import new_request, one_object

    mesh, _ = chair()
    return new_request(
        one_object(mesh, placement_matrix(0.0, 0.0, 0.0), "sit", None),
        start=(0.4, 3.0, 190.0),
        end=(2.5, 2.5, 60.0),
        samples=samples,
        hold_seconds=HOLD_FRAMES / FPS,
        milestones=(APPROACH_N, LEAVE_N),
        sampling=options,
    )


def _time(weights, samples: int, options: SamplingOptions, runs: int) -> dict:
    """Medians over ``runs`` generations (seeds 1..runs) after a warm-up (seed 0)."""
    from hoigen.pipeline.generate import generate

    generate(_request(samples, replace(options, seed=0)), weights)  # warm-up
    results = [generate(_request(samples, replace(options, seed=r + 1)), weights) for r in range(runs)]
    frames = {s.num_frames for res in results for s in res.sequences}
    assert frames == {FRAMES}, frames
    stages = sorted({k for res in results for k in res.seconds if k != "total"})
    return {
        "steps": options.steps,
        "samples": samples,
        "total_s": round(statistics.median(r.seconds["total"] for r in results), 4),
        "stages_s": {k: round(statistics.median(r.seconds.get(k, 0.0) for r in results), 4) for k in stages},
    }


def run_bench(
    weights_dir: Path | None,
    options: SamplingOptions | None = None,
    runs: int = 5,
    reference_steps: int = 250,
    device: str = "cpu",
) -> dict:
    """Time the default sampling (``options``), a batch of 10 and ``reference_steps`` DDIM steps."""
    from hoigen.diffusion.sampling import use_bf16
    from hoigen.models.weights import load_weights

    options = options or SamplingOptions()
    w = load_weights(weights_dir, device=device)
    bf16 = use_bf16(options.precision, w.device)
    out = {"machine": machine(), "frames": FRAMES, "runs": runs, "precision": "bf16" if bf16 else "fp32"}
    out["default"] = _time(w, 1, options, runs)
    out["batch10"] = _time(w, 10, options, runs)
    out["reference_250"] = _time(w, 1, replace(options, steps=reference_steps), runs)
    out["speedup_vs_250"] = round(out["reference_250"]["total_s"] / out["default"]["total_s"], 2)
    out["batch10_over_single"] = round(out["batch10"]["total_s"] / out["default"]["total_s"], 2)
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    return out


SCENE_TASKS = (("sit", "chair"), ("lie", "bed"))  # in the bundled 6-object room


def run_scene_bench(weights_dir: Path | None, options: SamplingOptions | None = None, runs: int = 5,
                    device: str = "cpu") -> dict:  # fmt: skip
    """Seconds for one sample of a two-task chain in the bundled room (sit on the chair, lie on the
    bed, walk to the end): reading the scene, its checks and fields (cached on disk after the
    warm-up run, as they are for a user's second run), and generation; medians of ``runs``."""
    from importlib.resources import files

    from hoigen.io.scene import read_scene
    from hoigen.models.weights import load_weights
    from hoigen.pipeline.generate import generate, prepare
    from hoigen.pipeline.request import new_request

    options = options or SamplingOptions()
    w = load_weights(weights_dir, device=device)
    path = files("hoigen") / "assets" / "room" / "room.json"
    results = []
    for r in range(runs + 1):  # run 0 warms up (and fills the field cache)
        t0 = time.perf_counter()
        sf = read_scene(str(path))
        req = new_request(sf, SCENE_TASKS, start=sf.start, end=sf.end, samples=1,
                          sampling=replace(options, seed=r))  # fmt: skip
        res = generate(req, w, prepare(req))
        res.seconds["total"] = time.perf_counter() - t0
        if r:
            results.append((res, res.sequences[0].num_frames))
    stages = sorted({k for res, _ in results for k in res.seconds if k != "total"})
    return {
        "machine": machine(),
        "runs": runs,
        "objects": len(sf.objects) + len(sf.walls),
        "tasks": [f"{a}:{n}" for a, n in SCENE_TASKS],
        "frames": int(statistics.median(f for _, f in results)),
        "total_s": round(statistics.median(res.seconds["total"] for res, _ in results), 4),
        "stages_s": {
            k: round(statistics.median(res.seconds.get(k, 0.0) for res, _ in results), 4) for k in stages
        },
    }


def format_scene_table(b: dict) -> str:
    lines = [
        f"machine: {b['machine']}",
        f"bundled room ({b['objects']} objects and walls), tasks {', '.join(b['tasks'])}, one sample of "
        f"median {b['frames']} frames, median of {b['runs']} runs",
    ]
    lines += [f"  {k:16s} {v:8.3f} s" for k, v in b["stages_s"].items()]
    lines.append(f"  {'total':16s} {b['total_s']:8.3f} s  (scene file to motion)")
    return "\n".join(lines)


def format_table(b: dict) -> str:
    rows = [("default", b["default"]), ("batch10", b["batch10"]), ("reference_250", b["reference_250"])]
    stages = list(b["default"]["stages_s"])
    head = (
        f"{'setting':14s} {'K':>3s} {'steps':>5s} "
        + " ".join(f"{s[:12]:>12s}" for s in stages)
        + f" {'total':>8s}"
    )
    from hoigen.diffusion.sampling import BF16_MIN_TOKENS

    precision = f"bf16 on calls of >= {BF16_MIN_TOKENS} tokens" if b.get("precision") == "bf16" else "fp32"
    lines = [
        f"machine: {b['machine']}",
        f"{b['frames']} frames per sample, {precision}, median of {b['runs']} runs",
        head,
    ]
    for name, r in rows:
        lines.append(
            f"{name:14s} {r['samples']:3d} {r['steps']:5d} "
            + " ".join(f"{r['stages_s'].get(s, 0.0):12.3f}" for s in stages)
            + f" {r['total_s']:8.3f}"
        )
    lines.append(
        f"250-step / default: {b['speedup_vs_250']}x; batch of 10 / one: {b['batch10_over_single']}x; "
        f"peak RSS {b['peak_rss_mb']} MB"
    )
    return "\n".join(lines)


def write_json(b: dict, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(b, indent=1))
    os.replace(tmp, path)
