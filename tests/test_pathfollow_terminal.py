"""The Riccati terminal cost of the path-following MPC and its decrease condition (Section 6.3.4,
the remark after (6.22))."""

import control
import numpy as np
import pytest

from thesislib import pathfollow, tracking

Q, R, DELTA = np.diag([1.0, 1.0, 0.1]), np.diag([0.1, 0.1]), 0.1


def circle(radius=1.0):
    """A circle: constant curvature, so the linearised model (6.19) is time-invariant."""
    return pathfollow.Path(
        lambda t: np.vstack([radius * np.cos(t), radius * np.sin(t)]), (0.0, 40 * np.pi),
        derivative=lambda t: np.vstack([-radius * np.sin(t), radius * np.cos(t)]),
        second_derivative=lambda t: np.vstack([-radius * np.cos(t), -radius * np.sin(t)]))


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.3, 0.5), (0.11, -1.2), (0.0, 0.4)])
def test_the_discrete_riccati_weight_matches_python_control(v_r, w_r):
    P, K = pathfollow.terminal_weights(v_r, w_r, DELTA, Q, R, terminal="dare")
    Ad, Bd = tracking.discretized_error_model(v_r, w_r, DELTA)
    X, _, G = control.dare(Ad[0], Bd[0], DELTA * Q, DELTA * R)
    np.testing.assert_allclose(P[0], X, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(K[0], G, rtol=1e-8, atol=1e-10)
    # the fixed point of the Riccati recursion, iterated independently from zero
    X = np.zeros((3, 3))
    for _ in range(20_000):
        gain = np.linalg.solve(DELTA * R + Bd[0].T @ X @ Bd[0], Bd[0].T @ X @ Ad[0])
        X = Ad[0].T @ X @ (Ad[0] - Bd[0] @ gain) + DELTA * Q
    np.testing.assert_allclose(P[0], X, rtol=1e-6, atol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(Ad[0] - Bd[0] @ K[0]))) < 1.0


def test_the_continuous_weight_is_the_care_solution_of_the_default_controller():
    P, _ = pathfollow.terminal_weights([0.2, 0.3], [0.4, -0.1], DELTA, Q, R, terminal="care")
    for k, (v, w) in enumerate(((0.2, 0.4), (0.3, -0.1))):
        A, B = tracking.linearized_error_model(v, w)
        np.testing.assert_allclose(P[k], control.care(A, B, Q, R)[0], rtol=1e-10)
    assert pathfollow.PathFollowingMPC(pathfollow.figure_eight()).terminal == "care"


def test_the_ratio_is_the_largest_share_over_random_errors():
    path = pathfollow.figure_eight()
    check = pathfollow.terminal_decrease(path, 3.0, terminal="dare", samples=7)
    _, _, _, v, w = path.reference(check.tau, 3.0)
    _, _, _, v1, w1 = path.reference(check.tau + 3.0 * DELTA, 3.0)
    P, K = pathfollow.terminal_weights(v, w, DELTA, Q, R)
    P1, _ = pathfollow.terminal_weights(v1, w1, DELTA, Q, R)
    Ad, Bd = tracking.discretized_error_model(v, w, DELTA)
    rng = np.random.default_rng(0)
    errors = rng.normal(size=(20_000, 3))
    for k in range(check.tau.size):
        after = errors @ (Ad[k] - Bd[k] @ K[k]).T
        stage = DELTA * (np.einsum("ij,jk,ik->i", errors, Q, errors)
                         + np.einsum("ij,jk,ik->i", errors @ K[k].T, R, errors @ K[k].T))
        share = (np.einsum("ij,jk,ik->i", after, P1[k], after)
                 - np.einsum("ij,jk,ik->i", errors, P[k], errors) + stage) / stage
        assert share.max() <= check.ratio[k] + 1e-9            # the bound holds for every e
        assert share.max() >= check.ratio[k] - 0.05 * (1 + abs(check.ratio[k]))  # and is tight


def test_the_decrease_condition_holds_exactly_at_constant_curvature_with_dare_only():
    exact = pathfollow.terminal_decrease(circle(), 0.5, terminal="dare", samples=5)
    assert exact.holds() and exact.worst > -1e-6              # equality: V_f pays l exactly
    continuous = pathfollow.terminal_decrease(circle(), 0.5, terminal="care", samples=5)
    assert not continuous.holds() and continuous.worst > 0.05  # CARE's P is not the sampled one


def test_along_the_eight_dare_fails_and_its_scaled_weight_holds():
    path = pathfollow.figure_eight()
    plain = pathfollow.terminal_decrease(path, 3.0, terminal="dare", samples=201)
    assert not plain.holds() and 0.1 < plain.worst < 1.0
    scale = plain.scale_needed
    assert scale == pytest.approx(1 / (1 - plain.worst))
    scaled = pathfollow.terminal_decrease(path, 3.0, terminal="dare", scale=scale, samples=201)
    assert scaled.holds() and scaled.worst == pytest.approx(0.0, abs=1e-9)
    smaller = pathfollow.terminal_decrease(path, 3.0, terminal="dare", scale=0.9 * scale,
                                           samples=201)
    assert not smaller.holds()


