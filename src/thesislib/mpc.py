"""The sampled-data receding-horizon loop (4.2), for any vehicle model, and its optimisers.

At each sampling instant ``t_i = i delta`` the loop measures the plant, asks an *optimiser*
for an open-loop plan over the prediction horizon ``Tp``, applies the plan's first control on
``[t_i, t_i + delta)``, and simulates the plant with its own integrator (independent of the
optimiser's discretisation).  If a solve fails, the loop applies what remains of the last
successful plan, then the optimiser's fallback law, and records that it did.

The pieces:

* :class:`Optimizer` - the protocol :func:`run_mpc` (and the formation loop) rely on: a
  sampling time ``delta``, the ``model``, ``solve(t, q, previous) -> Plan``, a
  ``fallback_law(q)`` and the ``running_cost(q, u, ops)``.
* :class:`SampledDataMPC` - problem (4.2) for any :class:`~thesislib.models.KinematicModel`,
  transcribed by multiple shooting on the sampling grid, laid out stage by stage and built
  once in CasADi: free piecewise-constant controls on ``[t, t + Tc]``, a tail law on
  ``[t + Tc, t + Tp]``, running cost L, terminal cost W, terminal set S and state
  constraints, control bounds; solved by FATROP (default), IPOPT or an SQP method
  (:mod:`thesislib.nlp`).
* Small factories for the usual pieces: :func:`quadratic_cost`,
  :func:`quadratic_terminal_cost`, :class:`BoxTerminalSet` (and the unicycle's
  :class:`HeadingTerminalSet`).
* :class:`BangBangMPC` - the unicycle's bang-bang feedbacks (5.20)-(5.21), chosen by
  Nelder-Mead.
* :func:`stabilizer` and :func:`stabilize` - the unicycle's point-stabilising MPC of Section
  6.2 (:class:`StabilizingDesign`), the only place where the unicycle is a default.

Every user-supplied function follows one convention: laws and costs take ``ops``, the module
(``numpy`` or ``casadi``) to compute with, so that one definition serves the simulation and the
optimisation problem: ``law(q, ops)``, ``running_cost(q, u, ops)``, ``terminal_cost(q, ops)``
and ``state_constraint(q, ops) <= 0``.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from ._threads import single_threaded_call
from ._validate import (
    callable_or_none,
    check_law,
    law_output,
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
    steps_of,
)
from .feedback import (
    BangBangFeedback,
    KAuxParameters,
    TargetSet,
    k_aux_law,
    k_aux_scalar,
)
from .geometry import wrap_angle
from .models import KinematicModel, rk4_step, unicycle
from .nlp import NLPConstraints, NLPSolver, _BoundBuffer, can_compile, check_solver
from .obstacles import Disc
from .ocp import running_cost as thesis_running_cost
from .ocp import terminal_cost

#: The thesis' horizon T = pi / w_max = pi (5.4)/(6.7) rounded *up* to the sampling grid of
#: delta = 0.1 s, so that a half turn at w_max = 1 still fits in the horizon.
DEFAULT_TP = 3.2

__all__ = [
    "DEFAULT_TP",
    "horizon_steps",
    "TerminalSet",
    "BoxTerminalSet",
    "HeadingTerminalSet",
    "StabilizingDesign",
    "THESIS_DESIGN",
    "quadratic_cost",
    "quadratic_terminal_cost",
    "Plan",
    "Optimizer",
    "MPCResult",
    "DEFAULT_TOLERANCES",
    "FATROP_CONSTRAINT_TOLERANCE",
    "SampledDataMPC",
    "BangBangMPC",
    "SwitchingSearch",
    "PlanFollower",
    "control_bounds",
    "Recorder",
    "run_mpc",
    "stabilize",
    "stabilizer",
    "OBSTACLE_PARAMETERS",
    "obstacle_parameters",
]


def horizon_steps(delta: float, Tc: float, Tp: float) -> tuple[int, int]:
    """``(Nc, Np)`` with ``Tc = Nc delta`` and ``Tp = Np delta``; checks ``delta <= Tc <= Tp``.

    Parameters
    ----------
    delta, Tc, Tp : float
        Sampling time, control horizon and prediction horizon (s).

    Returns
    -------
    (int, int)
        The numbers of sampling intervals in the two horizons.

    Raises
    ------
    ValueError
        If a horizon is not a positive multiple of ``delta`` or ``Tc > Tp``.
    """
    delta = positive_number(delta, "delta")
    Tc, Tp = positive_number(Tc, "Tc"), positive_number(Tp, "Tp")
    if Tc > Tp + 1e-12:
        raise ValueError(f"Tc={Tc} must not exceed Tp={Tp}")
    Np = steps_of(Tp, delta, "Tp", "delta")
    return steps_of(Tc, delta, "Tc", "delta"), Np


# ---------------------------------------------------------------------------------------------
# Terminal sets and costs
# ---------------------------------------------------------------------------------------------


@runtime_checkable
class TerminalSet(Protocol):
    """What :class:`SampledDataMPC` needs of a terminal set S.

    ``constraint(q)`` is a CasADi expression (scalar or vector) that is ``<= 0`` exactly on S;
    ``violation(q)`` is zero in S and positive outside; ``contains(q)`` says whether ``q`` is in
    S.
    """

    def constraint(self, q):
        """A CasADi expression (scalar or vector) that is ``<= 0`` exactly on S.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
            State.

        Returns
        -------
        casadi.MX or casadi.SX
        """
        ...

    def violation(self, q) -> float:
        """Zero in S, positive outside.

        Parameters
        ----------
        q : array_like, shape (n,)
            State.

        Returns
        -------
        float
        """
        ...

    def contains(self, q) -> bool:
        """Whether ``q`` lies in S.

        Parameters
        ----------
        q : array_like, shape (n,)
            State.

        Returns
        -------
        bool
        """
        ...


@dataclass(frozen=True)
class BoxTerminalSet:
    """A box terminal set ``|q_i - centre_i| <= half_widths_i`` (``inf`` leaves a state free).

    Parameters
    ----------
    centre : sequence of float
        The centre of the box, one entry per state.
    half_widths : sequence of float
        Positive half-widths, ``inf`` for an unconstrained state.
    angles : tuple of int
        States that are angles: their difference to the centre is wrapped to ``(-pi, pi]``.
    """

    centre: tuple
    half_widths: tuple
    angles: tuple = ()

    def __post_init__(self):
        centre = real_array(self.centre, "centre", ndim=1)
        widths = real_array(self.half_widths, "half_widths", shape=(len(centre),), finite=False)
        if np.any(widths <= 0):
            raise ValueError(f"half_widths must be positive; got {self.half_widths}")
        object.__setattr__(self, "angles", _angle_indices(self.angles, len(centre)))
        object.__setattr__(self, "centre", tuple(centre.tolist()))
        object.__setattr__(self, "half_widths", tuple(widths.tolist()))

    def _offsets(self, q, ops):
        out = []
        for i, (c, w) in enumerate(zip(self.centre, self.half_widths, strict=True)):
            if math.isinf(w):
                continue
            d = q[i] - c
            if i in self.angles:
                d = ca.atan2(ca.sin(d), ca.cos(d)) if ops is ca else wrap_angle(float(d))
            out.append((d, w))
        return out

    def constraint(self, q):
        """``(d_i / w_i)^2 - 1 <= 0`` for every bounded state, ``d = q - centre``.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
            State.

        Returns
        -------
        casadi.MX or casadi.SX
            One entry per bounded state.
        """
        rows = [(d / w) ** 2 - 1 for d, w in self._offsets(q, ca)]
        return ca.vertcat(*rows) if rows else ca.DM.zeros(1)

    def violation(self, q) -> float:
        """The largest ``|d_i| - w_i`` over the bounded states (zero inside).

        Parameters
        ----------
        q : array_like, shape (n,)
            State; angles are wrapped before the test.

        Returns
        -------
        float

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        q = real_array(q, "q", shape=(len(self.centre),))
        worst = max((abs(d) - w for d, w in self._offsets(q, np)), default=0.0)
        return max(0.0, float(worst))

    def contains(self, q) -> bool:
        """Whether ``q`` lies in the box.

        Parameters
        ----------
        q : array_like, shape (n,)
            State; angles are wrapped before the test.

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        return self.violation(q) <= 0.0


def quadratic_cost(Q, R, q_ref=None, u_ref=None, angles=()) -> Callable:
    """A running cost ``(q - q_ref)' Q (q - q_ref) + (u - u_ref)' R (u - u_ref)``.

    Parameters
    ----------
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive semidefinite control weight.
    q_ref, u_ref : array_like, optional
        The references (default zero).
    angles : tuple of int
        States that are angles: their error is wrapped (``atan2(sin, cos)``) so that a turn by
        ``2 pi`` costs nothing.

    Returns
    -------
    callable
        ``cost(q, u, ops)`` in the library's ``ops`` convention.

    Examples
    --------
    >>> import numpy as np
    >>> L = quadratic_cost(np.eye(3), 0.1 * np.eye(2))
    >>> float(L(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0]), np))
    1.1
    """
    Q, R = _weight(Q, "Q"), _weight(R, "R")
    q_ref = np.zeros(len(Q)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(Q),))
    u_ref = np.zeros(len(R)) if u_ref is None else real_array(u_ref, "u_ref", shape=(len(R),))
    angles = _angle_indices(angles, len(Q))

    def cost(q, u, ops=np):
        return _quadratic(Q, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(Q))]) + \
            _quadratic(R, [u[j] - u_ref[j] for j in range(len(R))])

    return cost


def quadratic_terminal_cost(P, q_ref=None, angles=()) -> Callable:
    """A terminal cost ``(q - q_ref)' P (q - q_ref)``, ``cost(q, ops)``; see
    :func:`quadratic_cost`.

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive semidefinite weight.
    q_ref : array_like, optional
        The reference (default zero).
    angles : tuple of int
        States that are angles (their error is wrapped).

    Returns
    -------
    callable
        ``cost(q, ops)``.
    """
    P = _weight(P, "P")
    q_ref = np.zeros(len(P)) if q_ref is None else real_array(q_ref, "q_ref", shape=(len(P),))
    angles = _angle_indices(angles, len(P))

    def cost(q, ops=np):
        return _quadratic(P, [_error(q, i, q_ref[i], i in angles, ops) for i in range(len(P))])

    return cost


def _angle_indices(angles, n: int) -> tuple:
    """``angles`` as a tuple of distinct state indices in ``[0, n)``, or a ValueError."""
    try:
        indices = tuple(angles)
    except TypeError:
        raise ValueError(f"angles must be a sequence of state indices; got {short(angles)}"
                         ) from None
    for i in indices:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < n:
            raise ValueError(f"angles must hold indices of the {n} states (0 to {n - 1}); got "
                             f"{short(angles)}")
    if len(set(indices)) != len(indices):
        raise ValueError(f"angles must not repeat an index; got {short(angles)}")
    return tuple(int(i) for i in indices)


def _weight(W, name):
    W = np.atleast_2d(real_array(W, name))
    if W.ndim != 2 or W.shape[0] != W.shape[1]:
        raise ValueError(f"{name} must be a square matrix; got shape {W.shape}")
    if not np.allclose(W, W.T):
        raise ValueError(f"{name} must be symmetric")
    if np.min(np.linalg.eigvalsh(W)) < -1e-12:
        raise ValueError(f"{name} must be positive semidefinite")
    return W


def _error(q, i, ref, angle, ops):
    d = q[i] - ref
    if angle:
        return ca.atan2(ca.sin(d), ca.cos(d)) if ops is ca else np.arctan2(np.sin(d), np.cos(d))
    return d


def _quadratic(W, d):
    total = 0
    for i in range(len(d)):
        for j in range(len(d)):
            if W[i, j] != 0:
                total = total + W[i, j] * d[i] * d[j]
    return total


@dataclass(frozen=True)
class HeadingTerminalSet:
    """Terminal set S of (6.6) in the form (7.21) for the unicycle: heading towards the origin,
    or in Sigma.

    ``q`` is in S if its heading is within ``tolerance`` of phi(x, y), the heading that points
    at the origin, or if ``q`` lies in the target set Sigma, or if ``(x, y) = (0, 0)``.  The
    printed (6.6) lost the heading condition; (7.21) writes it with bounds
    ``phi_m(x, y) <= theta <= phi_M(x, y)``, here ``phi -+ tolerance``.

    Parameters
    ----------
    tolerance : float
        Half-width of the heading condition (rad), in ``(0, pi)``.
    target : TargetSet
        Sigma.
    ball_radius : float
        ``> 0`` adds every state with ``||(x, y)|| <= ball_radius`` whatever its heading: the
        ball where k_aux turns on the spot, which the thesis' S leaves out (so that k_aux leaves
        S there at once; see :mod:`thesislib.stability`).
    """

    tolerance: float = 0.1
    target: TargetSet = TargetSet()
    ball_radius: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "tolerance", real_number(self.tolerance, "tolerance"))
        object.__setattr__(self, "ball_radius", nonnegative_number(self.ball_radius, "ball_radius"))
        if not 0 < self.tolerance < np.pi:
            raise ValueError(f"tolerance must lie in (0, pi); got {self.tolerance}")
        if not isinstance(self.target, TargetSet):
            raise ValueError(f"target must be a TargetSet; got {self.target!r}")

    def violation(self, q) -> float:
        """Zero inside S, positive outside: the least violation of its parts.

        Parameters
        ----------
        q : array_like, shape (3,)
            Pose.

        Returns
        -------
        float

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        x, y, theta = (float(v) for v in real_array(q, "q", shape=(3,)))
        return self._violation(x, y, theta)

    def _violation(self, x: float, y: float, theta: float) -> float:
        """:meth:`violation` of a pose given as three finite floats, unchecked (the sampled
        checks of :mod:`thesislib.stability` call it hundreds of thousands of times)."""
        r = math.hypot(x, y)
        if r == 0.0:
            return 0.0
        # cos(theta - phi) * r = -(x cos(theta) + y sin(theta))
        heading = math.cos(self.tolerance) * r + (x * math.cos(theta) + y * math.sin(theta))
        sigma = max(r - self.target.radius, abs(wrap_angle(float(theta))) - self.target.heading)
        least = min(heading, sigma)
        if self.ball_radius > 0:
            least = min(least, r - self.ball_radius)
        return max(0.0, least)

    def contains(self, q) -> bool:
        """Whether ``q`` lies in S.

        Parameters
        ----------
        q : array_like, shape (3,)
            Pose.

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            For a state of the wrong size or not finite (NaN is in no set).
        """
        return self.violation(q) <= 0.0

    def constraint(self, q):
        """A smooth-by-pieces CasADi expression that is ``<= 0`` exactly on S.

        Facing the origin within the tolerance means ``p . d <= 0`` and
        ``(p . d)^2 >= cos^2(tolerance) |p|^2`` for the position ``p`` and the heading
        direction ``d``; both are polynomial in ``(x, y)``, so no square root appears.

        Parameters
        ----------
        q : casadi.MX or casadi.SX, 3 entries
            Pose.

        Returns
        -------
        casadi.MX or casadi.SX
        """
        x, y, theta = q[0], q[1], q[2]
        along = x * ca.cos(theta) + y * ca.sin(theta)
        heading = ca.fmax(along, math.cos(self.tolerance) ** 2 * (x**2 + y**2) - along**2)
        wrapped = ca.atan2(ca.sin(theta), ca.cos(theta))
        sigma = ca.fmax(x**2 + y**2 - self.target.radius**2, wrapped**2 - self.target.heading**2)
        least = ca.fmin(heading, sigma)
        if self.ball_radius > 0:
            least = ca.fmin(least, x**2 + y**2 - self.ball_radius**2)
        return least


