"""Chapter 8 timings, in one run: the DP against exhaustive search at N = 6 with 3 speeds
(no separation: both exact); the DP with separation and 3 speeds at N = 8 against the exact
branch and bound on the same instance.
"""

import time

import numpy as np

from thesislib import reorg

rng = np.random.default_rng(3)
speeds = (1.0, 0.75, 0.5)


def timed(**kwargs):
    start = time.perf_counter()
    result = reorg.reorganize(**kwargs)
    return result, time.perf_counter() - start


starts, targets = rng.uniform(0, 300, (6, 2)), rng.uniform(0, 300, (6, 2))
dp, dp_time = timed(starts=starts, targets=targets, speeds=speeds)
brute, brute_time = timed(starts=starts, targets=targets, speeds=speeds, method="exhaustive")
assert abs(dp.time - brute.time) < 1e-9
print("N = 6, 3 speeds, no separation (both exact):")
print(f"  DP         : {dp_time * 1e3:9.1f} ms, {dp.states_visited:7d} states")
print(f"  exhaustive : {brute_time * 1e3:9.1f} ms, {brute.states_visited:7d} candidates")
print(f"  ratio exhaustive / DP: {brute_time / dp_time:.0f}x (goal: at least 100x)")

starts, targets = rng.uniform(0, 480, (8, 2)), rng.uniform(0, 480, (8, 2))
dp, dp_time = timed(starts=starts, targets=targets, speeds=speeds, separation=15.0)
exact, exact_time = timed(starts=starts, targets=targets, speeds=speeds, separation=15.0,
                          method="branch_and_bound")
print("N = 8, 3 speeds, separation 15:")
print(f"  DP with collisions : {dp_time:6.2f} s (goal: under 10 s), value {dp.time:.2f}, {dp.status}")
print(f"  branch and bound   : {exact_time:6.2f} s (includes its DP start), value {exact.time:.2f}, "
      f"{exact.status}")
