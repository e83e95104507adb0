"""The evaluation metrics (hoigen.eval: phases, fd, curves, diversity, body, bootstrap) against known
answers on tiny synthetic sequences."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from hoigen.data.features import TRAJ_OFFSETS
from hoigen.data.sequence import MotionSequence
from hoigen.eval import body, bootstrap, curves, diversity, fd, phases
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.rotations import yaw_to_mat

WALK, SIT, LIEDOWN = 1, 3, 4
# a standing body in its root frame (x = left, y = up, z = forward), metres; the left foot is the lower
STAND = np.array(
    [
        [0.0, 0.95, 0.0],
        [0.1, 0.9, 0.0],
        [0.1, 0.5, 0.0],
        [0.1, 0.1, 0.0],
        [0.1, 0.02, 0.1],
        [-0.1, 0.9, 0.0],
        [-0.1, 0.5, 0.0],
        [-0.1, 0.1, 0.0],
        [-0.1, 0.03, 0.1],
        [0.0, 1.05, 0.0],
        [0.0, 1.2, 0.0],
        [0.0, 1.35, 0.0],
        [0.05, 1.45, 0.0],
        [0.18, 1.45, 0.0],
        [0.2, 1.2, 0.0],
        [0.2, 0.95, 0.0],
        [0.0, 1.5, 0.0],
        [0.0, 1.65, 0.0],
        [-0.05, 1.45, 0.0],
        [-0.18, 1.45, 0.0],
        [-0.2, 1.2, 0.0],
        [-0.2, 0.95, 0.0],
    ]
)


def make_seq(root, labels=None, local=None) -> MotionSequence:
    """Body ``local`` (T, 22, 3) or STAND carried by ``root`` (T, 4); every joint faces the root forward."""
    root = planar.normalize_root(np.asarray(root, float))
    T = len(root)
    local = np.broadcast_to(STAND, (T, 22, 3)) if local is None else local
    rot = planar.root_rotation(root) @ yaw_to_mat(np.pi)  # local -Z -> root forward
    return MotionSequence(
        positions=planar.root_to_world(local, root),
        rotations=np.repeat(rot[:, None], 22, axis=1),
        root=root,
        labels=np.full(T, WALK) if labels is None else np.asarray(labels),
        contacts=np.zeros((T, 5)),
        offsets=np.zeros((22, 3)),
    )


def straight_root(T, speed=0.0, yaw=0.0, start=(0.0, 0.0)):
    """Walking forward at ``speed`` m/s (30 fps) with a constant heading."""
    d = np.arange(T) * speed / 30.0
    return planar.root_from_xz_yaw(start[0] + d * np.sin(yaw), start[1] + d * np.cos(yaw), np.full(T, yaw))


def track(*runs):
    """Labels from (action, length) runs."""
    return np.concatenate([np.full(n, a) for a, n in runs])


SIT_TRACK = track((WALK, 100), (SIT, 100), (WALK, 100))  # T = 300


# --------------------------------------------------------------------------------------------- phases
def test_phase_segments_on_a_label_track():
    assert phases.phase_segments(SIT_TRACK) == {
        "approach": (0, 99),
        "interaction": (100, 199),
        "leave": (200, 299),
    }
    assert phases.phase_segments(SIT_TRACK, expand=30) == {
        "approach": (0, 69),
        "interaction": (70, 229),
        "leave": (230, 299),
    }
    capped = track((WALK, 100), (SIT, 160), (WALK, 40))
    assert phases.phase_segments(capped, cap=60)["interaction"] == (100, 239)
    assert phases.phase_segments(capped, cap=60)["leave"] == (240, 299)
    never = np.full(300, WALK)
    assert phases.phase_segments(never) == {p: (0, 299) for p in phases.PHASES}
    stays = track((WALK, 100), (SIT, 200))
    expect = {"approach": (0, 99), "interaction": (100, 299), "leave": (100, 299)}
    assert phases.phase_segments(stays) == expect
    assert len(phases.segment_frames((0, -1))) == 0


def test_phase_segments_on_soft_weights_and_liedown():
    w = np.zeros((100, 5))
    w[:, LIEDOWN] = np.interp(np.arange(100), [0, 40, 50, 60, 100], [0, 0.8, 1.0, 0.8, 0])
    assert phases.interaction_action_of(w) == LIEDOWN
    seg = phases.phase_segments(w, cap=10)  # style >= 0.9: frames 45..55
    assert seg == {"approach": (0, 44), "interaction": (45, 55), "leave": (56, 99)}
    assert phases.phase_segments(w, SIT)["interaction"] == (0, 99)  # no sitting at all
    assert phases.interaction_action_of(SIT_TRACK) == SIT


def test_mid_interaction_frame_and_success():
    assert phases.mid_interaction_frame(SIT_TRACK) == 149
    long = track((WALK, 10), (SIT, 280), (WALK, 10))
    assert phases.mid_interaction_frame(long) == 289 - 120
    assert phases.success(SIT_TRACK)
    assert not phases.success(track((WALK, 100), (SIT, 200)))  # never left
    assert not phases.success(np.full(300, WALK))  # never reached


# ----------------------------------------------------------------------------------- windowed features
def test_windowed_features_of_a_still_pose_are_constant():
    seq = make_seq(straight_root(40, 0.0, yaw=0.6, start=(1.0, -2.0)))
    f = fd.windowed_features(seq)
    assert f.shape == (40, fd.WINDOW_FEATURE_DIM) == (40, 1807)
    np.testing.assert_allclose(f, np.broadcast_to(f[0], f.shape), atol=1e-12)
    traj = f[0, fd.FEATURE_SLICES["traj"]].reshape(13, 4)
    np.testing.assert_allclose(traj, np.tile([0.0, 0.0, 0.0, 1.0], (13, 1)), atol=1e-12)
    pose = f[0, fd.FEATURE_SLICES["pose"]].reshape(13, 135)
    np.testing.assert_allclose(pose[:, :3], np.tile(STAND[0], (13, 1)), atol=1e-12)  # pelvis in root frame
    np.testing.assert_allclose(pose[:, 3:9], np.tile([0, 0, 1, 0, 1, 0], (13, 1)), atol=1e-12)  # fwd, up


def test_windowed_features_of_a_straight_walk():
    seq = make_seq(straight_root(90, 1.5, yaw=np.pi / 2))  # 1.5 m/s along +x
    traj = fd.windowed_features(seq)[45, fd.FEATURE_SLICES["traj"]].reshape(13, 4)
    expect = np.stack([np.zeros(13), 1.5 * TRAJ_OFFSETS / 30.0, np.zeros(13), np.ones(13)], axis=-1)
    np.testing.assert_allclose(traj, expect, atol=1e-12)
    first = fd.windowed_features(seq)[0, fd.FEATURE_SLICES["traj"]].reshape(13, 4)
    np.testing.assert_allclose(first[:6], np.tile([0, 0, 0, 1.0], (6, 1)), atol=1e-12)  # clamped past


def test_windowed_features_are_invariant_to_a_rigid_motion():
    rng = np.random.default_rng(0)
    T = 40
    root = planar.root_from_xz_yaw(
        np.cumsum(rng.normal(0, 0.02, T)), np.cumsum(rng.normal(0, 0.02, T)), np.cumsum(rng.normal(0, 0.1, T))
    )
    pos = rng.normal(size=(T, 22, 3))
    rot = Rotation.random(T * 22, random_state=0).as_matrix().reshape(T, 22, 3, 3)
    ry, t = yaw_to_mat(0.7), np.array([1.5, 0.0, -2.0])  # a rigid motion of the floor plane
    moved_root = planar.compose_root(planar.root_from_xz_yaw(t[0], t[2], 0.7), root)
    for boundary in ("repeat", "mirror"):
        a = fd.windowed_features((root, pos, rot), boundary)
        b = fd.windowed_features((moved_root, pos @ ry.T + t, ry @ rot), boundary)
        np.testing.assert_allclose(a, b, atol=1e-9)


# -------------------------------------------------------------------------------------- Gaussian FD
def test_frechet_distance_self_shift_and_closed_form():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 4)) @ rng.normal(size=(4, 4))
    mu, sigma = fd.gaussian_stats(x)
    shift = np.array([0.3, -1.0, 2.0, 0.5])
    for method in ("sqrtm", "eigh"):
        assert fd.frechet_distance(mu, sigma, mu, sigma, method=method) == pytest.approx(0.0, abs=1e-8)
        mu2, sigma2 = fd.gaussian_stats(x + shift)
        assert fd.frechet_distance(mu, sigma, mu2, sigma2, method=method) == pytest.approx(shift @ shift)
        # diagonal Gaussians: sum of (sqrt a - sqrt b)^2
        zero = np.zeros(2)
        d = fd.frechet_distance(zero, np.diag([1.0, 4.0]), zero, np.diag([4.0, 9.0]), method=method)
        assert d == pytest.approx(2.0)
    s3 = np.cov(rng.normal(size=(50, 4)), rowvar=False)
    assert fd.frechet_distance(mu, sigma, mu, s3) == pytest.approx(
        fd.frechet_distance(mu, sigma, mu, s3, method="eigh")
    )


def test_frechet_distance_with_singular_covariances():
    rng = np.random.default_rng(2)
    m1, s1 = fd.gaussian_stats(rng.normal(size=(3, 10)))  # rank 2
    m2, s2 = fd.gaussian_stats(rng.normal(size=(4, 10)) + 1.0)  # rank 3
    a, b = fd.frechet_distance(m1, s1, m2, s2), fd.frechet_distance(m1, s1, m2, s2, method="eigh")
    assert np.isfinite(a) and a > 0
    assert a == pytest.approx(b, rel=1e-4)
    assert fd.frechet_distance(m1, s1, m1, s1) == pytest.approx(0.0, abs=1e-5)


def test_gaussian_accumulator_matches_the_pooled_stats():
    x = np.random.default_rng(3).normal(size=(60, 5)) + 100.0
    acc = fd.GaussianAccumulator()
    for chunk in (x[:7], x[7:8], x[8:]):
        acc.add(chunk)
    mu, sigma = acc.stats()
    mu_ref, sigma_ref = fd.gaussian_stats(x)
    np.testing.assert_allclose(mu, mu_ref, rtol=1e-12)
    np.testing.assert_allclose(sigma, sigma_ref, atol=1e-9)


def wavy_seq(T, phase, labels):
    t = np.arange(T) / 30.0
    root = planar.root_from_xz_yaw(np.sin(t + phase), 0.8 * t, 0.3 * np.cos(1.3 * t + phase))
    local = np.broadcast_to(STAND, (T, 22, 3)).copy()
    local[:, :, 1] += 0.05 * np.sin(3 * t + phase)[:, None]
    return make_seq(root, labels, local)


def test_fd_report_against_its_own_statistics_is_zero():
    labels = track((WALK, 90), (SIT, 60), (WALK, 90))
    seqs = [wavy_seq(240, p, labels) for p in (0.0, 1.0, 2.0)]
    ref, counts = fd.phase_feature_stats(seqs, pooling=fd.Pooling(part="traj"))
    assert counts["overall"] == 3 * (240 - 60)
    assert counts["approach"] == 3 * 30  # t1 = 90 - 30 (expanded), frames 0..29 dropped
    feats = [fd.windowed_features(q)[:, fd.FEATURE_SLICES["traj"]] for q in seqs]
    for key, rows in (("overall", slice(30, 210)), ("interaction", slice(60, 180))):
        mu, sigma = fd.gaussian_stats(np.concatenate([f[rows] for f in feats]))
        np.testing.assert_allclose(ref[key][0], mu, atol=1e-12)
        np.testing.assert_allclose(ref[key][1], sigma, atol=1e-12)
    assert counts["interaction_liedown"] == 0 and "interaction_liedown" not in ref
    rep = fd.fd_report(seqs, ref, parts=("traj",), method="eigh")
    for key in ("overall", "approach", "interaction", "leave", "interaction_sit"):
        assert rep[f"traj/{key}"] == pytest.approx(0.0, abs=1e-6)  # rank-deficient: ~sqrt(eps) error
    # no liedown frames: the whole-interaction FD stands in for that term of the average
    assert rep["traj/average"] == pytest.approx(0.0, abs=1e-6)
    other = [wavy_seq(240, p, labels) for p in (0.5, 1.5)]
    assert fd.fd_report(other, ref, parts=("traj",), method="eigh")["traj/overall"] > 1e-4


def test_fd_jackknife_matches_the_report_and_pairs_by_group():
    from hoigen.eval import fd_interval

    labels = track((WALK, 90), (SIT, 60), (WALK, 90))
    ref, _ = fd.phase_feature_stats(
        [wavy_seq(240, p, labels) for p in (0.0, 1.0, 2.0)], pooling=fd.Pooling(part="traj")
    )
    seqs = [wavy_seq(240, 0.3 * k, labels) for k in range(8)]
    groups = [k % 4 for k in range(8)]
    jk = fd_interval.fd_jackknife(seqs, groups, ref, part="traj")
    # the same FD up to rounding (the jackknife takes the square root of the reference's covariance)
    report = fd.fd_report(seqs, ref, parts=("traj",), method="eigh")["traj/average"]
    assert jk["FD"] == pytest.approx(report, rel=1e-4)
    assert len(jk["replicates"]) == jk["groups"] == 4 and jk["low"] < jk["FD"] < jk["high"]
    # a replicate is the FD of the sequences outside its group
    rest = [s for s, g in zip(seqs, groups, strict=True) if g != 2]
    rest_fd = fd.fd_report(rest, ref, parts=("traj",), method="eigh")["traj/average"]
    assert jk["replicates"][2] == pytest.approx(rest_fd, rel=1e-4)
    assert fd_interval.paired_jackknife(jk, jk) == {"diff": 0.0, "low": 0.0, "high": 0.0, "se": 0.0, "n": 4.0}
    with pytest.raises(ValueError, match="at least 3 groups"):
        fd_interval.fd_jackknife(seqs, [k % 2 for k in range(8)], ref, part="traj")


def test_the_report_carries_the_fd_interval_when_asked(monkeypatch):
    """``aggregate`` with ``fd_interval``: each method's FD_ci95 and the paired FD difference to hoigen
    (the jackknife on the 52-d traj features here; the report's own is on all 1807)."""
    from types import SimpleNamespace

    from hoigen.eval import fd_interval, protocol
    from hoigen.eval.reference import FdReference

    labels = track((WALK, 90), (SIT, 60), (WALK, 90))
    ref, _ = fd.phase_feature_stats(
        [wavy_seq(240, p, labels) for p in (0.0, 1.0, 2.0)], pooling=fd.Pooling(part="traj")
    )
    monkeypatch.setattr(protocol, "fd_report", lambda seqs, stats, method: {"all/average": 1.0})
    monkeypatch.setattr(
        protocol, "fd_jackknife", lambda s, g, r: fd_interval.fd_jackknife(s, g, r, part="traj")
    )
    seqs = {
        m: {"clip": [wavy_seq(240, 0.3 * k + shift, labels) for k in range(4)]}
        for m, shift in (("hoigen", 0.0), ("other", 0.9))
    }
    metrics = {m: {"clip": {"sliding": [0.1, 0.2, 0.3, 0.4]}} for m in seqs}
    runs = protocol.Runs([SimpleNamespace(name="clip")], metrics, seqs, None)
    reference = FdReference(ref, ("train",), "test")
    rep = protocol.aggregate(runs, protocol.EvalOptions(fd_interval=True), reference)
    for m in seqs:
        lo, hi = rep["methods"][m]["FD_ci95"]
        assert lo < rep["methods"][m]["FD_jackknife"]["FD"] < hi
    d = rep["paired_vs_hoigen"]["other"]["FD"]
    own = [rep["methods"][m]["FD_jackknife"]["FD"] for m in ("other", "hoigen")]
    assert d["diff"] == pytest.approx(own[0] - own[1], abs=1e-4) and d["low"] <= d["diff"] <= d["high"]
    lo, hi = rep["methods"]["other"]["FD_ci95"]
    assert f"| other | 1.00 | {lo:.2f} to {hi:.2f} | {d['diff']:+.2f} |" in protocol.markdown_table(rep)
    plain = protocol.aggregate(runs, protocol.EvalOptions(), reference)
    assert "FD_ci95" not in plain["methods"]["hoigen"] and "FD" not in plain["paired_vs_hoigen"]["other"]


def test_jackknife_interval_of_a_mean_is_the_t_interval():
    from scipy import stats

    from hoigen.eval.fd_interval import jackknife_interval

    x = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0])
    reps = [(x.sum() - v) / (len(x) - 1) for v in x]  # the mean less one value
    ci = jackknife_interval(x.mean(), reps)
    se = x.std(ddof=1) / np.sqrt(len(x))
    assert ci["se"] == pytest.approx(se)
    assert ci["high"] - x.mean() == pytest.approx(stats.t.ppf(0.975, len(x) - 1) * se)


