"""Chapter 7: the two layers' costs per step, and the offline cost of the explicit laws.

1. Formation layer: the explicit PWA law (7.27) looked up at the formation errors met along
   the seeded diamond run, against DAQP solving the same QP (7.22)-(7.26) online.
2. Trajectory layer: IPOPT's per-step solve of (7.17) along the same run, against the
   sampling time delta it has to fit in.
3. Offline: the time PPOPT takes for the explicit law, for horizons N = 2, 3, 4.
"""

import time

import numpy as np

from thesislib import formation as fm
from thesislib.explicit import solve_online

diamond = fm.Formation.diamond()
laws = fm.formation_laws(diamond)
run = fm.simulate(diamond, fm.scattered_placement(diamond, seed=1), goal=(16.0, 4.0, 0.245),
                  t_final=20.0, laws=laws, check_online=False)

law = laws["L"]
errors = np.vstack([v.error[:-1] for v in run.vehicles.values()])
repeats = 5
start = time.perf_counter()
for _ in range(repeats):
    looked_up = [law.control(e)[0] for e in errors]
lookup = (time.perf_counter() - start) / (repeats * len(errors))
start = time.perf_counter()
for _ in range(repeats):
    hint = None
    for e in errors:  # in run order per vehicle: the previous step's region is tried first
        du, _, hint = law.lookup(e, hint)
hinted = (time.perf_counter() - start) / (repeats * len(errors))
start = time.perf_counter()
for _ in range(repeats):
    online = [solve_online(law.qp, e) for e in errors]
qp_time = (time.perf_counter() - start) / (repeats * len(errors))
worst = max(float(np.max(np.abs(a - b.U[:2]))) for a, b in zip(looked_up, online, strict=True)
            if b.success)
print(f"formation layer, {len(errors)} formation errors of the seeded diamond run "
      f"({law.law.region_count} regions, max |du_explicit - du_online| = {worst:.1e}):")
print(f"  online QP (DAQP)                     : {qp_time * 1e6:7.1f} us per step")
print(f"  explicit law, search every region    : {lookup * 1e6:7.1f} us per step "
      f"({qp_time / lookup:.1f}x faster)")
print(f"  explicit law, previous region first  : {hinted * 1e6:7.1f} us per step "
      f"({qp_time / hinted:.1f}x faster)")

solves = run.solve_times[np.array([s != "arrived" for s in run.statuses])]
delta = fm.TrajectoryLayerDesign().delta
print(f"trajectory layer, {len(solves)} IPOPT solves of (7.17) along the run:")
print(f"  median {np.median(solves) * 1e3:.1f} ms, 95th percentile "
      f"{np.percentile(solves, 95) * 1e3:.1f} ms, max {solves.max() * 1e3:.1f} ms against "
      f"delta = {delta * 1e3:.0f} ms (median uses {np.median(solves) / delta:.0%} of delta)")

print("offline, explicit law of one vehicle (PPOPT graph algorithm):")
for N in (2, 3, 4):
    one = fm.formation_laws(diamond, fm.FormationLayerDesign(N=N))["L"].law
    print(f"  N = {N}: {one.region_count:4d} regions in {one.offline_time:6.2f} s")
