"""Where a person can sit and lie in a whole room, from its geometry alone: one unsegmented triangle mesh.

Conventions: right-handed, +Y up, metres, the floor at y = 0 (``hoigen.io.room`` brings any file there);
yaw about +Y counter-clockwise seen from above, 0 = facing +Z. Arrays: vertices (V, 3) float, faces
(F, 3) int. A goal is what the annotated furniture has (``goal_finder``): the pelvis position and a
horizontal unit forward (sit: the way the person faces; lie: along the surface, head end -> feet).

Algorithm
1. Surface samples (``room_samples``): every surface point within VERTEX_EDGE / sqrt(3) of one (a
   scan's small triangles: their vertices; a big face: rows of points along its longest edge); samples
   under ``FLOOR_SKIN`` (the floor slab) and over ``TOP`` (the ceiling) are left out of the furniture.
2. One occupancy grid of the room in world axes (RESOLUTION voxels). Wall columns: (x, z) columns
   occupied over ``WALL_FILL`` of the heights up to ``TOP`` (walls, the sides of tall cupboards); they
   stay obstacles but are cut out of the furniture, so a sofa pushed against a wall is a piece of its own.
3. Pieces: the 26-connected components of the rest (a chair touching a table merges with it: the
   headroom test of step 5 still sees the table top). Each piece's faces are those with a sample in it.
4. The piece's own axes: the yaw of its side faces' normals, mod 90 degrees (the area-weighted circular
   mean of 4 yaw), so the 8 headings of goal_finder follow a piece turned by any angle.
5. Per piece, goal_finder's search (``local_goals``) on the room's samples within ``CROP`` of the
   piece, in the piece's axes, with the room's floor: walls, tables and neighbours are in that grid,
   so a seat under a table has no headroom and a seat facing a wall no leg room. Goals whose
   surface is not on the piece (a neighbour inside the crop) are dropped, and so are sits higher than
   ``SEAT_MAX`` (table tops); lie runs on pieces at least ``LIE_MIN_LENGTH`` long.
6. Reachability on a floor map (``FLOOR_CELL`` cells): obstacles are columns with geometry between
   ``FLOOR_SKIN`` and ``BODY_HEIGHT``; the free floor (where there is a floor: samples under
   ``FLOOR_SKIN``, or anywhere for a lone object) shrunk by ``BODY_RADIUS``; its largest 8-connected
   region is the room's walkable floor. A sit needs that floor 0.45-0.9 m ahead of the pelvis, a lie
   0.5-1.2 m to one side.
7. Numbering: the pieces' best goals (goal_finder's suppression, 0.4 m apart) by score, then the
   ones between them (``FILL_RADIUS`` apart), by score; ties by position; 1-based.

Every step is a pure function of the arrays: the same room gives the same affordances, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hoigen.errors import HoigenError
from hoigen.geometry.goal_finder import RESOLUTION, SPECS, grid_from_samples, local_goals

# a triangle with shorter edges lies within VERTEX_EDGE / sqrt(3) = 1.4 cm of a vertex, inside
# goal_finder's 2/3 of a voxel: its vertices cover it
VERTEX_EDGE = 0.025
FLOOR_SKIN = 0.02  # samples lower than this above the floor are the floor
TOP = 2.0  # metres: geometry above belongs to walls, ceilings and lamps, never to a seat
WALL_FILL = 0.85  # a column occupied over this fraction of the heights up to TOP is a wall
CROP = 0.8  # metres of room around a piece in its search grid: backrest, thigh and leg room, lie ends
# ... and its top: a seat's headroom and backrest end by 1.65 m, the head end of a bed is seen below this
CROP_TOP = 1.7
MIN_PIECE_VOXELS = 8  # smaller components are debris (a scan's floaters)
# the highest annotated seat surface of the furniture folder is 0.63 m; dining tables, desks and
# counters are 0.72 m and up: in a room a higher sit surface is a table
SEAT_MAX = 0.68
LIE_MIN_LENGTH = 1.4  # a piece shorter than this along its longer axis holds no lie goal
MAX_GOALS = 8  # per piece and action, as goal_finder
# ... and as many more at least this far from the kept ones: a sofa's seats are anywhere along it,
# its annotated ones 15-30 cm from the finder's best (the train rooms' misses)
FILL_RADIUS = 0.12
FLOOR_CELL = 0.05  # metres, the floor map's cells
BODY_HEIGHT = 1.8  # geometry below this blocks a walking person
BODY_RADIUS = 0.2  # the free floor shrinks by this: where a person's centre can stand
LONE_MARGIN = 1.5  # metres of open floor around a mesh with no floor of its own
MAX_CELLS = 100_000_000  # the room grid's voxels: 25 x 25 m of 2.5 cm voxels up to TOP is 80 million
GRID_OFFSET = 0.37  # the grids start this fraction of a voxel off the geometry's round numbers
SIT_AHEAD = (0.45, 0.9)  # metres ahead of the pelvis where a sitter's approach must be walkable floor
LIE_SIDE = (0.5, 1.2)  # metres to a side of the pelvis where a lier's approach must be


@dataclass(frozen=True)
class Piece:
    """One connected piece of furniture (or several touching ones).

    faces : (K,) int64 indices into the room's faces, ascending: the piece's triangles (its interaction
        target; the rest of the room is its obstacles), but those lying within FLOOR_SKIN of the floor
        (the bottoms of its legs, which belong to the floor).
    yaw : float, radians: the piece's own axes are the world's turned by this about +Y.
    lo, hi : (3,) float64 world bounds of its occupancy.
    """

    faces: np.ndarray
    yaw: float
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True)
class Affordance:
    """One place to sit or lie, in the world frame.

    number : int, 1-based, best first.
    action : "sit" or "lie".
    position : (3,) float64 pelvis position.
    forward : (3,) float64 horizontal unit facing (lie: head -> feet along the surface).
    backrest : bool, a sit with a backrest behind it (which set its facing); False for lie.
    score : float, goal_finder's score (comparable within one action).
    piece : int, index into ``Affordances.pieces``.
    primary : bool, one of its piece's best, well apart (goal_finder's suppression); False: a seat
        between them (a sofa's), numbered after every primary one.
    """

    number: int
    action: str
    position: np.ndarray
    forward: np.ndarray
    backrest: bool
    score: float
    piece: int
    primary: bool

    @property
    def yaw(self) -> float:
        """Heading in radians about +Y, 0 = facing +Z."""
        return float(np.arctan2(self.forward[0], self.forward[2]))


@dataclass(frozen=True)
class FloorMap:
    """The top view: cell (i, k) has centre ``origin + (i, k) * cell`` (world x, z).

    obstacle : (X, Z) bool, geometry between FLOOR_SKIN and BODY_HEIGHT.
    walkable : (X, Z) bool, where a person's centre can stand and reach the room's main floor.
    """

    origin: np.ndarray
    cell: float
    obstacle: np.ndarray
    walkable: np.ndarray

    def _cells(self, xz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell indices (i, k) of (..., 2) world xz points, and whether each is on the map."""
        i = np.rint((xz[..., 0] - self.origin[0]) / self.cell).astype(np.int64)
        k = np.rint((xz[..., 1] - self.origin[1]) / self.cell).astype(np.int64)
        ok = (i >= 0) & (i < self.walkable.shape[0]) & (k >= 0) & (k < self.walkable.shape[1])
        return np.where(ok, i, 0), np.where(ok, k, 0), ok

    def at(self, xz: np.ndarray) -> np.ndarray:
        """``walkable`` at (..., 2) world xz points (False outside the map)."""
        i, k, ok = self._cells(xz)
        return ok & self.walkable[i, k]

    def walk_distance(self, xz: np.ndarray, to: np.ndarray) -> np.ndarray:
        """Metres walked on the walkable floor from the world point ``xz`` (2,) to (..., 2) points:
        from ``xz`` straight to the nearest walkable cell, along the floor (8-connected cells,
        Dijkstra), then straight on to each point from the walkable cell it is in (inf: not on one,
        or not joined to the start)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        cells = np.argwhere(self.walkable)  # (N, 2)
        if not len(cells):
            return np.full(np.shape(to)[:-1], np.inf)
        index = np.full(self.walkable.shape, -1, np.int64)
        index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
        rows, cols, length = [], [], []
        for di, dk in ((1, 0), (0, 1), (1, 1), (1, -1)):  # each edge once; the graph is undirected
            i, k = cells[:, 0] + di, cells[:, 1] + dk
            ok = (i >= 0) & (i < index.shape[0]) & (k >= 0) & (k < index.shape[1])
            j = np.where(ok, index[np.where(ok, i, 0), np.where(ok, k, 0)], -1)
            rows.append(np.flatnonzero(j >= 0))
            cols.append(j[j >= 0])
            length.append(np.full(len(cols[-1]), self.cell * np.hypot(di, dk)))
        n = len(cells)
        graph = coo_matrix((np.concatenate(length), (np.concatenate(rows), np.concatenate(cols))), (n, n))
        centres = self.origin + cells * self.cell  # (N, 2)
        first = int(np.argmin(np.linalg.norm(centres - xz, axis=1)))
        along = dijkstra(graph.tocsr(), directed=False, indices=first)  # (N,)
        along += float(np.linalg.norm(centres[first] - xz))
        i, k, ok = self._cells(np.asarray(to, float))
        j = np.where(ok, index[i, k], -1)
        out = np.where(j >= 0, along[np.maximum(j, 0)], np.inf)
        return out + np.where(
            j >= 0, np.linalg.norm(to - self.origin - np.stack([i, k], -1) * self.cell, axis=-1), 0.0
        )


@dataclass(frozen=True)
class Affordances:
    """Everything found in a room: ``items`` best first (``items[n - 1].number == n``)."""

    items: tuple[Affordance, ...]
    pieces: tuple[Piece, ...]
    floor: FloorMap

    def faces_of(self, a: Affordance) -> np.ndarray:
        """(K,) face indices of the piece ``a`` lies on."""
        return self.pieces[a.piece].faces

    def of(self, action: str) -> list[Affordance]:
        return [a for a in self.items if a.action == action]


# ---------------------------------------------------------------------------------------------- samples
def _subdivision(tri: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of each triangle's uniform subdivision into n^2 similar triangles, but its corners.

    tri : (F, 3, 3) corners, n : (F,) int >= 1. Returns (P, 3) points and (P,) the triangle of each.
    """
    rows = np.repeat(np.arange(len(tri)), n + 1)
    i = _ragged_arange(n + 1)  # row i of a triangle holds n + 1 - i points
    m = n[rows] + 1 - i
    pt_row = np.repeat(np.arange(len(i)), m)
    j = _ragged_arange(m)
    face, i = rows[pt_row], i[pt_row]
    nf = n[face]
    corner = ((i == 0) & ((j == 0) | (j == nf))) | (i == nf)
    face, i, j, nf = face[~corner], i[~corner], j[~corner], nf[~corner]
    p0 = tri[face, 0]
    a, b = (i / nf)[:, None], (j / nf)[:, None]
    return p0 + a * (tri[face, 1] - p0) + b * (tri[face, 2] - p0), face


def _rows(tri: np.ndarray, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points on rows parallel to each triangle's longest edge, but its corners (for slivers).

    tri : (F, 3, 3) corners, step : (F,) the spacing on a row; the rows are half as far apart. Row t
    of m + 1 runs from a + u (c - a) to b + u (c - b), u = t / m, for the longest edge ab and the apex
    c. A point of the triangle is within step / 2 along of a point on the row below it, and a row away
    at most: within step / sqrt(2) of a sample. A sliver (a long trim, a blind's slat) costs its length
    over ``step``, not its length squared as in ``_subdivision``. Returns (P, 3) points and (P,) the
    triangle of each.
    """
    edge = np.linalg.norm(tri[:, [1, 2, 0]] - tri[:, [0, 1, 2]], axis=-1)  # (F, 3): corner i -> i + 1
    first = np.argmax(edge, axis=1)  # the longest edge starts at this corner
    turn = (first[:, None] + np.arange(3)[None]) % 3
    tri = np.take_along_axis(tri, turn[:, :, None], axis=1)
    a, ab, ac = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    length = np.take_along_axis(edge, first[:, None], axis=1)[:, 0]
    height = np.linalg.norm(np.cross(ab, ac), axis=1) / np.maximum(length, 1e-300)
    m = np.maximum(1, np.ceil(2.0 * height / step - 1e-9)).astype(np.int64)
    row_face = np.repeat(np.arange(len(tri)), m + 1)
    t = _ragged_arange(m + 1)
    u = t / m[row_face]
    k = np.ceil(length[row_face] * (1.0 - u) / step[row_face] - 1e-9).clip(0).astype(np.int64)
    pt_row = np.repeat(np.arange(len(t)), k + 1)
    j = _ragged_arange(k + 1)
    face, t, u, k = row_face[pt_row], t[pt_row], u[pt_row], k[pt_row]
    corner = ((t == 0) & ((j == 0) | (j == k))) | (t == m[face])
    face, u, w = face[~corner], u[~corner], (j / np.maximum(k, 1))[~corner]
    return a[face] + u[:, None] * ac[face] + (w * (1.0 - u))[:, None] * ab[face], face


def _ragged_arange(counts: np.ndarray) -> np.ndarray:
    """[0..c0-1, 0..c1-1, ...] for integer counts (K,)."""
    starts = np.cumsum(counts) - counts
    return np.arange(int(counts.sum())) - np.repeat(starts, counts)


def room_samples(vertices: np.ndarray, faces: np.ndarray, edge: float = VERTEX_EDGE):
    """(P, 3) surface samples and (P,) int64 the face of each (a vertex: one face using it).

    Every surface point lies within edge / sqrt(3) of a sample (1.4 cm by default, inside goal_finder's
    2/3 of a voxel). A face with sides up to ``edge`` gives its vertices, one up to 2 ``edge`` its edge
    midpoints too (a scan's small triangles: their shared vertices); a larger one the corners of its
    split into similar triangles with sides of at most ``edge`` (about one sample per 2.7 square
    centimetres), or rows along its longest edge where they are fewer (``_rows``: slivers). The floor
    (faces within FLOOR_SKIN of y = 0) only feeds the floor map, at FLOOR_CELL; what lies under it, or
    wholly above TOP (a ceiling), gives nothing.
    """
    tri = vertices[faces]  # (F, 3, 3)
    longest = np.linalg.norm(tri[:, [1, 2, 0]] - tri[:, [2, 0, 1]], axis=-1).max(axis=1)
    y1 = tri[..., 1].max(axis=1)
    keep = (y1 >= -FLOOR_SKIN) & (tri[..., 1].min(axis=1) <= TOP)
    vface = np.full(len(vertices), -1, np.int64)
    vface[faces[keep].ravel()] = np.repeat(np.flatnonzero(keep), 3)  # one of the faces using each
    used = np.flatnonzero(vface >= 0)
    step = np.where(y1 < FLOOR_SKIN, FLOOR_CELL, edge)
    n = np.maximum(1, np.ceil(longest / step - 1e-9)).astype(np.int64)
    # n = 2 (most of a dense mesh's faces): the edge midpoints, without the general path's bookkeeping
    two = np.flatnonzero(keep & (n == 2))
    mids = 0.5 * (tri[two] + tri[two][:, [1, 2, 0]])  # (K, 3, 3)
    # larger faces: the finer of n^2 similar triangles and rows along the longest edge (slivers)
    big = np.flatnonzero(keep & (n > 2))
    along = np.sqrt(2.0) * step[big] / np.sqrt(3.0)  # the rows' spacing for the same farthest point
    tb, lb, nb = tri[big], longest[big], n[big]
    area2 = np.linalg.norm(np.cross(tb[:, 1] - tb[:, 0], tb[:, 2] - tb[:, 0]), axis=1)
    n_rows = (2.0 * area2 / (np.maximum(lb, 1e-300) * along) + 2.0) * (0.5 * lb / along + 1.0)  # about
    sliver = n_rows < 0.5 * (nb + 1) * (nb + 2)  # fewer points in rows than in the similar triangles
    thin, fat = big[sliver], big[~sliver]
    p_fat, f_fat = _subdivision(tri[fat], n[fat])
    p_thin, f_thin = _rows(tri[thin], along[sliver])
    return (
        np.concatenate([vertices[used], mids.reshape(-1, 3), p_fat, p_thin]),
        np.concatenate([vface[used], np.repeat(two, 3), fat[f_fat], thin[f_thin]]),
    )


# ---------------------------------------------------------------------------------------------- pieces
def _piece_yaw(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Yaw (radians, in [-pi/4, pi/4)) of a piece's axes from its faces' horizontal normals."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (K, 3), length = 2 area
    w = np.hypot(n[:, 0], n[:, 2])  # area times the horizontal part: the side faces weigh
    phi = np.arctan2(n[:, 0], n[:, 2])
    z = np.sum(w * np.exp(4j * phi))
    return float(np.angle(z) / 4) if abs(z) > 1e-12 else 0.0


def _floor_map(pts: np.ndarray) -> FloorMap:
    """The floor map around the samples (LONE_MARGIN beyond them): obstacles, and the walkable main floor.

    The floor is where samples lie within FLOOR_SKIN of y = 0; a mesh with less than a square metre of
    it outside the obstacles (a lone chair, a sofa's flat bottom) stands on open floor everywhere.
    """
    lo = pts[:, [0, 2]].min(axis=0) - LONE_MARGIN
    shape = tuple(np.floor((pts[:, [0, 2]].max(axis=0) + LONE_MARGIN - lo) / FLOOR_CELL + 1.5).astype(int))
    idx = np.floor((pts[:, [0, 2]] - lo) / FLOOR_CELL + 0.5).astype(np.int64)
    y = pts[:, 1]
    obstacle = np.zeros(shape, bool)
    block = (y >= FLOOR_SKIN) & (y <= BODY_HEIGHT)
    obstacle[idx[block, 0], idx[block, 1]] = True
    floor = np.zeros(shape, bool)
    on = np.abs(y) < FLOOR_SKIN
    floor[idx[on, 0], idx[on, 1]] = True
    floor = ndimage.binary_closing(floor, iterations=2)  # a scan's holes in the floor
    if np.count_nonzero(floor & ~obstacle) * FLOOR_CELL**2 < 1.0:
        floor = np.ones(shape, bool)
    r = int(np.ceil(BODY_RADIUS / FLOOR_CELL))
    disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r
    free = ndimage.binary_erosion(floor & ~obstacle, structure=disk, border_value=0)
    labels, n = ndimage.label(free, structure=np.ones((3, 3), bool))
    walkable = free
    if n > 1:
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        sizes[0] = 0
        walkable = labels == int(np.argmax(sizes))
    return FloorMap(lo.astype(np.float64), FLOOR_CELL, obstacle, walkable)


def approach_points(pos: np.ndarray, fwd: np.ndarray, action: str) -> np.ndarray:
    """(K, T, 2) world xz points a person stands on before sitting (SIT_AHEAD ahead of each of the (K, 3)
    pelvis goals) or lying (LIE_SIDE to either side)."""
    xz, d = pos[:, [0, 2]], fwd[:, [0, 2]]
    if action == "sit":
        t = np.linspace(*SIT_AHEAD, 10)
        return xz[:, None] + t[None, :, None] * d[:, None]
    t = np.linspace(*LIE_SIDE, 8)
    n = np.stack([-d[:, 1], d[:, 0]], axis=-1)
    return xz[:, None] + np.concatenate([t, -t])[None, :, None] * n[:, None]


def _reachable(floor: FloorMap, pos: np.ndarray, fwd: np.ndarray, action: str) -> np.ndarray:
    """(K,) whether each goal's approach (ahead for sit, to a side for lie) is on the walkable floor."""
    return floor.at(approach_points(pos, fwd, action)).any(axis=1)


# ---------------------------------------------------------------------------------------------- search
def find_affordances(vertices, faces) -> Affordances:
    """Seats and lying surfaces of a room (or of one piece of furniture) from its geometry alone.

    Parameters
    ----------
    vertices : (V, 3) float, world frame (+Y up, metres, floor at y = 0).
    faces : (F, 3) int.

    Returns
    -------
    Affordances
        Its ``items`` best first (maybe none), the ``pieces`` they lie on and the floor map.

    Raises
    ------
    HoigenError
        When nothing stands above the floor, or the room's grid would pass ``MAX_CELLS``.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    pts, pface = room_samples(vertices, faces)
    # 1. the room's grid in world axes (above the floor skin, up to TOP)
    lo = pts.min(axis=0) - GRID_OFFSET * RESOLUTION
    lo[1] = FLOOR_SKIN
    idx = np.floor((pts - lo) / RESOLUTION).astype(np.int64)
    ny = int(np.ceil((TOP - FLOOR_SKIN) / RESOLUTION))
    shape = (int(idx[:, 0].max()) + 1, ny, int(idx[:, 2].max()) + 1)
    if shape[0] * shape[1] * shape[2] > MAX_CELLS:
        raise HoigenError(
            f"the room is too large to search ({shape[0] * RESOLUTION:.0f} x {shape[2] * RESOLUTION:.0f} m)"
        )
    inside = (idx[:, 1] >= 0) & (idx[:, 1] < ny)
    occ = np.zeros(shape, bool)
    occ[idx[inside, 0], idx[inside, 1], idx[inside, 2]] = True
    if not occ.any():
        raise HoigenError("nothing stands above the floor (no furniture to sit or lie on)")
    # 2. walls out of the furniture; 3. the pieces
    wall = np.count_nonzero(occ, axis=1) >= WALL_FILL * ny  # (X, Z)
    labels, n = ndimage.label(occ & ~wall[:, None, :], structure=np.ones((3, 3, 3), bool))
    sample_label = np.zeros(len(pts), np.int64)
    sample_label[inside] = labels[idx[inside, 0], idx[inside, 1], idx[inside, 2]]
    face_label = np.zeros(len(faces), np.int64)
    on = sample_label > 0
    face_label[pface[on]] = sample_label[on]  # a face across two pieces goes to one of them
    by_label = np.argsort(face_label, kind="stable")
    face_start = np.searchsorted(face_label[by_label], np.arange(n + 2))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    # the floor map (step 6); a 1 m tile index of the samples, for the crops
    floor = _floor_map(pts)
    keep = (pts[:, 1] >= FLOOR_SKIN) & (pts[:, 1] <= CROP_TOP)
    cpts = pts[keep]
    tile = np.floor(cpts[:, [0, 2]] - lo[[0, 2]]).astype(np.int64)  # 1 m tiles
    ntz = int(tile[:, 1].max()) + 1
    tid = tile[:, 0] * ntz + tile[:, 1]
    order = np.argsort(tid, kind="stable")
    cpts, tid = cpts[order], tid[order]
    found = []  # (not primary, action, score, pos, fwd, backrest, piece index)
    pieces: list[Piece] = []
    objs = ndimage.find_objects(labels)
    for lab in range(1, n + 1):
        if sizes[lab] < MIN_PIECE_VOXELS:
            continue
        sl = objs[lab - 1]
        p_lo = lo + np.array([s.start for s in sl]) * RESOLUTION
        p_hi = lo + np.array([s.stop for s in sl]) * RESOLUTION
        pf = by_label[face_start[lab] : face_start[lab + 1]]
        yaw = _piece_yaw(vertices, faces[pf]) if len(pf) else 0.0
        pieces.append(Piece(pf, yaw, p_lo, p_hi))
        k = len(pieces) - 1
        if p_lo[1] > SPECS["sit"].max_height or p_hi[1] < SPECS["lie"].min_height:  # no usable height
            continue
        # 5. the crop around the piece, in its axes (local = R^T (p - c), floor at local y = 0)
        t0 = np.floor(p_lo[[0, 2]] - CROP - lo[[0, 2]]).astype(int)
        t1 = np.floor(p_hi[[0, 2]] + CROP - lo[[0, 2]]).astype(int)
        ids = [a * ntz + b for a in range(max(t0[0], 0), t1[0] + 1) for b in range(max(t0[1], 0), t1[1] + 1)]
        starts = np.searchsorted(tid, ids, "left")
        stops = np.searchsorted(tid, ids, "right")
        sel = np.concatenate([np.arange(a, b) for a, b in zip(starts, stops, strict=True)])
        near = cpts[sel]
        near = near[
            np.all(near[:, [0, 2]] >= p_lo[[0, 2]] - CROP, axis=1)
            & np.all(near[:, [0, 2]] <= p_hi[[0, 2]] + CROP, axis=1)
        ]
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # yaw about +Y (local -> world)
        centre = np.array([0.5 * (p_lo[0] + p_hi[0]), 0.0, 0.5 * (p_lo[2] + p_hi[2])])
        local = (near - centre) @ rot  # R^T (p - c)
        voxels = np.argwhere(labels[sl] == lab) * RESOLUTION + p_lo  # the piece's voxel corners
        piece_local = (voxels - centre) @ rot
        extent = piece_local.max(axis=0) - piece_local.min(axis=0) + RESOLUTION
        # the grid's corner from the crop's box (its corners in the piece's axes) and the floor, not from
        # the samples: a sample on the crop's edge comes and goes with a file's last digit and would
        # shift every voxel of the grid
        xs, zs = (p_lo[0] - CROP, p_hi[0] + CROP), (p_lo[2] - CROP, p_hi[2] + CROP)
        box = np.array([[x, 0.0, z] for x in xs for z in zs])  # (4, 3) world
        g_lo = ((box - centre) @ rot).min(axis=0) - GRID_OFFSET * RESOLUTION
        grid = grid_from_samples(local, g_lo, 0.0)
        for action in ("sit", "lie"):
            if action == "lie" and max(extent[0], extent[2]) < LIE_MIN_LENGTH:
                continue
            with np.errstate(invalid="ignore"):  # a surface past the search's reach: inf - inf, dropped
                pos, fwd, score, back, primary = local_goals(grid, action, MAX_GOALS, FILL_RADIUS, deep=True)
            if not len(pos):
                continue
            pos, fwd = pos @ rot.T + centre, fwd @ rot.T
            fwd[:, 1] = 0.0
            fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
            ok = _on_piece(labels, lo, pos, action, lab) & _reachable(floor, pos, fwd, action)
            if action == "sit":
                ok &= pos[:, 1] - SPECS["sit"].pelvis_above <= SEAT_MAX
            found += [
                (not primary[i], action, score[i], pos[i], fwd[i], bool(back[i] >= 0.5), k)
                for i in np.flatnonzero(ok)
            ]
    # 7. best first, ties by position: the numbering is a function of the room
    found.sort(key=lambda f: (f[0], -f[2], f[1], *np.round(f[3], 6)))
    items = tuple(
        Affordance(i + 1, a, p, d, b, float(s), k, not fill)
        for i, (fill, a, s, p, d, b, k) in enumerate(found)
    )
    return Affordances(items, tuple(pieces), floor)


def _on_piece(labels: np.ndarray, lo: np.ndarray, pos: np.ndarray, action: str, lab: int) -> np.ndarray:
    """(K,) whether the surface under each pelvis (within a voxel around) belongs to piece ``lab``."""
    surface = pos - np.array([0.0, SPECS[action].pelvis_above, 0.0])
    base = np.floor((surface - lo) / RESOLUTION).astype(np.int64)
    off = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    q = base[:, None] + off[None]  # (K, 27, 3)
    ok = np.all((q >= 0) & (q < labels.shape), axis=-1)
    q = np.where(ok[..., None], q, 0)
    return np.any(ok & (labels[q[..., 0], q[..., 1], q[..., 2]] == lab), axis=1)
