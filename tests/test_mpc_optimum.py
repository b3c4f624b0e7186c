"""``SampledDataMPC`` against independent optima, and the checks made when an MPC is built.

On a linear model with a quadratic cost and no active bound, the sampled problem (4.2) is a
finite-horizon discrete LQ problem: its optimal first control and optimal cost follow from the
backward Riccati recursion.  The discretisation is written here from the RK4 formulas (not the
library's integrator), so the MPC's NLP transcription, solver and interval are all checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from thesislib import models, mpc, ocp

A = np.array([[0.0, 1.0], [0.0, 0.0]])   # the double integrator q' = (q2, u)
B = np.array([[0.0], [1.0]])
Q = np.diag([1.0, 0.5])
R = np.array([[0.1]])
P = np.diag([2.0, 1.0])


def rk4_lq(h: float, substeps: int):
    """``(Ad, Bd, M)``: ``substeps`` classical RK4 steps of ``[x; z]' = [A x + B u; x'Qx +
    u'Ru]`` over ``h`` with ``u`` held give ``x+ = Ad x + Bd u`` and ``z+ = [x; u]' M [x; u]``.
    Written from the RK4 formulas; ``M`` read off by polarisation."""
    n, m = B.shape

    def step(x, u):
        def rhs(state):
            q = state[:n]
            return np.r_[A @ q + B @ u, q @ Q @ q + u @ R @ u]

        state = np.r_[x, 0.0]
        dt = h / substeps
        for _ in range(substeps):
            k1 = rhs(state)
            k2 = rhs(state + dt / 2 * k1)
            k3 = rhs(state + dt / 2 * k2)
            k4 = rhs(state + dt * k3)
            state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return state[:n], state[n]

    basis = np.eye(n + m)
    Ad = np.column_stack([step(e[:n], e[n:])[0] for e in basis[:n]])
    Bd = np.column_stack([step(e[:n], e[n:])[0] for e in basis[n:]])

    def z(v):
        return step(v[:n], v[n:])[1]

    M = np.array([[(z(a + b) - z(a - b)) / 4 for b in basis] for a in basis])
    return Ad, Bd, M


def riccati(Ad, Bd, M, P_N, steps: int):
    """The finite-horizon LQ problem by the backward Riccati recursion: the gains ``K_k``
    (``u_k = -K_k x_k``) and the cost matrix ``P_0`` (optimal cost ``x0' P_0 x0``)."""
    n = Ad.shape[0]
    Mxx, Mxu, Muu = M[:n, :n], M[:n, n:], M[n:, n:]
    P_k, gains = P_N, []
    for _ in range(steps):
        K = np.linalg.solve(Muu + Bd.T @ P_k @ Bd, Mxu.T + Bd.T @ P_k @ Ad)
        P_k = Mxx + Ad.T @ P_k @ Ad - (Mxu + Ad.T @ P_k @ Bd) @ K
        P_k = (P_k + P_k.T) / 2
        gains.append(K)
    return gains[::-1], P_k


def test_the_rk4_lq_discretisation_is_exact_for_its_quadratic():
    # the polarisation reads a quadratic exactly: z(x, u) is recovered at a random point
    Ad, Bd, M = rk4_lq(0.1, 2)
    x, u = np.array([0.3, -1.2]), np.array([0.7])
    v = np.r_[x, u]
    interval = models.cost_interval(models.double_integrator, lambda q, u, ops: (
        q[0] ** 2 + 0.5 * q[1] ** 2 + 0.1 * u[0] ** 2), 0.1, 2)
    q_next, cost = interval(x, u)
    np.testing.assert_allclose(np.asarray(q_next).ravel(), Ad @ x + Bd @ u, rtol=0, atol=1e-15)
    assert float(cost) == pytest.approx(v @ M @ v, rel=1e-13)


@pytest.mark.parametrize(("delta", "Tp", "substeps"), [(0.1, 1.0, 2), (0.25, 2.0, 3)])
def test_the_first_control_is_the_finite_horizon_lqr(delta, Tp, substeps):
    controller = mpc.SampledDataMPC(
        models.double_integrator, mpc.quadratic_cost(Q, R, model=models.double_integrator),
        delta=delta, Tp=Tp, terminal_cost=mpc.quadratic_terminal_cost(P), substeps=substeps,
        solver="ipopt", tolerance=1e-12, jit=False)
    steps = round(Tp / delta)
    gains, P_0 = riccati(*rk4_lq(delta, substeps), P, steps)
    for q0 in ([1.0, -0.5], [-2.0, 3.0]):
        x0 = np.array(q0)
        plan = controller.solve(0.0, x0)
        assert plan.success
        # (measured: 2e-15 apart; the NLP of a convex LQ problem is solved exactly)
        np.testing.assert_allclose(plan.u[0], -gains[0] @ x0, rtol=1e-10, atol=1e-11)
        assert plan.cost == pytest.approx(x0 @ P_0 @ x0, rel=1e-11)
        # and the whole plan: u_k = -K_k x_k along the predicted states
        for k in range(steps):
            np.testing.assert_allclose(plan.u[k], -gains[k] @ plan.q[k], rtol=1e-9, atol=1e-10)


def test_a_wrong_horizon_in_the_reference_breaks_the_agreement():
    # the check can fail: the LQR of a horizon one step shorter gives another first control
    controller = mpc.SampledDataMPC(
        models.double_integrator, mpc.quadratic_cost(Q, R), delta=0.1, Tp=1.0,
        terminal_cost=mpc.quadratic_terminal_cost(P), solver="ipopt", tolerance=1e-12,
        jit=False)
    x0 = np.array([1.0, -0.5])
    gains, _ = riccati(*rk4_lq(0.1, 2), P, 9)
    assert abs(controller.solve(0.0, x0).u[0, 0] - float((-gains[0] @ x0)[0])) > 1e-4


def test_direct_method_with_the_callers_cost_is_the_discrete_lqr():
    # the direct method on the double integrator with its own L and W (not the thesis' pose
    # cost): single-step RK4 on the grid, the same LQ problem
    def L(q, u, ops):
        return q[0] ** 2 + 0.5 * q[1] ** 2 + 0.1 * u[0] ** 2

    def W(q, ops):
        return 2.0 * q[0] ** 2 + q[1] ** 2

    method = ocp.DirectMethod("piecewise_constant", T=2.0, N=20, integrator="rk4",
                              model=models.double_integrator, running_cost=L, terminal_cost=W,
                              u_min=(-np.inf,), u_max=(np.inf,))
    x0 = np.array([1.0, -0.5])
    result = method.solve(x0)
    gains, P_0 = riccati(*rk4_lq(0.1, 1), P, 20)
    assert result.success
    assert result.cost == pytest.approx(x0 @ P_0 @ x0, rel=1e-8)
    np.testing.assert_allclose(result.u[0], -gains[0] @ x0, rtol=1e-6, atol=1e-8)


# -- a wrong signature is refused when the MPC is built, naming the ops convention ----------
def _build(**parts):
    options = {"delta": 0.1, "Tp": 0.5, "jit": False, **parts}
    running = options.pop("running_cost", mpc.quadratic_cost(np.eye(2), np.eye(1)))
    return mpc.SampledDataMPC(models.double_integrator, running, **options)


@pytest.mark.parametrize(("parts", "name"), [
    ({"running_cost": lambda q, u: q[0] ** 2}, "running_cost"),
    ({"terminal_cost": lambda q: q[0] ** 2}, "terminal_cost"),
    ({"state_constraint": lambda q: q[0] - 1}, "state_constraint"),
    ({"timed_constraint": lambda q, t, p: q[0] - t, "n_parameters": 0}, "timed_constraint"),
    ({"Tc": 0.2, "tail": lambda q: [-q[0]]}, "tail"),
])
def test_a_part_without_ops_is_a_type_error_at_build_naming_the_convention(parts, name):
    with pytest.raises(TypeError, match=rf"{name} must be callable as {name}\(.*ops.*ops "
                                        "convention"):
        _build(**parts)


def test_the_same_parts_with_ops_build():
    controller = _build(terminal_cost=lambda q, ops: q[0] ** 2,
                        state_constraint=lambda q, ops: q[0] - 10,
                        Tc=0.2, tail=lambda q, ops: [-q[0]])
    assert controller.solve(0.0, [1.0, 0.0]).success


def test_run_mpc_refuses_an_optimizer_whose_running_cost_lacks_ops():
    class Wrapped:
        def __init__(self):
            self.inner = _build()
            self.delta, self.model = self.inner.delta, self.inner.model
            self.fallback_law, self.solve = self.inner.fallback_law, self.inner.solve

        def running_cost(self, q, u):
            return q[0] ** 2

    with pytest.raises(TypeError, match="ops convention"):
        mpc.run_mpc(Wrapped(), [1.0, 0.0], 0.5)


@pytest.mark.parametrize(("costs", "error", "match"), [
    ({"running_cost": lambda q, u: q[0] ** 2, "terminal_cost": lambda q, ops: q[0] ** 2},
     TypeError, "running_cost.*ops convention"),
    ({"running_cost": lambda q, u, ops: q[0] ** 2, "terminal_cost": lambda q: q[0] ** 2},
     TypeError, "terminal_cost.*ops convention"),
    ({"running_cost": lambda q, u, ops: q[3] ** 2, "terminal_cost": lambda q, ops: q[0] ** 2},
     ValueError, "does not fit the model"),
    ({}, ValueError, "stated for the unicycle's pose"),
    ({"running_cost": lambda q, u, ops: q[0] ** 2}, ValueError, "stated for the unicycle's pose"),
])
def test_direct_method_refuses_costs_that_do_not_fit(costs, error, match):
    with pytest.raises(error, match=match):
        ocp.DirectMethod(model=models.double_integrator, N=10, u_min=(-1,), u_max=(1,), **costs)


# -- angles from the model ---------------------------------------------------------------------
def test_costs_and_terminal_sets_read_the_angles_from_the_model():
    car = models.car_like()
    Qc, Rc = np.diag([1.0, 1.0, 0.5, 0.1]), np.diag([0.1, 0.1])
    by_model = mpc.quadratic_cost(Qc, Rc, model=car)
    by_hand = mpc.quadratic_cost(Qc, Rc, angles=(2,))
    plain = mpc.quadratic_cost(Qc, Rc)
    q, u = np.array([0.1, -0.2, 0.3 + 2 * np.pi, 0.05]), np.array([0.2, 0.0])
    assert by_model(q, u, np) == pytest.approx(by_hand(q, u, np), rel=1e-14)
    assert by_model(q, u, np) < plain(q, u, np) - 1.0          # the turn costs nothing
    W = mpc.quadratic_terminal_cost(Qc, model=car)
    assert W(q, np) == pytest.approx(mpc.quadratic_terminal_cost(Qc, angles=(2,))(q, np))
    S = mpc.BoxTerminalSet(np.zeros(4), (0.1, 0.1, 0.1, np.inf), model=car)
    assert S.angles == (2,) and S.contains([0.0, 0.0, 2 * np.pi, 3.0])
    assert not mpc.BoxTerminalSet(np.zeros(4), (0.1, 0.1, 0.1, np.inf)).contains(
        [0.0, 0.0, 2 * np.pi, 3.0])


@pytest.mark.parametrize(("build", "match"), [
    (lambda car: mpc.quadratic_cost(np.eye(3), np.eye(2), model=car), "4 rows"),
    (lambda car: mpc.quadratic_cost(np.eye(4), np.eye(3), model=car), "R must be 2 x 2"),
    (lambda car: mpc.quadratic_cost(np.eye(4), np.eye(2), angles=(3,), model=car),
     "contradicts the model"),
    (lambda car: mpc.quadratic_terminal_cost(np.eye(3), model=car), "4 rows"),
    (lambda car: mpc.BoxTerminalSet((0.0,) * 3, (1.0,) * 3, model=car), "4 rows"),
    (lambda car: mpc.quadratic_cost(np.eye(4), np.eye(2), model="car"), "KinematicModel"),
])
def test_a_cost_that_contradicts_its_model_is_refused(build, match):
    with pytest.raises(ValueError, match=match):
        build(models.car_like())
