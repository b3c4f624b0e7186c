"""Seeded studies of the Chapter 6 MPC beyond the thesis (its future work, Section 9.2).

* Obstacles for a single robot: :func:`random_obstacle_scene` draws a start and disc
  obstacles, static and moving, in the robot's way; :func:`obstacle_run` runs the
  point-stabilising MPC among them (:func:`thesislib.unicycle_mpc.stabilize`) and scores the run.
* Obstacles while following a path: :func:`random_path_scene` draws discs, static and
  moving, on the figure eight of Section 6.3.4; :func:`path_obstacle_run` runs the
  path-following MPC among them (:func:`thesislib.pathfollow.follow`) and scores the run.
* Obstacles while tracking a trajectory: :func:`tracking_mpc` is the tracking MPC of Section
  2.3.2's error (2.39) among discs, :func:`track` its closed loop; :func:`random_tracking_scene`
  draws discs, static and moving, across a circle at constant speed and
  :func:`tracking_obstacle_run` runs and scores a scene.
* Robustness: :class:`Perturbation` describes measurement noise, actuator noise, wheel and
  axle errors and a computation delay; :func:`perturbed_run` runs a scheme under one draw of
  it.
* Performance: :func:`best_open_loop_cost` is the optimal open-loop cost from a start, the
  yardstick of a closed loop's cost.

Every random draw comes from a generator the caller passes (spawned per case by
:func:`thesislib.sweep.map`), so a study is reproducible for a fixed seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import (
    check_prebuilt,
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    real_number,
    short,
    steps_of,
)
from ..feedback import TargetSet, k_aux
from ..geometry import closest_point
from ..lqr import sampled_data_lqr
from ..models import KinematicModel, mismatched_unicycle, unicycle, unicycle_exact
from ..mpc import MPCResult, Plan, SampledDataMPC, run_mpc
from ..obstacles import Disc, as_obstacles, disc_constraint, sampled_clearance
from ..ocp import running_cost
from ..pathfollow import Path, PathFollowingMPC, PathFollowingResult, figure_eight, follow
from ..tracking import linearized_error_model, tracking_error
from ..unicycle_mpc import stabilize

__all__ = [
    "ObstacleScene",
    "random_obstacle_scene",
    "ObstacleOutcome",
    "obstacle_run",
    "PathScene",
    "PATH_START",
    "random_path_scene",
    "PathObstacleOutcome",
    "path_obstacle_run",
    "TRACK_REFERENCE",
    "tracking_pair",
    "tracking_mpc",
    "tracking_parameters",
    "disc_clearance",
    "ObstacleTrackingRun",
    "track",
    "TrackingScene",
    "random_tracking_scene",
    "TrackingObstacleOutcome",
    "tracking_obstacle_run",
    "Perturbation",
    "perturbed_run",
    "RunOutcome",
    "open_loop_optimizer",
    "best_open_loop_cost",
]

#: The target set Sigma of Chapter 6 (0.05 m, 0.1 rad).
SIGMA = TargetSet()


@dataclass(frozen=True)
class ObstacleScene:
    """A start and the discs in the robot's way.

    Attributes
    ----------
    q0 : numpy.ndarray, shape (3,)
    obstacles : tuple of Disc
    """

    q0: np.ndarray
    obstacles: tuple


def random_obstacle_scene(rng: np.random.Generator, n_static: int = 2, n_moving: int = 1,
                          start_radius=(1.5, 2.5), radius=(0.15, 0.35),
                          speed=(0.1, 0.3), keep_clear: float = 0.3,
                          t_final: float = 20.0) -> ObstacleScene:
    """Draw a start on an annulus around the goal and discs across the way to it.

    Static discs sit near the straight line from the start to the goal (between 30 % and
    70 % of the way, up to 0.3 m aside); each moving disc crosses that line at its midpoint,
    at right angles, 1 to 4 s after the start, at a speed drawn in ``speed``.  A draw that
    comes within ``keep_clear`` of the start (at t = 0) or of the goal (at any time up to
    ``t_final``) is redrawn.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_static, n_moving : int, default 2 and 1
        Numbers of static and moving discs.
    start_radius : (float, float), default (1.5, 2.5)
        Range of the start's distance to the goal (m).
    radius : (float, float), default (0.15, 0.35)
        Range of the discs' radii (m).
    speed : (float, float), default (0.1, 0.3)
        Range of the moving discs' speeds (m/s).
    keep_clear : float, default 0.3
        Distance (m) every disc keeps from the start and the goal.
    t_final : float, default 20.0
        Length of the run (s) the goal must stay clear for.

    Returns
    -------
    ObstacleScene

    Raises
    ------
    ValueError
        For bad input, or when 1000 draws place no disc clear of the start and the goal.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {short(rng)}")
    n_static = nonnegative_integer(n_static, "n_static")
    n_moving = nonnegative_integer(n_moving, "n_moving")
    keep_clear = nonnegative_number(keep_clear, "keep_clear")
    t_final = positive_number(t_final, "t_final")
    distance = rng.uniform(*start_radius)
    bearing = rng.uniform(-np.pi, np.pi)
    start = distance * np.array([np.cos(bearing), np.sin(bearing)])
    q0 = np.r_[start, rng.uniform(-np.pi, np.pi)]
    along = -start / distance                       # unit vector from the start to the goal
    aside = np.array([-along[1], along[0]])
    discs: list[Disc] = []

    def clear(disc: Disc) -> bool:
        return bool(disc.distance(start, 0.0) > keep_clear
                    and disc.closest_approach((0.0, 0.0), 0.0, t_final) > keep_clear)

    def refuse(kind: str):
        raise ValueError(f"{_SCENE_DRAWS} draws placed no {kind} disc keep_clear={keep_clear} m "
                         f"from the start (at {distance:.3g} m from the goal) and the goal: "
                         "lower keep_clear or the disc radii, or raise start_radius")

    for _ in range(n_static):
        for _ in range(_SCENE_DRAWS):
            centre = (start + rng.uniform(0.3, 0.7) * distance * along
                      + rng.uniform(-0.3, 0.3) * aside)
            disc = Disc(centre, rng.uniform(*radius))
            if clear(disc):
                discs.append(disc)
                break
        else:
            refuse("static")
    for _ in range(n_moving):
        for _ in range(_SCENE_DRAWS):
            crossing, when = start / 2, rng.uniform(1.0, 4.0)
            velocity = rng.choice([-1.0, 1.0]) * rng.uniform(*speed) * aside
            disc = Disc(crossing - when * velocity, rng.uniform(*radius), velocity=velocity)
            if clear(disc):
                discs.append(disc)
                break
        else:
            refuse("moving")
    return ObstacleScene(q0=q0, obstacles=tuple(discs))


#: Draws :func:`random_obstacle_scene` makes for one disc before it gives up.
_SCENE_DRAWS = 1000