@dataclass(frozen=True)
class StabilizingDesign:
    """The design parameters of the unicycle's point-stabilising MPC (Section 6.2) that the
    stability conditions SC1-SC5 are about.

    Parameters
    ----------
    terminal_weight : float
        The terminal cost is ``terminal_weight * W`` with W of (6.9).
    heading_tolerance : float
        Half-width (rad) of the heading condition of S (6.6)/(7.21).
    ball_in_terminal_set : bool
        Whether S also holds the whole ball ``||(x, y)|| <= kaux.target_radius``, where k_aux
        turns on the spot (see :class:`HeadingTerminalSet`).
    corner : float
        Rounding ``eta`` of the ``r theta^2`` term of W (:func:`thesislib.ocp.terminal_cost`);
        0 is (6.9) as printed.
    kaux : KAuxParameters
        The auxiliary law (6.5), tail and fallback of the MPC.
    target : TargetSet
        Sigma.

    The defaults are the thesis' design (with the heading tolerance the book chose, since the
    printed (6.6) lost it).
    """

    terminal_weight: float = 1.0
    heading_tolerance: float = 0.1
    ball_in_terminal_set: bool = False
    corner: float = 0.0
    kaux: KAuxParameters = KAuxParameters()
    target: TargetSet = TargetSet()

    def __post_init__(self):
        object.__setattr__(self, "terminal_weight",
                           nonnegative_number(self.terminal_weight, "terminal_weight"))
        object.__setattr__(self, "heading_tolerance",
                           real_number(self.heading_tolerance, "heading_tolerance"))
        if not 0 < self.heading_tolerance < np.pi:
            raise ValueError(f"heading_tolerance must lie in (0, pi); got {self.heading_tolerance}")
        object.__setattr__(self, "corner", nonnegative_number(self.corner, "corner"))
        if not isinstance(self.kaux, KAuxParameters):
            raise ValueError("kaux must be a KAuxParameters")
        if not isinstance(self.target, TargetSet):
            raise ValueError("target must be a TargetSet")

    @property
    def terminal_set(self) -> HeadingTerminalSet:
        """S of this design."""
        ball = self.kaux.target_radius if self.ball_in_terminal_set else 0.0
        return HeadingTerminalSet(tolerance=self.heading_tolerance, target=self.target,
                                  ball_radius=ball)

    def terminal_cost(self, q, ops=np, smoothing: float = 0.0):
        """``terminal_weight * W(q)`` with this design's corner.

        Parameters
        ----------
        q : array_like or casadi expression, shape (3,)
            Pose.
        ops : module, default numpy
            ``numpy`` or ``casadi``.
        smoothing : float, default 0.0
            See :func:`~thesislib.ocp.terminal_cost`.

        Returns
        -------
        float or casadi expression
        """
        return self.terminal_weight * terminal_cost(q, ops, smoothing, self.corner)


#: The thesis' design of Section 6.2 (heading tolerance 0.1 rad, the book's choice).
THESIS_DESIGN = StabilizingDesign()


# ---------------------------------------------------------------------------------------------
# Plans, the optimiser protocol and results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plan:
    """An open-loop plan from one sampling instant.

    Attributes
    ----------
    u : (Np, m) array
        The predicted controls of every sampling interval of the prediction horizon: the
        optimised ones on the control horizon (the first ``control_horizon`` rows), then the
        tail law along the predicted states.
    control_horizon : int
        ``Nc``.
    q : (Np + 1, n) array
        The predicted states at the sampling instants.
    cost : float
        The optimal value of the open-loop problem.
    status : str
        The solver's own status text.
    success : bool
        Whether the plan is a solution (only successful plans are applied).
    iterations : int
    solve_time : float
        Wall time of the solve (s).
    warm : object
        What the optimiser needs to warm-start its next solve.
    """

    u: np.ndarray
    control_horizon: int
    q: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    warm: object = field(default=None, repr=False)


