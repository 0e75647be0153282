"""``tether-sim``: the command line (no ROS needed, except by ``watch``, which imports rclpy when it runs).

The subcommands are the static list :data:`COMMANDS` of plain modules in
:mod:`tether_sim.cli` (each with ``NAME``, ``HELP``, ``add_arguments`` and
``run``); :func:`build_parser` builds the whole parser from it, and
:func:`main` decides every exit status in one place:

* 0: done;
* 2 (:data:`EXIT_USAGE`): bad input, one line on stderr, no traceback: an argparse
  usage error, or any :class:`~tether_sim.errors.TetherSimError` (a parameter,
  file, scenario or bag that cannot be used); a library error that names an
  option of this command's own (``workers``) is shown under its flag (``--workers``),
  a schema field under its schema name (``mass_kg``);
* 130 (:data:`EXIT_INTERRUPTED`): Ctrl-C.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from tether_sim.cli import bag, plot, reelmap, resonance, simulate, sweep, watch
from tether_sim.cli.options import add_param_options, dump_json, params_from_args
from tether_sim.config.schema import PARAM_BY_NAME
from tether_sim.errors import TetherSimError

__all__ = ["main", "build_parser", "COMMANDS", "EXIT_OK", "EXIT_USAGE", "EXIT_INTERRUPTED", "add_param_options",
           "params_from_args", "dump_json"]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

COMMANDS: tuple[ModuleType, ...] = (simulate, resonance, sweep, plot, bag, reelmap, watch)
"""The subcommands, in the order ``tether-sim --help`` lists them."""

# A negative number, scientific notation included (argparse before 3.13 takes "-1e-9" for an option and
# says "expected one argument" instead of letting the schema name the allowed range).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> Any:  # one line, exit 2 (argparse's own convention too)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())[:300]}\n")


def build_parser() -> argparse.ArgumentParser:
    """The complete ``tether-sim`` parser, every subcommand included."""
    parser = _Parser(prog="tether-sim", description="Libration of a tethered subsatellite driven by the "
                     "day/night atmospheric density difference (offline tools).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for cmd in COMMANDS:
        cmd.add_arguments(sub.add_parser(cmd.NAME, help=cmd.HELP, description=cmd.HELP))
    return parser


def _plot_bag_shorthand(argv: list[str]) -> list[str]:
    """``tether-sim plot BAG -o fig.png`` means ``tether-sim plot bag BAG -o fig.png``."""
    if len(argv) >= 2 and argv[0] == "plot" and argv[1] not in plot.KINDS and not argv[1].startswith("-"):
        try:
            is_bag = argv[1].endswith(".mcap") or Path(argv[1]).exists()
        except (OSError, ValueError):  # a name too long, a NUL: not a bag, let argparse say so
            is_bag = False
        if is_bag:
            return ["plot", "bag", *argv[1:]]
    return argv


def _chosen(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[argparse.ArgumentParser]:
    """The parser and the (nested) subparsers that ``args`` went through."""
    chain = [parser]
    while True:
        subs = [a for a in chain[-1]._actions if isinstance(a, argparse._SubParsersAction)]  # noqa: SLF001
        if not subs:
            return chain
        name = getattr(args, subs[0].dest, None)
        if name not in subs[0].choices:
            return chain
        chain.append(subs[0].choices[name])


def _message(exc: TetherSimError, chain: list[argparse.ArgumentParser]) -> str:
    """The one-line message: a field that is one of this command's own options is shown as its flag."""
    text = str(exc)
    field = getattr(exc, "field", "")
    if field and field not in PARAM_BY_NAME and text.startswith(f"{field}: "):
        for p in chain:
            for a in p._actions:  # noqa: SLF001
                if a.dest == field:
                    flag = next((s for s in a.option_strings if s.startswith("--")), None) or a.metavar or field
                    return f"{flag}: {text[len(field) + 2:]}"
    return text


def _emptied_option(chain: list[argparse.ArgumentParser], args: argparse.Namespace) -> str:
    """The flag of a one-value option that argparse left as [] (Python 3.11 drops a value of exactly '--',
    as in ``--points=--``), or ''."""
    for p in chain:
        for a in p._actions:  # noqa: SLF001
            if (isinstance(a, argparse._StoreAction) and a.nargs is None and a.option_strings  # noqa: SLF001
                    and isinstance(getattr(args, a.dest, None), list)):
                return a.option_strings[-1]
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tether-sim`` console script: returns the exit status (never raises SystemExit)."""
    parser = build_parser()
    try:
        args = parser.parse_args(_plot_bag_shorthand(list(sys.argv[1:] if argv is None else argv)))
    except SystemExit as exc:  # argparse: a usage error (2, its one line already printed) or --help (0)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    chain = _chosen(parser, args)
    where = " ".join(p.prog.split()[-1] if i else p.prog for i, p in enumerate(chain))
    emptied = _emptied_option(chain, args)
    if emptied:
        print(f"{where}: error: argument {emptied}: expected one value, got '--'", file=sys.stderr)
        return EXIT_USAGE
    try:
        return int(COMMANDS[[c.NAME for c in COMMANDS].index(args.command)].run(args) or EXIT_OK)
    except TetherSimError as exc:
        print(f"{where}: error: {' '.join(_message(exc, chain).split())}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `tether-sim ... | head`: the reader has what it wanted
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
