"""Kinematic vehicle models of the thesis, each written once.

A model's right-hand side is one Python function ``rhs(q, u, ops, **parameters)`` that uses
arithmetic and the functions of ``ops`` that NumPy, CasADi and SymPy share (the table in
:class:`KinematicModel`; the models of the thesis need only ``ops.cos``, ``ops.sin`` and
``ops.tan``).  Handing it the ``numpy``, ``casadi`` or ``sympy`` module gives the NumPy,
CasADi and SymPy forms of the same definition, so the simulator, the optimisers and the
symbolic analysis cannot drift apart.

Model conventions
-----------------
* A state trajectory is an array of shape ``(N + 1, n)``: one row per time instant.
* A control sequence is an array of shape ``(N, m)``: row ``k`` is held on ``[t_k, t_{k+1})``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType

import casadi as ca
import numpy as np
import sympy as sp

from ._validate import positive_integer, positive_number, real_array, steps_of
from .geometry import wrap_array

__all__ = [
    "KinematicModel",
    "unicycle",
    "car_like",
    "car_curvature",
    "wheel_speed_robot",
    "mismatched_unicycle",
    "double_integrator",
    "Trajectory",
    "FeedbackRun",
    "simulate",
    "unicycle_exact",
    "unicycle_flow",
    "simulate_feedback",
    "rk4_step",
    "first_entry",
    "cost_interval",
]

RightHandSide = Callable[..., list]


@dataclass(frozen=True)
class KinematicModel:
    """A control system ``q' = f(q, u)`` defined once for NumPy, CasADi and SymPy.

    Parameters
    ----------
    name : str
        Human-readable name.
    state_names, control_names : tuple of str
        Names of the components of ``q`` and ``u`` (also used as SymPy symbol names).
    rhs : callable
        ``rhs(q, u, ops, **parameters) -> list`` of the ``n`` components of ``f``; ``ops`` is
        the module ``numpy``, ``casadi`` or ``sympy``, and ``rhs`` may call the functions of
        ``ops`` that all three provide (see the table below).
    parameters : tuple of (str, float), default ()
        Fixed model parameters passed to ``rhs`` as keyword arguments.
    equation : str, default ""
        The thesis equation the model implements, e.g. ``"(2.17)"``.
    angles : tuple of int, default ()
        Indices of the states that are angles (headings), which :meth:`wrap` maps to
        ``(-pi, pi]``: a heading of ``theta + 2 pi`` is the same configuration, and a loop
        that measures it must not see a cost of ``(theta + 2 pi)^2``.

    Raises
    ------
    ValueError
        If a state or control name is repeated or empty (the names are the SymPy symbols), a
        state shares a name with a control, ``rhs`` is not callable or ``angles`` holds a
        boolean or a number that is not a state index.  An ``rhs`` that returns a number of
        components other than ``n`` is refused where it is first evaluated.

    Notes
    -----
    The functions of ``ops`` that a right-hand side (and a cost ``L(q, u, ops)``, a terminal
    cost or a constraint) may use, each under the same name in the three modules; the test
    ``tests/test_ops.py`` checks that each exists and agrees with ``math`` on all three:

    ==========================================  =====  ======  =====
    ``ops.``                                    NumPy  CasADi  SymPy
    ==========================================  =====  ======  =====
    ``sin``, ``cos``, ``tan``                   yes    yes     yes
    ``asin``, ``acos``, ``atan``, ``atan2``     yes    yes     yes
    ``sinh``, ``cosh``, ``tanh``                yes    yes     yes
    ``exp``, ``log``, ``sqrt``                  yes    yes     yes
    ``pi`` (a number)                           yes    yes     yes
    ``fmax``, ``fmin``, ``fabs``                yes    yes     no
    ==========================================  =====  ======  =====

    Arithmetic (``+ - * / **``) and the built-in ``abs`` work on all three.  ``asin``,
    ``acos``, ``atan`` and ``atan2`` are NumPy's names from NumPy 2.0 on (``arcsin`` and so
    on before).  ``fmax``, ``fmin`` and ``fabs`` have no SymPy namesake (SymPy spells them
    ``Max``, ``Min``, ``Abs``): the library evaluates costs, terminal costs and constraints
    with NumPy and CasADi only, so they may use them, but a model's ``rhs``, which
    :meth:`f_sympy` evaluates with SymPy, may not.  A right-hand side must not branch on a
    state or a control (a CasADi or SymPy symbol has no truth value): write ``fmax``/``fmin``
    in a cost, a smooth expression in a model.

    Examples
    --------
    A kinematic bicycle, its wheelbase a parameter, written once for the three back-ends:

    >>> def bicycle(q, u, ops, wheelbase):
    ...     x, y, theta = q
    ...     v, steering = u
    ...     return [v * ops.cos(theta), v * ops.sin(theta), v * ops.tan(steering) / wheelbase]
    >>> model = KinematicModel("bicycle", ("x", "y", "theta"), ("v", "steering"), bicycle,
    ...                        parameters=(("wheelbase", 2.0),), angles=(2,))
    >>> model.f([0.0, 0.0, 0.0], [1.0, math.pi / 4]).round(12).tolist()
    [1.0, 0.0, 0.5]
    >>> list(model.f_sympy())
    [v*cos(theta), v*sin(theta), v*tan(steering)/2]
    >>> model.casadi_function()([0.0, 0.0, 0.0], [1.0, math.pi / 4])
    DM([1, 0, 0.5])
    >>> model.wrap([0.0, 0.0, 3 * math.pi / 2]).round(6).tolist()
    [0.0, 0.0, -1.570796]
    """

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    rhs: RightHandSide = field(repr=False)
    parameters: tuple[tuple[str, float], ...] = ()
    equation: str = ""
    angles: tuple[int, ...] = ()

    def __post_init__(self):
        for name in ("state_names", "control_names"):
            names = getattr(self, name)
            if (isinstance(names, str) or not isinstance(names, Sequence)
                    or not all(isinstance(s, str) and s for s in names)):
                raise ValueError(f"{name} must be a tuple of non-empty strings; got {names!r}")
            if len(set(names)) != len(names):
                raise ValueError(f"{name} must not repeat a name (they are the SymPy symbols); "
                                 f"got {tuple(names)!r}")
        if len(set(self.state_names) & set(self.control_names)):
            raise ValueError(f"state_names and control_names must differ; both hold "
                             f"{sorted(set(self.state_names) & set(self.control_names))}")
        if not callable(self.rhs):
            raise ValueError(f"rhs must be callable: rhs(q, u, ops, **parameters); got "
                             f"{self.rhs!r}")
        if any(not (isinstance(i, int | np.integer) and not isinstance(i, bool | np.bool_)
                    and 0 <= i < len(self.state_names)) for i in self.angles):
            raise ValueError(f"angles must be indices of states (integers in "
                             f"range({len(self.state_names)}), not booleans); got {self.angles!r}")

    def wrap(self, q) -> np.ndarray:
        """A copy of the state with its angles wrapped to ``(-pi, pi]``.

        Parameters
        ----------
        q : array_like, shape (n,) or (K, n)
            States.

        Returns
        -------
        numpy.ndarray
            The states, of the shape of ``q``, with the entries in ``angles`` wrapped.
        """
        q = np.array(q, dtype=float)
        for i in self.angles:
            q[..., i] = wrap_array(q[..., i])
        return q

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def m(self) -> int:
        """Number of controls."""
        return len(self.control_names)

    def _evaluate(self, q: Sequence, u: Sequence, ops: ModuleType) -> list:
        parameters = dict(self.parameters)
        if ops is sp:  # exact parameters keep SymPy results free of floats
            parameters = {key: sp.nsimplify(value) for key, value in parameters.items()}
        components = self.rhs(q, u, ops, **parameters)
        try:
            count = len(components)
        except TypeError:
            raise ValueError(f"rhs of model {self.name!r} must return a list of its {self.n} "
                             f"components; got {type(components).__name__}") from None
        if count != self.n:
            raise ValueError(f"rhs of model {self.name!r} returned {count} components; the "
                             f"model has {self.n} states {tuple(self.state_names)}")
        return components

    # -- NumPy ---------------------------------------------------------------------------
    def f(self, q, u) -> np.ndarray:
        """Evaluate ``f(q, u)`` with NumPy.

        Parameters
        ----------
        q : array_like, shape (n,) or (n, K)
            State(s); a second axis evaluates ``K`` states at once.
        u : array_like, shape (m,) or (m, K)
            Control(s), broadcast against ``q``.

        Returns
        -------
        numpy.ndarray, shape (n,) or (n, K)

        Raises
        ------
        ValueError
            If ``q`` is not of shape (n,) or (n, K) of finite numbers or ``u`` not of shape (m,) or
            (m, K), or ``rhs`` returns a number of components other than ``n``.
        """
        q = _as_finite(q, "q", self.n)
        u = _as_finite(u, "u", self.m)
        values = np.broadcast_arrays(*self._evaluate(list(q), list(u), np))
        return np.stack(values, axis=0).astype(float)

    # -- CasADi --------------------------------------------------------------------------
    def f_casadi(self, q, u):
        """``f(q, u)`` as a CasADi column.

        Parameters
        ----------
        q : casadi.MX or casadi.SX or casadi.DM, n entries
        u : casadi.MX or casadi.SX or casadi.DM, m entries

        Returns
        -------
        casadi.MX or casadi.SX or casadi.DM, shape (n, 1)

        Raises
        ------
        ValueError
            If ``rhs`` returns a number of components other than ``n``.
        """
        q_parts = [q[i] for i in range(self.n)]
        u_parts = [u[j] for j in range(self.m)]
        return ca.vertcat(*self._evaluate(q_parts, u_parts, ca))

    def casadi_function(self) -> ca.Function:
        """A CasADi ``Function`` ``f(q, u) -> q_dot``, built once per model and cached.

        Returns
        -------
        casadi.Function
        """
        return _casadi_function(self)

    # -- SymPy ---------------------------------------------------------------------------
    def symbols(self) -> tuple[sp.Matrix, sp.Matrix]:
        """Real SymPy symbols for the state and the control, named after ``state_names`` and
        ``control_names``.

        Returns
        -------
        q : sympy.Matrix, shape (n, 1)
        u : sympy.Matrix, shape (m, 1)
        """
        q = sp.Matrix([sp.Symbol(name, real=True) for name in self.state_names])
        u = sp.Matrix([sp.Symbol(name, real=True) for name in self.control_names])
        return q, u

    def f_sympy(self, q: sp.Matrix | None = None, u: sp.Matrix | None = None) -> sp.Matrix:
        """``f(q, u)`` as a SymPy column matrix.

        Parameters
        ----------
        q : sympy.Matrix, optional
            State symbols or expressions; default those of :meth:`symbols`.
        u : sympy.Matrix, optional
            Control symbols or expressions; default those of :meth:`symbols`.

        Returns
        -------
        sympy.Matrix, shape (n, 1)

        Raises
        ------
        ValueError
            If ``rhs`` returns a number of components other than ``n``.
        """
        q_default, u_default = self.symbols()
        q = q_default if q is None else sp.Matrix(q)
        u = u_default if u is None else sp.Matrix(u)
        return sp.Matrix(self._evaluate(list(q), list(u), sp))

    def input_fields(self, q: sp.Matrix | None = None) -> list[sp.Matrix]:
        """Control vector fields ``g_j(q) = df/du_j`` of a driftless control-affine model (2.11).

        Parameters
        ----------
        q : sympy.Matrix, optional
            State symbols; default those of :meth:`symbols`.

        Returns
        -------
        list of sympy.Matrix
            One ``(n, 1)`` field per control.

        Raises
        ------
        ValueError
            If the model has a drift (``f(q, 0) != 0``) or is not affine in the controls.
        """
        q_sym, u_sym = self.symbols()
        q = q_sym if q is None else sp.Matrix(q)
        f = self.f_sympy(q, u_sym)
        drift = sp.simplify(f.subs({uj: 0 for uj in u_sym}))
        if drift != sp.zeros(self.n, 1):
            raise ValueError(f"model {self.name!r} has a drift term {list(drift)}: not driftless")
        fields = [sp.simplify(f.diff(uj)) for uj in u_sym]
        for g in fields:
            if any(sp.simplify(g.diff(uj)) != sp.zeros(self.n, 1) for uj in u_sym):
                raise ValueError(f"model {self.name!r} is not affine in its controls")
        return fields


@functools.cache
def _casadi_function(model: KinematicModel) -> ca.Function:
    q = ca.SX.sym("q", model.n)
    u = ca.SX.sym("u", model.m)
    return ca.Function("f", [q, u], [model.f_casadi(q, u)], ["q", "u"], ["q_dot"])


# The most RK4 steps a simulation takes (minutes of Python here): a longer run is
# refused rather than left to look like a hang.
_MAX_STEPS = 10_000_000


def _bounded_steps(steps: int, what: str) -> None:
    if steps > _MAX_STEPS:
        raise ValueError(f"{what} = {steps:.3g} steps is more than the {_MAX_STEPS:.0e} a "
                         "simulation takes: use a larger step or a shorter run")


def _as_finite(value, name: str, rows: int) -> np.ndarray:
    array = real_array(value, name, finite=False)
    if array.ndim not in (1, 2) or array.shape[0] != rows:
        raise ValueError(f"{name} must have shape ({rows},) or ({rows}, K); got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; got {array}")
    return array


# ---------------------------------------------------------------------------------------------
# The models
# ---------------------------------------------------------------------------------------------


def _unicycle_rhs(q, u, ops):
    _, _, theta = q
    v, w = u
    return [v * ops.cos(theta), v * ops.sin(theta), w]


def _car_like_rhs(q, u, ops, wheelbase):
    _, _, theta, phi = q
    v, w = u
    return [v * ops.cos(theta), v * ops.sin(theta), v * ops.tan(phi) / wheelbase, w]


def _car_curvature_rhs(q, u, ops):
    _, _, theta = q
    v, c = u
    return [v * ops.cos(theta), v * ops.sin(theta), v * c]


def _double_integrator_rhs(q, u, ops):
    return [q[1], u[0]]


def _wheel_speed_rhs(q, u, ops, speed_gain, turn_gain):
    _, _, theta = q
    u1, u2 = u
    return [
        speed_gain * (u1 + u2) * ops.cos(theta),
        speed_gain * (u1 + u2) * ops.sin(theta),
        turn_gain * (u1 - u2),
    ]


#: Unicycle / differential drive in speed inputs (2.17): q = (x, y, theta), u = (v, w).
unicycle = KinematicModel(
    name="unicycle",
    state_names=("x", "y", "theta"),
    control_names=("v", "w"),
    rhs=_unicycle_rhs,
    equation="(2.17)",
    angles=(2,),
)

#: Car with curvature input (2.19): q = (x, y, theta), u = (v, c), turning radius ``1 / |c|``.
car_curvature = KinematicModel(
    name="car with curvature input",
    state_names=("x", "y", "theta"),
    control_names=("v", "c"),
    rhs=_car_curvature_rhs,
    equation="(2.19)",
    angles=(2,),
)


#: The simple car of Example 4 (Section 3.2): a unit point mass pushed by the force u,
#: q = (position, velocity).
double_integrator = KinematicModel(
    name="double integrator",
    state_names=("position", "velocity"),
    control_names=("force",),
    rhs=_double_integrator_rhs,
    equation="Example 4",
)


def car_like(wheelbase: float = 1.0) -> KinematicModel:
    """Car-like robot (2.21): q = (x, y, theta, phi), u = (v, w) driving and steering speeds.

    ``theta' = v tan(phi) / L``; the thesis takes ``L = 1``.  The model is singular at
    ``phi = +-pi/2``.

    Parameters
    ----------
    wheelbase : float, default 1.0
        Distance ``L`` (m) between the rear and the front axle; must be positive.

    Returns
    -------
    KinematicModel
        The model, with the heading ``theta`` marked as an angle.

    Raises
    ------
    ValueError
        If ``wheelbase`` is not a positive finite number.
    """
    wheelbase = positive_number(wheelbase, "wheelbase")
    return KinematicModel(
        name="car-like robot",
        state_names=("x", "y", "theta", "phi"),
        control_names=("v", "w"),
        rhs=_car_like_rhs,
        parameters=(("wheelbase", float(wheelbase)),),
        equation="(2.21)",
        angles=(2,),
    )


def wheel_speed_robot(speed_gain: float = 1.0, turn_gain: float = 1.0) -> KinematicModel:
    """Differential drive in wheel speeds, (7.6)-(7.8): u = (u1, u2) right and left wheel.

    ``x' = a (u1 + u2) cos(theta)``, ``y' = a (u1 + u2) sin(theta)``, ``theta' = b (u1 - u2)``.
    The defaults ``a = b = 1`` are (7.6)-(7.8); Section 2.2.1 has ``a = 1/2`` and ``b = 1/L``.

    Parameters
    ----------
    speed_gain : float, default 1.0
        The factor ``a`` from the wheel speeds to the forward speed.
    turn_gain : float, default 1.0
        The factor ``b`` from the wheel-speed difference to the turn rate.

    Returns
    -------
    KinematicModel
        The model, with the heading ``theta`` marked as an angle.

    Raises
    ------
    ValueError
        If a gain is not a positive finite number.
    """
    speed_gain = positive_number(speed_gain, "speed_gain")
    turn_gain = positive_number(turn_gain, "turn_gain")
    return KinematicModel(
        name="wheel-speed robot",
        state_names=("x", "y", "theta"),
        control_names=("u1", "u2"),
        rhs=_wheel_speed_rhs,
        parameters=(("speed_gain", float(speed_gain)), ("turn_gain", float(turn_gain))),
        equation="(7.6)-(7.8)",
        angles=(2,),
    )


def _mismatched_rhs(q, u, ops, radius_ratio, axle_ratio):
    _, _, theta = q
    v, w = u
    return [radius_ratio * v * ops.cos(theta), radius_ratio * v * ops.sin(theta),
            radius_ratio / axle_ratio * w]


def mismatched_unicycle(radius_ratio: float = 1.0, axle_ratio: float = 1.0) -> KinematicModel:
    """The unicycle (2.17) as a differential drive whose wheels and axle differ from the model.

    A controller that commands ``(v, w)`` turns them into wheel speeds with the nominal wheel
    radius ``r`` and axle length ``L`` (2.11): ``omega_R,L = (v +- w L / 2) / r``.  On wheels
    of radius ``r' = radius_ratio r`` and an axle ``L' = axle_ratio L`` the robot moves with
    ``v' = radius_ratio v`` and ``w' = radius_ratio / axle_ratio w``.

    Parameters
    ----------
    radius_ratio : float, default 1.0
        ``r' / r``, positive.
    axle_ratio : float, default 1.0
        ``L' / L``, positive.

    Returns
    -------
    KinematicModel
        Controls ``(v, w)`` as for the unicycle; the heading is an angle.

    Raises
    ------
    ValueError
        If a ratio is not a positive finite number.

    Examples
    --------
    >>> plant = mismatched_unicycle(radius_ratio=1.1)
    >>> [round(float(c), 6) for c in plant.f([0.0, 0.0, 0.0], [1.0, 1.0])]
    [1.1, 0.0, 1.1]
    """
    radius_ratio = positive_number(radius_ratio, "radius_ratio")
    axle_ratio = positive_number(axle_ratio, "axle_ratio")
    return KinematicModel(
        name="unicycle with wheel and axle errors",
        state_names=("x", "y", "theta"),
        control_names=("v", "w"),
        rhs=_mismatched_rhs,
        parameters=(("radius_ratio", float(radius_ratio)), ("axle_ratio", float(axle_ratio))),
        equation="(2.11), (2.17)",
        angles=(2,),
    )


# ---------------------------------------------------------------------------------------------
# Simulation
# ---------------------------------------------------------------------------------------------


def rk4_step(rhs, x, h):
    """One classical Runge-Kutta step of ``x' = rhs(x)`` with step ``h``.

    Plain arithmetic, so ``x`` may be a NumPy array or a CasADi expression; every integrator
    of the library (simulation, transcription, prediction, plant) is this step.

    Parameters
    ----------
    rhs : callable
        ``rhs(x)`` returns the time derivative at ``x`` (same type and shape as ``x``).
    x : numpy.ndarray or casadi.MX or casadi.SX
        The state at the start of the step.
    h : float or casadi expression
        The step length (s).

    Returns
    -------
    same type as ``x``
        The state after the step.
    """
    k1 = rhs(x)
    k2 = rhs(x + h / 2 * k1)
    k3 = rhs(x + h / 2 * k2)
    k4 = rhs(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def cost_interval(model: KinematicModel, running_cost, h, substeps: int = 1, *,
                  every_substep: bool = False, name: str = "interval") -> ca.Function:
    """One sampling interval of ``[q; z]' = [f(q, u); L(q, u)]`` with the control held, by
    ``substeps`` steps of :func:`rk4_step`: the one integrator of a state and its running cost.

    Every part of the library that predicts or simulates a cost (the MPC's transcription, its
    plant, the direct methods, the continuous cost of a control sequence) integrates with this
    function, so the same arithmetic gives the same numbers.

    Parameters
    ----------
    model : KinematicModel
        The vehicle: ``f`` is ``model.f_casadi``.
    running_cost : callable or None
        ``running_cost(q, u, ops)``, the integrand ``L``; None integrates ``0``.
    h : float
        The interval's length (s), split into ``substeps`` equal steps.
    substeps : int, default 1
        RK4 steps per interval.
    every_substep : bool, default False
        Return the states after every step (an ``n x substeps`` matrix) instead of the last.
    name : str, default "interval"
        The CasADi function's name.

    Returns
    -------
    casadi.Function
        ``(q, u) -> (q_next, integral of L)``, in SX; with ``every_substep`` the first output
        holds the state after each step.

    Raises
    ------
    ValueError
        If ``h`` is not a positive number, ``substeps`` not a positive integer, or
        ``running_cost`` neither callable nor None.

    Examples
    --------
    >>> step = cost_interval(unicycle, lambda q, u, ops: q[0] ** 2, 0.1, substeps=4)
    >>> q_next, cost = step([1.0, 0.0, 0.0], [1.0, 0.0])
    >>> round(float(q_next[0]), 12), round(float(cost), 6)
    (1.1, 0.110333)
    """
    if not isinstance(model, KinematicModel):
        raise ValueError(f"model must be a KinematicModel; got {model!r}")
    h = positive_number(h, "h")
    substeps = positive_integer(substeps, "substeps")
    if running_cost is not None and not callable(running_cost):
        raise ValueError(f"running_cost must be callable as running_cost(q, u, ops) or None; "
                         f"got {running_cost!r}")
    n, m = model.n, model.m
    q = ca.SX.sym("q", n)
    u = ca.SX.sym("u", m)

    def rhs(state):
        integrand = 0 if running_cost is None else running_cost(state[:n], u, ca)
        return ca.vertcat(model.f_casadi(state[:n], u), integrand)

    state = ca.vertcat(q, 0)
    states = []
    step = h / substeps
    for _ in range(substeps):
        state = rk4_step(rhs, state, step)
        states.append(state[:n])
    first = ca.horzcat(*states) if every_substep else state[:n]
    return ca.Function(name, [q, u], [first, state[n]])


def first_entry(t, q, target, stay: bool = True) -> float:
    """First sample time from which the state is in ``target`` (and stays until the end, if
    ``stay``): the one "entry" rule of the library's runs.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times (s).
    q : array_like, shape (K, n)
        States at those times.
    target : object
        Anything with a ``contains(q) -> bool`` method (a
        :class:`~thesislib.feedback.TargetSet`, a terminal set).
    stay : bool, default True
        Require the state to stay in ``target`` until the last sample.

    Returns
    -------
    float
        The time (s); ``inf`` if there is none.

    Raises
    ------
    ValueError
        If ``target`` has no ``contains`` method.

    Examples
    --------
    >>> class Positive:
    ...     def contains(self, q):
    ...         return q[0] > 0
    >>> first_entry([0.0, 1.0, 2.0, 3.0], [[-1.0], [1.0], [-1.0], [1.0]], Positive())
    3.0
    >>> first_entry([0.0, 1.0, 2.0, 3.0], [[-1.0], [1.0], [-1.0], [1.0]], Positive(), stay=False)
    1.0
    """
    if not callable(getattr(target, "contains", None)):
        raise ValueError(f"target must have a contains(q) method; got {target!r}")
    inside = np.array([bool(target.contains(state)) for state in np.asarray(q)], dtype=bool)
    if stay:
        outside = np.flatnonzero(~inside)
        if outside.size == 0:
            return float(t[0])
        k = int(outside[-1]) + 1
        return float(t[k]) if k < len(t) else math.inf
    hits = np.flatnonzero(inside)
    return float(t[hits[0]]) if hits.size else math.inf


@dataclass(frozen=True)
class Trajectory:
    """A simulated trajectory, the result of :func:`simulate`.

    Attributes
    ----------
    t : numpy.ndarray, shape (N + 1,)
        Sample times (s).
    q : numpy.ndarray, shape (N + 1, n)
        States at the sample times.
    """

    t: np.ndarray
    q: np.ndarray

    @property
    def final(self) -> np.ndarray:
        """The last state."""
        return self.q[-1]

    def first_entry(self, target) -> float:
        """First time at which the state lies in ``target`` and stays there until the end.

        Parameters
        ----------
        target : object
            Anything with a ``contains(q) -> bool`` method (a :class:`~thesislib.feedback.TargetSet`,
            a terminal set).

        Returns
        -------
        float
            The time (s); ``inf`` if the trajectory does not end inside ``target``.

        Raises
        ------
        ValueError
            If ``target`` has no ``contains`` method.
        """
        return first_entry(self.t, self.q, target)


@dataclass(frozen=True)
class FeedbackRun(Trajectory):
    """A closed loop of :func:`simulate_feedback`: a :class:`Trajectory` with its controls.

    Attributes
    ----------
    t : numpy.ndarray, shape (N + 1,)
        Sample times (s).
    q : numpy.ndarray, shape (N + 1, n)
        States at the sample times.
    u : numpy.ndarray, shape (N, m)
        The control applied on each step ``[t[k], t[k + 1])``.
    """

    u: np.ndarray = field(kw_only=True)


def simulate(model: KinematicModel, q0, controls, dt: float, substeps: int = 10) -> Trajectory:
    """Simulate ``model`` under piecewise-constant controls with fixed-step RK4.

    Parameters
    ----------
    model : KinematicModel
    q0 : array_like, shape (n,)
        Initial state.
    controls : array_like, shape (N, m)
        Control ``k`` is held on ``[k dt, (k + 1) dt)``.
    dt : float
        Length of each control interval (s).
    substeps : int, default 10
        RK4 steps per control interval.

    Returns
    -------
    Trajectory
        ``t`` of shape ``(N + 1,)`` and ``q`` of shape ``(N + 1, n)``.

    Raises
    ------
    ValueError
        If ``model`` is not a :class:`KinematicModel`, ``q0`` not ``n`` finite numbers,
        ``controls`` not of shape (N, m) with finite entries, ``dt`` not a positive number or
        ``substeps`` not a positive integer, or the run would take more than ``1e7`` RK4 steps
        (``len(controls) * substeps``).

    Examples
    --------
    Two seconds of the unicycle at ``v = 1``, ``w = 0.5`` match the closed form:

    >>> import numpy as np
    >>> run = simulate(unicycle, [0.0, 0.0, 0.0], np.tile([1.0, 0.5], (20, 1)), dt=0.1)
    >>> bool(np.allclose(run.final, unicycle_exact([0.0, 0.0, 0.0], 1.0, 0.5, [2.0])[0]))
    True
    """
    if not isinstance(model, KinematicModel):
        raise ValueError(f"model must be a KinematicModel; got {model!r}")
    q0 = _as_finite(q0, "q0", model.n)
    if q0.ndim != 1:
        raise ValueError(f"q0 must have shape ({model.n},); got {q0.shape}")
    controls = real_array(controls, "controls", shape=(None, model.m))
    dt = positive_number(dt, "dt")
    substeps = positive_integer(substeps, "substeps")
    _bounded_steps(controls.shape[0] * substeps, "len(controls) * substeps")
    h = dt / substeps
    q = np.empty((controls.shape[0] + 1, model.n))
    q[0] = q0
    state = q0.copy()
    for k, u in enumerate(controls):
        for _ in range(substeps):
            state = rk4_step(lambda x, u=u: model.f(x, u), state, h)
        q[k + 1] = state
    return Trajectory(dt * np.arange(controls.shape[0] + 1), q)


def unicycle_exact(q0, v: float, w: float, t) -> np.ndarray:
    """Closed-form solution of the unicycle (2.17) for constant ``v`` and ``w``.

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial pose ``(x, y, theta)``.
    v : float
        Forward speed (m/s).
    w : float
        Turn rate (rad/s).
    t : array_like, shape (K,)
        Times (s) at which to evaluate the solution.

    Returns
    -------
    numpy.ndarray, shape (K, 3)
        The poses at the times ``t``: a circular arc of radius ``v / w``, or a straight
        segment when ``w = 0``.  The heading is not wrapped.

    Raises
    ------
    ValueError
        If ``q0``, ``v``, ``w`` or ``t`` holds NaN, infinity or a non-number, or ``t`` is not
        one-dimensional.
    """
    q0 = np.asarray(_as_finite(q0, "q0", 3), dtype=float)
    v, w = real_array([v, w], "v and w", shape=(2,))
    t = np.atleast_1d(real_array(t, "t"))
    if t.ndim != 1:
        raise ValueError(f"t must have shape (K,); got {t.shape}")
    return unicycle_flow(np.broadcast_to(q0, (len(t), 3)), v, w, t)


def unicycle_flow(q, v, w, dt) -> np.ndarray:
    """The exact flow of the unicycle (2.17) over ``dt`` with ``(v, w)`` held, for many poses
    at once: the one closed form of the library.

    The pose moves along an arc whose chord has length ``v dt sin(w dt / 2) / (w dt / 2)``
    along the heading ``theta + w dt / 2`` (``numpy.sinc``: no cancellation for a small turn,
    and a straight segment at ``w = 0``).  No argument checks: the callers (a closed loop's
    step, :func:`unicycle_exact`) check once.

    Parameters
    ----------
    q : numpy.ndarray, shape (..., 3)
        Poses ``(x, y, theta)``.
    v, w : float or numpy.ndarray broadcasting against ``q[..., 0]``
        Forward speed (m/s) and turn rate (rad/s), held.
    dt : float or numpy.ndarray broadcasting against ``q[..., 0]``
        Durations (s).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The poses after ``dt``; the heading is not wrapped.

    Examples
    --------
    >>> unicycle_flow(np.zeros(3), 1.0, np.pi / 2, 1.0).round(12).tolist()
    [0.636619772368, 0.636619772368, 1.570796326795]
    """
    q = np.asarray(q, dtype=float)
    phi = w * dt
    chord = v * dt * np.sinc(phi / (2 * np.pi))
    middle = q[..., 2] + phi / 2
    out = np.empty(np.broadcast_shapes(q.shape, np.shape(middle) + (3,)))
    out[..., 0] = q[..., 0] + chord * np.cos(middle)
    out[..., 1] = q[..., 1] + chord * np.sin(middle)
    out[..., 2] = q[..., 2] + phi
    return out


def simulate_feedback(model: KinematicModel, q0, feedback, t_final: float, dt: float,
                      delta: float | None = None):
    """Simulate ``q' = f(q, k(t, q))`` with fixed-step RK4.

    Parameters
    ----------
    model : KinematicModel
    q0 : array_like, shape (n,)
    feedback : callable
        ``feedback(t, q) -> u`` with ``u`` of shape (m,).
    t_final, dt : float
        Horizon and RK4 step (s); ``t_final`` must be a multiple of ``dt``.
    delta : float, optional
        Inter-sample time of a sampled feedback, a multiple of ``dt``.  With ``delta`` the
        control is held between sampling instants, the CLSS trajectory (2.31); without it the
        feedback is evaluated at every RK4 stage (a classical solution for a smooth feedback).

    Returns
    -------
    FeedbackRun
        ``t`` (N + 1,), ``q`` (N + 1, n) and ``u`` (N, m), the control applied on each step
        (at its start, for a continuous feedback).

    Raises
    ------
    ValueError
        If ``model`` is not a :class:`KinematicModel`, ``q0`` not ``n`` finite numbers,
        ``feedback`` not callable (or, when called, it returns other than ``m`` finite values),
        ``t_final`` or ``delta`` is not a positive multiple of ``dt``, or the run would take
        more than ``1e7`` RK4 steps (``t_final / dt``).
    """
    if not isinstance(model, KinematicModel):
        raise ValueError(f"model must be a KinematicModel; got {model!r}")
    q0 = _as_finite(q0, "q0", model.n)
    if not callable(feedback):
        raise ValueError("feedback must be callable: feedback(t, q) -> u")
    steps = steps_of(t_final, dt, "t_final", "dt")
    _bounded_steps(steps, "t_final / dt")
    hold = None if delta is None else steps_of(delta, dt, "delta", "dt")

    def control(t, state):
        u = np.asarray(feedback(t, state), dtype=float).reshape(-1)
        if u.shape != (model.m,) or not np.all(np.isfinite(u)):
            raise ValueError(f"feedback must return {model.m} finite values; got {u}")
        return u

    q = np.empty((steps + 1, model.n))
    u_log = np.empty((steps, model.m))
    q[0] = state = q0.astype(float)
    held = None
    for k in range(steps):
        t = k * dt
        if hold is not None:
            if k % hold == 0:
                held = control(t, state)
            def rhs(_t, x, u=held):
                return model.f(x, u)
            u_log[k] = held
        else:
            def rhs(_t, x, u=None):
                return model.f(x, control(_t, x))
            u_log[k] = control(t, state)
        # time rides along as an extra state, so each RK4 stage sees its own time
        augmented = rk4_step(lambda z, rhs=rhs: np.r_[rhs(z[-1], z[:-1]), 1.0],
                             np.r_[state, t], dt)
        state = augmented[:-1]
        q[k + 1] = state
    return FeedbackRun(t=dt * np.arange(steps + 1), q=q, u=u_log)

