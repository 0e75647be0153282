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
from collections.abc import Mapping
from datetime import datetime
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import DEFAULT_SCALE_HEIGHT_KM, PARAM_BY_NAME
from tether_sim.core.ephemeris import parse_epoch, subsolar_point
from tether_sim.core.orbit import OrbitGeometry
from tether_sim.core.physics import TetherConfig, day_weight, shadow_angles
from tether_sim.errors import ParameterError

__all__ = ["DensityModel", "TwoLevel", "Nrlmsis", "SmoothTransition", "GeometricTwoLevel", "NrlmsisTrack",
           "make_model", "run_span", "needs_geometry", "check_transition_width",
           "subsolar_point", "msis_density", "densities_at_altitude", "DEFAULT_SCALE_HEIGHT_KM",
           "inverse_scale_height"]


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
        """Day density rho_1, kg/m^3."""
        return self._day

    @property
    def rho_night(self) -> float:
        """Night density rho_2, kg/m^3."""
        return self._night


def check_transition_width(width_rad: float, psi1: float | np.ndarray, where: str = "for this orbit") -> None:
    """The smooth blend must be narrower than the night arc 2 (pi - psi1) and the day arc 2 psi1 (every orbit)."""
    psi1 = np.atleast_1d(np.asarray(psi1, dtype=float))
    psi2 = 2.0 * (math.pi - psi1)
    limit = float(np.min(np.minimum(psi2, 2.0 * psi1)))
    if not 0.0 < width_rad < limit:
        raise ParameterError("transition_width_deg", f"must be in (0, {math.degrees(limit):.1f}) deg "
                             f"(narrower than the night arc) {where}")


class SmoothTransition(TwoLevel):
    """Two levels blended by a raised cosine of total width ``width_rad`` centred on each switch."""

    name = "smooth"

    def __init__(self, psi1: float, rho_day: float, rho_night: float, width_rad: float):
        super().__init__(psi1, rho_day, rho_night)
        check_transition_width(width_rad, self.psi1)
        self.width_rad = float(width_rad)


def _parse_epoch(text: str) -> datetime:
    return parse_epoch(text, "msis_epoch")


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
    return np.asarray(rho, dtype=float)


class Nrlmsis(TwoLevel):
    """NRLMSIS 2.1 (pymsis): day at the subsolar point, night at the antisolar point, at the orbit altitude."""

    name = "nrlmsis"

    def __init__(self, psi1: float, altitude_km: float, epoch: str, f107: float, f107a: float, ap: float):
        day = float(msis_density(altitude_km, epoch, f107, f107a, ap, night=False)[0])
        night = float(msis_density(altitude_km, epoch, f107, f107a, ap, night=True)[0])
        super().__init__(psi1, day, night)
        self.altitude_km = altitude_km


SCALE_HEIGHT_RANGE_KM = (1.0, 1000.0)
"""Scale heights a sweep may use (0 aside): thinner than 1 km is no atmosphere, and exp(-dh/H) would overflow."""


def check_scale_height(scale_height_km: Any) -> float:
    """``scale_height_km`` as a float: 0 (the same levels at every altitude) or within SCALE_HEIGHT_RANGE_KM."""
    lo, hi = SCALE_HEIGHT_RANGE_KM
    if isinstance(scale_height_km, bool) or not isinstance(scale_height_km, (int, float)) or not (
            scale_height_km == 0 or lo <= scale_height_km <= hi):
        raise ParameterError("scale_height_km", f"must be 0 (constant densities) or in [{lo:g}, {hi:g}] km, "
                             f"got {scale_height_km!r}")
    return float(scale_height_km)


def densities_at_altitude(params: Mapping[str, Any], altitude_km: float | np.ndarray,
                          scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM) -> tuple[np.ndarray, np.ndarray]:
    """(rho_day, rho_night), kg/m^3, of the configured model at other altitudes.

    ``nrlmsis``: the model itself at each altitude.  ``two_level``/``smooth``: the two
    levels hold at ``params['altitude_km']`` and both scale as ``exp(-(h - h0) / H)``
    (``scale_height_km`` 0: the same levels at every altitude).
    """
    h = np.asarray(altitude_km, dtype=float)
    scale_height_km = check_scale_height(scale_height_km)
    if params["density_model"] == "nrlmsis":
        args = (params["msis_epoch"], params["f107_sfu"], params["f107a_sfu"], params["ap"])
        return msis_density(h, *args, night=False), msis_density(h, *args, night=True)
    scale = np.ones_like(h) if scale_height_km == 0 else np.exp(-(h - params["altitude_km"]) / scale_height_km)
    return params["rho_day_kg_m3"] * scale, params["rho_night_kg_m3"] * scale



