"""The plausibility measures and the loud flag: known-bad motions fail, with the reason; good ones pass."""

import json

import numpy as np
import pytest
import trimesh

from hoigen.data.clips import IDLE, SIT
from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_PARENTS, PELVIS
from hoigen.geometry.object_field import ObjectField
from hoigen.models.weights import load_skeleton
from hoigen.pipeline import plausibility as P

WALK = P.WALK


def rest_body() -> np.ndarray:
    """(22, 3) the skeleton's rest pose standing on the floor (y = 0 under the lowest joint)."""
    offsets, _ = load_skeleton()
    pos = np.zeros((22, 3))
    for j in range(1, 22):
        pos[j] = pos[BODY_PARENTS[j]] + offsets[j]
    return pos - [0.0, pos[:, 1].min(), 0.0]


def walk(xs: np.ndarray, labels: np.ndarray) -> MotionSequence:
    """The rest body carried along x (T,) facing +x, with the given labels (T,)."""
    body = rest_body()
    pos = body[None] + np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], 1)[:, None]
    root = np.stack([xs, np.zeros_like(xs), np.ones_like(xs), np.zeros_like(xs)], 1)
    T = len(xs)
    return MotionSequence(pos, np.repeat(np.eye(3)[None, None], T, 0).repeat(22, 1), root,
                          labels.astype(int), np.zeros((T, 5)), np.zeros((22, 3)))  # fmt: skip


BOX = trimesh.creation.box(
    extents=(0.6, 0.45, 0.6), transform=trimesh.transformations.translation_matrix([2.0, 0.225, 0.0])
)  # fmt: skip  a stool 0.45 m high at x = 2
FIELD = ObjectField(BOX)
GOALS = P.Goals(np.array([[2.0, 0.5, 0.0]]), np.array([[1.0, 0.0, 0.0]]), "sit")


def test_a_steady_walk_passes_and_a_pop_fails_loudly():
    xs = np.linspace(-3.0, -0.5, 90)
    labels = np.full(90, WALK)
    m = P.measures(walk(xs, labels), FIELD, GOALS)
    assert m["max_step_m"] == pytest.approx(2.5 / 89)
    assert m["walk_through_pct"] == 0.0 and m["still_walk_s"] == 0.0
    assert not P.failures(m, "sit")[1:]  # it never sits: the only failure
    xs[50:] += 0.3  # every joint jumps 0.3 m at frame 50
    m = P.measures(walk(xs, labels), FIELD, GOALS)
    assert m["max_step_m"] == pytest.approx(0.3 + 2.5 / 89) and m["max_step_s"] == pytest.approx(50 / 30)
    assert P.failures(m, "sit")[0] == "pop: a joint moves 0.33 m in one frame at 1.7 s"


def test_never_sitting_and_walking_through_the_target_fail():
    xs = np.linspace(0.0, 4.0, 120)  # straight through the stool at x = 2
    m = P.measures(walk(xs, np.full(120, WALK)), FIELD, GOALS)
    assert m["reached"] == 0.0 and np.isnan(m["seat_height_cm"])
    assert m["walk_through_pct"] > 10.0
    reasons = P.failures(m, "sit")
    assert reasons[0] == "never sits down"
    assert reasons[1].startswith("walks through the target:")


def test_a_lie_that_only_sits_up_fails_loudly():
    """Labelled Liedown, but the held torso upright (the rest body lowered onto the stool): never lies
    down, with its torso's angle; lowered flat, it passes."""
    from hoigen.data.clips import LIEDOWN

    T = 150
    xs = np.concatenate([np.linspace(0.5, 1.8, 60), np.full(T - 60, 1.8)])
    seq = walk(xs, np.concatenate([np.full(60, WALK), np.full(T - 60, LIEDOWN)]))
    seq.positions[60:, :, 1] += 0.55 - rest_body()[PELVIS, 1]
    bed = P.Goals(np.array([[2.0, 0.5, 0.0]]), np.array([[1.0, 0.0, 0.0]]), "lie")
    m = P.measures(seq, FIELD, bed)
    assert m["reached"] == 1.0 and m["lie_torso_deg"] < 10.0
    reason = f"never lies down: the torso stays {m['lie_torso_deg']:.0f} degrees from vertical"
    assert reason in P.failures(m, "lie")  # (besides the drop onto the stool: a pop)
    assert not [f for f in P.failures(dict(m, lie_torso_deg=80.0), "lie") if f.startswith("never")]


