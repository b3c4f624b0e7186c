"""One house style for every figure of the book, and glyphs for the vehicles.

Glyphs are drawn in the vehicle's body frame and placed with the configuration
``q = (x, y, theta)``: the reference point ``(x, y)`` is the midpoint of the rear axle, as in
Figures 2.4 and 2.5 of the thesis.
"""

from __future__ import annotations

import re

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon

from ._validate import positive_integer, positive_number, real_array, real_number, short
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
    "path_and_controls",
    "plot_motion",
    "plot_partition",
    "plot_reorganization",
    "draw_obstacle",
    "annotate_arrow",
    "animate_motion",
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
        "axes.prop_cycle": cycler(color=[COLORS[k] for k in (
            "robot", "reference", "path", "alternative", "goal", "neutral")]),
        "lines.linewidth": 1.6,
        "figure.constrained_layout.use": True,
    })


def new_figure(ncols: int = 1, nrows: int = 1, width: float = 6.4, height: float = 4.0):
    """A figure with a grid of axes in the house style.

    Parameters
    ----------
    ncols, nrows : int, default 1
        Grid of axes.
    width, height : float, default 6.4 and 4.0
        Figure size (inches).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : matplotlib.axes.Axes or numpy.ndarray of Axes

    Raises
    ------
    ValueError
        If a grid size is not a positive integer or a size not a positive number.
    """
    ncols, nrows = positive_integer(ncols, "ncols"), positive_integer(nrows, "nrows")
    width, height = positive_number(width, "width"), positive_number(height, "height")
    use_house_style()
    return plt.subplots(nrows, ncols, figsize=(width, height))


def plane_axes(ax, title: str | None = None, unit: str = "m"):
    """Equal-aspect axes for motion in the plane, labelled ``x`` and ``y`` with a unit.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    title : str, optional
    unit : str, default "m"
        Unit shown in the axis labels.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``.
    """
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    if title:
        ax.set_title(title)
    return ax


def _pose(q, name: str = "q") -> np.ndarray:
    """A finite pose ``(x, y, theta, ...)``: only its first three entries are drawn."""
    q = real_array(q, name, ndim=1)
    if q.size < 3:
        raise ValueError(f"{name} must be a pose (x, y, theta, ...) of shape (>= 3,); got "
                         f"shape {q.shape}")
    return q


def _path(q, name: str, columns: int, gaps: bool = True) -> np.ndarray:
    """States of shape ``(K, >= columns)``, ``K >= 1``; NaN rows (gaps) only if ``gaps``."""
    try:
        array = np.asarray(q)
    except Exception:  # noqa: BLE001 - ragged input
        raise ValueError(f"{name} must be an array of real numbers; got {short(q)}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be an array of real numbers; got {short(q)}")
    array = array.astype(float)
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] < columns:
        raise ValueError(f"{name} must have shape (K, >={columns}), one state per row; got "
                         f"shape {array.shape}")
    if np.any(np.isinf(array)) or (not gaps and np.any(np.isnan(array))):
        raise ValueError(f"{name} must be finite; got {short(q)}")
    return array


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
                  label: str | None = None, zorder: int = 3) -> None:
    """Differential-drive robot (Figure 2.4): body, two wheels on the axle, heading mark.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    q : array_like, shape (3,)
        Pose ``(x, y, theta)``; the axle centre is at ``(x, y)``.
    size : float, default 0.3
        Length scale of the glyph (m).
    color : str, optional
        Fill colour; default the house colour of robots.
    alpha : float, default 0.9
        Opacity of the body.
    label : str, optional
        Legend entry.
    zorder : int, default 3
        Drawing order.

    Raises
    ------
    ValueError
        If ``q`` is not a finite pose of at least three entries, or for a non-positive
        ``size``.
    """
    q = _pose(q, "q")
    s = positive_number(size, "size")
    color = color or COLORS["robot"]
    body = [(-0.35 * s, -0.5 * s), (0.75 * s, -0.5 * s), (1.05 * s, 0.0),
            (0.75 * s, 0.5 * s), (-0.35 * s, 0.5 * s)]
    _place(ax, body, q, facecolor=color, edgecolor="black", linewidth=0.6, alpha=alpha,
           label=label, zorder=zorder)
    for side in (-1, 1):
        _place(ax, _rectangle(0.0, side * 0.56 * s, 0.5 * s, 0.14 * s), q, facecolor="black",
               edgecolor="black", zorder=zorder + 1)
    ax.plot(*np.asarray(q, dtype=float)[:2], "k.", markersize=3, zorder=zorder + 2)


