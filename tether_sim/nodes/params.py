"""Declare a node's ROS parameters from :mod:`tether_sim.config.schema` and validate them the same way as the CLI.

Every node uses :func:`declare_schema_parameters` at start (bad values raise
:class:`~tether_sim.errors.ParameterError`, which :func:`tether_sim.nodes.runner.run` turns
into one error line and exit status 2) and :func:`check_update` in its
on-set-parameters callback (bad values: ``SetParametersResult(successful=False)``
and nothing changes).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from tether_sim.config.schema import PARAMS, Param, json_safe, validate
from tether_sim.errors import ParameterError, TetherSimError

__all__ = ["GROUPS", "schema_params", "descriptor", "declare_schema_parameters", "check_update", "json_safe",
           "warn_unknown_overrides", "answer_set_parameters", "add_parameter_callbacks",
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
    # dynamic_typing: a value of the wrong type reaches the schema's check, whose refusal says what to write
    # ("must be a floating-point number, got the integer 5 ... write 5.0"), not rclpy's "expected '3' got '2'";
    # the type stays declared (ros2 param describe) and nothing of another type is ever accepted.
    d = ParameterDescriptor(name=p.name, type=_ROS_TYPE[p.type], dynamic_typing=True,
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
    values = validate(values, partial=True, strict=True)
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
    changed: dict[str, Any] = {}
    for prm in params:
        if prm.name not in current:
            continue
        if prm.type_ == Parameter.Type.NOT_SET:
            raise ParameterError(prm.name, "cannot be undeclared")
        new[prm.name] = changed[prm.name] = prm.value
    try:
        new = validate(new, partial=True, strict=True)
        if build is not None:
            checked_build(build, new)
    except ParameterError as exc:
        if not changed or exc.field in changed:
            raise
        # a cross-field rule refused the set under another field's name: say which change it refuses
        what = ", ".join(f"{k} = {v!r}" for k, v in changed.items())
        raise ParameterError(", ".join(changed), f"refused: with {what}, {exc}") from None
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


def add_parameter_callbacks(node: Node, check: Callable[[list[Parameter[Any]]], SetParametersResult],
                            after: Callable[[list[Parameter[Any]]], None]) -> None:
    """``check`` decides every parameter set, ``after`` applies an accepted one, on every distro.

    Jazzy and later run ``after`` as a post-set callback (once the values are set); Humble has no
    post-set callbacks, so there ``after`` runs inside the (only) on-set callback once ``check`` accepted
    the set (``after`` uses the parameters it is given, never ``get_parameter``, so both orders agree).
    """
    if hasattr(node, "add_post_set_parameters_callback"):
        node.add_on_set_parameters_callback(check)
        node.add_post_set_parameters_callback(after)
        return

    def check_then_apply(params: list[Parameter[Any]]) -> SetParametersResult:
        result = check(params)
        if result.successful:
            after(params)
        return result

    node.add_on_set_parameters_callback(check_then_apply)

