"""The scenes benchmark: random cluttered rooms of real furniture, one target each, walked through.

A room (``random_room``, a pure function of the seed): walls around a random 5-8 m x 4.5-7 m floor,
3-8 pieces of furniture from the furniture folder (``index.json``, objects that pass its checks),
turned by a random multiple of 90 degrees (plus up to 10) and placed at random without overlapping
(footprints 0.15 m apart), one of them the target (lie on beds, sit on the rest); a start and an end
on free floor at least 1.5 m from the target, and the target reachable from the start (a seat whose
approach is free, ``hoigen.pipeline.engine.scene.goal_admissible``). Rooms without one are drawn again.

Per method (``hoigen``: obstacle-aware; ``astar``: A* milestones around every object; ``no-obstacles``:
the single-object chain, which senses the target alone) and per sample:

- non-target penetration: % of frames with a body point (joints and bone points) > 2 cm inside any
  other object or wall (``hoigen.eval.body.penetration`` on their union);
- success: the interaction reached (labels, method_spec 3.3) with the pelvis within 30 cm of the goal;
- path ratio: the approach's root path length over the shortest free path (A* pulled tight on the
  floor map, start -> approach point -> goal);
- foot sliding (cm / frame on locomotion frames, method_spec 3.8); seconds per sample.
Means over rooms with 95 % bootstrap intervals, and paired differences against ``hoigen``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.eval.body import foot_sliding, locomotion_frames, pe_re, penetration
from hoigen.eval.bootstrap import bootstrap_ci, paired_bootstrap_diff
from hoigen.eval.phases import success
from hoigen.io.scene import SceneFile, SceneObject
from hoigen.pipeline.engine.ablations import ROOM_CHAINS

SCENE_METHODS = tuple(ROOM_CHAINS)
METRICS = ("nontarget_penetration", "success", "path_ratio", "sliding", "seconds")
GAP = 0.15  # m between footprints
SUCCESS_CM = 30.0


@dataclass
class Room:
    scene: SceneFile
    target: str
    action: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]


def catalogue(objects_dir: Path) -> list[dict]:
    """The furniture of ``index.json`` that passes its checks, each row with its mesh path."""
    index = objects_dir / "index.json"
    if not index.is_file():
        raise HoigenError("no index.json: not a furniture folder (../shared/data/objects)", objects_dir)
    rows = json.loads(index.read_text())["objects"]
    return [
        dict(r, mesh=str(objects_dir / r["name"] / "object.obj"))
        for r in rows
        if r.get("checks_passed")
        and r.get("metric_plausible")
        and (objects_dir / r["name"] / "object.obj").is_file()
    ]


def _footprint(mesh, yaw_deg: float, x: float, z: float) -> np.ndarray:
    """(2, 2) world xz box [[x0, z0], [x1, z1]] of the mesh's bounds turned by yaw and moved to (x, z)."""
    b = np.asarray(mesh.bounds)[:, [0, 2]]
    corners = np.array([[b[i, 0], b[j, 1]] for i in (0, 1) for j in (0, 1)])
    a = np.radians(yaw_deg)
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])  # yaw about +Y acting on (x, z)
    w = corners @ rot.T + [x, z]
    return np.stack([w.min(0), w.max(0)])


def random_room(rng: np.random.Generator, furniture: list[dict], meshes: dict) -> Room | None:
    """One room drawn with ``rng`` (see the module docstring); None when this draw has no valid task."""
    from hoigen.io.mesh import load_mesh, placement_matrix
    from hoigen.pipeline.engine.goal import geometric_goals
    from hoigen.pipeline.engine.scene import build_scene, check_point, goal_admissible

    w, d = rng.uniform(5.0, 8.0), rng.uniform(4.5, 7.0)
    walls = np.array([[-w / 2, -d / 2, w / 2, -d / 2], [w / 2, -d / 2, w / 2, d / 2],
                      [w / 2, d / 2, -w / 2, d / 2], [-w / 2, d / 2, -w / 2, -d / 2]])  # fmt: skip
    objects, boxes = [], []
    for k in range(int(rng.integers(3, 9))):
        row = furniture[int(rng.integers(len(furniture)))]
        if row["mesh"] not in meshes:
            meshes[row["mesh"]] = load_mesh(row["mesh"])
        mesh = meshes[row["mesh"]]
        yaw = 90.0 * int(rng.integers(4)) + rng.uniform(-10, 10)
        for _ in range(50):
            x, z = rng.uniform(-w / 2, w / 2), rng.uniform(-d / 2, d / 2)
            box = _footprint(mesh, yaw, x, z)
            inside = np.all(box[0] > [-w / 2 + 0.1, -d / 2 + 0.1]) and np.all(
                box[1] < [w / 2 - 0.1, d / 2 - 0.1]
            )
            apart = all(np.any(box[0] > b[1] + GAP) or np.any(b[0] > box[1] + GAP) for b in boxes)
            if inside and apart:
                name = f"{k}_{row['category']}"
                objects.append((SceneObject(name, mesh, placement_matrix(x, z, yaw), row["mesh"]), row))
                boxes.append(box)
                break
    if not objects:
        return None
    sf = SceneFile("random room", [o for o, _ in objects], walls)
    obj, row = objects[int(rng.integers(len(objects)))]
    action = "lie" if "lie" in row.get("actions", []) else "sit"
    try:
        scene = build_scene(sf)
    except HoigenError:
        return None
    j = scene.index(obj.name)
    centre = np.asarray(scene.meshes[j].bounds)[:, [0, 2]].mean(0)
    ends = []
    for _ in range(200):
        p = (rng.uniform(-w / 2, w / 2), rng.uniform(-d / 2, d / 2), rng.uniform(-180, 180))
        if np.linalg.norm(np.asarray(p[:2]) - centre) < 1.5:
            continue
        try:
            check_point(scene, "start", p)
        except HoigenError:
            continue
        if scene.floor.hits(scene.floor.blocked(None, 0.3), np.asarray(p[:2])[None])[0]:
            continue
        ends.append(p)
        if len(ends) == 2:
            break
    if len(ends) < 2:
        return None
    try:
        goals = geometric_goals(
            scene.meshes[j], scene.field.fields[j], action, obj.mesh_path,
            goal_admissible(scene, j, np.asarray(ends[0][:2]), action),
        )  # fmt: skip
    except HoigenError:
        return None
    if not goals or not all(goal_admissible(scene, j, np.asarray(ends[1][:2]), action)(g) for g in goals[:1]):
        return None
    return Room(sf, obj.name, action, ends[0], ends[1])


