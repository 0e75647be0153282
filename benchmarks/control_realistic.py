"""Libration control as flight software meets it: realistic sensing, a lagging reel, a wrong model, the worst case.

Sections (each optional, all by default):

* ``fig4``: paper_fig4 with the realistic scenario's sensor and reel (msg_configs/realistic.yaml), 12 orbits:
  goal <= 1 deg peak to peak after orbit 2.
* ``speed``: one grid case (realistic sensing, reel, mismatch; 8 orbits; no (P1) schedule), best of 3,
  against the same law with perfect sensing measured in the same run: the cost of the sensor and the EKF.
* ``grid``: N x N constant (day, night) pairs of the band [0.8e-9, 1.25e-9] kg/m^3 (goal: N = 17), each run
  with realistic sensing (seed = its index), the realistic reel, and a model mismatch drawn per run
  (design C_D = plant x U(0.8, 1.2), design m = plant x U(0.9, 1.1), plant density level x U(0.7, 1.3)
  beyond the band): goal <= 5 deg peak to peak after orbit 2, no crossing, |theta| < 75 deg, |dl/dt| <= 0.2
  (``--grid-law adaptive``: the law that re-centres its band on the measured drag, control/adaptive.py).
* ``mpcspeed``: mpc on an 8-orbit history (H8B, the worst a 32-run search found for it) and the clairvoyant bound
  (P2) on it (``--bound-iter`` iterations), with the compiled step maps of control/kernels.py against the same
  source run by CPython (numba's ``py_func``; the baseline, measured in the same run): the ratios, and whether
  the peak to peak and the bound are the same to the bit.
* ``fork``: the causal fork bound (P3, control/causal.py) on a history and its one-arc variants: the least
  worst case any causal law can have on them, beside each one's clairvoyant bound (P2).
* ``adversary``: differential evolution over per-arc histories (``--orbits`` orbits) for each law of
  ``--laws`` (perfect sensing), then the clairvoyant bound (P2) on the worst history found, started from the
  law's own schedule: goal <= 10 deg and <= 1.5 x the bound.

    nice python benchmarks/control_realistic.py --grid 5 --popsize 1 --maxiter 1 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from tether_sim.config.scenario import load_scenario  # noqa: E402
from tether_sim.control.metrics import closed_loop_metrics  # noqa: E402

H8B = np.array([[0.8, 0.8], [0.8, 1.25], [1.25, 0.8], [0.8, 1.25], [0.8, 0.8], [0.8, 0.8], [0.8, 0.8],
                [0.8, 1.25]]) * 1e-9
"""mpc's worst 8-orbit history of a 32-run adversary (6.57 deg, least known bound 4.63 deg)."""
WORST_HISTORY = np.array([[0.9125, 1.1375], [0.9125, 0.8], [1.25, 0.8], [1.25, 0.8], [1.25, 1.25], [1.1375, 0.8],
                          [0.8, 1.25], [0.8, 1.25]]) * 1e-9
C3_RHO = 1.276e-9
"""Density at which C_i of paper_fig4's subsatellite reaches 3 at 1000 m (Eq. 2: 2.2 x 1 m^2, 20 kg, 160 km)."""
REALISTIC = {k: v for k, v in load_scenario("realistic").items()
             if k.startswith(("sensor_", "reel_")) or k in ("sensing",)}


def _run(overrides: dict[str, Any]) -> dict[str, Any]:
    from tether_sim.control import make_controller
    from tether_sim.core.simulation import Simulation

    t0 = time.perf_counter()
    try:
        p = load_scenario("paper_fig4", overrides)
        sim = Simulation(p)
        law = make_controller(p["controller"], sim.params)
        res = sim.run(controller=law)
    except Exception as exc:  # a refused or failed run is a row with its reason (exceptions may not pickle)
        return {**overrides, "error": f"{type(exc).__name__}: {exc}", "pp_deg": math.inf, "crossings": math.nan,
                "max_deg": math.nan, "peak_rate_m_s": math.nan, "estimator": None}
    m = closed_loop_metrics(res)
    errors = getattr(law, "errors", None)
    return {**{k: overrides[k] for k in overrides if k.startswith(("rho_", "design_", "seed"))}, **m,
            "estimator": errors() if callable(errors) else None, "wall_s": time.perf_counter() - t0}


