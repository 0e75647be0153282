"""``tether-sim reelmap``: which reel rates keep deployment and retrieval bounded, over altitude and rate."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

from tether_sim.cli.options import add_param_options, dump_json, params_from_args
from tether_sim.errors import ParameterError
from tether_sim.studies.constants import MODES

if TYPE_CHECKING:  # numpy and the map's runs (numba kernels) load when the command runs
    import numpy as np

__all__ = ["NAME", "HELP", "add_arguments", "run"]

NAME = "reelmap"
HELP = "Deployment/retrieval map: reel rates that keep the libration bounded, over altitude"


def _span(text: str, name: str, log: bool) -> np.ndarray:
    """``lo:hi:n`` (n values, linear or logarithmic) or a comma list."""
    import numpy as np

    try:
        if ":" in text:
            lo, hi, n = text.split(":")
            a, b, k = float(lo), float(hi), int(n)
            if not (math.isfinite(a) and math.isfinite(b)) or k < 1 or k > 1000 or (log and min(a, b) <= 0):
                raise ValueError
            return np.geomspace(a, b, k) if log else np.linspace(a, b, k)
        vals = np.array([float(v) for v in text.split(",")])
        if not np.all(np.isfinite(vals)) or vals.size > 1000:
            raise ValueError
        return vals
    except ValueError:
        raise ParameterError(name, f"must be lo:hi:n (1 <= n <= 1000{', lo, hi > 0' if log else ''}) or a comma "
                             f"list of finite numbers, got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``tether-sim reelmap`` to ``parser``."""
    add_param_options(parser, groups=("physics", "atmosphere"))
    parser.add_argument("--mode", choices=(*MODES, "both"), default="both", help="deploy, retrieve or both")
    parser.add_argument("--altitudes", default="140:300:9", help="altitudes, km: lo:hi:n or a comma list")
    parser.add_argument("--rates", default="0.003:3:7", help="reel-rate magnitudes, m/s: lo:hi:n (log) or a list")
    parser.add_argument("--short-m", type=float, default=100.0, help="short tether length, m")
    parser.add_argument("--long-m", type=float, default=1000.0, help="long tether length, m")
    parser.add_argument("--settle-orbits", type=float, default=1.0, help="orbits held at the final length")
    parser.add_argument("--compare-uniform", action="store_true",
                        help="also map with the day and night densities replaced by their mean")
    parser.add_argument("--png", metavar="FILE", help="write the map(s) as a PNG figure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run ``tether-sim reelmap``; returns the exit status."""
    params = params_from_args(args)
    alts = _span(args.altitudes, "altitudes", log=False)
    rates = _span(args.rates, "rates", log=True)
    from tether_sim.plots.figures import plot_reel_maps
    from tether_sim.studies.reelmap import reel_map

    modes = MODES if args.mode == "both" else (args.mode,)
    maps = []
    for mode in modes:
        for day_night in ((True, False) if args.compare_uniform else (True,)):
            maps.append(reel_map(params, alts, rates, mode, args.short_m, args.long_m, args.settle_orbits,
                                 day_night))
    if args.png:
        plot_reel_maps(maps, args.png)
    if args.json:
        print(dump_json({"maps": [m.as_dict() for m in maps]}))
        return 0
    for m in maps:
        dens = "day/night" if m.day_night else "uniform mean"
        print(f"{m.mode} {m.short_m:g} m <-> {m.long_m:g} m ({dens} density; B = bounded, . = crosses the "
              "horizontal or goes slack)")
        print("  rate m/s: " + " ".join(f"{r:8.3g}" for r in m.rate_m_s))
        for i, h in enumerate(m.altitude_km):
            print(f"  {h:6.1f} km  " + " ".join(f"{'B' if b else '.':>8}" for b in m.bounded[i]))
    return 0
