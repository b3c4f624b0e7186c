"""The closed loop of the sampled-data MPC (4.2), for any optimiser and plant.

At each sampling instant ``t_i = i delta`` the loop measures the plant, asks an *optimiser*
(:class:`~thesislib.mpc.Optimizer`) for an open-loop plan over the prediction horizon, applies
the plan's first control on ``[t_i, t_i + delta)``, and simulates the plant with its own
integrator (independent of the optimiser's discretisation).  If a solve fails, the loop
applies what remains of the last successful plan, then the optimiser's fallback law, and
records that it did (:class:`PlanFollower`, the one place where a control reaches the plant).
:func:`run_mpc` returns an :class:`MPCResult`; :class:`Recorder` keeps the records of any loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._threads import single_threaded_call
from .._validate import (
    callable_or_none,
    check_law,
    law_output,
    nonnegative_integer,
    positive_integer,
    positive_number,
    real_array,
    short,
    steps_of,
)
from ..models import KinematicModel, cost_interval, first_entry
from .controller import Optimizer, Plan

__all__ = [
    "fine_step_speeds",
    "MPCResult",
    "PlanFollower",
    "control_bounds",
    "Recorder",
    "run_mpc",
]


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
        The obstacles of the run (:func:`~thesislib.unicycle_mpc.stabilize`), empty otherwise.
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
    exogenous : (K, k) array or None
        The plant's exogenous inputs on each sampling interval (:func:`run_mpc`'s
        ``exogenous``); None without them.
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
    exogenous: np.ndarray | None = field(default=None, repr=False)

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

        Raises
        ------
        ValueError
            If ``target`` has no ``contains(q)`` method.
        """
        return first_entry(self.t, self.q, target, stay)


