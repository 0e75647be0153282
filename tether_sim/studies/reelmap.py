"""The paper's open question: for which reel rates do deployment and retrieval stay bounded?

A map over orbit altitude and reel rate: every cell is one run of the
extended model (:mod:`tether_sim.core.integrators.extended`) of the configured subsatellite,
deployed from ``short_m`` to ``long_m`` (or retrieved from ``long_m`` to
``short_m``) at a constant reel rate, then held at the final length for
``settle_orbits``.  A cell is *bounded* when the libration never reaches the
local horizontal (|theta| < 90 deg) and the tether never goes slack.  The
densities at other altitudes follow :func:`tether_sim.core.density.densities_at_altitude`
(the two levels scaled with a 22 km scale height through the configured
ones, or NRLMSIS itself); ``day_night=False`` replaces both levels by their
mean, so the two maps side by side show what the day/night variation does.

The run starts at the start of a day arc (the paper's Psi = -Psi_1) at the
steady angle theta_0 of that arc at the initial length, or at the local
vertical where that length has no steady angle (C_1 >= 3: the tether is
blown past the horizontal whatever the reel does).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import PARAM_BY_NAME, validate
from tether_sim.core.density import DEFAULT_SCALE_HEIGHT_KM, densities_at_altitude
from tether_sim.core.physics import TetherConfig, steady_angle
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError
from tether_sim.studies.constants import MODES

__all__ = ["ReelMap", "reel_map", "cell_params", "MODES", "MAX_CELLS"]

MAX_CELLS = 20000

MAX_ORBITS = float(PARAM_BY_NAME["orbits"].maximum or math.inf)
"""The longest run (schema ``orbits``): a manoeuvre and its settling must fit in it."""


@dataclass
class ReelMap:
    """Result of :func:`reel_map`; arrays have shape (altitudes, rates)."""

    mode: str
    day_night: bool
    altitude_km: np.ndarray
    rate_m_s: np.ndarray
    short_m: float
    long_m: float
    settle_orbits: float
    first_crossing_orbit: np.ndarray
    """Orbits from the start to the first crossing of the horizontal (NaN: none)."""
    slack_orbit: np.ndarray
    """Orbits to a slack tether (NaN: none)."""
    max_abs_theta_deg: np.ndarray
    """Largest |theta| at the step ends, deg (up to the first crossing)."""
    c_day_short: np.ndarray
    """C_1 at the short length, per altitude (>= 3: no steady angle there)."""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def bounded(self) -> np.ndarray:
        """True where the libration stayed inside +-90 deg and the tether taut."""
        return np.asarray(np.isnan(self.first_crossing_orbit) & np.isnan(self.slack_orbit))

    def as_dict(self) -> dict[str, Any]:
        """The map as a JSON object (NaN as null)."""
        def clean(a: np.ndarray) -> list[Any]:
            return [[None if not math.isfinite(float(v)) else float(v) for v in row] for row in a]

        return {"mode": self.mode, "day_night": self.day_night, "altitude_km": self.altitude_km.tolist(),
                "rate_m_s": self.rate_m_s.tolist(), "short_m": self.short_m, "long_m": self.long_m,
                "settle_orbits": self.settle_orbits, "bounded": self.bounded.tolist(),
                "first_crossing_orbit": clean(self.first_crossing_orbit), "slack_orbit": clean(self.slack_orbit),
                "max_abs_theta_deg": clean(self.max_abs_theta_deg), "c_day_short": self.c_day_short.tolist()}


def cell_params(params: Mapping[str, Any], altitude_km: float, rate_m_s: float, mode: str, short_m: float,
                long_m: float, settle_orbits: float, day_night: bool = True,
                scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM) -> dict[str, Any]:
    """Schema values of one cell (a constant-rate deployment or retrieval at one altitude)."""
    if mode not in MODES:
        raise ParameterError("mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    if not 0.0 < short_m < long_m:
        raise ParameterError("short_m", f"must be > 0 and below long_m = {long_m:g} m, got {short_m:g}")
    if not (rate_m_s > 0 and math.isfinite(rate_m_s)):
        raise ParameterError("rate_m_s", f"reel rates are magnitudes > 0 m/s, got {rate_m_s!r}")
    alt = PARAM_BY_NAME["altitude_km"]
    try:
        alt.check(float(altitude_km))
    except ParameterError:  # the schema's range, under the option's name
        raise ParameterError("altitudes", f"{altitude_km:g} km is outside altitude_km's {alt.range_text()} km") \
            from None
    p = dict(validate(params))
    levels = densities_at_altitude(p, altitude_km, scale_height_km)
    rho_d, rho_n = float(np.asarray(levels[0])), float(np.asarray(levels[1]))
    if not day_night:
        rho_d = rho_n = 0.5 * (rho_d + rho_n)
    start = short_m if mode == "deploy" else long_m
    p.update(altitude_km=float(altitude_km), density_model="two_level", rho_day_kg_m3=rho_d,
             rho_night_kg_m3=rho_n, tether_length_m=start, length_law="rate",
             length_rate_m_s=rate_m_s if mode == "deploy" else -rate_m_s, length_min_m=short_m, length_max_m=long_m)
    cfg = TetherConfig.from_params(RunConfig.from_mapping(p))
    c_day = cfg.drag_parameter(rho_d)
    p["initial_theta_deg"] = math.degrees(steady_angle(c_day)) if c_day < 3.0 else 0.0
    if long_m - short_m > rate_m_s * cfg.period_s * (MAX_ORBITS - settle_orbits):
        raise ParameterError("rates", f"{rate_m_s:g} m/s needs more than {MAX_ORBITS:g} orbits (the longest run) "
                             f"to reel {long_m - short_m:g} m")
    p["orbits"] = (long_m - short_m) / rate_m_s / cfg.period_s + settle_orbits
    return p


def reel_map(params: Mapping[str, Any], altitudes_km: np.ndarray, rates_m_s: np.ndarray, mode: str = "deploy",
             short_m: float = 100.0, long_m: float = 1000.0, settle_orbits: float = 1.0, day_night: bool = True,
             scale_height_km: float = DEFAULT_SCALE_HEIGHT_KM) -> ReelMap:
    """Bounded or not, for every (altitude, reel rate) cell; see the module docstring."""
    alts = np.atleast_1d(np.asarray(altitudes_km, dtype=float))
    rates = np.atleast_1d(np.asarray(rates_m_s, dtype=float))
    if alts.size * rates.size > MAX_CELLS:
        raise ParameterError("altitudes", f"{alts.size} x {rates.size} cells is more than {MAX_CELLS}")
    if not 0 <= settle_orbits < MAX_ORBITS:
        raise ParameterError("settle_orbits", f"must be >= 0 and below {MAX_ORBITS:g} orbits, got {settle_orbits!r}")
    shape = (alts.size, rates.size)
    first = np.full(shape, np.nan)
    slack = np.full(shape, np.nan)
    mx = np.full(shape, np.nan)
    c_short = np.full(alts.size, np.nan)
    for i, h in enumerate(alts):
        for j, r in enumerate(rates):
            p = cell_params(params, h, r, mode, short_m, long_m, settle_orbits, day_night, scale_height_km)
            sim = Simulation(p)
            c_short[i] = sim.config.drag_parameter_at_length(p["rho_day_kg_m3"], short_m)
            res = sim.run(max_crossings=4, stop_at_first_crossing=True)
            if res.crossings:
                first[i, j] = res.crossings[0].orbit
            if res.slack_events:
                slack[i, j] = res.slack_events[0].orbit
            mx[i, j] = math.degrees(float(np.max(np.abs(res.theta))))
    return ReelMap(mode, day_night, alts, rates, float(short_m), float(long_m), float(settle_orbits), first, slack,
                   mx, c_short)
