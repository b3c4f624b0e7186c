"""The NumPy, CasADi and SymPy forms of every model agree; the simulators are accurate."""

import numpy as np
import pytest
import sympy as sp

from thesislib import models

MODELS = [models.unicycle, models.car_curvature, models.car_like(), models.car_like(0.7),
          models.wheel_speed_robot(), models.wheel_speed_robot(0.5, 2.0)]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.name}{m.parameters}")
def test_numpy_casadi_and_sympy_forms_agree(model):
    rng = np.random.default_rng(1)
    f_casadi = model.casadi_function()
    q_sym, u_sym = model.symbols()
    f_sympy = sp.lambdify([list(q_sym), list(u_sym)], model.f_sympy(), "numpy")
    for _ in range(50):
        q = rng.uniform(-1.4, 1.4, model.n)  # |phi| < pi/2 for the car
        u = rng.uniform(-2, 2, model.m)
        expected = model.f(q, u)
        np.testing.assert_allclose(np.asarray(f_casadi(q, u)).ravel(), expected, atol=1e-12)
        np.testing.assert_allclose(np.asarray(f_sympy(q, u), dtype=float).ravel(), expected,
                                   atol=1e-12)


def test_vectorised_evaluation_matches_pointwise():
    rng = np.random.default_rng(2)
    Q = rng.normal(size=(3, 20))
    U = rng.normal(size=(2, 20))
    batch = models.unicycle.f(Q, U)
    for k in range(20):
        np.testing.assert_allclose(batch[:, k], models.unicycle.f(Q[:, k], U[:, k]))


def test_wheel_speed_robot_is_the_unicycle_with_v_and_w_from_the_wheels():
    robot = models.wheel_speed_robot(speed_gain=0.5, turn_gain=1.0)
    q, u = np.array([0.3, -1.0, 0.7]), np.array([0.8, -0.2])
    v, w = 0.5 * (u[0] + u[1]), u[0] - u[1]
    np.testing.assert_allclose(robot.f(q, u), models.unicycle.f(q, [v, w]))


def test_input_fields_of_the_driftless_models():
    q, _ = models.unicycle.symbols()
    g1, g2 = models.unicycle.input_fields()
    assert g1 == sp.Matrix([sp.cos(q[2]), sp.sin(q[2]), 0]) and g2 == sp.Matrix([0, 0, 1])
    drift = models.KinematicModel("drifting", ("x",), ("u",), lambda q, u, ops: [q[0] + u[0]])
    with pytest.raises(ValueError, match="drift"):
        drift.input_fields()


def test_rk4_matches_the_exact_arc():
    run = models.simulate(models.unicycle, [0.2, -0.1, 0.4], np.tile([0.8, 0.5], (40, 1)), 0.1)
    t, q = run.t, run.q
    exact = models.unicycle_exact([0.2, -0.1, 0.4], 0.8, 0.5, t)
    np.testing.assert_allclose(q, exact, atol=1e-9)
    straight = models.unicycle_exact([0, 0, np.pi / 4], 1.0, 0.0, [2.0])[0]
    np.testing.assert_allclose(straight, [np.sqrt(2), np.sqrt(2), np.pi / 4])


def test_sampled_feedback_holds_the_control_between_samples():
    def feedback(t, q):
        return np.array([1.0, -q[2]])

    run = models.simulate_feedback(models.unicycle, [0, 0, 1.0], feedback, 2.0, 0.01, delta=0.5)
    t, u = run.t, run.u
    assert np.all(u[:50] == u[0]) and not np.allclose(u[50], u[0])
    continuous = models.simulate_feedback(models.unicycle, [0, 0, 1.0], feedback, 2.0, 0.01)
    q_cont = continuous.q
    # theta' = -theta exactly: theta(t) = exp(-t).
    np.testing.assert_allclose(q_cont[:, 2], np.exp(-t), atol=1e-8)


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: models.unicycle.f([0, 0], [1, 0]), "q"),
        (lambda: models.unicycle.f([0, 0, np.nan], [1, 0]), "q"),
        (lambda: models.unicycle.f([0, 0, 0], [1, 0, 0]), "u"),
        (lambda: models.simulate(models.unicycle, [0, 0, 0], np.ones((3, 3)), 0.1), "controls"),
        (lambda: models.simulate(models.unicycle, [0, 0, 0], np.ones((3, 2)), -0.1), "dt"),
        (lambda: models.car_like(0.0), "wheelbase"),
        (lambda: models.wheel_speed_robot(turn_gain=-1.0), "turn_gain"),
        (lambda: models.simulate_feedback(models.unicycle, [0, 0, 0], lambda t, q: [0, 0],
                                          1.0, 0.1, delta=0.25), "delta"),
        (lambda: models.simulate_feedback(models.unicycle, [0, 0, 0], "k", 1.0, 0.1), "feedback"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_wrap_maps_the_angles_only():
    q = models.unicycle.wrap([1.0, 2.0, 0.3 + 4 * np.pi])
    np.testing.assert_allclose(q, [1.0, 2.0, 0.3])
    car = models.car_like()
    np.testing.assert_allclose(car.wrap([0.0, 0.0, -3 * np.pi, 0.2]), [0.0, 0.0, np.pi, 0.2])


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: models.simulate(models.unicycle, [0, 1j, 0], [[1.0, 0.0]], 0.1), "q0"),
    (lambda: models.simulate(models.unicycle, [0, 0, 0], [[1.0, 0.0]], None), "dt"),
    (lambda: models.simulate(models.unicycle, [0, 0, 0], [[1.0, 0.0]], 0.1, substeps=2.5), "substeps"),
    (lambda: models.simulate_feedback(models.unicycle, [0, 0, 0], lambda t, q: [0, 0], "1", 0.1),
     "t_final"),
    (lambda: models.car_like("1"), "wheelbase"),
    (lambda: models.unicycle_exact([0, 0, 0], 1j, 0.0, [0.1]), "v and w"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()
