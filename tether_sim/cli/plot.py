"""``tether-sim plot KIND``: the figures a reader of the paper expects, as PNG.

The kinds are the static table :data:`KINDS` (``density``, ``fig4``, ``sensitivity``, ``cut``, ``sweep``,
``bag``); each has an ``add_arguments`` and a ``run``.  The numbers come from the library
(:mod:`tether_sim.studies.scans`, :mod:`tether_sim.studies.sweep`, :mod:`tether_sim.core.simulation`); the drawing from
:mod:`tether_sim.plots.figures`.  Nothing registers itself on import.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from tether_sim.cli import bag as bag_command
from tether_sim.cli.options import add_output_options, add_param_options, dump_json, input_path, params_from_args
from tether_sim.config.schema import PARAM_BY_NAME
from tether_sim.errors import ParameterError

__all__ = ["NAME", "HELP", "KINDS", "add_arguments", "run"]

NAME = "plot"
HELP = "Figures as PNG, one KIND per figure: density (Fig. 1), fig4 (Fig. 4), sensitivity, cut, sweep, bag"


def _out(parser: argparse.ArgumentParser, default: str) -> None:
    add_output_options(parser, default)


def _report(args: argparse.Namespace, rep: dict[str, Any]) -> int:
    print(dump_json(rep) if args.json else f"wrote {rep['out']}")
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
    import numpy as np

    from tether_sim.core.density import msis_density
    from tether_sim.plots.figures import plot_density

    for name in ("ap", "f107_low", "f107_high"):
        pname = "ap" if name == "ap" else "f107_sfu"
        PARAM_BY_NAME[pname].check(getattr(args, name))
    lo, hi = args.altitude_km_min, args.altitude_km_max
    if not (0.0 <= lo < hi <= 1000.0):
        raise ParameterError("altitude_km_min", f"need 0 <= min < max <= 1000 km, got {lo:g}..{hi:g}")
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
    from tether_sim.core.simulation import Simulation
    from tether_sim.plots.figures import plot_libration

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

def _sens_args(p: argparse.ArgumentParser) -> None:
    add_param_options(p)
    p.add_argument("--span", type=float, default=0.1, help="relative half-width of the rho_1 range around the "
                   "scenario's rho_day (default 0.1: +-10%%)")
    p.add_argument("--points", type=int, default=801, help="rho_1 values (default 801)")
    _out(p, "sensitivity.png")


def _sens_run(args: argparse.Namespace) -> int:
    from tether_sim.plots.figures import plot_sensitivity
    from tether_sim.studies.scans import sensitivity_report

    params = params_from_args(args)
    rho, fc, rep = sensitivity_report(params, args.span, args.points)
    out = plot_sensitivity(rho, fc, orbits=params["orbits"], out=args.out, reference_rho=params["rho_day_kg_m3"],
                           rho_night=params["rho_night_kg_m3"],
                           title=args.title or f"h = {params['altitude_km']:g} km, rho2 = "
                           f"{params['rho_night_kg_m3']:.4g} kg/m^3, step {params['step_deg']:g} deg")
    return _report(args, {"out": str(out), **rep})


# --- cut: one altitude of the map, simulation beside the Floquet analysis ---------------------------------------

def _cut_args(p: argparse.ArgumentParser) -> None:
    add_param_options(p, groups=("physics", "atmosphere", "integration"))
    p.add_argument("--ratio-min", type=float, default=0.5, help="smallest C_D A/(m l) as a multiple of its "
                   "Eq. (10) value with the night density (default 0.5)")
    p.add_argument("--ratio-max", type=float, default=1.25, help="largest multiple (default 1.25)")
    p.add_argument("--points", type=int, default=1201, help="points (default 1201)")
    _out(p, "cut.png")


def _cut_run(args: argparse.Namespace) -> int:
    import numpy as np

    from tether_sim.plots.figures import plot_cut
    from tether_sim.studies.scans import cut_report

    params = params_from_args(args)
    ratio, scan, rep = cut_report(params, args.ratio_min, args.ratio_max, args.points)
    ln = scan["lines"]
    marks = [(r"Eq. (10), night ($p_2 = 1$)", ln["eq10_night"], "C3", "-"),
             (r"Eq. (10), day ($p_1 = 1$)", ln["eq10_day"], "C3", ":"),
             (r"Floquet: phase/orbit $= 2\pi$", ln["floquet_phase_1"], "C2", "-"),
             (r"Floquet: $\pi$, $3\pi$", ln["floquet_phase_0.5"], "C2", ":"),
             (None, ln["floquet_phase_1.5"], "C2", ":"),
             (r"$C_i = 3$", ln["c_3"], "0.3", "-.")]
    marks = [m for m in marks if np.isfinite(m[1]) and ratio[0] <= m[1] <= ratio[-1]]
    model = scan["model"]
    title = args.title or (f"h = {params['altitude_km']:g} km, {model.name}: rho1 = {model.rho_day:.4g}, "
                           f"rho2 = {model.rho_night:.4g} kg/m^3; Eq. (10): {scan['b_eq10']:.4g} m^2/(kg m)")
    out = plot_cut(ratio, scan["crossing_orbit"], scan["max_abs_theta"], scan["linear_max_abs_theta"],
                   scan["unstable"], marks, orbits=params["orbits"], out=args.out, title=title)
    return _report(args, {"out": str(out), **rep})


# --- sweep: re-plot a saved map --------------------------------------------------------------------------------

def _sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("npz_path", metavar="NPZ", type=input_path, help="map written by tether-sim sweep --npz")
    p.add_argument("--floquet-out", metavar="PNG", default=None, help="also the Floquet-vs-simulation map")
    p.add_argument("--no-floquet-overlay", action="store_true", help="map without the Floquet lines")
    _out(p, "sweep.png")


def _sweep_run(args: argparse.Namespace) -> int:
    from tether_sim.plots.figures import plot_floquet, plot_sweep
    from tether_sim.studies.sweep_map import SweepResult

    res = SweepResult.read_npz(args.npz_path)
    outs = [str(plot_sweep(res, out=args.out, title=args.title, floquet_overlay=not args.no_floquet_overlay))]
    if args.floquet_out:
        outs.append(str(plot_floquet(res, out=args.floquet_out, title=args.title)))
    return _report(args, {"out": outs[0], "outputs": outs, "summary": res.summary()})


# --- the table of kinds ----------------------------------------------------------------------------------------

Kind = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]

KINDS: dict[str, Kind] = {
    "density": ("Fig. 1 analogue: NRLMSIS density vs altitude, day/night, low/high solar activity",
                _density_args, _density_run),
    "fig4": ("Fig. 4 from a library run: theta vs orbit, horizontal and night arcs marked", _fig4_args, _fig4_run),
    "sensitivity": ("First-crossing orbit vs the day density rho_1 around the scenario value", _sens_args,
                    _sens_run),
    "cut": ("One altitude of the sweep map: simulation vs Floquet analysis against C_D A/(m l)", _cut_args,
            _cut_run),
    "sweep": ("Re-plot a map saved by tether-sim sweep --npz (map and Floquet comparison)", _sweep_args,
              _sweep_run),
    "bag": ("Fig. 4 from a recorded bag: theta vs orbit, horizontal, night arcs, crossings",
            bag_command.plot_kind_arguments, bag_command.plot_kind_run),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one subcommand per plot kind to ``parser``."""
    sub = parser.add_subparsers(dest="plot_kind", required=True, metavar="KIND", parser_class=type(parser))
    for name, (help_text, add, _run) in KINDS.items():
        add(sub.add_parser(name, help=help_text, description=help_text))


def run(args: argparse.Namespace) -> int:
    """Run the chosen plot kind; returns the exit status."""
    return KINDS[args.plot_kind][2](args)
