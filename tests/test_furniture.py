"""Parametric furniture: on the floor, centred, and every pelvis goal sits above a surface of the mesh."""

from __future__ import annotations

import numpy as np
import pytest

from hoigen.geometry import furniture
from hoigen.geometry.object_field import ObjectField

BUILDERS = {
    "chair": furniture.chair,
    "stool": furniture.stool,
    "sofa": furniture.sofa,
    "bed": furniture.bed,
    "table": furniture.table,
}


def surface_below(mesh, point):
    """Height of the highest mesh surface straight below ``point`` (None if the ray misses)."""
    hits, _, _ = mesh.ray.intersects_location([point], [[0.0, -1.0, 0.0]])
    return None if len(hits) == 0 else float(hits[:, 1].max())


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_piece_stands_on_the_floor_with_plausible_goals(name):
    mesh, goals = BUILDERS[name]()
    mesh = mesh.to_trimesh()  # for its ray casts and area
    assert len(mesh.faces) > 0 and mesh.area > 0
    lo, hi = mesh.bounds
    assert lo[1] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose((lo + hi)[[0, 2]] / 2, 0.0, atol=1e-9)
    assert 0.3 < hi[1] < 1.3 and 0.3 < hi[0] - lo[0] < 3.0 and 0.3 < hi[2] - lo[2] < 2.5
    assert goals
    for goal in goals:
        assert goal["action"] in ("sit", "lie")
        pelvis, forward = np.array(goal["pelvis_position"]), np.array(goal["pelvis_forward"])
        np.testing.assert_allclose(forward, [0.0, 0.0, 1.0])  # seat front / foot end faces +Z
        seat = surface_below(mesh, pelvis)
        assert seat is not None, f"no surface below the {name} pelvis"
        assert 0.05 <= pelvis[1] - seat <= 0.2
        low, high = (0.3, 0.9) if goal["action"] == "sit" else (0.2, 0.9)
        assert low <= pelvis[1] <= high
        assert lo[2] < pelvis[2] < hi[2] and lo[0] < pelvis[0] < hi[0]


def test_goal_actions_and_counts():
    assert [g["action"] for g in furniture.bed()[1]] == ["lie"]
    assert len(furniture.sofa(seats=2)[1]) == 2
    xs = [g["pelvis_position"][0] for g in furniture.sofa(seats=3)[1]]
    np.testing.assert_allclose(xs, [-0.6, 0.0, 0.6])


def test_parameters_are_respected():
    mesh, goals = furniture.chair(seat_height=0.5, seat_depth=0.5)
    assert goals[0]["pelvis_position"][1] == pytest.approx(0.6)
    assert mesh.bounds[1, 1] == pytest.approx(0.95)
    mesh, goals = furniture.bed(length=2.2, width=1.6, height=0.55)
    np.testing.assert_allclose(mesh.extents[[0, 2]], [1.6, 2.2])
    assert goals[0]["pelvis_position"][1] == pytest.approx(0.65)
    assert furniture.table(height=0.8)[0].bounds[1, 1] == pytest.approx(0.8)
    assert furniture.stool(height=0.7)[0].bounds[1, 1] == pytest.approx(0.7)
    with pytest.raises(ValueError):
        furniture.sofa(seats=0)


def test_chair_backrest_is_behind_the_pelvis():
    mesh, goals = furniture.chair()
    mesh = mesh.to_trimesh()  # for its ray casts
    pelvis = np.array(goals[0]["pelvis_position"])
    hits, _, _ = mesh.ray.intersects_location([pelvis], [[0.0, 0.0, -1.0]])  # towards the back
    assert len(hits) > 0
    front, _, _ = mesh.ray.intersects_location([pelvis], [[0.0, 0.0, 1.0]])
    assert len(front) == 0


def test_furniture_field_has_the_pelvis_outside_and_the_seat_solid():
    mesh, goals = furniture.sofa()
    field = ObjectField(mesh)
    pelvis = np.array(goals[1]["pelvis_position"])
    assert not field.inside(pelvis[None])[0]
    assert field.distance(pelvis[None])[0] == pytest.approx(0.1, abs=0.03)
    assert field.inside((pelvis - [0.0, 0.3, 0.0])[None])[0]  # inside the seat block
