"""A sit leans back until its back meets a backrest, and no further than FREE_LEAN with nothing
behind it; its arms do not sink into the seat; leaning forward is left alone but for a hunch over a
seat with a backrest; the hold's turn fades in and out."""

import numpy as np
import pytest
import trimesh

from hoigen.data.skeleton import BODY_PARENTS, NECK, PELVIS
from hoigen.geometry.object_field import ObjectField
from hoigen.models.weights import load_skeleton
from hoigen.pipeline.engine import back_support as B

ROOT = np.array([0.0, 0.0, 0.0, 1.0])  # at the origin, facing +Z: behind is -Z


def upright_pose() -> np.ndarray:
    """(1, 22, 12) the rest skeleton, pelvis 0.55 m up, axes of the root frame, still."""
    offsets, _ = load_skeleton()
    pos = np.zeros((22, 3))
    for j in range(1, 22):
        pos[j] = pos[BODY_PARENTS[j]] + offsets[j]
    pose = np.zeros((1, 22, 12))
    pose[0, :, 0:3] = pos - pos[PELVIS] + [0.0, 0.55, 0.0]
    pose[0, :, 3:6] = [0.0, 0.0, 1.0]
    pose[0, :, 6:9] = [0.0, 1.0, 0.0]
    return pose


def leaning(degrees: float) -> np.ndarray:
    pose = upright_pose()
    return lean(pose, np.radians([degrees]) - B.torso_pitch(pose))


