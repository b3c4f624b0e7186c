"""The reorganisation of Chapter 8: the DP, its exact references, the assignment and MILP methods."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import reorg
from thesislib._validate import real_array
from thesislib.geometry import Piece
from thesislib.obstacles import Disc, Rectangle
from thesislib.reorg import paths, problem, solvers

TABLE_8_1 = [(35, 185), (183, 64), (348, 349), (30, 200)]
TABLE_8_2 = [(95, 258), (294, 258), (195, 169), (195, 347)]


@given(st.sets(st.integers(0, 40), max_size=10))
def test_bit_sets_round_trip(elements):
    assert reorg.bits_to_set(reorg.set_bits(elements)) == sorted(elements)


@given(st.integers(2, 5), st.lists(st.integers(0, 4), min_size=1, max_size=8))
def test_base_k_numerals_round_trip(base, digits):
    digits = [d % base for d in digits]
    value = reorg.encode_sequence(digits, base)
    assert reorg.decode_sequence(value, len(digits), base) == digits
    rest, last = reorg.split_sequence(value, base)
    assert last == digits[-1] and rest == reorg.encode_sequence(digits[:-1], base)


def test_example_5_of_the_thesis():
    assert reorg.encode_sequence([1, 0, 2, 1], 3) == 34
    assert reorg.split_sequence(34, 3) == (11, 1)
    assert reorg.set_bits([0, 2]) == 0b101


points = st.tuples(st.floats(-50, 50), st.floats(-50, 50))


def dense_closest(first, second, intervals):
    """``(horizon, sampled minimum distance)`` over ``intervals`` equal steps up to one second
    after the later arrival."""
    horizon = max(first.duration, second.duration) + 1.0
    t = np.linspace(0, horizon, intervals + 1)
    return horizon, np.min(np.linalg.norm(first.position(t) - second.position(t), axis=1))


@settings(max_examples=60, deadline=None)
@given(points, points, points, points, st.floats(0.3, 3), st.floats(0.3, 3))
def test_closest_approach_agrees_with_dense_sampling(a1, b1, a2, b2, v1, v2):
    m1 = reorg.Motion.straight(a1, b1, v1)
    m2 = reorg.Motion.straight(a2, b2, v2)
    exact, when = reorg.closest_approach(m1, m2)
    horizon, sampled = dense_closest(m1, m2, 20000)
    assert exact <= sampled + 1e-9
    assert sampled - exact <= (v1 + v2) * horizon / 20000 + 1e-9
    assert math.isclose(np.linalg.norm(m1.position([when])[0] - m2.position([when])[0]), exact,
                        rel_tol=1e-9, abs_tol=1e-9)


instances = st.integers(0, 10_000)


@settings(max_examples=40, deadline=None)
@given(instances, st.integers(2, 4), st.integers(0, 2), st.integers(1, 3),
       st.sampled_from(reorg.OBJECTIVES))
def test_dp_without_collisions_equals_exhaustive_search(seed, n, extra, k, objective):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 100, (n, 2))
    targets = rng.uniform(0, 100, (n + extra, 2))
    speeds = tuple(np.linspace(0.5, 1.5, k))
    dp = reorg.reorganize(starts, targets, speeds, objective=objective)
    brute = reorg.reorganize(starts, targets, speeds, objective=objective, method="exhaustive")
    assert dp.time == pytest.approx(brute.time)
    assert len(set(dp.assignment)) == n


@settings(max_examples=30, deadline=None)
@given(instances, st.integers(2, 4), st.integers(1, 3))
def test_every_solution_with_a_separation_is_collision_free(seed, n, k):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 100, (n, 2))
    targets = rng.uniform(0, 100, (n, 2))
    result = reorg.reorganize(starts, targets, tuple(np.linspace(0.5, 1.5, k)), separation=10.0)
    brute = reorg.reorganize(starts, targets, tuple(np.linspace(0.5, 1.5, k)), separation=10.0,
                             method="exhaustive")
    if result.feasible:
        for i in range(n):
            for j in range(i):
                assert reorg.closest_approach(result.paths[i], result.paths[j])[0] >= 10.0
        assert result.time >= brute.time - 1e-9      # never better than the true optimum
    else:
        assert math.isinf(result.time)


def test_the_example_of_section_8_5():
    one_free = reorg.reorganize(TABLE_8_1, TABLE_8_2, (1.0,))
    one_safe = reorg.reorganize(TABLE_8_1, TABLE_8_2, (1.0,), separation=15.0)
    assert one_free.assignment != one_safe.assignment       # the allocation changes
    assert one_safe.time > one_free.time                    # and the switch takes longer
    three_free = reorg.reorganize(TABLE_8_1, TABLE_8_2, (0.5, 0.75, 1.0))
    three_safe = reorg.reorganize(TABLE_8_1, TABLE_8_2, (0.5, 0.75, 1.0), separation=15.0)
    assert three_safe.assignment == three_free.assignment   # same allocation
    assert three_safe.time == pytest.approx(three_free.time)  # no longer
    assert three_safe.speeds[0] < 1.0                       # vehicle A slows down


@pytest.mark.parametrize(("kwargs", "argument"), [
    ({"targets": [(0, 0)]}, "targets must number"),
    ({"targets": [(0, 0), (0, 0)]}, "distinct"),
    ({"speeds": (1.0, -1.0)}, "speeds"),
    ({"speeds": ()}, "speeds"),
    ({"separation": 0.0}, "separation"),
    ({"starts": [(0, np.nan), (1, 1)]}, "finite"),
    ({"objective": "fuel"}, "objective"),
    ({"method": "greedy"}, "method"),
    ({"obstacles": [(5.0, 4.0, 0.0, 1.0)]}, "obstacle minimum"),
])
def test_bad_input_names_the_argument(kwargs, argument):
    arguments = {"starts": [(0, 0), (10, 0)], "targets": [(0, 10), (10, 10)]}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=argument):
        reorg.reorganize(**arguments)


def test_obstacle_path_goes_around_and_has_the_printed_arc_length():
    block = Rectangle(40.0, 60.0, 40.0, 55.0)
    geo = reorg.obstacle_path((20.0, 30.0), (80.0, 70.0), block)
    motion = reorg.Motion(geo.pieces, 2.0)
    samples = motion.position(np.linspace(0, motion.duration, 5000))
    assert not block.contains(samples).any()
    np.testing.assert_allclose(motion.end, (80.0, 70.0), atol=1e-9)
    assert geo.pieces[1].length == pytest.approx(2 * geo.r * geo.beta)
    for point in (geo.A1, geo.Q, np.array([80.0, 70.0])):
        assert np.linalg.norm(point - geo.C) == pytest.approx(geo.r)
    straight = reorg.obstacle_path((0.0, 0.0), (10.0, 0.0), block)
    assert straight.straight and len(straight.pieces) == 1 and straight.Q is None


@settings(max_examples=25, deadline=None)
@given(points, points, st.floats(0.5, 2.0))
def test_closest_approach_with_arcs_agrees_with_dense_sampling(a, b, speed):
    block = Rectangle(40.0, 60.0, 40.0, 55.0)
    pieces = reorg.obstacle_path((20.0, 30.0), (80.0, 70.0), block).pieces
    around = reorg.Motion(pieces, 1.0)
    other = reorg.Motion.straight(a, b, speed)
    exact, _ = reorg.closest_approach(around, other)
    horizon, sampled = dense_closest(around, other, 40000)
    assert exact <= sampled + 1e-7
    assert sampled - exact <= (1.0 + speed) * horizon / 40000 + 1e-7


@settings(max_examples=20, deadline=None)
@given(instances, st.integers(2, 4), st.integers(1, 2))
def test_branch_and_bound_equals_exhaustive_search_with_collisions(seed, n, k):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 80, (n, 2))
    targets = rng.uniform(0, 80, (n, 2))
    speeds = tuple(np.linspace(1.0, 0.5, k))
    exact = reorg.reorganize(starts, targets, speeds, separation=10.0, method="branch_and_bound")
    brute = reorg.reorganize(starts, targets, speeds, separation=10.0, method="exhaustive")
    assert exact.feasible == brute.feasible
    if brute.feasible:
        assert exact.time == pytest.approx(brute.time)
        for i in range(n):
            for j in range(i):
                assert reorg.closest_approach(exact.paths[i], exact.paths[j])[0] >= 10.0


def test_paths_around_obstacles_in_the_reorganisation():
    block = Rectangle(40.0, 60.0, 40.0, 55.0)
    result = reorg.reorganize([(20.0, 30.0), (20.0, 80.0)], [(80.0, 70.0), (90.0, 20.0)],
                              obstacles=[block])
    for motion in result.paths:
        samples = motion.position(np.linspace(0, motion.duration, 2000))
        assert not block.contains(samples).any()


# ---------------------------------------------------------------------------------------------
# Any obstacle at rest of the protocol: a disc
# ---------------------------------------------------------------------------------------------


def sampled_clearance(motion, disc, samples=20_000):
    """Least distance from a densely sampled motion to a disc's boundary (negative inside),
    computed from the centre and radius alone, without the library's obstacle tests."""
    points = motion.position(np.linspace(0, motion.duration, samples))
    return float(np.min(np.linalg.norm(points - np.asarray(disc.centre), axis=1)) - disc.radius)


