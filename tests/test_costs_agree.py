"""Every cost the library builds gives one value with NumPy and with CasADi (issue 27).

A cost is written once in the ``ops`` convention and evaluated twice: with NumPy by the plant,
the checks and the closed-loop bookkeeping, with CasADi inside the optimisers (and by
:func:`~thesislib.mpc.run_mpc`, which integrates the closed-loop cost in CasADi).  A cost whose
two paths differ makes ``run_mpc`` report a cost that is not the one optimised: the formation's
trajectory layer once moved the pose into the goal's frame on the NumPy path only (10.28
against 0.28 at one pose).  Each cost below is evaluated at seeded random points both ways, the
CasADi value through a compiled ``casadi.Function`` of symbols, and the two must agree to
1e-12 (relative).  A last test walks the library for every public function or method that takes
``ops`` and has ``cost`` in its name, so that a cost added later without a check here fails.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import casadi as ca
import numpy as np
import pytest

import thesislib
from thesislib import formation as fm
from thesislib import mpc, ocp
from thesislib import unicycle_mpc as designs
from thesislib.models import cost_interval

RTOL = 1e-12
POINTS = 50


def _poses(rng, k: int = POINTS, n: int = 3, spread: float = 4.0) -> np.ndarray:
    """Random states; headings (index 2) over several turns, so that wraps are exercised."""
    q = rng.uniform(-spread, spread, size=(k, n))
    q[:, 2] = rng.uniform(-3 * np.pi, 3 * np.pi, size=k)
    return q


def _agree_running(cost, n: int, m: int, rng, **kwargs) -> int:
    """``cost(q, u, ops)`` with NumPy against a CasADi Function of symbols, at random points."""
    qs, us = ca.SX.sym("q", n), ca.SX.sym("u", m)
    symbolic = ca.Function("L", [qs, us], [cost(qs, us, ca)])
    for q, u in zip(_poses(rng, n=n, **kwargs), rng.uniform(-1.5, 1.5, size=(POINTS, m)),
                    strict=True):
        numeric = float(cost(q, u, np))
        np.testing.assert_allclose(float(symbolic(q, u)), numeric, rtol=RTOL, atol=0.0)
    return POINTS


def _agree_terminal(cost, n: int, rng, **kwargs) -> int:
    """``cost(q, ops)`` with NumPy against a CasADi Function of symbols, at random points."""
    qs = ca.SX.sym("q", n)
    symbolic = ca.Function("W", [qs], [cost(qs, ca)])
    for q in _poses(rng, n=n, **kwargs):
        np.testing.assert_allclose(float(symbolic(q)), float(cost(q, np)), rtol=RTOL, atol=0.0)
    return POINTS


# --- the generic MPC's costs (thesislib.mpc) ---------------------------------------------------


@pytest.mark.parametrize("angles", [(), (2,), (2, 3)])
def test_quadratic_costs_agree(angles):
    rng = np.random.default_rng(11 + len(angles))
    n, m = 4, 2
    root = rng.normal(size=(n, n))
    Q, P = root @ root.T, np.diag(rng.uniform(0.5, 2.0, n))
    R = np.diag(rng.uniform(0.1, 1.0, m))
    q_ref, u_ref = rng.normal(size=n), rng.normal(size=m)
    running = mpc.quadratic_cost(Q, R, q_ref=q_ref, u_ref=u_ref, angles=angles)
    terminal = mpc.quadratic_terminal_cost(P, q_ref=q_ref, angles=angles)
    assert _agree_running(running, n, m, rng) == POINTS
    assert _agree_terminal(terminal, n, rng) == POINTS


def test_quadratic_cost_wraps_the_angles_on_both_paths():
    # independent of the agreement: a full turn of a wrapped heading costs nothing
    running = mpc.quadratic_cost(np.eye(3), np.eye(2), angles=(2,))
    q = np.array([0.0, 0.0, 2 * np.pi])
    qs, us = ca.SX.sym("q", 3), ca.SX.sym("u", 2)
    symbolic = ca.Function("L", [qs, us], [running(qs, us, ca)])
    assert float(running(q, np.zeros(2), np)) == pytest.approx(0.0, abs=1e-24)
    assert float(symbolic(q, np.zeros(2))) == pytest.approx(0.0, abs=1e-24)


# --- the thesis' L and W (thesislib.ocp), the chapter 5-6 designs --------------------------------


def test_thesis_running_cost_agrees():
    rng = np.random.default_rng(21)
    assert _agree_running(ocp.running_cost, 3, 2, rng) == POINTS


@pytest.mark.parametrize(("smoothing", "corner"), [(0.0, 0.0), (1e-10, 0.0), (0.0, 0.3),
                                                   (1e-4, 0.05)])
def test_thesis_terminal_cost_agrees(smoothing, corner):
    rng = np.random.default_rng(22)
    assert _agree_terminal(lambda q, ops: ocp.terminal_cost(q, ops, smoothing, corner), 3,
                           rng) == POINTS


@pytest.mark.parametrize("design", [
    dict(), dict(terminal_weight=3.0), dict(terminal_weight=0.5, corner=0.2)])
def test_stabilizing_design_terminal_cost_agrees(design):
    rng = np.random.default_rng(23)
    stabilizing = designs.StabilizingDesign(**design)
    assert _agree_terminal(stabilizing.terminal_cost, 3, rng) == POINTS
    assert _agree_terminal(lambda q, ops: stabilizing.terminal_cost(q, ops, 1e-10), 3,
                           rng) == POINTS


def test_the_chapter_6_controller_and_the_bang_bang_mpc_costs_agree():
    rng = np.random.default_rng(24)
    controller = designs.stabilizer(jit=False)
    assert _agree_running(controller.running_cost, 3, 2, rng) == POINTS
    assert _agree_terminal(controller.terminal_cost, 3, rng) == POINTS
    # BangBangMPC's L (5.5) does not read the controller: the method, unbound
    assert _agree_running(lambda q, u, ops: designs.BangBangMPC.running_cost(None, q, u, ops),
                          3, 2, rng) == POINTS


# --- the formation: the trajectory layer (7.18)-(7.19) and the formation layer (7.22) ------------


@pytest.fixture(scope="module")
def trajectory_layer():
    return fm.TrajectoryLayer((3.0, 1.0, 0.7), fm.TrajectoryLayerDesign(jit=False))


def test_trajectory_layer_costs_agree(trajectory_layer):
    rng = np.random.default_rng(31)
    # L at a world pose (the loop's cost), and the optimiser's own L and W in the goal's frame
    assert _agree_running(trajectory_layer.running_cost, 3, 2, rng) == POINTS
    assert _agree_running(trajectory_layer.optimizer.running_cost, 3, 2, rng) == POINTS
    assert _agree_terminal(trajectory_layer.optimizer.terminal_cost, 3, rng) == POINTS


def test_trajectory_layer_cost_is_the_optimisers_in_the_goal_frame(trajectory_layer):
    # the defect of issue 27: at a pose near the goal, L of the world pose must be the
    # optimiser's L of the goal-frame pose, on both paths (it was 10.28 against 0.28)
    rng = np.random.default_rng(32)
    layer, inner = trajectory_layer, trajectory_layer.optimizer.running_cost
    qs, us = ca.SX.sym("q", 3), ca.SX.sym("u", 2)
    world = ca.Function("L", [qs, us], [layer.running_cost(qs, us, ca)])
    for q, u in zip(_poses(rng), rng.uniform(-0.7, 0.7, size=(POINTS, 2)), strict=True):
        z = layer.to_goal_frame(q)
        expected = float(inner(z, u, np))
        np.testing.assert_allclose(float(layer.running_cost(q, u, np)), expected, rtol=RTOL)
        np.testing.assert_allclose(float(world(q, u)), expected, rtol=RTOL)
    near = layer.goal + np.array([0.5, 0.1, 0.1])
    assert float(layer.running_cost(near, np.zeros(2), np)) < 1.0        # not the world's 10.x
    assert float(world(near, np.zeros(2))) < 1.0


def test_closed_loop_interval_cost_is_the_same_in_the_world_and_the_goal_frame(trajectory_layer):
    # what run_mpc integrates (the plant interval of [f; L] in CasADi, from the world pose)
    # against the optimiser's L integrated from the goal-frame pose: the unicycle's RK4 step
    # commutes with the change of frame, so the two integrals agree
    layer = trajectory_layer
    world = cost_interval(layer.model, layer.running_cost, 0.1, substeps=10)
    goal_frame = cost_interval(layer.model, layer.optimizer.running_cost, 0.1, substeps=10)
    rng = np.random.default_rng(33)
    for q, u in zip(_poses(rng, k=20), rng.uniform(-0.7, 0.7, size=(20, 2)), strict=True):
        np.testing.assert_allclose(float(world(q, u)[1]),
                                   float(goal_frame(layer.to_goal_frame(q), u)[1]), rtol=1e-11)


def test_formation_layer_cost_agrees():
    # (7.22) as the explicit law's condensed QP (NumPy) against the sum of its stage costs
    # along the model (7.14), written in CasADi from the design's matrices
    diamond = fm.Formation.diamond()
    design = fm.FormationLayerDesign()
    law = fm.formation_laws(diamond, design)["L"]
    A, B = design.model()
    Q, R = np.diag(design.Q), np.diag(design.R)
    e0, U = ca.SX.sym("e0", 3), ca.SX.sym("U", 2 * design.N)
    e, total = e0, 0
    for k in range(design.N):
        du = U[2 * k: 2 * k + 2]
        total += ca.bilin(ca.DM(Q), e, e) + ca.bilin(ca.DM(R), du, du)
        e = ca.mtimes(ca.DM(A), e) + ca.mtimes(ca.DM(B), du)
    total += ca.bilin(ca.DM(law.P), e, e)
    symbolic = ca.Function("J", [e0, U], [total])
    rng = np.random.default_rng(34)
    for _ in range(POINTS):
        error, sequence = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 2 * design.N)
        np.testing.assert_allclose(law.qp.cost(sequence, error),
                                   float(symbolic(error, sequence)), rtol=RTOL, atol=0.0)


# --- every cost of the library is checked above -------------------------------------------------

#: the costs with an ``ops`` argument that the tests above evaluate both ways, by their name
#: in the module or class that defines them
COVERED = {
    "ocp.running_cost", "ocp.terminal_cost",
    "StabilizingDesign.terminal_cost", "BangBangMPC.running_cost",
    "TrajectoryLayer.running_cost", "PathFollowingOptimizer.running_cost",
}
#: cost factories, whose returned ``cost(q, u, ops)`` / ``cost(q, ops)`` is checked above
FACTORIES = {"quadratic_cost", "quadratic_terminal_cost"}


def _public_callables():
    for info in pkgutil.walk_packages(thesislib.__path__, prefix="thesislib."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                yield obj.__module__.rsplit(".", 1)[-1], name, obj
            elif inspect.isclass(obj) and not getattr(obj, "_is_protocol", False):
                for attribute, member in vars(obj).items():
                    if inspect.isfunction(member) and not attribute.startswith("_"):
                        yield obj.__name__, attribute, member


def test_every_cost_with_an_ops_path_is_checked_here():
    found, factories = set(), set()
    for owner, name, function in _public_callables():
        if "cost" not in name:
            continue
        parameters = inspect.signature(function).parameters
        if "ops" in parameters:
            found.add(f"{owner}.{name}")
        elif name in FACTORIES:
            factories.add(name)
    assert found == COVERED, f"costs with an ops path not checked here: {found - COVERED}"
    assert factories == FACTORIES
    # the path-following costs have no NumPy path: PathFollowingMPC builds its QP from weight
    # matrices, WholePathProblem writes its cost in CasADi only; nothing of pathfollow takes ops
    assert not [name for owner, name, _ in _public_callables()
                if owner in ("pathfollow", "PathFollowingMPC", "WholePathProblem")
                and "cost" in name]


def test_the_path_following_loop_cost_is_zero_on_both_paths():
    """``PathFollowingOptimizer.running_cost`` is zero (the cost (6.21) is on the error to a
    moving reference, which L(q, u) cannot see), with NumPy and with CasADi."""
    import casadi as ca

    from thesislib import pathfollow

    controller = pathfollow.PathFollowingMPC(pathfollow.figure_eight())
    optimizer = pathfollow.PathFollowingOptimizer(controller, tau_start=0.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, u = rng.normal(size=3), rng.normal(size=2)
        assert float(optimizer.running_cost(q, u, np)) == 0.0
        assert float(ca.DM(optimizer.running_cost(ca.DM(q), ca.DM(u), ca))) == 0.0
