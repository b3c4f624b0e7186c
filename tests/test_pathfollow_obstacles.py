"""Disc obstacles in the path-following MPC (Section 9.2 beyond the thesis)."""

import numpy as np
import pytest

from thesislib import geometry, pathfollow, sweep
from thesislib.book import studies
from thesislib.obstacles import Disc

Q0 = np.array([0.55, 0.1, 0.0])
T_RUN = 15.0


@pytest.fixture(scope="module")
def path():
    return pathfollow.figure_eight()


@pytest.fixture(scope="module")
def free_run(path):
    """The nominal run without discs, whose positions the discs below are put on."""
    return pathfollow.follow(path, Q0, T_RUN, noise=None)


def blind_clearance(run, disc):
    return float(np.min(disc.distance(run.fine_q, run.fine_t)))


def test_a_disc_on_the_path_is_avoided_where_the_blind_controller_drives_through_it(path, free_run):
    disc = Disc(free_run.q[40, :2], 0.1)
    assert blind_clearance(free_run, disc) < -0.05          # the disc is in the way
    run = pathfollow.follow(path, Q0, T_RUN, noise=None, obstacles=[disc])
    assert run.min_clearance > 0
    assert run.clearance_certificate > 0
    assert run.min_clearance == pytest.approx(blind_clearance(run, disc))
    assert run.obstacles == (disc,)
    # every applied control within the robot's bounds
    assert np.all(np.abs(run.u[:, 0]) <= 1.0) and np.all(np.abs(run.u[:, 1]) <= 1.0)


def test_a_moving_disc_crossing_the_path_is_avoided(path, free_run):
    k = 60                                                   # the free run passes here at 6 s
    theta = free_run.q[k, 2]
    aside = np.array([-np.sin(theta), np.cos(theta)])
    velocity = 0.1 * aside
    disc = Disc(free_run.q[k, :2] - free_run.t[k] * velocity, 0.08, velocity=velocity)
    assert blind_clearance(free_run, disc) < -0.05
    run = pathfollow.follow(path, Q0, T_RUN, noise=None, obstacles=(disc,))
    assert run.min_clearance > 0
    assert run.clearance_certificate > 0
    # the disc is where it moves: the clearance is measured against it at each instant
    gaps = disc.distance(run.fine_q, run.fine_t)
    assert float(gaps.min()) == pytest.approx(run.min_clearance)


def test_no_obstacles_leaves_the_run_unchanged(path):
    plain = pathfollow.follow(path, Q0, 3.0, seed=2)
    empty = pathfollow.follow(path, Q0, 3.0, seed=2, obstacles=[])
    np.testing.assert_array_equal(plain.q, empty.q)
    np.testing.assert_array_equal(plain.u, empty.u)
    assert plain.min_clearance == np.inf and plain.obstacles == ()
    assert not plain.fallback.any()
    assert plain.fine_q.shape == (30 * 10 + 1, 3)
    np.testing.assert_allclose(plain.fine_q[::10], plain.q, atol=1e-12)


def test_bad_obstacle_arguments_raise_naming_them(path):
    with pytest.raises(ValueError, match="obstacles"):
        pathfollow.follow(path, Q0, 1.0, obstacles="disc")
    with pytest.raises(ValueError, match="obstacles"):
        pathfollow.follow(path, Q0, 1.0, obstacles=[(1.0, 0.0, 0.1)])
    with pytest.raises(ValueError, match="obstacles: .*covers the start"):
        pathfollow.follow(path, Q0, 1.0, obstacles=[Disc((0.6, 0.1), 0.05)])
    with pytest.raises(ValueError, match="obstacles: .*speed_bounds"):
        pathfollow.follow(path, Q0, 1.0, obstacles=[Disc((0.0, 0.0), 0.1)],
                          speed_bounds=(2.0, 4.0))
    with pytest.raises(ValueError, match="obstacle_margin"):
        pathfollow.PathFollowingMPC(path, obstacle_margin=-0.1)
    controller = pathfollow.PathFollowingMPC(path)
    with pytest.raises(ValueError, match="obstacles"):
        controller.step(Q0, None, obstacles=[object()])
    with pytest.raises(ValueError, match="disc"):
        controller.disc_margin("disc")
    with pytest.raises(ValueError, match="obstacle_margin"):
        pathfollow.follow(path, Q0, 1.0, controller=controller, obstacle_margin=0.2)


