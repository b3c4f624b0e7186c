"""Lyapunov's direct method (thesislib.lyapunov) against closed forms, other solvers and simulation."""

import math

import control
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from thesislib import lyapunov, models, tracking

x, y = sp.symbols("x y", real=True)
ZETA = sp.Rational(1, 4)


def test_lie_derivative_matches_finite_differences_along_a_solution():
    f = [y, -x - 2 * ZETA * y + x**3]
    V = x**2 + x * y + 2 * y**2 + x**4
    V_dot = lyapunov.lie_derivative(V, f, [x, y])
    rhs = sp.lambdify([x, y], f)
    v = sp.lambdify([x, y], V)
    sol = solve_ivp(lambda _t, q: rhs(*q), (0, 1), [0.3, -0.2], dense_output=True, rtol=1e-12,
                    atol=1e-12)
    for t in (0.2, 0.5, 0.9):
        h = 1e-5
        numeric = (v(*sol.sol(t + h)) - v(*sol.sol(t - h))) / (2 * h)
        assert float(V_dot.subs({x: sol.sol(t)[0], y: sol.sol(t)[1]})) == pytest.approx(numeric,
                                                                                         abs=1e-7)


def test_lie_derivative_adds_the_partial_in_time():
    t = sp.Symbol("t", real=True)
    V = sp.exp(-t) * x**2
    assert sp.simplify(lyapunov.lie_derivative(V, [-x], [x], t=t) - (-3 * sp.exp(-t) * x**2)) == 0


@pytest.mark.parametrize("zeta", [0.25, 0.7, -0.15])
def test_lyapunov_equation_agrees_with_control_lyap(zeta):
    A = np.array([[0.0, 1.0], [-1.0, -2 * zeta]])
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    P = np.array(lyapunov.lyapunov_equation(A, Q), dtype=float)
    np.testing.assert_allclose(P, control.lyap(A.T, Q), rtol=1e-10, atol=1e-12)
    # Theorem 9: P > 0 exactly when A is strictly stable
    assert (np.linalg.eigvalsh(P).min() > 0) == (zeta > 0)


def test_lyapunov_equation_is_exact_for_rational_data():
    P = lyapunov.lyapunov_equation([[0, 1], [-1, -sp.Rational(1, 2)]])
    assert P == sp.Matrix([[sp.Rational(9, 4), sp.Rational(1, 2)], [sp.Rational(1, 2), 2]])


def test_lyapunov_equation_refuses_a_singular_equation_and_bad_input():
    with pytest.raises(ValueError, match="sum to zero"):
        lyapunov.lyapunov_equation([[0, 1], [-1, 0]])  # eigenvalues +-i
    with pytest.raises(ValueError, match="A must"):
        lyapunov.lyapunov_equation([[1, 2, 3]])
    with pytest.raises(ValueError, match="Q must"):
        lyapunov.lyapunov_equation([[-1, 0], [0, -1]], [[1, 2], [0, 1]])


def test_quadratic_certificate_bounds_hold_on_samples():
    eps = sp.Rational(1, 4)
    f = [y, -x - 2 * ZETA * y - x**3]
    V = x**2 / 2 + x**4 / 4 + y**2 / 2 + eps * x * y
    V_dot = lyapunov.lie_derivative(V, f, [x, y])
    cv, cd = lyapunov.quadratic_certificate(V, [x, y]), lyapunov.quadratic_certificate(V_dot, [x, y])
    assert cv.globally_positive_definite and cv.radially_unbounded and cv.remainder_sign == 1
    assert cd.globally_negative_definite and cd.remainder_sign == -1
    # the certificate's bounds, expr >= lambda_min |q|^2 and expr <= lambda_max |q|^2, on samples
    rng = np.random.default_rng(7)
    points = rng.normal(scale=5.0, size=(2000, 2))
    r2 = np.sum(points**2, axis=1)
    values_v = sp.lambdify([x, y], V)(*points.T)
    values_d = sp.lambdify([x, y], V_dot)(*points.T)
    assert np.all(values_v >= cv.eigenvalues[0] * r2 - 1e-9)
    assert np.all(values_d <= cd.eigenvalues[-1] * r2 + 1e-9)
    # and the matrix is the Hessian at the origin over two
    hessian = sp.hessian(V_dot, (x, y)).subs({x: 0, y: 0}) / 2
    assert sp.simplify(hessian - cd.matrix) == sp.zeros(2, 2)


