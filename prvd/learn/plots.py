"""Figures of a learned task: the bundles with the optimal path (the paper's Figs. 7–8) and
the speed profile with its nodes and sub-tasks (Fig. 6)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import ConvexHull, QhullError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

SEGMENT_COLOURS = {
    "rest": "#dddddd", "reach": "#cfe3f7", "approach": "#a9cdf0", "grasp": "#f7d9a8",
    "transport": "#d3efc9", "place": "#b5e3a5", "release": "#f7c6c6", "retreat": "#e6d4f2",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _hull_outline(ax, pts2d: np.ndarray, **kw) -> None:
    if len(pts2d) < 3:
        return
    try:
        hull = ConvexHull(pts2d)
    except QhullError:
        return
    v = np.append(hull.vertices, hull.vertices[0])
    ax.fill(pts2d[v, 0], pts2d[v, 1], **kw)


# The two projections of every bundle row: (horizontal axis, vertical axis) as indices into
# (x, y, z), and the view's name.
BUNDLE_VIEWS = ((0, 1, "x–y top view"), (0, 2, "x–z side view"))
_AXIS_NAMES = "xyz"


def plot_bundles(learned, path: str | Path) -> Figure:
    """Top (x–y) and side (x–z) projections of each bundle with the optimal path inside.

    Args:
        learned: The ``Learned`` result of :func:`prvd.learn.learn`; positions in [m], drawn in [mm].
        path: The PNG to write.

    Returns:
        The (closed) matplotlib Figure, one row per bundle (the TCP, then each feature) and one
        column per view of ``BUNDLE_VIEWS``, for inspection.
    """
    plt = _plt()
    rows = [("TCP", [e.position for e in learned.demos], learned.path.position, learned.alignment.points)]
    for name, paths in learned.features.items():
        b = learned.feature_bundles.get(name)
        aligned = b.alignment.points if b is not None and b.alignment is not None else None
        rows.append((name, paths, None, aligned))
    fig, axes = plt.subplots(len(rows), 2, figsize=(10, 3.6 * len(rows)), squeeze=False)
    for (name, demos, optimal, aligned), pair in zip(rows, axes):
        for ax, (i, j, view) in zip(pair, BUNDLE_VIEWS):
            allpts = np.concatenate(demos) * 1e3
            _hull_outline(ax, allpts[:, [i, j]], color="#deebf7", alpha=0.6, lw=0,
                          label="bundle: convex hull")
            if aligned is not None:
                r = 1e3 * learned.bundle.min_radius
                ring = r * np.stack([np.cos(np.linspace(0, 2 * np.pi, 12)),
                                     np.sin(np.linspace(0, 2 * np.pi, 12))], axis=1)
                for k in range(len(aligned)):
                    section = aligned[k][:, [i, j]] * 1e3
                    tube = "bundle: tube of aligned moments" if k == 0 else None
                    _hull_outline(ax, (section[:, None] + ring[None]).reshape(-1, 2), color="#3182bd",
                                  alpha=0.12, lw=0, label=tube)
            for d in demos:
                ax.plot(d[:, i] * 1e3, d[:, j] * 1e3, lw=0.7, color="#6b6b6b", alpha=0.8)
            if optimal is not None:
                ax.plot(optimal[:, i] * 1e3, optimal[:, j] * 1e3, lw=2.2, color="#d62728",
                        label="optimal smooth path")
            ax.set_xlabel(f"{_AXIS_NAMES[i]} [mm]")
            ax.set_ylabel(f"{_AXIS_NAMES[j]} [mm]")
            ax.set_title(f"trajectory bundle of the {name}: {view}")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        pair[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return fig


def plot_speed_profile(learned, path: str | Path) -> None:
    """Speed of the optimal path with its nodes, break points, sub-tasks and the aperture."""
    plt = _plt()
    seg = learned.segmentation
    fig, ax = plt.subplots(figsize=(11, 4.2))
    for s in seg.segments:
        ax.axvspan(s.t0, s.t1, color=SEGMENT_COLOURS.get(s.label, "#eeeeee"), alpha=0.8, lw=0)
        ax.text(0.5 * (s.t0 + s.t1), 1.02, s.label, transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=8, rotation=30)
    ax.plot(seg.time, seg.speed, color="black", lw=1.5, label="TCP speed")
    for kind, marker, colour in (("low", "v", "#1f77b4"), ("high", "^", "#d62728")):
        nodes = [n for n in seg.nodes if n.kind == kind]
        ax.plot([n.time for n in nodes], [n.speed for n in nodes], marker, color=colour, ls="",
                label=f"{kind}-speed nodes")
    for t in seg.break_points:
        ax.axvline(t, color="#555555", lw=0.8, ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_xlim(seg.time[0], seg.time[-1])
    ax2 = ax.twinx()
    ax2.plot(learned.path.time, learned.path.aperture * 1e3, color="#2ca02c", lw=1.2, label="aperture")
    for e in seg.events:
        ax2.annotate(e.kind.upper(), (0.5 * (e.t_start + e.t_end), e.aperture_after * 1e3),
                     fontsize=8, color="#2ca02c", ha="center")
    ax2.set_ylabel("aperture [mm]", color="#2ca02c")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", fontsize=8)
    ax.set_title("velocity profile of the optimal path: nodes, break points (dashed), sub-tasks", pad=28)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
