"""Motions, their exact closest approach, and paths around obstacles (Sections 8.2-8.3.3).

A vehicle of the reorganisation moves at constant speed along lines and arcs
(:class:`~thesislib.geometry.Piece`) and rests at its target (:class:`Motion`).  The relative
motion of two vehicles is piecewise linear in time where both follow lines, so their closest
approach is the minimum of a quadratic on each piece (:func:`closest_approach`, and
:func:`straight_closest_approaches` for many pairs at once).  A straight move that meets an
obstacle goes around it by the construction of Section 8.3.3 (:func:`obstacle_path`): a
segment to a point ``Q`` beyond a vertex of the obstacle's bounding box, then a circular arc to
the target, checked against the obstacle exactly (its
:meth:`~thesislib.obstacles.Obstacle.meets`), so that any obstacle at rest of
:mod:`thesislib.obstacles` (a :class:`~thesislib.obstacles.Rectangle`, a
:class:`~thesislib.obstacles.Disc`) can stand in the way.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .._validate import positive_integer, positive_number, real_array, short
from ..geometry import Piece
from ..obstacles import Obstacle, Rectangle, as_obstacles

__all__ = [
    "Motion",
    "closest_approach",
    "straight_closest_approaches",
    "ObstaclePath",
    "obstacle_path",
    "motion_meets",
]


@dataclass(frozen=True)
class Motion:
    """A vehicle moving at constant ``speed`` along ``pieces`` (lines and arcs), then at rest.

    Attributes
    ----------
    pieces : tuple of Piece
        The path, each piece starting where the previous ends.
    speed : float
        Constant speed (m/s), positive.

    Raises
    ------
    ValueError
        If ``pieces`` is not a non-empty sequence of :class:`~thesislib.geometry.Piece` or
        ``speed`` is not a positive number.
    """

    pieces: tuple
    speed: float

    def __post_init__(self):
        pieces = tuple(self.pieces) if not isinstance(self.pieces, Piece) else (self.pieces,)
        if not pieces or any(not isinstance(p, Piece) for p in pieces):
            raise ValueError("pieces must be a non-empty sequence of Piece objects")
        object.__setattr__(self, "pieces", pieces)
        object.__setattr__(self, "speed", positive_number(self.speed, "speed"))

    @classmethod
    def straight(cls, start, end, speed: float) -> Motion:
        """A motion along the straight line from ``start`` to ``end``.

        Parameters
        ----------
        start, end : array_like, shape (2,)
        speed : float
            Constant speed (m/s).

        Returns
        -------
        Motion

        Raises
        ------
        ValueError
            If ``start`` or ``end`` is not two finite numbers or ``speed`` is not positive.
        """
        start = real_array(start, "start", shape=(2,))
        end = real_array(end, "end", shape=(2,))
        return cls((Piece("line", start, end),), speed)

    @property
    def start(self) -> np.ndarray:
        """Where the motion starts."""
        return self.pieces[0].start

    @property
    def end(self) -> np.ndarray:
        """Where the motion ends (and rests)."""
        return self.pieces[-1].end

    @functools.cached_property
    def length(self) -> float:
        """Length of the path (m)."""
        return float(sum(p.length for p in self.pieces))

    @property
    def duration(self) -> float:
        """Time to the end of the path (s)."""
        return self.length / self.speed

    @property
    def straight_line(self) -> bool:
        """Whether every piece is a line."""
        return all(p.kind == "line" for p in self.pieces)

    def breakpoints(self) -> list[float]:
        """Times at which the motion changes piece (and arrives).

        Returns
        -------
        list of float
            From 0 to :attr:`duration`, in seconds.
        """
        times, s = [0.0], 0.0
        for p in self.pieces:
            s += p.length
            times.append(s / self.speed)
        return times

    def position(self, t) -> np.ndarray:
        """Positions at the given times; at rest after arrival.

        Parameters
        ----------
        t : float or array_like, shape (K,)
            Times (s), at least 0.

        Returns
        -------
        numpy.ndarray, shape (K, 2)
        """
        s = np.minimum(np.atleast_1d(np.asarray(t, dtype=float)) * self.speed, self.length)
        out = np.empty((len(s), 2))
        offset = 0.0
        for k, p in enumerate(self.pieces):
            last = k == len(self.pieces) - 1
            mask = (s >= offset) & ((s <= offset + p.length) if not last else np.ones_like(s, bool))
            out[mask] = p.at(s[mask] - offset)
            offset += p.length
        return out

    def sample(self, count: int = 200) -> np.ndarray:
        """Positions at ``count`` equally spaced instants from the start to the arrival.

        Parameters
        ----------
        count : int, default 200

        Returns
        -------
        numpy.ndarray, shape (count, 2)

        Raises
        ------
        ValueError
            If ``count`` is not a positive integer.
        """
        return self.position(np.linspace(0.0, self.duration, positive_integer(count, "count")))

    def velocity_on(self, t0: float) -> np.ndarray | None:
        """Constant velocity on the piece active just after ``t0``.

        Parameters
        ----------
        t0 : float
            Time (s).

        Returns
        -------
        numpy.ndarray, shape (2,) or None
            None on an arc (the velocity is not constant); zero after arrival.
        """
        if t0 >= self.duration:
            return np.zeros(2)
        s, offset = t0 * self.speed, 0.0
        for p in self.pieces:
            if s < offset + p.length - 1e-12:
                if p.kind != "line":
                    return None
                return (p.end - p.start) / p.length * self.speed
            offset += p.length
        return np.zeros(2)


def closest_approach(first: Motion, second: Motion, samples: int = 64) -> tuple[float, float]:
    """The smallest distance between two motions over all times, and when it happens.

    Time is split where either motion changes piece or arrives.  Where both move on lines (or
    rest) the relative position is linear and the closest approach is the minimum of a
    quadratic, in closed form; where an arc is involved, the distance is sampled on the piece
    and the best sample refined by a bounded scalar search.

    Parameters
    ----------
    first, second : Motion
    samples : int, default 64
        Samples per time piece that involves an arc.

    Returns
    -------
    distance : float
        The smallest distance (m).
    time : float
        When it happens (s).

    Raises
    ------
    ValueError
        If ``first`` or ``second`` is not a :class:`Motion` or ``samples`` is not a positive
        integer.
    """
    from scipy.optimize import minimize_scalar

    for name, motion in (("first", first), ("second", second)):
        if not isinstance(motion, Motion):
            raise ValueError(f"{name} must be a Motion; got {short(motion)}")
    samples = positive_integer(samples, "samples")
    breaks = sorted(set(first.breakpoints()) | set(second.breakpoints()))
    best, when = math.inf, 0.0
    for k, t0 in enumerate(breaks):
        t1 = breaks[k + 1] if k + 1 < len(breaks) else math.inf
        v1, v2 = first.velocity_on(t0), second.velocity_on(t0)
        p0 = first.position(t0)[0] - second.position(t0)[0]
        if v1 is not None and v2 is not None:
            w = v1 - v2
            ww = float(w @ w)
            tau = 0.0 if ww == 0 else min(max(-float(p0 @ w) / ww, 0.0), t1 - t0)
            candidate, t_candidate = float(np.linalg.norm(p0 + tau * w)), t0 + tau
        else:
            grid = np.linspace(t0, t1, samples)
            d = np.linalg.norm(first.position(grid) - second.position(grid), axis=1)
            i = int(np.argmin(d))
            lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
            refined = minimize_scalar(
                lambda t: float(np.linalg.norm(first.position(t)[0] - second.position(t)[0])),
                bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
            candidate, t_candidate = (float(refined.fun), float(refined.x)) if refined.fun < d[i] \
                else (float(d[i]), float(grid[i]))
        if candidate < best:
            best, when = candidate, t_candidate
    return best, when


@dataclass(frozen=True)
class ObstaclePath:
    """A path from A to B that avoids an obstacle (Section 8.3.3, Figures 8.8-8.11).

    Attributes
    ----------
    pieces : tuple of Piece
        The path.
    straight : bool
        Whether the segment ``[A, B]`` already missed the obstacle; the construction points
        below are then None.
    hit : tuple of numpy.ndarray, optional
        The end points of the part of ``[A, B]`` inside the obstacle's bounding box (for a
        rectangle, the obstacle itself).
    P : numpy.ndarray, optional
        Its midpoint.
    A1 : numpy.ndarray, optional
        ``2P - B``.
    Q0 : numpy.ndarray, optional
        The vertex (of the obstacle's bounding box) used.
    Q : numpy.ndarray, optional
        ``Q0 + push (Q0 - P)``.
    C : numpy.ndarray, optional
    r : float, optional
        Centre and radius of the circle through ``A1``, ``Q`` and ``B``.
    push : float, optional
        The factor ``lambda`` of the push of ``Q`` beyond the vertex.
    alpha : float, optional
        The angle of ``Q`` seen from ``C``.
    beta : float, optional
        ``arccos(d / r)``: the arc spans ``2 beta``.
    vertex_rank : int, optional
        Which vertex was used: 0 for the thesis' choice, higher for the ones tried after it.
    """

    pieces: tuple
    straight: bool
    hit: tuple | None = None
    P: np.ndarray | None = None
    A1: np.ndarray | None = None
    Q0: np.ndarray | None = None
    Q: np.ndarray | None = None
    C: np.ndarray | None = None
    r: float | None = None
    push: float | None = None
    alpha: float | None = None
    beta: float | None = None
    vertex_rank: int | None = None

    @property
    def length(self) -> float:
        """The path's length."""
        return float(sum(p.length for p in self.pieces))


def obstacle_path(a, b, obstacle: Obstacle, push: float | None = None) -> ObstaclePath:
    """The obstacle-avoiding path of Section 8.3.3 (Figures 8.9-8.10).

    If ``[A, B]`` misses the closed obstacle the path is straight (decided exactly by the
    obstacle's :meth:`~thesislib.obstacles.Obstacle.meets`: a segment through a wall however
    thin, or touching a side, goes around).  Otherwise the construction runs on the obstacle's
    :meth:`~thesislib.obstacles.Obstacle.bounding_box` (a rectangle is its own): ``P`` is the
    midpoint of the part of ``[A, B]`` inside the box and ``A1 = 2P - B``; the side (top or
    bottom) whose farther vertex is nearer to ``P`` is chosen and that vertex is ``Q0`` (if no
    push clears the obstacle with it, the other vertices are tried: ``vertex_rank`` records
    which); ``Q = Q0 + push (Q0 - P)``; the vehicle goes straight from ``A`` to ``Q`` and then
    along the circle through ``A1``, ``Q`` and ``B`` (the arc from ``Q`` to ``B`` that avoids
    ``A1``).  With ``push=None`` the smallest push in 0.05, 0.1, ... that keeps the path
    outside the obstacle itself (decided exactly, :meth:`~thesislib.obstacles.Obstacle.meets`)
    is used, so a :class:`~thesislib.obstacles.Disc` is gone around as closely as a rectangle
    is.

    Parameters
    ----------
    a, b : array_like, shape (2,)
        The start ``A`` and the target ``B``.
    obstacle : Obstacle
        An obstacle at rest (:class:`~thesislib.obstacles.Rectangle`,
        :class:`~thesislib.obstacles.Disc` or another shape of the protocol).
    push : float, optional
        A fixed push ``lambda > 0`` (default: the smallest that works).

    Returns
    -------
    ObstaclePath
        The pieces and the points of the construction.

    Raises
    ------
    ValueError
        If ``obstacle`` is not an obstacle or moves, if no vertex and push up to 10 give a path
        outside the obstacle, or for a coordinate above ``1e100`` or a distance from ``a`` to
        ``b`` below ``1e-100`` (their squares would overflow or underflow).

    Examples
    --------
    Around a disc in the way, then straight past it:

    >>> from thesislib.obstacles import Disc
    >>> disc = Disc((5.0, 0.0), 1.0)
    >>> around = obstacle_path((0.0, 0.0), (10.0, 0.0), disc)
    >>> around.straight, motion_meets(around.pieces, [disc]), round(around.length, 2)
    (False, False, 10.3)
    >>> obstacle_path((0.0, 2.0), (10.0, 2.0), disc).straight
    True
    """
    a, b = real_array(a, "a", shape=(2,)), real_array(b, "b", shape=(2,))
    _representable(a, "a", tiny=False)
    _representable(b, "b", tiny=False)
    _representable([math.hypot(*(b - a))], "the distance from a to b", huge=False)
    if not isinstance(obstacle, Obstacle):
        raise ValueError(f"obstacle must be one obstacle (thesislib.obstacles.Rectangle, Disc or "
                         f"another Obstacle); got {short(obstacle)}")
    if obstacle.moving:
        raise ValueError(f"obstacle must be at rest (the reorganisation plans among static "
                         f"obstacles); got {short(obstacle)}, which moves")
    obstacle = _obstacles((obstacle,))[0]
    _representable(_box_bounds(obstacle), "the obstacle's bounding box", tiny=False)
    if push is not None:
        push = positive_number(push, "push")
    box = obstacle.bounding_box()
    hit = box.segment_intersection(a, b)
    # exact: a segment that touches or crosses a thin wall goes around; one that crosses a
    # disc's bounding box but misses the disc goes straight
    if hit is None or not obstacle.meets(Piece("line", a, b)):
        return ObstaclePath(pieces=(Piece("line", a, b),), straight=True)
    P = a + (hit[0] + hit[1]) / 2 * (b - a)
    A1 = 2 * P - b
    V = box.vertices
    d_top = max(np.linalg.norm(V[0] - P), np.linalg.norm(V[1] - P))
    d_bottom = max(np.linalg.norm(V[2] - P), np.linalg.norm(V[3] - P))
    sides = [V[:2], V[2:]] if d_top <= d_bottom else [V[2:], V[:2]]
    # The thesis takes the farther vertex of the chosen side.  When the straight part to it
    # would cut the near corner, the near vertex, then the other side, are tried instead.
    candidates: list[np.ndarray] = []
    for side in sides:
        order = np.argsort([-np.linalg.norm(v - P) for v in side])
        candidates.extend(side[k] for k in order)
    pushes = [push] if push is not None else [0.05 * k for k in range(1, 200)]
    for rank, Q0 in enumerate(candidates):
        for lam in pushes:
            Q = Q0 + lam * (Q0 - P)
            circle = _circle_through(A1, Q, b)
            if circle is None:
                continue
            C, r = circle
            angle_q = math.atan2(Q[1] - C[1], Q[0] - C[0])
            angle_b = math.atan2(b[1] - C[1], b[0] - C[0])
            angle_a1 = math.atan2(A1[1] - C[1], A1[0] - C[0])
            sweep = _sweep_avoiding(angle_q, angle_b, angle_a1)
            pieces = (Piece("line", a, Q),
                      Piece("arc", Q, b, centre=C, radius=r, angle0=angle_q, sweep=sweep))
            if not motion_meets(pieces, (obstacle,)):
                beta = math.acos(min(1.0, np.linalg.norm((Q + b) / 2 - C) / r))
                return ObstaclePath(pieces=pieces, straight=False, P=P, A1=A1, Q0=Q0, Q=Q, C=C,
                                    r=r, push=lam, alpha=angle_q, beta=beta, vertex_rank=rank,
                                    hit=(a + hit[0] * (b - a), a + hit[1] * (b - a)))
    raise ValueError("no vertex and push of Q up to 10 keep the path outside the obstacle")


def motion_meets(pieces, obstacles) -> bool:
    """Whether a path meets any obstacle, decided exactly.

    Parameters
    ----------
    pieces : sequence of Piece
        The path.
    obstacles : sequence of Obstacle
        Closed obstacles at rest (rectangles, discs, ...); touching counts as meeting.

    Returns
    -------
    bool
    """
    return any(o.meets(p) for o in obstacles for p in pieces)


def _obstacles(obstacles) -> tuple:
    """The obstacles of a reorganisation: any obstacle at rest of the protocol (4-tuples read
    as rectangles); a moving one is refused."""
    return as_obstacles(obstacles, static=True, rectangles_from_tuples=True)


def _box_bounds(obstacle) -> list:
    """``[x_min, x_max, y_min, y_max]`` of an obstacle's bounding box."""
    box = obstacle.bounding_box()
    return [box.x_min, box.x_max, box.y_min, box.y_max]


def _circle_through(p1, p2, p3):
    """Centre and radius of the circle through three points (None if collinear)."""
    (x1, y1), (x2, y2), (x3, y3) = p1, p2, p3
    d = 2 * (x1 * (y2 - y3) + x2 * (y3 - y1) + x3 * (y1 - y2))
    if abs(d) < 1e-12:
        return None
    s1, s2, s3 = x1**2 + y1**2, x2**2 + y2**2, x3**2 + y3**2
    cx = (s1 * (y2 - y3) + s2 * (y3 - y1) + s3 * (y1 - y2)) / d
    cy = (s1 * (x3 - x2) + s2 * (x1 - x3) + s3 * (x2 - x1)) / d
    centre = np.array([cx, cy])
    return centre, float(np.linalg.norm(np.asarray(p1) - centre))


def _sweep_avoiding(start, end, avoid):
    """Signed sweep from ``start`` to ``end`` whose arc does not pass through ``avoid``."""
    ccw = (end - start) % (2 * math.pi)
    if (avoid - start) % (2 * math.pi) < ccw:
        return ccw - 2 * math.pi  # the counter-clockwise arc contains it: go clockwise
    return ccw


#: Lengths and speeds :func:`reorganize` accepts: zero, or a magnitude in ``[1e-100, 1e100]``
#: (coordinates: at most 1e100).  Squares, products and sums of a few squares of such numbers
#: are normal floating-point numbers, neither overflowing to ``inf`` nor underflowing to 0 (a
#: vehicle ``2e154`` m away has a squared distance of ``inf``, one ``1e-170`` m away of 0).
_REPRESENTABLE = (1e-100, 1e100)


def _representable(values, name: str, tiny: bool = True, huge: bool = True) -> None:
    """Refuse (``huge``) a magnitude above the representable range, and (``tiny``) a non-zero
    one below it."""
    magnitude = np.abs(np.asarray(values, dtype=float)).ravel()
    low, high = _REPRESENTABLE
    outside = magnitude[(huge & (magnitude > high)) | (tiny & (magnitude > 0) & (magnitude < low))]
    if outside.size:
        expected = (f"0 or of magnitude at least {low:g}" if not huge else
                    f"0 or of magnitude between {low:g} and {high:g}" if tiny
                    else f"of magnitude at most {high:g}")
        raise ValueError(f"{name} must be {expected} (squares must neither overflow nor "
                         f"underflow); got {outside[0]:g}: change the unit of length")


def _clip_segments(A, F, obstacle: Rectangle):
    """Liang-Barsky clipping of every segment ``A[i] -> F[j]`` against one rectangle.

    The same arithmetic as :meth:`Rectangle.segment_intersection`, for all pairs at once.

    Returns
    -------
    t0, t1 : numpy.ndarray, shape (N, M)
        The clipped part, as fractions of each segment.
    hit : numpy.ndarray of bool, shape (N, M)
        Whether the segment meets the closed rectangle.
    """
    a = A[:, None, :]
    d = F[None, :, :] - a
    shape = d.shape[:2]
    t0, t1 = np.zeros(shape), np.ones(shape)
    miss = np.zeros(shape, dtype=bool)
    for p, q in ((-d[..., 0], a[..., 0] - obstacle.x_min), (d[..., 0], obstacle.x_max - a[..., 0]),
                 (-d[..., 1], a[..., 1] - obstacle.y_min), (d[..., 1], obstacle.y_max - a[..., 1])):
        q = np.broadcast_to(q, shape)
        parallel = p == 0
        miss |= parallel & (q < 0)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            r = q / np.where(parallel, 1.0, p)
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    return t0, t1, ~miss & (t0 <= t1)


def straight_closest_approaches(start1, end1, speed1, start2, end2, speed2):
    """The exact closest approach of many pairs of straight motions at once.

    Motion ``1`` of pair ``p`` leaves ``start1[p]`` at time 0, moves at ``speed1[p]`` along the
    segment to ``end1[p]`` and stays there; likewise motion ``2``.  Their difference is linear
    in time on ``[0, T_a]`` (both move), on ``[T_a, T_b]`` (one has arrived) and constant after
    ``T_b``, ``T_a <= T_b`` the two arrival times, so the smallest distance is the minimum of a
    quadratic on each of the first two pieces, in closed form.  This is what
    :func:`closest_approach` computes for two straight motions, vectorised in NumPy.

    Parameters
    ----------
    start1, end1, start2, end2 : array_like, shape (P, 2)
        End points of the segments (m).
    speed1, speed2 : array_like, shape (P,)
        Speeds (m/s), positive.

    Returns
    -------
    distance : numpy.ndarray, shape (P,)
        The smallest distance of each pair (m).
    time : numpy.ndarray, shape (P,)
        When it first happens (s).

    Raises
    ------
    ValueError
        If the arrays do not all hold ``P`` points (or speeds) of finite numbers, or a speed is
        not positive.

    Examples
    --------
    Two vehicles crossing at right angles, one half as fast:

    >>> d, t = straight_closest_approaches([[0, 0]], [[2, 0]], [1.0], [[1, -1]], [[1, 1]], [0.5])
    >>> float(round(d[0], 6)), float(round(t[0], 6))
    (0.447214, 1.2)
    """
    start1 = real_array(start1, "start1", shape=(None, 2))
    P = len(start1)
    end1 = real_array(end1, "end1", shape=(P, 2))
    start2 = real_array(start2, "start2", shape=(P, 2))
    end2 = real_array(end2, "end2", shape=(P, 2))
    speed1 = real_array(speed1, "speed1", shape=(P,))
    speed2 = real_array(speed2, "speed2", shape=(P,))
    for name, speed in (("speed1", speed1), ("speed2", speed2)):
        if np.any(speed <= 0):
            raise ValueError(f"{name} must hold positive speeds")

    def velocity_and_arrival(start, end, speed):
        length = np.linalg.norm(end - start, axis=1)
        safe = np.where(length > 0, length, 1.0)
        velocity = np.where((length > 0)[:, None], (end - start) / safe[:, None] * speed[:, None], 0.0)
        return velocity, length / speed

    def minimum_on(r, w, duration):
        ww = np.einsum("ij,ij->i", w, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(ww > 0, -np.einsum("ij,ij->i", r, w) / np.where(ww > 0, ww, 1.0), 0.0)
        tau = np.clip(tau, 0.0, duration)
        return np.linalg.norm(r + tau[:, None] * w, axis=1), tau

    v1, T1 = velocity_and_arrival(start1, end1, speed1)
    v2, T2 = velocity_and_arrival(start2, end2, speed2)
    first, last = np.minimum(T1, T2), np.maximum(T1, T2)
    r0, w = start1 - start2, v1 - v2
    d_both, tau_both = minimum_on(r0, w, first)
    # after the first arrival only the later vehicle moves
    r_mid = r0 + first[:, None] * w
    w_mid = np.where((T1 > T2)[:, None], v1, np.where((T2 > T1)[:, None], -v2, 0.0))
    d_one, tau_one = minimum_on(r_mid, w_mid, last - first)
    later = d_one < d_both
    return np.where(later, d_one, d_both), np.where(later, first + tau_one, tau_both)


def _bounding_box(pieces):
    """Corners of an axis-aligned box holding a path (an arc by its whole circle)."""
    points = [p.start for p in pieces] + [p.end for p in pieces]
    for p in pieces:
        if p.kind == "arc":
            points += [p.centre - p.radius, p.centre + p.radius]
    stacked = np.array(points)
    return stacked.min(axis=0), stacked.max(axis=0)


def _crosses(obstacle, a, b) -> bool:
    """Whether the segment ``a -> b`` needs a detour around ``obstacle``: for a rectangle, a
    part of positive length inside it (a segment that only grazes a side is refused, not
    detoured); for any other obstacle, any point in it (its exact ``meets``)."""
    if isinstance(obstacle, Rectangle):
        hit = obstacle.segment_intersection(a, b)
        return hit is not None and hit[1] - hit[0] > 1e-12
    return bool(obstacle.meets(Piece("line", np.asarray(a, float), np.asarray(b, float))))


def _segments_meeting(A, F, obstacle):
    """``(touches, crosses)``, shape (N, M): which segments ``A[i] -> F[j]`` meet the obstacle,
    and which of them need a detour (see :func:`_crosses`).

    A rectangle is clipped for all pairs at once (:func:`_clip_segments`).  Another obstacle is
    decided by its exact ``meets``, pair by pair, for the segments that reach its bounding box
    grown by a margin (the vectorised clipping only selects them, so its rounding cannot hide a
    segment that touches the obstacle)."""
    if isinstance(obstacle, Rectangle):
        t0, t1, hit = _clip_segments(A, F, obstacle)
        return hit, hit & (t1 - t0 > 1e-12)
    x_min, x_max, y_min, y_max = _box_bounds(obstacle)
    margin = 1e-9 * max(x_max - x_min, y_max - y_min, 1.0)
    grown = Rectangle(x_min - margin, x_max + margin, y_min - margin, y_max + margin)
    _, _, near = _clip_segments(A, F, grown)
    crosses = np.zeros(near.shape, dtype=bool)
    for i, j in np.argwhere(near):
        crosses[i, j] = obstacle.meets(Piece("line", A[i], F[j]))
    return crosses, crosses


def _path_pieces(a, b, obstacles):
    """Straight, or around the first obstacle in the way; None if no path avoids them all."""
    pieces = (Piece("line", np.asarray(a, float), np.asarray(b, float)),)
    for obstacle in obstacles:
        if _crosses(obstacle, a, b):
            try:
                pieces = obstacle_path(a, b, obstacle).pieces
            except ValueError:
                return None
            break
    if motion_meets(pieces, obstacles):
        return None
    return pieces
