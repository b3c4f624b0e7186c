"""Symbolic tools of Section 2.2: Lie brackets, accessibility, Kalman rank, integrability.

Every vector field is a SymPy column matrix and ``q`` is a sequence of distinct SymPy
symbols.  The bracket follows the thesis' convention (Section 2.2.1)::

    [f, g](q) = (dg/dq) f(q) - (df/dq) g(q).

Generic ranks
-------------
The rank of a distribution spanned by smooth fields is maximal on an open dense set of
configurations: the *generic* rank.  :func:`generic_rank` evaluates the fields at seeded
random points (free symbols other than ``q``, such as ``v_d``, get random values too) and
takes the largest numerical rank.  Use :func:`rank_at` for the rank at a given point, which
substitutes exactly and lets SymPy decide.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from ._validate import positive_integer, positive_number, real_array, short

__all__ = [
    "lie_bracket",
    "accessibility_distribution",
    "accessibility_rank",
    "generic_rank",
    "rank_at",
    "controllability_matrix",
    "kalman_rank",
    "pfaffian_obstruction",
    "pfaffian_integrable",
    "holonomy_conditions",
    "exact_potential",
    "integrate_pfaffian",
    "constraint_fields",
    "integrable_combinations",
    "ConstraintClassification",
    "classify_constraints",
]


# ---------------------------------------------------------------------------------------------
# Argument checks
# ---------------------------------------------------------------------------------------------


def _coordinates(q) -> list[sp.Symbol]:
    if isinstance(q, sp.MatrixBase):
        q = list(q)
    try:
        coordinates = list(q)
    except TypeError:
        raise ValueError("q must be a sequence of SymPy symbols") from None
    if not coordinates:
        raise ValueError("q must contain at least one symbol")
    if not all(isinstance(s, sp.Symbol) for s in coordinates):
        raise ValueError(f"q must contain SymPy symbols only; got {coordinates}")
    if len(set(coordinates)) != len(coordinates):
        raise ValueError(f"q must not repeat a symbol; got {coordinates}")
    return coordinates


def _field(f, n: int, name: str) -> sp.Matrix:
    if not isinstance(f, sp.MatrixBase):
        raise ValueError(
            f"{name} must be a SymPy column Matrix; got {type(f).__name__} "
            "(wrap it in sympy.Matrix)"
        )
    if f.shape != (n, 1):
        raise ValueError(f"{name} must have shape ({n}, 1) to match q; got {f.shape}")
    return sp.Matrix(f)


def _fields(fields, n: int, name: str = "fields") -> list[sp.Matrix]:
    if isinstance(fields, sp.MatrixBase):
        raise ValueError(f"{name} must be a list of column matrices, not one Matrix")
    try:
        fields = list(fields)
    except TypeError:
        raise ValueError(f"{name} must be a list of SymPy column matrices; got {fields!r}") from None
    if not fields:
        raise ValueError(f"{name} must contain at least one vector field")
    return [_field(f, n, f"{name}[{i}]") for i, f in enumerate(fields)]


def _simplify_entry(expr):
    expr = sp.expand(expr)
    if expr.is_polynomial() or expr.is_rational_function():
        return sp.cancel(expr)
    return sp.simplify(sp.trigsimp(expr))


def _simplify(matrix: sp.Matrix) -> sp.Matrix:
    return matrix.applyfunc(_simplify_entry)


# ---------------------------------------------------------------------------------------------
# Lie brackets and the accessibility distribution
# ---------------------------------------------------------------------------------------------


def lie_bracket(f, g, q) -> sp.Matrix:
    """Lie bracket ``[f, g] = (dg/dq) f - (df/dq) g`` of Section 2.2.1, simplified.

    Parameters
    ----------
    f, g : sympy.Matrix, shape (n, 1)
    q : sequence of n distinct sympy.Symbol

    Returns
    -------
    sympy.Matrix, shape (n, 1)

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``f`` or ``g`` is not a
        SymPy column Matrix of shape (n, 1).
    """
    coordinates = _coordinates(q)
    n = len(coordinates)
    f = _field(f, n, "f")
    g = _field(g, n, "g")
    return _simplify(g.jacobian(coordinates) * f - f.jacobian(coordinates) * g)


def generic_rank(fields, q, samples: int = 6, seed: int = 0, box: float = 1.3) -> int:
    """Generic rank of the distribution spanned by ``fields`` (see the module notes).

    The fields are evaluated at ``samples`` seeded random points with every coordinate (and
    every other free symbol) drawn uniformly from ``[-box, box]``; points where a field is not
    finite are skipped.  Each field is scaled to unit length before the numerical rank is
    taken (the span does not depend on the fields' lengths, so a field of size ``1e-9`` counts
    as much as one of size 1).

    Parameters
    ----------
    fields : sequence of sympy.Matrix
        Vector fields, each an ``(n, 1)`` column in the coordinates ``q``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.
    samples : int, default 6
        Number of random points.
    seed : int, default 0
        Seed of the random points.
    box : float, default 1.3
        Half-width of the sampling box.

    Returns
    -------
    int
        The largest rank found over the sample.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, ``fields`` is not a
        non-empty list of SymPy columns of shape (n, 1), ``samples`` is not a positive integer
        or ``box`` not a positive number, or if no sampled point gives finite values (the
        fields are undefined on the whole box).
    """
    coordinates = _coordinates(q)
    fields = _fields(fields, len(coordinates))
    samples = positive_integer(samples, "samples")
    box = positive_number(box, "box")
    return _generic_matrix_rank(sp.Matrix.hstack(*fields), coordinates, samples, seed, box)


def _generic_matrix_rank(matrix, symbols, samples=6, seed=0, box=1.3) -> int:
    symbols = list(symbols) + sorted(matrix.free_symbols - set(symbols), key=str)
    evaluate = sp.lambdify(symbols, matrix, modules="numpy")
    rng = np.random.default_rng(seed)
    best, finite_points = 0, 0
    for _ in range(max(samples, 1) * 4):
        point = rng.uniform(-box, box, size=len(symbols))
        with np.errstate(all="ignore"):
            value = np.asarray(evaluate(*point), dtype=float)
        if not np.all(np.isfinite(value)):
            continue
        finite_points += 1
        # rank of the span: scale every column (field) to unit length, relative tolerance
        norms = np.linalg.norm(value, axis=0)
        columns = value[:, norms > 0] / norms[norms > 0]
        if columns.size:
            rank = int(np.linalg.matrix_rank(columns, tol=1e-9))
            if rank < min(columns.shape):
                # a singular value below 1e-9 is rounding noise or fields that nearly agree
                # (two fields 1e-12 apart span a plane): decide in 50 digits
                rank = max(rank, _precise_rank(matrix, symbols, point))
            best = max(best, rank)
        samples -= 1
        if samples <= 0 or best == min(value.shape):
            break
    if finite_points == 0:
        raise ValueError(f"the fields are not finite at any of the {max(samples, 1) * 4} points "
                         f"sampled in [-{box}, {box}]: give fields defined on an open set of "
                         "that box (or a larger box)")
    return best


def _precise_rank(matrix, symbols, point, digits: int = 50) -> int:
    """Rank of ``matrix`` at ``point`` in ``digits``-digit arithmetic, unit columns, relative
    tolerance ``10**(20 - digits)``: rounding noise of double precision is gone, a genuine
    difference of 1e-12 between two fields stays."""
    with mpmath.workdps(digits):
        try:
            evaluate = sp.lambdify(symbols, matrix, modules="mpmath")
            value = mpmath.matrix(evaluate(*[mpmath.mpf(float(x)) for x in point]))
            if any(isinstance(entry, mpmath.mpc) for entry in value):
                return 0
        except Exception:  # noqa: BLE001 - a function mpmath lacks: keep the float rank
            return 0
        columns = []
        for j in range(value.cols):
            column = value[:, j]
            norm = mpmath.norm(column)
            if norm > 0:
                columns.append(column / norm)
        if not columns:
            return 0
        stacked = mpmath.matrix(value.rows, len(columns))
        for j, column in enumerate(columns):
            stacked[:, j] = column
        singular = mpmath.svd_r(stacked, compute_uv=False)
        return sum(1 for s in singular if s > mpmath.mpf(10) ** (20 - digits))


def rank_at(fields, q, point) -> int:
    """Exact rank of the distribution spanned by ``fields`` at one configuration.

    Parameters
    ----------
    fields : sequence of sympy.Matrix
        Vector fields, each an ``(n, 1)`` column in the coordinates ``q``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.
    point : dict or sequence
        Maps each coordinate (and any other free symbol) to a value, or is a sequence of
        values for ``q``.

    Returns
    -------
    int
        The rank of the matrix of fields evaluated exactly at ``point``.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, ``fields`` is not a
        non-empty list of SymPy columns of shape (n, 1), or ``point`` is neither a dict nor a
        sequence of exactly ``n`` values.
    """
    coordinates = _coordinates(q)
    fields = _fields(fields, len(coordinates))
    if not isinstance(point, dict):
        try:
            values = list(point)
        except TypeError:
            raise ValueError(f"point must map the coordinates to values, or list one value per "
                             f"coordinate; got {point!r}") from None
        if len(values) != len(coordinates):
            raise ValueError(f"point must give {len(coordinates)} values; got {len(values)}")
        point = dict(zip(coordinates, values, strict=True))
    matrix = sp.Matrix.hstack(*fields).subs(point)
    return int(_simplify(matrix).rank(simplify=True))


def accessibility_distribution(fields, q, max_degree: int = 10):
    """Accessibility distribution by the iterative procedure of Section 2.2.1.

    ``Delta_1 = span{fields}`` and ``Delta_i = Delta_{i-1} + span{[a, b] : a in Delta_1,
    b in Delta_{i-1}}``; the procedure stops at the first ``kappa`` with
    ``Delta_{kappa+1} = Delta_kappa``, the nonholonomy degree.

    Parameters
    ----------
    fields : sequence of sympy.Matrix, shape (n, 1)
        The drift and control fields ``h, g_1, ..., g_m`` of (2.12) (no drift for (2.14)).
    q : sequence of n distinct sympy.Symbol
    max_degree : int, default 10
        Safety bound on the number of levels.

    Returns
    -------
    basis : list of sympy.Matrix
        Fields spanning ``Delta_C`` generically: the independent input fields first, then one
        new bracket at a time in the order they were found.
    degree : int
        The nonholonomy degree ``kappa``.

    Raises
    ------
    ValueError
        On malformed arguments, or if ``max_degree`` levels do not close the distribution.
    """
    coordinates = _coordinates(q)
    n = len(coordinates)
    generators = _fields(fields, n)
    max_degree = positive_integer(max_degree, "max_degree")

    basis: list[sp.Matrix] = []
    for g in generators:
        if generic_rank(basis + [g], coordinates) > len(basis):
            basis.append(g)
    first_level = list(basis)
    newest = list(basis)
    degree = 1
    while len(basis) < n:
        added = []
        for a, b in itertools.product(first_level, newest):
            bracket = lie_bracket(a, b, coordinates)
            if bracket == sp.zeros(n, 1):
                continue
            if generic_rank(basis + [bracket], coordinates) > len(basis):
                basis.append(bracket)
                added.append(bracket)
        if not added:
            break
        degree += 1
        newest = added
        if degree > max_degree:
            raise ValueError(f"the distribution did not close within max_degree={max_degree}")
    return basis, degree


def accessibility_rank(fields, q) -> int:
    """Generic dimension of the accessibility distribution ``Delta_C`` (condition (2.15)).

    The fields and their iterated Lie brackets are added until the generic rank stops
    growing (the filtration (2.14) has then converged).

    Parameters
    ----------
    fields : sequence of sympy.Matrix
        Vector fields, each an ``(n, 1)`` column in the coordinates ``q``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    int
        ``dim Delta_C``; it equals ``n`` exactly when the system is accessible (2.15).

    Raises
    ------
    ValueError
        As :func:`accessibility_distribution`: on malformed arguments, or if the distribution does
        not close within its ``max_degree`` levels.

    Examples
    --------
    The car-like robot (2.21) is accessible: its two fields and their brackets span all four
    directions.

    >>> from thesislib.models import car_like
    >>> car = car_like()
    >>> accessibility_rank(car.input_fields(), car.symbols()[0])
    4
    """
    basis, _ = accessibility_distribution(fields, q)
    return len(basis)


# ---------------------------------------------------------------------------------------------
# Linear controllability
# ---------------------------------------------------------------------------------------------


def controllability_matrix(A, B):
    """Kalman's matrix ``[B, AB, ..., A^{n-1} B]``.

    Parameters
    ----------
    A : array_like or sympy.Matrix, shape (n, n)
    B : array_like or sympy.Matrix, shape (n, m)

    Returns
    -------
    numpy.ndarray or sympy.Matrix, shape (n, n m)
        Of the type of ``A``.

    Raises
    ------
    ValueError
        If numerical ``A`` or ``B`` holds anything but finite real numbers or is not a matrix, ``A``
        is not square, or ``B`` does not have the rows of ``A``.
    """
    symbolic = isinstance(A, sp.MatrixBase) or isinstance(B, sp.MatrixBase)
    if symbolic:
        A, B = sp.Matrix(A), sp.Matrix(B)
    else:
        A = np.atleast_2d(real_array(A, "A"))
        B = real_array(B, "B")
        B = B.reshape(1, 1) if B.ndim == 0 else (B[:, None] if B.ndim == 1 else B)
        if A.ndim != 2 or B.ndim != 2:
            raise ValueError(f"A and B must be matrices; got shapes {A.shape} and {B.shape}")
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square; got shape {A.shape}")
    if B.shape[0] != A.shape[0]:
        raise ValueError(f"B must have {A.shape[0]} rows to match A; got shape {B.shape}")
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A * blocks[-1] if symbolic else A @ blocks[-1])
    return sp.Matrix.hstack(*blocks) if symbolic else np.hstack(blocks)


def kalman_rank(A, B) -> int:
    """Rank of ``[B, AB, ..., A^{n-1} B]`` (footnote 6 of Chapter 2).

    Numerical arrays use an SVD rank.  Symbolic matrices are reduced exactly when they hold no
    free symbols, and otherwise get the generic rank over their free symbols (substitute
    values first to ask about particular ones, e.g. ``v_d = w_d = 0``).

    Parameters
    ----------
    A : array_like or sympy.Matrix, shape (n, n)
    B : array_like or sympy.Matrix, shape (n, m)

    Returns
    -------
    int
        The rank; ``(A, B)`` is controllable exactly when it is ``n``.

    Raises
    ------
    ValueError
        As :func:`controllability_matrix` does; and if symbolic matrices with free symbols are not
        finite at any sampled value of those symbols.
    """
    C = controllability_matrix(A, B)
    if isinstance(C, sp.MatrixBase):
        if not C.free_symbols:
            return int(C.rank(simplify=True))
        return _generic_matrix_rank(C, sorted(C.free_symbols, key=str))
    # relative to the largest singular value, as numpy's default; not column-scaled (for a
    # linear system the scale of A^k B matters)
    return int(np.linalg.matrix_rank(C))


# ---------------------------------------------------------------------------------------------
# Pfaffian constraints
# ---------------------------------------------------------------------------------------------


def _covector(a, n: int, name: str = "a") -> sp.Matrix:
    if isinstance(a, list | tuple):        # the sequence of expressions the docstrings allow
        try:
            a = sp.Matrix([sp.sympify(entry, strict=True) for entry in a])
        except (sp.SympifyError, TypeError, ValueError):
            raise ValueError(f"{name} must be a sequence of SymPy expressions; got "
                             f"{short(a)}") from None
    if isinstance(a, sp.MatrixBase) and a.shape == (1, n):
        a = a.T
    return _field(a, n, name)


def pfaffian_obstruction(a, q) -> list:
    """Frobenius obstruction of the Pfaffian form ``a(q) . dq`` (equivalent to (2.7)-(2.8)).

    The constraint ``a(q) . q' = 0`` has an integrating factor ``gamma != 0`` with
    ``gamma a = grad h`` if and only if ``a ^ da = 0``, i.e. for every ``i < j < k``::

        a_i (d_j a_k - d_k a_j) + a_j (d_k a_i - d_i a_k) + a_k (d_i a_j - d_j a_i) = 0.

    Parameters
    ----------
    a : sympy.Matrix or sequence of sympy.Expr
        The ``n`` coefficients of the form ``a(q) . dq``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    list of sympy.Expr
        The simplified left-hand sides, one per triple (an empty list when ``n < 3``).

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``a`` is not ``n`` SymPy
        expressions (a column, a row or a list).
    """
    coordinates = _coordinates(q)
    a = _covector(a, len(coordinates))
    d = [[sp.diff(a[i], s) for s in coordinates] for i in range(len(coordinates))]
    terms = []
    for i, j, k in itertools.combinations(range(len(coordinates)), 3):
        expr = (
            a[i] * (d[k][j] - d[j][k])
            + a[j] * (d[i][k] - d[k][i])
            + a[k] * (d[j][i] - d[i][j])
        )
        terms.append(sp.simplify(expr))
    return terms


def pfaffian_integrable(a, q) -> bool:
    """Whether the single Pfaffian constraint ``a(q) . q' = 0`` (2.6) is integrable.

    Parameters
    ----------
    a : sympy.Matrix or sequence of sympy.Expr
        The ``n`` coefficients of the form ``a(q) . dq``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    bool
        True when every Frobenius obstruction (:func:`pfaffian_obstruction`) vanishes.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``a`` is not ``n`` SymPy
        expressions (a column, a row or a list).
    """
    return all(term == 0 for term in pfaffian_obstruction(a, q))


def holonomy_conditions(a, q, gamma=None) -> list[sp.Eq]:
    """The holonomy conditions (2.8) for an unknown integrating factor ``gamma(q)``.

    ``d(gamma a_k)/dq_j = d(gamma a_j)/dq_k`` for ``j < k``.

    Parameters
    ----------
    a : sympy.Matrix or sequence of sympy.Expr
        The ``n`` coefficients of the form ``a(q) . dq``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.
    gamma : sympy.Expr, optional
        The integrating factor; by default an undefined function ``gamma(q)``, so the
        returned equations are the PDEs of the thesis.

    Returns
    -------
    list of sympy.Eq
        One equation per pair ``j < k``.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``a`` is not ``n`` SymPy
        expressions (a column, a row or a list).
    """
    coordinates = _coordinates(q)
    a = _covector(a, len(coordinates))
    if gamma is None:
        gamma = sp.Function("gamma")(*coordinates)
    equations = []
    for j, k in itertools.combinations(range(len(coordinates)), 2):
        lhs = sp.diff(gamma * a[j], coordinates[k])
        rhs = sp.diff(gamma * a[k], coordinates[j])
        equations.append(sp.Eq(sp.expand(lhs), sp.expand(rhs)))
    return equations


def exact_potential(omega, q):
    """A potential ``h`` with ``grad h = omega``, if ``omega`` is exact.

    Parameters
    ----------
    omega : sequence of sympy.Expr
        The ``n`` components of a one-form.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    sympy.Expr or None
        The potential, or ``None`` if ``omega`` is not exact.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``omega`` is not ``n``
        SymPy expressions (a column, a row or a list).
    """
    coordinates = _coordinates(q)
    omega = _covector(omega, len(coordinates), "omega")
    for j, k in itertools.combinations(range(len(coordinates)), 2):
        if sp.simplify(sp.diff(omega[j], coordinates[k]) - sp.diff(omega[k], coordinates[j])):
            return None
    h = sp.Integer(0)
    for i, s in enumerate(coordinates):
        remainder = sp.simplify(omega[i] - sp.diff(h, s))
        h = h + sp.integrate(remainder, s)
    h = sp.simplify(h)
    check = [sp.simplify(sp.diff(h, s) - omega[i]) for i, s in enumerate(coordinates)]
    return h if all(c == 0 for c in check) else None


def integrate_pfaffian(a, q):
    """Integrating factor and integral of an integrable Pfaffian constraint (2.7).

    Tries ``gamma = 1``, ``gamma = 1 / a_i`` and ``gamma = 1 / (a_i a_j)`` over the non-zero
    components and returns the first ``(gamma, h)`` with ``gamma a = grad h``;
    ``h(q) = const`` is then the holonomic constraint.

    Parameters
    ----------
    a : sympy.Matrix or sequence of sympy.Expr
        The ``n`` coefficients of the form ``a(q) . dq``.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    tuple of sympy.Expr or None
        ``(gamma, h)``, or ``None`` if the form is integrable but none of these factors works.

    Raises
    ------
    ValueError
        If the constraint is not integrable at all (:func:`pfaffian_integrable` is False).
    """
    coordinates = _coordinates(q)
    a = _covector(a, len(coordinates))
    if not pfaffian_integrable(a, coordinates):
        raise ValueError("a is not integrable: its Frobenius obstruction is non-zero")
    nonzero = [ak for ak in a if sp.simplify(ak) != 0]
    candidates = [sp.Integer(1)] + [1 / ak for ak in nonzero]
    candidates += [1 / (ai * aj) for ai, aj in itertools.combinations_with_replacement(nonzero, 2)]
    for gamma in candidates:
        h = exact_potential(_simplify(gamma * a), coordinates)
        if h is not None:
            return sp.simplify(gamma), h
    return None


def constraint_fields(A, q) -> list[sp.Matrix]:
    """A basis ``g_1, ..., g_{n-k}`` of the null space of the constraint matrix (2.11).

    Parameters
    ----------
    A : sympy.Matrix, shape (k, n)
        One Pfaffian constraint per row.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.
        (``A^T(q) q' = 0`` in the thesis' notation.)

    Returns
    -------
    list of sympy.Matrix
        The admissible velocity fields, each an ``(n, 1)`` column.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``A`` does not have ``n``
        columns.
    """
    coordinates = _coordinates(q)
    A = sp.Matrix(A)
    if A.shape[1] != len(coordinates):
        raise ValueError(f"A must have {len(coordinates)} columns to match q; got {A.shape}")
    return [_simplify(v) for v in A.nullspace(simplify=True)]


def integrable_combinations(A, q) -> list[sp.Matrix]:
    """Constant combinations ``lambda^T A`` of two or more constraints that are integrable.

    Looks for ``lambda = (1, c_2, ..., c_k)`` with constants ``c_i`` that make the Frobenius
    obstruction of ``lambda^T A`` vanish identically in ``q`` (single constraints are tested
    with :func:`pfaffian_integrable`).

    Parameters
    ----------
    A : sympy.Matrix, shape (k, n)
        One Pfaffian constraint per row.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.

    Returns
    -------
    list of sympy.Matrix
        Each combination ``lambda`` found, a ``(k, 1)`` column.

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, or ``A`` does not have ``n``
        columns.
    """
    coordinates = _coordinates(q)
    A = sp.Matrix(A)
    k = A.shape[0]
    if A.shape[1] != len(coordinates):
        raise ValueError(f"A must have {len(coordinates)} columns to match q; got {A.shape}")
    if k < 2:
        return []
    c = sp.symbols(f"c2:{k + 1}")
    lam = sp.Matrix([1, *c])
    form = (lam.T * A).T
    numerators = [sp.numer(sp.together(term)) for term in pfaffian_obstruction(form, coordinates)]
    numerators = [e for e in numerators if e != 0]
    if not numerators:
        return [lam] if not c else []
    # The obstruction must vanish for every q: impose it at seeded rational configurations,
    # solve for the constants, then keep only candidates that pass the exact test.
    rng = np.random.default_rng(0)
    equations: list[sp.Expr] = []
    for _ in range(3):
        point = {s: sp.Rational(int(rng.integers(-9, 10)), 7) for s in coordinates}
        equations.extend(sp.expand(e.subs(point)) for e in numerators)
    found = []
    for solution in sp.solve(equations, c, dict=True):
        candidate = lam.subs(solution)
        if candidate.free_symbols & set(c) or not all(v.is_real for v in candidate):
            continue
        if pfaffian_integrable(A.T * candidate, coordinates):
            found.append(candidate)
    return found


@dataclass(frozen=True)
class ConstraintClassification:
    """Outcome of the controllability test of Section 2.2.1 for ``k`` Pfaffian constraints.

    Attributes
    ----------
    kind : str
        "completely nonholonomic" (``dim Delta_C = n``), "partially nonholonomic"
        (``m < dim Delta_C < n``) or "holonomic" (``dim Delta_C = m``).
    n : int
        Number of coordinates.
    m : int
        Number of admissible velocity fields, ``n - k``.
    accessible_dimension : int
        ``dim Delta_C``.
    nonholonomy_degree : int
        The nonholonomy degree ``kappa`` of :func:`accessibility_distribution` (1 when no
        bracket adds a direction).
    integrable_combinations : int
        ``n - dim Delta_C``: the number of independent integrable combinations.
    """

    kind: str
    n: int
    m: int
    accessible_dimension: int
    nonholonomy_degree: int
    integrable_combinations: int


def classify_constraints(A, q, fields=None) -> ConstraintClassification:
    """Classify Pfaffian constraints ``A(q) q' = 0`` through their kinematic model (2.11).

    Parameters
    ----------
    A : sympy.Matrix, shape (k, n)
        One Pfaffian constraint per row.
    q : sympy.Matrix or sequence of sympy.Symbol
        The ``n`` coordinates.
    fields : sequence of sympy.Matrix, optional
        The basis ``g_j`` of the admissible velocities; by default the null space of ``A``
        (:func:`constraint_fields`).

    Returns
    -------
    ConstraintClassification

    Raises
    ------
    ValueError
        If ``q`` is not a non-empty sequence of distinct SymPy symbols, ``A`` does not have ``n``
        columns, ``fields`` (when given) is not a non-empty list of SymPy columns of shape (n, 1),
        or the fields are not finite anywhere on the sampling box of :func:`generic_rank`.
    """
    coordinates = _coordinates(q)
    n = len(coordinates)
    fields = constraint_fields(A, coordinates) if fields is None else _fields(fields, n)
    basis, degree = accessibility_distribution(fields, coordinates)
    m, d = generic_rank(fields, coordinates), len(basis)
    if d == n:
        kind = "completely nonholonomic"
    elif d == m:
        kind = "holonomic"
    else:
        kind = "partially nonholonomic"
    return ConstraintClassification(kind, n, m, d, degree, n - d)
