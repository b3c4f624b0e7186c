"""Chapter 6 and 7 loops per step, per solver, against do-mpc and a plain CasADi script.

1. Point stabilisation (Section 6.2) from (0, 1, pi/2) for 20 s, the thesis' design: for every
   solver of ``thesislib.nlp`` as the library builds it (compiled when a C compiler is found)
   and for FATROP interpreted by CasADi's virtual machine (``jit=False``), the median, 95th
   percentile and largest time of one step (the optimiser's whole ``solve``: initial guess,
   solver, plan), the whole loop's wall time, the time to Sigma, the closed-loop cost and the
   build time (the first build compiles into an empty cache, the second loads from it).
   Beside them, in the same run: do-mpc 5.1 on the same OCP as far as it can state it, and a
   plain CasADi script (no library) solving the same NLP with IPOPT.
2. Where the time of one step goes, for the default solver.
3. The Chapter 7 trajectory layer per step, per solver.
4. Path following (Section 6.3): one QP per step at constant path speed, and with the speed
   optimised inside the same QP.

Each figure is printed with its ratio to delta = 100 ms; the goals of the project are printed
beside the figures they judge.
"""

import os
import tempfile
import time
import warnings

import casadi as ca
import numpy as np

from thesislib import feedback, formation, models, mpc, nlp, pathfollow, unicycle_mpc

warnings.filterwarnings("ignore", module="do_mpc")
# do-mpc's setup calls NumPy on CasADi values, which CasADi 3.8 warns about once.
warnings.filterwarnings("ignore", message=r"\s*casadi: a numpy function was called",
                        category=FutureWarning)
DELTA, T_FINAL = 0.1, 20.0
Q0 = np.array([0.0, 1.0, np.pi / 2])
SIGMA = feedback.TargetSet()
COMPILED = nlp.can_compile()
# An empty compile cache, so that the first build of each problem shows what compiling costs
# (removed when the benchmark ends).
CACHE = tempfile.TemporaryDirectory(prefix="thesislib-bench-")
os.environ["THESISLIB_CACHE_DIR"] = CACHE.name


def timed(optimizer):
    """Wrap ``optimizer.solve`` so that every call's wall time is recorded."""
    times = []
    solve = optimizer.solve

    def wrapper(t, q, previous=None):
        start = time.perf_counter()
        plan = solve(t, q, previous)
        times.append(time.perf_counter() - start)
        return plan

    optimizer.solve = wrapper
    return times


def line(name, steps, wall, entry=None, cost=None, extra=""):
    steps = np.asarray(steps)
    median, p95, worst = (1e3 * np.median(steps), 1e3 * np.percentile(steps, 95),
                          1e3 * steps.max())
    tail = "" if entry is None else f", Sigma at {entry:4.1f} s, cost {cost:.4f}"
    print(f"  {name:30s} median {median:5.2f} ms (delta/{DELTA / np.median(steps):4.0f}), "
          f"p95 {p95:5.2f}, max {worst:6.2f}; loop {wall:4.2f} s{tail}{extra}")
    return np.median(steps), np.percentile(steps, 95)


# -- 1. point stabilisation ------------------------------------------------------------------
print(f"1. point stabilisation (Section 6.2) from (0, 1, pi/2), {T_FINAL:.0f} s, "
      f"{int(T_FINAL / DELTA)} steps; times per step")
figures = {}
# The interpreted FATROP beside the default, unless the default is interpreted already.
variants = [(solver, None) for solver in nlp.SOLVERS] + [("fatrop", False)] * COMPILED
for solver, jit in variants:
    start = time.perf_counter()
    optimizer = unicycle_mpc.stabilizer(solver=solver, jit=jit)
    build = time.perf_counter() - start
    start = time.perf_counter()
    unicycle_mpc.stabilizer(solver=solver, jit=jit)
    rebuild = time.perf_counter() - start
    steps = timed(optimizer)
    start = time.perf_counter()
    run = mpc.run_mpc(optimizer, Q0, T_FINAL)
    wall = time.perf_counter() - start
    name = f"{solver}{'' if optimizer.compiled else ', interpreted'}"
    figures[name] = line(name, steps, wall, run.first_entry(SIGMA), run.closed_loop_cost,
                         f", {int(run.fallback.sum())} failed; build {build:.1f} s, "
                         f"again {rebuild:.2f} s")
    if solver == "ipopt":
        reference_name, reference_run = name, run
    if solver == "fatrop" and jit is None:
        default_name, default_steps, default_run = name, steps, run

# do-mpc on the same OCP, through the book's own adapter (the one chapter 9 compares with):
# do-mpc sums its stage cost at the sampling instants (the library integrates L over each
# interval) and has no terminal constraint, so S (6.6) is missing from its problem.
try:
    from thesislib.book.peers import DoMPCOptimizer

    do_mpc_optimizer = DoMPCOptimizer(unicycle_mpc.stabilizer())
except ImportError:  # pragma: no cover - do-mpc is pinned in environment.txt
    do_mpc_optimizer = None
