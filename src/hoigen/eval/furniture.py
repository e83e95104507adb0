"""The unseen-furniture benchmark: furniture no clip was captured on, approached from every side.

Objects: the validation part of the committed split (``hoigen/assets/furniture_split.json``; GoalNet
never trained on them) of a furniture folder (``../shared/data/objects``). A toy-size object (its
``metric_plausible`` false: ShapeNet's normalised ~1 m diagonal) is scaled up to the smallest factor
of its ``rescale_info``, as SAMP's GoalNet exporter rescaled it; the rest keep their size.

Runs: each object at the origin, from three start bearings (``front``: where its first goal faces,
``side``: 90 degrees to its left, ``behind``) and two distances beyond its footprint, sit (lie on the
objects annotated for lying), hold, get up and leave to the next bearing's start. Fixed seeds:
run r of the benchmark uses ``seed + r``.

Measures (``hoigen.pipeline.plausibility.measures``, against the object's annotated goals and their
mirror images where the object is mirror-symmetric, ``mirror_closed``), and the
same measures of every real SAMP clip at its own goal (``--real-data``), which give each measure's
real range: [min, max] over the clips of the category (torso pitch and hold penetration) or over all
sit (lie) clips; [0, max] for the measures where lower is better (``AT_MOST``). A sample passes a
measure when its value lies in that range, and passes every measure when all of ``_measures_of`` its
action do (``REPORTED``, ``SIT_REPORTED`` and ``LIE_REPORTED`` are reported beside them). The seat
is measured by the pelvis's clearance above the object's surface straight below it (on the mesh).
Lying's body axis is measured against the bed's length: the annotated lie goals' forward on the
objects, the long axis of the footprint for the capture clips (whose goals carry the root's heading
instead).

Written: ``furniture.json`` (every sample's measures and failures, the real rows and ranges),
``furniture.md`` (per-category table), ``furniture.png`` (the measures against the real ranges) and
``sheets/OBJECT_BEARING_DISTANCE.png`` (a contact sheet per run: key frames in a front and a side view
with the object, ``contact_sheet``).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from hoigen.data.goals import furniture_split
from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.pipeline.plausibility import POP_METRES, Goals, failures, measures

BEARINGS = {"front": 0.0, "side": 90.0, "behind": 180.0}  # degrees from the first goal's forward
DISTANCES = (1.5, 3.5)  # metres beyond the footprint's half diagonal
# real clip category -> the benchmark categories it stands for (highstool and reebokstep: sit only)
REAL_CATEGORY = {
    "armchair": ("armchair",), "chair_mo": ("straight_chair",), "sofa": ("sofa", "sofa_l"),
    "table": ("table",), "lie_down": ("bed", "lie"),
}  # fmt: skip
PER_CATEGORY = ("torso_pitch_deg", "hold_penetration_pct")  # ranges from the category's own clips
# lower is better for these: a sample passes at or below the real clips' largest value (a perfect 0
# facing error, or no penetration where the clips' proxy meshes are pressed into, is no failure)
AT_MOST = (
    "max_step_m", "walk_through_pct", "still_walk_s", "facing_deg", "hold_penetration_pct", "lie_axis_deg",
    "pelvis_rise_mps", "lie_legs_drop_m",
)  # fmt: skip
SIT_MEASURES = ("seat_clearance_cm", "facing_deg", "torso_pitch_deg")
# reported, not counted: a clip's goal is its own pelvis at its goal frame (meta.json), so the real
# range of the height against it is the hold's wobble (4.7 cm wide), while an object's annotated sit
# goals lie 2.5-10.6 cm above its surface on one category (L-sofas, 10th-90th percentile; the
# clearance of the real clips: 3.8-19.2 cm), so no seat can be met within that wobble of them all
SIT_REPORTED = ("seat_height_cm",)
LIE_MEASURES = ("lie_torso_deg", "lie_axis_deg")
# reported, not counted (not among the measures; added where the pictures showed lying bodies
# with a leg bent down into the mattress or hung off its side, which the counted ones pass): every
# real lying clip holds its ankles within 0.06 m of the pelvis's height (median over the hold)
LIE_REPORTED = ("lie_legs_drop_m",)
COMMON = (
    "max_step_m", "walk_through_pct", "hold_penetration_pct", "approach_time_s", "still_walk_s",
    "pelvis_rise_mps",
)  # fmt: skip
# reported, not counted: the speed over the whole time to the interaction, which falls with a nearer
# start (plausibility's module docstring); ``approach_time_s`` compares the time against the distance
REPORTED = ("approach_speed_mps",)
NOT_COUNTED = REPORTED + SIT_REPORTED + LIE_REPORTED
ORDER = COMMON + REPORTED + SIT_MEASURES + SIT_REPORTED + LIE_MEASURES + LIE_REPORTED  # tables, plots
REAL_VERSION = 6
MIRROR_SAMPLES = 20000  # surface samples of the mirror test (their 95th-percentile spacing ~1 cm)
MIRROR_SLACK = 0.005  # m: mirrored samples this much farther from the surface than the sampling's own
SAME_GOAL = (0.05, 10.0)  # m, degrees: a mirrored goal this near and alike to one annotated is that one


@dataclass(frozen=True)
class Piece:
    """One validation object as the benchmark places it (at the origin, scaled)."""

    name: str
    category: str  # the folder's category, or "lie" for a sofa annotated for lying
    action: str
    mesh: object  # TriangleMesh, world frame (the placement applied)
    goals: Goals  # the annotated goals of ``action``, world frame
    scale: float


def _measures_of(action: str) -> tuple[str, ...]:
    """The measures a sample of ``action`` must have in range to pass."""
    return COMMON + (SIT_MEASURES if action == "sit" else LIE_MEASURES)


def _reported_of(action: str) -> tuple[str, ...]:
    """Those and the measures only reported."""
    return _measures_of(action) + REPORTED + (SIT_REPORTED if action == "sit" else LIE_REPORTED)


def load_piece(folder: Path) -> Piece:
    """The object of a furniture folder, scaled to real size where it is toy-size (module docstring)."""
    from hoigen.io.mesh import load_mesh

    meta = json.loads((folder / "object.json").read_text())
    actions = {g["action"] for g in meta["goals"]}
    action = "lie" if "lie" in actions else "sit"
    scale = 1.0
    if not meta.get("metric_plausible", True):
        scale = float(min(min(r["min"]) for r in meta["rescale_info"]))
    mesh = load_mesh(folder / "object.obj")
    mesh.apply_scale(scale)
    goals = [g for g in meta["goals"] if g["action"] == action]
    pos = scale * np.array([g["pelvis_position"] for g in goals], float)
    fwd = np.array([g["pelvis_forward"] for g in goals], float)
    fwd[:, 1] = 0.0
    fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
    category = "lie" if action == "lie" and meta["category"] != "bed" else meta["category"]
    pos, fwd = mirror_closed(mesh, pos, fwd)
    return Piece(folder.name, category, action, mesh, Goals(pos, fwd, action), scale)


def mirror_planes(mesh) -> list[int]:
    """The horizontal axes (0: x, 2: z) across whose plane through the bounding box's centre the
    mesh is its own mirror image: the 95th percentile of the mirrored surface samples' distance to
    the surface within ``MIRROR_SLACK`` of the same figure for a second, unmirrored sample."""
    from scipy.spatial import cKDTree

    tm = mesh.to_trimesh()
    tree = cKDTree(np.asarray(tm.sample(MIRROR_SAMPLES, seed=0)))  # (S, 3)
    probe = np.asarray(tm.sample(MIRROR_SAMPLES, seed=1))
    centre = np.asarray(tm.bounds).mean(0)
    spread = np.percentile(tree.query(probe)[0], 95)  # the sampling's own spacing
    out = []
    for axis in (0, 2):
        mirrored = probe.copy()
        mirrored[:, axis] = 2.0 * centre[axis] - mirrored[:, axis]
        if np.percentile(tree.query(mirrored)[0], 95) <= spread + MIRROR_SLACK:
            out.append(axis)
    return out


def mirror_closed(mesh, position: np.ndarray, forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Goals (G, 3) completed by the mesh's mirror planes: a goal's mirror image on a mirror-symmetric
    object is a seat as good as the one annotated. On 7 of the 18 tables (2 validation objects) the
    annotators marked one long side of a symmetric bench, and both its ends, but not the other side,
    whose sits measured 90 degrees off; on 15 of the 23 sofas they marked the seats of one half.
    Mirror images within ``SAME_GOAL`` of a goal are not added."""
    centre = np.asarray(mesh.bounds).mean(0)
    pos, fwd = position, forward
    for axis in mirror_planes(mesh):
        p, f = pos.copy(), fwd.copy()
        p[:, axis] = 2.0 * centre[axis] - p[:, axis]
        f[:, axis] = -f[:, axis]
        near = np.linalg.norm(p[:, None] - pos[None], axis=-1) < SAME_GOAL[0]  # (G', G)
        alike = f @ fwd.T > np.cos(np.radians(SAME_GOAL[1]))
        new = ~(near & alike).any(axis=1)
        pos, fwd = np.concatenate([pos, p[new]]), np.concatenate([fwd, f[new]])
    return pos, fwd


