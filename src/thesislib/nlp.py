"""Nonlinear programs of the library and the solvers that solve them.

Every optimal control problem of the book (the direct methods of Chapter 5, the MPC of
Chapters 4, 6 and 7) is one CasADi NLP

    minimise f(w, p)   subject to   lbx <= w <= ubx,   lbg <= g(w, p) <= ubg,

built once and solved many times for new parameters ``p`` (the measured state).  This module
gathers the constraints (:class:`NLPConstraints`) and wraps the solvers behind one call
(:class:`NLPSolver`), so that a problem can be handed to any of them by name:

``"ipopt"``
    The interior-point solver IPOPT with MUMPS, general sparse linear algebra.
``"fatrop"``
    FATROP, an interior-point solver that exploits the stage structure of an optimal control
    problem (a Riccati recursion instead of a sparse factorisation).  The decision variables
    must be ordered stage by stage, ``x_0, u_0, x_1, u_1, ..., x_N``, and the dynamics written
    as gap-closing constraints ``x_{k+1} - F(x_k, u_k) = 0``: CasADi then detects the
    structure (``structure_detection="auto"``).  :class:`thesislib.mpc.SampledDataMPC` lays
    its problem out so.
``"sqp"``
    CasADi's SQP method with the active-set QP solver qrqp, the exact Hessian of the
    Lagrangian (its negative eigenvalues clipped where it is indefinite) and a line search, iterated to
    convergence.
``"rti"``
    The real-time iteration: one step of the same SQP method per call, from the (shifted)
    previous solution.  The result is accepted only if it meets the constraints to
    ``feasibility_tolerance``.

Every solver returns the multipliers of its solution for the next warm start and reports
failure in ``success`` (never by raising), so a loop can fall back on its own law.  FATROP and
the SQP methods take the multipliers back as a dual initial guess; IPOPT is warm-started in
the primal variables only, because on the MPC of Chapter 6 its multiplier warm start doubled
the iterations (the benchmark ``benchmarks/bench_mpc_vehicles.py`` measures both).

With ``jit=True`` the problem's functions (objective, constraints and their derivatives) are
compiled to machine code by the system's C compiler when the solver is built, which takes a
few seconds and halves FATROP's time per iteration; without a compiler the solver falls back
to CasADi's virtual machine, with a warning, and says so in its ``compiled`` attribute.
"""

from __future__ import annotations

import shutil
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ._validate import positive_integer, positive_number, real_array, short

__all__ = ["SOLVERS", "NLPConstraints", "NLPSolution", "NLPSolver", "check_solver"]

#: The solvers :class:`NLPSolver` knows, by name.
SOLVERS = ("ipopt", "fatrop", "sqp", "rti")


def check_solver(solver) -> str:
    """The solver name, checked.

    Parameters
    ----------
    solver : str
        One of :data:`SOLVERS`.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For any other value, listing the valid names.
    """
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(map(repr, SOLVERS))}; "
                         f"got {short(solver)}")
    return solver


class NLPConstraints:
    """The constraints ``lbg <= g <= ubg`` of a CasADi NLP, gathered block by block.

    Every transcription of the library (the direct methods of :mod:`thesislib.ocp` and the
    MPC of :mod:`thesislib.mpc`) builds its NLP with it; ``equality`` records which rows are
    equalities, which FATROP's structure detection needs to know.
    """

    def __init__(self):
        self._g, self._lower, self._upper = [], [], []

    def equal(self, expression) -> None:
        """Add ``expression == 0``.

        Parameters
        ----------
        expression : casadi.MX or casadi.SX
            Any shape; every entry is constrained.
        """
        self.between(expression, 0.0, 0.0)

    def at_most(self, expression, bound=0.0) -> None:
        """Add ``expression <= bound``.

        Parameters
        ----------
        expression : casadi.MX or casadi.SX
            Any shape; every entry is constrained.
        bound : float or array_like, default 0.0
            A scalar or one bound per entry.
        """
        self.between(expression, -np.inf, bound)

    def between(self, expression, lower, upper) -> None:
        """Add ``lower <= expression <= upper``.

        Parameters
        ----------
        expression : casadi.MX or casadi.SX
            Any shape; every entry is constrained.
        lower, upper : float or array_like
            Scalars or one bound per entry.
        """
        column = ca.vec(expression)
        size = column.shape[0]
        self._g.append(column)
        self._lower.extend(np.broadcast_to(np.asarray(lower, dtype=float), (size,)).tolist())
        self._upper.extend(np.broadcast_to(np.asarray(upper, dtype=float), (size,)).tolist())

    @property
    def g(self):
        """All constraint expressions, stacked in the order they were added."""
        return ca.vertcat(*self._g) if self._g else ca.SX(0, 1)

    @property
    def lbg(self) -> np.ndarray:
        """Lower bounds of all constraints added, in order."""
        return np.array(self._lower)

    @property
    def ubg(self) -> np.ndarray:
        """Upper bounds of all constraints added, in order."""
        return np.array(self._upper)

    @property
    def equality(self) -> list[bool]:
        """Which rows are equalities (equal bounds), in order."""
        return [lo == up for lo, up in zip(self._lower, self._upper, strict=True)]

    def __len__(self) -> int:
        return len(self._lower)


