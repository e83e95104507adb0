"""Several placed objects sensed as one: the field the chain reads in a scene.

A ``SceneField`` answers the questions the chain asks an ``ObjectField`` (signed distance, inside,
sphere occupancy for the cylinder sensor) for the union of the scene's objects, while the object
grid (the 8x8x8 box grid of method_spec 1.7, which describes one object) and the object frame come
from the current target. So the motion stage senses every object around the body, as the paper's
cluttered-scene demo does, and its object grid stays the one of the object it interacts with.

Conventions as ``hoigen.geometry.object_field``: +Y up, metres, SDF positive inside; the union's
signed distance is the maximum of the objects' (inside any = inside the union).
"""

from __future__ import annotations

import numpy as np

from hoigen.geometry.object_field import ObjectField


class SceneField:
    """The union of ``fields`` (one per object, same order as ``names``), targeting one of them."""

    def __init__(
        self, fields: list[ObjectField], names: list[str], target: int = 0, floor: FloorMap | None = None
    ):
        if not fields or len(fields) != len(names):
            raise ValueError("need one field per name, at least one")
        self.fields, self.names, self.target = list(fields), list(names), int(target)
        self.floor = floor  # the scene's FloorMap (path planning), shared by every target
        t = self.fields[self.target]
        # the object grid and the object frame are the target's (see the module docstring)
        self.grid_centres_world = t.grid_centres_world
        self.grid_occupancy = t.grid_occupancy
        self.local_to_world, self.box_min, self.box_max = t.local_to_world, t.box_min, t.box_max
        self.world_to_local = t.world_to_local

    def targeting(self, name: str) -> SceneField:
        """The same scene with ``name`` as the target."""
        return SceneField(self.fields, self.names, self.names.index(name), self.floor)

    @property
    def target_field(self) -> ObjectField:
        return self.fields[self.target]

    def others(self) -> list[ObjectField]:
        """Every object but the target (the obstacles of the current task)."""
        return [f for i, f in enumerate(self.fields) if i != self.target]

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world -> (...,) union signed distance (max over objects; + inside)."""
        return np.max([f.signed_distance(points) for f in self.fields], axis=0)

    def depth_near(self, points: np.ndarray, pad: float) -> np.ndarray:
        """(T, P, 3) world points in T groups -> (T, P) the union's ``signed_distance`` near some
        object, -inf beyond every object's box grown by ``pad`` (``ObjectField.depth_near``)."""
        bounds = (points.min(1), points.max(1))
        return np.max([f.depth_near(points, pad, bounds) for f in self.fields], axis=0)

    def distance(self, points: np.ndarray) -> np.ndarray:
        return np.maximum(0.0, -self.signed_distance(points))

    def inside(self, points: np.ndarray) -> np.ndarray:
        return self.signed_distance(points) > 0

    def sphere_occupancy(self, frames_to_world: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
        """(T, P) occupancy of the union: the largest over objects (each 1 - d / radius, clipped)."""
        out = None
        for f in self.fields:
            occ = f.sphere_occupancy(frames_to_world, centres, radius)
            out = occ if out is None else np.maximum(out, occ)
        return out


class FloorMap:
    """Which floor cells each object blocks: solid within ``cell`` of a point 5 cm-1.6 m above the
    cell (the heights a walking body occupies), on a ``cell``-metre grid over the scene.

    ``blocked(exclude, radius)`` is the union, grown by a body radius, for path planning and
    collision checks; cell (i, j) is the floor point ``lo + cell * (i, j)`` (x, z).
    """

    HEIGHTS = np.linspace(0.05, 1.6, 8)

    def __init__(self, fields: list[ObjectField], lo: np.ndarray, hi: np.ndarray, cell: float = 0.05):
        self.lo, self.cell = np.asarray(lo, float), float(cell)
        self.shape = tuple(int(v) for v in np.ceil((np.asarray(hi) - self.lo) / cell).astype(int) + 1)
        self.solid = np.zeros((len(fields),) + self.shape, bool)  # (O, nx, nz)
        for k, f in enumerate(fields):
            (i0, j0), (i1, j1) = self._cell_range(f)
            xs = self.lo[0] + cell * np.arange(i0, i1)
            zs = self.lo[1] + cell * np.arange(j0, j1)
            gy, gx, gz = np.meshgrid(self.HEIGHTS, xs, zs, indexing="ij")  # (8, ni, nj) each
            pts = np.stack([gx, gy, gz], axis=-1)
            near = f.signed_distance(pts) > -cell  # (8, ni, nj): solid, or within a cell of it
            self.solid[k, i0:i1, j0:j1] = near.any(0)
        self._grown: dict = {}

    def _cell_range(self, f: ObjectField) -> tuple[tuple[int, int], tuple[int, int]]:
        """Index ranges [lo, hi) of the cells under the object's box (grown by a cell)."""
        lo, hi = f.world_floor_box()
        a = np.floor((lo - self.lo) / self.cell).astype(int) - 1
        b = np.ceil((hi - self.lo) / self.cell).astype(int) + 2
        a, b = np.clip(a, 0, self.shape), np.clip(b, 0, self.shape)
        return (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))

    def blocked(self, exclude: int | None = None, radius: float = 0.3, only: int | None = None) -> np.ndarray:
        """(nx, nz) bool: the objects but ``exclude`` (or ``only`` that one), grown by ``radius`` metres."""
        key = (exclude, only, round(radius, 4))
        if key not in self._grown:
            from scipy.ndimage import binary_dilation

            keep = [only] if only is not None else [k for k in range(len(self.solid)) if k != exclude]
            solid = self.solid[keep].any(0) if keep else np.zeros(self.shape, bool)
            r = int(np.ceil(radius / self.cell))
            disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r
            self._grown[key] = binary_dilation(solid, disk) if r > 0 else solid
        return self._grown[key]

    def pieces(self, radius: float = 0.3) -> np.ndarray:
        """(nx, nz) int: the connected pieces of floor free of every object grown by ``radius``
        (0 = blocked), labelled once per radius."""
        key = ("pieces", round(radius, 4))
        if key not in self._grown:
            from scipy.ndimage import label

            self._grown[key] = label(~self.blocked(None, radius))[0]
        return self._grown[key]

    def owner(self, xz: np.ndarray) -> int | None:
        """The object under a floor point (its solid footprint, else the nearest within 0.3 m)."""
        c = self.cell_of(xz)
        for radius in (0.0, 0.3):
            for k in range(len(self.solid)):
                if self.blocked(only=k, radius=radius)[c]:
                    return k
        return None

    def cell_of(self, xz: np.ndarray) -> tuple[int, int]:
        c = np.clip(
            np.round((np.asarray(xz, float) - self.lo) / self.cell).astype(int), 0, np.array(self.shape) - 1
        )
        return int(c[0]), int(c[1])

    def hits(self, blocked: np.ndarray, xz: np.ndarray) -> np.ndarray:
        """(P,) bool: whether floor points (P, 2) fall on blocked cells (outside the map: free)."""
        return self.lookup(blocked, xz, False)

    def lookup(self, table: np.ndarray, xz: np.ndarray, outside) -> np.ndarray:
        """(P, ...) the values of a per-cell (nx, nz, ...) ``table`` at floor points (P, 2), ``outside``
        where a point is off the map."""
        idx = np.round((np.asarray(xz, float).reshape(-1, 2) - self.lo) / self.cell).astype(int)
        inside = np.all((idx >= 0) & (idx < np.array(self.shape)), axis=1)
        out = np.full((len(idx),) + table.shape[2:], outside, dtype=table.dtype)
        out[inside] = table[idx[inside, 0], idx[inside, 1]]
        return out
