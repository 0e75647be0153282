"""tether_sim against its peers, heyoka and scipy's DOP853, in one run (a script, not a test).

The same problem for every contender: Eq. (1) with Psi as the independent
variable, the drag parameter C switched exactly at every day/night switch
(a runtime parameter of heyoka, set at each switch; the arc's constant of
scipy), the crossings of the local horizontal (theta = pi/2 + k pi) located
as events.  heyoka runs at tol 1e-14, scipy's DOP853 at rtol 1e-13,
atol 1e-15.  Accuracy of every contender is measured against a sharp
reference: heyoka in extended precision (80-bit long double, tol 1e-19) when
the platform has it, else heyoka at machine epsilon.

Workloads:

1. Fig. 4 (paper_fig4, 12 orbits): theta at every recorded sample of
   ``Simulation.run()`` (2,173 on the 2-degree grid) and every crossing.
2. Fig. 4, final state and crossings only (``taylor_run.run`` without samples).
3. The batch of ``benchmarks/bench_core.py`` (10,000 parameter sets,
   altitude 140-220 km, 12 orbits): crossing yes/no (first crossing) and the
   final state.  tether_sim: ``simulate_batch`` (lock-step lanes; numba
   threads over the cores, and one thread); heyoka: ``taylor_adaptive_batch``
   with its recommended SIMD width, one integrator per Python thread on every
   core (heyoka releases the GIL while integrating), and one thread.  The
   goal's ratio has both on all cores.  scipy: a random sample of
   trajectories, scaled to 10,000.
4. The extended model (out-of-plane phi, a reel law, two-level density):
   paper_fig4 with 5 deg out of plane and a 1 cm/s deployment, theta at every
   sample; tether_sim's library run (``Simulation.run``: the adaptive Taylor
   steps of extended_taylor.py), its Taylor kernel alone
   (``extended_taylor.run_steps``), and its fixed-step RK8
   (core/integrators/extended.py, ``Simulation.extended_taylor = False``)
   against heyoka on the same equations (E1), (E2), l' = la.

What each timed call does (and what it leaves out):

- heyoka (1, 2, 4): from Python, set the time and state and reset the event
  cooldowns, then arc by arc set the parameter (C, or d0 and la) and call
  ``propagate_grid`` on the arc's samples (1, 4; it returns their states) or
  ``propagate_until`` the arc's end (2); the crossings are collected by the
  event callback.  Left out: the JIT compilation and the arcs and sample
  grid (switch angles, the samples of each arc), built once before timing.
- tether_sim [1] ``Simulation.run``: one compiled call that finds the arcs
  (the switches one by one) and takes the steps, the samples from the steps'
  polynomials; then the slack check over the samples, the result object
  (arrays, crossings as objects).  Nothing prepared outside but the
  Simulation (its configuration) and the numba compilation.
- tether_sim [2] ``taylor_run.run``: the same compiled call without samples
  (arcs found inside it, crossings and the final state).  heyoka's 24 arcs
  are 24 Python calls; [2] also prints what those calls cost alone (the same
  calls on arcs of zero length) and the ratio without them, an estimate of
  kernel against kernel (heyoka's fixed cost per call is in both).  The
  switches as heyoka terminal events (cos(t) = cos(psi1), the parameter set
  in the callback) in one ``propagate_until`` took longer (215 steps, 1.35x
  the per-arc calls), so the per-arc calls are the heyoka driver here.
- tether_sim [4] ``Simulation.run``: allocate the output, one compiled call
  over the schedule's steps (samples at every step end from the steps'
  polynomials, the tension there, crossings), the result object (columns,
  the reel rate, the tension in N, crossings as objects).  Left out: the
  schedule and its parameter rows, a function of the configuration built once
  per Simulation (``Simulation.extended_schedule``; its build time is
  printed), as heyoka's arcs and grid are.  The kernel alone
  (``run_steps`` on those rows) leaves out the allocation and the result.

heyoka is a benchmark-only dependency (requirements-bench.txt, ``make bench``)::

    .venv/bin/python benchmarks/bench_peers.py [--repeat 30] [--batch-repeat 3] [--sample 40] [--no-batch]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "test"))  # the independent scipy arc bounds shared with the tests

from scipy_reference import arc_bounds, rhs  # noqa: E402

try:
    import heyoka as hy
except ImportError:  # pragma: no cover - the benchmark's own dependency
    raise SystemExit("bench_peers.py needs heyoka: pip install -r requirements-bench.txt (make bench does)") from None

from tether_sim.core.batch import simulate_batch  # noqa: E402
from tether_sim.core.integrators import extended_taylor, taylor_run  # noqa: E402
from tether_sim.core.integrators.taylor_lanes import LANES  # noqa: E402
from tether_sim.core.simulation import Simulation  # noqa: E402

HEYOKA_TOL = 1e-14
SCIPY_RTOL, SCIPY_ATOL = 1e-13, 1e-15
N_BATCH = 10_000
ORBITS_BATCH = 12.0
GOALS = {"fig4 samples": 1.0, "fig4 final": 0.8, "batch": 0.67, "extended": 1.0}
"""Goal of each workload: tether_sim time / heyoka time at most this."""


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def interleaved(fns: dict[str, Callable[[], object]], repeat: int, min_span_s: float = 0.0) -> dict[str, float]:
    """Fastest wall time (s) of each function over ``repeat`` rounds, every round calling each once in turn.

    ``min_span_s``: go on with more rounds until the rounds span at least this long (a workload of 0.1 ms
    would otherwise see 30 rounds inside one time slice of another process).  The rounds run are under
    the key "rounds".
    """
    best = {k: math.inf for k in fns}
    rounds = 0
    t_start = time.perf_counter()
    while rounds < repeat or time.perf_counter() - t_start < min_span_s:
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
        rounds += 1
    best["rounds"] = rounds
    return best


def interleaved_cpu(fns: dict[str, Callable[[], object]], repeat: int,
                    clock: Callable[[], float] = time.thread_time) -> dict[str, float]:
    """As :func:`interleaved` with the calling thread's CPU time (s): not counting time the thread waits for a core.

    ``clock=time.process_time``: the CPU time of all the process's threads (numba's, or heyoka's Python threads).
    """
    best = {k: math.inf for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = clock()
            fn()
            best[k] = min(best[k], clock() - t0)
    return best


# --- heyoka -------------------------------------------------------------------------------------------------
def heyoka_system():
    th, w = hy.make_vars("th", "w")
    return [(th, w), (w, hy.cos(th) * (hy.par[0] - 3.0 * hy.sin(th)))], hy.cos(th)


class HeyokaScalar:
    """Eq. (1) in heyoka: C = par[0], set at each switch; crossings as non-terminal events on cos(theta)."""

    def __init__(self, tol: float = HEYOKA_TOL, fp_type: type = float):
        sys_, ev = heyoka_system()
        self.crossings: list[float] = []

        def cb(_ta, t, _d_sgn) -> None:
            self.crossings.append(float(t))

        self.fp = fp_type
        self.ta = hy.taylor_adaptive(sys_, np.array([0.0, 0.0], dtype=fp_type),
                                     pars=np.array([0.0], dtype=fp_type), tol=fp_type(tol), fp_type=fp_type,
                                     nt_events=[hy.nt_event(ev, cb, fp_type=fp_type)])

    def reset(self, psi0: float, theta0: float, w0: float) -> None:
        self.ta.time = self.fp(psi0)
        self.ta.state[:] = np.array([theta0, w0], dtype=self.fp)
        self.ta.reset_cooldowns()
        self.crossings = []

    def fig4(self, sim: Simulation, arcs: list[tuple[float, float, bool]], grid_per_arc: list[np.ndarray] | None,
             calls_only: bool = False) -> np.ndarray | None:
        """Arc by arc; theta at every sample (``grid_per_arc``: each arc's samples in (a, b], its end last).

        ``calls_only`` (without samples): the same Python calls with every arc ending where the run starts (no
        step taken): what the driver costs beside the integration."""
        self.reset(sim.psi_start, sim.theta_start, sim.theta_prime_start)
        ta = self.ta
        out = [np.array([sim.theta_start])] if grid_per_arc is not None else None
        for i, (_a, b, day) in enumerate(arcs):
            ta.pars[0] = self.fp(sim.c_day if day else sim.c_night)
            if grid_per_arc is None:
                ta.propagate_until(self.fp(sim.psi_start if calls_only else b))
            else:
                g = grid_per_arc[i]
                res = ta.propagate_grid(np.concatenate([[ta.time], g[:0] if calls_only else g]).astype(self.fp))
                out.append(res[-1][1:, 0])  # type: ignore[union-attr]
        return None if out is None else np.concatenate(out).astype(float)


class HeyokaBatch:
    """Eq. (1) in heyoka's batch mode: ``size`` SIMD lanes, each with its own switches, C and first crossing."""

    def __init__(self, size: int):
        sys_, ev = heyoka_system()
        self.size = size
        self.first = np.full(size, np.nan)

        def cb(_ta, t, _d_sgn, lane) -> None:
            if math.isnan(self.first[lane]):
                self.first[lane] = t

        self.ta = hy.taylor_adaptive_batch(sys_, np.zeros((2, size)), pars=np.zeros((1, size)), tol=HEYOKA_TOL,
                                           nt_events=[hy.nt_event_batch(ev, cb)])

    def run_threads(self, others: list[HeyokaBatch], psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray,
                    orbits: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`run` with the sets split between this integrator and ``others``, one Python thread each.

        heyoka releases the GIL while it integrates (the event callbacks take it back), so the threads run on
        separate cores: heyoka on as many cores as tether_sim's numba threads.
        """
        parts = np.array_split(np.arange(psi1.size), 1 + len(others))
        results: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(np.empty(0),) * 3] * len(parts)

        def work(i: int, hb: HeyokaBatch) -> None:
            ix = parts[i]
            results[i] = hb.run(psi1[ix], c_day[ix], c_night[ix], orbits)

        threads = [threading.Thread(target=work, args=(i, hb)) for i, hb in enumerate([self, *others])]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        return tuple(np.concatenate([r[j] for r in results]) for j in range(3))  # type: ignore[return-value]

    def run(self, psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, orbits: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first crossing psi or NaN, theta_end, theta'_end) of every set, ``size`` sets at a time.

        Every set starts at dawn (psi0 = -psi1) and runs whole orbits, so each has 2 * orbits arcs, in step.
        """
        n = psi1.size
        first, th_end, w_end = np.full(n, np.nan), np.empty(n), np.empty(n)
        ta, m = self.ta, self.size
        narcs = int(round(2 * orbits))
        for s in range(0, n, m):
            sl = slice(s, min(s + m, n))
            k = sl.stop - sl.start
            p1 = np.resize(psi1[sl], m)
            cd, cn = np.resize(c_day[sl], m), np.resize(c_night[sl], m)
            ta.set_time(-p1)
            ta.state[0] = np.arcsin(cd / 3.0)
            ta.state[1] = 0.0
            ta.reset_cooldowns()
            self.first[:] = np.nan
            for j in range(narcs):
                day = j % 2 == 0
                ta.pars[0] = cd if day else cn
                # arc j ends at dusk (psi1 + 2 pi q) or dawn (2 pi (q+1) - psi1)
                q = j // 2
                ta.propagate_until(p1 + 2 * math.pi * q if day else 2 * math.pi * (q + 1) - p1)
            first[sl] = self.first[:k]
            th_end[sl] = ta.state[0][:k]
            w_end[sl] = ta.state[1][:k]
        return first, th_end, w_end


# --- scipy ------------------------------------------------------------------------------------------------
def _horizon(_t, yy, _c):
    return math.cos(yy[0])


def scipy_fig4(sim: Simulation, arcs, grid_per_arc) -> tuple[np.ndarray | None, list[float]]:
    y = np.array([sim.theta_start, sim.theta_prime_start])
    out = [np.array([sim.theta_start])] if grid_per_arc is not None else None
    cross: list[float] = []
    for i, (a, b, day) in enumerate(arcs):
        t_eval = None if grid_per_arc is None else np.clip(grid_per_arc[i], a, b)
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=SCIPY_RTOL, atol=SCIPY_ATOL, t_eval=t_eval,
                        events=_horizon, args=(sim.c_day if day else sim.c_night,))
        if out is not None:
            out.append(sol.y[0])
        cross.extend(float(t) for t in sol.t_events[0])
        y = sol.y[:, -1]
    return (None if out is None else np.concatenate(out)), cross


def scipy_final(psi1: float, c_day: float, c_night: float, orbits: float) -> tuple[float, float, float]:
    y = np.array([math.asin(c_day / 3.0), 0.0])
    first = math.nan
    for a, b, day in arc_bounds(-psi1, -psi1 + 2 * math.pi * orbits, psi1):
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=SCIPY_RTOL, atol=SCIPY_ATOL, events=_horizon,
                        args=(c_day if day else c_night,))
        if math.isnan(first) and sol.t_events[0].size:
            first = float(sol.t_events[0][0])
        y = sol.y[:, -1]
    return first, float(y[0]), float(y[1])