if do_mpc_optimizer is not None:
    steps = timed(do_mpc_optimizer)
    start = time.perf_counter()
    run = mpc.run_mpc(do_mpc_optimizer, Q0, T_FINAL)
    figures["do-mpc"] = line("do-mpc 5.1 (IPOPT, no S)", steps, time.perf_counter() - start,
                             run.first_entry(SIGMA), run.closed_loop_cost)

# A plain CasADi script: the same stage-wise NLP written out by hand, IPOPT, no library.
design = unicycle_mpc.THESIS_DESIGN
N = int(round(unicycle_mpc.DEFAULT_TP / DELTA))
step = unicycle_mpc.stabilizer().interval
X = [ca.SX.sym(f"x{k}", 3) for k in range(N + 1)]
U = [ca.SX.sym(f"u{k}", 2) for k in range(N)]
p = ca.SX.sym("p", 3)
g, J = [], 0
for k in range(N):
    q_next, l_k = step(X[k], U[k])
    g += [X[k + 1] - q_next] + ([X[0] - p] if k == 0 else [])
    J += l_k
g.append(design.terminal_set.constraint(X[N]))
J += design.terminal_cost(X[N], ca, 1e-10)
w = ca.vertcat(*[v for k in range(N + 1) for v in ([X[k], U[k]] if k < N else [X[k]])])
n_terminal = design.terminal_set.constraint(X[N]).shape[0]
lbg = np.r_[np.zeros(3 * N + 3), -np.inf * np.ones(n_terminal)]
ubg = np.zeros(3 * N + 3 + n_terminal)
bounds = np.tile(np.r_[np.full(3, np.inf), 1.0, 1.0], N)
ubx = np.r_[bounds, np.full(3, np.inf)]
plain = ca.nlpsol("plain", "ipopt", {"x": w, "p": p, "f": J, "g": ca.vertcat(*g)},
                  {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8,
                                                  "warm_start_init_point": "yes",
                                                  "mu_strategy": "adaptive"}})
guess = np.r_[np.tile(np.r_[Q0, 0.0, 0.0], N), Q0]
state, steps, start = Q0.copy(), [], time.perf_counter()
for _ in range(int(round(T_FINAL / DELTA))):
    tic = time.perf_counter()
    solution = plain(x0=guess, p=state, lbx=-ubx, ubx=ubx, lbg=lbg, ubg=ubg)
    sol = np.asarray(solution["x"]).ravel()
    steps.append(time.perf_counter() - tic)
    control_k = sol[3:5]
    guess = np.r_[sol[5:], sol[-5:]]                       # shift by one stage
    state = models.simulate(models.unicycle, state, control_k[None, :], DELTA, 20).final
figures["plain"] = line("plain CasADi script, IPOPT", steps, time.perf_counter() - start)

default = figures[default_name]
print(f"  {default_name} (library default): median {1e3 * default[0]:.2f} ms, p95 "
      f"{1e3 * default[1]:.2f} ms (goals: median <= 1 ms, p95 <= 2 ms); "
      f"{figures['do-mpc'][0] / default[0]:.1f}x faster than do-mpc at the median "
      f"(goal: at least 5x), {figures[reference_name][0] / default[0]:.1f}x faster than IPOPT, "
      f"{figures['plain'][0] / default[0]:.1f}x faster than the plain script")
if COMPILED:
    interpreted = figures["fatrop, interpreted"]
    print(f"  compiled / interpreted FATROP: {default[0] / interpreted[0]:.2f} at the median, "
          f"{default[1] / interpreted[1]:.2f} at the 95th percentile")
same = (abs(default_run.closed_loop_cost / reference_run.closed_loop_cost - 1),
        abs(default_run.first_entry(SIGMA) - reference_run.first_entry(SIGMA)))
print(f"  same closed loop as IPOPT: cost within {100 * same[0]:.2f} % (tolerance 1 %), time "
      f"to Sigma within {same[1]:.1f} s (tolerance 0.3 s)")

# -- 2. where the time goes ------------------------------------------------------------------
print(f"2. one step of the default solver ({default_name}), averaged over steps 1-39 of the run")
stats_optimizer = unicycle_mpc.stabilizer()
plans = [stats_optimizer.solve(0.0, Q0)]
for q in default_run.q[1:40]:
    plans.append(stats_optimizer.solve(0.0, q, plans[-1]))
evaluations, solver_total, steps = 0.0, 0.0, []
for k in range(1, 40):
    tic = time.perf_counter()
    plan = stats_optimizer.solve(0.0, default_run.q[k], plans[k - 1])
    steps.append(time.perf_counter() - tic)
    stats = stats_optimizer._nlp.stats()
    evaluations += sum(v for key, v in stats.items() if key.startswith("t_wall_nlp_"))
    solver_total += plan.solve_time
step_mean, count = float(np.mean(steps)), len(steps)
print(f"  mean step {1e3 * step_mean:.2f} ms: function evaluations "
      f"{1e3 * evaluations / count:.2f} ms, linear algebra and solver "
      f"{1e3 * (solver_total - evaluations) / count:.2f} ms, Python around the solver "
      f"{1e3 * (step_mean - solver_total / count):.2f} ms")