# ------------------------------------------------------------------------------------ discrete Fréchet
def frechet_oracle(a, b):
    """Memoised recursion of the definition (Eiter & Mannila)."""
    d = lambda i, j: float(np.linalg.norm(a[i] - b[j]))  # noqa: E731

    @functools.cache
    def c(i, j):
        if i == 0 and j == 0:
            return d(0, 0)
        if i == 0:
            return max(c(0, j - 1), d(0, j))
        if j == 0:
            return max(c(i - 1, 0), d(i, 0))
        return max(min(c(i - 1, j), c(i - 1, j - 1), c(i, j - 1)), d(i, j))

    return c(len(a) - 1, len(b) - 1)


def test_discrete_frechet_by_hand_and_against_the_recursion():
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert curves.discrete_frechet(line, line + [0.0, 1.0]) == pytest.approx(1.0)
    assert curves.discrete_frechet(line, np.array([[0.0, 0.0], [2.0, 0.0]])) == pytest.approx(1.0)
    # a detour of height 3 in the middle costs 3; ends 0 and 5 apart on 1-D curves
    assert curves.discrete_frechet(line, np.array([[0.0, 0.0], [1.0, 3.0], [2.0, 0.0]])) == pytest.approx(3.0)
    assert curves.discrete_frechet(np.array([0.0, 1.0]), np.array([5.0])) == pytest.approx(5.0)
    rng = np.random.default_rng(4)
    for _ in range(20):
        a, b = rng.normal(size=(rng.integers(1, 7), 3)), rng.normal(size=(rng.integers(1, 7), 3))
        assert curves.discrete_frechet(a, b) == pytest.approx(frechet_oracle(a, b))
        assert curves.discrete_frechet(a, b) == pytest.approx(curves.discrete_frechet(b, a))


