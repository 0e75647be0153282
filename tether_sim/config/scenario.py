"""Parameter files and packaged scenarios: the one reader for the CLI and the nodes.

A scenario file is a ROS 2 parameter file, so the same file works for
``tether-sim simulate --scenario FILE`` and for
``ros2 run tether_sim simulator --ros-args --params-file FILE``::

    /**:
      ros__parameters:
        altitude_km: 160.0
        rho_night_kg_m3: 1.04e-9

Every value read is checked against :mod:`tether_sim.config.schema`.
"""

from __future__ import annotations

import math
import os
import re
import stat
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import yaml

from tether_sim.config.schema import defaults, validate
from tether_sim.errors import ParameterError, clip, short_repr

__all__ = [
    "load_yaml",
    "parse_parameter_file",
    "check_params_files",
    "ros_params_files",
    "rcl_scalar",
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "ROS_OWN_PARAMETERS",
    "scenario_dir",
    "scenario_path",
    "list_scenarios",
    "load_scenario",
    "dump_yaml",
]

# --- parameter files: one reader for the CLI and the nodes ------------------------------------------------------
#
# A scenario file is a ROS 2 parameter file, so it must mean the same to `tether-sim --scenario` and to a
# node's `--ros-args --params-file` (rcl_yaml_param_parser).  This reader types every scalar the way rcl
# does (below), and it refuses what rcl would read differently or not at all: an alias, a duplicate key
# (rcl: the last wins, silently), several documents, an empty file, a key that is not a tether_sim
# parameter.  The nodes validate their --params-file with it before rcl reads the file, so a file is
# either accepted by both, with the same values, or refused by both with the same one-line reason.

MAX_FILE_BYTES = 1 << 20
"""The largest parameter file read (1 MiB; the packaged ones are < 2 kB). Only this much is ever read."""
MAX_DEPTH = 16
"""Nesting levels of mappings/sequences a parameter file may use."""
ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""rclpy's own node parameters: allowed in a file, ignored by the CLI."""

_STR_TAG = "tag:yaml.org,2002:str"
_TRUE = frozenset({"Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"})
_FALSE = frozenset({"N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"})
_INT = re.compile(r"[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)\Z")  # C strtol, base 0
_DEC = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")  # C strtod, decimal
_HEX = re.compile(r"[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?\Z")
_WORD = re.compile(r"[+-]?(?:inf|infinity|nan(?:\([0-9A-Za-z_]*\))?)\Z", re.IGNORECASE)
_SPECIAL = {f"{sign}.{word}": float(f"{sign}{word[:3]}") for sign in ("", "+", "-")
            for word in ("inf", "Inf", "INF", "nan", "NaN", "NAN")}


def rcl_scalar(text: str, quoted: bool = False) -> bool | int | float | str:
    """The value rcl_yaml_param_parser gives a YAML scalar.

    Quoted (or tagged ``!!str``): the string.  Else, in this order: a bool (``true``/``yes``/``on``/``y``
    and their False words, in the three spellings rcl lists); an int64 (C ``strtol`` base 0: ``017`` is
    octal, ``0x1F`` hex; no ``_`` or ``:``); a double (C ``strtod``: ``1e-9``, ``.5``, ``0x1p3``,
    ``inf``, ``nan``, plus YAML's ``.inf``/``.nan``; a value that over- or underflows a double stays
    text); otherwise the string (``1:30``, ``1_000``, ``null``, ``~`` and ISO dates are strings).
    """
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.match(text):
        digits = text.lstrip("+-")
        sign = -1 if text.startswith("-") else 1
        if digits[:2] in ("0x", "0X"):
            n = int(digits[2:], 16)
        elif len(digits) > 1 and digits[0] == "0":
            n = int(digits, 8)
        else:
            n = int(digits)
        n *= sign
        if -(2**63) <= n < 2**63:
            return n  # beyond int64 strtol fails with ERANGE and rcl tries a double
    if text in _SPECIAL:
        return _SPECIAL[text]
    hexa = bool(_HEX.match(text))
    if hexa or _DEC.match(text) or _WORD.match(text):
        x = float.fromhex(text) if hexa else float(text)
        if _WORD.match(text):
            return x
        mantissa = re.split(r"[pP]" if hexa else r"[eE]", text.lstrip("+-")[2:] if hexa else text)[0]
        if math.isinf(x) or (x == 0.0 and re.search(r"[1-9a-fA-F]" if hexa else r"[1-9]", mantissa)) or (
                x != 0.0 and abs(x) < sys.float_info.min):
            return text  # strtod's ERANGE (overflow, underflow, subnormal): rcl keeps the text
        return x
    return text