@dataclass(frozen=True)
class Run:
    piece: str
    bearing: str
    distance: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    seed: int


def _point(piece: Piece, bearing: str, distance: float, facing_in: bool) -> tuple[float, float, float]:
    """A floor point at ``bearing`` from the first goal's forward, ``distance`` beyond the footprint,
    facing the object (``facing_in``) or away from it; (x, z, yaw degrees)."""
    b = np.asarray(piece.mesh.bounds)[:, [0, 2]]
    centre, radius = b.mean(0), 0.5 * float(np.linalg.norm(b[1] - b[0]))
    f = piece.goals.forward[0, [0, 2]]
    a = np.radians(BEARINGS[bearing])
    d = np.array([np.cos(a) * f[0] + np.sin(a) * f[1], -np.sin(a) * f[0] + np.cos(a) * f[1]])  # yaw by a
    xz = centre + d * (radius + distance)
    look = -d if facing_in else d
    return float(xz[0]), float(xz[1]), float(np.degrees(np.arctan2(look[0], look[1])))


def runs_of(piece: Piece, seed: int, first: int, distances=DISTANCES) -> list[Run]:
    """Every (bearing, distance) of one object; the leave goes to the next bearing's start."""
    names = list(BEARINGS)
    out = []
    for d in distances:
        for i, b in enumerate(names):
            start = _point(piece, b, d, facing_in=True)
            end = _point(piece, names[(i + 1) % len(names)], d, facing_in=False)
            out.append(Run(piece.name, b, d, start, end, seed + first + len(out)))
    return out


