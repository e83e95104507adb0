"""Generation in merged rooms: tasks on the seats and beds found in one unsegmented mesh, against the
same rooms given segmented.

The rooms are the detection benchmark's (``hoigen.eval.rooms.build_room``: annotated furniture, a
table with a chair pushed under it, a shelf and walls, merged into one mesh and written as a PLY).
Per room, one task: the action of its first annotated goal, ``ACTION@X,Z`` at that goal (so the
task takes the found affordance nearest the annotation), through the same request builder as
``hoigen generate --room`` (``hoigen.pipeline.room``); a start and an end drawn on the room's
walkable floor (seeded), each at least ``MIN_DISTANCE`` from the goal.

The same room **segmented** (what a scene file gives): each annotated piece of furniture its own
object (its faces of the merged mesh, which keeps the pieces in order), everything else one
obstacle, the task on the annotated piece with the same goal (the one found in the merged room:
the scene chain's own goal choice refused 2 of the first 3 rooms, these cluttered rooms' seats
being unreachable for its planner's 0.3 m body radius), the same start, end and seed. Paired by
room, the difference says what cutting the room's pieces out of one mesh costs the motion. Both are
measured in the segmented room's obstacles (every object but the annotated piece, 3 cm fields;
the merged room's own obstacle is one 5 cm field of all of it).

Per sample, for both:
- success: the interaction reached and left (labels, method_spec 3.3) with the pelvis within 30 cm of
  the goal at its closest (``eval.scenes``'s definition);
- non-target penetration: % of frames with a body point (joints and bone points) more than 2 cm
  inside anything but the target (``hoigen.eval.body.penetration``);
- flagged: % of samples failing a plausibility check (``hoigen.pipeline.plausibility``: a pop, no sit
  or lie, walking through the target), as the unseen-furniture benchmark counts them;
- for the merged room, the found goal's distance to the annotation (cm, horizontal).
Means over rooms with 95 % bootstrap intervals; paired differences (merged - segmented).
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.eval.body import pe_re, penetration
from hoigen.eval.bootstrap import bootstrap_ci, paired_bootstrap_diff
from hoigen.eval.phases import success

MEASURES = ("success", "nontarget_penetration", "flagged", "seconds")
SUCCESS_CM = 30.0
MIN_DISTANCE = 1.5  # metres from the goal to the start and to the end


def _yaw_to(d: np.ndarray) -> float:
    return round(float(np.degrees(np.arctan2(d[0], d[1]))), 1)


def _ends(found, goal_xz: np.ndarray, rng) -> tuple[tuple, tuple]:
    """A start facing the goal and an end facing away, on the walkable floor, seeded: (x, z, yaw) each."""
    floor = found.floor
    xz = floor.origin + np.argwhere(floor.walkable) * floor.cell
    far = xz[np.linalg.norm(xz - goal_xz, axis=1) >= MIN_DISTANCE]
    if len(far) < 2:
        raise HoigenError("the room has no walkable floor 1.5 m from the goal")
    a, b = far[rng.choice(len(far), 2, replace=False)]
    start = (round(float(a[0]), 3), round(float(a[1]), 3), _yaw_to(goal_xz - a))
    end = (round(float(b[0]), 3), round(float(b[1]), 3), _yaw_to(b - goal_xz))
    return start, end


def _others(prepared, name: str):
    """The union of a prepared scene's objects but ``name``, a field to measure penetration in."""
    from hoigen.geometry.scene_field import SceneField

    sc = prepared.scene
    j = sc.index(name)
    return SceneField(
        [f for i, f in enumerate(sc.field.fields) if i != j], [n for i, n in enumerate(sc.names) if i != j]
    )


