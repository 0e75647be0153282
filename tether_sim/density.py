"""Atmospheric density models behind one interface, swappable by name.

Every model answers ``density(psi)`` (kg/m^3 at true anomaly ``psi``, rad)
and gives its day and night levels; the integrator only needs those two and
the blend ``width_rad`` (0 for a step).  Models are built by name from the
parameter schema with :func:`make_model` (like Basilisk's atmosphere base
class: one interface, models picked by name).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from datetime import datetime, timezone
from typing import Any, Mapping

import numpy as np

from .physics import day_weight, shadow_angles
from .schema import PARAM_BY_NAME, ParameterError

__all__ = ["DensityModel", "TwoLevel", "Nrlmsis", "SmoothTransition", "make_model",
           "subsolar_point", "msis_density", "densities_at_altitude", "DEFAULT_SCALE_HEIGHT_KM"]


class DensityModel(ABC):
    """Density along the orbit as a function of true anomaly.

    Attributes
    ----------
    rho_day : float
        Day (sunlit arc) density rho_1, kg/m^3.
    rho_night : float
        Night (Earth shadow) density rho_2, kg/m^3.
    psi1 : float
        Switch angle Psi_1 of the orbit, rad (day is ``[-psi1, psi1)``).
    width_rad : float
        Angular width of the day/night blend, rad (0: a step, as in the paper).
    """

    name: str = ""
    width_rad: float = 0.0

    def __init__(self, psi1: float):
        self.psi1 = float(psi1)

    @property
    @abstractmethod
    def rho_day(self) -> float:
        """Day density, kg/m^3."""

    @property
    @abstractmethod
    def rho_night(self) -> float:
        """Night density, kg/m^3."""

    def day_weight(self, psi: float) -> float:
        """1 on the day arc, 0 in the shadow, in between on a blend."""
        return day_weight(float(psi), self.psi1, self.width_rad)

    def density(self, psi: float) -> float:
        """Density at true anomaly ``psi`` (rad), kg/m^3."""
        return self.rho_night + (self.rho_day - self.rho_night) * self.day_weight(psi)

    def step_density(self, psi_start: float, psi_end: float) -> float:
        """The density of the integration step ``[psi_start, psi_end]``, kg/m^3: the value at its midpoint.

        The one rule the library kernel and every ROS density source share.
        """
        return self.density(0.5 * (psi_start + psi_end))

    def step_density_array(self, psi_mid: np.ndarray) -> np.ndarray:
        """:meth:`density` at every step midpoint of ``psi_mid`` (the same arithmetic, element by element)."""
        return np.array([self.density(float(x)) for x in np.asarray(psi_mid, dtype=float).ravel()])

    def is_day(self, psi: float) -> bool:
        """True on the sunlit arc (shadow geometry, independent of any blend)."""
        return bool(day_weight(float(psi), self.psi1, 0.0) == 1.0)

    def describe(self) -> dict[str, Any]:
        """Name and levels, for logs and JSON."""
        return {"model": self.name, "rho_day_kg_m3": self.rho_day, "rho_night_kg_m3": self.rho_night,
                "transition_width_deg": math.degrees(self.width_rad)}


class TwoLevel(DensityModel):
    """The paper's model: rho_1 on the day arc, rho_2 in the shadow."""

    name = "two_level"

    def __init__(self, psi1: float, rho_day: float, rho_night: float):
        super().__init__(psi1)
        self._day = float(rho_day)
        self._night = float(rho_night)

    @property
    def rho_day(self) -> float:
        return self._day

    @property
    def rho_night(self) -> float:
        return self._night


class SmoothTransition(TwoLevel):
    """Two levels blended by a raised cosine of total width ``width_rad`` centred on each switch."""

    name = "smooth"

    def __init__(self, psi1: float, rho_day: float, rho_night: float, width_rad: float):
        super().__init__(psi1, rho_day, rho_night)
        psi2 = 2.0 * (math.pi - self.psi1)
        if not 0.0 < width_rad < min(psi2, 2.0 * self.psi1):
            raise ParameterError("transition_width_deg", f"must be in (0, {math.degrees(psi2):.1f}) deg "
                                 "(narrower than the night arc) for this orbit")
        self.width_rad = float(width_rad)


def subsolar_point(when: datetime) -> tuple[float, float]:
    """Geographic (latitude, longitude) of the subsolar point, deg (low-precision solar ephemeris, ~0.1 deg)."""
    j2000 = datetime(2000, 1, 1, 12, tzinfo=timezone.utc)
    n = (when - j2000).total_seconds() / 86400.0
    mean_lon = math.radians((280.460 + 0.9856474 * n) % 360.0)
    anomaly = math.radians((357.528 + 0.9856003 * n) % 360.0)
    ecl_lon = mean_lon + math.radians(1.915 * math.sin(anomaly) + 0.020 * math.sin(2 * anomaly))
    obliquity = math.radians(23.439 - 4e-7 * n)
    decl = math.asin(math.sin(obliquity) * math.sin(ecl_lon))
    ra = math.atan2(math.cos(obliquity) * math.sin(ecl_lon), math.cos(ecl_lon))
    eot = (mean_lon - ra + math.pi) % (2 * math.pi) - math.pi  # equation of time, rad
    ut_h = when.hour + when.minute / 60 + when.second / 3600
    lon = -15.0 * (ut_h - 12.0) - math.degrees(eot)
    return math.degrees(decl), (lon + 180.0) % 360.0 - 180.0


