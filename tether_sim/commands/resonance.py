"""``tether-sim resonance``: the resonance condition of Eqs. (8)-(10) for a configuration."""

from __future__ import annotations

import argparse

from ..cli import add_param_options, dump_json, params_from_args, register
from ..density import DEFAULT_SCALE_HEIGHT_KM, densities_at_altitude, make_model
from ..physics import TetherConfig, libration_frequency, required_ballistic, resonance_altitude_km
from ..schema import ParameterError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_param_options(parser, groups=("physics", "atmosphere"))
    parser.add_argument("--order", type=int, default=1, help="resonance order n of Eq. (8) (only n = 1 is real)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def resonance_report(params: dict, order: int = 1) -> dict:
    """Eq. (10) both ways: the ballistic parameter that resonates here, and the altitude where this one does."""
    cfg = TetherConfig.from_params(params)
    model = make_model(params)
    rho = model.rho_night
    if rho <= 0:
        raise ParameterError("rho_night_kg_m3", "must be > 0 for a resonance condition (Eq. 10 divides by it)")
    req = required_ballistic(rho, cfg.earth_radius_m, cfg.altitude_m, order)
    c2 = cfg.drag_parameter(rho)
    rep = {
        "order": order,
        "ballistic": cfg.ballistic,
        "required_ballistic": float(req),
        "ratio": cfg.ballistic / float(req),
        "rho_night_kg_m3": rho,
        "C_night": c2,
        "p_night": libration_frequency(c2) if c2 < 3 else None,
        "resonance_altitude_km": None,
        "density_model": model.name,
    }
    def rho_at(h_km: float) -> float:  # the night density at another altitude, as the sweep maps it
        return float(densities_at_altitude(params, h_km)[1])

    if model.name != "nrlmsis":
        # the paper implies no altitude law for its two levels: say which one is used
        rep["altitude_model"] = (f"exponential, scale height {DEFAULT_SCALE_HEIGHT_KM:g} km through rho_night at "
                                 f"{params['altitude_km']:g} km")
    rep["resonance_altitude_km"] = resonance_altitude_km(cfg.ballistic, rho_at, cfg.earth_radius_m)
    return rep


def run(args: argparse.Namespace) -> int:
    rep = resonance_report(params_from_args(args), args.order)
    if args.json:
        print(dump_json(rep))
        return 0
    print(f"C_D A/(m l) = {rep['ballistic']:.4e} m^2/kg/m; Eq. (10) requires {rep['required_ballistic']:.4e} "
          f"(ratio {rep['ratio']:.4f}); C2 = {rep['C_night']:.4f}, p2 = {rep['p_night']:.4f}")
    alt = rep["resonance_altitude_km"]
    print("resonance altitude for this tether: " + (f"{alt:.2f} km" if alt is not None else "none in 80-1000 km"))
    return 0


register("resonance", "Resonance condition (Eq. 10): required C_D A/(m l) and resonance altitude", add_arguments, run)
