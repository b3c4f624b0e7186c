"""Nothing unsafe reaches the plant (issue 29): every control a loop applies meets the bounds
the user gave, whatever produced it; certificates are computed from what was applied;
fallbacks respect obstacles; parts of the wrong shape are refused.

The first tests are the issue's reproducers, one each.  The last part is the library's own
adversarial suite: seeded random scenes for ``stabilize``, the formation loop and
``reorganize``, each result checked by a verifier written here (exact unicycle arcs of the
applied controls sampled densely, closed-form closest approaches of straight motions), not by
the library's own bookkeeping.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from thesislib import formation, models, reorg
from thesislib.book import studies
from thesislib.mpc import (
    BoxTerminalSet,
    PlanFollower,
    SampledDataMPC,
    quadratic_cost,
    run_mpc,
)
from thesislib.obstacles import Disc
from thesislib.unicycle_mpc import HeadingTerminalSet, stabilize, stabilizer

# ---------------------------------------------------------------------------------------------
# An independent verifier: the unicycle's exact arcs under the applied controls
# ---------------------------------------------------------------------------------------------


def exact_arc(pose, v, w, tau):
    """Poses reached from ``pose`` under constant ``(v, w)`` after the times ``tau`` (written
    here, apart from the library's integrators; a series for small ``w``)."""
    x, y, theta = pose
    tau = np.asarray(tau, dtype=float)
    phi = w * tau
    # sin(theta + phi) - sin(theta) = 2 cos(theta + phi/2) sin(phi/2), and sin(phi/2)/w -> tau/2
    half = np.where(np.abs(phi) > 1e-6, np.sin(phi / 2) / np.where(w == 0, 1.0, w),
                    tau / 2 * (1 - phi**2 / 24))
    chord = 2 * v * half
    middle = theta + phi / 2
    return np.stack([x + chord * np.cos(middle), y + chord * np.sin(middle), theta + phi], axis=-1)


def dense_clearance(run, discs, per_step: int = 40) -> float:
    """The smallest distance to the discs along the exact arcs of the applied controls, each
    started from the plant's fine sample and sampled ``per_step`` times per fine step."""
    fine_t, fine_q = run.fine_t, run.fine_q
    substeps = (len(fine_t) - 1) // len(run.u)
    h = fine_t[1] - fine_t[0]
    tau = np.linspace(0.0, h, per_step + 1)
    worst = math.inf
    for j in range(len(fine_t) - 1):
        v, w = run.u[j // substeps]
        poses = exact_arc(fine_q[j], v, w, tau)
        times = fine_t[j] + tau
        for disc in discs:
            centres = np.asarray(disc.centre) + np.outer(times, disc.velocity)
            distance = np.hypot(*(poses[:, :2] - centres).T) - disc.radius
            worst = min(worst, float(distance.min()))
    return worst


def within(u, lower, upper, tolerance=0.0) -> bool:
    u = np.asarray(u, dtype=float)
    return bool(np.all(u >= np.asarray(lower) - tolerance)
                and np.all(u <= np.asarray(upper) + tolerance))


# ---------------------------------------------------------------------------------------------
# The reproducers of issue 29
# ---------------------------------------------------------------------------------------------


def test_a_user_fallback_is_clipped_to_the_bounds():
    # 1. a fallback of -3 q applied unclipped gave u = -30 with |u| <= 1
    controller = SampledDataMPC(
        models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)), delta=0.1, Tp=1.0,
        u_min=(-1.0,), u_max=(1.0,), terminal_set=BoxTerminalSet((0, 0), (1e-3, 1e-3)),
        fallback=lambda q: np.array([-3.0 * q[0]]), jit=False, backup_solver=None)
    run = run_mpc(controller, [10.0, 0.0], 1.0)
    assert "fallback" in run.sources          # the terminal box is out of reach: every solve fails
    assert within(run.u, -1.0, 1.0)
    assert run.bound_excess == 0.0
    # the optimiser's fallback law is clipped at the source: -30 becomes -1
    fallback_steps = [i for i, s in enumerate(run.sources) if s == "fallback"]
    assert run.u[fallback_steps[0]].tolist() == [-1.0]
    assert controller.fallback_law(np.array([10.0, 0.0])).tolist() == [-1.0]


