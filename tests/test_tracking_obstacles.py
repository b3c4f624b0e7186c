"""Trajectory tracking among discs (Section 2.3.2's tracking with the obstacles of Section 9.2)."""

import casadi as ca
import numpy as np
import pytest

from thesislib import models, sweep, tracking
from thesislib.book import studies
from thesislib.obstacles import Disc, Rectangle

V_D, W_D = studies.TRACK_REFERENCE
START = np.zeros(3)
T_RUN = 8.0


@pytest.fixture(scope="module")
def optimizer():
    """One interpreted optimiser with two disc slots for every run of this module."""
    return studies.tracking_mpc(obstacle_slots=2, jit=False)


@pytest.fixture(scope="module")
def blind(optimizer):
    """The run with no disc in the slots: it tracks the reference from the start on it."""
    return studies.track(START, T_RUN, optimizer=optimizer)


def on_reference(t):
    """The reference's pose at time ``t``, the exact arc of (2.17)."""
    return models.unicycle_exact(np.zeros(3), V_D, W_D, [t])[0]


def test_the_error_of_the_cost_is_the_numeric_error_2_39():
    q, q_d = ca.SX.sym("q", 3), ca.SX.sym("q_d", 3)
    error = ca.Function("e", [q, q_d], [tracking.tracking_error(q, q_d, ca)])
    rng = np.random.default_rng(5)
    for _ in range(20):
        a, b = rng.uniform(-4, 4, 3), rng.uniform(-4, 4, 3)
        numeric = tracking.tracking_error(a, b)
        np.testing.assert_allclose(np.asarray(error(a, b)).ravel(), numeric, atol=1e-12)
        # the rotation by -theta: |e_p| is the Euclidean distance, e3 the wrapped heading gap
        assert np.hypot(*numeric[:2]) == pytest.approx(np.hypot(*(b[:2] - a[:2])))
        assert abs(numeric[2]) <= np.pi


def test_without_discs_the_mpc_tracks_the_reference_from_an_offset(optimizer):
    run = studies.track([0.3, -0.3, 0.4], T_RUN, optimizer=optimizer)
    assert np.linalg.norm(run.e[0]) > 0.4
    assert np.linalg.norm(run.e[-1]) < 0.01
    # the plant's reference is the exact arc of constant (v_d, w_d)
    np.testing.assert_allclose(run.q_d[-1], on_reference(T_RUN), atol=1e-8)
    assert run.min_clearance == np.inf and run.clearance_certificate == np.inf
    assert run.bound_excess == 0.0 and run.fallback_steps == 0


def test_a_static_disc_on_the_reference_is_avoided_where_tracking_blind_drives_into_it(
        optimizer, blind):
    disc = Disc(on_reference(3.0)[:2] + [0.0, 0.03], 0.15)
    blind_gap = float(np.min(disc.distance(blind.fine_q, blind.fine_t)))
    assert blind_gap < -0.1                       # the blind run goes through the disc
    run = studies.track(START, T_RUN, obstacles=[disc], optimizer=optimizer)
    gaps = disc.distance(run.fine_q, run.fine_t)
    assert float(gaps.min()) > 0                  # decided on the fine plant simulation
    assert run.min_clearance == pytest.approx(float(gaps.min()))
    assert 0 < run.clearance_certificate <= run.min_clearance
    # it left the reference to pass the disc, and came back after it
    assert np.max(np.hypot(run.e[:, 0], run.e[:, 1])) > 0.1
    assert np.hypot(*run.e[-1, :2]) < 0.05
    assert run.bound_excess == 0.0
    assert np.all(np.abs(run.u) <= 1.0 + 1e-12)


def test_a_moving_disc_crossing_the_reference_is_avoided(optimizer, blind):
    when, speed = 3.0, 0.2
    x, y, theta = on_reference(when)
    velocity = speed * np.array([np.sin(theta), -np.cos(theta)])
    disc = Disc(np.array([x, y]) - when * velocity, 0.12, velocity=velocity)
    assert float(np.min(disc.distance(blind.fine_q, blind.fine_t))) < -0.1
    run = studies.track(START, T_RUN, obstacles=(disc,), optimizer=optimizer)
    gaps = disc.distance(run.fine_q, run.fine_t)   # the disc where it is at each instant
    assert float(gaps.min()) > 0
    assert run.clearance_certificate > 0


def test_the_certificate_bounds_the_clearance_of_a_finer_simulation(optimizer):
    disc = Disc(on_reference(2.5)[:2], 0.12, velocity=(0.0, -0.05))
    run = studies.track(START, 6.0, obstacles=[disc], optimizer=optimizer)
    # the exact arcs of (2.17) under the applied controls, 200 instants per sampling interval
    delta = optimizer.delta
    within = np.linspace(0.0, delta, 201)
    dense = min(
        float(np.min(disc.distance(models.unicycle_exact(run.q[k], v, w, within), t + within)))
        for k, (t, (v, w)) in enumerate(zip(run.t[:-1], run.u, strict=True)))
    assert run.clearance_certificate <= dense + 1e-9
    assert dense == pytest.approx(run.min_clearance, abs=2e-3)


