"""What the slack search costs the paper's Taylor path (a script, not a test).

``Simulation.run()`` of paper_fig4 over 2000 orbits (362,001 samples, both density models) against the same
run's slack screen alone (``taylor_run.first_slack`` on its samples: one sin and cos per sample and the |T''|
bound; no step of this run needs the search), measured in the same process.  Numba is warmed up first;
timings are the fastest of ``--repeat``.  State the load average with the numbers (a shared machine).

Run from the repository root::

    .venv/bin/python benchmarks/bench_slack.py [--orbits 2000] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import time

from tether_sim.core.integrators import taylor_run
from tether_sim.core.simulation import Simulation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=2000.0)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    for model in ("two_level", "smooth"):
        sim = Simulation.from_scenario("paper_fig4", orbits=a.orbits, density_model=model)
        res = sim.run()
        args = (res.psi, res.theta, res.theta_prime, res.psi.size, sim.psi1, sim.c_day, sim.c_night,
                sim.model.width_rad)
        assert taylor_run.first_slack(*args)[0] == -1 and not res.slack_events
        t_run = t_screen = float("inf")
        for _ in range(a.repeat):
            t = time.perf_counter()
            sim.run()
            t_run = min(t_run, time.perf_counter() - t)
            t = time.perf_counter()
            taylor_run.first_slack(*args)
            t_screen = min(t_screen, time.perf_counter() - t)
        print(f"{model}: {res.psi.size} samples, run {t_run * 1e3:.1f} ms, of which the slack screen "
              f"{t_screen * 1e3:.1f} ms ({t_screen / t_run:.1%}; {t_screen / res.psi.size * 1e9:.0f} ns a sample)")


if __name__ == "__main__":
    main()
