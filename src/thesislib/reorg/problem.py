"""The reorganisation problem: its solution, its instance and the conflicts of its moves.

:class:`Reorganization` is what every solver of ``thesislib.reorg.solvers`` returns, with
its :class:`ReorgStatus`; ``OBJECTIVES`` are the criteria of Section 8.2.  The private
``_Instance`` holds one problem as the solvers see it: the paths and lengths of every
(vehicle, target) pair (detours around obstacles built once) and, with a separation, the
pairs of moves (vehicle, target, speed) that come closer than it.  :func:`random_instance`
draws seeded problems; :func:`dp_state_estimate` bounds the dynamic programme's work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .._validate import (
    nonnegative_integer,
    nonnegative_number,
    positive_integer,
    positive_number,
    real_array,
    short,
)
from ..geometry import Piece
from ..obstacles import Rectangle
from .paths import (
    Motion,
    _bounding_box,
    _box_bounds,
    _obstacles,
    _path_pieces,
    _representable,
    _segments_meeting,
    closest_approach,
    straight_closest_approaches,
)

__all__ = [
    "OBJECTIVES",
    "ReorgStatus",
    "Reorganization",
    "random_instance",
    "MAX_STATES",
    "dp_state_estimate",
]


#: The criteria of Section 8.2 (p. 137-138): the largest travel time (the thesis' choice), the
#: total travel time and the total distance.
OBJECTIVES = ("max_time", "total_time", "total_distance")


class ReorgStatus(StrEnum):
    """The status of a :class:`Reorganization`."""

    OPTIMAL = "optimal"         #: proven optimal (exact methods, or the DP without separation)
    FEASIBLE = "feasible"       #: collision-free, not proven optimal (the DP with separation)
    INFEASIBLE = "infeasible"   #: no solution found (by an exact method: none exists)


@dataclass(frozen=True)
class Reorganization:
    """Solution of the reorganisation problem, the result of :func:`reorganize`.

    Attributes
    ----------
    assignment : tuple of int
        ``assignment[i]`` is the 0-based index of vehicle ``i``'s target.
    speeds : tuple of float
        ``speeds[i]`` is its speed.
    time : float
        The value of the objective it minimised (``objective``): the largest travel time (s),
        the total travel time (s) or the total distance (m); ``inf`` when infeasible.
    paths : tuple of Motion
        The motions.
    states_visited : int
        Work done: DP states, candidate solutions (exhaustive), search nodes (branch and
        bound), matchings and assignments solved (assignment) or branch-and-bound nodes of
        HiGHS (MILP).
    status : ReorgStatus
        "optimal" (exact methods, or the DP without separation), "feasible" (the DP with
        separation, a branch and bound stopped at its node limit, or a MILP stopped at its time
        limit) or "infeasible".
    method : str
        The method that produced it.
    gap : float or None
        Relative optimality gap: 0 for a proven optimum, the MILP solver's gap when it stopped
        at its time limit, None where no bound is known (the DP with separation).
    objective : str, default "max_time"
        The criterion of Section 8.2 it minimised, one of ``OBJECTIVES``.

    Raises
    ------
    ValueError
        If ``status`` is not a :class:`ReorgStatus` value or ``objective`` is not one of
        ``OBJECTIVES``.
    """

    assignment: tuple
    speeds: tuple
    time: float
    paths: tuple
    states_visited: int
    status: ReorgStatus
    method: str
    gap: float | None = None
    objective: str = "max_time"

    def __post_init__(self):
        object.__setattr__(self, "status", ReorgStatus(self.status))
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(self.objective)}")

    @property
    def feasible(self) -> bool:
        """Whether a solution was found."""
        return self.status is not ReorgStatus.INFEASIBLE

    def cost(self, objective: str) -> float:
        """The plan's value under any criterion of Section 8.2, recomputed from its paths.

        With ``l_i`` the length of vehicle ``i``'s path (``|b_i - a_i|`` for a straight move, the
        detour's length where an obstacle is in the way) and ``v_i`` its speed,
        ``"total_distance"`` is ``sum_i l_i``, ``"total_time"`` is ``sum_i l_i / v_i`` and
        ``"max_time"`` is ``max_i l_i / v_i``, the thesis' criterion (p. 137-138).  A plan minimised
        under one criterion can so be compared with the others under every one.

        Parameters
        ----------
        objective : {"max_time", "total_time", "total_distance"}

        Returns
        -------
        float
            In seconds (the times) or metres (the distance); ``inf`` for an infeasible plan.

        Raises
        ------
        ValueError
            If ``objective`` is not one of ``OBJECTIVES``.

        Examples
        --------
        >>> from thesislib.reorg import reorganize
        >>> plan = reorganize([[0, 0], [0, 3]], [[4, 0], [4, 3], [9, 9]], speeds=(1.0, 2.0),
        ...                   objective="total_distance")
        >>> plan.cost("total_distance"), plan.cost("max_time")
        (8.0, 4.0)
        """
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(objective)}")
        if not self.feasible:
            return math.inf
        if objective == "total_distance":
            return float(sum(p.length for p in self.paths))
        durations = [p.duration for p in self.paths]
        return float(max(durations) if objective == "max_time" else sum(durations))


def _check(starts, targets, speeds, separation, objective, obstacles):
    # real_array copies: the result never shares memory with the caller's arrays
    A = real_array(starts, "starts", shape=(None, 2))
    F = real_array(targets, "targets", shape=(None, 2))
    if len(A) < 1:
        raise ValueError("starts must hold at least one vehicle")
    if len(F) < len(A):
        raise ValueError(f"targets must number at least as many as the vehicles ({len(A)})")
    if len({tuple(f) for f in F}) != len(F):
        raise ValueError("targets must be distinct points (a duplicate target was given)")
    speeds = tuple(real_array(speeds, "speeds", ndim=None).ravel().tolist())
    if not speeds or any(v <= 0 for v in speeds):
        raise ValueError(f"speeds must be positive numbers; got {speeds}")
    if separation is not None:
        separation = positive_number(separation, "separation")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {objective!r}")
    obstacles = _obstacles(obstacles)
    bounds = np.array([_box_bounds(o) for o in obstacles]).reshape(-1)
    for name, values in (("starts", A), ("targets", F), ("obstacles", bounds)):
        _representable(values, name, tiny=False)
    _representable(speeds, "speeds")
    if separation is not None:
        _representable([separation], "separation")
    # coordinates of at most 1e100 keep the distances below 3e100: only tiny ones are refused
    _representable(np.hypot(*(F[None, :, :] - A[:, None, :]).transpose(2, 0, 1)),
                   "the distances from starts to targets", huge=False)
    _representable(np.hypot(*(A[None, :, :] - A[:, None, :]).transpose(2, 0, 1)),
                   "the distances between starts", huge=False)
    return A, F, speeds, separation, obstacles


class _Instance:
    """Paths, lengths and pairwise conflicts of one problem.

    The straight distances and the segment-against-rectangle tests are computed for all
    (vehicle, target) pairs at once (another obstacle, a disc, is decided by its exact
    ``meets`` for the pairs that reach its bounding box); only the pairs whose segment crosses
    an obstacle build a detour (Section 8.3.3) one by one.  With a separation, the conflicts
    of all pairs of moves (vehicle, target, speed) are decided at once by
    :func:`straight_closest_approaches` when the instance is small enough (at most
    ``_CONFLICT_TABLE_MOVES`` moves); moves along a detour (an arc) go through the scalar
    :func:`closest_approach`.
    """

    def __init__(self, A, F, speeds, separation, objective, obstacles):
        self.A, self.F, self.speeds = A, F, speeds
        self.separation, self.objective, self.obstacles = separation, objective, obstacles
        N, M = len(A), len(F)
        self.D = np.linalg.norm(F[None, :, :] - A[:, None, :], axis=2)
        self._detours: dict = {}        # (i, j) -> pieces around an obstacle
        if obstacles:
            touches = np.zeros((N, M), dtype=bool)
            crosses = np.zeros((N, M), dtype=bool)
            for obstacle in obstacles:
                touching, crossing = _segments_meeting(A, F, obstacle)
                touches |= touching
                crosses |= crossing
            self.D[touches & ~crosses] = math.inf    # grazes a side: _path_pieces refuses it
            for i, j in np.argwhere(crosses):
                pieces = _path_pieces(A[i], F[j], obstacles)
                if pieces is None:
                    self.D[i, j] = math.inf
                else:
                    self._detours[(int(i), int(j))] = pieces
                    self.D[i, j] = sum(p.length for p in pieces)
        self._collisions: dict = {}
        self._table: np.ndarray | None = None
        self.pair_checks = 0

    def pieces(self, i, j) -> tuple:
        """The path of vehicle ``i`` to target ``j`` (a detour, or the straight segment)."""
        detour = self._detours.get((i, j))
        if detour is not None:
            return detour
        return (Piece("line", self.A[i], self.F[j]),)

    def motion(self, i, j, v):
        return Motion(self.pieces(i, j), self.speeds[v])

    def stage_cost(self, i, j, v):
        d = self.D[i, j]
        return d if self.objective == "total_distance" else d / self.speeds[v]

    def combine(self, a, b):
        return max(a, b) if self.objective == "max_time" else a + b

    def move_index(self, i, j, v) -> int:
        return (i * len(self.F) + j) * len(self.speeds) + v

    def conflict_table(self) -> np.ndarray:
        """``table[a, b]``: moves ``a`` and ``b`` (indices of :meth:`move_index`) come closer
        than the separation; False for pairs of one vehicle or one target, and for moves
        without a path."""
        if self._table is None:
            self._table = _conflict_table(self)
        return self._table

    def collide(self, i, j, vi, k, jk, vk) -> bool:
        N, M, K = len(self.A), len(self.F), len(self.speeds)
        if self._table is not None or N * M * K <= _CONFLICT_TABLE_MOVES:
            table = self.conflict_table()
            return bool(table[self.move_index(i, j, vi), self.move_index(k, jk, vk)])
        key = (i, j, vi, k, jk, vk)
        if key not in self._collisions:
            self.pair_checks += 1
            distance, _ = closest_approach(self.motion(i, j, vi), self.motion(k, jk, vk))
            self._collisions[key] = distance < self.separation
        return self._collisions[key]

    def solution(self, assignment, speed_idx, value, visited, status, method, gap=None):
        chosen = tuple(self.speeds[d] for d in speed_idx)
        paths = tuple(self.motion(i, assignment[i], speed_idx[i]) for i in range(len(self.A)))
        if gap is None and ReorgStatus(status) is ReorgStatus.OPTIMAL:
            gap = 0.0
        return Reorganization(tuple(int(j) for j in assignment), chosen, float(value), paths,
                              visited, status, method, gap, self.objective)

    def infeasible(self, visited, method) -> Reorganization:
        """The result that says no solution was found."""
        return Reorganization((), (), math.inf, (), visited, ReorgStatus.INFEASIBLE, method,
                              objective=self.objective)


#: Largest number of moves (vehicle, target, speed) for which the conflicts of all pairs are
#: decided at once (a boolean table of this size squared).
_CONFLICT_TABLE_MOVES = 2000


#: Rounds of lazy conflict constraints after which the MILP of a problem of at most
#: ``_CONFLICT_TABLE_MOVES`` moves writes every conflict (see ``_milp``).
_LAZY_ROUNDS = 8


def _moves(inst: _Instance):
    """Vehicle, target and speed index of every move with a path, and its stage cost."""
    N, M, K = len(inst.A), len(inst.F), len(inst.speeds)
    vehicle, target, speed = (a.ravel() for a in np.meshgrid(np.arange(N), np.arange(M),
                                                              np.arange(K), indexing="ij"))
    keep = np.isfinite(inst.D[vehicle, target])
    vehicle, target, speed = vehicle[keep], target[keep], speed[keep]
    lengths = inst.D[vehicle, target]
    speed_values = np.asarray(inst.speeds)[speed]
    cost = lengths if inst.objective == "total_distance" else lengths / speed_values
    return vehicle, target, speed, cost


class _PairContext:
    """What deciding the closest approach of pairs of moves needs, computed once per instance:
    which moves follow a detour, every move's bounding box, and the arcs' samples (a cache)."""

    def __init__(self, inst: _Instance, vehicle, target, speed):
        self.vehicle, self.target, self.speed = vehicle, target, speed
        self.detour = np.array([(int(i), int(j)) in inst._detours
                                for i, j in zip(vehicle, target, strict=True)], dtype=bool)
        self.box_low = np.minimum(inst.A[vehicle], inst.F[target])
        self.box_high = np.maximum(inst.A[vehicle], inst.F[target])
        for m in np.flatnonzero(self.detour):
            self.box_low[m], self.box_high[m] = _bounding_box(
                inst.pieces(int(vehicle[m]), int(target[m])))
        self.sampled: dict = {}


def _pair_distances(inst: _Instance, context: _PairContext, a, b) -> np.ndarray:
    """Closest approach of the moves ``a[k]`` and ``b[k]`` (index arrays), as far as the
    separation test needs it: exact for two straight moves, proved above or below the
    separation for the others (``inf`` for boxes the separation apart)."""
    vehicle, target, speed = context.vehicle, context.target, context.speed
    speeds = np.asarray(inst.speeds)
    straight = ~context.detour[a] & ~context.detour[b]
    distance = np.empty(len(a))
    sa, sb = a[straight], b[straight]
    distance[straight], _ = straight_closest_approaches(
        inst.A[vehicle[sa]], inst.F[target[sa]], speeds[speed[sa]],
        inst.A[vehicle[sb]], inst.F[target[sb]], speeds[speed[sb]])
    # a pair whose bounding boxes are the separation apart cannot conflict: only the rest go
    # through the scalar closest approach (arcs are sampled and refined there)
    curved = np.flatnonzero(~straight)
    low, high = context.box_low, context.box_high
    lower_bound = np.linalg.norm(np.maximum(0.0, np.maximum(
        low[a[curved]] - high[b[curved]], low[b[curved]] - high[a[curved]])), axis=1)
    distance[curved[lower_bound >= inst.separation]] = math.inf
    curved = curved[lower_bound < inst.separation]
    distance[curved] = _sampled_closest_approach(inst, a[curved], b[curved], vehicle, target,
                                                 speed, context.sampled)
    inst.pair_checks += len(a)
    return distance


def _conflicting_pairs(inst: _Instance, vehicle, target, speed, block: int = 200_000):
    """Index pairs ``(a, b)``, ``a < b``, of moves by different vehicles to different targets
    whose closest approach is below the separation, decided ``block`` pairs at a time."""
    n = len(vehicle)
    context = _PairContext(inst, vehicle, target, speed)
    found_a, found_b = [], []
    rows_per_block = max(1, block // max(n, 1))
    for first_row in range(0, n, rows_per_block):
        grid_a, grid_b = np.meshgrid(np.arange(first_row, min(n, first_row + rows_per_block)),
                                     np.arange(n), indexing="ij")
        a, b = grid_a.ravel(), grid_b.ravel()
        keep = (b > a) & (vehicle[a] != vehicle[b]) & (target[a] != target[b])
        a, b = a[keep], b[keep]
        conflict = _pair_distances(inst, context, a, b) < inst.separation
        found_a.append(a[conflict])
        found_b.append(b[conflict])
    if not found_a:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.concatenate(found_a), np.concatenate(found_b)


def _sampled_closest_approach(inst, a, b, vehicle, target, speed, sampled, grid: int = 1025,
                              chunk: int = 2000):
    """Closest approach of pairs of moves of which one at least follows an arc, as far as the
    separation test needs it.

    Every move is sampled on one time grid of step ``h``; for a pair, the smallest sampled
    distance ``d`` is a true distance, and between grid points the distance changes by at
    most ``(v_a + v_b) h / 2``.  So ``d < separation`` proves a conflict and
    ``d - (v_a + v_b) h / 2 >= separation`` proves none; only the pairs in between go through
    :func:`closest_approach` (sampled per piece and refined).  ``sampled`` caches the samples of
    each move across calls."""
    distance = np.empty(len(a))
    if len(a) == 0:
        return distance
    if "times" not in sampled:
        horizon = max(float(np.max(inst.D[np.isfinite(inst.D)])) / min(inst.speeds), 1e-9)
        sampled["times"] = np.linspace(0.0, horizon, grid)
    times = sampled["times"]
    for m in np.unique(np.concatenate([a, b])):
        if int(m) not in sampled:
            sampled[int(m)] = inst.motion(int(vehicle[m]), int(target[m]), int(speed[m])).position(times)
    speeds = np.asarray(inst.speeds)
    slack = (speeds[speed[a]] + speeds[speed[b]]) * (times[1] - times[0]) / 2
    for start in range(0, len(a), chunk):
        part = slice(start, start + chunk)
        first = np.stack([sampled[int(m)] for m in a[part]])
        second = np.stack([sampled[int(m)] for m in b[part]])
        distance[part] = np.linalg.norm(first - second, axis=2).min(axis=1)
    unsure = np.flatnonzero((distance >= inst.separation)
                            & (distance - slack < inst.separation))
    for k in unsure:
        first_motion = inst.motion(int(vehicle[a[k]]), int(target[a[k]]), int(speed[a[k]]))
        second_motion = inst.motion(int(vehicle[b[k]]), int(target[b[k]]), int(speed[b[k]]))
        distance[k] = closest_approach(first_motion, second_motion)[0]
    return distance


def _conflict_table(inst: _Instance) -> np.ndarray:
    vehicle, target, speed, _ = _moves(inst)
    index = (vehicle * len(inst.F) + target) * len(inst.speeds) + speed
    n_all = len(inst.A) * len(inst.F) * len(inst.speeds)
    table = np.zeros((n_all, n_all), dtype=bool)
    a, b = _conflicting_pairs(inst, vehicle, target, speed)
    table[index[a], index[b]] = True
    table[index[b], index[a]] = True
    return table


def random_instance(seed, n_vehicles: int, n_targets: int | None = None, side: float = 300.0,
                    spacing: float = 0.0, n_obstacles: int = 0,
                    obstacle_size: tuple = (10.0, 60.0)):
    """A seeded random reorganisation problem: points in a square, rectangles between them.

    Starts and targets are drawn uniformly in ``[0, side]^2``, one at a time, each redrawn
    until it keeps ``spacing`` from the starts (or targets) already placed; each obstacle is
    an axis-aligned rectangle with sides drawn in ``obstacle_size``, redrawn until it keeps
    ``spacing / 2`` from every start and target.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Seed (or generator) of the draws.
    n_vehicles : int
    n_targets : int, optional
        Default ``n_vehicles``.
    side : float, default 300.0
        Side of the square (m).
    spacing : float, default 0.0
        Least distance between two starts, between two targets, and (halved) from a point to
        an obstacle (m).
    n_obstacles : int, default 0
    obstacle_size : (float, float), default (10.0, 60.0)
        Range of the rectangles' sides (m).

    Returns
    -------
    starts : numpy.ndarray, shape (N, 2)
    targets : numpy.ndarray, shape (M, 2)
    obstacles : list of Rectangle

    Raises
    ------
    ValueError
        For bad input, or when 1000 draws cannot place a point or an obstacle.

    Examples
    --------
    >>> starts, targets, obstacles = random_instance(1, 3, spacing=20.0, n_obstacles=1)
    >>> starts.shape, targets.shape, len(obstacles)
    ((3, 2), (3, 2), 1)
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
        nonnegative_integer(seed, "seed"))
    N = positive_integer(n_vehicles, "n_vehicles")
    M = N if n_targets is None else positive_integer(n_targets, "n_targets")
    if M < N:
        raise ValueError(f"n_targets must be at least n_vehicles ({N}); got {M}")
    side = positive_number(side, "side")
    spacing = nonnegative_number(spacing, "spacing")
    n_obstacles = nonnegative_integer(n_obstacles, "n_obstacles")
    low, high = (positive_number(v, "obstacle_size") for v in obstacle_size)
    if low > high:
        raise ValueError(f"obstacle_size must be (smallest, largest); got {obstacle_size}")

    def spread(count, what):
        # one point at a time, each redrawn until it keeps the spacing from those placed
        points = np.empty((count, 2))
        for k in range(count):
            for _ in range(1000):
                candidate = rng.uniform(0.0, side, 2)
                if k == 0 or np.min(np.linalg.norm(points[:k] - candidate, axis=1)) >= spacing:
                    points[k] = candidate
                    break
            else:
                raise ValueError(f"cannot place {count} {what} {spacing} apart in a square of "
                                 f"side {side}: lower spacing or raise side")
        return points

    starts, targets = spread(N, "starts"), spread(M, "targets")
    points = np.vstack([starts, targets])
    obstacles = []
    for _ in range(n_obstacles):
        for _ in range(1000):
            w, h = rng.uniform(low, high, 2)
            x, y = rng.uniform(0.0, side - w), rng.uniform(0.0, side - h)
            candidate = Rectangle(x, x + w, y, y + h)
            if not np.any(candidate.contains(points, margin=spacing / 2)):
                obstacles.append(candidate)
                break
        else:
            raise ValueError("cannot place an obstacle clear of the points: fewer or smaller "
                             "obstacles, or a larger side")
    return starts, targets, obstacles


