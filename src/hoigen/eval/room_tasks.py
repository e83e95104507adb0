"""Generation in merged rooms: tasks on the seats and beds found in one unsegmented mesh.

The rooms are the detection benchmark's (``hoigen.eval.rooms.build_room``: annotated furniture, a
table with a chair pushed under it, a shelf and walls, merged into one mesh and written as a PLY).
Per room, one task: the action of its first annotated piece, ``ACTION@X,Z`` at that piece's first
annotated goal (so the task takes the found affordance nearest the annotation), through the same
request builder as ``hoigen generate --room`` (``hoigen.pipeline.room``); a start and an end drawn
on the room's walkable floor (seeded), each at least ``MIN_DISTANCE`` from the goal.

Per sample:
- success: the interaction reached and left (labels, method_spec 3.3) with the pelvis within 30 cm of
  the found goal at its closest (``eval.scenes``'s definition);
- non-target penetration: % of frames with a body point (joints and bone points) more than 2 cm
  inside the rest of the room (every other piece, the walls; ``hoigen.eval.body.penetration``);
- flagged: % of samples failing a plausibility check (``hoigen.pipeline.plausibility``: a pop, no sit
  or lie, walking through the target), as the unseen-furniture benchmark counts them;
- the found goal's distance to the annotation (cm, horizontal), which says whether the task took the
  annotated seat.
Means over rooms, with 95 % bootstrap intervals.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.eval.body import pe_re, penetration
from hoigen.eval.bootstrap import bootstrap_ci
from hoigen.eval.phases import success

METRICS = ("success", "nontarget_penetration", "flagged", "goal_offset_cm", "seconds")
SUCCESS_CM = 30.0
MIN_DISTANCE = 1.5  # metres from the goal to the start and to the end


def _ends(found, goal_xz: np.ndarray, rng) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """A start facing the goal and an end facing away, on the walkable floor, seeded."""
    floor = found.floor
    xz = floor.origin + np.argwhere(floor.walkable) * floor.cell
    far = xz[np.linalg.norm(xz - goal_xz, axis=1) >= MIN_DISTANCE]
    if len(far) < 2:
        raise HoigenError("the room has no walkable floor 1.5 m from the goal")
    a, b = far[rng.choice(len(far), 2, replace=False)]
    to, away = goal_xz - a, b - goal_xz
    yaw = lambda d: round(float(np.degrees(np.arctan2(d[0], d[1]))), 1)  # noqa: E731
    return (round(float(a[0]), 3), round(float(a[1]), 3), yaw(to)), (
        round(float(b[0]), 3),
        round(float(b[1]), 3),
        yaw(away),
    )


def run_room(path: Path, truth: dict, weights, samples: int, seed: int) -> dict:
    """The measures of one room file whose first annotated goal is ``truth``, averaged over samples."""
    from hoigen.geometry.scene_field import SceneField
    from hoigen.pipeline.generate import generate, prepare
    from hoigen.pipeline.request import build_request
    from hoigen.pipeline.room import read_plan

    x, z = truth["position"][[0, 2]]
    task = f"{truth['action']}@{x:.3f},{z:.3f}"
    plan = read_plan(path, [task])  # once for the ends (the request reads it again, as a user's would)
    goal = plan.chosen[0]
    start, end = _ends(plan.found, goal.position[[0, 2]], np.random.default_rng(seed))
    fields = {"room": str(path), "tasks": [task], "start": list(start), "end": list(end), "samples": samples}
    req = build_request({**fields, "seed": seed})
    prepared = prepare(req)
    t0 = time.perf_counter()
    res = generate(req, weights, prepared)
    seconds = (time.perf_counter() - t0) / samples
    sc = prepared.scene
    j = sc.index(req.tasks[0][1])
    others = SceneField(
        [f for i, f in enumerate(sc.field.fields) if i != j], [n for n in sc.names if n != sc.names[j]]
    )
    rows = []
    for seq, g, failed in zip(res.sequences, res.task_goals[0], res.checks, strict=True):
        pe, _ = pe_re(seq, g.position, g.forward)
        rows.append({
            "success": 100.0 * float(success(seq.labels) and pe <= SUCCESS_CM),
            "nontarget_penetration": penetration(seq, others).ratio,
            "flagged": 100.0 * float(bool(failed)),
        })  # fmt: skip
    offset = 100.0 * float(np.linalg.norm(goal.position[[0, 2]] - np.asarray(truth["position"])[[0, 2]]))
    out = {k: float(np.mean([r[k] for r in rows])) for k in ("success", "nontarget_penetration", "flagged")}
    flags = sorted({f for c in res.checks for f in c})
    return {**out, "goal_offset_cm": offset, "seconds": seconds, "task": task, "affordance": goal.number,
            "category": truth["category"], "split": truth["split"], "failed_checks": flags}  # fmt: skip


def evaluate_room_tasks(objects_dir: Path, out: Path, n: int, weights, samples: int = 2, seed: int = 0,
                        progress: bool = True) -> dict:  # fmt: skip
    """``n`` rooms (seeds seed .. seed + n - 1): one task each; writes ``out``/room_tasks.md and
    summary.json."""
    from hoigen.eval.rooms import build_room, catalogue, variant_file
    from hoigen.io.atomic import atomic_write

    if n < 1:
        raise HoigenError(f"--room-tasks must be at least 1, got {n}")
    furniture, meshes = catalogue(objects_dir), {}
    out.mkdir(parents=True, exist_ok=True)
    per_room, t0 = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            room = build_room(seed + i, furniture, meshes)
            if not room.truth:
                continue
            path = variant_file(room, "base", Path(tmp))
            r = {"seed": room.seed, **run_room(path, room.truth[0], weights, samples, seed + i)}
            per_room.append(r)
            if progress:
                print(f"room {i + 1}/{n} ({r['task']} -> {r['affordance']}): success {r['success']:.0f} %, "
                      f"non-target pen {r['nontarget_penetration']:.2f} %, flagged {r['flagged']:.0f} % "
                      f"{r['failed_checks']}", flush=True)  # fmt: skip
    report = {
        "rooms": len(per_room), "samples_per_room": samples, "seed": seed,
        "metrics": {k: {"mean": float(np.mean([r[k] for r in per_room])),
                        "ci": bootstrap_ci([r[k] for r in per_room])} for k in METRICS},
        "seconds_total": round(time.perf_counter() - t0, 1),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores",
        "per_room": per_room,
    }  # fmt: skip
    with atomic_write(out / "summary.json", "w") as f:
        f.write(json.dumps(report, indent=1))
    with atomic_write(out / "room_tasks.md", "w") as f:
        f.write(markdown(report))
    return report


def markdown(report: dict) -> str:
    names = {"success": "success %", "nontarget_penetration": "non-target penetration % of frames",
             "flagged": "flagged % of samples", "goal_offset_cm": "found goal to annotation, cm",
             "seconds": "seconds per sample"}  # fmt: skip
    lines = [
        f"# Generation in {report['rooms']} merged rooms ({report['samples_per_room']} samples each, "
        f"seed {report['seed']}; {report['machine']})",
        "",
        "| measure | mean | 95 % interval |",
        "|---|---|---|",
    ]
    for k in METRICS:
        m = report["metrics"][k]
        lines.append(f"| {names[k]} | {m['mean']:.2f} | {m['ci'][0]:.2f} - {m['ci'][1]:.2f} |")
    return "\n".join(lines) + "\n"
