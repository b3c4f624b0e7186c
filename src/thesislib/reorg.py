"""Optimal reorganisation of a vehicle formation by dynamic programming (Chapter 8).

N holonomic vehicles at ``starts`` move at constant speed, each along a straight segment, to
N distinct points chosen among the M >= N ``targets``, and stay there once they arrive.  The
dynamic programme of Section 8.3 allocates vehicle ``i`` at stage ``i``; a state is
``(i, V, S)`` with ``S`` the set of targets available to vehicles ``1..i`` (a bit set held in
an integer, Section 8.4.2) and ``V`` their speed indices (a base-k numeral, Section 8.4.1).

* Without separation the recursion (8.2) is exact: with the largest travel time as objective,
  ``f(i, S) = min_{j in S} max(d_ij / v_i, f(i - 1, S \\ {j}))``.
* With a separation ``epsilon`` the recursion (8.6) rejects a move ``i -> j`` that comes within
  ``epsilon`` of the *stored best* sub-allocation of the vehicles before it (the collision
  recursion (8.5), Algorithm 3).  Every solution it returns is collision-free, but it need
  not be optimal: :func:`reorganize` with ``method="exhaustive"`` is the reference.

Pairwise collisions are decided exactly: the relative motion of two vehicles is piecewise
linear in time (each moves, then waits), so the closest approach on each piece is the
minimum of a quadratic.

A path that meets a rectangular obstacle goes around it by the construction of Section 8.3.3
(a segment to a point ``Q`` beyond a corner, then a circular arc to the target).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ._validate import (
    nonnegative_integer,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
)

__all__ = [
    "set_bits",
    "bits_to_set",
    "encode_sequence",
    "decode_sequence",
    "split_sequence",
    "Obstacle",
    "Piece",
    "Motion",
    "closest_approach",
    "motion_meets",
    "ObstaclePath",
    "obstacle_path",
    "ReorgStatus",
    "Reorganization",
    "MAX_STATES",
    "dp_state_estimate",
    "reorganize",
]

OBJECTIVES = ("max_time", "total_time", "total_distance")


# ---------------------------------------------------------------------------------------------
# Bit sets and base-k numerals (Section 8.4)
# ---------------------------------------------------------------------------------------------


def set_bits(elements) -> int:
    """The bit set of a collection of non-negative integers (bit ``j`` set for element ``j``).

    Parameters
    ----------
    elements : iterable of int
        Non-negative integers.

    Returns
    -------
    int
    """
    try:
        elements = list(elements)
    except TypeError:
        raise ValueError(f"elements must be a collection of integers; got {short(elements)}") from None
    value = 0
    for j in elements:
        value |= 1 << nonnegative_integer(j, "set elements")
    return value


def bits_to_set(value: int) -> list[int]:
    """The elements of a bit set, in increasing order.

    Parameters
    ----------
    value : int
        A non-negative bit set.

    Returns
    -------
    list of int
    """
    value = nonnegative_integer(value, "value")
    return [j for j in range(value.bit_length()) if value >> j & 1]


def encode_sequence(digits, base: int) -> int:
    """A sequence of digits in ``range(base)`` as a base-``base`` numeral (Example 5).

    Parameters
    ----------
    digits : sequence of int
        The sequence, most significant digit first.
    base : int
        At least 2.

    Returns
    -------
    int
    """
    base = positive_integer(base, "base")
    value = 0
    for d in digits:
        d = nonnegative_integer(d, "digits")
        if d >= base:
            raise ValueError(f"digits must lie in range({base}); got {d}")
        value = value * base + d
    return value


def decode_sequence(value: int, length: int, base: int) -> list[int]:
    """Inverse of :func:`encode_sequence` for a sequence of ``length`` digits.

    Parameters
    ----------
    value : int
        A numeral below ``base ** length``.
    length : int
        Number of digits.
    base : int
        At least 2.

    Returns
    -------
    list of int
    """
    value = nonnegative_integer(value, "value")
    length, base = nonnegative_integer(length, "length"), positive_integer(base, "base")
    digits = []
    for _ in range(length):
        value, d = divmod(value, base)
        digits.append(d)
    return digits[::-1]


def split_sequence(value: int, base: int) -> tuple[int, int]:
    """Split the last digit off a sequence numeral (V DIV k, V MOD k).

    Parameters
    ----------
    value : int
        A numeral of :func:`encode_sequence`.
    base : int
        At least 2.

    Returns
    -------
    (int, int)
        The sequence without its last digit, and the last digit.
    """
    return divmod(nonnegative_integer(value, "value"), positive_integer(base, "base"))


# ---------------------------------------------------------------------------------------------
# Motions and exact closest approach
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned rectangular obstacle ``[x_min, x_max] x [y_min, y_max]`` (Section 8.3.3).

    Attributes
    ----------
    x_min, x_max, y_min, y_max : float
        The sides (m); ``x_min < x_max`` and ``y_min < y_max``.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self):
        for name in ("x_min", "x_max", "y_min", "y_max"):
            object.__setattr__(self, name, real_number(getattr(self, name), name))
        values = (self.x_min, self.x_max, self.y_min, self.y_max)
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError(f"obstacle minimum must be below its maximum; got {values}")

    @property
    def vertices(self) -> np.ndarray:
        """Q1, Q2 (top left, top right), Q3, Q4 (bottom right, bottom left)."""
        return np.array([[self.x_min, self.y_max], [self.x_max, self.y_max],
                         [self.x_max, self.y_min], [self.x_min, self.y_min]])

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        """Whether points lie in the rectangle grown by ``margin``.

        Parameters
        ----------
        points : array_like, shape (2,) or (K, 2)
        margin : float, default 0.0
            Growth of every side (m).

        Returns
        -------
        numpy.ndarray of bool, shape (K,)
        """
        p = np.atleast_2d(points)
        return ((p[:, 0] >= self.x_min - margin) & (p[:, 0] <= self.x_max + margin)
                & (p[:, 1] >= self.y_min - margin) & (p[:, 1] <= self.y_max + margin))

    def meets(self, piece: Piece) -> bool:
        """Whether a line or arc has a point in the closed rectangle, decided exactly.

        A segment meets the rectangle when Liang-Barsky clipping leaves a non-empty part of it
        (a touching segment counts).  An arc meets it when one of its ends lies in the
        rectangle or when it crosses one of the four edges: the crossings of the circle with an
        edge's line have a closed form, and each is kept if it lies on the edge and within the
        arc's angular range.  No sampling is involved, so a thin wall cannot slip between
        samples.

        Parameters
        ----------
        piece : Piece

        Returns
        -------
        bool
        """
        if piece.kind == "line":
            return self.segment_intersection(piece.start, piece.end) is not None
        if np.any(self.contains(np.array([piece.start, piece.end]))):
            return True
        assert piece.centre is not None  # every arc has one (Piece.__post_init__)
        cx, cy = (float(v) for v in piece.centre)
        r = float(piece.radius)
        for axis, value, low, high in ((0, self.x_min, self.y_min, self.y_max),
                                       (0, self.x_max, self.y_min, self.y_max),
                                       (1, self.y_min, self.x_min, self.x_max),
                                       (1, self.y_max, self.x_min, self.x_max)):
            offset = value - (cx if axis == 0 else cy)
            if abs(offset) > r:
                continue
            half = math.sqrt(max(r * r - offset * offset, 0.0))
            centre_other = cy if axis == 0 else cx
            for other in (centre_other - half, centre_other + half):
                if not low <= other <= high:
                    continue
                px, py = (value, other) if axis == 0 else (other, value)
                if _on_arc(math.atan2(py - cy, px - cx), piece.angle0, piece.sweep):
                    return True
        return False

    def segment_intersection(self, a, b):
        """The part of the segment ``a -> b`` inside the rectangle (Liang-Barsky clipping).

        Parameters
        ----------
        a, b : array_like, shape (2,)
            End points.

        Returns
        -------
        (float, float) or None
            ``(t0, t1)``, fractions of ``a -> b``; None if the segment misses the rectangle.
        """
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        d = b - a
        t0, t1 = 0.0, 1.0
        for p, q in ((-d[0], a[0] - self.x_min), (d[0], self.x_max - a[0]),
                     (-d[1], a[1] - self.y_min), (d[1], self.y_max - a[1])):
            if p == 0:
                if q < 0:
                    return None
                continue
            with np.errstate(over="ignore"):      # a denormal direction gives +-inf: fine
                r = q / p
            if p < 0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                return None
        return t0, t1


@dataclass(frozen=True)
class Piece:
    """A line ``start -> end`` or a circular arc of a path.

    Attributes
    ----------
    kind : {"line", "arc"}
    start, end : numpy.ndarray, shape (2,)
        End points.
    centre : numpy.ndarray, shape (2,), optional
        Centre of an arc.
    radius : float
        Radius of an arc (m).
    angle0 : float
        Angle of ``start`` seen from the centre (rad).
    sweep : float
        Signed angle the arc sweeps (rad, positive anticlockwise).
    """

    kind: str
    start: np.ndarray
    end: np.ndarray
    centre: np.ndarray | None = None
    radius: float = 0.0
    angle0: float = 0.0
    sweep: float = 0.0

    def __post_init__(self):
        if self.kind not in ("line", "arc"):
            raise ValueError(f"kind must be 'line' or 'arc'; got {short(self.kind)}")
        if self.kind == "arc" and (self.centre is None or not self.radius > 0):
            raise ValueError("an arc needs a centre and a positive radius")

    @property
    def length(self) -> float:
        """Length of the piece (m)."""
        if self.kind == "line":
            return float(np.linalg.norm(self.end - self.start))
        return abs(self.sweep) * self.radius

    def at(self, s) -> np.ndarray:
        """Points at arc lengths from the start of the piece.

        Parameters
        ----------
        s : array_like, shape (K,)
            Arc lengths (m), in ``[0, length]``.

        Returns
        -------
        numpy.ndarray, shape (K, 2)
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        L = self.length
        if L == 0:
            return np.tile(self.start, (len(s), 1))
        f = np.clip(s / L, 0.0, 1.0)
        if self.kind == "line":
            return self.start + f[:, None] * (self.end - self.start)
        assert self.centre is not None
        angle = self.angle0 + f * self.sweep
        return self.centre + self.radius * np.column_stack([np.cos(angle), np.sin(angle)])