# --- tether_sim ---------------------------------------------------------------------------------------------
def ts_final(sim: Simulation, xs: list[np.ndarray]) -> tuple[int, float, float]:
    """The Fig. 4 run without samples: (crossings, theta_end, theta'_end) from ``taylor_run.run``."""
    dummy = np.empty(1)
    _, nx, th, w, _ = taylor_run.run(sim.theta_start, sim.theta_prime_start, sim.psi_start, sim.psi_end, sim.psi1,
                                  sim.c_day, sim.c_night, sim.model.width_rad, sim.step_rad, False, dummy, dummy,
                                  dummy, *xs)
    return nx, th, w


def batch_sets(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """bench_core.py's batch: (psi1, c_day, c_night) of ``n`` sets (same generator and seed)."""
    rng = np.random.default_rng(2)
    alt_km = rng.uniform(140.0, 220.0, n)
    r_e = 6378e3
    psi1 = math.pi - np.arcsin(r_e / (r_e + alt_km * 1e3))
    c_night = rng.uniform(0.5, 2.6, n)
    c_day = np.minimum(c_night * rng.uniform(1.0, 1.12, n), 2.95)
    return psi1, c_day, c_night


# --- extended model (E1, E2 and a reel law, paper drag, two-level density) --------------------------------------
EXTENDED = {"initial_phi_deg": 5.0, "length_rate_m_s": 0.01}
"""The extended workload: paper_fig4 with 5 deg out of plane and a 1 cm/s deployment (rate law)."""


class HeyokaExtended:
    """(E1), (E2) of core/integrators/extended.py with l' = la and the paper's drag (wind (0, 1, 0)):

    theta'' = -2 (l'/l - tan(phi) phi') (1 + theta') - 3 sin(theta) cos(theta) + d0 cos(theta) / (l cos(phi))
    phi''   = -2 (l'/l) phi' - ((1 + theta')^2 + 3 cos^2(theta)) sin(phi) cos(phi) - d0 sin(phi) sin(theta) / l

    d0 = par[0] (switched at every switch), la = par[1]; crossings of the horizontal as non-terminal events.
    """

    def __init__(self, tol: float = HEYOKA_TOL, fp_type: type = float):
        th, w, ph, v, ln = hy.make_vars("th", "w", "ph", "v", "l")
        d0, la = hy.par[0], hy.par[1]
        one = 1.0 + w
        sys_ = [(th, w), (w, -2.0 * (la / ln - hy.tan(ph) * v) * one - 3.0 * hy.sin(th) * hy.cos(th)
                          + d0 * hy.cos(th) / (ln * hy.cos(ph))),
                (ph, v), (v, -2.0 * (la / ln) * v - (one * one + 3.0 * hy.cos(th) ** 2) * hy.sin(ph) * hy.cos(ph)
                          - d0 * hy.sin(ph) * hy.sin(th) / ln),
                (ln, la)]
        self.crossings: list[float] = []

        def cb(_ta, t, _d_sgn) -> None:
            self.crossings.append(float(t))

        self.fp = fp_type
        self.ta = hy.taylor_adaptive(sys_, np.zeros(5, dtype=fp_type), pars=np.zeros(2, dtype=fp_type),
                                     tol=fp_type(tol), fp_type=fp_type,
                                     nt_events=[hy.nt_event(hy.cos(th), cb, fp_type=fp_type)])

    def run(self, sim: Simulation, arcs: list[tuple[float, float, float]], grid_per_arc: list[np.ndarray],
            calls_only: bool = False) -> np.ndarray:
        """theta at every sample, arc by arc (``arcs``: start, end, d0 of each arc); ``calls_only``: the same
        calls with each arc's grid its start alone (no step)."""
        ta = self.ta
        ta.time = self.fp(sim.psi_start)
        ta.state[:] = np.array([sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start,
                                sim.length_start_m], dtype=self.fp)
        ta.reset_cooldowns()
        self.crossings = []
        la = sim.law_coefficients(sim.psi_start)[0]
        out = [np.array([sim.theta_start])]
        for (_a, _b, d0), g in zip(arcs, grid_per_arc):
            ta.pars[0] = self.fp(d0)
            ta.pars[1] = self.fp(la)
            res = ta.propagate_grid(np.concatenate([[ta.time], g[:0] if calls_only else g]).astype(self.fp))
            out.append(res[-1][1:, 0])
        return np.concatenate(out).astype(float)


class ExtendedTaylor:
    """The extended run by tether_sim's adaptive Taylor kernel on the library's schedule (built once, as
    heyoka's arcs and grid are): theta at every sample (the schedule's step ends), T there, the crossings;
    no allocation, no result object."""

    def __init__(self, sim: Simulation):
        self.pa, self.pb, self.qs, self.y0 = sim.extended_schedule()
        assert extended_taylor.supported(self.qs)
        self.first = extended_taylor.arc_starts(self.qs)  # where the parameters change: with the schedule
        self.out_y = np.empty((self.pa.size + 1, 5))
        self.out_t = np.empty(self.pa.size + 1)
        self.xs = [np.empty(64) for _ in range(3)]

    def run(self) -> tuple[np.ndarray, list[float]]:
        _, nx, fail, _ = extended_taylor.run_steps(self.y0, self.pa, self.pb, self.qs, self.first, self.out_y,
                                                   self.out_t, *self.xs, False, False)
        assert fail < 0 and nx <= 64
        return self.out_y[:, 0], list(self.xs[0][:nx])


def extended_workload(repeat: int, min_span_s: float = 0.0) -> None:
    sim = Simulation.from_scenario("paper_fig4", **EXTENDED)
    assert sim.extended and sim.params["length_law"] == "rate" and sim.extended_taylor
    rk8 = Simulation.from_scenario("paper_fig4", **EXTENDED)
    rk8.extended_taylor = False  # the RK8 steps
    lib = sim.run()
    res = rk8.run()
    edges = np.concatenate([[sim.psi_start], sim.switches(), [sim.psi_end]])
    arcs = [(a, b, sim.config.drag_scale_m(sim.model.density(0.5 * (a + b)))) for a, b in zip(edges[:-1], edges[1:])]
    samples = res.psi
    grid = [samples[(samples > a + 1e-12) & (samples <= b + 1e-12)] for a, b, _ in arcs]
    for g, (_, b, _) in zip(grid, arcs):
        g[-1] = b
    t0 = time.perf_counter()
    he = HeyokaExtended()
    print(f"\n[4] extended model: paper_fig4 with initial_phi_deg 5, length_rate_m_s 0.01 (rate law), two-level "
          f"density; {samples.size} samples + crossings  (heyoka JIT {time.perf_counter() - t0:.2f} s, not timed)")
    fp_ref: type = np.longdouble if np.finfo(np.longdouble).eps < 1e-17 else float
    ref = HeyokaExtended(tol=1e-19 if fp_ref is not float else np.finfo(float).eps, fp_type=fp_ref)
    th_ref = ref.run(sim, arcs, grid)
    th_hy = he.run(sim, arcs, grid)
    x_ts = [c.psi_rad for c in res.crossings]

    def xerr(x: list[float]) -> str:
        if len(x) != len(ref.crossings):
            return f"{len(x)} crossings (ref {len(ref.crossings)})"
        return f"{len(x)} crossings, max crossing error {np.max(np.abs(np.subtract(x, ref.crossings))):.1e} rad"

    et = ExtendedTaylor(sim)
    th_tay, x_tay = et.run()
    print(f"    accuracy: tether_sim (RK8, fixed {sim.params['step_deg']:g} deg) max |theta error| "
          f"{np.max(np.abs(res.theta - th_ref)):.1e} rad, {xerr(x_ts)}")
    print(f"              tether_sim (the library's run, Taylor) max |theta error| "
          f"{np.max(np.abs(lib.theta - th_ref)):.1e} rad, {xerr([c.psi_rad for c in lib.crossings])}; against "
          f"RK8 theta {np.max(np.abs(lib.theta - res.theta)):.1e} rad, phi {np.max(np.abs(lib.phi - res.phi)):.1e} "
          f"rad")
    print(f"              tether_sim (Taylor, extended_taylor) max |theta error| "
          f"{np.max(np.abs(th_tay - th_ref)):.1e} rad, {xerr(x_tay)}; against RK8 "
          f"{np.max(np.abs(th_tay - res.theta)):.1e} rad")
    print(f"              heyoka tol {HEYOKA_TOL:g}  max |theta error| {np.max(np.abs(th_hy - th_ref)):.1e} rad, "
          f"{xerr(he.crossings)}")
    t = interleaved({"tether_sim": sim.run, "rk8": rk8.run, "taylor": et.run, "schedule": sim._build_extended_rows,
                     "heyoka": lambda: he.run(sim, arcs, grid),
                     "heyoka calls": lambda: he.run(sim, arcs, grid, calls_only=True)}, repeat, min_span_s)
    print(f"    time (fastest of {t['rounds']:.0f} interleaved): tether_sim Simulation.run (Taylor) "
          f"{t['tether_sim'] * 1e3:.3f} ms; RK8 {t['rk8'] * 1e3:.3f} ms; "
          f"extended_taylor.run_steps {t['taylor'] * 1e3:.3f} ms; heyoka propagate_grid "
          f"{t['heyoka'] * 1e3:.3f} ms.  Built once before, outside the timings: heyoka's arcs and grid, "
          f"tether_sim's schedule rows (Simulation.extended_schedule, {t['schedule'] * 1e3:.3f} ms to build)")
    print("    the library's run (Simulation.run, Taylor steps, result object included):")
    print(ratio_line("extended", t["tether_sim"], t["heyoka"]))
    print(f"    the Taylor kernel alone (extended_taylor.run_steps, no allocation or result): tether_sim / heyoka = "
          f"{t['taylor'] / t['heyoka']:.2f}x")
    hy_kernel = max(t["heyoka"] - t["heyoka calls"], 1e-12)
    print(f"    of heyoka's time, its {len(arcs)} arcs' Python calls alone (the same calls, no step) take "
          f"{t['heyoka calls'] * 1e3:.3f} ms; without them (an estimate of kernel against kernel): tether_sim "
          f"kernel / heyoka = {t['taylor'] / hy_kernel:.2f}x")
    print(f"    RK8 (Simulation.extended_taylor = False): tether_sim / heyoka = {t['rk8'] / t['heyoka']:.2f}x")


def ratio_line(name: str, t_ts: float, t_hy: float) -> str:
    r = t_ts / t_hy
    goal = GOALS.get(name)
    verdict = "" if goal is None else f"  goal <= {goal:g}x: {'met' if r <= goal else 'NOT met'}"
    return f"    tether_sim / heyoka = {r:.2f}x{verdict}"


def main() -> None:
    ap = argparse.ArgumentParser(description="tether_sim vs heyoka vs scipy DOP853")
    ap.add_argument("--repeat", type=int, default=30, help="interleaved rounds of the Fig. 4 timings")
    ap.add_argument("--batch-repeat", type=int, default=3, help="interleaved rounds of the batch timings")
    ap.add_argument("--min-span", type=float, default=2.0,
                    help="s: more rounds of the Fig. 4 and extended timings until they span at least this long")
    ap.add_argument("--sample", type=int, default=40, help="scipy trajectories timed for the batch (scaled)")
    ap.add_argument("--batch", type=int, default=N_BATCH, help="parameter sets of the batch")
    ap.add_argument("--only-extended", action="store_true", help="run workload 4 only")
    ap.add_argument("--no-batch", action="store_true", help="leave out workload 3 (the batch)")
    args = ap.parse_args()
    if args.only_extended:
        print(f"load average at start: {load()}")
        extended_workload(args.repeat, args.min_span)
        print(f"\nload average at end: {load()}")
        return

    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {__import__('scipy').__version__}, "
          f"numba {__import__('numba').__version__}, heyoka {hy.__version__}, {platform.machine()}, "
          f"{os.cpu_count()} CPUs")
    print(f"load average at start: {load()}")
    sim = Simulation.from_scenario("paper_fig4")
    res = sim.run()
    simulate_batch([sim.psi1], [sim.c_day], [sim.c_night], 1.0)  # numba warm-up (cache load)
    arcs = arc_bounds(sim.psi_start, sim.psi_end, sim.psi1)
    samples = res.psi
    grid = [samples[(samples > a + 1e-12) & (samples <= b + 1e-12)] for a, b, _ in arcs]
    for g, (_, b, _) in zip(grid, arcs):
        g[-1] = b  # the kernel's arc end may differ from the reference's switch by ~1e-15
    assert sum(g.size for g in grid) + 1 == samples.size

    t0 = time.perf_counter()
    hs = HeyokaScalar()
    print(f"heyoka JIT compile of the scalar integrator: {time.perf_counter() - t0:.2f} s (not timed below)")
    fp_ref: type = np.longdouble if np.finfo(np.longdouble).eps < 1e-17 else float
    ref = HeyokaScalar(tol=1e-19 if fp_ref is not float else np.finfo(float).eps, fp_type=fp_ref)
    th_ref = ref.fig4(sim, arcs, grid)
    x_ref = np.array(ref.crossings, dtype=float)
    print(f"reference: heyoka {'long double, tol 1e-19' if fp_ref is not float else 'double, tol = eps'}; "
          f"{x_ref.size} crossings, first at orbit {(x_ref[0] - sim.psi_start) / (2 * math.pi):.6f}")

    # --- 1 and 2: Fig. 4 ---------------------------------------------------------------------------------
    th_hy = hs.fig4(sim, arcs, grid)
    x_hy = np.array(hs.crossings)
    th_sc, x_sc = scipy_fig4(sim, arcs, grid)
    xs = [np.empty(10000) for _ in range(3)]
    nx, th_end_ts, _ = ts_final(sim, xs)
    x_ts_final = xs[0][:nx].copy()
    x_ts = np.array([c.psi_rad for c in res.crossings])
    hs.fig4(sim, arcs, None)
    th_end_hy = float(hs.ta.state[0])
    _, x_sc_final = scipy_fig4(sim, arcs, None)

    def acc(th, x) -> str:
        e_th = float(np.max(np.abs(th - th_ref))) if th is not None else math.nan
        same = len(x) == x_ref.size
        e_x = float(np.max(np.abs(np.asarray(x) - x_ref))) if same else math.nan
        head = f"max |theta error| {e_th:.1e} rad over {samples.size} samples, " if th is not None else ""
        tail = f"{len(x)} crossings, max crossing error {e_x:.1e} rad" if same else (
            f"{len(x)} crossings (ref {x_ref.size})")
        return head + tail

    print(f"\n[1] Fig. 4 with samples: {samples.size} samples + crossings (12 orbits)")
    print(f"    accuracy: tether_sim {acc(res.theta, x_ts)}")
    print(f"              heyoka     {acc(th_hy, x_hy)}")
    print(f"              scipy      {acc(th_sc, x_sc)}")
    t = interleaved({"tether_sim": sim.run, "heyoka": lambda: hs.fig4(sim, arcs, grid)}, args.repeat, args.min_span)
    t_sc = interleaved({"scipy": lambda: scipy_fig4(sim, arcs, grid)}, max(3, args.repeat // 10))["scipy"]
    print(f"    time (fastest of {t['rounds']:.0f} interleaved): tether_sim Simulation.run "
          f"{t['tether_sim'] * 1e3:.3f} ms, "
          f"heyoka propagate_grid {t['heyoka'] * 1e3:.3f} ms, scipy DOP853 {t_sc * 1e3:.1f} ms")
    print(ratio_line("fig4 samples", t["tether_sim"], t["heyoka"]))
    print(f"    scipy / tether_sim = {t_sc / t['tether_sim']:.0f}x")

    print("\n[2] Fig. 4, final state + crossings only")
    th_end_ref = float(th_ref[-1])
    print(f"    accuracy: tether_sim final theta error {abs(th_end_ts - th_end_ref):.1e} rad, "
          f"{acc(None, x_ts_final)}")
    print(f"              heyoka     final theta error {abs(th_end_hy - th_end_ref):.1e} rad, "
          f"{acc(None, hs.crossings)}")
    print(f"              scipy      {acc(None, x_sc_final)}")
    t = interleaved({"tether_sim": lambda: ts_final(sim, xs), "heyoka": lambda: hs.fig4(sim, arcs, None),
                     "heyoka calls": lambda: hs.fig4(sim, arcs, None, calls_only=True)}, args.repeat, args.min_span)
    t_sc = interleaved({"scipy": lambda: scipy_fig4(sim, arcs, None)}, max(3, args.repeat // 10))["scipy"]
    print(f"    time (fastest of {t['rounds']:.0f} interleaved): tether_sim taylor_run.run "
          f"{t['tether_sim'] * 1e3:.3f} ms, "
          f"heyoka propagate_until {t['heyoka'] * 1e3:.3f} ms, scipy DOP853 {t_sc * 1e3:.1f} ms")
    print(ratio_line("fig4 final", t["tether_sim"], t["heyoka"]))
    hy_kernel = max(t["heyoka"] - t["heyoka calls"], 1e-12)
    print(f"    of heyoka's time, its {len(arcs)} arcs' Python calls alone (the same calls, no step) take "
          f"{t['heyoka calls'] * 1e3:.3f} ms (tether_sim: one compiled call); without them (an estimate of kernel "
          f"against kernel): tether_sim / heyoka = {t['tether_sim'] / hy_kernel:.2f}x")
    print(f"    scipy / tether_sim = {t_sc / t['tether_sim']:.0f}x")

    if not args.no_batch:
        batch_workload(args)
    extended_workload(args.repeat, args.min_span)
    print(f"\nload average at end: {load()}")


def batch_workload(args: argparse.Namespace) -> None:
    """Workload 3: the 10,000-set batch."""
    psi1, c_day, c_night = batch_sets(args.batch)
    simd = hy.recommended_simd_size()
    t0 = time.perf_counter()
    hb = HeyokaBatch(simd)
    print(f"\n[3] batch: {args.batch} parameter sets (bench_core.py's), {ORBITS_BATCH:g} orbits, first crossing + "
          f"final state  (heyoka batch JIT compile {time.perf_counter() - t0:.2f} s, not timed)")
    b = simulate_batch(psi1, c_day, c_night, ORBITS_BATCH)
    f_hy, th_hy_b, _ = hb.run(psi1, c_day, c_night, ORBITS_BATCH)
    idx = np.random.default_rng(5).choice(args.batch, size=min(args.sample, args.batch), replace=False)
    sc = np.array([scipy_final(psi1[i], c_day[i], c_night[i], ORBITS_BATCH) for i in idx])
    yes_ts, yes_hy = ~np.isnan(b.first_crossing_psi), ~np.isnan(f_hy)
    lib = ~yes_ts & ~yes_hy
    print(f"    crossing yes/no: tether_sim {int(yes_ts.sum())}, heyoka {int(yes_hy.sum())} of {args.batch}; agree on "
          f"{int(np.sum(yes_ts == yes_hy))}/{args.batch}; first crossing max |diff| "
          f"{np.nanmax(np.abs(b.first_crossing_psi - f_hy)):.1e} rad; final theta max |diff| (librating) "
          f"{np.max(np.abs(b.theta_end[lib] - th_hy_b[lib])):.1e} rad")
    print(f"    scipy sample ({idx.size}): crossing yes/no agrees with tether_sim on "
          f"{int(np.sum(np.isnan(sc[:, 0]) == np.isnan(b.first_crossing_psi[idx])))}/{idx.size}")
    cores = os.cpu_count() or 1
    hb_more = [HeyokaBatch(simd) for _ in range(cores - 1)]
    f_hy2, th_hy2, _ = hb.run_threads(hb_more, psi1, c_day, c_night, ORBITS_BATCH)
    print(f"    heyoka on {cores} threads: crossing yes/no as on one on "
          f"{int(np.sum(np.isnan(f_hy2) == np.isnan(f_hy)))}/{args.batch}, final theta max |diff| "
          f"{np.max(np.abs(th_hy2 - th_hy_b)):.1e} rad")
    t = interleaved({"tether_sim threads": lambda: simulate_batch(psi1, c_day, c_night, ORBITS_BATCH),
                     "tether_sim serial": lambda: simulate_batch(psi1, c_day, c_night, ORBITS_BATCH, threads=False),
                     "heyoka threads": lambda: hb.run_threads(hb_more, psi1, c_day, c_night, ORBITS_BATCH),
                     "heyoka": lambda: hb.run(psi1, c_day, c_night, ORBITS_BATCH)}, args.batch_repeat)
    t_sc = interleaved({"scipy": lambda: [scipy_final(psi1[i], c_day[i], c_night[i], ORBITS_BATCH) for i in idx]},
                       1)["scipy"] / idx.size * args.batch
    print(f"    time (fastest of {args.batch_repeat} interleaved, wall): tether_sim simulate_batch "
          f"{t['tether_sim threads']:.3f} s ({LANES} lanes, numba threads on {cores} cores) / "
          f"{t['tether_sim serial']:.3f} s ({LANES} lanes, 1 thread); heyoka taylor_adaptive_batch ({simd} lanes) "
          f"{t['heyoka threads']:.3f} s ({cores} Python threads, one integrator each) / {t['heyoka']:.3f} s "
          f"(1 thread); scipy DOP853 {t_sc:.0f} s (scaled from {idx.size})")
    print(f"    both on {cores} cores:")
    print(ratio_line("batch", t["tether_sim threads"], t["heyoka threads"]))
    print(f"    both on 1 core: tether_sim / heyoka = {t['tether_sim serial'] / t['heyoka']:.2f}x")
    cpu = interleaved_cpu({"tether_sim serial": lambda: simulate_batch(psi1, c_day, c_night, ORBITS_BATCH,
                                                                       threads=False),
                           "heyoka": lambda: hb.run(psi1, c_day, c_night, ORBITS_BATCH)}, args.batch_repeat)
    print(f"    CPU time of the one thread (least disturbed by other load): tether_sim serial "
          f"{cpu['tether_sim serial']:.3f} s, heyoka {cpu['heyoka']:.3f} s: tether_sim / heyoka = "
          f"{cpu['tether_sim serial'] / cpu['heyoka']:.2f}x")
    cpu2 = interleaved_cpu({"tether_sim threads": lambda: simulate_batch(psi1, c_day, c_night, ORBITS_BATCH),
                            "heyoka threads": lambda: hb.run_threads(hb_more, psi1, c_day, c_night, ORBITS_BATCH)},
                           args.batch_repeat, time.process_time)
    print(f"    CPU time of all threads, {cores} each: tether_sim {cpu2['tether_sim threads']:.3f} s, heyoka "
          f"{cpu2['heyoka threads']:.3f} s: tether_sim / heyoka = "
          f"{cpu2['tether_sim threads'] / cpu2['heyoka threads']:.2f}x (the wall ratio on {cores} free cores when "
          "both keep every core busy)")
    print(f"    scipy / tether_sim = {t_sc / t['tether_sim threads']:.0f}x")


if __name__ == "__main__":
    main()
