"""The reel actuator of the plant (no ROS): what the winch makes of a commanded reel rate.

The commanded rate c (m/s, held over a step of duration dt) passes a motor
rate limit |c| <= r_max, then the reel rate u follows it with a first-order
lag whose slope is bounded by the acceleration limit a_max::

    du/dt = clip((c - u) / tau, -a_max, a_max)                              (R1)

(tau = 0: u jumps to c, or ramps at a_max when that is set).  (R1) is solved
in closed form over the step: a ramp at a_max while |c - u| > a_max tau, then
the exponential.  The step holds the MEAN rate of (R1) over the step, so the
length at the step's end is exact; the rate at the end carries over to the
next step.  With every parameter 0 (the schema's defaults) the command passes
unchanged, bit for bit.

Realistic values (msg_configs/realistic.yaml): tau = 2 s, a_max = 0.05 m/s^2,
r_max = 0.25 m/s, the class of the deployer winches of SEDS and YES2 (motor
plus spool inertia: a few seconds to reach a commanded rate of tenths of m/s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["ReelActuator"]


class ReelActuator:
    """(R1) with ``tau_s``, ``max_rate_m_s`` and ``max_accel_m_s2`` (0: no lag / no limit)."""

    def __init__(self, tau_s: float = 0.0, max_rate_m_s: float = 0.0, max_accel_m_s2: float = 0.0):
        self.tau_s = float(tau_s)
        self.max_rate_m_s = float(max_rate_m_s)
        self.max_accel_m_s2 = float(max_accel_m_s2)
        self.passthrough = self.tau_s == 0.0 and self.max_rate_m_s == 0.0 and self.max_accel_m_s2 == 0.0
        self.rate_m_s = 0.0

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> ReelActuator:
        """The reel actuator of the schema parameters ``params``."""
        return cls(params.get("reel_lag_s", 0.0), params.get("reel_max_rate_m_s", 0.0),
                   params.get("reel_max_accel_m_s2", 0.0))

    def fresh(self) -> ReelActuator:
        """A reel with these parameters at rest (a planner's own copy: this reel's state is left alone)."""
        return ReelActuator(self.tau_s, self.max_rate_m_s, self.max_accel_m_s2)

    def reset(self, rate_m_s: float = 0.0) -> None:
        """Start from the reel rate ``rate_m_s``."""
        self.rate_m_s = float(rate_m_s)

    def stop(self) -> None:
        """The reel stopped (a length limit reached within the step)."""
        self.rate_m_s = 0.0

    def apply(self, command_m_s: float, dt_s: float) -> float:
        """The mean reel rate over a step of ``dt_s`` seconds commanded ``command_m_s`` (m/s) (R1)."""
        if self.passthrough:
            return command_m_s
        c = command_m_s
        if self.max_rate_m_s > 0.0:
            c = min(max(c, -self.max_rate_m_s), self.max_rate_m_s)
        u0, tau, amax = self.rate_m_s, self.tau_s, self.max_accel_m_s2
        d = c - u0
        if d == 0.0 or dt_s <= 0.0:
            return u0
        s = 1.0 if d > 0 else -1.0
        t_ramp = 0.0
        dist = 0.0
        u = u0
        if amax > 0.0 and abs(d) > amax * tau:
            t_ramp = (abs(d) - amax * tau) / amax
            if t_ramp >= dt_s:  # ramping the whole step
                self.rate_m_s = u0 + s * amax * dt_s
                return u0 + 0.5 * s * amax * dt_s
            dist = u0 * t_ramp + 0.5 * s * amax * t_ramp * t_ramp
            u = c - s * amax * tau
        t_exp = dt_s - t_ramp
        if tau > 0.0:
            e = math.exp(-t_exp / tau)
            dist += c * t_exp - (c - u) * tau * (1.0 - e)
            self.rate_m_s = c - (c - u) * e
        else:
            dist += c * t_exp
            self.rate_m_s = c
        return dist / dt_s
