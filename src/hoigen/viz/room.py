"""``hoigen room show``: a room's top view with its found seats and lying places, numbered.

Conventions: world frame (+Y up, metres); the top view looks down -Y with +X to the right and +Z down
the page (as the evaluation plots), so a heading's arrow points where the person faces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hoigen.io.atomic import atomic_write

COLOURS = {"sit": "tab:blue", "lie": "tab:red"}


def affordance_lines(affordances) -> list[str]:
    """One line per affordance: number, action, pelvis position (m), facing (degrees), backrest."""
    return [
        f"{a.number:3d} {a.action}  x {a.position[0]:+.2f}  y {a.position[1]:.2f}  z {a.position[2]:+.2f}  "
        f"facing {np.degrees(a.yaw):+6.1f} deg  {'backrest' if a.backrest else 'no backrest'}"
        for a in affordances.items
    ]


def draw_room(ax, affordances, title: str = "", truth=None) -> None:
    """Draw the floor map (obstacles dark, walkable floor light) and the numbered affordances on ``ax``;
    ``truth``: (N, 3) positions and (N, 3) forwards of reference goals, drawn as black rings."""
    fl = affordances.floor
    nx, nz = fl.obstacle.shape
    extent = [fl.origin[0] - fl.cell / 2, fl.origin[0] + (nx - 0.5) * fl.cell,
              fl.origin[1] + (nz - 0.5) * fl.cell, fl.origin[1] - fl.cell / 2]  # fmt: skip
    image = np.full((nz, nx, 3), 1.0)
    image[fl.walkable.T] = (0.86, 0.93, 0.86)
    image[fl.obstacle.T] = (0.45, 0.45, 0.45)
    ax.imshow(image, extent=extent, interpolation="nearest")
    if truth is not None:
        pos, fwd = truth
        ax.scatter(pos[:, 0], pos[:, 2], s=90, facecolors="none", edgecolors="k", lw=1.0, zorder=3)
        ax.quiver(pos[:, 0], pos[:, 2], fwd[:, 0], fwd[:, 2], color="k", angles="xy", scale_units="xy",
                  scale=3.5, width=0.004, zorder=3)  # fmt: skip
    for a in affordances.items:
        c = COLOURS[a.action]
        small = not a.primary  # the seats between a piece's best ones: quieter, to keep those readable
        ax.plot(a.position[0], a.position[2], "o", color=c, ms=2 if small else 4, zorder=4)
        ax.annotate("", xy=(a.position[0] + 0.35 * a.forward[0], a.position[2] + 0.35 * a.forward[2]),
                    xytext=(a.position[0], a.position[2]),
                    arrowprops=dict(arrowstyle="->", color=c, lw=0.6 if small else 1.4),
                zorder=4)  # fmt: skip
        ax.text(a.position[0] - 0.15 * a.forward[0], a.position[2] - 0.15 * a.forward[2], str(a.number),
                color=c, fontsize=5 if small else 7, ha="center", va="center", weight="bold", zorder=5,
                bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))  # fmt: skip
    # the view: the room's geometry and its floor, not the open margin around a lone object
    seen = np.argwhere(fl.obstacle | fl.walkable)
    if len(seen):
        lo = fl.origin + (seen.min(axis=0) - 2) * fl.cell
        hi = fl.origin + (seen.max(axis=0) + 2) * fl.cell
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(hi[1], lo[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(title, fontsize=7)


def _legend(fig, ax, truth: bool) -> None:
    import matplotlib.patches as mpatches
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=COLOURS["sit"], marker="o", label="sit (arrow: facing)"),
        Line2D([], [], color=COLOURS["lie"], marker="o", label="lie (arrow: head to feet)"),
        mpatches.Patch(color=(0.45, 0.45, 0.45), label="obstacle"),
        mpatches.Patch(color=(0.86, 0.93, 0.86), label="walkable floor"),
    ]
    if truth:
        handles.append(Line2D([], [], color="k", marker="o", mfc="none", ls="", label="annotated goal"))
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def write_top_view(path: Path, panels: list[tuple], dpi: int = 100) -> Path:
    """Write a PNG of one top view per ``(affordances, title, truth)`` panel, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols + 2.0, 5.5 * rows), squeeze=False)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    for ax, (aff, title, truth) in zip(axes.ravel(), panels, strict=False):
        draw_room(ax, aff, title, truth)
    _legend(fig, axes[0, -1], any(p[2] is not None for p in panels))
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=dpi)
    plt.close(fig)
    return path
