"""The room detection benchmark: merged, unsegmented rooms of real furniture; are its seats and beds found?

A room (``build_room``, a pure function of the seed and the furniture folder): a floor slab (top at
y = 0) and four 2.5 m walls around a random 5-8 m x 4.5-7 m floor; 4-7 pieces of annotated furniture drawn
(``eval.scenes.catalogue``) of ONE side of the furniture split (every fourth room the validation
models, the others the train models, so that tuning on train rooms leaves the validation rooms
unseen), turned by any yaw and placed apart (footprints 0.15 m apart and 0.5 m from the walls, each
annotated goal's approach free: 0.7 m ahead of a sit, 0.8 m to a side of a lie); half the rooms get
one of the lie objects.
Three negatives: a dining table (top 0.73-0.77 m) with a chair pushed under it, a shelf board 1.5 m
up on a wall, and the walls' tops. Everything is merged into one triangle mesh; the truth is the
annotated pelvis goals moved with their pieces.

Variants of each room, written to files and read back with ``read_room`` (the detection included):
``base`` (PLY, +Y up, metres), ``z_up`` (GLB, +Z up), ``cm`` (OBJ), ``mm`` (PLY), ``floor_1.3`` (the
floor at y = 1.3 m) and ``scan`` (subdivided to 0.25 m edges, 5 % of the faces dropped, every face
with its own vertices, no normals).

Measures (``find_affordances`` on each variant):
- recall: the annotated goals matched by a found affordance of the same action within 15 cm
  (horizontal pelvis distance) and 30 degrees; by category and split; the matched ones' vertical error;
- false positives: the pelvis under the table top, anything above 1.2 m (the shelf) or on a wall; and
  the sits on the part of the pushed-in chair that sticks out from under the table (reported); and
  the found affordances matching no annotation (the annotations are not exhaustive: a sofa has more
  seats than its annotated ones);
- invariance: the share of the base's affordances that the z_up, cm, mm and floor_1.3 variants find
  again within 1 mm and 0.1 degrees, and the rooms numbered the same;
- seconds per room of read_room and of find_affordances.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoigen.errors import HoigenError
from hoigen.eval.scenes import catalogue

POS_TOL, ANGLE_TOL = 0.15, 30.0  # metres (horizontal), degrees
GAP = 0.15
# metres between a piece's footprint and the walls: a narrower gap can close a pocket of floor in front
# of an L-sofa's seats, which no one can then reach (its annotated goals would be unreachable truth)
WALL_GAP = 0.5
WALL_HEIGHT, WALL_THICKNESS = 2.5, 0.1
SHELF_HEIGHT = 1.5
TABLE_TOP = 0.77
VARIANTS = ("base", "z_up", "cm", "mm", "floor_1.3", "scan")
INVARIANT = ("z_up", "cm", "mm", "floor_1.3")


@dataclass
class BenchRoom:
    """One merged room in the world frame, its truth and its negatives.

    vertices (V, 3), faces (F, 3); truth: one dict per annotated goal (action, position (3,), forward
    (3,), category, object, split); table: (4, 4) the dining table's placement (its 1.2 x 0.8 m top
    centred on its origin); chair: (2, 2) xz box of the pushed-in chair; interior: (2, 2) xz box inside
    the walls.
    """

    seed: int
    split: str
    vertices: np.ndarray
    faces: np.ndarray
    truth: list[dict]
    table: np.ndarray
    chair: np.ndarray
    interior: np.ndarray
    objects: list[str]


def _box(size, centre):
    import trimesh

    b = trimesh.creation.box(extents=np.asarray(size, float))
    b.apply_translation(np.asarray(centre, float))
    return b


def _yaw_matrix(yaw: float, x: float, z: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, 0, s, x], [0, 1, 0, 0], [-s, 0, c, z], [0, 0, 0, 1.0]])


def _footprint(vertices: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(2, 2) world xz box of vertices (V, 3) moved by m (4, 4)."""
    w = vertices @ m[:3, :3].T + m[:3, 3]
    return np.stack([w[:, [0, 2]].min(0), w[:, [0, 2]].max(0)])


def _apart(box: np.ndarray, boxes: list[np.ndarray], gap: float) -> bool:
    return all(np.any(box[0] > b[1] + gap) or np.any(b[0] > box[1] + gap) for b in boxes)


