"""Planar root transforms: a position on the floor plus a heading about +Y.

Conventions: right-handed, +Y up, metres. A root is the 4-vector (x, z, fx, fz): the origin
(x, 0, z) and the unit forward (fx, 0, fz). Yaw is measured about +Y, counter-clockwise seen from
above, 0 facing +Z, so forward = (sin yaw, 0, cos yaw). The root frame's axes are
+Z = forward, +Y = up, +X = up x forward = (fz, 0, -fx) (the person's left).
All functions broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np


def normalize_root(root: np.ndarray) -> np.ndarray:
    """Make the heading of (..., 4) roots unit length."""
    root = np.asarray(root, dtype=np.float64).copy()
    n = np.linalg.norm(root[..., 2:4], axis=-1, keepdims=True)
    root[..., 2:4] = root[..., 2:4] / np.maximum(n, 1e-9)
    return root


def root_from_xz_yaw(x, z, yaw) -> np.ndarray:
    """(x, z, yaw radians) -> (..., 4) root."""
    x, z, yaw = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, z, yaw)))
    return np.stack([x, z, np.sin(yaw), np.cos(yaw)], axis=-1)


def root_yaw(root: np.ndarray) -> np.ndarray:
    """(..., 4) root -> (...,) yaw in radians, in (-pi, pi]."""
    return np.arctan2(root[..., 2], root[..., 3])


def root_to_mat(root: np.ndarray) -> np.ndarray:
    """(..., 4) root -> (..., 4, 4) homogeneous root-to-world transform (columns x, y, z, origin)."""
    root = normalize_root(root)
    x, z, fx, fz = (root[..., i] for i in range(4))
    m = np.zeros(root.shape[:-1] + (4, 4))
    m[..., 0, 0], m[..., 2, 0] = fz, -fx  # local +X = (fz, 0, -fx)
    m[..., 1, 1] = 1.0  # local +Y = up
    m[..., 0, 2], m[..., 2, 2] = fx, fz  # local +Z = forward
    m[..., 0, 3], m[..., 2, 3] = x, z
    m[..., 3, 3] = 1.0
    return m


def root_rotation(root: np.ndarray) -> np.ndarray:
    """(..., 4) root -> (..., 3, 3) root-to-world rotation."""
    return root_to_mat(root)[..., :3, :3]


def world_to_root(points: np.ndarray, root: np.ndarray) -> np.ndarray:
    """World points (..., P, 3) -> coordinates in the root frame (..., P, 3). root: (..., 4)."""
    root = normalize_root(root)
    x, z, fx, fz = (root[..., i, None] for i in range(4))
    dx, dy, dz = points[..., 0] - x, points[..., 1], points[..., 2] - z
    # inverse rotation = transpose: local = (right . d, up . d, forward . d)
    return np.stack([fz * dx - fx * dz, dy, fx * dx + fz * dz], axis=-1)


def root_to_world(points: np.ndarray, root: np.ndarray) -> np.ndarray:
    """Root-frame points (..., P, 3) -> world (..., P, 3). root: (..., 4)."""
    root = normalize_root(root)
    x, z, fx, fz = (root[..., i, None] for i in range(4))
    lx, ly, lz = points[..., 0], points[..., 1], points[..., 2]
    return np.stack([fz * lx + fx * lz + x, ly, -fx * lx + fz * lz + z], axis=-1)


def vectors_to_root(vectors: np.ndarray, root: np.ndarray) -> np.ndarray:
    """World directions (..., P, 3) -> root frame (rotation only). root: (..., 4)."""
    root = normalize_root(root)
    fx, fz = root[..., 2, None], root[..., 3, None]
    vx, vy, vz = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.stack([fz * vx - fx * vz, vy, fx * vx + fz * vz], axis=-1)


def vectors_to_world(vectors: np.ndarray, root: np.ndarray) -> np.ndarray:
    """Root-frame directions (..., P, 3) -> world (rotation only). root: (..., 4)."""
    root = normalize_root(root)
    fx, fz = root[..., 2, None], root[..., 3, None]
    lx, ly, lz = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.stack([fz * lx + fx * lz, ly, -fx * lx + fz * lz], axis=-1)


def relative_root(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` expressed in ``reference``'s frame (reference^-1 * other), both (..., 4) -> (..., 4)."""
    ref = normalize_root(reference)
    oth = normalize_root(other)
    p = np.stack([oth[..., 0], np.zeros_like(oth[..., 0]), oth[..., 1]], axis=-1)[..., None, :]
    f = np.stack([oth[..., 2], np.zeros_like(oth[..., 2]), oth[..., 3]], axis=-1)[..., None, :]
    lp = world_to_root(p, ref)[..., 0, :]
    lf = vectors_to_root(f, ref)[..., 0, :]
    return np.stack([lp[..., 0], lp[..., 2], lf[..., 0], lf[..., 2]], axis=-1)


def compose_root(reference: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Inverse of ``relative_root``: a root given in ``reference``'s frame -> world. (..., 4)."""
    ref = normalize_root(reference)
    loc = normalize_root(local)
    p = np.stack([loc[..., 0], np.zeros_like(loc[..., 0]), loc[..., 1]], axis=-1)[..., None, :]
    f = np.stack([loc[..., 2], np.zeros_like(loc[..., 2]), loc[..., 3]], axis=-1)[..., None, :]
    wp = root_to_world(p, ref)[..., 0, :]
    wf = vectors_to_world(f, ref)[..., 0, :]
    return np.stack([wp[..., 0], wp[..., 2], wf[..., 0], wf[..., 2]], axis=-1)
