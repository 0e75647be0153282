"""Compile every numba kernel once into its on-disk cache (run by conftest.py, or by `make test` beside lint).

On a fresh clone the cache is empty, and node processes of both xdist workers would otherwise compile the
same kernels at the same time inside their tests' time limits.  Four processes at once, each with kernels of
its own (the paper's path and the batch lanes; the extended model and the rigid tether; the beads; the sensor
and estimator): a cold compile of all of them takes minutes of CPU.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_WARM_UP = ("""
import numpy as np
from tether_sim import Simulation, simulate_batch
for extra in ({}, {"density_model": "smooth"}):
    sim = Simulation.from_scenario("paper_fig4", orbits=0.3, **extra)
    sim.run()
    sim.stepper().advance(1.0e-9)
one = np.ones(4)
for threads in (False, True):
    simulate_batch(one * 1.79, one * 2.6, one * 2.4, 0.5, np.radians(2.0), threads=threads)
""", """
from tether_sim import Simulation
for name, extra in (("retrieve_160km", {}), ("paper_fig4", {"tether_diameter_m": 5e-4, "drag_altitude": "subsatellite",
                                                       "tether_linear_density_kg_m": 1.1e-4})):
    sim = Simulation.from_scenario(name, orbits=0.3, **extra)
    sim.run()
    sim.stepper().advance(1.0e-9)
""", """
from tether_sim import Simulation
Simulation.from_scenario("paper_fig4", orbits=0.01, tether_model="beads", tether_segments=2,
                         tether_linear_density_kg_m=1e-3).run()
""", """
import contextlib, io
from tether_sim.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    main(["simulate", "--scenario", "realistic", "--orbits", "0.05", "--json"])
""")


def warm_up() -> str | None:
    """Run the four warm-up processes at once; the failure's message, or None when all of them passed."""
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=REPO) for code in _WARM_UP]
    codes = [p.wait(timeout=900) for p in procs]
    bad = [c for c in codes if c != 0]
    return f"the numba warm-up failed (exit {bad[0]}): see its output above" if bad else None


if __name__ == "__main__":
    problem = warm_up()
    if problem:
        print(problem, file=sys.stderr)
    sys.exit(1 if problem else 0)
