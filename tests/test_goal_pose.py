"""The goal-pose stage with the shipped weights: a lie's goal pose lies."""

from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")


def _bed_context(seed: int):
    from hoigen.diffusion import SamplingOptions
    from hoigen.geometry.object_field import ObjectField
    from hoigen.models.weights import default_weights_dir, load_weights
    from hoigen.pipeline.engine import chain

    if not (default_weights_dir() / "goalpose-prior" / "config.json").exists():
        pytest.skip("no shipped weights in src/hoigen/weights")
    w = load_weights(None)
    bed = trimesh.creation.box(extents=(1.0, 0.5, 2.1), transform=trimesh.transformations.translation_matrix(
        [0.0, 0.25, 0.0]))  # fmt: skip
    return chain.Context(w, ObjectField(bed), chain.Sampling.start(SamplingOptions(seed=seed), w.device))


def test_a_lie_goal_pose_that_sits_is_drawn_again(monkeypatch):
    """16 lie goals on a single bed, 16 headings, one seed: drawn once, some goal poses sit up (the
    torso nearer vertical than the real lying clips' 64 degrees); drawn again where they do, fewer
    sit, none sits up more, and the poses that lay at once are kept."""
    from hoigen.data.clips import LIEDOWN
    from hoigen.data.skeleton import torso_from_vertical
    from hoigen.pipeline.engine import chain

    k = 16
    yaw = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)  # before ``align_lying``: any heading
    root = np.stack([np.zeros(k), np.full(k, -0.2), np.sin(yaw), np.cos(yaw)], axis=1)  # (K, 4)
    heights = np.full(k, 0.56)
    tilts = {}
    for draws in (1, chain.LIE_DRAWS):
        monkeypatch.setattr(chain, "LIE_DRAWS", draws)
        poses = chain.goal_pose_stage(_bed_context(seed=0), root, heights, LIEDOWN)  # (K, 264)
        tilts[draws] = torso_from_vertical(poses.reshape(k, 22, 12)[..., :3])
    sitting = {n: int((t < chain.LYING_TORSO_DEGREES).sum()) for n, t in tilts.items()}
    assert sitting[1] >= 3  # the case the redraw is for
    assert sitting[chain.LIE_DRAWS] <= sitting[1] - 2
    assert (tilts[chain.LIE_DRAWS] >= tilts[1]).all()  # a redraw keeps the pose that lies most
    kept = tilts[1] >= chain.LYING_TORSO_DEGREES  # the first draws that lay are the same draws
    np.testing.assert_allclose(tilts[chain.LIE_DRAWS][kept], tilts[1][kept])
