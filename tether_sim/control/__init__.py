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
from collections.abc import Mapping
from typing import Any

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import CONTROLLERS
from tether_sim.control.adaptive import AdaptiveLaw
from tether_sim.control.laws import ControlLaw, ReelLimits, RuppLaw
from tether_sim.control.mpc import MinMaxMPCLaw
from tether_sim.control.robust import RobustLaw
from tether_sim.control.sensing import SensedLaw
from tether_sim.errors import ParameterError

__all__ = ["CONTROLLERS", "make_controller", "design_params", "ControlLaw", "ReelLimits", "RobustLaw", "RuppLaw",
           "MinMaxMPCLaw", "AdaptiveLaw", "SensedLaw"]

DESIGN = {"design_drag_coefficient": "drag_coefficient", "design_mass_kg": "mass_kg", "design_area_m2": "area_m2"}
"""Design-model overrides and the plant parameter each replaces in the law's model (NaN: the plant's)."""

_LAWS: dict[str, type[ControlLaw]] = {"rupp": RuppLaw, "robust": RobustLaw, "mpc": MinMaxMPCLaw,
                                  "adaptive": AdaptiveLaw}


def design_params(params: RunConfig | Mapping[str, Any]) -> RunConfig:
    """``params`` with the plant's C_D, m, A replaced by the design model's where those are set."""
    p = RunConfig.from_mapping(params)
    changes: dict[str, Any] = {plant: p[k] for k, plant in DESIGN.items() if not math.isnan(p[k])}
    if not changes:
        return p
    # a wrong model knows the band, not the plant's densities (its Eq. 2 check is the band's middle)
    mid = math.sqrt(p["controller_rho_min_kg_m3"] * p["controller_rho_max_kg_m3"])
    return p.replace(**changes, rho_day_kg_m3=mid, rho_night_kg_m3=mid)


def make_controller(name: str | None, params: RunConfig | Mapping[str, Any]) -> ControlLaw | SensedLaw | None:
    """The law ``name`` (``none``/None: no controller) configured from schema ``params``."""
    name = "none" if name is None else name
    if name not in CONTROLLERS:
        raise ParameterError("controller", f"must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if name == "none":
        return None
    p = RunConfig.from_mapping(params)
    law = _LAWS[name](design_params(p))
    if p.sensing == "realistic":
        return SensedLaw(law, law.psi_start, p.tether_length_m)
    return law
