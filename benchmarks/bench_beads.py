"""The bead tether's integration: run time, error against a converged reference, conserved quantities.

Fig. 4 system (msg_configs/paper_fig4.yaml) with a 0.5 mm Dyneema-class tether (tether_sim.core.tether.DYNEEMA)
as beads, N = 20, ``--orbits`` orbits by the compiled Radau IIA (core/integrators/beads_radau.py), against
baselines measured in the same run: the rigid tether with the same mass and drag, and scipy's Radau (sparse
LU, the same equations, a straight start) over ``--scipy-orbits``; the straight start without and with
damping (zeta 0.05) over ``--straight-orbits``.  Then the error of that run against a
reference (N = 40 at rtol 1e-9, atol 1e-5 m, and N = 20 at the same tolerance to separate the integration
error from the discretisation), the Jacobi integral (B3) over the whole run without drag (1 mm Dyneema,
N = 20, target 1e-9 relative), the damping work against the Jacobi loss, and the stiff light limit (beads
with Hill gravity against the rigid model, 3 orbits, a table in N and EA).

    PYTHONPATH=. python benchmarks/bench_beads.py [--orbits 10] [--scipy-orbits 0.25] [--straight-orbits 1.5]
        [--no-reference] [--reference-segments 40] [--no-limit-table] [--run-only]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from tether_sim.core import beads
from tether_sim.core import tether as tt
from tether_sim.core.results import IntegrationError
from tether_sim.core.simulation import Simulation

TWO_PI = 2.0 * math.pi


def dyneema(d_m: float) -> dict[str, Any]:
    lam, ea = tt.DYNEEMA[d_m]
    return {"tether_diameter_m": d_m, "tether_linear_density_kg_m": lam, "tether_axial_stiffness_n": ea,
            "tether_drag_coefficient": 2.2}


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def bead_sim(n: int, orbits: float, **extra: Any) -> Simulation:
    return Simulation.from_scenario("paper_fig4", orbits=orbits, tether_model="beads", tether_segments=n,
                                    **{**dyneema(0.5e-3), **extra})


def run_beads(sim: Simulation, **kw: Any) -> tuple[beads.BeadRun, float]:
    t0 = time.perf_counter()
    run = beads.integrate(beads.BeadModel.from_sim(sim, hill=kw.pop("hill", False)), sim, **kw)
    return run, time.perf_counter() - t0


def first_crossing_orbit(run: beads.BeadRun, psi0: float) -> float:
    return (run.crossings[0][0] - psi0) / TWO_PI if run.crossings else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=10.0)
    ap.add_argument("--scipy-orbits", type=float, default=0.25)
    ap.add_argument("--straight-orbits", type=float, default=1.5, help="span of the straight-start runs")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--reference-segments", type=int, default=40)
    ap.add_argument("--no-limit-table", action="store_true")
    ap.add_argument("--run-only", action="store_true", help="the baselines and the run, nothing after")
    args = ap.parse_args()
    print(f"load average at start: {load()}")
    run_beads(bead_sim(20, 0.01))  # compile / warm the kernels
    run_beads(bead_sim(4, 0.005), method="scipy")

    # baselines of the same run
    rsim = Simulation.from_scenario("paper_fig4", orbits=args.orbits, **dyneema(0.5e-3))
    rsim.run()
    t0 = time.perf_counter()
    rigid = rsim.run()
    t_rigid = time.perf_counter() - t0
    ssim = bead_sim(20, args.scipy_orbits)
    _, t_scipy = run_beads(ssim, method="scipy", start="straight")
    _, t_ours_short = run_beads(ssim, start="straight")
    print(f"baselines: rigid (0.5 mm, mass + drag) {args.orbits:g} orbits {t_rigid:.3f} s; beads N = 20 over "
          f"{args.scipy_orbits:g} orbit (straight start): scipy Radau {t_scipy:.2f} s, compiled {t_ours_short:.3f} s "
          f"({t_scipy / t_ours_short:.0f}x)  [load {load()}]")

    # the run
    sim = bead_sim(20, args.orbits)
    run, t_run = run_beads(sim)
    period_s = TWO_PI / sim.config.omega_rad_s
    t_scipy_all = t_scipy * args.orbits / args.scipy_orbits
    print(f"beads N = 20, 0.5 mm, {args.orbits:g} orbits: {t_run:.2f} s ({args.orbits * period_s / t_run:.0f}x real "
          f"time), {run.steps} steps ({run.steps / args.orbits:.0f} per orbit), {run.rejected} rejected, "
          f"{run.rhs_calls} right-hand sides; x rigid {t_run / t_rigid:.0f}; scipy extrapolated "
          f"{t_scipy_all:.0f} s (x{t_scipy_all / t_run:.0f})  [load {load()}]")
    fc = first_crossing_orbit(run, sim.psi_start)
    rfc = rigid.first_crossing.orbit if rigid.first_crossing else math.nan
    print(f"  first crossing: beads {fc:.5f}, rigid {rfc:.5f}; max bow {beads.shape(run.states[-1], 20)[1]:.2f} m "
          f"(end)")
    if args.run_only:
        print(f"load average at end: {load()}")
        return
    for zeta in (0.0, 0.05):  # a straight start rings; undamped, its segment modes must be resolved (slow)
        try:
            straight, t_straight = run_beads(bead_sim(20, args.straight_orbits, tether_damping_ratio=zeta),
                                             start="straight")
            print(f"  started straight, zeta {zeta:g}, {args.straight_orbits:g} orbits: {t_straight:.2f} s, "
                  f"{straight.steps} steps, first crossing {first_crossing_orbit(straight, sim.psi_start):.5f}  "
                  f"[load {load()}]")
        except IntegrationError as exc:
            print(f"  started straight, zeta {zeta:g}: {exc}")

    if not args.no_reference:
        ref_tol = {"rtol": 1e-9, "atol_m": 1e-5}
        tight, t_tight = run_beads(sim, **ref_tol)
        nr = args.reference_segments
        ref, t_ref = run_beads(bead_sim(nr, args.orbits), **ref_tol)
        orbit = (run.psi - sim.psi_start) / TWO_PI
        print(f"reference N = {nr} (rtol 1e-9, atol 1e-5 m): {t_ref:.1f} s; N = 20 at that tolerance {t_tight:.1f} s"
              f"  [load {load()}]")
        pairs = (("N = 20 vs N = 20 tight (integration)", tight), (f"N = 20 vs N = {nr} tight (total)", ref))
        for name, other in pairs:
            d = np.abs(run.chord[:, 0] - other.chord[:, 0])
            cols = "  ".join(f"<= {k:g} orbits {np.max(d[orbit <= k]):.2e}" for k in (1, 3, 5, args.orbits))
            dl = np.max(np.abs(run.chord[:, 4] - other.chord[:, 4]))
            print(f"  {name}: max |d theta| rad {cols}; |d l| max {dl:.2e} m; first crossing "
                  f"{first_crossing_orbit(other, sim.psi_start) - fc:+.2e} orbit")

    # conserved quantities over the whole run, no drag
    lam, ea = tt.DYNEEMA[1e-3]
    jsim = Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=20,
                                    tether_linear_density_kg_m=lam, tether_axial_stiffness_n=ea,
                                    rho_day_kg_m3=0.0, rho_night_kg_m3=0.0, initial_theta_deg=20.0,
                                    orbits=args.orbits)
    jm = beads.BeadModel.from_sim(jsim)
    jrun, t_j = run_beads(jsim, rtol=1e-10, atol_m=1e-6)
    rest = jm.rest_lengths(1000.0)
    js = np.array([beads.jacobi(jm, s, rest) for s in jrun.states])
    drift = np.max(np.abs(js - js[0])) / np.max(np.abs(js))
    print(f"Jacobi (B3), 1 mm N = 20, no drag/damping/reel, {args.orbits:g} orbits (rtol 1e-10, atol 1e-6 m): "
          f"max |J - J0| / max |J| = {drift:.2e} (target 1e-9: {'met' if drift < 1e-9 else 'NOT met'}), {t_j:.1f} s")
    dsim = Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=4,
                                    tether_linear_density_kg_m=5e-3, tether_axial_stiffness_n=200.0,
                                    tether_damping_ratio=0.5, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                    initial_theta_deg=20.0, orbits=args.orbits)
    dm = beads.BeadModel.from_sim(dsim)
    drun, t_d = run_beads(dsim, rtol=1e-10, atol_m=1e-6)
    js = np.array([beads.jacobi(dm, s, dm.rest_lengths(1000.0)) for s in drun.states])
    work = drun.states[:, -1]
    print(f"damping work (N = 4, EA 200 N, zeta 0.5): Jacobi loss {js[0] - js[-1]:.4e} J, work {work[-1]:.4e} J, "
          f"max |J - J0 + W| / max |J| = {np.max(np.abs(js - js[0] + work)) / np.max(np.abs(js)):.2e} ({t_d:.1f} s)")

    if not args.no_limit_table:
        print("stiff light limit: beads (Hill gravity, lambda = 1e-6 kg/m) vs the rigid model with the same tether "
              "mass, 3 orbits, max |d theta| rad (run s)")
        rig = Simulation.from_scenario("paper_fig4", orbits=3.0, tether_linear_density_kg_m=1e-6).run()
        eas = (1e4, 1e5, 1e6)
        print("  N \\ EA (N) " + "".join(f"{ea:>20.0e}" for ea in eas))
        for n in (2, 4, 8):
            row = []
            for ea in eas:
                lsim = Simulation.from_scenario("paper_fig4", orbits=3.0, tether_model="beads", tether_segments=n,
                                                tether_linear_density_kg_m=1e-6, tether_axial_stiffness_n=ea)
                try:
                    br, t = run_beads(lsim, hill=True)
                except IntegrationError:
                    row.append(f"{'step too small':>20s}")
                    continue
                err = np.max(np.abs(np.interp(rig.psi, br.psi, br.chord[:, 0]) - rig.theta))
                row.append(f"{err:12.2e} ({t:4.1f} s)")
            print(f"  {n:10d} " + "".join(row))
    print(f"load average at end: {load()}")


if __name__ == "__main__":
    main()