def test_a_reorganisation_goes_around_a_disc_decided_exactly():
    disc = Disc((50.0, 50.0), 8.0)
    starts = [(20.0, 45.0), (20.0, 60.0), (20.0, 90.0)]
    targets = [(80.0, 55.0), (80.0, 40.0), (80.0, 90.0)]
    # the reference: every straight move of the first two vehicles to the first two targets
    # crosses the disc (distance of the centre to the segment below the radius)
    for i in (0, 1):
        for j in (0, 1):
            a, b = np.asarray(starts[i]), np.asarray(targets[j])
            s = np.clip(np.dot(np.asarray(disc.centre) - a, b - a) / np.dot(b - a, b - a), 0, 1)
            assert np.linalg.norm(a + s * (b - a) - disc.centre) < disc.radius
    for method in ("dp", "exhaustive", "milp"):
        plan = reorg.reorganize(starts, targets, (1.0, 0.5), separation=5.0, obstacles=[disc],
                                method=method)
        assert plan.feasible
        detours = [m for m in plan.paths if not m.straight_line]
        assert len(detours) == 2                   # the two crossing vehicles go around
        for i, motion in enumerate(plan.paths):
            assert not reorg.motion_meets(motion.pieces, [disc])       # decided exactly
            assert sampled_clearance(motion, disc) > 0                 # and sampling agrees
            np.testing.assert_allclose(motion.start, starts[i], atol=1e-12)
            np.testing.assert_allclose(motion.end, targets[plan.assignment[i]], atol=1e-9)
        for i, j in itertools.combinations(range(3), 2):
            assert reorg.closest_approach(plan.paths[i], plan.paths[j])[0] >= 5.0
        # the detour is longer than the straight line it replaces
        for i, motion in enumerate(plan.paths):
            straight = math.dist(starts[i], targets[plan.assignment[i]])
            assert motion.length >= straight - 1e-9
            assert (motion.length > straight + 1e-6) == (not motion.straight_line)
    blind = reorg.reorganize(starts, targets, (1.0, 0.5), separation=5.0)
    assert any(reorg.motion_meets(m.pieces, [disc]) for m in blind.paths)