class GeometricTwoLevel(TwoLevel):
    """Two levels weighted by the lit fraction of the solar disk on the run's orbit (inclined orbit, conical shadow)."""

    name = "two_level"

    def __init__(self, geometry: Any, rho_day: float, rho_night: float, name: str = "two_level"):
        psi1, _ = shadow_angles(geometry.earth_radius_m, geometry.radius_m)
        super().__init__(psi1, rho_day, rho_night)
        self.geometry = geometry
        self.name = name

    def day_weight(self, psi: float) -> float:
        """Lit fraction of the subsatellite at ``psi`` (0 in the shadow, 1 in the sun)."""
        return float(self.geometry.lit_fraction(float(psi)))

    def is_day(self, psi: float) -> bool:
        """Whether the subsatellite is more lit than shadowed at ``psi``."""
        return self.day_weight(psi) > 0.5

    def step_density_array(self, psi_mid: np.ndarray) -> np.ndarray:
        """Density at each step midpoint ``psi_mid``, blended by the lit fraction, kg/m^3."""
        w = self.geometry.lit_fraction(np.asarray(psi_mid, dtype=float))
        return np.asarray(self.rho_night + (self.rho_day - self.rho_night) * w)


MAX_TRACK_POINTS = 400_000
"""Largest NRLMSIS grid of the track model (about 1,100 orbits at 1 deg; ~15 s of pymsis)."""


class NrlmsisTrack(DensityModel):
    """NRLMSIS 2.1 along the actual track: latitude, longitude, local time and altitude of every point.

    pymsis is evaluated once on a grid of ``grid_deg`` in Psi over the run (F10.7, F10.7a and Ap explicit,
    nothing downloaded) and interpolated linearly; a step takes the value at its midpoint, as every model.
    """

    name = "nrlmsis_track"

    def __init__(self, geometry: Any, psi_start: float, psi_end: float, altitude_km: float, f107: float,
                 f107a: float, ap: float, grid_deg: float = 1.0):
        import pymsis  # heavy Fortran extension: imported only when the model is used

        psi1, _ = shadow_angles(geometry.earth_radius_m, geometry.radius_m)
        super().__init__(psi1)
        self.geometry = geometry
        g = math.radians(grid_deg)
        if (psi_end - psi_start) / g > MAX_TRACK_POINTS:
            raise ParameterError("orbits", f"nrlmsis_track evaluates NRLMSIS on a {grid_deg:g} deg grid of the "
                                 f"track: at most {MAX_TRACK_POINTS:.0e} points "
                                 f"({MAX_TRACK_POINTS * grid_deg / 360:.0f} orbits)")
        n = int(math.ceil((psi_end - psi_start) / g)) + 3
        self.grid = psi_start - g + g * np.arange(n)
        lat, lon, when = geometry.track(self.grid)
        k = self.grid.size
        out = pymsis.calculate(when.astype("datetime64[s]"), lon, lat, np.full(k, float(altitude_km)),
                               np.full(k, float(f107)), np.full(k, float(f107a)), np.full((k, 7), float(ap)),
                               version=2.1)
        self.rho = np.ascontiguousarray(out[:, pymsis.Variable.MASS_DENSITY], dtype=float)
        if not np.all(np.isfinite(self.rho)):
            raise ParameterError("altitude_km", "NRLMSIS gives no density there (valid from 0 km up)")
        self.altitude_km = altitude_km

    @property
    def rho_day(self) -> float:
        """Largest density along the track, kg/m^3."""
        return float(self.rho.max())

    @property
    def rho_night(self) -> float:
        """Smallest density along the track, kg/m^3."""
        return float(self.rho.min())

    def day_weight(self, psi: float) -> float:
        """Lit fraction of the subsatellite at ``psi`` (0 in the shadow, 1 in the sun)."""
        return float(self.geometry.lit_fraction(float(psi)))

    def density(self, psi: float) -> float:
        """NRLMSIS density at ``psi``, interpolated on the track, kg/m^3."""
        return float(np.interp(float(psi), self.grid, self.rho))

    def step_density_array(self, psi_mid: np.ndarray) -> np.ndarray:
        """NRLMSIS density at each step midpoint ``psi_mid``, interpolated on the track, kg/m^3."""
        return np.asarray(np.interp(np.asarray(psi_mid, dtype=float), self.grid, self.rho))


def run_span(cfg: RunConfig) -> tuple[OrbitGeometry, float, float]:
    """(orbit geometry, psi_start, psi_end) of a run: the start Psi the Simulation will use (rad)."""
    tc = TetherConfig.from_params(cfg)
    geo = OrbitGeometry(cfg, tc.omega_rad_s)
    if math.isnan(cfg.initial_psi_deg):
        if geo.model == "ecliptic":
            psi0 = -shadow_angles(tc.earth_radius_m, tc.orbit_radius_m)[0]
        else:  # the dawn moves with the Sun, whose clock starts at the dawn: a fixed point, 4 passes to 1e-15
            psi0 = geo.psi_ref = -math.pi
            for _ in range(4):
                psi0 = geo.first_dawn(-math.pi)
                geo.psi_ref = psi0
    else:
        psi0 = math.radians(cfg.initial_psi_deg)
    geo.psi_ref = psi0
    return geo, psi0, psi0 + 2.0 * math.pi * cfg.orbits


