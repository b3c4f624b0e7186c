"""The sampled-data receding-horizon loop (4.2) and two optimisers for it.

At each sampling instant ``t_i = i delta`` the loop measures the plant, asks an *optimiser*
for an open-loop plan over the prediction horizon ``Tp``, applies the plan's first control on
``[t_i, t_i + delta)``, and simulates the plant with its own integrator (independent of the
optimiser's discretisation).  If a solve fails, the loop applies what remains of the last
successful plan, whose tail beyond the control horizon is k_aux, and records that it did.

Optimisers share one method, ``solve(t, q, previous) -> Plan``:

* :class:`SampledDataMPC` - problem (4.2) transcribed by multiple shooting on the sampling
  grid: free piecewise-constant controls on ``[t, t + Tc]``, the sampled k_aux on
  ``[t + Tc, t + Tp]``, running cost L, terminal cost W, terminal set S as a constraint and
  control bounds; built once in CasADi and solved by IPOPT, warm-started from the shifted
  previous plan.
* :class:`BangBangMPC` - the bang-bang feedbacks (5.20)-(5.21): one parameter matrix
  ``Lambda_i`` per sampling interval of the control horizon, chosen derivative-free by SciPy's
  Nelder-Mead (the thesis used Matlab's fminsearch, the same method).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from ._validate import (
    callable_or_none,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    steps_of,
)
from .feedback import (
    BangBangFeedback,
    KAuxParameters,
    TargetSet,
    k_aux,
    k_aux_casadi,
    k_aux_scalar,
)
from .geometry import wrap_angle
from .models import KinematicModel, rk4_step, unicycle
from .ocp import running_cost, terminal_cost, timed_solve

#: The thesis' horizon T = pi / w_max = pi (5.4)/(6.7) rounded *up* to the sampling grid of
#: delta = 0.1 s, so that a half turn at w_max = 1 still fits in the horizon.
DEFAULT_TP = 3.2

__all__ = [
    "DEFAULT_TP",
    "HeadingTerminalSet",
    "StabilizingDesign",
    "THESIS_DESIGN",
    "Plan",
    "PlanFollower",
    "MPCResult",
    "SampledDataMPC",
    "BangBangMPC",
    "run_mpc",
    "horizon_steps",
    "stabilize",
    "stabilizer",
]


def horizon_steps(delta: float, Tc: float, Tp: float) -> tuple[int, int]:
    """``(Nc, Np)`` with ``Tc = Nc delta`` and ``Tp = Np delta``; checks ``delta <= Tc <= Tp``."""
    delta = positive_number(delta, "delta")
    Tc, Tp = positive_number(Tc, "Tc"), positive_number(Tp, "Tp")
    if Tc > Tp + 1e-12:
        raise ValueError(f"Tc={Tc} must not exceed Tp={Tp}")
    Np = steps_of(Tp, delta, "Tp", "delta")
    return steps_of(Tc, delta, "Tc", "delta"), Np


@dataclass(frozen=True)
class HeadingTerminalSet:
    """Terminal set S of (6.6) in the form (7.21): heading towards the origin, or in Sigma.

    ``q`` is in S if its heading is within ``tolerance`` of phi(x, y), the heading that points
    at the origin, or if ``q`` lies in the target set Sigma, or if ``(x, y) = (0, 0)``.  The
    printed (6.6) lost the heading condition; (7.21) writes it with bounds
    ``phi_m(x, y) <= theta <= phi_M(x, y)``, here ``phi -+ tolerance``.

    ``ball_radius`` > 0 adds every state with ``||(x, y)|| <= ball_radius`` whatever its
    heading: the ball where k_aux turns on the spot, which the thesis' S leaves out (so that
    k_aux leaves S there at once; see :mod:`thesislib.stability`).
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
        """Zero inside S, positive outside: the least violation of its parts."""
        x, y, theta = (float(v) for v in q)
        r = math.hypot(x, y)
        if r == 0.0:
            return 0.0
        # cos(theta - phi) * r = -(x cos(theta) + y sin(theta))
        heading = math.cos(self.tolerance) * r + (x * math.cos(theta) + y * math.sin(theta))
        sigma = max(r - self.target.radius, abs(wrap_angle(theta)) - self.target.heading)
        least = min(heading, sigma)
        if self.ball_radius > 0:
            least = min(least, r - self.ball_radius)
        return max(0.0, least)

    def contains(self, q) -> bool:
        """Whether ``q`` lies in S."""
        return self.violation(q) <= 0.0

    def constraint(self, q):
        """A smooth-by-pieces CasADi expression that is ``<= 0`` exactly on S.

        Facing the origin within the tolerance means ``p . d <= 0`` and
        ``(p . d)^2 >= cos^2(tolerance) |p|^2`` for the position ``p`` and the heading
        direction ``d``; both are polynomial in ``(x, y)``, so no square root appears.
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
    """The design parameters of the point-stabilising MPC (Section 6.2) that the stability
    conditions SC1-SC5 are about.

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
        """``terminal_weight * W(q)`` (with this design's corner)."""
        return self.terminal_weight * terminal_cost(q, ops, smoothing, self.corner)


