"""The thesis' dynamic optimisers, and their maintained Python peers, on the same problems.

Chapter 9 of the thesis lists a comparison of dynamic optimisers as future work, naming Matlab
tools (RIOTS, DIDO, GPOPS, PROPT, ACADO).  This module states the Chapter 5 test problem
(5.1)-(5.6) - the unicycle from ``(0, 1, pi/2)``, ``int_0^20 L dt + W(q(20))`` with
``|v|, |w| <= 1`` - in the Python tools of the same families, each as its user would write it,
and makes the comparison like for like:

* **the same discretisation where the tool can state it**: 100 piecewise-constant control
  intervals and one RK4 step of ``[f; L]`` on each (the book's multiple shooting,
  :class:`thesislib.ocp.DirectMethod`); rockit states the same transcription, do-mpc the same
  discrete model, SciPy's SLSQP the same problem by single shooting.  The collocation tools
  keep their own discretisation, its size stated in ``PeerResult.discretisation``: do-mpc
  by its default orthogonal collocation and GEKKO by simultaneous collocation, both on the 100
  control intervals (GEKKO after a first step of :data:`GEKKO_FIRST_STEP` s, since it holds
  an MV's first value), and dymos by Radau pseudospectral collocation on
  :data:`DYMOS_SEGMENTS` segments of 3 nodes (driven by SciPy's SLSQP, since IPOPT through
  pyOptSparse is not installable from wheels);
* **the same initial guesses** (:func:`initial_guess`): every tool is run from zero controls
  (the state held at ``q0``) and from the k_aux guess of Chapter 5 (5.10), states included
  where the tool takes them;
* **the same timing boundary**: ``build_time`` is everything before the solver iterates
  (stating the problem and the guess, the transcription, building the solver), ``solve_time``
  the solver's own run: the NLP solver call for the CasADi tools (rockit's and do-mpc's as
  CasADi records it), the time IPOPT reports for GEKKO, the driver run for dymos, the
  ``minimize`` call for SLSQP;
* **the same yardstick**: every tool's controls are held on the common grid (dymos'
  polynomial controls are sampled at the midpoints of the 100 intervals) and integrated with
  50 RK4 steps per interval (:func:`score`, the computation of
  :func:`thesislib.ocp.continuous_cost`); the bound violation is measured on the same held
  controls for every tool;
* **failures are failures**: a solve that the tool reports as failed, or whose controls leave
  the bounds by more than :data:`BOUND_TOLERANCE`, carries its reason in
  :attr:`PeerResult.failure` and is not ranked; :func:`speed_ranks` ranks solve times only
  among solves of the book's discretisation from the same guess that reach the same minimum
  (:func:`minima`).

:func:`compare` runs every tool from every guess in worker processes.
:class:`DoMPCOptimizer` wraps a do-mpc controller in the :class:`~thesislib.mpc.Optimizer`
protocol, so that the Chapter 6 loop can run it beside the book's MPC.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import inspect
import io
import math
import os
import re
import tempfile
import textwrap
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import sweep
from .._validate import positive_integer, real_array, short
from ..feedback import k_aux
from ..models import rk4_step, unicycle
from ..mpc import Plan, SampledDataMPC
from ..ocp import TEST_PROBLEM_Q0, DirectMethod, running_cost, terminal_cost

__all__ = [
    "BOUND_TOLERANCE",
    "DYMOS_SEGMENTS",
    "GEKKO_FIRST_STEP",
    "GUESSES",
    "InitialGuess",
    "PeerResult",
    "SAME_MINIMUM",
    "SUBSTEPS",
    "TOOLS",
    "compare",
    "fastest",
    "initial_guess",
    "minima",
    "score",
    "solve_test_problem",
    "speed_ranks",
    "user_code_lines",
    "DoMPCOptimizer",
]

#: Horizon (s), intervals and control bound of the test problem (5.7).
T, N, U_BOUND = 20.0, 100, 1.0
#: Smoothing of ``r`` and ``|theta|`` in W for the tools that need a differentiable W.
_SMOOTH = 1e-10
#: The initial guesses every tool is run from (:func:`initial_guess`).
GUESSES = ("zeros", "k_aux")
#: Largest excess of a control over ``|u| <= 1`` that is not a failure (an interior-point
#: solver stops within about 1e-8 of a bound).
BOUND_TOLERANCE = 1e-6
#: Relative difference of two costs below which two solves of the same problem reached the
#: same minimum (the tools solve to 1e-8 or tighter; two local minima of this problem differ by
#: tenths of a percent).
SAME_MINIMUM = 1e-4
#: RK4 steps per interval of the common yardstick (as :func:`thesislib.ocp.continuous_cost`).
SUBSTEPS = 50
#: Radau segments of the dymos transcription (3 collocation nodes each).
DYMOS_SEGMENTS = 12
#: Iteration limit of IPOPT in do-mpc and GEKKO (GEKKO's setting before; the book's solvers
#: converge in a few hundred at most).
MAX_ITER = 1000
#: GEKKO's first grid step (s): the MVs' first values are held on it (GEKKO does not optimise a
#: control on its first interval).
GEKKO_FIRST_STEP = 1e-3


@dataclass(frozen=True)
class InitialGuess:
    """An initial guess on the grid of the test problem, the same for every tool.

    Attributes
    ----------
    name : str
        ``"zeros"`` or ``"k_aux"``.
    t : numpy.ndarray, shape (N + 1,)
        The grid (s).
    u : numpy.ndarray, shape (N, 2)
        The control on each interval.
    q : numpy.ndarray, shape (N + 1, 3)
        The states at the grid times that these controls produce (RK4 on each interval).
    z : numpy.ndarray, shape (N + 1,)
        The running cost ``int_0^t L`` at the grid times, on the same integration.
    """

    name: str
    t: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)


def initial_guess(name: str) -> InitialGuess:
    """The initial guess ``name`` of the test problem (5.7).

    ``"zeros"`` holds zero controls, so the state stays at ``q0`` (do-mpc's and GEKKO's own
    default); ``"k_aux"`` applies k_aux (5.2) at the grid points and holds it on each
    interval, the guess of the thesis (5.10) that :meth:`thesislib.ocp.DirectMethod.kaux_guess`
    builds for the book's transcription.  The states follow from the controls by the book's
    RK4 step of ``[f; L]``, so the guess is consistent with the discretisation it initialises.

    Parameters
    ----------
    name : {"zeros", "k_aux"}

    Returns
    -------
    InitialGuess

    Raises
    ------
    ValueError
        For another name.
    """
    if name not in GUESSES:
        raise ValueError(f"guess must be one of {GUESSES}; got {short(name)}")
    h = T / N

    def rhs(state, u):
        return np.r_[unicycle.f(state[:3], u), running_cost(state[:3])]

    states = np.empty((N + 1, 4))
    states[0] = np.r_[TEST_PROBLEM_Q0, 0.0]
    controls = np.zeros((N, 2))
    for k in range(N):
        if name == "k_aux":
            controls[k] = np.clip(k_aux(states[k, :3]), -U_BOUND, U_BOUND)
        states[k + 1] = rk4_step(lambda s, u=controls[k]: rhs(s, u), states[k], h)
    return InitialGuess(name=name, t=h * np.arange(N + 1), u=controls, q=states[:, :3],
                        z=states[:, 3])


@dataclass(frozen=True)
class PeerResult:
    """One tool's answer to the test problem from one initial guess.

    Attributes
    ----------
    tool : str
        The tool (and solver).
    guess : str
        The initial guess it started from (:data:`GUESSES`).
    discretisation : str
        What the tool solves: the transcription and its size (intervals or nodes).
    book_transcription : bool
        Whether it solves the book's discretisation (RK4 on the 100 piecewise-constant
        intervals), so that its optimum is one of the book's NLP and its solve time compares
        with the book's.
    cost : float
        ``int L + W`` of its controls held on the 100 intervals, by the common yardstick
        (:func:`score`; NaN when it returned no finite controls).
    reported_cost : float
        The optimal value the tool itself reports (its own discretisation).
    violation : float
        Largest excess of a held control over the bound ``|u| <= 1`` (0 when within).
    final_distance : float
        ``|(x, y)|`` at ``t = 20`` s on the same integration.
    build_time : float
        Wall time (s) of everything before the solver iterates: stating the problem and the
        guess, the transcription, building the solver.
    solve_time : float
        Wall time (s) of the solver's run (see the module docstring for each tool).
    iterations : int
        The solver's iterations (-1 where neither the tool nor its solver says).
    status : str
        The tool's own status.
    solver_success : bool
        Whether the tool reports success.
    user_lines : int
        Lines of user code that state the problem (:func:`user_code_lines`).
    t : numpy.ndarray, shape (K + 1,)
        The grid its controls are held on: the common one of 100 intervals (GEKKO's adds its
        first short step).
    u : numpy.ndarray, shape (K, 2)
        Its controls, held on the grid.
    """

    tool: str
    guess: str
    discretisation: str
    book_transcription: bool
    cost: float
    reported_cost: float
    violation: float
    final_distance: float
    build_time: float
    solve_time: float
    iterations: int
    status: str
    solver_success: bool
    user_lines: int
    t: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)

    @property
    def failure(self) -> str:
        """Why the solve counts as failed (``""`` when it does not).

        A solve fails when its controls are not finite, when the tool reports a failure, or
        when its held controls leave ``|u| <= 1`` by more than :data:`BOUND_TOLERANCE`.
        """
        if not math.isfinite(self.cost):
            return "no finite controls"
        if not self.solver_success:
            return f"solver: {self.status}"
        if self.violation > BOUND_TOLERANCE:
            return f"bound violation {self.violation:.2g}"
        return ""

    @property
    def success(self) -> bool:
        """Whether the solve counts (:attr:`failure` is empty)."""
        return not self.failure


def user_code_lines(function: Callable) -> int:
    """Lines of code in a function's body, without its docstring, comments and blank lines.

    Parameters
    ----------
    function : callable
        A Python function.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If ``function`` is not callable.

    Examples
    --------
    >>> def f(x):
    ...     '''Twice x.'''
    ...     # a comment
    ...     return 2 * x
    >>> user_code_lines(f)
    1
    """
    if not callable(function):
        raise ValueError(f"function must be callable; got {short(function)}")
    source = textwrap.dedent(inspect.getsource(function))
    body = ast.parse(source).body[0]
    statements = getattr(body, "body", [])
    if statements and isinstance(statements[0], ast.Expr) and isinstance(
            getattr(statements[0], "value", None), ast.Constant):
        statements = statements[1:]
    lines: set[int] = set()
    for statement in statements:
        for node in ast.walk(statement):
            if hasattr(node, "lineno"):
                lines.update(range(node.lineno, getattr(node, "end_lineno", node.lineno) + 1))
    text = source.splitlines()
    return sum(int(bool(text[k - 1].strip()) and not text[k - 1].strip().startswith("#"))
               for k in lines)


@functools.lru_cache(maxsize=1)
def _fine_interval() -> ca.Function:
    """One interval of the yardstick: SUBSTEPS RK4 steps of [f; L] under a held control."""
    q, u, h = ca.SX.sym("q", 3), ca.SX.sym("u", 2), ca.SX.sym("h")

    def rhs(state):
        return ca.vertcat(unicycle.f_casadi(state[:3], u), running_cost(state[:3], None, ca))

    state = ca.vertcat(q, 0)
    for _ in range(SUBSTEPS):
        state = rk4_step(rhs, state, h / SUBSTEPS)
    return ca.Function("fine_interval", [q, u, h], [state[:3], state[3]])


def score(t, u) -> tuple[float, float]:
    """The common yardstick: cost and final distance of controls held on the grid ``t``.

    The plant (5.1) is integrated from ``q0`` with :data:`SUBSTEPS` RK4 steps per interval and
    the cost is ``int L dt + W(q(T))`` (5.5)-(5.6), the computation of
    :func:`thesislib.ocp.continuous_cost` (compiled once with CasADi, which makes it fast
    enough to score every tool from every guess).

    Parameters
    ----------
    t : array_like, shape (K + 1,)
        An increasing grid (s).
    u : array_like, shape (K, 2)
        The control held on each interval.

    Returns
    -------
    cost : float
    final_distance : float
        ``|(x, y)|`` at the end of the grid (m).

    Raises
    ------
    ValueError
        If ``t`` is not increasing or ``u`` does not have one row per interval.
    """
    t = real_array(t, "t")
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be an increasing 1-D grid of at least two times")
    u = real_array(u, "u", shape=(t.size - 1, 2))
    interval = _fine_interval()
    q, total = np.asarray(TEST_PROBLEM_Q0, dtype=float), 0.0
    for k, u_k in enumerate(u):
        q_next, cost = interval(q, u_k, t[k + 1] - t[k])
        q, total = np.asarray(q_next).ravel(), total + float(cost)
    return float(total + terminal_cost(q)), float(np.hypot(q[0], q[1]))


def _result(tool, guess, discretisation, book_transcription, u, reported, build_time,
            solve_time, iterations, status, solver_success, function, t=None) -> PeerResult:
    """Hold the controls on the grid (the common one by default), score them and measure the
    bound violation."""
    t = np.linspace(0.0, T, N + 1) if t is None else np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float).reshape(t.size - 1, 2)
    finite = bool(np.all(np.isfinite(u)))
    cost, final = score(t, u) if finite else (math.nan, math.nan)
    return PeerResult(
        tool=tool, guess=guess.name, discretisation=discretisation,
        book_transcription=book_transcription, cost=cost, reported_cost=float(reported),
        violation=float(max(0.0, np.max(np.abs(u)) - U_BOUND)) if finite else math.nan,
        final_distance=final, build_time=float(build_time), solve_time=float(solve_time),
        iterations=int(iterations), status=str(status), solver_success=bool(solver_success),
        user_lines=user_code_lines(function), t=t, u=u)


def _W(x, y, theta, sqrt, power):
    """W (5.6) smoothed at r = 0 and theta = 0: (r^3 + |theta|^3) / 3 + r theta^2."""
    r = sqrt(x**2 + y**2 + _SMOOTH)
    return (r**3 + power(theta**2 + _SMOOTH, 1.5)) / 3 + r * theta**2


def _timed(call: Callable):
    """``call()`` with its printing silenced, and its wall time (s)."""
    start = time.perf_counter()
    with _quiet():
        result = call()
    return result, time.perf_counter() - start


@contextlib.contextmanager
def _quiet():
    """Silence a tool's printing and warnings while it sets up and solves."""
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        yield


