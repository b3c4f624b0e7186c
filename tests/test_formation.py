"""Chapter 7: formation tree, relative models, explicit formation laws and the two-layer loop."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from thesislib import formation as fm
from thesislib.explicit import solve_online
from thesislib.models import unicycle_exact
from thesislib.obstacles import Disc, Rectangle

DESIGN = fm.FormationLayerDesign()


@pytest.fixture(scope="module")
def diamond():
    return fm.Formation.diamond()


@pytest.fixture(scope="module")
def laws(diamond):
    return fm.formation_laws(diamond, DESIGN)


placement = fm.scattered_placement


# --- relative models ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_zero_order_hold_matches_expm_and_quadrature(seed):
    rng = np.random.default_rng(seed)
    A, B, h = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), 0.05 + rng.uniform()
    Ad, Bd = fm.zero_order_hold(A, B, h)
    np.testing.assert_allclose(Ad, expm(A * h), rtol=1e-12, atol=1e-12)
    integral, _ = quad_vec(lambda s: expm(A * s) @ B, 0.0, h, epsabs=1e-13)
    np.testing.assert_allclose(Bd, integral, rtol=1e-9, atol=1e-11)


def test_zero_order_hold_of_7_13_is_not_the_printed_7_14():
    vn, h = 1.0, 0.1
    A, B = fm.linearized_relative_model(vn, 0.0)
    Ad, Bd = fm.zero_order_hold(A, B, h)
    # exact, for w_n = 0: the identity plus A h, and the h^2/2 coupling of v_w into z2
    np.testing.assert_allclose(Ad, np.eye(3) + A * h, atol=1e-15)
    np.testing.assert_allclose(Bd, [[h, 0], [0, vn * h**2 / 2], [0, h]], atol=1e-15)
    printed = A * h  # (7.14) as printed: no identity
    assert np.allclose(Ad - printed, np.eye(3))


@pytest.mark.parametrize("vn, wn", [(1.0, 0.0), (0.7, 0.3), (1.4, -0.5), (-0.5, 0.2)])
def test_linearized_model_is_the_jacobian_of_the_relative_dynamics(vn, wn):
    A, B = fm.linearized_relative_model(vn, wn)
    eps = 1e-6
    zero, v0 = np.zeros(3), np.zeros(2)
    J_z = np.column_stack([(fm.relative_dynamics(zero + eps * e, v0, vn, wn)
                            - fm.relative_dynamics(zero - eps * e, v0, vn, wn)) / (2 * eps)
                           for e in np.eye(3)])
    J_v = np.column_stack([(fm.relative_dynamics(zero, v0 + eps * e, vn, wn)
                            - fm.relative_dynamics(zero, v0 - eps * e, vn, wn)) / (2 * eps)
                           for e in np.eye(2)])
    np.testing.assert_allclose(J_z, A, atol=1e-8)
    np.testing.assert_allclose(J_v, B, atol=1e-8)
    np.testing.assert_allclose(fm.relative_dynamics(zero, v0, vn, wn), 0.0, atol=1e-15)


def test_relative_dynamics_match_two_simulated_unicycles():
    vn, wn, vl, vw = 1.0, 0.4, 0.2, -0.3
    reference0 = np.array([0.3, -0.2, 0.5])
    vehicle0 = np.array([-0.8, 0.9, 0.2])
    t, dt = 1.3, 1e-5

    def poses(time):
        return (unicycle_exact(reference0, vn, wn, time)[0],
                unicycle_exact(vehicle0, vn + vl, wn + vw, time)[0])

    z = fm.relative_pose(*poses(t)[::-1])
    rate = (fm.relative_pose(*poses(t + dt)[::-1]) - fm.relative_pose(*poses(t - dt)[::-1])) / (2 * dt)
    np.testing.assert_allclose(rate, fm.relative_dynamics(z, (vl, vw), vn, wn), atol=1e-6)


def test_relative_pose_conventions():
    z = fm.relative_pose((1.0, 1.0, np.pi / 2 + 0.1), (1.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(z, [1.0, 0.0, 0.1], atol=1e-12)  # ahead of the reference
    z = fm.relative_pose((0.0, 0.0, 0.0), (1.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(z, [0.0, 1.0, -np.pi / 2], atol=1e-12)  # to its left


# --- the formation tree ------------------------------------------------------------------------


def test_diamond_tree(diamond):
    assert diamond.order == ("L", "A", "B", "C")
    assert diamond.parent("C") == "A" and diamond.children("L") == ("A", "B")
    assert diamond.children(fm.REFERENCE) == ("L",)
    assert [diamond.depth(v) for v in diamond.order] == [1, 2, 2, 3]
    np.testing.assert_allclose(diamond.desired_positions(), [[0, 0], [-1, 1], [-1, -1], [-2, 0]])


@pytest.mark.parametrize("edges, message", [
    ((fm.Edge("ref", "a"), fm.Edge("a", "b"), fm.Edge("b", "c"), fm.Edge("c", "b")), "two parents"),
    ((fm.Edge("ref", "a"), fm.Edge("c", "b"), fm.Edge("b", "c")), "cycle"),
    ((fm.Edge("ref", "a"), fm.Edge("a", "b"), fm.Edge("x", "c")), "unknown vehicle 'x'"),
    ((fm.Edge("ref", "a"), fm.Edge("a", "b"), fm.Edge("a", "z")), "unknown vehicle 'z'"),
    ((fm.Edge("ref", "a"), fm.Edge("a", "b")), "'c' has no parent"),
])
def test_tree_validation(edges, message):
    with pytest.raises(ValueError, match=message):
        fm.Formation(vehicles=("a", "b", "c"), edges=edges)


def test_targets_are_the_places_of_the_vehicles_for_a_reference_pose():
    # the book's Figure 8.1 diamond (spacing 2 m), moved to x = 16: exact
    np.testing.assert_array_equal(fm.Formation.diamond(spacing=2.0).targets((16.0, 0.0, 0.0)),
                                  [[16.0, 0.0], [14.0, 2.0], [14.0, -2.0], [12.0, 0.0]])
    # independently: each target seen from the reference pose is the vehicle's desired position
    rng = np.random.default_rng(5)
    shape = fm.Formation.v_shape(7, spacing=1.3)
    for pose in rng.uniform([-10, -10, -4], [10, 10, 4], size=(20, 3)):
        targets = shape.targets(pose)
        assert targets.shape == (7, 2)
        for vehicle, place in zip(shape.vehicles, targets, strict=True):
            z = fm.relative_pose((*place, pose[2]), pose)
            np.testing.assert_allclose(z, [*shape.desired_position(vehicle), 0.0], atol=1e-12)
        # distances between the places do not depend on the pose (a rigid motion)
        np.testing.assert_allclose(np.linalg.norm(targets[:, None] - targets[None], axis=2),
                                   np.linalg.norm(shape.desired_positions()[:, None]
                                                  - shape.desired_positions()[None], axis=2),
                                   atol=1e-12)
    for bad in ((0.0, 0.0), (0.0, 0.0, np.nan), "pose"):
        with pytest.raises(ValueError, match="pose"):
            shape.targets(bad)


def test_tree_bad_input():
    with pytest.raises(ValueError, match="margin"):
        fm.Edge("ref", "a", (0, 0), (0.5, -1))
    with pytest.raises(ValueError, match="offset"):
        fm.Edge("ref", "a", (0, np.nan))
    with pytest.raises(ValueError, match="reference"):
        fm.Formation(vehicles=("ref",), edges=())
    with pytest.raises(ValueError, match="vehicle: unknown"):
        fm.Formation.diamond().parent("Q")


# --- formation laws ----------------------------------------------------------------------------


def test_identical_problems_share_one_law(laws):
    assert laws["L"].shared_with is None
    assert {laws[v].shared_with for v in "ABC"} == {"L"}
    assert laws["L"].law.region_count > 50


def test_explicit_law_agrees_with_the_online_qp(laws):
    law = laws["L"]
    rng = np.random.default_rng(3)
    for e in rng.uniform([-0.5, -0.5, -1.0], [0.5, 0.5, 1.0], size=(200, 3)):
        online = solve_online(law.qp, e)
        du, inside = law.control(e)
        assert inside == online.success
        if inside:
            np.testing.assert_allclose(du, online.U[:2], atol=1e-8)
            assert np.all(np.abs(du) <= DESIGN.bound + 1e-9)


def test_law_outside_its_feasible_set_saturates_and_says_so(laws):
    du, inside = laws["L"].control(np.array([0.9, -0.8, 0.0]))
    assert not inside
    assert np.all(np.abs(du) <= DESIGN.bound + 1e-12)


def test_forbidden_zone_holds_along_the_predictions(diamond):
    # the leader may not get more than 0.1 m ahead of the reference: z1 <= 0.1 (7.26)
    zone = {"L": (np.array([[1.0, 0.0, 0.0]]), np.array([0.1]))}
    design = fm.FormationLayerDesign(N=2)
    law = fm.formation_laws(diamond, design, forbidden_zones=zone)["L"]
    rng = np.random.default_rng(5)
    checked = 0
    for e in rng.uniform([-0.5, -0.5, -0.5], [0.1, 0.5, 0.5], size=(100, 3)):
        k = law.law.locate(e)
        if k < 0:
            continue
        U = law.law.evaluate(e)
        predicted = (law.qp.Sx @ e + law.qp.Su @ U).reshape(-1, 3)
        assert np.all(predicted[:, 0] <= 0.1 + 1e-7)
        checked += 1
    assert checked > 30
    with pytest.raises(ValueError, match="forbidden_zones"):
        fm.formation_laws(diamond, design, forbidden_zones={"Z": zone["L"]})


def test_slice_agrees_with_the_full_law(laws):
    law = laws["L"].law
    cut = law.slice({2: 0.2})
    rng = np.random.default_rng(4)
    for point in rng.uniform(-0.5, 0.5, size=(100, 2)):
        full = np.r_[point, 0.2]
        assert (law.locate(full) >= 0) == (cut.locate(point) >= 0)
        if cut.locate(point) >= 0:
            np.testing.assert_allclose(cut.evaluate(point), law.evaluate(full), atol=1e-10)
    with pytest.raises(ValueError, match="fixed"):
        law.slice({5: 0.0})


def test_design_bad_input():
    with pytest.raises(ValueError, match="nominal_speed"):
        fm.FormationLayerDesign(nominal_speed=0.0)
    with pytest.raises(ValueError, match="share"):
        fm.FormationLayerDesign(share=1.2)
    with pytest.raises(ValueError, match="h must be positive"):
        fm.zero_order_hold(np.eye(2), np.ones((2, 1)), 0.0)
    with pytest.raises(ValueError, match="control_weight"):
        fm.TrajectoryLayerDesign(control_weight=-1.0)
    with pytest.raises(ValueError, match="loop must be a LoopOptions"):
        fm.simulate(fm.Formation.diamond(), placement(fm.Formation.diamond()), (3, 0, 0), 1.0,
                    loop={"trajectory_period": 2})
    with pytest.raises(ValueError, match="align_at_goal needs stop_at_goal"):
        fm.LoopOptions(stop_at_goal=False, align_at_goal=True)
    with pytest.raises(ValueError, match="stop_at_goal"):
        fm.LoopOptions(stop_at_goal=1)


# --- the two-layer loop ------------------------------------------------------------------------


def test_vehicles_at_their_offsets_stay_while_the_reference_drives_straight(diamond, laws):
    q0s = {v: (*diamond.desired_position(v), 0.0) for v in diamond.vehicles}
    run = fm.simulate(diamond, q0s, goal=(40.0, 0.0, 0.0), t_final=4.0, laws=laws,
                      reference_start=(0.0, 0.0, 0.0))
    assert np.ptp(run.reference[:, 1]) < 1e-9 and run.reference[-1, 0] > 4.0  # straight ahead
    for vehicle in diamond.vehicles:
        np.testing.assert_allclose(run.vehicles[vehicle].error, 0.0, atol=1e-9)
        np.testing.assert_allclose(run.vehicles[vehicle].u_formation, 0.0, atol=1e-9)


@pytest.fixture(scope="module")
def seeded_run(diamond, laws):
    return fm.simulate(diamond, placement(diamond), goal=(16.0, 4.0, 0.245), t_final=20.0,
                       laws=laws)


def test_summed_controls_within_limits_on_a_seeded_run(seeded_run):
    assert seeded_run.largest_wheel_speed() <= 1.0 + 1e-12
    for vehicle in seeded_run.vehicles.values():
        np.testing.assert_allclose(vehicle.u, vehicle.u_trajectory + vehicle.u_formation)
        assert np.max(np.abs(vehicle.u_trajectory)) <= 0.7 + 1e-9
        assert np.max(np.abs(vehicle.u_formation)) <= 0.3 + 1e-9


def test_seeded_run_keeps_the_boxes_and_reaches_the_goal(seeded_run):
    assert seeded_run.goal_error() < 0.06
    for name, vehicle in seeded_run.vehicles.items():
        assert vehicle.inside.all()
        assert seeded_run.box_margin(name) > 0.0
        assert np.nanmax(vehicle.online_difference) < 1e-8
        cruise = (seeded_run.t > 5.0) & (seeded_run.t < 8.0)
        assert np.max(np.abs(vehicle.error[cruise, :2])) < 0.02  # formation reached


def test_obstacle_constraints_keep_every_vehicle_clear(diamond, laws):
    obstacle = Disc((8.0, 0.7), 0.5)
    run = fm.simulate(diamond, placement(diamond), goal=(16.0, 4.0, 0.245), t_final=14.0,
                      laws=laws, obstacles=[obstacle])
    assert run.obstacle_distance() > 0.0
    layer = fm.TrajectoryLayer((16.0, 4.0, 0.245), obstacles=[obstacle],
                               slots=fm.formation_slots(diamond))
    plan = layer.solve(0.0, run.reference[60])
    assert plan.success
    goal_frame_centre = layer.to_goal_frame(np.r_[obstacle.centre, 0.0])[:2]
    for c1, c2, clearance in layer.slots:
        theta = plan.q[1:, 2]
        slot = plan.q[1:, :2] + np.column_stack([np.cos(theta) * c1 - np.sin(theta) * c2,
                                                 np.sin(theta) * c1 + np.cos(theta) * c2])
        distance = np.linalg.norm(slot - goal_frame_centre, axis=1)
        assert np.all(distance >= obstacle.radius + clearance - 1e-6)


class Wall:
    """An obstacle of the test's own: the half-plane ``y >= level`` (the protocol's methods)."""

    moving = False

    def __init__(self, level):
        self.level = level

    def distance(self, points, t=0.0):
        return self.level - np.asarray(points, dtype=float)[..., 1]

    def closest_approach(self, point, t_start, t_end):
        return float(self.distance(point))

    def segment_clearance(self, a, b, t_start=0.0, t_end=None):
        return float(min(self.distance(a), self.distance(b)))

    def meets(self, piece):
        raise NotImplementedError

    def bounding_box(self):
        raise NotImplementedError

    def constraint(self, position, t, clearance, ops=np):
        return position[1] - (self.level - clearance)


def test_the_trajectory_layer_takes_any_obstacle_of_the_protocol(diamond):
    # a rectangle and a shape of the test's own, each through its own constraint
    goal = (10.0, 0.0, 0.0)
    slots = fm.formation_slots(diamond)
    wall = Wall(3.5)
    block = Rectangle(4.0, 5.0, -0.6, 3.0)
    layer = fm.TrajectoryLayer(goal, fm.TrajectoryLayerDesign(jit=False), [block, wall], slots)
    plan = layer.solve(0.0, (0.0, 0.0, 0.0))
    assert plan.success
    # the plan's slots, moved to the world, keep every clearance (measured by distance)
    back = fm.relative_pose(np.zeros(3), goal)          # the world origin in the goal's frame
    for q in plan.q[1:]:
        world = fm.relative_pose(q, back)               # the reference's world pose
        for c1, c2, clearance in slots:
            place = world[:2] + np.array([[np.cos(world[2]), -np.sin(world[2])],
                                          [np.sin(world[2]), np.cos(world[2])]]) @ (c1, c2)
            assert float(block.distance(place)) >= clearance - 1e-6
            assert float(wall.distance(place)) >= clearance - 1e-6
    # the formation without the block would drive straight through it
    free = fm.TrajectoryLayer(goal, fm.TrajectoryLayerDesign(jit=False)).solve(0.0, (0, 0, 0))
    ahead = [fm.relative_pose(q, back)[:2] for q in free.q]
    assert min(float(block.distance(p)) for p in ahead) < 0


def test_simulate_bad_input(diamond, laws):
    q0s = placement(diamond)
    with pytest.raises(ValueError, match="q0s"):
        fm.simulate(diamond, np.zeros((3, 3)), (5, 0, 0), 1.0, laws=laws)
    with pytest.raises(ValueError, match="q0s"):
        fm.simulate(diamond, {"L": (0, 0, 0)}, (5, 0, 0), 1.0, laws=laws)
    with pytest.raises(ValueError, match="goal"):
        fm.simulate(diamond, q0s, (5, 0), 1.0, laws=laws)
    with pytest.raises(ValueError, match="t_final"):
        fm.simulate(diamond, q0s, (5, 0, 0), 1.05, laws=laws)
    with pytest.raises(ValueError, match="shares"):
        fm.simulate(diamond, q0s, (5, 0, 0), 1.0, laws=laws,
                    trajectory=fm.TrajectoryLayerDesign(share=0.8))
    with pytest.raises(ValueError, match="formation must be"):
        fm.simulate("diamond", q0s, (5, 0, 0), 1.0)
    with pytest.raises(ValueError, match="multiple of"):
        fm.simulate(diamond, q0s, (5, 0, 0), 1.0, formation_layer=fm.FormationLayerDesign(h=0.03))
    with pytest.raises(ValueError, match="contradicts the prebuilt laws"):
        fm.simulate(diamond, q0s, (5, 0, 0), 1.0, laws=laws,
                    formation_layer=fm.FormationLayerDesign(h=0.03))


def test_v_shape_is_two_chains_on_the_v_formation_offsets():
    V = fm.Formation.v_shape(5, spacing=1.0)
    np.testing.assert_allclose(V.desired_positions(), fm.v_formation_offsets(5, 1.0))
    assert V.parent("left2") == "left1" and V.parent("right1") == "L"
    assert max(V.depth(v) for v in V.vehicles) == 3
    with pytest.raises(ValueError, match="margin"):
        fm.Formation.v_shape(3, margin=0.0)


def test_v_shape_run_keeps_its_boxes(laws):
    V = fm.Formation.v_shape(5)
    run = fm.simulate(V, placement(V, seed=2), goal=(16.0, 4.0, 0.245), t_final=20.0)
    assert len(run.vehicles) == 5 and run.goal_error() < 0.06
    assert run.largest_wheel_speed() <= 1.0 + 1e-12
    for name, vehicle in run.vehicles.items():
        np.testing.assert_allclose(vehicle.t, run.t)
        assert run.box_margin(name) > 0.0


def test_scattered_placement_is_seeded_and_checked(diamond):
    first, again = fm.scattered_placement(diamond, seed=4), fm.scattered_placement(diamond, seed=4)
    assert first == again and set(first) == set(diamond.vehicles)
    with pytest.raises(ValueError, match="spread"):
        fm.scattered_placement(diamond, spread=-1.0)
    with pytest.raises(ValueError, match="formation"):
        fm.scattered_placement("diamond")


# ---------------------------------------------------------------------------------------------
# The reproducers of the safety review: prebuilt objects are checked, never silently preferred
# ---------------------------------------------------------------------------------------------


def test_a_prebuilt_trajectory_layer_cannot_drop_the_obstacles_or_change_the_goal(diamond, laws):
    start = fm.scattered_placement(diamond)
    layer = fm.TrajectoryLayer((3, 0, 0), slots=fm.formation_slots(diamond))
    with pytest.raises(ValueError, match="obstacles contradict the prebuilt trajectory_layer"):
        fm.simulate(diamond, start, (3, 0, 0), 6.0, laws=laws, trajectory_layer=layer,
                    obstacles=[Disc((1.5, 0.3), 0.4)])
    with pytest.raises(ValueError, match="built for the goal"):
        fm.simulate(diamond, start, (3, 0, 0), 6.0, laws=laws,
                    trajectory_layer=fm.TrajectoryLayer((-3, 0, 0), slots=fm.formation_slots(diamond)))
    with pytest.raises(ValueError, match="contradicts the prebuilt trajectory_layer"):
        fm.simulate(diamond, start, (3, 0, 0), 1.0, laws=laws, trajectory_layer=layer,
                    trajectory=fm.TrajectoryLayerDesign(share=0.6))


def test_prebuilt_laws_cannot_bypass_the_wheel_limits_or_the_zones(diamond, laws):
    start = fm.scattered_placement(diamond)
    with pytest.raises(ValueError, match="contradicts the prebuilt laws"):
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws,
                    trajectory=fm.TrajectoryLayerDesign(share=0.9),
                    formation_layer=fm.FormationLayerDesign(share=0.1))
    with pytest.raises(ValueError, match="shares add up"):      # the laws' own 0.3 with 0.9
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws,
                    trajectory=fm.TrajectoryLayerDesign(share=0.9))
    zone = {"A": (np.array([[1.0, 0, 0]]), np.array([0.1]))}
    with pytest.raises(ValueError, match="forbidden_zones"):
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws, forbidden_zones=zone)
    other = fm.Formation(vehicles=("L", "A", "B", "C"), edges=(
        fm.Edge("ref", "L"), fm.Edge("L", "A", (-2.0, 1.0)), fm.Edge("L", "B", (-1.0, -1.0)),
        fm.Edge("A", "C", (-1.0, -1.0))))
    with pytest.raises(ValueError, match="another formation"):
        fm.simulate(other, fm.scattered_placement(other), (3, 0, 0), 3.0, laws=laws)


def test_obstacles_covering_the_start_or_the_goal_are_refused(diamond, laws):
    start = fm.scattered_placement(diamond)
    with pytest.raises(ValueError, match="covers the start"):
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws, obstacles=[Disc((0.0, 0.0), 0.4)])
    with pytest.raises(ValueError, match="covers the goal"):
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws, obstacles=[Disc((3.0, 0.0), 0.4)])
    with pytest.raises(ValueError, match="covers the goal"):     # a rectangle, by its distance
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws,
                    obstacles=[Rectangle(1.0, 2.0, 1.5, 2.5)])
    with pytest.raises(ValueError, match=r"obstacles\[0\] must be an obstacle"):
        fm.simulate(diamond, start, (3, 0, 0), 3.0, laws=laws, obstacles=[((8.0, 0.7), 0.5)])


def test_run_goal_does_not_share_memory_with_the_argument(diamond, laws):
    goal = np.array([1.0, 0.0, 0.0])
    run = fm.simulate(diamond, fm.scattered_placement(diamond), goal, 0.2, laws=laws)
    goal[0] = 99.0
    assert run.goal[0] == 1.0


@pytest.mark.parametrize(("call", "argument"), [
    (lambda F: fm.formation_laws(F, forbidden_zones={"A": (np.array([[1.0, 0, 0]]),
                                                           np.array([np.nan]))}), "d"),
    (lambda F: fm.formation_laws(F, forbidden_zones={"A": (np.array([[1.0, 0, 0], [-1, 0, 0]]),
                                                           np.array([-100.0, -100.0]))}), "infeasible"),
    (lambda F: fm.Formation("AB", ()), "vehicles"),
    (lambda F: fm.simulate(F, {"L": (0, 0, 1j), "A": (0, 0, 0), "B": (0, 0, 0), "C": (0, 0, 0)},
                           (1, 0, 0), 1.0), "q0s"),
    (lambda F: fm.simulate(F, fm.scattered_placement(F), (1, 0, 0), None), "t_final"),
    (lambda F: fm.simulate(F, fm.scattered_placement(F), (1, 0, 0), 1.0,
                           loop=fm.LoopOptions(plant_substeps=2.5)), "plant_substeps"),
    (lambda F: fm.simulate(F, fm.scattered_placement(F), (1, 0, 0), 1.0, progress=3), "progress"),
    (lambda F: fm.zero_order_hold([[0.0]], [[1.0]], "0.1"), "h"),
])
def test_safety_review_reproducers(diamond, call, argument):
    with pytest.raises(ValueError, match=argument):
        call(diamond)


def test_final_alignment_removes_the_frozen_lateral_errors():
    diamond = fm.Formation.diamond(spacing=1.0, margin=0.5)
    laws = fm.formation_laws(diamond)
    q0s = fm.scattered_placement(diamond, heading=0.1, spread=0.25, heading_spread=0.3, seed=1)
    goal = np.array([16.0, 4.0, 0.245])
    frozen = fm.simulate(diamond, q0s, goal, 30.0, laws=laws, check_online=False)
    aligned = fm.simulate(diamond, q0s, goal, 30.0, laws=laws, check_online=False,
                          loop=fm.LoopOptions(align_at_goal=True))
    before = max(np.hypot(*frozen.vehicles[v].error[-1, :2]) for v in diamond.order)
    after = max(np.hypot(*aligned.vehicles[v].error[-1, :2]) for v in diamond.order)
    assert before > 0.2          # (7.13) at v_n = 0 cannot remove them
    assert after <= 0.051
    assert aligned.largest_wheel_speed() <= aligned.wheel_limit + 1e-9


# ---------------------------------------------------------------------------------------------
# Section 7.5.3: the trajectory layer updated every k samples, and what the vehicles receive
# ---------------------------------------------------------------------------------------------

GOAL = (16.0, 4.0, 0.245)


class RecordingLayer(fm.TrajectoryLayer):
    """The trajectory layer, keeping every plan it returns with the time it was asked at."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.plans = []

    def solve(self, t, q, previous=None):
        plan = super().solve(t, q, previous)
        self.plans.append((t, plan))
        return plan


