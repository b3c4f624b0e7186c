"""The worked examples of Chapter 2 do what the text says."""

import numpy as np
import pytest

from thesislib import geometry, models
from thesislib.book import examples


def _constraint_residual(q):
    """|x' sin(theta) - y' cos(theta)| along a sampled path, by central differences."""
    dq = np.gradient(q, axis=0)
    return np.abs(dq[:, 0] * np.sin(q[:, 2]) - dq[:, 1] * np.cos(q[:, 2]))


def test_parallel_parking_moves_sideways_and_keeps_the_heading():
    run = examples.parallel_parking(lateral_offset=0.8, turning_radius=1.5)
    assert run.final[1] == pytest.approx(-0.8)
    assert run.final[2] == pytest.approx(0.0, abs=1e-12)
    alpha = np.arccos(1 - 0.8 / 3.0)
    assert run.final[0] == pytest.approx(-3.0 * np.sin(alpha))
    curvature = run.u[:, 1] / run.u[:, 0]
    assert np.max(np.abs(curvature)) == pytest.approx(1 / 1.5)


def test_disk_reconfiguration_reaches_the_goal_without_slipping():
    goal = [3.0, 2.0, -np.pi / 2]
    run = examples.disk_reconfiguration([0.0, 0.0, 0.0], goal)
    np.testing.assert_allclose(run.final, goal, atol=1e-12)
    assert np.max(_constraint_residual(run.q)) < 1e-3
    assert [s.v for s in run.segments] == [0.0, 1.0, 0.0]


def test_the_decision_jumps_at_twice_the_minimum_radius():
    r = 1.5
    assert examples.turn_decision([0, 2 * r + 1e-6, np.pi], r) == "left"
    assert examples.turn_decision([0, 2 * r - 1e-6, np.pi], r) == "right"
    left = examples.turn_to_origin([0, 2 * r + 0.05, np.pi], r)
    right = examples.turn_to_origin([0, 2 * r - 0.05, np.pi], r)
    np.testing.assert_allclose(left.final[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(right.final[:2], 0.0, atol=1e-9)
    # Nearby initial states, far-apart trajectories: the first turn goes opposite ways.
    assert left.u[1, 1] > 0 > right.u[1, 1]


def test_dog_backward_obeys_the_rule_and_starts_at_the_origin():
    for final in np.linspace(1.0, 2.0, 6):
        run = examples.dog_backward(final)
        assert run.dog[0] == 0.0 and run.dog[-1] == pytest.approx(final)
        speeds = np.diff(run.dog) / np.diff(run.t)
        np.testing.assert_allclose(np.abs(speeds[1:]), 3.0, rtol=1e-9)
        assert np.all(run.dog >= run.runner - 1e-12) and np.all(run.dog <= run.cyclist + 1e-12)


def test_sampled_dog_is_unique_and_overshoots_by_at_most_one_interval():
    a, b = examples.dog_sampled(0.05), examples.dog_sampled(0.05)
    np.testing.assert_array_equal(a.dog, b.dog)
    overshoot = np.maximum(a.dog - a.cyclist, a.runner - a.dog)
    assert 0 < overshoot.max() <= 4 * 0.05 + 1e-12  # relative speed at most 4v for one delta


def test_linear_trajectory_of_a_rotation_keeps_its_norm():
    x = examples.linear_trajectory([[0, 1], [-1, 0]], [1.0, 0.0], np.linspace(0, 6, 13))
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0)


def test_flat_cubic_path_meets_both_configurations_and_is_feasible():
    start, goal = np.array([0.0, 0.0, 0.0]), np.array([2.0, 1.0, np.pi / 2])
    plan = examples.flat_cubic_path(start, goal, samples=2001)
    np.testing.assert_allclose(plan.q[0], start, atol=1e-12)
    np.testing.assert_allclose(plan.q[-1, :2], goal[:2], atol=1e-12)
    assert geometry.wrap_angle(plan.q[-1, 2] - goal[2]) == pytest.approx(0, abs=1e-12)
    # Driving the unicycle with the geometric inputs (2.36), (2.38) reproduces the path.
    ds = plan.s[1] - plan.s[0]
    u = np.column_stack([plan.v[:-1] + plan.v[1:], plan.w[:-1] + plan.w[1:]]) / 2
    q = models.simulate(models.unicycle, start, u, ds, substeps=1).q
    np.testing.assert_allclose(q[:, :2], plan.q[:, :2], atol=1e-4)


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: examples.parallel_parking(lateral_offset=10.0, turning_radius=1.0),
         "lateral_offset"),
        (lambda: examples.disk_reconfiguration([0, 0], [1, 1, 0]), "q_initial"),
        (lambda: examples.turn_decision([0, 1, 0], -1.0), "min_radius"),
        (lambda: examples.dog_backward(5.0), "final_position"),
        (lambda: examples.flat_cubic_path([0, 0, 0], [1, 1, 0], k=0.0), "k"),
        (lambda: examples.run_segments([0, 0, 0], []), "segments"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()