def test_a_leg_hung_off_the_bed_is_measured():
    """Lying flat (the rest body turned onto its back along +x at the pelvis's height): the lower
    ankle's drop under the pelvis is about 0; with the right leg hung 0.4 m down it is 0.4."""
    from hoigen.data.clips import LIEDOWN
    from hoigen.data.skeleton import RIGHT_ANKLE, RIGHT_FOOT, RIGHT_KNEE

    T = 150
    body = rest_body() - rest_body()[PELVIS]
    flat = np.stack([-body[:, 1], np.zeros(22), body[:, 0]], 1) + [1.8, 0.55, 0.0]  # head toward -x
    pos = np.repeat(flat[None], T, 0)
    root = np.tile([1.8, 0.0, 1.0, 0.0], (T, 1))
    seq = MotionSequence(pos, np.repeat(np.eye(3)[None, None], T, 0).repeat(22, 1), root,
                         np.full(T, LIEDOWN), np.zeros((T, 5)), np.zeros((22, 3)))  # fmt: skip
    bed = P.Goals(np.array([[1.8, 0.55, 0.0]]), np.array([[1.0, 0.0, 0.0]]), "lie")
    assert abs(P.measures(seq, FIELD, bed)["lie_legs_drop_m"]) < 0.05
    seq.positions[:, [RIGHT_KNEE, RIGHT_ANKLE, RIGHT_FOOT], 1] -= [0.2, 0.4, 0.4]
    assert P.measures(seq, FIELD, bed)["lie_legs_drop_m"] == pytest.approx(0.4)


def test_a_hold_is_measured_against_the_nearest_goal():
    T = 150
    xs = np.concatenate([np.linspace(0.5, 1.8, 60), np.full(T - 60, 1.8)])
    labels = np.concatenate([np.full(60, WALK), np.full(T - 60, SIT)])
    seq = walk(xs, labels)
    standing_pelvis = rest_body()[PELVIS, 1]
    seq.positions[60:, :, 1] += 0.55 - standing_pelvis  # the held pelvis 10 cm above the stool's top
    m = P.measures(seq, FIELD, GOALS, mesh=BOX)
    assert m["reached"] == 1.0
    held = P.held_frames(seq, SIT)
    assert held[0] == 60 + 15 and held[-1] == T - 1 - 15  # less the settling half seconds
    assert m["seat_height_cm"] == pytest.approx(5.0)  # against the goal's 0.5 m
    assert m["seat_clearance_cm"] == pytest.approx(10.0)  # the stool's top straight below
    assert np.isnan(P.measures(seq, FIELD, GOALS)["seat_clearance_cm"])  # no mesh given
    assert m["facing_deg"] == pytest.approx(0.0) and m["torso_pitch_deg"] == pytest.approx(0.0, abs=5)
    assert m["time_to_interaction_s"] == pytest.approx(2.0)
    assert m["approach_speed_mps"] == pytest.approx(1.3 / 2.0)
    # the walk: 1.3 m in 2 s at 0.65 m/s; from 3 m, 1.7 m more at that pace
    assert m["walk_speed_mps"] == pytest.approx(0.65, rel=0.02)
    assert m["approach_time_s"] == pytest.approx(2.0 + 1.7 / m["walk_speed_mps"])


def test_the_surface_below_is_the_highest_one_under_the_point():
    """The stool's top under a pelvis over it, sunk into it (up to 15 cm) or beside it (none)."""
    assert P.surface_below(BOX, np.array([2.1, 0.60, 0.05])) == pytest.approx(0.45)
    assert P.surface_below(BOX, np.array([2.1, 0.40, 0.05])) == pytest.approx(0.45)
    assert P.surface_below(BOX, np.array([2.1, 0.25, 0.05])) == pytest.approx(0.0)  # sunk 20 cm: the bottom
    assert np.isnan(P.surface_below(BOX, np.array([0.0, 0.5, 0.0])))


def test_a_seat_annotated_facing_several_ways_is_faced_by_the_best_of_them():
    """A table's one seat annotated facing -z, -x and +x (in that order); a sit facing +x is 0
    degrees off (+x is annotated), not 90 against the first; a far goal facing +x is not counted."""
    T = 150
    xs = np.concatenate([np.linspace(0.5, 1.8, 60), np.full(T - 60, 1.8)])
    seq = walk(xs, np.concatenate([np.full(60, WALK), np.full(T - 60, SIT)]))  # it faces +x
    fwd = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    table = P.Goals(np.array([[2.0, 0.5, 0.0]] * 3), fwd, "sit")
    assert P.measures(seq, FIELD, table)["facing_deg"] == pytest.approx(0.0)
    far = P.Goals(
        np.array([[2.0, 0.5, 0.0], [2.0, 0.5, 1.0]]), np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), "sit"
    )
    assert P.measures(seq, FIELD, far)["facing_deg"] == pytest.approx(90.0)


