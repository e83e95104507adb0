"""The generation chain end to end with tiny random-ish weights: shapes, frame counts, determinism,
exports and bad input. (Quality is the evaluation's business, not this file's.)"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hoigen.diffusion import SamplingOptions
from hoigen.errors import HoigenError
from hoigen.geometry import furniture
from hoigen.io.mesh import placement_matrix, write_mesh
from hoigen.models.weights import load_weights
from hoigen.pipeline.generate import generate
from hoigen.pipeline.outputs import write_result
from hoigen.pipeline.request import new_request, one_object


def chair_request(**kw):
    mesh, goals = furniture.chair()
    g = goals[0]
    yaw = float(np.degrees(np.arctan2(g["pelvis_forward"][0], g["pelvis_forward"][2])))
    base = dict(
        mesh=mesh,
        placement=placement_matrix(1.0, -0.5, 30.0),
        action="sit",
        start=(0.0, 3.0, 180.0),
        end=(2.5, 2.5, 90.0),
        samples=2,
        hold_seconds=1.0,
    )
    sampling = dict(steps=3, seed=5)
    for k in ("steps", "seed", "precision", "milestone_guidance", "walk_speeds"):
        if k in kw:
            sampling[k] = kw.pop(k)
    base.update(kw)
    placement = base.pop("placement")
    if "goal" not in kw:  # the chair's own annotated goal, placed like the chair
        p = placement @ np.array([*g["pelvis_position"], 1.0])
        base["goal"] = (p[0], p[1], p[2], yaw + 30.0)
    scene = one_object(base.pop("mesh"), placement, base.pop("action"), None)
    return new_request(scene, **base, sampling=SamplingOptions(**sampling))


@pytest.mark.parametrize("method", ["no-retime", "hoigen"])
def test_chain_shapes_frames_and_phases(tiny_weights, method):
    w = load_weights(tiny_weights)
    res = generate(chair_request(method=method), w)
    assert len(res.sequences) == 2
    for s in res.sequences:
        a0, a1 = s.phases["approach"]
        i0, i1 = s.phases["interaction"]
        l0, l1 = s.phases["leave"]
        # 60 (N - 1) frames: milestones 60 apart, and more where a sit-down or get-up was slowed
        whole = (a1 - a0) % 60 == 0 and (l1 - l0) % 60 == 0
        assert a0 == 0 and a1 > 0 and (whole or method == "hoigen")
        assert i0 == a1 and i1 - i0 == 30 and l0 == i1 and l1 == s.num_frames - 1
        assert s.positions.shape == (s.num_frames, 22, 3) and s.rotations.shape == (s.num_frames, 22, 3, 3)
        assert np.all(np.isfinite(s.positions))
        # the root starts at the start and ends at the end point
        np.testing.assert_allclose(s.root[0, :2], [0.0, 3.0], atol=1e-6)
        np.testing.assert_allclose(s.root[-1, :2], [2.5, 2.5], atol=1e-6)
        # a rigid skeleton: bone lengths equal the offsets
        bones = np.linalg.norm(s.positions[:, 1:] - s.positions[:, s.parents[1:]], axis=-1)
        np.testing.assert_allclose(
            bones, np.broadcast_to(np.linalg.norm(s.offsets[1:], axis=-1), bones.shape), atol=1e-6
        )
    assert set(res.seconds) >= {"milestones", "trajectory", "milestone_poses", "motion", "total"}


@pytest.mark.slow  # the single-stage baseline generates its whole leg at once: about 6 s
def test_single_stage_baseline(tiny_weights):
    # one sample: the tiny model's flailing limbs make each body's fit push out and refit many times
    res = generate(chair_request(method="single-stage", samples=1), load_weights(tiny_weights))
    for s in res.sequences:
        a0, a1 = s.phases["approach"]
        assert a0 == 0 and a1 >= 120  # N >= 3 milestones' worth of frames (more where slowed)
        np.testing.assert_allclose(s.root[0, :2], [0.0, 3.0], atol=1e-6)
        np.testing.assert_allclose(s.root[-1, :2], [2.5, 2.5], atol=1e-6)  # the drift spread out
        assert np.all(np.isfinite(s.positions))
    assert "single_stage" in res.seconds and "milestones" not in res.seconds


def test_milestone_guidance_changes_the_paths(tiny_weights):
    w = load_weights(tiny_weights)
    # without the retime: it stretches the tiny model's flailing limbs by amounts that differ per path
    kw = dict(end=None, milestones=(4, 4), method="no-retime", samples=1)
    plain = generate(chair_request(**kw, milestone_guidance=None), w).sequences[0]
    guided = generate(chair_request(**kw, milestone_guidance=0.5), w).sequences[0]
    one = generate(chair_request(**kw, milestone_guidance=1.0), w).sequences[0]
    np.testing.assert_array_equal(one.root, plain.root)  # guidance 1 is no guidance
    assert plain.num_frames == guided.num_frames and not np.allclose(plain.root, guided.root)
    np.testing.assert_allclose(guided.root[-1], plain.root[-1], atol=1e-6)  # the same goal
    from hoigen.cli import _request_fields, build_parser
    from hoigen.pipeline.request import sampling_options

    args = build_parser().parse_args(["generate", "--object", "x.obj", "--out", "o"])
    assert sampling_options(_request_fields(args)) == SamplingOptions()  # the CLI has no defaults of its own


def test_same_seed_same_motion(tiny_weights):
    w = load_weights(tiny_weights)
    a = generate(chair_request(end=None, samples=1), w).sequences[0]
    b = generate(chair_request(end=None, samples=1), w).sequences[0]
    np.testing.assert_array_equal(a.positions, b.positions)
    c = generate(chair_request(end=None, seed=6, samples=1), w).sequences[0]
    assert c.num_frames != a.num_frames or not np.allclose(c.positions, a.positions)


def test_outputs_round_trip(tiny_weights, tmp_path):
    from hoigen.data.skeleton import load_body_motion
    from hoigen.export.files import read_npz

    w = load_weights(tiny_weights)
    req = chair_request(samples=1)
    res = generate(req, w)
    out = write_result(req, res, tmp_path / "out")
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "object.obj",
        "sample_0.bvh",
        "sample_0.glb",
        "sample_0.npz",
        "sample_0.smplx.npz",
        "summary.json",
        "viewer.html",
    ]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == 1 and summary["frames"] == [res.sequences[0].num_frames]
    back = load_body_motion(out / "sample_0.bvh")
    np.testing.assert_allclose(back.positions, res.sequences[0].positions, atol=5e-4)  # 4-decimal BVH
    np.testing.assert_allclose(
        read_npz(out / "sample_0.npz").positions, res.sequences[0].positions, atol=1e-5
    )
    assert (out / "sample_0.glb").read_bytes()[:4] == b"glTF"


RUN_OF_ONE = [
    "object.obj", "sample_0.bvh", "sample_0.glb", "sample_0.npz", "sample_0.smplx.npz", "summary.json",
    "viewer.html",
]  # fmt: skip


def _listing(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_reused_out_holds_exactly_one_run(tiny_weights, tmp_path, monkeypatch):
    from hoigen.viz.viewer import view_dir

    w = load_weights(tiny_weights)
    out = tmp_path / "runs" / "out"
    write_result(chair_request(samples=3), generate(chair_request(samples=3), w), out)
    req = chair_request(samples=1)
    res = generate(req, w)
    write_result(req, res, out)  # 3 samples, then 1: samples 1 and 2 must go
    assert sorted(p.name for p in out.iterdir()) == RUN_OF_ONE
    view_dir(out)
    assert sorted(p.name for p in out.iterdir()) == RUN_OF_ONE
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]  # no temporary folders left
    # a failure while writing, or while swapping the folders, leaves the earlier run as it was
    before = _listing(out)
    req2 = chair_request(samples=2, seed=6)  # other files: any written in place would show
    res2 = generate(req2, w)
    import hoigen.export.gltf

    def broken_glb(*a, **k):
        raise OSError("disk full")

    with monkeypatch.context() as m:
        m.setattr(hoigen.export.gltf, "write_glb", broken_glb)
        with pytest.raises(OSError, match="disk full"):
            write_result(req2, res2, out)
    assert _listing(out) == before
    real_replace = os.replace

    def failing_swap(src, dst):
        if Path(src).name.startswith(".out.tmp-"):
            raise OSError("rename failed")
        return real_replace(src, dst)

    with monkeypatch.context() as m:
        m.setattr(os, "replace", failing_swap)
        with pytest.raises(OSError, match="rename failed"):
            write_result(req2, res2, out)
    assert _listing(out) == before and sorted(p.name for p in out.parent.iterdir()) == ["out"]
    # the user's own files are never deleted: the folder is refused, untouched
    (out / "notes.txt").write_text("mine")
    with pytest.raises(HoigenError, match=r"out: holds files that are not from a hoigen run \(notes.txt\)"):
        write_result(req, res, out)
    assert _listing(out) == {**before, "notes.txt": b"mine"}
    (out / "notes.txt").unlink()
    (out / "renders").mkdir()
    with pytest.raises(HoigenError, match="renders"):
        write_result(req, res, out)
    (tmp_path / "file").write_text("")
    with pytest.raises(HoigenError, match="not a folder"):
        write_result(req, res, tmp_path / "file")


def test_a_symlinked_out_keeps_its_link(tiny_weights, tmp_path):
    w = load_weights(tiny_weights)
    (tmp_path / "disk").mkdir()
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "disk")
    for n in (2, 1):
        write_result(chair_request(samples=n), generate(chair_request(samples=n), w), link)
    assert link.is_symlink() and sorted(p.name for p in link.iterdir()) == RUN_OF_ONE
    assert sorted(p.name for p in tmp_path.iterdir()) == ["disk", "out"]


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(start=(1.0, -0.5, 0.0)), "inside or against the object"),
        (dict(action="fly"), "unknown action"),
        (dict(placement=placement_matrix(0, 0, 0, 100.0)), "absurdly large"),
    ],
)
def test_bad_requests(tiny_weights, change, match):
    w = load_weights(tiny_weights)
    with pytest.raises(HoigenError, match=match):
        generate(chair_request(**change), w)


@pytest.mark.slow  # 3-6 s: runs in CI's slow set
def test_missing_weights_and_nothing_written(tmp_path):
    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    (tmp_path / "w").mkdir()
    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hoigen.cli",
            "generate",
            "--object",
            str(obj),
            "--weights",
            str(tmp_path / "w"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "lacks the stages" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hoigen.cli",
            "generate",
            "--object",
            str(tmp_path / "none.obj"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "none.obj" in r.stderr and not out.exists()


# 20 m: a far leg planned for 16 of its metres, about 3 s
@pytest.mark.parametrize("distance", [2.0, 8.0, pytest.param(20.0, marks=pytest.mark.slow)])
def test_walk_speeds_keep_the_approach_to_a_walking_pace(tiny_weights, distance):
    """With walk_speeds the approach lasts what walking its distance takes at 0.6-1.0 m/s (plus the
    transition segments); the tiny model's length head alone knows nothing of the distance."""
    from hoigen.pipeline.engine.chain import SEGMENT_SECONDS, TRANSITION_SEGMENTS
    from hoigen.pipeline.engine.path_milestones import SPEED

    w = load_weights(tiny_weights)
    # without the retime, which slows the tiny model's flailing limbs and so lengthens the walk
    req = chair_request(end=None, samples=4, walk_speeds=(0.6, 1.0), start=(0.0, distance, 180.0),
                        method="no-retime")  # fmt: skip
    start = np.array(req.start[:2])
    for s in generate(req, w).sequences:
        a0, a1 = s.phases["approach"]
        seconds = (a1 - a0) / 30.0
        d = np.linalg.norm(s.root[a1, :2] - start)
        slack = SEGMENT_SECONDS * (TRANSITION_SEGMENTS + 1)  # the transition, the distance rounded up
        assert d / 1.0 <= seconds <= d / 0.6 + slack, (d, seconds)
        if d > 3.5:  # the far part is walked along the path at SPEED (the tiny trajectory stage wobbles)
            left = np.linalg.norm(s.root[a0 : a1 + 1, :2] - s.root[a1, :2], axis=1)
            far = np.flatnonzero(left > 4.5)
            speed = np.linalg.norm(np.diff(s.root[far, :2], axis=0), axis=1) * 30.0
            assert len(far) > 30 and np.median(speed) < 1.25 * SPEED, np.median(speed)