class _Refused(Exception):
    """A parameter file this reader does not accept (the message says why and where)."""


def _at(mark: Any) -> str:
    return f" at line {mark.line + 1}" if mark is not None else ""


class _RclComposer(yaml.SafeLoader):
    """PyYAML's parser and composer only: aliases and deep nesting refused, explicit ``!!str`` tags kept."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            mark = cast(Any, self).peek_event().start_mark
            raise _Refused(f"YAML aliases are not supported (rcl refuses them too){_at(mark)}")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels{_at(cast(Any, self).peek_event().start_mark)}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_scalar_node(self, anchor: Any) -> Any:
        tag = cast(Any, self).peek_event().tag
        node = super().compose_scalar_node(anchor)
        setattr(node, "explicit_str", tag == _STR_TAG)  # noqa: B010 (a flag of our own on a PyYAML node)
        return node


def _to_python(node: Any) -> Any:
    if isinstance(node, yaml.ScalarNode):
        quoted = node.style in ("'", '"') or getattr(node, "explicit_str", False)
        if node.value == "" and not quoted:
            raise _Refused(f"a key without a value{_at(node.start_mark)}")
        return rcl_scalar(node.value, quoted)
    if isinstance(node, yaml.SequenceNode):
        return [_to_python(n) for n in node.value]
    out: dict[str, Any] = {}
    for k, v in node.value:
        if not isinstance(k, yaml.ScalarNode):
            raise _Refused(f"a key must be a name, not a mapping or sequence{_at(k.start_mark)}")
        if k.value in out:
            raise _Refused(f"duplicate key {short_repr(k.value)}{_at(k.start_mark)} (rcl would keep the last one "
                           "silently)")
        out[k.value] = _to_python(v)
    return out


def _flatten(block: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings as rcl's dotted parameter names (``a: {b: 1}`` is ``a.b``)."""
    out: dict[str, Any] = {}
    for k, v in block.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _read_bytes(path: Path, source: str) -> bytes:
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError(source, "cannot read scenario file (not a regular file)")
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ParameterError(source, f"cannot read scenario file ({exc.strerror or exc})") from None
    except ValueError as exc:  # an embedded NUL in the name
        raise ParameterError(source, f"cannot read scenario file ({exc})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(source, f"larger than {MAX_FILE_BYTES >> 20} MiB: not a parameter file")
    return data


def parse_parameter_file(path: str | Path) -> dict[str, Any]:
    """Every parameter a ROS 2 parameter file sets, typed as rcl types them (no schema check).

    The file is a mapping of node names (``/**``, ``/simulator``, ...) to exactly one key
    ``ros__parameters``; the blocks are merged (a name set in two blocks must have one value).
    Raises ParameterError naming the file for anything the reader refuses (see the module's rules).
    """
    path = Path(path)
    source = clip(str(path), 120)
    data = _read_bytes(path, source)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(source, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") \
            from None
    loader = None
    try:
        loader = _RclComposer(text)  # its reader already refuses control characters
        docs = []
        while loader.check_node():
            docs.append(loader.get_node())
            if len(docs) > 1:
                raise _Refused("holds several YAML documents (one is allowed)")
        empty = not docs or (isinstance(docs[0], yaml.ScalarNode) and docs[0].value == "" and docs[0].style is None)
        tree = None if empty else _to_python(docs[0])
    except _Refused as exc:
        raise ParameterError(source, str(exc)) from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        raise ParameterError(source, f"malformed YAML{_at(where)}: {clip(str(getattr(exc, 'problem', exc)))}") \
            from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(tree, dict) or not tree:
        raise ParameterError(source, "not a ROS 2 parameter file (expected '<node or /**>: ros__parameters: {...}'"
                             + (", the file is empty)" if tree is None else ")"))
    merged: dict[str, Any] = {}
    for node_name, block in tree.items():
        if not isinstance(block, dict) or set(block) != {"ros__parameters"} or not isinstance(
                block["ros__parameters"], dict):
            raise ParameterError(f"{source}: {clip(node_name, 60)}", "must hold exactly one key 'ros__parameters' "
                                 "mapping parameter names to values")
        for k, v in _flatten(block["ros__parameters"]).items():
            if k in merged and merged[k] != v and not (v != v and merged[k] != merged[k]):  # NaN == NaN here
                raise ParameterError(f"{source}: {clip(k, 60)}", f"set twice, to {short_repr(merged[k], 30)} and "
                                     f"{short_repr(v, 30)} (in two node blocks)")
            merged[k] = v
    return merged


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read and validate a scenario / ROS 2 parameter file (partial: only the keys it sets).

    One rule for the CLI and the nodes (:func:`parse_parameter_file`): values typed as rcl types them
    and of their parameter's ROS 2 type (``altitude_km: 160.0``, not ``160``); unknown keys refused
    (rclpy's own ``use_sim_time``, ``start_type_description_service`` and ``qos_overrides.*`` are
    allowed and left out of the result).
    """
    path = Path(path)
    values = {k: v for k, v in parse_parameter_file(path).items()
              if k not in ROS_OWN_PARAMETERS and not k.startswith("qos_overrides.")}
    try:
        return validate(values, partial=True, strict=True)
    except ParameterError as exc:
        raise ParameterError(f"{clip(path.name, 80)}: {exc.field}", str(exc).split(": ", 1)[1]) from None


def ros_params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file FILE`` arguments of a node's command line (inside ``--ros-args ... [--]``)."""
    files: list[str] = []
    in_ros = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
            i += 1
        i += 1
    return files


def check_params_files(argv: Sequence[str]) -> None:
    """Validate every ``--params-file`` of a node's command line with :func:`load_yaml` (the CLI's reader).

    Raises ParameterError for the first file the reader refuses, before rcl reads any of them, so a node
    refuses exactly the files ``tether-sim --scenario`` refuses, with the same message.
    """
    for f in ros_params_files(argv):
        load_yaml(f)


def scenario_dir() -> Path:
    """Where the packaged scenario files live (installed share/ or the source tree)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent.parent / "msg_configs"]
    try:  # an ament install: share/tether_sim/msg_configs
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("tether_sim")) / "msg_configs")
    except Exception:  # not installed in an ament index: the source tree is enough
        pass
    for c in candidates:
        if c.is_dir():
            return c
    return candidates[0]


def list_scenarios() -> list[str]:
    """Names of the packaged scenarios (msg_configs/*.yaml)."""
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def scenario_path(name_or_path: str) -> Path:
    """Resolve a scenario name (``paper_fig4``) or a path to its YAML file."""
    if not isinstance(name_or_path, (str, Path)) or not str(name_or_path):
        raise ParameterError("scenario", f"needs a packaged scenario name or a YAML path, got "
                             f"{short_repr(name_or_path)}")
    p = Path(name_or_path)
    try:
        exists = p.exists()
    except (OSError, ValueError):  # a name too long for the file system, a NUL: not a file here
        exists = False
    if p.suffix in (".yaml", ".yml") or exists or "/" in str(name_or_path):
        return p
    candidate = scenario_dir() / f"{name_or_path}.yaml"
    try:
        known = candidate.is_file()
    except (OSError, ValueError):
        known = False
    if not known:
        raise ParameterError("scenario", f"unknown scenario {short_repr(str(name_or_path), 60)} "
                             f"(known: {', '.join(list_scenarios())})")
    return candidate


def load_scenario(name_or_path: str | None, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Full validated parameter set: defaults, then the scenario file (None: none), then ``overrides``."""
    values = defaults()
    if name_or_path is not None:
        values.update(load_yaml(scenario_path(name_or_path)))
    if overrides:
        values.update(validate({k: v for k, v in overrides.items() if v is not None}, partial=True))
    return values


def dump_yaml(values: Mapping[str, Any], node: str = "/**") -> str:
    """A ROS 2 parameter file holding ``values``."""
    clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in values.items()}
    clean = {k: v for k, v in clean.items() if v is not None}
    return yaml.safe_dump({node: {"ros__parameters": clean}}, sort_keys=False)
