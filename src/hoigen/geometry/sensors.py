"""Object sensors around a root: the 8x8x8 object grid I (method_spec 1.7) and the cylinder O (1.8).

Conventions: right-handed, +Y up, metres; 4x4 matrices act on column vectors. A root is the planar
4-vector (x, z, fx, fz) of ``hoigen.geometry.planar``; its frame has +Z forward, +Y up, +X the person's
left. Distances come from an ``ObjectField`` (SDF positive inside; distance = 0 inside the solid).

Cylinder O (the "big" sensor: size 4, resolution 5, 5 layers, overlap on): layers h = 0..4 at heights
0.5 h m; rings j = 1..4 at radii 0.5 j m with round(2 pi j) = 6, 13, 19, 25 spheres evenly spaced in
angle, starting at the root's +X axis and turning counter-clockwise seen from above (towards -Z); order
layer-major, then ring, then angle. Sphere radius sqrt(2)/2 * 0.5 m; occupancy 1 - d / radius clipped
to [0, 1] (0 when the sphere does not overlap the object).

Object grid I: 512 cells of the object box, index y*64 + x*8 + z, each (cell centre in the reference
root frame 3, occupancy 1), interleaved. The occupancy is constant per object
(``ObjectField.grid_occupancy``); only the centres move with the root.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from hoigen.geometry import planar
from hoigen.geometry.object_field import GRID_CELLS, ObjectField

CYLINDER_LAYER_HEIGHTS = 0.5 * np.arange(5)  # (5,) metres
CYLINDER_RING_RADII = 0.5 * np.arange(1, 5)  # (4,) metres
CYLINDER_RING_COUNTS = tuple(int(round(2 * np.pi * j)) for j in range(1, 5))  # (6, 13, 19, 25)
CYLINDER_RADIUS = float(np.sqrt(2) / 2 * 0.5)  # 0.354 m
_FRAMES_PER_CHUNK = 2048


def _cylinder_centres() -> np.ndarray:
    rings = []
    for radius, count in zip(CYLINDER_RING_RADII, CYLINDER_RING_COUNTS, strict=True):
        a = 2 * np.pi * np.arange(count) / count  # counter-clockwise from above: +X -> -Z
        rings.append(np.stack([radius * np.cos(a), np.zeros(count), -radius * np.sin(a)], axis=-1))
    layer = np.concatenate(rings)  # (63, 3)
    return np.concatenate([layer + [0.0, h, 0.0] for h in CYLINDER_LAYER_HEIGHTS])  # (315, 3)


CYLINDER_CENTRES = _cylinder_centres()  # (315, 3) root frame
CYLINDER_CENTRES.flags.writeable = False


def _as_roots(roots: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    roots = np.asarray(roots, dtype=np.float64)
    if roots.shape[-1:] != (4,):
        raise ValueError(f"roots must have shape (..., 4), got {roots.shape}")
    return roots.reshape(-1, 4), roots.shape[:-1]


def _world_to_root_mats(roots: np.ndarray) -> np.ndarray:
    """(T, 4) roots -> (T, 4, 4) world-to-root transforms (rigid inverse of ``planar.root_to_mat``)."""
    m = planar.root_to_mat(roots)
    inv = np.zeros_like(m)
    inv[:, :3, :3] = m[:, :3, :3].transpose(0, 2, 1)
    inv[:, :3, 3] = -np.einsum("tij,tj->ti", inv[:, :3, :3], m[:, :3, 3])
    inv[:, 3, 3] = 1.0
    return inv


def cylinder_occupancy(field: ObjectField, roots: np.ndarray) -> np.ndarray:
    """Cylinder occupancy O around each root.

    Parameters
    ----------
    field : ObjectField
        The placed object.
    roots : np.ndarray
        (T, 4) (or any (..., 4)) planar roots (x, z, fx, fz), world frame.

    Returns
    -------
    np.ndarray
        (T, 315) float32 in [0, 1]: 1 - d / CYLINDER_RADIUS, d = distance from the sphere centre to the
        object; order as ``CYLINDER_CENTRES``.
    """
    flat, lead = _as_roots(roots)
    out = field.sphere_occupancy(planar.root_to_mat(flat), CYLINDER_CENTRES, CYLINDER_RADIUS)  # (T, 315)
    return out.reshape(lead + (len(CYLINDER_CENTRES),))


def object_grid(field: ObjectField, roots: np.ndarray) -> np.ndarray:
    """Object grid I seen from each root.

    Parameters
    ----------
    field : ObjectField
        The placed object.
    roots : np.ndarray
        (T, 4) (or any (..., 4)) planar reference roots, world frame.

    Returns
    -------
    np.ndarray
        (T, 2048) float32: per cell (index y*64 + x*8 + z) the cell centre in that root's frame (3)
        and the object's grid occupancy (1), interleaved.
    """
    flat, lead = _as_roots(roots)
    # out[t, p] = [centre_p, 1, occ_p] @ B_t, B_t (5, 4) = [[world-to-root_t (3, 4)^T, 0], [0, 0, 0, 1]]
    cells = _grid_cells(field)  # (512, 5)
    out = np.empty((len(flat), GRID_CELLS**3, 4), np.float32)  # (T, 512, 4)
    for s in range(0, len(flat), _FRAMES_PER_CHUNK):
        np.matmul(cells, _grid_bases(flat[s : s + _FRAMES_PER_CHUNK]), out=out[s : s + _FRAMES_PER_CHUNK])
    return out.reshape(lead + (4 * GRID_CELLS**3,))  # (T, 512 * 4) interleaved


def object_grid_factors(field: ObjectField, roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The object grid as a product, ``object_grid(field, roots) == basis @ cells``.

    Returns
    -------
    basis : np.ndarray
        (T, 20) float32 (or (..., 20)): each root's B_t (see ``object_grid``) flattened; it depends
        on the root only.
    cells : np.ndarray
        (20, 2048) float32: the object's 512 [centre, 1, occupancy] rows spread over the interleaved
        layout (row 4 k + c holds cells[:, k] in the columns of coordinate c).

    A linear layer on the grid folds into 20 inputs per frame (``ConditionEncoder.forward_factored``):
    the motion stage senses every frame of every sample this way.
    """
    flat, lead = _as_roots(roots)
    basis = _grid_bases(flat).reshape(len(flat), 20)
    cells = np.einsum("pk,cd->kcpd", _grid_cells(field), np.eye(4, dtype=np.float32)).reshape(20, -1)
    return basis.reshape(lead + (20,)), cells