def test_length_band_and_restricted_draws():
    import torch

    from hoigen.models.milestone import sample_lengths
    from hoigen.pipeline.engine import chain

    k = 3
    leg = chain.Leg(
        np.array([[0.0, 0.0, 0.0, 1.0]] * k),
        None,
        None,
        np.array([[0, 3.2, 0, 1], [0, 16, 0, 1], [0, 0, 0, 1.0]]),
        None,
        3,
    )
    band = chain.length_band(leg, (0.8, 1.6), 20)
    e = chain.TRANSITION_SEGMENTS  # 3.2 m: N 2..3 + e; 16 m: 6..11 + e; 0 m: 1..1 + e
    assert [np.flatnonzero(b).tolist() for b in band] == [
        list(range(2, 4 + e)),
        list(range(6, 12 + e)),
        list(range(1, 2 + e)),
    ]
    logits = torch.zeros(3, 20)
    logits[:, 19] = 30.0  # the head wants 19 everywhere
    n = sample_lengths(logits, torch.Generator().manual_seed(0), 3, torch.as_tensor(band))
    assert 3 <= n[0] <= 3 + e and 6 <= n[1] <= 11 + e and 3 <= n[2] <= 1 + e  # min_length 3 still holds
    none = torch.zeros(1, 20, dtype=torch.bool)
    assert sample_lengths(logits[:1], torch.Generator().manual_seed(0), 3, none).item() == 19


