"""Every public entry point answers a value that is not a number with a ValueError.

A fuzzing pass found about fifty probes that raised ``TypeError``, ``OverflowError``,
``IndexError`` or ``AttributeError`` deep in NumPy, CasADi or a solver; each entry point below
is called with values that can never be valid for the argument probed, and must refuse them
with a ``ValueError``.  The module test files hold the reproducers of the review itself.
"""

import numpy as np
import pytest
import sympy as sp

from thesislib import explicit as ex
from thesislib import (
    feedback,
    geometry,
    lie,
    lqr,
    models,
    mpc,
    ocp,
    optimal,
    stability,
    tracking,
    unicycle_mpc,
)
from thesislib import formation as fm
from thesislib import pathfollow as pf
from thesislib import reorg as rg
from thesislib.obstacles import Disc

NEVER_NUMBERS = [None, np.nan, "a", 1j, [1, 2], True]
DIAMOND = fm.Formation.diamond()
x, y, t = sp.symbols("x y t", real=True)

ENTRY_POINTS = {
    "stabilize q0": lambda v: unicycle_mpc.stabilize(v, 0.2),
    "stabilize t_final": lambda v: unicycle_mpc.stabilize((0, 1, 0), v),
    "stabilize delta": lambda v: unicycle_mpc.stabilize((0, 1, 0), 0.2, delta=v),
    "SampledDataMPC Tp": lambda v: mpc.SampledDataMPC(models.unicycle, ocp.running_cost,
                                                      delta=0.1, Tp=v),
    "SampledDataMPC delta": lambda v: mpc.SampledDataMPC(models.unicycle, ocp.running_cost,
                                                         delta=v, Tp=1.0),
    "BangBangMPC Tc": lambda v: unicycle_mpc.BangBangMPC(Tc=v),
    "StabilizingDesign corner": lambda v: unicycle_mpc.StabilizingDesign(corner=v),
    "HeadingTerminalSet tolerance": lambda v: unicycle_mpc.HeadingTerminalSet(tolerance=v),
    "solve_direct N": lambda v: ocp.solve_direct("piecewise_constant", N=v),
    "solve_direct T": lambda v: ocp.solve_direct("piecewise_constant", T=v),
    "solve_direct q0": lambda v: ocp.solve_direct("piecewise_constant", v),
    "riccati_ode T": lambda v: lqr.riccati_ode(np.eye(2), [[0], [1]], np.eye(2), np.eye(1),
                                               np.eye(2), v),
    "care Q": lambda v: lqr.care(np.eye(2), [[0], [1]], v, np.eye(1)),
    "condensed_qp N": lambda v: ex.condensed_qp(np.eye(2), [[0], [1]], np.eye(2), np.eye(1), v),
    "condensed_qp u_max": lambda v: ex.condensed_qp(np.eye(2), [[0], [1]], np.eye(2), np.eye(1), 2,
                                                    u_max=v),
    "follow t_final": lambda v: pf.follow(pf.figure_eight(), (0, 0, 0), v, noise=False),
    "follow seed": lambda v: pf.follow(pf.figure_eight(), (0, 0, 0), 0.1, seed=v),
    "PathFollowingMPC horizon": lambda v: pf.PathFollowingMPC(pf.figure_eight(), horizon=v),
    "NoiseModel variances": lambda v: pf.NoiseModel(variances=v),
    "reorganize speeds": lambda v: rg.reorganize([[0, 0]], [[1, 1]], speeds=v),
    "reorganize starts": lambda v: rg.reorganize(v, [[1, 1]]),
    "closest_approach": lambda v: rg.closest_approach(v, v),
    "Motion.straight speed": lambda v: rg.Motion.straight((0, 0), (1, 1), v),
    "encode_sequence base": lambda v: rg.encode_sequence([0, 1], v),
    "set_bits": lambda v: rg.set_bits(v),
    "formation_laws design": lambda v: fm.formation_laws(DIAMOND, v),
    "simulate goal": lambda v: fm.simulate(DIAMOND, fm.scattered_placement(DIAMOND), v, 0.2),
    "simulate t_final": lambda v: fm.simulate(DIAMOND, fm.scattered_placement(DIAMOND), (1, 0, 0),
                                              v),
    "scattered_placement spread": lambda v: fm.scattered_placement(DIAMOND, spread=v),
    "FormationLayerDesign N": lambda v: fm.FormationLayerDesign(N=v),
    "TrajectoryLayerDesign share": lambda v: fm.TrajectoryLayerDesign(share=v),
    "Formation.v_shape": lambda v: fm.Formation.v_shape(v),
    "generic_rank samples": lambda v: lie.generic_rank([sp.Matrix([1, 0, 0])], [x, y, t], samples=v),
    "rank_at point": lambda v: lie.rank_at([sp.Matrix([1, 0, 0])], [x, y, t], v),
    "kalman_rank": lambda v: lie.kalman_rank(v, v),
    "models.simulate controls": lambda v: models.simulate(models.unicycle, (0, 0, 0), v, 0.1),
    "wrap_angle": lambda v: geometry.wrap_angle(v),
    "closest_point samples": lambda v: geometry.closest_point(lambda s: np.vstack([s, s]), (0, 0),
                                                              (0, 1), samples=v),
    "k_aux": lambda v: feedback.k_aux(v),
    "Disc centre": lambda v: Disc(v, 1.0),
    "Disc radius": lambda v: Disc((0, 0), v),
    "Disc velocity": lambda v: Disc((0, 0), 1.0, velocity=v),
    "stabilize margin": lambda v: unicycle_mpc.stabilize((0, 1, 0), 0.2, margin=v),
    "stabilizer obstacle_slots": lambda v: unicycle_mpc.stabilizer(obstacle_slots=v),
    "mismatched_unicycle": lambda v: models.mismatched_unicycle(v),
    "execute headings": lambda v: rg.execute(rg.reorganize([[0, 0]], [[1, 1]]), v),
    "execute dt": lambda v: rg.execute(rg.reorganize([[0, 0]], [[1, 1]]), [0.0], dt=v),
    "TargetSet radius": lambda v: feedback.TargetSet(radius=v),
    "KAuxParameters gain": lambda v: feedback.KAuxParameters(gain=v),
    "BangBangFeedback u_min": lambda v: feedback.BangBangFeedback(u_min=v),
    "tracking_error": lambda v: tracking.tracking_error(v, v),
    "min_time u_max": lambda v: optimal.min_time_double_integrator(0, 0.5, 2, v),
    "stability samples": lambda v: stability.check_conditions(samples=v, boundary=10),
    "invariance duration": lambda v: stability.invariance_violation((1, 0, np.pi), duration=v),
}


#: Where one of the probe values is a valid argument (None for "not given", a list for an array).
VALID = {"stabilize delta": [None], "stabilize margin": [None], "condensed_qp u_max": [None],
         "reorganize speeds": [[1, 2]], "set_bits": [[1, 2]], "wrap_angle": [[1, 2]],
         "Disc centre": [[1, 2]], "Disc velocity": [[1, 2]]}


@pytest.mark.parametrize("value", NEVER_NUMBERS, ids=repr)
@pytest.mark.parametrize("name", sorted(ENTRY_POINTS))
def test_a_value_that_is_not_a_number_is_refused_with_a_value_error(name, value):
    if any(value is v or value == v for v in VALID.get(name, [])):
        pytest.skip("a valid value for this argument")
    with pytest.raises(ValueError):
        ENTRY_POINTS[name](value)