def test_the_slots_hold_the_discs_with_their_clearance(optimizer):
    disc = Disc((1.0, 0.5), 0.2, velocity=(0.1, -0.2))
    p = studies.tracking_parameters(optimizer, [disc])
    margin = studies.disc_clearance(optimizer, disc)
    assert margin == pytest.approx((1.0 + disc.speed) * 0.2 / 2 + 0.02)
    np.testing.assert_allclose(p[:6], [1.0, 0.5, 0.1, -0.2, 0.2, margin])
    # the problem's constraint is Disc.constraint: inside the enlarged disc it is violated
    # by exactly that amount, where the disc is at the time given
    for t, point in ((0.0, (1.05, 0.5)), (2.0, (1.2, 0.2)), (1.0, (3.0, 3.0))):
        state = np.r_[point, 0.0, 0.0, 0.0, 0.0]
        expected = max(0.0, float(disc.constraint(point, t, margin)))
        assert optimizer.constraint_violation(state, t, p) == pytest.approx(expected)
    # an unused slot never binds
    empty = studies.tracking_parameters(optimizer)
    assert optimizer.constraint_violation(np.zeros(6), 0.0, empty) == 0.0


def test_refused_inputs_name_the_argument(optimizer):
    covering = Disc((0.05, 0.0), 0.1)
    with pytest.raises(ValueError, match="obstacles: .*covers the start"):
        studies.track(START, 1.0, obstacles=[covering], optimizer=optimizer)
    # within the clearance (0.12 m for a static disc) of the start is covering it too
    with pytest.raises(ValueError, match="covers the start"):
        studies.track(START, 1.0, obstacles=[Disc((0.2, 0.0), 0.15)], optimizer=optimizer)
    with pytest.raises(ValueError, match=r"obstacles\[0\] must be a Disc"):
        studies.track(START, 1.0, obstacles=[Rectangle(1, 2, 1, 2)], optimizer=optimizer)
    with pytest.raises(ValueError, match="obstacles"):
        studies.track(START, 1.0, obstacles="disc", optimizer=optimizer)
    three = [Disc((2.0, y), 0.1) for y in (1.0, 2.0, 3.0)]
    with pytest.raises(ValueError, match="3 discs, but the optimizer has 2 obstacle slots"):
        studies.track(START, 1.0, obstacles=three, optimizer=optimizer)
    with pytest.raises(ValueError, match="Tp=2.0 contradicts the prebuilt optimizer"):
        studies.track(START, 1.0, optimizer=optimizer, Tp=2.0)
    with pytest.raises(ValueError, match="unknown options"):
        studies.track(START, 1.0, optimizer=optimizer, margin=0.1)
    with pytest.raises(ValueError, match="t_final"):
        studies.track(START, 1.05, optimizer=optimizer)
    with pytest.raises(ValueError, match="q0"):
        studies.track([0.0, np.nan, 0.0], 1.0, optimizer=optimizer)
    with pytest.raises(ValueError, match="optimizer must come from tracking_mpc"):
        studies.track(START, 1.0, optimizer=studies.open_loop_optimizer(1.0))
    with pytest.raises(ValueError, match="v_d must not be zero"):
        studies.tracking_mpc(0.0, 0.2)
    with pytest.raises(ValueError, match="Q and R"):
        studies.tracking_mpc(Q=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="allowance"):
        studies.tracking_mpc(allowance=-0.01)
    with pytest.raises(ValueError, match="obstacle_slots"):
        studies.tracking_mpc(obstacle_slots=-1)
    with pytest.raises(ValueError, match="rng"):
        studies.random_tracking_scene(42)
    with pytest.raises(ValueError, match="window"):
        studies.random_tracking_scene(np.random.default_rng(0), window=(5.0, 2.0))
    scene = studies.random_tracking_scene(np.random.default_rng(0))
    with pytest.raises(ValueError, match="scene"):
        studies.tracking_obstacle_run("scene", optimizer)
    other = studies.TrackingScene(scene.q0, scene.q_d0, 0.4, 0.2, scene.obstacles)
    with pytest.raises(ValueError, match="the scene's reference"):
        studies.tracking_obstacle_run(other, optimizer)
    with pytest.raises(ValueError, match="settle"):
        studies.tracking_obstacle_run(scene, optimizer, t_final=2.0, settle=3.0)


def test_a_disc_across_the_reference_is_accepted_and_scored(optimizer, blind):
    scene = studies.random_tracking_scene(np.random.default_rng(3))
    for disc in scene.obstacles:                   # every disc covers the reference sometime
        assert float(np.min(disc.distance(blind.fine_q, blind.fine_t))) < 0
        assert float(disc.distance(scene.q0, 0.0)) > 0.3
    outcome = studies.tracking_obstacle_run(scene, optimizer, t_final=T_RUN, blind=blind)
    assert outcome.blind_clearance < 0
    assert not outcome.collided
    assert 0 < outcome.passed < T_RUN
    assert outcome.largest_error >= outcome.final_error
    with pytest.raises(ValueError, match="blind"):
        studies.tracking_obstacle_run(scene, optimizer, t_final=4.0, blind=blind)


def test_the_study_is_deterministic_for_a_seed(optimizer):
    def scenes(seed):
        return [studies.random_tracking_scene(rng) for rng in sweep.case_generators(seed, 3)]

    first, again, other = scenes(11), scenes(11), scenes(12)
    assert all(a.obstacles == b.obstacles for a, b in zip(first, again, strict=True))
    assert first[0].obstacles != other[0].obstacles
    kinds = [[d.moving for d in s.obstacles] for s in first]
    assert kinds == [[False, True]] * 3            # one static, one moving disc by default

    def score(controller, scene):
        return studies.tracking_obstacle_run(scene, controller, t_final=4.0)

    def setup():
        return studies.tracking_mpc(obstacle_slots=2, jit=False)

    serial = sweep.map(score, first[:2], setup=setup, n_jobs=1)
    parallel = sweep.map(score, again[:2], setup=setup, n_jobs=2)
    assert serial == parallel