def _parse_epoch(text: str) -> datetime:
    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise ParameterError("msis_epoch", f"must be an ISO 8601 UTC date-time like 2000-03-20T12:00:00, "
                             f"got {text!r}") from None
    return when.replace(tzinfo=timezone.utc) if when.tzinfo is None else when.astimezone(timezone.utc)


def msis_density(altitude_km: float | np.ndarray, epoch: str, f107: float, f107a: float, ap: float,
                 *, night: bool) -> np.ndarray:
    """NRLMSIS 2.1 total mass density (kg/m^3) at the subsolar (day) or antisolar (night) point.

    F10.7, F10.7a and Ap are always passed, so pymsis never fetches index files.
    """
    import pymsis  # heavy Fortran extension: imported only when the model is used

    when = _parse_epoch(epoch)
    lat, lon = subsolar_point(when)
    if night:
        lat, lon = -lat, (lon + 360.0) % 360.0 - 180.0
    alts = np.atleast_1d(np.asarray(altitude_km, dtype=float))
    k = alts.size
    date = np.datetime64(when.replace(tzinfo=None), "s")
    out = pymsis.calculate(np.full(k, date), np.full(k, lon), np.full(k, lat), alts, np.full(k, float(f107)),
                           np.full(k, float(f107a)), np.full((k, 7), float(ap)), version=2.1)
    rho = out[:, pymsis.Variable.MASS_DENSITY]
    if not np.all(np.isfinite(rho)):
        raise ParameterError("altitude_km", "NRLMSIS gives no density there (valid from 0 km up)")
    return rho


class Nrlmsis(TwoLevel):
    """NRLMSIS 2.1 (pymsis): day at the subsolar point, night at the antisolar point, at the orbit altitude."""

    name = "nrlmsis"

    def __init__(self, psi1: float, altitude_km: float, epoch: str, f107: float, f107a: float, ap: float):
        day = float(msis_density(altitude_km, epoch, f107, f107a, ap, night=False)[0])
        night = float(msis_density(altitude_km, epoch, f107, f107a, ap, night=True)[0])
        super().__init__(psi1, day, night)
        self.altitude_km = altitude_km


DEFAULT_SCALE_HEIGHT_KM = 22.0
"""Scale height (km) that carries the two-level densities to other altitudes (NRLMSIS's near 160 km)."""


def densities_at_altitude(params: Mapping[str, Any], altitude_km: float | np.ndarray,
                          scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM) -> tuple[np.ndarray, np.ndarray]:
    """(rho_day, rho_night), kg/m^3, of the configured model at other altitudes.

    ``nrlmsis``: the model itself at each altitude.  ``two_level``/``smooth``: the two
    levels hold at ``params['altitude_km']`` and both scale as ``exp(-(h - h0) / H)``
    (``scale_height_km`` 0: the same levels at every altitude).
    """
    h = np.asarray(altitude_km, dtype=float)
    if params["density_model"] == "nrlmsis":
        args = (params["msis_epoch"], params["f107_sfu"], params["f107a_sfu"], params["ap"])
        return msis_density(h, *args, night=False), msis_density(h, *args, night=True)
    scale = np.ones_like(h) if scale_height_km == 0 else np.exp(-(h - params["altitude_km"]) / scale_height_km)
    return params["rho_day_kg_m3"] * scale, params["rho_night_kg_m3"] * scale



def make_model(params: Mapping[str, Any]) -> DensityModel:
    """The density model named by ``params['density_model']``, built from schema values."""
    name = params["density_model"]
    r_e = params["earth_radius_km"] * 1e3
    psi1, _ = shadow_angles(r_e, r_e + params["altitude_km"] * 1e3)
    if name == "two_level":
        return TwoLevel(psi1, params["rho_day_kg_m3"], params["rho_night_kg_m3"])
    if name == "smooth":
        return SmoothTransition(psi1, params["rho_day_kg_m3"], params["rho_night_kg_m3"],
                                math.radians(params["transition_width_deg"]))
    if name == "nrlmsis":
        return Nrlmsis(psi1, params["altitude_km"], params["msis_epoch"], params["f107_sfu"],
                       params["f107a_sfu"], params["ap"])
    raise ParameterError("density_model", f"must be {PARAM_BY_NAME['density_model'].range_text()}, got {name!r}")