def grid_cases(n: int, seed: int = 20, law: str = "robust", band: tuple[float, float] | None = None
               ) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    levels = np.linspace(0.8e-9, 1.25e-9, n)
    cases = []
    for i, d in enumerate(levels):
        for j, nt in enumerate(levels):
            cd, mass, level = rng.uniform(0.8, 1.2), rng.uniform(0.9, 1.1), rng.uniform(0.7, 1.3)
            # the plant has no steady state at 1000 m once C_i >= 3 (level x rho > 1.276e-9): such a run
            # starts at the length where the densest arc gives C_i = 2.5
            length = max(1000.0, 1000.0 * 3.0 / 2.5 * max(d, nt) * level / C3_RHO)
            design = {} if band is None else {"controller_rho_min_kg_m3": band[0], "controller_rho_max_kg_m3": band[1]}
            cases.append({"controller": law, "orbits": 8.0, **REALISTIC, **design, "seed": i * n + j,
                          "tether_length_m": float(length),
                          "rho_day_kg_m3": float(d * level), "rho_night_kg_m3": float(nt * level),
                          "design_drag_coefficient": 2.2 * cd, "design_mass_kg": 20.0 * mass})
    return cases


def mpc_speed_section(args: argparse.Namespace) -> dict[str, Any]:
    """mpc and (P2) on H8B with the compiled step maps, then with their source run by CPython (the baseline)."""
    from tether_sim.control import clairvoyant, kernels, mpc
    from tether_sim.control.uncertainty import run_case

    orbits = {"orbits": float(len(H8B))}
    run_case("mpc", {"orbits": 0.6})  # numba's caches and the synthesis outside the timing
    rows: dict[str, dict[str, float]] = {}
    compiled, compiled_f = kernels._simulate, kernels._f
    try:
        for tag, f, f_rhs in (("compiled", compiled, compiled_f), ("python", compiled.py_func, compiled_f.py_func)):
            kernels._f = f_rhs  # py_func looks its callee up in the module at each call
            mpc._simulate = clairvoyant._simulate = f  # type: ignore[attr-defined]
            t0 = time.perf_counter()
            res, m = run_case("mpc", orbits, history=H8B)
            t1 = time.perf_counter()
            b = clairvoyant.clairvoyant_bound(H8B, res.length_rate_m_s[1:], orbits, max_iter=args.bound_iter,
                                              check=False)
            rows[tag] = {"mpc_s": t1 - t0, "mpc_pp_deg": m["pp_deg"], "bound_s": time.perf_counter() - t1,
                         "bound_pp_deg": b.pp_deg}
    finally:
        kernels._f = compiled_f
        mpc._simulate = clairvoyant._simulate = compiled  # type: ignore[attr-defined]
    c, p = rows["compiled"], rows["python"]
    out = {**rows, "mpc_ratio": p["mpc_s"] / c["mpc_s"], "bound_ratio": p["bound_s"] / c["bound_s"],
           "identical": c["mpc_pp_deg"] == p["mpc_pp_deg"] and c["bound_pp_deg"] == p["bound_pp_deg"]}
    print(f"mpcspeed: mpc on H8B {c['mpc_s']:.1f} s against {p['mpc_s']:.1f} s with the Python step maps "
          f"(ratio {out['mpc_ratio']:.2f}), (P2) {c['bound_s']:.1f} s against {p['bound_s']:.1f} s (ratio "
          f"{out['bound_ratio']:.2f}); {c['mpc_pp_deg']:.4f} and {c['bound_pp_deg']:.4f} deg, "
          f"{'bit-identical' if out['identical'] else 'NOT identical'}", flush=True)
    return out


