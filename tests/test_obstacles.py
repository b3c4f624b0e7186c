"""Disc obstacles, static and moving, in the point-stabilising MPC (Section 9.2, item 3)."""

import numpy as np
import pytest

from thesislib import geometry, mpc, sweep, unicycle_mpc
from thesislib.book import studies
from thesislib.feedback import TargetSet
from thesislib.obstacles import Disc, Rectangle


@pytest.fixture(scope="module")
def optimizer():
    return unicycle_mpc.stabilizer(obstacle_slots=3, max_obstacle_speed=0.3)


def test_disc_validates_its_arguments():
    with pytest.raises(ValueError, match="radius"):
        Disc((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="radius"):
        Disc((0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="velocity"):
        Disc((0.0, 0.0), 1.0, velocity=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="centre"):
        Disc((np.nan, 0.0), 1.0)


def test_moving_disc_prediction_is_exact_for_constant_velocity():
    disc = Disc((1.0, -2.0), 0.5, velocity=(0.3, 0.4))
    t = np.linspace(0.0, 10.0, 11)
    expected = np.c_[1.0 + 0.3 * t, -2.0 + 0.4 * t]
    np.testing.assert_allclose(disc.centre_at(t), expected, rtol=0, atol=1e-14)
    # the constraint the MPC imposes is the same disc, evaluated where it will be
    point = np.array([2.0, 1.0])
    for time in (0.0, 3.7, 8.0):
        inflated = (0.5 + 0.1) ** 2 - np.sum((point - expected[0] - time * np.r_[0.3, 0.4]) ** 2)
        assert disc.constraint(point, time, 0.1) == pytest.approx(inflated, abs=1e-12)


def test_closest_approach_against_dense_sampling():
    disc = Disc((-3.0, 1.0), 0.4, velocity=(0.5, -0.1))
    t = np.linspace(2.0, 9.0, 200_001)
    dense = disc.distance(np.tile([0.5, 0.2], (t.size, 1)), t).min()
    assert disc.closest_approach((0.5, 0.2), 2.0, 9.0) == pytest.approx(dense, abs=1e-8)


def test_obstacle_covering_start_or_goal_is_refused(optimizer):
    with pytest.raises(ValueError, match="obstacles: .* covers the start"):
        unicycle_mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[Disc((1.0, 1.1), 0.3)],
                      optimizer=optimizer)
    passing_goal = Disc((-3.0, 0.0), 0.2, velocity=(0.2, 0.0))   # at the goal at 15 s
    with pytest.raises(ValueError, match="obstacles: .* of the goal"):
        unicycle_mpc.stabilize([1.0, 1.0, 0.0], 20.0, obstacles=[passing_goal], optimizer=optimizer)
    with pytest.raises(ValueError, match="obstacles"):
        unicycle_mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[((0.0, 0.0), 1.0)], optimizer=optimizer)


def test_prebuilt_optimizer_must_have_room_and_speed_for_the_obstacles(optimizer):
    discs = [Disc((0.5 + k, 3.0), 0.1) for k in range(4)]
    with pytest.raises(ValueError, match="obstacle slots"):
        unicycle_mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=discs, optimizer=optimizer)
    fast = Disc((3.0, 3.0), 0.1, velocity=(0.5, 0.0))
    with pytest.raises(ValueError, match="max_obstacle_speed"):
        unicycle_mpc.stabilize([1.0, 1.0, 0.0], 2.0, obstacles=[fast], optimizer=optimizer)


def test_obstacle_in_the_way_is_avoided_and_goal_reached(optimizer):
    free = unicycle_mpc.stabilize([1.5, 1.5, np.pi], 20.0, optimizer=optimizer)
    disc = Disc((0.75, 0.75), 0.25)
    # without the constraint the robot's path crosses the disc
    assert disc.distance(free.fine_q, free.fine_t).min() < 0
    run = unicycle_mpc.stabilize([1.5, 1.5, np.pi], 20.0, obstacles=[disc], optimizer=optimizer)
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
    discs = [Disc((1.0, 2.0), 0.5, velocity=(0.1, 0.2))]
    p = unicycle_mpc.obstacle_parameters(discs, 2)
    np.testing.assert_allclose(p[:5], [1.0, 2.0, 0.1, 0.2, 0.5])
    assert p[9] == 0.0
    with pytest.raises(ValueError, match="slots"):
        unicycle_mpc.obstacle_parameters(discs * 3, 2)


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
    crossing = Disc((8.0, -1.0), 0.5, velocity=(0.0, 0.3))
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
                    obstacles=[Disc((16.0, -6.0), 0.5, velocity=(0.0, 0.5))])


# -- the obstacle protocol (thesislib.obstacles) against independent references ---------------

def _sampled_segment_clearance(obstacle, a, b, t_start=0.0, t_end=0.0, samples=200_001):
    s = np.linspace(0.0, 1.0, samples)
    points = np.asarray(a) + s[:, None] * (np.asarray(b) - np.asarray(a))
    return float(np.min(obstacle.distance(points, t_start + s * (t_end - t_start))))


