"""YAML in yaml-cpp's block style: what rosbag2's ``YAML::Dump`` and its ``metadata.yaml`` look like.

Two-space indents, sequences of mappings as ``- key: value``, empty
containers as ``{}``/``[]``, ``~`` for null, strings plain when YAML reads them
back as the same string and quoted otherwise.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import yaml

__all__ = ["dump_yaml"]


def _scalar(v: Any) -> str:
    if v is None:
        return "~"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    if s == "":
        return '""'
    try:
        plain_ok = yaml.safe_load(s) == s and "\n" not in s and not s.startswith(("-", "?", ":", " ")) \
            and not s.endswith(" ") and ": " not in s and " #" not in s
    except yaml.YAMLError:
        plain_ok = False
    return s if plain_ok else json.dumps(s)


def _emit(node: Any, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(node, Mapping):
        for k, v in node.items():
            if isinstance(v, (Mapping, list, tuple)) and v:
                lines.append(f"{pad}{k}:")
                lines += _emit(v, indent + 2)
            elif isinstance(v, Mapping):
                lines.append(f"{pad}{k}: {{}}")
            elif isinstance(v, (list, tuple)):
                lines.append(f"{pad}{k}: []")
            else:
                lines.append(f"{pad}{k}: {_scalar(v)}")
    elif isinstance(node, (list, tuple)):
        for item in node:
            if isinstance(item, (Mapping, list, tuple)) and item:
                sub = _emit(item, indent + 2)
                sub[0] = f"{pad}- " + sub[0][indent + 2:]
                lines += sub
            else:
                lines.append(f"{pad}- {_scalar(item) if not isinstance(item, (Mapping, list, tuple)) else '[]'}")
    else:
        lines.append(pad + _scalar(node))
    return lines


def dump_yaml(node: Any) -> str:
    """Block YAML as yaml-cpp emits it (2-space indents, no trailing newline)."""
    return "\n".join(_emit(node, 0))