def _in_box(p: np.ndarray, box: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """(N,) whether (N, 2) points lie in a (2, 2) xz box grown by ``grow``."""
    return np.all((p >= box[0] - grow) & (p <= box[1] + grow), axis=-1)


def _approach_free(goals: list[dict], m: np.ndarray, boxes: list[np.ndarray], interior: np.ndarray) -> bool:
    """Whether every annotated goal of a piece placed by m has free floor where a person comes from."""
    for g in goals:
        p = (m[:3, :3] @ np.asarray(g["pelvis_position"]) + m[:3, 3])[[0, 2]]
        f = (m[:3, :3] @ np.asarray(g["pelvis_forward"]))[[0, 2]]
        ways = (
            [p + 0.7 * f]
            if g["action"] == "sit"
            else [p + 0.8 * np.array([-f[1], f[0]]), p - 0.8 * np.array([-f[1], f[0]])]
        )
        ok = [_in_box(q, interior, -0.35) and not any(_in_box(q, b, 0.3) for b in boxes) for q in ways]
        if not any(ok):
            return False
    return True


def _meta(row: dict) -> dict:
    return json.loads((Path(row["mesh"]).parent / "object.json").read_text())


def build_room(seed: int, furniture: list[dict], meshes: dict) -> BenchRoom:
    """The room of ``seed`` (see the module docstring)."""
    from hoigen.data.goals import is_heldout
    from hoigen.geometry.triangle_mesh import concatenate
    from hoigen.io.mesh import load_mesh

    rng = np.random.default_rng(seed)
    split = "validation" if seed % 4 == 3 else "train"
    pool = [r for r in furniture if is_heldout(r["name"]) == (split == "validation")]
    lie = [r for r in pool if "lie" in r.get("actions", [])]
    sit = [r for r in pool if "lie" not in r.get("actions", [])]
    chairs = [r for r in furniture if r["category"] == "straight_chair"]
    w, d = rng.uniform(5.0, 8.0), rng.uniform(4.5, 7.0)
    interior = np.array([[-w / 2, -d / 2], [w / 2, d / 2]])
    t = WALL_THICKNESS
    parts = [_box((w + 2 * t, 0.1, d + 2 * t), (0, -0.05, 0))]
    parts += [_box((w + 2 * t, WALL_HEIGHT, t), (0, WALL_HEIGHT / 2, s * (d + t) / 2)) for s in (-1, 1)]
    parts += [_box((t, WALL_HEIGHT, d), (s * (w + t) / 2, WALL_HEIGHT / 2, 0)) for s in (-1, 1)]
    boxes: list[np.ndarray] = []

    def mesh_of(row):
        if row["mesh"] not in meshes:
            meshes[row["mesh"]] = load_mesh(row["mesh"])
        return meshes[row["mesh"]]

    # the shelf on a random wall, 1.5 m up (against the wall: it touches it)
    wall = int(rng.integers(4))
    along = rng.uniform(-1.0, 1.0)
    shelf = [((0.9, 0.03, 0.3), (along * (w / 2 - 0.6), SHELF_HEIGHT, -d / 2 + 0.15)),
             ((0.9, 0.03, 0.3), (along * (w / 2 - 0.6), SHELF_HEIGHT, d / 2 - 0.15)),
             ((0.3, 0.03, 0.9), (-w / 2 + 0.15, SHELF_HEIGHT, along * (d / 2 - 0.6))),
             ((0.3, 0.03, 0.9), (w / 2 - 0.15, SHELF_HEIGHT, along * (d / 2 - 0.6)))][wall]  # fmt: skip
    parts.append(_box(*shelf))
    # the dining table with a chair pushed under it, against no wall
    for _ in range(100):
        yaw = rng.uniform(0, 2 * np.pi)
        x, z = rng.uniform(-w / 2 + 1.2, w / 2 - 1.2), rng.uniform(-d / 2 + 1.2, d / 2 - 1.2)
        m = _yaw_matrix(yaw, x, z)
        top = np.array([[-0.6, 0.0, -0.4], [0.6, 0.0, 0.4], [-0.6, 0.0, 0.4], [0.6, 0.0, -0.4]])
        table_box = _footprint(top, m)
        if _in_box(table_box, interior, -0.9).all():
            break
    table_m = m
    table = [_box((1.2, 0.04, 0.8), (0, TABLE_TOP - 0.02, 0))]
    leg = TABLE_TOP - 0.04
    table += [_box((0.05, leg, 0.05), (sx * 0.55, leg / 2, sz * 0.35)) for sx in (-1, 1) for sz in (-1, 1)]
    for p in table:
        parts.append(p.apply_transform(m))
    chair_row = chairs[int(rng.integers(len(chairs)))]
    chair = mesh_of(chair_row)
    cb = np.asarray(chair.bounds)
    # the chair's seat under the table's long edge, facing the table centre (its front is +Z)
    push = 0.4 - 0.5 * (cb[1, 2] - cb[0, 2]) + 0.1
    mc = m @ _yaw_matrix(np.pi, 0.2, push)
    parts.append(chair.copy().apply_transform(mc))
    chair_box = _footprint(np.asarray(chair.vertices), mc)
    boxes.append(np.stack([np.minimum(table_box[0], chair_box[0]), np.maximum(table_box[1], chair_box[1])]))
    # the annotated furniture
    truth, names = [], []
    rows = ([lie[int(rng.integers(len(lie)))]] if lie and rng.random() < 0.5 else []) + [
        sit[int(rng.integers(len(sit)))] for _ in range(int(rng.integers(4, 8)))
    ]
    for k, row in enumerate(rows):
        mesh = mesh_of(row)
        goals = _meta(row)["goals"]
        v = np.asarray(mesh.vertices)
        for _ in range(100):
            m = _yaw_matrix(rng.uniform(0, 2 * np.pi), rng.uniform(-w / 2, w / 2), rng.uniform(-d / 2, d / 2))
            box = _footprint(v, m)
            if (
                _in_box(box, interior, -WALL_GAP).all()
                and _apart(box, boxes, GAP)
                and _approach_free(goals, m, boxes, interior)
                and all(_approach_free(g2, m2, [box], interior) for _, _, g2, m2 in names)  # earlier ones'
            ):
                break
        else:
            continue
        boxes.append(box)
        names.append((f"{k}_{row['name']}", row, goals, m))
        parts.append(mesh.copy().apply_transform(m))
        for g in goals:
            fwd = m[:3, :3] @ np.asarray(g["pelvis_forward"], float)
            fwd[1] = 0.0
            position = m[:3, :3] @ np.asarray(g["pelvis_position"], float) + m[:3, 3]
            truth.append({
                "action": g["action"], "position": position, "forward": fwd / np.linalg.norm(fwd),
                "category": row["category"], "object": row["name"], "split": split,
            })  # fmt: skip
    merged = concatenate(parts)  # trimesh boxes and load_mesh's TriangleMesh alike
    return BenchRoom(
        seed,
        split,
        np.asarray(merged.vertices, float),
        np.asarray(merged.faces, np.int64),
        truth,
        table_m,
        chair_box,
        interior,
        [n[0] for n in names],
    )


# ---------------------------------------------------------------------------------------------- variants
def variant_file(room: BenchRoom, variant: str, folder: Path) -> Path:
    """Write the room as ``variant`` (see the module docstring) into ``folder``; the file's path."""
    import trimesh

    from hoigen.io.mesh import UP_AXES

    v, f = room.vertices, room.faces
    suffix = {"z_up": ".glb", "cm": ".obj"}.get(variant, ".ply")
    if variant == "z_up":
        v = v @ np.linalg.inv(UP_AXES["z"])[:3, :3].T  # world (x, y, z) -> file (x, -z, y)
    elif variant == "cm":
        v = v * 100.0
    elif variant == "mm":
        v = v * 1000.0
    elif variant == "floor_1.3":
        v = v + np.array([0.0, 1.3, 0.0])
    elif variant == "scan":
        v, f = trimesh.remesh.subdivide_to_size(v, f, max_edge=0.25)
        rng = np.random.default_rng(room.seed)
        f = f[rng.random(len(f)) >= 0.05]  # holes
        v, f = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)  # every face its own vertices
    elif variant != "base":
        raise ValueError(f"unknown variant {variant!r}")
    path = folder / f"room{room.seed:03d}_{variant}{suffix}"
    mesh = trimesh.Trimesh(v, f, process=False)
    if suffix == ".ply":
        path.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary", include_attributes=False))
    else:
        mesh.export(str(path))
    return path


