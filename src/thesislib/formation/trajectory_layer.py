"""The trajectory layer (Section 7.5.1): the Chapter 6 stabilising MPC, run centrally for the
reference vehicle with the wheel-speed model (7.6)-(7.8), the costs (7.18)-(7.19), the horizon
(7.20) and the terminal set (7.21), restricted to a share (70 %) of the wheel limits.  Its
control is sent to every vehicle.

Obstacles are any :class:`~thesislib.obstacles.Obstacle` (discs at rest or moving, rectangles,
a shape of your own): each one's :meth:`~thesislib.obstacles.Obstacle.constraint` keeps the
*slots* of the formation (:func:`formation_slots`) clear at every predicted sampling instant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import nonnegative_number, positive_integer, positive_number, real_array, real_number
from ..feedback import KAuxParameters, k_aux_law
from ..models import wheel_speed_robot
from ..mpc import Plan, SampledDataMPC
from ..nlp import check_solver
from ..obstacles import Obstacle, as_obstacles
from ..ocp import terminal_cost
from ..unicycle_mpc import DEFAULT_TP, HeadingTerminalSet
from .relative import WHEEL_TO_SPEEDS, relative_pose
from .tree import Formation

__all__ = [
    "TrajectoryLayerDesign",
    "TrajectoryLayer",
    "formation_slots",
]


@dataclass(frozen=True)
class TrajectoryLayerDesign:
    """Design parameters of the trajectory layer: the thesis' Chapter 6/7 MPC.

    Attributes
    ----------
    delta : float, default 0.1
        Sampling time (s), as in Chapter 6.
    Tp : float, default 3.2
        Prediction horizon (s): (7.20) ``T = pi`` rounded up to the grid.
    share : float, default 0.7
        Fraction of the wheel limit the layer may use (70 %).
    wheel_limit : float, default 1.0
        The wheel-speed limit.
    heading_tolerance : float, default 0.1
        Heading tolerance of S (7.21) (rad).
    substeps : int, default 2
        RK4 steps per interval inside the optimiser.
    obstacle_clearance : float, optional
        Distance (m) every vehicle's box keeps from an obstacle's boundary; default 0.2, see
        :func:`formation_slots`.
    control_weight : float, default 0.5
        ``rho`` of the term ``rho (u1^2 + u2^2)`` added to L (7.18).  The thesis has
        ``rho = 0``; this book's ``rho = 0.5`` smooths the reference's arrival (with ``rho = 0``
        the wheel speeds chatter between the limits near the goal, the reference turns on the
        spot and the followers leave their boxes (7.25); Chapter 7 of the book shows both).
    solver : str, default "fatrop"
        The NLP solver of :class:`~thesislib.mpc.SampledDataMPC` (with IPOPT as its backup).
    jit : bool or None, default None
        Compile the problem's functions (``None``: when a C compiler is found), see
        :class:`~thesislib.mpc.SampledDataMPC`.

    Raises
    ------
    ValueError
        If ``solver`` is not a known NLP solver, ``jit`` not True, False or None, ``delta``,
        ``Tp``, ``wheel_limit`` or ``heading_tolerance`` not positive, ``substeps`` not a
        positive integer, ``control_weight`` or ``obstacle_clearance`` negative, or
        ``share`` outside ``(0, 1)``.
    """

    delta: float = 0.1
    Tp: float = DEFAULT_TP
    share: float = 0.7
    wheel_limit: float = 1.0
    heading_tolerance: float = 0.1
    substeps: int = 2
    obstacle_clearance: float | None = None
    control_weight: float = 0.5
    solver: str = "fatrop"
    jit: bool | None = None

    def __post_init__(self):
        check_solver(self.solver)
        if self.jit is not None and not isinstance(self.jit, bool):
            raise ValueError(f"jit must be True, False or None; got {self.jit!r}")
        object.__setattr__(self, "delta", positive_number(self.delta, "delta"))
        object.__setattr__(self, "Tp", positive_number(self.Tp, "Tp"))
        object.__setattr__(self, "share", real_number(self.share, "share"))
        object.__setattr__(self, "wheel_limit", positive_number(self.wheel_limit, "wheel_limit"))
        object.__setattr__(self, "heading_tolerance",
                           positive_number(self.heading_tolerance, "heading_tolerance"))
        object.__setattr__(self, "substeps", positive_integer(self.substeps, "substeps"))
        object.__setattr__(self, "control_weight",
                           nonnegative_number(self.control_weight, "control_weight"))
        if self.obstacle_clearance is not None:
            object.__setattr__(self, "obstacle_clearance",
                               nonnegative_number(self.obstacle_clearance, "obstacle_clearance"))
        if not 0 < self.share < 1:
            raise ValueError(f"share must lie in (0, 1); got {self.share}")

    @property
    def bound(self) -> float:
        """Largest wheel speed ``|u_k|`` the trajectory layer may command."""
        return self.share * self.wheel_limit



def _running_cost(q, u, ops, control_weight: float = 0.0):
    """L (7.18) = x^2 + y^2 + theta^2, plus ``control_weight (u1^2 + u2^2)``."""
    return q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + control_weight * (u[0] ** 2 + u[1] ** 2)


def _terminal_cost(q, ops):
    """W (7.19) = (r^3 + |theta|^3) / 3 + r theta^2, smoothed at r = 0 for the optimiser."""
    return terminal_cost(q, ops, 1e-10)


def _kaux_wheels(bound: float) -> Callable:
    """k_aux (6.5) in wheel speeds, ``law(q, ops)``, with its turn rate limited so that the
    wheel speeds stay within ``bound`` (the trajectory layer's tail and fallback)."""
    kaux = k_aux_law(KAuxParameters(w_max=min(1.0, 2 * bound - KAuxParameters().creep_speed)))
    to_wheels = np.linalg.inv(WHEEL_TO_SPEEDS)

    def law(q, ops=np):
        if ops is ca:
            return ca.mtimes(ca.DM(to_wheels), kaux(q, ca))
        return to_wheels @ kaux(q, np)

    return law


def _slot_constraints(goal, obstacles: tuple, slots: np.ndarray) -> Callable:
    """``rows(q, t, ops)``: every obstacle's own constraint on every slot of the reference pose
    ``q`` (in the goal's frame) at time ``t``, each ``<= 0`` where the slot keeps its
    clearance.  The slot ``c`` is at ``p + R(theta) c`` in the goal's frame, moved back to the
    world (where the obstacles live) by the goal's pose."""
    cos_goal, sin_goal = math.cos(goal[2]), math.sin(goal[2])

    def rows(q, t, ops):
        cos, sin = ops.cos(q[2]), ops.sin(q[2])
        result = []
        for obstacle in obstacles:
            for c1, c2, clearance in slots:
                x = q[0] + cos * c1 - sin * c2          # the slot, in the goal's frame
                y = q[1] + sin * c1 + cos * c2
                world = (goal[0] + cos_goal * x - sin_goal * y,
                         goal[1] + sin_goal * x + cos_goal * y)
                result.append(obstacle.constraint(world, t, float(clearance), ops))
        return result

    return rows


class TrajectoryLayer:
    """The trajectory controller of Section 7.5.1 for the reference vehicle, built once.

    Problem (7.17) with L (7.18), W (7.19), ``Tp`` (7.20) and S (7.21), for the wheel-speed
    robot (7.6)-(7.8) with ``|u_k| <= share * wheel_limit``, stated in the goal's frame (the
    MPC stabilises the origin, so the pose is moved there).  The tail law beyond the control
    horizon and the fallback is k_aux (6.5) converted to wheel speeds; with obstacles the
    fallback is to stop (zero wheel speeds), since k_aux knows no obstacle.

    Obstacles become state constraints at every predicted sampling instant: each *slot*
    ``(c, clearance)`` - a point ``c`` in the reference vehicle's frame, e.g. a vehicle's
    desired position - must keep ``clearance`` from every obstacle, the obstacle's own
    :meth:`~thesislib.obstacles.Obstacle.constraint` at the slot's world position ``p +
    R(theta) c`` and the predicted instant's time (a moving obstacle is predicted over the
    horizon).  The constraints depend on the reference pose only, so the problem keeps its
    size.

    Parameters
    ----------
    goal : array_like, shape (3,)
        Final pose of the reference vehicle (world frame).
    design : TrajectoryLayerDesign, default TrajectoryLayerDesign()
        The layer's parameters.
    obstacles : sequence of Obstacle, default ()
        Any :class:`~thesislib.obstacles.Obstacle`: :class:`~thesislib.obstacles.Disc` (at
        rest or at a constant velocity), :class:`~thesislib.obstacles.Rectangle`, or a shape of
        your own that implements the protocol.
    slots : array_like, shape (S, 3), default ((0, 0, 0),)
        ``(c1, c2, clearance)`` rows, see :func:`formation_slots`; by default the reference
        vehicle itself with zero clearance.

    Raises
    ------
    ValueError
        For a malformed argument: a goal that is not three finite numbers, a design that is
        not a :class:`TrajectoryLayerDesign`, an obstacle that is not an
        :class:`~thesislib.obstacles.Obstacle`, or slots that are not rows ``(c1, c2,
        clearance)`` with a non-negative clearance.
    """

    def __init__(self, goal, design: TrajectoryLayerDesign = TrajectoryLayerDesign(),
                 obstacles: Sequence[Obstacle] = (), slots=((0.0, 0.0, 0.0),)):
        goal = real_array(goal, "goal", shape=(3,))
        if not isinstance(design, TrajectoryLayerDesign):
            raise ValueError(f"design must be a TrajectoryLayerDesign; got {design!r}")
        obstacles = as_obstacles(obstacles)
        slots = np.atleast_2d(real_array(slots, "slots"))
        if slots.ndim != 2 or slots.shape[1] != 3 or np.any(slots[:, 2] < 0):
            raise ValueError("slots must be rows (c1, c2, clearance) with clearance >= 0")
        self.goal, self.design, self.obstacles, self.slots = goal, design, obstacles, slots
        bound = design.bound
        tail = _kaux_wheels(bound)   # the tail and the fallback

        constraint = timed = None
        if self.obstacles:
            rows = _slot_constraints(goal, self.obstacles, slots)
            if any(o.moving for o in self.obstacles):
                def timed(q, t, p, ops):
                    return rows(q, t, ops)
            else:
                def constraint(q, ops):
                    return rows(q, 0.0, ops)

        self.model = wheel_speed_robot()
        #: the bounds every applied wheel speed is held to (the loop clips to them)
        self.u_min, self.u_max = np.full(2, -bound), np.full(2, bound)
        self.optimizer = SampledDataMPC(
            self.model, lambda q, u, ops: _running_cost(q, u, ops, design.control_weight),
            delta=design.delta, Tp=design.Tp,
            terminal_set=HeadingTerminalSet(tolerance=design.heading_tolerance),
            terminal_cost=_terminal_cost, tail=tail, u_min=(-bound, -bound),
            u_max=(bound, bound), substeps=design.substeps, state_constraint=constraint,
            timed_constraint=timed, solver=design.solver, jit=design.jit)
        self.delta = self.optimizer.delta

    def to_goal_frame(self, q, ops=np):
        """A world pose in the goal's frame: the one change of frame of the layer.

        Parameters
        ----------
        q : array_like, shape (3,) or (K, 3), or casadi expression, shape (3,)
            World poses.
        ops : module, default numpy
            ``numpy`` or ``casadi`` (see :func:`relative_pose`).

        Returns
        -------
        numpy.ndarray or casadi expression
            Of the shape of ``q`` (a (3, 1) expression with CasADi).

        Raises
        ------
        ValueError
            For a numeric pose that is not finite or not of shape (3,) or (K, 3).
        """
        return relative_pose(q, self.goal, ops)

    def solve(self, t: float, q, previous: Plan | None = None) -> Plan:
        """Solve (7.17) from the reference vehicle's world pose.

        Parameters
        ----------
        t : float
            Time (s) of the sampling instant.
        q : array_like, shape (3,)
            World pose of the reference vehicle.
        previous : Plan, optional
            The last accepted plan, for a warm start.

        Returns
        -------
        Plan
            Its states are in the goal frame, its controls are wheel speeds.
        """
        return self.optimizer.solve(t, self.to_goal_frame(q), previous)

    def fallback_law(self, q) -> np.ndarray:
        """k_aux in wheel speeds, or, with obstacles, zero wheel speeds (stop).

        Parameters
        ----------
        q : array_like, shape (3,)
            World pose.

        Returns
        -------
        numpy.ndarray, shape (2,)
        """
        if self.obstacles:
            return np.zeros(2)
        return self.optimizer.fallback_law(self.to_goal_frame(q))

    def running_cost(self, q, u, ops=np):
        """L (7.18) with the control weight, at a world pose.

        The pose is moved to the goal's frame by :meth:`to_goal_frame`, the same change of
        frame for NumPy and CasADi, so that the closed-loop cost of
        :func:`~thesislib.mpc.run_mpc` (integrated in CasADi) is the optimiser's.

        Parameters
        ----------
        q : array_like or casadi expression, shape (3,)
            World pose.
        u : array_like or casadi expression, shape (2,)
            Wheel speeds.
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression

        Raises
        ------
        ValueError
            For a numeric pose that is not finite or not of shape (3,).
        """
        return _running_cost(self.to_goal_frame(q, ops), u, ops, self.design.control_weight)


def formation_slots(formation: Formation, extra: float | None = None) -> np.ndarray:
    """Slots ``(c1, c2, clearance)`` for :class:`TrajectoryLayer`.

    Parameters
    ----------
    formation : Formation
    extra : float, optional
        Clearance (m) beyond each vehicle's box; default 0.2.

    Returns
    -------
    numpy.ndarray, shape (M + 1, 3)
        The reference vehicle and the desired position of every vehicle, each with the
        clearance ``sum ||margin|| + extra``: the diagonals of the boxes (7.25) along the
        vehicle's path to the root, plus ``extra``.  A box bounds a vehicle's error relative
        to its *parent* (in the reference's frame), so the errors add up along the path: a
        vehicle whose path keeps every box is within that sum of its desired position.

    Raises
    ------
    ValueError
        For a formation that is not a :class:`Formation` or a negative ``extra``.
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    extra = 0.2 if extra is None else nonnegative_number(extra, "extra")
    rows = [(0.0, 0.0, extra)]
    for vehicle in formation.vehicles:
        c = formation.desired_position(vehicle)
        spread, node = 0.0, vehicle
        while node != formation.reference:
            edge = formation.edge(node)
            spread, node = spread + float(np.linalg.norm(edge.margin)), edge.parent
        rows.append((c[0], c[1], spread + extra))
    return np.array(rows)