@dataclass(frozen=True)
class ObstacleOutcome:
    """What one run among obstacles did.

    Attributes
    ----------
    reached : bool
        Whether the robot entered Sigma (and stayed) before the end.
    time_to_sigma : float
        When (s); ``inf`` if never.
    min_clearance : float
        Smallest distance to an obstacle over the fine plant trajectory (m).
    clearance_certificate : float
        The lower bound at every instant (:class:`~thesislib.mpc.MPCResult`); positive means
        no collision.
    fallback_steps : int
        Steps where the optimiser (and its backup) failed and the loop fell back.
    backup_steps : int
        Steps where the first solver failed and the backup solver was called.
    median_step : float
        Median solve time (s).
    final_distance : float, default math.nan
        Distance of the final position from the goal (m).
    final_clearance : float, default math.inf
        Distance of the final position from the nearest obstacle's boundary (m), the obstacle
        where it is at the end.
    """

    reached: bool
    time_to_sigma: float
    min_clearance: float
    clearance_certificate: float
    fallback_steps: int
    backup_steps: int
    median_step: float
    final_distance: float = math.nan
    final_clearance: float = math.inf

    @property
    def collided(self) -> bool:
        """Whether the certified clearance is not positive."""
        return self.clearance_certificate <= 0


def obstacle_run(scene: ObstacleScene, optimizer: SampledDataMPC,
                 t_final: float = 20.0) -> ObstacleOutcome:
    """Run the point-stabilising MPC among a scene's obstacles and score it.

    Parameters
    ----------
    scene : ObstacleScene
    optimizer : SampledDataMPC
        From :func:`thesislib.unicycle_mpc.stabilizer` with enough ``obstacle_slots`` and a
        ``max_obstacle_speed`` for the scene.
    t_final : float, default 20.0

    Returns
    -------
    ObstacleOutcome

    Raises
    ------
    ValueError
        If ``scene`` is not an :class:`ObstacleScene`; and as
        :func:`thesislib.unicycle_mpc.stabilize` does for a run it refuses (a ``t_final`` or an
        ``optimizer`` it cannot use).
    """
    if not isinstance(scene, ObstacleScene):
        raise ValueError(f"scene must be an ObstacleScene; got {short(scene)}")
    run = stabilize(scene.q0, t_final, obstacles=scene.obstacles, optimizer=optimizer)
    entry = run.first_entry(SIGMA)
    return ObstacleOutcome(
        reached=math.isfinite(entry), time_to_sigma=entry, min_clearance=run.min_clearance,
        clearance_certificate=run.clearance_certificate,
        fallback_steps=int(run.fallback.sum()),
        backup_steps=sum("; " in status for status in run.statuses),
        median_step=float(np.median(run.solve_times)),
        final_distance=float(np.hypot(*run.q[-1, :2])),
        final_clearance=min((float(d.distance(run.q[-1], run.t[-1])) for d in scene.obstacles),
                            default=math.inf))


#: The start of the path-following runs, chapter 6's (m, m, rad).
PATH_START = np.array([0.55, 0.1, 0.0])


@dataclass(frozen=True)
class PathScene:
    """A start and the discs on the way along a path.

    Attributes
    ----------
    q0 : numpy.ndarray, shape (3,)
    obstacles : tuple of Disc
    path : Path
    """

    q0: np.ndarray
    obstacles: tuple
    path: Path


