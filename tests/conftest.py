"""Shared fixtures: where the real SAMP data lives (skipped with a message where it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # diffusers is a test oracle only: never reach a hub
# pytest-xdist workers share the cores: each takes its share of threads, set before torch loads (two
# workers of 2 threads each ran the fast set in 62 s on the 2-core machine, of 1 thread each in 55 s)
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKERS > 1:
    os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // _WORKERS)))

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """`$HOIGEN_DATA` or `../shared/data` next to the repository."""
    return Path(os.environ.get("HOIGEN_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def samp_dir() -> Path:
    d = shared_data_dir() / "samp"
    if not (d / "index.json").exists():
        pytest.skip(f"SAMP clips not found at {d} (set HOIGEN_DATA to the folder holding samp/)")
    return d


@pytest.fixture(scope="session")
def objects_dir() -> Path:
    d = shared_data_dir() / "objects"
    if not (d / "index.json").exists():
        pytest.skip(f"furniture objects not found at {d} (set HOIGEN_DATA to the folder holding objects/)")
    return d


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """The tests' models are tiny: one intra-op thread (two threads on a loaded 2-core machine ran
    them up to 20x slower)."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def tiny_cache(samp_dir, tmp_path_factory):
    """A feature cache of one real clip (sofa), all of it training data."""
    from hoigen.data.build import BuildOptions, build_cache

    d = tmp_path_factory.mktemp("samp1")
    (d / "sofa").symlink_to(samp_dir / "sofa")
    out = tmp_path_factory.mktemp("cache1")
    build_cache([d], out, BuildOptions(holdout=()), jobs=1, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_weights(tiny_cache, tmp_path_factory):
    """A weights folder of every stage trained from the motion cache, 6 steps of the tiny preset."""
    import torch

    from hoigen.train import STAGES, TrainOverrides
    from hoigen.train.loop import train_stage

    run = tmp_path_factory.mktemp("weights")
    torch.set_num_threads(1)
    for s in STAGES:
        if s != "goalnet":  # goalnet reads furniture folders; without it the geometric finder is used
            train_stage(s, tiny_cache, run, "tiny", TrainOverrides(steps=6), progress=False)
    return run
