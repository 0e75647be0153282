"""``tether-sim bag info|export|plot BAG``: offline use of recorded runs (no ROS graph needed).

``info`` lists topics, types, counts, QoS, duration and the first crossing;
``export --csv FILE`` writes one row per published step; ``plot -o PNG``
draws theta against orbit like the paper's Fig. 4 through
:func:`tether_sim.plots.figures.plot_libration`.  The plot is also
``tether-sim plot bag BAG --out PNG`` (a kind of the plot command, see
:data:`tether_sim.cli.plot.KINDS`).  The analysis is
:mod:`tether_sim.bag.report`; this module is the argparse wiring and the
text layout.  A bag that cannot be read raises BagError, which
:func:`tether_sim.cli.main.main` reports as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from typing import TYPE_CHECKING, Any

from tether_sim.cli.options import dump_json

if TYPE_CHECKING:
    from tether_sim.bag import BagReader
    from tether_sim.bag.report import bag_info, libration_arrays, plot_bag, write_csv

__all__ = ["NAME", "HELP", "add_arguments", "run", "plot_kind_arguments", "plot_kind_run", "bag_info", "write_csv",
           "plot_bag", "libration_arrays"]

NAME = "bag"
HELP = "Recorded runs (rosbag2 MCAP bags): info, export --csv, plot"

_REPORT = ("bag_info", "write_csv", "plot_bag", "libration_arrays")
"""The analysis names this module re-exports from :mod:`tether_sim.bag.report` (numpy), loaded on first use
so that building the parser loads neither numpy nor the bag reader."""


def __getattr__(name: str) -> Any:
    """The re-exported names of :data:`_REPORT`, imported on first use (PEP 562)."""
    if name not in _REPORT:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module("tether_sim.bag.report"), name)
    globals()[name] = value
    return value


def _open(args: argparse.Namespace) -> BagReader:
    from tether_sim.bag import BagReader

    return BagReader(args.bag, recover=getattr(args, "recover", False)).open()


def _qos_text(profiles: list[dict[str, Any]]) -> str:
    if not profiles:
        return "-"
    kinds = sorted({f"{p.get('reliability', '?')}/{p.get('durability', '?')}" for p in profiles})
    return ",".join(kinds)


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


# --- argparse wiring -------------------------------------------------------------------------------------------

def _bag_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    p.add_argument("--recover", action="store_true", help="read a recording that did not finish (killed "
                   "recorder): its complete chunks")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``bag`` subcommands (info, export, plot) and their options to ``parser``."""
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
    """Run ``tether-sim bag``; returns the exit status."""
    from tether_sim.bag.report import bag_info, plot_bag, write_csv

    reader = _open(args)
    if args.bag_command == "info":
        info = bag_info(reader)
        print(dump_json(info) if args.json else _text(info))
    elif args.bag_command == "export":
        n = write_csv(reader, args.csv)
        print(f"wrote {n} samples to {args.csv}")
    elif args.bag_command == "plot":
        rep = plot_bag(reader, args.out, args.title)
        if rep["psi1_from"].startswith("paper_fig4"):
            print(f"tether-sim bag plot: note: {reader.path} has no /tether/scenario; night arcs drawn "
                  "with paper_fig4's shadow angle", file=sys.stderr)
        print(dump_json(rep) if args.json else f"wrote {rep['out']}")
    return 0


# `tether-sim plot bag BAG --out PNG` beside the plot command's other kinds.
def plot_kind_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``tether-sim plot bag`` to ``p``."""
    _bag_arg(p)
    p.add_argument("-o", "--out", default="fig4_bag.png", metavar="PNG", help="image to write")
    p.add_argument("--title", default="", help="figure title")
    p.add_argument("--json", action="store_true", help="print a JSON summary of what was drawn")


def plot_kind_run(args: argparse.Namespace) -> int:
    """Run ``tether-sim plot bag`` as ``bag plot``; returns the exit status."""
    args.bag_command = "plot"
    return run(args)

