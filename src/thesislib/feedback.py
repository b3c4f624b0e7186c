"""Feedback laws of Chapters 5 and 6 for the unicycle (2.17)/(5.1).

* :func:`k_aux` - the auxiliary stabilising feedback (5.2)/(6.5): turn towards the origin
  while creeping forward, then turn to heading zero.
* :class:`BangBangFeedback` - the switching-surface feedbacks (5.14)-(5.19), whose surfaces
  are a fixed part ``sigma_aux`` plus an affine part ``Lambda [1; q]``.
* :class:`TargetSet` - the target set Sigma of (5.3)/(6.6).

Every law exists in a NumPy form (one state, for simulation) and a CasADi form (symbolic, for
use inside an optimisation problem); both are written once, over the same expressions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._validate import positive_number, real_array
from .geometry import wrap_angle

__all__ = [
    "TargetSet",
    "heading_to_origin",
    "KAuxParameters",
    "k_aux",
    "k_aux_casadi",
    "k_aux_scalar",
    "k_aux_law",
    "BangBangFeedback",
    "normalize_switching_parameters",
    "default_sigma_aux",
]


@dataclass(frozen=True)
class TargetSet:
    """The target set ``Sigma = {||(x, y)|| <= radius, |theta| <= heading}`` of (5.3) and (6.6).

    Attributes
    ----------
    radius : float, default 0.05
        Radius (m) of the position ball.
    heading : float, default 0.1
        Bound (rad) on the wrapped heading.

    Raises
    ------
    ValueError
        If ``radius`` or ``heading`` is not a positive number.
    """

    radius: float = 0.05
    heading: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "radius", positive_number(self.radius, "radius"))
        object.__setattr__(self, "heading", positive_number(self.heading, "heading"))

    def contains(self, q) -> bool:
        """Whether a configuration lies in Sigma.

        Parameters
        ----------
        q : array_like, shape (3,)
            Pose; the heading is wrapped before the test.

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            If ``q`` is not three finite numbers.
        """
        x, y, theta = _state(q)
        return bool(np.hypot(x, y) <= self.radius and abs(wrap_angle(theta)) <= self.heading)


def heading_to_origin(x, y):
    """phi(x, y) of (6.4): the heading that points from (x, y) to the origin, ATAN2(-y, -x).

    Parameters
    ----------
    x, y : float or array_like
        Position (m).

    Returns
    -------
    float or numpy.ndarray
        The heading (rad, in ``(-pi, pi]``); 0 at the origin itself (NumPy's convention for
        ``arctan2(-0, -0)`` is avoided).

    Raises
    ------
    ValueError
        If ``x`` or ``y`` holds NaN, infinity or a non-number.
    """
    x = real_array(x, "x")
    y = real_array(y, "y")
    phi = np.where((x == 0) & (y == 0), 0.0, np.arctan2(-y, -x))
    phi = np.where(phi == -np.pi, np.pi, phi)     # arctan2(-0.0, -x) is -pi for x > 0
    return phi if phi.ndim else float(phi)


@dataclass(frozen=True)
class KAuxParameters:
    """Constants of k_aux (5.2)/(6.5), with the saturation that the thesis leaves implicit.

    Attributes
    ----------
    gain : float, default pi/4
        Factor of the heading error (pi/4 in the thesis).
    creep_speed : float, default 0.1
        Forward speed (m/s) while turning towards the origin.
    target_radius : float, default 0.05
        Radius (m) of the ball where the robot only rotates.
    w_max : float, default 1.0
        Bound on ``|w|`` (rad/s): ``-(pi/4) a`` reaches ``pi^2/4`` for a heading error ``a``
        of ``pi``, so ``w`` is clipped to ``[-w_max, w_max]``.

    Raises
    ------
    ValueError
        If ``gain``, ``creep_speed``, ``target_radius`` or ``w_max`` is not a positive number.
    """

    gain: float = np.pi / 4
    creep_speed: float = 0.1
    target_radius: float = 0.05
    w_max: float = 1.0

    def __post_init__(self):
        for name in ("gain", "creep_speed", "target_radius", "w_max"):
            object.__setattr__(self, name, positive_number(getattr(self, name), name))


def _phi(x: float, y: float) -> float:
    return 0.0 if x == 0.0 and y == 0.0 else math.atan2(-y, -x)


def k_aux_scalar(x: float, y: float, theta: float,
                 parameters: KAuxParameters = KAuxParameters()) -> tuple[float, float]:
    """k_aux on plain floats, for tight simulation loops; see :func:`k_aux`.

    Parameters
    ----------
    x, y, theta : float
        Pose.
    parameters : KAuxParameters, default KAuxParameters()
        The constants of the law.

    Returns
    -------
    (float, float)
        The control ``(v, w)``.
    """
    p = parameters
    if math.hypot(x, y) <= p.target_radius:
        v, error = 0.0, wrap_angle(float(theta))
    else:
        v, error = p.creep_speed, wrap_angle(float(theta - _phi(x, y)))
    return v, min(max(-p.gain * error, -p.w_max), p.w_max)


def k_aux(q, parameters: KAuxParameters = KAuxParameters()) -> np.ndarray:
    """Auxiliary feedback k_aux (5.2)/(6.5) at one configuration.

    Away from the origin (``||(x, y)|| > target_radius``) the robot turns towards the origin,
    ``w = -gain * wrap(theta - phi(x, y))``, while moving at ``creep_speed``; in the closed ball
    it stops and turns to heading zero, ``w = -gain * wrap(theta)``.  (6.5) prints the test as
    ``||(x, y)|| < 0.05`` and the analysis of Section 6.2.2 as ``<= 0.05``; the book takes the
    closed ball, which differs only on the circle itself and makes a terminal set that holds
    the ball invariant under k_aux (:mod:`thesislib.stability`).  The heading errors are
    wrapped to ``(-pi, pi]`` and ``w`` is saturated to ``[-w_max, w_max]``.  This follows the
    distance test of (5.2): Algorithm (5.10) prints it the other way round.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose ``(x, y, theta)``.
    parameters : KAuxParameters, default KAuxParameters()
        The constants of the law.

    Returns
    -------
    numpy.ndarray, shape (2,)
        The control ``(v, w)``.

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers.
    """
    x, y, theta = _state(q)
    return np.array(k_aux_scalar(float(x), float(y), float(theta), parameters))


def k_aux_casadi(q, parameters: KAuxParameters = KAuxParameters()):
    """k_aux (5.2)/(6.5) as a CasADi expression of a symbolic state.

    The branch is an ``if_else``; angles are wrapped with ``atan2(sin, cos)``, which agrees with
    :func:`thesislib.geometry.wrap_angle` except exactly at ``+-pi``.

    Parameters
    ----------
    q : casadi.MX or casadi.SX, 3 entries
        Symbolic pose.
    parameters : KAuxParameters, default KAuxParameters()
        The constants of the law.

    Returns
    -------
    casadi.MX or casadi.SX, shape (2, 1)
        The control ``(v, w)``.
    """
    p = parameters
    x, y, theta = q[0], q[1], q[2]
    r2 = x**2 + y**2
    inside = r2 <= p.target_radius**2
    far_error = wrap_angle(theta - ca.atan2(-y, -x), ca)
    error = ca.if_else(inside, wrap_angle(theta, ca), far_error)
    w = ca.fmin(ca.fmax(-p.gain * error, -p.w_max), p.w_max)
    v = ca.if_else(inside, 0.0, p.creep_speed)
    return ca.vertcat(v, w)


def k_aux_law(parameters: KAuxParameters = KAuxParameters()):
    """k_aux (5.2)/(6.5) as one law ``law(q, ops)`` in the library's ``ops`` convention.

    ``ops`` is ``numpy`` (one state, for simulation and fallbacks) or ``casadi`` (a symbolic
    state inside an optimisation problem); the two forms are :func:`k_aux` and
    :func:`k_aux_casadi`, written over the same expressions.

    Parameters
    ----------
    parameters : KAuxParameters
        The gain, creep speed, ball radius and turn-rate bound.

    Returns
    -------
    callable
        ``law(q, ops=numpy) -> (v, w)``.

    Raises
    ------
    ValueError
        If ``parameters`` is not a :class:`KAuxParameters`.
    """
    if not isinstance(parameters, KAuxParameters):
        raise ValueError(f"parameters must be a KAuxParameters; got {parameters!r}")

    def law(q, ops=np):
        if ops is ca:
            return k_aux_casadi(q, parameters)
        return k_aux(q, parameters)

    return law


def default_sigma_aux(q, target: TargetSet = TargetSet(), facing_tolerance: float = 0.2):
    """The fixed part sigma_aux of the switching surfaces (5.15) chosen by this book.

    The thesis does not give sigma_aux.  This one makes the bang-bang feedback with
    ``Lambda = 0`` a bang-bang version of k_aux:

    * ``sigma_1 = min(r - radius, cos(a) - cos(facing_tolerance))`` with ``a = theta - phi``:
      drive (``v = v_max``) only away from the target ball and roughly facing the origin;
    * ``sigma_2 = -a`` away from the ball and ``-theta`` inside it: turn towards the origin,
      then towards heading zero.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose.
    target : TargetSet, default TargetSet()
        The target set; its radius separates the two regimes.
    facing_tolerance : float, default 0.2
        See above (rad).

    Returns
    -------
    numpy.ndarray, shape (2,)
        ``(sigma_1, sigma_2)``.

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers.
    """
    x, y, theta = (float(v) for v in _state(q))
    return np.array(_sigma_aux_scalar(x, y, theta, target.radius, facing_tolerance))


def _sigma_aux_scalar(x, y, theta, radius, facing_tolerance):
    r = math.hypot(x, y)
    a = wrap_angle(float(theta - _phi(x, y)))
    sigma_1 = min(r - radius, math.cos(a) - math.cos(facing_tolerance))
    sigma_2 = -a if r > radius else -wrap_angle(float(theta))
    return sigma_1, sigma_2


@dataclass(frozen=True)
class BangBangFeedback:
    """Switching-surface feedback of bang-bang type, (5.14)-(5.19).

    ``k_j(q) = 0`` in the target set Sigma, ``u_max_j`` where ``sigma_j(q) >= 0`` and
    ``u_min_j`` where ``sigma_j(q) < 0``, with ``sigma(q) = sigma_aux(q) + Lambda [1; q]``
    and ``Lambda`` in ``R^{m x (n+1)}`` (2 x 4 for the unicycle).

    The default extremes are ``v in {0, 0.5}`` and ``w in {-1, 1}``: like k_aux the strategy
    never reverses, and one sampling interval of 0.1 s moves the robot by at most half the
    size of Sigma (0.05 m, 0.1 rad), so the closed loop can land inside it.

    Attributes
    ----------
    u_min, u_max : (float, float)
        The two extreme values of each control.
    target : TargetSet
        Where the feedback stops the robot.
    facing_tolerance : float, default 0.2
        Angle (rad) within which the robot counts as facing the origin
        (see :func:`default_sigma_aux`).
    with_aux : bool, default True
        Include the fixed part ``sigma_aux`` of (5.15); without it ``sigma = Lambda [1; q]``,
        the pure switching surfaces for which scaling a row of Lambda by a positive number
        changes nothing (Section 5.3's normalisation argument).

    Raises
    ------
    ValueError
        If ``u_min`` or ``u_max`` is not two finite numbers or ``u_min > u_max``, ``target`` is
        not a :class:`TargetSet`, ``facing_tolerance`` is not a positive number, or ``with_aux``
        is not a bool.
    """

    u_min: tuple[float, float] = (0.0, -1.0)
    u_max: tuple[float, float] = (0.5, 1.0)
    target: TargetSet = TargetSet()
    facing_tolerance: float = 0.2
    with_aux: bool = True

    def __post_init__(self):
        for name in ("u_min", "u_max"):
            value = real_array(getattr(self, name), name, shape=(2,))
            object.__setattr__(self, name, tuple(value.tolist()))
        if not isinstance(self.target, TargetSet):
            raise ValueError(f"target must be a TargetSet; got {self.target!r}")
        object.__setattr__(self, "facing_tolerance",
                           positive_number(self.facing_tolerance, "facing_tolerance"))
        if not isinstance(self.with_aux, bool):
            raise ValueError(f"with_aux must be True or False; got {self.with_aux!r}")
        if any(lo > hi for lo, hi in zip(self.u_min, self.u_max, strict=True)):
            raise ValueError(f"u_min {self.u_min} must not exceed u_max {self.u_max}")

    @property
    def parameter_shape(self) -> tuple[int, int]:
        """Shape of Lambda: (m, n + 1)."""
        return (2, 4)

    def sigma(self, q, Lambda) -> np.ndarray:
        """The switching functions sigma(q) = sigma_aux(q) + Lambda [1; q] of (5.15)-(5.18).

        Parameters
        ----------
        q : array_like, shape (3,)
            Pose.
        Lambda : array_like, shape (2, 4)
            The parameters of the switching surfaces.

        Returns
        -------
        numpy.ndarray, shape (2,)

        Raises
        ------
        ValueError
            If ``q`` is not three finite numbers or ``Lambda`` not a finite 2 x 4 matrix.
        """
        Lambda = self._lambda(Lambda)
        q = _state(q)
        fixed = (default_sigma_aux(q, self.target, self.facing_tolerance) if self.with_aux
                 else np.zeros(2))
        return fixed + Lambda @ np.r_[1.0, q]

    def __call__(self, q, Lambda) -> np.ndarray:
        """The control k_Lambda(q) of (5.19)."""
        if self.target.contains(q):
            return np.zeros(2)
        s = self.sigma(q, Lambda)
        return np.where(s >= 0, self.u_max, self.u_min).astype(float)

    def scalar(self, x: float, y: float, theta: float, Lambda) -> tuple[float, float]:
        """The control (5.19) on plain floats (the fast path of the MPC's predictions).

        Parameters
        ----------
        x, y, theta : float
            Pose.
        Lambda : numpy.ndarray, shape (2, 4)
            The parameters of the switching surfaces, already validated.

        Returns
        -------
        (float, float)
            ``(v, w)``.
        """
        t = self.target
        if math.hypot(x, y) <= t.radius and abs(wrap_angle(float(theta))) <= t.heading:
            return 0.0, 0.0
        s1, s2 = (_sigma_aux_scalar(x, y, theta, t.radius, self.facing_tolerance)
                  if self.with_aux else (0.0, 0.0))
        row1, row2 = Lambda
        s1 += row1[0] + row1[1] * x + row1[2] * y + row1[3] * theta
        s2 += row2[0] + row2[1] * x + row2[2] * y + row2[3] * theta
        return (self.u_max[0] if s1 >= 0 else self.u_min[0],
                self.u_max[1] if s2 >= 0 else self.u_min[1])

    def _lambda(self, Lambda) -> np.ndarray:
        Lambda = real_array(Lambda, "Lambda", finite=False)
        if Lambda.size == 8:
            Lambda = Lambda.reshape(2, 4)
        if Lambda.shape != (2, 4) or not np.all(np.isfinite(Lambda)):
            raise ValueError(f"Lambda must be a finite 2 x 4 matrix; got shape {Lambda.shape}")
        return Lambda


def _state(q) -> np.ndarray:
    return real_array(q, "q", shape=(3,))


def normalize_switching_parameters(Lambda) -> tuple[np.ndarray, np.ndarray]:
    """Scale each row of Lambda so that its constant term is -1, 0 or 1 (Section 5.3).

    The half-spaces ``Lambda_j [1; q] >= 0`` do not change when a row is multiplied by a
    positive number, which is the thesis' reason to fix ``lambda_j0`` in ``{-1, 0, 1}``.  With a
    fixed part ``sigma_aux`` in the switching function (5.15) the scaling does change
    ``sigma_aux + Lambda_j [1; q]``, so the normalised and the original parameters can give
    different feedbacks; chapter 5 measures how often.

    Parameters
    ----------
    Lambda : array_like, shape (m, n + 1)
        Switching parameters, the constant term first in each row.

    Returns
    -------
    normalized : numpy.ndarray, shape (m, n + 1)
        ``Lambda_j / |lambda_j0|`` for the rows with ``lambda_j0 != 0``, the other rows as given.
    scales : numpy.ndarray, shape (m,)
        The positive factors applied (1 for rows left alone).

    Raises
    ------
    ValueError
        If ``Lambda`` is not a finite matrix with a constant column and at least one state
        column.
    """
    Lambda = real_array(Lambda, "Lambda", ndim=2)
    if Lambda.shape[1] < 2:
        raise ValueError(f"Lambda must have a constant term and at least one state column; "
                         f"got shape {Lambda.shape}")
    constant = np.abs(Lambda[:, 0])
    scales = np.where(constant > 0, 1.0 / np.where(constant > 0, constant, 1.0), 1.0)
    return Lambda * scales[:, None], scales