def test_stabilize_fallback_keeps_a_smaller_u_bound():
    # 2. k_aux turned at |w| = 1 with u_bound = 0.5
    run = stabilize([5.0, 0.0, 0.0], t_final=3.0, u_bound=0.5, jit=False)
    assert np.max(np.abs(run.u)) <= 0.5
    assert run.bound_excess == 0.0
    assert run.u_max.tolist() == [0.5, 0.5]


def test_tail_controls_of_a_plan_are_bounded_and_predicted_as_applied():
    # 3a. a linear tail law gave plan rows up to 9.5 with |u| <= 1
    controller = SampledDataMPC(
        models.double_integrator, quadratic_cost(np.eye(2), 0.1 * np.eye(1)), delta=0.1, Tp=2.0,
        Tc=0.5, tail=lambda q, ops: -4.0 * q[0] - 4.0 * q[1], u_min=(-1.0,), u_max=(1.0,),
        jit=False)
    plan = controller.solve(0.0, [3.0, 0.0])
    assert plan.success
    assert within(plan.u, -1.0, 1.0)
    assert np.max(np.abs(plan.u[controller.Nc:])) == pytest.approx(1.0)   # the tail saturates
    # the plan's states are those of its (bounded) controls: the saturation is in the model
    states = controller.rollout([3.0, 0.0], plan.u[: controller.Nc])[:, :2]
    assert np.allclose(states, plan.q, atol=1e-5)
    # 3b. the stabiliser's k_aux tail with u_bound = 0.5 and Tc = 1
    plan = stabilizer(u_bound=0.5, Tc=1.0, jit=False).solve(0.0, [0.599, 0.289, 3.413])
    assert within(plan.u, -0.5, 0.5, 1e-9)


def test_clearance_certificate_is_computed_from_the_applied_controls():
    # 4. an actuation that multiplies the control by 8: the old certificate said +0.189 while
    #    the plant passed inside the disc
    disc = Disc((0.9224903891577033, -0.23723580745908032), 0.1024626680883699)
    run = stabilize([2.0, -0.046502110519348494, 2.922017671938092], t_final=8.0,
                    obstacles=[disc], jit=False, plant_substeps=1,
                    actuation=lambda i, u: 8.0 * np.asarray(u))
    truth = dense_clearance(run, [disc])
    assert run.clearance_certificate <= truth + 1e-9
    assert run.actuated.all() and run.bound_excess > 0    # the hook's change is recorded
    assert np.allclose(run.u, 8.0 * run.commanded)
    # without the hook the certificate is positive and the dense check agrees
    clean = stabilize([2.0, -0.046502110519348494, 2.922017671938092], t_final=8.0,
                      obstacles=[disc], jit=False)
    assert clean.clearance_certificate > 0
    assert dense_clearance(clean, [disc]) >= clean.clearance_certificate - 1e-9


def test_formation_refuses_an_obstacle_inside_the_clearance_at_the_start():
    # 5. a disc 0.15 m ahead of the leader: every solve failed and k_aux drove into it
    form = formation.Formation.diamond()
    q0 = formation.scattered_placement(form)
    x, y, th = q0["L"]
    obstacle = Disc((x + 0.35 * math.cos(th), y + 0.35 * math.sin(th)), 0.2)
    with pytest.raises(ValueError, match="inside the clearance"):
        formation.simulate(form, q0, (8.0, 0.0, 0.0), 10.0, check_online=False,
                           obstacles=[obstacle], trajectory=formation.TrajectoryLayerDesign(jit=False))