# -- the tools, each as its user would write it ---------------------------------------------

_RK4_100 = f"multiple shooting, RK4, {N} intervals"


def _book(solver: str, guess: InitialGuess) -> PeerResult:
    def book_problem():
        """The book's transcription: CasADi, multiple shooting, RK4 on 100 intervals."""
        return DirectMethod("piecewise_constant", T=T, N=N, integrator="rk4", solver=solver)

    method, build = _timed(book_problem)
    result, wall = _timed(lambda: method.solve(TEST_PROBLEM_Q0, guess.u.ravel()))
    # the solver call itself; the rest of solve() (the guess's replay, reading the result)
    # goes with the build
    build += wall - result.solve_time
    name = {"ipopt": "IPOPT", "fatrop": "FATROP", "sqp": "SQP, qrqp"}[solver]
    return _result(f"book (CasADi + {name})", guess, _RK4_100, True, result.u, result.cost,
                   build, result.solve_time, result.iterations, result.status, result.success,
                   book_problem)


def _rockit(guess: InitialGuess) -> PeerResult:
    from rockit import MultipleShooting, Ocp

    def rockit_problem():
        """The test problem in rockit: multiple shooting, RK4, IPOPT, from the guess."""
        ocp = Ocp(T=T)
        x, y, theta = ocp.state(), ocp.state(), ocp.state()
        v, w = ocp.control(), ocp.control()
        ocp.set_der(x, v * ca.cos(theta))
        ocp.set_der(y, v * ca.sin(theta))
        ocp.set_der(theta, w)
        ocp.add_objective(ocp.integral(x**2 + y**2 + theta**2))
        ocp.add_objective(ocp.at_tf(_W(x, y, theta, ca.sqrt, ca.power)))
        ocp.subject_to(-U_BOUND <= (v <= U_BOUND))
        ocp.subject_to(-U_BOUND <= (w <= U_BOUND))
        ocp.subject_to(ocp.at_t0(x) == TEST_PROBLEM_Q0[0])
        ocp.subject_to(ocp.at_t0(y) == TEST_PROBLEM_Q0[1])
        ocp.subject_to(ocp.at_t0(theta) == TEST_PROBLEM_Q0[2])
        for state, values in zip((x, y, theta), guess.q.T, strict=True):
            ocp.set_initial(state, values)
        ocp.set_initial(v, guess.u[:, 0])
        ocp.set_initial(w, guess.u[:, 1])
        ocp.solver("ipopt", {"expand": True, "print_time": False, "record_time": True,
                             "ipopt.print_level": 0, "ipopt.sb": "yes"})
        ocp.method(MultipleShooting(N=N, M=1, intg="rk"))
        return ocp, v, w

    (ocp, v, w), build = _timed(rockit_problem)
    # rockit transcribes and builds its solver inside solve(); the solver's own wall time
    # (CasADi's t_wall_total, recorded with record_time) is the solve, the rest the build
    solution, wall = _timed(ocp.solve)
    stats = solution.stats
    solve = float(stats.get("t_wall_total", wall))
    _, vs = solution.sample(v, grid="control")
    _, ws = solution.sample(w, grid="control")
    return _result("rockit 0.6 (CasADi + IPOPT)", guess, _RK4_100, True,
                   np.c_[vs[:-1], ws[:-1]], solution.value(ocp.objective), build + wall - solve,
                   solve, stats.get("iter_count", -1), stats.get("return_status", ""),
                   stats.get("success", False), rockit_problem)


