"""The JointState content of one sample (no ROS import): positions, velocities and efforts of the three joints.

Joints (:data:`tether_sim.topics.JOINT_NAMES`): ``in_plane_libration`` (theta),
``out_of_plane_libration`` (phi), ``tether_length`` (l).  Efforts are the generalized
forces of the drag on the subsatellite, whose position relative to the main body in
the lvlh frame (x along the orbital velocity, z to nadir) is
r = l (-sin theta cos phi, sin phi, cos theta cos phi) and force F = (-D, 0, 0):
Q_theta = F . dr/dtheta = D l cos theta cos phi (the paper's C cos theta torque, Eq. 1),
Q_phi = F . dr/dphi = -D l sin theta sin phi, N m; the third effort is the tether tension, N.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["joint_state_values"]


def joint_state_values(stepper: Any, cfg: Any, rho: float) -> tuple[list[float], list[float], list[float]]:
    """(position, velocity, effort) of the stepper's current state with step density ``rho`` (kg/m^3)."""
    om = cfg.omega_rad_s
    s = getattr(stepper, "state", None)
    if s is not None:  # the core's State (variable length, out of plane)
        theta, rate = s.theta_rad, s.theta_rate_rad_s
        phi, phi_rate = getattr(s, "phi_rad", 0.0), getattr(s, "phi_rate_rad_s", 0.0)
        length, length_rate = getattr(s, "length_m", cfg.tether_length_m), getattr(s, "length_rate_m_s", 0.0)
        tension = getattr(s, "tension_n", math.nan)
    else:
        theta, rate = stepper.theta, stepper.theta_prime * om
        phi = phi_rate = length_rate = 0.0
        length, tension = cfg.tether_length_m, math.nan
    d = cfg.drag_force_n(rho) if math.isfinite(rho) else math.nan
    q_theta = d * length * math.cos(theta) * math.cos(phi)
    q_phi = -d * length * math.sin(theta) * math.sin(phi)
    return [theta, phi, length], [rate, phi_rate, length_rate], [q_theta, q_phi, float(tension)]
