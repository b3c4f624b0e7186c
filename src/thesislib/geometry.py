"""Plane geometry: angle wrapping (one convention for NumPy, CasADi and SymPy), headings,
rotations, closest points of paths, and the lines and arcs paths are made of with their exact
distances to a point."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ._validate import positive_integer, real_array, real_number, short

__all__ = [
    "wrap_angle",
    "wrap_array",
    "heading_to",
    "rotation_matrix",
    "rotate",
    "ClosestPoint",
    "closest_point",
    "Piece",
    "point_segment_distance",
    "point_arc_distance",
    "on_arc",
]


def wrap_angle(angle, ops=np):
    """Wrap angles to the half-open interval ``(-pi, pi]``: the one angle wrap of the library.

    ``wrap_angle(pi) == pi`` and ``wrap_angle(-pi) == pi``; works elementwise on arrays.  With
    ``ops`` CasADi or SymPy (or a CasADi/SymPy expression as ``angle``) the wrap is
    ``atan2(sin, cos)``, which is smooth away from ``+-pi`` and equals the numeric wrap except
    exactly at ``-pi`` (where ``atan2`` gives ``-pi``).

    Parameters
    ----------
    angle : float, array_like, casadi.SX/MX/DM or sympy.Expr
        Angles (rad).
    ops : module, default numpy
        ``numpy`` (or ``math``) for numbers, ``casadi`` or ``sympy`` for expressions.

    Returns
    -------
    float, numpy.ndarray or expression
        The wrapped angles, of the shape of ``angle``.

    Raises
    ------
    ValueError
        If a numeric ``angle`` holds NaN, infinity or a non-number.

    Examples
    --------
    >>> wrap_angle(3 * math.pi / 2)
    -1.5707963267948966
    >>> import casadi
    >>> round(float(wrap_angle(casadi.DM(3 * math.pi / 2), casadi)), 12)
    -1.570796326795
    """
    if ops is not np and ops is not math:
        return ops.atan2(ops.sin(angle), ops.cos(angle))
    if _symbolic(angle):
        module = _module_of(angle)
        return module.atan2(module.sin(angle), module.cos(angle))
    if type(angle) is float and math.isfinite(angle):
        # one number (the closed loops' case): the same arithmetic without NumPy's overhead
        # (Python's float % rounds as np.mod does: fmod, then the divisor's sign)
        scalar = math.pi - (math.pi - angle) % (2.0 * math.pi)
        return math.pi if scalar <= -math.pi else scalar
    wrapped = wrap_array(real_array(angle, "angle"))
    return wrapped if wrapped.ndim else float(wrapped)


def wrap_array(angle: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle`'s arithmetic on a float array, without its checks (for callers that
    checked their arrays already, such as :meth:`thesislib.models.KinematicModel.wrap`).

    Parameters
    ----------
    angle : numpy.ndarray
        Angles (rad); NaN stays NaN.

    Returns
    -------
    numpy.ndarray
        The wrapped angles, in ``(-pi, pi]``.
    """
    wrapped = np.pi - np.mod(np.pi - angle, 2.0 * np.pi)
    # just above pi, pi - angle rounds to -2 pi + pi - angle = 2 pi in np.mod, and the result
    # to -pi, outside (-pi, pi]: that is pi
    return np.where(wrapped <= -np.pi, np.pi, wrapped)


def _symbolic(value) -> bool:
    """Whether ``value`` is a CasADi or SymPy expression (not a number or a NumPy array)."""
    module = type(value).__module__ or ""
    return module.startswith("casadi") or module.startswith("sympy")


def _module_of(value):
    if (type(value).__module__ or "").startswith("casadi"):
        import casadi
        return casadi
    import sympy
    return sympy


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

    Raises
    ------
    ValueError
        If ``theta`` is not a finite real number.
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

    Raises
    ------
    ValueError
        If ``points`` is not an array of finite numbers of shape (2,) or (K, 2), ``centre`` not
        two finite numbers or ``theta`` not a finite real number.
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
    samples : int, default 2001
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
class Piece:
    """A line ``start -> end`` or a circular arc of a path.

    Attributes
    ----------
    kind : {"line", "arc"}
    start, end : numpy.ndarray, shape (2,)
        End points.
    centre : numpy.ndarray, shape (2,), optional
        Centre of an arc.
    radius : float, default 0.0
        Radius of an arc (m).
    angle0 : float, default 0.0
        Angle of ``start`` seen from the centre (rad).
    sweep : float, default 0.0
        Signed angle the arc sweeps (rad, positive anticlockwise).

    Raises
    ------
    ValueError
        If ``kind`` is neither ``"line"`` nor ``"arc"``, or an arc has no centre or a radius
        that is not positive.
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

    @functools.cached_property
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


def on_arc(angle: float, start: float, sweep: float, tolerance: float = 1e-12) -> bool:
    """Whether the direction ``angle`` lies on the arc from ``start`` sweeping ``sweep``.

    Parameters
    ----------
    angle : float
        The direction (rad), seen from the arc's centre.
    start : float
        The direction of the arc's start (rad).
    sweep : float
        The signed angle the arc sweeps (rad, positive anticlockwise).
    tolerance : float, default 1e-12
        Slack (rad) at both ends.

    Returns
    -------
    bool
    """
    turn = (angle - start) % (2 * math.pi) if sweep >= 0 else (start - angle) % (2 * math.pi)
    return turn <= abs(sweep) + tolerance or turn >= 2 * math.pi - tolerance


def point_segment_distance(point, a, b) -> float:
    """Distance from a point to the segment ``[a, b]``, exactly (the clipped projection).

    Parameters
    ----------
    point, a, b : array_like, shape (2,)

    Returns
    -------
    float
    """
    p, a, b = (np.asarray(v, dtype=float) for v in (point, a, b))
    d = b - a
    length2 = float(d @ d)
    s = 0.0 if length2 == 0.0 else float(np.clip((p - a) @ d / length2, 0.0, 1.0))
    return float(np.hypot(*(a + s * d - p)))


def point_arc_distance(point, piece: Piece) -> float:
    """Distance from a point to a line or an arc of a path, exactly.

    For an arc, the nearest point of the whole circle is on the ray from the centre through the
    point; if that direction lies on the arc the distance is ``| |point - centre| - radius |``,
    otherwise the nearer end is the nearest point.

    Parameters
    ----------
    point : array_like, shape (2,)
    piece : Piece

    Returns
    -------
    float
    """
    p = np.asarray(point, dtype=float)
    if piece.kind == "line":
        return point_segment_distance(p, piece.start, piece.end)
    assert piece.centre is not None  # every arc has one (Piece.__post_init__)
    offset = p - piece.centre
    to_centre = float(np.hypot(*offset))
    ends = min(float(np.hypot(*(p - piece.start))), float(np.hypot(*(p - piece.end))))
    if to_centre == 0.0:
        return float(piece.radius)
    if on_arc(math.atan2(offset[1], offset[0]), piece.angle0, piece.sweep):
        return min(abs(to_centre - piece.radius), ends)
    return ends


def _point(value, name: str) -> np.ndarray:
    return real_array(value, name, shape=(2,))


def _finite_path(xy: np.ndarray, taus: np.ndarray) -> None:
    bad = ~np.all(np.isfinite(xy), axis=0)
    if np.any(bad):
        raise ValueError(f"path(tau) must be finite; it is NaN or infinite at tau = "
                         f"{taus[np.argmax(bad)]:.6g} ({int(bad.sum())} of {taus.size} samples)")
