"""Noise, model mismatch and delay in the MPC loop (Section 9.2, item 4)."""

import numpy as np
import pytest

from thesislib import models, mpc, unicycle_mpc
from thesislib.book import studies


@pytest.fixture(scope="module")
def controller():
    return unicycle_mpc.stabilizer()


def test_mismatched_unicycle_scales_speed_and_turn_rate():
    plant = models.mismatched_unicycle(radius_ratio=1.1, axle_ratio=0.8)
    np.testing.assert_allclose(plant.f([0.0, 0.0, np.pi / 2], [1.0, 1.0]),
                               [0.0, 1.1, 1.1 / 0.8], atol=1e-15)
    with pytest.raises(ValueError, match="axle_ratio"):
        models.mismatched_unicycle(axle_ratio=0.0)


def test_delay_applies_each_control_one_interval_later(controller):
    prompt = mpc.run_mpc(controller, [0.0, 1.0, np.pi / 2], 2.0)
    late = mpc.run_mpc(controller, [0.0, 1.0, np.pi / 2], 2.0, delay=1)
    np.testing.assert_array_equal(late.u[0], [0.0, 0.0])
    # the first solve sees the same state in both loops, so its control arrives one step late
    np.testing.assert_allclose(late.u[1], prompt.u[0], atol=1e-9)


def test_measurement_and_actuation_hooks_are_used_and_checked(controller):
    seen = []

    def measurement(i, q):
        seen.append(q.copy())
        return q + 0.01

    run = mpc.run_mpc(controller, [0.0, 1.0, np.pi / 2], 0.3, measurement=measurement,
                      actuation=lambda i, u: 0.5 * u)
    assert len(seen) == 3
    np.testing.assert_allclose(np.abs(run.u).max(), 0.5, atol=1e-6)
    with pytest.raises(ValueError, match=r"measurement\(i, q\).*step 0"):
        mpc.run_mpc(controller, [0.0, 1.0, 0.0], 0.1, measurement=lambda i, q: q[:2])
    with pytest.raises(ValueError, match="delay"):
        mpc.run_mpc(controller, [0.0, 1.0, 0.0], 0.1, delay=-1)


def test_monte_carlo_is_reproducible_for_a_fixed_seed(controller):
    perturbation = studies.Perturbation("all", measurement_std=(0.01, 0.01, 0.02),
                                        actuator_std=(0.05, 0.05), wheel_error=0.1, delay=1)
    runs = [studies.perturbed_run(controller, [0.0, 1.0, np.pi / 2], perturbation,
                                  np.random.default_rng(11), t_final=3.0) for _ in range(2)]
    assert runs[0].closed_loop_cost == runs[1].closed_loop_cost
    np.testing.assert_array_equal(runs[0].distance, runs[1].distance)
    other = studies.perturbed_run(controller, [0.0, 1.0, np.pi / 2], perturbation,
                                  np.random.default_rng(12), t_final=3.0)
    assert other.closed_loop_cost != runs[0].closed_loop_cost


def test_perturbation_validates():
    with pytest.raises(ValueError, match="measurement_std"):
        studies.Perturbation("bad", measurement_std=(0.1, 0.1))
    with pytest.raises(ValueError, match="wheel_error"):
        studies.Perturbation("bad", wheel_error=1.5)
    with pytest.raises(ValueError, match="delay"):
        studies.Perturbation("bad", delay=0.5)


def test_closed_loop_cost_is_not_below_the_best_open_loop_cost(controller):
    open_loop = studies.open_loop_optimizer(t_final=10.0)
    best = studies.best_open_loop_cost([0.0, 1.0, np.pi / 2], open_loop)
    run = mpc.run_mpc(controller, [0.0, 1.0, np.pi / 2], 10.0)
    # same L and horizon; the open loop uses the optimiser's coarser integrator, hence the slack
    assert run.closed_loop_cost >= best - 2e-3
    assert run.closed_loop_cost <= 1.05 * best
