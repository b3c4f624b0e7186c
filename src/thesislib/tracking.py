"""Trajectory tracking of the unicycle (Section 2.3.2).

Sign convention (used everywhere in the book): the error is the reference *minus* the robot,
rotated into the robot's frame, as in (2.39)::

    e = R(theta)^T (q_d - q),   e3 = theta_d - theta.

Chapter 6 (6.18) writes the error the other way round (``q - q_r``); the book converts to
this convention there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ._validate import positive_number, real_array, real_number, speed_pairs
from .geometry import wrap_angle
from .models import simulate_feedback, unicycle, unicycle_exact

__all__ = [
    "tracking_error",
    "error_dynamics",
    "linearized_error_model",
    "discretized_error_model",
    "derive_error_dynamics",
    "derive_linearized_error_model",
    "flat_inputs",
    "TrackingRun",
    "track_constant_reference",
]


def tracking_error(q, q_d, ops=np):
    """Tracking error (2.39) of the robot ``q`` against the reference ``q_d``.

    Parameters
    ----------
    q, q_d : array_like, shape (3,) or (K, 3), or casadi/sympy expressions of three entries
        Robot and reference poses ``(x, y, theta)``.
    ops : module, default numpy
        ``numpy`` for numbers; ``casadi`` or ``sympy`` for expressions (the cost of an optimal
        control problem), where ``e3`` is wrapped by ``atan2(sin, cos)``
        (:func:`~thesislib.geometry.wrap_angle`).

    Returns
    -------
    numpy.ndarray, shape (3,) or (K, 3), or casadi.SX/MX or sympy.Matrix, shape (3, 1)
        ``e = R(theta)^T (q_d - q)``: longitudinal, lateral and heading error, with ``e3``
        wrapped to ``(-pi, pi]``.

    Raises
    ------
    ValueError
        If numeric ``q`` and ``q_d`` do not both have shape (3,) or (K, 3) of finite numbers.

    Examples
    --------
    >>> tracking_error([0.0, 0.0, np.pi / 2], [1.0, 2.0, np.pi / 2]).round(12).tolist()
    [2.0, -1.0, 0.0]
    >>> import casadi
    >>> q = casadi.SX.sym("q", 3)
    >>> tracking_error(q, [1.0, 2.0, 0.0], casadi).shape
    (3, 1)
    """
    if ops is not np:
        sizes = [v.numel() if hasattr(v, "numel") else len(v) for v in (q, q_d)]
        if sizes != [3, 3]:
            raise ValueError(f"q and q_d must have three entries each; got {sizes[0]}, {sizes[1]}")
        e1, e2, e3 = _rotated_error((q[0], q[1], q[2]), (q_d[0], q_d[1], q_d[2]), ops)
        return ops.vertcat(e1, e2, e3) if hasattr(ops, "vertcat") else ops.Matrix([e1, e2, e3])
    q = real_array(q, "q")
    q_d = real_array(q_d, "q_d")
    if q.ndim not in (1, 2) or q.shape != q_d.shape or q.shape[-1] != 3:
        raise ValueError(f"q and q_d must both have shape (3,) or (K, 3); got {q.shape}, {q_d.shape}")
    return np.stack(_rotated_error(np.moveaxis(q, -1, 0), np.moveaxis(q_d, -1, 0), np), -1)


def _rotated_error(q, q_d, ops) -> tuple:
    """The three entries of (2.39) from the poses' entries: the one arithmetic of the error."""
    dx, dy = q_d[0] - q[0], q_d[1] - q[1]
    c, s = ops.cos(q[2]), ops.sin(q[2])
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(q_d[2] - q[2], ops)