def test_curve_distances():
    labels = track((WALK, 60), (SIT, 60), (WALK, 90))
    gt = wavy_seq(210, 0.0, labels)
    same = curves.curve_distances(gt, gt)
    assert set(same) == {
        f"{p}/{k}" for p in ("approach", "leave") for k in ("position", "rotation", "traj_pos", "traj_rot")
    }
    assert all(v == pytest.approx(0.0, abs=1e-9) for v in same.values())
    shifted = make_seq(gt.root + [0.06, 0.08, 0.0, 0.0], labels, planar.world_to_root(gt.positions, gt.root))
    d = curves.curve_distances(shifted, gt)
    assert d["approach/traj_pos"] == pytest.approx(10.0)  # cm
    assert d["leave/position"] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------------------------- APD
def test_apd_of_identical_samples_is_zero():
    seqs = [wavy_seq(300, 0.0, SIT_TRACK) for _ in range(3)]
    pose, traj = diversity.apd_pose(seqs), diversity.apd_trajectory(seqs)
    assert pose == {"pos": 0.0, "rot": 0.0, "n": 3.0}
    assert traj == {"pos": 0.0, "rot": 0.0, "n": 3.0}
    assert diversity.apd_motion(seqs) == 0.0
    assert np.isnan(diversity.apd_motion(seqs[:1]))


