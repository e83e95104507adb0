"""``hoigen bench``'s fixed request really has its 720 frames (forced milestone counts and hold)."""

from __future__ import annotations

from hoigen.diffusion import SamplingOptions
from hoigen.eval.bench import FRAMES, _request
from hoigen.models.weights import load_weights
from hoigen.pipeline.generate import generate


def test_the_bench_request_has_its_frames(tiny_weights):
    res = generate(_request(2, SamplingOptions(steps=1)), load_weights(tiny_weights, device="cpu"))
    assert [s.num_frames for s in res.sequences] == [FRAMES, FRAMES]
