"""Parametric furniture from boxes and cylinders, with sit / lie pelvis goals.

Conventions: right-handed, +Y up, metres. Every piece is built in its own object frame: the floor is
y = 0 (the lowest vertex lies exactly on it), the footprint is centred on x = z = 0 and the seat front
faces +Z, so a seated person faces +Z. (Note: the converted SAMP/ShapeNet objects in data/objects face
-Z instead; place these with a yaw to match.) Meshes are concatenated primitives (not watertight as a
whole; ``ObjectField`` fills them), built as plain arrays (``TriangleMesh``: no trimesh import
for the boxes of the demo's chair).

Each builder returns ``(mesh, goals)``: goals are dicts ``{"action": "sit" | "lie", "pelvis_position":
[x, y, z], "pelvis_forward": [x, y, z]}`` in the object frame, the pelvis about 0.1 m above the seat
surface and set back from the seat front by about a third of the seat depth. ``pelvis_forward`` is
horizontal: the facing direction when sitting, and for lying the bed's long axis pointing away from
the headboard (as SAMP annotates it).
"""

from __future__ import annotations

import numpy as np

from hoigen.geometry.triangle_mesh import TriangleMesh, box, concatenate

PELVIS_ABOVE_SEAT = 0.1  # metres above the seat surface
SETBACK = 1.0 / 3.0  # of the seat depth, from the seat front


def _cylinder(radius, height, centre, sections=24):
    """Vertical cylinder (axis +Y) of ``height`` centred at ``centre``."""
    import trimesh

    cyl = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # axis Z -> Y
    cyl.apply_translation(np.asarray(centre, dtype=np.float64))
    return TriangleMesh(cyl.vertices, cyl.faces)


def _finish(parts):
    """Concatenate parts and put the lowest vertex exactly on the floor."""
    mesh = concatenate(parts)
    mesh.apply_translation([0.0, -mesh.bounds[0, 1], 0.0])
    return mesh


def _goal(action, position, forward=(0.0, 0.0, 1.0)):
    return {
        "action": action,
        "pelvis_position": [float(v) for v in position],
        "pelvis_forward": [float(v) for v in forward],
    }


def _legs(width, depth, height, leg):
    """Four square legs of side ``leg`` under a width x depth top, from the floor to ``height``."""
    hx, hz = width / 2 - leg / 2, depth / 2 - leg / 2
    return [box((leg, height, leg), (sx * hx, height / 2, sz * hz)) for sx in (-1, 1) for sz in (-1, 1)]


def chair(
    seat_height: float = 0.45,
    seat_width: float = 0.45,
    seat_depth: float = 0.45,
    back_height: float = 0.45,
    leg: float = 0.04,
):
    """Four-legged chair; ``back_height`` is measured above the seat surface.

    Returns
    -------
    (TriangleMesh, list[dict])
        The mesh and one sit goal facing +Z.
    """
    slab = 0.04
    parts = _legs(seat_width, seat_depth, seat_height - slab, leg)
    parts.append(box((seat_width, slab, seat_depth), (0, seat_height - slab / 2, 0)))
    parts.append(
        box((seat_width, back_height, slab), (0, seat_height + back_height / 2, -seat_depth / 2 + slab / 2))
    )
    usable = seat_depth - slab  # in front of the backrest
    goal = _goal("sit", (0.0, seat_height + PELVIS_ABOVE_SEAT, seat_depth / 2 - SETBACK * usable))
    return _finish(parts), [goal]


def stool(height: float = 0.65, radius: float = 0.18):
    """Round bar stool: seat disc on a central column and a base disc.

    Returns
    -------
    (TriangleMesh, list[dict])
        The mesh and one sit goal facing +Z.
    """
    seat, base = 0.05, 0.03
    parts = [
        _cylinder(radius, seat, (0, height - seat / 2, 0)),
        _cylinder(0.03, height - seat - base, (0, base + (height - seat - base) / 2, 0)),
        _cylinder(0.8 * radius + 0.04, base, (0, base / 2, 0)),
    ]
    goal = _goal("sit", (0.0, height + PELVIS_ABOVE_SEAT, radius - SETBACK * 2 * radius))
    return _finish(parts), [goal]


def sofa(
    seats: int = 3,
    seat_height: float = 0.42,
    depth: float = 0.85,
    arm_height: float = 0.6,
    back_height: float = 0.8,
):
    """Box sofa with arms; ``arm_height`` and ``back_height`` are measured from the floor.

    Returns
    -------
    (TriangleMesh, list[dict])
        The mesh and one sit goal per seat (0.6 m wide each), all facing +Z.
    """
    if seats < 1:
        raise ValueError(f"seats must be >= 1, got {seats}")
    seat_w, arm_w, back_d = 0.6, 0.15, 0.2
    inner = seats * seat_w
    width = inner + 2 * arm_w
    parts = [
        box((inner, seat_height, depth - back_d), (0, seat_height / 2, back_d / 2)),
        box((width, back_height, back_d), (0, back_height / 2, -depth / 2 + back_d / 2)),
    ]
    parts += [
        box((arm_w, arm_height, depth - back_d), (sx * (inner + arm_w) / 2, arm_height / 2, back_d / 2))
        for sx in (-1, 1)
    ]
    z = depth / 2 - SETBACK * (depth - back_d)
    goals = [
        _goal("sit", (-inner / 2 + (k + 0.5) * seat_w, seat_height + PELVIS_ABOVE_SEAT, z))
        for k in range(seats)
    ]
    return _finish(parts), goals


def bed(length: float = 2.0, width: float = 1.4, height: float = 0.5):
    """Bed along Z: frame and mattress (top at ``height``), headboard at -Z.

    Returns
    -------
    (TriangleMesh, list[dict])
        The mesh and one lie goal: pelvis above the mattress centre, forward +Z (away from the headboard).
    """
    head_d, head_h, frame_h = 0.06, 1.0, 0.25
    mattress_len = length - head_d
    zc = head_d / 2  # mattress centre along z
    parts = [
        box((width, frame_h, mattress_len), (0, frame_h / 2, zc)),
        box((width, height - frame_h, mattress_len), (0, frame_h + (height - frame_h) / 2, zc)),
        box((width, head_h, head_d), (0, head_h / 2, -length / 2 + head_d / 2)),
    ]
    goal = _goal("lie", (0.0, height + PELVIS_ABOVE_SEAT, zc), (0.0, 0.0, 1.0))
    return _finish(parts), [goal]


def table(height: float = 0.75, width: float = 1.2, depth: float = 0.7):
    """Four-legged table; people sit on its front edge, as in SAMP.

    Returns
    -------
    (TriangleMesh, list[dict])
        The mesh and one sit goal on the table top near its front (+Z) edge, facing +Z.
    """
    top, leg = 0.04, 0.06
    parts = _legs(width, depth, height - top, leg)
    parts.append(box((width, top, depth), (0, height - top / 2, 0)))
    goal = _goal("sit", (0.0, height + PELVIS_ABOVE_SEAT, depth / 2 - SETBACK * depth))
    return _finish(parts), [goal]
