"""The condensed QP (3.43) and its explicit piecewise-affine solution."""

import numpy as np
import pytest

from thesislib import explicit

A = np.array([[1.0, 1.0], [0.0, 1.0]])
B = np.array([[0.5], [1.0]])


@pytest.fixture(scope="module")
def problem():
    qp = explicit.condensed_qp(A, B, np.eye(2), 0.1 * np.eye(1), N=4, u_min=-1, u_max=1,
                               x_min=-5, x_max=5)
    return qp, explicit.solve_explicit(qp, [-5, -5], [5, 5])


def test_condensed_cost_equals_the_stage_sum():
    qp = explicit.condensed_qp(A, B, np.eye(2), 0.1 * np.eye(1), N=4, P=2 * np.eye(2))
    rng = np.random.default_rng(0)
    q0, U = rng.normal(size=2), rng.normal(size=4)
    q, total = q0.copy(), 0.0
    for u in U:
        total += q @ q + 0.1 * u * u
        q = A @ q + B[:, 0] * u
    total += 2 * q @ q
    assert qp.cost(U, q0) == pytest.approx(total)
    np.testing.assert_allclose((qp.Sx @ q0 + qp.Su @ U)[-2:], q)


def test_explicit_law_equals_the_online_qp_at_random_feasible_states(problem):
    qp, law = problem
    rng = np.random.default_rng(1)
    states = rng.uniform(-5, 5, size=(400, 2))
    result = explicit.agreement(law, qp, states)
    assert result["compared"] > 100
    assert result["max_difference"] < 1e-6
    assert result["disagreements"] == 0


def test_point_location_one_and_many_agree(problem):
    _, law = problem
    rng = np.random.default_rng(2)
    states = rng.uniform(-5, 5, size=(50, 2))
    many, inside = law.evaluate_many(states)
    for q, U, ok in zip(states, many, inside, strict=True):
        if ok:
            np.testing.assert_allclose(law.evaluate(q), U)
            assert law.control(q) == pytest.approx(U[:1])
        else:
            assert law.locate(q) == -1


def test_a_state_outside_the_feasible_set_gets_a_clear_error(problem):
    qp, law = problem
    with pytest.raises(explicit.InfeasibleStateError, match="outside the explicit law"):
        law.evaluate([4.9, 4.9])
    assert not explicit.solve_online(qp, np.array([4.9, 4.9])).success
    with pytest.raises(explicit.InfeasibleStateError):
        law.evaluate([9.0, 0.0])  # outside the parameter box


def test_unconstrained_region_is_the_linear_optimiser(problem):
    qp, law = problem
    k = law.locate(np.zeros(2))
    np.testing.assert_allclose(law.gains[k], -np.linalg.solve(qp.H, qp.F.T), atol=1e-8)
    np.testing.assert_allclose(law.offsets[k], 0.0, atol=1e-9)


def test_region_vertices_satisfy_the_region_inequalities(problem):
    _, law = problem
    for k in range(law.region_count):
        E, f = law.region(k)
        vertices = law.region_vertices(k)
        assert np.all(vertices @ E.T <= f + 1e-7)


@pytest.mark.parametrize(("kwargs", "argument"), [
    ({"N": 0}, "N"),
    ({"u_min": 1.0, "u_max": -1.0}, "u_min"),
    ({"D": np.ones((1, 2))}, "D and d"),
    ({"x_max": [1.0, 2.0, 3.0]}, "x_max"),
])
def test_bad_input(kwargs, argument):
    base = {"N": 3}
    base.update(kwargs)
    with pytest.raises(ValueError, match=argument):
        explicit.condensed_qp(A, B, np.eye(2), np.eye(1), **base)
    with pytest.raises(ValueError, match="parameter_min"):
        explicit.solve_explicit(explicit.condensed_qp(A, B, np.eye(2), np.eye(1), N=2),
                                [1, 1], [0, 0])


DOUBLE_INTEGRATOR = ([[1, 1], [0, 1]], [[0.5], [1]])


def test_a_problem_without_constraints_is_one_region_holding_the_lqr_law():
    qp = explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3)
    law = explicit.solve_explicit(qp, [-5, -5], [5, 5])
    assert law.region_count == 1
    np.testing.assert_allclose(law.gains[0], -np.linalg.solve(qp.H, qp.F.T), atol=1e-12)
    np.testing.assert_allclose(law.evaluate([1.0, -2.0]), explicit.solve_online(qp, [1.0, -2.0]).U,
                               atol=1e-9)


def test_regions_come_in_the_same_order_every_time():
    qp = explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), 0.1 * np.eye(1), 5, u_min=-1, u_max=1,
                               x_min=-5, x_max=5)
    first = explicit.solve_explicit(qp, [-5, -5], [5, 5])
    for _ in range(3):
        again = explicit.solve_explicit(qp, [-5, -5], [5, 5])
        np.testing.assert_array_equal(again.gains, first.gains)


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3, x_min=1, x_max=-1),
     "x_min"),
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3, P=-np.eye(2)), "P"),
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3, D=[[1.0, 0.0]],
                                   d=[np.nan]), "d"),
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3, D=[[np.nan, 0.0]],
                                   d=[1.0]), "D"),
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3, u_min=np.nan), "u_min"),
    (lambda: explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), "3"), "N"),
    (lambda: explicit.solve_explicit(explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 2,
                                                           x_min=[-1, -1], x_max=[-2,
                                                                                  1], u_min=-1, u_max=1),
                                     [-5, -5], [5, 5]), "x_min"),
    (lambda: explicit.solve_explicit(explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 2,
                                                           D=[[1.0, 0.0], [-1.0, 0.0]], d=[-100.0,
                                                                                           -100.0]),
                                     [-5, -5], [5, 5]), "infeasible"),
    (lambda: explicit.solve_explicit("qp", [-5, -5], [5, 5]), "qp"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_region_indices_are_checked():
    qp = explicit.condensed_qp(*DOUBLE_INTEGRATOR, np.eye(2), np.eye(1), 3)
    law = explicit.solve_explicit(qp, [-5, -5], [5, 5])
    with pytest.raises(ValueError, match="k"):
        law.region(-1)
    with pytest.raises(ValueError, match="hint"):
        law.locate([0.0, 0.0], hint=1.5)
