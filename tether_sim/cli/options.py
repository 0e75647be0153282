"""Option helpers shared by the ``tether-sim`` subcommands (no command lives here, nothing registers).

Every parameter option is generated from the schema, so names, defaults, units
and validation are those of the YAML files and the ROS parameters.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from typing import Any

from tether_sim.config.scenario import list_scenarios, load_scenario
from tether_sim.config.schema import PARAMS, json_safe

__all__ = ["ALIASES", "add_param_options", "params_from_args", "add_output_options", "dump_json", "option_name",
           "parse_bool", "output_path", "input_path", "MAX_PATH_CHARS"]

MAX_PATH_CHARS = 4096  # PATH_MAX on Linux; a longer name is refused here, not by an OSError later


def _path(text: str, what: str) -> str:
    if not text:
        raise argparse.ArgumentTypeError(f"empty {what} path")
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"{what} path holds a NUL character")
    if len(text) > MAX_PATH_CHARS:
        raise argparse.ArgumentTypeError(f"{what} path is {len(text)} characters long (at most {MAX_PATH_CHARS})")
    return text


def output_path(text: str) -> str:
    """A file to write: non-empty, no NUL, at most :data:`MAX_PATH_CHARS` (argparse ``type=``)."""
    return _path(text, "output")


def input_path(text: str) -> str:
    """A file or name to read: non-empty, no NUL, at most :data:`MAX_PATH_CHARS` (argparse ``type=``)."""
    return _path(text, "input")

# Short aliases (--rho-day, ...) kept for the commands people type; every schema option exists under its full name too.
ALIASES = {"rho_day_kg_m3": "--rho-day", "rho_night_kg_m3": "--rho-night"}


def option_name(name: str) -> str:
    """``mass_kg`` -> ``--mass-kg``."""
    return "--" + name.replace("_", "-")


def parse_bool(text: str) -> bool:
    """``true/false/1/0/yes/no/on/off`` (any case) as a bool; anything else is an argparse error."""
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text[:40]!r}")


_KINDS: dict[type, Callable[[str], Any]] = {float: float, int: int, str: str, bool: parse_bool}


def add_param_options(parser: argparse.ArgumentParser, groups: Sequence[str] | None = None) -> None:
    """Add ``--scenario`` and one option per CLI-visible schema parameter (of ``groups``; all when None)."""
    parser.add_argument("--scenario", default="paper_fig4", type=input_path,
                        help="packaged scenario name (" + ", ".join(list_scenarios()) + ") or a YAML path "
                        "(default: paper_fig4)")
    g = parser.add_argument_group("parameters (defaults: the scenario file, then the schema)")
    for p in PARAMS:
        if not p.cli or (groups is not None and p.group not in groups):
            continue
        flags = [option_name(p.name)] + ([ALIASES[p.name]] if p.name in ALIASES else [])
        unit = f" [{p.unit}]" if p.unit and p.unit != "1" else ""
        g.add_argument(*flags, dest=p.name, type=_KINDS[p.type], default=None,
                       metavar=p.unit.upper() if p.unit else "X", help=f"{p.description}{unit}; {p.range_text()}")


def params_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Schema values: defaults, then ``--scenario``, then the explicit options."""
    overrides = {p.name: getattr(args, p.name, None) for p in PARAMS if p.cli}
    return load_scenario(args.scenario, overrides)


def add_output_options(parser: argparse.ArgumentParser, default: str) -> None:
    """``--out PNG``, ``--title`` and ``--json`` of the figure commands."""
    parser.add_argument("--out", "-o", default=default, metavar="PNG", type=output_path,
                        help=f"image to write (default {default})")
    parser.add_argument("--title", default="", help="figure title")
    parser.add_argument("--json", action="store_true", help="print a JSON summary of what was drawn")


def dump_json(obj: Any) -> str:
    """JSON with NaN/inf written as null (strict JSON for other tools)."""
    return json.dumps(json_safe(obj), indent=2)
