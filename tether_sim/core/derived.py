"""The derived quantities of a run's configuration (Eqs. 2-10): the figures reports and JSON carry beside it."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from tether_sim.core.physics import libration_frequency, steady_angle

if TYPE_CHECKING:
    from tether_sim.core.simulation import Simulation

__all__ = ["derived_quantities"]


def derived_quantities(sim: Simulation) -> dict[str, Any]:
    """Orbit, density, drag parameters C_i (Eq. 2), steady angles (Eq. 4), libration frequencies p_i (Eq. 6),
    the resonant ballistic parameters (Eq. 10) and the geometry of ``sim``'s configuration."""
    cfg = sim.config
    return {
        "orbit_radius_m": cfg.orbit_radius_m,
        "omega_rad_s": cfg.omega_rad_s,
        "period_s": cfg.period_s,
        "psi1_deg": math.degrees(sim.psi1),
        "psi2_deg": math.degrees(sim.psi2),
        **sim.model.describe(),
        "C_day": sim.c_day,
        "C_night": sim.c_night,
        "theta0_day_deg": math.degrees(steady_angle(sim.c_day)) if sim.c_day < 3 else None,
        "theta0_night_deg": math.degrees(steady_angle(sim.c_night)) if sim.c_night < 3 else None,
        "p_day": libration_frequency(sim.c_day) if sim.c_day < 3 else None,
        "p_night": libration_frequency(sim.c_night) if sim.c_night < 3 else None,
        "ballistic": cfg.ballistic,
        "required_ballistic_day": cfg.required_ballistic(sim.model.rho_day) if sim.model.rho_day > 0 else None,
        "required_ballistic_night": (cfg.required_ballistic(sim.model.rho_night)
                                     if sim.model.rho_night > 0 else None),
        "extended_model": sim.extended,
        "orbit_model": sim.geometry.model,
        "beta_deg_at_start": math.degrees(sim.geometry.beta0),
        "eclipse_fraction_first_orbit": sim.geometry.eclipse_fraction(sim.psi_start, 3600),
    }
