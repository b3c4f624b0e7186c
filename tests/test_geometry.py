"""Angle wrapping, rotations and closest points."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from thesislib import geometry


def test_wrap_at_plus_and_minus_pi():
    assert geometry.wrap_angle(np.pi) == pytest.approx(np.pi)
    assert geometry.wrap_angle(-np.pi) == pytest.approx(np.pi)
    assert geometry.wrap_angle(3 * np.pi) == pytest.approx(np.pi)
    assert geometry.wrap_angle(-np.pi + 1e-9) == pytest.approx(-np.pi + 1e-9)
    np.testing.assert_allclose(geometry.wrap_angle([0.0, 2 * np.pi, -0.5]), [0.0, 0.0, -0.5],
                               atol=1e-12)


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_lands_in_the_half_open_interval_and_is_congruent(angle):
    wrapped = geometry.wrap_angle(angle)
    assert -np.pi < wrapped <= np.pi
    turns = (angle - wrapped) / (2 * np.pi)
    assert abs(turns - round(turns)) < 1e-9


def test_rotation_and_heading():
    R = geometry.rotation_matrix(0.3)
    np.testing.assert_allclose(R @ R.T, np.eye(2), atol=1e-15)
    np.testing.assert_allclose(geometry.rotate([1.0, 0.0], np.pi / 2), [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(geometry.rotate([2.0, 1.0], np.pi, centre=(1.0, 1.0)), [0.0, 1.0],
                               atol=1e-15)
    assert geometry.heading_to([0, 0], [-1, 0]) == pytest.approx(np.pi)


def _sine(tau):
    tau = np.asarray(tau, dtype=float)
    return np.vstack([tau, np.sin(tau)])


@given(st.floats(-2, 8), st.floats(-2, 2))
def test_closest_point_is_the_brute_force_minimum(px, py):
    found = geometry.closest_point(_sine, [px, py], (0.0, 6.0))
    dense = _sine(np.linspace(0, 6, 200001))
    brute = np.min(np.hypot(dense[0] - px, dense[1] - py))
    assert found.distance <= brute + 1e-9
    assert found.distance == pytest.approx(np.hypot(*(found.point - [px, py])))


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: geometry.wrap_angle(np.inf), "angle"),
        (lambda: geometry.heading_to([0, 0, 0], [1, 1]), "origin"),
        (lambda: geometry.closest_point("path", [0, 0], (0, 1)), "path"),
        (lambda: geometry.closest_point(_sine, [0, 0], (1, 0)), "tau_bounds"),
        (lambda: geometry.closest_point(lambda t: np.vstack([t, t, t]), [0, 0], (0, 1)), "path"),
        (lambda: geometry.rotate(np.ones((2, 3)), 0.1), "points"),
    ],
)
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_wrap_angle_of_one_float_is_the_array_result_bitwise():
    # one float takes a path without NumPy; it must round exactly as the array path does
    rng = np.random.default_rng(3)
    angles = np.concatenate([rng.uniform(-50.0, 50.0, 20_000),
                             [np.pi, -np.pi, 3 * np.pi, np.nextafter(np.pi, 4.0),
                              -np.nextafter(np.pi, 4.0), 0.0, -0.0, 1e300, -1e300, 5e-324]])
    one_by_one = np.array([geometry.wrap_angle(float(a)) for a in angles])
    np.testing.assert_array_equal(one_by_one, geometry.wrap_angle(angles))
    assert all(type(geometry.wrap_angle(float(a))) is float for a in angles[:5])
    with pytest.raises(ValueError, match="angle"):
        geometry.wrap_angle(float("nan"))
