"""One house style for every figure of the book, and glyphs for the vehicles.

Glyphs are drawn in the vehicle's body frame and placed with the configuration
``q = (x, y, theta)``: the reference point ``(x, y)`` is the midpoint of the rear axle, as in
Figures 2.4 and 2.5 of the thesis.
"""

from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, FancyArrowPatch, Polygon

from .geometry import rotate

__all__ = [
    "COLORS",
    "use_house_style",
    "new_figure",
    "plane_axes",
    "draw_unicycle",
    "draw_car",
    "draw_disk",
    "plot_path",
    "glyphs_along",
    "plot_partition",
    "plot_reorganization",
    "annotate_arrow",
]

#: Okabe-Ito colours, safe for colour-blind readers; one role per colour across the book.
COLORS = {
    "robot": "#0072B2",
    "reference": "#D55E00",
    "path": "#009E73",
    "goal": "#CC79A7",
    "alternative": "#E69F00",
    "neutral": "#555555",
    "light": "#BBBBBB",
    "body": "#56B4E9",
}


def use_house_style() -> None:
    """Set the Matplotlib defaults shared by every figure of the book."""
    mpl.rcParams.update({
        "figure.figsize": (6.4, 4.0),
        "figure.dpi": 110,
        "savefig.dpi": 150,
        "font.size": 10,
        "axes.titlesize": 10,
        "axes.labelsize": 10,
        "legend.fontsize": 9,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "axes.prop_cycle": mpl.cycler(color=[COLORS[k] for k in (
            "robot", "reference", "path", "alternative", "goal", "neutral")]),
        "lines.linewidth": 1.6,
        "figure.constrained_layout.use": True,
    })


def new_figure(ncols: int = 1, nrows: int = 1, width: float = 6.4, height: float = 4.0):
    """A figure with a grid of axes in the house style: ``fig, axes``."""
    use_house_style()
    return plt.subplots(nrows, ncols, figsize=(width, height))


