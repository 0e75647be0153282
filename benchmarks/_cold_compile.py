"""Child of benchmarks/bench_core.py: import, first run() and first simulate_batch() times in a fresh process.

Prints three numbers (seconds); run with an empty NUMBA_CACHE_DIR to measure compilation.
"""

import time

t0 = time.perf_counter()
from tether_sim.core.batch import simulate_batch  # noqa: E402
from tether_sim.core.simulation import Simulation  # noqa: E402

t1 = time.perf_counter()
s = Simulation.from_scenario("paper_fig4")
s.run()
t2 = time.perf_counter()
simulate_batch([s.psi1], [s.c_day], [s.c_night], 1.0, s.step_rad)
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
