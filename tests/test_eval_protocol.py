"""The evaluation protocol on a real clip: the gt row, report files, resuming, bad method names."""

import json

import pytest

from hoigen.errors import HoigenError
from hoigen.eval.protocol import EvalOptions, evaluate, select_clips


@pytest.fixture(scope="module")
def one_clip(samp_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("eval_clips")
    (d / "sofa020").symlink_to(samp_dir / "sofa020")
    return d


def test_gt_row_and_report_files(one_clip, tmp_path):
    rep = evaluate([one_clip], None, ["gt"], tmp_path, EvalOptions(samples=1, progress=False))
    row = rep["methods"]["gt"]
    assert row["success"] == 100.0  # the real clip reaches the sofa and leaves
    assert row["PE"] < 10.0 and row["sliding"] < 1.0  # cm, cm/frame: the data is its own yardstick
    assert 0.0 <= row["penetration"] <= 100.0
    assert row["curve_pose"] == 0.0 and row["curve_traj"] == 0.0  # the clip against itself
    assert (tmp_path / "report.md").read_text().startswith("| method |")
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["protocol"]["clips"] == ["sofa020"] and "units" in on_disk["protocol"]
    assert (tmp_path / "samples" / "gt" / "sofa020" / "done.json").exists()
    again = evaluate([one_clip], None, ["gt"], tmp_path, EvalOptions(samples=1, progress=False))  # resumed
    assert again["methods"]["gt"]["PE"] == row["PE"]


def test_bad_method_and_clip_names(one_clip, tmp_path):
    with pytest.raises(HoigenError, match="unknown methods"):
        evaluate([one_clip], None, ["mdm"], tmp_path)
    with pytest.raises(HoigenError, match="clips not found"):
        select_clips([one_clip / "sofa020"], ["table019"])
