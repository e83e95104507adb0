"""Geometric sit / lie goals on any furniture mesh: where the pelvis goes and which way the person faces.

The baseline (and fallback) for the learned GoalNet of method_spec 1.11: the same output, a pelvis
position and a horizontal forward, found from the geometry alone.

Conventions: right-handed, +Y up, metres; 4x4 matrices act on column vectors; yaw about +Y
counter-clockwise seen from above, 0 = facing +Z, so a heading ``yaw`` is the direction
(sin yaw, 0, cos yaw). Occupancy is a boolean voxel grid of the object's surface shell (from an
``ObjectField``: voxels with signed distance > -res/2, i.e. the shell and the solid; SDF positive inside).

Frames, as ``ObjectField``: the mesh vertices are in the world frame and the rigid part of
``object_to_world`` defines the object's local frame (None = the mesh's own axes). The search runs in the
local frame; its axes give the candidate facing directions (every 45 degrees); the floor is the lowest
point of the object. Goals are returned in the world frame.

For a lie goal the forward is SAMP's convention: along the lying surface's long axis, from the head end
(the end with a headboard / taller geometry, else the higher pillow end) toward the feet.

Algorithm
1. Occupancy in the local frame: surface samples binned into 2.5 cm voxels (or the given field's grid).
2. Seat height map H(x, z): per column the highest upward-facing surface (an occupied voxel with a free
   one above it) at a plausible height above the floor (sit 0.18-0.85 m, lie 0.15-0.8 m) with free space
   above it (sit 0.5 m, lie 0.4 m); a 5-cell grey closing fills cushion seams and slat gaps.
3. Footprint support: the fraction of a pelvis footprint (sit 0.28 x 0.28 m; lie 1.5 x 0.6 m along x or
   z) around a cell whose surface lies within 6 (lie 8) cm of the cell's height; >= 80 % makes a candidate
   (every second cell).
4. Sit, per candidate and each of 8 headings d: the distance e to the seat's front edge along d and k to
   its back end (the surface stops or steps), the backrest fraction b (lines behind the back end with
   geometry 0.18-0.8 m above the seat, counted when within 0.65 m of the pelvis); the pelvis moves
   along d to a setback s from the front edge: min(D/2, 0.3 m) with D = e + k the seat depth, or the
   centre (up to 0.42 m) of a backless top at most 0.9 m deep (tables, stools), or 0.15 m in front of
   the back end (up to 0.42 m) of a single seat with a backrest (under 0.8 m across: chairs,
   armchairs; people sit back in them). There the thigh space (0.08-0.45 m above the seat, up to
   0.35 m past the edge) must be free, with no wall right past the edge. Score = 1 + b - blocked
   thigh / leg space - 1.5 x the feet's space taken (up to 0.45 m past the edge, 0.24 m aside:
   another seat's front, the inner corner of an L-sofa) - off the 0.45 m seat height - less than
   0.2 m room to the sides - off-centre - shallow (< 0.4 m) - up to 0.5 for a seat much deeper than
   wide (a bench or step along its length: the shins have nowhere to hang) - 0.7 for diagonals (1.7
   on a backless seat) - 1 when oblique to the front edge (a 45-degree neighbour leaves the seat as
   soon) - 1 for a seat facing away from the floor its object wraps round (an L- or U-shaped sofa's
   inner floor: a chaise's end) + 0.3 for a backless seat facing the open floor in front of the
   backrest seats (a sofa's chaise).
5. Lie, per candidate and axis: the run of the surface along the axis (>= 1.45 m) and across it
   (>= 0.5 m); the pelvis goes to the centre of both, shifted 0.1 m toward the head end; when the head
   end is unclear the reverse heading is offered too, with a lower score. An axis shorter than the
   run across it (lying across a bed) loses up to 1.
6. The pelvis is ``pelvis_above`` over the surface (data medians: 0.10 m sit, 0.056 m lie); non-maximum
   suppression keeps goals >= 0.4 m apart unless their headings differ by 45 degrees or more;
   alternatives scoring <= 0 are dropped; best first.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull

from hoigen.errors import HoigenError
from hoigen.geometry.object_field import ObjectField, rigid_part, sample_triangles

RESOLUTION = 0.025  # voxel edge of the occupancy built from a mesh, metres
CLOSING = 5  # cells of the grey closing of the seat height map
NMS_RADIUS = 0.4  # goals closer than this (and with headings < NMS_ANGLE apart) are duplicates
NMS_ANGLE = np.deg2rad(45.0) - 1e-6
NEAREST_BLOCK = 2048  # rows of a nearest-point search at a time (2048 x K distances)
SETBACK = 0.3  # pelvis distance from the seat's front edge, at most ...
MAX_SETBACK = 0.42  # ... except on a small backless top (table, stool): its centre, up to this
SMALL_TOP = 0.9  # seat depth of a small top, at most
# m behind the seat's back end where a backrest is looked for: every voxel's width, since a thin panel
# (a plastic chair's 2 cm back) standing right at the seat's end fell between samples 0.1 m apart
BEHIND = np.arange(0.0, 0.3001, 0.025)
BACKREST_REACH = 0.65  # a backrest further behind the pelvis gives no support
ROOM_BONUS = 0.3  # score of a backless seat facing the open floor of the backrest seats
# the SAMP annotations of deep armchairs put the pelvis 0.12-0.2 m in front of the backrest, 0.15-0.24 m
# behind the finder's (the room benchmark's train rooms): the room search also offers that seat
DEEP_BACK = 0.15
# a seat narrower than this across (armrest to armrest, or a chair's edges) is one person's: on the
# train objects the annotated pelvis sits 0.13-0.19 m in front of a chair's or an armchair's back
# end (median per category; the seat at most 0.63 m wide on 9 in 10), 0.31-0.39 m on sofas (1.2 m
# or wider); the finder's middle of the seat was 7-10 cm too far forward on those (the lean then
# reached the backrest only at -30 to -45 degrees)
SINGLE_SEAT = 0.8
THIGHS = np.array([0.1, 0.2, 0.3, 0.35])  # m ahead of the pelvis: where the thighs rest on a seat
THIGH_RISE = 0.01  # m: a seat rising more than this under the thighs is not sat back on
# where the feet go (m past the seat's front edge, m aside: the SAMP clips' seated feet are 0.15 m
# aside of the pelvis at the median, 0.30 m at the 90th percentile) no other seat may stand. The
# check counts geometry from the legs' floor up to FEET_TOP over the seat, so the top of another seat
# counts (the occupancy is a shell: a sofa's base is hollow). It finds the inner corner of an L-sofa
# sat facing along one wing, the feet in the other's front (ankles 8.7 cm in it, hold penetration
# 100 %); the SAMP annotations sit there diagonally or not at all. At a penalty of 1.0 the goals
# offered on the 100 train sit objects (tables aside) faced more than 23.5 degrees off the nearest
# annotation on 2.5 % of samples (3.7 % without), at 1.5 on 2.1 %; only L-sofas' goals changed, and
# the seats it took out on the 8 looked at were at inner corners
FEET_AHEAD = np.array([0.15, 0.3, 0.45])
FEET_ACROSS = np.array([-0.24, -0.12, 0.0, 0.12, 0.24])
FEET_TOP = 0.03
FEET_PENALTY = 1.5
LIE_HEAD_SHIFT = 0.1  # pelvis shift from the centre of the lying surface toward the head
# a person lies along a surface's length, never across it: on a 1.64 x 2.22 m double bed the across
# lie scored 1.85 against 2.1 and went to half the samples (feet over the edge). An axis shorter than
# the width across it loses up to ACROSS_PENALTY, in full when the width is ACROSS_RAMP longer
ACROSS_PENALTY, ACROSS_RAMP = 1.0, 0.2
# ... nor across a headboard's axis: on a 1.82 x 1.97 m train double bed the across lie (open at both
# ends) scored 1.94 against 2.14 along it and went to half the samples. An end whose probed cells
# beyond it hold tall geometry (0.15-1.5 m over the surface) on a fraction HEADBOARD more than the
# other end's has a headboard; an end with less than OPEN_END of it is open. Where a lie along one
# axis has a headboard, a lie along the other axis open at both ends loses ACROSS_PENALTY
HEADBOARD, OPEN_END = 0.3, 0.05
# a seat that runs on ahead further than it is wide by more than LONG_SLACK (a bench or an aerobic
# step along its length) leaves the shins no room to hang: the feet end up under the seat. The SAMP
# clips sit across such a step (8 of 8 reebokstep clips face across it); the heading loses up to
# LONG_PENALTY, in full LONG_RAMP beyond the slack
LONG_SLACK, LONG_RAMP, LONG_PENALTY = 0.35, 0.3, 0.5
# nobody sits on a backless top facing its corner: none of the 64 annotated table seats is diagonal,
# and all 8 diagonal goals the finder offered on the 13 train tables were wrong (the legs hang over
# a corner). A diagonal heading with no backrest loses this much more
BACKLESS_DIAGONAL = 1.0
# ... and a diagonal heading at all loses DIAGONAL: of the 37 diagonal goals offered on the 118 train
# objects (the inner corners of L-sofas, an armchair's corners), 19 faced 45 degrees off every
# annotated seat near them (half the train L-sofas annotate no diagonal seat). At 0.2 the offered
# goals faced more than 23.5 degrees off on 10.8 % of the train L-sofas' samples, at 0.7 on 7.0 %
DIAGONAL = 0.7
# an object whose footprint wraps round open floor (an L- or U-shaped sofa) is sat on facing that floor:
# every SAMP L-sofa annotates its chaise's seats facing across it, into the L, and none facing out of
# the chaise's end, which the finder offered (a backrest or a corner block behind it) on 11 of the 38
# train L-sofas. The floor is its footprint's convex hull less the footprint, opened by a POCKET_OPEN
# disk (no slivers between legs or along a rounded arm), at least POCKET_AREA; a seat whose line ahead
# (up to POCKET_REACH) never crosses it loses POCKET_PENALTY (0.5 and 1.0 measured the same on the train
# L-sofas; 1.0 keeps a 2.0 seat out of the goals offered, 0.75 of the best). With DIAGONAL, their offered
# goals faced more than 23.5 degrees off on 1.8 % of samples
POCKET_OPEN, POCKET_AREA, POCKET_REACH, POCKET_PENALTY = 0.3, 0.25, 1.0, 1.0


@dataclass(frozen=True)
class SurfaceSpec:
    """What makes a surface usable for one action (heights above the floor, metres)."""

    min_height: float
    max_height: float
    clearance: float  # free height above the surface
    length: float  # footprint along the facing axis
    width: float  # footprint across it
    tolerance: float  # surface height deviation allowed within the footprint / along the seat
    min_support: float  # fraction of footprint cells on the surface
    pelvis_above: float  # pelvis height above the surface
    preferred_height: float  # seat height of the best score


SPECS = {
    "sit": SurfaceSpec(0.18, 0.85, 0.5, 0.28, 0.28, 0.06, 0.8, 0.10, 0.45),
    "lie": SurfaceSpec(0.15, 0.8, 0.4, 1.5, 0.6, 0.08, 0.8, 0.056, 0.5),
}


@dataclass(frozen=True)
class Goal:
    """One pelvis goal in the world frame.

    Attributes
    ----------
    position : (3,) float64 pelvis position.
    forward : (3,) float64 unit horizontal facing direction (lie: along the surface, head -> feet).
    score : float, higher is better (comparable within one call).
    action : "sit" or "lie".
    """

    position: np.ndarray
    forward: np.ndarray
    score: float
    action: str

    @property
    def yaw(self) -> float:
        """Heading in radians about +Y, 0 = facing +Z."""
        return float(np.arctan2(self.forward[0], self.forward[2]))


# ---------------------------------------------------------------------------------------------- occupancy
class _Grid:
    """Occupancy (X, Y, Z) bool of the local frame; voxel (i, j, k) has centre ``c0 + (i, j, k) * res``."""

    def __init__(self, occ: np.ndarray, c0: np.ndarray, res: float, floor: float):
        self.occ, self.c0, self.res, self.floor = occ, np.asarray(c0, float), float(res), float(floor)
        x, y, z = occ.shape
        self.cum = np.zeros((x, y + 1, z), np.int32)  # (X, Y+1, Z) occupied voxels below index j
        np.cumsum(occ, axis=1, out=self.cum[:, 1:])

    def column(self, xz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Column indices (i, k) of (..., 2) local xz points and whether they lie in the grid."""
        i = np.rint((xz[..., 0] - self.c0[0]) / self.res).astype(np.int64)
        k = np.rint((xz[..., 1] - self.c0[2]) / self.res).astype(np.int64)
        ok = (i >= 0) & (i < self.occ.shape[0]) & (k >= 0) & (k < self.occ.shape[2])
        return np.where(ok, i, 0), np.where(ok, k, 0), ok

    def count(self, xz: np.ndarray, y0, y1) -> np.ndarray:
        """Occupied voxels with centres in [y0, y1] (local heights) in the columns at (..., 2) xz."""
        i, k, ok = self.column(xz)
        ny = self.occ.shape[1]
        j0 = np.clip(np.ceil((np.asarray(y0) - self.c0[1]) / self.res - 1e-9), 0, ny).astype(np.int64)
        j1 = np.clip(np.floor((np.asarray(y1) - self.c0[1]) / self.res + 1e-9) + 1, 0, ny).astype(np.int64)
        j0, j1 = np.broadcast_to(j0, i.shape), np.broadcast_to(j1, i.shape)
        n = self.cum[i, np.maximum(j1, j0), k] - self.cum[i, j0, k]
        return np.where(ok, n, 0)

    def lookup(self, table: np.ndarray, xz: np.ndarray) -> np.ndarray:
        """Values of a per-column (X, Z) float table at (..., 2) xz; NaN outside the grid."""
        i, k, ok = self.column(xz)
        return np.where(ok, table[i, k], np.nan)

    def xz_of(self, i: np.ndarray, k: np.ndarray) -> np.ndarray:
        return np.stack([self.c0[0] + i * self.res, self.c0[2] + k * self.res], axis=-1)