def test_the_optimal_cost_falls_by_the_stage_cost_on_a_circle_with_dare():
    # time-invariant, bounds inactive: V_N = e'Pe, and it falls by exactly l at each step
    controller = pathfollow.PathFollowingMPC(circle(), horizon=5, nu=0.5, terminal="dare")
    run = pathfollow.value_decrease(controller, [0.02, -0.03, 0.05], 1.0, 3.0)
    assert run.holds() and np.max(np.abs(run.ratio)) < 1e-6
    P, _ = pathfollow.terminal_weights(0.5, 0.5, DELTA, Q, R)
    np.testing.assert_allclose(run.value, np.einsum("ij,jk,ik->i", run.e, P[0], run.e), rtol=1e-6)
    care = pathfollow.value_decrease(
        pathfollow.PathFollowingMPC(circle(), horizon=5, nu=0.5), [0.02, -0.03, 0.05], 1.0, 3.0)
    assert not care.holds()


def test_the_optimal_cost_along_the_eight_falls_with_the_scaled_weight_only():
    path = pathfollow.figure_eight()
    scale = pathfollow.terminal_decrease(path, 3.0, samples=401).scale_needed
    e0, tau0 = [-0.08, 0.14, 0.5], 4.9
    scaled = pathfollow.value_decrease(
        pathfollow.PathFollowingMPC(path, horizon=10, terminal="dare", terminal_scale=scale),
        e0, tau0, 4.0)
    assert scaled.holds()
    plain = pathfollow.value_decrease(pathfollow.PathFollowingMPC(path, horizon=10), e0, tau0, 4.0)
    assert not plain.holds()


def test_a_prebuilt_controller_keeps_its_terminal_cost():
    path = pathfollow.figure_eight()
    controller = pathfollow.PathFollowingMPC(path, terminal="dare")
    run = pathfollow.follow(path, (0.55, 0.1, 0.0), 0.3, controller=controller, noise=False,
                            terminal="dare")
    assert len(run.t) == 4
    with pytest.raises(ValueError, match="terminal"):
        pathfollow.follow(path, (0.55, 0.1, 0.0), 0.3, controller=controller, terminal="care")
    default = pathfollow.follow(path, (0.55, 0.1, 0.0), 0.3, noise=False)
    assert not np.allclose(default.u, run.u)                   # the terminal cost matters


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: pathfollow.PathFollowingMPC(pathfollow.figure_eight(), terminal="lqr"), "terminal"),
    (lambda: pathfollow.PathFollowingMPC(pathfollow.figure_eight(), terminal_scale=0.0),
     "terminal_scale"),
    (lambda: pathfollow.terminal_weights([0.1, 0.2], [0.1], 0.1), "v_r and w_r"),
    (lambda: pathfollow.terminal_weights(0.0, 0.0, 0.1), "Riccati|stabilisable"),
    (lambda: pathfollow.terminal_weights(0.1, 0.1, 0.1, Q=np.ones((3, 2))), "Q"),
    (lambda: pathfollow.terminal_weights(0.1, 0.1, -1.0), "delta"),
    (lambda: pathfollow.terminal_decrease(pathfollow.figure_eight(), 3.0, terminal="x"), "terminal"),
    (lambda: pathfollow.terminal_decrease(pathfollow.figure_eight(), 3.0, scale=-1.0), "scale"),
    (lambda: pathfollow.terminal_decrease(pathfollow.figure_eight(), 3000.0), "nu \\* delta"),
    (lambda: pathfollow.terminal_decrease(lambda t: t, 3.0), "path"),
    (lambda: pathfollow.value_decrease("mpc", [0, 0, 0], 1.0, 1.0), "controller"),
    (lambda: pathfollow.value_decrease(
        pathfollow.PathFollowingMPC(pathfollow.figure_eight(), speed_bounds=(1.0, 5.0)),
        [0, 0, 0], 1.0, 1.0), "speed_bounds"),
    (lambda: pathfollow.value_decrease(pathfollow.PathFollowingMPC(pathfollow.figure_eight()),
                                       [0, 0], 1.0, 1.0), "e0"),
    (lambda: pathfollow.value_decrease(pathfollow.PathFollowingMPC(pathfollow.figure_eight()),
                                       [0.01, 0, 0], 118.0, 1.0), "tau0"),
    # the record divides by the stage cost: zero at the origin, or anywhere with a singular Q
    (lambda: pathfollow.value_decrease(pathfollow.PathFollowingMPC(pathfollow.figure_eight()),
                                       [0, 0, 0], 1.0, 1.0), "e0 must not be zero"),
    (lambda: pathfollow.value_decrease(
        pathfollow.PathFollowingMPC(pathfollow.figure_eight(), Q=np.diag([1.0, 1.0, 0.0])),
        [0.01, 0, 0], 1.0, 1.0), "Q must be positive definite"),
])
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()
