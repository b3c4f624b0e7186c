"""Path following by MPC, Section 6.3.

The path ``(x_d(tau), y_d(tau))`` is turned into the trajectory of a virtual reference
vehicle, ``tau(t) = tau0 + nu t`` (6.12)-(6.13), with ``tau0`` the closest point of the path to
the robot (Figure 6.5).  Its heading and inputs follow from the path, (6.16)-(6.17)::

    theta_r = atan2(y_d', x_d'),   v_r = nu ||(x_d', y_d')||,
    w_r = nu (y_d'' x_d' - x_d'' y_d') / (x_d'^2 + y_d'^2).

The tracking error ``e = R(theta)^T (q_r - q)`` (the convention of (2.39), see
``thesislib.tracking``) obeys, linearised along the reference, the time-varying model (6.19)
with ``u1 = -v + v_r cos e3`` and ``u2 = w_r - w`` (6.20).  At every sampling instant the
controller discretises that model exactly (zero-order hold) over the horizon, solves the
quadratic programme (6.21)-(6.22) with DAQP, and applies the first ``(v, w)``.

The terminal weight of (6.21) is a Riccati solution at the reference point at the end of the
horizon: the continuous algebraic Riccati equation as the thesis prints it (``terminal="care"``,
the default) or the discrete one of the zero-order-hold model with the stage weights the QP uses
(``terminal="dare"``).  :func:`terminal_decrease` checks the decrease condition that the
stability remark after (6.22) relies on [CA98b] along the path, and :func:`value_decrease` the
decrease of the MPC's optimal cost along a closed loop on the linearised model.

The closed loop is the library's one loop, :func:`thesislib.mpc.run_mpc`: :func:`follow` hands
it the controller as an optimiser (:class:`PathFollowingOptimizer`, one control per plan, the
evasive control or the reference's feed-forward as its fallback law) and the plant as a model
integrated by :func:`thesislib.models.cost_interval`, the unicycle (2.17) or, with the noise of
Section 6.3.4, :data:`NOISY_UNICYCLE` with the noise of each interval as its further inputs.

The closed loops and the checks run with one BLAS thread (``thesislib._threads``): each of
their steps solves a Riccati equation of three states, which OpenBLAS's threads only slow down.

The thesis keeps ``nu`` constant within each problem; with ``speed_bounds`` the controller
also chooses ``nu`` in each problem, by a bounded scalar search over the QP's optimal cost plus
``speed_weight (nu - nu)^2``: the speed profile that Section 6.3.1 promises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import daqp
import numpy as np
from scipy.linalg import eigh, solve_discrete_are

from ._threads import single_threaded_call
from ._validate import (
    callable_or_none,
    check_prebuilt,
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
    speed_pairs,
    steps_of,
)
from ._validate import seed as seed_value
from .geometry import closest_point
from .lqr import _stabilisable, care, check_lq
from .models import KinematicModel, rk4_step, unicycle, unicycle_exact
from .mpc import MPCResult, Plan, Recorder, run_mpc
from .mpc.loop import fine_step_speeds
from .obstacles import Disc, as_obstacles, sampled_clearance
from .tracking import discretized_error_model, linearized_error_model, tracking_error

__all__ = [
    "WholePathSolution",
    "WholePathProblem",
    "Path",
    "figure_eight",
    "NoiseModel",
    "NOISY_UNICYCLE",
    "PathFollowingResult",
    "PathFollowingMPC",
    "PathFollowingOptimizer",
    "follow",
    "TERMINAL_COSTS",
    "terminal_weights",
    "TerminalDecrease",
    "terminal_decrease",
    "ValueDecrease",
    "value_decrease",
]

#: The terminal weights of :class:`PathFollowingMPC`: the continuous algebraic Riccati equation
#: printed after (6.22), and the discrete one of the sampled model with the QP's stage weights.
TERMINAL_COSTS = ("care", "dare")


@dataclass(frozen=True)
class Path:
    """A planar path ``tau -> (x_d(tau), y_d(tau))`` on ``tau_range``.

    Attributes
    ----------
    function : callable
        ``function(tau)`` accepts an array of parameters and returns an array ``(2, K)``.
    tau_range : (float, float)
        The parameter interval, increasing.
    derivative, second_derivative : callable, optional
        ``d/dtau`` and ``d^2/dtau^2`` of ``function``, with the same signature; central
        differences when omitted.
    symbolic : callable, optional
        ``symbolic(tau) -> (x, y)`` on a CasADi scalar, for problems that optimise over the
        path parameter (:class:`WholePathProblem`).

    Raises
    ------
    ValueError
        If ``function`` (or a given derivative or ``symbolic``) is not callable, ``tau_range``
        is not finite and increasing, or ``function`` or a derivative does not return a finite
        array of shape ``(2, K)``.
    """

    function: Callable
    tau_range: tuple[float, float]
    derivative: Callable | None = None
    second_derivative: Callable | None = None
    symbolic: Callable | None = None

    def __post_init__(self):
        if not callable(self.function):
            raise ValueError("path must be callable: path(tau) -> array of shape (2, K)")
        callable_or_none(self.derivative, "derivative")
        callable_or_none(self.second_derivative, "second_derivative")
        callable_or_none(self.symbolic, "symbolic")
        lo, hi = real_array(self.tau_range, "tau_range", shape=(2,))
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"tau_range must be finite and increasing; got {self.tau_range}")
        probe = np.asarray(self.function(np.linspace(lo, hi, 3)), dtype=float)
        if probe.shape != (2, 3) or not np.all(np.isfinite(probe)):
            raise ValueError(f"path(tau) must return a finite array of shape (2, K); got {probe.shape}")
        for name, method in (("derivative", self.derivative),
                             ("second_derivative", self.second_derivative)):
            if method is not None:
                probe = np.asarray(method(np.linspace(lo, hi, 3)), dtype=float)
                if probe.shape != (2, 3) or not np.all(np.isfinite(probe)):
                    raise ValueError(f"{name}(tau) must return a finite array of shape (2, K); "
                                     f"got {probe.shape}")

    def point(self, tau) -> np.ndarray:
        """Path points at the parameters ``tau``.

        Parameters
        ----------
        tau : float or array_like, shape (K,)
            Path parameters.

        Returns
        -------
        numpy.ndarray, shape (2, K)
        """
        return np.asarray(self.function(np.atleast_1d(np.asarray(tau, dtype=float))), dtype=float)

    def d1(self, tau) -> np.ndarray:
        """First derivative with respect to ``tau``.

        Parameters
        ----------
        tau : float or array_like, shape (K,)
            Path parameters.

        Returns
        -------
        numpy.ndarray, shape (2, K)
        """
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        if self.derivative is not None:
            return np.asarray(self.derivative(tau), dtype=float)
        h = 1e-5 * max(1.0, float(np.ptp(self.tau_range)))
        return (self.point(tau + h) - self.point(tau - h)) / (2 * h)

    def d2(self, tau) -> np.ndarray:
        """Second derivative with respect to ``tau``.

        Parameters
        ----------
        tau : float or array_like, shape (K,)
            Path parameters.

        Returns
        -------
        numpy.ndarray, shape (2, K)
        """
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        if self.second_derivative is not None:
            return np.asarray(self.second_derivative(tau), dtype=float)
        h = 1e-4 * max(1.0, float(np.ptp(self.tau_range)))
        return (self.point(tau + h) - 2 * self.point(tau) + self.point(tau - h)) / h**2

    def reference(self, tau, nu: float):
        """The reference vehicle at ``tau`` moving at ``d tau / dt = nu``.

        Parameters
        ----------
        tau : float or array_like, shape (K,)
            Path parameters.
        nu : float
            Path speed.

        Returns
        -------
        x, y, theta, v, w : numpy.ndarray, shape (K,)
            Position, heading, forward speed and turn rate of the reference.

        Raises
        ------
        ValueError
            Where the path is not regular (its derivative vanishes, so it has no heading) or
            returns non-finite values.
        """
        p, d, dd = self.point(tau), self.d1(tau), self.d2(tau)
        for name, value in (("path(tau)", p), ("its derivative", d), ("its second derivative", dd)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} is not finite at some tau in {short(tau)}")
        speed2 = np.sum(d**2, axis=0)
        if np.any(speed2 <= 1e-24):
            bad = np.atleast_1d(tau)[np.flatnonzero(speed2 <= 1e-24)[0]]
            raise ValueError(f"path: its derivative vanishes at tau = {bad}, so the reference "
                             "vehicle has no heading there (the path must be regular)")
        theta = np.arctan2(d[1], d[0])
        v = nu * np.sqrt(speed2)
        w = nu * (dd[1] * d[0] - dd[0] * d[1]) / speed2
        return p[0], p[1], theta, v, w


_INFEASIBLE_COST = 1e12
#: The least lateral part of the disc rows' normal, in enlarged radii, of the QPs tried in turn
#: (PathFollowingMPC.obstacle_rows, PathFollowingMPC.step).
TILTS = (2.0,)


def figure_eight() -> Path:
    """The eight-shaped path of Section 6.3.4.

    Returns
    -------
    Path
        ``(sin(tau/10), sin(tau/20))`` for ``tau`` in ``[0, 38 pi]``, with exact derivatives.
    """
    return Path(
        function=lambda t: np.vstack([np.sin(t / 10), np.sin(t / 20)]),
        tau_range=(0.0, 38 * np.pi),
        derivative=lambda t: np.vstack([np.cos(t / 10) / 10, np.cos(t / 20) / 20]),
        second_derivative=lambda t: np.vstack([-np.sin(t / 10) / 100, -np.sin(t / 20) / 400]),
        symbolic=lambda t: (ca.sin(t / 10), ca.sin(t / 20)),
    )


def _noisy_unicycle_rhs(q, u, ops):
    """The unicycle (2.17) with the noise of Section 6.3.4: its own components, each at the
    inputs the noise scales, plus the drifts ``e4``, ``e5``."""
    v, w, e1, e2, e3, e4, e5 = u
    x_dot = unicycle.rhs(q, ((1 + e1) * v, w), ops)[0] + e4
    y_dot = unicycle.rhs(q, ((1 + e2) * v, w), ops)[1] + e5
    theta_dot = unicycle.rhs(q, (v, (1 + e3) * w), ops)[2]
    return [x_dot, y_dot, theta_dot]


#: The noisy plant of Section 6.3.4: the unicycle (2.17) with the five noise terms as inputs
#: after ``(v, w)``, ``x' = (1 + e1) v cos(theta) + e4``, ``y' = (1 + e2) v sin(theta) + e5``,
#: ``theta' = (1 + e3) w``; :func:`follow` holds each ``e_i`` over a sampling interval
#: (:meth:`NoiseModel.draws`).
NOISY_UNICYCLE = KinematicModel(
    name="unicycle with the noise of Section 6.3.4",
    state_names=("x", "y", "theta"),
    control_names=("v", "w", "e1", "e2", "e3", "e4", "e5"),
    rhs=_noisy_unicycle_rhs,
    equation="(2.17), Section 6.3.4",
    angles=(2,),
)


@dataclass(frozen=True)
class NoiseModel:
    """The noisy plant of Section 6.3.4, seeded.

    ``x' = (1 + e1) v cos(theta) + e4``, ``y' = (1 + e2) v sin(theta) + e5``,
    ``theta' = (1 + e3) w`` (:data:`NOISY_UNICYCLE`); each ``e_i`` is white noise held over one
    sampling interval.

    Attributes
    ----------
    variances : tuple of 5 float, default (0.05, 0.05, 0.05, 0.01, 0.01)
        Variance of each ``e_i`` (the thesis: "between 0.01 and 0.05").
    seed : int, default 0
        Seed of the noise.

    Raises
    ------
    ValueError
        If ``variances`` are not five non-negative numbers or ``seed`` is not a seed.
    """

    variances: tuple[float, float, float, float, float] = (0.05, 0.05, 0.05, 0.01, 0.01)
    seed: int = 0

    def __post_init__(self):
        variances = real_array(self.variances, "variances", shape=(5,))
        if np.any(variances < 0):
            raise ValueError(f"variances must be five non-negative numbers; got {self.variances}")
        object.__setattr__(self, "variances", tuple(variances.tolist()))
        object.__setattr__(self, "seed", seed_value(self.seed, "seed"))

    @property
    def plant(self) -> KinematicModel:
        """The plant the noise enters, :data:`NOISY_UNICYCLE`."""
        return NOISY_UNICYCLE

    def draws(self, steps: int) -> np.ndarray:
        """The noise ``(e1, ..., e5)`` of each of ``steps`` sampling intervals.

        Drawn in order from ``numpy.random.default_rng(seed)``, normal with mean zero and the
        ``variances``: the same numbers however many steps are drawn at once.

        Parameters
        ----------
        steps : int
            Number of sampling intervals, at least 0.

        Returns
        -------
        numpy.ndarray, shape (steps, 5)

        Raises
        ------
        ValueError
            If ``steps`` is not a non-negative integer.

        Examples
        --------
        >>> noise = NoiseModel(seed=3)
        >>> bool(np.array_equal(noise.draws(4)[:2], noise.draws(2)))
        True
        """
        steps = nonnegative_integer(steps, "steps")
        rng = np.random.default_rng(self.seed)
        return rng.normal(0.0, np.sqrt(self.variances), size=(steps, 5))


@dataclass(frozen=True)
class PathFollowingResult:
    """A closed-loop path-following run, the result of :func:`follow`.

    Attributes
    ----------
    t : numpy.ndarray, shape (K + 1,)
        Sampling instants (s).
    q : numpy.ndarray, shape (K + 1, 3)
        Robot poses at the sampling instants.
    u : numpy.ndarray, shape (K, 2)
        The applied ``(v, w)``.
    reference : numpy.ndarray, shape (K, 3)
        The reference pose chosen at each instant.
    tau : numpy.ndarray, shape (K,)
        Its path parameter.
    nu : numpy.ndarray, shape (K,)
        The path speed used.
    distance : numpy.ndarray, shape (K + 1,)
        Distance (m) from the robot to the path.
    solve_times : numpy.ndarray, shape (K,)
        Wall time (s) of each QP.
    statuses : tuple of str
        The QP solver's status of each step (``"fallback: evade ..."`` where the loop fell back).
    obstacles : tuple of Disc
        The disc obstacles of the run (``follow(..., obstacles=...)``), empty otherwise.
    min_clearance : float
        Smallest distance (m) from the plant's position to a disc's boundary over the fine
        plant trajectory, each disc where it is at that instant; ``inf`` without obstacles.
    clearance_certificate : float
        A lower bound of the clearance at every instant: over each fine step of the plant, the
        smaller clearance of its two ends less half the largest relative displacement within
        it (the plant's planar speed at the step's ends plus the disc's speed, times the
        step), as ``clearance_certificate`` of :class:`thesislib.mpc.MPCResult`.  Positive means no
        contact.  ``inf`` without obstacles.
    fallback : numpy.ndarray of bool, shape (K,)
        True where the QP failed and the loop applied the fallback law of
        :class:`PathFollowingOptimizer`: :meth:`PathFollowingMPC.evade` where the QP with the
        disc constraints was infeasible, the reference's feed-forward without discs.
    fine_t, fine_q : numpy.ndarray
        The plant trajectory at the integrator's resolution, ``(K plant_substeps + 1,)`` and
        ``(K plant_substeps + 1, 3)``.
    loop : thesislib.mpc.MPCResult, optional
        The record of the closed loop itself (:func:`thesislib.mpc.run_mpc`): every field
        above that the loop keeps, and its own (``sources``, ``clipped``, ``exogenous``, the
        noise of each interval, ...).
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    tau: np.ndarray
    nu: np.ndarray
    distance: np.ndarray
    solve_times: np.ndarray
    statuses: tuple = field(repr=False)
    obstacles: tuple = ()
    min_clearance: float = math.inf
    clearance_certificate: float = math.inf
    fallback: np.ndarray | None = field(default=None, repr=False)
    fine_t: np.ndarray | None = field(default=None, repr=False)
    fine_q: np.ndarray | None = field(default=None, repr=False)
    loop: MPCResult | None = field(default=None, repr=False)

    def distance_after(self, t_start: float):
        """RMS and maximum distance to the path from ``t_start`` on.

        Parameters
        ----------
        t_start : float
            Start of the window (s).

        Returns
        -------
        rms : float
        maximum : float
        """
        d = self.distance[self.t >= t_start]
        return float(np.sqrt(np.mean(d**2))), float(np.max(d))


