"""Disc obstacles, static and moving, in the point-stabilising MPC (Section 9.2, item 3)."""

import numpy as np
import pytest

from thesislib import geometry, mpc, sweep
from thesislib.book import studies
from thesislib.feedback import TargetSet


@pytest.fixture(scope="module")
def optimizer():
    return mpc.stabilizer(obstacle_slots=3, max_obstacle_speed=0.3)


def test_disc_validates_its_arguments():
    with pytest.raises(ValueError, match="radius"):
        geometry.Disc((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="radius"):
        geometry.Disc((0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="velocity"):
        geometry.Disc((0.0, 0.0), 1.0, velocity=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="center"):
        geometry.Disc((np.nan, 0.0), 1.0)


def test_moving_disc_prediction_is_exact_for_constant_velocity():
    disc = geometry.Disc((1.0, -2.0), 0.5, velocity=(0.3, 0.4))
    t = np.linspace(0.0, 10.0, 11)
    expected = np.c_[1.0 + 0.3 * t, -2.0 + 0.4 * t]
    np.testing.assert_allclose(disc.center_at(t), expected, rtol=0, atol=1e-14)
    # the constraint the MPC imposes is the same disc, evaluated where it will be
    point = np.array([2.0, 1.0])
    for time in (0.0, 3.7, 8.0):
        inflated = (0.5 + 0.1) ** 2 - np.sum((point - expected[0] - time * np.r_[0.3, 0.4]) ** 2)
        assert disc.constraint(point, time, 0.1) == pytest.approx(inflated, abs=1e-12)


def test_closest_approach_against_dense_sampling():
    disc = geometry.Disc((-3.0, 1.0), 0.4, velocity=(0.5, -0.1))
    t = np.linspace(2.0, 9.0, 200_001)
    dense = disc.distance(np.tile([0.5, 0.2], (t.size, 1)), t).min()
    assert disc.closest_approach((0.5, 0.2), 2.0, 9.0) == pytest.approx(dense, abs=1e-8)


def test_obstacle_covering_start_or_goal_is_refused(optimizer):
    with pytest.raises(ValueError, match="obstacles: .* covers the start"):
        mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[geometry.Disc((1.0, 1.1), 0.3)],
                      optimizer=optimizer)
    passing_goal = geometry.Disc((-3.0, 0.0), 0.2, velocity=(0.2, 0.0))   # at the goal at 15 s
    with pytest.raises(ValueError, match="obstacles: .* of the goal"):
        mpc.stabilize([1.0, 1.0, 0.0], 20.0, obstacles=[passing_goal], optimizer=optimizer)
    with pytest.raises(ValueError, match="obstacles"):
        mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[((0.0, 0.0), 1.0)], optimizer=optimizer)


def test_prebuilt_optimizer_must_have_room_and_speed_for_the_obstacles(optimizer):
    discs = [geometry.Disc((0.5 + k, 3.0), 0.1) for k in range(4)]
    with pytest.raises(ValueError, match="obstacle slots"):
        mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=discs, optimizer=optimizer)
    fast = geometry.Disc((3.0, 3.0), 0.1, velocity=(0.5, 0.0))
    with pytest.raises(ValueError, match="max_obstacle_speed"):
        mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[fast], optimizer=optimizer)


def test_obstacle_in_the_way_is_avoided_and_goal_reached(optimizer):
    free = mpc.stabilize([1.5, 1.5, np.pi], 20.0, optimizer=optimizer)
    disc = geometry.Disc((0.75, 0.75), 0.25)
    # without the constraint the robot's path crosses the disc
    assert disc.distance(free.fine_q, free.fine_t).min() < 0
    run = mpc.stabilize([1.5, 1.5, np.pi], 20.0, obstacles=[disc], optimizer=optimizer)
    assert run.clearance_certificate > 0
    assert np.isfinite(run.first_entry(TargetSet()))


def test_zero_collisions_on_seeded_scenes(optimizer):
    outcomes = [studies.obstacle_run(studies.random_obstacle_scene(rng), optimizer)
                for rng in sweep.case_generators(2026, 6)]
    assert all(not o.collided for o in outcomes)
    assert all(o.reached for o in outcomes)
    # the discs were in the way: some run came within 0.1 m of a disc's boundary
    assert min(o.min_clearance for o in outcomes) < 0.1


def test_scene_generator_is_reproducible():
    first = studies.random_obstacle_scene(np.random.default_rng(5))
    second = studies.random_obstacle_scene(np.random.default_rng(5))
    np.testing.assert_array_equal(first.q0, second.q0)
    assert first.obstacles == second.obstacles
    with pytest.raises(ValueError, match="rng"):
        studies.random_obstacle_scene(5)


def test_obstacle_parameters_layout():
    discs = [geometry.Disc((1.0, 2.0), 0.5, velocity=(0.1, 0.2))]
    p = mpc.obstacle_parameters(discs, 2)
    np.testing.assert_allclose(p[:5], [1.0, 2.0, 0.1, 0.2, 0.5])
    assert p[9] == 0.0
    with pytest.raises(ValueError, match="slots"):
        mpc.obstacle_parameters(discs * 3, 2)


def test_timed_constraint_needs_parameters():
    from thesislib import models, ocp
    with pytest.raises(ValueError, match="n_parameters"):
        mpc.SampledDataMPC(models.unicycle, ocp.running_cost, delta=0.1, Tp=1.0, n_parameters=2)
    controller = mpc.SampledDataMPC(
        models.unicycle, ocp.running_cost, delta=0.1, Tp=1.0, u_min=(-1, -1), u_max=(1, 1),
        timed_constraint=lambda q, t, p, ops: [q[0] - p[0] - t], n_parameters=1)
    with pytest.raises(ValueError, match="parameters"):
        controller.solve(0.0, [0.0, 1.0, 0.0])
    plan = controller.solve(0.0, [-1.0, 1.0, 0.0], parameters=[-1.0])
    # x <= -1 + t at every predicted instant: the robot cannot outrun the moving wall
    t = 0.1 * np.arange(1, 11)
    assert plan.success and np.all(plan.q[1:, 0] <= -1.0 + t + 1e-6)


def test_formation_keeps_clear_of_a_moving_disc():
    from thesislib import formation as fm
    diamond = fm.Formation.diamond(spacing=1.0, margin=0.5)
    q0s = fm.scattered_placement(diamond, heading=0.1, spread=0.25, heading_spread=0.3, seed=1)
    goal = np.array([16.0, 4.0, 0.245])
    crossing = geometry.Disc((8.0, -1.0), 0.5, velocity=(0.0, 0.3))
    laws = fm.formation_laws(diamond)
    free = fm.simulate(diamond, q0s, goal, 25.0, laws=laws, check_online=False)
    # without the constraint a vehicle would run into the disc
    assert min(crossing.distance(v.q, v.t).min() for v in free.vehicles.values()) < 0
    run = fm.simulate(diamond, q0s, goal, 25.0, laws=laws, obstacles=[crossing],
                      check_online=False)
    assert run.obstacle_distance() > 0
    assert run.goal_error() < 0.06
    with pytest.raises(ValueError, match="covers the goal"):
        fm.simulate(diamond, q0s, goal, 25.0, laws=laws, check_online=False,
                    obstacles=[geometry.Disc((16.0, -6.0), 0.5, velocity=(0.0, 0.5))])
