"""Two rooms someone else modelled (Blender, exported as one mesh each; examples/rooms/README.md): the
frame is read, the seats and the bed are found where the furniture is, and a sit runs through the chain.

The truth is the furniture's layout, read off the rooms' top views: in the White Room a sofa and two
armchairs stand around a coffee table and face it; in the Bedroom a bed stands with its length along z.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hoigen.geometry.affordances import find_affordances
from hoigen.io.room import read_room

ROOMS = Path(__file__).resolve().parents[1] / "examples" / "rooms"
COFFEE_TABLE = np.array([0.4, 2.95])  # White Room, world x, z (m)
# the sofa and the armchairs: their seats' centres (x, z), within 0.5 m
WHITE_SEATS = {"sofa": (0.4, 4.35), "armchair by the window": (0.4, 1.8), "armchair by the wall": (2.0, 2.85)}
BED = ((-0.75, 0.75), (-1.2, 1.0))  # Bedroom: the mattress's x and z extent (m)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def white_room():
    room = read_room(ROOMS / "white_room.ply")
    return room, find_affordances(room.vertices, room.faces)


def test_white_room_frame(white_room):
    room, _ = white_room
    assert (room.frame.up_axis, room.frame.units, room.frame.has_floor) == ("y", "m", True)
    assert abs(room.frame.floor - 0.03) < 0.01  # its floor is modelled 3 cm up


def test_white_room_seats_face_the_coffee_table(white_room):
    _, found = white_room
    primary = [a for a in found.of("sit") if a.primary and a.backrest]
    for name, centre in WHITE_SEATS.items():
        near = [a for a in primary if np.hypot(*(a.position[[0, 2]] - centre)) < 0.5]
        assert near, f"no seat with a backrest found on the {name}"
        best = near[0]
        to_table = COFFEE_TABLE - best.position[[0, 2]]
        cos = float(best.forward[[0, 2]] @ to_table / np.linalg.norm(to_table))
        assert cos > np.cos(np.deg2rad(35)), f"the {name}'s seat does not face the coffee table"
        assert 0.4 <= best.position[1] <= 0.7, f"the {name}'s pelvis at {best.position[1]:.2f} m"
    # the three best seats of the room are those three pieces of furniture
    top = found.of("sit")[:3]
    assert {
        min(WHITE_SEATS, key=lambda n: np.hypot(*(a.position[[0, 2]] - WHITE_SEATS[n]))) for a in top
    } == set(WHITE_SEATS)


def test_bedroom_lie_along_the_bed():
    room = read_room(ROOMS / "bedroom.ply")
    found = find_affordances(room.vertices, room.faces)
    lies = found.of("lie")
    assert lies, "no place to lie found in the bedroom"
    best = lies[0]
    (x0, x1), (z0, z1) = BED
    assert x0 < best.position[0] < x1 and z0 < best.position[2] < z1
    assert abs(best.forward[2]) > np.cos(np.deg2rad(15))  # along the bed's length (z)
    assert 0.4 <= best.position[1] <= 0.7


def test_sit_in_the_white_room_runs_through_the_chain(tmp_path):
    from hoigen.cli import main

    out = tmp_path / "out"
    assert main(["generate", "--room", str(ROOMS / "white_room.ply"), "--task", "sit", "--samples", "1",
                 "--seed", "0", "--out", str(out)]) == 0  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    task = summary["detected"]["tasks"][0]
    assert task["action"] == "sit" and task["backrest"]
    seq = np.load(out / "sample_0.npz")
    pelvis = seq["positions"][-1, 0]
    assert np.hypot(*(pelvis[[0, 2]] - np.array(task["position"])[[0, 2]])) < 0.25


def test_white_room_z_up_in_centimetres_gives_the_same_places(white_room, tmp_path):
    """The room written Z up in centimetres (a float32 PLY, as a DCC tool's export): the frame is
    detected and every place is found again within 1 mm and 0.1 degrees, numbered the same."""
    trimesh = pytest.importorskip("trimesh")
    from hoigen.io.mesh import UP_AXES

    room, found = white_room
    to_file = np.diag([100.0, 100.0, 100.0, 1.0]) @ np.linalg.inv(UP_AXES["z"])
    path = tmp_path / "white_room_z_cm.ply"
    mesh = trimesh.Trimesh(room.vertices @ to_file[:3, :3].T, room.faces, process=False)
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary", include_attributes=False))
    turned = read_room(path)
    assert (turned.frame.up_axis, turned.frame.units) == ("z", "cm")
    again = find_affordances(turned.vertices, turned.faces)
    assert len(again.items) == len(found.items)
    for a, b in zip(found.items, again.items, strict=True):
        assert a.action == b.action and np.abs(a.position - b.position).max() <= 1e-3
        assert abs(np.degrees(np.angle(np.exp(1j * (a.yaw - b.yaw))))) <= 0.1
