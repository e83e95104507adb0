"""A quick-look GIF of samples over their object, without a browser (matplotlib Agg + Pillow).

Conventions: right-handed, +Y up, metres, seconds. Two orthographic views side by side: the top
view looks down -Y (+X to the right, +Z down the page, as seen from above with -Z ahead) and the
front view looks along -Z (+X right, +Y up). The object is drawn once as a filled silhouette
(its projected triangles), the root paths as thin lines; per frame only the skeletons are redrawn
(blitting), so a 720-frame sample renders in seconds.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_PARENTS, PELVIS
from hoigen.errors import HoigenError
from hoigen.export.files import check_sequence
from hoigen.io.atomic import atomic_write

SAMPLE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf")
OBJECT_COLOUR = "#c9a46c"
VIEWS = (("top", 0, 2), ("front", 0, 1))  # name, horizontal axis, vertical axis

MAX_FPS = 30  # the motions' own rate: more repeats frames


def _limits(seqs: Sequence[MotionSequence], mesh, h: int, v: int, aspect: float) -> tuple[tuple, tuple]:
    pts = [np.asarray(s.positions).reshape(-1, 3) for s in seqs]
    if mesh is not None:
        pts.append(np.asarray(mesh.vertices))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if v == 1:
        lo[1] = min(lo[1], 0.0)
    c = (lo + hi) / 2
    half = max((hi[h] - lo[h]) / 2, (hi[v] - lo[v]) / 2 * aspect, 0.5) * 1.08
    return (c[h] - half, c[h] + half), (c[v] - half / aspect, c[v] + half / aspect)


def _frames(seqs: Sequence[MotionSequence], fps: float) -> list[np.ndarray]:
    """Per GIF frame, the frame index of each sample (clamped to its last frame)."""
    duration = max((s.num_frames - 1) / s.fps for s in seqs)
    times = np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps
    return [np.array([min(int(round(t * s.fps)), s.num_frames - 1) for s in seqs]) for t in times]


def render_gif(
    path: str | os.PathLike,
    sequences: Sequence[MotionSequence] | MotionSequence,
    mesh=None,
    fps: float = 15,
    size: tuple[int, int] = (480, 360),
) -> Path:
    """Render the samples (top and front view) to an animated GIF, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.gif``; its folder must exist.
    sequences : MotionSequence or list of MotionSequence
    mesh : TriangleMesh (or anything with vertices and faces), optional
        The object in world coordinates (metres).
    fps : float
        GIF frame rate; the samples are sampled at this rate in time (not every frame is shown).
    size : (width, height)
        Pixels.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    from PIL import Image

    seqs = [sequences] if isinstance(sequences, MotionSequence) else list(sequences)
    if not seqs:
        raise ValueError("render_gif needs at least one sequence")
    for s in seqs:
        check_sequence(s)
        if s.num_frames < 1:
            raise ValueError("every sequence needs at least one frame")
    if not 1 <= fps <= MAX_FPS:
        raise HoigenError(f"fps must be between 1 and {MAX_FPS} (the motions' own rate), got {fps}")
    width, height = int(size[0]), int(size[1])
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(VIEWS))
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.92, wspace=0.03)
    text = fig.text(0.5, 0.965, "", ha="center", va="center", fontsize=8)
    panel_aspect = (width * 0.98 / len(VIEWS)) / (height * 0.91)
    bones = [j for j in range(len(BODY_PARENTS)) if BODY_PARENTS[j] >= 0]
    artists = []  # (axis view index, sample index, Line2D)
    for k, (ax, (name, h, v)) in enumerate(zip(axes, VIEWS, strict=True)):
        xlim, ylim = _limits(seqs, mesh, h, v, panel_aspect)
        ax.set_xlim(*xlim)
        ax.set_ylim(*(ylim[::-1] if v == 2 else ylim))  # top view: +Z down the page
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(name, fontsize=8, pad=2)
        if mesh is not None and len(mesh.faces):
            tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)][..., [h, v]]  # (F, 3, 2)
            ax.add_collection(PolyCollection(tri, facecolors=OBJECT_COLOUR, edgecolors="none", alpha=0.8))
        if v == 1:
            ax.axhline(0.0, color="0.6", lw=0.8)
        for i, s in enumerate(seqs):
            colour = SAMPLE_COLOURS[i % len(SAMPLE_COLOURS)]
            if v == 2:
                ax.plot(s.positions[:, PELVIS, h], s.positions[:, PELVIS, v], color=colour, lw=0.7, alpha=0.7)
            (line,) = ax.plot([], [], color=colour, lw=1.6, animated=True)
            artists.append((k, i, line, h, v))
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for idx in _frames(seqs, fps):
        canvas.restore_region(background)
        for k, i, line, h, v in artists:
            p = seqs[i].positions[idx[i]]  # (22, 3)
            seg = np.full((len(bones), 3, 2), np.nan)
            seg[:, 0] = p[BODY_PARENTS[bones]][:, [h, v]]
            seg[:, 1] = p[bones][:, [h, v]]
            line.set_data(seg[..., 0].ravel(), seg[..., 1].ravel())
            axes[k].draw_artist(line)
        text.set_text(f"t = {idx[0] / seqs[0].fps:.2f} s")
        fig.draw_artist(text)
        canvas.blit(fig.bbox)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
        images.append(Image.fromarray(rgb.copy()).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    with atomic_write(path) as f:
        images[0].save(
            f, format="GIF", save_all=True, append_images=images[1:], duration=gif_delays(len(images), fps),
            loop=0,
        )  # fmt: skip
    return Path(path)


def gif_delays(frames: int, fps: float) -> list[int]:
    """Per-frame delays in ms, whole centiseconds (all a GIF stores) whose running sum stays within
    half a centisecond of the true time: 15 fps alternates 70 and 60 ms (6.67 cs on average), where
    one rounded delay played 60 ms frames, 11 % fast."""
    ends = np.round(np.arange(1, frames + 1) * 100.0 / fps)  # (F,) centiseconds since the start
    return (np.diff(ends, prepend=0.0) * 10).astype(int).tolist()
