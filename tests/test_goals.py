"""GoalNet samples from furniture folders: shapes, augmentation count, goals inside the object box."""

import json

import numpy as np

from hoigen.data.goals import AUGMENT, build_goal_samples, is_heldout


def test_goal_samples_of_two_real_objects(objects_dir, tmp_path):
    rows = json.loads((objects_dir / "index.json").read_text())["objects"]
    pick = [r for r in rows if r["category"] in ("straight_chair", "sofa") and r["metric_plausible"]][:2]
    d = tmp_path / "objects"
    d.mkdir()
    for r in pick:
        (d / r["name"]).symlink_to(objects_dir / r["name"])
    (d / "index.json").write_text(json.dumps({"objects": pick}))
    a = build_goal_samples(d, tmp_path / "samples.npz", jobs=1)
    assert a["grid"].shape[1] == 2048 and a["goal"].shape[1] == 6
    assert len(a["goal"]) == (1 + AUGMENT) * sum(r["goals"] for r in pick)
    fwd = a["goal"][:, 3:]
    np.testing.assert_allclose(np.linalg.norm(fwd, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(fwd[:, 1], 0.0, atol=1e-6)
    # the pelvis goal lies within the object's box (cell centres span the box, centred at 0)
    cells = a["grid"].reshape(len(a["grid"]), 512, 4)[:, :, :3]
    half = np.abs(cells).max(1) * 8 / 7  # outermost cell centres are 7/16 of the box from its centre
    assert np.all(np.abs(a["goal"][:, [0, 2]]) <= half[:, [0, 2]] + 0.05)
    assert list(a["heldout"]) == [is_heldout(n) for n in a["object"]]
    again = build_goal_samples(d, tmp_path / "samples.npz", jobs=1)  # cached
    np.testing.assert_array_equal(again["grid"], a["grid"])