def test_obstacle_path_past_a_disc_uses_the_box_and_checks_the_disc():
    disc = Disc((5.0, 0.0), 1.0)
    around = reorg.obstacle_path((0.0, 0.0), (10.0, 0.0), disc)
    assert not around.straight and around.vertex_rank == 0
    box = disc.bounding_box()
    assert any(np.array_equal(around.Q0, v) for v in box.vertices)     # a vertex of the box
    np.testing.assert_allclose(around.P, (5.0, 0.0))                    # middle of the clipped part
    assert not reorg.motion_meets(around.pieces, [disc])
    assert sampled_clearance(reorg.Motion(around.pieces, 1.0), disc) > 0
    # a fixed push is taken as given
    wider = reorg.obstacle_path((0.0, 0.0), (10.0, 0.0), disc, push=1.0)
    assert wider.push == 1.0 and wider.length > around.length
    assert not reorg.motion_meets(wider.pieces, [disc])
    # a segment through the box's corner that misses the disc goes straight (exact, not boxed)
    corner = reorg.obstacle_path((4.7, 2.0), (6.7, 0.0), disc)
    assert disc.segment_clearance((4.7, 2.0), (6.7, 0.0)) > 0
    assert box.meets(corner.pieces[0]) and corner.straight


def test_a_reorganisation_keeps_the_straight_move_past_a_box_corner_of_a_disc():
    disc = Disc((5.0, 0.0), 1.0)
    plan = reorg.reorganize([(4.7, 2.0)], [(6.7, 0.0)], obstacles=[disc])
    assert plan.paths[0].straight_line
    assert plan.time == pytest.approx(math.dist((4.7, 2.0), (6.7, 0.0)))


def test_a_moving_disc_is_refused_with_a_clear_error():
    moving = Disc((50.0, 50.0), 8.0, velocity=(1.0, 0.0))
    with pytest.raises(ValueError, match=r"obstacles\[0\] moves.*only obstacles at rest"):
        reorg.reorganize([(0.0, 0.0)], [(100.0, 100.0)], obstacles=[moving])
    with pytest.raises(ValueError, match="obstacle must be at rest"):
        reorg.obstacle_path((0.0, 0.0), (100.0, 100.0), moving)
    with pytest.raises(ValueError, match="obstacle must be one obstacle"):
        reorg.obstacle_path((0.0, 0.0), (100.0, 100.0), (1.0, 2.0, 3.0, 4.0))


@settings(max_examples=100, deadline=None)
@given(points, points, points, st.floats(0.05, 3.0))
def test_paths_past_a_random_disc_never_meet_it(a, b, centre, radius):
    disc = Disc(np.asarray(centre) / 10, radius)
    a, b = np.asarray(a) / 10, np.asarray(b) / 10
    pieces = paths._path_pieces(a, b, (disc,))
    crossing = disc.segment_clearance(a, b) <= 0
    if pieces is None:              # no detour found (an end in or near the disc): say so
        assert crossing
        return
    assert not reorg.motion_meets(pieces, (disc,))
    assert sampled_clearance(reorg.Motion(pieces, 1.0), disc) >= -1e-12
    assert (len(pieces) == 1) == (not crossing)     # straight exactly when it misses


def test_plot_reorganization_draws_rectangles_and_discs():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    from thesislib import plotting

    disc, block = Disc((50.0, 50.0), 8.0), Rectangle(40.0, 60.0, 70.0, 75.0)
    starts, targets = [(20.0, 45.0), (20.0, 90.0)], [(80.0, 55.0), (80.0, 90.0)]
    plan = reorg.reorganize(starts, targets, obstacles=[disc, block])
    fig, ax = plt.subplots()
    try:
        plotting.plot_reorganization(ax, plan, starts, targets, obstacles=[disc, block])
        circles = [p for p in ax.patches if isinstance(p, Circle)]
        polygons = [p for p in ax.patches if isinstance(p, Polygon)]
        assert len(circles) == 1 and circles[0].center == (50.0, 50.0)
        assert circles[0].radius == 8.0
        assert len(polygons) == 1
        np.testing.assert_array_equal(polygons[0].get_xy()[:4], block.vertices)
        moving = plotting.draw_obstacle(ax, Disc((0.0, 0.0), 1.0, velocity=(1.0, 2.0)), t=2.0)
        assert moving.center == (2.0, 4.0)
        with pytest.raises(ValueError, match="obstacle must be"):
            plotting.draw_obstacle(ax, (0.0, 1.0, 0.0, 1.0))
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Obstacles decided exactly, and the reproducers of the safety review
# ---------------------------------------------------------------------------------------------


def dense_inside(pieces, obstacle, samples=20_000):
    """Points of a path, sampled densely, that lie in the obstacle."""
    motion = reorg.Motion(pieces, 1.0)
    return int(obstacle.contains(motion.position(np.linspace(0, motion.duration, samples))).sum())


thin = st.tuples(st.floats(-5, 5), st.floats(0.005, 0.2), st.floats(-5, 5), st.floats(0.5, 4.0),
                 st.booleans())