def _do_mpc(guess: InitialGuess, collocation: bool = False) -> PeerResult:
    import do_mpc

    def do_mpc_problem():
        """The test problem in do-mpc: one MPC step over the whole horizon, from the guess.

        The state carries the running cost z, so that the objective is z(T) + W(q(T)) as in
        the book; the model is one RK4 interval of [f; L] (discrete), or the ODE itself,
        which do-mpc discretises by orthogonal collocation (its default).
        """
        model = do_mpc.model.Model("continuous" if collocation else "discrete")
        s = model.set_variable("_x", "s", shape=(4, 1))     # x, y, theta and z = int L dt
        u = model.set_variable("_u", "u", shape=(2, 1))

        def rhs(state):
            return ca.vertcat(u[0] * ca.cos(state[2]), u[0] * ca.sin(state[2]), u[1],
                              state[0] ** 2 + state[1] ** 2 + state[2] ** 2)

        model.set_rhs("s", rhs(s) if collocation else rk4_step(rhs, s, T / N))
        model.setup()
        controller = do_mpc.controller.MPC(model)
        controller.settings.n_horizon = N
        controller.settings.t_step = T / N
        controller.settings.store_full_solution = True
        controller.settings.supress_ipopt_output()
        controller.settings.nlpsol_opts["ipopt.max_iter"] = MAX_ITER
        controller.settings.nlpsol_opts["record_time"] = True     # the solver's own time
        controller.set_objective(lterm=ca.DM(0.0),
                                 mterm=s[3] + _W(s[0], s[1], s[2], ca.sqrt, ca.power))
        controller.set_rterm(u=0.0)
        controller.bounds["lower", "_u", "u"] = -U_BOUND
        controller.bounds["upper", "_u", "u"] = U_BOUND
        controller.setup()
        controller.x0 = np.r_[TEST_PROBLEM_Q0, 0.0].reshape(-1, 1)
        controller.set_initial_guess()
        states = np.c_[guess.q, guess.z]
        settings = controller.settings
        points = 1 + ((settings.collocation_deg + 1) * settings.collocation_ni if collocation
                      else 0)
        for k in range(N + 1):
            # the node of step k and, under collocation, the points of the interval before it
            for point in range(points):
                controller.opt_x_num["_x", k, 0, point] = states[k]
            if k < N:
                controller.opt_x_num["_u", k, 0] = guess.u[k]
        return controller

    controller, build = _timed(do_mpc_problem)
    _, wall = _timed(lambda: controller.make_step(np.r_[TEST_PROBLEM_Q0, 0.0].reshape(-1, 1)))
    stats = controller.solver_stats
    solve = float(stats.get("t_wall_total", wall))
    u = np.array([np.asarray(controller.opt_x_num["_u", k, 0]).ravel() for k in range(N)])
    end = np.asarray(controller.opt_x_num["_x", N, 0, -1]).ravel()
    reported = end[3] + _W(end[0], end[1], end[2], np.sqrt, np.power)
    settings = controller.settings
    if collocation:
        name = (f"orthogonal collocation ({settings.collocation_type}, degree "
                f"{settings.collocation_deg}), {N} intervals")
    else:
        name = f"discrete model: one RK4 step per interval, {N} intervals"
    return _result(f"do-mpc 5.1 ({'collocation' if collocation else 'RK4 model'} + IPOPT)",
                   guess, name, not collocation, u, reported, build + wall - solve, solve,
                   stats.get("iter_count", -1), stats.get("return_status", ""),
                   stats.get("success", False), do_mpc_problem)


