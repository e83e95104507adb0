"""The command line as a user types it: negative coordinates after a space, one-line argument errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from hoigen.cli import main
from hoigen.geometry import furniture
from hoigen.io.mesh import placement_matrix, write_mesh


def test_negative_coordinates_after_a_space_or_an_equals_sign(tiny_weights, tmp_path, capsys):
    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    out = tmp_path / "out"
    argv = ["generate", "--object", str(obj), "--weights", str(tiny_weights), "--samples", "1"]
    argv += ["--start", "-3,2,90", "--end=-2.5,-2.5,-90", "--object-pose", "-.5,-0.5,-30", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["start"] == [-3.0, 2.0, 90.0] and summary["end"] == [-2.5, -2.5, -90.0]
    placed = trimesh.load(out / "object.obj", force="mesh", process=False)
    expected = furniture.chair()[0].apply_transform(placement_matrix(-0.5, -0.5, -30.0))
    np.testing.assert_allclose(placed.bounds, expected.bounds, atol=1e-5)
    capsys.readouterr()
    goal = ["--goal", "-0.5,0.45,-1e-1,-90", "--start", "-3,2,90", "--end", "none"]
    assert main([*argv[:-1], str(tmp_path / "goal"), *goal]) == 0, capsys.readouterr().err
    g = json.loads((tmp_path / "goal" / "summary.json").read_text())["goal"][0]
    assert g["source"] == "given" and g["position"] == pytest.approx([-0.5, 0.45, -0.1], abs=1e-4)


@pytest.mark.parametrize(
    "argv,words",
    [
        (["generate", "--object", "x.obj", "--out", "OUT", "--action", "dance"], ["--action", "'dance'"]),
        (["generate", "--object", "x.obj"], ["required", "--out"]),
        (["generate", "--object", "x.obj", "--out", "OUT", "--colour", "red"], ["unrecognized", "--colour"]),
        (["generate", "--object", "x.obj", "--out", "OUT", "--start"], ["--start", "expected one argument"]),
        (["generate", "--object", "x.obj", "--out", "OUT", "--samples", "two"], ["--samples", "'two'"]),
        (["train", "dance", "--data", "d", "--out", "OUT"], ["stage", "'dance'", "hoigen train --help"]),
        ([], ["required", "command"]),
        (["fly"], ["'fly'"]),
    ],
)
def test_argument_errors_are_one_line(argv, words, tmp_path, capsys):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("hoigen: error: ") and cap.err.count("\n") == 1, cap.err
    assert all(w in cap.err for w in words), cap.err
    assert not (tmp_path / "out").exists()


def test_help_still_shows_the_usage(capsys):
    with pytest.raises(SystemExit) as e:
        main(["generate", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hoigen generate") and "--object-pose" in out and "--action {sit,lie}" in out


@pytest.mark.parametrize(
    "extra,words",
    [
        (["--samples", "-3"], ["samples must be a whole number >= 1"]),
        (["--steps", "0"], ["steps must be a whole number in [1, 1000]"]),
        (["--object-pose", "0,0,0,100"], ["absurdly large"]),
        (["--start", "0,0,0"], ["start point", "inside or against the object"]),
        (["--start", "85,0,0"], ["85.0 m from the object", "longest walk"]),
        (["--end", "0,-40,0"], ["end point", "40.0 m from the object"]),
        (["--precision", "fp16"], ["invalid choice"]),
        (["--milestone-guidance", "-1"], ["milestone guidance must be in [0, 10]"]),
    ],
)
def test_bad_requests_are_refused_before_the_weights_load(tmp_path, capsys, extra, words):
    """The weights folder does not exist: a request refused for its own fault never gets to it."""
    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    argv = ["generate", "--object", str(obj), "--weights", str(tmp_path / "no_weights"), "--out"]
    assert main([*argv, str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert "weights" not in err and not (tmp_path / "out").exists()


def test_a_foreign_out_folder_is_refused_before_generating(tmp_path, capsys):
    obj = tmp_path / "chair.obj"
    write_mesh(furniture.chair()[0], obj)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    argv = ["generate", "--object", str(obj), "--weights", str(tmp_path / "no_weights"), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "thesis.tex" in err and "weights" not in err and (out / "thesis.tex").read_text() == "mine"


def test_the_furniture_benchmark_refuses_an_unknown_chain_before_the_weights_load(tmp_path, capsys):
    argv = ["evaluate", "--furniture", str(tmp_path), "--method", "gt", "--weights", str(tmp_path / "w"),
            "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--method with --furniture" in err and "no-back-support" in err, err
    assert not (tmp_path / "out").exists()
