"""A new user's rough edges (issue 28): each refused with a one-line error, exit code 2 and nothing
left behind, or fixed (the GIF's frame rate, Z-up meshes)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from hoigen.cli import build_parser, main
from hoigen.errors import HoigenError
from hoigen.export.files import write_npz
from hoigen.geometry import furniture
from hoigen.io.mesh import UP_AXES, write_mesh
from hoigen.viz.render import gif_delays, render_gif
from test_export import synthetic_sequence


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hoigen: error:"), err
    return err


@pytest.mark.parametrize("fps", ["0", "1000", "-3"])
def test_render_refuses_a_frame_rate_outside_1_to_30(tmp_path, capsys, fps):
    write_npz(tmp_path / "s.npz", synthetic_sequence(T=10))
    assert main(["render", str(tmp_path / "s.npz"), "--out", str(tmp_path / "x.gif"), "--fps", fps]) == 2
    assert "fps must be between 1 and 30" in _one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.npz"]


def test_an_interrupted_render_leaves_no_temporary_file(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Image.Image, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        render_gif(tmp_path / "x.gif", [synthetic_sequence(T=10)], None, fps=15, size=(80, 60))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fps", [15, 30, 7, 1])
def test_gif_delays_average_to_the_true_frame_rate(tmp_path, fps):
    delays = gif_delays(45, fps)
    assert all(d % 10 == 0 for d in delays)  # whole centiseconds, what a GIF stores
    assert all(abs(sum(delays[: i + 1]) - (i + 1) * 1000 / fps) <= 5 for i in range(45))
    path = render_gif(tmp_path / "x.gif", [synthetic_sequence(T=61)], None, fps=15, size=(80, 60))
    with Image.open(path) as im:  # 61 frames at 30 fps = 2 s -> 31 frames at 15 fps
        stored = []
        for k in range(im.n_frames):
            im.seek(k)
            stored.append(im.info["duration"])
    assert abs(sum(stored) - len(stored) * 1000 / 15) <= 5, stored  # not 60 ms frames: 11 % fast


def test_a_jobs_line_with_a_negative_hold_leaves_no_output_folder(tmp_path, capsys):
    write_mesh(furniture.chair()[0], tmp_path / "chair.obj")
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"object": "chair.obj", "hold_seconds": -5}) + "\n")
    out = tmp_path / "out"
    argv = ["generate", "--jobs", str(jobs), "--out", str(out), "--weights", str(tmp_path / "no_weights")]
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert f"{jobs}:1" in err and "hold must be 0-60 s" in err and "weights" not in err
    assert not out.exists()


def test_generate_takes_the_hold_and_the_up_axis(tmp_path, capsys):
    args = build_parser().parse_args(
        ["generate", "--object", "x.obj", "--out", "o", "--hold-seconds", "1.5", "--up-axis", "z"]
    )
    assert args.hold_seconds == 1.5 and args.up_axis == "z"
    with pytest.raises(SystemExit):
        main(["generate", "--help"])
    assert "between sitting down and getting up" in " ".join(capsys.readouterr().out.split())  # what 0 is


@pytest.mark.parametrize(
    "pose,words",
    [("0,0,0,0.001", ["absurdly small", "[0.000"]), ("0,0,0,100", ["absurdly large", "[45, 90, 45]"])],
)
def test_an_absurd_size_is_shown_with_enough_digits(tmp_path, capsys, pose, words):
    write_mesh(furniture.chair()[0], tmp_path / "chair.obj")
    argv = ["generate", "--object", str(tmp_path / "chair.obj"), "--object-pose", pose, "--out"]
    assert main([*argv, str(tmp_path / "out"), "--weights", str(tmp_path / "no_weights")]) == 2
    err = _one_line_error(capsys)
    assert all(w in err for w in words) and "[0.0, 0.0, 0.0]" not in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("piece, action", [("bed", "lie"), ("stool", "sit")])
def test_a_z_up_mesh_is_detected_and_seated_and_named_when_read_y_up(tmp_path, piece, action):
    # the mesh stands on z = 0, so +Z is its up axis (``object_up_axis``); read +Y up on purpose it lies
    # on its side, offers nothing, and the error names the up axis
    from hoigen.geometry.object_field import ObjectField
    from hoigen.pipeline.engine.goal import geometric_goals
    from hoigen.pipeline.request import build_request, placed

    z_up = getattr(furniture, piece)()[0]
    z_up.apply_transform(np.linalg.inv(UP_AXES["z"]))  # as a Z-up tool writes it: y -> z
    write_mesh(z_up, tmp_path / "z.obj")
    for up, works in ((None, True), ("y", False), ("z", True)):
        req = build_request({"object": str(tmp_path / "z.obj"), "up_axis": up, "start": "0,3,180"})
        if up is None:
            assert req.scene.detected["line"].startswith("z.obj: Z up (detected), metres (detected")
        (obj,) = req.scene.objects
        mesh = placed(obj)
        field = ObjectField(mesh, obj.placement)
        if works:
            assert geometric_goals(mesh, field, action)
            assert abs(mesh.bounds[0][1]) < 1e-6  # upright on the floor
        else:
            with pytest.raises(HoigenError, match="looks Z-up: pass --up-axis z"):
                geometric_goals(mesh, field, action)


def test_hold_seconds_is_the_time_added_between_sitting_down_and_getting_up(tiny_weights):
    """``hold_seconds`` adds exactly that many seconds between the walk's end (seated: the walk itself
    ends with sitting down and a few seated seconds) and getting up; 0 adds none: the interaction
    phase is empty and the leave starts at the walk's last frame. The walk itself is the same."""
    from hoigen.models.weights import load_weights
    from hoigen.pipeline.generate import generate
    from test_pipeline import chair_request

    w = load_weights(tiny_weights)
    # without the retime: the tiny model's flailing pelvis is slowed where the seat-height shift,
    # which reads the hold, put it, so the walks would differ by that (the hold itself never is)
    none, one = (
        generate(chair_request(hold_seconds=h, samples=1, method="no-retime"), w).sequences[0]
        for h in (0.0, 1.0)
    )
    a0, i0, l0 = (none.phases[p] for p in ("approach", "interaction", "leave"))
    assert i0 == (a0[1], a0[1]) and l0[0] == a0[1]  # nothing held: up again from the walk's last frame
    a1, i1, l1 = (one.phases[p] for p in ("approach", "interaction", "leave"))
    assert a1 == a0 and i1 == (a1[1], a1[1] + 30) and l1[0] == i1[1]  # 1 s = 30 frames, no more
    np.testing.assert_array_equal(none.root[: a0[1] + 1], one.root[: a1[1] + 1])  # the same walk
    from hoigen.pipeline.request import HOLD_HELP

    assert "0: up again at once" in HOLD_HELP and "sitting down still takes" in HOLD_HELP
