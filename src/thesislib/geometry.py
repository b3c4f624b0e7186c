"""Plane geometry: angle wrapping, headings, rotations and closest points of paths."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ._validate import positive_integer, real_array, real_number

__all__ = [
    "wrap_angle",
    "heading_to",
    "rotation_matrix",
    "rotate",
    "ClosestPoint",
    "closest_point",
    "Disc",
]


def wrap_angle(angle):
    """Wrap angles to the half-open interval ``(-pi, pi]``.

    ``wrap_angle(pi) == pi`` and ``wrap_angle(-pi) == pi``; works elementwise on arrays.

    Parameters
    ----------
    angle : float or array_like
        Angles (rad).

    Returns
    -------
    float or numpy.ndarray
        The wrapped angles, of the shape of ``angle``.
    """
    if type(angle) is float and math.isfinite(angle):
        # one number (the closed loops' case): the same arithmetic without NumPy's overhead
        # (Python's float % rounds as np.mod does: fmod, then the divisor's sign)
        scalar = math.pi - (math.pi - angle) % (2.0 * math.pi)
        return math.pi if scalar <= -math.pi else scalar
    angle = real_array(angle, "angle")
    wrapped = np.pi - np.mod(np.pi - angle, 2.0 * np.pi)
    # just above pi, pi - angle rounds to -2 pi + pi - angle = 2 pi in np.mod, and the result
    # to -pi, outside (-pi, pi]: that is pi
    wrapped = np.where(wrapped <= -np.pi, np.pi, wrapped)
    return wrapped if wrapped.ndim else float(wrapped)


def heading_to(origin, target):
    """Heading of the vector from ``origin`` to ``target``.

    Parameters
    ----------
    origin, target : array_like, shape (2,)
        Two points of the plane.

    Returns
    -------
    float
        The angle (rad, in ``(-pi, pi]``) of ``target - origin`` from the x axis.

    Raises
    ------
    ValueError
        If a point is not two finite numbers, or if the two points coincide (the vector is
        zero and has no heading).
    """
    origin = _point(origin, "origin")
    target = _point(target, "target")
    d = target - origin
    if not np.any(d):
        raise ValueError(f"origin and target must differ: the heading from {origin.tolist()} "
                         "to itself is undefined")
    heading = float(np.arctan2(d[1], d[0]))
    return math.pi if heading == -math.pi else heading     # arctan2(-0.0, -1) is -pi


def rotation_matrix(theta: float) -> np.ndarray:
    """The 2x2 rotation by ``theta``, anticlockwise.

    Parameters
    ----------
    theta : float
        Rotation angle (rad).

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        ``[[cos, -sin], [sin, cos]]``.
    """
    theta = real_number(theta, "theta")
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def rotate(points, theta: float, centre=(0.0, 0.0)) -> np.ndarray:
    """Rotate 2-D points by ``theta`` about ``centre``.

    Parameters
    ----------
    points : array_like, shape (2,) or (K, 2)
        Points of the plane.
    theta : float
        Rotation angle (rad), anticlockwise.
    centre : array_like, shape (2,), default (0, 0)
        The fixed point of the rotation.

    Returns
    -------
    numpy.ndarray
        The rotated points, of the shape of ``points``.
    """
    points = real_array(points, "points")
    if points.ndim not in (1, 2) or points.shape[-1] != 2:
        raise ValueError(f"points must have shape (2,) or (K, 2); got {points.shape}")
    centre = _point(centre, "centre")
    return (points - centre) @ rotation_matrix(theta).T + centre


@dataclass(frozen=True)
class ClosestPoint:
    """Closest point of a path to a query point, the result of :func:`closest_point`.

    Attributes
    ----------
    tau : float
        The path parameter of the closest point.
    point : numpy.ndarray, shape (2,)
        The closest point of the path.
    distance : float
        Its distance (m) from the query point.
    """

    tau: float
    point: np.ndarray
    distance: float


def closest_point(
    path: Callable, point, tau_bounds: tuple[float, float], samples: int = 2001
) -> ClosestPoint:
    """The path parameter whose path point is closest to ``point``.

    A dense sample of ``tau`` locates the global minimiser of the distance to within one
    sample spacing; a bounded scalar search on the neighbouring interval refines it.

    Parameters
    ----------
    path : callable
        ``path(tau) -> (x, y)``; it must accept a NumPy array of parameters and return an
        array of shape ``(2, K)``.
    point : array_like, shape (2,)
    tau_bounds : (float, float)
        The parameter interval ``[tau_min, tau_max]``.
    samples : int
        Number of samples of the coarse search (at least 3).

    Returns
    -------
    ClosestPoint
        The parameter, the point and its distance.

    Raises
    ------
    ValueError
        If ``path`` is not callable, ``tau_bounds`` is not an increasing pair, ``samples``
        is below 3, or the path is NaN or infinite at a sampled parameter.
    """
    if not callable(path):
        raise ValueError("path must be callable: path(tau) -> (x, y)")
    point = _point(point, "point")
    lo, hi = real_array(tau_bounds, "tau_bounds", shape=(2,)).tolist()
    if not lo < hi:
        raise ValueError(f"tau_bounds must have tau_min < tau_max; got {tau_bounds}")
    if positive_integer(samples, "samples") < 3:
        raise ValueError(f"samples must be an integer >= 3; got {samples}")
    taus = np.linspace(lo, hi, int(samples))
    xy = np.asarray(path(taus), dtype=float)
    if xy.shape != (2, taus.size):
        raise ValueError(
            f"path(tau) must return an array of shape (2, K) for K parameters; got {xy.shape}"
        )
    _finite_path(xy, taus)
    d2 = np.sum((xy - point[:, None]) ** 2, axis=0)
    k = int(np.argmin(d2))
    a, b = taus[max(k - 1, 0)], taus[min(k + 1, taus.size - 1)]

    def distance_squared(tau):
        p = np.asarray(path(np.array([tau])), dtype=float)
        _finite_path(p, np.array([tau]))
        return float(np.sum((p[:, 0] - point) ** 2))

    refined = minimize_scalar(distance_squared, bounds=(a, b), method="bounded",
                              options={"xatol": 1e-12})
    tau = float(refined.x) if refined.fun <= d2[k] else float(taus[k])
    location = np.asarray(path(np.array([tau])), dtype=float)[:, 0]
    return ClosestPoint(tau=tau, point=location, distance=float(np.linalg.norm(location - point)))


@dataclass(frozen=True)
class Disc:
    """A disc obstacle, at rest or moving at a constant velocity.

    Its centre at time ``t`` is ``center + velocity * t``.

    Parameters
    ----------
    center : (float, float)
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
    >>> disc.center_at(2.0).tolist()
    [1.0, 2.0]
    >>> float(disc.distance((1.0, 0.0), t=0.0))
    -0.5
    """

    center: tuple
    radius: float
    velocity: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(float(v) for v in _point(self.center, "center")))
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

    def center_at(self, t=0.0):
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
        return np.asarray(self.center) + t[..., None] * np.asarray(self.velocity)

    def distance(self, points, t=0.0) -> np.ndarray:
        """Distance from points to the disc's boundary at time(s) ``t`` (negative inside).

        Parameters
        ----------
        points : array_like, shape (..., 2) or (..., n)
            Points; only the first two coordinates are used (a pose's position).
        t : float or array_like broadcasting against ``points[..., 0]``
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
        return np.linalg.norm(p[..., :2] - self.center_at(t), axis=-1) - self.radius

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
        """
        p = _point(point, "point")
        t_start, t_end = real_number(t_start, "t_start"), real_number(t_end, "t_end")
        if t_end < t_start:
            raise ValueError(f"t_end={t_end} must not be before t_start={t_start}")
        offset = np.asarray(self.center) - p
        v = np.asarray(self.velocity)
        speed2 = float(v @ v)
        t_star = t_start if speed2 == 0 else float(np.clip(-(offset @ v) / speed2, t_start, t_end))
        return float(np.linalg.norm(offset + t_star * v) - self.radius)

    def constraint(self, position, t, clearance: float, ops=np):
        """``(radius + clearance)^2 - |position - center(t)|^2``, which is ``<= 0`` outside.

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
        dx = position[0] - (self.center[0] + self.velocity[0] * t)
        dy = position[1] - (self.center[1] + self.velocity[1] * t)
        return (self.radius + clearance) ** 2 - dx**2 - dy**2


def _point(value, name: str) -> np.ndarray:
    return real_array(value, name, shape=(2,))


def _finite_path(xy: np.ndarray, taus: np.ndarray) -> None:
    bad = ~np.all(np.isfinite(xy), axis=0)
    if np.any(bad):
        raise ValueError(f"path(tau) must be finite; it is NaN or infinite at tau = "
                         f"{taus[np.argmax(bad)]:.6g} ({int(bad.sum())} of {taus.size} samples)")