@dataclass(frozen=True)
class NLPSolution:
    """One solve of an :class:`NLPSolver`.

    Attributes
    ----------
    x : numpy.ndarray
        The decision variables returned.
    f : float
        The objective there.
    lam_x, lam_g : numpy.ndarray
        Multipliers of the bounds and of the constraints (the dual warm start of the next
        solve).
    status : str
        The solver's own status text.
    success : bool
        Whether ``x`` is a solution: the solver converged (for ``"rti"``: its step succeeded
        and ``x`` meets the constraints to the solver's feasibility tolerance).
    iterations : int
        Iterations of the solver.
    solve_time : float
        Wall time of the call (s).
    infeasibility : float
        Largest violation of the bounds and constraints at ``x``.
    """

    x: np.ndarray
    f: float
    lam_x: np.ndarray = field(repr=False)
    lam_g: np.ndarray = field(repr=False)
    status: str
    success: bool
    iterations: int
    solve_time: float
    infeasibility: float


class NLPSolver:
    """A CasADi NLP with fixed bounds, built once for one solver and called with new data.

    Parameters
    ----------
    nlp : dict
        ``{"x": w, "p": p, "f": f, "g": g}`` of CasADi SX expressions.
    constraints : NLPConstraints
        The rows of ``g`` with their bounds (``g`` must be ``constraints.g``).
    lbx, ubx : array_like
        Bounds of the decision variables.
    solver : {"ipopt", "fatrop", "sqp", "rti"}, default "ipopt"
        See the module notes.
    tolerance : float, default 1e-8
        Convergence tolerance (IPOPT's and FATROP's ``tol``, SQP's ``tol_pr`` and ``tol_du``).
    max_iter : int, default 200
        Iteration limit (ignored by ``"rti"``, which takes one step).
    feasibility_tolerance : float, default 1e-6
        Largest constraint violation ``"rti"`` accepts.
    options : dict, optional
        Extra options of the solver itself (IPOPT's or FATROP's option names, or those of
        CasADi's ``sqpmethod``), e.g. ``{"mu_strategy": "monotone"}``.
    jit : bool, default False
        Compile the problem's functions with the system's C compiler (see the module notes).
    name : str, default "nlp"
        Name of the CasADi function.

    Attributes
    ----------
    compiled : bool
        Whether the functions were compiled (``jit=True`` and a compiler was found).
    warm_duals : bool
        Whether the solver is given the multipliers of the previous solution.

    Raises
    ------
    ValueError
        For an unknown solver, bad tolerances, or options that are not a dict.
    """

    def __init__(self, nlp: dict, constraints: NLPConstraints, lbx, ubx, *,
                 solver: str = "ipopt", tolerance: float = 1e-8, max_iter: int = 200,
                 feasibility_tolerance: float = 1e-6, options: dict | None = None,
                 jit: bool = False, name: str = "nlp"):
        self.solver = check_solver(solver)
        self.tolerance = positive_number(tolerance, "tolerance")
        self.max_iter = positive_integer(max_iter, "max_iter")
        self.feasibility_tolerance = positive_number(feasibility_tolerance,
                                                     "feasibility_tolerance")
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict of solver options; got {short(options)}")
        self.lbx = real_array(lbx, "lbx", finite=False).ravel()
        self.ubx = real_array(ubx, "ubx", finite=False).ravel()
        n_w = int(nlp["x"].shape[0])
        if self.lbx.shape != (n_w,) or self.ubx.shape != (n_w,):
            raise ValueError(f"lbx and ubx must have one entry per decision variable ({n_w})")
        if not isinstance(jit, bool):
            raise ValueError(f"jit must be True or False; got {short(jit)}")
        self.lbg, self.ubg = constraints.lbg, constraints.ubg
        self._zero_x, self._zero_g = np.zeros(self.lbx.size), np.zeros(self.lbg.size)
        self.warm_duals = self.solver != "ipopt"
        solver_options = self._options(constraints, dict(options or {}))
        compiler = _c_compiler() if jit else None
        if jit and compiler is None:
            warnings.warn("jit=True but no C compiler (gcc, cc or clang) was found: the NLP "
                          "functions run in CasADi's virtual machine", stacklevel=2)
        self.compiled = False
        if compiler is not None:
            try:
                self._function = ca.nlpsol(name, _PLUGIN[self.solver], nlp, {
                    **solver_options, "jit": True, "compiler": "shell",
                    "jit_options": {"compiler": compiler, "flags": ["-O1"], "verbose": False}})
                self.compiled = True
            except RuntimeError as error:
                warnings.warn(f"compiling the NLP functions failed ({str(error)[:200]}); they "
                              "run in CasADi's virtual machine", stacklevel=2)
        if not self.compiled:
            self._function = ca.nlpsol(name, _PLUGIN[self.solver], nlp, solver_options)

    def _options(self, constraints: NLPConstraints, extra: dict) -> dict[str, Any]:
        common: dict[str, Any] = {"print_time": False}
        if self.solver == "ipopt":
            inner = {"print_level": 0, "sb": "yes", "tol": self.tolerance,
                     "constr_viol_tol": self.tolerance, "max_iter": self.max_iter}
            inner.update(extra)
            return {**common, "ipopt": inner}
        if self.solver == "fatrop":
            inner = {"print_level": 0, "tol": self.tolerance, "max_iter": self.max_iter,
                     "mu_init": 1e-1}
            inner.update(extra)
            return {**common, "structure_detection": "auto", "equality": constraints.equality,
                    "fatrop": inner}
        one_step = self.solver == "rti"
        options: dict[str, Any] = {
            **common, "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                              "error_on_fail": False},
            "print_header": False, "print_iteration": False, "print_status": False,
            "hessian_approximation": "exact", "convexify_strategy": "eigen-clip",
            "max_iter": self.max_iter, "tol_pr": self.tolerance, "tol_du": self.tolerance,
            "error_on_fail": False,
        }
        if one_step:
            # Real-time iterations: at least one SQP step from the shifted previous solution,
            # and no more than it takes to be feasible (dual optimality is not waited for).
            options.update({"min_iter": 1, "tol_pr": self.feasibility_tolerance,
                            "tol_du": 1e10})
        options.update(extra)
        return options

    def __call__(self, x0, p, lam_x0=None, lam_g0=None) -> NLPSolution:
        """Solve from the primal (and dual) initial guess for the parameters ``p``.

        Parameters
        ----------
        x0 : array_like
            Initial guess of the decision variables.
        p : array_like
            The parameters.
        lam_x0, lam_g0 : array_like, optional
            Initial guess of the multipliers (zero by default).

        Returns
        -------
        NLPSolution
        """
        if lam_x0 is None or not self.warm_duals:
            lam_x0 = self._zero_x
        if lam_g0 is None or not self.warm_duals:
            lam_g0 = self._zero_g
        start = time.perf_counter()
        x, f, g, lam_x, lam_g, _ = self._function(x0, p, self.lbx, self.ubx, self.lbg, self.ubg,
                                                   lam_x0, lam_g0)
        solve_time = time.perf_counter() - start
        stats = self._function.stats()
        x, g = _vector(x), _vector(g)
        infeasibility = float(max(
            np.max(self.lbx - x, initial=0.0), np.max(x - self.ubx, initial=0.0),
            np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0)))
        finite = bool(np.all(np.isfinite(x)) and np.isfinite(float(f)))
        status = str(stats.get("return_status", ""))
        success = bool(stats.get("success", False)) and finite
        if self.solver == "fatrop":  # FATROP reports a number; say what it means
            status = "Solve_Succeeded" if success else (
                f"fatrop return flag {status} after {stats.get('iter_count', '?')} iterations")
        if self.solver == "rti":
            success = success and infeasibility <= self.feasibility_tolerance
        iterations = int(stats.get("iter_count", stats.get("iterations", {}).get("sqp_iter", [0])[-1]
                                   if isinstance(stats.get("iterations"), dict) else 0))
        return NLPSolution(x=x, f=float(f), lam_x=_vector(lam_x),
                           lam_g=_vector(lam_g), status=status, success=success,
                           iterations=iterations, solve_time=solve_time,
                           infeasibility=infeasibility)


_PLUGIN = {"ipopt": "ipopt", "fatrop": "fatrop", "sqp": "sqpmethod", "rti": "sqpmethod"}


def _vector(dm) -> np.ndarray:
    """A CasADi column as a NumPy vector (``elements`` is the fastest way out of a DM)."""
    return np.array(dm.elements())


def _c_compiler() -> str | None:
    """The first C compiler on the PATH, or None."""
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None
