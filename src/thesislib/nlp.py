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
failure in ``success`` (never by raising), so a loop can fall back on its own law.  The SQP
methods take the multipliers back as a dual initial guess.  IPOPT is warm-started in the
primal variables only, because on the MPC of Chapter 6 its multiplier warm start doubled the
iterations, and so is FATROP, whose CasADi interface (CasADi 3.8) hands FATROP a primal guess
only and lets it initialise its multipliers itself (the result does not depend on the dual
guess passed).

With ``jit=True`` the problem's functions (objective, constraints and their derivatives, the
ones the chosen solver evaluates) are written out as C by CasADi's code generator, compiled by
the system's C compiler into a shared library and loaded back, which makes every iteration
cheaper (``benchmarks/bench_mpc_vehicles.py`` measures by how much). A compiled library is kept
in :func:`compile_cache`, named by a hash of its C source, the compiler and its flags, so a
problem built again (in another process, or another session) is loaded instead of compiled
again. Before a cached library is loaded its bytes are checked against the SHA-256 recorded
when it was compiled (loading a damaged shared library can crash the process), and its problem
function against the symbolic one at a seeded point; a library that fails either check is
compiled again. Without a compiler, or if compiling fails, the solver falls back to CasADi's
virtual machine with a warning and says so in its ``compiled`` attribute. Problems meant to be
compiled are best written with MX symbols and calls of one small function per stage (as
:class:`thesislib.mpc.SampledDataMPC` does): the C source then holds that function once instead
of once per stage, and compiles much faster.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ._validate import positive_integer, positive_number, real_array, short

