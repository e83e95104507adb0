"""Push-out: joints and bone points inside the object come out, smoothly, and nothing else moves."""

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.eval.body import body_points
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.triangle_mesh import box
from hoigen.pipeline.body import push_out as po

# a mattress: 2 x 0.5 x 2 m, its top at y = 0.5, its near edge at z = -1
MATTRESS = ObjectField(box((2.0, 0.5, 2.0), (0.0, 0.25, 0.0)), resolution=0.03, margin=0.2)


def body_far_away(t_len: int) -> np.ndarray:
    """(T, 22, 3) every joint 3 m from the mattress."""
    p = np.zeros((t_len, 22, 3))
    p[..., 0] = 3.0 + 0.01 * np.arange(22)
    p[..., 1] = 1.0
    return p


def deepest(p: np.ndarray) -> float:
    return float(MATTRESS.signed_distance(body_points(p)).max())


def standing_skeleton() -> tuple[np.ndarray, np.ndarray]:
    """The shipped skeleton's (22, 3) offsets and its rest pose (22, 3) standing on the floor."""
    from hoigen.models.weights import load_skeleton

    offsets, _ = load_skeleton()
    rest = np.zeros((22, 3))
    for j in range(1, 22):
        rest[j] = rest[sk.BODY_PARENTS[j]] + offsets[j]
    return offsets, rest - [0.0, rest[:, 1].min(), 0.0]


def test_a_body_outside_is_left_alone():
    p = body_far_away(20)
    out, moved = po.push_out(p, MATTRESS)
    assert not moved
    np.testing.assert_array_equal(out, p)


def test_a_shin_through_the_edge_is_carried_out_whole():
    """Knee above the mattress, ankle in front of it: both joints outside, the shin's middle inside."""
    p = body_far_away(30)
    p[:, sk.LEFT_KNEE] = [0.0, 0.55, -0.95]
    p[:, sk.LEFT_ANKLE] = [0.0, 0.15, -1.06]
    p[:, sk.LEFT_FOOT] = [0.0, 0.05, -1.15]
    assert MATTRESS.signed_distance(p[:, [sk.LEFT_KNEE, sk.LEFT_ANKLE]]).max() < 0  # the ends are out
    assert deepest(p) > 0.02  # the metric sees the shin inside
    out, moved = po.push_out(p, MATTRESS)
    assert moved
    assert deepest(out) <= po.TOLERANCE + 0.005
    np.testing.assert_array_equal(out[:, sk.RIGHT_KNEE], p[:, sk.RIGHT_KNEE])  # the far leg stays


def test_a_brief_dip_is_pushed_out_without_a_jump():
    """A wrist dips 6 cm into the mattress for a few frames: pushed out, and it never jumps."""
    t = np.arange(60)
    p = body_far_away(60)
    depth = 0.06 * np.exp(-0.5 * ((t - 30) / 3.0) ** 2)  # (T,)
    p[:, sk.RIGHT_WRIST] = np.stack([0.01 * t - 0.3, 0.5 - depth, np.zeros(60)], 1)  # over the middle
    p[:, sk.RIGHT_ELBOW] = p[:, sk.RIGHT_WRIST] + [0.0, 0.25, 0.0]
    out, _ = po.push_out(p, MATTRESS)
    wrist = MATTRESS.signed_distance(out[:, sk.RIGHT_WRIST])
    assert wrist.max() <= po.TOLERANCE + 0.005
    steps = np.linalg.norm(np.diff(out[:, sk.RIGHT_WRIST], axis=0), axis=-1)
    assert steps.max() < 0.03  # 0.9 m/s: no frame pops


# a step on the floor: 0.4 x 0.2 x 0.6 m, its top at y = 0.2
STEP = ObjectField(box((0.4, 0.2, 0.6), (0.0, 0.1, 0.0)), resolution=0.02, margin=0.2)


