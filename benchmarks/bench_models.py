"""Evaluating a model's right-hand side on many states: one vectorised NumPy call
(``KinematicModel.f`` with a batch axis) and CasADi's ``Function.map`` against a Python loop
over single states (the named alternative).  Prints the times and ratios, in one run.
"""

import time

import numpy as np

from thesislib import models

K = 20_000
rng = np.random.default_rng(0)
Q = rng.uniform(-1.0, 1.0, size=(3, K))
U = rng.uniform(-1.0, 1.0, size=(2, K))
model = models.unicycle


def timed(function, repeats=3):
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


loop_time, loop = timed(lambda: np.column_stack([model.f(Q[:, k], U[:, k]) for k in range(K)]), 1)
numpy_time, batch = timed(lambda: model.f(Q, U))
mapped = model.casadi_function().map(K)
casadi_time, cas = timed(lambda: np.asarray(mapped(Q, U)))
assert np.allclose(loop, batch) and np.allclose(batch, cas)

print(f"unicycle (2.17) right-hand side at {K} states")
print(f"  Python loop over states : {1e3 * loop_time:9.2f} ms")
print(f"  NumPy vectorised        : {1e3 * numpy_time:9.2f} ms  "
      f"({loop_time / numpy_time:7.0f}x faster than the loop)")
print(f"  CasADi Function.map     : {1e3 * casadi_time:9.2f} ms  "
      f"({loop_time / casadi_time:7.0f}x faster than the loop)")
