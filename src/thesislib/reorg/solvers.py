"""The solvers of the reorganisation problem (Sections 8.2-8.4) and :func:`reorganize`.

* ``"dp"``: the dynamic programme of Section 8.3, Algorithms 1-4.  Without separation the
  recursion (8.2) is exact: with the largest travel time as objective,
  ``f(i, S) = min_{j in S} max(d_ij / v_i, f(i - 1, S \\ {j}))``.  With a separation
  ``epsilon`` the recursion (8.6) rejects a move ``i -> j`` that comes within ``epsilon`` of
  the *stored best* sub-allocation of the vehicles before it (the collision recursion (8.5),
  Algorithm 3): every solution it returns is collision-free, but it need not be optimal.
* ``"assignment"``: without a separation the problem is a linear (total time, total
  distance) or bottleneck (largest time) assignment problem, exact and polynomial.
* ``"milp"``: with one, a 0-1 program with one binary per move and an exclusion per pair of
  conflicting moves, solved by HiGHS, exact.
* ``"exhaustive"`` and ``"branch_and_bound"``: the references for small N.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence

import numpy as np

from .._validate import positive_integer, positive_number, short
from .encoding import bits_to_set, decode_sequence, encode_sequence
from .problem import (
    _CONFLICT_TABLE_MOVES,
    _LAZY_ROUNDS,
    MAX_STATES,
    Reorganization,
    ReorgStatus,
    _check,
    _conflicting_pairs,
    _Instance,
    _moves,
    _pair_distances,
    _PairContext,
    dp_state_estimate,
)

__all__ = [
    "METHODS",
    "reorganize",
]


METHODS = ("dp", "exhaustive", "branch_and_bound", "assignment", "milp")


def reorganize(starts, targets, speeds=(1.0,), separation: float | None = None,
               obstacles=(), objective: str = "max_time", method: str = "dp",
               max_states: int | None = None, time_limit: float | None = None) -> Reorganization:
    """Allocate vehicles to targets and choose their speeds (Section 8.2).

    Parameters
    ----------
    starts : array_like, shape (N, 2)
    targets : array_like, shape (M, 2), M >= N, distinct
    speeds : sequence of float
        The finite set of constant speeds a vehicle may choose.
    separation : float, optional
        Minimum distance ``epsilon`` between any two vehicles at all times (8.1); None allows
        collisions.
    obstacles : sequence of Obstacle (or (x_min, x_max, y_min, y_max) tuples)
        Obstacles at rest of :mod:`thesislib.obstacles` (rectangles, discs, ...); a path that
        meets one goes around it (Section 8.3.3), decided exactly.
    objective : {"max_time", "total_time", "total_distance"}
    method : {"dp", "exhaustive", "branch_and_bound", "assignment", "milp"}
        ``"dp"``: the dynamic programme of Section 8.3 (Algorithms 1-4), exact without a
        separation, a collision-free heuristic with one.  ``"exhaustive"``: enumeration of
        every injective assignment and speed tuple.  ``"branch_and_bound"``: an exact
        depth-first search started from the DP's solution and pruned by a relaxation bound.
        ``"assignment"``: exact and polynomial without a separation (a linear or bottleneck
        assignment problem; refused with a separation).  ``"milp"``: exact with or without a
        separation, a 0-1 program solved by HiGHS.
    max_states : int, optional
        For "dp", "exhaustive" and "branch_and_bound": a limit on the work (default
        ``MAX_STATES``).  The DP is refused when :func:`dp_state_estimate` exceeds it, the
        enumeration when its number of candidates does, and the branch and bound stops after
        that many nodes (returning its best solution with status "feasible").
    time_limit : float, optional
        For "milp": seconds the whole call may take, building included (None: no limit).  The
        conflict constraints are generated lazily (only those the solutions violate), and a
        greedy repair of each solution gives feasible plans on the way; when the time runs
        out, the best collision-free plan found is returned with status "feasible" and its gap
        to the best lower bound proved.

    Returns
    -------
    Reorganization
        ``status`` is "infeasible" (with ``time = inf``) when no collision-free solution is
        found (by an exact method: when none exists).

    Raises
    ------
    ValueError
        For bad input (among it a coordinate above ``1e100``, a separation or speed outside
        ``[1e-100, 1e100]``, or a distance from a start to a target or to another start below
        ``1e-100``: their squares would overflow or underflow), for an option
        the method does not use, for a problem too large for the method within
        ``max_states`` (the message says what to use instead), for an obstacle that moves
        (the plan is among obstacles at rest) or is not one, and for a MILP whose
        ``time_limit`` ran out before any collision-free plan was found.
    RuntimeError
        If HiGHS fails on the MILP (``method="milp"``) or returns a point that is not an
        allocation.

    Examples
    --------
    Two vehicles swap sides, with two speeds to choose from and half a unit of separation:

    >>> result = reorganize([[0, 0], [1, 0]], [[1, 2], [0, 2]], speeds=(1.0, 2.0),
    ...                     separation=0.5)
    >>> result.assignment, result.speeds, str(result.status)
    ((1, 0), (2.0, 2.0), 'feasible')

    The MILP proves the same allocation optimal:

    >>> exact = reorganize([[0, 0], [1, 0]], [[1, 2], [0, 2]], speeds=(1.0, 2.0),
    ...                    separation=0.5, method="milp")
    >>> exact.assignment, str(exact.status), exact.gap
    ((1, 0), 'optimal', 0.0)
    """
    started = time.perf_counter()     # time_limit bounds the whole call
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {short(method)}")
    A, F, speeds, separation, obstacles = _check(starts, targets, speeds, separation, objective,
                                                 obstacles)
    if max_states is not None and method in ("assignment", "milp"):
        raise ValueError(f"max_states limits the DP and the searches; method={method!r} does not "
                         "use it" + (" (use time_limit)" if method == "milp" else ""))
    if time_limit is not None:
        if method != "milp":
            raise ValueError(f"time_limit applies to method='milp' only; got method={method!r}")
        time_limit = positive_number(time_limit, "time_limit")
    if method == "assignment" and separation is not None:
        raise ValueError("method='assignment' cannot honour a separation (it ignores "
                         "collisions); use method='milp' (exact) or method='dp', or pass "
                         "separation=None")
    max_states = MAX_STATES if max_states is None else positive_integer(max_states, "max_states")
    N, M, K = len(A), len(F), len(speeds)
    if method == "dp":
        estimate = dp_state_estimate(N, M, K, separation is not None, objective)
        if estimate > max_states:
            raise ValueError(
                f"the DP would visit up to {estimate:.3g} states for N = {N}, M = {M}, {K} speeds "
                f"(max_states = {max_states}): too many. Use method='assignment' without a "
                f"separation (exact, polynomial) or method='milp' with one (exact), or raise "
                f"max_states if the memory allows")
    if method == "exhaustive":
        candidates = math.perm(M, N) * K**N
        if candidates > max_states:
            raise ValueError(f"exhaustive search would enumerate {candidates:.3g} candidates "
                             f"(max_states = {max_states}); use method='milp' or "
                             "method='branch_and_bound'")
    instance = _Instance(A, F, speeds, separation, objective, obstacles)
    if method == "dp":
        return _dynamic_programme(instance)
    if method == "exhaustive":
        return _exhaustive(instance)
    if method == "assignment":
        return _assignment(instance)
    if method == "milp":
        return _milp(instance, time_limit, started)
    return _branch_and_bound(instance, max_states)


def _dynamic_programme(inst: _Instance) -> Reorganization:
    """The DP of Section 8.3, Algorithms 1-4.

    ``compute(i, V, S)`` is ``f(i, V, S)`` of (8.2)/(8.6): the best value of allocating
    vehicles ``0..i`` with the speed indices of the base-k numeral ``V`` to targets of the bit
    set ``S`` (Algorithm 2), memoised in ``value`` with the chosen target in ``best_target``.
    With a separation, a move is admitted only if ``collides`` - the collision recursion
    (8.5), Algorithm 3 - finds it clear of the stored best allocation of the vehicles before
    it.  Algorithm 1 tries every speed sequence of the last stage; Algorithm 4 reads the
    allocation back from ``best_target``.  Without a separation the speeds interact through
    nothing, so only the best speed is tried (the fastest for the time objectives).
    """
    N, M, base = len(inst.A), len(inst.F), len(inst.speeds)
    value: dict = {}
    best_target: dict = {}
    collision_memo: dict = {}
    separation, objective = inst.separation, inst.objective
    # Speeds interact only through collisions: without a separation the fastest speed is
    # optimal for the time objectives and any speed for the distance.
    speed_choices: Sequence[int]
    if separation is not None:
        speed_choices = range(base)
    elif objective == "total_distance":
        speed_choices = [0]
    else:
        speed_choices = [int(np.argmax(inst.speeds))]

    def collides(i, vi, j, k, V, S):
        """C(i, v_i, j, k, V, S) of (8.5), Algorithm 3: does i -> j at speed v_i meet the
        stored best allocation of vehicles 0..k to the targets in S at speeds V?"""
        if k < 0:
            return False
        key = (i, vi, j, k, V, S)
        if key in collision_memo:
            return collision_memo[key]
        bj = best_target.get((k, V, S))
        if bj is None:
            collision_memo[key] = False
            return False
        V_prev, vk = divmod(V, base)  # split_sequence, unchecked in the inner loop
        result = inst.collide(i, j, vi, k, bj, vk) or collides(i, vi, j, k - 1, V_prev,
                                                               S & ~(1 << bj))
        collision_memo[key] = result
        return result

    def compute(i, V, S):
        """f(i, V, S) of (8.2)/(8.6) for vehicles 0..i, Algorithm 2."""
        key = (i, V, S)
        if key in value:
            return value[key]
        V_prev, vi = divmod(V, base)
        best, best_j = math.inf, None
        for j in bits_to_set(S):
            if not math.isfinite(inst.D[i, j]):
                continue
            rest = S & ~(1 << j)
            if i > 0 and bin(rest).count("1") < i:
                continue
            sub = compute(i - 1, V_prev, rest) if i > 0 else 0.0
            if not math.isfinite(sub):
                continue
            if separation is not None and i > 0 and collides(i, vi, j, i - 1, V_prev, rest):
                continue
            candidate = inst.combine(inst.stage_cost(i, j, vi), sub)
            if candidate < best:
                best, best_j = candidate, j
        value[key] = best
        best_target[key] = best_j
        return best

    full = (1 << M) - 1
    best_value, best_V = math.inf, None
    for digits in itertools.product(speed_choices, repeat=N):   # Algorithm 1
        V = encode_sequence(digits, base)
        result = compute(N - 1, V, full)
        if result < best_value:
            best_value, best_V = result, V
    if best_V is None:
        return inst.infeasible(len(value), "dp")
    assignment, S, V = [0] * N, full, best_V
    for i in range(N - 1, -1, -1):                                # Algorithm 4
        assignment[i] = best_target[(i, V, S)]
        V, _ = divmod(V, base)
        S &= ~(1 << assignment[i])
    status = ReorgStatus.OPTIMAL if separation is None else ReorgStatus.FEASIBLE
    return inst.solution(assignment, decode_sequence(best_V, N, base), best_value, len(value),
                         status, "dp")


def _feasible_pairs(inst, assignment, speed_idx):
    if inst.separation is None:
        return True
    N = len(assignment)
    return not any(inst.collide(i, assignment[i], speed_idx[i], k, assignment[k], speed_idx[k])
                   for i in range(N) for k in range(i))


def _exhaustive(inst: _Instance) -> Reorganization:
    N = len(inst.A)
    best, best_solution, visited = math.inf, None, 0
    for targets in itertools.permutations(range(len(inst.F)), N):
        for speed_idx in itertools.product(range(len(inst.speeds)), repeat=N):
            visited += 1
            costs = [inst.stage_cost(i, targets[i], speed_idx[i]) for i in range(N)]
            total = max(costs) if inst.objective == "max_time" else sum(costs)
            if total >= best or not _feasible_pairs(inst, targets, speed_idx):
                continue
            best, best_solution = total, (targets, speed_idx)
    if best_solution is None:
        return inst.infeasible(visited, "exhaustive")
    return inst.solution(best_solution[0], best_solution[1], best, visited, ReorgStatus.OPTIMAL,
                         "exhaustive")


def _branch_and_bound(inst: _Instance, max_nodes: int = MAX_STATES) -> Reorganization:
    """Exact: depth-first over vehicles, each given a free target and a speed, children in
    increasing stage cost; a node is pruned when ``combine(cost so far, bound)`` cannot beat
    the incumbent, the bound being each remaining vehicle's cheapest free target at its best
    speed (a relaxation).  The incumbent starts as the DP's collision-free solution (when the
    DP fits in ``max_nodes`` states).  After ``max_nodes`` nodes the search stops and returns
    its incumbent with status "feasible" (not proven optimal)."""
    N, M, K = len(inst.A), len(inst.F), len(inst.speeds)
    if dp_state_estimate(N, M, K, inst.separation is not None) <= max_nodes:
        start = _dynamic_programme(inst)
    else:
        start = inst.infeasible(0, "dp")
    incumbent = start.time
    best = (list(start.assignment), [inst.speeds.index(v) for v in start.speeds]) \
        if start.feasible else None
    costs = np.array([[[inst.stage_cost(i, j, v) for v in range(K)] for j in range(M)]
                      for i in range(N)])
    cheapest = costs.min(axis=2)
    nodes = 0
    assignment, speed_idx = [0] * N, [0] * N

    def bound(i, free):
        if i == N:
            return 0.0
        per_vehicle = [min(cheapest[k, j] for j in free) for k in range(i, N)]
        return max(per_vehicle) if inst.objective == "max_time" else sum(per_vehicle)

    class _NodeLimit(Exception):
        pass

    def search(i, free, so_far):
        nonlocal incumbent, best, nodes
        nodes += 1
        if nodes > max_nodes:
            raise _NodeLimit
        if i == N:
            if so_far < incumbent:
                incumbent, best = so_far, (list(assignment), list(speed_idx))
            return
        options = sorted((costs[i, j, v], j, v) for j in free for v in range(K)
                          if math.isfinite(costs[i, j, v]))
        for c, j, v in options:
            total = inst.combine(so_far, c)
            if inst.combine(total, bound(i + 1, free - {j})) >= incumbent - 1e-12:
                continue
            if inst.separation is not None and any(
                    inst.collide(i, j, v, k, assignment[k], speed_idx[k]) for k in range(i)):
                continue
            assignment[i], speed_idx[i] = j, v
            search(i + 1, free - {j}, total)

    try:
        search(0, frozenset(range(M)), 0.0)
        complete = True
    except _NodeLimit:
        complete = False
    if best is None:
        if not complete:
            raise ValueError(f"branch and bound stopped after max_states = {max_nodes} nodes "
                             "without a collision-free solution: raise max_states, or relax the "
                             "separation")
        return inst.infeasible(nodes, "branch_and_bound")
    return inst.solution(best[0], best[1], incumbent, nodes + start.states_visited,
                         ReorgStatus.OPTIMAL if complete else ReorgStatus.FEASIBLE, "branch_and_bound")


#: Matrices up to this many entries test for a perfect matching by a dense linear assignment.
_DENSE_MATCHING = 40_000


def _assignment(inst: _Instance) -> Reorganization:
    """Exact and polynomial without a separation: every vehicle takes its best speed (the
    fastest for the time objectives; speeds never matter for the distance, where the first is
    reported, as the DP does), and the allocation is an assignment problem on the matrix of
    stage costs.  Total time and distance: the linear assignment problem (SciPy's
    ``linear_sum_assignment``).  Largest time: the linear bottleneck assignment problem, by a
    bisection over the sorted costs, from the largest row minimum (a lower bound) up, with a
    maximum bipartite matching as the test (is there a perfect matching using only costs up to
    the threshold?); among the allocations that reach
    the bottleneck, the one of least total cost is returned (one more linear assignment).
    ``states_visited`` counts the matchings and assignments solved."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    N = len(inst.A)
    v = 0 if inst.objective == "total_distance" else int(np.argmax(inst.speeds))
    cost = inst.D if inst.objective == "total_distance" else inst.D / inst.speeds[v]
    finite = np.isfinite(cost)
    solves = 0

    def perfect(mask) -> bool:
        """Whether every vehicle can be matched to its own target using only ``mask``."""
        nonlocal solves
        solves += 1
        if mask.size <= _DENSE_MATCHING:
            # small: a 0-1 linear assignment is cheaper than building a sparse graph
            forbidden = (~mask).astype(float)
            rows, columns = linear_sum_assignment(forbidden)
            return bool(forbidden[rows, columns].sum() == 0)
        matching = maximum_bipartite_matching(csr_matrix(mask), perm_type="column")
        return bool(np.all(matching >= 0))

    def infeasible():
        return inst.infeasible(solves, "assignment")

    if not perfect(finite):
        return infeasible()
    allowed = finite
    if inst.objective == "max_time":
        values = np.unique(cost[finite])
        # every vehicle needs some target: the largest of the row minima is a lower bound
        bound = float(np.max(np.min(np.where(finite, cost, math.inf), axis=1)))
        low, high = int(np.searchsorted(values, bound)), len(values) - 1  # high always matches
        while low < high:
            middle = (low + high) // 2
            if perfect(cost <= values[middle]):
                high = middle
            else:
                low = middle + 1
        allowed = cost <= values[high]
    solves += 1
    # a large finite cost marks a forbidden pair; every allowed allocation costs less than it
    big = float(np.max(cost[finite], initial=1.0)) * (N + 1) + 1.0
    rows, columns = linear_sum_assignment(np.where(allowed, cost, big))
    assignment = np.empty(N, dtype=int)
    assignment[rows] = columns
    chosen = cost[np.arange(N), assignment]
    value = float(chosen.max() if inst.objective == "max_time" else chosen.sum())
    return inst.solution(assignment, [v] * N, value, solves, ReorgStatus.OPTIMAL, "assignment")