def _check_weights(Q, R):
    """``Q`` (3, 3) symmetric positive semidefinite and ``R`` (2, 2) positive definite, with the
    thesis' defaults ``diag(1, 1, 0.1)`` and ``diag(0.1, 0.1)`` for None."""
    Q = np.diag([1.0, 1.0, 0.1]) if Q is None else real_array(Q, "Q", shape=(3, 3))
    R = np.diag([0.1, 0.1]) if R is None else real_array(R, "R", shape=(2, 2))
    A, B = linearized_error_model(1.0, 0.0)
    _, _, Q, R = check_lq(A, B, Q, R)
    return Q, R


def _terminal_choice(terminal) -> str:
    if terminal not in TERMINAL_COSTS:
        raise ValueError(f"terminal must be one of {TERMINAL_COSTS}; got {short(terminal)}")
    return str(terminal)


def _terminal_weights(v, w, delta, Q, R, terminal):
    """:func:`terminal_weights` on checked input."""
    Ad, Bd = discretized_error_model(v, w, delta)
    P = np.empty((v.size, 3, 3))
    for k in range(v.size):
        if terminal == "care":
            A, B = linearized_error_model(v[k], w[k])
            P[k] = care(A, B, Q, R)[0]
            continue
        _stabilisable(Ad[k], Bd[k], lambda lam: abs(lam) >= 1 - 1e-12, "|lambda| >= 1",
                      f"the sampled model (6.19) at v_r={v[k]:.6g}, w_r={w[k]:.6g}")
        try:
            P[k] = solve_discrete_are(Ad[k], Bd[k], delta * Q, delta * R)
        except (np.linalg.LinAlgError, ValueError) as error:
            raise ValueError(f"the discrete Riccati equation at v_r={v[k]:.6g}, w_r={w[k]:.6g} "
                             f"has no stabilising solution ({error})") from None
    P = 0.5 * (P + np.transpose(P, (0, 2, 1)))
    BtP = np.transpose(Bd, (0, 2, 1)) @ P
    K = np.linalg.solve(delta * R + BtP @ Bd, BtP @ Ad)
    return P, K, Ad, Bd


def terminal_weights(v_r, w_r, delta: float = 0.1, Q=None, R=None, terminal: str = "dare"):
    """Terminal weights ``P`` of (6.21) at reference points of the error model (6.19).

    ``terminal="care"``: ``P`` solves the continuous algebraic Riccati equation printed after
    (6.22), ``A'P + PA - P B R^{-1} B'P + Q = 0``, with ``A`` and ``B`` of (6.19) at the point
    (:func:`thesislib.lqr.care`).  ``terminal="dare"``: ``P`` solves the discrete algebraic
    Riccati equation of the exact zero-order hold ``(A_d, B_d)`` of (6.19) over ``delta``
    (:func:`thesislib.tracking.discretized_error_model`) with the stage weights ``delta Q`` and
    ``delta R`` that the QP of (6.21)-(6.22) uses::

        P = A_d'P A_d - A_d'P B_d (delta R + B_d'P B_d)^{-1} B_d'P A_d + delta Q.

    Both come with the sampled feedback ``u = -K e``, ``K = (delta R + B_d'P B_d)^{-1}
    B_d'P A_d`` (for "dare" the gain of the sampled LQ problem): the local controller of the
    decrease condition in :func:`terminal_decrease`.

    Parameters
    ----------
    v_r, w_r : float or array_like, shape (K,)
        Reference forward speeds (m/s) and turn rates (rad/s), (6.16)-(6.17).
    delta : float, default 0.1
        Sampling time (s).
    Q, R : array_like, optional
        Stage weights of (6.21); defaults ``diag(1, 1, 0.1)`` and ``diag(0.1, 0.1)``.
    terminal : {"dare", "care"}, default "dare"
        Which Riccati equation (:data:`TERMINAL_COSTS`).

    Returns
    -------
    P : numpy.ndarray, shape (K, 3, 3)
        The terminal weights, symmetric positive definite.
    K : numpy.ndarray, shape (K, 2, 3)
        The gains of ``u = -K e``.

    Raises
    ------
    ValueError
        For a bad argument (``v_r`` and ``w_r`` of different shapes, a ``Q`` that is not
        symmetric positive semidefinite, an unknown ``terminal``), or at a reference point
        where the Riccati equation has no stabilising solution (``v_r = w_r = 0``: the lateral
        error cannot be steered).
    """
    v, w = speed_pairs(v_r, w_r, "v_r", "w_r")
    delta = positive_number(delta, "delta")
    Q, R = _check_weights(Q, R)
    P, K, _, _ = _terminal_weights(v, w, delta, Q, R, _terminal_choice(terminal))
    return P, K


