"""Path following on the library's one closed loop (issue 27): ``follow`` is ``run_mpc`` with a
:class:`~thesislib.pathfollow.PathFollowingOptimizer`, and the noisy plant of Section 6.3.4
enters through the loop's ``exogenous`` inputs."""

import numpy as np
import pytest

from thesislib import models, pathfollow
from thesislib.mpc import MPCResult, Plan, run_mpc
from thesislib.obstacles import Disc

Q0 = np.array([0.55, 0.1, 0.0])


# -- the loop's exogenous inputs, on a model small enough to solve by hand --------------------
def _integrator_rhs(q, u, ops):
    return [u[0]]


def _drifting_rhs(q, u, ops):
    return [u[0] + u[1]]


INTEGRATOR = models.KinematicModel("integrator", ("x",), ("u",), _integrator_rhs)
DRIFTING = models.KinematicModel("integrator with drift", ("x",), ("u", "w"), _drifting_rhs)


class Proportional:
    """u = -gain x, one control per plan; running cost the sum of squares of what it is given."""

    delta, model, gain = 0.1, INTEGRATOR, 2.0

    def solve(self, t, q, previous):
        u = np.array([[-self.gain * q[0]]])
        return Plan(u=u, control_horizon=1, q=np.array([q, q]), cost=0.0, status="ok",
                    success=True, iterations=0, solve_time=0.0)

    def fallback_law(self, q):
        return np.array([0.0])

    def running_cost(self, q, u, ops):
        return sum(u[j] ** 2 for j in range(u.shape[0]))


