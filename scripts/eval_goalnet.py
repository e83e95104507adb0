"""GoalNet against the geometric goal finder on the held-out furniture (``hoigen.data.goals.is_heldout``).

For each held-out object with sit goals: the first plausible GoalNet sample (as ``--goal-source
auto`` uses it) and the finder's top goal, each against the nearest annotated goal: position error
(cm, 3D) and heading error (degrees); plus recall@8 (annotated goals within 20 cm and 45 degrees of
one of 8 returned goals). Usage: python scripts/eval_goalnet.py WEIGHTS [OBJECTS_DIR] [--json FILE]
"""

import argparse
import json
import platform
from pathlib import Path

import numpy as np
import torch

from hoigen.data.goals import is_heldout
from hoigen.geometry.object_field import ObjectField
from hoigen.io.mesh import load_mesh
from hoigen.models.weights import load_weights
from hoigen.pipeline.engine.goal import geometric_goals, goalnet_goals, plausible


def errors(goals, annotated):
    """Per returned goal: (position cm, heading deg) to its nearest annotated goal."""
    out = []
    for g in goals:
        d = [np.linalg.norm(g.position - a[0]) * 100 for a in annotated]
        i = int(np.argmin(d))
        cos = np.clip(np.dot(g.forward, annotated[i][1]), -1, 1)
        out.append((d[i], float(np.degrees(np.arccos(cos)))))
    return out


def recall(goals, annotated):
    hit = 0
    for p, f in annotated:
        hit += any(
            np.linalg.norm(g.position - p) < 0.2 and np.dot(g.forward, f) > np.cos(np.radians(45))
            for g in goals
        )
    return hit / len(annotated)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("weights", type=Path)
    p.add_argument(
        "objects", type=Path, nargs="?", default=Path(__file__).resolve().parents[2] / "shared/data/objects"
    )
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    w = load_weights(a.weights)
    gen = torch.Generator().manual_seed(0)
    rows = {"goalnet": [], "geometric": []}
    index = json.loads((a.objects / "index.json").read_text())["objects"]
    for r in index:
        if not is_heldout(r["name"]) or "sit" not in r["actions"] or not r.get("metric_plausible", True):
            continue
        folder = a.objects / r["name"]
        meta = json.loads((folder / "object.json").read_text())
        ann = [
            (
                np.array(g["pelvis_position"]),
                np.array(g["pelvis_forward"]) / np.linalg.norm(g["pelvis_forward"]),
            )
            for g in meta["goals"]
            if g["action"] == "sit"
        ]
        mesh = load_mesh(folder / "object.obj")
        field = ObjectField(mesh, None)
        net = goalnet_goals(w, field, 32, gen)
        net_ok = [g for g in net if plausible(field, g.position)] or net
        try:
            geo = geometric_goals(mesh, field, "sit")
        except Exception:  # noqa: BLE001 - a failure of the finder counts as a miss
            geo = []
        for name, goals in (("goalnet", net_ok[:8]), ("geometric", geo[:8])):
            if not goals:
                rows[name].append(
                    {"object": r["name"], "top1_cm": np.nan, "top1_deg": np.nan, "recall8": 0.0}
                )
                continue
            e = errors(goals[:1], ann)[0]
            rows[name].append(
                {"object": r["name"], "top1_cm": e[0], "top1_deg": e[1], "recall8": recall(goals, ann)}
            )
    print(f"machine: {platform.machine()} CPU; held-out objects with sit goals: {len(rows['goalnet'])}")
    head = ("source", "top-1 pos cm (median/mean)", "top-1 heading deg (median)", "recall@8")
    print(f"{head[0]:10s} {head[1]:>28s} {head[2]:>28s} {head[3]:>9s}")
    summary = {}
    for name, rr in rows.items():
        cm = np.array([x["top1_cm"] for x in rr], float)
        deg = np.array([x["top1_deg"] for x in rr], float)
        rec = np.mean([x["recall8"] for x in rr])
        summary[name] = {
            "top1_cm_median": float(np.nanmedian(cm)),
            "top1_cm_mean": float(np.nanmean(cm)),
            "top1_deg_median": float(np.nanmedian(deg)),
            "recall8": float(rec),
            "objects": len(rr),
        }
        med, mean, dmed = np.nanmedian(cm), np.nanmean(cm), np.nanmedian(deg)
        print(f"{name:10s} {med:13.1f} / {mean:6.1f} {dmed:28.1f} {rec:9.2f}")
    if a.json:
        a.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))


if __name__ == "__main__":
    main()
