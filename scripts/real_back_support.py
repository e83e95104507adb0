"""When does a real sit lean on its object? The SAMP clips' seated torso pitch beside how far their back
is from the object, the evidence for ``hoigen.pipeline.engine.back_support``.

Per sit clip, over its hold (``hoigen.pipeline.plausibility.held_frames``, every 10th frame, medians):
the torso pitch (pelvis -> neck from vertical along the root's heading, negative leaning back) and the
distance from the object of the three back points (``back_support.BACK``: ``BACK_DEPTH`` behind the
spine2, spine3 and neck joints, on the side facing down), with the object's signed distance field.

Usage: python scripts/real_back_support.py [--data ../shared/data/samp]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hoigen.data.clips import SIT
from hoigen.data.skeleton import NECK, PELVIS
from hoigen.eval.protocol import load_case
from hoigen.geometry.object_field import ObjectField
from hoigen.pipeline.engine import back_support as B
from hoigen.pipeline.plausibility import held_frames


def clip_row(folder: Path) -> tuple[str, float, np.ndarray] | None:
    """(category, pitch in degrees, back distances (3,) m) of a sit clip's hold; None for a lie."""
    case = load_case(folder)
    if case.action != "sit":
        return None
    mesh = case.mesh_local.copy()
    mesh.apply_transform(case.placement)
    field = ObjectField(mesh, case.placement)
    held = held_frames(case.gt, SIT)[::10]
    rows = []
    for p, r in zip(np.asarray(case.gt.positions)[held], case.gt.root[held], strict=True):
        f = np.array([r[2], 0.0, r[3]]) / np.hypot(r[2], r[3])
        t = p[NECK] - p[PELVIS]
        pitch = np.degrees(np.arctan2(t @ f, t[1]))
        a = t / np.linalg.norm(t)
        down = np.array([0.0, -1.0, 0.0]) + a[1] * a  # -up less its part along the torso
        back = p[B.BACK] + B.BACK_DEPTH * down / max(np.linalg.norm(down), 1e-9)
        rows.append((pitch, *field.distance(back)))
    med = np.median(np.array(rows), axis=0)
    category = json.loads((folder / "meta.json").read_text()).get("category", "")
    return category, float(med[0]), med[1:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/samp", help="the SAMP clip folders")
    args = ap.parse_args()
    print("| clip | category | torso pitch (deg) | back from the object (cm): spine2, spine3, neck |")
    print("|---|---|---|---|")
    leaning_back = []
    for meta in sorted(Path(args.data).glob("*/meta.json")):
        row = clip_row(meta.parent)
        if row is None:
            continue
        cat, pitch, back = row
        leaning_back.append((pitch, float(back.min())))
        print(f"| {meta.parent.name} | {cat} | {pitch:.1f} | {', '.join(f'{100 * d:.1f}' for d in back)} |")
    lb = np.array(leaning_back)
    deep = lb[lb[:, 0] < -25.0]
    free = lb[(lb[:, 0] < 0.0) & (lb[:, 1] > 0.10)]
    print(f"\n{len(lb)} sits. Leaning back more than 25 degrees: {len(deep)}; their back within "
          f"{100 * B.TOUCH:.0f} cm of the object: {int((deep[:, 1] <= B.TOUCH).sum())}, within 6 cm: "
          f"{int((deep[:, 1] <= 0.06).sum())} (farthest {100 * deep[:, 1].max():.1f} cm). Leaning back "
          f"with the back more than 10 cm from the object: {len(free)}, at most {-free[:, 0].min():.1f} "
          f"degrees back, {int((free[:, 0] < -15.0).sum())} of them more than 15.")  # fmt: skip


if __name__ == "__main__":
    main()