def grid_from_samples(points: np.ndarray, lo: np.ndarray, floor: float) -> _Grid:
    """The occupancy of (P, 3) local surface samples (spacing at most RESOLUTION / 3) binned into
    RESOLUTION voxels from the corner ``lo`` (3,) (at most the samples' minimum), two free voxels of
    padding around; ``floor`` is the local height of the floor the heights are measured from."""
    pad = 2
    idx = np.floor((points - lo) / RESOLUTION).astype(np.int64) + pad
    occ = np.zeros(tuple(idx.max(axis=0) + pad + 1), bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return _Grid(occ, lo + (0.5 - pad) * RESOLUTION, RESOLUTION, floor)


def _grid_from_mesh(vertices_local: np.ndarray, faces: np.ndarray) -> _Grid:
    # 1. surface samples (every surface point within 2/3 of a voxel of one), 2. bin them; the floor is
    #    the object's lowest point
    pts, _ = sample_triangles(vertices_local[faces], RESOLUTION / 3)
    lo = vertices_local[np.unique(faces)].min(axis=0)
    return grid_from_samples(pts, lo, lo[1])


def _grid_from_field(field: ObjectField) -> _Grid:
    occ = field.sdf > -0.5 * field.resolution
    return _Grid(occ, field.origin, field.resolution, field.box_min[1])


# ---------------------------------------------------------------------------------------------- surfaces
def _seat_map(grid: _Grid, spec: SurfaceSpec) -> np.ndarray:
    """(X, Z) local height of the usable surface per column (voxel centre), NaN where there is none."""
    occ = grid.occ
    nx, ny, nz = occ.shape
    j = np.arange(ny)
    above = np.zeros_like(occ)
    above[:, :-1] = occ[:, 1:]
    surface = occ & ~above  # (X, Y, Z) upward-facing
    # 1. index of the next occupied voxel strictly above each voxel (ny + far beyond the grid top)
    far = ny + int(np.ceil(spec.clearance / grid.res)) + 1
    occ_idx = np.where(occ, j[None, :, None], far)
    next_occ = np.minimum.accumulate(occ_idx[:, ::-1], axis=1)[:, ::-1]  # min over j' >= j
    next_above = np.concatenate([next_occ[:, 1:], np.full((nx, 1, nz), far)], axis=1)
    clear = (next_above - j[None, :, None] - 1) * grid.res
    # 2. the highest surface at a plausible height with room above
    height = grid.c0[1] + j * grid.res - grid.floor
    ok_h = (height >= spec.min_height) & (height <= spec.max_height)
    usable = surface & ok_h[None, :, None] & (clear >= spec.clearance - 1e-9)
    top = np.where(usable, j[None, :, None], -1).max(axis=1)  # (X, Z)
    # 3. a grey closing fills seams between cushions, notches and slat gaps narrower than ~10 cm
    top = ndimage.grey_closing(top, size=(CLOSING, CLOSING), mode="constant", cval=-1)
    return np.where(top >= 0, grid.c0[1] + top * grid.res, np.nan)


def surface_columns(grid: _Grid, action: str) -> int:
    """How many (x, z) columns of the grid hold a surface usable for ``action`` (step 2)."""
    return int(np.count_nonzero(~np.isnan(_seat_map(grid, SPECS[action]))))


def _support(seat: np.ndarray, cells: np.ndarray, window: tuple[int, int], tol: float) -> np.ndarray:
    """Fraction of the (wx, wz) window (odd sizes) of cells centred on each (N, 2) cell within ``tol`` of
    its height."""
    wx, wz = window
    padded = np.pad(seat, ((wx // 2, wx // 2), (wz // 2, wz // 2)), constant_values=np.nan)
    views = np.lib.stride_tricks.sliding_window_view(padded, (wx, wz))
    out = np.empty(len(cells))
    for s in range(0, len(cells), 512):  # bounds memory for the big lie windows
        c = cells[s : s + 512]
        w = views[c[:, 0], c[:, 1]]  # (n, wx, wz)
        h = seat[c[:, 0], c[:, 1]][:, None, None]
        out[s : s + 512] = np.mean(np.abs(w - h) <= tol, axis=(1, 2))
    return out


def _march(
    grid: _Grid, seat: np.ndarray, p: np.ndarray, d: np.ndarray, h: np.ndarray, tol: float, t_max: float
) -> np.ndarray:
    """Distance from (M, 2) points along (M, 2) unit directions to where the surface at height (M,)
    ends (two consecutive samples off the surface by more than ``tol``); inf if it runs past ``t_max``."""
    step = grid.res
    t = np.arange(1, int(np.ceil(t_max / step)) + 1) * step  # (T,)
    q = p[:, None, :] + t[None, :, None] * d[:, None, :]  # (M, T, 2)
    off = ~(np.abs(grid.lookup(seat, q) - h[:, None]) <= tol)  # (M, T) NaN counts as off
    end = off & np.concatenate([off[:, 1:], np.ones((len(p), 1), bool)], axis=1)
    first = np.argmax(end, axis=1)
    dist = t[first] - 0.5 * step
    return np.where(end.any(axis=1) & (first < len(t) - 1), dist, np.inf)


def _fraction(
    grid: _Grid,
    p: np.ndarray,
    d: np.ndarray,
    along,
    across,
    y0: np.ndarray,
    y1: np.ndarray,
    any_along: bool = False,
) -> np.ndarray:
    """Fraction of columns at p + t d + l n (t in ``along`` (M, A) or (A,), l in ``across`` (L,))
    holding geometry between local heights y0 and y1 (M,); any_along: of the lines l that hit anywhere."""
    n = np.stack([-d[:, 1], d[:, 0]], axis=-1)  # (M, 2) d turned 90 degrees
    along = np.broadcast_to(np.asarray(along, float), (len(p), np.shape(along)[-1]))  # (M, A)
    across = np.asarray(across, float)
    q = (
        p[:, None, None, :]
        + along[:, :, None, None] * d[:, None, None, :]
        + across[None, None, :, None] * n[:, None, None, :]
    )  # (M, A, L, 2)
    hits = grid.count(q, y0[:, None, None], y1[:, None, None]) > 0  # (M, A, L)
    return hits.any(axis=1).mean(axis=1) if any_along else hits.mean(axis=(1, 2))


def _smoothed_height(grid: _Grid, seat: np.ndarray, p: np.ndarray, h: np.ndarray, tol: float) -> np.ndarray:
    """Median surface height within 5 cm of (M, 2) points, among cells within ``tol`` of h (M,)."""
    r = np.array([-0.05, -0.025, 0.0, 0.025, 0.05])
    off = np.stack(np.meshgrid(r, r, indexing="ij"), axis=-1).reshape(-1, 2)  # (25, 2)
    v = grid.lookup(seat, p[:, None, :] + off[None])  # (M, 25)
    v = np.where(np.abs(v - h[:, None]) <= tol, v, np.nan)
    out = np.nanmedian(np.where(np.isnan(v).all(axis=1, keepdims=True), h[:, None], v), axis=1)
    return out


# ---------------------------------------------------------------------------------------------- candidates
def _candidates(grid: _Grid, seat: np.ndarray, spec: SurfaceSpec, along_x: bool) -> np.ndarray:
    """(N, 2) cell indices (every second cell) whose footprint is supported; along_x: the footprint's
    length runs along x (else along z)."""
    cells = np.argwhere(~np.isnan(seat))
    cells = cells[(cells[:, 0] % 2 == 0) & (cells[:, 1] % 2 == 0)]
    if len(cells) == 0:
        return cells
    n_len = int(spec.length / grid.res) | 1  # odd cell counts, about the footprint
    n_wid = int(spec.width / grid.res) | 1
    window = (n_len, n_wid) if along_x else (n_wid, n_len)
    return cells[_support(seat, cells, window, spec.tolerance) >= spec.min_support]


def _sit_goals(grid: _Grid, seat: np.ndarray, spec: SurfaceSpec, deep: bool = False):
    """(M, 2) local pelvis xz, (M,) surface height, (M, 2) facing, (M,) score and (M,) backrest fraction of
    every valid sit; ``deep``: every seat with a backrest also sat back, DEEP_BACK in front of it."""
    cells = _candidates(grid, seat, spec, along_x=True)
    ang = np.arange(8) * np.pi / 4
    dirs = np.stack([np.sin(ang), np.cos(ang)], axis=-1)  # (8, 2) yaw 0 = +Z
    p = np.repeat(grid.xz_of(cells[:, 0], cells[:, 1]), 8, axis=0)  # (M, 2), M = 8 N
    d = np.tile(dirs, (len(cells), 1))  # (M, 2)
    diagonal = np.tile(np.arange(8) % 2 == 1, len(cells))
    h = np.repeat(seat[cells[:, 0], cells[:, 1]], 8)
    # 1. front edge and back end of the seat along d; a heading is oblique to the front edge when a
    #    neighbouring one (45 degrees away) leaves the seat about as soon or sooner: an axis heading
    #    must be within 15 % of the shortest way out, a diagonal one clearly shorter than both axis
    #    neighbours (the inner corner of an L-shaped seat), not just a seat corner
    e = _march(grid, seat, p, d, h, spec.tolerance, 1.2)
    e8 = e.reshape(-1, 8)  # (N, 8)
    e_nb = np.minimum(np.roll(e8, 1, axis=1), np.roll(e8, -1, axis=1)).ravel()
    oblique = np.where(diagonal, ~(e <= 0.8 * e_nb), ~(e <= 1.15 * e_nb + 0.02))
    keep = np.isfinite(e)
    p, d, h, e, diagonal, oblique = (x[keep] for x in (p, d, h, e, diagonal, oblique))
    k = _march(grid, seat, p, -d, h, spec.tolerance, 1.2)
    k = np.minimum(k, 1.2)
    # 2. backrest: geometry 0.12-0.7 m above the seat just behind its back end
    behind = -(k[:, None] + BEHIND[None])  # (M, 13)
    b = _fraction(grid, p, d, behind, [-0.15, -0.075, 0.0, 0.075, 0.15], h + 0.18, h + 0.8, any_along=True)
    # 3. the pelvis at setback s from the front edge: s = min(D/2, 0.3 m); the centre of a small
    #    backless top (up to 0.42 m from its edge); a backrest counts when it is in reach of the back
    depth = e + k
    s_back = np.minimum(0.5 * depth, SETBACK)
    b = np.where(depth - s_back <= BACKREST_REACH, b, 0.0)
    small_top = (depth <= SMALL_TOP) & (b < 0.25)
    s = np.where(small_top, np.minimum(0.5 * depth, MAX_SETBACK), s_back)
    #    a single seat with a backrest (a chair, an armchair) is sat back, DEEP_BACK from its back end
    n = np.stack([-d[:, 1], d[:, 0]], axis=-1)  # (M, 2) d turned 90 degrees
    width = sum(np.minimum(_march(grid, seat, p, m, h, spec.tolerance, 1.0), 1.0) for m in (n, -n))  # (M,)
    single = (b >= 0.5) & (width < SINGLE_SEAT)
    s_single = np.clip(depth - DEEP_BACK, s, MAX_SETBACK)
    #    ... where the seat under the thighs is no higher than under the pelvis (a seat rising to a
    #    rolled front: the thighs, sized for a flat seat, went 4-5 cm into it on every held frame)
    pelvis = p + (e - s_single)[:, None] * d
    thighs = pelvis[:, None] + THIGHS[None, :, None] * d[:, None]  # (M, 4, 2)
    rise = np.nanmax(grid.lookup(seat, thighs), axis=1, initial=-np.inf) - grid.lookup(seat, pelvis)
    s = np.where(single & ~(rise > THIGH_RISE), s_single, s)
    if deep:
        back = (b >= 0.5) & (depth - DEEP_BACK > s + 0.1)  # else the first one is as good
        s = np.concatenate([s, (depth - DEEP_BACK)[back]])
        p, d, n, h, e, b, depth, diagonal, oblique = (
            np.concatenate([x, x[back]]) for x in (p, d, n, h, e, b, depth, diagonal, oblique)
        )
    p = p + (e - s)[:, None] * d
    h = _smoothed_height(grid, seat, p, h, spec.tolerance)
    # 4. free room for the torso and thighs (up to 0.35 m past the front edge: no wall or armrest
    #    there), and below the front edge for the legs
    ahead = np.arange(0.0, 1.0, 0.05)[None] * (s[:, None] + 0.35)  # (M, 20)
    blocked = _fraction(grid, p, d, ahead, [-0.12, 0.0, 0.12], h + 0.08, h + 0.45)
    edge = s[:, None] + np.arange(0.5, 5.0)[None] * 0.025  # (M, 5) the first 12 cm past the edge
    wall = _fraction(grid, p, d, edge, [-0.06, 0.0, 0.06], h + 0.08, h + 0.45)
    legs = _fraction(
        grid,
        p,
        d,
        s[:, None] + np.array([0.1, 0.2, 0.3])[None],
        [-0.12, 0.0, 0.12],
        np.full_like(h, grid.floor + 0.15),
        h - 0.1,
    )
    feet = _fraction(
        grid,
        p,
        d,
        s[:, None] + FEET_AHEAD[None],
        FEET_ACROSS,
        np.full_like(h, grid.floor + 0.15),
        h + FEET_TOP,
    )
    left = np.minimum(_march(grid, seat, p, n, h, spec.tolerance, 1.0), 1.0)
    right = np.minimum(_march(grid, seat, p, -n, h, spec.tolerance, 1.0), 1.0)
    room = np.minimum(left, right)
    long_seat = np.clip((depth - (left + right) - LONG_SLACK) / LONG_RAMP, 0.0, 1.0)
    # 5. score
    off_height = np.maximum(0.0, np.abs(h - grid.floor - spec.preferred_height) - 0.1)
    score = (
        1.0
        + b
        - 2.0 * blocked
        - legs
        - FEET_PENALTY * feet
        - 2.0 * off_height
        - 5.0 * np.maximum(0.0, 0.2 - room)
        - 0.3 * np.abs(left - right) / np.maximum(left + right, 1e-6)
        - DIAGONAL * diagonal
        - BACKLESS_DIAGONAL * (diagonal & (b < 0.25))
        - POCKET_PENALTY * _faces_away(grid, p, d)
        - 1.0 * oblique
        - 4.0 * np.maximum(0.0, 0.4 - depth)
        - LONG_PENALTY * long_seat
    )
    valid = (blocked < 0.25) & (wall < 0.3) & (depth >= 0.2)
    p, h, d, b, score = p[valid], h[valid], d[valid], b[valid], score[valid]
    # 6. a backless seat beside seats with a backrest (the chaise of a sofa) faces the same open floor:
    #    toward the nearest spot 0.6 m in front of a good backrest seat
    main = (b >= 0.5) & (score >= score.max(initial=0.0) - 0.5)
    if main.any() and not main.all():
        front = p[main] + 0.6 * d[main]  # (K, 2)
        # the nearest front of each seat, in row blocks: (M, K) at once is gigabytes on a room's sofa
        j = np.concatenate(
            [
                np.argmin(np.sum((front[None] - p[r : r + NEAREST_BLOCK, None]) ** 2, axis=-1), axis=1)
                for r in range(0, len(p), NEAREST_BLOCK)
            ]
        )
        to_front = front[j] - p  # (M, 2)
        toward = to_front / np.maximum(np.linalg.norm(to_front, axis=1), 1e-9)[:, None]
        score = score + ROOM_BONUS * ((b < 0.5) & (np.sum(toward * d, axis=1) > 0.5))
    return p, h, d, score, b


def _pockets(grid: _Grid) -> tuple[np.ndarray, np.ndarray]:
    """The open floor each part of the object wraps round (module docstring, step 4): (X, Z) int labels
    of the footprint's 8-connected parts (0 = no footprint) and (X, Z) int labels of their pockets
    (the part's label on its pocket's cells, else 0)."""
    foot = grid.occ.any(axis=1)  # (X, Z) columns holding any of the object
    parts, _ = ndimage.label(foot, structure=np.ones((3, 3)))
    pockets = np.zeros_like(parts)
    r = int(round(0.5 * POCKET_OPEN / grid.res))
    disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r
    for label, box in enumerate(ndimage.find_objects(parts), start=1):
        cells = np.argwhere(parts[box] == label)  # (C, 2) in the part's box
        if len(cells) < 3 or np.linalg.matrix_rank(cells - cells[0]) < 2:
            continue
        hull = ConvexHull(cells)
        ij = np.argwhere(np.ones(parts[box].shape, bool))  # every cell of the box, row-major
        inside = (ij @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-9).all(axis=1)
        pocket = inside.reshape(parts[box].shape) & ~foot[box]
        pocket = ndimage.binary_opening(pocket, structure=disk)
        if pocket.sum() * grid.res**2 >= POCKET_AREA:
            pockets[box][pocket] = label
    return parts, pockets


def _faces_away(grid: _Grid, p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(M,) bool: the seat at (M, 2) p facing (M, 2) d is on a part of the object with a pocket, and its
    line ahead never crosses that pocket."""
    parts, pockets = _pockets(grid)
    if not pockets.any():
        return np.zeros(len(p), bool)
    i, k, _ = grid.column(p)
    own = parts[i, k]  # (M,) the part each seat is on
    t = np.arange(0.0, POCKET_REACH, 0.05)
    q = p[:, None] + t[None, :, None] * d[:, None]  # (M, R, 2)
    i, k, ok = grid.column(q)
    crosses = ((pockets[i, k] == own[:, None]) & ok).any(axis=1)
    has_pocket = np.isin(own, pockets[pockets > 0])
    return has_pocket & ~crosses


def _lie_goals(grid: _Grid, seat: np.ndarray, spec: SurfaceSpec):
    """(M, 2) local pelvis xz, (M,) surface height, (M, 2) forward, (M,) score and (M,) zeros (no backrest)
    of every valid lie."""
    ps, hs, ds, ss, ends_tall = [], [], [], [], []
    for along_x in (True, False):
        cells = _candidates(grid, seat, spec, along_x)
        if len(cells) == 0:
            continue
        a = np.tile([1.0, 0.0] if along_x else [0.0, 1.0], (len(cells), 1))  # (N, 2) long axis
        n = np.stack([-a[:, 1], a[:, 0]], axis=-1)
        p = grid.xz_of(cells[:, 0], cells[:, 1])
        h = seat[cells[:, 0], cells[:, 1]]
        # 1. centre of the surface along the axis, then across it
        u = _march(grid, seat, p, a, h, spec.tolerance, 3.5)
        v = _march(grid, seat, p, -a, h, spec.tolerance, 3.5)
        length = u + v
        p = p + (0.5 * (u - v))[:, None] * a
        wl = _march(grid, seat, p, n, h, spec.tolerance, 2.0)
        wr = _march(grid, seat, p, -n, h, spec.tolerance, 2.0)
        width = wl + wr
        ok = np.isfinite(length) & np.isfinite(width) & (length >= spec.length - 0.05) & (width >= 0.5)
        p = p[ok] + (0.5 * (wl - wr))[ok, None] * n[ok]
        h, a, length, width = h[ok], a[ok], length[ok], width[ok]
        h = _smoothed_height(grid, seat, p, h, spec.tolerance)
        # 2. head end: taller geometry beyond an end, else the higher surface near it (pillows)
        ends = 0.5 * length[:, None] + np.array([0.05, 0.15, 0.3])[None]  # (M, 3)
        tall_pos = _fraction(grid, p, a, ends, [-0.3, 0.0, 0.3], h + 0.15, h + 1.5)
        tall_neg = _fraction(grid, p, -a, ends, [-0.3, 0.0, 0.3], h + 0.15, h + 1.5)
        pil_pos = _end_height(grid, seat, p, a, length, h)
        pil_neg = _end_height(grid, seat, p, -a, length, h)
        head_pos = np.where(np.abs(tall_pos - tall_neg) > 0.05, tall_pos > tall_neg, pil_pos > pil_neg)
        head = np.where(head_pos[:, None], a, -a)
        confidence = np.maximum(np.abs(tall_pos - tall_neg), np.minimum(1.0, 10 * np.abs(pil_pos - pil_neg)))
        off_height = np.maximum(0.0, np.abs(h - grid.floor - spec.preferred_height) - 0.15)
        score = (
            1.0
            + 0.5 * np.minimum(1.0, length / 2.0)
            + 0.5 * np.minimum(1.0, width / 0.9)
            - 2.0 * off_height
            + 0.2 * confidence
            - ACROSS_PENALTY * np.clip((width - length) / ACROSS_RAMP, 0.0, 1.0)
        )
        # 3. where the head end is unclear (a symmetric sofa) the other way round is offered too
        unsure = confidence < 0.3
        ps += [p + LIE_HEAD_SHIFT * head, p[unsure] - LIE_HEAD_SHIFT * head[unsure]]
        hs += [h, h[unsure]]
        ds += [-head, head[unsure]]
        ss += [score, score[unsure] - 0.4 * confidence[unsure] - 0.01]
        tall = np.stack([tall_pos, tall_neg], axis=-1)  # (M, 2) both ends
        ends_tall += [tall, tall[unsure]]
    if not ps:
        return np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    s = np.concatenate(ss)
    # 4. a headboard (tall geometry beyond one end only) marks the bed's length: a lie along the other
    # axis, with both its ends open, lies across the bed
    tall, d = np.concatenate(ends_tall), np.concatenate(ds)
    along_x = np.abs(d[:, 0]) > 0.5
    headboard = np.abs(tall[:, 0] - tall[:, 1]) >= HEADBOARD
    open_ends = tall.max(axis=1) < OPEN_END
    for axis in (True, False):
        if (headboard & (along_x != axis)).any():
            s = np.where((along_x == axis) & open_ends, s - ACROSS_PENALTY, s)
    return np.concatenate(ps), np.concatenate(hs), np.concatenate(ds), s, np.zeros_like(s)


def _end_height(grid: _Grid, seat: np.ndarray, p, a, length, h) -> np.ndarray:
    """Mean surface height (above h, within 0.2 m) over the last 0.4 m toward +a of each (M,) surface."""
    t = 0.5 * length[:, None] - np.array([0.05, 0.15, 0.25, 0.35])[None]  # (M, 4)
    v = grid.lookup(seat, p[:, None, :] + t[:, :, None] * a[:, None, :]) - h[:, None]
    v = np.where(np.abs(v) <= 0.2, v, 0.0)
    return v.mean(axis=1)


# ---------------------------------------------------------------------------------------------- selection
def _nms(
    p: np.ndarray, d: np.ndarray, score: np.ndarray, max_goals: int, radius: float = NMS_RADIUS, kept=()
) -> list[int]:
    """Indices of kept goals, best first: a goal is dropped when a better one lies within ``radius``
    with a heading less than NMS_ANGLE away. ``kept``: goals kept already (they count, are not returned
    and are not counted in ``max_goals``)."""
    order = np.lexsort((p[:, 1], p[:, 0], -score))  # deterministic ties
    p, d = p[order], d[order]
    cos_lim = np.cos(NMS_ANGLE)
    alive = np.ones(len(order), bool)  # not suppressed by a kept goal, in score order

    def suppress(q: np.ndarray, e: np.ndarray) -> None:
        alive[(np.sqrt(np.sum((p - q) ** 2, axis=1)) < radius) & (d @ e > cos_lim)] = False

    for j in kept:  # greedy suppression, one kept goal at a time: the same as a pass in score order
        q = np.flatnonzero(order == j)[0]
        suppress(p[q], d[q])
    new = []
    while len(new) < max_goals and alive.any():
        first = int(np.argmax(alive))
        new.append(int(order[first]))
        suppress(p[first], d[first])
    return new


def find_goals(
    mesh,
    action: Literal["sit", "lie"],
    object_to_world: np.ndarray | None = None,
    field: ObjectField | None = None,
    max_goals: int = 8,
    mesh_path: str | Path | None = None,
) -> list[Goal]:
    """Pelvis goals for sitting or lying on a piece of furniture, from its geometry alone.

    Parameters
    ----------
    mesh : TriangleMesh (or anything with vertices and faces)
        The object in the world frame (as for ``ObjectField``); may be None when ``field`` is given.
    action : "sit" or "lie"
    object_to_world : np.ndarray or None
        (4, 4); its rigid part defines the object's local frame (whose axes give the candidate
        headings). None = the mesh's own axes. Ignored when ``field`` is given (its frame is used).
    field : ObjectField or None
        A field of this object: its grid is reused instead of voxelising the mesh.
    max_goals : int
        At most this many goals are returned.
    mesh_path : str, Path or None
        The mesh's file, named in the error.

    Returns
    -------
    list[Goal]
        Best first; positions (3,) and unit horizontal forwards (3,) float64 in the world frame.

    Raises
    ------
    HoigenError
        When no usable surface exists (naming ``mesh_path``).
    """
    if action not in SPECS:
        raise ValueError(f"action must be 'sit' or 'lie', got {action!r}")
    if max_goals < 1:
        raise ValueError(f"max_goals must be >= 1, got {max_goals}")
    # 1. occupancy in the local frame
    if field is not None:
        local_to_world = field.local_to_world
        grid = _grid_from_field(field)
    else:
        if mesh is None:
            raise ValueError("find_goals needs a mesh or a field")
        local_to_world = rigid_part(object_to_world)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        local = (vertices - local_to_world[:3, 3]) @ local_to_world[:3, :3]  # R^T (v - t)
        grid = _grid_from_mesh(local, np.asarray(mesh.faces, dtype=np.int64))
    # 2-6. surfaces and goals in the local frame
    pos, fwd, score, _, _ = local_goals(grid, action, max_goals)
    if len(pos) == 0:
        spec = SPECS[action]
        what = "sit on" if action == "sit" else "lie on"
        size = f"{spec.length:g} x {spec.width:g} m"
        raise HoigenError(
            f"no surface to {what} (needs a flat patch of at least {size} between "
            f"{spec.min_height:g} and {spec.max_height:g} m above the floor with "
            f"{spec.clearance:g} m free above it)",
            mesh_path,
        )
    # the world frame
    rot, trans = local_to_world[:3, :3], local_to_world[:3, 3]
    goals = []
    for i in range(len(pos)):
        f = rot @ fwd[i]
        f[1] = 0.0
        f /= max(np.linalg.norm(f), 1e-12)
        goals.append(Goal(position=rot @ pos[i] + trans, forward=f, score=float(score[i]), action=action))
    return goals


def local_goals(
    grid: _Grid, action: str, max_goals: int, fill_radius: float | None = None, deep: bool = False
):
    """Steps 2-6 of the module docstring on an occupancy grid: the kept goals in the grid's frame.

    Returns (K, 3) pelvis positions, (K, 3) horizontal unit forwards, (K,) scores and (K,) backrest
    fractions (step 4's b; 0 for lie), best first (K = 0: no usable surface; at most ``max_goals``).
    ``fill_radius``: then up to 2 ``max_goals`` more follow, the best of the rest at least this far
    from every kept one (the seats between a sofa's best ones); (K,) bool ``primary`` tells the first
    ones from them. ``deep``: sit also on seats with a backrest sat back (``_sit_goals``).
    """
    spec = SPECS[action]
    seat = _seat_map(grid, spec)
    if action == "sit":
        p, h, d, score, b = _sit_goals(grid, seat, spec, deep)
    else:
        p, h, d, score, b = _lie_goals(grid, seat, spec)
    if len(p) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, bool)
    # pelvis height, suppression
    kept = _nms(p, d, score, max_goals)
    kept = kept[:1] + [i for i in kept[1:] if score[i] > 0.0]  # heavily penalised alternatives go
    primary = np.ones(len(kept), bool)
    if fill_radius is not None:
        fill = [i for i in _nms(p, d, score, 2 * max_goals, fill_radius, kept) if score[i] > 0.0]
        kept += fill
        primary = np.r_[primary, np.zeros(len(fill), bool)]
    pos = np.stack([p[kept, 0], h[kept] + spec.pelvis_above, p[kept, 1]], axis=-1)
    fwd = np.stack([d[kept, 0], np.zeros(len(kept)), d[kept, 1]], axis=-1)
    return pos, fwd, score[kept].astype(np.float64), b[kept].astype(np.float64), primary