@pytest.mark.parametrize("case", range(40))
def test_segment_clearance_is_the_minimum_over_the_segment(case):
    """The exact clearance of a segment (moving disc, rectangle) is the dense-sampling minimum
    within the sampling's resolution, and never above it."""
    rng = np.random.default_rng(case)
    a, b = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
    disc = Disc(rng.uniform(-2, 2, 2), rng.uniform(0.2, 1.5), velocity=rng.uniform(-1, 1, 2))
    exact = disc.segment_clearance(a, b, 0.5, 2.5)
    sampled = _sampled_segment_clearance(disc, a, b, 0.5, 2.5)
    assert exact <= sampled + 1e-12
    assert sampled - exact < 1e-6
    x0, y0 = rng.uniform(-2, 1, 2)
    box = Rectangle(x0, x0 + rng.uniform(0.1, 2), y0, y0 + rng.uniform(0.1, 2))
    exact = box.segment_clearance(a, b)
    sampled = _sampled_segment_clearance(box, a, b)
    assert exact <= sampled + 1e-12
    assert sampled - exact < 1e-4


@pytest.mark.parametrize("case", range(40))
def test_meets_agrees_with_the_sign_of_the_distance_along_the_piece(case):
    """``meets`` (exact) agrees with dense samples of an arc or a line wherever the samples'
    smallest distance is clearly away from zero."""
    rng = np.random.default_rng(100 + case)
    centre = rng.uniform(-1, 1, 2)
    radius = rng.uniform(0.5, 3)
    angle0, sweep = rng.uniform(-np.pi, np.pi), rng.uniform(-2 * np.pi, 2 * np.pi)
    start = centre + radius * np.array([np.cos(angle0), np.sin(angle0)])
    end = centre + radius * np.array([np.cos(angle0 + sweep), np.sin(angle0 + sweep)])
    arc = geometry.Piece("arc", start, end, centre=centre, radius=radius, angle0=angle0,
                         sweep=sweep)
    points = arc.at(np.linspace(0.0, arc.length, 100_001))
    for obstacle in (Disc(rng.uniform(-2, 2, 2), rng.uniform(0.2, 1.5)),
                     Rectangle(-0.5, rng.uniform(0, 1), -0.5, rng.uniform(0, 1))):
        smallest = float(np.min(obstacle.distance(points)))
        if abs(smallest) > 1e-3:
            assert obstacle.meets(arc) == (smallest < 0)


def test_constraint_sign_matches_the_distance_in_numpy_and_casadi():
    """``constraint(p, t, c) <= 0`` exactly when ``distance(p, t) >= c``, in NumPy and in CasADi."""
    import casadi as ca
    rng = np.random.default_rng(7)
    shapes = (Disc((0.3, -0.2), 0.7, velocity=(0.2, 0.1)), Rectangle(-1.0, 0.5, -0.2, 0.9))
    p_sym, t_sym = ca.SX.sym("p", 2), ca.SX.sym("t")
    for obstacle in shapes:
        g = ca.Function("g", [p_sym, t_sym], [obstacle.constraint(p_sym, t_sym, 0.25, ca)])
        for _ in range(200):
            p, t = rng.uniform(-2, 2, 2), rng.uniform(0, 2)
            d = float(obstacle.distance(p, t))
            if abs(d - 0.25) < 1e-9:
                continue
            value = obstacle.constraint(p, t, 0.25, np)
            assert (value <= 0) == (d >= 0.25)
            assert abs(float(g(p, t)) - value) < 1e-9


def test_as_obstacles_checks_what_it_is_given():
    from thesislib.obstacles import as_obstacles
    moving = Disc((0.0, 0.0), 1.0, velocity=(1.0, 0.0))
    assert as_obstacles(moving) == (moving,)
    with pytest.raises(ValueError, match=r"obstacles\[0\] moves"):
        as_obstacles([moving], static=True)
    with pytest.raises(ValueError, match=r"obstacles\[1\] must be an obstacle"):
        as_obstacles([moving, "wall"])
    with pytest.raises(ValueError, match="must be a Rectangle here"):
        as_obstacles([moving], kinds=(Rectangle,))
    with pytest.raises(ValueError, match="bounding_box is decided for an obstacle at rest"):
        moving.bounding_box()


def test_as_obstacles_refuses_a_class_for_an_obstacle():
    """A class has the protocol's attribute names, so the runtime check alone would take it."""
    from thesislib.obstacles import as_obstacles
    with pytest.raises(ValueError, match="is the class Disc, not an obstacle"):
        as_obstacles([Disc])
    with pytest.raises(ValueError, match="must be a sequence of obstacles"):
        as_obstacles(Rectangle)


def test_sampled_clearance_is_below_the_exact_clearance_between_samples():
    from thesislib.obstacles import sampled_clearance
    rng = np.random.default_rng(5)
    disc = Disc((0.0, 0.0), 0.4, velocity=(0.3, -0.1))
    t = np.linspace(0.0, 2.0, 21)
    points = np.column_stack([np.linspace(-1.5, 1.5, 21), 0.5 + 0.1 * rng.normal(size=21)])
    speeds = np.linalg.norm(np.diff(points, axis=0), axis=1) / 0.1
    least, bound = sampled_clearance([disc], points, t, speeds, 0.1)
    exact = min(disc.segment_clearance(points[k], points[k + 1], t[k], t[k + 1]) for k in range(20))
    assert bound <= exact <= least
    with pytest.raises(ValueError, match="one entry per step"):
        sampled_clearance([disc], points, t, speeds[:-1], 0.1)
