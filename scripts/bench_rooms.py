"""Speed of reading a room and finding its seats and beds, on a room of about 1,000,000 faces.

    python scripts/bench_rooms.py [OBJECTS_DIR] [--seed 1] [--faces 1000000] [--runs 5] [--json FILE]

The room is the detection benchmark's (``hoigen.eval.rooms.build_room``), subdivided until its
triangles are small enough to make ``--faces`` faces within 10 % (a scan's density: 2-5 cm edges),
written as a binary PLY without normals. Each run times ``read_room`` (parse + frame detection + the world
transform) and ``find_affordances`` (the whole search); the table gives medians and the extremes.
The bar of issue 29: finding the affordances of a 1,000,000-face room in at most 3 s on the 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from hoigen.eval.rooms import build_room, catalogue
from hoigen.geometry.affordances import find_affordances
from hoigen.io.room import read_room

REPO = Path(__file__).resolve().parents[1]


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("objects", nargs="?", default=str(REPO.parent / "shared" / "data" / "objects"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--faces", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    import trimesh

    room = build_room(args.seed, catalogue(Path(args.objects)), {})
    mesh = trimesh.Trimesh(room.vertices, room.faces, process=False)
    # the largest edge that gives --faces (within 10 %), by bisection on its logarithm: the count jumps
    # with the halvings of the furniture's triangles
    lo, hi = 0.2 * float(np.sqrt(mesh.area / args.faces)), 5.0 * float(np.sqrt(mesh.area / args.faces))
    for _ in range(12):
        edge = float(np.sqrt(lo * hi))
        v, f = trimesh.remesh.subdivide_to_size(room.vertices, room.faces, max_edge=edge)
        if len(f) > 1.1 * args.faces:
            lo = edge
        elif len(f) < 0.9 * args.faces:
            hi = edge
        else:
            break
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "room_1m.ply"
        dense = trimesh.Trimesh(v, f, process=False)
        path.write_bytes(trimesh.exchange.ply.export_ply(dense, encoding="binary", include_attributes=False))
        read_s, find_s = [], []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            r = read_room(path)
            t1 = time.perf_counter()
            found = find_affordances(r.vertices, r.faces)
            t2 = time.perf_counter()
            read_s.append(t1 - t0)
            find_s.append(t2 - t1)
    machine = (
        f"{_cpu()}, {os.cpu_count()} CPU cores (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '-')})"
    )
    rows = [("read_room (parse + detect frame)", read_s), ("find_affordances", find_s),
            ("read + find", [a + b for a, b in zip(read_s, find_s, strict=True)])]  # fmt: skip
    print(f"# Room speed: {len(f):,} faces, {len(v):,} vertices, {args.runs} runs; {machine}")
    print(f"# {r.describe()}; {len(found.items)} affordances on {len(found.pieces)} pieces")
    print("| step | median s | min s | max s |")
    print("|---|---|---|---|")
    for name, s in rows:
        print(f"| {name} | {np.median(s):.2f} | {min(s):.2f} | {max(s):.2f} |")
    if args.json:
        doc = {"faces": len(f), "machine": machine, "runs": args.runs, "read_s": read_s, "find_s": find_s,
               "affordances": len(found.items)}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
