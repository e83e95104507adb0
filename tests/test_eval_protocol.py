"""The evaluation protocol on a real clip: the gt row, report files, resuming, the FD reference (shipped
or from --train-data), bad method and clip names."""

import json
from dataclasses import replace

import numpy as np
import pytest

from hoigen.data.build import DEFAULT_HOLDOUT
from hoigen.data.clips import find_clips
from hoigen.errors import HoigenError
from hoigen.eval.protocol import EvalOptions, evaluate, fd_reference, run_methods, select_clips
from hoigen.eval.reference import read_reference

GT_ONCE = EvalOptions(samples=1, progress=False)


@pytest.fixture(scope="module")
def one_clip(samp_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("eval_clips")
    (d / "sofa020").symlink_to(samp_dir / "sofa020")  # a held-out clip
    return d


@pytest.fixture(scope="module")
def gt_report(one_clip, tmp_path_factory):
    """The gt row on sofa020 without --train-data, and its report folder."""
    out = tmp_path_factory.mktemp("gt_report")
    return evaluate([one_clip], None, ["gt"], out, GT_ONCE), out


def test_gt_row_and_report_files(one_clip, gt_report):
    rep, out = gt_report
    row = rep["methods"]["gt"]
    assert row["success"] == 100.0  # the real clip reaches the sofa and leaves
    assert row["PE"] < 10.0 and row["sliding"] < 1.0  # cm, cm/frame: the data is its own yardstick
    assert 0.0 <= row["penetration"] <= 100.0
    assert row["curve_pose"] == 0.0 and row["curve_traj"] == 0.0  # the clip against itself
    assert (out / "report.md").read_text().startswith("| method |")
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["protocol"]["clips"] == ["sofa020"] and "units" in on_disk["protocol"]
    assert (out / "samples" / "gt" / "sofa020" / "done.json").exists()
    again = run_methods([one_clip / "sofa020"], None, ["gt"], out, GT_ONCE).metrics["gt"]["sofa020"]
    for key, values in rep["per_clip"]["gt"]["sofa020"].items():  # resumed from disk (fp32 samples)
        assert again[key] == pytest.approx(values, abs=1e-3)


def test_fd_without_train_data_comes_from_the_shipped_reference(gt_report):
    rep, _ = gt_report
    row = rep["methods"]["gt"]
    assert np.isfinite(row["FD"]) and row["FD"] > 0.0 and row["FD_1"] == row["FD"]  # one sample per clip
    assert {"all/approach", "all/interaction", "all/leave", "pose/average"} <= set(row["FD_detail"])
    assert rep["protocol"]["fd_reference"].startswith("shipped fd_reference.npz")


def test_train_data_takes_precedence_and_excludes_the_evaluated_clip(samp_dir, tmp_path):
    train = tmp_path / "train"
    train.mkdir()
    for name in ("sofa020", "sofa"):  # sofa020 is evaluated: never its own reference
        (train / name).symlink_to(samp_dir / name)
    ref = fd_reference({"sofa020"}, tmp_path / "out", replace(GT_ONCE, train_data=(train,)))
    assert ref.clips == ("sofa",) and ref.source == "--train-data (1 clips)"
    assert (tmp_path / "out" / "fd_reference.npz").exists()  # cached in the report folder
    shipped = fd_reference({"sofa020"}, tmp_path / "out", GT_ONCE)
    assert "sofa" in shipped.clips and shipped.source.startswith("shipped")
    assert not np.allclose(ref.stats["approach"][0], shipped.stats["approach"][0])


def test_the_shipped_reference_is_the_training_split(samp_dir):
    clips = set(read_reference().clips)
    assert clips == {f.name for f in find_clips([samp_dir])} - set(DEFAULT_HOLDOUT)


def test_a_training_clip_is_never_measured_against_the_shipped_reference(samp_dir, tmp_path):
    d = tmp_path / "clips"
    d.mkdir()
    (d / "sofa").symlink_to(samp_dir / "sofa")  # a training clip
    with pytest.raises(HoigenError, match="holds the evaluated clips sofa .*--train-data") as e:
        evaluate([d], None, ["gt"], tmp_path / "out", GT_ONCE)
    assert "\n" not in str(e.value) and not (tmp_path / "out" / "samples").exists()  # before any run


def test_bad_method_and_clip_names(one_clip, tmp_path):
    with pytest.raises(HoigenError, match="unknown methods"):
        evaluate([one_clip], None, ["mdm"], tmp_path)
    with pytest.raises(HoigenError, match="clips not found"):
        select_clips([one_clip / "sofa020"], ["table019"])
