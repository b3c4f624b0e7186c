"""Issue 29, the small helpers: no hang, scale-free geometry, a clear error or a correct answer.

Every test below is one reproducer of the issue's second adversarial pass (its words in the test's
name or docstring), run against the fixed library; the property tests after them draw the same
inputs around each fix (the seeded Hypothesis profile of ``conftest.py``).  The closed-loop part
of the issue (bounds at the plant, fallbacks, shapes between parts) is tested elsewhere.
"""

import math
import re

import casadi as ca
import matplotlib.pyplot as plt
import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from thesislib import (
    explicit,
    feedback,
    geometry,
    lie,
    lqr,
    models,
    nlp,
    ocp,
    plotting,
    reorg,
    stability,
    tracking,
    unicycle_mpc,
)
from thesislib.book import examples, studies
from thesislib.obstacles import Disc, Rectangle

x, y, z = sp.symbols("x y z", real=True)


def exact_arc(q0, v, w, t):
    """The unicycle's arc in arithmetic of 30 digits more than ``w`` has leading zeros (the
    difference of sines loses that many), an independent reference."""
    digits = 30 + (max(0, -math.floor(math.log10(abs(w)))) if w else 0)
    with mpmath.workdps(digits):
        x0, y0, th0 = (mpmath.mpf(float(c)) for c in q0)
        v, w, t = mpmath.mpf(v), mpmath.mpf(w), mpmath.mpf(t)
        if w == 0:
            return float(x0 + v * t * mpmath.cos(th0)), float(y0 + v * t * mpmath.sin(th0))
        return (float(x0 + v / w * (mpmath.sin(th0 + w * t) - mpmath.sin(th0))),
                float(y0 - v / w * (mpmath.cos(th0 + w * t) - mpmath.cos(th0))))


# ---------------------------------------------------------------------------------------------
# Item 7: hangs.  Every loop driven by an argument has a bound and a clear error past it.
# ---------------------------------------------------------------------------------------------


def test_reach_time_with_a_dt_that_stops_t_from_growing_is_refused():
    """``stability.reach_time([1.0, 1.0, 0.0], dt=1e-300)`` hung: t + dt == t."""
    with pytest.raises(ValueError, match=r"dt=1e-300 must be at least t_max / 1e\+06"):
        stability.reach_time([1.0, 1.0, 0.0], dt=1e-300)
    # the bound is on the number of steps, not on dt alone: the same dt with a tiny t_max runs
    assert stability.reach_time([1.0, 1.0, 0.0], dt=1e-300, t_max=1e-297) == math.inf
    # an ordinary call still answers (turning at 1 rad/s, S is entered within pi s)
    assert 0.0 < stability.reach_time([1.0, 1.0, 0.0]) <= math.pi


def test_sample_terminal_set_rejection_loop_has_a_draw_limit():
    """``sample_terminal_set(5, design=StabilizingDesign(target=TargetSet(radius=10.0,
    heading=4.0)), radius_max=3.0)`` hung: Sigma covers every drawn state, none is accepted."""
    design = unicycle_mpc.StabilizingDesign(target=feedback.TargetSet(radius=10.0, heading=4.0))
    with pytest.raises(ValueError, match=r"5000 draws found 0 of the count=5 states"):
        stability.sample_terminal_set(5, design=design, radius_max=3.0)
    states = stability.sample_terminal_set(5)          # the thesis' design: S outside Sigma
    assert states.shape == (5, 3)


def test_boundary_states_rejection_loop_has_a_draw_limit():
    """The same rejection loop in ``boundary_states``: a bound, and the message says so."""
    assert stability.boundary_states(4).shape == (4, 3)
    # with a zero heading tolerance S is (almost) never hit by the boundary family: the draws
    # still end, with an answer or with the message
    design = unicycle_mpc.StabilizingDesign(heading_tolerance=1e-300)
    try:
        states = stability.boundary_states(3, design=design)
    except ValueError as error:
        assert "draws found" in str(error)
    else:
        assert states.shape == (3, 3)


