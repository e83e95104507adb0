"""Seats and beds found in a whole room from its geometry alone: a box room with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from hoigen.errors import HoigenError
from hoigen.geometry.affordances import find_affordances

trimesh = pytest.importorskip("trimesh")

CHAIR_AT, CHAIR_YAW = (-0.9, 0.4), 30.0  # the free chair: x, z (m), yaw (degrees)
BED_CENTRE = (1.1, -0.5)  # 1.4 x 2.0 m, top at 0.45 m, headboard at its -Z end
TABLE_AT = (0.3, 1.1)  # 1.2 x 0.8 m, top at 0.75 m, a chair pushed under its +Z side
SHELF_HEIGHT = 1.5


def box(size, centre) -> trimesh.Trimesh:
    b = trimesh.creation.box(extents=np.asarray(size, float))
    b.apply_translation(np.asarray(centre, float))
    return b


def box_chair(x: float = 0.0, z: float = 0.0, yaw_deg: float = 0.0) -> trimesh.Trimesh:
    """Seat 0.45 x 0.45 m with its top at 0.45 m on four legs, backrest on its -Z side (front +Z)."""
    parts = [box((0.04, 0.41, 0.04), (sx * 0.205, 0.205, sz * 0.205)) for sx in (-1, 1) for sz in (-1, 1)]
    parts += [box((0.45, 0.04, 0.45), (0.0, 0.43, 0.0)), box((0.45, 0.5, 0.04), (0.0, 0.7, -0.205))]
    m = trimesh.transformations.rotation_matrix(np.deg2rad(yaw_deg), [0, 1, 0])
    m[0, 3], m[2, 3] = x, z
    return trimesh.util.concatenate(parts).apply_transform(m)


def box_room(walls: bool = True) -> tuple[trimesh.Trimesh, dict]:
    """A 4.4 x 3.6 m room (floor slab, 2.5 m walls) with a chair, a bed, a table with a chair pushed
    under it and a shelf at 1.5 m, merged into one mesh; the face ranges of its parts."""
    w, d = 4.4, 3.6
    named = {"floor": [box((w + 0.2, 0.1, d + 0.2), (0, -0.05, 0))]}
    if walls:
        named["walls"] = [box((w + 0.2, 2.5, 0.1), (0, 1.25, s * (d + 0.1) / 2)) for s in (-1, 1)]
        named["walls"] += [box((0.1, 2.5, d), (s * (w + 0.1) / 2, 1.25, 0)) for s in (-1, 1)]
    named["chair"] = [box_chair(*CHAIR_AT, CHAIR_YAW)]
    bx, bz = BED_CENTRE
    named["bed"] = [box((1.4, 0.45, 2.0), (bx, 0.225, bz)), box((1.4, 1.0, 0.06), (bx, 0.5, bz - 1.03))]
    tx, tz = TABLE_AT
    named["table"] = [box((1.2, 0.04, 0.8), (tx, 0.73, tz))]
    corners = [(tx + sx * 0.55, tz + sz * 0.35) for sx in (-1, 1) for sz in (-1, 1)]
    named["table"] += [box((0.05, 0.71, 0.05), (x, 0.355, z)) for x, z in corners]
    named["pushed_chair"] = [box_chair(tx, tz + 0.25, 180.0)]
    named["shelf"] = [box((0.9, 0.03, 0.3), (-1.2, SHELF_HEIGHT, -d / 2 + 0.15))]
    meshes, ranges, start = [], {}, 0
    for name, parts in named.items():
        m = trimesh.util.concatenate(parts)
        ranges[name] = (start, start + len(m.faces))
        start += len(m.faces)
        meshes.append(m)
    return trimesh.util.concatenate(meshes), ranges


@pytest.fixture(scope="module")
def room():
    mesh, ranges = box_room()
    return mesh, ranges, find_affordances(mesh.vertices, mesh.faces)


def _above_floor(mesh, lo: int, hi: int) -> np.ndarray:
    """The faces lo..hi - 1 reaching more than 2 cm above the floor."""
    return np.arange(lo, hi)[mesh.vertices[mesh.faces[lo:hi]][:, :, 1].max(axis=1) > 0.02]


def _yaw_deg(a) -> float:
    return float(np.degrees(a.yaw))


def test_chair_seat_known_answer(room):
    """The free chair: pelvis 0.1 m over its 0.45 m seat, sat back (a single seat with a backrest),
    ``DEEP_BACK`` in front of the backrest's face 0.185 m behind the seat's centre, facing its front
    at 30 degrees, with a backrest."""
    from hoigen.geometry.goal_finder import DEEP_BACK

    mesh, ranges, found = room
    yaw = np.deg2rad(CHAIR_YAW)
    ahead = DEEP_BACK - 0.185  # m along the chair's front from the seat's centre
    expected = np.array([CHAIR_AT[0] + ahead * np.sin(yaw), 0.55, CHAIR_AT[1] + ahead * np.cos(yaw)])
    best = next(a for a in found.of("sit") if np.linalg.norm(a.position - expected) < 0.1)  # its best
    assert best.position == pytest.approx(expected, abs=0.03)
    assert _yaw_deg(best) == pytest.approx(CHAIR_YAW, abs=2.0)
    assert best.backrest
    # its piece is the chair: the interaction target's faces, the rest of the room the obstacles (but
    # the legs' bottom caps, which lie in the floor)
    assert set(_above_floor(mesh, *ranges["chair"])) == set(found.faces_of(best).tolist())


def test_bed_lie_known_answer(room):
    """The bed: pelvis 0.056 m over its 0.45 m top, 0.1 m from its centre toward the headboard, lying
    along its length (forward +Z, from the headboard toward the feet)."""
    mesh, ranges, found = room
    lies = found.of("lie")
    assert lies
    a = lies[0]
    assert a.position == pytest.approx([BED_CENTRE[0], 0.506, BED_CENTRE[1] - 0.1], abs=0.03)
    assert a.forward == pytest.approx([0.0, 0.0, 1.0], abs=np.sin(np.deg2rad(2.0)))
    assert set(_above_floor(mesh, *ranges["bed"])) == set(found.faces_of(a).tolist())


def test_no_seat_under_a_table_on_a_shelf_or_on_a_table_top(room):
    _, _, found = room
    tx, tz = TABLE_AT
    for a in found.items:
        x, y, z = a.position
        under = abs(x - tx) <= 0.65 and abs(z - tz) <= 0.45 and y < 0.75
        assert not under, f"affordance {a.number} under the table at {a.position}"
        assert y < 1.2, f"affordance {a.number} on the shelf at {a.position}"
        assert y - 0.1 <= 0.68 or a.action == "lie", f"affordance {a.number} on the table top"


def test_numbering_and_order(room):
    _, _, found = room
    assert [a.number for a in found.items] == list(range(1, len(found.items) + 1))
    primary = [a.primary for a in found.items]
    assert primary == sorted(primary, reverse=True)  # the pieces' best first, the seats between after
    scores = [a.score for a in found.items if a.primary]
    assert scores == sorted(scores, reverse=True)
    for a in found.items:
        assert np.linalg.norm(a.forward) == pytest.approx(1.0) and a.forward[1] == 0.0
        assert 0 <= a.piece < len(found.pieces)


def test_walkable_floor_is_inside_the_walls(room):
    _, _, found = room
    fl = found.floor
    ij = np.argwhere(fl.walkable)
    xz = fl.origin + ij * fl.cell
    assert len(ij) and np.all(np.abs(xz[:, 0]) < 2.2) and np.all(np.abs(xz[:, 1]) < 1.8)
    assert not np.any(fl.walkable & fl.obstacle)


def test_lone_chair_without_floor():
    """A chair alone (no floor plane): it stands on its lowest point, with open floor around it."""
    chair = box_chair(0.0, 0.0, -45.0)
    found = find_affordances(chair.vertices, chair.faces)
    again = find_affordances(chair.vertices, chair.faces)
    a = found.items[0]
    assert a.action == "sit" and a.backrest and _yaw_deg(a) == pytest.approx(-45.0, abs=2.0)
    assert a.position[1] == pytest.approx(0.55, abs=0.02)
    assert all(
        np.array_equal(x.position, y.position) and x.number == y.number
        for x, y in zip(found.items, again.items, strict=True)
    )


def test_nothing_above_the_floor_is_an_error():
    slab = box((3.0, 0.1, 3.0), (0.0, -0.05, 0.0))
    with pytest.raises(HoigenError, match="nothing stands above the floor"):
        find_affordances(slab.vertices, slab.faces)


def test_samples_cover_every_face_within_the_promised_distance_and_slivers_stay_cheap():
    from scipy.spatial import cKDTree

    from hoigen.geometry.affordances import VERTEX_EDGE, room_samples

    rng = np.random.default_rng(0)
    # fat and thin triangles, 1 cm to 3 m sides, 0.3-1.5 m up (off the floor's coarser spacing)
    v = rng.uniform([-1.5, 0.3, -1.5], [1.5, 1.5, 1.5], (60, 3))
    sliver = np.array([[0.0, 1.0, 0.0], [3.0, 1.0, 0.0], [1.0, 1.0, 0.01]])  # 3 m long, 1 cm wide
    v = np.concatenate([v, sliver])
    f = np.concatenate([rng.integers(0, 60, (40, 3)), [[60, 61, 62]]])
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    pts, face = room_samples(v, f)
    assert face.min() >= 0 and face.max() < len(f)
    # points on the faces: uniform barycentrics
    r1, r2 = rng.random((2, len(f), 200))
    s = np.sqrt(r1)
    tri = v[f]
    q = ((1 - s)[..., None] * tri[:, None, 0] + (s * (1 - r2))[..., None] * tri[:, None, 1]
         + (s * r2)[..., None] * tri[:, None, 2]).reshape(-1, 3)  # fmt: skip
    dist, _ = cKDTree(pts).query(q)
    assert dist.max() <= VERTEX_EDGE / np.sqrt(3) + 1e-9
    # the sliver alone: about its length over the spacing, not its length squared
    alone, _ = room_samples(sliver, np.array([[0, 1, 2]]))
    assert len(alone) < 4 * 3.0 / VERTEX_EDGE