@dataclass(frozen=True)
class TerminalDecrease:
    """The decrease condition of the terminal cost along a path, :func:`terminal_decrease`.

    At every path parameter ``tau`` the terminal cost ``V_f(e) = c e'P(tau) e`` and the local
    controller ``u = -K(tau) e`` must satisfy, on the sampled linearised model (6.19),
    ``V_f(A_K e; tau + nu delta) - V_f(e; tau) <= -l(e, -K e)`` for every ``e``, with
    ``A_K = A_d - B_d K`` and the QP's stage cost ``l(e, u) = delta (e'Qe + u'Ru)``: the next
    problem's terminal point lies ``nu delta`` further along the path.  ``ratio`` is the largest
    ``(V_f(A_K e) - V_f(e) + l) / l`` over ``e`` (a generalised eigenvalue): the condition holds
    where it is at most zero.

    Attributes
    ----------
    tau : numpy.ndarray, shape (K,)
        Path parameters of the terminal point.
    curvature : numpy.ndarray, shape (K,)
        The path's curvature there (1/m), ``w_r / v_r``.
    ratio : numpy.ndarray, shape (K,)
        The largest share of the stage cost that the terminal cost's decrease fails to pay.
    nu : float
        Path speed.
    delta : float
        Sampling time (s).
    terminal : str
        Which Riccati equation gave ``P``.
    scale : float
        ``c``, the factor on ``P``.
    """

    tau: np.ndarray
    curvature: np.ndarray
    ratio: np.ndarray
    nu: float
    delta: float
    terminal: str
    scale: float

    @property
    def worst(self) -> float:
        """The largest ``ratio`` along the path."""
        return float(np.max(self.ratio))

    def holds(self, tolerance: float = 1e-9) -> bool:
        """Whether the decrease condition holds at every sampled ``tau``.

        Parameters
        ----------
        tolerance : float, default 1e-9
            Allowed ``ratio`` above zero (round-off of the Riccati solution).

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            If ``tolerance`` is not a non-negative number.
        """
        return bool(self.worst <= nonnegative_number(tolerance, "tolerance"))

    @property
    def scale_needed(self) -> float:
        """A factor ``c`` on the unscaled ``P`` with which the condition holds on the whole
        sample, for the fixed ``K``: where it fails (``worst > 0``) the smallest one,
        ``scale / (1 - worst)`` (the ratio falls linearly in ``c``); where it holds already,
        ``scale`` itself (a smaller factor may hold too, and is not sought); infinite where
        ``worst >= 1``, where ``V_f`` does not decrease along ``A_K`` at all."""
        if self.worst >= 1.0:
            return float("inf")
        return float(self.scale / (1.0 - self.worst) if self.worst > 0 else self.scale)


@single_threaded_call
def terminal_decrease(path: Path, nu: float, delta: float = 0.1, Q=None, R=None,
                      terminal: str = "dare", scale: float = 1.0, samples: int = 2001
                      ) -> TerminalDecrease:
    """Check the decrease condition of the terminal cost after (6.22) along ``path``.

    The stability remark after (6.22) rests on the terminal cost of [CA98b]: with the local
    controller ``u = -K e`` the terminal cost must fall by at least the stage cost,
    ``V_f(A_K e) - V_f(e) <= -l(e, -K e)``.  On the linearised model (6.19) along the path the
    model and ``P`` change with the reference, so the check compares ``P`` at ``tau`` with the
    next problem's ``P`` at ``tau + nu delta`` (see :class:`TerminalDecrease`).  The check does
    not involve the horizon: a horizon of ``N`` samples only moves the terminal point ``N nu
    delta`` ahead of the robot's reference, and every point of the path is sampled.

    Parameters
    ----------
    path : Path
    nu : float
        Path speed ``d tau / dt``.
    delta : float, default 0.1
        Sampling time (s).
    Q, R : array_like, optional
        Stage weights; defaults ``diag(1, 1, 0.1)`` and ``diag(0.1, 0.1)``.
    terminal : {"dare", "care"}, default "dare"
        The Riccati equation of ``P`` (:func:`terminal_weights`).
    scale : float, default 1.0
        ``V_f = scale e'Pe``, as ``terminal_scale`` of :class:`PathFollowingMPC`.
    samples : int, default 2001
        Path parameters sampled, evenly over the range where ``tau + nu delta`` stays on it.

    Returns
    -------
    TerminalDecrease

    Raises
    ------
    ValueError
        For a bad argument, or a step ``nu delta`` longer than the path.
    """
    if not isinstance(path, Path):
        raise ValueError("path must be a thesislib.pathfollow.Path")
    nu, delta = positive_number(nu, "nu"), positive_number(delta, "delta")
    scale = positive_number(scale, "scale")
    samples = positive_integer(samples, "samples")
    terminal = _terminal_choice(terminal)
    Q, R = _check_weights(Q, R)
    lo, hi = path.tau_range
    if nu * delta >= hi - lo:
        raise ValueError(f"nu * delta = {nu * delta} must be shorter than the path's parameter "
                         f"range {hi - lo}")
    taus = np.linspace(lo, hi - nu * delta, samples)
    _, _, _, v, w = path.reference(taus, nu)
    _, _, _, v_next, w_next = path.reference(taus + nu * delta, nu)
    if np.linalg.eigvalsh(Q)[0] <= 0:
        raise ValueError("Q must be positive definite here: the ratio divides by the stage cost")
    P, K, Ad, Bd = _terminal_weights(v, w, delta, Q, R, terminal)
    P_next = _terminal_weights(v_next, w_next, delta, Q, R, terminal)[0]
    AK = Ad - Bd @ K
    stage = delta * (Q + np.transpose(K, (0, 2, 1)) @ R @ K)
    change = scale * (np.transpose(AK, (0, 2, 1)) @ P_next @ AK - P)
    ratio = np.array([eigh(change[k] + stage[k], stage[k], eigvals_only=True)[-1]
                      for k in range(samples)])
    return TerminalDecrease(tau=taus, curvature=w / v, ratio=ratio, nu=nu, delta=delta,
                            terminal=terminal, scale=scale)


def _disc_obstacles(obstacles) -> tuple:
    """The disc obstacles of the controller (:func:`thesislib.obstacles.as_obstacles`, discs
    only: the QP's rows and :meth:`PathFollowingMPC.disc_margin` are a disc's)."""
    return as_obstacles(obstacles, "obstacles", kinds=(Disc,))


def _iterations(info) -> int:
    """DAQP's iteration count from its ``info`` (0 where it reports none)."""
    try:
        return int(info["iterations"])
    except (KeyError, TypeError, ValueError):
        return 0


@dataclass(frozen=True)
class _Decision:
    """One sampling instant of :class:`PathFollowingMPC` up to the control: the reference
    ``(x, y, theta, v, w)`` at ``tau0``, the QP's outcome, and the control to apply where it
    was solved (None where it failed)."""

    u: np.ndarray | None
    tau0: float
    nu: float
    reference: np.ndarray
    status: str
    solve_time: float
    cost: float
    iterations: int