def test_quadratic_certificate_does_not_certify_what_fails():
    # the softening spring: V' has an odd cubic term, and is positive far away
    P = lyapunov.lyapunov_equation([[0, 1], [-1, -2 * ZETA]])
    V = (sp.Matrix([x, y]).T * P * sp.Matrix([x, y]))[0]
    V_dot = lyapunov.lie_derivative(V, [y, -x - 2 * ZETA * y + x**3], [x, y])
    cert = lyapunov.quadratic_certificate(V_dot, [x, y])
    assert cert.remainder_sign is None and not cert.globally_negative_definite
    assert float(V_dot.subs({x: 2, y: 0})) > 0
    # an indefinite quadratic part with a zero remainder
    indefinite = lyapunov.quadratic_certificate(x**2 - y**2, [x, y])
    assert indefinite.remainder_sign == 0 and not indefinite.globally_positive_definite
    with pytest.raises(ValueError, match="polynomial"):
        lyapunov.quadratic_certificate(sp.cos(x), [x, y])
    with pytest.raises(ValueError, match="second order"):
        lyapunov.quadratic_certificate(x + y**2, [x, y])


def test_level_set_estimate_matches_the_closed_form():
    # x' = -x + x^3, y' = -y with V = x^2 + y^2: V' = -2x^2(1 - x^2) - 2y^2 vanishes first at
    # r = 1/cos^2(phi), so the ball radius and the level are both 1 (at (+-1, 0)).
    f = [-x + x**3, -y]
    V = x**2 + y**2
    est = lyapunov.level_set_estimate(V, lyapunov.lie_derivative(V, f, [x, y]), [x, y], 3.0,
                                      directions=90)
    assert est.ball_radius == pytest.approx(1.0, abs=1e-8)
    assert est.level == pytest.approx(1.0, abs=1e-8)
    assert abs(est.boundary_point[0]) == pytest.approx(1.0, abs=1e-6)


def test_level_set_estimate_agrees_with_brute_force_on_the_softening_oscillator():
    f = [y, -x - 2 * ZETA * y + x**3]
    P = lyapunov.lyapunov_equation([[0, 1], [-1, -2 * ZETA]])
    V = (sp.Matrix([x, y]).T * P * sp.Matrix([x, y]))[0]
    V_dot = lyapunov.lie_derivative(V, f, [x, y])
    est = lyapunov.level_set_estimate(V, V_dot, [x, y], 3.0)
    # brute force: the smallest V on a fine grid where V' >= 0 (away from the origin)
    g = np.linspace(-2.0, 2.0, 1601)
    X, Y = np.meshgrid(g, g)
    vd = sp.lambdify([x, y], V_dot)(X, Y)
    vv = sp.lambdify([x, y], V)(X, Y)
    mask = (vd >= 0) & (X**2 + Y**2 > 1e-4)
    assert est.level == pytest.approx(vv[mask].min(), rel=5e-3)
    assert est.level <= vv[mask].min() + 1e-9
    assert est.ball_radius == pytest.approx(np.sqrt(X[mask] ** 2 + Y[mask] ** 2).min(), abs=5e-3)


def test_level_set_estimate_refuses_a_function_that_is_not_negative_near_the_origin():
    with pytest.raises(ValueError, match="negative just off the origin"):
        lyapunov.level_set_estimate(x**2 + y**2, x**2 - y**2, [x, y], 1.0)
    with pytest.raises(ValueError, match="r_max"):
        lyapunov.level_set_estimate(x**2 + y**2, -(x**2) - y**2, [x, y], -1.0)
    with pytest.raises(ValueError, match="directions"):
        z = sp.Symbol("z")
        lyapunov.level_set_estimate(x**2 + y**2 + z**2, -(x**2), [x, y, z], 1.0, directions=10)
    with pytest.raises(ValueError, match="only on the states"):
        lyapunov.level_set_estimate(x**2 + y**2, -(x**2) - y**2 * sp.Symbol("a"), [x, y], 1.0)


