"""A reorganisation plan executed by unicycles (the thesis' future work, Section 9.2).

The plan of :func:`~thesislib.reorg.reorganize` is holonomic; :func:`execute` has unicycles
(2.17), :data:`thesislib.models.unicycle`, follow it with the tracking law of Kanayama et al.
on the error (2.39), :func:`thesislib.tracking.tracking_error`, moved by the library's one
closed form of the unicycle's flow :func:`thesislib.models.unicycle_flow` under controls held
on each step (so every sample is an exact state), and certifies the separation in continuous
time (:class:`Execution`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import positive_number, real_array
from ..geometry import wrap_angle
from ..models import unicycle_flow
from ..tracking import tracking_error
from .paths import Motion
from .problem import Reorganization

__all__ = [
    "EXECUTION_MODES",
    "Execution",
    "execute",
    "execute_many",
]


#: How a unicycle executes its planned motion, see :func:`execute`.
EXECUTION_MODES = ("track", "align_first")


@dataclass(frozen=True)
class Execution:
    """Unicycles executing a reorganisation plan, the result of :func:`execute`.

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Instants (s) of the simulation.
    q : numpy.ndarray, shape (K, N, 3)
        Poses ``(x, y, theta)`` of the N vehicles.
    reference : numpy.ndarray, shape (K, N, 2)
        The positions the plan prescribes at those instants (shifted by ``align_time``).
    u : numpy.ndarray, shape (K - 1, N, 2)
        The controls ``(v, w)`` applied on each step.
    mode : str
        One of ``EXECUTION_MODES``.
    align_time : float
        How long the vehicles turned on the spot before the plan's clock started (s); 0 in
        mode "track".
    min_separation : float
        Smallest distance between two vehicles over the samples (m), which are exact states
        of the continuous-time motion: an upper bound of its least distance.
    separation_certificate : float
        A lower bound of the distance between two vehicles at *every* instant of
        ``[0, t[-1]]`` of the continuous-time motion under the controls applied (m).  On a step
        each vehicle moves with its control held, along an arc, which stays within
        ``|v w| dt^2 / 8`` of the chord between its two exact states (the samples).  The bound
        is the least, over the steps and the pairs, of the exact closest approach of the two
        chords less both vehicles' deviations from them.  With ``min_separation`` it
        brackets the true least distance.
    max_deviation : float
        Largest distance from a vehicle to its planned position (m).
    arrival_error : float
        Largest distance from a vehicle to its target at the end (m).
    """

    t: np.ndarray
    q: np.ndarray
    reference: np.ndarray
    u: np.ndarray
    mode: str
    align_time: float
    min_separation: float
    separation_certificate: float
    max_deviation: float
    arrival_error: float

    def separation(self) -> np.ndarray:
        """Smallest distance between two vehicles at each instant.

        Returns
        -------
        numpy.ndarray, shape (K,)
            In metres; ``inf`` for a single vehicle.
        """
        return _pairwise_minimum(self.q[:, :, :2])

    def keeps(self, separation: float) -> bool | None:
        """Whether the vehicles stayed ``separation`` apart at every instant of the run (8.1).

        Parameters
        ----------
        separation : float
            The distance ``epsilon`` (m), positive.

        Returns
        -------
        bool or None
            True when ``separation_certificate`` proves it for continuous time, False when
            two vehicles are closer at a sample (an exact state), None when neither holds.

        Raises
        ------
        ValueError
            If ``separation`` is not a positive number.
        """
        separation = positive_number(separation, "separation")
        if self.separation_certificate >= separation:
            return True
        if self.min_separation < separation:
            return False
        return None


def _pairwise_minimum(points) -> np.ndarray:
    """Smallest pairwise distance at each instant of ``points`` (K, N, 2)."""
    n = points.shape[1]
    if n < 2:
        return np.full(points.shape[0], np.inf)
    i, j = np.triu_indices(n, 1)
    return np.linalg.norm(points[:, i] - points[:, j], axis=-1).min(axis=1)


def _continuous_certificate(q, u, dt: float) -> float:
    """A lower bound of the least pairwise distance of unicycles between their samples.

    ``q`` (K, N, 3) are the exact states at the samples (the closed-form flow) and ``u``
    (K - 1, N, 2) the controls held on each step.  On a step, vehicle ``i`` moves along an arc
    with ``|p''| = |v_i w_i|``, so it stays within ``|v_i w_i| dt^2 / 8`` of the chord between
    its states (the error of linear interpolation); the chords of two vehicles have a relative
    motion linear in time, whose closest approach to zero is exact.
    """
    n = q.shape[1]
    if n < 2 or len(u) == 0:
        return float(_pairwise_minimum(q[:, :, :2]).min())
    i, j = np.triu_indices(n, 1)
    r = q[:, i, :2] - q[:, j, :2]
    r0, d = r[:-1], r[1:] - r[:-1]
    dd = np.einsum("kpc,kpc->kp", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dd > 0, -np.einsum("kpc,kpc->kp", r0, d) / np.where(dd > 0, dd, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = np.linalg.norm(r0 + s[..., None] * d, axis=-1)
    bend = dt**2 / 8 * np.abs(u[..., 0] * u[..., 1])
    return float((closest - bend[:, i] - bend[:, j]).min())


def _reference(path: Motion, t: np.ndarray, eps: float = 1e-4):
    """Planned position, heading, speed and turn rate at times ``t`` (at rest before 0 and
    after arrival, with the heading of the nearest piece)."""
    p = path.position(np.maximum(t, 0.0))
    ahead = path.position(np.clip(t + eps, eps, path.duration))
    behind = path.position(np.clip(t - eps, 0.0, path.duration - eps))
    velocity = (ahead - behind) / (np.clip(t + eps, eps, path.duration)
                                   - np.clip(t - eps, 0.0, path.duration - eps))[:, None]
    heading = np.arctan2(velocity[:, 1], velocity[:, 0])
    moving = (t >= 0) & (t < path.duration)
    speed = np.where(moving, path.speed, 0.0)
    turn = np.zeros_like(t)
    for k, piece in enumerate(path.pieces):
        if piece.kind == "arc":
            start, end = path.breakpoints()[k : k + 2]
            on = moving & (t >= start) & (t < end)
            turn[on] = np.sign(piece.sweep) * path.speed / piece.radius
    return p, heading, speed, turn


def _execution_plan(plan, headings, v_max, w_max: float, plan_name: str, headings_name: str):
    """Check one plan and its headings for execution; return the headings and the speed
    limit (default 1.5 times the plan's fastest speed)."""
    if not isinstance(plan, Reorganization):
        raise ValueError(f"{plan_name} must be a Reorganization; got {type(plan).__name__}")
    if not plan.feasible:
        raise ValueError(f"{plan_name} is infeasible: there is nothing to execute")
    headings = real_array(headings, headings_name, shape=(len(plan.paths),))
    fastest = max(p.speed for p in plan.paths)
    v_max = 1.5 * fastest if v_max is None else positive_number(v_max, "v_max")
    for i, path in enumerate(plan.paths):
        if v_max < path.speed:
            raise ValueError(f"v_max={v_max} is below vehicle {i}'s planned speed {path.speed}"
                             + ("" if plan_name == "plan" else f" in {plan_name}"))
        for piece in path.pieces:
            if piece.kind == "arc" and path.speed / piece.radius > w_max + 1e-12:
                raise ValueError(f"vehicle {i}'s path has an arc of radius {piece.radius:.3g} m "
                                 f"that needs a turn rate above w_max={w_max}")
    return headings, v_max


def execute(plan: Reorganization, headings, mode: str = "track", dt: float = 0.01,
            v_max: float | None = None, w_max: float = 1.0, gains=(2.0, 4.0, 3.0),
            settle: float = 2.0) -> Execution:
    """Unicycles (2.17) executing a reorganisation plan with its timing.

    Each vehicle starts at its planned start with the given heading and follows its planned
    position ``p_i(t)`` (the holonomic plan of :func:`reorganize`, constant speed along
    lines and arcs) with the tracking law of Kanayama et al. on the error (2.39),
    ``v = v_d cos e3 + k1 e1``, ``w = w_d + k2 v_d e2 + k3 sin e3``, clipped to
    ``|v| <= v_max``, ``|w| <= w_max``.

    * ``mode="track"``: the plan's clock starts at once; a vehicle whose heading differs from
      its path's first direction lags and swerves while it turns, so the plan's separation
      guarantee does not carry over.
    * ``mode="align_first"``: every vehicle first turns on the spot to its path's direction
      (at ``w_max``), and the plan's clock starts when the slowest has turned, for all
      vehicles at once.  A common time shift keeps every pairwise distance of the plan; along
      straight lines an aligned unicycle reproduces the plan exactly (but for the step in
      which it arrives, less than ``speed dt``), and the vehicles stand apart at their starts
      while they turn.  Arcs need ``speed / radius <= w_max``.

    The control is held on each step of ``dt`` and the unicycle moved by its exact flow,
    :func:`thesislib.models.unicycle_flow` (under a constant ``(v, w)`` it moves along an
    arc), so the samples are states of the continuous-time system and
    ``Execution.separation_certificate`` bounds the distance between the samples too.
    :func:`execute_many` runs many plans at once.

    Parameters
    ----------
    plan : Reorganization
        A feasible plan.
    headings : array_like, shape (N,)
        Initial headings (rad) of the vehicles.
    mode : {"track", "align_first"}
    dt : float, default 0.01
        Step (s) of the simulation (the control held on each).
    v_max : float, optional
        Speed limit (m/s); default 1.5 times the fastest planned speed.
    w_max : float, default 1.0
        Turn-rate limit (rad/s).
    gains : (float, float, float), default (2, 4, 3)
        ``(k1, k2, k3)``, positive.
    settle : float, default 2.0
        Time simulated after the last planned arrival (s).

    Returns
    -------
    Execution

    Raises
    ------
    ValueError
        For an infeasible plan, headings of the wrong shape, an unknown mode, non-positive
        limits or gains, or an arc tighter than ``w_max`` allows.

    Examples
    --------
    >>> from thesislib.reorg import reorganize
    >>> plan = reorganize([[0.0, 0.0], [0.0, 3.0]], [[4.0, 0.0], [4.0, 3.0]], separation=1.0)
    >>> run = execute(plan, [0.0, 0.0], mode="align_first")
    >>> bool(run.max_deviation < 0.01 and run.min_separation > 2.9)
    True
    """
    headings, v_max = _execution_plan(plan, headings, v_max, _turn_limit(w_max), "plan",
                                      "headings")
    options = _execution_options(mode, dt, w_max, gains, settle)
    return _simulate([plan], headings[None, :], np.array([v_max]), *options)[0]


def execute_many(plans, headings, mode: str = "track", dt: float = 0.01,
                 v_max: float | None = None, w_max: float = 1.0, gains=(2.0, 4.0, 3.0),
                 settle: float = 2.0) -> list:
    """Many plans executed by unicycles at once, vectorised over the plans.

    Each plan runs as :func:`execute` runs it, with the same options; the plans with the same
    number of vehicles are simulated together, one array operation per step for all of
    them, so a study of many seeded instances costs about one simulation.

    Parameters
    ----------
    plans : sequence of Reorganization
        Feasible plans.
    headings : sequence of array_like
        ``headings[b]``, shape (N_b,): the initial headings (rad) for ``plans[b]``.
    mode : {"track", "align_first"}
    dt : float, default 0.01
        Step (s).
    v_max : float, optional
        Speed limit (m/s); default, for each plan, 1.5 times its fastest planned speed.
    w_max : float, default 1.0
        Turn-rate limit (rad/s).
    gains : (float, float, float), default (2, 4, 3)
        ``(k1, k2, k3)``, positive.
    settle : float, default 2.0
        Time simulated after each plan's last arrival (s).

    Returns
    -------
    list of Execution
        One per plan, in order; each equals ``execute(plans[b], headings[b], ...)``.

    Raises
    ------
    ValueError
        As :func:`execute`, naming the plan (``plans[b]``); and for ``plans`` and ``headings``
        of different lengths or an empty ``plans``.

    Examples
    --------
    >>> from thesislib.reorg import reorganize
    >>> plans = [reorganize([[0.0, 0.0], [0.0, 3.0]], [[4.0, y], [4.0, 3.0]]) for y in (0.0, 1.0)]
    >>> runs = execute_many(plans, [[0.0, 0.0], [0.5, 0.0]], mode="align_first")
    >>> [bool(run.keeps(1.0)) for run in runs]
    [True, True]
    """
    if isinstance(plans, Reorganization):
        raise ValueError("plans must be a sequence of Reorganization; for one plan use execute")
    try:
        plans = list(plans)
        headings = list(headings)
    except TypeError:
        raise ValueError("plans and headings must be sequences (one array of headings per "
                         "plan)") from None
    if not plans:
        raise ValueError("plans must hold at least one plan")
    if len(headings) != len(plans):
        raise ValueError(f"headings must give one array per plan ({len(plans)}); got "
                         f"{len(headings)}")
    w_limit = _turn_limit(w_max)
    checked = [_execution_plan(plan, h, v_max, w_limit, f"plans[{b}]", f"headings[{b}]")
               for b, (plan, h) in enumerate(zip(plans, headings, strict=True))]
    options = _execution_options(mode, dt, w_max, gains, settle)
    groups: dict = {}
    for b, plan in enumerate(plans):
        groups.setdefault(len(plan.paths), []).append(b)
    runs: list = [None] * len(plans)
    for members in groups.values():
        results = _simulate([plans[b] for b in members],
                            np.array([checked[b][0] for b in members]),
                            np.array([checked[b][1] for b in members]), *options)
        for b, run in zip(members, results, strict=True):
            runs[b] = run
    return runs


def _turn_limit(w_max) -> float:
    return positive_number(w_max, "w_max")


def _execution_options(mode, dt, w_max, gains, settle):
    """Check the options shared by :func:`execute` and :func:`execute_many`."""
    if mode not in EXECUTION_MODES:
        raise ValueError(f"mode must be one of {EXECUTION_MODES}; got {mode!r}")
    dt = positive_number(dt, "dt")
    w_max = positive_number(w_max, "w_max")
    gains = real_array(gains, "gains", shape=(3,))
    if np.any(gains <= 0):
        raise ValueError(f"gains must be positive; got {gains.tolist()}")
    settle = positive_number(settle, "settle")
    return mode, dt, w_max, gains, settle


def _simulate(plans, headings, v_max, mode, dt, w_max, gains, settle) -> list:
    """Plans with the same number of vehicles N executed together: ``headings`` (B, N),
    ``v_max`` (B,).  Each vehicle depends on its own reference only, so every plan's run is
    the one it would have alone (simulated up to its own horizon)."""
    B, n = headings.shape
    k1, k2, k3 = gains
    first = np.array([[_reference(path, np.zeros(1))[1][0] for path in plan.paths]
                      for plan in plans])
    turn = np.abs(wrap_angle(first - headings))
    # on the step grid, so that the shifted plan is sampled where the vehicles are
    align = (np.ceil(turn.max(axis=1) / w_max / dt - 1e-9) * dt if mode == "align_first"
             else np.zeros(B))
    horizon = align + np.array([max(p.duration for p in plan.paths) for plan in plans]) + settle
    steps = np.ceil(horizon / dt).astype(int)
    t = dt * np.arange(int(steps.max()) + 1)
    p_d = np.empty((len(t), B, n, 2))
    theta_d, v_d, w_d = (np.empty((len(t), B, n)) for _ in range(3))
    for b, plan in enumerate(plans):
        for i, path in enumerate(plan.paths):
            p_d[:, b, i], theta_d[:, b, i], v_d[:, b, i], w_d[:, b, i] = _reference(
                path, t - align[b])
    q = np.zeros((len(t), B, n, 3))
    q[0, :, :, :2] = [[path.start for path in plan.paths] for plan in plans]
    q[0, :, :, 2] = headings
    u = np.zeros((len(t) - 1, B, n, 2))
    limit = v_max[:, None]
    for k in range(len(t) - 1):
        state = q[k]
        theta = state[..., 2]
        reference = np.concatenate([p_d[k], theta_d[k][..., None]], axis=-1)
        e = tracking_error(state.reshape(-1, 3), reference.reshape(-1, 3)).reshape(state.shape)
        e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
        v = np.clip(v_d[k] * np.cos(e3) + k1 * e1, -limit, limit)
        w = np.clip(w_d[k] + k2 * v_d[k] * e2 + k3 * np.sin(e3), -w_max, w_max)
        turning = (t[k] < align - 1e-12)[:, None]    # turn on the spot, landing on the heading
        v = np.where(turning, 0.0, v)
        w = np.where(turning, np.clip(wrap_angle(first - theta) / dt, -w_max, w_max), w)
        u[k, ..., 0], u[k, ..., 1] = v, w
        q[k + 1] = unicycle_flow(state, v, w, dt)
    runs = []
    for b, plan in enumerate(plans):
        last = int(steps[b]) + 1
        q_b, u_b, reference = q[:last, b], u[: last - 1, b], p_d[:last, b]
        targets = np.array([path.end for path in plan.paths])
        runs.append(Execution(
            t=t[:last].copy(), q=q_b.copy(), reference=reference.copy(), u=u_b.copy(),
            mode=mode, align_time=float(align[b]),
            min_separation=float(_pairwise_minimum(q_b[:, :, :2]).min()),
            separation_certificate=_continuous_certificate(q_b, u_b, dt),
            max_deviation=float(np.linalg.norm(q_b[:, :, :2] - reference, axis=-1).max()),
            arrival_error=float(np.linalg.norm(q_b[-1, :, :2] - targets, axis=-1).max())))
    return runs