def test_period_one_with_a_reused_layer_is_the_loop_of_every_sample(diamond, laws, seeded_run):
    layer = fm.TrajectoryLayer(GOAL, slots=fm.formation_slots(diamond))
    for _ in range(2):   # the same layer twice: a reused layer carries nothing over
        run = fm.simulate(diamond, placement(diamond), GOAL, 20.0, laws=laws, trajectory_layer=layer,
                          loop=fm.LoopOptions(trajectory_period=1))
        assert run.trajectory_period == 1
        np.testing.assert_array_equal(run.reference, seeded_run.reference)
        np.testing.assert_array_equal(run.u_reference, seeded_run.u_reference)
        for name in diamond.vehicles:
            np.testing.assert_array_equal(run.vehicles[name].q, seeded_run.vehicles[name].q)
            np.testing.assert_array_equal(run.vehicles[name].error, seeded_run.vehicles[name].error)
        assert run.statuses == seeded_run.statuses and run.arrival_time == seeded_run.arrival_time
    assert "held plan" not in seeded_run.sources and "held" not in seeded_run.statuses


@pytest.fixture(scope="module")
def held_run(diamond, laws):
    layer = RecordingLayer(GOAL, slots=fm.formation_slots(diamond))
    run = fm.simulate(diamond, placement(diamond), GOAL, 6.0, laws=laws, trajectory_layer=layer,
                      loop=fm.LoopOptions(trajectory_period=5), check_online=False)
    return run, layer.plans