def _check_optimizer(optimizer) -> None:
    missing = [name for name in ("delta", "model", "solve", "fallback_law", "running_cost")
               if not hasattr(optimizer, name)]
    if missing:
        raise ValueError(f"optimizer must follow the Optimizer protocol (delta, model, solve, "
                         f"fallback_law, running_cost); {short(optimizer)} lacks {missing}")
    if not isinstance(optimizer.model, KinematicModel):
        raise ValueError("optimizer.model must be a KinematicModel")
    # the plant integrates the running cost: a wrong signature is refused here, naming the
    # ops convention, not deep inside the interval's construction
    model = optimizer.model
    check_law(optimizer.running_cost, "optimizer.running_cost",
              "running_cost(q, u, ops)", (ca.SX.sym("q", model.n), ca.SX.sym("u", model.m), ca),
              1, scalar=True)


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

    Raises
    ------
    ValueError
        If no field is named or a name is not a non-empty string.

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

        Raises
        ------
        ValueError
            If ``name`` is not a field.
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

        Raises
        ------
        ValueError
            If ``name`` is not a field.
        """
        return tuple(self._column(name))

    def _column(self, name: str) -> list:
        if name not in self._columns:
            raise ValueError(f"unknown field {name!r}; the fields are {sorted(self._columns)}")
        return self._columns[name]

    def __len__(self) -> int:
        return len(next(iter(self._columns.values())))


def _of_the_controls(running_cost, m: int):
    """``running_cost`` of a plant whose inputs are the ``m`` controls and then exogenous ones:
    ``L`` sees the controls only."""
    def cost(q, u, ops):
        return running_cost(q, u[:m], ops)
    return cost


@single_threaded_call
def run_mpc(optimizer: Optimizer, q0, t_final: float, plant: KinematicModel | None = None,
            plant_substeps: int = 20, disturbance=None, progress=None, stop=None,
            measurement=None, actuation=None, delay: int = 0, exogenous=None) -> MPCResult:
    """Closed loop of the sampled-data MPC (4.2) with the optimiser ``optimizer``.

    The loop runs with one BLAS and OpenMP thread (its arrays hold a few numbers; more threads
    only compete for the cores with other work), and restores the caller's limits after.

    Parameters
    ----------
    optimizer : Optimizer
        Built once: :class:`~thesislib.mpc.SampledDataMPC`,
        :class:`~thesislib.unicycle_mpc.BangBangMPC`,
        :func:`~thesislib.unicycle_mpc.stabilizer`, or any object with the members of
        :class:`~thesislib.mpc.Optimizer`.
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
    exogenous : callable, optional
        ``exogenous(i, q, u) -> w``: inputs of the plant beyond the controls, held on the
        sampling interval ``i`` (e.g. seeded process noise, as the noisy unicycle of Section
        6.3.4 in :func:`thesislib.pathfollow.follow`); ``q`` is the plant's state at ``t_i``
        and ``u`` the applied control.  The plant then takes ``(u, w)``: its controls are the
        model's ``m`` followed by the ``k = plant.m - m`` entries of ``w``, and the running
        cost sees ``u`` only.  Recorded in ``MPCResult.exogenous``.

    Returns
    -------
    MPCResult

    Raises
    ------
    ValueError
        For bad arguments, an optimiser that lacks a member of the protocol, a plant whose
        states or controls differ in number from the optimiser's model (with ``exogenous``:
        a plant without further inputs), a plan or fallback law whose control is not ``m``
        finite numbers, or a disturbance, measurement, actuation or exogenous input that
        returns a non-finite value of the wrong shape.
    TypeError
        If ``optimizer.running_cost`` cannot be called as ``running_cost(q, u, ops)`` (the
        ``ops`` convention; the plant integrates it).

    Examples
    --------
    The double integrator parked by a bounded force, with a plant of its own (a mass 10 %
    heavier than the model's):

    >>> import numpy as np
    >>> from thesislib import models
    >>> from thesislib.mpc import SampledDataMPC, quadratic_cost
    >>> controller = SampledDataMPC(models.double_integrator, quadratic_cost(np.eye(2), np.eye(1)),
    ...                             delta=0.1, Tp=2.0, u_min=(-1.0,), u_max=(1.0,), jit=False)
    >>> heavier = models.KinematicModel("heavier", ("position", "velocity"), ("force",),
    ...                                 lambda q, u, ops: [q[1], u[0] / 1.1])
    >>> run = run_mpc(controller, [1.0, 0.0], 6.0, plant=heavier)
    >>> bool(np.all(np.abs(run.u) <= 1.0)), bool(np.linalg.norm(run.q[-1]) < 0.05)
    (True, True)
    """
    _check_optimizer(optimizer)
    delta = positive_number(optimizer.delta, "optimizer.delta")
    plant = plant or optimizer.model
    if not isinstance(plant, KinematicModel):
        raise ValueError(f"plant must be a KinematicModel; got {short(plant)}")
    if exogenous is None and (plant.n, plant.m) != (optimizer.model.n, optimizer.model.m):
        raise ValueError(f"plant has {plant.n} states and {plant.m} controls, but the "
                         f"optimizer's model {optimizer.model.n} and {optimizer.model.m}: the "
                         "plant must take the optimiser's controls and give it its states")
    if exogenous is not None and (plant.n != optimizer.model.n
                                  or plant.m <= optimizer.model.m):
        raise ValueError(f"exogenous: the plant must have the optimizer's model's "
                         f"{optimizer.model.n} states and more than its {optimizer.model.m} "
                         f"controls (the exogenous inputs after them); got {plant.n} states and "
                         f"{plant.m} controls")
    q = plant.wrap(real_array(q0, "q0", shape=(plant.n,)))
    steps = steps_of(t_final, delta, "t_final", "delta")
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    for name, value in (("disturbance", disturbance), ("progress", progress), ("stop", stop),
                        ("measurement", measurement), ("actuation", actuation),
                        ("exogenous", exogenous)):
        callable_or_none(value, name)
    delay = nonnegative_integer(delay, "delay")
    m = optimizer.model.m
    u_min, u_max = control_bounds(optimizer)
    # controls computed but not yet applied: (control, source, clipped)
    pending = [(np.clip(np.zeros(m), u_min, u_max), "delay", 0.0)] * delay
    follower = PlanFollower(optimizer.fallback_law, u_min, u_max)
    h = delta / plant_substeps
    # the plant over one sampling interval (independent of the optimiser's discretisation):
    # the states after each of its RK4 steps and the running cost of the interval
    running_cost = (optimizer.running_cost if exogenous is None
                    else _of_the_controls(optimizer.running_cost, m))
    plant_interval = cost_interval(plant, running_cost, delta, plant_substeps,
                                   every_substep=True, name="plant_interval")
    steps_record = Recorder("u", "commanded", "source", "clipped", "solve_time", "status",
                            "fallback", "iterations", "predicted_cost", "interval_cost", "path",
                            "exogenous")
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
        inputs, extra = u, None
        if exogenous is not None:
            extra = checked(lambda i, q, u=u: exogenous(i, q, u), i, q, "exogenous(i, q, u)",
                            plant.m - m)
            inputs = np.concatenate([u, extra])
        path, interval_cost = plant_interval(q, inputs)
        path = np.asarray(path).T
        steps_record.add(u=u, commanded=commanded, source=source, clipped=clipped,
                         solve_time=plan.solve_time, status=plan.status,
                         fallback=not plan.success, iterations=plan.iterations,
                         predicted_cost=plan.cost if plan.success else np.nan,
                         interval_cost=float(interval_cost), path=path, exogenous=extra)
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
        exogenous=None if exogenous is None else steps_record.array("exogenous", dtype=float
                                                                    ).reshape(done, plant.m - m),
    )


def fine_step_speeds(plant: KinematicModel, run: MPCResult, substeps: int) -> np.ndarray:
    """The plant's largest planar speed over each fine step of ``run``, under the inputs held
    on its sampling interval (the control and any exogenous inputs), at the step's two ends:
    the speed bound of :func:`thesislib.obstacles.sampled_clearance`.

    Parameters
    ----------
    plant : KinematicModel
        The plant the run simulated; its first two states are the position.
    run : MPCResult
        A closed loop with its fine trajectory.
    substeps : int
        Fine steps per sampling interval (the run's ``plant_substeps``).

    Returns
    -------
    numpy.ndarray, shape (K,)

    Raises
    ------
    ValueError
        If the run has no fine trajectory.
    """
    if run.fine_q is None:
        raise ValueError("run has no fine trajectory (fine_q)")
    # the inputs held on each interval: the control and, where the loop had them, the
    # exogenous inputs; each interval starts from the state the plant was in (wrapped)
    inputs = run.u if run.exogenous is None else np.column_stack([run.u, run.exogenous])
    held = np.repeat(inputs, substeps, axis=0).T
    before = run.fine_q[:-1].copy()
    before[::substeps] = run.q[:-1]
    start = np.asarray(plant.f(before.T, held), dtype=float)[:2]
    end = np.asarray(plant.f(run.fine_q[1:].T, held), dtype=float)[:2]
    return np.maximum(np.hypot(*start), np.hypot(*end))