@settings(max_examples=150, deadline=None)
@given(points, points, thin)
def test_exact_obstacle_test_agrees_with_dense_sampling_on_thin_walls(a, b, wall):
    x0, width, y0, length, vertical = wall
    obstacle = (Rectangle(x0, x0 + width, y0, y0 + length) if vertical
                else Rectangle(x0, x0 + length, y0, y0 + width))
    a, b = np.asarray(a) / 10, np.asarray(b) / 10
    pieces = paths._path_pieces(a, b, (obstacle,))
    if pieces is None:            # no detour found: nothing to check
        return
    meets = reorg.motion_meets(pieces, (obstacle,))
    inside = dense_inside(pieces, obstacle)
    assert not meets                      # a path the library returns never meets the wall
    assert inside == 0                    # and dense sampling agrees
    # the exact test itself agrees with sampling on each piece (a sampled point inside implies a meet)
    for piece in pieces:
        if dense_inside((piece,), obstacle, 5_000) > 0:
            assert obstacle.meets(piece)


@settings(max_examples=100, deadline=None)
@given(points, st.floats(0.5, 30), st.floats(-math.pi, math.pi), st.floats(-6, 6), thin)
def test_exact_arc_test_agrees_with_dense_sampling(centre, radius, angle0, sweep, wall):
    x0, width, y0, length, vertical = wall
    obstacle = (Rectangle(x0, x0 + width, y0, y0 + length) if vertical
                else Rectangle(x0, x0 + length, y0, y0 + width))
    c = np.asarray(centre) / 10
    start = c + radius * np.array([math.cos(angle0), math.sin(angle0)])
    end = c + radius * np.array([math.cos(angle0 + sweep), math.sin(angle0 + sweep)])
    arc = Piece("arc", start, end, centre=c, radius=radius, angle0=angle0, sweep=sweep)
    if dense_inside((arc,), obstacle, 100_000) > 0:
        assert obstacle.meets(arc)


def test_a_long_flat_arc_cannot_cross_a_thin_wall_unseen():
    # the reproducer: 400 samples used to miss the wall; the exact test does not
    result = reorg.reorganize([[-0.38, 3.09]], [[4.36, -0.06]], obstacles=[(0.64, 1.14, 2.14, 2.17)])
    wall = Rectangle(0.64, 1.14, 2.14, 2.17)
    if result.feasible:
        assert not reorg.motion_meets(result.paths[0].pieces, [wall])
        assert dense_inside(result.paths[0].pieces, wall, 100_000) == 0


def test_results_do_not_share_memory_with_the_inputs():
    A = np.array([[0.0, 0.0], [1.0, 0.0]])
    result = reorg.reorganize(A, [[0, 3], [1, 3]])
    A[0, 0] = 99.0
    assert result.paths[0].start[0] == 0.0


def test_intractable_sizes_are_refused_with_the_estimate():
    A, B = np.random.default_rng(0).uniform(0, 10, (2, 14, 2))
    with pytest.raises(ValueError, match=r"would visit up to 4.78e\+06 states"):
        reorg.reorganize(A, B, (1, 2), separation=0.3)
    with pytest.raises(ValueError, match="would enumerate"):
        reorg.reorganize(A, B, (1, 2), separation=0.3, method="exhaustive")
    with pytest.raises(ValueError, match="stopped after max_states = 2000 nodes"):
        reorg.reorganize(A, B, (1, 2), separation=0.3, method="branch_and_bound", max_states=2000)
    assert reorg.dp_state_estimate(14, 14, 2, True) == sum(
        math.comb(14, i + 1) * 2 ** (i + 1) for i in range(14))


def test_branch_and_bound_at_its_node_limit_returns_a_feasible_not_optimal_answer():
    rng = np.random.default_rng(3)
    starts, targets = rng.uniform(0, 200, (2, 6, 2))
    full = reorg.reorganize(starts, targets, (1.0, 0.5), separation=10.0, method="branch_and_bound")
    limited = reorg.reorganize(starts, targets, (1.0, 0.5), separation=10.0, method="branch_and_bound",
                               max_states=full.states_visited // 2 + 1)
    assert full.status == "optimal" and limited.status in ("feasible", "optimal")
    assert limited.time >= full.time - 1e-9


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: reorg.reorganize([[0, 0]], [[1, 1]], obstacles=(0, 1, 0, 1)), "obstacles"),
    (lambda: reorg.reorganize([[0, 0]], [[1, 1]], obstacles=[("a", 1, 0, 1)]), "obstacles"),
    (lambda: reorg.reorganize([[0, 1j]], [[1, 1]]), "starts"),
    (lambda: reorg.reorganize([[0, 0]], [[1, 1]], separation="1"), "separation"),
    (lambda: reorg.reorganize([[0, 0]], [[1, 1]], speeds=None), "speeds"),
    (lambda: reorg.reorganize([[0, 0]], [[1, 1]], max_states=0), "max_states"),
    (lambda: Rectangle("a", 1, 0, 1), "x_min"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


# ---------------------------------------------------------------------------------------------
# Exact methods at scale: assignment (no separation) and MILP (with one)
# ---------------------------------------------------------------------------------------------

def _random_instance(seed, n, extra, k, with_obstacle):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 100, (n, 2))
    targets = rng.uniform(0, 100, (n + extra, 2))
    speeds = tuple(np.linspace(1.5, 0.5, k))
    obstacles = []
    if with_obstacle:
        x, y = rng.uniform(20, 70, 2)
        obstacles = [Rectangle(x, x + rng.uniform(2, 20), y, y + rng.uniform(2, 20))]
    return starts, targets, speeds, obstacles


@settings(max_examples=40, deadline=None)
@given(instances, st.integers(1, 4), st.integers(0, 2), st.integers(1, 3), st.booleans(),
       st.sampled_from(reorg.OBJECTIVES))
