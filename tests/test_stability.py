"""Point stabilisation (Section 6.2) and its stability conditions SC1-SC5."""

import math

import numpy as np
import pytest

from thesislib import feedback, mpc, stability, unicycle_mpc
from thesislib.feedback import KAuxParameters

THESIS = unicycle_mpc.THESIS_DESIGN
#: The book's design of Chapter 6 (heavier W with a rounded corner, a narrow heading condition,
#: the turning ball in S and a faster-turning k_aux): it meets SC5a outside Sigma, not in it.
BOOK = unicycle_mpc.StabilizingDesign(terminal_weight=13.0, heading_tolerance=0.004,
                                      ball_in_terminal_set=True, corner=0.005,
                                      kaux=KAuxParameters(gain=2.5))


def test_stabilize_enters_sigma_and_stays():
    run = unicycle_mpc.stabilize([0.0, 1.0, math.pi / 2], t_final=20.0)
    sigma = feedback.TargetSet()
    entry = run.first_entry(sigma)
    assert entry < 8.0
    assert all(sigma.contains(q) for q in run.q[run.t >= entry])


def test_terminal_cost_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    for design in (THESIS, BOOK):
        for _ in range(20):
            q = rng.uniform(-1, 1, 3)
            W = design.terminal_cost
            numeric = np.array([(W(q + 1e-6 * e) - W(q - 1e-6 * e)) / 2e-6 for e in np.eye(3)])
            np.testing.assert_allclose(stability.terminal_cost_gradient(q, design), numeric, rtol=1e-6,
                                       atol=1e-8)


def test_gradient_of_the_printed_w_is_undefined_at_the_origin_of_the_plane():
    with pytest.raises(ValueError, match="r = 0"):
        stability.terminal_cost_gradient([0.0, 0.0, 0.5], THESIS)
    assert np.allclose(stability.terminal_cost_gradient([0.0, 0.0, 0.5], BOOK)[:2], 0.0)


def test_sc5a_facing_the_origin_has_margin_nine_tenths_of_l():
    # facing the origin, k_aux creeps at 0.1 without turning: grad W . f = -0.1 L
    q = np.array([1.0, 0.5, feedback.heading_to_origin(1.0, 0.5)])
    assert stability.sc5a_margin(q) == pytest.approx(0.9 * (1.25 + q[2] ** 2))


def test_analytic_weight_bound_matches_its_closed_form():
    bound = stability.sc5a_weight_bound(unicycle_mpc.StabilizingDesign(heading_tolerance=0.01))
    assert bound["inside"] == pytest.approx(1 / (math.pi / 4 * 0.1))          # 12.73
    expected = 1 / (0.1 * math.cos(0.01) - math.pi / 4 * 0.01 * stability.GOLDEN_RATIO)
    assert bound["outside"] == pytest.approx(expected)
    assert stability.sc5a_weight_bound(THESIS)["outside"] == math.inf       # no weight works


@pytest.mark.parametrize(("weight", "holds"), [(12.0, False), (13.0, True)])
def test_dense_sample_separates_weight_12_from_13(weight, holds):
    design = unicycle_mpc.StabilizingDesign(terminal_weight=weight, heading_tolerance=0.01)
    sample = stability.sample_terminal_set(3_000, design, seed=3)
    worst = max(stability.sc5a_margin(q, design) for q in sample)
    assert (worst <= 0) is holds


def test_the_sc5a_sample_is_dense_near_the_origin_and_on_the_boundary():
    design = unicycle_mpc.StabilizingDesign(heading_tolerance=0.01)
    sample = stability.sample_terminal_set(2_000, design, seed=5)
    r = np.hypot(sample[:, 0], sample[:, 1])
    assert np.sum(r < 0.05) > 100
    S = design.terminal_set
    assert all(S.contains(q) and not design.target.contains(q) for q in sample)


