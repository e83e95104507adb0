"""The benchmark protocol (method_spec.md section 3): methods x held-out clips -> report.json / report.md.

For each clip folder (SAMP format): the start is the clip's first valid frame (position, heading,
pose), the end its last frame, the object its mesh (placed by ``object_to_world``), the action
``lie`` when it has any Liedown frame else ``sit``, and the PE/RE goal its annotated pelvis goal.
Every method gets the same seeds and starts (paired comparison). Finished (method, clip) results are
saved under ``REPORT_DIR/samples/`` and not redone. FD is measured against the statistics shipped with
the weights (``hoigen.eval.reference``: the training split) or, given training clips, against theirs.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoigen.data import features as F
from hoigen.data.clips import LIEDOWN, SIT, find_clips, load_clip
from hoigen.data.sequence import MotionSequence
from hoigen.diffusion import SamplingOptions
from hoigen.diffusion.sampling import use_bf16
from hoigen.errors import HoigenError
from hoigen.eval.body import (
    foot_sliding,
    foot_sliding_contact,
    locomotion_frames,
    pe_re,
    penetration,
    seconds_over_object,
)
from hoigen.eval.bootstrap import bootstrap_ci, paired_bootstrap_diff
from hoigen.eval.curves import curve_distances
from hoigen.eval.diversity import apd_motion, apd_pose, apd_trajectory
from hoigen.eval.fd import REFERENCE_POOLING, fd_report, phase_feature_stats
from hoigen.eval.fd_interval import fd_jackknife, paired_jackknife
from hoigen.eval.gait import ankle_lift_cm, toe_speed_floor
from hoigen.eval.phases import mid_interaction_frame, success
from hoigen.eval.reference import SHIPPED_REFERENCE, FdReference, read_reference
from hoigen.geometry.object_field import ObjectField, rigid_part
from hoigen.io.mesh import load_mesh
from hoigen.pipeline.engine.ablations import CHAINS

# ours, the clips themselves, then every other chain (baselines, ablations)
METHODS = ("hoigen", "gt", *(m for m in CHAINS if m != "hoigen"))
# report.md's columns: the paper's Table 1, then the curve distances (method_spec 3.4b)
TABLE_COLUMNS = (
    "FD",
    "FD_1",
    "APD_M",
    "APD_P",
    "APD_T",
    "PE",
    "RE",
    "penetration",
    "sliding",
    "success",
    "curve_pose",
    "curve_traj",
    "ankle_lift",
    "toe_speed",
    "over_object_s",
)
# what case_metrics measures per clip (FD and FD_1 are computed over all clips at once)
PER_CLIP_METRICS = tuple(c for c in TABLE_COLUMNS if not c.startswith("FD")) + (
    "penetration_depth_cm",
    "sliding_contact",
)
CURVE_STEP = 3  # curve distances on every 3rd frame (10 fps): the O(T^2) programme 9x cheaper
PAPER_SAMP = {
    "FD": 22.34,
    "APD_M": 4.06,
    "APD_P": 4.52,
    "APD_T": 91.38,
    "PE": 0.39,
    "RE": 0.32,
    "penetration": 4.00,
    "sliding": 0.50,
}


@dataclass
class Case:
    """One evaluation clip."""

    name: str
    action: str  # "sit" | "lie"
    start: tuple[float, float, float]  # x, z, yaw degrees
    end: tuple[float, float, float]
    start_pose: np.ndarray  # (264,)
    mesh_local: object  # trimesh in the object's rigid local frame
    placement: np.ndarray  # (4, 4) rigid object -> world
    goal_position: np.ndarray  # (3,)
    goal_forward: np.ndarray  # (3,)
    gt: MotionSequence


def _xz_yaw(root: np.ndarray) -> tuple[float, float, float]:
    return float(root[0]), float(root[1]), float(np.degrees(np.arctan2(root[2], root[3])))


def load_case(folder: Path) -> Case:
    clip = load_clip(folder)
    m = clip.motion
    roots = F.root_from_joints(m.positions)
    pose = F.pose_features(m.positions, m.rotations, roots, clip.fps)
    placement = rigid_part(clip.object_to_world)
    mesh = load_mesh(clip.mesh_path)
    mesh.apply_transform(np.linalg.inv(placement))
    action = "lie" if np.any(clip.actions[:, LIEDOWN] >= 1.0) else "sit"
    if clip.goal_pelvis_to_world is not None:
        g = clip.goal_pelvis_to_world
        goal_pos, goal_fwd = g[:3, 3].copy(), -g[:3, 2] / np.linalg.norm(g[:3, 2])
    else:  # the mid-interaction frame of the clip itself
        t = mid_interaction_frame(clip.labels, SIT if action == "sit" else LIEDOWN)
        goal_pos, goal_fwd = m.positions[t, 0], np.array([roots[t, 2], 0.0, roots[t, 3]])
    if action == "lie":  # lie goals face along the body: use the root heading at the goal
        t = clip.goal_frame if clip.goal_frame is not None else mid_interaction_frame(clip.labels, LIEDOWN)
        goal_fwd = np.array([roots[t, 2], 0.0, roots[t, 3]])
    goal_fwd[1] = 0.0
    goal_fwd /= np.linalg.norm(goal_fwd)
    gt = MotionSequence(
        m.positions,
        m.rotations,
        roots,
        clip.labels,
        clip.contacts if clip.contacts is not None else np.zeros((clip.num_frames, 5)),
        m.offsets,
        clip.fps,
    )
    return Case(
        clip.name,
        action,
        _xz_yaw(roots[0]),
        _xz_yaw(roots[-1]),
        pose[0].astype(np.float64),
        mesh,
        placement,
        goal_pos,
        goal_fwd,
        gt,
    )


def clip_goal(case: Case) -> tuple[float, float, float, float]:
    """The clip's annotated pelvis goal as (x, y, z, yaw degrees)."""
    yaw = float(np.degrees(np.arctan2(case.goal_forward[0], case.goal_forward[2])))
    return (*(float(v) for v in case.goal_position), yaw)


