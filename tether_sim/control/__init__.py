"""Libration control by reel rate (no ROS): design model, H-infinity synthesis, control laws, analysis.

>>> from tether_sim.control import make_controller
>>> law = make_controller("robust", {"controller": "robust"})   # doctest: +SKIP
>>> Simulation.from_scenario("paper_fig4", orbits=100).run(controller=law)   # doctest: +SKIP

``make_controller(name, params)`` gives None for ``none`` (the scenario's own
length law), else a fresh :class:`~tether_sim.control.laws.ControlLaw` on the
design model (the plant's C_D, m, A unless ``design_drag_coefficient``,
``design_mass_kg``, ``design_area_m2`` say otherwise); with ``sensing:
realistic`` that law sits behind the sensor and the estimator
(:class:`~tether_sim.control.sensing.SensedLaw`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from tether_sim.config.schema import CONTROLLERS, ParameterError, validate
from tether_sim.control.laws import ControlLaw, ReelLimits, RobustLaw, RuppLaw
from tether_sim.control.sensing import SensedLaw

__all__ = ["CONTROLLERS", "make_controller", "design_params", "ControlLaw", "ReelLimits", "RobustLaw", "RuppLaw",
           "SensedLaw"]

DESIGN = {"design_drag_coefficient": "drag_coefficient", "design_mass_kg": "mass_kg", "design_area_m2": "area_m2"}
"""Design-model overrides and the plant parameter each replaces in the law's model (NaN: the plant's)."""

_LAWS = {"rupp": RuppLaw, "robust": RobustLaw}


def design_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with the plant's C_D, m, A replaced by the design model's where those are set."""
    p = validate(params)
    for k, plant in DESIGN.items():
        if not math.isnan(p[k]):
            p[plant] = p[k]
    return p


def make_controller(name: str | None, params: Mapping[str, Any]) -> ControlLaw | SensedLaw | None:
    """The law ``name`` (``none``/None: no controller) configured from schema ``params``."""
    name = "none" if name is None else name
    if name not in CONTROLLERS:
        raise ParameterError("controller", f"must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if name == "none":
        return None
    p = validate(params)
    law = _LAWS[name](design_params(p))
    if p["sensing"] == "realistic":
        return SensedLaw(law, law._edges[0], p["tether_length_m"])
    return law