def lean(pose: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """The upper body turned forward by ``delta`` (1,) radians (about +X: +Y towards +Z)."""
    return B.tilt(pose, delta, np.array([[1.0, 0.0, 0.0]]))


def field_of(box_extents, centre) -> ObjectField:
    at = trimesh.transformations.translation_matrix(centre)
    return ObjectField(trimesh.creation.box(extents=box_extents, transform=at))


NOTHING = field_of((0.2, 0.2, 0.2), (5.0, 0.1, 5.0))  # nothing near the body


def pitch_after(pose: np.ndarray, field) -> float:
    angle, axis = B.supported_turn(field, pose[0], ROOT)
    assert np.allclose(axis, [1.0, 0.0, 0.0])  # a sit turns about its left axis
    return float(np.degrees(B.torso_pitch(pose)[0] + angle))


def test_lean_turns_the_upper_body_rigidly_about_the_pelvis():
    pose = upright_pose()
    turned = lean(pose, np.radians([-30.0]))
    assert np.degrees(B.torso_pitch(turned))[0] == pytest.approx(np.degrees(B.torso_pitch(pose))[0] - 30.0)
    d0 = np.linalg.norm(pose[0, :, None, :3] - pose[0, None, :, :3], axis=-1)
    d1 = np.linalg.norm(turned[0, :, None, :3] - turned[0, None, :, :3], axis=-1)
    upper = B.UPPER
    assert np.allclose(d0[np.ix_(upper, upper)], d1[np.ix_(upper, upper)])  # the upper body is rigid
    assert np.allclose(turned[0, PELVIS], pose[0, PELVIS])  # the pelvis and legs stay
    assert np.allclose(np.linalg.norm(turned[0, upper, 3:6], axis=-1), 1.0)
    assert turned[0, NECK, 2] < pose[0, NECK, 2]  # leaning back: the neck moves behind (-Z)


def test_with_nothing_behind_a_lean_back_comes_up_to_free_lean():
    assert pitch_after(leaning(-35.0), NOTHING) == pytest.approx(np.degrees(B.FREE_LEAN))


def test_a_backrest_stops_the_lean_where_the_back_meets_it():
    # an upright backrest 5 cm thick whose front is 0.25 m behind the pelvis
    backrest = field_of((0.6, 1.2, 0.05), (0.0, 0.6, -0.275))
    got = pitch_after(leaning(-40.0), backrest)
    assert -40.0 < got < np.degrees(B.FREE_LEAN)  # on it: further back than free, less than drawn
    assert backrest.distance(B._back_points(leaning(got))[0]).min() <= B.TOUCH  # its back rests on it
    one_step_up = B._back_points(leaning(got + np.degrees(B.STEP)))[0]
    assert backrest.distance(one_step_up).min() > B.TOUCH  # and a step more upright it would not
    far = field_of((0.6, 1.2, 0.05), (0.0, 0.6, -0.8))  # out of reach of the motion's own lean
    assert pitch_after(leaning(-40.0), far) == pytest.approx(np.degrees(B.FREE_LEAN))


def test_hands_on_the_seat_do_not_sink_into_it_as_the_torso_comes_up():
    """Hands resting on the seat beside the thighs, in front of the pelvis, go down as the upper body
    turns forward: it comes up only as far as they stay out of the seat."""
    from hoigen.data.skeleton import LEFT_ELBOW, LEFT_WRIST, RIGHT_ELBOW, RIGHT_WRIST

    pose = leaning(-35.0)
    pelvis = pose[0, PELVIS, :3]
    for j, side in ((LEFT_WRIST, 1), (RIGHT_WRIST, -1)):
        pose[0, j, :3] = pelvis + [0.3 * side, 0.0, 0.15]
    for j, side in ((LEFT_ELBOW, 1), (RIGHT_ELBOW, -1)):
        pose[0, j, :3] = pelvis + [0.3 * side, 0.15, 0.0]
    cushions = trimesh.util.concatenate(
        [
            trimesh.creation.box(
                extents=(0.15, 0.1, 0.3),
                transform=trimesh.transformations.translation_matrix([0.3 * side, pelvis[1] - 0.055, 0.15]),
            )
            for side in (1, -1)
        ]
    )  # fmt: skip  beside the thighs, their tops 5 mm under the hands
    seat = ObjectField(cushions)
    got = pitch_after(pose, seat)
    assert -35.0 <= got < np.degrees(B.FREE_LEAN) - 1.0  # not all the way up
    assert pitch_after(pose, NOTHING) == pytest.approx(np.degrees(B.FREE_LEAN))  # without the seat: up


def test_leaning_forward_or_slightly_back_is_left_alone():
    for degrees in (20.0, -5.0):
        assert pitch_after(leaning(degrees), NOTHING) == pytest.approx(degrees)


def test_a_hunch_with_a_backrest_behind_sits_up_to_hunch():
    """Hunched 35 degrees forward on a deep sofa, its backrest 0.45 m behind the pelvis (the back's
    upper points come within BACK_NEAR of it leaning back to BACK_REACH): it sits up to HUNCH. With nothing
    behind (a table top, a stool) it stays hunched, and a backrest further back is out of reach."""
    deep_sofa = field_of((0.6, 1.2, 0.1), (0.0, 0.6, -0.5))  # the backrest's front 0.45 m behind
    assert pitch_after(leaning(35.0), deep_sofa) == pytest.approx(np.degrees(B.HUNCH))
    assert pitch_after(leaning(35.0), NOTHING) == pytest.approx(35.0)
    far = field_of((0.6, 1.2, 0.1), (0.0, 0.6, -0.9))
    assert pitch_after(leaning(35.0), far) == pytest.approx(35.0)
    assert pitch_after(leaning(10.0), deep_sofa) == pytest.approx(10.0)  # within HUNCH: left


def test_a_hunch_over_a_deep_backless_top_stays(monkeypatch):
    """Sat on the front of a deep top that rises behind the pelvis to its height (a low chaise's end,
    from 0.2 to 1 m behind), leaning back far the lower back comes near the top itself: that is no
    backrest, and the hunch stays; counting the back's lower points, it sat up."""
    table = field_of((0.8, 0.1, 0.8), (0.0, 0.55 - 0.05, -0.6))
    assert pitch_after(leaning(35.0), table) == pytest.approx(35.0)
    monkeypatch.setattr(B, "BACK_ABOVE", -1.0)
    assert pitch_after(leaning(35.0), table) == pytest.approx(np.degrees(B.HUNCH))


def test_the_hold_turns_and_the_turn_fades_in_and_out():
    """A sit leaning back 35 degrees on frames 40-79 of 120, nothing behind: the hold comes up to
    FREE_LEAN, the walk before and after is untouched, no frame turns more than 25 / RAMP degrees."""
    from hoigen.data.clips import SIT
    from hoigen.pipeline.engine.chain import STYLE_PIVOT
    from hoigen.pipeline.engine.seat_height import RAMP

    T, h0, h1 = 120, 40, 79
    poses = np.repeat(leaning(-35.0), T, 0).reshape(T, 264)
    states = np.zeros((T, 122))
    states[h0 : h1 + 1, STYLE_PIVOT.start + SIT] = 1.0
    out = B.lean_on_support(np.repeat(ROOT[None], T, 0), poses, states, 0, (h0, h1), SIT, NOTHING)
    pitch = np.degrees(B.torso_pitch(out.reshape(T, 22, 12)))
    np.testing.assert_allclose(pitch[h0 : h1 + 1], np.degrees(B.FREE_LEAN))
    np.testing.assert_allclose(pitch[: h0 - RAMP], -35.0)
    np.testing.assert_allclose(pitch[h1 + RAMP :], -35.0)
    assert np.abs(np.diff(pitch)).max() <= 25.0 / RAMP + 1e-6
    lying = B.lean_on_support(np.repeat(ROOT[None], T, 0), poses, states, 0, (h0, h1), SIT + 1, NOTHING)
    assert np.array_equal(lying, poses)  # lying is not a sit


@pytest.mark.parametrize("yaw", [0.0, 90.0])
def test_a_half_raised_lie_comes_down_onto_the_bed(yaw):
    """A lie whose torso is up 50 degrees off the mattress (40 from vertical), leaning back (yaw 0)
    or sideways (yaw 90: along +X in its root frame), is lowered until its back rests on it."""
    from hoigen.data.clips import LIEDOWN

    pose = leaning(-40.0)
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    turn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about +Y: -Z towards -X
    for a, b in ((0, 3), (3, 6), (6, 9)):
        pose[0, :, a:b] = pose[0, :, a:b] @ turn.T
    bed = field_of((2.0, 0.4, 2.0), (0.0, pose[0, PELVIS, 1] - 0.06 - 0.2, 0.0))  # its top 6 cm under
    angle, axis = B.supported_turn(bed, pose[0], ROOT, LIEDOWN)
    lowered = B.tilt(pose, np.array([angle]), axis[None])
    after = np.degrees(B._from_vertical(lowered))[0]
    assert 70.0 < after <= 90.0
    assert bed.distance(B._back_points(lowered)[0]).min() <= B.TOUCH

    def heading(p):  # the torso's direction on the floor
        t = (p[0, NECK, :3] - p[0, PELVIS, :3])[[0, 2]]
        return t / np.linalg.norm(t)

    np.testing.assert_allclose(heading(lowered), heading(pose), atol=1e-9)  # lowered where it leant


def test_a_lie_sitting_up_forward_is_not_laid_face_down():
    from hoigen.data.clips import LIEDOWN

    pose = leaning(40.0)  # up, leaning towards where its hips face
    bed = field_of((2.0, 0.4, 2.0), (0.0, pose[0, PELVIS, 1] - 0.26, 0.0))
    assert B.supported_turn(bed, pose[0], ROOT, LIEDOWN)[0] == 0.0


@pytest.mark.slow
def test_on_a_backless_stool_the_generated_hold_leans_back_no_further_than_free_lean():
    """End to end (shipped weights): the hold's torso on a stool with nothing behind it, with the
    chain's lean and without it (``no-back-support``), the same seed."""
    from hoigen.diffusion import SamplingOptions
    from hoigen.models.weights import default_weights_dir, load_weights
    from hoigen.pipeline.generate import generate
    from hoigen.pipeline.plausibility import Goals, measures
    from hoigen.pipeline.request import new_request, one_object

    if not (default_weights_dir() / "motion" / "config.json").exists():
        pytest.skip("no shipped weights in src/hoigen/weights")
    w = load_weights(None)
    at = trimesh.transformations.translation_matrix([0.0, 0.225, 0.0])
    stool = trimesh.creation.box(extents=(0.8, 0.45, 0.8), transform=at)
    goals = Goals(np.array([[0.0, 0.55, 0.2]]), np.array([[0.0, 0.0, 1.0]]), "sit")
    pitch = {}
    for method in ("hoigen", "no-back-support"):
        req = new_request(one_object(stool, np.eye(4), "sit", None), start=(0.0, 3.0, 180.0), end=None,
                          samples=4, sampling=SamplingOptions(seed=3), method=method)  # fmt: skip
        res = generate(req, w)
        field = ObjectField(stool)
        pitch[method] = [measures(s, field, goals, s.phases.get("interaction"))["torso_pitch_deg"]
                         for s in res.sequences]  # fmt: skip
    assert all(p >= np.degrees(B.FREE_LEAN) - 3.0 for p in pitch["hoigen"])  # the hold's wobble
    assert min(pitch["no-back-support"]) < np.degrees(B.FREE_LEAN) - 20.0  # it leant back into the air