def fork_section(args: argparse.Namespace) -> dict[str, Any]:
    """(P3) on the history ``--history`` and its copies with one arc each (``--flips``: 2 x orbit + night) moved
    to the band's other edge, each from ``--fork-law``'s own schedule on it; each leaf's (P2) from the same."""
    from tether_sim.control.causal import fork_bound
    from tether_sim.control.clairvoyant import clairvoyant_bound
    from tether_sim.control.uncertainty import run_case

    base = np.array(json.loads(args.history), float) if args.history else WORST_HISTORY[: args.orbits]
    orbits = {"orbits": float(len(base))}
    leaves = [base]
    for a in (int(v) for v in args.flips.split(",")):
        h = base.copy()
        h[a // 2, a % 2] = 1.25e-9 if base[a // 2, a % 2] < 1e-9 else 0.8e-9
        leaves.append(h)
    t0 = time.perf_counter()
    # each leaf from the law's own schedule on it: a causal law's, so they agree over every common past (one
    # history's schedule is a poor start on another: the variants' SLPs then stay next to a crossing)
    runs = [run_case(args.fork_law, orbits, history=h) for h in leaves]
    m = runs[0][1]
    starts = [res.length_rate_m_s[1:] for res, _ in runs]
    p2 = [clairvoyant_bound(h, u, orbits, max_iter=args.bound_iter, check=False).pp_deg for h, u in zip(leaves, starts)]
    f = fork_bound(leaves, starts, orbits, max_iter=args.bound_iter)
    out = {"law": args.fork_law, "law_pp_deg": m["pp_deg"], "leaves_kg_m3": [h.tolist() for h in leaves],
           "p2_deg": p2, "p3_deg": f.pp_deg, "p3_each_deg": f.pp_each_deg, "p3_replay_deg": f.replay_pp_deg,
           "p3_iterations": f.iterations, "ratio_p3_to_max_p2": f.pp_deg / max(p2), "wall_s": time.perf_counter() - t0}
    print(f"fork: {args.fork_law} {m['pp_deg']:.2f} deg on the history; (P2) per leaf "
          f"{', '.join(f'{v:.2f}' for v in p2)} deg; (P3) {f.pp_deg:.2f} deg ({f.iterations} SLP iterations), "
          f"{out['ratio_p3_to_max_p2']:.2f} x the largest (P2)", flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="fig4,grid,history,adversary", help="any of fig4,speed,grid,history,"
                    "mpcspeed,fork,adversary")
    ap.add_argument("--grid", type=int, default=17)
    ap.add_argument("--grid-law", default="robust", help="the law of the grid section")
    ap.add_argument("--band", default=None, help="LO,HI: the design band of the grid's law, kg/m^3 (default: the "
                    "schema's 0.8e-9,1.25e-9)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--orbits", type=int, default=8)
    ap.add_argument("--laws", default="robust,rupp")
    ap.add_argument("--popsize", type=int, default=1)
    ap.add_argument("--maxiter", type=int, default=1)
    ap.add_argument("--bound-iter", type=int, default=40)
    ap.add_argument("--history", default=None, help="fork section: JSON [[day, night], ...] kg/m^3 (default: "
                    "the known worst history's first --orbits orbits)")
    ap.add_argument("--flips", default="4,7,10,13", help="fork section: the arcs (2 x orbit + night) of the leaves")
    ap.add_argument("--fork-law", default="mpc", help="fork section: the law whose schedule starts the SLPs")
    ap.add_argument("--init-histories", default=None, help="adversary section: JSON list of histories [[[day, "
                    "night], ...], ...] kg/m^3 seeded into the initial population beside the known worst one (each "
                    "cut or held to --orbits orbits)")
    ap.add_argument("--json", dest="json_path", default=None)
    args = ap.parse_args()
    sections = args.sections.split(",")
    out: dict[str, Any] = {"loadavg_start": Path("/proc/loadavg").read_text().split()[:3]}
    if "fig4" in sections:
        perfect = _run({"controller": "robust", "orbits": 12.0})
        real = _run({"controller": "robust", "orbits": 12.0, **REALISTIC})
        out["fig4"] = {"perfect_pp_deg": perfect["pp_deg"], "realistic_pp_deg": real["pp_deg"],
                       "realistic_crossings": real["crossings"], "estimator": real["estimator"]}
        print(f"fig4: perfect {perfect['pp_deg']:.3f} deg, realistic {real['pp_deg']:.3f} deg p-p "
              f"(goal <= 1), estimator {real['estimator']}", flush=True)
    if "speed" in sections:  # the sensing chain's cost: one grid case realistic against perfect sensing (baseline)
        case = {**grid_cases(5)[7], "controller_periodic": False}  # (P1) solves would differ between the two
        perfect = {**case, "sensing": "perfect"}
        _run(case), _run(perfect)  # the synthesis and the numba kernels once, outside the timing
        real_s = min(_run(case)["wall_s"] for _ in range(3))
        base_s = min(_run(perfect)["wall_s"] for _ in range(3))
        out["speed"] = {"realistic_s": real_s, "perfect_s": base_s, "ratio": real_s / base_s}
        print(f"speed: one realistic 8-orbit run {real_s:.2f} s, the same law with perfect sensing {base_s:.2f} s "
              f"(ratio {real_s / base_s:.2f})", flush=True)
    if "grid" in sections:
        band = None if args.band is None else tuple(float(v) for v in args.band.split(","))
        cases = grid_cases(args.grid, law=args.grid_law, band=band)  # type: ignore[arg-type]
        t0 = time.perf_counter()
        with Pool(args.workers) as pool:
            rows = pool.map(_run, cases, chunksize=1)
        for r in rows:
            if "error" in r:
                print("refused:", r["error"], flush=True)
        pp = np.array([r["pp_deg"] for r in rows])
        ok = [r["pp_deg"] <= 5.0 and r["crossings"] == 0 and r["max_deg"] < 75.0 and r["peak_rate_m_s"] <= 0.2 + 1e-9
              for r in rows]
        worst = rows[int(np.argmax(pp))]
        out["grid"] = {"n": args.grid, "law": args.grid_law, "band": band,
                       "runs": len(rows), "met": int(sum(ok)), "worst_pp_deg": float(pp.max()),
                       "median_pp_deg": float(np.median(pp)), "worst_case": worst,
                       "max_theta_rms_deg": max(r["estimator"]["theta_rms_deg"] for r in rows if r["estimator"]),
                       "wall_s": time.perf_counter() - t0,
                       "rows": [{k: r.get(k) for k in ("rho_day_kg_m3", "rho_night_kg_m3", "design_drag_coefficient",
                                                       "design_mass_kg", "pp_deg", "crossings", "max_deg",
                                                       "peak_rate_m_s", "error")} for r in rows]}
        print(f"grid {args.grid}x{args.grid}: {sum(ok)}/{len(rows)} within the goals; worst {pp.max():.2f} deg, "
              f"median {np.median(pp):.2f} deg; worst case {json.dumps(worst)}", flush=True)
    if "history" in sections:  # every law on the worst history kept in test_control.py, and its bound
        from tether_sim.control.clairvoyant import clairvoyant_bound
        from tether_sim.control.uncertainty import run_case

        out["history"] = {}
        sched, best = None, math.inf
        for law in args.laws.split(","):
            t0 = time.perf_counter()
            res, m = run_case(law, {"orbits": float(args.orbits)}, history=WORST_HISTORY[: args.orbits])
            out["history"][law] = {**m, "wall_s": time.perf_counter() - t0}
            if m["pp_deg"] < best:  # the bound starts from the best law's schedule
                sched, best = res.length_rate_m_s[1:], m["pp_deg"]
            print(f"history {law}: {m['pp_deg']:.2f} deg p-p, crossings {m['crossings']:g}, max {m['max_deg']:.1f} "
                  f"deg, peak rate {m['peak_rate_m_s']:.3f} m/s ({time.perf_counter() - t0:.0f} s)", flush=True)
        b = clairvoyant_bound(WORST_HISTORY[: args.orbits], sched, {"orbits": float(args.orbits)},
                              max_iter=args.bound_iter)
        out["history"]["bound_pp_deg"] = b.pp_deg
        out["history"]["bound_replay_pp_deg"] = b.replay_pp_deg
        out["history"]["bound_iterations"] = b.iterations
        out["history"]["bound_start_pp_deg"] = b.start_pp_deg
        print(f"history clairvoyant bound: {b.pp_deg:.2f} deg (replayed {b.replay_pp_deg:.2f}, {b.iterations} SLP "
              f"iterations of at most {args.bound_iter}, from {b.start_pp_deg:.2f} deg)", flush=True)
    if "adversary" in sections:
        from tether_sim.control.adversary import Adversary
        from tether_sim.control.clairvoyant import clairvoyant_bound
        from tether_sim.control.uncertainty import run_case

        out["adversary"] = {}
        for law in args.laws.split(","):
            t0 = time.perf_counter()
            adv = Adversary(law, orbits=args.orbits)
            seeded = [WORST_HISTORY, *(np.array(h, float) for h in json.loads(args.init_histories or "[]"))]
            r = adv.search(popsize=args.popsize, maxiter=args.maxiter, init_histories=seeded, workers=args.workers)
            res, m = run_case(law, {"orbits": float(args.orbits)}, history=r.history)
            b = clairvoyant_bound(r.history, res.length_rate_m_s[1:], {"orbits": float(args.orbits)},
                                  max_iter=args.bound_iter)
            entry = {"worst_pp_deg": r.score_deg, "evaluations": r.evaluations, "budget": r.budget,
                     "history_kg_m3": r.history.tolist(), "bound_pp_deg": b.pp_deg,
                     "bound_replay_pp_deg": b.replay_pp_deg, "bound_iterations": b.iterations,
                     "regret_deg": r.score_deg - b.pp_deg,
                     "ratio": r.score_deg / b.pp_deg if b.pp_deg > 0 else math.inf,
                     "wall_s": time.perf_counter() - t0}
            out["adversary"][law] = entry
            print(f"adversary {law}: worst found {r.score_deg:.2f} deg ({r.evaluations} runs), clairvoyant bound "
                  f"{b.pp_deg:.2f} deg (replayed {b.replay_pp_deg:.2f}), regret {entry['regret_deg']:.2f} deg, "
                  f"ratio {entry['ratio']:.2f}", flush=True)
    if "mpcspeed" in sections:
        out["mpcspeed"] = mpc_speed_section(args)
    if "fork" in sections:
        out["fork"] = fork_section(args)
    out["loadavg_end"] = Path("/proc/loadavg").read_text().split()[:3]
    print("load average", out["loadavg_start"], "->", out["loadavg_end"])
    if args.json_path:
        with open(args.json_path, "w") as f:
            json.dump(out, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