def test_exogenous_inputs_reach_the_plant_and_the_running_cost_sees_the_controls_only():
    optimizer, steps = Proportional(), 12
    drift = 0.1 * (1 + np.arange(steps))
    seen = []

    def exogenous(i, q, u):
        seen.append((i, float(q[0]), float(u[0])))
        return [drift[i]]

    run = run_mpc(optimizer, [1.0], steps * optimizer.delta, plant=DRIFTING, plant_substeps=4,
                  exogenous=exogenous)
    # by hand: the right-hand side is constant on each interval, so RK4 is exact
    x, expected, controls = 1.0, [1.0], []
    for i in range(steps):
        u = -optimizer.gain * x
        x = x + optimizer.delta * (u + drift[i])
        controls.append(u)
        expected.append(x)
    np.testing.assert_allclose(run.q[:, 0], expected, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(run.exogenous, drift[:, None])
    np.testing.assert_allclose(run.u[:, 0], controls, rtol=0, atol=1e-13)
    # L = the sum of squares of the inputs it is given: the controls' alone, not the drift's
    np.testing.assert_allclose(run.interval_costs, optimizer.delta * np.array(controls) ** 2,
                               rtol=1e-12, atol=0)
    # the hook sees the step, the plant's state at its start and the applied control
    assert [s[0] for s in seen] == list(range(steps))
    np.testing.assert_allclose([s[1] for s in seen], expected[:-1], atol=1e-13)
    np.testing.assert_allclose([s[2] for s in seen], controls, atol=1e-13)


def test_without_exogenous_inputs_nothing_is_recorded_and_the_plant_must_match():
    run = run_mpc(Proportional(), [1.0], 0.5)
    assert run.exogenous is None
    with pytest.raises(ValueError, match="plant has 1 states and 2 controls"):
        run_mpc(Proportional(), [1.0], 0.5, plant=DRIFTING)
    with pytest.raises(ValueError, match="exogenous: the plant"):
        run_mpc(Proportional(), [1.0], 0.5, exogenous=lambda i, q, u: [0.0])
    with pytest.raises(ValueError, match="exogenous"):
        run_mpc(Proportional(), [1.0], 0.5, plant=DRIFTING, exogenous="noise")
    with pytest.raises(ValueError, match=r"exogenous\(i, q, u\).*step 0"):
        run_mpc(Proportional(), [1.0], 0.5, plant=DRIFTING, exogenous=lambda i, q, u: [0.0, 1.0])
    with pytest.raises(ValueError, match=r"exogenous\(i, q, u\).*step 0"):
        run_mpc(Proportional(), [1.0], 0.5, plant=DRIFTING, exogenous=lambda i, q, u: [np.nan])


# -- follow on run_mpc ----------------------------------------------------------------------
def test_follow_is_run_mpc_with_the_path_following_optimizer():
    path = pathfollow.figure_eight()
    controller = pathfollow.PathFollowingMPC(path)
    result = pathfollow.follow(path, Q0, 3.0, noise=None, controller=controller)
    optimizer = pathfollow.PathFollowingOptimizer(controller)
    direct = run_mpc(optimizer, Q0, 3.0, plant_substeps=10)
    assert isinstance(result.loop, MPCResult)
    np.testing.assert_array_equal(direct.q, result.q)
    np.testing.assert_array_equal(direct.u, result.u)
    np.testing.assert_array_equal(optimizer.record.array("tau"), result.tau)
    np.testing.assert_array_equal(direct.fine_q, result.fine_q)
    assert direct.statuses == result.statuses
    # each plan is the one control applied, and its prediction the unicycle's arc under it
    for plan_q, plan_u in zip(direct.predictions, direct.predicted_controls, strict=True):
        np.testing.assert_allclose(plan_q[1], models.unicycle_exact(plan_q[0], *plan_u[0],
                                                                    [0.1])[0], atol=1e-12)
    np.testing.assert_array_equal(np.vstack(direct.predicted_controls), direct.u)
    assert np.all(direct.predicted_costs > 0) and np.all(direct.iterations >= 0)


def _noisy_reference(q0, controls, noise, delta, substeps):
    """The noisy plant of Section 6.3.4 written out, integrated by RK4 in NumPy."""
    h, q, states = delta / substeps, np.array(q0, dtype=float), [np.array(q0, dtype=float)]
    for u, e in zip(controls, noise, strict=True):
        def rhs(x, u=u, e=e):
            return np.array([(1 + e[0]) * u[0] * np.cos(x[2]) + e[3],
                             (1 + e[1]) * u[0] * np.sin(x[2]) + e[4],
                             (1 + e[2]) * u[1]])
        for _ in range(substeps):
            q = models.rk4_step(rhs, q, h)
        q[2] = np.pi - np.mod(np.pi - q[2], 2 * np.pi)
        states.append(q.copy())
    return np.array(states)


def test_the_noise_enters_the_plant_as_section_6_3_4_writes_it():
    path = pathfollow.figure_eight()
    noise = pathfollow.NoiseModel(seed=4)
    run = pathfollow.follow(path, Q0, 4.0, noise=noise)
    draws = noise.draws(40)
    np.testing.assert_array_equal(run.loop.exogenous, draws)
    reference = _noisy_reference(Q0, run.u, draws, 0.1, 10)
    np.testing.assert_allclose(run.q, reference, rtol=0, atol=1e-12)
    # and it matters: the nominal plant under the same controls ends elsewhere
    nominal = _noisy_reference(Q0, run.u, np.zeros_like(draws), 0.1, 10)
    assert np.max(np.abs(nominal[-1, :2] - run.q[-1, :2])) > 1e-2
    # the seed of follow is the noise's when noise=True
    seeded = pathfollow.follow(path, Q0, 1.0, seed=4)
    np.testing.assert_array_equal(seeded.loop.exogenous, draws[:10])


def test_noise_draws_are_the_successive_draws_of_the_seeded_generator():
    noise = pathfollow.NoiseModel(variances=(0.05, 0.0, 0.02, 0.01, 0.0), seed=11)
    rng = np.random.default_rng(11)
    one_by_one = np.array([rng.normal(0.0, np.sqrt(noise.variances)) for _ in range(30)])
    np.testing.assert_array_equal(noise.draws(30), one_by_one)
    assert noise.draws(0).shape == (0, 5)
    assert np.all(noise.draws(30)[:, [1, 4]] == 0.0)
    assert noise.plant is pathfollow.NOISY_UNICYCLE
    with pytest.raises(ValueError, match="steps"):
        noise.draws(-1)


def test_the_noisy_plant_without_noise_is_the_unicycle():
    rng = np.random.default_rng(2)
    q, u = rng.normal(size=(3, 50)), rng.normal(size=(2, 50))
    free = pathfollow.NOISY_UNICYCLE.f(q, np.vstack([u, np.zeros((5, 50))]))
    np.testing.assert_array_equal(free, models.unicycle.f(q, u))
    e = rng.normal(size=(5, 50))
    noisy = pathfollow.NOISY_UNICYCLE.f(q, np.vstack([u, e]))
    np.testing.assert_allclose(noisy, [(1 + e[0]) * u[0] * np.cos(q[2]) + e[3],
                                       (1 + e[1]) * u[0] * np.sin(q[2]) + e[4],
                                       (1 + e[2]) * u[1]], rtol=1e-14, atol=1e-14)


def test_the_optimizer_falls_back_through_the_loop_where_the_qp_fails():
    path = pathfollow.figure_eight()
    disc = Disc((1.2, 0.1), 0.3, velocity=(-3.0, 0.0))      # faster than the robot: infeasible
    controller = pathfollow.PathFollowingMPC(path)
    run = pathfollow.follow(path, Q0, 2.0, noise=None, controller=controller, obstacles=[disc])
    failed = np.array([s.startswith("fallback: evade") for s in run.statuses])
    assert failed.any()
    np.testing.assert_array_equal(run.fallback, failed)
    assert [s == "fallback" for s in run.loop.sources] == failed.tolist()
    # what the loop applied there is evade's control at the measured pose and instant
    for k in np.flatnonzero(failed):
        again = pathfollow.PathFollowingMPC(path).evade(run.q[k], [disc], run.t[k])
        np.testing.assert_array_equal(run.u[k], again)


def test_the_optimizer_checks_its_arguments():
    path = pathfollow.figure_eight()
    controller = pathfollow.PathFollowingMPC(path)
    with pytest.raises(ValueError, match="controller"):
        pathfollow.PathFollowingOptimizer("controller")
    with pytest.raises(ValueError, match="tau_start"):
        pathfollow.PathFollowingOptimizer(controller, tau_start=1e6)
    with pytest.raises(ValueError, match="obstacles"):
        pathfollow.PathFollowingOptimizer(controller, obstacles=[(0.0, 0.0, 0.1)])
    with pytest.raises(ValueError, match="speed_bounds"):
        pathfollow.PathFollowingOptimizer(
            pathfollow.PathFollowingMPC(path, speed_bounds=(1.0, 4.0)), obstacles=[Disc((0, 0), 0.1)])
    optimizer = pathfollow.PathFollowingOptimizer(controller)
    with pytest.raises(ValueError, match="solve first"):
        optimizer.fallback_law(Q0)
    with pytest.raises(ValueError, match="q"):
        optimizer.solve(0.0, [0.0, 0.0])
    np.testing.assert_array_equal(optimizer.u_max, [controller.v_max, controller.w_max])
    assert optimizer.running_cost(Q0, np.zeros(2)) == 0.0
