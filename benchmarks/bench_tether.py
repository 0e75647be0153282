"""A real tether on the paper's system: does the libration still cross the horizontal, and when?

Rigid tether with its mass and drag (core/tether.py, the extended integrator) for 0.5 and 1 mm Dyneema
(tether_sim.core.tether.DYNEEMA: braid class, fibre 975 kg/m^3, 110 GPa, 60 % fill; C_Dt = 2.2, a
free-molecular cylinder), with the drag at the main body and at each body's own altitude; the resonant
ballistic parameter of (10'); run times against the paper's rigid run; the beads model (core/beads.py) and
its error against a finer reference.  Prints a table and writes docs/img/tether.png.

The speed table (``--speed``; ``--speed-only`` skips the rest) times Simulation.run of paper_fig4 over its orbits
for the paper's rigid massless tether, 0.5 and 1 mm Dyneema (mass and drag), drag at the subsatellite's altitude
and both, each on the Taylor steps the library takes (core/integrators/rigid_tether_taylor.py) and on the RK8
steps (``Simulation.extended_taylor = False``), and the compiled kernels alone on their prebuilt schedules (the
paper's taylor_run.run, rigid_tether_taylor.run_steps), all in one interleaved loop, with the ratios to the
paper's run (goal: <= 1.5x) and the load average before and after.

    PYTHONPATH=. python benchmarks/bench_tether.py [--beads-orbits 3] [--no-beads] [--limit-table]
    PYTHONPATH=. python benchmarks/bench_tether.py --speed-only [--repeat 40]
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tether_sim.core import beads
from tether_sim.core import tether as tt
from tether_sim.core.integrators import taylor_run
from tether_sim.core.results import SimResult
from tether_sim.core.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent


def dyneema(d_m: float) -> dict[str, Any]:
    lam, ea = tt.DYNEEMA[d_m]
    return {"tether_diameter_m": d_m, "tether_linear_density_kg_m": lam, "tether_axial_stiffness_n": ea,
            "tether_drag_coefficient": 2.2}


def timed(sim: Simulation, repeat: int = 5) -> tuple[SimResult, float]:
    sim.run()  # compile / warm
    t0 = time.perf_counter()
    for _ in range(repeat):
        res = sim.run()
    return res, (time.perf_counter() - t0) / repeat


def resonant_ballistic(sim: Simulation, rho: float) -> float:
    """C_D A / (m l) of (10') at density ``rho`` with this run's tether (Eq. 2 turns C into it)."""
    p = sim.params
    r = sim.config.orbit_radius_m
    c_t = 0.5 * sim.tether.drag_per_rho * rho
    k_i = tt.inertia_ratio(p["tether_linear_density_kg_m"], p["tether_length_m"], p["mass_kg"])
    a = p["tether_length_m"] / (p["density_scale_height_km"] * 1e3) if sim.tether.at_subsatellite else 0.0
    c, _ = tt.resonant_drag_parameter(c_t, k_i, a)
    return 2.0 * c / (rho * r * r)


SPEED_GOAL = 1.5
"""Rigid tether with mass and drag: within 1.5x of the paper's rigid run (Simulation.run, the same orbits)."""


def speed_table(orbits: float, repeat: int) -> None:
    """The interleaved timing of the module docstring: median of ``repeat`` rounds per run."""
    cases: list[tuple[str, dict[str, Any]]] = [("paper (rigid, massless)", {})]
    for d in (0.5e-3, 1.0e-3):
        cases.append((f"{d * 1e3:g} mm Dyneema", dyneema(d)))
    cases.append(("drag at subsatellite altitude", {"drag_altitude": "subsatellite"}))
    for d in (0.5e-3, 1.0e-3):
        cases.append((f"{d * 1e3:g} mm Dyneema, drag at subsatellite", {**dyneema(d), "drag_altitude": "subsatellite"}))
    sims: dict[str, Simulation] = {}
    for name, kw in cases:
        sims[name] = Simulation.from_scenario("paper_fig4", orbits=orbits, **kw)
        if kw:
            rk8 = sims[name + " [RK8]"] = Simulation.from_scenario("paper_fig4", orbits=orbits, **kw)
            rk8.extended_taylor = False
    calls: dict[str, Callable[[], Any]] = {k: sim.run for k, sim in sims.items()}
    for name, kw in cases:  # the kernels alone, schedule and arrays built beforehand
        calls[name + " [kernel]"] = _kernel_call(sims[name], bool(kw))
    for f in calls.values():
        f()  # compile / warm
    times: dict[str, list[float]] = {k: [] for k in calls}
    load0 = Path("/proc/loadavg").read_text().split()[:3]
    for _ in range(repeat):
        for k, f in calls.items():
            t0 = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
    load1 = Path("/proc/loadavg").read_text().split()[:3]
    med = {k: float(np.median(v)) for k, v in times.items()}
    base = med[cases[0][0]]
    print(f"speed: Simulation.run of paper_fig4, {orbits:g} orbits, median of {repeat} interleaved rounds, "
          f"load {load0} -> {load1}")
    kbase = med[cases[0][0] + " [kernel]"]
    print(f"{'run':44s} {'kernel':>20s} {'ms':>8s} {'x paper':>8s} {'RK8 ms':>8s} {'x paper':>8s} "
          f"{'kernel ms':>9s} {'x paper kernel':>14s}")
    for name, kw in cases:
        kern = sims[name].taylor_kernel
        kname = "paper Taylor" if not kw else kern.__name__.rsplit(".", 1)[-1] if kern else "RK8"
        line = f"{name:44s} {kname:>20s} {med[name] * 1e3:8.3f} {med[name] / base:8.2f}"
        r = med.get(name + " [RK8]", math.nan)
        kt = med[name + " [kernel]"]
        line += f" {r * 1e3:8.3f} {r / base:8.2f} {kt * 1e3:9.3f} {kt / kbase:14.2f}"
        print(line)
    worst = max(med[n] for n, kw in cases if kw) / base
    print(f"worst tether run / paper run = {worst:.2f}x (goal <= {SPEED_GOAL:g}x: "
          f"{'met' if worst <= SPEED_GOAL else 'NOT met'}); kernels alone: worst "
          f"{max(med[n + ' [kernel]'] for n, kw in cases if kw) / base:.2f}x the paper's whole run")


def _kernel_call(sim: Simulation, extended: bool) -> Callable[[], Any]:
    """The run's compiled kernel alone on its prebuilt schedule (the paper's taylor_run.run, or the extended
    run's Taylor kernel's run_steps)."""
    if not extended:
        out = [np.empty(sim._max_samples()) for _ in range(3)]
        xs = [np.empty(10000) for _ in range(3)]
        args = (sim.theta_start, sim.theta_prime_start, sim.psi_start, sim.psi_end, sim.psi1, sim.c_day,
                sim.c_night, sim.model.width_rad, sim.step_rad, True, *out, *xs)
        return lambda: taylor_run.run(*args)
    pa, pb, qs, y0 = sim.extended_schedule()
    kern = sim.taylor_kernel
    assert kern is not None
    ext = (y0, pa, pb, qs, sim._arc_first_steps, np.empty((pa.size + 1, 5)), np.empty(pa.size + 1),
           np.empty(10000), np.empty(10000), np.empty(10000), True, False)
    return lambda: kern.run_steps(*ext)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=10.0)
    ap.add_argument("--beads-orbits", type=float, default=3.0)
    ap.add_argument("--no-beads", action="store_true")
    ap.add_argument("--limit-table", action="store_true", help="beads vs rigid in the stiff light limit")
    ap.add_argument("--speed", action="store_true", help="also the interleaved speed table")
    ap.add_argument("--speed-only", action="store_true", help="only the interleaved speed table")
    ap.add_argument("--repeat", type=int, default=40, help="rounds of the speed table")
    args = ap.parse_args()
    if args.speed or args.speed_only:
        speed_table(args.orbits, args.repeat)
        if args.speed_only:
            return
    print(f"load average: {Path('/proc/loadavg').read_text().split()[:3]}")
    cases: list[tuple[str, dict[str, Any]]] = [("paper (rigid, massless)", {})]
    cases.append(("paper, drag at subsatellite altitude", {"drag_altitude": "subsatellite"}))
    for d in (0.5e-3, 1.0e-3):
        for alt in ("main_body", "subsatellite"):
            cases.append((f"rigid, {d * 1e3:g} mm Dyneema, drag at {alt}", {**dyneema(d), "drag_altitude": alt}))
    runs: dict[str, SimResult] = {}
    base_t = math.nan
    print(f"{'case':48s} {'first crossing (orbit)':>22s} {'B_res night (m^2/kg/m)':>22s} {'run s':>8s} "
          f"{'x paper':>8s}")
    for name, kw in cases:
        sim = Simulation.from_scenario("paper_fig4", orbits=args.orbits, **kw)
        res, t = timed(sim)
        if not kw:
            base_t = t
        runs[name] = res
        fc = res.first_crossing
        b_res = resonant_ballistic(sim, sim.model.rho_night)
        print(f"{name:48s} {fc.orbit if fc else math.nan:22.4f} {b_res:22.4e} {t:8.4f} {t / base_t:8.2f}")
    sim = Simulation.from_scenario("paper_fig4", orbits=args.orbits)
    print(f"paper's ballistic C_D A/(m l) = {sim.config.ballistic:.4e}")
    fig_beads: dict[str, SimResult] = {}
    if not args.no_beads:
        for d in (1.0e-3,):
            for n in (20, 40):
                kw = {**dyneema(d), "tether_model": "beads", "tether_segments": n, "orbits": args.beads_orbits}
                bsim = Simulation.from_scenario("paper_fig4", **kw)
                t0 = time.perf_counter()
                res = bsim.run()
                t = time.perf_counter() - t0
                fig_beads[f"beads N={n}, {d * 1e3:g} mm"] = res
                fc = res.first_crossing
                print(f"beads N={n:3d} {d * 1e3:g} mm: {args.beads_orbits:g} orbits in {t:.1f} s, first crossing "
                      f"{fc.orbit if fc else math.nan:.4f}, max bow {res.max_bow_m:.2f} m")
            a, b = fig_beads[f"beads N=20, {d * 1e3:g} mm"], fig_beads[f"beads N=40, {d * 1e3:g} mm"]
            print(f"  N=20 vs N=40: max |d theta| = {np.max(np.abs(a.theta - b.theta)):.3e} rad")
            rig = Simulation.from_scenario("paper_fig4", orbits=args.beads_orbits, **dyneema(d)).run()
            print(f"  N=40 vs rigid with tether mass and drag: max |d theta| = "
                  f"{np.max(np.abs(b.theta - rig.theta)):.3e} rad")
    if args.limit_table:
        rig = Simulation.from_scenario("paper_fig4", orbits=0.5).run()
        print("stiff light limit (Hill gravity, lambda = 1e-4 kg/m, 0.5 orbit): max |theta_beads - theta_rigid|")
        for n in (2, 4, 8):
            for ea in (1e4, 1e5, 1e6):
                bsim = Simulation.from_scenario("paper_fig4", orbits=0.5, tether_model="beads", tether_segments=n,
                                                tether_linear_density_kg_m=1e-4, tether_axial_stiffness_n=ea)
                t0 = time.perf_counter()
                br = beads.integrate(beads.BeadModel.from_sim(bsim, hill=True), bsim)
                err = np.max(np.abs(br.chord[:, 0] - rig.theta))
                print(f"  N={n:3d} EA={ea:8.0e} N: {err:.3e} rad ({time.perf_counter() - t0:.1f} s)")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.8))
    for name, res in runs.items():
        ax.plot(res.orbit, np.degrees(res.theta), lw=1.0, label=name)
    for name, res in fig_beads.items():
        ax.plot(res.orbit, np.degrees(res.theta), "--", lw=1.4, label=name)
    ax.axhline(90.0, color="k", lw=0.6)
    ax.set_xlabel("orbit")
    ax.set_ylabel("theta (deg)")
    ax.set_ylim(20, 120)
    ax.set_title("Paper's Fig. 4 system with a real tether (Dyneema braid, C_Dt = 2.2)")
    ax.legend(fontsize=7, loc="lower right")
    out = ROOT / "docs" / "img" / "tether.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