def _milp(inst: _Instance, time_limit: float | None, started: float | None = None,
          conflicts: str = "auto") -> Reorganization:
    """Exact with a separation: a 0-1 program solved by HiGHS (``scipy.optimize.milp``), its
    conflict constraints generated lazily, with an anytime result.

    One binary ``x_m`` per move ``m = (vehicle, target, speed)`` with a path; each vehicle makes
    exactly one move, each target receives at most one.  The largest time is an epigraph
    variable ``z >= cost of each vehicle's move``, bounded below by the bottleneck assignment
    without the separation; the sums are linear objectives.

    The separation enters lazily: the program is solved without it, the chosen moves' pairs
    are checked exactly, and for each pair ``(a, b)`` that comes closer than the separation
    the cut ``x_a + sum of x_b' <= 1`` is added, over the moves ``b'`` of ``b``'s vehicle that
    conflict with ``a`` (that vehicle makes one move, so the cut is valid), and the same from
    ``b``'s side; then it is solved again.  This pays where deciding every pair of moves costs
    more than the solves, and where most pairs never meet: on crowded feasible scenes of
    N = 16 it took 0.1 and 0.4 s where writing every conflict first took 15 and 44 s.  On
    infeasible scenes the rounds go on (46 rounds, 8-13 s, against about 1 s written at once),
    so with ``conflicts="auto"`` a problem of at most :data:`_CONFLICT_TABLE_MOVES` moves gets
    every conflict written after :data:`_LAZY_ROUNDS` rounds; ``"lazy"`` and ``"eager"`` fix
    one way.  A solution without conflicts is
    optimal for the full program (its relaxation's optimum is feasible).  A greedy repair of
    each solution (the moves without conflicts kept, the others placed one vehicle at a time on
    the cheapest move that conflicts with none placed) gives feasible plans on the way.

    ``time_limit`` bounds the whole call from ``started`` (building included): when it runs
    out, the best feasible plan found is returned with status "feasible" and its gap to the
    best lower bound proved (the last program's dual bound, or the assignment without the
    separation); an error only when no feasible plan was found.
    """
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    clock = time.perf_counter
    deadline = None if time_limit is None else (
        (clock() if started is None else started) + time_limit)
    N, M = len(inst.A), len(inst.F)
    vehicle, target, speed, cost = _moves(inst)
    n = len(vehicle)
    if n == 0 or len(np.unique(vehicle)) < N:
        return inst.infeasible(0, "milp")
    epigraph = inst.objective == "max_time"
    n_var = n + int(epigraph)
    # HiGHS takes coefficients of 1e15 for errors and tiny ones for zeros: hand it the costs
    # scaled by a power of two (exact) when they are far from 1; values are computed unscaled
    largest = float(np.max(cost))
    scale = 1.0 if 2.0**-10 <= largest <= 2.0**20 else 2.0 ** -round(math.log2(largest))
    unscaled, cost = cost, cost * scale
    moves = np.arange(n)
    rows, cols, vals, lower, upper = [], [], [], [], []

    def add(row_ids, col_ids, values, lo, hi, offset):
        rows.append(np.asarray(row_ids) + offset)
        cols.append(np.asarray(col_ids))
        vals.append(np.asarray(values, dtype=float))
        lower.append(np.asarray(lo, dtype=float))
        upper.append(np.asarray(hi, dtype=float))
        return offset + len(lo)

    offset = add(vehicle, moves, np.ones(n), np.ones(N), np.ones(N), 0)          # one move each
    offset = add(target, moves, np.ones(n), np.zeros(M), np.ones(M), offset)     # a target each
    if epigraph:                                                                  # z >= cost_i
        offset = add(np.concatenate([vehicle, np.arange(N)]),
                     np.concatenate([moves, np.full(N, n)]),
                     np.concatenate([cost, -np.ones(N)]), np.full(N, -np.inf), np.zeros(N),
                     offset)
    objective = np.concatenate([np.zeros(n), [1.0]]) if epigraph else cost
    # the assignment without the separation: a lower bound (exact, polynomial), also on z
    relaxed = _assignment(inst)
    if not relaxed.feasible:
        return inst.infeasible(0, "milp")
    bound = relaxed.time
    lower_z = [relaxed.time * scale] if epigraph else []
    by_vehicle = [np.flatnonzero(vehicle == k) for k in range(N)]
    index = {(int(i), int(j), int(v)): m for m, (i, j, v) in
             enumerate(zip(vehicle, target, speed, strict=True))}
    separated = inst.separation is not None
    context = _PairContext(inst, vehicle, target, speed) if separated else None

    def value_of(chosen) -> float:
        return float(unscaled[chosen].max() if epigraph else unscaled[chosen].sum())

    def conflicts_among(chosen) -> list:
        if not separated or len(chosen) < 2:
            return []
        a, b = np.triu_indices(len(chosen), 1)
        a, b = chosen[a], chosen[b]
        assert context is not None
        close = _pair_distances(inst, context, a, b) < inst.separation
        return list(zip(a[close].tolist(), b[close].tolist(), strict=True))

    def repair(chosen, clashing) -> np.ndarray | None:
        """Keep the moves of vehicles without a conflict, place the others greedily (the
        slowest first, each on its cheapest move that conflicts with none placed)."""
        return place([m for m in chosen if vehicle[m] not in clashing], sorted(
            clashing, key=lambda k: -float(unscaled[chosen[vehicle[chosen] == k]][0])))

    def place(placed, order) -> np.ndarray | None:
        assert context is not None
        for k in order:
            taken = set(target[placed].tolist())
            candidates = np.array([m for m in by_vehicle[k] if target[m] not in taken])
            if len(candidates) == 0:
                return None
            free = np.ones(len(candidates), dtype=bool)
            if placed:
                grid_c, grid_p = np.meshgrid(np.arange(len(candidates)), np.array(placed),
                                             indexing="ij")
                distance = _pair_distances(inst, context, candidates[grid_c.ravel()],
                                           grid_p.ravel()).reshape(grid_c.shape)
                free = np.all(distance >= inst.separation, axis=1)
            if not free.any():
                return None
            options = candidates[free]
            placed.append(int(options[np.argmin(unscaled[options])]))
        return np.array(sorted(placed, key=lambda m: vehicle[m]))

    def cut_row(a, b) -> list:
        """The cut from ``a``'s side against ``b``'s vehicle (moves to ``a``'s target excluded,
        which the target rows already exclude)."""
        assert context is not None
        others = by_vehicle[vehicle[b]]
        others = others[target[others] != target[a]]
        distance = _pair_distances(inst, context, np.full(len(others), a), others)
        return [a, *others[distance < inst.separation].tolist()]

    incumbent: np.ndarray | None = None
    start_moves = np.array([index[(i, int(relaxed.assignment[i]),
                                   inst.speeds.index(relaxed.speeds[i]))] for i in range(N)])
    clashes = conflicts_among(start_moves)
    if not clashes:
        # the assignment that ignores the separation keeps it: optimal
        return inst.solution(relaxed.assignment, [inst.speeds.index(v) for v in relaxed.speeds],
                             relaxed.time, relaxed.states_visited, ReorgStatus.OPTIMAL, "milp")
    incumbent = repair(start_moves, {int(vehicle[m]) for pair in clashes for m in pair})
    cuts: list[list[int]] = []
    seen: set = set()
    if conflicts not in ("auto", "lazy", "eager"):
        raise ValueError(f"conflicts must be 'auto', 'lazy' or 'eager'; got {conflicts!r}")

    def write_every_conflict() -> None:
        """Every conflict at once, one row per move and other vehicle."""
        a, b = _conflicting_pairs(inst, vehicle, target, speed)
        first, second = np.concatenate([a, b]), np.concatenate([b, a])
        rows_of: dict = {}
        for m, other in zip(first.tolist(), second.tolist(), strict=True):
            rows_of.setdefault((m, int(vehicle[other])), [m]).append(other)
        for key, row in rows_of.items():
            if key not in seen:
                seen.add(key)
                cuts.append(row)

    everything_written = conflicts == "eager"
    if everything_written:
        write_every_conflict()
    nodes, solves = 0, 0
    status = ReorgStatus.FEASIBLE
    while True:
        remaining = None if deadline is None else deadline - clock()
        if remaining is not None and remaining <= 0:
            break
        for a, b in clashes:
            for first, second in ((a, b), (b, a)):
                key = (first, int(vehicle[second]))
                if key not in seen:
                    seen.add(key)
                    cuts.append(cut_row(first, second))
        cut_offset = offset
        cut_rows_ids, cut_cols = [], []
        for r, row in enumerate(cuts):
            cut_rows_ids += [cut_offset + r] * len(row)
            cut_cols += row
        shape = (offset + len(cuts), n_var)
        matrix = coo_matrix((np.concatenate(vals + [np.ones(len(cut_cols))]),
                             (np.concatenate(rows + [np.array(cut_rows_ids, dtype=int)]),
                              np.concatenate(cols + [np.array(cut_cols, dtype=int)]))),
                            shape=shape).tocsr()
        options = {"mip_rel_gap": 1e-9, "disp": False}
        if remaining is not None:
            options["time_limit"] = max(remaining, 1e-3)
        # with the largest time, a move slower than the best plan found cannot improve on it
        upper_x = np.ones(n)
        if epigraph and incumbent is not None:
            upper_x[unscaled > value_of(incumbent)] = 0.0
        result = milp(objective, integrality=np.concatenate([np.ones(n), np.zeros(n_var - n)]),
                      bounds=Bounds(np.concatenate([np.zeros(n), lower_z]),
                                    np.concatenate([upper_x, [np.inf] * (n_var - n)])),
                      constraints=LinearConstraint(
                          matrix, np.concatenate(lower + [np.full(len(cuts), -np.inf)]),
                          np.concatenate(upper + [np.ones(len(cuts))])),
                      options=options)
        solves += 1
        nodes += int(getattr(result, "mip_node_count", 0) or 0)
        if result.status == 2:      # the program with a subset of the constraints: exact
            return inst.infeasible(nodes, "milp")
        dual = getattr(result, "mip_dual_bound", None)
        if dual is not None and np.isfinite(dual):
            bound = max(bound, float(dual) / scale)
        if result.x is None:
            if result.status == 1:  # the time ran out before HiGHS found a solution
                break
            raise RuntimeError(f"HiGHS failed on the reorganisation MILP: {result.message}")
        chosen = np.flatnonzero(result.x[:n] > 0.5)
        if (len(chosen) != N or len(np.unique(vehicle[chosen])) != N
                or len(np.unique(target[chosen])) != N):
            raise RuntimeError("HiGHS returned a point that is not an allocation; "
                               f"status {result.status}: {result.message}")
        chosen = chosen[np.argsort(vehicle[chosen])]
        clashes = conflicts_among(chosen)
        if not clashes:
            if incumbent is None or value_of(chosen) <= value_of(incumbent):
                incumbent = chosen
            if result.status == 0:
                status = ReorgStatus.OPTIMAL
                bound = value_of(chosen)
            break
        fixed = repair(chosen, {int(vehicle[m]) for pair in clashes for m in pair})
        if fixed is not None and (incumbent is None or value_of(fixed) < value_of(incumbent)):
            incumbent = fixed
        if result.status != 0:      # stopped at the time limit with a conflicting point
            break
        if (conflicts == "auto" and not everything_written and solves >= _LAZY_ROUNDS
                and n <= _CONFLICT_TABLE_MOVES):
            # many rounds on a small problem: a crowded scene, perhaps infeasible, whose
            # every conflict costs less to write than to find round by round
            everything_written = True
            write_every_conflict()
    if incumbent is None:
        raise ValueError(f"the MILP found no collision-free plan within time_limit = "
                         f"{time_limit} s (best lower bound {bound:.6g}): raise time_limit")
    value = value_of(incumbent)
    assert not conflicts_among(incumbent)      # checked exactly once more: nothing unsafe
    gap = 0.0 if status is ReorgStatus.OPTIMAL else (
        max(0.0, (value - bound) / value) if value > 0 else 0.0)
    if gap <= 1e-9:
        status, gap = ReorgStatus.OPTIMAL, 0.0
    return inst.solution(target[incumbent], speed[incumbent], value, nodes + solves, status,
                         "milp", gap=gap)