def test_formation_fallback_among_obstacles_stops_instead_of_k_aux():
    form = formation.Formation.diamond()
    q0 = formation.scattered_placement(form)
    obstacle = Disc((4.0, 1.5), 0.4)
    layer = formation.TrajectoryLayer((10.0, 0.0, 0.0), formation.TrajectoryLayerDesign(jit=False),
                                      [obstacle], formation.formation_slots(form))
    assert layer.fallback_law(np.array([1.0, 0.0, 0.0])).tolist() == [0.0, 0.0]
    solve = layer.solve
    calls = {"n": 0}

    def failing_after_three(t, q, previous=None):
        plan = solve(t, q, previous)
        calls["n"] += 1
        return plan if calls["n"] <= 3 else type(plan)(**{**plan.__dict__, "success": False})

    layer.solve = failing_after_three
    run = formation.simulate(form, q0, (10.0, 0.0, 0.0), 5.0, check_online=False,
                             obstacles=[obstacle], trajectory_layer=layer)
    sources = run.sources
    assert sources[:3] == ("plan",) * 3
    assert "previous plan" in sources and sources[-1] == "fallback"
    fallback_steps = [i for i, s in enumerate(sources) if s == "fallback"]
    per_step = len(run.u_reference) // len(sources)
    assert np.all(run.u_reference[fallback_steps[0] * per_step:] == 0.0)   # stopped
    assert np.max(np.abs(run.u_reference)) <= layer.design.bound


def test_a_run_so_long_it_would_look_like_a_hang_is_refused():
    controller = _double_integrator_mpc()
    with pytest.raises(ValueError, match="look like a hang"):
        run_mpc(controller, [1.0, 0.0], 1e7)
    with pytest.raises(ValueError, match="look like a hang"):
        formation.simulate(formation.Formation.diamond(), formation.scattered_placement(
            formation.Formation.diamond()), (8.0, 0.0, 0.0), 1e7, check_online=False)


def test_a_plant_with_another_number_of_controls_is_refused():
    # 6. CasADi copied the one control into both of the plant's
    one_control = SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
                                 delta=0.1, Tp=1.0, jit=False)
    two_controls = models.KinematicModel("two forces", ("p", "v"), ("f1", "f2"),
                                         lambda q, u, ops: [q[1], u[0] + u[1]])
    with pytest.raises(ValueError, match="plant has 2 states and 2 controls"):
        run_mpc(one_control, [1.0, 0.0], 1.0, plant=two_controls)


# ---------------------------------------------------------------------------------------------
# Shapes checked between parts, and small sets' answers
# ---------------------------------------------------------------------------------------------


def _double_integrator_mpc(**options):
    return SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
                          delta=0.1, jit=False, **{"Tp": 1.0, **options})


def test_a_warm_start_from_another_horizon_is_refused():
    short_plan = _double_integrator_mpc(Tp=0.5).solve(0.0, [1.0, 0.0])
    with pytest.raises(ValueError, match="another size"):
        _double_integrator_mpc(Tp=1.0).solve(0.1, [1.0, 0.0], short_plan)


@pytest.mark.parametrize(("cost", "error", "match"), [
    (lambda q, u: q[0] ** 2, TypeError, "ops convention"),
    (lambda q, u, ops: [q[0], q[1]], ValueError, "must return one number"),
    (lambda q, u, ops: "cost", ValueError, "must return one number"),
    (lambda q, u, ops: q, ValueError, "got 2"),
])
def test_a_running_cost_of_the_wrong_kind_is_refused_with_its_name(cost, error, match):
    with pytest.raises(error, match=match):
        SampledDataMPC(models.double_integrator, cost, delta=0.1, Tp=1.0, jit=False)


def test_a_tail_law_of_the_wrong_size_is_refused():
    with pytest.raises(ValueError, match="tail"):
        SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)), delta=0.1,
                       Tp=1.0, Tc=0.5, tail=lambda q, ops: [q[0], q[1]], jit=False)


def test_a_fallback_of_the_wrong_size_is_refused_when_it_is_used():
    controller = _double_integrator_mpc(fallback=lambda q: np.zeros(3))
    with pytest.raises(ValueError, match="fallback"):
        controller.fallback_law(np.zeros(2))


def test_a_delay_holds_zero_clipped_into_bounds_that_exclude_it():
    controller = SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
                                delta=0.1, Tp=1.0, u_min=(0.2,), u_max=(1.0,), jit=False)
    run = run_mpc(controller, [-1.0, 0.0], 0.5, delay=2)
    assert run.sources[:2] == ("delay", "delay")
    assert run.u[:2].ravel().tolist() == [0.2, 0.2]
    assert within(run.u, 0.2, 1.0)