def leg_in_the_step(t_len: int) -> np.ndarray:
    """(T, 22, 3) the left foot inside the step, its ankle and toe nearest the step's underside."""
    p = body_far_away(t_len)
    p[:, sk.LEFT_HIP] = [0.1, 0.9, 0.0]
    p[:, sk.LEFT_KNEE] = [0.1, 0.5, 0.0]
    p[:, sk.LEFT_ANKLE] = [0.1, 0.08, 0.0]
    p[:, sk.LEFT_FOOT] = [0.1, 0.03, 0.12]
    return p


def test_a_foot_inside_a_step_leaves_up_or_sideways_not_through_the_floor():
    """The nearest face of a toe 3 cm above the floor inside a step is the step's underside; the floor
    is solid, so the toe leaves through a side (before, it was pushed 5-11 cm under the floor)."""
    p = leg_in_the_step(30)
    assert STEP.signed_distance(p[:, [sk.LEFT_ANKLE, sk.LEFT_FOOT]]).min() > 0.02
    out, moved = po.push_out(p, STEP)
    assert moved
    assert out[..., 1].min() >= po.FLOOR - 1e-9
    assert np.all(out[:, sk.LEFT_FOOT, 1] >= p[:, sk.LEFT_FOOT, 1] - 1e-9)  # never down
    assert STEP.signed_distance(out[:, [sk.LEFT_ANKLE, sk.LEFT_FOOT]]).max() <= po.TOLERANCE


def test_a_pushed_leg_is_bent_to_its_pushed_ankle_with_its_bone_lengths():
    """After a fit, the leg whose joints the push moved has its ankle where the push put it (within its
    reach), the knee bent by IK; the other leg is untouched."""
    before = leg_in_the_step(5)
    pushed = before.copy()
    pushed[:, [sk.LEFT_KNEE, sk.LEFT_ANKLE, sk.LEFT_FOOT]] += [0.1, 0.0, 0.0]
    fitted = pushed.copy()
    fitted[:, sk.LEFT_ANKLE] += [0.0, -0.05, 0.0]  # the fit sank the ankle ...
    fitted[:, sk.LEFT_FOOT] += [0.0, -0.05, 0.0]  # ... and the toe with it
    out = po._bend_pushed_limbs(fitted, pushed, before, None, po.LEGS)
    np.testing.assert_allclose(out[:, sk.LEFT_ANKLE], pushed[:, sk.LEFT_ANKLE], atol=1e-9)
    for a, b in ((sk.LEFT_HIP, sk.LEFT_KNEE), (sk.LEFT_KNEE, sk.LEFT_ANKLE), (sk.LEFT_ANKLE, sk.LEFT_FOOT)):
        np.testing.assert_allclose(
            np.linalg.norm(out[:, b] - out[:, a], axis=-1),
            np.linalg.norm(fitted[:, b] - fitted[:, a], axis=-1),
        )
    np.testing.assert_array_equal(out[:, sk.RIGHT_KNEE], fitted[:, sk.RIGHT_KNEE])


def arm_over_the_mattress(t_len: int, wrist_y: float) -> np.ndarray:
    """(T, 22, 3) a body far off but for its left arm: shoulder 0.9 m over the floor beside the mattress,
    the elbow bent down, the wrist at ``wrist_y`` over the mattress's top (y = 0.5)."""
    p = body_far_away(t_len)
    p[:, sk.LEFT_SHOULDER] = [0.0, 0.9, -1.3]
    p[:, sk.LEFT_ELBOW] = [0.0, 0.65, -1.25]
    p[:, sk.LEFT_WRIST] = [0.0, wrist_y, -1.0 + 0.1]
    return p


def test_a_pushed_wrist_is_reached_by_bending_the_arm():
    """The fit left a pushed wrist 3 cm in the mattress (the bone's length): the arm bends to it."""
    before = arm_over_the_mattress(20, 0.47)
    pushed = before.copy()
    pushed[:, sk.LEFT_WRIST, 1] = 0.505  # out, where the push put it
    out = po._bend_pushed_limbs(before, pushed, before, MATTRESS, po.ARMS)
    np.testing.assert_allclose(out[:, sk.LEFT_WRIST], pushed[:, sk.LEFT_WRIST], atol=1e-9)
    for a, b in ((sk.LEFT_SHOULDER, sk.LEFT_ELBOW), (sk.LEFT_ELBOW, sk.LEFT_WRIST)):
        np.testing.assert_allclose(
            np.linalg.norm(out[:, b] - out[:, a], axis=-1),
            np.linalg.norm(before[:, b] - before[:, a], axis=-1),
        )
    np.testing.assert_array_equal(out[:, sk.RIGHT_WRIST], before[:, sk.RIGHT_WRIST])