def test_random_obstacle_scene_with_keep_clear_10_is_refused_not_hung():
    """``studies.random_obstacle_scene(np.random.default_rng(0), keep_clear=10.0)`` hung: no
    disc between a start 1.5-2.5 m from the goal can keep 10 m from both."""
    with pytest.raises(ValueError, match=r"1000 draws placed no static disc keep_clear=10.0"):
        studies.random_obstacle_scene(np.random.default_rng(0), keep_clear=10.0)
    with pytest.raises(ValueError, match="moving disc"):
        studies.random_obstacle_scene(np.random.default_rng(0), n_static=0, keep_clear=10.0)
    scene = studies.random_obstacle_scene(np.random.default_rng(0))
    assert len(scene.obstacles) == 3
    assert all(d.distance(scene.q0, 0.0) > 0.3 for d in scene.obstacles)


def test_simulations_and_the_sampled_dog_refuse_a_step_count_that_would_look_like_a_hang():
    """The same rule for the ``for`` loops whose length an argument sets (found by the grep of
    this issue): a run of more than 1e7 steps or samples is refused, not started."""
    # (the library's one horizon check, steps_of, refuses it before the loop's own bound)
    with pytest.raises(ValueError, match=r"1e\+09 (steps|intervals).* 1e\+07"):
        models.simulate_feedback(models.unicycle, [0, 0, 0], lambda t, q: [0.0, 0.0], 1.0, 1e-9)
    with pytest.raises(ValueError, match=r"len\(controls\) \* substeps = 1e\+12 steps"):
        models.simulate(models.unicycle, [0, 0, 0], [[1.0, 0.0]], 0.1, substeps=10**12)
    with pytest.raises(ValueError, match="samples is more than 1e7"):
        examples.dog_sampled(1e-300)
    assert models.simulate(models.unicycle, [0, 0, 0], [[1.0, 0.0]], 0.1).q.shape == (2, 3)
    assert examples.dog_sampled(0.1).t[-1] == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# Also unsafe on degenerate input: thin walls, overflowing and underflowing squares.
# ---------------------------------------------------------------------------------------------


def test_obstacle_path_is_not_straight_through_a_wall_1e_13_m_thick():
    """``reorg.obstacle_path`` returned ``straight=True`` through a wall 1e-13 m thick."""
    wall = Rectangle(1.0, 1.0 + 1e-13, -1.0, 1.0)
    path = reorg.obstacle_path((0.0, 0.0), (2.0, 0.0), wall)
    assert not path.straight
    assert not reorg.motion_meets(path.pieces, (wall,))


def test_obstacle_path_is_not_straight_through_a_1_um_wall_on_a_2000_km_segment():
    """... and through a 1 um wall on a 2 000 km segment (a threshold on the fraction of the
    segment: 5e-13 of it)."""
    wall = Rectangle(1e6, 1e6 + 1e-6, -1.0, 1.0)
    path = reorg.obstacle_path((0.0, 0.0), (2e6, 0.0), wall)
    assert not path.straight
    assert not reorg.motion_meets(path.pieces, (wall,))


def test_obstacle_path_that_touches_a_corner_goes_around():
    """The closed rectangle is the obstacle (as in ``Obstacle.meets``): a touch is a hit."""
    block = Rectangle(1.0, 3.0, -3.0, 1.0)
    path = reorg.obstacle_path((0.0, 0.0), (2.0, 2.0), block)
    assert not path.straight
    assert not reorg.motion_meets(path.pieces, (block,))
    assert reorg.obstacle_path((0.0, 0.0), (2.0, 5.0), block).straight     # a clear miss


def test_vehicles_2e154_apart_with_separation_1e160_get_no_optimal_plan():
    """Vehicles 2e154 apart with separation 1e160 got an "optimal" MILP plan: the squared
    distances overflow to inf.  Refused, naming the argument and the representable range."""
    starts, targets = [[0.0, 0.0], [2e154, 0.0]], [[0.0, 3e160], [2e154, 3e160]]
    with pytest.raises(ValueError, match=r"starts must be of magnitude at most 1e\+100 "
                                         r"\(squares must neither overflow.*got 2e\+154"):
        reorg.reorganize(starts, targets, separation=1e160, method="milp")


@pytest.mark.parametrize(("scale", "message"), [
    (1e200, "starts must be of magnitude at most 1e"),
    (1e-170, "separation must be 0 or of magnitude between 1e-100 and 1e"),
])
@pytest.mark.parametrize("method", ["dp", "milp"])
def test_coordinates_1e200_or_1e_170_are_refused_not_called_infeasible(scale, message, method):
    """Coordinates of 1e200 or 1e-170 made feasible problems "infeasible"."""
    starts = np.array([[0.0, 0.0], [1.0, 0.0]]) * scale
    targets = np.array([[0.0, 1.0], [1.0, 1.0]]) * scale
    with pytest.raises(ValueError, match=message):
        reorg.reorganize(starts, targets, separation=0.5 * scale, method=method)
    if scale < 1:           # without a separation, the distances themselves are refused
        with pytest.raises(ValueError, match="the distances from starts to targets must be 0 "
                                             "or of magnitude at least 1e-100"):
            reorg.reorganize(starts, targets, method=method)