def test_plan_follower_checks_and_clips_every_control():
    follower = PlanFollower(lambda q: np.array([5.0, -5.0]), u_min=(-1.0, -2.0), u_max=(1.0, 2.0))
    failed = type("P", (), {"success": False})()
    assert follower.control(failed, np.zeros(3)).tolist() == [1.0, -2.0]
    assert follower.source == "fallback" and follower.clipped == pytest.approx(4.0)
    with pytest.raises(ValueError, match="finite"):
        PlanFollower(lambda q: np.array([np.nan, 0.0]), (-1, -1), (1, 1)).control(failed, 0)
    with pytest.raises(ValueError, match="2 numbers"):
        PlanFollower(lambda q: np.zeros(3), (-1, -1), (1, 1)).control(failed, 0)


def test_terminal_sets_refuse_nan_states():
    with pytest.raises(ValueError, match="finite"):
        BoxTerminalSet((0.0, 0.0), (1.0, 1.0)).contains([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        HeadingTerminalSet().contains([np.nan, 0.0, 0.0])


def test_angle_indices_outside_the_state_are_refused():
    with pytest.raises(ValueError, match="angles"):
        quadratic_cost(np.eye(3), np.eye(2), angles=(7,))
    with pytest.raises(ValueError, match="angles"):
        quadratic_cost(np.eye(3), np.eye(2), angles=(True,))


def test_a_margin_that_keeps_discs_clear_only_at_the_samples_is_refused():
    with pytest.raises(ValueError, match="only at the sampling"):
        stabilizer(obstacle_slots=1, margin=0.0, jit=False)
    with pytest.raises(ValueError, match="only at the sampling"):
        stabilize([2.0, 0.0, 0.0], 1.0, obstacles=[Disc((1.0, 1.0), 0.2)], margin=0.0, jit=False)


def test_a_creep_speed_beyond_u_bound_is_refused():
    with pytest.raises(ValueError, match="creep"):
        stabilizer(u_bound=0.05, jit=False)


def test_formations_refuse_two_vehicles_on_one_place():
    with pytest.raises(ValueError, match="one place"):
        formation.Formation(("A", "B"), (formation.Edge("ref", "A", (1.0, 0.0)),
                                         formation.Edge("ref", "B", (1.0, 0.0))))
    form = formation.Formation.diamond()
    q0 = dict(formation.scattered_placement(form))
    q0["A"] = tuple(q0["L"])
    with pytest.raises(ValueError, match="one place"):
        formation.simulate(form, q0, (8.0, 0.0, 0.0), 1.0, check_online=False)


def test_fitted_reference_names_a_missing_pose():
    form = formation.Formation.diamond()
    poses = dict(formation.scattered_placement(form))
    del poses["B"]
    with pytest.raises(ValueError, match="missing"):
        formation.fitted_reference(form, poses)


# ---------------------------------------------------------------------------------------------
# The adversarial suite: seeded random scenes, independent verifiers
# ---------------------------------------------------------------------------------------------

SCENES = 8


@pytest.fixture(scope="module")
def obstacle_optimizers():
    """One prebuilt optimiser per control bound, with room for the studies' scenes."""
    return {bound: stabilizer(u_bound=bound, obstacle_slots=3, max_obstacle_speed=0.3, jit=False)
            for bound in (0.6, 1.0)}


@pytest.mark.parametrize("seed", range(SCENES))
def test_stabilize_on_random_scenes_applies_bounded_controls_and_certifies_truthfully(
        seed, obstacle_optimizers):
    rng = np.random.default_rng(1000 + seed)
    bound = (0.6, 1.0)[seed % 2]
    scene = studies.random_obstacle_scene(rng, n_static=2, n_moving=1, speed=(0.1, 0.3))
    optimizer = obstacle_optimizers[bound]
    noise = np.random.default_rng(seed)
    # an actuator that sometimes lags (a fraction of the command): within the bounds
    run = stabilize(scene.q0, 8.0, obstacles=scene.obstacles, optimizer=optimizer,
                    actuation=lambda i, u: u * noise.uniform(0.8, 1.0))
    # the applied controls (after the hook) are within the bounds, checked here, not by the run
    assert np.max(np.abs(run.u)) <= bound
    assert set(run.sources) <= {"plan", "previous plan", "fallback"}
    truth = dense_clearance(run, scene.obstacles)
    # a certificate is a lower bound of the true clearance, and positive means no contact
    assert run.clearance_certificate <= truth + 1e-9
    if run.clearance_certificate > 0:
        assert truth > 0


@pytest.mark.parametrize("seed", range(2))
def test_formation_on_random_obstacles_keeps_the_wheel_limits_and_the_obstacles(seed):
    rng = np.random.default_rng(2000 + seed)
    form = formation.Formation.diamond()
    q0 = formation.scattered_placement(form, seed=seed + 1)
    goal = (10.0, 0.0, 0.0)
    # a disc across the way, clear of the start's slots and of the goal's
    obstacle = Disc((rng.uniform(3.5, 5.0), rng.uniform(-0.8, 0.8)), rng.uniform(0.2, 0.4))
    run = formation.simulate(form, q0, goal, 14.0, check_online=False, obstacles=[obstacle],
                             trajectory=formation.TrajectoryLayerDesign(jit=False))
    bound = formation.TrajectoryLayerDesign().bound
    assert np.max(np.abs(run.u_reference)) <= bound
    # what the trajectory layer guarantees: while the boxes (7.25) hold, every vehicle is within
    # the slot clearance of its desired place, which is kept clear of the disc
    boxes_hold = np.ones(len(run.t), dtype=bool)
    for name, vehicle in run.vehicles.items():
        margin = np.asarray(form.edge(name).margin)
        boxes_hold &= np.all(np.abs(vehicle.error[:, :2]) <= margin, axis=1)
    for vehicle in run.vehicles.values():
        assert np.max(np.abs(vehicle.u)) <= run.wheel_limit + 1e-12
        distance = obstacle.distance(vehicle.q[:, :2])
        assert np.all(distance[boxes_hold] > 0)


def _straight_closest_approach(a0, a1, sa, b0, b1, sb) -> float:
    """Exact smallest distance between two vehicles moving straight at constant speed from
    ``a0`` to ``a1`` and ``b0`` to ``b1``, then resting (closed form on each phase)."""
    a0, a1, b0, b1 = (np.asarray(p, dtype=float) for p in (a0, a1, b0, b1))
    ta, tb = np.linalg.norm(a1 - a0) / sa, np.linalg.norm(b1 - b0) / sb
    da = (a1 - a0) / ta if ta > 0 else np.zeros(2)
    db = (b1 - b0) / tb if tb > 0 else np.zeros(2)
    times = sorted({0.0, ta, tb})
    best = math.inf
    for start, end in zip(times, [*times[1:], times[-1] + 1.0], strict=True):
        pa = a0 + da * min(start, ta)
        pb = b0 + db * min(start, tb)
        va = da if start < ta else np.zeros(2)
        vb = db if start < tb else np.zeros(2)
        r, vr = pa - pb, va - vb
        span = end - start
        s = 0.0 if not vr.any() else float(np.clip(-(r @ vr) / (vr @ vr), 0.0, span))
        best = min(best, float(np.linalg.norm(r + vr * s)))
    return best


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("method", ["dp", "milp"])
def test_reorganize_on_random_instances_keeps_the_separation(seed, method):
    rng = np.random.default_rng(3000 + seed)
    n = 4 + seed % 3
    starts = rng.uniform(0, 60, (n, 2))
    targets = rng.uniform(0, 60, (n + seed % 2, 2))
    speeds = (1.0, 1.5)
    separation = 2.0
    plan = reorg.reorganize(starts, targets, speeds, separation=separation, method=method)
    if not plan.feasible:
        assert method == "dp" or plan.time == math.inf
        return
    assert len(set(plan.assignment)) == n
    assert set(plan.speeds) <= set(speeds)
    ends = [targets[j] for j in plan.assignment]
    for i in range(n):
        for k in range(i + 1, n):
            distance = _straight_closest_approach(starts[i], ends[i], plan.speeds[i],
                                                  starts[k], ends[k], plan.speeds[k])
            assert distance >= separation - 1e-9, (i, k, distance)
    # the objective is what the motions take (max time by default)
    times = [np.linalg.norm(ends[i] - starts[i]) / plan.speeds[i] for i in range(n)]
    assert plan.time == pytest.approx(max(times), rel=1e-12)