# ---------------------------------------------------------------------------------------------- measures
def _heading_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m, 3), (n, 3) horizontal forwards -> (m, n) heading differences in degrees."""
    d = np.arctan2(a[:, 0], a[:, 2])[:, None] - np.arctan2(b[:, 0], b[:, 2])[None]
    return np.rad2deg(np.abs(np.angle(np.exp(1j * d))))


def score_room(room: BenchRoom, found) -> dict:
    """Recall rows (one per annotated goal), false positives and unmatched finds of one room."""
    items = list(found.items)
    pos = np.array([a.position for a in items]).reshape(-1, 3)
    fwd = np.array([a.forward for a in items]).reshape(-1, 3)
    act = np.array([a.action for a in items])
    rows = []
    matched_found = np.zeros(len(items), bool)
    for g in room.truth:
        same = act == g["action"]
        dh = np.linalg.norm(pos[:, [0, 2]] - g["position"][[0, 2]], axis=1)
        ang = _heading_deg(fwd, g["forward"][None])[:, 0] if len(items) else np.zeros(0)
        hit = same & (dh <= POS_TOL) & (ang <= ANGLE_TOL)
        matched_found |= hit
        best = int(np.argmin(np.where(hit, dh, np.inf))) if hit.any() else None
        rows.append({
            "action": g["action"], "category": g["category"], "object": g["object"], "split": g["split"],
            "found": bool(hit.any()),
            "horizontal_cm": 100 * float(dh[best]) if best is not None else None,
            "vertical_cm": 100 * float(abs(pos[best, 1] - g["position"][1])) if best is not None else None,
            "heading_deg": float(ang[best]) if best is not None else None,
        })  # fmt: skip
    xz = pos[:, [0, 2]]
    sit = act == "sit"
    local = (pos - room.table[:3, 3]) @ room.table[:3, :3]  # in the table's frame
    under = (np.abs(local[:, 0]) <= 0.6) & (np.abs(local[:, 2]) <= 0.4) & (pos[:, 1] < TABLE_TOP)
    on_chair = sit & _in_box(xz, room.chair, 0.0) & (pos[:, 1] < TABLE_TOP)
    shelf = pos[:, 1] > 1.2
    wall = ~_in_box(xz, room.interior, -0.05) | (pos[:, 1] > 2.0)
    negative = under | on_chair | shelf | wall
    return {
        "goals": rows,
        "found": len(items),
        "fp_under_table": int(np.count_nonzero(under)),
        "on_pushed_chair": int(np.count_nonzero(on_chair & ~under)),
        "fp_shelf": int(np.count_nonzero(shelf)),
        "fp_wall_top": int(np.count_nonzero(wall)),
        "unmatched": int(np.count_nonzero(~matched_found & ~negative)),
        "unmatched_by_action": {
            a: int(np.count_nonzero(~matched_found & ~negative & (act == a))) for a in ("sit", "lie")
        },
    }


def invariance(base, other) -> dict:
    """How ``other``'s affordances reproduce ``base``'s: whether the numbering is the same, and per base
    affordance the nearest of the same action in ``other`` (position mm, heading degrees)."""
    same = len(base.items) == len(other.items) and all(
        a.action == b.action and np.abs(a.position - b.position).max() <= 1e-3
        for a, b in zip(base.items, other.items, strict=False)
    )
    pos_mm, deg = [], []
    for a in base.items:
        c = [b for b in other.items if b.action == a.action]
        if not c:
            pos_mm.append(np.inf)
            deg.append(180.0)
            continue
        d = 1000 * np.array([np.abs(a.position - b.position).max() for b in c])  # mm
        h = np.array([np.rad2deg(abs(np.angle(np.exp(1j * (a.yaw - b.yaw))))) for b in c])
        i = int(np.argmin(d + 10.0 * h))  # 1 mm counts as 0.1 degrees: one seat has several headings
        pos_mm.append(float(d[i]))
        deg.append(float(h[i]))
    pos_mm, deg = np.array(pos_mm), np.array(deg)
    kept = (pos_mm <= 1.0) & (deg <= 0.1)
    return {
        "same_numbering": bool(same), "goals": len(base.items), "within_1mm_0.1deg": int(kept.sum()),
        "extra": max(len(other.items) - int(kept.sum()), 0),
        "max_pos_mm_kept": float(pos_mm[kept].max(initial=0.0)),
        "max_deg_kept": float(deg[kept].max(initial=0.0)),
    }  # fmt: skip


def run_room(room: BenchRoom, folder: Path, variants=VARIANTS) -> dict:
    """Every variant of one room: written, read, searched, scored; the invariance against ``base``."""
    from hoigen.geometry.affordances import find_affordances
    from hoigen.io.room import read_room

    out, found = {"seed": room.seed, "split": room.split, "objects": room.objects, "variants": {}}, {}
    for variant in variants:
        path = variant_file(room, variant, folder)
        t0 = time.perf_counter()
        r = read_room(path)
        t1 = time.perf_counter()
        found[variant] = find_affordances(r.vertices, r.faces)
        t2 = time.perf_counter()
        path.unlink()
        row = score_room(room, found[variant])
        row.update(frame=r.describe(), faces=len(r.faces), read_s=t1 - t0, find_s=t2 - t1)
        if variant in INVARIANT and "base" in found:
            row["invariance"] = invariance(found["base"], found[variant])
        out["variants"][variant] = row
    out["found_base"] = found.get("base")
    return out


# ---------------------------------------------------------------------------------------------- report
def _recall(goals: list[dict]) -> dict:
    found = [g for g in goals if g["found"]]
    out = {"goals": len(goals), "found": len(found), "recall": 100.0 * len(found) / max(len(goals), 1)}
    for k in ("horizontal_cm", "vertical_cm", "heading_deg"):
        v = [g[k] for g in found]
        out[f"median_{k}"] = float(np.median(v)) if v else None
        out[f"max_{k}"] = float(np.max(v)) if v else None
    return out


def aggregate(per_room: list[dict]) -> dict:
    """Recall by variant, split, action and category; false positives; invariance; seconds."""
    report = {"variants": {}, "invariance": {}, "seconds": {}}
    for variant in per_room[0]["variants"]:
        rows = [r["variants"][variant] for r in per_room]
        goals = [g for r in rows for g in r["goals"]]
        v = {"all": _recall(goals)}
        for split in ("train", "validation"):
            v[split] = _recall([g for g in goals if g["split"] == split])
        for action in ("sit", "lie"):
            v[action] = _recall([g for g in goals if g["action"] == action])
        v["by_category"] = {
            c: _recall([g for g in goals if g["category"] == c])
            for c in sorted({g["category"] for g in goals})
        }
        v["by_split_category"] = {
            s: {
                c: _recall([g for g in goals if g["category"] == c and g["split"] == s])
                for c in sorted({g["category"] for g in goals if g["split"] == s})
            }
            for s in ("train", "validation")
        }
        for k in ("fp_under_table", "on_pushed_chair", "fp_shelf", "fp_wall_top", "unmatched", "found"):
            v[k] = int(sum(r[k] for r in rows))
        v["unmatched_by_action"] = {
            a: int(sum(r["unmatched_by_action"][a] for r in rows)) for a in ("sit", "lie")
        }
        report["variants"][variant] = v
        report["seconds"][variant] = {
            "read_median": float(np.median([r["read_s"] for r in rows])),
            "find_median": float(np.median([r["find_s"] for r in rows])),
            "find_max": float(np.max([r["find_s"] for r in rows])),
            "faces_median": float(np.median([r["faces"] for r in rows])),
        }
        inv = [r["invariance"] for r in rows if "invariance" in r]
        if inv:
            report["invariance"][variant] = {
                "rooms": len(inv),
                "same_numbering": sum(i["same_numbering"] for i in inv),
                "goals": sum(i["goals"] for i in inv),
                "within_1mm_0.1deg": sum(i["within_1mm_0.1deg"] for i in inv),
                "extra": sum(i["extra"] for i in inv),
                "max_pos_mm_kept": max(i["max_pos_mm_kept"] for i in inv),
                "max_deg_kept": max(i["max_deg_kept"] for i in inv),
            }
    return report


def markdown(report: dict, header: str) -> str:
    """The report as markdown tables."""

    def pct(r):
        return f"{r['recall']:.1f} % ({r['found']}/{r['goals']})" if r["goals"] else "-"

    def cm(r, k):
        return "-" if r[f"median_{k}"] is None else f"{r[f'median_{k}']:.1f} / {r[f'max_{k}']:.1f}"

    lines = [
        header,
        "",
        "Recall: annotated goals found within 15 cm (horizontal) and 30 degrees; false positives:",
    ]
    lines += [
        "",
        "| variant | all | train rooms | validation rooms | sit | lie | horiz. cm (median / max) "
        "| vert. cm (median / max) | under a table top | on the pushed-in chair, outside the top "
        "| shelf 1.5 m | wall top | unmatched (of all found) |",
        "|---" * 13 + "|",
    ]
    for name, v in report["variants"].items():
        a = v["all"]
        cells = [pct(a), pct(v["train"]), pct(v["validation"]), pct(v["sit"]), pct(v["lie"])]
        cells += [cm(a, "horizontal_cm"), cm(a, "vertical_cm")]
        cells += [str(v[k]) for k in ("fp_under_table", "on_pushed_chair", "fp_shelf", "fp_wall_top")]
        cells.append(f"{v['unmatched']} ({v['found']})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    base = report["variants"][next(iter(report["variants"]))]
    lines += ["", "Recall by category (base variant):", "", "| category | train rooms | validation rooms |"]
    lines.append("|---|---|---|")
    for c in sorted(base["by_category"]):
        cells = [pct(base["by_split_category"][s].get(c, {"goals": 0})) for s in ("train", "validation")]
        lines.append(f"| {c} | {cells[0]} | {cells[1]} |")
    lines += ["", "Invariance against the base variant: its affordances found again within 1 mm and 0.1 "
              "degrees "
              "(the nearest of the same action), the largest difference among those, and the rooms numbered "
              "the same:", ""]  # fmt: skip
    lines += [
        "| variant | goals found again | max diff. (mm / deg) | extra in the variant "
        "| rooms numbered the same |"
    ]
    lines.append("|---|---|---|---|---|")
    for name, inv in report["invariance"].items():
        n, of = inv["within_1mm_0.1deg"], inv["goals"]
        again = f"{100 * n / max(of, 1):.2f} % ({n}/{of})"
        diff = f"{inv['max_pos_mm_kept']:.4f} / {inv['max_deg_kept']:.4f}"
        lines.append(
            f"| {name} | {again} | {diff} | {inv['extra']} | {inv['same_numbering']}/{inv['rooms']} |"
        )
    lines += ["", "Seconds per room (medians; read_room includes the frame detection):", ""]
    lines += [
        "| variant | faces (median) | read_room | find_affordances (median / max) |",
        "|---|---|---|---|",
    ]
    for name, s in report["seconds"].items():
        find = f"{s['find_median']:.2f} / {s['find_max']:.2f}"
        lines.append(f"| {name} | {s['faces_median']:,.0f} | {s['read_median']:.2f} | {find} |")
    return "\n".join(lines) + "\n"


def evaluate_rooms(objects_dir: Path, out: Path, n: int, seed: int = 0, progress: bool = True) -> dict:
    """Build ``n`` rooms (seeds seed .. seed + n - 1), run every variant, write ``out``/rooms.md,
    summary.json and rooms_top.png (the first two rooms' top views with the annotated goals)."""
    import os
    import platform

    from hoigen.io.atomic import write_texts
    from hoigen.viz.room import write_top_view

    if n < 1:
        raise HoigenError(f"--rooms must be at least 1, got {n}")
    furniture, meshes = catalogue(objects_dir), {}
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    per_room, panels = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            room = build_room(seed + i, furniture, meshes)
            r = run_room(room, Path(tmp))
            found = r.pop("found_base")
            if len(panels) < 2:
                truth = tuple(np.array([g[k] for g in room.truth]) for k in ("position", "forward"))
                title = f"room {room.seed} ({room.split} models)\n" + r["variants"]["base"]["frame"]
                panels.append((found, title, truth))
            per_room.append(r)
            if progress:
                b = r["variants"]["base"]
                hits = sum(g["found"] for g in b["goals"])
                print(f"room {i + 1}/{n} ({room.split}): {hits}/{len(b['goals'])} goals found, "
                      f"{b['found']} affordances, find {b['find_s']:.2f} s", flush=True)  # fmt: skip
    report = aggregate(per_room)
    report.update(
        rooms=n, seed=seed, seconds_total=round(time.perf_counter() - t0, 1), objects=str(objects_dir),
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores",
        per_room=per_room,
    )  # fmt: skip
    header = f"# Room detection benchmark: {n} merged rooms, seeds {seed}-{seed + n - 1}"
    write_texts(out, {"summary.json": json.dumps(report, indent=1), "rooms.md": markdown(report, header)})
    write_top_view(out / "rooms_top.png", panels)
    return report