def _measures(req, weights, prepared, others) -> dict:
    """Generate ``req`` (``prepare``'d); the measures averaged over its samples, the non-target
    penetration in the field ``others``."""
    from hoigen.pipeline.generate import generate

    t0 = time.perf_counter()
    res = generate(req, weights, prepared)
    seconds = (time.perf_counter() - t0) / req.samples
    rows = []
    for seq, g, failed in zip(res.sequences, res.task_goals[0], res.checks, strict=True):
        pe, _ = pe_re(seq, g.position, g.forward)
        rows.append({
            "success": 100.0 * float(success(seq.labels) and pe <= SUCCESS_CM),
            "nontarget_penetration": penetration(seq, others).ratio,
            "flagged": 100.0 * float(bool(failed)),
        })  # fmt: skip
    out = {k: float(np.mean([r[k] for r in rows])) for k in ("success", "nontarget_penetration", "flagged")}
    return {**out, "seconds": seconds, "failed_checks": sorted({f for c in res.checks for f in c})}


def segmented_scene(room, meshes: dict, objects_dir: Path, target: str):
    """The room as a scene of its annotated pieces (their faces, the last of the merged mesh, in
    order) and one obstacle of the rest; the name of the piece holding ``target`` (a furniture name)."""
    from hoigen.geometry.triangle_mesh import submesh
    from hoigen.io.scene import SceneFile, SceneObject
    from hoigen.pipeline.room import obstacle_faces

    counts = [len(meshes[str(objects_dir / n.split("_", 1)[1] / "object.obj")].faces) for n in room.objects]
    first = len(room.faces) - sum(counts)

    def piece(name, faces, wall=False):  # noqa: E306
        return SceneObject(name, submesh(room.vertices, faces), np.eye(4), name, wall)

    objects, name = [], None
    for n, c in zip(room.objects, counts, strict=True):
        objects.append(piece(n, room.faces[first : first + c]))
        if name is None and n.split("_", 1)[1] == target:
            name = n
        first += c
    rest = room.faces[: len(room.faces) - sum(counts)]
    objects.append(piece("room", rest[obstacle_faces(room.vertices, rest)], wall=True))
    return SceneFile("segmented", objects), name


def run_room(room, path: Path, meshes: dict, objects_dir: Path, weights, samples: int, seed: int) -> dict:
    """Both measures of one room (its file at ``path``) on its first annotated goal."""
    from hoigen.pipeline.generate import prepare
    from hoigen.pipeline.request import build_request, new_request
    from hoigen.pipeline.room import read_plan, task_goals

    truth = room.truth[0]
    x, z = truth["position"][[0, 2]]
    task = f"{truth['action']}@{x:.3f},{z:.3f}"
    plan = read_plan(path, [task])  # read and searched once: for the ends, and for the request
    goal = plan.chosen[0]
    start, end = _ends(plan.found, goal.position[[0, 2]], np.random.default_rng(seed))
    fields = {"room": str(path), "tasks": [task], "start": list(start), "end": list(end)}
    scene, target = segmented_scene(room, meshes, objects_dir, truth["object"])
    seg_req = new_request(scene, ((truth["action"], target),), start=start, end=end, samples=samples,
                          sampling=SamplingOptions(seed=seed), task_goals=task_goals(plan))  # fmt: skip
    req = build_request({**fields, "samples": samples, "seed": seed}, room=(plan.room, plan.found))
    prepared = prepare(req)
    try:
        seg_prepared = prepare(seg_req)
    except HoigenError as e:  # a start or end against a piece, for the segmented scene's checks
        seg_prepared, segmented = None, {"refused": str(e)}
    # both measured in the segmented room's obstacles where it has them: every object but the piece
    others = _others(prepared, req.tasks[0][1]) if seg_prepared is None else _others(seg_prepared, target)
    merged = _measures(req, weights, prepared, others)
    if seg_prepared is not None:
        segmented = _measures(seg_req, weights, seg_prepared, others)
    offset = 100.0 * float(np.linalg.norm(goal.position[[0, 2]] - np.asarray(truth["position"])[[0, 2]]))
    return {"task": task, "affordance": goal.number, "goal_offset_cm": offset, "category": truth["category"],
            "split": truth["split"], "merged": merged, "segmented": segmented}  # fmt: skip


