"""Generic rank of the car-like accessibility distribution: seeded numerical evaluation
(what ``thesislib.lie.generic_rank`` does) against SymPy's exact ``Matrix.rank(simplify=True)``.

Prints both times and their ratio, in one run.
"""

import time

import sympy as sp

from thesislib import lie, models


def best_of(function, repeats=3):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


car = models.car_like()
q, _ = car.symbols()
basis, _ = lie.accessibility_distribution(car.input_fields(), q)
matrix = sp.Matrix.hstack(*basis)

numeric_time, numeric_rank = best_of(lambda: lie.generic_rank(basis, q))
symbolic_time, symbolic_rank = best_of(lambda: matrix.rank(simplify=True))
assert numeric_rank == symbolic_rank == 4, (numeric_rank, symbolic_rank)

print(f"car-like accessibility distribution, rank {numeric_rank}")
print(f"  thesislib.lie.generic_rank (seeded numeric): {1e3 * numeric_time:8.2f} ms")
print(f"  sympy Matrix.rank(simplify=True)           : {1e3 * symbolic_time:8.2f} ms")
print(f"  ratio symbolic / numeric                   : {symbolic_time / numeric_time:8.1f}x")