def error_dynamics(e, v: float, w: float, v_d: float, w_d: float) -> np.ndarray:
    """Right-hand side of the error dynamics (2.42) for the robot inputs ``(v, w)``.

    Parameters
    ----------
    e : array_like, shape (3,)
        Tracking error (2.39).
    v, w : float
        Robot forward speed (m/s) and turn rate (rad/s).
    v_d, w_d : float
        Reference forward speed and turn rate.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``e'``.

    Raises
    ------
    ValueError
        If ``e`` is not three finite numbers or an input is not a finite number.
    """
    e1, e2, e3 = real_array(e, "e", shape=(3,))
    v, w = real_number(v, "v"), real_number(w, "w")
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")
    return np.array([e2 * w - v + v_d * np.cos(e3), -e1 * w + v_d * np.sin(e3), w_d - w])


def linearized_error_model(v_d: float, w_d: float):
    """Matrices of the linearised error model (2.44).

    The inputs are ``u1 = -v + v_d cos e3`` and ``u2 = w_d - w``.

    Parameters
    ----------
    v_d, w_d : float
        Reference forward speed (m/s) and turn rate (rad/s).

    Returns
    -------
    A : numpy.ndarray, shape (3, 3)
    B : numpy.ndarray, shape (3, 2)

    Raises
    ------
    ValueError
        If ``v_d`` or ``w_d`` is not a finite real number.
    """
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")
    A = np.array([[0.0, w_d, 0.0], [-w_d, 0.0, v_d], [0.0, 0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    return A, B


def discretized_error_model(v_d, w_d, h: float):
    """Exact zero-order hold of the linearised error model (2.44) over ``h``, in closed form.

    With ``c = cos(w_d h)`` and ``s = sin(w_d h)``, ``A_d = e^{A h}`` rotates ``(e1, e2)`` by
    ``w_d h`` and feeds ``e3`` into them through ``v_d``; ``B_d = int_0^h e^{A t} dt B``.  Near
    ``w_d h = 0`` the divided differences are replaced by their Taylor series.  This is what
    :func:`thesislib.lqr.zero_order_hold` computes from a matrix exponential, for many
    reference points at once.

    Parameters
    ----------
    v_d, w_d : float or array_like, shape (K,)
        Reference forward speeds (m/s) and turn rates (rad/s).
    h : float
        The hold time (s).

    Returns
    -------
    A_d : numpy.ndarray, shape (K, 3, 3)
    B_d : numpy.ndarray, shape (K, 3, 2)

    Raises
    ------
    ValueError
        If ``v_d`` and ``w_d`` are not finite scalars or 1-D arrays of one shape, or ``h`` is not a
        positive number.
    """
    v, w = speed_pairs(v_d, w_d, "v_d", "w_d")
    h = positive_number(h, "h")
    x = w * h
    c, s = np.cos(x), np.sin(x)
    small = np.abs(x) < 1e-4
    safe = np.where(small, 1.0, x)
    # Divided differences in x = w h, each times the power of h that makes it dimensional:
    # sinc = sin(x)/x, cosc = (1 - cos x)/x, cubic = (x - sin x)/x^2, half = (1 - cos x)/x^2.
    sinc = np.where(small, 1.0 - x**2 / 6, s / safe)
    cosc = np.where(small, x / 2 - x**3 / 24, (1.0 - c) / safe)
    cubic = np.where(small, x / 6 - x**3 / 120, (x - s) / safe**2)
    half = np.where(small, 0.5 - x**2 / 24, (1.0 - c) / safe**2)
    K = v.size
    Ad = np.zeros((K, 3, 3))
    Ad[:, 0, 0], Ad[:, 0, 1], Ad[:, 1, 0], Ad[:, 1, 1] = c, s, -s, c
    Ad[:, 0, 2], Ad[:, 1, 2], Ad[:, 2, 2] = v * h * cosc, v * h * sinc, 1.0
    Bd = np.zeros((K, 3, 2))
    Bd[:, 0, 0], Bd[:, 1, 0] = h * sinc, -h * cosc
    Bd[:, 0, 1], Bd[:, 1, 1], Bd[:, 2, 1] = v * h**2 * cubic, v * h**2 * half, h
    return Ad, Bd


def derive_error_dynamics():
    """Derive (2.42) symbolically from (2.39) and the unicycle (2.17).

    Returns
    -------
    e_dot : sympy.Matrix, shape (3, 1)
        The derivative of ``e`` written in ``e1, e2, e3, v, w, v_d, w_d``.
    symbols : dict
        The symbols used, by name.
    """
    t = sp.Symbol("t", real=True)
    x, y, th, xd, yd, thd = (sp.Function(n, real=True)(t) for n in ("x", "y", "theta",
                                                                      "x_d", "y_d", "theta_d"))
    v, w, vd, wd = sp.symbols("v w v_d w_d", real=True)
    e1, e2, e3 = sp.symbols("e1 e2 e3", real=True)
    R = sp.Matrix([[sp.cos(th), sp.sin(th), 0], [-sp.sin(th), sp.cos(th), 0], [0, 0, 1]])
    e = R * sp.Matrix([xd - x, yd - y, thd - th])
    robot = unicycle.f_sympy(sp.Matrix([x, y, th]), sp.Matrix([v, w]))
    reference = unicycle.f_sympy(sp.Matrix([xd, yd, thd]), sp.Matrix([vd, wd]))
    rates = {
        sp.Derivative(x, t): robot[0], sp.Derivative(y, t): robot[1],
        sp.Derivative(th, t): robot[2], sp.Derivative(xd, t): reference[0],
        sp.Derivative(yd, t): reference[1], sp.Derivative(thd, t): reference[2],
    }
    e_dot = e.diff(t).subs(rates)
    # Express the reference through the error: q_d = q + R(theta)^T e.
    back = {
        xd: x + sp.cos(th) * e1 - sp.sin(th) * e2,
        yd: y + sp.sin(th) * e1 + sp.cos(th) * e2,
        thd: th + e3,
    }
    e_dot = e_dot.subs(back).applyfunc(lambda z: sp.simplify(sp.expand_trig(sp.expand(z))))
    return e_dot, {"v": v, "w": w, "v_d": vd, "w_d": wd, "e1": e1, "e2": e2, "e3": e3}


def derive_linearized_error_model():
    """Linearise (2.42) at ``e = 0`` in the inputs ``u1 = -v + v_d cos e3``, ``u2 = w_d - w``.

    Returns
    -------
    f : sympy.Matrix, shape (3, 1)
        The exact nonlinear form (2.43).
    A : sympy.Matrix, shape (3, 3)
        Its Jacobian in ``e`` at ``e = 0``, ``u = 0`` (2.44).
    B : sympy.Matrix, shape (3, 2)
        Its Jacobian in ``u``.
    symbols : dict of str to sympy.Symbol
        The symbols ``e1, e2, e3, u1, u2, v_d, w_d`` by name.
    """
    e_dot, s = derive_error_dynamics()
    u1, u2 = sp.symbols("u1 u2", real=True)
    inputs = {s["v"]: s["v_d"] * sp.cos(s["e3"]) - u1, s["w"]: s["w_d"] - u2}
    nonlinear = e_dot.subs(inputs).applyfunc(sp.expand)
    e = sp.Matrix([s["e1"], s["e2"], s["e3"]])
    u = sp.Matrix([u1, u2])
    at_zero = {s["e1"]: 0, s["e2"]: 0, s["e3"]: 0, u1: 0, u2: 0}
    A = nonlinear.jacobian(e).subs(at_zero)
    B = nonlinear.jacobian(u).subs(at_zero)
    return nonlinear, A, B, {**s, "u1": u1, "u2": u2}


def flat_inputs(x_dot, y_dot, x_ddot, y_ddot, forward: bool = True):
    """Reference inputs (2.36) and (2.38) from a Cartesian trajectory and its derivatives.

    ``v_d = +-sqrt(x'^2 + y'^2)`` and ``w_d = (y'' x' - x'' y') / (x'^2 + y'^2)``.

    Parameters
    ----------
    x_dot, y_dot, x_ddot, y_ddot : float or array_like
        First and second time derivatives of the flat output ``(x, y)``.
    forward : bool, default True
        The sign of ``v_d``: forward or backward motion.

    Returns
    -------
    v_d, w_d : float or numpy.ndarray
        The inputs.

    Raises
    ------
    ValueError
        If an argument holds NaN, infinity or a non-number, the arguments do not broadcast,
        the speed vanishes somewhere ((2.38) divides by it) or the inputs overflow.
    """
    x_dot, y_dot = real_array(x_dot, "x_dot"), real_array(y_dot, "y_dot")
    x_ddot, y_ddot = real_array(x_ddot, "x_ddot"), real_array(y_ddot, "y_ddot")
    try:
        shape = np.broadcast_shapes(x_dot.shape, y_dot.shape, x_ddot.shape, y_ddot.shape)
    except ValueError:
        raise ValueError(f"x_dot, y_dot, x_ddot and y_ddot must broadcast together; got shapes "
                         f"{x_dot.shape}, {y_dot.shape}, {x_ddot.shape}, {y_ddot.shape}") from None
    speed2 = x_dot**2 + y_dot**2
    if np.any(speed2 == 0):
        raise ValueError("the trajectory must have non-zero speed: (2.38) divides by it")
    v = np.broadcast_to(np.sqrt(speed2) * (1.0 if forward else -1.0), shape)
    w = np.broadcast_to((y_ddot * x_dot - x_ddot * y_dot) / speed2, shape)
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
        raise ValueError("the inputs overflow: the speed or the curvature is too large for a "
                         "float (or the speed squared underflows to a subnormal)")
    return (v[()], w[()]) if v.ndim == 0 else (np.array(v), np.array(w))


@dataclass(frozen=True)
class TrackingRun:
    """Closed-loop tracking run, the result of :func:`track_constant_reference`.

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Sample times (s).
    q, q_d : numpy.ndarray, shape (K, 3)
        Robot and reference poses.
    e : numpy.ndarray, shape (K, 3)
        Tracking error (2.39).
    u : numpy.ndarray, shape (K, 2)
        Robot inputs ``(v, w)``.
    """

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    e: np.ndarray
    u: np.ndarray


def track_constant_reference(q0, q_d0, v_d: float, w_d: float, K, t_final: float,
                             dt: float = 0.01) -> TrackingRun:
    """Track a reference unicycle with constant ``(v_d, w_d)`` by ``u = -K e`` on (2.43).

    The robot applies ``v = v_d cos e3 - u1`` and ``w = w_d - u2`` (the change of inputs before
    (2.43)); the reference moves along the exact arc of (2.17).

    Parameters
    ----------
    q0, q_d0 : array_like, shape (3,)
        Initial robot and reference configurations.
    v_d, w_d : float
        Constant reference inputs.
    K : array_like, shape (2, 3)
        Gain of the linear feedback on the error.
    t_final : float
        Horizon (s), a multiple of ``dt``.
    dt : float, default 0.01
        RK4 step (s).

    Returns
    -------
    TrackingRun

    Raises
    ------
    ValueError
        If ``K`` is not a 2 x 3 array or ``q_d0`` not three finite numbers, ``v_d`` or ``w_d`` is
        not a finite real number; and as :func:`thesislib.models.simulate_feedback` does for ``q0``,
        ``t_final`` and ``dt`` (``t_final`` a positive multiple of ``dt``).
    """
    K = real_array(K, "K", shape=(2, 3))
    q_d0 = real_array(q_d0, "q_d0", shape=(3,))
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")

    def reference(t):
        return unicycle_exact(q_d0, v_d, w_d, [t])[0]

    def feedback(t, q):
        e = tracking_error(q, reference(t))
        u1, u2 = -K @ e
        return np.array([v_d * np.cos(e[2]) - u1, w_d - u2])

    run = simulate_feedback(unicycle, q0, feedback, t_final, dt)
    t, q, u = run.t, run.q, run.u
    q_d = unicycle_exact(q_d0, v_d, w_d, t)
    return TrackingRun(t=t, q=q, q_d=q_d, e=tracking_error(q, q_d), u=u)
