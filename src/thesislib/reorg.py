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
  not be optimal.

Exact methods that do not need the DP's exponential state space: without a separation the
problem is a linear (total time, total distance) or bottleneck (largest time) assignment
problem, polynomial (``method="assignment"``); with one it is a 0-1 program with one binary
per move and an exclusion per pair of conflicting moves, solved by HiGHS (``method="milp"``).
``method="exhaustive"`` and ``method="branch_and_bound"`` are the references for small N.

Pairwise collisions are decided exactly: the relative motion of two vehicles is piecewise
linear in time (each moves, then waits), so the closest approach on each piece is the
minimum of a quadratic.

A path that meets a rectangular obstacle goes around it by the construction of Section 8.3.3
(a segment to a point ``Q`` beyond a corner, then a circular arc to the target).
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ._validate import (
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    short,
)
from .geometry import Piece, wrap_angle
from .obstacles import Obstacle, Rectangle, as_obstacles

__all__ = [
    "set_bits",
    "bits_to_set",
    "encode_sequence",
    "decode_sequence",
    "split_sequence",
    "Motion",
    "closest_approach",
    "motion_meets",
    "ObstaclePath",
    "obstacle_path",
    "ReorgStatus",
    "Reorganization",
    "MAX_STATES",
    "dp_state_estimate",
    "METHODS",
    "reorganize",
    "straight_closest_approaches",
    "random_instance",
    "EXECUTION_MODES",
    "Execution",
    "execute",
    "execute_many",
    "OBJECTIVES",
]

#: The criteria of Section 8.2 (p. 137-138): the largest travel time (the thesis' choice), the
#: total travel time and the total distance.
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
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If ``base`` is not a positive integer or a digit is not an integer in ``range(base)``.
    """
    base = _base(base)
    try:
        digits = list(digits)
    except TypeError:
        raise ValueError(f"digits must be a sequence of integers; got {short(digits)}") from None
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
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        If ``base`` is not a positive integer, or ``value`` is negative or not below
        ``base ** length`` (it would need more than ``length`` digits: the leading ones would
        be lost).
    """
    value = nonnegative_integer(value, "value")
    length, base = nonnegative_integer(length, "length"), _base(base)
    too_long = base > 1 and value.bit_length() > length * math.log2(base) + 1
    if too_long or value >= base**length:
        raise ValueError(f"value must be below base ** length = {base}**{length} = "
                         f"{base**length} to have {length} digits; got {value}")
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
        At least 1 (with one speed every digit is 0, and so is the numeral).

    Returns
    -------
    (int, int)
        The sequence without its last digit, and the last digit.
    """
    return divmod(nonnegative_integer(value, "value"), _base(base))


def _base(base) -> int:
    # base 1 is the numeral of one speed: every digit is 0, the numeral 0
    return positive_integer(base, "base")


# ---------------------------------------------------------------------------------------------
# Motions and exact closest approach
# ---------------------------------------------------------------------------------------------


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


def obstacle_path(a, b, obstacle: Rectangle, push: float | None = None) -> ObstaclePath:
    """The obstacle-avoiding path of Section 8.3.3 (Figures 8.9-8.10).

    If ``[A, B]`` misses the closed obstacle the path is straight (decided exactly: a segment
    through a wall however thin, or touching a side, goes around).  Otherwise: ``P`` is the midpoint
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
        If no vertex and push up to 10 give a path outside the obstacle, or for a coordinate
        above ``1e100`` or a distance from ``a`` to ``b`` below ``1e-100`` (their squares
        would overflow or underflow).
    """
    a, b = real_array(a, "a", shape=(2,)), real_array(b, "b", shape=(2,))
    _representable(a, "a", tiny=False)
    _representable(b, "b", tiny=False)
    _representable([math.hypot(*(b - a))], "the distance from a to b", huge=False)
    if not isinstance(obstacle, Obstacle):
        raise ValueError(f"obstacle must be one obstacle (thesislib.obstacles.Rectangle); got "
                         f"{short(obstacle)}")
    obstacle = _obstacles((obstacle,))[0]
    if push is not None:
        push = positive_number(push, "push")
    hit = obstacle.segment_intersection(a, b)
    if hit is None:           # exact: a segment that touches or crosses a thin wall goes around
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
        The value of the objective it minimised (``objective``): the largest travel time (s),
        the total travel time (s) or the total distance (m); ``inf`` when infeasible.
    paths : tuple of Motion
        The motions.
    states_visited : int
        Work done: DP states, candidate solutions (exhaustive), search nodes (branch and
        bound), matchings and assignments solved (assignment) or branch-and-bound nodes of
        HiGHS (MILP).
    status : ReorgStatus
        "optimal" (exact methods, or the DP without separation), "feasible" (the DP with
        separation, a branch and bound stopped at its node limit, or a MILP stopped at its time
        limit) or "infeasible".
    method : str
        The method that produced it.
    gap : float or None
        Relative optimality gap: 0 for a proven optimum, the MILP solver's gap when it stopped
        at its time limit, None where no bound is known (the DP with separation).
    objective : str, default "max_time"
        The criterion of Section 8.2 it minimised, one of :data:`OBJECTIVES`.
    """

    assignment: tuple
    speeds: tuple
    time: float
    paths: tuple
    states_visited: int
    status: ReorgStatus
    method: str
    gap: float | None = None
    objective: str = "max_time"

    def __post_init__(self):
        object.__setattr__(self, "status", ReorgStatus(self.status))
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(self.objective)}")

    @property
    def feasible(self) -> bool:
        """Whether a solution was found."""
        return self.status is not ReorgStatus.INFEASIBLE

    def cost(self, objective: str) -> float:
        """The plan's value under any criterion of Section 8.2, recomputed from its paths.

        With ``l_i`` the length of vehicle ``i``'s path (``|b_i - a_i|`` for a straight move, the
        detour's length where an obstacle is in the way) and ``v_i`` its speed,
        ``"total_distance"`` is ``sum_i l_i``, ``"total_time"`` is ``sum_i l_i / v_i`` and
        ``"max_time"`` is ``max_i l_i / v_i``, the thesis' criterion (p. 137-138).  A plan minimised
        under one criterion can so be compared with the others under every one.

        Parameters
        ----------
        objective : {"max_time", "total_time", "total_distance"}

        Returns
        -------
        float
            In seconds (the times) or metres (the distance); ``inf`` for an infeasible plan.

        Raises
        ------
        ValueError
            If ``objective`` is not one of :data:`OBJECTIVES`.

        Examples
        --------
        >>> plan = reorganize([[0, 0], [0, 3]], [[4, 0], [4, 3], [9, 9]], speeds=(1.0, 2.0),
        ...                   objective="total_distance")
        >>> plan.cost("total_distance"), plan.cost("max_time")
        (8.0, 4.0)
        """
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(objective)}")
        if not self.feasible:
            return math.inf
        if objective == "total_distance":
            return float(sum(p.length for p in self.paths))
        durations = [p.duration for p in self.paths]
        return float(max(durations) if objective == "max_time" else sum(durations))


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
    obstacles = _obstacles(obstacles)
    bounds = np.array([[o.x_min, o.x_max, o.y_min, o.y_max] for o in obstacles]).reshape(-1)
    for name, values in (("starts", A), ("targets", F), ("obstacles", bounds)):
        _representable(values, name, tiny=False)
    _representable(speeds, "speeds")
    if separation is not None:
        _representable([separation], "separation")
    # coordinates of at most 1e100 keep the distances below 3e100: only tiny ones are refused
    _representable(np.hypot(*(F[None, :, :] - A[:, None, :]).transpose(2, 0, 1)),
                   "the distances from starts to targets", huge=False)
    _representable(np.hypot(*(A[None, :, :] - A[:, None, :]).transpose(2, 0, 1)),
                   "the distances between starts", huge=False)
    return A, F, speeds, separation, obstacles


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


