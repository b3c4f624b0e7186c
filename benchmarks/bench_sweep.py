"""thesislib.sweep in one run: a chapter 8 study (120 seeded random instances, the DP with a
separation against the MILP) serially and on this machine's cores, with the speed-up and a
check that both give the same results in the same order."""

import math
import os
import time

import numpy as np

from thesislib import reorg, sweep


def case(index, rng):
    n = int(rng.integers(4, 9))
    separation = float(rng.choice([5.0, 15.0, 30.0, 45.0]))
    starts, targets, obstacles = reorg.random_instance(rng, n, side=120 * math.sqrt(n),
                                                       spacing=separation,
                                                       n_obstacles=int(rng.integers(0, 3)))
    options = dict(speeds=(1.0, 0.75), separation=separation, obstacles=obstacles)
    dp = reorg.reorganize(starts, targets, **options)
    exact = reorg.reorganize(starts, targets, **options, method="milp")
    return dp.time, exact.time


CASES = range(120)
start = time.perf_counter()
serial = sweep.map(case, CASES, seed=5, n_jobs=1)
serial_time = time.perf_counter() - start
cores = os.cpu_count() or 1
start = time.perf_counter()
parallel = sweep.map(case, CASES, seed=5)
parallel_time = time.perf_counter() - start
assert parallel == serial
gaps = [a / b - 1 for a, b in serial if np.isfinite(a) and np.isfinite(b)]
print(f"{len(CASES)} instances (DP against MILP), worst gap {max(gaps):.1%}")
print(f"  serial            : {serial_time:6.2f} s")
print(f"  {cores} processes (joblib): {parallel_time:6.2f} s, "
      f"speed-up {serial_time / parallel_time:.2f}x (ideal {cores}x), identical results")
