"""k_aux (5.2)/(6.5) and the bang-bang feedbacks (5.14)-(5.19)."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import feedback

coordinates = st.floats(-3, 3, allow_nan=False)
headings = st.floats(-10, 10, allow_nan=False)


@given(coordinates, coordinates, headings)
def test_k_aux_is_bounded_and_follows_its_two_cases(x, y, theta):
    v, w = feedback.k_aux([x, y, theta])
    assert abs(w) <= 1.0
    if np.hypot(x, y) <= 0.05:      # the closed ball (the analysis of 6.2.2)
        assert v == 0.0
    else:
        assert v == pytest.approx(0.1)
        # it turns towards the origin: the heading error and w have opposite signs
        error = feedback.wrap_angle(theta - feedback.heading_to_origin(x, y))
        assert w * error <= 0.0


def test_k_aux_examples():
    np.testing.assert_allclose(feedback.k_aux([2.0, 0.0, np.pi]), [0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(feedback.k_aux([0.0, 1.0, np.pi / 2]), [0.1, -1.0])
    np.testing.assert_allclose(feedback.k_aux([0.0, 0.0, 0.4]), [0.0, -np.pi / 4 * 0.4])
    # theta - phi = 2 pi - 0.2 is a heading error of -0.2 once wrapped
    np.testing.assert_allclose(feedback.k_aux([-1.0, 0.0, 2 * np.pi - 0.2]), [0.1, np.pi / 4 * 0.2])


@settings(max_examples=50)
@given(coordinates, coordinates, headings)
def test_k_aux_casadi_agrees_with_numpy(x, y, theta):
    q = ca.SX.sym("q", 3)
    f = ca.Function("k", [q], [feedback.k_aux_casadi(q)])
    r = np.hypot(x, y)
    a = feedback.wrap_angle(theta - feedback.heading_to_origin(x, y))
    if abs(r - 0.05) < 1e-9 or abs(abs(a) - np.pi) < 1e-9:
        return  # on a discontinuity the two forms may pick different sides
    np.testing.assert_allclose(np.asarray(f([x, y, theta])).ravel(), feedback.k_aux([x, y, theta]),
                               atol=1e-12)


@given(coordinates, coordinates, headings,
       st.lists(st.floats(-2, 2, allow_nan=False), min_size=8, max_size=8))
def test_bang_bang_takes_only_extreme_values_outside_sigma_and_zero_inside(x, y, theta, lam):
    law = feedback.BangBangFeedback()
    u = law([x, y, theta], np.reshape(lam, (2, 4)))
    if law.target.contains([x, y, theta]):
        assert np.all(u == 0.0)
    else:
        assert u[0] in law.u_min[:1] + law.u_max[:1]
        assert u[1] in (law.u_min[1], law.u_max[1])
    assert tuple(u) == law.scalar(x, y, theta, np.reshape(lam, (2, 4)))


def test_bang_bang_sign_follows_the_switching_function():
    law = feedback.BangBangFeedback(u_min=(-1.0, -1.0), u_max=(1.0, 1.0))
    q = np.array([1.0, 0.5, 0.3])
    Lambda = np.zeros((2, 4))
    Lambda[0, 0], Lambda[1, 0] = 50.0, -50.0   # push sigma_1 positive, sigma_2 negative
    np.testing.assert_array_equal(law(q, Lambda), [1.0, -1.0])
    np.testing.assert_allclose(law.sigma(q, Lambda),
                               feedback.default_sigma_aux(q) + Lambda @ np.r_[1.0, q])


def test_target_set():
    sigma = feedback.TargetSet()
    assert sigma.contains([0.03, 0.0, 0.05]) and sigma.contains([0.0, 0.0, 2 * np.pi])
    assert not sigma.contains([0.06, 0.0, 0.0]) and not sigma.contains([0.0, 0.0, 0.2])


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: feedback.k_aux([0.0, 1.0]), "q"),
    (lambda: feedback.k_aux([0.0, np.nan, 1.0]), "q"),
    (lambda: feedback.BangBangFeedback()([0, 1, 0], np.zeros((3, 4))), "Lambda"),
    (lambda: feedback.BangBangFeedback(u_min=(1.0, 0.0), u_max=(0.0, 1.0)), "u_min"),
    (lambda: feedback.TargetSet(radius=-1.0), "radius"),
])
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_normalized_switching_parameters_fix_the_constant_term():
    Lambda = np.array([[-2.0, 1.0, 0.5, 3.0], [0.0, 1.0, -1.0, 2.0]])
    normalized, scales = feedback.normalize_switching_parameters(Lambda)
    assert normalized[0, 0] == -1.0 and normalized[1, 0] == 0.0
    assert np.allclose(normalized, Lambda * scales[:, None]) and np.all(scales > 0)
    with pytest.raises(ValueError, match="Lambda"):
        feedback.normalize_switching_parameters([[1.0]])


def test_pure_switching_surfaces_are_scale_invariant():
    pure = feedback.BangBangFeedback(with_aux=False)
    rng = np.random.default_rng(7)
    for _ in range(200):
        q = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)]
        Lambda = rng.normal(size=(2, 4))
        np.testing.assert_allclose(pure.sigma(q, Lambda), Lambda @ np.r_[1.0, q])
        scaled = Lambda * rng.uniform(0.1, 10.0, size=(2, 1))
        np.testing.assert_array_equal(pure(q, Lambda), pure(q, scaled))
        assert pure.scalar(*q, Lambda) == tuple(pure(q, Lambda))
    with pytest.raises(ValueError, match="with_aux"):
        feedback.BangBangFeedback(with_aux="no")


def test_normalised_search_fixes_the_constants():
    from thesislib import unicycle_mpc
    searcher = unicycle_mpc.BangBangMPC(feedback=feedback.BangBangFeedback(with_aux=False), Tc=0.2)
    start = np.random.default_rng(3).normal(size=(2, 2, 4))
    q = np.array([1.0, 0.5, 2.0])
    found = searcher.search(q, start, normalized=True)
    assert set(np.unique(found.Lambdas[..., 0])) <= {-1.0, 0.0, 1.0}
    np.testing.assert_array_equal(found.Lambdas[..., 0], np.sign(start[..., 0]))
    assert found.objective <= searcher.objective(q, start) + 1e-12