# ------------------------------------------------------------------------------------- the real clips
def _length_axis(mesh) -> np.ndarray:
    """(3,) the footprint's long axis (principal axis of the surface samples on the floor)."""
    pts = np.asarray(mesh.to_trimesh().sample(4000, seed=0))
    xz = pts[:, [0, 2]] - pts[:, [0, 2]].mean(0)
    _, vecs = np.linalg.eigh(xz.T @ xz)
    a = vecs[:, -1]
    return np.array([a[0], 0.0, a[1]])


def real_rows(data_dir: Path, cache: Path | None = None) -> list[dict]:
    """The measures of every SAMP clip of ``data_dir`` at its own annotated goal (cached in ``cache``)."""
    from hoigen.eval.protocol import load_case
    from hoigen.geometry.object_field import ObjectField

    folders = sorted(p.parent for p in Path(data_dir).glob("*/meta.json"))
    if not folders:
        raise HoigenError("no clip folders (*/meta.json): not SAMP data", data_dir)
    key = [REAL_VERSION, [str(f) for f in folders], [(f / "motion.bvh").stat().st_mtime_ns for f in folders]]
    if cache is not None and cache.is_file():
        stored = json.loads(cache.read_text())
        if stored.get("key") == key:
            return stored["rows"]
    rows = []
    for folder in folders:
        case = load_case(folder)
        mesh = case.mesh_local.copy()
        mesh.apply_transform(case.placement)
        field = ObjectField(mesh, case.placement)
        fwd = _length_axis(mesh) if case.action == "lie" else case.goal_forward
        m = measures(case.gt, field, Goals(case.goal_position[None], fwd[None], case.action), mesh=mesh)
        category = json.loads((folder / "meta.json").read_text()).get("category", "")
        rows.append({"clip": folder.name, "category": category, "action": case.action, **m})
    if cache is not None:
        from hoigen.io.atomic import atomic_write

        with atomic_write(cache, "w") as f:
            f.write(json.dumps({"key": key, "rows": rows}))
    return rows


