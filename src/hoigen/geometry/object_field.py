"""One placed object, precomputed once for the sensors: a signed distance grid and the 8x8x8 box grid.

Conventions: right-handed, +Y up, metres; 4x4 homogeneous matrices act on column vectors.

**SDF sign: positive INSIDE the solid, negative outside** (as ``trimesh.proximity.signed_distance``);
``distance = max(0, -signed_distance)`` is the distance to the solid, 0 inside.

Frames. *World* is the frame of the mesh vertices. The object's *local* frame is the rigid part of its
``object_to_world`` (rotation orthonormalised by polar decomposition, plus the translation; any scale stays
in the mesh coordinates, which are metric). In the local frame the mesh's axis-aligned bounds are the
object box of method_spec 1.7 (box = bounding box, orientation = the object's rotation).

Construction (method_spec 1.7, 1.8; the fine grid is ours):
1. sample the surface on a per-triangle lattice (spacing resolution/4, so no gaps);
2. mark the fine voxels holding samples (the surface shell) and keep, per voxel, the sample nearest
   to the voxel centre;
3. solid interior = holes of the shell (background components that do not reach the grid border), after
   a one-voxel morphological closing of the shell and with the floor plane (the box's lowest fine layer)
   added as a wall, so scans open at the bottom or with pin holes still fill; flat or thin parts have no
   interior, which is fine (their distance is still right, only ``inside`` stays False);
4. Euclidean distance transform (with indices) to the nearest shell voxel, then the exact distance to
   that voxel's surface sample; sign + for interior voxels, - outside; shell voxels take the sign of
   the side of the surface their centre is on (towards the interior = +; open sheets are -).
Grid occupancy (1.7), per cell of the 8x8x8 box grid (index y*64 + x*8 + z): 0 unless a surface sample or
the centre of a solid fine voxel lies in the cell box, else 1 - d/range (d from the cell centre to the
solid, 0 inside; range = the largest cell edge), clipped to [0, 1].
Queries are trilinear in that grid; beyond the grid (which extends ``margin`` past the box) they
return minus the distance to the object box, a lower bound of the true distance that is >= margin.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
from scipy import ndimage

from hoigen.errors import HoigenError

GRID_CELLS = 8  # per axis of the object box (method_spec 1.7)
MAX_VOXELS = 40_000_000  # about 1 GB of float32 work arrays: anything larger is a unit mistake
_VERSION = 1  # bump when the construction changes: it is part of the cache key
_CHUNK = 1 << 18  # query points per trilinear pass (bounds memory)


def rigid_part(object_to_world: np.ndarray | None) -> np.ndarray:
    """The rigid part of a 4x4 transform: polar-decomposed rotation (det +1) and translation. (4, 4).

    A transform with a reflection gets its local X axis flipped, so that local +Y and +Z keep their meaning.
    """
    if object_to_world is None:
        return np.eye(4)
    m = np.asarray(object_to_world, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"object_to_world must be a finite 4x4 matrix, got shape {m.shape}")
    u, _, vt = np.linalg.svd(m[:3, :3])
    rot = u @ vt  # polar factor: the orthogonal matrix nearest to the linear part (unique)
    if np.linalg.det(rot) < 0:  # a mirror: flip the object's lateral (local X) axis, keeping +Y and +Z
        rot[:, 0] = -rot[:, 0]
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = m[:3, 3]
    return out


def _ragged_arange(counts: np.ndarray) -> np.ndarray:
    """[0..c0-1, 0..c1-1, ...] for integer counts (K,)."""
    starts = np.cumsum(counts) - counts
    return np.arange(int(counts.sum())) - np.repeat(starts, counts)


def sample_triangles(tri: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice samples on triangles: every surface point lies within 2*spacing of a sample.

    Parameters
    ----------
    tri : np.ndarray
        (F, 3, 3) float64 triangle corners.
    spacing : float
        Lattice step along the two edges at the corner opposite the longest edge.

    Returns
    -------
    points : (P, 3) float64, face : (P,) int64 index of the triangle of each sample.
    """
    edge_opp = np.linalg.norm(tri[:, [1, 2, 0]] - tri[:, [2, 0, 1]], axis=-1)  # (F, 3) edge opposite corner k
    a = np.argmax(edge_opp, axis=1)
    rows = np.arange(len(tri))
    p0, p1, p2 = tri[rows, a], tri[rows, (a + 1) % 3], tri[rows, (a + 2) % 3]
    u, v = p1 - p0, p2 - p0
    n1 = np.maximum(1, np.ceil(np.linalg.norm(u, axis=-1) / spacing)).astype(np.int64)
    n2 = np.maximum(1, np.ceil(np.linalg.norm(v, axis=-1) / spacing)).astype(np.int64)
    # 1. rows i = 0..n1 of each triangle, with j = 0..floor(n2 (1 - i/n1)) samples each
    row_face = np.repeat(rows, n1 + 1)
    i = _ragged_arange(n1 + 1)
    m = (n2[row_face] * (n1[row_face] - i)) // n1[row_face] + 1
    # 2. the samples of every row
    pt_row = np.repeat(np.arange(len(i)), m)
    j = _ragged_arange(m)
    face = row_face[pt_row]
    s = (i[pt_row] / n1[face])[:, None]
    t = (j / n2[face])[:, None]
    return p0[face] + s * u[face] + t * v[face], face


