"""Message definitions and type hashes as rosbag2 stores them (``rosbag2_storage_mcap``'s MessageDefinitionCache).

The schema of a channel is the ``.msg`` text of its type followed by every
dependency (``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n"`` before each, depth
first, each type once, in sorted order), read from the installed ``share/``
trees.  No ROS import here: the message classes are imported by name only when
asked for (:func:`get_message_class`).
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

from tether_sim.errors import BagError

__all__ = ["SEPARATOR", "message_definition", "type_hash", "get_message_class", "parse_type_name"]

SEPARATOR = "=" * 80 + "\n"
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_MAX_NESTING = 50


def parse_type_name(type_name: str) -> tuple[str, str, str] | None:
    """``pkg/msg/Type`` (or ``pkg/Type``) as (package, kind, name); None when it is not a type name."""
    m = _TYPE_NAME.match(type_name) if isinstance(type_name, str) and len(type_name) < 256 else None
    if not m:
        return None
    return m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


def _msg_file(package: str, kind: str, name: str) -> Path:
    for d in _share_dirs():
        p = d / package / kind / f"{name}.msg"
        if p.is_file():
            return p
    raise BagError(f"no .msg definition for {package}/{kind}/{name} (searched share/ of AMENT_PREFIX_PATH "
                   f"and {sys.prefix})")


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """The full text rosbag2 stores for ``type_name`` (``pkg/msg/Type``): the .msg and every dependency."""
    seen: set[str] = set()

    def load(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of {type_name} nests too deep")
        parts = parse_type_name(name)
        if parts is None:
            raise BagError(f"message type name {name!r} is not pkg/msg/Type")
        pkg, kind, short = parts
        text = _msg_file(pkg, kind, short).read_text(encoding="utf-8")
        out = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + "MSG: " + dep + "\n" + load(dep, depth - 1)
        return out

    return load(type_name, _MAX_NESTING)


def type_hash(type_name: str) -> str:
    """RIHS01 type hash of ``pkg/msg/Type`` from the rosidl-generated ``share/pkg/msg/Type.json`` ("" if absent)."""
    parts = parse_type_name(type_name)
    if parts is None:
        return ""
    pkg, kind, short = parts
    for d in _share_dirs():
        p = d / pkg / kind / f"{short}.json"
        if p.is_file():
            try:
                for h in json.loads(p.read_text(encoding="utf-8")).get("type_hashes", []):
                    if h.get("type_name") == f"{pkg}/{kind}/{short}":
                        return str(h.get("hash_string", ""))
            except (OSError, ValueError, AttributeError):
                return ""
    return ""


def get_message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (what rosidl_runtime_py.utilities.get_message returns)."""
    parts = parse_type_name(type_name)
    if parts is None:
        raise BagError(f"message type name {str(type_name)[:100]!r} is not pkg/msg/Type")
    # only an installed interface package is imported (a bag's type name must not import arbitrary modules)
    _msg_file(*parts)
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed in this Python") from None