def test_apd_trajectory_of_known_curves():
    labels = track((WALK, 20), (SIT, 20), (WALK, 21))  # 61 frames: 1 Hz samples at 0, 30, 60
    seqs = [make_seq(straight_root(61, v, yaw=0.4, start=(3.0, 1.0)), labels) for v in (1.0, 2.0, 3.0)]
    failed = make_seq(straight_root(61, 9.0), np.full(61, WALK))
    # xz curves (0, 0), (0, 100 v), (0, 200 v) cm: Fréchet = 200 |v1 - v2|
    expect = {"pos": 200.0, "rot": 0.0, "n": 2.0}
    assert diversity.apd_trajectory(seqs[:2] + [failed]) == pytest.approx(expect)
    assert diversity.apd_trajectory(seqs)["pos"] == pytest.approx((200 + 400 + 200) / 3)
    assert diversity.apd_trajectory(seqs[:2] + [failed], only_successful=False)["n"] == 3.0
    assert diversity.mean_over_groups([1.0, np.nan, 3.0]) == 2.0


def test_apd_pose_and_motion_of_known_differences():
    labels = track((WALK, 20), (SIT, 20), (WALK, 21))
    root = straight_root(61, 1.0, yaw=-1.0)
    a = make_seq(root, labels)
    moved = np.broadcast_to(STAND, (61, 22, 3)).copy()
    moved[:, 17] += [0.03, 0.04, 0.0]  # the head 5 cm away
    b = make_seq(root, labels, moved)
    b.rotations[:, 5] = b.rotations[:, 5] @ yaw_to_mat(np.pi / 2)  # right hip turned 90 deg about up
    pose = diversity.apd_pose([a, b])
    assert pose["pos"] == pytest.approx(5.0)
    assert pose["rot"] == pytest.approx(np.sqrt(2.0))  # the forward axis moves by sqrt(2), up stays
    lifted = np.broadcast_to(STAND, (61, 22, 3)).copy()
    lifted[:, 0, 1] += 0.1  # pelvis 10 cm higher all along
    assert diversity.apd_motion([a, make_seq(root, labels, lifted)]) == pytest.approx(0.1)


