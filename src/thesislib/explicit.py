"""Constrained LQR as a condensed QP (3.43), and its explicit piecewise-affine solution.

The finite-horizon problem (3.42)::

    minimise  sum_{k=0}^{N-1} (q_k' Q q_k + u_k' R u_k) + q_N' P q_N
    subject to q_{k+1} = A q_k + B u_k,  u_min <= u_k <= u_max,  x_min <= q_k <= x_max,
               D q_k <= d  (k = 1..N),

is condensed by eliminating the states, ``q_k = A^k q0 + sum_{j<k} A^{k-1-j} B u_j``, into::

    minimise  1/2 U' H U + q0' F U + 1/2 q0' Y q0   subject to  G U <= W + E q0.    (3.43)

Online, the QP is solved by DAQP (a dual active-set solver).  Offline, the same QP with ``q0``
as a parameter is a multiparametric QP whose solution is piecewise affine over a polyhedral
partition of the feasible parameters (Theorem 17, [BMDP02]).  It is computed by PPOPT with
its graph algorithm, GLPK for the linear sub-problems and DAQP for the quadratic ones.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import dataclass, field

import daqp
import numpy as np

from ._validate import positive_integer, real_array, short
from .lqr import check_lq

__all__ = [
    "CondensedQP",
    "condensed_qp",
    "OnlineSolution",
    "solve_online",
    "InfeasibleStateError",
    "PiecewiseAffineLaw",
    "solve_explicit",
    "agreement",
]


@dataclass(frozen=True)
class CondensedQP:
    """The matrices of (3.43) and the problem they came from.

    ``m`` inputs over ``N`` steps give ``N m`` decision variables ``U = (u_0, ..., u_{N-1})``:
    minimise ``1/2 U' H U + q0' F U + 1/2 q0' Y q0`` subject to ``G U <= W + E q0``.

    Attributes
    ----------
    H : numpy.ndarray, shape (N m, N m)
        Hessian, symmetric positive definite.
    F : numpy.ndarray, shape (n, N m)
        Cross term with the initial state.
    Y : numpy.ndarray, shape (n, n)
        Constant part of the cost.
    G, W, E : numpy.ndarray
        Constraint rows ``G U <= W + E q0`` (bounds on inputs and states, zones).
    Sx, Su : numpy.ndarray
        Prediction ``(q_1, ..., q_N) = Sx q0 + Su U``.
    n, m, N : int
        State and input dimensions and the number of steps.
    """

    H: np.ndarray
    F: np.ndarray
    Y: np.ndarray
    G: np.ndarray
    W: np.ndarray
    E: np.ndarray
    Sx: np.ndarray
    Su: np.ndarray
    n: int
    m: int
    N: int

    def cost(self, U, q0) -> float:
        """``1/2 U'HU + q0'FU + 1/2 q0'Yq0``, the cost of (3.42).

        Parameters
        ----------
        U : array_like, shape (N m,)
            Input sequence.
        q0 : array_like, shape (n,)
            Initial state.

        Returns
        -------
        float
        """
        U, q0 = np.asarray(U, dtype=float), np.asarray(q0, dtype=float)
        return float(0.5 * U @ self.H @ U + q0 @ self.F @ U + 0.5 * q0 @ self.Y @ q0)

    def feasible(self, U, q0, tol: float = 1e-8) -> bool:
        """Whether ``U`` satisfies ``G U <= W + E q0``.

        Parameters
        ----------
        U : array_like, shape (N m,)
            Input sequence.
        q0 : array_like, shape (n,)
            Initial state.
        tol : float, default 1e-8
            Slack allowed on every row.

        Returns
        -------
        bool
        """
        return bool(np.all(self.G @ U <= self.W + self.E @ q0 + tol))


def condensed_qp(A, B, Q, R, N: int, P=None, u_min=None, u_max=None, x_min=None, x_max=None,
                 D=None, d=None) -> CondensedQP:
    """Build (3.43) for the constrained LQR (3.42).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Discrete dynamics ``q_{k+1} = A q_k + B u_k``.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite.
    N : int
        Number of steps.
    P : array_like, shape (n, n), optional
        Terminal weight; defaults to ``Q`` as in (3.42).
    u_min, u_max : array_like, shape (m,), optional
        Input bounds; ``None`` or ``+-inf`` entries are dropped.
    x_min, x_max : array_like, shape (n,), optional
        State bounds on ``q_1, ..., q_N``; ``None`` or ``+-inf`` entries are dropped.
    D : array_like, shape (r, n), optional
    d : array_like, shape (r,), optional
        General polyhedral state constraints ``D q_k <= d`` (forbidden zones, Chapter 7).

    Returns
    -------
    CondensedQP

    Raises
    ------
    ValueError
        Naming the argument of a wrong shape, a non-finite entry or a lower bound above its
        upper bound; or for an ``N`` whose dense matrices would exceed ``2**25`` entries
        (256 MiB each), ``(max(n, m) N)^2``.
    """
    A, B, Q, R = check_lq(A, B, Q, R)
    n, m = B.shape
    N = positive_integer(N, "N")
    largest = (max(n, m) * N) ** 2          # entries of the largest dense block (Qbar, H)
    if largest > _MAX_DENSE_ENTRIES:
        raise ValueError(f"N={N} steps make dense matrices of ({max(n, m)} N)^2 = {largest:.3g} "
                         f"entries, above the {_MAX_DENSE_ENTRIES:.3g} (256 MiB) the condensed "
                         f"form allows: use N <= {math.isqrt(_MAX_DENSE_ENTRIES) // max(n, m)}")
    P = Q if P is None else check_lq(A, B, P, q_name="P")[2]
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Sx = np.vstack(powers[1:])
    Su = np.zeros((n * N, m * N))
    for k in range(1, N + 1):
        for j in range(k):
            Su[(k - 1) * n:k * n, j * m:(j + 1) * m] = powers[k - 1 - j] @ B
    Qbar = np.kron(np.eye(N), Q)
    Qbar[-n:, -n:] = P
    Rbar = np.kron(np.eye(N), R)
    H = 2 * (Su.T @ Qbar @ Su + Rbar)
    F = 2 * Sx.T @ Qbar @ Su
    Y = 2 * (Q + Sx.T @ Qbar @ Sx)

    rows_G, rows_W, rows_E = [], [], []

    def add(G_rows, W_rows, E_rows):
        keep = np.isfinite(W_rows)
        rows_G.append(G_rows[keep])
        rows_W.append(W_rows[keep])
        rows_E.append(E_rows[keep])

    zeros_u = np.zeros((N * m, n))
    for low, high, size, name in ((u_min, u_max, m, "u"), (x_min, x_max, n, "x")):
        if low is not None and high is not None and np.any(
                _vector(low, size, f"{name}_min") > _vector(high, size, f"{name}_max")):
            raise ValueError(f"{name}_min must not exceed {name}_max")
    for bound, size, name in ((u_min, m, "u_min"), (x_min, n, "x_min")):
        if bound is not None and np.any(_vector(bound, size, name) == np.inf):
            raise ValueError(f"{name} must not be +inf (no value would satisfy it)")
    for bound, size, name in ((u_max, m, "u_max"), (x_max, n, "x_max")):
        if bound is not None and np.any(_vector(bound, size, name) == -np.inf):
            raise ValueError(f"{name} must not be -inf (no value would satisfy it)")
    if u_max is not None:
        add(np.eye(N * m), np.tile(_vector(u_max, m, "u_max"), N), zeros_u)
    if u_min is not None:
        add(-np.eye(N * m), -np.tile(_vector(u_min, m, "u_min"), N), zeros_u)
    if x_max is not None:
        add(Su, np.tile(_vector(x_max, n, "x_max"), N), -Sx)
    if x_min is not None:
        add(-Su, -np.tile(_vector(x_min, n, "x_min"), N), Sx)
    if (D is None) != (d is None):
        raise ValueError("D and d must be given together")
    if D is not None:
        D = np.atleast_2d(real_array(D, "D"))
        d = real_array(d, "d", finite=False).ravel()
        if D.shape[1] != n or D.shape[0] != d.size:
            raise ValueError(f"D must have {n} columns and one row per entry of d")
        if np.any(d == -np.inf):
            raise ValueError("d must not be -inf (the constraint D q <= d could never hold)")
        DN = np.kron(np.eye(N), D)
        add(DN @ Su, np.tile(d, N), -DN @ Sx)
    if rows_G:
        G, W, E = np.vstack(rows_G), np.concatenate(rows_W), np.vstack(rows_E)
    else:
        G, W, E = np.zeros((0, N * m)), np.zeros(0), np.zeros((0, n))
    return CondensedQP(H=0.5 * (H + H.T), F=F, Y=0.5 * (Y + Y.T), G=G, W=W, E=E, Sx=Sx, Su=Su,
                       n=n, m=m, N=N)


#: The largest dense matrix :func:`condensed_qp` builds, in entries (256 MiB of floats).
_MAX_DENSE_ENTRIES = 2**25


def _vector(value, size, name):
    array = real_array(value, name, finite=False).ravel()
    if array.size == 1:
        array = np.full(size, float(array[0]))
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} entries (or one)")
    return array


@dataclass(frozen=True)
class OnlineSolution:
    """Result of one online QP solve, from :func:`solve_online`.

    Attributes
    ----------
    U : numpy.ndarray, shape (N m,)
        The optimal input sequence (meaningless when ``success`` is False).
    cost : float
        Its cost; NaN when ``success`` is False.
    exitflag : int
        DAQP's exit flag (1 is optimal).
    success : bool
        Whether DAQP found the optimum; False when the QP is infeasible.
    iterations : int
        DAQP iterations.
    """

    U: np.ndarray
    cost: float
    exitflag: int
    success: bool
    iterations: int


def solve_online(qp: CondensedQP, q0) -> OnlineSolution:
    """Solve (3.43) for one initial state with DAQP.

    Parameters
    ----------
    qp : CondensedQP
        The problem.
    q0 : array_like, shape (n,)
        Initial state.

    Returns
    -------
    OnlineSolution
        ``success`` is False if the QP is infeasible at ``q0``.

    Raises
    ------
    ValueError
        If ``qp`` is not a :class:`CondensedQP` or ``q0`` not ``n`` finite numbers.  An infeasible
        QP is not an error: ``success`` is False.
    """
    if not isinstance(qp, CondensedQP):
        raise ValueError(f"qp must be a CondensedQP (from condensed_qp); got {short(qp)}")
    q0 = real_array(q0, "q0", shape=(qp.n,))
    f = qp.F.T @ q0
    upper = qp.W + qp.E @ q0
    lower = np.full_like(upper, -1e30)
    sense = np.zeros(upper.size, dtype=np.int32)
    x, _, exitflag, info = daqp.solve(qp.H, f, qp.G, upper, lower, sense)
    U = np.asarray(x, dtype=float)
    success = exitflag == 1
    cost = qp.cost(U, q0) if success else np.nan
    return OnlineSolution(U=U, cost=cost, exitflag=int(exitflag), success=success,
                          iterations=int(info.get("iterations", 0)))


class InfeasibleStateError(ValueError):
    """Raised by :meth:`PiecewiseAffineLaw.evaluate` for a state outside the feasible set.

    Outside the partition the constrained problem (3.42) has no solution at all (or the state
    lies outside the parameter box the law was computed for), so there is no control to give.
    """


@dataclass(frozen=True)
class PiecewiseAffineLaw:
    """The explicit solution ``U*(q) = F_k q + G_k`` on regions ``{q : E_k q <= f_k}``.

    Point location stacks the inequalities of all regions into one matrix, so locating one
    state is one matrix-vector product and locating many is one matrix-matrix product.

    Attributes
    ----------
    gains : numpy.ndarray, shape (regions, N m, n)
        ``F_k``.
    offsets : numpy.ndarray, shape (regions, N m)
        ``G_k``.
    inequalities : numpy.ndarray, shape (rows, n)
    bounds : numpy.ndarray, shape (rows,)
        The stacked region inequalities ``E_k q <= f_k``.
    starts : numpy.ndarray, shape (regions,)
        First row of each region in the stacked inequalities.
    m : int
        Number of inputs (the first ``m`` entries of ``U*`` are the control to apply).
    offline_time : float
        Wall time (s) of the multiparametric solve.
    tolerance : float, default 1e-7
        Slack of the point-location test.
    parameter_box : tuple, optional
        ``(parameter_min, parameter_max)`` the law was computed for.
    """

    gains: np.ndarray
    offsets: np.ndarray
    inequalities: np.ndarray
    bounds: np.ndarray
    starts: np.ndarray
    m: int
    offline_time: float
    tolerance: float = 1e-7
    parameter_box: tuple | None = field(default=None, repr=False)

    @property
    def region_count(self) -> int:
        """Number of polyhedral regions of the partition."""
        return int(self.gains.shape[0])

    def region(self, k: int):
        """The inequalities of one region.

        Parameters
        ----------
        k : int
            Region index, ``0 <= k < region_count``.

        Returns
        -------
        E : numpy.ndarray, shape (rows, n)
        f : numpy.ndarray, shape (rows,)
            The region is ``{q : E q <= f}``.

        Raises
        ------
        ValueError
            If ``k`` is not an integer in ``0..region_count - 1``.
        """
        k = self._index(k, "k")
        stop = self.starts[k + 1] if k + 1 < len(self.starts) else len(self.bounds)
        return self.inequalities[self.starts[k]:stop], self.bounds[self.starts[k]:stop]

    def region_vertices(self, k: int) -> np.ndarray:
        """Vertices of one region (a polytope in the parameter box), in angular order (2-D).

        Uses the Chebyshev centre (a linear programme) as interior point and SciPy's
        half-space intersection.

        Parameters
        ----------
        k : int
            Region index.

        Returns
        -------
        numpy.ndarray, shape (V, 2)
            Empty when the region has no interior.

        Raises
        ------
        ValueError
            If ``k`` is not an integer in ``0..region_count - 1``.
        """
        from scipy.optimize import linprog
        from scipy.spatial import HalfspaceIntersection

        E, f = self.region(k)
        norms = np.linalg.norm(E, axis=1)
        n = E.shape[1]
        lp = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.column_stack([E, norms]), b_ub=f,
                     bounds=[(None, None)] * n + [(0, None)])
        if not lp.success or lp.x[-1] <= 1e-12:
            return np.zeros((0, n))
        centre = lp.x[:n]
        vertices = HalfspaceIntersection(np.column_stack([E, -f]), centre).intersections
        if n == 2:
            angles = np.arctan2(*(vertices - centre).T[::-1])
            vertices = vertices[np.argsort(angles)]
        return vertices

    def locate_many(self, states) -> np.ndarray:
        """Region index of each state.

        Parameters
        ----------
        states : array_like, shape (K, n)

        Returns
        -------
        numpy.ndarray of int, shape (K,)
            ``-1`` where no region contains the state.
        """
        X = np.atleast_2d(np.asarray(states, dtype=float))
        violation = X @ self.inequalities.T - self.bounds
        worst = np.maximum.reduceat(violation, self.starts, axis=1)
        inside = worst <= self.tolerance
        index = np.argmax(inside, axis=1)
        return np.where(inside.any(axis=1), index, -1)

    def locate(self, q, hint: int | None = None) -> int:
        """Region index of one state.

        Parameters
        ----------
        q : array_like, shape (n,)
        hint : int, optional
            A region to try first (in a closed loop, the previous step's region): if it contains
            ``q`` no other region is looked at.

        Returns
        -------
        int
            ``-1`` outside the partition.

        Raises
        ------
        ValueError
            If ``q`` is not ``n`` finite numbers, or ``hint`` (when given) not a region index.
        """
        q = real_array(q, "q", shape=(self.inequalities.shape[1],))
        if hint is not None:
            hint = self._index(hint, "hint")
            E, f = self.region(hint)
            if np.all(E @ q <= f + self.tolerance):
                return int(hint)
        violation = self.inequalities @ q - self.bounds
        inside = np.maximum.reduceat(violation, self.starts) <= self.tolerance
        k = int(np.argmax(inside))
        return k if inside[k] else -1

    def _index(self, k, name: str) -> int:
        if isinstance(k, bool | np.bool_) or not isinstance(k, int | np.integer):
            raise ValueError(f"{name} must be a region index (an integer); got {short(k)}")
        if not 0 <= k < self.region_count:
            raise ValueError(f"{name} must lie in 0..{self.region_count - 1}; got {k}")
        return int(k)

    def evaluate(self, q) -> np.ndarray:
        """The optimal sequence ``U*(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        numpy.ndarray, shape (N m,)

        Raises
        ------
        InfeasibleStateError
            If ``q`` lies in no region: (3.42) is infeasible there, or ``q`` is outside the
            parameter box the law was computed for.
        """
        q = np.asarray(q, dtype=float)
        k = self.locate(q)
        if k < 0:
            raise InfeasibleStateError(
                f"state {q} lies outside the explicit law's feasible set: the constrained "
                "problem has no solution there (or the state is outside the parameter box)")
        return self.gains[k] @ q + self.offsets[k]

    def control(self, q) -> np.ndarray:
        """The first input ``u_0 = [I 0 ... 0] U*(q)`` (the receding-horizon control law).

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        numpy.ndarray, shape (m,)

        Raises
        ------
        InfeasibleStateError
            As :meth:`evaluate`.
        """
        return self.evaluate(q)[: self.m]

    def nearest_region(self, q) -> int:
        """The region whose inequalities ``q`` violates least (``locate`` if ``q`` is inside).

        Outside the feasible set no region contains ``q``; a run-time fallback can use the
        affine law of this region and saturate it (what :mod:`thesislib.formation` does and
        records).

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        int

        Raises
        ------
        ValueError
            If ``q`` is not ``n`` finite numbers (a NaN state has no nearest region).
        """
        q = real_array(q, "q", shape=(self.inequalities.shape[1],))
        violation = self.inequalities @ q - self.bounds
        worst = np.maximum.reduceat(violation, self.starts)
        return int(np.argmin(worst))

    def slice(self, fixed: dict) -> PiecewiseAffineLaw:
        """The law restricted to the affine slice where some parameters are held.

        A law over the remaining parameters, for plotting 2-D cuts of a 3-D partition (Figure
        7.3).  Regions that miss the slice keep empty inequality sets and give no vertices.

        Parameters
        ----------
        fixed : dict of int to float
            Parameter index to held value.

        Returns
        -------
        PiecewiseAffineLaw

        Raises
        ------
        ValueError
            If ``fixed`` is empty or holds an index that is not an integer in ``0..n - 1``.
        """
        if not fixed:
            raise ValueError("fixed must name at least one parameter index")
        n = self.inequalities.shape[1]
        if any(int(i) != i or not 0 <= i < n for i in fixed):
            raise ValueError(f"fixed indices must lie in 0..{n - 1}; got {sorted(fixed)}")
        held = np.array(sorted(fixed), dtype=int)
        values = np.array([float(fixed[i]) for i in held])
        free = np.array([i for i in range(n) if i not in set(held.tolist())], dtype=int)
        box = None
        if self.parameter_box is not None:
            box = (self.parameter_box[0][free], self.parameter_box[1][free])
        return PiecewiseAffineLaw(
            gains=self.gains[:, :, free], offsets=self.offsets + self.gains[:, :, held] @ values,
            inequalities=self.inequalities[:, free],
            bounds=self.bounds - self.inequalities[:, held] @ values, starts=self.starts,
            m=self.m, offline_time=self.offline_time, tolerance=self.tolerance,
            parameter_box=box)

    def evaluate_many(self, states):
        """``U*`` for many states at once.

        Parameters
        ----------
        states : array_like, shape (K, n)

        Returns
        -------
        U : numpy.ndarray, shape (K, N m)
            NaN in rows outside the partition.
        inside : numpy.ndarray of bool, shape (K,)
        """
        X = np.atleast_2d(np.asarray(states, dtype=float))
        k = self.locate_many(X)
        inside = k >= 0
        U = np.full((X.shape[0], self.gains.shape[1]), np.nan)
        kk = k[inside]
        U[inside] = np.einsum("kij,kj->ki", self.gains[kk], X[inside]) + self.offsets[kk]
        return U, inside


def solve_explicit(qp: CondensedQP, parameter_min, parameter_max,
                   algorithm: str = "graph") -> PiecewiseAffineLaw:
    """Solve (3.43) as a multiparametric QP over the box ``parameter_min <= q0 <= parameter_max``.

    Uses PPOPT (``algorithm`` is one of its mpQP algorithms: "graph", "combinatorial",
    "geometric"); the time it takes is stored in ``offline_time``.  The regions are returned in
    a deterministic order (sorted by their sets of active constraints).  A problem without
    constraints has one region, the box, holding the unconstrained optimiser
    ``U* = -H^{-1} F' q0`` (the LQR law).

    Parameters
    ----------
    qp : CondensedQP
        The problem, with ``q0`` as its parameter.
    parameter_min, parameter_max : array_like, shape (n,)
        The box of initial states, finite, ``parameter_min < parameter_max``.
    algorithm : {"graph", "combinatorial", "geometric"}, default "graph"
        PPOPT's mpQP algorithm.

    Returns
    -------
    PiecewiseAffineLaw

    Raises
    ------
    ValueError
        If ``qp`` is not a :class:`CondensedQP`; for a bad box (not ``n`` finite entries, or one
        lower bound not below its upper) or an algorithm PPOPT does not know; and when the
        constraints leave no feasible parameter in the box (an infeasible box, forbidden zone or
        bound), said as "infeasible".

    Examples
    --------
    The double integrator sampled at 0.1 s, three steps, ``|u| <= 1``, over the box
    ``[-3, 3]^2`` of initial states; the law agrees with the online QP:

    >>> A, B = [[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]]
    >>> qp = condensed_qp(A, B, np.eye(2), [[0.1]], N=3, u_min=[-1.0], u_max=[1.0])
    >>> law = solve_explicit(qp, [-3.0, -3.0], [3.0, 3.0])
    >>> law.region_count
    7
    >>> q0 = np.array([2.5, 1.0])
    >>> law.control(q0)             # the bound is active here
    array([-1.])
    >>> bool(np.allclose(law.evaluate(q0), solve_online(qp, q0).U, atol=1e-9))
    True
    """
    from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp
    from ppopt.mpqp_program import MPQP_Program
    from ppopt.solver import Solver

    if not isinstance(qp, CondensedQP):
        raise ValueError(f"qp must be a CondensedQP (from condensed_qp); got {short(qp)}")
    lo = real_array(parameter_min, "parameter_min").ravel()
    hi = real_array(parameter_max, "parameter_max").ravel()
    lo = np.full(qp.n, lo[0]) if lo.size == 1 else lo
    hi = np.full(qp.n, hi[0]) if hi.size == 1 else hi
    if lo.shape != (qp.n,) or hi.shape != (qp.n,):
        raise ValueError(f"parameter_min and parameter_max must have {qp.n} entries (or one)")
    if np.any(lo >= hi):
        raise ValueError("parameter_min must be below parameter_max in every entry")
    try:
        chosen = mpqp_algorithm[algorithm]
    except (KeyError, TypeError):
        raise ValueError(f"algorithm must be a PPOPT mpQP algorithm name; got {algorithm!r}") from None
    A_t = np.vstack([np.eye(qp.n), -np.eye(qp.n)])
    b_t = np.r_[hi, -lo]
    start = time.perf_counter()
    if qp.G.shape[0] == 0:
        gain = -np.linalg.solve(qp.H, qp.F.T)
        return PiecewiseAffineLaw(
            gains=gain[None], offsets=np.zeros((1, qp.H.shape[0])), inequalities=A_t, bounds=b_t,
            starts=np.array([0]), m=qp.m, offline_time=time.perf_counter() - start,
            parameter_box=(lo, hi))
    if not _feasible_somewhere(qp, A_t, b_t):
        raise ValueError("the constrained problem is infeasible for every parameter in the box "
                         "[parameter_min, parameter_max]: check the bounds, the box (7.25) and the "
                         "forbidden zones (D, d)")
    with contextlib.redirect_stdout(io.StringIO()):  # PPOPT prints progress and licence notes
        program = MPQP_Program(qp.G, qp.W.reshape(-1, 1), np.zeros((qp.H.shape[0], 1)), qp.F.T,
                               qp.H, A_t, b_t.reshape(-1, 1), qp.E,
                               solver=Solver({"lp": "glpk", "qp": "daqp"}))
        solution = solve_mpqp(program, chosen)
    offline_time = time.perf_counter() - start
    regions = sorted(solution.critical_regions,
                     key=lambda cr: (len(cr.active_set), tuple(int(i) for i in cr.active_set)))
    if not regions:
        raise ValueError("the constrained problem is infeasible on the parameter box (PPOPT "
                         "returned no critical region)")
    gains = np.array([cr.A for cr in regions])
    offsets = np.array([np.ravel(cr.b) for cr in regions])
    blocks = [np.asarray(cr.E) for cr in regions]
    starts = np.cumsum([0] + [b.shape[0] for b in blocks[:-1]])
    return PiecewiseAffineLaw(
        gains=gains, offsets=offsets, inequalities=np.vstack(blocks),
        bounds=np.concatenate([np.ravel(cr.f) for cr in regions]), starts=starts, m=qp.m,
        offline_time=offline_time, parameter_box=(lo, hi))


def _feasible_somewhere(qp: CondensedQP, A_t, b_t) -> bool:
    """Whether some parameter of the box and some U satisfy G U <= W + E q0 (one LP)."""
    from scipy.optimize import linprog

    nU = qp.H.shape[0]
    A_ub = np.vstack([np.hstack([qp.G, -qp.E]), np.hstack([np.zeros((A_t.shape[0], nU)), A_t])])
    b_ub = np.r_[qp.W, b_t]
    lp = linprog(np.zeros(nU + qp.n), A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * (nU + qp.n),
                 method="highs")
    return bool(lp.status == 0)


def agreement(law: PiecewiseAffineLaw, qp: CondensedQP, states) -> dict:
    """Compare the explicit law with the online QP at the given states.

    Parameters
    ----------
    law : PiecewiseAffineLaw
    qp : CondensedQP
        The problem the law was computed for.
    states : array_like, shape (K, n)
        Initial states.

    Returns
    -------
    dict
        ``max_difference``: the largest difference of ``U*`` where both give a solution;
        ``compared``: how many states that is; ``disagreements``: states where exactly one of
        them gives a solution.

    Raises
    ------
    ValueError
        If ``qp`` is not a :class:`CondensedQP` or a state is not ``n`` finite numbers (as
        :func:`solve_online`).
    """
    U_explicit, inside = law.evaluate_many(states)
    worst, disagreements, compared = 0.0, 0, 0
    for q, U, ok in zip(np.atleast_2d(states), U_explicit, inside, strict=True):
        online = solve_online(qp, q)
        if online.success and ok:
            worst = max(worst, float(np.max(np.abs(U - online.U))))
            compared += 1
        elif online.success != ok:
            disagreements += 1
    return {"max_difference": worst, "compared": compared, "disagreements": disagreements}