class PathFollowingMPC:
    """The MPC of (6.21)-(6.22) on the linearised error model (6.19).

    Parameters
    ----------
    path : Path
    delta : float
        Sampling time (s).
    horizon : int
        Number of sampling intervals in each problem (the thesis integrates to ``T_d / nu``,
        the whole path; the book uses a receding finite horizon).
    Q, R : array_like
        Weights of (6.21); defaults ``diag(1, 1, 0.1)`` and ``diag(0.1, 0.1)``.
    u_max : float
        ``|u1|, |u2| <= U_max`` (6.22).
    v_max, w_max : float
        Limits of the robot, ``|v| <= v_max``, ``|w| <= w_max`` (Section 6.3.4: 1), imposed on
        the linearised inputs ``v_r - u1`` and ``w_r - u2``.
    nu : float
        Path speed ``d tau / dt`` (the nominal one when the speed is optimised).
    speed_bounds : (float, float), optional
        If given, ``nu`` is chosen in these bounds in every problem.
    speed_weight : float
        Weight of ``(nu - nu_nominal)^2`` when the speed is optimised.
    speed_step : float
        When the speed is optimised: the largest change of ``nu`` from one step to the next
        (the trust region of the linearisation in :meth:`plan_speed`).
    search_window : float
        ``tau0`` is searched within this distance (in ``tau``) of the previous one, so that
        the closest point cannot jump across the crossing of the eight.
    terminal : {"care", "dare"}, default "care"
        The terminal weight ``P`` of (6.21) at the reference point at the end of the horizon
        (:func:`terminal_weights`): "care" solves the continuous algebraic Riccati equation
        printed after (6.22); "dare" the discrete one of the sampled model (6.19) with the
        stage weights ``delta Q`` and ``delta R`` of the QP, the terminal cost that meets the
        decrease condition of [CA98b] exactly where the reference's curvature is constant.
    terminal_scale : float, default 1.0
        A factor on ``P`` (see :attr:`TerminalDecrease.scale_needed`).
    obstacle_margin : float, default 0.08
        With disc obstacles (:meth:`step`, ``follow(..., obstacles=...)``): the allowance (m)
        for the difference between the linearised prediction and the plant, on top of the
        between-samples margin; see :meth:`obstacle_rows`.

    Raises
    ------
    ValueError
        For a bad argument; the message names it.
    """

    def __init__(self, path: Path, delta: float = 0.1, horizon: int = 20, Q=None, R=None,
                 u_max: float = 0.5, v_max: float = 1.0, w_max: float = 1.0, nu: float = 3.0,
                 speed_bounds: tuple[float, float] | None = None, speed_weight: float = 0.05,
                 speed_step: float = 1.0, search_window: float = 3.0, terminal: str = "care",
                 terminal_scale: float = 1.0, obstacle_margin: float = 0.08):
        if not isinstance(path, Path):
            raise ValueError("path must be a thesislib.pathfollow.Path")
        delta = positive_number(delta, "delta")
        horizon = positive_integer(horizon, "horizon")
        nu = positive_number(nu, "nu")
        u_max, v_max = positive_number(u_max, "u_max"), positive_number(v_max, "v_max")
        w_max = positive_number(w_max, "w_max")
        if speed_bounds is not None:
            speed_bounds = tuple(real_array(speed_bounds, "speed_bounds", shape=(2,)).tolist())
            if not 0 < speed_bounds[0] <= nu <= speed_bounds[1]:
                raise ValueError(f"speed_bounds must be positive and contain nu={nu}; got "
                                 f"{speed_bounds}")
        speed_weight = nonnegative_number(speed_weight, "speed_weight")
        self.speed_step = positive_number(speed_step, "speed_step")
        self._last: tuple | None = None  # the previous plan and speed, for plan_speed
        search_window = positive_number(search_window, "search_window")
        self.path, self.delta, self.horizon = path, delta, horizon
        self.Q, self.R = _check_weights(Q, R)
        self.terminal = _terminal_choice(terminal)
        self.terminal_scale = positive_number(terminal_scale, "terminal_scale")
        self.u_max, self.v_max, self.w_max, self.nu = u_max, v_max, w_max, nu
        self.speed_bounds, self.speed_weight = speed_bounds, speed_weight
        self.search_window = search_window
        self.obstacle_margin = nonnegative_number(obstacle_margin, "obstacle_margin")
        self.lookout = v_max * horizon * delta / 4  # where a disc holds the reference's pace
        self.lead = horizon * delta / 2             # by how long (s) it may lead the robot
        self._last_plan: np.ndarray | None = None  # the previous plan, for the disc rows

    def _prediction(self, tau0: float, nu: float):
        """The reference over the horizon and the condensed error model (6.19) along it.

        ``e_{k+1} = A_d,k e_k + B_d,k u_k`` with the exact zero-order hold of (2.44) at each
        reference point, condensed to ``(e_1, ..., e_N) = Sx e_0 + Su U`` by the recursion
        ``S_k = A_d,k S_{k-1}`` with ``B_d,k`` appended.  Returns the reference
        ``(N + 1, 5)``, ``Sx`` ``(3N, 3)``, ``Su`` ``(3N, 2N)`` and ``(v_r, w_r)`` at the horizon's
        end.
        """
        N, n = self.horizon, 3
        taus = tau0 + nu * self.delta * np.arange(N + 1)
        reference = np.column_stack(self.path.reference(taus, nu))
        Ad, Bd = discretized_error_model(reference[:N, 3], reference[:N, 4], self.delta)
        Sx = np.empty((n * N, n))
        Su = np.zeros((n * N, 2 * N))
        state, inputs = np.eye(n), np.zeros((n, 2 * N))
        for k in range(N):
            state = Ad[k] @ state
            inputs = Ad[k] @ inputs
            inputs[:, 2 * k:2 * k + 2] = Bd[k]
            Sx[n * k:n * (k + 1)], Su[n * k:n * (k + 1)] = state, inputs
        return reference, Sx, Su, reference[-1, 3:5]

    def _weights(self, end):
        """Stage weights ``delta Q`` and ``delta R`` of (6.21), with the Riccati solution of
        ``terminal`` at the end of the horizon ``end = (v_r, w_r)`` as terminal weight."""
        n, N = 3, self.horizon
        P = _terminal_weights(np.array([end[0]]), np.array([end[1]]), self.delta, self.Q, self.R,
                              self.terminal)[0][0]
        Qbar = np.kron(np.eye(N), self.delta * self.Q)
        Qbar[-n:, -n:] = self.terminal_scale * P
        return Qbar, np.kron(np.eye(N), self.delta * self.R)

    def _input_bounds(self, reference):
        """``|u| <= U_max`` and the robot's ``|v_r - u1| <= v_max``, ``|w_r - u2| <= w_max``; where
        the reference turns faster than the robot may within ``U_max``, ``U_max`` gives way."""
        N = self.horizon
        vr, wr = reference[:N, 3], reference[:N, 4]
        upper, lower = np.empty(2 * N), np.empty(2 * N)
        upper[0::2] = np.minimum(self.u_max, vr + self.v_max)
        lower[0::2] = np.maximum(-self.u_max, vr - self.v_max)
        upper[1::2] = np.minimum(self.u_max, wr + self.w_max)
        lower[1::2] = np.maximum(-self.u_max, wr - self.w_max)
        relaxed = bool(np.any(lower > upper))
        return lower, np.maximum(upper, lower), relaxed

    def plan(self, q, tau0: float, nu: float):
        """Solve the QP from the robot state ``q`` with the reference starting at ``tau0``.

        Parameters
        ----------
        q : array_like, shape (3,)
            Robot pose.
        tau0 : float
            Path parameter of the reference at the current instant.
        nu : float
            Path speed.

        Returns
        -------
        controls : numpy.ndarray, shape (horizon, 2)
            The planned ``(u1, u2)``.
        cost : float
            The optimal cost.
        reference : numpy.ndarray, shape (horizon + 1, 5)
            The reference ``(x, y, theta, v, w)`` along the horizon.
        status : str
            The QP solver's status.

        Raises
        ------
        ValueError
            For a bad ``q``, or a path that is not regular along the horizon.
        """
        prediction = self._prediction(tau0, nu)
        return self._solve(tracking_error(q, prediction[0][0, :3]), *prediction)[:4]

    def plan_error(self, e0, tau0: float, nu: float):
        """Solve the QP (6.21)-(6.22) from the tracking error ``e0`` of the linearised model.

        Parameters
        ----------
        e0 : array_like, shape (3,)
            The error ``R(theta)^T (q_r - q)`` at the reference point ``tau0``.
        tau0 : float
            Path parameter of the reference at the current instant.
        nu : float
            Path speed.

        Returns
        -------
        controls : numpy.ndarray, shape (horizon, 2)
            The planned ``(u1, u2)``.
        cost : float
            The optimal cost ``sum_k delta (e_k'Q e_k + u_k'R u_k) + e_N'P e_N``.
        reference : numpy.ndarray, shape (horizon + 1, 5)
            The reference ``(x, y, theta, v, w)`` along the horizon.
        status : str
            The QP solver's status.

        Raises
        ------
        ValueError
            For an ``e0`` that is not three finite numbers, a bad ``tau0`` or ``nu``, or a
            path that is not regular along the horizon.
        """
        e0 = real_array(e0, "e0", shape=(3,))
        return self._solve(e0, *self._prediction(real_number(tau0, "tau0"),
                                                 positive_number(nu, "nu")))[:4]

    def disc_margin(self, disc: Disc) -> float:
        """The clearance (m) the QP keeps from ``disc`` at the predicted sampling instants.

        ``(v_max + disc.speed) delta / 2 + obstacle_margin``: the between-samples part and the
        allowance for the linearisation (see :meth:`obstacle_rows`).

        Parameters
        ----------
        disc : Disc

        Returns
        -------
        float

        Raises
        ------
        ValueError
            If ``disc`` is not a :class:`~thesislib.obstacles.Disc`.
        """
        if not isinstance(disc, Disc):
            raise ValueError(f"disc must be a obstacles.Disc; got {short(disc)}")
        return (self.v_max + disc.speed) * self.delta / 2 + self.obstacle_margin

    def obstacle_rows(self, e0, reference, Sx, Su, discs, t: float, U_guess=None,
                      tilt: float = TILTS[0]):
        """The disc constraints of the QP: one half-plane per disc and predicted instant.

        The robot's position is a nonlinear function of the error and the reference,
        ``p = p_r - R(theta_r - e3) (e1, e2)`` (the inverse of (2.39)).  About the error
        ``e_hat_k`` that the linear model (6.19) predicts for the guess ``U_guess`` (the
        previous plan shifted by a sample; zero at the first step) it is linearised,
        ``p_k ~ p_hat_k + J_k (e_k - e_hat_k)``, with ``J_k = [-R(theta), -R(theta) E,
        R'(theta) (e1, e2)]`` at ``theta = theta_r,k - e3_hat_k`` (``E`` swaps the columns).  Each
        disc ``j``, where it will be at the predicted instant ``t_k = t + k delta``, is replaced
        by a half-plane tangent to its enlarged boundary::

            n_jk' (p_k - c_j(t_k)) >= r_j + m_j,   |n_jk| = 1,

        linear in the QP's inputs through ``e_k = Sx_k e0 + Su_k U``.  For any unit ``n_jk`` a
        position in the half-plane is at least ``r_j + m_j`` from the centre (the half-plane
        lies outside the enlarged disc), so the constraint is conservative wherever the
        linearisation holds.  The normal is the direction from the centre to ``p_hat_k``,
        written in the reference's frame as ``(ahead, lateral)``, with the lateral part raised
        to at least ``tilt (r_j + m_j)`` in size (sign of ``lateral``, left where it is zero):
        the plain radial normal (``tilt = 0``) of a disc on the path would be a wall across
        it, in front of which the robot stops; the tilted one is a slope it slides along to
        one side (``tilt = 2`` is a design choice, tried against 1, 3 and 5 on discs on the
        eight).  Where the rows leave no feasible input, :meth:`step` falls back to
        :meth:`evade`.

        The margin ``m_j = (v_max + s_j) delta / 2 + obstacle_margin`` (:meth:`disc_margin`).
        Between two sampling instants the robot moves at most ``v_max`` and the disc ``s_j``
        (m/s), and every instant lies within ``delta / 2`` of a sampling instant, so a
        clearance of ``(v_max + s_j) delta / 2`` at the instants keeps the continuous motion
        clear of the disc.  ``obstacle_margin`` (default 0.08 m) is an allowance for what the
        linear model (6.19) and the linearisation of ``p`` miss (second order in the error and
        in its change from the guess); no a-priori bound is derived for it, so the clearance is
        checked a posteriori on the fine plant simulation (:func:`follow`).

        Parameters
        ----------
        e0 : array_like, shape (3,)
            The current error.
        reference : numpy.ndarray, shape (horizon + 1, 5)
            The reference along the horizon (:meth:`plan`).
        Sx, Su : numpy.ndarray
            The condensed model, shapes ``(3 horizon, 3)`` and ``(3 horizon, 2 horizon)``.
        discs : sequence of Disc
        t : float
            The current time (s): disc ``j`` is at ``c_j + v_j (t + k delta)`` at step ``k``.
        U_guess : array_like, shape (horizon, 2), optional
            The inputs to linearise about; zero by default.
        tilt : float, default 2.0
            The least lateral part of the normal, in enlarged radii ``r_j + m_j``; 0 gives the
            radial normal.

        Returns
        -------
        A : numpy.ndarray, shape (len(discs) horizon, 2 horizon)
        lower : numpy.ndarray, shape (len(discs) horizon,)
            The rows ``A U >= lower``.

        Raises
        ------
        ValueError
            For obstacles that are not discs or a ``U_guess`` of the wrong shape.
        """
        N = self.horizon
        discs = _disc_obstacles(discs)
        guess = np.zeros(2 * N) if U_guess is None else real_array(U_guess, "U_guess",
                                                                   shape=(N, 2)).ravel()
        e_hat = (Sx @ e0 + Su @ guess).reshape(N, 3)
        theta = reference[1:, 2] - e_hat[:, 2]
        c, s = np.cos(theta), np.sin(theta)
        r1, r2 = e_hat[:, 0], e_hat[:, 1]
        p_hat = reference[1:, :2] - np.column_stack([c * r1 - s * r2, s * r1 + c * r2])
        J = np.empty((N, 2, 3))
        J[:, 0, 0], J[:, 1, 0] = -c, -s
        J[:, 0, 1], J[:, 1, 1] = s, -c
        J[:, 0, 2], J[:, 1, 2] = -s * r1 - c * r2, c * r1 - s * r2
        JSu = np.einsum("kij,kjm->kim", J, Su.reshape(N, 3, 2 * N))
        times = t + self.delta * np.arange(1, N + 1)
        rows, lower = [], []
        along = np.column_stack([np.cos(reference[1:, 2]), np.sin(reference[1:, 2])])
        aside = np.column_stack([-along[:, 1], along[:, 0]])
        for disc in discs:
            offset = p_hat - disc.centre_at(times)
            ahead, lateral = np.sum(offset * along, axis=1), np.sum(offset * aside, axis=1)
            side = np.where(lateral < 0, -1.0, 1.0)
            reach = disc.radius + self.disc_margin(disc)
            # the normal's lateral part at least twice the enlarged radius: a wall across the path
            # becomes a slope the robot slides along, to the side it is on (left if centred)
            tilted = (ahead[:, None] * along
                      + (side * np.maximum(np.abs(lateral), tilt * reach))[:, None] * aside)
            normal = tilted / np.linalg.norm(tilted, axis=1)[:, None]
            a = np.einsum("ki,kim->km", normal, JSu)
            rows.append(a)
            lower.append(reach - np.sum(normal * offset, axis=1) + a @ guess)
        if not rows:
            return np.zeros((0, 2 * N)), np.zeros(0)
        return np.vstack(rows), np.concatenate(lower)

    def evade(self, q, obstacles, t: float = 0.0) -> np.ndarray:
        """The fallback among discs: the held control that keeps the most clearance.

        Each of the 15 controls ``v`` in ``{0, +-v_max / 2, +-v_max}``, ``w`` in ``{0, +-w_max}``
        is held over the horizon on the exact unicycle (arcs,
        :func:`thesislib.models.unicycle_exact`), and scored by the least clearance, less
        :meth:`disc_margin`, from the discs (where they are) at the horizon's sampling instants;
        the best is returned, the stop ``(0, 0)`` where it ties.  Every candidate lies within
        ``|v| <= v_max``, ``|w| <= w_max``.  Braking alone would leave the robot where a moving
        disc is about to pass.

        Parameters
        ----------
        q : array_like, shape (3,)
            Robot pose.
        obstacles : sequence of Disc
        t : float, default 0.0
            The current time (s).

        Returns
        -------
        numpy.ndarray, shape (2,)
            ``(v, w)``.

        Raises
        ------
        ValueError
            For a bad ``q`` or ``t``, or obstacles that are not discs.
        """
        q = real_array(q, "q", shape=(3,))
        discs = _disc_obstacles(obstacles)
        t = real_number(t, "t")
        tau = self.delta * np.arange(1, self.horizon + 1)
        best, best_score = np.zeros(2), -np.inf
        for v in (0.0, 0.5 * self.v_max, -0.5 * self.v_max, self.v_max, -self.v_max):
            for w in (0.0, self.w_max, -self.w_max):
                points = unicycle_exact(q, v, w, tau)[:, :2]
                score = min((float(np.min(d.distance(points, t + tau))) - self.disc_margin(d)
                             for d in discs), default=np.inf)
                if score > best_score + 1e-12:
                    best, best_score = np.array([v, w]), score
        return best

    def _solve(self, e0, reference, Sx, Su, end, discs=(), t: float = 0.0, U_guess=None,
               tilt: float = TILTS[0]):
        """The QP of :meth:`plan_error` on a prediction of :meth:`_prediction`, with the rows
        of :meth:`obstacle_rows` for ``discs``; also returns DAQP's iteration count."""
        N = self.horizon
        Qbar, Rbar = self._weights(end)
        free = Sx @ e0
        H = 2 * (Su.T @ Qbar @ Su + Rbar)
        f = 2 * Su.T @ Qbar @ free
        constant = float(free @ Qbar @ free + self.delta * e0 @ self.Q @ e0)
        lower, upper, relaxed = self._input_bounds(reference)
        if discs:
            A, row_lower = self.obstacle_rows(e0, reference, Sx, Su, discs, t, U_guess, tilt)
            x, fval, exitflag, info = daqp.solve(
                0.5 * (H + H.T), f, A, np.r_[upper, np.full(row_lower.size, np.inf)],
                np.r_[lower, row_lower], np.zeros(2 * N + row_lower.size, dtype=np.int32))
        else:
            x, fval, exitflag, info = daqp.solve(0.5 * (H + H.T), f, np.zeros((0, 2 * N)),
                                                 upper, lower, np.zeros(2 * N, dtype=np.int32))
        status = ("solved" if exitflag == 1 else f"daqp exit flag {exitflag}") + (
            ", U_max relaxed" if relaxed else "")
        cost = float(fval) + constant if exitflag == 1 else _INFEASIBLE_COST
        if exitflag != 1:
            x = np.zeros(2 * N)
        return np.asarray(x).reshape(N, 2), cost, reference, status, _iterations(info)

    def plan_speed(self, q, tau0: float, nu0: float, U_guess=None):
        """One QP in the inputs *and* the path speed, linearised in ``nu`` about ``nu0``.

        The prediction ``e(U, nu) = Sx(nu) e0 + Su(nu) U`` depends on ``nu`` through the
        reference; about ``(U_guess, nu0)`` it is ``e(U, nu0) + G (nu - nu0)`` with ``G`` the
        derivative of ``Sx(nu) e0 + Su(nu) U_guess`` (a forward difference), and the cost gains
        ``speed_weight (nu - nu_nominal)^2``.  The robot's limits ``|v_r(nu) - u1| <= v_max``
        and ``|w_r(nu) - u2| <= w_max`` are linear constraints in ``(U, nu)``, so where the
        reference turns faster than the robot can follow within ``U_max`` the QP slows the
        reference down instead of relaxing ``U_max``; only when no speed in the bounds helps is
        ``U_max`` relaxed.  ``nu`` stays in ``speed_bounds`` and within ``speed_step`` of
        ``nu0`` (a trust region for the linearisation).

        Parameters
        ----------
        q : array_like, shape (3,)
            Robot pose.
        tau0 : float
            Path parameter of the reference at the current instant.
        nu0 : float
            The speed to linearise about (the previous step's).
        U_guess : array_like, shape (horizon, 2), optional
            The inputs to linearise about (the previous plan shifted); zero by default.

        Returns
        -------
        controls : numpy.ndarray, shape (horizon, 2)
        nu : float
            The chosen path speed.
        reference : numpy.ndarray, shape (horizon + 1, 5)
            The reference at ``nu0``.
        status : str

        Raises
        ------
        ValueError
            If the controller has no ``speed_bounds``.
        """
        return self._plan_speed(q, tau0, nu0, U_guess)[:4]

    def _plan_speed(self, q, tau0: float, nu0: float, U_guess=None):
        """:meth:`plan_speed`, with the QP's optimal cost (the stage and terminal costs and
        the speed's weight) and DAQP's iteration count."""
        N, eps = self.horizon, 1e-4
        reference, Sx, Su, end = self._prediction(tau0, nu0)
        shifted, Sx_eps, Su_eps, _ = self._prediction(tau0, nu0 + eps)
        e0 = tracking_error(q, reference[0, :3])
        U0 = np.zeros(2 * N) if U_guess is None else np.asarray(U_guess, dtype=float).ravel()
        G = ((Sx_eps - Sx) @ e0 + (Su_eps - Su) @ U0) / eps
        Qbar, Rbar = self._weights(end)
        # z = (U, dnu) with dnu = nu - nu0: e = free + Su U + G dnu.
        free = Sx @ e0
        M = np.column_stack([Su, G])
        H = 2 * M.T @ Qbar @ M
        H[:-1, :-1] += 2 * Rbar
        H[-1, -1] += 2 * self.speed_weight
        f = 2 * M.T @ Qbar @ free
        f[-1] += 2 * self.speed_weight * (nu0 - self.nu)
        # v_r(nu) - u1 and w_r(nu) - u2, linear in (U, dnu), within the robot's limits.
        rates = (shifted[:N, 3:5] - reference[:N, 3:5]) / eps
        A = np.zeros((2 * N, 2 * N + 1))
        A[np.arange(2 * N), np.arange(2 * N)] = -1.0
        A[:, -1] = rates.ravel()
        centre = reference[:N, 3:5].ravel()
        limits = np.tile([self.v_max, self.w_max], N)
        if self.speed_bounds is None:
            raise ValueError("plan_speed needs speed_bounds: build the controller with them")
        lo, hi = self.speed_bounds
        speed_lower = max(lo, nu0 - self.speed_step) - nu0
        speed_upper = min(hi, nu0 + self.speed_step) - nu0
        status, iterations = "solved", 0
        for u_max in (self.u_max, np.inf):  # U_max gives way only if no speed helps
            lower = np.r_[np.full(2 * N, -u_max), speed_lower, -limits - centre]
            upper = np.r_[np.full(2 * N, u_max), speed_upper, limits - centre]
            x, fval, exitflag, info = daqp.solve(0.5 * (H + H.T), f, A, upper, lower,
                                                 np.zeros(4 * N + 1, dtype=np.int32))
            iterations += _iterations(info)
            if exitflag == 1:
                break
            status = "solved, U_max relaxed"
        if exitflag != 1:
            return (np.zeros((N, 2)), nu0, reference, f"daqp exit flag {exitflag}",
                    _INFEASIBLE_COST, iterations)
        nu = float(np.clip(nu0 + x[-1], lo, hi))
        cost = float(fval + free @ Qbar @ free + self.delta * e0 @ self.Q @ e0
                     + self.speed_weight * (nu0 - self.nu) ** 2)
        return np.asarray(x[:-1]).reshape(N, 2), nu, reference, status, cost, iterations

    def closest(self, q, tau_previous: float | None) -> float:
        """``tau0``: the closest point of the path to the robot (Figure 6.5).

        Searched globally at the first call and then within ``search_window`` of the previous
        value.

        Parameters
        ----------
        q : array_like, shape (3,)
            Robot pose.
        tau_previous : float or None
            The previous ``tau0``; None at the first call.

        Returns
        -------
        float
        """
        lo, hi = self.path.tau_range
        if tau_previous is not None:
            lo = max(lo, tau_previous - self.search_window)
            hi = min(hi, tau_previous + self.search_window)
        return closest_point(self.path.point, np.asarray(q)[:2], (lo, hi), samples=401).tau

    def step(self, q, tau_previous: float | None, tau0: float | None = None, obstacles=(),
             t: float = 0.0):
        """One sampling instant: choose ``tau0`` and ``nu``, solve, return the control.

        With ``obstacles`` the QP carries the half-planes of :meth:`obstacle_rows`, linearised
        about the previous plan shifted by a sample (zero inputs when ``tau_previous`` is
        None).  Within ``disc_margin + lookout`` of a disc's boundary (``lookout = v_max
        horizon delta / 4``) ``tau0`` is ``tau_previous + nu delta``, but at most ``nu lead``
        (``lead = horizon delta / 2`` seconds) ahead of the closest point and never behind it:
        the reference runs on at its speed (6.12) instead of waiting at the closest point of a
        robot held up by the disc, without running away from it.  If the QP is infeasible
        the control is :meth:`evade`'s (the held control, within every bound, that keeps the
        most clearance over the horizon; the stop where nothing does better), and the status
        says ``"fallback: evade (...)"``.

        Parameters
        ----------
        q : array_like, shape (3,)
            Measured robot pose.
        tau_previous : float or None
            The previous ``tau0``; None at the first call.
        tau0 : float, optional
            Start the reference here instead of at the closest point (e.g. the ``tau0`` that
            :class:`WholePathProblem` chooses, for the first step).
        obstacles : sequence of Disc, default ()
            Disc obstacles (:class:`~thesislib.obstacles.Disc`), static or at constant velocity.
        t : float, default 0.0
            The current time (s), where the moving discs are.

        Returns
        -------
        u : numpy.ndarray, shape (2,)
            ``(v, w)`` to apply.
        tau0 : float
        nu : float
        reference : numpy.ndarray, shape (3,)
            The reference pose at ``tau0``.
        status : str
        solve_time : float
            Wall time (s).

        Raises
        ------
        ValueError
            For a ``tau0`` off the path, obstacles that are not discs, or obstacles with
            ``speed_bounds`` (the speed-optimising QP takes no disc rows).
        """
        discs = _disc_obstacles(obstacles)
        decision = self._decide(q, tau_previous, tau0, discs, t)
        u = decision.u if decision.u is not None else self._fallback(q, decision, discs, t)
        return (u, decision.tau0, decision.nu, decision.reference[:3], decision.status,
                decision.solve_time)

    def _decide(self, q, tau_previous: float | None, tau0: float | None, discs: tuple,
                t: float) -> _Decision:
        """:meth:`step` up to the control: ``tau0``, ``nu``, the QP, and the control where the
        QP was solved (None where it failed: the caller's fallback, :meth:`_fallback`)."""
        if discs and self.speed_bounds is not None:
            raise ValueError("obstacles: the controller optimises the speed (speed_bounds), "
                             "whose QP takes no disc constraints; build it without speed_bounds")
        t = real_number(t, "t")
        if tau0 is None:
            tau0 = self.closest(q, tau_previous)
            if tau_previous is not None and any(
                    float(d.distance(np.asarray(q)[:2], t)) < self.disc_margin(d) + self.lookout
                    for d in discs):
                # near a disc the reference runs on at its speed, tau(t) = tau0 + nu t (6.12),
                # so that it leads the robot past the disc; ahead of it, the closest point
                closest = tau0
                tau0 = max(closest, min(tau_previous + self.nu * self.delta,
                                        closest + self.nu * self.lead))
                tau0 = min(tau0, self.path.tau_range[1])
        else:
            lo, hi = self.path.tau_range
            tau0 = real_number(tau0, "tau0")
            if not lo <= tau0 <= hi:
                raise ValueError(f"tau0={tau0} lies outside the path's range {self.path.tau_range}")
        start = time.perf_counter()
        if discs:
            nu = self.nu
            plan = None if tau_previous is None else self._last_plan
            shifted = None if plan is None else np.vstack([plan[1:], plan[-1:]])
            ahead, Sx, Su, end = self._prediction(tau0, nu)
            e0 = tracking_error(q, ahead[0, :3])
            for tilt in TILTS:
                U, cost, reference, status, iterations = self._solve(
                    e0, ahead, Sx, Su, end, discs=discs, t=t, U_guess=shifted, tilt=tilt)
                if status.startswith("solved"):
                    status += "" if tilt == TILTS[0] else ", radial disc rows"
                    break
            if not status.startswith("solved"):
                self._last_plan = None
                return _Decision(None, tau0, nu, reference[0], f"fallback: evade ({status})",
                                 time.perf_counter() - start, cost, iterations)
            self._last_plan = U
        elif self.speed_bounds is None:
            nu = self.nu
            prediction = self._prediction(tau0, nu)
            U, cost, reference, status, iterations = self._solve(
                tracking_error(q, prediction[0][0, :3]), *prediction)
        else:
            last = None if tau_previous is None else self._last
            nu0 = self.nu if last is None else last[1]
            guess = None if last is None else np.vstack([last[0][1:], last[0][-1:]])
            U, nu, reference, status, cost, iterations = self._plan_speed(q, tau0, nu0, guess)
            self._last = (U, nu)
            # the inputs of the applied control at the chosen speed
            reference = np.column_stack(self.path.reference(np.array([tau0]), nu))
        solve_time = time.perf_counter() - start
        u = self._control(q, reference[0], U[0]) if status.startswith("solved") else None
        return _Decision(u, tau0, nu, reference[0], status, solve_time, cost, iterations)

    def _control(self, q, reference, inputs) -> np.ndarray:
        """``(v, w) = (v_r cos e3 - u1, w_r - u2)`` (6.20) at the reference ``(x, y, theta, v,
        w)``, within ``|v| <= v_max``, ``|w| <= w_max``."""
        e = tracking_error(q, reference[:3])
        v = np.clip(reference[3] * np.cos(e[2]) - inputs[0], -self.v_max, self.v_max)
        w = np.clip(reference[4] - inputs[1], -self.w_max, self.w_max)
        return np.array([v, w])

    def _fallback(self, q, decision: _Decision, discs: tuple, t: float) -> np.ndarray:
        """The control where the QP of ``decision`` failed: :meth:`evade` among discs, the
        reference's feed-forward (the QP's inputs zero) without."""
        if discs:
            return self.evade(q, discs, t)
        return self._control(q, decision.reference, np.zeros(2))