def rooms(objects_dir: Path, n: int, seed: int) -> list[Room]:
    """n valid rooms from ``seed`` (invalid draws are skipped, deterministically)."""
    furniture, meshes, out = catalogue(objects_dir), {}, []
    rng = np.random.default_rng(seed)
    for _ in range(50 * n):
        room = random_room(rng, furniture, meshes)
        if room is not None:
            out.append(room)
            if len(out) == n:
                return out
    raise HoigenError(f"only {len(out)} of {n} rooms could be drawn", objects_dir)


def shortest_free_path(scene, start_xz: np.ndarray, goal_root: np.ndarray, action: str) -> float:
    """Metres of the shortest free walk start -> approach point -> goal (A* pulled tight)."""
    from hoigen.data.clips import LIEDOWN, SIT
    from hoigen.pipeline.engine.scene import BODY_RADIUS
    from hoigen.pipeline.engine.scene_paths import approach_or_front, plan

    ap = approach_or_front(scene.floor, goal_root, LIEDOWN if action == "lie" else SIT)
    poly = plan(scene.floor, np.asarray(start_xz, float), ap, BODY_RADIUS)
    return float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)) + np.linalg.norm(ap - goal_root[:2]))


def sample_metrics(seq, scene, room: Room, goal, seconds: float) -> dict:
    """The benchmark's figures for one generated sample (see the module docstring)."""
    from hoigen.geometry.scene_field import SceneField

    j = scene.index(room.target)
    others = SceneField(
        [f for i, f in enumerate(scene.field.fields) if i != j], [n for n in scene.names if n != room.target]
    )
    a, b = seq.phases.get("approach", (0, seq.num_frames - 1))
    path = float(np.sum(np.linalg.norm(np.diff(seq.root[a : b + 1, :2], axis=0), axis=1)))
    pe, _ = pe_re(seq, goal.position, goal.forward)
    return {
        "nontarget_penetration": penetration(seq, others).ratio,
        "success": 100.0 * float(success(seq.labels) and pe <= SUCCESS_CM),
        "path_ratio": path
        / max(shortest_free_path(scene, np.asarray(room.start[:2]), goal.root, room.action), 1e-6),
        "sliding": foot_sliding(seq, locomotion_frames(seq)),
        "seconds": seconds,
    }


def run_scenes(
    rooms_: list[Room],
    weights,
    methods,
    samples: int,
    seed: int,
    progress: bool = True,
    kept: dict | None = None,
) -> dict:
    """Per method, per room: the metrics averaged over the room's samples; ``kept`` (method -> list)
    collects the first six rooms' sequences."""
    from hoigen.pipeline.generate import generate, prepare
    from hoigen.pipeline.request import new_request

    out = {m: {k: [] for k in METRICS} for m in methods}
    for i, room in enumerate(rooms_):
        prepared = None
        for m in methods:
            req = new_request(
                room.scene, ((room.action, room.target),), start=room.start, end=room.end,
                samples=samples, method=m, sampling=SamplingOptions(seed=seed + i),
            )  # fmt: skip
            prepared = prepared or prepare(req)
            t0 = time.perf_counter()
            res = generate(req, weights, prepared)
            per = (time.perf_counter() - t0) / samples
            rows = [
                sample_metrics(s, prepared.scene, room, g, per)
                for s, g in zip(res.sequences, res.task_goals[0], strict=True)
            ]
            for k in METRICS:
                out[m][k].append(float(np.nanmean([r[k] for r in rows])))
            if kept is not None and i < 6:
                kept[m].append(res.sequences)
        if progress:
            print(
                f"room {i + 1}/{len(rooms_)}: "
                + ", ".join(f"{m} pen {out[m]['nontarget_penetration'][-1]:.1f} %" for m in methods),
                flush=True,
            )
    return out


