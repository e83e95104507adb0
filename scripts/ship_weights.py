"""Copy a trained run into the package as the shipped weights, in fp16, with a model card.

Usage: python scripts/ship_weights.py RUN_DIR [--out src/hoigen/weights] [--eval REPORT_DIR] [--samp DIR]
       python scripts/ship_weights.py RUN_DIR --stage milestone [--stage ...] [--out ...]
       python scripts/ship_weights.py --only-fd-reference [--out ...] [--samp DIR]
Each stage folder gets config.json and model.safetensors (weights fp16, statistics fp32); the
training state is left behind. fd_reference.npz holds the FD reference statistics of the SAMP
training split (every clip of --samp but hoigen.data.build.DEFAULT_HOLDOUT, the held-out clips),
which `hoigen evaluate` uses without --train-data. MODEL_CARD.md records data, licence, steps, final
losses and date, and the evaluation table when --eval names a report folder. With --stage only those
stages are replaced (from RUN_DIR/STAGE, or RUN_DIR itself where it is that stage's folder, e.g. a
learning-curve snapshot); the FD reference and the model card are left alone, and the card row to
put in is printed.
"""

import argparse
import datetime
import json
import shutil
from pathlib import Path

import torch
from safetensors.torch import load_file, save

from hoigen.data.build import DEFAULT_HOLDOUT
from hoigen.data.clips import find_clips
from hoigen.eval.protocol import gt_feature_stats
from hoigen.eval.reference import write_reference
from hoigen.io.atomic import atomic_write
from hoigen.train import STAGES

REPO = Path(__file__).resolve().parents[1]


def final_metrics(stage_dir: Path) -> dict:
    lines = [json.loads(x) for x in (stage_dir / "metrics.jsonl").read_text().splitlines() if x.strip()]
    return lines[-1] if lines else {}


def ship_fd_reference(samp: Path, out: Path) -> int:
    """fd_reference.npz of the training split of ``samp`` into ``out``; returns the number of clips."""
    train = [f for f in find_clips([samp]) if f.name not in DEFAULT_HOLDOUT]
    stats, counts = gt_feature_stats(train)
    write_reference(out / "fd_reference.npz", stats, counts, [f.name for f in train])
    return len(train)


def ship_stage(stage: str, src: Path, dst: Path) -> str:
    """Copy one trained stage ``src`` to ``dst`` in fp16 (statistics fp32); returns its model-card row.

    Losses come from ``src/metrics.jsonl`` when the run has one (a learning-curve snapshot does not;
    its row then says so)."""
    tensors = load_file(str(src / "model.safetensors"))
    half = {
        k: v.half() if v.is_floating_point() and not k.startswith("stats.") else v for k, v in tensors.items()
    }
    config = (src / "config.json").read_text()
    dst.mkdir(parents=True, exist_ok=True)
    with atomic_write(dst / "model.safetensors") as f:
        f.write(save(half, metadata={"dtype": "float16 weights, float32 statistics"}))
    with atomic_write(dst / "config.json", "w") as f:
        f.write(config)
    cfg = json.loads(config)
    m = final_metrics(src) if (src / "metrics.jsonl").exists() else {}
    losses = ", ".join(f"{k} {v:.4f}" for k, v in m.items() if k.startswith(("loss", "l1", "ce")))
    size = (dst / "model.safetensors").stat().st_size / 1e6
    return (
        f"| {stage} | {cfg['model_class']} | {cfg['step']} | {cfg['train_config']['batch_size']} | "
        f"{losses or '(not logged)'} | {size:.1f} MB |"
    )


def stage_source(run: Path, stage: str) -> Path:
    """RUN/STAGE, or RUN itself where it is one stage's folder (a learning-curve snapshot)."""
    if (run / "config.json").exists() and json.loads((run / "config.json").read_text())["stage"] == stage:
        return run
    return run / stage


def main():
    p = argparse.ArgumentParser()
    p.add_argument("run", type=Path, nargs="?", help="the trained run (not with --only-fd-reference)")
    p.add_argument("--out", type=Path, default=REPO / "src/hoigen/weights")
    p.add_argument("--eval", type=Path, default=None)
    p.add_argument("--samp", type=Path, default=REPO.parent / "shared/data/samp", help="SAMP clips")
    p.add_argument("--only-fd-reference", action="store_true", help="(re)write fd_reference.npz only")
    p.add_argument("--stage", action="append", choices=STAGES, help="replace only this stage (repeatable)")
    a = p.parse_args()
    if (a.run is None) != a.only_fd_reference:
        p.error("give RUN_DIR or --only-fd-reference")
    a.out.mkdir(parents=True, exist_ok=True)
    if a.stage:
        for stage in a.stage:
            print(ship_stage(stage, stage_source(a.run, stage), a.out / stage))
        return
    n_ref = ship_fd_reference(a.samp, a.out)
    if a.only_fd_reference:
        print(f"wrote {a.out / 'fd_reference.npz'} ({n_ref} training clips)")
        return
    rows = []
    for stage in STAGES:
        if not (a.run / stage / "model.safetensors").exists():
            print(f"skip {stage}: not trained")
            continue
        rows.append(ship_stage(stage, a.run / stage, a.out / stage))
    skeleton = a.run / "skeleton.npz"
    if skeleton.exists():
        shutil.copy(skeleton, a.out / "skeleton.npz")
    ref_mb = (a.out / "fd_reference.npz").stat().st_size / 1e6
    total = sum(f.stat().st_size for f in a.out.rglob("*") if f.is_file()) / 1e6 - ref_mb
    card = [
        "# hoigen shipped weights (preset `cpu`)",
        "",
        f"Date: {datetime.date.today().isoformat()}. Trained with `scripts/train_cpu_weights.sh` "
        "(two single-threaded stage chains in parallel on the 2-core CPU machine), torch "
        f"{torch.__version__}. Weights stored in fp16 ({total:.1f} MB in all), statistics in fp32.",
        "",
        "**Data:** the SAMP motion-capture clips of `shared/data/samp` (59 training clips plus their "
        "left/right mirrors; the 7 clips of `hoigen.data.build.DEFAULT_HOLDOUT` held out), and for GoalNet "
        "the furniture of `shared/data/objects` (a fifth of the objects, chosen by name hash, held out).",
        "",
        "**Licence:** inherited from the data: SAMP (Hassan et al., ICCV 2021) non-commercial scientific "
        "research only; ShapeNet terms for the furniture (non-commercial research and education). "
        "Not for commercial use.",
        "",
        "`single-stage` is the evaluation's one-DDPM baseline (`hoigen evaluate --method single-stage`), "
        "not part of the generation chain.",
        "",
        "`fd_reference.npz`: the FD reference statistics of `hoigen evaluate` without `--train-data`, "
        f"from the {n_ref} training clips only (the held-out clips excluded): frame count, mean (fp32) "
        "and covariance (upper triangle, fp16) of the approach, leave, sit and lie frames "
        f"(`hoigen.eval.reference`, {ref_mb:.1f} MB).",
        "",
        "| stage | model | steps | batch | final losses (last logged step) | size |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    if a.eval and (a.eval / "report.md").exists():
        card += ["## Evaluation (held-out clips)", "", (a.eval / "report.md").read_text()]
    (a.out / "MODEL_CARD.md").write_text("\n".join(card) + "\n")
    print(f"wrote {a.out} ({total:.1f} MB of weights, {ref_mb:.1f} MB of FD reference)")


if __name__ == "__main__":
    main()