def draw_car(ax, q, phi: float = 0.0, wheelbase: float = 1.0, color: str | None = None,
             alpha: float = 0.9, label: str | None = None, zorder: int = 3) -> None:
    """Car-like robot (Figure 2.5): body, rear wheels on the axle, front wheels steered by phi.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    q : array_like, shape (3,) or (4,)
        Pose ``(x, y, theta, ...)`` of the rear axle centre.
    phi : float, default 0.0
        Steering angle (rad).
    wheelbase : float, default 1.0
        Distance between the axles (m).
    color : str, optional
        Fill colour; default the house colour of robots.
    alpha : float, default 0.9
        Opacity of the body.
    label : str, optional
        Legend entry.
    zorder : int, default 3
        Drawing order.

    Raises
    ------
    ValueError
        If ``q`` is not a finite pose of at least three entries, or for a non-positive
        ``wheelbase`` (``phi`` must be finite).
    """
    q = _pose(q, "q")
    phi = real_number(phi, "phi")
    L = positive_number(wheelbase, "wheelbase")
    color = color or COLORS["robot"]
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
              label: str | None = None, zorder: int = 3) -> None:
    """Rolling disk seen from above (Figure 2.2): a thin rim along theta and its contact point.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    q : array_like, shape (3,)
        Contact point and heading.
    radius : float, default 0.3
        Radius of the disk (m).
    color : str, optional
        Fill colour; default the house colour of robots.
    alpha : float, default 0.9
        Opacity of the body.
    label : str, optional
        Legend entry.
    zorder : int, default 3
        Drawing order.

    Raises
    ------
    ValueError
        If ``q`` is not a finite pose of at least three entries, or for a non-positive
        ``radius``.
    """
    q = _pose(q, "q")
    r = positive_number(radius, "radius")
    color = color or COLORS["robot"]
    _place(ax, _rectangle(0.0, 0.0, 2 * r, 0.18 * r), q, facecolor=color, edgecolor="black",
           linewidth=0.6, alpha=alpha, label=label, zorder=zorder)
    x, y, theta = (float(v) for v in np.asarray(q, dtype=float)[:3])
    tip = np.array([x, y]) + 1.4 * r * np.array([np.cos(theta), np.sin(theta)])
    ax.add_patch(FancyArrowPatch((x, y), tuple(tip), arrowstyle="-|>", mutation_scale=8,
                                 color="black", linewidth=0.8, zorder=zorder + 1))
    ax.add_patch(Circle((x, y), 0.06 * r, color="black", zorder=zorder + 2))


def plot_path(ax, q, label: str | None = None, **style):
    """The planar path of a trajectory.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    q : array_like, shape (K, >=2)
        States whose first two columns are ``(x, y)``.
    label : str, optional
        Legend entry.
    **style
        Passed to ``matplotlib.axes.Axes.plot``.

    Returns
    -------
    list of matplotlib.lines.Line2D

    Raises
    ------
    ValueError
        If ``q`` is not a 2-D array of real numbers with at least two columns (NaN rows are
        allowed: Matplotlib leaves a gap there).
    """
    q = _path(q, "q", 2)
    return ax.plot(q[:, 0], q[:, 1], label=label, **style)


