"""``tether-sim simulate``: one library run of Eq. (1), summary as text or JSON, samples as CSV."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tether_sim.cli.options import add_param_options, dump_json, output_path, params_from_args
from tether_sim.errors import ParameterError

if TYPE_CHECKING:  # numpy and the run (numba kernels) load when a command runs, not when the parser is built
    import numpy as np

    from tether_sim.core.results import SimResult
    from tether_sim.core.simulation import Simulation

__all__ = ["NAME", "HELP", "add_arguments", "run", "report", "text_report", "write_csv"]

NAME = "simulate"
HELP = "Integrate Eq. (1) for one configuration and report the crossings of the horizontal"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``tether-sim simulate`` to ``parser``."""
    add_param_options(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--csv", dest="csv_path", metavar="FILE", type=output_path,
                        help="write every step (psi, orbit, time, theta, rate) to FILE")


def write_csv(path: str, result: SimResult) -> None:
    """Every sample of ``result`` as CSV with a unit in every column name."""
    import numpy as np

    cols = [result.psi, result.orbit, result.time_s, result.theta, result.theta_rate, result.phi,
            result.phi_rate, result.length_m, result.length_rate_m_s, result.tension_n]
    table = np.column_stack([np.full(result.psi.size, np.nan) if c is None else c for c in cols])
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)  # `--csv out/run.csv` in a fresh clone
        np.savetxt(path, table, delimiter=",", fmt="%.17g", comments="",
                   header="psi_rad,orbit,time_s,theta_rad,theta_rate_rad_s,phi_rad,phi_rate_rad_s,length_m,"
                   "length_rate_m_s,tension_n")
    except OSError as exc:
        raise ParameterError("csv_path", f"cannot write {path}: {exc.strerror or exc}") from None


def _last(a: np.ndarray | None) -> float:
    """The final sample of an optional column (NaN where the run has none)."""
    return float(a[-1]) if a is not None and a.size else math.nan


def report(sim: Simulation, result: SimResult) -> dict[str, Any]:
    """The JSON-able summary of a run."""
    import numpy as np

    first = result.first_crossing
    return {
        "parameters": sim.params,
        "derived": sim.summary(),
        "samples": int(result.psi.size),
        "first_crossing": first.as_dict() if first else None,
        "crossings": [c.as_dict() for c in result.crossings],
        "final": {"orbit": float(result.orbit[-1]), "theta_rad": float(result.theta[-1]),
                  "theta_rate_rad_s": float(result.theta_rate[-1]), "phi_rad": _last(result.phi),
                  "phi_rate_rad_s": _last(result.phi_rate), "length_m": _last(result.length_m),
                  "length_rate_m_s": _last(result.length_rate_m_s), "tension_n": _last(result.tension_n),
                  **({"tether_shape_m": result.tether_shape_m.tolist(), "max_bow_m": result.max_bow_m}
                     if result.tether_shape_m is not None else {})},
        "slack": [e.as_dict() for e in result.slack_events],
        "max_abs_theta_deg": float(np.degrees(np.max(np.abs(result.theta)))),
    }


def _num(x: float | None) -> str:
    """A required ballistic parameter, or why there is none (Eq. 10 divides by the density)."""
    return "none (rho = 0)" if x is None else f"{x:.4e}"


def _fmt(x: float | None, spec: str) -> str:
    """A derived number, or "none (C_i >= 3)" where the initial length has no steady state (extended runs)."""
    return "none (C_i >= 3)" if x is None else format(x, spec)