def test_standing_still_while_labelled_walk_is_timed():
    xs = np.concatenate([np.linspace(-3, -2, 30), np.full(60, -2.0), np.linspace(-2, -1, 30)])
    m = P.measures(walk(xs, np.full(120, WALK)), FIELD, GOALS)
    assert 1.7 <= m["still_walk_s"] <= 2.1  # the 60 still frames, give or take the speed's smoothing
    labels = np.full(120, WALK)
    labels[30:90] = IDLE  # standing, and saying so
    assert P.measures(walk(xs, labels), FIELD, GOALS)["still_walk_s"] == 0.0
    turning = walk(xs, np.full(120, WALK))  # on the spot, but turning 90 degrees in the 2 s (45 / s)
    yaw = np.radians(np.concatenate([np.zeros(30), np.linspace(0.0, 90.0, 60), np.full(30, 90.0)]))
    turning.root[:, 2], turning.root[:, 3] = np.cos(yaw), np.sin(yaw)  # (fx, fz): from +x towards +z
    assert P.measures(turning, FIELD, GOALS)["still_walk_s"] <= 0.2  # only where the turn fades


@pytest.fixture(scope="module")
def shipped():
    from hoigen.models.weights import default_weights_dir, load_weights

    if not (default_weights_dir() / "motion" / "config.json").exists():
        pytest.skip("no shipped weights in src/hoigen/weights")
    return load_weights(None)


def demo_request(**kw):
    """``hoigen demo``'s request: the bundled chair, its start and end, seed 0."""
    from hoigen.diffusion import SamplingOptions
    from hoigen.geometry.furniture import chair
    from hoigen.pipeline.request import new_request, one_object

    return new_request(one_object(chair()[0], np.eye(4), "sit", None), start=(0.4, 3.0, 190.0),
                       end=(2.5, 2.5, 60.0), sampling=SamplingOptions(seed=0), **kw)  # fmt: skip


def corrupted(res, k: int):
    """Sample k of a real result with every joint popping 0.5 m at frame 40, its checks redone."""
    seq = res.sequences[k]
    seq.positions[40:] += [0.0, 0.0, 0.5]
    target = [("sit", None, ObjectField(res.mesh_world))]
    res.checks[k] = P.sample_failures(seq, target, [res.task_goals[0][k]])
    return res


def test_the_flag_in_summary_and_stderr_on_a_known_bad_sample(shipped, tmp_path, capsys):
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.outputs import warn_failures, write_result

    req = demo_request(samples=2)
    res = generate(req, shipped)
    assert res.checks == [[], []]  # the demo: both believable
    res = corrupted(res, 0)
    assert res.checks[0][0].startswith("pop: a joint moves 0.5") and res.checks[1] == []
    write_result(req, res, tmp_path / "out", viewer=False)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["plausibility"] == [
        {"passed": False, "failed": res.checks[0]}, {"passed": True, "failed": []},
    ]  # fmt: skip
    warn_failures(res, "out")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hoigen: warning: out: sample 0: pop: a joint moves 0.5")


def test_redraws_replace_failing_samples_with_passing_ones(shipped):
    """A failing sample is replaced by the first passing one of a redraw (another seed, one redraw
    less); the passing samples stay; without redraws nothing is drawn again."""
    from dataclasses import replace

    from hoigen.pipeline.generate import generate

    req = demo_request(samples=2, redraws=1)
    res = corrupted(generate(replace(req, redraws=0), shipped), 0)
    kept, asked = res.sequences[1], []

    def run(r):
        asked.append(r)
        return generate(r, shipped)

    out = P.redraw_failing(req, res, run)
    (again,) = asked
    assert again.samples == 1 and again.redraws == 0
    assert again.sampling.seed == req.sampling.seed + P.REDRAW_SEED_STEP
    assert out.checks == [[], []] and out.sequences[1] is kept and out.seconds["redraws"] > 0
    assert P.max_step(out.sequences[0].positions)[0] < P.POP_METRES
    assert P.redraw_failing(replace(req, redraws=0), corrupted(out, 1), run) is out and len(asked) == 1
    assert out.checks[1]  # still flagged: no redraw was asked for


def test_the_pelvis_rise_speed_of_a_leap_and_of_a_calm_sit():
    h = np.concatenate([np.full(10, 0.5), np.linspace(0.5, 1.0, 6), np.full(10, 1.0)])  # 0.5 m in 5 frames
    assert P.pelvis_rise(h, 30.0) == pytest.approx(3.0)
    calm = np.linspace(0.95, 0.5, 30)  # sitting down over a second
    assert P.pelvis_rise(calm, 30.0) == pytest.approx(0.45 / 29 * 30)
