"""The open-loop problem (4.2) of the sampled-data MPC for any kinematic model, built once.

:class:`SampledDataMPC` transcribes the problem by multiple shooting on the sampling grid,
laid out stage by stage and built once in CasADi: free piecewise-constant controls on
``[t, t + Tc]``, a tail law on ``[t + Tc, t + Tp]``, running cost L, terminal cost W,
terminal set S and state constraints, control bounds; solved by FATROP (default), IPOPT or an
SQP method (:mod:`thesislib.nlp`).  :class:`Plan` is what a solve returns and
:class:`Optimizer` the protocol every optimiser of the closed loop (:func:`~thesislib.mpc.run_mpc`)
follows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .._validate import (
    callable_or_none,
    check_law,
    law_output,
    nonnegative_integer,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
    steps_of,
)
from ..models import KinematicModel, cost_interval
from ..nlp import NLPConstraints, NLPSolver, _BoundBuffer, can_compile, check_solver
from .costs import TerminalSet

__all__ = [
    "DEFAULT_TOLERANCES",
    "FATROP_CONSTRAINT_TOLERANCE",
    "horizon_steps",
    "Plan",
    "Optimizer",
    "SampledDataMPC",
]


#: Convergence tolerance of each solver in :class:`SampledDataMPC`: every solver then finds the
#: optimum of an MPC step of Chapter 6 to within 1e-4 of its cost (``tests/test_nlp.py``).
#: FATROP's is its scaled optimality error; it also meets the constraints to
#: ``FATROP_CONSTRAINT_TOLERANCE``.
DEFAULT_TOLERANCES = {"ipopt": 1e-8, "fatrop": 1e-4, "sqp": 1e-5, "rti": 1e-5}

#: FATROP's ``constr_viol_tol`` in :class:`SampledDataMPC` (its own default is 1e-4): a plan's
#: dynamics and constraints hold to 1e-5, the primal tolerance of the SQP methods.
FATROP_CONSTRAINT_TOLERANCE = 1e-5


def horizon_steps(delta: float, Tc: float, Tp: float) -> tuple[int, int]:
    """``(Nc, Np)`` with ``Tc = Nc delta`` and ``Tp = Np delta``; checks ``delta <= Tc <= Tp``.

    Parameters
    ----------
    delta, Tc, Tp : float
        Sampling time, control horizon and prediction horizon (s).

    Returns
    -------
    (int, int)
        The numbers of sampling intervals in the two horizons.

    Raises
    ------
    ValueError
        If a horizon is not a positive multiple of ``delta`` or ``Tc > Tp``.
    """
    delta = positive_number(delta, "delta")
    Tc, Tp = positive_number(Tc, "Tc"), positive_number(Tp, "Tp")
    if Tc > Tp + 1e-12:
        raise ValueError(f"Tc={Tc} must not exceed Tp={Tp}")
    Np = steps_of(Tp, delta, "Tp", "delta")
    return steps_of(Tc, delta, "Tc", "delta"), Np


@dataclass(frozen=True)
class Plan:
    """An open-loop plan from one sampling instant.

    Attributes
    ----------
    u : (Np, m) array
        The predicted controls of every sampling interval of the prediction horizon: the
        optimised ones on the control horizon (the first ``control_horizon`` rows), then the
        tail law along the predicted states.
    control_horizon : int
        ``Nc``.
    q : (Np + 1, n) array
        The predicted states at the sampling instants.
    cost : float
        The optimal value of the open-loop problem.
    status : str
        The solver's own status text.
    success : bool
        Whether the plan is a solution (only successful plans are applied).
    iterations : int
    solve_time : float
        Wall time of the solve (s).
    warm : object
        What the optimiser needs to warm-start its next solve.
    """

    u: np.ndarray
    control_horizon: int
    q: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    warm: object = field(default=None, repr=False)


@runtime_checkable
class Optimizer(Protocol):
    """What :func:`run_mpc` and the formation loop need of an optimiser.

    An optimiser may also have ``u_min`` and ``u_max`` (``model.m`` entries each): the loop
    then clips every control it applies to them, whatever produced it (the plan, the rest of
    an earlier plan, the fallback law); see :class:`~thesislib.mpc.PlanFollower` and
    :func:`~thesislib.mpc.control_bounds`.

    Attributes
    ----------
    delta : float
        Sampling time (s).
    model : KinematicModel
        The prediction model (also the default plant).
    """

    delta: float
    model: KinematicModel

    def solve(self, t: float, q, previous: Plan | None) -> Plan:
        """The plan from the measured state ``q`` at time ``t``.

        Parameters
        ----------
        t : float
            Time (s) of the sampling instant.
        q : numpy.ndarray, shape (n,)
            Measured state.
        previous : Plan or None
            The last accepted plan, for a warm start.

        Returns
        -------
        Plan
        """
        ...

    def fallback_law(self, q) -> np.ndarray:
        """The control applied past the last accepted plan.

        Parameters
        ----------
        q : numpy.ndarray, shape (n,)
            Measured state.

        Returns
        -------
        numpy.ndarray, shape (m,)
        """
        ...

    def running_cost(self, q, u, ops):
        """The running cost L, for the closed-loop cost.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
        u : array_like or casadi expression, shape (m,)
        ops : module
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        ...