def _holes(wall: np.ndarray, structure: np.ndarray) -> np.ndarray:
    """Voxels not in ``wall`` whose component (of the complement) does not reach the array border."""
    labels, _ = ndimage.label(~wall, structure=structure)
    border = np.unique(
        np.concatenate([labels[[0, -1]].ravel(), labels[:, [0, -1]].ravel(), labels[:, :, [0, -1]].ravel()])
    )
    return ~np.isin(labels, border) & ~wall


class ObjectField:
    """Signed distance grid and 8x8x8 box grid of one placed object (see the module header).

    Parameters
    ----------
    mesh : TriangleMesh (or anything with vertices and faces)
        The object in the world frame (anything with ``vertices`` (V, 3) and ``faces`` (F, 3)).
    object_to_world : np.ndarray or None
        (4, 4); only its rigid part defines the local frame. None = identity (mesh in its own frame).
    resolution : float
        Fine voxel edge in metres.
    margin : float
        Grid extension beyond the object box, metres; must exceed the largest sensor sphere radius
        (0.354 m) so that anything outside the grid has occupancy 0.
    """

    def __init__(
        self,
        mesh,
        object_to_world: np.ndarray | None = None,
        *,
        resolution: float = 0.03,
        margin: float = 0.45,
    ):
        if not resolution > 0 or not margin >= 0:
            raise ValueError(f"need resolution > 0 and margin >= 0, got {resolution}, {margin}")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if faces.ndim != 2 or len(faces) == 0 or not np.all(np.isfinite(vertices)):
            raise ValueError("the mesh needs faces and finite vertices")
        self.local_to_world = rigid_part(object_to_world)
        self.resolution, self.margin = float(resolution), float(margin)
        local = (vertices - self.local_to_world[:3, 3]) @ self.local_to_world[:3, :3]  # R^T (v - t)
        used = local[np.unique(faces)]
        self.box_min, self.box_max = used.min(axis=0), used.max(axis=0)
        self.origin = self.box_min - self.margin  # centre of fine voxel (0, 0, 0)
        shape = np.ceil((self.box_max - self.box_min + 2 * self.margin) / self.resolution).astype(int) + 1
        if np.prod(shape.astype(np.float64)) > MAX_VOXELS:
            raise ValueError(
                f"object of size {np.round(self.box_max - self.box_min, 2).tolist()} m needs "
                f"{int(np.prod(shape.astype(np.float64)))} voxels at {self.resolution} m "
                f"(more than {MAX_VOXELS}): wrong units?"
            )
        self.sdf, solid, samples = self._build_sdf(local[faces], tuple(shape))
        self.grid_occupancy = self._grid_occupancy(solid, samples)

    # ------------------------------------------------------------------ construction
    def _voxel_centres(self, idx: np.ndarray) -> np.ndarray:
        return self.origin + idx * self.resolution

    def _build_sdf(self, tri: np.ndarray, shape: tuple[int, int, int]):
        res = self.resolution
        # 1. surface samples and the shell voxels holding them
        pts, _ = sample_triangles(tri, res / 4)
        vox = np.clip(np.rint((pts - self.origin) / res).astype(np.int64), 0, np.array(shape) - 1)
        flat = np.ravel_multi_index(vox.T, shape)
        # 2. per shell voxel the sample nearest to its centre
        off = np.linalg.norm(pts - self._voxel_centres(vox), axis=-1)
        order = np.lexsort((off, flat))
        first = order[np.unique(flat[order], return_index=True)[1]]
        shell = np.zeros(shape, bool)
        shell.flat[flat[first]] = True
        rep = np.zeros(shape + (3,))
        rep.reshape(-1, 3)[flat[first]] = pts[first]
        # 3. solid interior: holes of the closed shell, floor layer as a wall
        interior = self._fill_interior(shell)
        # 4. distance to the nearest shell voxel's sample, signed
        near = ndimage.distance_transform_edt(~shell, return_distances=False, return_indices=True)
        centres = self._voxel_centres(np.stack(np.indices(shape), axis=-1))
        diff = centres - rep[near[0], near[1], near[2]]  # (X, Y, Z, 3) from the surface to the centre
        dist = np.linalg.norm(diff, axis=-1)
        sdf = np.where(interior, dist, -dist)
        sdf[shell] = 0.0
        grad = np.stack(np.gradient(sdf), axis=-1)  # points towards the interior
        towards_inside = np.sum(diff * grad, axis=-1) > 0
        closed = ndimage.binary_dilation(interior, structure=np.ones((3, 3, 3), bool))
        sdf = np.where(shell, np.where(closed & towards_inside, dist, -dist), sdf)
        return sdf.astype(np.float32), interior | shell, pts

    def _fill_interior(self, shell: np.ndarray) -> np.ndarray:
        cross = ndimage.generate_binary_structure(3, 1)
        floor = int(round(self.margin / self.resolution))  # fine layer of the box's lowest point
        # 1. holes of the shell closed by one voxel (pin holes of up to ~2 voxels)
        wall = ndimage.binary_dilation(shell, structure=cross)
        holes = _holes(wall, cross)
        # 2. cavities that only the floor closes (open-bottom scans); thin pockets, such as the wedge
        #    between a rounded bottom and the floor, are dropped
        wall_floor = wall.copy()
        wall_floor[:, floor, :] = True
        floored = _holes(wall_floor, cross) & ~holes
        labels, _ = ndimage.label(floored, structure=cross)
        thick = np.unique(labels[ndimage.binary_erosion(floored, structure=cross, iterations=2)])
        holes |= np.isin(labels, thick[thick > 0])
        # 3. undo the closing: erode the filled solid by the dilation layer
        filled = holes | wall
        if floor + 1 < shell.shape[1]:
            filled[:, floor, :] |= holes[:, floor + 1, :]
        interior = ndimage.binary_erosion(filled, structure=cross) & ~shell
        interior[:, floor, :] = False  # the floor layer is interior only below interior voxels
        if floor + 1 < shell.shape[1]:
            interior[:, floor, :] = interior[:, floor + 1, :] & ~shell[:, floor, :]
        return interior

    def _grid_occupancy(self, solid: np.ndarray, samples: np.ndarray) -> np.ndarray:
        # 1. cells that hold a surface sample or the centre of a solid fine voxel
        cell = self._cell_size()
        idx_solid = self._voxel_centres(np.argwhere(solid))
        inside_box = np.all((idx_solid >= self.box_min) & (idx_solid <= self.box_max), axis=1)
        pts = np.concatenate([samples, idx_solid[inside_box]])
        k = np.clip(np.floor((pts - self.box_min) / cell), 0, GRID_CELLS - 1).astype(np.int64)
        overlap = np.zeros(GRID_CELLS**3, bool)
        overlap[k[:, 1] * 64 + k[:, 0] * 8 + k[:, 2]] = True  # index y*64 + x*8 + z
        # 2. 1 - d/range, d = distance from the cell centre to the solid (0 inside)
        d = np.maximum(0.0, -self._sd_local(self.grid_centres_local))
        occ = np.clip(1.0 - d / float(np.max(cell)), 0.0, 1.0)
        return np.where(overlap, occ, 0.0).astype(np.float32)

    def _cell_size(self) -> np.ndarray:
        return np.maximum((self.box_max - self.box_min) / GRID_CELLS, 1e-9)

    # ------------------------------------------------------------------ queries
    @property
    def world_to_local(self) -> np.ndarray:
        """(4, 4) inverse of ``local_to_world``."""
        inv = np.eye(4)
        inv[:3, :3] = self.local_to_world[:3, :3].T
        inv[:3, 3] = -inv[:3, :3] @ self.local_to_world[:3, 3]
        return inv

    @property
    def grid_centres_local(self) -> np.ndarray:
        """(512, 3) float64 cell centres in the local frame, index y*64 + x*8 + z."""
        k = (np.arange(GRID_CELLS) + 0.5) / GRID_CELLS - 0.5  # box-normalised
        ky, kx, kz = np.meshgrid(k, k, k, indexing="ij")  # (8, 8, 8) y-major, then x, then z
        unit = np.stack([kx.ravel(), ky.ravel(), kz.ravel()], axis=-1)  # (512, 3)
        return 0.5 * (self.box_min + self.box_max) + unit * (self.box_max - self.box_min)

    @property
    def grid_centres_world(self) -> np.ndarray:
        """(512, 3) float64 cell centres in the world frame."""
        return self.grid_centres_local @ self.local_to_world[:3, :3].T + self.local_to_world[:3, 3]

    def _sd_local(self, local: np.ndarray) -> np.ndarray:
        """Signed distance at (N, 3) local points -> (N,) float64."""
        out = np.empty(len(local))
        hi = np.array(self.sdf.shape) - 1
        for s in range(0, len(local), _CHUNK):
            p = local[s : s + _CHUNK]
            g = (p - self.origin) / self.resolution
            in_grid = np.all((g >= 0) & (g <= hi), axis=1)
            o = np.empty(len(p))
            o[in_grid] = ndimage.map_coordinates(
                self.sdf, g[in_grid].T, order=1, mode="nearest", prefilter=False
            )
            q = p[~in_grid]
            gap = np.maximum(np.maximum(self.box_min - q, q - self.box_max), 0.0)
            o[~in_grid] = -np.linalg.norm(gap, axis=1)  # the object lies in its box: a lower bound
            out[s : s + _CHUNK] = o
        return out

    def world_floor_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The floor rectangle (lo (2,), hi (2,), x and z) under the corners of the object's box."""
        lo, hi = self.world_box()
        return lo[[0, 2]], hi[[0, 2]]

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance, positive inside the solid.

        Parameters
        ----------
        points : np.ndarray
            (..., 3) world points.

        Returns
        -------
        np.ndarray
            (...,) float64; trilinear in the fine grid (error about one voxel); outside the grid minus
            the distance to the object box.
        """
        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 3)
        local = (flat - self.local_to_world[:3, 3]) @ self.local_to_world[:3, :3]  # R^T (p - t)
        return self._sd_local(local).reshape(p.shape[:-1])

    def world_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,), (3,): the world-axis bounds of the object's box (its 8 corners in the world)."""
        if getattr(self, "_world_box", None) is None:  # lazily: fields cached on disk predate it
            corners = np.stack([self.box_min, self.box_max])[
                np.indices((2, 2, 2)).reshape(3, -1).T, [0, 1, 2]
            ]
            world = corners @ self.local_to_world[:3, :3].T + self.local_to_world[:3, 3]  # (8, 3)
            self._world_box = (world.min(0), world.max(0))
        return self._world_box

    def boxes_meet(self, lo: np.ndarray, hi: np.ndarray, pad: float) -> np.ndarray:
        """(T, 3) lower and upper world corners of T boxes -> (T,) bool: each meets ``world_box``
        grown by ``pad``."""
        b_lo, b_hi = self.world_box()
        meet = (lo <= b_hi + pad) & (hi >= b_lo - pad)  # (T, 3)
        return meet[:, 0] & meet[:, 1] & meet[:, 2]

    def in_box(self, points: np.ndarray, pad: float = 0.0) -> np.ndarray:
        """(..., 3) world points -> (...,) bool: within the object's box grown by ``pad`` metres.

        Only such points can be inside (``signed_distance`` > 0); a cheap test before the field."""
        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 3)
        lo, hi = self.world_box()
        lo, hi = lo - pad, hi + pad
        x, y, z = flat[:, 0], flat[:, 1], flat[:, 2]
        idx = np.flatnonzero(
            (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
        )
        local = (flat[idx] - self.local_to_world[:3, 3]) @ self.local_to_world[:3, :3]  # the world box's
        hit = np.zeros(len(flat), bool)
        hit[idx] = np.all((local >= self.box_min - pad) & (local <= self.box_max + pad), axis=1)
        return hit.reshape(p.shape[:-1])

    def depth_near(self, points: np.ndarray, pad: float, bounds=None) -> np.ndarray:
        """(T, P, 3) world points in T groups (a body's points per frame) -> (T, P)
        ``signed_distance`` within the box grown by ``pad`` (which must exceed the trilinear reach,
        a voxel), -inf beyond it: where only the inside matters. Groups whose bounds miss the box
        are not read at all; ``bounds``: the groups' (T, 3) lower and upper corners, if known."""
        out = np.full(points.shape[:2], -np.inf)
        lo, hi = bounds if bounds is not None else (points.min(1), points.max(1))
        groups = np.flatnonzero(self.boxes_meet(lo, hi, pad))
        if len(groups):
            pts = points[groups]  # (G, P, 3)
            near = self.in_box(pts, pad)  # (G, P)
            if near.any():
                d = np.full(near.shape, -np.inf)
                d[near] = self.signed_distance(pts[near])
                out[groups] = d
        return out

    @property
    def world_to_grid(self) -> np.ndarray:
        """(4, 4) world point -> fractional fine-grid index (i, j, k); voxel (i, j, k) has centre
        ``origin + (i, j, k) * resolution`` in the local frame."""
        m = self.world_to_local / self.resolution
        m[:3, 3] -= self.origin / self.resolution
        m[3] = [0.0, 0.0, 0.0, 1.0]
        return m

    def sphere_occupancy(self, frames_to_world: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
        """Occupancy 1 - d / radius (clipped to [0, 1]) of spheres given in many frames at once.

        Parameters
        ----------
        frames_to_world : np.ndarray
            (T, 4, 4) sensor frames (e.g. ``planar.root_to_mat`` of T roots).
        centres : np.ndarray
            (P, 3) sphere centres in the sensor frame.
        radius : float
            Sphere radius; d is the distance from the centre to the solid (0 inside).

        Returns
        -------
        np.ndarray
            (T, P) float32.
        """
        frames = np.asarray(frames_to_world, dtype=np.float64).reshape(-1, 4, 4)
        centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
        out = np.zeros((len(frames), len(centres)), np.float32)
        # 1. frames whose whole sensor (bounding sphere) misses the grid read 0 (when radius <= margin)
        hull_c = 0.5 * (centres.min(axis=0) + centres.max(axis=0))
        hull_r = np.max(np.linalg.norm(centres - hull_c, axis=1)) / self.resolution
        a = self.world_to_grid @ frames  # (T, 4, 4) sensor frame -> fine-grid index coordinates
        c = a[:, :3, :3] @ hull_c + a[:, :3, 3]  # (T, 3) sensor centre in grid coordinates
        hi = np.array(self.sdf.shape, np.float64) - 1
        gap = np.linalg.norm(np.maximum(np.maximum(-c, c - hi), 0.0), axis=1)
        near = np.flatnonzero(gap <= hull_r + 1.0) if radius <= self.margin else np.arange(len(frames))
        # 2. trilinear distance at every sphere centre of the remaining frames
        centres_h = np.concatenate([centres, np.ones((len(centres), 1))], axis=1).T.astype(
            np.float32
        )  # (4, P)
        step = max(1, _CHUNK // max(1, len(centres)))
        for s in range(0, len(near), step):
            rows = near[s : s + step]
            g = a[rows, :3].astype(np.float32) @ centres_h  # (T, 3, P)
            gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]  # (T, P) each
            in_grid = (gx >= 0) & (gy >= 0) & (gz >= 0) & (gx <= hi[0]) & (gy <= hi[1]) & (gz <= hi[2])
            d = np.full(gx.shape, np.inf, np.float32)
            coords = np.stack([gx[in_grid], gy[in_grid], gz[in_grid]])  # (3, K)
            d[in_grid] = -ndimage.map_coordinates(self.sdf, coords, order=1, mode="nearest", prefilter=False)
            if radius > self.margin:  # spheres beyond the grid may still reach the object box
                local = (
                    self.origin
                    + np.stack([gx, gy, gz], axis=-1)[~in_grid].astype(np.float64) * self.resolution
                )
                box_gap = np.maximum(np.maximum(self.box_min - local, local - self.box_max), 0.0)
                d[~in_grid] = np.linalg.norm(box_gap, axis=1)
            out[rows] = np.clip(1.0 - np.maximum(d, 0.0) / radius, 0.0, 1.0)
        return out

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the solid, 0 inside: max(0, -signed_distance). (..., 3) world -> (...,) float64."""
        return np.maximum(0.0, -self.signed_distance(points))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether (..., 3) world points lie inside the solid (signed distance > 0) -> (...,) bool."""
        return self.signed_distance(points) > 0

    # ------------------------------------------------------------------ persistence
    _ARRAYS = ("sdf", "origin", "local_to_world", "box_min", "box_max", "grid_occupancy")

    def save(self, path: str | Path) -> None:
        """Write an .npz atomically (temporary name in the same folder, then os.replace)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(
                    f,
                    version=_VERSION,
                    resolution=self.resolution,
                    margin=self.margin,
                    **{k: getattr(self, k) for k in self._ARRAYS},
                )
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | Path) -> ObjectField:
        """Read a field written by ``save``; HoigenError naming the file if it is missing or unreadable."""
        path = Path(path)
        try:
            with np.load(path) as z:
                if int(z["version"]) != _VERSION:
                    raise HoigenError(f"object field version {int(z['version'])}, expected {_VERSION}", path)
                field = cls.__new__(cls)
                for k in cls._ARRAYS:
                    setattr(field, k, np.array(z[k]))
                field.resolution, field.margin = float(z["resolution"]), float(z["margin"])
        except HoigenError:
            raise
        except Exception as exc:
            raise HoigenError(f"cannot read object field ({type(exc).__name__}: {exc})", path) from exc
        if field.sdf.ndim != 3 or field.grid_occupancy.shape != (GRID_CELLS**3,):
            raise HoigenError("object field arrays have wrong shapes", path)
        return field

    @staticmethod
    def cache_key(mesh, object_to_world: np.ndarray | None, resolution: float, margin: float) -> str:
        """Hex digest of vertices, faces, transform, parameters and the construction version."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
        h.update(rigid_part(object_to_world).tobytes())
        h.update(repr((float(resolution), float(margin), _VERSION)).encode())
        return h.hexdigest()[:32]

    @classmethod
    def cached(
        cls,
        mesh,
        object_to_world: np.ndarray | None,
        cache_dir: str | Path,
        *,
        resolution: float = 0.03,
        margin: float = 0.45,
    ) -> ObjectField:
        """Load the field from ``cache_dir`` if this object was built before, else build and save it.

        An unreadable cache file is rebuilt and overwritten.
        """
        path = (
            Path(cache_dir) / f"object_field_{cls.cache_key(mesh, object_to_world, resolution, margin)}.npz"
        )
        if path.exists():
            try:
                return cls.load(path)
            except HoigenError:
                pass
        field = cls(mesh, object_to_world, resolution=resolution, margin=margin)
        field.save(path)
        return field