def _grid_cells(field: ObjectField) -> np.ndarray:
    """(512, 5) float32 rows [cell centre in the world (3), 1, occupancy]."""
    return np.concatenate(
        [field.grid_centres_world, np.ones((GRID_CELLS**3, 1)), field.grid_occupancy[:, None]], axis=1
    ).astype(np.float32)


def _grid_bases(flat_roots: np.ndarray) -> np.ndarray:
    """(T, 5, 4) float32 B_t = [[world-to-root_t (3, 4)^T, 0], [0, 0, 0, 1]] of (T, 4) roots."""
    to_root = _world_to_root_mats(flat_roots)  # (T, 4, 4)
    b = np.zeros((len(to_root), 5, 4), np.float32)
    b[:, :4, :3] = to_root[:, :3, :].transpose(0, 2, 1)
    b[:, 4, 3] = 1.0
    return b


def object_centre_to_world(field: ObjectField) -> np.ndarray:
    """(4, 4) transform of the object-centre frame: origin = box centre, axes = the object's axes."""
    m = field.local_to_world.copy()
    m[:3, 3] = field.local_to_world[:3, :3] @ (0.5 * (field.box_min + field.box_max)) + m[:3, 3]
    return m


def object_grid_local(field: ObjectField, frame: Literal["centre", "local"] = "centre") -> np.ndarray:
    """Object grid I in the object's own frame (GoalNet's input, method_spec 2.1).

    Parameters
    ----------
    field : ObjectField
        The object.
    frame : {"centre", "local"}
        "centre": origin at the box centre, axes = the object's axes; "local": the object's local frame.

    Returns
    -------
    np.ndarray
        (2048,) float32, interleaved (cell centre 3, occupancy 1), index y*64 + x*8 + z.
    """
    if frame not in ("centre", "local"):
        raise ValueError(f"frame must be 'centre' or 'local', got {frame!r}")
    centres = field.grid_centres_local  # (512, 3)
    if frame == "centre":
        centres = centres - 0.5 * (field.box_min + field.box_max)
    return np.concatenate([centres, field.grid_occupancy[:, None]], axis=1).astype(np.float32).ravel()