def test_a_tiny_coordinate_among_ordinary_ones_is_fine():
    """Only lengths are refused below 1e-100: a coordinate of 1e-244 is a position like 0."""
    result = reorg.reorganize([[1e-244, 0.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]],
                              separation=0.5, method="milp")
    assert result.feasible and result.time == pytest.approx(1.0)


@pytest.mark.parametrize("scale", [1e15, 1e50, 1e100, 1e-20, 1e-100])
def test_milp_solves_the_swap_at_any_representable_scale(scale):
    """Inside the range the MILP answers as at unit scale: HiGHS used to call coefficients of
    1e15 and above infeasible (its costs are now scaled by a power of two)."""
    starts = np.array([[0.0, 0.0], [1.0, 0.0]]) * scale
    targets = np.array([[0.0, 1.0], [1.0, 1.0]]) * scale
    separation = 0.5 * scale if scale * 0.5 >= 1e-100 else None
    for method in ("milp", "dp"):
        result = reorg.reorganize(starts, targets, separation=separation, method=method)
        assert result.feasible and result.assignment == (0, 1)
        assert result.time == pytest.approx(scale, rel=1e-12)


@pytest.mark.parametrize("argument", ["separation", "speeds", "obstacles"])
def test_reorganize_refuses_unrepresentable_separation_speed_and_obstacle(argument):
    values = {"separation": {"separation": 1e-120}, "speeds": {"speeds": (1e120,)},
              "obstacles": {"obstacles": [(0.2, 0.4, 1e150, 2e150)]}}[argument]
    with pytest.raises(ValueError, match=f"{argument} must be (0 or )?of magnitude"):
        reorg.reorganize([[0.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]], **values)


# ---------------------------------------------------------------------------------------------
# Low severity: a clear error or a correct answer.
# ---------------------------------------------------------------------------------------------


def test_wrap_angle_just_above_pi_is_pi_not_minus_pi():
    """``wrap_angle(np.nextafter(pi, 4))`` returned -pi, outside the documented (-pi, pi]."""
    above = np.nextafter(np.pi, 4)
    assert geometry.wrap_angle(above) == np.pi
    assert geometry.wrap_angle(np.array([above, -np.pi, 3 * np.pi])).tolist() == [np.pi] * 3
    assert models.unicycle.wrap([0.0, 0.0, above])[2] == np.pi        # the model's own wrap


def test_heading_to_origin_from_1_0_is_pi_not_minus_pi():
    """``heading_to_origin(1, 0)`` returned -pi: ``arctan2(-0.0, -1)``."""
    assert feedback.heading_to_origin(1, 0) == np.pi
    assert feedback.heading_to_origin(np.array([1.0, 2.0]), np.array([0.0, -0.0])).tolist() == \
        [np.pi, np.pi]
    assert feedback.heading_to_origin(0, 0) == 0.0


def test_heading_to_origin_refuses_inf():
    """``heading_to_origin(inf, 0)`` was accepted without a word (and returned -pi)."""
    with pytest.raises(ValueError, match="x must be finite"):
        feedback.heading_to_origin(np.inf, 0)
    with pytest.raises(ValueError, match="y must be finite"):
        feedback.heading_to_origin(0, np.nan)


def test_heading_to_a_point_from_itself_is_refused():
    """``heading_to(p, p)`` returned 0."""
    with pytest.raises(ValueError, match="origin and target must differ"):
        geometry.heading_to((1.0, 2.0), (1.0, 2.0))
    assert geometry.heading_to((1.0, 0.0), (0.0, -0.0)) == np.pi      # not -pi either


