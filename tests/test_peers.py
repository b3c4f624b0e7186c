"""The Chapter 5 test problem in the peer tools (Section 9.2, item 2)."""

import dataclasses

import numpy as np
import pytest

from thesislib import mpc, ocp, unicycle_mpc
from thesislib.book import peers
from thesislib.feedback import TargetSet


def test_unknown_tool_or_guess_is_refused():
    with pytest.raises(ValueError, match="tool must be one of"):
        peers.solve_test_problem("riots")
    with pytest.raises(ValueError, match="guess must be one of"):
        peers.solve_test_problem("book-ipopt", guess="ones")
    with pytest.raises(ValueError, match="tool must be one of"):
        peers.compare(["riots"])
    with pytest.raises(ValueError, match="guess must be one of"):
        peers.compare(["book-ipopt"], ["ones"])


def test_the_k_aux_guess_is_the_books_and_zeros_hold_the_start():
    method = ocp.DirectMethod("piecewise_constant", integrator="rk4")
    controls, states = method.kaux_guess(ocp.TEST_PROBLEM_Q0)
    guess = peers.initial_guess("k_aux")
    np.testing.assert_allclose(guess.u, controls, atol=1e-12)
    np.testing.assert_allclose(np.c_[guess.q, guess.z], states, atol=1e-12)
    zeros = peers.initial_guess("zeros")
    assert np.all(zeros.u == 0.0)
    np.testing.assert_allclose(zeros.q, np.tile(ocp.TEST_PROBLEM_Q0, (101, 1)))
    # the running cost of standing at q0: L(q0) t
    np.testing.assert_allclose(zeros.z, ocp.running_cost(np.array(ocp.TEST_PROBLEM_Q0)) * zeros.t)


def test_the_yardstick_is_continuous_cost():
    t = np.linspace(0.0, 20.0, 11)
    u = np.random.default_rng(3).uniform(-1.0, 1.0, (10, 2))
    cost, final = peers.score(t, u)
    assert cost == pytest.approx(ocp.continuous_cost(ocp.TEST_PROBLEM_Q0, t, u), rel=1e-12)
    assert 0.0 <= final
    with pytest.raises(ValueError, match="increasing"):
        peers.score(t[::-1], u)


def test_rockit_and_the_book_find_the_same_optimum_from_the_same_guess():
    for guess in peers.GUESSES:
        book = peers.solve_test_problem("book-ipopt", guess)
        rockit = peers.solve_test_problem("rockit", guess)
        assert book.success and rockit.success and book.guess == rockit.guess == guess
        # the same multiple-shooting RK4 transcription stated in two tools
        assert rockit.cost == pytest.approx(book.cost, rel=1e-6)
        assert rockit.user_lines > book.user_lines
        assert book.build_time > 0.0 and book.solve_time > 0.0


def test_slsqp_baseline_scores_on_the_common_yardstick():
    result = peers.solve_test_problem("scipy-slsqp", "zeros")
    book = peers.solve_test_problem("book-ipopt", "zeros")
    assert result.violation == 0.0
    assert result.cost == pytest.approx(book.cost, rel=1e-6)


def test_gekko_reports_the_iterations_of_its_solver():
    result = peers.solve_test_problem("gekko", "zeros")
    assert result.solver_success
    # GEKKO's own options.ITERATIONS stays 0 under IPOPT; IPOPT's report says how many
    assert result.iterations > 0
    # its grid: a short first step with the guess's control, then the 100 free intervals
    assert result.t.size == 102 and result.t[1] == pytest.approx(peers.GEKKO_FIRST_STEP)
    assert np.all(result.u[0] == 0.0) and np.any(result.u[1] != 0.0)


def _fake(tool, guess, cost, solve_time, *, book=True, success=True, violation=0.0):
    return peers.PeerResult(
        tool=tool, guess=guess, discretisation="test", book_transcription=book, cost=cost,
        reported_cost=cost, violation=violation, final_distance=0.0, build_time=0.0,
        solve_time=solve_time, iterations=1, status="ok" if success else "Restoration_Failed",
        solver_success=success, user_lines=1, t=np.linspace(0.0, 20.0, 101),
        u=np.zeros((100, 2)))


def test_a_failed_solve_or_a_bound_violation_is_a_failure():
    assert _fake("a", "zeros", 1.0, 1.0).failure == ""
    assert "Restoration_Failed" in _fake("a", "zeros", 1.0, 1.0, success=False).failure
    assert "bound violation" in _fake("a", "zeros", 1.0, 1.0, violation=1.03).failure
    assert not _fake("a", "zeros", float("nan"), 1.0).success
    within = _fake("a", "zeros", 1.0, 1.0, violation=0.5 * peers.BOUND_TOLERANCE)
    assert within.success


def test_only_comparable_solves_are_ranked():
    results = [
        _fake("fast-other-minimum", "zeros", 1.875, 0.1),
        _fake("slow", "zeros", 1.880, 0.5),
        _fake("fast", "zeros", 1.880 * (1 + 0.5 * peers.SAME_MINIMUM), 0.2),
        _fake("failed-fastest", "zeros", 1.70, 0.01, success=False),
        _fake("out-of-bounds", "zeros", 1.60, 0.01, violation=1.03),
        _fake("collocation", "zeros", 1.90, 0.01, book=False),
        _fake("slow", "k_aux", 1.880, 0.05),
    ]
    groups = peers.minima(results)
    assert groups[("fast-other-minimum", "zeros")] == 1
    assert groups[("slow", "zeros")] == groups[("fast", "zeros")] == 2
    ranks = peers.speed_ranks(results)
    assert ranks[("fast-other-minimum", "zeros")] == 1
    assert ranks[("fast", "zeros")] == 1 and ranks[("slow", "zeros")] == 2
    assert ranks[("failed-fastest", "zeros")].startswith("failed")
    assert "bound violation" in ranks[("out-of-bounds", "zeros")]
    assert ranks[("collocation", "zeros")] == "another discretisation"
    assert ranks[("slow", "k_aux")] == 1     # another guess is ranked on its own
    # the largest group at one minimum
    assert peers.fastest(results, "zeros").tool == "fast"
    assert peers.fastest(results, "k_aux").tool == "slow"
    assert peers.fastest([dataclasses.replace(results[3])], "zeros") is None


def test_user_code_lines_counts_statements_only():
    def sample(x):
        """Docstring."""
        # comment

        y = (x
             + 1)
        return y

    assert peers.user_code_lines(sample) == 3
    with pytest.raises(ValueError, match="function"):
        peers.user_code_lines(3)


def test_do_mpc_runs_in_the_library_loop():
    optimizer = peers.DoMPCOptimizer(unicycle_mpc.stabilizer())
    run = mpc.run_mpc(optimizer, [0.0, 1.0, np.pi / 2], 8.0)
    assert np.isfinite(run.first_entry(TargetSet(radius=0.1, heading=0.2), stay=False))
    with pytest.raises(ValueError, match="optimizer"):
        peers.DoMPCOptimizer("ipopt")
