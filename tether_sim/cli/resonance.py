"""``tether-sim resonance``: the resonance condition of Eqs. (8)-(10) for a configuration.

The numbers come from :func:`tether_sim.studies.scans.resonance_report`; this module only parses and prints.
"""

from __future__ import annotations

import argparse
from typing import Any

from tether_sim.cli.options import add_param_options, dump_json, params_from_args

__all__ = ["NAME", "HELP", "add_arguments", "run", "text_report"]

NAME = "resonance"
HELP = "Resonance condition (Eq. 10): required C_D A/(m l) and resonance altitude"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``tether-sim resonance`` to ``parser``."""
    add_param_options(parser, groups=("physics", "atmosphere"))
    parser.add_argument("--order", type=int, default=1, help="resonance order n of Eq. (8) (only n = 1 is real)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def text_report(rep: dict[str, Any]) -> str:
    """The two lines ``tether-sim resonance`` prints."""
    p2 = f"{rep['p_night']:.4f}" if rep["p_night"] is not None else "none (C2 >= 3: no steady state)"
    lo, hi = rep["resonance_search_km"]
    alt = rep["resonance_altitude_km"]
    return (f"C_D A/(m l) = {rep['ballistic']:.4e} m^2/kg/m; Eq. (10) requires {rep['required_ballistic']:.4e} "
            f"(ratio {rep['ratio']:.4g}); C2 = {rep['C_night']:.4g}, p2 = {p2}\n"
            "resonance altitude for this tether: "
            + (f"{alt:.2f} km" if alt is not None else f"none in {lo:g}-{hi:g} km"))


def run(args: argparse.Namespace) -> int:
    """Print the resonance report; returns the exit status."""
    params = params_from_args(args)
    from tether_sim.studies.scans import resonance_report  # the batch kernels: only when the command runs

    rep = resonance_report(params, args.order)
    print(dump_json(rep) if args.json else text_report(rep))
    return 0
