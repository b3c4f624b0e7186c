"""Example 4 of Chapter 3: the simple car (double integrator) driven to rest at a target.

``q'' = u``, state ``x = (q, q')``, from ``(q0, v0)`` to ``(qf, 0)``.

* Minimum time with ``|u| <= u_max``: by the maximum principle the control is bang-bang with
  at most one switch (:func:`min_time_double_integrator`, closed form).
* Minimum energy ``int_0^T u^2 dt`` with ``T`` fixed: the adjoint is linear in time, so the
  control is ``u(t) = c1 + c2 t`` (:func:`min_energy_double_integrator`, closed form).

:func:`double_integrator_direct` solves both problems by a direct method (piecewise-constant
controls, exact discretisation, IPOPT) for comparison, and :func:`indirect_double_integrator`
by the indirect method (the maximum principle's boundary-value problem, by shooting or by
``scipy.integrate.solve_bvp``).  :func:`min_time_value` is the minimum-time function, the value
function of the Hamilton-Jacobi equation (3.12) for the minimum-time problem.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ._validate import positive_integer, positive_number, real_array, real_number

__all__ = [
    "BangBangSolution",
    "min_time_double_integrator",
    "MinEnergySolution",
    "min_energy_double_integrator",
    "DirectSolution",
    "double_integrator_direct",
    "IndirectSolution",
    "indirect_double_integrator",
    "min_time_value",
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

    Raises
    ------
    ValueError
        If ``q0``, ``v0`` or ``qf`` is not a finite real number, or ``u_max`` not a positive one.
    RuntimeError
        Never for such arguments (one of the two bang-bang arcs always reaches the target); it
        guards the construction.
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

    Raises
    ------
    ValueError
        If ``q0``, ``v0`` or ``qf`` is not a finite real number, or ``T`` not a positive one.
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

    Raises
    ------
    ValueError
        If ``kind`` is neither ``"min_time"`` nor ``"min_energy"``, ``q0``, ``v0``, ``qf`` or
        ``u_max`` is not a finite real number (for ``"min_time"``, a non-positive ``u_max``
        too: its guess is :func:`min_time_double_integrator`), ``N`` not a positive integer, or
        ``T`` (required by ``"min_energy"``) missing or not positive.  A solve that IPOPT does
        not finish is not an error: it is reported by ``success`` and ``status``.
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


# ---------------------------------------------------------------------------------------------
# The indirect method (Section 3.3.1) and the minimum-time function (Section 3.5)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class IndirectSolution:
    """Solution of Example 4's Pontryagin boundary-value problem (Section 3.3.1).

    Attributes
    ----------
    kind : {"min_time", "min_energy"}
    method : {"shooting", "bvp"}
    T : float
        Final time (s): found for minimum time, given for minimum energy.
    t : numpy.ndarray, shape (K,)
        Times (s).
    x : numpy.ndarray, shape (K, 2)
        State ``(q, v)``.
    p : numpy.ndarray, shape (K, 2)
        Costate ``(p1, p2)`` of the maximum principle with ``H = p . f - L`` (normal case).
    u : numpy.ndarray, shape (K,)
        The control maximising ``H`` pointwise.
    switching : numpy.ndarray, shape (K,)
        The switching function ``p2``: for minimum time ``u = u_max sign(p2)``; for minimum
        energy ``u = p2 / 2``.
    residual : float
        Largest violation of the boundary conditions (and of ``H = 0`` for the free final time).
    success : bool
        Whether the boundary conditions hold to ``residual <= 1e-8`` (and ``solve_bvp``
        reported convergence).
    """

    kind: str
    method: str
    T: float
    t: np.ndarray
    x: np.ndarray
    p: np.ndarray
    u: np.ndarray
    switching: np.ndarray
    residual: float
    success: bool


def _costate_flow(p1: float, p2_0: float, t):
    """Adjoint of the double integrator, ``p1' = 0`` and ``p2' = -p1``, in closed form."""
    t = np.asarray(t, dtype=float)
    return np.column_stack([np.full_like(t, p1), p2_0 - p1 * t])


def indirect_double_integrator(kind: str, q0: float, v0: float, qf: float, u_max: float = 1.0,
                               T: float | None = None, method: str = "shooting",
                               samples: int = 201) -> IndirectSolution:
    """Example 4 solved by the indirect method: the maximum principle's boundary-value problem.

    The Hamiltonian is ``H = p1 v + p2 u - L`` (normal case, ``lambda = 1``), so the adjoint
    (3.8) is ``p1' = 0``, ``p2' = -p1``, and the maximisation (3.11) gives ``u = p2 / 2`` for
    ``L = u^2`` and ``u = u_max sign(p2)`` for ``L = 1``.  The terminal set is a point, so the
    transversality condition leaves ``p(T)`` free (Remark 2 (ii)); for the free final time of the
    minimum-time problem ``H = 0`` along the optimum.

    ``method="shooting"`` finds the initial costate (and, for minimum time, ``T``) with which the
    state equations, integrated by ``scipy.integrate.solve_ivp``, end at ``(qf, 0)``: a root of
    the terminal mismatch by ``scipy.optimize.root``.  ``method="bvp"`` hands the
    state-costate system to ``scipy.integrate.solve_bvp``: directly for minimum energy; for
    minimum time as two arcs of constant control (the structure the maximum principle gives,
    bang-bang with one switch) on a normalised time, with the switching instant and ``T`` as
    unknown parameters, continuity at the switch, ``p2 = 0`` there and ``H = 0`` at ``t = 0``.

    Parameters
    ----------
    kind : {"min_time", "min_energy"}
    q0, v0 : float
        Initial position (m) and velocity (m/s).
    qf : float
        Final position (m); the final velocity is 0.
    u_max : float, default 1.0
        Bound on ``|u|`` (minimum time).
    T : float, optional
        Final time (s), required for minimum energy and refused for minimum time.
    method : {"shooting", "bvp"}, default "shooting"
    samples : int, default 201
        Number of times at which the solution is returned.

    Returns
    -------
    IndirectSolution

    Raises
    ------
    ValueError
        For bad input, and when the start is already at the target for minimum time.
    """
    from scipy.integrate import solve_bvp, solve_ivp
    from scipy.optimize import root

    if kind not in ("min_time", "min_energy"):
        raise ValueError(f"kind must be 'min_time' or 'min_energy'; got {kind!r}")
    if method not in ("shooting", "bvp"):
        raise ValueError(f"method must be 'shooting' or 'bvp'; got {method!r}")
    _check(q0, v0, qf, (("u_max", u_max),))
    u_max = positive_number(u_max, "u_max")
    samples = positive_integer(samples, "samples")
    x0, xf = np.array([q0, v0], dtype=float), np.array([qf, 0.0])
    if kind == "min_energy":
        if T is None:
            raise ValueError("T must be given for the minimum-energy problem (a fixed final time)")
        T = positive_number(T, "T")
    else:
        if T is not None:
            raise ValueError("T is found by the minimum-time problem: do not give it")
        if np.allclose(x0, xf):
            raise ValueError("the start is already at rest at the target: the minimum time is 0")

    def control(p2):
        return p2 / 2 if kind == "min_energy" else u_max * np.sign(p2)

    def rhs(t, y):                       # y = (q, v, p1, p2)
        return np.array([y[1], control(y[3]), 0.0 * y[2], -y[2]])

    def arcs(p0, final):
        """Integrate from t = 0 with initial costate p0 to ``final``; for minimum time the
        control switches where p2 = p2(0) - p1 t crosses zero (integrated arc by arc, so that
        the integrator never steps across the switch)."""
        p1, p2_0 = p0
        if kind == "min_energy":
            return solve_ivp(rhs, (0.0, final), np.concatenate([x0, p0]), rtol=1e-12,
                             atol=1e-12).y[:, -1]
        breaks = [0.0]
        if kind == "min_time" and p1 != 0 and 0 < p2_0 / p1 < final:
            breaks.append(p2_0 / p1)
        breaks.append(final)
        y = np.concatenate([x0, p0])
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            middle = 0.5 * (a + b)
            u = control(p2_0 - p1 * middle)
            y = solve_ivp(lambda t, z, u=u: np.array([z[1], u, 0.0, -z[2]]), (a, b), y,
                          rtol=1e-12, atol=1e-12).y[:, -1]
        return y

    if kind == "min_energy":
        assert T is not None  # checked above
        horizon = float(T)
        guess = np.zeros(2)
        if method == "shooting":
            found = root(lambda p0: arcs(p0, horizon)[:2] - xf, guess, tol=1e-13)
            p1, p2_0 = found.x
            converged = True        # judged by the terminal residual below
        else:
            mesh = np.linspace(0.0, horizon, 11)
            start = np.zeros((4, mesh.size))
            start[0] = np.linspace(q0, qf, mesh.size)
            found = solve_bvp(rhs, lambda ya, yb: np.concatenate([ya[:2] - x0, yb[:2] - xf]),
                              mesh, start, tol=1e-10, max_nodes=10_000)
            p1, p2_0 = found.sol(0.0)[2:]
            converged = bool(found.success)
        final_time = horizon
        hamiltonian_residual = 0.0
    else:
        reference = min_time_double_integrator(q0, v0, qf, u_max)   # a guess only
        a = reference.u_first
        if method == "shooting":
            # unknowns (p1, p2(0), T): end at (qf, 0) with H(0) = p1 v0 + |p2(0)| u_max - 1 = 0
            def mismatch(z):
                p1_, p2_, final = z
                end = arcs((p1_, p2_), final)
                return np.array([*(end[:2] - xf), p1_ * v0 + abs(p2_) * u_max - 1.0])

            # multi-start from rough guesses (a switch a third or two thirds of the way, a
            # final time off by up to 50 %): the mismatch is only piecewise smooth in T
            best = None
            for share, stretch in itertools.product((0.5, 0.25, 0.75), (1.1, 0.8, 1.5)):
                final_guess = reference.T * stretch
                p2_guess = float(np.sign(a))
                guess = np.array([p2_guess / (share * final_guess), p2_guess, final_guess])
                found = root(mismatch, guess, tol=1e-13)
                error = float(np.max(np.abs(mismatch(found.x)))) if found.x[2] > 0 else np.inf
                if best is None or error < best[0]:
                    best = (error, found.x)
                if error <= 1e-10:
                    break
            assert best is not None
            p1, p2_0, final_time = (float(v) for v in best[1])
            converged = final_time > 0   # and the terminal residual below
        else:
            # two arcs on s in [0, 1]: y = (x, p) of arc 1 then of arc 2; parameters
            # (t_switch, T); dt = t_switch ds on arc 1 and (T - t_switch) ds on arc 2
            def two_arcs(s, y, params):
                t_s, final = params
                first = t_s * np.vstack([y[1], np.full_like(s, a), 0 * s, -y[2]])
                second = (final - t_s) * np.vstack([y[5], np.full_like(s, -a), 0 * s, -y[6]])
                return np.vstack([first, second])

            def conditions(ya, yb, params):
                return np.array([
                    ya[0] - q0, ya[1] - v0,                    # start
                    ya[4] - yb[0], ya[5] - yb[1],              # state continuous at the switch
                    ya[6] - yb[2], ya[7] - yb[3],              # costate continuous
                    yb[3],                                     # p2 = 0 at the switch
                    yb[4] - qf, yb[5],                         # at rest at the target
                    ya[2] * v0 + ya[3] * a - 1.0,              # H(0) = 0 (free final time)
                ])

            mesh = np.linspace(0.0, 1.0, 11)
            start = np.zeros((8, mesh.size))
            start[0], start[4] = q0, qf
            found = solve_bvp(two_arcs, conditions, mesh, start,
                              p=[max(reference.t_switch, 1e-3), reference.T * 1.05],
                              tol=1e-10, max_nodes=10_000)
            t_s, final_time = (float(v) for v in found.p)
            p1, p2_0 = found.sol(0.0)[2:4]
            converged = bool(found.success)
        hamiltonian_residual = abs(p1 * v0 + abs(p2_0) * u_max - 1.0)
    # the returned trajectory: costate in closed form from (p1, p2(0)), state integrated
    t = np.linspace(0.0, final_time, samples)
    p = _costate_flow(p1, p2_0, t)
    u = control(p[:, 1])
    x = np.empty((samples, 2))
    for k, tk in enumerate(t):
        x[k] = arcs((p1, p2_0), tk)[:2] if tk > 0 else x0
    residual = max(float(np.max(np.abs(x[-1] - xf))), float(hamiltonian_residual))
    return IndirectSolution(kind, method, float(final_time), t, x, p, u, p[:, 1].copy(),
                            residual, converged and residual <= 1e-8)


def min_time_value(q, v, qf: float = 0.0, u_max: float = 1.0):
    """The minimum time to rest at ``qf`` from position ``q`` and velocity ``v`` (Example 4).

    With ``e = q - qf``, the switching curve is ``e = -v |v| / (2 u_max)``; above it
    (``e + v |v| / (2 u_max) > 0``) the optimum brakes first and
    ``T = (v + 2 sqrt(u_max e + v^2 / 2)) / u_max``; below it
    ``T = (-v + 2 sqrt(-u_max e + v^2 / 2)) / u_max``.  This is the value function of the
    minimum-time problem, which solves the Hamilton-Jacobi equation (3.12)
    ``min_u (T_q v + T_v u) + 1 = 0`` wherever it is differentiable (everywhere but the
    switching curve).

    Parameters
    ----------
    q, v : float or array_like
        Position (m) and velocity (m/s), broadcast together.
    qf : float, default 0.0
        Target position (m).
    u_max : float, default 1.0
        Bound on ``|u|``.

    Returns
    -------
    numpy.ndarray
        The minimum time (s), of the broadcast shape.

    Raises
    ------
    ValueError
        If ``q`` or ``v`` holds a non-finite or non-real entry, ``qf`` is not a finite real number,
        ``u_max`` not a positive one, or ``q`` and ``v`` do not broadcast.
    """
    q = np.asarray(real_array(q, "q", ndim=None), dtype=float)
    v = np.asarray(real_array(v, "v", ndim=None), dtype=float)
    qf = real_number(qf, "qf")
    u_max = positive_number(u_max, "u_max")
    e = q - qf
    above = e + v * np.abs(v) / (2 * u_max) > 0
    brake = (v + 2 * np.sqrt(np.maximum(u_max * e + v**2 / 2, 0.0))) / u_max
    push = (-v + 2 * np.sqrt(np.maximum(-u_max * e + v**2 / 2, 0.0))) / u_max
    return np.where(above, brake, push)