def test_the_hold_is_generated_and_joins_without_a_jump(tiny_weights):
    """The hold moves (not a statue), its root stays put, and both of its joins are continuous."""
    w = load_weights(tiny_weights)
    s = generate(chair_request(hold_seconds=2.0, samples=1), w).sequences[0]
    i0, i1 = s.phases["interaction"]
    assert i1 - i0 == 60
    hold = s.positions[i0 + 1 : i1 + 1]
    assert np.abs(np.diff(hold, axis=0)).max() > 1e-4  # it moves
    np.testing.assert_allclose(s.root[i0 : i1 + 1], np.repeat(s.root[i0 : i0 + 1], i1 - i0 + 1, 0), atol=1e-9)
    still = generate(chair_request(hold_seconds=2.0, method="still-hold", samples=1), w).sequences[0]
    j0, j1 = still.phases["interaction"]
    body = still.positions[j0 + 1 : j1 + 1] - still.positions[j0 + 1 : j1 + 1, :1]  # pelvis-relative
    # a statue (the floor lift may move it as a whole; where it sits in the seat, the push-out's moves,
    # smoothed over time across the hold's ends, nudge it by well under a millimetre)
    assert np.abs(np.diff(body, axis=0)).max() < 1e-4


def test_labels_vote_out_a_stray_frame_but_keep_a_real_segment():
    from hoigen.pipeline.engine import chain
    from hoigen.pipeline.generate import _labels

    walk, sit = 1, 3
    truth = np.array([walk] * 12 + [sit] * 20 + [walk] * 12)
    noisy = truth.copy()
    noisy[[4, 40]] = sit  # one stray Sit frame in each walk (the room-41 failure)
    noisy[20] = walk  # and one stray Walk frame inside the sit
    states = np.zeros((len(noisy), chain.STYLE_PIVOT.stop))
    states[np.arange(len(noisy)), chain.STYLE_PIVOT.start + noisy] = 0.9
    assert np.array_equal(_labels(states, 0), noisy)
    assert np.array_equal(_labels(states), truth)
