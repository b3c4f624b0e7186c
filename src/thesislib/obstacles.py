"""Obstacles: one protocol that the MPC, the formation loop and the reorganisation all take.

An obstacle answers five questions, each decided exactly for the shapes below:

- :meth:`Obstacle.distance`: the signed distance of points (at given times) to it, negative
  inside;
- :meth:`Obstacle.closest_approach`: the smallest distance of a fixed point over a time
  interval (the goal of a run, a vehicle waiting at rest);
- :meth:`Obstacle.segment_clearance`: the smallest distance of a point travelling a segment
  at constant velocity during a time interval (a straight move; a sampling interval);
- :meth:`Obstacle.meets`: whether a line or an arc of a path (:class:`~thesislib.geometry.Piece`)
  has a point in the closed obstacle (Chapter 8's paths);
- :meth:`Obstacle.constraint`: an expression, in NumPy or CasADi, that is ``<= 0`` where a
  position keeps a clearance from it (a constraint of an optimal control problem).

:class:`Disc` (at rest or moving at a constant velocity; Chapter 9's obstacles) and
:class:`Rectangle` (axis-aligned, at rest; Chapter 8's, Section 8.3.3) implement it.  A new
shape implements the same methods and every part of the library takes it;
:func:`as_obstacles` is the one check of a sequence of obstacles.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ._validate import real_array, real_number, short
from .geometry import Piece, on_arc, point_arc_distance, point_segment_distance

__all__ = [
    "Obstacle",
    "Disc",
    "Rectangle",
    "as_obstacles",
    "disc_constraint",
    "sampled_clearance",
]


@runtime_checkable
class Obstacle(Protocol):
    """What every obstacle answers (see the module's introduction).

    Attributes
    ----------
    moving : bool
        Whether the obstacle moves; a moving one has no :meth:`meets` or :meth:`bounding_box`.
    """

    @property
    def moving(self) -> bool:
        """Whether the obstacle moves."""
        ...

    def distance(self, points, t=0.0) -> np.ndarray:
        """Signed distance (m) of points at times ``t`` to the obstacle, negative inside.

        Parameters
        ----------
        points : array_like, shape (..., 2) or (..., n)
            Points; only the first two coordinates are used (a pose's position).
        t : float or array_like, default 0.0
            Time (s) of each point.

        Returns
        -------
        numpy.ndarray, shape (...)
        """
        ...

    def closest_approach(self, point, t_start: float, t_end: float) -> float:
        """Smallest signed distance (m) of a fixed point over ``[t_start, t_end]``.

        Parameters
        ----------
        point : (float, float)
        t_start, t_end : float
            The interval (s).

        Returns
        -------
        float
        """
        ...

    def segment_clearance(self, a, b, t_start: float = 0.0, t_end: float | None = None) -> float:
        """Smallest signed distance (m) of a point moving from ``a`` to ``b`` at constant
        velocity during ``[t_start, t_end]`` (for an obstacle at rest the times do not matter).

        Parameters
        ----------
        a, b : array_like, shape (2,)
        t_start : float, default 0.0
        t_end : float, optional
            Default ``t_start``.

        Returns
        -------
        float
        """
        ...

    def meets(self, piece: Piece) -> bool:
        """Whether a line or an arc has a point in the closed obstacle.

        Parameters
        ----------
        piece : Piece

        Returns
        -------
        bool
        """
        ...

    def bounding_box(self) -> Rectangle:
        """The smallest axis-aligned rectangle that holds the obstacle.

        Returns
        -------
        Rectangle
        """
        ...

    def constraint(self, position, t, clearance: float, ops=np):
        """An expression ``<= 0`` exactly when ``position`` is at least ``clearance`` outside.

        Parameters
        ----------
        position : array_like or casadi expression, shape (2,)
        t : float or casadi expression
            Time (s).
        clearance : float
            Distance (m) to keep.
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        ...


def _point(value, name: str) -> np.ndarray:
    return real_array(value, name, shape=(2,))


def _interval(t_start, t_end) -> tuple[float, float]:
    t_start = real_number(t_start, "t_start")
    t_end = t_start if t_end is None else real_number(t_end, "t_end")
    if t_end < t_start:
        raise ValueError(f"t_end={t_end} must not be before t_start={t_start}")
    return t_start, t_end


def _static_only(obstacle, what: str) -> None:
    if obstacle.moving:
        raise ValueError(f"{what} is decided for an obstacle at rest; {obstacle} moves")


@dataclass(frozen=True)
class Disc:
    """A disc obstacle, at rest or moving at a constant velocity.

    Its centre at time ``t`` is ``centre + velocity * t``.

    Parameters
    ----------
    centre : (float, float)
        Centre (m) at ``t = 0``.
    radius : float
        Radius (m), positive.
    velocity : (float, float), default (0, 0)
        Constant velocity (m/s) of the centre.

    Raises
    ------
    ValueError
        For a non-positive radius or a centre or velocity that is not two finite numbers.

    Examples
    --------
    >>> disc = Disc((1.0, 0.0), 0.5, velocity=(0.0, 1.0))
    >>> disc.centre_at(2.0).tolist()
    [1.0, 2.0]
    >>> float(disc.distance((1.0, 0.0), t=0.0))
    -0.5
    >>> Disc((0.0, 0.0), 1.0).segment_clearance((-2.0, 2.0), (2.0, 2.0))
    1.0
    """

    centre: tuple
    radius: float
    velocity: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "centre", tuple(float(v) for v in _point(self.centre, "centre")))
        object.__setattr__(self, "velocity",
                           tuple(float(v) for v in _point(self.velocity, "velocity")))
        radius = real_number(self.radius, "radius")
        if radius <= 0:
            raise ValueError(f"radius must be positive; got {self.radius!r}")
        object.__setattr__(self, "radius", radius)

    @property
    def moving(self) -> bool:
        """Whether the velocity is not zero."""
        return self.velocity != (0.0, 0.0)

    @property
    def speed(self) -> float:
        """The centre's speed (m/s)."""
        return float(np.hypot(*self.velocity))

    def parameters(self) -> tuple[float, float, float, float, float]:
        """``(centre x, centre y, velocity x, velocity y, radius)``: the disc as the five numbers
        an MPC's obstacle slot takes.

        Returns
        -------
        tuple of five floats
        """
        return (*self.centre, *self.velocity, self.radius)

    def centre_at(self, t=0.0):
        """The centre at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (K,), default 0.0
            Time (s); a static disc's centre is the same at every time.

        Returns
        -------
        numpy.ndarray, shape (2,) or (K, 2)
        """
        t = np.asarray(t, dtype=float)
        return np.asarray(self.centre) + t[..., None] * np.asarray(self.velocity)

    def distance(self, points, t=0.0) -> np.ndarray:
        """Distance from points to the disc's boundary at time(s) ``t`` (negative inside).

        Parameters
        ----------
        points : array_like, shape (..., 2) or (..., n)
            Points; only the first two coordinates are used (a pose's position).
        t : float or array_like broadcasting against ``points[..., 0]``, default 0.0
            Time (s) of each point.

        Returns
        -------
        numpy.ndarray, shape (...)

        Raises
        ------
        ValueError
            If ``points`` or ``t`` holds NaN, infinity or a non-number, or ``points`` has
            fewer than two coordinates.
        """
        p = real_array(points, "points")
        if p.ndim == 0 or p.shape[-1] < 2:
            raise ValueError(f"points must have shape (..., 2) or (..., n >= 2); got {p.shape}")
        t = real_array(t, "t")
        return np.linalg.norm(p[..., :2] - self.centre_at(t), axis=-1) - self.radius

    def closest_approach(self, point, t_start: float, t_end: float) -> float:
        """Smallest distance from a fixed point to the disc's boundary over a time interval.

        Exact: the squared distance to the centre is a quadratic in ``t``.

        Parameters
        ----------
        point : (float, float)
        t_start, t_end : float
            The interval (s), ``t_start <= t_end``.

        Returns
        -------
        float
            Negative when the disc covers the point at some time of the interval.

        Raises
        ------
        ValueError
            If ``t_end < t_start`` or an argument is not finite.
        """
        p = _point(point, "point")
        t_start, t_end = _interval(t_start, t_end)
        return self.segment_clearance(p, p, t_start, t_end)

    def segment_clearance(self, a, b, t_start: float = 0.0, t_end: float | None = None) -> float:
        """Smallest distance to the boundary of a point moving uniformly from ``a`` to ``b``.

        The point is at ``a`` at ``t_start`` and at ``b`` at ``t_end``; its offset from the
        disc's centre is affine in time, so the smallest distance is the minimum of a quadratic
        on ``[t_start, t_end]``, exact.

        Parameters
        ----------
        a, b : array_like, shape (2,)
        t_start : float, default 0.0
        t_end : float, optional
            Default ``t_start`` (a disc at rest: the segment at one instant).

        Returns
        -------
        float
            Negative when the disc covers the point at some time.

        Raises
        ------
        ValueError
            If ``t_end < t_start`` or an argument is not finite.
        """
        a, b = _point(a, "a"), _point(b, "b")
        t_start, t_end = _interval(t_start, t_end)
        velocity = np.asarray(self.velocity)
        start = a - self.centre_at(t_start)                    # the offset at s = 0
        change = (b - a) - velocity * (t_end - t_start)        # its change from s = 0 to s = 1
        return point_segment_distance((0.0, 0.0), start, start + change) - self.radius

    def meets(self, piece: Piece) -> bool:
        """Whether a line or an arc has a point in the closed disc (at rest), exactly.

        Parameters
        ----------
        piece : Piece

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            If the disc moves.
        """
        _static_only(self, "meets")
        return point_arc_distance(self.centre, piece) <= self.radius

    def bounding_box(self) -> Rectangle:
        """The square ``centre +- radius`` (a disc at rest).

        Returns
        -------
        Rectangle

        Raises
        ------
        ValueError
            If the disc moves.
        """
        _static_only(self, "bounding_box")
        (x, y), r = self.centre, self.radius
        return Rectangle(x - r, x + r, y - r, y + r)

    def constraint(self, position, t, clearance: float, ops=np):
        """``(radius + clearance)^2 - |position - centre(t)|^2``, which is ``<= 0`` outside.

        Parameters
        ----------
        position : array_like or casadi expression, shape (2,)
        t : float or casadi expression
            Time (s).
        clearance : float
            Distance (m) to keep from the boundary.
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        return disc_constraint(self.parameters(), position, t, clearance, ops)


@dataclass(frozen=True)
class Rectangle:
    """An axis-aligned rectangle ``[x_min, x_max] x [y_min, y_max]`` at rest (Section 8.3.3).

    Parameters
    ----------
    x_min, x_max, y_min, y_max : float
        The sides (m); ``x_min < x_max`` and ``y_min < y_max``.

    Raises
    ------
    ValueError
        If a side is not a finite number or a minimum is not below its maximum.

    Examples
    --------
    >>> wall = Rectangle(-1.0, 1.0, -0.1, 0.1)
    >>> float(wall.distance((0.0, 1.1)))
    1.0
    >>> wall.segment_clearance((-2.0, 0.0), (2.0, 0.0))
    -0.1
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
    def moving(self) -> bool:
        """Always False: a rectangle is at rest."""
        return False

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

    def distance(self, points, t=0.0) -> np.ndarray:
        """Signed distance of points to the rectangle (negative inside; ``t`` is not used).

        Parameters
        ----------
        points : array_like, shape (..., 2) or (..., n)
            Points; only the first two coordinates are used.
        t : float or array_like, default 0.0
            Not used (a rectangle is at rest); accepted for the protocol.

        Returns
        -------
        numpy.ndarray, shape (...)

        Raises
        ------
        ValueError
            If ``points`` holds NaN, infinity or a non-number or has fewer than two coordinates.
        """
        p = real_array(points, "points")
        if p.ndim == 0 or p.shape[-1] < 2:
            raise ValueError(f"points must have shape (..., 2) or (..., n >= 2); got {p.shape}")
        centre = np.array([(self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2])
        half = np.array([(self.x_max - self.x_min) / 2, (self.y_max - self.y_min) / 2])
        excess = np.abs(p[..., :2] - centre) - half
        outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
        inside = np.minimum(np.max(excess, axis=-1), 0.0)
        return outside + inside

    def closest_approach(self, point, t_start: float, t_end: float) -> float:
        """The signed distance of a fixed point (the rectangle does not move).

        Parameters
        ----------
        point : (float, float)
        t_start, t_end : float
            The interval (s), ``t_start <= t_end``; checked, otherwise not used.

        Returns
        -------
        float

        Raises
        ------
        ValueError
            If ``t_end < t_start`` or an argument is not finite.
        """
        _interval(t_start, t_end)
        return float(self.distance(_point(point, "point")))

    def segment_clearance(self, a, b, t_start: float = 0.0, t_end: float | None = None) -> float:
        """Smallest signed distance of the segment ``[a, b]`` to the rectangle, exactly.

        A segment that misses the rectangle is nearest to it at one of its ends or at one of
        the rectangle's vertices; one that enters it (Liang-Barsky clipping) reaches its
        deepest point, where the signed distance (the largest of four affine functions) is
        smallest, at an end of the clipped part or where two of those functions are equal.

        Parameters
        ----------
        a, b : array_like, shape (2,)
        t_start : float, default 0.0
            Checked, otherwise not used (the rectangle is at rest).
        t_end : float, optional

        Returns
        -------
        float

        Raises
        ------
        ValueError
            If ``t_end < t_start`` or an argument is not finite.
        """
        a, b = _point(a, "a"), _point(b, "b")
        _interval(t_start, t_end)
        hit = self.segment_intersection(a, b)
        if hit is None:
            ends = float(np.min(self.distance(np.array([a, b]))))
            corners = min(point_segment_distance(v, a, b) for v in self.vertices)
            return min(ends, corners)
        d = b - a
        # inside, the signed distance is max_i (c_i + g_i s) over the four sides
        c = np.array([self.x_min - a[0], a[0] - self.x_max, self.y_min - a[1], a[1] - self.y_max])
        g = np.array([-d[0], d[0], -d[1], d[1]])
        candidates = [hit[0], hit[1]]
        for i in range(4):
            for j in range(i + 1, 4):
                if g[i] != g[j]:
                    s = (c[j] - c[i]) / (g[i] - g[j])
                    if hit[0] <= s <= hit[1]:
                        candidates.append(s)
        return float(min(np.max(c + g * s) for s in candidates))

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
                if on_arc(math.atan2(py - cy, px - cx), piece.angle0, piece.sweep):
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

    def bounding_box(self) -> Rectangle:
        """The rectangle itself.

        Returns
        -------
        Rectangle
        """
        return self

    def constraint(self, position, t, clearance: float, ops=np):
        """``clearance - signed distance(position)``, which is ``<= 0`` outside by ``clearance``.

        The signed distance of a box is not smooth on the box's diagonals and boundary; a
        gradient-based solver handles it but may converge slowly near a corner.

        Parameters
        ----------
        position : array_like or casadi expression, shape (2,)
        t : float or casadi expression
            Not used (the rectangle is at rest).
        clearance : float
            Distance (m) to keep from the boundary.
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        cx, cy = (self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2
        hx, hy = (self.x_max - self.x_min) / 2, (self.y_max - self.y_min) / 2
        dx, dy = position[0] - cx, position[1] - cy
        ex = ops.fmax(dx, -dx) - hx
        ey = ops.fmax(dy, -dy) - hy
        ox, oy = ops.fmax(ex, 0.0), ops.fmax(ey, 0.0)
        # the square root's gradient at 0 is infinite; a symbolic expression gets a tiny floor
        floor = 0.0 if ops is np else 1e-24
        outside = ops.sqrt(ox**2 + oy**2 + floor)
        inside = ops.fmin(ops.fmax(ex, ey), 0.0)
        return clearance - (outside + inside)


def disc_constraint(parameters, position, t, clearance, ops=np):
    """``(radius + clearance)^2 - |position - centre(t)|^2`` for a disc given by its five
    numbers, ``<= 0`` outside: the one formula of a disc's constraint.

    :meth:`Disc.constraint` calls it with the disc's own numbers; a problem built once for
    many scenes (an MPC's obstacle slots) calls it with the slot's parameter symbols.

    Parameters
    ----------
    parameters : sequence of 5 numbers or casadi expressions
        ``(centre x, centre y, velocity x, velocity y, radius)``, as :meth:`Disc.parameters`.
    position : array_like or casadi expression, shape (2,)
    t : float or casadi expression
        Time (s).
    clearance : float or casadi expression
        Distance (m) to keep from the boundary.
    ops : module, default numpy
        ``numpy`` or ``casadi`` (not used: the formula is plain arithmetic).

    Returns
    -------
    float or casadi expression

    Examples
    --------
    >>> disc_constraint((0.0, 0.0, 1.0, 0.0, 1.0), (3.0, 0.0), 1.0, 0.5)
    -1.75
    """
    cx, cy, vx, vy, radius = (parameters[k] for k in range(5))
    dx = position[0] - (cx + vx * t)
    dy = position[1] - (cy + vy * t)
    return (radius + clearance) ** 2 - dx**2 - dy**2


def as_obstacles(obstacles, name: str = "obstacles", static: bool = False,
                 kinds: tuple = (), rectangles_from_tuples: bool = False) -> tuple:
    """The one check of a sequence of obstacles: a tuple of objects of the protocol.

    Parameters
    ----------
    obstacles : Obstacle or iterable of Obstacle
        One obstacle or several (an empty sequence is fine).
    name : str, default "obstacles"
        The argument's name, for the error messages.
    static : bool, default False
        Refuse a moving obstacle (what plans among static obstacles only, such as Chapter 8's
        reorganisation, asks).
    kinds : tuple of type, default ()
        If given, the only classes accepted (what an obstacle slot of a prebuilt problem
        holds).
    rectangles_from_tuples : bool, default False
        Read a 4-tuple ``(x_min, x_max, y_min, y_max)`` as a :class:`Rectangle`.

    Returns
    -------
    tuple of Obstacle

    Raises
    ------
    ValueError
        If ``obstacles`` is not an obstacle or an iterable of them, or one of them moves while
        ``static`` or is not of ``kinds``.

    Examples
    --------
    >>> as_obstacles(Disc((0.0, 0.0), 1.0))
    (Disc(centre=(0.0, 0.0), radius=1.0, velocity=(0.0, 0.0)),)
    >>> as_obstacles([(0, 1, 0, 1)], rectangles_from_tuples=True)
    (Rectangle(x_min=0.0, x_max=1.0, y_min=0.0, y_max=1.0),)
    """
    if isinstance(obstacles, Obstacle) and not isinstance(obstacles, type):
        obstacles = (obstacles,)
    if (isinstance(obstacles, type) or not isinstance(obstacles, Iterable)
            or isinstance(obstacles, str | bytes)):
        raise ValueError(f"{name} must be a sequence of obstacles (thesislib.obstacles.Disc, "
                         f"Rectangle or another Obstacle); got {short(obstacles)}")
    result = []
    for k, item in enumerate(tuple(obstacles)):
        if isinstance(item, type):
            raise ValueError(f"{name}[{k}] is the class {item.__name__}, not an obstacle: build "
                             f"one, e.g. {item.__name__}(...)")
        if not isinstance(item, Obstacle) and rectangles_from_tuples:
            try:
                bounds = real_array(item, f"{name}[{k}]", shape=(4,))
            except ValueError:
                raise ValueError(f"{name}[{k}] must be an obstacle or (x_min, x_max, y_min, "
                                 f"y_max); got {short(item)} (wrap a single rectangle in a list)"
                                 ) from None
            item = Rectangle(*bounds.tolist())
        if not isinstance(item, Obstacle):
            raise ValueError(f"{name}[{k}] must be an obstacle (thesislib.obstacles.Disc, "
                             f"Rectangle or another Obstacle); got {short(item)}")
        if kinds and not isinstance(item, kinds):
            allowed = ", ".join(kind.__name__ for kind in kinds)
            raise ValueError(f"{name}[{k}] must be a {allowed} here; got {short(item)}")
        if static and item.moving:
            raise ValueError(f"{name}[{k}] moves ({short(item)}); only obstacles at rest are "
                             "accepted here")
        result.append(item)
    return tuple(result)


def sampled_clearance(obstacles, points, t, speeds, step: float) -> tuple[float, float]:
    """The clearance of a finely sampled motion: the least distance at the samples, and a lower
    bound that holds between them too (the one certificate of the library's closed loops).

    Over a step of length ``step`` the moving point goes at most ``speeds[k] step / 2`` from
    the nearer end of the step (in time) and an obstacle at most ``speed step / 2`` (a disc at
    constant velocity; 0 for one at rest), so the distance stays above the nearer end's
    distance less the sum.

    Parameters
    ----------
    obstacles : sequence of Obstacle
        Not empty; a moving one needs a ``speed`` attribute (:class:`Disc` has one).
    points : numpy.ndarray, shape (K + 1, >=2)
        The positions at the samples (a pose's first two entries).
    t : numpy.ndarray, shape (K + 1,)
        Their times (s).
    speeds : numpy.ndarray, shape (K,)
        A bound of the point's speed over each step (m/s).
    step : float
        The steps' length (s).

    Returns
    -------
    (float, float)
        The least sampled distance, and the certificate (m).

    Raises
    ------
    ValueError
        If ``obstacles`` is empty or ``speeds`` does not have one entry per step.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> points = np.column_stack([t - 0.5, np.full(11, 1.0)])
    >>> least, bound = sampled_clearance([Disc((0.0, 0.0), 0.5)], points, t, np.ones(10), 0.1)
    >>> round(least, 12), round(bound, 12)
    (0.5, 0.45)
    """
    obstacles = as_obstacles(obstacles)
    if not obstacles:
        raise ValueError("obstacles must not be empty")
    speeds = np.asarray(speeds, dtype=float)
    if speeds.shape != (len(t) - 1,):
        raise ValueError(f"speeds must have one entry per step, shape ({len(t) - 1},); got "
                         f"{speeds.shape}")
    gaps = np.array([obstacle.distance(points, t) for obstacle in obstacles])
    ends = np.minimum(gaps[:, :-1], gaps[:, 1:])
    own = np.array([float(getattr(obstacle, "speed", 0.0)) if obstacle.moving else 0.0
                    for obstacle in obstacles])
    slack = (speeds[None, :] + own[:, None]) * step / 2
    return float(gaps.min()), float(np.min(ends - slack))