__all__ = ["SOLVERS", "NLPConstraints", "NLPSolution", "NLPSolver", "can_compile", "check_solver",
           "compile_cache"]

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

        Raises
        ------
        ValueError
            As :meth:`between` (with both bounds 0; never for a valid expression).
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

        Raises
        ------
        ValueError
            If ``bound`` is not a real number (NaN included), does not match the expression's
            entries, or is ``-inf`` (as :meth:`between`).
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

        Raises
        ------
        ValueError
            If a bound is not a real number (NaN included), does not match the expression's
            entries, or a lower bound exceeds its upper bound (no point could satisfy it), or
            ``lower = +inf`` or ``upper = -inf``.
        """
        column = ca.vec(expression)
        size = column.shape[0]
        bounds = []
        for name, value in (("lower", lower), ("upper", upper)):
            array = real_array(value, name, finite=False).ravel()
            if array.size not in (1, size):
                raise ValueError(f"{name} must be a scalar or one bound per entry ({size}); got "
                                 f"{array.size}")
            bounds.append(np.broadcast_to(array, (size,)))
        low, high = bounds
        if np.any(low > high) or np.any(low == np.inf) or np.any(high == -np.inf):
            k = int(np.argmax((low > high) | (low == np.inf) | (high == -np.inf)))
            raise ValueError(f"lower <= upper must be satisfiable: entry {k} has lower = "
                             f"{low[k]:g} and upper = {high[k]:g}")
        self._g.append(column)
        self._lower.extend(low.tolist())
        self._upper.extend(high.tolist())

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

    Notes
    -----
    Every solve evaluates the problem through one buffer of the solver's own, so an
    ``NLPSolver`` serves one thread at a time; build one per thread (processes, as
    :mod:`thesislib.sweep` uses, each build their own anyway).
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
        self.warm_duals = self.solver in ("sqp", "rti")
        solver_options = self._options(constraints, dict(options or {}))
        compiler = _c_compiler() if jit else None
        if jit and compiler is None:
            warnings.warn("jit=True but no C compiler (gcc, cc or clang) was found: the NLP "
                          "functions run in CasADi's virtual machine", stacklevel=2)
        plugin = _PLUGIN[self.solver]
        self.compiled = False
        if compiler is not None:
            try:
                self._function = _compiled_nlpsol(name, plugin, nlp, solver_options, compiler)
                self.compiled = True
            except (RuntimeError, OSError, subprocess.SubprocessError) as error:
                warnings.warn(f"compiling the NLP functions failed ({str(error)[:300]}); they "
                              "run in CasADi's virtual machine", stacklevel=2)
        if not self.compiled:
            self._function = ca.nlpsol(name, plugin, nlp, solver_options)
        n_p = int(nlp["p"].shape[0]) if "p" in nlp else 0
        # Where x0, p, lam_x0 and lam_g0 lie in the call's one input vector.
        offsets = np.cumsum([0, self.lbx.size, n_p, self.lbx.size, self.lbg.size]).tolist()
        self._slices = [slice(a, b) for a, b in itertools.pairwise(offsets)]
        self._call = self._with_bounds(name, offsets)
        # The call is evaluated through a buffer bound once to two arrays, which skips
        # converting NumPy arrays to CasADi and back at every solve.  An NLPSolver therefore
        # serves one thread at a time.
        self._bound = _BoundBuffer(self._call)

    def stats(self) -> dict:
        """CasADi's statistics of the last solve (iterations, status, time per function).

        Returns
        -------
        dict
        """
        return self._bound.buffer.stats()

    def _with_bounds(self, name: str, offsets: list[int]) -> ca.Function:
        """The solver with the bounds built in, one argument and one result,
        ``[x0; p; lam_x0; lam_g0] -> [x; f; lam_x; lam_g; violation; magnitude]``: every
        conversion of a NumPy array to CasADi has a fixed cost whatever its size, and NumPy
        work right after a solve runs on cold caches, so one call that does everything is
        measurably quicker than eight arguments and work on the results in Python.  It is
        evaluated through a CasADi buffer bound to two fixed arrays (no conversion at all)."""
        data = ca.MX.sym("data", offsets[-1])
        x0, p, lam_x0, lam_g0 = ca.vertsplit(data, offsets)
        out = self._function(x0=x0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                             ubg=self.ubg, lam_x0=lam_x0, lam_g0=lam_g0)
        x, g = out["x"], out["g"]
        # The largest violation of the bounds (zero if none), and a sum that is finite exactly
        # when x, f and g are (NaN and infinity propagate through it), computed with the solve
        # so that Python does no array work after it.
        violation = ca.mmax(ca.vertcat(0, self.lbx - x, x - self.ubx, self.lbg - g,
                                       g - self.ubg))
        magnitude = ca.sum1(ca.fabs(x)) + ca.fabs(out["f"]) + ca.sum1(ca.fabs(g))
        return ca.Function(f"{name}_call", [data],
                           [ca.vertcat(x, out["f"], out["lam_x"], out["lam_g"], violation,
                                       magnitude)])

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

        Raises
        ------
        ValueError
            If an argument has the wrong number of entries.
        """
        if lam_x0 is None or not self.warm_duals:
            lam_x0 = self._zero_x
        if lam_g0 is None or not self.warm_duals:
            lam_g0 = self._zero_g
        for name, part, value in zip(("x0", "p", "lam_x0", "lam_g0"), self._slices,
                                     (x0, p, lam_x0, lam_g0), strict=True):
            if np.size(value) != part.stop - part.start:
                raise ValueError(f"{name} must have {part.stop - part.start} entries; got "
                                 f"{np.size(value)}")
            self._bound.inputs[part] = np.ravel(value)
        start = time.perf_counter()
        self._bound.evaluate()
        result = self._bound.outputs.copy()
        solve_time = time.perf_counter() - start
        if self._bound.buffer.ret():
            raise RuntimeError(f"evaluating the {self.solver} solve failed (CasADi return code "
                               f"{self._bound.buffer.ret()})")
        stats = self._bound.buffer.stats()
        n_x = self.lbx.size
        x, lam_x, lam_g = result[:n_x], result[n_x + 1: 2 * n_x + 1], result[2 * n_x + 1: -2]
        f, infeasibility = float(result[n_x]), float(result[-2])
        finite = math.isfinite(float(result[-1]))
        status = str(stats.get("return_status", ""))
        success = bool(stats.get("success", False)) and finite
        if self.solver == "fatrop":  # FATROP reports a number; say what it means
            status = "Solve_Succeeded" if success else (
                f"fatrop return flag {status} after {stats.get('iter_count', '?')} iterations")
        if self.solver == "rti":
            success = success and infeasibility <= self.feasibility_tolerance
        iterations = int(stats.get("iter_count", stats.get("iterations", {}).get("sqp_iter", [0])[-1]
                                   if isinstance(stats.get("iterations"), dict) else 0))
        return NLPSolution(x=x, f=f, lam_x=lam_x, lam_g=lam_g, status=status, success=success,
                           iterations=iterations, solve_time=solve_time,
                           infeasibility=infeasibility)