def test_an_arm_is_not_bent_into_the_object():
    """An arm along the mattress, its wrist 3 cm in. Bending it to a wrist pushed up and back would put
    the elbow 10 cm into the mattress: the arm stays as fitted on those frames. Pushed straight up,
    the wrist is reached; the arm eases from one to the other without a jump."""
    before = body_far_away(40)
    before[:, sk.LEFT_SHOULDER] = [0.0, 0.60, -0.8]
    before[:, sk.LEFT_ELBOW] = [0.0, 0.52, -0.55]
    before[:, sk.LEFT_WRIST] = [0.0, 0.47, -0.3]
    pushed = before.copy()
    pushed[:20, sk.LEFT_WRIST] = [0.0, 0.505, -0.4]
    pushed[20:, sk.LEFT_WRIST] = [0.0, 0.505, -0.3]
    bent = before.copy()
    po.shift_end(bent, np.arange(40), po.ARMS[1], pushed[:, sk.LEFT_WRIST] - bent[:, sk.LEFT_WRIST])
    assert MATTRESS.signed_distance(bent[:20, [sk.LEFT_ELBOW]]).min() > 0.05  # unguarded: in
    out = po._bend_pushed_limbs(before, pushed, before, MATTRESS, po.ARMS)
    np.testing.assert_allclose(out[:12], before[:12])  # kept as fitted
    np.testing.assert_allclose(out[-6:, sk.LEFT_WRIST], pushed[-6:, sk.LEFT_WRIST], atol=1e-6)  # bent
    assert MATTRESS.signed_distance(body_points(out)).max() <= 0.031  # never deeper than the fitted arm
    assert np.linalg.norm(np.diff(out[:, sk.LEFT_WRIST], axis=0), axis=-1).max() < 0.02


def test_depth_near_reads_the_field_only_near_the_objects():
    """Where the field is read it is the field's; elsewhere -inf, and a scene takes the largest."""
    from hoigen.geometry.scene_field import SceneField

    rng = np.random.default_rng(0)
    pts = rng.uniform([-2.0, -0.5, -2.0], [2.0, 1.5, 2.0], size=(40, 5, 3))  # (T, P, 3) groups
    near = MATTRESS.depth_near(pts, po.BOX_PAD)
    full = MATTRESS.signed_distance(pts)
    read = np.isfinite(near)
    np.testing.assert_array_equal(near[read], full[read])
    assert read.any() and not read.all()
    assert np.all(full[~read] < 0)  # nothing unread is inside
    other = ObjectField(box((0.5, 0.5, 0.5), (1.5, 0.25, 1.5)), resolution=0.03, margin=0.2)
    scene = SceneField([MATTRESS, other], ["mattress", "stool"])
    np.testing.assert_array_equal(
        scene.depth_near(pts, po.BOX_PAD), np.maximum(near, other.depth_near(pts, po.BOX_PAD))
    )


