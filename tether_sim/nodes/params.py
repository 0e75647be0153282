"""Declare a node's ROS parameters from :mod:`tether_sim.config.schema` and validate them the same way as the CLI.

Every node uses :func:`declare_schema_parameters` at start (bad values raise
:class:`~tether_sim.config.schema.ParameterError`, which :func:`run_node` turns into
one error line and exit status 2) and :func:`check_update` in its
on-set-parameters callback (bad values: ``SetParametersResult(successful=False)``
and nothing changes).
"""

from __future__ import annotations

import math
import sys
from typing import Any, Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from tether_sim.errors import TetherSimError
from tether_sim.config.schema import PARAMS, Param, ParameterError, check_params_files, json_safe, validate

__all__ = ["GROUPS", "schema_params", "descriptor", "declare_schema_parameters", "check_update", "json_safe",
           "warn_unknown_overrides", "run_node", "run_nodes", "answer_set_parameters",
           "checked_build"]

GROUPS = ("physics", "atmosphere", "orbit", "tether", "initial", "integration", "runtime")

_ROS_TYPE = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
             bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING}


def schema_params(groups: Iterable[str], names: Iterable[str] = ()) -> list[Param]:
    """The schema parameters of ``groups`` plus those named in ``names``, in schema order."""
    groups, names = set(groups), set(names)
    unknown = groups - set(GROUPS)
    if unknown:
        raise ValueError(f"unknown parameter groups {sorted(unknown)}")
    return [p for p in PARAMS if p.group in groups or p.name in names]


def descriptor(p: Param) -> ParameterDescriptor:
    """ROS descriptor of one schema parameter: type, range (inclusive), description with unit and range.

    ROS ranges are inclusive and need both ends, so an open end is +-inf and an
    exclusive bound is enforced by the schema check; parameters whose default
    is NaN ("derive it") get no ROS range, since NaN is outside every range.
    """
    unit = f" [{p.unit}]" if p.unit else ""
    d = ParameterDescriptor(name=p.name, type=_ROS_TYPE[p.type],
                            description=f"{p.description}{unit}; allowed: {p.range_text()}")
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(p.choices)
    has_range = p.minimum is not None or p.maximum is not None
    if p.type is float and has_range and not (isinstance(p.default, float) and math.isnan(p.default)):
        lo = -math.inf if p.minimum is None else float(p.minimum)
        hi = math.inf if p.maximum is None else float(p.maximum)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif p.type is int and has_range:
        lo = -(2**63) if p.minimum is None else int(p.minimum)
        hi = 2**63 - 1 if p.maximum is None else int(p.maximum)
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    return d


def declare_schema_parameters(node: Node, groups: Iterable[str], names: Iterable[str] = (),
                              build: Callable[[dict[str, Any]], Any] | None = None) -> dict[str, Any]:
    """Declare the parameters of ``groups`` on ``node`` and return their validated values.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (overrides from ``--ros-args --params-file`` apply here).
    groups : iterable of str
        Schema groups to declare (see :data:`GROUPS`).
    names : iterable of str
        Single parameters to declare besides the groups.
    build : callable, optional
        Cross-field check on the full value set, e.g. ``Simulation``; raises ParameterError.

    Raises
    ------
    ParameterError
        One line naming the parameter and what is allowed.
    """
    values: dict[str, Any] = {}
    for p in schema_params(groups, names):
        try:
            values[p.name] = node.declare_parameter(p.name, p.default, descriptor(p)).value
        except InvalidParameterTypeException as exc:
            raise ParameterError(p.name, f"must be of type {p.type.__name__} (e.g. {p.default!r}); "
                                 f"{_first_line(exc)}") from None
        except InvalidParameterValueException:
            # rclpy rejected the override against the descriptor range: let the schema say it in its words
            raw = node._parameter_overrides.get(p.name)  # noqa: SLF001 (the value rclpy refused)
            p.check(raw.value if raw is not None else p.default)
            raise ParameterError(p.name, f"must be {p.range_text()}") from None
    values = validate(values, partial=True)
    if build is not None:
        checked_build(build, values)
    return values


def checked_build(build: Callable[[dict[str, Any]], Any], values: dict[str, Any]) -> Any:
    """``build(values)``; any arithmetic failure of an impossible value set becomes a ParameterError."""
    try:
        return build(values)
    except TetherSimError:
        raise
    except (ArithmeticError, ValueError) as exc:
        raise ParameterError("parameters", f"make the run impossible ({type(exc).__name__}: {exc})") from None


