"""Whether the rigid-tether model describes a run at all: the checks :class:`~tether_sim.core.simulation.Simulation`
makes before it integrates (one line naming the field)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tether_sim.core.integrators import extended as dynamics
from tether_sim.errors import ParameterError

if TYPE_CHECKING:
    from tether_sim.core.simulation import Simulation

__all__ = ["MIN_SUBSATELLITE_ALTITUDE_M", "check_taut_above_ground"]

MIN_SUBSATELLITE_ALTITUDE_M = 80_000.0
"""Lowest altitude the subsatellite may reach, m: below about 80 km (the mesopause) the drag of the orbit's
density and a rigid tether describe nothing; a run whose tether reaches lower is refused."""


def check_taut_above_ground(sim: Simulation) -> None:
    """Refuse a run the rigid-tether model cannot describe (one line naming the field):

    * the longest tether the scenario's length law reaches in the run (``tether_length_m``, or up to
      ``length_max_m``) must leave the subsatellite at least :data:`MIN_SUBSATELLITE_ALTITUDE_M` above the
      ground (the density is the orbit's, and nothing orbits below it);
    * the tether must be taut at the start: tension (Eq. E3) > 0; a tether that pushes is not a rigid rod.
    Slack later in the run is the slack event (:class:`~tether_sim.core.results.SlackEvent`), which ends the run.
    """
    p, om, l0 = sim.params, sim.config.omega_rad_s, sim.length_start_m
    reach, field_name = l0, "tether_length_m"
    if sim.length_rate_m_s > 0.0:
        span = sim.psi_end - sim.psi_start
        if sim.psi_length_limit < sim.psi_end:
            reach = sim.length_max_m
        elif sim.length_law == "rate":
            reach = l0 + sim.length_rate_m_s / om * span
        else:
            reach = l0 * math.exp(min(700.0, sim.length_rate_m_s / l0 / om * span))
        field_name = "length_max_m" if reach > l0 else field_name
    room = sim.length_room_m
    if not reach <= room:
        raise ParameterError(field_name, f"a {reach:.4g} m tether at altitude {p['altitude_km']:g} km puts the "
                             f"subsatellite below {MIN_SUBSATELLITE_ALTITUDE_M / 1000:g} km (the model needs "
                             f"l <= {max(room, 0.0):.4g} m)" + (": lower length_max_m or length_rate_m_s"
                                                                 if field_name == "length_max_m" else ""))
    la, lb = sim.law_coefficients(sim.psi_start)
    rho = sim.model.step_density(sim.psi_start, min(sim.psi_start + sim.step_rad, sim.psi_end))
    y = np.array([sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, l0])
    tension = float(dynamics.tension_scaled(0.0, y, sim.step_q(sim.psi_start, sim.psi_start, rho, la, lb))
                    ) * sim.config.tension_scale_n_per_m
    if not tension > 0.0:
        raise ParameterError("length_rate_m_s" if sim.length_rate_m_s != 0.0 else "initial_theta_rate_rad_s",
                             f"the tether starts slack: tension {tension:.4g} N <= 0 at t = 0 (Eq. E3), "
                             "the rigid-tether model needs it taut")