def test_attraction_test_against_the_closed_form_escape_time():
    # x' = -x + x^3: from |x0| > 1 the solution blows up at t* = ln(x0^2/(x0^2 - 1)) / 2
    f = [-x + x**3, -y]
    starts = np.array([[0.5, 0.3], [0.99, 0.0], [1.2, 0.0], [-1.5, 0.1]])
    result = lyapunov.attraction_test(f, [x, y], starts, 30.0, 1e3)
    assert result.converged.tolist() == [True, True, False, False]
    assert result.escaped.tolist() == [False, False, True, True]
    for k in (2, 3):
        x0 = starts[k, 0]
        blow_up = 0.5 * math.log(x0**2 / (x0**2 - 1))
        assert result.end_time[k] < blow_up
        assert result.end_time[k] == pytest.approx(blow_up, abs=1e-3)


def test_attraction_test_checks_its_arguments():
    with pytest.raises(ValueError, match="starts"):
        lyapunov.attraction_test([-x, -y], [x, y], [[0.0, 0.0, 0.0]], 1.0, 10.0)
    with pytest.raises(ValueError, match="inside escape_radius"):
        lyapunov.attraction_test([-x, -y], [x, y], [[20.0, 0.0]], 1.0, 10.0)
    with pytest.raises(ValueError, match="one component per state"):
        lyapunov.attraction_test([-x], [x, y], [[0.1, 0.0]], 1.0, 10.0)


def _figure_eight_reference(scale=4.0):
    # (sin(tau/10), sin(tau/20)) traversed with tau = scale t: v_d, w_d by (2.36), (2.38)
    def p(t):
        return np.array([np.sin(scale * t / 10), np.sin(scale * t / 20)])

    def inputs(t):
        xd, yd = scale / 10 * np.cos(scale * t / 10), scale / 20 * np.cos(scale * t / 20)
        xdd, ydd = -(scale**2) / 100 * np.sin(scale * t / 10), -(scale**2) / 400 * np.sin(scale * t / 20)
        return tracking.flat_inputs(xd, yd, xdd, ydd)

    def pose(t):
        xd, yd = scale / 10 * np.cos(scale * t / 10), scale / 20 * np.cos(scale * t / 20)
        return np.array([*p(t), np.arctan2(yd, xd)])

    return inputs, pose


def test_kanayama_closed_loop_in_the_error_frame_equals_the_robot_in_the_plane():
    inputs, pose = _figure_eight_reference()
    gains = lyapunov.KanayamaGains(1.0, 4.0, 2.0)
    t = np.linspace(0.0, 10.0, 201)
    q0 = np.array([0.3, -0.4, 0.8])
    e0 = tracking.tracking_error(q0, pose(0.0))
    e = lyapunov.track_error_system(e0, t, lambda s: inputs(s)[0], lambda s: inputs(s)[1], gains)

    # independent: the robot (2.17) in world coordinates under the same law, error by (2.39)
    def robot(time, q):
        e_now = tracking.tracking_error(q, pose(time))
        v, w = lyapunov.kanayama_law(e_now, *map(float, inputs(time)), gains)
        return models.unicycle.f(q, [v, w])

    sol = solve_ivp(robot, (0, 10), q0, t_eval=t, method="DOP853", rtol=1e-11, atol=1e-11)
    e_world = tracking.tracking_error(sol.y.T, np.array([pose(s) for s in t]))
    np.testing.assert_allclose(e, e_world, atol=1e-7)


