"""The errors of tether_sim: one base, and one sibling per kind of input a front end reports.

Every front end (the CLI, the nodes, the bringup) catches :class:`TetherSimError`
and reports its message, one line, with exit status 2 (CLI) or a refused
parameter (node). No ROS import.
"""

from __future__ import annotations

import reprlib
from typing import Any

__all__ = ["TetherSimError", "ParameterError", "BagError", "clip", "short_repr", "MESSAGE_CHARS"]

MESSAGE_CHARS = 200  # the most of any one value or foreign text quoted in a message


def clip(text: str, limit: int = MESSAGE_CHARS) -> str:
    """``text`` on one line and at most ``limit`` characters (``...`` marks a cut)."""
    one = " ".join(str(text).split())
    return one if len(one) <= limit else one[: max(limit - 3, 0)] + "..."


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlong = 40
for _attr in ("maxlist", "maxtuple", "maxdict", "maxset", "maxfrozenset", "maxdeque", "maxarray"):
    setattr(_REPR, _attr, 6)


def short_repr(value: Any, limit: int = 80) -> str:
    """A repr of ``value`` whose size and cost are bounded, whatever its size or nesting (a YAML alias bomb
    shares one list a billion times over: a plain repr would expand it all)."""
    return clip(_REPR.repr(value), limit)


class TetherSimError(ValueError):
    """Base of every error tether_sim reports as one line: ``"<field>: <what is wrong>"``."""

    def __init__(self, field_name: str, message: str):
        self.field = field_name
        super().__init__(f"{field_name}: {message}")


class ParameterError(TetherSimError):
    """A parameter value, file or scenario that tether_sim cannot use.

    The message is one line that names the field and what is allowed; the CLI
    prints it and exits with status 2, the nodes reject the parameter with it.
    """


class BagError(TetherSimError):
    """A bag file or directory that cannot be used: missing, empty, truncated, corrupt, not ros2, unwritable.

    A sibling of :class:`ParameterError` (a corrupt bag is not a bad parameter); front ends
    catch :class:`TetherSimError` to report either as one line.
    """

    def __init__(self, message: str):
        self.field = "bag"
        ValueError.__init__(self, message)
