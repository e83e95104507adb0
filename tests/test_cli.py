"""The command line as a user types it: negative coordinates after a space, one-line argument errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from hoigen.cli import main
from hoigen.geometry import furniture
from hoigen.io.mesh import placement_matrix


def test_negative_coordinates_after_a_space_or_an_equals_sign(tiny_weights, tmp_path, capsys):
    obj = tmp_path / "chair.obj"
    furniture.chair()[0].export(obj)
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