def _gekko(guess: InitialGuess) -> PeerResult:
    from gekko import GEKKO

    def gekko_problem():
        """The test problem in GEKKO: simultaneous collocation, its bundled IPOPT.

        GEKKO holds an MV's first value (its current value, not a decision) over the first
        interval of the grid when NODES >= 3, so that the grid starts with a short step of
        GEKKO_FIRST_STEP s and the 100 intervals after it are all free.
        """
        m = GEKKO(remote=False)
        m.time = np.r_[0.0, GEKKO_FIRST_STEP, guess.t[1:]]
        x, y, theta = (m.Var(value=np.r_[guess.q[:1, i], guess.q[:, i]]) for i in range(3))
        # an MV's value at a time holds on the interval that starts there
        v = m.MV(value=np.r_[guess.u[:1, 0], guess.u[:, 0], guess.u[-1:, 0]],
                 lb=-U_BOUND, ub=U_BOUND)
        w = m.MV(value=np.r_[guess.u[:1, 1], guess.u[:, 1], guess.u[-1:, 1]],
                 lb=-U_BOUND, ub=U_BOUND)
        v.STATUS = w.STATUS = 1
        v.DCOST = w.DCOST = 0.0         # GEKKO penalises control moves by default
        z = m.Var(value=np.r_[guess.z[:1], guess.z])
        m.Equations([x.dt() == v * m.cos(theta), y.dt() == v * m.sin(theta), theta.dt() == w,
                     z.dt() == x**2 + y**2 + theta**2])
        last = np.zeros(N + 2)
        last[-1] = 1.0
        final = m.Param(value=last)
        m.Minimize(final * (z + _W(x, y, theta, m.sqrt, lambda a, b: a**b)))
        m.options.IMODE, m.options.SOLVER, m.options.NODES = 6, 3, 3
        m.options.MAX_ITER = MAX_ITER
        return m, v, w

    (m, v, w), build = _timed(gekko_problem)
    output = io.StringIO()
    start = time.perf_counter()
    with warnings.catch_warnings(), contextlib.redirect_stdout(output):
        warnings.simplefilter("ignore")
        try:
            # disp=True: the solver's own report is the only place that gives its iterations
            # and its time (GEKKO's options.ITERATIONS stays 0 under IPOPT)
            m.solve(disp=True)
            failed = ""
        except Exception as error:  # GEKKO raises a bare Exception when its solver fails
            failed = str(error).strip().splitlines()[0] if str(error).strip() else "failed"
    wall = time.perf_counter() - start
    report = output.getvalue()
    iterations = re.findall(r"Number of Iterations\.*:\s*(\d+)", report)
    seconds = re.findall(r"Total seconds in IPOPT\s*=\s*([0-9.eE+-]+)", report)
    exits = re.findall(r"EXIT:\s*(.+)", report)
    status = failed or (exits[-1].strip() if exits else f"APPSTATUS {m.options.APPSTATUS}")
    success = not failed and m.options.APPSTATUS == 1
    solve = float(seconds[-1]) if seconds else wall
    # the first step's control (the guess's, held) and the 100 free ones; the last is unused
    u = np.c_[v.value, w.value][:-1] if success else np.full((N + 1, 2), np.nan)
    result = _result("GEKKO 1.3 (collocation + IPOPT)", guess,
                     f"simultaneous collocation, {m.options.NODES} nodes per interval, "
                     f"{N} intervals (after a first step of {GEKKO_FIRST_STEP:g} s)", False, u,
                     m.options.OBJFCNVAL if success else math.nan, build + wall - solve, solve,
                     int(iterations[-1]) if iterations else -1, status, success,
                     gekko_problem, t=np.asarray(m.time, dtype=float))
    with contextlib.suppress(Exception):
        m.cleanup()
    return result