def test_the_margin_covers_the_motion_between_samples(path):
    controller = pathfollow.PathFollowingMPC(path, delta=0.1, v_max=1.0, obstacle_margin=0.08)
    assert controller.disc_margin(Disc((0, 0), 0.1)) == pytest.approx(1.0 * 0.1 / 2 + 0.08)
    assert controller.disc_margin(Disc((0, 0), 0.1, velocity=(0.3, 0.4))) == pytest.approx(
        1.5 * 0.1 / 2 + 0.08)


def test_an_infeasible_problem_falls_back_within_the_bounds(path):
    # a large disc rushing at the robot faster than it can move: no input keeps it clear
    disc = Disc((1.2, 0.1), 0.3, velocity=(-3.0, 0.0))
    controller = pathfollow.PathFollowingMPC(path)
    u, _, _, _, status, _ = controller.step(Q0, None, obstacles=[disc], t=0.0)
    assert status.startswith("fallback: evade")
    assert abs(u[0]) <= controller.v_max and abs(u[1]) <= controller.w_max
    run = pathfollow.follow(path, Q0, 2.0, noise=None, controller=controller, obstacles=[disc])
    assert run.fallback.any()
    assert all(s.startswith("fallback") == f for s, f in zip(run.statuses, run.fallback, strict=True))
    assert np.all(np.abs(run.u[:, 0]) <= controller.v_max)
    assert np.all(np.abs(run.u[:, 1]) <= controller.w_max)


def test_evade_keeps_more_clearance_than_braking(path):
    controller = pathfollow.PathFollowingMPC(path)
    disc = Disc((1.0, 0.0), 0.1, velocity=(-0.4, 0.0))      # coming head on along the x axis
    q = np.array([0.0, 0.0, 0.0])
    u = controller.evade(q, [disc])
    assert not np.allclose(u, 0.0)
    tau = controller.delta * np.arange(1, controller.horizon + 1)

    def least(v, w):
        points = np.array([pathfollow.rk4_step(
            lambda x: np.array([v * np.cos(x[2]), v * np.sin(x[2]), w]), q, s)[:2] for s in tau])
        return float(np.min(disc.distance(points, tau)))

    assert least(*u) > least(0.0, 0.0) + 0.1


def test_path_scenes_are_seeded_and_put_the_discs_on_the_path(path):
    first = [studies.random_path_scene(rng) for rng in sweep.case_generators(5, 4)]
    again = [studies.random_path_scene(rng) for rng in sweep.case_generators(5, 4)]
    assert [s.obstacles for s in first] == [s.obstacles for s in again]
    for scene in first:
        static = [d for d in scene.obstacles if not d.moving]
        moving = [d for d in scene.obstacles if d.moving]
        assert len(static) == 1 and len(moving) == 1
        for disc in static:
            near = geometry.closest_point(path.point, np.array(disc.centre), path.tau_range)
            assert near.distance <= 0.05 + 1e-6
        for disc in scene.obstacles:
            assert disc.distance(scene.q0[:2], 0.0) > 0.3
    with pytest.raises(ValueError, match="rng"):
        studies.random_path_scene(5)
    with pytest.raises(ValueError, match="window"):
        studies.random_path_scene(np.random.default_rng(0), window=(30.0, 40.0))


def test_path_obstacle_run_scores_a_scene(path):
    scene = studies.random_path_scene(np.random.default_rng(3))
    controller = pathfollow.PathFollowingMPC(path, u_max=1.0)
    outcome = studies.path_obstacle_run(scene, controller, t_final=10.0)
    assert outcome.blind_clearance < 0                       # the discs are in the way
    assert outcome.min_clearance > 0 and not outcome.collided
    assert outcome.bound_excess == 0.0
    with pytest.raises(ValueError, match="scene"):
        studies.path_obstacle_run("scene", controller)
    with pytest.raises(ValueError, match="settle"):
        studies.path_obstacle_run(scene, controller, t_final=2.0, settle=3.0)