def plane_axes(ax, title: str | None = None, unit: str = "m"):
    """Equal-aspect axes for motion in the plane, labelled ``x`` and ``y`` with a unit."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    if title:
        ax.set_title(title)
    return ax


def _place(ax, body_points, q, **style):
    x, y, theta = (float(v) for v in np.asarray(q, dtype=float)[:3])
    points = rotate(np.asarray(body_points, dtype=float), theta) + np.array([x, y])
    patch = Polygon(points, closed=True, **style)
    ax.add_patch(patch)
    return patch


def _rectangle(cx, cy, length, width):
    return [(cx - length / 2, cy - width / 2), (cx + length / 2, cy - width / 2),
            (cx + length / 2, cy + width / 2), (cx - length / 2, cy + width / 2)]


def draw_unicycle(ax, q, size: float = 0.3, color: str | None = None, alpha: float = 0.9,
                  label: str | None = None, zorder: int = 3):
    """Differential-drive robot (Figure 2.4): body, two wheels on the axle, heading mark."""
    color = color or COLORS["robot"]
    s = size
    body = [(-0.35 * s, -0.5 * s), (0.75 * s, -0.5 * s), (1.05 * s, 0.0),
            (0.75 * s, 0.5 * s), (-0.35 * s, 0.5 * s)]
    _place(ax, body, q, facecolor=color, edgecolor="black", linewidth=0.6, alpha=alpha,
           label=label, zorder=zorder)
    for side in (-1, 1):
        _place(ax, _rectangle(0.0, side * 0.56 * s, 0.5 * s, 0.14 * s), q, facecolor="black",
               edgecolor="black", zorder=zorder + 1)
    ax.plot(*np.asarray(q, dtype=float)[:2], "k.", markersize=3, zorder=zorder + 2)


def draw_car(ax, q, phi: float = 0.0, wheelbase: float = 1.0, color: str | None = None,
             alpha: float = 0.9, label: str | None = None, zorder: int = 3):
    """Car-like robot (Figure 2.5): body, rear wheels on the axle, front wheels steered by phi."""
    color = color or COLORS["robot"]
    L = wheelbase
    _place(ax, _rectangle(0.5 * L, 0.0, 1.5 * L, 0.62 * L), q, facecolor=color,
           edgecolor="black", linewidth=0.6, alpha=alpha, label=label, zorder=zorder)
    x, y, theta = (float(v) for v in np.asarray(q, dtype=float)[:3])
    for side in (-1, 1):
        _place(ax, _rectangle(0.0, side * 0.36 * L, 0.32 * L, 0.1 * L), q, facecolor="black",
               edgecolor="black", zorder=zorder + 1)
        hub = rotate(np.array([L, side * 0.36 * L]), theta) + np.array([x, y])
        wheel = np.array(_rectangle(0.0, 0.0, 0.32 * L, 0.1 * L))
        _place(ax, wheel, (hub[0], hub[1], theta + phi), facecolor="black",
               edgecolor="black", zorder=zorder + 1)
    ax.plot(x, y, "k.", markersize=3, zorder=zorder + 2)


def draw_disk(ax, q, radius: float = 0.3, color: str | None = None, alpha: float = 0.9,
              label: str | None = None, zorder: int = 3):
    """Rolling disk seen from above (Figure 2.2): a thin rim along theta and its contact point."""
    color = color or COLORS["robot"]
    r = radius
    _place(ax, _rectangle(0.0, 0.0, 2 * r, 0.18 * r), q, facecolor=color, edgecolor="black",
           linewidth=0.6, alpha=alpha, label=label, zorder=zorder)
    x, y, theta = (float(v) for v in np.asarray(q, dtype=float)[:3])
    tip = np.array([x, y]) + 1.4 * r * np.array([np.cos(theta), np.sin(theta)])
    ax.add_patch(FancyArrowPatch((x, y), tuple(tip), arrowstyle="-|>", mutation_scale=8,
                                 color="black", linewidth=0.8, zorder=zorder + 1))
    ax.add_patch(Circle((x, y), 0.06 * r, color="black", zorder=zorder + 2))


def plot_path(ax, q, label: str | None = None, **style):
    """The planar path of a trajectory ``q`` of shape (K, >=2)."""
    q = np.asarray(q, dtype=float)
    return ax.plot(q[:, 0], q[:, 1], label=label, **style)


def glyphs_along(ax, q, count: int = 5, drawer=draw_unicycle, **style):
    """Draw ``count`` glyphs at evenly spaced samples of a trajectory (first and last included)."""
    q = np.asarray(q, dtype=float)
    for index in np.linspace(0, len(q) - 1, count).round().astype(int):
        drawer(ax, q[index], **style)


def plot_partition(ax, law, highlight=None, cmap="tab20", alpha=0.55, edgecolor="white"):
    """Draw the polyhedral partition of a 2-D explicit law (``explicit.PiecewiseAffineLaw``).

    Every region is filled with its own colour; ``highlight`` (a region index) gets a thick
    outline.  Returns the number of regions drawn.
    """
    colours = mpl.colormaps[cmap]
    drawn = 0
    for k in range(law.region_count):
        vertices = law.region_vertices(k)
        if len(vertices) < 3:
            continue
        ax.add_patch(Polygon(vertices, closed=True, facecolor=colours(k % colours.N),
                             edgecolor=edgecolor, linewidth=0.6, alpha=alpha))
        if highlight is not None and k == highlight:
            ax.add_patch(Polygon(vertices, closed=True, fill=False, edgecolor="black",
                                 linewidth=1.6))
        drawn += 1
    ax.autoscale_view()
    return drawn


def plot_reorganization(ax, result, starts, targets, separation=None, obstacles=(),
                        start_labels=None, target_labels=None, mark_closest=True):
    """Draw a formation switch: starts, targets, each vehicle's path (labelled with its speed),
    obstacles, and the closest approach of every pair that comes within ``separation``
    (or of the closest pair when no separation is given)."""
    from .reorg import closest_approach

    starts, targets = np.asarray(starts, dtype=float), np.asarray(targets, dtype=float)
    for o in obstacles:
        ax.add_patch(Polygon(o.vertices, closed=True, facecolor=COLORS["light"], edgecolor="black"))
    ax.plot(*targets.T, "s", color=COLORS["goal"], markersize=7, label="targets")
    ax.plot(*starts.T, "o", color=COLORS["robot"], markersize=6, label="vehicles")
    for k, (x, y) in enumerate(starts):
        ax.annotate(start_labels[k] if start_labels else str(k), (x, y), xytext=(-12, 6),
                    textcoords="offset points", fontsize=9)
    for k, (x, y) in enumerate(targets):
        ax.annotate(target_labels[k] if target_labels else str(k), (x, y), xytext=(6, 6),
                    textcoords="offset points", fontsize=9, color=COLORS["goal"])
    for motion in result.paths:
        points = motion.position(np.linspace(0, motion.duration, 200))
        ax.plot(*points.T, color=COLORS["path"], linewidth=1.4)
        middle = points[len(points) // 2]
        ax.annotate(f"v={motion.speed:g}", middle, fontsize=7, color=COLORS["neutral"])
    if mark_closest and len(result.paths) > 1:
        pairs = []
        for i in range(len(result.paths)):
            for k in range(i):
                d, t = closest_approach(result.paths[i], result.paths[k])
                pairs.append((d, t, i, k))
        shown = [p for p in pairs if separation is not None and p[0] < separation] or [min(pairs)]
        for d, t, i, k in shown:
            pi, pk = result.paths[i].position(t)[0], result.paths[k].position(t)[0]
            ax.plot(*np.array([pi, pk]).T, "-", color=COLORS["reference"], linewidth=2)
            ax.plot(*np.array([pi, pk]).T, "o", color=COLORS["reference"], markersize=4)
            ax.annotate(f"{d:.1f} at t={t:.0f}", (pi + pk) / 2, xytext=(8, -12),
                        textcoords="offset points", fontsize=8, color=COLORS["reference"])
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def annotate_arrow(ax, start, end, text: str | None = None, color: str = "black",
                   offset=(0.0, 0.0), style: str = "-|>"):
    """An arrow from ``start`` to ``end`` with an optional label at its middle."""
    ax.add_patch(FancyArrowPatch(tuple(start), tuple(end), arrowstyle=style, mutation_scale=10,
                                 color=color, linewidth=1.0, zorder=5))
    if text:
        mid = (np.asarray(start, dtype=float) + np.asarray(end, dtype=float)) / 2 + offset
        ax.annotate(text, mid, color=color, ha="center", va="center")
