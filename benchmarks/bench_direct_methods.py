"""The piecewise-constant direct method (5.11), N = 100: IPOPT against SciPy's SLSQP on the
very same transcription (same variables, constraints, bounds, exact CasADi derivatives and
k_aux initial guess), in one run.  Prints both times, their ratio, and the thesis' 186 s.
"""

import time

import numpy as np
from scipy.optimize import minimize

from thesislib import ocp

THESIS_SECONDS = 186.0
method = ocp.DirectMethod("piecewise_constant", T=20.0, N=100, integrator="euler")
q0 = np.array(ocp.TEST_PROBLEM_Q0)

ipopt_times = []
for _ in range(5):
    result = method.solve(q0)
    ipopt_times.append(result.solve_time)
assert result.success, result.status
ipopt_time = float(np.median(ipopt_times))

functions = method.nlp_functions
lbx, ubx, lbg, ubg = method.bounds
w0 = method._decision_vector(q0, method.guess_parameters(q0))
bounds = [(None if np.isinf(lo) else lo, None if np.isinf(hi) else hi)
          for lo, hi in zip(lbx, ubx, strict=True)]
assert np.all(lbg == ubg), "the piecewise-constant NLP has equality constraints only"
constraints = [{
    "type": "eq",
    "fun": lambda w: np.asarray(functions["g"](w, q0)).ravel() - lbg,
    "jac": lambda w: np.asarray(functions["jac_g"](w, q0)),
}]
start = time.perf_counter()
slsqp = minimize(lambda w: float(functions["f"](w, q0)), w0, method="SLSQP",
                 jac=lambda w: np.asarray(functions["grad_f"](w, q0)).ravel(),
                 bounds=bounds, constraints=constraints, options={"maxiter": 1000, "ftol": 1e-10})
slsqp_time = time.perf_counter() - start

print("piecewise-constant direct method (5.11), Euler, N = 100 (604 variables, 404 equalities)")
print(f"  IPOPT (CasADi)        : {ipopt_time:8.3f} s  cost {result.cost:.6f}  {result.status}")
print(f"  SciPy SLSQP, same NLP : {slsqp_time:8.3f} s  cost {slsqp.fun:.6f}  {slsqp.message}")
print(f"  ratio SLSQP / IPOPT   : {slsqp_time / ipopt_time:8.1f}x")
print(f"  thesis (fmincon)      : {THESIS_SECONDS:8.1f} s  "
      f"({THESIS_SECONDS / ipopt_time:.0f}x the IPOPT time)")
if abs(slsqp.fun - result.cost) > 1e-6:
    print("  (the NLP is not convex: the two solvers stop at different local minima)")
