"""``tether-sim plot KIND``: the figures a reader of the paper expects, as PNG.

Kinds are sub-subcommands registered in :data:`PLOTS` with :func:`register_plot`
(``density``, ``fig4``, ``sensitivity`` here; another module may add its own,
e.g. ``bag``, by calling :func:`register_plot` at import time, before the
parser is built).
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

import numpy as np

from ..cli import add_param_options, dump_json, params_from_args, register
from ..schema import PARAM_BY_NAME, ParameterError

__all__ = ["PLOTS", "register_plot", "sensitivity_scan"]

PLOTS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]] = {}


def register_plot(name: str, help_text: str, add_arguments: Callable[[argparse.ArgumentParser], None],
                  run: Callable[[argparse.Namespace], int]) -> None:
    """Add ``tether-sim plot NAME``."""
    PLOTS[name] = (help_text, add_arguments, run)


def _out(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument("--out", default=default, metavar="PNG", help=f"image to write (default {default})")
    parser.add_argument("--title", default="", help="figure title")
    parser.add_argument("--json", action="store_true", help="print a JSON summary of what was drawn")


def _report(args: argparse.Namespace, rep: dict) -> int:
    if args.json:
        print(dump_json(rep))
    else:
        print(f"wrote {rep['out']}")
    return 0


# --- density: Fig. 1 analogue -------------------------------------------------------------------------------

def _density_args(p: argparse.ArgumentParser) -> None:
    for name in ("ap", "msis_epoch"):
        prm = PARAM_BY_NAME[name]
        p.add_argument("--" + name.replace("_", "-"), dest=name, type=prm.type, default=prm.default,
                       help=f"{prm.description} (default {prm.default})")
    p.add_argument("--f107-low", type=float, default=70.0, metavar="SFU", help="F10.7 = F10.7a of low solar "
                   "activity (default 70)")
    p.add_argument("--f107-high", type=float, default=250.0, metavar="SFU", help="F10.7 = F10.7a of high solar "
                   "activity (default 250)")
    p.add_argument("--altitude-km-min", type=float, default=100.0, metavar="KM", help="default 100")
    p.add_argument("--altitude-km-max", type=float, default=600.0, metavar="KM", help="default 600")
    _out(p, "density.png")


def _density_run(args: argparse.Namespace) -> int:
    from ..density import msis_density
    from ..plots import plot_density

    for name in ("ap", "f107_low", "f107_high"):
        pname = "ap" if name == "ap" else "f107_sfu"
        PARAM_BY_NAME[pname].check(getattr(args, name))
    lo, hi = args.altitude_km_min, args.altitude_km_max
    if not (0.0 <= lo < hi <= 1000.0):
        raise ParameterError("--altitude-km-min", f"need 0 <= min < max <= 1000 km, got {lo:g}..{hi:g}")
    h = np.linspace(lo, hi, 201)
    curves, levels = [], {}
    for label, f107, color in (("low", args.f107_low, "C0"), ("high", args.f107_high, "C3")):
        for night, ls in ((False, "-"), (True, "--")):
            rho = msis_density(h, args.msis_epoch, f107, f107, args.ap, night=night)
            key = f"{label}_{'night' if night else 'day'}"
            curves.append((f"{'night' if night else 'day'}, {label} activity (F10.7 = {f107:g})", rho, color, ls))
            levels[key + "_at_160km"] = float(np.interp(160.0, h, rho))
    out = plot_density(h, curves, out=args.out, mark_km=160.0, mark_rho=1.04e-9,
                       title=args.title or f"NRLMSIS 2.1, {args.msis_epoch} UTC, Ap = {args.ap:g}\n"
                       "day: subsolar point, night: antisolar point")
    return _report(args, {"out": str(out), "density_kg_m3": levels})


# --- fig4: library run ----------------------------------------------------------------------------------------

def _fig4_args(p: argparse.ArgumentParser) -> None:
    add_param_options(p)
    _out(p, "fig4.png")


def _fig4_run(args: argparse.Namespace) -> int:
    from ..plots import plot_libration
    from ..simulation import Simulation

    sim = Simulation(params_from_args(args))
    res = sim.run()
    first = res.first_crossing
    title = args.title or (f"h = {sim.params['altitude_km']:g} km, rho1 = {sim.model.rho_day:.4g}, rho2 = "
                           f"{sim.model.rho_night:.4g} kg/m^3, C1 = {sim.c_day:.4f}, C2 = {sim.c_night:.4f}")
    out = plot_libration(res.orbit, res.theta, psi_start=sim.psi_start, psi1=sim.psi1,
                         crossings_orbit=[c.orbit for c in res.crossings], out=args.out, title=title)
    return _report(args, {"out": str(out), "first_crossing_orbit": first.orbit if first else None,
                          "crossings": len(res.crossings)})


# --- sensitivity: crossing orbit vs rho_1 ---------------------------------------------------------------------

def sensitivity_scan(params: dict, rho_day: np.ndarray) -> np.ndarray:
    """First-crossing orbit (NaN: none) for every day density, other parameters from ``params``."""
    from ..physics import TetherConfig
    from ..simulation import simulate_batch

    cfg = TetherConfig.from_params(params)
    psi1, _ = cfg.shadow
    c_day = np.array([cfg.drag_parameter(float(r)) for r in rho_day])
    c_night = cfg.drag_parameter(params["rho_night_kg_m3"])
    if np.any(c_day >= 3.0) or c_night >= 3.0:
        raise ParameterError("--rho-day-max", "part of the range gives C_i >= 3 (no steady state); narrow it")
    r = simulate_batch(np.full(rho_day.size, psi1), c_day, np.full(rho_day.size, c_night), params["orbits"],
                       math.radians(params["step_deg"]))
    return r.first_crossing_orbit


def _sens_args(p: argparse.ArgumentParser) -> None:
    add_param_options(p)
    p.add_argument("--span", type=float, default=0.1, help="relative half-width of the rho_1 range around the "
                   "scenario's rho_day (default 0.1: +-10%%)")
    p.add_argument("--points", type=int, default=801, help="rho_1 values (default 801)")
    _out(p, "sensitivity.png")


def _sens_run(args: argparse.Namespace) -> int:
    from ..plots import plot_sensitivity

    params = params_from_args(args)
    if params["density_model"] != "two_level":
        raise ParameterError("density_model", "plot sensitivity varies rho_day of the two_level model")
    if not 0.0 < args.span < 1.0:
        raise ParameterError("--span", f"must be in (0, 1), got {args.span:g}")
    if not 2 <= args.points <= 1_000_000:
        raise ParameterError("--points", f"must be in [2, 1e6], got {args.points}")
    ref = params["rho_day_kg_m3"]
    rho = np.linspace(ref * (1 - args.span), ref * (1 + args.span), args.points)
    fc = sensitivity_scan(params, rho)
    out = plot_sensitivity(rho, fc, orbits=params["orbits"], out=args.out, reference_rho=ref,
                           rho_night=params["rho_night_kg_m3"],
                           title=args.title or f"h = {params['altitude_km']:g} km, rho2 = "
                           f"{params['rho_night_kg_m3']:.4g} kg/m^3, step {params['step_deg']:g} deg")
    ninth = (fc >= 8.0) & (fc < 9.0)
    inband = rho[ninth]
    rep = {"out": str(out), "points": int(rho.size), "ninth_orbit_points": int(ninth.sum()),
           "ninth_orbit_rho_min": float(inband.min()) if inband.size else None,
           "ninth_orbit_rho_max": float(inband.max()) if inband.size else None,
           "reference_crossing_orbit": float(sensitivity_scan(params, np.array([ref]))[0])}
    return _report(args, rep)


register_plot("density", "Fig. 1 analogue: NRLMSIS density vs altitude, day/night, low/high solar activity",
              _density_args, _density_run)
register_plot("fig4", "Fig. 4 from a library run: theta vs orbit, horizontal and night arcs marked",
              _fig4_args, _fig4_run)
register_plot("sensitivity", "First-crossing orbit vs the day density rho_1 around the scenario value",
              _sens_args, _sens_run)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="plot_kind", required=True, metavar="KIND")
    for name, (help_text, add, _run) in PLOTS.items():
        add(sub.add_parser(name, help=help_text, description=help_text))


def run(args: argparse.Namespace) -> int:
    return PLOTS[args.plot_kind][2](args)


register("plot", "Figures as PNG: density (Fig. 1), fig4 (Fig. 4), sensitivity (crossing orbit vs rho_1)",
         add_arguments, run)