def evaluate_room_tasks(objects_dir: Path, out: Path, n: int, weights, samples: int = 2, seed: int = 0,
                        progress: bool = True) -> dict:  # fmt: skip
    """``n`` rooms (seeds seed .. seed + n - 1), one task each, merged and segmented; writes
    ``out``/room_tasks.md and summary.json."""
    from hoigen.eval.rooms import build_room, catalogue, variant_file
    from hoigen.io.atomic import write_texts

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
            r = {"seed": room.seed, **run_room(room, variant_file(room, "base", Path(tmp)), meshes,
                                               objects_dir, weights, samples, seed + i)}  # fmt: skip
            per_room.append(r)
            if progress:
                print(f"room {i + 1}/{n} ({r['task']} -> {r['affordance']}): {_line(r)}", flush=True)
    both = [r for r in per_room if "refused" not in r["segmented"]]
    report = {
        "rooms": len(per_room),
        "samples_per_room": samples,
        "seed": seed,
        "merged": _summary([r["merged"] for r in per_room]),
        "segmented_refused": len(per_room) - len(both),
        "paired_rooms": len(both),
        "merged_paired": _summary([r["merged"] for r in both]),
        "segmented": _summary([r["segmented"] for r in both]),
        "merged_minus_segmented": {
            k: paired_bootstrap_diff([r["merged"][k] for r in both], [r["segmented"][k] for r in both])
            for k in MEASURES
        },
        "goal_offset_cm": _summary(per_room, ("goal_offset_cm",))["goal_offset_cm"],
        "seconds_total": round(time.perf_counter() - t0, 1),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores",
        "per_room": per_room,
    }
    write_texts(out, {"summary.json": json.dumps(report, indent=1), "room_tasks.md": markdown(report)})
    return report


def _line(r: dict) -> str:
    """A room's success, non-target penetration and flagged share, merged and segmented."""
    m, s = r["merged"], r["segmented"]
    merged = f"merged {m['success']:.0f} %, {m['nontarget_penetration']:.2f} %, {m['flagged']:.0f} %"
    if "refused" in s:
        return f"{merged}; segmented refused ({s['refused']})"
    return (
        f"{merged}; segmented {s['success']:.0f} %, {s['nontarget_penetration']:.2f} %, {s['flagged']:.0f} %"
    )


def _summary(rows: list[dict], keys=MEASURES) -> dict:
    return {
        k: {"mean": float(np.mean([r[k] for r in rows])), "ci": bootstrap_ci([r[k] for r in rows])}
        for k in keys
    }


def markdown(report: dict) -> str:
    names = {"success": "success %", "nontarget_penetration": "non-target penetration, % of frames",
             "flagged": "flagged, % of samples", "seconds": "seconds per sample"}  # fmt: skip

    def cell(m):
        return "-" if m is None else f"{m['mean']:.2f} ({m['ci'][0]:.2f} - {m['ci'][1]:.2f})"

    lines = [
        f"# Generation in {report['rooms']} merged rooms ({report['samples_per_room']} samples each, "
        f"seed {report['seed']}; {report['machine']})",
        "",
        "Means over rooms, 95 % bootstrap intervals; the difference is paired by room (the segmented "
        "room: its annotated pieces as objects, the same goal, start, end and seed; refused in "
        f"{report['segmented_refused']} rooms; {report['paired_rooms']} pairs).",
        "",
        "| measure | merged, all rooms | merged, paired rooms | segmented | merged - segmented |",
        "|---|---|---|---|---|",
    ]
    for k in MEASURES:
        d = report["merged_minus_segmented"][k]
        diff = f"{d['diff']:+.2f} ({d['low']:+.2f} - {d['high']:+.2f})"
        row = [
            cell(report[part][k] if report[part] else None)
            for part in ("merged", "merged_paired", "segmented")
        ]
        lines.append(f"| {names[k]} | {' | '.join(row)} | {diff} |")
    lines += ["", f"The found goal to the annotation: {cell(report['goal_offset_cm'])} cm (horizontal)."]
    return "\n".join(lines) + "\n"