def glyphs_along(ax, q, count: int = 5, drawer=draw_unicycle, **style) -> None:
    """Draw ``count`` glyphs at evenly spaced samples of a trajectory (first and last included).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    q : array_like, shape (K, 3)
        The trajectory.
    count : int, default 5
        Number of glyphs.
    drawer : callable, default draw_unicycle
        ``drawer(ax, q, **style)`` draws one glyph.
    **style
        Passed to ``drawer``.

    Raises
    ------
    ValueError
        If ``q`` is not a finite ``(K, >= 3)`` array, ``count`` is not a positive integer or
        ``drawer`` is not callable.
    """
    q = _path(q, "q", 3, gaps=False)
    count = positive_integer(count, "count")
    if not callable(drawer):
        raise ValueError(f"drawer must be callable: drawer(ax, q, **style); got {short(drawer)}")
    for index in np.linspace(0, len(q) - 1, count).round().astype(int):
        drawer(ax, q[index], **style)


def path_and_controls(t, q, u, title: str, *, label: str = "trajectory", guess=None, extra=(),
                      glyph_times=None, glyph_count: int = 5, glyph_size: float = 0.1,
                      t_max: float | None = None, controls_first: bool = False,
                      control_labels=("v (m/s)", "w (rad/s)"), width: float = 8.6,
                      height: float = 3.8):
    """A unicycle run drawn as two panels: its path in the plane and its controls over time.

    Parameters
    ----------
    t : array_like, shape (K + 1,)
        Sampling instants (s).
    q : array_like, shape (M, 3)
        The path (any resolution, spanning ``t``).
    u : array_like, shape (K, 2)
        The control held on each sampling interval.
    title : str
        Title of the path panel.
    label : str, default "trajectory"
        Legend entry of the path.
    guess : array_like, optional
        A path drawn dashed (an initial guess).
    extra : sequence of (label, path, colour role), default ()
        More paths to draw, each with its own legend entry.
    glyph_times : sequence of float, optional
        Times at which to draw the robot; default ``glyph_count`` evenly spaced glyphs.
    glyph_count, glyph_size : int and float, default 5 and 0.1
        Number and size of the glyphs when ``glyph_times`` is None.
    t_max : float, optional
        Show the controls up to this time only.
    controls_first : bool, default False
        Put the controls on the left (the layout of Figures 6.2-6.3).
    control_labels : (str, str), default ("v (m/s)", "w (rad/s)")
        Legend entries of the two controls.
    width, height : float, default 8.6 and 3.8
        Figure size (inches).

    Returns
    -------
    (Figure, Axes, Axes)
        The figure, the path axes and the controls axes.
    """
    t, q, u = np.asarray(t, dtype=float), np.asarray(q, dtype=float), np.asarray(u, dtype=float)
    fig, axes = new_figure(ncols=2, width=width, height=height)
    ax_u, ax = axes if controls_first else axes[::-1]
    if guess is not None:
        plot_path(ax, guess, color=COLORS["light"], linestyle="--", label="k_aux guess")
    for extra_label, path, colour in extra:
        plot_path(ax, path, color=COLORS[colour], label=extra_label)
    plot_path(ax, q, color=COLORS["path"], label=label)
    if glyph_times is None:
        glyphs_along(ax, q, count=glyph_count, size=glyph_size, alpha=0.7)
    else:
        fine_t = np.linspace(t[0], t[-1], len(q))
        for t_glyph in glyph_times:
            draw_unicycle(ax, q[np.argmin(np.abs(fine_t - t_glyph))], size=glyph_size, alpha=0.6)
    ax.plot(0, 0, "k*", markersize=9)
    ax.legend(fontsize=8, loc="lower left")
    plane_axes(ax, title)
    keep = t[:-1] <= (t_max if t_max is not None else np.inf)
    for j, name in enumerate(control_labels):
        ax_u.step(t[:-1][keep], u[keep, j], where="post", label=name)
    ax_u.set_xlabel("t (s)")
    ax_u.set_ylabel("control")
    ax_u.legend(fontsize=8)
    return fig, ax, ax_u


def plot_motion(ax, motion, count: int = 200, **style):
    """The path of a reorganisation motion.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    motion : thesislib.reorg.Motion
    count : int, default 200
        Number of sampling instants.
    **style
        Passed to ``matplotlib.axes.Axes.plot``.

    Returns
    -------
    list of matplotlib.lines.Line2D

    Raises
    ------
    ValueError
        If ``count`` is below 2 or ``motion`` is not a Motion.
    """
    count = positive_integer(count, "count")
    if count < 2:
        raise ValueError(f"count must be at least 2 (a path needs two points); got {count}")
    if not hasattr(motion, "sample"):
        raise ValueError(f"motion must be a thesislib.reorg.Motion; got {short(motion)}")
    return ax.plot(*motion.sample(count).T, **style)