def run_method(
    method: str, case: Case, weights, samples: int, sampling: SamplingOptions, goal_from_clip: bool = False
) -> list[MotionSequence]:
    """The K sequences of one method on one clip (``goal_from_clip``: at the clip's own goal)."""
    if method == "gt":
        return [case.gt]
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.request import new_request, one_object

    req = new_request(
        one_object(case.mesh_local, case.placement, case.action, case.name),
        start=case.start,
        end=case.end,
        start_pose=case.start_pose,
        samples=samples,
        sampling=sampling,
        goal=clip_goal(case) if goal_from_clip else None,
        method=method,
    )
    return generate(req, weights).sequences


def _cached_run(report_dir: Path, method: str, case: Case, weights, run: dict) -> list[MotionSequence]:
    """``run_method(method, case, weights, **run)``, saved under REPORT_DIR/samples and reused."""
    from hoigen.export.files import read_npz, write_npz

    folder = report_dir / "samples" / method / case.name
    done = folder / "done.json"
    if done.exists():
        n = json.loads(done.read_text())["samples"]
        return [read_npz(folder / f"sample_{k}.npz") for k in range(n)]
    seqs = run_method(method, case, weights, **run)
    folder.mkdir(parents=True, exist_ok=True)
    for k, s in enumerate(seqs):
        write_npz(folder / f"sample_{k}.npz", s)
    done.write_text(json.dumps({"samples": len(seqs)}))
    return seqs


def gt_feature_stats(folders: list[Path]) -> tuple[dict, dict]:
    """``phase_feature_stats`` of the clips' own motion with the ground truth's settings (method_spec 3.4a):
    (mu, sigma) and frame count per FD key."""
    return phase_feature_stats([load_case(f).gt for f in folders], pooling=REFERENCE_POOLING)


def reference_stats(train_folders: list[Path], cache: Path) -> dict:
    """FD reference statistics (mu, sigma per FD key) of the training clips, cached in ``cache``."""
    if cache.exists():
        with np.load(cache) as f:
            return {k: (f[f"{k}.mu"], f[f"{k}.sigma"]) for k in {n.rsplit(".", 1)[0] for n in f.files}}
    stats, _ = gt_feature_stats(train_folders)
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_name(f".{cache.name}.tmp.npz")
    np.savez(
        tmp, **{f"{k}.mu": v[0] for k, v in stats.items()}, **{f"{k}.sigma": v[1] for k, v in stats.items()}
    )
    os.replace(tmp, cache)
    return stats