def test_assignment_equals_exhaustive_search_without_separation(seed, n, extra, k, obstacle,
                                                                objective):
    starts, targets, speeds, obstacles = _random_instance(seed, n, extra, k, obstacle)
    brute = reorg.reorganize(starts, targets, speeds, obstacles=obstacles, objective=objective,
                             method="exhaustive")
    fast = reorg.reorganize(starts, targets, speeds, obstacles=obstacles, objective=objective,
                            method="assignment")
    assert fast.status == brute.status
    if brute.feasible:
        assert fast.time == pytest.approx(brute.time, rel=1e-12)
        assert len(set(fast.assignment)) == n
        assert not any(reorg.motion_meets(m.pieces, obstacles) for m in fast.paths)
        if objective != "total_distance":
            assert set(fast.speeds) == {max(speeds)}


@settings(max_examples=40, deadline=None)
@given(instances, st.integers(2, 4), st.integers(0, 1), st.integers(1, 3), st.booleans(),
       st.sampled_from(reorg.OBJECTIVES), st.sampled_from([5.0, 15.0, 30.0]))
def test_milp_equals_exhaustive_search_with_separation(seed, n, extra, k, obstacle, objective,
                                                       separation):
    starts, targets, speeds, obstacles = _random_instance(seed, n, extra, k, obstacle)
    common = dict(speeds=speeds, separation=separation, obstacles=obstacles, objective=objective)
    brute = reorg.reorganize(starts, targets, method="exhaustive", **common)
    exact = reorg.reorganize(starts, targets, method="milp", **common)
    assert exact.status == brute.status
    if brute.feasible:
        assert exact.time == pytest.approx(brute.time, rel=1e-9)
        assert exact.gap is not None and exact.gap <= 1e-9
        for i in range(n):          # collision-free by the exact scalar test
            for j in range(i):
                assert reorg.closest_approach(exact.paths[i], exact.paths[j])[0] >= separation
        assert not any(reorg.motion_meets(m.pieces, obstacles) for m in exact.paths)


def test_the_milp_proves_the_optimum_of_section_8_5():
    # the example of Section 8.5 with three speeds and epsilon = 15: the DP is a heuristic
    dp = reorg.reorganize(TABLE_8_1, TABLE_8_2, (0.5, 0.75, 1.0), separation=15.0)
    exact = reorg.reorganize(TABLE_8_1, TABLE_8_2, (0.5, 0.75, 1.0), separation=15.0,
                             method="milp")
    bnb = reorg.reorganize(TABLE_8_1, TABLE_8_2, (0.5, 0.75, 1.0), separation=15.0,
                           method="branch_and_bound")
    assert exact.status == "optimal" and dp.status == "feasible"
    assert exact.time == pytest.approx(bnb.time, rel=1e-9)
    assert exact.time <= dp.time + 1e-9


straight_motions = st.tuples(
    st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10),
    st.floats(0.1, 3.0))