def plot_partition(ax, law, highlight=None, cmap="tab20", alpha=0.55, edgecolor="white"):
    """Draw the polyhedral partition of a 2-D explicit law.

    Every region is filled with its own colour.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    law : thesislib.explicit.PiecewiseAffineLaw
        A law of two parameters.
    highlight : int, optional
        A region index to outline thickly.
    cmap : str, default "tab20"
        Matplotlib colour map of the regions.
    alpha : float, default 0.55
        Opacity of the fills.
    edgecolor : str, default "white"
        Colour of the region edges.

    Returns
    -------
    int
        The number of regions drawn.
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
                        start_labels=None, target_labels=None, mark_closest=True) -> None:
    """Draw a formation switch.

    Starts, targets, each vehicle's path (labelled with its speed), obstacles, and the
    closest approach of every pair that comes within ``separation`` (or of the closest pair
    when no separation is given).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    result : thesislib.reorg.Reorganization
    starts, targets : array_like, shape (N, 2) and (M, 2)
    separation : float, optional
        The separation the solution was asked to keep.
    obstacles : sequence of thesislib.obstacles.Obstacle, default ()
        Obstacles at rest, drawn by :func:`draw_obstacle`.
    start_labels, target_labels : sequence of str, optional
        Labels; default the 0-based indices.
    mark_closest : bool, default True
        Mark the closest approaches.

    Raises
    ------
    ValueError
        For an infeasible plan (nothing to draw), starts that do not match the plan's paths,
        or a separation that is not positive.
    """
    from .reorg import Reorganization, closest_approach
    from .reorg.paths import _obstacles

    if not isinstance(result, Reorganization):
        raise ValueError(f"result must be a thesislib.reorg.Reorganization; got {short(result)}")
    if not result.feasible:
        raise ValueError(f"result is an infeasible plan (status {result.status.value!r}, by "
                         f"{result.method!r}): there are no paths to draw")
    starts = real_array(starts, "starts", shape=(len(result.paths), 2))
    targets = real_array(targets, "targets", shape=(None, 2))
    if len(targets) < len(starts):
        raise ValueError(f"targets must number at least the {len(starts)} starts; got "
                         f"{len(targets)}")
    if separation is not None:
        separation = positive_number(separation, "separation")
    obstacles = _obstacles(obstacles)
    for o in obstacles:
        draw_obstacle(ax, o)
    ax.plot(*targets.T, "s", color=COLORS["goal"], markersize=7, label="targets")
    ax.plot(*starts.T, "o", color=COLORS["robot"], markersize=6, label="vehicles")
    for k, (x, y) in enumerate(starts):
        ax.annotate(start_labels[k] if start_labels else str(k), (x, y), xytext=(-12, 6),
                    textcoords="offset points", fontsize=9)
    for k, (x, y) in enumerate(targets):
        ax.annotate(target_labels[k] if target_labels else str(k), (x, y), xytext=(6, 6),
                    textcoords="offset points", fontsize=9, color=COLORS["goal"])
    for motion in result.paths:
        points = motion.sample(200)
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


def draw_obstacle(ax, obstacle, t: float = 0.0, **style):
    """Draw one obstacle of :mod:`thesislib.obstacles`: a rectangle as a polygon, a disc as a
    circle (where it is at time ``t``); another shape of the protocol as its bounding box,
    dashed.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    obstacle : thesislib.obstacles.Obstacle
    t : float, default 0.0
        Time (s) at which a moving disc is drawn.
    **style
        Matplotlib patch options, over the default (light fill, black edge).

    Returns
    -------
    matplotlib.patches.Patch
        The patch added.

    Raises
    ------
    ValueError
        If ``obstacle`` is not an obstacle, or is a moving obstacle that is not a disc (it has
        no bounding box).
    """
    from .obstacles import Disc, Obstacle, Rectangle

    if not isinstance(obstacle, Obstacle):
        raise ValueError(f"obstacle must be a thesislib.obstacles obstacle; got {short(obstacle)}")
    options = {"facecolor": COLORS["light"], "edgecolor": "black"} | style
    patch: Patch
    if isinstance(obstacle, Disc):
        patch = Circle(tuple(obstacle.centre_at(real_number(t, "t"))), obstacle.radius, **options)
    elif isinstance(obstacle, Rectangle):
        patch = Polygon(obstacle.vertices, closed=True, **options)
    elif obstacle.moving:
        raise ValueError(f"obstacle {short(obstacle)} moves and is not a disc: it has no shape "
                         "to draw")
    else:
        patch = Polygon(obstacle.bounding_box().vertices, closed=True,
                        **({"linestyle": "--"} | options))
    ax.add_patch(patch)
    return patch


def annotate_arrow(ax, start, end, text: str | None = None, color: str = "black",
                   offset=(0.0, 0.0), style: str = "-|>") -> None:
    """An arrow from ``start`` to ``end`` with an optional label at its middle.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    start, end : array_like, shape (2,)
    text : str, optional
        Label.
    color : str, default "black"
    offset : (float, float), default (0, 0)
        Shift of the label from the middle (data units).
    style : str, default ``"-|>"``
        Matplotlib arrow style.
    """
    ax.add_patch(FancyArrowPatch(tuple(start), tuple(end), arrowstyle=style, mutation_scale=10,
                                 color=color, linewidth=1.0, zorder=5))
    if text:
        mid = (np.asarray(start, dtype=float) + np.asarray(end, dtype=float)) / 2 + offset
        ax.annotate(text, mid, color=color, ha="center", va="center")


def animate_motion(trajectories, t, *, background=None, drawer=draw_unicycle, size: float = 0.3,
                   colors=None, circle_radius: float | None = None, frames: int = 48,
                   duration: float = 6.0, title: str = "", width: float = 5.2,
                   height: float = 4.2, dpi: int = 64, unit: str = "m"):
    """An animation of vehicles moving in the plane, as self-contained HTML for the book.

    Each frame draws every vehicle at the same instant with the house glyph (``drawer``) when
    its trajectory has a heading, as a dot otherwise, with the path travelled so far and,
    optionally, a circle of ``circle_radius`` around it (half a separation: two circles touch
    exactly when the vehicles are a separation apart).  Matplotlib renders the frames and
    ``FuncAnimation.to_jshtml`` embeds them with their player in the page: no video encoder
    and no file beside the page.

    Parameters
    ----------
    trajectories : sequence of array_like, each shape (K, 2) or (K, 3)
        Positions ``(x, y)`` or poses ``(x, y, theta)`` of each vehicle at the times ``t``.
    t : array_like, shape (K,)
        Common sample times (s), increasing.
    background : callable, optional
        ``background(ax)`` draws what does not move (targets, obstacles, a reference path).
    drawer : callable, default draw_unicycle
        Glyph for poses, called as ``drawer(ax, q, size=size, color=color)``.
    size : float, default 0.3
        Glyph size (m); dots are drawn at a fixed marker size.
    colors : sequence of str, optional
        One colour per vehicle; default the house colour of robots for all.
    circle_radius : float, optional
        Radius of a circle drawn around each vehicle (m).
    frames : int, default 48
        Number of frames, spread evenly over ``t``.
    duration : float, default 6.0
        Playing time of the whole animation (s).
    title : str, default ""
        Title; the frame's time is appended.
    width, height : float, default 5.2 and 4.2
        Figure size (inches).
    dpi : int, default 64
        Resolution of the frames (the embedded size grows with its square).
    unit : str, default "m"
        Unit of the axes.

    Returns
    -------
    IPython.display.HTML
        The animation with its player; displayed as the cell's output.

    Raises
    ------
    ValueError
        If there is no trajectory or one does not have one row per time (and two or three
        columns), ``frames`` is not an integer of at least 2, or ``colors`` does not give one
        colour per trajectory.
    RuntimeError
        If matplotlib's player still links an external resource after its Font Awesome icons
        are replaced (a matplotlib release that changed the player): the book must stay
        offline.
    """
    from IPython.display import HTML
    from matplotlib.animation import FuncAnimation

    t = np.asarray(t, dtype=float).ravel()
    paths = [np.asarray(q, dtype=float) for q in trajectories]
    if not paths or any(q.ndim != 2 or q.shape[0] != len(t) or q.shape[1] < 2 for q in paths):
        raise ValueError(f"trajectories must be arrays of shape ({len(t)}, 2 or 3), one row per "
                         "time of t")
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 2:
        raise ValueError(f"frames must be an integer of at least 2; got {frames!r}")
    colors = list(colors) if colors is not None else [COLORS["robot"]] * len(paths)
    if len(colors) != len(paths):
        raise ValueError(f"colors must give one colour per trajectory ({len(paths)})")
    fig, ax = new_figure(width=width, height=height)
    fig.set_dpi(dpi)
    plane_axes(ax, unit=unit)
    if background is not None:
        background(ax)
    everything = np.vstack([q[:, :2] for q in paths])
    margin = 0.08 * max(np.ptp(everything[:, 0]), np.ptp(everything[:, 1]), 1e-9) + size
    low, high = everything.min(axis=0) - margin, everything.max(axis=0) + margin
    for q, color in zip(paths, colors, strict=True):
        ax.plot(q[:, 0], q[:, 1], color=color, alpha=0.18, linewidth=1.0)
    trails = [ax.plot([], [], color=color, linewidth=1.6)[0]
              for color in colors]
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_autoscale_on(False)
    moving: list = []
    indices = np.unique(np.linspace(0, len(t) - 1, frames).round().astype(int))

    def draw(k):
        for artist in moving:
            artist.remove()
        moving.clear()
        patches_before, lines_before = len(ax.patches), len(ax.lines)
        for q, color, trail in zip(paths, colors, trails, strict=True):
            trail.set_data(q[: k + 1, 0], q[: k + 1, 1])
            if q.shape[1] >= 3:
                drawer(ax, q[k, :3], size=size, color=color)
            else:
                ax.plot(q[k, 0], q[k, 1], "o", color=color, markersize=6, zorder=4)
            if circle_radius is not None:
                centre = (float(q[k, 0]), float(q[k, 1]))
                ax.add_patch(Circle(centre, circle_radius, fill=False, color=color,
                                    linewidth=0.8, linestyle="--", zorder=3))
        moving.extend(ax.patches[patches_before:])
        moving.extend(ax.lines[lines_before:])
        ax.set_title(f"{title}{', ' if title else ''}t = {t[k]:.1f} s")
        return []

    animation = FuncAnimation(fig, draw, frames=indices, interval=1e3 * duration / len(indices),
                              blit=False)
    # JPEG frames: a third of the size of PNG ones for these flat-coloured plots
    with mpl.rc_context({"animation.embed_limit": 40.0, "animation.frame_format": "jpeg"}):
        html = animation.to_jshtml(default_mode="once")
    plt.close(fig)
    # the player links Font Awesome 4 from a CDN for its button icons: the book stays offline,
    # so the link goes and the icons become characters
    html = re.sub(r'<link rel="stylesheet"[^>]*font-awesome[^>]*>', "", html)
    for icon, symbol in _PLAYER_ICONS.items():
        html = html.replace(f'<i class="fa {icon}"></i>', symbol)
    if '<i class="fa ' in html or re.search(r'(?:href|src)="(?:https?:)?//', html):
        raise RuntimeError("the animation player changed: it still needs an external resource")
    return HTML(html)


#: Characters for the buttons of Matplotlib's JavaScript animation player.
_PLAYER_ICONS = {
    "fa-minus": "&minus;", "fa-plus": "+", "fa-fast-backward": "|&#x25C0;",
    "fa-step-backward": "&#x25C0;|", "fa-play fa-flip-horizontal": "&#x25C0;",
    "fa-pause": "||", "fa-play": "&#x25B6;", "fa-step-forward": "|&#x25B6;",
    "fa-fast-forward": "&#x25B6;|",
}