@runtime_checkable
class Optimizer(Protocol):
    """What :func:`run_mpc` and the formation loop need of an optimiser.

    An optimiser may also have ``u_min`` and ``u_max`` (``model.m`` entries each): the loop
    then clips every control it applies to them, whatever produced it (the plan, the rest of
    an earlier plan, the fallback law); see :class:`PlanFollower` and :func:`control_bounds`.

    Attributes
    ----------
    delta : float
        Sampling time (s).
    model : KinematicModel
        The prediction model (also the default plant).
    """

    delta: float
    model: KinematicModel

    def solve(self, t: float, q, previous: Plan | None) -> Plan:
        """The plan from the measured state ``q`` at time ``t``.

        Parameters
        ----------
        t : float
            Time (s) of the sampling instant.
        q : numpy.ndarray, shape (n,)
            Measured state.
        previous : Plan or None
            The last accepted plan, for a warm start.

        Returns
        -------
        Plan
        """
        ...

    def fallback_law(self, q) -> np.ndarray:
        """The control applied past the last accepted plan.

        Parameters
        ----------
        q : numpy.ndarray, shape (n,)
            Measured state.

        Returns
        -------
        numpy.ndarray, shape (m,)
        """
        ...

    def running_cost(self, q, u, ops):
        """The running cost L, for the closed-loop cost.

        Parameters
        ----------
        q : array_like or casadi expression, shape (n,)
        u : array_like or casadi expression, shape (m,)
        ops : module
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        ...


def _as_casadi(expression):
    """A constraint given as a sequence of CasADi scalars, as one column."""
    if isinstance(expression, list | tuple):
        return ca.vertcat(*expression)
    return expression


def _check_optimizer(optimizer) -> None:
    missing = [name for name in ("delta", "model", "solve", "fallback_law", "running_cost")
               if not hasattr(optimizer, name)]
    if missing:
        raise ValueError(f"optimizer must follow the Optimizer protocol (delta, model, solve, "
                         f"fallback_law, running_cost); {short(optimizer)} lacks {missing}")
    if not isinstance(optimizer.model, KinematicModel):
        raise ValueError("optimizer.model must be a KinematicModel")


@dataclass(frozen=True)
class MPCResult:
    """A closed-loop MPC run.

    Attributes
    ----------
    t : (K + 1,) array
        Sampling instants (s), the last one included.
    q : (K + 1, n) array
        Plant state at the sampling instants.
    u : (K, m) array
        Control applied on each sampling interval.
    solve_times : (K,) array
        Wall time of each optimiser call (s).
    statuses : tuple of str
        The optimiser's status at each call.
    fallback : (K,) bool array
        True where the optimiser failed and the loop applied the previous plan's tail (or the
        optimiser's fallback law).
    iterations : (K,) int array
    predicted_costs : (K,) array
        Optimal cost of each open-loop problem (NaN where it failed).
    predictions : tuple of arrays
        Predicted states of each accepted plan, ``(Np + 1, n)``; the first row is the state
        the plan was computed from.
    predicted_controls : tuple of arrays
        The controls of each accepted plan, ``(Np, m)`` (free controls, then the tail law).
    closed_loop_cost : float
        ``int_0^{t_final} L(q(t), u(t)) dt`` along the simulated plant.
    fine_t, fine_q : arrays
        The plant trajectory at the plant integrator's resolution.
    interval_costs : (K,) array
        ``int L`` over each sampling interval of the closed loop.
    obstacles : tuple of Disc
        The obstacles of the run (:func:`stabilize`), empty otherwise.
    min_clearance : float
        Smallest distance from the plant's position to an obstacle's boundary over the fine
        plant trajectory (each obstacle where it is at that instant); ``inf`` without
        obstacles.
    clearance_certificate : float
        A lower bound of the clearance at *every* instant, samples or not: over each fine step
        of the plant, the smaller clearance of its two ends less half the largest relative
        displacement within it (the plant's planar speed under the control *applied* on that
        interval plus the obstacle's speed, times the fine step).  Positive means no contact.
        The speed is the largest ``|(dx/dt, dy/dt)|`` of the plant at the step's samples:
        exact for plants whose planar speed is constant under a held control (the unicycle
        and its mismatched variants).
    sources : tuple of str
        What produced each applied control: ``"plan"``, ``"previous plan"``, ``"fallback"``
        (see :class:`PlanFollower`) or ``"delay"`` (the zero control, clipped to the bounds,
        held until the first computed one arrives).
    clipped : (K,) array
        How far each control lay outside ``[u_min, u_max]`` before the loop clipped it.
    commanded : (K, m) array
        The controls the loop sent, before ``actuation``; ``u`` is what reached the plant.
    u_min, u_max : (m,) arrays
        The bounds the loop held the controls to (:func:`control_bounds`).
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    solve_times: np.ndarray
    statuses: tuple
    fallback: np.ndarray
    iterations: np.ndarray
    predicted_costs: np.ndarray
    predictions: tuple = field(repr=False)
    predicted_controls: tuple = field(default=(), repr=False)
    closed_loop_cost: float = 0.0
    fine_t: np.ndarray | None = field(default=None, repr=False)
    fine_q: np.ndarray | None = field(default=None, repr=False)
    interval_costs: np.ndarray | None = field(default=None, repr=False)
    obstacles: tuple = ()
    min_clearance: float = math.inf
    clearance_certificate: float = math.inf
    sources: tuple = ()
    clipped: np.ndarray | None = field(default=None, repr=False)
    commanded: np.ndarray | None = field(default=None, repr=False)
    u_min: np.ndarray | None = field(default=None, repr=False)
    u_max: np.ndarray | None = field(default=None, repr=False)

    @property
    def bound_excess(self) -> float:
        """How far the applied controls ``u`` lie outside ``[u_min, u_max]`` at worst: 0
        unless an ``actuation`` hook moved them out (the loop's own controls are clipped).

        Returns
        -------
        float
        """
        if self.u_min is None or self.u_max is None or len(self.u) == 0:
            return 0.0
        excess = np.maximum(self.u - self.u_max, self.u_min - self.u)
        return float(max(0.0, np.max(excess)))

    @property
    def actuated(self) -> np.ndarray:
        """``(K,)`` bool: where an ``actuation`` hook changed the commanded control.

        Returns
        -------
        numpy.ndarray
        """
        if self.commanded is None:
            return np.zeros(len(self.u), dtype=bool)
        return np.any(self.u != self.commanded, axis=1) if len(self.u) else np.zeros(0, bool)

    def first_entry(self, target, stay: bool = True) -> float:
        """First sampling instant from which the state is in ``target`` (and stays, if
        ``stay``); ``inf`` if it never is.

        Parameters
        ----------
        target : object with ``contains(q)``
            A target set: the unicycle's :class:`~thesislib.feedback.TargetSet` Sigma, a
            :class:`BoxTerminalSet`, the optimiser's own ``terminal_set``, ...
        stay : bool
            Require the state to stay in ``target`` until the end of the run.

        Returns
        -------
        float
        """
        if not callable(getattr(target, "contains", None)):
            raise ValueError(f"target must have a contains(q) method; got {short(target)}")
        inside = np.array([target.contains(q) for q in self.q])
        if stay:
            outside = np.flatnonzero(~inside)
            if outside.size == 0:
                return float(self.t[0])
            k = outside[-1] + 1
            return float(self.t[k]) if k < len(self.t) else math.inf
        hits = np.flatnonzero(inside)
        return float(self.t[hits[0]]) if hits.size else math.inf


# ---------------------------------------------------------------------------------------------
# Gradient-based optimiser: problem (4.2) by multiple shooting, for any model
# ---------------------------------------------------------------------------------------------


#: Convergence tolerance of each solver in :class:`SampledDataMPC`: every solver then finds the
#: optimum of an MPC step of Chapter 6 to within 1e-4 of its cost (``tests/test_nlp.py``).
#: FATROP's is its scaled optimality error; it also meets the constraints to
#: :data:`FATROP_CONSTRAINT_TOLERANCE`.
DEFAULT_TOLERANCES = {"ipopt": 1e-8, "fatrop": 1e-4, "sqp": 1e-5, "rti": 1e-5}

#: FATROP's ``constr_viol_tol`` in :class:`SampledDataMPC` (its own default is 1e-4): a plan's
#: dynamics and constraints hold to 1e-5, the primal tolerance of the SQP methods.
FATROP_CONSTRAINT_TOLERANCE = 1e-5


class SampledDataMPC:
    """The open-loop problem (4.2) for any kinematic model, built once and solved by one of the
    NLP solvers of :mod:`thesislib.nlp`.

    Parameters
    ----------
    model : KinematicModel
        The prediction model ``q' = f(q, u)``.
    running_cost : callable
        ``running_cost(q, u, ops)``, the L of (4.2) (e.g. :func:`quadratic_cost`).
    delta : float
        Inter-sample time (s).
    Tp : float
        Prediction horizon (s), a multiple of ``delta``.
    Tc : float, optional
        Control horizon (s), a multiple of ``delta`` with ``Tc <= Tp``; default ``Tp``.  The
        ``tail`` law acts on ``[t + Tc, t + Tp]``.
    terminal_cost : callable, optional
        ``terminal_cost(q, ops)``, the W of (4.2) (e.g. :func:`quadratic_terminal_cost`).
    terminal_set : TerminalSet, optional
        S, imposed on ``q(t + Tp)`` as a constraint (e.g. :class:`BoxTerminalSet`).
    tail : callable, optional
        The law on ``[t + Tc, t + Tp]``, ``tail(q, ops)`` (e.g.
        :func:`thesislib.feedback.k_aux_law`); required when ``Tc < Tp``.  Inside the problem
        its controls are saturated to ``[u_min, u_max]`` (``fmin``/``fmax``, exact where the
        law stays within the bounds), so that every control of a plan, the tail's included,
        is one the plant may receive.
    fallback : callable, optional
        The NumPy law ``fallback(q)`` that :func:`run_mpc` applies past the last accepted plan
        (and that builds the cold-start guess); default the tail, or, without a tail, the
        control closest to zero within the bounds.  :meth:`fallback_law` clips it to the
        bounds.
    candidate_law : callable, optional
        ``candidate_law(q) -> u`` (NumPy), the auxiliary law of the decrease argument of
        Theorem 18.  When given, every solve also builds the *candidate*: the previous plan
        shifted by one interval and completed by this law at its terminal state, held over the
        last interval.  Where the candidate meets the bounds, the state constraints and S and
        costs less than the solver's plan (or the solver failed), the solve returns the
        candidate (status ``"candidate: ..."``): the optimal cost then never rises by more than
        the decrease argument allows (suboptimal MPC, Scokaert, Mayne and Rawlings 1999).  Where
        the candidate is inadmissible the solver's plan is returned with ``"; candidate
        inadmissible (...)"`` added to its status.  Needs ``Tc = Tp`` and a ``terminal_set``.
    u_min, u_max : sequence of float, optional
        Control bounds (default unbounded).
    substeps : int
        RK4 steps per sampling interval inside the optimiser.
    state_constraint : callable, optional
        ``state_constraint(q, ops)``: a scalar, a sequence of scalars or a vector that must be
        ``<= 0`` entrywise; imposed at every predicted sampling instant ``t + delta, ...,
        t + Tp`` (the state constraint ``q in Q`` of (7.2), e.g. keeping clear of an
        obstacle).  :meth:`constraint_violation` evaluates it on measured states.
    timed_constraint : callable, optional
        ``timed_constraint(q, t, p, ops) <= 0`` entrywise, imposed like ``state_constraint``
        but also given the absolute time ``t`` of each predicted instant (the solve's ``t``
        plus ``k delta``) and the problem's parameters ``p`` (``n_parameters`` of them, given
        to :meth:`solve`): a constraint that moves or changes from run to run, such as moving
        obstacles predicted over the horizon.  Time and parameters are parameters of the NLP,
        so the problem is built once for every scene.
    n_parameters : int, default 0
        Length of ``p``.
    solver : {"fatrop", "ipopt", "sqp", "rti"}, default "fatrop"
        The NLP solver (see :mod:`thesislib.nlp`): every solve is warm-started from the
        shifted previous solution.  FATROP, the default, has the smallest spread of step times
        on the loops of the book; the SQP methods are quicker once the solution changes little
        from step to step, and much slower while it changes a lot
        (``benchmarks/bench_mpc_vehicles.py``).
    tolerance : float, optional
        Convergence tolerance of the solver; default :data:`DEFAULT_TOLERANCES`.
    max_iter : int, default 200
        Iteration limit of the solver (``"rti"`` takes one step).
    solver_options : dict, optional
        Extra options of the solver itself (``{"mu_strategy": "monotone"}`` for IPOPT, ...).
        Since every solve but the first starts next to the solution, FATROP starts its barrier
        parameter at ``mu_init = 1e-6`` here and meets the constraints to
        :data:`FATROP_CONSTRAINT_TOLERANCE`, and IPOPT warm-starts (``warm_start_init_point``)
        with the adaptive barrier update.
    jit : bool or None, default None
        Compile the problem's functions with the system's C compiler: less time per solve
        (``benchmarks/bench_mpc_vehicles.py`` measures it), at the price of compiling when a
        problem is built for the first time (the compiled library is cached, see
        :func:`thesislib.nlp.compile_cache`, so building the same problem again is quick).
        ``None`` compiles when a C compiler is found (:func:`thesislib.nlp.can_compile`) and
        runs in CasADi's virtual machine otherwise; ``False`` never compiles. :attr:`compiled`
        says which happened.
    backup_solver : str or None, default "default"
        A second solver tried, from the same initial guess, when ``solver`` fails: by default
        IPOPT behind any other solver, and none behind IPOPT.  FATROP stops at its iteration
        limit on a few of the 2,000 steps of Chapter 6's 56 starts where IPOPT converges; the
        backup turns those into solutions at the price of one more solve (with at least 500
        iterations allowed).  ``None`` leaves the failure to the loop's fallback.

    Raises
    ------
    ValueError
        For bad arguments, and a control horizon shorter than the prediction horizon without a
        tail law.

    Examples
    --------
    The double integrator driven to rest with a quadratic cost and bounded force:

    >>> import numpy as np
    >>> from thesislib import models
    >>> controller = SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
    ...                             delta=0.1, Tp=2.0, u_min=(-1.0,), u_max=(1.0,))
    >>> run = run_mpc(controller, [1.0, 0.0], 5.0)
    >>> bool(np.linalg.norm(run.q[-1]) < 0.05)
    True
    """

    def __init__(self, model: KinematicModel, running_cost: Callable, *, delta: float, Tp: float,
                 Tc: float | None = None, terminal_cost: Callable | None = None,
                 terminal_set: TerminalSet | None = None, tail: Callable | None = None,
                 fallback: Callable | None = None, u_min=None, u_max=None, substeps: int = 2,
                 state_constraint: Callable | None = None,
                 timed_constraint: Callable | None = None, n_parameters: int = 0,
                 solver: str = "fatrop",
                 tolerance: float | None = None, max_iter: int = 200,
                 solver_options: dict | None = None, jit: bool | None = None,
                 backup_solver: str | None = "default", candidate_law: Callable | None = None):
        if not isinstance(model, KinematicModel):
            raise ValueError(f"model must be a KinematicModel; got {short(model)}")
        if not callable(running_cost):
            raise ValueError("running_cost must be callable: running_cost(q, u, ops)")
        for name, value in (("terminal_cost", terminal_cost), ("tail", tail),
                            ("fallback", fallback), ("state_constraint", state_constraint),
                            ("timed_constraint", timed_constraint)):
            callable_or_none(value, name)
        if terminal_set is not None and not isinstance(terminal_set, TerminalSet):
            raise ValueError("terminal_set must have constraint(q), violation(q) and contains(q)")
        Tc = Tp if Tc is None else Tc
        self.Nc, self.Np = horizon_steps(delta, Tc, Tp)
        if tail is None and self.Nc < self.Np:
            raise ValueError(f"Tc={Tc} is shorter than Tp={Tp}: give the tail law that acts on "
                             "[t + Tc, t + Tp] (tail=law(q, ops))")
        self.delta, self.model = float(delta), model
        self.substeps = positive_integer(substeps, "substeps")
        n_bounds = {"u_min": -np.inf, "u_max": np.inf}
        bounds = {}
        for name, value in (("u_min", u_min), ("u_max", u_max)):
            array = (np.full(model.m, n_bounds[name]) if value is None
                     else real_array(value, name, finite=False).ravel())
            if array.shape != (model.m,):
                raise ValueError(f"u_min and u_max must have {model.m} entries each")
            bounds[name] = array
        self.u_min, self.u_max = bounds["u_min"], bounds["u_max"]
        if np.any(self.u_min > self.u_max):
            raise ValueError(f"u_min {self.u_min} must not exceed u_max {self.u_max}")
        self.running_cost, self.terminal_cost = running_cost, terminal_cost
        self.terminal_set, self.tail, self.state_constraint = terminal_set, tail, state_constraint
        self.timed_constraint = timed_constraint
        self.n_parameters = nonnegative_integer(n_parameters, "n_parameters")
        if self.n_parameters and timed_constraint is None:
            raise ValueError("n_parameters > 0 needs the timed_constraint that uses them")
        self._fallback = fallback
        callable_or_none(candidate_law, "candidate_law")
        if candidate_law is not None and (self.Nc != self.Np or terminal_set is None):
            raise ValueError("candidate_law needs Tc = Tp and a terminal_set: the candidate is "
                             "the previous plan shifted by one interval and completed by the law")
        self.candidate_law = candidate_law
        self.solver = check_solver(solver)
        if solver_options is not None and not isinstance(solver_options, dict):
            raise ValueError(f"solver_options must be a dict; got {short(solver_options)}")
        # Every solve but the first starts next to the solution: FATROP starts its barrier
        # parameter low (with the tolerance of DEFAULT_TOLERANCES it then stops at the first
        # barrier problem it solves, instead of driving the barrier further down), and IPOPT
        # starts from the guess (the adaptive barrier update halves the iterations of its
        # warm-started solves).
        defaults: dict[str, dict[str, Any]] = {
            "fatrop": {"mu_init": 1e-6, "constr_viol_tol": FATROP_CONSTRAINT_TOLERANCE},
            "ipopt": {"warm_start_init_point": "yes", "mu_strategy": "adaptive"}}
        options = dict(defaults.get(self.solver, {}))
        options.update(solver_options or {})
        tolerance = DEFAULT_TOLERANCES[self.solver] if tolerance is None else tolerance
        if backup_solver == "default":
            backup_solver = None if self.solver == "ipopt" else "ipopt"
        if backup_solver is not None:
            backup_solver = check_solver(backup_solver)
            if backup_solver == self.solver:
                raise ValueError(f"backup_solver must differ from solver ({self.solver!r})")
        self.backup_solver = backup_solver
        if jit is not None and not isinstance(jit, bool):
            raise ValueError(f"jit must be True, False or None (compile when a C compiler is "
                             f"found); got {short(jit)}")
        self._check_laws()
        self._build(self.solver, tolerance, max_iter, options,
                    can_compile() if jit is None else jit, backup_solver)

    # -- laws ------------------------------------------------------------------------------
    def _check_laws(self) -> None:
        """Call every law once on CasADi symbols: a wrong signature or a result of the wrong
        kind or size is refused here, naming the argument, not deep inside the build."""
        n, m = self.model.n, self.model.m
        q, u = ca.SX.sym("q", n), ca.SX.sym("u", m)
        t, p = ca.SX.sym("t"), ca.SX.sym("p", self.n_parameters)
        check_law(self.running_cost, "running_cost", "running_cost(q, u, ops)", (q, u, ca), 1,
                  scalar=True)
        if self.terminal_cost is not None:
            check_law(self.terminal_cost, "terminal_cost", "terminal_cost(q, ops)", (q, ca), 1,
                      scalar=True)
        if self.tail is not None:
            check_law(self.tail, "tail", "tail(q, ops)", (q, ca), m)
        if self.state_constraint is not None:
            check_law(self.state_constraint, "state_constraint", "state_constraint(q, ops)",
                      (q, ca), None)
        if self.timed_constraint is not None:
            check_law(self.timed_constraint, "timed_constraint",
                      "timed_constraint(q, t, p, ops)", (q, t, p, ca), None)

    def _saturate(self, u):
        """``u`` (a CasADi column) clipped to the bounds, entry by entry where they are
        finite: the identity (value and derivative) inside them."""
        rows = []
        for j in range(self.model.m):
            entry = u[j]
            if np.isfinite(self.u_max[j]):
                entry = ca.fmin(entry, float(self.u_max[j]))
            if np.isfinite(self.u_min[j]):
                entry = ca.fmax(entry, float(self.u_min[j]))
            rows.append(entry)
        return ca.vertcat(*rows)

    def fallback_law(self, q) -> np.ndarray:
        """The control past the last accepted plan, and the cold-start guess.

        It is the ``fallback`` given, else the tail law, else the control closest to zero
        within the bounds; clipped to ``[u_min, u_max]``.

        Parameters
        ----------
        q : numpy.ndarray, shape (n,)
            Measured state.

        Returns
        -------
        numpy.ndarray, shape (m,)

        Raises
        ------
        ValueError
            If the ``fallback`` (or tail) law returns other than ``m`` finite numbers.
        """
        if self._fallback is not None:
            u = law_output(self._fallback(q), "fallback(q)", self.model.m)
        elif self.tail is not None:
            u = law_output(self.tail(q, np), "tail(q, numpy)", self.model.m)
        else:
            u = np.zeros(self.model.m)
        return np.clip(u, self.u_min, self.u_max)

    def constraint_violation(self, q, t: float = 0.0, parameters=None) -> float:
        """How far a state violates the state (and timed) constraints.

        Parameters
        ----------
        q : array_like, shape (n,)
            State (measured, or of the plant between sampling instants).
        t : float, default 0
            Its time (s), for the ``timed_constraint``.
        parameters : array_like, shape (n_parameters,), optional
            The ``p`` of the ``timed_constraint``.

        Returns
        -------
        float
            The largest entry of ``state_constraint(q, numpy)`` and ``timed_constraint(q, t,
            numpy)``, or 0 where every entry is ``<= 0`` (and without such constraints).
        """
        q = real_array(q, "q", shape=(self.model.n,))
        t = real_number(t, "t")
        values = [np.zeros(1)]
        if self.state_constraint is not None:
            values.append(np.asarray(self.state_constraint(q, np), dtype=float).ravel())
        if self.timed_constraint is not None:
            p = self._parameters(parameters)
            values.append(np.asarray(self.timed_constraint(q, t, p, np), dtype=float).ravel())
        return float(np.max(np.concatenate(values)))

    def _parameters(self, parameters) -> np.ndarray:
        if parameters is None:
            if self.n_parameters:
                raise ValueError(f"parameters must be given: {self.n_parameters} values for the "
                                 "timed constraint")
            return np.zeros(0)
        return real_array(parameters, "parameters", shape=(self.n_parameters,))

    def step(self, q, u) -> tuple[np.ndarray, float]:
        """One sampling interval of the optimiser's own discretisation (``substeps`` RK4 steps
        of ``[f; L]`` with ``u`` held): the ``F_delta`` and ``l_delta`` of the sampled problem.

        Parameters
        ----------
        q : array_like, shape (n,)
            State at the start of the interval.
        u : array_like, shape (m,)
            The held control.

        Returns
        -------
        next_state : numpy.ndarray, shape (n,)
        cost : float
            The integral of the running cost over the interval.

        Raises
        ------
        ValueError
            For a state or control of the wrong size or not finite.
        """
        q = real_array(q, "q", shape=(self.model.n,))
        u = real_array(u, "u", shape=(self.model.m,))
        q_next, cost = self._step(q, u)
        return np.asarray(q_next, dtype=float).ravel(), float(cost)

    def _tail_numpy(self, q) -> np.ndarray:
        """The tail law at ``q``, saturated to the bounds as inside the problem."""
        assert self.tail is not None  # only called when the horizons need a tail
        return np.clip(law_output(self.tail(q, np), "tail(q, numpy)", self.model.m),
                       self.u_min, self.u_max)

    # -- building --------------------------------------------------------------------------
    def _interval(self) -> ca.Function:
        """One sampling interval by ``substeps`` RK4 steps of ``[f; L]`` with a held control:
        ``(q, u) -> (q_next, integral of L)``."""
        n, m = self.model.n, self.model.m
        q = ca.SX.sym("q", n)
        u = ca.SX.sym("u", m)
        h = self.delta / self.substeps

        def rhs(state):
            return ca.vertcat(self.model.f_casadi(state[:n], u), self.running_cost(state[:n], u, ca))

        state = ca.vertcat(q, 0)
        for _ in range(self.substeps):
            state = rk4_step(rhs, state, h)
        return ca.Function("interval", [q, u], [state[:n], state[n]])

    def _build(self, solver: str, tolerance: float, max_iter: int, options: dict,
               jit: bool, backup: str | None) -> None:
        """Build the solver (and its backup) once; see :meth:`_transcribe` for the layout.

        A compiled problem is written in MX symbols, so that its C code holds the interval
        function once (called at every stage) rather than once per stage.  The backup, which
        runs rarely and in CasADi's virtual machine (so it costs no compilation), and
        everything evaluated from Python use SX."""
        self._step = self._interval()
        scalar = self._transcribe(ca.SX.sym)
        compiled = jit and can_compile()
        nlp, constraints, lbx, ubx = (self._transcribe(ca.MX.sym) if compiled else scalar)[:4]
        self._nlp = NLPSolver(nlp, constraints, lbx, ubx, solver=solver, tolerance=tolerance,
                              max_iter=max_iter, options=options, jit=jit, name="mpc")
        nlp, constraints, lbx, ubx, w_all, X, controls, x_index, u_index, g_blocks = scalar
        if compiled and not self._nlp.compiled:   # compiling failed (warned): SX runs faster
            self._nlp = NLPSolver(nlp, constraints, lbx, ubx, solver=solver,
                                  tolerance=tolerance, max_iter=max_iter, options=options,
                                  name="mpc")
        self._backup = None if backup is None else NLPSolver(
            nlp, constraints, lbx, ubx, solver=backup, tolerance=DEFAULT_TOLERANCES[backup],
            max_iter=max(max_iter, 500), name="mpc_backup")
        # Everything a plan needs from a solution, in one call: states, every control of the
        # prediction horizon (the tail law's included) and the running cost of each interval.
        self._unpack = ca.Function("unpack", [w_all], [ca.horzcat(*X), ca.horzcat(*controls)])
        self._x_index, self._u_index = np.array(x_index), np.array(u_index)
        self._shift_w = self._stagewise_shift(x_index, u_index, len(lbx))
        self._shift_g = self._block_shift(g_blocks, len(constraints))
        # The last stage's prediction in the warm start, as a function of one vector [q; u]
        # evaluated through a buffer bound to two arrays (no conversion to CasADi and back).
        q_u = ca.SX.sym("q_u", self.model.n + self.model.m)
        self._last_stage = _BoundBuffer(ca.Function("interval_joined", [q_u], [self._step(
            q_u[: self.model.n], q_u[self.model.n:])[0]]))

    def _transcribe(self, symbol: Callable):
        """Lay the problem out stage by stage, ``x_0, u_0, x_1, u_1, ..., x_Np``, with the
        dynamics as gap-closing constraints, so that every solver (FATROP's structure
        detection included) sees the optimal control structure.  ``symbol`` is ``ca.SX.sym``
        or ``ca.MX.sym``; the layout is the same for both."""
        n, m, Nc, Np = self.model.n, self.model.m, self.Nc, self.Np
        q_t = symbol("q_t", n)
        t_0 = symbol("t_0", 1)      # the solve's time, a parameter only with a timed constraint
        p_scene = symbol("p", self.n_parameters)
        X = [symbol(f"x{k}", n) for k in range(Np + 1)]
        U = [symbol(f"u{k}", m) for k in range(Nc)]
        w: list = []
        lbx: list[float] = []
        ubx: list[float] = []
        x_index: list[np.ndarray] = []
        u_index: list[np.ndarray] = []
        for k in range(Np + 1):
            x_index.append(np.arange(len(lbx), len(lbx) + n))
            w.append(X[k])
            lbx += [-np.inf] * n
            ubx += [np.inf] * n
            if k < Nc:
                u_index.append(np.arange(len(lbx), len(lbx) + m))
                w.append(U[k])
                lbx += self.u_min.tolist()
                ubx += self.u_max.tolist()
        constraints = NLPConstraints()
        g_blocks = []  # (name, stage, rows) of every constraint block, for the dual shift

        def add(kind, stage, expression, lower, upper):
            first = len(constraints)
            constraints.between(expression, lower, upper)
            g_blocks.append((kind, stage, np.arange(first, len(constraints))))

        def path_rows(k):
            rows = []
            if self.state_constraint is not None:
                rows.append(_as_casadi(self.state_constraint(X[k], ca)))
            if self.timed_constraint is not None:
                rows.append(_as_casadi(self.timed_constraint(X[k], t_0 + k * self.delta,
                                                             p_scene, ca)))
            return ca.vertcat(*rows) if rows else None

        # Stage by stage, as FATROP's structure detection needs: the gap-closing constraint of
        # stage k first, then the constraints on x_k (the initial condition at stage 0).
        objective: Any = 0
        controls = []
        for k in range(Np):
            if k < Nc:
                u_k = U[k]
            else:
                assert self.tail is not None  # Nc < Np only with a tail (checked in __init__)
                u_k = self._saturate(ca.vertcat(self.tail(X[k], ca)))
            controls.append(u_k)
            x_next, cost = self._step(X[k], u_k)
            objective = objective + cost
            add("dynamics", k, X[k + 1] - x_next, 0.0, 0.0)
            if k == 0:
                add("initial", 0, X[0] - q_t, 0.0, 0.0)
            elif (rows := path_rows(k)) is not None:
                add("path", k, rows, -np.inf, 0.0)
        if (rows := path_rows(Np)) is not None:
            add("path", Np, rows, -np.inf, 0.0)
        if self.terminal_set is not None:
            add("terminal", Np, self.terminal_set.constraint(X[Np]), -np.inf, 0.0)
        if self.terminal_cost is not None:
            objective = objective + self.terminal_cost(X[Np], ca)
        w_all = ca.vertcat(*w)
        self._timed = self.timed_constraint is not None
        parameters = ca.vertcat(q_t, t_0, p_scene) if self._timed else q_t
        nlp = {"x": w_all, "p": parameters, "f": objective, "g": constraints.g}
        return nlp, constraints, lbx, ubx, w_all, X, controls, x_index, u_index, g_blocks

    @property
    def compiled(self) -> bool:
        """Whether the solver's functions run as compiled C (see the ``jit`` argument)."""
        return self._nlp.compiled

    @property
    def interval(self) -> ca.Function:
        """The prediction over one sampling interval, ``(q, u) -> (q_next, integral of L)``:
        ``substeps`` RK4 steps of ``[f; L]`` with the control held (what the NLP uses)."""
        return self._step

    @staticmethod
    def _stagewise_shift(x_index, u_index, size) -> np.ndarray:
        """For each decision variable, the one of the previous solution one stage later."""
        shift = np.arange(size)
        for k, rows in enumerate(x_index):
            shift[rows] = x_index[min(k + 1, len(x_index) - 1)]
        for k, rows in enumerate(u_index):
            shift[rows] = u_index[min(k + 1, len(u_index) - 1)]
        return shift

    @staticmethod
    def _block_shift(blocks, size) -> np.ndarray:
        """For each constraint row, the row of the same kind one stage later (the last stage
        and the initial and terminal constraints keep their own)."""
        shift = np.arange(size)
        by_stage = {(kind, stage): rows for kind, stage, rows in blocks}
        for kind, stage, rows in blocks:
            later = by_stage.get((kind, stage + 1))
            if kind in ("dynamics", "path") and later is not None and later.size == rows.size:
                shift[rows] = later
        return shift

    # -- solving ---------------------------------------------------------------------------
    def rollout(self, q, controls) -> np.ndarray:
        """Predict the augmented states for controls on the control horizon, then the tail law.

        Parameters
        ----------
        q : array_like, shape (n,)
            Initial state.
        controls : array_like, shape (Nc, m)
            The controls of the control horizon.

        Returns
        -------
        numpy.ndarray, shape (Np + 1, n + 1)
            States at the sampling instants, the accumulated running cost in the last column.
        """
        states = np.empty((self.Np + 1, self.model.n + 1))
        states[0] = np.r_[q, 0.0]
        for i in range(self.Np):
            u_i = controls[i] if i < self.Nc else self._tail_numpy(states[i, : self.model.n])
            q_next, cost = self._step(states[i, : self.model.n], u_i)
            states[i + 1] = np.r_[np.asarray(q_next).ravel(), states[i, -1] + float(cost)]
        return states

    def _initial_guess(self, q, previous: Plan | None):
        """Primal and dual initial guess: the previous solution shifted by one interval (its
        last stage repeated), or the fallback law along its own prediction (no multipliers) at
        a cold start."""
        if previous is not None and isinstance(previous.warm, _Warm):
            warm = previous.warm
            if warm.w.shape != self._shift_w.shape or (
                    warm.lam_g is not None and warm.lam_g.shape != self._shift_g.shape):
                raise ValueError(
                    f"previous: the plan comes from a problem of another size ({warm.w.size} "
                    f"variables, {warm.lam_g.size} constraints; this one has "
                    f"{self._shift_w.size} and {self._shift_g.size}): pass a plan of this "
                    "optimiser, or None for a cold start")
            w = warm.w[self._shift_w]
            w[self._x_index[0]] = q
            if self.Nc == self.Np:   # the last stage: one more interval with the last control
                last, n = self._x_index[-1], self.model.n
                stage = self._last_stage
                stage.inputs[:n], stage.inputs[n:] = w[last], w[self._u_index[-1]]
                stage.evaluate()
                w[last] = stage.outputs
            return w, warm.lam_x[self._shift_w], warm.lam_g[self._shift_g]
        w = np.empty(self._nlp.lbx.size)
        state = np.asarray(q, dtype=float)
        for k in range(self.Np):
            w[self._x_index[k]] = state
            if k < self.Nc:
                u_k = np.clip(self.fallback_law(state), self.u_min, self.u_max)
                w[self._u_index[k]] = u_k
            else:
                u_k = self._tail_numpy(state)
            state = np.asarray(self._step(state, u_k)[0]).ravel()
        w[self._x_index[self.Np]] = state
        return w, None, None

    def solve(self, t: float, q, previous: Plan | None = None, parameters=None) -> Plan:
        """Solve (4.2) from the measured state ``q`` at time ``t`` (angles wrapped).

        Parameters
        ----------
        t : float
            The sampling instant (s): it only labels the solve, unless a ``timed_constraint``
            depends on it.
        q : array_like, shape (n,)
            The measured state.
        previous : Plan, optional
            The last accepted plan, to warm-start from its shifted solution (primal and dual).
        parameters : array_like, shape (n_parameters,), optional
            The ``p`` of the ``timed_constraint`` (required when ``n_parameters > 0``).

        Returns
        -------
        Plan
            ``success`` says whether the solver found a solution.
        """
        q = self.model.wrap(real_array(q, "q", shape=(self.model.n,)))
        w0, lam_x0, lam_g0 = self._initial_guess(q, previous)
        p = (np.concatenate((q, [real_number(t, "t")], self._parameters(parameters)))
             if self._timed else q)
        solution = self._nlp(w0, p, lam_x0, lam_g0)
        status, iterations, solve_time = solution.status, solution.iterations, solution.solve_time
        if not solution.success and self._backup is not None:
            retry = self._backup(w0, p, lam_x0, lam_g0)
            status = f"{self.solver}: {status}; {self.backup_solver}: {retry.status}"
            iterations += retry.iterations
            solve_time += retry.solve_time
            solution = retry
        if self.Nc == self.Np:   # no tail law to evaluate: read the plan off the solution
            states, controls = solution.x[self._x_index], solution.x[self._u_index]
        else:
            states, controls = (np.asarray(a).T for a in self._unpack(solution.x))
        plan = Plan(u=controls, control_horizon=self.Nc, q=states, cost=solution.f,
                    status=status, success=solution.success, iterations=iterations,
                    solve_time=solve_time,
                    warm=_Warm(solution.x, solution.lam_x, solution.lam_g))
        if self.candidate_law is not None and previous is not None and previous.success:
            candidate = self._candidate(float(t), q, previous, plan, parameters)
            if isinstance(candidate, Plan):
                return candidate
            if candidate.startswith("inadmissible"):
                # recorded, so that a loop can tell where the safeguard did not act
                plan = replace(plan, status=f"{plan.status}; candidate {candidate}")
        return plan

    def _candidate(self, t: float, q, previous: Plan, plan: Plan, parameters) -> Plan | str:
        """The previous plan shifted and completed by ``candidate_law``, if it is admissible
        and cheaper than ``plan`` (or ``plan`` failed); else why not, in words."""
        law, terminal_set = self.candidate_law, self.terminal_set
        assert law is not None and terminal_set is not None   # checked in the constructor
        if previous.u.shape != (self.Np, self.model.m):
            return "not built (the previous plan has another horizon)"
        # the shifted controls from the measured state, then the law at the state they reach
        states = np.empty((self.Np + 1, self.model.n))
        states[0] = q
        cost = 0.0
        for k, u_k in enumerate(previous.u[1:]):
            q_next, stage = self._step(states[k], u_k)
            states[k + 1], cost = np.asarray(q_next, dtype=float).ravel(), cost + float(stage)
        last = np.asarray(law(states[-2]), dtype=float).ravel()
        if last.shape != (self.model.m,):
            raise ValueError(f"candidate_law must return {self.model.m} controls; got "
                             f"{last.shape[0]}")
        q_next, stage = self._step(states[-2], last)
        states[-1], cost = np.asarray(q_next, dtype=float).ravel(), cost + float(stage)
        controls = np.vstack([previous.u[1:], last])
        if np.any(controls < self.u_min - 1e-12) or np.any(controls > self.u_max + 1e-12):
            return "inadmissible (outside the control bounds)"
        if not np.all(np.isfinite(states)):
            return "inadmissible (not finite)"
        tolerance = FATROP_CONSTRAINT_TOLERANCE
        if terminal_set.violation(states[-1]) > tolerance:
            return "inadmissible (terminal state outside S)"
        if any(self.constraint_violation(state, t + k * self.delta, parameters) > tolerance
               for k, state in enumerate(states[1:], start=1)):
            return "inadmissible (state constraints)"
        if self.terminal_cost is not None:
            cost += float(self.terminal_cost(states[-1], np))
        if plan.success and cost >= plan.cost:
            return "not cheaper"
        w = np.zeros(self._nlp.lbx.size)
        w[self._x_index] = states
        w[self._u_index] = controls
        return Plan(u=controls, control_horizon=self.Nc, q=states, cost=cost,
                    status=f"candidate: cheaper than the solver's plan ({plan.status})",
                    success=True, iterations=plan.iterations, solve_time=plan.solve_time,
                    warm=_Warm(w, np.zeros_like(w), np.zeros(self._nlp.lbg.size)))


@dataclass(frozen=True)
class SwitchingSearch:
    """The outcome of :meth:`BangBangMPC.search`.

    Attributes
    ----------
    Lambdas : numpy.ndarray, shape (Nc, 2, 4)
        The best parameters found (never worse than the start).
    objective : float
        Their predicted cost plus the terminal-set penalty.
    evaluations : int
        Cost evaluations used.
    iterations : int
        Nelder-Mead iterations.
    converged : bool
        Whether Nelder-Mead met its tolerances within the evaluation budget.
    """

    Lambdas: np.ndarray
    objective: float
    evaluations: int
    iterations: int
    converged: bool


@dataclass(frozen=True)
class _Warm:
    """A solution of :class:`SampledDataMPC` kept for the next warm start."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


# ---------------------------------------------------------------------------------------------
# Derivative-free optimiser: bang-bang feedbacks (5.20)-(5.21)
# ---------------------------------------------------------------------------------------------


class BangBangMPC:
    """Receding-horizon choice of the switching-surface parameters Lambda_1..Lambda_Nc, for the
    unicycle (5.1).

    On the i-th sampling interval of the control horizon the control is
    ``k_{Lambda_i}(q(t_i))`` (5.20); beyond it, k_aux (5.21).  The predicted cost
    ``int L + W(q(t + Tp))`` plus ``penalty`` times the terminal-set violation is minimised
    over the ``Nc x 2 x 4`` parameters by Nelder-Mead, started from the shifted previous
    parameters.  Predictions use the exact arcs of the unicycle between samples.

    Parameters
    ----------
    feedback : BangBangFeedback
    delta, Tc, Tp : float
        As for :class:`SampledDataMPC`.
    terminal_set : HeadingTerminalSet
    penalty : float
        Weight of the terminal-set violation.
    max_evaluations : int
        Budget of cost evaluations per solve.
    kaux_parameters : KAuxParameters
        The k_aux of the tail (5.21) and of the fallback law.
    quadrature_points : int
        Points of Simpson's rule for the running cost over each interval (3 or 5).
    tail : {"k_aux", "bang_bang"}
        The law on ``[t + Tc, t + Tp]``: k_aux as in (5.21), or the bang-bang feedback with
        ``Lambda = 0`` (a bang-bang version of k_aux that turns at full rate).
    """

    #: The vehicle these feedbacks are defined for (2 x 4 switching parameters).
    model = unicycle

    def __init__(self, feedback: BangBangFeedback = BangBangFeedback(), delta: float = 0.1,
                 Tc: float = 0.2, Tp: float = DEFAULT_TP,
                 terminal_set: HeadingTerminalSet = HeadingTerminalSet(),
                 penalty: float = 100.0, max_evaluations: int = 400,
                 kaux_parameters: KAuxParameters = KAuxParameters(), quadrature_points: int = 3,
                 tail: str = "k_aux"):
        if tail not in ("k_aux", "bang_bang"):
            raise ValueError(f"tail must be 'k_aux' or 'bang_bang'; got {tail!r}")
        if not isinstance(feedback, BangBangFeedback):
            raise ValueError(f"feedback must be a BangBangFeedback; got {short(feedback)}")
        if not isinstance(terminal_set, HeadingTerminalSet):
            raise ValueError(f"terminal_set must be a HeadingTerminalSet; got {short(terminal_set)}")
        self.tail = tail
        self.Nc, self.Np = horizon_steps(delta, Tc, Tp)
        max_evaluations = positive_integer(max_evaluations, "max_evaluations")
        if quadrature_points not in (3, 5):
            raise ValueError("quadrature_points must be 3 or 5 (Simpson's rule)")
        self.feedback, self.delta, self.terminal_set = feedback, float(delta), terminal_set
        # the bounds the loop holds every applied control to (the feedback's extremes)
        self.u_min = np.array(feedback.u_min, dtype=float)
        self.u_max = np.array(feedback.u_max, dtype=float)
        self.penalty, self.max_evaluations = positive_number(penalty, "penalty"), max_evaluations
        self.kaux_parameters = kaux_parameters
        taus = np.linspace(0.0, self.delta, quadrature_points)
        weights = np.ones(quadrature_points)
        weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
        self._taus, self._weights = taus, weights * (taus[1] - taus[0]) / 3.0

    def running_cost(self, q, u, ops=np):
        """L (5.5) = x^2 + y^2 + theta^2, the cost the predictions integrate.

        Parameters
        ----------
        q : array_like or casadi expression, shape (3,)
        u : ignored
            The control (L does not weigh it).
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        return thesis_running_cost(q, u, ops)

    def fallback_law(self, q) -> np.ndarray:
        """k_aux (5.2): what the loop applies past the last plan.

        Parameters
        ----------
        q : numpy.ndarray, shape (3,)
            Measured pose.

        Returns
        -------
        numpy.ndarray, shape (2,)
        """
        x, y, theta = (float(v) for v in q)
        return np.array(k_aux_scalar(x, y, theta, self.kaux_parameters))

    def predict(self, q, Lambdas):
        """Predict the closed loop of the bang-bang feedback over the horizon.

        Parameters
        ----------
        q : array_like, shape (3,)
            Initial pose.
        Lambdas : array_like, shape (Nc, 2, 4)
            The switching-surface parameters of each control interval.

        Returns
        -------
        states : numpy.ndarray, shape (Np + 1, 3)
        controls : numpy.ndarray, shape (Np, 2)
        cost : float
            The predicted cost.
        """
        Lambdas = np.asarray(Lambdas, dtype=float).reshape(self.Nc, 2, 4)
        x, y, theta = (float(v) for v in q)
        states, controls, cost = [(x, y, theta)], [], 0.0
        for i in range(self.Np):
            if i < self.Nc:
                v, w = self.feedback.scalar(x, y, theta, Lambdas[i])
            elif self.tail == "k_aux":
                v, w = k_aux_scalar(x, y, theta, self.kaux_parameters)
            else:
                v, w = self.feedback.scalar(x, y, theta, _ZERO_LAMBDA)
            for tau, weight in zip(self._taus, self._weights, strict=True):
                xs, ys, ths = _arc(x, y, theta, v, w, tau)
                cost += weight * (xs * xs + ys * ys + ths * ths)
            x, y, theta = _arc(x, y, theta, v, w, self.delta)
            states.append((x, y, theta))
            controls.append((v, w))
        cost += float(terminal_cost(np.array([x, y, theta])))
        return np.array(states), np.array(controls), cost

    def objective(self, q, Lambdas) -> float:
        """Predicted cost plus the terminal-set penalty.

        Parameters
        ----------
        q : array_like, shape (3,)
            Initial pose.
        Lambdas : array_like, shape (Nc, 2, 4)
            The switching-surface parameters.

        Returns
        -------
        float
        """
        states, _, cost = self.predict(q, Lambdas)
        return cost + self.penalty * self.terminal_set.violation(states[-1])

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """Choose Lambda_1..Lambda_Nc from the measured state ``q`` (heading wrapped).

        Parameters
        ----------
        t : float
            The sampling instant (s).
        q : array_like, shape (3,)
            The measured configuration.
        previous : Plan, optional
            The last accepted plan; its parameters, shifted, start the search.

        Returns
        -------
        Plan
            ``success`` says whether the prediction reaches the terminal set.
        """
        q = unicycle.wrap(real_array(q, "q", shape=(3,)))
        if previous is not None and previous.warm is not None:
            warm = np.asarray(previous.warm)
            start_point = np.vstack([warm[1:], warm[-1:]])
        else:
            start_point = np.zeros((self.Nc, 2, 4))
        clock = time.perf_counter()
        search = self.search(q, start_point)
        solve_time = time.perf_counter() - clock
        Lambdas = search.Lambdas
        result = search
        states, controls, cost = self.predict(q, Lambdas)
        feasible = self.terminal_set.contains(states[-1])
        return Plan(u=controls, control_horizon=self.Nc, q=states, cost=cost,
                    status="feasible" if feasible else "terminal set not reached",
                    success=feasible, iterations=int(result.iterations), solve_time=solve_time,
                    warm=Lambdas)

    def search(self, q, start, normalized: bool = False) -> SwitchingSearch:
        """Nelder-Mead over the switching parameters from ``start`` (the search of
        :meth:`solve`).

        Parameters
        ----------
        q : array_like, shape (3,)
            Initial pose.
        start : array_like, shape (Nc, 2, 4)
            Initial parameters.
        normalized : bool, default False
            Search with the constant term of each row fixed at the sign of ``start``'s,
            ``lambda_j0 in {-1, 0, 1}`` (Section 5.3), over the other three entries of each row
            (``start``'s rows scaled accordingly): ``Nc x 2 x 3`` parameters instead of
            ``Nc x 2 x 4``.

        Returns
        -------
        SwitchingSearch
        """
        q = unicycle.wrap(real_array(q, "q", shape=(3,)))
        start = real_array(start, "start").reshape(self.Nc, 2, 4)
        if normalized:
            constants = np.sign(start[..., 0])
            scale = np.where(constants != 0, np.abs(start[..., 0]), 1.0)
            scaled = start / scale[..., None]

            def full(z):
                return np.concatenate([constants[..., None], z.reshape(self.Nc, 2, 3)], axis=-1)

            x0 = scaled[..., 1:].ravel()
        else:
            def full(z):
                return z.reshape(self.Nc, 2, 4)

            x0 = start.ravel()
        # The cost is piecewise constant in Lambda at fine scales: a simplex of size ~0.1
        # keeps Nelder-Mead looking at switching surfaces that really move.
        simplex = np.vstack([x0] + [x0 + 0.3 * e for e in np.eye(x0.size)])
        result = minimize(lambda z: self.objective(q, full(z)), x0, method="Nelder-Mead",
                          options={"maxfev": self.max_evaluations, "initial_simplex": simplex,
                                   "xatol": 1e-3, "fatol": 1e-9})
        Lambdas = full(result.x)
        if self.objective(q, Lambdas) > self.objective(q, full(x0)):  # never worse than start
            Lambdas = full(x0)
        return SwitchingSearch(Lambdas=Lambdas, objective=self.objective(q, Lambdas),
                               evaluations=int(result.nfev), iterations=int(result.nit),
                               converged=bool(result.success))




_ZERO_LAMBDA = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


def _arc(x, y, theta, v, w, tau):
    """Exact unicycle motion for constant (v, w) over tau (scalar fast path)."""
    if abs(w) < 1e-12:
        return x + v * tau * math.cos(theta), y + v * tau * math.sin(theta), theta
    th = theta + w * tau
    return (x + v / w * (math.sin(th) - math.sin(theta)),
            y - v / w * (math.cos(th) - math.cos(theta)), th)


# ---------------------------------------------------------------------------------------------
# The loop
# ---------------------------------------------------------------------------------------------


class PlanFollower:
    """What a sampled-data loop applies given each solve's plan: the rule of :func:`run_mpc`
    and of the formation loop, and the one place where a control reaches the plant.

    A successful plan's first control is applied and the plan is remembered; after a failure
    the loop applies what remains of the last accepted plan (its free controls, then its tail
    law), and past that plan's horizon ``fallback_law(q)`` at the measured state.  Whatever
    produced it, the control is checked (``m`` finite numbers) and clipped to
    ``[u_min, u_max]``; ``source`` and ``clipped`` say what happened.

    Parameters
    ----------
    fallback_law : callable
        ``fallback_law(q) -> u`` (NumPy).
    u_min, u_max : array_like, shape (m,), optional
        The bounds every control is clipped to (default: unbounded).  ``m`` is read from
        them, or from the first control when neither is given.

    Attributes
    ----------
    previous : Plan or None
        The last accepted plan, for warm starts.
    since_success : int
        Sampling intervals since it was accepted.
    source : str
        What produced the last control: ``"plan"``, ``"previous plan"`` (a later row of the
        last accepted plan) or ``"fallback"``.
    clipped : float
        How far the last control lay outside the bounds before clipping (0 within them).

    Raises
    ------
    ValueError
        For a fallback law that is not callable or bounds that are not of one length with
        ``u_min <= u_max``.
    """

    def __init__(self, fallback_law, u_min=None, u_max=None):
        if not callable(fallback_law):
            raise ValueError("fallback_law must be callable: fallback_law(q) -> u")
        self.fallback_law = fallback_law
        self.u_min, self.u_max = _bounds(u_min, u_max)
        self.previous: Plan | None = None
        self.since_success = 0
        self.source = ""
        self.clipped = 0.0

    def control(self, plan: Plan, q) -> np.ndarray:
        """The control to apply on the coming sampling interval, within the bounds.

        Parameters
        ----------
        plan : Plan
            The plan just computed from the measured state ``q``.
        q : array_like
            The measured state.

        Returns
        -------
        numpy.ndarray

        Raises
        ------
        ValueError
            If the plan's row or the fallback law's value is not ``m`` finite numbers.
        """
        if plan.success:
            self.previous, self.since_success = plan, 0
            u, self.source = plan.u[0], "plan"
        else:
            self.since_success += 1
            if self.previous is not None and self.since_success < len(self.previous.u):
                u, self.source = self.previous.u[self.since_success], "previous plan"
            else:
                u, self.source = self.fallback_law(q), "fallback"
        return self.bound(u, f"the {self.source}'s control")

    def bound(self, u, name: str = "u") -> np.ndarray:
        """``u`` checked and clipped to the bounds (``clipped`` records by how much).

        Parameters
        ----------
        u : array_like, shape (m,)
            A control.
        name : str
            What produced it, for the error message.

        Returns
        -------
        numpy.ndarray, shape (m,)

        Raises
        ------
        ValueError
            If ``u`` is not ``m`` finite numbers.
        """
        size = self.u_min.size if self.u_min is not None else np.size(u)
        u = law_output(u, name, size)
        if self.u_min is None:
            self.u_min, self.u_max = np.full(size, -np.inf), np.full(size, np.inf)
        assert self.u_max is not None
        bounded = np.clip(u, self.u_min, self.u_max)
        self.clipped = float(np.max(np.abs(bounded - u), initial=0.0))
        return bounded


def _bounds(u_min, u_max) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Control bounds as two float arrays of one length (``None`` for both when neither is
    given; an absent one is unbounded)."""
    if u_min is None and u_max is None:
        return None, None
    lower = None if u_min is None else real_array(u_min, "u_min", finite=False).ravel()
    upper = None if u_max is None else real_array(u_max, "u_max", finite=False).ravel()
    lower = np.full(upper.size, -np.inf) if lower is None else lower    # type: ignore[union-attr]
    upper = np.full(lower.size, np.inf) if upper is None else upper
    if lower.shape != upper.shape:
        raise ValueError(f"u_min and u_max must have one length; got {lower.size} and "
                         f"{upper.size}")
    if np.any(lower > upper):
        raise ValueError(f"u_min {lower} must not exceed u_max {upper}")
    return lower, upper


def control_bounds(optimizer) -> tuple[np.ndarray, np.ndarray]:
    """The bounds a loop holds every control of ``optimizer`` to: its ``u_min`` and ``u_max``
    attributes (infinite where it has none), ``model.m`` entries each.

    Parameters
    ----------
    optimizer : Optimizer

    Returns
    -------
    u_min, u_max : numpy.ndarray, shape (m,)

    Raises
    ------
    ValueError
        For bounds of another length than the model's controls, or ``u_min > u_max``.
    """
    m = optimizer.model.m
    lower, upper = _bounds(getattr(optimizer, "u_min", None), getattr(optimizer, "u_max", None))
    if lower is None or upper is None:
        return np.full(m, -np.inf), np.full(m, np.inf)
    if lower.shape != (m,):
        raise ValueError(f"optimizer.u_min and u_max must have {m} entries (the model's "
                         f"controls); got {lower.size}")
    return lower, upper


class Recorder:
    """One record per step of a loop, kept column by column and returned as arrays.

    Parameters
    ----------
    *names : str
        The fields every record holds.

    Examples
    --------
    >>> record = Recorder("t", "u")
    >>> record.add(t=0.0, u=[1.0, 2.0])
    >>> record.add(t=0.1, u=[0.5, 0.5])
    >>> record.array("u").shape
    (2, 2)
    """

    def __init__(self, *names: str):
        if not names or any(not isinstance(n, str) or not n for n in names):
            raise ValueError("names must be non-empty field names")
        self._columns: dict[str, list] = {name: [] for name in names}

    def add(self, **values) -> None:
        """Append one record; every field must be given, and no other.

        Parameters
        ----------
        **values
            One value per field.

        Raises
        ------
        ValueError
            If a field is missing or unknown.
        """
        if set(values) != set(self._columns):
            raise ValueError(f"a record needs exactly the fields {sorted(self._columns)}; got "
                             f"{sorted(values)}")
        for name, value in values.items():
            self._columns[name].append(value)

    def array(self, name: str, dtype=None) -> np.ndarray:
        """The field ``name`` over all records, stacked into an array.

        Parameters
        ----------
        name : str
            A field.
        dtype : numpy.dtype, optional

        Returns
        -------
        numpy.ndarray
        """
        return np.array(self._column(name), dtype=dtype)

    def items(self, name: str) -> tuple:
        """The field ``name`` over all records, as a tuple (for ragged values).

        Parameters
        ----------
        name : str
            A field.

        Returns
        -------
        tuple
        """
        return tuple(self._column(name))

    def _column(self, name: str) -> list:
        if name not in self._columns:
            raise ValueError(f"unknown field {name!r}; the fields are {sorted(self._columns)}")
        return self._columns[name]

    def __len__(self) -> int:
        return len(next(iter(self._columns.values())))


@single_threaded_call
def run_mpc(optimizer: Optimizer, q0, t_final: float, plant: KinematicModel | None = None,
            plant_substeps: int = 20, disturbance=None, progress=None, stop=None,
            measurement=None, actuation=None, delay: int = 0) -> MPCResult:
    """Closed loop of the sampled-data MPC (4.2) with the optimiser ``optimizer``.

    The loop runs with one BLAS and OpenMP thread (its arrays hold a few numbers; more threads
    only compete for the cores with other work), and restores the caller's limits after.

    Parameters
    ----------
    optimizer : Optimizer
        Built once: :class:`SampledDataMPC`, :class:`BangBangMPC`, :func:`stabilizer`, or any
        object with the members of :class:`Optimizer`.
    q0 : array_like, shape (n,)
        Initial state (angles wrapped to ``(-pi, pi]``).
    t_final : float
        Length of the run (s), a multiple of ``optimizer.delta``.
    plant : KinematicModel, optional
        The simulated plant; by default the optimiser's ``model``.
    plant_substeps : int
        RK4 steps per sampling interval of the plant simulation.
    disturbance : callable, optional
        ``disturbance(i, q, u) -> offset``, a finite ``(n,)`` array added to the state after
        each interval.
    progress : callable, optional
        Called as ``progress(i, steps)`` after each sampling interval.
    stop : callable, optional
        ``stop(q) -> bool`` checked at each sampling instant after the first; the run ends
        early (shorter arrays) when it returns True.
    measurement : callable, optional
        ``measurement(i, q) -> q_measured``: what the optimiser sees at step ``i`` instead of
        the plant's state (e.g. the state plus seeded noise).  ``q`` stays the true state.
    actuation : callable, optional
        ``actuation(i, u) -> u_applied``: what reaches the plant instead of the computed
        control (e.g. plus seeded noise, then clipped to the actuator's limits).  The loop's
        own controls are within the optimiser's bounds; what the hook returns is applied as
        it is and recorded (``MPCResult.u`` against ``MPCResult.commanded``;
        ``MPCResult.bound_excess`` says how far it left the bounds).
    delay : int, default 0
        Computation delay in sampling intervals: the control computed from the measurement at
        ``t_i`` is applied on ``[t_{i + delay}, t_{i + delay + 1})``; the plant holds zero
        controls until the first one arrives.  ``MPCResult.u`` holds the applied controls.

    Returns
    -------
    MPCResult

    Raises
    ------
    ValueError
        For bad arguments, an optimiser that lacks a member of the protocol, a plant whose
        states or controls differ in number from the optimiser's model, a plan or fallback
        law whose control is not ``m`` finite numbers, or a disturbance, measurement or
        actuation that returns a non-finite value of the wrong shape.
    """
    _check_optimizer(optimizer)
    delta = positive_number(optimizer.delta, "optimizer.delta")
    plant = plant or optimizer.model
    if not isinstance(plant, KinematicModel):
        raise ValueError(f"plant must be a KinematicModel; got {short(plant)}")
    if (plant.n, plant.m) != (optimizer.model.n, optimizer.model.m):
        raise ValueError(f"plant has {plant.n} states and {plant.m} controls, but the "
                         f"optimizer's model {optimizer.model.n} and {optimizer.model.m}: the "
                         "plant must take the optimiser's controls and give it its states")
    q = plant.wrap(real_array(q0, "q0", shape=(plant.n,)))
    steps = steps_of(t_final, delta, "t_final", "delta")
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    for name, value in (("disturbance", disturbance), ("progress", progress), ("stop", stop),
                        ("measurement", measurement), ("actuation", actuation)):
        callable_or_none(value, name)
    delay = nonnegative_integer(delay, "delay")
    m = optimizer.model.m
    u_min, u_max = control_bounds(optimizer)
    # controls computed but not yet applied: (control, source, clipped)
    pending = [(np.clip(np.zeros(m), u_min, u_max), "delay", 0.0)] * delay
    follower = PlanFollower(optimizer.fallback_law, u_min, u_max)
    h = delta / plant_substeps
    plant_interval = _plant_interval(plant, optimizer.running_cost, h, plant_substeps)
    steps_record = Recorder("u", "commanded", "source", "clipped", "solve_time", "status",
                            "fallback", "iterations", "predicted_cost", "interval_cost", "path")
    plans = Recorder("states", "controls")
    states = [q.copy()]
    def checked(function, i, value, name, size):
        try:
            return real_array(function(i, value), name, shape=(size,))
        except ValueError as error:
            raise ValueError(f"{error} (returned at step {i})") from None

    for i in range(steps):
        seen = q if measurement is None else plant.wrap(
            checked(measurement, i, q, "measurement(i, q)", plant.n))
        plan = optimizer.solve(i * delta, seen, follower.previous)
        pending.append((follower.control(plan, seen), follower.source, follower.clipped))
        commanded, source, clipped = pending.pop(0)
        u = commanded
        if actuation is not None:
            u = checked(actuation, i, commanded.copy(), "actuation(i, u)", m)
        path, interval_cost = plant_interval(q, u)
        path = np.asarray(path).T
        steps_record.add(u=u, commanded=commanded, source=source, clipped=clipped,
                         solve_time=plan.solve_time, status=plan.status,
                         fallback=not plan.success, iterations=plan.iterations,
                         predicted_cost=plan.cost if plan.success else np.nan,
                         interval_cost=float(interval_cost), path=path)
        if plan.success:
            plans.add(states=plan.q, controls=np.asarray(plan.u))
        q = path[-1].copy()
        if disturbance is not None:
            q = q + checked(lambda i, q, u=u: disturbance(i, q, u), i, q,
                            "disturbance(i, q, u)", plant.n)
        q = plant.wrap(q)
        states.append(q.copy())
        if progress is not None:
            progress(i + 1, steps)
        if stop is not None and stop(q):
            break
    done = len(steps_record)
    within = h * np.arange(1, plant_substeps + 1)
    fine_t = np.r_[0.0, (within + delta * np.arange(done)[:, None]).ravel()]
    interval_costs = steps_record.array("interval_cost")
    return MPCResult(
        t=delta * np.arange(len(states)), q=np.array(states), u=steps_record.array("u"),
        solve_times=steps_record.array("solve_time"), statuses=steps_record.items("status"),
        fallback=steps_record.array("fallback", dtype=bool),
        iterations=steps_record.array("iterations"),
        predicted_costs=steps_record.array("predicted_cost", dtype=float),
        predictions=plans.items("states"), predicted_controls=plans.items("controls"),
        closed_loop_cost=float(interval_costs.sum()), fine_t=fine_t,
        fine_q=np.vstack([states[0][None, :]] + list(steps_record.items("path"))),
        interval_costs=interval_costs, sources=steps_record.items("source"),
        clipped=steps_record.array("clipped", dtype=float),
        commanded=steps_record.array("commanded", dtype=float).reshape(done, m),
        u_min=u_min, u_max=u_max,
    )


def stabilize(q0, t_final: float = 20.0, delta: float | None = None, Tp: float | None = None,
              Tc: float | None = None, u_bound: float | None = None, substeps: int | None = None,
              design: StabilizingDesign | None = None, solver: str | None = None,
              jit: bool | None = None, obstacles=None, margin: float | None = None,
              plant_substeps: int = 20, optimizer: SampledDataMPC | None = None, stop=None,
              progress=None, **loop) -> MPCResult:
    """Point stabilisation of the unicycle by MPC, Section 6.2, optionally among disc obstacles.

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial configuration ``(x, y, theta)``; the heading is wrapped to ``(-pi, pi]``.
    t_final : float
        Length of the run (s), a multiple of ``delta``.
    delta, Tp, Tc, u_bound, substeps, design, solver, jit, margin
        The options of :func:`stabilizer` (defaults: the thesis' design parameters).  Give
        them *or* a prebuilt ``optimizer``: beside an ``optimizer`` an option is accepted only
        if it equals what the optimiser was built with, and otherwise refused.
    obstacles : sequence of Disc, optional
        Disc obstacles (:class:`~thesislib.obstacles.Disc`), at rest or moving at constant
        velocity, known to the controller.  Without an ``optimizer`` one is built with a slot
        for each; a prebuilt ``optimizer`` must have enough ``obstacle_slots`` and a
        ``max_obstacle_speed`` at least the fastest disc's (else the margin would not cover
        the motion between samples), and is refused otherwise.
    plant_substeps : int
        RK4 steps per sampling interval of the plant simulation.
    optimizer : SampledDataMPC, optional
        Built once by :func:`stabilizer`, to run many initial states without rebuilding it.
    stop, progress : callable, optional
        As for :func:`run_mpc`.
    **loop
        ``plant``, ``disturbance``, ``measurement``, ``actuation`` and ``delay`` of
        :func:`run_mpc` (noise, model mismatch and computation delay).

    Returns
    -------
    MPCResult
        The closed loop of :func:`run_mpc`; with obstacles, ``min_clearance`` and
        ``clearance_certificate`` say how close the fine plant trajectory came to them.

    Raises
    ------
    ValueError
        For a bad ``q0`` or option, an obstacle that covers the start (with its margin) or
        comes within its margin of the goal during the run, or an option that contradicts the
        prebuilt ``optimizer``.

    Examples
    --------
    >>> run = stabilize([0.0, 1.0, 1.5707963], t_final=6.0)
    >>> 4.0 < run.first_entry(TargetSet()) < 6.0
    True
    """
    q0 = unicycle.wrap(real_array(q0, "q0", shape=(3,)))
    unknown = set(loop) - {"plant", "disturbance", "measurement", "actuation", "delay"}
    if unknown:
        raise ValueError(f"unknown options {sorted(unknown)}; stabilize takes the options of "
                         "stabilizer and plant, disturbance, measurement, actuation and delay")
    given: dict[str, Any] = {name: value for name, value in (
        ("delta", delta), ("Tp", Tp), ("Tc", Tc), ("u_bound", u_bound), ("substeps", substeps),
        ("design", design), ("solver", solver), ("jit", jit), ("margin", margin))
        if value is not None}
    discs = () if obstacles is None else _discs(obstacles)
    if optimizer is None:
        optimizer = stabilizer(**given, obstacle_slots=len(discs),
                               max_obstacle_speed=max((d.speed for d in discs), default=0.0))
    else:
        _check_prebuilt(optimizer, given)
    built = getattr(optimizer, "build_options", {})
    slots, fastest = built.get("obstacle_slots", 0), built.get("max_obstacle_speed", 0.0)
    if len(discs) > slots:
        raise ValueError(f"obstacles: {len(discs)} discs, but the prebuilt optimizer has "
                         f"{slots} obstacle slots; build it with stabilizer(obstacle_slots="
                         f"{len(discs)})")
    if any(d.speed > fastest + 1e-12 for d in discs):
        raise ValueError(f"obstacles: a disc moves faster than the prebuilt optimizer's "
                         f"max_obstacle_speed={fastest}, which its margin was sized for; build it "
                         "with a larger max_obstacle_speed")
    clearance = built.get("margin", 0.0)
    steps_of(t_final, optimizer.delta, "t_final", "delta")
    _check_clear_of(discs, q0, clearance, float(t_final))
    loop_optimizer = (_SceneOptimizer(optimizer, obstacle_parameters(discs, slots)) if slots
                      else optimizer)
    run = run_mpc(loop_optimizer, q0, t_final, plant_substeps=plant_substeps, stop=stop,
                  progress=progress, **loop)
    if not discs:
        return run
    clearances = np.array([disc.distance(run.fine_q, run.fine_t) for disc in discs])
    h = optimizer.delta / plant_substeps
    speeds = _step_speeds(loop.get("plant", optimizer.model), run, plant_substeps)
    # over each fine step: the nearer end's clearance less half the relative displacement
    ends = np.minimum(clearances[:, :-1], clearances[:, 1:])
    slack = (speeds[None, :] + np.array([d.speed for d in discs])[:, None]) * h / 2
    return replace(run, obstacles=discs, min_clearance=float(clearances.min()),
                   clearance_certificate=float(np.min(ends - slack)))


def _step_speeds(plant: KinematicModel, run: MPCResult, substeps: int) -> np.ndarray:
    """The plant's largest planar speed over each fine step of ``run``, under the control
    applied on its sampling interval (at the step's two ends)."""
    controls = np.repeat(run.u, substeps, axis=0).T
    assert run.fine_q is not None
    before = np.asarray(plant.f(run.fine_q[:-1].T, controls), dtype=float)[:2]
    after = np.asarray(plant.f(run.fine_q[1:].T, controls), dtype=float)[:2]
    return np.maximum(np.linalg.norm(before, axis=0), np.linalg.norm(after, axis=0))


#: Parameters per obstacle slot of :func:`stabilizer`: centre (2), velocity (2), radius.
OBSTACLE_PARAMETERS = 5
#: Where an unused slot's point obstacle sits (m): far from any scene of the book, near enough
#: that its constraint stays well scaled.
_FAR = 100.0


def obstacle_parameters(obstacles, slots: int) -> np.ndarray:
    """The parameter vector of :func:`stabilizer`'s obstacle slots for a set of discs.

    Each slot holds ``(cx, cy, vx, vy, radius)``; unused slots hold a disc of radius 0 at
    (100, 100) m (its constraint ``margin^2 - |p - c|^2 <= 0`` never binds).

    Parameters
    ----------
    obstacles : sequence of Disc
    slots : int
        Number of slots, at least ``len(obstacles)``.

    Returns
    -------
    numpy.ndarray, shape (5 slots,)
    """
    discs = _discs(obstacles)
    slots = nonnegative_integer(slots, "slots")
    if len(discs) > slots:
        raise ValueError(f"slots={slots} is fewer than the {len(discs)} obstacles")
    rows = [(*d.centre, *d.velocity, d.radius) for d in discs]
    rows += [(_FAR, _FAR, 0.0, 0.0, 0.0)] * (slots - len(discs))
    return np.array(rows, dtype=float).ravel()


class _SceneOptimizer:
    """A prebuilt optimiser bound to one scene's parameters for one run (the Optimizer
    protocol of :func:`run_mpc`)."""

    def __init__(self, optimizer: SampledDataMPC, parameters: np.ndarray):
        self._optimizer, self._parameters = optimizer, parameters
        self.delta, self.model = optimizer.delta, optimizer.model
        self.fallback_law, self.running_cost = optimizer.fallback_law, optimizer.running_cost
        self.u_min, self.u_max = optimizer.u_min, optimizer.u_max

    def solve(self, t: float, q, previous: Plan | None) -> Plan:
        return self._optimizer.solve(t, q, previous, parameters=self._parameters)


def _discs(obstacles) -> tuple:
    """The obstacles as a tuple of :class:`~thesislib.obstacles.Disc`, or a ValueError."""
    if isinstance(obstacles, Disc):
        obstacles = (obstacles,)
    try:
        discs = tuple(obstacles)
    except TypeError:
        raise ValueError(f"obstacles must be a sequence of obstacles.Disc; got {short(obstacles)}"
                         ) from None
    for disc in discs:
        if not isinstance(disc, Disc):
            raise ValueError(f"obstacles must be obstacles.Disc objects; got {short(disc)}")
    return discs


def _check_clear_of(discs, q0, clearance: float, t_final: float) -> None:
    """Refuse obstacles that cover the start (at t = 0, with the margin) or come within the
    margin of the goal's target set Sigma during the run (exact for constant velocities)."""
    sigma = TargetSet()
    for disc in discs:
        if disc.distance(q0[:2], 0.0) <= clearance:
            raise ValueError(f"obstacles: {disc} covers the start {q0[:2].tolist()} (with the "
                             f"margin {clearance:.3g} m); move the obstacle or the start")
        if disc.closest_approach((0.0, 0.0), 0.0, t_final) <= clearance + sigma.radius:
            raise ValueError(f"obstacles: {disc} comes within {clearance + sigma.radius:.3g} m of "
                             f"the goal during the run (0 to {t_final:g} s), so the goal cannot "
                             "be reached safely; move the obstacle or shorten the run")


def stabilizer(delta: float = 0.1, Tp: float = DEFAULT_TP, Tc: float | None = None,
               u_bound: float = 1.0, substeps: int = 2,
               design: StabilizingDesign = THESIS_DESIGN, solver: str = "fatrop",
               jit: bool | None = None, obstacle_slots: int = 0, max_obstacle_speed: float = 0.0,
               margin: float | None = None, safeguard: bool = False) -> SampledDataMPC:
    """The unicycle's point-stabilising optimiser of :func:`stabilize` (Section 6.2), built once.

    L (6.8), ``terminal_weight * W`` (6.9), S (6.6)/(7.21) and k_aux (6.5) as tail and
    fallback, from ``design``; the unicycle (6.1) with ``|v|, |w| <= u_bound``.  k_aux's turn
    rate is limited to ``min(design.kaux.w_max, u_bound)``, so that the tail and the fallback
    stay within the bounds (with the thesis' ``u_bound = 1`` this is the design's k_aux).

    With ``obstacle_slots``, disc obstacles become constraints at every predicted sampling
    instant: the position keeps ``margin`` from each disc's boundary, the disc where it will
    be at that instant (constant velocity).  The discs are parameters of the problem
    (:func:`obstacle_parameters`), so one optimiser serves every scene.  Between sampling
    instants the robot moves at most ``u_bound delta`` and a disc ``speed delta``, so a
    clearance of ``(u_bound + speed) delta / 2`` at the instants keeps the continuous path
    clear; the default margin adds 0.02 m to that for the difference between the
    optimiser's integrator and the plant.  With obstacle slots the fallback (past the last
    accepted plan) brakes to a stop instead of k_aux, which ignores obstacles.

    Parameters
    ----------
    delta, Tp, Tc : float
        Sampling time and horizons (s), see :class:`SampledDataMPC`.
    u_bound : float
        ``|v|, |w| <= u_bound``.
    substeps : int
        RK4 steps per interval inside the optimiser.
    design : StabilizingDesign
        Terminal cost, terminal set and k_aux (tail and fallback).
    solver : {"fatrop", "ipopt", "sqp", "rti"}, default "fatrop"
        The NLP solver, see :class:`SampledDataMPC`.
    jit : bool or None, default None
        Compile the problem's functions (``None``: when a C compiler is found), see
        :class:`SampledDataMPC`.
    obstacle_slots : int, default 0
        How many disc obstacles (:class:`~thesislib.obstacles.Disc`) the problem has room for.
    max_obstacle_speed : float, default 0
        The fastest disc (m/s) the margin is sized for.
    margin : float, optional
        Clearance (m) kept from every disc at the sampling instants; default
        ``(u_bound + max_obstacle_speed) delta / 2 + 0.02``.  A margin below
        ``(u_bound + max_obstacle_speed) delta / 2`` would keep the discs clear only at the
        sampling instants, and is refused.
    safeguard : bool, default False
        Keep the candidate of the decrease argument when it is cheaper than the solver's plan
        (``candidate_law`` of :class:`SampledDataMPC`, with k_aux): the optimal cost then rises
        by at most what SC5a allows between two samples, even where the solver lands in a
        worse local minimum (Chapter 6, "What the checks prove").  Needs ``Tc = Tp``.

    Returns
    -------
    SampledDataMPC
        With ``design`` and ``build_options`` recording the arguments, so that
        :func:`stabilize` can check options given beside it.

    Raises
    ------
    ValueError
        For a bad option, a ``margin`` below the between-samples bound, or a design whose
        k_aux creep speed exceeds ``u_bound``.
    """
    if not (isinstance(u_bound, numbers.Real) and np.isfinite(u_bound) and u_bound > 0):
        raise ValueError(f"u_bound must be a positive number; got {u_bound!r}")
    if not isinstance(design, StabilizingDesign):
        raise ValueError(f"design must be a StabilizingDesign; got {design!r}")
    delta = positive_number(delta, "delta")
    slots = nonnegative_integer(obstacle_slots, "obstacle_slots")
    fastest = nonnegative_number(max_obstacle_speed, "max_obstacle_speed")
    between_samples = (float(u_bound) + fastest) * delta / 2
    margin = (between_samples + 0.02 if margin is None
              else nonnegative_number(margin, "margin"))
    if slots and margin < between_samples:
        raise ValueError(f"margin={margin:g} m keeps the discs clear only at the sampling "
                         f"instants: between them the robot and a disc close in by up to "
                         f"(u_bound + max_obstacle_speed) delta / 2 = {between_samples:g} m; "
                         "give a margin at least that (the default adds 0.02 m to it)")
    if design.kaux.creep_speed > u_bound:
        raise ValueError(f"design.kaux.creep_speed={design.kaux.creep_speed:g} exceeds "
                         f"u_bound={u_bound:g}: the tail and fallback law k_aux would leave the "
                         "control bounds; give a design whose creep speed is within them")
    # k_aux as tail and fallback, with its turn rate within the bounds (w_max = u_bound when
    # the design's is larger): every control it gives is one the plant may receive
    kaux = replace(design.kaux, w_max=min(design.kaux.w_max, float(u_bound)))

    def weighted_terminal_cost(q, ops):
        return design.terminal_cost(q, ops, 1e-10)

    def obstacle_constraint(q, t, p, ops):
        rows = []
        for j in range(slots):
            cx, cy, vx, vy, radius = (p[OBSTACLE_PARAMETERS * j + i] for i in range(5))
            dx, dy = q[0] - (cx + vx * t), q[1] - (cy + vy * t)
            rows.append((radius + margin) ** 2 - dx**2 - dy**2)
        return rows

    def brake(q):
        return np.zeros(2)

    if not isinstance(safeguard, bool):
        raise ValueError(f"safeguard must be True or False; got {safeguard!r}")
    law = k_aux_law(kaux)

    def candidate_law(q):
        return np.asarray(law(q, np), dtype=float).ravel()

    optimizer = SampledDataMPC(
        unicycle, thesis_running_cost, delta=delta, Tc=Tc, Tp=Tp,
        terminal_set=design.terminal_set,
        terminal_cost=weighted_terminal_cost if design.terminal_weight > 0 else None,
        tail=law, fallback=brake if slots else None, u_min=(-u_bound, -u_bound),
        u_max=(u_bound, u_bound), substeps=substeps,
        timed_constraint=obstacle_constraint if slots else None,
        n_parameters=OBSTACLE_PARAMETERS * slots, solver=solver, jit=jit,
        candidate_law=candidate_law if safeguard else None)
    optimizer.design = design
    optimizer.build_options = {"delta": float(delta), "Tp": float(Tp),
                               "Tc": float(Tp if Tc is None else Tc), "u_bound": float(u_bound),
                               "substeps": int(substeps), "design": design, "solver": solver,
                               "jit": optimizer.compiled, "obstacle_slots": slots,
                               "max_obstacle_speed": fastest, "margin": float(margin),
                               "safeguard": safeguard}
    return optimizer


def _check_prebuilt(optimizer, given: dict) -> None:
    """Refuse options that contradict a prebuilt optimiser (or that it cannot be checked for)."""
    if not given:
        return
    built = getattr(optimizer, "build_options", None)
    if built is None:
        raise ValueError(f"options {sorted(given)} were given beside a prebuilt optimizer that "
                         "does not record its options; pass them to the optimiser's constructor "
                         "instead")
    for name, value in given.items():
        exact = name in ("design", "solver", "jit")
        same = value == built[name] if exact else math.isclose(
            float(value), float(built[name]), rel_tol=1e-12, abs_tol=1e-12)
        if not same:
            raise ValueError(f"{name}={value!r} contradicts the prebuilt optimizer, built with "
                             f"{name}={built[name]!r}; pass one or the other")


def _plant_interval(model: KinematicModel, cost_of, h: float, substeps: int) -> ca.Function:
    """The plant over one sampling interval: ``substeps`` RK4 steps of ``[f; L]``, compiled in
    CasADi (independent of the optimiser's own discretisation).  Returns the states after each
    step and the running cost of the interval."""
    q = ca.SX.sym("q", model.n)
    u = ca.SX.sym("u", model.m)
    x = ca.vertcat(q, 0)

    def rhs(state):
        return ca.vertcat(model.f_casadi(state[: model.n], u), cost_of(state[: model.n], u, ca))

    states = []
    for _ in range(substeps):
        x = rk4_step(rhs, x, h)
        states.append(x[: model.n])
    return ca.Function("plant_interval", [q, u], [ca.horzcat(*states), x[model.n]])
