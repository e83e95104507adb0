"""scripts/ship_weights.py --stage: one stage replaced in fp16, statistics kept fp32, the rest untouched."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "ship_weights.py"


def _stage_folder(path: Path, stage: str, step: int) -> None:
    path.mkdir(parents=True)
    tensors = {"layer.weight": torch.randn(4, 3), "stats.mean": torch.randn(3), "steps": torch.arange(3)}
    save_file(tensors, str(path / "model.safetensors"))
    cfg = {"stage": stage, "model_class": "MilestoneDenoiser", "step": step}
    cfg["train_config"] = {"batch_size": 64}
    (path / "config.json").write_text(json.dumps(cfg))


@pytest.mark.slow  # 3-7 s: runs in CI's slow set
def test_one_stage_from_a_snapshot_folder(tmp_path):
    snap = tmp_path / "milestone_curve" / "step_29000"
    _stage_folder(snap, "milestone", 29000)
    out = tmp_path / "weights"
    (out / "motion").mkdir(parents=True)
    (out / "motion" / "config.json").write_text("{}")  # another stage: must stay as it is
    (out / "MODEL_CARD.md").write_text("card\n")
    res = subprocess.run(
        [sys.executable, str(SCRIPT), str(snap), "--stage", "milestone", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert "| milestone | MilestoneDenoiser | 29000 | 64 | (not logged) |" in res.stdout
    shipped = load_file(str(out / "milestone" / "model.safetensors"))
    source = load_file(str(snap / "model.safetensors"))
    assert shipped["layer.weight"].dtype == torch.float16
    assert torch.allclose(shipped["layer.weight"].float(), source["layer.weight"], atol=1e-3)
    assert shipped["stats.mean"].dtype == torch.float32
    assert torch.equal(shipped["stats.mean"], source["stats.mean"])
    assert torch.equal(shipped["steps"], source["steps"])
    assert json.loads((out / "milestone" / "config.json").read_text())["step"] == 29000
    assert (out / "motion" / "config.json").read_text() == "{}"
    assert (out / "MODEL_CARD.md").read_text() == "card\n"
    assert not (out / "fd_reference.npz").exists()
    assert not list(out.rglob("*.tmp"))
