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