def text_report(rep: dict[str, Any]) -> str:
    """The human-readable form of the ``simulate --json`` report ``rep``."""
    d, p = rep["derived"], rep["parameters"]
    lines = [
        f"Orbit: h = {p['altitude_km']:g} km, R = {d['orbit_radius_m'] / 1e3:.1f} km, period "
        f"{d['period_s']:.1f} s; day arc Psi1 = {d['psi1_deg']:.2f} deg, night arc Psi2 = {d['psi2_deg']:.2f} deg",
        f"Density ({d['model']}): day rho1 = {d['rho_day_kg_m3']:.4e}, night rho2 = {d['rho_night_kg_m3']:.4e} kg/m^3",
        f"Drag parameter (Eq. 2): C1 = {d['C_day']:.5f}, C2 = {d['C_night']:.5f}",
        f"Steady state (Eq. 4): theta01 = {_fmt(d['theta0_day_deg'], '.3f')} deg, theta02 = "
        f"{_fmt(d['theta0_night_deg'], '.3f')} deg",
        f"Libration frequency (Eq. 6): p1 = {_fmt(d['p_day'], '.5f')}, p2 = {_fmt(d['p_night'], '.5f')} "
        "(x orbital rate)",
        f"Resonance (Eq. 10, n = 1): C_D A/(m l) = {d['ballistic']:.4e}; required 2 sqrt(6)/[rho2 R^2] = "
        f"{_num(d['required_ballistic_night'])} (night), {_num(d['required_ballistic_day'])} (day)",
    ]
    if "controller" in rep:
        c = rep["controller"]
        lines.append(f"Controller {c['name']}: theta {c['pp_deg']:.3f} deg peak to peak after orbit 2 (max "
                     f"{c['max_after_deg']:.2f} deg), peak reel rate {c['peak_rate_m_s']:.3f} m/s, reel travel "
                     f"{c['travel_m']:.0f} m, length {c['length_min_m']:.1f}-{c['length_max_m']:.1f} m")
        if c.get("schedule"):
            s = c["schedule"]
            lines.append(f"  tracking the periodic schedule (P1) for rho day/night {s['rho_day_kg_m3']:.4g}/"
                         f"{s['rho_night_kg_m3']:.4g} kg/m^3: {s['pp_deg']:.2f} deg peak to peak "
                         f"({s['solves']} solve(s))")
    f = rep["first_crossing"]
    if f is None:
        lines.append(f"No crossing of the local horizontal in {p['orbits']:g} orbits "
                     f"(max |theta| = {rep['max_abs_theta_deg']:.2f} deg).")
    else:
        lines.append(f"First crossing of the local horizontal: orbit {f['orbit']:.4f} (during orbit "
                     f"{f['orbit_number']}), t = {f['time_s']:.1f} s, Psi = {f['psi_rad']:.5f} rad, "
                     f"theta = {math.degrees(f['theta_rad']):+.0f} deg")
        lines.append(f"Crossings in {p['orbits']:g} orbits: {len(rep['crossings'])}")
    fin = rep["final"]
    if d.get("extended_model"):
        lines.append(f"Final: l = {fin['length_m']:.2f} m (dl/dt {fin['length_rate_m_s']:+.4g} m/s), phi = "
                     f"{math.degrees(fin['phi_rad']):+.3f} deg, tension {fin['tension_n']:.4g} N")
    for e in rep["slack"]:
        lines.append(f"Tether went SLACK at orbit {e['orbit']:.4f} (l = {e['length_m']:.2f} m): the run stops there")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``tether-sim simulate``; returns the exit status."""
    params = params_from_args(args)  # a bad value is refused before the run's modules load
    from tether_sim.core.simulation import Simulation

    sim = Simulation(params)
    # --controller NAME (schema parameter `controller`): a reel-rate law of tether_sim.control closes the loop
    controller = None
    if sim.params["controller"] != "none":
        from tether_sim.control import make_controller  # python-control and slycot only when a law is asked for

        controller = make_controller(sim.params["controller"], sim.params)
    result = sim.run(controller=controller)
    if args.csv_path is not None:
        write_csv(args.csv_path, result)
    rep = report(sim, result)
    if controller is not None:
        from tether_sim.control.metrics import closed_loop_metrics

        rep["controller"] = {"name": sim.params["controller"], **closed_loop_metrics(result)}
        sched = getattr(controller, "schedule", None)  # the robust law's periodic schedule (P1), when it tracks one
        if hasattr(controller, "schedule_solves"):
            rep["controller"]["schedule"] = None if sched is None else {
                "pp_deg": sched.pp_deg, "rho_day_kg_m3": sched.rho_kg_m3[0], "rho_night_kg_m3": sched.rho_kg_m3[1],
                "solves": controller.schedule_solves}
        errors = getattr(controller, "errors", None)  # sensing: realistic: the estimator's RMS errors
        rep["controller"]["sensing"] = sim.params["sensing"]
        rep["controller"]["estimator"] = errors() if callable(errors) else None
    print(dump_json(rep) if args.json else text_report(rep))
    return 0