def test_between_updates_the_vehicles_follow_the_last_plan_shifted_in_time(held_run):
    run, plans = held_run
    period, delta = 5, 0.1
    assert [t for t, _ in plans] == pytest.approx([j * period * delta for j in range(12)])
    assert all(plan.success for _, plan in plans)
    for j, (_, plan) in enumerate(plans):
        rows = slice(j * period, (j + 1) * period)
        # the applied wheel speeds of the period are the plan's first rows (clipped to 0.7)
        np.testing.assert_array_equal(run.u_reference[rows], np.clip(plan.u[:period], -0.7, 0.7))
        assert run.sources[rows] == ("plan",) + ("held plan",) * (period - 1)
        assert run.statuses[j * period + 1:(j + 1) * period] == ("held",) * (period - 1)
    assert np.count_nonzero(run.solve_times) == len(plans)


def test_a_longer_period_changes_the_run_within_the_limits(held_run, seeded_run):
    run, _ = held_run
    every = seeded_run.reference[: len(run.t)]
    assert np.max(np.abs(run.reference - every)) > 1e-3     # the held plans drive another path
    np.testing.assert_array_equal(run.reference[0], every[0])
    assert run.largest_wheel_speed() <= 1.0 + 1e-12
    assert np.max(np.abs(run.u_reference)) <= 0.7 + 1e-12


