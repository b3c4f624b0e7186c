"""Direct methods for the optimal control test problem of Chapter 5.

The Bolza problem (5.7) on the unicycle (5.1)::

    minimise  int_0^T L(q, u) dt + W(q(T))   subject to  q' = f(q, u),  q(0) = q0,  u in U,

is put in Mayer form with the extra state ``z' = L(q, u)``, ``z(0) = 0`` (Section 5.3.1),
discretised on the grid ``t_k = k h``, ``h = T / N`` by Euler's method (5.9) or classical RK4,
and handed to an NLP solver through CasADi (IPOPT by default, see :mod:`thesislib.nlp`).
Three control parameterisations are offered:

``"piecewise_constant"``
    ``u(t) = u_k`` on ``[t_k, t_{k+1})`` (5.11).
``"polynomial"``
    ``u(t) = sum_i alpha_i (t / T)^i`` of degree ``M`` (5.13).  The thesis writes the monomials
    in ``t``; monomials in ``t / T`` span the same functions and keep the problem well scaled.
``"affine_feedback"``
    ``u(t) = K q(t_k) + F`` on ``[t_k, t_{k+1})`` (Section 5.3.3; not implemented in the
    thesis).

Each problem can be posed *simultaneously* (states and control parameters are all decision
variables, with the dynamics as equality constraints, as in (5.11)) or by *single shooting*
(only the control parameters; the states follow by recursion).  A :class:`DirectMethod` is
built once and solved for any number of initial states; :func:`solve_direct` is the one-call
entry point.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ._validate import (
    callable_or_none,
    check_law,
    nonnegative_integer,
    positive_integer,
    positive_number,
    real_array,
)
from .feedback import KAuxParameters, k_aux
from .models import KinematicModel, cost_interval, unicycle
from .nlp import NLPConstraints, NLPSolver, check_solver

__all__ = [
    "TEST_PROBLEM_Q0",
    "running_cost",
    "terminal_cost",
    "PARAMETERIZATIONS",
    "OCPResult",
    "DirectMethod",
    "solve_direct",
    "polynomial_controls",
    "fit_polynomial",
    "continuous_cost",
]

#: Initial state of the test problem of Section 5.3.1.
TEST_PROBLEM_Q0 = (0.0, 1.0, np.pi / 2)

PARAMETERIZATIONS = ("piecewise_constant", "polynomial", "affine_feedback")
_DEFAULT_FORMULATION = {
    "piecewise_constant": "simultaneous",  # option B of Section 5.3.1, as the thesis did
    "polynomial": "single_shooting",  # (5.13) optimises over alpha only
    "affine_feedback": "single_shooting",
}


def running_cost(q, u=None, ops=np):
    """Running cost L(q) = x^2 + y^2 + theta^2 (5.5)/(6.8).

    Parameters
    ----------
    q : array_like or casadi expression, shape (3,)
        Pose of the unicycle.
    u : ignored
        The control (the thesis' cost does not weigh it); accepted so that the function fits
        the ``L(q, u)`` signature of :class:`~thesislib.mpc.SampledDataMPC`.
    ops : module, default numpy
        ``numpy`` or ``casadi``: the module whose arithmetic evaluates the cost.

    Returns
    -------
    float or casadi expression

    Raises
    ------
    ValueError
        If ``q`` is numeric with fewer than 3 rows, or holds NaN or infinity.
    """
    _numeric_pose(q, ops)
    return q[0] ** 2 + q[1] ** 2 + q[2] ** 2


def _numeric_pose(q, ops) -> None:
    """Refuse a NumPy pose of a wrong shape or with NaN or infinity (CasADi symbols pass)."""
    if ops is ca or isinstance(q, ca.SX | ca.MX | ca.DM):
        return
    try:
        array = np.asarray(q)
    except Exception:  # noqa: BLE001 - ragged, or a list of CasADi expressions
        return
    if array.dtype.kind not in "iuf":
        return                      # CasADi entries in a list: evaluated symbolically
    if array.ndim not in (1, 2) or array.shape[0] < 3:
        raise ValueError(f"q must be a pose of shape (3,) or (3, K); got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"q must be finite (no NaN or infinity); got {array.tolist()}")


def terminal_cost(q, ops=np, smoothing: float = 0.0, corner: float = 0.0):
    """Terminal cost ``W(q) = (r^3 + |theta|^3) / 3 + r theta^2``, ``r = ||(x, y)||`` (5.6)/(6.9).

    As printed, ``r theta^2`` has the gradient ``theta^2 (x, y) / r`` in the position, with
    no limit at ``r = 0`` when ``theta != 0``: W is not differentiable there (condition SC3
    fails, see :mod:`thesislib.stability`); with ``corner > 0`` it is continuously
    differentiable everywhere.

    Parameters
    ----------
    q : array_like or casadi expression, shape (3,)
        Pose of the unicycle.
    ops : module, default numpy
        ``numpy`` or ``casadi``.
    smoothing : float, default 0.0
        If positive, ``r`` is replaced by ``sqrt(x^2 + y^2 + smoothing)``, which keeps the
        Hessian bounded at ``r = 0`` inside a gradient-based optimiser.
    corner : float, default 0.0
        If ``eta > 0``, the factor ``r`` of ``r theta^2`` is replaced by
        ``rho(r) = sqrt(r^2 + eta^2) - eta``, which equals ``r - eta + O(eta^2 / r)`` away from
        the origin and ``r^2 / (2 eta)`` near it.

    Returns
    -------
    float or casadi expression

    Raises
    ------
    ValueError
        If ``smoothing`` or ``corner`` is negative or not finite, or a numeric ``q`` has
        fewer than 3 rows or holds NaN or infinity.
    """
    if not (np.isfinite(corner) and corner >= 0):
        raise ValueError(f"corner must be a non-negative number; got {corner}")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ValueError(f"smoothing must be a non-negative number; got {smoothing}")
    _numeric_pose(q, ops)
    absolute = ca.fabs if ops is ca else np.abs
    r = ops.sqrt(q[0] ** 2 + q[1] ** 2 + smoothing)
    rho = r if corner == 0 else ops.sqrt(r**2 + corner**2) - corner
    return (r**3 + absolute(q[2]) ** 3) / 3 + rho * q[2] ** 2


@dataclass(frozen=True)
class OCPResult:
    """Solution of a direct method, the result of :meth:`DirectMethod.solve`.

    Attributes
    ----------
    parameterization : str
        ``"piecewise_constant"``, ``"polynomial"`` or ``"affine_feedback"``.
    formulation : str
        ``"simultaneous"`` or ``"single_shooting"``.
    integrator : str
        ``"euler"`` or ``"rk4"``.
    t : numpy.ndarray, shape (N + 1,)
        Grid times (s).
    q : numpy.ndarray, shape (N + 1, n)
        States at the grid times.
    u : numpy.ndarray, shape (N, m)
        Control applied on each grid interval.
    cost : float
        ``z_N + W(q_N)`` of the discretised problem; NaN if the solver returned no finite point.
    guess_cost : float
        The same cost for the initial guess the solver started from.
    status : str
        The solver's return status.
    success : bool
        Whether the solver reports a solution and the point is finite.
    iterations : int
        Solver iterations.
    solve_time : float
        Wall time of the solver call (s).
    defect : float
        Largest violation of the discrete dynamics when the returned controls are replayed
        from ``q0`` through the same integrator.
    parameters : numpy.ndarray
        The optimised control parameters (``u_k``, ``alpha`` or ``(K, F)``), flattened.
    solver : str
        The NLP solver that produced it.
    """

    parameterization: str
    formulation: str
    integrator: str
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    cost: float
    guess_cost: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    defect: float
    parameters: np.ndarray = field(repr=False)
    solver: str = "ipopt"

    @property
    def final_distance(self) -> float:
        """Distance of the final position to the origin (m)."""
        return float(np.hypot(*self.q[-1, :2]))


def polynomial_controls(coefficients, t, horizon: float) -> np.ndarray:
    """Evaluate the polynomial controls ``u(t) = sum_i alpha_i (t / horizon)^i`` (5.13).

    Parameters
    ----------
    coefficients : array_like, shape (m, M + 1)
        ``alpha_i`` of each control, lowest degree first.
    t : array_like, shape (K,)
        Times (s).
    horizon : float
        The scale of the monomials (``T``, or 1 for the raw basis of (5.13)).

    Returns
    -------
    numpy.ndarray, shape (K, m)
    """
    coefficients = np.atleast_2d(np.asarray(coefficients, dtype=float))
    s = np.asarray(t, dtype=float) / horizon
    powers = s[:, None] ** np.arange(coefficients.shape[1])[None, :]
    return powers @ coefficients.T


def fit_polynomial(t, u, degree: int, horizon: float) -> np.ndarray:
    """Least-squares coefficients of :func:`polynomial_controls` fitting sampled controls.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times (s).
    u : array_like, shape (K, m)
        Controls at those times.
    degree : int
        Polynomial degree ``M``.
    horizon : float
        Scale of the monomials.

    Returns
    -------
    numpy.ndarray, shape (m, degree + 1)
    """
    s = np.asarray(t, dtype=float) / horizon
    u = np.asarray(u, dtype=float).reshape(len(s), -1)
    basis = s[:, None] ** np.arange(degree + 1)[None, :]
    coefficients, *_ = np.linalg.lstsq(basis, u, rcond=None)
    return coefficients.T


class DirectMethod:
    """A direct transcription of the test problem (5.7), built once in CasADi.

    Parameters
    ----------
    parameterization : {"piecewise_constant", "polynomial", "affine_feedback"}
    T : float
        Horizon (s); the thesis takes 20.
    N : int
        Number of grid intervals; the thesis takes 100 (h = 0.2).
    integrator : {"euler", "rk4"}
    formulation : {"simultaneous", "single_shooting"}, optional
        Defaults to simultaneous for piecewise-constant controls (5.11) and single shooting
        for the other two, as in the thesis.
    degree : int
        Polynomial degree ``M`` (3 in the thesis).
    u_min, u_max : sequence of float
        Control bounds, enforced at every grid interval.
    model : KinematicModel
        The plant (default: the unicycle (5.1)).
    running_cost : callable, default :func:`running_cost`
        ``running_cost(q, u, ops)``, the L of the Bolza problem; the default is the thesis' L
        (5.5), stated for a pose ``(x, y, theta)``.
    terminal_cost : callable, optional
        ``terminal_cost(q, ops)``, the W of the Bolza problem; default the thesis' W (5.6),
        :func:`terminal_cost` with ``smoothing``.  With the thesis' L and W the model must
        have the unicycle's pose ``(x, y, theta)`` (theta its only angle) and two controls
        (the unicycle, the plants of :func:`~thesislib.models.mismatched_unicycle`, the car
        with a curvature input); another model needs its own costs.
    kaux_parameters : KAuxParameters
        The k_aux that produces the initial guess (5.10)/(5.12) on such a pose model; on other
        models the guess is the control closest to zero within the bounds.
    solver : {"ipopt", "fatrop", "sqp"}, default "ipopt"
        The NLP solver (:mod:`thesislib.nlp`); FATROP needs piecewise-constant controls posed
        simultaneously (the stage structure).  The real-time iteration ``"rti"`` is for MPC
        loops and refused here.
    solver_options : dict, optional
        Extra options of the solver itself (``{"max_iter": 500}`` for IPOPT, ...).
    smoothing : float
        See :func:`terminal_cost` (used by the default W only).
    polynomial_basis : {"scaled", "raw"}
        Monomials in ``t / T`` (default) or in ``t`` as printed in (5.13).

    Raises
    ------
    ValueError
        On an unknown option, a malformed number or bound, ``solver="rti"``, the thesis' L or W
        on a model without the unicycle's pose and two controls, or a cost that does not fit
        the model (it indexes a state or control the model lacks, or does not return one
        number).
    TypeError
        For a cost that is not called as ``running_cost(q, u, ops)`` or
        ``terminal_cost(q, ops)`` (the library's ``ops`` convention).

    Examples
    --------
    The test problem with the thesis' costs, and a cost of one's own on the same grid:

    >>> method = DirectMethod("piecewise_constant", T=4.0, N=20, integrator="rk4")
    >>> bool(method.solve(TEST_PROBLEM_Q0).success)
    True
    >>> def effort(q, u, ops):
    ...     return q[0] ** 2 + q[1] ** 2 + 0.1 * (u[0] ** 2 + u[1] ** 2)
    >>> own = DirectMethod("piecewise_constant", T=4.0, N=20, integrator="rk4",
    ...                    running_cost=effort, terminal_cost=lambda q, ops: 10 * q[1] ** 2)
    >>> bool(own.solve(TEST_PROBLEM_Q0).success)
    True
    """

    def __init__(self, parameterization: str = "piecewise_constant", T: float = 20.0,
                 N: int = 100, integrator: str = "euler", formulation: str | None = None,
                 degree: int = 3, u_min=(-1.0, -1.0), u_max=(1.0, 1.0),
                 model: KinematicModel = unicycle, running_cost: Callable = running_cost,
                 terminal_cost: Callable | None = None,
                 kaux_parameters: KAuxParameters = KAuxParameters(),
                 solver: str = "ipopt", solver_options: dict | None = None,
                 smoothing: float = 1e-10,
                 polynomial_basis: str = "scaled"):
        if parameterization not in PARAMETERIZATIONS:
            raise ValueError(
                f"parameterization must be one of {PARAMETERIZATIONS}; got {parameterization!r}")
        formulation = formulation or _DEFAULT_FORMULATION[parameterization]
        if formulation not in ("simultaneous", "single_shooting"):
            raise ValueError(
                f"formulation must be 'simultaneous' or 'single_shooting'; got {formulation!r}")
        if integrator not in ("euler", "rk4"):
            raise ValueError(f"integrator must be 'euler' or 'rk4'; got {integrator!r}")
        T = positive_number(T, "T")
        N = positive_integer(N, "N")
        degree = nonnegative_integer(degree, "degree")
        if not isinstance(model, KinematicModel):
            raise ValueError(f"model must be a KinematicModel; got {model!r}")
        if not (np.isfinite(smoothing) and smoothing >= 0):
            raise ValueError(f"smoothing must be a non-negative number; got {smoothing!r}")
        self.running_cost, self.terminal_cost = _costs(model, running_cost, terminal_cost,
                                                       smoothing)
        self.u_min = real_array(u_min, "u_min", finite=False)
        self.u_max = real_array(u_max, "u_max", finite=False)
        if self.u_min.shape != (model.m,) or self.u_max.shape != (model.m,):
            raise ValueError(f"u_min and u_max must have {model.m} entries each")
        if np.any(self.u_min > self.u_max):
            raise ValueError(f"u_min {self.u_min} must not exceed u_max {self.u_max}")
        if polynomial_basis not in ("scaled", "raw"):
            raise ValueError(f"polynomial_basis must be 'scaled' or 'raw'; got {polynomial_basis!r}")
        # Monomials in t / T ("scaled") or in t itself as printed in (5.13) ("raw").
        self.polynomial_scale = float(T) if polynomial_basis == "scaled" else 1.0
        self.parameterization, self.formulation, self.integrator = (
            parameterization, formulation, integrator)
        self.T, self.N, self.h, self.degree = float(T), int(N), float(T) / int(N), int(degree)
        self.model, self.kaux_parameters = model, kaux_parameters
        self.smoothing = smoothing
        self.t = self.h * np.arange(self.N + 1)
        self._step = self._build_step()
        self.solver = check_solver(solver)
        if self.solver == "rti":
            raise ValueError("solver='rti' takes real-time iterations inside an MPC loop; solve "
                             "a direct method with 'ipopt', 'fatrop' or 'sqp'")
        if solver_options is not None and not isinstance(solver_options, dict):
            raise ValueError(f"solver_options must be a dict; got {solver_options!r}")
        self._build_nlp(self.solver, dict(solver_options or {}))

    # ------------------------------------------------------------------------------------
    # Building
    # ------------------------------------------------------------------------------------
    def _build_step(self) -> ca.Function:
        """One grid step of the augmented (Mayer) dynamics [q; z]' = [f(q, u); L(q, u)]: an
        Euler step, or the library's one RK4 interval (:func:`~thesislib.models.cost_interval`)."""
        n, m, h = self.model.n, self.model.m, self.h
        x = ca.SX.sym("x", n + 1)
        u = ca.SX.sym("u", m)
        q = x[:n]
        if self.integrator == "euler":
            x_next = x + h * ca.vertcat(self.model.f_casadi(q, u), self.running_cost(q, u, ca))
        else:
            q_next, cost = cost_interval(self.model, self.running_cost, h)(q, u)
            x_next = ca.vertcat(q_next, x[n] + cost)
        return ca.Function("step", [x, u], [x_next])

    def _n_parameters(self) -> int:
        m, n = self.model.m, self.model.n
        return {"piecewise_constant": m * self.N, "polynomial": m * (self.degree + 1),
                "affine_feedback": m * (n + 1)}[self.parameterization]

    def _control(self, P, k: int, q):
        """Control on interval k from the parameters P (CasADi) and the state q at t_k."""
        m, n = self.model.m, self.model.n
        if self.parameterization == "piecewise_constant":
            return P[k * m:(k + 1) * m]
        if self.parameterization == "polynomial":
            alpha = ca.reshape(P, m, self.degree + 1)
            s = self.t[k] / self.polynomial_scale
            return ca.mtimes(alpha, ca.DM(s ** np.arange(self.degree + 1)))
        K = ca.reshape(P[: m * n], m, n)
        return ca.mtimes(K, q) + P[m * n:]

    def _build_nlp(self, solver: str, solver_options: dict) -> None:
        n, m, N = self.model.n, self.model.m, self.N
        q0 = ca.SX.sym("q0", n)
        simultaneous = self.formulation == "simultaneous"
        stagewise = simultaneous and self.parameterization == "piecewise_constant"
        if solver == "fatrop" and not stagewise:
            raise ValueError("solver='fatrop' needs the stage structure of piecewise-constant "
                             "controls posed simultaneously; use 'ipopt' or 'sqp' for "
                             f"{self.parameterization} controls by {self.formulation}")
        if stagewise:
            # x_0, u_0, x_1, u_1, ..., x_N: the layout FATROP's structure detection needs.
            X_columns = [ca.SX.sym(f"x{k}", n + 1) for k in range(N + 1)]
            U_columns = [ca.SX.sym(f"u{k}", m) for k in range(N)]
            X, P = ca.horzcat(*X_columns), ca.vertcat(*U_columns)
            w = ca.vertcat(*[v for k in range(N + 1)
                             for v in ([X_columns[k], U_columns[k]] if k < N else [X_columns[k]])])
            stage = (n + 1) + m
            state_rows = [np.arange(k * stage, k * stage + n + 1) for k in range(N + 1)]
            control_rows = [np.arange(k * stage + n + 1, (k + 1) * stage) for k in range(N)]
            # Where each entry of the logical vector (vec(X), P) sits in w.
            self._logical = np.concatenate(state_rows + control_rows)
        else:
            P = ca.SX.sym("P", self._n_parameters())
            X = ca.SX.sym("X", n + 1, N + 1)  # decision variables only when simultaneous
            w = ca.vertcat(ca.vec(X), P) if simultaneous else P
            self._logical = np.arange(w.shape[0])
        constraints = NLPConstraints()
        state = X[:, 0] if simultaneous else ca.vertcat(q0, 0)
        controls = []
        for k in range(N):
            u_k = self._control(P, k, state[:n])
            controls.append(u_k)
            x_next = self._step(state, u_k)
            if simultaneous:
                # The gap-closing constraint of stage k first, then the stage's own.
                constraints.equal(X[:, k + 1] - x_next)
                if k == 0:
                    constraints.equal(X[:, 0] - ca.vertcat(q0, 0))
            if self.parameterization != "piecewise_constant":   # bounds at the grid points
                constraints.between(u_k, self.u_min, self.u_max)
            state = X[:, k + 1] if simultaneous else x_next
        objective = state[n] + self.terminal_cost(state[:n], ca)
        self._trajectory = ca.Function("trajectory", [w, q0], [
            X if simultaneous else self._replay_symbolic(P, q0), ca.horzcat(*controls)])
        self._replay_parameters = ca.Function("replay", [P, q0], [self._replay_symbolic(P, q0)])
        lbx = -np.inf * np.ones(w.shape[0])
        ubx = np.inf * np.ones(w.shape[0])
        if self.parameterization == "piecewise_constant":
            parameter_rows = self._logical[-self._n_parameters():]
            lbx[parameter_rows] = np.tile(self.u_min, N)
            ubx[parameter_rows] = np.tile(self.u_max, N)
        self._solver = NLPSolver({"x": w, "p": q0, "f": objective, "g": constraints.g},
                                 constraints, lbx, ubx, solver=solver, tolerance=1e-10,
                                 max_iter=3000, options=solver_options, name="direct")
        self._lbx, self._ubx = lbx, ubx
        self._lbg, self._ubg = constraints.lbg, constraints.ubg
        self._nlp_size = (int(w.shape[0]), len(constraints))
        # The raw NLP functions, for other solvers (see benchmarks/bench_direct_methods.py).
        self.nlp_functions = {
            "f": ca.Function("f", [w, q0], [objective]),
            "grad_f": ca.Function("grad_f", [w, q0], [ca.gradient(objective, w)]),
            "g": ca.Function("g", [w, q0], [constraints.g]),
            "jac_g": ca.Function("jac_g", [w, q0], [ca.jacobian(constraints.g, w)]),
        }

    def _replay_symbolic(self, P, q0):
        state = ca.vertcat(q0, 0)
        columns = [state]
        for k in range(self.N):
            state = self._step(state, self._control(P, k, state[: self.model.n]))
            columns.append(state)
        return ca.horzcat(*columns)

    @property
    def size(self) -> tuple[int, int]:
        """(number of decision variables, number of constraints) of the NLP."""
        return self._nlp_size

    @property
    def bounds(self):
        """(lbx, ubx, lbg, ubg) of the NLP."""
        return self._lbx, self._ubx, self._lbg, self._ubg

    # ------------------------------------------------------------------------------------
    # Initial guess, replay and solve
    # ------------------------------------------------------------------------------------
    def replay(self, q0, controls) -> np.ndarray:
        """Replay a control sequence through this transcription's integrator.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state.
        controls : array_like, shape (N, m)
            One control per grid interval.

        Returns
        -------
        numpy.ndarray, shape (N + 1, n + 1)
            The states at the grid times, the running cost ``z`` in the last column.
        """
        states = np.empty((self.N + 1, self.model.n + 1))
        states[0] = np.r_[q0, 0.0]
        for k in range(self.N):
            states[k + 1] = np.asarray(self._step(states[k], controls[k])).ravel()
        return states

    def kaux_guess(self, q0):
        """The initial guess of the thesis: k_aux applied at the grid points (5.10)/(5.12) (on a
        model without the unicycle's pose: the control closest to zero within the bounds).

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state.

        Returns
        -------
        controls : numpy.ndarray, shape (N, m)
        states : numpy.ndarray, shape (N + 1, n)
        """
        states = np.empty((self.N + 1, self.model.n + 1))
        states[0] = np.r_[q0, 0.0]
        controls = np.empty((self.N, self.model.m))
        pose = _is_pose_model(self.model)
        for k in range(self.N):
            u = (k_aux(states[k, :3], self.kaux_parameters) if pose
                 else np.zeros(self.model.m))
            controls[k] = np.clip(u, self.u_min, self.u_max)
            states[k + 1] = np.asarray(self._step(states[k], controls[k])).ravel()
        return controls, states

    def guess_parameters(self, q0) -> np.ndarray:
        """Control parameters fitted to the k_aux guess, as the thesis initialises them.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state.

        Returns
        -------
        numpy.ndarray
            The parameters (``u_k``, ``alpha`` or ``(K, F)``), flattened.
        """
        controls, states = self.kaux_guess(q0)
        if self.parameterization == "piecewise_constant":
            return controls.ravel()
        if self.parameterization == "polynomial":
            # Least-squares fit of the k_aux controls (step 1(b) of the algorithm of (5.13)).
            return fit_polynomial(self.t[:-1], controls, self.degree,
                                  self.polynomial_scale).ravel(order="F")
        n = self.model.n
        regressors = np.column_stack([states[:-1, :n], np.ones(self.N)])
        coefficients, *_ = np.linalg.lstsq(regressors, controls, rcond=None)
        K, F = coefficients[:n].T, coefficients[n]
        return np.r_[K.ravel(order="F"), F]

    def _decision_vector(self, q0, parameters) -> np.ndarray:
        if self.formulation == "single_shooting":
            return parameters
        # Replaying the parameters gives a dynamically consistent state guess; vec(X) stacks
        # the states of the grid one after the other, and _logical places it in w.
        states = self._states_from_parameters(q0, parameters)
        w = np.empty(self._logical.size)
        w[self._logical] = np.r_[states.ravel(), parameters]
        return w

    def _states_from_parameters(self, q0, parameters) -> np.ndarray:
        return np.asarray(self._replay_parameters(parameters, q0)).T

    def controls(self, q0, parameters) -> np.ndarray:
        """The grid controls that control parameters produce from ``q0``.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state (the affine feedback needs it).
        parameters : array_like
            Control parameters, flattened.

        Returns
        -------
        numpy.ndarray, shape (N, m)

        Raises
        ------
        ValueError
            If ``q0`` does not have ``n`` finite entries.
        """
        q0 = _initial_state(q0, self.model.n)
        parameters = np.asarray(parameters, dtype=float).ravel()
        _, U = self._trajectory(self._decision_vector(q0, parameters), q0)
        return np.asarray(U).T

    def objective(self, q0, parameters) -> float:
        """Cost ``z_N + W(q_N)`` of control parameters under this transcription.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state.
        parameters : array_like
            Control parameters, flattened.

        Returns
        -------
        float

        Raises
        ------
        ValueError
            If ``q0`` does not have ``n`` finite entries.
        """
        q0 = _initial_state(q0, self.model.n)
        states = self._states_from_parameters(q0, np.asarray(parameters, dtype=float))
        return float(states[-1, -1] + self.terminal_cost(states[-1, : self.model.n], np))

    def solve(self, q0, initial_parameters=None) -> OCPResult:
        """Solve from ``q0``.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial state; angles are wrapped to ``(-pi, pi]``.
        initial_parameters : array_like, optional
            Initial guess of the control parameters; default the k_aux guess of the thesis.

        Returns
        -------
        OCPResult
            ``cost`` is NaN when the solver did not return a finite point (``success`` is then
            False).

        Raises
        ------
        ValueError
            If ``q0`` does not have ``n`` finite entries, or ``initial_parameters`` is not finite
            or has the wrong number of entries.
        """
        q0 = _initial_state(q0, self.model.n, self.model)
        parameters0 = (self.guess_parameters(q0) if initial_parameters is None
                       else real_array(initial_parameters, "initial_parameters").ravel())
        if parameters0.shape != (self._n_parameters(),):
            raise ValueError(f"initial_parameters must have {self._n_parameters()} entries")
        w0 = self._decision_vector(q0, parameters0)
        guess_cost = self.objective(q0, parameters0)
        solution = self._solver(w0, q0)
        w = solution.x
        X, U = (np.asarray(a) for a in self._trajectory(w, q0))
        parameters = w[self._logical[-self._n_parameters():]]
        controls = U.T
        replayed = self.replay(q0, controls)
        defect = float(np.max(np.abs(replayed - X.T)))
        finite = bool(np.all(np.isfinite(w)) and np.isfinite(solution.f))
        return OCPResult(
            parameterization=self.parameterization, formulation=self.formulation,
            integrator=self.integrator, t=self.t.copy(), q=X.T[:, : self.model.n],
            u=controls, cost=solution.f if finite else math.nan, guess_cost=guess_cost,
            status=solution.status, success=solution.success and finite,
            iterations=solution.iterations, solve_time=solution.solve_time, defect=defect,
            parameters=parameters, solver=self.solver,
        )


def continuous_cost(q0, t, controls, substeps: int = 50, model: KinematicModel = unicycle,
                    running_cost: Callable = running_cost,
                    terminal_cost: Callable | None = None):
    """Cost of piecewise-constant controls on the *continuous* problem (5.7).

    The controls are held on the intervals of the grid ``t`` and the plant is integrated with
    ``substeps`` RK4 steps per interval (:func:`~thesislib.models.cost_interval`, the library's
    one interval of ``[f; L]``), so results on different grids and integrators can be compared
    on the same footing.

    Parameters
    ----------
    q0 : array_like, shape (n,)
        Initial state.
    t : array_like, shape (N + 1,)
        Grid times (s), increasing.
    controls : array_like, shape (N, m)
        The control on each interval.
    substeps : int, default 50
        RK4 steps per interval.
    model : KinematicModel, default unicycle
        The plant.
    running_cost : callable, default :func:`running_cost`
        ``running_cost(q, u, ops)``, L; default the thesis' (5.5).
    terminal_cost : callable, optional
        ``terminal_cost(q, ops)``, W; default the thesis' (5.6), :func:`terminal_cost`.

    Returns
    -------
    float
        ``integral of L dt + W(q(T))``; not finite if the integration diverges.

    Raises
    ------
    ValueError
        If ``t`` is not increasing, ``controls`` does not have one row per interval, or a cost
        does not fit the model (see :class:`DirectMethod`).
    TypeError
        For a cost that does not follow the ``ops`` convention.
    """
    if not isinstance(model, KinematicModel):
        raise ValueError(f"model must be a KinematicModel; got {model!r}")
    q0 = _initial_state(q0, model.n)
    t = real_array(t, "t")
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be an increasing 1-D grid of at least two times")
    controls = real_array(controls, "controls", shape=(t.size - 1, model.m))
    substeps = positive_integer(substeps, "substeps")
    L, W = _costs(model, running_cost, terminal_cost, 0.0)
    total, q = 0.0, q0.copy()
    for k, u in enumerate(controls):
        q_next, cost = _interval(model, L, float(t[k + 1] - t[k]), substeps)(q, u)
        q, total = np.asarray(q_next, dtype=float).ravel(), total + float(cost)
    return float(total + W(q, np))


@functools.lru_cache(maxsize=64)
def _interval(model: KinematicModel, running_cost: Callable, h: float,
              substeps: int) -> ca.Function:
    """:func:`~thesislib.models.cost_interval`, built once per model, cost, length and steps."""
    return cost_interval(model, running_cost, h, substeps)


def _is_pose_model(model: KinematicModel) -> bool:
    """Whether ``model`` has the unicycle's pose ``(x, y, theta)``, theta its only angle, and two
    controls: the states and controls the thesis' L, W and k_aux are stated for."""
    return model.n == 3 and model.m == 2 and tuple(model.angles) == (2,)


def _thesis_terminal_cost(smoothing: float) -> Callable:
    """The thesis' W (5.6) with ``smoothing``, in the ``terminal_cost(q, ops)`` convention."""
    if smoothing == 0.0:
        return _plain_terminal_cost
    return functools.partial(_smoothed_terminal_cost, smoothing=smoothing)


def _plain_terminal_cost(q, ops=np):
    return terminal_cost(q, ops)


def _smoothed_terminal_cost(q, ops=np, smoothing: float = 0.0):
    return terminal_cost(q, ops, smoothing)


def _costs(model: KinematicModel, running, terminal, smoothing: float) -> tuple:
    """The running and terminal cost of a problem on ``model``, checked on CasADi symbols:
    ``(running, terminal)``, the thesis' L and W (with ``smoothing``) where None or the
    module's own are given."""
    callable_or_none(running, "running_cost")
    callable_or_none(terminal, "terminal_cost")
    running = running_cost if running is None else running
    thesis = running is running_cost or terminal is None or terminal is terminal_cost
    if thesis and not _is_pose_model(model):
        # L (5.5), W (5.6) and the k_aux guess are functions of a pose (x, y, theta): on
        # another model they would be optimised as a cost that means nothing for it
        raise ValueError(
            f"the thesis' running and terminal costs (5.5)-(5.6) are stated for the unicycle's "
            f"pose (x, y, theta), theta its only angle, and two controls; {model.name} has "
            f"n={model.n}, m={model.m}, angles={tuple(model.angles)}: give running_cost(q, u, "
            f"ops) and terminal_cost(q, ops) for it")
    if terminal is None or terminal is terminal_cost:
        terminal = _thesis_terminal_cost(smoothing)
    q, u = ca.SX.sym("q", model.n), ca.SX.sym("u", model.m)
    for law, name, signature, arguments in (
            (running, "running_cost", "running_cost(q, u, ops)", (q, u, ca)),
            (terminal, "terminal_cost", "terminal_cost(q, ops)", (q, ca))):
        try:
            check_law(law, name, signature, arguments, 1, scalar=True)
        except (IndexError, RuntimeError) as error:
            raise ValueError(f"{name} does not fit the model {model.name} ({model.n} states, "
                             f"{model.m} controls): called on its symbols as {signature} it "
                             f"raised {type(error).__name__}: {error}") from None
    return running, terminal


def _initial_state(q0, n: int, model: KinematicModel | None = None) -> np.ndarray:
    q0 = real_array(q0, "q0", shape=(n,))
    return q0 if model is None else model.wrap(q0)


@functools.lru_cache(maxsize=32)
def _cached_method(parameterization, T, N, integrator, formulation, degree, u_min, u_max,
                   solver):
    return DirectMethod(parameterization, T, N, integrator, formulation, degree, u_min, u_max,
                        solver=solver)


def solve_direct(parameterization: str, q0=TEST_PROBLEM_Q0, T: float = 20.0, N: int = 100,
                 integrator: str = "euler", formulation: str | None = None, degree: int = 3,
                 u_min=(-1.0, -1.0), u_max=(1.0, 1.0), initial_parameters=None,
                 solver: str = "ipopt") -> OCPResult:
    """Solve the test problem (5.7) by a direct method; see :class:`DirectMethod`.

    The transcription is built once per distinct set of options and cached, so repeated calls
    only solve.

    Parameters
    ----------
    parameterization : {"piecewise_constant", "polynomial", "affine_feedback"}
        The control parameterisation of Section 5.2.
    q0 : array_like, shape (3,), default (0, 1, pi/2)
        Initial pose of the test problem.
    T : float, default 20.0
        Horizon (s).
    N : int, default 100
        Number of grid intervals.
    integrator : {"euler", "rk4"}
        Discretisation of the dynamics.
    formulation : {"simultaneous", "single_shooting"}, optional
        Defaults as in :class:`DirectMethod`.
    degree : int, default 3
        Polynomial degree ``M`` of (5.13).
    u_min, u_max : sequence of float, default (-1, -1) and (1, 1)
        Control bounds.
    initial_parameters : array_like, optional
        Initial guess of the control parameters; by default the k_aux guess of the thesis.
    solver : {"ipopt", "fatrop", "sqp"}, default "ipopt"
        The NLP solver, see :class:`DirectMethod`.

    Returns
    -------
    OCPResult

    Raises
    ------
    ValueError
        On an unknown option or a malformed argument.

    Examples
    --------
    The test problem of Section 5.3.1 with piecewise-constant controls on the thesis' grid:

    >>> result = solve_direct("piecewise_constant")
    >>> bool(result.success), result.final_distance < 0.05
    (True, True)
    """
    q0 = _initial_state(q0, unicycle.n, unicycle)
    if parameterization not in PARAMETERIZATIONS:
        raise ValueError(
            f"parameterization must be one of {PARAMETERIZATIONS}; got {parameterization!r}")
    method = _cached_method(parameterization, positive_number(T, "T"), positive_integer(N, "N"),
                            integrator, formulation, nonnegative_integer(degree, "degree"),
                            tuple(real_array(u_min, "u_min", finite=False).ravel().tolist()),
                            tuple(real_array(u_max, "u_max", finite=False).ravel().tolist()),
                            check_solver(solver))
    return method.solve(q0, initial_parameters)
