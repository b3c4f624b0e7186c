"""The stability conditions SC1-SC5 of Chapter 4 for the unicycle designs of Section 6.2.

A design (:class:`thesislib.unicycle_mpc.StabilizingDesign`) fixes the terminal cost ``c W``, the
terminal set S and the auxiliary law k_aux.  Theorem 18 of the thesis needs of them:

SC1
    S is closed and contains the origin.
SC2
    L is continuous, ``L(0) = 0``, bounded below by a positive definite radially unbounded
    function, and the extended velocity set ``{(f(q, u), l) : l >= L(q, u), u in U}`` is convex.
SC3
    W is positive semidefinite and continuously differentiable.
SC4
    S can be reached within ``Tp`` from every state the closed loop visits.
SC5a
    In S (outside the target set Sigma, where the closed loop stops), k_aux decreases W at
    least as fast as L accumulates: ``c grad W(q) . f(q, k_aux(q)) + L(q) <= 0``.
SC5b
    S is invariant under k_aux for a short time.

This module checks each one numerically on states chosen where the conditions are tight
(near ``r = 0``, on the boundary of S), and gives the analytic bound of SC5a,
:func:`sc5a_weight_bound`.  For the MPC without terminal ingredients (Theorem 20) it gives the
a-priori suboptimality index, :func:`suboptimality_index` and :func:`certified_index`.

Notation: ``r = ||(x, y)||``, ``phi(x, y)`` the heading towards the origin, ``a = theta -
phi`` (wrapped) the heading error, ``g`` the gain of k_aux (pi/4), ``v_c`` its creep speed
(0.1) and ``r_b`` the radius of its turning ball (0.05).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ._validate import positive_integer, positive_number, real_array
from ._validate import seed as seed_value
from .feedback import heading_to_origin, k_aux_scalar
from .geometry import wrap_angle
from .models import unicycle
from .ocp import running_cost
from .unicycle_mpc import StabilizingDesign

__all__ = [
    "GOLDEN_RATIO",
    "terminal_cost_gradient",
    "sc5a_margin",
    "sc5a_weight_bound",
    "sampled_weight",
    "sample_terminal_set",
    "sample_target_set",
    "target_margin",
    "sampled_conditions",
    "value_decrease",
    "boundary_states",
    "differentiability_defect",
    "reach_time",
    "invariance_violation",
    "ConditionCheck",
    "check_conditions",
    "suboptimality_index",
    "exponential_controllability",
    "certified_index",
    "stage_cost_ratios",
]

#: ``max_t t (t + 2) / (1 + t^2)`` over ``t >= 0``, reached at ``t = GOLDEN_RATIO``: the largest
#: value of ``|theta| (|theta| + 2 r) / (r^2 + theta^2)``, which bounds the turning term of
#: SC5a against L (see :func:`sc5a_weight_bound`).
GOLDEN_RATIO = (1.0 + math.sqrt(5.0)) / 2.0

# Bounds of the loops driven by an argument: steps of reach_time, draws of the samplers per
# state asked for (a design whose S holds few states outside Sigma within radius_max).
_MAX_STEPS = 1_000_000
_DRAWS_PER_STATE = 1000


def _design(design) -> StabilizingDesign:
    if not isinstance(design, StabilizingDesign):
        raise ValueError(f"design must be a thesislib.unicycle_mpc.StabilizingDesign; got {design!r}")
    return design


def _state(q) -> np.ndarray:
    return real_array(q, "q", shape=(3,))


def terminal_cost_gradient(q, design: StabilizingDesign = StabilizingDesign()) -> np.ndarray:
    """Gradient of ``c W`` of (6.9) with the design's corner eta (``c`` its terminal weight).

    ``grad W = (x r + x theta^2 / s, y r + y theta^2 / s, theta |theta| + 2 rho theta)`` with
    ``s = sqrt(r^2 + eta^2)`` and ``rho = s - eta``.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).

    Returns
    -------
    numpy.ndarray, shape (3,)

    Raises
    ------
    ValueError
        For ``eta = 0`` (W as printed) at ``r = 0``, where the gradient is not defined.
    """
    design = _design(design)
    x, y, theta = (float(v) for v in _state(q))
    r = math.hypot(x, y)
    eta = design.corner
    s = math.hypot(r, eta)
    if s == 0.0:
        raise ValueError("grad W is not defined at r = 0 for W as printed (corner = 0)")
    rho = s - eta
    gradient = np.array([x * r + x * theta**2 / s, y * r + y * theta**2 / s,
                         theta * abs(theta) + 2.0 * rho * theta])
    return design.terminal_weight * gradient


def sc5a_margin(q, design: StabilizingDesign = StabilizingDesign()) -> float:
    """The SC5a margin ``c grad W(q) . f(q, k_aux(q)) + L(q)`` at one state.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).

    Returns
    -------
    float
        SC5a holds at ``q`` when the margin is ``<= 0``.

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers or ``design`` not a
        :class:`~thesislib.unicycle_mpc.StabilizingDesign`.
    """
    q = _state(q)
    design = _design(design)
    u = np.array(k_aux_scalar(float(q[0]), float(q[1]), float(q[2]), design.kaux))
    return float(terminal_cost_gradient(q, design) @ unicycle.f(q, u) + running_cost(q))


def sc5a_weight_bound(design: StabilizingDesign = StabilizingDesign()) -> dict:
    """The smallest terminal weight ``c`` for which SC5a holds on S outside Sigma, analytically.

    *Outside the turning ball* (``r >= r_b``) k_aux drives at ``v_c`` with ``w = -g a``, and
    ``x cos(theta) + y sin(theta) = -r cos(a)``, so with ``s = sqrt(r^2 + eta^2)``::

        grad W . f = -v_c cos(a) (r^2 + (r / s) theta^2) - g a theta (|theta| + 2 rho).

    With ``|a| <= tol``, ``r / s >= k = r_b / sqrt(r_b^2 + eta^2)``, ``rho <= r`` and
    ``|theta| (|theta| + 2 r) <= GOLDEN_RATIO (r^2 + theta^2)``, SC5a holds for
    ``c >= 1 / (v_c k cos(tol) - g tol GOLDEN_RATIO)`` (tight for ``eta = 0``: the sup is
    reached at ``a = -tol sign(theta)``, ``|theta| = GOLDEN_RATIO r``), and for no ``c`` when
    that denominator is not positive.

    *Inside the ball* (``r < r_b``, ``|theta| >`` Sigma's heading ``theta_S``) k_aux turns on
    the spot, ``w = -g theta`` (saturated at ``w_max``), so ``grad W . f = -g |theta|
    (theta^2 + 2 rho |theta|)``; as ``r -> 0`` SC5a needs ``c >= 1 / (g |theta|)``, worst at
    ``|theta| -> theta_S``: ``c >= 1 / (g theta_S)`` (with the saturated turn, ``c`` a little
    above 1 suffices).  This region matters whether S holds the whole ball or only the part
    of it that faces the origin.

    Parameters
    ----------
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).

    Returns
    -------
    dict
        ``{"outside": c_out, "inside": c_in, "bound": max(c_out, c_in)}``; ``inf`` where no
        weight suffices.

    Raises
    ------
    ValueError
        If the gain saturates on the heading condition (``g tol > w_max``), which the bound
        does not cover.
    """
    design = _design(design)
    p, tol = design.kaux, design.heading_tolerance
    if p.gain * tol > p.w_max:
        raise ValueError("the analytic bound assumes g * tol <= w_max (no saturation on S)")
    eta, r_b = design.corner, p.target_radius
    k = r_b / math.hypot(r_b, eta)
    denominator = p.creep_speed * k * math.cos(tol) - p.gain * tol * GOLDEN_RATIO
    outside = 1.0 / denominator if denominator > 0 else math.inf
    theta_s = design.target.heading
    if p.gain * theta_s <= p.w_max:
        inside = 1.0 / (p.gain * theta_s)
    else:  # saturated turn at Sigma's edge: ratio (r^2 + theta^2) / (w_max (theta^2 + 2 rho theta))
        inside = (1.0 + (r_b / theta_s) ** 2) / p.w_max
    return {"outside": outside, "inside": inside, "bound": max(outside, inside)}


def sampled_weight(design: StabilizingDesign = StabilizingDesign(), samples: int = 20_000,
                   seed: int = 1) -> dict:
    """The terminal weight SC5a needs on a sample of S outside Sigma: a numerical bound.

    For a weight ``c`` SC5a reads ``c (-grad W . f) >= L``; on each state of
    :func:`sample_terminal_set` where k_aux decreases W the weight needed is
    ``L / (-grad W . f)`` (W with weight 1), and the largest over the sample is a lower bound
    of the analytic :func:`sc5a_weight_bound`, computed without its derivation.

    Parameters
    ----------
    design : StabilizingDesign, default StabilizingDesign()
        The design (its terminal weight is ignored).
    samples : int, default 20000
        Number of states.
    seed : int, default 1
        Seed of the sample.

    Returns
    -------
    dict
        ``"outside"`` and ``"inside"``: the largest weight needed away from the turning ball and
        in it (``nan`` where the sample has no state there); ``"increasing"``: the number of
        states where k_aux does not decrease W (no weight helps there).

    Raises
    ------
    ValueError
        If ``design`` is not a :class:`~thesislib.unicycle_mpc.StabilizingDesign`, or the
        sample size or seed is invalid (see :func:`sample_terminal_set`).
    """
    design = _design(design)
    unit = StabilizingDesign(terminal_weight=1.0, heading_tolerance=design.heading_tolerance,
                             ball_in_terminal_set=design.ball_in_terminal_set,
                             corner=design.corner, kaux=design.kaux, target=design.target)
    sample = sample_terminal_set(samples, unit, seed=seed)
    sample = sample[np.hypot(sample[:, 0], sample[:, 1]) > 0]
    L = np.sum(sample**2, axis=1)
    flow = np.array([sc5a_margin(q, unit) for q in sample]) - L     # grad W . f, weight 1
    decreasing = flow < 0
    needed = np.where(decreasing, L / np.where(decreasing, -flow, 1.0), np.inf)
    ball = np.hypot(sample[:, 0], sample[:, 1]) <= design.kaux.target_radius
    def largest(mask):
        chosen = needed[mask & decreasing]
        return float(chosen.max()) if chosen.size else math.nan
    return {"outside": largest(~ball), "inside": largest(ball),
            "increasing": int(np.sum(~decreasing))}


def sample_terminal_set(count: int, design: StabilizingDesign = StabilizingDesign(),
                        radius_max: float = 3.0, seed: int = 0) -> np.ndarray:
    """Seeded states of S outside Sigma, dense where SC5a is tight.

    Three seeded families, a third each:

    * positions with the radius log-uniform in ``[1e-6, radius_max]`` (many near ``r = 0``);
    * positions uniform in the disc of radius ``radius_max``;
    * *Sigma's corner*: ``r`` log-uniform in ``[1e-6, r_b]`` and ``|theta|`` within 20 % above
      Sigma's heading bound, where the turn on the spot decreases W most slowly against L
      (the inside bound of :func:`sc5a_weight_bound`).

    Headings obey the heading condition, half exactly on its boundary ``phi +- tol`` and half
    inside; if the design's S holds the turning ball, states in the ball (other than the
    corner family) get any heading.  States in Sigma are left out (SC5a is asked outside the
    target set, where the closed loop has not stopped).

    Parameters
    ----------
    count : int
        Number of states.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).
    radius_max : float, default 3.0
        Largest distance (m) from the origin.
    seed : int, default 0
        Seed of the sample.

    Returns
    -------
    numpy.ndarray, shape (count, 3)

    Raises
    ------
    ValueError
        For bad input, or when ``1000 count`` draws do not find ``count`` states of S outside
        Sigma (a target set that covers S within ``radius_max``).
    """
    design = _design(design)
    count = positive_integer(count, "count")
    radius_max = positive_number(radius_max, "radius_max")
    rng = np.random.default_rng(seed_value(seed, "seed"))
    S, target, tol = design.terminal_set, design.target, design.heading_tolerance
    r_b = design.kaux.target_radius
    states: list[np.ndarray] = []
    for _ in range(_DRAWS_PER_STATE * count):
        if len(states) == count:
            break
        family = rng.integers(3)
        a = rng.choice([-tol, tol]) if rng.uniform() < 0.5 else rng.uniform(-tol, tol)
        if family == 2:
            r = math.exp(rng.uniform(math.log(1e-6), math.log(r_b)))
            theta = rng.choice([-1.0, 1.0]) * target.heading * rng.uniform(1.0, 1.2)
            angle = theta - a + math.pi          # the position whose phi is theta - a
            x, y = r * math.cos(angle), r * math.sin(angle)
        else:
            if family == 0:
                r = math.exp(rng.uniform(math.log(1e-6), math.log(radius_max)))
            else:
                r = radius_max * math.sqrt(rng.uniform(1e-12, 1.0))
            angle = rng.uniform(-math.pi, math.pi)
            x, y = r * math.cos(angle), r * math.sin(angle)
            if S.ball_radius > 0 and r <= S.ball_radius:
                theta = rng.uniform(-math.pi, math.pi)
            else:
                theta = wrap_angle(heading_to_origin(x, y) + a)
        q = np.array([x, y, wrap_angle(theta)])
        if not target.contains(q) and S.contains(q):
            states.append(q)
    if len(states) < count:
        raise ValueError(f"{_DRAWS_PER_STATE * count} draws found {len(states)} of the "
                         f"count={count} states of S outside Sigma within radius_max="
                         f"{radius_max}: the design's S holds (almost) no state outside its "
                         "target set there; give a design with a smaller target set or a larger "
                         "radius_max")
    return np.array(states)


def sample_target_set(count: int, design: StabilizingDesign = StabilizingDesign(),
                      seed: int = 0) -> np.ndarray:
    """Seeded states of the target set Sigma (which S contains), dense where SC5a is worst.

    Half uniform in Sigma (position uniform in its disc, heading uniform in its bounds), a
    quarter on its rim ``r = radius`` and a quarter with ``theta = 0``: there ``grad W . f``
    vanishes under k_aux (no turn, and no motion in the turning ball) while ``L = r^2 > 0``.
    ``r = 0`` is left out, where W's gradient is not defined as printed.

    Parameters
    ----------
    count : int
        Number of states.
    design : StabilizingDesign, default StabilizingDesign()
        The design whose Sigma is sampled.
    seed : int, default 0
        Seed of the sample.

    Returns
    -------
    numpy.ndarray, shape (count, 3)
        Every state lies in Sigma and in S.

    Raises
    ------
    ValueError
        If ``count`` is not a positive integer or ``seed`` not a valid seed.
    """
    design = _design(design)
    count = positive_integer(count, "count")
    rng = np.random.default_rng(seed_value(seed, "seed"))
    target = design.target
    family = rng.integers(4, size=count)
    r = target.radius * np.sqrt(rng.uniform(1e-12, 1.0, count))
    r = np.where(family == 2, target.radius, r)
    theta = rng.uniform(-target.heading, target.heading, count)
    theta = np.where(family == 3, 0.0, theta)
    angle = rng.uniform(-math.pi, math.pi, count)
    states = np.column_stack([r * np.cos(angle), r * np.sin(angle), theta])
    # on the rim, a rounding error may put the position just outside Sigma: pull it in
    for q in states:
        while math.hypot(q[0], q[1]) > target.radius:
            q[0], q[1] = math.nextafter(q[0], 0.0), math.nextafter(q[1], 0.0)
    return states


def target_margin(design: StabilizingDesign = StabilizingDesign(), radii: int = 41,
                  headings: int = 41, directions: int = 24) -> dict:
    """The largest SC5a margin in Sigma, on a polar grid (``m_Sigma`` of chapter 6).

    In Sigma the closed loop has reached its target, and no design with W (6.9) and L (6.8) can
    meet SC5a there: where ``theta = 0`` and ``x = 0 < |y|``, ``W_theta = 0`` and f has no
    y-component, so ``grad W . f = 0`` for every control while ``L = y^2 > 0`` (and k_aux, which
    neither turns nor moves there, gives ``grad W . f = 0`` at every ``theta = 0`` in its ball).
    The largest margin bounds how much the optimal cost can rise from one sample to the next
    when the predicted terminal state lies in Sigma (the proposition of chapter 6).

    Parameters
    ----------
    design : StabilizingDesign, default StabilizingDesign()
        The design.
    radii, headings, directions : int
        Grid points in ``r`` (in ``(0, radius]``), ``theta`` (in ``[-heading, heading]``,
        0 included for an odd count) and the direction of the position.

    Returns
    -------
    dict
        ``"max"``: the largest margin; ``"at"``: the state (array) where it is reached;
        ``"rim"``: ``radius ** 2``, the margin at ``theta = 0`` on Sigma's rim, where the grid
        finds the maximum for the thesis' and the book's designs.

    Raises
    ------
    ValueError
        If ``radii``, ``headings`` or ``directions`` is not a positive integer.
    """
    design = _design(design)
    radii, headings, directions = (positive_integer(radii, "radii"),
                                   positive_integer(headings, "headings"),
                                   positive_integer(directions, "directions"))
    target = design.target
    best, where = -math.inf, None
    for r in np.linspace(target.radius / radii, target.radius, radii):
        for angle in np.linspace(-math.pi, math.pi, directions, endpoint=False):
            x, y = r * math.cos(angle), r * math.sin(angle)
            while math.hypot(x, y) > target.radius:
                x, y = math.nextafter(x, 0.0), math.nextafter(y, 0.0)
            for theta in np.linspace(-target.heading, target.heading, headings):
                margin = sc5a_margin((x, y, theta), design)
                if margin > best:
                    best, where = margin, np.array([x, y, theta])
    return {"max": float(best), "at": where, "rim": target.radius**2}


def sampled_conditions(states, optimizer, law) -> tuple[np.ndarray, np.ndarray]:
    """SC5a and SC5b on the optimiser's own grid: the law held over one sampling interval.

    The discrete counterparts of SC5a and SC5b that the candidate of the safeguard
    (:class:`thesislib.mpc.SampledDataMPC`, ``candidate_law``) relies on: with ``F`` and ``l``
    one interval of the optimiser's discretisation (:meth:`~thesislib.mpc.SampledDataMPC.step`)
    and ``W`` its terminal cost, the *sampled decrease* ``l(q, k(q)) + W(F(q, k(q))) - W(q)``
    (``<= 0`` is SC5a', and ``<= delta m_Sigma`` in Sigma) and the violation of S at
    ``F(q, k(q))`` (``0`` is SC5b').

    Parameters
    ----------
    states : array_like, shape (K, 3)
        States of S.
    optimizer : SampledDataMPC
        An optimiser with a terminal cost and a terminal set (e.g.
        :func:`thesislib.unicycle_mpc.stabilizer`).
    law : callable
        ``law(q) -> u`` (NumPy), the auxiliary law held over the interval.

    Returns
    -------
    decrease : numpy.ndarray, shape (K,)
    violation : numpy.ndarray, shape (K,)
        The violation of S (m) after the interval.

    Raises
    ------
    ValueError
        For states of the wrong shape, or an optimiser without a terminal cost or set.
    """
    states = real_array(states, "states")
    if states.ndim != 2 or states.shape[1] != 3:
        raise ValueError(f"states must have shape (K, 3); got {states.shape}")
    if getattr(optimizer, "terminal_cost", None) is None or \
            getattr(optimizer, "terminal_set", None) is None or not hasattr(optimizer, "step"):
        raise ValueError("optimizer must be a SampledDataMPC with a terminal cost and a terminal "
                         "set")
    decrease, violation = np.empty(len(states)), np.empty(len(states))
    for k, q in enumerate(states):
        q_next, cost = optimizer.step(q, np.asarray(law(q), dtype=float).ravel())
        decrease[k] = (cost + float(optimizer.terminal_cost(q_next, np))
                       - float(optimizer.terminal_cost(q, np)))
        violation[k] = optimizer.terminal_set.violation(q_next)
    return decrease, violation


def value_decrease(result) -> np.ndarray:
    """The one-step change of the optimal cost along a closed loop, plus the cost it paid.

    ``V(t_{i+1}) - V(t_i) + int_{t_i}^{t_{i+1}} L`` for every pair of consecutive solved
    problems: the quantity the decrease argument of Theorem 18 bounds by ``0`` (SC5a on all
    of S) and the proposition of chapter 6 by ``delta * m_Sigma`` (SC5a outside Sigma only).
    Pairs with a failed solve on either side are NaN.

    Parameters
    ----------
    result : MPCResult
        A closed loop of :func:`thesislib.unicycle_mpc.stabilize` (it records ``predicted_costs``
        and ``interval_costs``).

    Returns
    -------
    numpy.ndarray, shape (K - 1,)

    Raises
    ------
    ValueError
        If ``result`` lacks ``predicted_costs`` and ``interval_costs`` of one entry per
        sampling interval, at least two.
    """
    costs = np.asarray(getattr(result, "predicted_costs", None), dtype=float)
    paid = np.asarray(getattr(result, "interval_costs", None), dtype=float)
    if costs.ndim != 1 or paid.shape != costs.shape or costs.size < 2:
        raise ValueError("result must be an MPCResult with predicted_costs and interval_costs "
                         "of one entry per sampling interval (at least two)")
    return costs[1:] - costs[:-1] + paid[:-1]


def boundary_states(count: int, design: StabilizingDesign = StabilizingDesign(),
                    radius_max: float = 1.0, seed: int = 0) -> np.ndarray:
    """Seeded states on the boundary of S, where invariance (SC5b) is decided.

    On the heading condition ``a = +-tol`` with ``r`` log-uniform in ``[1e-4, radius_max]``,
    and, when S holds the turning ball, on its sphere ``r = r_b`` with any heading.

    Parameters
    ----------
    count : int
        Number of states.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).
    radius_max : float, default 1.0
        Largest distance (m) from the origin.
    seed : int, default 0
        Seed of the sample.

    Returns
    -------
    numpy.ndarray, shape (count, 3)
        Every state lies in S.

    Raises
    ------
    ValueError
        For bad input, or when ``1000 count`` draws do not find ``count`` states of S.
    """
    design = _design(design)
    count = positive_integer(count, "count")
    radius_max = positive_number(radius_max, "radius_max")
    rng = np.random.default_rng(seed_value(seed, "seed"))
    S, tol = design.terminal_set, design.heading_tolerance
    states: list[np.ndarray] = []
    for _ in range(_DRAWS_PER_STATE * count):
        if len(states) == count:
            break
        angle = rng.uniform(-math.pi, math.pi)
        if S.ball_radius > 0 and rng.uniform() < 0.25:
            r, theta = S.ball_radius, rng.uniform(-math.pi, math.pi)
            x, y = r * math.cos(angle), r * math.sin(angle)
            while math.hypot(x, y) > r:      # on the sphere, not a rounding error outside it
                x, y = math.nextafter(x, 0.0), math.nextafter(y, 0.0)
        else:
            r = math.exp(rng.uniform(math.log(1e-4), math.log(radius_max)))
            x, y = r * math.cos(angle), r * math.sin(angle)
            theta = wrap_angle(heading_to_origin(x, y) + rng.choice([-tol, tol]))
        q = np.array([x, y, theta])
        if S.violation(q) <= 1e-12:
            states.append(q)
    if len(states) < count:
        raise ValueError(f"{_DRAWS_PER_STATE * count} draws found {len(states)} of the "
                         f"count={count} states of S within radius_max={radius_max}: the "
                         "design's S holds (almost) none of the drawn states")
    return np.array(states)


def differentiability_defect(q, design: StabilizingDesign = StabilizingDesign(),
                             step: float = 1e-6, wrap: bool = True) -> float:
    """Second-difference test of the differentiability of ``c W`` at one state.

    ``max_e |W(q + h e) + W(q - h e) - 2 W(q)| / h`` over the coordinate directions ``e``
    tends to 0 as ``h -> 0`` where W is differentiable, and to the size of the kink where it
    is not: at ``r = 0`` with W as printed it tends to ``2 c theta^2`` along ``x`` and ``y``
    (W grows like ``c r theta^2`` in every direction of the plane).  SC3 asks for W to be
    continuously differentiable, so a non-vanishing defect at a state of S breaks it.

    With ``wrap`` (default) the heading of every perturbed state is wrapped to ``(-pi, pi]``
    first, as the closed loop measures it: W, even in ``theta`` and increasing in
    ``|theta|``, then has a ridge at ``theta = +-pi`` (the defect tends to
    ``2 c |dW/dtheta|`` there), which states of S reach.

    Parameters
    ----------
    q : array_like, shape (3,)
        Pose.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).
    step : float, default 1e-6
        The difference step ``h``.
    wrap : bool, default True
        Wrap the heading of the perturbed states to ``(-pi, pi]``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers, ``design`` not a
        :class:`~thesislib.unicycle_mpc.StabilizingDesign` or ``step`` not a positive number.
    """
    design = _design(design)
    q = _state(q)
    step = positive_number(step, "step")

    def W(state):
        state = np.array(state, dtype=float)
        if wrap:
            state[2] = wrap_angle(state[2])
        return float(design.terminal_cost(state))

    centre = W(q)
    worst = 0.0
    for e in np.eye(3):
        second = W(q + step * e) + W(q - step * e) - 2 * centre
        worst = max(worst, abs(second) / step)
    return worst


def reach_time(q, design: StabilizingDesign = StabilizingDesign(), w_max: float = 1.0,
               dt: float = 1e-3, t_max: float = 10.0) -> float:
    """Time to enter S by turning on the spot at ``|w| = w_max`` towards ``phi(x, y)``.

    Any state reaches S this way within ``pi / w_max`` (SC4 with ``Tp >= pi / w_max``): a
    witness that the terminal constraint can be met, found without the optimiser.

    Parameters
    ----------
    q : array_like, shape (3,)
        Initial pose.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).
    w_max : float, default 1.0
        Turn rate (rad/s).
    dt : float, default 0.001
        Simulation step (s); at least ``t_max / 1e6``.
    t_max : float, default 10.0
        Give up after this time (s).

    Returns
    -------
    float
        The entry time (s); ``inf`` if S is not entered within ``t_max``.

    Raises
    ------
    ValueError
        For bad input, among it a ``dt`` that would take more than ``1e6`` steps to reach
        ``t_max``.
    """
    design = _design(design)
    x, y, theta = (float(v) for v in _state(q))
    w_max, dt, t_max = (positive_number(w_max, "w_max"), positive_number(dt, "dt"),
                        positive_number(t_max, "t_max"))
    steps = math.floor(t_max / dt + 1e-9)
    if steps > _MAX_STEPS:
        raise ValueError(f"dt={dt} must be at least t_max / {_MAX_STEPS:.0e} = "
                         f"{t_max / _MAX_STEPS:.3g} s: t_max / dt = {t_max / dt:.3g} steps")
    S = design.terminal_set
    direction = math.copysign(1.0, -wrap_angle(theta - heading_to_origin(x, y)))
    t = 0.0
    for _ in range(steps + 1):      # counted: a dt too small to advance t cannot hang the loop
        if S._violation(x, y, theta) <= 0.0:      # S.contains without re-checking the floats
            return t
        theta += direction * w_max * dt
        t += dt
    return math.inf


def invariance_violation(q, design: StabilizingDesign = StabilizingDesign(),
                         duration: float = 0.5, hold: float = 0.01) -> float:
    """Largest violation of S (m) along k_aux from ``q`` over ``duration`` (SC5b).

    k_aux is held over intervals of ``hold`` seconds and the unicycle moves along its exact
    arcs; the violation is :meth:`~thesislib.unicycle_mpc.HeadingTerminalSet.violation` at the end of
    every interval (zero while the state stays in S).

    Parameters
    ----------
    q : array_like, shape (3,)
        Initial pose, normally in S.
    design : StabilizingDesign, default StabilizingDesign()
        Terminal weight, heading tolerance, corner and k_aux of the design (the default is
        the design as printed in the thesis).
    duration : float, default 0.5
        Length of the k_aux motion (s).
    hold : float, default 0.01
        Sample-and-hold period of k_aux (s).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``q`` is not three finite numbers, ``design`` not a
        :class:`~thesislib.unicycle_mpc.StabilizingDesign`, or ``duration`` or ``hold`` not a
        positive number.
    """
    design = _design(design)
    x, y, theta = (float(v) for v in _state(q))
    duration, hold = positive_number(duration, "duration"), positive_number(hold, "hold")
    S = design.terminal_set
    worst = S._violation(x, y, theta)               # S.violation, the floats checked above
    for _ in range(max(1, round(duration / hold))):
        v, w = k_aux_scalar(x, y, theta, design.kaux)
        if abs(w) < 1e-12:
            x, y = x + v * hold * math.cos(theta), y + v * hold * math.sin(theta)
        else:
            th = theta + w * hold
            x = x + v / w * (math.sin(th) - math.sin(theta))
            y = y - v / w * (math.cos(th) - math.cos(theta))
            theta = th
        worst = max(worst, S._violation(x, y, theta))
    return worst


@dataclass(frozen=True)
class ConditionCheck:
    """The outcome of :func:`check_conditions` for one design.

    Attributes
    ----------
    sc1, sc2, sc3, sc4, sc5a, sc5b : bool
        Whether each condition held on the states checked, *as Theorem 18 states it*: SC3
        at ``r = 0`` and across ``theta = +-pi``, SC5a on all of S (Sigma included).
    sc1_limits_outside : int
        Limit points of sequences in S (on the heading boundary, at ``r = 0``, on the rims of
        the ball and of Sigma) that lie outside S: ``> 0`` means S is not closed.
    sc2_failures : tuple of str
        What SC2 found wrong ("L(0) != 0", "L not positive", ...); empty where it holds.
    sc3_defect : float
        Largest differentiability defect (step 1e-8) at ``r = 0`` in S.
    sc3_wrap_defect : float
        Largest differentiability defect (step 1e-8) at ``theta = pi`` in S, the heading
        wrapped as the closed loop measures it.
    sc3_origin : bool
        Whether the defect at ``r = 0`` shrinks with the step (W is C^1 there).
    sc3_ridge : bool
        Whether the defect at ``theta = pi`` shrinks with the step (it does not for W of
        (6.9), whose wrapped heading has a ridge there).
    sc4_worst_time : float
        Longest time (s) to reach S by turning on the spot.
    sc5a_worst_margin : float
        Largest SC5a margin on S, Sigma included (``<= 0`` where it holds).
    sc5a_outside : bool
        Whether SC5a holds on the sample of S outside Sigma.
    sc5a_outside_margin : float
        Largest SC5a margin on S outside Sigma.
    sc5a_target_margin : float
        Largest SC5a margin on the sample of Sigma.
    sc5a_bound : dict
        :func:`sc5a_weight_bound` of the design.
    sc5b_worst : float
        Largest violation of S (m) along k_aux from the boundary.
    sc5b_fraction : float
        Fraction of boundary states whose k_aux motion leaves S.
    """

    sc1: bool
    sc2: bool
    sc3: bool
    sc4: bool
    sc5a: bool
    sc5b: bool
    sc1_limits_outside: int
    sc2_failures: tuple
    sc3_defect: float
    sc3_wrap_defect: float
    sc3_origin: bool
    sc3_ridge: bool
    sc4_worst_time: float
    sc5a_worst_margin: float
    sc5a_outside: bool
    sc5a_outside_margin: float
    sc5a_target_margin: float
    sc5a_bound: dict
    sc5b_worst: float
    sc5b_fraction: float

    @property
    def all_hold(self) -> bool:
        """Whether SC1-SC5 all hold as Theorem 18 states them."""
        return all((self.sc1, self.sc2, self.sc3, self.sc4, self.sc5a, self.sc5b))

    @property
    def proposition_holds(self) -> bool:
        """Whether the hypotheses of the proposition of chapter 6 hold on the states checked.

        SC1, SC2, SC4 and SC5b as stated, SC5a on S outside Sigma only, and W continuously
        differentiable at ``r = 0`` (its ridge at ``theta = +-pi`` is allowed: W is locally
        Lipschitz, which is all the decrease argument needs of it).
        """
        return all((self.sc1, self.sc2, self.sc3_origin, self.sc4, self.sc5a_outside,
                    self.sc5b))


def _limit_points(design: StabilizingDesign, S, rng) -> np.ndarray:
    """Limits of sequences of states of S, computed from formulas (not selected by S).

    The heading boundary ``theta = phi +- tol`` (a limit of ``phi +- tol (1 - 1/k)``), the
    origin of the plane with every heading (a limit of states facing the origin as
    ``r -> 0``), the rim of the turning ball (if S holds it) and the rim of Sigma.
    """
    tol, target = design.heading_tolerance, design.target
    points = []
    for _ in range(400):
        r = math.exp(rng.uniform(math.log(1e-4), math.log(3.0)))
        angle = rng.uniform(-math.pi, math.pi)
        x, y = r * math.cos(angle), r * math.sin(angle)
        points.append((x, y, wrap_angle(heading_to_origin(x, y) + rng.choice([-tol, tol]))))
    points += [(0.0, 0.0, theta) for theta in np.linspace(-math.pi, math.pi, 37)]
    rims = [target.radius]
    if S.ball_radius > 0:
        rims.append(S.ball_radius)
    for rim in rims:
        for angle in np.linspace(-math.pi, math.pi, 24, endpoint=False):
            theta = target.heading * rng.choice([-1.0, 1.0]) if rim == target.radius else \
                rng.uniform(-math.pi, math.pi)
            x, y = rim * math.cos(angle), rim * math.sin(angle)
            while math.hypot(x, y) > rim:
                x, y = math.nextafter(x, 0.0), math.nextafter(y, 0.0)
            points.append((x, y, theta))
    return np.array(points)


def _sc2_failures(L, u_bound: float, rng) -> tuple:
    """What is wrong with L for SC2: ``L(0) = 0``, positive elsewhere, radially unbounded."""
    failures = []
    if abs(float(L(np.zeros(3)))) > 1e-12:
        failures.append(f"L(0) = {float(L(np.zeros(3))):.3g}, not 0")
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # the axes too: a cost that ignores one coordinate vanishes along it
    directions = np.vstack([np.eye(3), -np.eye(3), directions])
    small = [float(L(d * scale)) for d in directions for scale in (1e-3, 0.1, 1.0)]
    if not all(value > 0 for value in small):
        failures.append("L is not positive away from the origin")
    # radially unbounded: the least value of L on spheres grows without bound
    least = [min(float(L(d * radius)) for d in directions) for radius in (10.0, 100.0, 1000.0)]
    if not (least[0] < least[1] < least[2] and least[2] > 100.0):
        failures.append("L is not radially unbounded")
    try:
        unicycle.input_fields()     # raises for a model that is not control-affine
    except ValueError as error:
        failures.append(f"f is not affine in u: {error}")
    if not u_bound > 0:
        failures.append("the control set is empty")
    return tuple(failures)


def check_conditions(design: StabilizingDesign = StabilizingDesign(), Tp: float = 3.2,
                     samples: int = 20_000, boundary: int = 2_000, seed: int = 1,
                     u_bound: float = 1.0, terminal_set=None,
                     running_cost=running_cost, reach_states: int = 500) -> ConditionCheck:
    """Check SC1-SC5 for ``design`` numerically, on seeded states where they are tight.

    * SC1: the origin lies in S, and so do the limits of sequences of states of S, computed
      from formulas rather than picked by S (the heading boundary, ``r = 0`` with every
      heading, the rims of the ball and of Sigma): a set that misses its limits is not closed.
    * SC2: ``L(0) = 0``; L positive on 618 seeded states (the axes among them) near and away
      from the origin; its least value on spheres of radius 10, 100 and 1000 growing
      (radially unbounded); the convexity of the extended velocity set holds by construction
      (the unicycle is affine in the controls, which its symbolic input fields confirm, U is a
      box and L does not depend on u), so this part of the check cannot fail.
    * SC3: :func:`differentiability_defect` with steps ``1e-6`` and ``1e-8`` at ``r = 0`` for
      headings in ``[0.05, 3]`` and at ``theta = pi`` (heading wrapped) at states of S on the
      positive x axis: held when the defect shrinks with the step everywhere.
    * SC4: :func:`reach_time` from ``reach_states`` seeded states of the whole plane, against
      ``Tp``.
    * SC5a: the largest :func:`sc5a_margin` over :func:`sample_terminal_set` (``samples``
      states of S outside Sigma; ``r = 0`` left out, where W's gradient is not defined as
      printed) and over :func:`sample_target_set` (``samples // 4`` states of Sigma): SC5a
      asks for it on all of S.
    * SC5b: :func:`invariance_violation` from ``boundary`` states of the boundary of S; held
      when no violation exceeds ``1e-9`` m.

    Parameters
    ----------
    design : StabilizingDesign, default StabilizingDesign()
        The design to check (the default is the design as printed in the thesis).
    Tp : float, default 3.2
        Prediction horizon (s) that SC4 is checked against.
    samples : int, default 20000
        Number of states for SC5a outside Sigma (and a quarter as many in Sigma).
    boundary : int, default 2000
        Number of boundary states for SC5b.
    seed : int, default 1
        Seed of every sample.
    u_bound : float, default 1.0
        Bound on ``|v|`` and ``|w|`` for SC2 and SC4.
    terminal_set : object, optional
        A terminal set (``contains(q)``) to check for SC1 in place of the design's S.
    running_cost : callable, default thesislib.ocp.running_cost
        ``L(q)`` to check for SC2 (the thesis' L (6.8) by default).
    reach_states : int, default 500
        Number of seeded states for SC4.

    Returns
    -------
    ConditionCheck

    Raises
    ------
    ValueError
        For a design that is not a StabilizingDesign, a non-positive ``Tp`` or ``u_bound``,
        non-positive sample counts, or a ``terminal_set`` without ``contains``.
    """
    design = _design(design)
    Tp, u_bound = positive_number(Tp, "Tp"), positive_number(u_bound, "u_bound")
    samples, boundary = positive_integer(samples, "samples"), positive_integer(boundary, "boundary")
    reach_states = positive_integer(reach_states, "reach_states")
    S = design.terminal_set
    checked_set = S if terminal_set is None else terminal_set
    if not callable(getattr(checked_set, "contains", None)):
        raise ValueError("terminal_set must have a contains(q) method")
    if not callable(running_cost):
        raise ValueError("running_cost must be a callable L(q)")
    rng = np.random.default_rng(seed_value(seed, "seed"))
    limits = _limit_points(design, S, rng)
    # a limit point computed in floating point may miss a closed set by a rounding error
    # (1e-12 m); a set that is not closed misses its limits by the whole gap
    measure = getattr(checked_set, "violation", None)
    outside = sum((measure(q) > 1e-12) if callable(measure) else not checked_set.contains(q)
                  for q in limits)
    sc1 = bool(checked_set.contains((0.0, 0.0, 0.0))) and outside == 0
    sc2_failures = _sc2_failures(running_cost, u_bound, rng)
    # A kink keeps the defect at its size as the step shrinks; a C1 function's defect shrinks
    # with the step (like W'' h).
    def shrinks(states):
        coarse = [differentiability_defect(q, design, step=1e-6) for q in states]
        fine = [differentiability_defect(q, design, step=1e-8) for q in states]
        return all(f <= 0.1 * c + 1e-6 for f, c in zip(fine, coarse, strict=True)), max(fine)

    sc3_origin, sc3_defect = shrinks([(0.0, 0.0, h) for h in np.linspace(0.05, 3.0, 40)])
    # theta = pi on the positive x axis faces the origin: these states lie in S
    ridge = [(r, 0.0, math.pi) for r in (0.1, 0.5, 1.0, 2.0)]
    sc3_ridge, sc3_wrap_defect = shrinks(ridge)
    plane = np.column_stack([rng.uniform(-3, 3, reach_states), rng.uniform(-3, 3, reach_states),
                             rng.uniform(-math.pi, math.pi, reach_states)])
    times = [reach_time(q, design, w_max=u_bound) for q in plane]
    sc4_worst = float(max(times))
    sample = sample_terminal_set(samples, design, seed=seed)
    usable = sample[np.hypot(sample[:, 0], sample[:, 1]) > 0]
    outside_margin = float(max(sc5a_margin(q, design) for q in usable))
    inner = sample_target_set(max(1, samples // 4), design, seed=seed)
    target_margin_value = float(max(sc5a_margin(q, design) for q in inner))
    edge = boundary_states(boundary, design, seed=seed)
    violations = np.array([invariance_violation(q, design) for q in edge])
    return ConditionCheck(
        sc1=sc1, sc2=not sc2_failures, sc3=bool(sc3_origin and sc3_ridge),
        sc4=sc4_worst <= Tp, sc5a=max(outside_margin, target_margin_value) <= 0.0,
        sc5b=bool(violations.max() <= 1e-9), sc1_limits_outside=int(outside),
        sc2_failures=sc2_failures, sc3_defect=float(sc3_defect),
        sc3_wrap_defect=float(sc3_wrap_defect), sc3_origin=bool(sc3_origin),
        sc3_ridge=bool(sc3_ridge),
        sc4_worst_time=sc4_worst, sc5a_worst_margin=max(outside_margin, target_margin_value),
        sc5a_outside=outside_margin <= 0.0, sc5a_outside_margin=outside_margin,
        sc5a_target_margin=target_margin_value, sc5a_bound=sc5a_weight_bound(design),
        sc5b_worst=float(violations.max()), sc5b_fraction=float(np.mean(violations > 1e-9)))


# ---------------------------------------------------------------------------------------------
# The a-priori suboptimality index of the unconstrained MPC (Theorem 20)
# ---------------------------------------------------------------------------------------------


def suboptimality_index(C: float, sigma: float, N: int) -> float:
    """The suboptimality index ``alpha_N`` of an MPC without terminal ingredients, a priori.

    Under exponential controllability in terms of the stage cost - from every state ``x`` some
    control keeps ``l(x(n), u(n)) <= C sigma^n l*(x)``, ``l*(x) = min_u l(x, u)`` - Grüne's
    bound for a horizon of ``N`` sampling intervals is, with ``gamma_i = sum_{n < i} C
    sigma^n``,

    ``alpha_N = 1 - (gamma_N - 1) prod_{i=2}^N (gamma_i - 1) /
    (prod_{i=2}^N gamma_i - prod_{i=2}^N (gamma_i - 1))``

    (L. Grüne, SIAM J. Control Optim. 48 (2009) 1206-1228, Theorem 5.4): the closed loop
    then satisfies Theorem 20 (i) and (ii) of the thesis with this ``alpha`` whenever it is
    positive.  The thesis states the continuous-time version of [RA11], whose formula its text
    prints garbled; this is its sampled-data counterpart, for the sampling time of the loop.

    Parameters
    ----------
    C : float
        Overshoot constant, at least 1.
    sigma : float
        Decay rate per sampling interval, in ``(0, 1)``.
    N : int
        Horizon in sampling intervals, at least 2.

    Returns
    -------
    float
        ``alpha_N`` (negative where the bound certifies nothing).

    Raises
    ------
    ValueError
        If ``C < 1``, ``sigma`` is not in ``(0, 1)`` or ``N < 2``.

    Examples
    --------
    >>> round(suboptimality_index(1.0, 0.5, 2), 6)   # no overshoot: alpha_2 = 1 - sigma^2
    0.75
    """
    C = positive_number(C, "C")
    if C < 1:
        raise ValueError(f"C must be at least 1 (l(x, u) >= l*(x)); got {C}")
    sigma = positive_number(sigma, "sigma")
    if sigma >= 1:
        raise ValueError(f"sigma must be below 1; got {sigma}")
    N = positive_integer(N, "N")
    if N < 2:
        raise ValueError(f"N must be at least 2; got {N}")
    gamma = C * np.cumsum(sigma ** np.arange(N))          # gamma_1 ... gamma_N
    # prod (gamma_i - 1) / prod gamma_i, in logarithms (the products overflow for long N)
    ratio = float(np.exp(np.sum(np.log1p(-1.0 / gamma[1:]))))
    if ratio >= 1.0:
        return -math.inf
    return float(1.0 - (gamma[-1] - 1.0) * ratio / (1.0 - ratio))


def exponential_controllability(c, sigmas=None) -> tuple[np.ndarray, np.ndarray]:
    """Overshoot constants ``C(sigma) = max_n c_n / sigma^n`` that bound measured ratios.

    Parameters
    ----------
    c : array_like, shape (K,)
        Measured ratios ``c_n = sup_x l(x(n), u(n)) / l*(x)`` along some stabilising control,
        ``n = 0, ..., K - 1``.
    sigmas : array_like, optional
        Decay rates to try, in ``(0, 1)``; default 400 from 0.5 to 0.999.

    Returns
    -------
    sigmas, C : numpy.ndarray
        Each pair ``(C, sigma)`` bounds ``c_n <= C sigma^n`` for every measured ``n`` (and
        ``C >= 1``).

    Raises
    ------
    ValueError
        If ``c`` is not a non-empty 1-D array of non-negative ratios or ``sigmas`` do not lie
        in ``(0, 1)``.
    """
    c = real_array(c, "c")
    if c.ndim != 1 or c.size < 1 or np.any(c < 0):
        raise ValueError("c must be a non-empty 1-D array of non-negative ratios")
    sigmas = np.linspace(0.5, 0.999, 400) if sigmas is None else real_array(sigmas, "sigmas")
    if np.any((sigmas <= 0) | (sigmas >= 1)):
        raise ValueError("sigmas must lie in (0, 1)")
    n = np.arange(c.size)
    C = np.maximum(1.0, np.max(c[None, :] / sigmas[:, None] ** n[None, :], axis=1))
    return sigmas, C


def certified_index(c, N: int, sigmas=None) -> float:
    """The best a-priori ``alpha_N`` over the pairs of :func:`exponential_controllability`.

    Parameters
    ----------
    c : array_like, shape (K,)
        Measured ratios, see :func:`exponential_controllability`.
    N : int
        Horizon in sampling intervals.
    sigmas : array_like, optional

    Returns
    -------
    float
        ``max_sigma alpha_N(C(sigma), sigma)``; positive where the theory certifies the horizon.
    """
    sigmas, C = exponential_controllability(c, sigmas)
    return max(suboptimality_index(Ck, s, N) for Ck, s in zip(C, sigmas, strict=True))


def stage_cost_ratios(interval, law, states, steps: int, u_min, u_max) -> np.ndarray:
    """Measured controllability ratios ``c_n = max_x l(x(n), u(n)) / l*(x)`` along a law.

    The stage cost of a sampled-data loop is the running cost over one sampling interval with
    the control held, ``l(x, u)``; ``l*(x) = min_{u in U} l(x, u)``.  Running ``law`` from
    every state of ``states`` gives ratios that any pair ``(C, sigma)`` of
    :func:`exponential_controllability` must bound, the controllability assumption of
    Theorem 20 on those states.

    Parameters
    ----------
    interval : callable
        ``interval(x, u) -> (x_next, l)`` (e.g.
        :attr:`thesislib.mpc.SampledDataMPC.interval`).
    law : callable
        ``law(x) -> u``, a stabilising feedback (clipped to the bounds here).
    states : array_like, shape (K, n)
        The states the assumption must hold on (``l*(x) > 0``).
    steps : int
        Length of each run in sampling intervals.
    u_min, u_max : array_like, shape (m,)
        Control bounds.

    Returns
    -------
    numpy.ndarray, shape (steps,)

    Raises
    ------
    ValueError
        If ``interval`` or ``law`` is not callable, ``states`` or the bounds are not finite,
        ``steps`` is not a positive integer, or a state has ``l*(x) <= 1e-12``.
    """
    if not callable(interval) or not callable(law):
        raise ValueError("interval and law must be callable")
    states = np.atleast_2d(real_array(states, "states"))
    steps = positive_integer(steps, "steps")
    u_min = real_array(u_min, "u_min").ravel()
    u_max = real_array(u_max, "u_max").ravel()

    def stage(x, u) -> tuple[np.ndarray, float]:
        x_next, cost = interval(x, u)
        return np.asarray(x_next, dtype=float).ravel(), float(cost)

    ratios = np.zeros(steps)
    for x0 in states:
        best = minimize(lambda u, x0=x0: stage(x0, u)[1], np.clip(np.zeros(u_min.size), u_min,
                                                                  u_max),
                         bounds=list(zip(u_min, u_max, strict=True)), method="L-BFGS-B",
                         options={"ftol": 1e-14, "gtol": 1e-12})
        if not best.fun > 1e-12:
            raise ValueError("states must have l*(x) > 1e-12 (leave out the equilibrium)")
        x = x0.copy()
        for n in range(steps):
            u = np.clip(np.asarray(law(x), dtype=float).ravel(), u_min, u_max)
            x, cost = stage(x, u)
            ratios[n] = max(ratios[n], cost / best.fun)
    return ratios
