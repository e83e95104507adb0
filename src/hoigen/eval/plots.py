"""Evaluation plots: top views of every sample's root path over the object per clip, metric bars."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=80)
    os.replace(tmp, path)


def plot_report(report: dict, out: Path, cases, seqs_by_method: dict) -> None:
    """trajectories.png (one panel per clip, all methods) and metrics.png (one bar chart per metric)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(report["methods"])
    colours = dict(zip(methods, plt.cm.tab10.colors, strict=False))
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 4), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        v = np.asarray(case.mesh_local.copy().apply_transform(case.placement).vertices)
        ax.scatter(v[::7, 0], v[::7, 2], s=1, c="0.7")
        for m in methods:
            from hoigen.export.files import read_npz

            folder = out / "samples" / m / case.name
            for f in sorted(folder.glob("sample_*.npz")):
                r = read_npz(f).root
                ax.plot(r[:, 0], r[:, 1], "-", lw=0.8, color=colours[m], alpha=0.7)
        ax.plot(case.goal_position[0], case.goal_position[2], "k*", ms=10)
        ax.set_title(case.name)
        ax.set_aspect("equal")
        ax.invert_yaxis()  # seen from above: +X right, +Z down
    handles = [plt.Line2D([], [], color=colours[m], label=m) for m in methods]
    axes[0, 0].legend(handles=handles, fontsize=7)
    fig.tight_layout()
    _save(fig, out / "trajectories.png")
    plt.close(fig)
    keys = [
        k
        for k in ("FD", "APD_T", "APD_P", "PE", "RE", "penetration", "sliding", "success")
        if any(k in r for r in report["methods"].values())
    ]
    fig, axes = plt.subplots(1, len(keys), figsize=(2.6 * len(keys), 3), squeeze=False)
    for ax, k in zip(axes[0], keys, strict=True):
        vals = [report["methods"][m].get(k, np.nan) for m in methods]
        ax.bar(range(len(methods)), vals, color=[colours[m] for m in methods])
        ax.set_xticks(range(len(methods)), methods, rotation=60, ha="right", fontsize=7)
        ax.set_title(k)
    fig.tight_layout()
    _save(fig, out / "metrics.png")
    plt.close(fig)
