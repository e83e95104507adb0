"""``hoigen data show``: top and side views of a clip's skeleton over its object, with the sensors.

The picture to debug features with: per chosen frame, the 22-joint skeleton, the object mesh
(vertices), the cylinder spheres (method_spec 1.8) coloured by occupancy, the occupied object-grid
cells (1.7) and the root heading. Conventions: right-handed, +Y up, metres; the top view looks down
-Y with +X to the right and +Z up the page, the side view looks along -Z.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hoigen.data import features as F
from hoigen.data.clips import ACTIONS, load_clip
from hoigen.data.skeleton import BODY_PARENTS
from hoigen.errors import HoigenError
from hoigen.geometry import planar
from hoigen.geometry.object_field import ObjectField
from hoigen.geometry.sensors import CYLINDER_CENTRES, cylinder_occupancy, object_grid
from hoigen.io.mesh import load_mesh


def _pick_frames(actions: np.ndarray, n: int) -> np.ndarray:
    """Evenly spaced frames that include the middle of the interaction."""
    _, blocks = F.interaction_blocks(actions)
    frames = set(np.linspace(0, len(actions) - 1, n).round().astype(int).tolist())
    if blocks:
        frames.discard(min(frames, key=lambda f: abs(f - (blocks[0][0] + blocks[0][1]) // 2)))
        frames.add((blocks[0][0] + blocks[0][1]) // 2)
    return np.array(sorted(frames))


def show_clip(data_dir: Path, clip_name: str, out: Path, frames: int = 4) -> Path:
    """Render the debug picture of one clip to ``out`` (PNG). Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = data_dir / clip_name
    if not folder.is_dir():
        raise HoigenError(f"no clip named {clip_name!r}", data_dir)
    clip = load_clip(folder)
    mesh = load_mesh(clip.mesh_path)
    field = ObjectField(mesh, clip.object_to_world)
    pos = clip.motion.positions
    roots = F.root_from_joints(pos)
    chosen = _pick_frames(clip.actions, frames)
    cyl = cylinder_occupancy(field, roots[chosen])  # (n, 315)
    grid = object_grid(field, roots[chosen]).reshape(len(chosen), 512, 4)  # (n, 512, 4)
    verts = np.asarray(mesh.vertices)[:: max(1, len(mesh.vertices) // 4000)]

    fig, axes = plt.subplots(2, len(chosen), figsize=(4.2 * len(chosen), 8.4), squeeze=False)
    for col, f in enumerate(chosen):
        sphere_world = planar.root_to_world(CYLINDER_CENTRES[None], roots[f][None])[0]  # (315, 3)
        cells = planar.root_to_world(grid[col, :, :3][None], roots[f][None])[0]  # (512, 3)
        occupied = grid[col, :, 3] > 0
        for row, (a, b, name) in enumerate(((0, 2, "z"), (0, 1, "y"))):
            ax = axes[row, col]
            ax.scatter(verts[:, a], verts[:, b], s=1, c="0.75", label="object")
            ax.scatter(
                cells[occupied, a],
                cells[occupied, b],
                s=18,
                marker="s",
                facecolors="none",
                edgecolors="tab:blue",
                linewidths=0.6,
                label="grid cells (occ>0)",
            )
            ax.scatter(
                sphere_world[:, a],
                sphere_world[:, b],
                s=10,
                c=cyl[col],
                cmap="Reds",
                vmin=0,
                vmax=1,
                edgecolors="0.6",
                linewidths=0.2,
                label="cylinder (occupancy)",
            )
            for j, p in enumerate(BODY_PARENTS):
                if p >= 0:
                    ax.plot(pos[f, [p, j], a], pos[f, [p, j], b], "k-", lw=1.5)
            if row == 0:
                ax.invert_yaxis()  # seen from above: +X right, +Z down the page
                r = roots[f]
                ax.arrow(r[0], r[1], 0.4 * r[2], 0.4 * r[3], width=0.015, color="tab:green")
                label = ACTIONS[clip.labels[f]] if clip.labels[f] >= 0 else "none"
                ax.set_title(f"{clip.name} frame {f} ({label})")
            ax.set_xlabel("x (m)")
            ax.set_ylabel(f"{name} (m)")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.png")
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    os.replace(tmp, out)
    return out