def _obstacles(obstacles) -> tuple[Rectangle, ...]:
    """The obstacles at rest of a reorganisation (4-tuples read as rectangles)."""
    return as_obstacles(obstacles, static=True, kinds=(Rectangle,), rectangles_from_tuples=True)


class _Instance:
    """Paths, lengths and pairwise conflicts of one problem.

    The straight distances and the segment-against-rectangle tests are computed for all
    (vehicle, target) pairs at once; only the pairs whose segment crosses an obstacle build a
    detour (Section 8.3.3) one by one.  With a separation, the conflicts of all pairs of moves
    (vehicle, target, speed) are decided at once by :func:`straight_closest_approaches` when
    the instance is small enough (at most ``_CONFLICT_TABLE_MOVES`` moves); moves along a detour
    (an arc) go through the scalar :func:`closest_approach`.
    """

    def __init__(self, A, F, speeds, separation, objective, obstacles):
        self.A, self.F, self.speeds = A, F, speeds
        self.separation, self.objective, self.obstacles = separation, objective, obstacles
        N, M = len(A), len(F)
        self.D = np.linalg.norm(F[None, :, :] - A[:, None, :], axis=2)
        self._detours: dict = {}        # (i, j) -> pieces around an obstacle
        if obstacles:
            touches = np.zeros((N, M), dtype=bool)
            crosses = np.zeros((N, M), dtype=bool)
            for obstacle in obstacles:
                t0, t1, hit = _clip_segments(A, F, obstacle)
                touches |= hit
                crosses |= hit & (t1 - t0 > 1e-12)
            self.D[touches & ~crosses] = math.inf    # grazes a side: _path_pieces refuses it
            for i, j in np.argwhere(crosses):
                pieces = _path_pieces(A[i], F[j], obstacles)
                if pieces is None:
                    self.D[i, j] = math.inf
                else:
                    self._detours[(int(i), int(j))] = pieces
                    self.D[i, j] = sum(p.length for p in pieces)
        self._collisions: dict = {}
        self._table: np.ndarray | None = None
        self.pair_checks = 0

    def pieces(self, i, j) -> tuple:
        """The path of vehicle ``i`` to target ``j`` (a detour, or the straight segment)."""
        detour = self._detours.get((i, j))
        if detour is not None:
            return detour
        return (Piece("line", self.A[i], self.F[j]),)

    def motion(self, i, j, v):
        return Motion(self.pieces(i, j), self.speeds[v])

    def stage_cost(self, i, j, v):
        d = self.D[i, j]
        return d if self.objective == "total_distance" else d / self.speeds[v]

    def combine(self, a, b):
        return max(a, b) if self.objective == "max_time" else a + b

    def move_index(self, i, j, v) -> int:
        return (i * len(self.F) + j) * len(self.speeds) + v

    def conflict_table(self) -> np.ndarray:
        """``table[a, b]``: moves ``a`` and ``b`` (indices of :meth:`move_index`) come closer
        than the separation; False for pairs of one vehicle or one target, and for moves
        without a path."""
        if self._table is None:
            self._table = _conflict_table(self)
        return self._table

    def collide(self, i, j, vi, k, jk, vk) -> bool:
        N, M, K = len(self.A), len(self.F), len(self.speeds)
        if self._table is not None or N * M * K <= _CONFLICT_TABLE_MOVES:
            table = self.conflict_table()
            return bool(table[self.move_index(i, j, vi), self.move_index(k, jk, vk)])
        key = (i, j, vi, k, jk, vk)
        if key not in self._collisions:
            self.pair_checks += 1
            distance, _ = closest_approach(self.motion(i, j, vi), self.motion(k, jk, vk))
            self._collisions[key] = distance < self.separation
        return self._collisions[key]

    def solution(self, assignment, speed_idx, value, visited, status, method, gap=None):
        chosen = tuple(self.speeds[d] for d in speed_idx)
        paths = tuple(self.motion(i, assignment[i], speed_idx[i]) for i in range(len(self.A)))
        if gap is None and ReorgStatus(status) is ReorgStatus.OPTIMAL:
            gap = 0.0
        return Reorganization(tuple(int(j) for j in assignment), chosen, float(value), paths,
                              visited, status, method, gap, self.objective)

    def infeasible(self, visited, method) -> Reorganization:
        """The result that says no solution was found."""
        return Reorganization((), (), math.inf, (), visited, ReorgStatus.INFEASIBLE, method,
                              objective=self.objective)


#: Largest number of moves (vehicle, target, speed) for which the conflicts of all pairs are
#: decided at once (a boolean table of this size squared).
_CONFLICT_TABLE_MOVES = 2000

#: Rounds of lazy conflict constraints after which the MILP of a problem of at most
#: ``_CONFLICT_TABLE_MOVES`` moves writes every conflict (see ``_milp``).
_LAZY_ROUNDS = 8