def test_the_printed_design_fails_sc3_sc5a_and_sc5b_and_the_book_design_the_proposition_only():
    printed = stability.check_conditions(THESIS, samples=2_000, boundary=400)
    assert printed.sc1 and printed.sc2 and printed.sc4
    assert not printed.sc3 and not printed.sc5a and not printed.sc5b
    assert not printed.sc5a_outside and not printed.proposition_holds
    book = stability.check_conditions(BOOK, samples=2_000, boundary=400)
    # SC5a fails in Sigma and SC3 across theta = +-pi for every design that keeps k_aux and W
    assert not book.all_hold and not book.sc5a and not book.sc3
    assert book.sc5a_outside and book.sc3_origin and book.proposition_holds
    assert book.sc5a_target_margin > 0


class _OpenHeadingSet:
    """S with a strict heading inequality: open, so it misses the limits of its states."""

    def __init__(self, design):
        self.design = design

    def contains(self, q):
        x, y, theta = q
        if math.hypot(x, y) == 0 or self.design.target.contains(q):
            return True
        error = stability.wrap_angle(theta - feedback.heading_to_origin(x, y))
        return abs(error) < self.design.heading_tolerance


class _WithoutOrigin:
    def __init__(self, design):
        self.S = design.terminal_set

    def contains(self, q):
        return bool(np.any(np.asarray(q, dtype=float) != 0)) and self.S.contains(q)


def test_sc1_fails_for_a_set_that_is_not_closed_or_misses_the_origin():
    closed = stability.check_conditions(BOOK, samples=50, boundary=20, reach_states=10)
    assert closed.sc1 and closed.sc1_limits_outside == 0
    open_set = stability.check_conditions(BOOK, samples=50, boundary=20, reach_states=10,
                                          terminal_set=_OpenHeadingSet(BOOK))
    assert not open_set.sc1 and open_set.sc1_limits_outside > 100
    no_origin = stability.check_conditions(BOOK, samples=50, boundary=20, reach_states=10,
                                           terminal_set=_WithoutOrigin(BOOK))
    assert not no_origin.sc1


@pytest.mark.parametrize(("L", "what"), [
    (lambda q: float(np.sum(np.asarray(q) ** 2)) + 0.1, "L(0)"),
    (lambda q: float(q[0] ** 2 + q[1] ** 2), "positive"),
    (lambda q: 1.0 - math.exp(-float(np.sum(np.asarray(q) ** 2))), "radially unbounded"),
])
def test_sc2_fails_for_a_running_cost_that_breaks_it(L, what):
    check = stability.check_conditions(BOOK, samples=50, boundary=20, reach_states=10, running_cost=L)
    assert not check.sc2 and any(what in failure for failure in check.sc2_failures)
    assert stability.check_conditions(BOOK, samples=50, boundary=20, reach_states=10).sc2


def test_sc3_sees_the_ridge_of_the_wrapped_heading_and_not_the_unwrapped_one():
    q = (1.0, 0.0, math.pi)          # faces the origin: in S
    assert BOOK.terminal_set.contains(q)
    coarse = stability.differentiability_defect(q, BOOK, step=1e-6)
    fine = stability.differentiability_defect(q, BOOK, step=1e-8)
    # W is even in theta and grows with |theta|: the defect tends to 2 c |dW/dtheta| at pi
    slope = 13.0 * (math.pi**2 + 2 * (math.hypot(1.0, 0.005) - 0.005) * math.pi)
    assert fine == pytest.approx(2 * slope, rel=1e-3) and coarse == pytest.approx(fine, rel=1e-3)
    assert stability.differentiability_defect(q, BOOK, step=1e-8, wrap=False) < 1e-4


def test_sc5a_cannot_hold_in_sigma_and_its_largest_margin_is_r_sigma_squared():
    # at theta = 0 in the turning ball k_aux neither moves nor turns: grad W . f = 0 < L = r^2
    q = (0.0, 0.03, 0.0)
    for design in (THESIS, BOOK):
        assert stability.sc5a_margin(q, design) == pytest.approx(0.03**2, abs=1e-15)
    margin = stability.target_margin(BOOK, radii=21, headings=21, directions=8)
    assert margin["max"] == pytest.approx(BOOK.target.radius**2, rel=1e-9)
    assert abs(margin["at"][2]) < 1e-12 and math.hypot(*margin["at"][:2]) == pytest.approx(0.05)
    sample = stability.sample_target_set(500, BOOK, seed=3)
    assert all(BOOK.target.contains(q) and BOOK.terminal_set.contains(q) for q in sample)
    assert max(stability.sc5a_margin(q, BOOK) for q in sample) <= margin["max"] + 1e-12


