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
    torso nearer vertical than the real lying clips' 64 degrees) or lie with their legs off the
    body's line; drawn again where they miss lying, fewer sit, none misses it more, and the poses
    that lay at once are kept."""
    from hoigen.data.clips import LIEDOWN
    from hoigen.data.skeleton import torso_from_vertical
    from hoigen.pipeline.engine import chain

    k = 16
    yaw = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)  # before ``align_lying``: any heading
    root = np.stack([np.zeros(k), np.full(k, -0.2), np.sin(yaw), np.cos(yaw)], axis=1)  # (K, 4)
    heights = np.full(k, 0.56)
    tilts, off = {}, {}
    for draws in (1, chain.LIE_DRAWS):
        monkeypatch.setattr(chain, "LIE_DRAWS", draws)
        poses = chain.goal_pose_stage(_bed_context(seed=0), root, heights, LIEDOWN).reshape(k, 22, 12)
        tilts[draws], off[draws] = torso_from_vertical(poses[..., :3]), chain._off_lying(poses)
    sitting = {n: int((t < chain.LYING_TORSO_DEGREES).sum()) for n, t in tilts.items()}
    assert sitting[1] >= 3  # the case the redraw is for
    assert sitting[chain.LIE_DRAWS] <= sitting[1] - 2
    assert (off[chain.LIE_DRAWS] <= off[1]).all()  # a redraw keeps the pose that lies most
    kept = off[1] == 0.0  # the first draws that lay are the same draws
    np.testing.assert_allclose(tilts[chain.LIE_DRAWS][kept], tilts[1][kept])


def test_a_lying_pose_with_its_legs_off_the_body_misses_lying():
    """Flat on the back along +z (head at -z): lying, 0; the legs turned 90 degrees to the side (lying
    back from a sit on the bed's side): 45 degrees past the limit; standing: the torso's shortfall."""
    from hoigen.pipeline.engine import chain

    stand = np.zeros((22, 12))
    stand[:, :3] = [[0.0, 0.9 + 0.03 * j if j >= 9 else 0.9 - 0.1 * (j % 5), 0.0] for j in range(22)]
    flat = stand.copy()
    flat[:, 1], flat[:, 2] = 0.5, 0.9 - stand[:, 1]  # y up -> z: the head toward -z, the feet +z
    aside = flat.copy()
    legs = [1, 2, 3, 4, 5, 6, 7, 8]
    aside[legs, 0], aside[legs, 2] = aside[legs, 2], 0.0  # the legs along +x
    got = chain._off_lying(np.stack([flat, aside, stand]))
    assert got[0] == pytest.approx(0.0, abs=1e-6) and got[1] == pytest.approx(45.0, abs=1e-6)
    assert got[2] == pytest.approx(chain.LYING_TORSO_DEGREES, abs=1e-6)
