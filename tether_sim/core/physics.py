"""Paper physics: derived quantities, day/night geometry and the resonance condition.

Everything here is SI (m, kg, s, rad) and follows the Note's equation numbers.
No ROS import: this is a plain library.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.errors import ParameterError

__all__ = [
    "TetherConfig",
    "shadow_angles",
    "drag_parameter",
    "steady_angle",
    "libration_frequency",
    "required_ballistic",
    "resonance_altitude_km",
    "day_weight",
    "day_weight_array",
    "TWO_PI",
    "HALF_PI",
    "SNAP",
]

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
SNAP = 1e-9
"""rad: a Psi within SNAP of a switch belongs to the arc that starts there (the paper's half-open intervals)."""


def day_weight(psi: float, psi1: float, width: float) -> float:
    """Weight of the day density at ``psi`` (1 = day, 0 = night); pure Python (no numba needed).

    ``width == 0``: the paper's step, day on ``[-psi1, psi1)``.  ``width > 0``:
    a raised-cosine blend of total angular width ``width`` (rad) centred on
    each switch, C^1 and symmetric, so the switch angles stay the midpoints.
    :mod:`tether_sim.core.integrators.taylor` compiles this very function with numba.
    """
    x = (psi + psi1) % TWO_PI  # 0 at the start of day, 2 psi1 at the start of night
    if width <= 0.0:
        if x > TWO_PI - SNAP:
            return 1.0
        return 1.0 if x < 2.0 * psi1 - SNAP else 0.0
    a = 0.5 * width
    d_dusk = x - 2.0 * psi1  # > 0 into the night
    d_dawn = x if x < math.pi else x - TWO_PI  # > 0 into the day
    if abs(d_dusk) < a:
        return 0.5 * (1.0 - math.sin(HALF_PI * d_dusk / a))
    if abs(d_dawn) < a:
        return 0.5 * (1.0 + math.sin(HALF_PI * d_dawn / a))
    return 1.0 if x < 2.0 * psi1 else 0.0


def day_weight_array(psi: np.ndarray, psi1: float, width: float) -> np.ndarray:
    """:func:`day_weight` element by element (same floating-point operations, so the same bits)."""
    psi = np.asarray(psi, dtype=float)
    return np.array([day_weight(float(x), psi1, width) for x in psi.ravel()]).reshape(psi.shape)


def shadow_angles(earth_radius_m: float | np.ndarray, orbit_radius_m: float | np.ndarray) -> tuple[Any, Any]:
    """Day/night switch angles of the cylindrical shadow (Fig. 2).

    Returns ``(psi1, psi2)``: day is ``-psi1 <= Psi < psi1``, night is
    ``psi1 <= Psi < psi1 + psi2``, with ``beta = asin(R_E/R)``,
    ``psi1 = pi - beta`` and ``psi2 = 2 beta``.
    """
    beta = np.arcsin(np.asarray(earth_radius_m) / np.asarray(orbit_radius_m))
    psi1 = math.pi - beta
    psi2 = 2.0 * beta
    if np.ndim(psi1) == 0:
        return float(psi1), float(psi2)
    return psi1, psi2


def drag_parameter(ballistic: float | np.ndarray, rho: float | np.ndarray, orbit_radius_m: float | np.ndarray
                   ) -> Any:
    """C_i of Eq. (2): ``0.5 * (C_D A / (m l)) * rho_i * R^2`` (dimensionless)."""
    return 0.5 * ballistic * rho * orbit_radius_m**2


def steady_angle(c: float) -> float:
    """theta_0i of Eq. (4): ``asin(C_i / 3)`` (rad); needs ``C_i < 3``."""
    return math.asin(c / 3.0)


def libration_frequency(c: float | np.ndarray) -> float | np.ndarray:
    """p_i of Eq. (6): small-libration frequency in units of the orbital rate (NaN where C_i^2 > 9)."""
    if np.ndim(c) == 0:
        return math.sqrt(3.0 - c * c / 3.0)
    with np.errstate(invalid="ignore"):
        return np.sqrt(3.0 - np.asarray(c, dtype=float) ** 2 / 3.0)


def required_ballistic(rho: float | np.ndarray, earth_radius_m: float, altitude_m: float | np.ndarray,
                       n: int = 1) -> Any:
    """Right-hand side of Eq. (9): the C_D A/(m l) (m^2/kg/m) that resonates at order ``n``.

    Only ``n = 1`` has a real solution (Eq. 10, ``2 sqrt(6) / (rho (R_E+h)^2)``):
    ``9 - 3 n^2 < 0`` for every ``n >= 2``, i.e. the libration frequency
    ``p_i <= sqrt(3)`` can never reach twice the orbital rate.
    """
    if n < 1:
        raise ParameterError("order", f"resonance order must be >= 1, got {n}")
    if 9 - 3 * n * n < 0:
        raise ParameterError("order", f"Eq. (9) has no real solution for n = {n}: p_i = sqrt(3 - C_i^2/3) <= "
                             "sqrt(3) < 2, so only n = 1 (one libration per orbit) can resonate")
    return 2.0 / (rho * (earth_radius_m + altitude_m) ** 2) * math.sqrt(9 - 3 * n * n)


def resonance_altitude_km(ballistic: float, density_at_km: Callable[[float], float], earth_radius_m: float,
                          lo_km: float = 80.0, hi_km: float = 1000.0) -> float | None:
    """Inverse of Eq. (10): the altitude (km) at which ``ballistic`` resonates.

    ``density_at_km(h_km)`` is the density (kg/m^3) of the arc of interest at
    altitude ``h_km``.  Solves ``ballistic * rho(h) (R_E + h)^2 = 2 sqrt(6)``
    by bisection on a log scale (rho falls with h, so the left side is
    monotonic for any realistic atmosphere).  Returns None when no altitude
    in ``[lo_km, hi_km]`` resonates.
    """
    log_target = math.log(2.0 * math.sqrt(6.0))

    def log(x: float) -> float:  # in log space, so a tiny ballistic or density cannot underflow to log(0)
        return math.log(x) if x > 0 else -math.inf

    def g(h_km: float) -> float:
        return log(ballistic) + log(density_at_km(h_km)) + 2.0 * log(earth_radius_m + h_km * 1e3) - log_target

    glo, ghi = g(lo_km), g(hi_km)
    if glo * ghi > 0:
        return None
    for _ in range(100):
        mid = 0.5 * (lo_km + hi_km)
        gm = g(mid)
        if (gm > 0) == (glo > 0):
            lo_km, glo = mid, gm
        else:
            hi_km = mid
        if hi_km - lo_km < 1e-9:
            break
    return 0.5 * (lo_km + hi_km)


@dataclass(frozen=True)
class TetherConfig:
    """Geometry and mass properties of one tethered subsatellite on its orbit (SI units).

    Build it with :meth:`from_params` from a run configuration (the schema holds the defaults).
    """

    earth_radius_m: float
    altitude_m: float
    mu_m3_s2: float
    drag_coefficient: float
    area_m2: float
    mass_kg: float
    tether_length_m: float

    @classmethod
    def from_params(cls, p: RunConfig) -> TetherConfig:
        """From a run configuration (``altitude_km`` etc., converted to SI)."""
        cfg = cls(
            earth_radius_m=p.earth_radius_km * 1e3,
            altitude_m=p.altitude_km * 1e3,
            mu_m3_s2=p.gravitational_parameter_m3_s2,
            drag_coefficient=p.drag_coefficient,
            area_m2=p.area_m2,
            mass_kg=p.mass_kg,
            tether_length_m=p.tether_length_m,
        )
        if not (cfg.omega_rad_s > 0.0 and math.isfinite(cfg.period_s)):  # every rate is a multiple of omega
            raise ParameterError("gravitational_parameter_m3_s2", f"gives an orbital rate sqrt(mu/R^3) of "
                                 f"{cfg.omega_rad_s:.3g} rad/s: too small to define an orbit")
        return cfg

    @property
    def orbit_radius_m(self) -> float:
        """R = R_E + h (Eq. 3), m."""
        return self.earth_radius_m + self.altitude_m

    @property
    def omega_rad_s(self) -> float:
        """Orbital rate omega = sqrt(mu / R^3), rad/s."""
        return math.sqrt(self.mu_m3_s2 / self.orbit_radius_m**3)

    @property
    def period_s(self) -> float:
        """Orbital period 2 pi / omega, s."""
        return TWO_PI / self.omega_rad_s

    @property
    def ballistic(self) -> float:
        """C_D A / (m l), m^2/(kg m): the left-hand side of Eq. (10)."""
        return self.drag_coefficient * self.area_m2 / (self.mass_kg * self.tether_length_m)

    @property
    def shadow(self) -> tuple[float, float]:
        """(psi1, psi2), rad: see :func:`shadow_angles`."""
        return shadow_angles(self.earth_radius_m, self.orbit_radius_m)

    def drag_parameter(self, rho: float) -> float:
        """C_i of Eq. (2) for density ``rho`` (kg/m^3)."""
        return float(drag_parameter(self.ballistic, rho, self.orbit_radius_m))

    def drag_parameter_at_length(self, rho: float, length_m: float) -> float:
        """C_i of Eq. (2) at tether length ``length_m`` (the configured length gives exactly :meth:`drag_parameter`)."""
        if length_m == self.tether_length_m:
            return self.drag_parameter(rho)
        return float(drag_parameter(self.drag_coefficient * self.area_m2 / (self.mass_kg * length_m), rho,
                                    self.orbit_radius_m))

    def drag_scale_m(self, rho: Any) -> Any:
        """d0 = C_i l = rho C_D A R^2 / (2 m), m: the drag acceleration over omega^2 (dynamics, E1-E3).

        A float for a float ``rho``, an array for an array.
        """
        d0 = drag_parameter(self.drag_coefficient * self.area_m2 / self.mass_kg, rho, self.orbit_radius_m)
        return float(d0) if np.ndim(d0) == 0 else d0

    @property
    def tension_scale_n_per_m(self) -> float:
        """m omega^2, N/m: multiplies T / (m omega^2) of Eq. (E3)."""
        return self.mass_kg * self.omega_rad_s**2

    def drag_force_n(self, rho: float) -> float:
        """Drag on the subsatellite, N: 0.5 rho C_D A (R omega)^2 (equals C_i m l omega^2)."""
        v = self.orbit_radius_m * self.omega_rad_s
        return 0.5 * rho * self.drag_coefficient * self.area_m2 * v * v

    def required_ballistic(self, rho: float, n: int = 1) -> float:
        """Right-hand side of Eq. (9)/(10) at this altitude for density ``rho``."""
        return float(required_ballistic(rho, self.earth_radius_m, self.altitude_m, n))

    def check_density(self, rho: float, name: str) -> float:
        """C_i for ``rho``; raises ParameterError when C_i >= 3 (no steady state)."""
        c = self.drag_parameter(rho)
        if c >= 3.0:
            raise ParameterError(
                name, f"gives C_i = {c:.4g} >= 3: drag torque exceeds the largest gravity-gradient restoring "
                "torque, so there is no steady libration angle (sin theta_0 = C_i/3 > 1) and the tether is "
                f"blown past the local horizontal; need {name} < {3.0 / self.drag_parameter(1.0):.4g} kg/m^3")
        return c
