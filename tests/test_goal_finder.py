"""Geometric goal finder on objects with known answers: boxes, a box chair, a bed, a pole, a placed chair."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoigen.errors import HoigenError
from hoigen.geometry.goal_finder import find_goals
from hoigen.io.mesh import load_mesh, placement_matrix

trimesh = pytest.importorskip("trimesh")


def _box(size, centre):
    box = trimesh.creation.box(extents=np.asarray(size, float))
    box.apply_translation(np.asarray(centre, float))
    return box


def _bench():
    """Backless box bench 1.2 (x) x 0.45 (y) x 0.45 (z), top at 0.45 m."""
    return _box((1.2, 0.45, 0.45), (0.0, 0.225, 0.0))


def _chair():
    """Box chair: seat slab 0.45 x 0.45 with top at 0.45 m on four legs, backrest on the -Z side."""
    parts = [_box((0.04, 0.41, 0.04), (sx * 0.205, 0.205, sz * 0.205)) for sx in (-1, 1) for sz in (-1, 1)]
    parts.append(_box((0.45, 0.04, 0.45), (0.0, 0.43, 0.0)))
    parts.append(_box((0.45, 0.5, 0.04), (0.0, 0.7, -0.205)))
    return trimesh.util.concatenate(parts)


def test_bench_goal_above_top_surface():
    goals = find_goals(_bench(), "sit")
    assert goals and all(g.action == "sit" for g in goals)
    g = goals[0]
    assert g.position == pytest.approx([g.position[0], 0.55, g.position[2]], abs=0.03)
    assert abs(g.position[0]) < 0.6 and abs(g.position[2]) < 0.225  # over the top, not beside it
    assert np.linalg.norm(g.forward) == pytest.approx(1.0) and g.forward[1] == 0.0
    assert [x.score for x in goals] == sorted((x.score for x in goals), reverse=True)


def test_chair_faces_away_from_backrest():
    goals = find_goals(_chair(), "sit")
    g = goals[0]
    assert g.forward @ np.array([0.0, 0.0, 1.0]) > 0.99
    assert g.yaw == pytest.approx(0.0, abs=1e-9)
    assert g.position[1] == pytest.approx(0.55, abs=0.03)
    assert abs(g.position[0]) < 0.05 and -0.15 < g.position[2] < 0.15  # over the seat, in front of the back
    # facing the backrest is never offered
    assert all(x.forward[2] > -0.5 for x in goals)


def test_a_long_narrow_step_is_sat_on_across():
    """An aerobic step 1.06 m long, 0.4 m wide, top at 0.3 m on two end risers: along its length the
    shins have nowhere to hang (the feet end in the riser), so the offered goals face across it, as the
    SAMP clips sit on such a step; the bench of 1.2 x 0.45 m is left its long-side goals."""
    from hoigen.pipeline.engine.goal import SCORE_RATIO

    step = trimesh.util.concatenate(
        [_box((0.4, 0.05, 1.06), (0.0, 0.275, 0.0))]
        + [_box((0.4, 0.25, 0.2), (0.0, 0.125, sz * 0.43)) for sz in (-1, 1)]
    )
    goals = find_goals(step, "sit")
    offered = [g for g in goals if g.score >= SCORE_RATIO * goals[0].score]
    assert offered and all(abs(g.forward[0]) > 0.99 for g in offered)  # facing +-x, across the step
    along = [g for g in goals if abs(g.forward[2]) > 0.99]
    assert all(g.score < SCORE_RATIO * goals[0].score for g in along)


def test_bed_lie_goal_along_long_axis():
    bed = _box((2.0, 0.5, 1.4), (0.0, 0.25, 0.0))
    goals = find_goals(bed, "lie")
    g = goals[0]
    assert abs(g.forward[0]) > 0.99  # along x, the long axis
    assert g.position[1] == pytest.approx(0.556, abs=0.03)
    assert abs(g.position[0]) < 0.2 and abs(g.position[2]) < 0.1


def test_bed_with_headboard_faces_the_foot_end():
    bed = trimesh.util.concatenate(
        [_box((1.4, 0.5, 2.0), (0.0, 0.25, 0.0)), _box((1.4, 1.0, 0.06), (0.0, 0.5, -1.03))]
    )  # headboard at -Z
    g = find_goals(bed, "lie")[0]
    assert g.forward[2] > 0.99
    assert g.position[2] < 0.0  # pelvis shifted toward the head


def test_pole_raises(tmp_path):
    pole = trimesh.creation.cylinder(radius=0.03, height=2.0)
    pole.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    pole.apply_translation([0.0, 1.0, 0.0])
    with pytest.raises(HoigenError, match="no surface to sit on"):
        find_goals(pole, "sit")
    with pytest.raises(HoigenError, match="no surface to lie on"):
        find_goals(pole, "lie")
    path = tmp_path / "pole.obj"
    pole.export(path)
    with pytest.raises(HoigenError, match="pole.obj: no surface to sit on"):
        find_goals(load_mesh(path), "sit", mesh_path=path)


def test_placed_object_gives_transformed_goal():
    chair = _chair()
    local = find_goals(chair, "sit")[0]
    to_world = placement_matrix(1.5, -2.0, 90.0)
    placed = chair.copy()
    placed.apply_transform(to_world)
    g = find_goals(placed, "sit", object_to_world=to_world)[0]
    expected = to_world[:3, :3] @ local.position + to_world[:3, 3]
    assert g.position == pytest.approx(expected, abs=1e-3)
    assert g.forward == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)  # +Z turned 90 degrees CCW: +X


def test_reuses_a_field():
    from hoigen.geometry.object_field import ObjectField

    chair = _chair()
    from_mesh = find_goals(chair, "sit")[0]
    from_field = find_goals(None, "sit", field=ObjectField(chair, None))[0]
    assert np.linalg.norm(from_field.position - from_mesh.position) < 0.06
    assert from_field.forward @ from_mesh.forward > 0.99


def test_rejects_bad_arguments():
    with pytest.raises(ValueError, match="action"):
        find_goals(_bench(), "stand")
    with pytest.raises(ValueError, match="max_goals"):
        find_goals(_bench(), "sit", max_goals=0)


def test_real_chair_top_goal_near_annotation(objects_dir):
    from hoigen.io.mesh import load_mesh

    rows = json.loads((objects_dir / "index.json").read_text())["objects"]
    row = next(
        (
            r
            for r in rows
            if r["category"] == "straight_chair" and r["checks_passed"] and r["metric_plausible"]
        ),
        None,
    )
    if row is None:
        pytest.skip("no straight chair in the furniture folder")
    meta = json.loads((objects_dir / row["name"] / "object.json").read_text())
    g = find_goals(load_mesh(objects_dir / row["name"] / "object.obj"), "sit")[0]
    true_pos = np.array([t["pelvis_position"] for t in meta["goals"]])
    true_fwd = np.array([t["pelvis_forward"] for t in meta["goals"]])
    near = np.linalg.norm(true_pos - g.position, axis=1) < 0.3
    assert near.any()
    assert np.max(true_fwd[near] @ g.forward) > np.cos(np.deg2rad(45))


def test_samples_sit_facing_away_from_the_backrest():
    """A chair's sideways seats (no backrest behind) are not offered; a sofa keeps its seats."""
    from hoigen.geometry import furniture
    from hoigen.geometry.object_field import ObjectField
    from hoigen.pipeline.engine.goal import geometric_goals

    chair, _ = furniture.chair()
    goals = geometric_goals(chair, ObjectField(chair, np.eye(4)), "sit")
    assert len(goals) >= 1 and all(np.allclose(g.forward, [0, 0, 1], atol=1e-6) for g in goals)
    sofa, _ = furniture.sofa()
    seats = geometric_goals(sofa, ObjectField(sofa, np.eye(4)), "sit")
    assert len({round(float(g.position[0]), 1) for g in seats}) >= 2  # several seats along the sofa
    assert all(g.forward[2] > 0.9 for g in seats)