class PathFollowingOptimizer:
    """One run of a :class:`PathFollowingMPC` as the optimiser of :func:`thesislib.mpc.run_mpc`.

    The :class:`~thesislib.mpc.Optimizer` protocol over :meth:`PathFollowingMPC.step`: at each
    sampling instant :meth:`solve` chooses ``tau0`` (and ``nu``) and solves the QP; its plan is
    the one control ``(v, w)`` of (6.20) to apply, successful where the QP was solved.  Where
    it was not, the loop applies :meth:`fallback_law`: :meth:`PathFollowingMPC.evade` among
    discs, the reference's feed-forward ``(v_r cos e3, w_r)`` (the QP's inputs zero) without.
    The reference chosen at every instant is kept in ``record``.  One object serves one run:
    it remembers the previous ``tau0`` (and the controller its previous plan), so build a
    new one for every run (the controller may be shared).

    Parameters
    ----------
    controller : PathFollowingMPC
    obstacles : Disc or sequence of Disc, optional
        Disc obstacles (:class:`~thesislib.obstacles.Disc`), at rest or moving at constant
        velocity, known to the controller; needs a controller at constant speed.
    tau_start : float, optional
        The reference's parameter ``tau0`` at the first instant (default: the closest point).

    Attributes
    ----------
    delta : float
        The controller's sampling time (s).
    model : KinematicModel
        The unicycle (2.17), :data:`thesislib.models.unicycle`.
    u_min, u_max : numpy.ndarray, shape (2,)
        ``(-v_max, -w_max)`` and ``(v_max, w_max)``, the bounds the loop holds the controls to.
    obstacles : tuple of Disc
    record : thesislib.mpc.Recorder
        Per solve: ``tau`` (the reference's parameter), ``nu`` (its speed) and ``reference``
        (its pose, shape (3,)).

    Raises
    ------
    ValueError
        For a controller that is not a :class:`PathFollowingMPC`, obstacles that are not
        discs or beside ``speed_bounds``, or a ``tau_start`` off the path.

    Examples
    --------
    >>> from thesislib.mpc import run_mpc
    >>> controller = PathFollowingMPC(figure_eight())
    >>> run = run_mpc(PathFollowingOptimizer(controller), [0.55, 0.1, 0.0], 0.5,
    ...               plant_substeps=10)
    >>> run.u.shape, bool(run.fallback.any())
    ((5, 2), False)
    """

    model = unicycle

    def __init__(self, controller: PathFollowingMPC, obstacles=(), tau_start: float | None = None):
        if not isinstance(controller, PathFollowingMPC):
            raise ValueError(f"controller must be a PathFollowingMPC; got {short(controller)}")
        self.controller = controller
        self.delta = controller.delta
        self.obstacles = () if obstacles is None else _disc_obstacles(obstacles)
        if self.obstacles and controller.speed_bounds is not None:
            raise ValueError("obstacles: the controller optimises the speed (speed_bounds), "
                             "whose QP takes no disc constraints; build it without speed_bounds")
        if tau_start is not None:
            lo, hi = controller.path.tau_range
            tau_start = real_number(tau_start, "tau_start")
            if not lo <= tau_start <= hi:
                raise ValueError(f"tau_start (the first tau0) = {tau_start} lies outside the "
                                 f"path's range {controller.path.tau_range}")
        self.tau_start = tau_start
        self.u_min = np.array([-controller.v_max, -controller.w_max])
        self.u_max = np.array([controller.v_max, controller.w_max])
        self.record = Recorder("tau", "nu", "reference")
        self._tau_previous: float | None = None
        self._last: tuple | None = None   # the last decision and its time, for fallback_law

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """One sampling instant of :meth:`PathFollowingMPC.step`, as a plan of one control.

        Parameters
        ----------
        t : float
            Time (s): where the moving discs are.
        q : array_like, shape (3,)
            Measured robot pose.
        previous : Plan or None
            Not used: the run keeps its own previous ``tau0``.

        Returns
        -------
        Plan
            ``u`` the control ``(v, w)``, shape (1, 2), and ``q`` the measured pose and the
            unicycle's pose after one interval under it (shape (2, 3)); ``cost`` the QP's
            optimal cost, ``status`` its status (``"fallback: evade (...)"`` where the QP with
            the discs failed).  Where ``success`` is False the loop applies
            :meth:`fallback_law`.

        Raises
        ------
        ValueError
            For a ``q`` that is not three finite numbers.
        """
        q = real_array(q, "q", shape=(3,))
        first = self._tau_previous is None
        decision = self.controller._decide(q, self._tau_previous,
                                           self.tau_start if first else None,
                                           self.obstacles, t)
        self._tau_previous, self._last = decision.tau0, (decision, t)
        self.record.add(tau=decision.tau0, nu=decision.nu, reference=decision.reference[:3])
        if decision.u is None:
            return Plan(u=np.zeros((0, 2)), control_horizon=0, q=q[None, :], cost=decision.cost,
                        status=decision.status, success=False, iterations=decision.iterations,
                        solve_time=decision.solve_time)
        v, w = decision.u
        return Plan(u=decision.u[None, :], control_horizon=1,
                    q=unicycle_exact(q, v, w, [0.0, self.delta]), cost=decision.cost,
                    status=decision.status, success=True, iterations=decision.iterations,
                    solve_time=decision.solve_time)

    def fallback_law(self, q) -> np.ndarray:
        """The control where the last QP failed: :meth:`PathFollowingMPC.evade` among the
        discs (where they are at that instant), the feed-forward of that instant's reference
        without.

        Parameters
        ----------
        q : array_like, shape (3,)
            Measured robot pose.

        Returns
        -------
        numpy.ndarray, shape (2,)

        Raises
        ------
        ValueError
            If called before :meth:`solve`, or for a bad ``q``.
        """
        if self._last is None:
            raise ValueError("fallback_law needs the reference of a sampling instant: call "
                             "solve first")
        decision, t = self._last
        return self.controller._fallback(real_array(q, "q", shape=(3,)), decision,
                                         self.obstacles, t)

    def running_cost(self, q, u, ops=np):
        """Zero: the cost (6.21) is on the error to a reference that moves along the path,
        which a running cost ``L(q, u)`` cannot see; the loop's ``closed_loop_cost`` is 0.

        Parameters
        ----------
        q : array_like or casadi expression, shape (3,)
        u : array_like or casadi expression, shape (2,)
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float
        """
        return 0.0