def test_each_round_reads_only_the_frames_that_changed_and_pushes_the_same(monkeypatch):
    """The push keeps the move of a frame whose joints did not change since it was read (a move is a
    function of its frame alone): the same joints to the bit as reading every frame every round."""
    from scipy.ndimage import gaussian_filter1d

    t = np.arange(120)
    p = body_far_away(120)
    depth = 0.06 * np.exp(-0.5 * ((t - 60) / 3.0) ** 2)
    p[:, sk.RIGHT_WRIST] = np.stack([0.01 * t - 0.6, 0.5 - depth, np.zeros(120)], 1)
    p[:, sk.RIGHT_ELBOW] = p[:, sk.RIGHT_WRIST] + [0.0, 0.25, 0.0]

    def every_frame(positions):  # push_out as it was, every frame read every round
        q = positions.copy()
        lowest = np.minimum(q[..., 1], po.FLOOR)
        for _ in range(po.ROUNDS):
            move = po.body_moves(MATTRESS, q)
            if not np.any(move):
                break
            q += gaussian_filter1d(move, po.SIGMA, axis=0, mode="nearest")
            d = q - positions
            n = np.linalg.norm(d, axis=-1, keepdims=True)
            q = positions + d * np.minimum(1.0, po.MAX_PUSH / np.maximum(n, 1e-12))
            q[..., 1] = np.maximum(q[..., 1], lowest)
        return q

    expected = every_frame(p)
    read = []
    body_moves = po.body_moves
    monkeypatch.setattr(po, "body_moves", lambda field, q: read.append(len(q)) or body_moves(field, q))
    out, moved = po.push_out(p, MATTRESS)
    assert moved
    np.testing.assert_array_equal(out, expected)
    assert read[0] == 120 and max(read[1:]) < 60  # after the first round: the frames near the dip


def test_the_fits_changes_reach_the_output_smoothly(monkeypatch):
    """A push that moves a leg 0.2 m on one frame only (as the fits' re-aimed knees did) comes out
    spread over the neighbouring frames, not as a 0.2 m pop."""
    offsets, rest = standing_skeleton()
    t_len = 41
    positions = np.repeat(rest[None], t_len, 0)  # standing still
    rotations = np.repeat(np.eye(3)[None, None], t_len, 0).repeat(22, 1)  # (T, 22, 3, 3)
    calls = []

    def one_frame_push(p, field):
        calls.append(1)
        out = p.copy()
        if len(calls) == 1:
            out[20, [sk.LEFT_KNEE, sk.LEFT_ANKLE, sk.LEFT_FOOT]] += [0.2, 0.0, 0.0]
        return out, len(calls) == 1

    monkeypatch.setattr(po, "push_out", one_frame_push)
    monkeypatch.setattr(po, "STANDING_PUSHES", 0)  # it reads the field
    pos, _ = po.fit_clear(positions, rotations, offsets, None)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max()
    assert 0.0 < step < 0.05  # moved, but no frame jumps


def test_a_brief_stumble_into_the_mattress_ends_outside(monkeypatch):
    """A standing body leans into the mattress's side for a few frames (its shins 9 cm in): the fits'
    smoothing leaves part of the push undone (3.5 cm), and the final pushes take it out to the
    push's tolerance."""
    offsets, rest = standing_skeleton()
    t = np.arange(61)
    lean = 0.12 * np.exp(-0.5 * ((t - 30) / 2.0) ** 2)  # (T,) into the side at z = -1
    low = rest[:, 1] < 0.45  # the legs below the mattress's top
    front = rest[low, 2].max()  # the legs' front, facing +z
    positions = np.repeat(rest[None], len(t), 0) + np.stack(
        [np.zeros_like(t), np.zeros_like(t), -1.02 - front + lean], axis=1
    )[:, None].astype(float)
    rotations = np.repeat(np.eye(3)[None, None], len(t), 0).repeat(22, 1)
    assert deepest(positions) > 0.08
    pos, _ = po.fit_clear(positions, rotations, offsets, MATTRESS)
    assert deepest(pos) <= po.TOLERANCE + 0.005
    monkeypatch.setattr(po, "FINAL_PUSHES", 0)
    monkeypatch.setattr(po, "STANDING_PUSHES", 0)  # it would take the standing body out whole
    pos, _ = po.fit_clear(positions, rotations, offsets, MATTRESS)
    assert deepest(pos) > 0.025


# an armchair's seat block: 1 x 0.3 x 1 m, y 0.3..0.6, its front at z = -0.5 (a standing knee's height)
SEAT_BLOCK = ObjectField(box((1.0, 0.3, 1.0), (0.0, 0.45, 0.0)), resolution=0.03, margin=0.2)