def test_kanayama_lyapunov_derivative_and_bounds_along_a_run():
    gains = lyapunov.KanayamaGains(1.0, 4.0, 2.0)
    V, f, s = lyapunov.kanayama_lyapunov(gains)
    e1, e2, e3, vd, wd = (s[k] for k in ("e1", "e2", "e3", "v_d", "w_d"))
    V_dot = lyapunov.lie_derivative(V, list(f), [e1, e2, e3])
    closed_form = -gains.k_x * e1**2 - vd * sp.Rational(1, 2) * sp.sin(e3) ** 2
    assert sp.simplify(V_dot - closed_form) == 0
    inputs, _ = _figure_eight_reference()
    t = np.linspace(0.0, 30.0, 3001)
    e0 = np.array([-0.3, 0.5, 0.6])
    v_d, w_d = inputs(t)
    e = lyapunov.track_error_system(e0, t, lambda s_: inputs(s_)[0], lambda s_: inputs(s_)[1], gains)
    values = sp.lambdify([e1, e2, e3], V)(*e.T)
    rates = sp.lambdify([e1, e2, e3, vd], V_dot)(*e.T, v_d)
    # V' <= 0, and the closed form agrees with the finite differences of V
    assert np.all(rates <= 1e-15)
    np.testing.assert_allclose(np.gradient(values, t)[1:-1], rates[1:-1], atol=2e-4)
    v_d_dot = np.gradient(v_d, t)
    bounds = lyapunov.kanayama_bounds(e0, v_d, w_d, v_d_dot, gains)
    accel = np.gradient(rates, t)
    assert np.max(np.abs(accel[2:-2])) <= bounds.v_ddot_bound
    assert np.max(np.abs(e[:, :2])) <= bounds.error_bound
    assert np.max(np.abs(np.sin(e[:, 2]))) <= bounds.sin_bound
    assert bounds.level == pytest.approx(values[0])
    # Barbalat's conclusion, and e -> 0 since v_d stays away from zero
    assert bounds.v_min > 0
    assert np.max(np.abs(rates[t > 25])) < 1e-3 * np.max(np.abs(rates))
    assert np.linalg.norm(e[-1]) < 0.05 * np.linalg.norm(e0)


def test_kanayama_arguments():
    with pytest.raises(ValueError, match="k_y"):
        lyapunov.KanayamaGains(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="gains"):
        lyapunov.kanayama_law([0, 0, 0], 1.0, 0.0, gains=(1, 2, 3))
    with pytest.raises(ValueError, match="non-negative"):
        lyapunov.kanayama_bounds([0.1, 0, 0], [-0.1, 0.2], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="one length"):
        lyapunov.kanayama_bounds([0.1, 0, 0], [0.1, 0.2], [0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="increasing"):
        lyapunov.track_error_system([0.1, 0, 0], [0.0, 0.0], lambda t: 1.0, lambda t: 0.0)


def test_kanayama_vddot_bound_holds_over_the_whole_sublevel_set():
    # The bound must hold for every error with V(e) <= V(e0) and every reference value in the
    # box it is computed from, not only along one run: sample both and evaluate V'' exactly.
    # a large k_x, so that the term 2 k_x^2 e1^2 of V'' (attained at e = (rho, 0, 0)) dominates
    gains = lyapunov.KanayamaGains(5.0, 4.0, 2.0)
    V, f, s = lyapunov.kanayama_lyapunov(gains)
    e_syms = [s["e1"], s["e2"], s["e3"]]
    vd, wd, vdd = s["v_d"], s["w_d"], sp.Symbol("vdd", real=True)
    V_dot = lyapunov.lie_derivative(V, list(f), e_syms)
    V_ddot = lyapunov.lie_derivative(V_dot, list(f), e_syms) + sp.diff(V_dot, vd) * vdd
    ddot = sp.lambdify([*e_syms, vd, wd, vdd], V_ddot)
    level = sp.lambdify(e_syms, V)
    e0 = np.array([0.3, -0.5, 0.8])
    v_d, w_d, v_dot = np.array([0.2, 0.9]), np.array([-1.3, 0.4]), np.array([0.5, -0.2])
    bounds = lyapunov.kanayama_bounds(e0, v_d, w_d, v_dot, gains)
    rng = np.random.default_rng(11)
    e = rng.uniform(-1, 1, (200_000, 3)) * [bounds.error_bound, bounds.error_bound, np.pi]
    e = e[level(*e.T) <= bounds.level]
    refs = np.column_stack([rng.uniform(0.2, 0.9, len(e)), rng.uniform(-1.3, 1.3, len(e)),
                            rng.uniform(-0.5, 0.5, len(e))])
    worst = np.max(np.abs(ddot(*e.T, *refs.T)))
    assert worst <= bounds.v_ddot_bound
    assert worst >= 0.3 * bounds.v_ddot_bound  # and the bound is not vacuous (0.44 here)
