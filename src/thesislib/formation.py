"""Two-layer MPC control of a vehicle formation (Chapter 7).

The formation is a directed tree rooted at a reference vehicle (Section 7.4.3, Figure 7.2):
every other vehicle has one parent and a desired position relative to it, measured in the
frame of the reference vehicle (``z1`` along its heading, ``z2`` to its left, Figure 7.1).

* The **trajectory layer** (Section 7.5.1) is the Chapter 6 stabilising MPC, run centrally for
  the reference vehicle with the wheel-speed model (7.6)-(7.8), the costs (7.18)-(7.19), the
  horizon (7.20) and the terminal set (7.21), restricted to a share (70 %) of the wheel limits.
  Its control is sent to every vehicle.
* The **formation layer** (Section 7.5.2) is, per vehicle, the constrained LQ problem
  (7.22)-(7.26) on the linearised relative model (7.13) discretised by a zero-order hold,
  solved offline as an explicit piecewise-affine law (7.27) and applied by lookup within the
  remaining share (30 %) of the wheel limits.

Conventions of this module (the thesis mixes them, see the book's deviations page): the
relative pose of vehicle ``i`` is ``z^i = (R(theta_r)' (p_i - p_r), theta_i - theta_r)``; an
edge stores the desired position of the *child relative to its parent*; the formation error of
a vehicle is ``e = z^child - z^parent - (offset, 0)``, the third entry the heading difference
to the parent.  The formation layer's input is the pair of wheel-speed corrections
``(du1, du2)``; in the variables of (7.13), ``v_l = du1 + du2`` and ``v_w = du1 - du2``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from ._threads import single_threaded_call
from ._validate import (
    callable_or_none,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    steps_of,
)
from ._validate import seed as seed_value
from .explicit import CondensedQP, PiecewiseAffineLaw, condensed_qp, solve_explicit, solve_online
from .feedback import KAuxParameters, TargetSet, k_aux_law
from .geometry import rotation_matrix, wrap_angle
from .lqr import zero_order_hold
from .models import rk4_step, wheel_speed_robot
from .mpc import Plan, PlanFollower, Recorder, SampledDataMPC
from .nlp import check_solver
from .obstacles import Disc
from .ocp import terminal_cost
from .unicycle_mpc import DEFAULT_TP, HeadingTerminalSet

__all__ = [
    "REFERENCE",
    "Edge",
    "Formation",
    "v_formation_offsets",
    "relative_pose",
    "relative_dynamics",
    "linearized_relative_model",
    "WHEEL_TO_SPEEDS",
    "zero_order_hold",
    "FormationLayerDesign",
    "VehicleLaw",
    "formation_laws",
    "CircularObstacle",
    "TrajectoryLayerDesign",
    "TrajectoryLayer",
    "VehicleRun",
    "FormationRun",
    "scattered_placement",
    "formation_slots",
    "fitted_reference",
    "simulate",
    "transmitted_bytes",
]

#: Default name of the root of the formation tree.
REFERENCE = "ref"

#: ``(v, w) = WHEEL_TO_SPEEDS @ (u1, u2)`` for the wheel-speed robot (7.6)-(7.8).
WHEEL_TO_SPEEDS = np.array([[1.0, 1.0], [1.0, -1.0]])


# ---------------------------------------------------------------------------------------------
# The formation tree (Section 7.4.3)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Edge:
    """A connection of the formation tree.

    Parameters
    ----------
    parent, child : str
        Vehicle names; ``parent`` may be the reference vehicle.
    offset : (2,) sequence
        Desired position of ``child`` relative to ``parent`` in the reference vehicle's frame
        (m): ``offset[0]`` along the reference heading, ``offset[1]`` to its left.
    margin : (2,) sequence
        Half-widths of the box (7.25): ``|z^child - z^parent - offset| <= margin`` entrywise,
        i.e. the minimum and maximum distance to the parent along each axis (m).
    """

    parent: str
    child: str
    offset: tuple = (0.0, 0.0)
    margin: tuple = (0.5, 0.5)

    def __post_init__(self):
        for name in ("parent", "child"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name} must be a non-empty vehicle name")
        offset = real_array(self.offset, "offset", shape=(2,))
        margin = real_array(self.margin, "margin", shape=(2,))
        if np.any(margin <= 0):
            raise ValueError(f"margin must be two positive numbers; got {self.margin!r}")
        object.__setattr__(self, "offset", tuple(float(v) for v in offset))
        object.__setattr__(self, "margin", tuple(float(v) for v in margin))


@dataclass(frozen=True)
class Formation:
    """A formation: ``vehicles`` connected by ``edges`` into a tree rooted at ``reference``.

    Validation: every edge names known vehicles (or the reference as a parent), every vehicle
    has exactly one parent, following parents from any vehicle reaches the reference (no
    cycles), and no two vehicles have one desired position.  Each failure raises
    ``ValueError`` naming the vehicle.

    Attributes
    ----------
    vehicles : tuple of str
        Vehicle names, distinct.
    edges : tuple of Edge
        One edge per vehicle, from its parent.
    reference : str, default "ref"
        Name of the (fictitious) reference vehicle at the root.
    """

    vehicles: tuple
    edges: tuple
    reference: str = REFERENCE
    _parent_edges: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if isinstance(self.vehicles, str) or not all(isinstance(v, str) and v for v in self.vehicles):
            raise ValueError(f"vehicles must be a sequence of non-empty names, e.g. ('A', 'B'); "
                             f"got {self.vehicles!r}")
        if isinstance(self.edges, Edge) or isinstance(self.edges, str):
            raise ValueError(f"edges must be a sequence of Edge objects; got {self.edges!r}")
        vehicles = tuple(self.vehicles)
        edges = tuple(self.edges)
        object.__setattr__(self, "vehicles", vehicles)
        object.__setattr__(self, "edges", edges)
        if not vehicles:
            raise ValueError("vehicles must name at least one vehicle")
        if len(set(vehicles)) != len(vehicles):
            raise ValueError(f"vehicles must be distinct; got {vehicles}")
        if self.reference in vehicles:
            raise ValueError(f"the reference {self.reference!r} must not be listed in vehicles")
        known = set(vehicles)
        parents: dict[str, Edge] = {}
        for edge in edges:
            if not isinstance(edge, Edge):
                raise ValueError(f"edges must be Edge objects; got {edge!r}")
            if edge.child not in known:
                raise ValueError(f"edges: unknown vehicle {edge.child!r} (vehicles are {vehicles})")
            if edge.parent not in known and edge.parent != self.reference:
                raise ValueError(f"edges: unknown vehicle {edge.parent!r} (vehicles are {vehicles})")
            if edge.child in parents:
                raise ValueError(f"edges: vehicle {edge.child!r} has two parents, "
                                 f"{parents[edge.child].parent!r} and {edge.parent!r}")
            parents[edge.child] = edge
        for vehicle in vehicles:
            if vehicle not in parents:
                raise ValueError(f"edges: vehicle {vehicle!r} has no parent")
            seen, node = {vehicle}, vehicle
            while node != self.reference:
                node = parents[node].parent
                if node in seen:
                    raise ValueError(f"edges: cycle through vehicle {vehicle!r}; the formation "
                                     "must be a tree rooted at the reference")
                seen.add(node)
        object.__setattr__(self, "_parent_edges", parents)
        # (the reference is fictitious: a vehicle may hold its place)
        places = {v: self.desired_position(v) for v in vehicles}
        names = list(places)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if np.linalg.norm(places[a] - places[b]) <= 1e-9 * (
                        1.0 + np.linalg.norm(places[a])):
                    raise ValueError(f"edges: {a!r} and {b!r} have one place in the formation "
                                     f"({places[a].tolist()}); two vehicles cannot hold one "
                                     "place: give the edges distinct offsets")

    def edge(self, vehicle: str) -> Edge:
        """The edge from ``vehicle``'s parent to ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        Edge
        """
        self._check(vehicle)
        return self._parent_edges[vehicle]

    def parent(self, vehicle: str) -> str:
        """The parent ``P_i`` of ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        str
            A vehicle or the reference.
        """
        return self.edge(vehicle).parent

    def children(self, vehicle: str) -> tuple:
        """The vehicles whose parent is ``vehicle``.

        Parameters
        ----------
        vehicle : str
            A vehicle or the reference.

        Returns
        -------
        tuple of str
        """
        if vehicle != self.reference:
            self._check(vehicle)
        return tuple(v for v in self.vehicles if self._parent_edges[v].parent == vehicle)

    def depth(self, vehicle: str) -> int:
        """Number of edges between ``vehicle`` and the reference.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        int
        """
        self._check(vehicle)
        depth, node = 0, vehicle
        while node != self.reference:
            node, depth = self._parent_edges[node].parent, depth + 1
        return depth

    @property
    def order(self) -> tuple:
        """The vehicles root first: every parent comes before its children."""
        return tuple(sorted(self.vehicles, key=lambda v: (self.depth(v), self.vehicles.index(v))))

    def desired_position(self, vehicle: str) -> np.ndarray:
        """Desired position of ``vehicle`` in the reference vehicle's frame.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        numpy.ndarray, shape (2,)
            The sum of the offsets along its path to the root.
        """
        if vehicle == self.reference:
            return np.zeros(2)
        edge = self.edge(vehicle)
        return self.desired_position(edge.parent) + np.asarray(edge.offset)

    def desired_positions(self) -> np.ndarray:
        """Desired positions of ``vehicles``, in that order.

        Returns
        -------
        numpy.ndarray, shape (M, 2)
        """
        return np.array([self.desired_position(v) for v in self.vehicles])

    def _check(self, vehicle: str) -> None:
        if vehicle not in self._parent_edges:
            raise ValueError(f"vehicle: unknown vehicle {vehicle!r} (vehicles are {self.vehicles})")

    @classmethod
    def diamond(cls, spacing: float = 1.0, margin: float = 0.5) -> Formation:
        """Four vehicles in a diamond behind the reference, a tree of depth three.

        The leader ``L`` sits on the reference, the wings ``A`` (left) and ``B`` (right) at
        ``(-spacing, +-spacing)`` from ``L``, and the tail ``C`` at ``(-spacing, -spacing)`` from
        ``A``.

        Parameters
        ----------
        spacing : float, default 1.0
            Distance (m) along each axis between a vehicle and its parent.
        margin : float, default 0.5
            Half-width (m) of every vehicle's distance box (7.25).

        Returns
        -------
        Formation
        """
        s = positive_number(spacing, "spacing")
        m = (positive_number(margin, "margin"),) * 2
        return cls(vehicles=("L", "A", "B", "C"), edges=(
            Edge(REFERENCE, "L", (0.0, 0.0), m), Edge("L", "A", (-s, s), m),
            Edge("L", "B", (-s, -s), m), Edge("A", "C", (-s, -s), m)))

    @classmethod
    def v_shape(cls, n_vehicles: int = 5, spacing: float = 1.0, half_angle: float = np.pi / 6,
                margin: float = 0.5) -> Formation:
        """A V of ``n_vehicles``.

        The leader ``L`` sits on the reference and the followers on two arms (positions of
        :func:`v_formation_offsets`), each arm a chain in which every follower's parent is the
        vehicle ahead of it on the same arm.

        Parameters
        ----------
        n_vehicles : int, default 5
            Number of vehicles, the leader included.
        spacing : float, default 1.0
            Distance (m) between neighbours on an arm.
        half_angle : float, default pi/6
            Opening of each arm (rad).
        margin : float, default 0.5
            Half-width (m) of every vehicle's distance box (7.25).

        Returns
        -------
        Formation
        """
        margin = positive_number(margin, "margin")
        positions = v_formation_offsets(n_vehicles, spacing, half_angle)
        names = ["L"] + [f"{'left' if k % 2 else 'right'}{(k + 1) // 2}"
                         for k in range(1, len(positions))]
        edges = [Edge(REFERENCE, "L", (0.0, 0.0), (margin, margin))]
        for k in range(1, len(positions)):
            parent = 0 if k <= 2 else k - 2
            offset = positions[k] - positions[parent]
            edges.append(Edge(names[parent], names[k], tuple(offset), (margin, margin)))
        return cls(vehicles=tuple(names), edges=tuple(edges))


def v_formation_offsets(n_vehicles: int, spacing: float = 1.0,
                        half_angle: float = np.pi / 6) -> np.ndarray:
    """Desired positions of a V formation in the leader's frame.

    The leader sits at the origin heading along +x; follower ``k`` (``k = 1, 2, ...``) sits on
    the arm ``(-1)^k`` (left, right, left, ...) at distance ``ceil(k / 2) * spacing`` from the
    leader, the arms opening backwards at ``half_angle`` from the -x axis.

    Parameters
    ----------
    n_vehicles : int
        Number of vehicles, the leader included.
    spacing : float, default 1.0
        Distance (m) between neighbours on an arm.
    half_angle : float, default pi/6
        Opening of each arm from the -x axis (rad).

    Returns
    -------
    numpy.ndarray, shape (n_vehicles, 2)
    """
    n_vehicles = positive_integer(n_vehicles, "n_vehicles")
    spacing = positive_number(spacing, "spacing")
    half_angle = real_number(half_angle, "half_angle")
    if not 0 < half_angle < np.pi / 2:
        raise ValueError(f"half_angle must lie in (0, pi/2); got {half_angle}")
    offsets = np.zeros((int(n_vehicles), 2))
    for k in range(1, int(n_vehicles)):
        rank, side = (k + 1) // 2, (1 if k % 2 else -1)
        offsets[k] = rank * spacing * np.array([-np.cos(half_angle), side * np.sin(half_angle)])
    return offsets


# ---------------------------------------------------------------------------------------------
# Relative models (Section 7.4.2)
# ---------------------------------------------------------------------------------------------


def _poses(q, name: str) -> np.ndarray:
    q = real_array(q, name, finite=False)
    if q.shape[-1:] != (3,) or q.ndim > 2 or not np.all(np.isfinite(q)):
        raise ValueError(f"{name} must be finite poses (x, y, theta) of shape (3,) or (K, 3)")
    return q


def relative_pose(q, q_reference) -> np.ndarray:
    """Pose of ``q`` in the frame of ``q_reference`` (Figure 7.1).

    Parameters
    ----------
    q, q_reference : array_like, shape (3,) or (K, 3)
        World poses.

    Returns
    -------
    numpy.ndarray, shape (3,) or (K, 3)
        ``z = (R(theta_r)' (p - p_r), wrap(theta - theta_r))``.
    """
    q, r = _poses(q, "q"), _poses(q_reference, "q_reference")
    d = q[..., :2] - r[..., :2]
    c, s = np.cos(r[..., 2]), np.sin(r[..., 2])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1],
                     wrap_angle(q[..., 2] - r[..., 2])], axis=-1)


def relative_dynamics(z, v_relative, nominal_speed: float, nominal_turn_rate: float):
    """Exact rate of the relative pose of a unicycle seen from a reference unicycle.

    The vehicle drives at ``(v_n + v_l, w_n + v_w)``, the reference at ``(v_n, w_n)``::

        z1' =  w_n z2 + (v_n + v_l) cos z3 - v_n
        z2' = -w_n z1 + (v_n + v_l) sin z3
        z3' =  v_w

    Linearised at ``z = 0``, ``(v_l, v_w) = 0`` this is (7.13).

    Parameters
    ----------
    z : array_like, shape (3,)
        Relative pose.
    v_relative : array_like, shape (2,)
        ``(v_l, v_w)``: the vehicle's speed and turn rate relative to the reference's.
    nominal_speed, nominal_turn_rate : float
        ``v_n`` (m/s) and ``w_n`` (rad/s) of the reference.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``z'``.
    """
    z = real_array(z, "z", shape=(3,))
    vl, vw = real_array(v_relative, "v_relative", shape=(2,))
    vn = real_number(nominal_speed, "nominal_speed")
    wn = real_number(nominal_turn_rate, "nominal_turn_rate")
    speed = vn + vl
    return np.array([wn * z[1] + speed * math.cos(z[2]) - vn,
                     -wn * z[0] + speed * math.sin(z[2]), vw])


def linearized_relative_model(nominal_speed: float, nominal_turn_rate: float = 0.0):
    """The continuous-time model (7.13): ``z' = A z + B (v_l, v_w)``.

    Parameters
    ----------
    nominal_speed : float
        ``v_n`` (m/s).
    nominal_turn_rate : float, default 0.0
        ``w_n`` (rad/s).

    Returns
    -------
    A : numpy.ndarray, shape (3, 3)
        ``[[0, w_n, 0], [-w_n, 0, v_n], [0, 0, 0]]``.
    B : numpy.ndarray, shape (3, 2)
        ``[[1, 0], [0, 0], [0, 1]]``.
    """
    vn = real_number(nominal_speed, "nominal_speed")
    wn = real_number(nominal_turn_rate, "nominal_turn_rate")
    A = np.array([[0.0, wn, 0.0], [-wn, 0.0, vn], [0.0, 0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    return A, B


# ---------------------------------------------------------------------------------------------
# Formation layer (Section 7.5.2)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FormationLayerDesign:
    """Design parameters of the formation layer; the thesis leaves all but the split open.

    The model (7.13) is linearised about straight motion at ``nominal_speed``: with
    ``w_n = 0`` the desired geometry is an equilibrium, which it is not for ``w_n != 0``.

    Attributes
    ----------
    h : float, default 0.1
        The layer's sampling time (s).
    N : int, default 3
        Its horizon (steps).
    nominal_speed : float, default 1.0
        ``v_n`` (m/s) of the linearisation.
    Q : tuple of 3 float, default (1, 1, 0.1)
        Diagonal weight of the error ``e``.
    R : tuple of 2 float, default (0.1, 0.1)
        Diagonal weight of the wheel corrections.
    share : float, default 0.3
        Fraction of each wheel's limit the layer may use (30 % in the thesis).
    wheel_limit : float, default 1.0
        The wheel-speed limit.
    heading_range : float, default pi/3
        Bound on ``|e3|`` (rad) in the parameter box of the explicit law.
    """

    h: float = 0.1
    N: int = 3
    nominal_speed: float = 1.0
    Q: tuple = (1.0, 1.0, 0.1)
    R: tuple = (0.1, 0.1)
    share: float = 0.3
    wheel_limit: float = 1.0
    heading_range: float = math.pi / 3

    def __post_init__(self):
        object.__setattr__(self, "h", positive_number(self.h, "h"))
        object.__setattr__(self, "N", positive_integer(self.N, "N"))
        for name in ("nominal_speed", "share", "wheel_limit", "heading_range"):
            object.__setattr__(self, name, real_number(getattr(self, name), name))
        object.__setattr__(self, "Q", tuple(real_array(self.Q, "Q", shape=(3,)).tolist()))
        object.__setattr__(self, "R", tuple(real_array(self.R, "R", shape=(2,)).tolist()))
        if self.nominal_speed == 0:
            raise ValueError("nominal_speed must be finite and non-zero: at v_n = 0 the "
                             f"lateral error of (7.13) is uncontrollable; got {self.nominal_speed}")
        if not 0 < self.share < 1:
            raise ValueError(f"share must lie in (0, 1); got {self.share}")
        if not self.wheel_limit > 0:
            raise ValueError(f"wheel_limit must be positive; got {self.wheel_limit}")
        if not 0 < self.heading_range <= math.pi:
            raise ValueError(f"heading_range must lie in (0, pi]; got {self.heading_range}")
        if len(self.Q) != 3 or min(self.Q) < 0 or len(self.R) != 2 or min(self.R) <= 0:
            raise ValueError("Q must be 3 non-negative weights and R 2 positive weights")

    @property
    def bound(self) -> float:
        """Largest wheel correction ``|du_k|`` of the layer."""
        return self.share * self.wheel_limit

    def model(self):
        """The discrete model of the layer: (7.13) at ``(v_n, 0)`` in wheel corrections.

        Returns
        -------
        A_d : numpy.ndarray, shape (3, 3)
        B_d : numpy.ndarray, shape (3, 2)
            Zero-order hold over ``h``.
        """
        A, B = linearized_relative_model(self.nominal_speed, 0.0)
        return zero_order_hold(A, B @ WHEEL_TO_SPEEDS, self.h)


@dataclass(frozen=True)
class VehicleLaw:
    """The explicit formation law (7.27) of one vehicle and the QP it solves.

    Attributes
    ----------
    vehicle : str
        The vehicle's name.
    edge : Edge
        Its edge to its parent.
    qp : CondensedQP
        The condensed form of (7.22)-(7.26), for the online check.
    law : PiecewiseAffineLaw
        Maps the error ``e`` to the optimal correction sequence.
    P : numpy.ndarray, shape (3, 3)
        The discrete ARE solution, the terminal weight.
    bound : float
        ``|du| <= bound`` on each wheel (``share * wheel_limit``).
    shared_with : str, optional
        The vehicle whose law this one reuses (same problem), if any.
    design : FormationLayerDesign, optional
        The design the law was computed for.
    zone : tuple, optional
        The forbidden zone ``(D, d)`` it was computed for, or None.  ``design`` and ``zone``
        let :func:`simulate` refuse a law that contradicts its other arguments.
    """

    vehicle: str
    edge: Edge
    qp: CondensedQP = field(repr=False)
    law: PiecewiseAffineLaw = field(repr=False)
    P: np.ndarray = field(repr=False)
    bound: float
    shared_with: str | None = None
    design: FormationLayerDesign | None = field(default=None, repr=False)
    zone: tuple | None = field(default=None, repr=False)

    def lookup(self, error, hint: int | None = None) -> tuple[np.ndarray, bool, int]:
        """The first correction ``(du1, du2)`` for the error ``e``.

        Inside the feasible set this is the PWA law's value in the region containing ``e``
        (a lookup).  Outside it (the constrained problem has no solution) the affine law of the
        least-violated region is used, saturated to the layer's bound.

        Parameters
        ----------
        error : array_like, shape (3,)
            The formation error ``e``.
        hint : int, optional
            A region to try first, see :meth:`~thesislib.explicit.PiecewiseAffineLaw.locate`.

        Returns
        -------
        du : numpy.ndarray, shape (2,)
        inside : bool
            False where the error lies outside the feasible set.
        region : int
            The region used.
        """
        e = np.asarray(error, dtype=float)
        k = self.law.locate(e, hint)
        inside = k >= 0
        if not inside:
            k = self.law.nearest_region(e)
        du = self.law.gains[k, : self.law.m] @ e + self.law.offsets[k, : self.law.m]
        if not inside:
            du = np.clip(du, -self.bound, self.bound)
        return du, inside, k

    def control(self, error, hint: int | None = None) -> tuple[np.ndarray, bool]:
        """The correction and whether it came from inside the feasible set, as :meth:`lookup`.

        Parameters
        ----------
        error : array_like, shape (3,)
            The formation error ``e``.
        hint : int, optional
            A region to try first, see :meth:`~thesislib.explicit.PiecewiseAffineLaw.locate`.

        Returns
        -------
        du : numpy.ndarray, shape (2,)
        inside : bool
        """
        du, inside, _ = self.lookup(error, hint)
        return du, inside


def _forbidden(zone, vehicle, formation):
    name = f"forbidden_zones[{vehicle!r}]"
    if not (isinstance(zone, Sequence) and len(zone) == 2):
        raise ValueError(f"{name} must be a pair (D, d); got {zone!r}")
    D = np.atleast_2d(real_array(zone[0], f"{name} D"))
    d = np.ravel(real_array(zone[1], f"{name} d"))
    if D.ndim != 2 or D.shape[1] != 3 or d.shape != (D.shape[0],):
        raise ValueError(f"forbidden_zones[{vehicle!r}] must be (D, d) with D of shape (r, 3) "
                         "and d of shape (r,)")
    # D z <= d on the vehicle's pose relative to the reference, z = e + (c, 0) with the
    # parent taken at its desired place c_parent: D e <= d - D (c_self, 0).
    centre = np.r_[formation.desired_position(vehicle), 0.0]
    return D, d - D @ centre


def formation_laws(formation: Formation, design: FormationLayerDesign = FormationLayerDesign(),
                   forbidden_zones: Mapping | None = None,
                   progress: Callable | None = None) -> dict:
    """Compute the explicit formation law of every vehicle, offline.

    For vehicle ``i`` with parent ``j`` the problem is (7.22)-(7.26) written in the error
    ``e = z^i - z^j - (offset, 0)``: with ``z^j`` predicted without correction both relative
    poses follow the same (7.13), so ``e_{k+1} = A_d e_k + B_d du_k`` exactly.  Cost
    ``sum_{k<N} e_k' Q e_k + du_k' R du_k + e_N' P e_N`` with P from the discrete ARE; inputs
    ``|du| <= share * wheel_limit`` (7.24); the box (7.25) ``|e_{1,2}| <= margin`` at
    ``k = 1..N``; optional forbidden zones (7.26) on the vehicle's pose relative to the
    reference.  The parameter box of the explicit law is the (7.25) box times
    ``|e3| <= heading_range``.  Vehicles whose problems coincide share one law.

    Parameters
    ----------
    formation : Formation
    design : FormationLayerDesign, default FormationLayerDesign()
    forbidden_zones : mapping, optional
        ``{vehicle: (D, d)}`` meaning ``D z <= d``.
    progress : callable, optional
        ``progress(vehicle, law)`` is called after each vehicle.

    Returns
    -------
    dict of str to VehicleLaw
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    if not isinstance(design, FormationLayerDesign):
        raise ValueError(f"design must be a FormationLayerDesign; got {design!r}")
    callable_or_none(progress, "progress")
    if forbidden_zones is not None and not isinstance(forbidden_zones, Mapping):
        raise ValueError("forbidden_zones must map vehicle names to (D, d) pairs")
    zones = dict(forbidden_zones or {})
    for vehicle in zones:
        if vehicle not in formation.vehicles:
            raise ValueError(f"forbidden_zones: unknown vehicle {vehicle!r}")
    A, B = design.model()
    Q, R = np.diag(design.Q), np.diag(design.R)
    P = solve_discrete_are(A, B, Q, R)
    laws: dict[str, VehicleLaw] = {}
    computed: dict[tuple, str] = {}
    checked = {}
    for vehicle in formation.order:
        edge = formation.edge(vehicle)
        margin = np.r_[edge.margin, np.inf]
        if vehicle in zones:
            _forbidden(zones[vehicle], vehicle, formation)  # validates the zone
            checked[vehicle] = (np.atleast_2d(np.asarray(zones[vehicle][0], dtype=float)),
                                np.ravel(np.asarray(zones[vehicle][1], dtype=float)))
        D, d = _forbidden(zones[vehicle], vehicle, formation) if vehicle in zones else (None, None)
        qp = condensed_qp(A, B, Q, R, design.N, P=P, u_min=-design.bound * np.ones(2),
                          u_max=design.bound * np.ones(2), x_min=-margin, x_max=margin, D=D, d=d)
        key = (qp.G.tobytes(), qp.W.tobytes(), qp.E.tobytes(), edge.margin)
        zone = checked.get(vehicle)
        if key in computed:
            first = computed[key]
            laws[vehicle] = VehicleLaw(vehicle, edge, qp, laws[first].law, P, design.bound,
                                       shared_with=first, design=design, zone=zone)
        else:
            box = np.r_[edge.margin, design.heading_range]
            try:
                law = solve_explicit(qp, -box, box)
            except ValueError as error:
                raise ValueError(f"the formation law of vehicle {vehicle!r}: {error}") from None
            computed[key] = vehicle
            laws[vehicle] = VehicleLaw(vehicle, edge, qp, law, P, design.bound, design=design,
                                       zone=zone)
        if progress is not None:
            progress(vehicle, laws[vehicle])
    return laws


# ---------------------------------------------------------------------------------------------
# Trajectory layer (Section 7.5.1)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CircularObstacle:
    """A static disc to keep clear of.

    Attributes
    ----------
    centre : (float, float)
        Centre (m, world frame).
    radius : float
        Radius (m), positive.
    """

    centre: tuple
    radius: float

    def __post_init__(self):
        centre = real_array(self.centre, "centre", shape=(2,))
        object.__setattr__(self, "radius", positive_number(self.radius, "radius"))
        object.__setattr__(self, "centre", tuple(float(v) for v in centre))

    def distance(self, points) -> np.ndarray:
        """Distance from points to the disc's boundary.

        Parameters
        ----------
        points : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (...)
            Negative inside the disc.
        """
        p = np.asarray(points, dtype=float)[..., :2]
        return np.linalg.norm(p - np.asarray(self.centre), axis=-1) - self.radius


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


class TrajectoryLayer:
    """The trajectory controller of Section 7.5.1 for the reference vehicle, built once.

    Problem (7.17) with L (7.18), W (7.19), ``Tp`` (7.20) and S (7.21), for the wheel-speed
    robot (7.6)-(7.8) with ``|u_k| <= share * wheel_limit``, stated in the goal's frame (the
    MPC stabilises the origin, so the pose is moved there).  The tail law beyond the control
    horizon and the fallback is k_aux (6.5) converted to wheel speeds; with obstacles the
    fallback is to stop (zero wheel speeds), since k_aux knows no obstacle.

    Obstacles become state constraints at every predicted sampling instant: each *slot*
    ``(c, clearance)`` - a point ``c`` in the reference vehicle's frame, e.g. a vehicle's
    desired position - must keep ``|p + R(theta) c - centre| >= radius + clearance``.  The
    constraints depend on the reference pose only, so the problem keeps its size.

    Parameters
    ----------
    goal : array_like, shape (3,)
        Final pose of the reference vehicle (world frame).
    design : TrajectoryLayerDesign, default TrajectoryLayerDesign()
    obstacles : sequence of CircularObstacle or Disc, default ()
        Static discs, or :class:`~thesislib.obstacles.Disc` objects moving at constant
        velocity (predicted over the horizon: their constraints take the time of each
        predicted instant).
    slots : array_like, shape (S, 3), default ((0, 0, 0),)
        ``(c1, c2, clearance)`` rows, see :func:`formation_slots`; by default the reference
        vehicle itself with zero clearance.

    Raises
    ------
    ValueError
        For a malformed argument, or an obstacle that covers the goal.
    """

    def __init__(self, goal, design: TrajectoryLayerDesign = TrajectoryLayerDesign(),
                 obstacles: Sequence[CircularObstacle] = (), slots=((0.0, 0.0, 0.0),)):
        goal = real_array(goal, "goal", shape=(3,))
        if not isinstance(design, TrajectoryLayerDesign):
            raise ValueError(f"design must be a TrajectoryLayerDesign; got {design!r}")
        _check_obstacle_types(obstacles)
        slots = np.atleast_2d(real_array(slots, "slots"))
        if slots.shape[1] != 3 or not np.all(np.isfinite(slots)) or np.any(slots[:, 2] < 0):
            raise ValueError("slots must be rows (c1, c2, clearance) with clearance >= 0")
        self.goal, self.design, self.obstacles, self.slots = goal, design, tuple(obstacles), slots
        bound = design.bound
        tail = _kaux_wheels(bound)   # the tail and the fallback

        constraint = timed = None
        if self.obstacles:
            # centre at t = 0 and velocity of each obstacle, in the goal's frame
            centres = [self.to_goal_frame(np.r_[_centre(o), 0.0])[:2] for o in self.obstacles]
            back = rotation_matrix(-goal[2])
            velocities = [back @ np.asarray(getattr(o, "velocity", (0.0, 0.0)))
                          for o in self.obstacles]

            def moving_constraint(q, t, p, ops):
                rows = []
                cos, sin = ops.cos(q[2]), ops.sin(q[2])
                for centre, velocity, obstacle in zip(centres, velocities, self.obstacles,
                                                      strict=True):
                    for c1, c2, clearance in slots:
                        px = q[0] + cos * c1 - sin * c2 - (centre[0] + velocity[0] * t)
                        py = q[1] + sin * c1 + cos * c2 - (centre[1] + velocity[1] * t)
                        rows.append((obstacle.radius + clearance) ** 2 - px**2 - py**2)
                return rows

            if any(_moving(o) for o in self.obstacles):
                timed = moving_constraint
            else:
                def constraint(q, ops):
                    return moving_constraint(q, 0.0, None, ops)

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

    def to_goal_frame(self, q) -> np.ndarray:
        """A world pose in the goal's frame.

        Parameters
        ----------
        q : array_like, shape (3,) or (K, 3)
            World poses.

        Returns
        -------
        numpy.ndarray
            Of the shape of ``q``.
        """
        return relative_pose(q, self.goal)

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
        """L (7.18) with the control weight.

        Parameters
        ----------
        q : array_like or casadi expression, shape (3,)
            World pose (moved to the goal's frame first).
        u : array_like or casadi expression, shape (2,)
            Wheel speeds.
        ops : module, default numpy
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
        """
        z: Any
        if ops is np:
            z = self.to_goal_frame(q)
        else:   # the same change of frame, in CasADi
            c, s = math.cos(self.goal[2]), math.sin(self.goal[2])
            dx, dy = q[0] - self.goal[0], q[1] - self.goal[1]
            heading = q[2] - self.goal[2]
            z = [c * dx + s * dy, -s * dx + c * dy, ca.atan2(ca.sin(heading), ca.cos(heading))]
        return _running_cost(z, u, ops, self.design.control_weight)


# ---------------------------------------------------------------------------------------------
# The integrated loop (Section 7.5.3)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleRun:
    """One vehicle's share of a :class:`FormationRun`.

    Attributes
    ----------
    name : str
        The vehicle.
    t : numpy.ndarray, shape (K + 1,)
        The formation layer's sampling instants (s).
    q : numpy.ndarray, shape (K + 1, 3)
        World poses at them.
    u_trajectory, u_formation, u : numpy.ndarray, shape (K, 2)
        Wheel speeds from each layer and their sum.
    error : numpy.ndarray, shape (K + 1, 3)
        The formation error ``e = z - z_parent - (offset, 0)``.
    inside : numpy.ndarray of bool, shape (K,)
        Whether the error lay in the explicit law's feasible set.
    online_difference : numpy.ndarray, shape (K,)
        The largest difference between the looked-up correction and the online QP's (NaN where
        not checked or where the QP is infeasible).
    lookup_times : numpy.ndarray, shape (K,)
        Wall time of each lookup (s).
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    u_trajectory: np.ndarray
    u_formation: np.ndarray
    u: np.ndarray
    error: np.ndarray
    inside: np.ndarray
    online_difference: np.ndarray
    lookup_times: np.ndarray


@dataclass(frozen=True)
class FormationRun:
    """A closed-loop run of the two-layer scheme, the result of :func:`simulate`.

    Attributes
    ----------
    t : numpy.ndarray, shape (K + 1,)
        Instants (s) of the formation layer.
    reference : numpy.ndarray, shape (K + 1, 3)
        Poses of the reference vehicle.
    u_reference : numpy.ndarray, shape (K, 2)
        Its wheel speeds.
    vehicles : dict of str to VehicleRun
    solve_times : numpy.ndarray
        Wall time (s) of the trajectory layer's solves (one entry per ``delta``; 0 where it
        did not solve: between updates and after the stop).
    statuses : tuple of str
        Their solver statuses (``"held"`` between updates, ``"arrived"`` after the stop).
    fallback : numpy.ndarray of bool
        Where a solve failed and the plan in force (or the fallback: k_aux, or a stop among
        obstacles) was used.
    sources : tuple of str
        What produced the reference's control in each trajectory-layer interval: ``"plan"``,
        ``"previous plan"``, ``"fallback"`` (:class:`~thesislib.mpc.PlanFollower`),
        ``"held plan"`` (between updates, ``trajectory_period > 1``) or ``"arrived"``.
    clipped : numpy.ndarray
        How far each such control lay outside the layer's bounds before it was clipped.
    laws : dict of str to VehicleLaw
        The formation laws used.
    formation : Formation
    goal : numpy.ndarray, shape (3,)
    obstacles : tuple of CircularObstacle
        Those avoided.
    wheel_limit : float
        The wheel-speed limit of the run.
    arrival_time : float
        When the trajectory layer found the reference vehicle in the goal's target set Sigma
        and stopped it (inf if it did not); with ``trajectory_period = k`` this is an update
        instant, a multiple of ``k * delta``.
    trajectory_period : int, default 1
        The trajectory layer's update period, in its samples ``delta`` (see :func:`simulate`).
    messages : dict of str to dict of str to numpy.ndarray
        ``messages[vehicle][item]``, shape (K,): the bytes (``nbytes``) of each array the loop
        passed to the vehicle at each formation-layer sample: ``"u_trajectory"`` (the trajectory
        layer's wheel speeds), ``"reference"`` (the reference vehicle's pose) and, for a vehicle
        whose parent is not the reference, ``"parent"`` (the parent's pose).  See
        :func:`transmitted_bytes`.
    trajectory_bytes : numpy.ndarray of int, shape (K,)
        Per formation-layer sample: the bytes of the trajectory layer's whole predicted
        trajectory (the states ``Plan.q`` of the plan just computed, ``(Np + 1) x 3``
        float64) at the samples where a solve of the layer succeeded, 0 elsewhere: what the
        loop would pass to every vehicle if it sent predicted trajectories instead of the
        control.
    """

    t: np.ndarray
    reference: np.ndarray
    u_reference: np.ndarray
    vehicles: dict
    solve_times: np.ndarray
    statuses: tuple
    fallback: np.ndarray
    sources: tuple = field(repr=False)
    clipped: np.ndarray = field(repr=False)
    laws: dict = field(repr=False)
    formation: Formation = field(repr=False)
    goal: np.ndarray = field(repr=False)
    obstacles: tuple = ()
    wheel_limit: float = 1.0
    arrival_time: float = math.inf
    trajectory_period: int = 1
    messages: dict = field(default_factory=dict, repr=False)
    trajectory_bytes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int),
                                         repr=False)

    def largest_wheel_speed(self) -> float:
        """The largest wheel speed over every vehicle, wheel and instant.

        Returns
        -------
        float
            ``max |u_k|``; the limit is ``wheel_limit``.
        """
        return max(float(np.max(np.abs(v.u))) for v in self.vehicles.values())

    def box_margin(self, vehicle: str) -> float:
        """Smallest slack of the distance box (7.25) along the run.

        Parameters
        ----------
        vehicle : str
            A vehicle of the formation.

        Returns
        -------
        float
            ``min_t min_k (margin_k - |e_k|)``; negative where the box was left.
        """
        edge = self.formation.edge(vehicle)
        return float(np.min(np.asarray(edge.margin) - np.abs(self.vehicles[vehicle].error[:, :2])))

    def obstacle_distance(self) -> float:
        """Smallest distance from any vehicle to any obstacle's boundary.

        Returns
        -------
        float
            In metres; ``inf`` without obstacles.
        """
        if not self.obstacles:
            return math.inf
        return min(float(np.min(o.distance(v.q, v.t) if isinstance(o, Disc) else o.distance(v.q)))
                   for o in self.obstacles for v in self.vehicles.values())

    def goal_error(self) -> float:
        """Distance of the reference vehicle's final position from the goal.

        Returns
        -------
        float
            In metres.
        """
        return float(np.linalg.norm(self.reference[-1, :2] - self.goal[:2]))


def _formation_errors(formation: Formation, q_reference, poses: dict) -> dict:
    relative = {formation.reference: np.zeros(3)}
    for vehicle in formation.order:
        relative[vehicle] = relative_pose(poses[vehicle], q_reference)
    errors = {}
    for vehicle in formation.order:
        edge = formation.edge(vehicle)
        e = relative[vehicle] - relative[edge.parent] - np.r_[edge.offset, 0.0]
        e[2] = wrap_angle(e[2])
        errors[vehicle] = e
    return errors


def _initial_poses(formation: Formation, q0s) -> dict:
    if isinstance(q0s, Mapping):
        missing = set(formation.vehicles) - set(q0s)
        extra = set(q0s) - set(formation.vehicles)
        if missing or extra:
            raise ValueError(f"q0s must give a pose for every vehicle; missing {sorted(missing)}, "
                             f"unknown {sorted(extra)}")
        poses = {v: real_array(q0s[v], f"q0s[{v!r}]", finite=False) for v in formation.vehicles}
    else:
        array = real_array(q0s, "q0s", finite=False)
        if array.shape != (len(formation.vehicles), 3):
            raise ValueError(f"q0s must have shape ({len(formation.vehicles)}, 3); "
                             f"got {array.shape}")
        poses = dict(zip(formation.vehicles, array, strict=True))
    for vehicle, pose in poses.items():
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"q0s[{vehicle!r}] must be a finite pose (x, y, theta)")
    names = list(poses)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if np.array_equal(poses[a][:2], poses[b][:2]):
                raise ValueError(f"q0s: vehicles {a!r} and {b!r} start on one place "
                                 f"{poses[a][:2].tolist()}; give them distinct positions")
    return poses


def scattered_placement(formation: Formation, heading: float = 0.1, spread: float = 0.25,
                        heading_spread: float = 0.3, seed: int = 1) -> dict:
    """A seeded initial placement near the desired formation.

    Every vehicle is put at its desired position rotated by ``heading`` about the origin,
    moved by a uniform offset in ``[-spread, spread]^2`` (in the formation's frame) and turned
    by a uniform heading error in ``[-heading_spread, heading_spread]``.

    Parameters
    ----------
    formation : Formation
    heading : float, default 0.1
        Heading of the formation (rad).
    spread : float, default 0.25
        Largest position offset (m) per coordinate.
    heading_spread : float, default 0.3
        Largest heading error (rad).
    seed : int, default 1
        Seed of the offsets.

    Returns
    -------
    dict of str to numpy.ndarray
        ``{vehicle: (x, y, theta)}`` for :func:`simulate`.
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    heading = real_number(heading, "heading")
    spread = nonnegative_number(spread, "spread")
    heading_spread = nonnegative_number(heading_spread, "heading_spread")
    rng = np.random.default_rng(seed_value(seed, "seed"))
    rotation = rotation_matrix(heading)
    poses = {}
    for vehicle in formation.vehicles:
        p = rotation @ (formation.desired_position(vehicle) + rng.uniform(-spread, spread, 2))
        poses[vehicle] = (float(p[0]), float(p[1]),
                          float(heading + rng.uniform(-heading_spread, heading_spread)))
    return poses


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


def fitted_reference(formation: Formation, poses: dict) -> np.ndarray:
    """A start for the reference vehicle that fits the initial placement.

    Parameters
    ----------
    formation : Formation
    poses : mapping of str to array_like, shape (3,)
        World poses of the vehicles.

    Returns
    -------
    numpy.ndarray, shape (3,)
        The circular mean of the headings, and the mean of ``p_i - R(theta) c_i`` over the
        vehicles (``c_i`` their desired positions).

    Raises
    ------
    ValueError
        If a vehicle's pose is missing or not a finite ``(x, y, theta)``.
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    if not isinstance(poses, Mapping):
        raise ValueError(f"poses must map vehicle names to poses; got {type(poses).__name__}")
    missing = [v for v in formation.vehicles if v not in poses]
    if missing:
        raise ValueError(f"poses must give a pose for every vehicle of the formation; missing "
                         f"{missing}")
    poses = {v: _poses(poses[v], f"poses[{v!r}]") for v in formation.vehicles}
    if any(pose.shape != (3,) for pose in poses.values()):
        raise ValueError("poses must each be one pose (x, y, theta)")
    headings = np.array([poses[v][2] for v in formation.vehicles])
    theta = math.atan2(np.mean(np.sin(headings)), np.mean(np.cos(headings)))
    rotation = rotation_matrix(theta)
    origins = [poses[v][:2] - rotation @ formation.desired_position(v) for v in formation.vehicles]
    return np.r_[np.mean(origins, axis=0), theta]


def _check_laws(laws, formation: Formation, design, zones) -> dict:
    if not isinstance(laws, Mapping) or set(laws) != set(formation.vehicles):
        raise ValueError("laws must hold one VehicleLaw per vehicle of the formation")
    designs = set()
    for vehicle, law in laws.items():
        if not isinstance(law, VehicleLaw):
            raise ValueError(f"laws[{vehicle!r}] must be a VehicleLaw (from formation_laws)")
        if law.vehicle != vehicle or law.edge != formation.edge(vehicle):
            raise ValueError(f"laws[{vehicle!r}] was computed for another formation (edge "
                             f"{law.edge}, here {formation.edge(vehicle)}); compute the laws for "
                             "this formation")
        if law.design is None:
            raise ValueError(f"laws[{vehicle!r}] does not record its design; compute it with "
                             "formation_laws")
        designs.add(law.design)
    if len(designs) != 1:
        raise ValueError("laws must all come from one FormationLayerDesign")
    built = designs.pop()
    if design is not None and design != built:
        raise ValueError(f"formation_layer={design} contradicts the prebuilt laws, computed with "
                         f"{built}: pass one or the other")
    if zones is not None:
        given = dict(zones)
        for vehicle, law in laws.items():
            mine = given.get(vehicle)
            if (mine is None) != (law.zone is None) or (mine is not None and not (
                    np.array_equal(np.atleast_2d(np.asarray(mine[0], dtype=float)), law.zone[0])
                    and np.array_equal(np.ravel(np.asarray(mine[1], dtype=float)), law.zone[1]))):
                raise ValueError(f"forbidden_zones[{vehicle!r}] contradicts the prebuilt law of "
                                 f"{vehicle!r}: compute the laws with these zones")
    return dict(laws)


def _check_trajectory_layer(layer, goal, design, obstacles, formation) -> TrajectoryLayerDesign:
    if not isinstance(layer, TrajectoryLayer):
        raise ValueError(f"trajectory_layer must be a TrajectoryLayer; got {layer!r}")
    if not np.allclose(layer.goal, goal, rtol=0.0, atol=1e-12):
        raise ValueError(f"trajectory_layer was built for the goal {tuple(layer.goal.tolist())} "
                         f"but goal={tuple(goal.tolist())}: build the layer for this goal")
    if design is not None and design != layer.design:
        raise ValueError(f"trajectory={design} contradicts the prebuilt trajectory_layer, built "
                         f"with {layer.design}: pass one or the other")
    if tuple(obstacles) != tuple(layer.obstacles):
        raise ValueError("obstacles contradict the prebuilt trajectory_layer (it was built for "
                         f"{list(layer.obstacles)}): build the layer with these obstacles")
    if obstacles:
        slots = formation_slots(formation, layer.design.obstacle_clearance)
        if layer.slots.shape != slots.shape or not np.allclose(layer.slots, slots):
            raise ValueError("the prebuilt trajectory_layer keeps other slots clear of the "
                             "obstacles than this formation needs (formation_slots)")
    return layer.design


def _check_obstacle_types(obstacles) -> None:
    if any(not isinstance(o, CircularObstacle | Disc) for o in obstacles):
        raise ValueError("obstacles must be CircularObstacle or obstacles.Disc objects")


def _centre(obstacle) -> tuple:
    return obstacle.centre if isinstance(obstacle, Disc) else obstacle.centre


def _moving(obstacle) -> bool:
    return isinstance(obstacle, Disc) and obstacle.moving


def _check_slots_clear(obstacles, formation, reference, design) -> None:
    """Refuse obstacles inside a slot's clearance at the start: the trajectory layer's
    constraints would be violated from its first prediction on, every solve would fail, and
    the loop could only stop where it stands."""
    rotation = rotation_matrix(reference[2])
    for o in obstacles:
        centre_now = _centre(o)
        for index, slot in enumerate(formation_slots(formation, design.obstacle_clearance)):
            place = reference[:2] + rotation @ slot[:2]
            distance = float(np.hypot(*(place - np.asarray(centre_now)))) - o.radius
            if distance < slot[2]:
                who = ("the reference vehicle" if index == 0
                       else f"vehicle {formation.vehicles[index - 1]!r}'s place")
                raise ValueError(f"obstacles: {o} is {distance:.3g} m from {who} at the start, "
                                 f"inside the clearance {slot[2]:.3g} m the trajectory layer "
                                 "keeps: move the obstacle or the start")


def _check_obstacles_clear(obstacles, formation, poses, goal, design, t_final: float) -> None:
    """Refuse obstacles that already cover a vehicle's start, or the formation's goal slots at
    any time of the run (exact for a disc at constant velocity)."""
    if not obstacles:
        return
    for o in obstacles:
        for vehicle, pose in poses.items():
            if o.distance(pose[:2]) <= 0:
                raise ValueError(f"obstacles: {o} covers the start of vehicle {vehicle!r}; move "
                                 "the obstacle or the vehicle")
        rotation = rotation_matrix(goal[2])
        for slot in formation_slots(formation, design.obstacle_clearance):
            place = goal[:2] + rotation @ slot[:2]
            closest = (o.closest_approach(place, 0.0, t_final) if isinstance(o, Disc)
                       else float(o.distance(place)))
            if closest < slot[2]:
                raise ValueError(f"obstacles: {o} covers the goal of the formation (a vehicle's "
                                 "place at the goal, with its clearance); move the obstacle or "
                                 "the goal")


@single_threaded_call
def simulate(formation: Formation, q0s, goal, t_final: float, *,
             trajectory: TrajectoryLayerDesign | None = None,
             formation_layer: FormationLayerDesign | None = None,
             obstacles: Sequence[CircularObstacle] = (), forbidden_zones: Mapping | None = None,
             reference_start=None, laws: dict | None = None,
             trajectory_layer: TrajectoryLayer | None = None, plant_substeps: int = 10,
             check_online: bool = True, stop_at_goal: bool = True, align_at_goal: bool = False,
             trajectory_period: int = 1, progress: Callable | None = None) -> FormationRun:
    """Run the two-layer scheme of Section 7.5.3 from an initial placement to a goal.

    Every vehicle, the reference included, is simulated with the nonlinear model (7.6)-(7.8).
    Each vehicle applies ``u = u_trajectory + du``, where ``u_trajectory`` is the reference
    vehicle's control and ``du`` its own formation correction.
    The loop runs with one BLAS and OpenMP thread (as :func:`thesislib.mpc.run_mpc`).

    What passes between the vehicles is explicit: at every formation-layer sample each vehicle
    computes its correction from its own pose and a message of arrays, the trajectory layer's
    control ``u_trajectory`` (2 wheel speeds), the reference vehicle's pose and, for a vehicle
    whose parent is not the reference, the parent's pose; the bytes of every message are
    recorded (``FormationRun.messages``, :func:`transmitted_bytes`).  Section 7.5.3: "For the
    Trajectory Controller, the control law is computed centrally and then communicated to each
    vehicle. The frequency of update might be relatively low".

    Parameters
    ----------
    formation : Formation
    q0s : mapping or (M, 3) array
        Initial world poses ``(x, y, theta)`` of the vehicles (in ``formation.vehicles`` order
        for an array).
    goal : (3,) array
        Final pose of the reference vehicle.
    t_final : float
        Length of the run (s), a multiple of ``trajectory.delta``.
    trajectory, formation_layer : designs of the two layers, optional
        The shares must add up to at most one (the wheel limits are respected by construction).
        ``trajectory.delta`` must be a multiple of ``formation_layer.h``.  Default: the
        designs of the prebuilt ``trajectory_layer`` and ``laws``, or the book's defaults.
    obstacles : sequence of CircularObstacle or Disc
        Static discs, or :class:`~thesislib.obstacles.Disc` objects at constant velocity.  Kept
        clear of by the trajectory layer: state constraints on the desired place of every
        vehicle (:func:`formation_slots`); what counts in the end is the vehicles' measured
        distance to the obstacles, :meth:`FormationRun.obstacle_distance`.
    forbidden_zones : mapping, optional
        ``{vehicle: (D, d)}`` for (7.26), see :func:`formation_laws`.
    reference_start : (3,) array, optional
        Initial pose of the (fictitious) reference vehicle; default :func:`fitted_reference`.
    laws, trajectory_layer : optional
        Prebuilt formation laws (:func:`formation_laws`) and trajectory layer, to reuse.  They
        are checked against the arguments beside them: laws computed for another formation,
        another design or other forbidden zones, and a trajectory layer built for another goal,
        design or set of obstacles, are refused with a ``ValueError`` (build them again, or
        leave the contradicting argument out).
    plant_substeps : int
        RK4 steps of the nonlinear vehicle model per formation-layer interval.
    check_online : bool
        Also solve every vehicle's QP online (DAQP) at every step and record the difference.
    stop_at_goal : bool
        Once the reference vehicle is in the target set Sigma of the goal (its pose within
        0.05 m and 0.1 rad, to 1e-6) at an update instant of the trajectory layer, the layer
        stops it (zero wheel speeds) instead of solving on; the time is
        ``FormationRun.arrival_time``.
    trajectory_period : int, default 1
        Update period of the trajectory layer, in its samples ``delta`` (Section 7.5.3: "The
        frequency of update might be relatively low").  The layer solves (7.17) at the instants
        ``j k delta`` only (``k = trajectory_period``); in between, the vehicles keep following
        the last accepted plan, shifted in time: in the ``i``-th interval after the plan was
        accepted they apply its row ``u[i]`` (its optimised controls, then its tail law along
        its prediction), clipped to the layer's bounds like every applied control.  Only the
        plan's control sequence is held; the reference's pose is simulated, not taken from the
        plan's prediction, and the formation layer acts at every sample as before.  The stop of
        ``stop_at_goal`` is a decision of the layer too, taken at its update instants.  After a
        failed solve the rest of the last accepted plan is followed on (the rule of
        :class:`~thesislib.mpc.PlanFollower`); the next solve is warm-started from the last
        accepted plan.  The default 1 is the loop of every sample.  At most the horizon
        ``Tp / delta``, so that a plan covers the period.
    align_at_goal : bool, default False
        Once the reference has stopped (``stop_at_goal``), replace the formation layer by a
        final alignment: each vehicle drives to its place next to its parent, ``p_parent +
        R(theta_ref) offset`` with the parent's heading, by k_aux (6.5) in wheel speeds within
        the trajectory layer's share.  At rest the relative model (7.13) cannot correct a
        lateral error (its ``v_n`` entry vanishes), so without this phase the errors left at
        arrival stay frozen; k_aux stabilises each vehicle to the ball Sigma (0.05 m, 0.1 rad)
        of its place.
    progress : callable, optional
        ``progress(k, steps)`` after each trajectory-layer interval.

    Returns
    -------
    FormationRun

    Raises
    ------
    ValueError
        For a malformed argument (``trajectory_period`` not a positive integer or longer than
        the trajectory layer's horizon), an obstacle that covers a start or the goal or lies
        within the clearance of a slot (:func:`formation_slots`) at the start, or a prebuilt
        ``laws`` or ``trajectory_layer`` that contradicts the arguments beside it.
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    poses = _initial_poses(formation, q0s)
    goal = real_array(goal, "goal", shape=(3,))
    obstacles = tuple(obstacles)
    _check_obstacle_types(obstacles)
    if forbidden_zones is not None and not isinstance(forbidden_zones, Mapping):
        raise ValueError("forbidden_zones must map vehicle names to (D, d) pairs")
    callable_or_none(progress, "progress")
    # Prebuilt objects are checked against the arguments beside them: a contradiction is refused.
    if laws is not None:
        laws = _check_laws(laws, formation, formation_layer, forbidden_zones)
        formation_layer = next(iter(laws.values())).design
    formation_layer = FormationLayerDesign() if formation_layer is None else formation_layer
    if trajectory_layer is not None:
        trajectory = _check_trajectory_layer(trajectory_layer, goal, trajectory, obstacles,
                                             formation)
    trajectory = TrajectoryLayerDesign() if trajectory is None else trajectory
    if not isinstance(trajectory, TrajectoryLayerDesign):
        raise ValueError(f"trajectory must be a TrajectoryLayerDesign; got {trajectory!r}")
    if not isinstance(formation_layer, FormationLayerDesign):
        raise ValueError(f"formation_layer must be a FormationLayerDesign; got {formation_layer!r}")
    if trajectory.share + formation_layer.share > 1 + 1e-12:
        raise ValueError(f"the layers' shares add up to {trajectory.share + formation_layer.share}"
                         " > 1: the summed controls could exceed the wheel limits")
    if not math.isclose(trajectory.wheel_limit, formation_layer.wheel_limit):
        raise ValueError("trajectory and formation_layer must use the same wheel_limit")
    per_step = steps_of(trajectory.delta, formation_layer.h, "trajectory.delta", "formation_layer.h")
    steps = steps_of(t_final, trajectory.delta, "t_final", "trajectory.delta")
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    trajectory_period = positive_integer(trajectory_period, "trajectory_period")
    horizon = round(trajectory.Tp / trajectory.delta)
    if trajectory_period > horizon:
        raise ValueError(f"trajectory_period={trajectory_period} samples is longer than the "
                         f"trajectory layer's horizon, {horizon} samples (Tp = {trajectory.Tp} s, "
                         f"delta = {trajectory.delta} s): between updates the vehicles follow "
                         "the last plan, which must cover the period; choose at most "
                         f"{horizon}")
    _check_obstacles_clear(obstacles, formation, poses, goal, trajectory, float(t_final))
    if laws is None:
        laws = formation_laws(formation, formation_layer, forbidden_zones)
    if trajectory_layer is None:
        trajectory_layer = TrajectoryLayer(goal, trajectory, obstacles,
                                           formation_slots(formation, trajectory.obstacle_clearance))
    reference = (fitted_reference(formation, poses) if reference_start is None
                 else _poses(reference_start, "reference_start").astype(float))
    if reference.shape != (3,):
        raise ValueError("reference_start must be one pose (x, y, theta)")

    order = formation.order
    aligner = _alignment_law(trajectory.bound)
    state = np.array([reference] + [poses[v] for v in order])   # reference first, then order
    vehicle_model = trajectory_layer.model                         # (7.6)-(7.8), every vehicle
    h = formation_layer.h
    # the failure rule of run_mpc, and the bounds every reference control is held to
    follower = PlanFollower(trajectory_layer.fallback_law, trajectory_layer.u_min,
                            trajectory_layer.u_max)
    _check_slots_clear(obstacles, formation, reference, trajectory)
    # Sigma of the goal, widened by the solver's tolerance: with a control weight the reference
    # settles on Sigma's boundary (|p| = 0.05 + 1e-7).
    sigma = TargetSet()
    target = TargetSet(radius=sigma.radius + 1e-6, heading=sigma.heading + 1e-6)
    arrival_time = math.inf
    stopped = False
    solves = Recorder("solve_time", "status", "fallback", "source", "clipped")
    samples = Recorder("q", "u_reference", "du", "inside", "online", "lookup", "error", "message",
                       "trajectory_bytes")
    regions: dict = {}  # the region each vehicle's lookup found last, tried first at the next step
    for k in range(steps):
        update = k % trajectory_period == 0      # the trajectory layer acts at j k delta only
        if (update and stop_at_goal and not stopped
                and target.contains(trajectory_layer.to_goal_frame(state[0]))):
            stopped, arrival_time = True, k * trajectory.delta   # it stops the reference in Sigma
        plan_bytes = 0
        if stopped:
            u_reference = np.zeros(2)
            solves.add(solve_time=0.0, status="arrived", fallback=False, source="arrived",
                       clipped=0.0)
        elif update:
            plan = trajectory_layer.solve(k * trajectory.delta, state[0], follower.previous)
            u_reference = follower.control(plan, state[0])
            solves.add(solve_time=plan.solve_time, status=plan.status, fallback=not plan.success,
                       source=follower.source, clipped=follower.clipped)
            if plan.success:    # the whole predicted trajectory, had it been sent instead
                plan_bytes = int(plan.q.nbytes)
        else:                   # between updates: the plan in force, shifted in time
            u_reference = _held_control(follower, state[0])
            solves.add(solve_time=0.0, status="held", fallback=False, source=follower.source,
                       clipped=follower.clipped)
        for step in range(per_step):
            layer, messages = _formation_layer_step(formation, laws, state, u_reference, regions,
                                                    check_online)
            if stopped and align_at_goal:
                layer["du"] = _alignment_controls(formation, state, aligner)
            samples.add(q=state.copy(), u_reference=u_reference,
                        message={v: {item: int(a.nbytes) for item, a in m.items()}
                                 for v, m in messages.items()},
                        trajectory_bytes=plan_bytes if step == 0 else 0, **layer)
            # each vehicle applies the control it received plus its own correction
            controls = np.vstack([u_reference] + [messages[v]["u_trajectory"] + du
                                                  for v, du in zip(order, layer["du"],
                                                                   strict=True)])
            for _ in range(plant_substeps):
                state = rk4_step(lambda x, c=controls: vehicle_model.f(x.T, c.T).T, state,
                                 h / plant_substeps)
        if progress is not None:
            progress(k + 1, steps)
    final_errors = _formation_errors(formation, state[0], dict(zip((formation.reference,) + order,
                                                                    state, strict=True)))
    q_all = np.vstack([samples.array("q"), state[None]])
    t = h * np.arange(len(q_all))
    u_reference = samples.array("u_reference")
    du, inside = samples.array("du"), samples.array("inside", dtype=bool)
    online, lookups = samples.array("online", dtype=float), samples.array("lookup")
    sent = samples.items("message")
    errors = np.concatenate([samples.array("error"), np.array([[final_errors[v] for v in order]])])
    vehicles = {
        vehicle: VehicleRun(
            name=vehicle, t=t, q=q_all[:, i + 1], u_trajectory=u_reference,
            u_formation=du[:, i], u=u_reference + du[:, i], error=errors[:, i],
            inside=inside[:, i], online_difference=online[:, i], lookup_times=lookups[:, i])
        for i, vehicle in enumerate(order)}
    return FormationRun(
        t=t, reference=q_all[:, 0], u_reference=u_reference,
        vehicles={v: vehicles[v] for v in formation.vehicles},
        solve_times=solves.array("solve_time"), statuses=solves.items("status"),
        fallback=solves.array("fallback", dtype=bool), sources=solves.items("source"),
        clipped=solves.array("clipped", dtype=float), laws=laws, formation=formation,
        goal=goal, obstacles=tuple(obstacles), wheel_limit=trajectory.wheel_limit,
        arrival_time=arrival_time, trajectory_period=trajectory_period,
        messages={v: {item: np.array([m[v][item] for m in sent]) for item in sent[0][v]}
                  for v in order} if sent else {v: {} for v in order},
        trajectory_bytes=samples.array("trajectory_bytes", dtype=int))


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


def _alignment_law(bound: float) -> Callable:
    """The trajectory layer's k_aux in wheel speeds for one vehicle, clipped to ``bound``: a
    pose in its target's frame to the vehicle's wheel speeds."""
    law = _kaux_wheels(bound)

    def align(pose):
        return np.clip(law(pose, np), -bound, bound)

    return align


def _alignment_controls(formation: Formation, state, law: Callable) -> np.ndarray:
    """Each vehicle's wheel speeds towards its place next to its parent (see ``align_at_goal``
    of :func:`simulate`); ``state`` holds the reference, then ``formation.order``."""
    poses = dict(zip((formation.reference,) + formation.order, state, strict=True))
    rotation = rotation_matrix(state[0][2])
    controls = []
    for vehicle in formation.order:
        edge = formation.edge(vehicle)
        parent = poses[edge.parent]
        target = np.r_[parent[:2] + rotation @ np.asarray(edge.offset), parent[2]]
        controls.append(law(relative_pose(poses[vehicle], target)))
    return np.array(controls)


def _held_control(follower: PlanFollower, q) -> np.ndarray:
    """Between two updates of the trajectory layer: the next row of the plan in force (one
    more interval since it was accepted), or past its horizon (or without one) the fallback
    law at ``q``; clipped to the bounds like every applied control (``follower`` updated)."""
    follower.since_success += 1
    previous = follower.previous
    if previous is not None and follower.since_success < len(previous.u):
        u, follower.source = previous.u[follower.since_success], "held plan"
    else:
        u, follower.source = follower.fallback_law(q), "fallback"
    return follower.bound(u, f"the {follower.source}'s control")


def _vehicle_error(edge: Edge, pose, message: Mapping) -> np.ndarray:
    """The formation error of one vehicle from its own pose and what it received: the
    reference's pose and, unless its parent is the reference, its parent's pose."""
    reference = message["reference"]
    parent = relative_pose(message["parent"], reference) if "parent" in message else np.zeros(3)
    e = relative_pose(pose, reference) - parent - np.r_[edge.offset, 0.0]
    e[2] = wrap_angle(e[2])
    return e


def _formation_layer_step(formation: Formation, laws: dict, state, u_reference, regions: dict,
                          check_online: bool) -> tuple[dict, dict]:
    """One sample of the formation layer: the message each vehicle receives, and each one's
    error, looked-up correction, whether the error lay in the law's domain, the difference to
    the online QP and the lookup time.

    ``state`` holds the reference and then the vehicles in ``formation.order``; ``regions``
    (updated) the region each vehicle's lookup found last.  A vehicle's message holds the
    arrays it is passed: ``u_trajectory`` (the trajectory layer's control), ``reference``
    (the reference's pose) and ``parent`` (its parent's pose, unless that is the reference).
    """
    order = formation.order
    poses = dict(zip((formation.reference,) + order, state, strict=True))
    rows: dict[str, list] = {"du": [], "inside": [], "online": [], "lookup": [], "error": []}
    messages: dict[str, dict[str, np.ndarray]] = {}
    for vehicle in order:
        edge = formation.edge(vehicle)
        message = {"u_trajectory": u_reference, "reference": poses[formation.reference]}
        if edge.parent != formation.reference:
            message["parent"] = poses[edge.parent]
        messages[vehicle] = message
        e = _vehicle_error(edge, poses[vehicle], message)
        start = time.perf_counter()
        du, ok, regions[vehicle] = laws[vehicle].lookup(e, hint=regions.get(vehicle))
        rows["lookup"].append(time.perf_counter() - start)
        difference = math.nan
        if check_online:
            solution = solve_online(laws[vehicle].qp, e)
            if solution.success and ok:
                difference = float(np.max(np.abs(solution.U[:2] - du)))
        rows["du"].append(du)
        rows["inside"].append(ok)
        rows["online"].append(difference)
        rows["error"].append(e)
    return {name: np.array(values) for name, values in rows.items()}, messages


def transmitted_bytes(run: FormationRun) -> dict:
    """Bytes each vehicle receives per formation-layer sample: the book's scheme against
    sending whole predicted trajectories (Section 7.5.3).

    Counted from what the loop of :func:`simulate` recorded (``FormationRun.messages`` and
    ``FormationRun.trajectory_bytes``, the ``nbytes`` of the arrays it passed), over the samples
    before the trajectory layer stopped the reference (while it steers).  Under the book's
    scheme a vehicle receives the trajectory layer's control and the poses its error needs
    (the reference's, and its parent's unless that is the reference).  With whole trajectories
    it would receive, instead of the control, the layer's predicted trajectory (the states of
    each accepted plan, ``(Np + 1) x 3`` float64, once per update) and the same poses.

    Parameters
    ----------
    run : FormationRun
        A run of :func:`simulate`.

    Returns
    -------
    dict of str to dict of str to float
        Per vehicle: ``"scheme"`` and ``"whole_trajectories"``, the mean bytes per sample under
        each; ``"control"``, ``"poses"`` and ``"trajectory"``, their parts (the control's bytes,
        the poses' bytes, the predicted trajectories' bytes), also means per sample; and
        ``"samples"``, the number of samples counted.

    Raises
    ------
    ValueError
        If ``run`` is not a :class:`FormationRun` with the loop's records, or the trajectory
        layer stopped the reference from the first sample on (nothing was steered).
    """
    if not isinstance(run, FormationRun):
        raise ValueError(f"run must be a FormationRun (from simulate); got {type(run).__name__}")
    steps = len(run.t) - 1
    if (set(run.messages) != set(run.vehicles) or run.trajectory_bytes.shape != (steps,)
            or any(a.shape != (steps,) for m in run.messages.values() for a in m.values())
            or any("u_trajectory" not in m for m in run.messages.values())):
        raise ValueError("run must carry the loop's records of what it passed (messages and "
                         "trajectory_bytes, one entry per sample): a run of simulate")
    steered = run.t[:-1] < run.arrival_time - 1e-9
    if not np.any(steered):
        raise ValueError("run: the trajectory layer stopped the reference at the first sample; "
                         "no sample was steered, so there is nothing to count")
    trajectory = float(np.mean(run.trajectory_bytes[steered]))
    counts = {}
    for vehicle, message in run.messages.items():
        control = float(np.mean(message["u_trajectory"][steered]))
        poses = float(np.mean(sum(a[steered] for item, a in message.items()
                                  if item != "u_trajectory")))
        counts[vehicle] = {"scheme": control + poses, "whole_trajectories": trajectory + poses,
                           "control": control, "poses": poses, "trajectory": trajectory,
                           "samples": int(np.sum(steered))}
    return counts
