"""The evaluation protocol on a real clip: the gt row, report files, resuming, the FD reference (shipped
or from --train-data), bad method and clip names."""

import json
from dataclasses import replace

import numpy as np
import pytest

from hoigen.data.build import DEFAULT_HOLDOUT
from hoigen.data.clips import find_clips
from hoigen.errors import HoigenError
from hoigen.eval import protocol
from hoigen.eval.fd import FD_KEYS
from hoigen.eval.protocol import EvalOptions, evaluate, fd_reference, select_clips
from hoigen.eval.reference import read_reference

GT_ONCE = EvalOptions(samples=1, progress=False)


@pytest.fixture(scope="module")
def one_clip(samp_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("eval_clips")
    (d / "sofa020").symlink_to(samp_dir / "sofa020")  # a held-out clip
    return d


@pytest.mark.slow  # 3-6 s: runs in CI's slow set
def test_gt_row_and_report_files(one_clip, tmp_path, monkeypatch):
    """The report's plumbing, FD stubbed: the real FD takes a minute of 1807-d eigendecompositions (below)."""
    calls = []

    def quick_fd(seqs, stats, method):
        calls.append((len(seqs), set(stats), method))
        return {"all/average": 12.5, "all/approach": 10.0, "frames/overall": 900.0}

    monkeypatch.setattr(protocol, "fd_report", quick_fd)
    rep = evaluate([one_clip], None, ["gt"], tmp_path, GT_ONCE)
    row = rep["methods"]["gt"]
    assert row["success"] == 100.0  # the real clip reaches the sofa and leaves
    assert row["PE"] < 10.0 and row["sliding"] < 1.0  # cm, cm/frame: the data is its own yardstick
    assert 0.0 <= row["penetration"] <= 100.0
    assert row["curve_pose"] == 0.0 and row["curve_traj"] == 0.0  # the clip against itself
    # one sequence per clip: FD_1 is FD, computed once, against every key of the shipped reference
    assert calls == [(1, set(FD_KEYS), "eigh")] and row["FD"] == row["FD_1"] == 12.5
    assert row["FD_detail"] == {"all/average": 12.5, "all/approach": 10.0, "frames/overall": 900.0}
    md = (tmp_path / "report.md").read_text()
    assert md.startswith("| method |") and "| gt | 12.50 | 12.50 |" in md
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["protocol"]["clips"] == ["sofa020"] and "units" in on_disk["protocol"]
    assert on_disk["protocol"]["fd_reference"] == "shipped fd_reference.npz (59 training clips)"
    assert (tmp_path / "samples" / "gt" / "sofa020" / "done.json").exists()
    again = evaluate([one_clip], None, ["gt"], tmp_path, GT_ONCE)  # resumed from disk
    assert again["methods"]["gt"]["PE"] == row["PE"]


@pytest.mark.slow
def test_evaluate_without_train_data_reports_an_fd(one_clip, tmp_path):
    rep = evaluate([one_clip], None, ["gt"], tmp_path, GT_ONCE)
    row = rep["methods"]["gt"]
    assert np.isfinite(row["FD"]) and row["FD"] > 0.0 and row["FD_1"] == row["FD"]  # one sample per clip
    assert row["FD"] == row["FD_detail"]["all/average"]
    phases = {f"{part}/{k}" for part in ("all", "pose", "traj") for k in ("approach", "interaction", "leave")}
    assert phases <= set(row["FD_detail"])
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