# ------------------------------------------------------------------------------------------- PE / RE
def test_pe_re_of_the_goal_and_of_a_known_offset():
    seq = make_seq(straight_root(300, 0.0, yaw=0.8, start=(1.0, 2.0)), SIT_TRACK)
    x, z, fx, fz = seq.root[149]
    assert body.pe_re(seq, [x, 0.45, z], [fx, 0.0, fz]) == pytest.approx((0.0, 0.0), abs=1e-9)
    for sign in (1.0, -1.0):
        yaw = 0.8 + sign * np.radians(30.0)
        goal_fwd = [np.sin(yaw), 0.3, np.cos(yaw)]  # vertical part ignored
        goal = [x + 0.06, 0.9, z - 0.08]
        assert body.pe_re(seq, goal, goal_fwd) == pytest.approx((10.0, 30.0))


# ---------------------------------------------------------------------------------------- penetration
def box(extents, centre, resolution=0.02):
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return ObjectField(mesh, resolution=resolution, margin=0.2)


def test_penetration_far_from_and_inside_a_box():
    seq = make_seq(straight_root(5, 0.5))
    far = body.penetration(seq, box((1.0, 1.0, 1.0), (5.0, 0.5, 5.0), resolution=0.06))
    assert (far.ratio, far.depth_mean, far.depth_max) == (0.0, 0.0, 0.0)
    assert np.all(far.frame_depth == 0.0)
    inside = body.penetration(seq, box((2.0, 2.4, 2.0), (0.0, 1.0, 0.0), resolution=0.06))
    assert inside.ratio == 100.0
    assert 0.0 < inside.depth_mean <= inside.frame_depth_mean <= inside.depth_max <= 100.0 + 2.0


