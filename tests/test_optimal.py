"""Example 4: minimum-time and minimum-energy control of the double integrator."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thesislib import models, optimal


def test_rest_to_rest_switches_halfway():
    s = optimal.min_time_double_integrator(0.0, 0.0, 4.0, 1.0)
    assert s.t_switch == pytest.approx(2.0) and s.T == pytest.approx(4.0)
    assert s.u_first == 1.0


@settings(max_examples=25, deadline=None)
@given(st.floats(-3, 3), st.floats(-2, 2), st.floats(-3, 3), st.floats(0.5, 2))
def test_bang_bang_reaches_the_target_at_rest(q0, v0, qf, u_max):
    s = optimal.min_time_double_integrator(q0, v0, qf, u_max)
    np.testing.assert_allclose(s.state([s.T])[0], [qf, 0.0], atol=1e-9)
    if s.T == 0:
        return
    # simulating the closed-form control with the model gives the same end state
    steps = 1000
    t = np.linspace(0, s.T, steps + 1)
    u = s.control((t[:-1] + t[1:]) / 2)[:, None]
    q = models.simulate(models.double_integrator, [q0, v0], u, s.T / steps, substeps=1).q
    np.testing.assert_allclose(q[-1], [qf, 0.0], atol=2e-2 * max(1.0, s.T))


def test_switching_time_of_the_direct_method_matches_the_closed_form():
    s = optimal.min_time_double_integrator(0.0, 0.5, 2.0, 1.0)
    d = optimal.double_integrator_direct("min_time", 0.0, 0.5, 2.0, 1.0, N=200)
    assert d.success
    switch = d.t[np.flatnonzero(np.diff(np.sign(d.u)))[0] + 1]
    assert abs(switch - s.t_switch) <= 2 * d.T / 200
    assert d.T == pytest.approx(s.T, rel=5e-3)


def test_min_energy_closed_form_and_direct_method():
    e = optimal.min_energy_double_integrator(1.0, -0.5, -1.0, 4.0)
    np.testing.assert_allclose(e.state([4.0])[0], [-1.0, 0.0], atol=1e-12)
    d = optimal.double_integrator_direct("min_energy", 1.0, -0.5, -1.0, 10.0, T=4.0, N=200)
    assert d.success and d.objective == pytest.approx(e.energy, rel=1e-3)


def test_bad_input():
    with pytest.raises(ValueError, match="u_max"):
        optimal.min_time_double_integrator(0, 0, 1, 0.0)
    with pytest.raises(ValueError, match="T"):
        optimal.min_energy_double_integrator(0, 0, 1, -1.0)
    with pytest.raises(ValueError, match="kind"):
        optimal.double_integrator_direct("fast", 0, 0, 1)
    with pytest.raises(ValueError, match="q0"):
        optimal.min_time_double_integrator(np.nan, 0, 1)


# ---------------------------------------------------------------------------------------------
# The indirect method and the minimum-time function
# ---------------------------------------------------------------------------------------------

starts = st.tuples(st.floats(-3, 3), st.floats(-2, 2)).filter(lambda s: abs(s[0]) + abs(s[1]) > 0.1)


@settings(max_examples=25, deadline=None)
@given(starts, st.sampled_from(["shooting", "bvp"]))
def test_indirect_min_time_equals_the_closed_form(start, method):
    q0, v0 = start
    closed = optimal.min_time_double_integrator(q0, v0, 0.0)
    found = optimal.indirect_double_integrator("min_time", q0, v0, 0.0, method=method)
    assert found.success
    assert found.T == pytest.approx(closed.T, rel=1e-8, abs=1e-9)
    # the control is u_max sign(p2), and p2 changes sign at most once, at the switch
    signs = np.sign(found.switching[np.abs(found.switching) > 1e-9])
    assert np.count_nonzero(np.diff(signs)) <= 1
    away = np.abs(found.t - closed.t_switch) > found.T / (len(found.t) - 1)
    assert np.array_equal(found.u[away], closed.control(found.t[away]))


@settings(max_examples=20, deadline=None)
@given(starts, st.floats(1.0, 6.0), st.sampled_from(["shooting", "bvp"]))
def test_indirect_min_energy_equals_the_closed_form(start, T, method):
    q0, v0 = start
    closed = optimal.min_energy_double_integrator(q0, v0, 0.0, T)
    found = optimal.indirect_double_integrator("min_energy", q0, v0, 0.0, T=T, method=method)
    assert found.success
    assert np.allclose(found.u, closed.control(found.t), atol=1e-7)
    assert np.allclose(found.x, closed.state(found.t), atol=1e-7)


@settings(max_examples=50, deadline=None)
@given(starts)
def test_min_time_value_is_the_closed_form_time_and_solves_hjb(start):
    q, v = start
    assert optimal.min_time_value(q, v) == pytest.approx(
        optimal.min_time_double_integrator(q, v, 0.0).T, rel=1e-12)
    curve = q + v * abs(v) / 2
    if abs(curve) > 1e-2:           # away from the switching curve the value is smooth
        h = 1e-6
        dq = (optimal.min_time_value(q + h, v) - optimal.min_time_value(q - h, v)) / (2 * h)
        dv = (optimal.min_time_value(q, v + h) - optimal.min_time_value(q, v - h)) / (2 * h)
        assert dq * v - abs(dv) + 1 == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("arguments, message", [
    (dict(kind="min_fuel", q0=0, v0=0, qf=1), "kind"),
    (dict(kind="min_time", q0=0, v0=0, qf=1, method="collocation"), "method"),
    (dict(kind="min_energy", q0=0, v0=0, qf=1), "T must be given"),
    (dict(kind="min_time", q0=0, v0=0, qf=1, T=2.0), "do not give it"),
    (dict(kind="min_time", q0=1, v0=0, qf=1), "already at rest"),
    (dict(kind="min_time", q0=0, v0=0, qf=1, u_max=0.0), "u_max"),
])
def test_indirect_method_refuses_bad_input(arguments, message):
    with pytest.raises(ValueError, match=message):
        optimal.indirect_double_integrator(**arguments)
