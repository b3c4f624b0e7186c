"""Tests of thesislib.lie against hand-derived brackets, Lie-algebra identities and ranks."""

import control
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import lie, models

x, y, z = sp.symbols("x y z", real=True)
Q3 = [x, y, z]


def test_unicycle_bracket_by_hand():
    q, _ = models.unicycle.symbols()
    theta = q[2]
    g1, g2 = models.unicycle.input_fields()
    # [g1, g2] = (dg2/dq) g1 - (dg1/dq) g2 = 0 - (-sin, cos, 0) = (sin, -cos, 0)
    assert lie.lie_bracket(g1, g2, q) == sp.Matrix([sp.sin(theta), -sp.cos(theta), 0])


def test_car_like_brackets_by_hand():
    car = models.car_like()
    q, _ = car.symbols()
    theta, phi = q[2], q[3]
    g1, g2 = car.input_fields()
    b12 = lie.lie_bracket(g1, g2, q)
    assert sp.simplify(b12 - sp.Matrix([0, 0, -1 / sp.cos(phi) ** 2, 0])) == sp.zeros(4, 1)
    b112 = lie.lie_bracket(g1, b12, q)
    expected = sp.Matrix([-sp.sin(theta), sp.cos(theta), 0, 0]) / sp.cos(phi) ** 2
    assert sp.simplify(b112 - expected) == sp.zeros(4, 1)


def test_accessibility_of_the_thesis_models():
    q, _ = models.unicycle.symbols()
    basis, degree = lie.accessibility_distribution(models.unicycle.input_fields(), q)
    assert (len(basis), degree) == (3, 2)
    car = models.car_like()
    qc, _ = car.symbols()
    basis, degree = lie.accessibility_distribution(car.input_fields(), qc)
    assert (len(basis), degree) == (4, 3)
    assert lie.accessibility_rank(car.input_fields(), qc) == 4


def test_involutive_distribution_has_degree_one():
    fields = [sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0])]
    assert lie.accessibility_distribution(fields, Q3) == (fields, 1)
    assert lie.accessibility_rank(fields, Q3) == 2


def test_chained_form_needs_deeper_brackets():
    # q' = u1 (1, 0, x2, x3) + u2 (0, 1, 0, 0): the (2, 4) chained form has degree 3.
    a, b, c, d = sp.symbols("a b c d", real=True)
    g1 = sp.Matrix([1, 0, b, c])
    g2 = sp.Matrix([0, 1, 0, 0])
    basis, degree = lie.accessibility_distribution([g1, g2], [a, b, c, d])
    assert (len(basis), degree) == (4, 3)


def test_rank_at_a_point_and_generic_rank():
    g = [sp.Matrix([x, 0, 0]), sp.Matrix([0, 1, 0])]
    assert lie.generic_rank(g, Q3) == 2
    assert lie.rank_at(g, Q3, {x: 0, y: 1, z: 2}) == 1


polynomials = st.lists(st.integers(-3, 3), min_size=10, max_size=10)
MONOMIALS = [sp.Integer(1), x, y, z, x * y, y * z, x * z, x**2, y**2, z**2]


def _field(coefficient_lists):
    return sp.Matrix([sum(c * m for c, m in zip(cs, MONOMIALS, strict=True))
                      for cs in coefficient_lists])


@settings(max_examples=25, deadline=None)
@given(st.lists(polynomials, min_size=3, max_size=3), st.lists(polynomials, min_size=3, max_size=3))
def test_bracket_is_skew_symmetric(fc, gc):
    f, g = _field(fc), _field(gc)
    assert sp.expand(lie.lie_bracket(f, g, Q3) + lie.lie_bracket(g, f, Q3)) == sp.zeros(3, 1)