_CONTROLLER_OPTIONS = ("delta", "horizon", "Q", "R", "u_max", "v_max", "w_max", "nu", "speed_bounds",
                       "speed_weight", "speed_step", "search_window", "terminal", "terminal_scale",
                       "obstacle_margin")


def _same_path(first: Path, second: Path) -> bool:
    """Whether two paths agree on their parameter range and at 101 points of it."""
    if not np.allclose(first.tau_range, second.tau_range):
        return False
    taus = np.linspace(*first.tau_range, 101)
    return bool(np.allclose(first.point(taus), second.point(taus), rtol=0.0, atol=1e-12))


@single_threaded_call
def follow(path: Path, q0, t_final: float, seed: int = 0, noise: NoiseModel | None | bool = True,
           controller: PathFollowingMPC | None = None, plant_substeps: int = 10,
           tau_start: float | None = None, obstacles=None, **options) -> PathFollowingResult:
    """Follow ``path`` from ``q0`` for ``t_final`` seconds with the MPC of Section 6.3.

    The closed loop is :func:`thesislib.mpc.run_mpc` with the controller as its optimiser
    (:class:`PathFollowingOptimizer`) and the plant integrated by
    :func:`thesislib.models.cost_interval`: the unicycle (2.17), or with ``noise`` the noisy
    unicycle of Section 6.3.4 (:data:`NOISY_UNICYCLE`), whose noise of each sampling interval
    the loop holds over it (its ``exogenous`` inputs).  With ``obstacles`` every QP keeps the
    discs clear at the predicted sampling instants (:meth:`PathFollowingMPC.obstacle_rows`),
    the loop falls back to :meth:`PathFollowingMPC.evade` where that QP is infeasible
    (recorded in ``fallback``), and the clearance is measured on the fine plant trajectory
    (``min_clearance``, ``clearance_certificate``).  Every applied control lies within
    ``|v| <= v_max``, ``|w| <= w_max``, with or without obstacles.

    Parameters
    ----------
    path : Path
    q0 : array_like, shape (3,)
    t_final : float
        A multiple of the sampling time.
    seed : int
        Seed of the plant noise.
    noise : NoiseModel, True or None
        True uses :class:`NoiseModel` with ``seed``; None or False simulates the nominal plant.
    controller : PathFollowingMPC, optional
        A prebuilt controller; otherwise one is built from ``options`` (see
        :class:`PathFollowingMPC`).  Beside a prebuilt controller, an option is accepted only
        if it equals the controller's, and refused otherwise.
    plant_substeps : int
        RK4 steps of the plant per sampling interval.
    tau_start : float, optional
        The reference's starting parameter at the first step (default: the closest point);
        later steps take the closest point near the previous one, as always.
    obstacles : sequence of Disc, optional
        Disc obstacles (:class:`~thesislib.obstacles.Disc`), at rest or moving at constant
        velocity, known to the controller; coerced and checked by
        :func:`thesislib.obstacles.as_obstacles` (discs only).  Needs a controller at constant
        speed (no ``speed_bounds``).
    **options
        Options of :class:`PathFollowingMPC` (``delta``, ``horizon``, ``Q``, ``nu``, ...).

    Returns
    -------
    PathFollowingResult
        With the loop's own record in ``loop`` (:class:`thesislib.mpc.MPCResult`).

    Raises
    ------
    ValueError
        For a bad argument, an option that contradicts the prebuilt ``controller``, obstacles
        that are not discs, a disc that covers the start (with its margin,
        :meth:`PathFollowingMPC.disc_margin`), or obstacles beside ``speed_bounds``.

    Examples
    --------
    Two seconds on the eight from the start of Figure 6.5, on the nominal plant:

    >>> run = follow(figure_eight(), [0.55, 0.1, 0.0], 2.0, noise=None)
    >>> run.q.shape, run.fine_q.shape
    ((21, 3), (201, 3))
    >>> all(status.startswith("solved") for status in run.statuses)
    True
    >>> bool(run.distance[-1] < run.distance[0])
    True
    """
    if not isinstance(path, Path):
        if callable(path):
            raise ValueError("path must be a thesislib.pathfollow.Path (wrap the callable in Path)")
        raise ValueError("path must be a thesislib.pathfollow.Path")
    q = real_array(q0, "q0", shape=(3,))
    if controller is None:
        controller = PathFollowingMPC(path, **options)
    else:
        if not isinstance(controller, PathFollowingMPC):
            raise ValueError(f"controller must be a PathFollowingMPC; got {short(controller)}")
        if controller.path is not path and not _same_path(controller.path, path):
            raise ValueError("controller was built for another path; build it for this one")
        for name, value in options.items():
            built = getattr(controller, name, None)
            if name not in _CONTROLLER_OPTIONS:
                raise ValueError(f"{name!r} is not an option of PathFollowingMPC")
            check_prebuilt({name: value}, {name: built}, "controller")
    delta = controller.delta
    steps = steps_of(t_final, delta, "t_final", "delta")
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    optimizer = PathFollowingOptimizer(controller, obstacles, tau_start)
    discs = optimizer.obstacles
    for disc in discs:
        margin = controller.disc_margin(disc)
        if disc.distance(q[:2], 0.0) <= margin:
            raise ValueError(f"obstacles: {disc} covers the start {q[:2].tolist()} (with the "
                             f"margin {margin:.3g} m); move the obstacle or the start")
    if not (noise is None or isinstance(noise, bool | NoiseModel)):
        raise ValueError(f"noise must be a NoiseModel, True or None; got {short(noise)}")
    seed = seed_value(seed, "seed")
    if noise is True:
        noise = NoiseModel(seed=seed)
    plant, exogenous = unicycle, None
    if noise:
        assert isinstance(noise, NoiseModel)
        draws = noise.draws(steps)
        plant = noise.plant

        def exogenous(i, q, u):       # the noise of interval i, held over it
            return draws[i]

    run = run_mpc(optimizer, q, t_final, plant=plant, plant_substeps=plant_substeps,
                  exogenous=exogenous)
    lo, hi = path.tau_range
    distance = np.array([closest_point(path.point, s[:2], (lo, hi), samples=2001).distance
                         for s in run.q])
    assert run.fine_q is not None
    h = delta / plant_substeps
    fine_t = h * np.arange(run.fine_q.shape[0])
    clearance = certificate = math.inf
    if discs:
        clearance, certificate = sampled_clearance(
            discs, run.fine_q, fine_t, fine_step_speeds(plant, run, plant_substeps), h)
    return PathFollowingResult(t=run.t, q=run.q, u=run.u, reference=optimizer.record.array("reference"),
                               tau=optimizer.record.array("tau"), nu=optimizer.record.array("nu"),
                               distance=distance, solve_times=run.solve_times,
                               statuses=run.statuses, obstacles=discs, min_clearance=clearance,
                               clearance_certificate=certificate, fallback=run.fallback,
                               fine_t=fine_t, fine_q=run.fine_q, loop=run)


