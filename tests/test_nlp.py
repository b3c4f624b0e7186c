"""The NLP solvers behind the direct methods and the MPC: same optimum, failures reported.

Tolerances stated here are the ones the book relies on: on the Chapter 5 test problem (RK4,
N = 50) the solvers agree to a relative 1e-6 on the cost; on one warm-started MPC step of
Chapter 6 every solver ends within 1e-4 of the cost IPOPT reaches at a tolerance of 1e-10.
(With Euler steps the test problem has several local optima close together, and the solvers
do not all find the same one; the chapter reports IPOPT's.)
"""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from thesislib import feedback, formation, mpc, nlp, ocp, unicycle_mpc
from thesislib.models import double_integrator, unicycle

Q0 = np.array([0.0, 1.0, np.pi / 2])
SIGMA = feedback.TargetSet()


def stabilizing(solver, **options):
    design = unicycle_mpc.THESIS_DESIGN
    return mpc.SampledDataMPC(
        unicycle, ocp.running_cost, delta=0.1, Tp=3.2, terminal_set=design.terminal_set,
        terminal_cost=lambda q, ops: design.terminal_cost(q, ops, 1e-10),
        tail=feedback.k_aux_law(design.kaux), u_min=(-1, -1), u_max=(1, 1), solver=solver,
        **options)


def test_an_unknown_solver_is_refused_with_the_valid_names():
    with pytest.raises(ValueError, match="'ipopt', 'fatrop', 'sqp', 'rti'"):
        nlp.check_solver("snopt")
    with pytest.raises(ValueError, match="solver must be one of"):
        stabilizing("knitro")
    with pytest.raises(ValueError, match="solver must be one of"):
        ocp.DirectMethod(solver="Ipopt")
    with pytest.raises(ValueError, match="real-time"):
        ocp.DirectMethod(solver="rti")
    with pytest.raises(ValueError, match="stage structure"):
        ocp.DirectMethod("polynomial", solver="fatrop")
    with pytest.raises(ValueError, match="backup_solver must differ"):
        stabilizing("fatrop", backup_solver="fatrop")


@pytest.mark.parametrize("solver", ["fatrop", "sqp"])
def test_every_solver_finds_ipopts_optimum_of_the_chapter_5_test_problem(solver):
    reference = ocp.solve_direct("piecewise_constant", integrator="rk4", N=50)
    result = ocp.solve_direct("piecewise_constant", integrator="rk4", N=50, solver=solver)
    assert reference.success and result.success, (reference.status, result.status)
    assert result.cost == pytest.approx(reference.cost, rel=1e-6)
    assert result.defect < 1e-8
    assert result.solver == solver


def test_every_solver_finds_the_optimum_of_one_warm_started_mpc_step():
    reference = stabilizing("ipopt", tolerance=1e-10)
    solvers = {name: stabilizing(name, backup_solver=None) for name in nlp.SOLVERS}
    plan = reference.solve(0.0, Q0)
    for _ in range(5):                         # a few steps into the run, warm-started
        q = plan.q[1] + np.array([1e-4, -1e-4, 1e-4])
        best = reference.solve(0.0, q, plan)
        for name, solver in solvers.items():
            step = solver.solve(0.0, q, plan)
            assert step.success, (name, step.status)
            assert step.cost == pytest.approx(best.cost, abs=1e-4), name
            assert unicycle_mpc.THESIS_DESIGN.terminal_set.violation(step.q[-1]) < 1e-5, name
        plan = best


def test_fatrop_plans_meet_the_model_to_the_stated_constraint_tolerance():
    # FATROP's own constr_viol_tol (1e-4) leaves gaps of several 1e-5 in these plans.
    controller = stabilizing("fatrop", backup_solver=None)
    run = mpc.run_mpc(controller, Q0, 6.0)
    gaps = [np.abs(states[k + 1] - np.asarray(controller.interval(states[k], u_k)[0]).ravel())
            for states, controls in zip(run.predictions, run.predicted_controls, strict=True)
            for k, u_k in enumerate(controls)]
    assert not run.fallback.any()
    assert np.max(gaps) <= mpc.FATROP_CONSTRAINT_TOLERANCE


def test_a_pickled_or_copied_optimiser_solves_with_buffers_of_its_own():
    # Pickling (cloudpickle, as thesislib.sweep's processes use) is how a prebuilt optimiser
    # reaches another process; each copy must bind its own CasADi buffers (they cannot be
    # pickled), and solve as the original does.
    import copy
    import pickle

    import cloudpickle

    controller = stabilizing("fatrop", jit=False, backup_solver=None)
    plan = controller.solve(0.0, Q0)
    for twin in (pickle.loads(cloudpickle.dumps(controller)), copy.deepcopy(controller)):
        assert twin._nlp._bound.buffer is not controller._nlp._bound.buffer
        again = twin.solve(0.0, Q0)
        assert again.success and np.allclose(again.u, plan.u, atol=1e-10)
        step = twin.solve(0.1, plan.q[1], plan)          # the warm start's buffer too
        assert step.success and np.allclose(step.u, controller.solve(0.1, plan.q[1], plan).u,
                                            atol=1e-10)


