"""Example 4 of Chapter 3: the simple car (double integrator) driven to rest at a target.

``q'' = u``, state ``x = (q, q')``, from ``(q0, v0)`` to ``(qf, 0)``.

* Minimum time with ``|u| <= u_max``: by the maximum principle the control is bang-bang with
  at most one switch (:func:`min_time_double_integrator`, closed form).
* Minimum energy ``int_0^T u^2 dt`` with ``T`` fixed: the adjoint is linear in time, so the
  control is ``u(t) = c1 + c2 t`` (:func:`min_energy_double_integrator`, closed form).

:func:`double_integrator_direct` solves both problems by a direct method (piecewise-constant
controls, exact discretisation, IPOPT) for comparison.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._validate import positive_integer, positive_number, real_number

__all__ = [
    "BangBangSolution",
    "min_time_double_integrator",
    "MinEnergySolution",
    "min_energy_double_integrator",
    "DirectSolution",
    "double_integrator_direct",
]


def _check(q0, v0, qf, name_value_pairs=()):
    for name, value in (("q0", q0), ("v0", v0), ("qf", qf), *name_value_pairs):
        real_number(value, name)


@dataclass(frozen=True)
class BangBangSolution:
    """Minimum-time solution: ``u = u_first`` on ``[0, t_switch)``, ``-u_first`` until ``T``.

    Attributes
    ----------
    T : float
        Minimum time (s).
    t_switch : float
        Switching time (s).
    u_first : float
        The control of the first arc, ``+-u_max``.
    q0, v0 : float
        Initial position and velocity.
    """

    T: float
    t_switch: float
    u_first: float
    q0: float
    v0: float

    def control(self, t):
        """The optimal control at the times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
            ``+-u_max``, of the shape of ``t``.
        """
        t = np.asarray(t, dtype=float)
        return np.where(t < self.t_switch, self.u_first, -self.u_first)

    def state(self, t):
        """Position and velocity at the times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (K,)
            Times (s).

        Returns
        -------
        numpy.ndarray, shape (K, 2)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a, ts = self.u_first, self.t_switch
        first = t < ts
        q_s = self.q0 + self.v0 * ts + a * ts**2 / 2
        v_s = self.v0 + a * ts
        tau = t - ts
        q = np.where(first, self.q0 + self.v0 * t + a * t**2 / 2, q_s + v_s * tau - a * tau**2 / 2)
        v = np.where(first, self.v0 + a * t, v_s - a * tau)
        return np.column_stack([q, v])


def min_time_double_integrator(q0: float, v0: float, qf: float, u_max: float = 1.0
                               ) -> BangBangSolution:
    """Closed-form minimum-time control of the double integrator to ``(qf, 0)``.

    With first control ``a = +-u_max`` and switch at ``(e_s, v_s)`` (``e = q - qf``), the
    second arc with ``-a`` ends at rest exactly when ``e_s = -v_s^2 / (2a)``; energy along
    the first arc gives ``v_s^2 = v0^2 / 2 - a e0``.  Of the two signs, the one with
    non-negative arc durations is optimal.

    Parameters
    ----------
    q0, v0 : float
        Initial position (m) and velocity (m/s).
    qf : float
        Final position (m); the final velocity is 0.
    u_max : float, default 1.0
        Bound on ``|u|``.

    Returns
    -------
    BangBangSolution
    """
    _check(q0, v0, qf, (("u_max", u_max),))
    u_max = positive_number(u_max, "u_max")
    e0 = q0 - qf
    best = None
    for a in (u_max, -u_max):
        vs2 = v0**2 / 2 - a * e0
        if vs2 < -1e-14:
            continue
        v_s = math.copysign(math.sqrt(max(vs2, 0.0)), a)
        t_s, tau = (v_s - v0) / a, v_s / a
        if t_s < -1e-12 or tau < -1e-12:
            continue
        candidate = BangBangSolution(T=max(t_s, 0) + max(tau, 0), t_switch=max(t_s, 0.0),
                                     u_first=a, q0=q0, v0=v0)
        if best is None or candidate.T < best.T:
            best = candidate
    if best is None:  # pragma: no cover - one sign always works for a double integrator
        raise RuntimeError("no bang-bang arc reaches the target")
    return best


