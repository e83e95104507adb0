"""Smoke test of the shipped weights: sitting down on a bundled chair ends in the goal region."""

import numpy as np
import pytest

from hoigen.models.weights import default_weights_dir

pytestmark = pytest.mark.skipif(
    not (default_weights_dir() / "motion" / "config.json").exists(),
    reason="no shipped weights in src/hoigen/weights (train them: scripts/train_cpu_weights.sh)",
)


def test_demo_chair_reaches_the_goal_and_stays_above_the_floor():
    from hoigen.diffusion import SamplingOptions
    from hoigen.eval.body import pe_re
    from hoigen.geometry.furniture import chair
    from hoigen.io.mesh import placement_matrix
    from hoigen.models.weights import load_weights
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.request import new_request, one_object

    mesh, goals = chair()
    req = new_request(
        one_object(mesh, placement_matrix(0.0, 0.0, 0.0), "sit", None),
        start=(0.4, 3.0, 190.0),
        end=(2.5, 2.5, 60.0),
        samples=2,
        sampling=SamplingOptions(seed=0, steps=20),
    )
    res = generate(req, load_weights())
    for seq, goal in zip(res.sequences, res.task_goals[0], strict=True):
        assert np.all(np.isfinite(seq.positions)) and np.all(np.isfinite(seq.rotations))
        # the end of the approach (seated, before getting up): the pelvis is over the goal
        t = seq.phases["approach"][1]
        assert np.linalg.norm(seq.positions[t, 0, [0, 2]] - goal.position[[0, 2]]) < 0.25
        assert abs(seq.positions[t, 0, 1] - goal.position[1]) < 0.2
        assert seq.positions[..., 1].min() > -0.05  # never below the floor (5 cm of foot-joint slack)
        pe, re = pe_re(seq, goal.position, goal.forward, frame=t)
        assert pe < 25.0 and re < 45.0


def test_the_demo_walk_plants_its_toes():
    """With the foot lock (the default) a planted toe stays put, and less slides than without it."""
    from hoigen.diffusion import SamplingOptions
    from hoigen.eval.body import foot_sliding, locomotion_frames
    from hoigen.eval.gait import toe_speed_floor
    from hoigen.geometry.furniture import chair
    from hoigen.io.mesh import placement_matrix
    from hoigen.models.weights import load_weights
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.request import new_request, one_object

    weights = load_weights()

    def run(**kw):
        req = new_request(
            one_object(chair()[0], placement_matrix(0.0, 0.0, 0.0), "sit", None), start=(0.4, 3.0, 190.0),
            end=(2.5, 2.5, 60.0), samples=2, sampling=SamplingOptions(seed=0), **kw,
        )  # fmt: skip
        return generate(req, weights).sequences

    held, free = run(), run(foot_cleanup=False)
    for h, f in zip(held, free, strict=True):
        assert toe_speed_floor(h) < 0.02 < toe_speed_floor(f)
        assert foot_sliding(h, locomotion_frames(h)) < foot_sliding(f, locomotion_frames(f))
        np.testing.assert_array_equal(h.positions[:, 0], f.positions[:, 0])  # the pelvis is the model's
