"""Libration control by reel rate (no ROS): design model, H-infinity synthesis, control laws, analysis.

>>> from tether_sim.control import make_controller
>>> law = make_controller("robust", {"controller": "robust"})   # doctest: +SKIP
>>> Simulation.from_scenario("paper_fig4", orbits=100).run(controller=law)   # doctest: +SKIP

``make_controller(name, params)`` gives None for ``none`` (the scenario's own
length law), else a fresh :class:`~tether_sim.control.laws.ControlLaw`.
"""

from __future__ import annotations

from typing import Any, Mapping

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import CONTROLLERS
from tether_sim.errors import ParameterError
from tether_sim.control.laws import ControlLaw, ReelLimits, RobustLaw, RuppLaw

__all__ = ["CONTROLLERS", "make_controller", "ControlLaw", "ReelLimits", "RobustLaw", "RuppLaw"]

_LAWS = {"rupp": RuppLaw, "robust": RobustLaw}


def make_controller(name: str | None, params: RunConfig | Mapping[str, Any]) -> ControlLaw | None:
    """The law ``name`` (``none``/None: no controller) configured from schema ``params``."""
    name = "none" if name is None else name
    if name not in CONTROLLERS:
        raise ParameterError("controller", f"must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if name == "none":
        return None
    return _LAWS[name](RunConfig.from_mapping(params))