def test_transmitted_bytes_count_the_arrays_the_vehicles_receive(diamond, held_run, seeded_run):
    run, plans = held_run
    counted = fm.transmitted_bytes(run)
    every = fm.transmitted_bytes(seeded_run)
    steps = len(run.t) - 1
    # independently: float64 wheel speeds (2), the reference's pose (3), the parent's pose (3)
    control, pose = np.zeros(2).nbytes, np.zeros(3).nbytes
    trajectory = plans[0][1].q.nbytes                     # a whole predicted trajectory
    assert trajectory == 8 * 3 * (round(3.2 / 0.1) + 1) == 792
    for name in diamond.vehicles:
        poses = pose * (1 if diamond.parent(name) == fm.REFERENCE else 2)
        assert counted[name]["scheme"] == control + poses == every[name]["scheme"]
        assert counted[name]["samples"] == steps        # the reference is not stopped by 6 s
        # one whole trajectory per update, spread over the period's samples
        assert counted[name]["whole_trajectories"] == pytest.approx(
            poses + trajectory * len(plans) / steps, rel=1e-12)
        # every sample an update: one trajectory per sample while the layer steers
        assert every[name]["whole_trajectories"] == poses + trajectory
        assert every[name]["samples"] == round(seeded_run.arrival_time / 0.1)
    assert counted["L"]["scheme"] == 40 and counted["C"]["scheme"] == 64


@pytest.mark.parametrize("period", [0, 2.5, "5", 33, True])
def test_trajectory_period_is_checked(diamond, laws, period):
    with pytest.raises(ValueError, match="trajectory_period"):
        fm.simulate(diamond, placement(diamond), GOAL, 1.0, laws=laws,
                    loop=fm.LoopOptions(trajectory_period=period))


def test_transmitted_bytes_refuses_what_it_cannot_count(diamond, laws, seeded_run):
    with pytest.raises(ValueError, match="run must be a FormationRun"):
        fm.transmitted_bytes("run")
    with pytest.raises(ValueError, match="run must carry"):
        fm.transmitted_bytes(dataclasses.replace(seeded_run, messages={}))
    # every vehicle at its place of the goal's formation: the layer stops at the first sample
    at_goal = {v: (*place, GOAL[2]) for v, place in zip(diamond.vehicles, diamond.targets(GOAL),
                                                         strict=True)}
    parked = fm.simulate(diamond, at_goal, GOAL, 0.2, laws=laws, reference_start=GOAL)
    assert parked.arrival_time == 0.0
    with pytest.raises(ValueError, match="no sample was steered"):
        fm.transmitted_bytes(parked)
