"""Rotation conversions, numpy (batch over any leading axes).

Conventions (the whole project):
- right-handed, +Y up, metres, seconds;
- rotation matrices act on column vectors: v_world = R @ v_local; shape (..., 3, 3);
- quaternions are (x, y, z, w);
- Euler angles are radians here; degrees appear only at the BVH boundary. An Euler order string
  such as "YZX" means R = R_Y(a) @ R_Z(b) @ R_X(c) for angles (a, b, c), i.e. the BVH channel order
  (intrinsic rotations applied in the order listed);
- a joint's "forward" axis is its local -Z axis and its "up" axis its local +Y axis: in the BVH rest
  pose of the SAMP skeleton every joint frame is the world frame and the body faces -Z, so "forward"
  is the facing direction (see ``mat_to_forward_up``).
"""

from __future__ import annotations

import numpy as np

FORWARD_LOCAL = np.array([0.0, 0.0, -1.0])  # local axis called "forward"
UP_LOCAL = np.array([0.0, 1.0, 0.0])  # local axis called "up"


def axis_angle_to_mat(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation about a principal axis 'X', 'Y' or 'Z'. angle (...,) radians -> (..., 3, 3)."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(c), np.zeros_like(c)
    if axis == "X":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "Y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif axis == "Z":
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise ValueError(f"axis must be X, Y or Z, got {axis!r}")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_to_mat(angles: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (..., 3) radians in ``order`` (e.g. "YZX": R = Ry(a) Rz(b) Rx(c)) -> (..., 3, 3)."""
    angles = np.asarray(angles, dtype=np.float64)
    r = axis_angle_to_mat(order[0], angles[..., 0])
    r = r @ axis_angle_to_mat(order[1], angles[..., 1])
    return r @ axis_angle_to_mat(order[2], angles[..., 2])


def mat_to_euler(mat: np.ndarray, order: str) -> np.ndarray:
    """Inverse of ``euler_to_mat`` for any of the 6 proper orders. (..., 3, 3) -> (..., 3) radians.

    The middle angle lies in [-pi/2, pi/2]; at gimbal lock (its cosine below 1e-7) the last angle is
    set to 0, as scipy's ``Rotation.as_euler`` does (test ``test_mat_to_euler_matches_scipy``).
    For R = R_i(a) R_j(b) R_k(c) with s = +1 for a cyclic (i, j, k), -1 otherwise:
    sin b = s R[i, k], tan a = -s R[j, k] / R[k, k], tan c = -s R[i, j] / R[i, i].
    """
    i, j, k = ("XYZ".index(a) for a in order.upper())
    if len({i, j, k}) != 3:
        raise ValueError(f"not a proper Euler order: {order!r}")
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    m = np.asarray(mat, dtype=np.float64)
    b = np.arcsin(np.clip(s * m[..., i, k], -1.0, 1.0))
    a = np.arctan2(-s * m[..., j, k], m[..., k, k])
    c = np.arctan2(-s * m[..., i, j], m[..., i, i])
    lock = np.cos(b) < 1e-7  # R = R_i(a -+ c) R_j(+-90 deg): all of the turn goes to a
    if lock.any():
        a = np.where(lock, np.arctan2(s * m[..., k, j], m[..., j, j]), a)
        c = np.where(lock, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) xyzw -> rotation matrices (..., 3, 3)."""
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def mat_to_quat(mat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) xyzw with w >= 0.

    The largest of the diagonal and the trace picks the stable formula (scipy's ``from_matrix``,
    without importing scipy.spatial on a cold start; ``test_mat_to_quat_and_rotvec_match_scipy``).
    """
    m = np.asarray(mat, dtype=np.float64)
    f = m.reshape(-1, 3, 3)
    diag = np.stack([f[:, 0, 0], f[:, 1, 1], f[:, 2, 2]], axis=1)  # (N, 3)
    trace = diag.sum(1)
    choice = np.argmax(np.column_stack([diag, trace]), axis=1)  # (N,) 0-2: a diagonal entry, 3: the trace
    q = np.empty((len(f), 4))
    t = choice == 3
    q[t, 0] = f[t, 2, 1] - f[t, 1, 2]
    q[t, 1] = f[t, 0, 2] - f[t, 2, 0]
    q[t, 2] = f[t, 1, 0] - f[t, 0, 1]
    q[t, 3] = 1.0 + trace[t]
    for i in range(3):
        r = choice == i
        j, k = (i + 1) % 3, (i + 2) % 3
        q[r, i] = 1.0 - trace[r] + 2.0 * f[r, i, i]
        q[r, j] = f[r, j, i] + f[r, i, j]
        q[r, k] = f[r, k, i] + f[r, i, k]
        q[r, 3] = f[r, k, j] - f[r, j, k]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(q[:, 3:4] < 0, -q, q)
    return q.reshape(m.shape[:-2] + (4,))


def mat_to_rotvec(mat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> axis-angle vectors (..., 3), angle in [0, pi] radians."""
    q = mat_to_quat(mat)  # w >= 0
    xyz, w = q[..., :3], q[..., 3]
    angle = 2.0 * np.arctan2(np.linalg.norm(xyz, axis=-1), w)
    small = angle < 1e-3  # the series of angle / sin(angle / 2), as scipy
    a = np.where(small, 1.0, angle)
    scale = np.where(small, 2.0 + angle**2 / 12.0 + 7.0 * angle**4 / 2880.0, a / np.sin(a / 2.0))
    return scale[..., None] * xyz


def mat_to_forward_up(mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two axes that the pose feature stores: forward = R @ (0,0,-1), up = R @ (0,1,0).

    (..., 3, 3) -> ((..., 3), (..., 3)).
    """
    return -mat[..., :, 2], mat[..., :, 1]


def forward_up_to_mat(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation whose local -Z is ``forward`` and local +Y is ``up`` (Gram-Schmidt; up wins).

    Inputs need not be unit or orthogonal. (..., 3), (..., 3) -> (..., 3, 3).
    """
    # einsum dot products and a written-out cross product: 1.7x faster than linalg.norm / np.cross
    # on the (720, 22, 3) axes of a generated sequence
    y = up / np.maximum(np.sqrt(np.einsum("...i,...i->...", up, up)), 1e-9)[..., None]
    z = -forward
    z = z - np.einsum("...i,...i->...", z, y)[..., None] * y
    z = z / np.maximum(np.sqrt(np.einsum("...i,...i->...", z, z)), 1e-9)[..., None]
    out = np.empty(np.broadcast_shapes(y.shape, z.shape) + (3,), np.result_type(y, z))  # columns x, y, z
    out[..., 1], out[..., 2] = y, z
    out[..., 0, 0] = y[..., 1] * z[..., 2] - y[..., 2] * z[..., 1]
    out[..., 1, 0] = y[..., 2] * z[..., 0] - y[..., 0] * z[..., 2]
    out[..., 2, 0] = y[..., 0] * z[..., 1] - y[..., 1] * z[..., 0]
    return out


def yaw_to_mat(yaw: np.ndarray) -> np.ndarray:
    """Rotation about +Y by ``yaw`` radians (counter-clockwise seen from above). (...,) -> (..., 3, 3).

    It maps +Z to (sin yaw, 0, cos yaw): yaw 0 faces +Z.
    """
    return axis_angle_to_mat("Y", yaw)


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (..., 4) xyzw with weights w (...,) in [0, 1]."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)  # shortest arc
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    small = sin < 1e-6
    a = np.where(small, 1 - w, np.sin((1 - w) * theta) / np.where(small, 1, sin))
    b = np.where(small, w, np.sin(w * theta) / np.where(small, 1, sin))
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