def test_a_near_square_double_bed_is_lain_along_its_length():
    """A 1.64 x 2.2 m bed: the across lie (feet over the side) is not offered beside the lengthwise one."""
    bed = trimesh.util.concatenate(
        [_box((1.64, 0.5, 2.2), (0.0, 0.25, 0.0)), _box((1.64, 1.0, 0.06), (0.0, 0.5, -1.13))]
    )  # headboard at -Z
    goals = find_goals(bed, "lie")
    assert goals[0].forward[2] > 0.99
    best = goals[0].score
    assert all(abs(g.forward[2]) > 0.99 for g in goals if g.score >= 0.75 * best)


def test_a_square_bed_is_lain_toward_its_headboard():
    """A 1.9 x 1.95 m bed with a headboard at -Z: across it (open at both ends) a person fits as well
    as along it, but the headboard marks the length; every goal offered lies along z. Without the
    headboard the across lie is offered too."""
    mattress = _box((1.9, 0.5, 1.95), (0.0, 0.25, 0.0))
    for headboard, along_only in ((True, True), (False, False)):
        parts = [mattress] + ([_box((1.9, 1.0, 0.06), (0.0, 0.5, -1.005))] if headboard else [])
        goals = find_goals(trimesh.util.concatenate(parts), "lie")
        offered = [g for g in goals if g.score >= 0.75 * goals[0].score]
        assert all(abs(g.forward[2]) > 0.99 for g in offered) == along_only