def _dymos(guess: InitialGuess, segments: int = DYMOS_SEGMENTS) -> PeerResult:
    import dymos as dm
    import openmdao.api as om

    def dymos_problem():
        """The test problem in dymos: Radau pseudospectral collocation, SciPy SLSQP."""
        def ode(num_nodes):
            return om.ExecComp(
                ["x_dot = v * cos(theta)", "y_dot = v * sin(theta)", "theta_dot = w",
                 "J_dot = x**2 + y**2 + theta**2"],
                shape=(num_nodes,), has_diag_partials=True)

        class Unicycle(om.Group):
            def initialize(self):
                self.options.declare("num_nodes", types=int)

            def setup(self):
                self.add_subsystem("ode", ode(self.options["num_nodes"]), promotes=["*"])

        phase = dm.Phase(ode_class=Unicycle,
                         transcription=dm.Radau(num_segments=segments, order=3))
        phase.set_time_options(fix_initial=True, fix_duration=True, duration_val=T)
        for name in ("x", "y", "theta", "J"):
            phase.add_state(name, rate_source=f"{name}_dot", fix_initial=True)
        for name in ("v", "w"):
            phase.add_control(name, lower=-U_BOUND, upper=U_BOUND, opt=True,
                              continuity=False, rate_continuity=False)
        smooth = "0.0000000001"  # ExecComp reads "1e-10" as a variable e
        phase.add_objective(f"cost = J + ((x**2 + y**2 + {smooth})**1.5 + (theta**2 + {smooth})"
                            f"**1.5) / 3 + (x**2 + y**2 + {smooth})**0.5 * theta**2", loc="final")
        problem = om.Problem()
        trajectory = dm.Trajectory()
        trajectory.add_phase("phase", phase)
        problem.model.add_subsystem("traj", trajectory)
        problem.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", maxiter=300, tol=1e-8,
                                                disp=False)
        problem.setup(force_alloc_complex=False)
        for name, values in zip(("x", "y", "theta", "J"), np.c_[guess.q, guess.z].T,
                                strict=True):
            phase.set_state_val(name, values, time_vals=guess.t)
        for name, values in zip(("v", "w"), np.r_[guess.u, guess.u[-1:]].T, strict=True):
            phase.set_control_val(name, values, time_vals=guess.t)
        problem.final_setup()
        return problem

    problem, build = _timed(dymos_problem)
    outcome, solve = _timed(problem.run_driver)  # a DriverResult (older OpenMDAO: True on failure)
    failed = not outcome.success if hasattr(outcome, "success") else bool(outcome)
    t_nodes = problem.get_val("traj.phase.timeseries.time").ravel()
    controls = np.c_[problem.get_val("traj.phase.timeseries.v").ravel(),
                     problem.get_val("traj.phase.timeseries.w").ravel()]
    # dymos' controls are polynomials on each segment through their values at the segment's
    # collocation nodes (the timeseries adds the segment's end node, where the polynomial is
    # extrapolated).  Each polynomial is sampled at the midpoints of the common intervals that
    # fall in its segment and held there: dymos' answer on the grid every tool is scored on.
    ends = np.flatnonzero(np.r_[t_nodes[1:] == t_nodes[:-1], True])
    midpoints = T / N * (np.arange(N) + 0.5)
    u = np.full((N, 2), np.nan)
    begin = 0
    for end in (int(e) for e in ends):
        nodes = slice(begin, end)      # the collocation nodes of one segment
        inside = (midpoints >= t_nodes[begin]) & (midpoints < t_nodes[end])
        for j in range(2):
            fit = np.polyfit(t_nodes[nodes], controls[nodes, j], end - begin - 1)
            u[inside, j] = np.polyval(fit, midpoints[inside])
        begin = end + 1
    iterations = int(getattr(problem.driver, "iter_count", -1))
    reported = float(np.ravel(list(problem.driver.get_objective_values().values())[0])[0])
    return _result("dymos 1.15 (Radau + SLSQP)", guess,
                   f"Radau collocation, {segments} segments x 3 nodes ({3 * segments} nodes)",
                   False, u, reported, build, solve, iterations,
                   "failed" if failed else "Optimization terminated successfully", not failed,
                   dymos_problem)