def random_path_scene(rng: np.random.Generator, n_static: int = 1, n_moving: int = 1,
                      radius=(0.06, 0.12), offset: float = 0.05, speed=(0.05, 0.15),
                      window=(3.0, 9.0), nu: float = 3.0, keep_clear: float = 0.3,
                      path: Path | None = None, q0=None) -> PathScene:
    """Draw discs on the way of a reference running along ``path`` (the figure eight).

    The reference starts at the path's closest point ``tau_s`` to ``q0`` and runs at
    ``d tau / dt = nu``.  Each static disc sits at the path point the reference passes at a
    time drawn uniformly in ``window``, moved up to ``offset`` aside (normal to the path); each
    moving disc crosses the path at right angles at the point and the time so drawn, at a
    speed drawn in ``speed``.  A disc within ``keep_clear`` of the start at t = 0 is redrawn.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_static, n_moving : int, default 1 and 1
        Numbers of static and moving discs.
    radius : (float, float), default (0.06, 0.12)
        Range of the radii (m).
    offset : float, default 0.05
        Largest distance (m) of a static disc's centre from the path.
    speed : (float, float), default (0.05, 0.15)
        Range of the moving discs' speeds (m/s).
    window : (float, float), default (3.0, 9.0)
        Range of the times (s) at which the reference passes a disc.
    nu : float, default 3.0
        The reference's path speed.
    keep_clear : float, default 0.3
        Distance (m) every disc keeps from the start at t = 0.
    path : Path, optional
        Default :func:`~thesislib.pathfollow.figure_eight`.
    q0 : array_like, shape (3,), optional
        Default :data:`PATH_START`, chapter 6's start.

    Returns
    -------
    PathScene

    Raises
    ------
    ValueError
        For bad input, or when 1000 draws place no disc clear of the start.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {short(rng)}")
    n_static = nonnegative_integer(n_static, "n_static")
    n_moving = nonnegative_integer(n_moving, "n_moving")
    offset = nonnegative_number(offset, "offset")
    keep_clear = nonnegative_number(keep_clear, "keep_clear")
    nu = positive_number(nu, "nu")
    path = figure_eight() if path is None else path
    if not isinstance(path, Path):
        raise ValueError(f"path must be a thesislib.pathfollow.Path; got {short(path)}")
    q0 = PATH_START.copy() if q0 is None else real_array(q0, "q0", shape=(3,))
    lo, hi = (positive_number(w, "window") for w in window)
    if lo > hi:
        raise ValueError(f"window must be increasing; got {window}")
    tau_s = closest_point(path.point, q0[:2], path.tau_range).tau
    if tau_s + nu * hi > path.tau_range[1]:
        raise ValueError(f"window={window}: the reference leaves the path before {hi} s")

    def draw() -> tuple:
        when = rng.uniform(lo, hi)
        x, y, theta, _, _ = path.reference(np.array([tau_s + nu * when]), nu)
        aside = np.array([-np.sin(theta[0]), np.cos(theta[0])])
        return when, np.array([x[0], y[0]]), aside

    discs: list[Disc] = []
    for kind, count in (("static", n_static), ("moving", n_moving)):
        for _ in range(count):
            for _ in range(_SCENE_DRAWS):
                when, point, aside = draw()
                if kind == "static":
                    disc = Disc(point + rng.uniform(-offset, offset) * aside, rng.uniform(*radius))
                else:
                    velocity = rng.choice([-1.0, 1.0]) * rng.uniform(*speed) * aside
                    disc = Disc(point - when * velocity, rng.uniform(*radius), velocity=velocity)
                if float(disc.distance(q0[:2], 0.0)) > keep_clear:
                    discs.append(disc)
                    break
            else:
                raise ValueError(f"{_SCENE_DRAWS} draws placed no {kind} disc keep_clear="
                                 f"{keep_clear} m from the start; lower keep_clear")
    return PathScene(q0=q0, obstacles=tuple(discs), path=path)


@dataclass(frozen=True)
class PathObstacleOutcome:
    """What one path-following run among discs did, against the same run without them.

    Attributes
    ----------
    min_clearance : float
        Smallest distance (m) to a disc over the fine plant trajectory.
    clearance_certificate : float
        The lower bound at every instant (:class:`~thesislib.pathfollow.PathFollowingResult`).
    fallback_steps : int
        Steps where the QP was infeasible and the loop fell back to the evasive control.
    following : bool
        Whether the robot is back on the path at the end: within ``tolerance`` of it over the
        last ``settle`` seconds, with the reference no more than ``lag`` (in ``tau``) behind the
        unconstrained run's.
    final_distance : float
        Largest distance (m) to the path over the last ``settle`` seconds.
    tau_lag : float
        How far (in ``tau``) the final reference lies behind the unconstrained run's.
    blind_clearance : float
        Smallest distance (m) to a disc of the run whose controller ignores the discs
        (negative: it drives through one).
    bound_excess : float
        How far an applied control lies outside ``|v| <= v_max``, ``|w| <= w_max`` (0 if none).
    """

    min_clearance: float
    clearance_certificate: float
    fallback_steps: int
    following: bool
    final_distance: float
    tau_lag: float
    blind_clearance: float
    bound_excess: float

    @property
    def collided(self) -> bool:
        """Whether the certified clearance is not positive."""
        return self.clearance_certificate <= 0


def path_obstacle_run(scene: PathScene, controller: PathFollowingMPC, t_final: float = 15.0,
                      settle: float = 3.0, tolerance: float = 0.05, lag: float = 3.0,
                      blind: PathFollowingResult | None = None) -> PathObstacleOutcome:
    """Follow a scene's path among its discs, and without them, on the nominal plant; score.

    Parameters
    ----------
    scene : PathScene
    controller : PathFollowingMPC
        At constant speed (no ``speed_bounds``), built for ``scene.path``.
    t_final : float, default 15.0
        Length of the runs (s).
    settle : float, default 3.0
        The final window (s) in which the robot must be back on the path.
    tolerance : float, default 0.05
        Distance (m) to the path that counts as on it.
    lag : float, default 3.0
        How far (in ``tau``; 1 s of the reference at ``nu = 3``) the reference may end behind
        the unconstrained run's.
    blind : PathFollowingResult, optional
        The run without discs from ``scene.q0`` over ``t_final`` on the nominal plant, when
        computed once for many scenes of one start; run here otherwise.

    Returns
    -------
    PathObstacleOutcome

    Raises
    ------
    ValueError
        If ``scene`` is not a :class:`PathScene` or ``controller`` not a
        :class:`~thesislib.pathfollow.PathFollowingMPC`, ``t_final``, ``settle`` or ``tolerance`` is
        not a positive number or ``lag`` not a non-negative one, ``settle > t_final``, or ``blind``
        is not a run from ``scene.q0`` over ``t_final``.
    """
    if not isinstance(scene, PathScene):
        raise ValueError(f"scene must be a PathScene; got {short(scene)}")
    if not isinstance(controller, PathFollowingMPC):
        raise ValueError(f"controller must be a PathFollowingMPC; got {short(controller)}")
    t_final = positive_number(t_final, "t_final")
    settle = positive_number(settle, "settle")
    tolerance = positive_number(tolerance, "tolerance")
    lag = nonnegative_number(lag, "lag")
    if settle > t_final:
        raise ValueError(f"settle={settle} must not exceed t_final={t_final}")
    run = follow(scene.path, scene.q0, t_final, noise=None, controller=controller,
                 obstacles=scene.obstacles)
    if blind is None:
        blind = follow(scene.path, scene.q0, t_final, noise=None, controller=controller)
    elif not (isinstance(blind, PathFollowingResult) and math.isclose(blind.t[-1], t_final)
              and np.allclose(blind.q[0], scene.q0)):
        raise ValueError("blind must be the PathFollowingResult of a run from scene.q0 over "
                         f"t_final={t_final} s")
    assert blind.fine_q is not None and blind.fine_t is not None
    blind_clearance = min((float(np.min(d.distance(blind.fine_q, blind.fine_t)))
                           for d in scene.obstacles), default=math.inf)
    final_distance = float(np.max(run.distance[run.t >= t_final - settle]))
    tau_lag = float(blind.tau[-1] - run.tau[-1])
    excess = float(np.max(np.maximum(np.abs(run.u) - [controller.v_max, controller.w_max], 0.0)))
    return PathObstacleOutcome(
        min_clearance=run.min_clearance, clearance_certificate=run.clearance_certificate,
        fallback_steps=sum(s.startswith("fallback") for s in run.statuses),
        following=bool(final_distance <= tolerance and tau_lag <= lag),
        final_distance=final_distance, tau_lag=tau_lag, blind_clearance=blind_clearance,
        bound_excess=excess)


@dataclass(frozen=True)
class Perturbation:
    """Disturbances of the closed loop, drawn per run.

    Attributes
    ----------
    name : str
    measurement_std : (float, float, float), default (0.0, 0.0, 0.0)
        Standard deviation of white noise on the measured ``(x, y, theta)`` (m, m, rad).
    actuator_std : (float, float), default (0.0, 0.0)
        Standard deviation of white noise on the applied ``(v, w)``, clipped to the bounds.
    wheel_error : float, default 0.0
        Wheel radius and axle length errors are drawn uniformly in ``[-wheel_error,
        wheel_error]`` (relative), once per run (:func:`thesislib.models.mismatched_unicycle`).
    delay : int, default 0
        Computation delay in sampling intervals.

    Raises
    ------
    ValueError
        If ``measurement_std`` is not three or ``actuator_std`` not two finite non-negative numbers,
        ``wheel_error`` is not in ``[0, 1)`` or ``delay`` not a non-negative integer.
    """

    name: str
    measurement_std: tuple = (0.0, 0.0, 0.0)
    actuator_std: tuple = (0.0, 0.0)
    wheel_error: float = 0.0
    delay: int = 0

    def __post_init__(self):
        m = real_array(self.measurement_std, "measurement_std", shape=(3,))
        a = real_array(self.actuator_std, "actuator_std", shape=(2,))
        if np.any(m < 0) or np.any(a < 0):
            raise ValueError("measurement_std and actuator_std must be non-negative")
        object.__setattr__(self, "measurement_std", tuple(m.tolist()))
        object.__setattr__(self, "actuator_std", tuple(a.tolist()))
        wheel = nonnegative_number(self.wheel_error, "wheel_error")
        if wheel >= 1:
            raise ValueError(f"wheel_error must be below 1 (relative); got {wheel}")
        object.__setattr__(self, "wheel_error", wheel)
        object.__setattr__(self, "delay", nonnegative_integer(self.delay, "delay"))


@dataclass(frozen=True)
class RunOutcome:
    """One perturbed closed loop, scored.

    Attributes
    ----------
    reached : bool
        Whether the robot entered Sigma within the run.
    time_to_sigma : float
        First entry into Sigma (s), ``inf`` if never.
    closed_loop_cost : float
        ``int L dt`` over the run.
    distance : numpy.ndarray
        ``|(x, y)|`` at the sampling instants (m).
    settled : bool, default False
        Whether the robot is in Sigma at the end of the run (it may reach Sigma and leave
        it again).
    """

    reached: bool
    time_to_sigma: float
    closed_loop_cost: float
    distance: np.ndarray
    settled: bool = False


def perturbed_run(optimizer, q0, perturbation: Perturbation, rng: np.random.Generator,
                  t_final: float = 15.0) -> RunOutcome:
    """One closed loop of ``optimizer`` from ``q0`` under one draw of ``perturbation``.

    Parameters
    ----------
    optimizer : Optimizer
        The scheme (e.g. :func:`thesislib.unicycle_mpc.stabilizer`, or a
        :class:`~thesislib.mpc.SampledDataMPC` without terminal ingredients) for the unicycle.
    q0 : array_like, shape (3,)
    perturbation : Perturbation
    rng : numpy.random.Generator
        The run's own generator.
    t_final : float, default 15.0

    Returns
    -------
    RunOutcome

    Raises
    ------
    ValueError
        If ``perturbation`` is not a :class:`Perturbation`, ``rng`` not a ``numpy.random.Generator``
        or ``q0`` not three finite numbers.
    """
    if not isinstance(perturbation, Perturbation):
        raise ValueError(f"perturbation must be a Perturbation; got {short(perturbation)}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {short(rng)}")
    q0 = real_array(q0, "q0", shape=(3,))
    p = perturbation
    radius_ratio, axle_ratio = 1.0 + rng.uniform(-p.wheel_error, p.wheel_error, size=2)
    plant = mismatched_unicycle(radius_ratio, axle_ratio) if p.wheel_error else unicycle
    bound_low, bound_high = optimizer.u_min, optimizer.u_max
    measurement = actuation = None
    if any(p.measurement_std):
        def measurement(i, q):
            return q + rng.normal(0.0, p.measurement_std)
    if any(p.actuator_std):
        def actuation(i, u):
            return np.clip(u + rng.normal(0.0, p.actuator_std), bound_low, bound_high)
    run: MPCResult = run_mpc(optimizer, q0, t_final, plant=plant, measurement=measurement,
                             actuation=actuation, delay=p.delay)
    entry = run.first_entry(SIGMA, stay=False)
    return RunOutcome(reached=math.isfinite(entry), time_to_sigma=entry,
                      closed_loop_cost=run.closed_loop_cost,
                      distance=np.hypot(run.q[:, 0], run.q[:, 1]),
                      settled=bool(SIGMA.contains(run.q[-1])))


def open_loop_optimizer(t_final: float = 15.0, delta: float = 0.1) -> SampledDataMPC:
    """The open-loop problem over a whole run, built once: ``min int_0^T L dt`` for the
    unicycle with ``|v|, |w| <= 1``, no terminal ingredients, IPOPT.

    Parameters
    ----------
    t_final : float, default 15.0
        The run's length (s), the horizon.
    delta : float, default 0.1
        Control interval (s), the MPC's sampling time.

    Returns
    -------
    SampledDataMPC

    Raises
    ------
    ValueError
        If ``delta`` is not a positive number or ``t_final`` not a positive multiple of it (as
        :class:`~thesislib.mpc.SampledDataMPC` checks its ``Tp``).
    """
    return SampledDataMPC(unicycle, running_cost, delta=delta, Tp=t_final, u_min=(-1.0, -1.0),
                          u_max=(1.0, 1.0), fallback=k_aux, solver="ipopt", max_iter=1000)


def best_open_loop_cost(q0, optimizer: SampledDataMPC) -> float:
    """The optimal open-loop cost from ``q0`` (:func:`open_loop_optimizer`): a lower bound of
    the cost any controller accumulates over the same time (up to a local optimum).

    Parameters
    ----------
    q0 : array_like, shape (3,)
    optimizer : SampledDataMPC
        From :func:`open_loop_optimizer`.

    Returns
    -------
    float
        NaN if the solver fails.

    Raises
    ------
    ValueError
        If ``q0`` is not three finite numbers.
    """
    plan = optimizer.solve(0.0, real_array(q0, "q0", shape=(3,)))
    return float(plan.cost) if plan.success else math.nan

# ---------------------------------------------------------------------------------------------
# Trajectory tracking among discs (Section 2.3.2 with the obstacles of Section 9.2)
# ---------------------------------------------------------------------------------------------

#: The reference inputs of the tracking study (m/s, rad/s): chapter 2's circle of 2.5 m
#: (``TRACK_V, TRACK_W = 1.0, 0.4``) at half its speed, so that a robot with ``|v| <= 1`` can
#: go round a disc and catch up at up to twice the reference's speed.
TRACK_REFERENCE = (0.5, 0.2)


def _pair_rhs(q, u, ops, v_d, w_d):
    """The unicycle (2.17) and its reference (2.33)-(2.35) at constant inputs, side by side."""
    return [u[0] * ops.cos(q[2]), u[0] * ops.sin(q[2]), u[1],
            v_d * ops.cos(q[5]), v_d * ops.sin(q[5]), w_d]


def tracking_pair(v_d: float, w_d: float) -> KinematicModel:
    """The robot and the reference robot it tracks, as one system with the state ``(q, q_d)``.

    The first three states are the unicycle (2.17) driven by ``(v, w)``; the last three the
    reference (2.33)-(2.35) moving at the constant ``(v_d, w_d)`` (a straight line for
    ``w_d = 0``, a circle of radius ``v_d / w_d`` otherwise).  The reference's pose at a
    sampling instant is part of the measured state, so a cost in the error (2.39) is a cost in
    the state (:class:`~thesislib.mpc.SampledDataMPC`'s running cost takes ``(q, u)`` only).

    Parameters
    ----------
    v_d, w_d : float
        Reference forward speed (m/s) and turn rate (rad/s).

    Returns
    -------
    KinematicModel
        Six states ``(x, y, theta, x_d, y_d, theta_d)``, the headings wrapped; two controls.

    Raises
    ------
    ValueError
        If ``v_d`` or ``w_d`` is not a finite number.

    Examples
    --------
    >>> pair = tracking_pair(0.5, 0.0)
    >>> pair.f([0, 0, 0, 1, 0, 0], [1.0, 0.0]).tolist()
    [1.0, 0.0, 0.0, 0.5, 0.0, 0.0]
    """
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")
    return KinematicModel("unicycle and its reference",
                          ("x", "y", "theta", "x_d", "y_d", "theta_d"), ("v", "w"), _pair_rhs,
                          parameters=(("v_d", v_d), ("w_d", w_d)),
                          equation="(2.17), (2.33)-(2.35)",
                          angles=(2, 5))


def tracking_mpc(v_d: float = 0.5, w_d: float = 0.2,
                 obstacle_slots: int = 0, delta: float = 0.2, Tp: float = 3.0,
                 u_bound: float = 1.0, Q=(1.0, 1.0, 0.2), R=(0.1, 0.1),
                 allowance: float = 0.02, solver: str = "fatrop",
                 jit: bool | None = None) -> SampledDataMPC:
    """The trajectory-tracking MPC of the unicycle, with room for disc obstacles, built once.

    The running cost is ``e' Q e + u~' R u~`` on the tracking error (2.39),
    ``e = tracking_error(q, q_d)``, and the inputs of (2.43), ``u~ = (v_d cos e3 - v,
    w_d - w)``, which vanish on the reference; the terminal cost ``e' Pi e`` is the cost to go
    of the sampled-data LQR of the linearised error model (2.44) with the same weights
    (:func:`thesislib.lqr.sampled_data_lqr`).  The prediction model is :func:`tracking_pair`:
    the reference's pose at the solve's time is part of the measured state.

    Each of the ``obstacle_slots`` holds a disc (:func:`tracking_parameters`), a constraint at
    every predicted sampling instant: :meth:`thesislib.obstacles.Disc.constraint` of the disc
    where it will be at that instant (the solve's time plus ``k delta``), with the clearance
    ``m_j = (u_bound + s_j) delta / 2 + allowance`` (within half an interval of a sampling
    instant the robot and a disc of speed ``s_j`` close in by at most ``(u_bound + s_j)
    delta / 2``).  The discs are parameters of the problem, so one optimiser (compiled once)
    serves every scene.  With slots the fallback (past the last accepted plan) brakes to a
    stop; without, it is the sampled-data LQR feedback of (2.43), clipped to the bounds.

    Parameters
    ----------
    v_d : float, default 0.5
        The reference's constant forward speed (m/s), not zero ((2.44) is not stabilisable for
        a reference at rest); the default is :data:`TRACK_REFERENCE`'s.
    w_d : float, default 0.2
        The reference's constant turn rate (rad/s); the default is :data:`TRACK_REFERENCE`'s.
    obstacle_slots : int, default 0
        How many discs the problem has room for.
    delta : float, default 0.2
        Sampling time (s): twice chapter 6's, so that the horizon holds a detour in 15
        intervals.
    Tp : float, default 3.0
        Prediction horizon (s), a multiple of ``delta``: long enough to see past a disc (with
        a horizon that does not, the robot stops in front of it).
    u_bound : float, default 1.0
        ``|v|, |w| <= u_bound``.
    Q : (float, float, float), default (1.0, 1.0, 0.2)
        Weights of ``e1^2, e2^2, e3^2``, positive.
    R : (float, float), default (0.1, 0.1)
        Weights of ``u~1^2, u~2^2``, positive.
    allowance : float, default 0.02
        What a disc's clearance adds (m) to the between-samples bound, for the difference
        between the optimiser's integrator and the plant.
    solver : {"fatrop", "ipopt", "sqp", "rti"}, default "fatrop"
        See :class:`~thesislib.mpc.SampledDataMPC`.
    jit : bool or None, default None
        Compile the problem (``None``: when a C compiler is found); see
        :class:`~thesislib.mpc.SampledDataMPC`.

    Returns
    -------
    SampledDataMPC
        With ``build_options`` recording the arguments.

    Raises
    ------
    ValueError
        For a bad option or ``v_d = 0``.

    Examples
    --------
    >>> from thesislib.mpc import run_mpc
    >>> controller = tracking_mpc(0.5, 0.2, jit=False)
    >>> run = run_mpc(controller, [0.2, -0.2, 0.3, 0.0, 0.0, 0.0], 8.0)
    >>> bool(np.linalg.norm(tracking_error(run.q[-1, :3], run.q[-1, 3:])) < 0.01)
    True
    """
    v_d, w_d = real_number(v_d, "v_d"), real_number(w_d, "w_d")
    if v_d == 0:
        raise ValueError("v_d must not be zero: the linearised error model (2.44) of a reference "
                         "at rest is not stabilisable (it needs v_d != 0; Lemma 14 assumes both "
                         "v_d and w_d non-zero)")
    slots = nonnegative_integer(obstacle_slots, "obstacle_slots")
    delta, u_bound = positive_number(delta, "delta"), positive_number(u_bound, "u_bound")
    allowance = nonnegative_number(allowance, "allowance")
    Q = real_array(Q, "Q", shape=(3,))
    R = real_array(R, "R", shape=(2,))
    if np.any(Q <= 0) or np.any(R <= 0):
        raise ValueError(f"Q and R must hold positive weights; got Q={Q.tolist()}, R={R.tolist()}")
    A, B = linearized_error_model(v_d, w_d)
    K, Pi, _ = sampled_data_lqr(A, B, np.diag(Q), np.diag(R), delta)

    def cost(q, u, ops):
        e = tracking_error(q[:3], q[3:6], ops)
        u1, u2 = v_d * ops.cos(e[2]) - u[0], w_d - u[1]
        return Q[0] * e[0] ** 2 + Q[1] * e[1] ** 2 + Q[2] * e[2] ** 2 + R[0] * u1**2 + R[1] * u2**2

    def terminal_cost(q, ops):
        e = tracking_error(q[:3], q[3:6], ops)
        return sum(Pi[i, j] * e[i] * e[j] for i in range(3) for j in range(3))

    def keep_clear(q, t, p, ops):
        rows = []
        for j in range(slots):
            slot = p[_SLOT * j: _SLOT * (j + 1)]
            rows.append(disc_constraint(slot[:5], q[:2], t, slot[5], ops))
        return rows

    def linear_feedback(q):
        e = tracking_error(q[:3], q[3:6])
        u1, u2 = -K @ e
        return np.array([v_d * np.cos(e[2]) - u1, w_d - u2])

    def brake(q):
        return np.zeros(2)

    optimizer = SampledDataMPC(
        tracking_pair(v_d, w_d), cost, delta=delta, Tp=Tp, terminal_cost=terminal_cost,
        fallback=brake if slots else linear_feedback, u_min=(-u_bound, -u_bound),
        u_max=(u_bound, u_bound), timed_constraint=keep_clear if slots else None,
        n_parameters=_SLOT * slots, solver=solver, jit=jit)
    # recorded as stabilizer records its own, so that track can check options given beside it
    optimizer.build_options = {  # type: ignore[attr-defined]
        "v_d": v_d, "w_d": w_d, "obstacle_slots": slots, "delta": delta, "Tp": float(Tp),
        "u_bound": u_bound, "Q": tuple(Q.tolist()), "R": tuple(R.tolist()),
        "allowance": allowance, "solver": solver, "jit": optimizer.compiled}
    return optimizer


#: Parameters per obstacle slot of :func:`tracking_mpc`: centre (2), velocity (2), radius and
#: the clearance kept from it.
_SLOT = 6


def tracking_parameters(optimizer: SampledDataMPC, obstacles=()) -> np.ndarray:
    """The parameter vector of a :func:`tracking_mpc` optimiser's obstacle slots for discs.

    Slot ``j`` holds ``(cx, cy, vx, vy, radius, m_j)`` with the clearance
    ``m_j = (u_bound + speed) delta / 2 + allowance``; an unused slot holds a point at
    (100, 100) m with no clearance, whose constraint ``-|p - c|^2 <= 0`` never binds.

    Parameters
    ----------
    optimizer : SampledDataMPC
        From :func:`tracking_mpc`.
    obstacles : Disc or sequence of Disc, default ()
        At most ``obstacle_slots`` discs.

    Returns
    -------
    numpy.ndarray, shape (6 obstacle_slots,)

    Raises
    ------
    ValueError
        If ``optimizer`` does not come from :func:`tracking_mpc`, an obstacle is not a Disc, or
        there are more discs than slots.
    """
    built = _tracking_options(optimizer)
    discs = as_obstacles(obstacles, "obstacles", kinds=(Disc,))
    slots = built["obstacle_slots"]
    if len(discs) > slots:
        raise ValueError(f"obstacles: {len(discs)} discs, but the optimizer has {slots} obstacle "
                         f"slots; build it with tracking_mpc(obstacle_slots={len(discs)})")
    rows = [(*d.parameters(), disc_clearance(optimizer, d)) for d in discs]
    rows += [(_FAR, _FAR, 0.0, 0.0, 0.0, 0.0)] * (slots - len(discs))
    return np.array(rows, dtype=float).reshape(_SLOT * slots)


#: Where an unused obstacle slot's point sits (m): far from the scenes, near enough that its
#: constraint stays well scaled.
_FAR = 100.0


def disc_clearance(optimizer: SampledDataMPC, disc: Disc) -> float:
    """The clearance (m) a :func:`tracking_mpc` optimiser keeps from a disc at the sampling
    instants: ``(u_bound + disc.speed) delta / 2 + allowance``.

    Parameters
    ----------
    optimizer : SampledDataMPC
        From :func:`tracking_mpc`.
    disc : Disc

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``optimizer`` does not come from :func:`tracking_mpc` or ``disc`` is not a Disc.
    """
    built = _tracking_options(optimizer)
    if not isinstance(disc, Disc):
        raise ValueError(f"disc must be an obstacles.Disc; got {short(disc)}")
    return (built["u_bound"] + disc.speed) * built["delta"] / 2 + built["allowance"]


def _tracking_options(optimizer) -> dict:
    built = getattr(optimizer, "build_options", None)
    if not isinstance(optimizer, SampledDataMPC) or not isinstance(built, dict) or (
            "obstacle_slots" not in built or "v_d" not in built):
        raise ValueError(f"optimizer must come from tracking_mpc; got {short(optimizer)}")
    return built


class _SceneTracker:
    """A :func:`tracking_mpc` optimiser bound to one scene's discs for one run (the Optimizer
    protocol of :func:`~thesislib.mpc.run_mpc`)."""

    def __init__(self, optimizer: SampledDataMPC, parameters: np.ndarray):
        self._optimizer, self._parameters = optimizer, parameters
        self.delta, self.model = optimizer.delta, optimizer.model
        self.fallback_law, self.running_cost = optimizer.fallback_law, optimizer.running_cost
        self.u_min, self.u_max = optimizer.u_min, optimizer.u_max

    def solve(self, t: float, q, previous: Plan | None) -> Plan:
        return self._optimizer.solve(t, q, previous, parameters=self._parameters)


@dataclass(frozen=True)
class ObstacleTrackingRun:
    """A closed loop of :func:`track`: the robot tracking its reference among discs.

    Attributes
    ----------
    t : numpy.ndarray, shape (K + 1,)
        Sampling instants (s).
    q, q_d : numpy.ndarray, shape (K + 1, 3)
        Robot and reference poses at the sampling instants.
    e : numpy.ndarray, shape (K + 1, 3)
        Tracking error (2.39).
    u : numpy.ndarray, shape (K, 2)
        Applied ``(v, w)``.
    fine_t : numpy.ndarray, shape (F,)
        The plant simulation's instants (s).
    fine_q, fine_q_d : numpy.ndarray, shape (F, 3)
        Robot and reference on them.
    obstacles : tuple of Disc
    margins : tuple of float
        The clearance (m) the optimiser keeps from each disc at the sampling instants.
    min_clearance : float
        Smallest distance (m) from the robot to a disc's boundary over the fine trajectory,
        each disc where it is at that instant; ``inf`` without discs.
    clearance_certificate : float
        A lower bound of the clearance at every instant: over each fine step, the nearer end's
        clearance less half the largest relative displacement in it (the applied ``|v|``, the
        robot's planar speed, plus the disc's speed, times the step).  Positive: no contact.
    fallback_steps : int
        Steps where the optimiser (and its backup) failed.
    bound_excess : float
        How far an applied control lies outside ``|v|, |w| <= u_bound`` (0 if none).
    mpc : MPCResult
        The closed loop of :func:`thesislib.mpc.run_mpc` on the state ``(q, q_d)``.
    """

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    e: np.ndarray
    u: np.ndarray
    fine_t: np.ndarray = field(repr=False)
    fine_q: np.ndarray = field(repr=False)
    fine_q_d: np.ndarray = field(repr=False)
    obstacles: tuple
    margins: tuple
    min_clearance: float
    clearance_certificate: float
    fallback_steps: int
    bound_excess: float
    mpc: MPCResult = field(repr=False)

    @property
    def collided(self) -> bool:
        """Whether the certified clearance is not positive."""
        return self.clearance_certificate <= 0


def track(q0, t_final: float = 10.0, q_d0=(0.0, 0.0, 0.0), obstacles=None,
          optimizer: SampledDataMPC | None = None, plant_substeps: int = 10,
          **options) -> ObstacleTrackingRun:
    """Track the reference of Section 2.3.2 by MPC among disc obstacles (Section 9.2).

    The robot starts at ``q0``, the reference at ``q_d0`` and moves at the optimiser's
    constant ``(v_d, w_d)``; the loop is :func:`thesislib.mpc.run_mpc` on
    :func:`tracking_pair`, the plant simulated by ``plant_substeps`` RK4 steps per interval.
    The obstacles are checked as :func:`~thesislib.unicycle_mpc.stabilize` checks them:
    discs only, no more than a prebuilt optimiser's slots, options beside it that it was built
    with, and a disc that covers the start (with its clearance) refused.  A disc that covers
    the *reference* at some time is accepted: the robot must leave the reference and come back
    to it.  (:func:`~thesislib.unicycle_mpc.stabilize` refuses a disc that comes near the goal,
    which could then not be reached safely; a reference that runs through a disc is what
    tracking among obstacles is about.)

    Parameters
    ----------
    q0 : array_like, shape (3,)
        Initial robot pose ``(x, y, theta)``.
    t_final : float, default 10.0
        Length of the run (s), a multiple of the sampling time.
    q_d0 : array_like, shape (3,), default (0, 0, 0)
        The reference's pose at ``t = 0``.
    obstacles : Disc or sequence of Disc, optional
        The discs, at rest or at constant velocity, known to the controller.
    optimizer : SampledDataMPC, optional
        From :func:`tracking_mpc`, built once for many runs; built here from ``options`` with
        a slot per disc otherwise.
    plant_substeps : int, default 10
        RK4 steps per sampling interval of the plant simulation.
    **options
        The options of :func:`tracking_mpc` (``v_d``, ``w_d``, ``delta``, ``Tp``, ...); beside
        an ``optimizer``, an option must equal what it was built with.

    Returns
    -------
    ObstacleTrackingRun

    Raises
    ------
    ValueError
        For a bad pose or option, an unknown option or one that contradicts the prebuilt
        ``optimizer``, an optimiser not from :func:`tracking_mpc` or with fewer slots than
        discs, an obstacle that is not a Disc, or a disc that covers the start with its
        clearance.

    Examples
    --------
    >>> run = track([0.0, 0.0, 0.0], 6.0, obstacles=[Disc((1.2, 0.15), 0.15)], jit=False)
    >>> run.collided, bool(run.min_clearance > 0.05)
    (False, True)
    """
    q0 = unicycle.wrap(real_array(q0, "q0", shape=(3,)))
    q_d0 = unicycle.wrap(real_array(q_d0, "q_d0", shape=(3,)))
    if "obstacle_slots" in options:
        raise ValueError("obstacle_slots is set by track from the obstacles given (one slot "
                         "each); pass a prebuilt optimizer for more slots")
    unknown = set(options) - set(_TRACKING_OPTIONS)
    if unknown:
        raise ValueError(f"unknown options {sorted(unknown)}; track takes the options of "
                         f"tracking_mpc: {', '.join(_TRACKING_OPTIONS)}")
    discs = () if obstacles is None else as_obstacles(obstacles, "obstacles", kinds=(Disc,))
    if optimizer is None:
        optimizer = tracking_mpc(obstacle_slots=len(discs), **options)
    else:
        check_prebuilt({name: value for name, value in options.items() if value is not None},
                       _tracking_options(optimizer), "optimizer")
    parameters = tracking_parameters(optimizer, discs)
    plant_substeps = positive_integer(plant_substeps, "plant_substeps")
    steps_of(t_final, optimizer.delta, "t_final", "delta")
    margins = tuple(disc_clearance(optimizer, d) for d in discs)
    for disc, margin in zip(discs, margins, strict=True):
        if disc.distance(q0[:2], 0.0) <= margin:
            raise ValueError(f"obstacles: {disc} covers the start {q0[:2].tolist()} (with the "
                             f"clearance {margin:.3g} m); move the obstacle or the start")
    loop = _SceneTracker(optimizer, parameters) if parameters.size else optimizer
    run = run_mpc(loop, np.r_[q0, q_d0], t_final, plant_substeps=plant_substeps)
    assert run.fine_q is not None and run.fine_t is not None
    fine_q, fine_t = run.fine_q[:, :3], run.fine_t
    if discs:
        speed = np.repeat(np.abs(run.u[:, 0]), plant_substeps)    # the unicycle's planar speed
        least, certificate = sampled_clearance(discs, fine_q, fine_t, speed,
                                               optimizer.delta / plant_substeps)
    else:
        least = certificate = math.inf
    return ObstacleTrackingRun(
        t=run.t, q=run.q[:, :3], q_d=run.q[:, 3:], e=tracking_error(run.q[:, :3], run.q[:, 3:]),
        u=run.u, fine_t=fine_t, fine_q=fine_q, fine_q_d=run.fine_q[:, 3:], obstacles=discs,
        margins=margins, min_clearance=least, clearance_certificate=certificate,
        fallback_steps=int(run.fallback.sum()), bound_excess=run.bound_excess, mpc=run)


#: The options of :func:`tracking_mpc` that :func:`track` passes on.
_TRACKING_OPTIONS = ("v_d", "w_d", "obstacle_slots", "delta", "Tp", "u_bound", "Q", "R",
                     "allowance", "solver", "jit")


@dataclass(frozen=True)
class TrackingScene:
    """A start, a reference and the discs in its way.

    Attributes
    ----------
    q0, q_d0 : numpy.ndarray, shape (3,)
        Robot and reference poses at ``t = 0``.
    v_d, w_d : float
        The reference's constant inputs.
    obstacles : tuple of Disc
    """

    q0: np.ndarray
    q_d0: np.ndarray
    v_d: float
    w_d: float
    obstacles: tuple


def random_tracking_scene(rng: np.random.Generator, n_static: int = 1, n_moving: int = 1,
                          radius=(0.1, 0.2), offset: float = 0.05, speed=(0.1, 0.3),
                          window=(2.0, 5.0), keep_clear: float = 0.3,
                          reference=TRACK_REFERENCE, q0=None, q_d0=(0.0, 0.0, 0.0)
                          ) -> TrackingScene:
    """Draw discs across a reference trajectory at constant ``(v_d, w_d)``.

    Each static disc sits where the reference is at a time drawn uniformly in ``window``,
    moved up to ``offset`` aside (normal to the reference's heading); each moving disc crosses
    the reference at right angles at the point and the time so drawn, at a speed drawn in
    ``speed``.  So every disc covers the reference at some time.  A disc within
    ``keep_clear`` of the start at ``t = 0`` is redrawn.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_static, n_moving : int, default 1 and 1
        Numbers of static and moving discs.
    radius : (float, float), default (0.1, 0.2)
        Range of the radii (m).
    offset : float, default 0.05
        Largest distance (m) of a static disc's centre from the reference.
    speed : (float, float), default (0.1, 0.3)
        Range of the moving discs' speeds (m/s).
    window : (float, float), default (2.0, 5.0)
        Range of the times (s) at which the reference meets a disc.
    keep_clear : float, default 0.3
        Distance (m) every disc keeps from the start at ``t = 0``.
    reference : (float, float), default TRACK_REFERENCE
        ``(v_d, w_d)``.
    q0 : array_like, shape (3,), optional
        The robot's start; default ``q_d0`` (on the reference).
    q_d0 : array_like, shape (3,), default (0, 0, 0)
        The reference's pose at ``t = 0``.

    Returns
    -------
    TrackingScene

    Raises
    ------
    ValueError
        For bad input, or when 1000 draws place no disc clear of the start.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {short(rng)}")
    n_static = nonnegative_integer(n_static, "n_static")
    n_moving = nonnegative_integer(n_moving, "n_moving")
    offset = nonnegative_number(offset, "offset")
    keep_clear = nonnegative_number(keep_clear, "keep_clear")
    v_d, w_d = real_array(reference, "reference", shape=(2,)).tolist()
    q_d0 = unicycle.wrap(real_array(q_d0, "q_d0", shape=(3,)))
    q0 = q_d0.copy() if q0 is None else unicycle.wrap(real_array(q0, "q0", shape=(3,)))
    r_lo, r_hi = (positive_number(r, "radius") for r in radius)
    s_lo, s_hi = (positive_number(s, "speed") for s in speed)
    lo, hi = (positive_number(w, "window") for w in window)
    for name, (a, b) in (("radius", (r_lo, r_hi)), ("speed", (s_lo, s_hi)), ("window", (lo, hi))):
        if a > b:
            raise ValueError(f"{name} must be an increasing pair; got ({a}, {b})")
    discs: list[Disc] = []
    for kind, count in (("static", n_static), ("moving", n_moving)):
        for _ in range(count):
            for _ in range(_SCENE_DRAWS):
                when = rng.uniform(lo, hi)
                x, y, theta = unicycle_exact(q_d0, v_d, w_d, [when])[0]
                aside = np.array([-np.sin(theta), np.cos(theta)])
                if kind == "static":
                    disc = Disc((x, y) + rng.uniform(-offset, offset) * aside,
                                rng.uniform(r_lo, r_hi))
                else:
                    velocity = rng.choice([-1.0, 1.0]) * rng.uniform(s_lo, s_hi) * aside
                    disc = Disc((x, y) - when * velocity, rng.uniform(r_lo, r_hi),
                                velocity=velocity)
                if float(disc.distance(q0[:2], 0.0)) > keep_clear:
                    discs.append(disc)
                    break
            else:
                raise ValueError(f"{_SCENE_DRAWS} draws placed no {kind} disc keep_clear="
                                 f"{keep_clear} m from the start; lower keep_clear")
    return TrackingScene(q0=q0, q_d0=q_d0, v_d=float(v_d), w_d=float(w_d),
                         obstacles=tuple(discs))


@dataclass(frozen=True)
class TrackingObstacleOutcome:
    """What one tracking run among discs did, against the same run blind to them.

    Attributes
    ----------
    min_clearance : float
        Smallest distance (m) to a disc over the fine plant trajectory.
    clearance_certificate : float
        The lower bound at every instant (:class:`ObstacleTrackingRun`).
    blind_clearance : float
        Smallest distance (m) to a disc of the run whose controller ignores the discs
        (negative: it drives through one).
    fallback_steps : int
        Steps where the optimiser failed and the loop fell back.
    largest_error : float
        Largest position error ``|(e1, e2)|`` (m) over the run: how far the robot left the
        reference.
    final_error : float
        Largest position error (m) over the last ``settle`` seconds.
    back : bool
        Whether the robot is back on the reference at the end: position error within
        ``tolerance`` and heading error within ``heading_tolerance`` over the last ``settle``
        seconds.
    passed : float
        When (s) the obstacles are passed: the last instant at which the reference itself is
        within a disc's margin (a robot on the reference would break a constraint).
    recovery_time : float
        From ``passed`` to the first sampling instant from which the error stays within the
        tolerances to the end (s); 0 when that instant comes before ``passed``, ``inf`` if it
        never comes.
    bound_excess : float
        How far an applied control lies outside the bounds (0 if none).
    """

    min_clearance: float
    clearance_certificate: float
    blind_clearance: float
    fallback_steps: int
    largest_error: float
    final_error: float
    back: bool
    passed: float
    recovery_time: float
    bound_excess: float

    @property
    def collided(self) -> bool:
        """Whether the certified clearance is not positive."""
        return self.clearance_certificate <= 0


def tracking_obstacle_run(scene: TrackingScene, optimizer: SampledDataMPC,
                          t_final: float = 10.0, settle: float = 2.0, tolerance: float = 0.05,
                          heading_tolerance: float = 0.1,
                          blind: ObstacleTrackingRun | None = None) -> TrackingObstacleOutcome:
    """Track a scene's reference among its discs (:func:`track`), and blind to them; score.

    Parameters
    ----------
    scene : TrackingScene
    optimizer : SampledDataMPC
        From :func:`tracking_mpc`, for the scene's reference, with a slot per disc.
    t_final : float, default 10.0
        Length of the runs (s).
    settle : float, default 2.0
        The final window (s) in which the robot must be back on the reference.
    tolerance : float, default 0.05
        Position error (m) that counts as on the reference.
    heading_tolerance : float, default 0.1
        Heading error (rad) that counts as on the reference.
    blind : ObstacleTrackingRun, optional
        The run without discs from ``scene.q0`` along the scene's reference over ``t_final``
        (the same optimiser), when computed once for many scenes of one start; run here
        otherwise.

    Returns
    -------
    TrackingObstacleOutcome

    Raises
    ------
    ValueError
        For bad input, an optimiser for another reference, or a ``blind`` run of another
        start, reference or length.
    """
    if not isinstance(scene, TrackingScene):
        raise ValueError(f"scene must be a TrackingScene; got {short(scene)}")
    built = _tracking_options(optimizer)
    if (built["v_d"], built["w_d"]) != (scene.v_d, scene.w_d):
        raise ValueError(f"optimizer tracks (v_d, w_d) = ({built['v_d']}, {built['w_d']}), the "
                         f"scene's reference ({scene.v_d}, {scene.w_d}); build it for the scene")
    t_final = positive_number(t_final, "t_final")
    settle = positive_number(settle, "settle")
    tolerance = positive_number(tolerance, "tolerance")
    heading_tolerance = positive_number(heading_tolerance, "heading_tolerance")
    if settle > t_final:
        raise ValueError(f"settle={settle} must not exceed t_final={t_final}")
    run = track(scene.q0, t_final, scene.q_d0, obstacles=scene.obstacles, optimizer=optimizer)
    if blind is None:
        blind = track(scene.q0, t_final, scene.q_d0, optimizer=optimizer)
    elif not (isinstance(blind, ObstacleTrackingRun) and blind.t.shape == run.t.shape
              and np.allclose(blind.q[0], scene.q0) and np.allclose(blind.q_d, run.q_d)):
        raise ValueError("blind must be the ObstacleTrackingRun of a run from scene.q0 along the "
                         f"scene's reference over t_final={t_final} s")
    blind_clearance = min((float(np.min(d.distance(blind.fine_q, blind.fine_t)))
                           for d in scene.obstacles), default=math.inf)
    distance = np.hypot(run.e[:, 0], run.e[:, 1])
    within = (distance <= tolerance) & (np.abs(run.e[:, 2]) <= heading_tolerance)
    covered = np.zeros(run.fine_t.shape, dtype=bool)
    for disc, margin in zip(run.obstacles, run.margins, strict=True):
        covered |= disc.distance(run.fine_q_d, run.fine_t) <= margin
    passed = float(run.fine_t[np.flatnonzero(covered)[-1]]) if covered.any() else 0.0
    outside = np.flatnonzero(~within)
    since = 0 if outside.size == 0 else outside[-1] + 1
    recovery = max(float(run.t[since]) - passed, 0.0) if since < len(run.t) else math.inf
    final = run.t >= run.t[-1] - settle - 1e-9
    return TrackingObstacleOutcome(
        min_clearance=run.min_clearance, clearance_certificate=run.clearance_certificate,
        blind_clearance=blind_clearance, fallback_steps=run.fallback_steps,
        largest_error=float(distance.max()), final_error=float(distance[final].max()),
        back=bool(within[final].all()), passed=passed, recovery_time=recovery,
        bound_excess=run.bound_excess)