def test_the_real_time_iteration_alone_still_enters_sigma():
    run = mpc.run_mpc(stabilizing("rti", backup_solver=None), Q0, 10.0)
    assert not run.fallback.any(), set(run.statuses)
    assert run.first_entry(SIGMA) < 10.0


@pytest.mark.parametrize("solver", nlp.SOLVERS)
def test_an_infeasible_problem_is_a_failure_for_every_solver_and_the_loop_falls_back(solver):
    # Within 1 s and |u| <= 0.1 the double integrator cannot reach a box around 5 from rest.
    controller = mpc.SampledDataMPC(
        double_integrator, mpc.quadratic_cost(np.eye(2), np.eye(1), q_ref=(5.0, 0.0)),
        delta=0.1, Tp=1.0, terminal_set=mpc.BoxTerminalSet((5.0, 0.0), (0.1, 0.1)),
        u_min=(-0.1,), u_max=(0.1,), solver=solver, backup_solver=None, max_iter=100)
    plan = controller.solve(0.0, [0.0, 0.0])
    assert not plan.success, plan.status
    run = mpc.run_mpc(controller, [0.0, 0.0], 0.5)
    assert run.fallback.all()


def test_the_backup_solver_turns_a_failed_solve_into_a_solution():
    lonely = stabilizing("fatrop", backup_solver=None, max_iter=2)
    backed = stabilizing("fatrop", max_iter=2)
    assert not lonely.solve(0.0, Q0).success
    plan = backed.solve(0.0, Q0)
    assert plan.success and "ipopt" in plan.status


