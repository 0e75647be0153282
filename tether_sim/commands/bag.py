"""``tether-sim bag info|export|plot BAG``: offline use of recorded runs (no ROS graph needed).

``info`` lists topics, types, counts, QoS, duration and the first crossing;
``export --csv FILE`` writes one row per published step; ``plot -o PNG``
draws theta against orbit like the paper's Fig. 4 through
:func:`tether_sim.plots.plot_libration`.  The plot is also
``tether-sim plot bag BAG --out PNG`` (a kind of the plot command, see
:data:`tether_sim.commands.plot.KINDS`).  A bag that cannot be read raises
BagError, which :func:`tether_sim.cli.main` reports as one line and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import math
from typing import Any

import numpy as np

from ..bagio import BagError, BagReader, LibrationSeries, load_series
from .options import dump_json

__all__ = ["NAME", "HELP", "add_arguments", "run", "plot_kind_arguments", "plot_kind_run", "bag_info", "write_csv",
           "plot_bag", "libration_arrays"]

NAME = "bag"
HELP = "Recorded runs (rosbag2 MCAP bags): info, export --csv, plot"


def _open(args: argparse.Namespace) -> BagReader:
    return BagReader(args.bag, recover=getattr(args, "recover", False))


def _qos_text(profiles: list[dict[str, Any]]) -> str:
    if not profiles:
        return "-"
    kinds = sorted({f"{p.get('reliability', '?')}/{p.get('durability', '?')}" for p in profiles})
    return ",".join(kinds)


def bag_info(reader: BagReader) -> dict[str, Any]:
    """Summary of a bag: the reader's summary plus the first crossing (from the monitor's events)."""
    info = reader.summary()
    info["size_bytes"] = reader.mcap_path.stat().st_size
    first = None
    if "/tether/horizontal_crossing" in reader.topics:
        for _m, msg in reader.decoded(["/tether/horizontal_crossing"]):
            first = {"orbit": msg.point.x, "orbit_number": int(math.floor(msg.point.x)) + 1,
                     "direction": int(msg.point.y), "theta_rad": msg.point.z,
                     "time_s": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9}
            break
    info["first_crossing"] = first
    info["crossings"] = reader.topics["/tether/horizontal_crossing"].message_count \
        if "/tether/horizontal_crossing" in reader.topics else 0
    return info


def _text(info: dict[str, Any]) -> str:
    lines = [f"Bag:            {info['path']}",
             f"File:           {info['file']} ({info['size_bytes'] / 1e6:.3f} MB, mcap, "
             f"{'complete' if info['complete'] else 'RECOVERED: recording did not finish'})",
             f"Written by:     {info['library']}",
             f"Duration:       {info['duration_s']:.3f} s (log time = simulated time, "
             f"{info['start_ns'] / 1e9:.3f} .. {info['end_ns'] / 1e9:.3f} s)",
             f"Messages:       {info['message_count']}",
             "Topics:"]
    w = max([len(t["name"]) for t in info["topics"]] + [5])
    tw = max([len(t["type"]) for t in info["topics"]] + [4])
    for t in info["topics"]:
        lines.append(f"  {t['name']:<{w}}  {t['type']:<{tw}}  {t['count']:>8}  {_qos_text(t['qos'])}")
    f = info["first_crossing"]
    if f is None:
        lines.append("First crossing: none recorded")
    else:
        lines.append(f"First crossing: orbit {f['orbit']:.4f} (during orbit {f['orbit_number']}), "
                     f"t = {f['time_s']:.1f} s, theta = {math.degrees(f['theta_rad']):+.0f} deg, "
                     f"{'increasing' if f['direction'] > 0 else 'decreasing'} "
                     f"({info['crossings']} crossings recorded)")
    return "\n".join(lines)


def libration_arrays(series: LibrationSeries) -> dict[str, Any]:
    """Aligned per-sample arrays of a recorded run, the initial state first when the scenario gives it.

    Returns orbit, psi_rad, time_s, theta_rad, theta_rate_rad_s, density_kg_m3, is_day (NaN where a
    topic has fewer samples), plus psi_start and psi1 (rad) for the plot.
    """
    n = min(series.theta.size, series.psi.size)
    sc = series.scenario or {}
    psi = series.psi[:n]
    theta = series.theta[:n]

    def col(a: np.ndarray) -> np.ndarray:
        out = np.full(n, np.nan)
        out[:min(n, a.size)] = a[:n]
        return out

    rate, rho, day = col(series.theta_rate), col(series.density), col(series.is_day)
    psi_start = sc.get("psi_start_rad")
    derived = sc.get("derived") or {}
    psi1 = math.radians(derived["psi1_deg"]) if "psi1_deg" in derived else None
    if psi_start is not None and "theta_start_rad" in sc and (n == 0 or psi[0] > psi_start):
        psi = np.concatenate([[psi_start], psi])
        theta = np.concatenate([[sc["theta_start_rad"]], theta])
        rate = np.concatenate([[sc.get("theta_rate_start_rad_s", np.nan)], rate])
        rho, day = np.concatenate([[np.nan], rho]), np.concatenate([[np.nan], day])
    if psi_start is None:
        psi_start = float(psi[0]) if psi.size else 0.0
    omega = derived.get("omega_rad_s")
    period = derived.get("period_s")
    if omega is None and period:
        omega = 2 * math.pi / period
    time_s = (psi - psi_start) / omega if omega else np.full(psi.size, np.nan)
    return {"orbit": (psi - psi_start) / (2 * math.pi), "psi_rad": psi, "time_s": time_s, "theta_rad": theta,
            "theta_rate_rad_s": rate, "density_kg_m3": rho, "is_day": day, "psi_start": psi_start, "psi1": psi1}


def write_csv(reader: BagReader, path: str) -> int:
    """One row per sample (orbit, psi, time, theta, rate, density, is_day); returns the row count."""
    a = libration_arrays(load_series(reader))
    cols = ["orbit", "psi_rad", "time_s", "theta_rad", "theta_rate_rad_s", "density_kg_m3", "is_day"]
    try:
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for row in zip(*(a[c] for c in cols)):
                w.writerow(["" if isinstance(v, float) and math.isnan(v) else repr(float(v)) for v in row])
    except OSError as exc:
        raise BagError(f"cannot write {path}: {exc.strerror or exc}") from None
    return int(a["orbit"].size)


def plot_bag(reader: BagReader, out: str, title: str = "") -> dict[str, Any]:
    """Fig. 4 of a recorded run via :func:`tether_sim.plots.plot_libration`."""
    try:
        from ..plots import plot_libration
    except ImportError as exc:  # pragma: no cover - plots not installed
        raise BagError(f"plotting needs tether_sim.plots: {exc}") from None
    series = load_series(reader)
    a = libration_arrays(series)
    if a["orbit"].size < 2:
        raise BagError(f"{reader.path} has fewer than 2 theta/psi samples to plot")
    psi1 = a["psi1"]
    if psi1 is None:
        from ..simulation import Simulation
        psi1 = Simulation((series.scenario or {}).get("parameters") or {}).psi1 if series.scenario else \
            Simulation.from_scenario("paper_fig4").psi1
    crossings = [c["orbit"] for c in series.crossings]
    if not title and series.scenario:
        p = series.scenario.get("parameters", {})
        title = (f"recorded run {reader.path.name}: h = {p.get('altitude_km', float('nan')):g} km, rho1 = "
                 f"{p.get('rho_day_kg_m3', float('nan')):.4g}, rho2 = {p.get('rho_night_kg_m3', float('nan')):.4g}"
                 f" kg/m^3")
    path = plot_libration(a["orbit"], a["theta_rad"], psi_start=a["psi_start"], psi1=psi1,
                          crossings_orbit=crossings, out=out, title=title)
    return {"out": str(path), "samples": int(a["orbit"].size), "crossings": len(crossings),
            "first_crossing_orbit": crossings[0] if crossings else None}


# --- argparse wiring -------------------------------------------------------------------------------------------

def _bag_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    p.add_argument("--recover", action="store_true", help="read a recording that did not finish (killed "
                   "recorder): its complete chunks")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", required=True, parser_class=type(parser))
    p = sub.add_parser("info", help="topics, types, counts, QoS, duration, first crossing")
    _bag_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p = sub.add_parser("export", help="write the recorded samples as CSV")
    _bag_arg(p)
    p.add_argument("--csv", required=True, metavar="FILE", help="CSV file to write (one row per sample)")
    p = sub.add_parser("plot", help="theta vs orbit like the paper's Fig. 4 (PNG)")
    _bag_arg(p)
    p.add_argument("-o", "--out", default="fig4_bag.png", metavar="PNG", help="image to write")
    p.add_argument("--title", default="", help="figure title")
    p.add_argument("--json", action="store_true", help="print a JSON summary of what was drawn")


def run(args: argparse.Namespace) -> int:
    reader = _open(args)
    if args.bag_command == "info":
        info = bag_info(reader)
        print(dump_json(info) if args.json else _text(info))
    elif args.bag_command == "export":
        n = write_csv(reader, args.csv)
        print(f"wrote {n} samples to {args.csv}")
    elif args.bag_command == "plot":
        rep = plot_bag(reader, args.out, args.title)
        print(dump_json(rep) if args.json else f"wrote {rep['out']}")
    return 0


# `tether-sim plot bag BAG --out PNG` beside the plot command's other kinds.
def plot_kind_arguments(p: argparse.ArgumentParser) -> None:
    _bag_arg(p)
    p.add_argument("-o", "--out", default="fig4_bag.png", metavar="PNG", help="image to write")
    p.add_argument("--title", default="", help="figure title")
    p.add_argument("--json", action="store_true", help="print a JSON summary of what was drawn")


def plot_kind_run(args: argparse.Namespace) -> int:
    args.bag_command = "plot"
    return run(args)