def real_ranges(rows: list[dict]) -> dict[str, dict[str, list[float]]]:
    """Benchmark category -> measure -> [min, max] over the real clips (module docstring)."""
    by_action = {a: [r for r in rows if r["action"] == a] for a in ("sit", "lie")}
    out = {}
    for cats in REAL_CATEGORY.values():
        for cat in cats:
            action = "lie" if cat in ("bed", "lie") else "sit"
            own = [r for r in rows if cat in REAL_CATEGORY.get(r["category"], ())]
            ranges = {}
            for k in _reported_of(action):
                pool = own if k in PER_CATEGORY else by_action[action]
                v = np.array([r[k] for r in pool], float)
                v = v[np.isfinite(v)]
                lo = 0.0 if k in AT_MOST else float(v.min(initial=np.inf))
                ranges[k] = [lo, float(v.max())] if len(v) else [float("nan")] * 2
            out[cat] = ranges
    return out


# ------------------------------------------------------------------------------------------ the runs
def run_benchmark(
    pieces: list[Piece], weights, samples: int, sampling: SamplingOptions, distances=DISTANCES,
    progress: bool = True, sheets: Path | None = None, method: str = "hoigen",
) -> list[dict]:  # fmt: skip
    """Every run of every piece (run r seeded ``sampling.seed + r``) by the chain ``method``
    (``hoigen.pipeline.engine.ablations.CHAINS``); per sample a row of measures and failures."""
    from hoigen.pipeline.generate import generate, prepare
    from hoigen.pipeline.request import new_request, one_object

    rows, first = [], 0
    for piece in pieces:
        field = None
        for run in runs_of(piece, sampling.seed, first, distances):
            req = new_request(
                one_object(piece.mesh, np.eye(4), piece.action, piece.name), start=run.start, end=run.end,
                samples=samples, sampling=replace(sampling, seed=run.seed), method=method,
            )  # fmt: skip
            prepared = prepare(req, field)
            field = prepared.field
            t0 = time.perf_counter()
            res = generate(req, weights, prepared)
            seconds = (time.perf_counter() - t0) / samples
            for k, seq in enumerate(res.sequences):
                m = measures(seq, field, piece.goals, seq.phases.get("interaction"), piece.mesh)
                chosen = res.task_goals[0][k]
                rows.append({
                    "object": piece.name, "category": piece.category, "action": piece.action,
                    "bearing": run.bearing, "distance": run.distance, "seed": run.seed, "sample": k,
                    "seconds": seconds, "failures": failures(m, piece.action),
                    "goal_chosen": np.round(np.concatenate([chosen.position, chosen.forward]), 4).tolist(),
                    **m,
                })  # fmt: skip
            if sheets is not None:
                sheets.mkdir(parents=True, exist_ok=True)
                contact_sheet(
                    sheets / f"{piece.name}_{run.bearing}_{run.distance:g}.png", res.sequences, piece,
                    f"{piece.name} ({piece.category}, x{piece.scale:g}): {run.bearing}, {run.distance:g} m",
                    [r["failures"] for r in rows[-samples:]],
                )  # fmt: skip
            first += 1
        if progress:
            mine = [r for r in rows if r["object"] == piece.name]
            worst = max(r["max_step_m"] for r in mine)
            failed = sum(bool(r["failures"]) for r in mine)
            print(f"{piece.name}: {len(mine)} samples, {failed} flagged, largest step {worst:.2f} m")
    return rows


