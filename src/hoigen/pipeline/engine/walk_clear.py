"""A walk's roots kept clear of the objects it walks past (the unseen-furniture benchmark's walking
through the target).

The milestones of a walk lie about 1.5 m apart, and the trajectory DDPM joins them by smooth curves:
round an object's corner the curve cuts inside the planned route, and a sampled walk may pass an
object at any distance. Walking past a train sofa and a train L-sofa, the pelvis went 4-15 cm over
the footprint and a knee or a foot 5-11 cm into it. Here every walking root
nearer than ``CLEAR`` to an object's solid footprint (the ``FloorMap``: solid 5 cm-1.6 m above the
floor) is moved out to ``CLEAR``, along the way to the nearest free floor; the moves are smoothed over
time (a Gaussian of ``SIGMA`` frames) in ``ROUNDS`` rounds, as ``push_out`` does for joints, so no
frame jumps. The headings stay; the state windows are recomputed from the moved roots.

Where the body gets on or off the object (the first or last ``scene_paths.exempt_radius`` metres of
the walk from a seated start or to an interaction goal) it must come near: no move there, faded in over
``FADE``. A start or an end on the floor stays where the user put it (faded in over ``FADE`` from it).
Conventions: roots planar (x, z, fx, fz), +Y up, metres, 30 fps.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt, gaussian_filter1d

from hoigen.pipeline.engine.chain import STYLE_PIVOT, Context, Trajectory, recompute_states
from hoigen.pipeline.engine.scene_paths import exempt_radius, interacting

CLEAR = 0.3  # m from a walking root to an object's solid footprint: an arm swings 0.3 m beside the root
SIGMA, ROUNDS = 10.0, 4  # frames of the moves' Gaussian; rounds (a smoothed move is smaller than a brief one)
FADE = 0.3  # m over which the moves fade in beyond an exempt end


def _away(solid: np.ndarray, cell: float) -> np.ndarray:
    """Per floor cell of (nx, nz) ``solid``: the move (nx, nz, 2) in metres to ``CLEAR`` from the solid
    along the way from its nearest solid cell (from inside: through its nearest free cell); zero where
    the cell is that clear already."""
    ij = np.indices(solid.shape).transpose(1, 2, 0).astype(float)  # (nx, nz, 2)
    d_out, near_solid = distance_transform_edt(~solid, return_indices=True)  # outside: to the solid
    d_in, near_free = distance_transform_edt(solid, return_indices=True)  # inside: to the free floor
    out_dir = ij - near_solid.transpose(1, 2, 0)
    in_dir = near_free.transpose(1, 2, 0) - ij
    way = np.where(solid[..., None], in_dir, out_dir)
    way /= np.maximum(np.linalg.norm(way, axis=-1, keepdims=True), 1e-9)
    # metres still to go: outside, CLEAR less the distance; inside, the depth to the free floor and CLEAR
    need = np.where(solid, d_in * cell + CLEAR, CLEAR - d_out * cell)
    return way * np.maximum(need, 0.0)[..., None]


def _weights(roots: np.ndarray, states: np.ndarray, floor) -> np.ndarray:
    """(T,) how far each frame's root may move: 0 on the walk's first and last metres where the body
    gets on or off the object (``exempt_radius`` along the path) and at a floor start or end, 1 beyond
    ``FADE`` of those. Along the path, not as the crow flies: a walk round a sofa passes near its seat
    long before it sits down."""
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(roots[:, :2], axis=0), axis=1))])
    w = np.ones(len(roots))
    for end, action, along in (
        (roots[0], states[0, STYLE_PIVOT], walked),
        (roots[-1], states[-1, STYLE_PIVOT], walked[-1] - walked),
    ):
        r = exempt_radius(floor, end, action) if interacting(action) else 0.0
        w = np.minimum(w, np.clip((along - r) / FADE, 0.0, 1.0))
    return w


def clear_walk(ctx: Context, tr: Trajectory) -> Trajectory:
    """Each sample's walking roots moved out to ``CLEAR`` from every object (see the module docstring);
    without a floor map (a bare ``ObjectField``) they stay."""
    floor = getattr(ctx.field, "floor", None)
    if floor is None:
        return tr
    moves = _away(floor.solid.any(0), floor.cell)
    roots, states = [], []
    for r, st in zip(tr.roots, tr.states, strict=True):
        w = _weights(r, st, floor)
        out = r.copy()
        for _ in range(ROUNDS):
            move = floor.lookup(moves, out[:, :2], 0.0) * w[:, None]  # (T, 2); off the map: none
            if not move.any():
                break
            out[:, :2] += gaussian_filter1d(move, SIGMA, axis=0, mode="nearest") * w[:, None]
        if np.array_equal(out, r):
            roots.append(r)
            states.append(st)
            continue
        roots.append(out)
        states.append(recompute_states(out, st))
    return Trajectory(roots, states)
