"""Training throughput of every stage and preset: samples per second, median over timed steps.

Usage: python benchmarks/train_throughput.py CACHE [--presets tiny,cpu,paper] [--steps 8] [--device cpu]
Prints a table (machine named) and optionally writes JSON (--json FILE). Not a test.
"""

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch

from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.registry import spec
from hoigen.train.loop import _make_optimizer, batch_indices
from hoigen.train.presets import preset
from hoigen.train.stages import stage_data, stage_loss, to_torch


def machine() -> str:
    if torch.cuda.is_available():
        return torch.cuda.get_device_name(0)
    return (
        f"{platform.processor() or platform.machine()} CPU, {os.cpu_count()} cores, torch {torch.__version__}"
    )


def bench(stage, cache, preset_name, steps, device, run_dir):
    model_cfg, tc = preset(preset_name, stage)
    data = stage_data(stage, cache, run_dir, device)
    model = spec(stage).model_class(model_cfg).to(device).train()
    opt = _make_optimizer(model, tc)
    sched = DiffusionScheduler() if spec(stage).diffusion else None
    gen = torch.Generator(device=device).manual_seed(0)
    times = []
    for step in range(steps + 2):
        idx = batch_indices(0, step, data.num_samples, tc.batch_size)
        t0 = time.perf_counter()
        batch = to_torch(data.batch(idx), device)
        loss = stage_loss(stage, model, batch, sched, gen, step)["loss"]
        loss.backward()
        opt.step()
        opt.zero_grad()
        if device != "cpu":
            torch.cuda.synchronize()
        if step >= 2:
            times.append(time.perf_counter() - t0)
    n_params = sum(p.numel() for p in model.parameters())
    return {
        "batch": len(idx),
        "params": n_params,
        "samples_per_s": round(len(idx) / statistics.median(times), 1),
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("cache", type=Path)
    p.add_argument("--presets", default="tiny,cpu,paper")
    p.add_argument("--stages", default="goalpose-vqvae,milestone,milestone-pose,trajectory,motion")
    p.add_argument("--steps", type=int, default=8)
    p.add_argument("--device", default="cpu")
    p.add_argument("--run-dir", type=Path, default=None, help="needed for goalpose-prior (uses its VQ-VAE)")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    run_dir = a.run_dir or Path(tempfile.mkdtemp())
    rows = []
    print(f"machine: {machine()}, torch threads {torch.get_num_threads()}")
    print(f"{'stage':16s} {'preset':6s} {'batch':>6s} {'params':>10s} {'samples/s':>10s}")
    for stage in a.stages.split(","):
        for pr in a.presets.split(","):
            r = bench(stage, a.cache, pr, a.steps, a.device, run_dir)
            rows.append({"stage": stage, "preset": pr, **r})
            print(
                f"{stage:16s} {pr:6s} {r['batch']:6d} {r['params']:10d} {r['samples_per_s']:10.1f}",
                flush=True,
            )
    if a.json:
        a.json.write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