@settings(max_examples=200, deadline=None)
@given(straight_motions, straight_motions, st.booleans(), st.booleans())
def test_vectorised_closest_approach_equals_the_scalar_one(first, second, rest1, same_end):
    x1, y1, u1, w1, v1 = first
    x2, y2, u2, w2, v2 = second
    if rest1:                      # a vehicle already at its target
        u1, w1 = x1, y1
    if same_end:                   # equal arrival times
        u2, w2 = x2 + (u1 - x1) * v2 / v1, y2 + (w1 - y1) * v2 / v1
    d, t = reorg.straight_closest_approaches([[x1, y1]], [[u1, w1]], [v1], [[x2, y2]],
                                             [[u2, w2]], [v2])
    m1, m2 = reorg.Motion.straight((x1, y1), (u1, w1), v1), reorg.Motion.straight((x2, y2), (u2, w2), v2)
    exact, _ = reorg.closest_approach(m1, m2)
    assert d[0] == pytest.approx(exact, abs=1e-9)
    # the reported time is where that distance is reached
    assert float(np.linalg.norm(m1.position(t[0])[0] - m2.position(t[0])[0])) == pytest.approx(
        d[0], abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(instances, st.booleans())
def test_vectorised_clipping_equals_the_scalar_one(seed, axis_aligned):
    rng = np.random.default_rng(seed)
    A, F = rng.integers(0, 10, (5, 2)).astype(float), rng.integers(0, 10, (6, 2)).astype(float)
    if axis_aligned:
        F[:, 0] = A[0, 0]           # vertical segments from the first start
    obstacle = Rectangle(3.0, 6.0, 2.0, 5.0)
    t0, t1, hit = paths._clip_segments(A, F, obstacle)
    for i in range(len(A)):
        for j in range(len(F)):
            expected = obstacle.segment_intersection(A[i], F[j])
            assert hit[i, j] == (expected is not None)
            if expected is not None:
                assert (t0[i, j], t1[i, j]) == pytest.approx(expected, abs=1e-12)


def test_assignment_scales_to_a_thousand_vehicles():
    rng = np.random.default_rng(5)
    starts, targets = rng.uniform(0, 1000, (1000, 2)), rng.uniform(0, 1000, (1000, 2))
    result = reorg.reorganize(starts, targets, method="assignment")
    assert result.status == "optimal" and sorted(result.assignment) == list(range(1000))
    # the bottleneck: no perfect matching uses only pairs strictly below it
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching
    D = np.linalg.norm(targets[None] - starts[:, None], axis=2)
    below = maximum_bipartite_matching(csr_matrix(D < result.time - 1e-9), perm_type="column")
    assert np.any(below < 0)


def test_a_milp_stopped_by_its_time_limit_says_so():
    rng = np.random.default_rng(11)
    starts, targets = rng.uniform(0, 300, (14, 2)), rng.uniform(0, 300, (14, 2))
    try:
        result = reorg.reorganize(starts, targets, (1.0, 0.75, 0.5), separation=30.0,
                                  method="milp", time_limit=1e-3)
    except ValueError as error:
        assert "time_limit" in str(error)
    else:
        assert result.status in ("feasible", "optimal")
        assert result.gap is not None and (result.status == "optimal") == (result.gap <= 1e-9)


@pytest.mark.parametrize("arguments, message", [
    (dict(separation=10.0, method="assignment"), "separation"),
    (dict(method="milp", time_limit=0.0), "time_limit"),
    (dict(method="milp", time_limit=-1.0), "time_limit"),
    (dict(method="dp", time_limit=1.0), "time_limit"),
    (dict(method="milp", max_states=10), "max_states"),
    (dict(method="assignment", max_states=10), "max_states"),
    (dict(method="hungarian"), "method"),
])
def test_exact_methods_refuse_what_they_cannot_honour(arguments, message):
    with pytest.raises(ValueError, match=message):
        reorg.reorganize(TABLE_8_1, TABLE_8_2, **arguments)


@settings(max_examples=25, deadline=None)
@given(instances, st.integers(2, 4), st.integers(1, 2), st.sampled_from([5.0, 20.0, 40.0]))
def test_conflict_table_equals_the_scalar_decision(seed, n, k, separation):
    # detours (arcs) go through the bounding-box and sampling filters: every pair is checked
    starts, targets, speeds, obstacles = _random_instance(seed, n, 1, k, True)
    inst = problem._Instance(real_array(starts, "s"), real_array(targets, "t"), speeds,
                           separation, "max_time", tuple(obstacles))
    table = inst.conflict_table()
    for i, j, v, m, jm, vm in itertools.product(range(n), range(n + 1), range(k), range(n),
                                               range(n + 1), range(k)):
        if i == m or j == jm or not (np.isfinite(inst.D[i, j]) and np.isfinite(inst.D[m, jm])):
            continue
        distance, _ = reorg.closest_approach(inst.motion(i, j, v), inst.motion(m, jm, vm))
        if abs(distance - separation) > 1e-6:
            assert table[inst.move_index(i, j, v), inst.move_index(m, jm, vm)] == (
                distance < separation)


@pytest.mark.parametrize("conflicts", ["lazy", "eager", "auto"])
@pytest.mark.parametrize("seed", range(6))
def test_every_way_of_writing_the_conflicts_reaches_the_exhaustive_optimum(seed, conflicts):
    starts, targets, speeds, obstacles = _random_instance(seed, 5, 1, 2, seed % 2 == 1)
    instance = problem._Instance(np.asarray(starts, float), np.asarray(targets, float),
                               tuple(speeds), 25.0, "max_time", tuple(obstacles))
    brute = reorg.reorganize(starts, targets, speeds, separation=25.0, obstacles=obstacles,
                             method="exhaustive")
    exact = solvers._milp(instance, None, conflicts=conflicts)
    assert exact.status == ("optimal" if brute.feasible else "infeasible")
    if brute.feasible:
        assert exact.time == pytest.approx(brute.time, rel=1e-12)


def test_lazy_conflicts_on_a_crowded_scene_match_writing_them_all():
    # a scene where the separation-free assignment collides, so the lazy rounds run
    starts, targets, _ = reorg.random_instance(1, 16, side=260, spacing=40)
    instance = problem._Instance(np.asarray(starts, float), np.asarray(targets, float),
                               (1.0, 0.75, 0.5), 30.0, "max_time", ())
    relaxed = solvers._assignment(instance)
    lazy = solvers._milp(instance, None, conflicts="lazy")
    eager = solvers._milp(instance, None, conflicts="eager")
    assert lazy.status == eager.status == "optimal"
    assert lazy.time == pytest.approx(eager.time, rel=1e-12)
    # the separation binds: the assignment that ignores it makes two vehicles meet
    n = len(starts)
    assert min(reorg.closest_approach(relaxed.paths[i], relaxed.paths[k])[0]
               for i in range(n) for k in range(i + 1, n)) < 30.0


def test_a_milp_out_of_time_returns_a_collision_free_plan_with_its_gap():
    # N = 50: the separation-free assignment collides, so the lazy loop and the repair run
    starts, targets, _ = reorg.random_instance(0, 50, side=300, spacing=20)
    speeds = (1.0, 0.75, 0.5)
    try:
        plan = reorg.reorganize(starts, targets, speeds, separation=15.0, method="milp",
                                time_limit=0.5)
    except ValueError as error:
        assert "no collision-free plan" in str(error) and "lower bound" in str(error)
        return
    assert plan.status in ("feasible", "optimal") and 0.0 <= plan.gap < 1.0
    # the separation is kept on the motions returned (checked by the library's closest approach
    # of each pair, on the plan's own paths)
    for i in range(len(starts)):
        for k in range(i + 1, len(starts)):
            assert reorg.closest_approach(plan.paths[i], plan.paths[k])[0] >= 15.0 - 1e-9
    relaxed = reorg.reorganize(starts, targets, speeds, method="assignment")
    assert plan.time >= relaxed.time - 1e-9      # no plan beats the bound without separation


# ---------------------------------------------------------------------------------------------
# M > N targets and the three objectives of Section 8.2, against a brute force of the test's own
# ---------------------------------------------------------------------------------------------


def brute_force(starts, targets, speeds, separation, objective):
    """The optimum over every injection of the vehicles into the targets and every speed tuple,
    written here apart from the library's methods: costs from the distances, collisions by the
    scalar closest approach of each pair of straight motions."""
    starts, targets = np.asarray(starts, float), np.asarray(targets, float)
    n, m = len(starts), len(targets)
    distance = np.linalg.norm(targets[None] - starts[:, None], axis=2)
    best = math.inf
    for chosen in itertools.permutations(range(m), n):
        for v in itertools.product(speeds, repeat=n):
            d = [distance[i, chosen[i]] for i in range(n)]
            if objective == "total_distance":
                value = sum(d)
            else:
                times = [d[i] / v[i] for i in range(n)]
                value = max(times) if objective == "max_time" else sum(times)
            if value >= best:
                continue
            if separation is not None:
                motions = [reorg.Motion.straight(starts[i], targets[chosen[i]], v[i])
                           for i in range(n)]
                if any(reorg.closest_approach(motions[i], motions[k])[0] < separation
                       for i in range(n) for k in range(i)):
                    continue
            best = value
    return best


@settings(max_examples=30, deadline=None)
@given(instances, st.integers(1, 3), st.integers(1, 2), st.integers(1, 2),
       st.sampled_from(reorg.OBJECTIVES), st.sampled_from([None, 8.0, 20.0]))
def test_more_targets_than_vehicles_every_objective_dp_and_exact_against_brute_force(
        seed, n, extra, k, objective, separation):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, 60, (n, 2))
    targets = rng.uniform(0, 60, (n + extra, 2))       # M > N: some targets stay free
    speeds = tuple(np.linspace(1.0, 0.5, k))
    common = dict(speeds=speeds, separation=separation, objective=objective)
    best = brute_force(starts, targets, speeds, separation, objective)
    dp = reorg.reorganize(starts, targets, **common)
    exact = reorg.reorganize(starts, targets, method="milp", **common)
    exhaustive = reorg.reorganize(starts, targets, method="exhaustive", **common)
    for result in (exact, exhaustive):
        assert result.feasible == math.isfinite(best)
        if result.feasible:
            assert result.time == pytest.approx(best, rel=1e-9)
    if separation is None:
        # exact without a separation: the DP equals the optimum, and so does the assignment
        assert dp.status == "optimal" and dp.time == pytest.approx(best, rel=1e-12)
        assignment = reorg.reorganize(starts, targets, method="assignment", **common)
        assert assignment.time == pytest.approx(best, rel=1e-12)
    elif not math.isfinite(best):
        assert not dp.feasible                          # nothing to find
    if dp.feasible:
        # never better than the optimum, an injection into the M targets, of the objective asked
        assert dp.time >= best * (1 - 1e-9)
        assert len(set(dp.assignment)) == n and set(dp.assignment) <= set(range(n + extra))
        assert dp.objective == objective
        assert dp.cost(objective) == pytest.approx(dp.time, rel=1e-12)
        if separation is not None:
            for i in range(n):
                for j in range(i):
                    assert reorg.closest_approach(dp.paths[i], dp.paths[j])[0] >= separation


