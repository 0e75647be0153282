"""Benchmark of the libration core against scipy (a script, not a test).

1. The Fig. 4 run (paper_fig4, 12 orbits, every 2-degree sample recorded and the
   crossings of the horizontal located) at 1e-8 rad accuracy:
   ``Simulation.run()`` at its default settings against ``solve_ivp(DOP853)``
   integrated arc by arc with events on cos(theta) and output at the same
   samples, at the loosest rtol whose error is <= 1e-8 rad.  Accuracy is the
   largest |theta - theta_ref| over all samples, where theta_ref is DOP853 at
   rtol 1e-13, atol 1e-15; the scipy rtol is found in the same run.
2. A batch of 10,000 parameter sets (altitude 140-220 km, so each has its own
   switch angles; rho_1/rho_2 in [1, 1.12]; 12 orbits; first crossing and final
   state) with ``simulate_batch`` against a per-trajectory scipy loop at that
   rtol.  The scipy loop is timed on a random sample of trajectories and scaled
   to 10,000 (printed as such).

Numba is warmed up (compiled or loaded from its cache) before any timing; the
cold compile time is measured separately in a subprocess with an empty cache.

Run from the repository root::

    .venv/bin/python benchmarks/bench_core.py [--sample 50] [--repeat 20]

Timings are the fastest of several repeats (the scipy sample: of 2).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))  # the independent scipy reference shared with the tests

from scipy_reference import arc_bounds, reference, rhs  # noqa: E402

AIM_SINGLE = 5.0
AIM_BATCH = 100.0
TARGET = 1e-8  # rad
N_BATCH = 10_000

_COLD = Path(__file__).resolve().parent / "_cold_compile.py"  # the child script of cold_compile_seconds


def cold_compile_seconds() -> tuple[float, float, float]:
    """(import, first run(), first simulate_batch()) seconds in a fresh process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, str(_COLD)], env=env, capture_output=True, text=True, check=True,
                             cwd=REPO).stdout.split()
    return tuple(float(x) for x in out)  # type: ignore[return-value]


def scipy_fig4(sim, rtol: float, samples: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """DOP853 arc by arc, theta at ``samples`` and crossing events: the same output as Simulation.run().

    ``samples`` holds every arc end (the kernel's steps end at the switches), so each arc's last
    output is its end state, which starts the next arc.
    """
    y = np.array([sim.theta_start, sim.theta_prime_start])
    theta = np.empty(samples.size)
    cross: list[float] = []

    def horizon(_t, yy, _c):
        return math.cos(yy[0])

    for a, b, day in arc_bounds(sim.psi_start, sim.psi_end, sim.psi1):
        sel = np.flatnonzero((samples >= a - 1e-12) & (samples <= b + 1e-12))
        t_eval = np.clip(samples[sel], a, b)  # the kernel's switch may differ from a, b by ~1e-15
        t_eval[-1] = b
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=rtol * 1e-3, t_eval=t_eval,
                        events=horizon, args=(sim.c_day if day else sim.c_night,))
        theta[sel] = sol.y[0]
        cross.extend(sol.t_events[0])
        y = sol.y[:, -1]
    return theta, cross


def scipy_final(psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float, theta0: float,
                rtol: float) -> tuple[float, float, float]:
    """(first crossing psi or NaN, theta, theta') at the end: one trajectory of the scipy loop."""
    y = np.array([theta0, 0.0])
    first = math.nan

    def horizon(_t, yy, _c):
        return math.cos(yy[0])

    for a, b, day in arc_bounds(psi0, psi_end, psi1):
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=rtol * 1e-3, events=horizon,
                        args=(c_day if day else c_night,))
        if math.isnan(first) and sol.t_events[0].size:
            first = float(sol.t_events[0][0])
        y = sol.y[:, -1]
    return first, float(y[0]), float(y[1])


