"""The formation layer (Section 7.5.2): per vehicle, the constrained LQ problem (7.22)-(7.26) on
the linearised relative model (7.13) discretised by a zero-order hold, solved offline as an
explicit piecewise-affine law (7.27) and applied by lookup within its share (30 %) of the wheel
limits.

The formation error of a vehicle is ``e = z^child - z^parent - (offset, 0)``, the third entry
the heading difference to the parent; the layer's input is the pair of wheel-speed corrections
``(du1, du2)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_are

from .._validate import callable_or_none, positive_integer, positive_number, real_array, real_number
from ..explicit import CondensedQP, PiecewiseAffineLaw, condensed_qp, solve_explicit
from ..lqr import zero_order_hold
from .relative import WHEEL_TO_SPEEDS, linearized_relative_model
from .tree import Edge, Formation

__all__ = [
    "FormationLayerDesign",
    "VehicleLaw",
    "formation_laws",
]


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

    Raises
    ------
    ValueError
        If ``h`` or ``N`` is not positive, ``nominal_speed`` is zero, ``share`` lies outside
        ``(0, 1)``, ``wheel_limit`` is not positive, ``heading_range`` lies outside ``(0,
        pi]``, or ``Q`` is not three non-negative and ``R`` two positive weights.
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

    Raises
    ------
    ValueError
        If ``formation`` is not a :class:`Formation` or ``design`` not a
        :class:`FormationLayerDesign`, ``progress`` is not callable, a forbidden zone is
        malformed or names an unknown vehicle, or the explicit law of a vehicle cannot be
        computed (an infeasible problem).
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