@settings(max_examples=25, deadline=None)
@given(instances, st.integers(2, 4), st.integers(0, 3), st.sampled_from([None, 10.0]))
def test_each_plan_is_best_under_its_own_objective(seed, n, extra, separation):
    # the three plans compared under every criterion: each minimises its own (the exact MILP)
    rng = np.random.default_rng(seed)
    starts, targets = rng.uniform(0, 60, (n, 2)), rng.uniform(0, 60, (n + extra, 2))
    plans = {o: reorg.reorganize(starts, targets, (1.0, 0.5), separation=separation,
                                 objective=o, method="milp") for o in reorg.OBJECTIVES}
    if not plans["max_time"].feasible:
        assert not any(p.feasible for p in plans.values())
        return
    for own, plan in plans.items():
        assert plan.objective == own and plan.cost(own) == pytest.approx(plan.time, rel=1e-12)
        for other in plans.values():
            assert plan.cost(own) <= other.cost(own) * (1 + 1e-9)


def test_more_targets_than_vehicles_leaves_the_far_targets_free():
    starts = [(0.0, 0.0), (0.0, 10.0)]
    targets = [(100.0, 0.0), (3.0, 0.0), (100.0, 10.0), (3.0, 10.0)]
    for objective in reorg.OBJECTIVES:
        for method in ("dp", "exhaustive", "milp"):
            plan = reorg.reorganize(starts, targets, objective=objective, method=method,
                                    separation=2.0)
            assert plan.assignment == (1, 3)
            assert plan.cost("total_distance") == pytest.approx(6.0)


