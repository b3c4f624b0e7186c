"""Direct transcriptions of the test problem (5.7)."""

import numpy as np
import pytest

from thesislib import models, ocp

Q0 = ocp.TEST_PROBLEM_Q0
CASES = [(p, i, f) for p in ocp.PARAMETERIZATIONS for i in ("euler", "rk4")
         for f in ("simultaneous", "single_shooting")]


@pytest.mark.parametrize(("parameterization", "integrator", "formulation"), CASES)
def test_every_transcription_satisfies_its_dynamics(parameterization, integrator, formulation):
    method = ocp.DirectMethod(parameterization, T=10.0, N=40, integrator=integrator,
                              formulation=formulation)
    result = method.solve(Q0)
    assert result.success, result.status
    assert result.defect < 1e-8
    assert np.all(result.u <= 1 + 1e-7) and np.all(result.u >= -1 - 1e-7)
    # the reported cost is the cost of the reported controls
    assert result.cost == pytest.approx(
        method.objective(Q0, result.parameters), rel=1e-6, abs=1e-9)


def test_piecewise_constant_optimum_is_no_worse_than_the_k_aux_guess():
    method = ocp.DirectMethod("piecewise_constant")
    result = method.solve(Q0)
    guess_controls, _ = method.kaux_guess(Q0)
    assert result.guess_cost == pytest.approx(method.objective(Q0, guess_controls.ravel()))
    assert result.cost <= result.guess_cost
    assert result.final_distance < 0.05


def test_polynomial_parameterisation_reproduces_an_exact_cubic():
    coefficients = np.array([[0.2, -0.5, 0.9, -0.4], [0.1, 0.3, -0.7, 0.2]])
    t = np.linspace(0, 20, 101)
    u = coefficients @ np.vstack([(t / 20) ** k for k in range(4)])
    np.testing.assert_allclose(ocp.fit_polynomial(t, u.T, 3, 20.0), coefficients, atol=1e-12)
    np.testing.assert_allclose(ocp.polynomial_controls(coefficients, t, 20.0), u.T, atol=1e-14)
    method = ocp.DirectMethod("polynomial", degree=3)
    grid_u = method.controls(Q0, coefficients.ravel(order="F"))
    np.testing.assert_allclose(grid_u, u.T[:-1], atol=1e-14)
    raw = ocp.DirectMethod("polynomial", degree=3, polynomial_basis="raw")
    raw_coefficients = coefficients / 20.0 ** np.arange(4)
    np.testing.assert_allclose(raw.controls(Q0, raw_coefficients.ravel(order="F")), u.T[:-1],
                               atol=1e-12)


def test_affine_feedback_controls_are_affine_in_the_state():
    method = ocp.DirectMethod("affine_feedback", T=5.0, N=20)
    K = np.array([[0.1, -0.2, 0.05], [0.3, 0.0, -0.4]])
    F = np.array([0.2, -0.1])
    parameters = np.r_[K.ravel(order="F"), F]
    u = method.controls(Q0, parameters)
    states = method.replay(Q0, u)[:, :3]
    np.testing.assert_allclose(u, states[:-1] @ K.T + F, atol=1e-12)


def test_continuous_cost_converges_to_the_discrete_rk4_cost():
    result = ocp.solve_direct("piecewise_constant", integrator="rk4", N=100)
    assert ocp.continuous_cost(Q0, result.t, result.u) == pytest.approx(result.cost, rel=1e-3)


def test_solve_direct_caches_the_transcription():
    a = ocp.solve_direct("polynomial", Q0, T=20.0, N=100)
    b = ocp.solve_direct("polynomial", Q0, T=20.0, N=100)
    assert a.cost == b.cost
    assert ocp._cached_method.cache_info().hits >= 1


@pytest.mark.parametrize(("kwargs", "argument"), [
    ({"q0": (0.0, 1.0)}, "q0"),
    ({"q0": (0.0, np.inf, 0.0)}, "q0"),
    ({"N": 0}, "N"),
    ({"T": 0.0}, "T"),
    ({"T": -1.0}, "T"),
    ({"u_min": (1.0, -1.0), "u_max": (0.0, 1.0)}, "u_min"),
    ({"integrator": "heun"}, "integrator"),
])
def test_bad_input_names_the_argument(kwargs, argument):
    with pytest.raises(ValueError, match=argument):
        ocp.solve_direct("piecewise_constant", **kwargs)


def test_unknown_parameterisation_is_rejected():
    with pytest.raises(ValueError, match="parameterization"):
        ocp.solve_direct("spline", Q0)
    with pytest.raises(ValueError, match="formulation"):
        ocp.DirectMethod("polynomial", formulation="collocation")


def test_a_turned_heading_is_the_same_problem():
    plain = ocp.solve_direct("piecewise_constant", (0, 1, np.pi / 2))
    turned = ocp.solve_direct("piecewise_constant", (0, 1, np.pi / 2 + 2 * np.pi))
    assert turned.cost == pytest.approx(plain.cost, rel=1e-9)


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1, 0), N=20, initial_parameters=np.full(40,
                                                                                                np.nan)),
     "initial_parameters"),
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1, 0), u_min=(np.nan, -1)), "u_min"),
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1, 0), N=None), "N"),
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1, 0), N=np.inf), "N"),
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1, 0), T="20"), "T"),
    (lambda: ocp.solve_direct("piecewise_constant", (0, 1j, 0)), "q0"),
    (lambda: ocp.DirectMethod("polynomial", degree=2.5), "degree"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_a_model_the_test_problem_is_not_stated_for_is_refused():
    # L (5.7) and the terminal cost read (x, y, theta): a four-state car would be optimised for
    # a cost of its first three states and reported as solved
    with pytest.raises(ValueError, match="stated for the unicycle's pose"):
        ocp.DirectMethod(model=models.car_like(), N=10)
    with pytest.raises(ValueError, match="stated for the unicycle's pose"):
        ocp.DirectMethod(model=models.double_integrator, N=10, u_min=(-1,), u_max=(1,))
    mismatched = ocp.DirectMethod(model=models.mismatched_unicycle(radius_ratio=1.1), N=10)
    assert mismatched.model.n == 3
