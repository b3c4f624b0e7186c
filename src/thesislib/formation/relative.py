"""Relative models of the formation (Section 7.4.2): the pose of a vehicle seen from the
reference vehicle (Figure 7.1), its exact rate and the linearisation (7.13).

The relative pose of vehicle ``i`` is ``z^i = (R(theta_r)' (p_i - p_r), theta_i - theta_r)``.
The formation layer's input is the pair of wheel-speed corrections ``(du1, du2)``; in the
variables of (7.13), ``v_l = du1 + du2`` and ``v_w = du1 - du2`` (:data:`WHEEL_TO_SPEEDS`).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._validate import real_array, real_number
from ..geometry import wrap_angle
from ..lqr import zero_order_hold

__all__ = [
    "relative_pose",
    "relative_dynamics",
    "linearized_relative_model",
    "WHEEL_TO_SPEEDS",
    "zero_order_hold",
]

#: ``(v, w) = WHEEL_TO_SPEEDS @ (u1, u2)`` for the wheel-speed robot (7.6)-(7.8).
WHEEL_TO_SPEEDS = np.array([[1.0, 1.0], [1.0, -1.0]])


def _poses(q, name: str) -> np.ndarray:
    q = real_array(q, name, finite=False)
    if q.shape[-1:] != (3,) or q.ndim > 2 or not np.all(np.isfinite(q)):
        raise ValueError(f"{name} must be finite poses (x, y, theta) of shape (3,) or (K, 3)")
    return q


def relative_pose(q, q_reference, ops=np):
    """Pose of ``q`` in the frame of ``q_reference`` (Figure 7.1).

    Parameters
    ----------
    q, q_reference : array_like, shape (3,) or (K, 3), or casadi expressions
        World poses.  With ``ops=casadi`` each is a pose of three entries (numbers or CasADi
        expressions).
    ops : module, default numpy
        ``numpy`` or ``casadi``: one change of frame for the simulation and for an optimiser's
        expressions (the heading is wrapped by :func:`thesislib.geometry.wrap_angle`).

    Returns
    -------
    numpy.ndarray, shape (3,) or (K, 3), or casadi expression, shape (3, 1)
        ``z = (R(theta_r)' (p - p_r), wrap(theta - theta_r))``.

    Raises
    ------
    ValueError
        If ``ops`` is NumPy and a pose is not finite or not of shape (3,) or (K, 3), or
        ``ops`` is neither NumPy nor CasADi.

    Examples
    --------
    >>> relative_pose((1.0, 1.0, np.pi), (0.0, 1.0, np.pi / 2)).round(12).tolist()
    [0.0, -1.0, 1.570796326795]
    """
    if ops is not np:
        if ops is not ca:
            raise ValueError(f"ops must be numpy or casadi; got {getattr(ops, '__name__', ops)!r}")
        c, s = ops.cos(q_reference[2]), ops.sin(q_reference[2])
        dx, dy = q[0] - q_reference[0], q[1] - q_reference[1]
        return ops.vertcat(c * dx + s * dy, -s * dx + c * dy,
                           wrap_angle(q[2] - q_reference[2], ops))
    q, r = _poses(q, "q"), _poses(q_reference, "q_reference")
    d = q[..., :2] - r[..., :2]
    c, s = np.cos(r[..., 2]), np.sin(r[..., 2])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1],
                     wrap_angle(q[..., 2] - r[..., 2])], axis=-1)


def relative_dynamics(z, v_relative, nominal_speed: float, nominal_turn_rate: float):
    """Exact rate of the relative pose of a unicycle seen from a reference unicycle.

    The vehicle drives at ``(v_n + v_l, w_n + v_w)``, the reference at ``(v_n, w_n)``::

        z1' =  w_n z2 + (v_n + v_l) cos z3 - v_n
        z2' = -w_n z1 + (v_n + v_l) sin z3
        z3' =  v_w

    Linearised at ``z = 0``, ``(v_l, v_w) = 0`` this is (7.13).

    Parameters
    ----------
    z : array_like, shape (3,)
        Relative pose.
    v_relative : array_like, shape (2,)
        ``(v_l, v_w)``: the vehicle's speed and turn rate relative to the reference's.
    nominal_speed, nominal_turn_rate : float
        ``v_n`` (m/s) and ``w_n`` (rad/s) of the reference.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``z'``.

    Raises
    ------
    ValueError
        If ``z`` is not three finite numbers, ``v_relative`` not two, or a nominal value not
        a finite number.
    """
    z = real_array(z, "z", shape=(3,))
    vl, vw = real_array(v_relative, "v_relative", shape=(2,))
    vn = real_number(nominal_speed, "nominal_speed")
    wn = real_number(nominal_turn_rate, "nominal_turn_rate")
    speed = vn + vl
    return np.array([wn * z[1] + speed * math.cos(z[2]) - vn,
                     -wn * z[0] + speed * math.sin(z[2]), vw])


def linearized_relative_model(nominal_speed: float, nominal_turn_rate: float = 0.0):
    """The continuous-time model (7.13): ``z' = A z + B (v_l, v_w)``.

    Parameters
    ----------
    nominal_speed : float
        ``v_n`` (m/s).
    nominal_turn_rate : float, default 0.0
        ``w_n`` (rad/s).

    Returns
    -------
    A : numpy.ndarray, shape (3, 3)
        ``[[0, w_n, 0], [-w_n, 0, v_n], [0, 0, 0]]``.
    B : numpy.ndarray, shape (3, 2)
        ``[[1, 0], [0, 0], [0, 1]]``.

    Raises
    ------
    ValueError
        If a nominal value is not a finite number.
    """
    vn = real_number(nominal_speed, "nominal_speed")
    wn = real_number(nominal_turn_rate, "nominal_turn_rate")
    A = np.array([[0.0, wn, 0.0], [-wn, 0.0, vn], [0.0, 0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    return A, B
