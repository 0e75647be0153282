"""Benchmark of the extended model: a 100-orbit run with phi, a reel law and NRLMSIS along the track.

The scenario: the paper's subsatellite on an inclined orbit (51.6 deg, 200 km) with NRLMSIS 2.1 along the
track (F10.7 = 150, Ap = 4, 2024-03-20), the atmosphere co-rotating (cross wind on phi), phi_0 = 5 deg and a
deployment 1000 m -> 1500 m at 0.01 m/s (9.4 orbits), 100 orbits in all.

Both integrators solve the same equations (E1, E2 and l' of tether_sim.core.integrators.extended) with the same density
(NRLMSIS on the track, held per step at the step's midpoint, the library's rule):

* tether_sim: the compiled fixed-step RK8 run (``Simulation.run``), default step 2 deg;
* scipy: ``solve_ivp(DOP853)`` over the whole run with a pure-Python right-hand side (math module) that
  looks the step's density up; the reference is the same at rtol 1e-13.

The accuracy of tether_sim is measured against that reference; scipy is then timed at the loosest rtol
whose error is not larger (the same accuracy), and the ratio printed.  The NRLMSIS grid (one pymsis call)
and the schedule are built once and shared; their cost is printed separately.
Run: ``.venv/bin/python benchmarks/bench_dynamics.py`` (about a minute).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from tether_sim.core.simulation import Simulation

SCENARIO = dict(orbits=100.0, altitude_km=200.0, orbit_model="inclined", inclination_deg=51.6, raan_deg=0.0,
                density_model="nrlmsis_track", msis_epoch="2024-03-20T00:00:00", f107_sfu=150.0, f107a_sfu=150.0,
                ap=4.0, corotating_atmosphere=True, initial_phi_deg=5.0, tether_length_m=1000.0,
                length_rate_m_s=0.01, length_max_m=1500.0)
AIM = 10.0


def scipy_run(sim: Simulation, rtol: float, atol: float) -> tuple[np.ndarray, int]:
    """DOP853 on (E1, E2, l') step by step (the density is constant on a step: scipy's efficient way).

    One ``solve_ivp`` per library step (on one call over the whole run the 18,000 small density jumps cost
    DOP853 11.7 million evaluations at rtol 1e-13 and 665 s); state at the library's step ends.
    """
    pa, pb = sim.schedule.intervals()
    rho = sim.model.step_density_array(0.5 * (pa + pb))
    d0s = sim.config.drag_scale_m(rho)
    wy, wz_amp, u_off = sim.wind
    sin, cos, sqrt = math.sin, math.cos, math.sqrt

    def f(psi: float, y: np.ndarray, la: float, lb: float, d0: float) -> list[float]:
        th, w, ph, v, ln = y
        ldot = la + lb * ln
        wz = wz_amp * cos(psi + u_off)
        wn = sqrt(wy * wy + wz * wz)
        ay, az = -d0 * wn * wy, -d0 * wn * wz
        s, c, sp, cp = sin(th), cos(th), sin(ph), cos(ph)
        one = 1.0 + w
        return [w, -2.0 * (ldot / ln - sp / cp * v) * one - 3.0 * s * c - ay * c / (ln * cp),
                v, -2.0 * (ldot / ln) * v - (one * one + 3.0 * c * c) * sp * cp + (ay * sp * s + az * cp) / ln,
                ldot]

    y = np.array([sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, sim.length_start_m])
    out = np.empty((pa.size + 1, 5))
    out[0] = y
    nfev = 0
    for i in range(pa.size):
        la, lb = sim.law_coefficients(float(pa[i]))
        sol = solve_ivp(f, (pa[i], pb[i]), y, method="DOP853", rtol=rtol, atol=atol, args=(la, lb, float(d0s[i])))
        y = sol.y[:, -1]
        out[i + 1] = y
        nfev += int(sol.nfev)
    return out, nfev


def main() -> None:
    print(f"load average at start: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    t0 = time.perf_counter()
    sim = Simulation.from_scenario("paper_fig4", **SCENARIO)
    t_model = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.schedule.intervals()
    t_sched = time.perf_counter() - t0
    sim.run()  # compile / load the numba cache
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        r = sim.run()
        times.append(time.perf_counter() - t0)
    t_lib = min(times)
    phi_max = math.degrees(np.max(np.abs(r.phi)))
    print(f"scenario: {r.psi.size - 1} steps over {SCENARIO['orbits']:g} orbits, NRLMSIS density "
          f"{sim.model.rho_night:.3e}..{sim.model.rho_day:.3e} kg/m^3, max |phi| {phi_max:.2f}"
          f" deg, l {r.length_m[0]:.0f} -> {r.length_m[-1]:.0f} m, {len(r.crossings)} crossings")
    print(f"setup (shared by both): Simulation incl. the NRLMSIS track grid {t_model:.2f} s, schedule "
          f"{t_sched:.3f} s")
    t0 = time.perf_counter()
    ref, nfev_ref = scipy_run(sim, 1e-13, 1e-15)
    print(f"reference: DOP853 rtol 1e-13 ({nfev_ref} evaluations, {time.perf_counter() - t0:.1f} s)")
    mine = np.column_stack([r.theta, r.theta_prime, r.phi, r.phi_prime, r.length_m])
    err_lib = float(np.max(np.abs(mine[:, [0, 2]] - ref[:, [0, 2]])))
    print(f"tether_sim RK8 (step {sim.params['step_deg']:g} deg): max |theta, phi error| {err_lib:.2e} rad, "
          f"{t_lib * 1e3:.1f} ms (fastest of 5)")
    chosen = None
    for rtol in (1e-9, 1e-10, 1e-11, 3e-12, 1e-12):
        y, nfev = scipy_run(sim, rtol, rtol * 1e-3)
        err = float(np.max(np.abs(y[:, [0, 2]] - ref[:, [0, 2]])))
        print(f"  scipy DOP853 rtol {rtol:.0e}: max error {err:.2e} rad ({nfev} evaluations)")
        if err <= max(err_lib, 1e-12):
            chosen = rtol
            break
    if chosen is None:
        print("  scipy never reached tether_sim's accuracy in the tried range; timing rtol 1e-12")
        chosen = 1e-12
    t0 = time.perf_counter()
    scipy_run(sim, chosen, chosen * 1e-3)
    t_sc = time.perf_counter() - t0
    ratio = t_sc / t_lib
    print(f"time: tether_sim {t_lib:.3f} s, scipy DOP853 rtol {chosen:.0e} {t_sc:.2f} s")
    print(f"speed-up at the same accuracy: {ratio:.1f}x (aim >= {AIM:g}x: {'met' if ratio >= AIM else 'NOT met'})")
    print(f"load average at end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