def aggregate_scenes(per_room: dict) -> dict:
    methods = list(per_room)
    report = {"methods": {}, "paired_vs_hoigen": {}}
    for m in methods:
        report["methods"][m] = {
            k: {"mean": float(np.nanmean(v)), "ci": bootstrap_ci(v)} for k, v in per_room[m].items()
        }
    if "hoigen" in per_room:
        for m in methods:
            if m != "hoigen":
                report["paired_vs_hoigen"][m] = {
                    k: paired_bootstrap_diff(per_room["hoigen"][k], per_room[m][k]) for k in METRICS
                }
    return report


def markdown_scenes(report: dict, header: str) -> str:
    lines = [header, "", "| method | " + " | ".join(METRICS) + " |", "|---" * (len(METRICS) + 1) + "|"]
    for m, row in report["methods"].items():
        cells = [f"{row[k]['mean']:.2f} ({row[k]['ci'][0]:.2f}-{row[k]['ci'][1]:.2f})" for k in METRICS]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if report["paired_vs_hoigen"]:
        lines += ["", "Paired differences, hoigen minus the method (95 % bootstrap interval):", ""]
        lines += ["| method | " + " | ".join(METRICS) + " |", "|---" * (len(METRICS) + 1) + "|"]
        for m, row in report["paired_vs_hoigen"].items():
            cells = [f"{row[k]['diff']:+.2f} ({row[k]['low']:+.2f}..{row[k]['high']:+.2f})" for k in METRICS]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_rooms(rooms_: list[Room], runs: dict, png: Path, shown: int = 6) -> None:
    """Top views of the first rooms: every object's footprint, each method's root paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hoigen.pipeline.engine.scene import build_scene

    rooms_ = rooms_[:shown]
    cols = min(3, len(rooms_))
    rows = -(-len(rooms_) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.5 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(rooms_) :]:
        ax.axis("off")
    colours = dict(zip(runs, plt.cm.tab10.colors, strict=False))
    for ax, (i, room) in zip(axes.ravel(), enumerate(rooms_), strict=False):
        scene = build_scene(room.scene)
        solid = scene.floor.blocked(None, 0.0)
        lo, c = scene.floor.lo, scene.floor.cell
        ax.imshow(solid.T, origin="lower", cmap="Greys", alpha=0.5,
                  extent=[lo[0], lo[0] + c * solid.shape[0], lo[1], lo[1] + c * solid.shape[1]])  # fmt: skip
        for m, seqs in runs.items():
            for s in seqs[i]:
                ax.plot(s.root[:, 0], s.root[:, 1], "-", lw=0.8, color=colours[m], label=m)
        ax.plot(*room.start[:2], "go")
        ax.plot(*room.end[:2], "rs")
        ax.set_title(f"room {i}: {room.action} on {room.target}", fontsize=8)
        ax.set_aspect("equal")
    handles, labels = axes[0][0].get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    fig.legend(unique.values(), unique.keys(), loc="lower center", ncol=len(unique))
    from hoigen.eval.plots import _save

    _save(fig, png)
    plt.close(fig)


def evaluate_scenes(
    objects_dir: Path, weights, methods, out: Path, n: int, seed: int, samples: int = 1, progress: bool = True
) -> dict:
    """Draw ``n`` rooms, run every method, write ``out``/scenes.{json,md} and scenes_paths.png."""
    from hoigen.io.atomic import write_texts

    unknown = sorted(set(methods) - set(SCENE_METHODS))
    if unknown:
        raise HoigenError(
            f"unknown scene methods {', '.join(unknown)} (choose from {', '.join(SCENE_METHODS)})"
        )
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    drawn = rooms(objects_dir, n, seed)
    kept: dict = {m: [] for m in methods}  # the first rooms' sequences, for the picture
    per_room = run_scenes(drawn, weights, methods, samples, seed, progress, kept)
    report = aggregate_scenes(per_room)
    tasks = [{"action": r.action, "target": r.target, "objects": len(r.scene.objects)} for r in drawn]
    report.update(
        rooms=n, seed=seed, samples=samples, seconds=round(time.perf_counter() - t0, 1),
        objects=str(objects_dir), per_room=per_room, tasks=tasks,
    )  # fmt: skip
    header = f"# Scenes benchmark: {n} rooms, seed {seed}, {samples} sample(s) per room and method"
    write_texts(
        out, {"scenes.json": json.dumps(report, indent=1), "scenes.md": markdown_scenes(report, header)}
    )
    plot_rooms(drawn, kept, out / "scenes_paths.png")
    return report
