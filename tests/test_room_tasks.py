"""Tasks in a room mesh: sit, sit:N, lie@X,Z resolved to found affordances, the scene cut from the
room (the task's piece the target, the rest one obstacle), and bad room requests (one line, exit 2,
nothing written)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoigen.cli import main
from hoigen.errors import HoigenError
from hoigen.geometry import furniture
from hoigen.geometry.triangle_mesh import box, concatenate, obj_text
from hoigen.io.mesh import placement_matrix
from hoigen.pipeline.request import build_request
from hoigen.pipeline.room import ROOM_OBSTACLE, RoomTask, parse_room_task

CHAIR_AT, BED_AT = (1.2, -1.0, -90.0), (-1.3, 0.2, 0.0)  # x, z, yaw: the chair faces -x, the bed +z


def _placed(mesh, x, z, yaw):
    return mesh.copy().apply_transform(placement_matrix(x, z, yaw))


def _walls(w: float = 5.0, d: float = 4.0, h: float = 2.5, t: float = 0.1) -> list:
    floor = box((w + 2 * t, 0.1, d + 2 * t), (0.0, -0.05, 0.0))
    long_ = [box((w + 2 * t, h, t), (0.0, h / 2, s * (d + t) / 2)) for s in (-1, 1)]
    short = [box((t, h, d), (s * (w + t) / 2, h / 2, 0.0)) for s in (-1, 1)]
    return [floor, *long_, *short]


def _write(tmp_path, parts, name="room.obj"):
    m = concatenate(parts)
    path = tmp_path / name
    path.write_text(obj_text(m.vertices, m.faces))
    return path


def room_parts() -> list:
    """A 5 x 4 m room: floor, walls, a chair with a backrest and a bed."""
    chair, _ = furniture.chair()
    bed, _ = furniture.bed()
    return _walls() + [_placed(chair, *CHAIR_AT), _placed(bed, *BED_AT)]


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """The room merged into one OBJ."""
    return _write(tmp_path_factory.mktemp("room"), room_parts())


@pytest.mark.parametrize(
    "text,task",
    [
        ("sit", RoomTask("sit")),
        ("lie:2", RoomTask("lie", number=2)),
        ("sit@1.5,-0.25", RoomTask("sit", near=(1.5, -0.25))),
    ],
)
def test_room_task_forms(text, task):
    assert parse_room_task(text) == task and str(task) == text


@pytest.mark.parametrize("text", ["stand", "sit:", "sit:x", "lie@1", "sit@a,b", "sit:3:4", 3, None])
def test_a_bad_room_task_is_one_line(text):
    with pytest.raises(HoigenError, match="a room task is sit, lie, sit:N"):
        parse_room_task(text)


@pytest.fixture(scope="module")
def sit(room):
    return build_request({"room": str(room), "tasks": ["sit"], "samples": 1})


@pytest.fixture(scope="module")
def plan(room):
    """The room read and its affordances found once, for the tests of task resolution."""
    from hoigen.pipeline.room import read_plan

    return read_plan(room, ["sit"])


def test_sit_takes_the_chair_and_the_rest_of_the_room_is_one_obstacle(sit):
    req = sit
    names = [o.name for o in req.scene.objects]
    assert names[-1] == ROOM_OBSTACLE and req.scene.objects[-1].wall and len(names) == 2
    ((action, target),) = req.tasks
    assert action == "sit" and target == names[0]
    x, y, z, yaw = req.task_goals[0]
    # the chair's seat: its pelvis over the seat, facing the way the chair faces (-x)
    assert np.hypot(x - CHAIR_AT[0], z - CHAIR_AT[1]) < 0.15 and 0.5 < y < 0.6
    assert abs((yaw - CHAIR_AT[2] + 180.0) % 360.0 - 180.0) < 10.0
    # the target piece is in its own axes, its mesh the chair's triangles alone
    piece = req.scene.objects[0]
    world = piece.mesh.copy().apply_transform(piece.placement)
    assert np.abs(np.asarray(world.bounds)[:, [0, 2]].mean(0) - CHAIR_AT[:2]).max() < 0.1
    # the default start is on the free floor, facing the seat
    sx, sz, syaw = req.start
    assert 2.0 < np.hypot(sx - x, sz - z) < 4.0 and -2.5 < sx < 2.5 and -2.0 < sz < 2.0
    record = json.loads(json.dumps(req.scene.detected))  # plain JSON values, as summary.json takes them
    assert record["tasks"][0]["number"] >= 1 and "Y up (detected), metres (detected)" in record["line"]


def test_lie_near_a_point_takes_the_bed_along_its_length(room):
    req = build_request({"room": str(room), "tasks": ["lie@-1.3,0.2", "sit@1.2,-1"], "start": "0,1.5,180"})
    (lx, _, lz, lyaw), (sx, _, sz, _) = req.task_goals
    assert np.hypot(lx - BED_AT[0], lz - BED_AT[1]) < 0.4
    assert abs(np.sin(np.radians(lyaw))) < 0.2  # along the bed's length (z), whichever end is the head
    assert np.hypot(sx - CHAIR_AT[0], sz - CHAIR_AT[1]) < 0.15
    assert [a for a, _ in req.tasks] == ["lie", "sit"] and len(req.scene.objects) == 3


def test_the_numbered_affordance_is_taken(plan):
    from hoigen.pipeline.room import plan_room

    first = plan.chosen[0]
    again = plan_room(plan.room, [f"sit:{first.number}"], found=plan.found).chosen[0]
    assert again is first


@pytest.mark.parametrize(
    "tasks,words",
    [
        (["sit:99"], ["sit:99", "affordances", "hoigen room show"]),
        (["stand"], ["a room task is"]),
        ([], ["needs a task"]),
    ],
)
def test_bad_room_tasks(plan, tasks, words):
    from hoigen.pipeline.room import plan_room

    with pytest.raises(HoigenError) as e:
        plan_room(plan.room, tasks, found=plan.found)
    assert len(str(e.value).splitlines()) == 1 and all(w in str(e.value) for w in words), str(e.value)


def test_a_task_on_an_affordance_of_the_other_action(plan):
    from hoigen.pipeline.room import plan_room

    bed = plan_room(plan.room, ["lie"], found=plan.found).chosen[0].number
    with pytest.raises(HoigenError, match=f"affordance {bed} is for lie, not sit"):
        plan_room(plan.room, [f"sit:{bed}"], found=plan.found)


@pytest.mark.slow  # 1 s: five runs of the CLI (the fast set is kept under a minute)
def test_bad_room_requests_exit_2_with_nothing_written(room, tmp_path, capsys):
    empty = _write(tmp_path, _walls() + [box((1.2, 0.05, 0.8), (0.0, 1.5, 0.0))], "no_seat.obj")  # a shelf
    out = tmp_path / "out"
    base = ["generate", "--weights", str(tmp_path / "no_weights"), "--out", str(out)]
    for extra, words in (
        (["--room", str(empty), "--task", "sit"], ["no_seat.obj", "no reachable seat"]),
        (["--room", str(room), "--task", "sit", "--start", "1.2,-1.0,0"], ["start point"]),
        (["--room", str(room), "--task", "sit", "--object", str(room)], ["room or the object"]),
        (["--room", str(tmp_path / "missing.ply"), "--task", "sit"], ["missing.ply"]),
    ):
        assert main(base + extra) == 2, extra
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
        assert not out.exists()


@pytest.mark.slow  # 5-10 s with the tiny weights: CI's slow set
def test_generate_in_a_room_records_what_was_detected(room, tiny_weights, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["generate", "--room", str(room), "--task", "sit", "--end", "0,1.5,0", "--samples", "1",
            "--steps", "2", "--weights", str(tiny_weights), "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "room.obj: Y up (detected), metres (detected), floor at 0.0 m (detected)" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["detected"]["detected"]["up_axis"] == "y" and s["detected"]["tasks"][0]["action"] == "sit"
    assert s["tasks"][0]["goal"][0]["source"] == "given"
    assert s["request"]["task_goals"][0][:3] == pytest.approx(s["detected"]["tasks"][0]["position"], abs=1e-3)


@pytest.mark.parametrize("factor,units,source", [(100.0, "cm", "detected"), (1000.0, "mm", "detected")])
def test_an_object_in_centimetres_or_millimetres_just_works(tmp_path, factor, units, source):
    chair, _ = furniture.chair()
    path = tmp_path / "chair.obj"
    path.write_text(obj_text(chair.vertices * factor, chair.faces))
    req = build_request({"object": str(path), "samples": 1})
    np.testing.assert_allclose(req.scene.objects[0].mesh.vertices, chair.vertices, atol=1e-9)
    d = req.scene.detected
    assert (d["units"], d["units_source"]) == (units, source) and d["line"].startswith("chair.obj: ")
    given = build_request({"object": str(path), "units": units, "samples": 1}).scene.detected
    assert given["units_source"] == "given"
    # in metres nothing is scaled nor said
    path.write_text(obj_text(chair.vertices, chair.faces))
    assert build_request({"object": str(path), "samples": 1}).scene.detected is None


def test_jobs_lines_take_a_room(room, tmp_path):
    from hoigen.pipeline.jobs import parse_job

    job = parse_job(json.dumps({"room": str(room), "tasks": ["sit:2", "lie@-1.3,0.2"]}), 1, tmp_path, "j:1")
    req = build_request(job.fields, job.where, base=tmp_path)
    assert [a for a, _ in req.tasks] == ["sit", "lie"] and req.scene.detected["tasks"][0]["number"] == 2
    for line, words in (
        ({"room": str(room)}, "a room job needs tasks"),
        ({"room": str(room), "tasks": ["sit:x"]}, "a room task is"),
        ({"room": str(room), "object": str(room), "tasks": ["sit"]}, "not object and room"),
    ):
        with pytest.raises(HoigenError, match=words):
            parse_job(json.dumps(line), 1, tmp_path, "j:1")


def test_the_nearest_seat_is_the_nearest_to_walk_to_not_through_a_wall(tmp_path):
    """A partition across the room at z = 0, open only at its +x end (x 1.5 to 2.5). From the start
    (-1.5, -0.6), the chair just behind the partition (-1.5, 0.9, facing +z, away from it) is the
    nearest in a straight line but a long walk round the partition's end; the chair in the start's own
    half (1.0, -1.4) is the one to walk to."""
    from hoigen.io.room import read_room
    from hoigen.pipeline.room import plan_room

    chair, _ = furniture.chair()
    behind = _placed(chair, -1.5, 0.9, 0.0)  # faces +z, away from the partition
    near = _placed(chair, 1.0, -1.4, 0.0)  # faces +z, into the start's half
    partition = box((4.0, 2.5, 0.1), (-0.5, 1.25, 0.0))  # x from -2.5 to 1.5: the gap is x 1.5 to 2.5
    path = _write(tmp_path, [*_walls(), partition, behind, near])
    room = read_room(path)
    # seats do not tell this bare room's up axis (a wall and the partition are as level as its floor
    # read Z up); its 2.5 m height does, against 4.2 m read Z up
    assert room.frame.up_axis == "y"
    found_plan = plan_room(room, ["sit"], start=(-1.5, -0.6, 0.0))
    (a,) = found_plan.chosen
    assert abs(a.position[0] - 1.0) < 0.5 and a.position[2] < 0.0, a.position  # the chair on the start's side
    # straight-line nearest would have been the other chair
    straight = min(
        found_plan.found.of("sit"), key=lambda b: np.hypot(b.position[0] + 1.5, b.position[2] + 0.6)
    )
    assert straight.position[2] > 0.0