def _clip_segments(A, F, obstacle: Rectangle):
    """Liang-Barsky clipping of every segment ``A[i] -> F[j]`` against one rectangle.

    The same arithmetic as :meth:`Obstacle.segment_intersection`, for all pairs at once.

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


def _moves(inst: _Instance):
    """Vehicle, target and speed index of every move with a path, and its stage cost."""
    N, M, K = len(inst.A), len(inst.F), len(inst.speeds)
    vehicle, target, speed = (a.ravel() for a in np.meshgrid(np.arange(N), np.arange(M),
                                                              np.arange(K), indexing="ij"))
    keep = np.isfinite(inst.D[vehicle, target])
    vehicle, target, speed = vehicle[keep], target[keep], speed[keep]
    lengths = inst.D[vehicle, target]
    speed_values = np.asarray(inst.speeds)[speed]
    cost = lengths if inst.objective == "total_distance" else lengths / speed_values
    return vehicle, target, speed, cost


class _PairContext:
    """What deciding the closest approach of pairs of moves needs, computed once per instance:
    which moves follow a detour, every move's bounding box, and the arcs' samples (a cache)."""

    def __init__(self, inst: _Instance, vehicle, target, speed):
        self.vehicle, self.target, self.speed = vehicle, target, speed
        self.detour = np.array([(int(i), int(j)) in inst._detours
                                for i, j in zip(vehicle, target, strict=True)], dtype=bool)
        self.box_low = np.minimum(inst.A[vehicle], inst.F[target])
        self.box_high = np.maximum(inst.A[vehicle], inst.F[target])
        for m in np.flatnonzero(self.detour):
            self.box_low[m], self.box_high[m] = _bounding_box(
                inst.pieces(int(vehicle[m]), int(target[m])))
        self.sampled: dict = {}


def _pair_distances(inst: _Instance, context: _PairContext, a, b) -> np.ndarray:
    """Closest approach of the moves ``a[k]`` and ``b[k]`` (index arrays), as far as the
    separation test needs it: exact for two straight moves, proved above or below the
    separation for the others (``inf`` for boxes the separation apart)."""
    vehicle, target, speed = context.vehicle, context.target, context.speed
    speeds = np.asarray(inst.speeds)
    straight = ~context.detour[a] & ~context.detour[b]
    distance = np.empty(len(a))
    sa, sb = a[straight], b[straight]
    distance[straight], _ = straight_closest_approaches(
        inst.A[vehicle[sa]], inst.F[target[sa]], speeds[speed[sa]],
        inst.A[vehicle[sb]], inst.F[target[sb]], speeds[speed[sb]])
    # a pair whose bounding boxes are the separation apart cannot conflict: only the rest go
    # through the scalar closest approach (arcs are sampled and refined there)
    curved = np.flatnonzero(~straight)
    low, high = context.box_low, context.box_high
    lower_bound = np.linalg.norm(np.maximum(0.0, np.maximum(
        low[a[curved]] - high[b[curved]], low[b[curved]] - high[a[curved]])), axis=1)
    distance[curved[lower_bound >= inst.separation]] = math.inf
    curved = curved[lower_bound < inst.separation]
    distance[curved] = _sampled_closest_approach(inst, a[curved], b[curved], vehicle, target,
                                                 speed, context.sampled)
    inst.pair_checks += len(a)
    return distance


def _conflicting_pairs(inst: _Instance, vehicle, target, speed, block: int = 200_000):
    """Index pairs ``(a, b)``, ``a < b``, of moves by different vehicles to different targets
    whose closest approach is below the separation, decided ``block`` pairs at a time."""
    n = len(vehicle)
    context = _PairContext(inst, vehicle, target, speed)
    found_a, found_b = [], []
    rows_per_block = max(1, block // max(n, 1))
    for first_row in range(0, n, rows_per_block):
        grid_a, grid_b = np.meshgrid(np.arange(first_row, min(n, first_row + rows_per_block)),
                                     np.arange(n), indexing="ij")
        a, b = grid_a.ravel(), grid_b.ravel()
        keep = (b > a) & (vehicle[a] != vehicle[b]) & (target[a] != target[b])
        a, b = a[keep], b[keep]
        conflict = _pair_distances(inst, context, a, b) < inst.separation
        found_a.append(a[conflict])
        found_b.append(b[conflict])
    if not found_a:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.concatenate(found_a), np.concatenate(found_b)


def _sampled_closest_approach(inst, a, b, vehicle, target, speed, sampled, grid: int = 1025,
                              chunk: int = 2000):
    """Closest approach of pairs of moves of which one at least follows an arc, as far as the
    separation test needs it.

    Every move is sampled on one time grid of step ``h``; for a pair, the smallest sampled
    distance ``d`` is a true distance, and between grid points the distance changes by at
    most ``(v_a + v_b) h / 2``.  So ``d < separation`` proves a conflict and
    ``d - (v_a + v_b) h / 2 >= separation`` proves none; only the pairs in between go through
    :func:`closest_approach` (sampled per piece and refined).  ``sampled`` caches the samples of
    each move across calls."""
    distance = np.empty(len(a))
    if len(a) == 0:
        return distance
    if "times" not in sampled:
        horizon = max(float(np.max(inst.D[np.isfinite(inst.D)])) / min(inst.speeds), 1e-9)
        sampled["times"] = np.linspace(0.0, horizon, grid)
    times = sampled["times"]
    for m in np.unique(np.concatenate([a, b])):
        if int(m) not in sampled:
            sampled[int(m)] = inst.motion(int(vehicle[m]), int(target[m]), int(speed[m])).position(times)
    speeds = np.asarray(inst.speeds)
    slack = (speeds[speed[a]] + speeds[speed[b]]) * (times[1] - times[0]) / 2
    for start in range(0, len(a), chunk):
        part = slice(start, start + chunk)
        first = np.stack([sampled[int(m)] for m in a[part]])
        second = np.stack([sampled[int(m)] for m in b[part]])
        distance[part] = np.linalg.norm(first - second, axis=2).min(axis=1)
    unsure = np.flatnonzero((distance >= inst.separation)
                            & (distance - slack < inst.separation))
    for k in unsure:
        first_motion = inst.motion(int(vehicle[a[k]]), int(target[a[k]]), int(speed[a[k]]))
        second_motion = inst.motion(int(vehicle[b[k]]), int(target[b[k]]), int(speed[b[k]]))
        distance[k] = closest_approach(first_motion, second_motion)[0]
    return distance


def _bounding_box(pieces):
    """Corners of an axis-aligned box holding a path (an arc by its whole circle)."""
    points = [p.start for p in pieces] + [p.end for p in pieces]
    for p in pieces:
        if p.kind == "arc":
            points += [p.centre - p.radius, p.centre + p.radius]
    stacked = np.array(points)
    return stacked.min(axis=0), stacked.max(axis=0)


def _conflict_table(inst: _Instance) -> np.ndarray:
    vehicle, target, speed, _ = _moves(inst)
    index = (vehicle * len(inst.F) + target) * len(inst.speeds) + speed
    n_all = len(inst.A) * len(inst.F) * len(inst.speeds)
    table = np.zeros((n_all, n_all), dtype=bool)
    a, b = _conflicting_pairs(inst, vehicle, target, speed)
    table[index[a], index[b]] = True
    table[index[b], index[a]] = True
    return table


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


def random_instance(seed, n_vehicles: int, n_targets: int | None = None, side: float = 300.0,
                    spacing: float = 0.0, n_obstacles: int = 0,
                    obstacle_size: tuple = (10.0, 60.0)):
    """A seeded random reorganisation problem: points in a square, rectangles between them.

    Starts and targets are drawn uniformly in ``[0, side]^2``, one at a time, each redrawn
    until it keeps ``spacing`` from the starts (or targets) already placed; each obstacle is
    an axis-aligned rectangle with sides drawn in ``obstacle_size``, redrawn until it keeps
    ``spacing / 2`` from every start and target.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Seed (or generator) of the draws.
    n_vehicles : int
    n_targets : int, optional
        Default ``n_vehicles``.
    side : float, default 300.0
        Side of the square (m).
    spacing : float, default 0.0
        Least distance between two starts, between two targets, and (halved) from a point to
        an obstacle (m).
    n_obstacles : int, default 0
    obstacle_size : (float, float), default (10.0, 60.0)
        Range of the rectangles' sides (m).

    Returns
    -------
    starts : numpy.ndarray, shape (N, 2)
    targets : numpy.ndarray, shape (M, 2)
    obstacles : list of Obstacle

    Raises
    ------
    ValueError
        For bad input, or when 1000 draws cannot place a point or an obstacle.

    Examples
    --------
    >>> starts, targets, obstacles = random_instance(1, 3, spacing=20.0, n_obstacles=1)
    >>> starts.shape, targets.shape, len(obstacles)
    ((3, 2), (3, 2), 1)
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
        nonnegative_integer(seed, "seed"))
    N = positive_integer(n_vehicles, "n_vehicles")
    M = N if n_targets is None else positive_integer(n_targets, "n_targets")
    if M < N:
        raise ValueError(f"n_targets must be at least n_vehicles ({N}); got {M}")
    side = positive_number(side, "side")
    spacing = nonnegative_number(spacing, "spacing")
    n_obstacles = nonnegative_integer(n_obstacles, "n_obstacles")
    low, high = (positive_number(v, "obstacle_size") for v in obstacle_size)
    if low > high:
        raise ValueError(f"obstacle_size must be (smallest, largest); got {obstacle_size}")

    def spread(count, what):
        # one point at a time, each redrawn until it keeps the spacing from those placed
        points = np.empty((count, 2))
        for k in range(count):
            for _ in range(1000):
                candidate = rng.uniform(0.0, side, 2)
                if k == 0 or np.min(np.linalg.norm(points[:k] - candidate, axis=1)) >= spacing:
                    points[k] = candidate
                    break
            else:
                raise ValueError(f"cannot place {count} {what} {spacing} apart in a square of "
                                 f"side {side}: lower spacing or raise side")
        return points

    starts, targets = spread(N, "starts"), spread(M, "targets")
    points = np.vstack([starts, targets])
    obstacles = []
    for _ in range(n_obstacles):
        for _ in range(1000):
            w, h = rng.uniform(low, high, 2)
            x, y = rng.uniform(0.0, side - w), rng.uniform(0.0, side - h)
            candidate = Rectangle(x, x + w, y, y + h)
            if not np.any(candidate.contains(points, margin=spacing / 2)):
                obstacles.append(candidate)
                break
        else:
            raise ValueError("cannot place an obstacle clear of the points: fewer or smaller "
                             "obstacles, or a larger side")
    return starts, targets, obstacles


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

    Raises
    ------
    ValueError
        If a count is not a positive integer or ``objective`` is not one of
        :data:`OBJECTIVES`.
    """
    N, M = positive_integer(n_vehicles, "n_vehicles"), positive_integer(n_targets, "n_targets")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(objective)}")
    k = positive_integer(n_speeds, "n_speeds") if separated else 1
    return int(sum(math.comb(M, M - (N - 1 - i)) * k ** (i + 1) for i in range(N)))


METHODS = ("dp", "exhaustive", "branch_and_bound", "assignment", "milp")


def reorganize(starts, targets, speeds=(1.0,), separation: float | None = None,
               obstacles=(), objective: str = "max_time", method: str = "dp",
               max_states: int | None = None, time_limit: float | None = None) -> Reorganization:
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
    method : {"dp", "exhaustive", "branch_and_bound", "assignment", "milp"}
        ``"dp"``: the dynamic programme of Section 8.3 (Algorithms 1-4), exact without a
        separation, a collision-free heuristic with one.  ``"exhaustive"``: enumeration of
        every injective assignment and speed tuple.  ``"branch_and_bound"``: an exact
        depth-first search started from the DP's solution and pruned by a relaxation bound.
        ``"assignment"``: exact and polynomial without a separation (a linear or bottleneck
        assignment problem; refused with a separation).  ``"milp"``: exact with or without a
        separation, a 0-1 program solved by HiGHS.
    max_states : int, optional
        For "dp", "exhaustive" and "branch_and_bound": a limit on the work (default
        :data:`MAX_STATES`).  The DP is refused when :func:`dp_state_estimate` exceeds it, the
        enumeration when its number of candidates does, and the branch and bound stops after
        that many nodes (returning its best solution with status "feasible").
    time_limit : float, optional
        For "milp": seconds the whole call may take, building included (None: no limit).  The
        conflict constraints are generated lazily (only those the solutions violate), and a
        greedy repair of each solution gives feasible plans on the way; when the time runs
        out, the best collision-free plan found is returned with status "feasible" and its gap
        to the best lower bound proved.

    Returns
    -------
    Reorganization
        ``status`` is "infeasible" (with ``time = inf``) when no collision-free solution is
        found (by an exact method: when none exists).

    Raises
    ------
    ValueError
        For bad input (among it a coordinate above ``1e100``, a separation or speed outside
        ``[1e-100, 1e100]``, or a distance from a start to a target or to another start below
        ``1e-100``: their squares would overflow or underflow), for an option
        the method does not use, for a problem too large for the method within
        ``max_states`` (the message says what to use instead), and for a MILP whose
        ``time_limit`` ran out before any collision-free plan was found.

    Examples
    --------
    Two vehicles swap sides, with two speeds to choose from and half a unit of separation:

    >>> result = reorganize([[0, 0], [1, 0]], [[1, 2], [0, 2]], speeds=(1.0, 2.0),
    ...                     separation=0.5)
    >>> result.assignment, result.speeds, str(result.status)
    ((1, 0), (2.0, 2.0), 'feasible')

    The MILP proves the same allocation optimal:

    >>> exact = reorganize([[0, 0], [1, 0]], [[1, 2], [0, 2]], speeds=(1.0, 2.0),
    ...                    separation=0.5, method="milp")
    >>> exact.assignment, str(exact.status), exact.gap
    ((1, 0), 'optimal', 0.0)
    """
    started = time.perf_counter()     # time_limit bounds the whole call
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {short(method)}")
    A, F, speeds, separation, obstacles = _check(starts, targets, speeds, separation, objective,
                                                 obstacles)
    if max_states is not None and method in ("assignment", "milp"):
        raise ValueError(f"max_states limits the DP and the searches; method={method!r} does not "
                         "use it" + (" (use time_limit)" if method == "milp" else ""))
    if time_limit is not None:
        if method != "milp":
            raise ValueError(f"time_limit applies to method='milp' only; got method={method!r}")
        time_limit = positive_number(time_limit, "time_limit")
    if method == "assignment" and separation is not None:
        raise ValueError("method='assignment' cannot honour a separation (it ignores "
                         "collisions); use method='milp' (exact) or method='dp', or pass "
                         "separation=None")
    max_states = MAX_STATES if max_states is None else positive_integer(max_states, "max_states")
    N, M, K = len(A), len(F), len(speeds)
    if method == "dp":
        estimate = dp_state_estimate(N, M, K, separation is not None, objective)
        if estimate > max_states:
            raise ValueError(
                f"the DP would visit up to {estimate:.3g} states for N = {N}, M = {M}, {K} speeds "
                f"(max_states = {max_states}): too many. Use method='assignment' without a "
                f"separation (exact, polynomial) or method='milp' with one (exact), or raise "
                f"max_states if the memory allows")
    if method == "exhaustive":
        candidates = math.perm(M, N) * K**N
        if candidates > max_states:
            raise ValueError(f"exhaustive search would enumerate {candidates:.3g} candidates "
                             f"(max_states = {max_states}); use method='milp' or "
                             "method='branch_and_bound'")
    instance = _Instance(A, F, speeds, separation, objective, obstacles)
    if method == "dp":
        return _dynamic_programme(instance)
    if method == "exhaustive":
        return _exhaustive(instance)
    if method == "assignment":
        return _assignment(instance)
    if method == "milp":
        return _milp(instance, time_limit, started)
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
        V_prev, vk = divmod(V, base)  # split_sequence, unchecked in the inner loop
        result = inst.collide(i, j, vi, k, bj, vk) or collides(i, vi, j, k - 1, V_prev,
                                                               S & ~(1 << bj))
        collision_memo[key] = result
        return result

    def compute(i, V, S):
        """f(i, V, S) of (8.2)/(8.6) for vehicles 0..i, Algorithm 2."""
        key = (i, V, S)
        if key in value:
            return value[key]
        V_prev, vi = divmod(V, base)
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
        return inst.infeasible(len(value), "dp")
    assignment, S, V = [0] * N, full, best_V
    for i in range(N - 1, -1, -1):                                # Algorithm 4
        assignment[i] = best_target[(i, V, S)]
        V, _ = divmod(V, base)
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
        return inst.infeasible(visited, "exhaustive")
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
        start = inst.infeasible(0, "dp")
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
        return inst.infeasible(nodes, "branch_and_bound")
    return inst.solution(best[0], best[1], incumbent, nodes + start.states_visited,
                         ReorgStatus.OPTIMAL if complete else ReorgStatus.FEASIBLE, "branch_and_bound")