def needs_geometry(cfg: RunConfig) -> bool:
    """True when the density depends on the orbit beyond the paper's (inclined orbit, conical shadow, track)."""
    return bool(cfg.orbit_model != "ecliptic" or cfg.shadow_model != "cylindrical"
                or cfg.density_model == "nrlmsis_track")


def make_model(cfg: RunConfig) -> DensityModel:
    """The density model named by ``cfg.density_model``, built from schema values."""
    name = cfg.density_model
    if needs_geometry(cfg):
        geo, psi0, psi_end = run_span(cfg)
        if name == "nrlmsis_track":
            return NrlmsisTrack(geo, psi0, psi_end, cfg.altitude_km, cfg.f107_sfu, cfg.f107a_sfu,
                                cfg.ap)
        if name == "smooth":
            raise ParameterError("density_model", "smooth blends the paper's shadow only: on an inclined orbit or "
                                 "with shadow_model conical use two_level (the conical shadow has a penumbra)")
        if name == "nrlmsis":
            args = (cfg.msis_epoch, cfg.f107_sfu, cfg.f107a_sfu, cfg.ap)
            return GeometricTwoLevel(geo, float(msis_density(cfg.altitude_km, *args, night=False)[0]),
                                     float(msis_density(cfg.altitude_km, *args, night=True)[0]), "nrlmsis")
        return GeometricTwoLevel(geo, cfg.rho_day_kg_m3, cfg.rho_night_kg_m3)
    r_e = cfg.earth_radius_km * 1e3
    psi1, _ = shadow_angles(r_e, r_e + cfg.altitude_km * 1e3)
    if name == "two_level":
        return TwoLevel(psi1, cfg.rho_day_kg_m3, cfg.rho_night_kg_m3)
    if name == "smooth":
        return SmoothTransition(psi1, cfg.rho_day_kg_m3, cfg.rho_night_kg_m3,
                                math.radians(cfg.transition_width_deg))
    if name == "nrlmsis":
        return Nrlmsis(psi1, cfg.altitude_km, cfg.msis_epoch, cfg.f107_sfu,
                       cfg.f107a_sfu, cfg.ap)
    raise ParameterError("density_model", f"must be {PARAM_BY_NAME['density_model'].range_text()}, got {name!r}")


def inverse_scale_height(params: Mapping[str, Any], model: DensityModel, psi_mid: np.ndarray) -> np.ndarray:
    """kappa = 1/H (1/m) of every step: rho(h - dh) = rho(h) exp(kappa dh) below the orbit (drag_altitude).

    0 everywhere for ``drag_altitude: main_body`` (the paper).  two_level and smooth:
    1 / ``density_scale_height_km``.  nrlmsis and nrlmsis_track: the model's own secant over the tether's
    initial length, ln(rho(h - l0) / rho(h)) / l0, day and night blended as the step's density blends
    them (nrlmsis) or along the track (nrlmsis_track), so the subsatellite at its initial length
    feels NRLMSIS at its own altitude.
    """
    psi_mid = np.asarray(psi_mid, dtype=float)
    if params["drag_altitude"] == "main_body":
        return np.zeros(psi_mid.shape)
    dh = float(params["tether_length_m"])
    low_km = params["altitude_km"] - dh / 1e3
    if model.name == "nrlmsis" and low_km >= 0.0:
        args = (params["msis_epoch"], params["f107_sfu"], params["f107a_sfu"], params["ap"])
        day = float(msis_density(low_km, *args, night=False)[0])
        night = float(msis_density(low_km, *args, night=True)[0])
        rho = model.step_density_array(psi_mid)
        span = model.rho_day - model.rho_night
        wgt = (rho - model.rho_night) / span if span != 0.0 else np.ones(psi_mid.shape)
        low = night + (day - night) * wgt
    elif isinstance(model, NrlmsisTrack) and low_km >= 0.0:
        import pymsis

        lat, lon, when = model.geometry.track(model.grid)
        k = model.grid.size
        out = pymsis.calculate(when.astype("datetime64[s]"), lon, lat, np.full(k, float(low_km)),
                               np.full(k, float(params["f107_sfu"])), np.full(k, float(params["f107a_sfu"])),
                               np.full((k, 7), float(params["ap"])), version=2.1)
        low = np.interp(psi_mid, model.grid, np.asarray(out[:, pymsis.Variable.MASS_DENSITY], dtype=float))
        rho = model.step_density_array(psi_mid)
    else:
        return np.full(psi_mid.shape, 1.0 / (params["density_scale_height_km"] * 1e3))
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.log(low / rho) / dh
    return np.asarray(np.where(np.isfinite(kappa), kappa, 1.0 / (params["density_scale_height_km"] * 1e3)))
