"""Libration control over the uncertainty set : the docs/control.md tables and figure (not a timed benchmark).

Run: ``.venv/bin/python benchmarks/control_montecarlo.py [--pairs 40] [--orbits 30] [--workers 2]``

1. paper_fig4 over 100 orbits, open loop (none), classical (rupp) and robust.
2. NRLMSIS 2.1 along the track at 160 km (the paper's ecliptic orbit, and a 51.6 deg orbit on 2024-03-20).
3. Monte Carlo over the set: the band's 8 corner/edge pairs and ``--pairs`` uniform draws of (day, night)
   density in [0.8e-9, 1.25e-9] kg/m^3, each law, ``--orbits`` orbits, on a Dask LocalCluster (127.0.0.1).
4. The worst density history per law: per-orbit day/night densities in the band that maximise the
   peak-to-peak angle after the second orbit (tether_sim.control.uncertainty.worst_history, ``--worst-orbits``).
5. At the band's corners: the periodic schedule (P1) at 0.2 and 0.18 m/s, the robust law with and without it.
Prints the markdown tables (peak-to-peak theta after orbit 2, max |theta| after orbit 2, reel travel, peak
rate, crossings) and writes the figure ``docs/img/control.png`` and the numbers to ``--json``.

``--grid N`` runs only the robust law on an N x N grid of constant pairs over the band (exit 1 if a pair
misses a bound).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tether_sim.control.uncertainty import LAWS, band_pairs, monte_carlo, run_case, schedule_floor, worst_history  # noqa: E402

TRACK = {"density_model": "nrlmsis_track"}
TRACK_INCLINED = {"density_model": "nrlmsis_track", "orbit_model": "inclined", "inclination_deg": 51.6,
                  "msis_epoch": "2024-03-20T00:00:00"}


def _row(name: str, law: str, m: dict) -> str:
    cross = int(m["crossings"])
    first = f" (first at orbit {m['first_crossing_orbit']:.2f})" if cross else ""
    return (f"| {name} | {law} | {m['pp_deg']:.2f} | {m['max_after_deg']:.1f} | {m['travel_m']:.0f} | "
            f"{m['peak_rate_m_s']:.3f} | {cross}{first} |")


def _worst_task(law: str, orbits: int) -> dict:
    w = worst_history(law, orbits=orbits)
    return {"law": law, "history": w.history.tolist(), "metrics": w.metrics, "evaluations": w.evaluations}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=40, help="random (day, night) pairs besides the 8 edge pairs")
    ap.add_argument("--orbits", type=float, default=30.0, help="orbits of each Monte Carlo run")
    ap.add_argument("--worst-orbits", type=int, default=8, help="orbits of the worst-history search runs")
    ap.add_argument("--workers", type=int, default=2, help="Dask worker processes (127.0.0.1)")
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--figure", default=str(REPO / "docs" / "img" / "control.png"))
    ap.add_argument("--json", help="also write every number (table, Monte Carlo rows, worst histories) to this file")
    ap.add_argument("--grid", type=int, default=0, metavar="N",
                    help="instead: only the robust law on an N x N grid of (day, night) pairs over the band")
    args = ap.parse_args()
    if args.grid:
        return _grid(args)
    t0 = time.perf_counter()
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None)
    client = Client(cluster)
    try:
        worst_f = [client.submit(_worst_task, law, args.worst_orbits, pure=False) for law in ("rupp", "robust")]
        pairs = band_pairs(args.pairs, seed=args.seed)
        mc = monte_carlo(pairs, LAWS, orbits=args.orbits, client=client)
        worst = client.gather(worst_f)
    finally:
        client.close()
        cluster.close()
    t_mc = time.perf_counter() - t0

    fig4 = {law: run_case(law, {"orbits": 100.0}) for law in LAWS}
    track = {law: run_case(law, {**TRACK, "orbits": 100.0})[1] for law in LAWS}
    track_inc = {law: run_case(law, {**TRACK_INCLINED, "orbits": 100.0})[1] for law in LAWS}
    worst_hist = {w["law"]: np.array(w["history"]) for w in worst}
    # every law on every worst history found (each design's own worst, and the other's)
    on_worst = {(h, law): run_case(law, {"orbits": float(args.worst_orbits)}, history=worst_hist[h])
                for h in worst_hist for law in LAWS}

    lines = ["| case | law | theta p-p after orbit 2, deg | max theta after orbit 2, deg | reel travel, m | "
             "peak rate, m/s | crossings |", "|---|---|---|---|---|---|---|"]
    for law in LAWS:
        lines.append(_row("paper_fig4, 100 orbits", law, fig4[law][1]))
    for law in LAWS:
        lines.append(_row("NRLMSIS along the track (ecliptic), 100 orbits", law, track[law]))
    for law in LAWS:
        lines.append(_row("NRLMSIS along the track (51.6 deg, 2024-03-20), 100 orbits", law, track_inc[law]))
    summary = {}
    for law in LAWS:
        rows = [r for r in mc if r["law"] == law]
        worst_r = max(rows, key=lambda r: (r["crossings"] > 0, r["pp_deg"]))
        ok = [r for r in rows if r["crossings"] == 0 and r["pp_deg"] < 5.0 and r["max_after_deg"] < 75.0
              and r["peak_rate_m_s"] <= 0.2 + 1e-12]
        # the largest |ln(rho_day / rho_night)| up to which every pair meets the bounds
        bad = [abs(math.log(r["rho_day_kg_m3"] / r["rho_night_kg_m3"])) for r in rows if r not in ok]
        summary[law] = {"pairs": len(rows), "meet_all_bounds": len(ok), "crossing_pairs":
                        sum(r["crossings"] > 0 for r in rows), "worst": worst_r,
                        "ratio_all_ok_below": math.exp(min(bad)) if bad else None}
        lines.append(_row(f"Monte Carlo worst of {len(rows)} constant pairs ({worst_r['rho_day_kg_m3'] * 1e9:.3g}/"
                          f"{worst_r['rho_night_kg_m3'] * 1e9:.3g}e-9), {args.orbits:g} orbits", law, worst_r))
    for h in ("rupp", "robust"):
        for law in LAWS:
            lines.append(_row(f"worst history found for {h}, {args.worst_orbits} orbits", law, on_worst[(h, law)][1]))
    table = "\n".join(lines)
    print(table)
    print()
    for law in LAWS:
        s = summary[law]
        ratio = s["ratio_all_ok_below"]
        print(f"{law}: {s['meet_all_bounds']}/{s['pairs']} pairs meet every bound (no crossing, p-p < 5 deg and "
              f"|theta| < 75 deg after orbit 2, |dl/dt| <= 0.2 m/s); {s['crossing_pairs']} pairs cross; all pairs "
              f"with max(rho_d/rho_n, rho_n/rho_d) < {ratio:.4f} meet them" if ratio else f"{law}: all pairs ok")
    for w in worst:
        print(f"worst history for {w['law']} ({w['evaluations']} runs): "
              f"{(np.array(w['history']) * 1e9).round(3).tolist()} (1e-9 kg/m^3, day/night per orbit)")
    print(f"Monte Carlo + worst-history search: {t_mc:.0f} s on {args.workers} Dask workers")
    print()
    # what the reel can do at all against the corners, and the robust law without its periodic schedule
    print("| band corner (day/night, 1e-9 kg/m^3) | (P1) schedule at 0.2 m/s, deg | (P1) at 0.18 m/s, deg | "
          f"robust, deg | robust without the schedule, deg ({args.orbits:g} orbits) |")
    print("|---|---|---|---|---|")
    corner = {}
    for d, nt in ((0.8e-9, 1.25e-9), (1.25e-9, 0.8e-9)):
        fl = [schedule_floor(d, nt, {"controller_max_reel_rate_m_s": r}) for r in (0.2, 0.18)]
        cells = [f"{s.pp_deg:.2f}" if s is not None else "none in the region" for s in fl]
        pair = {"rho_day_kg_m3": d, "rho_night_kg_m3": nt, "orbits": args.orbits}
        corner[(d, "robust")] = on = run_case("robust", pair)
        corner[(d, "no schedule")] = off = run_case("robust", {**pair, "controller_periodic": False})
        corner[(d, "rupp")] = run_case("rupp", pair)
        print(f"| {d * 1e9:.3g}/{nt * 1e9:.3g} | {cells[0]} | {cells[1]} | {on[1]['pp_deg']:.2f} | "
              f"{off[1]['pp_deg']:.2f} |")

    _figure(args.figure, fig4, mc, on_worst, corner)
    print(f"wrote {args.figure}")
    if args.json:
        Path(args.json).write_text(json.dumps({"table": table, "summary": summary, "worst": worst, "mc": mc},
                                              indent=1, default=float))
        print(f"wrote {args.json}")
    return 0


def _grid(args: argparse.Namespace) -> int:
    """The robust law on an N x N grid of constant pairs over the band (corners included): the bounds' margins."""
    t0 = time.perf_counter()
    levels = np.linspace(0.8e-9, 1.25e-9, args.grid)
    pairs = np.array([(d, nt) for d in levels for nt in levels])
    rows = monte_carlo(pairs, ["robust"], orbits=args.orbits, workers=args.workers)
    bad = [r for r in rows if r["crossings"] or r["pp_deg"] >= 5.0 or r["max_after_deg"] >= 75.0
           or r["peak_rate_m_s"] > 0.2 + 1e-12]
    worst = max(rows, key=lambda r: r["pp_deg"])
    print(f"robust on a {args.grid} x {args.grid} grid over [0.8e-9, 1.25e-9] kg/m^3, {args.orbits:g} orbits: "
          f"{len(rows) - len(bad)}/{len(rows)} pairs meet every bound; largest p-p {worst['pp_deg']:.2f} deg at "
          f"{worst['rho_day_kg_m3']:.4g}/{worst['rho_night_kg_m3']:.4g}, largest theta after orbit 2 "
          f"{max(r['max_after_deg'] for r in rows):.1f} deg ({time.perf_counter() - t0:.0f} s)")
    for r in bad:
        print(f"  not met: {r['rho_day_kg_m3']:.4g}/{r['rho_night_kg_m3']:.4g}: p-p {r['pp_deg']:.2f} deg, "
              f"max {r['max_after_deg']:.1f} deg, {int(r['crossings'])} crossings")
    return 0 if not bad else 1