def object_footprint(field: ObjectField):
    """The floor footprint of the object (``FloorMap``, 5 cm cells), for ``seconds_over_object``."""
    from hoigen.geometry.scene_field import FloorMap

    lo, hi = field.world_floor_box()
    return FloorMap([field], lo - 0.3, hi + 0.3)


def case_metrics(case: Case, seqs: list[MotionSequence], field: ObjectField, footprint) -> dict:
    """Per-clip metrics of one method's K sequences (``footprint``: the clip's ``object_footprint``)."""
    act = SIT if case.action == "sit" else LIEDOWN
    pe, re, pen, pen_depth, slide, slide_c, ok, curve_pos, curve_traj = ([] for _ in range(9))
    lift, toe = [ankle_lift_cm(s) for s in seqs], [toe_speed_floor(s) for s in seqs]
    over = [seconds_over_object(s, footprint) for s in seqs]
    for s in seqs:
        p, r = pe_re(s, case.goal_position, case.goal_forward)
        pe.append(p)
        re.append(r)
        pr = penetration(s, field)
        pen.append(pr.ratio)
        pen_depth.append(pr.depth_mean)
        slide.append(foot_sliding(s, locomotion_frames(s)))
        slide_c.append(foot_sliding_contact(s, frames=locomotion_frames(s)))
        ok.append(success(s.labels, act))
        c = curve_distances(s, case.gt, step=CURVE_STEP)
        curve_pos.append(np.nanmean([c["approach/position"], c["leave/position"]]))
        curve_traj.append(np.nanmean([c["approach/traj_pos"], c["leave/traj_pos"]]))
    out = {
        "curve_pose": curve_pos,
        "curve_traj": curve_traj,
        "PE": pe,
        "RE": re,
        "penetration": pen,
        "penetration_depth_cm": pen_depth,
        "sliding": slide,
        "sliding_contact": slide_c,
        "success": [float(x) for x in ok],
        "ankle_lift": lift,
        "toe_speed": toe,
        "over_object_s": over,
    }
    if len(seqs) > 1:
        out["APD_P"] = [apd_pose(seqs, interaction_action=act)["rot"]]
        out["APD_T"] = [apd_trajectory(seqs, interaction_action=act)["pos"]]
        out["APD_M"] = [apd_motion(seqs, interaction_action=act)]
    return out


def select_clips(folders: list[Path], clips: list[str] | None) -> list[Path]:
    """Keep the named clips (``["holdout"]``: the default held-out split); None keeps all."""
    if not clips:
        return folders
    if clips == ["holdout"]:
        from hoigen.data.build import DEFAULT_HOLDOUT

        clips = list(DEFAULT_HOLDOUT)
    keep = [f for f in folders if f.name in clips]
    missing = sorted(set(clips) - {f.name for f in keep})
    if missing:
        raise HoigenError(f"clips not found: {', '.join(missing)}", folders[0].parent)
    return keep


UNITS = {
    "PE": "cm",
    "RE": "degrees",
    "penetration": "% of frames with a body point >2 cm inside",
    "penetration_depth_cm": "cm",
    "sliding": "cm/frame (lower foot, approach+leave)",
    "sliding_contact": "cm/frame when the lower foot is below 5 cm",
    "over_object_s": "s per sample walking (labelled Walk) with the pelvis over the object footprint",
    "success": "%",
    "APD_T": "cm",
    "APD_P": "6D axes distance",
    "APD_M": "mixed (m, axes)",
    "FD": "all-features Gaussian Frechet distance, reference 'Average'",
    "FD_1": "the same on the first sample of each clip only (the gt row's sample size)",
    "curve_pose": "cm, discrete Frechet distance of root-relative joint positions to the clip's own "
    "motion (method_spec 3.4b), mean of approach and leave, 10 fps",
    "curve_traj": "cm, the same for the root xz track relative to the clip's first root",
    "ankle_lift": "cm, 95th-percentile ankle height above its floor level on walk frames (hoigen.eval.gait)",
    "toe_speed": "m/s, median speed of a planted toe on walk frames",
}


