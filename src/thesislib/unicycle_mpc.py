"""The unicycle's MPC designs of Chapters 5, 6 and 9, on top of the generic MPC.

* :class:`BangBangMPC` - the bang-bang feedbacks (5.20)-(5.21), their switching parameters
  chosen by Nelder-Mead (Chapter 5).
* :class:`HeadingTerminalSet` and :class:`StabilizingDesign` - the terminal set S (6.6)/(7.21)
  and the design parameters of the point-stabilising MPC of Section 6.2 (:data:`THESIS_DESIGN`).
* :func:`stabilizer` and :func:`stabilize` - that MPC built once as a
  :class:`~thesislib.mpc.SampledDataMPC`, and its closed loop, optionally among disc
  obstacles (Chapter 9; :func:`obstacle_parameters`).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from ._validate import (
    check_prebuilt,
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
    steps_of,
)
from .feedback import BangBangFeedback, KAuxParameters, TargetSet, k_aux_law, k_aux_scalar
from .geometry import wrap_angle
from .models import unicycle
from .mpc import MPCResult, Plan, SampledDataMPC, horizon_steps, run_mpc
from .mpc.loop import fine_step_speeds
from .obstacles import Disc, as_obstacles, disc_constraint, sampled_clearance
from .ocp import running_cost as thesis_running_cost
from .ocp import terminal_cost

__all__ = [
    "DEFAULT_TP",
    "HeadingTerminalSet",
    "StabilizingDesign",
    "THESIS_DESIGN",
    "BangBangMPC",
    "SwitchingSearch",
    "stabilize",
    "stabilizer",
    "OBSTACLE_PARAMETERS",
    "obstacle_parameters",
]


#: The thesis' horizon T = pi / w_max = pi (5.4)/(6.7) rounded *up* to the sampling grid of
#: delta = 0.1 s, so that a half turn at w_max = 1 still fits in the horizon.
DEFAULT_TP = 3.2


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

    Raises
    ------
    ValueError
        If ``tolerance`` is not in ``(0, pi)``, ``ball_radius`` is negative or not a number, or
        ``target`` is not a :class:`~thesislib.feedback.TargetSet`.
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
        wrapped = wrap_angle(theta, ca)
        sigma = ca.fmax(x**2 + y**2 - self.target.radius**2, wrapped**2 - self.target.heading**2)
        least = ca.fmin(heading, sigma)
        if self.ball_radius > 0:
            least = ca.fmin(least, x**2 + y**2 - self.ball_radius**2)
        return least


@dataclass(frozen=True)
class StabilizingDesign:
    """The design parameters of the unicycle's point-stabilising MPC (Section 6.2) that the
    stability conditions SC1-SC5 are about.

    The defaults are the thesis' design (with the heading tolerance the book chose, since the
    printed (6.6) lost it).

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

    Raises
    ------
    ValueError
        If ``terminal_weight`` or ``corner`` is negative or not a number, ``heading_tolerance``
        is not in ``(0, pi)``, or ``kaux`` or ``target`` is of the wrong type.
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
        As for :class:`~thesislib.mpc.SampledDataMPC`.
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

    Raises
    ------
    ValueError
        For an unknown ``tail``, a ``feedback`` or ``terminal_set`` of the wrong type, horizons
        that are not multiples of ``delta`` (or ``Tc > Tp``), a ``max_evaluations`` that is not
        a positive integer, ``quadrature_points`` other than 3 or 5, or a ``penalty`` that is
        not positive.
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

        Raises
        ------
        ValueError
            If ``q`` is not three finite numbers.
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

        Raises
        ------
        ValueError
            If ``q`` is not three finite numbers or ``start`` not ``Nc x 2 x 4`` finite numbers.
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
        As for :func:`~thesislib.mpc.run_mpc`.
    **loop
        ``plant``, ``disturbance``, ``measurement``, ``actuation`` and ``delay`` of
        :func:`~thesislib.mpc.run_mpc` (noise, model mismatch and computation delay).

    Returns
    -------
    MPCResult
        The closed loop of :func:`~thesislib.mpc.run_mpc`; with obstacles, ``min_clearance`` and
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
    discs = () if obstacles is None else as_obstacles(obstacles, kinds=(Disc,))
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
    speeds = fine_step_speeds(loop.get("plant", optimizer.model), run, plant_substeps)
    least, certificate = sampled_clearance(discs, run.fine_q, run.fine_t, speeds,
                                           optimizer.delta / plant_substeps)
    return replace(run, obstacles=discs, min_clearance=least, clearance_certificate=certificate)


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

    Raises
    ------
    ValueError
        If ``obstacles`` are not :class:`~thesislib.obstacles.Disc` objects, or ``slots`` is not
        a non-negative integer at least their number.
    """
    discs = as_obstacles(obstacles, kinds=(Disc,))
    slots = nonnegative_integer(slots, "slots")
    if len(discs) > slots:
        raise ValueError(f"slots={slots} is fewer than the {len(discs)} obstacles")
    rows = [disc.parameters() for disc in discs]
    rows += [(_FAR, _FAR, 0.0, 0.0, 0.0)] * (slots - len(discs))
    return np.array(rows, dtype=float).ravel()


class _SceneOptimizer:
    """A prebuilt optimiser bound to one scene's parameters for one run (the Optimizer
    protocol of :func:`~thesislib.mpc.run_mpc`)."""

    def __init__(self, optimizer: SampledDataMPC, parameters: np.ndarray):
        self._optimizer, self._parameters = optimizer, parameters
        self.delta, self.model = optimizer.delta, optimizer.model
        self.fallback_law, self.running_cost = optimizer.fallback_law, optimizer.running_cost
        self.u_min, self.u_max = optimizer.u_min, optimizer.u_max

    def solve(self, t: float, q, previous: Plan | None) -> Plan:
        return self._optimizer.solve(t, q, previous, parameters=self._parameters)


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
        Sampling time and horizons (s), see :class:`~thesislib.mpc.SampledDataMPC`.
    u_bound : float
        ``|v|, |w| <= u_bound``.
    substeps : int
        RK4 steps per interval inside the optimiser.
    design : StabilizingDesign
        Terminal cost, terminal set and k_aux (tail and fallback).
    solver : {"fatrop", "ipopt", "sqp", "rti"}, default "fatrop"
        The NLP solver, see :class:`~thesislib.mpc.SampledDataMPC`.
    jit : bool or None, default None
        Compile the problem's functions (``None``: when a C compiler is found), see
        :class:`~thesislib.mpc.SampledDataMPC`.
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
        (``candidate_law`` of :class:`~thesislib.mpc.SampledDataMPC`, with k_aux): the optimal
        cost then rises by at most what SC5a allows between two samples, even where the solver
        lands in a worse local minimum (Chapter 6, "What the checks prove").  Needs ``Tc = Tp``.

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
        # each slot's disc where it is at t, by the obstacle protocol's own constraint
        return [disc_constraint(p[OBSTACLE_PARAMETERS * j: OBSTACLE_PARAMETERS * (j + 1)],
                                q[:2], t, margin, ops)
                for j in range(slots)]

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
    check_prebuilt(given, built, "optimizer")
