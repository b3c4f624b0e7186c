"""Lyapunov's direct method, computed (Section 2.2 of the thesis, Theorems 4-7 and Lemma 11).

The thesis states the theorems (after [SL91]) and computes only the linear case (Theorem 9).
This module supplies what their hypotheses need on a nonlinear or time-varying system:

* :func:`lie_derivative` -- ``V' = dV/dt + grad V . f`` in SymPy, exactly;
* :func:`lyapunov_equation` -- the exact solution ``P`` of ``A^T P + P A = -Q`` (2.29);
* :func:`quadratic_certificate` -- a global sign certificate for a polynomial
  ``q^T H q + R(q)`` whose remainder ``R`` has one sign monomial by monomial (Theorem 5's
  "negative definite" and "radially unbounded");
* :func:`level_set_estimate` -- the ball where ``V' < 0`` (Theorem 4's ``B_R0``) and the largest
  sublevel set ``{V < c}`` inside ``{V' < 0}``, an estimate of the region of attraction
  (Corollary 8);
* :func:`attraction_test` -- simulations from given starts that say which converge and which
  escape, to check such an estimate;
* :func:`kanayama_law`, :func:`kanayama_lyapunov`, :func:`kanayama_bounds` and
  :func:`track_error_system` -- the tracking-error system (2.42) of Section 2.3.2 under the
  tracking law of [KKMN90], the Lyapunov function of Theorem 6 and Lemma 11 for it, and the
  bounds along a reference that these results need.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from ._validate import positive_integer, positive_number, real_array, real_number

__all__ = [
    "lie_derivative",
    "lyapunov_equation",
    "QuadraticCertificate",
    "quadratic_certificate",
    "RegionEstimate",
    "level_set_estimate",
    "AttractionResult",
    "attraction_test",
    "KanayamaGains",
    "kanayama_law",
    "kanayama_lyapunov",
    "TrackingBounds",
    "kanayama_bounds",
    "track_error_system",
]


def _states(states, name: str = "states") -> list[sp.Symbol]:
    if isinstance(states, sp.Symbol):
        states = [states]
    try:
        symbols = list(states)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of SymPy symbols; got {states!r}") from None
    if not symbols or not all(isinstance(s, sp.Symbol) for s in symbols):
        raise ValueError(f"{name} must be a non-empty sequence of SymPy symbols; got {states!r}")
    if len(set(symbols)) != len(symbols):
        raise ValueError(f"{name} must not repeat a symbol; got {symbols}")
    return symbols


def _expression(value, name: str) -> sp.Expr:
    try:
        expr = sp.sympify(value)
    except (sp.SympifyError, TypeError):
        raise ValueError(f"{name} must be a SymPy expression; got {value!r}") from None
    if not isinstance(expr, sp.Expr):
        raise ValueError(f"{name} must be a scalar SymPy expression; got {value!r}")
    return expr


def lie_derivative(V, f, states, t=None) -> sp.Expr:
    """Derivative of ``V`` along the solutions of ``q' = f(q, t)``: ``V' = dV/dt + grad V . f``.

    This is the :math:`\\dot V` of Theorems 4-6 and Lemma 11 (pp. 35-41).

    Parameters
    ----------
    V : sympy.Expr
        The candidate function ``V(q)`` or ``V(q, t)``.
    f : sequence of sympy.Expr
        The right-hand side, one component per state.
    states : sequence of sympy.Symbol
        The state symbols ``q``, in the order of ``f``.
    t : sympy.Symbol, optional
        The time symbol, for a time-varying ``V`` (its partial derivative is added).

    Returns
    -------
    sympy.Expr
        ``V'``, simplified.

    Raises
    ------
    ValueError
        If ``V`` is not a scalar expression, ``states`` not distinct symbols, ``f`` not one
        expression per state, or ``t`` not a symbol (or one of the states).
    """
    V = _expression(V, "V")
    q = _states(states)
    try:
        components = [_expression(c, "f") for c in (f if not isinstance(f, sp.Expr) else [f])]
    except TypeError:
        raise ValueError(f"f must be a sequence of SymPy expressions; got {f!r}") from None
    if len(components) != len(q):
        raise ValueError(f"f must have one component per state ({len(q)}); got {len(components)}")
    derivative = sum((sp.diff(V, s) * c for s, c in zip(q, components, strict=True)), sp.S.Zero)
    if t is not None:
        if not isinstance(t, sp.Symbol) or t in q:
            raise ValueError(f"t must be a SymPy symbol other than the states; got {t!r}")
        derivative += sp.diff(V, t)
    return sp.simplify(derivative)


def lyapunov_equation(A, Q=None) -> sp.Matrix:
    """Exact solution ``P`` of the Lyapunov equation ``A^T P + P A = -Q`` (2.29).

    Solved as a linear system in the entries of a symmetric ``P`` with SymPy, so that rational
    data give a rational ``P`` (Theorem 9: ``A`` is strictly stable if and only if ``P > 0``).

    Parameters
    ----------
    A : array_like or sympy.Matrix, shape (n, n)
        The system matrix (numbers; floats are converted to rationals).
    Q : array_like or sympy.Matrix, shape (n, n), optional
        A symmetric right-hand side; the identity by default (the thesis' choice, p. 39).

    Returns
    -------
    sympy.Matrix, shape (n, n)
        The symmetric ``P``.

    Raises
    ------
    ValueError
        If ``A`` is not square, ``Q`` not symmetric of the same size, an entry not a number, or
        the equation has no unique solution (two eigenvalues of ``A`` sum to zero).
    """
    try:
        A = sp.Matrix(A).applyfunc(sp.nsimplify)
    except (sp.SympifyError, TypeError, ValueError):
        raise ValueError(f"A must be a square matrix of numbers; got {A!r}") from None
    n = A.shape[0]
    if A.shape != (n, n) or n == 0 or not all(a.is_number and a.is_real for a in A):
        raise ValueError(f"A must be a non-empty square matrix of real numbers; got {A!r}")
    if Q is None:
        Q = sp.eye(n)
    try:
        Q = sp.Matrix(Q).applyfunc(sp.nsimplify)
    except (sp.SympifyError, TypeError, ValueError):
        raise ValueError(f"Q must be a square matrix of numbers; got {Q!r}") from None
    if Q.shape != (n, n) or not all(a.is_number and a.is_real for a in Q) or Q != Q.T:
        raise ValueError(f"Q must be a symmetric {n}x{n} matrix of real numbers; got {Q!r}")
    entries = sp.symbols(f"p0:{n * (n + 1) // 2}")
    P = sp.zeros(n, n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            P[i, j] = P[j, i] = entries[k]
            k += 1
    residual = A.T * P + P * A + Q
    equations = [residual[i, j] for i in range(n) for j in range(i, n)]
    matrix, rhs = sp.linear_eq_to_matrix(equations, entries)
    if matrix.rank() < len(entries):
        raise ValueError("A has two eigenvalues that sum to zero: the Lyapunov equation has no "
                         "unique solution")
    solution = matrix.LUsolve(rhs)
    return P.subs(dict(zip(entries, solution, strict=True)))


@dataclass(frozen=True)
class QuadraticCertificate:
    """``expr = q^T H q + R(q)``, with a sign of the remainder ``R`` proved monomial by monomial.

    Attributes
    ----------
    matrix : sympy.Matrix, shape (n, n)
        The symmetric ``H`` of the quadratic part.
    remainder : sympy.Expr
        ``R``, the terms of degree three and more.
    remainder_sign : int or None
        ``+1`` if every monomial of ``R`` has even exponents and a positive coefficient
        (so ``R >= 0``), ``-1`` for negative coefficients (``R <= 0``), ``0`` if ``R = 0``,
        ``None`` if no sign is proved this way.
    eigenvalues : tuple of float
        The eigenvalues of ``H``, ascending.
    """

    matrix: sp.Matrix
    remainder: sp.Expr
    remainder_sign: int | None
    eigenvalues: tuple[float, ...]

    @property
    def globally_positive_definite(self) -> bool:
        """``expr >= lambda_min(H) |q|^2 > 0`` for every ``q != 0``: ``H > 0`` and ``R >= 0``.

        Returns
        -------
        bool
        """
        return bool(self.matrix.is_positive_definite) and self.remainder_sign in (0, 1)

    @property
    def globally_negative_definite(self) -> bool:
        """``expr <= lambda_max(H) |q|^2 < 0`` for every ``q != 0``: ``H < 0`` and ``R <= 0``.

        Returns
        -------
        bool
        """
        return bool(self.matrix.is_negative_definite) and self.remainder_sign in (0, -1)

    @property
    def radially_unbounded(self) -> bool:
        """``expr -> infinity`` as ``|q| -> infinity``, from ``expr >= lambda_min(H) |q|^2``.

        Returns
        -------
        bool
            True when :attr:`globally_positive_definite` holds (a sufficient condition).
        """
        return self.globally_positive_definite


def quadratic_certificate(expr, states) -> QuadraticCertificate:
    """Split a polynomial into its quadratic part and a remainder of proved sign.

    If ``H`` is negative definite and ``R <= 0``, then ``expr <= lambda_max(H)|q|^2`` everywhere:
    ``expr`` is globally negative definite, as Theorem 5 (p. 35) asks of ``V'``.  If ``H > 0`` and
    ``R >= 0``, then ``expr >= lambda_min(H)|q|^2``: positive definite and radially unbounded, as
    Theorem 5 asks of ``V``.  The remainder's sign is proved only in the simplest way (every
    monomial a product of even powers with coefficients of one sign); a remainder such as
    ``x^3`` gets ``remainder_sign=None``.

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in ``states`` with real numeric coefficients.
    states : sequence of sympy.Symbol
        The variables.

    Returns
    -------
    QuadraticCertificate

    Raises
    ------
    ValueError
        If ``expr`` is not a polynomial in ``states`` with numeric coefficients, or has a
        constant or linear term (it cannot then be definite at the origin).
    """
    expr = _expression(expr, "expr")
    q = _states(states)
    try:
        poly = sp.Poly(sp.expand(expr), *q)
    except sp.PolynomialError:
        raise ValueError(f"expr must be a polynomial in {q}; got {expr}") from None
    if not all(c.is_number and c.is_real for c in poly.coeffs()):
        raise ValueError(f"expr must have real numeric coefficients; got {expr}")
    n = len(q)
    H = sp.zeros(n, n)
    remainder = sp.S.Zero
    signs = set()
    for monomial, coefficient in poly.terms():
        degree = sum(monomial)
        if degree < 2:
            raise ValueError(f"expr must vanish to second order at the origin (no constant or "
                             f"linear term); got the term {coefficient}*{monomial}")
        term = coefficient * sp.prod(s**k for s, k in zip(q, monomial, strict=True))
        if degree == 2:
            i, j = [k for k, power in enumerate(monomial) for _ in range(power)]
            if i == j:
                H[i, i] += coefficient
            else:
                H[i, j] += coefficient / 2
                H[j, i] += coefficient / 2
            continue
        remainder += term
        even = all(power % 2 == 0 for power in monomial)
        signs.add((1 if coefficient > 0 else -1) if even else None)
    if not signs:
        sign: int | None = 0
    elif len(signs) == 1 and None not in signs:
        sign = signs.pop()
    else:
        sign = None
    eigenvalues = tuple(sorted(float(v) for v in np.linalg.eigvalsh(np.array(H, dtype=float))))
    return QuadraticCertificate(H, remainder, sign, eigenvalues)


@dataclass(frozen=True)
class RegionEstimate:
    """What :func:`level_set_estimate` finds along the rays from the origin.

    Attributes
    ----------
    ball_radius : float
        The largest radius ``R0`` with ``V' < 0`` on ``0 < |q| < R0`` along every ray checked
        (Theorem 4's ball; ``inf`` if ``V' < 0`` up to ``r_max`` everywhere).
    level : float
        The largest ``c`` with ``{V < c}`` inside ``{V' < 0}`` along the rays checked: the
        estimate ``{V < c}`` of the region of attraction (Corollary 8).
    boundary_point : numpy.ndarray, shape (n,)
        Where ``V' = 0`` and ``V = c``: the point at which the sublevel set touches the boundary
        of ``{V' < 0}`` (NaN if it does not within ``r_max``).
    directions : int
        The number of rays checked.
    """

    ball_radius: float
    level: float
    boundary_point: np.ndarray
    directions: int


def _first_zero(g: Callable, directions: np.ndarray, r_max: float, samples: int) -> np.ndarray:
    """For each unit direction, the first radius in (0, r_max] where g(r u) >= 0 (inf if none)."""
    radii = np.linspace(r_max / samples, r_max, samples)
    points = directions[:, None, :] * radii[None, :, None]  # (K, S, n)
    values = np.asarray(g(*np.moveaxis(points, -1, 0)), dtype=float) * np.ones(points.shape[:2])
    first = np.full(len(directions), np.inf)
    for k in range(len(directions)):
        hits = np.flatnonzero(values[k] >= 0)
        if hits.size == 0:
            continue
        j = hits[0]
        lo, hi = (radii[j - 1] if j > 0 else 0.0), radii[j]
        for _ in range(60):  # bisection to the sign change
            mid = 0.5 * (lo + hi)
            if float(g(*(directions[k] * mid))) >= 0:
                hi = mid
            else:
                lo = mid
        first[k] = hi
    return first


def level_set_estimate(V, V_dot, states, r_max: float, directions=720,
                       samples: int = 400) -> RegionEstimate:
    """Theorem 4's ball and the largest sublevel set of ``V`` inside ``{V' < 0}``.

    Along each ray ``r u`` from the origin the first zero of ``V'`` is found (a scan of
    ``samples`` radii up to ``r_max``, then bisection); the smallest of these radii is the ball
    radius, and the smallest value of ``V`` at them is the level ``c``: on every ray, ``V < c``
    stops before ``V'`` first reaches zero, so ``{V < c}`` lies in ``{V' < 0}``.  This needs ``V``
    to increase along every ray up to that zero (checked on the scan).  In the plane the minimum
    over the angle is refined by a bounded scalar search around the best ray.  The rays are a
    finite sample: the result is an estimate, exact only as the directions fill the sphere.

    Parameters
    ----------
    V, V_dot : sympy.Expr
        The Lyapunov function and its derivative along the system (:func:`lie_derivative`).
    states : sequence of sympy.Symbol
        The state symbols.
    r_max : float
        How far along each ray to look.
    directions : int or array_like, shape (K, n), default 720
        In the plane, the number of equally spaced angles; in any dimension, the unit
        directions themselves.
    samples : int, default 400
        Radii scanned along each ray before the bisection.

    Returns
    -------
    RegionEstimate

    Raises
    ------
    ValueError
        If an argument is malformed (``directions`` an integer outside the plane, a direction
        of zero length), ``V`` or ``V_dot`` depend on other symbols than ``states``, ``V'`` is
        not negative just off the origin on some ray, or ``V`` does not increase along a ray
        up to the first zero of ``V'``.
    """
    q = _states(states)
    V, V_dot = _expression(V, "V"), _expression(V_dot, "V_dot")
    for name, expr in (("V", V), ("V_dot", V_dot)):
        extra = expr.free_symbols - set(q)
        if extra:
            raise ValueError(f"{name} must depend only on the states; it also has {extra}")
    r_max = positive_number(r_max, "r_max")
    samples = positive_integer(samples, "samples")
    n = len(q)
    planar = n == 2 and isinstance(directions, int | np.integer) and not isinstance(directions, bool)
    if planar:
        count = positive_integer(directions, "directions")
        angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
        units = np.column_stack([np.cos(angles), np.sin(angles)])
    else:
        if isinstance(directions, int | np.integer):
            raise ValueError(f"directions must be an array of unit vectors of shape (K, {n}) "
                             f"outside the plane; got the integer {directions}")
        units = real_array(directions, "directions", shape=(None, n))
        norms = np.linalg.norm(units, axis=1)
        if units.shape[0] == 0 or np.any(norms == 0):
            raise ValueError("directions must be non-empty and of non-zero length")
        units = units / norms[:, None]
    g = sp.lambdify(q, V_dot, "numpy")
    v = sp.lambdify(q, V, "numpy")
    near = units * (r_max / samples) * 1e-3
    if np.any(np.asarray(g(*near.T), dtype=float) >= 0):
        raise ValueError("V_dot must be negative just off the origin on every ray (is the "
                         "equilibrium at the origin and V_dot negative definite near it?)")
    first = _first_zero(g, units, r_max, samples)
    for k in range(len(units)):
        stop = first[k] if np.isfinite(first[k]) else r_max
        along = np.asarray(v(*(units[k][:, None] * np.linspace(0.0, stop, 200))), dtype=float)
        if np.any(np.diff(along) < -1e-12 * max(1.0, float(np.max(np.abs(along))))):
            raise ValueError(f"V must increase along every ray up to the first zero of V_dot; "
                             f"it does not along {units[k]}")
    finite = np.isfinite(first)
    if not np.any(finite):
        return RegionEstimate(math.inf, math.inf, np.full(n, np.nan), len(units))
    levels = np.full(len(units), np.inf)
    levels[finite] = [float(v(*(units[k] * first[k]))) for k in np.flatnonzero(finite)]
    best = int(np.argmin(levels))
    level, point = float(levels[best]), units[best] * first[best]
    ball = float(np.min(first))
    if planar:
        step = 2 * np.pi / len(units)
        theta0 = math.atan2(units[best][1], units[best][0])

        def level_at(theta: float) -> float:
            u = np.array([[math.cos(theta), math.sin(theta)]])
            r = _first_zero(g, u, r_max, samples)[0]
            return float(v(*(u[0] * r))) if np.isfinite(r) else math.inf

        found = minimize_scalar(level_at, bounds=(theta0 - step, theta0 + step), method="bounded",
                                options={"xatol": 1e-10})
        if found.fun < level:
            level = float(found.fun)
            u = np.array([math.cos(found.x), math.sin(found.x)])
            point = u * _first_zero(g, u[None, :], r_max, samples)[0]
        theta1 = math.atan2(*units[int(np.argmin(first))][::-1])

        def radius_at(theta: float) -> float:
            u = np.array([[math.cos(theta), math.sin(theta)]])
            return float(_first_zero(g, u, r_max, samples)[0])

        found = minimize_scalar(radius_at, bounds=(theta1 - step, theta1 + step), method="bounded",
                                options={"xatol": 1e-10})
        ball = min(ball, float(found.fun))
    return RegionEstimate(ball, level, np.asarray(point, dtype=float), len(units))


@dataclass(frozen=True)
class AttractionResult:
    """Simulations from many starts (:func:`attraction_test`).

    Attributes
    ----------
    converged : numpy.ndarray of bool, shape (K,)
        ``|q(t_final)| <= tolerance``.
    escaped : numpy.ndarray of bool, shape (K,)
        ``|q|`` reached ``escape_radius`` before ``t_final``.
    final_norm : numpy.ndarray, shape (K,)
        ``|q|`` at the end of each run (at the escape for an escaped one).
    end_time : numpy.ndarray, shape (K,)
        When each run ended (``t_final``, or the escape time).
    """

    converged: np.ndarray
    escaped: np.ndarray
    final_norm: np.ndarray
    end_time: np.ndarray


def attraction_test(f, states, starts, t_final: float, escape_radius: float,
                    tolerance: float = 1e-3, rtol: float = 1e-9) -> AttractionResult:
    """Simulate ``q' = f(q)`` from each start and say whether it converges or escapes.

    Each run is integrated by SciPy's ``solve_ivp`` (RK45, ``atol = rtol * 1e-3``) and stopped
    when ``|q|`` reaches ``escape_radius``, so a finite escape time does not stall it.

    Parameters
    ----------
    f : sequence of sympy.Expr
        The right-hand side in ``states``.
    states : sequence of sympy.Symbol
        The state symbols.
    starts : array_like, shape (K, n)
        Initial states.
    t_final : float
        Length of each run.
    escape_radius : float
        A run that reaches ``|q| = escape_radius`` is stopped and counted as escaped.
    tolerance : float, default 1e-3
        A run that ends with ``|q| <= tolerance`` has converged.
    rtol : float, default 1e-9
        Relative tolerance of the integrator.

    Returns
    -------
    AttractionResult

    Raises
    ------
    ValueError
        If ``f`` has not one component per state or depends on other symbols, ``starts`` is
        not of shape (K, n) with finite entries or starts outside ``escape_radius``, or a number
        is not positive.
    RuntimeError
        If ``scipy.integrate.solve_ivp`` fails from a start (the start and its message are
        included).
    """
    q = _states(states)
    components = [_expression(c, "f") for c in f]
    if len(components) != len(q):
        raise ValueError(f"f must have one component per state ({len(q)}); got {len(components)}")
    extra = set().union(*(c.free_symbols for c in components)) - set(q)
    if extra:
        raise ValueError(f"f must depend only on the states; it also has {extra}")
    starts = real_array(starts, "starts", shape=(None, len(q)))
    t_final = positive_number(t_final, "t_final")
    escape_radius = positive_number(escape_radius, "escape_radius")
    tolerance = positive_number(tolerance, "tolerance")
    rtol = positive_number(rtol, "rtol")
    if np.any(np.linalg.norm(starts, axis=1) >= escape_radius):
        raise ValueError("starts must lie inside escape_radius")
    rhs = sp.lambdify(q, components, "numpy")

    def field(_t, x):
        return np.asarray(rhs(*x), dtype=float)

    def escape(_t, x):
        return float(np.linalg.norm(x)) - escape_radius

    escape.terminal = True  # type: ignore[attr-defined]
    escape.direction = 1  # type: ignore[attr-defined]
    converged, escaped, norms, ends = [], [], [], []
    for start in starts:
        sol = solve_ivp(field, (0.0, t_final), start, rtol=rtol, atol=rtol * 1e-3, events=escape)
        if sol.status < 0:
            raise RuntimeError(f"the integrator failed from {start}: {sol.message}")
        out = sol.status == 1
        end = sol.y[:, -1]
        escaped.append(out)
        norms.append(float(np.linalg.norm(end)))
        converged.append((not out) and norms[-1] <= tolerance)
        ends.append(float(sol.t[-1]))
    return AttractionResult(np.array(converged), np.array(escaped), np.array(norms), np.array(ends))


# -------------------------------------------------------------------------------------------
# The tracking-error system of Section 2.3.2 under Kanayama's law
# -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KanayamaGains:
    """Gains of the tracking law of [KKMN90] (:func:`kanayama_law`).

    Attributes
    ----------
    k_x : float, default 1.0
        Longitudinal gain (1/s).
    k_y : float, default 4.0
        Lateral gain (1/m^2).
    k_theta : float, default 2.0
        Heading gain (1/m).

    Raises
    ------
    ValueError
        If a gain is not a positive finite number.
    """

    k_x: float = 1.0
    k_y: float = 4.0
    k_theta: float = 2.0

    def __post_init__(self):
        for name in ("k_x", "k_y", "k_theta"):
            object.__setattr__(self, name, positive_number(getattr(self, name), name))


def _gains(gains) -> KanayamaGains:
    if not isinstance(gains, KanayamaGains):
        raise ValueError(f"gains must be a KanayamaGains; got {gains!r}")
    return gains


def kanayama_law(e, v_d: float, w_d: float, gains: KanayamaGains = KanayamaGains()):
    """The tracking law of [KKMN90] on the error (2.39).

    ``v = v_d cos e3 + k_x e1`` and ``w = w_d + v_d (k_y e2 + k_theta sin e3)``.  With it the
    error dynamics (2.42) become ``e1' = e2 w - k_x e1``, ``e2' = -e1 w + v_d sin e3``,
    ``e3' = -v_d (k_y e2 + k_theta sin e3)``: a time-varying system through ``v_d(t)``, ``w_d(t)``.

    Parameters
    ----------
    e : array_like, shape (3,)
        The tracking error (2.39).
    v_d, w_d : float
        The reference inputs at this instant (m/s, rad/s).
    gains : KanayamaGains, optional
        The gains.

    Returns
    -------
    v, w : float
        The robot's forward speed and turn rate.

    Raises
    ------
    ValueError
        If ``e`` is not three finite numbers, an input not a finite number, or ``gains`` not a
        :class:`KanayamaGains`.
    """
    e1, e2, e3 = real_array(e, "e", shape=(3,))
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")
    g = _gains(gains)
    return (v_d * math.cos(e3) + g.k_x * e1,
            w_d + v_d * (g.k_y * e2 + g.k_theta * math.sin(e3)))


def kanayama_lyapunov(gains: KanayamaGains = KanayamaGains()):
    """The Lyapunov function of the closed loop of :func:`kanayama_law`, in SymPy.

    ``V = (e1^2 + e2^2)/2 + (1 - cos e3)/k_y``, whose derivative along the closed loop is
    ``V' = -k_x e1^2 - v_d (k_theta / k_y) sin^2 e3``: negative semidefinite whenever
    ``v_d(t) >= 0``, never negative definite (it does not involve ``e2``).  ``V`` does not depend
    on ``t``, so it is decrescent, ``V <= (e1^2 + e2^2)/2 + e3^2/(2 k_y)``, and dominates
    ``(e1^2 + e2^2)/2 + 2 e3^2/(pi^2 k_y)`` for ``|e3| <= pi``: Theorem 6's conditions 1 and 3.

    Parameters
    ----------
    gains : KanayamaGains, optional
        The gains.

    Returns
    -------
    V : sympy.Expr
        The function, in the symbols ``e1, e2, e3``.
    f : sympy.Matrix, shape (3, 1)
        The closed-loop error dynamics, in ``e1, e2, e3`` and the reference inputs ``v_d, w_d``.
    symbols : dict of str to sympy.Symbol
        ``e1, e2, e3, v_d, w_d``.

    Raises
    ------
    ValueError
        If ``gains`` is not a :class:`KanayamaGains`.
    """
    g = _gains(gains)
    e1, e2, e3, v_d, w_d = sp.symbols("e1 e2 e3 v_d w_d", real=True)
    k_x, k_y, k_th = (sp.nsimplify(g.k_x), sp.nsimplify(g.k_y), sp.nsimplify(g.k_theta))
    v = v_d * sp.cos(e3) + k_x * e1
    w = w_d + v_d * (k_y * e2 + k_th * sp.sin(e3))
    f = sp.Matrix([e2 * w - v + v_d * sp.cos(e3), -e1 * w + v_d * sp.sin(e3), w_d - w])
    V = (e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / k_y
    return V, f, {"e1": e1, "e2": e2, "e3": e3, "v_d": v_d, "w_d": w_d}


@dataclass(frozen=True)
class TrackingBounds:
    """The bounds of Theorem 6 and Lemma 11 for the closed loop of :func:`kanayama_law`.

    Attributes
    ----------
    v_min, v_max : float
        The smallest and largest ``v_d`` along the reference (``v_min >= 0`` makes ``V' <= 0``).
    w_max : float
        The largest ``|w_d|``.
    v_dot_max : float
        The largest ``|v_d'|``.
    level : float
        ``V(e(0))``; ``V`` never exceeds it when ``V' <= 0``.
    error_bound : float
        ``sqrt(2 level)``, a bound on ``|e1|`` and ``|e2|`` (and on ``|(e1, e2)|``).
    sin_bound : float
        ``min(1, sqrt(2 k_y level))``, a bound on ``|sin e3|``.
    v_ddot_bound : float
        A bound on ``|V''|`` over the whole run: ``V'`` is uniformly continuous (Lemma 11, 3).
    """

    v_min: float
    v_max: float
    w_max: float
    v_dot_max: float
    level: float
    error_bound: float
    sin_bound: float
    v_ddot_bound: float


def kanayama_bounds(e0, v_d, w_d, v_d_dot, gains: KanayamaGains = KanayamaGains()) -> TrackingBounds:
    """Bounds along a reference that Theorem 6 and Lemma 11 need for :func:`kanayama_law`.

    From ``V' <= 0`` (which holds while ``v_d >= 0``), ``V(t) <= V(e(0)) = c``, so
    ``|e1|, |e2| <= rho = sqrt(2c)`` and ``sin^2 e3 <= 2(1 - cos e3) <= 2 k_y c``.  Differentiating
    ``V' = -k_x e1^2 - v_d (k_theta/k_y) sin^2 e3`` once more along the closed loop,

    ``|V''| <= 2 k_x rho^2 (w_bar + k_x) + (k_theta/k_y)(vdot_bar s^2 + 2 v_bar s e3dot_bar)``

    with ``s`` the bound on ``|sin e3|``, ``e3dot_bar = v_bar (k_y rho + k_theta s)`` and
    ``w_bar = w_max + e3dot_bar``: a bound that depends on the reference only through
    ``v_bar = max v_d``, ``max |w_d|`` and ``vdot_bar = max |v_d'|``.  It makes ``V'`` uniformly
    continuous (hypothesis 3 of Lemma 11, p. 41).

    Parameters
    ----------
    e0 : array_like, shape (3,)
        The initial tracking error.
    v_d, w_d, v_d_dot : array_like, shape (K,)
        The reference inputs and the derivative of ``v_d``, sampled along the reference.
    gains : KanayamaGains, optional
        The gains.

    Returns
    -------
    TrackingBounds

    Raises
    ------
    ValueError
        If ``e0`` is not three finite numbers, the samples are not finite 1-D arrays of one
        non-zero length, ``v_d`` is negative somewhere (then ``V'`` may be positive), or
        ``gains`` is not a :class:`KanayamaGains`.
    """
    e0 = real_array(e0, "e0", shape=(3,))
    v_d = real_array(v_d, "v_d", ndim=1)
    w_d = real_array(w_d, "w_d", ndim=1)
    v_d_dot = real_array(v_d_dot, "v_d_dot", ndim=1)
    if v_d.size == 0 or v_d.shape != w_d.shape or v_d.shape != v_d_dot.shape:
        raise ValueError(f"v_d, w_d and v_d_dot must be non-empty arrays of one length; got "
                         f"{v_d.shape}, {w_d.shape}, {v_d_dot.shape}")
    if np.min(v_d) < 0:
        raise ValueError(f"v_d must be non-negative along the reference (V' <= 0 needs it); its "
                         f"smallest value is {np.min(v_d):g}")
    g = _gains(gains)
    c = float(0.5 * (e0[0] ** 2 + e0[1] ** 2) + (1 - math.cos(e0[2])) / g.k_y)
    rho = math.sqrt(2 * c)
    s = min(1.0, math.sqrt(2 * g.k_y * c))
    v_bar, w_max = float(np.max(v_d)), float(np.max(np.abs(w_d)))
    vdot_bar = float(np.max(np.abs(v_d_dot)))
    e3dot = v_bar * (g.k_y * rho + g.k_theta * s)
    w_bar = w_max + e3dot
    bound = 2 * g.k_x * rho**2 * (w_bar + g.k_x) \
        + g.k_theta / g.k_y * (vdot_bar * s**2 + 2 * v_bar * s * e3dot)
    return TrackingBounds(float(np.min(v_d)), v_bar, w_max, vdot_bar, c, rho, s, bound)


def track_error_system(e0, t: Sequence[float] | np.ndarray, v_d: Callable, w_d: Callable,
                       gains: KanayamaGains = KanayamaGains(), rtol: float = 1e-10) -> np.ndarray:
    """Integrate the closed-loop error dynamics (2.42) under :func:`kanayama_law`.

    Parameters
    ----------
    e0 : array_like, shape (3,)
        The initial tracking error.
    t : array_like, shape (K,)
        Increasing output times, starting at the initial time.
    v_d, w_d : callable
        ``v_d(t)`` and ``w_d(t)``, the reference inputs (floats).
    gains : KanayamaGains, optional
        The gains.
    rtol : float, default 1e-10
        Relative tolerance of SciPy's ``solve_ivp`` (DOP853; ``atol = rtol``).

    Returns
    -------
    numpy.ndarray, shape (K, 3)
        The error at the times ``t``.

    Raises
    ------
    ValueError
        If ``e0`` is not three finite numbers, ``t`` not at least two increasing finite
        times, ``v_d`` or ``w_d`` not callable, or ``gains`` not a :class:`KanayamaGains`.
    RuntimeError
        If the integrator fails.
    """
    e0 = real_array(e0, "e0", shape=(3,))
    t = real_array(t, "t", ndim=1)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must hold at least two strictly increasing times")
    for name, fn in (("v_d", v_d), ("w_d", w_d)):
        if not callable(fn):
            raise ValueError(f"{name} must be a callable of time; got {fn!r}")
    g = _gains(gains)
    rtol = positive_number(rtol, "rtol")

    def field(time, e):
        vd, wd = float(v_d(time)), float(w_d(time))
        v, w = kanayama_law(e, vd, wd, g)
        return [e[1] * w - v + vd * math.cos(e[2]), -e[0] * w + vd * math.sin(e[2]), wd - w]

    sol = solve_ivp(field, (t[0], t[-1]), e0, t_eval=t, method="DOP853", rtol=rtol, atol=rtol)
    if not sol.success:
        raise RuntimeError(f"the integrator failed: {sol.message}")
    return sol.y.T
