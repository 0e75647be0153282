"""Benchmark (not a test): a 100 x 100 resonance map of 20 orbits vs a scipy solve_ivp(DOP853) loop.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--workers 2] [--sample 40]``

1. Warms numba up, then times (best of ``--repeats``) ``run_sweep`` on the whole 100 x 100 map (NRLMSIS
   densities, 120-250 km, C_D A/(m l) 1e-5..1e-3) at the schema's default step (2 deg) and at coarser steps.
2. Checks the accuracy it claims: at a few points, the core's first-crossing orbit and final state against
   a tight scipy reference (DOP853, rtol = atol = 1e-13, every day/night arc on its own), and the same for
   the scipy settings used in the timing loop (rtol = atol = 1e-12), so both are compared at the accuracy
   they actually reach.
3. Times the scipy loop on a random sample of the map's points (the whole map would take minutes) and
   scales it to the map's point count; prints the ratio.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tether_sim.config.scenario import load_scenario  # noqa: E402
from tether_sim.studies.sweep import SweepSpec, run_sweep  # noqa: E402
from tether_sim.studies.sweep_map import STATUS_NO_STEADY_STATE  # noqa: E402

TWO_PI = 2.0 * math.pi


def scipy_run(psi1: float, c1: float, c2: float, orbits: float, rtol: float, atol: float):
    """Eq. (1) from the paper's initial state with solve_ivp(DOP853), each arc separately.

    Returns (first crossing orbit or NaN, theta_end, theta'_end, max |theta| at the solver's steps).
    The switch angles come from psi1 alone (day [-psi1, psi1), night [psi1, 2 pi - psi1)).
    """
    def rhs(_s, y, c):
        ct = math.cos(y[0])
        return [y[1], ct * (c - 3.0 * math.sin(y[0]))]

    def up(_s, y, _c):
        return y[0] - 0.5 * math.pi

    def down(_s, y, _c):
        return y[0] + 0.5 * math.pi

    psi0 = -psi1
    psi_end = psi0 + TWO_PI * orbits
    y = np.array([math.asin(c1 / 3.0), 0.0])
    psi, first, mx = psi0, math.nan, abs(y[0])
    k = 0
    while psi < psi_end - 1e-12:
        day = k % 2 == 0
        length = 2 * psi1 if day else TWO_PI - 2 * psi1
        b = min(psi + length, psi_end)
        sol = solve_ivp(rhs, (psi, b), y, method="DOP853", rtol=rtol, atol=atol, args=(c1 if day else c2,),
                        events=(up, down))
        if math.isnan(first):
            t = np.concatenate(sol.t_events)
            if t.size:
                first = (float(t.min()) - psi0) / TWO_PI
        mx = max(mx, float(np.max(np.abs(sol.y[0]))))
        y = sol.y[:, -1]
        psi = b
        k += 1
    return first, float(y[0]), float(y[1]), mx


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--sample", type=int, default=40, help="points of the scipy timing sample")
    ap.add_argument("--points", type=int, default=100, help="grid points per axis")
    ap.add_argument("--orbits", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=2, help="timings are the best of this many runs")
    args = ap.parse_args()

    base = load_scenario("paper_fig4", {"density_model": "nrlmsis", "f107_sfu": 150.0, "f107a_sfu": 150.0,
                                        "orbits": args.orbits})
    grid = ((120.0, 250.0, args.points), (1e-5, 1e-3, args.points))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} CPUs, load average {load:.2f}; map {args.points} x {args.points}, "
          f"{args.orbits:g} orbits, workers = {args.workers}; times: best of {args.repeats}, including the "
          "worker processes' start-up")

    # numba warm-up (compilation or cache load) and process-pool start-up are not part of the map
    run_sweep(SweepSpec.from_ranges({**base, "orbits": 1.0}, (150.0, 160.0, 2), (1e-4, 1e-4, 1)), progress=False)

    def timed(spec: SweepSpec, workers: int, cpu: bool = False):
        # best of --repeats: the machine is shared, so the minimum is the least disturbed run; with one
        # process the CPU time of this process is also kept (other load barely changes it)
        best, best_cpu, res = math.inf, math.inf, None
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_sweep(spec, workers=workers, progress=False)
            best = min(best, time.perf_counter() - t0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        return (res, best, best_cpu) if cpu else (res, best)

    results = {}
    for step in (2.0, 5.0, 10.0):
        res, dt = timed(SweepSpec.from_ranges({**base, "step_deg": step}, *grid), args.workers)
        results[step] = (res, dt)
        n_sim = int(np.sum(res.status != STATUS_NO_STEADY_STATE))
        print(f"core map, step_deg = {step:g}{' (schema default)' if step == 2.0 else ''}: {dt:.2f} s wall for "
              f"{res.status.size} points ({n_sim} simulated, {res.status.size - n_sim} with C_i >= 3), "
              f"{dt / n_sim * 1e3 * args.workers:.3f} ms per point per worker")
    res1, dt1, cpu1 = timed(SweepSpec.from_ranges({**base, "step_deg": 2.0}, *grid), 1, cpu=True)
    print(f"core map, step_deg = 2, 1 process: {dt1:.2f} s wall, {cpu1:.2f} s CPU")
    _, dt1_10, cpu1_10 = timed(SweepSpec.from_ranges({**base, "step_deg": 10.0}, *grid), 1, cpu=True)
    print(f"core map, step_deg = 10, 1 process: {dt1_10:.2f} s wall, {cpu1_10:.2f} s CPU")

    res, dt = results[2.0]
    ok = np.argwhere(res.status != STATUS_NO_STEADY_STATE)
    rng = np.random.default_rng(5)

    # --- accuracy: core (each step) and scipy (1e-12) against a tight scipy reference (1e-13) ---
    crossed = [tuple(ij) for ij in ok if res.status[tuple(ij)] == 1]
    quiet = [tuple(ij) for ij in ok if res.status[tuple(ij)] == 0]
    # crossings decided well before the end (a later tumble makes theta_end chaotic): first crossing only;
    # quiet points: the whole final state
    pick_c = [crossed[i] for i in rng.choice(len(crossed), 4, replace=False)]
    pick_q = [quiet[i] for i in rng.choice(len(quiet), 4, replace=False)]
    print("accuracy vs scipy DOP853 rtol=atol=1e-13 (max abs error over 4 crossed + 4 quiet points):")
    err = {k: [0.0, 0.0] for k in ("core 2 deg", "core 5 deg", "core 10 deg", "scipy 1e-12")}
    for ij in pick_c + pick_q:
        psi1, c1, c2 = float(res.psi1[ij[0]]), float(res.c_day[ij]), float(res.c_night[ij])
        ref = scipy_run(psi1, c1, c2, args.orbits, 1e-13, 1e-13)
        sp = scipy_run(psi1, c1, c2, args.orbits, 1e-12, 1e-12)
        cands = {f"core {s:g} deg": (results[s][0].first_crossing_orbit[ij], None) for s in results}
        cands["scipy 1e-12"] = (sp[0], sp[1])
        for name, (fc, _th) in cands.items():
            if ij in pick_c:
                err[name][0] = max(err[name][0], abs(fc - ref[0]))
        if ij in pick_q:
            from tether_sim.core.batch import simulate_batch

            for s in results:
                r = simulate_batch(np.array([psi1]), np.array([c1]), np.array([c2]), args.orbits, math.radians(s))
                err[f"core {s:g} deg"][1] = max(err[f"core {s:g} deg"][1], abs(r.theta_end[0] - ref[1]))
            err["scipy 1e-12"][1] = max(err["scipy 1e-12"][1], abs(sp[1] - ref[1]))
    for name, (e_fc, e_th) in err.items():
        print(f"  {name:12s}: first-crossing orbit {e_fc:.1e} orbit, theta after {args.orbits:g} orbits "
              f"{e_th:.1e} rad")
    # the whole map at 10 deg against 2 deg: crossings are polynomial roots (step-independent); max |theta|
    # is taken at step ends, so it is the one field a coarse step changes
    a, c = results[2.0][0], results[10.0][0]
    quiet_both = (a.status == 0) & (c.status == 0)
    print(f"whole map, step 10 vs 2 deg: status differs at {int(np.sum(a.status != c.status))} points, "
          f"first-crossing orbit by <= {np.nanmax(np.abs(a.first_crossing_orbit - c.first_crossing_orbit)):.1e} "
          f"orbit, max |theta| (sampled at step ends) by <= "
          f"{np.max(np.abs(a.max_abs_theta - c.max_abs_theta)[quiet_both]):.1e} rad")

    # --- scipy loop on a sample, scaled to the map ---
    sample = ok[rng.choice(len(ok), min(args.sample, len(ok)), replace=False)]
    t0, c0 = time.perf_counter(), time.process_time()
    for ij in sample:
        ij = tuple(ij)
        scipy_run(float(res.psi1[ij[0]]), float(res.c_day[ij]), float(res.c_night[ij]), args.orbits, 1e-12, 1e-12)
    ts, cs = time.perf_counter() - t0, time.process_time() - c0
    per = ts / len(sample)
    scaled = per * len(ok)
    scaled_cpu = cs / len(sample) * len(ok)
    print(f"scipy solve_ivp DOP853 (rtol=atol=1e-12) loop: {len(sample)} sampled points in {ts:.2f} s = "
          f"{per * 1e3:.1f} ms/point; scaled to the map's {len(ok)} simulated points: {scaled:.0f} s (1 process)")
    for step in results:
        d = results[step][1]
        print(f"ratio scipy loop / core map at step_deg = {step:g}: {scaled / d:.0f}x ({args.workers} workers); "
              f"per core {scaled / (d * args.workers):.0f}x")
    print(f"ratio scipy loop / core map at step_deg = 2, 1 process: {scaled / dt1:.0f}x wall")
    print(f"CPU-time ratio, 1 process (robust to other load on the machine): scipy {scaled_cpu:.0f} s / core "
          f"{cpu1:.2f} s = {scaled_cpu / cpu1:.0f}x at step_deg = 2, {scaled_cpu / cpu1_10:.0f}x at step_deg = 10")
    same = np.array_equal(res.first_crossing_orbit, res1.first_crossing_orbit, equal_nan=True)
    print(f"map identical with 1 and {args.workers} workers: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