_PLUGIN = {"ipopt": "ipopt", "fatrop": "fatrop", "sqp": "sqpmethod", "rti": "sqpmethod"}


class _BoundBuffer:
    """A CasADi buffer of a function of one dense vector to one dense vector, bound to two
    arrays of its own: write the input into ``inputs``, call ``evaluate()``, read ``outputs``.

    This skips the conversions of a NumPy argument to CasADi and of the result back, which
    cost a fixed 15 us or so each per call, more than a small function takes to evaluate.
    The arrays must stay the same objects (write into them, never rebind them), and one
    buffer serves one thread at a time.  The object keeps the CasADi buffer alive: the
    ``evaluate`` callable alone holds only a raw pointer to it.

    Parameters
    ----------
    function : casadi.Function
        One input and one output, both dense column vectors.

    Attributes
    ----------
    buffer : casadi.FunctionBuffer
        Its ``stats()`` and ``ret()`` describe the last evaluation.
    evaluate : callable
        ``evaluate()`` evaluates the function; CasADi errors are raised as ``RuntimeError``.
    inputs, outputs : numpy.ndarray
        The bound input and output arrays.
    """

    __slots__ = ("function", "buffer", "evaluate", "inputs", "outputs")

    def __init__(self, function: ca.Function):
        if function.n_in() != 1 or function.n_out() != 1:
            raise ValueError(f"function must have one input and one output; {function.name()} "
                             f"has {function.n_in()} and {function.n_out()}")
        if not (function.sparsity_in(0).is_dense() and function.sparsity_out(0).is_dense()
                and function.size2_in(0) == 1 and function.size2_out(0) == 1):
            raise ValueError(f"function {function.name()} must map a dense column to a dense "
                             "column")
        self.function = function
        self.inputs = np.zeros(function.size1_in(0))
        self.outputs = np.zeros(function.size1_out(0))
        self.buffer, self.evaluate = function.buffer()
        # CasADi's stubs ask for a byte size too; the binding takes it from the memoryview.
        self.buffer.set_arg(0, memoryview(self.inputs))   # type: ignore[call-arg, arg-type]
        self.buffer.set_res(0, memoryview(self.outputs))  # type: ignore[call-arg, arg-type]

    def __reduce__(self):
        # A buffer cannot be pickled or copied: a copy binds a new one to the same function.
        return (_BoundBuffer, (self.function,))


def _c_compiler() -> str | None:
    """The first C compiler on the PATH, or None."""
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def can_compile() -> bool:
    """Whether ``jit=True`` would compile: a C compiler (gcc, cc or clang) is on the PATH.

    Returns
    -------
    bool
    """
    return _c_compiler() is not None


#: Flags of the compiled NLP functions.  On the Chapter 6 MPC, measured once while choosing
#: them, -O2 and -O3 gave the same step times as -O1 (within the run-to-run spread) and took two
#: to three times as long to compile.
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")


