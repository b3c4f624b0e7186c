"""The integrated loop of the two layers (Section 7.5.3): :func:`simulate`, its result
:class:`FormationRun`, what passes between the vehicles (:func:`transmitted_bytes`) and the
placement helpers.

Every vehicle, the reference included, is simulated with the nonlinear model (7.6)-(7.8); each
applies ``u = u_trajectory + du``, the reference vehicle's control from the trajectory layer
(``thesislib.formation.trajectory_layer``) plus its own correction from the formation layer
(``thesislib.formation.formation_layer``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._threads import single_threaded_call
from .._validate import (
    callable_or_none,
    check_prebuilt,
    nonnegative_number,
    positive_integer,
    real_array,
    real_number,
    steps_of,
)
from .._validate import seed as seed_value
from ..explicit import solve_online
from ..feedback import TargetSet
from ..geometry import rotation_matrix, wrap_angle
from ..models import rk4_step
from ..mpc import PlanFollower, Recorder
from ..obstacles import Obstacle, as_obstacles
from .formation_layer import FormationLayerDesign, VehicleLaw, formation_laws
from .relative import _poses, relative_pose
from .trajectory_layer import TrajectoryLayer, TrajectoryLayerDesign, _kaux_wheels, formation_slots
from .tree import Edge, Formation

__all__ = [
    "LoopOptions",
    "VehicleRun",
    "FormationRun",
    "scattered_placement",
    "fitted_reference",
    "simulate",
    "transmitted_bytes",
]


@dataclass(frozen=True)
class LoopOptions:
    """How the loop of :func:`simulate` runs: the options that change the closed loop.

    (What only observes the run, ``check_online`` and ``progress``, stays an argument of
    :func:`simulate`.)

    Parameters
    ----------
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
        ``Tp / delta`` (checked by :func:`simulate`), so that a plan covers the period.
    stop_at_goal : bool, default True
        Once the reference vehicle is in the target set Sigma of the goal (its pose within
        0.05 m and 0.1 rad, to 1e-6) at an update instant of the trajectory layer, the layer
        stops it (zero wheel speeds) instead of solving on; the time is
        ``FormationRun.arrival_time``.
    align_at_goal : bool, default False
        Once the reference has stopped (``stop_at_goal``, which it needs), replace the
        formation layer by a final alignment: each vehicle drives to its place next to its
        parent, ``p_parent + R(theta_ref) offset`` with the parent's heading, by k_aux (6.5) in
        wheel speeds within the trajectory layer's share.  At rest the relative model (7.13)
        cannot correct a lateral error (its ``v_n`` entry vanishes), so without this phase the
        errors left at arrival stay frozen; k_aux stabilises each vehicle to the ball Sigma
        (0.05 m, 0.1 rad) of its place.
    plant_substeps : int, default 10
        RK4 steps of the nonlinear vehicle model per formation-layer interval.

    Raises
    ------
    ValueError
        If ``trajectory_period`` or ``plant_substeps`` is not a positive integer,
        ``stop_at_goal`` or ``align_at_goal`` is not a bool, or ``align_at_goal`` is asked
        without ``stop_at_goal``.

    Examples
    --------
    >>> LoopOptions(trajectory_period=5)
    LoopOptions(trajectory_period=5, stop_at_goal=True, align_at_goal=False, plant_substeps=10)
    """

    trajectory_period: int = 1
    stop_at_goal: bool = True
    align_at_goal: bool = False
    plant_substeps: int = 10

    def __post_init__(self):
        object.__setattr__(self, "trajectory_period",
                           positive_integer(self.trajectory_period, "trajectory_period"))
        object.__setattr__(self, "plant_substeps",
                           positive_integer(self.plant_substeps, "plant_substeps"))
        for name in ("stop_at_goal", "align_at_goal"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False; got {getattr(self, name)!r}")
        if self.align_at_goal and not self.stop_at_goal:
            raise ValueError("align_at_goal needs stop_at_goal: the alignment starts once the "
                             "trajectory layer has stopped the reference at the goal")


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
    obstacles : tuple of Obstacle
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
        return min(float(np.min(o.distance(v.q, v.t)))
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

    Raises
    ------
    ValueError
        If ``formation`` is not a :class:`Formation`, ``heading`` not a finite number,
        ``spread`` or ``heading_spread`` negative, or ``seed`` not a valid seed.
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


def _prebuilt_design(given, built, name: str, prebuilt: str):
    """The design of a prebuilt part of the loop: the one check of "a prebuilt object or the
    options to build it" in this package.  ``given`` (the design argument beside the prebuilt
    object) must be None or equal to the one it was built with."""
    if given is not None:
        check_prebuilt({name: given}, {name: built}, prebuilt)
    return built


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
    _prebuilt_design(design, designs.pop(), "formation_layer", "laws")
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
    _prebuilt_design(design, layer.design, "trajectory", "trajectory_layer")
    if tuple(obstacles) != tuple(layer.obstacles):
        raise ValueError("obstacles contradict the prebuilt trajectory_layer (it was built for "
                         f"{list(layer.obstacles)}): build the layer with these obstacles")
    if obstacles:
        slots = formation_slots(formation, layer.design.obstacle_clearance)
        if layer.slots.shape != slots.shape or not np.allclose(layer.slots, slots):
            raise ValueError("the prebuilt trajectory_layer keeps other slots clear of the "
                             "obstacles than this formation needs (formation_slots)")
    return layer.design


def _check_slots_clear(obstacles, formation, reference, design) -> None:
    """Refuse obstacles inside a slot's clearance at the start: the trajectory layer's
    constraints would be violated from its first prediction on, every solve would fail, and
    the loop could only stop where it stands."""
    rotation = rotation_matrix(reference[2])
    for o in obstacles:
        for index, slot in enumerate(formation_slots(formation, design.obstacle_clearance)):
            place = reference[:2] + rotation @ slot[:2]
            distance = float(o.distance(place, 0.0))
            if distance < slot[2]:
                who = ("the reference vehicle" if index == 0
                       else f"vehicle {formation.vehicles[index - 1]!r}'s place")
                raise ValueError(f"obstacles: {o} is {distance:.3g} m from {who} at the start, "
                                 f"inside the clearance {slot[2]:.3g} m the trajectory layer "
                                 "keeps: move the obstacle or the start")


def _check_obstacles_clear(obstacles, formation, poses, goal, design, t_final: float) -> None:
    """Refuse obstacles that already cover a vehicle's start, or the formation's goal slots at
    any time of the run (exact for the protocol's shapes: ``closest_approach``)."""
    rotation = rotation_matrix(goal[2])
    for o in obstacles:
        for vehicle, pose in poses.items():
            if o.distance(pose[:2], 0.0) <= 0:
                raise ValueError(f"obstacles: {o} covers the start of vehicle {vehicle!r}; move "
                                 "the obstacle or the vehicle")
        for slot in formation_slots(formation, design.obstacle_clearance):
            place = goal[:2] + rotation @ slot[:2]
            if o.closest_approach(place, 0.0, t_final) < slot[2]:
                raise ValueError(f"obstacles: {o} covers the goal of the formation (a vehicle's "
                                 "place at the goal, with its clearance); move the obstacle or "
                                 "the goal")


@single_threaded_call
def simulate(formation: Formation, q0s, goal, t_final: float, *,
             obstacles: Sequence[Obstacle] = (), laws: Mapping | None = None,
             trajectory_layer: TrajectoryLayer | None = None,
             trajectory: TrajectoryLayerDesign | None = None,
             formation_layer: FormationLayerDesign | None = None,
             forbidden_zones: Mapping | None = None, reference_start=None,
             loop: LoopOptions = LoopOptions(), check_online: bool = True,
             progress: Callable | None = None) -> FormationRun:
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
    vehicle. The frequency of update might be relatively low" (``loop.trajectory_period``).

    Parameters
    ----------
    formation : Formation
        The tree of vehicles.
    q0s : mapping or (M, 3) array
        Initial world poses ``(x, y, theta)`` of the vehicles (in ``formation.vehicles`` order
        for an array).
    goal : (3,) array
        Final pose of the reference vehicle.
    t_final : float
        Length of the run (s), a multiple of ``trajectory.delta``.
    obstacles : sequence of Obstacle, default ()
        Any :class:`~thesislib.obstacles.Obstacle` (:func:`~thesislib.obstacles.as_obstacles`):
        discs at rest or at a constant velocity (:class:`~thesislib.obstacles.Disc`),
        rectangles, a shape of your own.  Kept clear of by the trajectory layer: each
        obstacle's constraint on the desired place of every vehicle (:func:`formation_slots`);
        what counts in the end is the vehicles' measured distance to the obstacles,
        :meth:`FormationRun.obstacle_distance`.
    laws, trajectory_layer : optional
        Prebuilt formation laws (:func:`formation_laws`) and trajectory layer, to reuse.  They
        are checked against the arguments beside them: laws computed for another formation,
        another design or other forbidden zones, and a trajectory layer built for another goal,
        design or set of obstacles, are refused with a ``ValueError`` (build them again, or
        leave the contradicting argument out).
    trajectory, formation_layer : designs of the two layers, optional
        The shares must add up to at most one (the wheel limits are respected by construction).
        ``trajectory.delta`` must be a multiple of ``formation_layer.h``.  Default: the
        designs of the prebuilt ``trajectory_layer`` and ``laws``, or the book's defaults.
    forbidden_zones : mapping, optional
        ``{vehicle: (D, d)}`` for (7.26), see :func:`formation_laws`.
    reference_start : (3,) array, optional
        Initial pose of the (fictitious) reference vehicle; default :func:`fitted_reference`.
    loop : LoopOptions, default LoopOptions()
        How the loop runs: the trajectory layer's update period, the stop and the alignment at
        the goal, the plant's RK4 steps (see :class:`LoopOptions`).
    check_online : bool, default True
        Also solve every vehicle's QP online (DAQP) at every step and record the difference.
    progress : callable, optional
        ``progress(k, steps)`` after each trajectory-layer interval.

    Returns
    -------
    FormationRun

    Raises
    ------
    ValueError
        For a malformed argument (``loop.trajectory_period`` longer than the trajectory
        layer's horizon, layers whose shares add up to more than one or whose sampling times
        do not fit), an obstacle that covers a start or the goal or lies within the clearance
        of a slot (:func:`formation_slots`) at the start, or a prebuilt ``laws`` or
        ``trajectory_layer`` that contradicts the arguments beside it.

    Examples
    --------
    Two vehicles side by side, a second of the run (without the online QP check):

    >>> pair = Formation(("A", "B"), (Edge("ref", "A", (0.0, 0.5)), Edge("ref", "B", (0.0, -0.5))))
    >>> run = simulate(pair, {"A": (0.0, 0.6, 0.0), "B": (0.0, -0.5, 0.0)}, (4.0, 0.0, 0.0),
    ...                1.0, trajectory=TrajectoryLayerDesign(jit=False), check_online=False)
    >>> run.t[-1], run.vehicles["A"].q.shape
    (np.float64(1.0), (11, 3))
    >>> bool(abs(run.vehicles["A"].error[-1, 1]) < abs(run.vehicles["A"].error[0, 1]))
    True
    """
    if not isinstance(formation, Formation):
        raise ValueError("formation must be a Formation")
    poses = _initial_poses(formation, q0s)
    goal = real_array(goal, "goal", shape=(3,))
    obstacles = as_obstacles(obstacles)
    if not isinstance(loop, LoopOptions):
        raise ValueError(f"loop must be a LoopOptions; got {loop!r}")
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
    plant_substeps, trajectory_period = loop.plant_substeps, loop.trajectory_period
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
        if (update and loop.stop_at_goal and not stopped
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
            if stopped and loop.align_at_goal:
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
