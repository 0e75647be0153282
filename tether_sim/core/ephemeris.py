"""Offline low-precision solar ephemeris and Earth rotation (nothing downloaded).

The Sun's position is the Astronomical Almanac's low-precision formula
(Section C, "Low-precision formulas for the Sun": about 0.01 deg in
direction over 1950-2050); sidereal time is the IAU 1982 GMST expression
truncated to its linear term (about 0.1 s/century drift, far below what the
density or the shadow need).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

__all__ = ["J2000", "days_since_j2000", "parse_epoch", "sun_ecliptic", "sun_direction_eci", "gmst_rad",
           "subsolar_point", "AU_M", "SUN_RADIUS_M"]

J2000 = datetime(2000, 1, 1, 12, tzinfo=timezone.utc)
AU_M = 1.495978707e11
SUN_RADIUS_M = 6.957e8


def parse_epoch(text: str, field: str = "msis_epoch") -> datetime:
    """An ISO 8601 date-time (UTC when no zone is given); ParameterError naming ``field`` otherwise."""
    from tether_sim.errors import ParameterError

    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise ParameterError(field, f"must be an ISO 8601 UTC date-time like 2000-03-20T12:00:00, "
                             f"got {text!r}") from None
    return when.replace(tzinfo=timezone.utc) if when.tzinfo is None else when.astimezone(timezone.utc)


def days_since_j2000(when: datetime) -> float:
    """Days (UT) since 2000-01-01T12:00 UTC."""
    return (when - J2000).total_seconds() / 86400.0


def sun_ecliptic(n: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ecliptic longitude rad, obliquity rad, distance m) of the Sun ``n`` days after J2000 (AA low precision)."""
    n = np.asarray(n, dtype=float)
    mean_lon = np.radians((280.460 + 0.9856474 * n) % 360.0)
    g = np.radians((357.528 + 0.9856003 * n) % 360.0)
    lam = mean_lon + np.radians(1.915 * np.sin(g) + 0.020 * np.sin(2 * g))
    eps = np.radians(23.439 - 4e-7 * n)
    dist = (1.00014 - 0.01671 * np.cos(g) - 0.00014 * np.cos(2 * g)) * AU_M
    return lam, eps, dist


def sun_direction_eci(n: float | np.ndarray) -> np.ndarray:
    """Unit vector(s) to the Sun in the equatorial (ECI, true of date) frame, shape (..., 3)."""
    lam, eps, _ = sun_ecliptic(n)
    return np.stack([np.cos(lam), np.cos(eps) * np.sin(lam), np.sin(eps) * np.sin(lam)], axis=-1)


def gmst_rad(n: float | np.ndarray) -> np.ndarray:
    """Greenwich mean sidereal time (rad) ``n`` days (UT) after J2000."""
    return np.radians((280.46061837 + 360.98564736629 * np.asarray(n, dtype=float)) % 360.0)


def subsolar_point(when: datetime) -> tuple[float, float]:
    """Geographic (latitude, longitude) of the subsolar point, deg (low-precision solar ephemeris, ~0.1 deg)."""
    n = days_since_j2000(when)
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