@dataclass(frozen=True)
class WholePathSolution:
    """Solution of the whole-path problem (6.14)-(6.15), the result of :class:`WholePathProblem`.

    Attributes
    ----------
    tau0 : float
        The starting path parameter of the reference vehicle.
    cost : float
        The optimal value of (6.14).
    t : numpy.ndarray, shape (N + 1,)
        Times (s).
    q : numpy.ndarray, shape (N + 1, 3)
        The robot's predicted poses.
    u : numpy.ndarray, shape (N, 2)
        Its controls ``(v, w)``, piecewise constant.
    reference : numpy.ndarray, shape (N + 1, 2)
        The reference vehicle's positions ``q_d(tau0 + nu t)``.
    status : str
        IPOPT's return status.
    success : bool
    """

    tau0: float
    cost: float
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    status: str
    success: bool


class WholePathProblem:
    """The open-loop problem (6.14)-(6.15) over a fixed horizon, built once.

    Minimise ``int_0^T (|q - q_d(tau(t))|_Q^2 + |u|_R^2) dt + |q(T) - q_d(tau(T))|_P^2`` over
    the controls (``|v| <= v_max``, ``|w| <= w_max``) with ``tau(t) = tau0 + nu t`` and the
    unicycle (2.17) from ``q0``.  The thesis fixes ``tau0`` beforehand as the closest path
    point (6.15); here ``tau0`` can also be a decision variable of the same problem.  The
    heading error enters as ``2 (1 - cos(theta - theta_d))`` (smooth, zero when aligned), with
    ``theta_d`` the path's tangent direction.  The thesis prints the terminal cost on
    ``q(T)``; the book puts it on the error at ``T``, as path following needs.  Multiple
    shooting with RK4 on ``N`` intervals, IPOPT.

    Parameters
    ----------
    path : Path
        With a ``symbolic`` form.
    nu : float, default 3.0
        Path speed ``d tau / dt``.
    horizon : float, default 10.0
        ``T`` (s).
    N : int, default 100
        Intervals.
    Q, P : sequence of 3 floats, default (1, 1, 0.1) and (10, 10, 1)
        Weights of the position and heading errors, running and terminal.
    R : sequence of 2 floats, default (0.1, 0.1)
    v_max, w_max : float, default 1.0
        The robot's limits.

    Raises
    ------
    ValueError
        If the path has no symbolic form, or for bad input.
    """

    def __init__(self, path: Path, nu: float = 3.0, horizon: float = 10.0, N: int = 100,
                 Q=(1.0, 1.0, 0.1), R=(0.1, 0.1), P=(10.0, 10.0, 1.0), v_max: float = 1.0,
                 w_max: float = 1.0):
        if not isinstance(path, Path) or path.symbolic is None:
            raise ValueError("path must be a Path with a symbolic form (symbolic=...)")
        self.path = path
        self.nu = positive_number(nu, "nu")
        self.horizon = positive_number(horizon, "horizon")
        self.N = positive_integer(N, "N")
        Q = real_array(Q, "Q", shape=(3,))
        R = real_array(R, "R", shape=(2,))
        P = real_array(P, "P", shape=(3,))
        v_max, w_max = positive_number(v_max, "v_max"), positive_number(w_max, "w_max")
        lo, hi = path.tau_range
        if self.nu * self.horizon >= hi - lo:
            raise ValueError(f"nu * horizon = {self.nu * self.horizon} must be shorter than the "
                             f"path's parameter range {hi - lo}")
        tau = ca.SX.sym("tau")
        x_d, y_d = path.symbolic(tau)
        heading_d = ca.atan2(ca.jacobian(y_d, tau), ca.jacobian(x_d, tau))
        desired = ca.Function("desired", [tau], [ca.vertcat(x_d, y_d, heading_d)])
        f = unicycle.casadi_function()      # the library's (2.17)

        def error_cost(state, tau_value, weights):
            d = desired(tau_value)
            return (weights[0] * (state[0] - d[0]) ** 2 + weights[1] * (state[1] - d[1]) ** 2
                    + weights[2] * 2 * (1 - ca.cos(state[2] - d[2])))

        h = self.horizon / self.N
        opti = ca.Opti()
        X, U = opti.variable(3, self.N + 1), opti.variable(2, self.N)
        tau0 = opti.variable()
        self._q0, self._tau_low, self._tau_high = opti.parameter(3), opti.parameter(), opti.parameter()
        cost = 0
        for k in range(self.N):
            x_k, u_k = X[:, k], U[:, k]
            opti.subject_to(X[:, k + 1] == rk4_step(lambda x, u_k=u_k: f(x, u_k), x_k, h))
            # trapezoid in time for the error, the control held on the interval
            cost += h / 2 * (error_cost(x_k, tau0 + self.nu * k * h, Q)
                             + error_cost(X[:, k + 1], tau0 + self.nu * (k + 1) * h, Q))
            cost += h * (R[0] * u_k[0] ** 2 + R[1] * u_k[1] ** 2)
        cost += error_cost(X[:, self.N], tau0 + self.nu * self.horizon, P)
        opti.subject_to(X[:, 0] == self._q0)
        opti.subject_to(opti.bounded(-v_max, U[0, :], v_max))
        opti.subject_to(opti.bounded(-w_max, U[1, :], w_max))
        opti.subject_to(opti.bounded(self._tau_low, tau0, self._tau_high))
        opti.minimize(cost)
        opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-8,
                                                    "max_iter": 3000, "sb": "yes"})
        self._opti, self._X, self._U, self._tau0, self._cost = opti, X, U, tau0, cost
        self._desired = desired

    def solve(self, q0, tau0: float | None = None, tau_guess: float | None = None
              ) -> WholePathSolution:
        """Solve from ``q0``, with ``tau0`` fixed (the thesis' (6.15)) or free (``None``).

        Parameters
        ----------
        q0 : array_like, shape (3,)
            The robot's pose.
        tau0 : float, optional
            Fix the reference's starting parameter; None makes it a decision variable.
        tau_guess : float, optional
            Initial guess of ``tau0`` when free (default: the closest path point).

        Returns
        -------
        WholePathSolution
            ``success`` False (with IPOPT's status) when the solver failed.

        Raises
        ------
        ValueError
            For a bad ``q0``, or a fixed ``tau0`` outside the range where the horizon fits on
            the path.
        """
        q0 = real_array(q0, "q0", shape=(3,))
        lo, hi = self.path.tau_range
        top = hi - self.nu * self.horizon
        closest = closest_point(self.path.point, q0[:2], (lo, top)).tau
        if tau0 is not None:
            tau0 = real_number(tau0, "tau0")
            if not lo <= tau0 <= top:
                raise ValueError(f"tau0 must lie in [{lo}, {top}] (the horizon must fit on the "
                                 f"path); got {tau0}")
        start = float(tau0 if tau0 is not None else (tau_guess if tau_guess is not None else closest))
        opti = self._opti
        opti.set_value(self._q0, q0)
        opti.set_value(self._tau_low, start if tau0 is not None else lo)
        opti.set_value(self._tau_high, start if tau0 is not None else top)
        t = np.linspace(0.0, self.horizon, self.N + 1)
        guess = np.array([np.array(self._desired(start + self.nu * tk)).ravel() for tk in t]).T
        opti.set_initial(self._X, guess)
        opti.set_initial(self._U, 0.0)
        opti.set_initial(self._tau0, start)
        values: Any
        try:
            values = opti.solve()
            stats = values.stats()
            success = bool(stats.get("success", False))
        except RuntimeError:  # IPOPT failed: its last iterate, and the status says so
            values, stats, success = opti.debug, opti.stats(), False
        tau_value = float(values.value(self._tau0))
        reference = np.array([np.array(self._desired(tau_value + self.nu * tk)).ravel()[:2]
                              for tk in t])
        return WholePathSolution(tau_value, float(values.value(self._cost)), t,
                                 np.array(values.value(self._X)).T,
                                 np.array(values.value(self._U)).T.reshape(self.N, 2),
                                 reference, str(stats.get("return_status", "unknown")), success)