def test_a_lying_goal_pose_across_its_root_is_turned_along_the_bed():
    """A goal pose lying across its root heading (head to the root's left), on a bed along z whose
    goal faces +z (head end at -z): the root turns so the body lies along z, head toward -z; the
    pelvis stays. A pose that does not lie flat keeps its goal."""
    from hoigen.data.skeleton import HEAD
    from hoigen.pipeline.engine.goal import ChosenGoal, align_lying

    goal = ChosenGoal(np.array([0.2, 0.55, -0.1]), np.array([0.0, 0.0, 1.0]), "geometric")
    lying, sitting = np.zeros((22, 12)), np.zeros((22, 12))
    lying[HEAD, :3] = [0.7, 0.1, 0.0]  # the head 0.7 m along the root frame's +x
    sitting[HEAD, :3] = [0.0, 0.6, 0.1]
    turned, kept = align_lying([goal, goal], np.stack([lying.ravel(), sitting.ravel()]))
    yaw = np.arctan2(turned.forward[0], turned.forward[2])
    # the root frame's +x in the world for a root facing f = (sin yaw, cos yaw): (cos yaw, -sin yaw)
    head_world = 0.7 * np.array([np.cos(yaw), -np.sin(yaw)])
    np.testing.assert_allclose(head_world, [0.0, -0.7], atol=1e-9)  # along the bed, toward -z
    np.testing.assert_array_equal(turned.position, goal.position)
    assert kept is goal


def test_a_backless_round_top_is_not_sat_on_facing_a_diagonal():
    """A pedestal table (round top 0.8 m across at 0.45 m): every heading leaves the top as soon, and
    the annotated tables never face a diagonal; the goals offered (within 0.75 of the best, as the
    chain offers them) face the four axes."""
    top = trimesh.creation.cylinder(radius=0.4, height=0.04)
    top.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    top.apply_translation([0.0, 0.43, 0.0])
    goals = find_goals(trimesh.util.concatenate([top, _box((0.08, 0.41, 0.08), (0.0, 0.205, 0.0))]), "sit")
    offered = [g for g in goals if g.score >= 0.75 * goals[0].score]
    yaws = sorted(round(float(np.degrees(np.arctan2(g.forward[0], g.forward[2])))) for g in offered)
    assert yaws == [-90, 0, 90, 180]


def test_a_chair_is_sat_back_a_bench_in_the_middle():
    """The box chair's seat is 0.45 m deep with a backrest on -Z: its pelvis goes 0.15 m in front of
    the seat's back end (people sit back in a chair), where the middle of the seat left a gap the
    lean could close only by tipping back 30 degrees; the backless bench keeps the middle."""
    g = find_goals(_chair(), "sit")[0]
    back_end = -0.205 + 0.02  # the backrest's front face
    assert g.position[2] - back_end == pytest.approx(0.15, abs=0.03)
    bench = find_goals(_bench(), "sit")[0]
    assert abs(bench.position[2]) < 0.03


def _l_sofa():
    """An L-shaped sofa facing +Z: three seats (x -1.2..0.4) before a backrest at -Z, and at the right
    end a tall corner block (x 0.4..1.2, z -0.45..0.2) with a chaise ahead of it (z 0.2..1.0). The
    floor the L wraps round is x < 0.4, z > 0.45."""
    return trimesh.util.concatenate(
        [
            _box((1.6, 0.42, 0.7), (-0.4, 0.21, 0.1)),  # the seats
            _box((1.6, 0.85, 0.2), (-0.4, 0.425, -0.35)),  # their backrest
            _box((0.8, 0.85, 0.65), (0.8, 0.425, -0.125)),  # the corner block
            _box((0.8, 0.42, 0.8), (0.8, 0.21, 0.6)),  # the chaise
        ]
    )