# -- 3. the Chapter 7 trajectory layer -------------------------------------------------------
print("3. Chapter 7 trajectory layer (7.17) along the seeded diamond run, times per solve")
diamond = formation.Formation.diamond()
laws = formation.formation_laws(diamond)
goal = (16.0, 4.0, 0.245)
layer_figures = {}
for solver, jit in [("ipopt", None), ("fatrop", None)] + [("fatrop", False)] * COMPILED:
    layer = formation.TrajectoryLayer(goal, formation.TrajectoryLayerDesign(solver=solver,
                                                                            jit=jit))
    start = time.perf_counter()
    run = formation.simulate(diamond, formation.scattered_placement(diamond, seed=1), goal=goal,
                             t_final=20.0, laws=laws, trajectory_layer=layer,
                             check_online=False)
    solves = run.solve_times[np.array([s != "arrived" for s in run.statuses])]
    name = f"{solver}{'' if layer.optimizer.compiled else ', interpreted'}"
    layer_figures[name] = line(name, solves, time.perf_counter() - start,
                               extra=f", arrival {run.arrival_time:.1f} s, "
                                     f"{int(run.fallback.sum())} failed")
best = layer_figures[default_name]
print(f"  {default_name} (library default): median {1e3 * best[0]:.2f} ms (goal <= 2 ms), "
      f"p95 {1e3 * best[1]:.2f} ms (goal <= 5 ms)")

# -- 4. path following -----------------------------------------------------------------------
print("4. path following (Section 6.3), figure eight, 36 s, noisy plant; times per step")
path_figures = {}
for label, options in (("constant nu = 3", {}),
                       ("nu optimised in the QP", {"speed_bounds": (1.0, 8.0),
                                                   "speed_weight": 0.01})):
    start = time.perf_counter()
    run = pathfollow.follow(pathfollow.figure_eight(), [0.55, 0.1, 0.0], 36.0, seed=0, **options)
    path_figures[label] = line(label, run.solve_times, time.perf_counter() - start)
ratio = path_figures["nu optimised in the QP"][0] / path_figures["constant nu = 3"][0]
print(f"  optimised / constant speed, median step: {ratio:.2f} (goal: at most 1.5)")

# -- the spread of every loop as the book runs it (default solver) --------------------------
loops = {"point stabilisation": default[1], "Chapter 7 layer": best[1],
         **{f"path following, {label}": figure[1] for label, figure in path_figures.items()}}
print("95th percentile of each loop with the library's default solver: "
      + ", ".join(f"{name} {1e3 * p95:.2f} ms" for name, p95 in loops.items())
      + f" (goal: none above 5 ms; largest {1e3 * max(loops.values()):.2f} ms)")

# -- 5. a loaded machine: thread oversubscription ---------------------------------------------
# The path-following loop idle, then beside two processes that keep every core busy (one
# thread each, as a sweep's workers run): the library's loop (one BLAS thread,
# thesislib._threads) against the same loop with NumPy's default of one BLAS thread per core
# (what it had before).
print("5. path following on a loaded machine (two busy single-threaded processes beside it)")
import multiprocessing  # noqa: E402

from threadpoolctl import threadpool_limits  # noqa: E402


def busy(stop):
    """One core's worth of BLAS until ``stop`` is set (the load of a sweep's worker)."""
    a = np.random.default_rng(0).standard_normal((400, 400))
    with threadpool_limits(limits=1):
        while not stop.is_set():
            a = np.tanh(a @ a)


def path_step(loop):
    run = loop(pathfollow.figure_eight(), [0.55, 0.1, 0.0], 20.0, seed=0)
    return float(np.median(run.solve_times))


unlimited = pathfollow.follow.__wrapped__   # the loop without the library's thread limit
with threadpool_limits(limits=os.cpu_count()):
    idle = {"one BLAS thread (library)": path_step(pathfollow.follow),
            "a BLAS thread per core": path_step(unlimited)}
    stop = multiprocessing.Event()
    load = [multiprocessing.Process(target=busy, args=(stop,)) for _ in range(2)]
    for process in load:
        process.start()
    time.sleep(1.0)
    try:
        loaded = {"one BLAS thread (library)": path_step(pathfollow.follow),
                  "a BLAS thread per core": path_step(unlimited)}
    finally:
        stop.set()
        for process in load:
            process.join()
for name in idle:
    print(f"  {name:26s} median step idle {1e3 * idle[name]:5.2f} ms, loaded "
          f"{1e3 * loaded[name]:6.2f} ms: loaded / idle {loaded[name] / idle[name]:4.1f}")
print(f"  path-following step loaded / idle with the library's loop: "
      f"{loaded['one BLAS thread (library)'] / idle['one BLAS thread (library)']:.1f} "
      f"(goal: at most 2; with a thread per core "
      f"{loaded['a BLAS thread per core'] / idle['a BLAS thread per core']:.1f})")
