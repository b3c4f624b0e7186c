"""The explicit constrained-LQR law of Chapter 3 against solving the same QP online.

Double integrator (h = 1 s), N = 5, |u| <= 1, |q_i| <= 5, Q = I, R = 0.1: the explicit law
(PPOPT, computed once) is evaluated at 10 000 random feasible states, one call per state and
also as one batch, and compared with DAQP solving (3.43) at each state, in one run.
"""

import time

import numpy as np

from thesislib import explicit

A = np.array([[1.0, 1.0], [0.0, 1.0]])
B = np.array([[0.5], [1.0]])
qp = explicit.condensed_qp(A, B, np.eye(2), 0.1 * np.eye(1), N=5, u_min=-1, u_max=1,
                           x_min=-5, x_max=5)
law = explicit.solve_explicit(qp, [-5, -5], [5, 5])

rng = np.random.default_rng(0)
candidates = rng.uniform(-5, 5, size=(40_000, 2))
_, inside = law.evaluate_many(candidates)
states = candidates[inside][:10_000]
assert len(states) == 10_000

start = time.perf_counter()
online = [explicit.solve_online(qp, q) for q in states]
online_time = time.perf_counter() - start
assert all(s.success for s in online)

start = time.perf_counter()
one_by_one = [law.evaluate(q) for q in states]
explicit_time = time.perf_counter() - start

start = time.perf_counter()
batch, _ = law.evaluate_many(states)
batch_time = time.perf_counter() - start

worst = max(np.max(np.abs(a - b.U)) for a, b in zip(one_by_one, online, strict=True))
print(f"explicit law: {law.region_count} regions, offline solve {law.offline_time:.2f} s (PPOPT graph)")
print(f"10 000 feasible states, max |U_explicit - U_online| = {worst:.1e}")
print(f"  online QP (DAQP), one call per state  : {online_time * 1e6 / 1e4:8.2f} us per state")
print(f"  explicit law, one call per state      : {explicit_time * 1e6 / 1e4:8.2f} us per state "
      f"({online_time / explicit_time:.1f}x faster)")
print(f"  explicit law, one batch of 10 000     : {batch_time * 1e6 / 1e4:8.2f} us per state "
      f"({online_time / batch_time:.0f}x faster)")