def test_closest_point_refuses_a_nan_path_and_a_partly_nan_path():
    """NaN accepted by ``closest_point`` (NaN path, partly NaN path: argmin over NaN)."""
    with pytest.raises(ValueError, match="path.*NaN or infinite at tau = 0"):
        geometry.closest_point(lambda s: np.vstack([s * np.nan, s]), (0, 0), (0, 1))
    with pytest.raises(ValueError, match=r"1000 of 2001 samples"):
        geometry.closest_point(lambda s: np.vstack([np.where(s < 0.5, np.nan, s), s]),
                               (0, 0), (0, 1))
    line = geometry.closest_point(lambda s: np.vstack([s, 1.0 + 0 * s]), (0.3, 0.0), (0, 1))
    assert line.tau == pytest.approx(0.3, abs=1e-6) and line.distance == pytest.approx(1.0)


def test_disc_distance_refuses_nan():
    """``Disc.distance`` accepted NaN points and times."""
    disc = Disc((0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="points must be finite"):
        disc.distance((np.nan, 0.0))
    with pytest.raises(ValueError, match="t must be finite"):
        disc.distance((1.0, 0.0), np.nan)
    with pytest.raises(ValueError, match="points must have shape"):
        disc.distance([1.0])
    assert float(disc.distance((3.0, 4.0, 0.5))) == 4.0


def test_unicycle_exact_refuses_a_nan_or_infinite_time():
    """``unicycle_exact`` accepted NaN and inf in ``t``."""
    for bad in ([np.nan], [np.inf]):
        with pytest.raises(ValueError, match="t must be finite"):
            models.unicycle_exact((0, 0, 0), 1.0, 1.0, bad)
    with pytest.raises(ValueError, match=r"t must have shape \(K,\)"):
        models.unicycle_exact((0, 0, 0), 1.0, 1.0, np.zeros((2, 2)))


def test_unicycle_exact_keeps_a_10_m_arc_exact_for_w_near_2e_12():
    """``unicycle_exact`` lost 1.6e-5 m on a 10 m arc for w ~ 2e-12 (cancellation)."""
    for w in (2e-12, 1.5e-12, 1e-9, 1e-6, 9.99e-4, 1e-3, 0.5):
        q = models.unicycle_exact((0.0, 0.0, 1.0), 1.0, w, [10.0])[0]
        reference = exact_arc((0.0, 0.0, 1.0), 1.0, w, 10.0)
        assert np.max(np.abs(q[:2] - reference)) < 1e-13, w


def test_lqr_cost_refuses_nan_and_a_state_of_the_wrong_size():
    """NaN accepted by ``lqr_cost``; a wrong size surfaced as a NumPy matmul error."""
    with pytest.raises(ValueError, match="q0 must be finite"):
        lqr.lqr_cost(np.eye(2), [np.nan, 0.0])
    with pytest.raises(ValueError, match=r"q0 must have shape \(2,\)"):
        lqr.lqr_cost(np.eye(2), [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="P0 must be a square matrix"):
        lqr.lqr_cost(np.ones((2, 3)), [1.0, 0.0])
    assert lqr.lqr_cost([[2.0, 0.0], [0.0, 4.0]], [1.0, 1.0]) == 3.0


def test_terminal_cost_refuses_nan():
    """NaN accepted by ``ocp.terminal_cost``."""
    with pytest.raises(ValueError, match="q must be finite"):
        ocp.terminal_cost([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="q must be finite"):
        ocp.running_cost([0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="smoothing"):
        ocp.terminal_cost([1.0, 0.0, 0.0], smoothing=-1.0)
    assert ocp.terminal_cost([3.0, 4.0, 0.0]) == pytest.approx(125.0 / 3)
    symbolic = ocp.terminal_cost(ca.SX.sym("q", 3), ca)          # CasADi symbols still pass
    assert isinstance(symbolic, ca.SX)


def test_nearest_region_refuses_nan():
    """NaN accepted by ``nearest_region`` (argmin over NaN violations)."""
    qp = explicit.condensed_qp([[1.0, 1.0], [0.0, 1.0]], [[0.0], [1.0]], np.eye(2), np.eye(1),
                               2, u_min=-1.0, u_max=1.0)
    law = explicit.solve_explicit(qp, [-3.0, -3.0], [3.0, 3.0])
    with pytest.raises(ValueError, match="q must be finite"):
        law.nearest_region([np.nan, 0.0])
    inside = law.locate([0.5, 0.1])
    assert law.nearest_region([0.5, 0.1]) == inside


def test_flat_inputs_and_error_dynamics_refuse_nan():
    """NaN accepted by ``flat_inputs`` and ``error_dynamics``."""
    with pytest.raises(ValueError, match="x_ddot must be finite"):
        tracking.flat_inputs(1.0, 0.0, np.nan, 0.0)
    with pytest.raises(ValueError, match="must broadcast together"):
        tracking.flat_inputs([1.0, 1.0], 0.0, [0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="v must be a finite number"):
        tracking.error_dynamics([0.0, 0.0, 0.0], np.nan, 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="w_d must be a finite number"):
        tracking.error_dynamics([0.0, 0.0, 0.0], 1.0, 0.0, 1.0, np.inf)
    v, w = tracking.flat_inputs(2.0, 0.0, 0.0, 4.0)
    assert (v, w) == (2.0, 2.0)


def test_kinematic_model_refuses_angles_true_and_duplicate_state_names():
    """``KinematicModel(angles=(True,))`` and duplicate state names were accepted."""
    def rhs(q, u, ops):
        return [u[0], u[0]]

    with pytest.raises(ValueError, match="angles must be indices of states.*not booleans"):
        models.KinematicModel("a", ("x", "y"), ("u",), rhs, angles=(True,))
    with pytest.raises(ValueError, match="state_names must not repeat a name"):
        models.KinematicModel("a", ("x", "x"), ("u",), rhs)
    with pytest.raises(ValueError, match="control_names must not repeat a name"):
        models.KinematicModel("a", ("x", "y"), ("u", "u"), rhs)
    with pytest.raises(ValueError, match="state_names and control_names must differ"):
        models.KinematicModel("a", ("x", "u"), ("u",), rhs)
    assert models.KinematicModel("a", ("x", "y"), ("u",), rhs, angles=(1,)).angles == (1,)


def test_kinematic_model_refuses_an_rhs_of_the_wrong_length():
    """An rhs of the wrong length surfaced as NumPy broadcasting later."""
    model = models.KinematicModel("short", ("x", "y"), ("u",), lambda q, u, ops: [u[0]])
    for evaluate in (lambda: model.f([0.0, 0.0], [1.0]),
                     lambda: model.f_casadi(ca.SX.sym("q", 2), ca.SX.sym("u", 1)),
                     lambda: model.f_sympy()):
        with pytest.raises(ValueError, match=r"rhs of model 'short' returned 1 components; "
                                             r"the model has 2 states \('x', 'y'\)"):
            evaluate()


def test_pfaffian_integrable_and_exact_potential_take_the_lists_their_docstrings_allow():
    """``pfaffian_integrable`` and ``exact_potential`` refused the lists their docstrings
    allow ("sequence of sympy.Expr")."""
    assert lie.pfaffian_integrable([y, -x, 1], [x, y, z]) is False      # contact form
    assert lie.pfaffian_integrable((2 * x, 2 * y, 1), [x, y, z]) is True
    assert sp.simplify(lie.exact_potential([2 * x, 2 * y], [x, y]) - (x**2 + y**2)) == 0
    assert lie.exact_potential([y, -x], [x, y]) is None
    with pytest.raises(ValueError, match="a must have shape"):
        lie.pfaffian_integrable([x, y], [x, y, z])
    with pytest.raises(ValueError, match="sequence of SymPy expressions"):
        lie.pfaffian_integrable([x, object(), 1], [x, y, z])


def test_disk_reconfiguration_to_the_same_pose_and_all_zero_segments_stay_at_rest():
    """``disk_reconfiguration(q, q)`` and all-zero ``run_segments`` raised "need at least one
    array to concatenate"."""
    q = (0.5, -1.0, 0.3)
    still = examples.disk_reconfiguration(q, q)
    np.testing.assert_array_equal(still.q, [q])
    np.testing.assert_array_equal(still.t, [0.0])
    np.testing.assert_array_equal(still.u, [[0.0, 0.0]])
    rest = examples.run_segments(q, [examples.Segment(1.0, 0.0, 0.0)] * 3)
    np.testing.assert_array_equal(rest.final, q)
    turn = examples.disk_reconfiguration(q, (0.5, -1.0, 0.3 + 1.0))    # a turn on the spot
    np.testing.assert_allclose(turn.final, (0.5, -1.0, 1.3), atol=1e-12)


def test_generic_rank_of_fields_1e_12_apart_is_2():
    """``generic_rank`` of fields 1e-12 apart said 1."""
    assert lie.generic_rank([sp.Matrix([1, 0]), sp.Matrix([1, 1e-12])], [x, y]) == 2
    assert lie.generic_rank([sp.Matrix([1, 0]), sp.Matrix([2, 0])], [x, y]) == 1
    # rounding noise is not rank: cos^2 + sin^2 - 1 vanishes identically
    noisy = sp.Matrix([sp.cos(x) ** 2 + sp.sin(x) ** 2 - 1 + 1, 0])
    assert lie.generic_rank([sp.Matrix([1, 0]), noisy], [x, y]) == 1


def test_simulate_lqr_with_decreasing_t_is_refused():
    """``simulate_lqr`` with decreasing t returned a negative cost."""
    with pytest.raises(ValueError, match="t must hold at least two strictly increasing times"):
        lqr.simulate_lqr([[0.0]], [[1.0]], [[1.0]], [[1.0]], [1.0], [1.0, 0.0], [[1.0]])
    with pytest.raises(ValueError, match=r"gains must have shape"):
        lqr.simulate_lqr([[0.0]], [[1.0]], [[1.0]], [[1.0]], [1.0], [0.0, 1.0], [[1.0, 2.0]])
    _, cost = lqr.simulate_lqr([[0.0]], [[1.0]], [[1.0]], [[1.0]], [1.0], [0.0, 50.0], [[1.0]])
    assert cost == pytest.approx(0.5, rel=1e-6)       # P = 1 for x' = u, q = r = 1: q0^2 / 2


def test_zero_order_hold_with_h_1000_is_refused_not_inf():
    """``zero_order_hold(h=1000)`` returned inf."""
    with pytest.raises(ValueError, match="h=1000.0 is too long for A: e\\^\\(A h\\) overflows"):
        lqr.zero_order_hold([[1.0]], [[1.0]], 1000)
    Ad, Bd = lqr.zero_order_hold([[-1.0]], [[1.0]], 1000)      # a stable A: fine
    assert Ad[0, 0] == 0.0 and Bd[0, 0] == pytest.approx(1.0)


def test_flat_cubic_path_at_a_cusp_is_refused_not_w_6_5e16():
    """``flat_cubic_path`` returned w = 6.5e16 at a cusp."""
    with pytest.raises(ValueError, match="has a cusp"):
        examples.flat_cubic_path((0.0, 0.0, 0.0), (0.0, 0.0, -np.pi), k=3.0)
    plan = examples.flat_cubic_path((0.0, 0.0, 0.0), (1.0, 1.0, 0.0))
    assert np.all(np.isfinite(plan.w)) and np.min(plan.v) > 0


def test_condensed_qp_with_n_6000_is_refused_before_exhausting_memory():
    """``condensed_qp`` with N = 6000 exhausted memory without a size guard."""
    with pytest.raises(ValueError, match=r"N=6000 steps make dense matrices.*use N <= 2896"):
        explicit.condensed_qp(np.eye(2), [[0.0], [1.0]], np.eye(2), np.eye(1), 6000)
    assert explicit.condensed_qp(np.eye(2), [[0.0], [1.0]], np.eye(2), np.eye(1), 50).N == 50


def test_decode_and_encode_sequence_refuse_out_of_range_values():
    """``decode_sequence``/``encode_sequence`` accepted out-of-range values."""
    with pytest.raises(ValueError, match=r"value must be below base \*\* length = 3\*\*2 = 9"):
        reorg.decode_sequence(100, 2, 3)
    with pytest.raises(ValueError, match="below base"):
        reorg.decode_sequence(5, 2, 1)
    with pytest.raises(ValueError, match="below base"):
        reorg.decode_sequence(2**4000, 3, 2)              # decided without computing 2**4000
    with pytest.raises(ValueError, match=r"digits must lie in range\(3\)"):
        reorg.encode_sequence([1, 3], 3)
    with pytest.raises(ValueError, match="digits must be a sequence"):
        reorg.encode_sequence(5, 3)
    with pytest.raises(ValueError, match="base must be a positive integer"):
        reorg.encode_sequence([0], 0)
    # base 1 is the DP's numeral of a single speed: every digit 0
    assert reorg.encode_sequence([0, 0], 1) == 0 and reorg.decode_sequence(0, 2, 1) == [0, 0]


def test_nlp_constraints_between_2_and_1_is_refused_when_added():
    """``NLPConstraints.between(expr, 2, 1)`` was accepted until solve time."""
    constraints = nlp.NLPConstraints()
    expression = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="entry 0 has lower = 2 and upper = 1"):
        constraints.between(expression, 2, 1)
    with pytest.raises(ValueError, match="entry 1 has lower"):
        constraints.between(expression, [0.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="lower must not contain NaN"):
        constraints.between(expression, np.nan, 1.0)
    with pytest.raises(ValueError, match="upper must be a scalar or one bound per entry"):
        constraints.between(expression, 0.0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="upper = -inf"):
        constraints.at_most(expression, -np.inf)
    assert constraints.g.shape == (0, 1)                 # nothing was added by the refusals
    constraints.between(expression, -1.0, [1.0, np.inf])
    assert constraints.lbg.tolist() == [-1.0, -1.0] and constraints.ubg.tolist() == [1.0, np.inf]


def test_care_and_sampled_data_lqr_on_a_non_stabilisable_pair_say_so():
    """``care``/``sampled_data_lqr`` on a non-stabilisable pair raised a bare LinAlgError."""
    with pytest.raises(ValueError, match=r"\(A, B\) must be stabilisable: the mode with "
                                         r"eigenvalue 1\+0j"):
        lqr.care([[1.0]], [[0.0]], [[1.0]], [[1.0]])
    with pytest.raises(ValueError, match=r"\(Ad, Bd\) must be stabilisable"):
        lqr.sampled_data_lqr([[1.0]], [[0.0]], [[1.0]], [[1.0]], 0.1)
    # an uncontrollable but stable mode is stabilisable: both still answer
    P, K = lqr.care([[-1.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), [[1.0]])
    assert np.all(np.linalg.eigvals(np.array([[-1.0, 0.0], [0.0, 0.0]]) - np.array(
        [[0.0], [1.0]]) @ K).real < 0)
    K, _, _ = lqr.sampled_data_lqr([[-1.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2),
                                   [[1.0]], 0.1)
    assert K.shape == (1, 2)


def test_plot_path_of_zeros_5_is_a_clear_error():
    """``plot_path(ax, np.zeros(5))`` raised IndexError."""
    fig, ax = plt.subplots()
    with pytest.raises(ValueError, match=r"q must have shape \(K, >=2\), one state per row; "
                                         r"got shape \(5,\)"):
        plotting.plot_path(ax, np.zeros(5))
    lines = plotting.plot_path(ax, [[0.0, 0.0], [np.nan, np.nan], [1.0, 1.0]])   # a gap: fine
    assert len(lines) == 1
    plt.close(fig)


def test_plotting_helpers_check_their_arguments():
    """Plotting helpers without argument checks (negative radius, count 0, width 0, NaN
    poses, an infeasible plan drawn silently)."""
    fig, ax = plt.subplots()
    cases = [
        (lambda: plotting.draw_disk(ax, (0, 0, 0), radius=-1.0), "radius must be positive"),
        (lambda: plotting.glyphs_along(ax, np.zeros((5, 3)), count=0),
         "count must be a positive integer"),
        (lambda: plotting.new_figure(width=0), "width must be positive"),
        (lambda: plotting.new_figure(ncols=0), "ncols must be a positive integer"),
        (lambda: plotting.draw_unicycle(ax, (np.nan, 0.0, 0.0)), "q must be finite"),
        (lambda: plotting.draw_unicycle(ax, (0.0, 0.0)), "q must be a pose"),
        (lambda: plotting.draw_unicycle(ax, (0.0, 0.0, 0.0), size=0.0), "size must be positive"),
        (lambda: plotting.draw_car(ax, (0.0, 0.0, 0.0), wheelbase=0.0), "wheelbase must be"),
        (lambda: plotting.draw_car(ax, (0.0, 0.0, 0.0), phi=np.nan), "phi must be a finite"),
        (lambda: plotting.glyphs_along(ax, [[0.0, np.nan, 0.0]]), "q must be finite"),
        (lambda: plotting.glyphs_along(ax, np.zeros((3, 3)), drawer=3), "drawer must be"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match=message):
            call()
    infeasible = reorg.reorganize([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [0.0, 0.0]],
                                  separation=5.0, method="milp")
    assert not infeasible.feasible
    with pytest.raises(ValueError, match="result is an infeasible plan"):
        plotting.plot_reorganization(ax, infeasible, [[0.0, 0.0], [1.0, 0.0]],
                                     [[1.0, 0.0], [0.0, 0.0]])
    plan = reorg.reorganize([[0.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match=r"starts must have shape \(2, 2\)"):
        plotting.plot_reorganization(ax, plan, [[0.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]])
    plotting.plot_reorganization(ax, plan, [[0.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="count must be at least 2"):
        plotting.plot_motion(ax, plan.paths[0], count=1)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Property tests around the fixes.
# ---------------------------------------------------------------------------------------------

angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(angles)
def test_wrap_angle_lands_in_the_half_open_interval_and_keeps_the_direction(angle):
    for candidate in (angle, np.nextafter(angle, np.inf), np.nextafter(np.pi, 4.0)):
        wrapped = geometry.wrap_angle(candidate)
        assert -np.pi < wrapped <= np.pi
        assert math.cos(wrapped) == pytest.approx(math.cos(candidate), abs=1e-9)
        assert math.sin(wrapped) == pytest.approx(math.sin(candidate), abs=1e-9)


@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_heading_to_origin_lands_in_the_half_open_interval(px, py):
    phi = feedback.heading_to_origin(px, py)
    assert -np.pi < phi <= np.pi
    if math.hypot(px, py) > 1e-6:
        assert geometry.heading_to((px, py), (0.0, 0.0)) == pytest.approx(phi, abs=1e-12)


@given(st.floats(-1.0, 1.0), st.integers(-14, -1), st.floats(0.1, 20.0),
       st.floats(-math.pi, math.pi))
def test_unicycle_exact_agrees_with_a_40_digit_arc_for_small_turn_rates(mantissa, exponent, t,
                                                                        th0):
    w = mantissa * 10.0**exponent
    q = models.unicycle_exact((0.0, 0.0, th0), 1.0, w, [t])[0]
    assert np.max(np.abs(q[:2] - exact_arc((0.0, 0.0, th0), 1.0, w, t))) < 1e-13 * max(1.0, t)


@given(st.integers(-330, 330))
def test_reorganize_answers_at_every_scale_or_names_the_range(exponent):
    """Power-of-two scalings of one swap: the same allocation and a time scaled exactly, or
    (outside [1e-100, 1e100]) a ValueError that names the range; never "infeasible"."""
    scale = 2.0**exponent
    starts = np.array([[0.0, 0.0], [1.0, 0.0]]) * scale
    targets = np.array([[0.0, 1.0], [1.0, 1.0]]) * scale
    inside = 1e-100 <= 0.25 * scale and scale <= 1e100
    for method in ("milp", "dp"):
        try:
            result = reorg.reorganize(starts, targets, separation=0.25 * scale, method=method)
        except ValueError as error:
            assert not inside, error
            assert re.search(r"magnitude (between 1e-100 and|at most|at least) 1e", str(error))
            continue
        assert inside
        assert result.feasible and result.assignment == (0, 1)
        assert result.time == pytest.approx(scale, rel=1e-12)


@given(st.floats(1e-300, 1.0), st.floats(-0.9, 0.9))
def test_obstacle_path_never_crosses_a_wall_however_thin(width, height):
    wall = Rectangle(0.0, width, -1.0, 1.0)
    path = reorg.obstacle_path((-1.0, height), (1.0 + width, -height), wall)
    assert not path.straight
    assert not reorg.motion_meets(path.pieces, (wall,))


@given(st.lists(st.integers(0, 6), max_size=12), st.integers(1, 7))
def test_encode_and_decode_sequence_are_inverse_within_range(digits, base):
    digits = [d % base for d in digits]
    value = reorg.encode_sequence(digits, base)
    assert 0 <= value < base ** len(digits)
    assert reorg.decode_sequence(value, len(digits), base) == digits
    with pytest.raises(ValueError, match="below base"):
        reorg.decode_sequence(base ** len(digits), len(digits), base)


@given(st.floats(-1e6, 1e6), st.floats(0.0, 1e6, exclude_min=True))
def test_between_accepts_ordered_bounds_and_refuses_crossed_ones(lower, gap):
    constraints = nlp.NLPConstraints()
    constraints.between(ca.SX.sym("x"), lower, lower + gap)
    assert constraints.lbg.tolist() == [lower]
    if lower + gap > lower:
        with pytest.raises(ValueError, match="lower <= upper must be satisfiable"):
            constraints.between(ca.SX.sym("x"), lower + gap, lower)