def _figure(path: str, fig4: dict, mc: list, on_worst: dict, corner: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"none": "0.6", "rupp": "tab:blue", "robust": "tab:red"}
    fig, ax = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    a = ax[0, 0]
    for law in ("none", "rupp", "robust"):
        res = fig4[law][0]
        keep = res.orbit <= 12
        a.plot(res.orbit[keep], np.degrees(res.theta[keep]), color=colors[law], lw=1, label=law)
    a.axhline(90, color="k", ls=":", lw=0.8)
    a.set(xlabel="orbit", ylabel="theta, deg", title="paper_fig4: open loop crosses at orbit 8.58", ylim=(-20, 200))
    a.legend(loc="upper left")
    a = ax[0, 1]  # the band's corner: the robust law with its periodic schedule (P1), without it, classical
    for key, col, ls in (("robust", "tab:red", "-"), ("no schedule", "tab:orange", "--"), ("rupp", "tab:blue", "-")):
        res = corner[(0.8e-9, key)][0]
        keep = res.orbit <= 8
        a.plot(res.orbit[keep], np.degrees(res.theta[keep]), color=col, ls=ls, lw=1,
               label=f"{'robust, (H3) only' if key == 'no schedule' else key}")
    a.set(xlabel="orbit", ylabel="theta, deg", ylim=(20, 65),
          title="band corner, day 0.8e-9 / night 1.25e-9 kg/m^3")
    b = a.twinx()
    res = corner[(0.8e-9, "robust")][0]
    keep = res.orbit <= 8
    b.plot(res.orbit[keep], res.length_m[keep], color="k", lw=0.6, label="robust: length l, m")
    b.set(ylabel="l, m (robust)", ylim=(900, 2400))
    a.legend(loc="upper left", fontsize=8)
    b.legend(loc="upper right", fontsize=8)
    a = ax[1, 0]
    for law, mk in (("rupp", "o"), ("robust", "s")):
        rows = [r for r in mc if r["law"] == law]
        ratio = [r["rho_day_kg_m3"] / r["rho_night_kg_m3"] for r in rows]
        pp = [r["pp_deg"] if r["crossings"] == 0 else 200.0 for r in rows]
        a.scatter(ratio, pp, marker=mk, s=18, color=colors[law], label=f"{law} (200 = crossed)")
    a.axhline(5, color="k", ls=":", lw=0.8)
    a.set(xscale="log", yscale="log", xlabel="rho_day / rho_night", ylabel="theta p-p after orbit 2, deg",
          title="Monte Carlo over [0.8e-9, 1.25e-9] kg/m^3 (constant pairs)")
    ticks = [0.64, 0.8, 1.0, 1.25, 1.5625]
    a.set_xticks(ticks, [f"{t:g}" for t in ticks])
    a.minorticks_off()
    a.legend()
    a = ax[1, 1]
    for law in ("rupp", "robust"):
        res = on_worst[("robust", law)][0]
        a.plot(res.orbit, np.degrees(res.theta), color=colors[law], lw=1, label=law)
    a.set(xlabel="orbit", ylabel="theta, deg", title="worst per-orbit density history found for the robust law")
    a.legend()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