def test_value_decrease_is_the_cost_change_plus_the_cost_paid():
    run = unicycle_mpc.stabilize([0.0, 1.0, math.pi / 2], t_final=2.0, jit=False)
    residual = stability.value_decrease(run)
    expected = run.predicted_costs[1:] - run.predicted_costs[:-1] + run.interval_costs[:-1]
    np.testing.assert_allclose(residual, expected)
    # far from Sigma the cost falls by at least what the loop paid (SC5a holds outside Sigma)
    assert np.all(residual[:5] < 1e-3)
    with pytest.raises(ValueError, match="result"):
        stability.value_decrease(object())


def test_sc5b_fails_on_the_heading_boundary_between_the_ball_and_0_4_over_pi():
    # da/dt = -g a + v sin(a) / r > 0 on a = tol for r < v sin(tol) / (g tol) ~ 0.4 / pi
    for r, leaves in ((0.08, True), (0.2, False)):
        x, y = r, 0.0
        q = (x, y, feedback.heading_to_origin(x, y) + 0.1)
        assert (stability.invariance_violation(q, THESIS) > 1e-9) is leaves


def test_k_aux_reaches_s_within_the_horizon_by_turning_on_the_spot():
    rng = np.random.default_rng(2)
    for q in rng.uniform(-2, 2, (50, 3)):
        assert stability.reach_time(q, THESIS) <= math.pi + 1e-2


def test_prebuilt_optimizer_refuses_contradicting_options():
    optimizer = unicycle_mpc.stabilizer()
    with pytest.raises(ValueError, match="delta"):
        unicycle_mpc.stabilize([0.0, 1.0, 0.0], 1.0, delta=0.2, optimizer=optimizer)
    with pytest.raises(ValueError, match="design"):
        unicycle_mpc.stabilize([0.0, 1.0, 0.0], 1.0, design=BOOK, optimizer=optimizer)
    run = unicycle_mpc.stabilize([0.0, 1.0, 0.0], 0.2, delta=0.1, optimizer=optimizer)  # consistent
    assert len(run.t) == 3


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: unicycle_mpc.stabilize([0.0, 1.0], 1.0), "q0"),
    (lambda: unicycle_mpc.stabilize([0.0, 1.0, np.inf], 1.0), "q0"),
    (lambda: unicycle_mpc.stabilize([0.0, 1.0, 0.0], 1.0, delta=-0.1), "delta"),
    (lambda: unicycle_mpc.stabilize([0.0, 1.0, 0.0], 1.0, Tc=4.0, Tp=3.2), "Tc"),
    (lambda: unicycle_mpc.StabilizingDesign(terminal_weight=-1.0), "terminal_weight"),
    (lambda: unicycle_mpc.StabilizingDesign(heading_tolerance=0.0), "heading_tolerance"),
    (lambda: unicycle_mpc.StabilizingDesign(corner=-1.0), "corner"),
    (lambda: stability.sample_terminal_set(0), "count"),
    (lambda: stability.sc5a_margin([0.0, 1.0]), "q"),
    (lambda: stability.check_conditions("thesis"), "design"),
])
def test_bad_input_names_the_argument(call, argument):
    with pytest.raises(ValueError, match=argument):
        call()


