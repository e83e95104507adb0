"""Measure the geometric goal finder against the annotated pelvis goals of the furniture folder.

    python scripts/eval_goal_finder.py [OBJECTS_DIR] [--json FILE] [--max-goals 8] [--only SUBSTRING]

For every object and every action among its goals, ``find_goals`` runs on ``object.obj`` (object frame)
and the returned goals are compared with the annotated ones:

* best: the (returned, annotated) pair of lowest cost = 3-D distance / 0.20 m + heading difference / 45 deg;
  its 3-D and horizontal position errors (cm) and heading error (deg);
* top-1: the first returned goal against its lowest-cost annotated goal;
* recall@k: the fraction of annotated goals within 20 cm (3-D) and 45 deg of one of the first k returned.

An object where the finder raises HoigenError counts as failed: recall 0, errors left out of the
medians and means (the failure count is printed). Rows: per category/action, overall, and overall
over the objects at real-world size (``metric_plausible``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.geometry.goal_finder import find_goals
from hoigen.io.mesh import load_mesh

REPO = Path(__file__).resolve().parents[1]
POS_TOL, ANGLE_TOL = 0.20, 45.0  # recall thresholds: metres, degrees
RECALL_K = (1, 3, 8)


def _heading_deg(f_pred: np.ndarray, f_true: np.ndarray) -> np.ndarray:
    """(m, 3), (n, 3) horizontal forwards -> (m, n) heading differences in degrees."""
    a = np.arctan2(f_pred[:, 0], f_pred[:, 2])[:, None] - np.arctan2(f_true[:, 0], f_true[:, 2])[None]
    return np.rad2deg(np.abs(np.angle(np.exp(1j * a))))


def score_object(pred_pos, pred_fwd, true_pos, true_fwd) -> dict:
    """Errors of one object/action: predictions (m, 3) x2 (best first), annotations (n, 3) x2."""
    d3 = np.linalg.norm(pred_pos[:, None] - true_pos[None], axis=-1)  # (m, n)
    dh = np.linalg.norm((pred_pos[:, None] - true_pos[None])[..., [0, 2]], axis=-1)
    ang = _heading_deg(pred_fwd, true_fwd)
    cost = d3 / POS_TOL + ang / ANGLE_TOL
    i, j = np.unravel_index(np.argmin(cost), cost.shape)
    j1 = int(np.argmin(cost[0]))
    hit = (d3 <= POS_TOL) & (ang <= ANGLE_TOL)  # (m, n)
    out = {
        "best_pos_cm": 100 * d3[i, j],
        "best_horiz_cm": 100 * dh[i, j],
        "best_heading_deg": ang[i, j],
        "top1_pos_cm": 100 * d3[0, j1],
        "top1_horiz_cm": 100 * dh[0, j1],
        "top1_heading_deg": ang[0, j1],
    }
    for k in RECALL_K:
        out[f"recall@{k}"] = float(hit[:k].any(axis=0).mean())
    return {k: float(v) for k, v in out.items()}


def evaluate(objects_dir: Path, max_goals: int, only: str | None) -> list[dict]:
    rows = json.loads((objects_dir / "index.json").read_text())["objects"]
    results = []
    for r in rows:
        if only and only not in r["name"]:
            continue
        meta = json.loads((objects_dir / r["name"] / "object.json").read_text())
        mesh = load_mesh(objects_dir / r["name"] / "object.obj")
        for action in sorted({g["action"] for g in meta["goals"]}):
            goals = [g for g in meta["goals"] if g["action"] == action]
            true_pos = np.array([g["pelvis_position"] for g in goals], float)
            true_fwd = np.array([g["pelvis_forward"] for g in goals], float)
            row = {
                "name": r["name"],
                "category": r["category"],
                "action": action,
                "goals": len(goals),
                "metric_plausible": bool(r.get("metric_plausible", True)),
            }
            t0 = time.perf_counter()
            try:
                found = find_goals(mesh, action, max_goals=max_goals)
            except HoigenError as exc:
                row.update(failed=str(exc), seconds=time.perf_counter() - t0)
                row.update({f"recall@{k}": 0.0 for k in RECALL_K})
                results.append(row)
                continue
            row["seconds"] = time.perf_counter() - t0
            pred_pos = np.array([g.position for g in found])
            pred_fwd = np.array([g.forward for g in found])
            row.update(score_object(pred_pos, pred_fwd, true_pos, true_fwd), returned=len(found))
            row["top1"] = {
                "position": pred_pos[0].round(4).tolist(),
                "forward": pred_fwd[0].round(4).tolist(),
            }
            results.append(row)
    return results


METRICS = ("best_pos_cm", "best_horiz_cm", "best_heading_deg", "top1_pos_cm", "top1_heading_deg")


def summarise(results: list[dict]) -> dict:
    """Median and mean of every metric, goal-weighted recall, failures and timing of a group of rows."""
    ok = [r for r in results if "failed" not in r]
    out = {
        "objects": len(results),
        "failed": len(results) - len(ok),
        "goals": int(sum(r["goals"] for r in results)),
    }
    for m in METRICS:
        v = np.array([r[m] for r in ok], float)
        out[m] = {
            "median": float(np.median(v)) if len(v) else None,
            "mean": float(np.mean(v)) if len(v) else None,
        }
    w = np.array([r["goals"] for r in results], float)
    for k in RECALL_K:
        out[f"recall@{k}"] = float(np.sum(w * [r[f"recall@{k}"] for r in results]) / max(w.sum(), 1))
    t = np.array([r["seconds"] for r in results], float)
    out["seconds"] = {"median": float(np.median(t)), "max": float(np.max(t))}
    return out


def machine() -> str:
    return (
        f"{platform.node()} {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    ).replace("  ", " ")


def print_table(summary: dict[str, dict], out=sys.stdout) -> None:
    head = (
        f"{'group':<22}{'obj':>4}{'fail':>5}{'goals':>6}  {'best pos cm':>12}{'best hz cm':>12}"
        f"{'best hd deg':>12}  {'top1 pos cm':>12}{'top1 hd deg':>12}  "
        + "".join(f"{'R@' + str(k):>6}" for k in RECALL_K)
        + f"{'s/obj':>7}"
    )
    print(head, file=out)
    print("  (errors: median / mean)", file=out)
    for name, s in summary.items():

        def mm(m, s=s):
            v = s[m]
            return "-".rjust(12) if v["median"] is None else f"{v['median']:5.1f}/{v['mean']:5.1f}".rjust(12)

        print(
            f"{name:<22}{s['objects']:>4}{s['failed']:>5}{s['goals']:>6}  {mm('best_pos_cm')}"
            f"{mm('best_horiz_cm')}{mm('best_heading_deg')}  {mm('top1_pos_cm')}{mm('top1_heading_deg')}  "
            + "".join(f"{s[f'recall@{k}']:6.2f}" for k in RECALL_K)
            + f"{s['seconds']['median']:7.2f}",
            file=out,
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("objects_dir", nargs="?", type=Path, default=REPO.parent / "shared" / "data" / "objects")
    ap.add_argument("--json", type=Path, help="write the per-object rows and the summary here")
    ap.add_argument("--max-goals", type=int, default=8)
    ap.add_argument("--only", help="only objects whose name contains this")
    args = ap.parse_args(argv)
    if not (args.objects_dir / "index.json").exists():
        print(f"{args.objects_dir}: not a furniture folder (no index.json)", file=sys.stderr)
        return 2
    results = evaluate(args.objects_dir, args.max_goals, args.only)
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(f"{r['category']}/{r['action']}", []).append(r)
    summary = {k: summarise(v) for k, v in sorted(groups.items())}
    summary["overall"] = summarise(results)
    metric = [r for r in results if r["metric_plausible"]]
    if metric and len(metric) < len(results):
        summary["overall (real size)"] = summarise(metric)
    print(f"goal finder on {args.objects_dir} ({len(results)} object/action pairs); machine: {machine()}")
    print_table(summary)
    for r in results:
        if "failed" in r:
            print(f"  failed: {r['name']} {r['action']}: {r['failed'][:120]}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "machine": machine(),
                    "objects_dir": str(args.objects_dir),
                    "max_goals": args.max_goals,
                    "summary": summary,
                    "objects": results,
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