def warn_unknown_overrides(node: Node) -> list[str]:
    """Log a warning for every override (``-p``, params file) that the node did not declare; returns them.

    ROS silently ignores parameters nobody declares, so a typo in a scenario file would
    otherwise go unnoticed (the simulator declares the whole schema, so it checks).
    """
    unknown = sorted(n for n in node._parameter_overrides if not node.has_parameter(n))  # noqa: SLF001
    for name in unknown:
        node.get_logger().warning(f"ignoring parameter {name!r}: not a tether_sim parameter (see the schema)")
    return unknown


def check_update(current: Mapping[str, Any], params: Sequence[Parameter[Any]],
                 build: Callable[[dict[str, Any]], Any] | None = None) -> dict[str, Any]:
    """The value set after applying ``params`` to ``current``; raises ParameterError when it is not valid.

    Parameters this node did not take from the schema (``use_sim_time`` ...) are passed through untouched.
    """
    new = dict(current)
    for prm in params:
        if prm.name not in current:
            continue
        value = prm.value
        if prm.type_ == Parameter.Type.NOT_SET:
            raise ParameterError(prm.name, "cannot be undeclared")
        new[prm.name] = value
    new = validate(new, partial=True)
    if build is not None:
        checked_build(build, new)
    return new


def answer_set_parameters(current: Mapping[str, Any], params: Sequence[Parameter[Any]],
                          build: Callable[[dict[str, Any]], Any] | None = None) -> SetParametersResult:
    """The reply to a SetParameters request: refused with the one-line reason when the new set is invalid."""
    try:
        check_update(current, params, build=build)
    except TetherSimError as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    except Exception as exc:  # noqa: BLE001 - a callback must never raise: refuse with the reason
        return SetParametersResult(successful=False, reason=f"refused: {type(exc).__name__}: {exc}")
    return SetParametersResult(successful=True)


def _first_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


class _Stop(Exception):
    """Raised by the stop guard condition's callback: SIGINT/SIGTERM, between two callbacks."""


def run_nodes(make: Callable[[], Node | list[Node]], name: str, argv: list[str] | None = None,
              loop: Callable[[Any, list[Node]], None] | None = None) -> int:
    """``main()`` of one or more nodes on one executor: init, build, spin (or ``loop(executor, nodes)``).

    An invalid parameter is one error line and exit status 2; on the way out every
    node is closed (``close()`` where it has one, e.g. the recorder) and destroyed.
    SIGINT and SIGTERM end the spin between two callbacks (a guard condition, not
    rclpy's signal handler, which shuts the context down under running callbacks),
    so the nodes are closed while the context is still valid (the recorder's final
    flush) and the exit status is 0.  A second signal while a callback does not return
    interrupts it (KeyboardInterrupt); signals during the close are ignored.
    """
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    try:  # the CLI's reader and rule for every --params-file, before rcl reads it (see schema.load_yaml)
        check_params_files(argv if argv is not None else sys.argv)
    except TetherSimError as exc:
        print(f"{name}: invalid parameter: {exc}", file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl refuses the command line (params file unreadable, a trailing -p)
        print(f"{name}: invalid ROS arguments: {_first_line(exc)}", file=sys.stderr, flush=True)
        return 2
    nodes: list[Node] = []
    previous: dict[signal.Signals, Any] = {}
    closing = False
    signals = [0]
    stop: Any = None

    def on_signal(_signum: int, _frame: Any) -> None:
        signals[0] += 1
        if signals[0] > 1 and not closing:  # a second one: a callback (or the start) does not return
            raise KeyboardInterrupt
        if stop is not None:
            stop.trigger()

    try:
        # installed before the nodes are made, so a signal during a slow start is not lost (nor ignored,
        # as SIGINT is in a background job of a non-interactive shell)
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, on_signal)
        made = make()
        nodes = made if isinstance(made, list) else [made]
        executor = SingleThreadedExecutor()
        for n in nodes:
            executor.add_node(n)

        def stop_now() -> None:
            raise _Stop()

        stop = nodes[0].create_guard_condition(stop_now)
        if signals[0]:
            stop.trigger()  # a signal came during the start: stop at once (the nodes are closed cleanly)
        if loop is None:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)  # a signal's Python handler runs when the wait returns
        else:
            loop(executor, nodes)
    except TetherSimError as exc:
        print(f"{name}: invalid parameter: {exc}", file=sys.stderr, flush=True)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException, _Stop):
        pass
    finally:
        closing = True  # signals from here on only trigger the (unused) guard: the close must finish
        for n in reversed(nodes):
            close = getattr(n, "close", None)
            if callable(close):
                close()
            n.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown()
    return 0


def run_node(make: Callable[[], Node], name: str, argv: list[str] | None = None) -> int:
    """``main()`` of one node (see :func:`run_nodes`)."""
    return run_nodes(make, name, argv)