def test_the_objectives_differ_on_one_instance():
    # d(A, 1) = 1, d(B, 2) = 10, d(A, 2) = d(B, 1) = 6: the sums prefer A -> 1, B -> 2
    # (11 against 12), the largest time A -> 2, B -> 1 (6 against 10)
    starts = [(0.0, 0.0), (29 / 14, math.sqrt(36 - (15 / 14) ** 2))]
    targets = [(1.0, 0.0), (-6.0, 0.0)]
    for method in ("dp", "exhaustive", "assignment", "milp"):
        plans = {o: reorg.reorganize(starts, targets, objective=o, method=method)
                 for o in reorg.OBJECTIVES}
        assert plans["total_distance"].assignment == plans["total_time"].assignment == (0, 1)
        assert plans["max_time"].assignment == (1, 0)
        assert plans["total_distance"].time == pytest.approx(11.0)
        assert plans["max_time"].time == pytest.approx(6.0)
        assert plans["max_time"].cost("total_distance") == pytest.approx(12.0)
        assert plans["total_distance"].cost("max_time") == pytest.approx(10.0)


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: reorg.reorganize([(0, 0)], [(1, 1)]).cost("fuel"), "objective"),
    (lambda: reorg.dp_state_estimate(2, 3, 1, True, objective="fuel"), "objective"),
    (lambda: reorg.execute_many([], []), "plans"),
    (lambda: reorg.execute_many(reorg.reorganize([(0, 0)], [(1, 1)]), [[0.0]]), "plans"),
    (lambda: reorg.execute_many([reorg.reorganize([(0, 0)], [(1, 1)])], []), "headings"),
    (lambda: reorg.execute_many([reorg.reorganize([(0, 0)], [(1, 1)])], [[0.0, 1.0]]),
     r"headings\[0\]"),
    (lambda: reorg.execute_many([reorg.reorganize([(0, 0)], [(1, 1)])], [[0.0]], mode="fly"),
     "mode"),
    (lambda: reorg.execute(reorg.reorganize([(0, 0)], [(1, 1)]), [0.0]).keeps(0.0),
     "separation"),
])
def test_objective_and_execution_arguments_are_checked(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


# ---------------------------------------------------------------------------------------------
# Execution by unicycles: many plans at once, RK4 against the exact flow, the certificate
# ---------------------------------------------------------------------------------------------


def _plans(count, seed=3):
    rng = np.random.default_rng(seed)
    plans, headings = [], []
    for _ in range(count):
        n = int(rng.integers(2, 5))
        starts, targets, _ = reorg.random_instance(rng, n, side=8.0, spacing=1.5)
        plans.append(reorg.reorganize(starts, targets, (1.0, 0.5), separation=1.0))
        headings.append(rng.uniform(-np.pi, np.pi, n))
    return plans, headings


@pytest.mark.parametrize("mode", reorg.EXECUTION_MODES)
def test_execute_many_equals_execute_one_plan_at_a_time(mode):
    plans, headings = _plans(6)
    together = reorg.execute_many(plans, headings, mode=mode)
    for plan, h, run in zip(plans, headings, together, strict=True):
        alone = reorg.execute(plan, h, mode=mode)
        assert run.q.shape == alone.q.shape
        np.testing.assert_allclose(run.q, alone.q, rtol=0, atol=1e-12)
        assert run.separation_certificate == pytest.approx(alone.separation_certificate, abs=1e-12)
        assert run.align_time == alone.align_time


def _arc(q, v, w, taus):
    """The unicycle's arc written independently of ``models.unicycle_flow`` (which the
    execution uses): ``v / w (sin - sin)`` for a turn, a straight line for ``w = 0``."""
    theta = q[2] + w * taus
    if abs(w) * taus[-1] < 1e-5:   # v / w (sin - sin) cancels: the chord to O((w t)^2)
        middle = q[2] + w * taus / 2
        return np.column_stack([q[0] + v * taus * np.cos(middle),
                                q[1] + v * taus * np.sin(middle), theta])
    return np.column_stack([q[0] + v / w * (np.sin(theta) - np.sin(q[2])),
                            q[1] - v / w * (np.cos(theta) - np.cos(q[2])), theta])


def _exact_flow(q0, u, dt, samples):
    """The continuous-time unicycles under the held controls, by the closed form (``_arc``)
    chained from the first state: the exact states (K, N, 3), and the positions at
    ``samples + 1`` instants of every step (samples + 1, K - 1, N, 2)."""
    states = np.empty((len(u) + 1, *q0.shape))
    states[0] = q0
    taus = np.linspace(0.0, dt, samples + 1)
    dense = np.empty((samples + 1, len(u), q0.shape[0], 2))
    for k in range(len(u)):
        for i in range(q0.shape[0]):
            arc = _arc(states[k, i], u[k, i, 0], u[k, i, 1], taus)
            dense[:, k, i], states[k + 1, i] = arc[:, :2], arc[-1]
    return states, dense


def _check_against_the_exact_flow(run, dt, samples):
    """The samples are the exact states (to rounding: a small turn's v / w form loses digits),
    and the certificate a lower bound of the exact least distance between the samples;
    returns that distance and the samples' drift from the exact states."""
    exact, dense = _exact_flow(run.q[0], run.u, dt, samples)
    drift = np.linalg.norm(exact[..., :2] - run.q[..., :2], axis=-1).max()
    assert drift <= 1e-9
    np.testing.assert_allclose(exact[..., 2], run.q[..., 2], rtol=0, atol=1e-11)
    i, j = np.triu_indices(run.q.shape[1], 1)
    least = float(np.linalg.norm(dense[:, :, i] - dense[:, :, j], axis=-1).min())
    assert run.separation_certificate <= least + 1e-11           # a lower bound between samples
    assert least <= run.min_separation + 1e-9
    return least, drift


@pytest.mark.parametrize("mode", reorg.EXECUTION_MODES)
def test_the_certificate_bounds_the_distance_between_the_samples(mode):
    plans, headings = _plans(4, seed=11)
    for run in reorg.execute_many(plans, headings, mode=mode, dt=0.05):
        if run.q.shape[1] < 2:
            continue
        least, _ = _check_against_the_exact_flow(run, 0.05, 40)
        assert least - run.separation_certificate < 1e-3         # and a tight one
        verdict = run.keeps(1.0)
        assert verdict == (True if run.separation_certificate >= 1.0 else
                           False if run.min_separation < 1.0
                           else None)


def test_a_coarse_certificate_still_holds_where_turning_bends_the_chords():
    # a tight circle at a large step: the chords cut inside the arcs, and the bound subtracts it
    plan = reorg.reorganize([(0.0, 0.0), (0.0, 2.5)], [(3.0, 0.0), (3.0, 2.5)])
    run = reorg.execute(plan, [np.pi / 2, -np.pi / 2], mode="track", dt=0.2)
    _, drift = _check_against_the_exact_flow(run, 0.2, 200)
    assert drift <= 1e-9