#: Matrices up to this many entries test for a perfect matching by a dense linear assignment.
_DENSE_MATCHING = 40_000


def _assignment(inst: _Instance) -> Reorganization:
    """Exact and polynomial without a separation: every vehicle takes its best speed (the
    fastest for the time objectives; speeds never matter for the distance, where the first is
    reported, as the DP does), and the allocation is an assignment problem on the matrix of
    stage costs.  Total time and distance: the linear assignment problem (SciPy's
    ``linear_sum_assignment``).  Largest time: the linear bottleneck assignment problem, by a
    bisection over the sorted costs, from the largest row minimum (a lower bound) up, with a
    maximum bipartite matching as the test (is there a perfect matching using only costs up to
    the threshold?); among the allocations that reach
    the bottleneck, the one of least total cost is returned (one more linear assignment).
    ``states_visited`` counts the matchings and assignments solved."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    N = len(inst.A)
    v = 0 if inst.objective == "total_distance" else int(np.argmax(inst.speeds))
    cost = inst.D if inst.objective == "total_distance" else inst.D / inst.speeds[v]
    finite = np.isfinite(cost)
    solves = 0

    def perfect(mask) -> bool:
        """Whether every vehicle can be matched to its own target using only ``mask``."""
        nonlocal solves
        solves += 1
        if mask.size <= _DENSE_MATCHING:
            # small: a 0-1 linear assignment is cheaper than building a sparse graph
            forbidden = (~mask).astype(float)
            rows, columns = linear_sum_assignment(forbidden)
            return bool(forbidden[rows, columns].sum() == 0)
        matching = maximum_bipartite_matching(csr_matrix(mask), perm_type="column")
        return bool(np.all(matching >= 0))

    def infeasible():
        return inst.infeasible(solves, "assignment")

    if not perfect(finite):
        return infeasible()
    allowed = finite
    if inst.objective == "max_time":
        values = np.unique(cost[finite])
        # every vehicle needs some target: the largest of the row minima is a lower bound
        bound = float(np.max(np.min(np.where(finite, cost, math.inf), axis=1)))
        low, high = int(np.searchsorted(values, bound)), len(values) - 1  # high always matches
        while low < high:
            middle = (low + high) // 2
            if perfect(cost <= values[middle]):
                high = middle
            else:
                low = middle + 1
        allowed = cost <= values[high]
    solves += 1
    # a large finite cost marks a forbidden pair; every allowed allocation costs less than it
    big = float(np.max(cost[finite], initial=1.0)) * (N + 1) + 1.0
    rows, columns = linear_sum_assignment(np.where(allowed, cost, big))
    assignment = np.empty(N, dtype=int)
    assignment[rows] = columns
    chosen = cost[np.arange(N), assignment]
    value = float(chosen.max() if inst.objective == "max_time" else chosen.sum())
    return inst.solution(assignment, [v] * N, value, solves, ReorgStatus.OPTIMAL, "assignment")


def _milp(inst: _Instance, time_limit: float | None, started: float | None = None,
          conflicts: str = "auto") -> Reorganization:
    """Exact with a separation: a 0-1 program solved by HiGHS (``scipy.optimize.milp``), its
    conflict constraints generated lazily, with an anytime result.

    One binary ``x_m`` per move ``m = (vehicle, target, speed)`` with a path; each vehicle makes
    exactly one move, each target receives at most one.  The largest time is an epigraph
    variable ``z >= cost of each vehicle's move``, bounded below by the bottleneck assignment
    without the separation; the sums are linear objectives.

    The separation enters lazily: the program is solved without it, the chosen moves' pairs
    are checked exactly, and for each pair ``(a, b)`` that comes closer than the separation
    the cut ``x_a + sum of x_b' <= 1`` is added, over the moves ``b'`` of ``b``'s vehicle that
    conflict with ``a`` (that vehicle makes one move, so the cut is valid), and the same from
    ``b``'s side; then it is solved again.  This pays where deciding every pair of moves costs
    more than the solves, and where most pairs never meet: on crowded feasible scenes of
    N = 16 it took 0.1 and 0.4 s where writing every conflict first took 15 and 44 s.  On
    infeasible scenes the rounds go on (46 rounds, 8-13 s, against about 1 s written at once),
    so with ``conflicts="auto"`` a problem of at most :data:`_CONFLICT_TABLE_MOVES` moves gets
    every conflict written after :data:`_LAZY_ROUNDS` rounds; ``"lazy"`` and ``"eager"`` fix
    one way.  A solution without conflicts is
    optimal for the full program (its relaxation's optimum is feasible).  A greedy repair of
    each solution (the moves without conflicts kept, the others placed one vehicle at a time on
    the cheapest move that conflicts with none placed) gives feasible plans on the way.

    ``time_limit`` bounds the whole call from ``started`` (building included): when it runs
    out, the best feasible plan found is returned with status "feasible" and its gap to the
    best lower bound proved (the last program's dual bound, or the assignment without the
    separation); an error only when no feasible plan was found.
    """
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    clock = time.perf_counter
    deadline = None if time_limit is None else (
        (clock() if started is None else started) + time_limit)
    N, M = len(inst.A), len(inst.F)
    vehicle, target, speed, cost = _moves(inst)
    n = len(vehicle)
    if n == 0 or len(np.unique(vehicle)) < N:
        return inst.infeasible(0, "milp")
    epigraph = inst.objective == "max_time"
    n_var = n + int(epigraph)
    # HiGHS takes coefficients of 1e15 for errors and tiny ones for zeros: hand it the costs
    # scaled by a power of two (exact) when they are far from 1; values are computed unscaled
    largest = float(np.max(cost))
    scale = 1.0 if 2.0**-10 <= largest <= 2.0**20 else 2.0 ** -round(math.log2(largest))
    unscaled, cost = cost, cost * scale
    moves = np.arange(n)
    rows, cols, vals, lower, upper = [], [], [], [], []

    def add(row_ids, col_ids, values, lo, hi, offset):
        rows.append(np.asarray(row_ids) + offset)
        cols.append(np.asarray(col_ids))
        vals.append(np.asarray(values, dtype=float))
        lower.append(np.asarray(lo, dtype=float))
        upper.append(np.asarray(hi, dtype=float))
        return offset + len(lo)

    offset = add(vehicle, moves, np.ones(n), np.ones(N), np.ones(N), 0)          # one move each
    offset = add(target, moves, np.ones(n), np.zeros(M), np.ones(M), offset)     # a target each
    if epigraph:                                                                  # z >= cost_i
        offset = add(np.concatenate([vehicle, np.arange(N)]),
                     np.concatenate([moves, np.full(N, n)]),
                     np.concatenate([cost, -np.ones(N)]), np.full(N, -np.inf), np.zeros(N),
                     offset)
    objective = np.concatenate([np.zeros(n), [1.0]]) if epigraph else cost
    # the assignment without the separation: a lower bound (exact, polynomial), also on z
    relaxed = _assignment(inst)
    if not relaxed.feasible:
        return inst.infeasible(0, "milp")
    bound = relaxed.time
    lower_z = [relaxed.time * scale] if epigraph else []
    by_vehicle = [np.flatnonzero(vehicle == k) for k in range(N)]
    index = {(int(i), int(j), int(v)): m for m, (i, j, v) in
             enumerate(zip(vehicle, target, speed, strict=True))}
    separated = inst.separation is not None
    context = _PairContext(inst, vehicle, target, speed) if separated else None

    def value_of(chosen) -> float:
        return float(unscaled[chosen].max() if epigraph else unscaled[chosen].sum())

    def conflicts_among(chosen) -> list:
        if not separated or len(chosen) < 2:
            return []
        a, b = np.triu_indices(len(chosen), 1)
        a, b = chosen[a], chosen[b]
        assert context is not None
        close = _pair_distances(inst, context, a, b) < inst.separation
        return list(zip(a[close].tolist(), b[close].tolist(), strict=True))

    def repair(chosen, clashing) -> np.ndarray | None:
        """Keep the moves of vehicles without a conflict, place the others greedily (the
        slowest first, each on its cheapest move that conflicts with none placed)."""
        return place([m for m in chosen if vehicle[m] not in clashing], sorted(
            clashing, key=lambda k: -float(unscaled[chosen[vehicle[chosen] == k]][0])))

    def place(placed, order) -> np.ndarray | None:
        assert context is not None
        for k in order:
            taken = set(target[placed].tolist())
            candidates = np.array([m for m in by_vehicle[k] if target[m] not in taken])
            if len(candidates) == 0:
                return None
            free = np.ones(len(candidates), dtype=bool)
            if placed:
                grid_c, grid_p = np.meshgrid(np.arange(len(candidates)), np.array(placed),
                                             indexing="ij")
                distance = _pair_distances(inst, context, candidates[grid_c.ravel()],
                                           grid_p.ravel()).reshape(grid_c.shape)
                free = np.all(distance >= inst.separation, axis=1)
            if not free.any():
                return None
            options = candidates[free]
            placed.append(int(options[np.argmin(unscaled[options])]))
        return np.array(sorted(placed, key=lambda m: vehicle[m]))

    def cut_row(a, b) -> list:
        """The cut from ``a``'s side against ``b``'s vehicle (moves to ``a``'s target excluded,
        which the target rows already exclude)."""
        assert context is not None
        others = by_vehicle[vehicle[b]]
        others = others[target[others] != target[a]]
        distance = _pair_distances(inst, context, np.full(len(others), a), others)
        return [a, *others[distance < inst.separation].tolist()]

    incumbent: np.ndarray | None = None
    start_moves = np.array([index[(i, int(relaxed.assignment[i]),
                                   inst.speeds.index(relaxed.speeds[i]))] for i in range(N)])
    clashes = conflicts_among(start_moves)
    if not clashes:
        # the assignment that ignores the separation keeps it: optimal
        return inst.solution(relaxed.assignment, [inst.speeds.index(v) for v in relaxed.speeds],
                             relaxed.time, relaxed.states_visited, ReorgStatus.OPTIMAL, "milp")
    incumbent = repair(start_moves, {int(vehicle[m]) for pair in clashes for m in pair})
    cuts: list[list[int]] = []
    seen: set = set()
    if conflicts not in ("auto", "lazy", "eager"):
        raise ValueError(f"conflicts must be 'auto', 'lazy' or 'eager'; got {conflicts!r}")

    def write_every_conflict() -> None:
        """Every conflict at once, one row per move and other vehicle."""
        a, b = _conflicting_pairs(inst, vehicle, target, speed)
        first, second = np.concatenate([a, b]), np.concatenate([b, a])
        rows_of: dict = {}
        for m, other in zip(first.tolist(), second.tolist(), strict=True):
            rows_of.setdefault((m, int(vehicle[other])), [m]).append(other)
        for key, row in rows_of.items():
            if key not in seen:
                seen.add(key)
                cuts.append(row)

    everything_written = conflicts == "eager"
    if everything_written:
        write_every_conflict()
    nodes, solves = 0, 0
    status = ReorgStatus.FEASIBLE
    while True:
        remaining = None if deadline is None else deadline - clock()
        if remaining is not None and remaining <= 0:
            break
        for a, b in clashes:
            for first, second in ((a, b), (b, a)):
                key = (first, int(vehicle[second]))
                if key not in seen:
                    seen.add(key)
                    cuts.append(cut_row(first, second))
        cut_offset = offset
        cut_rows_ids, cut_cols = [], []
        for r, row in enumerate(cuts):
            cut_rows_ids += [cut_offset + r] * len(row)
            cut_cols += row
        shape = (offset + len(cuts), n_var)
        matrix = coo_matrix((np.concatenate(vals + [np.ones(len(cut_cols))]),
                             (np.concatenate(rows + [np.array(cut_rows_ids, dtype=int)]),
                              np.concatenate(cols + [np.array(cut_cols, dtype=int)]))),
                            shape=shape).tocsr()
        options = {"mip_rel_gap": 1e-9, "disp": False}
        if remaining is not None:
            options["time_limit"] = max(remaining, 1e-3)
        # with the largest time, a move slower than the best plan found cannot improve on it
        upper_x = np.ones(n)
        if epigraph and incumbent is not None:
            upper_x[unscaled > value_of(incumbent)] = 0.0
        result = milp(objective, integrality=np.concatenate([np.ones(n), np.zeros(n_var - n)]),
                      bounds=Bounds(np.concatenate([np.zeros(n), lower_z]),
                                    np.concatenate([upper_x, [np.inf] * (n_var - n)])),
                      constraints=LinearConstraint(
                          matrix, np.concatenate(lower + [np.full(len(cuts), -np.inf)]),
                          np.concatenate(upper + [np.ones(len(cuts))])),
                      options=options)
        solves += 1
        nodes += int(getattr(result, "mip_node_count", 0) or 0)
        if result.status == 2:      # the program with a subset of the constraints: exact
            return inst.infeasible(nodes, "milp")
        dual = getattr(result, "mip_dual_bound", None)
        if dual is not None and np.isfinite(dual):
            bound = max(bound, float(dual) / scale)
        if result.x is None:
            if result.status == 1:  # the time ran out before HiGHS found a solution
                break
            raise RuntimeError(f"HiGHS failed on the reorganisation MILP: {result.message}")
        chosen = np.flatnonzero(result.x[:n] > 0.5)
        if (len(chosen) != N or len(np.unique(vehicle[chosen])) != N
                or len(np.unique(target[chosen])) != N):
            raise RuntimeError("HiGHS returned a point that is not an allocation; "
                               f"status {result.status}: {result.message}")
        chosen = chosen[np.argsort(vehicle[chosen])]
        clashes = conflicts_among(chosen)
        if not clashes:
            if incumbent is None or value_of(chosen) <= value_of(incumbent):
                incumbent = chosen
            if result.status == 0:
                status = ReorgStatus.OPTIMAL
                bound = value_of(chosen)
            break
        fixed = repair(chosen, {int(vehicle[m]) for pair in clashes for m in pair})
        if fixed is not None and (incumbent is None or value_of(fixed) < value_of(incumbent)):
            incumbent = fixed
        if result.status != 0:      # stopped at the time limit with a conflicting point
            break
        if (conflicts == "auto" and not everything_written and solves >= _LAZY_ROUNDS
                and n <= _CONFLICT_TABLE_MOVES):
            # many rounds on a small problem: a crowded scene, perhaps infeasible, whose
            # every conflict costs less to write than to find round by round
            everything_written = True
            write_every_conflict()
    if incumbent is None:
        raise ValueError(f"the MILP found no collision-free plan within time_limit = "
                         f"{time_limit} s (best lower bound {bound:.6g}): raise time_limit")
    value = value_of(incumbent)
    assert not conflicts_among(incumbent)      # checked exactly once more: nothing unsafe
    gap = 0.0 if status is ReorgStatus.OPTIMAL else (
        max(0.0, (value - bound) / value) if value > 0 else 0.0)
    if gap <= 1e-9:
        status, gap = ReorgStatus.OPTIMAL, 0.0
    return inst.solution(target[incumbent], speed[incumbent], value, nodes + solves, status,
                         "milp", gap=gap)


# ---------------------------------------------------------------------------------------------
# The plan executed by unicycles (the thesis' future work, 9.2)
# ---------------------------------------------------------------------------------------------


#: How a unicycle executes its planned motion, see :func:`execute`.
EXECUTION_MODES = ("track", "align_first")


@dataclass(frozen=True)
class Execution:
    """Unicycles executing a reorganisation plan, the result of :func:`execute`.

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Instants (s) of the simulation.
    q : numpy.ndarray, shape (K, N, 3)
        Poses ``(x, y, theta)`` of the N vehicles.
    reference : numpy.ndarray, shape (K, N, 2)
        The positions the plan prescribes at those instants (shifted by ``align_time``).
    u : numpy.ndarray, shape (K - 1, N, 2)
        The controls ``(v, w)`` applied on each step.
    mode : str
        One of :data:`EXECUTION_MODES`.
    align_time : float
        How long the vehicles turned on the spot before the plan's clock started (s); 0 in
        mode "track".
    min_separation : float
        Smallest distance between two vehicles over the samples (m): an upper bound of the
        least distance in continuous time (every sample is an exact state).
    separation_certificate : float
        A lower bound of the distance between two vehicles at *every* instant of
        ``[0, t[-1]]`` of the continuous-time motion (m).  On a step each vehicle moves with
        its control held, along an arc (integrated exactly), which stays within
        ``|v w| dt^2 / 8`` of the chord between its two samples; the bound is the least, over
        the steps and the pairs, of the exact closest approach of the two chords less both
        vehicles' deviations.  With ``min_separation`` it brackets the true least distance.
    max_deviation : float
        Largest distance from a vehicle to its planned position (m).
    arrival_error : float
        Largest distance from a vehicle to its target at the end (m).
    """

    t: np.ndarray
    q: np.ndarray
    reference: np.ndarray
    u: np.ndarray
    mode: str
    align_time: float
    min_separation: float
    separation_certificate: float
    max_deviation: float
    arrival_error: float

    def separation(self) -> np.ndarray:
        """Smallest distance between two vehicles at each instant.

        Returns
        -------
        numpy.ndarray, shape (K,)
            In metres; ``inf`` for a single vehicle.
        """
        return _pairwise_minimum(self.q[:, :, :2])

    def keeps(self, separation: float) -> bool | None:
        """Whether the vehicles stayed ``separation`` apart at every instant of the run (8.1).

        Parameters
        ----------
        separation : float
            The distance ``epsilon`` (m), positive.

        Returns
        -------
        bool or None
            True when ``separation_certificate`` proves it for continuous time, False when
            a sample (an exact state) is closer, None when neither is proved (the certificate
            below ``separation``, every sample at or above it).

        Raises
        ------
        ValueError
            If ``separation`` is not a positive number.
        """
        separation = positive_number(separation, "separation")
        if self.separation_certificate >= separation:
            return True
        if self.min_separation < separation:
            return False
        return None


def _pairwise_minimum(points) -> np.ndarray:
    """Smallest pairwise distance at each instant of ``points`` (K, N, 2)."""
    n = points.shape[1]
    if n < 2:
        return np.full(points.shape[0], np.inf)
    i, j = np.triu_indices(n, 1)
    return np.linalg.norm(points[:, i] - points[:, j], axis=-1).min(axis=1)


def _continuous_certificate(q, u, dt: float) -> float:
    """A lower bound of the least pairwise distance of unicycles between their samples.

    ``q`` (K, N, 3) are exact states and ``u`` (K - 1, N, 2) the controls held on each step.
    On a step, vehicle ``i`` moves along an arc with ``|p''| = |v_i w_i|``, so it stays within
    ``|v_i w_i| dt^2 / 8`` of the chord between its samples (the error of linear
    interpolation); the chords of two vehicles have a relative motion linear in time, whose
    closest approach to zero is exact.
    """
    n = q.shape[1]
    if n < 2 or len(u) == 0:
        return float(_pairwise_minimum(q[:, :, :2]).min())
    i, j = np.triu_indices(n, 1)
    r = q[:, i, :2] - q[:, j, :2]
    r0, d = r[:-1], r[1:] - r[:-1]
    dd = np.einsum("kpc,kpc->kp", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dd > 0, -np.einsum("kpc,kpc->kp", r0, d) / np.where(dd > 0, dd, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = np.linalg.norm(r0 + s[..., None] * d, axis=-1)
    bend = dt**2 / 8 * np.abs(u[..., 0] * u[..., 1])
    return float((closest - bend[:, i] - bend[:, j]).min())


def _unicycle_step(state, v, w, dt: float) -> np.ndarray:
    """The exact flow of the unicycle (2.17) over ``dt`` with ``(v, w)`` held: an arc whose
    chord has length ``v dt sin(w dt / 2) / (w dt / 2)`` along ``theta + w dt / 2``."""
    phi = w * dt
    chord = v * dt * np.sinc(phi / (2 * np.pi))
    middle = state[..., 2] + phi / 2
    out = np.empty_like(state)
    out[..., 0] = state[..., 0] + chord * np.cos(middle)
    out[..., 1] = state[..., 1] + chord * np.sin(middle)
    out[..., 2] = state[..., 2] + phi
    return out


def _reference(path: Motion, t: np.ndarray, eps: float = 1e-4):
    """Planned position, heading, speed and turn rate at times ``t`` (at rest before 0 and
    after arrival, with the heading of the nearest piece)."""
    p = path.position(np.maximum(t, 0.0))
    ahead = path.position(np.clip(t + eps, eps, path.duration))
    behind = path.position(np.clip(t - eps, 0.0, path.duration - eps))
    velocity = (ahead - behind) / (np.clip(t + eps, eps, path.duration)
                                   - np.clip(t - eps, 0.0, path.duration - eps))[:, None]
    heading = np.arctan2(velocity[:, 1], velocity[:, 0])
    moving = (t >= 0) & (t < path.duration)
    speed = np.where(moving, path.speed, 0.0)
    turn = np.zeros_like(t)
    for k, piece in enumerate(path.pieces):
        if piece.kind == "arc":
            start, end = path.breakpoints()[k : k + 2]
            on = moving & (t >= start) & (t < end)
            turn[on] = np.sign(piece.sweep) * path.speed / piece.radius
    return p, heading, speed, turn


def _execution_plan(plan, headings, v_max, w_max: float, plan_name: str, headings_name: str):
    """Check one plan and its headings for execution; return the headings and the speed
    limit (default 1.5 times the plan's fastest speed)."""
    if not isinstance(plan, Reorganization):
        raise ValueError(f"{plan_name} must be a Reorganization; got {type(plan).__name__}")
    if not plan.feasible:
        raise ValueError(f"{plan_name} is infeasible: there is nothing to execute")
    headings = real_array(headings, headings_name, shape=(len(plan.paths),))
    fastest = max(p.speed for p in plan.paths)
    v_max = 1.5 * fastest if v_max is None else positive_number(v_max, "v_max")
    for i, path in enumerate(plan.paths):
        if v_max < path.speed:
            raise ValueError(f"v_max={v_max} is below vehicle {i}'s planned speed {path.speed}"
                             + ("" if plan_name == "plan" else f" in {plan_name}"))
        for piece in path.pieces:
            if piece.kind == "arc" and path.speed / piece.radius > w_max + 1e-12:
                raise ValueError(f"vehicle {i}'s path has an arc of radius {piece.radius:.3g} m "
                                 f"that needs a turn rate above w_max={w_max}")
    return headings, v_max


def execute(plan: Reorganization, headings, mode: str = "track", dt: float = 0.01,
            v_max: float | None = None, w_max: float = 1.0, gains=(2.0, 4.0, 3.0),
            settle: float = 2.0) -> Execution:
    """Unicycles (2.17) executing a reorganisation plan with its timing.

    Each vehicle starts at its planned start with the given heading and follows its planned
    position ``p_i(t)`` (the holonomic plan of :func:`reorganize`, constant speed along
    lines and arcs) with the tracking law of Kanayama et al. on the error (2.39),
    ``v = v_d cos e3 + k1 e1``, ``w = w_d + k2 v_d e2 + k3 sin e3``, clipped to
    ``|v| <= v_max``, ``|w| <= w_max``.

    * ``mode="track"``: the plan's clock starts at once; a vehicle whose heading differs from
      its path's first direction lags and swerves while it turns, so the plan's separation
      guarantee does not carry over.
    * ``mode="align_first"``: every vehicle first turns on the spot to its path's direction
      (at ``w_max``), and the plan's clock starts when the slowest has turned, for all
      vehicles at once.  A common time shift keeps every pairwise distance of the plan; along
      straight lines an aligned unicycle reproduces the plan exactly (but for the step in
      which it arrives, less than ``speed dt``), and the vehicles stand apart at their starts
      while they turn.  Arcs need ``speed / radius <= w_max``.

    The control is held on each step of ``dt`` and the unicycle integrated exactly (under a
    constant ``(v, w)`` it moves along an arc), so the samples are states of the
    continuous-time system and ``Execution.separation_certificate`` bounds the distance
    between the samples too.  :func:`execute_many` runs many plans at once.

    Parameters
    ----------
    plan : Reorganization
        A feasible plan.
    headings : array_like, shape (N,)
        Initial headings (rad) of the vehicles.
    mode : {"track", "align_first"}
    dt : float, default 0.01
        Step (s) of the simulation (the control held on each).
    v_max : float, optional
        Speed limit (m/s); default 1.5 times the fastest planned speed.
    w_max : float, default 1.0
        Turn-rate limit (rad/s).
    gains : (float, float, float), default (2, 4, 3)
        ``(k1, k2, k3)``, positive.
    settle : float, default 2.0
        Time simulated after the last planned arrival (s).

    Returns
    -------
    Execution

    Raises
    ------
    ValueError
        For an infeasible plan, headings of the wrong shape, an unknown mode, non-positive
        limits or gains, or an arc tighter than ``w_max`` allows.

    Examples
    --------
    >>> plan = reorganize([[0.0, 0.0], [0.0, 3.0]], [[4.0, 0.0], [4.0, 3.0]], separation=1.0)
    >>> run = execute(plan, [0.0, 0.0], mode="align_first")
    >>> bool(run.max_deviation < 0.01 and run.min_separation > 2.9)
    True
    """
    headings, v_max = _execution_plan(plan, headings, v_max, _turn_limit(w_max), "plan",
                                      "headings")
    options = _execution_options(mode, dt, w_max, gains, settle)
    return _simulate([plan], headings[None, :], np.array([v_max]), *options)[0]


def execute_many(plans, headings, mode: str = "track", dt: float = 0.01,
                 v_max: float | None = None, w_max: float = 1.0, gains=(2.0, 4.0, 3.0),
                 settle: float = 2.0) -> list:
    """Many plans executed by unicycles at once, vectorised over the plans.

    Each plan runs as :func:`execute` runs it, with the same options; the plans with the same
    number of vehicles are simulated together, one array operation per step for all of
    them, so a study of many seeded instances costs about one simulation.

    Parameters
    ----------
    plans : sequence of Reorganization
        Feasible plans.
    headings : sequence of array_like
        ``headings[b]``, shape (N_b,): the initial headings (rad) for ``plans[b]``.
    mode : {"track", "align_first"}
    dt : float, default 0.01
        Step (s).
    v_max : float, optional
        Speed limit (m/s); default, for each plan, 1.5 times its fastest planned speed.
    w_max : float, default 1.0
        Turn-rate limit (rad/s).
    gains : (float, float, float), default (2, 4, 3)
        ``(k1, k2, k3)``, positive.
    settle : float, default 2.0
        Time simulated after each plan's last arrival (s).

    Returns
    -------
    list of Execution
        One per plan, in order; each equals ``execute(plans[b], headings[b], ...)``.

    Raises
    ------
    ValueError
        As :func:`execute`, naming the plan (``plans[b]``); and for ``plans`` and ``headings``
        of different lengths or an empty ``plans``.

    Examples
    --------
    >>> plans = [reorganize([[0.0, 0.0], [0.0, 3.0]], [[4.0, y], [4.0, 3.0]]) for y in (0.0, 1.0)]
    >>> runs = execute_many(plans, [[0.0, 0.0], [0.5, 0.0]], mode="align_first")
    >>> [bool(run.keeps(1.0)) for run in runs]
    [True, True]
    """
    if isinstance(plans, Reorganization):
        raise ValueError("plans must be a sequence of Reorganization; for one plan use execute")
    try:
        plans = list(plans)
        headings = list(headings)
    except TypeError:
        raise ValueError("plans and headings must be sequences (one array of headings per "
                         "plan)") from None
    if not plans:
        raise ValueError("plans must hold at least one plan")
    if len(headings) != len(plans):
        raise ValueError(f"headings must give one array per plan ({len(plans)}); got "
                         f"{len(headings)}")
    w_limit = _turn_limit(w_max)
    checked = [_execution_plan(plan, h, v_max, w_limit, f"plans[{b}]", f"headings[{b}]")
               for b, (plan, h) in enumerate(zip(plans, headings, strict=True))]
    options = _execution_options(mode, dt, w_max, gains, settle)
    groups: dict = {}
    for b, plan in enumerate(plans):
        groups.setdefault(len(plan.paths), []).append(b)
    runs: list = [None] * len(plans)
    for members in groups.values():
        results = _simulate([plans[b] for b in members],
                            np.array([checked[b][0] for b in members]),
                            np.array([checked[b][1] for b in members]), *options)
        for b, run in zip(members, results, strict=True):
            runs[b] = run
    return runs


def _turn_limit(w_max) -> float:
    return positive_number(w_max, "w_max")


def _execution_options(mode, dt, w_max, gains, settle):
    """Check the options shared by :func:`execute` and :func:`execute_many`."""
    if mode not in EXECUTION_MODES:
        raise ValueError(f"mode must be one of {EXECUTION_MODES}; got {mode!r}")
    dt = positive_number(dt, "dt")
    w_max = positive_number(w_max, "w_max")
    gains = real_array(gains, "gains", shape=(3,))
    if np.any(gains <= 0):
        raise ValueError(f"gains must be positive; got {gains.tolist()}")
    settle = positive_number(settle, "settle")
    return mode, dt, w_max, gains, settle


def _simulate(plans, headings, v_max, mode, dt, w_max, gains, settle) -> list:
    """Plans with the same number of vehicles N executed together: ``headings`` (B, N),
    ``v_max`` (B,).  Each vehicle depends on its own reference only, so every plan's run is
    the one it would have alone (simulated up to its own horizon)."""
    B, n = headings.shape
    k1, k2, k3 = gains
    first = np.array([[_reference(path, np.zeros(1))[1][0] for path in plan.paths]
                      for plan in plans])
    turn = np.abs(wrap_angle(first - headings))
    # on the step grid, so that the shifted plan is sampled where the vehicles are
    align = (np.ceil(turn.max(axis=1) / w_max / dt - 1e-9) * dt if mode == "align_first"
             else np.zeros(B))
    horizon = align + np.array([max(p.duration for p in plan.paths) for plan in plans]) + settle
    steps = np.ceil(horizon / dt).astype(int)
    t = dt * np.arange(int(steps.max()) + 1)
    p_d = np.empty((len(t), B, n, 2))
    theta_d, v_d, w_d = (np.empty((len(t), B, n)) for _ in range(3))
    for b, plan in enumerate(plans):
        for i, path in enumerate(plan.paths):
            p_d[:, b, i], theta_d[:, b, i], v_d[:, b, i], w_d[:, b, i] = _reference(
                path, t - align[b])
    q = np.zeros((len(t), B, n, 3))
    q[0, :, :, :2] = [[path.start for path in plan.paths] for plan in plans]
    q[0, :, :, 2] = headings
    u = np.zeros((len(t) - 1, B, n, 2))
    limit = v_max[:, None]
    for k in range(len(t) - 1):
        state = q[k]
        theta = state[..., 2]
        dx, dy = p_d[k, ..., 0] - state[..., 0], p_d[k, ..., 1] - state[..., 1]
        cos, sin = np.cos(theta), np.sin(theta)
        e1, e2 = cos * dx + sin * dy, -sin * dx + cos * dy
        e3 = wrap_angle(theta_d[k] - theta)
        v = np.clip(v_d[k] * np.cos(e3) + k1 * e1, -limit, limit)
        w = np.clip(w_d[k] + k2 * v_d[k] * e2 + k3 * np.sin(e3), -w_max, w_max)
        turning = (t[k] < align - 1e-12)[:, None]    # turn on the spot, landing on the heading
        v = np.where(turning, 0.0, v)
        w = np.where(turning, np.clip(wrap_angle(first - theta) / dt, -w_max, w_max), w)
        u[k, ..., 0], u[k, ..., 1] = v, w
        q[k + 1] = _unicycle_step(state, v, w, dt)
    runs = []
    for b, plan in enumerate(plans):
        last = int(steps[b]) + 1
        q_b, u_b, reference = q[:last, b], u[: last - 1, b], p_d[:last, b]
        targets = np.array([path.end for path in plan.paths])
        runs.append(Execution(
            t=t[:last].copy(), q=q_b.copy(), reference=reference.copy(), u=u_b.copy(),
            mode=mode, align_time=float(align[b]),
            min_separation=float(_pairwise_minimum(q_b[:, :, :2]).min()),
            separation_certificate=_continuous_certificate(q_b, u_b, dt),
            max_deviation=float(np.linalg.norm(q_b[:, :, :2] - reference, axis=-1).max()),
            arrival_error=float(np.linalg.norm(q_b[-1, :, :2] - targets, axis=-1).max())))
    return runs
