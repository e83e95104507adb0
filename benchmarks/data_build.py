"""``hoigen data build`` over a folder of clips, cold (empty cache) and warm (cache hit).

Usage: python benchmarks/data_build.py [SAMP_DIR] [--runs 3] [--jobs 2]. Prints the median and all
runs of each, with the machine. Not a test.
"""

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(data: Path, out: Path, jobs: int) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "hoigen.cli",
            "data",
            "build",
            "--data",
            str(data),
            "--out",
            str(out),
            "--jobs",
            str(jobs),
            "--quiet",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser()
    p.add_argument(
        "data", type=Path, nargs="?", default=Path(__file__).resolve().parents[2] / "shared/data/samp"
    )
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--jobs", type=int, default=2)
    a = p.parse_args()
    cold, warm = [], []
    for _ in range(a.runs):
        out = Path(tempfile.mkdtemp(prefix="hoigen-bench-"))
        try:
            cold.append(run(a.data, out, a.jobs))
            warm.append(run(a.data, out, a.jobs))
        finally:
            shutil.rmtree(out, ignore_errors=True)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; data {a.data}; jobs {a.jobs}")
    print(f"{'':6s} {'median s':>9s}  runs")
    for name, v in (("cold", cold), ("warm", warm)):
        print(f"{name:6s} {statistics.median(v):9.2f}  " + ", ".join(f"{x:.2f}" for x in v))


if __name__ == "__main__":
    main()