#: Default limit on the states (DP), candidates (exhaustive) or nodes (branch and bound) that
#: :func:`reorganize` may visit: about a gigabyte of memory for the DP.
MAX_STATES = 1_000_000


def dp_state_estimate(n_vehicles: int, n_targets: int, n_speeds: int, separated: bool,
                      objective: str = "max_time") -> int:
    """Number of DP states ``(i, V, S)`` that :func:`reorganize` visits at most.

    At stage ``i`` (vehicles ``0..i``) the set ``S`` of available targets has
    ``M - (N - 1 - i)`` elements and ``V`` one speed per vehicle, so the stage has at most
    ``C(M, |S|) k^(i + 1)`` states, with ``k`` the number of speeds the DP tries (one without a
    separation, where the fastest speed is optimal).

    Parameters
    ----------
    n_vehicles : int
        ``N``.
    n_targets : int
        ``M``, at least ``N``.
    n_speeds : int
        Number of speeds on offer.
    separated : bool
        Whether a separation is imposed.
    objective : str, default "max_time"
        The objective (with ``"total_distance"`` the speed never matters).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If a count is not a positive integer or ``objective`` is not one of
        ``OBJECTIVES``.
    """
    N, M = positive_integer(n_vehicles, "n_vehicles"), positive_integer(n_targets, "n_targets")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {short(objective)}")
    k = positive_integer(n_speeds, "n_speeds") if separated else 1
    return int(sum(math.comb(M, M - (N - 1 - i)) * k ** (i + 1) for i in range(N)))

