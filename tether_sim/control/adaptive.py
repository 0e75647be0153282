"""The robust law with its design band re-centred on the measured drag (no ROS): ``controller: adaptive``.

Only the product C_D A / m x rho is observable from the libration: a design model whose C_D or m is wrong by
20 % sees the plant's density scaled by (C_D / m)_plant / (C_D / m)_design, and a density level 30 % off the
band looks the same.  The robust law of :mod:`tether_sim.control.robust` assumes that scaled density inside
its band [rho_min, rho_max]; outside it (0.53 to 1.88e-9 kg/m^3 in the realistic grid against 0.8 to
1.25e-9) its length reference l_r and its C_i guard sit at the wrong density, and the law either cannot
shorten to the length thin air needs (the guard of the band's top holds it) or swings about the wrong length.

The adaptive law keeps the synthesis (it is dimensionless: theta_r, the step and the region) and scales the
band by the smallest factor s that puts every density it has measured inside it::

    s = clip(1, max(rho_obs) / rho_max, min(rho_obs) / rho_min)                                       (A1)

(the geometric middle of the two bounds when the measured spread is wider than the band's), so the band
becomes [s rho_min, s rho_max] with the same ratio: theta_r is unchanged, and l_r = k_rho s rho_n / C_r, the
preview's nominal s rho_n and the C_i guard's density s rho_max follow.  While the measured densities lie in
the band, s = 1 and the law is the robust law itself (every result on in-band histories holds).  rho_obs
are the arc densities the law keeps (:attr:`ControlLaw.rho_arc`: the mean of the last completed arc of each
type, the first estimate of one in progress; in a realistic run these come from the EKF's estimated states,
whose drag state kappa is the same product, :mod:`tether_sim.control.estimator`).  s is applied when it
moves by more than SCALE_TOL; the periodic schedule (P1) is then solved again for the new guard.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from tether_sim.control.laws import StateLike
from tether_sim.control.robust import SCHEDULE_MIN_STEP, RobustLaw
from tether_sim.core.reel import ReelActuator

__all__ = ["AdaptiveLaw", "band_scale"]

SCALE_TOL = 0.01
"""Relative change of the band scale s of (A1) below which the law keeps its current scale."""
SCHEDULE_HYSTERESIS = 0.5
"""While the law tracks (P1), it keeps doing so down to this fraction of SCHEDULE_MIN_STEP: filtered arc densities
whose step sits at the threshold would otherwise switch between (P1) and (H3) from arc to arc (a 6 deg
transient each time on the realistic grid)."""


def band_scale(rho_obs: list[float], rho_min: float, rho_max: float) -> float:
    """The band scale s of (A1): 1 when ``rho_obs`` fit in [rho_min, rho_max], else the least shift that fits."""
    if not rho_obs:
        return 1.0
    lo, hi = max(rho_obs) / rho_max, min(rho_obs) / rho_min
    if lo > hi:  # wider than the band: centre it on the measured spread
        return math.sqrt(lo * hi)
    return min(max(1.0, lo), hi)


class AdaptiveLaw(RobustLaw):
    """The robust law of (C3)/(H3)/(P1) on the band re-centred by (A1)."""

    name = "adaptive"
    FILTER_DENSITY = True

    def __init__(self, params: Mapping[str, Any]):
        super().__init__(params)
        p = self.params
        self._band = (float(p.controller_rho_min_kg_m3), float(p.controller_rho_max_kg_m3))
        self._base = (self.rho_nominal, self.l_ref, self.limits)

    def reset(self) -> None:
        """Start over: the design band, no density estimates."""
        super().reset()
        if hasattr(self, "_base"):
            self.rescale(1.0)
        self.scale = 1.0
        self._tracking = False

    def rescale(self, scale: float) -> None:
        """Set the band scale s of (A1): l_r, the nominal density and the C_i guard's density follow."""
        rho_n, l_ref, lim = self._base
        self.scale = float(scale)
        self.rho_nominal = rho_n * scale
        self.l_ref = l_ref * scale
        self.limits = dataclasses.replace(lim, rho_guard_kg_m3=self._band[1] * scale)
        self.schedule = None
        self._schedule_key = None

    def schedule_min_step(self) -> float:
        """SCHEDULE_MIN_STEP, and SCHEDULE_HYSTERESIS times it while a schedule is tracked."""
        return SCHEDULE_MIN_STEP * (SCHEDULE_HYSTERESIS if self._tracking else 1.0)

    def schedule_reel(self) -> ReelActuator | None:
        """The plant's reel (R1) from the run's ``reel_*`` parameters (None when it follows the command exactly):
        (P1) plans its commands through the reel's lag and acceleration limit, so the tracked schedule is one the
        reel can follow."""
        reel = ReelActuator.from_params(self.params)
        return None if reel.passthrough else reel

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """The robust law's rate on the band re-centred on the arc densities measured so far, m/s."""
        obs = [r for r in self.rho_arc.values() if math.isfinite(r) and r > 0.0]
        s = band_scale(obs, *self._band)
        if abs(s / self.scale - 1.0) > SCALE_TOL:
            self.rescale(s)
        self._tracking = self.periodic_schedule(state.psi_rad) is not None
        return super().raw_rate(state, theta_prime, day)