def test_an_l_sofa_is_not_sat_on_facing_out_of_its_chaise(monkeypatch):
    """With the corner block behind it, the chaise's end seat facing +Z has a backrest, but faces out
    of the L, away from the floor it wraps round (no SAMP L-sofa annotates such a seat); none of the
    goals offered on the chaise faces so. Without the rule it is offered."""
    import hoigen.geometry.goal_finder as gf

    def out_of_the_chaise():
        goals = find_goals(_l_sofa(), "sit")
        offered = [g for g in goals if g.score >= 0.75 * goals[0].score]
        assert any(g.position[0] < 0.4 and g.forward[2] > 0.99 for g in offered)  # the main seats
        return [g for g in offered if g.position[0] > 0.4 and g.forward[2] > 0.99]

    assert out_of_the_chaise() == []
    monkeypatch.setattr(gf, "POCKET_PENALTY", 0.0)
    assert out_of_the_chaise() != []


def _gap_backed_chair(gap: float):
    """A chair facing -Z: a seat 0.38 m deep (z -0.19..0.19, top at 0.43 m) on four legs, and a 2 cm
    back panel standing ``gap`` behind the seat's back end (a plastic or a bent-metal chair)."""
    parts = [_box((0.03, 0.40, 0.03), (sx * 0.2, 0.2, sz * 0.18)) for sx in (-1, 1) for sz in (-1, 1)]
    parts.append(_box((0.42, 0.03, 0.38), (0.0, 0.415, 0.0)))
    parts.append(_box((0.40, 0.33, 0.02), (0.0, 0.615, 0.19 + gap)))
    return trimesh.util.concatenate(parts)


@pytest.mark.parametrize("gap, with_field", [(0.06, False), (0.03, True)])
def test_a_thin_back_standing_off_the_seat_is_a_backrest(monkeypatch, gap, with_field):
    """Its back panel a few cm behind the seat's end fell between the finder's samples 0.1 m apart:
    the chair had no backrest, and sitting sideways on it scored nearly as well (an unseen straight
    chair was sat on facing 90 degrees off in 8 of 12 benchmark samples). Every goal offered faces
    away from the panel; with the old sampling some do not."""
    import hoigen.geometry.goal_finder as gf
    from hoigen.geometry.object_field import ObjectField
    from hoigen.geometry.triangle_mesh import TriangleMesh

    chair = _gap_backed_chair(gap)
    mesh = TriangleMesh(np.asarray(chair.vertices), np.asarray(chair.faces)) if with_field else chair

    def offered():
        field = ObjectField(mesh, np.eye(4)) if with_field else None
        goals = find_goals(mesh, "sit", field=field)
        return [g for g in goals if g.score >= 0.75 * goals[0].score]

    assert all(g.forward[2] < -0.99 for g in offered())
    monkeypatch.setattr(gf, "BEHIND", np.array([0.0, 0.1, 0.2, 0.3]))
    assert not all(g.forward[2] < -0.99 for g in offered())


def _two_wing_sofa():
    """An L-sofa of two backed wings: a back row facing -Z (seats x -1.5..0.8, z -0.35..0.25, backrest
    behind at +Z) and at its -X end a wing facing +X (seats x -1.5..-0.85, z -1.8..-0.35, backrest at
    -X); an arm at each free end. Their inner corner is at x -0.85, z -0.35."""
    return trimesh.util.concatenate(
        [
            _box((2.3, 0.42, 0.6), (-0.35, 0.21, -0.05)),  # the back row's seats
            _box((2.5, 0.85, 0.2), (-0.45, 0.425, 0.35)),  # their backrest
            _box((0.65, 0.42, 1.45), (-1.175, 0.21, -1.075)),  # the wing's seats
            _box((0.2, 0.85, 2.25), (-1.6, 0.425, -0.775)),  # its backrest
            _box((0.2, 0.6, 0.6), (0.9, 0.3, -0.05)),  # the back row's arm
            _box((0.65, 0.6, 0.2), (-1.175, 0.3, -1.9)),  # the wing's arm
        ]
    )


def test_an_l_sofas_inner_corner_is_not_sat_on_facing_along_a_wing(monkeypatch):
    """The wing's seat next to the corner, facing +X, has its feet in front of the back row's seats
    (within 0.24 m aside of the pelvis, where the SAMP clips' feet are): it is not offered, the wing's
    other seats and the back row's are. Without the feet's check it is offered."""
    import hoigen.geometry.goal_finder as gf

    def offered():
        goals = find_goals(_two_wing_sofa(), "sit")
        return [g for g in goals if g.score >= 0.75 * goals[0].score]

    def corner(goals):
        return [g for g in goals if g.forward[0] > 0.99 and g.position[2] > -0.35 - 0.24 - 0.1]

    goals = offered()
    assert corner(goals) == []
    assert any(g.forward[0] > 0.99 for g in goals) and any(g.forward[2] < -0.99 for g in goals)
    monkeypatch.setattr(gf, "FEET_PENALTY", 0.0)
    assert corner(offered()) != []