def within(value: float, lo_hi: list[float]) -> bool:
    return bool(np.isfinite(value) and lo_hi[0] <= value <= lo_hi[1])


def aggregate(rows: list[dict], ranges: dict, real: list[dict]) -> dict:
    """Per category and measure: hoigen's median and share within the real range; the totals."""
    cats = sorted({r["category"] for r in rows})
    table = {}
    for cat in cats + ["all"]:
        mine = rows if cat == "all" else [r for r in rows if r["category"] == cat]
        entry = {"samples": len(mine), "measures": {}}
        keys = sorted({k for r in mine for k in _reported_of(r["action"])}, key=_order)
        for k in keys:
            have = [r for r in mine if k in _reported_of(r["action"])]
            v = np.array([r[k] for r in have], float)
            ok = [within(r[k], ranges[r["category"]][k]) for r in have]
            entry["measures"][k] = {
                "median": float(np.nanmedian(v)) if np.isfinite(v).any() else float("nan"),
                "pass_pct": 100.0 * float(np.mean(ok)),
                "real": ranges[cat][k] if cat in ranges else None,
                "counted": k not in NOT_COUNTED,
            }
        entry["all_pass_pct"] = 100.0 * float(np.mean([sample_passes(r, ranges) for r in mine]))
        entry["flagged_pct"] = 100.0 * float(np.mean([bool(r["failures"]) for r in mine]))
        entry["reached_pct"] = 100.0 * float(np.mean([r["reached"] for r in mine]))
        table[cat] = entry
    lie = [r for r in rows if r["action"] == "lie"]
    return {
        "categories": table,
        "pops": int(sum(r["max_step_m"] > POP_METRES for r in rows)),
        "largest_step_m": float(max(r["max_step_m"] for r in rows)),
        "real_largest_step_m": float(max(r["max_step_m"] for r in real)),
        "lie_along_every_bed": bool(lie)
        and all(r["lie_axis_deg"] <= 30.0 and r["lie_torso_deg"] > 60.0 for r in lie),
    }


def sample_passes(row: dict, ranges: dict) -> bool:
    return all(within(row[k], ranges[row["category"]][k]) for k in _measures_of(row["action"]))


def _order(k: str) -> int:
    return ORDER.index(k) if k in ORDER else len(ORDER)