def compile_cache() -> Path:
    """The directory that keeps compiled NLP functions between builds and sessions.

    ``$THESISLIB_CACHE_DIR`` if set, else ``thesislib`` under ``$XDG_CACHE_HOME`` (by default
    ``~/.cache``).  Deleting it is always safe: a missing library is compiled again.

    Returns
    -------
    pathlib.Path
    """
    explicit = os.environ.get("THESISLIB_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "thesislib"


def _compiled_nlpsol(name: str, plugin: str, nlp: dict, options: dict,
                     compiler: str) -> ca.Function:
    """``nlpsol`` whose functions are compiled C, from the cache when they were compiled before.

    The solver is first built in CasADi's virtual machine, which creates exactly the functions
    the plugin evaluates (``nlp_f``, ``nlp_jac_g``, ``nlp_hess_l``, ...); those and the problem
    itself are generated as one C file, compiled into a shared library named by the hash of
    the source and the compiler, and handed back to ``nlpsol``.
    """
    interpreted = ca.nlpsol(name, plugin, nlp, options)
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    oracle = interpreted.oracle()
    generator.add(oracle)
    for dependency in interpreted.get_function():
        generator.add(interpreted.get_function(dependency))
    source = generator.dump()
    key = hashlib.sha256("\n".join(
        [source, compiler, *COMPILE_FLAGS, ca.CasadiMeta.version()]).encode()).hexdigest()[:24]
    cache = compile_cache()
    cache.mkdir(parents=True, exist_ok=True)
    library = cache / f"{name}_{key}.so"
    for attempt in range(2):
        # A library is loaded only if its bytes are those written when it was compiled
        # (loading a damaged shared library can crash the process) and it computes what the
        # symbolic problem computes.
        if attempt or not _intact(library):
            _compile(source, library, compiler)
        if _intact(library) and _same_functions(oracle, library):
            return ca.nlpsol(name, plugin, str(library), options)
    raise RuntimeError(f"the compiled library {library} does not reproduce the NLP's functions")


def _digest(library: Path) -> Path:
    """The file that keeps the SHA-256 of ``library``'s bytes."""
    return library.with_name(library.name + ".sha256")


def _intact(library: Path) -> bool:
    """Whether ``library`` exists and its bytes hash to what :func:`_compile` recorded."""
    try:
        recorded = _digest(library).read_text().strip()
        return hashlib.sha256(library.read_bytes()).hexdigest() == recorded
    except OSError:
        return False


def _compile(source: str, library: Path, compiler: str) -> None:
    """Compile C ``source`` into the shared ``library``, atomically (another process may be
    compiling the same one)."""
    with tempfile.TemporaryDirectory(dir=library.parent) as scratch:
        c_file, output = Path(scratch) / "nlp.c", Path(scratch) / library.name
        c_file.write_text(source)
        subprocess.run([compiler, *COMPILE_FLAGS, str(c_file), "-o", str(output)], check=True,
                       capture_output=True, timeout=900)
        digest = Path(scratch) / "digest"
        digest.write_text(hashlib.sha256(output.read_bytes()).hexdigest())
        # The library first, its digest last: a library without its digest is never loaded.
        _digest(library).unlink(missing_ok=True)
        os.replace(output, library)
        os.replace(digest, _digest(library))


def _same_functions(oracle: ca.Function, library: Path) -> bool:
    """Whether the problem function in ``library`` has the oracle's inputs and gives its values
    at a seeded point (False also for a library that cannot be loaded)."""
    try:
        compiled = ca.external(oracle.name(), str(library))
    except RuntimeError:
        return False
    if (compiled.n_in(), compiled.n_out()) != (oracle.n_in(), oracle.n_out()) or any(
            compiled.sparsity_in(i) != oracle.sparsity_in(i) for i in range(oracle.n_in())):
        return False
    rng = np.random.default_rng(0)
    point = [ca.DM(oracle.sparsity_in(i), rng.uniform(-1.0, 1.0, oracle.sparsity_in(i).nnz()))
             for i in range(oracle.n_in())]
    for expected, got in zip(oracle.call(point), compiled.call(point), strict=True):
        want, have = np.array(ca.densify(expected)), np.array(ca.densify(got))
        if want.shape != have.shape or not np.allclose(want, have, rtol=1e-9, atol=1e-12,
                                                       equal_nan=True):
            return False
    return True