def test_penetration_depth_radius_and_ratio():
    root = straight_root(4, 0.0)
    root[2:, 0] = 10.0  # the last two frames far away
    seq = make_seq(root)
    field = box((0.4, 0.4, 0.4), (0.0, 1.8, 0.0))  # y 1.6..2.0: only the head (1.65) is inside, 5 cm deep
    res = body.penetration(seq, field, points="joints")
    assert res.ratio == 50.0
    assert res.depth_max == pytest.approx(5.0, abs=1.0)
    np.testing.assert_allclose(res.frame_depth, [res.depth_max] * 2 + [0.0] * 2)
    assert body.penetration(seq, field, points="joints", tolerance=0.06).ratio == 0.0
    # with a 15 cm radius the neck (10 cm below the box) reaches 5 cm in, the head 20 cm
    fat = body.penetration(seq, field, radius=0.15, points="joints")
    assert fat.depth_max == pytest.approx(20.0, abs=1.0)
    assert fat.depth_mean == pytest.approx((5.0 + 20.0) / 2, abs=1.0)
    assert body.body_points(seq.positions, bone_points=3).shape == (4, 22 + 21 * 3, 3)
    assert body.penetration(seq, field, frames=(2, 3)).ratio == 0.0


# --------------------------------------------------------------------------------------- foot sliding
def test_foot_sliding_planted_and_moving():
    T = 31
    assert body.foot_sliding(make_seq(straight_root(T, 0.0))) == 0.0
    moving = make_seq(straight_root(T, 0.3, yaw=2.0))  # 1 cm per frame at 30 fps
    assert body.foot_sliding(moving) == pytest.approx((T - 1) / T)  # frame 0 counts 0
    assert body.foot_sliding(moving, frames=(5, 14)) == pytest.approx(9 / 10)
    assert body.foot_sliding(moving, frames=np.r_[0:10, 20:30]) == pytest.approx(18 / 20)
    # only the higher (right) foot swings: the lower left foot is planted
    swing = np.broadcast_to(STAND, (T, 22, 3)).copy()
    swing[:, 8, 1] = 0.2
    swing[:, 8, 2] += 0.05 * np.sin(np.arange(T))
    assert body.foot_sliding(make_seq(straight_root(T, 0.0), local=swing)) == 0.0