@dataclass(frozen=True)
class Motion:
    """A vehicle moving at constant ``speed`` along ``pieces`` (lines and arcs), then at rest.

    Attributes
    ----------
    pieces : tuple of Piece
        The path, each piece starting where the previous ends.
    speed : float
        Constant speed (m/s), positive.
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

    @property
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
    """A path from A to B that avoids a rectangle (Section 8.3.3, Figures 8.8-8.11).

    Attributes
    ----------
    pieces : tuple of Piece
        The path.
    straight : bool
        Whether the segment ``[A, B]`` already missed the obstacle; the construction points
        below are then None.
    hit : tuple of numpy.ndarray, optional
        The end points of the part of ``[A, B]`` inside the obstacle.
    P : numpy.ndarray, optional
        Its midpoint.
    A1 : numpy.ndarray, optional
        ``2P - B``.
    Q0 : numpy.ndarray, optional
        The vertex used.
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

    If ``[A, B]`` misses the obstacle the path is straight.  Otherwise: ``P`` is the midpoint
    of the part of ``[A, B]`` inside the obstacle and ``A1 = 2P - B``; the side (top or bottom)
    whose farther vertex is nearer to ``P`` is chosen and that vertex is ``Q0`` (if no push
    clears the obstacle with it, the other vertices are tried: ``vertex_rank`` records which);
    ``Q = Q0 + push (Q0 - P)``; the vehicle goes straight from ``A`` to ``Q`` and then along the
    circle through ``A1``, ``Q`` and ``B`` (the arc from ``Q`` to ``B`` that avoids ``A1``).
    With ``push=None`` the smallest push in 0.05, 0.1, ... that keeps the path outside the
    obstacle (decided exactly, :meth:`Obstacle.meets`) is used.

    Parameters
    ----------
    a, b : array_like, shape (2,)
        The start ``A`` and the target ``B``.
    obstacle : Obstacle
    push : float, optional
        A fixed push ``lambda > 0`` (default: the smallest that works).

    Returns
    -------
    ObstaclePath
        The pieces and the points of the construction.

    Raises
    ------
    ValueError
        If no vertex and push up to 10 give a path outside the obstacle.
    """
    a, b = real_array(a, "a", shape=(2,)), real_array(b, "b", shape=(2,))
    if not isinstance(obstacle, Obstacle):
        raise ValueError(f"obstacle must be an Obstacle; got {short(obstacle)}")
    if push is not None:
        push = positive_number(push, "push")
    hit = obstacle.segment_intersection(a, b)
    if hit is None or hit[1] - hit[0] < 1e-12:
        return ObstaclePath(pieces=(Piece("line", a, b),), straight=True)
    P = a + (hit[0] + hit[1]) / 2 * (b - a)
    A1 = 2 * P - b
    V = obstacle.vertices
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


def _on_arc(angle: float, start: float, sweep: float, tolerance: float = 1e-12) -> bool:
    """Whether the direction ``angle`` lies on the arc from ``start`` sweeping ``sweep``."""
    turn = (angle - start) % (2 * math.pi) if sweep >= 0 else (start - angle) % (2 * math.pi)
    return turn <= abs(sweep) + tolerance or turn >= 2 * math.pi - tolerance


def motion_meets(pieces, obstacles) -> bool:
    """Whether a path meets any obstacle, decided exactly.

    Parameters
    ----------
    pieces : sequence of Piece
        The path.
    obstacles : sequence of Obstacle
        Closed rectangles; touching a side counts as meeting.

    Returns
    -------
    bool
    """
    return any(o.meets(p) for o in obstacles for p in pieces)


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


# ---------------------------------------------------------------------------------------------
# The problem and its solution
# ---------------------------------------------------------------------------------------------


class ReorgStatus(StrEnum):
    """The status of a :class:`Reorganization`."""

    OPTIMAL = "optimal"         #: proven optimal (exact methods, or the DP without separation)
    FEASIBLE = "feasible"       #: collision-free, not proven optimal (the DP with separation)
    INFEASIBLE = "infeasible"   #: no solution found (by an exact method: none exists)


@dataclass(frozen=True)
class Reorganization:
    """Solution of the reorganisation problem, the result of :func:`reorganize`.

    Attributes
    ----------
    assignment : tuple of int
        ``assignment[i]`` is the 0-based index of vehicle ``i``'s target.
    speeds : tuple of float
        ``speeds[i]`` is its speed.
    time : float
        The objective's value (``inf`` when infeasible).
    paths : tuple of Motion
        The motions.
    states_visited : int
        Number of DP states (or candidate solutions, or search nodes) evaluated.
    status : ReorgStatus
        "optimal" (exact methods, or the DP without separation), "feasible" (the DP with
        separation, or a branch and bound stopped at its node limit) or "infeasible".
    method : str
        The method that produced it.
    """

    assignment: tuple
    speeds: tuple
    time: float
    paths: tuple
    states_visited: int
    status: ReorgStatus
    method: str

    def __post_init__(self):
        object.__setattr__(self, "status", ReorgStatus(self.status))

    @property
    def feasible(self) -> bool:
        """Whether a solution was found."""
        return self.status is not ReorgStatus.INFEASIBLE


def _check(starts, targets, speeds, separation, objective, obstacles):
    # real_array copies: the result never shares memory with the caller's arrays
    A = real_array(starts, "starts", shape=(None, 2))
    F = real_array(targets, "targets", shape=(None, 2))
    if len(A) < 1:
        raise ValueError("starts must hold at least one vehicle")
    if len(F) < len(A):
        raise ValueError(f"targets must number at least as many as the vehicles ({len(A)})")
    if len({tuple(f) for f in F}) != len(F):
        raise ValueError("targets must be distinct points (a duplicate target was given)")
    speeds = tuple(real_array(speeds, "speeds", ndim=None).ravel().tolist())
    if not speeds or any(v <= 0 for v in speeds):
        raise ValueError(f"speeds must be positive numbers; got {speeds}")
    if separation is not None:
        separation = positive_number(separation, "separation")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {objective!r}")
    return A, F, speeds, separation, _obstacles(obstacles)


def _obstacles(obstacles) -> tuple:
    """A tuple of Obstacle from Obstacle objects or (x_min, x_max, y_min, y_max) 4-tuples."""
    if isinstance(obstacles, Obstacle):
        obstacles = (obstacles,)
    try:
        items = tuple(obstacles)
    except TypeError:
        raise ValueError(f"obstacles must be a sequence of Obstacle (or 4-tuples); got "
                         f"{short(obstacles)}") from None
    result = []
    for k, o in enumerate(items):
        if isinstance(o, Obstacle):
            result.append(o)
            continue
        try:
            bounds = real_array(o, f"obstacles[{k}]", shape=(4,))
        except ValueError:
            raise ValueError(f"obstacles[{k}] must be an Obstacle or (x_min, x_max, y_min, "
                             f"y_max); got {short(o)} (wrap a single rectangle in a list)") from None
        result.append(Obstacle(*bounds.tolist()))
    return tuple(result)


class _Instance:
    """Precomputed paths and lengths, and memoised pairwise collision tests."""

    def __init__(self, A, F, speeds, separation, objective, obstacles):
        self.A, self.F, self.speeds = A, F, speeds
        self.separation, self.objective, self.obstacles = separation, objective, obstacles
        N, M = len(A), len(F)
        self.pieces = [[None] * M for _ in range(N)]
        self.D = np.full((N, M), math.inf)
        for i in range(N):
            for j in range(M):
                pieces = _path_pieces(A[i], F[j], obstacles)
                if pieces is not None:
                    self.pieces[i][j] = pieces
                    self.D[i, j] = sum(p.length for p in pieces)
        self._collisions: dict = {}
        self.pair_checks = 0

    def motion(self, i, j, v):
        return Motion(self.pieces[i][j], self.speeds[v])

    def stage_cost(self, i, j, v):
        d = self.D[i, j]
        return d if self.objective == "total_distance" else d / self.speeds[v]

    def combine(self, a, b):
        return max(a, b) if self.objective == "max_time" else a + b

    def collide(self, i, j, vi, k, jk, vk) -> bool:
        key = (i, j, vi, k, jk, vk)
        if key not in self._collisions:
            self.pair_checks += 1
            distance, _ = closest_approach(self.motion(i, j, vi), self.motion(k, jk, vk))
            self._collisions[key] = distance < self.separation
        return self._collisions[key]

    def solution(self, assignment, speed_idx, value, visited, status, method):
        chosen = tuple(self.speeds[d] for d in speed_idx)
        paths = tuple(self.motion(i, assignment[i], speed_idx[i]) for i in range(len(self.A)))
        return Reorganization(tuple(int(j) for j in assignment), chosen, float(value), paths,
                              visited, status, method)


def _path_pieces(a, b, obstacles):
    """Straight, or around the first obstacle in the way; None if no path avoids them all."""
    pieces = (Piece("line", np.asarray(a, float), np.asarray(b, float)),)
    for obstacle in obstacles:
        hit = obstacle.segment_intersection(a, b)
        if hit is not None and hit[1] - hit[0] > 1e-12:
            try:
                pieces = obstacle_path(a, b, obstacle).pieces
            except ValueError:
                return None
            break
    if motion_meets(pieces, obstacles):
        return None
    return pieces


#: Default limit on the states (DP), candidates (exhaustive) or nodes (branch and bound) that
#: :func:`reorganize` may visit: about a gigabyte of memory for the DP.
MAX_STATES = 1_000_000


def dp_state_estimate(n_vehicles: int, n_targets: int, n_speeds: int, separated: bool,
                      objective: str = "max_time") -> int:
    """Number of DP states ``(i, V, S)`` that :func:`reorganize` visits at most.

    At stage ``i`` (vehicles ``0..i``) the set ``S`` of available targets has
    ``M - (N - 1 - i)`` elements and ``V`` one speed per vehicle, so the stage has at most
    ``C(M, |S|) k^(i + 1)`` states, with ``k`` the number of speeds the DP tries (one without a
    separation, where the fastest speed is optimal).

    Parameters
    ----------
    n_vehicles : int
        ``N``.
    n_targets : int
        ``M``, at least ``N``.
    n_speeds : int
        Number of speeds on offer.
    separated : bool
        Whether a separation is imposed.
    objective : str, default "max_time"
        The objective (with ``"total_distance"`` the speed never matters).

    Returns
    -------
    int
    """
    N, M = positive_integer(n_vehicles, "n_vehicles"), positive_integer(n_targets, "n_targets")
    k = positive_integer(n_speeds, "n_speeds") if separated else 1
    return int(sum(math.comb(M, M - (N - 1 - i)) * k ** (i + 1) for i in range(N)))


def reorganize(starts, targets, speeds=(1.0,), separation: float | None = None,
               obstacles=(), objective: str = "max_time", method: str = "dp",
               max_states: int = MAX_STATES) -> Reorganization:
    """Allocate vehicles to targets and choose their speeds (Section 8.2).

    Parameters
    ----------
    starts : array_like, shape (N, 2)
    targets : array_like, shape (M, 2), M >= N, distinct
    speeds : sequence of float
        The finite set of constant speeds a vehicle may choose.
    separation : float, optional
        Minimum distance ``epsilon`` between any two vehicles at all times (8.1); None allows
        collisions.
    obstacles : sequence of Obstacle (or (x_min, x_max, y_min, y_max) tuples)
        Rectangles; a path that meets one goes around it (Section 8.3.3).
    objective : {"max_time", "total_time", "total_distance"}
    method : {"dp", "exhaustive", "branch_and_bound"}
        The dynamic programme of Section 8.3 (Algorithms 1-4); enumeration of every injective
        assignment and speed tuple; or an exact depth-first branch and bound, started from the
        DP's solution and pruned by a relaxation bound (scales past enumeration).
    max_states : int
        A limit on the work: the DP is refused when :func:`dp_state_estimate` exceeds it, the
        enumeration when its number of candidates does, and the branch and bound stops after
        that many nodes (returning its best solution with status "feasible").

    Returns
    -------
    Reorganization
        ``status`` is "infeasible" (with ``time = inf``) when no collision-free solution is
        found (by an exact method: when none exists).

    Raises
    ------
    ValueError
        For bad input, and for a problem too large for the method within ``max_states`` (the
        message gives the estimate and what to use instead).

    Examples
    --------
    Two vehicles swap sides, with two speeds to choose from and half a unit of separation:

    >>> result = reorganize([[0, 0], [1, 0]], [[1, 2], [0, 2]], speeds=(1.0, 2.0),
    ...                     separation=0.5)
    >>> result.assignment, result.speeds, str(result.status)
    ((1, 0), (2.0, 2.0), 'feasible')
    """
    if method not in ("dp", "exhaustive", "branch_and_bound"):
        raise ValueError(f"method must be 'dp', 'exhaustive' or 'branch_and_bound'; got {method!r}")
    A, F, speeds, separation, obstacles = _check(starts, targets, speeds, separation, objective,
                                                 obstacles)
    max_states = positive_integer(max_states, "max_states")
    N, M, K = len(A), len(F), len(speeds)
    if method == "dp":
        estimate = dp_state_estimate(N, M, K, separation is not None, objective)
        if estimate > max_states:
            raise ValueError(
                f"the DP would visit up to {estimate:.3g} states for N = {N}, M = {M}, {K} speeds "
                f"(max_states = {max_states}): too many. Without a separation the problem is an "
                f"assignment problem; with one, use method='branch_and_bound' (exact, stops at "
                f"max_states nodes) or raise max_states if the memory allows")
    if method == "exhaustive":
        candidates = math.perm(M, N) * K**N
        if candidates > max_states:
            raise ValueError(f"exhaustive search would enumerate {candidates:.3g} candidates "
                             f"(max_states = {max_states}); use method='branch_and_bound' or "
                             "method='dp'")
    instance = _Instance(A, F, speeds, separation, objective, obstacles)
    if method == "dp":
        return _dynamic_programme(instance)
    if method == "exhaustive":
        return _exhaustive(instance)
    return _branch_and_bound(instance, max_states)


def _dynamic_programme(inst: _Instance) -> Reorganization:
    """The DP of Section 8.3, Algorithms 1-4.

    ``compute(i, V, S)`` is ``f(i, V, S)`` of (8.2)/(8.6): the best value of allocating
    vehicles ``0..i`` with the speed indices of the base-k numeral ``V`` to targets of the bit
    set ``S`` (Algorithm 2), memoised in ``value`` with the chosen target in ``best_target``.
    With a separation, a move is admitted only if ``collides`` - the collision recursion
    (8.5), Algorithm 3 - finds it clear of the stored best allocation of the vehicles before
    it.  Algorithm 1 tries every speed sequence of the last stage; Algorithm 4 reads the
    allocation back from ``best_target``.  Without a separation the speeds interact through
    nothing, so only the best speed is tried (the fastest for the time objectives).
    """
    N, M, base = len(inst.A), len(inst.F), len(inst.speeds)
    value: dict = {}
    best_target: dict = {}
    collision_memo: dict = {}
    separation, objective = inst.separation, inst.objective
    # Speeds interact only through collisions: without a separation the fastest speed is
    # optimal for the time objectives and any speed for the distance.
    speed_choices: Sequence[int]
    if separation is not None:
        speed_choices = range(base)
    elif objective == "total_distance":
        speed_choices = [0]
    else:
        speed_choices = [int(np.argmax(inst.speeds))]

    def collides(i, vi, j, k, V, S):
        """C(i, v_i, j, k, V, S) of (8.5), Algorithm 3: does i -> j at speed v_i meet the
        stored best allocation of vehicles 0..k to the targets in S at speeds V?"""
        if k < 0:
            return False
        key = (i, vi, j, k, V, S)
        if key in collision_memo:
            return collision_memo[key]
        bj = best_target.get((k, V, S))
        if bj is None:
            collision_memo[key] = False
            return False
        V_prev, vk = split_sequence(V, base)
        result = inst.collide(i, j, vi, k, bj, vk) or collides(i, vi, j, k - 1, V_prev,
                                                               S & ~(1 << bj))
        collision_memo[key] = result
        return result

    def compute(i, V, S):
        """f(i, V, S) of (8.2)/(8.6) for vehicles 0..i, Algorithm 2."""
        key = (i, V, S)
        if key in value:
            return value[key]
        V_prev, vi = split_sequence(V, base)
        best, best_j = math.inf, None
        for j in bits_to_set(S):
            if not math.isfinite(inst.D[i, j]):
                continue
            rest = S & ~(1 << j)
            if i > 0 and bin(rest).count("1") < i:
                continue
            sub = compute(i - 1, V_prev, rest) if i > 0 else 0.0
            if not math.isfinite(sub):
                continue
            if separation is not None and i > 0 and collides(i, vi, j, i - 1, V_prev, rest):
                continue
            candidate = inst.combine(inst.stage_cost(i, j, vi), sub)
            if candidate < best:
                best, best_j = candidate, j
        value[key] = best
        best_target[key] = best_j
        return best

    full = (1 << M) - 1
    best_value, best_V = math.inf, None
    for digits in itertools.product(speed_choices, repeat=N):   # Algorithm 1
        V = encode_sequence(digits, base)
        result = compute(N - 1, V, full)
        if result < best_value:
            best_value, best_V = result, V
    if best_V is None:
        return Reorganization((), (), math.inf, (), len(value), ReorgStatus.INFEASIBLE, "dp")
    assignment, S, V = [0] * N, full, best_V
    for i in range(N - 1, -1, -1):                                # Algorithm 4
        assignment[i] = best_target[(i, V, S)]
        V, _ = split_sequence(V, base)
        S &= ~(1 << assignment[i])
    status = ReorgStatus.OPTIMAL if separation is None else ReorgStatus.FEASIBLE
    return inst.solution(assignment, decode_sequence(best_V, N, base), best_value, len(value),
                         status, "dp")


def _feasible_pairs(inst, assignment, speed_idx):
    if inst.separation is None:
        return True
    N = len(assignment)
    return not any(inst.collide(i, assignment[i], speed_idx[i], k, assignment[k], speed_idx[k])
                   for i in range(N) for k in range(i))


def _exhaustive(inst: _Instance) -> Reorganization:
    N = len(inst.A)
    best, best_solution, visited = math.inf, None, 0
    for targets in itertools.permutations(range(len(inst.F)), N):
        for speed_idx in itertools.product(range(len(inst.speeds)), repeat=N):
            visited += 1
            costs = [inst.stage_cost(i, targets[i], speed_idx[i]) for i in range(N)]
            total = max(costs) if inst.objective == "max_time" else sum(costs)
            if total >= best or not _feasible_pairs(inst, targets, speed_idx):
                continue
            best, best_solution = total, (targets, speed_idx)
    if best_solution is None:
        return Reorganization((), (), math.inf, (), visited, ReorgStatus.INFEASIBLE, "exhaustive")
    return inst.solution(best_solution[0], best_solution[1], best, visited, ReorgStatus.OPTIMAL,
                         "exhaustive")


def _branch_and_bound(inst: _Instance, max_nodes: int = MAX_STATES) -> Reorganization:
    """Exact: depth-first over vehicles, each given a free target and a speed, children in
    increasing stage cost; a node is pruned when ``combine(cost so far, bound)`` cannot beat
    the incumbent, the bound being each remaining vehicle's cheapest free target at its best
    speed (a relaxation).  The incumbent starts as the DP's collision-free solution (when the
    DP fits in ``max_nodes`` states).  After ``max_nodes`` nodes the search stops and returns
    its incumbent with status "feasible" (not proven optimal)."""
    N, M, K = len(inst.A), len(inst.F), len(inst.speeds)
    if dp_state_estimate(N, M, K, inst.separation is not None) <= max_nodes:
        start = _dynamic_programme(inst)
    else:
        start = Reorganization((), (), math.inf, (), 0, ReorgStatus.INFEASIBLE, "dp")
    incumbent = start.time
    best = (list(start.assignment), [inst.speeds.index(v) for v in start.speeds]) \
        if start.feasible else None
    costs = np.array([[[inst.stage_cost(i, j, v) for v in range(K)] for j in range(M)]
                      for i in range(N)])
    cheapest = costs.min(axis=2)
    nodes = 0
    assignment, speed_idx = [0] * N, [0] * N

    def bound(i, free):
        if i == N:
            return 0.0
        per_vehicle = [min(cheapest[k, j] for j in free) for k in range(i, N)]
        return max(per_vehicle) if inst.objective == "max_time" else sum(per_vehicle)

    class _NodeLimit(Exception):
        pass

    def search(i, free, so_far):
        nonlocal incumbent, best, nodes
        nodes += 1
        if nodes > max_nodes:
            raise _NodeLimit
        if i == N:
            if so_far < incumbent:
                incumbent, best = so_far, (list(assignment), list(speed_idx))
            return
        options = sorted((costs[i, j, v], j, v) for j in free for v in range(K)
                          if math.isfinite(costs[i, j, v]))
        for c, j, v in options:
            total = inst.combine(so_far, c)
            if inst.combine(total, bound(i + 1, free - {j})) >= incumbent - 1e-12:
                continue
            if inst.separation is not None and any(
                    inst.collide(i, j, v, k, assignment[k], speed_idx[k]) for k in range(i)):
                continue
            assignment[i], speed_idx[i] = j, v
            search(i + 1, free - {j}, total)

    try:
        search(0, frozenset(range(M)), 0.0)
        complete = True
    except _NodeLimit:
        complete = False
    if best is None:
        if not complete:
            raise ValueError(f"branch and bound stopped after max_states = {max_nodes} nodes "
                             "without a collision-free solution: raise max_states, or relax the "
                             "separation")
        return Reorganization((), (), math.inf, (), nodes, ReorgStatus.INFEASIBLE, "branch_and_bound")
    return inst.solution(best[0], best[1], incumbent, nodes + start.states_visited,
                         ReorgStatus.OPTIMAL if complete else ReorgStatus.FEASIBLE, "branch_and_bound")
