"""Chapter 6 timings: the per-step solve of the point-stabilisation MPC over a 20 s run from
(0, 1, pi/2), warm-started from the shifted previous solution, against the same solver
cold-started from the k_aux guess at every step (the named alternative), and against the
sampling time delta = 0.1 s; then the same figures for path following.  One run.
"""

import time

import numpy as np

from thesislib import mpc, pathfollow

DELTA = 0.1
Q0 = np.array([0.0, 1.0, np.pi / 2])


class ColdStart:
    """The same optimiser, but never told about its previous solution."""

    def __init__(self, inner):
        self.inner, self.delta, self.model = inner, inner.delta, inner.model
        self.fallback_law, self.running_cost = inner.fallback_law, inner.running_cost

    def solve(self, t, q, previous=None):
        return self.inner.solve(t, q, None)


def report(name, solve_times, wall):
    median, p95 = np.median(solve_times), np.percentile(solve_times, 95)
    print(f"  {name:34s}: median {1e3 * median:6.2f} ms, 95th pct {1e3 * p95:6.2f} ms, "
          f"median / delta = 1/{DELTA / median:4.0f}; whole 20 s loop {wall:5.2f} s")
    return median


print("point stabilisation (Section 6.2), 200 sampling intervals of 0.1 s")
optimizer = mpc.stabilizer()
start = time.perf_counter()
warm = mpc.run_mpc(optimizer, Q0, 20.0)
warm_wall = time.perf_counter() - start
start = time.perf_counter()
cold = mpc.run_mpc(ColdStart(optimizer), Q0, 20.0)
cold_wall = time.perf_counter() - start
m_warm = report("IPOPT, warm-started", warm.solve_times, warm_wall)
m_cold = report("IPOPT, cold-started (k_aux guess)", cold.solve_times, cold_wall)
print(f"  warm start speed-up of the median solve: {m_cold / m_warm:.1f}x "
      f"(goal: median <= delta/50 = 2 ms; whole loop < 2 s)")

print("path following (Section 6.3), figure eight, 36 s, noisy plant")
for label, options in (("QP (DAQP), constant nu", {}),
                       ("QP (DAQP), optimised nu", {"speed_bounds": (1.0, 8.0), "speed_weight": 0.01})):
    start = time.perf_counter()
    run = pathfollow.follow(pathfollow.figure_eight(), [0.55, 0.1, 0.0], 36.0, seed=0, **options)
    report(label, run.solve_times, time.perf_counter() - start)
    print("    (the loop time above is for the 36 s run)")
