"""Where the paper_fig4 day density rho_1 comes from: crossing orbit vs rho_1 (a script, not a test).

The paper gives rho_2 = 1.04e-9 kg/m^3 at h = 160 km but not rho_1.  This
script integrates Eq. (1) from the paper's initial condition (Psi = -Psi1,
theta = theta_01, theta' = 0) for a grid of rho_1 with the batch kernel,
reports every contiguous band of rho_1 whose first crossing of the local
horizontal falls in the ninth orbit (8 <= orbit < 9), bisects the edges of
the widest band, and prints a table of first-crossing orbit vs rho_1.

Run from the repository root::

    .venv/bin/python benchmarks/scan_fig4_rho.py            # full scan (~15 s)
    .venv/bin/python benchmarks/scan_fig4_rho.py --quick    # 10x coarser grid (~3 s)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tether_sim.core.simulation import Simulation
from tether_sim.studies.scans import sensitivity_scan

ORBITS = 30.0  # "never crosses" means: not within 30 orbits


def crossing_orbits(sim: Simulation, rho_day: np.ndarray, orbits: float = ORBITS) -> np.ndarray:
    """First-crossing orbit for every rho_1 (NaN: no crossing in ``orbits``), paper initial condition."""
    return sensitivity_scan({**sim.params, "orbits": orbits}, np.asarray(rho_day, dtype=float))


def in_ninth(o: np.ndarray) -> np.ndarray:
    """True where the first crossing is during the ninth orbit."""
    return (o >= 8.0) & (o < 9.0)


def bisect_edge(sim: Simulation, inside: float, outside: float, tol: float = 1e-17) -> tuple[float, float]:
    """Narrow [inside, outside] around the edge of the ninth-orbit band; returns the final pair."""
    while abs(outside - inside) > tol:
        mid = 0.5 * (inside + outside)
        if in_ninth(crossing_orbits(sim, np.array([mid])))[0]:
            inside = mid
        else:
            outside = mid
    return inside, outside


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="grid spacing 1e-13 instead of 1e-14 kg/m^3")
    args = ap.parse_args()
    sim = Simulation.from_scenario("paper_fig4")
    print(f"h = {sim.params['altitude_km']:g} km, rho_2 = {sim.model.rho_night:.4e} kg/m^3, "
          f"step {sim.params['step_deg']:g} deg, scan horizon {ORBITS:g} orbits")

    spacing = 1e-13 if args.quick else 1e-14
    rho = 1.08e-9 + spacing * np.arange(int(round(0.06e-9 / spacing)) + 1)
    t0 = time.perf_counter()
    o = crossing_orbits(sim, rho)
    print(f"grid: {rho.size} values of rho_1 in [{rho[0]:.4e}, {rho[-1]:.4e}], spacing {spacing:.0e} "
          f"({time.perf_counter() - t0:.1f} s)")

    idx = np.flatnonzero(in_ninth(o))
    bands = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if idx.size else []
    print("\nbands of rho_1 with the first crossing in the ninth orbit (grid points):")
    for band in bands:
        print(f"  {rho[band[0]]:.5e} .. {rho[band[-1]]:.5e}  ({band.size} points)")
    main_band = max(bands, key=len)
    lo_in, lo_out = bisect_edge(sim, rho[main_band[0]], rho[main_band[0] - 1])
    hi_in, hi_out = bisect_edge(sim, rho[main_band[-1]], rho[main_band[-1] + 1])
    print(f"\nwidest band, edges bisected to 1e-17: [{lo_in:.8e}, {hi_in:.8e}] kg/m^3 "
          f"(width {hi_in - lo_in:.3e}, {100 * (hi_in - lo_in) / lo_in:.2f} %), midpoint {0.5 * (lo_in + hi_in):.6e}")
    print(f"  just outside: rho_1 = {lo_out:.8e} -> orbit {crossing_orbits(sim, np.array([lo_out]))[0]:.7f}, "
          f"rho_1 = {hi_out:.8e} -> orbit {crossing_orbits(sim, np.array([hi_out]))[0]:.7f}")
    chosen = sim.model.rho_day
    print(f"paper_fig4 rho_1 = {chosen:.4e} kg/m^3 -> first crossing at orbit "
          f"{crossing_orbits(sim, np.array([chosen]))[0]:.4f}")

    table = np.round(np.arange(1.080e-9, 1.14001e-9, 0.002e-9), 15)
    table = np.unique(np.concatenate([table, np.round(np.arange(1.1160e-9, 1.12001e-9, 0.0005e-9), 16),
                                      [lo_in, hi_in, chosen, 1.0999e-9, 1.1137e-9, 1.1183e-9, 1.1229e-9]]))
    to = crossing_orbits(sim, table)
    print("\n| rho_1 (kg/m^3) | rho_1/rho_2 | first crossing orbit |")
    print("|---|---|---|")
    for r, x in zip(table, to):
        cell = f"none in {ORBITS:g}" if np.isnan(x) else f"{x:.4f}"
        note = " (band edge)" if r in (lo_in, hi_in) else " (paper_fig4)" if r == chosen else ""
        print(f"| {r:.8g}{note} | {r / sim.model.rho_night:.5f} | {cell} |")


if __name__ == "__main__":
    main()
