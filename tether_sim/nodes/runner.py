"""One ``main()`` for every node entry point: arguments, ``--help``, signals, spin, close.

Every console script that starts nodes (simulator, density_model, monitor, scene, controller,
bringup, recorder, replay, foxglove_bridge) goes through :func:`parse` and :func:`run`
(or :func:`main`, both in one call):

1. the command line is split at ``--ros-args``; ROS arguments that rcl does not know (a tool
   option written after ``--ros-args``, e.g. ``bringup --ros-args -p orbits:=2 --exit-when-done``)
   are one line naming them, with the hint that tool options go before ``--ros-args``, and exit 2;
2. the tool's own options are parsed by argparse: ``--help`` prints the usage, the options and the
   ROS parameters the entry point declares (from :mod:`tether_sim.config.schema`) and exits 0
   before rclpy is initialized, so it starts no node and never touches DDS;
3. ``--params-file`` files are read by the schema's reader first (one line, exit 2), then rclpy is
   initialized without its signal handlers and the nodes are made; an invalid parameter is one
   line and exit 2, a bag or recording-path problem one ``error:`` line that says so, exit 2;
4. SIGINT and SIGTERM set :attr:`Run.stop` and wake the executor through a guard condition, so the
   spin ends between two callbacks while the context is still valid; a second signal while a
   callback does not return interrupts it (KeyboardInterrupt); signals during the close are ignored;
5. with ``TETHER_SIM_EXIT_WITH_PARENT=1`` in the environment (the launch file sets it) the process
   gets SIGTERM when its parent dies (Linux ``PR_SET_PDEATHSIG``), so a launch that is killed or
   fails never leaves nodes running on the domain;
6. on the way out every node is closed (``close()`` where it has one: the recorder's final flush,
   the Foxglove server) and destroyed, the previous signal handlers are restored and rclpy is shut
   down.  The exit status is the loop's (0 when it returns None).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from tether_sim.config.scenario import check_params_files
from tether_sim.config.schema import Param
from tether_sim.errors import ParameterError, TetherSimError

if TYPE_CHECKING:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

__all__ = ["EXIT_USAGE", "ROS_ARGS_HINT", "Run", "parameters_help", "make_parser", "parse", "run", "main",
           "first_line", "exit_with_parent"]

EXIT_USAGE = 2
"""Exit status of a bad command line, an invalid parameter or an unusable file (as argparse and the CLI)."""

ROS_ARGS_HINT = "tool options go before --ros-args (PROG [options] --ros-args -p NAME:=VALUE ...)"
"""The hint printed with unknown ROS arguments (PROG is the entry point's name)."""


@dataclass
class Run:
    """What a loop gets: the executor with every node added, the nodes (in the order made), the stop event."""

    executor: SingleThreadedExecutor
    nodes: list[Node]
    stop: threading.Event = field(default_factory=threading.Event)

    def spin(self, timeout_s: float = 0.1) -> None:
        """Serve callbacks until a signal (or anything else) sets :attr:`stop`, or the context ends."""
        import rclpy

        while rclpy.ok() and not self.stop.is_set():
            self.executor.spin_once(timeout_sec=timeout_s)


def _default_text(p: Param) -> str:
    d = p.default
    if isinstance(d, float) and math.isnan(d):
        return "derived"
    return repr(d) if isinstance(d, str) else f"{d}"


def parameters_help(params: Iterable[Param]) -> str:
    """The ROS parameters of an entry point, one line each: name, type, default, unit, range, description."""
    params = list(params)
    if not params:
        return "ROS parameters: none of tether_sim's own (standard ROS arguments go after --ros-args)."
    width = max(len(p.name) for p in params)
    lines = ["ROS parameters (set with --ros-args -p NAME:=VALUE or --params-file FILE.yaml, "
             "e.g. msg_configs/paper_fig4.yaml):"]
    for p in params:
        unit = f" {p.unit}" if p.unit and p.unit != "1" else ""
        lines.append(f"  {p.name:<{width}}  {p.type.__name__:<5} default {_default_text(p)}{unit}; "
                     f"{p.range_text()}: {p.description}")
    return "\n".join(lines)


def make_parser(prog: str, description: str, params: Iterable[Param] = (),
                parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """``parser`` (or a new one with no options of its own) with the usage and parameters of ``prog``."""
    p = parser or argparse.ArgumentParser(prog=prog, description=description)
    p.prog = prog
    p.usage = None
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    if p.description is None:
        p.description = description
    p.epilog = (parameters_help(params) + f"\n\nROS arguments come last: {prog} [options] --ros-args "
                "[-p NAME:=VALUE] [--params-file FILE] [-r __node:=NAME] [--log-level LEVEL]")
    return p


def _split_ros_args(prog: str, argv: Sequence[str]) -> list[str]:
    """The tool's own arguments of ``argv`` (without the program name); exits 2 on bad ROS arguments."""
    from rclpy.utilities import remove_ros_args

    try:  # the CLI's reader and rule for every --params-file, before rcl parses any of them
        check_params_files([prog, *argv])
    except TetherSimError as exc:
        print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_USAGE) from None
    try:
        return list(remove_ros_args([prog, *argv])[1:])
    except Exception as exc:  # noqa: BLE001 - rcl's UnknownROSArgsError / RCLInvalidROSArgsError
        name = type(exc).__name__
        if name == "UnknownROSArgsError":
            _usage_exit(prog, f"unknown ROS arguments {exc}; {ROS_ARGS_HINT.replace('PROG', prog)}")
        _usage_exit(prog, f"invalid ROS arguments: {_first_line(exc)}")
    raise AssertionError("unreachable")


def _usage_exit(prog: str, message: str) -> None:
    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(EXIT_USAGE)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def parse(prog: str, argv: Sequence[str] | None, description: str, params: Iterable[Param] = (),
          parser: argparse.ArgumentParser | None = None) -> tuple[argparse.Namespace, list[str]]:
    """The tool's options and the full argument list for rclpy (``argv`` without the program name).

    ``--help`` exits 0 and a bad command line exits 2 (SystemExit, as argparse does), before any
    ROS initialization.
    """
    full = list(sys.argv[1:] if argv is None else argv)
    own = _split_ros_args(prog, full)
    args = make_parser(prog, description, params, parser).parse_args(own)
    return args, full


class _Signals:
    """SIGINT / SIGTERM while a runner lives: the first sets ``stop`` and wakes the executor, a second interrupts."""

    def __init__(self, stop: threading.Event) -> None:
        self.stop = stop
        self.count = 0
        self.closing = False  # the nodes (and the guard condition) are being destroyed: the close must finish
        self.wake: Any = None
        self._previous: dict[signal.Signals, Any] = {}

    def __call__(self, _signum: int, _frame: Any) -> None:
        self.count += 1
        self.stop.set()
        if self.closing:
            return
        if self.count > 1:  # a second one: a callback (or the start) does not return
            raise KeyboardInterrupt
        if self.wake is not None:
            self.wake.trigger()

    def install(self) -> None:
        """Handle SIGINT and SIGTERM here, keeping the previous handlers."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self)

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _init_rclpy(prog: str, argv: list[str]) -> int | None:
    """Initialize rclpy with ``argv``; an exit status when the run ends here, else None."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    if os.environ.get("TETHER_SIM_EXIT_WITH_PARENT") == "1" and not exit_with_parent():
        return 0  # the parent is already gone: nobody would ever stop this process
    try:
        rclpy.init(args=[prog, *argv], signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl refuses the command line (params file unreadable, ...)
        hint = f"; {ROS_ARGS_HINT.replace('PROG', prog)}" if type(exc).__name__ == "UnknownROSArgsError" else ""
        print(f"{prog}: error: invalid ROS arguments: {_first_line(exc)}{hint}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    return None


def _close(nodes: list[Node]) -> None:
    """Close (when they can) and destroy ``nodes``, the last made first."""
    for n in reversed(nodes):
        close = getattr(n, "close", None)
        if callable(close):
            close()
        n.destroy_node()


def run(prog: str, make: Callable[[], Node | list[Node]], argv: Sequence[str],
        loop: Callable[[Run], int | None] | None = None, stop: threading.Event | None = None) -> int:
    """Initialize rclpy with ``argv`` (no program name), make the nodes, spin (or ``loop``), close; the exit status.

    Parameters
    ----------
    make : callable
        Builds the node or nodes (after rclpy.init); raises ParameterError or BagError for one-line refusals.
    loop : callable, optional
        Runs the entry point (default :meth:`Run.spin`); returns the exit status or None for 0.
    stop : threading.Event, optional
        The event signals set (pass one to let ``make`` hand it to a node); a new one by default.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    argv = list(argv)  # its --params-file arguments were checked by parse()
    early = _init_rclpy(prog, argv)
    if early is not None:
        return early
    stop = stop if stop is not None else threading.Event()
    nodes: list[Node] = []
    signals = _Signals(stop)
    status: int | None = 0
    try:
        # installed before the nodes are made, so a signal during a slow start is not lost (nor ignored,
        # as SIGINT is in a background job of a non-interactive shell)
        signals.install()
        made = make()
        nodes = made if isinstance(made, list) else [made]
        executor = SingleThreadedExecutor()
        for n in nodes:
            executor.add_node(n)
        signals.wake = nodes[0].create_guard_condition(lambda: None)  # wakes the executor's wait on a signal
        current = Run(executor, nodes, stop)
        if loop is None:
            current.spin()
        else:
            status = loop(current)
    except ParameterError as exc:
        print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
        status = EXIT_USAGE
    except TetherSimError as exc:  # a bag or recording path ("cannot record to ..."): not a parameter
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        status = EXIT_USAGE
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signals.closing = True  # signals from here on only set the stop event: the close must finish
        _close(nodes)
        signals.restore()
        rclpy.try_shutdown()
    return status or 0


def main(prog: str, make: Callable[[argparse.Namespace], Node | list[Node]], argv: Sequence[str] | None,
         description: str, params: Iterable[Param] = (), parser: argparse.ArgumentParser | None = None,
         loop: Callable[[Run, argparse.Namespace], int | None] | None = None) -> int:
    """:func:`parse` then :func:`run`: the whole ``main()`` of a node entry point."""
    args, full = parse(prog, argv, description, params, parser)
    return run(prog, lambda: make(args), full, None if loop is None else (lambda r: loop(r, args)))


def exit_with_parent() -> bool:
    """Ask the kernel for SIGTERM when the parent process dies (Linux); False when it already has."""
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        with contextlib.suppress(OSError, AttributeError):  # no prctl: the launch's own shutdown still ends the process
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    return parent != 1 and os.getppid() == parent


def first_line(doc: str | None) -> str:
    """The first sentence of a module docstring, without reST markup (the ``--help`` description)."""
    text = (doc or "").strip().split("\n\n")[0]
    return " ".join(text.split()).replace("``", "").replace(":class:", "").replace("`", "")