def _slsqp(guess: InitialGuess) -> PeerResult:
    from scipy.optimize import minimize

    def slsqp_problem():
        """The baseline: single shooting with SciPy's SLSQP, exact gradients from CasADi."""
        U = ca.SX.sym("U", 2, N)
        q, cost = ca.DM(TEST_PROBLEM_Q0), 0
        for k in range(N):
            def rhs(s, u=U[:, k]):
                return ca.vertcat(u[0] * ca.cos(s[2]), u[0] * ca.sin(s[2]), u[1],
                                  running_cost(s, None, ca))
            state = ca.vertcat(q, 0)
            state = rk4_step(rhs, state, T / N)
            q, cost = state[:3], cost + state[3]
        cost = cost + terminal_cost(q, ca, _SMOOTH)
        f = ca.Function("f", [ca.vec(U)], [cost, ca.gradient(cost, ca.vec(U))])

        def objective(u):
            value, gradient = f(u)
            return float(value), np.asarray(gradient).ravel()

        return objective

    objective, build = _timed(slsqp_problem)
    solution, solve = _timed(lambda: minimize(
        objective, guess.u.ravel(), jac=True, method="SLSQP",
        bounds=[(-U_BOUND, U_BOUND)] * (2 * N), options={"maxiter": 500, "ftol": 1e-10}))
    return _result("SciPy SLSQP (single shooting)", guess, f"single shooting, RK4, {N} intervals",
                   True, solution.x.reshape(N, 2), solution.fun, build, solve, solution.nit,
                   solution.message, solution.success, slsqp_problem)


