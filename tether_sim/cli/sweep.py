"""``tether-sim sweep``: resonance map over altitude and C_D A/(m l) (see :mod:`tether_sim.studies.sweep`)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import TYPE_CHECKING, Any

from tether_sim.cli.options import add_param_options, dump_json, output_path, params_from_args
from tether_sim.config.schema import DEFAULT_SCALE_HEIGHT_KM

if TYPE_CHECKING:  # the sweep pulls numpy and the batch kernels: loaded when the command runs
    from tether_sim.studies.sweep import SweepSpec
    from tether_sim.studies.sweep_map import SweepResult

__all__ = ["NAME", "HELP", "add_arguments", "run", "spec_from_args", "SCHEMA_GROUPS"]

NAME = "sweep"
HELP = "Resonance map over altitude and C_D A/(m l): orbits to the first horizontal crossing"

# Tether geometry is what the map varies, so only the atmosphere and the run length come from the schema.
SCHEMA_GROUPS = ("atmosphere", "integration")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the grid, run and output options of ``tether-sim sweep`` to ``parser``."""
    g = parser.add_argument_group("grid")
    g.add_argument("--altitude-km-min", type=float, default=120.0, metavar="KM", help="lowest altitude (default 120)")
    g.add_argument("--altitude-km-max", type=float, default=250.0, metavar="KM", help="highest altitude (default 250)")
    g.add_argument("--altitude-points", type=int, default=66, metavar="N", help="altitude points, linear (default 66)")
    g.add_argument("--ballistic-min", type=float, default=1e-5, metavar="M2/KG/M",
                   help="smallest C_D A/(m l) [m^2/(kg m)] (default 1e-5)")
    g.add_argument("--ballistic-max", type=float, default=1e-3, metavar="M2/KG/M",
                   help="largest C_D A/(m l) (default 1e-3)")
    g.add_argument("--ballistic-points", type=int, default=81, metavar="N", help="ballistic points, log-spaced "
                   "(default 81)")
    g.add_argument("--scale-height-km", type=float, default=DEFAULT_SCALE_HEIGHT_KM, metavar="KM",
                   help="two_level/smooth only: rho_day and rho_night hold at --altitude-km and scale as "
                   f"exp(-(h - h0)/H) (default {DEFAULT_SCALE_HEIGHT_KM:g} km; 0: the same densities at every "
                   "altitude)")
    add_param_options(parser, groups=SCHEMA_GROUPS)
    parser.add_argument("--altitude-km", dest="altitude_km", type=float, default=None, metavar="KM",
                        help="two_level/smooth: altitude at which --rho-day/--rho-night hold (default: the "
                        "scenario's, 160 km)")
    parser.add_argument("--earth-radius-km", dest="earth_radius_km", type=float, default=None, metavar="KM",
                        help="Earth radius R_E (default 6378 km)")
    x = parser.add_argument_group("execution and output")
    x.add_argument("--workers", type=int, default=1, metavar="K", help="local worker processes (default 1; at most "
                   "the CPU count, a larger value is capped with a note on stderr)")
    x.add_argument("--dask-scheduler", metavar="ADDRESS", default=None,
                   help="run the chunks on this dask.distributed scheduler (e.g. tcp://10.0.0.5:8786)")
    x.add_argument("--chunk-points", type=int, default=None, metavar="N", help="points per chunk (default: ~8 "
                   "chunks per worker)")
    x.add_argument("--out", metavar="PNG", default="sweep.png", type=output_path, help="map image (default sweep.png)")
    x.add_argument("--csv", dest="csv_path", metavar="FILE", default=None, type=output_path, help="every point as CSV")
    x.add_argument("--npz", dest="npz_path", metavar="FILE", default=None, type=output_path,
                   help="grid and fields as NPZ (written to FILE exactly as given: no .npz is added)")
    x.add_argument("--floquet-out", metavar="PNG", default=None, type=output_path,
                   help="also write the Floquet-vs-simulation map")
    x.add_argument("--no-floquet-overlay", action="store_true", help="map without the Floquet lines")
    x.add_argument("--no-floquet-summary", action="store_true", help="leave the Floquet-vs-simulation numbers "
                   "out of the summary (they cost one more short batch run)")
    x.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: when it is a terminal)")
    x.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """The checked grid from the options (every bad value is a ParameterError before any work)."""
    params = params_from_args(args)
    from tether_sim.studies.sweep import SweepSpec, check_workers

    check_workers(args.workers, args.chunk_points)
    return SweepSpec.from_ranges(params, (args.altitude_km_min, args.altitude_km_max, args.altitude_points),
                                 (args.ballistic_min, args.ballistic_max, args.ballistic_points),
                                 args.scale_height_km)


