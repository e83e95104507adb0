"""Run fixed-seed generations (the demo, the demo's scene, a two-line jobs file) into a folder and
compare them with an earlier run's folder, file by file: npz arrays, BVH and OBJ text, GLB bytes,
summary.json less its timing fields (``seconds``), and the data a viewer.html embeds (its
``hoigen-data`` JSON: every number it draws); the page's script is code, not output, and is said
apart when it differs (``page script changed``).

    python scripts/compare_outputs.py run OUT [--jobs JOBS.jsonl]
    python scripts/compare_outputs.py compare REFERENCE OUT

Why: a refactor must leave every command's output unchanged to the bit.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

DEMO = ["--seed", "0", "--samples", "2", "--steps", "10"]


def run(out: Path, jobs: str | None) -> None:
    hoigen = [sys.executable, "-m", "hoigen.cli"]
    subprocess.run([*hoigen, "demo", *DEMO, "--out", str(out / "demo")], check=True)
    subprocess.run([*hoigen, "demo", "--scene", *DEMO, "--out", str(out / "scene")], check=True)
    if jobs:
        subprocess.run([*hoigen, "generate", "--jobs", jobs, "--out", str(out / "jobs")], check=True)


def _summary(path: Path) -> dict:
    s = json.loads(path.read_text())
    s.pop("seconds", None)
    return s


def _viewer_data(path: Path) -> str:
    page = path.read_text(encoding="utf-8")
    return re.search(r'id="hoigen-data">(.*?)</script>', page, re.S).group(1)


def same(a: Path, b: Path) -> bool:
    if a.name == "viewer.html":
        if a.read_bytes() != b.read_bytes():
            print("page script changed:", b)
        return _viewer_data(a) == _viewer_data(b)
    if a.name.endswith(".npz"):
        x, y = np.load(a), np.load(b)
        return sorted(x.files) == sorted(y.files) and all(np.array_equal(x[k], y[k]) for k in x.files)
    if a.name == "summary.json":
        return _summary(a) == _summary(b)
    return a.read_bytes() == b.read_bytes()


def compare(ref: Path, out: Path) -> int:
    names = sorted({p.relative_to(ref) for p in ref.rglob("*") if p.is_file()})
    mine = sorted({p.relative_to(out) for p in out.rglob("*") if p.is_file()})
    bad = [str(n) for n in names if n not in mine or not same(ref / n, out / n)]
    bad += [f"{n} (new)" for n in mine if n not in names]
    for n in bad:
        print("differs:", n)
    print(f"{len(names) - len(bad)} of {len(names)} files the same")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1] == "run":
        jobs = sys.argv[sys.argv.index("--jobs") + 1] if "--jobs" in sys.argv else None
        run(Path(sys.argv[2]), jobs)
    else:
        sys.exit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