def test_a_missing_compiler_falls_back_to_the_virtual_machine_with_a_warning(monkeypatch):
    monkeypatch.setattr(nlp, "_c_compiler", lambda: None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = stabilizing("fatrop", jit=True)
    assert any("no C compiler" in str(w.message) for w in caught)
    assert not controller._nlp.compiled
    assert controller.solve(0.0, Q0).success


COMPILER = pytest.mark.skipif(not nlp.can_compile(), reason="no C compiler on this machine")


@COMPILER
def test_a_compiled_solver_gives_the_same_plan():
    compiled, interpreted = stabilizing("fatrop", jit=True), stabilizing("fatrop", jit=False)
    assert compiled.compiled and not interpreted.compiled
    first, second = compiled.solve(0.0, Q0), interpreted.solve(0.0, Q0)
    assert first.success and second.success
    assert first.cost == pytest.approx(second.cost, rel=1e-9)
    assert np.allclose(first.u, second.u, atol=1e-7)


@COMPILER
def test_by_default_the_mpc_compiles_when_a_compiler_is_found(monkeypatch):
    assert stabilizing("fatrop").compiled
    assert unicycle_mpc.stabilizer().build_options["jit"] is True
    assert formation.TrajectoryLayer((1.0, 0.0, 0.0)).optimizer.compiled
    with pytest.raises(ValueError, match="jit"):
        formation.TrajectoryLayerDesign(jit="yes")
    monkeypatch.setattr(nlp, "_c_compiler", lambda: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no compiler and no request: no warning
        controller = stabilizing("fatrop")
    assert not controller.compiled
    with pytest.raises(ValueError, match="jit"):
        stabilizing("fatrop", jit="yes")


def _counting_compiles(monkeypatch):
    calls = []
    compile_once = nlp._compile

    def counted(source, library, compiler):
        calls.append(library.name)
        compile_once(source, library, compiler)

    monkeypatch.setattr(nlp, "_compile", counted)
    return calls


@COMPILER
def test_a_compiled_problem_is_built_again_from_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("THESISLIB_CACHE_DIR", str(tmp_path))
    assert nlp.compile_cache() == tmp_path
    calls = _counting_compiles(monkeypatch)
    first = stabilizing("fatrop", jit=True)
    second = stabilizing("fatrop", jit=True)
    assert len(calls) == 1 and [p.name for p in tmp_path.glob("*.so")] == calls
    assert first.solve(0.0, Q0).cost == second.solve(0.0, Q0).cost
    other = unicycle_mpc.stabilizer(Tp=2.0)  # another problem: another library
    assert other.compiled and len(calls) == 2


@COMPILER
@pytest.mark.parametrize("damage", ["truncated", "another problem's library"])
def test_a_damaged_or_stale_cached_library_is_compiled_again(monkeypatch, tmp_path, damage):
    # Another process fills the cache (a library loaded here could not be damaged safely).
    env = {**os.environ, "THESISLIB_CACHE_DIR": str(tmp_path)}
    fill = ("from thesislib import unicycle_mpc; unicycle_mpc.stabilizer(); "
            "unicycle_mpc.stabilizer(Tp=2.0)")
    subprocess.run([sys.executable, "-c", fill], env=env, check=True, capture_output=True)
    library, stranger = sorted(tmp_path.glob("*.so"), key=lambda f: f.stat().st_mtime)
    if damage == "truncated":        # caught by the digest, before the library is loaded
        content = library.read_bytes()[:1000]
    else:                            # digest and all: caught by the values of its functions
        content = stranger.read_bytes()
        digest = Path(f"{stranger}.sha256").read_text()
        Path(f"{library}.sha256").write_text(digest)
    library.unlink()
    library.write_bytes(content)
    monkeypatch.setenv("THESISLIB_CACHE_DIR", str(tmp_path))
    calls = _counting_compiles(monkeypatch)
    rebuilt = unicycle_mpc.stabilizer()
    assert rebuilt.compiled and calls == [library.name]
    reference = unicycle_mpc.stabilizer(jit=False).solve(0.0, Q0)
    assert rebuilt.solve(0.0, Q0).cost == pytest.approx(reference.cost, rel=1e-9)


@COMPILER
def test_an_unwritable_cache_falls_back_to_the_virtual_machine_with_a_warning(monkeypatch,
                                                                              tmp_path):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    monkeypatch.setenv("THESISLIB_CACHE_DIR", str(blocker / "cache"))   # cannot be created
    with pytest.warns(UserWarning, match="compiling the NLP functions failed"):
        controller = unicycle_mpc.stabilizer()
    assert not controller.compiled
    assert controller._nlp._function.oracle().is_a("SXFunction")   # the faster interpreted form
    assert controller.solve(0.0, Q0).success


@pytest.mark.parametrize("max_iter", [2, 200])
def test_one_call_returns_what_the_solver_returns(max_iter):
    # Stopped after two iterations the solve is not feasible yet: its violation is measured too.
    controller = stabilizing("fatrop", jit=False, backup_solver=None, max_iter=max_iter)
    solver = controller._nlp
    w0, lam_x0, lam_g0 = controller._initial_guess(Q0, None)
    solution = solver(w0, Q0, lam_x0, lam_g0)
    x, f, g, lam_x, lam_g, _ = solver._function(w0, Q0, solver.lbx, solver.ubx, solver.lbg,
                                                solver.ubg, solver._zero_x, solver._zero_g)
    x, g = np.array(x).ravel(), np.array(g).ravel()
    assert np.allclose(solution.x, x, atol=1e-12)
    assert solution.f == pytest.approx(float(f), rel=1e-12)
    assert np.allclose(solution.lam_g, np.array(lam_g).ravel(), atol=1e-12)
    assert np.allclose(solution.lam_x, np.array(lam_x).ravel(), atol=1e-12)
    assert solution.iterations == solver._function.stats()["iter_count"] > 0
    violation = max(0.0, *(solver.lbx - x), *(x - solver.ubx), *(solver.lbg - g),
                    *(g - solver.ubg))
    assert solution.infeasibility == pytest.approx(violation, rel=1e-9, abs=1e-15)
    assert solution.success == (max_iter == 200) and (violation > 1e-3) == (max_iter == 2)


def test_nlp_solver_checks_its_arguments():
    constraints = nlp.NLPConstraints()
    import casadi as ca

    x = ca.SX.sym("x", 2)
    constraints.at_most(x[0] + x[1] - 1.0)
    problem = {"x": x, "p": ca.SX.sym("p", 0), "f": ca.sumsqr(x), "g": constraints.g}
    with pytest.raises(ValueError, match="lbx and ubx"):
        nlp.NLPSolver(problem, constraints, [0.0], [1.0])
    with pytest.raises(ValueError, match="tolerance"):
        nlp.NLPSolver(problem, constraints, [0, 0], [1, 1], tolerance=0.0)
    with pytest.raises(ValueError, match="options"):
        nlp.NLPSolver(problem, constraints, [0, 0], [1, 1], options="fast")
    with pytest.raises(ValueError, match="jit"):
        nlp.NLPSolver(problem, constraints, [0, 0], [1, 1], jit="yes")
    solver = nlp.NLPSolver(problem, constraints, [-1, -1], [1, 1])
    with pytest.raises(ValueError, match="x0 must have 2 entries; got 1"):
        solver(0.5, [])                     # would broadcast into both entries unchecked
    with pytest.raises(ValueError, match="p must have 0 entries; got 1"):
        solver(np.array([0.5, 0.5]), [1.0])
    with pytest.raises(ValueError, match="one input and one output"):
        nlp._BoundBuffer(ca.Function("two", [x, ca.SX.sym("y")], [x]))
    solution = solver(np.array([0.5, 0.5]), [])
    assert solution.success and solution.infeasibility <= 1e-9
    assert np.allclose(solution.x, 0.0, atol=1e-7)
    assert constraints.equality == [False]
