"""The errors of tether_sim: one base, and one sibling per kind of input a front end reports.

Every front end (the CLI, the nodes, the bringup) catches :class:`TetherSimError`
and reports its message, one line, with exit status 2 (CLI) or a refused
parameter (node). No ROS import.
"""

from __future__ import annotations

__all__ = ["TetherSimError", "ParameterError", "BagError"]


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
