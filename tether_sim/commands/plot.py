"""``tether-sim plot KIND``: the figures a reader of the paper expects, as PNG.

Kinds are sub-subcommands registered in :data:`PLOTS` with :func:`register_plot`
(``density``, ``fig4``, ``sensitivity``, ``cut``, ``sweep`` here; another module may add its own,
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

__all__ = ["PLOTS", "register_plot", "sensitivity_scan", "cut_scan"]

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


# --- cut: one altitude of the map, simulation beside the Floquet analysis ---------------------------------------

def _cut_args(p: argparse.ArgumentParser) -> None:
    add_param_options(p, groups=("physics", "atmosphere", "integration"))
    p.add_argument("--ratio-min", type=float, default=0.5, help="smallest C_D A/(m l) as a multiple of its "
                   "Eq. (10) value with the night density (default 0.5)")
    p.add_argument("--ratio-max", type=float, default=1.25, help="largest multiple (default 1.25)")
    p.add_argument("--points", type=int, default=1201, help="points (default 1201)")
    _out(p, "cut.png")


def cut_scan(params: dict, ratio: np.ndarray) -> dict:
    """Simulation and linear analysis along C_D A/(m l) = ratio * Eq. (10) at the scenario's altitude."""
    from ..density import make_model
    from ..floquet import floquet, linear_response, resonance_ballistic
    from ..physics import TetherConfig, drag_parameter, required_ballistic
    from ..simulation import simulate_batch

    cfg = TetherConfig.from_params(params)
    model = make_model(params)
    psi1, _ = cfg.shadow
    r = cfg.orbit_radius_m
    b10 = float(required_ballistic(model.rho_night, cfg.earth_radius_m, cfg.altitude_m))
    b = ratio * b10
    c1 = drag_parameter(b, model.rho_day, r)
    c2 = drag_parameter(b, model.rho_night, r)
    ok = (c1 < 3.0) & (c2 < 3.0)
    fc = np.full(b.size, np.nan)
    mx = np.full(b.size, np.nan)
    if ok.any():
        res = simulate_batch(np.full(int(ok.sum()), psi1), c1[ok], c2[ok], params["orbits"],
                             math.radians(params["step_deg"]))
        fc[ok], mx[ok] = res.first_crossing_orbit, res.max_abs_theta
    lin_cross, lin_peak = linear_response(np.where(ok, c1, np.nan), np.where(ok, c2, np.nan), psi1,
                                          params["orbits"], samples=48)
    fl = floquet(np.where(ok, c1, np.nan), np.where(ok, c2, np.nan), psi1)
    lines = {"eq10_night": 1.0, "eq10_day": model.rho_night / model.rho_day,
             "c_3": 3.0 / (0.5 * max(model.rho_day, model.rho_night) * r * r) / b10}
    for turns in (0.5, 1.0, 1.5):
        lines[f"floquet_phase_{turns:g}"] = float(resonance_ballistic(model.rho_day, model.rho_night, r, psi1,
                                                                      turns)) / b10
    return {"b_eq10": b10, "ballistic": b, "crossing_orbit": fc, "max_abs_theta": mx, "linear_crossing": lin_cross,
            "linear_max_abs_theta": lin_peak, "unstable": fl.parametric_unstable & ok, "lines": lines, "model": model}


def intervals(x: np.ndarray, mask: np.ndarray, min_points: int = 1) -> list[list[float]]:
    """Runs of ``mask`` as [x_first, x_last] pairs (runs shorter than ``min_points`` dropped)."""
    m = np.concatenate([[0], np.asarray(mask, bool).astype(int), [0]])
    e = np.flatnonzero(np.diff(m))
    return [[float(x[a]), float(x[b - 1])] for a, b in zip(e[::2], e[1::2]) if b - a >= min_points]


def _cut_run(args: argparse.Namespace) -> int:
    from ..plots import plot_cut

    params = params_from_args(args)
    if not 0.0 < args.ratio_min < args.ratio_max:
        raise ParameterError("--ratio-min", f"need 0 < ratio-min < ratio-max, got {args.ratio_min:g}, "
                             f"{args.ratio_max:g}")
    if not 2 <= args.points <= 1_000_000:
        raise ParameterError("--points", f"must be in [2, 1e6], got {args.points}")
    ratio = np.linspace(args.ratio_min, args.ratio_max, args.points)
    scan = cut_scan(params, ratio)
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
    hit = np.isfinite(scan["crossing_orbit"])
    lin_hit = np.isfinite(scan["linear_crossing"])
    steady = np.isfinite(scan["max_abs_theta"])  # C_i < 3
    quiet = ~hit & ~lin_hit & steady
    err = np.degrees(np.abs(scan["max_abs_theta"] - scan["linear_max_abs_theta"]))[quiet]
    rep = {"out": str(out), "b_eq10": scan["b_eq10"], "lines_ratio": ln,
           "simulated_crossing_intervals": intervals(ratio, hit),
           "linear_crossing_intervals": intervals(ratio, lin_hit),
           "parametric_unstable_intervals": intervals(ratio, scan["unstable"]),
           "crossing_verdict_agreement": float(np.mean((hit == lin_hit)[steady])) if steady.any() else None,
           "steady_state_points": int(steady.sum()),
           "quiet_max_abs_theta_error_deg": ({"median": float(np.median(err)), "max": float(err.max())}
                                             if err.size else None)}
    return _report(args, rep)


# --- sweep: re-plot a saved map --------------------------------------------------------------------------------

def _sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("npz", metavar="NPZ", help="map written by tether-sim sweep --npz")
    p.add_argument("--floquet-out", metavar="PNG", default=None, help="also the Floquet-vs-simulation map")
    p.add_argument("--no-floquet-overlay", action="store_true", help="map without the Floquet lines")
    _out(p, "sweep.png")


def _sweep_run(args: argparse.Namespace) -> int:
    from ..plots import plot_floquet, plot_sweep
    from ..sweep import SweepResult

    res = SweepResult.read_npz(args.npz)
    outs = [str(plot_sweep(res, out=args.out, title=args.title, floquet_overlay=not args.no_floquet_overlay))]
    if args.floquet_out:
        outs.append(str(plot_floquet(res, out=args.floquet_out, title=args.title)))
    return _report(args, {"out": outs[0], "outputs": outs, "summary": res.summary()})


register_plot("density", "Fig. 1 analogue: NRLMSIS density vs altitude, day/night, low/high solar activity",
              _density_args, _density_run)
register_plot("fig4", "Fig. 4 from a library run: theta vs orbit, horizontal and night arcs marked",
              _fig4_args, _fig4_run)
register_plot("sensitivity", "First-crossing orbit vs the day density rho_1 around the scenario value",
              _sens_args, _sens_run)
register_plot("cut", "One altitude of the sweep map: simulation vs Floquet analysis against C_D A/(m l)",
              _cut_args, _cut_run)
register_plot("sweep", "Re-plot a map saved by tether-sim sweep --npz (map and Floquet comparison)",
              _sweep_args, _sweep_run)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="plot_kind", required=True, metavar="KIND")
    for name, (help_text, add, _run) in PLOTS.items():
        add(sub.add_parser(name, help=help_text, description=help_text))


def run(args: argparse.Namespace) -> int:
    return PLOTS[args.plot_kind][2](args)


register("plot", "Figures as PNG, one KIND per figure: density (Fig. 1), fig4 (Fig. 4), sensitivity, cut, sweep, "
         "...",
         add_arguments, run)