def _text(summary: dict[str, Any]) -> str:
    g = summary["grid"]
    lines = [f"Map: {g['altitude_km'][2]} altitudes {g['altitude_km'][0]:g}-{g['altitude_km'][1]:g} km x "
             f"{g['ballistic'][2]} C_D A/(m l) {g['ballistic'][0]:.3g}-{g['ballistic'][1]:.3g} m^2/(kg m), "
             f"{summary['orbits']:g} orbits, density {summary['density_model']}",
             f"Points: {summary['points']}; crossed {summary['crossed']}, no crossing {summary['no_crossing']}, "
             f"no steady state (C_i >= 3) {summary['no_steady_state']}; slack tether (run ended at tension 0) "
             f"{summary['slack']}"]
    f = summary["fastest_crossing"]
    if f:
        lines.append(f"Fastest crossing: orbit {f['orbit']:.3f} at h = {f['altitude_km']:.1f} km, "
                     f"C_D A/(m l) = {f['ballistic']:.4g}")
    fc = summary.get("floquet_comparison")
    if fc and fc["crossing_agreement"] is not None:
        rat = fc["ratio_to_eq10_night"]
        lines.append(f"Linear (Floquet) vs simulation: same crossing verdict at "
                     f"{100 * fc['crossing_agreement']:.1f}% of points; only the simulation crosses at "
                     f"{fc['only_simulation_crosses']}, only the linear motion at {fc['only_linear_crosses']}")
        if rat["floquet_phase_2pi"]:
            lines.append(f"Floquet resonance (phase 2 pi per orbit) at {rat['floquet_phase_2pi']['median']:.3f} x "
                         "Eq. (10) (median over altitude)")
        t = fc["tethers_on_eq10_night"]
        if t["no_line"] < t["altitudes"]:
            lines.append(f"Tethers on Eq. (10) (night): {t['crossed']} of {t['altitudes']} altitudes cross, "
                         f"{t['no_crossing']} do not, {t['no_steady_state']} have no steady state (C1 >= 3)")
    lines.append(f"Wall time {summary['wall_time_s']:.2f} s; wrote {', '.join(summary['outputs'])}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``tether-sim sweep``; returns the exit status."""
    spec = spec_from_args(args)
    from tether_sim.plots.figures import plot_floquet, plot_sweep
    from tether_sim.studies.sweep import check_workers, run_sweep

    progress = {"auto": None, "on": True, "off": False}[args.progress]
    workers = check_workers(args.workers, args.chunk_points)
    if workers < args.workers:
        print(f"tether-sim sweep: note: --workers {args.workers} capped at {workers} (the CPU count)", file=sys.stderr)
    t0 = time.perf_counter()
    result: SweepResult = run_sweep(spec, workers=workers, dask_scheduler=args.dask_scheduler,
                                    chunk_points=args.chunk_points, progress=progress)
    wall = time.perf_counter() - t0
    outputs = [str(plot_sweep(result, out=args.out, floquet_overlay=not args.no_floquet_overlay))]
    if args.floquet_out:
        outputs.append(str(plot_floquet(result, out=args.floquet_out)))
    if args.csv_path is not None:
        outputs.append(str(result.write_csv(args.csv_path)))
    if args.npz_path is not None:
        outputs.append(str(result.write_npz(args.npz_path)))
    summary = result.summary()
    if not args.no_floquet_summary:
        summary["floquet_comparison"] = result.floquet_comparison()
    summary["wall_time_s"] = wall
    summary["points_per_s"] = summary["points"] / wall if wall > 0 else math.inf
    summary["workers"] = workers
    summary["dask_scheduler"] = args.dask_scheduler
    summary["outputs"] = outputs
    print(dump_json(summary) if args.json else _text(summary))
    return 0