def test_a_standing_body_with_a_knee_inside_is_moved_out_whole(monkeypatch):
    """A standing body steps up to the seat block's front until its knee is 5 cm inside, and back
    (stepping away along an armchair's front): it is moved out whole, each frame by one horizontal
    shift, no frame jumping; with no standing pushes it stays inside."""
    offsets, rest = standing_skeleton()
    t = np.arange(61)
    knee_z = rest[sk.LEFT_KNEE, 2]  # the rest body faces -z: its knees are its part nearest +z
    z = -0.5 - 0.04 - knee_z + 0.09 * np.exp(-0.5 * ((t - 30) / 5.0) ** 2)  # (T,)
    positions = np.repeat(rest[None], len(t), 0) + np.stack([0 * z, 0 * z, z], axis=1)[:, None]

    def deepest_in(p):
        return float(SEAT_BLOCK.signed_distance(body_points(p)).max())

    assert deepest_in(positions) > 0.045
    out = po.push_standing(positions, SEAT_BLOCK)
    assert deepest_in(out) <= po.TOLERANCE + 0.005
    shift = out - positions  # (T, 22, 3)
    np.testing.assert_allclose(shift, np.repeat(shift[:, :1], 22, 1), atol=1e-12)  # whole
    assert np.abs(shift[..., 1]).max() == 0.0  # sideways
    assert np.linalg.norm(np.diff(out, axis=0), axis=-1).max() < 0.03
    monkeypatch.setattr(po, "STANDING_PUSHES", 0)
    assert deepest_in(po.push_standing(positions, SEAT_BLOCK)) > 0.045


def test_a_seated_body_is_not_moved_whole():
    """Seated on the block, the pelvis 10 cm over it, the legs through its front: not a standing body,
    so not moved (the pushes and fits before take its legs out)."""
    _, rest = standing_skeleton()
    seated = rest + [0.0, 0.6 + 0.1 - rest[sk.PELVIS, 1], -0.2]
    positions = np.repeat(seated[None], 30, 0)
    assert float(SEAT_BLOCK.signed_distance(body_points(positions)).max()) > 0.1
    np.testing.assert_array_equal(po.push_standing(positions, SEAT_BLOCK), positions)


def test_the_clear_body_stands_on_the_floor_before_the_standing_push():
    """A standing body 5 cm too low, its left foot drawn back under a seat's front: ``fit_clear`` lifts
    it onto the floor before the standing push (lifted after it, a shin rose 2.8 cm into a sofa's front
    as the body stood up), and it ends no deeper than the push's tolerance."""
    from hoigen.pipeline.body.foot_cleanup import LEGS, shift_end

    offsets, rest = standing_skeleton()
    body = rest[None].copy()
    left = next(leg for leg in LEGS if leg[2] == sk.LEFT_ANKLE)
    shift_end(body, np.array([0]), left, np.array([[0.0, 0.0, -0.15]]))  # the foot drawn back
    body = body[0] - [0.0, 0.05, 0.0]
    ankle, knee = body[sk.LEFT_ANKLE], body[sk.LEFT_KNEE]
    p = ankle + 0.25 * (knee - ankle)  # the shin's lowest tested point
    seat = ObjectField(box((0.3, 0.3, 1.0), (ankle[0], p[1] + 0.17, p[2] + 0.03 - 0.5)), resolution=0.02)
    positions = np.repeat(body[None], 30, 0)
    rotations = np.repeat(np.eye(3)[None, None], 30, 0).repeat(22, 1)
    assert positions[:, [sk.LEFT_FOOT, sk.RIGHT_FOOT], 1].min() < po.FLOOR - 0.02  # under the floor
    out, _ = po.fit_clear(positions, rotations, offsets, seat)
    assert out[:, [sk.LEFT_FOOT, sk.RIGHT_FOOT], 1].min() >= po.FLOOR - 1e-6
    assert float(seat.signed_distance(body_points(out)).max()) <= po.TOLERANCE + 0.005
