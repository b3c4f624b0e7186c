"""Seeded studies of the Chapter 6 MPC beyond the thesis (its future work, Section 9.2).

* Obstacles for a single robot: :func:`random_obstacle_scene` draws a start and disc
  obstacles, static and moving, in the robot's way; :func:`obstacle_run` runs the
  point-stabilising MPC among them (:func:`thesislib.unicycle_mpc.stabilize`) and scores the run.
* Obstacles while following a path: :func:`random_path_scene` draws discs, static and
  moving, on the figure eight of Section 6.3.4; :func:`path_obstacle_run` runs the
  path-following MPC among them (:func:`thesislib.pathfollow.follow`) and scores the run.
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
from dataclasses import dataclass

import numpy as np

from .._validate import nonnegative_integer, nonnegative_number, positive_number, real_array, short
from ..feedback import TargetSet, k_aux
from ..geometry import closest_point
from ..models import mismatched_unicycle, unicycle
from ..mpc import MPCResult, SampledDataMPC, run_mpc
from ..obstacles import Disc
from ..ocp import running_cost
from ..pathfollow import Path, PathFollowingMPC, PathFollowingResult, figure_eight, follow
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