@dataclass(frozen=True)
class EvalOptions:
    """Settings of one protocol run; every method gets the same ones (a paired comparison).

    ``clips``: the clip names to keep (``("holdout",)``: ``hoigen.data.build.DEFAULT_HOLDOUT``), None
    keeps every clip of the data folders. ``train_data``: clip folders whose clips, less the evaluated
    ones, give the FD reference statistics; None: the statistics shipped with the weights
    (``hoigen.eval.reference``, the training split, which excludes the held-out clips).
    """

    samples: int = 10
    sampling: SamplingOptions = field(default_factory=SamplingOptions)  # its seed seeds the bootstrap too
    goal_from_clip: bool = False
    clips: tuple[str, ...] | None = None
    train_data: tuple[Path, ...] | None = None
    progress: bool = True
    fd_interval: bool = False  # FD's jackknife interval (``hoigen.eval.fd_interval``), ~90 s per method


@dataclass
class Runs:
    """The methods' results on the clips, as ``run_methods`` returns them."""

    cases: list[Case]
    metrics: dict[str, dict[str, dict]]  # method -> clip -> metric -> per-sample values (case_metrics)
    sequences: dict[str, dict[str, list[MotionSequence]]]  # method -> clip -> its K sequences
    weights: object | None  # the loaded weights; None when every method is "gt"


