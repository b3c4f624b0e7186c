"""Chapter 8 timings, in one run, with the ratios the book's goals name.

Fast calls are timed as the median of several, after a warm-up call.

1. N = 6, 3 speeds, no separation: the DP against exhaustive search (both exact).
2. N = 12, no separation: the assignment method against the DP (goal: at least 100x).
3. N = 8, 3 speeds, separation 15: the MILP against branch and bound (both exact), and the DP.
4. N = 12, 3 speeds, separation 15: the MILP (goal: optimal in under 10 s).
5. N = 1000, no separation: the assignment method (goal: under 2 s).
6. N = 20, 30, 50 on ``random_instance(seed, N, side=300, spacing=20)``, 3 speeds, separation
   15: the MILP with lazy conflict constraints (goals: N = 30 optimal or within 1 % in 10 s;
   N = 50 feasible with a proven gap in 30 s), and at N = 20 against the same MILP with every
   conflict constraint written before the first solve.
"""

import math
import time

import numpy as np

from thesislib import reorg
from thesislib.reorg import problem as reorg_problem
from thesislib.reorg import solvers

SPEEDS = (1.0, 0.75, 0.5)
EPSILON = 15.0


def timed(repeats=1, **kwargs):
    """The result and the median wall time of ``repeats`` calls (after one warm-up call when
    repeating, so that lazy imports are not timed)."""
    if repeats > 1:
        reorg.reorganize(**kwargs)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = reorg.reorganize(**kwargs)
        times.append(time.perf_counter() - start)
    return result, sorted(times)[len(times) // 2]


def instance(seed, n):
    starts, targets, _ = reorg.random_instance(seed, n, side=180 * math.sqrt(n), spacing=2 * EPSILON)
    return dict(starts=starts, targets=targets)


problem = instance(3, 6)
dp, dp_time = timed(**problem, speeds=SPEEDS)
brute, brute_time = timed(**problem, speeds=SPEEDS, method="exhaustive")
assert abs(dp.time - brute.time) < 1e-9
print("N = 6, 3 speeds, no separation (both exact):")
print(f"  DP         : {dp_time * 1e3:9.1f} ms, {dp.states_visited:7d} states")
print(f"  exhaustive : {brute_time * 1e3:9.1f} ms, {brute.states_visited:7d} candidates")
print(f"  ratio exhaustive / DP: {brute_time / dp_time:.0f}x")

problem = instance(12, 12)
dp, dp_time = timed(repeats=5, **problem)
fast, fast_time = timed(repeats=21, **problem, method="assignment")
assert abs(dp.time - fast.time) < 1e-9 * dp.time
print("N = 12, no separation (both exact):")
print(f"  DP         : {dp_time * 1e3:9.1f} ms, {dp.states_visited:7d} states")
print(f"  assignment : {fast_time * 1e3:9.2f} ms, {fast.states_visited:7d} matchings")
print(f"  ratio DP / assignment: {dp_time / fast_time:.0f}x (goal: at least 100x)")

problem = instance(8, 8)
dp, dp_time = timed(**problem, speeds=SPEEDS, separation=EPSILON)
bnb, bnb_time = timed(**problem, speeds=SPEEDS, separation=EPSILON, method="branch_and_bound")
exact, exact_time = timed(**problem, speeds=SPEEDS, separation=EPSILON, method="milp")
assert abs(bnb.time - exact.time) < 1e-9 * exact.time
print(f"N = 8, 3 speeds, separation {EPSILON:g}:")
print(f"  DP with collisions : {dp_time:7.3f} s, value {dp.time:.2f}, {dp.status}")
print(f"  branch and bound   : {bnb_time:7.3f} s (includes its DP start), value {bnb.time:.2f}, "
      f"{bnb.status}")
print(f"  MILP (HiGHS)       : {exact_time:7.3f} s, value {exact.time:.2f}, {exact.status}")
print(f"  ratio branch and bound / MILP: {bnb_time / exact_time:.0f}x")

problem = instance(12, 12)
exact, exact_time = timed(**problem, speeds=SPEEDS, separation=EPSILON, method="milp",
                          time_limit=60.0)
print(f"N = 12, 3 speeds, separation {EPSILON:g}:")
print(f"  MILP: {exact_time:.2f} s, {exact.status}, gap {exact.gap:.1e} "
      f"(goal: optimal in under 10 s; the DP would visit "
      f"{reorg.dp_state_estimate(12, 12, 3, True):.2e} states)")

problem = instance(1000, 1000)
fast, fast_time = timed(**problem, method="assignment")
print("N = 1000, no separation:")
print(f"  assignment: {fast_time:.2f} s, {fast.status}, {fast.states_visited} matchings "
      "(goal: under 2 s)")

print("Separation 15, 3 speeds, random_instance(seed, N, side=300, spacing=20):")
for n, limit, goal in ((20, 60.0, "optimal"), (30, 10.0, "optimal or gap <= 1 % in <= 10 s"),
                       (50, 30.0, "feasible with a proven gap in <= 30 s")):
    starts, targets, _ = reorg.random_instance(0, n, side=300, spacing=20)
    result, wall = timed(starts=starts, targets=targets, speeds=SPEEDS, separation=EPSILON,
                         method="milp", time_limit=limit)
    print(f"  N = {n:2d}, time_limit {limit:4.0f} s: {wall:6.2f} s, {result.status}, gap "
          f"{result.gap:.1e} (goal: {goal})")

print("A crowded scene (N = 16, random_instance(3, 16, side=260, spacing=40), separation 30):")
starts, targets, _ = reorg.random_instance(3, 16, side=260, spacing=40)
crowded = reorg_problem._Instance(np.asarray(starts, float), np.asarray(targets, float), SPEEDS, 30.0,
                                  "max_time", ())
walls = {}
for conflicts in ("lazy", "eager"):
    start = time.perf_counter()
    found = solvers._milp(crowded, None, conflicts=conflicts)
    walls[conflicts] = time.perf_counter() - start
    print(f"  conflicts {conflicts:5s}: {walls[conflicts]:6.2f} s, {found.status}, value "
          f"{found.time:.2f}")
print(f"  ratio every conflict written first / lazy: {walls['eager'] / walls['lazy']:.0f}x")