@dataclass(frozen=True)
class ValueDecrease:
    """The MPC's optimal cost along a closed loop on the linearised model, the result of
    :func:`value_decrease`.

    Stability through the terminal cost means the optimal cost ``V_N`` is a Lyapunov function
    of the closed loop: ``V_N(e_{k+1}) - V_N(e_k) <= -l(e_k, u_k)`` at every step, with the stage
    cost ``l(e, u) = delta (e'Qe + u'Ru)`` of the applied input.  ``ratio`` is
    ``(V_N(e_{k+1}) - V_N(e_k) + l_k) / l_k``: the inequality holds where it is at most zero.

    Attributes
    ----------
    t : numpy.ndarray, shape (K + 1,)
        Sampling instants (s).
    tau : numpy.ndarray, shape (K + 1,)
        The reference's path parameter, carried forward: ``tau_{k+1} = tau_k + nu delta``.
    e : numpy.ndarray, shape (K + 1, 3)
        The error of the linearised model (6.19).
    value : numpy.ndarray, shape (K + 1,)
        ``V_N(e_k)``, the QP's optimal cost.
    stage : numpy.ndarray, shape (K,)
        ``l(e_k, u_k)``.
    ratio : numpy.ndarray, shape (K,)
        The share of the stage cost that the decrease of ``V_N`` fails to pay.
    statuses : tuple of str
        The QP solver's status of each step (``"U_max relaxed"`` where the bounds gave way).
    """

    t: np.ndarray
    tau: np.ndarray
    e: np.ndarray
    value: np.ndarray
    stage: np.ndarray
    ratio: np.ndarray
    statuses: tuple = field(repr=False)

    @property
    def worst(self) -> float:
        """The largest ``ratio`` of the run."""
        return float(np.max(self.ratio))

    def holds(self, tolerance: float = 1e-6) -> bool:
        """Whether ``V_N`` fell by at least the stage cost at every step.

        Parameters
        ----------
        tolerance : float, default 1e-6
            Allowed ``ratio`` above zero (the QP's accuracy).

        Returns
        -------
        bool

        Raises
        ------
        ValueError
            If ``tolerance`` is not a non-negative number.
        """
        return bool(self.worst <= nonnegative_number(tolerance, "tolerance"))


@single_threaded_call
def value_decrease(controller: PathFollowingMPC, e0, tau0: float, t_final: float
                   ) -> ValueDecrease:
    """Run the MPC on the linearised model (6.19) and record the decrease of its optimal cost.

    The nominal setting of the stability argument after (6.22): the plant is the sampled
    linear model the QP predicts with, ``e_{k+1} = A_d(tau_k) e_k + B_d(tau_k) u_k``, and the
    reference is carried forward at the constant speed ``nu`` (no closest-point search), so
    that every problem is the previous one shifted by a sample.  Where the terminal cost
    satisfies the decrease condition (:func:`terminal_decrease`) and the input bounds do not
    bind beyond the horizon, ``V_N`` falls by at least the stage cost at every step; where they
    fail the record shows by how much.

    Parameters
    ----------
    controller : PathFollowingMPC
        At constant speed (no ``speed_bounds``).
    e0 : array_like, shape (3,)
        Initial error.
    tau0 : float
        Initial path parameter of the reference.
    t_final : float
        Length of the run (s), a multiple of the sampling time.

    Returns
    -------
    ValueDecrease

    Raises
    ------
    ValueError
        For a bad argument (a zero ``e0`` among them), a controller that optimises the speed
        or has a singular ``Q``, a run whose horizon would leave the path, or a stage cost
        that vanishes on the way.
    """
    if not isinstance(controller, PathFollowingMPC):
        raise ValueError(f"controller must be a PathFollowingMPC; got {short(controller)}")
    if controller.speed_bounds is not None:
        raise ValueError("controller must run at constant speed (speed_bounds=None): the "
                         "decrease of V_N is stated for a fixed reference")
    e = real_array(e0, "e0", shape=(3,))
    if not np.any(e):
        raise ValueError("e0 must not be zero: the record divides by the stage cost, which is "
                         "zero at the origin")
    if np.min(np.linalg.eigvalsh(controller.Q)) <= 0:
        raise ValueError("the controller's Q must be positive definite: with a singular Q the "
                         "stage cost can vanish away from the origin and the ratio is undefined")
    tau = real_number(tau0, "tau0")
    delta, nu = controller.delta, controller.nu
    steps = steps_of(t_final, delta, "t_final", "delta")
    lo, hi = controller.path.tau_range
    top = hi - (steps + controller.horizon) * nu * delta
    if not lo <= tau <= top:
        raise ValueError(f"tau0={tau} and t_final={t_final}: the run's last horizon must end "
                         f"on the path, tau0 in [{lo}, {top:.6g}]")
    taus, errors, values, stages, statuses = [tau], [e], [], [], []
    for k in range(steps + 1):
        U, value, reference, status = controller.plan_error(e, tau, nu)
        if not status.startswith("solved"):
            raise ValueError(f"the QP failed at step {k} ({status}); the record would be "
                             "meaningless")
        values.append(value)
        if k == steps:
            break
        statuses.append(status)
        stages.append(delta * float(e @ controller.Q @ e + U[0] @ controller.R @ U[0]))
        Ad, Bd = discretized_error_model(reference[0, 3], reference[0, 4], delta)
        e = Ad[0] @ e + Bd[0] @ U[0]
        tau = tau + nu * delta
        taus.append(tau)
        errors.append(e)
    value_array, stage = np.array(values), np.array(stages)
    if np.any(stage <= 0):        # the error reached the origin exactly: nothing left to pay
        raise ValueError(f"the stage cost vanished at step {int(np.argmax(stage <= 0))} (the "
                         "error reached zero); shorten t_final")
    ratio = (np.diff(value_array) + stage) / stage
    return ValueDecrease(t=delta * np.arange(steps + 1), tau=np.array(taus), e=np.array(errors),
                         value=value_array, stage=stage, ratio=ratio, statuses=tuple(statuses))
