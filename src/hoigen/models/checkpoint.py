"""Self-describing checkpoints: a folder with ``config.json`` + ``model.safetensors`` (+ ``train_state.pt``).

``config.json`` holds the stage name, the model class and its resolved config dataclass, the
scheduler config and the training config; ``model.safetensors`` holds the weights (the EMA weights
when EMA is on) plus the normalisation statistics as ``stats.<group>.<mean|std|lo|hi>`` tensors, so
sampling rebuilds everything from the folder alone. ``train_state.pt`` (plain tensors and dicts)
holds what resuming needs: optimizer, raw weights, EMA, RNG states and the data-order position.
Each file is written under a temporary name and renamed; the step recorded in all three must agree.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from hoigen.data.stats import Stats
from hoigen.errors import HoigenError
from hoigen.models.registry import by_model_class

FORMAT_VERSION = 1


def _replace(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def save_checkpoint(
    folder: str | Path,
    stage: str,
    model: torch.nn.Module,
    stats: Stats | None,
    step: int,
    extra_config: dict | None = None,
    train_state: dict | None = None,
    weights: dict[str, torch.Tensor] | None = None,
) -> None:
    """Write a checkpoint folder atomically file by file (train_state, weights, then config.json).

    ``weights`` overrides the model's own state dict (e.g. the EMA weights).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = type(model).__name__
    if by_model_class(name) is None:
        raise ValueError(f"unknown model class {name}")
    tensors = {k: v.detach().cpu().contiguous() for k, v in (weights or model.state_dict()).items()}
    if stats is not None:
        tensors.update(
            {f"stats.{k}": torch.from_numpy(np.ascontiguousarray(v)) for k, v in stats.flat().items()}
        )
    if train_state is not None:
        _replace(folder / "train_state.pt", lambda p: torch.save({**train_state, "step": step}, p))
    _replace(folder / "model.safetensors", lambda p: save_file(tensors, str(p), metadata={"step": str(step)}))
    config = {
        "format": FORMAT_VERSION,
        "stage": stage,
        "model_class": name,
        "model_config": dataclasses.asdict(model.config),
        "step": step,
        **(extra_config or {}),
    }
    _replace(folder / "config.json", lambda p: p.write_text(json.dumps(config, indent=1)))


def read_config(folder: str | Path) -> dict:
    path = Path(folder) / "config.json"
    if not path.exists():
        raise HoigenError("checkpoint config is missing (expected config.json + model.safetensors)", path)
    try:
        config = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise HoigenError(f"checkpoint config is not valid JSON: {e}", path) from None
    for key in ("model_class", "model_config", "stage"):
        if key not in config:
            raise HoigenError(f"checkpoint config lacks {key!r}", path)
    if by_model_class(config["model_class"]) is None:
        raise HoigenError(f"unknown model class {config['model_class']!r}", path)
    return config


def load_checkpoint(
    folder: str | Path,
    device: str | torch.device = "cpu",
    expect_stage: str | None = None,
    config: dict | None = None,
) -> tuple[torch.nn.Module, Stats | None, dict]:
    """Rebuild a model from its folder alone: (model in eval mode, statistics or None, config dict).
    ``config``: its ``read_config`` where the caller read it already (one read per file)."""
    folder = Path(folder)
    config = read_config(folder) if config is None else config
    if expect_stage is not None and config["stage"] != expect_stage:
        raise HoigenError(
            f"checkpoint is for stage {config['stage']!r}, expected {expect_stage!r}", folder / "config.json"
        )
    known = by_model_class(config["model_class"])  # the registry's spec of that model class
    cls, cfg_cls = known.model_class, known.config_class
    try:
        model_config = cfg_cls(**config["model_config"])
    except (TypeError, ValueError) as e:
        raise HoigenError(
            f"model_config does not match {cfg_cls.__name__}: {e}", folder / "config.json"
        ) from None
    path = folder / "model.safetensors"
    if not path.exists():
        raise HoigenError("checkpoint weights are missing", path)
    try:
        tensors = load_file(str(path), device=str(device))
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise HoigenError(f"cannot read weights (truncated or corrupt?): {e}", path) from None
    stats_flat = {k[len("stats.") :]: v.cpu().numpy() for k, v in tensors.items() if k.startswith("stats.")}
    weights = {k: v for k, v in tensors.items() if not k.startswith("stats.")}
    model = cls(model_config).to(device)
    try:
        model.load_state_dict(weights)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0]
        raise HoigenError(f"weights do not match the config: {first}", path) from None
    model.eval()
    return model, (Stats.from_flat(stats_flat) if stats_flat else None), config


def load_train_state(folder: str | Path) -> dict | None:
    """The resume state, or None when the folder has no checkpoint yet; checks step consistency."""
    folder = Path(folder)
    if not (folder / "train_state.pt").exists():
        return None
    config = read_config(folder)
    try:
        state = torch.load(folder / "train_state.pt", map_location="cpu", weights_only=False)
    except (OSError, RuntimeError, EOFError) as e:
        raise HoigenError(f"cannot read training state: {e}", folder / "train_state.pt") from None
    if state.get("step") != config.get("step"):
        raise HoigenError(
            f"training state is at step {state.get('step')} but config.json at {config.get('step')} "
            "(interrupted while saving?)",
            folder,
        )
    if state.get("ema") == "model.safetensors":  # the EMA weights are the saved weights (bit-exact fp32)
        saved = load_file(str(folder / "model.safetensors"))
        state["ema"] = {k: v for k, v in saved.items() if not k.startswith("stats.")}
    return state
