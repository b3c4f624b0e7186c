"""Tracking error (2.39), its dynamics (2.42), linearisation (2.44) and a closed loop."""

import control
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import lie, models, tracking


def test_symbolic_derivation_gives_2_42():
    e_dot, s = tracking.derive_error_dynamics()
    e1, e2, e3, v, w, vd, wd = (s[k] for k in ("e1", "e2", "e3", "v", "w", "v_d", "w_d"))
    expected = sp.Matrix([e2 * w - v + vd * sp.cos(e3), -e1 * w + vd * sp.sin(e3), wd - w])
    assert sp.simplify(e_dot - expected) == sp.zeros(3, 1)


def test_symbolic_linearisation_equals_the_numeric_model():
    nonlinear, A, B, s = tracking.derive_linearized_error_model()
    # (2.43) with the input matrix as derived: the second column is (-e2, e1, 1).
    assert sp.simplify(nonlinear[0] - (s["w_d"] * s["e2"] + s["u1"] - s["e2"] * s["u2"])) == 0
    An, Bn = tracking.linearized_error_model(0.7, -0.3)
    sub = {s["v_d"]: 0.7, s["w_d"]: -0.3}
    np.testing.assert_allclose(np.array(A.subs(sub), dtype=float), An)
    np.testing.assert_allclose(np.array(B, dtype=float), Bn)
    assert lie.kalman_rank(A, B) == 3


def test_error_dynamics_match_finite_differences_of_the_error():
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, q_d = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        v, w, vd, wd = rng.uniform(-1, 1, 4)
        h = 1e-6
        e_plus = tracking.tracking_error(q + h * models.unicycle.f(q, [v, w]),
                                         q_d + h * models.unicycle.f(q_d, [vd, wd]))
        e_minus = tracking.tracking_error(q - h * models.unicycle.f(q, [v, w]),
                                          q_d - h * models.unicycle.f(q_d, [vd, wd]))
        numeric = (e_plus - e_minus) / (2 * h)
        e = tracking.tracking_error(q, q_d)
        np.testing.assert_allclose(tracking.error_dynamics(e, v, w, vd, wd), numeric, atol=1e-6)


def test_lqr_tracking_of_a_circle_converges():
    A, B = tracking.linearized_error_model(1.0, 0.4)
    K, _, _ = control.lqr(A, B, np.eye(3), np.eye(2))
    run = tracking.track_constant_reference([0.5, -0.6, 0.5], [0, 0, 0], 1.0, 0.4, K, 15.0)
    assert np.linalg.norm(run.e[0]) > 0.5
    assert np.linalg.norm(run.e[-1]) < 1e-3


def test_flat_inputs_of_a_circle():
    t = np.linspace(0, 5, 11)
    radius, rate = 2.0, 0.5
    xd, yd = -radius * rate * np.sin(rate * t), radius * rate * np.cos(rate * t)
    xdd, ydd = -radius * rate**2 * np.cos(rate * t), -radius * rate**2 * np.sin(rate * t)
    v, w = tracking.flat_inputs(xd, yd, xdd, ydd)
    np.testing.assert_allclose(v, radius * rate)
    np.testing.assert_allclose(w, rate)


def test_bad_input():
    with pytest.raises(ValueError, match="K"):
        tracking.track_constant_reference([0, 0, 0], [0, 0, 0], 1, 0, np.eye(3), 1.0)
    with pytest.raises(ValueError, match="q_d"):
        tracking.tracking_error([0, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="speed"):
        tracking.flat_inputs([0.0], [0.0], [1.0], [1.0])


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(1e-3, 1.0))
@settings(deadline=None, max_examples=60)
def test_the_closed_form_hold_of_the_error_model_is_the_matrix_exponential(v, w, h):
    from thesislib import lqr

    A, B = tracking.linearized_error_model(v, w)
    Ad, Bd = lqr.zero_order_hold(A, B, h)
    Ad_closed, Bd_closed = tracking.discretized_error_model([v], [w], h)
    np.testing.assert_allclose(Ad_closed[0], Ad, atol=1e-9)
    np.testing.assert_allclose(Bd_closed[0], Bd, atol=1e-9)