#: The tools :func:`solve_test_problem` knows, by name: each takes an :class:`InitialGuess`.
TOOLS: dict[str, Callable[[InitialGuess], PeerResult]] = {
    "book-ipopt": functools.partial(_book, "ipopt"),
    "book-fatrop": functools.partial(_book, "fatrop"),
    "book-sqp": functools.partial(_book, "sqp"),
    "rockit": _rockit,
    "do-mpc": _do_mpc,
    "do-mpc-collocation": functools.partial(_do_mpc, collocation=True),
    "gekko": _gekko,
    "dymos": _dymos,
    "scipy-slsqp": _slsqp,
}


def solve_test_problem(tool: str, guess: str = "k_aux") -> PeerResult:
    """Solve the Chapter 5 test problem (5.7) with one tool from one guess and score it.

    Parameters
    ----------
    tool : str
        A key of :data:`TOOLS`.
    guess : {"zeros", "k_aux"}, default "k_aux"
        The initial guess (:func:`initial_guess`).

    Returns
    -------
    PeerResult

    Raises
    ------
    ValueError
        For an unknown tool or guess.
    ImportError
        When the tool is not installed.
    """
    if tool not in TOOLS:
        raise ValueError(f"tool must be one of {sorted(TOOLS)}; got {tool!r}")
    start = initial_guess(guess)
    # OpenMDAO writes reports and an output folder per problem: none, and not into the caller's
    # directory
    os.environ.setdefault("OPENMDAO_REPORTS", "0")
    os.environ.setdefault("OPENMDAO_WORKDIR", os.path.join(tempfile.gettempdir(), "thesislib-openmdao"))
    return TOOLS[tool](start)


def _solve_case(case: tuple[str, str]) -> PeerResult:
    return solve_test_problem(*case)


def compare(tools: Iterable[str] | None = None, guesses: Iterable[str] = GUESSES, *,
            n_jobs: int | None = None) -> list[PeerResult]:
    """Every tool from every guess, through :func:`thesislib.sweep.map`.

    The solves run in joblib's worker processes (one per core by default), each of which
    limits the BLAS libraries to its share of the cores: dense small-matrix solvers (SciPy's
    SLSQP, which also drives dymos) slow down by an order of magnitude when their BLAS threads
    contend with another process for the cores.  Every tool thus runs under the same
    condition, one core each.

    Parameters
    ----------
    tools : iterable of str, optional
        Keys of :data:`TOOLS` (default all).
    guesses : iterable of str, default GUESSES
    n_jobs : int, optional
        Worker processes (default one per core; 1 runs in this process, without the limit).

    Returns
    -------
    list of PeerResult
        Guess by guess, tool by tool.

    Raises
    ------
    ValueError
        For an unknown tool or guess.
    """
    tools = list(TOOLS if tools is None else tools)
    guesses = list(guesses)
    for tool in tools:
        if tool not in TOOLS:
            raise ValueError(f"tool must be one of {sorted(TOOLS)}; got {tool!r}")
    for guess in guesses:
        if guess not in GUESSES:
            raise ValueError(f"guess must be one of {GUESSES}; got {short(guess)}")
    return sweep.map(_solve_case, [(tool, guess) for guess in guesses for tool in tools],
                     n_jobs=n_jobs)


def _same_minimum(a: float, b: float) -> bool:
    return abs(a - b) <= SAME_MINIMUM * max(abs(a), abs(b))


def minima(results: Iterable[PeerResult]) -> dict[tuple[str, str], int]:
    """Which minimum each comparable solve reached, numbered by cost from each guess.

    The solves that start from one guess, solve the book's discretisation
    (``PeerResult.book_transcription``) and do not fail are sorted by their cost on the
    common yardstick; a cost more than :data:`SAME_MINIMUM` (relative) above the lowest of the
    current group opens the next group.  Group 1 is the lowest minimum found from that guess.

    Parameters
    ----------
    results : iterable of PeerResult

    Returns
    -------
    dict
        ``(tool, guess)`` to the group's number, for the comparable solves only.
    """
    groups: dict[tuple[str, str], int] = {}
    results = list(results)
    for guess in dict.fromkeys(r.guess for r in results):
        solved = sorted((r for r in results
                         if r.guess == guess and r.book_transcription and r.success),
                        key=lambda r: r.cost)
        number, lowest = 0, math.nan
        for r in solved:
            if not _same_minimum(r.cost, lowest):
                number, lowest = number + 1, r.cost
            groups[(r.tool, guess)] = number
    return groups


def speed_ranks(results: Iterable[PeerResult]) -> dict[tuple[str, str], int | str]:
    """Rank the solves by solve time, among those that can be compared.

    Two solves compare when they start from the same guess, solve the book's discretisation
    (``PeerResult.book_transcription``), do not fail (:attr:`PeerResult.failure`) and reach
    the same minimum (:func:`minima`): each such group is ranked on its own.  Every other
    solve gets the reason it is not ranked instead of a rank.

    Parameters
    ----------
    results : iterable of PeerResult

    Returns
    -------
    dict
        ``(tool, guess)`` to the rank within its group (1 the fastest) or the reason (a string).
    """
    results = list(results)
    groups = minima(results)
    ranks: dict[tuple[str, str], int | str] = {}
    for r in results:
        key = (r.tool, r.guess)
        if key in groups:
            peers = sorted((p for p in results if groups.get((p.tool, p.guess)) == groups[key]
                            and p.guess == r.guess), key=lambda p: p.solve_time)
            ranks[key] = peers.index(r) + 1
        elif r.failure:
            ranks[key] = f"failed ({r.failure})"
        else:
            ranks[key] = "another discretisation"
    return ranks