@dataclass(frozen=True)
class MinEnergySolution:
    """Minimum-energy solution ``u(t) = c1 + c2 t`` on ``[0, T]``.

    Attributes
    ----------
    T : float
        The fixed final time (s).
    c1, c2 : float
        Coefficients of the affine control.
    q0, v0 : float
        Initial position and velocity.
    """

    T: float
    c1: float
    c2: float
    q0: float
    v0: float

    def control(self, t):
        """The optimal control at the times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
            ``c1 + c2 t``, of the shape of ``t``.
        """
        return self.c1 + self.c2 * np.asarray(t, dtype=float)

    def state(self, t):
        """Position and velocity at the times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (K,)
            Times (s).

        Returns
        -------
        numpy.ndarray, shape (K, 2)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        v = self.v0 + self.c1 * t + self.c2 * t**2 / 2
        q = self.q0 + self.v0 * t + self.c1 * t**2 / 2 + self.c2 * t**3 / 6
        return np.column_stack([q, v])

    @property
    def energy(self) -> float:
        """``int_0^T u^2 dt``."""
        T = self.T
        return self.c1**2 * T + self.c1 * self.c2 * T**2 + self.c2**2 * T**3 / 3


def min_energy_double_integrator(q0: float, v0: float, qf: float, T: float) -> MinEnergySolution:
    """Closed-form minimum of ``int_0^T u^2 dt`` to ``(qf, 0)`` at the fixed time ``T``.

    The maximum principle gives ``u = p2`` with ``p2`` affine in ``t``; the two terminal
    conditions fix its two coefficients.

    Parameters
    ----------
    q0, v0 : float
        Initial position (m) and velocity (m/s).
    qf : float
        Final position (m); the final velocity is 0.
    T : float
        Final time (s).

    Returns
    -------
    MinEnergySolution
    """
    _check(q0, v0, qf, (("T", T),))
    T = positive_number(T, "T")
    matrix = np.array([[T, T**2 / 2], [T**2 / 2, T**3 / 6]])
    rhs = np.array([-v0, qf - q0 - v0 * T])
    c1, c2 = np.linalg.solve(matrix, rhs)
    return MinEnergySolution(T=float(T), c1=float(c1), c2=float(c2), q0=q0, v0=v0)


@dataclass(frozen=True)
class DirectSolution:
    """Direct-method solution of Example 4, the result of :func:`double_integrator_direct`.

    Attributes
    ----------
    t : numpy.ndarray, shape (N + 1,)
        Grid times (s).
    x : numpy.ndarray, shape (N + 1, 2)
        Position and velocity at the grid times.
    u : numpy.ndarray, shape (N,)
        Control on each interval.
    T : float
        Final time (s): optimised for ``"min_time"``, given for ``"min_energy"``.
    objective : float
        The optimal value of the discretised problem.
    status : str
        IPOPT's return status.
    success : bool
        Whether IPOPT reports a solution.
    solve_time : float
        Wall time of the solver call (s).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    T: float
    objective: float
    status: str
    success: bool
    solve_time: float


def double_integrator_direct(kind: str, q0: float, v0: float, qf: float, u_max: float = 1.0,
                             T: float | None = None, N: int = 100) -> DirectSolution:
    """Solve Example 4 by a direct method with ``N`` piecewise-constant controls.

    The dynamics are discretised exactly (zero-order hold), so the grid states are those of
    the continuous system under the returned controls.

    Parameters
    ----------
    kind : {"min_time", "min_energy"}
        ``"min_time"`` makes the final time a decision variable; ``"min_energy"`` needs ``T``.
    q0, v0 : float
        Initial position (m) and velocity (m/s).
    qf : float
        Final position (m); the final velocity is 0.
    u_max : float, default 1.0
        Bound on ``|u|`` (both kinds).
    T : float, optional
        Final time (s) of ``"min_energy"``.
    N : int, default 100
        Number of grid intervals.

    Returns
    -------
    DirectSolution
    """
    if kind not in ("min_time", "min_energy"):
        raise ValueError(f"kind must be 'min_time' or 'min_energy'; got {kind!r}")
    _check(q0, v0, qf, (("u_max", u_max),))
    N = positive_integer(N, "N")
    if kind == "min_energy":
        if T is None:
            raise ValueError("T must be a positive horizon for the minimum-energy problem")
        T = positive_number(T, "T")
    opti = ca.Opti()
    U = opti.variable(N)
    # An MX decision variable for the minimum time, the given float otherwise.
    horizon: Any = opti.variable() if kind == "min_time" else T
    h = horizon / N
    x: Any = ca.vertcat(q0, v0)
    states = [x]
    for k in range(N):
        x = ca.vertcat(x[0] + h * x[1] + h**2 / 2 * U[k], x[1] + h * U[k])
        states.append(x)
    opti.subject_to(states[-1] == ca.vertcat(qf, 0.0))
    opti.subject_to(opti.bounded(-u_max, U, u_max))
    if kind == "min_time":
        guess = min_time_double_integrator(q0, v0, qf, u_max).T
        opti.subject_to(horizon >= 1e-3)
        opti.set_initial(horizon, 1.2 * guess)
        opti.minimize(horizon)
    else:
        opti.minimize(h * ca.sumsqr(U))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    start = time.perf_counter()
    try:
        solution = opti.solve()
        success, value = True, solution.value
        status = opti.stats()["return_status"]
    except RuntimeError:
        success, value = False, opti.debug.value
        status = opti.stats()["return_status"]
    solve_time = time.perf_counter() - start
    T_value = float(value(horizon)) if kind == "min_time" else float(horizon)
    X = np.array([np.ravel(value(s)) for s in states])
    u = np.ravel(value(U))
    objective = T_value if kind == "min_time" else float(T_value / N * np.sum(u**2))
    return DirectSolution(t=np.linspace(0, T_value, N + 1), x=X, u=u, T=T_value,
                          objective=objective, status=status, success=success,
                          solve_time=solve_time)
