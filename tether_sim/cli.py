"""``tether-sim``: the offline command line (no ROS needed).

Subcommands are registered in :data:`COMMANDS`; each has an ``add_arguments``
and a ``run`` function.  Every parameter option is generated from the
schema, so names, defaults, units and validation are those of the YAML
files and the ROS parameters.  Bad input is one line on stderr and exit
status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from .errors import TetherSimError
from .schema import PARAMS, list_scenarios, load_scenario

__all__ = ["main", "add_param_options", "params_from_args", "COMMANDS", "register"]

EXIT_USAGE = 2

COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int], str]] = {}


def register(name: str, help_text: str, add_arguments: Callable[[argparse.ArgumentParser], None],
             run: Callable[[argparse.Namespace], int]) -> None:
    """Add a subcommand: ``add_arguments(parser)`` declares its options, ``run(args)`` returns the exit code."""
    COMMANDS[name] = (add_arguments, run, help_text)


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


# Short aliases the issues and README use; every schema option exists under its full name too.
ALIASES = {"rho_day_kg_m3": "--rho-day", "rho_night_kg_m3": "--rho-night"}


def add_param_options(parser: argparse.ArgumentParser, groups: Sequence[str] | None = None) -> None:
    """Add ``--scenario`` and one option per CLI-visible schema parameter."""
    parser.add_argument("--scenario", default="paper_fig4",
                        help="packaged scenario name (" + ", ".join(list_scenarios()) + ") or a YAML path "
                        "(default: paper_fig4)")
    g = parser.add_argument_group("parameters (defaults: the scenario file, then the schema)")
    for p in PARAMS:
        if not p.cli or (groups is not None and p.group not in groups):
            continue
        flags = [_option(p.name)] + ([ALIASES[p.name]] if p.name in ALIASES else [])
        unit = f" [{p.unit}]" if p.unit and p.unit != "1" else ""
        kinds: dict[type, Callable[[str], Any]] = {float: float, int: int, str: str, bool: _parse_bool}
        kind = kinds[p.type]
        g.add_argument(*flags, dest=p.name, type=kind, default=None, metavar=p.unit.upper() if p.unit else "X",
                       help=f"{p.description}{unit}; {p.range_text()}")


def _parse_bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def params_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Schema values: defaults, then ``--scenario``, then the explicit options."""
    overrides = {p.name: getattr(args, p.name, None) for p in PARAMS if p.cli}
    return load_scenario(args.scenario, overrides)


# A negative number, scientific notation included (argparse before 3.13 takes "-1e-9" for an option and
# says "expected one argument" instead of letting the schema name the allowed range).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str):  # one line, exit 2 (argparse's own convention too)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tether-sim", description="Libration of a tethered subsatellite driven by the "
                     "day/night atmospheric density difference (offline tools).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (add, _run, help_text) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        add(sp)
    return parser


def _load_commands() -> None:
    # Subcommand modules register themselves on import.
    from . import commands  # noqa: F401


def _plot_bag_shorthand(argv: list[str]) -> list[str]:
    """``tether-sim plot BAG -o fig.png`` means ``tether-sim plot bag BAG -o fig.png``."""
    from .commands.plot import PLOTS

    if len(argv) >= 2 and argv[0] == "plot" and argv[1] not in PLOTS and (
            argv[1].endswith(".mcap") or Path(argv[1]).exists()):
        return ["plot", "bag", *argv[1:]]
    return argv


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tether-sim`` console script."""
    _load_commands()
    parser = build_parser()
    try:
        args = parser.parse_args(_plot_bag_shorthand(list(sys.argv[1:] if argv is None else argv)))
    except SystemExit as exc:  # argparse: a usage error (2, its one line already printed) or --help (0)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        return COMMANDS[args.command][1](args)
    except TetherSimError as exc:
        print(f"tether-sim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        return 0


def dump_json(obj: Any) -> str:
    """JSON with NaN/inf written as null (strict JSON for other tools)."""

    def clean(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(obj), indent=2)


if __name__ == "__main__":
    # Run as ``python -m tether_sim.cli`` this file is ``__main__``, while the subcommand modules
    # register into the importable ``tether_sim.cli``: call that module's main, not this copy's.
    from tether_sim.cli import main as _main

    sys.exit(_main())