def timeit(fn, repeat: int) -> float:
    """Fastest wall time of ``fn()`` over ``repeat`` calls, s (the least disturbed by other load on the machine)."""
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.min(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description="tether_sim core vs scipy DOP853")
    ap.add_argument("--sample", type=int, default=50, help="scipy trajectories timed for the batch comparison")
    ap.add_argument("--repeat", type=int, default=20, help="repeats of the single-run timings (median)")
    args = ap.parse_args()

    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {__import__('scipy').__version__}, "
          f"numba {__import__('numba').__version__}, {platform.machine()}, {os.cpu_count()} CPUs")
    print("load average at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())
          + " (timings are the fastest of several repeats; other load on the machine still skews them)")
    imp, c_run, c_batch = cold_compile_seconds()
    print(f"numba cold compile (empty cache, fresh process): import {imp:.2f} s, first Simulation.run() "
          f"{c_run:.2f} s, first simulate_batch() {c_batch:.2f} s (not included below)")

    from tether_sim.core.batch import BATCH_STEP_DEG, simulate_batch
    from tether_sim.core.simulation import Simulation

    t0 = time.perf_counter()
    sim = Simulation.from_scenario("paper_fig4")
    res = sim.run()
    simulate_batch([sim.psi1], [sim.c_day], [sim.c_night], 1.0, sim.step_rad)
    print(f"warm-up in this process (numba cache load): {time.perf_counter() - t0:.2f} s")

    # --- 1. single Fig. 4 run ----------------------------------------------------------------------------
    ref = reference(sim.psi_start, sim.psi_end, sim.psi1, sim.c_day, sim.c_night, sim.theta_start,
                    rtol=1e-13, atol=1e-15, events=True)
    samples = res.psi
    th_ref = ref(samples)
    err_k = float(np.max(np.abs(res.theta - th_ref)))
    xerr_k = abs(res.first_crossing.psi_rad - ref.crossings[0])
    print(f"\n[1] Fig. 4 run: paper_fig4, {sim.params['orbits']:g} orbits, {samples.size} samples, "
          f"{len(res.crossings)} crossings; reference DOP853 rtol 1e-13 atol 1e-15")
    print(f"    tether_sim (step {sim.params['step_deg']:g} deg): max |theta error| {err_k:.2e} rad, "
          f"first crossing error {xerr_k:.1e} rad")
    chosen = None
    print("    scipy DOP853 (atol = 1e-3 rtol):")
    for rtol in (1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11):
        th, cross = scipy_fig4(sim, rtol, samples)
        err = float(np.max(np.abs(th - th_ref)))
        ok = err <= TARGET
        print(f"      rtol {rtol:.0e}: max |theta error| {err:.2e} rad{'  <- loosest within 1e-8' if ok else ''}")
        if ok:
            chosen = rtol
            break
    if chosen is None:
        raise SystemExit("no scipy rtol down to 1e-11 reaches 1e-8 rad")
    t_k = timeit(sim.run, args.repeat)
    t_s = timeit(lambda: scipy_fig4(sim, chosen, samples), max(3, args.repeat // 4))
    ratio1 = t_s / t_k
    print(f"    time (fastest of repeats): tether_sim {t_k * 1e3:.3f} ms, "
          f"scipy DOP853 rtol {chosen:.0e} {t_s * 1e3:.2f} ms")
    print(f"    single-run speed-up: {ratio1:.1f}x (aim >= {AIM_SINGLE:g}x: "
          f"{'met' if ratio1 >= AIM_SINGLE else 'NOT met'})")

    # --- 2. batch -----------------------------------------------------------------------------------------
    rng = np.random.default_rng(2)
    alt_km = rng.uniform(140.0, 220.0, N_BATCH)
    r_e = 6378e3
    radius = r_e + alt_km * 1e3
    beta = np.arcsin(r_e / radius)
    psi1 = math.pi - beta
    # C_2 spans weak to strong drag around the paper's 2.445; C_1 = C_2 * rho_1/rho_2
    c_night = rng.uniform(0.5, 2.6, N_BATCH)
    c_day = np.minimum(c_night * rng.uniform(1.0, 1.12, N_BATCH), 2.95)
    orbits = 12.0
    idx = rng.choice(N_BATCH, size=args.sample, replace=False)

    def scipy_sample() -> np.ndarray:
        return np.array([scipy_final(-psi1[i], -psi1[i] + 2 * math.pi * orbits, psi1[i], c_day[i], c_night[i],
                                     math.asin(c_day[i] / 3), chosen) for i in idx])

    sc = scipy_sample()
    t_sample = timeit(scipy_sample, 2)
    t_loop = t_sample / args.sample * N_BATCH
    # tight reference on the sample, for the accuracy of both
    tight = np.array([scipy_final(-psi1[i], -psi1[i] + 2 * math.pi * orbits, psi1[i], c_day[i], c_night[i],
                                  math.asin(c_day[i] / 3), 1e-13) for i in idx])
    n_cross = int(np.sum(~np.isnan(tight[:, 0])))
    print(f"\n[2] batch: {N_BATCH} parameter sets (altitude 140-220 km, C_2 in [0.5, 2.6], rho_1/rho_2 in [1, 1.12], "
          f"{orbits:g} orbits; output: first crossing + final state)")
    print(f"    scipy loop, DOP853 rtol {chosen:.0e}: {args.sample} random trajectories timed "
          f"({t_sample:.2f} s, fastest of 2) and "
          f"SCALED to {N_BATCH}: {t_loop:.1f} s")
    print(f"      accuracy on the sample vs DOP853 rtol 1e-13 ({n_cross}/{args.sample} cross): "
          f"{_accuracy(sc, tight)}")
    for step_deg in (BATCH_STEP_DEG, sim.params["step_deg"], 30.0):
        step = math.radians(step_deg)
        simulate_batch(psi1[:2], c_day[:2], c_night[:2], orbits, step)  # same compiled code; warm caches
        t_b = timeit(lambda step=step: simulate_batch(psi1, c_day, c_night, orbits, step), 3)
        b = simulate_batch(psi1, c_day, c_night, orbits, step)
        mine = np.column_stack([b.first_crossing_psi[idx], b.theta_end[idx], b.theta_prime_end[idx]])
        ratio2 = t_loop / t_b
        label = "the batch's default" if step_deg == BATCH_STEP_DEG else (
            "simulate's default" if step_deg == sim.params["step_deg"] else "larger step")
        print(f"    simulate_batch, step {step_deg:g} deg ({label}): {t_b:.3f} s ({t_b / N_BATCH * 1e6:.0f} us per "
              f"trajectory), {int(np.sum(~np.isnan(b.first_crossing_psi)))} of {N_BATCH} cross")
        print(f"      accuracy on the sample vs DOP853 rtol 1e-13: {_accuracy(mine, tight)}")
        print(f"      batch speed-up: {ratio2:.1f}x (aim >= {AIM_BATCH:g}x: "
              f"{'met' if ratio2 >= AIM_BATCH else 'NOT met'})")
    print("load average at end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


def _accuracy(mine: np.ndarray, tight: np.ndarray) -> str:
    """Worst final-theta error and first-crossing error of ``mine`` against ``tight`` (rows: trajectories)."""
    same = np.isnan(mine[:, 0]) == np.isnan(tight[:, 0])
    cr = ~np.isnan(tight[:, 0]) & same
    no_cross = np.isnan(tight[:, 0])
    x = np.max(np.abs(mine[cr, 0] - tight[cr, 0])) if cr.any() else float("nan")
    th_all = np.max(np.abs(mine[:, 1] - tight[:, 1]))
    th_lib = np.max(np.abs(mine[no_cross, 1] - tight[no_cross, 1])) if no_cross.any() else float("nan")
    return (f"first crossing psi {x:.1e} rad, final theta {th_lib:.1e} rad (librating) / {th_all:.1e} rad "
            f"(all, incl. tumbling), crossing yes/no agrees {int(same.sum())}/{same.size}")


if __name__ == "__main__":
    main()
