"""The four stage denoisers: contract shapes, padding, overfitting, the length head, sampling."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from hoigen.diffusion.sampling import sample
from hoigen.diffusion.scheduler import DiffusionScheduler
from hoigen.models.milestone import MilestoneConfig, MilestoneDenoiser, lengths_to_mask, sample_lengths
from hoigen.models.milestone_pose import MilestonePoseConfig, MilestonePoseDenoiser
from hoigen.models.motion import MotionConfig, MotionDenoiser
from hoigen.models.trajectory import TrajectoryConfig, TrajectoryDenoiser

B = 3
# Contract shapes (docs/contracts.md): x0 shape, condition shapes, whether the stage is padded.
STAGES = {
    "milestone": (
        MilestoneDenoiser,
        MilestoneConfig,
        (19, 134),
        {
            "start_pose": (264,),
            "goal_pose": (264,),
            "grid_start": (2048,),
            "grid_goal": (2048,),
            "cyl_start": (315,),
            "cyl_goal": (315,),
            "root_token": (9,),
            "goal_token": (9,),
        },
        True,
    ),
    "milestone_pose": (
        MilestonePoseDenoiser,
        MilestonePoseConfig,
        (19, 264),
        {"start_pose": (264,), "goal_pose": (264,), "grid": (19, 2048), "state": (19, 122), "cyl": (19, 315)},
        True,
    ),
    "trajectory": (
        TrajectoryDenoiser,
        TrajectoryConfig,
        (61, 134),
        {
            "start_state": (122,),
            "end_state": (122,),
            "grid_start": (2048,),
            "grid_end": (2048,),
            "root_token": (9,),
            "goal_token": (9,),
            "cyl_start": (315,),
            "cyl_end": (315,),
        },
        False,
    ),
    "motion": (
        MotionDenoiser,
        MotionConfig,
        (91, 264),
        {"grid": (91, 2048), "cyl": (91, 315), "state": (91, 122), "keyframe_pose": (91, 264)},
        False,
    ),
}


def make_model(stage: str, **overrides):
    cls, cfg, *_ = STAGES[stage]
    torch.manual_seed(0)
    return cls(cfg.tiny(**overrides))


def make_batch(stage: str, b: int = B, seed: int = 0, lengths=None, low_rank: bool = False):
    """Random conditions and x0 in [-1, 1]; `low_rank` x0 is smooth in time with rank 8 over features."""
    _, _, x_shape, cond_shapes, padded = STAGES[stage]
    g = torch.Generator().manual_seed(seed)
    cond = {k: torch.randn((b,) + s, generator=g) for k, s in cond_shapes.items()}
    x0 = torch.rand((b,) + x_shape, generator=g) * 2 - 1
    if low_rank:
        n = torch.linspace(0, 1, x_shape[0])[None, :, None]  # (1, N, 1)
        freq, phase = torch.rand(b, 1, 4, generator=g) * 6, torch.rand(b, 1, 4, generator=g) * 6
        basis = torch.cat([torch.sin(freq * n + phase), torch.cos(freq * n + phase)], -1)  # (B, N, 8)
        x0 = basis @ torch.randn(8, x_shape[1], generator=g)  # (B, N, D)
        x0 = x0 / x0.abs().amax()
    if stage == "motion":
        cond = windows_as_rows(cond)
    batch = {"x0": x0, "cond": cond}
    if padded:
        if lengths is None:
            lengths = torch.randint(3, x_shape[0] + 1, (b,), generator=g)
        batch["lengths"] = lengths
        batch["mask"] = lengths_to_mask(lengths, x_shape[0])
        batch["x0"] = x0 * batch["mask"][..., None]
    return batch


def windows_as_rows(windows: dict) -> dict:
    """Motion conditions (B, 91, D) per window frame -> the rows + index form, one row per frame."""
    b, t = windows["cyl"].shape[:2]
    rows = {k: v.reshape(b * t, -1) for k, v in windows.items()}
    index = torch.arange(b * t).reshape(b, t)
    return {
        **{k: rows[k] for k in ("grid", "cyl", "state")},
        "frames": index,
        "keyframe_pose": torch.cat([torch.zeros(1, rows["keyframe_pose"].shape[1]), rows["keyframe_pose"]]),
        "keyframe_rows": index + 1,
    }


def _pred(out):
    return out[0] if isinstance(out, tuple) else out


@pytest.mark.parametrize("stage", list(STAGES))
def test_contract_shapes(stage):
    model = make_model(stage).eval()
    batch = make_batch(stage)
    x_shape = STAGES[stage][2]
    t = torch.tensor([0, 500, 999])
    out = model(batch["x0"], t, batch["cond"], mask=batch.get("mask"), lengths=batch.get("lengths"))
    assert _pred(out).shape == (B,) + x_shape
    if stage == "milestone":
        assert out[1].shape == (B, 20)
    with torch.no_grad():
        sc = model(batch["x0"], t, batch["cond"], self_cond=batch["x0"], mask=batch.get("mask"))
    assert torch.isfinite(_pred(sc)).all()
    losses = model.train().loss(batch, DiffusionScheduler(), torch.Generator().manual_seed(0))
    assert losses["loss"].ndim == 0 and torch.isfinite(losses["loss"])
    losses["loss"].backward()


@pytest.mark.parametrize("stage", ["milestone", "milestone_pose"])
def test_padding_does_not_leak(stage):
    model = make_model(stage).eval()
    batch = make_batch(stage, lengths=torch.tensor([3, 7, 19]))
    mask, cond = batch["mask"], batch["cond"]
    t = torch.tensor([10, 400, 900])
    x_t = torch.randn_like(batch["x0"]) * mask[..., None]
    pad = ~mask[..., None]
    x_t2 = x_t + 5.0 * torch.randn_like(x_t) * pad
    sc2 = 3.0 * torch.randn_like(x_t) * pad
    cond2 = dict(cond)
    if stage == "milestone_pose":  # per-milestone conditions at padded positions change too
        for k in ("grid", "state", "cyl"):
            cond2[k] = cond[k] + 7.0 * torch.randn_like(cond[k]) * pad
    with torch.no_grad():
        a = _pred(model(x_t, t, cond, None, mask=mask, lengths=batch["lengths"]))
        b = _pred(model(x_t2, t, cond2, sc2, mask=mask, lengths=batch["lengths"]))
    assert not torch.allclose(a[~mask], b[~mask])  # padded outputs do change ...
    torch.testing.assert_close(a[mask], b[mask], rtol=1e-5, atol=1e-5)  # ... valid ones do not


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
@pytest.mark.parametrize("stage", list(STAGES))
def test_overfits_one_batch(stage):
    torch.manual_seed(0)
    model = make_model(stage, dropout=0.0, cond_drop=0.0).train()
    batch = make_batch(stage, b=4, seed=1, low_rank=True)
    sched = DiffusionScheduler()
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    g = torch.Generator().manual_seed(0)
    history = []
    for _ in range(250):
        loss = model.loss(batch, sched, g)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(loss.item())
    first, last = sum(history[:10]) / 10, sum(history[-20:]) / 20
    print(f"{stage}: {first:.3f} -> {last:.3f}")
    assert last < first / 10, (first, last)


def test_sample_lengths_masks_short_classes():
    logits = torch.zeros(1000, 20)
    logits[:, :3] = 50.0  # almost all mass on the forbidden classes 0, 1, 2
    n = sample_lengths(logits, torch.Generator().manual_seed(0), min_length=3)
    assert n.min() >= 3 and n.max() <= 19


def test_length_target_is_ground_truth():
    """method_spec 6 item 4: replacing the fed length must not change the CE target."""
    model = make_model("milestone", dropout=0.0, cond_drop=0.0, length_replace_prob=1.0).train()
    batch = make_batch("milestone", b=16)
    losses = model.loss(batch, DiffusionScheduler(), torch.Generator().manual_seed(0))
    with torch.no_grad():
        logits = model.length_logits(model.encode_conditions(batch["cond"]))
    torch.testing.assert_close(losses["ce_length"], F.cross_entropy(logits, batch["lengths"]))


def _train_length_head(model, make_lengths, steps=150, b=32):
    """Adam on the length cross-entropy alone (the head and the condition encoders it reads)."""
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    sched = torch.optim.lr_scheduler.MultiStepLR(opt, [100], gamma=0.1)
    g = torch.Generator().manual_seed(0)
    for step in range(steps):
        cond = make_batch("milestone", b=b, seed=100 + step)["cond"]
        ce = F.cross_entropy(model.length_logits(model.encode_conditions(cond)), make_lengths(cond, g))
        opt.zero_grad()
        ce.backward()
        opt.step()
        sched.step()
    return model.eval()


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_length_head_learns_distribution():
    """Lengths uniform on {4, 5, 6}, independent of the conditions -> p close to 1/3 each."""
    model = _train_length_head(make_model("milestone"), lambda c, g: torch.randint(4, 7, (32,), generator=g))
    with torch.no_grad():
        cond = make_batch("milestone", b=256, seed=7)["cond"]
        p = torch.softmax(model.length_logits(model.encode_conditions(cond)), -1)  # (256, 20)
    torch.testing.assert_close(p.mean(0)[4:7], torch.full((3,), 1 / 3), rtol=0, atol=0.05)
    assert p[:, 4:7].sum(-1).min() > 0.95


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
def test_length_head_reads_conditions():
    """N = 4 if goal_token[0] > 0 else 12: the head must use the condition tokens."""
    rule = lambda c: torch.where(c["goal_token"][:, 0] > 0, 4, 12)  # noqa: E731
    model = _train_length_head(make_model("milestone"), lambda c, g: rule(c))
    with torch.no_grad():
        cond = make_batch("milestone", b=256, seed=7)["cond"]
        logits = model.length_logits(model.encode_conditions(cond))
    assert (logits.argmax(-1) == rule(cond)).float().mean() > 0.95


@pytest.mark.parametrize("stage", list(STAGES))
def test_sample_end_to_end_deterministic(stage):
    model = make_model(stage)
    batch = make_batch(stage, b=2)
    shape = (2,) + STAGES[stage][2]
    padded = STAGES[stage][4]
    mask = batch["mask"] if stage == "milestone_pose" else None  # the milestone stage samples N itself
    sched = DiffusionScheduler()
    gens = [torch.Generator().manual_seed(s) for s in (0, 0, 1)]
    runs = [sample(model, sched, batch["cond"], shape, steps=3, mask=mask, generator=g) for g in gens]
    assert runs[0].x0.shape == shape and torch.isfinite(runs[0].x0).all()
    assert runs[0].x0.abs().max() <= 1.0
    torch.testing.assert_close(runs[0].x0, runs[1].x0, rtol=0, atol=0)
    assert not torch.allclose(runs[0].x0, runs[2].x0)
    assert model.training  # mode restored
    if padded:
        r = runs[0]
        assert r.mask.shape == shape[:2] and torch.equal(r.lengths, r.mask.sum(1)) and r.lengths.min() >= 3
        assert torch.all(r.x0[~r.mask] == 0)


@pytest.mark.parametrize("stage", ["milestone", "trajectory"])
@pytest.mark.parametrize("eta", [0.0, 1.0])
def test_encode_once_equals_reencoding(stage, eta):
    """sample() (conditions encoded once) == a loop that calls the network at every step; guidance
    scale 1 is the conditional prediction itself, scale 0 the null condition (all tokens zeroed)."""
    model = make_model(stage).eval()
    batch = make_batch(stage, b=2, lengths=torch.tensor([4, 19]))
    shape = (2,) + STAGES[stage][2]
    mask, lengths = batch.get("mask"), batch.get("lengths")
    sched = DiffusionScheduler()
    keep = (lambda v: v) if mask is None else (lambda v: v * mask[..., None])

    def sampled(guidance_scale=None):
        g = torch.Generator().manual_seed(3)
        out = sample(
            model, sched, batch["cond"], shape, 4, eta, mask, generator=g, guidance_scale=guidance_scale
        )
        return out.x0

    def reference_loop(predict):
        g = torch.Generator().manual_seed(3)
        x, x0 = keep(torch.randn(shape, generator=g)), None
        with torch.no_grad():
            for t, t_prev in sched.schedule(4):
                pred = _pred(predict(x, torch.full((2,), t), x0))
                x, x0 = sched.step(pred, t, t_prev, x, eta=eta, generator=g)
                x, x0 = keep(x), keep(x0)
        return x

    conditional = reference_loop(lambda x, t, sc: model(x, t, batch["cond"], sc, mask=mask, lengths=lengths))
    torch.testing.assert_close(sampled(), conditional, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(sampled(guidance_scale=1.0), conditional, rtol=1e-5, atol=1e-5)
    with torch.no_grad():
        null = model.drop_memory(model.encode_conditions(batch["cond"]), torch.ones(2, dtype=torch.bool))
    unconditional = reference_loop(lambda x, t, sc: model.denoise(x, t, null, sc, mask=mask, lengths=lengths))
    torch.testing.assert_close(sampled(guidance_scale=0.0), unconditional, rtol=1e-5, atol=1e-5)


def test_bf16_sampling_stays_float32_and_close():
    from hoigen.diffusion.sampling import BF16_MIN_TOKENS

    model = make_model("trajectory").eval()
    for b, used in ((5, True), (2, False)):  # 5 x 61 tokens reach BF16_MIN_TOKENS, 2 x 61 do not
        assert (b * 61 >= BF16_MIN_TOKENS) == used
        batch = make_batch("trajectory", b=b)
        shape = (b,) + STAGES["trajectory"][2]
        runs = [
            sample(
                model,
                DiffusionScheduler(),
                batch["cond"],
                shape,
                steps=1,
                generator=torch.Generator().manual_seed(0),
                bf16=x,
            )
            for x in (False, True)
        ]
        assert runs[1].x0.dtype == torch.float32
        assert torch.equal(runs[0].x0, runs[1].x0) != used  # bf16 ran only on the large call
        torch.testing.assert_close(runs[1].x0, runs[0].x0, rtol=0, atol=0.05)  # bf16: ~3 digits


def test_motion_encodes_shared_frames_once_with_the_same_tokens():
    """Per-frame rows + a window index give the tokens of the gathered windows (the motion stage)."""
    model = make_model("motion").eval()
    g = torch.Generator().manual_seed(0)
    rows = {k: torch.randn(150, d, generator=g) for k, d in (("grid", 2048), ("cyl", 315), ("state", 122))}
    frames = (torch.arange(3)[:, None] * 30 + torch.arange(91)[None]).clamp(max=149)  # (3, 91) overlapping
    key_table = torch.cat([torch.zeros(1, 264), torch.randn(4, 264, generator=g)])  # zero row + 4 keys
    key_rows = torch.zeros(3, 91, dtype=torch.long)
    key_rows[:, 15], key_rows[:, 75] = torch.arange(1, 4), torch.arange(2, 5)  # window j: keys j, j + 1
    windows = {k: v[frames] for k, v in rows.items()}
    windows["keyframe_pose"] = key_table[key_rows]  # (3, 91, 264), zero but at the keyframes
    shared = {**rows, "frames": frames, "keyframe_pose": key_table, "keyframe_rows": key_rows}
    with torch.inference_mode():
        got = model.encode_conditions(shared)["fused"]
        want = model.encode_conditions(windows_as_rows(windows))["fused"]
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    # and with the grid given by its factors (the motion stage): never formed, the same tokens
    basis, matrix, offset = (
        torch.randn(150, 20, generator=g),
        torch.randn(20, 2048, generator=g),
        torch.randn(2048, generator=g),
    )
    factored = {**shared, "grid_basis": basis, "grid_matrix": matrix, "grid_offset": offset}
    del factored["grid"]
    windows["grid"] = (basis @ matrix + offset)[frames]
    with torch.inference_mode():
        got = model.encode_conditions(factored)["fused"]
        want = model.encode_conditions(windows_as_rows(windows))["fused"]
    torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)


def test_bf16_twin_is_cached_until_the_weights_change():
    from hoigen.diffusion.sampling import bf16_twin

    model = make_model("trajectory")
    keys = set(model.state_dict())
    twin = bf16_twin(model)
    assert twin is bf16_twin(model) and not twin.training
    assert {p.dtype for p in twin.parameters()} == {torch.bfloat16}
    assert set(model.state_dict()) == keys  # the copy is not registered on the module
    with torch.no_grad():
        model.head.out.bias.add_(1.0)  # an optimizer step or load_state_dict changes a version counter
    fresh = bf16_twin(model)
    assert fresh is not twin
    torch.testing.assert_close(fresh.head.out.bias.float(), model.head.out.bias, rtol=1e-2, atol=1e-2)


def test_factored_encoder_input_gives_the_same_encoding():
    """ConditionEncoder.forward_factored(basis, matrix, offset) == encoder(basis @ matrix + offset)."""
    from hoigen.models.blocks import ConditionEncoder

    torch.manual_seed(0)
    enc = ConditionEncoder(2048, 64, 3, 0.0).eval()
    g = torch.Generator().manual_seed(1)
    basis, matrix, offset = (
        torch.randn(4, 30, 20, generator=g),
        torch.randn(20, 2048, generator=g),
        torch.randn(2048, generator=g),
    )
    with torch.no_grad():
        torch.testing.assert_close(
            enc.forward_factored(basis, matrix, offset), enc(basis @ matrix + offset), rtol=1e-4, atol=1e-4
        )


def test_motion_feet_loss_terms_weigh_the_feet_and_the_planted_velocities():
    """The feet's terms are the L1 of the foot dims and of the planted sides' velocities, added by weight."""
    from hoigen.models.motion import FOOT_DIMS, FOOT_VELOCITY_DIMS

    model = make_model("motion", dropout=0.0, cond_drop=0.0).train()
    batch = make_batch("motion")
    planted = torch.zeros(B, 91, 2)
    planted[0, :40, 0] = 1.0  # sample 0's left foot down for 40 frames, sample 2's right for 10
    planted[2, 50:60, 1] = 1.0
    batch["foot_contact"] = planted

    def run(**weights):
        g = torch.Generator().manual_seed(3)
        torch.manual_seed(0)
        return model.loss(batch, DiffusionScheduler(), g, **weights)

    plain, feet = run(), run(foot_weight=2.0, contact_weight=0.5)
    assert set(plain) == {"loss", "l1_pose"} and set(feet) == {"loss", "l1_pose", "l1_feet", "l1_planted"}
    torch.testing.assert_close(plain["l1_pose"], feet["l1_pose"])  # the same draws, the same prediction
    torch.testing.assert_close(feet["loss"], plain["loss"] + 2.0 * feet["l1_feet"] + 0.5 * feet["l1_planted"])
    # the terms by hand from the prediction: the same noise and self-conditioning draws again
    g = torch.Generator().manual_seed(3)
    torch.manual_seed(0)
    memory = model.condition_dropout(model.encode_conditions(batch["cond"]), g)
    pred, target = model.diffusion_prediction(batch["x0"], memory, DiffusionScheduler(), g)
    diff = (pred - target).abs()
    torch.testing.assert_close(feet["l1_feet"], diff[..., FOOT_DIMS].mean())
    left = diff[0, :40][:, FOOT_VELOCITY_DIMS[0]].sum()
    right = diff[2, 50:60][:, FOOT_VELOCITY_DIMS[1]].sum()
    torch.testing.assert_close(feet["l1_planted"], (left + right) / (6 * 50))
    assert FOOT_DIMS.tolist()[:12] == list(range(36, 48))  # left ankle = joint 3
    assert FOOT_VELOCITY_DIMS[1].tolist() == [93, 94, 95, 105, 106, 107]  # right ankle, right toe