def fastest(results: Iterable[PeerResult], guess: str) -> PeerResult | None:
    """The fastest solve from ``guess`` in the largest group at one minimum (:func:`minima`).

    Among groups of equal size, the one at the lower minimum.

    Parameters
    ----------
    results : iterable of PeerResult
    guess : str

    Returns
    -------
    PeerResult or None
        None when no solve from that guess can be ranked.
    """
    results = [r for r in results if r.guess == guess]
    groups = minima(results)
    if not groups:
        return None
    sizes = {g: list(groups.values()).count(g) for g in set(groups.values())}
    largest = min(sizes, key=lambda g: (-sizes[g], g))
    return min((r for r in results if groups.get((r.tool, guess)) == largest),
               key=lambda r: r.solve_time)


class DoMPCOptimizer:
    """A do-mpc controller on the Chapter 6 open-loop problem, as an
    :class:`~thesislib.mpc.Optimizer` that :func:`~thesislib.mpc.run_mpc` can run.

    The model is the library's own RK4 interval of (6.1) (a discrete do-mpc model), the stage
    cost ``delta L`` at the sampling instants, the terminal cost W (6.9); do-mpc has no
    terminal constraint, so S (6.6) is missing from its problem.  IPOPT solves it,
    warm-started by do-mpc from its previous solution.

    Parameters
    ----------
    optimizer : SampledDataMPC
        The book's optimiser (:func:`thesislib.unicycle_mpc.stabilizer`) whose interval, horizon,
        bounds and design the do-mpc problem copies.

    Raises
    ------
    ValueError
        If ``optimizer`` is not a :class:`~thesislib.mpc.SampledDataMPC`, has no ``design`` (it does
        not come from the stabilising design), or its horizon is not a positive integer.
    """

    def __init__(self, optimizer):
        import do_mpc

        if not isinstance(optimizer, SampledDataMPC):
            raise ValueError(f"optimizer must be a SampledDataMPC; got {short(optimizer)}")
        design = getattr(optimizer, "design", None)
        if design is None:
            raise ValueError("optimizer must come from thesislib.unicycle_mpc.stabilizer (it has the "
                             "design)")
        self._book = optimizer
        self.delta, self.model = optimizer.delta, optimizer.model
        self.running_cost = optimizer.running_cost
        with _quiet():
            model = do_mpc.model.Model("discrete")
            q = model.set_variable("_x", "q", shape=(3, 1))
            u = model.set_variable("_u", "u", shape=(2, 1))
            model.set_rhs("q", optimizer.interval(q, u)[0])
            model.setup()
            controller = do_mpc.controller.MPC(model)
            controller.settings.n_horizon = positive_integer(optimizer.Np, "optimizer.Np")
            controller.settings.t_step = optimizer.delta
            controller.settings.store_full_solution = True
            controller.settings.supress_ipopt_output()
            controller.set_objective(lterm=optimizer.delta * running_cost(q, None, ca),
                                     mterm=design.terminal_cost(q, ca, 1e-10))
            controller.set_rterm(u=0.0)
            controller.bounds["lower", "_u", "u"] = optimizer.u_min.reshape(-1, 1)
            controller.bounds["upper", "_u", "u"] = optimizer.u_max.reshape(-1, 1)
            controller.setup()
        self._controller, self._started = controller, False

    def fallback_law(self, q) -> np.ndarray:
        """The book optimiser's fallback (k_aux).

        Parameters
        ----------
        q : numpy.ndarray, shape (3,)

        Returns
        -------
        numpy.ndarray, shape (2,)
        """
        return self._book.fallback_law(q)

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """One do-mpc step from ``q``.

        Parameters
        ----------
        t : float
            Time (s), a label.
        q : array_like, shape (3,)
            Measured state.
        previous : Plan, optional
            Ignored: do-mpc warm-starts itself from its last solution.

        Returns
        -------
        Plan

        Raises
        ------
        ValueError
            If ``q`` is not three finite numbers.  A solve that IPOPT does not finish is not an
            error: ``success`` of the plan is False.
        """
        q = real_array(q, "q", shape=(3,))
        controller = self._controller
        if not self._started:
            controller.x0 = q.reshape(-1, 1)
            controller.set_initial_guess()
            self._started = True
        start = time.perf_counter()
        with _quiet():
            controller.make_step(q.reshape(-1, 1))
        wall = time.perf_counter() - start
        stats = controller.solver_stats
        n = controller.settings.n_horizon
        u = np.array([np.asarray(controller.opt_x_num["_u", k, 0]).ravel() for k in range(n)])
        states = np.array([np.asarray(controller.opt_x_num["_x", k, 0, -1]).ravel()
                           for k in range(n + 1)])
        success = bool(stats.get("success", False))
        return Plan(u=u, control_horizon=n, q=states, cost=float(stats.get("f", np.nan))
                    if "f" in stats else float("nan"), status=str(stats.get("return_status", "")),
                    success=success, iterations=int(stats.get("iter_count", -1)),
                    solve_time=wall)
