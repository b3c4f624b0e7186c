"""The reorganisation DP of Chapter 8 (without obstacles so far)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import reorg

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


@settings(max_examples=60, deadline=None)
def dense_closest(first, second, intervals):
    """``(horizon, sampled minimum distance)`` over ``intervals`` equal steps up to one second
    after the later arrival."""
    horizon = max(first.duration, second.duration) + 1.0
    t = np.linspace(0, horizon, intervals + 1)
    return horizon, np.min(np.linalg.norm(first.position(t) - second.position(t), axis=1))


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
    block = reorg.Obstacle(40.0, 60.0, 40.0, 55.0)
    pieces, geo = reorg.obstacle_path((20.0, 30.0), (80.0, 70.0), block)
    motion = reorg.Motion(pieces, 2.0)
    samples = motion.position(np.linspace(0, motion.duration, 5000))
    assert not block.contains(samples).any()
    np.testing.assert_allclose(motion.end, (80.0, 70.0), atol=1e-9)
    assert pieces[1].length == pytest.approx(2 * geo["r"] * geo["beta"])
    for point in (geo["A1"], geo["Q"], np.array([80.0, 70.0])):
        assert np.linalg.norm(point - geo["C"]) == pytest.approx(geo["r"])
    straight, info = reorg.obstacle_path((0.0, 0.0), (10.0, 0.0), block)
    assert info["straight"] and len(straight) == 1


@settings(max_examples=25, deadline=None)
@given(points, points, st.floats(0.5, 2.0))
def test_closest_approach_with_arcs_agrees_with_dense_sampling(a, b, speed):
    block = reorg.Obstacle(40.0, 60.0, 40.0, 55.0)
    pieces, _ = reorg.obstacle_path((20.0, 30.0), (80.0, 70.0), block)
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
    block = reorg.Obstacle(40.0, 60.0, 40.0, 55.0)
    result = reorg.reorganize([(20.0, 30.0), (20.0, 80.0)], [(80.0, 70.0), (90.0, 20.0)],
                              obstacles=[block])
    for motion in result.paths:
        samples = motion.position(np.linspace(0, motion.duration, 2000))
        assert not block.contains(samples).any()
