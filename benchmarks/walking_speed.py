"""Walking speed of generated approaches against the start's distance (issue: duration ignores distance).

For each start distance (metres in front of the bundled chair, facing it) and each setting of
``walk_speeds``, K samples sit down on the chair; per sample the approach's root path length, its
duration, the mean speed over the frames labelled Walk and the fastest 1-s stretch. Prints a table
(medians over the samples) and the machine. ``--data`` first prints the same figures for the
approaches of the SAMP clips (start to the first frame after the walk that is not labelled Walk),
the speeds the motion stages learnt from.

    python benchmarks/walking_speed.py [--samples 10] [--distances 2,5,10,20,30] [--weights DIR]
        [--data ../shared/data/samp]
"""

from __future__ import annotations

import argparse
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np

from hoigen.data.clips import WALK, load_clip
from hoigen.data.features import root_from_joints
from hoigen.data.windows import FPS
from hoigen.diffusion import SamplingOptions
from hoigen.eval.body import foot_sliding
from hoigen.eval.gait import ankle_lift_cm
from hoigen.geometry.furniture import chair
from hoigen.io.mesh import placement_matrix
from hoigen.models.weights import load_weights
from hoigen.pipeline.generate import generate
from hoigen.pipeline.request import new_request, one_object


def approach_figures(seq) -> dict:
    """``path_figures`` of a generated approach, with its feet: foot sliding over the approach (the
    report's lower-foot metric, cm/frame) and the ankle lift of its walk frames (cm)."""
    a0, a1 = seq.phases["approach"]
    approach = replace(seq, phases={"approach": (a0, a1)})  # walk frames of the approach only
    return {
        **path_figures(seq.root[:, :2], np.asarray(seq.labels), a0, a1),
        "sliding": foot_sliding(seq, (a0, a1)),
        "ankle_lift": ankle_lift_cm(approach),
    }


def path_figures(xz: np.ndarray, labels: np.ndarray, a0: int, a1: int) -> dict:
    """Figures of the root path xz (T, 2) over frames a0..a1, labels (T,)."""
    xz = xz[a0 : a1 + 1]
    step = np.linalg.norm(np.diff(xz, axis=0), axis=1)  # (T - 1,) metres per frame
    walk = labels[a0:a1] == WALK
    second = np.convolve(step, np.ones(int(FPS)), mode="valid")  # metres in each 1-s stretch
    return {
        "seconds": (a1 - a0) / FPS,
        "path_m": float(step.sum()),
        "walk_speed": float(step[walk].mean() * FPS) if walk.any() else float("nan"),
        "peak_1s": float(second.max()) if len(second) else float("nan"),
    }


def data_approaches(data: Path) -> list[dict]:
    """path_figures of every SAMP clip's approach, with its straight distance ("start m")."""
    rows = []
    for folder in sorted(p for p in data.iterdir() if (p / "meta.json").exists()):
        clip = load_clip(folder)
        xz = root_from_joints(clip.motion.positions)[:, :2]
        walked = np.flatnonzero(clip.labels == WALK)
        if not len(walked):
            continue
        after = np.flatnonzero((clip.labels != WALK) & (np.arange(len(clip.labels)) > walked[0]))
        if not len(after):
            continue
        row = path_figures(xz, clip.labels, 0, int(after[0]))
        rows.append({"start_m": float(np.linalg.norm(xz[after[0]] - xz[0])), **row})
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10)
    p.add_argument("--distances", default="2,5,10,20,30")
    p.add_argument("--weights", default=None)
    p.add_argument("--data", type=Path, default=None, help="SAMP clip folders: print their approaches first")
    a = p.parse_args()
    w = load_weights(a.weights)
    mesh, _ = chair()
    print(f"machine: {platform.processor() or platform.machine()}; {a.samples} samples per row, medians")
    head = (("start m", 8), ("walk_speeds", 12), ("approach s", 10))
    head += (("path m", 7), ("walk m/s", 8), ("peak 1s", 8), ("sliding", 8), ("ankle cm", 8))
    print(" ".join(f"{name:>{width}s}" for name, width in head))
    if a.data is not None:
        rows = data_approaches(a.data)
        q = {k: np.percentile([r[k] for r in rows], [0, 50, 100]) for k in rows[0]}
        for name, i in (("min", 0), ("median", 1), ("max", 2)):
            print(
                f"{q['start_m'][i]:8.1f} {'data ' + name:>12s} {q['seconds'][i]:10.1f} {q['path_m'][i]:7.2f} "
                f"{q['walk_speed'][i]:8.2f} {q['peak_1s'][i]:8.2f}"
            )
        print(f"(data: {len(rows)} clip approaches; each column's own min / median / max)")
    for d in (float(x) for x in a.distances.split(",")):
        for speeds in (None, SamplingOptions.walk_speeds):
            req = new_request(
                one_object(mesh, placement_matrix(0.0, 0.0, 0.0), "sit", None),
                start=(0.0, d, 180.0),
                samples=a.samples,
                sampling=SamplingOptions(seed=1, walk_speeds=speeds),
            )
            rows = [approach_figures(s) for s in generate(req, w).sequences]
            med = {k: float(np.nanmedian([r[k] for r in rows])) for k in rows[0]}
            label = "none" if speeds is None else f"{speeds[0]}-{speeds[1]}"
            print(
                f"{d:8.1f} {label:>12s} {med['seconds']:10.1f} {med['path_m']:7.2f} "
                f"{med['walk_speed']:8.2f} {med['peak_1s']:8.2f} {med['sliding']:8.3f} "
                f"{med['ankle_lift']:8.2f}"
            )


if __name__ == "__main__":
    main()