@settings(max_examples=15, deadline=None)
@given(*[st.lists(polynomials, min_size=3, max_size=3)] * 3)
def test_jacobi_identity(ac, bc, cc):
    a, b, c = _field(ac), _field(bc), _field(cc)
    br = lambda u, v: lie.lie_bracket(u, v, Q3)  # noqa: E731
    total = br(a, br(b, c)) + br(c, br(a, b)) + br(b, br(c, a))
    assert sp.expand(total) == sp.zeros(3, 1)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_kalman_rank_matches_python_control(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    A = rng.integers(-2, 3, size=(n, n)).astype(float)
    B = rng.integers(-1, 2, size=(n, m)).astype(float)
    assert lie.kalman_rank(A, B) == np.linalg.matrix_rank(control.ctrb(A, B))


def test_kalman_rank_symbolic_generic_and_special_values():
    vd, wd = sp.symbols("v_d w_d", real=True)
    A = sp.Matrix([[0, wd, 0], [-wd, 0, vd], [0, 0, 0]])
    B = sp.Matrix([[1, 0], [0, 0], [0, 1]])
    assert lie.kalman_rank(A, B) == 3
    assert lie.kalman_rank(A.subs({vd: 0, wd: 0}), B) == 2
    # The printed zero-velocity linearisation of (2.17): A = 0, B with a zero first column.
    assert lie.kalman_rank(sp.zeros(3, 3), sp.Matrix([[0, 0], [0, 0], [0, 1]])) == 1


def test_rolling_disk_is_nonholonomic():
    q, _ = models.unicycle.symbols()
    theta = q[2]
    a = sp.Matrix([sp.sin(theta), -sp.cos(theta), 0])
    assert not lie.pfaffian_integrable(a, q)
    with pytest.raises(ValueError, match="not integrable"):
        lie.integrate_pfaffian(a, q)
    result = lie.classify_constraints(a.T, q)
    assert result.kind == "completely nonholonomic"
    assert (result.accessible_dimension, result.integrable_combinations) == (3, 0)


def test_integrable_form_and_its_integral():
    a = sp.Matrix([y, x, 0])  # d(xy)
    assert lie.pfaffian_integrable(a, Q3)
    gamma, h = lie.integrate_pfaffian(a, Q3)
    assert sp.simplify(sp.Matrix([h.diff(s) for s in Q3]) - gamma * a) == sp.zeros(3, 1)
    # z dx - x dz needs the factor 1/z: (1/z, 0, -x/z^2) is not exact but 1/a_1 works.
    b = sp.Matrix([z, 0, -x])
    gamma, h = lie.integrate_pfaffian(b, Q3)
    assert sp.simplify(sp.Matrix([h.diff(s) for s in Q3]) - gamma * b) == sp.zeros(3, 1)


def test_holonomy_conditions_are_the_pdes_of_2_8():
    q, _ = models.unicycle.symbols()
    a = sp.Matrix([sp.sin(q[2]), -sp.cos(q[2]), 0])
    equations = lie.holonomy_conditions(a, q)
    assert len(equations) == 3
    # With gamma = 1 the conditions fail (the disk is not integrable).
    assert not all(sp.simplify(eq.subs(sp.Function("gamma")(*q), 1).doit()) is sp.true
                   for eq in equations)


def test_example_2_is_holonomic():
    A = sp.Matrix([[sp.exp(x), sp.exp(x), 1], [sp.exp(x), 1, sp.exp(x)]])
    assert not lie.pfaffian_integrable(A[0, :], Q3)
    assert not lie.pfaffian_integrable(A[1, :], Q3)
    combos = lie.integrable_combinations(A, Q3)
    assert sp.Matrix([1, -1]) in combos
    result = lie.classify_constraints(A, Q3)
    assert result.kind == "holonomic"
    assert result.integrable_combinations == 2


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: lie.lie_bracket(sp.Matrix([1, 0]), sp.Matrix([0, 1, 0]), Q3), "f"),
        (lambda: lie.lie_bracket([1, 0, 0], sp.Matrix([0, 1, 0]), Q3), "f"),
        (lambda: lie.lie_bracket(sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0]), [x, x, z]), "q"),
        (lambda: lie.lie_bracket(sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0]), [x, 2, z]), "q"),
        (lambda: lie.accessibility_distribution([sp.Matrix([1, 0])], Q3), r"fields\[0\]"),
        (lambda: lie.accessibility_distribution(sp.Matrix([1, 0, 0]), Q3), "fields"),
        (lambda: lie.accessibility_distribution([], Q3), "fields"),
        (lambda: lie.kalman_rank(np.ones((2, 3)), np.ones((2, 1))), "A"),
        (lambda: lie.kalman_rank(np.eye(3), np.ones((2, 1))), "B"),
        (lambda: lie.pfaffian_obstruction(sp.Matrix([1, 0]), Q3), "a"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_a_tiny_field_still_counts_in_the_rank():
    x, y, t = sp.symbols("x y t", real=True)
    fields = [sp.Matrix([sp.cos(t), sp.sin(t), 0]), sp.Matrix([0, 0, sp.Rational(1, 10**9)])]
    assert lie.accessibility_rank(fields, [x, y, t]) == 3        # it used to be 1


@pytest.mark.parametrize(("call", "argument"), [
    (lambda q: lie.generic_rank([sp.Matrix([sp.log(-q[0] ** 2 - 1), 0, 0])], q), "not finite"),
    (lambda q: lie.accessibility_rank(None, q), "fields"),
    (lambda q: lie.accessibility_distribution([sp.Matrix([1, 0, 0])], q, max_degree=None), "max_degree"),
    (lambda q: lie.accessibility_distribution([sp.Matrix([1, 0, 0])], q, max_degree=np.inf),
     "max_degree"),
    (lambda q: lie.accessibility_distribution([sp.Matrix([1, 0, 0])], q, max_degree="2"), "max_degree"),
    (lambda q: lie.kalman_rank([[1j]], [[1.0]]), "A"),
])
def test_safety_review_reproducers(call, argument):
    q = sp.symbols("x y t", real=True)
    with pytest.raises(ValueError, match=argument):
        call(list(q))


def test_kalman_rank_of_scalars():
    assert lie.kalman_rank(2.0, 1.0) == 1
    assert lie.kalman_rank(2.0, 0.0) == 0
