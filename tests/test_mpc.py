"""The sampled-data MPC loop (4.2) and its optimisers."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from thesislib import feedback, models, mpc, ocp, unicycle_mpc


def test_horizon_steps_checks_multiples():
    assert mpc.horizon_steps(0.1, 0.3, 3.2) == (3, 32)
    with pytest.raises(ValueError, match="Tc"):
        mpc.horizon_steps(0.1, 0.4, 0.3)
    with pytest.raises(ValueError, match="Tp"):
        mpc.horizon_steps(0.1, 0.2, math.pi)
    with pytest.raises(ValueError, match="delta"):
        mpc.horizon_steps(0.0, 0.2, 1.0)


@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-4, 4))
def test_terminal_set_constraint_and_membership_agree(x, y, theta):
    S = unicycle_mpc.HeadingTerminalSet(tolerance=0.2)
    import casadi as ca

    q = ca.SX.sym("q", 3)
    c = float(ca.Function("c", [q], [S.constraint(q)])([x, y, theta]))
    if abs(c) > 1e-6:  # away from the boundary the two descriptions agree
        assert (c <= 0) == S.contains([x, y, theta])


def test_terminal_set_examples():
    S = unicycle_mpc.HeadingTerminalSet(tolerance=0.1)
    assert S.contains([1.0, 0.0, math.pi])            # facing the origin
    assert not S.contains([1.0, 0.0, 0.0])            # facing away
    assert S.contains([0.01, 0.02, 0.05])             # in Sigma
    assert S.contains([0.0, 0.0, 2.0])                # at the origin


def test_mpc_enters_sigma_and_meets_the_terminal_constraint_at_every_solve():
    optimiser = unicycle_mpc.stabilizer()
    run = mpc.run_mpc(optimiser, [0.0, 1.0, math.pi / 2], 10.0)
    assert not run.fallback.any()
    assert run.first_entry(feedback.TargetSet()) < 10.0
    assert feedback.TargetSet().contains(run.q[-1])
    S = optimiser.terminal_set
    assert all(S.violation(p[-1]) < 1e-6 for p in run.predictions)
    assert np.all(np.abs(run.u) <= 1 + 1e-8)


def test_loop_falls_back_to_k_aux_when_the_solver_fails_and_says_so():
    failing = mpc.SampledDataMPC(models.unicycle, ocp.running_cost, delta=0.1, Tp=1.0,
                                 terminal_set=unicycle_mpc.HeadingTerminalSet(),
                                 tail=feedback.k_aux_law(),
                                 u_min=(-1, -1), u_max=(1, 1), max_iter=1, backup_solver=None)
    q0 = [0.0, 1.0, math.pi / 2]
    run = mpc.run_mpc(failing, q0, 0.5)
    assert run.fallback.all()
    assert all(status != "Solve_Succeeded" for status in run.statuses)
    assert np.all(np.isnan(run.predicted_costs))
    for q, u in zip(run.q[:-1], run.u, strict=True):
        np.testing.assert_allclose(u, feedback.k_aux(q))


def test_loop_applies_the_rest_of_the_last_plan_after_a_failure():
    class FailsAfterFirst:
        delta = 0.1
        model = models.unicycle

        def __init__(self):
            self.inner = mpc.SampledDataMPC(models.unicycle, ocp.running_cost, delta=0.1, Tc=0.3, Tp=1.0,
                                            tail=feedback.k_aux_law(), u_min=(-1, -1), u_max=(1, 1))
            self.calls = 0
            self.fallback_law = self.inner.fallback_law
            self.running_cost = self.inner.running_cost

        def solve(self, t, q, previous=None):
            self.calls += 1
            plan = self.inner.solve(t, q, previous)
            if self.calls == 1:
                return plan
            return mpc.Plan(u=plan.u, control_horizon=plan.control_horizon, q=plan.q, cost=plan.cost,
                            status="forced failure", success=False, iterations=0, solve_time=0.0)

    optimiser = FailsAfterFirst()
    run = mpc.run_mpc(optimiser, [0.5, 0.5, 0.0], 0.4)
    first_plan = optimiser.inner.solve(0.0, np.array([0.5, 0.5, 0.0]))
    np.testing.assert_allclose(run.u, first_plan.u[:4], atol=1e-6)
    np.testing.assert_array_equal(run.fallback, [False, True, True, True])


def test_bang_bang_mpc_runs_and_uses_only_extreme_controls():
    optimiser = unicycle_mpc.BangBangMPC(delta=0.1, Tc=0.1, Tp=3.2, tail="bang_bang", max_evaluations=60)
    run = mpc.run_mpc(optimiser, [0.5, 0.5, 0.0], 2.0)
    law = optimiser.feedback
    for u in run.u:
        assert u[0] in (law.u_min[0], law.u_max[0]) and u[1] in (law.u_min[1], law.u_max[1]) \
            or np.all(u == 0)


def sampled_unicycle(**options):
    return mpc.SampledDataMPC(models.unicycle, ocp.running_cost, **{"delta": 0.1, "Tp": 1.0, **options})


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: sampled_unicycle(delta=-0.1), "delta"),
    (lambda: sampled_unicycle(delta=0.1, Tc=0.5, Tp=0.3), "Tc"),
    (lambda: sampled_unicycle(delta=0.3, Tp=1.0), "Tp"),
    (lambda: sampled_unicycle(u_min=(1.0, 0.0), u_max=(0.0, 1.0)), "u_min"),
    (lambda: sampled_unicycle(Tc=0.5), "tail"),
    (lambda: sampled_unicycle(terminal_set="S"), "terminal_set"),
    (lambda: mpc.SampledDataMPC("unicycle", ocp.running_cost, delta=0.1, Tp=1.0), "model"),
    (lambda: unicycle_mpc.BangBangMPC(tail="pid"), "tail"),
    (lambda: mpc.run_mpc(unicycle_mpc.BangBangMPC(), [0.0, 1.0], 1.0), "q0"),
    (lambda: mpc.run_mpc(unicycle_mpc.BangBangMPC(), [0.0, 1.0, np.nan], 1.0), "q0"),
    (lambda: mpc.run_mpc(unicycle_mpc.BangBangMPC(), [0.0, 1.0, 0.0], 0.25), "t_final"),
])
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_headings_are_wrapped_so_a_turned_start_still_parks():
    # 0.3 + 20 pi is the heading 0.3: it used to make 61 of 100 solves fall back
    run = unicycle_mpc.stabilize((0.5, 1, 0.3 + 20 * np.pi), t_final=10.0)
    assert not run.fallback.any() and feedback.TargetSet().contains(run.q[-1])
    assert np.all(np.abs(run.q[:, 2]) <= np.pi)


def test_a_disturbance_returning_nan_is_an_error_not_a_nan_run():
    with pytest.raises(ValueError, match="disturbance"):
        mpc.run_mpc(unicycle_mpc.stabilizer(), (0, 1, 0), 1.0,
                    disturbance=lambda i, q, u: np.full(3, np.nan) if i == 9 else np.zeros(3))


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=1.0, delta=0.2,
                                    optimizer=unicycle_mpc.stabilizer()), "delta"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=1.0, Tp=2.0,
                                    optimizer=unicycle_mpc.stabilizer()), "Tp"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=1.0, u_bound=0.5,
                                    optimizer=unicycle_mpc.stabilizer()), "u_bound"),
    (lambda: unicycle_mpc.stabilize((0, 1j, 0), t_final=1.0), "q0"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=None), "t_final"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=np.inf), "t_final"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final="1"), "t_final"),
    (lambda: unicycle_mpc.stabilize((0, 1, 0), t_final=1.0, plant_substeps=0), "plant_substeps"),
    (lambda: mpc.run_mpc("optimizer", (0, 1, 0), 1.0), "optimizer"),
    (lambda: mpc.run_mpc(unicycle_mpc.stabilizer(), (0, 1, 0), 1.0, stop=1), "stop"),
    (lambda: mpc.run_mpc(unicycle_mpc.stabilizer(), (0, 1, 0), 1.0, progress="yes"), "progress"),
    (lambda: sampled_unicycle(substeps=2.5), "substeps"),
    (lambda: sampled_unicycle(u_min=(np.nan, -1)), "u_min"),
])
def test_safety_review_reproducers(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_generic_mpc_parks_the_double_integrator_with_quadratic_pieces():
    L = mpc.quadratic_cost(np.eye(2), 0.1 * np.eye(1))
    W = mpc.quadratic_terminal_cost(np.eye(2))
    controller = mpc.SampledDataMPC(models.double_integrator, L, delta=0.1, Tp=2.0, terminal_cost=W,
                                    terminal_set=mpc.BoxTerminalSet((0, 0), (0.5, 0.5)),
                                    u_min=(-1.0,), u_max=(1.0,))
    run = mpc.run_mpc(controller, [1.0, 0.0], 6.0)
    assert not run.fallback.any() and np.linalg.norm(run.q[-1]) < 0.02
    assert np.all(np.abs(run.u) <= 1.0 + 1e-8)
    assert all(controller.terminal_set.violation(p[-1]) < 1e-6 for p in run.predictions)


def test_a_state_constraint_holds_on_the_predictions_and_is_measured_on_the_plant():
    # Velocity at most 0.3 towards the origin: the unconstrained run is faster than that.
    def constraint(q, ops):
        return [-q[1] - 0.3]

    L = mpc.quadratic_cost(np.eye(2), 0.1 * np.eye(1))
    free = mpc.SampledDataMPC(models.double_integrator, L, delta=0.1, Tp=2.0,
                              u_min=(-1.0,), u_max=(1.0,))
    bounded = mpc.SampledDataMPC(models.double_integrator, L, delta=0.1, Tp=2.0,
                                 u_min=(-1.0,), u_max=(1.0,), state_constraint=constraint)
    fast = mpc.run_mpc(free, [1.0, 0.0], 4.0)
    slow = mpc.run_mpc(bounded, [1.0, 0.0], 4.0)
    assert max(bounded.constraint_violation(q) for q in fast.q) > 0.1
    assert not slow.fallback.any()
    assert all(np.min(p[1:, 1]) >= -0.3 - 1e-6 for p in slow.predictions)
    assert max(bounded.constraint_violation(q) for q in slow.fine_q) < 1e-4
    assert free.constraint_violation([0.0, -5.0]) == 0.0


def test_quadratic_cost_matches_its_formula_in_numpy_and_casadi():
    import casadi as ca

    Q, R = np.diag([1.0, 2.0, 3.0]), np.array([[1.0, 0.5], [0.5, 2.0]])
    L = mpc.quadratic_cost(Q, R, q_ref=(0.0, 0.0, 0.1), angles=(2,))
    q, u = np.array([0.3, -0.2, 0.1 + 2 * np.pi]), np.array([0.5, -1.0])
    d = q - [0.0, 0.0, 0.1]
    d[2] = 0.0                                    # 2 pi away: wrapped
    assert L(q, u, np) == pytest.approx(d @ Q @ d + u @ R @ u)
    qs, us = ca.SX.sym("q", 3), ca.SX.sym("u", 2)
    f = ca.Function("L", [qs, us], [L(qs, us, ca)])
    assert float(f(q, u)) == pytest.approx(L(q, u, np))
    with pytest.raises(ValueError, match="symmetric"):
        mpc.quadratic_cost([[1.0, 1.0], [0.0, 1.0]], np.eye(1))


def test_box_terminal_set_membership_and_constraint_agree():
    import casadi as ca

    S = mpc.BoxTerminalSet((0.0, 0.0, 0.0), (0.1, 0.2, np.inf), angles=(2,))
    qs = ca.SX.sym("q", 3)
    c = ca.Function("c", [qs], [S.constraint(qs)])
    rng = np.random.default_rng(1)
    for q in rng.uniform(-0.3, 0.3, (50, 3)):
        assert S.contains(q) == bool(np.all(np.asarray(c(q)) <= 0))
    with pytest.raises(ValueError, match="half_widths"):
        mpc.BoxTerminalSet((0.0,), (0.0,))


def test_an_optimizer_missing_a_protocol_member_is_refused():
    class Incomplete:
        delta = 0.1
        model = models.unicycle

        def solve(self, t, q, previous=None):
            raise AssertionError("never called")

    with pytest.raises(ValueError, match="fallback_law"):
        mpc.run_mpc(Incomplete(), (0, 1, 0), 1.0)
    assert isinstance(unicycle_mpc.stabilizer(), mpc.Optimizer)


def test_recorder_refuses_a_record_with_other_fields():
    record = mpc.Recorder("t", "u")
    record.add(t=0.0, u=1.0)
    with pytest.raises(ValueError, match="fields"):
        record.add(t=0.1)
    with pytest.raises(ValueError, match="unknown field"):
        record.array("q")
    assert len(record) == 1