def test_suboptimality_index_without_overshoot_and_its_limits():
    # C = 1 (no overshoot), N = 2: alpha = 1 - sigma^2
    assert stability.suboptimality_index(1.0, 0.3, 2) == pytest.approx(1 - 0.09, rel=1e-12)
    # longer horizons certify more, and alpha tends to 1
    values = [stability.suboptimality_index(2.0, 0.8, N) for N in (5, 20, 80, 200)]
    assert values == sorted(values) and values[0] < 0 < values[-1] < 1
    for bad in ({"C": 0.5}, {"sigma": 1.0}, {"N": 1}):
        arguments = {"C": 2.0, "sigma": 0.8, "N": 5} | bad
        with pytest.raises(ValueError, match=next(iter(bad))):
            stability.suboptimality_index(**arguments)


def test_stage_cost_ratios_of_a_contraction_are_geometric():
    def interval(x, u):
        return 0.5 * np.asarray(x), float(np.asarray(x)[0] ** 2 + np.asarray(u)[0] ** 2)

    ratios = stability.stage_cost_ratios(interval, lambda x: np.zeros(1), [[1.0], [-2.0]], 6,
                                         u_min=(-1.0,), u_max=(1.0,))
    np.testing.assert_allclose(ratios, 0.25 ** np.arange(6), rtol=1e-9)
    sigmas, C = stability.exponential_controllability(ratios, sigmas=[0.25, 0.5])
    np.testing.assert_allclose(C, [1.0, 1.0])
    assert stability.certified_index(ratios, 4, sigmas=[0.25]) == pytest.approx(
        stability.suboptimality_index(1.0, 0.25, 4))
    with pytest.raises(ValueError, match="l\\*"):
        stability.stage_cost_ratios(interval, lambda x: np.zeros(1), [[0.0]], 3, (-1.0,), (1.0,))


# Starts 10 and 21 of chapter 6's 56, where the unguarded solver returns a plan costlier than
# the candidate (a worse local minimum).
_CHAPTER_6_STARTS = [np.array([r * np.cos(a), r * np.sin(a), h]) for r in (1.0, 2.0)
                     for a in np.linspace(0, 2 * np.pi, 7, endpoint=False)
                     for h in np.linspace(-np.pi, np.pi, 4, endpoint=False) + 0.2]
_WORSE_LOCAL_MINIMUM = [_CHAPTER_6_STARTS[10], _CHAPTER_6_STARTS[21]]


def test_the_safeguard_keeps_the_candidate_and_the_decrease_inequality_holds():
    bound = 0.1 * stability.target_margin(BOOK, radii=21, headings=21, directions=8)["max"]
    guarded = unicycle_mpc.stabilizer(design=BOOK, safeguard=True, jit=False)
    plain = unicycle_mpc.stabilizer(design=BOOK, jit=False)
    sigma = feedback.TargetSet()
    worst_plain = []
    for q0 in _WORSE_LOCAL_MINIMUM:
        run = unicycle_mpc.stabilize(q0, t_final=20.0, optimizer=guarded, stop=sigma.contains)
        assert sigma.contains(run.q[-1])
        assert np.nanmax(stability.value_decrease(run)) <= bound + mpc.FATROP_CONSTRAINT_TOLERANCE
        kept = [s for s in run.statuses if s.startswith("candidate")]
        assert kept                               # the safeguard acted
        assert np.all(np.abs(run.u) <= 1.0 + 1e-9)
        unguarded = unicycle_mpc.stabilize(q0, t_final=20.0, optimizer=plain, stop=sigma.contains)
        worst_plain.append(np.nanmax(stability.value_decrease(unguarded)) - bound)
    # without it the solver lands in a worse local minimum on at least one of them
    assert max(worst_plain) > 1e-3


def test_a_candidate_law_needs_a_full_control_horizon_and_a_terminal_set():
    from thesislib import models
    with pytest.raises(ValueError, match="candidate_law"):
        mpc.SampledDataMPC(models.double_integrator, mpc.quadratic_cost(np.eye(2), np.eye(1)),
                           delta=0.1, Tp=1.0, u_min=(-1.0,), u_max=(1.0,), jit=False,
                           candidate_law=lambda q: np.zeros(1))
    with pytest.raises(ValueError, match="safeguard"):
        unicycle_mpc.stabilizer(safeguard="yes")
