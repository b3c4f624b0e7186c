"""The sampled-data receding-horizon loop (4.2), for any vehicle model: a small package.

* ``thesislib.mpc.costs`` - :func:`quadratic_cost`, :func:`quadratic_terminal_cost`, the
  :class:`TerminalSet` protocol and :class:`BoxTerminalSet`; angle errors are wrapped on the
  states the model names as angles.
* ``thesislib.mpc.controller`` - :class:`SampledDataMPC`, problem (4.2) built once and
  solved by one of the NLP solvers of :mod:`thesislib.nlp`; :class:`Plan`, what a solve
  returns; :class:`Optimizer`, the protocol of every optimiser of the loop.
* ``thesislib.mpc.loop`` - :func:`run_mpc`, the closed loop with the plant simulated by
  its own integrator, and its :class:`MPCResult`; :class:`PlanFollower`, the rule at the plant
  (applied controls within the bounds); :class:`Recorder`.

The unicycle's designs of Chapters 5, 6 and 9 (:class:`~thesislib.unicycle_mpc.BangBangMPC`,
:func:`~thesislib.unicycle_mpc.stabilize`, ...) live in :mod:`thesislib.unicycle_mpc`, on top
of this package; the package itself imports no design.

Every user-supplied function follows one convention: laws and costs take ``ops``, the module
(``numpy`` or ``casadi``) to compute with, so that one definition serves the simulation and the
optimisation problem: ``law(q, ops)``, ``running_cost(q, u, ops)``, ``terminal_cost(q, ops)``
and ``state_constraint(q, ops) <= 0``.
"""

from .controller import (
    DEFAULT_TOLERANCES,
    FATROP_CONSTRAINT_TOLERANCE,
    Optimizer,
    Plan,
    SampledDataMPC,
    horizon_steps,
)
from .costs import BoxTerminalSet, TerminalSet, quadratic_cost, quadratic_terminal_cost
from .loop import MPCResult, PlanFollower, Recorder, control_bounds, run_mpc

__all__ = [
    "horizon_steps",
    "TerminalSet",
    "BoxTerminalSet",
    "quadratic_cost",
    "quadratic_terminal_cost",
    "Plan",
    "Optimizer",
    "MPCResult",
    "DEFAULT_TOLERANCES",
    "FATROP_CONSTRAINT_TOLERANCE",
    "SampledDataMPC",
    "PlanFollower",
    "control_bounds",
    "Recorder",
    "run_mpc",
]
