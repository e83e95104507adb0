"""Scenes: scene files (JSON and GLB), the floor map and its collision answers, reachable seats,
chained tasks in one continuous motion, and bad scene input (one line, exit 2, nothing written)."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hoigen.cli import main
from hoigen.errors import HoigenError
from hoigen.geometry import furniture
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.scene_field import FloorMap, SceneField
from hoigen.io.mesh import placement_matrix, write_mesh
from hoigen.io.scene import read_scene
from hoigen.pipeline.engine.scene import build_scene, check_point, goal_admissible
from hoigen.pipeline.request import new_request

ROOM = Path(str(files("hoigen") / "assets" / "room" / "room.json"))


@pytest.fixture(autouse=True)
def _field_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HOIGEN_CACHE", str(tmp_path / "cache"))


def write_scene(folder: Path, objects: list[dict], **extra) -> Path:
    """A JSON scene of bundled furniture: objects are {"name", "kind", "placement"}."""
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    rows = []
    for o in objects:
        mesh = folder / "meshes" / f"{o['kind']}.obj"
        if not mesh.exists():
            write_mesh(getattr(furniture, o["kind"])()[0], mesh)
        rows.append({"name": o["name"], "mesh": f"meshes/{o['kind']}.obj", "placement": o["placement"]})
    path = folder / "scene.json"
    path.write_text(json.dumps({"objects": rows, **extra}))
    return path


# ------------------------------------------------------------------------------------ scene files
def test_the_bundled_room_reads_with_its_objects_walls_and_tasks():
    sf = read_scene(ROOM)
    names = [o.name for o in sf.objects]
    assert names == ["desk", "chair", "bed", "sofa", "coffee_table", "stool"]
    assert sf.walls.shape == (4, 4) and sf.tasks == [("sit", "chair"), ("lie", "bed"), ("sit", "sofa")]
    chair = sf.objects[1]
    np.testing.assert_allclose(chair.placement, placement_matrix(1.6, -0.6, 180.0))
    assert sf.start == (2.3, 1.8, 200.0) and sf.end == (2.3, 1.8, 0.0)


def test_a_glb_scene_gives_one_object_per_mesh_node_with_its_transform(tmp_path):
    chair, table = furniture.chair()[0].to_trimesh(), furniture.table()[0].to_trimesh()
    scene = trimesh.Scene()
    t_chair, t_table = placement_matrix(1.0, 2.0, 90.0), placement_matrix(-1.5, 0.5, 0.0, 1.2)
    scene.add_geometry(chair, node_name="chair", geom_name="chair_mesh", transform=t_chair)
    scene.add_geometry(table, node_name="table", geom_name="table_mesh", transform=t_table)
    scene.add_geometry(trimesh.creation.box((4, 2, 0.1)), node_name="wall_north", geom_name="w")
    path = tmp_path / "room.glb"
    scene.export(path)
    sf = read_scene(path)
    by_name = {o.name: o for o in sf.objects}
    assert set(by_name) == {"chair", "table", "wall_north"} and by_name["wall_north"].wall
    np.testing.assert_allclose(by_name["chair"].placement, t_chair, atol=1e-6)
    placed = by_name["table"].mesh.copy().apply_transform(by_name["table"].placement)
    np.testing.assert_allclose(placed.bounds, table.copy().apply_transform(t_table).bounds, atol=1e-5)


def test_the_floor_map_blocks_exactly_the_footprint_of_a_box():
    box = trimesh.creation.box((1.0, 0.8, 0.6))
    box.apply_translation((2.0, 0.4, -1.0))  # footprint x 1.5..2.5, z -1.3..-0.7
    fm = FloorMap([ObjectField(box, np.eye(4))], lo=np.array([0.0, -3.0]), hi=np.array([4.0, 1.0]))
    solid = fm.blocked(None, 0.0)
    inside = np.array([[2.0, -1.0], [1.6, -0.8], [2.4, -1.2]])
    outside = np.array([[1.35, -1.0], [2.0, -0.55], [0.5, 0.5], [2.65, -1.0]])
    assert fm.hits(solid, inside).all() and not fm.hits(solid, outside).any()
    grown = fm.blocked(None, 0.3)  # a body of radius 0.3 m may not stand within 0.3 m of it
    assert fm.hits(grown, np.array([[1.25, -1.0], [2.0, -0.45]])).all()
    assert not fm.hits(grown, np.array([[1.1, -1.0], [2.0, -0.3]])).any()


def test_the_scene_field_is_the_union_and_its_object_grid_the_targets():
    a, b = furniture.chair()[0], furniture.table()[0].apply_transform(placement_matrix(2.0, 0.0, 0.0))
    fa, fb = ObjectField(a, np.eye(4)), ObjectField(b, placement_matrix(2.0, 0.0, 0.0))
    sf = SceneField([fa, fb], ["chair", "table"]).targeting("table")
    pts = np.array([[0.0, 0.3, 0.0], [2.0, 0.74, 0.0], [1.0, 0.5, 0.0]])
    np.testing.assert_allclose(
        sf.signed_distance(pts), np.maximum(fa.signed_distance(pts), fb.signed_distance(pts))
    )
    assert sf.inside(pts).tolist() == [fa.inside(pts)[0], fb.inside(pts)[1], False]
    np.testing.assert_array_equal(sf.grid_occupancy, fb.grid_occupancy)
    roots = np.array([[1.0, 0.0, 0.0, 1.0]])
    from hoigen.geometry.sensors import cylinder_occupancy

    np.testing.assert_allclose(
        cylinder_occupancy(sf, roots),
        np.maximum(cylinder_occupancy(fa, roots), cylinder_occupancy(fb, roots)),
    )


# ------------------------------------------------------------------------------------ reachability
def test_a_boxed_in_chair_has_no_reachable_seat_and_an_open_one_has(tmp_path):
    walls = [
        [-0.45, -0.45, 0.45, -0.45],
        [0.45, -0.45, 0.45, 0.45],
        [0.45, 0.45, -0.45, 0.45],
        [-0.45, 0.45, -0.45, -0.45],
    ]
    boxed = build_scene(
        read_scene(
            write_scene(
                tmp_path / "a", [{"name": "chair", "kind": "chair", "placement": [0, 0, 0]}], walls=walls
            )
        )
    )
    opened = build_scene(
        read_scene(write_scene(tmp_path / "b", [{"name": "chair", "kind": "chair", "placement": [0, 0, 0]}]))
    )
    from hoigen.pipeline.engine.goal import geometric_goals

    for scene, expected in ((boxed, False), (opened, True)):
        goals = geometric_goals(scene.meshes[0], scene.field.fields[0], "sit")
        ok = goal_admissible(scene, 0, np.array([0.0, 2.5]), "sit")
        assert any(ok(g) for g in goals) == expected


def test_a_seat_blocked_by_a_table_in_front_is_not_offered(tmp_path):
    # the chair faces +Z; a table 0.35 m in front of its seat leaves no room for the legs or the approach
    path = write_scene(tmp_path, [
        {"name": "chair", "kind": "chair", "placement": [0, 0, 0]},
        {"name": "table", "kind": "table", "placement": [0, 0.75, 0]},
    ])  # fmt: skip
    scene = build_scene(read_scene(path))
    from hoigen.pipeline.engine.goal import geometric_goals

    goals = geometric_goals(scene.meshes[0], scene.field.fields[0], "sit")
    front = [g for g in goals if g.forward[2] > 0.9]
    assert front and not any(goal_admissible(scene, 0, np.array([0.0, -2.5]), "sit")(g) for g in front)


def test_plans_go_around_the_objects(tmp_path):
    from hoigen.pipeline.engine.scene import BODY_RADIUS
    from hoigen.pipeline.engine.scene_paths import plan

    path = write_scene(tmp_path, [{"name": "sofa", "kind": "sofa", "placement": [0, 0, 0]}])
    scene = build_scene(read_scene(path), points=[(0, -2), (0, 2)])
    blocked = scene.floor.blocked(None, BODY_RADIUS)
    poly = plan(scene.floor, np.array([0.0, -2.0]), np.array([0.0, 2.0]), BODY_RADIUS)
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(poly[:-1], poly[1:], strict=True)])
    assert not scene.floor.hits(blocked, dense).any()
    length = np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1))
    assert 4.0 < length < 4.0 + 2 * 1.35  # around one end of the 2.1 m sofa, not far out


# ------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "mutate,words",
    [
        (lambda d: d["objects"][0].update(mesh="meshes/missing.obj"), ["missing.obj", "not found"]),
        (lambda d: d.update(colour="red"), ["unknown scene fields colour"]),
        (lambda d: d["objects"].append(dict(d["objects"][0])), ["unique", "chair"]),
        (lambda d: d.update(tasks=["dance:chair"]), ["unknown action 'dance'"]),
        (lambda d: d.update(tasks=["sit"]), ["ACTION:OBJECT"]),
        (lambda d: d["objects"][0].update(placement=[0, 0, 0, -1]), ["scale"]),
        (lambda d: d.update(objects=[]), ["non-empty"]),
    ],
)
def test_bad_scene_files_are_one_line_errors(tmp_path, mutate, words):
    path = write_scene(tmp_path, [{"name": "chair", "kind": "chair", "placement": [0, 0, 0]}])
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(HoigenError) as e:
        read_scene(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path.parent) in msg and all(w in msg for w in words), msg


def test_geometry_checks_of_a_scene(tmp_path):
    two = [
        {"name": "chair", "kind": "chair", "placement": [0, 0, 0]},
        {"name": "bed", "kind": "bed", "placement": [3, 0, 0]},
    ]
    walls = [[-2, -3, 5, -3], [5, -3, 5, 3], [5, 3, -2, 3], [-2, 3, -2, -3]]
    sf = read_scene(write_scene(tmp_path / "ok", two, walls=walls))
    scene = build_scene(sf)
    with pytest.raises(HoigenError, match="names no object of the scene .*chair, bed"):
        new_request(sf, [("sit", "desk")])
    with pytest.raises(HoigenError, match="names no object of the scene"):
        new_request(sf, [("sit", "wall_0")])
    with pytest.raises(HoigenError, match="start point .* inside or against 'bed'"):
        check_point(scene, "start", (3.0, 0.0, 0.0))
    with pytest.raises(HoigenError, match="end point .* outside the walls"):
        check_point(scene, "end", (8.0, 0.0, 0.0))
    check_point(scene, "start", (1.5, 2.0, 0.0))  # free floor inside the room
    overlapping = [
        {"name": "sofa", "kind": "sofa", "placement": [0, 0, 0]},
        {"name": "sofa2", "kind": "sofa", "placement": [0.4, 0.1, 10]},
    ]
    with pytest.raises(HoigenError, match="'sofa' and 'sofa2' overlap"):
        build_scene(read_scene(write_scene(tmp_path / "bad", overlapping)))


def test_bad_scene_requests_exit_2_with_nothing_written(tmp_path, capsys):
    path = write_scene(tmp_path, [{"name": "chair", "kind": "chair", "placement": [0, 0, 0]}])
    out = tmp_path / "out"
    base = ["generate", "--scene", str(path), "--weights", str(tmp_path / "no_weights"), "--out", str(out)]
    for extra, words in (
        (["--task", "sit:sofa"], ["names no object", "chair"]),
        ([], ["no tasks"]),
        (["--task", "sit:chair", "--start", "0,0,0"], ["start point", "'chair'"]),
        (["--task", "sit:chair", "--object", str(path)], ["object or a scene"]),
    ):
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
        assert not out.exists()


# ------------------------------------------------------------------------------------ generation
def _steps(seq):
    return np.linalg.norm(np.diff(seq.positions, axis=0), axis=2).max(1)  # (T - 1,) largest joint step


@pytest.mark.slow  # 3-7 s: runs in CI's slow set
def test_a_two_task_chain_is_one_continuous_motion_clear_of_the_other_objects(tmp_path, capsys):
    """Shipped weights, few denoising steps: sit on the chair, lie on the bed, walk to the end."""
    out = tmp_path / "out"
    argv = ["demo", "--scene", "--samples", "1", "--steps", "10", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert [t["object"] for t in summary["tasks"]] == ["chair", "bed", "sofa"]
    from hoigen.export.files import read_npz

    seq = read_npz(out / "sample_0.npz")
    phases = summary["phases"][0]
    order = [
        "approach_1",
        "interaction_1",
        "approach_2",
        "interaction_2",
        "approach_3",
        "interaction_3",
        "leave",
    ]
    assert list(phases) == order and phases["approach_1"][0] == 0 and phases["leave"][1] == seq.num_frames - 1
    for a, b in zip(order[:-1], order[1:], strict=True):
        assert phases[a][1] == phases[b][0]  # each phase starts on the frame the previous one ends
    steps = _steps(seq)
    for a, b in zip(order[:-1], order[1:], strict=True):
        join = phases[a][1]
        around = max(steps[phases[a][0] : phases[a][1]].max(), steps[phases[b][0] : phases[b][1]].max())
        assert steps[max(join - 1, 0) : join + 1].max() <= around
    assert np.linalg.norm(np.diff(seq.root[:, :2], axis=0), axis=1).max() < 0.1  # no root jump
    labels = set(np.unique(seq.labels).tolist())
    assert {3, 4} <= labels  # sitting and lying both happen
    # the walks keep clear of everything but the object left and the object approached
    scene = build_scene(read_scene(ROOM))
    from hoigen.eval.body import penetration

    near = {
        "approach_1": {"chair"},
        "approach_2": {"chair", "bed"},
        "approach_3": {"bed", "sofa"},
        "leave": {"sofa"},
    }
    for phase, skip in near.items():
        keep = [i for i, n in enumerate(scene.names) if n not in skip]
        others = SceneField([scene.field.fields[i] for i in keep], [scene.names[i] for i in keep])
        assert penetration(seq, others, frames=tuple(phases[phase])).ratio < 2.0, phase


def test_a_jobs_line_takes_a_scene_and_its_tasks(tmp_path, tiny_weights):
    from hoigen.pipeline.jobs import read_jobs, run_jobs

    scene = write_scene(tmp_path, [
        {"name": "chair", "kind": "chair", "placement": [0, 0, 0]},
        {"name": "sofa", "kind": "sofa", "placement": [3, 0, 90]},
    ])  # fmt: skip
    line = {
        "id": "room",
        "scene": scene.name,
        "tasks": ["sit:chair", "sit:sofa"],
        "start": [0, 3, 180],
        "steps": 2,
    }
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps(line) + "\n" + json.dumps({**line, "id": "bad", "tasks": ["sit:desk"]}) + "\n")
    with pytest.raises(HoigenError, match=r"jobs.jsonl:2.*names no object"):
        run_jobs(jobs, tmp_path / "out", tiny_weights, "cpu", progress=False)
    jobs.write_text(json.dumps(line) + "\n")
    assert read_jobs(jobs)[0].fields["scene"] == scene.name
    run_jobs(jobs, tmp_path / "out", tiny_weights, "cpu", progress=False)
    summary = json.loads((tmp_path / "out" / "room" / "summary.json").read_text())
    assert [t["object"] for t in summary["tasks"]] == ["chair", "sofa"]
    assert summary["request"]["scene"] == str(scene) and list(summary["phases"][0])[-1] == "interaction_2"


def test_the_plain_demo_is_still_the_bundled_chair(tmp_path, tiny_weights, capsys):
    out = tmp_path / "demo"
    assert (
        main(["demo", "--samples", "1", "--steps", "2", "--weights", str(tiny_weights), "--out", str(out)])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["request"]["scene"] is None and summary["tasks"] == [
        {"action": "sit", "object": None, "goal": summary["goal"]}
    ]