def test_foot_sliding_contact_counts_only_grounded_frames():
    T = 31
    local = np.broadcast_to(STAND, (T, 22, 3)).copy()
    local[16:, :, 1] += 0.2  # airborne from frame 16
    seq = make_seq(straight_root(T, 0.3), local=local)  # 1 cm per frame
    assert body.foot_sliding(seq) == pytest.approx(30 / 31)
    assert body.foot_sliding_contact(seq, height=0.05) == pytest.approx(15 / 16)  # frames 0..15, frame 0 = 0
    assert np.isnan(body.foot_sliding_contact(seq, frames=(20, 30)))
    walking = body.locomotion_frames(make_seq(straight_root(300), SIT_TRACK))
    assert walking.tolist() == list(range(100)) + list(range(200, 300))


# ------------------------------------------------------------------------------------------ bootstrap
def test_bootstrap_ci_and_paired_difference():
    rng = np.random.default_rng(5)
    a = rng.normal(2.0, 1.0, 200)
    lo, hi = bootstrap.bootstrap_ci(a)
    assert lo < a.mean() < hi and hi - lo < 0.5
    assert bootstrap.bootstrap_ci(a) == (lo, hi)  # deterministic
    assert bootstrap.bootstrap_ci(a, fn=lambda v: float(np.median(v)), n=200)[0] < np.median(a)
    b = a + 1.0 + rng.normal(0, 0.01, 200)
    d = bootstrap.paired_bootstrap_diff(a, b)
    assert d["low"] < -1.0 < d["high"] and d["high"] < -0.99
    assert d["diff"] == pytest.approx(-1.0, abs=0.01) and d["p"] == 0.0 and d["n"] == 200
    same = bootstrap.paired_bootstrap_diff(a, a + rng.normal(0, 0.01, 200))
    assert same["low"] < 0.0 < same["high"] and same["p"] > 0.05


def test_bad_options_are_rejected():
    seq = make_seq(straight_root(5))
    with pytest.raises(ValueError, match="interaction_action"):
        phases.phase_segments(SIT_TRACK, interaction_action=7)
    with pytest.raises(ValueError, match="boundary"):
        fd.windowed_features(seq, boundary="wrap")
    with pytest.raises(ValueError, match="points"):
        body.body_points(seq.positions, points="mesh")
    with pytest.raises(ValueError, match="method"):
        fd.frechet_distance(np.zeros(1), np.eye(1), np.zeros(1), np.eye(1), method="svd")
    with pytest.raises(ValueError, match="part"):
        fd.fd_report([seq], {}, parts=("legs",))


def test_seconds_over_the_object_counts_the_walk_across_its_footprint():
    """A walk straight through a 1 m box at 1 m/s stands over it for about 1 s; one beside it for 0."""
    from hoigen.eval.protocol import object_footprint

    box = trimesh.creation.box((1.0, 0.5, 1.0))
    box.apply_translation((0.0, 0.25, 0.0))
    field = ObjectField(box, np.eye(4))
    footprint = object_footprint(field)
    t = np.arange(121) / 30.0  # 4 s at 1 m/s from x = -2 to x = 2
    walk = np.full(len(t), WALK)
    through = make_seq(np.stack([t - 2.0, np.zeros_like(t), np.ones_like(t), np.zeros_like(t)], -1), walk)
    beside = make_seq(np.stack([t - 2.0, np.full_like(t, 1.2), np.ones_like(t), np.zeros_like(t)], -1), walk)
    assert body.seconds_over_object(through, footprint) == pytest.approx(1.0, abs=0.15)
    assert body.seconds_over_object(beside, footprint) == 0.0
    sitting = make_seq(through.root, np.full(len(t), SIT))  # labelled Sit: not a walk
    assert body.seconds_over_object(sitting, footprint) == 0.0