def _as_casadi(expression):
    """A constraint given as a sequence of CasADi scalars, as one column."""
    if isinstance(expression, list | tuple):
        return ca.vertcat(*expression)
    return expression


@dataclass(frozen=True)
class _Warm:
    """A solution of :class:`SampledDataMPC` kept for the next warm start."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


class SampledDataMPC:
    """The open-loop problem (4.2) for any kinematic model, built once and solved by one of the
    NLP solvers of :mod:`thesislib.nlp`.

    Parameters
    ----------
    model : KinematicModel
        The prediction model ``q' = f(q, u)``.
    running_cost : callable
        ``running_cost(q, u, ops)``, the L of (4.2) (e.g. :func:`quadratic_cost`).
    delta : float
        Inter-sample time (s).
    Tp : float
        Prediction horizon (s), a multiple of ``delta``.
    Tc : float, optional
        Control horizon (s), a multiple of ``delta`` with ``Tc <= Tp``; default ``Tp``.  The
        ``tail`` law acts on ``[t + Tc, t + Tp]``.
    terminal_cost : callable, optional
        ``terminal_cost(q, ops)``, the W of (4.2) (e.g. :func:`quadratic_terminal_cost`).
    terminal_set : TerminalSet, optional
        S, imposed on ``q(t + Tp)`` as a constraint (e.g. :class:`BoxTerminalSet`).
    tail : callable, optional
        The law on ``[t + Tc, t + Tp]``, ``tail(q, ops)`` (e.g.
        :func:`thesislib.feedback.k_aux_law`); required when ``Tc < Tp``.  Inside the problem
        its controls are saturated to ``[u_min, u_max]`` (``fmin``/``fmax``, exact where the
        law stays within the bounds), so that every control of a plan, the tail's included,
        is one the plant may receive.
    fallback : callable, optional
        The NumPy law ``fallback(q)`` that :func:`run_mpc` applies past the last accepted plan
        (and that builds the cold-start guess); default the tail, or, without a tail, the
        control closest to zero within the bounds.  :meth:`fallback_law` clips it to the
        bounds.
    candidate_law : callable, optional
        ``candidate_law(q) -> u`` (NumPy), the auxiliary law of the decrease argument of
        Theorem 18.  When given, every solve also builds the *candidate*: the previous plan
        shifted by one interval and completed by this law at its terminal state, held over the
        last interval.  Where the candidate meets the bounds, the state constraints and S and
        costs less than the solver's plan (or the solver failed), the solve returns the
        candidate (status ``"candidate: ..."``): the optimal cost then never rises by more than
        the decrease argument allows (suboptimal MPC, Scokaert, Mayne and Rawlings 1999).  Where
        the candidate is inadmissible the solver's plan is returned with ``"; candidate
        inadmissible (...)"`` added to its status.  Needs ``Tc = Tp`` and a ``terminal_set``.
    u_min, u_max : sequence of float, optional
        Control bounds (default unbounded).
    substeps : int
        RK4 steps per sampling interval inside the optimiser.
    state_constraint : callable, optional
        ``state_constraint(q, ops)``: a scalar, a sequence of scalars or a vector that must be
        ``<= 0`` entrywise; imposed at every predicted sampling instant ``t + delta, ...,
        t + Tp`` (the state constraint ``q in Q`` of (7.2), e.g. keeping clear of an
        obstacle).  :meth:`constraint_violation` evaluates it on measured states.
    timed_constraint : callable, optional
        ``timed_constraint(q, t, p, ops) <= 0`` entrywise, imposed like ``state_constraint``
        but also given the absolute time ``t`` of each predicted instant (the solve's ``t``
        plus ``k delta``) and the problem's parameters ``p`` (``n_parameters`` of them, given
        to :meth:`solve`): a constraint that moves or changes from run to run, such as moving
        obstacles predicted over the horizon.  Time and parameters are parameters of the NLP,
        so the problem is built once for every scene.
    n_parameters : int, default 0
        Length of ``p``.
    solver : {"fatrop", "ipopt", "sqp", "rti"}, default "fatrop"
        The NLP solver (see :mod:`thesislib.nlp`): every solve is warm-started from the
        shifted previous solution.  FATROP, the default, has the smallest spread of step times
        on the loops of the book; the SQP methods are quicker once the solution changes little
        from step to step, and much slower while it changes a lot
        (``benchmarks/bench_mpc_vehicles.py``).
    tolerance : float, optional
        Convergence tolerance of the solver; default ``DEFAULT_TOLERANCES``.
    max_iter : int, default 200
        Iteration limit of the solver (``"rti"`` takes one step).
    solver_options : dict, optional
        Extra options of the solver itself (``{"mu_strategy": "monotone"}`` for IPOPT, ...).
        Since every solve but the first starts next to the solution, FATROP starts its barrier
        parameter at ``mu_init = 1e-6`` here and meets the constraints to
        ``FATROP_CONSTRAINT_TOLERANCE``, and IPOPT warm-starts (``warm_start_init_point``)
        with the adaptive barrier update.
    jit : bool or None, default None
        Compile the problem's functions with the system's C compiler: less time per solve
        (``benchmarks/bench_mpc_vehicles.py`` measures it), at the price of compiling when a
        problem is built for the first time (the compiled library is cached, see
        :func:`thesislib.nlp.compile_cache`, so building the same problem again is quick).
        ``None`` compiles when a C compiler is found (:func:`thesislib.nlp.can_compile`) and
        runs in CasADi's virtual machine otherwise; ``False`` never compiles. :attr:`compiled`
        says which happened.
    backup_solver : str or None, default "default"
        A second solver tried, from the same initial guess, when ``solver`` fails: by default
        IPOPT behind any other solver, and none behind IPOPT.  FATROP stops at its iteration
        limit on a few of the 2,000 steps of Chapter 6's 56 starts where IPOPT converges; the
        backup turns those into solutions at the price of one more solve (with at least 500
        iterations allowed).  ``None`` leaves the failure to the loop's fallback.

    Raises
    ------
    ValueError
        For bad arguments, a control horizon shorter than the prediction horizon without a
        tail law, and a law, cost or constraint that returns a result of the wrong kind or size
        when called on CasADi symbols.
    TypeError
        For a law, cost or constraint that cannot be called as the ``ops`` convention says
        (``running_cost(q, u, ops)``, ``terminal_cost(q, ops)``, ``tail(q, ops)``,
        ``state_constraint(q, ops)``, ``timed_constraint(q, t, p, ops)``): the message names
        the argument and the convention.

    Examples
    --------
    The double integrator driven to rest with a quadratic cost and bounded force:

    >>> import numpy as np
    >>> from thesislib import models
    >>> from thesislib.mpc import quadratic_cost, run_mpc
    >>> controller = SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
    ...                             delta=0.1, Tp=2.0, u_min=(-1.0,), u_max=(1.0,))
    >>> run = run_mpc(controller, [1.0, 0.0], 5.0)
    >>> bool(np.linalg.norm(run.q[-1]) < 0.05)
    True
    """

    def __init__(self, model: KinematicModel, running_cost: Callable, *, delta: float, Tp: float,
                 Tc: float | None = None, terminal_cost: Callable | None = None,
                 terminal_set: TerminalSet | None = None, tail: Callable | None = None,
                 fallback: Callable | None = None, u_min=None, u_max=None, substeps: int = 2,
                 state_constraint: Callable | None = None,
                 timed_constraint: Callable | None = None, n_parameters: int = 0,
                 solver: str = "fatrop",
                 tolerance: float | None = None, max_iter: int = 200,
                 solver_options: dict | None = None, jit: bool | None = None,
                 backup_solver: str | None = "default", candidate_law: Callable | None = None):
        if not isinstance(model, KinematicModel):
            raise ValueError(f"model must be a KinematicModel; got {short(model)}")
        if not callable(running_cost):
            raise ValueError("running_cost must be callable: running_cost(q, u, ops)")
        for name, value in (("terminal_cost", terminal_cost), ("tail", tail),
                            ("fallback", fallback), ("state_constraint", state_constraint),
                            ("timed_constraint", timed_constraint)):
            callable_or_none(value, name)
        if terminal_set is not None and not isinstance(terminal_set, TerminalSet):
            raise ValueError("terminal_set must have constraint(q), violation(q) and contains(q)")
        Tc = Tp if Tc is None else Tc
        self.Nc, self.Np = horizon_steps(delta, Tc, Tp)
        if tail is None and self.Nc < self.Np:
            raise ValueError(f"Tc={Tc} is shorter than Tp={Tp}: give the tail law that acts on "
                             "[t + Tc, t + Tp] (tail=law(q, ops))")
        self.delta, self.model = float(delta), model
        self.substeps = positive_integer(substeps, "substeps")
        n_bounds = {"u_min": -np.inf, "u_max": np.inf}
        bounds = {}
        for name, value in (("u_min", u_min), ("u_max", u_max)):
            array = (np.full(model.m, n_bounds[name]) if value is None
                     else real_array(value, name, finite=False).ravel())
            if array.shape != (model.m,):
                raise ValueError(f"u_min and u_max must have {model.m} entries each")
            bounds[name] = array
        self.u_min, self.u_max = bounds["u_min"], bounds["u_max"]
        if np.any(self.u_min > self.u_max):
            raise ValueError(f"u_min {self.u_min} must not exceed u_max {self.u_max}")
        self.running_cost, self.terminal_cost = running_cost, terminal_cost
        self.terminal_set, self.tail, self.state_constraint = terminal_set, tail, state_constraint
        self.timed_constraint = timed_constraint
        self.n_parameters = nonnegative_integer(n_parameters, "n_parameters")
        if self.n_parameters and timed_constraint is None:
            raise ValueError("n_parameters > 0 needs the timed_constraint that uses them")
        self._fallback = fallback
        callable_or_none(candidate_law, "candidate_law")
        if candidate_law is not None and (self.Nc != self.Np or terminal_set is None):
            raise ValueError("candidate_law needs Tc = Tp and a terminal_set: the candidate is "
                             "the previous plan shifted by one interval and completed by the law")
        self.candidate_law = candidate_law
        self.solver = check_solver(solver)
        if solver_options is not None and not isinstance(solver_options, dict):
            raise ValueError(f"solver_options must be a dict; got {short(solver_options)}")
        # Every solve but the first starts next to the solution: FATROP starts its barrier
        # parameter low (with the tolerance of DEFAULT_TOLERANCES it then stops at the first
        # barrier problem it solves, instead of driving the barrier further down), and IPOPT
        # starts from the guess (the adaptive barrier update halves the iterations of its
        # warm-started solves).
        defaults: dict[str, dict[str, Any]] = {
            "fatrop": {"mu_init": 1e-6, "constr_viol_tol": FATROP_CONSTRAINT_TOLERANCE},
            "ipopt": {"warm_start_init_point": "yes", "mu_strategy": "adaptive"}}
        options = dict(defaults.get(self.solver, {}))
        options.update(solver_options or {})
        tolerance = DEFAULT_TOLERANCES[self.solver] if tolerance is None else tolerance
        if backup_solver == "default":
            backup_solver = None if self.solver == "ipopt" else "ipopt"
        if backup_solver is not None:
            backup_solver = check_solver(backup_solver)
            if backup_solver == self.solver:
                raise ValueError(f"backup_solver must differ from solver ({self.solver!r})")
        self.backup_solver = backup_solver
        if jit is not None and not isinstance(jit, bool):
            raise ValueError(f"jit must be True, False or None (compile when a C compiler is "
                             f"found); got {short(jit)}")
        self._check_laws()
        self._build(self.solver, tolerance, max_iter, options,
                    can_compile() if jit is None else jit, backup_solver)

    # -- laws ------------------------------------------------------------------------------
    def _check_laws(self) -> None:
        """Call every law once on CasADi symbols: a wrong signature or a result of the wrong
        kind or size is refused here, naming the argument, not deep inside the build."""
        n, m = self.model.n, self.model.m
        q, u = ca.SX.sym("q", n), ca.SX.sym("u", m)
        t, p = ca.SX.sym("t"), ca.SX.sym("p", self.n_parameters)
        check_law(self.running_cost, "running_cost", "running_cost(q, u, ops)", (q, u, ca), 1,
                  scalar=True)
        if self.terminal_cost is not None:
            check_law(self.terminal_cost, "terminal_cost", "terminal_cost(q, ops)", (q, ca), 1,
                      scalar=True)
        if self.tail is not None:
            check_law(self.tail, "tail", "tail(q, ops)", (q, ca), m)
        if self.state_constraint is not None:
            check_law(self.state_constraint, "state_constraint", "state_constraint(q, ops)",
                      (q, ca), None)
        if self.timed_constraint is not None:
            check_law(self.timed_constraint, "timed_constraint",
                      "timed_constraint(q, t, p, ops)", (q, t, p, ca), None)

    def _saturate(self, u):
        """``u`` (a CasADi column) clipped to the bounds, entry by entry where they are
        finite: the identity (value and derivative) inside them."""
        rows = []
        for j in range(self.model.m):
            entry = u[j]
            if np.isfinite(self.u_max[j]):
                entry = ca.fmin(entry, float(self.u_max[j]))
            if np.isfinite(self.u_min[j]):
                entry = ca.fmax(entry, float(self.u_min[j]))
            rows.append(entry)
        return ca.vertcat(*rows)

    def fallback_law(self, q) -> np.ndarray:
        """The control past the last accepted plan, and the cold-start guess.

        It is the ``fallback`` given, else the tail law, else the control closest to zero
        within the bounds; clipped to ``[u_min, u_max]``.

        Parameters
        ----------
        q : numpy.ndarray, shape (n,)
            Measured state.

        Returns
        -------
        numpy.ndarray, shape (m,)

        Raises
        ------
        ValueError
            If the ``fallback`` (or tail) law returns other than ``m`` finite numbers.
        """
        if self._fallback is not None:
            u = law_output(self._fallback(q), "fallback(q)", self.model.m)
        elif self.tail is not None:
            u = law_output(self.tail(q, np), "tail(q, numpy)", self.model.m)
        else:
            u = np.zeros(self.model.m)
        return np.clip(u, self.u_min, self.u_max)

    def constraint_violation(self, q, t: float = 0.0, parameters=None) -> float:
        """How far a state violates the state (and timed) constraints.

        Parameters
        ----------
        q : array_like, shape (n,)
            State (measured, or of the plant between sampling instants).
        t : float, default 0
            Its time (s), for the ``timed_constraint``.
        parameters : array_like, shape (n_parameters,), optional
            The ``p`` of the ``timed_constraint``.

        Returns
        -------
        float
            The largest entry of ``state_constraint(q, numpy)`` and ``timed_constraint(q, t,
            numpy)``, or 0 where every entry is ``<= 0`` (and without such constraints).

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite, a time that is not a number, or missing
            or malformed ``parameters`` of the timed constraint.
        """
        q = real_array(q, "q", shape=(self.model.n,))
        t = real_number(t, "t")
        values = [np.zeros(1)]
        if self.state_constraint is not None:
            values.append(np.asarray(self.state_constraint(q, np), dtype=float).ravel())
        if self.timed_constraint is not None:
            p = self._parameters(parameters)
            values.append(np.asarray(self.timed_constraint(q, t, p, np), dtype=float).ravel())
        return float(np.max(np.concatenate(values)))

    def _parameters(self, parameters) -> np.ndarray:
        if parameters is None:
            if self.n_parameters:
                raise ValueError(f"parameters must be given: {self.n_parameters} values for the "
                                 "timed constraint")
            return np.zeros(0)
        return real_array(parameters, "parameters", shape=(self.n_parameters,))

    def step(self, q, u) -> tuple[np.ndarray, float]:
        """One sampling interval of the optimiser's own discretisation (``substeps`` RK4 steps
        of ``[f; L]`` with ``u`` held): the ``F_delta`` and ``l_delta`` of the sampled problem.

        Parameters
        ----------
        q : array_like, shape (n,)
            State at the start of the interval.
        u : array_like, shape (m,)
            The held control.

        Returns
        -------
        next_state : numpy.ndarray, shape (n,)
        cost : float
            The integral of the running cost over the interval.

        Raises
        ------
        ValueError
            For a state or control of the wrong size or not finite.
        """
        q = real_array(q, "q", shape=(self.model.n,))
        u = real_array(u, "u", shape=(self.model.m,))
        q_next, cost = self._step(q, u)
        return np.asarray(q_next, dtype=float).ravel(), float(cost)

    def _tail_numpy(self, q) -> np.ndarray:
        """The tail law at ``q``, saturated to the bounds as inside the problem."""
        assert self.tail is not None  # only called when the horizons need a tail
        return np.clip(law_output(self.tail(q, np), "tail(q, numpy)", self.model.m),
                       self.u_min, self.u_max)

    # -- building --------------------------------------------------------------------------
    def _build(self, solver: str, tolerance: float, max_iter: int, options: dict,
               jit: bool, backup: str | None) -> None:
        """Build the solver (and its backup) once; see :meth:`_transcribe` for the layout.

        A compiled problem is written in MX symbols, so that its C code holds the interval
        function once (called at every stage) rather than once per stage.  The backup, which
        runs rarely and in CasADi's virtual machine (so it costs no compilation), and
        everything evaluated from Python use SX."""
        self._step = cost_interval(self.model, self.running_cost, self.delta, self.substeps)
        scalar = self._transcribe(ca.SX.sym)
        compiled = jit and can_compile()
        nlp, constraints, lbx, ubx = (self._transcribe(ca.MX.sym) if compiled else scalar)[:4]
        self._nlp = NLPSolver(nlp, constraints, lbx, ubx, solver=solver, tolerance=tolerance,
                              max_iter=max_iter, options=options, jit=jit, name="mpc")
        nlp, constraints, lbx, ubx, w_all, X, controls, x_index, u_index, g_blocks = scalar
        if compiled and not self._nlp.compiled:   # compiling failed (warned): SX runs faster
            self._nlp = NLPSolver(nlp, constraints, lbx, ubx, solver=solver,
                                  tolerance=tolerance, max_iter=max_iter, options=options,
                                  name="mpc")
        self._backup = None if backup is None else NLPSolver(
            nlp, constraints, lbx, ubx, solver=backup, tolerance=DEFAULT_TOLERANCES[backup],
            max_iter=max(max_iter, 500), name="mpc_backup")
        # Everything a plan needs from a solution, in one call: states, every control of the
        # prediction horizon (the tail law's included) and the running cost of each interval.
        self._unpack = ca.Function("unpack", [w_all], [ca.horzcat(*X), ca.horzcat(*controls)])
        self._x_index, self._u_index = np.array(x_index), np.array(u_index)
        self._shift_w = self._stagewise_shift(x_index, u_index, len(lbx))
        self._shift_g = self._block_shift(g_blocks, len(constraints))
        # The last stage's prediction in the warm start, as a function of one vector [q; u]
        # evaluated through a buffer bound to two arrays (no conversion to CasADi and back).
        q_u = ca.SX.sym("q_u", self.model.n + self.model.m)
        self._last_stage = _BoundBuffer(ca.Function("interval_joined", [q_u], [self._step(
            q_u[: self.model.n], q_u[self.model.n:])[0]]))

    def _transcribe(self, symbol: Callable):
        """Lay the problem out stage by stage, ``x_0, u_0, x_1, u_1, ..., x_Np``, with the
        dynamics as gap-closing constraints, so that every solver (FATROP's structure
        detection included) sees the optimal control structure.  ``symbol`` is ``ca.SX.sym``
        or ``ca.MX.sym``; the layout is the same for both."""
        n, m, Nc, Np = self.model.n, self.model.m, self.Nc, self.Np
        q_t = symbol("q_t", n)
        t_0 = symbol("t_0", 1)      # the solve's time, a parameter only with a timed constraint
        p_scene = symbol("p", self.n_parameters)
        X = [symbol(f"x{k}", n) for k in range(Np + 1)]
        U = [symbol(f"u{k}", m) for k in range(Nc)]
        w: list = []
        lbx: list[float] = []
        ubx: list[float] = []
        x_index: list[np.ndarray] = []
        u_index: list[np.ndarray] = []
        for k in range(Np + 1):
            x_index.append(np.arange(len(lbx), len(lbx) + n))
            w.append(X[k])
            lbx += [-np.inf] * n
            ubx += [np.inf] * n
            if k < Nc:
                u_index.append(np.arange(len(lbx), len(lbx) + m))
                w.append(U[k])
                lbx += self.u_min.tolist()
                ubx += self.u_max.tolist()
        constraints = NLPConstraints()
        g_blocks = []  # (name, stage, rows) of every constraint block, for the dual shift

        def add(kind, stage, expression, lower, upper):
            first = len(constraints)
            constraints.between(expression, lower, upper)
            g_blocks.append((kind, stage, np.arange(first, len(constraints))))

        def path_rows(k):
            rows = []
            if self.state_constraint is not None:
                rows.append(_as_casadi(self.state_constraint(X[k], ca)))
            if self.timed_constraint is not None:
                rows.append(_as_casadi(self.timed_constraint(X[k], t_0 + k * self.delta,
                                                             p_scene, ca)))
            return ca.vertcat(*rows) if rows else None

        # Stage by stage, as FATROP's structure detection needs: the gap-closing constraint of
        # stage k first, then the constraints on x_k (the initial condition at stage 0).
        objective: Any = 0
        controls = []
        for k in range(Np):
            if k < Nc:
                u_k = U[k]
            else:
                assert self.tail is not None  # Nc < Np only with a tail (checked in __init__)
                u_k = self._saturate(_as_casadi(self.tail(X[k], ca)))
            controls.append(u_k)
            x_next, cost = self._step(X[k], u_k)
            objective = objective + cost
            add("dynamics", k, X[k + 1] - x_next, 0.0, 0.0)
            if k == 0:
                add("initial", 0, X[0] - q_t, 0.0, 0.0)
            elif (rows := path_rows(k)) is not None:
                add("path", k, rows, -np.inf, 0.0)
        if (rows := path_rows(Np)) is not None:
            add("path", Np, rows, -np.inf, 0.0)
        if self.terminal_set is not None:
            add("terminal", Np, self.terminal_set.constraint(X[Np]), -np.inf, 0.0)
        if self.terminal_cost is not None:
            objective = objective + self.terminal_cost(X[Np], ca)
        w_all = ca.vertcat(*w)
        self._timed = self.timed_constraint is not None
        parameters = ca.vertcat(q_t, t_0, p_scene) if self._timed else q_t
        nlp = {"x": w_all, "p": parameters, "f": objective, "g": constraints.g}
        return nlp, constraints, lbx, ubx, w_all, X, controls, x_index, u_index, g_blocks

    @property
    def compiled(self) -> bool:
        """Whether the solver's functions run as compiled C (see the ``jit`` argument)."""
        return self._nlp.compiled

    @property
    def interval(self) -> ca.Function:
        """The prediction over one sampling interval, ``(q, u) -> (q_next, integral of L)``:
        ``substeps`` RK4 steps of ``[f; L]`` with the control held (what the NLP uses)."""
        return self._step

    @staticmethod
    def _stagewise_shift(x_index, u_index, size) -> np.ndarray:
        """For each decision variable, the one of the previous solution one stage later."""
        shift = np.arange(size)
        for k, rows in enumerate(x_index):
            shift[rows] = x_index[min(k + 1, len(x_index) - 1)]
        for k, rows in enumerate(u_index):
            shift[rows] = u_index[min(k + 1, len(u_index) - 1)]
        return shift

    @staticmethod
    def _block_shift(blocks, size) -> np.ndarray:
        """For each constraint row, the row of the same kind one stage later (the last stage
        and the initial and terminal constraints keep their own)."""
        shift = np.arange(size)
        by_stage = {(kind, stage): rows for kind, stage, rows in blocks}
        for kind, stage, rows in blocks:
            later = by_stage.get((kind, stage + 1))
            if kind in ("dynamics", "path") and later is not None and later.size == rows.size:
                shift[rows] = later
        return shift

    # -- solving ---------------------------------------------------------------------------
    def rollout(self, q, controls) -> np.ndarray:
        """Predict the augmented states for controls on the control horizon, then the tail law.

        Parameters
        ----------
        q : array_like, shape (n,)
            Initial state.
        controls : array_like, shape (Nc, m)
            The controls of the control horizon.

        Returns
        -------
        numpy.ndarray, shape (Np + 1, n + 1)
            States at the sampling instants, the accumulated running cost in the last column.

        Raises
        ------
        ValueError
            If the tail law returns other than ``m`` finite numbers.
        """
        states = np.empty((self.Np + 1, self.model.n + 1))
        states[0] = np.r_[q, 0.0]
        for i in range(self.Np):
            u_i = controls[i] if i < self.Nc else self._tail_numpy(states[i, : self.model.n])
            q_next, cost = self._step(states[i, : self.model.n], u_i)
            states[i + 1] = np.r_[np.asarray(q_next).ravel(), states[i, -1] + float(cost)]
        return states

    def _initial_guess(self, q, previous: Plan | None):
        """Primal and dual initial guess: the previous solution shifted by one interval (its
        last stage repeated), or the fallback law along its own prediction (no multipliers) at
        a cold start."""
        if previous is not None and isinstance(previous.warm, _Warm):
            warm = previous.warm
            if warm.w.shape != self._shift_w.shape or (
                    warm.lam_g is not None and warm.lam_g.shape != self._shift_g.shape):
                raise ValueError(
                    f"previous: the plan comes from a problem of another size ({warm.w.size} "
                    f"variables, {warm.lam_g.size} constraints; this one has "
                    f"{self._shift_w.size} and {self._shift_g.size}): pass a plan of this "
                    "optimiser, or None for a cold start")
            w = warm.w[self._shift_w]
            w[self._x_index[0]] = q
            if self.Nc == self.Np:   # the last stage: one more interval with the last control
                last, n = self._x_index[-1], self.model.n
                stage = self._last_stage
                stage.inputs[:n], stage.inputs[n:] = w[last], w[self._u_index[-1]]
                stage.evaluate()
                w[last] = stage.outputs
            return w, warm.lam_x[self._shift_w], warm.lam_g[self._shift_g]
        w = np.empty(self._nlp.lbx.size)
        state = np.asarray(q, dtype=float)
        for k in range(self.Np):
            w[self._x_index[k]] = state
            if k < self.Nc:
                u_k = np.clip(self.fallback_law(state), self.u_min, self.u_max)
                w[self._u_index[k]] = u_k
            else:
                u_k = self._tail_numpy(state)
            state = np.asarray(self._step(state, u_k)[0]).ravel()
        w[self._x_index[self.Np]] = state
        return w, None, None

    def solve(self, t: float, q, previous: Plan | None = None, parameters=None) -> Plan:
        """Solve (4.2) from the measured state ``q`` at time ``t`` (angles wrapped).

        Parameters
        ----------
        t : float
            The sampling instant (s): it only labels the solve, unless a ``timed_constraint``
            depends on it.
        q : array_like, shape (n,)
            The measured state.
        previous : Plan, optional
            The last accepted plan, to warm-start from its shifted solution (primal and dual).
        parameters : array_like, shape (n_parameters,), optional
            The ``p`` of the ``timed_constraint`` (required when ``n_parameters > 0``).

        Returns
        -------
        Plan
            ``success`` says whether the solver found a solution.

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite, a time that is not a number, missing or
            malformed ``parameters``, a ``previous`` plan of a problem of another size, or a
            ``candidate_law`` that returns other than ``m`` controls.
        """
        q = self.model.wrap(real_array(q, "q", shape=(self.model.n,)))
        w0, lam_x0, lam_g0 = self._initial_guess(q, previous)
        p = (np.concatenate((q, [real_number(t, "t")], self._parameters(parameters)))
             if self._timed else q)
        solution = self._nlp(w0, p, lam_x0, lam_g0)
        status, iterations, solve_time = solution.status, solution.iterations, solution.solve_time
        if not solution.success and self._backup is not None:
            retry = self._backup(w0, p, lam_x0, lam_g0)
            status = f"{self.solver}: {status}; {self.backup_solver}: {retry.status}"
            iterations += retry.iterations
            solve_time += retry.solve_time
            solution = retry
        if self.Nc == self.Np:   # no tail law to evaluate: read the plan off the solution
            states, controls = solution.x[self._x_index], solution.x[self._u_index]
        else:
            states, controls = (np.asarray(a).T for a in self._unpack(solution.x))
        plan = Plan(u=controls, control_horizon=self.Nc, q=states, cost=solution.f,
                    status=status, success=solution.success, iterations=iterations,
                    solve_time=solve_time,
                    warm=_Warm(solution.x, solution.lam_x, solution.lam_g))
        if self.candidate_law is not None and previous is not None and previous.success:
            candidate = self._candidate(float(t), q, previous, plan, parameters)
            if isinstance(candidate, Plan):
                return candidate
            if candidate.startswith("inadmissible"):
                # recorded, so that a loop can tell where the safeguard did not act
                plan = replace(plan, status=f"{plan.status}; candidate {candidate}")
        return plan

    def _candidate(self, t: float, q, previous: Plan, plan: Plan, parameters) -> Plan | str:
        """The previous plan shifted and completed by ``candidate_law``, if it is admissible
        and cheaper than ``plan`` (or ``plan`` failed); else why not, in words."""
        law, terminal_set = self.candidate_law, self.terminal_set
        assert law is not None and terminal_set is not None   # checked in the constructor
        if previous.u.shape != (self.Np, self.model.m):
            return "not built (the previous plan has another horizon)"
        # the shifted controls from the measured state, then the law at the state they reach
        states = np.empty((self.Np + 1, self.model.n))
        states[0] = q
        cost = 0.0
        for k, u_k in enumerate(previous.u[1:]):
            q_next, stage = self._step(states[k], u_k)
            states[k + 1], cost = np.asarray(q_next, dtype=float).ravel(), cost + float(stage)
        last = np.asarray(law(states[-2]), dtype=float).ravel()
        if last.shape != (self.model.m,):
            raise ValueError(f"candidate_law must return {self.model.m} controls; got "
                             f"{last.shape[0]}")
        q_next, stage = self._step(states[-2], last)
        states[-1], cost = np.asarray(q_next, dtype=float).ravel(), cost + float(stage)
        controls = np.vstack([previous.u[1:], last])
        if np.any(controls < self.u_min - 1e-12) or np.any(controls > self.u_max + 1e-12):
            return "inadmissible (outside the control bounds)"
        if not np.all(np.isfinite(states)):
            return "inadmissible (not finite)"
        tolerance = FATROP_CONSTRAINT_TOLERANCE
        if terminal_set.violation(states[-1]) > tolerance:
            return "inadmissible (terminal state outside S)"
        if any(self.constraint_violation(state, t + k * self.delta, parameters) > tolerance
               for k, state in enumerate(states[1:], start=1)):
            return "inadmissible (state constraints)"
        if self.terminal_cost is not None:
            cost += float(self.terminal_cost(states[-1], np))
        if plan.success and cost >= plan.cost:
            return "not cheaper"
        w = np.zeros(self._nlp.lbx.size)
        w[self._x_index] = states
        w[self._u_index] = controls
        return Plan(u=controls, control_horizon=self.Nc, q=states, cost=cost,
                    status=f"candidate: cheaper than the solver's plan ({plan.status})",
                    success=True, iterations=plan.iterations, solve_time=plan.solve_time,
                    warm=_Warm(w, np.zeros_like(w), np.zeros(self._nlp.lbg.size)))
