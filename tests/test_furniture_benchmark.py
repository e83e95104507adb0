"""The unseen-furniture benchmark end to end on a bundled chair (tiny weights): its runs, rows,
real ranges, table and contact sheets."""

import json

import numpy as np
import pytest

from hoigen.diffusion import SamplingOptions
from hoigen.eval import furniture as B
from hoigen.geometry.furniture import chair
from hoigen.io.mesh import write_mesh


def chair_folder(tmp_path):
    """A furniture folder as ``../shared/data/objects`` has them: object.obj and object.json."""
    mesh, goals = chair()
    folder = tmp_path / "straight_chair_test"
    folder.mkdir()
    write_mesh(mesh, folder / "object.obj")
    (folder / "object.json").write_text(json.dumps({"category": "straight_chair", "goals": goals}))
    return folder


def test_runs_go_round_the_object_from_three_bearings(tmp_path):
    piece = B.load_piece(chair_folder(tmp_path))
    runs = B.runs_of(piece, seed=5, first=2, distances=(1.5,))
    assert [r.bearing for r in runs] == ["front", "side", "behind"] and [r.seed for r in runs] == [7, 8, 9]
    centre = np.asarray(piece.mesh.bounds).mean(0)[[0, 2]]
    starts = np.array([r.start[:2] for r in runs])
    d = np.linalg.norm(starts - centre, axis=1)
    np.testing.assert_allclose(d, d[0])  # the same distance from the object each time
    fwd = piece.goals.forward[0, [0, 2]]
    assert (starts[0] - centre) @ fwd > 0 > (starts[2] - centre) @ fwd  # in front, then behind
    assert runs[0].end[:2] == runs[1].start[:2]  # a run ends where the next bearing starts


def test_a_symmetric_bench_gains_the_unmarked_sides_goal_and_a_chair_none():
    from hoigen.geometry.furniture import table

    bench, _ = table(height=0.45, width=1.0, depth=0.4)  # the same front and back
    marked = np.array([[0.0, 0.5, 0.0]] * 3), np.array([[0.0, 0, -1], [1, 0, 0], [-1, 0, 0]], float)
    pos, fwd = B.mirror_closed(bench, *marked)
    assert sorted(B.mirror_planes(bench)) == [0, 2]
    np.testing.assert_allclose(fwd[:3], marked[1])  # the annotated goals first, as they were
    assert len(fwd) == 4 and np.allclose(fwd[3], [0, 0, 1]) and np.allclose(pos[3], pos[0])
    seat, goals = chair()  # its back stands behind the seat: front and back are no mirror images
    f = np.array([g["pelvis_forward"] for g in goals], float)
    p = np.array([g["pelvis_position"] for g in goals], float)
    assert B.mirror_planes(seat) == [0] and len(B.mirror_closed(seat, p, f)[0]) == len(p)


@pytest.mark.slow  # three generations and three contact sheets: about 5 s
def test_a_benchmark_of_one_object_writes_its_rows_table_and_sheets(tiny_weights, tmp_path):
    from hoigen.models.weights import load_weights

    piece = B.load_piece(chair_folder(tmp_path))
    sheets = tmp_path / "sheets"
    rows = B.run_benchmark(
        [piece], load_weights(tiny_weights), 1, SamplingOptions(steps=1, seed=0), distances=(1.5,),
        progress=False, sheets=sheets,
    )  # fmt: skip
    assert len(rows) == 3 and {r["bearing"] for r in rows} == {"front", "side", "behind"}
    assert all(r["max_step_m"] > 0 and set(B._measures_of("sit")) <= set(r) for r in rows)
    assert sorted(p.name for p in sheets.iterdir()) == [
        f"straight_chair_test_{b}_1.5.png" for b in ("behind", "front", "side")
    ]
    # the real clips stand in here as the rows themselves: every measure then passes
    real = [{**r, "category": "chair_mo"} for r in rows]
    ranges = B.real_ranges(real)
    report = {"aggregate": B.aggregate(rows, ranges, real)}
    chairs = report["aggregate"]["categories"]["straight_chair"]
    assert chairs["samples"] == 3 and chairs["reached_pct"] == 100.0 * np.mean([r["reached"] for r in rows])
    if all(r["reached"] for r in rows):  # the tiny model may never sit; then the hold measures are NaN
        assert chairs["all_pass_pct"] == 100.0
    assert "| straight_chair | 3 |" in B.markdown(report, "# test")
