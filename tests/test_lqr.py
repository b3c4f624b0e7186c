"""Continuous, infinite-horizon and sampled-data LQR (Section 3.6)."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec
from scipy.linalg import expm

from thesislib import lqr

A = np.array([[0.0, 1.0], [-0.5, -0.2]])
B = np.array([[0.0], [1.0]])
Q, R = np.diag([1.0, 0.5]), np.array([[0.3]])


def test_riccati_ode_reaches_the_care_solution_for_long_horizons():
    P_are, _ = lqr.care(A, B, Q, R)
    P_ctrl, _, _ = control.care(A, B, Q, R)
    np.testing.assert_allclose(P_are, P_ctrl)
    _, P = lqr.riccati_ode(A, B, Q, R, np.zeros((2, 2)), 40.0)
    np.testing.assert_allclose(P[0], P_are, atol=1e-8)
    assert np.allclose(P[-1], 0.0)


def test_remark_4_terminal_weight_p_are_keeps_p_constant():
    P_are, _ = lqr.care(A, B, Q, R)
    _, P = lqr.riccati_ode(A, B, Q, R, P_are, 5.0)
    assert np.max(np.abs(P - P_are)) < 1e-8


def test_optimal_cost_equals_the_simulated_cost():
    M = np.diag([0.2, 1.0])
    t, P = lqr.riccati_ode(A, B, Q, R, M, 3.0, t_eval=np.linspace(0, 3, 301))
    gains = np.array([np.linalg.solve(R, B.T @ Pk) for Pk in P])
    q0 = np.array([1.0, 2.0])
    states, running = lqr.simulate_lqr(A, B, Q, R, q0, t, gains)
    assert running + 0.5 * states[-1] @ M @ states[-1] == pytest.approx(lqr.lqr_cost(P[0], q0), rel=1e-6)


def test_sampled_data_matrices_against_quadrature():
    h = 0.3
    data = lqr.sampled_data_matrices(A, B, Q, R, h)
    np.testing.assert_allclose(data.Ad, expm(A * h), atol=1e-13)
    Z = quad_vec(lambda s: expm(A * s), 0, h, epsabs=1e-13)[0]
    np.testing.assert_allclose(data.Bd, Z @ B, atol=1e-12)

    def integrand(t):
        Phi = expm(A * t)
        Gam = quad_vec(lambda s: expm(A * s), 0, t, epsabs=1e-13)[0] @ B
        return np.block([[Phi.T @ Q @ Phi, Phi.T @ Q @ Gam], [Gam.T @ Q @ Phi, R + Gam.T @ Q @ Gam]])

    W = quad_vec(integrand, 0, h, epsabs=1e-12)[0]
    np.testing.assert_allclose(data.Qk, W[:2, :2], atol=1e-10)
    np.testing.assert_allclose(data.Mk, W[:2, 2:], atol=1e-10)
    np.testing.assert_allclose(data.Rk, W[2:, 2:], atol=1e-10)


def test_interval_cost_is_the_exact_continuous_cost():
    h, q0, u = 0.4, np.array([0.7, -0.3]), np.array([0.9])
    data = lqr.sampled_data_matrices(A, B, Q, R, h)

    def integrand(t):
        x = expm(A * t) @ q0 + quad_vec(lambda s: expm(A * s), 0, t)[0] @ B @ u
        return x @ Q @ x + u @ R @ u

    exact = quad_vec(integrand, 0, h, epsabs=1e-12)[0]
    assert q0 @ data.Qk @ q0 + 2 * q0 @ data.Mk @ u + u @ data.Rk @ u == pytest.approx(exact, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_cross_term_removal_is_an_equivalence(seed):
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    A_r = rng.normal(size=(n, n))
    B_r = rng.normal(size=(n, m))
    G = rng.normal(size=(n, n))
    Q_r = G @ G.T
    R_r = np.eye(m) + 0.1 * np.diag(rng.random(m))
    data = lqr.sampled_data_matrices(A_r, B_r, Q_r, R_r, 0.2)
    A_t, Q_t, L = lqr.remove_cross_term(data)
    q, u = rng.normal(size=n), rng.normal(size=m)
    v = u + L @ q
    lhs = q @ data.Qk @ q + 2 * q @ data.Mk @ u + u @ data.Rk @ u
    rhs = q @ Q_t @ q + v @ data.Rk @ v
    assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(data.Ad @ q + data.Bd @ u, A_t @ q + data.Bd @ v, atol=1e-9)


def test_sampled_data_lqr_matches_dlqr_and_the_continuous_limit():
    K, Pi, data = lqr.sampled_data_lqr(A, B, Q, R, 0.1)
    K_d, P_d, _ = control.dlqr(data.Ad, data.Bd, data.Qk, data.Rk, data.Mk)
    np.testing.assert_allclose(K, K_d, atol=1e-9)
    np.testing.assert_allclose(Pi, P_d, atol=1e-9)
    P_c, K_c = lqr.care(A, B, Q, R)
    gaps = []
    for h in (1e-2, 1e-3):
        K_h, Pi_h, _ = lqr.sampled_data_lqr(A, B, Q, R, h)
        gaps.append((np.max(np.abs(Pi_h - P_c)), np.max(np.abs(K_h - K_c))))
    # first order in h: ten times smaller steps, about ten times smaller gaps
    assert gaps[1][0] < 0.2 * gaps[0][0] and gaps[1][1] < 0.2 * gaps[0][1]
    assert gaps[1][0] < 5e-3 and gaps[1][1] < 5e-3


@pytest.mark.parametrize(("args", "argument"), [
    ((np.ones((2, 3)), B, Q, R), "A"),
    ((A, np.ones((3, 1)), Q, R), "B"),
    ((A, B, np.array([[1.0, 2.0], [0.0, 1.0]]), R), "Q must be symmetric"),
    ((A, B, np.diag([1.0, -1.0]), R), "Q must be positive semidefinite"),
    ((A, B, Q, np.array([[0.0]])), "R must be positive definite"),
    ((A, B, Q, np.array([[-1.0]])), "R must be positive definite"),
])
def test_bad_input_raises_value_error(args, argument):
    with pytest.raises(ValueError, match=argument):
        lqr.care(*args)
    with pytest.raises(ValueError, match=argument.split()[0]):
        lqr.sampled_data_matrices(*args, 0.1)


@pytest.mark.parametrize(("call", "argument"), [
    # an indefinite terminal weight made the Riccati ODE run past 40 s with overflows
    (lambda: lqr.riccati_ode([[1, 1], [0, 1]], [[0.5], [1]], np.eye(2), np.eye(1), -np.eye(2), 5), "M"),
    (lambda: lqr.riccati_ode([[1, 1], [0, 1]], [[0.5], [1]], np.eye(2), np.eye(1), np.eye(2), 5,
                             t_eval=[0, np.nan]), "t_eval"),
    (lambda: lqr.riccati_ode([[1, 1], [0, 1]], [[0.5], [1]], np.eye(2), np.eye(1), np.eye(2), 5,
                             t_eval=[0, 6]), "t_eval"),
    (lambda: lqr.riccati_ode(np.eye(2), [[0.5], [1]], np.eye(2), np.eye(1), np.eye(2), None), "T"),
    (lambda: lqr.care([[1j, 0], [0, 1]], [[1], [1]], np.eye(2), np.eye(1)), "A"),
    (lambda: lqr.sampled_data_lqr(np.eye(2), [[0], [1]], np.eye(2), np.eye(1), "0.1"), "h"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()