def markdown(report: dict, header: str) -> str:
    a = report["aggregate"]
    lines = [header, ""]
    lines.append(
        f"Largest one-frame joint step: {a['largest_step_m']:.3f} m ({a['pops']} samples above "
        f"{POP_METRES} m; the real clips' largest {a['real_largest_step_m']:.3f} m). Lying along the "
        f"bed's length with the torso > 60 degrees from vertical on every lie sample: "
        f"{'yes' if a['lie_along_every_bed'] else 'no'}."
    )
    lines += ["", "| category | samples | reached | every measure in range | flagged |", "|---" * 5 + "|"]
    for cat, e in a["categories"].items():
        lines.append(
            f"| {cat} | {e['samples']} | {e['reached_pct']:.0f} % | {e['all_pass_pct']:.0f} % | "
            f"{e['flagged_pct']:.0f} % |"
        )
    lines += [
        "", "Per measure: hoigen's median, the share of samples in the real range [the range]; "
        "(reported) is not counted in \"every measure\" "
        "(``REPORTED``, ``SIT_REPORTED``, ``LIE_REPORTED``):", "",
    ]  # fmt: skip
    for cat, e in a["categories"].items():
        if cat == "all":
            continue
        cells = [
            f"{k}{'' if v['counted'] else ' (reported)'}: {v['median']:.2f}, {v['pass_pct']:.0f} % "
            f"[{v['real'][0]:.2f}, {v['real'][1]:.2f}]"
            for k, v in e["measures"].items()
        ]
        lines.append(f"- **{cat}**: " + "; ".join(cells))
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------- pictures
def _key_frames(seq, action_index: int) -> list[tuple[str, int]]:
    """(name, frame) of the moments a contact sheet shows."""
    from hoigen.pipeline.plausibility import held_frames

    T = seq.num_frames
    a, b = seq.phases.get("approach", (0, T // 3))
    held = held_frames(seq, action_index, seq.phases.get("interaction"))
    h0, h1 = (int(held[0]), int(held[-1])) if len(held) else (b, b)
    leave = seq.phases.get("leave", (h1, T - 1))
    marks = [("start", 0), ("walk", (a + b) // 2), ("arrive", max(h0 - 30, 0)), ("seated", h0),
             ("hold", (h0 + h1) // 2), ("get up", min(h1 + 15, T - 1)), ("leave", (leave[0] + leave[1]) // 2),
             ("end", T - 1)]  # fmt: skip
    return marks


def contact_sheet(path: Path, seqs, piece: Piece, title: str, flags: list[list[str]]) -> None:
    """Key frames of each sample over the object, side by side: a front and a side view row per sample
    (one axes per row, the key frames placed along it, which draws 10x faster than a grid of axes).
    The body is coloured by its label: grey Idle, blue Walk, red Sit, purple Liedown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from hoigen.data.skeleton import BODY_BONES
    from hoigen.eval.plots import _save

    fwd = piece.goals.forward[0]
    right = np.array([-fwd[2], 0.0, fwd[0]])  # the seat's right as seen from its front
    views = (("front", right), ("side", fwd))
    surface = np.asarray(piece.mesh.to_trimesh().sample(6000, seed=0))  # (N, 3): drawn as a dotted silhouette
    centre = np.asarray(piece.mesh.bounds).mean(0)
    colours = {0: "#7f7f7f", 1: "#1f77b4", 2: "#1f77b4", 3: "#d62728", 4: "#9467bd"}
    fig, axes = plt.subplots(2 * len(seqs), 1, figsize=(16, 2.2 * 2 * len(seqs)), squeeze=False)
    for s, seq in enumerate(seqs):
        marks = _key_frames(seq, piece.goals.action_index)
        for v, (view, axis) in enumerate(views):
            ax = axes[2 * s + v][0]
            x0, hs = 0.0, (surface - centre) @ axis  # (N,) the object along the view's horizontal
            for name, t in marks:
                p = seq.positions[t]  # (22, 3)
                hp = (p - centre) @ axis
                lo = min(hs.min(), hp.min()) - 0.1
                hi = max(hs.max(), hp.max(), lo + 1.2) + 0.1
                shift = x0 - lo
                ax.plot(hs + shift, surface[:, 1], ",", color="#c9a46c")
                bones = np.stack([hp[BODY_BONES] + shift, p[BODY_BONES, 1]], axis=-1)  # (21, 2, 2)
                ax.add_collection(LineCollection(bones, colors=colours.get(int(seq.labels[t]), "k"), lw=1.2))
                ax.text(x0 + 0.05, 2.05, f"{name} {t / seq.fps:.1f} s", fontsize=6, va="bottom")
                x0 += hi - lo
                ax.axvline(x0, color="k", lw=0.4)
            ax.axhline(0.0, color="k", lw=0.4)
            ax.set_xlim(0.0, x0)
            ax.set_ylim(-0.05, 2.3)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_ylabel(f"sample {s}\n{view}", fontsize=7)
    note = "; ".join(f"sample {s}: {', '.join(f)}" for s, f in enumerate(flags) if f) or "no sample flagged"
    fig.suptitle(f"{title}\n{note}", fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_measures(rows: list[dict], ranges: dict, png: Path) -> None:
    """One panel per measure: each sample's value per category, the real range as a band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hoigen.eval.plots import _save

    keys = ORDER
    cats = sorted({r["category"] for r in rows})
    fig, axes = plt.subplots(2, -(-len(keys) // 2), figsize=(3.2 * -(-len(keys) // 2), 6.4), squeeze=False)
    for ax in axes.ravel()[len(keys) :]:
        ax.axis("off")
    rng = np.random.default_rng(0)
    for ax, k in zip(axes.ravel(), keys, strict=False):
        for i, cat in enumerate(cats):
            mine = [r for r in rows if r["category"] == cat and k in _reported_of(r["action"])]
            v = np.array([r[k] for r in mine], float)
            v = v[np.isfinite(v)]
            if len(v) == 0:
                continue
            lo, hi = ranges[cat][k]
            ax.fill_between([i - 0.4, i + 0.4], lo, hi, color="#2ca02c", alpha=0.25, lw=0)
            ax.plot(i + rng.uniform(-0.25, 0.25, len(v)), v, ".", ms=3, color="#1f77b4")
        ax.set_xticks(range(len(cats)))
        ax.set_xticklabels(cats, rotation=45, fontsize=7)
        ax.set_title(k, fontsize=8)
    fig.suptitle("hoigen on unseen furniture (dots: samples; green: the real clips' range)", fontsize=9)
    fig.tight_layout()
    _save(fig, png)
    plt.close(fig)


def _finite(value):
    """NaN (a measure that does not apply) as JSON null."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def validation_pieces(objects_dir: Path, names: list[str] | None = None) -> list[Piece]:
    """The split's validation objects of ``objects_dir`` (or ``names``), loaded and scaled."""
    objects_dir = Path(objects_dir)
    if not (objects_dir / "index.json").is_file():
        raise HoigenError("no index.json: not a furniture folder (../shared/data/objects)", objects_dir)
    wanted = names or furniture_split()["validation"]
    missing = [n for n in wanted if not (objects_dir / n / "object.json").is_file()]
    if missing:
        raise HoigenError(f"no such object folder(s): {', '.join(missing[:3])}", objects_dir)
    return [load_piece(objects_dir / n) for n in wanted]


def evaluate_furniture(
    objects_dir: Path, real_dir: Path, weights, out: Path, samples: int = 2,
    sampling: SamplingOptions | None = None, names: list[str] | None = None, distances=DISTANCES,
    progress: bool = True, method: str = "hoigen",
) -> dict:  # fmt: skip
    """Run the benchmark (by the chain ``method``) and write its report into ``out`` (module docstring)."""
    from hoigen.io.atomic import write_texts

    sampling = sampling or SamplingOptions()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pieces = validation_pieces(objects_dir, names)
    real = real_rows(real_dir, out / "real_clips.json")
    ranges = real_ranges(real)
    rows = run_benchmark(pieces, weights, samples, sampling, distances, progress, out / "sheets", method)
    report = {
        "objects": [p.name for p in pieces], "method": method, "samples": samples,
        "distances": list(distances),
        "bearings": BEARINGS, "sampling": asdict(sampling), "seconds": round(time.perf_counter() - t0, 1),
        "ranges": ranges,
        "aggregate": aggregate(rows, ranges, real), "rows": rows, "real": real,
    }  # fmt: skip
    header = (
        f"# Unseen furniture ({method}): {len(pieces)} objects x {len(BEARINGS)} bearings x "
        f"{len(distances)} distances x {samples} samples, seed {sampling.seed}"
    )
    write_texts(
        out,
        {"furniture.json": json.dumps(_finite(report), indent=1), "furniture.md": markdown(report, header)},
    )
    plot_measures(rows, ranges, out / "furniture.png")
    return report
