"""Optimal reorganisation of a vehicle formation by dynamic programming (Chapter 8).

N holonomic vehicles at ``starts`` move at constant speed, each along a straight segment, to
N distinct points chosen among the M >= N ``targets``, and stay there once they arrive.  The
dynamic programme of Section 8.3 allocates vehicle ``i`` at stage ``i``; a state is
``(i, V, S)`` with ``S`` the set of targets available to vehicles ``1..i`` (a bit set held in
an integer, Section 8.4.2) and ``V`` their speed indices (a base-k numeral, Section 8.4.1).

* Without separation the recursion (8.2) is exact: with the largest travel time as objective,
  ``f(i, S) = min_{j in S} max(d_ij / v_i, f(i - 1, S \\ {j}))``.
* With a separation ``epsilon`` the recursion (8.6) rejects a move ``i -> j`` that comes within
  ``epsilon`` of the *stored best* sub-allocation of the vehicles before it (the collision
  recursion (8.5), Algorithm 3).  Every solution it returns is collision-free, but it need
  not be optimal: :func:`reorganize` with ``method="exhaustive"`` is the reference.

Pairwise collisions are decided exactly: the relative motion of two vehicles is piecewise
linear in time (each moves, then waits), so the closest approach on each piece is the
minimum of a quadratic.

Obstacles (the arc paths of Section 8.3.3) are not implemented yet.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "set_bits",
    "bits_to_set",
    "encode_sequence",
    "decode_sequence",
    "split_sequence",
    "Motion",
    "closest_approach",
    "Reorganization",
    "reorganize",
]

OBJECTIVES = ("max_time", "total_time", "total_distance")


# ---------------------------------------------------------------------------------------------
# Bit sets and base-k numerals (Section 8.4)
# ---------------------------------------------------------------------------------------------


def set_bits(elements) -> int:
    """The bit set of a collection of non-negative integers (bit ``j`` set for element ``j``)."""
    value = 0
    for j in elements:
        if int(j) != j or j < 0:
            raise ValueError(f"set elements must be non-negative integers; got {j}")
        value |= 1 << int(j)
    return value


def bits_to_set(value: int) -> list[int]:
    """The elements of a bit set, in increasing order."""
    if value < 0:
        raise ValueError("a bit set must be a non-negative integer")
    return [j for j in range(value.bit_length()) if value >> j & 1]


def encode_sequence(digits, base: int) -> int:
    """A sequence of digits in ``range(base)`` as a base-``base`` numeral (Example 5)."""
    if base < 1:
        raise ValueError(f"base must be positive; got {base}")
    value = 0
    for d in digits:
        if not 0 <= d < base:
            raise ValueError(f"digits must lie in range({base}); got {d}")
        value = value * base + int(d)
    return value


def decode_sequence(value: int, length: int, base: int) -> list[int]:
    """Inverse of :func:`encode_sequence` for a sequence of ``length`` digits."""
    digits = []
    for _ in range(length):
        value, d = divmod(value, base)
        digits.append(d)
    return digits[::-1]


def split_sequence(value: int, base: int) -> tuple[int, int]:
    """``(V', v)``: the sequence without its last digit, and the last digit (V DIV k, V MOD k)."""
    return divmod(value, base)


# ---------------------------------------------------------------------------------------------
# Motions and exact closest approach
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """Constant-speed straight motion from ``start`` to ``end``, then rest at ``end``."""

    start: np.ndarray
    end: np.ndarray
    speed: float

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def duration(self) -> float:
        return self.length / self.speed

    def velocity(self) -> np.ndarray:
        if self.length == 0:
            return np.zeros_like(self.start)
        return (self.end - self.start) / self.length * self.speed

    def position(self, t) -> np.ndarray:
        """Positions at the times ``t`` (array), shape (K, 2)."""
        t = np.minimum(np.atleast_1d(np.asarray(t, dtype=float)), self.duration)
        return self.start + t[:, None] * self.velocity()


def closest_approach(first: Motion, second: Motion) -> tuple[float, float]:
    """The smallest distance between two motions over all times, and when it happens.

    The relative position is linear on each interval between ``0``, the two arrival times and
    infinity, so each piece is a quadratic in ``t`` minimised in closed form.
    """
    breaks = sorted({0.0, first.duration, second.duration})
    best, when = math.inf, 0.0
    for k, t0 in enumerate(breaks):
        t1 = breaks[k + 1] if k + 1 < len(breaks) else math.inf
        p0 = first.position(t0)[0] - second.position(t0)[0]
        w = (first.velocity() if t0 < first.duration else 0.0) - (
            second.velocity() if t0 < second.duration else 0.0)
        w = np.asarray(w, dtype=float) * np.ones_like(p0)
        ww = float(w @ w)
        tau = 0.0 if ww == 0 else min(max(-float(p0 @ w) / ww, 0.0), t1 - t0)
        distance = float(np.linalg.norm(p0 + tau * w))
        if distance < best:
            best, when = distance, t0 + tau
    return best, when


# ---------------------------------------------------------------------------------------------
# The problem and its solution
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reorganization:
    """Solution of the reorganisation problem.

    ``assignment[i]`` is the 0-based index of vehicle ``i``'s target, ``speeds[i]`` its speed,
    ``time`` the objective's value, ``paths`` the motions, ``states_visited`` the number of DP
    states (or candidate solutions) evaluated, ``status`` "optimal" (exact methods, or the DP
    without separation), "feasible" (the DP with separation), or "infeasible".
    """

    assignment: tuple
    speeds: tuple
    time: float
    paths: tuple
    states_visited: int
    status: str
    method: str

    @property
    def feasible(self) -> bool:
        return self.status != "infeasible"


def _check(starts, targets, speeds, separation, objective):
    A = np.asarray(starts, dtype=float)
    F = np.asarray(targets, dtype=float)
    if A.ndim != 2 or A.shape[1] != 2 or len(A) < 1:
        raise ValueError(f"starts must be an array of 2-D points, shape (N, 2); got {A.shape}")
    if F.ndim != 2 or F.shape[1] != 2:
        raise ValueError(f"targets must be an array of 2-D points, shape (M, 2); got {F.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(F))):
        raise ValueError("starts and targets must be finite (no NaN)")
    if len(F) < len(A):
        raise ValueError(f"targets must number at least as many as the vehicles ({len(A)})")
    if len({tuple(f) for f in F}) != len(F):
        raise ValueError("targets must be distinct points (a duplicate target was given)")
    speeds = tuple(float(v) for v in np.atleast_1d(speeds))
    if not speeds or any(not (v > 0 and math.isfinite(v)) for v in speeds):
        raise ValueError(f"speeds must be positive numbers; got {speeds}")
    if separation is not None and not (separation > 0 and math.isfinite(separation)):
        raise ValueError(f"separation must be positive (or None); got {separation}")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {objective!r}")
    return A, F, speeds


def _stage_cost(distance, speed, objective):
    return distance if objective == "total_distance" else distance / speed


def _combine(a, b, objective):
    return max(a, b) if objective == "max_time" else a + b


def reorganize(starts, targets, speeds=(1.0,), separation: float | None = None,
               obstacles=(), objective: str = "max_time", method: str = "dp") -> Reorganization:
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
    obstacles : sequence
        Rectangular obstacles (not implemented yet: a non-empty sequence raises).
    objective : {"max_time", "total_time", "total_distance"}
    method : {"dp", "exhaustive"}
        The dynamic programme of Section 8.3 (Algorithms 1-4) or enumeration of every
        injective assignment and speed tuple (exact; for small N).
    """
    A, F, speeds = _check(starts, targets, speeds, separation, objective)
    if len(tuple(obstacles)):
        raise NotImplementedError("obstacle-avoiding paths (Section 8.3.3) are not implemented yet")
    if method == "dp":
        return _dynamic_programme(A, F, speeds, separation, objective)
    if method == "exhaustive":
        return _exhaustive(A, F, speeds, separation, objective)
    raise ValueError(f"method must be 'dp' or 'exhaustive'; got {method!r}")


def _motion(A, F, i, j, speed):
    return Motion(A[i], F[j], speed)


def _collide(A, F, i, j, vi, k, jk, vk, separation):
    return closest_approach(_motion(A, F, i, j, vi), _motion(A, F, k, jk, vk))[0] < separation


def _dynamic_programme(A, F, speeds, separation, objective):
    N, M, base = len(A), len(F), len(speeds)
    D = np.linalg.norm(A[:, None, :] - F[None, :, :], axis=2)
    value: dict = {}
    best_target: dict = {}
    collision_memo: dict = {}
    # Speed choice matters only through collisions (and total time); without a separation
    # the fastest speed is optimal for the time objectives and any speed for distance.
    speed_choices = range(base) if separation is not None else (
        [int(np.argmax(speeds))] if objective != "total_distance" else [0])

    def collides(i, vi, j, k, V, S):
        """C(i, v_i, j, k, V, S) of (8.5): does i -> j at speed v_i meet the stored best
        allocation of vehicles 0..k (0-based) to the targets in S at speeds V?"""
        if k < 0:
            return False
        key = (i, vi, j, k, V, S)
        if key in collision_memo:
            return collision_memo[key]
        bj = best_target.get((k, V, S))
        if bj is None:  # the sub-allocation has no feasible solution: nothing to collide with
            collision_memo[key] = False
            return False
        V_prev, vk = split_sequence(V, base)
        result = _collide(A, F, i, j, speeds[vi], k, bj, speeds[vk], separation) or collides(
            i, vi, j, k - 1, V_prev, S & ~(1 << bj))
        collision_memo[key] = result
        return result

    def compute(i, V, S):
        """f(i, V, S) of (8.2)/(8.6) for vehicles 0..i (0-based); Algorithm 2."""
        key = (i, V, S)
        if key in value:
            return value[key]
        V_prev, vi = split_sequence(V, base)
        best, best_j = math.inf, None
        for j in bits_to_set(S):
            rest = S & ~(1 << j)
            if i > 0 and bin(rest).count("1") < i:
                continue
            sub = compute(i - 1, V_prev, rest) if i > 0 else 0.0
            if not math.isfinite(sub):
                continue
            if separation is not None and i > 0 and collides(i, vi, j, i - 1, V_prev, rest):
                continue
            candidate = _combine(_stage_cost(D[i, j], speeds[vi], objective), sub, objective)
            if candidate < best:
                best, best_j = candidate, j
        value[key] = best
        best_target[key] = best_j
        return best

    full = (1 << M) - 1
    best_value, best_V = math.inf, None
    for digits in itertools.product(speed_choices, repeat=N):
        V = encode_sequence(digits, base)
        result = compute(N - 1, V, full)
        if result < best_value:
            best_value, best_V = result, V
    if best_V is None:
        return Reorganization((), (), math.inf, (), len(value), "infeasible", "dp")
    assignment, speed_idx = [None] * N, decode_sequence(best_V, N, base)
    S, V = full, best_V
    for i in range(N - 1, -1, -1):  # Algorithm 4: retrieve the allocation
        j = best_target[(i, V, S)]
        assignment[i] = j
        V, _ = split_sequence(V, base)
        S &= ~(1 << j)
    chosen = tuple(speeds[d] for d in speed_idx)
    paths = tuple(_motion(A, F, i, assignment[i], chosen[i]) for i in range(N))
    status = "optimal" if separation is None else "feasible"
    return Reorganization(tuple(assignment), chosen, float(best_value), paths, len(value),
                          status, "dp")


def _exhaustive(A, F, speeds, separation, objective):
    N = len(A)
    D = np.linalg.norm(A[:, None, :] - F[None, :, :], axis=2)
    best, best_solution, visited = math.inf, None, 0
    for targets in itertools.permutations(range(len(F)), N):
        for speed_idx in itertools.product(range(len(speeds)), repeat=N):
            visited += 1
            costs = [_stage_cost(D[i, targets[i]], speeds[speed_idx[i]], objective)
                     for i in range(N)]
            total = max(costs) if objective == "max_time" else sum(costs)
            if total >= best:
                continue
            if separation is not None and any(
                    _collide(A, F, i, targets[i], speeds[speed_idx[i]], k, targets[k],
                             speeds[speed_idx[k]], separation)
                    for i in range(N) for k in range(i)):
                continue
            best, best_solution = total, (targets, speed_idx)
    if best_solution is None:
        return Reorganization((), (), math.inf, (), visited, "infeasible", "exhaustive")
    targets, speed_idx = best_solution
    chosen = tuple(speeds[d] for d in speed_idx)
    paths = tuple(_motion(A, F, i, targets[i], chosen[i]) for i in range(N))
    return Reorganization(tuple(targets), chosen, float(best), paths, visited, "optimal",
                          "exhaustive")