def run_methods(
    folders: list[Path], weights_dir: Path | None, methods: list[str], report_dir: Path, options: EvalOptions
) -> Runs:
    """Every method on every clip folder, measured per clip (finished runs reused from REPORT_DIR/samples)."""
    from tqdm import tqdm

    weights = None
    if any(m != "gt" for m in methods):
        from hoigen.models.weights import load_weights

        weights = load_weights(weights_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    run = dict(samples=options.samples, sampling=options.sampling, goal_from_clip=options.goal_from_clip)
    runs = Runs([], {m: {} for m in methods}, {m: {} for m in methods}, weights)
    for folder in tqdm(folders, desc="clips", disable=not options.progress):
        case = load_case(folder)
        runs.cases.append(case)
        field_world = ObjectField(case.mesh_local.copy().apply_transform(case.placement), case.placement)
        footprint = object_footprint(field_world)
        for m in methods:
            seqs = _cached_run(report_dir, m, case, weights, run)
            runs.metrics[m][case.name] = case_metrics(case, seqs, field_world, footprint)
            runs.sequences[m][case.name] = seqs
    return runs


def fd_reference(evaluated: set[str], report_dir: Path, options: EvalOptions) -> FdReference:
    """The FD reference: of ``options.train_data`` less the ``evaluated`` clips (cached in REPORT_DIR), else
    the shipped one; HoigenError where the shipped one holds an evaluated clip (never a reference for itself).
    """
    if options.train_data:
        train = [f for f in find_clips(list(options.train_data)) if f.name not in evaluated]
        stats = reference_stats(train, report_dir / "fd_reference.npz")
        return FdReference(stats, tuple(f.name for f in train), f"--train-data ({len(train)} clips)")
    ref = read_reference()
    inside = sorted(evaluated & set(ref.clips))
    if inside:
        raise HoigenError(
            f"the shipped FD reference holds the evaluated clips {', '.join(inside)} (training split): "
            "evaluate held-out clips (--clips holdout) or pass --train-data",
            SHIPPED_REFERENCE,
        )
    return ref


def _method_row(
    runs: Runs, method: str, seed: int, reference: FdReference, fd_interval: bool = False
) -> dict:
    """One row of the report: mean and bootstrap 95% CI of each per-clip metric, then FD and FD_1 (and,
    with ``fd_interval``, FD's jackknife interval and replicates: ``FD_ci95``, ``FD_jackknife``)."""
    per = runs.metrics[method]
    row = {}
    for key in PER_CLIP_METRICS:
        vals = np.concatenate([np.asarray(per[c].get(key, []), float) for c in per]) if per else []
        vals = np.asarray(vals, float)
        vals = vals[np.isfinite(vals)]
        if len(vals):
            lo, hi = bootstrap_ci(vals, seed=seed)
            row[key] = round(float(vals.mean()), 4)
            row[f"{key}_ci95"] = [round(float(lo), 4), round(float(hi), 4)]
    every = [s for seqs in runs.sequences[method].values() for s in seqs]
    fd = fd_report(every, reference.stats, method="eigh")
    row["FD"] = round(float(fd.get("all/average", np.nan)), 4)
    row["FD_detail"] = {k: round(float(v), 4) for k, v in fd.items()}
    # the same with one sequence per clip, the sample size of the gt row: FD is biased upward
    # by small samples (a Gaussian fitted to 1807-d features), so only this one compares to gt
    first = [seqs[0] for seqs in runs.sequences[method].values()]
    fd1 = fd if len(first) == len(every) else fd_report(first, reference.stats, method="eigh")
    row["FD_1"] = round(float(fd1.get("all/average", np.nan)), 4)
    groups = [g for seqs in runs.sequences[method].values() for g in range(len(seqs))] if fd_interval else []
    if max(groups, default=0) >= 2:
        jk = fd_jackknife(every, groups, reference.stats)
        row["FD_ci95"] = [round(jk["low"], 4), round(jk["high"], 4)]
        row["FD_jackknife"] = {"replicates": [round(v, 6) for v in jk["replicates"]], "FD": jk["FD"]}
    if "success" in row:
        row["success"] = round(row["success"] * 100.0, 2)  # percent
    return row


def aggregate(runs: Runs, options: EvalOptions, reference: FdReference) -> dict:
    """The report: per-method rows (``_method_row``: metrics with bootstrap CIs, FD against ``reference``),
    the per-clip values, paired differences to hoigen and the protocol's settings and units."""
    weights, methods = runs.weights, list(runs.metrics)
    s = options.sampling
    rows = {m: _method_row(runs, m, s.seed, reference, options.fd_interval) for m in methods}
    paired = paired_differences(runs.metrics, methods, s.seed)
    for m, diffs in paired.items():
        if "FD_jackknife" in rows[m] and "FD_jackknife" in rows.get("hoigen", {}):
            fd = paired_jackknife(rows[m]["FD_jackknife"], rows["hoigen"]["FD_jackknife"])
            diffs["FD"] = {k: round(float(v), 4) for k, v in fd.items()}
    precision = s.precision
    if weights is not None:  # what "auto" resolved to on this device
        precision = ("fp32", "bf16")[use_bf16(s.precision, weights.device)]
    return {
        "methods": rows,
        "per_clip": runs.metrics,
        "paired_vs_hoigen": paired,
        "protocol": {
            "clips": [c.name for c in runs.cases],
            "samples_per_clip": options.samples,
            "seed": s.seed,
            "steps": s.steps,
            "precision": precision,
            "goal_from_clip": options.goal_from_clip,
            "milestone_guidance": s.milestone_guidance,
            "walk_speeds": s.walk_speeds,
            "weights": None if weights is None else str(weights.folder),
            "fd_reference": reference.source,
            "fd_interval": "jackknife over the sample index (hoigen.eval.fd_interval)"
            if options.fd_interval
            else None,
            "units": dict(UNITS),
        },
    }


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_report(report: dict, report_dir: Path, runs: Runs) -> None:
    """report.json, report.md and (where matplotlib is installed) the plots into ``report_dir``."""
    _write_text(report_dir / "report.json", json.dumps(report, indent=1))
    _write_text(report_dir / "report.md", markdown_table(report))
    seqs = {m: [s for v in by_clip.values() for s in v] for m, by_clip in runs.sequences.items()}
    try:
        from hoigen.eval.plots import plot_report

        plot_report(report, report_dir, runs.cases, seqs)
    except ImportError:
        pass


def evaluate(
    data: list[Path],
    weights_dir: Path | None,
    methods: list[str],
    report_dir: Path,
    options: EvalOptions = EvalOptions(),
) -> dict:
    """Run the protocol: run the methods, aggregate, write REPORT_DIR/report.{json,md} and plots.

    Raises HoigenError for an unknown method or clip name, or an FD reference that cannot be used,
    before any method runs.
    """
    t0 = time.perf_counter()
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise HoigenError(f"unknown methods {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    folders = select_clips(find_clips(data), list(options.clips) if options.clips else None)
    reference = fd_reference({f.name for f in folders}, report_dir, options)
    runs = run_methods(folders, weights_dir, methods, report_dir, options)
    report = aggregate(runs, options, reference)
    report["protocol"]["seconds"] = round(time.perf_counter() - t0, 1)
    write_report(report, report_dir, runs)
    return report


PAIRED_METRICS = (
    "PE",
    "RE",
    "penetration",
    "sliding",
    "success",
    "APD_T",
    "APD_P",
    "APD_M",
    "curve_pose",
    "curve_traj",
    "ankle_lift",
    "toe_speed",
    "over_object_s",
)


def paired_differences(per: dict, methods: list[str], seed: int) -> dict:
    """method - hoigen per metric, paired by clip and sample (same seeds and starts), bootstrap 95% CI."""
    out: dict = {}
    if "hoigen" not in per:
        return out
    for m in methods:
        if m in ("hoigen", "gt"):
            continue
        out[m] = {}
        for key in PAIRED_METRICS:
            a, b = [], []
            for clip, vals in per["hoigen"].items():
                other = per[m].get(clip, {}).get(key, [])
                mine = vals.get(key, [])
                if len(other) == len(mine):
                    a.extend(other)
                    b.extend(mine)
            if len(a) >= 2:
                d = paired_bootstrap_diff(np.asarray(a, float), np.asarray(b, float), seed=seed)
                out[m][key] = {k: round(float(v), 4) for k, v in d.items()}
    return out


def markdown_table(report: dict) -> str:
    cols = TABLE_COLUMNS
    lines = ["| method | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for m, row in report["methods"].items():
        lines.append(f"| {m} | " + " | ".join("-" if c not in row else f"{row[c]:.2f}" for c in cols) + " |")
    lines.append(
        "| paper (SAMP) | "
        + " | ".join(f"{PAPER_SAMP[c]:.2f}" if c in PAPER_SAMP else "-" for c in cols)
        + " |"
    )
    p = report["protocol"]
    lines += [
        "",
        f"{len(p['clips'])} clips ({', '.join(p['clips'])}), {p['samples_per_clip']} samples each, "
        f"{p['steps']} DDIM steps, seed {p['seed']}, FD reference {p['fd_reference']}. Units: "
        + "; ".join(f"{k} {v}" for k, v in p["units"].items())
        + ".",
    ]
    with_ci = [m for m, row in report["methods"].items() if "FD_ci95" in row]
    if with_ci:
        lines += [
            "",
            "FD with its 95 % interval (jackknife over the sample index) and, paired, minus hoigen's:",
            "",
        ]
        lines += ["| method | FD | 95 % interval | minus hoigen | 95 % interval |", "|---|---|---|---|---|"]
        for m in with_ci:
            row, d = report["methods"][m], report.get("paired_vs_hoigen", {}).get(m, {}).get("FD")
            lo, hi = row["FD_ci95"]
            diff = f"{d['diff']:+.2f} | {d['low']:+.2f} to {d['high']:+.2f}" if d else "- | -"
            lines.append(f"| {m} | {row['FD']:.2f} | {lo:.2f} to {hi:.2f} | {diff} |")
    phases = ("approach", "interaction", "leave", "average")
    if any("FD_detail" in row for row in report["methods"].values()):
        lines += [
            "",
            "FD per phase (all / pose / traj features; 'average' = [approach + leave + "
            "(lie + 5 sit) / 6] / 3, method_spec 3.4a):",
            "",
            "| method | " + " | ".join(phases) + " |",
            "|---" * (len(phases) + 1) + "|",
        ]
        for m, row in report["methods"].items():
            d = row.get("FD_detail", {})
            cell = [
                " / ".join(
                    f"{d[f'{part}/{ph}']:.2f}" if f"{part}/{ph}" in d else "-"
                    for part in ("all", "pose", "traj")
                )
                for ph in phases
            ]
            lines.append(f"| {m} | " + " | ".join(cell) + " |")
    return "\n".join(lines) + "\n"