#: The thesis' design of Section 6.2 (heading tolerance 0.1 rad, the book's choice).
THESIS_DESIGN = StabilizingDesign()


@dataclass(frozen=True)
class Plan:
    """An open-loop plan from one sampling instant.

    ``u`` holds the predicted controls of every sampling interval of the prediction horizon,
    ``(Np, m)``: the optimised ones on the control horizon (the first ``control_horizon``
    rows), then the tail law along the predicted states.  ``q`` holds the predicted states at
    the sampling instants, ``(Np + 1, n)``.  ``warm`` is what the optimiser needs to
    warm-start its next solve.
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
        True where the optimiser failed and the loop applied the previous plan's tail.
    iterations : (K,) int array
    predicted_costs : (K,) array
        Optimal cost of each open-loop problem (NaN where it failed).
    predictions : tuple of arrays
        Predicted states of each accepted plan, ``(Np + 1, n)``; the first row is the state
        the plan was computed from.
    predicted_controls : tuple of arrays
        The controls of each accepted plan, ``(Np, m)`` (free controls, then the tail law).
    closed_loop_cost : float
        ``int_0^{t_final} L(q(t)) dt`` along the simulated plant.
    fine_t, fine_q : arrays
        The plant trajectory at the plant integrator's resolution.
    interval_costs : (K,) array
        ``int L`` over each sampling interval of the closed loop.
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
    fine_t: np.ndarray = field(default=None, repr=False)
    fine_q: np.ndarray = field(default=None, repr=False)
    interval_costs: np.ndarray = field(default=None, repr=False)

    def first_entry(self, target: TargetSet = TargetSet(), stay: bool = True) -> float:
        """First sampling instant from which the state is in ``target`` (and stays, if
        ``stay``); ``inf`` if it never is."""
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
# Gradient-based optimiser: problem (4.2) by multiple shooting
# ---------------------------------------------------------------------------------------------


class SampledDataMPC:
    """The open-loop problem (4.2) for the unicycle, built once and solved with IPOPT.

    Parameters
    ----------
    delta : float
        Inter-sample time (s).
    Tc, Tp : float
        Control and prediction horizons, multiples of ``delta`` with ``Tc <= Tp``; k_aux
        acts on ``[t + Tc, t + Tp]``.  ``Tc`` defaults to ``Tp``, ``Tp`` to
        :data:`DEFAULT_TP`.
    terminal_set : HeadingTerminalSet or None
        Imposed on ``q(t + Tp)`` as a constraint; ``None`` drops it.
    use_terminal_cost : bool
        Whether W (6.9) is added at ``t + Tp`` (False gives the unconstrained scheme of
        Section 4.3.2 when ``terminal_set`` is None as well).
    u_min, u_max : sequence of float
        Control bounds.
    substeps : int
        RK4 steps per sampling interval inside the optimiser.
    ipopt_options : dict, optional
    running_cost : callable, optional
        ``running_cost(q, u, ops)`` with ``ops`` numpy or casadi; default L of (6.8).
    terminal_cost : callable, optional
        ``terminal_cost(q, ops)``; default W of (6.9).
    tail : (callable, callable), optional
        The law on ``[t + Tc, t + Tp]`` as ``(casadi_form(q), numpy_form(q))``; default k_aux.
        It is also what :func:`run_mpc` falls back to past the last plan.
    state_constraint : callable, optional
        ``state_constraint(q)`` of a symbolic CasADi state, a scalar or vector expression that
        must be ``<= 0``; imposed at every predicted sampling instant ``t + delta, ...,
        t + Tp`` (the state constraint ``q in Q`` of (7.2), e.g. keeping clear of an obstacle).
    """

    def __init__(self, delta: float = 0.1, Tc: float | None = None, Tp: float = DEFAULT_TP,
                 terminal_set: HeadingTerminalSet | None = HeadingTerminalSet(),
                 use_terminal_cost: bool = True, u_min=(-1.0, -1.0), u_max=(1.0, 1.0),
                 model: KinematicModel = unicycle, substeps: int = 2,
                 kaux_parameters: KAuxParameters = KAuxParameters(),
                 ipopt_options: dict | None = None, running_cost=None, terminal_cost=None,
                 tail=None, state_constraint=None):
        if state_constraint is not None and not callable(state_constraint):
            raise ValueError("state_constraint must be callable (a CasADi expression of q)")
        self.state_constraint = state_constraint
        self.running_cost = running_cost or _default_running_cost
        self.terminal_cost = terminal_cost or _default_terminal_cost
        if tail is None:
            tail = (lambda q: k_aux_casadi(q, kaux_parameters),
                    lambda q: k_aux(q, kaux_parameters))
        self.tail_casadi, self.fallback = tail
        Tc = Tp if Tc is None else Tc
        self.Nc, self.Np = horizon_steps(delta, Tc, Tp)
        substeps = positive_integer(substeps, "substeps")
        if not isinstance(model, KinematicModel):
            raise ValueError(f"model must be a KinematicModel; got {model!r}")
        self.delta, self.model, self.substeps = float(delta), model, substeps
        self.u_min = real_array(u_min, "u_min", finite=False)
        self.u_max = real_array(u_max, "u_max", finite=False)
        if self.u_min.shape != (model.m,) or self.u_max.shape != (model.m,):
            raise ValueError(f"u_min and u_max must have {model.m} entries each")
        if np.any(self.u_min > self.u_max):
            raise ValueError(f"u_min {self.u_min} must not exceed u_max {self.u_max}")
        self.terminal_set, self.use_terminal_cost = terminal_set, use_terminal_cost
        self.kaux_parameters = kaux_parameters
        self._build(ipopt_options or {})

    def _interval(self) -> ca.Function:
        n, m = self.model.n, self.model.m
        x = ca.SX.sym("x", n + 1)
        u = ca.SX.sym("u", m)
        h = self.delta / self.substeps

        def rhs(state):
            q = state[:n]
            return ca.vertcat(self.model.f_casadi(q, u), self.running_cost(q, u, ca))

        state = x
        for _ in range(self.substeps):
            state = rk4_step(rhs, state, h)
        return ca.Function("interval", [x, u], [state])

    def _build(self, ipopt_options: dict) -> None:
        n, m, Nc, Np = self.model.n, self.model.m, self.Nc, self.Np
        self._step = self._interval()
        q_t = ca.SX.sym("q_t", n)
        X = ca.SX.sym("X", n + 1, Np + 1)
        U = ca.SX.sym("U", m, Nc)
        g = [X[:, 0] - ca.vertcat(q_t, 0)]
        for i in range(Np):
            u_i = U[:, i] if i < Nc else self.tail_casadi(X[:n, i])
            g.append(X[:, i + 1] - self._step(X[:, i], u_i))
        lbg = [0.0] * ((n + 1) * (Np + 1))
        ubg = list(lbg)
        if self.state_constraint is not None:
            for i in range(1, Np + 1):
                c = ca.vec(ca.SX(self.state_constraint(X[:n, i])))
                g.append(c)
                lbg.extend([-np.inf] * c.numel())
                ubg.extend([0.0] * c.numel())
        if self.terminal_set is not None:
            g.append(self.terminal_set.constraint(X[:n, Np]))
            lbg.append(-np.inf)
            ubg.append(0.0)
        objective = X[n, Np]
        if self.use_terminal_cost:
            objective = objective + self.terminal_cost(X[:n, Np], ca)
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        options = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                   "ipopt.max_iter": 200, "ipopt.tol": 1e-7, "ipopt.constr_viol_tol": 1e-8,
                   "ipopt.warm_start_init_point": "yes",
                   # the adaptive barrier update halves the iterations of warm-started solves
                   "ipopt.mu_strategy": "adaptive"}
        options.update({f"ipopt.{k}": v for k, v in ipopt_options.items()})
        self._solver = ca.nlpsol("mpc", "ipopt", {"x": w, "p": q_t, "f": objective,
                                                  "g": ca.vertcat(*g)}, options)
        n_x = (n + 1) * (Np + 1)
        self._lbx = np.r_[-np.inf * np.ones(n_x), np.tile(self.u_min, Nc)]
        self._ubx = np.r_[np.inf * np.ones(n_x), np.tile(self.u_max, Nc)]
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self._n_x = n_x

    def rollout(self, q, controls) -> np.ndarray:
        """Predicted augmented states ``(Np + 1, n + 1)`` for controls on the control horizon,
        followed by the sampled k_aux."""
        states = np.empty((self.Np + 1, self.model.n + 1))
        states[0] = np.r_[q, 0.0]
        for i in range(self.Np):
            u_i = controls[i] if i < self.Nc else self.fallback(states[i, : self.model.n])
            states[i + 1] = np.asarray(self._step(states[i], u_i)).ravel()
        return states

    def _initial_guess(self, q, previous: Plan | None) -> np.ndarray:
        if previous is not None and previous.warm is not None:
            # Shift the previous solution by one interval: states, controls and the running
            # cost z (re-based to start at zero), extended by one step at the end.
            free = previous.u[: previous.control_horizon]
            nxt = previous.u[previous.control_horizon] if previous.control_horizon < len(
                previous.u) else free[-1]
            controls = np.vstack([free[1:], nxt[None, :]])
            old = previous.warm[: self._n_x].reshape(self.Np + 1, self.model.n + 1)
            last_u = controls[-1] if self.Nc == self.Np else self.fallback(old[-1, : self.model.n])
            states = np.vstack([old[1:], np.asarray(self._step(old[-1], last_u)).ravel()])
            states[:, -1] -= states[0, -1]
            states[0, : self.model.n] = q
            return np.r_[states.ravel(), controls.ravel()]
        # Cold start: the tail law applied along its own prediction, interval by interval.
        controls = np.array([np.clip(self.fallback(q), self.u_min, self.u_max)] * self.Nc)
        states = self.rollout(q, controls)
        for i in range(self.Nc):
            controls[i] = np.clip(self.fallback(states[i, : self.model.n]), self.u_min,
                                  self.u_max)
            states = self.rollout(q, controls)
        return np.r_[states.ravel(), controls.ravel()]

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """Solve (4.2) from the measured state ``q`` at time ``t`` (angles wrapped)."""
        q = self.model.wrap(real_array(q, "q", shape=(self.model.n,)))
        w0 = self._initial_guess(q, previous)
        solution, stats, solve_time = timed_solve(self._solver, w0, q, self._lbx, self._ubx,
                                                  self._lbg, self._ubg)
        w = np.asarray(solution["x"]).ravel()
        states = w[: self._n_x].reshape(self.Np + 1, self.model.n + 1)
        free = w[self._n_x:].reshape(self.Nc, self.model.m)
        tail = [self.fallback(states[i, : self.model.n]) for i in range(self.Nc, self.Np)]
        controls = np.vstack([free] + ([np.array(tail)] if tail else []))
        return Plan(u=controls, control_horizon=self.Nc, q=states[:, : self.model.n],
                    cost=float(solution["f"]),
                    status=str(stats["return_status"]), success=bool(stats["success"]),
                    iterations=int(stats["iter_count"]), solve_time=solve_time, warm=w)


# ---------------------------------------------------------------------------------------------
# Derivative-free optimiser: bang-bang feedbacks (5.20)-(5.21)
# ---------------------------------------------------------------------------------------------


class BangBangMPC:
    """Receding-horizon choice of the switching-surface parameters Lambda_1..Lambda_Nc.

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
    tail : {"k_aux", "bang_bang"}
        The law on ``[t + Tc, t + Tp]``: k_aux as in (5.21), or the bang-bang feedback with
        ``Lambda = 0`` (a bang-bang version of k_aux that turns at full rate).
    """

    def __init__(self, feedback: BangBangFeedback = BangBangFeedback(), delta: float = 0.1,
                 Tc: float = 0.2, Tp: float = DEFAULT_TP,
                 terminal_set: HeadingTerminalSet = HeadingTerminalSet(),
                 penalty: float = 100.0, max_evaluations: int = 400,
                 kaux_parameters: KAuxParameters = KAuxParameters(), quadrature_points: int = 3,
                 tail: str = "k_aux"):
        if tail not in ("k_aux", "bang_bang"):
            raise ValueError(f"tail must be 'k_aux' or 'bang_bang'; got {tail!r}")
        self.tail = tail
        self.Nc, self.Np = horizon_steps(delta, Tc, Tp)
        max_evaluations = positive_integer(max_evaluations, "max_evaluations")
        if quadrature_points not in (3, 5):
            raise ValueError("quadrature_points must be 3 or 5 (Simpson's rule)")
        self.feedback, self.delta, self.terminal_set = feedback, float(delta), terminal_set
        self.penalty, self.max_evaluations = float(penalty), int(max_evaluations)
        self.kaux_parameters = kaux_parameters
        taus = np.linspace(0.0, self.delta, quadrature_points)
        weights = np.ones(quadrature_points)
        weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
        self._taus, self._weights = taus, weights * (taus[1] - taus[0]) / 3.0

    def predict(self, q, Lambdas):
        """Predicted states ``(Np + 1, 3)``, controls ``(Np, 2)`` and predicted cost."""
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
        """Predicted cost plus the terminal-set penalty."""
        states, _, cost = self.predict(q, Lambdas)
        return cost + self.penalty * self.terminal_set.violation(states[-1])

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """Choose Lambda_1..Lambda_Nc from the measured state ``q`` (heading wrapped)."""
        q = unicycle.wrap(real_array(q, "q", shape=(3,)))
        if previous is not None and previous.warm is not None:
            start_point = np.vstack([previous.warm[1:], previous.warm[-1:]])
        else:
            start_point = np.zeros((self.Nc, 2, 4))
        x0 = start_point.ravel()
        clock = time.perf_counter()
        # The cost is piecewise constant in Lambda at fine scales: a simplex of size ~0.1
        # keeps Nelder-Mead looking at switching surfaces that really move.
        simplex = np.vstack([x0] + [x0 + 0.3 * e for e in np.eye(x0.size)])
        result = minimize(lambda z: self.objective(q, z), x0, method="Nelder-Mead",
                          options={"maxfev": self.max_evaluations, "initial_simplex": simplex,
                                   "xatol": 1e-3, "fatol": 1e-9})
        solve_time = time.perf_counter() - clock
        Lambdas = result.x.reshape(self.Nc, 2, 4)
        if self.objective(q, Lambdas) > self.objective(q, x0):  # never worse than the start
            Lambdas = start_point
        states, controls, cost = self.predict(q, Lambdas)
        feasible = self.terminal_set.contains(states[-1])
        return Plan(u=controls, control_horizon=self.Nc, q=states, cost=cost,
                    status="feasible" if feasible else "terminal set not reached",
                    success=feasible, iterations=int(result.nit), solve_time=solve_time,
                    warm=Lambdas)


_ZERO_LAMBDA = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


def _default_running_cost(q, u, ops):
    return running_cost(q, u, ops)


def _default_terminal_cost(q, ops):
    return terminal_cost(q, ops, 1e-10)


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
    """What a sampled-data loop applies given each solve's plan (the rule of :func:`run_mpc`).

    A successful plan's first control is applied and the plan is remembered; after a failure
    the loop applies what remains of the last accepted plan (its free controls, then its tail
    law), and past that plan's horizon ``fallback_law(q)`` at the measured state.
    ``previous`` is the last accepted plan, for warm starts.
    """

    def __init__(self, fallback_law):
        self.fallback_law = fallback_law
        self.previous: Plan | None = None
        self.since_success = 0

    def control(self, plan: Plan, q) -> np.ndarray:
        """The control to apply on the coming sampling interval."""
        if plan.success:
            self.previous, self.since_success = plan, 0
            return np.asarray(plan.u[0], dtype=float)
        self.since_success += 1
        if self.previous is not None and self.since_success < len(self.previous.u):
            return np.asarray(self.previous.u[self.since_success], dtype=float)
        return np.asarray(self.fallback_law(q), dtype=float)


def run_mpc(optimizer, q0, t_final: float, plant: KinematicModel | None = None,
            plant_substeps: int = 20, kaux_parameters: KAuxParameters = KAuxParameters(),
            disturbance=None, progress=None, stop=None) -> MPCResult:
    """Closed loop of the sampled-data MPC (4.2) with the optimiser ``optimizer``.

    Parameters
    ----------
    optimizer
        An object with ``delta`` and ``solve(t, q, previous) -> Plan``, built once.
    q0 : array_like, shape (n,)
    t_final : float
        Length of the run (s), a multiple of ``optimizer.delta``.
    plant : KinematicModel, optional
        The simulated plant; by default the optimiser's ``model`` (or the unicycle).
    plant_substeps : int
        RK4 steps per sampling interval of the plant simulation.
    disturbance : callable, optional
        ``disturbance(i, q, u) -> (q_next_offset)`` added to the state after each interval.
    progress : callable, optional
        Called as ``progress(i, steps)`` after each sampling interval.
    stop : callable, optional
        ``stop(q) -> bool`` checked at each sampling instant after the first; the run ends
        early (shorter arrays) when it returns True.
    """
    if not (hasattr(optimizer, "delta") and callable(getattr(optimizer, "solve", None))):
        raise ValueError(f"optimizer must have a delta and a solve(t, q, previous) method; "
                         f"got {optimizer!r}")
    delta = positive_number(optimizer.delta, "optimizer.delta")
    plant = plant or getattr(optimizer, "model", unicycle)
    if not isinstance(plant, KinematicModel):
        raise ValueError(f"plant must be a KinematicModel; got {plant!r}")
    cost_of = getattr(optimizer, "running_cost", _default_running_cost)
    fallback_law = getattr(optimizer, "fallback", lambda state: k_aux(state, kaux_parameters))
    q = plant.wrap(real_array(q0, "q0", shape=(plant.n,)))
    steps = steps_of(t_final, delta, "t_final", "delta")
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    for name, value in (("disturbance", disturbance), ("progress", progress), ("stop", stop)):
        callable_or_none(value, name)
    states = [q.copy()]
    applied, times, statuses, fallback, iterations, costs, predictions = ([] for _ in range(7))
    plan_controls = []
    fine_t, fine_q = [0.0], [q.copy()]
    closed_loop_cost, interval_costs = 0.0, []
    follower = PlanFollower(fallback_law)
    h = delta / plant_substeps
    plant_interval = _plant_interval(plant, cost_of, h, int(plant_substeps))
    for i in range(steps):
        t_i = i * delta
        plan = optimizer.solve(t_i, q, follower.previous)
        times.append(plan.solve_time)
        statuses.append(plan.status)
        iterations.append(plan.iterations)
        u = follower.control(plan, q)
        fallback.append(not plan.success)
        if plan.success:
            costs.append(plan.cost)
            predictions.append(plan.q)
            plan_controls.append(np.asarray(plan.u))
        else:
            costs.append(np.nan)
        applied.append(u)
        path, interval_cost = plant_interval(q, u)
        path = np.asarray(path).T
        interval_cost = float(interval_cost)
        fine_t.extend(t_i + h * np.arange(1, plant_substeps + 1))
        fine_q.extend(path)
        q = path[-1].copy()
        interval_costs.append(interval_cost)
        closed_loop_cost += interval_cost
        if disturbance is not None:
            offset = disturbance(i, q, u)
            try:
                offset = real_array(offset, "disturbance(i, q, u)", shape=(plant.n,))
            except ValueError as error:
                raise ValueError(f"{error} (returned at step {i})") from None
            q = q + offset
        q = plant.wrap(q)
        states.append(q.copy())
        if progress is not None:
            progress(i + 1, steps)
        if stop is not None and stop(q):
            break
    return MPCResult(
        t=delta * np.arange(len(states)), q=np.array(states), u=np.array(applied),
        solve_times=np.array(times), statuses=tuple(statuses), fallback=np.array(fallback),
        iterations=np.array(iterations), predicted_costs=np.array(costs),
        predictions=tuple(predictions), predicted_controls=tuple(plan_controls),
        closed_loop_cost=closed_loop_cost,
        fine_t=np.array(fine_t), fine_q=np.array(fine_q), interval_costs=np.array(interval_costs),
    )


def stabilize(q0, t_final: float = 20.0, delta: float | None = None, Tp: float | None = None,
              Tc: float | None = None, u_bound: float | None = None, substeps: int | None = None,
              design: StabilizingDesign | None = None, plant_substeps: int = 20,
              optimizer: SampledDataMPC | None = None, stop=None, progress=None) -> MPCResult:
    """Point stabilisation of the unicycle by MPC, Section 6.2.

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial configuration ``(x, y, theta)``; the heading is wrapped to ``(-pi, pi]``.
    t_final : float
        Length of the run (s), a multiple of ``delta``.
    delta, Tp, Tc, u_bound, substeps, design
        The options of :func:`stabilizer` (defaults: the thesis' design parameters).  Give
        them *or* a prebuilt ``optimizer``: beside an ``optimizer`` an option is accepted only
        if it equals what the optimiser was built with, and otherwise refused.
    plant_substeps : int
        RK4 steps per sampling interval of the plant simulation.
    optimizer : SampledDataMPC, optional
        Built once by :func:`stabilizer`, to run many initial states without rebuilding it.
    stop, progress : callable, optional
        As for :func:`run_mpc`.

    Returns
    -------
    MPCResult
        The closed loop of :func:`run_mpc`.

    Raises
    ------
    ValueError
        For a bad ``q0`` or option, or an option that contradicts the prebuilt ``optimizer``.
    """
    q0 = unicycle.wrap(real_array(q0, "q0", shape=(3,)))
    given = {name: value for name, value in (("delta", delta), ("Tp", Tp), ("Tc", Tc),
                                             ("u_bound", u_bound), ("substeps", substeps),
                                             ("design", design)) if value is not None}
    if optimizer is None:
        optimizer = stabilizer(**given)
    else:
        _check_prebuilt(optimizer, given)
    return run_mpc(optimizer, q0, t_final, plant_substeps=plant_substeps, stop=stop,
                   progress=progress)


def stabilizer(delta: float = 0.1, Tp: float = DEFAULT_TP, Tc: float | None = None,
               u_bound: float = 1.0, substeps: int = 2,
               design: StabilizingDesign = THESIS_DESIGN) -> SampledDataMPC:
    """The optimiser of :func:`stabilize`, built once.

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

    Returns
    -------
    SampledDataMPC
        With ``build_options`` recording the arguments, so that :func:`stabilize` can check
        options given beside it.
    """
    if not (isinstance(u_bound, numbers.Real) and np.isfinite(u_bound) and u_bound > 0):
        raise ValueError(f"u_bound must be a positive number; got {u_bound!r}")
    if not isinstance(design, StabilizingDesign):
        raise ValueError(f"design must be a StabilizingDesign; got {design!r}")

    def weighted_terminal_cost(q, ops):
        return design.terminal_cost(q, ops, 1e-10)

    optimizer = SampledDataMPC(
        delta=delta, Tc=Tc, Tp=Tp, terminal_set=design.terminal_set,
        u_min=(-u_bound, -u_bound), u_max=(u_bound, u_bound), substeps=substeps,
        terminal_cost=weighted_terminal_cost, use_terminal_cost=design.terminal_weight > 0,
        kaux_parameters=design.kaux)
    optimizer.build_options = {"delta": float(delta), "Tp": float(Tp),
                               "Tc": float(Tp if Tc is None else Tc), "u_bound": float(u_bound),
                               "substeps": int(substeps), "design": design}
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
        same = value == built[name] if name == "design" else math.isclose(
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
