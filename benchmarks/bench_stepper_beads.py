"""The beads tether in lockstep: the Stepper (the ROS simulator's path, one implicit solve per step with that
step's density) against the library's bead run (one solve per arc) on the same schedule: run time ratio and
the chord's difference.  1 mm Dyneema (tether_sim.core.tether.DYNEEMA), paper Fig. 4 system, drag at the
main body.

    PYTHONPATH=. python benchmarks/bench_stepper_beads.py [--segments 4 20] [--orbits 0.1]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from tether_sim.core.simulation import Simulation


def compare(n: int, orbits: float) -> str:
    """One line: steps, library and Stepper wall times, their ratio, max |dtheta|, |dphi|, |dl| over the run."""
    p = {"tether_model": "beads", "tether_segments": n, "tether_linear_density_kg_m": 4.59e-4,
         "tether_diameter_m": 1e-3, "tether_axial_stiffness_n": 5.18e4, "orbits": orbits}
    sim = Simulation.from_scenario("paper_fig4", **p)
    t = time.perf_counter()
    res = sim.run()
    t_lib = time.perf_counter() - t
    st = sim.stepper()
    rows = [st._row()]
    t = time.perf_counter()
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b))
        rows.append(st._row())
    t_step = time.perf_counter() - t
    r = np.array(rows)
    assert res.phi is not None and res.length_m is not None
    return (f"N={n:3d} orbits={orbits:g} steps={len(r) - 1:4d} library {t_lib:7.2f} s  Stepper {t_step:7.2f} s  "
            f"ratio {t_step / t_lib:5.2f}  max|dtheta| {np.max(np.abs(r[:, 1] - res.theta)):.2e} rad  "
            f"max|dphi| {np.max(np.abs(r[:, 3] - res.phi)):.2e} rad  "
            f"max|dl| {np.max(np.abs(r[:, 5] - res.length_m)):.2e} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[4, 20])
    ap.add_argument("--orbits", type=float, default=0.1)
    args = ap.parse_args()
    Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=2,
                             tether_linear_density_kg_m=4.59e-4, orbits=0.005).run()  # the kernels compiled
    print(f"load average {os.getloadavg()[0]:.2f}")
    for n in args.segments:
        print(compare(n, args.orbits))


if __name__ == "__main__":
    main()
